"""What every command of the CLI shares: the parser and help classes, the argument types
(``_float``, ``_positive``, ``_triple``, ``_pose``, ...), the option groups (``_common``,
``_gain_options``, ``_rate_options``, ``_force_option``), the output helpers (``_table``,
``_fmt``, ``_envelope``, ``_print_json``, ``_out_file``, ``_out_folder``) and the arm's
common inputs (``_gains``, ``_plant_params``, ``_worst_model``, ``_delay_s``).

The conventions these implement (degrees in, SI out, the JSON envelope, one error line and
exit code 2) are described in :mod:`scara_drake.cli`.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import re
import sys
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..constants import COMPUTATION_DELAY_S, SERVO_RATE_HZ
from ..export import gains_as_dict
from ..gains import DECENTRALIZED_GAINS, FINAL_GAINS, REPORT_GAINS
from ..lti import MAX_FREQ_HZ, MAX_FREQS
from ..outputs import OutputError, atomic_path, check_output_file, check_output_folder
from ..parameters import ScaraParameters
from ..simulation import MAX_DURATION_S
from ..trajectory import Q_LIMIT_RAD
from .parsing import EXIT_USAGE, _Formatter, _Parser  # noqa: F401 - re-exported

SCHEMA_VERSION = 1
OUTER_LOOPS = ("pd", "pd_lowpass", "observer_corrector", "decentralized")
DECOUPLED = ("pd", "pd_lowpass", "observer_corrector")
JOINTS = ("shoulder", "elbow", "wrist")
EXIT_SAFETY_STOP = 3
EXIT_DIVERGED = 4


class CliError(Exception):
    """A user error: printed as one line, exit code 2."""


def _version() -> str:

    return __version__


# =============================================================================== parsing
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


def _frequency(text: str) -> float:
    """A frequency [Hz]: positive and at most MAX_FREQ_HZ (frequency responses are not
    evaluated above it, :data:`scara_drake.lti.MAX_FREQ_HZ`)."""
    value = _positive(text)
    if value > MAX_FREQ_HZ:
        raise argparse.ArgumentTypeError(f"at most {MAX_FREQ_HZ:g} Hz (MAX_FREQ_HZ), got "
                                         f"{text!r}")
    return value


def _frequency_list(text: str) -> list[float]:
    values = _positive_list(text)
    if len(values) > MAX_FREQS or any(v > MAX_FREQ_HZ for v in values):
        raise argparse.ArgumentTypeError(f"at most {MAX_FREQS} frequencies of at most "
                                         f"{MAX_FREQ_HZ:g} Hz (MAX_FREQS, MAX_FREQ_HZ), got "
                                         f"{text if len(text) < 60 else text[:60] + '...'!r}")
    return values


def _grid_size(lo: int) -> Any:
    """The number of frequencies of a grid: lo..MAX_FREQS."""
    return _int_in(lo, MAX_FREQS, f"an integer {lo}..{MAX_FREQS} (MAX_FREQS)")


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


class Angles(tuple):
    """Joint values [deg] as given (``text``, None for a parser default): their count and
    range are checked after parsing (:func:`scara_drake.cli.any_arm.check_joint_values`),
    against the arm of ``--arm`` or the SCARA's three joints (``check``: :func:`_pose` or
    :func:`_triple`, the SCARA's parse-time checks and messages)."""

    text: str | None = None

    def __new__(cls, values: Sequence[float], text: str | None = None) -> Angles:
        self = super().__new__(cls, (float(v) for v in values))
        self.text = text
        return self


def _joint_values(check):
    """An argument type: comma-separated numbers (any count) as :class:`Angles`; the
    SCARA's ``check`` (:func:`_pose`, :func:`_triple`) runs after parsing when no ``--arm``
    is given."""

    def parse(text: str) -> Angles:
        return Angles(_numbers(text), str(text))

    parse.__name__ = check.__name__.lstrip("_")
    parse.scara_check = check  # type: ignore[attr-defined]
    return parse


_pose_values = _joint_values(_pose)
_triple_values = _joint_values(_triple)


def _positive_triple(text: str) -> tuple[float, float, float] | float:
    """One positive value for every joint or three ``a,b,c``."""
    values = _numbers(text)
    if len(values) not in (1, 3):
        raise argparse.ArgumentTypeError(f"expected one value or 3 comma-separated values "
                                         f"a,b,c, got {text!r}")
    if any(v <= 0 for v in values):
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return values[0] if len(values) == 1 else (values[0], values[1], values[2])


def _gain_values_type():
    """The gain options' type (--wd-hz, --observer-hz, --corrector-hz, --lowpass-hz): any
    count of numbers at parse time, then, after parsing, the SCARA's
    :func:`_positive_triple` (its messages; its value replaces the parsed one) or, with
    ``--arm``, one value or one per joint of the arm, positive
    (:func:`scara_drake.cli.any_arm.check_joint_values`)."""
    parse = _joint_values(_positive_triple)
    parse.__name__ = "positive_triple"
    parse.scara_replace = True  # type: ignore[attr-defined]
    parse.arm_gain = True  # type: ignore[attr-defined]
    return parse


_gain_values = _gain_values_type()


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
    g.add_argument("--wd-hz", type=_gain_values, metavar="A,B,C", default=None,
                   help="PD pole-placement frequencies [Hz] (kp = wd^2, kd = 2 zeta wd)")
    g.add_argument("--observer-hz", type=_gain_values, metavar="A,B,C", default=None,
                   help="observer frequencies [Hz] (observer_corrector)")
    g.add_argument("--corrector-hz", type=_gain_values, metavar="A,B,C", default=None,
                   help="corrector lowpass frequencies [Hz] (observer_corrector)")
    g.add_argument("--lowpass-hz", type=_gain_values, metavar="A,B,C", default=None,
                   help="lowpass frequencies [Hz] (pd_lowpass, final gains, decentralized)")


def _rate_options(p: argparse.ArgumentParser, *, flexible: bool = True) -> None:
    p.add_argument("--sample-rate-hz", type=_frequency, metavar="HZ", default=SERVO_RATE_HZ,
                   help="servo rate [Hz] (1000; the firmware also ran at 4000)")
    p.add_argument("--delay-ms", type=_nonnegative, metavar="MS", default=None,
                   help="computation delay Tc after each sample [ms], below one period "
                        "(default 5/24 ms, App. M)")
    if flexible:
        p.add_argument("--no-flexible", action="store_true",
                       help="leave out the flexible modes of section 2.4")


def _json_epilog(keys: str) -> str:
    return (f"JSON (--json, schema_version {SCHEMA_VERSION}): command, schema_version, "
            f"version, settings, {keys}. Joint angles on the command line are in degrees; "
            "output is SI.")


# =============================================================================== helpers
@contextlib.contextmanager
def _option(name: str, keywords: Mapping[str, str] | None = None) -> Iterator[None]:
    """Turn a library ValueError into a CliError naming the responsible option.

    ``keywords`` {library argument: option} for a call that takes several options: the
    options whose argument names the message mentions (as words, in the message's order)
    are blamed; ``name`` only when it mentions none of them."""
    try:
        yield
    except CliError:
        raise
    except ValueError as err:
        raise CliError(f"{_blamed(str(err), name, keywords or {})}: {err}") from None


def _blamed(message: str, name: str, keywords: Mapping[str, str]) -> str:
    hits = sorted((m.start(), opt) for kw, opt in keywords.items()
                  if (m := re.search(rf"(?<![\w.]){re.escape(kw)}(?!\w)", message)))
    options = list(dict.fromkeys(opt for _, opt in hits))
    return ", ".join(options) if options else name


#: The path options that name inputs; every other FILE / DIR option (and ``--out``) is an
#: output of its command (:func:`_is_output_option`).
INPUT_PATH_DESTS = ("config", "global_config", "data", "arm")
#: The outputs the running command has claimed, ``(option, real path)``, and the folders
#: its output checks found missing (removed again when left empty by a failure); reset by
#: :func:`scara_drake.cli.main` for every command.
_CLAIMED: list[tuple[str, str]] = []
_MISSING_FOLDERS: list[Path] = []


def _is_path_option(action: argparse.Action) -> bool:
    """An option taking a file or folder name: metavar ``FILE...`` / ``DIR...``, or
    ``--out``. One rule for all of them: an empty value is an error (exit 2)."""
    mv = action.metavar if isinstance(action.metavar, str) else ""
    return bool(action.option_strings) and (mv.startswith(("FILE", "DIR"))
                                            or action.dest == "out")


def _is_output_option(action: argparse.Action) -> bool:
    """A path option the command writes (``--csv``, ``--plot``, ``--header``, ...)."""
    return _is_path_option(action) and action.dest not in INPUT_PATH_DESTS


def _reset_outputs() -> None:
    _CLAIMED.clear()
    _MISSING_FOLDERS.clear()


def _claim(option: str, p: Path) -> None:
    """Refuse a second output of one command on the same file (after symlinks and ``..``)."""
    real = os.path.realpath(p)
    for other, path in _CLAIMED:
        if path == real and other != option:
            raise CliError(f"{option}: {str(p)!r} is the same file as the {other} output "
                           f"({path}); give each output its own file")
    _CLAIMED.append((option, real))


def _remove_missing_folders() -> None:
    """After a failure: remove the folders the output checks found missing and the command
    created, if they are still empty (``os.rmdir`` removes nothing else)."""
    for folder in sorted(_MISSING_FOLDERS, key=lambda f: len(f.parts), reverse=True):
        with contextlib.suppress(OSError):
            folder.rmdir()
    _MISSING_FOLDERS.clear()


def _out_file(option: str, path: str, force: bool) -> Path:
    """Check an output file before any work (OutputError -> one line naming the option);
    a second output of the command resolving to the same file is refused."""
    _claim(option, Path(path))
    try:
        return check_output_file(path, force=force, what=option)
    except OutputError as err:
        raise CliError(str(err)) from None


def _out_folder(option: str, path: str, force: bool, writes: Sequence[str]) -> Path:
    """Check an output folder before any work; the folders it would create are noted so
    that a failed command leaves none of them behind empty."""
    _claim(option, Path(path))
    try:
        p = check_output_folder(path, force=force, writes=writes, what=option)
    except OutputError as err:
        raise CliError(str(err)) from None
    missing = Path(os.path.abspath(p))
    while not os.path.lexists(missing) and missing != missing.parent:
        _MISSING_FOLDERS.append(missing)
        missing = missing.parent
    return p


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
        from ..analysis import worst_case_model  # here: the analysis layer only when used

        return worst_case_model(q, error, params=nominal)


def _gains(structure: str, args: argparse.Namespace, base: Any = None):
    """Base gains (--gains, or ``base``: a config file's gains) with the overrides of
    --wd-hz, --observer-hz, ..."""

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
        g = DECENTRALIZED_GAINS if base is None else base
        if given["lowpass-hz"] is not None:

            with _option("--lowpass-hz"):
                g = replace(g, lowpass_hz=given["lowpass-hz"])
        return g
    if base is not None:
        g = base
    elif args.gains == "final":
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



def _gains_label(args: argparse.Namespace) -> str:
    """The text header's name of the gains: the base of ``--gains`` and every override
    given (``report gains, --wd-hz 60,6,5``), so that a header never calls overridden gains
    the report's."""
    extra = []
    for name in ("wd-hz", "observer-hz", "corrector-hz", "lowpass-hz"):
        value = getattr(args, name.replace("-", "_"), None)
        if value is not None:
            extra.append(f"--{name} " + ",".join(f"{float(v):g}" for v in np.atleast_1d(value)))
    return ", ".join([f"{args.gains} gains", *extra])


def _gains_settings(g) -> dict[str, Any]:

    return gains_as_dict(g)


def _write_csv(path: str | Path, cols: Sequence[np.ndarray], header: Sequence[str]) -> Path:
    """``--csv``: the columns side by side under ``header``, written atomically; a CliError
    naming the file when it cannot be written."""
    p = Path(path)
    try:
        with atomic_path(p) as tmp:
            np.savetxt(tmp, np.hstack(cols), delimiter=",", header=",".join(header),
                       comments="", fmt="%.10g")
    except OSError as err:
        raise CliError(f"--csv: cannot write {p}: {err.strerror or err}") from None
    return p


def _write_frf_csv(path: str, f: np.ndarray, G: np.ndarray, names: Sequence[str]) -> Path:
    """``frf --csv``: magnitude [dB] and phase [deg] of every [output, input] of the joints
    ``names`` per frequency."""
    csv_path = Path(path)
    cols, header = [f[:, None]], ["freq_hz"]
    with np.errstate(divide="ignore"):
        mag = 20 * np.log10(np.abs(G))
    for kind, data in (("mag_db", mag), ("phase_deg", np.degrees(np.angle(G)))):
        for o, on in enumerate(names):
            for i, inn in enumerate(names):
                header.append(f"{kind}_out_{on}_in_{inn}")
                cols.append(data[:, o, i][:, None])
    return _write_csv(csv_path, cols, header)
