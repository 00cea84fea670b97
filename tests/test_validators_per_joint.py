"""validators.per_joint: three finite numbers per joint, the messages JointFriction and
JointStiffness give (their own tests check them through the classes)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake.validators import per_joint


def test_three_numbers_come_back_as_a_tuple_of_floats():
    got = per_joint("Owner", "x", np.array([1, 2, 3]))
    assert got == (1.0, 2.0, 3.0) and type(got) is tuple and all(type(v) is float for v in got)
    assert per_joint("Owner", "x", [-1.5, 0, 2]) == (-1.5, 0.0, 2.0)      # any sign by default
    assert per_joint("Owner", "x", (0, 0, 0), non_negative="why") == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("value, kw, message", [
    ((1, 2), {}, "Owner.x must be 3 numbers (shoulder, elbow, wrist), got (1, 2)"),
    ([[1, 2, 3]], {}, "Owner.x must be 3 numbers (shoulder, elbow, wrist), got [[1, 2, 3]]"),
    ("abc", {}, "Owner.x must be 3 numbers (shoulder, elbow, wrist), got 'abc'"),
    (("a", 1, 2), {}, "Owner.x must be 3 numbers (shoulder, elbow, wrist), got ('a', 1, 2)"),
    ((1, math.nan, 2), {}, "Owner.x must be finite, got (1, nan, 2)"),
    ((1, -math.inf, 2), {"non_negative": "r"}, "Owner.x must be finite, got (1, -inf, 2)"),
    ((1, -0.5, 2), {"non_negative": "a reason"},
     "Owner.x must be non-negative (a reason), got (1, -0.5, 2)"),
])
def test_refusals_name_the_owner_and_the_field_in_full(value, kw, message):
    with pytest.raises(ValueError) as err:
        per_joint("Owner", "x", value, **kw)
    assert str(err.value) == message
