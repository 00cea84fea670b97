"""Survivor tests of arm_loop.py's `check_arm_config` with a wiring function (review 24,
docs/mutation.md)."""

from __future__ import annotations

from pathlib import Path

import pytest

from scara_drake.arm import load_arm
from scara_drake.loop_config import LoopConfig
from scara_drake.systems.arm_blocks import ArmMove
from scara_drake.systems.arm_outer_loops import ArmGains

TWO_LINK = Path(__file__).resolve().parents[1] / "sdf" / "two_link.sdf"


def test_an_arms_motion_refusal_lists_its_joints():
    with pytest.raises(ValueError) as err:
        LoopConfig(plant_params=load_arm(TWO_LINK), motion=6)
    assert str(err.value) == (
        "motion must be an ArmMove of the arm's 2 joints (shoulder, elbow) or another "
        "reference of them (an identification.ArmExcitation), got 6")


def test_unstable_gains_on_an_arm_name_the_joint_by_its_name():
    """A 300 Hz PD on the elbow at the 1 kHz servo is unstable (the shoulder's 20 Hz is
    not): the refusal names the elbow, not "joint 1"."""
    with pytest.raises(ValueError) as err:
        LoopConfig(plant_params=load_arm(TWO_LINK), outer_loop="pd",
                   motion=ArmMove((0.2, 0.5), (0.3, 0.4), 1.0),
                   gains=ArmGains(wd_hz=(20.0, 300.0), zeta=(1.0, 1.0)))
    assert str(err.value).startswith(
        "unstable gains: outer_loop='pd' with elbow's wd_hz = 300, zeta = 1 (kp = ")
