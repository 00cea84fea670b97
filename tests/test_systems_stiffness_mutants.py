"""JointStiffness's stored values and its refusals in full (the survivors of the first
mutation run of scara_drake/systems/stiffness.py, docs/mutation.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake.systems.stiffness import JointStiffness, make_joint_stiffness


def test_values_are_stored_as_tuples_of_floats_and_a_neutral_may_be_negative():
    w = JointStiffness(np.array([1, 2, 3]), neutral=[-1, -2.5, 0])
    assert w.stiffness == (1.0, 2.0, 3.0) and type(w.stiffness) is tuple
    assert all(type(x) is float for x in w.stiffness + w.neutral)
    assert w.neutral == (-1.0, -2.5, 0.0) and type(w.neutral) is tuple
    assert w == JointStiffness((1.0, 2.0, 3.0), (-1.0, -2.5, 0.0))
    assert hash(w) == hash(JointStiffness((1.0, 2.0, 3.0), (-1.0, -2.5, 0.0)))
    # the neutral passed to torque() may be negative too, and wins over the field
    assert w.torque((0.0, 0.0, 0.0), neutral=(-1.0, 0.0, 0.0)).tolist() == [-1.0, 0.0, 0.0]
    assert w.torque((0.0, 0.0, 0.0)).tolist() == [-1.0, -5.0, 0.0]


@pytest.mark.parametrize("kwargs, message", [
    ({"stiffness": (-1, 0, 0)}, "JointStiffness.stiffness must be non-negative (a wire "
     "pulls the joint back), got (-1, 0, 0)"),
    ({"stiffness": ("a", "b", "c")}, "JointStiffness.stiffness must be 3 numbers "
     "(shoulder, elbow, wrist), got ('a', 'b', 'c')"),
    ({"stiffness": (1, 2)}, "JointStiffness.stiffness must be 3 numbers (shoulder, elbow, "
     "wrist), got (1, 2)"),
    ({"stiffness": (1, math.inf, 2)}, "JointStiffness.stiffness must be finite, got "
     "(1, inf, 2)"),
    ({"neutral": (0, math.nan, 0)}, "JointStiffness.neutral must be finite, got "
     "(0, nan, 0)"),
    ({"neutral": (0, 1)}, "JointStiffness.neutral must be 3 numbers (shoulder, elbow, "
     "wrist), got (0, 1)"),
    ({"neutral": ("x", 0, 0)}, "JointStiffness.neutral must be 3 numbers (shoulder, "
     "elbow, wrist), got ('x', 0, 0)"),
])
def test_refusals_in_full(kwargs, message):
    with pytest.raises(ValueError) as err:
        JointStiffness(**kwargs)
    assert str(err.value) == message


def test_the_neutral_refusals_of_torque_in_full():
    w = JointStiffness((1.0, 1.0, 1.0))
    with pytest.raises(ValueError) as err:
        w.torque((0.0, 0.0, 0.0))
    assert str(err.value) == ("JointStiffness: neutral is None (the motion's start); pass "
                              "the neutral angles [rad]")
    with pytest.raises(ValueError) as err:
        w.torque((0.0, 0.0, 0.0), neutral=(0.0, math.nan, 0.0))
    assert str(err.value) == "JointStiffness.neutral must be finite, got (0.0, nan, 0.0)"
    with pytest.raises(ValueError) as err:
        w.torque((0.0, 0.0), neutral=(0.0, 0.0, 0.0))
    assert str(err.value) == "JointStiffness.torque: q must be 3 angles [rad], got (0.0, 0.0)"
    with pytest.raises(ValueError) as err:
        make_joint_stiffness(w)
    assert str(err.value) == ("JointStiffness: neutral is None (the motion's start); pass "
                              "the neutral angles [rad]")


def test_the_index_and_type_refusals_in_full():
    w = JointStiffness((1.0, 1.0, 1.0), neutral=(0.0, 0.0, 0.0))
    with pytest.raises(ValueError) as err:
        make_joint_stiffness(w, n_positions=4, q_index=(0, 1, 4))
    assert str(err.value) == ("make_joint_stiffness: q_index must be 3 distinct indices in "
                              "[0, 4), got (0, 1, 4)")
    with pytest.raises(ValueError) as err:
        make_joint_stiffness(w, n_velocities=2, v_index=(0, 1, 1))
    assert str(err.value) == ("make_joint_stiffness: v_index must be 3 distinct indices in "
                              "[0, 2), got (0, 1, 1)")
    with pytest.raises(ValueError) as err:
        make_joint_stiffness("w")
    assert str(err.value) == "joint_stiffness must be a JointStiffness, got str"
    assert make_joint_stiffness(w, name="wires").get_name() == "wires"
    # the indices at the ends of their vectors are accepted
    sys = make_joint_stiffness(w, n_positions=5, n_velocities=4, q_index=(4, 0, 2),
                               v_index=(3, 2, 0))
    ctx = sys.CreateDefaultContext()
    sys.get_input_port(0).FixValue(ctx, np.arange(9.0))
    assert sys.get_output_port(0).Eval(ctx).tolist() == [-2.0, 0.0, -0.0, -4.0]
