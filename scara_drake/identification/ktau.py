"""Torque constant of the drives, Ktau2dac (report eq. 2.8, App. D, Tables 2.1 and 6.2).

Ktau2dac is the number of DAC counts per N m of joint torque. Calculated from the data
sheets (eq. 2.8) it came out 104.5 / 256 / 339 counts per N m; measured on the robot
131 / 283 / 408 (Table 2.1), and the final controller used 131 / 283 / 356 (Table 6.2).

Measurement (App. D): the joint is held in closed loop at standstill -- the static
integrator of Table 6.1 removes the steady-state error -- while a known force F pushes at
R = 0.21 m. At steady state the motor's torque balances the push, so the DAC output is

    counts = -Ktau2dac * F R + c

(c: friction, offset; the sign is the push direction's). :func:`estimate_ktau2dac` fits
this line through several force levels (10 / 20 / 30 N in Fig. D.1) and returns the
magnitude of the slope with its standard error. A DAC record per level (a time series at
standstill) contributes all its samples.

eq. 2.8 as printed, ``Ktau2dac [Nm/count] = Kt Km / Kadc``, gives N m per count; the
tables list its inverse, counts per N m, which :func:`ktau2dac_from_datasheet` returns.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..validators import as_float_array

__all__ = ["KTAU_PUSH_RADIUS_M", "Ktau2dacEstimate", "estimate_ktau2dac",
           "ktau2dac_from_datasheet"]

#: Radius [m] at which App. D pushes (R1 = R2 = 0.21 m).
KTAU_PUSH_RADIUS_M = 0.21


@dataclass(frozen=True)
class Ktau2dacEstimate:
    """``value`` Ktau2dac [DAC counts / (N m)] (positive) with standard error ``std``;
    ``slope`` the signed fitted counts per N m; ``offset_counts`` c; ``residual_counts``
    the rms misfit; ``torque_nm`` the applied torques F R."""

    value: float
    std: float
    slope: float
    offset_counts: float
    residual_counts: float
    torque_nm: tuple[float, ...]


def estimate_ktau2dac(force_n: Sequence[float], dac_counts: Sequence[Any], *,
                      radius_m: float = KTAU_PUSH_RADIUS_M) -> Ktau2dacEstimate:
    """Ktau2dac [counts / (N m)] from a static push test (App. D, eq. 2.8).

    Parameters
    ----------
    force_n : sequence of float
        Pushing force per test [N], signed along the joint's positive direction; at least
        one non-zero. With a single level the line goes through the origin (c = 0).
    dac_counts : sequence
        The DAC output per test: a number, or an array (a record at standstill; every
        sample counts, so its scatter enters ``std``).
    radius_m : float
        Lever arm of the push [m] (0.21 m in App. D).

    Raises
    ------
    ValueError
        Mismatched lengths, non-finite values, all forces zero, or a non-positive radius.
    """
    F = as_float_array(force_n, "force_n")
    if F.ndim != 1 or F.size == 0 or not np.all(np.isfinite(F)):
        raise ValueError(f"force_n must be a 1-D sequence of finite forces [N], got {force_n!r}")
    recs = list(dac_counts)
    if len(recs) != F.size:
        raise ValueError(f"dac_counts must have one entry per force ({F.size}), got "
                         f"{len(recs)}")
    samples, torques = [], []
    for k, rec in enumerate(recs):
        arr = np.ravel(as_float_array(rec, f"dac_counts[{k}]"))
        if arr.size == 0 or not np.all(np.isfinite(arr)):
            raise ValueError(f"dac_counts[{k}] must be finite and non-empty")
        samples.append(arr)
        torques.append(np.full(arr.size, F[k]))
    R = float(radius_m)
    if not (math.isfinite(R) and R > 0):
        raise ValueError(f"radius_m must be finite and > 0, got {radius_m!r}")
    if not np.any(F != 0):
        raise ValueError("at least one force must be non-zero")
    # every DAC sample is a data point (a record's scatter shows in the error); each
    # record weighs by its length
    counts = np.concatenate(samples)
    tq_all = np.concatenate(torques) * R
    tq = F * R
    if np.unique(tq).size >= 2:
        X = np.stack([tq_all, np.ones_like(tq_all)], axis=1)
    else:
        X = tq_all[:, None]
    coef, *_ = np.linalg.lstsq(X, counts, rcond=None)
    r = counts - X @ coef
    dof = counts.size - X.shape[1]
    if dof > 0 and np.unique(tq_all).size > X.shape[1] - 1:
        s2 = float(r @ r) / dof
        std = math.sqrt(s2 * float(np.linalg.inv(X.T @ X)[0, 0]))
    else:
        std = math.nan                               # exactly determined: no scatter to see
    slope = float(coef[0])
    offset = float(coef[1]) if X.shape[1] == 2 else 0.0
    return Ktau2dacEstimate(value=abs(slope), std=std, slope=slope, offset_counts=offset,
                            residual_counts=float(np.sqrt(np.mean(r ** 2))),
                            torque_nm=tuple(float(x) for x in tq))


def ktau2dac_from_datasheet(*, kt_nm_per_a: float, km_a_per_v: float,
                            kadc_counts_per_v: float) -> float:
    """Calculated Ktau2dac [counts / (N m)] from the drive data (eq. 2.8).

    ``kt_nm_per_a`` motor torque constant, ``km_a_per_v`` amplifier gain,
    ``kadc_counts_per_v`` DAC counts per volt: ``Kadc / (Kt Km)`` (the inverse of eq. 2.8's
    N m per count, see the module docstring).
    """
    vals = {"kt_nm_per_a": kt_nm_per_a, "km_a_per_v": km_a_per_v,
            "kadc_counts_per_v": kadc_counts_per_v}
    for name, v in vals.items():
        if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a positive number, got {v!r}")
    return float(kadc_counts_per_v) / (float(kt_nm_per_a) * float(km_a_per_v))
