"""Configuration files for the command line: ``scara-drake <command> --config FILE``.

A file holds one table per subcommand; its keys are the subcommand's option names, with
dashes or underscores (``sample-rate-hz`` or ``sample_rate_hz``), and values in the units
of the option (the same strings the command line takes, or TOML/YAML numbers, booleans
and arrays). Flags given on the command line override the file. Example (TOML)::

    [simulate]
    outer-loop = "pd"
    motion = 3
    model-error = 0.07
    wd-hz = [3.2, 1.3, 4.0]        # or "3.2,1.3,4.0"
    no-flexible = true             # or: flexible = false (a --no-X flag is also X)

    [frf]
    q = [180, 180, 180]            # degrees, as on the command line

    [loops]
    q = [[0, 0, 0], [180, 180, 180]]   # a repeatable option takes a list

(``model-error = 0.07`` is the App. G error, :data:`scara_drake.constants.APP_G_ERROR`,
written out here as a file would hold it.)

``simulate --config FILE`` also reads a :class:`scara_drake.LoopConfig` file (the data of
``LoopConfig.to_toml()`` / ``to_yaml()``: ``outer_loop``, ``motion``, ... at the top level,
the tables ``[hardware]``, ``[inner]``, ``[actuators]``, ``[vertical]``), read by
:meth:`LoopConfig.from_dict` (one line naming a bad key); the flags given replace its
values at their dotted names (:mod:`scara_drake.cli.options`). The two forms are told
apart by the top level (:func:`is_loop_config`): a file whose top-level keys are all
subcommand names is the per-command form; a key of LoopConfig that is not a subcommand
(``outer_loop``, ``motion``, ``hardware``, ``inner``, ...) makes it a LoopConfig file.
``vertical`` is both (the subcommand and LoopConfig's table): a file whose only LoopConfig
key is ``[vertical]`` is a LoopConfig file when that table holds LoopConfig's vertical
keys (``mode``, ``position_m``, ``gains``), the ``vertical`` command's options otherwise.
The other commands refuse a LoopConfig file with one line.

TOML is read with :mod:`tomllib` (any suffix but ``.yaml``/``.yml``); YAML needs PyYAML.
Every value is converted and checked by the same function as on the command line;
unknown sections and keys are errors naming them (:class:`ConfigError`).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from .datafile import ConfigError, read_data_file
from .loop_config import LoopConfig, VerticalConfig

__all__ = ["ConfigError", "load_config", "config_defaults", "is_loop_config",
           "normalize_key"]

#: The top-level keys of a LoopConfig file, and the keys of its [vertical] table.
_LOOP_KEYS = frozenset(f.name for f in dataclasses.fields(LoopConfig))
#: LoopConfig's vertical keys that tell a LoopConfig file; ``error_bound_m`` is also the
#: ``vertical`` command's option (the same bound of the same stage), so alone it does not.
_VERTICAL_KEYS = frozenset(f.name for f in dataclasses.fields(VerticalConfig)) \
    - {"error_bound_m"}


def normalize_key(key: str) -> str:
    """``sample-rate-hz`` and ``sample_rate_hz`` are the same key."""
    return str(key).strip().lstrip("-").replace("-", "_")


def is_loop_config(data: Any) -> bool:
    """Whether a file's data is a :class:`~scara_drake.LoopConfig` (module docstring): a
    top-level key of LoopConfig other than ``vertical``, or a ``vertical`` table holding
    LoopConfig's vertical keys."""
    if not isinstance(data, Mapping):
        return False
    keys = {str(k) for k in data}
    if keys & (_LOOP_KEYS - {"vertical"}):
        return True
    vertical = data.get("vertical")
    return isinstance(vertical, Mapping) and any(str(k) in _VERTICAL_KEYS for k in vertical)


def load_config(path: str | Path, commands: Iterable[str] | None = None, *,
                loop_config: bool = False) -> dict[str, dict[str, Any]]:
    """Read a configuration file: ``{command: {key: value}}`` (keys as written).

    ``commands``: the valid section names (subcommands); another section is an error.
    A LoopConfig file (:func:`is_loop_config`) gives ``{}`` when ``loop_config`` (the
    command reads it itself: ``simulate``), else a ConfigError saying so.
    Raises FileNotFoundError for a missing file and :class:`ConfigError` otherwise.
    """
    p = Path(path)
    data = read_data_file(p)
    if is_loop_config(data):
        if loop_config:
            return {}
        raise ConfigError(f"{p}: a LoopConfig file (outer_loop, motion, [hardware], ... at "
                          "the top) is read by simulate only; this command takes a table of "
                          "its options, e.g. [frf]")
    if not isinstance(data, Mapping):
        raise ConfigError(f"{p}: the file must hold one table per subcommand, e.g. [simulate]")
    valid = None if commands is None else list(commands)
    out: dict[str, dict[str, Any]] = {}
    for section, table in data.items():
        if not isinstance(table, Mapping):
            raise ConfigError(f"{p}: top-level key '{section}' must be a table of options "
                              "per subcommand, e.g. [simulate]")
        if valid is not None and section not in valid:
            raise ConfigError(f"{p}: unknown section [{section}] (valid: {', '.join(valid)})")
        seen: set[str] = set()
        for key in table:
            nk = normalize_key(key)
            if nk in seen:
                raise ConfigError(f"{p}: [{section}] {key}: given twice (dashes and "
                                  "underscores are the same key)")
            seen.add(nk)
        out[str(section)] = dict(table)
    return out


# ------------------------------------------------------------------ conversion to options
_SKIP_DESTS = {"help", "version", "config", "func", "command"}


def _option_index(parser: argparse.ArgumentParser) -> dict[str, tuple[argparse.Action, str]]:
    """Key -> (action, how it matched: "option", "dest" or "negated") for ``parser``.

    A flag ``--no-X`` is also reachable as ``X`` with the opposite boolean.
    """
    index: dict[str, tuple[argparse.Action, str]] = {}
    negated: dict[str, tuple[argparse.Action, str]] = {}
    for action in parser._actions:
        if not action.option_strings or action.dest in _SKIP_DESTS:
            continue
        for opt in action.option_strings:
            if opt.startswith("--"):
                index[normalize_key(opt)] = (action, "option")
                if opt.startswith("--no-") and action.nargs == 0:
                    negated[normalize_key(opt[5:])] = (action, "negated")
        index.setdefault(normalize_key(action.dest), (action, "dest"))
    for key, value in negated.items():
        index.setdefault(key, value)
    return index


def _as_text(value: Any, where: str) -> str:
    """A TOML/YAML scalar or flat array as the string the command line would take."""
    if isinstance(value, bool):
        raise ConfigError(f"{where}: expected a value, got the boolean {value!r}")
    if isinstance(value, int | float):
        if isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"{where}: must be finite, got {value!r}")
        return repr(value)
    if isinstance(value, str):
        return value
    if isinstance(value, list | tuple):
        if any(isinstance(v, list | tuple | dict) for v in value):
            raise ConfigError(f"{where}: expected numbers, got a nested list {value!r}")
        return ",".join(_as_text(v, where) for v in value)
    raise ConfigError(f"{where}: unsupported value {value!r}")


def _convert(action: argparse.Action, text: str, where: str) -> Any:
    conv = action.type if callable(action.type) else (lambda s: s)
    try:
        value = conv(text)
    except (argparse.ArgumentTypeError, ValueError, TypeError) as err:
        raise ConfigError(f"{where}: {err}") from None
    if action.choices is not None and value not in action.choices:
        choices = ", ".join(repr(c) for c in action.choices)
        raise ConfigError(f"{where}: invalid choice {value!r} (choose from {choices})")
    return value


def _is_flag(action: argparse.Action) -> bool:
    return action.nargs == 0


def config_defaults(parser: argparse.ArgumentParser, table: Mapping[str, Any], *,
                    section: str, source: str) -> dict[str, Any]:
    """Convert a section's keys into ``{dest: value}`` defaults for ``parser``.

    Flags (``store_true`` / ``store_false``) take booleans: by option name (``no-flexible =
    true``) the flag is set when true; a ``--no-X`` flag also answers to ``X`` with the
    opposite value (``flexible = false``). Options with ``nargs`` take arrays; repeatable
    (append) options a list of values. Raises :class:`ConfigError` naming ``source``,
    ``[section]`` and the key.
    """
    index = _option_index(parser)
    out: dict[str, Any] = {}
    for key, value in table.items():
        where = f"{source}: [{section}] {key}"
        nk = normalize_key(key)
        if nk not in index:
            valid = sorted({normalize_key(a.option_strings[-1]).replace("_", "-")
                            for a, _ in index.values()})
            raise ConfigError(f"{source}: unknown key '{key}' in [{section}] "
                              f"(valid: {', '.join(valid)})")
        action, how = index[nk]
        if action.dest in out:
            raise ConfigError(f"{where}: sets the same option as another key")
        if _is_flag(action):
            if not isinstance(value, bool):
                raise ConfigError(f"{where}: expected true or false, got {value!r}")
            if how == "dest":
                out[action.dest] = value
            else:
                on = value if how == "option" else not value
                out[action.dest] = action.const if on else action.default
            continue
        appends = isinstance(action, argparse._AppendAction)
        nargs = action.nargs
        if appends or nargs in ("+", "*") or isinstance(nargs, int):
            items = list(value) if isinstance(value, list | tuple) else [value]
            # a flat list of numbers for a repeatable triple means ONE item
            if appends and items and not any(isinstance(v, list | tuple) for v in items) \
                    and not all(isinstance(v, str) for v in items):
                items = [items]
            if isinstance(nargs, int) and nargs > 0 and len(items) != nargs:
                raise ConfigError(f"{where}: expected {nargs} values, got {len(items)}")
            if nargs == "+" and not items:
                raise ConfigError(f"{where}: expected at least one value")
            values = [_convert(action, _as_text(v, where), where) for v in items]
            out[action.dest] = values
            continue
        out[action.dest] = _convert(action, _as_text(value, where), where)
    return out
