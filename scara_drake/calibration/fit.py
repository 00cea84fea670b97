"""The twin's fit: scipy.optimize.least_squares on log(ours / report), bounded effects.

:func:`fit` varies the chosen effects (:mod:`.effects`) in their coordinates (log of the
value over its start for scale parameters) within their physical bounds, and minimises the
sum of squared log-ratios ours / report of the targets. Standard errors come from the
Jacobian at the solution: cov = s^2 (J^T J)^-1 with s^2 = 2 cost / (m - n) (the sum of
squared log-ratios over m targets less n parameters; s^2 = 1 when m <= n), mapped to the
values by the coordinate's derivative. An
effect the targets leave undetermined (a part in the null space of J: fewer targets than
effects, or friction against Table I's linear analysis alone) gets an infinite standard
error.

The Jacobian is a forward difference with an absolute step per coordinate (``diff_step``:
3 % of the value for a log coordinate, 3 % of the physical range for a linear one; backward
at an upper bound). scipy's own ``diff_step`` is relative to the coordinate, which is 0 at
every log effect's start: a step of 1e-8 there, which sees nothing of targets printed in
whole counts. A start on a bound is moved inside by one such step (:func:`_off_the_bounds`).

A prior (``prior_weight`` w > 0; the regularised, maximum a posteriori fit of a
system-identification engineer whose targets do not determine every effect): one extra
residual per effect, sqrt(w) (x - x_prior) / (its physical coordinate range), with x_prior
the coordinate of ``prior`` (default: each effect's documented start, the report's value).
It is a Gaussian prior of standard deviation s range / sqrt(w) per coordinate, s being the
targets' residual scale (below): the weight is relative to the targets' noise, as in any
ridge / maximum a posteriori least-squares fit. w = 1 lets an effect move its whole range
for half a unit of cost (0.5 w ((x - x_prior) / range)^2), w = 100 a tenth of its range.
The result's ``cost`` stays the targets' alone (comparable across weights); ``prior_cost``
is the prior's part. The standard errors then come from the stacked Jacobian J (targets
and prior rows): cov = s^2 (J^T J)^-1, the posterior covariance of that prior, with s^2 =
2 cost / (m - p) of the targets alone, where p = tr(H) is the fit's effective number of
parameters, the trace of the hat matrix H = J_t (J^T J)^-1 J_t^T of the targets' rows J_t
(``effective_parameters``; m - p is a penalised least-squares fit's residual degrees of
freedom, as in ridge regression and smoothing splines). Without a prior p = n; with one
p < min(m, n), the prior holding part of every direction. Counting all n would take the
prior's share of the fit for the targets' and overstate s^2 by (m - p) / (m - n) (every
standard error by its square root). An effect the targets do not determine gets the
prior's finite width, s range / sqrt(w), instead of an infinite error; m <= n is then no
special case (m - p > 0).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .effects import EFFECTS, OPTIONAL_EFFECTS, check_available
from .targets import FIT_TARGETS, Target, evaluate, residual, targets_named

__all__ = ["DEFAULT_FIT_EFFECTS", "FitResult", "fit", "residual_table"]

#: The effects fitted by default: Ktau2dac, plant blend, first modes, joint Coulomb and
#: viscous friction (the shipped twin's 16); not the optional Stribeck peak.
DEFAULT_FIT_EFFECTS: tuple[str, ...] = tuple(k for k in EFFECTS if k not in OPTIONAL_EFFECTS)


@dataclass(frozen=True)
class FitResult:
    """Fitted values and standard errors per effect, our value and residual per target."""

    values: dict[str, float]
    standard_errors: dict[str, float]
    fixed: dict[str, float]
    targets: tuple[Target, ...]
    ours: dict[str, float]
    residuals: dict[str, float]
    n_parameters: int
    n_targets: int
    cost: float
    n_evaluations: int
    wall_time_s: float
    status: str
    #: The fitted effects' start values (after a start on a bound was moved inside).
    start: dict[str, float] = field(default_factory=dict)
    #: The prior's weight (0: none) and its part of the least-squares cost (module docstring).
    prior_weight: float = 0.0
    prior_cost: float = 0.0
    #: tr(H), the effective number of parameters behind s^2 (n without a prior; module
    #: docstring); NaN when not computed.
    effective_parameters: float = math.nan

    def table(self) -> list[list[Any]]:
        """One row per target: name, report, ours, ratio, residual."""
        return residual_table(self.targets, self.ours)


def residual_table(targets: Sequence[Target], ours: Mapping[str, float]) -> list[list[Any]]:
    """Rows [target, report, ours, ours/report, log-residual], one per target."""
    rows = []
    for t in targets:
        o = ours[t.name]
        ratio = o / t.report if t.report > 0 else math.inf
        rows.append([t.name, t.report, o, ratio, residual(t, o)])
    return rows


def _check_bounds(names: Sequence[str], bounds: Mapping[str, tuple[float, float]] | None
                  ) -> dict[str, tuple[float, float]]:
    out = {n: (EFFECTS[n].low, EFFECTS[n].high) for n in names}
    for n, b in (bounds or {}).items():
        if n not in out:
            raise ValueError(f"bounds given for {n!r}, which is not fitted ({list(names)})")
        lo, hi = (float(x) for x in b)
        if not (math.isfinite(lo) and math.isfinite(hi)) or not lo < hi:
            raise ValueError(f"bounds of {n!r} must be finite with low < high, got {b!r}")
        e = EFFECTS[n]
        if lo < e.low or hi > e.high:
            raise ValueError(f"bounds of {n!r} {b!r} leave the physical range "
                             f"[{e.low}, {e.high}] ({e.source})")
        out[n] = (lo, hi)
    return out


def _progress(enabled: bool | None) -> Callable[[str], None]:
    on = sys.stderr.isatty() if enabled is None else bool(enabled)
    return (lambda s: print(s, file=sys.stderr, flush=True)) if on else (lambda s: None)


def _normal_eigen(J: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Eigenvalues w and vectors V of J^T J and the mask of those above its rounding (J's
    numerical range); None when the decomposition fails."""
    try:
        w, V = np.linalg.eigh(J.T @ J)
    except np.linalg.LinAlgError:
        return None
    return w, V, w > max(float(w.max(initial=0.0)), 0.0) * J.shape[1] * np.finfo(float).eps


def _coordinate_covariance(J: np.ndarray, s2: float) -> np.ndarray:
    """s^2 (J^T J)^-1 over J's numerical range; the rows and columns of a coordinate with a
    part in J's null space, which the targets do not determine, are infinite (a
    pseudo-inverse would give it a variance of 0)."""
    eig = _normal_eigen(J)
    if eig is None:
        return np.full((J.shape[1], J.shape[1]), math.inf)
    w, V, keep = eig
    cov = s2 * (V[:, keep] / w[keep]) @ V[:, keep].T
    free = (np.abs(V[:, ~keep]) > 1e-9).any(axis=1)
    cov[free, :] = math.inf
    cov[:, free] = math.inf
    return cov


def _coordinate_errors(J: np.ndarray, s2: float) -> np.ndarray:
    """sqrt(diag(s^2 (J^T J)^-1)) over J's numerical range; infinite for a coordinate with a
    part in J's null space (:func:`_coordinate_covariance`)."""
    return np.sqrt(np.diagonal(_coordinate_covariance(J, s2)).copy())


#: Residual degrees of freedom m - p at or below this are none: s^2 = 1 (m <= n, no prior).
_DOF_TOL = 1e-9


def _effective_parameters(J_targets: np.ndarray, J: np.ndarray) -> float:
    """tr(H), H = J_t (J^T J)^-1 J_t^T: the targets' rows ``J_targets`` of the stacked
    Jacobian ``J`` (targets and prior rows), over J's numerical range as
    :func:`_coordinate_errors`'s."""
    eig = _normal_eigen(J)
    if eig is None:
        return float(J.shape[1])
    w, V, keep = eig
    P = J_targets @ V[:, keep]
    return float(((P ** 2).sum(axis=0) / w[keep]).sum())


def _forward_jacobian(fun: Callable[[np.ndarray], np.ndarray], x: np.ndarray, r0: np.ndarray,
                      steps: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """Forward differences with absolute ``steps``; backward where the step would leave the
    upper bound and the lower side has more room."""
    J = np.empty((len(r0), len(x)))
    for k, h in enumerate(steps):
        if x[k] + h > ub[k] and x[k] - lb[k] >= ub[k] - x[k]:
            h = -h
        xk = x.copy()
        xk[k] += h
        J[:, k] = (fun(xk) - r0) / h
    return J


def _off_the_bounds(x0: np.ndarray, steps: np.ndarray, lb: np.ndarray,
                    ub: np.ndarray) -> np.ndarray:
    """A start on a bound moved inside by one Jacobian step (at most half-way): scipy's
    trust region starts with the size of the start vector, which is 1e-10 for one effect
    starting on a bound at 0 (a Coulomb level of 0, the Stribeck fraction's 0), and the
    fit would end there."""
    mid = 0.5 * (lb + ub)
    x = np.where(x0 <= lb, np.minimum(lb + steps, mid), x0)
    return np.where(x >= ub, np.maximum(ub - steps, mid), x)


def _start_coordinates(names: Sequence[str], bnd: Mapping[str, tuple[float, float]],
                       start: Mapping[str, float] | None, diff_step: float
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The start, lower and upper bounds and Jacobian steps in the fit coordinates."""
    x0 = []
    for n in names:
        v = float((start or {}).get(n, EFFECTS[n].start))
        lo, hi = bnd[n]
        if not (math.isfinite(v) and lo <= v <= hi):
            raise ValueError(f"start of {n!r} = {v!r} outside its bounds [{lo}, {hi}]")
        x0.append(EFFECTS[n].to_coord(v))
    lb, ub, steps = _coordinate_box(names, bnd, diff_step)
    return _off_the_bounds(np.clip(np.array(x0), lb, ub), steps, lb, ub), lb, ub, steps


def _coordinate_box(names: Sequence[str], bnd: Mapping[str, tuple[float, float]],
                    diff_step: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The lower and upper bounds and the Jacobian steps in the fit coordinates: 3 % (the
    ``diff_step``) of the value for a log effect, of the physical range for a linear one."""
    cb = [sorted((EFFECTS[n].to_coord(bnd[n][0]), EFFECTS[n].to_coord(bnd[n][1])))
          for n in names]
    lb, ub = np.array([c[0] for c in cb]), np.array([c[1] for c in cb])
    steps = np.array([diff_step * (1.0 if EFFECTS[nm].log else EFFECTS[nm].high
                                   - EFFECTS[nm].low) for nm in names])
    return lb, ub, steps


def fit(targets: Iterable[str | Target] = FIT_TARGETS, *,
        effects: Sequence[str] = DEFAULT_FIT_EFFECTS,
        start: Mapping[str, float] | None = None,
        fixed: Mapping[str, float] | None = None,
        bounds: Mapping[str, tuple[float, float]] | None = None,
        max_nfev: int | None = None, diff_step: float = 0.03,
        prior_weight: float = 0.0, prior: Mapping[str, float] | None = None,
        progress: bool | None = None,
        evaluator: Callable[[Sequence[Target], Mapping[str, float]], Mapping[str, float]]
        | None = None) -> FitResult:
    """Fit ``effects`` to ``targets`` (names or Targets) by bounded least squares on log
    ratios. ``start``/``fixed``: effect values (start of the fitted ones; values of others);
    ``bounds``: narrower bounds per fitted effect (inside the physical ones); ``diff_step``:
    the Jacobian's step; ``prior_weight`` / ``prior``: a Gaussian prior on every fitted
    effect around ``prior`` (default: the documented starts; module docstring). ``evaluator``
    replaces :func:`.targets.evaluate` (tests). ValueError names unknown targets or effects,
    inverted bounds, a start or prior centre outside its bounds, a negative or non-finite
    prior weight."""
    if not (isinstance(diff_step, int | float) and math.isfinite(diff_step) and diff_step > 0):
        raise ValueError(f"diff_step must be a finite positive step, got {diff_step!r}")
    w_prior = _prior_weight(prior_weight)
    tg = targets_named(targets)
    if not tg:
        raise ValueError("fit needs at least one target")
    names = list(effects)
    check_available(names + list(fixed or {}))
    bnd = _check_bounds(names, bounds)
    x_prior, prior_scale = _prior_coordinates(names, prior)
    x0, lb, ub, steps = _start_coordinates(names, bnd, start, diff_step)
    ev = evaluate if evaluator is None else evaluator
    say, t0, count = _progress(progress), time.perf_counter(), [0]

    def values_of(x):
        v = dict(fixed or {})
        v.update({n: EFFECTS[n].from_coord(xi) for n, xi in zip(names, x, strict=True)})
        return v

    root_w = math.sqrt(w_prior)

    def fun(x):
        ours = ev(tg, values_of(x))
        r = np.array([residual(t, ours[t.name]) for t in tg])
        count[0] += 1
        say(f"fit: evaluation {count[0]}, cost {0.5 * float(r @ r):.4g}, "
            f"{time.perf_counter() - t0:.0f} s")
        if w_prior:
            r = np.concatenate([r, root_w * (np.asarray(x) - x_prior) / prior_scale])
        return r

    last: dict[str, np.ndarray] = {}

    def fun_kept(x):
        last["x"], last["r"] = np.array(x), fun(x)
        return last["r"]

    def jac(x):
        r0 = last["r"] if "x" in last and np.array_equal(last["x"], x) else fun(x)
        return _forward_jacobian(fun, np.asarray(x, dtype=float), r0, steps, lb, ub)

    from scipy.optimize import least_squares  # here: `import scara_drake` stays light

    sol = least_squares(fun_kept, x0, jac=jac, bounds=(lb, ub), method="trf",
                        max_nfev=max_nfev, x_scale=1.0)
    m, n = len(tg), len(names)
    J = sol.jac
    r_prior = sol.fun[m:]
    prior_cost = 0.5 * float(r_prior @ r_prior)
    data_cost = max(float(sol.cost) - prior_cost, 0.0)
    p = _effective_parameters(J[:m], J) if w_prior else float(n)
    s2 = 2 * data_cost / (m - p) if m - p > _DOF_TOL else 1.0
    se_x = _coordinate_errors(J, s2)
    vals = values_of(sol.x)
    se = {}
    for k, nm in enumerate(names):
        e = EFFECTS[nm]
        se[nm] = float(abs(vals[nm]) * se_x[k] if e.log else se_x[k])
    ours = ev(tg, vals)
    res = {t.name: residual(t, ours[t.name]) for t in tg}
    wall = time.perf_counter() - t0
    say(f"fit: done, {count[0] + 1} evaluations, {wall:.0f} s, status {sol.status}")
    return FitResult(values={nm: vals[nm] for nm in names}, standard_errors=se,
                     fixed=dict(fixed or {}), targets=tg, ours=ours, residuals=res,
                     n_parameters=n, n_targets=m, cost=data_cost,
                     n_evaluations=count[0] + 1, wall_time_s=wall, status=sol.message,
                     start={nm: EFFECTS[nm].from_coord(float(xi))
                            for nm, xi in zip(names, x0, strict=True)},
                     prior_weight=w_prior, prior_cost=prior_cost, effective_parameters=p)


def _prior_weight(w: Any) -> float:
    if isinstance(w, bool) or not isinstance(w, int | float | np.integer | np.floating) \
            or not (math.isfinite(w) and w >= 0):
        raise ValueError(f"prior_weight must be a finite number >= 0, got {w!r}")
    return float(w) + 0.0     # -0.0 as 0.0 (a weight printed '-0', a JSON key '-0.0')


def _prior_coordinates(names: Sequence[str], prior: Mapping[str, float] | None
                       ) -> tuple[np.ndarray, np.ndarray]:
    """The prior's centre in the fit coordinates and each coordinate's physical range."""
    prior = dict(prior or {})
    unknown = sorted(set(prior) - set(names))
    if unknown:
        raise ValueError(f"prior given for {unknown}, which is not fitted ({list(names)})")
    centre, scale = [], []
    for nm in names:
        e = EFFECTS[nm]
        v = prior.get(nm, e.start)
        ok = not isinstance(v, bool) and isinstance(v, int | float | np.integer | np.floating)
        if not (ok and math.isfinite(v) and e.low <= v <= e.high):
            raise ValueError(f"prior centre of {nm!r} = {v!r} outside its physical range "
                             f"[{e.low}, {e.high}]")
        lo, hi = e.coord_bounds
        centre.append(e.to_coord(float(v)))
        scale.append(hi - lo)
    return np.array(centre), np.array(scale)
