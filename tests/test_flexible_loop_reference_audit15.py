"""Audit 15: the closed loop WITH flexible modes (build_closed_loop's default) in the time
domain against an independent reference (tests/reference_loop.py): audit 9's RK4
sampled-data loop plus modal states of our own, each mode k of joint i the oscillator
eta'' + 2 zeta w eta' + w^2 eta = (c_k / J_i) tau_i under the held (applied) torque,
advanced by its closed-form solution and added to joint i's encoder reading at nT - Tc
(flexible.py's module docstring, make_flexible, make_delay).

A FlexibleModel of our own (two modes a joint off the defaults: 47 / 52 / 61 Hz, zeta 0.05,
c -0.2 and 150 / 160 / 170 Hz, zeta 0.02, c +0.3, reference inertias 1.2 / 0.35 / 0.025
kg m^2), plant R1 = 0.24, R2 = 0.19 m with a payload, a model with a 5 % corner.

Agreement: 1e-13 rad without computation delay (round-off of the two integrations); with
Tc > 0 the rigid read-back's documented extrapolation (Tc^3 / 6 |jerk|) is the whole
difference: 7e-9 rad at Tc = 0.37 ms / 1 kHz, 3.4e-7 rad at 1.3 ms / 500 Hz (audit 9's
bound, scaling with Tc^3), while the deflection the library adds, replayed through our
modes from the library's own logged torque, agrees to 2e-16 rad at any Tc (the flexible
block is exact for the held torque). The modes move the reading by 1e-4 - 1.5e-4 rad,
three orders above the worst agreement.

The calibrated twin (calibration.twin_options() without its joint friction: plant blend,
decoupler model, fitted flexible modes, the amplifier's Ktau2dac) on Table 6.4 motion 4
with FINAL_GAINS, whose static integrator (gated per joint at rest: the shoulder and the
wrist all along) moves the error by up to 1.7e-4 rad: 2.2e-10 rad at the default Tc
(the Tc^3 term), 3.9e-14 rad at Tc = 0, every count equal with the encoder and the DAC.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from reference_loop import Setup, mode_step, simulate_reference, trapezoid

from scara_drake import (
    FINAL_GAINS,
    MoveSequence,
    PointToPoint,
    ScaraParameters,
    build_closed_loop,
    simulate,
)
from scara_drake.calibration import twin_options
from scara_drake.gains import OuterLoopGains
from scara_drake.parameters import REVOLUTE_JOINTS
from scara_drake.studies.time_domain import motion
from scara_drake.systems.flexible import FlexibleMode, FlexibleModel

NOMINAL = ScaraParameters.nominal()
ARM = NOMINAL.replace(R1=0.24, R2=0.19)
CORNER = np.array([1, -1, 1, -1, 1, -1, 1, -1, 1.0])
J = {"shoulder": 1.2, "elbow": 0.35, "wrist": 0.025}
MODES = {n: (FlexibleMode(f1, 0.05, -0.2), FlexibleMode(f2, 0.02, 0.3))
         for n, f1, f2 in zip(REVOLUTE_JOINTS, (47.0, 52.0, 61.0), (150.0, 160.0, 170.0),
                              strict=True)}
FLEX = FlexibleModel(modes=MODES, reference_inertia=J)
RUN = dict(integrator="runge_kutta3", accuracy=1e-11)
Q0, Q1, Q2 = [0.3, 2.0, -1.0], [1.5, 2.6, 0.2], [0.8, 1.7, -0.4]
PD = OuterLoopGains(wd_hz=(3.0, 2.0, 3.5), zeta=(0.9, 1.1, 1.0))
OC = OuterLoopGains(wd_hz=(9.0, 5.0, 10.0), observer_hz=(15.0, 9.0, 14.0),
                    corrector_hz=(5.0, 4.0, 7.0), observer_damping=(0.9, 1.0, 1.2),
                    corrector_damping=(0.7, 0.6, 0.8))


def ref_modes(model: FlexibleModel) -> tuple:
    """(joint, w [rad/s], zeta, c / J_i) per mode, from the model's numbers."""
    return tuple((j, 2 * math.pi * m.freq_hz, m.damping,
                  m.participation / model.reference_inertia[n])
                 for j, n in enumerate(REVOLUTE_JOINTS) for m in model.modes.get(n, ()))


def ref_keywords(g: OuterLoopGains) -> dict:
    if g.observer_hz is None:
        return dict(wd_hz=g.wd_hz, zeta=g.zeta)
    return dict(wd_hz=g.wd_hz, zeta=g.zeta, observer_hz=g.observer_hz,
                corrector_hz=g.corrector_hz, observer_zeta=g.observer_damping,
                corrector_zeta=g.corrector_damping)


def sequence(segments):
    """Rest-to-rest trapezoids one after the other: each holds its end until the next."""
    def f(t):
        for seg in segments:
            if t < seg.t_end:
                return seg(t)
        return segments[-1](t)
    return f


def tc_bound(tc: float) -> float:
    """Audit 9's: 1e-11 rad plus the rigid back-extrapolation's Tc^3 share."""
    return 1e-11 + 1e-6 * (tc / 1.3e-3) ** 3


def replayed_deflection(model: FlexibleModel, tau: np.ndarray, T: float, tc: float):
    """Our modes driven by a torque history held on [nT, (n+1)T), read at (n+1)T - Tc."""
    modes = ref_modes(model)
    eta = np.zeros((len(modes), 2))
    out = np.zeros_like(tau)
    for n in range(tau.shape[0] - 1):
        for k, (j, w, z, g) in enumerate(modes):
            eta[k] = mode_step(*eta[k], w, z, g * tau[n, j], T - tc)
            out[n + 1, j] += eta[k, 0]
            eta[k] = mode_step(*eta[k], w, z, g * tau[n, j], tc)
    return out


def test_mode_step_is_the_oscillators_solution():
    """The closed form against a fine RK4 of the same ODE, and its steady state."""
    w, z, f = 2 * math.pi * 47.0, 0.05, 3.0
    x = np.array([1e-3, -0.2])
    h, n = 1e-6, 2000
    for _ in range(n):
        def d(y):
            return np.array([y[1], f - 2 * z * w * y[1] - w * w * y[0]])
        k1 = d(x)
        k2 = d(x + h / 2 * k1)
        k3 = d(x + h / 2 * k2)
        k4 = d(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    e, de = mode_step(1e-3, -0.2, w, z, f, h * n)
    assert abs(e - x[0]) < 1e-15 and abs(de - x[1]) < 1e-12
    assert mode_step(0.0, 0.0, w, z, f, 50.0)[0] == pytest.approx(f / w ** 2, rel=1e-12)


CASES = {
    # outer loop, gains, rate [Hz], Tc [s], several stops, amplifier's Ktau2dac
    "pd_1kHz_no_delay": ("pd", PD, 1000.0, 0.0, False, None),
    "pd_1kHz_0.37ms_stops": ("pd", PD, 1000.0, 0.37e-3, True, (140.0, 270.0, 350.0)),
    "observer_corrector_1kHz_no_delay_stops": ("observer_corrector", OC, 1000.0, 0.0, True,
                                               (125.0, 300.0, 380.0)),
    "observer_corrector_500Hz_1.3ms": ("observer_corrector", OC, 500.0, 1.3e-3, False, None),
}


@pytest.mark.parametrize("case", list(CASES))
def test_the_flexible_loop_matches_the_reference(case):
    """The logged q (rigid + flexible as the encoder sees it) and the error equal the
    reference's within tc_bound; the deflection the library adds (q - q_true) equals our
    modes replayed from the library's logged (applied) torque to 1e-13 rad at every Tc
    (measured: 2.2e-16). Two cases drive the amplifier at a Ktau2dac != the controller's,
    so the modes see the applied torque, not the commanded one."""
    outer, g, rate, tc, stops, ka = CASES[case]
    plant, model = ARM.with_payload(0.4, 0.12), ARM.perturbed(0.05, CORNER)
    v, a = 6.0, 20.0
    if stops:
        moves = [PointToPoint(Q0, Q1, v, a), PointToPoint(Q1, Q2, v, a),
                 PointToPoint(Q2, Q0, v, a)]
        motion, dwell = MoveSequence(moves, dwell=0.05), 0.05
        segs, t0 = [], 0.0
        for p0, p1 in ((Q0, Q1), (Q1, Q2), (Q2, Q0)):
            segs.append(trapezoid(p0, p1, v, a, t_start=t0))
            t0 = segs[-1].t_end + dwell
        ref_motion, t_end = sequence(segs), segs[-1].t_end + 0.1
    else:
        motion, ref_motion = PointToPoint(Q0, Q1, v, a), trapezoid(Q0, Q1, v, a)
        t_end = 0.7
    cl = build_closed_loop(outer_loop=outer, motion=motion, plant_params=plant,
                           model_params=model, gains=g, sample_rate_hz=rate, delay_s=tc,
                           flexible=FLEX, quantize=False, dac=False, error_bound_rad=1.0,
                           ktau2dac_amplifier=ka)
    r = simulate(cl, t_end, **RUN)
    assert r.status.completed, r.status
    ref = Setup(outer, ref_motion, plant, model, T=1 / rate, tc=tc, substeps=8,
                flex=ref_modes(FLEX), ka=ka, **ref_keywords(g))
    rec: dict = {}
    t, y, e, tau = simulate_reference(ref, r.t.size, rec)
    np.testing.assert_allclose(r.t, t, rtol=0, atol=1e-12)
    assert np.all(np.abs(rec["deflection"]).max(0) > 5e-5)   # the modes are in the reading
    assert np.abs(r.q - y).max() <= tc_bound(tc)
    assert np.abs(r.error - e).max() <= tc_bound(tc)
    assert np.abs(r.signals["q_true"] - rec["q_rigid"]).max() <= tc_bound(tc)
    assert np.abs(r.signals["tau"] - tau).max() <= 1e-4 * np.abs(tau).max() + 1e-9
    own = replayed_deflection(FLEX, r.signals["tau"], 1 / rate, tc)
    assert np.abs((r.q - r.signals["q_true"]) - own).max() <= 1e-13


def _twin_run(quantize: bool, delay_s: float | None):
    """Table 6.4 motion 4 (elbow pi -> 0, 10 rad/s, 10 rad/s^2, 1 ms grid) on the calibrated
    twin without its joint friction, FINAL_GAINS (Table 6.1's counts PD, static integrator,
    120 Hz feedback lowpass), 1.5 s: the library's run and the reference's."""
    opts = {**twin_options(), "joint_friction": None}
    assert opts["joint_stiffness"] is None
    m = motion(4)
    kw = {} if delay_s is None else {"delay_s": delay_s}
    cl = build_closed_loop(outer_loop="pd", motion=m, gains=FINAL_GAINS, quantize=quantize,
                           dac=quantize, **opts, **kw)
    hw = cl.config.hardware
    r = simulate(cl, 1.5, **RUN)
    assert r.status.completed, r.status
    g = FINAL_GAINS
    ref = Setup("pd", trapezoid(m.q_start, m.q_end, 10.0, 10.0, grid=1e-3),
                opts["plant_params"], opts["model_params"], tc=hw.delay_s, kp=tuple(g.kp),
                kd=tuple(g.kd), ki=tuple(g.ki), lowpass_hz=g.lowpass_hz,
                lowpass_zeta=g.lowpass_damping, lowpass_on="feedback",
                kc=hw.ktau2dac_controller, ka=opts["ktau2dac_amplifier"],
                flex=ref_modes(opts["flexible"]), substeps=8, dac=quantize,
                quantize=2 * math.pi / hw.encoder_counts_per_rev if quantize else None)
    rec: dict = {}
    out = simulate_reference(ref, r.t.size, rec)
    np.testing.assert_allclose(r.t, out[0], rtol=0, atol=1e-12)
    return r, out, rec, opts, hw


@pytest.mark.parametrize("delay_s", [None, 0.0])
def test_the_calibrated_twin_on_motion_4_matches_the_reference(delay_s):
    """Continuous encoder and DAC: at the default Tc (0.208 ms) 2.2e-10 rad (the rigid
    read-back's Tc^3 term), at Tc = 0 3.9e-14 rad; the deflection replayed to 2e-16 rad.
    Tracking errors up to 6e-4 rad, deflections 1.1e-5 - 3.8e-5 rad."""
    r, (_, y, e, tau), rec, opts, hw = _twin_run(False, delay_s)
    assert np.all(np.abs(rec["deflection"]).max(0) > 1e-5)
    assert np.abs(e).max() > 4e-4
    bound = tc_bound(hw.delay_s)
    assert np.abs(r.q - y).max() <= bound
    assert np.abs(r.error - e).max() <= bound
    assert np.abs(r.signals["tau"] - tau).max() <= 1e-5 * np.abs(tau).max()
    own = replayed_deflection(opts["flexible"], r.signals["tau"], hw.period, hw.delay_s)
    assert np.abs((r.q - r.signals["q_true"]) - own).max() <= 1e-13


def test_the_calibrated_twin_counts_equal_the_reference():
    """The twin's own hardware (4e6 counts/rev encoder, 16-bit DAC, amplifier Ktau2dac of
    the fit, default Tc): every encoder reading and DAC count equal (errors to 380
    counts)."""
    r, (_, y, e, tau), _, opts, hw = _twin_run(True, None)
    step = 2 * math.pi / hw.encoder_counts_per_rev
    assert np.abs(e).max() / step > 300
    np.testing.assert_array_equal(np.round(r.q / step), np.round(y / step))
    np.testing.assert_array_equal(np.round(r.signals["dac_counts"]),
                                  np.round(tau * np.asarray(opts["ktau2dac_amplifier"])))
