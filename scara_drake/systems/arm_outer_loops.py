"""Every outer loop of the SCARA for an arm read from a file (issue 23; ch. 4, sec. 5.2).

The SCARA's outer loops (:mod:`scara_drake.outer_loops`) are wired from the blocks of
:mod:`scara_drake.systems.velocity` and :mod:`scara_drake.systems.pd`; here the same blocks,
sized to the arm's n joints, and their joint-loop maths:

* :func:`wire_arm_outer_loop` -- adds ``differentiator`` (eq. 5.1), ``lowpass`` (the
  Tustin second-order lowpass on the raw velocity, eqs. 5.4-5.7: "pd_lowpass"),
  ``observer`` (eq. 4.8) and ``corrector`` (eqs. 4.11-4.15: "observer_corrector") and
  ``pd`` (eq. 5.2, u = qdd_ref + kp (q_ref - q_fb) + kd (qd_ref - qd_fb)) to a builder;
  the outer loop "pd" keeps :func:`scara_drake.systems.arm_blocks.make_arm_pd`;
* :func:`controller_model` -- one joint's controller from the measured q to u (references
  at zero), derived by hand as a discrete state space (module comments) from the blocks'
  own coefficient models (:func:`~scara_drake.systems.velocity.observer_discrete`, the
  Tustin lowpasses): the analysis's C(z), L = -C P;
* :func:`structure_sensitivity_peak_db` and :func:`tuned_gains` -- the default gains of an
  outer loop: the filter frequencies at a fixed ratio to wd (:data:`FILTER_RATIOS`), one
  wd for every joint, the largest whose sampled-data sensitivity peak on the rigid,
  perfectly decoupled joint (1/s^2 behind the hold and the delay) is 6 dB (App. I's rule).

The ratios are stated rules, not the SCARA's Table I numbers: with every frequency a
multiple of wd the continuous loop's shape does not depend on wd, so only the sampling
(the hold, the delay, the Tustin warping) raises the peak as wd grows and the bisection in
wd is well posed. "decentralized" (App. J) is refused for an arm: without the decoupler its
joints see M_jj(q) and gravity uncompensated (an arm under gravity sags by g/kp), so no
rule on the decoupled joint sets its gains.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache
from typing import Any

import numpy as np
from pydrake.systems.framework import DiagramBuilder, OutputPort

from ..lti.hold import sampled_plant
from ..lti.model import LinearModel
from .arm_blocks import (
    ArmGains,
    ArmHardware,
    check_rule,
    equal_bandwidth_gains,
    largest_wd_meeting,
)
from .hardware import check_period
from .pd import make_pd
from .velocity import (
    corrector_model,
    make_corrector,
    make_differentiator,
    make_lowpass,
    make_observer,
    observer_discrete,
    second_order_lowpass,
)

__all__ = ["ARM_OUTER_LOOPS", "DEFAULT_DAMPING", "FILTER_RATIOS", "check_gains",
           "check_gains_stable", "check_outer_loop", "closed_loop_poles", "controller_model",
           "default_gains", "gains_at",
           "joint_controller", "structure_sensitivity_peak_db", "tuned_gains",
           "wire_arm_outer_loop"]

#: The outer loops an arm's loop has (the SCARA's OUTER_LOOPS less "decentralized").
ARM_OUTER_LOOPS = ("pd", "pd_lowpass", "observer_corrector")
#: The default filter frequencies as multiples of the PD's wd [Hz/Hz]: the lowpass at
#: 8 wd (Table I's pd_lowpass has 3.2-4.5 wd, whose loop alone already peaks above 6 dB
#: with zeta = 1: measured at wd = 0.5 Hz, nearly continuous, 7.8 dB at 4 wd, 3.3 dB at
#: 8 wd), the observer at 2 wd (4.0 dB there) and the corrector at half the observer (the
#: SCARA's assumption, gains.REPORT_GAINS).
FILTER_RATIOS = {"lowpass_hz": 8.0, "observer_hz": 2.0, "corrector_hz": 1.0}
#: The filters' default damping: 0.7 lowpass (Table I), 1 observer (eq. 4.8's xi_o),
#: 1/sqrt 2 corrector (eq. 4.12's xi_c).
DEFAULT_DAMPING = {"lowpass_damping": 0.7, "observer_damping": 1.0,
                   "corrector_damping": 1.0 / math.sqrt(2.0)}


def check_outer_loop(outer_loop: Any) -> str:
    """``outer_loop`` if an arm's loop has it, else ValueError naming it (a wiring function
    of the SCARA's ``build_closed_loop`` by its ``__name__``)."""
    if outer_loop == "decentralized":
        raise ValueError("outer_loop='decentralized': App. J's torque-unit PDs leave an arm's "
                         "M(q) and gravity uncompensated; an arm's loop has "
                         f"{', '.join(ARM_OUTER_LOOPS)}")
    if callable(outer_loop):                 # the words of analysis.open_loop's refusal
        name = getattr(outer_loop, "__name__", None) or type(outer_loop).__name__
        raise ValueError(f"outer_loop {name!r}: a wiring function's loop is the SCARA's "
                         "(3 joints behind its decoupler); an Arm's loop takes outer_loop "
                         "'pd', 'pd_lowpass' or 'observer_corrector'")
    if outer_loop not in ARM_OUTER_LOOPS:
        raise ValueError(f"outer_loop must be one of {ARM_OUTER_LOOPS} for an arm, got "
                         f"{outer_loop!r}")
    return str(outer_loop)


def _tustin(model: LinearModel, T: float) -> LinearModel:
    return model.c2d(T, method="tustin")


def controller_model(outer_loop: str, kp: float, kd: float, period: float, *,
                     lowpass: tuple[float, float] | None = None,
                     observer: tuple[float, float] | None = None,
                     corrector: tuple[float, float] | None = None,
                     velocity: bool = False) -> LinearModel:
    """One joint's outer loop from the measured q [rad] to u [rad/s^2], references at zero
    (``u = C(z) q``; the open loop is L = -C P). ``lowpass``, ``observer``, ``corrector``:
    (frequency [Hz], damping) of the structure's filters. ``velocity``: a second output,
    the velocity qd_fb the PD and the decoupler read (the backward difference, its lowpass,
    the substitute v_s), which carries the decoupler's b qd_fb of a damped file.

    pd (eq. 5.2): state m = q[n-1]; u = -kp q - kd (q - m) / T.
    pd_lowpass: + the Tustin lowpass (Al, Bl, Cl, Dl) on qd_raw = (q - m) / T;
    u = -kp q - kd qd_lp.
    observer_corrector: observer x+ = Ao x + Lo q + G u (outputs x = [q_o, v_o]), corrector
    (Ac, Bc, Cc, Dc) on r = q - q_o giving [theta_c, dtheta_c]; y_s = x + Cc xc + Dc r,
    u = -K y_s, K = [kp, kd]; eliminating u gives the state space below.
    """
    T = check_period(period)
    if outer_loop == "pd":
        return _with_velocity(LinearModel(np.zeros((1, 1)), np.ones((1, 1)),
                                          np.array([[kd / T]]), np.array([[-kp - kd / T]]),
                                          dt=T), np.array([[-1.0 / T]]),
                              np.array([[1.0 / T]]), velocity)
    if outer_loop == "pd_lowpass":
        if lowpass is None:
            raise ValueError("outer_loop='pd_lowpass' needs the lowpass (freq, damping)")
        lp = _tustin(second_order_lowpass(*lowpass).select(outputs=[0]), T)
        Al, Bl, Cl, Dl = lp.A, lp.B, lp.C, float(lp.D[0, 0])
        A = np.block([[np.zeros((1, 1)), np.zeros((1, 2))], [-Bl / T, Al]])
        B = np.vstack([np.ones((1, 1)), Bl / T])
        C = np.hstack([np.array([[kd * Dl / T]]), -kd * Cl])
        return _with_velocity(LinearModel(A, B, C, np.array([[-kp - kd * Dl / T]]), dt=T),
                              np.hstack([np.array([[-Dl / T]]), Cl]),
                              np.array([[Dl / T]]), velocity)
    if outer_loop == "observer_corrector":
        if observer is None or corrector is None:
            raise ValueError("outer_loop='observer_corrector' needs the observer and the "
                             "corrector (freq, damping)")
        ob = observer_discrete(observer[0], observer[1], T)
        Ao, Lo, G = ob.A, ob.B[:, :1], ob.B[:, 1:]
        co = _tustin(corrector_model(*corrector), T)
        Ac, Bc, Cc, Dc = co.A, co.B, co.C, co.D
        K = np.array([[kp, kd]])
        e1 = np.array([[1.0, 0.0]])
        Mx = np.eye(2) - Dc @ e1                   # y_s = Mx x + Cc xc + Dc q
        A = np.block([[Ao - G @ K @ Mx, -G @ K @ Cc], [-Bc @ e1, Ac]])
        B = np.vstack([Lo - G @ K @ Dc, Bc])
        C = -K @ np.hstack([Mx, Cc])
        e2 = np.array([[0.0, 1.0]])                # v_s = e2 y_s
        return _with_velocity(LinearModel(A, B, C, -K @ Dc, dt=T),
                              e2 @ np.hstack([Mx, Cc]), e2 @ Dc, velocity)
    raise ValueError(f"outer_loop must be one of {ARM_OUTER_LOOPS}, got {outer_loop!r}")


def _with_velocity(model: LinearModel, Cv: np.ndarray, Dv: np.ndarray,
                   velocity: bool) -> LinearModel:
    """``model`` (q -> u), with the velocity output rows (Cv, Dv) below u if asked."""
    if not velocity:
        return model
    return LinearModel(model.A, model.B, np.vstack([model.C, Cv]),
                       np.vstack([model.D, Dv]), dt=model.dt)


def _filters(outer_loop: str, wd_hz: float) -> dict[str, tuple[float, float]]:
    """The default filters at wd_hz (:data:`FILTER_RATIOS`, :data:`DEFAULT_DAMPING`)."""
    out = {}
    for name in {"pd": (), "pd_lowpass": ("lowpass",),
                 "observer_corrector": ("observer", "corrector")}[outer_loop]:
        out[name] = (FILTER_RATIOS[f"{name}_hz"] * wd_hz, DEFAULT_DAMPING[f"{name}_damping"])
    return out


def _double_integrator(period: float, delay_s: float) -> LinearModel:
    return sampled_plant(LinearModel(np.array([[0.0, 1.0], [0.0, 0.0]]),
                                     np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]]),
                                     np.zeros((1, 1))), period, delay_s)


def closed_loop_poles(P: LinearModel, C: LinearModel) -> np.ndarray:
    """Poles of the loop u = C y, y = P u (P strictly proper: D = 0, sampled before u)."""
    A = np.block([[P.A + P.B @ C.D @ P.C, P.B @ C.C], [C.B @ P.C, C.A]])
    return np.linalg.eigvals(A)


def structure_sensitivity_peak_db(outer_loop: str, wd_hz: float, *, zeta: float = 1.0,
                                  period: float = 1e-3, delay_s: float = 0.0,
                                  n_freqs: int = 2000) -> float:
    """The sampled-data sensitivity peak [dB] of ``outer_loop`` with its default filters
    at wd_hz on 1/s^2 behind the hold and the delay; +inf when the loop is unstable."""
    T = check_period(period)
    wd = 2.0 * math.pi * wd_hz
    P = _double_integrator(T, delay_s)
    C = controller_model(outer_loop, wd * wd, 2.0 * zeta * wd, T, **_filters(outer_loop, wd_hz))
    if np.max(np.abs(closed_loop_poles(P, C))) >= 1.0:
        return math.inf
    f = np.geomspace(0.01, 0.4999 / T, n_freqs)
    L = -C.frf(f)[:, 0, 0] * P.frf(f)[:, 0, 0]
    return float(20.0 * np.log10(np.max(np.abs(1.0 / (1.0 + L)))))


@lru_cache(maxsize=64)
def tuned_gains(outer_loop: str, n_joints: int, period: float, delay_s: float, *,
                limit_db: float = 6.0, zeta: float = 1.0) -> dict[str, Any]:
    """The default gains of ``outer_loop`` as ArmGains' fields: one wd for every joint, the
    largest whose :func:`structure_sensitivity_peak_db` is ``limit_db`` (bisection in log
    wd on [0.1, 500] Hz, the upper bound doubled while it still meets the rule: a servo of
    about 9 kHz and up), the filters at :data:`FILTER_RATIOS` of it."""
    check_outer_loop(outer_loop)
    def ok(log_wd: float) -> bool:
        return structure_sensitivity_peak_db(outer_loop, math.exp(log_wd), zeta=zeta,
                                             period=period, delay_s=delay_s) <= limit_db

    rule = f"{limit_db} dB rule with outer_loop={outer_loop!r}"
    wd = largest_wd_meeting(ok, f"{rule} at {1.0 / period:g} Hz", rule)
    n = int(n_joints)
    fields: dict[str, Any] = {"wd_hz": (wd,) * n, "zeta": (float(zeta),) * n}
    for name, (f, d) in _filters(outer_loop, wd).items():
        fields[f"{name}_hz"] = (f,) * n
        fields[f"{name}_damping"] = (d,) * n
    return fields


def default_gains(outer_loop: str, n_joints: int, hardware: ArmHardware | None = None, *,
                  limit_db: float = 6.0, zeta: float = 1.0) -> ArmGains:
    """The default ArmGains of ``outer_loop`` on ``hardware`` (default ArmHardware): "pd"
    :func:`~scara_drake.systems.arm_blocks.equal_bandwidth_gains`; the others
    :func:`tuned_gains` (the filters at :data:`FILTER_RATIOS` of wd, wd by the 6 dB rule)."""
    check_outer_loop(outer_loop)
    check_rule(zeta, limit_db)
    hw = ArmHardware() if hardware is None else hardware
    if outer_loop == "pd":
        return equal_bandwidth_gains(n_joints, hw, limit_db=limit_db, zeta=zeta)
    if int(n_joints) != n_joints or n_joints < 1:
        raise ValueError(f"n_joints must be a positive integer, got {n_joints!r}")
    return ArmGains(**tuned_gains(outer_loop, int(n_joints), hw.period, float(hw.delay_s),
                                  limit_db=float(limit_db), zeta=float(zeta)))


def gains_at(outer_loop: str, wd_hz: float, n_joints: int, *, zeta: float = 1.0) -> ArmGains:
    """ArmGains of ``outer_loop`` at one given wd for every joint, its filters by the rule
    (:data:`FILTER_RATIOS`, :data:`DEFAULT_DAMPING`): what ``--wd-hz`` sets for an arm."""
    check_outer_loop(outer_loop)
    wd = float(wd_hz)
    if not (math.isfinite(wd) and wd > 0):
        raise ValueError(f"wd_hz must be positive, got {wd_hz!r}")
    n = int(n_joints)
    fields: dict[str, Any] = {}
    for name, (f, d) in _filters(outer_loop, wd).items():
        fields[f"{name}_hz"], fields[f"{name}_damping"] = (f,) * n, (d,) * n
    return ArmGains((wd,) * n, (float(zeta),) * n, **fields)


#: The filters each outer loop needs set in its ArmGains.
_NEEDS = {"pd": (), "pd_lowpass": ("lowpass_hz",),
          "observer_corrector": ("observer_hz", "corrector_hz")}


def check_gains(outer_loop: str, gains: Any, n_joints: int) -> ArmGains:
    """``gains`` if they are ArmGains of n joints with the filters ``outer_loop`` needs;
    ValueError naming what is wrong otherwise."""
    check_outer_loop(outer_loop)
    if not isinstance(gains, ArmGains) or gains.num_joints != n_joints:
        raise ValueError(f"gains must be ArmGains of {n_joints} joints or None, got {gains!r}")
    for name in _NEEDS[outer_loop]:
        if getattr(gains, name) is None:
            raise ValueError(f"outer_loop={outer_loop!r} needs gains.{name} (ArmGains), got "
                             f"None")
    return gains


def _joint_model(outer_loop: str, gains: ArmGains, j: int, period: float,
                 velocity: bool = False) -> LinearModel:
    """Joint j's :func:`controller_model` from ``gains``."""
    filt = {name: (getattr(gains, f"{name}_hz")[j], getattr(gains, f"{name}_damping")[j])
            for name in ("lowpass", "observer", "corrector")
            if getattr(gains, f"{name}_hz") is not None}
    return controller_model(outer_loop, float(gains.kp[j]), float(gains.kd[j]), period,
                            velocity=velocity,
                            **{k: v for k, v in filt.items() if k in _filters(outer_loop, 1.0)})


def check_gains_stable(outer_loop: str, gains: ArmGains, *, period: float,
                       delay_s: float, joint_names: Sequence[str] | None = None) -> None:
    """ValueError if a joint's loop of ``outer_loop`` with ``gains`` is unstable on the
    double integrator that a perfect model leaves (1/s^2 behind the hold and the delay):
    such gains are bad input, refused before a run (a model error can still destabilise a
    loop these gains keep stable: that a run shows)."""
    P = _double_integrator(float(period), float(delay_s))
    for j in range(gains.num_joints):
        r = float(np.max(np.abs(closed_loop_poles(P, _joint_model(outer_loop, gains, j,
                                                                  period)))))
        if r >= 1.0:
            name = joint_names[j] if joint_names is not None else f"joint {j}"
            filt = "".join(f", {f}_hz = {float(getattr(gains, f'{f}_hz')[j]):.6g}"
                           for f in ("lowpass", "observer", "corrector")
                           if getattr(gains, f"{f}_hz") is not None)
            raise ValueError(
                f"unstable gains: outer_loop={outer_loop!r} with {name}'s wd_hz = "
                f"{gains.wd_hz[j]:g}, zeta = {gains.zeta[j]:g} (kp = {float(gains.kp[j]):.6g} "
                f"1/s^2, kd = {float(gains.kd[j]):.6g} 1/s{filt}; {1.0 / period:g} Hz "
                f"servo, delay {delay_s * 1e3:g} ms): its loop on the perfectly decoupled "
                f"plant (1/s^2 behind the hold and the delay) has a pole at |z| = {r:.6g} "
                ">= 1; lower the gains (gains=None gives the largest meeting the 6 dB rule)")


def joint_controller(outer_loop: str, gains: ArmGains, period: float, *,
                     velocity: bool = False) -> LinearModel:
    """The block-diagonal controller of every joint, q (n) -> u (n), references at zero
    (:func:`controller_model` per joint); ``velocity``: outputs [u (n); qd_fb (n)]."""
    import scipy.linalg
    n = gains.num_joints
    models = [_joint_model(outer_loop, gains, j, period, velocity) for j in range(n)]
    A, B, C, D = (scipy.linalg.block_diag(*[getattr(m, x) for m in models]) for x in "ABCD")
    if velocity:                         # rows joint by joint [u_j, w_j] -> [u; w]
        order = np.r_[np.arange(0, 2 * n, 2), np.arange(1, 2 * n, 2)]
        C, D = C[order], D[order]
    return LinearModel(A, B, C, D, dt=float(period))


def wire_arm_outer_loop(builder: DiagramBuilder, *, outer_loop: str, gains: Any,
                        period: float, q_meas: OutputPort, q_ref: OutputPort,
                        qd_ref: OutputPort, qdd_ref: OutputPort) -> dict[str, OutputPort]:
    """Add the named blocks of "pd_lowpass" or "observer_corrector" for n joints (module
    docstring) and connect them. Returns the ports u, q_fb, qd_fb and the named signals
    (qd_raw, qd_lowpass; q_observed, qd_observed, q_substitute, qd_substitute)."""
    n, T = gains.num_joints, check_period(period)
    sig: dict[str, OutputPort] = {}
    diff = builder.AddSystem(make_differentiator(T, n=n))
    builder.Connect(q_meas, diff.GetInputPort("q"))
    sig["qd_raw"] = diff.GetOutputPort("qd")
    q_fb, qd_fb = q_meas, sig["qd_raw"]
    pd = builder.AddSystem(make_pd(gains, T))
    for port, src in (("q_ref", q_ref), ("qd_ref", qd_ref), ("qdd_ref", qdd_ref)):
        builder.Connect(src, pd.GetInputPort(port))
    if outer_loop == "pd_lowpass":
        lp = builder.AddSystem(make_lowpass(gains.lowpass_hz, gains.lowpass_damping, T, n=n))
        builder.Connect(sig["qd_raw"], lp.get_input_port(0))
        sig["qd_lowpass"] = qd_fb = lp.get_output_port(0)
    elif outer_loop == "observer_corrector":
        obs = builder.AddSystem(make_observer(gains.observer_hz, gains.observer_damping, T,
                                              n=n))
        cor = builder.AddSystem(make_corrector(gains.corrector_hz, gains.corrector_damping, T,
                                               n=n))
        builder.Connect(q_meas, obs.GetInputPort("q"))
        builder.Connect(pd.GetOutputPort("u"), obs.GetInputPort("u"))
        builder.Connect(q_meas, cor.GetInputPort("q"))
        for port in ("q_observed", "qd_observed"):
            builder.Connect(obs.GetOutputPort(port), cor.GetInputPort(port))
            sig[port] = obs.GetOutputPort(port)
        q_fb, qd_fb = cor.GetOutputPort("q_substitute"), cor.GetOutputPort("qd_substitute")
        sig.update(q_substitute=q_fb, qd_substitute=qd_fb)
    else:
        raise ValueError(f"wire_arm_outer_loop wires pd_lowpass or observer_corrector, got "
                         f"{outer_loop!r}")
    builder.Connect(q_fb, pd.GetInputPort("q"))
    builder.Connect(qd_fb, pd.GetInputPort("qd"))
    sig.update(u=pd.GetOutputPort("u"), q_fb=q_fb, qd_fb=qd_fb)
    return sig
