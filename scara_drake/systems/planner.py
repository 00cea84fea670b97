"""Reference-trajectory source of the motion-control loop (report sections 3.1, 4.3, 6.3).

:func:`make_planner` wraps any motion object of :mod:`scara_drake.trajectory` (or one of the
report's motions 1-8, Fig. 6.6 / Table 6.4) in a Drake diagram made only of built-in C++
systems (``TrajectorySource`` and ``Demultiplexer``), so it converts to AutoDiffXd and
Expression and costs no Python per evaluation. :func:`make_reference_source` is the same
planner as its one ``TrajectorySource`` leaf, output [q_ref; qd_ref; qdd_ref]: what
``build_closed_loop`` uses (a sub-diagram costs the simulation about 1.5 % per period in
Drake's bookkeeping; the split is added only where a block needs the three parts).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, TrajectorySource

from .. import trajectory as _trajectory

__all__ = ["PLANNER_OUTPUTS", "make_planner", "make_reference_source"]

#: Names of the planner's output ports, each of size 3.
PLANNER_OUTPUTS: tuple[str, str, str] = ("q_ref", "qd_ref", "qdd_ref")

_N = 3


def _source(motion: Any, sample_period: float, who: str, name: str) -> TrajectorySource:
    """The TrajectorySource ``name`` playing ``motion``, with the errors named after ``who``."""
    try:
        dt = float(sample_period)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"{who}: sample_period must be a number, got {sample_period!r}"
        ) from exc
    if not math.isfinite(dt) or dt <= 0.0:
        raise ValueError(
            f"{who}: sample_period must be finite and > 0, got {sample_period!r}"
        )
    if isinstance(motion, int | np.integer) and not isinstance(motion, bool):
        motion = _trajectory.resolve_motion(motion, time_grid=dt)
    if not callable(getattr(motion, "reference_trajectory", None)):
        raise ValueError(
            f"{who}: motion must be a motion number 1-8 or an object with "
            f"reference_trajectory(), got {motion!r}"
        )
    traj, order = motion.reference_trajectory(sample_period=dt)
    expected = {2: _N, 0: 3 * _N}
    if order not in expected or traj.rows() != expected[order] or traj.cols() != 1:
        raise ValueError(
            f"{who}: motion.reference_trajectory() returned a {traj.rows()}x{traj.cols()} "
            f"trajectory with derivative order {order!r}; expected 3x1 with order 2 or 9x1 "
            f"with order 0"
        )
    source = TrajectorySource(traj, output_derivative_order=order)
    source.set_name(name)
    return source


def make_reference_source(motion: Any, *, sample_period: float = _trajectory.SERVO_PERIOD,
                          name: str = "planner") -> TrajectorySource:
    """The planner as one C++ leaf named ``name``: a ``TrajectorySource`` playing the motion.

    Parameters
    ----------
    motion : motion object or int
        Anything with ``reference_trajectory(sample_period) -> (trajectory, order)``
        (:class:`~scara_drake.trajectory.PointToPoint`,
        :class:`~scara_drake.trajectory.MoveSequence`,
        :class:`~scara_drake.trajectory.CartesianMove`): ``order = 2`` with a 3-row exact
        polynomial q, or ``order = 0`` with a 9-row stacked ``[q; qd; qdd]``. An ``int`` 1-8
        selects the report's motion of that number (Fig. 6.6, Table 6.4; 10 rad/s and
        10 rad/s^2 as in section 6.3) via :func:`scara_drake.trajectory.motion`, its switch
        times on the ``sample_period`` grid.
    sample_period : float
        Servo period [s] at which sampled (Cartesian) references are tabulated and on
        whose grid a motion number switches (1 ms, section 5.2).

    Returns
    -------
    TrajectorySource
        No inputs; one output of size 9, [q_ref; qd_ref; qdd_ref], the three parts of
        :func:`make_planner`'s ports:

        ``q_ref``
            Reference joint angles [shoulder, elbow, wrist] [rad].
        ``qd_ref``
            Reference joint velocities [rad/s].
        ``qdd_ref``
            Reference joint accelerations [rad/s^2] (the computed-torque feed-forward,
            section 3.1).

        Before the trajectory starts and after it ends the position is held and the
        derivatives are zero.

    Raises
    ------
    ValueError
        If ``motion`` is neither an int 1-8 nor a motion object, ``sample_period`` is not
        finite and > 0, or the reference has the wrong size.
    """
    return _source(motion, sample_period, "make_reference_source", name)


def make_planner(motion: Any, *, sample_period: float = _trajectory.SERVO_PERIOD) -> Diagram:
    """Diagram named ``"planner"`` that plays a motion's joint reference.

    :func:`make_reference_source` (the same arguments, the same errors) split into three
    named outputs of size 3: ``q_ref`` [rad], ``qd_ref`` [rad/s], ``qdd_ref`` [rad/s^2]
    (the computed-torque feed-forward, section 3.1). Before the trajectory starts and
    after it ends the position is held and the derivatives are zero.
    """
    builder = DiagramBuilder()
    source = builder.AddSystem(_source(motion, sample_period, "make_planner",
                                       "reference_trajectory"))
    demux = builder.AddNamedSystem("split_q_qd_qdd", Demultiplexer([_N, _N, _N]))
    builder.Connect(source.get_output_port(0), demux.get_input_port(0))
    for i, name in enumerate(PLANNER_OUTPUTS):
        builder.ExportOutput(demux.get_output_port(i), name)
    diagram = builder.Build()
    diagram.set_name("planner")
    return diagram
