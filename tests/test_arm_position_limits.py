"""An arm file's position limits in the loop (the SCARA's stoppers for any arm): the
builder refuses a move beyond them, a run that passes one stops there naming the joint,
and a diverged run names the joint that ran away. Yardsticks: the files' own XML read with
ElementTree, the record's own samples, the free fall of a joint pushed by a constant torque.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from scara_drake.arm import load_arm, position_limits
from scara_drake.diagrams import build_closed_loop
from scara_drake.loop_config import LoopConfig
from scara_drake.simulation import simulate
from scara_drake.systems.arm_blocks import ArmGains, ArmHardware, ArmMove

ROOT = Path(__file__).resolve().parent.parent
PUMA = ROOT / "sdf" / "puma560.urdf"
FOUR = ROOT / "tests" / "data" / "four_link.urdf"
GEARED = ROOT / "tests" / "data" / "geared_arm.urdf"
TWO_LINK = ROOT / "sdf" / "two_link.sdf"


def _urdf_limits(path: Path, names) -> tuple[np.ndarray, np.ndarray]:
    joints = {j.get("name"): j for j in ET.parse(path).getroot().iter("joint")
              if j.get("type") is not None}
    lo, hi = [], []
    for n in names:
        lim = joints[n].find("limit")
        if joints[n].get("type") == "continuous" or lim is None:
            lo.append(-math.inf), hi.append(math.inf)
        else:
            lo.append(float(lim.get("lower"))), hi.append(float(lim.get("upper")))
    return np.array(lo), np.array(hi)


@pytest.mark.parametrize("path", [PUMA, FOUR, GEARED])
def test_position_limits_are_the_files(path):
    arm = load_arm(path)
    lo, hi = position_limits(arm)
    want_lo, want_hi = _urdf_limits(path, arm.joint_names)
    np.testing.assert_array_equal(lo, want_lo)
    np.testing.assert_array_equal(hi, want_hi)


def test_the_sdfs_limits_are_read_too():
    arm = load_arm(TWO_LINK)
    lo, hi = position_limits(arm)
    np.testing.assert_array_equal(lo, [-3.14159, -3.14159])
    np.testing.assert_array_equal(hi, [3.14159, 3.14159])


@pytest.mark.parametrize("what, start, end, joint, shown", [
    ("q_end", (0.0, 0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 4.0, 0.0, 0.0, 0.0, 0.0), "joint2",
     "229.2 deg"),
    ("q_start", (0.0, 0.0, 0.0, 0.0, -1.8, 0.0), (0.0,) * 6, "joint5", "-103.1 deg"),
])
def test_a_move_beyond_the_files_limits_is_refused_by_name(what, start, end, joint, shown):
    arm = load_arm(PUMA)
    assert joint in arm.joint_names
    with pytest.raises(ValueError, match=rf"motion\.{what}: joint '{joint}' at {shown} is "
                                         rf"beyond the limits of puma560\.urdf \["):
        build_closed_loop(LoopConfig(outer_loop="pd", motion=ArmMove(start, end, 1.0),
                                     plant_params=arm))
    # exactly at a limit is inside
    lo, hi = position_limits(arm)
    k = arm.joint_names.index(joint)
    q = list(end)
    q[k] = hi[k]
    build_closed_loop(LoopConfig(outer_loop="pd", motion=ArmMove(q, q, 1.0), plant_params=arm))


def test_a_prismatic_limit_is_shown_in_metres():
    arm = load_arm(FOUR)
    k = arm.joint_names.index("lift")
    q0 = [0.0] * arm.num_joints
    q1 = list(q0)
    q1[k] = 0.6
    with pytest.raises(ValueError, match=r"joint 'lift' at 0\.6 m is beyond the limits of "
                                         r"four_link\.urdf \[0 m, 0\.5 m\]"):
        build_closed_loop(LoopConfig(outer_loop="pd", motion=ArmMove(q0, q1, 1.0),
                                     plant_params=arm))


@pytest.mark.filterwarnings("ignore::scara_drake.arm_loop.UnactuatedJointWarning")
def test_a_run_that_passes_a_limit_stops_there_naming_the_joint():
    """The geared arm's j2 (limits +/-2.5 rad) held at 2.45 rad by a weak PD (0.3 Hz) while
    a constant 3 N m pushes it up: it passes 2.5 rad, and the run stops at the first sample
    beyond it (the record ends there, every earlier sample inside)."""
    arm = load_arm(GEARED)
    n = arm.num_joints
    k = arm.joint_names.index("j2")
    q0 = [0.0] * n
    q0[k] = 2.45
    hw = ArmHardware(quantize=False, dac=False)
    gains = ArmGains(wd_hz=(0.3,) * n, zeta=(1.0,) * n)
    cl = build_closed_loop(LoopConfig(outer_loop="pd", motion=ArmMove(q0, q0, 0.5),
                                      plant_params=arm, hardware=hw, gains=gains,
                                      error_bound_rad=10.0))
    d = np.zeros(n)
    d[k] = 3.0
    r = simulate(cl, 5.0, disturbance_torque=d)
    assert not r.status.completed and r.status.reason == "joint_limit"
    assert r.status.joint == "j2"
    assert r.q_true[-1, k] > 2.5 and np.all(r.q_true[:-1, k] <= 2.5)
    assert r.status.time == pytest.approx(r.t[-1])
    assert "j2 passed its limit (" in r.status.message and "143.2 deg" in r.status.message
    assert r.t[-1] < 5.0


@pytest.mark.filterwarnings("ignore::scara_drake.arm_loop.UnactuatedJointWarning")
def test_a_diverged_arm_run_names_the_joint_that_ran_away():
    """The geared arm's j3 alone (continuous: no limit; j1, j2 locked) with a PD far beyond
    the 6 dB rule at 1 kHz (400 Hz: its sampled loop unstable): the run diverges, names j3,
    and its record holds finite samples only (a move perturbs the loop: at rest with the
    perfect model an unstable loop stays at its equilibrium). With j2 and j3 and j2 at
    400 Hz it diverges too, j2 named as the joint that passed its limit (+/-2.5 rad) first,
    as the SCARA's runs name the joint that hit a stopper first."""
    hw = ArmHardware(quantize=False, dac=False)

    def run(joints, start, end, wd_hz):
        cl = build_closed_loop(LoopConfig(
            outer_loop="pd", motion=ArmMove(start, end, 0.5),
            plant_params=load_arm(GEARED, joints=joints), hardware=hw,
            gains=ArmGains(wd_hz=wd_hz, zeta=(0.7,) * len(joints)), error_bound_rad=1e300))
        return simulate(cl, 3.0)

    r = run(("j3",), (0.1,), (0.2,), (400.0,))
    assert r.status.reason == "diverged" and r.status.joint == "j3", r.status
    assert r.status.message.startswith("the loop diverged: j3 ran away; ")
    assert r.t[-1] <= r.status.time < 3.0
    for v in r.signals.values():
        assert np.all(np.isfinite(v))
    r = run(("j2", "j3"), (0.3, 0.1), (0.4, 0.2), (400.0, 5.0))
    assert (r.status.reason, r.status.joint) == ("diverged", "j2"), r.status
    k = int(np.argmax(np.abs(r.q_true[:, 0]) > 2.5))      # the first sample beyond 2.5 rad
    assert k > 0 and np.all(np.abs(r.q_true[:k, 0]) <= 2.5)
    assert (f"j2 ran away; it left the safe range first (its limit at "
            f"{np.degrees(r.q_true[k, 0]):.4g} deg at t = {r.t[k]:.4f} s)") in r.status.message


def test_a_scara_motion_starting_at_a_stopper_is_refused():
    """The SCARA's run stops where |q| >= 320 deg (section 2.1's stoppers): a motion that
    starts there would stop at t = 0, so the builders refuse it; just inside runs."""
    from scara_drake.batched import simulate_corners
    from scara_drake.parameters import ScaraParameters
    from scara_drake.trajectory import PointToPoint
    lim = ScaraParameters.nominal().q_limit
    for start in (lim, -lim):
        move = PointToPoint((0.0, start, 0.0), (0.0, 0.9 * start, 0.0), v_max=1.0, a_max=1.0)
        with pytest.raises(ValueError, match=r"motion starts at or beyond the \+/-320 deg "
                                             r"stoppers"):
            build_closed_loop(LoopConfig(motion=move))
        with pytest.raises(ValueError, match=r"at or beyond the \+/-320 deg stoppers"):
            simulate_corners(move, [ScaraParameters.nominal()])
    inside = np.nextafter(lim, 0.0)
    move = PointToPoint((0.0, inside, 0.0), (0.0, 0.9 * inside, 0.0), v_max=1.0, a_max=1.0)
    r = simulate(build_closed_loop(LoopConfig(motion=move)), 0.05)
    assert r.status.completed
