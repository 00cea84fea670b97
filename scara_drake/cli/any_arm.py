"""``--arm FILE``: the commands for any serial arm read from a URDF or SDF file (issue 23).

``sweep``, ``frf``, ``simulate`` (a quintic ``--move`` or an ``--excitation`` whose
``--csv`` feeds ``identify --arm``) and ``tune`` take ``--arm FILE``
(:func:`scara_drake.arm.load_arm`); ``loops`` and ``requirements`` with ``--arm`` are in
:mod:`scara_drake.cli.arm_design`, ``identify --arm`` in :mod:`scara_drake.cli.identify`.
Joint values on the command line are in DEGREES (revolute joints; metres for prismatic
ones), n of them for an n-joint arm (``--q 0,-45,45,0,30,0`` for the PUMA 560).

:func:`check_joint_values` runs after parsing (:func:`scara_drake.cli._parse`): without
``--arm`` it applies the SCARA's checks of :func:`~scara_drake.cli.shared._pose` /
:func:`~scara_drake.cli.shared._triple` (three values, the +/-320 deg stoppers) with their
messages; with ``--arm`` it loads the file (a bad file: one line naming ``--arm``) and
checks the count and the file's joint limits. Everything printed is SI.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.decoupling import coupled_frf, decoupled_frf, worst_case_decoupling
from ..arm import Arm, load_arm
from ..diagrams import build_closed_loop
from ..identification import arm_excitation_trajectory
from ..loop_config import LoopConfig
from ..lti.model import freqs_log
from ..simulation import simulate
from ..systems.arm_blocks import (
    ArmGains,
    ArmHardware,
    ArmMove,
    equal_bandwidth_gains,
    quintic_duration,
    sensitivity_peak_db,
)
from ..systems.arm_outer_loops import (
    FILTER_RATIOS,
    check_outer_loop,
    default_gains,
    gains_at,
    structure_sensitivity_peak_db,
)
from .shared import (
    EXIT_DIVERGED,
    EXIT_SAFETY_STOP,
    Angles,
    CliError,
    _envelope,
    _fmt,
    _option,
    _out_file,
    _print_json,
    _table,
    _write_csv,
    _write_frf_csv,
)

__all__ = ["ARM_COMMANDS", "add_arm_option", "arm_q", "check_joint_values", "default_q",
           "joint_limits_deg", "quintic_duration"]

#: The commands with an ``--arm`` option.
ARM_COMMANDS = ("simulate", "frf", "sweep", "loops", "tune", "requirements", "identify",
                "report")
#: simulate --arm: the quintic move's default speed and acceleration limits [rad/s, rad/s^2]
#: (--v-max, --a-max), and its default excursion from the start on every revolute joint
#: [deg] and every prismatic one [m] (arm_report's 0.05 m).
ARM_V_MAX, ARM_A_MAX, ARM_DEFAULT_STEP_DEG, ARM_DEFAULT_STEP_M = 1.0, 2.0, 20.0, 0.05


def add_arm_option(p: argparse.ArgumentParser, what: str = "") -> None:
    p.add_argument("--arm", metavar="FILE", default=None,
                   help="any fixed-base serial arm from a URDF or SDF file instead of the "
                        "SCARA: joint values are then n comma-separated degrees"
                        + (f"; {what}" if what else ""))


# =============================================================================== joints
def joint_limits_deg(arm: Arm) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) of the file's joint limits in command-line units (deg; m)."""
    lo, hi = [], []
    for j in arm.chain.joints:
        a, b = float(j.position_lower_limits()[0]), float(j.position_upper_limits()[0])
        if j.type_name() == "revolute":
            a, b = math.degrees(a), math.degrees(b)
        lo.append(a)
        hi.append(b)
    return np.array(lo), np.array(hi)


def _revolute(arm: Arm) -> np.ndarray:
    return np.array([j.type_name() == "revolute" for j in arm.chain.joints])


def arm_q(arm: Arm, values: Any) -> np.ndarray:
    """Command-line joint values (deg for revolute joints, m for prismatic) -> SI."""
    v = np.asarray(values, dtype=float)
    return np.where(_revolute(arm), np.radians(v), v)


def _cli_units(arm: Arm, q: Any) -> np.ndarray:
    """SI joint values [rad; m] -> command-line units (deg for revolute joints; m)."""
    v = np.asarray(q, dtype=float)
    return np.where(_revolute(arm), np.degrees(v), v)


def default_q(arm: Arm) -> tuple[float, ...]:
    """The configuration of ``--arm`` without ``--q``: zero, or where zero lies outside a
    joint's range the middle of it (its finite limit when the other is infinite) [deg; m];
    the rule of :func:`scara_drake.arm_report.default_configurations`."""
    lo, hi = joint_limits_deg(arm)
    one = np.where(np.isfinite(lo), lo, np.where(np.isfinite(hi), hi, 0.0))
    mid = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), one)
    return tuple(np.where((lo <= 0.0) & (0.0 <= hi), 0.0, mid).tolist())


def _label(arm: Arm) -> str:
    return f"{arm.chain.path.name} ({arm.num_joints} joints: {', '.join(arm.joint_names)})"


def _check_on_arm(arm: Arm, option: str, q: Angles) -> None:
    n = arm.num_joints
    if len(q) != n:
        raise CliError(f"{option}: expected {n} comma-separated values [deg] for "
                       f"{_label(arm)}, got {q.text!r}")
    lo, hi = joint_limits_deg(arm)
    for name, v, a, b in zip(arm.joint_names, q, lo, hi, strict=True):
        if not a - 1e-9 <= v <= b + 1e-9:
            raise CliError(f"{option}: {name} {v:g} is beyond the file's joint limits "
                           f"[{a:g}, {b:g}] (deg; m for a prismatic joint), got {q.text!r}")


def _check_gain_on_arm(arm: Arm, option: str, values: Angles) -> None:
    """A gain option with ``--arm``: one positive value for every joint or one per joint."""
    n = arm.num_joints
    if len(values) not in (1, n) or any(v <= 0 for v in values):
        raise CliError(f"{option}: expected one or {n} comma-separated positive values [Hz] "
                       f"for {_label(arm)}, got {values.text!r}")


def _given(value: Any) -> list[Angles]:
    if isinstance(value, Angles):
        return [value]
    if isinstance(value, list | tuple) and not isinstance(value, Angles):
        return [v for v in value if isinstance(v, Angles)]
    return []


def check_joint_values(sub: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """After parsing: load ``--arm`` into ``args._arm`` (None without it) and check every
    joint-value option against it, or against the SCARA (its parse-time messages)."""
    path = getattr(args, "arm", None)
    arm = None
    if path is not None:
        try:
            arm = load_arm(path)
        except (ValueError, OSError) as err:
            sub.error(f"--arm: {err}")
    args._arm = arm
    for action in sub._actions:
        check = getattr(action.type, "scara_check", None)
        if check is None:
            continue
        option = "/".join(action.option_strings)
        where = f"argument {option}"
        if action.dest in getattr(args, "_config_dests", set()) \
                and action.dest not in getattr(args, "_argv_dests", set()):
            cfg = getattr(args, "config", None) or getattr(args, "global_config", None)
            where = f"--config: {cfg}: [{args.command}] {action.option_strings[-1][2:]}"
        for q in _given(getattr(args, action.dest, None)):
            if arm is None:
                try:
                    value = check(q.text)
                except argparse.ArgumentTypeError as err:
                    sub.error(f"{where}: {err}")
                if getattr(action.type, "scara_replace", False):
                    setattr(args, action.dest, value)
            else:
                try:
                    if getattr(action.type, "arm_gain", False):
                        _check_gain_on_arm(arm, option, q)
                    else:
                        _check_on_arm(arm, option, q)
                except CliError as err:
                    sub.error(str(err))


def refuse_options(args: argparse.Namespace, sub_actions: list, allowed: set[str],
                   why: str) -> None:
    """A CliError naming the first option given (command line or --config) that ``--arm``
    does not support."""
    given = set(getattr(args, "_cli_dests", set())) | set(getattr(args, "_config_dests",
                                                                   set()))
    for a in sub_actions:
        if a.dest in given and a.dest not in allowed and a.option_strings:
            raise CliError(f"{a.option_strings[-1]}: not available with --arm ({why})")


def arm_outer_loop(args: argparse.Namespace) -> str:
    """The outer loop of an arm's command: ``--outer-loop`` (or its alias ``--structure``)
    when given, else "pd" (the SCARA commands' own defaults do not apply to an arm)."""
    given = set(getattr(args, "_cli_dests", set())) | set(getattr(args, "_config_dests",
                                                                   set())) \
        | set(getattr(args, "_argv_dests", set()))
    value = getattr(args, "outer_loop", None) if "outer_loop" in given else None
    with _option("--outer-loop"):
        return check_outer_loop("pd" if value is None else value)


#: An arm's filter options and the outer loop that has each filter.
_FILTER_OPTIONS = {"lowpass_hz": "pd_lowpass", "observer_hz": "observer_corrector",
                   "corrector_hz": "observer_corrector"}


def _per_joint(values: Any, n: int) -> tuple[float, ...]:
    v = tuple(float(x) for x in values)
    return v * n if len(v) == 1 else v


def wd_gains(args: argparse.Namespace, arm: Arm, outer_loop: str,
             hardware: ArmHardware | None = None) -> ArmGains | None:
    """An arm's gains from ``--wd-hz`` (one wd or one per joint; the outer loop's filters
    at their rule's multiples of each joint's wd, :func:`gains_at`) and the filter options
    ``--lowpass-hz`` / ``--observer-hz`` / ``--corrector-hz`` (one or one per joint,
    replacing the rule's; without ``--wd-hz`` on the outer loop's default gains on
    ``hardware``). None when none is given (the default gains)."""
    n = arm.num_joints
    given = {k: getattr(args, k, None) for k in ("wd_hz", *_FILTER_OPTIONS)}
    if all(v is None for v in given.values()):
        return None
    for k, needs in _FILTER_OPTIONS.items():
        if given[k] is not None and outer_loop != needs:
            raise CliError(f"--{k.replace('_', '-')}: only the {needs} outer loop has it, "
                           f"not {outer_loop}")
    if given["wd_hz"] is not None:
        with _option("--wd-hz"):
            each = [gains_at(outer_loop, w, 1) for w in _per_joint(given["wd_hz"], n)]
            g = ArmGains(tuple(e.wd_hz[0] for e in each), tuple(e.zeta[0] for e in each),
                         **{f: tuple(getattr(e, f)[0] for e in each)
                            for f in ("lowpass_hz", "lowpass_damping", "observer_hz",
                                      "observer_damping", "corrector_hz",
                                      "corrector_damping")
                            if getattr(each[0], f) is not None})
    else:
        with _option("--sample-rate-hz"):
            g = default_gains(outer_loop, n, hardware)
    for k in _FILTER_OPTIONS:
        if given[k] is not None:
            with _option(f"--{k.replace('_', '-')}"):
                g = dataclasses.replace(g, **{k: _per_joint(given[k], n)})
    return g


def _q_or_default(arm: Arm, q: Any) -> tuple[float, ...]:
    return tuple(q) if isinstance(q, Angles) else default_q(arm)


def _deg(values: Any) -> str:
    return "[" + ",".join(f"{v:g}" for v in values) + "]"


def _wd_text(wd_hz: Any) -> str:
    """One wd when every joint has it, else one per joint: "50.78" or "[40,60]"."""
    if len(set(wd_hz)) == 1:
        return f"{wd_hz[0]:.4g}"
    return "[" + ",".join(f"{w:.4g}" for w in wd_hz) + "]"


def _q_unit(arm: Arm) -> str:
    """The unit of joint values printed in command-line units: deg, or "deg; m" for an arm
    with a prismatic joint (its value in metres)."""
    return "deg" if np.all(_revolute(arm)) else "deg; m"


def _worst_model(arm: Arm, q: np.ndarray, error: float) -> Arm:
    with _option("--model-error"):
        wc = worst_case_decoupling(error, q, params=arm)
        return arm.perturbed(error, wc.signs)


# =============================================================================== sweep
SWEEP_OPTIONS = {"error", "q", "freq_hz", "executor", "json", "config", "arm", "input_joint",
                 "no_interior"}


def cmd_sweep(args: argparse.Namespace, actions: list) -> int:
    """``sweep --arm``: all 2^P corners of the arm's uncertain parameters (App. G.1)."""
    arm: Arm = args._arm
    refuse_options(args, actions, SWEEP_OPTIONS, "the arm's worst case is over its "
                   "uncertain parameters, rigid, without a payload")
    if args.input_joint not in ("each", "all"):
        raise CliError(f"--input-joint: {args.input_joint!r} names a SCARA joint; an arm's "
                       "worst case takes every input (each / all)")
    qd = _q_or_default(arm, args.q)
    q = arm_q(arm, qd)
    freq = args.freq_hz[0] if len(args.freq_hz) == 1 else args.freq_hz
    t0 = time.perf_counter()
    with _option("--q"):
        wc = worst_case_decoupling(args.error, q, freq_hz=freq, params=arm,
                                   executor=args.executor)
    wall = time.perf_counter() - t0
    f0 = float(wc.freqs_hz[0])
    G = wc.frf[0]
    with np.errstate(divide="ignore"):  # an exactly decoupled pair (the SCARA's z): -inf dB
        gains_db = 20 * np.log10(np.abs(G))
    vel_db = gains_db + 20 * np.log10(2 * math.pi * f0)
    names = arm.joint_names
    settings = {"arm": str(arm.chain.path), "error": args.error, "q_rad": q,
                "freq_hz": args.freq_hz, "executor": args.executor}
    if args.json:
        _print_json(_envelope("sweep", settings, joints=list(names), margin_db=wc.margin_db,
                              per_input_margin_db=wc.per_input_margin_db, signs=wc.signs,
                              sign_fields=list(wc.parameters), n_corners=wc.n_corners,
                              method=wc.method,
                              gains_freq_hz=f0, gains_db=gains_db, velocity_gains_db=vel_db,
                              wall_time_s=wall))
        return 0
    P = len(wc.parameters)
    how = (f"all 2^{P} = {wc.n_corners} corners" if wc.method == "exact" else
           f"a coordinate-wise search of the 2^{P} corners ({wc.n_corners} evaluated; a "
           f"local worst, not an enumeration)")
    print(f"worst-case decoupling of {_label(arm)}: {args.error:g} model error at q = "
          f"{_deg(qd)} {_q_unit(arm)}, {', '.join(f'{v:g}' for v in args.freq_hz)} Hz, {how} "
          f"({wall:.2f} s)")
    print(f"\nvelocity gains [dB] at {f0:g} Hz, worst corner, [output, input]")
    rows = [[f"out {o}"] + [_fmt(vel_db[i, k], ".2f") for k in range(len(names))]
            for i, o in enumerate(names)]
    print(_table(["", *(f"in {n}" for n in names)], rows))
    print(f"\nmargin: {wc.margin_db:.2f} dB ("
          + ", ".join(f"{n} {v:.2f}" for n, v in zip(names, wc.per_input_margin_db,
                                                      strict=True))
          + ")" + ("  DECOUPLING LOST" if wc.margin_db <= 0 else ""))
    print("worst signs: " + " ".join(f"{n}{'+' if s > 0 else '-'}"
                                     for n, s in zip(wc.parameters, wc.signs, strict=True)))
    return 0


# =============================================================================== frf
FRF_OPTIONS = {"q", "kind", "model_error", "f_min", "f_max", "n", "at", "csv", "force", "json",
               "config", "arm"}


def cmd_frf(args: argparse.Namespace, actions: list) -> int:
    """``frf --arm``: the rigid arm's FRF at rest at q, with its gravity stiffness."""
    arm: Arm = args._arm
    refuse_options(args, actions, FRF_OPTIONS, "an arm's FRF is rigid, without a payload")
    if args.csv:  # before any work, as the SCARA's frf: an existing file needs --force
        _out_file("--csv", args.csv, args.force)
    if args.f_max <= args.f_min:
        raise CliError(f"--f-max: must exceed --f-min ({args.f_min:g} Hz), got {args.f_max:g}")
    qd = _q_or_default(arm, args.q)
    q = arm_q(arm, qd)
    f = freqs_log(args.f_min, args.f_max, args.n)
    at = np.array(sorted(set(args.at)), dtype=float)
    if args.kind == "coupled":
        if args.model_error > 0:
            raise CliError("--model-error: applies to --kind decoupled (the coupled arm has "
                           "no decoupler)")
        with _option("--q"):
            G, H = coupled_frf(q, f, params=arm), coupled_frf(q, at, params=arm)
        in_unit = "N m"
    else:
        model = arm if args.model_error == 0 else _worst_model(arm, q, args.model_error)
        with _option("--q"):
            G = decoupled_frf(q, f, plant_params=arm, model_params=model)
            H = decoupled_frf(q, at, plant_params=arm, model_params=model)
        in_unit = "rad/s^2"
    names = arm.joint_names
    csv_path = _write_frf_csv(args.csv, f, G, names) if args.csv else None
    with np.errstate(divide="ignore"):
        hl = [{"freq_hz": float(fk), "magnitude_db": 20 * np.log10(np.abs(H[k])),
               "phase_deg": np.degrees(np.angle(H[k]))} for k, fk in enumerate(at)]
    if args.json:
        settings = {"arm": str(arm.chain.path), "kind": args.kind, "q_rad": q,
                    "model_error": args.model_error, "f_min_hz": args.f_min,
                    "f_max_hz": args.f_max, "n": args.n}
        with np.errstate(divide="ignore"):
            mag = 20 * np.log10(np.abs(G))
        _print_json(_envelope("frf", settings, layout="[frequency][output][input]",
                              input_unit=in_unit, output_unit="rad", joints=list(names),
                              freqs_hz=f, magnitude_db=mag, phase_deg=np.degrees(np.angle(G)),
                              highlights=hl, csv=None if csv_path is None else str(csv_path)))
        return 0
    print(f"frf {args.kind} of {_label(arm)} at q = {_deg(qd)} {_q_unit(arm)}: {in_unit} -> rad, "
          "|G| [dB] per [output, input]"
          + (f", model error {args.model_error:g}" if args.model_error else ""))
    for h in hl:
        print(f"\n{h['freq_hz']:g} Hz")
        rows = [[f"out {o}"] + [_fmt(h["magnitude_db"][i, k], ".2f")
                                for k in range(len(names))] for i, o in enumerate(names)]
        print(_table(["", *(f"in {n}" for n in names)], rows))
    if csv_path is not None:
        print(f"\nwrote {csv_path} ({f.size} frequencies {args.f_min:g}-{args.f_max:g} Hz)")
    return 0


# =============================================================================== simulate
SIMULATE_OPTIONS = {"arm", "move", "excitation", "v_max", "a_max", "model_error", "model_error_at",
                    "duration", "csv", "strict", "force", "json", "config", "outer_loop",
                    "sample_rate_hz", "delay_ms", "no_quantize", "no_dac", "wd_hz",
                    "lowpass_hz", "observer_hz", "corrector_hz", "error_bound_rad"}


def _scalar(option: str, value: Any, default: float) -> float:
    if value is None:
        return default
    if isinstance(value, tuple):
        raise CliError(f"{option}: give one value for every joint of an arm, got "
                       f"{','.join(f'{v:g}' for v in value)}")
    return float(value)


def arm_loop_config(args: argparse.Namespace) -> LoopConfig:
    """simulate --arm: the LoopConfig of the arm (pd outer loop, ArmHardware, ArmMove)."""
    arm: Arm = args._arm
    if getattr(args, "excitation", None) is not None:
        return _excitation_config(args, arm)
    if args.move is not None:
        start, end = (arm_q(arm, m) for m in args.move)
    else:
        q0 = default_q(arm)
        lo, hi = joint_limits_deg(arm)
        size = np.where(_revolute(arm), ARM_DEFAULT_STEP_DEG, ARM_DEFAULT_STEP_M)
        step = np.where(np.asarray(q0) + size <= hi, size, -size)
        start, end = arm_q(arm, q0), arm_q(arm, np.asarray(q0) + step)
    v = _scalar("--v-max", args.v_max, ARM_V_MAX)
    a = _scalar("--a-max", args.a_max, ARM_A_MAX)
    move = ArmMove(tuple(start), tuple(end), quintic_duration(end - start, v, a))
    return _config(args, arm, move, start, end)


def _config(args: argparse.Namespace, arm: Arm, motion: Any, start: np.ndarray,
            end: np.ndarray) -> LoopConfig:
    """The LoopConfig of ``motion``: hardware, gains, the model (worst at start or end)."""
    with _option("--sample-rate-hz", {"delay_s": "--delay-ms"}):
        hw = ArmHardware(servo_rate_hz=args.sample_rate_hz or 1000.0,
                         delay_s=(args.delay_ms or 0.0) / 1e3, quantize=not args.no_quantize,
                         dac=not args.no_dac)
    outer = arm_outer_loop(args)
    gains = wd_gains(args, arm, outer, hw)
    if gains is None:  # the config keeps None (the default gains of its hardware); the
        # 6 dB rule is checked here, where a rate it cannot meet names --sample-rate-hz
        with _option("--sample-rate-hz", {"delay_s": "--delay-ms"}):
            default_gains(outer, arm.num_joints, hw)
    error = args.model_error or 0.0
    model = arm
    if error > 0:
        at = start if args.model_error_at == "start" else end
        model = _worst_model(arm, at, error)
    kw = {} if args.error_bound_rad is None else {"error_bound_rad": args.error_bound_rad}
    with _option("--arm"):
        return LoopConfig(outer_loop=outer, motion=motion, plant_params=arm,
                          model_params=model, hardware=hw, gains=gains, **kw)


#: simulate --arm --excitation: the excitation's default speed and acceleration limits
#: (identification.arm_excitation_trajectory's) and its largest excursion [rad or m].
EXCITATION_V_MAX, EXCITATION_A_MAX, EXCITATION_AMPLITUDE = 2.0, 5.0, 1.0


def _excitation_config(args: argparse.Namespace, arm: Arm) -> LoopConfig:
    """simulate --arm --excitation S: the n-joint Fourier excitation (eq. 2.5 generalised,
    identification.arm_excitation_trajectory) about the default configuration, its
    excursion within 90 % of the file's joint limits and EXCITATION_AMPLITUDE."""
    if args.move is not None:
        raise CliError("--excitation: give either --move or --excitation")
    center = arm_q(arm, default_q(arm))
    lo, hi = (arm_q(arm, x) for x in joint_limits_deg(arm))
    room = np.minimum(center - lo, hi - center)
    amp = float(min(EXCITATION_AMPLITUDE, 0.9 * np.min(room)))
    v = _scalar("--v-max", args.v_max, EXCITATION_V_MAX)
    a = _scalar("--a-max", args.a_max, EXCITATION_A_MAX)
    with _option("--excitation"):
        ex = arm_excitation_trajectory(arm, args.excitation, q_center=center,
                                       q_amplitude=amp, qd_max=v, qdd_max=a)
    return _config(args, arm, ex, center, center)


def _motion_settings(m: Any) -> dict[str, Any]:
    if isinstance(m, ArmMove):
        return {"q_start_rad": m.q_start, "q_end_rad": m.q_end, "duration_s": m.duration}
    return {"excitation_s": m.duration, "periods": m.periods, "base_hz": m.base_hz,
            "condition_number": m.condition_number, "q_center_rad": m.q0,
            "duration_s": m.duration}


def _write_sim_csv(res: Any, path: str, names: tuple[str, ...]) -> Path:
    cols, header = [res.t[:, None]], ["t_s"]
    for sig, unit in (("q", "rad"), ("q_ref", "rad"), ("error", "rad"), ("tau", "Nm"),
                      ("dac_counts", "counts")):
        data = res.error if sig == "error" else res.signals[sig]
        cols.append(np.asarray(data, dtype=float))
        header += [f"{sig}_{j}_{unit}" for j in names]
    return _write_csv(path, cols, header)


def cmd_simulate(args: argparse.Namespace, actions: list) -> int:
    """``simulate --arm``: the arm's closed loop (``--outer-loop``, default pd; computed
    torque) on a quintic move."""
    arm: Arm = args._arm
    refuse_options(args, actions, SIMULATE_OPTIONS, "an arm's loop is its outer loop + "
                   "computed torque on ArmHardware; see scara_drake.arm_loop")
    if args.csv:  # before any work, as the SCARA's simulate: an existing file needs --force
        _out_file("--csv", args.csv, args.force)
    config = arm_loop_config(args)
    cl = build_closed_loop(config)
    with _option("--duration"):
        res = simulate(cl, args.duration)
    st = res.status
    metrics = res.metrics()
    csv_path = _write_sim_csv(res, args.csv, arm.joint_names) if args.csv else None
    code = EXIT_SAFETY_STOP if (args.strict and not st.completed) else 0
    if st.reason == "diverged":
        code = EXIT_DIVERGED
    m, hw, g = config.motion, cl.hardware, cl.gains
    error = args.model_error or 0.0
    if args.json:
        settings = {"arm": str(arm.chain.path), "outer_loop": cl.outer_loop,
                    "motion": _motion_settings(m),
                    "model_error": error, "wd_hz": g.wd_hz, "zeta": g.zeta,
                    **{k: getattr(g, k) for k in _FILTER_OPTIONS
                       if getattr(g, k) is not None},
                    "sample_rate_hz": hw.servo_rate_hz, "delay_s": hw.delay_s,
                    "quantize": hw.quantize, "dac": hw.dac,
                    "torque_limit": hw.torque_limits(arm),
                    "torque_limit_source": hw.torque_limit_sources(arm)}
        status = {"completed": st.completed, "reason": st.reason, "joint": st.joint,
                  "time_s": st.time, "message": st.message}
        _print_json(_envelope("simulate", settings, status=status, metrics=metrics,
                              n_samples=int(res.t.size),
                              t_end_s=float(res.t[-1]) if res.t.size else 0.0,
                              wall_time_s=res.wall_time_s,
                              csv=None if csv_path is None else str(csv_path)))
        return code
    unit = _q_unit(arm)
    what = (f"move {_deg(_cli_units(arm, m.q_start))} -> "
            f"{_deg(np.round(_cli_units(arm, m.q_end), 6))} {unit} in {m.duration:.4g} s"
            if isinstance(m, ArmMove) else
            f"excitation of {m.duration:.4g} s ({m.periods} x {1 / m.base_hz:g} s period, "
            f"regressor condition number {m.condition_number:.3g})")
    print(f"simulate {cl.outer_loop} on {_label(arm)}: {what}, "
          + ("perfect model" if error == 0 else
             f"{error:g} worst-case model ({args.model_error_at})")
          + f"; {hw.servo_rate_hz:g} Hz, delay {hw.delay_s * 1e3:.4g} ms, wd "
          f"{_wd_text(g.wd_hz)} Hz" + (", quantised" if hw.quantize else "")
          + (", DAC" if hw.dac else ""))
    span = float(res.t[-1]) if res.t.size else 0.0
    state = "completed" if st.completed else f"SAFETY STOP ({st.reason}): {st.message}"
    print(f"status: {state} ({span:.4g} s simulated, {res.t.size} samples, "
          f"{res.wall_time_s:.2f} s wall)")
    rows = [[n, _fmt(mj["max_error_rad"], ".4g"), _fmt(mj["rms_error_rad"], ".4g"),
             _fmt(mj["peak_torque_Nm"], ".4g"), _fmt(mj["dac_saturated"])]
            for n, mj in metrics.items()] if st.reason != "diverged" else []
    if rows:
        e_unit, tau_unit = ("rad", "N m") if unit == "deg" else ("rad; m", "N m; N")
        print(_table(["joint", f"max|e| [{e_unit}]", f"rms e [{e_unit}]",
                      f"peak |tau| [{tau_unit}]", "DAC saturated"], rows))
    if csv_path is not None:
        print(f"wrote {csv_path}")
    return code


# =============================================================================== design
def cmd_tune(args: argparse.Namespace, actions: list) -> int:
    """``tune --arm``: the equal-bandwidth rule, the largest wd whose sensitivity peak on
    the rigid, decoupled, sampled loop is 6 dB (:func:`equal_bandwidth_gains`)."""
    arm: Arm = args._arm
    outer = arm_outer_loop(args)
    refuse_options(args, actions, {"arm", "json", "config", "outer_loop", "sample_rate_hz",
                                   "delay_ms", "limit_db"},
                   "an arm's gains follow the equal-bandwidth 6 dB rule on its rigid model")
    rate = getattr(args, "sample_rate_hz", None) or 1000.0
    delay = (getattr(args, "delay_ms", None) or 0.0) / 1e3
    with _option("--delay-ms"):
        hw = ArmHardware(servo_rate_hz=rate, delay_s=delay)
    limit = getattr(args, "limit_db", 6.0)
    # the rule fails at a low rate as well as at a small limit: blame the ones set off
    # their defaults (1000 Hz, 6 dB)
    blamed = [o for o, off in (("--sample-rate-hz", rate != 1000.0), ("--limit-db",
                                                                      limit != 6.0)) if off]
    with _option(", ".join(blamed) or "--sample-rate-hz, --limit-db"):
        g = equal_bandwidth_gains(arm.num_joints, hw, limit_db=limit) if outer == "pd" \
            else default_gains(outer, arm.num_joints, hw, limit_db=limit)
    peak = sensitivity_peak_db(g.wd_hz[0], zeta=g.zeta[0], period=hw.period, delay_s=delay) \
        if outer == "pd" else structure_sensitivity_peak_db(outer, g.wd_hz[0], zeta=g.zeta[0],
                                                            period=hw.period, delay_s=delay)
    filters = [k for k in ("lowpass_hz", "observer_hz", "corrector_hz")
               if getattr(g, k) is not None]
    table = [{"joint": n, "wd_hz": g.wd_hz[j], "zeta": g.zeta[j], "kp": float(g.kp[j]),
              "kd": float(g.kd[j]), **{k: getattr(g, k)[j] for k in filters},
              "sensitivity_peak_db": peak} for j, n in enumerate(arm.joint_names)]
    if args.json:
        _print_json(_envelope("tune", {"arm": str(arm.chain.path), "outer_loop": outer,
                                       "sample_rate_hz": rate, "delay_s": delay},
                              table=table, rule=f"equal bandwidth, {limit:g} dB sensitivity peak"))
        return 0
    print(f"tune {outer} for {_label(arm)}: equal bandwidth, the largest wd with a {limit:g} "
          f"dB sensitivity peak on the rigid decoupled loop at {rate:g} Hz, delay "
          f"{delay * 1e3:g} ms" + ("" if not filters else ", " + ", ".join(
              f"{k[:-3]} {FILTER_RATIOS[k]:g} wd" for k in filters)))
    print(_table(["joint", "wd [Hz]", "zeta", "kp [1/s^2]", "kd [1/s]",
                  *(f"{k[:-3]} [Hz]" for k in filters), "|S| peak [dB]"],
                 [[r["joint"], _fmt(r["wd_hz"], ".4g"), _fmt(r["zeta"], ".3g"),
                   _fmt(r["kp"], ".5g"), _fmt(r["kd"], ".5g"),
                   *(_fmt(r[k], ".4g") for k in filters),
                   _fmt(r["sensitivity_peak_db"], ".3f")] for r in table]))
    return 0
