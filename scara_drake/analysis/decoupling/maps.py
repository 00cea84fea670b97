"""Beyond the report: margin maps over elbow x wrist and the decoupling-loss error level."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...parameters import ScaraParameters
from ..sweeps import ExecutorLike, ProgressLike
from ._checks import (
    _as_error,
    _as_freqs,
    _as_grid,
    _as_input_joint,
    _as_method,
    _as_params,
    _as_q,
    _select_margin,
)
from .arms import ArmMarginMap, arm_margin_map, is_arm
from .corners import _batched_margins, _sweep
from .frf import _flex_frf, corner_signs


# --------------------------------------------------------------------------------------
# beyond the report: margin maps and the decoupling-loss error level
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class MarginMap:
    """Worst-case (corner) margin over elbow x wrist angles.

    ``margins_db[a, b]`` belongs to ``q = (q1, q2_grid[a], q3_grid[b])``; ``signs[a, b]`` is
    the worst sign pattern there. The shoulder angle q1 does not enter the dynamics.
    """

    error: float
    q1: float
    q2_grid: np.ndarray
    q3_grid: np.ndarray
    input_joint: int | None
    margins_db: np.ndarray
    signs: np.ndarray

    def worst(self) -> tuple[float, float, float]:
        """(margin [dB], q2, q3) of the worst grid point."""
        a, b = np.unravel_index(int(np.argmin(self.margins_db)), self.margins_db.shape)
        return float(self.margins_db[a, b]), float(self.q2_grid[a]), float(self.q3_grid[b])

def margin_map(
    error: float,
    q2_grid: Sequence[float],
    q3_grid: Sequence[float],
    *,
    q1: float = 0.0,
    freq_hz: float | Sequence[float] = 10.0,
    params: ScaraParameters | None = None,
    model_params: ScaraParameters | None = None,
    input_joint: int | str | None = None,
    flexible: Any = False,
    executor: ExecutorLike = None,
    progress: ProgressLike = None,
    method: str = "batched",
    joints: Any = None,
    q: Any = None,
) -> MarginMap | ArmMarginMap:
    """Worst-case corner margin (as :func:`worst_case_decoupling`) on an elbow x wrist grid.

    With ``params`` (or ``model_params``) an :class:`~scara_drake.arm.Arm` (issue 23): the
    grids are over the two ``joints`` (names or indices), the other joints at ``q``
    (default zero), every corner of the arm's uncertain parameters per point; returns an
    :class:`~.arms.ArmMarginMap` (:func:`.arms.arm_margin_map`; ``q1``, ``input_joint``,
    ``flexible``, ``method``, ``executor`` are the SCARA's).

    All ``len(q2_grid) * len(q3_grid) * 512`` corners go through one
    :func:`~scara_drake.analysis.sweeps.map_tasks` call. With the default
    ``method="batched"`` (see :func:`worst_case_decoupling`) a 72 x 72 grid (5-degree steps,
    2.65 million corners) at one frequency takes a few seconds in one process
    (``scripts/bench_sweeps.py`` prints ``map_seconds``); ``method="drake"`` linearises
    every corner with Drake (about 13 minutes for that grid).
    """
    _as_method(method)
    if is_arm(params, model_params):
        if joints is None:
            raise ValueError("joints: an Arm's margin map needs the two joints of its grid")
        if q1 != 0.0 or input_joint is not None or flexible not in (False, None):
            raise ValueError("q1, input_joint, flexible: the SCARA's; an Arm's map takes q, "
                             "joints and every input, rigid")
        return arm_margin_map(params if params is not None else model_params, model_params,
                              error, q2_grid, q3_grid, joints=joints, q=q, freq_hz=freq_hz)
    if joints is not None or q is not None:
        raise ValueError("joints, q: for an Arm's margin map; the SCARA's grid is elbow x "
                         "wrist at q1")
    e = _as_error(error)
    g2, g3 = _as_grid(q2_grid, "q2_grid"), _as_grid(q3_grid, "q3_grid")
    try:
        q1f = float(q1)
    except (TypeError, ValueError):
        raise ValueError(f"q1 must be a real angle, got {q1!r}") from None
    if not math.isfinite(q1f):
        raise ValueError(f"q1 must be finite, got {q1!r}")
    freqs = _as_freqs(freq_hz, "freq_hz")
    plant = _as_params(params, "params")
    model = plant if model_params is None else _as_params(model_params, "model_params")
    ij = _as_input_joint(input_joint)
    flex = _flex_frf(flexible, plant, freqs)
    configs = np.array([(q1f, a, b) for a in g2 for b in g3])
    if method == "batched":
        margins = _batched_margins(configs, plant, model, e, freqs, flex, ij, executor,
                                   progress, "margin map")                # [cfg, 512]
    else:
        pair, _ = _sweep(configs, plant, model, e, freqs, flex, executor, progress,
                         label="margin map", method=method)
        margins = _select_margin(pair.min(axis=2), ij)                 # [cfg, 512]
    worst = np.argmin(margins, axis=1)
    shape = (g2.size, g3.size)
    return MarginMap(error=e, q1=q1f, q2_grid=g2, q3_grid=g3, input_joint=ij,
                     margins_db=margins[np.arange(len(configs)), worst].reshape(shape),
                     signs=corner_signs()[worst].reshape(shape + (9,)))



def decoupling_loss_error(
    q: Sequence[float],
    *,
    freq_hz: float | Sequence[float] = 10.0,
    params: ScaraParameters | None = None,
    model_params: ScaraParameters | None = None,
    input_joint: int | str | None = None,
    flexible: Any = False,
    bracket: tuple[float, float] = (1e-4, 0.5),
    xtol: float = 1e-4,
    executor: ExecutorLike = None,
    progress: ProgressLike = None,
    method: str = "batched",
) -> float:
    """Error level at which the worst-case corner margin at ``q`` crosses 0 dB.

    Root of ``e -> worst_case_decoupling(e, q, ...).margin_db`` by Brent's method on
    ``log e`` inside ``bracket`` (each evaluation is a 512-corner sweep). Returns
    ``bracket[0]`` when the margin is already <= 0 there (e.g. an unknown payload) and
    ``math.inf`` when it stays > 0 up to ``bracket[1]``.
    """

    from scipy.optimize import brentq
    _as_method(method)
    qv = _as_q(q, _as_params(params, "params"))
    try:
        lo, hi = (float(b) for b in bracket)
    except (TypeError, ValueError):
        raise ValueError(f"bracket must be two error levels (lo, hi), got {bracket!r}") from None
    _as_error(lo, "bracket[0]")
    _as_error(hi, "bracket[1]")
    if not 0.0 < lo < hi:
        raise ValueError(f"bracket must satisfy 0 < lo < hi, got {bracket!r}")
    if not (math.isfinite(xtol) and xtol > 0):
        raise ValueError(f"xtol must be positive, got {xtol!r}")
    freqs = _as_freqs(freq_hz, "freq_hz")
    plant = _as_params(params, "params")
    model = plant if model_params is None else _as_params(model_params, "model_params")
    ij = _as_input_joint(input_joint)
    flex = _flex_frf(flexible, plant, freqs)

    def margin(log_e: float) -> float:
        pair, _ = _sweep(qv[None], plant, model, math.exp(log_e), freqs, flex, executor,
                         progress, label="loss error", method=method)
        return float(_select_margin(pair[0].min(axis=1), ij).min())

    m_lo, m_hi = margin(math.log(lo)), margin(math.log(hi))
    if m_lo <= 0.0:
        return lo
    if m_hi > 0.0:
        return math.inf
    root = brentq(margin, math.log(lo), math.log(hi), xtol=xtol / hi, maxiter=60)
    return float(math.exp(root))

