"""Reading TOML and YAML data files: the one reader of ``--config`` files and
:meth:`scara_drake.loop_config.LoopConfig.from_file`.

TOML is read with :mod:`tomllib` (any suffix but ``.yaml``/``.yml``); YAML needs PyYAML.
Errors are one line naming the file: not UTF-8 (with the byte and line), invalid TOML or
YAML (the parser's message on one line), PyYAML missing (:class:`ConfigError`).
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

__all__ = ["ConfigError", "read_data_file"]


class ConfigError(ValueError):
    """A configuration file that cannot be used; the message names the file and key."""


def _not_utf8(path: Path, err: UnicodeDecodeError) -> ConfigError:
    bad = err.object[err.start:err.start + 1]
    line = err.object[:err.start].count(b"\n") + 1
    return ConfigError(f"{path}: not UTF-8 text (byte 0x{bad.hex()} on line {line}); save the "
                       "file as UTF-8 (TOML and our YAML are read as UTF-8)")


def read_data_file(path: str | Path) -> Any:
    """The data of a TOML or YAML file (an empty YAML file is ``{}``).

    Raises FileNotFoundError for a missing file and :class:`ConfigError` otherwise.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"configuration file not found: {p}")
    try:
        return _parse(p)
    except UnicodeDecodeError as err:    # a ValueError: also raised inside the parsers
        raise _not_utf8(p, err) from None


def _parse(path: Path) -> Any:
    suffix = path.suffix.lower()
    if suffix in (".yaml", ".yml"):
        try:
            import yaml
        except ImportError:
            raise ConfigError(f"{path}: YAML configuration needs PyYAML (pip install pyyaml); "
                              "or write the file as TOML") from None
        try:
            with path.open("r", encoding="utf-8") as fh:
                data = yaml.safe_load(fh)
        except yaml.YAMLError as err:
            msg = " ".join(str(err).split())
            raise ConfigError(f"{path}: invalid YAML: {msg}") from None
        return {} if data is None else data
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: invalid TOML: {err}") from None
