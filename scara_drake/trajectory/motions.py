"""The report's motions: motions 1-8 of Fig. 6.6 / Table 6.4, Table 4.1's and Table J.2's
(section 6.3, App. J); see :mod:`scara_drake.trajectory` for the table of assumptions.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ._common import SERVO_PERIOD
from .profiles import PointToPoint

_PI = math.pi
_FOLDED = (0.0, 0.0, 0.0)
_EXTENDED = (_PI, _PI, _PI)

#: Motions 1-8 of Fig. 6.6 / Table 6.4 as ``number -> (q_start, q_end, description)``
#: (our documented assumption, see the module docstring).
MOTION_TABLE: dict[int, tuple[tuple[float, float, float], tuple[float, float, float], str]] = {
    1: ((0.0, _PI, _PI), _EXTENDED, "shoulder 0 -> pi, elbow and wrist extended"),
    2: (_FOLDED, (_PI, 0.0, 0.0), "shoulder 0 -> pi, elbow and wrist folded"),
    3: (_FOLDED, (0.0, _PI, 0.0), "elbow 0 -> pi, starts folded"),
    4: (_EXTENDED, (_PI, 0.0, _PI), "elbow pi -> 0, starts extended"),
    5: (_EXTENDED, (_PI, _PI, 0.0), "wrist pi -> 0, extended"),
    6: (_FOLDED, (0.0, 0.0, _PI), "wrist 0 -> pi, folded"),
    7: (_FOLDED, _EXTENDED, "all joints, folded -> extended"),
    8: (_EXTENDED, _FOLDED, "all joints, extended -> folded"),
}


def motion(
    number: int,
    *,
    v_max: float | np.ndarray = 10.0,
    a_max: float | np.ndarray = 10.0,
    j_max: float | np.ndarray | None = None,
    t_start: float = 0.0,
    time_grid: float | None = SERVO_PERIOD,
) -> PointToPoint:
    """Motion ``number`` (1-8) of the report's Fig. 6.6 / Table 6.4.

    Defaults 10 rad/s and 10 rad/s^2 as in section 6.3; see :data:`MOTION_TABLE` and the
    module docstring for the assumed start and end configurations. ``time_grid`` puts the
    profile's switch times on the 1 ms servo grid (the DSP planner's; ``t_start`` must
    then be on it too), ``None`` gives the exact time-optimal profile.

    Raises
    ------
    ValueError
        If ``number`` is not an integer 1-8 (the message names it).
    """
    if (
        isinstance(number, bool)
        or not isinstance(number, int | np.integer)
        or int(number) not in MOTION_TABLE
    ):
        raise ValueError(f"motion: number must be an integer 1-8, got {number!r}")
    q0, q1, _ = MOTION_TABLE[int(number)]
    return PointToPoint(q0, q1, v_max, a_max, j_max=j_max, t_start=t_start,
                        time_grid=time_grid)


#: Motions 1-8 at the report's 10 rad/s and 10 rad/s^2 (section 6.3).
MOTIONS: dict[int, PointToPoint] = {n: motion(n) for n in MOTION_TABLE}


def table_4_1_motion(*, t_start: float = 0.0,
                     time_grid: float | None = SERVO_PERIOD) -> PointToPoint:
    """Simulation motion of section 4.3 / Table 4.1.

    The shoulder moves pi rad (0 -> pi) with elbow and wrist extended (pi), at 10 rad/s and
    10 rad/s^2 (switch times on the servo grid unless ``time_grid=None``).
    """
    return PointToPoint((0.0, _PI, _PI), _EXTENDED, 10.0, 10.0, t_start=t_start,
                        time_grid=time_grid)


def table_j2_motion(*, t_start: float = 0.0,
                    time_grid: float | None = SERVO_PERIOD) -> PointToPoint:
    """Folded -> extended at 2 rad/s and 2 rad/s^2 (App. J, Table J.2)."""
    return PointToPoint(_FOLDED, _EXTENDED, 2.0, 2.0, t_start=t_start, time_grid=time_grid)


def motion_end(m: Any) -> float:
    """The instant [s] a motion object ends: its ``t_end``, else ``t_start + duration``,
    else ``duration`` (a protocol object without ``t_start`` starts at 0). Every default
    run length (the end plus a tail) and the checks along a motion read it: a user object
    with ``t_start`` but no ``t_end`` ended at its ``duration`` there, t_start too early."""
    if hasattr(m, "t_end"):
        return float(m.t_end)
    return float(getattr(m, "t_start", 0.0)) + float(m.duration)


def resolve_motion(spec: Any, *, time_grid: float | None = SERVO_PERIOD) -> Any:
    """A motion object from a report motion number 1-8 (:func:`motion`, its switch times on
    ``time_grid`` [s]: a loop passes its servo period) or any object of the planner protocol
    (``evaluate``, ``reference_trajectory``, ``duration``, returned as it is): the one place
    where a motion number becomes a motion."""
    if isinstance(spec, bool):
        raise ValueError(f"motion must be a motion number 1-8 or a motion object, got {spec!r}")
    if isinstance(spec, int | np.integer):
        return motion(int(spec), time_grid=time_grid)
    for attr in ("evaluate", "reference_trajectory", "duration"):
        if not hasattr(spec, attr):
            raise ValueError(f"motion must be a motion number 1-8 or a trajectory object with "
                             f"{attr}(), got {type(spec).__name__}")
    return spec

