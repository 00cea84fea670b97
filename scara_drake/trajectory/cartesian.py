"""Straight end-effector lines with a GL or RT orientation (section 2.1), mapped to the
joints by inverse kinematics (eqs. 2.10-2.12).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from .. import kinematics as _kin
from ..parameters import ScaraParameters
from ._common import (
    _N,
    _Q_TOL,
    DEFAULT_HOLD,
    MAX_DURATION_S,
    Q_LIMIT_RAD,
    SERVO_PERIOD,
    _finite_scalar,
    _fmt,
    _joint_vector,
    _positive_scalar,
    _shape_output,
    _times,
    _vector,
)
from .profiles import _check_breaks, _make_profile, _Profile


# --------------------------------------------------------------------------------------
# Cartesian straight lines (GL / RT motions, section 2.1)
# --------------------------------------------------------------------------------------
def _resolve_params(params: Any) -> Any:
    """``params`` or, for ``None``, the nominal parameters the kinematics module defaults to."""
    if params is not None:
        for name in ("R1", "R2", "R3"):
            if not hasattr(params, name):
                raise ValueError(f"CartesianMove: params must have R1, R2, R3, got {params!r}")
        return params
    return ScaraParameters.nominal()


def _joint_limit(params: Any) -> float:
    """The parameter set's joint range q_limit [rad] (its stoppers, where the closed loop
    stops), the report's +/-320 deg for a set without one."""
    return float(getattr(params, "q_limit", Q_LIMIT_RAD))


def _jacobian_terms(
    q: np.ndarray, qd: np.ndarray | None, lengths: tuple[float, float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Analytic Jacobian d(x, y, theta_end)/dq of eq. 2.9 and the bias ``Jdot qd``.

    q, qd of shape (N, 3); returns J (N, 3, 3) and Jdot qd (N, 3) (zeros if qd is None).
    """
    r1, r2, r3 = lengths
    t1 = q[:, 0]
    t12 = t1 + q[:, 1]
    t123 = t12 + q[:, 2]
    s1, c1, s12, c12, s123, c123 = (
        np.sin(t1),
        np.cos(t1),
        np.sin(t12),
        np.cos(t12),
        np.sin(t123),
        np.cos(t123),
    )
    n = q.shape[0]
    jac = np.zeros((n, 3, 3))
    jac[:, 0, 0] = -r1 * s1 + r2 * s12 - r3 * s123
    jac[:, 0, 1] = r2 * s12 - r3 * s123
    jac[:, 0, 2] = -r3 * s123
    jac[:, 1, 0] = r1 * c1 - r2 * c12 + r3 * c123
    jac[:, 1, 1] = -r2 * c12 + r3 * c123
    jac[:, 1, 2] = r3 * c123
    jac[:, 2, :] = 1.0
    bias = np.zeros((n, 3))
    if qd is not None:
        w1 = qd[:, 0]
        w12 = w1 + qd[:, 1]
        w123 = w12 + qd[:, 2]
        bias[:, 0] = -r1 * c1 * w1**2 + r2 * c12 * w12**2 - r3 * c123 * w123**2
        bias[:, 1] = -r1 * s1 * w1**2 + r2 * s12 * w12**2 - r3 * s123 * w123**2
    return jac, bias


def _wrap(angle: np.ndarray | float) -> np.ndarray:
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


class CartesianMove:
    """Straight end-effector line with a GL or RT orientation (report section 2.1).

    The end-effector point moves from ``p_start`` to ``p_end`` along the straight line with
    a rest-to-rest trapezoidal (or, with ``j_max``, S-curve) profile on the path length.
    ``kind="GL"`` (general linear) keeps the end-effector orientation ``theta_end``
    constant; ``kind="RT"`` (radial theta) points it radially, ``theta_end = atan2(y, x)``
    of the end-effector point. Joints follow by inverse kinematics
    (:func:`scara_drake.kinematics.inverse`, each solution ``near`` the previous one, so the
    joints unwrap continuously), ``qd = J^-1 pdot`` and
    ``qdd = J^-1 (pddot - Jdot qd)`` with the analytic Jacobian of eq. 2.9.

    Parameters
    ----------
    p_start, p_end : array_like, shape (2,)
        End-effector points (x, y) [m].
    v_max, a_max : float
        Path speed [m/s] and acceleration [m/s^2] limits, > 0.
    kind : {"GL", "RT"}
    theta_end : float, optional
        GL orientation [rad]. Default: ``forward(q_near)``'s orientation if ``q_near`` is
        given, else the radial direction of ``p_start``. Not allowed for RT.
    q_near : array_like, shape (3,), optional
        Configuration that selects the start solution among the +/-``q_limit``
        equivalents (``params``' joint range, +/-320 deg nominal; beyond it a ValueError)
        (and the elbow branch when ``elbow`` is None).
    elbow : {1, -1}, optional
        Elbow branch passed to ``kinematics.inverse`` (default 1, or the branch whose
        start solution is closest to ``q_near``).
    j_max : float, optional
        Path jerk limit [m/s^3].
    t_start : float
        Start time [s], within +/-:data:`MAX_DURATION_S` (600 s) as for
        :class:`~.profiles.PointToPoint`.
    params : ScaraParameters, optional
        Parameter set (``R1, R2, R3`` [m], ``q_limit``, the joint range of every check
        here) passed to the kinematics module and used for the Jacobian; default
        ``ScaraParameters.nominal()``, the kinematics module's own default.
    singularity_tol : float
        Smallest allowed ``|sin q2|`` along the path (det J = -R1 R2 sin q2).
    check_period : float
        Time step [s] of the construction-time check of reachability, joint range and
        singularity along the path (also the unwrapping grid).

    Raises
    ------
    UnreachableError
        (a ValueError) if the line leaves the workspace or a joint would pass +/-q_limit
        (``params``' joint range, +/-320 deg nominal);
        the message names the time and the point.
    ValueError
        On invalid arguments, or if the line passes too close to a singular configuration.
    """

    def __init__(
        self,
        p_start: Any,
        p_end: Any,
        v_max: float,
        a_max: float,
        *,
        kind: str = "GL",
        theta_end: float | None = None,
        q_near: Any = None,
        elbow: int | None = None,
        j_max: float | None = None,
        t_start: float = 0.0,
        params: Any = None,
        singularity_tol: float = 1e-3,
        check_period: float = SERVO_PERIOD,
    ) -> None:
        owner = "CartesianMove"
        kin = _kin
        self._kin = kin
        self._p0 = _vector(owner, "p_start", p_start, size=2)
        self._p1 = _vector(owner, "p_end", p_end, size=2)
        self._v_max = _positive_scalar(owner, "v_max", v_max)
        self._a_max = _positive_scalar(owner, "a_max", a_max)
        self._j_max = None if j_max is None else _positive_scalar(owner, "j_max", j_max)
        self._t_start = _finite_scalar(owner, "t_start", t_start)
        if abs(self._t_start) > MAX_DURATION_S:     # as PointToPoint: beyond, the line's
            # duration is lost in the start's round-off (t_start = 1e20: t_end == t_start)
            raise ValueError(f"{owner}: t_start must be within +/-{MAX_DURATION_S:g} s "
                             f"(MAX_DURATION_S, the longest motion), got {self._t_start!r}")
        self._sing_tol = _positive_scalar(owner, "singularity_tol", singularity_tol)
        check_period = _positive_scalar(owner, "check_period", check_period)
        if kind not in ("GL", "RT"):
            raise ValueError(f"{owner}: kind must be 'GL' or 'RT', got {kind!r}")
        self._kind = kind
        if elbow is not None and elbow not in (1, -1):
            raise ValueError(f"{owner}: elbow must be 1 or -1, got {elbow!r}")
        params = _resolve_params(params)
        self._params = params
        self._q_limit = _joint_limit(params)
        q_near_arr = None if q_near is None else _joint_vector(owner, "q_near", q_near,
                                                               self._q_limit)
        self._lengths = (float(params.R1), float(params.R2), float(params.R3))

        self._theta0 = self._start_orientation(kind, theta_end, q_near_arr)
        self._profile = self._line_profile()
        self._elbow = self._choose_elbow(elbow, q_near_arr)
        self._grid_q = self._check_line(check_period, q_near_arr)
        self._q_start = self._grid_q[0].copy()
        self._q_end = self._grid_q[-1].copy()
        self._q_start.setflags(write=False)
        self._q_end.setflags(write=False)

    def _start_orientation(self, kind: str, theta_end: Any, q_near: np.ndarray | None) -> float:
        """theta_end [rad] at the start: RT radial, else ``theta_end``, that of ``q_near`` or
        the radial direction (section 2.1)."""
        owner = "CartesianMove"
        kin = self._kin
        params = self._params
        if kind == "RT":
            if theta_end is not None:
                raise ValueError(
                    f"{owner}: theta_end must not be given for kind='RT', got {theta_end!r}"
                )
            if math.hypot(*self._p0) < 1e-9 or math.hypot(*self._p1) < 1e-9:
                raise ValueError(
                    f"{owner}: RT orientation atan2(y, x) is undefined at the origin "
                    f"(p_start={_fmt(self._p0)}, p_end={_fmt(self._p1)})"
                )
            return math.atan2(self._p0[1], self._p0[0])
        elif theta_end is not None:
            return _finite_scalar(owner, "theta_end", theta_end)
        elif q_near is not None:
            return float(np.asarray(kin.forward(q_near, params)[2]))
        else:
            return math.atan2(self._p0[1], self._p0[0])

    def _line_profile(self) -> _Profile:
        """Length and direction of the line and its profile s(t) over the length."""
        diff = self._p1 - self._p0
        self._length = float(np.hypot(*diff))
        self._dir = diff / self._length if self._length > 0.0 else np.zeros(2)
        if self._length > 0.0:
            L = self._length
            return _make_profile(
                self._v_max / L, self._a_max / L, None if self._j_max is None else self._j_max / L,
                owner="CartesianMove")
        else:
            return _make_profile(math.inf, math.inf, None)

    def _choose_elbow(self, elbow: int | None, q_near: np.ndarray | None) -> int:
        """The elbow branch: given, else the one nearest ``q_near`` at the start (else 1)."""
        kin = self._kin
        params = self._params
        x0, y0, th0 = self._pose(np.array([0.0]))
        if elbow is None:
            elbow = 1
            if q_near is not None:
                best = math.inf
                for e in (1, -1):
                    try:
                        qe = np.asarray(
                            kin.inverse(x0[0], y0[0], th0[0], params, elbow=e, near=q_near)
                        )
                    except ValueError:
                        continue
                    dist = float(np.max(np.abs(qe - q_near)))
                    if dist < best:
                        best, elbow = dist, e
        return elbow

    def _check_line(self, check_period: float, q_near: np.ndarray | None) -> np.ndarray:
        """Joint angles on the construction-time grid (n + 1, 3), checking reachability,
        the joint range and singularity; the unwrapping guide of :meth:`evaluate`."""
        owner = "CartesianMove"
        kin = self._kin
        n = max(int(math.ceil(self.duration / check_period)), 1)
        self._grid_t = self._t_start + np.linspace(0.0, self.duration, n + 1)
        x, y, th = self._pose(self._grid_t - self._t_start)
        # workspace first (eq. 2.10: the wrist point must lie in |R1 - R2| <= |w| <= R1 + R2),
        # so that a line leaving it is reported as unreachable, not as singular at the border
        r1, r2, r3 = self._lengths
        rw = np.hypot(x - r3 * np.cos(th), y - r3 * np.sin(th))
        out = (rw > r1 + r2 + 1e-12) | (rw < abs(r1 - r2) - 1e-12)
        if np.any(out):
            k = int(np.argmax(out))
            raise kin.UnreachableError(
                f"{owner}: the line leaves the workspace at t={self._grid_t[k]:.6g} s, point "
                f"({x[k]:.6g}, {y[k]:.6g}) m, theta_end {th[k]:.6g} rad (wrist radius "
                f"{rw[k]:.6g} m outside [{abs(r1 - r2):.6g}, {r1 + r2:.6g}] m)"
            )
        grid_q = np.zeros((n + 1, _N))
        near = q_near
        for k in range(n + 1):
            qk = self._solve(self._grid_t[k], x[k], y[k], th[k], near)
            if abs(math.sin(qk[1])) < self._sing_tol:
                raise ValueError(
                    f"{owner}: the line passes too close to a singular configuration "
                    f"(|sin q2| = {abs(math.sin(qk[1])):.3g} < {self._sing_tol:g}) at "
                    f"t={self._grid_t[k]:.6g} s, point ({x[k]:.6g}, {y[k]:.6g}) m"
                )
            if near is not None and k > 0 and np.max(np.abs(qk - near)) > np.pi / 2:
                raise kin.UnreachableError(
                    f"{owner}: at t={self._grid_t[k]:.6g} s, point ({x[k]:.6g}, {y[k]:.6g}) m, "
                    f"the joints would jump from {_fmt(near)} to {_fmt(qk)} rad: a joint "
                    f"would pass the +/-{math.degrees(self._q_limit):.6g} deg range"
                )
            grid_q[k] = qk
            near = qk
        return grid_q

    @classmethod
    def from_joints(
        cls,
        q_start: Any,
        p_end: Any,
        v_max: float,
        a_max: float,
        *,
        kind: str = "GL",
        params: Any = None,
        **kwargs: Any,
    ) -> CartesianMove:
        """Line from the end-effector pose of ``q_start`` (GL: its orientation is held).

        For ``kind="RT"`` the start configuration must already point radially.
        """
        params = _resolve_params(params)
        q0 = _joint_vector("CartesianMove.from_joints", "q_start", q_start,
                           _joint_limit(params))
        x, y, th = (float(np.asarray(v)) for v in _kin.forward(q0, params))
        if kind == "RT":
            err = abs(float(_wrap(th - math.atan2(y, x))))
            if err > 1e-9:
                raise ValueError(
                    f"CartesianMove.from_joints: q_start = {_fmt(q0)} does not point radially "
                    f"(theta_end - atan2(y, x) = {err:.3g} rad), as kind='RT' needs"
                )
            return cls((x, y), p_end, v_max, a_max, kind=kind, q_near=q0, params=params, **kwargs)
        return cls(
            (x, y), p_end, v_max, a_max, kind=kind, theta_end=th, q_near=q0, params=params, **kwargs
        )

    # ---- helpers ------------------------------------------------------------------------
    def _solve(self, t: float, x: float, y: float, th: float, near: np.ndarray | None):
        kin = self._kin
        try:
            q = np.asarray(
                kin.inverse(x, y, th, self._params, elbow=self._elbow, near=near), dtype=float
            )
        except kin.UnreachableError as exc:
            raise kin.UnreachableError(
                f"CartesianMove: point ({x:.6g}, {y:.6g}) m, theta_end {th:.6g} rad at "
                f"t={t:.6g} s is unreachable: {exc}"
            ) from exc
        if np.any(np.abs(q) > self._q_limit + _Q_TOL):
            raise kin.UnreachableError(
                f"CartesianMove: at t={t:.6g} s, point ({x:.6g}, {y:.6g}) m, joint angles "
                f"{_fmt(np.rad2deg(q))} deg pass the +/-{math.degrees(self._q_limit):.6g} "
                "deg range"
            )
        return q

    def _path(self, tau: np.ndarray):
        s, sd, sdd = self._profile.evaluate(tau)
        L = self._length
        p = self._p0 + (L * s)[:, None] * self._dir
        pd = (L * sd)[:, None] * self._dir
        pdd = (L * sdd)[:, None] * self._dir
        return p, pd, pdd

    def _pose(self, tau: np.ndarray):
        p, _, _ = self._path(tau)
        if self._kind == "GL":
            th = np.full(len(tau), self._theta0)
        else:
            th = self._theta0 + _wrap(np.arctan2(p[:, 1], p[:, 0]) - self._theta0)
        return p[:, 0], p[:, 1], th

    # ---- protocol -----------------------------------------------------------------------
    @property
    def kind(self) -> str:
        return self._kind

    @property
    def duration(self) -> float:
        """Duration of the move [s]."""
        return self._profile.duration

    @property
    def t_start(self) -> float:
        return self._t_start

    @property
    def t_end(self) -> float:
        return self._t_start + self.duration

    @property
    def q_start(self) -> np.ndarray:
        """Joint configuration [rad] at the start of the line."""
        return self._q_start

    @property
    def q_end(self) -> np.ndarray:
        """Joint configuration [rad] at the end of the line."""
        return self._q_end

    @property
    def length(self) -> float:
        """Path length [m]."""
        return self._length

    @property
    def theta_start(self) -> float:
        """End-effector orientation [rad] at the start."""
        return self._theta0

    def commanded_velocity_zero_time(self) -> np.ndarray:
        """Time [s] at which the commanded velocity becomes zero (settling, section 6.3)."""
        return np.array([self.t_end]) if self.duration > 0.0 else np.zeros(0)

    def cartesian(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Task-space reference ``(x, y, theta_end)`` and its first two derivatives.

        Returns three arrays of shape (3,) for scalar ``t`` or (N, 3).
        """
        tt, scalar = _times("CartesianMove", t)
        tau = tt - self._t_start
        p, pd, pdd = self._path(tau)
        x, y, th = self._pose(tau)
        pose = np.stack([x, y, th], axis=1)
        vel = np.zeros_like(pose)
        acc = np.zeros_like(pose)
        vel[:, :2] = pd
        acc[:, :2] = pdd
        if self._kind == "RT":
            r2 = x**2 + y**2
            cross = x * pd[:, 1] - y * pd[:, 0]
            dot = x * pd[:, 0] + y * pd[:, 1]
            vel[:, 2] = cross / r2
            acc[:, 2] = (x * pdd[:, 1] - y * pdd[:, 0]) / r2 - 2.0 * dot * cross / r2**2
        return _shape_output(pose, vel, acc, scalar)

    def evaluate(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact ``(q, qd, qdd)`` at time(s) ``t`` (shapes as :meth:`PointToPoint.evaluate`).

        ``q`` by inverse kinematics near the construction grid, ``qd = J^-1 pdot``,
        ``qdd = J^-1 (pddot - Jdot qd)``.
        """
        tt, scalar = _times("CartesianMove", t)
        pose, vel, acc = self.cartesian(tt)
        tc = np.clip(tt, self._grid_t[0], self._grid_t[-1])
        guide = np.stack(
            [np.interp(tc, self._grid_t, self._grid_q[:, i]) for i in range(_N)], axis=1
        )
        q = np.array(
            [
                self._solve(tt[k], pose[k, 0], pose[k, 1], pose[k, 2], guide[k])
                for k in range(len(tt))
            ]
        ).reshape(len(tt), _N)
        jac, _ = _jacobian_terms(q, None, self._lengths)
        qd = np.linalg.solve(jac, vel[..., None])[..., 0]
        _, bias = _jacobian_terms(q, qd, self._lengths)
        qdd = np.linalg.solve(jac, (acc - bias)[..., None])[..., 0]
        return _shape_output(q, qd, qdd, scalar)

    def sample_times(self, sample_period: float = SERVO_PERIOD) -> np.ndarray:
        """Servo instants ``k * sample_period`` within the move, plus its start and end."""
        dt = _positive_scalar("CartesianMove", "sample_period", sample_period)
        t0, t1 = self._t_start, self.t_end
        if t1 <= t0:
            return np.array([t0])
        grid = np.arange(math.floor(t0 / dt), math.ceil(t1 / dt) + 1) * dt
        grid = grid[(grid > t0 + 1e-9) & (grid < t1 - 1e-9)]
        return np.concatenate([[t0], grid, [t1]])

    def to_piecewise_polynomial(
        self, sample_period: float = SERVO_PERIOD, *, hold: float = DEFAULT_HOLD
    ) -> PiecewisePolynomial:
        """First-order hold of the stacked 9-vector ``[q; qd; qdd]`` at the servo instants.

        Exact at the sample instants (section 5.2: 1 kHz servo), held constant at
        ``[q_end; 0; 0]`` for ``hold`` seconds after the end (and at the start values on
        ``[0, t_start]`` when ``t_start > 0``).
        """
        hold = _positive_scalar("CartesianMove.to_piecewise_polynomial", "hold", hold)
        times = self.sample_times(sample_period)
        q, qd, qdd = self.evaluate(times)
        samples = np.hstack([q, qd, qdd]).T  # (9, N)
        breaks = list(times)
        cols = [samples]
        if self._t_start > 0.0:
            # at rest before the start: [q_start; 0; 0] at t = 0 and one servo period before
            rest = np.concatenate([self._q_start, np.zeros(2 * _N)])[:, None]
            t_pre = [0.0]
            if self._t_start - float(sample_period) > 1e-12:
                t_pre.append(self._t_start - float(sample_period))
            breaks = [*t_pre, *breaks]
            cols = [np.repeat(rest, len(t_pre), axis=1), *cols]
        breaks.append(float(times[-1]) + hold)
        cols.append(samples[:, -1:])
        _check_breaks("CartesianMove.to_piecewise_polynomial", breaks)
        return PiecewisePolynomial.FirstOrderHold(breaks, np.hstack(cols))

    def reference_trajectory(
        self, sample_period: float = SERVO_PERIOD
    ) -> tuple[PiecewisePolynomial, int]:
        """``(stacked [q; qd; qdd] first-order hold, 0)``."""
        return self.to_piecewise_polynomial(sample_period), 0

