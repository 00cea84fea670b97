"""Least-squares estimate of the base parameter set from a run (report section 2.3, eq. 2.5).

``tau = Y(q, qd, qdd) a`` (eq. 2.3, :func:`scara_drake.dynamics.regressor`) stacked over the
samples of a run is solved for a = a1..a6 in the least-squares sense (eq. 2.5,
``a = Y^+ tau``). The inputs are what the machine logs: sample times, the encoders' joint
angles (quantised, no velocities) and the applied torques.

Velocities and accelerations: zero-phase low-pass filtering, then differentiation
------------------------------------------------------------------------------------
The angles are low-pass filtered with a Butterworth filter run forwards and backwards
(``scipy.signal.sosfiltfilt``, order 4 by default, so 8 in effect and no phase), then
differentiated by second-order central differences (``numpy.gradient``) for qd and again
for qdd. Why this way:

* zero phase: q, qd, qdd and tau stay aligned in time. A causal filter would delay qdd
  against tau by its group delay and bias the inertias;
* the same filter is applied to the torques ("parallel filtering"), so a torque component
  the filter attenuates is attenuated in both sides of eq. 2.3 alike;
* a low-pass BEFORE differentiating: the encoder's 1.57e-6 rad steps are white-ish noise
  that two differentiations amplify by w^2 (about 1 rad/s^2 rms at 1 kHz unfiltered,
  below 1e-3 rad/s^2 after a 20 Hz cut-off). The cut-off (``cutoff_hz``, 20 Hz default)
  should lie well above the excitation (0.5 Hz for the default
  :func:`~scara_drake.identification.excitation.excitation_trajectory`) and below the
  flexible modes (27 Hz and up, section 2.4), which the rigid model of eq. 2.3 cannot
  explain.

The filter's start-up transients are cut off (``trim_s``; by default until the slowest
pole's decay leaves 1e-6 of them, :func:`~._filters.default_trim_s`: 0.287 s at 20 Hz,
order 4).

Timing: in the servo loop the torque computed from sample n is held over
``[nT, (n + 1) T)`` while the encoders were read Tc before nT (App. M), so relative to the
angle samples each torque sample acts ``Td = Tc + T/2`` later on average, the loop delay
of App. M. ``tau_shift_s`` gives that shift; the filtered torques are interpolated onto
the angle instants.

Uncertainty and refusals
------------------------
``std`` is the standard error from the residual: a sandwich estimate that allows a
different noise level per joint and, because the filtered residual is correlated over
about ``fs / (2 cutoff)`` samples, inflates each joint's variance by the sum of its
residual's autocorrelation (Parzen window). Data that cannot determine the parameters
(robot at rest, a single joint moving, too few samples) raise ``ValueError`` naming the
undetermined parameters and never return numbers: joints whose range is below
``min_motion_rad`` are treated as at rest (velocity and acceleration exactly zero, so
encoder jitter cannot pose as excitation), and a column-scaled regressor whose condition
number exceeds ``max_condition`` is refused, naming the parameters in its
near-null space.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..dynamics import regressor
from ..parameters import REVOLUTE_JOINTS, ScaraParameters
from ._filters import (
    MIN_SAMPLES,
    _correlation_factor,
    _lowpass,
    default_trim_s,
    filtered_derivatives,
)
from .arm_fit import estimate_arm_base_parameters
from .model import BPS_NAMES, as_bps, parameters_from_bps

__all__ = ["BaseParameterEstimate", "estimate_base_parameters", "filtered_derivatives",
           "MAX_ABS_Q_RAD", "MAX_ABS_TAU_NM", "MIN_SAMPLES"]

#: Largest |q| [rad] and |tau| [N m] accepted as a run of the arm: the stoppers are at
#: +/-320 deg (5.6 rad) and the DAC's full scale is at most 32767 / 104.5 = 314 N m
#: (eq. 2.8, Table 2.1); beyond these bounds, far above both, the data are of another scale
#: (wrong units, a corrupt file) and their squares in the regressor would overflow.
MAX_ABS_Q_RAD = 1e3
MAX_ABS_TAU_NM = 1e5


@dataclass(frozen=True, eq=False)
class BaseParameterEstimate:
    """Result of :func:`estimate_base_parameters`.

    ``bps``: a1..a6 [kg m^2]; ``std``: their standard errors; ``covariance`` (6, 6);
    ``condition_number``: of the column-scaled stacked regressor (1 is ideal);
    ``residual_rms``: per joint [N m]; ``n_samples``: samples used; ``cutoff_hz``: the
    filter's cut-off; ``singular_values``: of the column-scaled regressor.
    """

    bps: np.ndarray
    std: np.ndarray
    covariance: np.ndarray
    condition_number: float
    residual_rms: np.ndarray
    n_samples: int
    cutoff_hz: float
    singular_values: np.ndarray = field(repr=False)

    def relative_error(self, truth: Any) -> np.ndarray:
        """``(bps - truth) / truth`` per parameter (truth: 6 numbers or ScaraParameters)."""
        a = as_bps(truth, "truth")
        return (self.bps - a) / a

    def parameters(self, prior: ScaraParameters | None = None) -> ScaraParameters:
        """A decoupler model with these base parameters (:func:`parameters_from_bps`)."""
        return parameters_from_bps(self.bps, prior=prior)

    def as_dict(self) -> dict[str, Any]:
        return {"bps": dict(zip(BPS_NAMES, self.bps.tolist(), strict=True)),
                "std": dict(zip(BPS_NAMES, self.std.tolist(), strict=True)),
                "condition_number": self.condition_number,
                "residual_rms_Nm": dict(zip(REVOLUTE_JOINTS, self.residual_rms.tolist(),
                                            strict=True)),
                "n_samples": self.n_samples, "cutoff_hz": self.cutoff_hz}


# ------------------------------------------------------------------------- checks
def _series(name: str, x: Any, n: int | None, limit: float | None = None,
            unit: str = "") -> np.ndarray:
    """``x`` [time, joint] checked; with ``limit``, |x| <= limit (the column named as in a
    run file, :mod:`.io`)."""
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numeric, got {type(x).__name__}") from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape [time, joint] = (N, 3), got {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise ValueError(f"{name} must have one row per sample time ({n}), got {arr.shape[0]}")
    bad = ~np.isfinite(arr)
    if bad.any():
        k, j = np.argwhere(bad)[0]
        raise ValueError(f"{name} has a non-finite value ({arr[k, j]}) at sample {k}, joint "
                         f"{REVOLUTE_JOINTS[j]}")
    if limit is not None:
        peak = np.max(np.abs(arr), axis=0) if arr.size else np.zeros(3)
        for j in np.flatnonzero(peak > limit)[:1]:
            k = int(np.argmax(np.abs(arr[:, j])))
            raise ValueError(f"{name} column {name}_{REVOLUTE_JOINTS[j]}_{unit} reaches "
                             f"{arr[k, j]:.4g} at sample {k}, beyond the arm's scale "
                             f"(|{name}| <= {limit:g} {unit}): wrong units or a corrupt run?")
    return arr


def _times(t: Any) -> tuple[np.ndarray, float]:
    try:
        tt = np.asarray(t, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"t must be numeric sample times [s], got {type(t).__name__}") \
            from None
    if tt.ndim != 1:
        raise ValueError(f"t must be 1-D sample times [s], got shape {tt.shape}")
    if tt.size < 3:
        raise ValueError(f"too few samples: {tt.size} (at least {MIN_SAMPLES} after trimming)")
    if not np.all(np.isfinite(tt)):
        k = int(np.argmax(~np.isfinite(tt)))
        raise ValueError(f"t has a non-finite value ({tt[k]}) at sample {k}")
    dt = np.diff(tt)
    T = float(np.median(dt))
    if not T > 0 or np.any(np.abs(dt - T) > 1e-6 * T + 1e-9):
        k = int(np.argmax(np.abs(dt - T)))
        raise ValueError(f"t must be uniformly sampled and increasing; the step at sample {k} "
                         f"is {dt[k]:.6g} s against {T:.6g} s")
    return tt, T


def _undetermined_message(null: np.ndarray, cond: float, max_condition: float,
                          at_rest: list[str]) -> str:
    """Which parameters lie in the near-null space (scaled coordinates)."""
    weight = np.sqrt(np.sum(null ** 2, axis=1))                 # per parameter
    names = [BPS_NAMES[i] for i in np.nonzero(weight > 0.2)[0]] or list(BPS_NAMES)
    combos = []
    for v in null.T[:3]:
        v = v / v[np.argmax(np.abs(v))]
        terms = [f"{c:+.2g} {BPS_NAMES[i]}" for i, c in enumerate(v) if abs(c) > 0.05]
        combos.append(" ".join(terms))
    rest = f"; joints at rest: {', '.join(at_rest)}" if at_rest else ""
    cond_txt = "inf" if not math.isfinite(cond) else f"{cond:.3g}"
    return (f"the data do not determine {', '.join(names)} (scaled regressor condition number "
            f"{cond_txt} > {max_condition:g}{rest}); undetermined direction(s) in scaled "
            f"parameters: {'; '.join(combos)}. Excite all three joints, e.g. with "
            f"identification.excitation_trajectory")


# ------------------------------------------------------------------------- estimate
def _sandwich_covariance(Y: np.ndarray, w: np.ndarray, r: np.ndarray, Aw: np.ndarray,
                         cutoff_times_period: float) -> tuple[np.ndarray, np.ndarray]:
    """Covariance (6, 6) and standard deviations (6,) of the weighted least-squares a1..a6
    from the regressor ``Y`` (n, 3, 6), joint weights ``w``, residuals ``r`` (n, 3) and the
    weighted regressor ``Aw``."""
    # sandwich covariance: per-joint residual variance, inflated for the correlation the
    # low-pass leaves in the residual
    H = np.linalg.inv(Aw.T @ Aw)
    lags = int(math.ceil(2.0 / cutoff_times_period))
    meat = np.zeros((6, 6))
    for j in range(3):
        Yj = Y[:, j, :] * w[j]
        sigma2 = float(np.mean(r[:, j] ** 2))
        meat += (w[j] ** 2) * sigma2 * _correlation_factor(r[:, j], lags) * (Yj.T @ Yj)
    n = Y.shape[0]
    dof = max(3 * n - 6, 1)
    cov = H @ meat @ H * (3 * n / dof)
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    return cov, std


def _options(cutoff_hz: Any, filter_order: Any, tau_shift_s: Any, trim_s: Any,
             weighting: Any, min_motion_rad: Any, max_condition: Any
             ) -> tuple[float, float, float, float, float]:
    """The checked options of :func:`estimate_base_parameters`: (fc, shift, trim, min
    motion, max condition)."""
    fc = float(cutoff_hz)
    if not (math.isfinite(fc) and fc > 0):
        raise ValueError(f"cutoff_hz must be positive and finite [Hz], got {cutoff_hz!r}")
    if isinstance(filter_order, bool) or int(filter_order) != filter_order \
            or not 1 <= filter_order <= 8:
        raise ValueError(f"filter_order must be an integer 1-8, got {filter_order!r}")
    shift = float(tau_shift_s)
    if not math.isfinite(shift):
        raise ValueError(f"tau_shift_s must be finite, got {tau_shift_s!r}")
    trim = default_trim_s(fc, int(filter_order)) + abs(shift) if trim_s is None \
        else float(trim_s)
    if not (math.isfinite(trim) and trim >= 0):
        raise ValueError(f"trim_s must be finite and >= 0, got {trim_s!r}")
    if weighting not in ("none", "joint"):
        raise ValueError(f"weighting must be 'none' or 'joint', got {weighting!r}")
    mm = float(min_motion_rad)
    if not (math.isfinite(mm) and mm >= 0):
        raise ValueError(f"min_motion_rad must be finite and >= 0, got {min_motion_rad!r}")
    mc = float(max_condition)
    if not (math.isfinite(mc) and mc > 1):
        raise ValueError(f"max_condition must be finite and > 1, got {max_condition!r}")
    return fc, shift, trim, mm, mc


def estimate_base_parameters(t: Any, q: Any, tau: Any, *, cutoff_hz: float = 20.0,
                             filter_order: int = 4, trim_s: float | None = None,
                             tau_shift_s: float = 0.0, weighting: str = "none",
                             min_motion_rad: float = 1e-3,
                             max_condition: float = 1e3, arm: Any = None,
                             max_samples: int = 2000) -> BaseParameterEstimate:
    """Least-squares base parameters a1..a6 from a run (eq. 2.5).

    With ``arm`` an :class:`~scara_drake.arm.Arm` (any arm from a file, issue 23): q and
    tau are (N, n) and the estimate an
    :class:`~scara_drake.identification.arm_fit.ArmBaseParameterEstimate` whose ``bps``
    follow ``arm.base_parameters().names`` (``weighting`` "none" and ``min_motion_rad``
    unused; ``max_condition`` default 1e4 there, ``max_samples`` rows at most;
    :func:`~scara_drake.identification.arm_fit.estimate_arm_base_parameters`).

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times [s], uniformly spaced.
    q : array_like, shape (N, 3)
        Measured joint angles [rad] as the encoders deliver them (quantised is fine).
    tau : array_like, shape (N, 3)
        Applied joint torques [N m].
    cutoff_hz : float
        Cut-off of the zero-phase Butterworth low-pass on q and tau (module docstring).
    filter_order : int
        Order of the Butterworth filter (doubled by running it both ways).
    trim_s : float, optional
        Seconds dropped at both ends (filter start-up); default
        :func:`~._filters.default_trim_s` (0.287 s at 20 Hz, order 4) plus ``|tau_shift_s|``.
    tau_shift_s : float
        Torque sample n acts this long after angle sample n was read [s]; the loop delay
        Td = Tc + T/2 of App. M for data logged by the servo loop (0: simultaneous).
    weighting : {"none", "joint"}
        "joint": a second pass weights each joint's rows by the inverse of its first-pass
        residual rms (different noise per joint).
    min_motion_rad : float
        A joint whose range (max - min of q) is below this counts as at rest.
    max_condition : float
        Largest accepted condition number of the column-scaled regressor.

    Returns
    -------
    BaseParameterEstimate

    Raises
    ------
    ValueError
        Bad shapes, NaN/inf, values beyond the arm's scale (``MAX_ABS_Q_RAD``,
        ``MAX_ABS_TAU_NM``: the column is named), torque zero throughout, non-uniform
        times, too few samples, or data that do not
        determine the parameters (the message names the undetermined ones).
    """
    if arm is not None:
        if weighting != "none":
            raise ValueError(f"weighting={weighting!r}: an Arm's estimate is unweighted")
        return estimate_arm_base_parameters(
            t, q, tau, arm=arm, cutoff_hz=cutoff_hz, filter_order=filter_order,
            trim_s=trim_s, tau_shift_s=tau_shift_s,
            max_condition=1e4 if max_condition == 1e3 else max_condition,
            max_samples=max_samples)
    import scipy.signal
    tt, T = _times(t)
    qm = _series("q", q, tt.size, MAX_ABS_Q_RAD, "rad")
    taum = _series("tau", tau, tt.size, MAX_ABS_TAU_NM, "Nm")
    fc, shift, trim, mm, mc = _options(cutoff_hz, filter_order, tau_shift_s, trim_s,
                                       weighting, min_motion_rad, max_condition)
    sos = _lowpass(T, fc, int(filter_order))     # checks cutoff_hz < Nyquist
    keep = (tt >= tt[0] + trim - 1e-12) & (tt <= tt[-1] - trim + 1e-12)
    n_keep = int(np.count_nonzero(keep))
    padlen = 3 * (2 * len(sos) + 1)
    if n_keep < MIN_SAMPLES or tt.size <= padlen:
        raise ValueError(f"too few samples: {tt.size} given, {n_keep} left after trimming "
                         f"{trim:.3g} s at each end; at least {MIN_SAMPLES} are needed (all "
                         f"of a1..a6 are undetermined)")

    qf, qd, qdd = filtered_derivatives(qm, T, fc, int(filter_order))
    ranges = np.ptp(qm, axis=0)
    at_rest = [REVOLUTE_JOINTS[j] for j in range(3) if ranges[j] < mm]
    moving = [n for n in REVOLUTE_JOINTS if n not in at_rest]
    if moving and not np.any(taum):
        raise ValueError(f"tau is zero throughout while the {' and '.join(moving)} move: no "
                         f"torque was logged, and a robot that needs no torque to move is not "
                         f"data (tau columns empty or lost?)")
    for j in range(3):
        if ranges[j] < mm:
            qd[:, j] = 0.0
            qdd[:, j] = 0.0
    tauf = scipy.signal.sosfiltfilt(sos, taum, axis=0)
    if shift != 0.0:
        tauf = np.stack([np.interp(tt, tt + shift, tauf[:, j]) for j in range(3)], axis=1)

    Y = regressor(qf[keep], qd[keep], qdd[keep])                # (n, 3, 6)
    y = tauf[keep]                                              # (n, 3)
    n = Y.shape[0]
    A = Y.reshape(-1, 6)
    norms = np.linalg.norm(A, axis=0)
    scale = np.where(norms > 0.0, norms, 1.0)
    # not mutated: full_matrices=True (or omitted) makes U (3n x 3n), 10 GB for a 6 s run,
    # which exhausted the shared machine's memory during the mutation run (docs/mutation.md)
    U, s, Vt = np.linalg.svd(A / scale, full_matrices=False)  # pragma: no mutate
    cond = math.inf if s[-1] <= s[0] * 1e-15 or np.any(norms == 0.0) else float(s[0] / s[-1])
    if not cond <= mc:
        small = s < s[0] / mc
        null = Vt[small].T if np.any(small) else Vt[-1:].T
        if np.any(norms == 0.0):          # parameters that do not appear in the data at all
            null = np.hstack([null, np.eye(6)[:, norms == 0.0]])
        raise ValueError(_undetermined_message(null, cond, mc, at_rest))

    def solve(w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        Aw = (Y * w[None, :, None]).reshape(-1, 6)
        yw = (y * w[None, :]).reshape(-1)
        a = np.linalg.lstsq(Aw / scale, yw, rcond=None)[0] / scale
        return a, Aw, (y - np.einsum("nij,j->ni", Y, a))

    w = np.ones(3)
    a, Aw, r = solve(w)
    rms = np.sqrt(np.mean(r ** 2, axis=0))
    if weighting == "joint":
        floor = 1e-9 * max(float(rms.max()), 1e-300)
        w = 1.0 / np.maximum(rms, floor)
        w = w / w.max()
        a, Aw, r = solve(w)
        rms = np.sqrt(np.mean(r ** 2, axis=0))
    cov, std = _sandwich_covariance(Y, w, r, Aw, fc * T)
    return BaseParameterEstimate(bps=a, std=std, covariance=cov, condition_number=cond,
                                 residual_rms=rms, n_samples=n, cutoff_hz=fc,
                                 singular_values=s)
