"""Reproduce the report's worst-case decoupling tables (App. G, Tables G.1-G.3) side by side,
plus the margin map and decoupling-loss error levels (see scara_drake.studies)."""

from __future__ import annotations

import argparse
import time

import numpy as np

from scara_drake import studies


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--map-points", type=int, default=13, help="elbow x wrist grid size")
    args = ap.parse_args()
    t0 = time.perf_counter()
    for study in studies.tables_g():
        print(study.format(), end="\n\n")
    beyond = studies.decoupling_beyond_the_report(n=args.map_points)
    worst, q2, q3 = beyond["map"].worst()
    print(f"Margin map, 7 %: worst {worst:.2f} dB at q2 = {q2:.2f}, q3 = {q3:.2f} rad; "
          f"median {np.median(beyond['map'].margins_db):.2f} dB")
    for name, e in beyond["loss_error"].items():
        print(f"decoupling lost above {100 * e:.1f} % error at {name}")
    print(f"total {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
