"""Joint friction in the plant and its compensation in the decoupler (section 8.2).

Independent references: the friction law eq. 7.2 per joint evaluated by hand; the
frictionless run of the same loop for what exact compensation must give back.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake.diagrams import build_closed_loop
from scara_drake.loop_config import LoopConfig
from scara_drake.simulation import simulate
from scara_drake.systems.friction import (
    JointFriction,
    make_friction_compensation,
    make_joint_friction,
)
from scara_drake.trajectory import motion

FRICTION = JointFriction(fc=(2.0, 1.0, 0.3), fv=(1.0, 0.5, 0.1))


def test_friction_law_per_joint():
    """-(sgn_eps(v) fc + fv v): exact beyond eps, linear inside, odd."""
    v = np.array([0.5, -0.2, 0.004])
    expected = -(np.array([2.0, -1.0, 0.3 * 0.4]) + np.array([0.5, -0.1, 0.0004]))
    np.testing.assert_allclose(FRICTION.torque(v), expected, rtol=1e-12)
    np.testing.assert_allclose(FRICTION.torque(-v), -FRICTION.torque(v))
    assert FRICTION.models[1].fc == 1.0 and FRICTION.models[2].fv == 0.1


@pytest.mark.parametrize("kwargs, match", [
    (dict(fc=(-1.0, 0.0, 0.0)), "JointFriction.fc must be non-negative"),
    (dict(fv=(0.0, math.nan, 0.0)), "JointFriction.fv must be finite"),
    (dict(fc=(1.0, 1.0)), r"JointFriction.fc must be 3 numbers"),
    (dict(fv=(1.0, 1.0, 1.0, 1.0)), r"JointFriction.fv must be 3 numbers"),
    (dict(fc="abc"), r"JointFriction.fc must be 3 numbers"),
    (dict(velocity_tolerance=0.0), "JointFriction.velocity_tolerance must be positive"),
    (dict(velocity_tolerance=math.inf), "JointFriction.velocity_tolerance must be positive"),
])
def test_bad_friction_values_are_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        JointFriction(**kwargs)


def test_bad_friction_objects_are_named():
    with pytest.raises(ValueError, match="joint_friction must be a JointFriction"):
        build_closed_loop(outer_loop="pd", motion=1, joint_friction=(1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="decoupler_friction must be a JointFriction"):
        build_closed_loop(outer_loop="pd", motion=1, decoupler_friction={"fc": 1})
    with pytest.raises(ValueError, match="decoupler_friction compensates torque"):
        build_closed_loop(outer_loop="pd", motion=1, decoupler_friction=FRICTION,
                          actuators="dc_motor")
    with pytest.raises(ValueError, match="must be a JointFriction"):
        make_joint_friction(None)
    with pytest.raises(ValueError, match="must be a JointFriction"):
        make_friction_compensation(1.0)


def test_config_round_trip_and_keyword_form():
    cfg = LoopConfig(outer_loop="pd", motion=1, joint_friction=FRICTION,
                     decoupler_friction=FRICTION.__class__(fc=(1.0, 0.5, 0.2)))
    data = cfg.to_dict()
    assert data["joint_friction"]["fc"] == [2.0, 1.0, 0.3]
    assert LoopConfig.from_dict(data) == cfg
    assert LoopConfig.from_dict(data).decoupler_friction == cfg.decoupler_friction
    assert LoopConfig.from_keywords(outer_loop="pd", motion=1, joint_friction=FRICTION,
                                    decoupler_friction=cfg.decoupler_friction) == cfg
    with pytest.raises(ValueError, match="joint_friction.fc"):
        LoopConfig.from_dict({"outer_loop": "pd", "motion": 1,
                              "joint_friction": {"fc": [1.0, -2.0, 0.0]}})


def _phases(**kwargs):
    m = motion(1)
    r = simulate(build_closed_loop(outer_loop="observer_corrector", motion=m, flexible=False,
                                   **kwargs), duration=m.t_end + 0.5)
    moving = r.t <= m.t_end
    e = np.abs(r.error)
    return r, e[moving].max(), e[~moving].max()


def test_exact_compensation_removes_the_friction():
    """Motion 1 (observer-corrector, Table I.2 gains, rigid arm): friction in the plant
    alone stops the run on the 0.05 rad bound (the elbow's 4 Hz loop); compensated with
    the exact model on the reference velocity, the error on the move and in the held
    configuration after it stays within the frictionless run's plus 2e-4 rad (measured:
    1.3e-4 vs 3.3e-5 rad on the move; the rest left is the sgn_eps band near zero velocity,
    which a reference-velocity compensation does not see)."""
    from scara_drake.studies.inner_laws import ARM_FRICTION

    free, move0, hold0 = _phases()
    assert free.status.completed
    bad = simulate(build_closed_loop(outer_loop="observer_corrector", motion=1,
                                     flexible=False, joint_friction=ARM_FRICTION))
    assert not bad.status.completed or np.abs(bad.error).max() > 100 * move0
    comp, move1, hold1 = _phases(joint_friction=ARM_FRICTION,
                                 decoupler_friction=ARM_FRICTION)
    assert comp.status.completed, comp.status
    assert move1 <= move0 + 2e-4
    assert hold1 <= hold0 + 2e-4


def test_friction_compensation_study_on_table_6_4s_loop():
    """Table 6.4's loop on motion 1 (rigid arm): friction multiplies the worst error and
    the compensated decoupler brings it back below the uncompensated one's third."""
    from scara_drake.studies.inner_laws import friction_compensation_study

    st = friction_compensation_study((1,), flexible=False)
    rows = {r[1]: r for r in st.rows}
    assert set(rows) == {"no friction", "friction", "friction, compensated"}
    worst = {k: max(r[2:5]) for k, r in rows.items()}
    assert worst["friction"] > 2 * worst["no friction"]
    assert worst["friction, compensated"] < worst["friction"] / 3
    assert rows["friction, compensated"][-1] == "completed"
    assert "reference velocity" in st.notes[0]
