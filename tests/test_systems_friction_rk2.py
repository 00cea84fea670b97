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


def test_the_stick_slip_law_is_not_checked_here():
    k, c = bristle_for([0.2445, 0.1819, 0.025], period=1e-3, omega_h=1.0)
    check_rk2_stable(JointFriction(fc=(0.0, 3.0, 0.0), bristle=(k, c)), BPS, 1e-3)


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
