"""Ch. 4 and App. I: the decoupled loops shaped and compared (Table 4.1, Fig. 4.2,
Tables I.1-I.3).

:func:`table_4_1` (PD + observer-corrector against PD + lowpass, 7 % worst-case model),
:func:`fig_4_2` (the velocity signals of both loops) and :func:`tables_i` (the largest gains
meeting the 6 dB rule in every configuration, per outer-loop structure).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..analysis.loops import CONFIGURATIONS, tune
from ..analysis.uncertainty import worst_case_model
from ..constants import APP_G_ERROR
from ..diagrams import build_closed_loop
from ..parameters import REVOLUTE_JOINTS
from ..simulation import simulate
from ..trajectory import table_4_1_motion
from .study import Study
from .twin import tables_i_twin

#: Table 4.1: max error [rad] per joint, 7 % worst-case model.
REPORT_TABLE_4_1 = {"observer_corrector": (1e-4, 1e-4, 1e-4),
                    "pd_lowpass": (5e-3, 4e-4, 1.2e-3)}


def table_4_1(*, fused: bool = True) -> Study:
    """Table 4.1: shoulder moves pi (others extended), 10 rad/s, 10 rad/s^2, 7 % worst case.

    Max error per joint for PD + observer-corrector against PD + lowpass (gains of Tables
    I.1-I.3, flexible modes, quantiser, delay, DAC).
    """
    m = table_4_1_motion()
    model = worst_case_model(m.q_start)
    runs = {s: simulate(build_closed_loop(outer_loop=s, motion=m, model_params=model,
                                          fused=fused))
            for s in ("observer_corrector", "pd_lowpass")}
    mo, ml = runs["observer_corrector"].metrics(), runs["pd_lowpass"].metrics()
    rows = []
    for j, name in enumerate(REVOLUTE_JOINTS):
        eo, el = mo[name]["max_error_rad"], ml[name]["max_error_rad"]
        rows.append([name, REPORT_TABLE_4_1["observer_corrector"][j], eo,
                     REPORT_TABLE_4_1["pd_lowpass"][j], el, el / eo])
    notes = [
        "7 % worst-case decoupler model (App. G pattern at the start configuration); "
        "flexible modes, encoder quantiser, 5/24 ms computation delay and 16-bit DAC.",
        "The report's 1e-4 rad on every joint is not reachable for the elbow with its own "
        "Table I.2 gains (wd = 4 Hz): with a 7 % model the residual coupling from the "
        "shoulder's 10 rad/s^2 (decoupling margin about 7 dB, App. G) alone demands "
        "several mrad of elbow error at that bandwidth.",
    ]
    for s, r in runs.items():
        if not r.status.completed:
            notes.append(f"{s}: {r.status}")
    return Study("table_4_1", "Table 4.1: max error [rad], 7 % worst-case model",
                 ["joint", "OC report", "OC ours", "LP report", "LP ours", "LP/OC ours"],
                 rows, notes, runs)


def fig_4_2(*, joint: str = "shoulder", fused: bool = True) -> dict[str, np.ndarray]:
    """Fig. 4.2: raw, lowpass, observed and substitute velocity against the true one.

    The Table 4.1 motion with the 7 % worst-case model: raw, observed and substitute
    velocities from the observer-corrector loop, the lowpass velocity from the PD + lowpass
    loop. Returns time and the velocity signals [rad/s] of ``joint``.
    """
    j = REVOLUTE_JOINTS.index(joint)
    m = table_4_1_motion()
    model = worst_case_model(m.q_start)
    oc = simulate(build_closed_loop(outer_loop="observer_corrector", motion=m,
                                    model_params=model, fused=fused))
    lp = simulate(build_closed_loop(outer_loop="pd_lowpass", motion=m, model_params=model,
                                    fused=fused))
    n = min(oc.t.size, lp.t.size)
    return {"t": oc.t[:n], "true": oc.qd_true[:n, j], "reference": oc.qd_ref[:n, j],
            "raw": oc.qd_raw[:n, j], "lowpass": lp.qd_lowpass[:n, j],
            "observed": oc.qd_observed[:n, j], "substitute": oc.qd_substitute[:n, j]}


def tables_i(*, configurations: dict[str, Sequence[float]] | None = None,
             model_error: float = APP_G_ERROR, iterations: int = 14, twin: bool = False) -> Study:
    """Tables I.1-I.3: the largest gains meeting the 6 dB rule in every configuration with
    the worst-case model, per structure, with the achieved crossover beside the report's.
    ``twin=True``: on the calibrated twin (:func:`scara_drake.studies.twin.tables_i_twin`)."""
    if twin:
        return tables_i_twin()

    cfgs = CONFIGURATIONS if configurations is None else configurations
    models = {name: worst_case_model(q, model_error) for name, q in cfgs.items()}
    rows = []
    tuned = {}
    for structure in ("pd", "pd_lowpass", "observer_corrector"):
        res = tune(structure, configurations=cfgs, model_params=models,
                   iterations=iterations)
        tuned[structure] = res
        for row in res.table():
            rows.append([structure, row["joint"], row["report_wd_hz"], row["wd_hz"],
                         row["report_crossover_hz"], row["crossover_hz"],
                         row["sensitivity_peak_db"], row["worst_configuration"]])
    notes = [
        "Tuner: a joint's wd (with its observer and corrector for the observer-corrector; "
        "the lowpass stays at Table I's) scales from the report's Table I values; bisection "
        "finds the largest scale whose "
        "sensitivity peak is <= 6 dB in every configuration with that configuration's "
        + (f"{100 * model_error:g} % worst-case model" if model_error else
           "perfect decoupler model (no model error)")
        + " (sampled-data loop with ZOH, 5/24 ms delay, flexible modes).",
        "Our flexible modes were chosen so that the PD row reproduces Table I's PD; the "
        "report's own PD + lowpass gains give sensitivity peaks of 8-12 dB in our loop.",
    ]
    return Study("tables_i", "Tables I.1-I.3: gains [Hz] and crossover [Hz], 6 dB rule",
                 ["structure", "joint", "wd rep", "wd ours", "crossover rep",
                  "crossover ours", "Ms ours [dB]", "worst config"], rows, notes,
                 extras={"tuned": tuned, "models": models})
