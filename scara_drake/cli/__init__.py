"""Command-line interface: ``scara-drake <command> [options]``.

Commands: ``simulate`` (closed-loop run, metrics, CSV), ``frf`` (coupled / decoupled
frequency responses), ``sweep`` (App. G worst-case decoupling), ``loops`` (sampled-data loop
shaping, Bode/sensitivity/Nyquist plots), ``tune`` (largest gains meeting the 6 dB rule,
beside Tables I.1-I.3), ``requirements`` (the mission's two requirements), ``export`` (the
discrete controller as a C header and JSON) and ``report`` (the report's tables).

Conventions
-----------
* Joint angles on the command line are in DEGREES, ``a,b,c`` = shoulder, elbow, wrist
  (``--q -90,0,0`` works without ``=``); everything printed or written is SI (rad, s, Hz,
  N m), except dB, degrees of phase and counts, which say so in their names.
* ``--json`` prints ONE JSON object on stdout instead of the text tables. Every object has
  ``command`` (the subcommand), ``schema_version`` (1; incremented on incompatible changes),
  ``version`` (the package's) and ``settings`` (the resolved inputs, SI); NaN and infinities
  are ``null``. Keys per command (stable for schema_version 1):

  - simulate: ``status`` {completed, reason, joint, time_s, message}, ``metrics``
    {joint: {max_error_rad, max_error_counts, rms_error_rad, settling_time_s,
    peak_torque_Nm, dac_saturated}}, ``n_samples``, ``t_end_s``, ``wall_time_s``, ``csv``.
  - frf: ``layout`` ("[frequency][output][input]"), ``input_unit``, ``output_unit``,
    ``joints``, ``freqs_hz``, ``magnitude_db``, ``phase_deg``, ``highlights`` [{freq_hz,
    magnitude_db, phase_deg}], ``csv``.
  - sweep: ``margin_db``, ``per_input_margin_db``, ``signs``, ``sign_fields``,
    ``gains_freq_hz``, ``gains_db``, ``velocity_gains_db``, ``report_gains``, ``interior``
    {checked, margin_db, signs, worse, evaluations}.
  - loops: ``configurations`` [{name, q_rad, closed_loop_stable, joints [{joint,
    crossover_hz, phase_margin_deg, gain_margin_db, sensitivity_peak_db, bandwidth_hz,
    stable, ...LoopMargins fields}]}], ``plots``.
  - tune: ``table`` [{joint, wd_hz, report_wd_hz, crossover_hz, report_crossover_hz,
    worst_configuration, sensitivity_peak_db, bandwidth_hz}], ``gains``.
  - requirements: ``passed``, ``decoupled``, ``worst_decoupling_margin_db``,
    ``worst_decoupling_configuration``, ``bandwidth_ok``, ``min_bandwidth_hz``,
    ``worst_bandwidth_configuration``, ``stable_everywhere``, ``summary``, ``details``.
  - export: ``header``, ``json_file``, ``coefficients`` (the dict of
    :func:`scara_drake.export.controller_coefficients`).

* ``--config FILE`` (TOML, or YAML with PyYAML) supplies options per subcommand, e.g. a
  ``[simulate]`` table; flags on the command line override it (:mod:`scara_drake.config`).
* Exit codes: 0 success, 2 bad input (ONE line on stderr, ``scara-drake <command>: error:
  <message>``, never a traceback), 3 a safety stop with ``simulate --strict``, 4 a
  simulation that diverged (always: its numbers are no result).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import re
import sys
from collections.abc import Iterator, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from .. import __version__
from ..analysis.decoupling import coupled_frf, decoupled_frf, worst_case_decoupling
from ..analysis.loops import CONFIGURATIONS, check_requirements, open_loop, tune
from ..analysis.margins import plot_bode, plot_nyquist, plot_sensitivity
from ..analysis.sweeps import shutdown_default_executor
from ..config import ConfigError, config_defaults, load_config
from ..constants import COMPUTATION_DELAY_S
from ..diagrams import build_closed_loop
from ..export import controller_coefficients, gains_as_dict, write_c_header, write_json
from ..gains import DECENTRALIZED_GAINS, FINAL_GAINS, REPORT_GAINS
from ..identification import (
    BPS_NAMES,
    TABLE_2_2_SOLIDEDGE,
    TABLE_2_2_SPECTRA_FIT,
    estimate_base_parameters,
    fit_spectra,
    load_run_csv,
    load_spectra_csv,
)
from ..identification.io import RUN_CSV_COLUMNS, SPECTRA_CSV_COLUMNS
from ..kinematics import UnreachableError
from ..lti.model import freqs_log
from ..outputs import OutputError, atomic_path, check_output_file, check_output_folder
from ..parameters import INERTIAL_FIELDS, ScaraParameters
from ..report import REPORT_WRITES, run_report
from ..simulation import MAX_DURATION_S, simulate
from ..studies import pick_and_move, worst_case_model
from ..trajectory import Q_LIMIT_RAD, SERVO_PERIOD, PointToPoint, motion
from ..vertical import (
    FrictionModel,
    VerticalPdGains,
    build_vertical_loop,
    move_reference,
    simulate_vertical,
    step_reference,
)

SCHEMA_VERSION = 1
COMMANDS = ("simulate", "frf", "sweep", "loops", "tune", "requirements", "export", "report",
            "identify")
OUTER_LOOPS = ("pd", "pd_lowpass", "observer_corrector", "decentralized")
DECOUPLED = ("pd", "pd_lowpass", "observer_corrector")
JOINTS = ("shoulder", "elbow", "wrist")
EXIT_USAGE = 2
EXIT_SAFETY_STOP = 3
EXIT_DIVERGED = 4
DEFAULT_HEADER = "scara_controller.h"


class CliError(Exception):
    """A user error: printed as one line, exit code 2."""


def _version() -> str:

    return __version__


# =============================================================================== parsing
class _Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Shows defaults, except empty ones (None, False) and those the help already names."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        d = action.default
        if d is None or d is False or d is argparse.SUPPRESS or "default" in text \
                or not action.option_strings:
            return text
        if isinstance(d, list | tuple):
            return f"{text} (default: {','.join(f'{v:g}' for v in d)})"
        return f"{text} (default: {d})"


class _Parser(argparse.ArgumentParser):
    """One error line ``<prog>: error: <message>`` and exit code 2; negative numbers and
    negative triples (``-90,0,0``) are values, not options."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", _Formatter)
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-\.?\d")

    def error(self, message: str) -> None:  # type: ignore[override]
        msg = " ".join(str(message).split())
        sys.stderr.write(f"{self.prog}: error: {msg}\n")
        raise SystemExit(EXIT_USAGE)


class _Repeat(argparse._AppendAction):
    """A repeatable option whose command-line values REPLACE a configured list."""

    def __call__(self, parser, namespace, values, option_string=None):
        marker = f"_seen_{self.dest}"
        if not getattr(namespace, marker, False):
            setattr(namespace, self.dest, [])
            setattr(namespace, marker, True)
        super().__call__(parser, namespace, values, option_string)


# ---------------------------------------------------------------------- value types
def _float(text: str) -> float:
    try:
        value = float(str(text).strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def _positive(text: str) -> float:
    value = _float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return value


def _nonnegative(text: str) -> float:
    value = _float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be non-negative, got {text!r}")
    return value


def _duration(text: str) -> float:
    value = _positive(text)
    if value > MAX_DURATION_S:
        raise argparse.ArgumentTypeError(f"at most {MAX_DURATION_S:g} s simulated per run, got "
                                         f"{text!r}")
    return value


def _fraction(text: str) -> float:
    value = _float(text)
    if not 0 <= value < 1:
        raise argparse.ArgumentTypeError(f"must be a fraction in [0, 1) (0.07 = 7 %), got "
                                         f"{text!r}")
    return value


def _int_in(lo: int, hi: int | None, what: str):
    def parse(text: str) -> int:
        try:
            value = int(str(text).strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < lo or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
        return value

    parse.__name__ = "int"
    return parse


def _numbers(text: str) -> list[float]:
    parts = [p.strip() for p in str(text).split(",")]
    if not parts or any(p == "" for p in parts):
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got "
                                         f"{text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return values


def _triple(text: str) -> tuple[float, float, float]:
    """``a,b,c``: three finite numbers (joint angles in degrees)."""
    values = _numbers(text)
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"expected 3 comma-separated values a,b,c "
                                         f"(shoulder, elbow, wrist), got {text!r}")
    return (values[0], values[1], values[2])


def _pose(text: str) -> tuple[float, float, float]:
    """A configuration ``a,b,c`` [deg] within the +/-320 deg stoppers (section 2.1)."""
    q = _triple(text)
    limit = math.degrees(Q_LIMIT_RAD)
    for name, v in zip(JOINTS, q, strict=True):
        if abs(v) > limit + 1e-9:
            raise argparse.ArgumentTypeError(
                f"{name} {v:g} deg is beyond the +/-{limit:.0f} deg joint range (the "
                f"stoppers, section 2.1), got {text!r}")
    return q


def _positive_triple(text: str) -> tuple[float, float, float] | float:
    """One positive value for every joint or three ``a,b,c``."""
    values = _numbers(text)
    if len(values) not in (1, 3):
        raise argparse.ArgumentTypeError(f"expected one value or 3 comma-separated values "
                                         f"a,b,c, got {text!r}")
    if any(v <= 0 for v in values):
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return values[0] if len(values) == 1 else (values[0], values[1], values[2])


def _positive_list(text: str) -> list[float]:
    values = _numbers(text)
    if any(v <= 0 for v in values):
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return values


# ---------------------------------------------------------------------- option groups
def _force_option(p: argparse.ArgumentParser, text: str | None = None) -> None:
    p.add_argument("--force", action="store_true",
                   help=text or "replace existing output files (refused otherwise)")


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true",
                   help="print one JSON object (keys below) instead of tables")
    p.add_argument("--config", metavar="FILE", default=None,
                   help="TOML/YAML file with a table for this command; flags override it")


def _gain_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("gains (default: Tables I.1-I.3 for the structure, J.1 for "
                             "decentralized)")
    g.add_argument("--gains", choices=("report", "final"), default="report",
                   help="base gains: 'report' (Tables I.1-I.3 / J.1) or 'final' (Table 6.1, "
                        "pd only: tuned PD, static integrator, 120 Hz feedback lowpass)")
    g.add_argument("--wd-hz", type=_positive_triple, metavar="A,B,C", default=None,
                   help="PD pole-placement frequencies [Hz] (kp = wd^2, kd = 2 zeta wd)")
    g.add_argument("--observer-hz", type=_positive_triple, metavar="A,B,C", default=None,
                   help="observer frequencies [Hz] (observer_corrector)")
    g.add_argument("--corrector-hz", type=_positive_triple, metavar="A,B,C", default=None,
                   help="corrector lowpass frequencies [Hz] (observer_corrector)")
    g.add_argument("--lowpass-hz", type=_positive_triple, metavar="A,B,C", default=None,
                   help="lowpass frequencies [Hz] (pd_lowpass, final gains, decentralized)")


def _rate_options(p: argparse.ArgumentParser, *, flexible: bool = True) -> None:
    p.add_argument("--sample-rate-hz", type=_positive, metavar="HZ", default=1000.0,
                   help="servo rate [Hz] (1000; the firmware also ran at 4000)")
    p.add_argument("--delay-ms", type=_nonnegative, metavar="MS", default=None,
                   help="computation delay Tc after each sample [ms], below one period "
                        "(default 5/24 ms, App. M)")
    if flexible:
        p.add_argument("--no-flexible", action="store_true",
                       help="leave out the flexible modes of section 2.4")


def _config_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--q", type=_pose, action=_Repeat, metavar="A,B,C", default=None,
                   help="configuration [deg], repeatable (default: --configs report)")
    p.add_argument("--configs", choices=("report",), default=None,
                   help="'report': extended, folded, [90,90,-90], [45,45,45] (App. B, G)")
    p.add_argument("--n-freq", type=_int_in(16, None, "an integer >= 16"), metavar="N", default=800,
                   help="points of the log frequency grid (0.1 Hz to Nyquist)")


def _json_epilog(keys: str) -> str:
    return (f"JSON (--json, schema_version {SCHEMA_VERSION}): command, schema_version, "
            f"version, settings, {keys}. Joint angles on the command line are in degrees; "
            "output is SI.")


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser with every subcommand and its options."""
    parser = _Parser(
        prog="scara-drake",
        description="Model, simulate and analyse the direct-drive SCARA of the report "
                    "'MIMO Controller Design for a SCARA Robot'.",
        epilog="Run 'scara-drake <command> --help' for a command's options.",
    )
    parser.add_argument("--version", action="version", version=f"scara-drake {_version()}")
    parser.add_argument("--config", dest="global_config", metavar="FILE", default=None,
                        help="configuration file for the command (as <command> --config)")
    sub = parser.add_subparsers(dest="command", metavar="<command>", parser_class=_Parser)
    sub.required = True
    subs: dict[str, argparse.ArgumentParser] = {}

    # ------------------------------------------------------------------ simulate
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
    subs["simulate"] = p

    # ------------------------------------------------------------------ frf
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
    subs["frf"] = p

    # ------------------------------------------------------------------ sweep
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
    p.add_argument("--input-joint", choices=JOINTS + ("all",), default="all",
                   help="the actuated joint considered (Table G.1: shoulder)")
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
    subs["sweep"] = p

    # ------------------------------------------------------------------ loops
    p = sub.add_parser(
        "loops", help="sampled-data loop shaping: crossover, margins, sensitivity, bandwidth",
        description="Exact sampled-data open loop per joint (section 4.2) at configurations.",
        epilog=_json_epilog("configurations, plots"))
    p.add_argument("--structure", choices=OUTER_LOOPS, default="observer_corrector",
                   help="control structure")
    _config_options(p)
    p.add_argument("--model-error", type=_fraction, metavar="FRACTION", default=0.0,
                   help="worst-case decoupler model error at each configuration")
    _gain_options(p)
    _rate_options(p)
    p.add_argument("--plot", metavar="DIR", default=None,
                   help="write Bode, sensitivity and Nyquist PNGs per configuration into DIR")
    _force_option(p)
    _common(p)
    p.set_defaults(func=_cmd_loops)
    subs["loops"] = p

    # ------------------------------------------------------------------ tune
    p = sub.add_parser(
        "tune", help="largest gains meeting the 6 dB sensitivity rule (Tables I.1-I.3)",
        description="Bisect per joint on the scale of the structure's frequencies until the "
                    "worst sensitivity peak over the configurations reaches the limit.",
        epilog=_json_epilog("table, gains"))
    p.add_argument("--structure", choices=DECOUPLED, default="pd",
                   help="control structure (decoupled ones)")
    _config_options(p)
    p.add_argument("--model-error", type=_fraction, metavar="FRACTION", default=0.0,
                   help="worst-case decoupler model error at each configuration")
    p.add_argument("--limit-db", type=_positive, metavar="DB", default=6.0,
                   help="sensitivity peak limit [dB]")
    p.add_argument("--iterations", type=_int_in(1, 60, "an integer 1-60"), metavar="N", default=18,
                   help="bisection steps per joint")
    _gain_options(p)
    _rate_options(p)
    _common(p)
    p.set_defaults(func=_cmd_tune)
    subs["tune"] = p

    # ------------------------------------------------------------------ requirements
    p = sub.add_parser(
        "requirements", help="check decoupling and > 10 Hz bandwidth in every configuration",
        description="The mission's requirements (section 1.1): (1) decoupled axes under the "
                    "worst-case model error; (2) every joint's bandwidth above the limit.",
        epilog=_json_epilog("passed, decoupled, worst_decoupling_margin_db, "
                            "worst_decoupling_configuration, bandwidth_ok, min_bandwidth_hz, "
                            "worst_bandwidth_configuration, stable_everywhere, summary, "
                            "details"))
    p.add_argument("--structure", choices=OUTER_LOOPS, default="observer_corrector",
                   help="control structure")
    _config_options(p)
    p.add_argument("--error", type=_fraction, metavar="FRACTION", default=0.07,
                   help="model error fraction")
    p.add_argument("--min-bandwidth-hz", type=_positive, metavar="HZ", default=10.0,
                   help="required closed-loop bandwidth [Hz]")
    p.add_argument("--freq-hz", type=_positive, metavar="HZ", default=10.0,
                   help="frequency of the decoupling margin [Hz]")
    _gain_options(p)
    _rate_options(p)
    _common(p)
    p.set_defaults(func=_cmd_requirements)
    subs["requirements"] = p

    # ------------------------------------------------------------------ export
    p = sub.add_parser(
        "export", help="write the discrete controller as a C header and JSON",
        description="Coefficients of the discrete controller (eqs. 4.8, 4.12, 5.1-5.7): PD, "
                    "static integrator, Tustin lowpasses, corrector, observer matrices, "
                    "Ktau2dac, sample period.",
        epilog=_json_epilog("header, json_file, coefficients"))
    p.add_argument("--structure", choices=OUTER_LOOPS, default="observer_corrector",
                   help="control structure")
    p.add_argument("--sample-rate-hz", type=_positive, metavar="HZ", default=1000.0,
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
    subs["export"] = p

    # ------------------------------------------------------------------ report
    p = sub.add_parser("report", help="reproduce the report's tables and figures",
                       description="Reproduce the report into an output folder.")
    p.add_argument("--out", default="scara_drake_report",
                   help="output folder: new, empty, or without report files (report.md, "
                        "report.html, replay_*.html, *.csv, *.png) unless --force")
    p.add_argument("--quick", action="store_true", help="coarser grids, fewer motions")
    _force_option(p, "replace the report files already in --out (other files stay)")
    p.add_argument("--config", metavar="FILE", default=None,
                   help="TOML/YAML file with a [report] table; flags override it")
    p.set_defaults(func=_cmd_report)
    subs["report"] = p

    subs["identify"] = _add_identify_parser(sub)
    _add_vertical_commands(sub, subs)
    parser._scara_subparsers = subs  # type: ignore[attr-defined]
    return parser


# =============================================================================== helpers
@contextlib.contextmanager
def _option(name: str) -> Iterator[None]:
    """Turn a library ValueError into a CliError naming the responsible option."""
    try:
        yield
    except CliError:
        raise
    except ValueError as err:
        raise CliError(f"{name}: {err}") from None


def _out_file(option: str, path: str, force: bool) -> Path:
    """Check an output file before any work (OutputError -> one line naming the option)."""
    try:
        return check_output_file(path, force=force, what=option)
    except OutputError as err:
        raise CliError(str(err)) from None


def _out_folder(option: str, path: str, force: bool, writes: Sequence[str]) -> Path:
    try:
        return check_output_folder(path, force=force, writes=writes, what=option)
    except OutputError as err:
        raise CliError(str(err)) from None


def _clean(x: Any) -> Any:
    """JSON-ready: numpy to Python, NaN/inf to None, tuples to lists, paths to strings."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    if isinstance(x, bool | np.bool_):
        return bool(x)
    if isinstance(x, int | np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        v = float(x)
        return v if math.isfinite(v) else None
    if x is None or isinstance(x, str):
        return x
    if isinstance(x, Path):
        return str(x)
    return str(x)


def _envelope(command: str, settings: dict[str, Any], **content: Any) -> dict[str, Any]:
    return {"command": command, "schema_version": SCHEMA_VERSION, "version": _version(),
            "settings": settings, **content}


def _print_json(obj: dict[str, Any]) -> None:
    sys.stdout.write(json.dumps(_clean(obj), indent=2, allow_nan=False) + "\n")


def _fmt(v: Any, spec: str = ".4g") -> str:
    if v is None:
        return "-"
    if isinstance(v, bool | np.bool_):
        return "yes" if v else "no"
    if isinstance(v, float | np.floating | int | np.integer):
        return "-" if not math.isfinite(float(v)) else format(float(v), spec)
    return str(v)


def _table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    cells = [[str(c) for c in r] for r in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h)
              for i, h in enumerate(header)]
    lines = ["  ".join(h.ljust(w) if i == 0 else h.rjust(w)
                       for i, (h, w) in enumerate(zip(header, widths, strict=True)))]
    for r in cells:
        lines.append("  ".join(c.ljust(w) if i == 0 else c.rjust(w)
                               for i, (c, w) in enumerate(zip(r, widths, strict=True))))
    return "\n".join(lines)


def _rad(q_deg: Sequence[float]) -> np.ndarray:
    return np.radians(np.asarray(q_deg, dtype=float))


def _deg_label(q_deg: Sequence[float]) -> str:
    return "[" + ",".join(f"{v:g}" for v in q_deg) + "]"


def _delay_s(args: argparse.Namespace, rate: float) -> float:

    T = 1.0 / rate
    delay = COMPUTATION_DELAY_S if args.delay_ms is None else args.delay_ms / 1000.0
    if not delay < T:
        if args.delay_ms is None:
            raise CliError(f"--sample-rate-hz: the default computation delay "
                           f"{COMPUTATION_DELAY_S * 1e3:.4g} ms must stay below one period "
                           f"({T * 1e3:g} ms); lower the rate or give --delay-ms")
        raise CliError(f"--delay-ms: must lie in [0, {T * 1e3:g}) ms (one servo period at "
                       f"{rate:g} Hz), got {args.delay_ms:g}")
    return delay


def _plant_params(payload_kg: float):
    """(plant, nominal): the plant carries ``payload_kg`` at R3; the nominal does not."""

    nominal = ScaraParameters.nominal()
    if payload_kg > 0:
        with _option("--payload"):
            return nominal.with_payload(payload_kg, nominal.R3), nominal
    return nominal, nominal


def _worst_model(q: np.ndarray, error: float, nominal):

    with _option("--model-error"):
        return worst_case_model(q, error, params=nominal)


def _gains(structure: str, args: argparse.Namespace):
    """Base gains (--gains) with the overrides of --wd-hz, --observer-hz, ..."""

    given = {name: getattr(args, name.replace("-", "_")) for name in
             ("wd-hz", "observer-hz", "corrector-hz", "lowpass-hz")}
    if structure == "decentralized":
        if args.gains == "final":
            raise CliError("--gains: 'final' (Table 6.1) is a pd design; decentralized uses "
                           "Table J.1")
        for name in ("wd-hz", "observer-hz", "corrector-hz"):
            if given[name] is not None:
                raise CliError(f"--{name}: not a gain of the decentralized structure "
                               "(Table J.1 PD in torque units)")
        g = DECENTRALIZED_GAINS
        if given["lowpass-hz"] is not None:

            with _option("--lowpass-hz"):
                g = replace(g, lowpass_hz=given["lowpass-hz"])
        return g
    if args.gains == "final":
        if structure != "pd":
            raise CliError(f"--gains: 'final' (Table 6.1) is a pd design, not {structure}")
        g = FINAL_GAINS
    else:
        g = REPORT_GAINS[structure]
    if given["wd-hz"] is not None:
        with _option("--wd-hz"):
            # pole placement replaces Table 6.1's counts PD (kp/kd overrides)
            g = g.replace(wd_hz=given["wd-hz"], kp_override=None, kd_override=None)
    for name, field in (("observer-hz", "observer_hz"), ("corrector-hz", "corrector_hz")):
        if given[name] is not None:
            if structure != "observer_corrector":
                raise CliError(f"--{name}: only the observer_corrector structure has it, "
                               f"not {structure}")
            with _option(f"--{name}"):
                g = g.replace(**{field: given[name]})
    if given["lowpass-hz"] is not None:
        if structure != "pd_lowpass" and g.lowpass_on != "feedback":
            raise CliError(f"--lowpass-hz: the {structure} structure has no lowpass (use "
                           "pd_lowpass, or --gains final)")
        with _option("--lowpass-hz"):
            g = g.replace(lowpass_hz=given["lowpass-hz"])
    return g


def _configurations(args: argparse.Namespace) -> dict[str, np.ndarray]:

    configs: dict[str, np.ndarray] = {}
    if args.configs == "report" or not args.q:
        configs.update({k: np.asarray(v, dtype=float) for k, v in CONFIGURATIONS.items()})
    for q in args.q or []:
        configs[_deg_label(q)] = _rad(q)
    return configs


def _loop_freqs(rate: float, n: int) -> np.ndarray:

    return freqs_log(0.1, 0.5 * rate * 0.999, n)


def _slug(name: str) -> str:
    s = re.sub(r"[^A-Za-z0-9.+-]+", "_", name).strip("_")
    return s or "config"


def _gains_settings(g) -> dict[str, Any]:

    return gains_as_dict(g)


# =============================================================================== commands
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


def _cmd_simulate(args: argparse.Namespace) -> int:

    structure = args.outer_loop
    rate = args.sample_rate_hz
    delay = _delay_s(args, rate)
    if args.csv:
        _out_file("--csv", args.csv, args.force)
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
    duration = args.duration if args.duration is not None else \
        float(getattr(m, "t_end", m.duration)) + 1.0
    settings = {"outer_loop": structure, "motion": motion_desc,
                "model_error": args.model_error,
                "model_error_q_rad": None if args.model_error == 0 else
                (m.q_start if args.model_error_at == "start" else m.q_end),
                "payload_kg": args.payload, "gains": _gains_settings(gains),
                "sample_rate_hz": rate, "delay_s": delay, "flexible": not args.no_flexible,
                "quantize": not args.no_quantize, "dac": not args.no_dac,
                "error_bound_rad": args.error_bound_rad, "duration_s": duration,
                "fused": args.fused}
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
    else:
        what = f"motion {which}"
    model_txt = "perfect model" if args.model_error == 0 else \
        f"{args.model_error:g} worst-case model ({args.model_error_at})"
    print(f"simulate {structure}: {what}, {m.duration:.4g} s move, {model_txt}"
          + (f", payload {args.payload:g} kg" if args.payload else "")
          + f"; {rate:g} Hz, delay {delay * 1e3:.4g} ms"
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
    if csv_path is not None:
        print(f"wrote {csv_path}")
    return code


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

    def db(x):
        with np.errstate(divide="ignore"):
            return 20 * np.log10(np.abs(x))

    csv_path = None
    if args.csv:
        csv_path = Path(args.csv)
        names = ["freq_hz"]
        cols = [f[:, None]]
        for kind, data in (("mag_db", db(G)), ("phase_deg", np.degrees(np.angle(G)))):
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
    highlights = [{"freq_hz": float(fk), "magnitude_db": db(H[k]),
                   "phase_deg": np.degrees(np.angle(H[k]))} for k, fk in enumerate(at)]
    settings = {"kind": args.kind, "q_rad": q, "model_error": args.model_error,
                "payload_kg": args.payload, "flexible": args.flexible, "f_min_hz": args.f_min,
                "f_max_hz": args.f_max, "n": args.n}
    if args.json:
        _print_json(_envelope("frf", settings, layout="[frequency][output][input]",
                              input_unit=in_unit, output_unit="rad", joints=list(JOINTS),
                              freqs_hz=f, magnitude_db=db(G),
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


def _cmd_sweep(args: argparse.Namespace) -> int:

    q = _rad(args.q)
    plant, nominal = _plant_params(args.payload)
    freq = args.freq_hz[0] if len(args.freq_hz) == 1 else args.freq_hz
    ij = None if args.input_joint == "all" else args.input_joint
    executor = args.executor
    try:
        wc = worst_case_decoupling(args.error, q, freq_hz=freq, params=plant,
                                   model_params=nominal if args.payload > 0 else None,
                                   input_joint=ij, flexible=args.flexible, executor=executor,
                                   check_interior=not args.no_interior)
    finally:
        if executor == "processes":
            shutdown_default_executor()
    interior = {"checked": wc.interior_margin_db is not None,
                "margin_db": wc.interior_margin_db, "signs": wc.interior_signs,
                "worse": wc.interior_worse, "evaluations": wc.interior_evaluations}
    settings = {"error": args.error, "q_rad": q, "freq_hz": args.freq_hz,
                "input_joint": ij, "payload_kg": args.payload, "flexible": args.flexible,
                "executor": args.executor, "check_interior": not args.no_interior}
    if args.json:
        _print_json(_envelope("sweep", settings, margin_db=wc.margin_db,
                              per_input_margin_db=wc.per_input_margin_db,
                              signs=wc.signs, sign_fields=list(INERTIAL_FIELDS),
                              gains_freq_hz=wc.gains_freq_hz, gains_db=wc.gains_db,
                              velocity_gains_db=wc.velocity_gains_db,
                              report_gains=wc.report_gains(), interior=interior))
        return 0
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
    print("worst signs: " + " ".join(f"{n}{'+' if s > 0 else '-'}"
                                     for n, s in zip(INERTIAL_FIELDS, wc.signs, strict=True)))
    if interior["checked"]:
        print(f"interior search: min {wc.interior_margin_db:.2f} dB over "
              f"{wc.interior_evaluations} local searches; "
              + ("a point INSIDE the box is worse than every corner" if wc.interior_worse
                 else "no interior point worse than the worst corner"))
    else:
        print("interior search: skipped")
    return 0


def _loop_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    rate = args.sample_rate_hz
    return dict(flexible=not args.no_flexible, sample_rate_hz=rate,
                delay_s=_delay_s(args, rate), freqs_hz=_loop_freqs(rate, args.n_freq))


def _cmd_loops(args: argparse.Namespace) -> int:

    structure = args.structure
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
            la = open_loop(q, structure=structure, gains=gains, plant_params=plant,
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
    print(f"loops {structure} ({args.gains} gains), {kw['sample_rate_hz']:g} Hz, delay "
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


def _cmd_tune(args: argparse.Namespace) -> int:

    structure = args.structure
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
        _print_json(_envelope("tune", settings, table=table, gains=_gains_settings(res.gains)))
        return 0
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


def _cmd_requirements(args: argparse.Namespace) -> int:

    structure = args.structure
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
            stable_everywhere=rep.stable_everywhere, summary=rep.summary(),
            details=rep.details))
        return 0
    print(f"requirements {structure} ({args.gains} gains), {args.error:g} model error, "
          f"bandwidth > {args.min_bandwidth_hz:g} Hz: {'PASSED' if rep.passed else 'FAILED'}")
    print(rep.summary())
    return 0


def _cmd_export(args: argparse.Namespace) -> int:

    gains = _gains(args.structure, args)
    header = args.header
    if header is None and args.json_file is None and not args.json:
        header = DEFAULT_HEADER          # plain `export`: the header is what was asked
    # every output path first: a refused one leaves nothing written
    targets = [(opt, _out_file(opt, path, args.force), writer)
               for opt, path, writer in (("--header", header, write_c_header),
                                         ("--json-file", args.json_file, write_json))
               if path is not None]
    with _option("--sample-rate-hz"):
        coeffs = controller_coefficients(args.structure, gains,
                                         sample_rate_hz=args.sample_rate_hz)
    written = {}
    for opt, path, writer in targets:
        try:
            written[opt] = str(writer(coeffs, path))
        except OSError as err:
            raise CliError(f"{opt}: cannot write {path}: {err.strerror or err}") from None
    settings = {"structure": args.structure, "sample_rate_hz": args.sample_rate_hz,
                "gains": _gains_settings(gains)}
    if args.json:
        _print_json(_envelope("export", settings, header=written.get("--header"),
                              json_file=written.get("--json-file"), coefficients=coeffs))
        return 0
    parts = [k for k in ("velocity_lowpass", "feedback_lowpass", "observer", "corrector")
             if coeffs[k] is not None]
    if coeffs["integrator"]["enabled"]:
        parts.insert(0, "static_integrator")
    print(f"export {args.structure} at {args.sample_rate_hz:g} Hz (T = "
          f"{coeffs['period_s']:g} s): PD"
          + "".join(f", {p.replace('_', ' ')}" for p in parts) + ", Ktau2dac")
    for opt, path in written.items():
        print(f"wrote {path} ({'C header' if opt == '--header' else 'JSON'})")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:

    out = _out_folder("--out", args.out, args.force, REPORT_WRITES)
    run_report(out, quick=args.quick, force=args.force)
    return 0


# =============================================================================== identify
_IDENTIFY_JSON = ("method, data, bps {a1..a6}, std, table_2_2 {solidedge, spectra_fit}; "
                  "ls: condition_number, residual_rms_Nm, n_samples, cutoff_hz; spectra: "
                  "constraint, rank, measurements [{name, joint, q_rad, inertia, std, "
                  "predicted, compliance_s2}]")


def _add_identify_parser(sub) -> argparse.ArgumentParser:
    """The ``identify`` subcommand: base parameters a1..a6 from a user's CSV file."""

    p = sub.add_parser(
        "identify", help="identify the base parameters a1..a6 from measured data (sec. 2.3)",
        description="Base parameter set a1..a6 (eq. 2.4) from a CSV file. --method ls: "
                    "least squares on a run (eq. 2.5); columns " + ", ".join(RUN_CSV_COLUMNS)
                    + " (what 'simulate --csv' writes). --method spectra: clamped-joint "
                    "FRFs torque -> angle (eqs. 2.6-2.7); columns "
                    + ", ".join(SPECTRA_CSV_COLUMNS) + " and re,im or magnitude_db,phase_deg "
                    "(App. H), optional coherence; one measurement per run of rows with the "
                    "same joint and configuration. Lines starting with # are comments.",
        epilog=_json_epilog(_IDENTIFY_JSON))
    p.add_argument("--method", choices=("ls", "spectra"), required=True,
                   help="ls: run file (eq. 2.5); spectra: clamped-joint FRFs (eq. 2.6)")
    p.add_argument("--data", metavar="FILE.csv", required=True, help="the CSV file")
    g = p.add_argument_group("ls")
    g.add_argument("--cutoff-hz", type=_positive, metavar="HZ", default=20.0,
                   help="zero-phase Butterworth cut-off before differentiating")
    g.add_argument("--tau-shift-ms", type=_float, metavar="MS", default=0.0,
                   help="the torque acts this long after its angle sample (the loop delay "
                        "Td = Tc + T/2 of App. M for servo logs: 0.708 at 1 kHz)")
    g.add_argument("--weighting", choices=("none", "joint"), default="none",
                   help="'joint': weight each joint's rows by its residual")
    g = p.add_argument_group("spectra")
    g.add_argument("--band-hz", type=_positive_list, metavar="LO,HI", default=[1.0, 8.0],
                   help="low-frequency band of the 1/(J s^2) fit [Hz]")
    g.add_argument("--velocity-fs", type=_positive, metavar="HZ", default=None,
                   help="the file holds velocity spectra 'per sample' at this rate (App. L)")
    g.add_argument("--r1-over-r2", type=_positive, metavar="RATIO", default=1.0,
                   help="R1/R2 for a3 R2 = a4 R1, used only when the configurations leave "
                        "a1/a3 open (the report's five)")
    _common(p)
    p.set_defaults(func=_cmd_identify)
    return p


def _cmd_identify(args: argparse.Namespace) -> int:

    settings: dict[str, Any] = {"method": args.method, "data": args.data}
    if args.method == "ls":
        t, q, tau = load_run_csv(args.data)
        res = estimate_base_parameters(t, q, tau, cutoff_hz=args.cutoff_hz,
                                       tau_shift_s=args.tau_shift_ms * 1e-3,
                                       weighting=args.weighting)
        settings.update(cutoff_hz=args.cutoff_hz, tau_shift_s=args.tau_shift_ms * 1e-3,
                        weighting=args.weighting)
        extra: dict[str, Any] = {"condition_number": res.condition_number,
                                 "residual_rms_Nm": dict(zip(JOINTS, res.residual_rms,
                                                             strict=True)),
                                 "n_samples": res.n_samples, "cutoff_hz": res.cutoff_hz}
    else:
        if len(args.band_hz) != 2 or args.band_hz[0] >= args.band_hz[1]:
            raise CliError(f"--band-hz: expected LO,HI with LO < HI, got {args.band_hz}")
        ms = load_spectra_csv(args.data, velocity_sample_rate_hz=args.velocity_fs)
        res = fit_spectra(ms, band_hz=tuple(args.band_hz), r1_over_r2=args.r1_over_r2)
        settings.update(band_hz=args.band_hz, velocity_fs_hz=args.velocity_fs,
                        r1_over_r2=args.r1_over_r2)
        extra = {"constraint": res.constraint, "rank": res.rank,
                 "measurements": res.table()}
    bps = dict(zip(BPS_NAMES, res.bps, strict=True))
    std = dict(zip(BPS_NAMES, res.std, strict=True))
    table = {"solidedge": dict(zip(BPS_NAMES, TABLE_2_2_SOLIDEDGE, strict=True)),
             "spectra_fit": dict(zip(BPS_NAMES, TABLE_2_2_SPECTRA_FIT, strict=True))}
    if args.json:
        _print_json(_envelope("identify", settings, bps=bps, std=std, table_2_2=table,
                              **extra))
        return 0
    print(f"identify --method {args.method}: {args.data}")
    rows = [[n, _fmt(bps[n], ".5g"), _fmt(std[n], ".2g"), _fmt(TABLE_2_2_SOLIDEDGE[k], ".4g"),
             _fmt(TABLE_2_2_SPECTRA_FIT[k], ".4g")] for k, n in enumerate(BPS_NAMES)]
    print(_table(["param", "estimate [kg m^2]", "std", "SolidEdge (T2.2)", "spectra fit (T2.2)"],
                 rows))
    if args.method == "ls":
        print(f"{res.n_samples} samples, scaled regressor condition number "
              f"{res.condition_number:.3g}, residual rms [N m] "
              + ", ".join(f"{j} {v:.3g}" for j, v in zip(JOINTS, res.residual_rms,
                                                         strict=True)))
    else:
        print(_table(["measurement", "joint", "q [deg]", "J [kg m^2]", "std", "predicted"],
                     [[r["name"] or "-", r["joint"], _deg_label(np.degrees(r["q_rad"])),
                       _fmt(r["inertia"], ".5g"), _fmt(r["std"], ".2g"),
                       _fmt(r["predicted"], ".5g")] for r in res.table()]))
        print("constraint: " + (res.constraint or "none (the measurements determine a1..a6)"))


# =============================================================================== vertical
# The vertical stage (ch. 7, App. N): ``vertical`` and ``pick-and-move``.
#   - vertical: ``status``, ``metrics`` {max_error_m, final_error_m, rms_error_m,
#     max_error_counts, final_mass_estimate_kg, true_mass_kg, completed},
#     ``final_estimates`` {mass_kg, fc_N, fv_Ns_per_m} (null for pd), ``n_samples``,
#     ``t_end_s``, ``wall_time_s``.
#   - pick-and-move: ``cases`` {none|mrac|exact: {max_error_rad [3], payload_estimate_kg,
#     margin_db, worst_case_margin_db, status}}, ``lift`` {estimates_kg, max_error_m}.
COMMANDS = (*COMMANDS, "vertical", "pick-and-move")  # valid [sections] of --config files


def _add_vertical_commands(sub, subs: dict[str, argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "vertical", help="the vertical stage under MRAC or PD (ch. 7, App. N)",
        description="Simulate the vertical axis (20.5 kg on the SDF's prismatic joint, "
                    "Coulomb + viscous friction with stiction, 0.444 um encoder, 1 N DAC "
                    "counts, 1 kHz) under the MRAC of eqs. 7.3-7.8 or the PD of App. N, on a "
                    "second-order step (section 7.3) or a trapezoidal move (Fig. 7.4).",
        epilog=_json_epilog("status, metrics, final_estimates, n_samples, t_end_s, "
                            "wall_time_s. Lengths in m, forces in N"))
    p.add_argument("--controller", choices=("mrac", "pd"), default="mrac",
                   help="MRAC (eqs. 7.3-7.8) or the PD of Table N.1")
    ref = p.add_mutually_exclusive_group()
    ref.add_argument("--step", type=_float, metavar="M", default=None,
                     help="second-order step [m] (default 0.01, section 7.3)")
    ref.add_argument("--move", type=_float, metavar="M", default=None,
                     help="trapezoidal move [m] at --v-max, --a-max instead of a step")
    p.add_argument("--natural-hz", type=_positive, metavar="HZ", default=1.0,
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
    p.add_argument("--initial-mass", type=_positive, metavar="KG", default=20.5,
                   help="initial mass estimate (MRAC) / gravity compensation mass (PD)")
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
    p.add_argument("--no-stiction", action="store_true",
                   help="memoryless friction, sign(0) = 0 (the report's simulation model)")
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
    p.add_argument("--duration", type=_positive, metavar="S", default=None,
                   help="simulated time [s] (default: the reference plus 1 s)")
    _common(p)
    p.set_defaults(func=_cmd_vertical)
    subs["vertical"] = p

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
    subs["pick-and-move"] = p


def _cmd_vertical(args: argparse.Namespace) -> int:

    rate = args.sample_rate_hz
    delay = _delay_s(args, rate)
    if args.move is not None:
        with _option("--move"):
            ref = move_reference(args.move, args.v_max, args.a_max)
        ref_desc = {"kind": "move", "distance_m": args.move, "v_max_m_s": args.v_max,
                    "a_max_m_s2": args.a_max}
    else:
        step = 0.01 if args.step is None else args.step
        with _option("--step"):
            ref = step_reference(step, args.natural_hz, args.damping)
        ref_desc = {"kind": "step", "step_m": step, "natural_hz": args.natural_hz,
                    "damping": args.damping}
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
    # the library's ValueErrors name the value (start_m, the stroke, ...): one line in main
    loop = build_vertical_loop(
        args.controller, ref, lam=args.lam, gamma=gamma,
        initial_mass_kg=args.initial_mass, payload_kg=args.payload,
        plant_friction=plant_f, model_friction=model_f, sample_rate_hz=rate,
        quantize=not args.no_quantize, delay_s=delay, dac=not args.no_dac,
        pd_gains=VerticalPdGains(ki_counts=args.ki_counts), start_m=args.start,
        encoder_noise_counts=args.noise_counts, seed=args.seed,
        error_bound_m=args.error_bound_m, stiction=not args.no_stiction)
    res = simulate_vertical(loop, args.duration)
    met = res.metrics()
    st = res.status
    status = {"completed": st.completed, "reason": st.reason, "joint": st.joint,
              "time_s": st.time, "message": st.message}
    est = None if res.estimates is None or not res.estimates.size else dict(zip(
        ("mass_kg", "fc_N", "fv_Ns_per_m"), res.estimates[-1].tolist(), strict=True))
    settings = {"controller": args.controller, "reference": ref_desc, "lam": args.lam,
                "gamma": gamma, "initial_mass_kg": args.initial_mass,
                "payload_kg": args.payload,
                "plant_friction": {"fc_N": args.fc, "fv_Ns_per_m": args.fv,
                                   "stribeck": stribeck, "stiction": not args.no_stiction},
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
                              wall_time_s=res.wall_time_s))
        return 0
    what = (f"step {ref_desc['step_m']:g} m" if ref_desc["kind"] == "step"
            else f"move {args.move:g} m at {args.v_max:g} m/s")
    ctrl = (f"MRAC lam {args.lam:g}, gamma {','.join(f'{g:g}' for g in args.gamma)}"
            if args.controller == "mrac" else "PD (Table N.1)")
    print(f"vertical {ctrl}: {what}, moved mass {loop.moved_mass_kg:g} kg"
          + ("" if args.no_stiction else ", stiction"))
    span = float(res.t[-1]) if res.t.size else 0.0
    state = "completed" if st.completed else f"SAFETY STOP ({st.reason}): {st.message}"
    print(f"status: {state} ({span:.4g} s simulated, {res.wall_time_s:.2f} s wall)")
    rows = [["max |error| [m]", _fmt(met["max_error_m"])],
            ["max |error| [counts]", _fmt(met["max_error_counts"], ".1f")],
            ["final error [m]", _fmt(met["final_error_m"])]]
    if est is not None:
        rows += [["final mass estimate [kg]", _fmt(est["mass_kg"])],
                 ["final fc estimate [N]", _fmt(est["fc_N"])],
                 ["final fv estimate [N s/m]", _fmt(est["fv_Ns_per_m"])]]
    print(_table(["quantity", "value"], rows))
    return 0


def _cmd_pick_and_move(args: argparse.Namespace) -> int:

    gains = FINAL_GAINS if args.outer_loop == "pd" else None
    with _option("--payload"):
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


# =============================================================================== main
def _parse(parser: argparse.ArgumentParser, argv: list[str]) -> argparse.Namespace:

    subs: dict[str, argparse.ArgumentParser] = parser._scara_subparsers  # type: ignore
    args, extras = parser.parse_known_args(argv)
    sub = subs[args.command]
    if extras:
        sub.error(f"unrecognized arguments: {' '.join(extras)}")
    cli_dests = {k for k, v in vars(args).items() if v != sub.get_default(k)}
    cfg = getattr(args, "config", None) or args.global_config
    config_dests: set[str] = set()
    if cfg:
        try:
            data = load_config(cfg, COMMANDS)
            table = data.get(args.command, {})
            defaults = config_defaults(sub, table, section=args.command, source=str(cfg))
        except FileNotFoundError as err:
            sub.error(f"--config: {err}")
        except (ConfigError, OSError) as err:
            sub.error(f"--config: {err}")
        if defaults:
            sub.set_defaults(**defaults)
            config_dests = set(defaults)
            args, extras = parser.parse_known_args(argv)
    args._cli_dests = cli_dests
    args._config_dests = config_dests
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (0 ok, 2 bad input, 3 safety stop with --strict,
    4 diverged)."""

    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    try:
        args = _parse(parser, argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else
                                                           EXIT_USAGE)
    try:
        return int(args.func(args) or 0)
    except SystemExit as exc:  # pragma: no cover - argparse inside a command
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    except (CliError, UnreachableError, ValueError, FileNotFoundError) as err:
        msg = " ".join(str(err).split()) or type(err).__name__
        print(f"scara-drake {args.command}: error: {msg}", file=sys.stderr)
        return EXIT_USAGE

