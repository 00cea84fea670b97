"""The worst case of App. G.1: corners, then an interior search inside the error box.

:func:`worst_case_decoupling` for one configuration, :func:`worst_case_sweep` for several
(Tables G.1-G.3).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...arm import ArmWorstCase
from ...parameters import INERTIAL_FIELDS, ScaraParameters
from ..sweeps import ExecutorLike, ProgressLike, map_tasks
from ._checks import (
    _as_configs,
    _as_error,
    _as_freqs,
    _as_input_joint,
    _as_method,
    _as_params,
    _as_q,
    _select_margin,
)
from .arms import arm_worst_case, is_arm
from .corners import (
    _combine,
    _config_terms,
    _sweep,
)
from .frf import _flex_frf, _frf_stack, _get_linearizer, corner_signs, decoupled_frf

_INTERIOR_TOL_DB = 1e-6


@dataclass(frozen=True)
class _InteriorTask:
    q: np.ndarray
    plant: ScaraParameters
    model: ScaraParameters
    error: float
    pair: tuple[int, int]        # (j output, i input)
    freq_hz: float
    flex: np.ndarray | None      # (1, 3, 3)
    x0: np.ndarray               # (9,) start in [-1, 1]^9
    maxiter: int
    method: str = "batched"


def _interior_seconds(method: str, maxiter: int) -> float:
    """Estimated serial seconds of one local search, at most ``maxiter`` L-BFGS-B iterations
    of about 14 evaluations each (a finite-difference gradient over the 9 errors plus the
    line search). Per evaluation, measured on this project's machine: 46 us batched,
    420 us through Drake (a 7 % search at [0, pi/2, 0]: 550 evaluations in 40 iterations,
    0.025 s and 0.23 s)."""
    return maxiter * 14 * (4.6e-5 if method == "batched" else 4.2e-4)


def _interior_task(task: _InteriorTask) -> tuple[float, np.ndarray]:
    """Worker: minimise one pair's ratio |G_ii|/|G_ji| [dB] over the error box (L-BFGS-B)."""

    from scipy.optimize import minimize
    j, i = task.pair
    freqs = np.array([task.freq_hz])
    if task.method == "batched":
        W = _config_terms(task.q[None], task.plant, freqs, task.flex)

        def frf(bps: np.ndarray) -> np.ndarray:
            return _combine(W, bps)[0, 0, 0]
    else:
        lin = _get_linearizer(task.plant)

        def frf(bps: np.ndarray) -> np.ndarray:
            return _frf_stack(lin.linearize(task.q, task.plant, bps), freqs, task.flex)[0, 0]

    def fun(s: np.ndarray) -> float:
        s = np.clip(s, -1.0, 1.0)
        G = frf(task.model.perturbed(task.error, s).bps()[None])
        with np.errstate(divide="ignore", invalid="ignore"):   # an exact zero: +-inf, nan
            val = float(20.0 * np.log10(abs(G[i, i])) - 20.0 * np.log10(abs(G[j, i])))
        return val if math.isfinite(val) else 1e3

    res = minimize(fun, np.asarray(task.x0, dtype=float), method="L-BFGS-B",
                   bounds=[(-1.0, 1.0)] * len(INERTIAL_FIELDS),
                   options={"maxiter": task.maxiter})
    x = np.clip(res.x, -1.0, 1.0)
    return float(fun(x)), x


# --------------------------------------------------------------------------------------
# worst case
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class WorstCaseResult:
    """Worst corner of the model-error box (App. G.1, Tables G.1-G.3).

    Attributes
    ----------
    error, q, freqs_hz, input_joint
        The question: relative error of the nine model parameters, configuration [rad],
        the frequencies the margin is taken over [Hz], the input considered (None = all).
    signs
        (9,) worst sign pattern, :data:`INERTIAL_FIELDS` order (+1: model parameter too big).
    margin_db
        Decoupling margin at that pattern: min over the considered inputs i, outputs
        ``j != i`` and frequencies of ``|G_ii| / |G_ji|`` [dB]; <= 0 means lost.
    per_input_margin_db
        (3,) the same per input at that pattern.
    all_margins_db
        (512,) margin of every corner (rows of :func:`corner_signs`).
    all_per_input_margins_db
        (512, 3) per-input margins of every corner.
    gains_freq_hz
        The frequency of ``gains_db`` (where the worst margin occurs; ``freqs_hz[0]`` for a
        single frequency).
    gains_db, velocity_gains_db
        (3, 3) ``[output, input]`` magnitudes [dB] of the decoupled position FRF
        (rad per rad/s^2) and velocity FRF (times ``j w``; the report's tables) at the worst
        pattern and ``gains_freq_hz``. Report notation ``Gij`` = ``velocity_gains_db[j-1,
        i-1]`` (see :meth:`report_gains`).
    frf
        [f, 3, 3] decoupled position FRF of the worst pattern at ``freqs_hz``.
    interior_margin_db, interior_signs, interior_worse
        Result of the interior search (None when ``check_interior=False``): the smallest
        margin found inside ``[-1, 1]^9`` by L-BFGS-B, its point, and whether it is below the
        worst corner's by more than 1e-6 dB.
    interior_evaluations
        Number of local searches run (pairs x starts).
    """

    error: float
    q: np.ndarray
    freqs_hz: np.ndarray
    input_joint: int | None
    signs: np.ndarray
    margin_db: float
    per_input_margin_db: np.ndarray
    all_margins_db: np.ndarray
    all_per_input_margins_db: np.ndarray
    gains_freq_hz: float
    gains_db: np.ndarray
    velocity_gains_db: np.ndarray
    frf: np.ndarray
    interior_margin_db: float | None = None
    interior_signs: np.ndarray | None = None
    interior_worse: bool | None = None
    interior_evaluations: int = field(default=0)

    def report_gains(self, input_joint: int | None = None) -> dict[str, float]:
        """Velocity gains in the report's notation ``{"G11": ..., "G12": ...}`` [dB].

        ``Gij`` is input ``i`` to output ``j``; only column ``input_joint`` (default: the
        result's input joint, or all three) is returned.
        """
        cols = ([self.input_joint] if input_joint is None and self.input_joint is not None
                else range(3) if input_joint is None else [_as_input_joint(input_joint)])
        return {f"G{i + 1}{j + 1}": float(self.velocity_gains_db[j, i])
                for i in cols for j in range(3)}

def worst_case_decoupling(
    error: float,
    q: Sequence[float],
    *,
    freq_hz: float | Sequence[float] = 10.0,
    params: ScaraParameters | None = None,
    model_params: ScaraParameters | None = None,
    input_joint: int | str | None = None,
    flexible: Any = False,
    executor: ExecutorLike = None,
    check_interior: bool = True,
    progress: ProgressLike = None,
    n_random_starts: int = 3,
    seed: int = 0,
    interior_maxiter: int = 60,
    method: str = "batched",
) -> WorstCaseResult | ArmWorstCase:
    """Worst of the 512 sign corners of the decoupler's model error (App. G.1).

    The plant keeps ``params`` (nominal when None); the decoupler's model is
    ``(model_params or params).perturbed(error, signs)`` for every sign corner (R1, R2
    exact). Pass ``params=nominal.with_payload(m, DEFAULT_PAYLOAD_DISTANCE)`` and
    ``model_params=nominal`` for a payload the decoupler does not know (App. G.2, Table G.3).

    Parameters
    ----------
    error
        Relative parameter error, ``0 <= error < 1`` (0.07 for the report's 7 %).
    q
        Configuration [rad] (3,).
    freq_hz
        Frequency [Hz] of the tables (10 Hz) or a 1-D grid; the margin is the minimum over it.
    input_joint
        Only this input's column (0/1/2 or "shoulder"/"elbow"/"wrist"; Table G.1 is input
        0, Table G.2 inputs 1 and 2); None takes the minimum over all three.
    flexible
        Add the flexible modes (True: default model of the plant; or a FlexibleModel).
    executor, progress
        See :func:`scara_drake.analysis.sweeps.map_tasks` (None: automatic -- this process
        for jobs of a few seconds, a process pool for large ones; "serial", "threads",
        "processes" or an Executor).
    method
        "batched" (default): every corner at once from the closed form of the
        linearisation at rest, ``G = (G_flex - M^-1 / w^2) M_hat`` (exact: the same numbers
        as Drake's, to round-off); "drake": one Drake AutoDiff linearisation per corner
        (what "batched" is tested against).
    check_interior
        Also minimise each relevant pair ratio ``|G_ii|/|G_ji|`` over the interior of the
        box ``[-1, 1]^9`` (L-BFGS-B, from that pair's worst corner and ``n_random_starts``
        starts drawn with ``numpy.random.default_rng(seed)``), at the frequency where that
        corner's ratio is smallest. The min over pairs of those minima is the margin's
        minimum over the box (exact decomposition of a min of smooth functions).

    Raises
    ------
    ValueError
        Negative or non-finite ``error``, ``q`` not 3 finite numbers, bad ``freq_hz``,
        ``input_joint``, ``flexible``, ``n_random_starts`` or ``interior_maxiter``.

    With ``params`` (and ``model_params``) an :class:`~scara_drake.arm.Arm` (any arm from a
    file, issue 23): the exact worst of all 2^P corners of the model's
    ``uncertain_parameters`` (P <= 21; beyond, the stated coordinate-wise search of
    :mod:`scara_drake.arm.decoupling`, ``method`` "search"), batched in this process, as an
    :class:`~scara_drake.arm.ArmWorstCase` (:func:`.arms.arm_worst_case`); ``input_joint``
    must be None, ``flexible`` False; no interior search.
    """
    if is_arm(params, model_params):
        return arm_worst_case(params if params is not None else model_params, model_params,
                              error, q, freq_hz=freq_hz, input_joint=input_joint,
                              flexible=flexible)
    return worst_case_sweep(
        error, [_as_q(q, _as_params(params, "params"))], freq_hz=freq_hz, params=params,
        model_params=model_params,
        input_joint=input_joint, flexible=flexible, executor=executor,
        check_interior=check_interior, progress=progress, n_random_starts=n_random_starts,
        seed=seed, interior_maxiter=interior_maxiter, method=method)[0]


def worst_case_sweep(
    error: float,
    configurations: Sequence[Sequence[float]],
    *,
    freq_hz: float | Sequence[float] = 10.0,
    params: ScaraParameters | None = None,
    model_params: ScaraParameters | None = None,
    input_joint: int | str | None = None,
    flexible: Any = False,
    executor: ExecutorLike = None,
    check_interior: bool = True,
    progress: ProgressLike = None,
    n_random_starts: int = 3,
    seed: int = 0,
    interior_maxiter: int = 60,
    method: str = "batched",
) -> list[WorstCaseResult]:
    """:func:`worst_case_decoupling` for several configurations (n, 3) in one task pool.

    All ``n * 512`` corner linearisations (and then all interior searches) go through one
    :func:`~scara_drake.analysis.sweeps.map_tasks` call each, so a process pool stays busy.
    Returns one :class:`WorstCaseResult` per configuration, in order.
    """
    _as_method(method)
    e = _as_error(error)
    plant = _as_params(params, "params")
    configs = _as_configs(configurations, plant)
    freqs = _as_freqs(freq_hz, "freq_hz")
    model = plant if model_params is None else _as_params(model_params, "model_params")
    ij = _as_input_joint(input_joint)
    if isinstance(n_random_starts, bool) or int(n_random_starts) != n_random_starts \
            or n_random_starts < 0:
        raise ValueError(f"n_random_starts must be a non-negative integer, got {n_random_starts!r}")
    if isinstance(interior_maxiter, bool) or int(interior_maxiter) != interior_maxiter \
            or interior_maxiter < 1:
        raise ValueError(f"interior_maxiter must be a positive integer, got {interior_maxiter!r}")
    flex = _flex_frf(flexible, plant, freqs)
    pair_all, fidx_all = _sweep(configs, plant, model, e, freqs, flex, executor, progress,
                                method=method)
    corners = corner_signs()
    inputs = [ij] if ij is not None else [0, 1, 2]
    rng = np.random.default_rng(seed)
    partial = []
    interior_tasks: list[list[_InteriorTask]] = []
    for c, qv in enumerate(configs):
        pair, fidx = pair_all[c], fidx_all[c]                         # [512, j, i]
        per_input = pair.min(axis=1)                                  # [512, i]
        margins = _select_margin(per_input, ij)
        k = int(np.argmin(margins))
        i_star = inputs[int(np.argmin(per_input[k, inputs]))]
        j_star = int(np.argmin(pair[k, :, i_star]))
        f_star = float(freqs[fidx[k, j_star, i_star]])
        partial.append((qv, per_input, margins, k, f_star))
        interior_tasks.append(
            _interior_tasks(qv, pair, fidx, inputs, plant, model, e, freqs, flex, rng,
                            int(n_random_starts), int(interior_maxiter), method)
            if check_interior and e > 0.0 else [])
    flat = [t for tasks in interior_tasks for t in tasks]
    flat_res = map_tasks(_interior_task, flat, executor=executor, chunksize=1,
                         progress=progress, label="interior",
                         task_seconds=_interior_seconds(method, interior_maxiter)) \
        if flat else []

    results = []
    pos = 0
    for c, (qv, per_input, margins, k, f_star) in enumerate(partial):
        n_t = len(interior_tasks[c])
        results.append(_result(e, qv, freqs, ij, corners[k], margins, per_input, k, f_star,
                               plant, model, flexible, flat_res[pos:pos + n_t]))
        pos += n_t
    return results


def _interior_tasks(qv: np.ndarray, pair: np.ndarray, fidx: np.ndarray, inputs: list[int],
                    plant: ScaraParameters, model: ScaraParameters, e: float,
                    freqs: np.ndarray, flex: np.ndarray | None, rng: np.random.Generator,
                    n_random_starts: int, maxiter: int, method: str) -> list[_InteriorTask]:
    """The interior searches of one configuration: per (output j, input i) pair, from the
    pair's worst corner and ``n_random_starts`` random points of the error box."""
    corners = corner_signs()
    tasks = []
    for i in inputs:
        for j in range(3):
            if j == i:
                continue
            kc = int(np.argmin(pair[:, j, i]))
            fi = int(fidx[kc, j, i])
            fl = None if flex is None else flex[[fi]]
            starts = [corners[kc]] + [rng.uniform(-1.0, 1.0, len(INERTIAL_FIELDS))
                                      for _ in range(n_random_starts)]
            tasks += [_InteriorTask(qv, plant, model, e, (j, i), float(freqs[fi]), fl,
                                    x0, maxiter, method)
                      for x0 in starts]
    return tasks


def _result(e: float, qv: np.ndarray, freqs: np.ndarray, ij: int | None, signs: np.ndarray,
            margins: np.ndarray, per_input: np.ndarray, k: int, f_star: float,
            plant: ScaraParameters, model: ScaraParameters, flexible: Any,
            res: list[tuple[float, np.ndarray]]) -> WorstCaseResult:
    """One configuration's :class:`WorstCaseResult` from its worst corner ``k`` and the
    results ``res`` of its interior searches (empty if none ran)."""
    frf = decoupled_frf(qv, freqs, plant_params=plant, model_params=model.perturbed(e, signs),
                        flexible=flexible)
    g = frf[int(np.argmin(np.abs(freqs - f_star)))]
    with np.errstate(divide="ignore"):
        gains_db = 20.0 * np.log10(np.abs(g))
        vel_db = 20.0 * np.log10(np.abs(g) * 2.0 * np.pi * f_star)
    interior_margin = interior_signs = interior_worse = None
    if res:
        best = int(np.argmin([r[0] for r in res]))
        interior_margin = float(res[best][0])
        interior_signs = res[best][1]
        interior_worse = bool(interior_margin < float(margins[k]) - _INTERIOR_TOL_DB)
    return WorstCaseResult(
        error=e, q=qv.copy(), freqs_hz=freqs, input_joint=ij, signs=signs,
        margin_db=float(margins[k]), per_input_margin_db=per_input[k].copy(),
        all_margins_db=margins, all_per_input_margins_db=per_input,
        gains_freq_hz=f_star, gains_db=gains_db, velocity_gains_db=vel_db, frf=frf,
        interior_margin_db=interior_margin, interior_signs=interior_signs,
        interior_worse=interior_worse, interior_evaluations=len(res))

