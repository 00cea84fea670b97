"""Command-line interface: ``scara-drake <subcommand>``.

Bad values give one line naming the option on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence


class CliError(Exception):
    """A user error: printed as one line, exit code 2."""


def _cmd_report(args: argparse.Namespace) -> int:
    from .report import run_report

    run_report(args.out, quick=args.quick)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="scara-drake",
        description="Model, simulate and analyse the direct-drive SCARA of the report "
                    "'MIMO Controller Design for a SCARA Robot'.",
    )
    sub = parser.add_subparsers(dest="command", metavar="<command>")
    sub.required = True
    rep = sub.add_parser("report", help="reproduce the report's tables and figures",
                         description="Reproduce the report into an output folder.")
    rep.add_argument("--out", default="scara_drake_report",
                     help="output folder (default: %(default)s)")
    rep.add_argument("--quick", action="store_true", help="coarser grids, fewer motions")
    rep.set_defaults(func=_cmd_report)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (CliError, ValueError, FileNotFoundError) as err:
        print(f"scara-drake {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
