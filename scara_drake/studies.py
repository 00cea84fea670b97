"""The report's simulation studies, reproduced: Tables 4.1, 6.4, J.2 and Fig. 4.2.

Each function runs the closed loops and returns a :class:`Study` (a table with the report's
value beside ours, plus the time series behind it), so that scripts, the ``scara-drake
report`` job and tests share one implementation.
"""

from __future__ import annotations

import dataclasses as _dataclasses
import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from . import constants, dynamics, identification
from .analysis import decoupling as dec
from .analysis import loops as _loops
from .analysis.decoupling import corner_signs as _corner_signs
from .analysis.inner_loops import inner_loop_margins as _inner_loop_margins
from .analysis.loops import CONFIGURATIONS, tune
from .analysis.sweeps import map_tasks
from .analysis.uncertainty import worst_case_decoupling_signs, worst_case_model
from .constants import COUNTS_PER_RAD
from .diagrams import ClosedLoop, ClosedLoopOptions, build_closed_loop
from .gains import DECENTRALIZED_GAINS, FINAL_GAINS, OuterLoopGains
from .identification.flexible_fit import check_flexible_model
from .parameters import INERTIAL_FIELDS, REVOLUTE_JOINTS, ScaraParameters
from .simulation import SimulationResult, simulate
from .systems.actuators import DEFAULT_MOTOR as _DEFAULT_MOTOR
from .systems.flexible import fitted_flexible_model, table_i_flexible_model
from .systems.inner_loops import make_inner_loop as _make_inner_loop
from .systems.inner_loops import set_inner_loop_model as _set_inner_loop_model
from .systems.lssvm import excitation_data as _excitation_data
from .systems.lssvm import fit_lssvm as _fit_lssvm
from .trajectory import MoveSequence as _MoveSequence
from .trajectory import motion, resolve_motion, table_4_1_motion, table_j2_motion
from .vertical import (
    FrictionModel,
    build_vertical_loop,
    move_reference,
    sequence_reference,
    simulate_vertical,
    step_reference,
)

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
    "TimeDomainWorstCase",
    "time_domain_worst_case",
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
    extras: dict[str, Any] = field(default_factory=dict, repr=False)

    def format(self) -> str:
        """The table as aligned plain text with its notes (for terminals)."""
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
              flexible: Any = True, model_error: float | None = 0.07,
              fused: bool = False) -> Study:
    """Table 6.4: motions 1-8 with the final controller (Table 6.1 PD, 120 Hz lowpass,
    static integrator): max dynamic error [counts] and settling time [ms] per joint.

    ``flexible``: the default (fitted) flexible modes, with which the chapter-6 gains are
    stable (``False``: none; Table I's modes would make them unstable). ``model_error``
    (default 0.07) gives the decoupler the App. G worst-case pattern at the motion's end
    configuration (the real robot's model is not perfect either); ``None`` a perfect model.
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
        "integrator per sample; see scara_drake.gains), "
        + ("the default (fitted) flexible modes" if flexible is True else
           "no flexible modes" if flexible is False else "the given flexible modes")
        + ", decoupler with the 7 % App. G worst-case pattern at each "
        "motion's end configuration, no friction. The real robot's model error and "
        "resonances are unknown, so the comparison is of magnitude and ranking: motion 7 "
        "(all axes, folded to extended) has the largest errors in both.",
        "Settling time: from the instant the commanded velocity becomes zero until |e| stays "
        "below 50 counts (8e-5 rad).",
    ]
    return Study("table_6_4", "Table 6.4: max dynamic error [counts] and settling time [ms]",
                 header, rows, notes, runs)


def table_j2(*, flexible: Any = True) -> Study:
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


def new_figure(nrows: int = 1, ncols: int = 1, *, figsize=None, constrained_layout=False,
              **kw):
    """``plt.subplots`` without pyplot: a bare Figure (no global state, any backend)."""
    fig = Figure(figsize=figsize, layout="constrained" if constrained_layout else None)
    return fig, fig.subplots(nrows, ncols, **kw)


def plot_fig_4_2(data: dict[str, np.ndarray]):
    """Matplotlib figure of :func:`fig_4_2`'s signals (full run and a zoom, as in the report)."""
    fig, axes = new_figure(2, 1, figsize=(9, 7), constrained_layout=True)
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


# ----------------------------------------------------------------------------- App. G
def _report_margin(col: Sequence[float], i: int) -> float:
    return col[i] - max(v for j, v in enumerate(col) if j != i)


def tables_g(*, executor: Any = "serial", check_interior: bool = True) -> list[Study]:
    """Tables G.1-G.3: worst-case decoupling at 10 Hz (velocity dB, the report's Gij =
    input i to output j) for model errors and payloads, report beside ours."""

    nominal = ScaraParameters.nominal()
    ext = dec.REPORT_CONFIGURATIONS["extended [pi pi pi]"]
    common = dict(executor=executor, progress=False)
    rows1 = []
    for (err, name), rep in dec.REPORT_TABLE_G1.items():
        r = dec.worst_case_decoupling(err, dec.REPORT_CONFIGURATIONS[name], input_joint=0,
                                      check_interior=check_interior, **common)
        ours = [float(r.velocity_gains_db[j, 0]) for j in range(3)]
        rows1.append([f"{100 * err:.0f} %", name, *rep, *ours, _report_margin(rep, 0),
                      float(r.margin_db),
                      None if not check_interior else bool(r.interior_worse)])
    g1 = Study("table_g_1", "Table G.1: input to shoulder, worst case, velocity dB at 10 Hz",
               ["error", "configuration", "G11 rep", "G12 rep", "G13 rep", "G11 ours",
                "G12 ours", "G13 ours", "margin rep", "margin ours", "interior worse"],
               rows1, ["Differences: our parameters are Table K.4's with R3 = 0.25 m; the "
                       "report identified each entry by open-loop white-noise simulation with "
                       "encoder quantisation, which floors small cross terms (its -90 dB "
                       "entries); we linearise exactly. The worst margins, where decoupling "
                       "is decided, agree within 2 dB at 7-20 %."])
    rows2 = []
    for i in (1, 2):
        rep = dec.REPORT_TABLE_G2[i]
        r = dec.worst_case_decoupling(0.07, ext, input_joint=i, check_interior=False, **common)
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
    mm = dec.margin_map(0.07, grid, grid, executor=executor, progress=False)
    seconds = time.perf_counter() - t0
    names = list(dec.REPORT_CONFIGURATIONS) if configurations is None else list(configurations)
    loss = {name: float(dec.decoupling_loss_error(dec.REPORT_CONFIGURATIONS[name],
                                                  executor=executor, progress=False))
            for name in names}
    return {"map": mm, "grid": grid, "loss_error": loss, "map_seconds": seconds}


# ----------------------------------------------------------------------------- App. I
def tables_i(*, configurations: dict[str, Sequence[float]] | None = None,
             model_error: float = 0.07, iterations: int = 14) -> Study:
    """Tables I.1-I.3: the largest gains meeting the 6 dB rule in every configuration with
    the worst-case model, per structure, with the achieved crossover beside the report's."""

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
        "sensitivity peak is <= 6 dB in every configuration with that configuration's 7 % "
        "worst-case model (sampled-data loop with ZOH, 5/24 ms delay, flexible modes).",
        "Our flexible modes were chosen so that the PD row reproduces Table I's PD; the "
        "report's own PD + lowpass gains give sensitivity peaks of 8-12 dB in our loop.",
    ]
    return Study("tables_i", "Tables I.1-I.3: gains [Hz] and crossover [Hz], 6 dB rule",
                 ["structure", "joint", "wd rep", "wd ours", "crossover rep",
                  "crossover ours", "Ms ours [dB]", "worst config"], rows, notes,
                 extras={"tuned": tuned, "models": models})


# ----------------------------------------------------------------------------- ch. 7
# The vertical stage (ch. 7, App. N) and the payload estimate fed to the decoupler.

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
#: The initial mass estimate [kg] that gives section 7.3's 6 mm (the report omits it).
SECTION_7_3_INITIAL_MASS_KG = 17.0


def _vertical_run(controller: str, reference: Any, duration: float | None = None, **kw):
    return simulate_vertical(build_vertical_loop(controller, reference, **kw), duration)


def section_7_3(*, duration: float = 20.0,
                initial_mass_kg: float = SECTION_7_3_INITIAL_MASS_KG) -> Study:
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
    for pname, pkw in plants.items():
        for cname, ckw in cases.items():
            r = _vertical_run("mrac", ref, duration, gamma=30.0,
                              initial_mass_kg=initial_mass_kg, **pkw, **ckw)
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
            stiction: bool = False) -> dict[str, Any]:
    """Fig. 7.3: error and mass estimate for the controller friction models (95, 1100),
    (100, 1200) and (0, 0) on the plant's (100, 1200), lam 10, gamma 30, 0.01 m step.

    Returns {"t": [s], "cases": {label: {"error_m", "mass_kg"}}, "study": Study}.
    """
    ref = step_reference(0.01)
    cases, rows, runs = {}, [], {}
    for fc, fv in FIG_7_3_CASES:
        label = f"fc={fc:g} fv={fv:g}"
        r = _vertical_run("mrac", ref, duration, lam=10.0, gamma=30.0,
                          initial_mass_kg=initial_mass_kg, stiction=stiction,
                          model_friction=FrictionModel(fc, fv))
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


def plot_fig_7_3(data: dict[str, Any]):
    """Matplotlib figure of :func:`fig_7_3`'s data (error and estimate, as the report)."""
    fig, (ax1, ax2) = new_figure(2, 1, figsize=(8, 6), sharex=True, constrained_layout=True)
    for label, c in data["cases"].items():
        n = min(data["t"].size, c["error_m"].size)
        ax1.plot(data["t"][:n], c["error_m"][:n], label=label, lw=1)
        ax2.plot(data["t"][:n], c["mass_kg"][:n], label=label, lw=1)
    ax1.set_ylabel("error z - z_ref [m]")
    ax1.set_title("Fig. 7.3: MRAC, 0.01 m step, influence of the friction parameters")
    ax1.legend()
    ax2.set_ylabel("mass estimate [kg]")
    ax2.set_xlabel("time [s]")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    return fig


def table_7_1(*, motions: Sequence[tuple[float, float, float]] = TABLE_7_1_MOTIONS,
              payload_kg: float = 2.3, noise_counts: float = 1.0, seed: int = 0,
              stribeck: tuple[float, float] = STRIBECK, lam: float = 200.0,
              gamma: float = 200.0, initial_mass_kg: float = 21.0,
              dwell_s: float = 0.2) -> Study:
    """Table 7.1's spread: the estimate per motion without and with ``payload_kg``.

    The plant has stiction and the Stribeck peak ``stribeck``, the controller the simple
    model (100 N, 1200 N s/m); encoder noise ``noise_counts`` (standard deviation) drawn
    with ``seed + motion``; lam = gamma = 200 and 21 kg initially (section 7.4). Up moves
    start at 0.2 m, down moves at 0.6 m; the estimate is read ``dwell_s`` after the move.
    """
    plant = FrictionModel(stribeck=stribeck)
    est: dict[str, list[float]] = {"none": [], "payload": []}
    runs = {}
    for n, (d, v, a) in enumerate(motions, start=1):
        ref = move_reference(d, v, a)
        for key, mp in (("none", 0.0), ("payload", payload_kg)):
            r = _vertical_run("mrac", ref, ref.duration + dwell_s, lam=lam, gamma=gamma,
                              initial_mass_kg=initial_mass_kg, payload_kg=mp,
                              plant_friction=plant, encoder_noise_counts=noise_counts,
                              seed=seed + n, start_m=0.2 if d > 0 else 0.6)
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
            settle_s: float = 1.5, mrac: dict[str, float] | None = None) -> dict[str, Any]:
    """Fig. 7.4: PD (App. N, Table N.1) against the MRAC on the 90 mm/s move, error in
    encoder counts. The MRAC runs with section 7.4's final setting (lam = 400, no
    adaptation, 21 kg) unless ``mrac`` gives lam / gamma / initial_mass_kg. The plant has
    stiction and the simple friction."""
    ref = move_reference(distance_m, v_max, a_max)
    mk = dict(lam=400.0, gamma=0.0, initial_mass_kg=21.0) if mrac is None else dict(mrac)
    runs = {"PD": _vertical_run("pd", ref, ref.duration + settle_s, start_m=0.2),
            "MRAC": _vertical_run("mrac", ref, ref.duration + settle_s, start_m=0.2, **mk)}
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


def plot_fig_7_4(data: dict[str, Any]):
    """Matplotlib figure of :func:`fig_7_4`'s errors [counts] against time [ms]."""
    fig, ax = new_figure(figsize=(8, 4), constrained_layout=True)
    for name, e in data["errors_counts"].items():
        n = min(e.size, data["t"].size)
        ax.plot(1e3 * data["t"][:n], e[:n], label=name, lw=1)
    ax.set_xlabel("time [ms]")
    ax.set_ylabel("error [counts]")
    ax.set_title("Fig. 7.4: PD versus adaptive control, 90 mm/s")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return fig


def persistence_of_excitation(*, duration: float = 20.0,
                              gamma: tuple[float, float, float] = (100.0, 2e4, 5e6),
                              lam: float = 50.0) -> Study:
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
    for name, ref in refs.items():
        r = _vertical_run("mrac", ref, duration, lam=lam, gamma=gamma, initial_mass_kg=18.0,
                          model_friction=model, stiction=False, start_m=0.2,
                          plant_friction=FrictionModel(velocity_tolerance=eps))
        runs[name] = r
        # during a constant-velocity cruise the regressor is [g, 1, v]: only phi . v is seen
        mid = int(np.argmin(np.abs(r.t - 0.5 * min(ref.duration, duration))))
        v = np.array([9.81, 1.0, r.zd_ref[mid]])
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
    ref = move_reference(lift_m, 0.1, 1.0)
    lifts = {mp: _vertical_run("mrac", ref, ref.duration, lam=lam, gamma=gamma,
                               initial_mass_kg=nominal.vertical_mass, payload_kg=mp,
                               start_m=0.2) for mp in (0.0, payload_kg)}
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


def chapter_7(*, quick: bool = False) -> dict[str, Any]:
    """Every ch. 7 reproduction (the data behind the report section): section 7.3, Fig. 7.3,
    Table 7.1, Fig. 7.4, persistence of excitation and pick and move. ``quick``: 5 s
    instead of 20 s runs and three Table 7.1 motions."""
    dur = 5.0 if quick else 20.0
    return {
        "section_7_3": section_7_3(duration=dur),
        "fig_7_3": fig_7_3(duration=dur),
        "table_7_1": table_7_1(motions=TABLE_7_1_MOTIONS[:3] if quick else
                               TABLE_7_1_MOTIONS),
        "fig_7_4": fig_7_4(),
        "persistence": persistence_of_excitation(duration=dur),
        "pick_and_move": pick_and_move(),
    }


# ------------------------------------------------------------ identification (2.3, 6.3, K)
#: Tables 6.3 / K.1-K.3: mean over motions 2-7 of the max dynamic error [counts], S / E / W,
#: per decoupler model and Ktau2dac set of the controller.
REPORT_TABLE_6_3: dict[str, tuple[int, int, int]] = {
    "SolidEdge, Ktau tuned": (376, 829, 941),
    "SolidEdge, Ktau measured": (313, 702, 1131),
    "SolidEdge, Ktau final": (305, 788, 1088),
    "spectra fit, Ktau final": (287, 762, 991),
    "prototype 1 (K.4 Old), Ktau tuned": (485, 790, 1306),
}

#: Push-test forces [N] of Figs. D.1-D.3 (shoulder, elbow, wrist).
_PUSH_FORCES_N = ((10.0, 20.0, 30.0), (10.0, 20.0), (6.0, 10.0))

#: The motions Tables K.1-K.3 average over (motion 1 is missing there).
REPORT_TABLE_6_3_MOTIONS: tuple[int, ...] = (2, 3, 4, 5, 6, 7)


def identify_routes(*, truth: ScaraParameters | None = None,
                    cad: ScaraParameters | None = None, seed: int = 0,
                    excitation_s: float = 20.0, spectra_s: float = 30.0,
                    flexible: bool = True) -> dict[str, Any]:
    """Identify the simulated robot by each of the report's routes (sections 2.3, App. D).

    The robot (``truth``, default Table 2.2's "spectra fit" column, resonances of section
    2.4 when ``flexible``, amplifier Ktau2dac = Table 6.2's final values) is unknown to the
    estimators; the controller starts from the CAD model (``cad``, default nominal =
    Table 2.2's SolidEdge column) and Table 2.1's calculated Ktau2dac. Routes:

    * ``spectra5`` / ``spectra6``: clamped-joint spectra at the report's five
      configurations (a3 = a4 needed) and with a sixth, q = [0, 0, pi] (not needed);
    * ``ls``: least squares (eq. 2.5) on a closed-loop run along an optimised excitation
      (observer-corrector of Table I, CAD decoupler, quantised encoders, DAC, delay);
    * ``ktau``: the push test of App. D per joint at Figs. D.1-D.3's forces.

    Returns a dict with those results, ``truth``, ``cad``, ``excitation`` and the
    identified decoupler models ``models`` (name -> ScaraParameters).
    """
    ident = identification
    p_true = ident.spectra_fit_parameters() if truth is None else truth
    p_cad = ScaraParameters.nominal() if cad is None else cad
    ms = []
    configs = [*ident.REPORT_SPECTRA_CONFIGURATIONS.items(),
               ("J_F", ("shoulder", (0.0, 0.0, math.pi)))]
    for k, (name, (joint, q)) in enumerate(configs):
        ms.append(ident.simulate_clamped_spectrum(joint, q, plant_params=p_true,
                                                  flexible=flexible, duration_s=spectra_s,
                                                  seed=seed + k, name=name))
    spectra5 = ident.fit_spectra(ms[:5], r1_over_r2=p_cad.R1 / p_cad.R2)
    spectra6 = ident.fit_spectra(ms)
    exc = ident.excitation_trajectory(excitation_s, seed=seed)
    run = ident.simulate_excitation_run(exc, plant_params=p_true, model_params=p_cad,
                                        outer_loop="observer_corrector", flexible=flexible,
                                        ktau2dac_amplifier=constants.KTAU2DAC_FINAL,
                                        ktau2dac_controller=constants.KTAU2DAC_FINAL)
    ls = ident.estimate_base_parameters(run.t, run.q, run.tau, tau_shift_s=run.tau_shift_s)
    ktau = []
    for name, forces in zip(REVOLUTE_JOINTS, _PUSH_FORCES_N, strict=True):
        recs = ident.simulate_push_test(name, forces, flexible=flexible,
                                        ktau2dac_amplifier=constants.KTAU2DAC_FINAL,
                                        ktau2dac_controller=constants.KTAU2DAC_CALCULATED,
                                        plant_params=p_true, duration_s=2.0, record_s=0.5)
        ktau.append(ident.estimate_ktau2dac(forces, recs))
    models = {"spectra (5 configurations)": ident.parameters_from_bps(spectra5.bps,
                                                                      prior=p_cad),
              "spectra (6 configurations)": ident.parameters_from_bps(spectra6.bps,
                                                                      prior=p_cad),
              "least squares (eq. 2.5)": ls.parameters(prior=p_cad)}
    return {"truth": p_true, "cad": p_cad, "spectra5": spectra5, "spectra6": spectra6,
            "ls": ls, "ktau": ktau, "excitation": exc, "run": run, "models": models}


def table_2_2_identification(routes: dict[str, Any] | None = None, **kw: Any) -> Study:
    """Table 2.2 reproduced: the base parameters by each route against the simulated truth
    (the report's "spectra fit" column), beside the report's SolidEdge column."""
    r = identify_routes(**kw) if routes is None else routes
    truth = r["truth"].bps()
    cols = {"spectra, 5 config.": r["spectra5"].bps, "spectra, 6 config.": r["spectra6"].bps,
            "least squares": r["ls"].bps}
    rows = []
    for k, name in enumerate(identification.BPS_NAMES):
        row: list[Any] = [name, identification.TABLE_2_2_SOLIDEDGE[k],
                          identification.TABLE_2_2_SPECTRA_FIT[k], float(truth[k])]
        for est in cols.values():
            row += [float(est[k]), 100.0 * float(est[k] / truth[k] - 1.0)]
        rows.append(row)
    header = ["param", "SolidEdge rep", "spectra fit rep", "truth ours"]
    for c in cols:
        header += [c, "err %"]
    notes = [
        "The simulated robot's truth is the report's spectra-fit column; the estimators see "
        "only simulated, quantised data (4e6 counts/rev, 16-bit DAC, 1 kHz, computation "
        "delay, resonances of section 2.4).",
        f"Spectra: {r['spectra5'].constraint}; with a sixth shoulder configuration q = "
        "[0, 0, pi] the measurements determine a3 and a4 separately (no constraint).",
        f"Least squares: excitation of {r['excitation'].duration:g} s, scaled regressor "
        f"condition number {r['ls'].condition_number:.3g}; closed loop with the SolidEdge "
        "decoupler.",
    ]
    kt = r["ktau"]
    notes.append("Ktau2dac by the push test (App. D; truth Table 6.2 final 131 / 283 / 356, "
                 "controller starting from the calculated 104.5 / 256 / 339): "
                 + " / ".join(f"{e.value:.1f}" for e in kt) + " counts per N m.")
    return Study("table_2_2_identification", "Table 2.2: base parameters [kg m^2] by route",
                 header, rows, notes, extras={"routes": r})


def _app_g_margin(plant: ScaraParameters, model: ScaraParameters,
                  k_ctrl: Sequence[float], k_amp: Sequence[float]) -> float:
    """Worst decoupling margin [dB] at 10 Hz over App. G's four configurations."""
    gain = np.asarray(k_ctrl, dtype=float) / np.asarray(k_amp, dtype=float)
    worst = math.inf
    for q in dec.REPORT_CONFIGURATIONS.values():
        G = _loops.decoupled_plant(q, plant_params=plant, model_params=model, flexible=False,
                                   dac_gain=gain).frf([10.0])
        worst = min(worst, float(np.min(dec.decoupling_margins_db(G))))
    return worst


def table_6_3_identification(routes: dict[str, Any] | None = None, *,
                             motions: Iterable[int] = range(1, 9), fused: bool = True,
                             flexible: Any = True, **kw: Any) -> Study:
    """Tables 6.3 / K.1-K.3 reproduced: the final controller (Table 6.1) on the simulated
    robot with each decoupler model and Ktau2dac set: App. G margin and the mean over
    motions 2-7 of the max dynamic error [counts], report beside ours. Per-motion errors
    (Table 6.4's measure) are in ``extras["per_motion"]``. ``flexible``: the robot's
    resonances in these runs (True: the default, fitted modes; False: none)."""
    r = identify_routes(**kw) if routes is None else routes
    truth, cad = r["truth"], r["cad"]
    old = identification.prototype1_parameters(prior=cad)
    k_final = constants.KTAU2DAC_FINAL
    k_push = tuple(e.value for e in r["ktau"])
    cases: list[tuple[str, ScaraParameters, Sequence[float]]] = [
        ("SolidEdge, Ktau tuned", cad, constants.KTAU2DAC_TUNED),
        ("SolidEdge, Ktau measured", cad, constants.KTAU2DAC_MEASURED),
        ("SolidEdge, Ktau final", cad, k_final),
        ("SolidEdge, Ktau push test (ours)", cad, k_push),
        ("spectra fit, Ktau final", truth, k_final),
        *((f"identified {name}, Ktau push test", m, k_push)
          for name, m in r["models"].items()),
        ("prototype 1 (K.4 Old), Ktau tuned", old, constants.KTAU2DAC_TUNED),
    ]
    motions = list(motions)
    rows, per_motion = [], {}
    for name, model, k in cases:
        errs = {}
        for n in motions:
            cl = build_closed_loop(outer_loop="pd", motion=motion(n), gains=FINAL_GAINS,
                                   plant_params=truth, model_params=model, flexible=flexible,
                                   ktau2dac_controller=tuple(k),
                                   ktau2dac_amplifier=k_final, fused=fused)
            res = simulate(cl)
            met = res.metrics()
            errs[n] = [met[j]["max_error_counts"] for j in REVOLUTE_JOINTS]
            if not res.status.completed:
                errs[n] = [math.nan] * 3
        per_motion[name] = errs
        used = [n for n in REPORT_TABLE_6_3_MOTIONS if n in errs] or motions
        mean = np.mean([errs[n] for n in used], axis=0)
        rep = REPORT_TABLE_6_3.get(name)
        rows.append([name, _app_g_margin(truth, model, k, k_final),
                     *((None,) * 3 if rep is None else rep),
                     *(round(float(v)) for v in mean)])
    header = ["decoupler model, controller Ktau2dac", "App. G margin ours [dB]",
              "S rep", "E rep", "W rep", "S ours", "E ours", "W ours"]
    notes = [
        "Robot: Table 2.2's spectra-fit parameters, amplifier Ktau2dac = Table 6.2 final; final "
        "controller (Table 6.1 PD, static integrator, 120 Hz lowpass), "
        + ("no flexible modes" if flexible is False else "with flexible modes")
        + ", quantised encoders, 16-bit DAC. Means over motions "
        + ", ".join(map(str, REPORT_TABLE_6_3_MOTIONS))
        + " as in Tables K.1-K.3 (motion 1 is missing there).",
        "Our robot's errors come from the rigid-body model error and the hardware only "
        "(no friction, cabling, configuration-dependent resonances), so the identified "
        "(near-perfect) models leave far smaller errors than the report's; the comparison "
        "is the ORDER and the CAD / old ratios: " + _ratio_note(rows),
        "App. G margin: worst of min_{j != i} |G_ii| / |G_ji| at 10 Hz over its four "
        "configurations, the robot decoupled by the model (Ktau2dac mismatch included).",
    ]
    return Study("table_6_3_identification",
                 "Tables 6.3 / K.1-K.3: mean max dynamic error [counts] per decoupler model",
                 header, rows, notes, extras={"per_motion": per_motion, "routes": r,
                                              "motions": motions,
                                              "flexible": flexible is not False})


def _ratio_note(rows: list[list[Any]]) -> str:
    """Measured CAD / identified / old error ratios for the Table 6.3 notes."""
    by = {r[0]: np.array(r[5:8], dtype=float) for r in rows}
    se, truth = by.get("SolidEdge, Ktau final"), by.get("spectra fit, Ktau final")
    old, se_t = by.get("prototype 1 (K.4 Old), Ktau tuned"), by.get("SolidEdge, Ktau tuned")
    parts = []
    if se is not None and truth is not None:
        parts.append("the SolidEdge model gives " + " / ".join(f"{v:.0f}" for v in se / truth)
                     + " times the errors of the true model (S / E / W)")
    if old is not None and se_t is not None:
        parts.append("prototype 1's parameters " + " / ".join(f"{v:.1f}" for v in old / se_t)
                     + " times those of the SolidEdge ones at the same Ktau2dac (report: "
                     "1.3 / 0.95 / 1.4)")
    return "; ".join(parts) + "."


def table_6_4_identification(study: Study) -> Study:
    """Table 6.4's measure per motion: max dynamic error [counts] of the final controller
    with the CAD decoupler and with the least-squares identified one, from a
    :func:`table_6_3_identification` study, the report's Table 6.4 beside."""
    per = study.extras["per_motion"]
    cad = per["SolidEdge, Ktau final"]
    ls_name = next(k for k in per if k.startswith("identified least squares"))
    ls = per[ls_name]
    rows = []
    for n in study.extras["motions"]:
        rep = REPORT_TABLE_6_4.get(n)
        row: list[Any] = [n]
        for j in range(3):
            row += [None if rep is None else rep[0][j], round(cad[n][j]), round(ls[n][j])]
        rows.append(row)
    header = ["motion"] + [f"{j[0].upper()} {w}" for j in REVOLUTE_JOINTS
                           for w in ("rep", "CAD", "ident.")]
    flex = "with flexible modes" if study.extras.get("flexible") else "no flexible modes"
    notes = [f"Final controller (Table 6.1), robot = Table 2.2's spectra fit, {flex}; "
             "'CAD': SolidEdge decoupler; 'ident.': least-squares identified decoupler and "
             "push-test Ktau2dac. The report's column is the real robot's final controller "
             "(with its resonances and friction)."]
    return Study("table_6_4_identification",
                 "Table 6.4: max dynamic error [counts] per motion, CAD vs identified model",
                 header, rows, notes)


def table_2_1_identification(routes: dict[str, Any]) -> Study:
    """Tables 2.1 / 6.2: Ktau2dac [counts / (N m)] calculated, measured, final (report) and
    the push test on the simulated robot (truth = final) with its standard error."""
    rows = []
    for j, name in enumerate(REVOLUTE_JOINTS):
        est = routes["ktau"][j]
        rows.append([name, constants.KTAU2DAC_CALCULATED[j], constants.KTAU2DAC_MEASURED[j],
                     constants.KTAU2DAC_FINAL[j], est.value, est.std])
    notes = ["Push test (App. D): the final controller with its static integrator holds the "
             "folded arm while a constant force pushes at 0.21 m (forces of Figs. D.1-D.3); "
             "the controller believes the calculated constants, the amplifier has the final "
             "ones. The DAC average at standstill gives the amplifier's constant."]
    return Study("table_2_1_identification", "Tables 2.1 / 6.2: Ktau2dac [counts / (N m)]",
                 ["joint", "calculated rep", "measured rep", "final rep", "push test ours",
                  "std ours"], rows, notes)


def identification_accuracy(*, noise_levels: Sequence[float] = (0.0, 0.001, 0.003, 0.01,
                                                                 0.03),
                            counts_per_rev: Sequence[float] = (4e6, 4e5, 4e4, 4e3),
                            periods: Sequence[int] = (1, 2, 4, 8), seeds: int = 4,
                            base_hz: float = 0.2, harmonics: int = 5,
                            truth: ScaraParameters | None = None) -> dict[str, Any]:
    """Least-squares accuracy (eq. 2.5) against torque noise, encoder resolution and
    excitation length.

    Open-loop data along one optimised excitation (``base_hz``, ``harmonics``): angles
    exact then quantised to ``counts_per_rev``, torques from the rigid model plus white
    noise of a fraction of each joint's peak torque, ``seeds`` seeded repetitions. Returns
    the rms over seeds of the largest relative parameter error per setting (and of the
    small a3, a4 and the large a1, a2, a5, a6 separately), with the defaults 4e6 counts
    and 1 % noise, 2 periods, held where not swept.
    """
    p = identification.spectra_fit_parameters() if truth is None else truth
    a_true = p.bps()
    exc = identification.excitation_trajectory(max(periods) / base_hz, base_hz=base_hz,
                                               harmonics=harmonics, seed=0)
    T = 1e-3

    def err(noise: float, cpr: float, n_per: int) -> np.ndarray:
        t = np.arange(0.0, n_per / base_hz + T / 2, T)
        q, qd, qdd = exc.evaluate(t)
        tau = dynamics.inverse_dynamics(q, qd, qdd, p)
        step = 2 * math.pi / cpr
        qm = np.round(q / step) * step
        out = []
        for s in range(seeds):
            noisy = tau + noise * np.max(np.abs(tau), axis=0) * \
                np.random.default_rng(s).standard_normal(tau.shape)
            est = identification.estimate_base_parameters(t, qm, noisy)
            out.append(np.abs(est.bps / a_true - 1.0))
        return np.sqrt(np.mean(np.square(out), axis=0))        # (6,) rms over seeds

    def sweep(values, make):
        e = np.array([make(v) for v in values])
        return {"values": np.asarray(values, dtype=float), "max": e.max(axis=1),
                "small": e[:, [2, 3]].max(axis=1), "large": e[:, [0, 1, 4, 5]].max(axis=1),
                "per_parameter": e}

    return {"noise": sweep(noise_levels, lambda v: err(v, 4e6, 2)),
            "resolution": sweep(counts_per_rev, lambda v: err(0.01, v, 2)),
            "periods": sweep(periods, lambda v: err(0.01, 4e6, int(v))),
            "base_hz": base_hz, "condition_number": exc.condition_number}


def plot_identification_accuracy(data: dict[str, Any]):
    """Matplotlib figure of :func:`identification_accuracy`: three log-log panels."""
    fig, axes = new_figure(1, 3, figsize=(13, 4), constrained_layout=True)
    panels = (("noise", "torque noise [fraction of peak torque]", "4e6 counts/rev, 2 periods"),
              ("resolution", "encoder resolution [counts/rev]", "1 % noise, 2 periods"),
              ("periods", f"excitation length [periods of {1 / data['base_hz']:g} s]",
               "1 % noise, 4e6 counts/rev"))
    for ax, (key, xlabel, title) in zip(axes, panels, strict=True):
        d = data[key]
        x = np.where(d["values"] > 0, d["values"], np.nan)
        for name, style in (("large", "o-"), ("small", "s--")):
            ax.loglog(x, np.maximum(d[name], 1e-9), style,
                      label="a1, a2, a5, a6" if name == "large" else "a3, a4")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("relative error (rms over seeds)")
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend()
    fig.suptitle("Least-squares base parameters (eq. 2.5): accuracy against noise, "
                 "quantisation and excitation length")
    return fig


def flexible_model_comparison(*, models: dict[str, Any] | None = None) -> Study:
    """The report's facts about the resonances against flexible models (section 2.4):
    (T) Table I's PD the largest meeting 6 dB, (F) the Table 6.1 gains stable, (J) the
    Table J.1 decentralised PD stable, (O) the Table I observer-corrector within 6 dB; per
    model, per joint (see :mod:`scara_drake.identification.flexible_fit`)."""
    ms = {"Table I": table_i_flexible_model(), "fitted": fitted_flexible_model()} \
        if models is None else models
    checks = {name: check_flexible_model(m) for name, m in ms.items()}
    rows = []
    for name, chk in checks.items():
        for r in chk.rows():
            rows.append([name, *r])
    notes = ["Full MIMO sampled-data loops (1 kHz, computation delay, 7 % worst-case "
             "decoupler models for (T), (O) and the worst-case (F) check); inf: the MIMO loop "
             "is unstable (identification.flexible_fit.scan_first_mode shows the joint: the "
             "elbow's 27 Hz mode for (F), the wrist's 80 Hz mode for (J)). "
             "Table I's PD + lowpass exceeds 6 dB for every model: its rigid loop already "
             "does with our reading of that structure, not a question of the resonances."]
    return Study("flexible_model_comparison",
                 "Flexible models against the report's resonance facts (section 2.4)",
                 ["model", "fact", "shoulder", "elbow", "wrist", "report", "ok"], rows, notes,
                 extras={"checks": checks})


# ------------------------------------------------------------------- ch. 3 and 8: inner laws


#: The laws :func:`compare_controllers` compares: label -> (inner_loop, actuators).
CONTROLLERS: dict[str, tuple[str, str]] = {
    "computed_torque": ("computed_torque", "ideal"),
    "adaptive_computed_torque": ("adaptive_computed_torque", "ideal"),
    "passivity": ("passivity", "ideal"),
    "adaptive_passivity": ("adaptive_passivity", "ideal"),
    "lssvm": ("lssvm", "ideal"),
    "computed_torque [dc_motor]": ("computed_torque", "dc_motor"),
    "motor_dynamics [dc_motor]": ("motor_dynamics", "dc_motor"),
}
#: Equal bandwidth for every law: the outer loop's 10 Hz (requirement 1.1), zeta = 1.
COMPARISON_GAINS = OuterLoopGains(wd_hz=(10.0, 10.0, 10.0))
_EXTENDED_Q = (math.pi, math.pi, math.pi)
_PAYLOAD_KG = 0.5
_COUNTS_PER_RAD = 4e6 / (2 * math.pi)


@_dataclasses.dataclass
class _ModelledLoop(ClosedLoop):
    """A closed loop whose decoupler gets the model ``model_bps`` in every new context."""

    model_bps: Any = None

    @classmethod
    def of(cls, loop: ClosedLoop) -> _ModelledLoop:
        return cls(**{f.name: getattr(loop, f.name) for f in _dataclasses.fields(ClosedLoop)})

    def initialize(self, context) -> None:
        super().initialize(context)
        if self.model_bps is not None:
            _set_inner_loop_model(self.subsystem("decoupler"), context, self.model_bps)


def _law_run(label: str, m, *, model: ScaraParameters, plant: ScaraParameters | None,
             gains, inner_opts: dict, duration: float | None = None) -> SimulationResult:
    inner, act = CONTROLLERS[label]
    cl = build_closed_loop(outer_loop="pd", motion=m, gains=gains, plant_params=plant,
                           model_params=model, flexible=False, inner_loop=inner,
                           actuators=act, inner_options=inner_opts.get(inner))
    return simulate(cl, duration)


def _max_counts(r: SimulationResult, keep=None) -> np.ndarray:
    e = np.abs(r.error if keep is None else r.error[keep])
    return e.max(axis=0) * _COUNTS_PER_RAD if e.size else np.full(3, np.nan)


def _step_cost_us(law, n: int = 2000) -> float:
    """Mean wall time [us] of one control step of ``law``: new inputs, the command output
    and (for laws with state) the discrete update, through Drake's port evaluation; a moving
    arm with tracking errors of 1e-4 rad (the projection of the estimates idle)."""
    ctx = law.CreateDefaultContext()
    vals = {"q": np.array([0.3, 2.0, 1.0]), "qd": np.array([1.0, 0.5, -0.5]),
            "q_ref": np.array([0.3001, 2.0001, 0.9999]), "qd_ref": np.array([1.001, 0.5, -0.5]),
            "qdd_ref": np.array([2.0, -1.0, 3.0]), "u": np.array([2.0, -1.0, 3.0]),
            "current": np.array([0.5, 0.2, 0.1])}
    for i in range(law.num_input_ports()):
        port = law.get_input_port(i)
        port.FixValue(ctx, vals[port.get_name()])
    out = law.GetOutputPort("voltage" if law.HasOutputPort("voltage") else "tau")
    q_port = law.GetInputPort("q")
    discrete = ctx.num_discrete_state_groups() > 0
    t0 = time.perf_counter()
    for k in range(n):
        q_port.FixValue(ctx, vals["q"] + 1e-6 * k)
        out.Eval(ctx)
        if discrete:
            upd = law.EvalUniquePeriodicDiscreteUpdate(ctx)
            ctx.SetDiscreteState(upd.get_vector(0).CopyToVector())
    return (time.perf_counter() - t0) / n * 1e6


def compare_controllers(quick: bool = False, *, gains: OuterLoopGains = COMPARISON_GAINS,
                        laws: Sequence[str] | None = None, seed: int = 0,
                        motions: Sequence[int] | None = None, corners: int | None = None,
                        moves: int | None = None) -> Study:
    """Every inner law of ch. 3 and the passivity laws of ch. 8 on the same plant, hardware
    and outer loop, at equal bandwidth (``gains``, 10 Hz by default).

    Measures per law (``CONTROLLERS``):

    * App. G decoupling margins at 10 Hz in the extended configuration, linearised
      (:mod:`scara_drake.analysis.inner_loops`): closed loop (reference -> q, exact state
      feedback) and open loop (u -> q, laws with u) with the 7 % worst-case model of
      App. G, and with a 0.5 kg payload at R3 unknown to an otherwise exact model;
    * motions 1-8 (``quick``: 1 and 7) in the Table 6.4 form (max error [counts], settling
      time [ms] per joint) with the 7 % worst-case model at each motion's end (the loop:
      PD outer loop with backward-difference velocity, encoder, DAC, 5/24 ms delay, no
      flexible modes);
    * motion 1 over the 512 error corners (``quick``: 4), the worst max error [counts];
    * the adaptive laws and their fixed counterparts over repeated motions (motion 1 out
      and back, 7 % model and the 0.5 kg payload), max error per move [counts], and the
      closed-loop margin linearised with the final estimate;
    * the computation cost per control step [us].

    The LS-SVM is trained on random-excitation data of the robot (1500 samples, 800 in
    ``quick``; 0.01 N m torque noise) before anything else; it has no model, so the model
    corners do not apply to it. Returns a Study whose rows summarise every law;
    ``extras`` holds the detailed tables (``tables``: margins, motions, corners, repeats,
    cost) and the LS-SVM's training figures. ``motions``, ``corners`` (>= 1) and ``moves``
    (>= 2) override the mode's choices.
    """
    nominal = ScaraParameters.nominal()
    labels = list(CONTROLLERS) if laws is None else list(laws)
    unknown = [x for x in labels if x not in CONTROLLERS]
    if unknown:
        raise ValueError(f"unknown law(s) {unknown}; choose from {list(CONTROLLERS)}")
    motions_used = tuple(motions) if motions is not None else \
        ((1, 7) if quick else tuple(range(1, 9)))
    n_corners = int(corners) if corners is not None else (4 if quick else 512)
    moves = int(moves) if moves is not None else (3 if quick else 6)
    if not motions_used or not 1 <= n_corners <= 512 or moves < 2:
        raise ValueError(f"need motions (1-8), 1-512 corners and >= 2 moves, got "
                         f"{motions_used}, {n_corners}, {moves}")
    t_all = time.perf_counter()

    # --- the LS-SVM's data and fit (section 3.4)
    inner_opts: dict[str, dict] = {}
    lssvm_info: dict[str, Any] = {}
    if any(CONTROLLERS[x][0] == "lssvm" for x in labels):
        data = _excitation_data(nominal, n_samples=800 if quick else 1500, seed=seed + 1,
                                torque_noise_nm=0.01)
        grid = dict(sigmas=(13.0, 20.0), gammas=(1e7, 1e9)) if quick else {}
        model_ls = _fit_lssvm(data, seed=seed, **grid)
        inner_opts["lssvm"] = {"model": model_ls}
        lssvm_info = {k: model_ls.info[k] for k in ("n_samples", "fit_time_s",
                                                      "validation_relative")}

    def factory(label, model):
        inner, _ = CONTROLLERS[label]
        return lambda: _make_inner_loop(inner, model, gains=gains, period=1e-3,
                                        **inner_opts.get(inner, {}))

    def motor_of(label):
        return _DEFAULT_MOTOR if CONTROLLERS[label][1] == "dc_motor" else None

    # --- App. G margins (linearised)
    wc_ext = worst_case_model(_EXTENDED_Q)
    payload_plant = nominal.with_payload(_PAYLOAD_KG, nominal.R3)
    margins: dict[str, dict[str, Any]] = {}
    for label in labels:
        m7 = _inner_loop_margins(factory(label, wc_ext), _EXTENDED_Q, plant_params=nominal,
                                 gains=gains, motor=motor_of(label))
        mp = _inner_loop_margins(factory(label, nominal), _EXTENDED_Q,
                                 plant_params=payload_plant, gains=gains, motor=motor_of(label))
        margins[label] = {"7%": m7, "payload": mp}

    # --- motions 1-8 with the 7 % model (Table 6.4 form)
    motion_rows, motion_err = [], {x: {} for x in labels}
    models = {n: worst_case_model(motion(n).q_end) for n in motions_used}
    for label in labels:
        for n in motions_used:
            r = _law_run(label, motion(n), model=models[n], plant=None, gains=gains,
                         inner_opts=inner_opts)
            met = r.metrics()
            err = [round(met[j]["max_error_counts"]) for j in REVOLUTE_JOINTS]
            st = [None if met[j]["settling_time_s"] is None
                  else round(1000 * met[j]["settling_time_s"]) for j in REVOLUTE_JOINTS]
            motion_err[label][n] = max(err) if r.status.completed else None
            motion_rows.append([label, n, *err, *st, str(r.status)])

    # --- motion 1 over the error corners
    signs = _corner_signs()
    m1 = motion(1)
    if n_corners < len(signs):
        wc_signs = worst_case_decoupling_signs(m1.q_end)
        pick = np.random.default_rng(seed).choice(len(signs), n_corners - 1, replace=False)
        corner_set = [wc_signs] + [signs[k] for k in pick]
    else:
        corner_set = list(signs)
    corner_rows, corner_worst = [], {}
    for label in labels:
        inner, act = CONTROLLERS[label]
        if inner == "lssvm":
            corner_worst[label] = None
            corner_rows.append([label, None, None, "no model: the corners do not apply"])
            continue
        # Python laws: one built loop, the corner's model set in each run's context
        # (Python systems in pydrake diagrams are never freed, Drake #22515)
        base = None if inner == "computed_torque" else _ModelledLoop.of(build_closed_loop(
            outer_loop="pd", motion=m1, gains=gains, model_params=nominal, flexible=False,
            inner_loop=inner, actuators=act))
        worst = (-1.0, None, None)
        for k, s in enumerate(corner_set):
            corner_model = nominal.perturbed(0.07, s)
            if base is None:
                r = _law_run(label, m1, model=corner_model, plant=None, gains=gains,
                             inner_opts=inner_opts)
            else:
                r = simulate(_dataclasses.replace(base, model_bps=corner_model.bps()))
            e = float(_max_counts(r).max()) if r.status.completed else math.inf
            if e > worst[0]:
                worst = (e, k, r.status)
        corner_worst[label] = worst[0]
        corner_rows.append([label, round(worst[0]) if math.isfinite(worst[0]) else None,
                            worst[1], str(worst[2])])

    # --- repeated motions: the adaptive laws and their fixed counterparts, with payload
    back = _dataclasses.replace(m1, q_start=m1.q_end, q_end=m1.q_start)
    seq = _MoveSequence([m1 if k % 2 == 0 else back for k in range(moves)], dwell=0.2)
    repeat_rows, repeats = [], {}
    for label in labels:
        if CONTROLLERS[label][0] not in ("computed_torque", "adaptive_computed_torque",
                                         "passivity", "adaptive_passivity") \
                or CONTROLLERS[label][1] != "ideal":
            continue
        r = _law_run(label, seq, model=models.get(1, worst_case_model(m1.q_end)),
                     plant=payload_plant, gains=gains, inner_opts=inner_opts,
                     duration=seq.t_end + 0.2)
        per = [float(_max_counts(r, (r.t >= mv.t_start) & (r.t < mv.t_end + 0.2)).max())
               for mv in seq.moves]
        after = None
        if "bps_estimate" in r.signals:
            after = _margin_with_estimate(label, models.get(1, wc_ext), r.bps_estimate[-1],
                                          payload_plant, gains)
        repeats[label] = (per, after)
        repeat_rows.append([label, *[round(v) for v in per],
                            None if after is None else round(after, 1), str(r.status)])

    # --- cost per control step
    cost = {label: _step_cost_us(factory(label, nominal)()) for label in labels}

    # --- summary
    rows = []
    for label in labels:
        m7, mp = margins[label]["7%"], margins[label]["payload"]
        rep = repeats.get(label)
        rows.append([
            label, round(m7.worst, 1),
            None if m7.open_loop is None else round(float(m7.open_loop.min()), 1),
            round(mp.worst, 1),
            None if mp.open_loop is None else round(float(mp.open_loop.min()), 1),
            motion_err[label].get(1), max((v for v in motion_err[label].values()
                                           if v is not None), default=None),
            None if corner_worst[label] is None else round(corner_worst[label]),
            None if rep is None else f"{rep[0][0]:.0f} -> {rep[0][-1]:.0f}",
            round(cost[label], 1)])
    header = ["law", "CL margin 7% [dB]", "OL margin 7% [dB]", "CL margin payload [dB]",
              "OL margin payload [dB]", "motion 1 err [cnt]",
              f"motions {motions_used[0]}-{motions_used[-1]} worst err [cnt]",
              f"motion 1 worst of {len(corner_set)} corners [cnt]",
              "repeat err first -> last [cnt]", "cost/step [us]"]
    notes = _comparison_notes(labels, margins, motion_err, corner_worst, repeats, cost,
                              lssvm_info)
    notes.append(f"wall time {time.perf_counter() - t_all:.0f} s "
                 f"({'quick' if quick else 'full'} mode)")
    tables = [
        Study("controllers_motions", "Motions with the 7 % model: max error [counts], "
              "settling time [ms]", ["law", "motion", "S err", "E err", "W err", "S settle",
                                     "E settle", "W settle", "status"], motion_rows),
        Study("controllers_corners", f"Motion 1 over {len(corner_set)} corners of the 7 % "
              "error box: worst max error [counts]",
              ["law", "worst err", "corner", "status"], corner_rows),
        Study("controllers_repeats", f"Motion 1 out and back ({moves} moves), 7 % model, "
              f"{_PAYLOAD_KG} kg payload: max error per move [counts], CL margin with the "
              "final estimate [dB]",
              ["law"] + [f"move {k + 1}" for k in range(moves)] + ["CL margin after",
                                                                    "status"],
              repeat_rows),
    ]
    return Study("compare_controllers", "Inner laws at equal bandwidth (10 Hz): decoupling, "
                 "tracking, adaptation, cost", header, rows, notes,
                 extras={"tables": tables, "margins": margins, "lssvm": lssvm_info,
                         "cost_us": cost, "repeats": repeats, "quick": quick})


def _margin_with_estimate(label: str, model: ScaraParameters, a_hat, plant: ScaraParameters,
                          gains) -> float:
    """Closed-loop margin [dB] of an adaptive law started from the estimate ``a_hat``
    (linearised at rest the estimate is frozen), extended configuration."""
    inner = CONTROLLERS[label][0]
    return _inner_loop_margins(
        lambda: _make_inner_loop(inner, model, gains=gains, period=1e-3,
                                 initial_estimate=a_hat),
        _EXTENDED_Q, plant_params=plant, gains=gains).worst


def _comparison_notes(labels, margins, motion_err, corner_worst, repeats, cost,
                      lssvm_info) -> list[str]:
    """The report's qualitative conclusions and what the numbers say."""
    notes = [
        "Report (ch. 3.5, 8.1): computed torque is the practical choice (the others need "
        "states that are not measured: acceleration for adaptive computed torque, jerk and "
        "current for the motor-dynamics scheme); LS-SVM is promising but needs training data "
        "and study on real systems; ch. 8.2 recommends passivity-based control for its "
        "robustness to model error.",
        "Setting: PD outer loop (backward-difference velocity), 16-bit DAC, encoder "
        "quantisation, 5/24 ms delay, no flexible modes; every law at the same 10 Hz "
        "(Lambda = k_D = wd for the Slotine-Li laws).",
    ]
    def get(label, key):
        return margins[label][key].worst if label in margins else None

    ct, pa = "computed_torque", "passivity"
    if ct in labels and pa in labels:
        a, b = get(ct, "7%"), get(pa, "7%")
        notes.append(
            f"Robustness to model error (7 %, closed-loop margin): passivity {b:.1f} dB vs "
            f"computed torque {a:.1f} dB -- "
            + ("passivity is more robust, as ch. 8 expects." if b > a else
               "passivity is NOT more robust here, against ch. 8's expectation."))
        a, b = get(ct, "payload"), get(pa, "payload")
        notes.append(f"Payload 0.5 kg: passivity {b:.1f} dB vs computed torque {a:.1f} dB. "
                     "With a perfect model computed torque decouples the sampled loop "
                     "exactly; passivity's per-joint damping K_D couples it (about 32 dB).")
        ea, eb = motion_err[ct].get(1), motion_err[pa].get(1)
        if ea is not None and eb is not None:
            notes.append(f"Motion 1, 7 % model: max error passivity {eb} vs computed torque "
                         f"{ea} counts.")
        ca, cb = corner_worst.get(ct), corner_worst.get(pa)
        if ca is not None and cb is not None:
            notes.append(f"Worst corner for motion 1: passivity {cb:.0f} vs computed torque "
                         f"{ca:.0f} counts.")
    for label in ("adaptive_computed_torque", "adaptive_passivity"):
        if label in repeats:
            per, after = repeats[label]
            notes.append(f"{label}: max error {per[0]:.0f} counts on the first move, "
                         f"{per[-1]:.0f} on the last (7 % model + payload); closed-loop "
                         f"margin with its final estimate {after:.1f} dB.")
    if "lssvm" in labels and lssvm_info:
        notes.append(
            f"LS-SVM: {lssvm_info['n_samples']} training samples, fit "
            f"{lssvm_info['fit_time_s']:.1f} s, validation error "
            + "/".join(f"{100 * v:.1f}" for v in lssvm_info["validation_relative"])
            + f" % per joint; {cost['lssvm']:.0f} us per step. Its 7 % column is its learning "
            "error (no model), its payload column a robot it was not trained on.")
    if "motor_dynamics [dc_motor]" in labels and "computed_torque [dc_motor]" in labels:
        a = motion_err["computed_torque [dc_motor]"].get(1)
        b = motion_err["motor_dynamics [dc_motor]"].get(1)
        notes.append(f"DC motors (our assumed values, L/R = 3 ms): motion 1 max error with "
                     f"the motor-dynamics decoupler {b} vs computed torque through the static "
                     f"inverse {a} counts.")
    return notes


# ----------------------------------------------------------------------------- time domain
#: Instants along a motion's path at which the frequency-domain worst corner is sought.
_PATH_POINTS = 33


@dataclass(frozen=True)
class _CornerRun:
    """One simulation of :func:`time_domain_worst_case` (picklable: plain values)."""

    motion: Any
    outer_loop: str
    gains: Any
    plant_params: ScaraParameters
    model_params: ScaraParameters
    duration: float | None
    options: dict[str, Any]


def _run_corner(task: _CornerRun) -> tuple[np.ndarray, str, str | None, float | None]:
    """Worker: (max |e| per joint [rad], status reason, joint, time) of one corner's run."""
    cl = build_closed_loop(outer_loop=task.outer_loop, motion=task.motion, gains=task.gains,
                           plant_params=task.plant_params, model_params=task.model_params,
                           fused=True, **task.options)
    r = simulate(cl, task.duration)
    e = np.max(np.abs(r.error), axis=0) if r.t.size else np.zeros(3)
    return e, r.status.reason, r.status.joint, r.status.time


@dataclass(frozen=True, eq=False)
class TimeDomainWorstCase:
    """The worst sign corner of the decoupler's model error found by simulating a motion.

    Per joint (``shoulder``, ``elbow``, ``wrist``): ``max_error_rad[joint]`` the largest
    max |q_ref - q| over the simulated corners, ``signs[joint]`` that corner's nine signs (in
    the order of :meth:`ScaraParameters.perturbed`), ``status[joint]`` how its run ended.
    ``safety_stopped``: corners whose run ended on a safety stop (error bound, stopper or
    divergence; their record is cut there, so their max error is that of the record).
    ``frequency_signs``: the App. G worst corner along the motion's path (smallest 10 Hz
    decoupling margin, all inputs, over 33 instants of the move; ``frequency_margin_db``
    there) and, per joint, ``frequency_is_time_worst[joint]`` whether it is also the
    time-domain worst and ``frequency_rank[joint]`` its rank by max error among the
    simulated corners (1 = worst; None when it was not simulated).
    ``corners`` (n,) the indices into :func:`scara_drake.analysis.corner_signs` that were
    simulated, ``corner_max_error_rad`` (n, 3) and ``corner_status`` their outcomes,
    ``corner_frequency_margin_db`` (n,) their App. G margins along the path.
    """

    motion: Any
    error: float
    outer_loop: str
    corners: np.ndarray
    corner_max_error_rad: np.ndarray
    corner_status: tuple[str, ...]
    corner_frequency_margin_db: np.ndarray
    max_error_rad: dict[str, float]
    signs: dict[str, np.ndarray]
    status: dict[str, str]
    safety_stopped: int
    frequency_signs: np.ndarray
    frequency_margin_db: float
    frequency_is_time_worst: dict[str, bool]
    frequency_rank: dict[str, int | None]
    wall_time_s: float

    @property
    def n_corners(self) -> int:
        return int(self.corners.size)

    def table(self) -> list[list[Any]]:
        """Rows [joint, worst max error [rad], [counts], worst signs, its status, frequency
        worst is time worst, its rank]."""
        counts = COUNTS_PER_RAD
        return [[j, self.max_error_rad[j], round(self.max_error_rad[j] * counts),
                 _signs_text(self.signs[j]), self.status[j],
                 self.frequency_is_time_worst[j], self.frequency_rank[j]]
                for j in REVOLUTE_JOINTS]


def _signs_text(signs: np.ndarray) -> str:
    """``m1- I1+ ...`` for nine signs."""
    return " ".join(f"{n}{'+' if s > 0 else '-'}" for n, s in zip(INERTIAL_FIELDS, signs,
                                                                  strict=True))


def _path(m: Any) -> np.ndarray:
    t0 = float(getattr(m, "t_start", 0.0))
    t1 = float(getattr(m, "t_end", t0 + m.duration))
    q = np.asarray(m.evaluate(np.linspace(t0, t1, _PATH_POINTS))[0], dtype=float)
    return q.reshape(-1, 3)


def _choose_corners(corners: Any, frequency_order: np.ndarray) -> np.ndarray:
    n_all = frequency_order.size
    if corners is None:
        return np.arange(n_all)
    if isinstance(corners, int | np.integer) and not isinstance(corners, bool):
        if not 1 <= int(corners) <= n_all:
            raise ValueError(f"corners must be 1..{n_all} (the corners worst in the frequency "
                             f"domain), a list of corner indices or None, got {corners!r}")
        return np.sort(frequency_order[:int(corners)])
    try:
        idx = np.asarray(corners)
    except (TypeError, ValueError):
        idx = np.zeros(0)
    if idx.ndim != 1 or idx.size == 0 or idx.dtype.kind not in "iu" \
            or np.any((idx < 0) | (idx >= n_all)) or np.unique(idx).size != idx.size:
        raise ValueError(f"corners must be None, a count 1..{n_all} or distinct indices "
                         f"0..{n_all - 1} into corner_signs(), got {corners!r}")
    return np.sort(idx)


def time_domain_worst_case(motion: Any, *, error: float = 0.07,
                           outer_loop: str = "observer_corrector", executor: Any = None,
                           progress: Any = None, corners: Any = None, gains: Any = None,
                           plant_params: ScaraParameters | None = None,
                           duration: float | None = None,
                           **options: Any) -> TimeDomainWorstCase:
    """Simulate ``motion`` with the decoupler's model at every sign corner of ``error``
    (App. G's 512 corners, in the time domain) and find the worst per joint.

    motion: a motion number 1-8 (Fig. 6.6) or a trajectory; error: the model error fraction
    (0.07: App. G's 7 %); outer_loop: a decoupled structure (its Table I gains unless
    ``gains``); plant_params: the true robot (nominal). Every run is the full sampled-data
    loop of :func:`scara_drake.build_closed_loop` (flexible modes, quantiser, delay, DAC;
    the fused outer loop) for the motion plus 1 s (``duration``); ``options`` are
    :class:`scara_drake.diagrams.ClosedLoopOptions` fields (e.g. ``error_bound_rad``).
    corners: None (all 512), a count n (the n corners with the smallest frequency-domain
    margin along the path: a quick look, not the search), or indices into
    :func:`scara_drake.analysis.corner_signs`.
    executor, progress: as for the sweeps (:func:`scara_drake.analysis.map_tasks`): None
    runs in this process unless the job is large and worker processes are safe (then the
    shared process pool); "serial", "threads", "processes", or an Executor such as Dask's
    ``Client.get_executor()``. Progress: a callable ``(done, total)``, True, False, or None
    (a stderr line on terminals: 512 runs take minutes).
    """
    e = float(error) if isinstance(error, int | float) and not isinstance(error, bool) \
        else math.nan
    if not (math.isfinite(e) and 0.0 <= e < 1.0):
        raise ValueError(f"error must be a fraction in [0, 1) (0.07 = 7 %), got {error!r}")
    if outer_loop not in ("pd", "pd_lowpass", "observer_corrector"):
        raise ValueError(f"outer_loop must be a decoupled structure ('pd', 'pd_lowpass', "
                         f"'observer_corrector'): the model error is the decoupler's; got "
                         f"{outer_loop!r}")
    m = resolve_motion(motion)
    unknown = set(options) - set(ClosedLoopOptions.__dataclass_fields__) | (
        set(options) & {"log"})
    if unknown:
        raise ValueError(f"unknown or fixed closed-loop option(s) {sorted(unknown)}")
    ClosedLoopOptions(**options)                   # bad values fail here, not in a worker
    plant = ScaraParameters.nominal() if plant_params is None else plant_params
    if not isinstance(plant, ScaraParameters):
        raise ValueError(f"plant_params must be a ScaraParameters, got {type(plant).__name__}")
    all_signs = dec.corner_signs()
    freq_margins = dec.corner_margins_db(e, _path(m), params=plant).min(axis=0)   # (512,)
    order = np.argsort(freq_margins, kind="stable")
    idx = _choose_corners(corners, order)
    dur = None if duration is None else float(duration)
    tasks = [_CornerRun(m, outer_loop, gains, plant, plant.perturbed(e, all_signs[k]), dur,
                        dict(options)) for k in idx]
    span = float(getattr(m, "t_end", m.duration)) + 1.0 if dur is None else dur
    t0 = time.perf_counter()
    out = map_tasks(_run_corner, tasks, executor=executor, progress=progress,
                    label="time-domain worst case", task_seconds=0.15 + span / 15.0)
    wall = time.perf_counter() - t0
    errs = np.array([o[0] for o in out]).reshape(len(tasks), 3)
    reasons = tuple(o[1] for o in out)
    f_corner = int(order[0])
    res_max, res_signs, res_status, same, rank = {}, {}, {}, {}, {}
    for j, name in enumerate(REVOLUTE_JOINTS):
        k = int(np.argmax(errs[:, j]))
        res_max[name] = float(errs[k, j])
        res_signs[name] = all_signs[idx[k]].copy()
        res_status[name] = reasons[k]
        same[name] = bool(idx[k] == f_corner)
        pos = np.nonzero(idx == f_corner)[0]
        rank[name] = None if pos.size == 0 else int(np.sum(errs[:, j] > errs[pos[0], j])) + 1
    return TimeDomainWorstCase(
        motion=motion if isinstance(motion, int) else m, error=e, outer_loop=outer_loop,
        corners=idx, corner_max_error_rad=errs, corner_status=reasons,
        corner_frequency_margin_db=freq_margins[idx],
        max_error_rad=res_max, signs=res_signs, status=res_status,
        safety_stopped=int(sum(r != "completed" for r in reasons)),
        frequency_signs=all_signs[f_corner].copy(),
        frequency_margin_db=float(freq_margins[f_corner]),
        frequency_is_time_worst=same, frequency_rank=rank, wall_time_s=wall)
