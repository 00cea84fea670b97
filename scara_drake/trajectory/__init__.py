"""Reference trajectories for the SCARA joints (report sections 2.1, 4.3 and 6.3).

Joint vectors are ``q = [shoulder, elbow, wrist]`` in rad (rad/s, rad/s^2 for the
derivatives, s for time). ``q = [0, 0, 0]`` is the folded and ``q = [pi, pi, pi]`` the
extended configuration (eq. 2.9); every joint is limited to +/-320 deg
(:data:`Q_LIMIT_RAD`, section 2.1).

Motion objects
--------------
:class:`PointToPoint`
    Synchronised joint move: trapezoidal velocity (triangular when the peak velocity is not
    reached) or, with ``j_max``, a 7-segment jerk-limited S-curve. All joints follow one
    normalised profile ``s(t)`` in [0, 1], ``q(t) = q_start + (q_end - q_start) s(t)``.
:class:`MoveSequence`
    Point-to-point moves one after the other with a dwell between them.
:class:`CartesianMove`
    Straight end-effector line with a GL (orientation constant) or RT (end effector
    pointing radially) orientation, section 2.1, mapped to the joints by inverse kinematics.

Every motion object speaks one protocol, used by :func:`scara_drake.systems.planner.make_planner`:
``q_start``, ``q_end`` (3,), ``duration``, ``evaluate(t) -> (q, qd, qdd)``,
``commanded_velocity_zero_time()`` (the instants at which the commanded velocity becomes
zero after moving, the start of the report's settling time, section 6.3) and
``reference_trajectory(sample_period) -> (PiecewisePolynomial, derivative_order)``:
either the exact polynomial joint trajectory with ``derivative_order = 2`` or a stacked
``[q; qd; qdd]`` first-order hold with ``derivative_order = 0``.

The report's motions (Fig. 6.6, Table 6.4)
------------------------------------------
Section 6.3 runs eight motions at 10 rad/s and 10 rad/s^2 ("10 m/s" in the text is a
slip: the joints are rotational). Fig. 6.6 is only a picture; our documented assumption
is single-axis moves of pi rad, as listed here (:func:`motion`, :data:`MOTIONS`):

====== ================= ================= ==============================================
Motion q_start [rad]     q_end [rad]       Description
====== ================= ================= ==============================================
1      [0, pi, pi]       [pi, pi, pi]      shoulder 0 -> pi, elbow and wrist extended
2      [0, 0, 0]         [pi, 0, 0]        shoulder 0 -> pi, elbow and wrist folded
3      [0, 0, 0]         [0, pi, 0]        elbow 0 -> pi, starts folded
4      [pi, pi, pi]      [pi, 0, pi]       elbow pi -> 0, starts extended
5      [pi, pi, pi]      [pi, pi, 0]       wrist pi -> 0, extended
6      [0, 0, 0]         [0, 0, pi]        wrist 0 -> pi, folded
7      [0, 0, 0]         [pi, pi, pi]      all joints, folded -> extended
8      [pi, pi, pi]      [0, 0, 0]         all joints, extended -> folded
====== ================= ================= ==============================================

A move of pi rad at 10 rad/s and 10 rad/s^2 never reaches 10 rad/s: the profile is
triangular with peak sqrt(10 pi) = 5.605 rad/s and duration 2 sqrt(pi/10) = 1.121 s.

:func:`table_4_1_motion` is the simulation of section 4.3 / Table 4.1 (shoulder moves pi
with the other joints extended, 10 rad/s, 10 rad/s^2; the same as motion 1) and
:func:`table_j2_motion` the folded -> extended move of App. J / Table J.2 at 2 rad/s and
2 rad/s^2.

Modules
-------
:mod:`.profiles` the normalised profile, :class:`PointToPoint` and :class:`MoveSequence`;
:mod:`.cartesian` :class:`CartesianMove`; :mod:`.motions` the report's motions. Every name
is importable from this package, as it was from the single module it replaces.
"""

from __future__ import annotations

# the public names, and ("_x as _x") the private ones other modules use
from ._common import DEFAULT_HOLD, Q_LIMIT_RAD, SERVO_PERIOD
from .cartesian import CartesianMove
from .motions import (
    MOTION_TABLE,
    MOTIONS,
    motion,
    motion_end,
    resolve_motion,
    table_4_1_motion,
    table_j2_motion,
)
from .profiles import MoveSequence, PointToPoint, check_servo_grid
from .profiles import _make_profile as _make_profile

__all__ = [
    "DEFAULT_HOLD",
    "MOTIONS",
    "MOTION_TABLE",
    "Q_LIMIT_RAD",
    "SERVO_PERIOD",
    "CartesianMove",
    "MoveSequence",
    "PointToPoint",
    "check_servo_grid",
    "motion",
    "motion_end",
    "resolve_motion",
    "table_4_1_motion",
    "table_j2_motion",
]
