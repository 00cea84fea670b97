"""Command-line interface: ``scara-drake <command> [options]``.

Commands: ``simulate`` (closed-loop run, metrics, CSV), ``frf`` (coupled / decoupled
frequency responses), ``sweep`` (App. G worst-case decoupling), ``loops`` (sampled-data loop
shaping, Bode/sensitivity/Nyquist plots), ``tune`` (largest gains meeting the 6 dB rule,
beside Tables I.1-I.3), ``requirements`` (the mission's two requirements), ``export`` (the
discrete controller as a C header and JSON) and ``report`` (the report's tables).

Layout
------
One module per command group, each command's parser built by the ``_add_<command>_parser``
function beside the command: :mod:`~scara_drake.cli.arm` (simulate, frf, sweep),
:mod:`~scara_drake.cli.design` (loops, tune, requirements, export),
:mod:`~scara_drake.cli.report`, :mod:`~scara_drake.cli.identify`,
:mod:`~scara_drake.cli.vertical` (vertical, pick-and-move); what they share (argument
types, option groups, output helpers) is in :mod:`~scara_drake.cli.shared`. This module
assembles the parser, applies ``--config`` and runs the command (:func:`main`).

Conventions
-----------
* Joint angles on the command line are in DEGREES, ``a,b,c`` = shoulder, elbow, wrist
  (``--q -90,0,0`` works without ``=``); everything printed or written is SI (rad, s, Hz,
  N m), except dB, degrees of phase and counts, which say so in their names.
* ``--arm FILE`` (``simulate``, ``frf``, ``sweep``, ``tune``, ``loops``, ``requirements``,
  ``identify``, ``report``): any serial arm from a URDF/SDF file
  (:mod:`~scara_drake.cli.any_arm`, :mod:`~scara_drake.cli.arm_design`); joint values are
  then n comma-separated degrees, checked after parsing against the file's joint count and
  limits.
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
    ``worst_bandwidth_configuration``, ``stable_everywhere``, ``unstable_configurations``
    (configuration -> the joints whose own loop is unstable there), ``summary``, ``details``.
  - export: ``header``, ``json_file``, ``coefficients`` (the dict of
    :func:`scara_drake.export.controller_coefficients`).

* ``--config FILE`` (TOML, or YAML with PyYAML) supplies options per subcommand, e.g. a
  ``[simulate]`` table; flags on the command line override it (:mod:`scara_drake.config`).
* Exit codes: 0 success, 2 bad input or an output that cannot be written (ONE line on
  stderr, ``scara-drake <command>: error: <message>``, never a traceback: also for a full
  disk, a name over 255 bytes, or a standard output that fails), 3 a safety stop with
  ``simulate --strict``, 4 a simulation that diverged (always: its numbers are no result),
  130 interrupted by Ctrl-C (SIGINT), 143 terminated by SIGTERM (``timeout``, CI
  cancellation, systemd). On 130 and 143 the cleanup of a failure runs: no staging file or
  half-written output is left, and the old files stay.
* Paths: an empty path option (``--csv ""``, ``--config ""``, ...) is an error; two outputs
  of one command on the same file are refused; only regular files are replaced
  (:mod:`scara_drake.outputs`).
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Sequence

__all__ = ["COMMANDS", "DECOUPLED", "DEFAULT_HEADER", "EXIT_DIVERGED", "EXIT_INTERRUPTED",
           "EXIT_SAFETY_STOP", "EXIT_TERMINATED", "EXIT_USAGE", "JOINTS", "OUTER_LOOPS",
           "SCHEMA_VERSION", "CliError", "Terminated", "build_parser", "main"]

#: Every command and its one-line help, in the order of ``scara-drake --help``: what the
#: top-level help prints without importing the commands' modules (the library behind them
#: costs about 0.6 s of imports; scripts/bench_startup.py). tests/test_startup.py checks
#: that it equals the parsers' own help.
COMMAND_HELP: dict[str, str] = {
    "simulate": "simulate a closed loop and print its tracking metrics",
    "frf": "frequency response of the coupled or decoupled arm",
    "sweep": "worst-case decoupling over the 512 model-error corners (App. G)",
    "loops": "sampled-data loop shaping: crossover, margins, sensitivity, bandwidth",
    "tune": "largest gains meeting the 6 dB sensitivity rule (Tables I.1-I.3)",
    "requirements": "check decoupling and > 10 Hz bandwidth in every configuration",
    "export": "write the discrete controller as a C header and JSON",
    "report": "reproduce the report's tables and figures",
    "identify": "identify the base parameters a1..a6 from measured data (sec. 2.3)",
    "vertical": "the vertical stage under MRAC or PD (ch. 7, App. N)",
    "pick-and-move": "estimate a payload with the vertical MRAC, feed it to the decoupler, "
                     "run an arm motion (ch. 7, App. G.2)",
}
COMMANDS = tuple(COMMAND_HELP)  # valid [sections] of --config files


def top_level_help() -> str:
    """``scara-drake --help``: the top-level parser with each command's one-line help (the
    same text as :func:`build_parser`'s), built without the commands' modules."""
    from .parsing import _Parser, top_parser

    parser = top_parser()
    sub = parser.add_subparsers(dest="command", metavar="<command>", parser_class=_Parser)
    for name, text in COMMAND_HELP.items():
        sub.add_parser(name, help=text)
    return parser.format_help()


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (0 ok, 1 a requirement failed, 2 bad input or an
    output that cannot be written, 3 safety stop with --strict, 4 diverged, 130 Ctrl-C,
    143 SIGTERM). ``scara-drake --help`` is answered without importing the commands."""
    args = list(sys.argv[1:] if argv is None else argv)
    if args in (["-h"], ["--help"]):
        sys.stdout.write(top_level_help())
        return 0
    from .app import main as run

    return run(args)


def __getattr__(name: str):
    """Every other name (``build_parser``, the exit codes, ``CliError``, ...) and the
    command modules (``cli.design``) load on first use."""
    if name.startswith("__"):
        raise AttributeError(name)
    app = importlib.import_module(".app", __name__)
    if hasattr(app, name):
        value = getattr(app, name)
    elif importlib.util.find_spec(f"{__name__}.{name}"):
        value = importlib.import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value
