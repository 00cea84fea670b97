"""Multi-start fits of the twin: the fitted targets' cost surface has more than one minimum.

Many of the fitted targets are settling times that move in whole servo periods and
maxima of simulated errors, so the cost of :func:`.fit.fit` is rough: a fit from the
shipped twin stops on scipy's ``xtol`` test at the nearest local minimum
(docs/calibration.md). A system-identification engineer restarts such a fit from spread-out
points and keeps the best; :func:`fit_multistart` does that:

* :func:`random_starts`: ``n`` starts by a seeded Latin hypercube (scipy.stats.qmc) in
  each effect's fit coordinate (the log of the value over its start for scale effects,
  the value for linear ones) within its physical bounds (:mod:`.effects`), so every
  stratum of every bound is sampled once and the draw is reproducible;
* :func:`fit_multistart`: one :func:`.fit.fit` per start (and per extra start given, e.g.
  the shipped twin), on :func:`scara_drake.analysis.sweeps.map_tasks`'s executor, the
  results sorted by their cost on the targets, lowest first. The fits are independent:
  the results do not depend on the executor.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from ..analysis.sweeps import ExecutorLike, map_tasks
from .effects import EFFECTS, check_available
from .fit import DEFAULT_FIT_EFFECTS, FitResult, _check_bounds, fit
from .targets import FIT_TARGETS, Target, targets_named

__all__ = ["fit_multistart", "random_starts"]


def _count(name: str, n: Any, *, minimum: int) -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {n!r}")
    return int(n)


def random_starts(n: int, *, seed: int, effects: Sequence[str] = DEFAULT_FIT_EFFECTS,
                  around: Mapping[str, float] | None = None, spread: float = 1.0,
                  bounds: Mapping[str, tuple[float, float]] | None = None
                  ) -> list[dict[str, float]]:
    """``n`` start values of ``effects``: a Latin hypercube of seed ``seed`` in the effects'
    fit coordinates, mapped to values. Without ``around``, over each effect's whole
    range; with it (values of some effects; the others at their documented
    start), over a box of ``spread`` times each coordinate range centred there and cut to
    the bounds (``spread`` in (0, 1]: 0.25 is a quarter of the range). The range is the
    physical one, or ``bounds`` where given (narrower bounds per effect, as
    :func:`.fit.fit` takes them: its starts stay inside). ValueError names a bad count,
    seed, spread, effect, bound or centre (a centre naming no effect too)."""
    n = _count("n", n, minimum=1)
    seed = _count("seed", seed, minimum=0)
    if isinstance(spread, bool) or not isinstance(spread, int | float) \
            or not (math.isfinite(spread) and 0.0 < spread <= 1.0):
        raise ValueError(f"spread must be in (0, 1], got {spread!r}")
    names = list(dict.fromkeys(effects))
    if not names:
        raise ValueError("random_starts needs at least one effect")
    check_available(names)
    vb = _check_bounds(names, bounds)
    if around is not None:
        unknown = sorted(set(around) - set(EFFECTS))
        if unknown:
            raise ValueError(f"centre with unknown effect(s) {unknown}; choose from "
                             f"{sorted(EFFECTS)}")
    box = []
    for nm in names:
        e, (vlo, vhi) = EFFECTS[nm], vb[nm]
        lo, hi = sorted((e.to_coord(vlo), e.to_coord(vhi)))
        if around is None:
            box.append((lo, hi))
            continue
        v = _number(around.get(nm, e.start))
        if not (math.isfinite(v) and vlo <= v <= vhi):
            raise ValueError(f"centre of {nm!r} = {around.get(nm)!r} outside its bounds "
                             f"[{vlo}, {vhi}]")
        c, h = e.to_coord(v), 0.5 * spread * (hi - lo)
        box.append((max(lo, c - h), min(hi, c + h)))
    from scipy.stats import qmc  # here: `import scara_drake` stays light

    u = qmc.LatinHypercube(d=len(names), seed=seed).random(n)
    out = []
    for row in u:
        start = {}
        for k, nm in enumerate(names):
            e, (lo, hi) = EFFECTS[nm], box[k]
            x = e.from_coord(lo + row[k] * (hi - lo))
            start[nm] = min(max(x, vb[nm][0]), vb[nm][1])
        out.append(start)
    return out


def _number(x: Any) -> float:
    """``x`` as a float, NaN for what is not a real number (refused by the caller)."""
    if isinstance(x, bool) or not isinstance(x, int | float | np.integer | np.floating):
        return math.nan
    return float(x)


def _fit_task(task: tuple) -> FitResult:
    """One fit of :func:`fit_multistart` (module level: picklable for a process pool)."""
    targets, effects, start, kwargs = task
    return fit(targets, effects=effects, start=start, progress=False, **kwargs)


def fit_multistart(targets: Iterable[str | Target] = FIT_TARGETS, *, n_starts: int,
                   seed: int, effects: Sequence[str] = DEFAULT_FIT_EFFECTS,
                   around: Mapping[str, float] | None = None, spread: float = 1.0,
                   extra_starts: Sequence[Mapping[str, float]] = (),
                   executor: ExecutorLike = "serial", progress: bool | None = None,
                   **fit_kwargs: Any) -> list[FitResult]:
    """Fit ``effects`` to ``targets`` from ``n_starts`` Latin-hypercube starts of seed
    ``seed`` (:func:`random_starts`, over the whole ranges or ``spread`` around
    ``around``) and from each of ``extra_starts`` (values of some
    effects; the others at their documented start), one :func:`.fit.fit` each with
    ``fit_kwargs`` (``fixed``, ``bounds``, ``max_nfev``, ``diff_step``, ``evaluator``);
    returned sorted by cost (with ``prior_weight``: cost plus prior cost, the fits'
    objective), lowest first (ties in start order: the random starts, then the extra
    ones). ``executor``: as :func:`scara_drake.analysis.sweeps.map_tasks` (a
    process pool needs a picklable ``evaluator``); ``progress``: a counter of finished
    fits on stderr (each fit itself stays silent). ValueError for a bad count, seed,
    effect, target or extra start, and for a ``start`` keyword (this function sets each
    fit's start)."""
    if "start" in fit_kwargs:
        raise ValueError(f"fit_multistart sets fit's 'start' itself; got start="
                         f"{fit_kwargs['start']!r}")
    tg = targets_named(targets)
    names = tuple(dict.fromkeys(effects))
    n = _count("n_starts", n_starts, minimum=0)
    _count("seed", seed, minimum=0)
    check_available(names)
    bounds = fit_kwargs.get("bounds")
    vb = _check_bounds(names, bounds)
    starts = random_starts(n, seed=seed, effects=names, around=around,
                           spread=spread, bounds=bounds) if n else []
    for s in extra_starts:
        if not isinstance(s, Mapping):
            raise ValueError(f"extra_starts must hold mappings of effect values, got {s!r}")
        unknown = sorted(set(s) - set(EFFECTS))
        if unknown:
            raise ValueError(f"extra start with unknown effect(s) {unknown}")
        # refused here, before any fit runs (not when its own fit comes up, hours in)
        for k in names:
            if k in s and not (vb[k][0] <= _number(s[k]) <= vb[k][1]):
                raise ValueError(f"extra start of {k!r} = {s[k]!r} outside its bounds "
                                 f"[{vb[k][0]}, {vb[k][1]}]")
        starts.append({k: float(v) for k, v in s.items() if k in names})
    if not starts:
        raise ValueError("fit_multistart needs n_starts >= 1 or an extra start")
    tasks = [(tg, names, s, dict(fit_kwargs)) for s in starts]
    results = map_tasks(_fit_task, tasks, executor=executor, progress=progress,
                        label="multi-start fit", task_seconds=300.0)
    # by the fits' objective: the targets' cost plus a prior's part (0 without one)
    order = sorted(range(len(results)),
                   key=lambda i: (_cost_key(results[i].cost + results[i].prior_cost), i))
    return [results[i] for i in order]


def _cost_key(cost: float) -> float:
    return cost if math.isfinite(cost) else math.inf
