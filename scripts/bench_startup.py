"""Startup time of ``import scara_drake`` and ``scara-drake --help`` against
``import pydrake.multibody.plant`` (issue 20 item 11: each within 1.5x).

Every measurement is a fresh interpreter (``python -c ...``), run ``--repeat`` times
interleaved (so load on a shared machine hits all three alike); the medians and their
ratios are printed, measured in this one run.  Run from the repository root:
``PYTHONPATH=. python scripts/bench_startup.py``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

CASES = {
    "import pydrake.multibody.plant": ["-c", "import pydrake.multibody.plant"],
    "import scara_drake": ["-c", "import scara_drake"],
    "scara-drake --help": ["-m", "scara_drake.cli", "--help"],
}
BASELINE = "import pydrake.multibody.plant"
LIMIT = 1.5


def _time(args: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, *args], check=True, stdout=subprocess.DEVNULL,
                   env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"})
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=7, help="runs per case (median)")
    a = p.parse_args(argv)
    if a.repeat < 1:
        raise ValueError(f"--repeat must be at least 1, got {a.repeat}")
    for args in CASES.values():      # warm the file cache and the bytecode
        _time(args)
    times: dict[str, list[float]] = {k: [] for k in CASES}
    for _ in range(a.repeat):
        for name, args in CASES.items():
            times[name].append(_time(args))
    base = statistics.median(times[BASELINE])
    ok = True
    for name, ts in times.items():
        med = statistics.median(ts)
        ratio = med / base
        ok &= ratio <= LIMIT or name == BASELINE
        print(f"{name:32s} median {med:6.3f} s over {a.repeat}  ratio {ratio:4.2f}"
              + ("" if name == BASELINE else f"  (limit {LIMIT})"))
    print("all within the limit" if ok else "OVER THE LIMIT")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
