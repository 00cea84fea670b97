"""The App. G worst case for any arm (issue 23): the PUMA 560's 2^18 corners beside the SCARA's 512.

Runs :func:`scara_drake.arm.decoupling.arm_worst_case_decoupling` (7 % error, 10 Hz) for the
six-axis PUMA 560 (``sdf/puma560.urdf``: 18 uncertain parameters, mass, inertia about the
joint axis and COM offset per link) at the toolbox's nominal configuration
qn = [0, pi/4, pi, 0, pi/4, 0], and for the SCARA (``sdf/scara.sdf``, its three revolute
joints, 9 parameters) at the extended configuration [pi, pi, pi]; each best of
``--repeats`` after one warm-up (the first call builds the AutoDiff plant). Goal: the
PUMA under 2 s (issue 23). Prints one line per arm and, with ``--json``, a JSON object.

    PYTHONPATH=. python scripts/bench_arm.py [--repeats 3] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time

import numpy as np

from scara_drake.arm import load_arm
from scara_drake.arm.decoupling import arm_worst_case_decoupling
from scara_drake.parameters import REVOLUTE_JOINTS, default_sdf_path

PUMA_QN = (0.0, math.pi / 4, math.pi, 0.0, math.pi / 4, 0.0)
SCARA_EXTENDED = (math.pi, math.pi, math.pi)
GOAL_S = 2.0


def _time(arm, q, error: float, repeats: int) -> tuple[float, float, object]:
    """Best wall-clock and best process-CPU seconds (the CPU figure is what a loaded shared
    machine does not inflate) of ``repeats`` runs after a warm-up."""
    result = arm_worst_case_decoupling(arm, error, q)          # warm-up
    best, best_cpu = math.inf, math.inf
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        result = arm_worst_case_decoupling(arm, error, q)
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    return best, best_cpu, result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--error", type=float, default=0.07)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    root = default_sdf_path().parent
    arms = {
        "puma560": (load_arm(root / "puma560.urdf"), PUMA_QN),
        "scara": (load_arm(default_sdf_path(), joints=REVOLUTE_JOINTS), SCARA_EXTENDED),
    }
    out = {}
    for name, (arm, q) in arms.items():
        seconds, cpu, res = _time(arm, np.array(q), args.error, args.repeats)
        out[name] = {"corners": res.n_corners, "seconds": seconds, "cpu_seconds": cpu,
                     "corners_per_s": res.n_corners / seconds, "margin_db": res.margin_db,
                     "per_input_margin_db": res.per_input_margin_db.tolist()}
        print(f"{name:8s} {res.n_corners:7d} corners  {seconds:7.3f} s (cpu {cpu:6.3f} s)  "
              f"({res.n_corners / seconds:9.0f} corners/s)  worst margin "
              f"{res.margin_db:7.3f} dB")
    verdict = "met" if out["puma560"]["seconds"] < GOAL_S else "missed"
    print(f"goal: PUMA 560 under {GOAL_S:g} s wall clock -- {verdict} "
          f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    if args.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
