"""Check the report's 3-D replay as a reader sees it (issue 20 item 10; not run by CI).

Writes ``replay_motion_7.html`` (the report's replay section alone), takes screenshots in
headless Chromium at several virtual times and prints, per pair, the fraction of pixels
that differ (the arm moves: > 0.2 %), and the fraction of the width the arm's pixels
span.  Needs ``chromium`` on PATH (``apt-get install -y chromium``).  Run from the
repository root: ``PYTHONPATH=. python scripts/check_replay.py [--out DIR]``.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from scara_drake import report
from scara_drake.parameters import ScaraParameters


def screenshot(html: Path, png: Path, budget_ms: int) -> np.ndarray:
    from PIL import Image

    subprocess.run(["chromium", "--headless", "--no-sandbox", "--disable-gpu",
                    "--disable-background-networking", "--disable-component-update",
                    "--disable-sync", "--no-first-run",
                    f"--user-data-dir={tempfile.mkdtemp()}", f"--screenshot={png}",
                    "--window-size=1400,1000", f"--virtual-time-budget={budget_ms}",
                    html.resolve().as_uri()], check=True, capture_output=True, timeout=300)
    return np.asarray(Image.open(png).convert("RGB")).astype(int)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=None, help="folder for the replay and screenshots")
    p.add_argument("--times-ms", default="200,900,1600", help="virtual times [ms]")
    a = p.parse_args(argv)
    if shutil.which("chromium") is None:
        print("chromium is not on PATH", file=sys.stderr)
        return 2
    out = Path(a.out or tempfile.mkdtemp(prefix="replay_"))
    w = report.ReportWriter(out, quick=True, echo=lambda s: None)
    report.section_replay(w, ScaraParameters.nominal())
    html = out / "replay_motion_7.html"
    times = [int(t) for t in a.times_ms.split(",")]
    shots = {t: screenshot(html, out / f"replay_{t}ms.png", t) for t in times}
    ok = True
    for t0, t1 in zip(times, times[1:], strict=False):
        diff = float((np.abs(shots[t0] - shots[t1]).sum(axis=-1) > 30).mean())
        ok &= diff > 0.002
        print(f"{t0} ms vs {t1} ms: {100 * diff:.2f} % of the pixels differ")
    print(f"screenshots in {out}")
    print("the replay moves" if ok else "FRAMES IDENTICAL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
