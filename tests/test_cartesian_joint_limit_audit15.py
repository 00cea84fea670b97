"""Audit 15 (leftover of audit 14): CartesianMove takes a parameter set (``params``: R1, R2,
R3 and ``q_limit``, the +/-q_limit stoppers the closed loop stops at) and solves with the
kinematics module's +/-q_limit equivalents, but checked a hard-coded +/-320 deg: with
q_limit = 330 deg a line the arm can follow (the wrist from 318 to 322 deg) was refused at
320 deg; with q_limit = 319 deg the refusal named 320 deg; with q_limit = 100 deg a
``q_start`` / ``q_near`` beyond the arm's range (wrist at 318 deg) was accepted and the line
started 360 deg away from it (-42 deg), silently."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake import ScaraParameters
from scara_drake.trajectory import CartesianMove

P = ScaraParameters.nominal()
Q0 = [0.2, 1.5, math.radians(318.0)]
END = (0.25, 0.2)


def _params(limit_deg: float) -> ScaraParameters:
    return P.replace(q_limit=math.radians(limit_deg))


def test_a_wider_joint_range_lets_the_line_pass_320_deg():
    m = CartesianMove.from_joints(Q0, END, 0.2, 1.0, params=_params(330.0))
    q = m.evaluate(np.linspace(0.0, m.duration, 401))[0]
    np.testing.assert_allclose(m.q_start, Q0, atol=1e-12)
    assert 320.5 < np.rad2deg(q[:, 2]).max() < 330.0
    with pytest.raises(ValueError, match=r"\+/-320 deg"):          # the nominal range
        CartesianMove.from_joints(Q0, END, 0.2, 1.0)


def test_a_narrower_range_is_the_one_named():
    with pytest.raises(ValueError, match=r"\+/-319 deg"):
        CartesianMove.from_joints(Q0, END, 0.2, 1.0, params=_params(319.0))


def test_a_start_beyond_the_parameter_sets_range_is_refused():
    with pytest.raises(ValueError, match=r"q_start .* beyond the joint range \+/-100 deg"):
        CartesianMove.from_joints(Q0, END, 0.2, 1.0, params=_params(100.0))
    with pytest.raises(ValueError, match=r"q_near .* beyond the joint range \+/-100 deg"):
        CartesianMove((0.36, 0.05), END, 0.2, 1.0, q_near=Q0, params=_params(100.0))
    inside = [0.2, 1.5, math.radians(-42.0)]                      # the same pose, in range
    m = CartesianMove.from_joints(inside, END, 0.2, 1.0, params=_params(100.0))
    np.testing.assert_allclose(m.q_start, inside, atol=1e-12)
