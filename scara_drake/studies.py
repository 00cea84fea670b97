"""The report's simulation studies, reproduced: Tables 4.1, 6.4, J.2 and Fig. 4.2.

Each function runs the closed loops and returns a :class:`Study` (a table with the report's
value beside ours, plus the time series behind it), so that scripts, the ``scara-drake
report`` job and tests share one implementation.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .diagrams import build_closed_loop
from .gains import FINAL_GAINS
from .parameters import REVOLUTE_JOINTS, ScaraParameters
from .simulation import SimulationResult, simulate
from .trajectory import motion, table_4_1_motion, table_j2_motion

__all__ = [
    "Study",
    "worst_case_model",
    "table_4_1",
    "table_6_4",
    "table_j2",
    "fig_4_2",
    "REPORT_TABLE_4_1",
    "REPORT_TABLE_6_4",
    "REPORT_TABLE_J_2",
]

#: Table 4.1: max error [rad] per joint, 7 % worst-case model.
REPORT_TABLE_4_1 = {"observer_corrector": (1e-4, 1e-4, 1e-4),
                    "pd_lowpass": (5e-3, 4e-4, 1.2e-3)}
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


@dataclass
class Study:
    """A reproduced table: header, rows (report beside ours), notes, and the runs."""

    name: str
    title: str
    header: list[str]
    rows: list[list[Any]]
    notes: list[str] = field(default_factory=list)
    runs: dict[str, SimulationResult] = field(default_factory=dict, repr=False)

    def format(self) -> str:
        def fmt(v: Any) -> str:
            if v is None:
                return "-"
            if isinstance(v, float):
                return f"{v:.3g}"
            return str(v)

        cells = [[fmt(v) for v in r] for r in self.rows]
        widths = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(self.header)]
        lines = [self.title, "  ".join(h.rjust(w) for h, w in zip(self.header, widths,
                                                                   strict=True))]
        lines += ["  ".join(c.rjust(w) for c, w in zip(row, widths, strict=True))
                  for row in cells]
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)


def worst_case_model(q: Sequence[float], error: float = 0.07,
                     params: ScaraParameters | None = None) -> ScaraParameters:
    """The decoupler model with the App. G worst-case error pattern at configuration q."""
    from .analysis.decoupling import worst_case_decoupling

    p = ScaraParameters.nominal() if params is None else params
    wc = worst_case_decoupling(error, q, params=p, check_interior=False, executor="serial")
    return p.perturbed(error, wc.signs)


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


def table_6_4(motions: Iterable[int] = range(1, 9), *, gains=FINAL_GAINS,
              flexible: bool = False, model_error: float | None = 0.07,
              fused: bool = False) -> Study:
    """Table 6.4: motions 1-8 with the final controller (Table 6.1 PD, 120 Hz lowpass,
    static integrator): max dynamic error [counts] and settling time [ms] per joint.

    ``flexible=False`` by default: our flexible modes are calibrated to the chapter-4
    simulation gains (Table I) and make the much stiffer chapter-6 gains unstable (see the
    README). ``model_error`` (default 0.07) gives the decoupler the App. G worst-case
    pattern at the motion's end configuration (the real robot's model is not perfect either);
    ``None`` a perfect model.
    """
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
    notes = [
        "Final controller of ch. 6 as we read Table 6.1 (gain and zero on encoder counts, "
        "integrator per sample; see scara_drake.gains), no flexible modes (they make these "
        "stiff gains unstable), decoupler with the 7 % App. G worst-case pattern at each "
        "motion's end configuration, no friction. The real robot's model error and "
        "resonances are unknown, so the comparison is of magnitude and ranking: motion 7 "
        "(all axes, folded to extended) has the largest errors in both.",
        "Settling time: from the instant the commanded velocity becomes zero until |e| stays "
        "below 50 counts (8e-5 rad).",
    ]
    return Study("table_6_4", "Table 6.4: max dynamic error [counts] and settling time [ms]",
                 header, rows, notes, runs)


def table_j2(*, flexible: bool = False) -> Study:
    """Table J.2 shape: decentralised PD (Table J.1) against the decoupled loop, folded to
    extended at 2 rad/s and 2 rad/s^2, max dynamic error [counts]."""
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
    if not flexible:
        notes.append("Without our flexible modes: with them the decentralised loop is "
                     "unstable (its wrist loop crosses over near 40 Hz, where App. J warns "
                     "of instability).")
    for s, r in runs.items():
        if not r.status.completed:
            notes.append(f"{s}: {r.status}")
    return Study("table_j_2", "Table J.2: max dynamic error [counts], 2 rad/s, 2 rad/s^2",
                 ["joint", "report (decentral.)"] + [f"ours {k}" for k in runs], rows,
                 notes, runs)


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


def plot_fig_4_2(data: dict[str, np.ndarray]):
    """Matplotlib figure of :func:`fig_4_2`'s signals (full run and a zoom, as in the report)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(9, 7), constrained_layout=True)
    t = data["t"]
    mid = t[np.argmax(np.abs(data["reference"]))] if t.size else 0.0
    for ax, (lo, hi) in zip(axes, ((t[0], t[-1]), (mid - 0.06, mid + 0.06)), strict=True):
        keep = (t >= lo) & (t <= hi)
        for name, style in (("raw", dict(lw=0.6, color="0.6")),
                            ("lowpass", dict(lw=1.2)), ("observed", dict(lw=1.2)),
                            ("substitute", dict(lw=1.2)),
                            ("true", dict(lw=1.0, color="k", ls="--"))):
            ax.plot(t[keep], data[name][keep], label=name, **style)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("velocity [rad/s]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(ncol=5, fontsize=8)
    axes[0].set_title("Fig. 4.2: shoulder velocity signals, Table 4.1 motion, 7 % model")
    axes[1].set_title("zoom around peak velocity")
    return fig


def _max_abs(x: np.ndarray) -> float:
    return float(np.max(np.abs(x))) if x.size else math.nan
