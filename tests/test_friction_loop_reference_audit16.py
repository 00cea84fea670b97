"""Audit 16: the closed loop WITH the arm's joint friction (systems/friction.py) against an
independent reference: audit 9's RK4 sampled-data loop (tests/reference_loop.py) with a
friction of our own (tests/reference_friction.py, from friction.py's module docstring): the
plant feels -Ff(v) inside the RK4 right-hand side, the decoupler adds Ff_model(qd_ref) on
the REFERENCE velocity, the stick-slip law's bristles integrate v and are projected at
every sample instant.

Plant friction of our own, per joint different, a Stribeck peak on the elbow (fc 0.05 /
0.12 / 0.02 N m, fv 0.01 / 0.03 / 0.005, elbow fs 0.2 N m at vs 0.05 rad/s); the
decoupler's a different law (fc 0.04 / 0.15 / 0.015, fv 0.012 / 0.02 / 0.004, eps 0.02);
plant R1 = 0.24, R2 = 0.19 m with a payload, a model with a 5 % corner; three moves with
0.1 s stops.

Agreement (library RK3 at 1e-11): 2.5e-8 rad at 8 RK4 substeps a period, 3e-9 at 20 (the
reference converges on the library: the regularised sign is only continuous at |v| = eps,
where the law's slope jumps by fc / eps, so RK4 drops to second order over the steps that
cross the kink), with and without delay (the back-extrapolation's Tc^3 term stays below
it); friction moves the error by 1e-3 - 4e-3 rad, five orders above. The library's
default fixed 1 ms RK2: 1.3e-5 rad (its own h^2 error, as without friction).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from reference_friction import Friction
from reference_loop import Setup, bps, mass, simulate_reference, trapezoid

from scara_drake import (
    FINAL_GAINS,
    MoveSequence,
    PointToPoint,
    ScaraParameters,
    build_closed_loop,
    simulate,
)
from scara_drake.calibration import twin_options, twin_values
from scara_drake.calibration.targets import run_motion, settling_times
from scara_drake.gains import OuterLoopGains
from scara_drake.parameters import REVOLUTE_JOINTS
from scara_drake.settling import SETTLING_BAND_RAD
from scara_drake.simulation import settling_start
from scara_drake.studies.time_domain import motion
from scara_drake.systems.friction import JointFriction, bristle_for_arm

NOMINAL = ScaraParameters.nominal()
ARM = NOMINAL.replace(R1=0.24, R2=0.19)
CORNER = np.array([1, -1, 1, -1, 1, -1, 1, -1, 1.0])
RUN = dict(integrator="runge_kutta3", accuracy=1e-11)
Q0, Q1, Q2 = [0.3, 2.0, -1.0], [0.9, 2.4, -0.5], [0.6, 2.1, -0.8]
PD = OuterLoopGains(wd_hz=(3.0, 2.0, 3.5), zeta=(0.9, 1.1, 1.0))
OC = OuterLoopGains(wd_hz=(9.0, 5.0, 10.0), observer_hz=(15.0, 9.0, 14.0),
                    corrector_hz=(5.0, 4.0, 7.0), observer_damping=(0.9, 1.0, 1.2),
                    corrector_damping=(0.7, 0.6, 0.8))
PLANT_F = dict(fc=(0.05, 0.12, 0.02), fv=(0.01, 0.03, 0.005), fs=(0.05, 0.2, 0.02),
               vs=(1.0, 0.05, 1.0))
MODEL_F = dict(fc=(0.04, 0.15, 0.015), fv=(0.012, 0.02, 0.004), eps=0.02)
PLANT_JF = JointFriction(fc=PLANT_F["fc"], fv=PLANT_F["fv"],
                         stribeck=(PLANT_F["fs"], PLANT_F["vs"]))
MODEL_JF = JointFriction(fc=MODEL_F["fc"], fv=MODEL_F["fv"], velocity_tolerance=0.02)


def ref_keywords(g: OuterLoopGains) -> dict:
    kw = dict(wd_hz=g.wd_hz, zeta=g.zeta)
    if g.observer_hz is not None:
        kw.update(observer_hz=g.observer_hz, corrector_hz=g.corrector_hz,
                  observer_zeta=g.observer_damping, corrector_zeta=g.corrector_damping)
    return kw


def stops(v: float = 6.0, a: float = 20.0, dwell: float = 0.1):
    """Q0 -> Q1 -> Q2 -> Q0 with ``dwell`` s at each stop: (MoveSequence, reference f(t),
    end of the run [s])."""
    moves = [PointToPoint(p0, p1, v, a) for p0, p1 in ((Q0, Q1), (Q1, Q2), (Q2, Q0))]
    segs, t0 = [], 0.0
    for p0, p1 in ((Q0, Q1), (Q1, Q2), (Q2, Q0)):
        segs.append(trapezoid(p0, p1, v, a, t_start=t0))
        t0 = segs[-1].t_end + dwell

    def f(t):
        for seg in segs:
            if t < seg.t_end:
                return seg(t)
        return segs[-1](t)
    return MoveSequence(moves, dwell=dwell), f, segs[-1].t_end + 0.15


def _run(outer, g, tc, integrator_kw, friction=True, substeps=8):
    plant, model = ARM.with_payload(0.4, 0.12), ARM.perturbed(0.05, CORNER)
    seq, ref_motion, t_end = stops()
    cl = build_closed_loop(outer_loop=outer, motion=seq, plant_params=plant,
                           model_params=model, gains=g, delay_s=tc, flexible=False,
                           quantize=False, dac=False, error_bound_rad=1.0,
                           joint_friction=PLANT_JF if friction else None,
                           decoupler_friction=MODEL_JF if friction else None)
    r = simulate(cl, t_end, **integrator_kw)
    assert r.status.completed, r.status
    ref = Setup(outer, ref_motion, plant, model, tc=tc, substeps=substeps,
                friction=Friction(**PLANT_F) if friction else None,
                compensation=Friction(**MODEL_F) if friction else None, **ref_keywords(g))
    t, y, e, tau = simulate_reference(ref, r.t.size)
    np.testing.assert_allclose(r.t, t, rtol=0, atol=1e-12)
    return r, e, tau


CASES = {"pd_no_delay": ("pd", PD, 0.0), "pd_0.37ms": ("pd", PD, 0.37e-3),
         "observer_corrector_no_delay": ("observer_corrector", OC, 0.0),
         "observer_corrector_0.37ms": ("observer_corrector", OC, 0.37e-3)}


@pytest.mark.parametrize("case", list(CASES))
def test_the_loop_with_friction_matches_the_reference(case):
    """Errors and commanded torques (compensation included) equal the reference's to 1e-7
    rad (measured 2.5e-8: the kink at eps, module docstring); friction's own share of the
    error (reference with and without it) is above 1e-3 rad on the elbow."""
    outer, g, tc = CASES[case]
    r, e, tau = _run(outer, g, tc, RUN)
    assert np.abs(e).max() > 5e-3
    assert np.abs(r.error - e).max() <= 1e-7
    assert np.abs(r.signals["tau"] - tau).max() <= 1e-4
    ref0 = Setup(outer, stops()[1], ARM.with_payload(0.4, 0.12), ARM.perturbed(0.05, CORNER),
                 tc=tc, substeps=8, **ref_keywords(g))
    e0 = simulate_reference(ref0, r.t.size)[2]
    assert np.abs(e - e0).max(0)[1] > 1e-3


def test_the_default_rk2_step_with_friction():
    """The library's default fixed 1 ms RK2 against the reference: 1.3e-5 rad (8 counts of
    the 4e6 counts/rev encoder) with the friction, 2.8e-6 without: 4.8 times its h^2 error
    without friction, as a stopped joint inside |v| < eps is a damper of slope up to
    max(fc, fs) / eps + fv (the elbow's 20 N m s/rad, h mu about 0.4 on this arm: stable,
    check_rk2_stable, but no longer small) and the steps across the kink lose an order."""
    dev = {}
    for friction in (True, False):
        r, e, _ = _run("pd", PD, 0.0, {}, friction=friction)
        dev[friction] = np.abs(r.error - e).max()
    assert dev[True] <= 3e-5
    assert 2 * dev[False] <= dev[True] <= 8 * dev[False]


# ------------------------------------------------------------------ the stick-slip law
BRISTLE = bristle_for_arm(ARM.with_payload(0.4, 0.12).bps(), period=1e-3)


@pytest.mark.parametrize(("outer", "g", "tc"), [("pd", PD, 0.0),
                                                ("observer_corrector", OC, 0.37e-3)])
def test_the_stick_slip_loop_matches_the_reference(outer, g, tc):
    """The elasto-plastic law (bristle_for_arm's k, c at 1 ms; the Stribeck peak on the
    elbow) with our own bristles projected onto |k d| <= g(v) at every sample instant:
    2.9e-7 rad at 8 RK4 substeps (7.9e-8 at 20: the reference converges on the library;
    the bristle's omega h = 1 mode and the switch between stick and slip inside a step),
    the bristle moving the error by 3e-4 rad against the regularised law."""
    k, c = BRISTLE
    jf = JointFriction(fc=PLANT_F["fc"], fv=PLANT_F["fv"],
                       stribeck=(PLANT_F["fs"], PLANT_F["vs"]), bristle=(k, c))
    plant, model = ARM.with_payload(0.4, 0.12), ARM.perturbed(0.05, CORNER)
    seq, ref_motion, t_end = stops()
    cl = build_closed_loop(outer_loop=outer, motion=seq, plant_params=plant,
                           model_params=model, gains=g, delay_s=tc, flexible=False,
                           quantize=False, dac=False, error_bound_rad=1.0,
                           joint_friction=jf, decoupler_friction=MODEL_JF)
    r = simulate(cl, t_end, **RUN)
    assert r.status.completed, r.status
    ref = Setup(outer, ref_motion, plant, model, tc=tc, substeps=8,
                friction=Friction(**PLANT_F, k=k, c=c), compensation=Friction(**MODEL_F),
                **ref_keywords(g))
    e = simulate_reference(ref, r.t.size)[2]
    assert np.abs(r.error - e).max() <= 1e-6
    ref.friction = Friction(**PLANT_F)
    e_reg = simulate_reference(ref, r.t.size)[2]
    assert np.abs(e - e_reg).max() > 1e-4


@pytest.mark.parametrize("load", [0.15, 0.3])
def test_a_stuck_joint_holds_below_fs_and_breaks_free_above(load):
    """The elbow at rest (the PD, perfect model) under a constant load: below its static
    friction fs = 0.2 N m the stick-slip law holds it at an elastic deflection below
    fs / k and at rest (the regularised law lets it creep at 3e-3 rad/s); above fs it
    breaks free, slides, and sticks again where the friction holds between fc and fs of it
    (measured 0.19998 N m: the PD's -0.1 N m takes the rest)."""
    k, c = bristle_for_arm(ARM.bps(), period=1e-3)
    q0 = [0.3, 2.0, -1.0]
    out = {}
    for bristle in (None, (k, c)):
        jf = JointFriction(fc=PLANT_F["fc"], fv=PLANT_F["fv"],
                           stribeck=(PLANT_F["fs"], PLANT_F["vs"]), bristle=bristle)
        cl = build_closed_loop(outer_loop="pd", motion=PointToPoint(q0, [0.3001, 2.0, -1.0],
                                                                    1.0, 10.0),
                               plant_params=ARM, model_params=ARM, gains=PD, flexible=False,
                               quantize=False, dac=False, joint_friction=jf)
        out[bristle is not None] = simulate(cl, 1.0, disturbance_torque=[0.0, load, 0.0],
                                            **RUN)
    reg, ss = out[False], out[True]
    moved = ss.signals["q_true"][-1, 1] - 2.0
    if load < PLANT_F["fs"][1]:
        assert 0.0 < moved <= PLANT_F["fs"][1] / k[1]
        # on the way there the step load overshoots fs / k briefly (a slip of the stuck
        # joint: 7.0e-6 against 6.9e-6 rad; systems/friction.py's docstring says so)
        peak = np.max(ss.signals["q_true"][:, 1]) - 2.0
        assert PLANT_F["fs"][1] / k[1] < peak < 1.05 * PLANT_F["fs"][1] / k[1]
        assert abs(ss.signals["qd_true"][-1, 1]) < 1e-12
        assert reg.signals["qd_true"][-1, 1] > 1e-3
    else:
        assert moved > 100 * PLANT_F["fs"][1] / k[1]
        held = load + ss.signals["tau"][-1, 1]          # at rest: friction = load + tau
        assert PLANT_F["fc"][1] < held <= PLANT_F["fs"][1] * 1.001


# ------------------------------------------------------------------ physical checks
def test_a_joint_sliding_under_the_pd_sits_at_the_static_error():
    """The shoulder cruising at 0.5 rad/s (> eps) against fc 0.08 + fv 0.01 N m s/rad (the
    other joints without friction), perfect model, the PD: the error settles at the
    quasi-static e0 = diag(kp)^-1 M^-1 (Ff, 0, 0) of docs/calibration.md ("Held out"; the
    decoupler commands accelerations), M at the arm's actual angles (q_ref - e: at q_ref
    the elbow's e0 is 0.15 % off), to 5e-7 relative."""
    p = ARM.with_payload(0.4, 0.12)
    jf = JointFriction(fc=(0.08, 0.0, 0.0), fv=(0.01, 0.0, 0.0))
    q0, q1 = [0.0, 2.0, -1.0], [1.0, 2.0, -1.0]
    cl = build_closed_loop(outer_loop="pd", motion=PointToPoint(q0, q1, 0.5, 5.0),
                           plant_params=p, model_params=p, gains=PD, flexible=False,
                           quantize=False, dac=False, joint_friction=jf, delay_s=0.0)
    r = simulate(cl, 1.9, **RUN)
    assert r.status.completed
    kp = (2 * math.pi * np.asarray(PD.wd_hz)) ** 2
    ff = Friction(jf.fc, jf.fv).sliding(0, 0.5)
    q = r.signals["q_true"][-1]
    e0 = np.linalg.solve(mass(q, bps(p)), [ff, 0.0, 0.0]) / kp
    assert r.signals["qd_true"][-1, 0] == pytest.approx(0.5, abs=1e-8)
    np.testing.assert_allclose(r.error[-1], e0, rtol=1e-6)
    assert abs(e0[1]) > 1e-3


def test_with_the_torque_held_friction_only_dissipates():
    """Over every servo period the torque is held (the outer loop's input frozen), so the
    horizontal arm's kinetic energy T = v' M v / 2 changes by tau . dq less the friction's
    work: D_n = tau_n . (q_n+1 - q_n) - (T_n+1 - T_n) >= 0 with the friction (to 1e-10 J)
    and 0 without it (measured 7e-14 J: RK3 at 1e-11); with it every period dissipates (at least
    1.3e-7 J, on the stops too) and the run 0.247 J in all."""
    out = {}
    for friction in (True, False):
        r, _, _ = _run("pd", PD, 0.0, RUN, friction=friction)
        a = bps(ARM.with_payload(0.4, 0.12))
        q, v, tau = r.signals["q_true"], r.signals["qd_true"], r.signals["tau"]
        kin = np.array([0.5 * x @ mass(y, a) @ x for y, x in zip(q, v, strict=True)])
        out[friction] = np.einsum("ij,ij->i", tau[:-1], np.diff(q, axis=0)) - np.diff(kin)
    assert np.abs(out[False]).max() <= 1e-10
    assert out[True].min() >= -1e-10
    assert out[True].min() > 0.0
    assert out[True].sum() == pytest.approx(0.247, rel=0.01)


# ------------------------------------------------------------------ the calibrated twin
def own_settling(t, e, t_stop, band):
    """From t_stop until |e| stays below ``band`` for the rest of the record [s]."""
    after = t >= t_stop - 1e-12
    outside = np.nonzero(after & (np.abs(e) >= band))[0]
    if outside.size == 0:
        return 0.0
    i = outside[-1] + 1
    return None if i >= t.size else t[i] - t_stop


def test_the_calibrated_twin_with_its_friction_on_motion_4():
    """calibration.twin_options() in full (its joint friction included: fc 0.162 / 0.212 /
    0.054 N m) on Table 6.4 motion 4 with FINAL_GAINS, run as calibration.targets runs it
    (the default 1 ms RK2, the twin's 4e6 counts/rev encoder, DAC and Tc, 2 s after the
    stop), against the reference with our friction, modes and hardware: max errors
    230 / 911 / 221 counts (library 230 / 912 / 222: RK2's one count), settling 298 / 10 /
    197 ms (library 296 / 10 / 198 ms, SETTLING_BAND_RAD; an RK3 run at 1e-11 gives 298 /
    10 / 197 ms and every count equal to the reference's at 24 substeps, so the 1-2 ms are
    RK2's). Without the friction the reference gives 125 / 287 / 380 counts.
    ``run_motion(4)`` without values is the twin's effects at their START (287 / 1101 / 298
    counts), not the shipped twin: twin_values() here."""
    from test_flexible_loop_reference_audit15 import ref_modes

    opts = twin_options()
    jf = opts["joint_friction"]
    assert jf is not None and jf.stribeck is None and jf.bristle is None
    m = motion(4)
    r = run_motion(4, twin_values())          # values None would be the effects at their start
    assert r.status.completed
    hw = r.closed_loop.config.hardware
    g = FINAL_GAINS
    step = 2 * math.pi / hw.encoder_counts_per_rev
    ref = Setup("pd", trapezoid(m.q_start, m.q_end, 10.0, 10.0, grid=1e-3),
                opts["plant_params"], opts["model_params"], tc=hw.delay_s, kp=tuple(g.kp),
                kd=tuple(g.kd), ki=tuple(g.ki), lowpass_hz=g.lowpass_hz,
                lowpass_zeta=g.lowpass_damping, lowpass_on="feedback",
                kc=hw.ktau2dac_controller, ka=opts["ktau2dac_amplifier"],
                flex=ref_modes(opts["flexible"]), substeps=8, dac=True, quantize=step,
                friction=Friction(jf.fc, jf.fv, jf.velocity_tolerance))
    t, _, e, _ = simulate_reference(ref, r.t.size)
    np.testing.assert_allclose(r.t, t, rtol=0, atol=1e-12)
    ours = np.round(np.abs(e).max(0) / step)
    lib = np.round(np.abs(r.error).max(0) / step)
    t_stop = settling_start(r.closed_loop.motion)
    st_ours = [own_settling(t, e[:, j], t_stop, SETTLING_BAND_RAD) for j in range(3)]
    st_lib = [own_settling(r.t, r.error[:, j], t_stop, SETTLING_BAND_RAD) for j in range(3)]
    met = settling_times(r)
    assert np.abs(ours - lib).max() <= 2
    assert all(abs(a - b) <= 0.0025 for a, b in zip(st_ours, st_lib, strict=True))
    assert all(abs(met[n] - b) <= 1e-9 for n, b in zip(REVOLUTE_JOINTS, st_lib, strict=True))
