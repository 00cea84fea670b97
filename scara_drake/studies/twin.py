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
from ..trajectory.motions import MOTION_TABLE
from .study import Study

__all__ = ["GOAL_NOTE", "TWIN_NOTE", "table_6_4_twin", "table_j2_twin", "tables_i_twin",
           "twin_validation"]

TWIN_NOTE = ("Uses the calibrated twin (scara_drake.calibration.twin_options(): amplifier "
             "Ktau2dac, Table 2.2 plant blend, fitted first modes, Coulomb + viscous arm "
             "joint friction in the plant, and the wires' stiffness where the twin file has "
             "it (the shipped one has not); decoupler on the spectra-fit model, without "
             "friction or wire compensation, as the report's).")


#: what ``within goal`` of :func:`twin_validation` means (:func:`_within_goal`)
GOAL_NOTE = ("Goal: counts within a factor 2.5, settling within max(50 ms, 60 %), Table I wd "
             "and crossover [Hz] and Table 6.2's Ktau2dac within 30 %.")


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
    with the final PD + static integrator of Table 6.1: the decoupler commands
    accelerations, tau = M_hat u, so at the stop a friction Fc on joint j alone holds its
    error at e0 = (M_hat^-1)_jj Fc / kp (M_hat the decoupler's spectra-fit model at ``q``,
    extended by default); the integrator's slow pole (about -ki / kp, the PD's poles being
    far faster) removes it as e0 exp(-t ki / kp), so t = (kp / ki) ln(e0 / 50 counts) and
    Fc = kp (50 counts) exp(t ki / kp) / (M_hat^-1)_jj. (Until 2026-12-25 this took M_jj
    for 1 / (M_hat^-1)_jj, the single-joint form: 6.0 times too much for the extended
    elbow of the spectra-fit model.)"""
    j = REVOLUTE_JOINTS.index(joint)
    kp = (2 * math.pi * FINAL_GAINS.wd_hz[j]) ** 2
    ki = FINAL_GAINS.ki[j]
    inv = np.linalg.inv(mass_matrix(np.asarray(q, dtype=float), spectra_fit_parameters().bps()))
    return float(kp * (50.0 / COUNTS_PER_RAD) * math.exp(settling_s * ki / kp) / inv[j, j])


def coulomb_band_limit(joint: str, q=(math.pi,) * 3) -> float:
    """The largest Coulomb torque [N m] that cannot hold a stopped joint outside Table 6.4's
    50-count band under the final PD: kp (50 counts) / (M_hat^-1)_jj (the e0 of
    :func:`coulomb_needed` at 50 counts). A joint the robot shows settled in 1 ms needs Fc
    below it."""
    return coulomb_needed(joint, 0.0, q)


def _settling_note(t: Any, o: float, v: dict[str, float]) -> str:
    jn = t.name.split(".")[2]
    need = coulomb_needed(jn, max(t.report, 0.0))
    band = coulomb_band_limit(jn)
    fc = v[f"coulomb_{jn}"]
    e = calibration.EFFECTS[f"coulomb_{jn}"]
    head = f"{t.name}: twin {1000 * o:.0f} ms, robot {1000 * t.report:.0f} ms. "
    if o > t.report:
        free = calibration.evaluate([t], {**v, f"coulomb_{jn}": 0.0})[t.name]
        side = "below" if fc < band else "above"
        text = head + (f"Too slow: the twin's Fc {fc:.3f} N m is {side} kp 50 counts / "
                       f"(M_hat^-1)_jj = {band:.2f} N m; with Fc = 0 it settles in "
                       f"{1000 * free:.0f} ms")
        if _within_goal(t, free):
            return text + (", within the goal: this joint's friction, fitted to motions "
                           "1, 3, 5, holds it here (a conflict between targets).")
        return text + (": the tail is the PD + integrator's slow mode (kp / ki = "
                       f"{_kp_over_ki(jn):.2f} s) after the disturbance, which no friction "
                       "level shortens enough.")
    ones = [f.name.split(".")[1] for f in calibration.FIT_TARGETS if f.is_settling
            and f.name.split(".")[2] == jn and f.report <= 0.001]
    text = head + ("Held by Coulomb friction for t = (kp / ki) ln((M_hat^-1)_jj Fc / (kp 50 "
                   f"counts)) this needs Fc = {need:.2f} N m (twin {fc:.3f}, bound "
                   f"{e.high:.2f}); ")
    if ones:
        text += (f"but the fitted {'/'.join(ones)} {jn} settled in 1 ms, which needs Fc <= "
                 f"kp 50 counts / (M_hat^-1)_jj = {band:.2f} N m. One Coulomb level per "
                 "joint cannot give both.")
    else:
        text += "no fitted target of this joint stops it from reaching that level."
    return text + _wire_note(t, jn, v)


def _travel(experiment: str, joint: str) -> tuple[float, tuple[float, float, float]]:
    """|q_end - q_start| [rad] of ``joint`` in Table 6.4 motion ``experiment`` and the
    motion's end configuration."""
    q0, q1, _ = MOTION_TABLE[int(experiment.split(".m")[1])]
    j = REVOLUTE_JOINTS.index(joint)
    return abs(q1[j] - q0[j]), q1


def _wire_hold(experiment: str, k: np.ndarray) -> np.ndarray:
    """The static error [rad] per joint at the end of Table 6.4 motion ``experiment`` under
    wires of stiffness ``k`` (3,) relaxed at its start, before the integrator removes it.

    The decoupler turns the PD's u into M_hat u: at rest u = kp e balances the wires'
    torque K (q_end - q_start), so e0 = diag(kp)^-1 M_hat(q_end)^-1 K dq with M_hat the
    decoupler's model (the spectra fit) -- per joint (M_hat^-1)_jj k_j dq_j / kp_j from its
    own wire, not k_j dq_j / (M_jj kp_j), and the other joints' wires reach it through
    M_hat^-1's off-diagonal terms (tests/test_systems_stiffness.py checks the law in the
    closed loop)."""
    q0, q1, _ = MOTION_TABLE[int(experiment.split(".m")[1])]
    dq = np.asarray(q1, dtype=float) - np.asarray(q0, dtype=float)
    kp = np.array([(2 * math.pi * f) ** 2 for f in FINAL_GAINS.wd_hz])
    m_hat = mass_matrix(np.asarray(q1, dtype=float), spectra_fit_parameters().bps())
    return np.linalg.solve(m_hat, np.asarray(k, dtype=float) * dq) / kp


def _wire_needed(experiment: str, joint: str, settling_s: float) -> float:
    """The stiffness [N m/rad] of ``joint``'s own wire (the others' 0) whose static error
    (:func:`_wire_hold`) decays as e0 exp(-t ki / kp) to 50 counts in ``settling_s``."""
    j = REVOLUTE_JOINTS.index(joint)
    e_unit = abs(float(_wire_hold(experiment, np.eye(3)[j])[j]))       # e0 per N m/rad
    kp = (2 * math.pi * FINAL_GAINS.wd_hz[j]) ** 2
    return 50.0 / COUNTS_PER_RAD * math.exp(settling_s * FINAL_GAINS.ki[j] / kp) / e_unit


def _wire_note(t: Any, jn: str, v: dict[str, float]) -> str:
    """The wires' share of a too-short settling: the wire stiffness whose static error
    (:func:`_wire_hold`, the decoupler's M_hat^-1 at the motion's end) explains the robot's
    settling alone, what the twin's three wires hold there, and the bound a fitted motion
    that moves the joint as far and settles in 1 ms puts on the joint's own wire."""
    dq, _ = _travel(t.experiment, jn)
    if dq == 0.0:
        return (f" The {jn} does not move in this motion: its wire's torque does not change "
                "(the robot's settling needs a torque from the other joints' motion).")
    j = REVOLUTE_JOINTS.index(jn)
    k_need = _wire_needed(t.experiment, jn, max(t.report, 0.0))
    # a twin without wires (an optional effect: none in its file) has them at their start
    k = np.array([v.get(f"wire_{n}", calibration.EFFECTS[f"wire_{n}"].start)
                  for n in REVOLUTE_JOINTS])
    text = (f" Held by its own wire instead (e0 = (M^-1)_jj k dq / kp, M the decoupler's "
            f"at the motion's end, dq = {dq:.2f} rad) it needs k = {k_need:.3f} N m/rad "
            f"(twin {k[j]:.3f}, bound {calibration.EFFECTS[f'wire_{jn}'].high:.2f})")
    if np.any(k > 0.0):
        both = [_wire_hold(t.experiment, x)[j] * COUNTS_PER_RAD
                for x in (k * np.eye(3)[j], k)]
        text += (f"; the twin's own wire holds it at e0 = {both[0]:.0f} counts, its three "
                 f"wires at {both[1]:.0f} (the others' through M^-1)")
    fast = [f for f in calibration.FIT_TARGETS if f.is_settling and f.report <= 0.001
            and f.name.split(".")[2] == jn and _travel(f.experiment, jn)[0] >= dq]
    if not fast:
        return text + "; no fitted 1 ms settling of this joint after as long a move bounds it."
    f = fast[0]
    k_max = _wire_needed(f.experiment, jn, 0.0)
    name = f.name.split(".")[1]
    if k_need <= k_max:
        return text + (f"; the fitted {name}, which moved the {jn} as far and settled in "
                       f"1 ms, allows its own wire k <= {k_max:.3f} in this static "
                       "estimate: the fit's balance with its other targets, not a bound, "
                       "keeps the twin's k below.")
    return text + (f"; but the fitted {name} moved the {jn} as far and settled in 1 ms, "
                   f"which needs its own wire k <= {k_max:.3f}: the joint's own wire cannot "
                   "give both; the rest must come from the other joints' motion (their "
                   "wires through the decoupler's M^-1, or a load not in the twin).")


def _kp_over_ki(joint: str) -> float:
    j = REVOLUTE_JOINTS.index(joint)
    return (2 * math.pi * FINAL_GAINS.wd_hz[j]) ** 2 / FINAL_GAINS.ki[j]


def _corner_notes(misses: list[Any], v: dict[str, float]) -> list[str]:
    """For missed Table I rows, Table 6.4 and J.2 runs: the same experiment at the corners of
    the bounds of the effect with the most leverage (computed, not extrapolated)."""
    notes = []
    exps = sorted({t.experiment for t in misses if not t.is_settling})
    corners: dict[str, list[tuple[str, dict[str, float]]]] = {}
    for x in exps:
        if x.startswith("table_i."):
            low = {f"mode_hz_{n}": 25.0 for n in REVOLUTE_JOINTS}
            low.update({f"mode_part_{n}": -0.7 for n in REVOLUTE_JOINTS})
            corners[x] = [("first modes at 25 Hz, participation -0.7", low)]
            if x == "table_i.observer_corrector":
                notes.append("Table I observer-corrector: the corner below undershoots the "
                             "robot, so first modes between the fitted ones and 25 Hz would "
                             "reach it inside the bounds; the fitted modes are what Table "
                             "I's PD row and Table 6.4 ask for: the miss is a conflict between "
                             "targets, not a bound.")
            if x == "table_i.pd_lowpass":
                pd, lp = REPORT_GAINS["pd"].wd_hz[1], REPORT_GAINS["pd_lowpass"].wd_hz[1]
                tw = calibration.evaluate(calibration.targets_named(
                    ["table_i.pd.elbow.wd", "table_i.pd_lowpass.elbow.wd"]), v)
                r = tw["table_i.pd_lowpass.elbow.wd"] / tw["table_i.pd.elbow.wd"]
                notes.append(f"Table I elbow: the robot's lowpass raises wd {lp / pd:.2f} "
                             f"times over its PD row, the twin's {r:.2f} times; the first "
                             "modes' corner below leaves the lowpass row where it is: the "
                             "effect that limits the robot's elbow PD row but not its lowpass "
                             "row is not among the twin's.")
        else:
            corners[x] = [("plant = SolidEdge (blend 0)", {"plant_blend": 0.0}),
                          ("plant = spectra fit (blend 1)", {"plant_blend": 1.0}),
                          ("wrist Ktau2dac = final (ktau_wrist 1)", {"ktau_wrist": 1.0})]
    j2: list[float] = []          # J.2 shoulder / elbow ratios at the corners
    for x, cs in corners.items():
        ts = [t for t in misses if t.experiment == x and not t.is_settling]
        for label, change in cs:
            ours = calibration.evaluate(ts, {**v, **change})
            vals = ", ".join(f"{t.key.split('.')[0]} {ours[t.name] / t.report:.2f}"
                             for t in ts)
            notes.append(f"{x} with {label}: ours / report {vals} (goal: counts 0.4-2.5, "
                         "wd 0.7-1.3).")
            j2 += [ours[t.name] / t.report for t in ts if x.startswith("table_j2")
                   and t.key.split(".")[0] in ("shoulder", "elbow")]
    return notes + [_j2_note(misses, j2)] if j2 else notes


def _j2_note(misses: list[Any], ratios: list[float]) -> str:
    """Table J.2: the corners' range of ours / report for the missed shoulder and elbow
    errors (``ratios``, computed above) and what would close it."""
    worst = max(float(t.report) for t in misses if t.experiment.startswith("table_j2"))
    lo, hi = min(ratios), max(ratios)
    head = ("Table J.2 (decentralised PD, no decoupler): at the corners of the plant blend "
            f"and Ktau2dac the missed shoulder and elbow errors are {lo:.1f}-{hi:.1f} times "
            "the robot's")
    if lo <= 2.5:
        return head + f" (a corner reaches the goal's 2.5; largest robot value {worst:.0f})."
    return head + (". Without the decoupler the error is the coupling torque over the PD's "
                   "stiffness, e ~ tau_coupling / (M_jj (2 pi wd)^2): a factor k smaller "
                   f"needs wd sqrt(k) = {math.sqrt(lo):.1f}-{math.sqrt(hi):.1f} times Table "
                   "J.1's, or coupling inertias (a2..a4) k times smaller than both columns of "
                   "Table 2.2 give; neither is an effect inside the twin's bounds (largest "
                   f"missed robot value {worst:.0f} counts).")


def twin_validation(*, corners: bool = True) -> Study:
    """Every target of the twin: report, ours, ratio, fitted or held out, within the goal.
    Notes: for each missed held-out settling time the Coulomb friction it would need against
    what the fitted 1 ms settlings allow; with ``corners``, each missed experiment rerun at
    the bounds of its most influential effects."""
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
    notes = [TWIN_NOTE, GOAL_NOTE]
    misses = [t for t in calibration.VALIDATION_TARGETS if not _within_goal(t, ours[t.name])]
    notes += [_settling_note(t, ours[t.name], v) for t in misses
              if t.is_settling and math.isfinite(ours[t.name])]
    if corners:
        notes += _corner_notes(misses, v)
    return Study("twin_validation", "Calibrated twin: fitted and held-out targets",
                 ["target", "report", "ours", "ratio", "role", "within goal"], rows,
                 notes, extras={"ours": ours})


def twin_prediction() -> Study:
    """The shipped twin's prediction intervals of the held-out targets (issue 21,
    docs/calibration.md "How far to trust a prediction"): per target report, ours, the
    standard deviation of log(ours) (of ours + 50 ms for a settling time), the 95 %
    interval and whether the report's number lies inside the 68 % and 95 % intervals.
    Read from ``calibration/twin_prediction.toml`` (``scripts/predict_twin.py``): no run."""
    p = calibration.twin_prediction()
    post = calibration.prediction.posterior_of()
    jumps = p.secant_dominated()
    rows = [[name, rep, ours, sg, lo, hi, "yes" if i68 else "no", "yes" if i95 else "no"]
            for name, rep, ours, sg, lo, hi, i68, i95 in p.table()]
    n = len(p.targets)
    notes = [f"sigma^2 = j C j^T + s^2: C the fit's posterior covariance at the twin's values "
             f"(prior weight {post.prior_weight:g}), j the target's forward Jacobian over "
             f"the fit's {100 * post.diff_step:g} % steps, "
             f"s = {p.residual_scale:.3f} the fitted targets' residual scale (a factor "
             f"{math.exp(p.residual_scale):.2f} per standard deviation, "
             f"{math.exp(calibration.prediction.LEVELS[0.95] * p.residual_scale):.1f} at "
             f"95 %): the effects' "
             f"part is small beside it on most targets.",
             f"Inside 68 %: {p.count_inside(0.68)} of {n} (expected about "
             f"{0.68 * n:.0f} if the error model holds); inside 95 %: "
             f"{p.count_inside(0.95)} of {n} (expected about {0.95 * n:.0f}). The goal of "
             "issue 21 (factor 2.5, max(50 ms, 60 %), 30 %) is narrower than these "
             "intervals: a twin whose fitted residuals scatter by a factor 2.5 cannot promise "
             "it.",
             "The effects' part exceeds s (the secant over the step jumps, no linear "
             "prediction; read these intervals as unknown): " + (", ".join(jumps) or "none")
             + "."]
    return Study("twin_prediction", "Calibrated twin: prediction intervals of the held-out "
                 "targets", ["target", "report", "ours", "sigma (log)", "95 % low",
                             "95 % high", "inside 68 %", "inside 95 %"], rows, notes,
                 extras={"prediction": p})

