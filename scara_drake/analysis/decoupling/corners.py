"""The 512-corner sweeps of App. G.1: per-corner Drake tasks and the batched closed form.

The batched route evaluates the linearisation's closed form for every corner and
configuration at once (linear in the decoupler's base parameters); the per-corner route
(``method="drake"``) linearises each corner with AutoDiffXd. Tasks are picklable (numbers
only) so that :func:`scara_drake.analysis.sweeps.map_tasks` may run them on processes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ... import dynamics
from ...parameters import INERTIAL_FIELDS, ScaraParameters
from ..sweeps import ExecutorLike, ProgressLike, map_tasks
from ._checks import _as_configs, _as_error, _as_freqs, _as_input_joint, _as_params, _select_margin
from .frf import _coupled_plant, _flex_frf, _frf_stack, _get_linearizer, _pair_margins, corner_signs

_N_CORNERS = 2 ** len(INERTIAL_FIELDS)
_BLOCK = 64  # corners per sweep task


# --------------------------------------------------------------------------------------
# sweep tasks (picklable: numbers only)
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _CornerTask:
    q: np.ndarray                 # (3,)
    plant: ScaraParameters
    bps: np.ndarray               # (K, 6) decoupler models
    freqs_hz: np.ndarray          # (f,)
    flex: np.ndarray | None       # (f, 3, 3) or None


def _corner_task(task: _CornerTask) -> tuple[np.ndarray, np.ndarray]:
    """Worker: pair margins [K, 3, 3] (min over frequencies) and their frequency indices."""
    lin = _get_linearizer(task.plant)
    mats = lin.linearize(task.q, task.plant, task.bps)
    return _pair_margins(_frf_stack(mats, task.freqs_hz, task.flex))


def _corner_bps(model: ScaraParameters, error: float) -> np.ndarray:
    return np.array([model.perturbed(error, s).bps() for s in corner_signs()])


def _sweep(configs: np.ndarray, plant: ScaraParameters, model: ScaraParameters, error: float,
           freqs: np.ndarray, flex: np.ndarray | None, executor: ExecutorLike,
           progress: ProgressLike, chunksize: int | None = None,
           label: str = "corners", method: str = "batched") -> tuple[np.ndarray, np.ndarray]:
    """Pair margins [n_cfg, 512, 3, 3] and frequency indices for every config and corner."""
    bps = _corner_bps(model, error)
    if method == "batched":
        tasks = _batch_tasks(configs, plant, bps, freqs, flex, None)
        out = map_tasks(_batch_task, tasks, executor=executor, chunksize=chunksize,
                        progress=progress, label=label, task_seconds=_BATCH_TASK_S)
    else:
        tasks = [_CornerTask(np.array(c, dtype=float), plant, bps[s:s + _BLOCK], freqs, flex)
                 for c in configs for s in range(0, _N_CORNERS, _BLOCK)]
        out = map_tasks(_corner_task, tasks, executor=executor, chunksize=chunksize,
                        progress=progress, label=label, task_seconds=_CORNER_TASK_S)
    pair = np.concatenate([o[0] for o in out]).reshape(len(configs), _N_CORNERS, 3, 3)
    fidx = np.concatenate([o[1] for o in out]).reshape(len(configs), _N_CORNERS, 3, 3)
    return pair, fidx


# --------------------------------------------------------------------------------------
# batched: every corner and configuration at once, from the linearisation's closed form
# --------------------------------------------------------------------------------------
#: Linearised at rest (qd = 0, u = 0), the plant + computed-torque diagram has
#: ``A = [[0, I], [0, 0]]``, ``B = [0; M(q)^-1 M_hat(q)]``, ``q = [I 0] x`` and a torque
#: output ``tau = M_hat(q) u`` (Ct = 0: the bias terms are quadratic in qd), so
#: ``G(jw) = (G_flex(jw) - M(q)^-1 / w^2) M_hat(q)`` -- the same numbers as the per-corner
#: Drake linearisation (tests/test_hardening_scale.py checks 1e-9 dB). ``M_hat`` is linear
#: in the base parameters a1..a6 (eq. C.2): ``M_hat = sum_p a_p Y_p(q)``, so all 512
#: corners are one weighted sum of six matrices per configuration and frequency.
#: Complex entries per task (configurations x corners x frequencies x 9): about 16 MB.
_BATCH_ENTRIES = 1_000_000
#: Estimated serial seconds per task (the automatic executor's job size): a batched task
#: of about 200 configurations x 512 corners takes ~0.05 s; a Drake corner task (64
#: linearisations + FRFs) ~0.03 s.
_BATCH_TASK_S = 0.05
_CORNER_TASK_S = 0.03


@dataclass(frozen=True)
class _BatchTask:
    q: np.ndarray                 # (C, 3) configurations
    plant: ScaraParameters
    bps: np.ndarray               # (K, 6) decoupler models
    freqs_hz: np.ndarray          # (f,)
    flex: np.ndarray | None       # (f, 3, 3) or None
    input_joint: int | None       # with reduce: the margin selected as _select_margin does
    reduce: bool                  # True: margins (C, K) only (the margin map)


def _batch_tasks(configs: np.ndarray, plant: ScaraParameters, bps: np.ndarray,
                 freqs: np.ndarray, flex: np.ndarray | None, input_joint: int | None,
                 reduce: bool = False) -> list[_BatchTask]:
    per = max(1, _BATCH_ENTRIES // (bps.shape[0] * freqs.size * 9))
    return [_BatchTask(np.array(configs[s:s + per], dtype=float), plant, bps, freqs, flex,
                       input_joint, reduce) for s in range(0, len(configs), per)]


def _plant_mass_matrices(plant: ScaraParameters, q: np.ndarray) -> np.ndarray:
    """M(q) [C, 3, 3] of the Drake plant with ``plant``'s parameters (this thread's)."""
    mbp, ctx = _coupled_plant(plant)
    out = np.empty((q.shape[0], 3, 3))
    for c in range(q.shape[0]):
        mbp.SetPositions(ctx, q[c])
        out[c] = mbp.CalcMassMatrix(ctx)
    return out


def _batched_frf(q: np.ndarray, plant: ScaraParameters, bps: np.ndarray, freqs: np.ndarray,
                 flex: np.ndarray | None) -> np.ndarray:
    """G [C, K, f, 3, 3] (u -> q at rest) for configurations q (C, 3) and models bps (K, 6).

    Per configuration two stacks of small products (numpy's matmul: one product per
    configuration, whatever the batch), so a configuration's numbers do not depend on the
    task it is computed in.
    """
    return _combine(_config_terms(q, plant, freqs, flex), bps)


def _config_terms(q: np.ndarray, plant: ScaraParameters, freqs: np.ndarray,
                  flex: np.ndarray | None) -> np.ndarray:
    """W [C, 6, f, 3, 3]: the model-independent factors, ``G = sum_p a_p W[:, p]``."""
    Minv = np.linalg.inv(_plant_mass_matrices(plant, q))                      # [C, 3, 3]
    Y = np.stack([dynamics.mass_matrix(q, e) for e in np.eye(6)], axis=1)     # [C, 6, 3, 3]
    w2 = (2.0 * np.pi * freqs) ** 2
    Q = -Minv[:, None] / w2[None, :, None, None]                              # [C, f, 3, 3]
    if flex is not None:
        Q = Q + flex[None]
        Y = Y.astype(complex)
    return np.matmul(Q[:, None], Y[:, :, None])                               # [C, 6, f, 3, 3]


def _combine(W: np.ndarray, bps: np.ndarray) -> np.ndarray:
    """G [C, K, f, 3, 3] = sum_p bps[k, p] W[c, p] (one small product per configuration)."""
    C, F, K = W.shape[0], W.shape[2], bps.shape[0]
    G = np.matmul(bps.astype(W.dtype)[None], W.reshape(C, 6, F * 9))          # [C, K, f*9]
    return G.reshape(C, K, F, 3, 3)


def _corner_margins(G: np.ndarray, input_joint: int | None) -> np.ndarray:
    """The margin of every corner [C, K] (dB): as ``_select_margin(_pair_margins(G)...)``,
    computed on the ratios |G_ii|^2 / |G_ji|^2 with one logarithm per corner and input."""
    a2 = G.real ** 2 + G.imag ** 2 if np.iscomplexobj(G) else G * G           # [C, K, f, 3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        per_input = []
        for i in range(3):
            r = np.stack([a2[..., i, i] / a2[..., j, i] for j in range(3) if j != i])
            r = np.where(np.isnan(r), np.inf, r)
            per_input.append(r.min(axis=(0, 3)))                              # [C, K]
        ratio = np.stack(per_input, axis=-1)                                  # [C, K, 3]
        margin_db = 10.0 * np.log10(ratio)
    return _select_margin(margin_db, input_joint)


def _batch_task(task: _BatchTask) -> tuple[np.ndarray, ...]:
    """Worker: pair margins and frequency indices [C, K, 3, 3], or (reduce) the selected
    margin of every corner [C, K]."""
    G = _batched_frf(task.q, task.plant, task.bps, task.freqs_hz, task.flex)
    if task.reduce:
        return (_corner_margins(G, task.input_joint),)
    C, K = G.shape[:2]
    pair, idx = _pair_margins(G.reshape((C * K,) + G.shape[2:]))
    return pair.reshape(C, K, 3, 3), idx.reshape(C, K, 3, 3)


def _batched_margins(configs: np.ndarray, plant: ScaraParameters, model: ScaraParameters,
                     error: float, freqs: np.ndarray, flex: np.ndarray | None,
                     input_joint: int | None, executor: ExecutorLike, progress: ProgressLike,
                     label: str) -> np.ndarray:
    """The margin [dB] of every corner at every configuration, [n_cfg, 512] (batched)."""
    tasks = _batch_tasks(configs, plant, _corner_bps(model, error), freqs, flex, input_joint,
                         reduce=True)
    out = map_tasks(_batch_task, tasks, executor=executor, progress=progress, label=label,
                    task_seconds=_BATCH_TASK_S)
    return np.concatenate([o[0] for o in out])


def corner_margins_db(
    error: float,
    configurations: Sequence[Sequence[float]],
    *,
    freq_hz: float | Sequence[float] = 10.0,
    params: ScaraParameters | None = None,
    model_params: ScaraParameters | None = None,
    input_joint: int | str | None = None,
    flexible: Any = False,
    executor: ExecutorLike = None,
    progress: ProgressLike = None,
) -> np.ndarray:
    """The decoupling margin [dB] of all 512 sign corners at every configuration, shape
    (n, 512) (rows of :func:`corner_signs`), as :func:`worst_case_decoupling` defines it.

    Batched (the closed form of the linearisation at rest): every corner and configuration
    at once, with nothing else computed -- e.g. the worst corner along a motion's path is
    ``corner_signs()[corner_margins_db(e, path).min(axis=0).argmin()]``.
    """
    e = _as_error(error)
    plant = _as_params(params, "params")
    configs = _as_configs(configurations, plant)
    freqs = _as_freqs(freq_hz, "freq_hz")
    model = plant if model_params is None else _as_params(model_params, "model_params")
    ij = _as_input_joint(input_joint)
    flex = _flex_frf(flexible, plant, freqs)
    return _batched_margins(configs, plant, model, e, freqs, flex, ij, executor, progress,
                            "corners")


