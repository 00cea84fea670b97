"""How far to trust the twin: the fit's posterior covariance and prediction intervals.

A point prediction per target does not say how far to trust it. What the fit knows of
its own uncertainty (docs/calibration.md, "How far to trust a prediction"):

* :func:`posterior_covariance`: the covariance C of the fitted effects' coordinates at
  given values, recomputed as :func:`.fit.fit` computes it at its solution (the same
  forward Jacobian of the fitted targets' log ratios, the prior's rows, s^2 = 2 cost /
  (m - p) with p = tr(H)), without another fit; and s^2 itself, the fitted targets'
  residual variance.
* :func:`predict`: per target our value and the standard deviation of its log (of
  ours + 50 ms for a settling time, :func:`.targets.residual`'s floor),
  sigma^2 = j C j^T + s^2: j the target's forward Jacobian (the fit's steps), j C j^T the
  part of the effects' uncertainty, s^2 what the family of effects leaves unexplained per
  target (assumed the same for a target the fit did not see). A report number r lies
  inside the interval of level P when |log(r / ours)| <= z_P sigma (z_P the normal
  quantile, 1.96 at 95 %).
* :func:`twin_prediction`: the shipped twin's prediction of the held-out targets, read from
  ``twin_prediction.toml`` (``scripts/predict_twin.py`` writes it: 2 x 17 runs of the
  fitted and held-out experiments); :func:`write_prediction` writes such a file.

The linearisation is the fit's own: a settling time moves in whole servo periods and a
friction level can switch a joint between sticking and not, so j is a secant over the
fit's 3 % step, not a derivative.
"""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .effects import EFFECTS, check_available
from .fit import (
    _DOF_TOL,
    _check_bounds,
    _coordinate_box,
    _coordinate_covariance,
    _effective_parameters,
    _forward_jacobian,
    _prior_coordinates,
    _prior_weight,
    _progress,
)
from .targets import (
    ALL_TARGETS,
    FIT_TARGETS,
    SETTLING_FLOOR_S,
    VALIDATION_TARGETS,
    Target,
    evaluate,
    residual,
    targets_named,
)

__all__ = ["PREDICTION_FILE", "LEVELS", "Posterior", "Prediction", "posterior_covariance",
           "posterior_of", "predict", "twin_prediction", "write_prediction"]

#: The shipped twin's prediction of the held-out targets (scripts/predict_twin.py).
PREDICTION_FILE = Path(__file__).with_name("twin_prediction.toml")

#: The interval levels a :class:`Prediction` reports, with their normal quantiles.
LEVELS: dict[float, float] = {0.68: 0.994457883209753, 0.95: 1.959963984540054}

Evaluator = Callable[[Sequence[Target], Mapping[str, float]], Mapping[str, float]]


@dataclass(frozen=True)
class Posterior:
    """The fit's posterior at ``values``: ``covariance`` of the effects' fit coordinates
    (log(value / start) for a log effect, the value for a linear one; rows and columns of
    an effect the targets do not determine are infinite), the targets' residual variance
    ``residual_variance`` (s^2), the effective number of parameters p and the targets'
    part of the cost; ``fixed`` the values of effects held, not fitted (:func:`predict`
    evaluates at them too)."""

    effects: tuple[str, ...]
    values: dict[str, float]
    covariance: np.ndarray
    residual_variance: float
    effective_parameters: float
    cost: float
    n_targets: int
    prior_weight: float
    diff_step: float
    fixed: dict[str, float] = field(default_factory=dict)

    @property
    def standard_errors(self) -> dict[str, float]:
        """Per effect in its own unit, as :attr:`.fit.FitResult.standard_errors`."""
        se = np.sqrt(np.diagonal(self.covariance))
        return {n: float(abs(self.values[n]) * se[k] if EFFECTS[n].log else se[k])
                for k, n in enumerate(self.effects)}


def _coordinates(names: Sequence[str], values: Mapping[str, float], diff_step: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """x of ``values`` in the fit coordinates, with the box and steps of :func:`.fit.fit`;
    a value outside its physical bounds is a ValueError naming it."""
    if not (isinstance(diff_step, int | float) and not isinstance(diff_step, bool)
            and math.isfinite(diff_step) and diff_step > 0):
        raise ValueError(f"diff_step must be a finite positive step, got {diff_step!r}")
    missing = [n for n in names if n not in values]
    if missing:
        raise ValueError(f"values give no value for {missing}")
    bnd = _check_bounds(names, None)
    x = []
    for n in names:
        v = values[n]
        if isinstance(v, bool) or not isinstance(v, int | float | np.floating) \
                or not (math.isfinite(v) and bnd[n][0] <= v <= bnd[n][1]):
            raise ValueError(f"value of {n!r} = {v!r} outside its physical bounds "
                             f"{list(bnd[n])}")
        x.append(EFFECTS[n].to_coord(float(v)))
    lb, ub, steps = _coordinate_box(names, bnd, float(diff_step))
    return np.array(x), lb, ub, steps


def _log_values(tg: Sequence[Target], ev: Evaluator, names: Sequence[str],
                fixed: Mapping[str, float], first: dict[str, float]
                ) -> Callable[[np.ndarray], np.ndarray]:
    """x -> the targets' log ratios (:func:`.targets.residual`) at the fit coordinates x;
    ``first`` receives our values of the first call (the point itself)."""
    def fun(x: np.ndarray) -> np.ndarray:
        v = dict(fixed)
        v.update({n: EFFECTS[n].from_coord(float(xi)) for n, xi in zip(names, x, strict=True)})
        ours = ev(tg, v)
        if not first:
            first.update({t.name: float(ours[t.name]) for t in tg})
        return np.array([residual(t, ours[t.name]) for t in tg])
    return fun


def _jacobian_of(fun: Callable[[np.ndarray], np.ndarray], x: np.ndarray, lb: np.ndarray,
                 ub: np.ndarray, steps: np.ndarray, say: Callable[[str], None], what: str
                 ) -> tuple[np.ndarray, np.ndarray]:
    count = [0]

    def counted(xk: np.ndarray) -> np.ndarray:
        count[0] += 1
        say(f"{what}: run {count[0]} of {len(x) + 1}")
        return fun(xk)

    r0 = counted(x)
    return r0, _forward_jacobian(counted, x, r0, steps, lb, ub)


def posterior_covariance(values: Mapping[str, float], *,
                         targets: Iterable[str | Target] = FIT_TARGETS,
                         effects: Sequence[str] | None = None,
                         prior_weight: float = 0.0, prior: Mapping[str, float] | None = None,
                         diff_step: float = 0.03, progress: bool | None = None,
                         evaluator: Evaluator | None = None) -> Posterior:
    """The fit's posterior covariance at ``values`` (effect -> value; ``effects`` the fitted
    ones, default every key of ``values``), as :func:`.fit.fit` computes it at its solution
    with the same ``targets``, ``prior_weight``, ``prior`` and ``diff_step``: len(effects)
    + 1 evaluations of the targets. ValueError names an unknown effect or target, a value
    outside its physical bounds, a bad weight or step."""
    names = list(values) if effects is None else list(effects)
    if not names:
        raise ValueError("posterior_covariance needs at least one effect")
    check_available(names)
    fixed = {k: float(v) for k, v in values.items() if k not in names}
    check_available(list(fixed))
    w = _prior_weight(prior_weight)
    tg = targets_named(targets)
    if not tg:
        raise ValueError("posterior_covariance needs at least one target")
    x, lb, ub, steps = _coordinates(names, values, diff_step)
    _, scale = _prior_coordinates(names, prior)     # checks the prior's centre too
    ev = evaluate if evaluator is None else evaluator
    r, J = _jacobian_of(_log_values(tg, ev, names, fixed, {}), x, lb, ub, steps,
                        _progress(progress), "posterior")
    m = len(tg)
    Js = np.vstack([J, math.sqrt(w) * np.diag(1.0 / scale)])   # w = 0: rows of zeros
    p = _effective_parameters(J, Js) if w else float(len(names))
    cost = 0.5 * float(r @ r)
    s2 = 2 * cost / (m - p) if m - p > _DOF_TOL else 1.0
    return Posterior(effects=tuple(names),
                     values={n: float(values[n]) for n in names},
                     covariance=_coordinate_covariance(Js, s2), residual_variance=s2,
                     effective_parameters=p, cost=cost, n_targets=m, prior_weight=w,
                     diff_step=float(diff_step), fixed=fixed)


@dataclass(frozen=True)
class Prediction:
    """Per target: the report's number, ours, the standard deviation of log(ours) from the
    effects' uncertainty (``sigma_effects``) and in all (``sigma``, with the residual
    scale s), and ``residual`` log(ours / report) (:func:`.targets.residual`)."""

    targets: tuple[Target, ...]
    ours: dict[str, float]
    residual: dict[str, float]
    sigma_effects: dict[str, float]
    sigma: dict[str, float]
    residual_scale: float

    def _valid(self, name: str) -> bool:
        """Ours is a value :func:`.targets.residual` takes as it is: finite and positive,
        or at least 0 for a settling time (0: settled at the stop, on ours + 50 ms)."""
        o = self.ours[name]
        low_ok = o >= 0 if self._target(name).is_settling else o > 0
        return math.isfinite(o) and low_ok and math.isfinite(self.sigma[name])

    def interval(self, name: str, level: float = 0.95) -> tuple[float, float] | None:
        """The interval of ``level`` (:data:`LEVELS`) around ours for target ``name``, in
        its unit (a settling time's on ours + 50 ms, its lower end at least 0); None when
        ours is not finite (a run that never settled), not positive (at least 0 for a
        settling time) or sigma is infinite."""
        z = _z(level)
        t = self._target(name)
        if not self._valid(name):
            return None
        floor = SETTLING_FLOOR_S if t.is_settling else 0.0
        k = math.exp(z * self.sigma[name])
        base = self.ours[name] + floor
        return (max(base / k - floor, 0.0), base * k - floor)

    def inside(self, level: float = 0.95) -> dict[str, bool]:
        """Target -> whether the report's number lies inside its interval of ``level``."""
        z = _z(level)
        return {t.name: self._valid(t.name)
                and abs(self.residual[t.name]) <= z * self.sigma[t.name]
                for t in self.targets}

    def count_inside(self, level: float = 0.95) -> int:
        return sum(self.inside(level).values())

    def secant_dominated(self) -> tuple[str, ...]:
        """The targets whose effects' part of sigma exceeds the residual scale s: their
        secant over the fit's step jumps (a settling time moving by whole servo periods, a
        joint switching between sticking and slipping), so the interval is no linear
        prediction there (the shipped twin's m7 shoulder settling: 0 to 4259 s at 95 %).
        A target moved by an effect the fitted targets leave open is not among them
        (:meth:`undetermined`)."""
        return tuple(t.name for t in self.targets
                     if self.residual_scale < self.sigma_effects[t.name] < math.inf)

    def undetermined(self) -> tuple[str, ...]:
        """The targets whose Jacobian row touches an effect the fitted targets leave open
        (its variance infinite, no prior to hold it): no interval (:meth:`interval` is
        None). The shipped twin's prior holds every effect: none."""
        return tuple(t.name for t in self.targets if math.isinf(self.sigma_effects[t.name]))

    def table(self) -> list[list[Any]]:
        """Rows [target, report, ours, sigma (log), 95 % low, 95 % high, inside 68 %,
        inside 95 %]."""
        i68, i95 = self.inside(0.68), self.inside(0.95)
        rows = []
        for t in self.targets:
            iv = self.interval(t.name)              # 95 %
            rows.append([t.name, t.report, self.ours[t.name], self.sigma[t.name],
                         None if iv is None else iv[0], None if iv is None else iv[1],
                         i68[t.name], i95[t.name]])
        return rows

    def _target(self, name: str) -> Target:
        for t in self.targets:
            if t.name == name:
                return t
        raise ValueError(f"unknown target {name!r}; this prediction holds "
                         f"{[t.name for t in self.targets]}")


def _z(level: float) -> float:
    if level not in LEVELS:
        raise ValueError(f"level must be one of {sorted(LEVELS)}, got {level!r}")
    return LEVELS[level]


def _prediction(tg: Sequence[Target], ours_in: Mapping[str, float], r: np.ndarray,
                J: np.ndarray, post: Posterior) -> Prediction:
    C = post.covariance
    free = ~np.isfinite(np.diagonal(C))          # effects the fitted targets leave open
    Ck = C[np.ix_(~free, ~free)]
    s2 = post.residual_variance
    ours, res, se, sg = {}, {}, {}, {}
    for k, t in enumerate(tg):
        j = J[k]
        jk = j[~free]
        var = math.inf if np.any(j[free] != 0.0) else max(float(jk @ Ck @ jk), 0.0)
        res[t.name] = float(r[k])
        ours[t.name] = float(ours_in[t.name])
        se[t.name] = math.sqrt(var)
        sg[t.name] = math.sqrt(var + s2)
    return Prediction(targets=tuple(tg), ours=ours, residual=res, sigma_effects=se,
                      sigma=sg, residual_scale=math.sqrt(s2))


def predict(targets: Iterable[str | Target] = VALIDATION_TARGETS, *, posterior: Posterior,
            progress: bool | None = None, evaluator: Evaluator | None = None
            ) -> tuple[Prediction, np.ndarray]:
    """The prediction of ``targets`` at ``posterior``'s values with its covariance and
    residual scale (module docstring): len(effects) + 1 evaluations of the targets, with
    the fit's steps, the posterior's held effects at their values. Returns the
    :class:`Prediction` and the targets' Jacobian J (targets x effects, fit coordinates),
    which :func:`write_prediction` stores."""
    tg = targets_named(targets)
    if not tg:
        raise ValueError("predict needs at least one target")
    names = list(posterior.effects)
    x, lb, ub, steps = _coordinates(names, posterior.values, posterior.diff_step)
    ev = evaluate if evaluator is None else evaluator
    ours: dict[str, float] = {}
    r, J = _jacobian_of(_log_values(tg, ev, names, posterior.fixed, ours), x, lb, ub, steps,
                        _progress(progress), "predict")
    return _prediction(tg, ours, r, J, posterior), J


def write_prediction(path: str | Path, posterior: Posterior, prediction: Prediction,
                     jacobian: np.ndarray, info: Mapping[str, str]) -> None:
    """Write a posterior, and per target of ``prediction`` ours, its log ratio and its
    Jacobian row (``jacobian``, as :func:`predict` returns it), as TOML."""
    targets = prediction.targets
    J = np.asarray(jacobian, dtype=float)
    if J.shape != (len(targets), len(posterior.effects)):
        raise ValueError(f"jacobian must be {len(targets)} x {len(posterior.effects)} "
                         f"(targets x effects), got {J.shape}")

    def num(x: float) -> str:        # Python's repr of inf, -inf and nan is TOML's too
        return repr(float(x))

    def arr(v: Iterable[float]) -> str:
        return "[" + ", ".join(num(x) for x in v) + "]"

    lines = ["# The shipped twin's prediction of the held-out targets "
             "(scripts/predict_twin.py)", "[info]"]
    lines += [f"{k} = {json.dumps(str(v), ensure_ascii=False)}" for k, v in info.items()]
    lines += ["[posterior]",
              f"effects = {json.dumps(list(posterior.effects))}",
              f"values = {arr(posterior.values[n] for n in posterior.effects)}",
              f"residual_variance = {posterior.residual_variance!r}",
              f"effective_parameters = {posterior.effective_parameters!r}",
              f"cost = {posterior.cost!r}", f"n_targets = {posterior.n_targets}",
              f"prior_weight = {posterior.prior_weight!r}",
              f"diff_step = {posterior.diff_step!r}",
              *([f"fixed_effects = {json.dumps(list(posterior.fixed))}",
                 f"fixed_values = {arr(posterior.fixed.values())}"] if posterior.fixed else []),
              "covariance = [" + ", ".join(arr(row) for row in posterior.covariance) + "]"]
    for k, t in enumerate(targets):
        lines += [f"[targets.{json.dumps(t.name)}]", f"report = {num(t.report)}",
                  f"unit = {json.dumps(t.unit)}", f"experiment = {json.dumps(t.experiment)}",
                  f"key = {json.dumps(t.key)}", f"ours = {num(prediction.ours[t.name])}",
                  f"residual = {prediction.residual[t.name]!r}", f"jacobian = {arr(J[k])}"]
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


def twin_prediction(path: str | Path = PREDICTION_FILE) -> Prediction:
    """The prediction a file of :func:`write_prediction` holds (default the shipped twin's
    of :data:`.targets.VALIDATION_TARGETS`), without a run."""
    data = _read(path)
    tg = tuple(Target(name, float(row["report"]), row["unit"], row["experiment"], row["key"])
               for name, row in data["targets"].items())
    stale = [t.name for t in tg if t.name in ALL_TARGETS and ALL_TARGETS[t.name] != t]
    if stale:
        raise ValueError(f"{path}: the targets {stale} differ from calibration's (a report "
                         f"number or experiment changed since the file was written): rerun "
                         f"scripts/predict_twin.py")
    rows = [data["targets"][t.name] for t in tg]
    return _prediction(tg, {t.name: float(row["ours"]) for t, row in zip(tg, rows, strict=True)},
                       np.array([float(row["residual"]) for row in rows]),
                       np.array([row["jacobian"] for row in rows], dtype=float),
                       posterior_of(path))


def _read(path: str | Path) -> dict[str, Any]:
    data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    for key in ("posterior", "targets"):
        if key not in data:
            raise ValueError(f"{path}: missing table [{key}]")
    return data


def posterior_of(path: str | Path = PREDICTION_FILE) -> Posterior:
    """The :class:`Posterior` a prediction file holds (default the shipped twin's)."""
    p = _read(path)["posterior"]
    names = tuple(p["effects"])
    return Posterior(effects=names, values=dict(zip(names, p["values"], strict=True)),
                     covariance=np.array(p["covariance"], dtype=float),
                     residual_variance=float(p["residual_variance"]),
                     effective_parameters=float(p["effective_parameters"]),
                     cost=float(p["cost"]), n_targets=int(p["n_targets"]),
                     prior_weight=float(p["prior_weight"]), diff_step=float(p["diff_step"]),
                     fixed={n: float(v) for n, v in zip(p.get("fixed_effects", []),
                                                         p.get("fixed_values", []), strict=True)})
