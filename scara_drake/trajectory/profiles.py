"""Joint-space moves (sections 4.3, 6.3): the normalised profile s(t), point-to-point
moves (trapezoidal or 7-segment S-curve) and sequences of them with dwells.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import KW_ONLY, dataclass, field
from typing import Any

import numpy as np
from pydrake.polynomial import Polynomial
from pydrake.trajectories import PiecewisePolynomial

from ._common import (
    _DRAKE_EPS_TIME,
    _MIN_SEGMENT,
    _N,
    _Q_TOL,
    DEFAULT_HOLD,
    MAX_DURATION_S,
    SERVO_PERIOD,
    _finite_scalar,
    _fmt,
    _joint_vector,
    _limit,
    _positive_scalar,
    _shape_output,
    _times,
)


# --------------------------------------------------------------------------------------
# the normalised profile s(t)
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class _Profile:
    """Unit-distance rest-to-rest profile s(tau), s(0) = 0, s(T) = 1, as cubic segments.

    On segment k (local time ``u = tau - breaks[k]``)
    ``s = s0 + v0 u + a0 u^2 / 2 + jerk u^3 / 6``.
    """

    breaks: np.ndarray  # (K+1,), breaks[0] = 0, breaks[-1] = duration
    s0: np.ndarray
    v0: np.ndarray
    a0: np.ndarray
    jerk: np.ndarray
    peak_velocity: float
    peak_acceleration: float

    @property
    def duration(self) -> float:
        return float(self.breaks[-1])

    def evaluate(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tau = np.asarray(tau, dtype=float)
        s = np.where(tau >= self.duration, 1.0, 0.0)
        sd = np.zeros_like(tau)
        sdd = np.zeros_like(tau)
        inside = (tau >= 0.0) & (tau < self.duration)
        if np.any(inside):
            ti = tau[inside]
            k = np.clip(np.searchsorted(self.breaks, ti, side="right") - 1, 0, len(self.s0) - 1)
            u = ti - self.breaks[k]
            j, a0, v0 = self.jerk[k], self.a0[k], self.v0[k]
            s[inside] = self.s0[k] + u * (v0 + u * (a0 / 2.0 + u * j / 6.0))
            sd[inside] = v0 + u * (a0 + u * j / 2.0)
            sdd[inside] = a0 + u * j
        return s, sd, sdd


def _on_grid(specs: list[tuple[float, float, float]], grid: float
             ) -> list[tuple[float, float, float]]:
    """Stretch segment durations up to whole multiples of ``grid`` and rescale the profile.

    The shape (signs of acceleration and jerk per segment) is kept; every duration is
    rounded up, then the amplitude is scaled so the unit distance is still covered exactly.
    For the 7-segment S-curve the accelerations at the segment starts are rebuilt from the
    rounded jerk phases, so the acceleration stays continuous. Durations only grow, so the
    peak velocity, acceleration and jerk can only fall: the limits still hold (the
    distance covered, J T1 (T1 + T2) (2 T1 + T2 + T4) for the S-curve or A Ta (Ta + Tv) for
    the trapezoid, grows with every duration at a fixed amplitude).
    """
    durs = [math.ceil(d / grid - 1e-9) * grid if d > _MIN_SEGMENT else 0.0
            for d, _, _ in specs]
    if not any(durs):
        # a move so short (a displacement of 1e-300 rad, or limits of 1e30) that its
        # time-optimal segments last less than _MIN_SEGMENT: one period per acceleration
        # (jerk) segment; slower than time-optimal, so within the limits
        durs = [grid if (i % 2 == 0 if len(specs) == 7 else i != 1) else 0.0
                for i in range(len(specs))]
    elif len(specs) != 7 and durs[1] and not (durs[0] or durs[2]):
        # ramps below _MIN_SEGMENT but a coast (a_max of 1e300 at a finite v_max): one
        # period per ramp, the coast kept (its peak velocity stays below the coast's)
        durs = [grid, durs[1], grid]
    if len(specs) == 7:
        # unit jerk; the acceleration phases reach T1 (rising) and -T5 (falling), the jerk
        # phases of each pair have the same (rounded) duration
        t1, t5 = durs[0], durs[4]
        unit = [(0.0, 1.0), (t1, 0.0), (t1, -1.0), (0.0, 0.0), (0.0, -1.0), (-t5, 0.0),
                (-t5, 1.0)]
    else:
        scale = max(max(abs(a), abs(j)) for _, a, j in specs)
        unit = [(acc / scale, jk / scale) for _, acc, jk in specs]
    # distance covered with the normalised amplitude (linear in the amplitude)
    s_cur, v_cur = 0.0, 0.0
    for dur, (acc, jk) in zip(durs, unit, strict=True):
        s_cur += dur * (v_cur + dur * (acc / 2.0 + dur * jk / 6.0))
        v_cur += dur * (acc + dur * jk / 2.0)
    k = 1.0 / s_cur
    return [(d, acc * k, jk * k) for d, (acc, jk) in zip(durs, unit, strict=True)]


def _on_the_grid(t: float, grid: float) -> bool:
    """Whether ``t`` is a multiple of ``grid`` (to 1e-9 of the grid)."""
    return abs(t / grid - round(t / grid)) <= 1e-9


def _time_grids(motion: Any) -> list[float]:
    """The ``time_grid`` of a motion and of its ``moves`` (a sequence's), the Nones left out."""
    grid = getattr(motion, "time_grid", None)
    out = [] if grid is None else [float(grid)]
    for m in getattr(motion, "moves", ()) or ():
        out += _time_grids(m)
    return out


def check_servo_grid(motion: Any, period: float, *, owner: str = "motion") -> None:
    """ValueError when a motion's ``time_grid`` (or a sequence's move's) is not a multiple
    of the servo ``period`` [s] (to 1e-9 of the period).

    A grid move switches acceleration only at ``t_start + k time_grid``; on a loop sampled
    every ``period`` those instants are sampling instants only when the grid is a multiple
    of the period (1 ms moves on a 4 kHz loop are; on a 500 Hz loop a switch at an odd
    millisecond falls between two samples and the sampled feed-forward is late by half a
    period). The message names the grid, the period and the
    way out. Motions without a grid (``time_grid=None``, quintics, user objects) pass.
    """
    for grid in _time_grids(motion):
        if not _on_the_grid(grid, period):
            raise ValueError(
                f"{owner}: time_grid = {grid!r} s is not a multiple of the servo period "
                f"{period!r} s ({1.0 / period:g} Hz): the move's switch times would fall "
                f"between the loop's samples (the sampled feed-forward is exact only on "
                f"them); build the {owner} with time_grid={period!r} (the period) or "
                f"time_grid=None")


def _make_profile(v: float, a: float, j: float | None, grid: float | None = None,
                  owner: str = "motion") -> _Profile:
    """Time-optimal rest-to-rest profile over unit distance (closed form).

    Without ``j`` (trapezoid, bang-coast-bang acceleration): accelerate at ``a`` to
    ``vp = min(v, sqrt(a))``, coast, decelerate. With ``j`` (7-segment S-curve): jerk
    phases of length ``Tj``, constant-acceleration phases ``Tac``, cruise ``Tv``. The
    acceleration phase to a peak velocity ``vp`` covers ``vp (vp/a + a/j) / 2`` when
    ``vp >= a^2/j`` (a reached) and ``vp sqrt(vp/j)`` otherwise; the peak velocity is
    ``v`` if twice that fits in the unit distance, else the root of
    ``2 d_acc(vp) = 1``: ``vp^2 + vp a^2/j - a = 0`` or ``vp = (j/4)^(1/3)``.

    ValueError (naming ``owner`` and the limit) when the move would last longer than
    :data:`MAX_DURATION_S`, with or without the grid (:func:`_check_limits`).
    """
    if not math.isfinite(v):  # nothing moves
        empty = np.zeros(0)
        return _Profile(np.zeros(1), empty, empty, empty, empty, 0.0, 0.0)
    _check_limits(owner, v, a, j)
    profile = _build_profile(v, a, j, grid)
    if not profile.duration <= MAX_DURATION_S:
        raise ValueError(f"{owner}: time_grid = {grid!r} s stretches the move to "
                         f"{profile.duration:.3g} s, beyond the longest motion of "
                         f"{MAX_DURATION_S:g} s (MAX_DURATION_S)")
    return profile


def _build_profile(v: float, a: float, j: float | None, grid: float | None) -> _Profile:
    """:func:`_make_profile` for a move of bounded duration."""

    if j is None:
        if v * v <= a:  # peak velocity reached: trapezoid
            ta, tv, vp = v / a, 1.0 / v - v / a, v
        else:  # triangle
            vp = math.sqrt(a)
            ta, tv = vp / a, 0.0
        specs = [(ta, a, 0.0), (tv, 0.0, 0.0), (ta, -a, 0.0)]
        a_peak = a
    else:
        if v * j >= a * a:
            tj, tac = a / j, v / a - a / j
        else:
            tj, tac = math.sqrt(v / j), 0.0
        d_acc = v * (2.0 * tj + tac) / 2.0
        if 2.0 * d_acc <= 1.0:
            vp = v
            tv = (1.0 - 2.0 * d_acc) / v
        else:
            tv = 0.0
            c = a * a / j   # c * c, not c ** 2: inf (not OverflowError) for a huge a_max
            vp = 2.0 * a / (c + math.sqrt(c * c + 4.0 * a))
            if vp >= a * a / j:
                tj, tac = a / j, vp / a - a / j
            else:
                vp = (j / 4.0) ** (1.0 / 3.0)
                tj, tac = math.sqrt(vp / j), 0.0
        tac = max(tac, 0.0)
        a_peak = j * tj
        specs = [
            (tj, 0.0, j),
            (tac, a_peak, 0.0),
            (tj, a_peak, -j),
            (tv, 0.0, 0.0),
            (tj, 0.0, -j),
            (tac, -a_peak, 0.0),
            (tj, -a_peak, j),
        ]

    if grid is not None:
        specs = _on_grid(specs, grid)
    breaks, s0, v0, a0, jerk = [0.0], [], [], [], []
    s_cur, v_cur = 0.0, 0.0
    vp_grid, ap_grid = 0.0, 0.0
    for dur, acc, jk in specs:
        if dur <= _MIN_SEGMENT:
            continue
        s0.append(s_cur)
        v0.append(v_cur)
        a0.append(acc)
        jerk.append(jk)
        s_cur += dur * (v_cur + dur * (acc / 2.0 + dur * jk / 6.0))
        v_cur += dur * (acc + dur * jk / 2.0)
        vp_grid = max(vp_grid, abs(v_cur))
        ap_grid = max(ap_grid, abs(acc), abs(acc + dur * jk))
        breaks.append(breaks[-1] + dur)
    arrs = [np.array(x, dtype=float) for x in (breaks, s0, v0, a0, jerk)]
    if grid is not None:
        vp, a_peak = vp_grid, ap_grid
    return _Profile(*arrs, peak_velocity=float(vp), peak_acceleration=float(a_peak))


# --------------------------------------------------------------------------------------
# polynomial segments -> PiecewisePolynomial
# --------------------------------------------------------------------------------------
def _pp_from_segments(
    segments: list[tuple[float, float, np.ndarray]],
    t_first: float,
    q_first: np.ndarray,
    t_last: float,
    q_last: np.ndarray,
    hold: float,
    owner: str = "trajectory",
) -> PiecewisePolynomial:
    """Build a PiecewisePolynomial from exact segments ``(t0, t1, coeffs (3, n))``.

    A held (constant) segment ``[0, t_first]`` is prepended when ``t_first > 0`` and one of
    length ``hold`` is appended after ``t_last``.
    """
    breaks: list[float] = []
    polys: list[np.ndarray] = []

    def const(q: np.ndarray) -> np.ndarray:
        return np.array([[Polynomial([float(qi)])] for qi in q], dtype=object)

    if t_first > 0.0:
        breaks.append(0.0)
        polys.append(const(q_first))
    for t0, _t1, coeffs in segments:
        breaks.append(float(t0))
        polys.append(
            np.array([[Polynomial([float(c) for c in row])] for row in coeffs], dtype=object)
        )
    breaks.append(float(t_last))
    polys.append(const(q_last))
    breaks.append(float(t_last) + hold)
    _check_breaks(owner, breaks)
    return PiecewisePolynomial(polys, breaks)


def _check_breaks(owner: str, breaks: list[float]) -> None:
    """ValueError unless consecutive breaks are Drake's time resolution apart (a shorter
    segment would fail Drake's assertion, which ends the process instead of raising)."""
    steps = np.diff(np.asarray(breaks, dtype=float))
    short = np.nonzero(~(steps >= _DRAKE_EPS_TIME))[0]
    if short.size:
        k = int(short[0])
        raise ValueError(
            f"{owner}: the segment [{breaks[k]!r}, {breaks[k + 1]!r}] s is shorter than "
            f"{_DRAKE_EPS_TIME:.3g} s, the time resolution of a Drake trajectory at these "
            "times (a start time, hold or dwell too small or too large for its move)")


def _check_limits(owner: str, vs: float, as_: float, js: float | None) -> None:
    """ValueError unless the time-optimal move over unit distance at the scaled limits
    (per-joint limit over the joint's distance) lasts at most :data:`MAX_DURATION_S`.

    Lower bounds of its duration: 1/v (the mean speed is at most v), 2/sqrt(a) (bang-bang
    acceleration), (32/j)^(1/3) (bang-bang jerk); checked before the profile is built,
    so its arithmetic cannot overflow or divide by a vanished distance.
    """
    for name, bound in (("v_max", 1.0 / vs), ("a_max", 2.0 / math.sqrt(as_)),
                        ("j_max", None if js is None else (32.0 / js) ** (1.0 / 3.0))):
        if bound is not None and not bound <= MAX_DURATION_S:
            raise ValueError(
                f"{owner}: {name} is too small for the move: it takes at least {bound:.3g} "
                f"s, beyond the longest motion of {MAX_DURATION_S:g} s (MAX_DURATION_S)")


# --------------------------------------------------------------------------------------
# point-to-point joint move
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class PointToPoint:
    """Synchronised point-to-point joint move (report sections 4.3 and 6.3).

    All joints start and stop together and follow one normalised rest-to-rest profile
    ``s(t)`` in [0, 1]: ``q_i(t) = q_start_i + (q_end_i - q_start_i) s(t)``. The profile's
    limits are the tightest over the moving joints, ``v_max_i / |dq_i|``,
    ``a_max_i / |dq_i|`` (and ``j_max_i / |dq_i|``), so the joint needing the longest time
    sets the duration and the others are scaled versions of it. Without ``j_max`` the
    profile is a trapezoid in velocity (bang-coast-bang acceleration), triangular when the
    peak velocity is not reached (pi rad at 10 rad/s, 10 rad/s^2: peak 5.605 rad/s,
    1.121 s, as in section 6.3's motions); with ``j_max`` it is the 7-segment jerk-limited
    S-curve, including the cases where a_max or v_max are not reached (closed-form segment
    durations).

    Parameters
    ----------
    q_start, q_end : array_like, shape (3,)
        Start and end configuration [rad], within +/-320 deg (section 2.1).
    v_max, a_max : float or array_like, shape (3,)
        Per-joint velocity [rad/s] and acceleration [rad/s^2] limits, > 0.
    j_max : float or array_like, shape (3,), optional
        Per-joint jerk limit [rad/s^3], > 0; ``None`` gives the trapezoid.
    t_start : float
        Start time [s]. The move holds ``q_start`` before and ``q_end`` after.
    time_grid : float, optional
        Put every segment boundary on a multiple of this period [s] (the servo period, as a
        DSP planner generating the profile sample by sample does): durations are rounded
        up and the profile rescaled, so the limits still hold. With it, the sampled
        acceleration feed-forward is exact between samples. ``t_start`` must then be a
        multiple of it too (to 1e-9 of the period).

    Raises
    ------
    ValueError
        On wrong shapes, NaN/inf, non-positive limits, targets beyond +/-320 deg or a
        ``t_start`` off the ``time_grid``; the message names the argument and its value.
    """

    q_start: np.ndarray
    q_end: np.ndarray
    v_max: float | np.ndarray
    a_max: float | np.ndarray
    _: KW_ONLY
    j_max: float | np.ndarray | None = None
    t_start: float = 0.0
    time_grid: float | None = None
    _profile: _Profile = field(init=False, repr=False)

    def __post_init__(self) -> None:
        owner = "PointToPoint"
        q0 = _joint_vector(owner, "q_start", self.q_start)
        q1 = _joint_vector(owner, "q_end", self.q_end)
        v = _limit(owner, "v_max", self.v_max)
        a = _limit(owner, "a_max", self.a_max)
        j = None if self.j_max is None else _limit(owner, "j_max", self.j_max)
        t0 = _finite_scalar(owner, "t_start", self.t_start)
        if abs(t0) > MAX_DURATION_S:
            raise ValueError(f"{owner}: t_start must be within +/-{MAX_DURATION_S:g} s "
                             f"(MAX_DURATION_S, the longest motion), got {t0!r}")
        grid = None if self.time_grid is None else _positive_scalar(owner, "time_grid",
                                                                     self.time_grid)
        if grid is not None and not _on_the_grid(t0, grid):
            raise ValueError(
                f"{owner}: t_start = {t0!r} s is not a multiple of time_grid = {grid!r} s: "
                "the profile's switch times would leave the servo grid (the sampled "
                "feed-forward is exact only on it); start on the grid or pass "
                "time_grid=None")
        object.__setattr__(self, "time_grid", grid)
        for name, value in (("q_start", q0), ("q_end", q1), ("v_max", v), ("a_max", a)):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "j_max", j)
        object.__setattr__(self, "t_start", t0)

        dq = np.abs(q1 - q0)
        moving = dq > 0.0
        if np.any(moving):
            with np.errstate(over="ignore"):    # a subnormal step: an infinite scale
                vs = float(np.min(v[moving] / dq[moving]))
                as_ = float(np.min(a[moving] / dq[moving]))
                js = None if j is None else float(np.min(j[moving] / dq[moving]))
        else:
            vs, as_, js = math.inf, math.inf, None
        object.__setattr__(self, "_profile", _make_profile(vs, as_, js, grid, owner))

    # ---- basic properties -----------------------------------------------------------
    @property
    def duration(self) -> float:
        """Duration of the move [s] (0 for a zero-length move)."""
        return self._profile.duration

    @property
    def t_end(self) -> float:
        """Time [s] at which the move ends (``t_start + duration``)."""
        return self.t_start + self.duration

    @property
    def delta(self) -> np.ndarray:
        """Joint displacement ``q_end - q_start`` [rad]."""
        return self.q_end - self.q_start

    @property
    def peak_velocity(self) -> np.ndarray:
        """Peak joint speeds [rad/s] reached by the profile, shape (3,)."""
        return np.abs(self.delta) * self._profile.peak_velocity

    @property
    def peak_acceleration(self) -> np.ndarray:
        """Peak joint accelerations [rad/s^2] (magnitude), shape (3,)."""
        return np.abs(self.delta) * self._profile.peak_acceleration

    def switch_times(self) -> np.ndarray:
        """Absolute times [s] of the profile's segment boundaries (start and end included)."""
        return self.t_start + self._profile.breaks

    def commanded_velocity_zero_time(self) -> np.ndarray:
        """Times [s] at which the commanded velocity becomes zero after moving.

        The report's settling time (section 6.3, Table 6.4) runs from this instant until
        |e| < 8e-5 rad (50.93 counts of the report's encoder). Empty for a zero-length move.
        """
        return np.array([self.t_end]) if self.duration > 0.0 else np.zeros(0)

    def shifted(self, t_start: float) -> PointToPoint:
        """The same move starting at ``t_start``."""
        return dataclasses.replace(self, t_start=t_start)

    # ---- evaluation -------------------------------------------------------------------
    def normalised(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The common normalised profile ``(s, ds/dt, d2s/dt2)`` at absolute times ``t``."""
        tt, scalar = _times("PointToPoint", t)
        s, sd, sdd = self._profile.evaluate(tt - self.t_start)
        if scalar:
            return s[0], sd[0], sdd[0]
        return s, sd, sdd

    def evaluate(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint position, velocity and acceleration at time(s) ``t``.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Absolute time(s) [s].

        Returns
        -------
        q, qd, qdd : ndarray
            Shape (3,) each for scalar ``t``, (N, 3) each otherwise [rad, rad/s, rad/s^2].
            ``q_start`` (zero derivatives) before ``t_start``, ``q_end`` exactly from the
            end on.
        """
        tt, scalar = _times("PointToPoint", t)
        s, sd, sdd = self._profile.evaluate(tt - self.t_start)
        dq = self.delta
        after = (tt >= self.t_end)[:, None]  # the same float as the trajectory's last break
        q = np.where(after, self.q_end, self.q_start + s[:, None] * dq)
        qd = np.where(after, 0.0, sd[:, None] * dq)
        qdd = np.where(after, 0.0, sdd[:, None] * dq)
        return _shape_output(q, qd, qdd, scalar)

    def _segments(self) -> list[tuple[float, float, np.ndarray]]:
        """Exact polynomial segments of q, ``(t0, t1, coeffs)`` with coeffs (3, 4)."""
        p = self._profile
        dq = self.delta
        out = []
        for k in range(len(p.s0)):
            coeffs = np.stack(
                [
                    self.q_start + dq * p.s0[k],
                    dq * p.v0[k],
                    dq * (p.a0[k] / 2.0),
                    dq * (p.jerk[k] / 6.0),
                ],
                axis=1,
            )
            out.append((self.t_start + p.breaks[k], self.t_start + p.breaks[k + 1], coeffs))
        return out

    def to_piecewise_polynomial(self, *, hold: float = DEFAULT_HOLD) -> PiecewisePolynomial:
        """The move as a Drake ``PiecewisePolynomial`` of q (3 x 1) from its exact segments.

        Quadratic segments for the trapezoid, cubic for the S-curve, so ``derivative(1)``
        and ``derivative(2)`` reproduce qd and qdd exactly (a resampled spline would spoil
        the acceleration feed-forward of the computed-torque loop, section 3.1). A held
        segment ``[0, t_start]`` is prepended when ``t_start > 0`` and one of ``hold``
        seconds is appended after the end.
        """
        hold = _positive_scalar("PointToPoint.to_piecewise_polynomial", "hold", hold)
        return _pp_from_segments(
            self._segments(), self.t_start, self.q_start, self.t_end, self.q_end, hold,
            "PointToPoint.to_piecewise_polynomial")

    def reference_trajectory(
        self, sample_period: float = SERVO_PERIOD
    ) -> tuple[PiecewisePolynomial, int]:
        """``(q trajectory, 2)``: exact polynomial q, differentiated twice by the planner.

        ``sample_period`` is accepted for protocol compatibility and not needed here.
        """
        _positive_scalar("PointToPoint.reference_trajectory", "sample_period", sample_period)
        return self.to_piecewise_polynomial(), 2


# --------------------------------------------------------------------------------------
# sequences of moves
# --------------------------------------------------------------------------------------
class MoveSequence:
    """Point-to-point moves executed one after the other with a dwell between them.

    The first move keeps its ``t_start``; each next move starts ``dwell`` seconds after
    the previous one ended (the moves' own ``t_start`` values are replaced).

    Parameters
    ----------
    moves : sequence of PointToPoint
        Non-empty; each must start where the previous one ended (to 1e-9 rad).
    dwell : float
        Pause [s] between consecutive moves, >= 0 (no dwell after the last one). A move
        with a ``time_grid`` must start on it: the previous move's end plus ``dwell`` a
        multiple of its period.

    Raises
    ------
    ValueError
        If ``moves`` is empty or not made of :class:`PointToPoint`, ``dwell`` is invalid,
        ``moves[k].q_start`` differs from ``moves[k-1].q_end`` or a grid move would start
        off its grid (the message names ``k``).
    """

    def __init__(self, moves: Sequence[PointToPoint], *, dwell: float = 0.0) -> None:
        moves = list(moves)
        if not moves:
            raise ValueError("MoveSequence: moves must not be empty")
        for k, m in enumerate(moves):
            if not isinstance(m, PointToPoint):
                raise ValueError(f"MoveSequence: moves[{k}] must be a PointToPoint, got {m!r}")
        self._dwell = _finite_scalar("MoveSequence", "dwell", dwell, nonnegative=True)
        if self._dwell > MAX_DURATION_S:
            raise ValueError(f"MoveSequence: dwell must be at most {MAX_DURATION_S:g} s "
                             f"(MAX_DURATION_S, the longest motion), got {self._dwell!r}")
        retimed = [moves[0]]
        for k in range(1, len(moves)):
            prev, m = retimed[-1], moves[k]
            gap = float(np.max(np.abs(m.q_start - prev.q_end)))
            if gap > _Q_TOL:
                raise ValueError(
                    f"MoveSequence: moves[{k}].q_start = {_fmt(m.q_start)} does not continue "
                    f"moves[{k - 1}].q_end = {_fmt(prev.q_end)} (gap {gap:.3g} rad)"
                )
            t_next = prev.t_end + self._dwell
            if m.time_grid is not None and not _on_the_grid(t_next, m.time_grid):
                raise ValueError(
                    f"MoveSequence: moves[{k}] has time_grid = {m.time_grid!r} s but would "
                    f"start at t = {t_next!r} s (moves[{k - 1}] ends at {prev.t_end!r} s, "
                    f"dwell = {self._dwell!r} s), not a multiple of it: its switch times "
                    "would leave the grid; make dwell (and so each move's end) a multiple "
                    "of the grid, or pass time_grid=None")
            retimed.append(dataclasses.replace(m, q_start=prev.q_end, t_start=t_next))
        self._moves = tuple(retimed)

    @classmethod
    def through(
        cls,
        waypoints: Any,
        v_max: float | np.ndarray,
        a_max: float | np.ndarray,
        *,
        j_max: float | np.ndarray | None = None,
        dwell: float = 0.0,
        t_start: float = 0.0,
        time_grid: float | None = None,
    ) -> MoveSequence:
        """Rest-to-rest moves through ``waypoints`` (shape (M, 3), M >= 2) [rad].

        ``time_grid`` [s] (the servo period) goes to every move (:class:`PointToPoint`):
        each segment boundary of each move on a multiple of it. ``t_start`` and ``dwell``
        must then be multiples of it too (to 1e-9 of the grid), so that every boundary of
        the whole sequence is on the grid; otherwise a ValueError names the one that is
        not."""
        try:
            wp = np.array(waypoints, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(
                f"MoveSequence.through: waypoints must be numeric, got {waypoints!r}"
            ) from exc
        if wp.ndim != 2 or wp.shape[1] != _N or wp.shape[0] < 2:
            raise ValueError(
                f"MoveSequence.through: waypoints must have shape (M, 3) with M >= 2, "
                f"got shape {wp.shape}"
            )
        if time_grid is not None:
            grid = _positive_scalar("MoveSequence.through", "time_grid", time_grid)
            for name, value in (("t_start", t_start), ("dwell", dwell)):
                x = _finite_scalar("MoveSequence.through", name, value)
                if abs(x / grid - round(x / grid)) > 1e-9:
                    raise ValueError(
                        f"MoveSequence.through: {name} = {value!r} s is not a multiple of "
                        f"time_grid = {time_grid!r} s, so the moves' boundaries would leave "
                        "the grid")
        moves = [
            PointToPoint(wp[k], wp[k + 1], v_max, a_max, j_max=j_max, t_start=t_start,
                         time_grid=time_grid)
            for k in range(wp.shape[0] - 1)
        ]
        return cls(moves, dwell=dwell)

    @property
    def moves(self) -> tuple[PointToPoint, ...]:
        """The retimed moves."""
        return self._moves

    @property
    def dwell(self) -> float:
        """Dwell time [s] between moves."""
        return self._dwell

    @property
    def q_start(self) -> np.ndarray:
        return self._moves[0].q_start

    @property
    def q_end(self) -> np.ndarray:
        return self._moves[-1].q_end

    @property
    def t_start(self) -> float:
        return self._moves[0].t_start

    @property
    def t_end(self) -> float:
        return self._moves[-1].t_end

    @property
    def duration(self) -> float:
        """Sum of the move durations plus ``(n - 1) * dwell`` [s]."""
        return self.t_end - self.t_start

    def commanded_velocity_zero_time(self) -> np.ndarray:
        """End times [s] of the moves that actually move (settling-time start, sec. 6.3)."""
        return np.array([m.t_end for m in self._moves if m.duration > 0.0])

    def evaluate(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, qd, qdd)`` at time(s) ``t``; shapes as :meth:`PointToPoint.evaluate`.

        During a dwell the previous move's end is held with zero velocity and acceleration.
        """
        tt, scalar = _times("MoveSequence", t)
        q, qd, qdd = self._moves[0].evaluate(tt)
        for m in self._moves[1:]:
            mask = tt >= m.t_start
            if np.any(mask):
                q[mask], qd[mask], qdd[mask] = m.evaluate(tt[mask])
        return _shape_output(q, qd, qdd, scalar)

    def to_piecewise_polynomial(self, *, hold: float = DEFAULT_HOLD) -> PiecewisePolynomial:
        """Exact polynomial q (3 x 1) of the whole sequence, dwell and final hold included."""
        hold = _positive_scalar("MoveSequence.to_piecewise_polynomial", "hold", hold)
        segments: list[tuple[float, float, np.ndarray]] = []
        for k, m in enumerate(self._moves):
            segments.extend(m._segments())
            if k + 1 < len(self._moves) and self._dwell > _MIN_SEGMENT:
                coeffs = m.q_end.reshape(_N, 1).copy()
                segments.append((m.t_end, m.t_end + self._dwell, coeffs))
        return _pp_from_segments(segments, self.t_start, self.q_start, self.t_end, self.q_end,
                                 hold, "MoveSequence.to_piecewise_polynomial")

    def reference_trajectory(
        self, sample_period: float = SERVO_PERIOD
    ) -> tuple[PiecewisePolynomial, int]:
        """``(q trajectory, 2)`` as :meth:`PointToPoint.reference_trajectory`."""
        _positive_scalar("MoveSequence.reference_trajectory", "sample_period", sample_period)
        return self.to_piecewise_polynomial(), 2

