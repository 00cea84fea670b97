"""Beyond App. G: the worst model-error corner found in the time domain.

:func:`time_domain_worst_case` simulates a motion with the decoupler's model at every sign
corner of the error box (App. G's 512 corners, Tables G.1 / G.2 searched them in the
frequency domain) and returns a :class:`TimeDomainWorstCase`: the worst corner per joint and
how the frequency-domain worst corner ranks.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..analysis import decoupling as dec
from ..analysis.sweeps import map_tasks
from ..arm import Arm
from ..batched import _error_fraction, simulate_corners, unsupported
from ..constants import APP_G_ERROR
from ..diagrams import ClosedLoopOptions, build_closed_loop
from ..parameters import REVOLUTE_JOINTS, ScaraParameters
from ..simulation import simulate
from ..trajectory import motion_end, resolve_motion
from ._corner_choice import _PATH_POINTS, _choose_corners
from ._worst_case_result import TimeDomainWorstCase
from .arm_worst_case import arm_time_domain_worst_case


@dataclass(frozen=True)
class _CornerRun:
    """One simulation of :func:`time_domain_worst_case` (picklable: plain values)."""

    motion: Any
    outer_loop: str
    gains: Any
    plant_params: ScaraParameters
    model_params: ScaraParameters
    duration: float | None
    options: dict[str, Any]


def _run_corner(task: _CornerRun) -> tuple[np.ndarray, str, str | None, float | None]:
    """Worker: (max |e| per joint [rad], status reason, joint, time) of one corner's run."""
    cl = build_closed_loop(outer_loop=task.outer_loop, motion=task.motion, gains=task.gains,
                           plant_params=task.plant_params, model_params=task.model_params,
                           fused=True, **task.options)
    r = simulate(cl, task.duration)
    e = np.max(np.abs(r.error), axis=0) if r.t.size else np.zeros(3)
    return e, r.status.reason, r.status.joint, r.status.time


def _path(m: Any) -> np.ndarray:
    t0 = float(getattr(m, "t_start", 0.0))
    t1 = motion_end(m)
    q = np.asarray(m.evaluate(np.linspace(t0, t1, _PATH_POINTS))[0], dtype=float)
    return q.reshape(-1, 3)


def _use_batched(batched: bool | None, executor: Any, outer_loop: str, gains: Any,
                 options: dict[str, Any]) -> bool:
    """Whether :func:`time_domain_worst_case` takes the batched route (see ``batched``)."""
    if batched is not None and not isinstance(batched, bool | np.bool_):
        raise ValueError(f"batched must be None, True or False, got {batched!r}")
    missing = unsupported(outer_loop, gains, **options)
    if batched and missing:
        raise ValueError(f"batched=True: the batched route does not model {missing}; use "
                         "batched=False (one Drake simulation per corner)")
    if batched is None:
        return not missing and executor is None
    return bool(batched)


def time_domain_worst_case(motion: Any, *, error: float = APP_G_ERROR,
                           outer_loop: str | None = None, executor: Any = None,
                           progress: Any = None, corners: Any = None, gains: Any = None,
                           plant_params: ScaraParameters | None = None,
                           duration: float | None = None, batched: bool | None = None,
                           **options: Any) -> TimeDomainWorstCase:
    """Simulate ``motion`` with the decoupler's model at every sign corner of ``error``
    (App. G's 512 corners, in the time domain) and find the worst per joint.

    motion: a motion number 1-8 (Fig. 6.6) or a trajectory; error: the model error fraction
    (0.07: App. G's 7 %); outer_loop: a decoupled structure (None: "observer_corrector";
    its Table I gains unless ``gains``); plant_params: the true robot (nominal), or an
    :class:`~scara_drake.arm.Arm` (any arm from a file, issue 23: motion an ArmMove, the
    corners of its uncertain parameters ranked exactly up to 21 parameters and by a stated
    local search beyond, ``method`` / ``restarts`` / ``seed``; the Drake route;
    :func:`scara_drake.studies.arm_worst_case.arm_time_domain_worst_case`).
    Every run is the full sampled-data loop of :func:`scara_drake.build_closed_loop`
    (flexible modes, quantiser, delay, DAC; the fused outer loop) for the motion plus 1 s
    (``duration``); ``options`` are :class:`scara_drake.diagrams.ClosedLoopOptions`
    fields (e.g. ``error_bound_rad``).
    corners: None (all 512), a count n (the n corners with the smallest frequency-domain
    margin along the path: a quick look, not the search), or indices into
    :func:`scara_drake.analysis.corner_signs`.
    executor, progress: as for the sweeps (:func:`scara_drake.analysis.map_tasks`): None
    runs in this process unless the job is large and worker processes are safe (then the
    shared process pool); "serial", "threads", "processes", or an Executor such as Dask's
    ``Client.get_executor()``. Progress: a callable ``(done, total)``, True, False, or None
    (a stderr line on terminals: 512 runs take minutes).
    batched: None (default) runs every corner together through
    :func:`scara_drake.batched.simulate_corners` (the same numbers as each corner's own Drake
    run: bit-identical on the corners compared in tests/test_batched.py; about 12 single
    runs' time for all 512) when it models the options and no ``executor`` is given, else one
    Drake simulation per corner; True insists on the batched route (a ValueError naming
    what it does not model), False insists on the Drake route. With the batched route,
    ``progress`` counts simulated seconds, not corners.
    """
    e = _error_fraction(error)      # numpy scalars too, as worst_case_decoupling
    if isinstance(plant_params, Arm):
        return arm_time_domain_worst_case(motion, arm=plant_params, error=e,
                                          outer_loop=outer_loop, executor=executor,
                                          progress=progress, corners=corners, gains=gains,
                                          duration=duration, batched=batched, **options)
    outer_loop = "observer_corrector" if outer_loop is None else outer_loop
    if callable(outer_loop):
        name = getattr(outer_loop, "__name__", None) or type(outer_loop).__name__
        raise ValueError(f"outer_loop {name!r}: the time-domain worst case runs the named "
                         "structures 'pd', 'pd_lowpass', 'observer_corrector' (batched, or "
                         "per corner in worker processes), not a wiring function; simulate "
                         "its corners with build_closed_loop(outer_loop=..., model_params="
                         "plant.perturbed(error, signs)) and simulate")
    if outer_loop not in ("pd", "pd_lowpass", "observer_corrector"):
        raise ValueError(f"outer_loop must be a decoupled structure ('pd', 'pd_lowpass', "
                         f"'observer_corrector'): the model error is the decoupler's; got "
                         f"{outer_loop!r}")
    unknown = set(options) - set(ClosedLoopOptions.__dataclass_fields__) | (
        set(options) & {"log"})
    if unknown:
        raise ValueError(f"unknown or fixed closed-loop option(s) {sorted(unknown)}")
    period = ClosedLoopOptions(**options).period   # bad values fail here, not in a worker
    m = resolve_motion(motion, time_grid=period)   # a number: on the loop's own grid
    plant = ScaraParameters.nominal() if plant_params is None else plant_params
    if not isinstance(plant, ScaraParameters):
        raise ValueError(f"plant_params must be a ScaraParameters, got {type(plant).__name__}")
    all_signs = dec.corner_signs()
    freq_margins = dec.corner_margins_db(e, _path(m), params=plant).min(axis=0)   # (512,)
    order = np.argsort(freq_margins, kind="stable")
    idx = _choose_corners(corners, order)
    dur = None if duration is None else float(duration)
    tasks = [_CornerRun(m, outer_loop, gains, plant, plant.perturbed(e, all_signs[k]), dur,
                        dict(options)) for k in idx]
    span = motion_end(m) + 1.0 if dur is None else dur
    t0 = time.perf_counter()
    if _use_batched(batched, executor, outer_loop, gains, options):
        runs = simulate_corners(m, all_signs[idx], error=e, outer_loop=outer_loop, gains=gains,
                                plant_params=plant, duration=dur, progress=progress,
                                **options)
        out = [runs.run(k) for k in range(len(idx))]
    else:
        out = map_tasks(_run_corner, tasks, executor=executor, progress=progress,
                        label="time-domain worst case", task_seconds=0.15 + span / 15.0)
    wall = time.perf_counter() - t0
    errs = np.array([o[0] for o in out]).reshape(len(tasks), 3)
    reasons = tuple(o[1] for o in out)
    f_corner = int(order[0])
    res_max, res_signs, res_status, same, rank = {}, {}, {}, {}, {}
    for j, name in enumerate(REVOLUTE_JOINTS):
        k = int(np.argmax(errs[:, j]))
        res_max[name] = float(errs[k, j])
        res_signs[name] = all_signs[idx[k]].copy()
        res_status[name] = reasons[k]
        same[name] = bool(idx[k] == f_corner)
        pos = np.nonzero(idx == f_corner)[0]
        rank[name] = None if pos.size == 0 else int(np.sum(errs[:, j] > errs[pos[0], j])) + 1
    return TimeDomainWorstCase(
        motion=motion if isinstance(motion, int) else m, error=e, outer_loop=outer_loop,
        corners=idx, corner_max_error_rad=errs, corner_status=reasons,
        corner_frequency_margin_db=freq_margins[idx],
        max_error_rad=res_max, signs=res_signs, status=res_status,
        safety_stopped=int(sum(r != "completed" for r in reasons)),
        frequency_signs=all_signs[f_corner].copy(),
        frequency_margin_db=float(freq_margins[f_corner]),
        frequency_is_time_worst=same, frequency_rank=rank, wall_time_s=wall)
