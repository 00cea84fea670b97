"""App. G: decoupling under model error and payload (Tables G.1-G.3), and beyond it.

:func:`tables_g` (the worst-case 10 Hz decoupling per error level, input and payload, report
beside ours) and :func:`decoupling_beyond_the_report` (the 7 % margin map over elbow x wrist
and the error level at which decoupling is lost per configuration).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..analysis import decoupling as dec
from ..constants import APP_G_ERROR
from ..parameters import REVOLUTE_JOINTS, ScaraParameters
from .study import Study


def _report_margin(col: Sequence[float], i: int) -> float:
    return col[i] - max(v for j, v in enumerate(col) if j != i)


def tables_g(*, executor: Any = "serial", check_interior: bool = True) -> list[Study]:
    """Tables G.1-G.3: worst-case decoupling at 10 Hz (velocity dB, the report's Gij =
    input i to output j) for model errors and payloads, report beside ours."""

    nominal = ScaraParameters.nominal()
    ext = dec.REPORT_CONFIGURATIONS["extended [pi pi pi]"]
    common = dict(executor=executor, progress=False)
    rows1, inside = [], []
    for (err, name), rep in dec.REPORT_TABLE_G1.items():
        r = dec.worst_case_decoupling(err, dec.REPORT_CONFIGURATIONS[name], input_joint=0,
                                      check_interior=check_interior, **common)
        ours = [float(r.velocity_gains_db[j, 0]) for j in range(3)]
        rows1.append([f"{100 * err:.0f} %", name, *rep, *ours, _report_margin(rep, 0),
                      float(r.margin_db),
                      None if not check_interior else bool(r.interior_worse)])
        if check_interior and r.interior_worse:
            inside.append(f"{100 * err:.0f} % {name}: a model error inside the box gives "
                          f"{r.interior_margin_db:.2f} dB, the worst corner "
                          f"{r.margin_db:.2f} dB.")
    interior = ("interior worse: whether a model error inside the +-error box (not one of "
                "its 512 sign corners, a local search) decouples worse than every corner; "
                "margin ours and the G columns are the worst corner's" +
                ("." if check_interior else "; not searched in this run (-)."))
    g1 = Study("table_g_1", "Table G.1: input to shoulder, worst case, velocity dB at 10 Hz",
               ["error", "configuration", "G11 rep", "G12 rep", "G13 rep", "G11 ours",
                "G12 ours", "G13 ours", "margin rep", "margin ours", "interior worse"],
               rows1, ["Differences: our parameters are Table K.4's with R3 = 0.25 m; the "
                       "report identified each entry by open-loop white-noise simulation with "
                       "encoder quantisation, which floors small cross terms (its -90 dB "
                       "entries); we linearise exactly. The worst margins, where decoupling "
                       "is decided, agree within 2 dB at 7-20 %.", interior, *inside])
    rows2 = []
    for i in (1, 2):
        rep = dec.REPORT_TABLE_G2[i]
        r = dec.worst_case_decoupling(APP_G_ERROR, ext, input_joint=i, check_interior=False,
                                      **common)
        ours = [float(r.velocity_gains_db[j, i]) for j in range(3)]
        rows2.append([REVOLUTE_JOINTS[i], *rep, *ours, _report_margin(rep, i),
                      float(r.margin_db)])
    g2 = Study("table_g_2", "Table G.2: extended, 7 %, worst case per input (velocity dB)",
               ["input", "Gi1 rep", "Gi2 rep", "Gi3 rep", "Gi1 ours", "Gi2 ours", "Gi3 ours",
                "margin rep", "margin ours"], rows2)
    rows3 = []
    plant = nominal.with_payload(0.5, dec.DEFAULT_PAYLOAD_DISTANCE)
    for i in range(3):
        rep = dec.REPORT_TABLE_G3[i]
        r = dec.worst_case_decoupling(0.05, ext, params=plant, model_params=nominal,
                                      input_joint=i, check_interior=False, **common)
        ours = [float(r.velocity_gains_db[j, i]) for j in range(3)]
        rows3.append([REVOLUTE_JOINTS[i], *rep, *ours, _report_margin(rep, i),
                      float(r.margin_db)])
    notes3 = [f"Payload 0.5 kg at Lp = {dec.DEFAULT_PAYLOAD_DISTANCE} m (our choice: the "
              "end-effector point), unknown to the decoupler, 5 % model error."]
    for mp, rep in ((0.0, None), (0.1, 2.0), (0.5, None)):
        pl = nominal.with_payload(mp, dec.DEFAULT_PAYLOAD_DISTANCE)
        r = dec.worst_case_decoupling(0.05, ext, params=pl, model_params=nominal,
                                      check_interior=False, **common)
        notes3.append(f"payload {mp:.1f} kg: worst margin over all inputs ours "
                      f"{r.margin_db:.1f} dB" + ("" if rep is None else
                                                  f" (report: {rep:.0f} dB)"))
    g3 = Study("table_g_3", "Table G.3: 0.5 kg payload, 5 % error, extended (velocity dB)",
               ["input", "Gi1 rep", "Gi2 rep", "Gi3 rep", "Gi1 ours", "Gi2 ours", "Gi3 ours",
                "margin rep", "margin ours"], rows3, notes3)
    return [g1, g2, g3]


def decoupling_beyond_the_report(*, n: int = 73, executor: Any = None,
                                 configurations: Sequence[str] | None = None
                                 ) -> dict[str, Any]:
    """Beyond App. G: the 7 % worst-case margin over elbow x wrist (an n x n grid over
    [-pi, pi], 5-degree steps by default, all 512 corners per point), and the error level at
    which decoupling (margin > 0 dB) is lost per configuration (names of
    ``REPORT_CONFIGURATIONS``; default all). Returns map, grid, loss_error, map_seconds."""

    grid = np.linspace(-math.pi, math.pi, n)
    t0 = time.perf_counter()
    mm = dec.margin_map(APP_G_ERROR, grid, grid, executor=executor, progress=False)
    seconds = time.perf_counter() - t0
    names = list(dec.REPORT_CONFIGURATIONS) if configurations is None else list(configurations)
    loss = {name: float(dec.decoupling_loss_error(dec.REPORT_CONFIGURATIONS[name],
                                                  executor=executor, progress=False))
            for name in names}
    return {"map": mm, "grid": grid, "loss_error": loss, "map_seconds": seconds}
