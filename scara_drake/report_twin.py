"""The report's "Calibrated twin" section (issue 21): the fit, the fitted and held-out
targets beside the report's, and ours / report per target (:func:`twin_ratio_figure`).
Written by :func:`scara_drake.report.run_report` (its ``ReportWriter``)."""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from . import calibration, studies
from .parameters import ScaraParameters
from .studies import new_figure
from .studies.twin import GOAL_NOTE, TWIN_NOTE

if TYPE_CHECKING:
    from .report import ReportWriter

__all__ = ["RATIO_AXIS", "section_calibrated_twin", "twin_ratio_figure"]

#: The ratio plot's axis [-]: a ratio beyond it is drawn at its edge with a triangle.
RATIO_AXIS = (1e-3, 1e3)


def twin_ratio_figure(rows: Sequence[Sequence[Any]]):
    """ours / report per target of :func:`studies.twin_validation`'s ``rows`` (target,
    report, ours, ratio, role, within goal) on a log axis: a bar per target coloured by its
    role, a target outside the goal hatched with a red edge, a ratio beyond
    :data:`RATIO_AXIS` (0: the twin settles at once) drawn at the axis's edge with a
    triangle, so that every miss is visible and none is mistaken for another."""
    from matplotlib.patches import Patch

    fig, ax = new_figure(figsize=(11, 4.5), constrained_layout=True)
    lo, hi = RATIO_AXIS
    ratios = np.array([float(r[3]) for r in rows])
    shown = np.clip(np.nan_to_num(ratios, nan=lo, posinf=hi), lo, hi)
    miss = [r[5] != "yes" for r in rows]
    colors = ["tab:blue" if r[4] == "fitted" else "tab:orange" for r in rows]
    bars = ax.bar(range(len(rows)), shown, color=colors)
    for bar, m in zip(bars, miss, strict=True):
        if m:
            bar.set(hatch="///", edgecolor="red", linewidth=1.2)
    below = [i for i, r in enumerate(ratios) if not r >= lo]
    above = [i for i, r in enumerate(ratios) if r > hi]
    for idx, y, mk in ((below, lo * 1.4, "v"), (above, hi / 1.4, "^")):
        if idx:
            ax.plot(idx, [y] * len(idx), ls="none", marker=mk, color="k", ms=5)
    ax.set_yscale("log")
    ax.set_ylim(lo / 1.5, hi * 1.5)
    ax.axhline(1.0, color="k", lw=0.8)
    for lim in (2.5, 1 / 2.5):
        ax.axhline(lim, color="gray", ls="--", lw=0.6)
    ax.set_xticks(range(len(rows)), [r[0] for r in rows], rotation=90, fontsize=6)
    ax.set_xlim(-1, len(rows))
    ax.set_ylabel("ours / report [-]")
    ax.set_xlabel("target")
    handles = [Patch(color="tab:blue", label="fitted"),
               Patch(color="tab:orange", label="held out"),
               Patch(facecolor="white", edgecolor="red", hatch="///", label="outside the goal"),
               ax.plot([], [], ls="--", color="gray", lw=0.6, label="factor 2.5")[0]]
    if below:
        handles.append(ax.plot([], [], ls="none", marker="v", color="k",
                               label=f"ratio below {lo:g} (0: ours is 0)")[0])
    if above:
        handles.append(ax.plot([], [], ls="none", marker="^", color="k",
                               label=f"ratio above {hi:g}")[0])
    ax.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 1.0), fontsize=8,
              ncol=len(handles), frameon=False)       # above the axes: no bar under it
    return fig


def section_calibrated_twin(w: ReportWriter, params: ScaraParameters) -> None:
    """Issue 21: the calibrated twin's fit and held-out targets, and ours / report."""
    w.heading("Calibrated twin")
    t0 = time.perf_counter()
    info = calibration.load_twin()
    fit = info["info"]
    w.text(f"The twin is fitted by scripts/fit_twin.py (not rerun here: {fit['wall_time_s']:.0f} s "
           f"when it was made; {fit['n_parameters']} parameters, {fit['n_targets']} targets, "
           f"cost {fit['cost']:.4g}, {fit['n_evaluations']} evaluations: {fit['status']}; "
           f"start: {fit.get('start', 'not recorded')}; "
           + (f"prior: weight {fit['prior_weight']:g} around the effects' documented "
              f"starts ({fit.get('prior_choice', 'how it was chosen is not recorded')}), "
              f"prior cost {fit.get('prior_cost', float('nan')):.3g}"
              if fit.get("prior_weight") else "no prior") + ") and "
           "shipped as data (scara_drake/calibration/twin.toml); the tables below run it. "
           "The effects: amplifier Ktau2dac per joint (Table 6.2), the plant between Table "
           "2.2's columns, the first flexible mode per joint (Figs. 6.1-6.3), Coulomb + "
           "viscous arm joint friction per joint in the plant (Coulomb up to App. D's "
           "smallest pushed torque, all three capped by the 1 ms RK2 step on the coupled "
           "arm's modes; viscous up to section 6.1's 4 dB at 1 Hz on the decoupled plant). "
           "An optional Stribeck peak per joint, an optional stick-slip law (its bristle "
           "sized on the coupled arm), the first modes' damping and the wires across each "
           "joint (a spring relaxed at the motion's start, section 2.1), "
           "calibration.OPTIONAL_EFFECTS, are not fitted; the stick-slip law and the wires "
           "were rejected by cross-validation (docs/calibration.md). The "
           "split (docs/calibration.md) is the issue's: fitted Table I PD row, Table 6.4 "
           "motions 1, 3, 5, Table 6.2; everything else held out. Each missed held-out "
           "number keeps its row; the notes under the held-out table give the computation "
           "of what it would need.")
    se = info["standard_errors"]
    w.table("twin_parameters", ["effect", "value", "unit", "std error", "low", "high",
                                "source"],
            [[k, v, calibration.EFFECTS[k].unit, se.get(k), calibration.EFFECTS[k].low,
              calibration.EFFECTS[k].high, calibration.EFFECTS[k].source]
             for k, v in info["values"].items()],
            caption="Calibrated twin: fitted effects (bounded by the report's pages; std "
                    "error, low and high in the value's unit)")
    # quick: no bound-corner reruns; a Future when it runs in a worker (_start_in_workers)
    val = studies.twin_validation(corners=not w.quick) if w.twin is None else w.twin.result()
    units = {t.name: t.unit for t in calibration.FIT_TARGETS + calibration.VALIDATION_TARGETS}
    header = [val.header[0], "unit", *val.header[1:]]
    # every missed target the notes compute is held out: the fitted table keeps the twin's
    # description and the goal, the held-out table all notes (the text above says so)
    general = [n for n in val.notes if n in (TWIN_NOTE, GOAL_NOTE)]
    for role, name, notes in (("fitted", "twin_fit_targets", general),
                              ("held out", "twin_held_out", val.notes)):
        w.table(name, header, [[r[0], units.get(r[0], "-"), *r[1:]] for r in val.rows
                               if r[4] == role],
                caption=f"Calibrated twin: {role} targets (ours / report; report and ours "
                        "in the target's unit, settling times in s)", notes=notes)
    pred = studies.twin_prediction()
    w.text("How far to trust a prediction: the fit's own uncertainty, the posterior "
           "covariance of its effects and the scatter of its fitted targets' residuals, "
           "gives each held-out target an interval (calibration.twin_prediction(), "
           "written once by scripts/predict_twin.py; docs/calibration.md states the rule). "
           "The check is how many of the robot's numbers, which the fit never saw, lie "
           "inside.")
    w.table("twin_prediction", [pred.header[0], "unit", *pred.header[1:]],
            [[r[0], units.get(r[0], "-"), *r[1:]] for r in pred.rows],
            caption="Calibrated twin: prediction intervals of the held-out targets (report, "
                    "ours and the interval in the target's unit; sigma of log(ours), of "
                    "ours + 50 ms for a settling time)", notes=pred.notes)
    w.figure("twin_ratios", twin_ratio_figure(val.rows),
             caption="Calibrated twin: ours / report per target (blue fitted, orange held "
             "out; hatched with a red edge: outside the goal; dashed: a factor 2.5, the "
             "goal for counts; a triangle: a ratio beyond the axis, drawn at its edge).")
    w.text("No other table of this report uses the twin: they run the nominal model with "
           "the App. G 7 % worst-case decoupler model (studies.tables_i / table_6_4 / "
           f"table_j2 with twin=True give the twin's). Section computed in "
           f"{time.perf_counter() - t0:.1f} s.")
