"""Survivor tests for scara_drake/analysis/arm_loops.py's mutation score (issue 26,
docs/mutation.md).

Yardsticks: the double integrator behind a perfect decoupler, the hold and a computation
delay Tc = lambda T in closed form (the modified z-transform, tests/test_arm_loops.py's
``_double_integrator``) at a servo rate other than the default; python-control's margins,
frequency responses and closed-loop poles of the same LTI (``control.ss`` of the sampled
plant in series with the PD's difference equation); the SCARA's own loop analysis
(:func:`scara_drake.analysis.loops.open_loop`, rigid) for the SCARA loaded from sdf/;
the equal-bandwidth 6 dB rule at the gains arm_tune finds and 10 % above them.
"""

from __future__ import annotations

import dataclasses
import math
import re

import control
import numpy as np
import pytest
from scipy.optimize import brentq
from test_arm_cli import TWO_LINK

from scara_drake.analysis.arm_loops import (
    ArmTuneResult,
    arm_check_requirements,
    arm_open_loop,
    arm_tune,
    decoupled_state_space,
)
from scara_drake.arm import arm_worst_case_decoupling, load_arm
from scara_drake.systems.arm_blocks import ArmGains, ArmHardware, equal_bandwidth_gains
from scara_drake.systems.arm_outer_loops import FILTER_RATIOS

ROOT_SDF = TWO_LINK.rsplit("/", 1)[0]
RATE = 2000.0                     # not the default 1 kHz: T = 0.5 ms
TS = 1.0 / RATE


def _double_integrator(f, T, lam):
    """1/s^2 behind the ZOH and a delay lam T, at z = e^{j 2 pi f T} (tests/test_arm_loops)."""
    w = np.exp(-2j * math.pi * np.asarray(f) * T)              # z^-1
    return T * T / 2 * ((1 - lam) ** 2 * w + 2 * (w / (1 - w) ** 2 - w)
                        - (1 + 2 * lam) * w * w / (1 - w))


def _pd(f, T, kp, kd):
    z = np.exp(2j * math.pi * np.asarray(f) * T)
    return kp + kd * (1 - 1 / z) / T


def _pd_ss(kp, kd, T):
    """u = kp q + kd (q - q_prev) / T as a discrete state space (state: q_prev)."""
    return control.ss([[0.0]], [[1.0]], [[-kd / T]], [[kp + kd / T]], T)


@pytest.fixture(scope="module")
def two_link():
    return load_arm(TWO_LINK)


@pytest.fixture(scope="module")
def scara():
    return load_arm(ROOT_SDF + "/scara.sdf")


GAINS = ArmGains((60.0, 45.0), (1.0, 0.8))        # per joint, all different
HW = ArmHardware(servo_rate_hz=RATE, delay_s=0.3 * TS)


# ------------------------------------------------------------------ the loop itself
def test_the_loop_at_2_khz_with_a_delay_is_the_modified_z_transform(two_link):
    """L_j = (kp_j + kd_j (1 - 1/z) / T) P(z), P the double integrator behind the hold and
    the 0.3 T delay, T = 0.5 ms; the analysis keeps q, the grid, the gains and the plant."""
    f = np.geomspace(0.3, 990.0, 500)
    q = [0.2, 0.9]
    la = arm_open_loop(two_link, q, gains=GAINS, hardware=HW, freqs_hz=f)
    for j in range(2):
        ref = _pd(f, TS, GAINS.kp[j], GAINS.kd[j]) * _double_integrator(f, TS, 0.3)
        np.testing.assert_allclose(la.L[:, j], ref, rtol=1e-9)
    assert [jl.joint for jl in la.joints] == list(two_link.joint_names)
    np.testing.assert_array_equal(la.q, np.array(q))
    assert la.q.dtype == float
    np.testing.assert_array_equal(la.freqs_hz, f)
    assert la.gains == GAINS and la.hardware == HW and la.outer_loop == "pd"
    assert la.plant.dt == TS and la.plant.A.shape == (6, 6)    # [q; qd; u_prev]
    assert la.closed_loop_stable


def test_margins_and_bandwidth_are_python_controls_on_the_same_lti(two_link):
    """Crossover, phase and gain margins (control.margin), sensitivity peak and the -3 dB
    closed-loop bandwidth (brentq on |L / (1 + L)| of control's frequency response)."""
    la = arm_open_loop(two_link, [0.2, 0.9], gains=GAINS, hardware=HW, n_freqs=3000)
    P = la.plant
    for j, jl in enumerate(la.joints):
        Pj = control.ss(P.A, P.B[:, [j]], P.C[[j], :], P.D[[j], :][:, [j]], TS)
        L = control.series(Pj, _pd_ss(GAINS.kp[j], GAINS.kd[j], TS))

        def Lw(f, L=L):
            r = L.frequency_response(2 * math.pi * np.atleast_1d(f))
            return np.squeeze(r.magnitude * np.exp(1j * r.phase))

        gm, pm, wpc, wgc = control.margin(L)
        assert jl.crossover_hz == pytest.approx(wgc / (2 * math.pi), rel=1e-5)
        assert jl.margins.phase_margin_deg == pytest.approx(pm, abs=1e-3)
        assert jl.margins.gain_margin_db == pytest.approx(20 * math.log10(gm), abs=1e-3)
        bw = brentq(lambda f, Lw=Lw: abs(Lw(f) / (1 + Lw(f))) - 2 ** -0.5, 1.0, 999.0)
        assert jl.bandwidth_hz == pytest.approx(bw, rel=1e-4)
        ms = np.max(np.abs(1 / (1 + Lw(np.geomspace(1.0, 999.0, 20000)))))
        assert jl.sensitivity_peak_db == pytest.approx(20 * math.log10(ms), abs=1e-3)
        d = jl.as_dict()
        assert d["joint"] == two_link.joint_names[j]
        assert d["crossover_hz"] == jl.crossover_hz and d["bandwidth_hz"] == jl.bandwidth_hz
    assert la.joints[0].crossover_hz != pytest.approx(la.joints[1].crossover_hz, rel=0.1)


def test_the_default_grid_is_log_from_0_1_hz_to_0_999_of_nyquist(two_link):
    la = arm_open_loop(two_link, [0.0, 0.0], hardware=ArmHardware(servo_rate_hz=RATE),
                       n_freqs=123)
    np.testing.assert_allclose(la.freqs_hz, np.geomspace(0.1, 0.999 * RATE / 2, 123),
                               rtol=1e-12)
    assert la.L.shape == (123, 2)
    assert arm_open_loop(two_link, [0.0, 0.0]).freqs_hz.size == 800
    assert arm_open_loop(two_link, [0.0, 0.0]).freqs_hz[-1] == pytest.approx(499.5)


@pytest.mark.parametrize("bad", [np.ones((2, 2)) * 10.0, [10.0], [10.0, math.nan],
                                 [0.0, 10.0], [-1.0, 10.0], [10.0, 1000.0], [10.0, 1e4]])
def test_a_grid_outside_0_to_nyquist_is_named(two_link, bad):
    """At 2 kHz the Nyquist frequency is 1000 Hz: 1000 Hz itself is refused."""
    with pytest.raises(ValueError, match=r"^freqs_hz must be at least 2 frequencies in \(0, "
                                         rf"Nyquist 1000 Hz\), got {re.escape(repr(bad))}$"):
        arm_open_loop(two_link, [0.0, 0.0], hardware=ArmHardware(servo_rate_hz=RATE),
                      freqs_hz=bad)


def test_a_grid_up_to_just_below_nyquist_is_accepted(two_link):
    f = [5.0, 999.9]
    la = arm_open_loop(two_link, [0.0, 0.0], hardware=ArmHardware(servo_rate_hz=RATE),
                       freqs_hz=f)
    np.testing.assert_array_equal(la.freqs_hz, f)


@pytest.mark.parametrize("call", [
    lambda a: arm_open_loop(a, [0.0, 0.0], hardware=1000.0),
    lambda a: arm_tune(a, hardware=1000.0),
])
def test_hardware_that_is_not_an_arm_hardware_is_named(two_link, call):
    with pytest.raises(ValueError, match="^hardware must be an ArmHardware, got float$"):
        call(two_link)


# ------------------------------------------------------------- the decoupled plant
def test_the_perfectly_decoupled_plant_is_a_double_integrator_per_joint(scara):
    """With a perfect model (default) K = 0 and M^-1 M_hat = 1 (4 joints, a prismatic one)."""
    ss = decoupled_state_space(scara, None, [0.1, 0.3, -1.2, 0.4])
    n = 4
    eye, zero = np.eye(n), np.zeros((n, n))
    np.testing.assert_allclose(ss.A, np.block([[zero, eye], [zero, zero]]), atol=1e-9)
    np.testing.assert_allclose(ss.B, np.vstack([zero, eye]), atol=1e-9)
    np.testing.assert_array_equal(ss.C, np.hstack([eye, zero]))
    np.testing.assert_array_equal(ss.D, zero)
    assert ss.dt is None


def test_a_payload_the_model_knows_scales_the_gain_by_m_inverse_m_hat(two_link):
    """A decoupler whose model carries 2 kg the plant does not: at rest Bu = M^-1 M_hat
    (M, M_hat the two arms' mass matrices), and the model's gravity gives K != 0."""
    q = np.array([0.3, 0.8])
    heavy = two_link.with_payload(2.0, 0.1)
    ss = decoupled_state_space(two_link, heavy, q)
    M, Mh = two_link.mass_matrix(q), heavy.mass_matrix(q)
    np.testing.assert_allclose(ss.B[2:], np.linalg.solve(M, Mh), rtol=1e-9)
    assert np.max(np.abs(ss.A[2:, :2])) > 1e-3


@pytest.mark.parametrize("q", [[0.0], [0.0, 0.0, 0.0], [0.0, math.nan], [math.inf, 0.0]])
def test_a_configuration_that_is_not_n_finite_values_is_named(two_link, q):
    full = f"q must be 2 finite joint values, got {q!r}"
    with pytest.raises(ValueError, match=f"^{re.escape(full)}$"):
        decoupled_state_space(two_link, None, q)


def test_a_model_from_another_file_is_refused(two_link):
    other = load_arm(TWO_LINK)
    full = ("model_params must be the same arm as plant_params (from perturbed / "
            "with_payload), not another file's")
    with pytest.raises(ValueError, match=f"^{re.escape(full)}$"):
        arm_open_loop(two_link, [0.0, 0.0], model=other)


# ------------------------------------------------------------------ stability
def _mimo_poles(la, T, gains):
    P = la.plant
    n = gains.num_joints
    C = control.append(*(_pd_ss(gains.kp[j], gains.kd[j], T) for j in range(n)))
    Pss = control.ss(P.A, P.B, P.C, P.D, T)
    return control.feedback(control.series(Pss, C), np.eye(n)).poles()


def _boundary_wd(two_link, hw, joint):
    """The wd [Hz] of one joint (the other at 20 Hz) where python-control's closed loop
    reaches the unit circle."""
    def rho(wd):
        wds = [20.0, 20.0]
        wds[joint] = wd
        g = ArmGains(tuple(wds), (1.0, 1.0))
        la = arm_open_loop(two_link, [0.0, 0.0], gains=g, hardware=hw, freqs_hz=[1.0, 2.0])
        return np.max(np.abs(_mimo_poles(la, hw.period, g))) - 1.0
    return brentq(rho, 40.0, 400.0, xtol=1e-6)


@pytest.mark.parametrize("hw", [ArmHardware(), ArmHardware(servo_rate_hz=RATE, delay_s=1e-4)])
@pytest.mark.parametrize("joint", [0, 1])
def test_the_loop_is_stable_up_to_python_controls_boundary(two_link, hw, joint):
    """Each joint on its own: 2 % below the boundary stable, 2 % above it not."""
    wd = _boundary_wd(two_link, hw, joint)
    for scale, stable in ((0.98, True), (1.02, False)):
        wds = [20.0, 20.0]
        wds[joint] = wd * scale
        la = arm_open_loop(two_link, [0.0, 0.0], gains=ArmGains(tuple(wds), (1.0, 1.0)),
                           hardware=hw, freqs_hz=[1.0, 2.0])
        assert la.closed_loop_stable is stable


def _filtered(outer_loop, wd):
    """Joint 0 at wd, joint 1 at 20 Hz, the filters at their default multiples of 20 Hz."""
    filt = {k: (r * 20.0,) * 2 for k, r in FILTER_RATIOS.items()}
    return ArmGains((wd, 20.0), (1.0, 1.0),
                    **({"lowpass_hz": filt["lowpass_hz"]} if outer_loop == "pd_lowpass" else
                       {"observer_hz": filt["observer_hz"], "corrector_hz": filt["corrector_hz"]}))


@pytest.mark.parametrize("outer_loop", ["pd_lowpass", "observer_corrector"])
def test_the_filtered_loops_are_stable_up_to_python_controls_boundary(two_link, outer_loop):
    """u = C q (joint_controller), q = P u closed by control.feedback (sign +1): 2 % below
    the wd where a pole reaches the unit circle stable, 2 % above it not."""
    from scara_drake.systems.arm_outer_loops import joint_controller

    def loop(wd):
        g = _filtered(outer_loop, wd)
        return g, arm_open_loop(two_link, [0.0, 0.0], gains=g, outer_loop=outer_loop,
                                freqs_hz=[1.0, 2.0])

    def rho(wd):
        g, la = loop(wd)
        Cm = joint_controller(outer_loop, g, 1e-3)
        C = control.ss(Cm.A, Cm.B, Cm.C, Cm.D, 1e-3)
        P = control.ss(la.plant.A, la.plant.B, la.plant.C, la.plant.D, 1e-3)
        return np.max(np.abs(control.feedback(P, C, sign=1).poles())) - 1.0

    wd = brentq(rho, 21.0, 400.0, xtol=1e-6)
    assert loop(0.98 * wd)[1].closed_loop_stable
    assert not loop(1.02 * wd)[1].closed_loop_stable


# -------------------------------------------------------------- the SCARA from sdf/
def test_the_scara_from_sdf_is_the_scaras_own_rigid_loop(scara):
    """sdf/scara.sdf's shoulder, elbow and wrist at the SCARA's pd gains and its 0.208 ms
    delay: the SCARA's rigid open_loop (analysis.loops), loop by loop."""
    from scara_drake import constants
    from scara_drake.analysis.loops import REPORT_GAINS, open_loop
    g = REPORT_GAINS["pd"]
    q = np.array([0.3, 0.5, -0.7])
    f = np.geomspace(0.2, 400.0, 300)
    ref = open_loop(q, outer_loop="pd", flexible=False, freqs_hz=f)
    la = arm_open_loop(scara, np.r_[0.1, q], gains=ArmGains((5.0,) + g.wd_hz, (1.0,) + g.zeta),
                       hardware=ArmHardware(delay_s=constants.COMPUTATION_DELAY_S),
                       freqs_hz=f)
    for j in range(3):
        np.testing.assert_allclose(la.L[:, j + 1], ref.L[:, j, j], rtol=1e-9)
        assert la.joints[j + 1].crossover_hz == pytest.approx(
            ref.joints[j].margins.crossover_hz, rel=1e-9)
        assert la.joints[j + 1].margins.phase_margin_deg == pytest.approx(
            ref.joints[j].margins.phase_margin_deg, abs=1e-6)
    assert la.closed_loop_stable == ref.closed_loop_stable is True


# ------------------------------------------------------------------- requirements
CFGS = {"a": np.radians([20.0, 30.0]), "b": np.radians([0.0, 90.0])}


def test_requirements_follow_freq_hz_n_freqs_and_the_hardware(two_link):
    hw = ArmHardware(servo_rate_hz=RATE)
    rep = arm_check_requirements(two_link, CFGS, error=0.05, freq_hz=3.0, n_freqs=60,
                                 hardware=hw)
    assert rep.error == 0.05 and isinstance(rep.error, float)
    for name, q in CFGS.items():
        wc = arm_worst_case_decoupling(two_link, 0.05, q, freq_hz=3.0)
        d = rep.details[name]
        assert d["margin_db"] == wc.margin_db
        np.testing.assert_array_equal(d["signs"], wc.signs)
        la = arm_open_loop(two_link, q, model=two_link.perturbed(0.05, wc.signs),
                           hardware=hw, n_freqs=60)
        assert d["joints"] == [jl.as_dict() for jl in la.joints]
        assert d["stable"] is la.closed_loop_stable is True
    worst = min(CFGS, key=lambda k: rep.details[k]["margin_db"])
    assert rep.worst_decoupling_configuration == worst
    assert rep.worst_decoupling_margin_db == rep.details[worst]["margin_db"]
    for j in range(2):
        bws = {k: rep.details[k]["joints"][j]["bandwidth_hz"] for k in CFGS}
        k = min(bws, key=bws.get)
        assert rep.min_bandwidth_hz[j] == bws[k] and rep.worst_bandwidth_configuration[j] == k
    assert rep.joint_names == two_link.joint_names


def test_the_bandwidth_limit_is_strict(two_link):
    """bandwidth_ok iff every joint's lowest bandwidth is above the limit: at it, not."""
    rep = arm_check_requirements(two_link, CFGS)
    low = min(rep.min_bandwidth_hz)
    for limit, ok in ((0.999 * low, True), (low, False), (1.001 * low, False)):
        r = arm_check_requirements(two_link, CFGS, min_bandwidth_hz=limit)
        assert r.bandwidth_ok is ok and r.passed is ok and r.min_bandwidth_limit_hz == limit
        assert r.decoupled and r.stable_everywhere


def test_a_large_error_is_not_decoupled_and_unstable_gains_have_no_bandwidth(two_link):
    rep = arm_check_requirements(two_link, {"a": CFGS["a"]}, error=0.4)
    assert rep.worst_decoupling_margin_db < 0 and not rep.decoupled and not rep.passed
    assert "decoupled: NO" in rep.summary()
    fast = ArmGains((150.0,) * 2, (1.0,) * 2)
    rep = arm_check_requirements(two_link, CFGS, gains=fast)
    assert not rep.stable_everywhere and not rep.passed
    assert rep.min_bandwidth_hz == (0.0, 0.0)
    assert rep.worst_bandwidth_configuration == ("a", "a")      # the first of the ties
    assert rep.details["a"]["stable"] is False
    assert "stable in every configuration: NO" in rep.summary()


def _summary(rep, decoupled, bandwidth, stable):
    lowest = ", ".join(f"{n} {b:.1f} Hz ({c})" for n, b, c in zip(
        rep.joint_names, rep.min_bandwidth_hz, rep.worst_bandwidth_configuration, strict=True))
    return (f"decoupled: {decoupled} (worst margin {rep.worst_decoupling_margin_db:.2f} dB at "
            f"{rep.worst_decoupling_configuration}); bandwidth > "
            f"{rep.min_bandwidth_limit_hz:g} Hz: {bandwidth} (lowest {lowest}); "
            f"stable in every configuration: {stable}")


def test_the_summary_states_each_verdict_and_number(two_link):
    """The text `requirements --arm` prints: each verdict and each joint's lowest bandwidth
    with its configuration."""
    rep = arm_check_requirements(two_link, CFGS)
    assert rep.passed and rep.summary() == _summary(rep, "yes", "yes", "yes")
    assert rep.min_bandwidth_limit_hz == 10.0                  # section 1.1's 10 Hz
    slow = arm_check_requirements(two_link, CFGS, error=0.4,
                                  gains=ArmGains((3.0,) * 2, (1.0,) * 2))
    assert slow.summary() == _summary(slow, "NO", "NO", "yes")
    fast = arm_check_requirements(two_link, CFGS, gains=ArmGains((150.0,) * 2, (1.0,) * 2))
    # with the joints whose own loop is unstable in each unstable configuration
    assert fast.summary() == _summary(fast, "yes", "NO", "NO") + (
        " (a: the shoulder and elbow's own loop unstable; b: the shoulder and elbow's own "
        "loop unstable)")


def test_a_margin_between_0_and_1_db_is_decoupled(two_link):
    """At 12 % the worst corner at [20, 30] deg keeps 0.59 dB: decoupled."""
    rep = arm_check_requirements(two_link, {"a": CFGS["a"]}, error=0.12)
    assert 0.0 < rep.worst_decoupling_margin_db < 1.0 and rep.decoupled


def test_ties_keep_the_first_configuration_and_small_limits_are_accepted(two_link):
    rep = arm_check_requirements(two_link, {"a": CFGS["a"], "b": CFGS["a"]},
                                 min_bandwidth_hz=0.5)
    assert rep.worst_decoupling_configuration == "a"
    assert rep.worst_bandwidth_configuration == ("a", "a")
    assert rep.min_bandwidth_limit_hz == 0.5 and rep.bandwidth_ok


@pytest.mark.parametrize("order", [("a", "b"), ("b", "a")])
def test_one_unstable_configuration_makes_the_arm_unstable(two_link, order):
    """wd = 103 Hz: the 7 % worst model at [20, 30] deg is unstable (its boundary is at
    100.5 Hz), at [0, 90] deg stable (106.4 Hz): not stable everywhere, whatever the order."""
    g = ArmGains((103.0,) * 2, (1.0,) * 2)
    rep = arm_check_requirements(two_link, {k: CFGS[k] for k in order}, gains=g, n_freqs=100)
    assert rep.details["a"]["stable"] is False and rep.details["b"]["stable"] is True
    assert not rep.stable_everywhere and not rep.passed
    assert rep.min_bandwidth_hz == (0.0, 0.0)
    assert rep.worst_bandwidth_configuration == ("a", "a")


def test_a_loop_without_a_3_db_point_counts_the_grids_top(two_link, monkeypatch):
    """|T| above -3 dB over the whole grid (no bandwidth_hz): the bandwidth is at least
    the grid's top frequency, 0.999 of Nyquist, which the requirement uses."""
    import scara_drake.analysis.arm_loops as mod
    real = mod.loop_margins
    monkeypatch.setattr(mod, "loop_margins",
                        lambda L, f: dataclasses.replace(real(L, f), bandwidth_hz=None))
    monkeypatch.setattr(mod, "joint_bandwidth", lambda m, L, f: None)
    rep = arm_check_requirements(two_link, {"a": CFGS["a"]}, n_freqs=50)
    assert rep.min_bandwidth_hz == (499.5, 499.5) and rep.bandwidth_ok


def test_requirements_default_to_800_points(two_link):
    rep = arm_check_requirements(two_link, {"a": CFGS["a"]})
    wc = arm_worst_case_decoupling(two_link, 0.07, CFGS["a"])
    la = arm_open_loop(two_link, CFGS["a"], model=two_link.perturbed(0.07, wc.signs))
    assert la.freqs_hz.size == 800
    assert rep.details["a"]["joints"] == [jl.as_dict() for jl in la.joints]


def test_a_configuration_of_integers_is_kept_as_floats(two_link):
    la = arm_open_loop(two_link, (0, 1), freqs_hz=[1.0, 2.0])
    assert la.q.dtype == np.float64 and la.q.tolist() == [0.0, 1.0]


@pytest.mark.parametrize("kw, match", [
    ({"configurations": {}}, "^configurations must name at least one configuration$"),
    ({"min_bandwidth_hz": 0.0}, "^min_bandwidth_hz must be positive, got 0.0$"),
    ({"min_bandwidth_hz": -10.0}, "^min_bandwidth_hz must be positive, got -10.0$"),
    ({"min_bandwidth_hz": math.nan}, "^min_bandwidth_hz must be positive, got nan$"),
    ({"min_bandwidth_hz": math.inf}, "^min_bandwidth_hz must be positive, got inf$"),
])
def test_bad_requirements_are_named(two_link, kw, match):
    kw = {"configurations": CFGS, **kw}
    with pytest.raises(ValueError, match=match):
        arm_check_requirements(two_link, kw.pop("configurations"), **kw)


def test_requirements_take_the_outer_loop(two_link):
    rep = arm_check_requirements(two_link, {"a": CFGS["a"]}, outer_loop="pd_lowpass",
                                 n_freqs=80)
    wc = arm_worst_case_decoupling(two_link, 0.07, CFGS["a"])
    la = arm_open_loop(two_link, CFGS["a"], model=two_link.perturbed(0.07, wc.signs),
                       outer_loop="pd_lowpass", n_freqs=80)
    assert rep.details["a"]["joints"] == [jl.as_dict() for jl in la.joints]


# ------------------------------------------------------------------------ tuning
def test_tune_meets_its_limit_at_the_found_gains_and_not_10_percent_above(two_link):
    """limit_db = 4 dB, zeta = 0.8, 2 kHz: the gains are the rule's; every joint's peak is
    4 dB at them (the table's kp = wd^2, kd = 2 zeta wd) and above 4 dB at 1.1 wd."""
    hw = ArmHardware(servo_rate_hz=RATE)
    res = arm_tune(two_link, limit_db=4.0, zeta=0.8, hardware=hw, n_freqs=400)
    assert res.gains == equal_bandwidth_gains(2, hw, limit_db=4.0, zeta=0.8)
    assert res.limit_db == 4.0 and res.joint_names == two_link.joint_names
    wd = res.gains.wd_hz[0]
    for row in res.table():
        w = 2 * math.pi * row["wd_hz"]
        assert row["zeta"] == 0.8 and row["kp"] == pytest.approx(w * w, rel=1e-12)
        assert row["kd"] == pytest.approx(2 * 0.8 * w, rel=1e-12)
        assert 3.99 < row["sensitivity_peak_db"] <= 4.0 + 1e-3
        assert row["worst_configuration"] == "zero"
        assert "lowpass_hz" not in row and "observer_hz" not in row
    la = arm_open_loop(two_link, np.zeros(2), gains=res.gains, hardware=hw, n_freqs=400)
    assert res.sensitivity_peak_db == tuple(jl.sensitivity_peak_db for jl in la.joints)
    assert res.crossover_hz == tuple(jl.crossover_hz for jl in la.joints)
    assert res.bandwidth_hz == tuple(jl.bandwidth_hz for jl in la.joints)
    above = arm_open_loop(two_link, np.zeros(2), gains=ArmGains((1.1 * wd,) * 2, (0.8,) * 2),
                          hardware=hw)
    assert all(jl.sensitivity_peak_db > 4.2 for jl in above.joints)


def test_a_half_db_limit_is_met(two_link):
    res = arm_tune(two_link, limit_db=0.5, n_freqs=200)
    assert res.gains == equal_bandwidth_gains(2, limit_db=0.5)
    assert all(0.49 < p <= 0.5 + 1e-3 for p in res.sensitivity_peak_db)


@pytest.mark.parametrize("outer_loop, keys", [
    ("pd_lowpass", ("lowpass_hz",)), ("observer_corrector", ("observer_hz", "corrector_hz"))])
def test_the_tune_table_carries_the_outer_loops_filters(two_link, outer_loop, keys):
    res = arm_tune(two_link, outer_loop=outer_loop, n_freqs=200)
    g = res.gains
    for j, row in enumerate(res.table()):
        assert set(row) == {"joint", "wd_hz", "zeta", "kp", "kd", "crossover_hz",
                            "bandwidth_hz", "worst_configuration", "sensitivity_peak_db", *keys}
        for k in keys:
            assert row[k] == pytest.approx(FILTER_RATIOS[k] * g.wd_hz[j], rel=1e-12)
        assert row["joint"] == two_link.joint_names[j]
        assert row["crossover_hz"] == res.crossover_hz[j] > 0
        assert row["bandwidth_hz"] == res.bandwidth_hz[j] > 0


def test_tune_keeps_the_first_of_equal_peaks_and_an_unstable_loop_is_infinite(two_link):
    q = {"a": np.radians([10.0, 40.0]), "b": np.radians([10.0, 40.0])}
    res = arm_tune(two_link, configurations=q, n_freqs=200)
    assert res.worst_configuration == ("a", "a")
    heavy = two_link.with_payload(40.0, 0.1)                  # M_hat >> M: the gain too high
    cfgs = {"a": CFGS["a"], "b": CFGS["b"]}
    res = arm_tune(two_link, configurations=cfgs, model_params={"a": None, "b": heavy},
                   n_freqs=200)
    assert res.sensitivity_peak_db == (math.inf, math.inf)
    assert res.worst_configuration == ("b", "b")
    la = arm_open_loop(two_link, CFGS["b"], model=heavy, gains=res.gains, n_freqs=200)
    assert not la.closed_loop_stable
    assert res.crossover_hz == tuple(jl.crossover_hz for jl in la.joints)


@pytest.mark.parametrize("kw, match", [
    ({"limit_db": 0.0}, "^limit_db must be positive, got 0.0$"),
    ({"limit_db": -6.0}, "^limit_db must be positive, got -6.0$"),
    ({"limit_db": math.nan}, "^limit_db must be positive, got nan$"),
    ({"limit_db": math.inf}, "^limit_db must be positive, got inf$"),
    ({"configurations": {}}, "^configurations must name at least one configuration$"),
    ({"configurations": {"a": [0.0, 0.0]}, "model_params": {"b": None}},
     r"one model per configuration \['a'\], got \['b'\]"),
])
def test_bad_tuning_input_is_named(two_link, kw, match):
    with pytest.raises(ValueError, match=match):
        arm_tune(two_link, **kw)


def test_a_tune_result_table_of_the_pd_has_no_filters():
    g = ArmGains((10.0, 20.0), (1.0, 0.5))
    res = ArmTuneResult("pd", g, ("j1", "j2"), 6.0, (1.0, None), (2.0, None), ("x", "y"),
                        (5.0, math.inf))
    rows = res.table()
    assert rows[1] == dict(joint="j2", wd_hz=20.0, zeta=0.5, kp=(2 * math.pi * 20.0) ** 2,
                           kd=2 * 0.5 * 2 * math.pi * 20.0, crossover_hz=None,
                           bandwidth_hz=None, worst_configuration="y",
                           sensitivity_peak_db=math.inf)
    assert type(rows[0]["kp"]) is float and type(rows[0]["kd"]) is float


# ------------------------------------------------- a geared arm (reflected inertia)
def test_a_geared_arms_perfect_decoupler_leaves_the_double_integrator():
    """tests/data/geared_arm.urdf: rotor inertias of 2 and 0.25 kg m^2 reflected into M
    (M = pi @ mass + diag(reflected), the decoupler's eq. 3.1 included). A perfect model
    cancels them: Bu = M^-1 M_hat = 1, and each joint's loop is the closed-form double
    integrator's, 6 dB at the rule's gains; a payload the model knows gives M^-1 M_hat with
    both mass matrices (the reflected inertia in each)."""
    arm = load_arm(ROOT_SDF.rsplit("/", 1)[0] + "/tests/data/geared_arm.urdf")
    assert arm.reflected_inertia.tolist() == [2.0, 0.25, 0.0]
    q = np.array([0.3, -0.4, 0.2])
    ss = decoupled_state_space(arm, None, q)
    np.testing.assert_allclose(ss.B[3:], np.eye(3), atol=1e-12)
    la = arm_open_loop(arm, q, hardware=HW, gains=ArmGains((60.0,) * 3, (1.0,) * 3),
                       freqs_hz=np.geomspace(0.3, 990.0, 200))
    ref = _pd(la.freqs_hz, TS, la.gains.kp[0], la.gains.kd[0]) \
        * _double_integrator(la.freqs_hz, TS, 0.3)
    for j in range(3):
        np.testing.assert_allclose(la.L[:, j], ref, rtol=1e-9)
    assert all(5.99 < jl.sensitivity_peak_db <= 6.0 + 1e-3
               for jl in arm_open_loop(arm, q).joints)
    heavy = arm.with_payload(1.5, 0.1)
    ss = decoupled_state_space(arm, heavy, q)
    np.testing.assert_allclose(ss.B[3:], np.linalg.solve(arm.mass_matrix(q),
                                                         heavy.mass_matrix(q)),
                               rtol=1e-9, atol=1e-12)
