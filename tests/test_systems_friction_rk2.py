"""The regularised friction law against the plant's fixed RK2 step (systems/friction.py
check_rk2_stable): inside |v| < eps the law is a damper of slope max(fc, fs) / eps + fv,
which the coupled arm turns into a decay rate slope (M^-1)_jj; RK2 needs h rate < 2.
Past it a stopped joint chatters in a limit cycle that no safety stop sees, so the
builder refuses it, naming the joint and the largest level the step allows."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake import ScaraParameters, build_closed_loop, simulate
from scara_drake.dynamics import mass_matrix
from scara_drake.simulation import MAX_PLANT_STEP_S, plant_step_s
from scara_drake.systems.friction import (
    JointFriction,
    bristle_for,
    bristle_for_arm,
    check_rk2_stable,
    max_inverse_inertia,
)
from scara_drake.systems.plant import fixed_step_s

BPS = ScaraParameters.nominal().bps()


def _limit(j: int, h: float = 1e-3, eps: float = 1e-2, fv: float = 0.0) -> float:
    # written out: the largest (M^-1)_jj on a 2-degree grid of q2, q3 (M does not depend on
    # q1), then fc = (2 / (h inv) - fv) eps
    g = np.linspace(-math.pi, math.pi, 181)
    q = np.array([[0.0, a, b] for a in g for b in g])
    inv = np.linalg.inv(mass_matrix(q, BPS))[:, j, j].max()
    return (2.0 / (h * inv) - fv) * eps


def test_the_step_is_the_simulations():
    # the builder's check and simulate() take the step from one function: the period up
    # to 1 ms, else the fewest equal steps of at most 1 ms
    assert MAX_PLANT_STEP_S == 1e-3
    for period, step in ((1e-3, 1e-3), (2.5e-4, 2.5e-4), (4e-3, 1e-3), (1.5e-3, 7.5e-4),
                         (1e-2 / 3, 1e-2 / 12)):
        assert fixed_step_s(period) == pytest.approx(step, rel=1e-12)
        assert plant_step_s(period) == pytest.approx(step, rel=1e-12)


def test_the_worst_inverse_inertia_is_the_coupled_arms():
    inv = max_inverse_inertia(BPS)
    ext = np.diag(np.linalg.inv(mass_matrix(np.full(3, math.pi), BPS)))
    assert np.all(inv >= ext - 1e-12)
    for j in range(3):                     # the 5-degree grid finds the 2-degree grid's
        assert 2e-2 / (1e-3 * inv[j]) == pytest.approx(_limit(j), rel=2e-3)
    # the single-joint 1 / M_jj would call the elbow's limit 5.7 N m; it is 1.2
    assert 2e-2 / (1e-3 * inv[1]) == pytest.approx(1.2, abs=0.01)


def test_a_level_past_the_limit_is_refused_naming_the_joint_and_the_limit():
    with pytest.raises(ValueError) as err:
        build_closed_loop(outer_loop="pd", motion=1, flexible=False,
                          joint_friction=JointFriction(fc=(0.0, 1.3, 0.0)))
    text = str(err.value)
    assert text.startswith("joint_friction: the elbow's friction at rest, 1.3 N m")
    cap = float(text.split("Keep max(fc, fs) below ")[1].split(" N m")[0])
    assert cap == pytest.approx(_limit(1), rel=2e-3)
    # the viscous part adds to the slope; a Stribeck peak counts with its fs
    with pytest.raises(ValueError, match="the wrist's friction at rest, 0.4 N m"):
        check_rk2_stable(JointFriction(fc=(0.0, 0.0, 0.1), stribeck=((0.0, 0.0, 0.4),
                                                                     (0.1, 0.1, 0.1))),
                         BPS, 1e-3)
    with pytest.raises(ValueError, match="shoulder"):
        check_rk2_stable(JointFriction(fc=(5.0, 0.0, 0.0), fv=(30.0, 0.0, 0.0)), BPS, 1e-3)
    check_rk2_stable(JointFriction(fc=(5.0, 0.0, 0.0)), BPS, 1e-3)     # 5.2 N m alone
    check_rk2_stable(JointFriction(fc=(0.0, 0.0, 0.1), stribeck=((0.0, 0.0, 0.3),
                                                                 (0.1, 0.1, 0.1))), BPS, 1e-3)


def test_just_below_the_limit_a_stopped_joint_is_quiet_and_a_shorter_step_allows_more():
    # motion 1 moves the shoulder; the elbow (1.1 N m, its limit 1.2) stays stopped: its
    # speed stays far below the sign's 1e-2 rad/s (past the limit it chatters at 0.016)
    r = simulate(build_closed_loop(outer_loop="pd", motion=1, flexible=False,
                                   joint_friction=JointFriction(fc=(0.0, 1.1, 0.0))), 2.0)
    assert r.status.completed and np.abs(r.qd_true[500:, 1]).max() < 1e-3
    # at 4 kHz the step is 0.25 ms: 1.3 N m is inside the limit (4.8 N m)
    loop = build_closed_loop(outer_loop="pd", motion=1, flexible=False, sample_rate_hz=4000.0,
                             joint_friction=JointFriction(fc=(0.0, 1.3, 0.0)))
    r = simulate(loop, 1.0)
    assert r.status.completed and np.abs(r.qd_true[1500:, 1]).max() < 1e-3


G2 = np.linspace(-math.pi, math.pi, 91)
Q2 = np.array([[0.0, a, b] for a in G2 for b in G2])


def _damper_rate(slope, bps=BPS) -> float:
    """Written out: the fastest decay rate [1/s] of v' = -M^-1 diag(slope) v on a 4-degree
    grid (the eigenvalues of M^-1 C, real and non-negative)."""
    inv = np.linalg.inv(mass_matrix(Q2, bps))
    return float(np.linalg.eigvals(inv * np.asarray(slope)[None, None, :]).real.max())


def _stuck_growth(k, c, bps=BPS, h=1e-3) -> float:
    """Written out: the largest |1 + z + z^2 / 2|, z = lambda h, over the eigenvalues of the
    stuck arm [[0, I], [-M^-1 K, -M^-1 C]] on the grid."""
    worst = 0.0
    for inv in np.linalg.inv(mass_matrix(Q2, bps)):
        a = np.block([[np.zeros((3, 3)), np.eye(3)],
                      [-inv @ np.diag(k), -inv @ np.diag(c)]])
        z = np.linalg.eigvals(a) * h
        worst = max(worst, float(np.abs(1 + z + z * z / 2).max()))
    return worst


def _late_speed(friction, monkeypatch=None, motion=1) -> np.ndarray:
    """max |qd_true| per joint over the last 0.5 s of Table 6.4's loop (final gains) on
    ``motion`` (rigid arm); with ``monkeypatch`` the builder's check is bypassed."""
    from scara_drake.gains import FINAL_GAINS

    if monkeypatch is not None:
        import scara_drake.diagrams as diagrams

        monkeypatch.setattr(diagrams, "check_rk2_stable", lambda *a: None)
    r = simulate(build_closed_loop(outer_loop="pd", motion=motion, flexible=False,
                                   gains=FINAL_GAINS, joint_friction=friction))
    assert r.status.completed
    return np.abs(r.qd_true[r.t >= r.t[-1] - 0.5]).max(axis=0)


def test_joints_at_rest_together_are_checked_on_the_coupled_modes(monkeypatch):
    # each joint within its limit alone (5.2 / 1.2 / 0.38 N m), together not: the damper's
    # fastest coupled mode decays at 2673 1/s, past RK2's 2 / h = 2000 1/s
    law = JointFriction(fc=(2.0, 1.0, 0.3), fv=(1.0, 0.5, 0.1))
    slope = np.array(law.fc) / 1e-2 + np.array(law.fv)
    assert all(h_inv * s < 2.0 for h_inv, s in zip(1e-3 * max_inverse_inertia(BPS), slope,
                                                  strict=True))
    rate = _damper_rate(slope)
    assert 1e-3 * rate == pytest.approx(2.673, abs=0.01)
    with pytest.raises(ValueError) as err:
        build_closed_loop(outer_loop="pd", motion=1, flexible=False, joint_friction=law)
    text = str(err.value)
    assert text.startswith("joint_friction: together, the friction at rest (max(fc, fs) = "
                           "(2, 1, 0.3) N m, with fv (1, 0.5, 0.1) N m s/rad)")
    assert "mostly the elbow" in text and "needs below 2000 1/s" in text
    scale = float(text.split("fv together by at most ")[1].split(",")[0])
    assert scale == pytest.approx(2.0 / (1e-3 * rate), rel=5e-3)
    # what the refusal prevents (motion 7, its last 0.5 s): the stopped joints' logged
    # speeds sit at 0.009-0.022 rad/s, about the sign's tolerance, while their angles move
    # 8 times slower (the RK2 limit cycle inside a step); the law scaled to 0.7 of it
    # (inside the limit) is quiet
    assert _late_speed(law, monkeypatch, motion=7).min() > 5e-3
    monkeypatch.undo()
    quiet = JointFriction(fc=tuple(0.7 * x for x in law.fc), fv=tuple(0.7 * x for x in law.fv))
    assert _late_speed(quiet, motion=7).max() < 1e-3


def test_the_single_joint_bristle_is_refused_on_the_arm_and_the_arms_is_quiet(monkeypatch):
    m_min = [0.2445, 0.1819, 0.025]
    k, c = bristle_for(m_min, period=1e-3, omega_h=1.0)
    assert _stuck_growth(k, c) > 20.0                  # RK2 grows the stuck arm 21x a step
    with pytest.raises(ValueError) as err:
        check_rk2_stable(JointFriction(fc=(0.1, 0.1, 0.1), bristle=(k, c)), BPS, 1e-3)
    text = str(err.value)
    assert text.startswith("joint_friction: stuck, the bristle (k = (2.445e+05, 1.819e+05, "
                           "2.5e+04) N m/rad")
    assert "mostly the elbow" in text and "bristle_for_arm(bps, period=...)" in text
    growth = float(text.split("step grows by ")[1].split(" per step")[0])
    assert growth == pytest.approx(_stuck_growth(k, c), rel=0.02)
    ka, ca = bristle_for_arm(BPS, period=1e-3, omega_h=1.0)
    assert _stuck_growth(ka, ca) < 1.0
    check_rk2_stable(JointFriction(fc=(0.1, 0.1, 0.1), bristle=(ka, ca)), BPS, 1e-3)
    # what the refusal prevents: with the refused bristle the stopped joints of motion 1
    # ring at 1e-3 rad/s and more (clipped by the slip projection); the arm's
    # bristle holds them 10 times quieter
    levels = dict(fc=(0.2, 0.15, 0.08), stribeck=((0.3, 0.25, 0.12), (0.05,) * 3))
    bad = _late_speed(JointFriction(bristle=(k, c), **levels), monkeypatch)
    monkeypatch.undo()
    good = _late_speed(JointFriction(bristle=(ka, ca), **levels))
    assert bad.max() > 1e-3 and good.max() < 0.1 * bad.max()


def test_the_arms_bristle_puts_its_stiffest_mode_at_omega():
    for omega_h, zeta in ((1.0, 1.0), (0.5, 0.7), (1.9, 1.0)):
        k, c = bristle_for_arm(BPS, period=1e-3, omega_h=omega_h, damping_ratio=zeta)
        omega = omega_h / 1e-3
        np.testing.assert_allclose(c, 2 * zeta * np.array(k) / omega, rtol=1e-12)
        inv = np.linalg.inv(mass_matrix(Q2, BPS))
        mu = np.linalg.eigvals(inv * (np.array(k) / omega ** 2)[None, None, :]).real
        assert mu.max() == pytest.approx(1.0, rel=3e-3)      # the 5-degree grid's max
        assert _stuck_growth(k, c) < 1.0
    # several plants: the bristle suits every one, its stiffest mode at omega on one of
    # them; sized on one plant alone, it rings past omega on the other
    nominal = ScaraParameters.nominal()
    other = nominal.replace(m3=3 * nominal.m3, I3=3 * nominal.I3).bps()

    def top(k, bps):
        inv = np.linalg.inv(mass_matrix(Q2, bps))
        return np.linalg.eigvals(inv * (np.array(k) / 1e6)[None, None, :]).real.max()

    both = bristle_for_arm([BPS, other], period=1e-3)
    tops = [top(both[0], p) for p in (BPS, other)]
    assert max(tops) == pytest.approx(1.0, rel=3e-3) and min(tops) < 0.99
    for p in (BPS, other):
        assert _stuck_growth(*both, bps=p) < 1.0
    assert max(top(bristle_for_arm(BPS, period=1e-3)[0], other),
               top(bristle_for_arm(other, period=1e-3)[0], BPS)) > 1.01


@pytest.mark.parametrize("bps, kw, match", [
    (BPS[:5], {}, r"bristle_for_arm: bps must be 6 finite base parameters"),
    (np.append(BPS[:5], math.nan), {}, r"bristle_for_arm: bps must be 6 finite"),
    ([], {}, r"bristle_for_arm: bps must be 6 finite"),
    (BPS, dict(period=0.0), r"bristle_for_arm: period must be a positive number, got 0.0"),
    (BPS, dict(omega_h=-1.0), r"bristle_for_arm: omega_h must be a positive number"),
    (BPS, dict(damping_ratio=True), r"bristle_for_arm: damping_ratio must be a positive"),
    (-BPS, {}, r"bristle_for_arm: the base parameters .* not positive definite"),
])
def test_bristle_for_arm_refuses_bad_input_by_name(bps, kw, match):
    args = dict(period=1e-3)
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        bristle_for_arm(bps, **args)


def test_the_refusal_in_full_with_a_viscous_part_and_a_limit_below_1_n_m():
    # the wrist: 0.4 N m with fv 0.5 N m s/rad; its limit (2 / (h inv) - fv) eps = 0.376 N m
    inv = max_inverse_inertia(BPS)[2]
    with pytest.raises(ValueError) as err:
        check_rk2_stable(JointFriction(fc=(0.0, 0.0, 0.4), fv=(0.0, 0.0, 0.5)), BPS, 1e-3)
    cap = (2.0 / (1e-3 * inv) - 0.5) * 1e-2
    assert cap == pytest.approx(0.3756, abs=1e-3)
    assert str(err.value) == (
        "joint_friction: the wrist's friction at rest, 0.4 N m (with fv 0.5 N m s/rad), is a "
        "damper of slope 40.5 N m s/rad inside the sign's tolerance 0.01 rad/s, which the "
        f"plant's fixed 1 ms RK2 step cannot integrate on this arm (max_q (M^-1)_jj = "
        f"{inv:.4g} 1/(kg m^2)): the joint would chatter. Keep max(fc, fs) below {cap:.4g} "
        "N m, or raise velocity_tolerance, or the sample rate (a shorter step)")
    # a 4 kHz step names itself, and the shoulder is named as such
    with pytest.raises(ValueError) as err:
        check_rk2_stable(JointFriction(fc=(25.0, 0.0, 0.0)), BPS, 2.5e-4)
    assert str(err.value).startswith("joint_friction: the shoulder's friction at rest, 25 N m")
    assert "fixed 0.25 ms RK2 step" in str(err.value)


def test_with_the_arms_bristle_rk2_and_rk3_agree_where_the_joints_stop():
    """Motion 1 (final gains) with the stick-slip law at 0.2 / 0.15 / 0.08 N m and a
    Stribeck peak to 0.3 / 0.25 / 0.12 N m: the fixed RK2 step and the error-controlled RK3
    at 1e-10 end within 1 count on every joint (measured 0.31 / 0.33 / 0.12; the
    single-joint bristle, bypassing the builder's check, leaves the elbow 16.4 counts
    apart)."""
    from scara_drake.constants import COUNTS_PER_RAD
    from scara_drake.gains import FINAL_GAINS

    law = JointFriction(fc=(0.2, 0.15, 0.08), stribeck=((0.3, 0.25, 0.12), (0.05,) * 3),
                        bristle=bristle_for_arm(BPS, period=1e-3))
    ends = []
    for integrator in ("runge_kutta2", "runge_kutta3"):
        r = simulate(build_closed_loop(outer_loop="pd", motion=1, gains=FINAL_GAINS,
                                       joint_friction=law), integrator=integrator,
                     accuracy=1e-10)
        assert r.status.completed
        ends.append(r.q_true[-1])
    gap = np.abs(ends[0] - ends[1]) * np.asarray(COUNTS_PER_RAD)
    assert np.all(gap < 1.0), gap


def test_a_viscous_level_too_large_alone_is_named_as_such():
    # fv alone past 2 / (h max (M^-1)_jj): no Coulomb level helps, so the refusal names fv
    inv = max_inverse_inertia(BPS)[2]
    limit = 2.0 / (1e-3 * inv)
    with pytest.raises(ValueError) as err:
        check_rk2_stable(JointFriction(fv=(0.0, 0.0, 1.2 * limit)), BPS, 1e-3)
    text = str(err.value)
    assert text.startswith("joint_friction: the wrist's friction at rest, 0 N m")
    assert f"Keep fv below {limit:.4g} N m s/rad (fv alone is too large)" in text
    assert "Keep max(fc, fs)" not in text
    check_rk2_stable(JointFriction(fv=(0.0, 0.0, 0.9 * limit)), BPS, 1e-3)
