"""Outer-loop PD controllers (report eqs. 3.3, 4.4, 5.2, 5.3; Tables 6.1, J.1).

:func:`make_pd` -- PD by pole placement with acceleration feed-forward on the decoupled plant:
u = qdd_ref + Kp (q_ref - q) + Kd (qd_ref - qd), qd from a velocity source (the raw backward
difference of eq. 5.1 for plain PD, so Kd acts on the backward-difference derivative of eq.
5.2), plus the static integrator of Table 6.1 (backward Euler, eq. 5.3) switched on per joint
while that joint's commanded velocity is zero, and an optional second-order Tustin lowpass on
u (the 120 Hz filters of ch. 6).

:func:`make_decentralized_pd` -- App. J: a PD per joint in torque units, no decoupler.

Everything is built from Drake's C++ systems (MatrixGain, TrajectoryLinearSystem,
LinearSystem), so the blocks convert to AutoDiffXd.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Adder, MatrixGain, Multiplexer, TrajectoryLinearSystem
from pydrake.trajectories import PiecewisePolynomial

from ..gains import DecentralizedGains, OuterLoopGains
from .hardware import check_period
from .velocity import make_lowpass

__all__ = ["make_pd", "make_decentralized_pd", "integrator_enable"]

_N = 3
PD_INPUTS = ("q_ref", "qd_ref", "qdd_ref", "q", "qd")


def integrator_enable(motion, period: float, *, t_end: float | None = None):
    """Piecewise-constant per-joint enable (1.0 while the commanded velocity is zero).

    Returns (breaks [s], values (len(breaks), 3)) sampled on the servo grid of ``motion``.
    """
    T = check_period(period)
    horizon = (motion.duration + getattr(motion, "t_start", 0.0) + 1.0) if t_end is None \
        else t_end
    t = np.arange(0.0, horizon + T, T)
    _, qd, _ = motion.evaluate(t)
    enable = (np.abs(qd) == 0.0).astype(float)
    keep = np.r_[True, np.any(np.diff(enable, axis=0) != 0, axis=1)]
    return t[keep], enable[keep]


def _enable_trajectories(motion, period: float):
    breaks, values = integrator_enable(motion, period)
    if breaks.size == 1:
        breaks = np.r_[breaks, breaks[0] + period]
        values = np.vstack([values, values])
    T = period
    B = [T * np.diag(v) for v in values]
    # ZeroOrderHold needs one more break than samples.
    brk = np.r_[breaks, breaks[-1] + period]
    mats = B + [B[-1]]
    return PiecewisePolynomial.ZeroOrderHold(brk.tolist(), mats)


def make_pd(gains: OuterLoopGains, period: float, *, motion=None,
            name: str = "pd") -> Diagram:
    """Discrete PD with acceleration feed-forward (eqs. 3.3, 4.4, 5.2).

    Ports (size 3 each): inputs ``q_ref`` [rad], ``qd_ref`` [rad/s], ``qdd_ref`` [rad/s^2],
    ``q`` (position feedback [rad]), ``qd`` (velocity feedback [rad/s]); output ``u``
    [rad/s^2], the decoupler's input. The static integrator (``gains.ki`` non-zero) needs
    ``motion`` to know when the commanded velocity is zero.
    """
    T = check_period(period)
    kp, kd = gains.kp, gains.kd
    eye = np.eye(_N)
    b = DiagramBuilder()
    mux = b.AddNamedSystem("inputs", Multiplexer([_N] * 5))
    for k, port in enumerate(PD_INPUTS):
        b.ExportInput(mux.get_input_port(k), port)
    law = b.AddNamedSystem("pd_law", MatrixGain(np.hstack(
        [np.diag(kp), np.diag(kd), eye, -np.diag(kp), -np.diag(kd)])))
    b.Connect(mux.get_output_port(0), law.get_input_port(0))
    out = law.get_output_port(0)
    if np.any(np.array(gains.ki) > 0):
        if motion is None:
            raise ValueError("the static integrator (ki > 0) needs the motion, to switch it on "
                             "when the commanded velocity is zero")
        error = b.AddNamedSystem("position_error", MatrixGain(np.hstack(
            [eye, 0 * eye, 0 * eye, -eye, 0 * eye])))
        b.Connect(mux.get_output_port(0), error.get_input_port(0))
        pp_B = _enable_trajectories(motion, T)
        # backward Euler (eq. 5.3): x[n] = x[n-1] + T e[n] when enabled; output x[n]
        integ = b.AddNamedSystem("static_integrator", TrajectoryLinearSystem(
            PiecewisePolynomial(eye), pp_B, PiecewisePolynomial(eye), pp_B, T))
        b.Connect(error.get_output_port(0), integ.get_input_port(0))
        ki = b.AddNamedSystem("integral_gain", MatrixGain(np.diag(gains.ki)))
        b.Connect(integ.get_output_port(0), ki.get_input_port(0))
        total = b.AddNamedSystem("pd_plus_integral", Adder(2, _N))
        b.Connect(out, total.get_input_port(0))
        b.Connect(ki.get_output_port(0), total.get_input_port(1))
        out = total.get_output_port(0)
    if gains.lowpass_hz is not None and gains.lowpass_on == "output":
        lp = b.AddSystem(make_lowpass(gains.lowpass_hz, gains.lowpass_damping, T,
                                      name="output_lowpass", port="u"))
        b.Connect(out, lp.get_input_port(0))
        out = lp.get_output_port(0)
    b.ExportOutput(out, "u")
    diagram = b.Build()
    diagram.set_name(name)
    return diagram


def make_decentralized_pd(gains: DecentralizedGains, period: float, *,
                          name: str = "pd") -> Diagram:
    """App. J: independent joint PDs in torque units, tau = Kp e + Kd de/dt (+ lowpass).

    Ports: inputs ``q_ref``, ``qd_ref``, ``qdd_ref`` (unused, kept for a uniform interface),
    ``q``, ``qd``; output ``tau`` [N m].
    """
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
