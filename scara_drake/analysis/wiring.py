"""A user's own outer loop (the ``outer_loop`` wiring function of
:func:`scara_drake.build_closed_loop`) as the exact discrete state space the loop analyses
need: the measured angle q -> its command u, the references held at zero.

The wiring function is called as ``build_closed_loop`` calls it,
``wiring(builder, gains=, period=, q_meas=, q_ref=, qd_ref=, qdd_ref=)``, on a builder of
its own whose four inputs are pass-throughs, and must return
:class:`~scara_drake.outer_loops.OuterLoopPorts` whose ``command`` (3 values) drives the
decoupler. The diagram it builds is linearised around zero (state and inputs) by AutoDiff
(:func:`scara_drake.lti.linearize_discrete`): its blocks must be discrete, update once per
servo period and convert to AutoDiffXd (Drake's C++ primitives and the library's blocks
do; a plain Python ``LeafSystem`` does not). :func:`scara_drake.analysis.open_loop`,
:func:`scara_drake.analysis.check_requirements` and
:func:`scara_drake.testing.assert_loop_margins` use it.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

from pydrake.systems.framework import Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import PassThrough

from ..lti.linearize import linearize_discrete
from ..lti.model import LinearModel
from ..outer_loops import OUTER_LOOP_INPUTS, OuterLoopPorts

__all__ = ["wiring_controller", "wiring_name"]

_CALL = "(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref)"


def wiring_name(wiring: Callable) -> str:
    """The name a wiring function goes by in results and messages (its ``__name__``)."""
    return getattr(wiring, "__name__", None) or type(wiring).__name__


def _check_signature(wiring: Callable, name: str, builder: DiagramBuilder,
                     ports: dict[str, OutputPort], gains: Any, period: float) -> None:
    try:
        sig = inspect.signature(wiring)
    except (TypeError, ValueError):          # a builtin without a signature: just call it
        return
    try:
        sig.bind(builder, gains=gains, period=period, q_meas=ports["q"], q_ref=ports["q_ref"],
                 qd_ref=ports["qd_ref"], qdd_ref=ports["qdd_ref"])
    except TypeError as exc:
        raise ValueError(f"outer_loop {name!r} is not a wiring function: it is called as "
                         f"{name}{_CALL} (build_closed_loop's outer_loop), its signature is "
                         f"{name}{sig} ({exc})") from None


def _periods(diagram: Diagram) -> set[float]:
    """The update periods [s] of the discrete blocks in ``diagram`` (nested diagrams too)."""
    attr = diagram.GetUniquePeriodicDiscreteUpdateAttribute()
    if attr is not None:
        return {attr.period_sec()}
    out: set[float] = set()
    for s in diagram.GetSystems():
        if isinstance(s, Diagram):
            out |= _periods(s)
        elif s.num_discrete_state_groups():
            a = s.GetUniquePeriodicDiscreteUpdateAttribute()
            out.add(a.period_sec() if a is not None else float("nan"))
    return out


def _build(wiring: Callable, name: str, gains: Any, period: float) -> Diagram:
    b = DiagramBuilder()
    ports = {}
    for port in OUTER_LOOP_INPUTS:
        src = b.AddNamedSystem(f"input_{port}", PassThrough(3))
        b.ExportInput(src.get_input_port(), port)
        ports[port] = src.get_output_port()
    _check_signature(wiring, name, b, ports, gains, period)
    out = wiring(b, gains=gains, period=period, q_meas=ports["q"], q_ref=ports["q_ref"],
                 qd_ref=ports["qd_ref"], qdd_ref=ports["qdd_ref"])
    if not isinstance(out, OuterLoopPorts):
        raise ValueError(f"outer_loop {name!r} must return OuterLoopPorts (its command port "
                         f"drives the decoupler), got {type(out).__name__}")
    if not isinstance(out.command, OutputPort) or out.command.size() != 3:
        size = out.command.size() if isinstance(out.command, OutputPort) else None
        raise ValueError(f"outer_loop {name!r}: OuterLoopPorts.command must be an output port "
                         f"of 3 values (u [rad/s^2] per joint), got "
                         f"{type(out.command).__name__}"
                         + (f" of size {size}" if size is not None else ""))
    b.ExportOutput(out.command, "command")
    try:
        return b.Build()
    except RuntimeError as exc:              # an algebraic loop, a port of another builder
        raise ValueError(f"outer_loop {name!r}: its diagram does not build ({exc})") from None


def wiring_controller(wiring: Callable, gains: Any, period: float) -> LinearModel:
    """The exact discrete state space q -> u of a wiring function (module docstring) at
    ``period`` [s], the references held at zero, its other inputs (none) at zero.

    ValueError naming the function for: a callable that is no wiring function (its
    signature), one that returns no OuterLoopPorts or a command that is not 3 values, a
    diagram that does not build, continuous states, blocks updating at another period
    than ``period``, a block that does not convert to AutoDiffXd (Drake's message names
    it).
    """
    name = wiring_name(wiring)
    diagram = _build(wiring, name, gains, period)
    if diagram.num_continuous_states():
        raise ValueError(f"outer_loop {name!r} has continuous states "
                         f"({diagram.num_continuous_states()}): the loop analysis needs "
                         f"discrete blocks at the servo period {period:g} s (e.g. "
                         f"LinearSystem(..., time_period=period))")
    periods = _periods(diagram) if diagram.num_discrete_state_groups() else set()
    if any(not abs(p - period) <= 1e-12 * period for p in periods):
        raise ValueError(f"outer_loop {name!r}: its discrete blocks update every "
                         f"{sorted(periods)} s; the loop analysis needs every block at the "
                         f"servo period {period:g} s (the period the wiring function is given)")
    try:
        return linearize_discrete(diagram, input_ports=["q"], output_ports=["command"],
                                  period=period)
    except RuntimeError as exc:              # a block that does not convert to AutoDiffXd
        raise ValueError(f"cannot linearise outer_loop {name!r} ({exc}); its blocks must be "
                         f"discrete and scalar-convertible (Drake's primitives, the library's "
                         f"blocks, a TemplateSystem)") from None
