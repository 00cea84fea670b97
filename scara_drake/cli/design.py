"""Loop design commands: ``loops`` (the sampled-data open loop of section 4.2 with its
margins, sensitivity, bandwidth and plots), ``tune`` (the largest gains meeting the 6 dB
rule, beside Tables I.1-I.3), ``requirements`` (the mission's two requirements, section
1.1) and ``export`` (the discrete controller as a C header and JSON). Each command's parser
is built by the ``_add_<command>_parser`` function beside it.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.loops import (
    CONFIGURATIONS,
    check_requirements,
    decoupled_plant,
    open_loop,
    resonance_grid,
    tune,
)
from ..analysis.margins import plot_bode, plot_nyquist, plot_sensitivity
from ..analysis.sweeps import shutdown_default_executor
from ..constants import APP_G_ERROR, SERVO_RATE_HZ
from ..export import controller_coefficients, write_c_header, write_json
from ..outputs import atomic_path
from . import any_arm, arm_design
from .options import add_outer_loop_option
from .shared import (
    DECOUPLED,
    JOINTS,
    OUTER_LOOPS,
    CliError,
    _common,
    _deg_label,
    _delay_s,
    _envelope,
    _fmt,
    _force_option,
    _fraction,
    _frequency,
    _gain_options,
    _gains,
    _gains_label,
    _gains_settings,
    _grid_size,
    _int_in,
    _json_epilog,
    _option,
    _out_file,
    _out_folder,
    _plant_params,
    _pose_values,
    _positive,
    _print_json,
    _rad,
    _rate_options,
    _Repeat,
    _table,
    _worst_model,
)

DEFAULT_HEADER = "scara_controller.h"
#: ``requirements``' exit code when a requirement of section 1.1 fails (0: all hold; the
#: usage / safety-stop / divergence codes 2, 3, 4 are :mod:`scara_drake.cli.shared`'s)
EXIT_REQUIREMENT_FAILED = 1


# ========================================================== shared by loops, tune, requirements
def _config_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--q", type=_pose_values, action=_Repeat, metavar="A,B,C", default=None,
                   help="configuration [deg], repeatable (default: --configs report)")
    p.add_argument("--configs", choices=("report",), default=None,
                   help="'report': extended, folded, [90,90,-90], [45,45,45] (App. B, G)")
    p.add_argument("--n-freq", type=_grid_size(16), metavar="N", default=800,
                   help="points of the log frequency grid (0.1 Hz to Nyquist)")


def _configurations(args: argparse.Namespace) -> dict[str, np.ndarray]:

    configs: dict[str, np.ndarray] = {}
    if args.configs == "report" or not args.q:
        configs.update({k: np.asarray(v, dtype=float) for k, v in CONFIGURATIONS.items()})
    for q in args.q or []:
        configs[_deg_label(q)] = _rad(q)
    return configs


def _loop_freqs(rate: float, n: int, flexible: bool) -> np.ndarray:
    """``n`` log-spaced points 0.1 Hz .. Nyquist plus 17 across every lightly damped plant
    resonance (:func:`~scara_drake.analysis.loops.resonance_grid`, open_loop's own grid):
    the flexible modes' sensitivity peaks are narrower than the log grid's step, and the
    plain grid read Table I.1's PD elbow peak at 5.44 dB instead of 6.15 dB (tune then
    gave the elbow 1.32 Hz, not 1.18). The modes' frequencies do not depend on the
    configuration, so one grid serves them all."""
    plant = decoupled_plant(CONFIGURATIONS["extended"], flexible=flexible)
    return resonance_grid(plant, 0.5 * rate * 0.999, n)


def _slug(name: str) -> str:
    s = re.sub(r"[^A-Za-z0-9.+-]+", "_", name).strip("_")
    return s or "config"


def _loop_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    rate = args.sample_rate_hz
    return dict(flexible=not args.no_flexible, sample_rate_hz=rate,
                delay_s=_delay_s(args, rate),
                freqs_hz=_loop_freqs(rate, args.n_freq, not args.no_flexible))


# =============================================================================== loops
def _add_loops_parser(sub) -> argparse.ArgumentParser:
    """``loops``: the sampled-data open loop per joint (section 4.2)."""
    p = sub.add_parser(
        "loops", help="sampled-data loop shaping: crossover, margins, sensitivity, bandwidth",
        description="Exact sampled-data open loop per joint (section 4.2) at configurations.",
        epilog=_json_epilog("configurations, plots"))
    add_outer_loop_option(p, OUTER_LOOPS, "observer_corrector")
    _config_options(p)
    p.add_argument("--model-error", type=_fraction, metavar="FRACTION", default=0.0,
                   help="worst-case decoupler model error at each configuration")
    _gain_options(p)
    _rate_options(p)
    p.add_argument("--plot", metavar="DIR", default=None,
                   help="write Bode, sensitivity and Nyquist PNGs per configuration into DIR")
    _force_option(p)
    _common(p)
    any_arm.add_arm_option(p)
    p.set_defaults(func=_cmd_loops)
    return p


def _cmd_loops(args: argparse.Namespace) -> int:
    if getattr(args, "_arm", None) is not None:
        return arm_design.cmd_loops(args, args._sub_actions)
    structure = args.outer_loop
    gains = _gains(structure, args)
    kw = _loop_kwargs(args)
    configs = _configurations(args)
    if args.plot:
        _out_folder("--plot", args.plot, args.force, _plot_names(configs))
    plant, nominal = _plant_params(0.0)
    if args.model_error > 0 and structure == "decentralized":
        raise CliError("--model-error: the decentralized structure has no decoupler")
    results = []
    analyses = {}
    for name, q in configs.items():
        model = None if args.model_error == 0 else _worst_model(q, args.model_error, nominal)
        with _option("--q"):
            la = open_loop(q, outer_loop=structure, gains=gains, plant_params=plant,
                           model_params=model, **kw)
        analyses[name] = la
        results.append({"name": name, "q_rad": q, "closed_loop_stable": la.closed_loop_stable,
                        "joints": [jl.as_dict() for jl in la.joints]})
    plots: list[str] = []
    if args.plot:
        plots = _loop_plots(analyses, Path(args.plot), structure)
    settings = {"structure": structure, "gains": _gains_settings(gains),
                "model_error": args.model_error, "flexible": kw["flexible"],
                "sample_rate_hz": kw["sample_rate_hz"], "delay_s": kw["delay_s"],
                "n_freq": args.n_freq}
    if args.json:
        _print_json(_envelope("loops", settings, configurations=results, plots=plots))
        return 0
    print(f"loops {structure} ({_gains_label(args)}), {kw['sample_rate_hz']:g} Hz, delay "
          f"{kw['delay_s'] * 1e3:.4g} ms" + ("" if args.no_flexible else ", flexible modes")
          + (f", {args.model_error:g} worst-case model" if args.model_error else ""))
    for r in results:
        q_deg = np.degrees(r["q_rad"])
        print(f"\n{r['name']} (q = {_deg_label(np.round(q_deg, 3))} deg): closed loop "
              f"{'stable' if r['closed_loop_stable'] else 'UNSTABLE'}")
        rows = [[j["joint"], _fmt(j["crossover_hz"], ".3g"), _fmt(j["phase_margin_deg"], ".1f"),
                 _fmt(j["gain_margin_db"], ".1f"), _fmt(j["sensitivity_peak_db"], ".2f"),
                 _fmt(j["bandwidth_hz"], ".3g")] for j in r["joints"]]
        print(_table(["joint", "crossover [Hz]", "PM [deg]", "GM [dB]", "Ms [dB]",
                      "bandwidth [Hz]"], rows))
    for p in plots:
        print(f"wrote {p}")
    return 0


def _plot_names(configs: dict) -> list[str]:
    """The files ``loops --plot`` writes for these configurations."""
    return [f"{kind}_{_slug(name)}.png" for name in configs
            for kind in ("bode", "sensitivity", "nyquist")]


def _loop_plots(analyses: dict, out: Path, structure: str) -> list[str]:


    from matplotlib.figure import Figure
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise CliError(f"--plot: cannot create {out}: {err.strerror or err}") from None
    written: list[str] = []
    for name, la in analyses.items():
        slug = _slug(name)
        f = la.freqs_hz
        fig = Figure(figsize=(7, 6))
        ax_m, ax_p = fig.subplots(2, 1, sharex=True)
        for j, jn in enumerate(JOINTS):
            plot_bode(ax_m, ax_p, f, la.L, label=jn, output=j, input=j)
        ax_m.set_title(f"open loop L, {structure}, {name}")
        ax_m.legend()
        written.append(_save(fig, out / f"bode_{slug}.png"))
        fig = Figure(figsize=(7, 4))
        ax = fig.subplots()
        for j, jn in enumerate(JOINTS):
            plot_sensitivity(ax, f, la.L[:, j, j], label=jn, complementary=False,
                             limit_db=6.0 if j == 2 else None)
        ax.set_title(f"sensitivity, {structure}, {name}")
        ax.legend()
        written.append(_save(fig, out / f"sensitivity_{slug}.png"))
        fig = Figure(figsize=(6, 6))
        ax = fig.subplots()
        for j, jn in enumerate(JOINTS):
            plot_nyquist(ax, la.L[:, j, j], label=jn, ms_circle_db=6.0 if j == 2 else None)
        ax.set_xlim(-3, 1)
        ax.set_ylim(-2, 2)
        ax.set_title(f"Nyquist, {structure}, {name}")
        ax.legend()
        written.append(_save(fig, out / f"nyquist_{slug}.png"))
    return written


def _save(fig, path: Path) -> str:
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=100, format="png")
    except OSError as err:
        raise CliError(f"--plot: cannot write {path}: {err.strerror or err}") from None
    return str(path)


# =============================================================================== tune
def _add_tune_parser(sub) -> argparse.ArgumentParser:
    """``tune``: the largest gains meeting the sensitivity limit (Tables I.1-I.3)."""
    p = sub.add_parser(
        "tune", help="largest gains meeting the 6 dB sensitivity rule (Tables I.1-I.3)",
        description="Bisect per joint on the scale of the structure's frequencies until the "
                    "worst sensitivity peak over the configurations reaches the limit.",
        epilog=_json_epilog("table, gains, note"))
    add_outer_loop_option(p, DECOUPLED, "pd")
    _config_options(p)
    p.add_argument("--model-error", type=_fraction, metavar="FRACTION", default=APP_G_ERROR,
                   help="worst-case decoupler model error at each configuration (default "
                        f"{APP_G_ERROR:g}, as Tables I.1-I.3; 0 for a perfect model)")
    p.add_argument("--limit-db", type=_positive, metavar="DB", default=6.0,
                   help="sensitivity peak limit [dB]")
    p.add_argument("--iterations", type=_int_in(1, 60, "an integer 1-60"), metavar="N", default=14,
                   help="bisection steps per joint (14, as the report's Tables I.1-I.3)")
    _gain_options(p)
    _rate_options(p)
    _common(p)
    any_arm.add_arm_option(p)
    p.set_defaults(func=_cmd_tune)
    return p


def _tune_note(args: argparse.Namespace) -> str:
    """One line: the decoupler model tuned against, beside the report's choice."""
    if args.model_error == APP_G_ERROR:
        return ("tuned with each configuration's 7 % worst-case decoupler model, as Tables "
                "I.1-I.3 (--model-error 0 for a perfect model)")
    return (f"tuned with a {args.model_error:g} model error; Tables I.1-I.3 use the 7 % "
            "worst case (--model-error 0.07)")


def _cmd_tune(args: argparse.Namespace) -> int:
    if getattr(args, "_arm", None) is not None:
        return any_arm.cmd_tune(args, args._sub_actions)
    structure = args.outer_loop
    base = _gains(structure, args)
    kw = _loop_kwargs(args)
    configs = _configurations(args)
    plant, nominal = _plant_params(0.0)
    model = None if args.model_error == 0 else {
        name: _worst_model(q, args.model_error, nominal) for name, q in configs.items()}
    res = tune(structure, base_gains=base, configurations=configs, plant_params=plant,
               model_params=model, limit_db=args.limit_db, iterations=args.iterations, **kw)
    table = res.table()
    for j, row in enumerate(table):
        row["bandwidth_hz"] = res.bandwidth_hz[j]
    settings = {"structure": structure, "base_gains": _gains_settings(base),
                "configurations": {k: v for k, v in configs.items()},
                "model_error": args.model_error, "limit_db": args.limit_db,
                "iterations": args.iterations, "flexible": kw["flexible"],
                "sample_rate_hz": kw["sample_rate_hz"], "delay_s": kw["delay_s"]}
    if args.json:
        _print_json(_envelope("tune", settings, table=table, gains=_gains_settings(res.gains),
                              note=_tune_note(args)))
        return 0
    print(f"note: {_tune_note(args)}")
    print(f"tune {structure}: largest gains with sensitivity peak <= {args.limit_db:g} dB over "
          f"{', '.join(configs)}" + (f" ({args.model_error:g} worst-case models)"
                                     if args.model_error else ""))
    rows = [[r["joint"], _fmt(r["wd_hz"], ".3g"), _fmt(r["report_wd_hz"], ".3g"),
             _fmt(r["crossover_hz"], ".3g"), _fmt(r["report_crossover_hz"], ".3g"),
             _fmt(r["bandwidth_hz"], ".3g"), _fmt(r["sensitivity_peak_db"], ".2f"),
             r["worst_configuration"]] for r in table]
    print(_table(["joint", "wd [Hz]", "Table I wd", "crossover [Hz]", "Table I crossover",
                  "bandwidth [Hz]", "Ms [dB]", "worst configuration"], rows))
    g = res.gains
    for field in ("lowpass_hz", "observer_hz", "corrector_hz"):
        if getattr(g, field) is not None:
            print(f"{field}: " + ", ".join(f"{v:.3g}" for v in getattr(g, field)))
    return 0


# =============================================================================== requirements
def _add_requirements_parser(sub) -> argparse.ArgumentParser:
    """``requirements``: the mission's two requirements (section 1.1)."""
    p = sub.add_parser(
        "requirements", help="check decoupling and > 10 Hz bandwidth in every configuration",
        description="The mission's requirements (section 1.1): (1) decoupled axes under the "
                    "worst-case model error; (2) every joint's bandwidth above the limit.",
        epilog=_json_epilog("passed, decoupled, worst_decoupling_margin_db, "
                            "worst_decoupling_configuration, bandwidth_ok, min_bandwidth_hz, "
                            "worst_bandwidth_configuration, stable_everywhere, "
                            "unstable_configurations, summary, details"))
    add_outer_loop_option(p, OUTER_LOOPS, "observer_corrector")
    _config_options(p)
    p.add_argument("--error", type=_fraction, metavar="FRACTION", default=APP_G_ERROR,
                   help="model error fraction")
    p.add_argument("--min-bandwidth-hz", type=_frequency, metavar="HZ", default=10.0,
                   help="required closed-loop bandwidth [Hz]")
    p.add_argument("--freq-hz", type=_frequency, metavar="HZ", default=10.0,
                   help="frequency of the decoupling margin [Hz]")
    _gain_options(p)
    _rate_options(p)
    _common(p)
    any_arm.add_arm_option(p)
    p.set_defaults(func=_cmd_requirements)
    return p


def _cmd_requirements(args: argparse.Namespace) -> int:
    if getattr(args, "_arm", None) is not None:
        return arm_design.cmd_requirements(args, args._sub_actions, EXIT_REQUIREMENT_FAILED)
    structure = args.outer_loop
    gains = _gains(structure, args)
    kw = _loop_kwargs(args)
    configs = _configurations(args)
    plant, _ = _plant_params(0.0)
    try:
        rep = check_requirements(structure, gains, error=args.error, configurations=configs,
                                 plant_params=plant, min_bandwidth_hz=args.min_bandwidth_hz,
                                 freq_hz=args.freq_hz, **kw)
    finally:

        shutdown_default_executor()
    settings = {"structure": structure, "gains": _gains_settings(gains), "error": args.error,
                "configurations": configs, "min_bandwidth_hz": args.min_bandwidth_hz,
                "freq_hz": args.freq_hz, "flexible": kw["flexible"],
                "sample_rate_hz": kw["sample_rate_hz"], "delay_s": kw["delay_s"]}
    if args.json:
        _print_json(_envelope(
            "requirements", settings, passed=rep.passed, decoupled=rep.decoupled,
            worst_decoupling_margin_db=rep.worst_decoupling_margin_db,
            worst_decoupling_configuration=rep.worst_decoupling_configuration,
            bandwidth_ok=rep.bandwidth_ok, min_bandwidth_hz=rep.min_bandwidth_hz,
            worst_bandwidth_configuration=rep.worst_bandwidth_configuration,
            stable_everywhere=rep.stable_everywhere,
            unstable_configurations={c: list(j) for c, j in
                                     rep.unstable_configurations.items()},
            summary=rep.summary(), details=rep.details))
        return 0 if rep.passed else EXIT_REQUIREMENT_FAILED
    print(f"requirements {structure} ({_gains_label(args)}), {args.error:g} model error, "
          f"bandwidth > {args.min_bandwidth_hz:g} Hz: {'PASSED' if rep.passed else 'FAILED'}")
    print(rep.summary())
    return 0 if rep.passed else EXIT_REQUIREMENT_FAILED


# =============================================================================== export
def _add_export_parser(sub) -> argparse.ArgumentParser:
    """``export``: the discrete controller as a C header and JSON."""
    p = sub.add_parser(
        "export", help="write the discrete controller as a C header and JSON",
        description="Coefficients of the discrete controller (eqs. 4.8, 4.12, 5.1-5.7): PD, "
                    "static integrator, Tustin lowpasses, corrector, observer matrices, "
                    "Ktau2dac, sample period.",
        epilog=_json_epilog("header, json_file, coefficients"))
    add_outer_loop_option(p, OUTER_LOOPS, "observer_corrector")
    p.add_argument("--sample-rate-hz", type=_positive, metavar="HZ", default=SERVO_RATE_HZ,
                   help="servo rate [Hz] (1000 or 4000; any rate above twice the "
                        "controller's fastest frequency and below ~4e5 times its slowest)")
    _gain_options(p)
    p.add_argument("--header", metavar="FILE", default=None,
                   help=f"C header to write (default: {DEFAULT_HEADER} when neither --json "
                        "nor --json-file is given)")
    p.add_argument("--json-file", metavar="FILE", default=None,
                   help="write the coefficients as JSON")
    _force_option(p)
    _common(p)
    p.set_defaults(func=_cmd_export)
    return p


def _warn_if_failing(structure: str, gains) -> None:
    """A warning on stderr (the export still succeeds) when the exported gains fail the
    mission requirements of section 1.1 (issue 20 item 7)."""
    rep = check_requirements(structure, gains)
    if not rep.passed:
        print(f"warning: the exported {structure} gains FAIL the requirements: "
              f"{rep.summary()}", file=sys.stderr)


def _cmd_export(args: argparse.Namespace) -> int:

    gains = _gains(args.outer_loop, args)
    header = args.header
    if header is None and args.json_file is None and not args.json:
        header = DEFAULT_HEADER          # plain `export`: the header is what was asked
    # every output path first: a refused one leaves nothing written
    targets = [(opt, _out_file(opt, path, args.force), writer)
               for opt, path, writer in (("--header", header, write_c_header),
                                         ("--json-file", args.json_file, write_json))
               if path is not None]
    with _option("--sample-rate-hz"):
        coeffs = controller_coefficients(args.outer_loop, gains,
                                         sample_rate_hz=args.sample_rate_hz)
    written = {}
    for opt, path, writer in targets:
        try:
            written[opt] = str(writer(coeffs, path))
        except OSError as err:
            raise CliError(f"{opt}: cannot write {path}: {err.strerror or err}") from None
    settings = {"structure": args.outer_loop, "sample_rate_hz": args.sample_rate_hz,
                "gains": _gains_settings(gains)}
    _warn_if_failing(args.outer_loop, gains)
    if args.json:
        _print_json(_envelope("export", settings, header=written.get("--header"),
                              json_file=written.get("--json-file"), coefficients=coeffs))
        return 0
    parts = [k for k in ("velocity_lowpass", "feedback_lowpass", "observer", "corrector")
             if coeffs[k] is not None]
    if coeffs["integrator"]["enabled"]:
        parts.insert(0, "static_integrator")
    print(f"export {args.outer_loop} at {args.sample_rate_hz:g} Hz (T = "
          f"{coeffs['period_s']:g} s): PD"
          + "".join(f", {p.replace('_', ' ')}" for p in parts) + ", Ktau2dac")
    for opt, path in written.items():
        print(f"wrote {path} ({'C header' if opt == '--header' else 'JSON'})")
    return 0
