"""Tests of the planner diagram (scara_drake.systems.planner)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource

from scara_drake.systems.planner import PLANNER_OUTPUTS, make_planner, make_reference_source
from scara_drake.trajectory import CartesianMove, MoveSequence, PointToPoint, motion

PI = math.pi


def _ports(diagram, context, t):
    context.SetTime(t)
    return [diagram.GetOutputPort(name).Eval(context) for name in PLANNER_OUTPUTS]


def test_structure():
    d = make_planner(motion(7))
    assert d.get_name() == "planner"
    assert d.num_input_ports() == 0
    assert d.num_output_ports() == 3
    for i, name in enumerate(("q_ref", "qd_ref", "qdd_ref")):
        port = d.get_output_port(i)
        assert port.get_name() == name
        assert port.size() == 3
    names = {s.get_name() for s in d.GetSystems()}
    assert {"reference_trajectory", "split_q_qd_qdd"} <= names


@pytest.mark.parametrize(
    "m",
    [
        PointToPoint([0.2, -1.0, 0.5], [1.5, 1.0, -2.0], [3, 2, 5], [4, 6, 8], t_start=0.4),
        PointToPoint([0, 0, 0], [PI, PI, PI], 2.0, 4.0, j_max=40.0),
        MoveSequence.through([[0, 0, 0], [1, 2, 3], [0, 1, 0]], 10.0, 10.0, dwell=0.2),
    ],
)
def test_outputs_equal_evaluate(m):
    d = make_planner(m)
    ctx = d.CreateDefaultContext()
    t_end = m.t_start + m.duration
    rng = np.random.default_rng(7)
    times = np.concatenate([[0.0, 0.1], rng.uniform(0.0, t_end, 15), [t_end + 0.5, t_end + 3.0]])
    for t in times:
        q_ref, qd_ref, qdd_ref = _ports(d, ctx, t)
        q, qd, qdd = m.evaluate(t)
        np.testing.assert_allclose(q_ref, q, atol=1e-12)
        np.testing.assert_allclose(qd_ref, qd, atol=1e-12)
        np.testing.assert_allclose(qdd_ref, qdd, atol=1e-12)
    # beyond the held segment the position stays and the derivatives are zero
    q_ref, qd_ref, qdd_ref = _ports(d, ctx, t_end + 10.0)
    np.testing.assert_allclose(q_ref, m.q_end, atol=1e-12)
    np.testing.assert_array_equal(qd_ref, 0.0)
    np.testing.assert_array_equal(qdd_ref, 0.0)


@pytest.mark.parametrize("number", range(1, 9))
def test_int_selects_report_motion(number):
    d = make_planner(number)
    ctx = d.CreateDefaultContext()
    m = motion(number)
    np.testing.assert_allclose(_ports(d, ctx, 0.0)[0], m.q_start, atol=1e-15)
    np.testing.assert_allclose(_ports(d, ctx, m.duration + 0.2)[0], m.q_end, atol=1e-12)
    q_ref, qd_ref, qdd_ref = _ports(d, ctx, 0.3)
    q, qd, qdd = m.evaluate(0.3)
    np.testing.assert_allclose(
        np.concatenate([q_ref, qd_ref, qdd_ref]), np.concatenate([q, qd, qdd]), atol=1e-12
    )
    # triangular profile on the 1 ms grid: peak velocity pi / t_a on each moving joint at
    # T/2, t_a = ceil(sqrt(pi/10) / 1 ms) ms (sqrt(10 pi) without the grid)
    qd_mid = _ports(d, ctx, m.duration / 2)[1]
    moving = m.q_end != m.q_start
    t_a = math.ceil(math.sqrt(PI / 10) / 1e-3) * 1e-3
    np.testing.assert_allclose(np.abs(qd_mid[moving]), PI / t_a, rtol=1e-12)
    np.testing.assert_array_equal(qd_mid[~moving], 0.0)


def test_autodiff_conversion():
    d = make_planner(5)
    ad = d.ToAutoDiffXd()
    assert ad.num_output_ports() == 3
    ctx = ad.CreateDefaultContext()
    ctx.SetTime(0.25)
    q_ad = ad.GetOutputPort("q_ref").Eval(ctx)
    q = motion(5).evaluate(0.25)[0]
    np.testing.assert_allclose([v.value() for v in q_ad], q, atol=1e-12)
    assert d.ToSymbolicMaybe() is not None


def test_simulation_logs_reference():
    builder = DiagramBuilder()
    planner = builder.AddSystem(make_planner(2))
    log = LogVectorOutput(planner.GetOutputPort("qd_ref"), builder, publish_period=0.01)
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(1.5)
    data = log.FindLog(sim.get_context())
    t = data.sample_times()
    _, qd, _ = motion(2).evaluate(t)
    np.testing.assert_allclose(data.data().T, qd, atol=1e-12)


def test_cartesian_motion():
    pytest.importorskip("scara_drake.kinematics")
    m = CartesianMove.from_joints([0.4, 2.0, -1.5], (0.3, -0.15), 1.0, 4.0, t_start=0.1)
    d = make_planner(m, sample_period=1e-3)
    ctx = d.CreateDefaultContext()
    for t in (0.0, 0.1, 0.15, 0.2, 0.333, round(m.t_end - 0.002, 3), m.t_end + 0.3):
        ports = _ports(d, ctx, t)
        exact = m.evaluate(t)
        for got, want in zip(ports, exact, strict=True):
            np.testing.assert_allclose(got, want, atol=1e-10)
    d.ToAutoDiffXd()


def test_reference_source_is_the_planner_as_one_leaf():
    """What build_closed_loop adds: one TrajectorySource named planner whose output is
    make_planner's three ports stacked, [q_ref; qd_ref; qdd_ref], at every time."""
    m = MoveSequence.through([[0, 0, 0], [1, 2, 3], [0, 1, 0]], 10.0, 10.0, dwell=0.2)
    leaf, split = make_reference_source(m), make_planner(m)
    assert isinstance(leaf, TrajectorySource) and leaf.get_name() == "planner"
    assert make_reference_source(m, name="reference").get_name() == "reference"
    assert (leaf.num_input_ports(), leaf.num_output_ports()) == (0, 1)
    c_leaf, c_split = leaf.CreateDefaultContext(), split.CreateDefaultContext()
    for t in (0.0, 0.13, 0.61, 1.2, m.t_start + m.duration + 1.0):
        c_leaf.SetTime(t)
        np.testing.assert_array_equal(leaf.get_output_port(0).Eval(c_leaf),
                                      np.concatenate(_ports(split, c_split, t)))
        np.testing.assert_allclose(leaf.get_output_port(0).Eval(c_leaf),
                                   np.concatenate(m.evaluate(t)), atol=1e-12)
    # its own checks name it
    with pytest.raises(ValueError, match="^make_reference_source: sample_period must be"):
        make_reference_source(1, sample_period=0.0)
    with pytest.raises(ValueError, match="^make_reference_source: motion must be"):
        make_reference_source("fast")


def test_bad_inputs():
    with pytest.raises(ValueError, match="9"):
        make_planner(9)
    with pytest.raises(ValueError, match="motion"):
        make_planner("fast")
    with pytest.raises(ValueError, match="sample_period"):
        make_planner(1, sample_period=0.0)
    # the planner's own check names it (not a later one of the motion)
    for bad in (0.0, -1e-3, math.inf):
        with pytest.raises(ValueError, match="^make_planner: sample_period must be finite"):
            make_planner(1, sample_period=bad)
    with pytest.raises(ValueError, match="^make_planner: sample_period must be a number"):
        make_planner(1, sample_period="1 ms")

    class Wrong:
        def reference_trajectory(self, sample_period):
            return PointToPoint([0, 0, 0], [1, 1, 1], 1, 1).to_piecewise_polynomial(), 0

    with pytest.raises(ValueError, match="order"):
        make_planner(Wrong())
