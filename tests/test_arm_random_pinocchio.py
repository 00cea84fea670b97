"""load_arm on random arm files it has never seen, against Pinocchio (tests/random_arms.py).

Each seeded arm (2-6 revolute / continuous / prismatic joints, oblique non-unit axes,
joint origins and inertial frames with xyz and rpy, full valid inertias, welded plates with
and without mass between moving links and at the tip, a ``world`` link with an offset) is
written as URDF; the library's M(q), bias C(q, v) v + g(q) (``inverse_dynamics(q, v, 0)``)
and inverse dynamics are compared with Pinocchio's ``crba``, ``nonLinearEffects`` and
``rnea`` from the same file at random states (1e-9 relative). The same arm written as SDF
(its own pose conventions: ``relative_to``, the joint pose in the child frame, the inertial
pose in a moved link frame, some axes in the model frame; the world's gravity, zero for
some) loads to the same dynamics,
and equals Pinocchio's with that gravity.
"""

from __future__ import annotations

import numpy as np
import pytest
from random_arms import PinArm, random_arm, to_sdf, write

from scara_drake.arm import load_arm

pytest.importorskip("pinocchio")

SEEDS = range(24)
TOL = 1e-9


def _rel(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - b)) / max(np.max(np.abs(b)), 1e-12))


def _states(seed: int, n: int, count: int = 4):
    rng = np.random.default_rng(1000 + seed)
    return [rng.uniform(-3.0, 3.0, (3, n)) for _ in range(count)]


def test_the_generator_covers_the_features():
    """Across the seeds: every joint type, oblique non-unit axes, rpy everywhere, plates
    with and without mass between moving links, tip plates, world offsets, zero gravity."""
    arms = [random_arm(s) for s in SEEDS]
    types = {j.type for a in arms for j in a.moving}
    assert types == {"revolute", "continuous", "prismatic"}
    assert {len(a.moving) for a in arms} >= {2, 3, 4, 5, 6}
    axes = [j.axis for a in arms for j in a.moving]
    assert all(np.count_nonzero(np.abs(x) > 1e-3) >= 2 for x in axes)
    assert any(abs(np.linalg.norm(x) - 1.0) > 0.5 for x in axes)
    plates = [k for a in arms for k in a.links if k.name.startswith("plate")]
    assert any(k.mass is None for k in plates) and any(k.mass is not None for k in plates)
    welds_in_chain = [j for a in arms for j in a.joints
                      if j.type == "fixed" and j.parent.startswith("link")
                      and j.child.startswith("plate")]
    assert welds_in_chain
    assert any(a.links[-1].name == "tool_plate" for a in arms)
    assert any(a.world_offset is not None for a in arms)
    assert any(not np.any(a.gravity) for a in arms) and any(np.any(a.gravity) for a in arms)
    assert all(np.all(np.abs(k.rpy) > 0) for a in arms for k in a.links if k.mass)
    sdfs = [to_sdf(a, a.seed) for a in arms]
    assert all(t.count("relative_to=") for t in sdfs[:4])
    assert sum(t.count('expressed_in="__model__"') for t in sdfs) > 10


@pytest.mark.parametrize("seed", SEEDS)
def test_random_urdf_matches_pinocchio(tmp_path, seed):
    spec = random_arm(seed)
    urdf = write(spec, tmp_path, "urdf")
    arm = load_arm(urdf)
    ref = PinArm(urdf)
    assert arm.joint_names == ref.names == tuple(j.name for j in spec.moving)
    assert np.allclose(arm.gravity, [0.0, 0.0, -9.81])
    n = arm.num_joints
    for q, v, a in _states(seed, n):
        assert _rel(arm.mass_matrix(q), ref.mass_matrix(q)) < TOL
        assert _rel(arm.inverse_dynamics(q, v, np.zeros(n)), ref.nle(q, v)) < TOL
        assert _rel(arm.inverse_dynamics(q, v, a), ref.rnea(q, v, a)) < TOL


@pytest.mark.parametrize("seed", SEEDS)
def test_random_sdf_equals_urdf_and_pinocchio(tmp_path, seed):
    spec = random_arm(seed)
    urdf = write(spec, tmp_path, "urdf")
    sdf = write(spec, tmp_path, "sdf", sdf_seed=seed)
    from_sdf, from_urdf = load_arm(sdf), load_arm(urdf)
    ref = PinArm(urdf, gravity=spec.gravity)
    assert from_sdf.joint_names == from_urdf.joint_names
    assert np.allclose(from_sdf.gravity, spec.gravity, rtol=0, atol=1e-15)
    n = from_sdf.num_joints
    for q, v, a in _states(seed, n, 3):
        assert _rel(from_sdf.mass_matrix(q), from_urdf.mass_matrix(q)) < TOL
        assert _rel(from_sdf.mass_matrix(q), ref.mass_matrix(q)) < TOL
        assert _rel(from_sdf.inverse_dynamics(q, v, a), ref.rnea(q, v, a)) < TOL
        assert _rel(from_sdf.inverse_dynamics(q, v, np.zeros(n)), ref.nle(q, v)) < TOL
