"""Survivor tests for scara_drake/arm_loop.py's gains (issue 26), written after its run with
tests/test_arm_loop_late_mutants.py (a new file, so that its writing reset no verdict).

Yardsticks: eqs. 3.3 / 4.4, kp = (2 pi wd)^2 and kd = 2 zeta (2 pi wd), in the pd block's
D matrix (eq. 5.2: u = qdd_ref + kp (q_ref - q) + kd (qd_ref - qd_hat)); the default wd by
the 6 dB rule on the loop's own sampling (a slower servo rate gives a lower wd).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from scara_drake.arm import load_arm
from scara_drake.diagrams import build_closed_loop
from scara_drake.loop_config import LoopConfig
from scara_drake.systems.arm_blocks import ArmGains, ArmHardware, ArmMove, equal_bandwidth_gains

ROOT = Path(__file__).resolve().parent.parent
MOVE = ArmMove((0.2, 0.5), (1.0, -0.4), 1.0)


def _pd_gains(cl) -> tuple[np.ndarray, np.ndarray]:
    """(kp, kd) of the built pd block: eq. 5.2's D = [[kp, kd, I, -kp - kd/T], ...]."""
    D = cl.subsystem("pd").D()
    n = cl.plant_arm.num_joints
    return np.diag(D[:n, :n]), np.diag(D[:n, n:2 * n])


def test_given_gains_are_the_pd_blocks():
    arm = load_arm(ROOT / "sdf" / "two_link.sdf")
    cl = build_closed_loop(LoopConfig(outer_loop="pd", motion=MOVE, plant_params=arm,
                                      gains=ArmGains((10.0, 12.0), (1.0, 0.7))))
    kp, kd = _pd_gains(cl)
    w = 2 * math.pi * np.array([10.0, 12.0])
    np.testing.assert_allclose(kp, w ** 2, rtol=1e-14)
    np.testing.assert_allclose(kd, 2 * np.array([1.0, 0.7]) * w, rtol=1e-14)


def test_default_gains_follow_the_loops_own_servo_rate():
    """At 500 Hz the 6 dB rule's wd is the one of 500 Hz, well below 1 kHz's."""
    arm = load_arm(ROOT / "sdf" / "two_link.sdf")
    hw = ArmHardware(servo_rate_hz=500.0)
    cl = build_closed_loop(LoopConfig(outer_loop="pd", motion=MOVE, plant_params=arm,
                                      hardware=hw))
    wd = np.array(equal_bandwidth_gains(2, hw).wd_hz)
    wd_1khz = np.array(equal_bandwidth_gains(2, ArmHardware()).wd_hz)
    assert np.all(wd < 0.9 * wd_1khz)
    kp, kd = _pd_gains(cl)
    np.testing.assert_allclose(kp, (2 * math.pi * wd) ** 2, rtol=1e-12)
    np.testing.assert_allclose(kd, 2 * (2 * math.pi * wd), rtol=1e-12)
    assert cl.period == 2e-3


def test_the_loop_carries_its_config_and_both_arms():
    """What a run and its report read back: the config given, the plant arm and the
    decoupler's model arm (here a 7 % perturbed one of the same file)."""
    arm = load_arm(ROOT / "sdf" / "two_link.sdf")
    model = arm.perturbed(0.07, np.ones(6))
    cfg = LoopConfig(outer_loop="pd", motion=MOVE, plant_params=arm, model_params=model)
    cl = build_closed_loop(cfg)
    assert cl.config is cfg and cl.plant_arm is arm and cl.model_arm is model
    assert np.max(np.abs(cl.model_arm.standard_parameters - arm.standard_parameters)) > 0.01
