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
from ..constants import APP_G_ERROR
from ..diagrams import build_closed_loop
from ..loop_config import resolve_gains
from ..lti.model import freqs_log
from ..parameters import INERTIAL_FIELDS
from ..simulation import MAX_DURATION_S, simulate
from ..trajectory import motion_end
from . import any_arm
from .options import add_loop_options, loop_config
from .shared import (
    EXIT_DIVERGED,
    EXIT_SAFETY_STOP,
    JOINTS,
    CliError,
    _common,
    _deg_label,
    _duration,
    _envelope,
    _fmt,
    _force_option,
    _fraction,
    _frequency,
    _frequency_list,
    _gains_settings,
    _grid_size,
    _json_epilog,
    _nonnegative,
    _option,
    _out_file,
    _plant_params,
    _pose_values,
    _print_json,
    _rad,
    _table,
    _worst_model,
    _write_csv,
    _write_frf_csv,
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
    add_loop_options(p)
    p.add_argument("--duration", type=_duration, metavar="S", default=None,
                   help=f"simulated time [s], at most {MAX_DURATION_S:g} (default: the motion "
                        "plus 1 s); runs of 30 s or more show a progress line on a terminal")
    p.add_argument("--csv", metavar="FILE", default=None,
                   help="write the time series (t, q, q_ref, error, tau, dac_counts, "
                        "velocities) with a header row")
    p.add_argument("--strict", action="store_true", help="exit with code 3 on a safety stop")
    _force_option(p)
    _common(p)
    any_arm.add_arm_option(p)
    p.set_defaults(func=_cmd_simulate)
    return p


def _motion_settings(m, number: int | None) -> dict[str, Any]:
    """The JSON ``settings.motion`` of the run's trajectory ``m``."""
    if hasattr(m, "condition_number"):           # the --excitation trajectory (eq. 2.5)
        return {"number": None, "excitation_s": m.duration, "periods": m.periods,
                "base_hz": m.base_hz, "condition_number": m.condition_number,
                "q_start_rad": m.q_start, "q_end_rad": m.q_end, "duration_s": m.duration,
                **{f"peak_{k}": v for k, v in m.peaks().items()}}
    # a LoopConfig file's MoveSequence has limits per move, none of its own: None (it
    # raised AttributeError after the run, with a traceback)
    limits = {k: None if getattr(m, name, None) is None else
              np.broadcast_to(getattr(m, name), (3,))
              for k, name in (("v_max_rad_s", "v_max"), ("a_max_rad_s2", "a_max"))}
    return {"number": number, "q_start_rad": m.q_start, "q_end_rad": m.q_end, **limits,
            "duration_s": m.duration}


def _cmd_simulate(args: argparse.Namespace) -> int:
    if getattr(args, "_arm", None) is not None:
        return any_arm.cmd_simulate(args, args._sub_actions)
    if args.csv:
        _out_file("--csv", args.csv, args.force)
    config, number = loop_config(args)
    cl = build_closed_loop(config)
    m = cl.motion
    res = simulate(cl, args.duration)
    metrics = res.metrics()
    st = res.status
    status = {"completed": st.completed, "reason": st.reason, "joint": st.joint,
              "time_s": st.time, "message": st.message}
    csv_path = None
    if args.csv:
        csv_path = _write_sim_csv(res, args.csv)
    settings = _simulate_settings(args, config, m, number)
    excitation = getattr(args, "excitation", None) is not None
    if excitation:                   # what identify --method ls needs to know of this log
        hw = config.hardware
        settings["motion"]["tau_shift_s"] = hw.delay_s + 0.5 / hw.sample_rate_hz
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
    if number is not None:
        what = f"motion {number}"
    elif excitation:
        what = (f"excitation {args.excitation:g} s (condition number "
                f"{m.condition_number:.3g})")
    elif args.move is not None:
        what = f"move {_deg_label(args.move[0])} -> {_deg_label(args.move[1])} deg"
    else:
        what = f"the file's motion {type(m).__name__}"
    _print_simulate(args, config, what, m, res, metrics)
    if csv_path is not None:
        print(f"wrote {csv_path}")
        if excitation:
            print(f"note: identify --method ls --data {csv_path} --tau-shift-ms "
                  f"{settings['motion']['tau_shift_s'] * 1e3:.6g} (the torque acts Tc + T/2 "
                  "after its angle sample, App. M; identify's default 0 costs up to 1 %)")
    return code


def _simulate_settings(args: argparse.Namespace, config, m,
                       number: int | None) -> dict[str, Any]:
    """The resolved inputs of a ``simulate`` run (the JSON ``settings``, SI)."""
    duration = args.duration if args.duration is not None else \
        motion_end(m) + 1.0
    error = args.model_error or 0.0
    hw = config.hardware
    return {"outer_loop": config.outer_loop, "motion": _motion_settings(m, number),
            "model_error": error,
            "model_error_q_rad": None if error == 0 else
            (m.q_start if args.model_error_at == "start" else m.q_end),
            "payload_kg": args.payload or 0.0,
            "gains": _gains_settings(resolve_gains(config.outer_loop, config.gains)),
            "sample_rate_hz": hw.sample_rate_hz, "delay_s": hw.delay_s,
            "flexible": config.flexible is not False, "quantize": hw.quantize,
            "dac": hw.dac, "error_bound_rad": config.error_bound_rad,
            "duration_s": duration, "fused": config.fused}


def _print_simulate(args: argparse.Namespace, config, what: str, m, res,
                    metrics: dict[str, Any]) -> None:
    """The text output of ``simulate``: the run, its status and the per-joint metrics."""
    st = res.status
    hw = config.hardware
    error, payload = args.model_error or 0.0, args.payload or 0.0
    model_txt = "perfect model" if error == 0 else \
        f"{error:g} worst-case model ({args.model_error_at})"
    print(f"simulate {config.outer_loop}: {what}, {m.duration:.4g} s move, {model_txt}"
          + (f", payload {payload:g} kg" if payload else "")
          + f"; {hw.sample_rate_hz:g} Hz, delay {hw.delay_s * 1e3:.4g} ms"
          + ("" if config.flexible is False else ", flexible")
          + (", quantised" if hw.quantize else "") + (", DAC" if hw.dac else ""))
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
    with _option("--csv"):
        return _write_csv(path, cols, names)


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
    p.add_argument("--q", type=_pose_values, default=(180.0, 180.0, 180.0), metavar="A,B,C",
                   help="configuration [deg]")
    p.add_argument("--kind", choices=("coupled", "decoupled"), default="decoupled",
                   help="torque -> angle of the bare arm, or u -> angle behind the decoupler")
    p.add_argument("--model-error", type=_fraction, metavar="FRACTION", default=0.0,
                   help="decoupler model error with the worst-case pattern at q (decoupled)")
    p.add_argument("--payload", type=_nonnegative, metavar="KG", default=0.0,
                   help="payload [kg] at R3 carried by the plant, unknown to the decoupler")
    p.add_argument("--flexible", action="store_true", help="add the section-2.4 flexible modes")
    p.add_argument("--f-min", type=_frequency, metavar="HZ", default=1.0,
                   help="lowest frequency [Hz]")
    p.add_argument("--f-max", type=_frequency, metavar="HZ", default=500.0,
                   help="highest frequency [Hz]")
    p.add_argument("--n", type=_grid_size(2), metavar="N", default=200,
                   help="number of log-spaced frequencies")
    p.add_argument("--at", type=_frequency_list, default=[1.0, 10.0, 100.0], metavar="F,...",
                   help="frequencies [Hz] printed as tables (evaluated exactly)")
    p.add_argument("--csv", metavar="FILE", default=None,
                   help="write magnitude [dB] and phase [deg] of every [output, input]")
    _force_option(p)
    _common(p)
    any_arm.add_arm_option(p)
    p.set_defaults(func=_cmd_frf)
    return p


def _db(x):
    """20 log10 |x| [dB] (-inf for a zero, without a warning)."""
    with np.errstate(divide="ignore"):
        return 20 * np.log10(np.abs(x))


def _cmd_frf(args: argparse.Namespace) -> int:
    if getattr(args, "_arm", None) is not None:
        return any_arm.cmd_frf(args, args._sub_actions)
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
    csv_path = _write_frf_csv(args.csv, f, G, JOINTS) if args.csv else None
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
                            "interior, per_input_signs, note"))
    p.add_argument("--error", type=_fraction, metavar="FRACTION", default=APP_G_ERROR,
                   help="model error fraction")
    p.add_argument("--q", type=_pose_values, default=(180.0, 180.0, 180.0), metavar="A,B,C",
                   help="configuration [deg]")
    p.add_argument("--freq-hz", type=_frequency_list, default=[10.0], metavar="F,...",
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
    any_arm.add_arm_option(p)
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
    if getattr(args, "_arm", None) is not None:
        return any_arm.cmd_sweep(args, args._sub_actions)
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
