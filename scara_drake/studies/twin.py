"""The calibrated twin (issue 21, :mod:`scara_drake.calibration`) in the report's tables.

:func:`tables_i_twin`, :func:`table_6_4_twin`, :func:`table_j2_twin` are what
``tables_i(twin=True)``, ``table_6_4(twin=True)`` and ``table_j2(twin=True)`` return;
:func:`twin_validation` lists every fit and held-out target: report, ours, ratio, role.
Every run goes through the public builder with ``calibration.twin_options()``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np

from .. import calibration
from ..calibration.targets import REPORT_TABLE_6_4, REPORT_TABLE_J_2, SETTLING_FLOOR_S
from ..constants import COUNTS_PER_RAD
from ..dynamics import mass_matrix
from ..gains import FINAL_GAINS, REPORT_GAINS, TABLE_I_CROSSOVER_HZ
from ..identification.model import spectra_fit_parameters
from ..parameters import REVOLUTE_JOINTS
from .study import Study

__all__ = ["TWIN_NOTE", "table_6_4_twin", "table_j2_twin", "tables_i_twin",
           "twin_validation"]

TWIN_NOTE = ("Uses the calibrated twin (scara_drake.calibration.twin_options(): amplifier "
             "Ktau2dac, Table 2.2 plant blend, fitted first modes, Coulomb + viscous arm "
             "joint friction in the plant; decoupler on the spectra-fit model, without "
             "friction compensation, as the report's).")


def tables_i_twin() -> Study:
    """Tables I.1-I.3 on the twin: largest 6 dB gains per structure (calibration.tune_twin)."""
    v = calibration.twin_values()
    rows = []
    for s in ("pd", "pd_lowpass", "observer_corrector"):
        res = calibration.tune_twin(s, v)
        role = "fitted" if s == "pd" else "held out"
        for j, n in enumerate(REVOLUTE_JOINTS):
            rows.append([s, n, REPORT_GAINS[s].wd_hz[j], res[f"{n}.wd"],
                         TABLE_I_CROSSOVER_HZ[s][j], res[f"{n}.crossover"], role])
    return Study("tables_i_twin", "Tables I.1-I.3 on the calibrated twin: wd and crossover [Hz]",
                 ["structure", "joint", "wd rep", "wd twin", "crossover rep",
                  "crossover twin", "role"], rows,
                 [TWIN_NOTE, "Each configuration's loop uses the twin's own plant against the "
                  "decoupler's model (no App. G corners: the twin's error is its own)."])


def table_6_4_twin(motions: Iterable[int] = (1, 3, 4, 5, 6, 7, 8)) -> Study:
    """Table 6.4 on the twin (final gains of Table 6.1)."""
    v = calibration.twin_values()
    rows, runs = [], {}
    for n in motions:
        r = calibration.run_motion(n, v)
        runs[f"motion_{n}"] = r
        met = r.metrics()
        rep = REPORT_TABLE_6_4.get(n)
        row: list[Any] = [n, "fitted" if n in (1, 3, 5) else "held out"]
        for j, name in enumerate(REVOLUTE_JOINTS):
            row += [None if rep is None else rep[0][j], round(met[name]["max_error_counts"])]
        for j, name in enumerate(REVOLUTE_JOINTS):
            st = met[name]["settling_time_s"]
            row += [None if rep is None else rep[1][j],
                    None if st is None else round(1000 * st)]
        rows.append(row)
    header = ["motion", "role"] + [f"{j[0].upper()} err {w}" for j in REVOLUTE_JOINTS
                                   for w in ("rep", "twin")] \
        + [f"{j[0].upper()} settle ms {w}" for j in REVOLUTE_JOINTS for w in ("rep", "twin")]
    return Study("table_6_4_twin", "Table 6.4 on the calibrated twin: max error [counts], "
                 "settling [ms]", header, rows, [TWIN_NOTE], runs)


def table_j2_twin() -> Study:
    """Table J.2 on the twin: decentralised PD, three links at 2 rad/s, two links (elbow,
    wrist) at 5 rad/s."""
    v = calibration.twin_values()
    runs = {c: calibration.run_j2(c, v) for c in ("three_link", "two_link")}
    rows = []
    for j, name in enumerate(REVOLUTE_JOINTS):
        two = None if name == "shoulder" else REPORT_TABLE_J_2["two_link"][j - 1]
        rows.append([name, REPORT_TABLE_J_2["three_link"][j],
                     round(runs["three_link"].metrics()[name]["max_error_counts"]), two,
                     None if two is None else
                     round(runs["two_link"].metrics()[name]["max_error_counts"])])
    notes = [TWIN_NOTE, "Two-link case: the shoulder held at 0 by its own PD (the report "
             "clamps it); elbow and wrist folded -> extended at 5 rad/s, 10 rad/s^2."]
    notes += [f"{c}: {r.status}" for c, r in runs.items() if not r.status.completed]
    return Study("table_j_2_twin", "Table J.2 on the calibrated twin: max error [counts]",
                 ["joint", "report three-link", "ours decentralized three-link",
                  "report two-link", "ours decentralized two-link"], rows, notes, runs)


def _within_goal(t: Any, ours: float) -> bool:
    if not math.isfinite(ours):
        return False
    if t.is_settling:
        return abs(ours - t.report) <= max(SETTLING_FLOOR_S, 0.6 * t.report)
    if t.unit == "Hz":
        return abs(ours / t.report - 1) <= 0.30
    if t.unit == "counts":
        return 1 / 2.5 <= ours / t.report <= 2.5
    return abs(ours / t.report - 1) <= 0.30


def coulomb_needed(joint: str, settling_s: float, q=(math.pi,) * 3) -> float:
    """The Coulomb torque [N m] that would explain a settling time (Table 6.4's 50 counts)
    with the final PD + static integrator of Table 6.1: at the stop, friction holds the
    error e0 = Fc / (M_jj kp); the integrator's slow pole (about -ki / kp, the PD's poles
    being far faster) removes it as e0 exp(-t ki / kp), so t = (kp / ki) ln(e0 / 50 counts)
    and Fc = M_jj kp (50 counts) exp(t ki / kp). M_jj at ``q`` (extended by default)."""
    j = REVOLUTE_JOINTS.index(joint)
    kp = (2 * math.pi * FINAL_GAINS.wd_hz[j]) ** 2
    ki = FINAL_GAINS.ki[j]
    M = mass_matrix(np.asarray(q, dtype=float), spectra_fit_parameters().bps())
    return float(M[j, j] * kp * (50.0 / COUNTS_PER_RAD) * math.exp(settling_s * ki / kp))


def twin_validation() -> Study:
    """Every target of the twin: report, ours, ratio, fitted or held out, within the goal."""
    v = calibration.twin_values()
    targets = calibration.FIT_TARGETS + calibration.VALIDATION_TARGETS
    ours = calibration.evaluate(targets, v)
    fit = {t.name for t in calibration.FIT_TARGETS}
    rows = []
    for t in targets:
        o = ours[t.name]
        rows.append([t.name, t.report, o, o / t.report if t.report else math.inf,
                     "fitted" if t.name in fit else "held out",
                     "yes" if _within_goal(t, o) else "MISS"])
    notes = [TWIN_NOTE, "Goal: counts within a factor 2.5, settling within max(50 ms, 60 %), "
             "Table I wd within 30 %."]
    for t in targets:
        o = ours[t.name]
        if t.is_settling and math.isfinite(o) and o < t.report - max(SETTLING_FLOOR_S,
                                                                     0.6 * t.report):
            jn = t.name.split(".")[2]
            notes.append(f"{t.name}: the twin settles in {1000 * o:.0f} ms, the robot in "
                         f"{1000 * t.report:.0f} ms. No effect inside the fitted bounds holds "
                         "the joint after the stop; Coulomb friction of about "
                         f"{coulomb_needed(jn, t.report):.2f} N m would (e0 = Fc / (M kp), "
                         "decayed by the integrator's ki / kp), once LoopConfig has "
                         "joint_friction (calibration.effects).")
    return Study("twin_validation", "Calibrated twin: fitted and held-out targets",
                 ["target", "report", "ours", "ratio", "role", "within goal"], rows,
                 notes, extras={"ours": ours})
