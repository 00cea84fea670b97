"""The ``report`` command: reproduce the report's tables and figures into an output folder
(:func:`scara_drake.report.run_report`)."""

from __future__ import annotations

import argparse
import sys

from ..report import REPORT_WRITES, run_report
from .shared import _force_option, _out_folder


def _add_report_parser(sub) -> argparse.ArgumentParser:
    """``report``: the report's tables and figures into ``--out``."""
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
    return p


def _cmd_report(args: argparse.Namespace) -> int:
    """Progress lines on stderr; the report's text on stdout only on a terminal, else a
    short summary and the output path."""
    out = _out_folder("--out", args.out, args.force, REPORT_WRITES)
    tty = sys.stdout.isatty()
    w = run_report(out, quick=args.quick, force=args.force, echo=print if tty else None)
    print(f"{'quick ' if args.quick else ''}report: {len(w.files)} files in {w.out_dir.resolve()}"
          f" ({w.out_dir.resolve() / 'report.html'}), {w.elapsed_s:.1f} s, peak memory "
          f"{w.peak_memory_mib:.0f} MiB")
    for t in sorted(w.timings, key=lambda t: -t.wall_s)[:3]:
        print(f"  slowest: {t.name} {t.wall_s:.1f} s (CPU {t.cpu_s:.1f} s)")
    return 0
