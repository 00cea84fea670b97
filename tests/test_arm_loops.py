"""loops / requirements for any arm (issue 23): the sampled-data pd + computed-torque loop
on the rigid model (scara_drake.analysis.arm_loops) and its CLI (``--arm``).

Yardsticks: the double integrator behind the hold, in closed form: its ZOH equivalent
T^2 (z + 1) / (2 (z - 1)^2), and with a computation delay Tc = lambda T (the input acting
on [kT + Tc, (k+1)T + Tc)) its pulse response y[1] = T^2 (1 - lambda)^2 / 2,
y[m >= 2] = T^2 (2m - 1 - 2 lambda) / 2, summed in closed form; crossover and margins found
on it by root finding; the decoupled FRF of the analysis (App. G's linearisation).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq
from test_arm_cli import TWO_LINK, _one_line
from test_arm_loop import damped_rotor_urdf

from scara_drake import cli
from scara_drake.analysis.arm_loops import (
    arm_check_requirements,
    arm_open_loop,
    decoupled_state_space,
)
from scara_drake.analysis.decoupling import decoupled_frf, worst_case_decoupling
from scara_drake.arm import load_arm
from scara_drake.systems.arm_blocks import ArmGains, ArmHardware, equal_bandwidth_gains
from scara_drake.systems.arm_outer_loops import default_gains

T = 1e-3


def _double_integrator(f, lam=0.0):
    w = np.exp(-2j * math.pi * np.asarray(f) * T)              # z^-1
    return T * T / 2 * ((1 - lam) ** 2 * w + 2 * (w / (1 - w) ** 2 - w)
                        - (1 + 2 * lam) * w * w / (1 - w))


def _loop(f, g, j=0, lam=0.0):
    z = np.exp(2j * math.pi * np.asarray(f) * T)
    return (g.kp[j] + g.kd[j] * (1 - 1 / z) / T) * _double_integrator(f, lam)


@pytest.fixture(scope="module")
def two_link():
    return load_arm(TWO_LINK)


@pytest.mark.parametrize("delay", [0.0, 2e-4])
def test_perfect_model_loop_is_the_double_integrator_behind_the_hold(two_link, delay):
    hw = ArmHardware(delay_s=delay)
    la = arm_open_loop(two_link, [0.3, 1.1], hardware=hw)
    g = equal_bandwidth_gains(2, hw)
    assert la.gains == g and la.closed_loop_stable
    lam = delay / T
    for j in range(2):
        ref = _loop(la.freqs_hz, g, j, lam)
        assert np.max(np.abs(la.L[:, j] / ref - 1)) < 1e-9
        # crossover, phase and gain margins of the closed form, by root finding
        fc = brentq(lambda f, j=j: abs(_loop(f, g, j, lam)) - 1.0, 1.0, 400.0)
        pm = 180.0 + math.degrees(np.angle(_loop(fc, g, j, lam)))
        f180 = brentq(lambda f, j=j: _loop(f, g, j, lam).imag, fc, 499.0)
        gm = -20 * math.log10(abs(_loop(f180, g, j, lam)))
        m = la.joints[j].margins
        assert m.crossover_hz == pytest.approx(fc, rel=2e-3)
        assert m.phase_margin_deg == pytest.approx(pm, abs=0.2)
        assert m.gain_margin_db == pytest.approx(gm, abs=0.05)
        assert m.sensitivity_peak_db == pytest.approx(6.0, abs=0.01)     # the tuner's rule
    if delay == 0.0:
        assert la.joints[0].crossover_hz == pytest.approx(107.7, abs=0.1)


def test_equal_bandwidth_gains_names_a_bad_zeta_or_limit():
    """A non-positive damping or a NaN limit is the caller's value, not 'no natural
    frequency meets the rule' (what they were reported as)."""
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match=r"zeta must be positive"):
            equal_bandwidth_gains(2, zeta=bad)
    for bad in (float("nan"), float("inf")):
        with pytest.raises(ValueError, match=r"limit_db must be a finite"):
            equal_bandwidth_gains(2, limit_db=bad)
    with pytest.raises(ValueError, match=r"no natural frequency above 0.1 Hz meets the -3"):
        equal_bandwidth_gains(2, limit_db=-3.0)        # a peak below 0 dB: unreachable
    for outer in ("pd_lowpass", "observer_corrector"):
        with pytest.raises(ValueError, match=r"zeta must be positive"):
            default_gains(outer, 2, zeta=-1.0)
        with pytest.raises(ValueError, match=r"limit_db must be a finite"):
            default_gains(outer, 2, limit_db=float("nan"))


_DAMPED_JOINT = damped_rotor_urdf("damped_joint", 1e-3, 0.3)


@pytest.mark.parametrize("outer", ["pd", "pd_lowpass"])
def test_a_damped_joints_loop_carries_the_sampled_damping(tmp_path, outer):
    """I q'' + b q' = tau held, tau = I u + b qd_fb (the decoupler adds the file's b on the
    velocity it reads): sampled, b qd_fb lags the plant's b v, so the decoupled joint is
    not 1/s^2 (b / I = 300 1/s moves the 6 dB peak to 3.8 dB). Reference: the held
    plant's exact discretisation behind the delay, Pd(z) = C (z - Phi)^-1 (G0 + G1 / z),
    closed by hand: q / u = I Pd / (1 - b V(z) Pd) with V the backward difference (and
    its Tustin lowpass)."""
    import scipy.linalg
    path = tmp_path / "damped.urdf"
    path.write_text(_DAMPED_JOINT)
    arm = load_arm(path)
    inertia, b, tc = 1e-3, 0.3, 2e-4
    hw = ArmHardware(delay_s=tc)
    f = np.geomspace(0.5, 450.0, 300)
    la = arm_open_loop(arm, [0.0], hardware=hw, freqs_hz=f, outer_loop=outer)
    g = la.gains
    A = np.array([[0.0, 1.0], [0.0, -b / inertia]])
    Bc = np.array([[0.0], [1.0 / inertia]])

    def held(t):                 # (e^(A t), int_0^t e^(A s) ds B)
        Z = np.zeros((3, 3))
        Z[:2, :2], Z[:2, 2:] = A, Bc
        E = scipy.linalg.expm(Z * t)
        return E[:2, :2], E[:2, 2:]

    phi, _ = held(T)
    e1, g_tc = held(tc)
    e2, g_rest = held(T - tc)
    G0, G1 = g_rest, e2 @ g_tc          # this sample's torque after Tc, the last one before
    z = np.exp(2j * math.pi * f * T)
    Pd = np.array([(np.linalg.solve(zz * np.eye(2) - phi, G0 + G1 / zz))[0, 0] for zz in z])
    V = (1.0 - 1.0 / z) / T
    if outer == "pd_lowpass":
        wl, zl = 2 * math.pi * g.lowpass_hz[0], g.lowpass_damping[0]
        c = 2.0 / T
        s_ = c * (z - 1) / (z + 1)
        V = V * wl * wl / (s_ * s_ + 2 * zl * wl * s_ + wl * wl)
    Pu = inertia * Pd / (1.0 - b * V * Pd)
    L = (g.kp[0] + g.kd[0] * V) * Pu
    np.testing.assert_allclose(la.L[:, 0], L, rtol=1e-8)
    if outer == "pd":
        peak = 20 * math.log10(np.max(np.abs(1.0 / (1.0 + L))))
        assert peak < 5.0 and la.joints[0].sensitivity_peak_db == pytest.approx(peak, abs=0.05)
    assert la.closed_loop_stable


def test_model_error_loop_is_the_decoupled_frf_and_unstable_gains_are_flagged(two_link):
    q = np.array([0.4, -0.9])
    model = two_link.perturbed(0.07, np.array([1, -1, 1, -1, 1, 1.0]))
    ss = decoupled_state_space(two_link, model, q)
    f = np.array([0.5, 3.0, 10.0, 80.0])
    G = np.stack([ss.C @ np.linalg.solve(2j * math.pi * fk * np.eye(4) - ss.A, ss.B)
                  for fk in f])
    ref = decoupled_frf(q, f, plant_params=two_link, model_params=model)
    assert np.max(np.abs(G - ref)) < 1e-9 * np.max(np.abs(ref))
    la = arm_open_loop(two_link, q, model=model)
    perfect = arm_open_loop(two_link, q)
    assert np.max(np.abs(la.L - perfect.L)) > 1e-3 * np.max(np.abs(perfect.L[-1]))
    assert arm_open_loop(two_link, q, gains=ArmGains((60.0,) * 2, (1.0,) * 2)) \
        .closed_loop_stable
    assert not arm_open_loop(two_link, q, gains=ArmGains((150.0,) * 2, (1.0,) * 2)) \
        .closed_loop_stable


def test_requirements_are_the_worst_case_margin_and_the_bandwidth(two_link):
    cfgs = {"a": np.radians([20.0, 30.0]), "b": np.radians([0.0, 90.0])}
    rep = arm_check_requirements(two_link, cfgs, error=0.07)
    margins = {k: worst_case_decoupling(0.07, q, params=two_link).margin_db
               for k, q in cfgs.items()}
    worst = min(margins, key=margins.get)
    assert rep.worst_decoupling_configuration == worst
    assert rep.worst_decoupling_margin_db == margins[worst] == pytest.approx(5.92, abs=0.01)
    assert rep.passed and rep.decoupled and rep.bandwidth_ok
    for j in range(2):
        assert rep.min_bandwidth_hz[j] == min(
            rep.details[k]["joints"][j]["bandwidth_hz"] for k in cfgs)
    assert all(b > 150.0 for b in rep.min_bandwidth_hz)
    slow = arm_check_requirements(two_link, cfgs, gains=ArmGains((3.0,) * 2, (1.0,) * 2))
    assert slow.decoupled and not slow.bandwidth_ok and not slow.passed
    assert all(b < 10.0 for b in slow.min_bandwidth_hz)


def test_loops_and_requirements_cli_with_an_arm(two_link, capsys):
    rc = cli.main(["loops", "--arm", TWO_LINK, "--q", "20,30", "--delay-ms", "0.2",
                   "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and len(out["configurations"]) == 1
    la = arm_open_loop(two_link, np.radians([20.0, 30.0]),
                       hardware=ArmHardware(delay_s=2e-4))
    got = out["configurations"][0]["joints"]
    for j in range(2):
        assert got[j]["crossover_hz"] == pytest.approx(la.joints[j].crossover_hz, rel=1e-12)
        assert got[j]["sensitivity_peak_db"] == pytest.approx(6.0, abs=0.01)
    assert cli.main(["requirements", "--arm", TWO_LINK, "--q", "20,30", "--q", "0,90"]) == 0
    text = capsys.readouterr().out
    assert "PASSED" in text and "worst margin 5.92 dB at [20,30]" in text
    assert cli.main(["requirements", "--arm", TWO_LINK, "--wd-hz", "3"]) == 1
    assert "bandwidth > 10 Hz: NO" in capsys.readouterr().out
    _one_line(capsys, ["loops", "--arm", TWO_LINK, "--wd-hz", "10,20,30"], "--wd-hz")


def test_the_librarys_open_loop_and_check_requirements_take_an_arm(two_link):
    from scara_drake.analysis.loops import check_requirements, open_loop
    q = np.radians([20.0, 30.0])
    hw = ArmHardware(servo_rate_hz=2000.0)
    la = open_loop(q, plant_params=two_link, hardware=hw)
    ref = arm_open_loop(two_link, q, hardware=hw)
    np.testing.assert_array_equal(la.L, ref.L)
    assert la.gains.wd_hz[0] > 1.9 * arm_open_loop(two_link, q).gains.wd_hz[0]  # 2x rate
    rep = check_requirements("pd", plant_params=two_link, configurations={"a": q})
    assert rep.passed and rep.worst_decoupling_margin_db == pytest.approx(5.92, abs=0.01)
    with pytest.raises(ValueError, match="rigid model.*delay_s"):
        open_loop(q, plant_params=two_link, delay_s=1e-4)
    with pytest.raises(ValueError, match="'decentralized'"):
        open_loop(q, plant_params=two_link, outer_loop="decentralized")
    oc = open_loop(q, plant_params=two_link, outer_loop="observer_corrector")
    np.testing.assert_array_equal(oc.L, arm_open_loop(two_link, q,
                                                      outer_loop="observer_corrector").L)
    with pytest.raises(ValueError, match="ArmHardware is for an Arm"):
        open_loop(np.zeros(3), hardware=hw)
    with pytest.raises(ValueError, match="configurations"):
        check_requirements("pd", plant_params=two_link)


def test_the_librarys_tune_takes_an_arm_and_is_the_equal_bandwidth_rule(two_link, capsys):
    """tune(plant_params=arm): the gains of tune --arm (equal_bandwidth_gains), its loop
    the closed-form double integrator's (crossover where |L| = 1, brentq), and with each
    configuration's 7 % worst model every joint's peak at its worst configuration."""
    from scara_drake.analysis import tune
    res = tune("pd", plant_params=two_link)
    ref = equal_bandwidth_gains(2)
    assert res.gains == ref and res.outer_loop == "pd"
    rc = cli.main(["tune", "--arm", TWO_LINK, "--json"])
    cli_rows = json.loads(capsys.readouterr().out)["table"]
    assert rc == 0 and [r["wd_hz"] for r in cli_rows] == list(res.gains.wd_hz)
    xo = brentq(lambda f: abs(_loop(f, ref)) - 1.0, 20.0, 400.0, xtol=1e-10)
    for row in res.table():
        assert row["crossover_hz"] == pytest.approx(xo, abs=1e-3)
        assert 5.99 < row["sensitivity_peak_db"] <= 6.0 + 1e-9     # the 6 dB rule
        assert row["kp"] == pytest.approx((2 * math.pi * row["wd_hz"]) ** 2)
        assert row["worst_configuration"] == "zero"
    fast = tune("pd", plant_params=two_link, hardware=ArmHardware(servo_rate_hz=2000.0))
    assert fast.gains == equal_bandwidth_gains(2, ArmHardware(servo_rate_hz=2000.0))
    assert fast.gains.wd_hz[0] > 1.9 * ref.wd_hz[0]
    cfgs = {"a": np.zeros(2), "b": np.radians([30.0, 60.0])}
    models = {k: two_link.perturbed(0.07, worst_case_decoupling(0.07, q, params=two_link)
                                    .signs) for k, q in cfgs.items()}
    wc = tune("pd", plant_params=two_link, configurations=cfgs, model_params=models)
    assert wc.gains == ref                          # the rule's gains, not shrunk
    for j in range(2):
        peaks = {k: arm_open_loop(two_link, q, model=models[k]).joints[j].sensitivity_peak_db
                 for k, q in cfgs.items()}
        k = max(peaks, key=peaks.get)
        assert wc.worst_configuration[j] == k
        assert wc.sensitivity_peak_db[j] == pytest.approx(peaks[k], abs=1e-12)
    assert wc.sensitivity_peak_db[1] == pytest.approx(7.03, abs=0.005)  # elbow, at [0, 0]
    for bad, match in (({"outer_loop": "decentralized"}, "'decentralized'"),
                       ({"n_freq": 10}, "unknown option.*n_freq"),
                       ({"model_params": {"a": models["a"]}, "configurations": cfgs},
                        "one model per configuration"),
                       ({"limit_db": -1.0}, "limit_db")):
        kw = {"outer_loop": "pd", **bad}
        with pytest.raises(ValueError, match=match):
            tune(kw.pop("outer_loop"), plant_params=two_link, **kw)


def test_a_loop_below_half_power_at_the_grids_start_has_at_most_that_bandwidth():
    """A 0.02 Hz PD (closed-loop bandwidth 2.48 wd = 0.05 Hz on 1/s^2 with zeta = 1) is
    below |T| = 1/sqrt 2 at the grid's first frequency: its bandwidth is at most that
    frequency, not 'above the grid'; arm_check_requirements read the margins' None as the
    grid's top frequency and passed it against 10 Hz (audit, 2026-12-24)."""
    arm = load_arm(TWO_LINK)
    slow = ArmGains(wd_hz=(0.02, 0.02), zeta=(1.0, 1.0))
    la = arm_open_loop(arm, np.zeros(2), gains=slow)
    f0 = float(la.freqs_hz[0])
    assert f0 > 2.48 * 0.02
    for j, jl in enumerate(la.joints):
        T0 = abs(la.L[0, j] / (1 + la.L[0, j]))
        assert T0 < 2 ** -0.5 and jl.margins.bandwidth_hz is None
        assert jl.bandwidth_hz == f0 and jl.as_dict()["bandwidth_hz"] == f0
    rep = arm_check_requirements(arm, {"zero": np.zeros(2)}, gains=slow, error=0.0)
    assert not rep.bandwidth_ok and rep.min_bandwidth_hz == (f0, f0)
    # an ordinary loop keeps its margins' bandwidth
    la = arm_open_loop(arm, np.zeros(2))
    assert [jl.bandwidth_hz for jl in la.joints] == [jl.margins.bandwidth_hz for jl in la.joints]
