"""Outer-loop PD controllers (report eqs. 3.3, 4.4, 5.2, 5.3; Tables 6.1, J.1).

:func:`make_pd` -- PD by pole placement with acceleration feed-forward on the decoupled plant:
u = qdd_ref + Kp (q_ref - q) + Kd (qd_ref - qd), qd from a velocity source (the raw backward
difference of eq. 5.1 for plain PD, so Kd acts on the backward-difference derivative of eq.
5.2), plus the static integrator of Table 6.1 (backward Euler, eq. 5.3) fed by
:func:`make_integrator_gate`, which passes the measured position error per joint only while
that joint's commanded velocity is zero, and an optional second-order Tustin lowpass on the
feedback part (PD + lowpass, and the 120 Hz filters of ch. 6).

:func:`make_decentralized_pd` -- App. J: a PD per joint in torque units, no decoupler.

Everything is built from Drake's C++ systems (MatrixGain, TrajectoryLinearSystem,
LinearSystem), so the blocks convert to AutoDiffXd.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    Adder,
    LinearSystem,
    MatrixGain,
    Multiplexer,
    TrajectoryLinearSystem,
)
from pydrake.trajectories import PiecewisePolynomial

from ..gains import DecentralizedGains, OuterLoopGains
from .hardware import check_period
from .velocity import make_lowpass

__all__ = ["make_pd", "make_decentralized_pd", "make_integrator_gate", "integrator_enable"]

_N = 3
PD_INPUTS = ("q_ref", "qd_ref", "qdd_ref", "q", "qd")


def _check_gains(who: str, gains, decentralized: bool) -> None:
    """The two PDs' gains are in different units (1/s^2 behind the decoupler, N m/rad
    without one): either kind given to the other PD would build silently with its numbers
    read in the wrong unit."""
    if decentralized and not isinstance(gains, DecentralizedGains):
        raise ValueError(f"{who}: gains must be DecentralizedGains (App. J, kp [N m/rad], kd "
                         f"[N m s/rad]), got {type(gains).__name__}; OuterLoopGains [1/s^2] "
                         f"are make_pd's, behind a decoupler")
    if not decentralized and (isinstance(gains, DecentralizedGains)
                              or not all(hasattr(gains, a) for a in ("kp", "kd", "wd_hz"))):
        raise ValueError(f"{who}: gains must be OuterLoopGains (or an arm's ArmGains: kp = "
                         f"wd^2 [1/s^2], kd = 2 zeta wd [1/s]), got {type(gains).__name__}"
                         + ("; DecentralizedGains [N m/rad] are make_decentralized_pd's"
                            if isinstance(gains, DecentralizedGains) else ""))


def integrator_enable(motion, period: float, *, t_end: float | None = None):
    """Piecewise-constant per-joint enable (1.0 while the commanded velocity is zero).

    Returns (breaks [s], values (len(breaks), 3)) sampled on the servo grid of ``motion``.
    """
    T = check_period(period)
    horizon = (motion.duration + getattr(motion, "t_start", 0.0) + 1.0) if t_end is None \
        else t_end
    t = np.arange(0.0, horizon + T, T)
    _, qd, _ = motion.evaluate(t)
    # "zero" up to round-off: a servo-grid profile's end time carries one ulp of rounding
    scale = max(float(np.max(np.abs(qd))), 1.0)
    enable = (np.abs(qd) <= 1e-12 * scale).astype(float)
    keep = np.r_[True, np.any(np.diff(enable, axis=0) != 0, axis=1)]
    return t[keep], enable[keep]


def make_integrator_gate(motion, period: float, *, name: str = "integrator_gate"):
    """Gated position error g = enable(t) * (q_ref - q) for the static integrator (Table 6.1).

    ``enable`` is 1 per joint while that joint's commanded velocity is zero (a
    zero-state ``TrajectoryLinearSystem``, C++). Ports: inputs ``q_ref``, ``q`` [rad];
    output ``error_gated`` [rad].
    """
    T = check_period(period)
    breaks, values = integrator_enable(motion, T)
    if breaks.size == 1:
        breaks = np.r_[breaks, breaks[0] + T]
        values = np.vstack([values, values])
    brk = np.r_[breaks, breaks[-1] + T].tolist()
    mats = [np.hstack([np.diag(v), -np.diag(v)]) for v in values]
    D = PiecewisePolynomial.ZeroOrderHold(brk, mats + [mats[-1]])
    zero = PiecewisePolynomial(np.zeros((0, 0)))
    gate = TrajectoryLinearSystem(zero, PiecewisePolynomial(np.zeros((0, 2 * _N))),
                                  PiecewisePolynomial(np.zeros((_N, 0))), D, T)
    b = DiagramBuilder()
    b.AddNamedSystem("gate", gate)
    mux = b.AddNamedSystem("inputs", Multiplexer([_N, _N]))
    b.Connect(mux.get_output_port(0), gate.get_input_port(0))
    b.ExportInput(mux.get_input_port(0), "q_ref")
    b.ExportInput(mux.get_input_port(1), "q")
    b.ExportOutput(gate.get_output_port(0), "error_gated")
    diagram = b.Build()
    diagram.set_name(name)
    return diagram


def make_pd(gains: OuterLoopGains, period: float, *, name: str = "pd") -> Diagram:
    """Discrete PD with acceleration feed-forward (eqs. 3.3, 4.4, 5.2).

    Ports (size 3 each; n for an arm's ArmGains of n joints, which have no integrator and
    no feedback lowpass): inputs ``q_ref`` [rad], ``qd_ref`` [rad/s], ``qdd_ref`` [rad/s^2],
    ``q`` (position feedback [rad]), ``qd`` (velocity feedback [rad/s]) and, when
    ``gains.ki`` is non-zero, ``error_gated`` (from :func:`make_integrator_gate`); output
    ``u`` [rad/s^2], the decoupler's input:

        u = qdd_ref + LP( kp (q_ref - q) + kd (qd_ref - qd) + ki x )

    The static integrator is backward Euler (eq. 5.3), x[n] = x[n-1] + T g[n]. LP is the
    second-order Tustin lowpass when ``gains.lowpass_on == "feedback"`` (PD + lowpass; the
    120 Hz filters of ch. 6), identity otherwise: it filters the feedback only, so the
    acceleration feed-forward keeps its timing.

    ``gains`` of another kind (App. J's DecentralizedGains, in torque units) are a
    ValueError naming it.
    """
    _check_gains("make_pd", gains, decentralized=False)
    T = check_period(period)
    kp, kd = gains.kp, gains.kd
    n = len(kp)
    ki = getattr(gains, "ki", None)              # an arm's ArmGains has no integrator
    eye = np.eye(n)
    b = DiagramBuilder()
    mux = b.AddNamedSystem("inputs", Multiplexer([n] * 5))
    for k, port in enumerate(PD_INPUTS):
        b.ExportInput(mux.get_input_port(k), port)
    law = b.AddNamedSystem("pd_law", MatrixGain(np.hstack(
        [np.diag(kp), np.diag(kd), 0 * eye, -np.diag(kp), -np.diag(kd)])))
    b.Connect(mux.get_output_port(0), law.get_input_port(0))
    fb = law.get_output_port(0)
    if ki is not None and np.any(np.array(ki) > 0):
        ki = np.diag(ki)
        # x[n] = x[n-1] + T g[n]; y = ki x[n] = ki (x[n-1] + T g[n])
        integ = b.AddNamedSystem("static_integrator", LinearSystem(eye, T * eye, ki, T * ki, T))
        b.ExportInput(integ.get_input_port(0), "error_gated")
        total = b.AddNamedSystem("pd_plus_integral", Adder(2, n))
        b.Connect(fb, total.get_input_port(0))
        b.Connect(integ.get_output_port(0), total.get_input_port(1))
        fb = total.get_output_port(0)
    if gains.lowpass_hz is not None and getattr(gains, "lowpass_on", None) == "feedback":
        lp = b.AddSystem(make_lowpass(gains.lowpass_hz, gains.lowpass_damping, T,
                                      name="feedback_lowpass", port="u", n=n))
        b.Connect(fb, lp.get_input_port(0))
        fb = lp.get_output_port(0)
    ff = b.AddNamedSystem("feedforward", MatrixGain(np.hstack(
        [0 * eye, 0 * eye, eye, 0 * eye, 0 * eye])))
    b.Connect(mux.get_output_port(0), ff.get_input_port(0))
    total = b.AddNamedSystem("command", Adder(2, n))
    b.Connect(ff.get_output_port(0), total.get_input_port(0))
    b.Connect(fb, total.get_input_port(1))
    b.ExportOutput(total.get_output_port(0), "u")
    diagram = b.Build()
    diagram.set_name(name)
    return diagram


def make_decentralized_pd(gains: DecentralizedGains, period: float, *,
                          name: str = "pd") -> Diagram:
    """App. J: independent joint PDs in torque units, tau = Kp e + Kd de/dt (+ lowpass).

    Ports: inputs ``q_ref``, ``qd_ref``, ``qdd_ref`` (unused, kept for a uniform interface),
    ``q``, ``qd``; output ``tau`` [N m]. ``gains`` other than DecentralizedGains (the
    decoupled loop's OuterLoopGains, in 1/s^2) are a ValueError naming them.
    """
    _check_gains("make_decentralized_pd", gains, decentralized=True)
    T = check_period(period)
    eye = np.eye(_N)
    b = DiagramBuilder()
    mux = b.AddNamedSystem("inputs", Multiplexer([_N] * 5))
    for k, port in enumerate(PD_INPUTS):
        b.ExportInput(mux.get_input_port(k), port)
    kp, kd = np.diag(gains.kp), np.diag(gains.kd)
    law = b.AddNamedSystem("pd_law", MatrixGain(np.hstack([kp, kd, 0 * eye, -kp, -kd])))
    b.Connect(mux.get_output_port(0), law.get_input_port(0))
    out = law.get_output_port(0)
    if gains.lowpass_hz is not None:
        lp = b.AddSystem(make_lowpass(gains.lowpass_hz, gains.lowpass_damping, T,
                                      name="output_lowpass", port="tau"))
        b.Connect(out, lp.get_input_port(0))
        out = lp.get_output_port(0)
    b.ExportOutput(out, "tau")
    diagram = b.Build()
    diagram.set_name(name)
    return diagram
