"""The trajectory modules' shared limits and argument checks (report section 2.1).

Every check raises a ValueError naming the motion class, the argument and the value.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..constants import SERVO_PERIOD_S

#: Joint range +/-320 deg of every revolute joint (report section 2.1).
Q_LIMIT_RAD: float = float(np.deg2rad(320.0))

#: Default length [s] of the held segment appended after the end of a trajectory.
DEFAULT_HOLD: float = 1.0

#: Servo period of the motion platform [s] (section 5.2: 1 kHz).
SERVO_PERIOD: float = SERVO_PERIOD_S

#: Longest motion and run [s]: a move (or its start time) beyond it is refused, as is a run
#: of :func:`scara_drake.simulation.simulate` (the signals are logged at the servo rate:
#: 0.25 MB per simulated second at 1 kHz, 150 MB for the longest run). One home for both:
#: a move longer than the longest run could never be played whole.
MAX_DURATION_S: float = 600.0

_N = 3
#: Drake's PiecewiseTrajectory needs consecutive breaks at least this far apart [s]
#: (its kEpsilonTime, the double epsilon); closer breaks fail a C++ assertion that ends the
#: process, so they are refused before Drake sees them.
_DRAKE_EPS_TIME = float(np.finfo(float).eps)
_MIN_SEGMENT = 1e-12  # profile segments shorter than this [s] are dropped
_Q_TOL = 1e-9  # tolerance [rad] of the range and continuity checks


def _fmt(value: Any) -> str:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return repr(value)
    if arr.ndim == 0:
        return repr(float(arr))
    return np.array2string(arr, precision=6, separator=", ")


def _vector(owner: str, name: str, value: Any, size: int = _N) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{owner}: {name} must be a numeric vector, got {value!r}") from exc
    if arr.shape != (size,):
        raise ValueError(
            f"{owner}: {name} must have shape ({size},), got shape {arr.shape}: {_fmt(arr)}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{owner}: {name} must be finite, got {_fmt(arr)}")
    arr.setflags(write=False)
    return arr


def _joint_vector(owner: str, name: str, value: Any, limit: float = Q_LIMIT_RAD) -> np.ndarray:
    """A finite 3-vector [rad] within +/-``limit`` (default 320 deg, section 2.1; a
    parameter set's ``q_limit`` where one is given)."""
    arr = _vector(owner, name, value)
    if np.any(np.abs(arr) > limit + _Q_TOL):
        raise ValueError(
            f"{owner}: {name} = {_fmt(arr)} rad is beyond the joint range "
            f"+/-{math.degrees(limit):.6g} deg (+/-{limit:.6f} rad): {_fmt(np.rad2deg(arr))} deg"
        )
    return arr


def _limit(owner: str, name: str, value: Any, size: int = _N) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{owner}: {name} must be numeric, got {value!r}") from exc
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    if arr.shape != (size,):
        raise ValueError(
            f"{owner}: {name} must be a scalar or have shape ({size},), "
            f"got shape {arr.shape}: {_fmt(arr)}"
        )
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise ValueError(f"{owner}: {name} must be finite and > 0, got {_fmt(arr)}")
    arr.setflags(write=False)
    return arr


def _positive_scalar(owner: str, name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{owner}: {name} must be a number, got {value!r}") from exc
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"{owner}: {name} must be finite and > 0, got {value!r}")
    return v


def _finite_scalar(owner: str, name: str, value: Any, *, nonnegative: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{owner}: {name} must be a number, got {value!r}") from exc
    if not math.isfinite(v) or (nonnegative and v < 0.0):
        cond = "finite and >= 0" if nonnegative else "finite"
        raise ValueError(f"{owner}: {name} must be {cond}, got {value!r}")
    return v


def _times(owner: str, t: Any) -> tuple[np.ndarray, bool]:
    """Return ``t`` as a 1-D float array and whether it was a scalar."""
    try:
        arr = np.asarray(t, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{owner}.evaluate: t must be numeric, got {t!r}") from exc
    if arr.ndim > 1:
        raise ValueError(f"{owner}.evaluate: t must be a scalar or 1-D, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{owner}.evaluate: t must be finite, got {_fmt(arr)}")
    return np.atleast_1d(arr), arr.ndim == 0


def _shape_output(
    q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, scalar: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if scalar:
        return q[0], qd[0], qdd[0]
    return q, qd, qdd

