"""Sampled-data loop analysis against independent derivations and the simulation."""

import math
import re

import numpy as np
import pytest

from scara_drake import build_closed_loop, simulate
from scara_drake.analysis.loops import (
    CONFIGURATIONS,
    check_requirements,
    open_loop,
    scaled_gains,
    tune,
)
from scara_drake.gains import OuterLoopGains
from scara_drake.systems.flexible import table_i_flexible_model
from scara_drake.trajectory import PointToPoint

T = 1e-3
F = np.geomspace(0.5, 450.0, 300)


def _pd_backward(kp, kd, z):
    return kp + kd * (1 - 1 / z) / T


def _double_integrator_delayed(z, tc):
    """Discrete response of 1/s^2 behind a ZOH whose output starts tc after the sample,
    from its impulse response y_1 = (T - tc)^2 / 2, y_k = T (k T - tc - T/2), k >= 2."""
    zi = 1 / z
    s_k = zi**2 * (2 - zi) / (1 - zi) ** 2          # sum_{k>=2} k z^-k
    s_1 = zi**2 / (1 - zi)                           # sum_{k>=2} z^-k
    return (T - tc) ** 2 / 2 * zi + T * (T * s_k - (tc + T / 2) * s_1)


@pytest.mark.parametrize("tc", [0.0, 5 / 24 * 1e-3])
def test_pd_loop_equals_hand_derivation(tc):
    g = OuterLoopGains(wd_hz=(5.0, 3.0, 7.0))
    la = open_loop([1.0, 2.0, -0.5], outer_loop="pd", gains=g, flexible=False, delay_s=tc,
                   freqs_hz=F)
    z = np.exp(1j * 2 * np.pi * F * T)
    for j in range(3):
        L = _pd_backward(g.kp[j], g.kd[j], z) * _double_integrator_delayed(z, tc)
        np.testing.assert_allclose(la.L[:, j, j], L, rtol=1e-7)
    # decoupled: no cross terms with a perfect model
    assert np.max(np.abs(la.L[:, 0, 1])) < 1e-9 * np.max(np.abs(la.L[:, 0, 0]))


def test_delay_costs_the_expected_phase():
    g = OuterLoopGains(wd_hz=(5.0, 3.0, 7.0))
    tc = 5 / 24 * 1e-3
    a = open_loop([1.0, 2.0, -0.5], outer_loop="pd", gains=g, flexible=False, delay_s=0.0,
                  freqs_hz=F)
    b = open_loop([1.0, 2.0, -0.5], outer_loop="pd", gains=g, flexible=False, delay_s=tc,
                  freqs_hz=F)
    lo = F < 20
    dphi = np.degrees(np.angle(b.L[lo, 0, 0] / a.L[lo, 0, 0]))
    np.testing.assert_allclose(dphi, -360 * tc * F[lo], atol=0.05)


def test_tuned_pd_sits_on_the_6_db_rule():
    cfgs = {k: CONFIGURATIONS[k] for k in ("extended", "folded")}
    res = tune("pd", configurations=cfgs, iterations=12)
    for j in range(3):
        assert res.sensitivity_peak_db[j] <= 6.0 + 1e-9
        worst = max(open_loop(q, outer_loop="pd", gains=scaled_gains("pd", res.gains, j, 1.03))
                    .joints[j].sensitivity_peak_db for q in cfgs.values())
        assert worst > 6.0
    # our flexible model is calibrated so that the largest PD is the report's (Table I)
    np.testing.assert_allclose(res.gains.wd_hz, (3.2, 1.3, 4.0), rtol=0.05)


def test_linear_prediction_matches_simulation():
    """A loop the analysis calls unstable diverges in simulation; a stable one does not."""
    q = CONFIGURATIONS["extended"]
    hold = PointToPoint(q, q, 1.0, 1.0)
    # Table I's flexible modes (the former default) make the decentralised PD unstable
    table_i = table_i_flexible_model()
    assert not open_loop(q, outer_loop="decentralized", flexible=table_i).closed_loop_stable
    # it grows at the unstable pair (about 68 Hz) into a DAC-saturated limit cycle
    r = simulate(build_closed_loop(outer_loop="decentralized", motion=hold, flexible=table_i,
                                   error_bound_rad=0.01), 1.5,
                 disturbance_torque=[0.05, 0.0, 0.0])
    assert r.status.reason == "error_bound"
    assert open_loop(q, outer_loop="decentralized", flexible=False).closed_loop_stable
    r = simulate(build_closed_loop(outer_loop="decentralized", motion=hold, flexible=False,
                                   error_bound_rad=0.01), 1.5,
                 disturbance_torque=[0.05, 0.0, 0.0])
    assert r.status.completed
    assert open_loop(q, outer_loop="observer_corrector").closed_loop_stable


def test_check_requirements_names_the_worst_configuration():
    cfgs = {k: CONFIGURATIONS[k] for k in ("extended", "folded")}
    rep = check_requirements("observer_corrector", configurations=cfgs)
    assert rep.worst_decoupling_configuration in cfgs
    # independently: the App. G worst case at the extended configuration (7.3 dB; report 8)
    from scara_drake.analysis.decoupling import worst_case_decoupling

    wc = worst_case_decoupling(0.07, cfgs["extended"], check_interior=False, executor="serial")
    assert rep.details["extended"]["margin_db"] == pytest.approx(wc.margin_db)
    assert 5.0 < wc.margin_db < 10.0
    assert rep.worst_decoupling_margin_db == pytest.approx(
        min(d["margin_db"] for d in rep.details.values()))
    for j in range(3):
        bws = [rep.details[c]["joints"][j]["bandwidth_hz"] for c in cfgs]
        assert rep.min_bandwidth_hz[j] == pytest.approx(min(bws))
    # the report's elbow gains (Table I.2, wd = 4 Hz) cannot give 10 Hz of bandwidth
    assert rep.min_bandwidth_hz[1] < 10.0 and not rep.bandwidth_ok
    assert "elbow" in rep.summary()


def test_delay_margin_is_set_by_the_crossing_that_a_delay_brings_onto_minus_one_first():
    """A collocated, lightly damped 60 Hz elbow mode (participation 0.8, damping 0.01) lifts
    the elbow's |L| through 0 dB twice more above its 12 Hz crossover. Extra delay leaves
    |L| alone and turns each crossing's phase by -360 f tau; the loop L z^-k (k samples of
    1 ms more, python-control's closed-loop poles) stays stable for k <= 2 and not at 3,
    so the delay margin lies in [2, 3) ms -- not the first crossover's PM / (360 f_c) =
    16 ms."""
    import control

    from scara_drake.gains import OuterLoopGains
    from scara_drake.systems.flexible import FlexibleMode, FlexibleModel

    fm = FlexibleModel(modes={"elbow": (FlexibleMode(60.0, 0.01, 0.8),)},
                       reference_inertia={"shoulder": 1.0, "elbow": 0.25, "wrist": 0.05})
    la = open_loop([0.3, 1.2, -0.7], outer_loop="pd", gains=OuterLoopGains(wd_hz=(4, 6, 5)),
                   flexible=fm)
    elbow = la.joint("elbow")
    m = elbow.margins
    assert len(m.crossovers_hz) == 3 and la.closed_loop_stable
    L = elbow.to_control()
    stable = []
    for k in range(4):
        delayed = L * control.tf([1.0], [1.0] + [0.0] * k, 1e-3)
        stable.append(bool(np.all(np.abs(control.feedback(delayed, 1).poles()) < 1.0)))
    assert stable == [True, True, True, False]
    assert 2e-3 <= m.delay_margin_s < 3e-3
    assert m.phase_margin_deg / (360 * m.crossover_hz) > 5 * m.delay_margin_s


def test_open_loop_refuses_frequencies_beyond_nyquist():
    """A sampled loop's FRF is that of z = exp(j 2 pi f T): at rate - f it is the complex
    conjugate of its value at f, so a grid beyond the Nyquist frequency would add mirrored
    crossings (and with them phase and delay margins of crossings that do not exist)."""
    la = open_loop([0.0, 0.0, 0.0], outer_loop="pd", freqs_hz=[1.0, 100.0, 500.0])
    L = la.joint("elbow").to_control()
    z = lambda f: np.exp(2j * math.pi * f * 1e-3)           # noqa: E731
    assert complex(L(z(900.0))) == pytest.approx(complex(L(z(100.0))).conjugate(), rel=1e-9)
    for rate, bad in ((1000.0, [1.0, 100.0, 900.0]), (500.0, [1.0, 250.1])):
        with pytest.raises(ValueError, match=f"freqs_hz must lie at or below the Nyquist "
                                             f"frequency {rate / 2:g} Hz.*{max(bad):g} Hz"):
            open_loop([0.0, 0.0, 0.0], outer_loop="pd", sample_rate_hz=rate, freqs_hz=bad)


def test_check_requirements_refuses_a_bandwidth_floor_that_is_no_frequency():
    """min_bandwidth_hz NaN made every comparison False (bandwidth 'failed' silently), a
    negative one passed everything, text raised a TypeError: each is a ValueError naming it,
    before any corner is swept."""
    for bad in (float("nan"), -1.0, 0.0, "10", True):
        with pytest.raises(ValueError, match=f"min_bandwidth_hz must be a positive.*"
                                             f"{re.escape(repr(bad))}"):
            check_requirements("pd", min_bandwidth_hz=bad)


def test_bad_structure():
    with pytest.raises(ValueError, match="outer_loop"):
        open_loop([0, 0, 0], outer_loop="pid")
    assert math.isfinite(open_loop([0, 0, 0], outer_loop="pd").joints[0].sensitivity_peak_db)


def test_decentralized_axes_are_not_decoupled():
    """Without a decoupler the decoupling requirement is judged on the robot itself: in the
    extended configuration tau1 drives q2 harder than q1 (App. B), a negative margin."""
    from scara_drake.analysis.decoupling import coupled_frf

    q = CONFIGURATIONS["extended"]
    rep = check_requirements("decentralized", configurations={"extended": q}, flexible=False)
    G = coupled_frf(q, [10.0])[0]
    assert not rep.decoupled
    assert rep.worst_decoupling_margin_db <= 20 * np.log10(abs(G[0, 0]) / abs(G[1, 0])) + 1e-9


# ------------------------------------------------------------------ python-control objects
#: States of one joint's minimal open loop (structure -> count), derived from the blocks:
#: the plant, 7 = the double integrator 1/s^2 (2) + the joint's two flexible modes of
#: section 2.4 (2 x 2) + the held command of the computation delay (1: u[n-1] acts for Tc,
#: App. M); the controller: the PD's backward difference (1: q[n-1]), + the second-order
#: lowpass (2) of PD + lowpass (velocity) and of decentralized (output, App. J), or for the
#: observer-corrector the observer (2: q_o, v_o) + the corrector (2), its PD reading the
#: observer's velocity, so the backward difference's state is unseen (0).
JOINT_LOOP_STATES = {"pd": 7 + 1, "pd_lowpass": 7 + 3, "observer_corrector": 7 + 4,
                     "decentralized": 7 + 3}
#: python-control 0.10.2's default stability_margins errs on these (structure, joint): its
#: polynomial method keeps roots of |L| = 1 within eps^(1/(2n+1)) (about 0.12) of the unit
#: circle, so the lightly damped flexible poles (|z| = 0.988) give gain "crossings" where
#: |L| is 0.5 (pd: shoulder at the extended arm, wrist), and its fallback to interpolated
#: frequency data uses a grid too coarse for the decentralized wrist's resonant crossings.
PYTHON_CONTROL_DEFAULT_WRONG = {("pd", "shoulder", "extended"), ("pd", "wrist", "extended"),
                                ("pd", "wrist", "folded"), ("pd", "wrist", "[90,90,-90]"),
                                ("pd", "wrist", "[45,45,45]")} | {
    ("decentralized", "wrist", c) for c in CONFIGURATIONS}
FINE = np.geomspace(0.1, 499.0, 3000)


@pytest.mark.parametrize("structure", list(JOINT_LOOP_STATES))
def test_joint_to_control_is_the_minimal_joint_loop(structure):
    """joints[j].to_control(): the joint's open loop with only its own states; the same
    frequency response as L_jj of the analysis (1e-9 relative), closed-loop poles inside
    the unit circle, and python-control's margins equal to ours (margins module on the
    analysis grid, which resolves every resonance, plus 3000 log points: phase 0.1 deg,
    gain 0.05 dB: its spline and our linear interpolation differ by that at the steepest
    resonant phase crossings)."""
    import warnings

    import control

    from scara_drake.analysis.margins import loop_margins
    from scara_drake.lti import LinearModel

    for cfg, q in CONFIGURATIONS.items():
        la = open_loop(q, outer_loop=structure)
        z = np.exp(2j * np.pi * la.freqs_hz * T)
        for j, jl in enumerate(la.joints):
            L = jl.to_control()
            assert L.dt == T and L.nstates == JOINT_LOOP_STATES[structure], (cfg, jl.joint)
            # the decentralized loop is broken at the joint's torque (its plant's input)
            u = "tau" if structure == "decentralized" else "u"
            assert L.input_labels == [f"{u}_{jl.joint}"]
            np.testing.assert_allclose(L(z).reshape(-1), la.L[:, j, j], rtol=1e-9)
            assert np.all(np.abs(control.feedback(L, 1).poles()) < 1.0)
            f = np.union1d(FINE, la.freqs_hz)
            Lf = LinearModel.from_control(L).frf(f)[:, 0, 0]
            ours = loop_margins(Lf, f)
            # python-control's own margin search on those frequency data
            gm, pm, *_ = control.stability_margins(control.frd(Lf, 2 * np.pi * f))
            assert pm == pytest.approx(min(ours.phase_margins_deg, key=abs), abs=0.1)
            assert 20 * math.log10(gm) == pytest.approx(min(ours.gain_margins_db), abs=0.05)
            # ... and its default (polynomial, or its own grid) except where it errs
            with warnings.catch_warnings():        # its "falling back to frd" notice
                warnings.simplefilter("ignore")
                _, pm_d, _, _, wgc, _ = control.stability_margins(L)
            right = pm_d == pytest.approx(min(ours.phase_margins_deg, key=abs), abs=0.1)
            wrong = (structure, jl.joint, cfg) in PYTHON_CONTROL_DEFAULT_WRONG
            assert right != wrong, (structure, jl.joint, cfg, pm_d)
            if wrong:   # its "crossover" is no crossing of the exact response
                assert abs(abs(L(np.exp(1j * wgc * T))) - 1.0) > 1e-3


def test_the_issue_case_73_6_deg_is_what_python_control_finds_on_the_joint_loop():
    """Issue 20, item 8: the PD of Table I.1, shoulder, at [90, 90, -90] deg. The MIMO
    product's channel (-(C P))[0, 0] keeps 24 states: its unity feedback shows 4 poles on
    the unit circle and python-control's margin 0 deg; the joint's own loop has 8 states,
    a stable closed loop and python-control's default margin is ours, 73.6 deg."""
    import warnings

    import control

    la = open_loop(CONFIGURATIONS["[90,90,-90]"], outer_loop="pd")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mimo = (-(la.controller.to_control() * la.plant.to_control()))[0, 0]
        assert mimo.nstates == 24
        assert np.sum(np.isclose(np.abs(control.feedback(mimo, 1).poles()), 1.0,
                                 atol=1e-6)) == 4
        assert abs(control.stability_margins(mimo)[1]) < 1.0
        L = la.joints[0].to_control()
        pm = control.stability_margins(L)[1]
    assert L.nstates == 8
    assert np.all(np.abs(control.feedback(L, 1).poles()) < 1.0)
    assert la.joints[0].margins.phase_margin_deg == pytest.approx(73.6, abs=0.05)
    assert pm == pytest.approx(la.joints[0].margins.phase_margin_deg, abs=0.1)


def test_a_joint_loop_without_its_models_says_so():
    la = open_loop(CONFIGURATIONS["folded"], outer_loop="pd", flexible=False)
    # without flexible modes: 1/s^2 (2) + delay (1) + backward difference (1)
    assert la.joints[1].to_control().nstates == 4
    from dataclasses import replace
    with pytest.raises(ValueError, match="elbow"):
        replace(la.joints[1], sampled_data=None).to_control()


def test_open_loop_reuses_the_plant_with_the_same_numbers():
    """open_loop keeps the gain-independent plant P (and its FRF on the default grid) per
    configuration and parameters (issue 24): a cached call equals a fresh computation bit
    for bit, another configuration or model gets its own plant, and an explicit grid or an
    unhashable flexible model still works."""
    from scara_drake.analysis import loops
    from scara_drake.parameters import ScaraParameters

    q = [0.4, 1.3, -0.2]
    g = OuterLoopGains(wd_hz=(5.0, 3.0, 7.0))
    loops._cached_loop_plant.cache_clear()
    fresh = open_loop(q, outer_loop="pd", gains=g)
    again = open_loop(q, outer_loop="pd", gains=g.replace(wd_hz=(6.0, 3.0, 7.0)))
    assert loops._cached_loop_plant.cache_info().hits == 1
    assert again.plant is fresh.plant
    loops._cached_loop_plant.cache_clear()
    same = open_loop(q, outer_loop="pd", gains=g)
    np.testing.assert_array_equal(same.L, fresh.L)
    np.testing.assert_array_equal(same.freqs_hz, fresh.freqs_hz)
    same.freqs_hz[0] = -1.0                       # a caller's copy: the cache is untouched
    assert open_loop(q, outer_loop="pd", gains=g).freqs_hz[0] == fresh.freqs_hz[0]
    heavy = ScaraParameters.nominal().perturbed(0.07, (1,) * 9)
    other = open_loop(q, outer_loop="pd", gains=g, model_params=heavy)
    assert not np.allclose(other.L, fresh.L)
    moved = open_loop([0.4, 0.3, -0.2], outer_loop="pd", gains=g)
    assert not np.allclose(moved.L, fresh.L)
    grid = open_loop(q, outer_loop="pd", gains=g, freqs_hz=F)
    np.testing.assert_allclose(grid.L[10:12], open_loop(q, outer_loop="pd", gains=g,
                                                        freqs_hz=F[10:12]).L, rtol=1e-12)
    flex = open_loop(q, outer_loop="pd", gains=g, flexible=table_i_flexible_model())
    assert flex.L.shape[0] == flex.freqs_hz.size
