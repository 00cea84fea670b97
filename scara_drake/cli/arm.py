"""The arm's simulation and frequency commands: ``simulate`` (a closed-loop run of ch. 6
with its metrics and CSV), ``frf`` (coupled / decoupled frequency responses, App. B and
section 6.1) and ``sweep`` (the App. G worst-case decoupling over the 512 corners). Each
command's parser is built by the ``_add_<command>_parser`` function beside it.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.decoupling import coupled_frf, decoupled_frf, worst_case_decoupling
from ..analysis.sweeps import shutdown_default_executor
from ..diagrams import build_closed_loop
from ..identification import excitation_trajectory
from ..lti.model import freqs_log
from ..outputs import atomic_path
from ..parameters import INERTIAL_FIELDS
from ..simulation import MAX_DURATION_S, simulate
from ..trajectory import SERVO_PERIOD, PointToPoint, motion
from .shared import (
    EXIT_DIVERGED,
    EXIT_SAFETY_STOP,
    JOINTS,
    OUTER_LOOPS,
    CliError,
    _common,
    _deg_label,
    _delay_s,
    _duration,
    _envelope,
    _fmt,
    _force_option,
    _fraction,
    _gain_options,
    _gains,
    _gains_settings,
    _int_in,
    _json_epilog,
    _nonnegative,
    _option,
    _out_file,
    _plant_params,
    _pose,
    _positive,
    _positive_list,
    _positive_triple,
    _print_json,
    _rad,
    _rate_options,
    _table,
    _triple,
    _worst_model,
)


# =============================================================================== simulate
def _add_simulate_parser(sub) -> argparse.ArgumentParser:
    """``simulate``: one closed loop on the sampled-data robot (ch. 6)."""
    p = sub.add_parser(
        "simulate", help="simulate a closed loop and print its tracking metrics",
        description="Simulate one of the report's control structures on the sampled-data "
                    "robot (flexible modes, encoder quantisation, computation delay, 16-bit "
                    "DAC) and print the status and per-joint metrics.",
        epilog=_json_epilog("status, metrics, n_samples, t_end_s, wall_time_s, csv"))
    p.add_argument("--outer-loop", choices=OUTER_LOOPS, default="observer_corrector",
                   help="control structure")
    mv = p.add_mutually_exclusive_group()
    mv.add_argument("--motion", type=_int_in(1, 8, "an integer 1-8"), metavar="N", default=None,
                    help="motion 1-8 of Fig. 6.6 / Table 6.4 (default 7: folded -> extended)")
    mv.add_argument("--move", type=_triple, nargs=2, metavar=("Q0", "Q1"), default=None,
                    help="point-to-point move from Q0 to Q1, each 'a,b,c' in degrees")
    mv.add_argument("--excitation", type=_positive, metavar="S", default=None,
                    help="the optimised Fourier excitation of the least squares (eq. 2.5; "
                         "identification.excitation_trajectory) for S seconds, a whole "
                         "number of 10 s periods: its --csv feeds 'identify --method ls'")
    p.add_argument("--v-max", type=_positive_triple, metavar="RAD_S", default=10.0,
                   help="joint velocity limit [rad/s] (one value or a,b,c)")
    p.add_argument("--a-max", type=_positive_triple, metavar="RAD_S2", default=10.0,
                   help="joint acceleration limit [rad/s^2] (one value or a,b,c)")
    p.add_argument("--model-error", type=_fraction, metavar="FRACTION", default=0.0,
                   help="decoupler model error fraction with the App. G worst-case pattern "
                        "(0: perfect model)")
    p.add_argument("--model-error-at", choices=("start", "end"), default="start",
                   help="configuration of the motion whose worst-case pattern is used")
    p.add_argument("--payload", type=_nonnegative, metavar="KG", default=0.0,
                   help="payload [kg] at the end effector R3, unknown to the decoupler")
    _gain_options(p)
    hw = p.add_argument_group("hardware")
    _rate_options(hw)
    hw.add_argument("--no-quantize", action="store_true", help="no encoder quantisation")
    hw.add_argument("--no-dac", action="store_true", help="no DAC rounding and saturation")
    hw.add_argument("--error-bound-rad", type=_positive, metavar="RAD", default=0.05,
                    help="safety stop (brake clamps) when a tracking error exceeds this [rad]")
    p.add_argument("--duration", type=_duration, metavar="S", default=None,
                   help=f"simulated time [s], at most {MAX_DURATION_S:g} (default: the motion "
                        "plus 1 s); runs of 30 s or more show a progress line on a terminal")
    p.add_argument("--fused", action="store_true",
                   help="compile the outer loop into one LinearSystem (same signals, faster)")
    p.add_argument("--csv", metavar="FILE", default=None,
                   help="write the time series (t, q, q_ref, error, tau, dac_counts, "
                        "velocities) with a header row")
    p.add_argument("--strict", action="store_true", help="exit with code 3 on a safety stop")
    _force_option(p)
    _common(p)
    p.set_defaults(func=_cmd_simulate)
    return p


def _resolve_motion(args: argparse.Namespace):
    """('move', (q0, q1)) or ('motion', n); a flag beats a configured value."""
    cli = getattr(args, "_cli_dests", set())
    has_motion, has_move = args.motion is not None, args.move is not None
    if has_motion and has_move:
        if "move" in cli and "motion" not in cli:
            has_motion = False
        elif "motion" in cli and "move" not in cli:
            has_move = False
        else:
            raise CliError("--motion and --move: give one of them")
    if has_move:
        return "move", tuple(args.move)
    return "motion", 7 if args.motion is None else int(args.motion)


def _excitation_motion(seconds: float) -> tuple[Any, dict[str, Any]]:
    """The ``--excitation`` motion (Swevers 1997, the design of
    :func:`~scara_drake.identification.excitation_trajectory`) and its settings."""
    with _option("--excitation"):
        m = excitation_trajectory(seconds)
    peaks = m.peaks()
    desc = {"number": None, "excitation_s": seconds, "periods": m.periods,
            "base_hz": m.base_hz, "condition_number": m.condition_number,
            "q_start_rad": m.q_start, "q_end_rad": m.q_end, "duration_s": m.duration,
            **{f"peak_{k}": v for k, v in peaks.items()}}
    return m, desc


def _simulate_motion(args: argparse.Namespace) -> tuple[str, Any, Any, dict[str, Any]]:
    """(kind, which, the motion, its settings) of ``--motion``, ``--move`` or
    ``--excitation``."""
    if getattr(args, "excitation", None) is not None:
        m, desc = _excitation_motion(args.excitation)
        return "excitation", args.excitation, m, desc
    kind, which = _resolve_motion(args)
    if kind == "move":
        with _option("--move"):
            m = PointToPoint(_rad(which[0]), _rad(which[1]), args.v_max, args.a_max,
                             time_grid=SERVO_PERIOD)
        motion_desc: dict[str, Any] = {"number": None}
    else:
        with _option("--motion"):
            m = motion(which, v_max=args.v_max, a_max=args.a_max)
        motion_desc = {"number": which}
    motion_desc.update(q_start_rad=m.q_start, q_end_rad=m.q_end,
                       v_max_rad_s=np.broadcast_to(m.v_max, (3,)),
                       a_max_rad_s2=np.broadcast_to(m.a_max, (3,)), duration_s=m.duration)
    return kind, which, m, motion_desc


def _cmd_simulate(args: argparse.Namespace) -> int:

    structure = args.outer_loop
    rate = args.sample_rate_hz
    delay = _delay_s(args, rate)
    if args.csv:
        _out_file("--csv", args.csv, args.force)
    kind, which, m, motion_desc = _simulate_motion(args)
    plant, nominal = _plant_params(args.payload)
    model = nominal
    if args.model_error > 0:
        if structure == "decentralized":
            raise CliError("--model-error: the decentralized structure has no decoupler")
        q_at = m.q_start if args.model_error_at == "start" else m.q_end
        model = _worst_model(q_at, args.model_error, nominal)
    gains = _gains(structure, args)
    options = dict(sample_rate_hz=rate, delay_s=delay, flexible=not args.no_flexible,
                   quantize=not args.no_quantize, dac=not args.no_dac,
                   error_bound_rad=args.error_bound_rad)
    cl = build_closed_loop(outer_loop=structure, motion=m, plant_params=plant,
                           model_params=model, gains=gains, fused=args.fused, **options)
    res = simulate(cl, args.duration)
    metrics = res.metrics()
    st = res.status
    status = {"completed": st.completed, "reason": st.reason, "joint": st.joint,
              "time_s": st.time, "message": st.message}
    csv_path = None
    if args.csv:
        csv_path = _write_sim_csv(res, args.csv)
    settings = _simulate_settings(args, m, motion_desc, gains, delay)
    if kind == "excitation":         # what identify --method ls needs to know of this log
        settings["motion"]["tau_shift_s"] = delay + 0.5 / rate
    code = EXIT_SAFETY_STOP if (args.strict and not st.completed) else 0
    if st.reason == "diverged":      # no result to speak of: always an error exit
        code = EXIT_DIVERGED
    if args.json:
        _print_json(_envelope("simulate", settings, status=status, metrics=metrics,
                              n_samples=int(res.t.size),
                              t_end_s=float(res.t[-1]) if res.t.size else 0.0,
                              wall_time_s=res.wall_time_s,
                              csv=None if csv_path is None else str(csv_path)))
        return code
    if kind == "move":
        what = f"move {_deg_label(which[0])} -> {_deg_label(which[1])} deg"
    elif kind == "excitation":
        what = (f"excitation {which:g} s (condition number "
                f"{motion_desc['condition_number']:.3g})")
    else:
        what = f"motion {which}"
    _print_simulate(args, what, m, delay, res, metrics)
    if csv_path is not None:
        print(f"wrote {csv_path}")
        if kind == "excitation":
            print(f"note: identify --method ls --data {csv_path} --tau-shift-ms "
                  f"{settings['motion']['tau_shift_s'] * 1e3:.6g} (the torque acts Tc + T/2 "
                  "after its angle sample, App. M; identify's default 0 costs up to 1 %)")
    return code


def _simulate_settings(args: argparse.Namespace, m, motion_desc: dict[str, Any], gains,
                       delay: float) -> dict[str, Any]:
    """The resolved inputs of a ``simulate`` run (the JSON ``settings``, SI)."""
    duration = args.duration if args.duration is not None else \
        float(getattr(m, "t_end", m.duration)) + 1.0
    return {"outer_loop": args.outer_loop, "motion": motion_desc,
            "model_error": args.model_error,
            "model_error_q_rad": None if args.model_error == 0 else
            (m.q_start if args.model_error_at == "start" else m.q_end),
            "payload_kg": args.payload, "gains": _gains_settings(gains),
            "sample_rate_hz": args.sample_rate_hz, "delay_s": delay,
            "flexible": not args.no_flexible, "quantize": not args.no_quantize,
            "dac": not args.no_dac, "error_bound_rad": args.error_bound_rad,
            "duration_s": duration, "fused": args.fused}


def _print_simulate(args: argparse.Namespace, what: str, m, delay: float, res,
                    metrics: dict[str, Any]) -> None:
    """The text output of ``simulate``: the run, its status and the per-joint metrics."""
    st = res.status
    model_txt = "perfect model" if args.model_error == 0 else \
        f"{args.model_error:g} worst-case model ({args.model_error_at})"
    print(f"simulate {args.outer_loop}: {what}, {m.duration:.4g} s move, {model_txt}"
          + (f", payload {args.payload:g} kg" if args.payload else "")
          + f"; {args.sample_rate_hz:g} Hz, delay {delay * 1e3:.4g} ms"
          + ("" if args.no_flexible else ", flexible") + ("" if args.no_quantize else
                                                          ", quantised")
          + ("" if args.no_dac else ", DAC"))
    span = float(res.t[-1]) if res.t.size else 0.0
    state = "completed" if st.completed else f"SAFETY STOP ({st.reason}): {st.message}"
    if st.reason == "diverged":
        state = f"DIVERGED (unstable loop): {st.message}"
    print(f"status: {state} ({span:.4g} s simulated, {res.t.size} samples, "
          f"{res.wall_time_s:.2f} s wall)")
    rows = []
    for name in JOINTS:
        if st.reason == "diverged":
            break                    # the numbers of a runaway are no metrics
        mj = metrics[name]
        st_ms = None if mj["settling_time_s"] is None else mj["settling_time_s"] * 1e3
        rows.append([name, _fmt(mj["max_error_rad"], ".4g"),
                     _fmt(mj["max_error_counts"], ".1f"), _fmt(mj["rms_error_rad"], ".4g"),
                     _fmt(st_ms, ".0f"), _fmt(mj["peak_torque_Nm"], ".4g"),
                     _fmt(mj["dac_saturated"])])
    if rows:
        print(_table(["joint", "max|e| [rad]", "max|e| [counts]", "rms e [rad]",
                      "settling [ms]", "peak |tau| [N m]", "DAC saturated"], rows))


def _write_sim_csv(res, path: str) -> Path:
    cols: list[np.ndarray] = [res.t[:, None]]
    names = ["t_s"]
    groups = [("q", "rad"), ("q_ref", "rad"), ("error", "rad"), ("tau", "Nm"),
              ("dac_counts", "counts"), ("qd_ref", "rad_s"), ("qd_raw", "rad_s"),
              ("qd_lowpass", "rad_s"), ("qd_observed", "rad_s"), ("qd_substitute", "rad_s")]
    for sig, unit in groups:
        data = res.error if sig == "error" else res.signals.get(sig)
        if data is None:
            continue
        cols.append(np.asarray(data, dtype=float))
        names += [f"{sig}_{j}_{unit}" for j in JOINTS]
    table = np.hstack(cols)
    p = Path(path)
    with _option("--csv"):
        try:
            with atomic_path(p) as tmp:
                np.savetxt(tmp, table, delimiter=",", header=",".join(names), comments="",
                           fmt="%.10g")
        except OSError as err:
            raise CliError(f"--csv: cannot write {p}: {err.strerror or err}") from None
    return p


# =============================================================================== frf
def _add_frf_parser(sub) -> argparse.ArgumentParser:
    """``frf``: the coupled or decoupled arm's FRF (App. B, section 6.1)."""
    p = sub.add_parser(
        "frf", help="frequency response of the coupled or decoupled arm",
        description="FRF [output, input] of the arm at rest: 'coupled' torque [N m] -> angle "
                    "[rad] (App. B), 'decoupled' decoupler input u [rad/s^2] -> angle [rad] "
                    "(section 6.1: -71.93 dB at 10 Hz with a perfect model).",
        epilog=_json_epilog("layout, input_unit, output_unit, joints, freqs_hz, "
                            "magnitude_db, phase_deg, highlights, csv"))
    p.add_argument("--q", type=_pose, default=(180.0, 180.0, 180.0), metavar="A,B,C",
                   help="configuration [deg]")
    p.add_argument("--kind", choices=("coupled", "decoupled"), default="decoupled",
                   help="torque -> angle of the bare arm, or u -> angle behind the decoupler")
    p.add_argument("--model-error", type=_fraction, metavar="FRACTION", default=0.0,
                   help="decoupler model error with the worst-case pattern at q (decoupled)")
    p.add_argument("--payload", type=_nonnegative, metavar="KG", default=0.0,
                   help="payload [kg] at R3 carried by the plant, unknown to the decoupler")
    p.add_argument("--flexible", action="store_true", help="add the section-2.4 flexible modes")
    p.add_argument("--f-min", type=_positive, metavar="HZ", default=1.0,
                   help="lowest frequency [Hz]")
    p.add_argument("--f-max", type=_positive, metavar="HZ", default=500.0,
                   help="highest frequency [Hz]")
    p.add_argument("--n", type=_int_in(2, None, "an integer >= 2"), metavar="N", default=200,
                   help="number of log-spaced frequencies")
    p.add_argument("--at", type=_positive_list, default=[1.0, 10.0, 100.0], metavar="F,...",
                   help="frequencies [Hz] printed as tables (evaluated exactly)")
    p.add_argument("--csv", metavar="FILE", default=None,
                   help="write magnitude [dB] and phase [deg] of every [output, input]")
    _force_option(p)
    _common(p)
    p.set_defaults(func=_cmd_frf)
    return p


def _db(x):
    """20 log10 |x| [dB] (-inf for a zero, without a warning)."""
    with np.errstate(divide="ignore"):
        return 20 * np.log10(np.abs(x))


def _write_frf_csv(path: str, f: np.ndarray, G: np.ndarray) -> Path:
    """``frf --csv``: magnitude [dB] and phase [deg] of every [output, input] per frequency."""
    csv_path = Path(path)
    names = ["freq_hz"]
    cols = [f[:, None]]
    for kind, data in (("mag_db", _db(G)), ("phase_deg", np.degrees(np.angle(G)))):
        for o, on in enumerate(JOINTS):
            for i, inn in enumerate(JOINTS):
                names.append(f"{kind}_out_{on}_in_{inn}")
                cols.append(data[:, o, i][:, None])
    try:
        with atomic_path(csv_path) as tmp:
            np.savetxt(tmp, np.hstack(cols), delimiter=",", header=",".join(names),
                       comments="", fmt="%.10g")
    except OSError as err:
        raise CliError(f"--csv: cannot write {csv_path}: {err.strerror or err}") from None
    return csv_path


def _cmd_frf(args: argparse.Namespace) -> int:

    q = _rad(args.q)
    if args.csv:
        _out_file("--csv", args.csv, args.force)
    if args.f_max <= args.f_min:
        raise CliError(f"--f-max: must exceed --f-min ({args.f_min:g} Hz), got {args.f_max:g}")
    f = freqs_log(args.f_min, args.f_max, args.n)
    at = np.array(sorted(set(args.at)), dtype=float)
    plant, nominal = _plant_params(args.payload)
    if args.kind == "coupled":
        if args.model_error > 0:
            raise CliError("--model-error: applies to --kind decoupled (the coupled arm has "
                           "no decoupler)")
        with _option("--q"):
            G = coupled_frf(q, f, params=plant, flexible=args.flexible)
            H = coupled_frf(q, at, params=plant, flexible=args.flexible)
        in_unit = "N m"
    else:
        model = nominal if args.model_error == 0 else _worst_model(q, args.model_error, nominal)
        with _option("--q"):
            G = decoupled_frf(q, f, plant_params=plant, model_params=model,
                              flexible=args.flexible)
            H = decoupled_frf(q, at, plant_params=plant, model_params=model,
                              flexible=args.flexible)
        in_unit = "rad/s^2"
    csv_path = _write_frf_csv(args.csv, f, G) if args.csv else None
    highlights = [{"freq_hz": float(fk), "magnitude_db": _db(H[k]),
                   "phase_deg": np.degrees(np.angle(H[k]))} for k, fk in enumerate(at)]
    settings = {"kind": args.kind, "q_rad": q, "model_error": args.model_error,
                "payload_kg": args.payload, "flexible": args.flexible, "f_min_hz": args.f_min,
                "f_max_hz": args.f_max, "n": args.n}
    if args.json:
        _print_json(_envelope("frf", settings, layout="[frequency][output][input]",
                              input_unit=in_unit, output_unit="rad", joints=list(JOINTS),
                              freqs_hz=f, magnitude_db=_db(G),
                              phase_deg=np.degrees(np.angle(G)), highlights=highlights,
                              csv=None if csv_path is None else str(csv_path)))
        return 0
    print(f"frf {args.kind} at q = {_deg_label(args.q)} deg: {in_unit} -> rad, "
          f"|G| [dB] per [output, input]"
          + (f", model error {args.model_error:g}" if args.model_error else "")
          + (f", payload {args.payload:g} kg" if args.payload else "")
          + (", flexible" if args.flexible else ""))
    for h in highlights:
        print(f"\n{h['freq_hz']:g} Hz")
        rows = [[f"out {on}"] + [_fmt(h["magnitude_db"][o, i], ".2f") for i in range(3)]
                for o, on in enumerate(JOINTS)]
        print(_table(["", *(f"in {n}" for n in JOINTS)], rows))
    if csv_path is not None:
        print(f"\nwrote {csv_path} ({f.size} frequencies {args.f_min:g}-{args.f_max:g} Hz)")
    return 0


# =============================================================================== sweep
def _add_sweep_parser(sub) -> argparse.ArgumentParser:
    """``sweep``: the App. G worst case over the 2^9 sign corners."""
    p = sub.add_parser(
        "sweep", help="worst-case decoupling over the 512 model-error corners (App. G)",
        description="Worst of the 2^9 sign corners of the decoupler's model error at one "
                    "configuration (Tables G.1-G.3), with an interior search.",
        epilog=_json_epilog("margin_db, per_input_margin_db, signs, sign_fields, "
                            "gains_freq_hz, gains_db, velocity_gains_db, report_gains, "
                            "interior"))
    p.add_argument("--error", type=_fraction, metavar="FRACTION", default=0.07,
                   help="model error fraction")
    p.add_argument("--q", type=_pose, default=(180.0, 180.0, 180.0), metavar="A,B,C",
                   help="configuration [deg]")
    p.add_argument("--freq-hz", type=_positive_list, default=[10.0], metavar="F,...",
                   help="frequency [Hz] or list; the margin is the minimum over them")
    p.add_argument("--input-joint", choices=JOINTS + ("each", "all"), default="each",
                   help="the actuated joint considered (Table G.1: shoulder); 'each' "
                        "(default): every input at its own worst corner, as Table G.2; "
                        "'all': the one corner worst over all inputs")
    p.add_argument("--payload", type=_nonnegative, metavar="KG", default=0.0,
                   help="payload [kg] at R3 unknown to the decoupler (App. G.2)")
    p.add_argument("--flexible", action="store_true", help="add the flexible modes")
    p.add_argument("--no-interior", action="store_true", help="skip the interior search")
    p.add_argument("--executor", choices=("auto", "serial", "threads", "processes"),
                   default="auto",
                   help="where the corners run: auto (this process: the batched corners take "
                        "milliseconds), serial, threads or a process pool")
    _common(p)
    p.set_defaults(func=_cmd_sweep)
    return p


def _sweep_note(args: argparse.Namespace) -> str:
    """One line: which reading of the worst case the gains table shows, and why."""
    if args.input_joint == "each":
        return ("gains per input at that input's own worst corner, as Table G.2 (the "
                "margin is the same either way); --input-joint all shows the one corner "
                "worst over all inputs")
    if args.input_joint == "all":
        return ("gains at the one corner worst over all inputs (Table G.2 takes each "
                "input's own worst corner: --input-joint each)")
    return f"input {args.input_joint} only (Table G.1: shoulder)"


def _sweep_each(args: argparse.Namespace, **kw):
    """Table G.2's reading: each input at its own worst corner. Returns the worst input's
    result with ``gains_db`` / ``velocity_gains_db`` column i from input i's worst corner,
    and the three signs patterns."""
    per = [worst_case_decoupling(args.error, input_joint=i, **kw) for i in range(3)]
    worst = min(per, key=lambda r: r.margin_db)
    cols = {name: np.column_stack([getattr(r, name)[:, i] for i, r in enumerate(per)])
            for name in ("gains_db", "velocity_gains_db")}
    per_input = [float(r.margin_db) for r in per]
    wc = dataclasses.replace(worst, input_joint=None, per_input_margin_db=np.array(per_input),
                             **cols)
    return wc, {n: r.signs for n, r in zip(JOINTS, per, strict=True)}


def _cmd_sweep(args: argparse.Namespace) -> int:

    q = _rad(args.q)
    plant, nominal = _plant_params(args.payload)
    freq = args.freq_hz[0] if len(args.freq_hz) == 1 else args.freq_hz
    ij = None if args.input_joint in ("all", "each") else args.input_joint
    executor = args.executor
    kw = dict(q=q, freq_hz=freq, params=plant,
              model_params=nominal if args.payload > 0 else None, flexible=args.flexible,
              executor=executor, check_interior=not args.no_interior)
    per_signs = None
    try:
        if args.input_joint == "each":
            wc, per_signs = _sweep_each(args, **kw)
        else:
            wc = worst_case_decoupling(args.error, input_joint=ij, **kw)
    finally:
        if executor == "processes":
            shutdown_default_executor()
    interior = {"checked": wc.interior_margin_db is not None,
                "margin_db": wc.interior_margin_db, "signs": wc.interior_signs,
                "worse": wc.interior_worse, "evaluations": wc.interior_evaluations}
    settings = {"error": args.error, "q_rad": q, "freq_hz": args.freq_hz,
                "input_joint": args.input_joint if ij is None else ij,
                "payload_kg": args.payload, "flexible": args.flexible,
                "executor": args.executor, "check_interior": not args.no_interior}
    if args.json:
        _print_json(_envelope("sweep", settings, margin_db=wc.margin_db,
                              per_input_margin_db=wc.per_input_margin_db,
                              signs=wc.signs, sign_fields=list(INERTIAL_FIELDS),
                              gains_freq_hz=wc.gains_freq_hz, gains_db=wc.gains_db,
                              velocity_gains_db=wc.velocity_gains_db,
                              report_gains=wc.report_gains(), interior=interior,
                              per_input_signs=per_signs, note=_sweep_note(args)))
        return 0
    print(f"note: {_sweep_note(args)}")
    print(f"worst-case decoupling: {args.error:g} model error at q = {_deg_label(args.q)} deg, "
          f"{', '.join(f'{v:g}' for v in args.freq_hz)} Hz, input "
          f"{args.input_joint}" + (f", payload {args.payload:g} kg" if args.payload else ""))
    for title, data in (("velocity gains [dB] (the report's tables)", wc.velocity_gains_db),
                        ("position gains [dB]", wc.gains_db)):
        print(f"\n{title} at {wc.gains_freq_hz:g} Hz, [output, input]")
        rows = [[f"out {on}"] + [_fmt(data[o, i], ".2f") for i in range(3)]
                for o, on in enumerate(JOINTS)]
        print(_table(["", *(f"in {n}" for n in JOINTS)], rows))
    print(f"\nmargin: {wc.margin_db:.2f} dB ("
          + ", ".join(f"{n} {v:.2f}" for n, v in zip(JOINTS, wc.per_input_margin_db,
                                                      strict=True))
          + ")" + ("  DECOUPLING LOST" if wc.margin_db <= 0 else ""))
    for who, signs in (per_signs or {"": wc.signs}).items():
        print(f"worst signs{' (input ' + who + ')' if who else ''}: "
              + " ".join(f"{n}{'+' if s > 0 else '-'}"
                         for n, s in zip(INERTIAL_FIELDS, signs, strict=True)))
    if interior["checked"]:
        print(f"interior search: min {wc.interior_margin_db:.2f} dB over "
              f"{wc.interior_evaluations} local searches; "
              + ("a point INSIDE the box is worse than every corner" if wc.interior_worse
                 else "no interior point worse than the worst corner"))
    else:
        print("interior search: skipped")
    return 0
