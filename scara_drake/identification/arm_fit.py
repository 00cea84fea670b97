"""Base-parameter identification for any arm from a file (issue 23; eq. 2.5 generalised).

:func:`estimate_arm_base_parameters` is :func:`~scara_drake.identification.
estimate_base_parameters` with ``arm=``: the same zero-phase Butterworth filtering of q and
tau and central differences (:func:`~scara_drake.identification.least_squares.
filtered_derivatives`), then least squares on the arm's numerical base-parameter regressor
(:meth:`scara_drake.arm.Arm.base_parameters`, Gautier-Khalil), with the column-scaled
condition number and OLS standard errors (residual variance per joint, inflated for the
correlation the low-pass leaves, as for the SCARA).

:func:`arm_excitation_trajectory` is the excitation generator for n joints: a periodic
Fourier series per joint (Swevers et al. 1997) starting and ending at rest, the best of
``candidates`` seeded random designs by the condition number of the base regressor, scaled
into the position, velocity and acceleration limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..arm import Arm, BaseParameters
from ..systems.arm_blocks import sampled_reference_source
from ._filters import (
    MIN_SAMPLES,
    _correlation_factor,
    _lowpass,
    default_trim_s,
    filtered_derivatives,
)

#: Margin of the scaling into the limits (peaks between the grid's points).
_SAFETY = 0.99

__all__ = ["ArmBaseParameterEstimate", "ArmExcitation", "arm_excitation_trajectory",
           "estimate_arm_base_parameters"]


@dataclass(frozen=True, eq=False)
class ArmBaseParameterEstimate:
    """The estimate: ``bps`` (p,) in ``names`` = ``arm.base_parameters().names`` order,
    ``std`` their standard errors, ``covariance`` (p, p), ``condition_number`` of the
    column-scaled regressor, ``residual_rms`` (n,) per joint, ``n_samples`` rows used."""

    names: tuple[str, ...]
    bps: np.ndarray
    std: np.ndarray
    covariance: np.ndarray
    condition_number: float
    residual_rms: np.ndarray
    n_samples: int
    cutoff_hz: float
    base: BaseParameters = field(repr=False)

    def predict(self, q: Any, v: Any, vdot: Any) -> np.ndarray:
        """Rigid-body torques (N, n) of the estimate at the states (without the file's
        joint damping, which the fit subtracts)."""
        return self.base.regressor(q, v, vdot) @ self.bps

    def relative_error(self, truth: Any = None) -> np.ndarray:
        """(bps - truth) / truth, truth default the arm's own values."""
        t = self.base.values if truth is None else np.asarray(truth, dtype=float)
        return (self.bps - t) / t

    def as_dict(self) -> dict[str, Any]:
        return {"bps": dict(zip(self.names, self.bps.tolist(), strict=True)),
                "std": dict(zip(self.names, self.std.tolist(), strict=True)),
                "condition_number": self.condition_number,
                "residual_rms_Nm": dict(zip(self.base.arm.joint_names,
                                            self.residual_rms.tolist(), strict=True)),
                "n_samples": self.n_samples, "cutoff_hz": self.cutoff_hz}


def _whole(value: Any) -> bool:
    """``value`` is an integer number (an int, or a float without a fraction; not a bool,
    text, None or NaN): the integer options' check, which int() of None or text turned
    into a TypeError or int()'s own message."""
    if isinstance(value, bool | str):
        return False
    try:
        return int(value) == value
    except (TypeError, ValueError, OverflowError):
        return False


def _series(name: str, x: Any, n_rows: int, n: int, joints: tuple[str, ...]) -> np.ndarray:
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numeric, got {type(x).__name__}") from None
    if arr.shape != (n_rows, n):
        raise ValueError(f"{name} must have shape [time, joint] = ({n_rows}, {n}), got "
                         f"{arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        k, j = np.argwhere(bad)[0]
        raise ValueError(f"{name} has a non-finite value at sample {k}, joint {joints[j]}")
    return arr


def _times(t: Any) -> tuple[np.ndarray, float]:
    tt = np.asarray(t, dtype=float)
    if tt.ndim != 1 or tt.size < 2 or not np.all(np.isfinite(tt)):
        raise ValueError(f"t must be a 1-D array of finite sample times, got shape {tt.shape}")
    dt = np.diff(tt)
    T = float(np.mean(dt))
    if not T > 0 or np.max(np.abs(dt - T)) > 1e-6 * T:
        raise ValueError("t must be uniformly spaced and increasing")
    return tt, T


def _covariance(Y: np.ndarray, r: np.ndarray, A: np.ndarray, lags: int) -> np.ndarray:
    """OLS covariance with each joint's residual variance (sandwich form)."""
    H = np.linalg.inv(A.T @ A)
    p = A.shape[1]
    meat = np.zeros((p, p))
    for j in range(Y.shape[1]):
        Yj = Y[:, j, :]
        meat += float(np.mean(r[:, j] ** 2)) * _correlation_factor(r[:, j], lags) * (Yj.T @ Yj)
    rows = A.shape[0]
    return H @ meat @ H * (rows / max(rows - p, 1))


def estimate_arm_base_parameters(t: Any, q: Any, tau: Any, *, arm: Arm,
                                 cutoff_hz: float = 20.0, filter_order: int = 4,
                                 trim_s: float | None = None, tau_shift_s: float = 0.0,
                                 max_condition: float = 1e4, max_samples: int = 2000
                                 ) -> ArmBaseParameterEstimate:
    """Least-squares base parameters of ``arm`` from a run (t (N,), q (N, n), tau (N, n)).

    ``tau`` is the drives' torque (eq. 2.5: the closed loop's command): the rigid-body
    torque plus the file's joint damping ``b qd`` (:attr:`Arm.joint_damping`, which the
    plant applies and the decoupler adds), which is known and subtracted before the fit
    (until 2026-12-24 it was not: from noise-free data of the two-link arm with 0.8 and
    0.3 N m s/rad, five of its six base parameters came out wrong, by up to 124 %);
    :meth:`ArmBaseParameterEstimate.predict` gives the rigid-body part.

    ``max_samples``: the filtered rows are thinned evenly to at most this many (the
    regressor costs one Drake inverse dynamics per row and standard parameter). A
    condition number above ``max_condition`` raises ValueError (the data do not determine
    the parameters: excite every joint, e.g. :func:`arm_excitation_trajectory`).
    """
    import scipy.signal
    if not isinstance(arm, Arm):
        raise ValueError(f"arm must be an Arm, got {type(arm).__name__}")
    tt, T = _times(t)
    n, names = arm.num_joints, arm.joint_names
    qm = _series("q", q, tt.size, n, names)
    taum = _series("tau", tau, tt.size, n, names)
    fc, shift = float(cutoff_hz), float(tau_shift_s)
    if not (math.isfinite(fc) and fc > 0.0):        # as the SCARA's estimate checks them
        raise ValueError(f"cutoff_hz must be positive and finite [Hz], got {cutoff_hz!r}")
    if not _whole(filter_order) or not 1 <= filter_order <= 8:
        raise ValueError(f"filter_order must be an integer 1-8, got {filter_order!r}")
    trim = default_trim_s(fc, int(filter_order)) + abs(shift) if trim_s is None \
        else float(trim_s)
    if not (math.isfinite(trim) and trim >= 0 and math.isfinite(shift)):
        raise ValueError(f"trim_s and tau_shift_s must be finite (trim >= 0), got {trim_s!r}, "
                         f"{tau_shift_s!r}")
    if not _whole(max_samples) or max_samples < MIN_SAMPLES:
        raise ValueError(f"max_samples must be an integer >= {MIN_SAMPLES}, got {max_samples!r}")
    sos = _lowpass(T, fc, int(filter_order))
    keep = np.flatnonzero((tt >= tt[0] + trim - 1e-12) & (tt <= tt[-1] - trim + 1e-12))
    if keep.size < MIN_SAMPLES:
        raise ValueError(f"too few samples: {tt.size} given, {keep.size} left after trimming "
                         f"{trim:.3g} s at each end; at least {MIN_SAMPLES} are needed")
    keep = keep[np.unique(np.linspace(0, keep.size - 1, min(keep.size, int(max_samples)))
                          .round().astype(int))]
    qf, qd, qdd = filtered_derivatives(qm, T, fc, int(filter_order))
    tauf = scipy.signal.sosfiltfilt(sos, taum, axis=0)
    if shift != 0.0:
        tauf = np.stack([np.interp(tt, tt + shift, tauf[:, j]) for j in range(n)], axis=1)
    base = arm.base_parameters()
    Y = base.regressor(qf[keep], qd[keep], qdd[keep])                 # (N, n, p)
    # the drives' torque holds the file's joint damping b qd too (the plant applies -b qd,
    # the loop's decoupler adds b qd): a known constant of the arm, not a base parameter
    y = tauf[keep] - arm.joint_damping * qd[keep]
    A = Y.reshape(-1, base.count)
    norms = np.linalg.norm(A, axis=0)
    scale = np.where(norms > 0.0, norms, 1.0)
    s = np.linalg.svd(A / scale, compute_uv=False)
    cond = math.inf if s[-1] <= s[0] * 1e-15 or np.any(norms == 0.0) else float(s[0] / s[-1])
    if not cond <= float(max_condition):
        raise ValueError(f"the data do not determine the {base.count} base parameters "
                         f"(scaled regressor condition number {cond:.3g} > "
                         f"{float(max_condition):g}); excite every joint, e.g. with "
                         f"identification.arm_excitation_trajectory")
    est = np.linalg.lstsq(A / scale, y.reshape(-1), rcond=None)[0] / scale
    r = y - Y @ est
    stride = max(1.0, float(np.mean(np.diff(keep))))
    lags = int(math.ceil(2.0 / (fc * T * stride)))
    cov = _covariance(Y, r, A, lags)
    return ArmBaseParameterEstimate(
        names=base.names, bps=est, std=np.sqrt(np.clip(np.diag(cov), 0.0, None)),
        covariance=cov, condition_number=cond, residual_rms=np.sqrt(np.mean(r ** 2, axis=0)),
        n_samples=int(keep.size), cutoff_hz=fc, base=base)


# ----------------------------------------------------------------------------- excitation
@dataclass(frozen=True, eq=False)
class ArmExcitation:
    """q_j(t) = q0_j + sum_k a_jk sin(k w t) + b_jk (cos(k w t) - 1), w = 2 pi base_hz,
    at rest at t = 0 (sum_k k a_jk = 0 and sum_k k^2 b_jk = 0 make qd(0) = qdd(0) = 0)."""

    a: np.ndarray          # (n, K)
    b: np.ndarray          # (n, K)
    q0: np.ndarray         # (n,)
    base_hz: float
    periods: int
    condition_number: float = math.nan

    @property
    def duration(self) -> float:
        return self.periods / self.base_hz

    t_end = duration

    @property
    def num_joints(self) -> int:
        return int(self.q0.size)

    def reference_source(self, period: float) -> Any:
        """The sampled reference of an arm's closed loop (:mod:`scara_drake.arm_loop`)."""
        return sampled_reference_source(self, period)

    def evaluate(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd), (N, n) each for N times, (n,) for a scalar t (held at rest after
        the end)."""
        if np.ndim(t) == 0:
            return tuple(x[0] for x in self.evaluate(np.array([float(t)])))
        tt = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        w = 2 * math.pi * self.base_hz * np.arange(1, self.a.shape[1] + 1)
        ph = tt[:, None] * w[None, :]
        s, c = np.sin(ph), np.cos(ph)
        q = self.q0 + s @ self.a.T + (c - 1.0) @ self.b.T
        qd = (c * w) @ self.a.T - (s * w) @ self.b.T
        qdd = -(s * w * w) @ self.a.T - (c * w * w) @ self.b.T
        return q, qd, qdd


def _at_rest(x: np.ndarray, power: int) -> np.ndarray:
    """x (n, K) with the component along k^power removed (sum_k k^power x_k = 0)."""
    k = np.arange(1, x.shape[1] + 1, dtype=float) ** power
    return x - np.outer(x @ k, k) / (k @ k)


def arm_excitation_trajectory(arm: Arm, duration_s: float, *, harmonics: int = 5,
                              base_hz: float = 0.1, q_center: Any = None,
                              q_amplitude: float = 1.0, qd_max: float = 2.0,
                              qdd_max: float = 5.0, seed: int = 0, candidates: int = 8,
                              points: int = 200) -> ArmExcitation:
    """An excitation for ``arm``'s n joints (see the module docstring): ``duration_s`` a
    whole number of periods 1/base_hz; excursions, speeds and accelerations within
    ``q_amplitude`` [rad], ``qd_max``, ``qdd_max`` of ``q_center`` (default the zero
    configuration; 1 % margin for peaks between grid points); the best of ``candidates``
    by the base regressor's column-scaled condition number over ``points`` samples of one
    period."""
    f0, d = float(base_hz), float(duration_s)
    periods = d * f0
    if not (f0 > 0 and d > 0 and round(periods) >= 1 and abs(periods - round(periods)) < 1e-6):
        raise ValueError(f"duration_s must be a positive whole number of periods 1/base_hz = "
                         f"{1 / f0 if f0 > 0 else math.inf:g} s, got {duration_s!r}")
    if not _whole(harmonics) or harmonics < 3:
        raise ValueError(f"harmonics must be an integer >= 3, got {harmonics!r}")
    for name, value in (("candidates", candidates), ("points", points)):
        if not _whole(value) or value < 1:
            raise ValueError(f"{name} must be a positive integer, got {value!r}")
    n, K = arm.num_joints, int(harmonics)
    q0 = np.zeros(n) if q_center is None else np.asarray(q_center, dtype=float)
    if q0.shape != (n,):
        raise ValueError(f"q_center must have {n} entries, got {q_center!r}")
    limits = np.array([q_amplitude, qd_max, qdd_max], dtype=float)
    if not np.all(np.isfinite(limits) & (limits > 0)):
        raise ValueError(f"q_amplitude, qd_max, qdd_max must be positive, got {limits.tolist()}")
    rng = np.random.default_rng(int(seed))
    base = arm.base_parameters()
    grid = np.linspace(0.0, 1.0 / f0, 20 * points, endpoint=False)
    best = None
    for _ in range(int(candidates)):
        a = _at_rest(rng.standard_normal((n, K)) / np.arange(1, K + 1), 1)
        b = _at_rest(rng.standard_normal((n, K)) / np.arange(1, K + 1), 2)
        ex = ArmExcitation(a, b, q0, f0, int(round(periods)))
        q, qd, qdd = ex.evaluate(grid)
        peak = np.array([np.abs(q - q0).max(), np.abs(qd).max(), np.abs(qdd).max()])
        scale = _SAFETY * float(np.min(limits / peak))
        ex = ArmExcitation(a * scale, b * scale, q0, f0, int(round(periods)))
        Y = base.regressor(*ex.evaluate(grid[::20])).reshape(-1, base.count)
        norms = np.linalg.norm(Y, axis=0)
        s = np.linalg.svd(Y / np.where(norms > 0, norms, 1.0), compute_uv=False)
        cond = float(s[0] / s[-1]) if s[-1] > 0 else math.inf
        if best is None or cond < best.condition_number:
            best = ArmExcitation(ex.a, ex.b, q0, f0, ex.periods, cond)
    return best
