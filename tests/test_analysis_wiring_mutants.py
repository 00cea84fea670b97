"""Survivor tests for scara_drake/analysis/wiring.py's mutation score (docs/mutation.md):
created empty before the module's first run, so that tests written for its survivors
re-open only the survivors."""

from __future__ import annotations

import functools
import math
import re

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Adder, LinearSystem, MatrixGain

import scara_drake as sd
from scara_drake.analysis.wiring import wiring_controller, wiring_name
from scara_drake.outer_loops import OuterLoopPorts

GAINS = sd.REPORT_GAINS["pd"]
T = 1e-3
EYE = np.eye(3)


def _ports(command, q_meas):
    return OuterLoopPorts(command=command, q_fb=q_meas, qd_fb=None, signals={})


def _gain_block(builder, q_meas, period):
    """u = -q[n-1]: a one-sample delay at ``period`` (LinearSystem x+ = q, u = -x)."""
    blk = builder.AddSystem(LinearSystem(0 * EYE, EYE, -EYE, 0 * EYE, period))
    builder.Connect(q_meas, blk.get_input_port(0))
    return blk


def _nested_delay(builder, q_meas, period):
    """A nested Diagram holding the one-sample delay at ``period``."""
    inner = DiagramBuilder()
    blk = inner.AddSystem(LinearSystem(0 * EYE, EYE, -EYE, 0 * EYE, period))
    inner.ExportInput(blk.get_input_port(0), "q")
    inner.ExportOutput(blk.get_output_port(0), "u")
    nested = builder.AddSystem(inner.Build())
    builder.Connect(q_meas, nested.get_input_port(0))
    return nested


# -- the command that is no output port: its type named, no size ------------------------
def input_port_command(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    blk = builder.AddSystem(MatrixGain(-EYE))
    builder.Connect(q_meas, blk.get_input_port(0))
    return _ports(blk.get_input_port(0), q_meas)


def test_a_command_that_is_no_output_port_is_named_by_its_type_without_a_size():
    with pytest.raises(ValueError) as info:
        wiring_controller(input_port_command, GAINS, T)
    assert str(info.value) == (
        "outer_loop 'input_port_command': OuterLoopPorts.command must be an output port of "
        "3 values (u [rad/s^2] per joint), got InputPort")
    none_command = functools.partial(lambda builder, **kw: _ports(None, kw["q_meas"]))
    with pytest.raises(ValueError, match=r"got NoneType$"):
        wiring_controller(none_command, GAINS, T)


# -- a diagram that does not build: an algebraic loop -----------------------------------
def algebraic_loop(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    add = builder.AddSystem(Adder(2, 3))
    builder.Connect(q_meas, add.get_input_port(0))
    builder.Connect(add.get_output_port(0), add.get_input_port(1))     # u = q + u
    return _ports(add.get_output_port(0), q_meas)


def test_a_diagram_that_does_not_build_is_named():
    with pytest.raises(ValueError, match=r"(?s)^outer_loop 'algebraic_loop': its diagram does not "
                                         r"build \(.*algebraic loop.*\)$") as info:
        wiring_controller(algebraic_loop, GAINS, T)
    assert info.value.__cause__ is None and info.value.__suppress_context__


# -- the periods of a diagram without one unique period ---------------------------------
def slow_leaf_then_nested(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    """A leaf at 2T added before a nested Diagram at T: the diagram has no unique period,
    its blocks' are {T, 2T} (the nested one's found by recursion, after the leaf's)."""
    slow = _gain_block(builder, q_meas, 2 * period)
    nested = _nested_delay(builder, q_meas, period)
    add = builder.AddSystem(Adder(2, 3))
    builder.Connect(slow.get_output_port(0), add.get_input_port(0))
    builder.Connect(nested.get_output_port(0), add.get_input_port(1))
    return _ports(add.get_output_port(0), q_meas)


def test_blocks_at_two_periods_are_both_named_the_nested_diagrams_too():
    with pytest.raises(ValueError) as info:
        wiring_controller(slow_leaf_then_nested, GAINS, T)
    assert str(info.value) == (
        "outer_loop 'slow_leaf_then_nested': its discrete blocks update every [0.001, 0.002] s; "
        "the loop analysis needs every block at the servo period 0.001 s (the period the "
        "wiring function is given)")


class _TwoRates(LeafSystem):
    """Discrete state updated at T and at 2T: a leaf without one unique period."""

    def __init__(self, period):
        super().__init__()
        self.DeclareDiscreteState(3)
        for p in (period, 2 * period):
            self.DeclarePeriodicDiscreteUpdateEvent(p, 0.0, self._update)
        self.DeclareVectorInputPort("q", 3)
        self.DeclareVectorOutputPort("u", 3, lambda c, o: o.SetFromVector(
            c.get_discrete_state_vector().value()))

    def _update(self, context, state):
        pass


def two_rates(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    blk = builder.AddSystem(_TwoRates(period))
    builder.Connect(q_meas, blk.get_input_port(0))
    return _ports(blk.get_output_port(0), q_meas)


def test_a_block_without_one_period_is_reported_as_nan():
    with pytest.raises(ValueError, match=r"^outer_loop 'two_rates': its discrete blocks update "
                                         r"every \[nan\] s; "):
        wiring_controller(two_rates, GAINS, T)


class _StatelessEvent(LeafSystem):
    """A periodic discrete-update event at 2T but no discrete state (and no AutoDiffXd)."""

    def __init__(self, period):
        super().__init__()
        self.DeclarePeriodicDiscreteUpdateEvent(2 * period, 0.0, lambda c, s: None)
        self.DeclareVectorInputPort("q", 3)
        self.DeclareVectorOutputPort("u", 3, lambda c, o: o.SetFromVector(
            -self.get_input_port(0).Eval(c)))


def stateless_event(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    blk = builder.AddSystem(_StatelessEvent(period))
    builder.Connect(q_meas, blk.get_input_port(0))
    return _ports(blk.get_output_port(0), q_meas)


def test_periods_are_only_those_of_discrete_states():
    """No discrete state: no period to check (the event's 2T is not one), the block's
    missing scalar conversion is what is named."""
    with pytest.raises(ValueError, match=r"^cannot linearise outer_loop 'stateless_event' "):
        wiring_controller(stateless_event, GAINS, T)


# -- the period tolerance is relative: 1e-12 of the period -------------------------------
@pytest.mark.parametrize("rel, refused", [(1e-7, True), (1e-10, True), (1e-13, False),
                                          (-1e-13, False)])
def test_a_period_off_by_more_than_1e_12_of_it_is_refused(rel, refused):
    """At T = 1 ms, 1e-12 T = 1e-15 s: a block at T (1 + 1e-10) is another period (a
    tolerance of 1e-12 / T = 1e-9 s would take it), at T (1 + 1e-13) the same."""

    def off(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
        return _ports(_gain_block(builder, q_meas, period * (1 + rel)).get_output_port(0),
                      q_meas)

    if refused:
        with pytest.raises(ValueError, match=r"its discrete blocks update every "):
            wiring_controller(off, GAINS, T)
    else:
        C = wiring_controller(off, GAINS, T)
        # u = -q[n-1]: -1 / z per joint
        z = np.exp(2j * math.pi * 10.0 * T)
        np.testing.assert_allclose(C.frf([10.0])[0], -EYE / z, rtol=1e-12, atol=1e-15)


# -- the name of a wiring without __name__ -----------------------------------------------
class _Callable:
    def __call__(self, builder, **kw):
        return _ports(_gain_block(builder, kw["q_meas"], kw["period"]).get_output_port(0),
                      kw["q_meas"])


def test_a_wiring_without_a_name_goes_by_its_type():
    def named(builder, **kw):
        return None

    assert wiring_name(named) == "named"
    assert wiring_name(functools.partial(named)) == "partial"
    assert wiring_name(_Callable()) == "_Callable"
    with pytest.raises(ValueError, match=re.escape("outer_loop 'partial' must return "
                                                   "OuterLoopPorts")):
        wiring_controller(functools.partial(named), GAINS, T)
