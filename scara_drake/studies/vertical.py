"""Ch. 7 and App. N: the vertical stage's adaptive control and the payload estimate.

Section 7.3 (:func:`section_7_3`: the MRAC on a 0.01 m step), Fig. 7.3 (:func:`fig_7_3`:
the controller's friction model), Table 7.1 (:func:`table_7_1`: the mass estimate's spread
per motion), Fig. 7.4 (:func:`fig_7_4`: PD of Table N.1 against the MRAC), section 7.2's
persistence of excitation (:func:`persistence_of_excitation`), and the estimate handed to
the arm's decoupler (:func:`pick_and_move`, App. G.2); :func:`chapter_7` runs them all.
"""

from __future__ import annotations

import functools
import math
import threading
import time
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ..analysis import decoupling as dec
from ..analysis.sweeps import map_tasks
from ..constants import DAC_MAX_COUNTS, GRAVITY, SECTION_7_3_INITIAL_MASS_KG, VERTICAL_N_PER_DAC
from ..diagrams import build_closed_loop
from ..gains import FINAL_GAINS
from ..parameters import REVOLUTE_JOINTS, ScaraParameters
from ..simulation import simulate
from ..vertical import (
    FrictionModel,
    build_vertical_loop,
    move_reference,
    sequence_reference,
    simulate_vertical,
    step_reference,
)
from .study import Study

#: Section 7.3 (simulation): max error [m] for lam 10, gamma 30, 0.01 m step; final mass
#: estimates [kg] for lam 10, lam 200 and lam 200 with a 0.2 kg payload.
REPORT_SECTION_7_3 = {"max_error_m": 0.006, "estimate_lam10_kg": 20.5,
                      "estimate_lam200_kg": 21.3, "estimate_lam200_payload_kg": 21.5}
#: Table 7.1 (experiment, lam = gamma = 200): estimated mass [kg] per motion 1-7 without
#: and with a 2.3 kg payload.
REPORT_TABLE_7_1 = {"none": (16.5, 16.4, 19.1, 18.0, 18.4, 16.8, 16.6),
                    "payload": (18.1, 20.4, 19.8, 19.8, 16.8, 22.0, 20.1)}
#: Fig. 7.3's controller friction models (fc [N], fv [N s/m]); the plant has 100 / 1200.
FIG_7_3_CASES = ((95.0, 1100.0), (100.0, 1200.0), (0.0, 0.0))
#: Our seven vertical motions for Table 7.1 (the report does not list its motions):
#: (distance [m], v_max [m/s], a_max [m/s^2]) within section 7.4's 180 mm/s, 1800 mm/s^2.
TABLE_7_1_MOTIONS = ((0.10, 0.18, 1.8), (-0.10, 0.18, 1.8), (0.20, 0.10, 1.0),
                     (-0.20, 0.10, 1.0), (0.05, 0.05, 0.5), (-0.05, 0.05, 0.5),
                     (0.30, 0.18, 1.8))
#: Our Stribeck peak for the "real" stage (Fig. 7.1 shows a peak without numbers).
STRIBECK = (150.0, 0.01)


def _vertical_run(controller: str, reference: Any, duration: float | None = None, *,
                  stiction: bool = True, **kw):
    """One vertical run; ch. 7's studies put stiction in the plant unless they say
    otherwise (``build_vertical_loop``'s default is section 7.3's memoryless friction)."""
    return simulate_vertical(build_vertical_loop(controller, reference, stiction=stiction,
                                                 **kw), duration)


#: CPU seconds per simulated second of one vertical run (memoryless friction: five RK2
#: substeps per servo period; measured on this 2-core machine): sizes the automatic executor.
_RUN_COST_S_PER_S = 0.9


def _vertical_task(spec: tuple[str, Any, float | None, dict[str, Any]]):
    """One run of ``spec`` = (controller, reference, duration, keywords), its result with
    the loop's description but without its Drake objects (diagram, plant, logger): a plain
    value that crosses to and from worker processes, and ch. 7's 30 runs do not keep 30
    diagrams alive."""
    controller, reference, duration, kw = spec
    r = _vertical_run(controller, reference, duration, **kw)
    return replace(r, loop=replace(r.loop, diagram=None, plant=None, logger=None))


def _vertical_runs(specs: list[tuple[str, Any, float | None, dict[str, Any]]],
                   executor: Any = None) -> list:
    """The runs of ``specs`` (see :func:`_vertical_task`), in order, on ``executor``
    (:func:`scara_drake.analysis.sweeps.map_tasks`: None = this process, or the shared
    process pool for a job of more than 20 s). The runs are independent and deterministic
    (seeded noise), so the results do not depend on the executor."""
    longest = max((float(d) if d is not None else 10.0 for _, _, d, _ in specs), default=0.0)
    return map_tasks(_vertical_task, specs, executor=executor, chunksize=1, progress=False,
                     label="vertical runs", task_seconds=_RUN_COST_S_PER_S * longest)


def section_7_3(*, duration: float = 20.0,
                initial_mass_kg: float = SECTION_7_3_INITIAL_MASS_KG,
                executor: Any = None) -> Study:
    """Section 7.3: the MRAC on the 0.01 m second-order step, report beside ours.

    Three plants: the report's simulation model (memoryless friction, sign(0) = 0), the
    same with ideal hardware (no quantisation, DAC or delay: isolates sampling-only
    effects) and ours with stiction. lam = 10 and 200, gamma = 30, and a 0.2 kg payload.
    """
    ref = step_reference(0.01)
    plants = {"report model": dict(stiction=False),
              "ideal hardware": dict(stiction=False, quantize=False, dac=False, delay_s=0.0),
              "with stiction": dict(stiction=True)}
    cases = {"lam10": dict(lam=10.0), "lam200": dict(lam=200.0),
             "lam200_payload": dict(lam=200.0, payload_kg=0.2)}
    runs, res = {}, {}
    keys = [(p, c) for p in plants for c in cases]
    done = _vertical_runs([("mrac", ref, duration, dict(gamma=30.0,
                                                         initial_mass_kg=initial_mass_kg,
                                                         **plants[p], **cases[c]))
                           for p, c in keys], executor)
    for (pname, cname), r in zip(keys, done, strict=True):
        runs[f"{cname} {pname}"] = r
        res[(pname, cname)] = r.metrics()
    rep = REPORT_SECTION_7_3
    rows = [["lam 10: max error [m]", rep["max_error_m"]]
            + [res[(p, "lam10")]["max_error_m"] for p in plants],
            ["lam 10: final estimate [kg]", rep["estimate_lam10_kg"]]
            + [res[(p, "lam10")]["final_mass_estimate_kg"] for p in plants],
            ["lam 200: final estimate [kg]", rep["estimate_lam200_kg"]]
            + [res[(p, "lam200")]["final_mass_estimate_kg"] for p in plants],
            ["lam 200 + 0.2 kg: final estimate [kg]", rep["estimate_lam200_payload_kg"]]
            + [res[(p, "lam200_payload")]["final_mass_estimate_kg"] for p in plants],
            ["lam 200: payload estimate [kg]",
             rep["estimate_lam200_payload_kg"] - rep["estimate_lam200_kg"]]
            + [res[(p, "lam200_payload")]["final_mass_estimate_kg"]
               - res[(p, "lam200")]["final_mass_estimate_kg"] for p in plants]]
    drift = runs["lam200 with stiction"].mass_estimate
    t = runs["lam200 with stiction"].t
    marks = [0.25 * duration, 0.5 * duration, 0.75 * duration]
    k = [min(int(np.searchsorted(t, x)), t.size - 1) for x in marks] + [t.size - 1]
    notes = [
        f"{duration:g} s runs, gamma = 30, initial estimate {initial_mass_kg:g} kg (the "
        "report does not give it; this value gives its 6 mm at lam = 10, the exact "
        f"{20.5:g} kg start gives 0.3 mm), 0.444 um encoder, 1 N DAC, 1 kHz, Tc = 5/24 ms.",
        "lam 200: the report's 21.3 kg does not appear with its own friction model: the "
        "estimate converges to 20.5 kg with or without quantisation, DAC, sampling and "
        "delay (they move it by about 0.02 kg). Its convergence time constant is "
        "lam m / (gamma g^2) = 1.4 s at lam = 200, gamma = 30 (0.07 s at lam = 10): 'the "
        "tracking error is kept too small' slows the estimate, it does not bias it.",
        "With stiction the estimate is wrong and keeps drifting: the axis sticks with a "
        "residual error, s = lam e stays non-zero, and eq. 7.8 integrates it "
        f"(estimate at {'/'.join(f'{x:g}' for x in [*marks, duration])} s: "
        + ", ".join(f"{drift[i]:.2f}" for i in k)
        + " kg); a wrong estimate of the report's kind is this effect.",
        "lam 10 with stiction: kp = lam^2 m = 2 kN/m needs 49 mm of error to break 100 N "
        "of stiction loose: the axis hunts in a stick-slip cycle (max error "
        f"{res[('with stiction', 'lam10')]['max_error_m'] * 1e3:.1f} mm).",
    ]
    return Study("section_7_3", "Section 7.3: MRAC on a 0.01 m step (report vs ours)",
                 ["quantity", "report", *[f"ours: {p}" for p in plants]], rows, notes, runs)


def fig_7_3(*, duration: float = 20.0, initial_mass_kg: float = SECTION_7_3_INITIAL_MASS_KG,
            stiction: bool = False, executor: Any = None) -> dict[str, Any]:
    """Fig. 7.3: error and mass estimate for the controller friction models (95, 1100),
    (100, 1200) and (0, 0) on the plant's (100, 1200), lam 10, gamma 30, 0.01 m step.

    Returns {"t": [s], "cases": {label: {"error_m", "mass_kg"}}, "study": Study}.
    """
    ref = step_reference(0.01)
    cases, rows, runs = {}, [], {}
    done = _vertical_runs([("mrac", ref, duration, dict(
        lam=10.0, gamma=30.0, initial_mass_kg=initial_mass_kg, stiction=stiction,
        model_friction=FrictionModel(fc, fv))) for fc, fv in FIG_7_3_CASES], executor)
    for (fc, fv), r in zip(FIG_7_3_CASES, done, strict=True):
        label = f"fc={fc:g} fv={fv:g}"
        runs[label] = r
        cases[label] = {"error_m": r.z - r.z_ref, "mass_kg": r.mass_estimate}
        m = r.mass_estimate
        within = np.nonzero(np.abs(m - 20.5) > 0.5)[0]
        settle = None if within.size and within[-1] == m.size - 1 else \
            float(r.t[within[-1] + 1]) if within.size else 0.0
        rows.append([label, float(np.max(np.abs(r.error))), float(m[-1]),
                     float(np.max(m)), settle])
    study = Study("fig_7_3", "Fig. 7.3: influence of the friction model (lam 10, gamma 30)",
                  ["controller friction", "max error [m]", "final estimate [kg]",
                   "peak estimate [kg]", "estimate within 0.5 kg from [s]"], rows,
                  ["Plant friction fc = 100 N, fv = 1200 N s/m" + (", with stiction" if
                   stiction else " (memoryless, as the report's simulation)")
                   + f"; initial estimate {initial_mass_kg:g} kg. Report: with wrong or no "
                   "compensation it takes long before the estimate settles.",
                   "The exact model keeps a 0.2 mm, 1 Hz hunt: its regularised sign (slope "
                   "fc / 1 mm/s = 1e5 N s/m) cancels the plant's own with a velocity measured "
                   "half a sample late; the under-compensating 95 / 1100 model leaves some of "
                   "that slope as damping and settles."], runs)
    t = next(iter(runs.values())).t
    return {"t": t, "cases": cases, "study": study}


def table_7_1(*, motions: Sequence[tuple[float, float, float]] = TABLE_7_1_MOTIONS,
              payload_kg: float = 2.3, noise_counts: float = 1.0, seed: int = 0,
              stribeck: tuple[float, float] = STRIBECK, lam: float = 200.0,
              gamma: float = 200.0, initial_mass_kg: float = 21.0,
              dwell_s: float = 0.2, executor: Any = None) -> Study:
    """Table 7.1's spread: the estimate per motion without and with ``payload_kg``.

    The plant has stiction and the Stribeck peak ``stribeck``, the controller the simple
    model (100 N, 1200 N s/m); encoder noise ``noise_counts`` (standard deviation) drawn
    with ``seed + motion``; lam = gamma = 200 and 21 kg initially (section 7.4). Up moves
    start at 0.2 m, down moves at 0.6 m; the estimate is read ``dwell_s`` after the move.
    """
    plant = FrictionModel(stribeck=stribeck)
    est: dict[str, list[float]] = {"none": [], "payload": []}
    runs = {}
    keys, specs = [], []
    for n, (d, v, a) in enumerate(motions, start=1):
        ref = move_reference(d, v, a)
        for key, mp in (("none", 0.0), ("payload", payload_kg)):
            keys.append((n, key))
            specs.append(("mrac", ref, ref.duration + dwell_s, dict(
                lam=lam, gamma=gamma, initial_mass_kg=initial_mass_kg, payload_kg=mp,
                plant_friction=plant, encoder_noise_counts=noise_counts, seed=seed + n,
                start_m=0.2 if d > 0 else 0.6)))
    for (n, key), r in zip(keys, _vertical_runs(specs, executor), strict=True):
        runs[f"motion_{n}_{key}"] = r
        est[key].append(float(r.mass_estimate[-1]))
    rep = REPORT_TABLE_7_1
    rows = [[n, rep["none"][n - 1] if n <= 7 else None, est["none"][n - 1],
             rep["payload"][n - 1] if n <= 7 else None, est["payload"][n - 1]]
            for n in range(1, len(motions) + 1)]
    for name, f in (("mean", np.mean), ("std", np.std), ("spread", np.ptp)):
        rows.append([name, float(f(rep["none"])), float(f(est["none"])),
                     float(f(rep["payload"])), float(f(est["payload"]))])
    diff = np.array(est["payload"]) - np.array(est["none"])
    notes = [
        f"Plant: stiction, Stribeck peak {stribeck[0]:g} N decaying over {stribeck[1]:g} m/s "
        f"(our assumption), {noise_counts:g} count encoder noise; controller: fc = 100 N, "
        "fv = 1200 N s/m; our seven motions "
        + ", ".join(f"{d:+g} m at {v:g} m/s" for d, v, _ in motions) + ".",
        f"Payload estimate (with - without, same motion): mean {diff.mean():.2f} kg, std "
        f"{diff.std():.2f} kg (true {payload_kg:g} kg; report: mean difference "
        f"{np.mean(rep['payload']) - np.mean(rep['none']):.1f} kg).",
        "The report also names position-dependent friction as a cause of its scatter; our "
        "friction does not depend on position, so our spread is a lower bound.",
    ]
    return Study("table_7_1", "Table 7.1: mass estimate per motion [kg], lam = gamma = 200",
                 ["motion", "no payload rep", "no payload ours", f"{payload_kg:g} kg rep",
                  f"{payload_kg:g} kg ours"], rows, notes, runs,
                 extras={"estimates": est, "payload_estimates": diff})


def fig_7_4(*, distance_m: float = 0.2, v_max: float = 0.09, a_max: float = 0.45,
            settle_s: float = 1.5, mrac: dict[str, float] | None = None,
            executor: Any = None) -> dict[str, Any]:
    """Fig. 7.4: PD (App. N, Table N.1) against the MRAC on the 90 mm/s move, error in
    encoder counts. The MRAC runs with section 7.4's final setting (lam = 400, no
    adaptation, 21 kg) unless ``mrac`` gives lam / gamma / initial_mass_kg. The plant has
    stiction and the simple friction."""
    ref = move_reference(distance_m, v_max, a_max)
    mk = dict(lam=400.0, gamma=0.0, initial_mass_kg=21.0) if mrac is None else dict(mrac)
    pd, mr = _vertical_runs([("pd", ref, ref.duration + settle_s, dict(start_m=0.2)),
                             ("mrac", ref, ref.duration + settle_s, dict(start_m=0.2, **mk))],
                            executor)
    runs = {"PD": pd, "MRAC": mr}
    rows = []
    for name, r in runs.items():
        moving = r.t <= ref.duration
        rows.append([name, float(np.max(np.abs(r.error_counts[moving]))),
                     float(np.max(np.abs(r.error_counts))), float(r.error_counts[-1]),
                     r.status.completed])
    study = Study("fig_7_4", f"Fig. 7.4: PD vs MRAC, {distance_m:g} m at {v_max * 1e3:g} mm/s "
                  "(error in encoder counts)",
                  ["controller", "max |e| moving", "max |e|", "final e", "completed"], rows,
                  ["PD: Table N.1 (1 count/count, zero 60 Hz, 400 Hz / 0.7 lowpass) with "
                   "gravity compensation for 20.5 kg, no integrator; MRAC: "
                   + ", ".join(f"{k} = {v:g}" for k, v in mk.items())
                   + ". Report: the MRAC's dynamic and static errors are both smaller."], runs)
    t = runs["PD"].t
    return {"t": t, "errors_counts": {k: r.error_counts for k, r in runs.items()},
            "study": study}


def persistence_of_excitation(*, duration: float = 20.0,
                              gamma: tuple[float, float, float] = (100.0, 2e4, 5e6),
                              lam: float = 50.0, executor: Any = None) -> Study:
    """Section 7.2's parameter convergence: all three estimates adapted (m, fc, fv) from
    (18 kg, 50 N, 600 N s/m) under references that excite the friction regressors
    [sgn(z'), z'] or do not. The memoryless friction of the proof on both sides (its sign
    regularised over 5 mm/s), true (20.5 kg, 100 N, 1200 N s/m).

    "step": v2 = v3 = 0 once the step has settled, only the mass (v1 = g) is identified;
    "constant velocity": one slow move, v1, v2, v3 constant during the cruise, only the
    combination phi . v = 0 is identified (then, at rest, the mass alone); "back and
    forth": up and down at two speeds, persistently exciting, all three converge.
    """
    refs = {
        "step": step_reference(0.01),
        "constant velocity": sequence_reference([(0.5, 0.03, 0.3)], dwell_s=0.0),
        "back and forth": sequence_reference(
            [(0.1, 0.05, 0.5), (-0.1, 0.15, 1.5)] * 12, dwell_s=0.1),
    }
    eps = 5e-3
    model = FrictionModel(50.0, 600.0, velocity_tolerance=eps)
    truth = np.array([20.5, 100.0, 1200.0])
    rows, runs = [], {}
    done = _vertical_runs([("mrac", ref, duration, dict(
        lam=lam, gamma=gamma, initial_mass_kg=18.0, model_friction=model, stiction=False,
        start_m=0.2, plant_friction=FrictionModel(velocity_tolerance=eps)))
        for ref in refs.values()], executor)
    for (name, ref), r in zip(refs.items(), done, strict=True):
        runs[name] = r
        # during a constant-velocity cruise the regressor is [g, 1, v]: only phi . v is seen
        mid = int(np.argmin(np.abs(r.t - 0.5 * min(ref.duration, duration))))
        v = np.array([GRAVITY, 1.0, r.zd_ref[mid]])
        err_mid = r.estimates[mid] - truth
        rows.append([name, *r.estimates[-1].tolist(), *r.estimates[mid].tolist(),
                     float(err_mid @ v)])
    rows.insert(0, ["true", *truth.tolist(), *truth.tolist(), 0.0])
    return Study("persistence", "Persistence of excitation (section 7.2): estimates",
                 ["reference", "m^ end [kg]", "fc^ end [N]", "fv^ end [N s/m]",
                  "m^ mid [kg]", "fc^ mid [N]", "fv^ mid [N s/m]",
                  "phi . [g, 1, zd_ref] mid [N]"], rows,
                 [f"lam = {lam:g}, gamma = {gamma}, {duration:g} s, memoryless plant "
                  "friction (eq. 7.2, the proof's model); initial (18 kg, 50 N, "
                  "600 N s/m). 'mid': halfway through the reference (the constant-velocity "
                  "cruise); its last column is the force error the regressor there cannot "
                  "see: near zero when only that combination was identified."],
                 runs)


#: Where pick_and_move's lifts start [m] (the stroke is 0..0.88 m).
_LIFT_START_M = 0.2
#: The heaviest mass the vertical actuator can hold [kg]: its full-scale force (DAC
#: counts x 1 N per count, App. N) against gravity. A lift's estimate above it, negative or
#: not finite is not a mass the MRAC learnt but its adaptation running away.
_MAX_LIFTED_KG = DAC_MAX_COUNTS * VERTICAL_N_PER_DAC / GRAVITY


def _check_lift_estimates(lifts: dict[float, Any], lam: float, gamma: float) -> None:
    """Each lift's final mass estimate is a mass the stage could hold, or ValueError naming
    the MRAC's lam and gamma (a payload estimate of a runaway adaptation is no model)."""
    for mp, run in lifts.items():
        m = float(run.mass_estimate[-1]) if run.mass_estimate.size else float("nan")
        if not (run.status.completed and 0.0 < m <= _MAX_LIFTED_KG):
            raise ValueError(
                f"the MRAC with lam = {lam:g}, gamma = {gamma:g} gives no mass estimate: the "
                f"lift with {mp:g} kg ends at {m:.4g} kg ({run.status.reason}), outside "
                f"0..{_MAX_LIFTED_KG:.0f} kg (the actuator's full scale against gravity); "
                f"no payload estimate to give the decoupler -- lower lam or gamma "
                f"(section 7.4: 200, 200)")


def pick_and_move(payload_kg: float = 0.5, motion: int = 7, *, lift_m: float = 0.1,
                  lam: float = 200.0, gamma: float = 200.0, outer_loop: str = "pd",
                  gains: Any = FINAL_GAINS, flexible: bool = False,
                  payload_distance_m: float | None = None, model_error: float = 0.05
                  ) -> dict[str, Any]:
    """Pick and move (ch. 7 closing the loop of App. G.2): the vertical MRAC lifts the
    payload and estimates it, the estimate becomes the decoupler's wrist parameters
    (eqs. G.1-G.3), then the arm runs ``motion``.

    1. Calibration and lift: the MRAC (``lam``, ``gamma``) moves the stage up ``lift_m``
       (0.1 m/s, 1 m/s^2) without and with the payload; payload estimate = difference of
       the two final estimates (the stage's own mass error cancels).
    2. One arm loop is built with the ``bps`` decoupler backend (model: nominal); each
       case sets the decoupler's model at run time (``simulate(decoupler_bps=...)``):
       "none" the nominal arm, "mrac" ``with_payload(estimate)``, "exact"
       ``with_payload(payload_kg)``; the plant always carries the payload at
       ``payload_distance_m`` (default R3 = 0.25 m).
    3. App. G margin at the extended configuration, 10 Hz: with the case's model exact
       otherwise, and its ``model_error`` worst case (Table G.3 uses 5 %).

    Returns {"none"|"mrac"|"exact": {"max_error_rad": [3], "payload_estimate_kg",
    "margin_db", "worst_case_margin_db", "status"}, "lift": {...}, "study": Study}.
    """
    nominal = ScaraParameters.nominal()
    lp = nominal.R3 if payload_distance_m is None else float(payload_distance_m)
    plant = nominal.with_payload(payload_kg, lp)
    lift = float(lift_m)
    if not 0.0 < lift <= nominal.z_stroke - _LIFT_START_M:
        raise ValueError(f"lift_m = {lift_m!r} m: the lift from {_LIFT_START_M:g} m must end "
                         f"within the {nominal.z_stroke:g} m stroke (0 < lift_m <= "
                         f"{nominal.z_stroke - _LIFT_START_M:g} m)")
    ref = move_reference(lift, 0.1, 1.0)
    lifts = {mp: _vertical_run("mrac", ref, ref.duration, lam=lam, gamma=gamma,
                               initial_mass_kg=nominal.vertical_mass, payload_kg=mp,
                               start_m=_LIFT_START_M) for mp in (0.0, payload_kg)}
    _check_lift_estimates(lifts, lam, gamma)
    estimate = float(lifts[payload_kg].mass_estimate[-1] - lifts[0.0].mass_estimate[-1])
    models = {"none": (nominal, 0.0), "mrac": (nominal.with_payload(max(estimate, 0.0), lp),
                                               estimate),
              "exact": (plant, payload_kg)}
    cl = build_closed_loop(outer_loop=outer_loop, motion=motion, gains=gains,
                           flexible=flexible, plant_params=plant, model_params=nominal,
                           decoupler_backend="bps")
    ext = dec.REPORT_CONFIGURATIONS["extended [pi pi pi]"]
    out: dict[str, Any] = {}
    rows = []
    for name, (model, mp_est) in models.items():
        r = simulate(cl, decoupler_bps=model)
        met = r.metrics()
        margin = float(np.min(dec.decoupling_margins_db(
            dec.decoupled_frf(ext, [10.0], plant_params=plant, model_params=model))))
        worst = dec.worst_case_decoupling(
            model_error, ext, params=plant, model_params=model, check_interior=False,
            executor="serial", progress=False)
        out[name] = {"max_error_rad": [met[j]["max_error_rad"] for j in REVOLUTE_JOINTS],
                     "payload_estimate_kg": mp_est, "margin_db": margin,
                     "worst_case_margin_db": float(worst.margin_db), "status": str(r.status)}
        rows.append([name, mp_est, margin, float(worst.margin_db),
                     *out[name]["max_error_rad"]])
    out["lift"] = {"estimates_kg": {str(k): float(v.mass_estimate[-1]) for k, v in
                                    lifts.items()},
                   "max_error_m": {str(k): v.metrics()["max_error_m"] for k, v in
                                   lifts.items()}}
    notes = [f"Payload {payload_kg:g} kg at {lp:g} m from the wrist axis; lift {lift_m:g} m "
             f"with lam = {lam:g}, gamma = {gamma:g} on the stage with stiction and encoder "
             f"quantisation; arm: {outer_loop} ({'final' if gains is FINAL_GAINS else 'given'}"
             f" gains), motion {motion}, decoupler model set at run time.",
             "Report (App. G.2, Table G.3): 0.5 kg unknown to the decoupler loses the "
             "decoupling in the extended configuration."]
    out["study"] = Study("pick_and_move", f"Pick and move: {payload_kg:g} kg, motion {motion}",
                         ["decoupler model", "payload in model [kg]", "margin [dB]",
                          f"{100 * model_error:g} % worst margin [dB]",
                          *[f"{j} max err [rad]" for j in REVOLUTE_JOINTS]], rows, notes,
                         extras={"lifts": lifts})
    return out


def _chapter_7_parts(quick: bool) -> dict[str, Any]:
    """The studies of :func:`chapter_7_runs`, each a function of ``executor``."""
    dur = 5.0 if quick else 20.0
    return {
        "section_7_3": functools.partial(section_7_3, duration=dur),
        "fig_7_3": functools.partial(fig_7_3, duration=dur),
        "table_7_1": functools.partial(table_7_1, motions=TABLE_7_1_MOTIONS[:3] if quick
                                       else TABLE_7_1_MOTIONS),
        "fig_7_4": fig_7_4,
        "persistence": functools.partial(persistence_of_excitation, duration=dur),
    }


def chapter_7_runs(*, quick: bool = False, executor: Any = None) -> dict[str, Any]:
    """The ch. 7 studies made of independent vertical runs (every one of :func:`chapter_7`
    but pick and move): section 7.3, Fig. 7.3, Table 7.1, Fig. 7.4, persistence."""
    return {name: part(executor=executor) for name, part in _chapter_7_parts(quick).items()}


def chapter_7(*, quick: bool = False, executor: Any = None) -> dict[str, Any]:
    """Every ch. 7 reproduction (the data behind the report section): section 7.3, Fig. 7.3,
    Table 7.1, Fig. 7.4, persistence of excitation and pick and move. ``quick``: 5 s
    instead of 20 s runs and three Table 7.1 motions. ``executor``: where the independent
    vertical runs go (:func:`_vertical_runs`; the same numbers on any executor)."""
    return {**chapter_7_runs(quick=quick, executor=executor), "pick_and_move": pick_and_move()}


class Chapter7InBackground:
    """:func:`chapter_7_runs` computed in daemon threads while the caller does other work
    (the report's earlier sections): one thread per study, each only waiting for worker
    processes (``executor``, default the shared pool), so every study's runs are queued at
    once and the pool never idles between studies; on two cores the pool's runs fill the
    core the caller's serial work leaves idle. The numbers are :func:`chapter_7_runs`'s on
    any executor. :meth:`result` waits and returns them (or raises what a study raised,
    the first in the studies' order); ``wall_s`` is the time [s] from the start until the
    last study finished."""

    def __init__(self, *, quick: bool = False, executor: Any = "processes") -> None:
        self.quick = bool(quick)
        self.wall_s = math.nan
        self._t0 = time.perf_counter()
        parts = _chapter_7_parts(self.quick)
        self._names = list(parts)
        self._value: dict[str, Any] = {}
        self._error: dict[str, BaseException] = {}
        self._threads = [threading.Thread(target=self._run, args=(name, part, executor),
                                          name=f"chapter_7_{name}", daemon=True)
                         for name, part in parts.items()]
        for thread in self._threads:
            thread.start()

    def _run(self, name: str, part: Any, executor: Any) -> None:
        try:
            self._value[name] = part(executor=executor)
        except BaseException as err:     # handed to the caller by result()
            self._error[name] = err
        finally:
            self.wall_s = time.perf_counter() - self._t0

    def result(self) -> dict[str, Any]:
        """The studies of :func:`chapter_7_runs`, in its order (waits for the threads)."""
        for thread in self._threads:
            thread.join()
        for name in self._names:
            if name in self._error:
                raise self._error[name]
        return {name: self._value[name] for name in self._names}
