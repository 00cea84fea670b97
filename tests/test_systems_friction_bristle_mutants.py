"""Survivor tests of systems/friction.py's stick-slip law (issue 26's mutation work on the
bristle added for issue 21): the law's Stribeck level by hand on both sides of zero, the
stick / slip boundary itself, the projection's schedule (every period from t = 0, by
default the 1 ms servo period) seen as a friction that never pushes a sliding joint, and
the refusals of bristle_for and make_joint_friction at the edges of what they accept."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import VectorLogSink

from scara_drake.systems.friction import JointFriction, bristle_for, make_joint_friction
from tests.test_systems_friction_stick_slip import BRISTLE, FS, STICKY, H, _Inertias


def test_the_level_decays_as_a_gaussian_on_both_sides_of_zero():
    f = JointFriction(fc=(0.2, 0.1, 0.05), stribeck=((0.5, 0.3, 0.1), (0.1, 0.2, 0.05)),
                      bristle=BRISTLE)
    v = np.array([-0.1, 0.1, -0.1])          # -vs, vs / 2, -2 vs
    g = f.level(v)
    np.testing.assert_allclose(g, [0.2 + 0.3 * math.exp(-1.0), 0.1 + 0.2 * math.exp(-0.25),
                                   0.05 + 0.05 * math.exp(-4.0)], rtol=1e-12)
    np.testing.assert_allclose(JointFriction(fc=(0.2, 0.1, 0.05)).level(v), [0.2, 0.1, 0.05])


def test_on_the_boundary_the_joint_slips():
    """|b| = g exactly (powers of two): not stuck, and the force is g either way."""
    f = JointFriction(fc=(0.25, 0.5, 0.125), bristle=((1024.0,) * 3, (0.0,) * 3))
    d = np.array([0.25, -0.5, 0.125]) / 1024.0
    ff, stuck = f.stick_slip(d, np.zeros(3))
    assert not stuck.any()
    np.testing.assert_array_equal(ff, [0.25, -0.5, 0.125])


def _friction_and_velocity(friction, applied, duration, **kw):
    b = DiagramBuilder()
    body = b.AddSystem(_Inertias(applied))
    fr = b.AddSystem(make_joint_friction(friction, **kw))
    b.Connect(body.GetOutputPort("state"), fr.GetInputPort("state"))
    b.Connect(fr.GetOutputPort("tau"), body.GetInputPort("tau"))
    logs = [b.AddSystem(VectorLogSink(n, H)) for n in (6, 3)]
    b.Connect(body.GetOutputPort("state"), logs[0].get_input_port())
    b.Connect(fr.GetOutputPort("tau"), logs[1].get_input_port())
    sim = Simulator(b.Build())
    ResetIntegratorFromFlags(sim, "runge_kutta2", H)
    sim.AdvanceTo(duration)
    x, tau = (lg.FindLog(sim.get_context()).data().T for lg in logs)
    return tau, x[:, 3:]


def test_after_a_reversal_the_friction_pushes_only_across_the_bristle_range():
    """tau = 2 fs sin(2 pi 2 t) for 1.2 s (five reversals per joint). After each reversal
    the bristle's spring gives back what it held, so the friction pushes the joint (tau_f
    v > 0) while the deflection crosses from +fs / k to -fs / k, at most 2 fs / k of
    travel; then it slips and the friction opposes the motion. Without the projection
    from t = 0 every period (by default the 1 ms servo period), the deflection would keep
    the whole last slide and push the joint on for as far."""
    amp = 2.0 * np.array(FS)
    tau, v = _friction_and_velocity(STICKY, lambda t: amp * math.sin(4 * math.pi * t), 1.2)
    reversals = (np.diff(np.sign(v), axis=0) != 0).sum(axis=0)
    assert np.all(reversals >= 4)
    pushed = tau * v > 0.0
    travel = (np.abs(v) * pushed).sum(axis=0) * H
    bound = reversals * 2.0 * np.array(FS) / np.array(BRISTLE[0])
    assert np.all(travel <= 1.5 * bound), (travel, bound)


@pytest.mark.parametrize("kwargs, match", [
    (dict(omega_h=True), r"bristle_for: omega_h must be a positive number"),
    (dict(omega_h="1.0"), r"bristle_for: omega_h must be a positive number"),
    (dict(damping_ratio=math.inf), r"bristle_for: damping_ratio must be a positive number"),
    (dict(period=False), r"bristle_for: period must be a positive number"),
])
def test_bristle_for_refuses_by_name(kwargs, match):
    args = dict(period=1e-3) | kwargs
    with pytest.raises(ValueError, match=match):
        bristle_for([0.2, 0.1, 0.1], **args)


def test_bristle_for_names_a_bad_inertia():
    with pytest.raises(ValueError, match=r"JointFriction\.inertia \(for the bristle "):
        bristle_for([0.2, -0.1, 0.1], period=1e-3)


def test_a_stiffness_below_one_is_a_stiffness():
    f = JointFriction(fc=(0.1,) * 3, bristle=((0.5, 0.5, 0.5), (0.0, 0.0, 0.0)))
    assert f.bristle == ((0.5, 0.5, 0.5), (0.0, 0.0, 0.0))


@pytest.mark.parametrize("period", [0.0, True, "0.001"])
def test_make_joint_friction_refuses_a_period_that_is_not_a_positive_number(period):
    with pytest.raises(ValueError, match="joint_friction period must be a positive number"):
        make_joint_friction(STICKY, period=period)
