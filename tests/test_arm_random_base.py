"""Base parameters of random arms against Pinocchio's joint torque regressor.

For random arms of tests/random_arms.py (oblique axes, and axes along frame axes so that
consecutive axes are parallel or perpendicular, with prismatic joints; a horizontal SCARA
with a vertical prismatic axis; an SDF with zero gravity), ``arm.base_parameters()``
reproduces Pinocchio's ``rnea`` as ``Y(q, qd, qdd) beta`` at random states, and its count
is the rank of Pinocchio's ``computeJointTorqueRegressor`` stacked over 60 random states
(columns normalised, singular values below 1e-9 of the largest dropped; the gap between
the last kept and the first dropped is checked to be wide).
"""

from __future__ import annotations

import numpy as np
import pytest
from random_arms import PinArm, random_arm, write

from scara_drake.arm import load_arm

pytest.importorskip("pinocchio")

RRPR = ("revolute", "prismatic", "revolute", "revolute")
SIX = ("revolute", "revolute", "prismatic", "revolute", "continuous", "revolute")


def _scara(seed: int):
    """Three vertical revolute axes and a vertical prismatic one (the SCARA's kinematics,
    gravity along the axes): many parameters drop out."""
    spec = random_arm(seed, types=("revolute", "revolute", "revolute", "prismatic"),
                      aligned=True)
    for j in spec.moving:
        j.axis = np.array([0.0, 0.0, 1.7])
    for j in spec.joints:
        j.rpy = np.zeros(3)
    return spec


CASES = {
    "oblique-0": lambda: random_arm(0),
    "oblique-1": lambda: random_arm(1),
    "oblique-3": lambda: random_arm(3),
    "aligned-rprr-10": lambda: random_arm(10, types=RRPR, aligned=True),
    "aligned-rprr-12": lambda: random_arm(12, types=RRPR, aligned=True),
    "aligned-ppp-20": lambda: random_arm(20, types=("prismatic",) * 3, aligned=True),
    "aligned-six-30": lambda: random_arm(30, types=SIX, aligned=True),
    "aligned-six-31": lambda: random_arm(31, types=SIX, aligned=True),
    "scara-40": lambda: _scara(40),
}


def test_the_aligned_cases_have_parallel_and_perpendicular_consecutive_axes():
    """Every joint origin without rpy: the axes are written in aligned frames."""
    kinds = set()
    for name in ("aligned-rprr-10", "aligned-rprr-12", "aligned-six-30", "aligned-six-31"):
        spec = CASES[name]()
        assert not any(np.any(j.rpy) for j in spec.joints if j.name != "tool_weld")
        axes = [j.axis / np.linalg.norm(j.axis) for j in spec.moving]
        for a, b in zip(axes[:-1], axes[1:], strict=True):
            c = abs(float(a @ b))
            kinds.add("parallel" if c > 1 - 1e-12 else "perpendicular" if c < 1e-12 else "?")
    assert kinds == {"parallel", "perpendicular"}


def _pin_rank(ref: PinArm, n: int, seed: int) -> tuple[int, float, float]:
    rng = np.random.default_rng(500 + seed)
    W = np.vstack([ref.regressor(*rng.uniform(-3.0, 3.0, (3, n))) for _ in range(60)])
    W = W / np.maximum(np.linalg.norm(W, axis=0), 1e-300)
    sv = np.linalg.svd(W, compute_uv=False)
    r = int(np.sum(sv > 1e-9 * sv[0]))
    return r, sv[r - 1] / sv[0], (sv[r] / sv[0] if r < sv.size else 0.0)


def _check(arm, ref: PinArm, seed: int) -> None:
    bp = arm.base_parameters()
    n = arm.num_joints
    rank, kept, dropped = _pin_rank(ref, n, seed)
    assert kept > 1e-4 and dropped < 1e-12          # a clear numerical rank
    assert bp.count == rank
    rng = np.random.default_rng(900 + seed)
    for _ in range(5):
        q, v, a = rng.uniform(-3.0, 3.0, (3, n))
        tau = ref.rnea(q, v, a)
        pred = bp.regressor(q, v, a) @ bp.values
        assert np.max(np.abs(pred - tau)) <= 1e-9 * max(np.max(np.abs(tau)), 1e-12)


@pytest.mark.parametrize("name", list(CASES))
def test_base_parameters_match_pinocchio(tmp_path, name):
    spec = CASES[name]()
    urdf = write(spec, tmp_path, "urdf")
    _check(load_arm(urdf), PinArm(urdf), spec.seed)


def test_the_scara_case_loses_parameters_to_its_vertical_axes(tmp_path):
    """Sanity of the yardstick: 4 links x 10 standard parameters, far fewer base ones."""
    spec = _scara(40)
    urdf = write(spec, tmp_path, "urdf")
    rank, _, _ = _pin_rank(PinArm(urdf), 4, 40)
    assert rank <= 12 < 40


@pytest.mark.parametrize("seed", [11, 14])
def test_base_parameters_of_an_sdf_with_zero_gravity(tmp_path, seed):
    spec = random_arm(seed, types=RRPR, aligned=True)
    spec.gravity = np.zeros(3)
    urdf = write(spec, tmp_path, "urdf")
    arm = load_arm(write(spec, tmp_path, "sdf", sdf_seed=seed))
    assert not np.any(arm.gravity)
    _check(arm, PinArm(urdf, gravity=np.zeros(3)), seed)
