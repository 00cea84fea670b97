"""The report for any serial arm from a file (issue 23): ``scara-drake report --arm FILE``.

The generic sections of :mod:`scara_drake.report`, computed for an
:class:`~scara_drake.arm.Arm` (the SCARA's report-specific tables -- Tables I, 6.x, G.x,
the flexible modes, the vertical axis, the twin -- stay in :func:`scara_drake.report.
run_report`):

1. ``model``: the joints (type, limits) and moving links (mass), and the numerical base
   parameters (Gautier and Khalil; :meth:`Arm.base_parameters`);
2. ``coupling``: at each configuration the bare arm's coupling (App. B: per input, the
   smallest ratio of the diagonal to an off-diagonal torque -> angle gain at 10 Hz) and the
   same behind a perfect decoupler (eq. 3.1);
3. ``worst_case``: App. G.1's worst corner of the 7 % model error, all 2^P corners;
4. ``closed_loop``: the pd loop (eq. 5.2, gains by the equal-bandwidth 6 dB rule) on a
   quintic move between the first two configurations, with the perfect and the 7 % worst
   model;
5. ``loop_shaping``: section 4.2's per-joint sampled-data open loop
   (:func:`scara_drake.analysis.arm_loops.arm_open_loop`: pd + computed torque behind hold
   and delay) at every configuration with the perfect and the 7 % worst model: crossover,
   margins, sensitivity peak, bandwidth; section 1.1's requirements verdict
   (:func:`~scara_drake.analysis.arm_loops.arm_check_requirements`); a Bode/sensitivity
   figure;
6. ``time_domain``: the time-domain worst case (:func:`scara_drake.studies.
   time_domain_worst_case` with the arm) on the closed-loop section's move: all 2^P corners
   when there are at most :data:`TIME_DOMAIN_ALL` of them, else the ones worst ranked by
   the frequency-domain margin (:data:`TIME_DOMAIN_QUICK` in quick mode, stated in the text;
   beyond 21 uncertain parameters ranked among a local search's candidates, also stated);
7. ``identification``: the least squares of the base parameters (eq. 2.5) from the arm's
   excitation, its torques quantised and noisy; the error of the held-out torques.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .analysis import coupled_frf, decoupled_frf, worst_case_decoupling
from .analysis.arm_loops import arm_check_requirements, arm_open_loop
from .arm import Arm, load_arm
from .constants import APP_G_ERROR
from .diagrams import build_closed_loop
from .identification import arm_excitation_trajectory, estimate_base_parameters
from .loop_config import LoopConfig
from .outputs import check_output_folder, staged_folder
from .report import REPORT_WRITES, ReportWriter, SectionTiming, peak_memory_mib
from .simulation import simulate
from .studies import time_domain_worst_case
from .studies.plotting import plot_loops
from .systems.arm_blocks import ArmHardware, ArmMove, quintic_duration
from .systems.arm_outer_loops import ARM_OUTER_LOOPS

__all__ = ["ARM_SECTIONS", "ArmReportWriter", "default_configurations", "quintic_duration",
           "run_arm_report"]

#: The coupling sections' frequency [Hz] (App. B, G: 10 Hz).
COUPLING_HZ = 10.0
#: The closed-loop move's speed and acceleration limits [rad/s, rad/s^2] (per joint).
MOVE_V_MAX, MOVE_A_MAX = 1.0, 2.0
#: The identification data: torque noise (std, a share of each joint's rms torque) and
#: the torque quantisation step [N m] (a DAC of 16 bits over +-100 N m is 3e-3 N m).
ID_NOISE, ID_TAU_STEP, ID_RATE_HZ = 0.01, 1e-3, 200.0
#: The time-domain worst case: all 2^P corners up to this many (full mode), else the
#: corners worst ranked by the frequency-domain margin, ``TIME_DOMAIN_QUICK`` of them in
#: quick mode (about 1.4 s of Drake simulation each on the two-link arm).
TIME_DOMAIN_ALL, TIME_DOMAIN_QUICK = 64, 4


class ArmReportWriter(ReportWriter):
    """The report writer with the arm's title."""

    arm_label: str = ""
    #: the closed-loop, loop-shaping and time-domain sections' outer loop (ARM_OUTER_LOOPS)
    outer_loop: str = "pd"

    def _preamble(self, elapsed_s: float) -> list[str]:
        mode = " (quick mode: coarser grids)" if self.quick else ""
        return [f"The generic sections of scara-drake's report for {self.arm_label}.",
                f"Run time: {elapsed_s:.1f} s{mode}."]


def _limits(arm: Arm) -> tuple[np.ndarray, np.ndarray]:
    lo = np.array([float(j.position_lower_limits()[0]) for j in arm.chain.joints])
    hi = np.array([float(j.position_upper_limits()[0]) for j in arm.chain.joints])
    return lo, hi


def default_configurations(arm: Arm) -> dict[str, np.ndarray]:
    """Two configurations [rad; m]: zero (or, where zero is outside a joint's range, its
    mid-range, or its finite limit when the other is infinite), and that plus 0.5 rad
    (0.05 m) on every joint, minus where the upper limit is near."""
    lo, hi = _limits(arm)
    one = np.where(np.isfinite(lo), lo, np.where(np.isfinite(hi), hi, 0.0))
    mid = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), one)
    q0 = np.where((lo <= 0.0) & (0.0 <= hi), 0.0, mid)
    step = np.array([0.5 if j.type_name() == "revolute" else 0.05 for j in arm.chain.joints])
    q1 = np.where(q0 + step <= hi, q0 + step, q0 - step)
    return {"q_a": q0, "q_b": q1}


def _deg(arm: Arm, q: np.ndarray) -> str:
    rev = [j.type_name() == "revolute" for j in arm.chain.joints]
    return "[" + ",".join(f"{math.degrees(v):.4g}" if r else f"{v:.4g} m"
                          for v, r in zip(q, rev, strict=True)) + "]"


def _margins_db(G: np.ndarray) -> np.ndarray:
    """Per input i: min over j != i of 20 log10 |G_ii / G_ji| (App. G's measure)."""
    a = np.abs(G)
    n = a.shape[0]
    with np.errstate(divide="ignore"):
        r = 20 * np.log10(np.diag(a)[None, :] / a)
    r[np.arange(n), np.arange(n)] = np.inf
    return r.min(axis=0)


def section_model(w: ArmReportWriter, arm: Arm, cfgs: Mapping[str, np.ndarray]) -> None:
    """The joints and links of the file and the base parameters."""
    w.heading("Model and base parameters")
    lo, hi = _limits(arm)
    masses = arm.standard_parameters[:, 0]
    rows = [[j.name(), j.type_name(), link, round(float(m), 6),
             round(math.degrees(a), 4) if j.type_name() == "revolute" else a,
             round(math.degrees(b), 4) if j.type_name() == "revolute" else b]
            for j, link, m, a, b in zip(arm.chain.joints, arm.link_names, masses, lo, hi,
                                        strict=True)]
    w.table("arm_joints", ["joint", "type", "link", "mass [kg]", "lower [deg; m]",
                           "upper [deg; m]"], rows,
            caption=f"Joints of {arm.chain.path.name}, base to tip; gravity "
                    f"{np.round(arm.gravity, 4).tolist()} m/s^2")
    bp = arm.base_parameters()
    w.table("arm_base_parameters", ["#", "base parameter", "value"],
            [[k + 1, name, float(v)] for k, (name, v) in enumerate(zip(bp.names, bp.values,
                                                                      strict=True))],
            caption=f"The {bp.count} base parameters (the regressor's numerical rank; QR "
                    "with pivoting, Gautier and Khalil), SI")


def section_coupling(w: ArmReportWriter, arm: Arm, cfgs: Mapping[str, np.ndarray]) -> None:
    """App. B's coupling of the bare arm and behind a perfect decoupler."""
    w.heading("Coupling at the chosen configurations")
    rows = []
    for name, q in cfgs.items():
        bare = _margins_db(coupled_frf(q, [COUPLING_HZ], params=arm)[0])
        dec = _margins_db(decoupled_frf(q, [COUPLING_HZ], plant_params=arm)[0])
        rows.append([name, _deg(arm, q), round(float(bare.min()), 2),
                     arm.joint_names[int(np.argmin(bare))], round(float(min(dec.min(), 300)),
                                                                  2)])
    w.table("arm_coupling", ["configuration", "q [deg]", "bare arm [dB]", "worst input",
                             "perfect decoupler [dB]"], rows,
            caption=f"Decoupling margin at {COUPLING_HZ:g} Hz: per input the smallest "
                    "|G_ii/G_ji| [dB], the minimum over inputs (capped at 300 dB)")


def section_worst_case(w: ArmReportWriter, arm: Arm, cfgs: Mapping[str, np.ndarray]
                       ) -> None:
    """App. G.1: the worst corner of the 7 % model error at every configuration."""
    w.heading("Worst-case decoupling (App. G)")
    rows = []
    for name, q in cfgs.items():
        t0 = time.perf_counter()
        wc = worst_case_decoupling(APP_G_ERROR, q, freq_hz=COUPLING_HZ, params=arm)
        rows.append([name, _deg(arm, q), wc.n_corners, round(float(wc.margin_db), 2),
                     arm.joint_names[int(np.argmin(wc.per_input_margin_db))],
                     round(time.perf_counter() - t0, 2)])
    w.table("arm_worst_case", ["configuration", "q [deg]", "corners", "margin [dB]",
                               "worst input", "wall [s]"], rows,
            caption=f"{APP_G_ERROR:g} model error on {', '.join(arm.uncertain_parameters[:3])}"
                    f", ... ({len(arm.uncertain_parameters)} parameters), {COUPLING_HZ:g} Hz; "
                    "margin > 0 dB: still decoupled")


def report_move(cfgs: Mapping[str, np.ndarray]) -> ArmMove:
    """The closed-loop and time-domain sections' move: a quintic from the first
    configuration to the second (or to the first + 0.2 rad), 1 rad/s, 2 rad/s^2."""
    qs = list(cfgs.values())
    a, b = qs[0], qs[1] if len(qs) > 1 else qs[0] + 0.2
    return ArmMove(tuple(a), tuple(b), quintic_duration(b - a, MOVE_V_MAX, MOVE_A_MAX))


def section_closed_loop(w: ArmReportWriter, arm: Arm, cfgs: Mapping[str, np.ndarray]
                        ) -> None:
    """The loop (``w.outer_loop``) on a move between the first two configurations,
    perfect and 7 %."""
    w.heading("Closed-loop move")
    move = report_move(cfgs)
    a, b = np.asarray(move.q_start), np.asarray(move.q_end)
    wc = worst_case_decoupling(APP_G_ERROR, a, freq_hz=COUPLING_HZ, params=arm)
    rows = []
    for label, model in (("perfect", arm), (f"{APP_G_ERROR:g} worst", arm.perturbed(
            APP_G_ERROR, wc.signs))):
        res = simulate(build_closed_loop(LoopConfig(outer_loop=w.outer_loop, motion=move,
                                                    plant_params=arm, model_params=model,
                                                    hardware=ArmHardware())))
        m = res.metrics()
        for j in arm.joint_names:
            rows.append([label, j, res.status.completed, float(m[j]["max_true_error_rad"]),
                         float(m[j]["peak_torque_Nm"]), m[j]["dac_saturated"]])
    w.table("arm_closed_loop", ["model", "joint", "completed", "max error [rad]",
                                "peak torque [N m]", "DAC saturated"], rows,
            caption=f"{w.outer_loop} + computed torque, 1 kHz, equal-bandwidth 6 dB gains: "
                    f"quintic move "
                    f"{_deg(arm, a)} -> {_deg(arm, b)} deg in {move.duration:.3g} s")


def section_identification(w: ArmReportWriter, arm: Arm, cfgs: Mapping[str, np.ndarray]
                           ) -> None:
    """Eq. 2.5's least squares from the arm's excitation: torques from the rigid model and
    the file's joint damping, quantised and 1 % noisy; the held-out rigid-body torques'
    relative error."""
    w.heading("Identification accuracy")
    periods = 1 if w.quick else 2
    ex = arm_excitation_trajectory(arm, 10.0 * periods, seed=1,
                                   candidates=2 if w.quick else 8)
    rng = np.random.default_rng(0)
    t = np.arange(0.0, ex.duration, 1.0 / ID_RATE_HZ)
    q, qd, qdd = ex.evaluate(t)
    tau = arm.inverse_dynamics(q, qd, qdd) + arm.joint_damping * qd   # the drives' torque
    noisy = tau + ID_NOISE * np.sqrt(np.mean(tau ** 2, axis=0)) * rng.standard_normal(
        tau.shape)
    noisy = np.round(noisy / ID_TAU_STEP) * ID_TAU_STEP
    est = estimate_base_parameters(t, q, noisy, arm=arm, max_samples=1000 if w.quick
                                   else 2000)
    held = arm_excitation_trajectory(arm, 10.0, seed=7, candidates=1)
    th = np.arange(0.0, held.duration, 0.05)
    hq, hqd, hqdd = held.evaluate(th)
    ref = arm.inverse_dynamics(hq, hqd, hqdd)
    err = float(np.linalg.norm(est.predict(hq, hqd, hqdd) - ref) / np.linalg.norm(ref))
    true = arm.base_parameters().values
    nonzero = np.abs(true) > 1e-9 * np.abs(true).max()     # a zero base parameter (a
    rel = np.abs(est.bps - true)[nonzero] / np.abs(true[nonzero])   # COM on the axis)
    w.table("arm_identification", ["quantity", "value"], [
        ["samples", t.size], ["base parameters", est.bps.size],
        ["condition number", float(est.condition_number)],
        ["held-out torque error [%]", round(100 * err, 4)],
        ["largest error of a non-zero base parameter [%]", round(100 * float(rel.max()), 3)],
        ["largest error over its standard error", round(float(np.max(np.abs(est.bps - true)
                                                                     / est.std)), 3)]],
        caption=f"{ex.duration:g} s excitation at {ID_RATE_HZ:g} Hz, torque noise "
                f"{100 * ID_NOISE:g} % rms, quantised to {ID_TAU_STEP:g} N m")


def _opt(v: float | None, nd: int = 3) -> float | None:
    """A margin rounded for the CSV; None (no crossing) and inf kept as they are."""
    return None if v is None else (float(v) if not math.isfinite(v) else round(float(v), nd))


def _filters(g: Any, outer_loop: str) -> str:
    """The outer loop's filter frequencies for a caption (those of joint 1)."""
    names = {"pd_lowpass": ("lowpass_hz",),
             "observer_corrector": ("observer_hz", "corrector_hz")}.get(outer_loop, ())
    parts = [f"{n.removesuffix('_hz')} {np.ravel(getattr(g, n))[0]:.4g} Hz" for n in names
             if getattr(g, n, None) is not None]
    return "".join(f", {p}" for p in parts)


def section_loop_shaping(w: ArmReportWriter, arm: Arm, cfgs: Mapping[str, np.ndarray]
                         ) -> None:
    """Section 4.2 per joint at every configuration, perfect and 7 % worst model; section
    1.1's verdict; the Bode/sensitivity figure of the worst-case loops."""
    w.heading("Loop shaping (section 4.2)")
    rep = arm_check_requirements(arm, dict(cfgs), error=APP_G_ERROR, outer_loop=w.outer_loop)
    rows, loops = [], {}
    for name, q in cfgs.items():
        worst = arm.perturbed(APP_G_ERROR, rep.details[name]["signs"])
        for label, model in (("perfect", None), (f"{APP_G_ERROR:g} worst", worst)):
            la = arm_open_loop(arm, q, model=model, outer_loop=w.outer_loop)
            if model is not None:
                loops[name] = (la.freqs_hz, la.L)
            for jl in la.joints:
                m = jl.margins
                rows.append([name, label, jl.joint, _opt(m.crossover_hz),
                             _opt(m.phase_margin_deg), _opt(m.gain_margin_db),
                             _opt(m.sensitivity_peak_db), _opt(m.bandwidth_hz),
                             "yes" if la.closed_loop_stable else "NO"])
    g = la.gains
    w.table("arm_loop_shaping", ["configuration", "model", "joint", "crossover [Hz]",
                                 "phase margin [deg]", "gain margin [dB]",
                                 "sensitivity peak [dB]", "bandwidth [Hz]", "stable"], rows,
            caption=f"{w.outer_loop} + computed torque, {la.hardware.servo_rate_hz:g} Hz with "
                    f"ZOH and "
                    f"{la.hardware.delay_s * 1e3:g} ms delay, rigid arm at rest at q; "
                    f"equal-bandwidth gains wd = {g.wd_hz[0]:.4g} Hz, zeta = {g.zeta[0]:g}"
                    f"{_filters(g, w.outer_loop)} (the 6 dB rule on 1/s^2); each joint's loop "
                    "broken at its command, the others open")
    w.table("arm_requirements", ["joint", "lowest bandwidth [Hz]", "at configuration"],
            [[j, round(b, 3), c] for j, b, c in zip(rep.joint_names, rep.min_bandwidth_hz,
                                                     rep.worst_bandwidth_configuration,
                                                     strict=True)],
            caption=f"Section 1.1's requirements with each configuration's {APP_G_ERROR:g} "
                    f"worst-case model: bandwidth > {rep.min_bandwidth_limit_hz:g} Hz, "
                    f"worst decoupling margin {rep.worst_decoupling_margin_db:.2f} dB at "
                    f"{rep.worst_decoupling_configuration}")
    w.text(f"Requirements ({'PASSED' if rep.passed else 'FAILED'}): {rep.summary()}.")
    fig, _ = plot_loops(f"{arm.chain.path.name}: equal-bandwidth gains, "
                        f"{APP_G_ERROR:g} worst-case model", loops, joints=arm.joint_names)
    w.figure("arm_loops", fig, caption="Open loop C P_jj (Bode), |S| and |T| per joint and "
             f"configuration with the {APP_G_ERROR:g} worst-case decoupler model")


def _time_domain_corners(w: ArmReportWriter, n_params: int) -> tuple[int | None, str]:
    """The corners the time-domain section runs and the sentence that says so."""
    n_all = 2 ** n_params
    if n_all <= (TIME_DOMAIN_QUICK if w.quick else TIME_DOMAIN_ALL):
        return None, f"all {n_all} corners of the {n_params} uncertain parameters"
    k = TIME_DOMAIN_QUICK if w.quick else TIME_DOMAIN_ALL
    mode = "quick mode: " if w.quick else ""
    return k, (f"{mode}the {k} of the {n_all} corners worst ranked by the frequency-domain "
               "margin (App. G at 10 Hz, its minimum along the move), not all of them")


def section_time_domain(w: ArmReportWriter, arm: Arm, cfgs: Mapping[str, np.ndarray]
                        ) -> None:
    """App. G's model error in the time domain: one Drake run per corner on the move."""
    w.heading("Time-domain worst case")
    move = report_move(cfgs)
    corners, which = _time_domain_corners(w, len(arm.uncertain_parameters))
    td = time_domain_worst_case(move, error=APP_G_ERROR, plant_params=arm, corners=corners,
                                outer_loop=w.outer_loop, progress=False)
    if td.method == "search":
        which += (f"; beyond 21 parameters the ranking is among the {td.n_candidates} "
                  f"candidates of a local search along the move ({td.restarts} seeded random "
                  f"starts, seed {td.seed}), which can miss the worst corner")
    w.text(f"Every run is the closed-loop section's move {_deg(arm, move.q_start)} -> "
           f"{_deg(arm, move.q_end)} deg ({move.duration:.3g} s, plus 0.5 s) with the "
           f"decoupler's model at one sign corner of the {APP_G_ERROR:g} error: {which}.")
    w.table("arm_time_domain_worst_case", ["joint", "worst max error [rad]", "worst signs",
                                           "status", "frequency worst is time worst",
                                           "its rank"],
            [[j, float(e), s, st, "yes" if same else "no", rank]
             for j, e, s, st, same, rank in td.table()],
            caption=f"Worst corner per joint of {td.n_corners} runs (max |q_ref - q| from the "
                    f"encoders); frequency-domain worst corner's margin "
                    f"{td.frequency_margin_db:.2f} dB")
    w.table("arm_time_domain_corners", ["corner", "frequency margin [dB]",
                                        *(f"max error {j} [rad]" for j in arm.joint_names),
                                        "status"],
            [[int(c), round(float(m), 4), *(float(x) for x in e), st]
             for c, m, e, st in zip(td.corners, td.corner_frequency_margin_db,
                                    td.corner_max_error_rad, td.corner_status, strict=True)],
            caption="Every corner run (index into corner_signs(P)), its frequency-domain "
                    "margin along the move and its largest tracking error per joint")


ARM_SECTIONS: tuple[Callable[..., None], ...] = (
    section_model, section_coupling, section_worst_case, section_closed_loop,
    section_loop_shaping, section_time_domain, section_identification)


def run_arm_report(arm: Arm | str | Path, out_dir: str | Path = "scara_drake_report", *,
                   quick: bool = False, configurations: Mapping[str, Any] | None = None,
                   force: bool = False, echo: Callable[[str], None] | None = None,
                   progress: Callable[[str], None] | None = None,
                   outer_loop: str = "pd") -> ArmReportWriter:
    """Every section of :data:`ARM_SECTIONS` for ``arm`` (an Arm or its file) into
    ``out_dir`` (report.md, report.html, one CSV per table), staged as
    :func:`scara_drake.report.run_report`. ``configurations``: name -> q [rad; m] (default
    :func:`default_configurations`); ``outer_loop``: the closed-loop, loop-shaping and
    time-domain sections' (one of ARM_OUTER_LOOPS, default "pd"). Raises ValueError for a
    bad file, q, outer loop or folder."""
    if outer_loop not in ARM_OUTER_LOOPS:
        raise ValueError(f"outer_loop must be one of {ARM_OUTER_LOOPS} for an arm's report, "
                         f"got {outer_loop!r}")
    arm = arm if isinstance(arm, Arm) else load_arm(arm)
    cfgs = default_configurations(arm) if configurations is None else {
        str(k): np.asarray(v, dtype=float) for k, v in configurations.items()}
    for name, q in cfgs.items():
        if q.shape != (arm.num_joints,) or not np.all(np.isfinite(q)):
            raise ValueError(f"configuration {name!r} must be {arm.num_joints} finite "
                             f"values, got {q.tolist()!r}")
    if not cfgs:
        raise ValueError("configurations must name at least one configuration")
    t0 = time.perf_counter()
    target = check_output_folder(out_dir, force=force, writes=REPORT_WRITES, what="out_dir")
    prog = progress if progress is not None else (lambda s: None)
    with staged_folder(target, force=force) as stage:
        w = ArmReportWriter(stage, quick=quick,
                            echo=echo if echo is not None else (lambda s: None))
        w.arm_label = f"{arm.chain.path.name} ({arm.num_joints} joints)"
        w.outer_loop = outer_loop
        for k, section in enumerate(ARM_SECTIONS, start=1):
            name = section.__name__.removeprefix("section_")
            prog(f"[{k}/{len(ARM_SECTIONS)}] {name} ...")
            ts, cs = time.perf_counter(), time.process_time()
            section(w, arm, cfgs)
            w.timings.append(SectionTiming(name, time.perf_counter() - ts,
                                           time.process_time() - cs))
        elapsed = time.perf_counter() - t0
        w.write_markdown(elapsed)
        w.write_html(elapsed)
    w.out_dir = target
    w.files = [target / f.name for f in w.files]
    w.elapsed_s = elapsed
    w.peak_memory_mib = peak_memory_mib()
    return w
