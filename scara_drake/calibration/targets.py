"""Named report numbers the twin is fitted to or judged by, and how the twin computes each.

A :class:`Target` names one printed number (``table_6_4.m5.shoulder.error``), its report
value and unit, and the *experiment* that computes it. An experiment is one public run:
``build_closed_loop(**options_for(values))`` plus :func:`scara_drake.simulate` for Table
6.4 (final gains of Table 6.1) and Table J.2 (decentralised PD of Table J.1), the
sampled-data loop analysis of :mod:`scara_drake.analysis.loops` for Table I, the twin's
amplifier Ktau2dac for Table 6.2. The residual of a target is the log of ours over the
report's; settling times get a 50 ms floor on both sides (Table 6.4 prints 1 ms for "never
left the 50-count band", and the goal's tolerance is max(50 ms, 60 %)).

:data:`FIT_TARGETS`: Table I's PD row (wd, crossover), Table 6.4 motions 1, 3, 5 (errors
and settling), Table 6.2 (measured Ktau2dac). :data:`VALIDATION_TARGETS` (held out, never
fitted): Table I's PD + lowpass and observer-corrector wd, Table 6.4 motions 4, 6, 7, 8,
Table J.2's three-link (2 rad/s) and two-link (elbow, wrist, 5 rad/s) cases.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from ..analysis.loops import (
    CONFIGURATIONS,
    decoupled_plant,
    outer_loop_controller,
    resonance_grid,
    scaled_gains,
)
from ..analysis.margins import loop_margins
from ..constants import COMPUTATION_DELAY_S
from ..diagrams import build_closed_loop
from ..gains import FINAL_GAINS, REPORT_GAINS, TABLE_I_CROSSOVER_HZ
from ..lti.hold import sampled_plant
from ..lti.model import freqs_log
from ..parameters import REVOLUTE_JOINTS
from ..settling import SETTLING_BAND_RAD, settling_start, settling_time
from ..simulation import simulate
from ..trajectory import PointToPoint, motion_end, table_j2_motion
from .effects import EFFECTS, TABLE_6_2
from .twin import dac_gain, options_for

__all__ = ["ALL_TARGETS", "FIT_TARGETS", "REPORT_TABLE_6_4", "REPORT_TABLE_J_2",
           "SETTLING_BAND_RAD", "SETTLING_FLOOR_S", "VALIDATION_TARGETS", "Target",
           "evaluate", "residual", "settling_times", "targets_named", "two_link_motion"]

SETTLING_FLOOR_S = 0.050
#: Seconds simulated after a Table 6.4 motion's reference stops: simulate()'s default 1 s
#: would cut the report's 879 ms elbow settling close, and a twin whose friction holds a
#: joint longer gets a finite (differentiable) settling time rather than "never".
SETTLE_TAIL_S = 2.0

#: Table 6.4: motion -> (max dynamic error [counts] S/E/W, settling time [ms] S/E/W).
REPORT_TABLE_6_4 = {
    1: ((137, 199, 845), (1, 1, 251)), 3: ((188, 852, 350), (1, 531, 285)),
    4: ((202, 709, 171), (14, 742, 105)), 5: ((350, 727, 479), (1, 879, 378)),
    6: ((373, 59, 362), (92, 1, 108)), 7: ((622, 2433, 3908), (302, 756, 286)),
    8: ((190, 361, 506), (265, 686, 293)),
}
#: Table J.2 [counts]: three links at 2 rad/s (S/E/W); two links (E/W) at 5 rad/s.
REPORT_TABLE_J_2 = {"three_link": (535.0, 659.0, 1617.0), "two_link": (1948.0, 2051.0)}


@dataclass(frozen=True)
class Target:
    """One report number: ``name``, ``report`` value, ``unit``, the ``experiment`` that
    computes it and the ``key`` of its value in that experiment's output."""

    name: str
    report: float
    unit: str
    experiment: str
    key: str

    def __post_init__(self) -> None:
        r = self.report
        if isinstance(r, bool) or not isinstance(r, int | float) or not math.isfinite(r) \
                or r < 0:
            raise ValueError(f"target {self.name!r}: report value must be a finite "
                             f"non-negative number, got {r!r}")
        object.__setattr__(self, "report", float(r))

    @property
    def is_settling(self) -> bool:
        return self.unit == "s"


def _targets_6_4(motions: Iterable[int]) -> list[Target]:
    out = []
    for n in motions:
        err, st = REPORT_TABLE_6_4[n]
        for j, name in enumerate(REVOLUTE_JOINTS):
            out.append(Target(f"table_6_4.m{n}.{name}.error", err[j], "counts",
                              f"table_6_4.m{n}", f"{name}.error"))
            out.append(Target(f"table_6_4.m{n}.{name}.settling", st[j] / 1000.0, "s",
                              f"table_6_4.m{n}", f"{name}.settling"))
    return out


def _targets_i(structure: str, crossover: bool) -> list[Target]:
    out = []
    for j, name in enumerate(REVOLUTE_JOINTS):
        out.append(Target(f"table_i.{structure}.{name}.wd", REPORT_GAINS[structure].wd_hz[j],
                          "Hz", f"table_i.{structure}", f"{name}.wd"))
        if crossover:
            out.append(Target(f"table_i.{structure}.{name}.crossover",
                              TABLE_I_CROSSOVER_HZ[structure][j], "Hz",
                              f"table_i.{structure}", f"{name}.crossover"))
    return out


FIT_TARGETS: tuple[Target, ...] = tuple(
    _targets_i("pd", True) + _targets_6_4((1, 3, 5))
    + [Target(f"table_6_2.{n}.ktau2dac", TABLE_6_2["measured"][j], "counts/(N m)",
              "table_6_2", f"{n}.ktau2dac") for j, n in enumerate(REVOLUTE_JOINTS)])

VALIDATION_TARGETS: tuple[Target, ...] = tuple(
    _targets_i("pd_lowpass", False) + _targets_i("observer_corrector", False)
    + _targets_6_4((4, 6, 7, 8))
    + [Target(f"table_j2.three_link.{n}.error", REPORT_TABLE_J_2["three_link"][j], "counts",
              "table_j2.three_link", f"{n}.error") for j, n in enumerate(REVOLUTE_JOINTS)]
    + [Target(f"table_j2.two_link.{n}.error", REPORT_TABLE_J_2["two_link"][j], "counts",
              "table_j2.two_link", f"{n}.error") for j, n in enumerate(("elbow", "wrist"))])

ALL_TARGETS: dict[str, Target] = {t.name: t for t in FIT_TARGETS + VALIDATION_TARGETS}


def targets_named(names: Iterable[str | Target]) -> tuple[Target, ...]:
    """Targets from names (or Targets); ValueError naming every unknown one."""
    out, unknown = [], []
    for n in names:
        if isinstance(n, Target):
            out.append(n)
        elif n in ALL_TARGETS:
            out.append(ALL_TARGETS[n])
        else:
            unknown.append(n)
    if unknown:
        raise ValueError(f"unknown target name(s) {unknown}; see calibration.FIT_TARGETS and "
                         "calibration.VALIDATION_TARGETS")
    return tuple(out)


def two_link_motion() -> PointToPoint:
    """Table J.2's two-link case: elbow and wrist folded -> extended at 5 rad/s (App. J's
    10 rad/s^2), the shoulder held at 0 by its own PD (the report clamps it)."""
    return PointToPoint((0.0, 0.0, 0.0), (0.0, math.pi, math.pi), 5.0, 10.0, time_grid=1e-3)


# ----------------------------------------------------------------------------- runs
def settling_times(result: Any) -> dict[str, float | None]:
    """Table 6.4's settling time [s] per joint of a run: from the instant the commanded
    velocity becomes zero (:func:`scara_drake.simulation.settling_start`, the motion's
    last stop: motions 1-8 move their joints in step) until |e| = |q_ref - q| (the
    encoder's angle) stays smaller than :data:`SETTLING_BAND_RAD` for the rest of the
    record. None if it never does within the record or a safety stop ended the run.

    "Stays": the report's "until the time when the error is within" 50 counts is read as
    entering the band for good; the first entry instead gives the shipped twin's held-out
    m4 shoulder 0 ms (robot 14) and m8 wrist 58 ms (robot 293) against 296 / 179 ms, the
    same count within the goal (docs/calibration.md, "Held out"). The same reading and
    band as ``SimulationResult.metrics()``'s ``settling_time_s`` (the same function and
    constant: until 2026-12-25 ``metrics()`` took |e| < 50 counts, 1-10 ms longer on 7 of
    the twin's 21)."""
    if not result.status.completed:
        return {name: None for name in REVOLUTE_JOINTS}
    t_stop = settling_start(result.closed_loop.motion)
    e = result.error
    return {name: settling_time(result.t, e[:, j], t_stop, SETTLING_BAND_RAD)
            for j, name in enumerate(REVOLUTE_JOINTS)}


def _run_metrics(result: Any) -> dict[str, float]:
    out = {}
    met = result.metrics()
    settle = settling_times(result)
    for name in REVOLUTE_JOINTS:
        out[f"{name}.error"] = met[name]["max_error_counts"]
        st = settle[name]
        out[f"{name}.settling"] = math.inf if st is None else st
    return out


def run_motion(n: int, values: Mapping[str, float] | None = None) -> Any:
    """Table 6.4 motion ``n`` on the twin of the effect ``values`` through the public
    builder (final gains), :data:`SETTLE_TAIL_S` after the reference stops. ``values``
    None is every effect at its START (the fit's starting point, :func:`.twin.options_for`),
    not the shipped twin: that is ``run_motion(n, calibration.twin_values())``."""
    loop = build_closed_loop(outer_loop="pd", motion=n, gains=FINAL_GAINS,
                             **options_for(values))
    m = loop.motion
    return simulate(loop, motion_end(m) + SETTLE_TAIL_S)


def run_j2(case: str, values: Mapping[str, float] | None = None) -> Any:
    """Table J.2 ``case`` ("three_link", "two_link") on the twin of the effect ``values``
    (None: the effects at their start, as :func:`run_motion`): decentralised PD."""
    m = table_j2_motion() if case == "three_link" else two_link_motion()
    opts = options_for(values)
    opts.pop("model_params")
    return simulate(build_closed_loop(outer_loop="decentralized", motion=m,
                                      error_bound_rad=0.5, **opts))


#: Table I's frequency grid on the twin: TABLE_I_GRID_POINTS log-spaced 0.5 - 499 Hz, plus
#: 17 across the half-power band of every lightly damped mode (:func:`_table_i_grid`).
TABLE_I_GRID_POINTS = 2000


def _table_i_grid(opts: Mapping[str, Any]) -> np.ndarray:
    """The grid of :func:`tune_twin`: 2000 log points 0.5 - 499 Hz and, for each of the four
    configurations' decoupled plants, 17 points across each lightly damped mode
    (:func:`scara_drake.analysis.resonance_grid`). A flexible mode's sensitivity peak is
    2 zeta f wide: on the 500-point log grid alone (1.4 % steps; until 2026-12-24) the
    twin's PD elbow peak read low and its wd came out 3.04 Hz where an 8000-point grid
    gives 2.70; on this grid every Table I wd of that twin is the 8000-point grid's to
    within one step of the bisection (0.5 %), and a peak at a mode reads at most about
    0.06 dB low (the 17 points are half a damping ratio apart)."""
    f = [freqs_log(0.5, 499.0, TABLE_I_GRID_POINTS)]
    for q in CONFIGURATIONS.values():
        P = decoupled_plant(q, plant_params=opts["plant_params"],
                            model_params=opts["model_params"], flexible=opts["flexible"])
        f.append(resonance_grid(P, 499.0, 2))
    g = np.unique(np.concatenate(f))
    return g[g >= 0.5]


def _plants(opts: Mapping[str, Any], g: np.ndarray, freqs: np.ndarray) -> list[tuple]:
    """The sampled decoupled plant and its FRF at each configuration (gain-independent)."""
    out = []
    for q in CONFIGURATIONS.values():
        P = sampled_plant(decoupled_plant(q, plant_params=opts["plant_params"],
                                          model_params=opts["model_params"],
                                          flexible=opts["flexible"], dac_gain=g),
                          1e-3, COMPUTATION_DELAY_S)
        out.append((P, P.frf(freqs)))
    return out


def _peak(P, Pf, structure, gains, freqs, j):
    C = outer_loop_controller(structure, gains, 1e-3)
    Cf = C.frf(freqs)
    Ljj = -np.einsum("fk,fk->f", Cf[:, j, :], Pf[:, :, j])
    loop = P.series(C)
    poles = np.linalg.eigvals(loop.A + loop.B @ np.linalg.solve(np.eye(3) - loop.D, loop.C))
    return loop_margins(Ljj, freqs), bool(np.all(np.abs(poles) < 1.0))


#: How often :func:`tune_twin` doubles a bracket top that still meets the rule.
_TOP_WIDENINGS = 20


def tune_twin(structure: str, values: Mapping[str, float] | None = None, *,
              iterations: int = 10) -> dict[str, float]:
    """Table I on the twin: per joint the largest scale of Table I's frequencies whose
    sensitivity peak stays <= 6 dB in the four configurations (section 4.2's rule, the
    sampled-data loop with ZOH and delay), the twin's decoupler model and amplifier gain.

    Joint friction is left out of this linear analysis: its Coulomb part is not linear, and
    its viscous part within its bound (:mod:`.effects`) shifts the phase at the lowest
    crossover (about 2.6 Hz, the elbow) by atan(fv / (M w)) <= atan(1.41 / (0.18 * 16.3))
    = 26 deg only at the bound; the fitted twin's (twin.toml) is far below. The wires'
    spring (``wire_<joint>``) too: one wire scales its joint's decoupled plant by the real
    1 / (1 - (f_k / f)^2), no phase, with its corner f_k = sqrt(k (M_hat^-1)_jj) / (2 pi)
    (the decoupled loop acts on accelerations: M_hat^-1, not 1 / M_jj). The shipped
    wires' corners are <= 0.14 Hz in the four configurations: 0.3 % at the twin's lowest
    crossover, the elbow's 2.5 Hz. At the effects' bounds (4 dB at 1 Hz on the largest
    (M_hat^-1)_jj, :mod:`.effects`) the corner is 0.61 Hz: at most 6.3 % (0.53 dB) at
    2.5 Hz."""
    opts, g = options_for(values), dac_gain(values)
    freqs = _table_i_grid(opts)
    gains = REPORT_GAINS[structure]
    out: dict[str, float] = {}

    plants = _plants(opts, g, freqs)

    def worst(gn, j):
        ms, xo = -math.inf, None
        for P, Pf in plants:
            m, ok = _peak(P, Pf, structure, gn, freqs, j)
            peak = m.sensitivity_peak_db if ok else math.inf
            if peak > ms:
                ms, xo = peak, m.crossover_hz
        return ms, xo

    def meets(gn, j):
        return worst(gn, j)[0] <= 6.0

    def bisect(lo, hi, j):
        for _ in range(iterations):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if meets(scaled_gains(structure, gains, j, math.exp(mid)),
                                        j) else (lo, mid)
        return lo, hi

    for j, name in enumerate(REVOLUTE_JOINTS):
        top = math.log(8.0)
        lo, hi = bisect(math.log(0.05), top, j)
        if hi == top:
            # every step met the rule: the bracket's top may too (8x Table I), widen it
            # (as analysis.loops.tune) instead of returning the top
            for _ in range(_TOP_WIDENINGS):
                if not meets(scaled_gains(structure, gains, j, math.exp(hi)), j):
                    break
                lo, hi = hi, hi + math.log(2.0)
            lo, hi = bisect(lo, hi, j)
        # a joint whose loop fails the rule at every scale keeps the bracket's bottom,
        # 0.05x Table I: in the fit a large residual, not an error
        gains = scaled_gains(structure, gains, j, math.exp(lo))
        out[f"{name}.wd"] = gains.wd_hz[j]
        xo = worst(gains, j)[1]
        out[f"{name}.crossover"] = math.nan if xo is None else xo
    return out


#: The effect groups the linear loop analysis of Table I depends on (not friction: see
#: :func:`tune_twin`).
_TABLE_I_GROUPS = ("ktau", "plant", "flex")


@lru_cache(maxsize=256)
def _tune_cached(structure: str, key: tuple[tuple[str, float], ...]) -> dict[str, float]:
    return tune_twin(structure, dict(key))


def _experiment(exp: str, values: Mapping[str, float] | None) -> dict[str, float]:
    kind, _, arg = exp.partition(".")
    if kind == "table_6_4":
        return _run_metrics(run_motion(int(arg[1:]), values))
    if kind == "table_j2":
        return _run_metrics(run_j2(arg, values))
    if kind == "table_i":
        key = tuple(sorted((k, float(x)) for k, x in (values or {}).items()
                           if k not in EFFECTS or EFFECTS[k].group in _TABLE_I_GROUPS))
        return dict(_tune_cached(arg, key))
    if kind == "table_6_2":
        opts = options_for(values)
        return {f"{n}.ktau2dac": opts["ktau2dac_amplifier"][j]
                for j, n in enumerate(REVOLUTE_JOINTS)}
    raise ValueError(f"unknown experiment {exp!r}")


def evaluate(targets: Iterable[Target], values: Mapping[str, float] | None = None,
             ) -> dict[str, float]:
    """Our value of each target for the twin with ``values`` (one run per experiment)."""
    targets = tuple(targets)
    cache: dict[str, dict[str, float]] = {}
    out = {}
    for t in targets:
        if t.experiment not in cache:
            cache[t.experiment] = _experiment(t.experiment, values)
        out[t.name] = float(cache[t.experiment][t.key])
    return out


def residual(target: Target, ours: float) -> float:
    """log(ours / report); settling times with a 50 ms floor; a non-finite or zero value
    (a run that never settled, no crossover) counts as a factor e^3 miss."""
    if target.is_settling:
        ours, rep = ours + SETTLING_FLOOR_S, target.report + SETTLING_FLOOR_S
    else:
        rep = max(target.report, 1e-12)
    if not (math.isfinite(ours) and ours > 0):
        return 3.0
    return math.log(ours / rep)


