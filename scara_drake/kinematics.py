"""Forward and closed-form inverse kinematics of the SCARA (report section 2.5).

Eq. 2.9: x1 = R1 cos t1, x2 = x1 - R2 cos(t1 + t2), x3 = x2 + R3 cos(t1 + t2 + t3) (same with
sin for y); the end-effector orientation is theta_end = t1 + t2 + t3. Eq. 2.10 inverts this in
closed form with two elbow branches. Each revolute joint reaches +/-320 deg, so most angles
have two representatives; :func:`inverse` picks the one nearest ``near``.

Straight-line Cartesian paths of the two motion types of section 2.1: GL (General Linear:
end-effector orientation held constant) and RT (Radial Theta: end effector pointing radially
out of the shoulder axis).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from .parameters import ScaraParameters

__all__ = [
    "UnreachableError",
    "forward",
    "jacobian",
    "inverse",
    "cartesian_path",
]

_TWO_PI = 2.0 * math.pi


class UnreachableError(ValueError):
    """A Cartesian target outside the workspace or beyond the joint limits."""


def _params(params: ScaraParameters | None) -> ScaraParameters:
    if params is None:
        return ScaraParameters.nominal()
    if not isinstance(params, ScaraParameters):
        raise ValueError(f"params must be a ScaraParameters, got {type(params).__name__}")
    return params


def _joint_angles(q) -> np.ndarray:
    try:
        arr = np.asarray(q, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"q must be joint angles [rad], got {q!r}") from None
    if arr.ndim == 0 or arr.shape[-1] != 3:
        raise ValueError(f"q must have shape (..., 3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"q must be finite, got {arr.tolist()}")
    return arr


def forward(q, params: ScaraParameters | None = None):
    """End-effector pose (x, y, theta_end) of eq. 2.9 for q = [shoulder, elbow, wrist].

    ``q`` of shape (3,) gives three floats, (N, 3) three (N,) arrays.
    """
    p = _params(params)
    q = _joint_angles(q)
    t1 = q[..., 0]
    t12 = t1 + q[..., 1]
    t123 = t12 + q[..., 2]
    x = p.R1 * np.cos(t1) - p.R2 * np.cos(t12) + p.R3 * np.cos(t123)
    y = p.R1 * np.sin(t1) - p.R2 * np.sin(t12) + p.R3 * np.sin(t123)
    if q.ndim == 1:
        return float(x), float(y), float(t123)
    return x, y, t123


def jacobian(q, params: ScaraParameters | None = None) -> np.ndarray:
    """d(x, y, theta_end)/dq of eq. 2.9, shape (..., 3, 3)."""
    p = _params(params)
    q = _joint_angles(q)
    t1 = q[..., 0]
    t12 = t1 + q[..., 1]
    t123 = t12 + q[..., 2]
    s1, s12, s123 = np.sin(t1), np.sin(t12), np.sin(t123)
    c1, c12, c123 = np.cos(t1), np.cos(t12), np.cos(t123)
    one = np.ones_like(t1)
    dx = [-p.R1 * s1 + p.R2 * s12 - p.R3 * s123, p.R2 * s12 - p.R3 * s123, -p.R3 * s123]
    dy = [p.R1 * c1 - p.R2 * c12 + p.R3 * c123, -p.R2 * c12 + p.R3 * c123, p.R3 * c123]
    dth = [one, one, one]
    return np.stack([np.stack(r, axis=-1) for r in (dx, dy, dth)], axis=-2)


def _wrap_near(angle: float, target: float, limit: float, joint: str) -> float:
    """The representative angle + 2 pi k within [-limit, limit] nearest ``target``."""
    k0 = round((target - angle) / _TWO_PI)
    candidates = [angle + _TWO_PI * k for k in (k0 - 1, k0, k0 + 1)]
    inside = [c for c in candidates if -limit - 1e-12 <= c <= limit + 1e-12]
    if not inside:
        raise UnreachableError(
            f"{joint} angle {math.degrees(angle):.3f} deg has no representative within "
            f"+/-{math.degrees(limit):.1f} deg"
        )
    return min(inside, key=lambda c: abs(c - target))


def inverse(
    x: float,
    y: float,
    theta_end: float,
    params: ScaraParameters | None = None,
    *,
    elbow: Literal[1, -1] = 1,
    near=None,
) -> np.ndarray:
    """Joint angles [shoulder, elbow, wrist] placing the end effector at (x, y, theta_end).

    Closed form of eq. 2.10. With w = (x, y) - R3 (cos theta_end, sin theta_end) the wrist
    point, w = R1 e(t1) - R2 e(t1 + t2) = R1 e(t1) + R2 e(t1 + t2'), t2' = t2 - pi, so
    cos t2' = D = (|w|^2 - R1^2 - R2^2) / (2 R1 R2).

    ``elbow`` selects the branch: +1 gives sin(t2) >= 0, -1 gives sin(t2) <= 0. Among the
    +/-``q_limit`` equivalents of each joint the one nearest ``near`` (default [0, 0, 0]) is
    returned. Raises :class:`UnreachableError` for targets outside the annulus
    |R1 - R2| <= |w| <= R1 + R2 or without a representative within the joint limits.
    """
    p = _params(params)
    for name, val in (("x", x), ("y", y), ("theta_end", theta_end)):
        try:
            fval = float(val)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a number, got {val!r}") from None
        if not math.isfinite(fval):
            raise ValueError(f"{name} must be finite, got {val!r}")
    if elbow not in (1, -1):
        raise ValueError(f"elbow must be +1 or -1, got {elbow!r}")
    ref = np.zeros(3) if near is None else np.asarray(near, dtype=float)
    if ref.shape != (3,) or not np.all(np.isfinite(ref)):
        raise ValueError(f"near must be 3 finite joint angles, got {near!r}")
    x, y, th = float(x), float(y), float(theta_end)
    wx = x - p.R3 * math.cos(th)
    wy = y - p.R3 * math.sin(th)
    r2 = wx * wx + wy * wy
    rmin, rmax = abs(p.R1 - p.R2), p.R1 + p.R2
    tol = 1e-12
    r = math.sqrt(r2)
    if r > rmax + tol or r < rmin - tol:
        # the distance beyond the limit, so that a target just outside it does not print
        # a radius equal to the limit ("radius 0.43 m, outside [0.07, 0.43] m" at 1e-9 beyond)
        side = (f"{r - rmax:.3g} m beyond the reach R1 + R2" if r > rmax
                else f"{rmin - r:.3g} m inside the inner limit |R1 - R2|")
        raise UnreachableError(
            f"target (x={x:.9g}, y={y:.9g}, theta_end={th:.9g}) puts the wrist at radius "
            f"{r:.9g} m, {side}: outside the reachable annulus [{rmin:.6g}, {rmax:.6g}] m"
        )
    d = (r2 - p.R1**2 - p.R2**2) / (2.0 * p.R1 * p.R2)
    d = min(1.0, max(-1.0, d))
    # sin(t2) = sin(t2' + pi) = -sin(t2'); elbow=+1 wants sin(t2) >= 0.
    t2p = math.atan2(-elbow * math.sqrt(max(0.0, 1.0 - d * d)), d)
    if r < 1e-12:
        # Wrist on the shoulder axis (only when R1 == R2): t1 is free; keep it at `near`.
        t1 = float(ref[0])
    else:
        t1 = math.atan2(wy, wx) - math.atan2(p.R2 * math.sin(t2p), p.R1 + p.R2 * math.cos(t2p))
    t2 = t2p + math.pi
    t1 = _wrap_near(t1, ref[0], p.q_limit, "shoulder")
    t2 = _wrap_near(t2, ref[1], p.q_limit, "elbow")
    t3 = _wrap_near(th - t1 - t2, ref[2], p.q_limit, "wrist")
    return np.array([t1, t2, t3])


def cartesian_path(
    start,
    end,
    s,
    *,
    kind: Literal["GL", "RT"] = "GL",
    theta_end: float | None = None,
    params: ScaraParameters | None = None,
    elbow: Literal[1, -1] = 1,
    near=None,
) -> np.ndarray:
    """Joint path of a straight end-effector line, sampled at path parameters ``s`` in [0, 1].

    ``start`` and ``end`` are (x, y) points [m]. ``kind="GL"`` holds the orientation at
    ``theta_end`` (default: pointing radially at the start point); ``kind="RT"`` points the
    end effector radially, theta_end = atan2(y, x), at every point. Consecutive solutions are
    unwrapped (each IK solution nearest the previous one), so the joint path is continuous.
    Returns an array (len(s), 3); raises :class:`UnreachableError` naming the first point of
    the line that cannot be reached.
    """
    p0 = np.asarray(start, dtype=float)
    p1 = np.asarray(end, dtype=float)
    if p0.shape != (2,) or p1.shape != (2,):
        raise ValueError(f"start and end must be (x, y) points, got {p0.shape} and {p1.shape}")
    s = np.atleast_1d(np.asarray(s, dtype=float))
    if s.ndim != 1 or not np.all(np.isfinite(s)) or np.any((s < 0) | (s > 1)):
        raise ValueError("s must be a 1-D array of path parameters in [0, 1]")
    if kind not in ("GL", "RT"):
        raise ValueError(f"kind must be 'GL' or 'RT', got {kind!r}")
    if kind == "GL" and theta_end is None:
        theta_end = math.atan2(p0[1], p0[0])
    prev = None if near is None else np.asarray(near, dtype=float)
    out = np.empty((s.size, 3))
    for i, si in enumerate(s):
        pt = p0 + si * (p1 - p0)
        th = theta_end if kind == "GL" else math.atan2(pt[1], pt[0])
        if kind == "RT" and prev is not None:
            # Keep theta continuous so the wrist does not jump by 2 pi between samples.
            prev_th = float(np.sum(prev))
            th = th + _TWO_PI * round((prev_th - th) / _TWO_PI)
        try:
            out[i] = inverse(pt[0], pt[1], th, params, elbow=elbow, near=prev)
        except UnreachableError as err:
            raise UnreachableError(
                f"{kind} line from {p0.tolist()} to {p1.tolist()} leaves the workspace at "
                f"s={si:.4g} (x={pt[0]:.6g}, y={pt[1]:.6g}): {err}"
            ) from err
        prev = out[i]
    return out
