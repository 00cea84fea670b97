"""The closed-loop options of the command line, built from :class:`scara_drake.LoopConfig`'s
fields (:func:`scara_drake.loop_config.config_fields`) instead of restated by hand.

One option per field: :data:`FLAGS` maps each dotted field name to its spelling (today's
where one existed: ``--outer-loop``, ``--motion``, ``--no-flexible``, ``--payload``,
``--model-error``, ``--gains``, ...; the keyword name of ``build_closed_loop`` otherwise);
the help text is the field's doc, the default the dataclass's, the type and choices follow
from the field's type (a boolean whose default is True becomes ``--no-X``, a triple
``a,b,c``, a table a JSON object). :func:`loop_config` turns the parsed flags into a
LoopConfig: a ``--config FILE`` holding a LoopConfig (:func:`scara_drake.config.
is_loop_config`) is the base, each flag given replaces its dotted key, and
:meth:`LoopConfig.from_dict` checks the result; an error is one line naming the option (or
the file), exit code 2.

Some fields take a command-line form rather than their own data (:data:`SPECIAL`):
``motion`` a motion number 1-8 (``--move Q0 Q1``, ``--v-max``, ``--a-max`` give a
point-to-point move), ``gains`` a base table with frequency changes (``--gains``,
``--wd-hz``, ...), ``plant_params`` a payload at R3 (``--payload``, unknown to the
decoupler), ``model_params`` the App. G worst-case pattern (``--model-error``,
``--model-error-at``), ``hardware.delay_s`` milliseconds (``--delay-ms``).
"""

from __future__ import annotations

import argparse
import copy
import json
import re
import sys
from collections.abc import Mapping
from typing import Any

from ..config import is_loop_config
from ..constants import COMPUTATION_DELAY_S
from ..datafile import ConfigError, read_data_file
from ..loop_config import OUTER_LOOPS, LoopConfig, config_fields, file_servo_period
from ..parameters import ScaraParameters
from ..systems.inner_loops import INNER_LOOPS
from ..trajectory import PointToPoint, motion, resolve_motion
from .shared import (
    CliError,
    _fraction,
    _gain_options,
    _gains,
    _int_in,
    _nonnegative,
    _option,
    _positive,
    _positive_triple,
    _rad,
    _triple,
    _triple_values,
    _worst_model,
)

__all__ = ["CHOICES", "FLAGS", "NOT_FLAGS", "SPECIAL", "add_loop_options",
           "add_outer_loop_option", "loop_config"]

#: Every LoopConfig field -> its command-line option (the one mapping; a new field needs an
#: entry here or in NOT_FLAGS, tests/test_cli_options.py checks it).
FLAGS: dict[str, str] = {
    "outer_loop": "--outer-loop",
    "motion": "--motion",
    "gains": "--gains",
    "fused": "--fused",
    "flexible": "--no-flexible",
    "plant_params": "--payload",
    "model_params": "--model-error",
    "error_bound_rad": "--error-bound-rad",
    "hardware.sample_rate_hz": "--sample-rate-hz",
    "hardware.delay_s": "--delay-ms",
    "hardware.quantize": "--no-quantize",
    "hardware.encoder_counts_per_rev": "--encoder-counts-per-rev",
    "hardware.dac": "--no-dac",
    "hardware.ktau2dac_controller": "--ktau2dac-controller",
    "hardware.ktau2dac_amplifier": "--ktau2dac-amplifier",
    "inner.law": "--inner-loop",
    "inner.options": "--inner-options",
    "inner.state": "--decoupler-state",
    "inner.inertia_only": "--inertia-only",
    "inner.backend": "--decoupler-backend",
    "actuators.kind": "--actuators",
    "actuators.motor": "--motor",
    "vertical.mode": "--vertical",
    "vertical.position_m": "--vertical-position-m",
    "vertical.gains": "--vertical-gains",
    "vertical.error_bound_m": "--vertical-error-bound-m",
    "joint_friction": "--joint-friction",
    "decoupler_friction": "--decoupler-friction",
    "joint_stiffness": "--joint-stiffness",
}
#: Fields without an option, and why (a LoopConfig file still sets them).
NOT_FLAGS: dict[str, str] = {
    "log": "simulate needs the logger (a file's log = false is refused by simulate)",
}
#: The choices of the string fields (the values their __post_init__ accepts).
CHOICES: dict[str, tuple[str, ...]] = {
    "outer_loop": OUTER_LOOPS, "inner.law": tuple(INNER_LOOPS),
    "inner.state": ("measured", "reference"), "inner.backend": ("drake", "bps"),
    "actuators.kind": ("ideal", "dc_motor"), "vertical.mode": ("clamped", "controlled"),
}
#: Fields whose option takes a command-line form (added by _add_special, read by _special).
SPECIAL = ("motion", "gains", "plant_params", "model_params", "hardware.delay_s")
_GAIN_DESTS = ("gains", "wd_hz", "observer_hz", "corrector_hz", "lowpass_hz")


# =============================================================================== parser
def _json_table(text: str) -> dict[str, Any]:
    """A JSON object (a table of the field's dataclass, as in a LoopConfig file)."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as err:
        raise argparse.ArgumentTypeError(f"expected a JSON object, got {text!r} ({err.msg})"
                                         ) from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object {{...}}, got {text!r}")
    return value


def _dest(name: str) -> str:
    """The argparse dest of field ``name``'s option: the option without dashes, as the
    keys of a per-command ``[simulate]`` table (``no_dac``, ``sample_rate_hz``)."""
    return FLAGS[name][2:].replace("-", "_")


def _shown(value: Any) -> str:
    if isinstance(value, tuple):
        return ",".join(f"{v:g}" for v in value)
    return f"{value:g}" if isinstance(value, float) else str(value)


def _generic(group: argparse._ActionsContainer, name: str, ftype: str, default: Any,
             doc: str) -> None:
    """One option for the field ``name`` from its type and default."""
    flag = FLAGS[name]
    kw: dict[str, Any] = {"dest": _dest(name), "default": None}
    if ftype.split(" | ")[0] == "bool":              # bool (or bool | FlexibleModel)
        group.add_argument(flag, action="store_true", dest=_dest(name),
                           help=("turn off: " if default else "") + doc)
        return
    if name in CHOICES:
        kw["choices"] = CHOICES[name]
    elif ftype == "float":
        kw.update(type=_positive, metavar="X")
    elif ftype.startswith("tuple[float, float, float]"):
        kw.update(type=_triple, metavar="A,B,C")
    else:                                          # a table: its dataclass's fields
        kw.update(type=_json_table, metavar="JSON")
    shown = "" if default is None or isinstance(default, Mapping) or "JSON" in \
        str(kw.get("metavar")) else f" (default: {_shown(default)})"
    group.add_argument(flag, help=doc + shown, **kw)


def _add_special(p: argparse.ArgumentParser, docs: dict[str, str]) -> None:
    """The options of :data:`SPECIAL`: the command-line forms of motion, gains, payload,
    model error and delay."""
    mv = p.add_mutually_exclusive_group()
    mv.add_argument("--motion", type=_int_in(1, 8, "an integer 1-8"), metavar="N",
                    default=None, help="motion 1-8 of Fig. 6.6 / Table 6.4 (default 7: "
                                       "folded -> extended)")
    mv.add_argument("--move", type=_triple_values, nargs=2, metavar=("Q0", "Q1"), default=None,
                    help="point-to-point move from Q0 to Q1, each 'a,b,c' in degrees")
    mv.add_argument("--excitation", type=_positive, metavar="S", default=None,
                    help="the optimised Fourier excitation of the least squares (eq. 2.5; "
                         "identification.excitation_trajectory) for S seconds, a whole "
                         "number of 10 s periods: its --csv feeds 'identify --method ls'")
    p.add_argument("--v-max", type=_positive_triple, metavar="RAD_S", default=None,
                   help="joint velocity limit [rad/s] (one value or a,b,c; default 10, "
                        "section 6.3)")
    p.add_argument("--a-max", type=_positive_triple, metavar="RAD_S2", default=None,
                   help="joint acceleration limit [rad/s^2] (one value or a,b,c; default 10)")
    p.add_argument("--model-error", type=_fraction, metavar="FRACTION", default=None,
                   help="decoupler model error fraction with the App. G worst-case pattern "
                        "(default 0: a perfect model)")
    p.add_argument("--model-error-at", choices=("start", "end"), default="start",
                   help="configuration of the motion whose worst-case pattern is used")
    p.add_argument("--payload", type=_nonnegative, metavar="KG", default=None,
                   help="payload [kg] at the end effector R3, unknown to the decoupler "
                        "(default 0)")
    _gain_options(p)
    p.set_defaults(gains=None)          # None: the outer loop's report gains (or the file's)
    hw = p.add_argument_group("hardware (LoopConfig.hardware)")
    hw.add_argument("--delay-ms", type=_nonnegative, metavar="MS",
                    default=None, help=docs["hardware.delay_s"].replace("[s]", "[ms]") +
                    f" (default {COMPUTATION_DELAY_S * 1e3:.4g} ms)")


def add_loop_options(p: argparse.ArgumentParser) -> None:
    """One option per :class:`LoopConfig` field (:data:`FLAGS`), grouped by the config's
    parts; defaults None (not given: the file's value, else the dataclass default)."""
    fields = config_fields()
    docs = {f.name: f.doc for f in fields}
    _add_special(p, docs)
    groups: dict[str, argparse._ActionsContainer] = {}
    for f in fields:
        if f.name in SPECIAL or f.name in NOT_FLAGS:
            continue
        part = f.name.partition(".")[0] if "." in f.name else ""
        if part and part not in groups:
            groups[part] = next((g for g in p._action_groups
                                 if g.title == f"{part} (LoopConfig.{part})"), None) or \
                p.add_argument_group(f"{part} (LoopConfig.{part})")
        _generic(groups.get(part, p), f.name, f.type, f.default, f.doc)


# =============================================================================== config
def _file_data(args: argparse.Namespace) -> tuple[dict[str, Any], str | None]:
    """The LoopConfig data of ``--config FILE`` (``{}`` for a per-command file, read by
    :mod:`scara_drake.config` instead), and the file's name."""
    path = getattr(args, "config", None) or getattr(args, "global_config", None)
    if not path:
        return {}, None
    try:
        data = read_data_file(path)
    except (FileNotFoundError, ConfigError) as err:
        raise CliError(f"--config: {err}") from None
    if not is_loop_config(data):
        return {}, None
    try:
        LoopConfig.from_dict(data, source=str(path))       # the file alone, named by it
    except ConfigError as err:
        raise CliError(f"--config: {err}") from None
    return copy.deepcopy(dict(data)), str(path)


def _put(data: dict[str, Any], dotted: str, value: Any) -> None:
    head, _, rest = dotted.partition(".")
    if rest:
        sub = data.get(head)
        data[head] = sub = dict(sub) if isinstance(sub, Mapping) else {}
        _put(sub, rest, value)
    else:
        data[head] = value


def _motion(args: argparse.Namespace, data: Mapping[str, Any]) -> tuple[Any, int | None]:
    """(the motion field's value, its report number or None) from --motion / --move /
    --v-max / --a-max over the file's ``motion``; a flag beats a configured value; a move
    switches on the configured servo period's grid (``hardware.sample_rate_hz``, flag or
    file)."""
    cli = getattr(args, "_cli_dests", set())
    number, move = args.motion, args.move
    if number is not None and move is not None:
        if "move" in cli and "motion" not in cli:
            number = None
        elif "motion" in cli and "move" not in cli:
            move = None
        else:
            raise CliError("--motion and --move: give one of them")
    v, a = args.v_max, args.a_max
    seconds = getattr(args, "excitation", None)
    if seconds is not None:
        if v is not None or a is not None:
            raise CliError("--v-max/--a-max: the excitation has its own limits "
                           "(identification.ExcitationLimits); give them with --motion or --move")
        from ..identification import excitation_trajectory  # here: --help stays light

        with _option("--excitation"):
            return excitation_trajectory(seconds), None
    limits = {"v_max": 10.0 if v is None else v, "a_max": 10.0 if a is None else a}
    if move is not None:
        with _option("--move", _LIMIT_OPTIONS):
            return PointToPoint(_rad(move[0]), _rad(move[1]), limits["v_max"],
                                limits["a_max"], time_grid=file_servo_period(data)), None
    if number is None:
        number = data.get("motion", LoopConfig.motion)
        if v is None and a is None:
            return number, number if isinstance(number, int) else None
        if not isinstance(number, int):
            raise CliError("--v-max/--a-max: apply to a motion number (--motion) or --move, "
                           "not to the file's motion table")
    if v is None and a is None:
        return number, number
    with _option("--motion", _LIMIT_OPTIONS):
        return motion(number, **limits, time_grid=file_servo_period(data)), number


#: The trajectory limits' keywords and their options (an error naming one blames it).
_LIMIT_OPTIONS = {"v_max": "--v-max", "a_max": "--a-max"}


def _put_gains(args: argparse.Namespace, data: dict[str, Any], outer_loop: str) -> None:
    """The gains of --gains / --wd-hz / ... : today's rules (:func:`_gains`: the base table,
    which structure has which frequency); without --gains, the frequencies given change the
    file's gains table when it has one."""
    given = {d: getattr(args, d) for d in _GAIN_DESTS[1:] if getattr(args, d) is not None}
    if args.gains is None and not given:
        return
    shim = argparse.Namespace(**vars(args))
    shim.gains = args.gains or "report"
    base = data.get("gains")
    if args.gains is None and isinstance(base, Mapping):
        # the frequencies given change the file's table, checked against it (the structure
        # rules of _gains: a feedback lowpass of Table 6.1's final gains takes --lowpass-hz)
        with _option("--config"):
            base = LoopConfig.from_dict({"outer_loop": outer_loop, "gains": base}).gains
        data["gains"] = _gains(outer_loop, shim, base=base)
    else:
        data["gains"] = _gains(outer_loop, shim)


def _special(args: argparse.Namespace, data: dict[str, Any], outer_loop: str) -> int | None:
    """Put the command-line forms of :data:`SPECIAL` into ``data``; returns the motion
    number (None for a move or a file's motion table)."""
    value, number = _motion(args, data)
    if "motion" in data or not (isinstance(value, int) and value == LoopConfig.motion):
        data["motion"] = value                 # else left out: the default motion
    _put_gains(args, data, outer_loop)
    payload = args.payload or 0.0
    nominal = ScaraParameters.nominal()
    if payload > 0:
        base = data.get("plant_params")
        with _option("--payload"):
            arm = _params(base, "plant_params", nominal)
            plant = arm.with_payload(payload, arm.R3)     # at the plant's own R3
        data.setdefault("model_params", data.get("plant_params") or nominal)
        data["plant_params"] = plant
    error = args.model_error or 0.0
    if error > 0:
        if outer_loop == "decentralized":
            raise CliError("--model-error: the decentralized structure has no decoupler")
        m = data.get("motion", LoopConfig.motion)
        if isinstance(m, Mapping):      # a file's motion table (PointToPoint, MoveSequence)
            with _option("--config"):   # its grid checked at the configured servo rate
                rate = {"sample_rate_hz": 1.0 / file_servo_period(data), "delay_s": 0.0}
                m = LoopConfig.from_dict({"motion": m, "hardware": rate}).motion
        m = resolve_motion(m)
        q_at = m.q_start if args.model_error_at == "start" else m.q_end
        # the worst case of the model the decoupler would have had: the file's (or the
        # payload's) model_params, else its plant_params, else the nominal arm
        with _option("--config"):
            base = _params(data.get("model_params", data.get("plant_params")),
                           "model_params", nominal)
        data["model_params"] = _worst_model(q_at, error, base)
    return number


def _params(value: Any, field: str, nominal: ScaraParameters) -> ScaraParameters:
    """A LoopConfig parameter field's value (a file's table, ScaraParameters or None) as
    ScaraParameters, the nominal arm when absent."""
    if isinstance(value, Mapping):
        return getattr(LoopConfig.from_dict({field: value}), field)
    return value if isinstance(value, ScaraParameters) else nominal


def _culprit(message: str, given: dict[str, str]) -> str | None:
    """The option whose dotted field the message of from_dict names first."""
    hits = [(m.start(), given[name]) for name in sorted(given, key=len, reverse=True)
            for m in [re.search(rf"(?<![\w.]){re.escape(name)}(?![\w])", message)] if m]
    return min(hits)[1] if hits else None


def loop_config(args: argparse.Namespace) -> tuple[LoopConfig, int | None]:
    """The LoopConfig of the parsed flags over a LoopConfig ``--config FILE``, and the
    report motion number (None for a move). CliError (one line naming the option or the
    file) for a bad value."""
    data, source = _file_data(args)
    given = {}
    for f in config_fields():
        if f.name in SPECIAL or f.name in NOT_FLAGS:
            continue
        value = getattr(args, _dest(f.name), None)
        if f.type.split(" | ")[0] == "bool":      # a flag given turns the default around
            value = (not f.default) if value else None
        if value is not None:
            _put(data, f.name, value)
            given[f.name] = FLAGS[f.name]
    if args.delay_ms is not None:
        _put(data, "hardware.delay_s", args.delay_ms / 1e3)
        given["hardware.delay_s"] = "--delay-ms"
    outer = data.get("outer_loop", LoopConfig.outer_loop)
    number = _special(args, data, outer if isinstance(outer, str) else "")
    try:
        return LoopConfig.from_dict(data, source=None), number
    except ConfigError as err:
        msg = " ".join(str(err).split())
        flag = _culprit(msg, given)
        if flag is None and "hardware.delay_s" in msg and "hardware.sample_rate_hz" in given:
            flag = "--sample-rate-hz"    # the default delay beyond the period of a fast rate
        raise CliError(f"{flag or ('--config ' + source if source else 'options')}: {msg}"
                       ) from None


# =============================================================================== aliases
class _DeprecatedAlias(argparse.Action):
    """An old spelling of an option: stores into the new option's dest and says once, on
    one stderr line, which spelling replaces it."""

    def __init__(self, option_strings, dest, *, new: str, **kwargs: Any) -> None:
        self.new = new
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        warned = parser.__dict__.setdefault("_warned_aliases", set())
        if option_string not in warned:
            warned.add(option_string)
            sys.stderr.write(f"{parser.prog}: warning: {option_string} is deprecated; use "
                             f"{self.new}\n")
        setattr(namespace, self.dest, values)


def add_outer_loop_option(p: argparse.ArgumentParser, choices: tuple[str, ...],
                          default: str) -> None:
    """``--outer-loop`` (LoopConfig.outer_loop's doc), with ``--structure`` accepted as a
    deprecated alias (issue 27: one name for the outer-loop choice)."""
    p.add_argument("--outer-loop", choices=choices, default=default,
                   help="the outer loop (LoopConfig.outer_loop): " + ", ".join(choices))
    p.add_argument("--structure", dest="outer_loop", choices=choices, action=_DeprecatedAlias,
                   new="--outer-loop", default=argparse.SUPPRESS,
                   help="deprecated spelling of --outer-loop")
