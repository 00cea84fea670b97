"""The CLI's argparse classes and its top-level parser: standard library only, so that
``scara-drake --help`` prints without importing the library (:mod:`scara_drake.cli`)."""

from __future__ import annotations

import argparse
import re
import sys
from typing import Any

from .. import __version__

__all__ = ["EXIT_USAGE", "top_parser"]

#: Exit code of bad input or an output that cannot be written.
EXIT_USAGE = 2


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


def top_parser() -> argparse.ArgumentParser:
    """The top-level parser without its commands: prog, description, ``--version`` and
    ``--config``."""
    parser = _Parser(
        prog="scara-drake",
        description="Model, simulate and analyse the direct-drive SCARA of the report "
                    "'MIMO Controller Design for a SCARA Robot'.",
        epilog="Run 'scara-drake <command> --help' for a command's options.",
    )
    parser.add_argument("--version", action="version", version=f"scara-drake {__version__}")
    parser.add_argument("--config", dest="global_config", metavar="FILE", default=None,
                        help="configuration file for the command (as <command> --config)")
    return parser
