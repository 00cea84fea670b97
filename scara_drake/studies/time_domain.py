"""Ch. 6 and App. J: the final controller in the time domain (Tables 6.4 and J.2).

:func:`table_6_4` (motions 1-8 of Fig. 6.6 with the final controller of Table 6.1: max
dynamic error and settling time per joint) and :func:`table_j2` (the decentralised PD of
Table J.1 against the decoupled loops, folded to extended).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np

from .. import constants, dynamics
from ..analysis.uncertainty import worst_case_model
from ..diagrams import build_closed_loop
from ..gains import DECENTRALIZED_GAINS, FINAL_GAINS
from ..parameters import REVOLUTE_JOINTS, ScaraParameters
from ..simulation import simulate
from ..trajectory import motion, table_j2_motion
from .study import Study
from .twin import table_6_4_twin, table_j2_twin

#: Table 6.4: motion -> (max dynamic error [counts] S/E/W, settling time [ms] S/E/W).
#: The printed table has no row for motion 2.
REPORT_TABLE_6_4 = {
    1: ((137, 199, 845), (1, 1, 251)),
    3: ((188, 852, 350), (1, 531, 285)),
    4: ((202, 709, 171), (14, 742, 105)),
    5: ((350, 727, 479), (1, 879, 378)),
    6: ((373, 59, 362), (92, 1, 108)),
    7: ((622, 2433, 3908), (302, 756, 286)),
    8: ((190, 361, 506), (265, 686, 293)),
}
#: Table J.2: max dynamic error [counts], decentralised PD, folded -> extended, three links
#: at 2 rad/s and 2 rad/s^2.
REPORT_TABLE_J_2 = (535, 659, 1617)


def _hz(gains) -> str:
    """The gains' wd per joint [Hz], for a note."""
    return " / ".join(f"{w:.3g}" for w in getattr(gains, "wd_hz", ()))


def table_6_4(motions: Iterable[int] = range(1, 9), *, gains=FINAL_GAINS,
              flexible: Any = True, model_error: float | None = constants.APP_G_ERROR,
              fused: bool = False, twin: bool = False) -> Study:
    """Table 6.4: motions 1-8 with the final controller (Table 6.1 PD, 120 Hz lowpass,
    static integrator): max dynamic error [counts] and settling time [ms] per joint.

    ``flexible``: the default (fitted) flexible modes, with which the chapter-6 gains are
    stable (``False``: none; Table I's modes would make them unstable). ``model_error``
    (default 0.07) gives the decoupler the App. G worst-case pattern at the motion's end
    configuration (the real robot's model is not perfect either); ``None`` a perfect model.
    ``twin=True``: on the calibrated twin (:func:`scara_drake.studies.twin.table_6_4_twin`).
    """
    if twin:
        return table_6_4_twin([n for n in motions if n in REPORT_TABLE_6_4])
    rows, runs = [], {}
    for n in motions:
        m = motion(n)
        model = None if model_error is None else worst_case_model(m.q_end, model_error)
        cl = build_closed_loop(outer_loop="pd", motion=m, gains=gains, model_params=model,
                               flexible=flexible, fused=fused)
        r = simulate(cl)
        runs[f"motion_{n}"] = r
        met = r.metrics()
        rep = REPORT_TABLE_6_4.get(n)
        row: list[Any] = [n]
        for j, name in enumerate(REVOLUTE_JOINTS):
            row += [None if rep is None else rep[0][j], round(met[name]["max_error_counts"])]
        for j, name in enumerate(REVOLUTE_JOINTS):
            st = met[name]["settling_time_s"]
            row += [None if rep is None else rep[1][j],
                    None if st is None else round(1000 * st)]
        rows.append(row)
    header = ["motion"] + [f"{j[0].upper()} err {w}" for j in REVOLUTE_JOINTS
                           for w in ("rep", "ours")] \
        + [f"{j[0].upper()} settle ms {w}" for j in REVOLUTE_JOINTS for w in ("rep", "ours")]
    model_text = "a perfect decoupler model" if not model_error else (
        f"decoupler with the {100 * model_error:g} % App. G worst-case pattern at each "
        "motion's end configuration")
    notes = [
        ("Final controller of ch. 6 as we read Table 6.1 (gain and zero on encoder counts, "
         "integrator per sample; see scara_drake.gains), " if gains == FINAL_GAINS else
         f"The given outer-loop gains (wd {_hz(gains)} Hz), not Table 6.1's; ")
        + ("the default (fitted) flexible modes" if flexible is True else
           "no flexible modes" if flexible is False else "the given flexible modes")
        + f", {model_text}, no friction. The real robot's model error and "
        "resonances are unknown, so the comparison is of magnitude and ranking: motion 7 "
        "(all axes, folded to extended) has the largest errors in both.",
        "Settling time: from the instant the commanded velocity becomes zero until |e| stays "
        "below 8e-5 rad (at most 50 counts on the report's encoder).",
    ]
    return Study("table_6_4", "Table 6.4: max dynamic error [counts] and settling time [ms]",
                 header, rows, notes, runs)


def table_j2(*, flexible: Any = True, twin: bool = False) -> Study:
    """Table J.2 shape: decentralised PD (Table J.1) against the decoupled loop, folded to
    extended at 2 rad/s and 2 rad/s^2, max dynamic error [counts]. ``twin=True``: both
    cases on the calibrated twin (:func:`scara_drake.studies.twin.table_j2_twin`)."""
    if twin:
        return table_j2_twin()
    m = table_j2_motion()
    runs = {
        "decentralized": simulate(build_closed_loop(outer_loop="decentralized", motion=m,
                                                    flexible=flexible, error_bound_rad=0.5)),
        "pd (decoupled)": simulate(build_closed_loop(outer_loop="pd", motion=m,
                                                     flexible=flexible)),
        "observer_corrector (decoupled)": simulate(build_closed_loop(
            outer_loop="observer_corrector", motion=m, flexible=flexible)),
    }
    rows = []
    for j, name in enumerate(REVOLUTE_JOINTS):
        row: list[Any] = [name, REPORT_TABLE_J_2[j]]
        for r in runs.values():
            row.append(round(r.metrics()[name]["max_error_counts"]))
        rows.append(row)
    notes = ["Decentralised PD of Table J.1 converted with the final Ktau2dac (App. J), no "
             "decoupler; the decoupled loops use the Table I gains."]
    if flexible is False:
        notes.append("Without flexible modes.")
    t = np.linspace(0.0, m.duration, 2000)
    tau = dynamics.inverse_dynamics(*m.evaluate(t), ScaraParameters.nominal())
    quasi = np.max(np.abs(tau), axis=0) / np.asarray(DECENTRALIZED_GAINS.kp) \
        * constants.ENCODER_COUNTS_PER_REV / (2 * math.pi)
    notes.append("The decentralised errors are set by the rigid loop: with pure PD "
                 "feedback the error is about the torque the move needs divided by kp ("
                 + " / ".join(f"{v:.0f}" for v in quasi) + " counts); the report's smaller "
                 "shoulder and elbow errors need stiffer loops or a feed-forward App. J does "
                 "not mention, not other resonances.")
    for s, r in runs.items():
        if not r.status.completed:
            notes.append(f"{s}: {r.status}")
    return Study("table_j_2", "Table J.2: max dynamic error [counts], 2 rad/s, 2 rad/s^2",
                 ["joint", "report (decentral.)"] + [f"ours {k}" for k in runs], rows,
                 notes, runs)
