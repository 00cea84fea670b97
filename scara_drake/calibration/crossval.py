"""Cross-validation of the twin's fit within the fitted targets: how strong a prior?

The shipped fits lowered the cost on the 27 fitted targets fit after fit while their
held-out predictions did not improve (docs/calibration.md): 16 effects are fitted past
what 27 targets determine. A system-identification engineer chooses the model's freedom by
how well a fit predicts data it did not see, *without* touching the held-out data:

* :func:`experiment_folds`: the fitted targets grouped by the experiment that computes
  them (Table I's PD row, each Table 6.4 motion, Table 6.2): a fold leaves out one whole
  experiment, as the held-out set holds out whole rows and motions;
* :func:`cross_validate`: for each prior weight (:func:`.fit.fit`'s ``prior_weight``, the
  regularisation toward the effects' documented starts) and each fold, fit the targets of
  the other folds and evaluate the left-out ones at the fitted values; the score of a
  weight is the mean squared log residual of every target predicted while left out (each
  target is left out exactly once). :attr:`CrossValidation.best_weight` is the weight
  with the lowest score.

The fits are independent and run on :func:`scara_drake.analysis.sweeps.map_tasks`'s
executor; the result does not depend on the executor.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..analysis.sweeps import ExecutorLike, map_tasks
from .effects import check_available
from .fit import DEFAULT_FIT_EFFECTS, FitResult, _prior_weight, fit
from .multistart import _cost_key
from .targets import FIT_TARGETS, Target, evaluate, residual, targets_named

__all__ = ["CrossValidation", "cross_validate", "experiment_folds"]


def experiment_folds(targets: Iterable[str | Target] = FIT_TARGETS
                     ) -> dict[str, tuple[Target, ...]]:
    """The targets grouped by :attr:`Target.experiment` (one fold per experiment), in the
    order the experiments first appear."""
    out: dict[str, list[Target]] = {}
    for t in targets_named(targets):
        out.setdefault(t.experiment, []).append(t)
    return {k: tuple(v) for k, v in out.items()}


@dataclass(frozen=True)
class CrossValidation:
    """Scores per prior weight; the fold fits and the left-out residuals behind them."""

    weights: tuple[float, ...]
    folds: tuple[str, ...]
    #: weight -> mean squared log residual of the left-out targets (all folds).
    scores: dict[float, float]
    #: weight -> target name -> its log residual when its fold was left out.
    left_out_residuals: dict[float, dict[str, float]]
    #: (weight, fold) -> the fit on the other folds' targets.
    fits: dict[tuple[float, str], FitResult]
    #: fold -> the names of its targets.
    fold_targets: dict[str, tuple[str, ...]]

    @property
    def best_weight(self) -> float:
        """The weight with the lowest score (the smaller weight on a tie)."""
        return min(self.weights, key=lambda w: (_cost_key(self.scores[w]), w))

    def table(self) -> list[list[Any]]:
        """Rows [weight, score, mean fitted cost per fold, fold with the worst prediction]."""
        rows = []
        for w in self.weights:
            worst = max(self.folds, key=lambda f: (self.fold_score(w, f), f))
            fitted = float(np.mean([self.fits[w, f].cost for f in self.folds]))
            rows.append([w, self.scores[w], fitted, worst])
        return rows

    def fold_score(self, weight: float, fold: str) -> float:
        """Mean squared log residual of ``fold``'s targets, predicted by the fit at
        ``weight`` on the other folds."""
        res = self.left_out_residuals[weight]
        return float(np.mean([res[n] ** 2 for n in self.fold_targets[fold]]))


def _named_folds(folds: Mapping[str, Sequence[str | Target]], targets: Sequence[Target]
                 ) -> dict[str, tuple[Target, ...]]:
    """``folds`` with every member (a name or a Target) resolved to the caller's target of
    that name: a fold predicts the targets being cross-validated, not the registry's
    same-named ones (calibration.targets_named), and may name targets the registry does
    not hold."""
    by_name = {t.name: t for t in targets}
    out: dict[str, tuple[Target, ...]] = {}
    for k, v in folds.items():
        if str(k) in out:
            raise ValueError(f"fold names {list(folds)} repeat {str(k)!r} as text")
        members = []
        for e in v:
            name = e.name if isinstance(e, Target) else e
            if not isinstance(name, str) or name not in by_name:
                raise ValueError(f"fold {str(k)!r} holds {name!r}, which is not among the "
                                 "targets")
            if isinstance(e, Target) and e != by_name[name]:
                raise ValueError(f"fold {str(k)!r} holds a target {name!r} other than the "
                                 f"targets' one ({e!r} against {by_name[name]!r})")
            members.append(by_name[name])
        out[str(k)] = tuple(members)
    return out


def _cv_task(task: tuple) -> tuple[FitResult, dict[str, float]]:
    """One fold fit and its left-out residuals (module level: picklable for a pool)."""
    train, left, effects, weight, kwargs = task
    ev = kwargs.get("evaluator") or evaluate
    r = fit(train, effects=effects, prior_weight=weight, progress=False, **kwargs)
    ours = ev(left, {**r.fixed, **r.values})
    return r, {t.name: residual(t, ours[t.name]) for t in left}


def cross_validate(targets: Iterable[str | Target] = FIT_TARGETS, *,
                   prior_weights: Sequence[float],
                   folds: Mapping[str, Sequence[str | Target]] | None = None,
                   effects: Sequence[str] = DEFAULT_FIT_EFFECTS,
                   executor: ExecutorLike = "serial", progress: bool | None = None,
                   evaluator: Callable[[Sequence[Target], Mapping[str, float]],
                                       Mapping[str, float]] | None = None,
                   **fit_kwargs: Any) -> CrossValidation:
    """Leave-one-fold-out cross-validation of :func:`.fit.fit` over ``prior_weights``.

    ``folds``: name -> targets (default :func:`experiment_folds` of ``targets``); they must
    partition ``targets`` (every target in exactly one fold) and be at least two. A fold's
    members are names or Targets of ``targets``, resolved by name to ``targets``' own (the
    left-out predictions are scored against the caller's report values).
    ``fit_kwargs`` go to every fit (``start``, ``prior``, ``fixed``, ``bounds``,
    ``max_nfev``, ``diff_step``); ``evaluator`` replaces :func:`.targets.evaluate` for the
    fits and the left-out predictions (a process pool needs it picklable). ValueError for
    a bad weight, fewer than two folds, folds that do not partition the targets (a target
    in two folds, in none, or not among the targets; an empty fold), an unknown effect, and
    a ``prior_weight`` keyword (this function sets it), a fold's Target other than the
    targets' of its name, and fold names that repeat as text."""
    if "prior_weight" in fit_kwargs:
        raise ValueError("cross_validate sets fit's 'prior_weight' from prior_weights; got "
                         f"prior_weight={fit_kwargs['prior_weight']!r}")
    tg = targets_named(targets)
    weights = tuple(_prior_weight(w) for w in prior_weights)
    if not weights or len(set(weights)) != len(weights):
        raise ValueError(f"prior_weights must be distinct and at least one, got "
                         f"{list(prior_weights)!r}")
    fd = experiment_folds(tg) if folds is None else _named_folds(folds, tg)
    if len(fd) < 2:
        raise ValueError(f"cross-validation needs at least two folds, got {list(fd)}")
    names = [t.name for t in tg]
    seen: dict[str, str] = {}
    for k, v in fd.items():
        if not v:
            raise ValueError(f"fold {k!r} is empty")
        for t in v:
            if t.name in seen:
                raise ValueError(f"{t.name!r} is in folds {seen[t.name]!r} and {k!r}")
            seen[t.name] = k
    missing = [n for n in names if n not in seen]
    if missing:
        raise ValueError(f"target(s) {missing} in no fold")
    effects = tuple(dict.fromkeys(effects))
    check_available(effects)
    kw = dict(fit_kwargs)
    if evaluator is not None:
        kw["evaluator"] = evaluator
    tasks, keys = [], []
    for w in weights:
        for k, left in fd.items():
            train = tuple(t for t in tg if seen[t.name] != k)
            tasks.append((train, tuple(left), effects, w, kw))
            keys.append((w, k))
    out = map_tasks(_cv_task, tasks, executor=executor, progress=progress,
                    label="cross-validation fit", task_seconds=300.0)
    fits = {key: r for key, (r, _) in zip(keys, out, strict=True)}
    left_res: dict[float, dict[str, float]] = {w: {} for w in weights}
    for (w, _), (_, res) in zip(keys, out, strict=True):
        left_res[w].update(res)
    scores = {w: float(np.mean([left_res[w][n] ** 2 for n in names])) for w in weights}
    return CrossValidation(weights=weights, folds=tuple(fd), scores=scores,
                           left_out_residuals=left_res, fits=fits,
                           fold_targets={k: tuple(t.name for t in v) for k, v in fd.items()})
