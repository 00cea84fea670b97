"""The vertical stage's commands (ch. 7, App. N): ``vertical`` (the stage under the MRAC of
eqs. 7.3-7.8 or the PD of Table N.1) and ``pick-and-move`` (the payload estimated by the
vertical MRAC and fed to the arm's decoupler, App. G.2).

JSON keys (besides the envelope of :mod:`scara_drake.cli`):

- vertical: ``status``, ``metrics`` {max_error_m, final_error_m, rms_error_m,
  max_error_counts, final_mass_estimate_kg, true_mass_kg, completed},
  ``final_estimates`` {mass_kg, fc_N, fv_Ns_per_m} (null for pd), ``n_samples``,
  ``t_end_s``, ``wall_time_s``, ``notes`` (the defaults chosen where the report and a
  user's expectation differ, one line each).
- pick-and-move: ``cases`` {none|mrac|exact: {max_error_rad [3], payload_estimate_kg,
  margin_db, worst_case_margin_db, status}}, ``lift`` {estimates_kg, max_error_m}.
"""

from __future__ import annotations

import argparse

from ..constants import SECTION_7_3_INITIAL_MASS_KG
from ..gains import FINAL_GAINS
from ..simulation import MAX_DURATION_S
from ..vertical import (
    FrictionModel,
    VerticalPdGains,
    build_vertical_loop,
    move_reference,
    simulate_vertical,
    step_reference,
)
from .shared import (
    EXIT_DIVERGED,
    OUTER_LOOPS,
    CliError,
    _common,
    _delay_s,
    _duration,
    _envelope,
    _float,
    _fmt,
    _fraction,
    _frequency,
    _int_in,
    _json_epilog,
    _nonnegative,
    _numbers,
    _option,
    _positive,
    _print_json,
    _rate_options,
    _table,
)


# =============================================================================== vertical
def _add_vertical_parser(sub) -> argparse.ArgumentParser:
    """``vertical``: the stage under MRAC or PD, on a step or a move (ch. 7, App. N)."""
    p = sub.add_parser(
        "vertical", help="the vertical stage under MRAC or PD (ch. 7, App. N)",
        description="Simulate the vertical axis (20.5 kg on the SDF's prismatic joint, "
                    "Coulomb + viscous friction (memoryless as the report's section 7.3, "
                    "--stiction to hold a resting axis), 0.444 um encoder, 1 N DAC "
                    "counts, 1 kHz) under the MRAC of eqs. 7.3-7.8 or the PD of App. N, on a "
                    "second-order step (section 7.3) or a trapezoidal move (Fig. 7.4).",
        epilog=_json_epilog("status, metrics, final_estimates, n_samples, t_end_s, "
                            "wall_time_s, notes. Lengths in m, forces in N"))
    p.add_argument("--controller", choices=("mrac", "pd"), default="mrac",
                   help="MRAC (eqs. 7.3-7.8) or the PD of Table N.1")
    ref = p.add_mutually_exclusive_group()
    ref.add_argument("--step", type=_float, metavar="M", default=None,
                     help="second-order step [m] (default 0.01, section 7.3)")
    ref.add_argument("--move", type=_float, metavar="M", default=None,
                     help="trapezoidal move [m] at --v-max, --a-max instead of a step")
    p.add_argument("--natural-hz", type=_frequency, metavar="HZ", default=1.0,
                   help="step reference's natural frequency [Hz]")
    p.add_argument("--damping", type=_positive, metavar="ZETA", default=1.0,
                   help="step reference's damping")
    p.add_argument("--v-max", type=_positive, metavar="M_S", default=0.09,
                   help="move velocity limit [m/s] (Fig. 7.4: 0.09)")
    p.add_argument("--a-max", type=_positive, metavar="M_S2", default=0.45,
                   help="move acceleration limit [m/s^2] (Fig. 7.4: 0.45)")
    p.add_argument("--lam", type=_positive, metavar="1/S", default=10.0,
                   help="MRAC control parameter lambda")
    p.add_argument("--gamma", type=_numbers, metavar="G[,G,G]", default=[30.0],
                   help="MRAC learning rate: one number (mass only) or mass,fc,fv")
    p.add_argument("--initial-mass", type=_positive, metavar="KG", default=None,
                   help="initial mass estimate (MRAC; default 17 kg on a step, section "
                        "7.3's 6 mm, else 20.5) / gravity compensation mass (PD; 20.5)")
    p.add_argument("--payload", type=_nonnegative, metavar="KG", default=0.0,
                   help="payload [kg] on the end effector, carried by the stage")
    p.add_argument("--fc", type=_nonnegative, metavar="N", default=100.0,
                   help="stage's Coulomb friction (eq. 7.2)")
    p.add_argument("--fv", type=_nonnegative, metavar="N_S_M", default=1200.0,
                   help="stage's viscous friction [N s/m]")
    p.add_argument("--stribeck", type=_numbers, metavar="FS,VS", default=None,
                   help="stage's Stribeck peak force [N] and velocity [m/s]")
    p.add_argument("--model-fc", type=_nonnegative, metavar="N", default=None,
                   help="controller's Coulomb friction model (default: the stage's)")
    p.add_argument("--model-fv", type=_nonnegative, metavar="N_S_M", default=None,
                   help="controller's viscous friction model (default: the stage's)")
    fric = p.add_mutually_exclusive_group()
    fric.add_argument("--stiction", action="store_true",
                      help="the stage holds at rest up to its static force (our Table 7.1 "
                           "and Fig. 7.4 plant; at lam 10 it hunts in stick-slip)")
    fric.add_argument("--no-stiction", action="store_true",
                      help="memoryless friction, sign(0) = 0 (the default: the report's "
                           "section 7.3 model)")
    p.add_argument("--ki-counts", type=_nonnegative, metavar="K", default=0.0,
                   help="PD static integrator gain [counts per count and sample]")
    p.add_argument("--start", type=_nonnegative, metavar="M", default=0.44,
                   help="resting position at t = 0 in the 0..0.88 m stroke")
    p.add_argument("--noise-counts", type=_nonnegative, metavar="COUNTS", default=0.0,
                   help="encoder noise standard deviation [counts]")
    p.add_argument("--seed", type=_int_in(0, None, "an integer >= 0"), metavar="N",
                   default=0, help="seed of the encoder noise")
    hw = p.add_argument_group("hardware")
    _rate_options(hw, flexible=False)
    hw.add_argument("--no-quantize", action="store_true", help="no encoder quantisation")
    hw.add_argument("--no-dac", action="store_true", help="no DAC rounding and saturation")
    hw.add_argument("--error-bound-m", type=_positive, metavar="M", default=0.05,
                    help="safety stop when the tracking error exceeds this [m]")
    p.add_argument("--duration", type=_duration, metavar="S", default=None,
                   help=f"simulated time [s], at most {MAX_DURATION_S:g} (default: the "
                        "reference plus 1 s)")
    _common(p)
    p.set_defaults(func=_cmd_vertical)
    return p


def _vertical_reference(args: argparse.Namespace, rate: float):
    """(the reference, its settings): ``--move`` (switching on the grid of the servo
    ``rate`` [Hz]) or the second-order ``--step``."""
    if args.move is not None:
        with _option("--move", {"distance_m": "--move", "v_max": "--v-max",
                                "a_max": "--a-max"}):
            ref = move_reference(args.move, args.v_max, args.a_max, time_grid=1.0 / rate)
        ref_desc = {"kind": "move", "distance_m": args.move, "v_max_m_s": args.v_max,
                    "a_max_m_s2": args.a_max}
    else:
        step = 0.01 if args.step is None else args.step
        with _option("--step"):
            ref = step_reference(step, args.natural_hz, args.damping)
        ref_desc = {"kind": "step", "step_m": step, "natural_hz": args.natural_hz,
                    "damping": args.damping}
    return ref, ref_desc


def _vertical_defaults(args: argparse.Namespace) -> tuple[float, bool, list[str]]:
    """(initial mass [kg], stiction, one line per default where the report and a user's
    expectation differ): section 7.3's memoryless plant and 17 kg start by default."""
    notes = []
    m0 = args.initial_mass
    if m0 is None:
        m0 = (SECTION_7_3_INITIAL_MASS_KG if args.controller == "mrac" and args.move is None
              else 20.5)
        if m0 != 20.5:
            notes.append(f"initial mass estimate {m0:g} kg: the start that gives section "
                         "7.3's 6 mm (the report omits it); --initial-mass 20.5 starts at "
                         "the truth")
    if not args.stiction:
        notes.append("plant friction memoryless (sign(0) = 0), as the report's section 7.3 "
                     "simulation; --stiction holds a resting axis (our Table 7.1, Fig. 7.4)")
    return m0, bool(args.stiction), notes


def _cmd_vertical(args: argparse.Namespace) -> int:

    rate = args.sample_rate_hz
    delay = _delay_s(args, rate)
    ref, ref_desc = _vertical_reference(args, rate)
    if len(args.gamma) not in (1, 3):
        raise CliError(f"--gamma: expected one value or three (mass,fc,fv), got "
                       f"{len(args.gamma)}")
    stribeck = None
    if args.stribeck is not None:
        if len(args.stribeck) != 2:
            raise CliError("--stribeck: expected FS,VS (peak force [N], velocity [m/s])")
        stribeck = tuple(args.stribeck)
    with _option("--stribeck"):
        plant_f = FrictionModel(args.fc, args.fv, stribeck)
    model_f = FrictionModel(args.fc if args.model_fc is None else args.model_fc,
                            args.fv if args.model_fv is None else args.model_fv)
    gamma = args.gamma[0] if len(args.gamma) == 1 else tuple(args.gamma)
    m0, stiction, notes = _vertical_defaults(args)
    # the library's ValueErrors name the value (start_m, the stroke, ...): one line in main
    loop = build_vertical_loop(
        args.controller, ref, lam=args.lam, gamma=gamma,
        initial_mass_kg=m0, payload_kg=args.payload,
        plant_friction=plant_f, model_friction=model_f, sample_rate_hz=rate,
        quantize=not args.no_quantize, delay_s=delay, dac=not args.no_dac,
        pd_gains=VerticalPdGains(ki_counts=args.ki_counts), start_m=args.start,
        encoder_noise_counts=args.noise_counts, seed=args.seed,
        error_bound_m=args.error_bound_m, stiction=stiction)
    res = simulate_vertical(loop, args.duration)
    met = res.metrics()
    st = res.status
    status = {"completed": st.completed, "reason": st.reason, "joint": st.joint,
              "time_s": st.time, "message": st.message}
    est = None if res.estimates is None or not res.estimates.size else dict(zip(
        ("mass_kg", "fc_N", "fv_Ns_per_m"), res.estimates[-1].tolist(), strict=True))
    settings = {"controller": args.controller, "reference": ref_desc, "lam": args.lam,
                "gamma": gamma, "initial_mass_kg": m0,
                "payload_kg": args.payload,
                "plant_friction": {"fc_N": args.fc, "fv_Ns_per_m": args.fv,
                                   "stribeck": stribeck, "stiction": stiction},
                "model_friction": {"fc_N": model_f.fc, "fv_Ns_per_m": model_f.fv},
                "ki_counts": args.ki_counts, "start_m": args.start,
                "noise_counts": args.noise_counts, "seed": args.seed,
                "sample_rate_hz": rate, "delay_s": delay, "quantize": not args.no_quantize,
                "dac": not args.no_dac, "error_bound_m": args.error_bound_m,
                "duration_s": float(res.t[-1]) if res.t.size else 0.0}
    if args.json:
        _print_json(_envelope("vertical", settings, status=status, metrics=met,
                              final_estimates=est, n_samples=int(res.t.size),
                              t_end_s=float(res.t[-1]) if res.t.size else 0.0,
                              wall_time_s=res.wall_time_s, notes=notes))
        return EXIT_DIVERGED if st.reason == "diverged" else 0
    for line in notes:
        print(f"note: {line}")
    _print_vertical(args, loop, res, met, ref_desc, est)
    return EXIT_DIVERGED if st.reason == "diverged" else 0


def _print_vertical(args: argparse.Namespace, loop, res, met: dict, ref_desc: dict,
                    est: dict | None) -> None:
    """The text output of ``vertical``: the run, its status, the errors and estimates."""
    st = res.status
    what = (f"step {ref_desc['step_m']:g} m" if ref_desc["kind"] == "step"
            else f"move {args.move:g} m at {args.v_max:g} m/s")
    ctrl = (f"MRAC lam {args.lam:g}, gamma {','.join(f'{g:g}' for g in args.gamma)}"
            if args.controller == "mrac" else "PD (Table N.1)")
    print(f"vertical {ctrl}: {what}, moved mass {loop.moved_mass_kg:g} kg"
          + (", stiction" if args.stiction else ""))
    span = float(res.t[-1]) if res.t.size else 0.0
    state = "completed" if st.completed else f"SAFETY STOP ({st.reason}): {st.message}"
    if st.reason == "diverged":
        state = f"DIVERGED (unstable loop): {st.message}"
    print(f"status: {state} ({span:.4g} s simulated, {res.wall_time_s:.2f} s wall)")
    if st.reason == "diverged":
        return                       # the numbers of a runaway are no metrics
    rows = [["max |error| [m]", _fmt(met["max_error_m"])],
            ["max |error| [counts]", _fmt(met["max_error_counts"], ".1f")],
            ["final error [m]", _fmt(met["final_error_m"])]]
    if est is not None:
        rows += [["final mass estimate [kg]", _fmt(est["mass_kg"])],
                 ["final fc estimate [N]", _fmt(est["fc_N"])],
                 ["final fv estimate [N s/m]", _fmt(est["fv_Ns_per_m"])]]
    print(_table(["quantity", "value"], rows))


# =============================================================================== pick-and-move
def _add_pick_and_move_parser(sub) -> argparse.ArgumentParser:
    """``pick-and-move``: lift, estimate the payload, hand it to the decoupler (App. G.2)."""
    p = sub.add_parser(
        "pick-and-move", help="estimate a payload with the vertical MRAC, feed it to the "
                              "decoupler, run an arm motion (ch. 7, App. G.2)",
        description="Lift the payload with the vertical MRAC, turn the mass estimate into "
                    "the decoupler's wrist parameters (eqs. G.1-G.3) at run time, run the "
                    "motion with the decoupler unaware ('none'), informed by the estimate "
                    "('mrac') and by the true payload ('exact').",
        epilog=_json_epilog("cases, lift"))
    p.add_argument("--payload", type=_nonnegative, metavar="KG", default=0.5,
                   help="payload [kg] at the end effector")
    p.add_argument("--motion", type=_int_in(1, 8, "an integer 1-8"), metavar="N", default=7,
                   help="arm motion 1-8 (Fig. 6.6)")
    p.add_argument("--outer-loop", choices=OUTER_LOOPS[:3], default="pd",
                   help="arm structure (pd runs the final Table 6.1 gains)")
    p.add_argument("--lift", type=_positive, metavar="M", default=0.1,
                   help="vertical lift [m] during which the mass is estimated")
    p.add_argument("--lam", type=_positive, metavar="1/S", default=200.0,
                   help="MRAC lambda (section 7.4: 200)")
    p.add_argument("--gamma", type=_positive, metavar="G", default=200.0,
                   help="MRAC mass learning rate (section 7.4: 200)")
    p.add_argument("--model-error", type=_fraction, metavar="FRACTION", default=0.05,
                   help="model error of the worst-case margin (Table G.3: 0.05)")
    _common(p)
    p.set_defaults(func=_cmd_pick_and_move)
    return p


def _cmd_pick_and_move(args: argparse.Namespace) -> int:

    gains = FINAL_GAINS if args.outer_loop == "pd" else None
    with _option("--payload", {"payload_kg": "--payload", "lift_m": "--lift", "lam": "--lam",
                               "gamma": "--gamma", "model_error": "--model-error"}):
        from ..studies import pick_and_move  # here: --help needs none of the studies

        out = pick_and_move(args.payload, args.motion, lift_m=args.lift, lam=args.lam,
                            gamma=args.gamma, outer_loop=args.outer_loop, gains=gains,
                            model_error=args.model_error)
    cases = {k: out[k] for k in ("none", "mrac", "exact")}
    settings = {"payload_kg": args.payload, "motion": args.motion,
                "outer_loop": args.outer_loop, "lift_m": args.lift, "lam": args.lam,
                "gamma": args.gamma, "model_error": args.model_error}
    if args.json:
        _print_json(_envelope("pick-and-move", settings, cases=cases, lift=out["lift"]))
        return 0
    print(out["study"].format())
    return 0
