"""Benchmark: the time-domain worst case over App. G's 512 corners, batched, against ONE
Drake simulation of the same motion (issue 24, goal 1: at most 20 single simulations).

Measured in the same run: the wall time of one ``simulate(build_closed_loop(...,
fused=True))`` of the motion with a corner's model (build included, the median of
``--repeat`` runs), the wall time of ``scara_drake.batched.simulate_corners`` over all 512
corners of a 7 % error, their ratio (goal <= 20) and the process's peak memory (goal < 1
GiB). ``--check N`` also runs N corners (evenly spread) on the Drake diagram and prints the
largest difference of their max errors [encoder counts] and whether status, joint and time
agree.

    PYTHONPATH=. python scripts/bench_time_domain_worst_case.py [--motion 1] [--check 8]
"""

from __future__ import annotations

import argparse
import math
import resource
import statistics
import time

import numpy as np

from scara_drake.analysis.decoupling import corner_signs
from scara_drake.batched import simulate_corners
from scara_drake.constants import COUNTS_PER_RAD
from scara_drake.diagrams import build_closed_loop
from scara_drake.parameters import ScaraParameters
from scara_drake.simulation import simulate


def _single(motion: int, model: ScaraParameters) -> tuple[float, object]:
    t0 = time.perf_counter()
    r = simulate(build_closed_loop(outer_loop="observer_corrector", motion=motion,
                                   model_params=model, fused=True))
    return time.perf_counter() - t0, r


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--motion", type=int, default=1)
    ap.add_argument("--error", type=float, default=0.07)
    ap.add_argument("--repeat", type=int, default=3, help="single runs timed (median)")
    ap.add_argument("--check", type=int, default=0, help="corners checked against Drake")
    args = ap.parse_args(argv)
    plant = ScaraParameters.nominal()
    signs = corner_signs()
    single = statistics.median(_single(args.motion, plant.perturbed(args.error, signs[k]))[0]
                               for k in range(args.repeat))
    t0 = time.perf_counter()
    runs = simulate_corners(args.motion, signs, error=args.error, plant_params=plant)
    batched = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0   # KiB -> MiB
    stopped = sum(r != "completed" for r in runs.reason)
    print(f"motion {args.motion}, {len(runs)} corners of a {args.error:g} model error "
          f"({stopped} safety-stopped, {int(runs.via_drake.sum())} rerun on Drake)")
    print(f"single simulation (build + simulate, median of {args.repeat}): {single:.3f} s")
    print(f"batched {len(runs)} corners: {batched:.3f} s")
    print(f"ratio: {batched / single:.2f} single simulations (goal <= 20)")
    print(f"peak memory: {peak:.0f} MiB (goal < 1024)")
    if args.check > 0:
        worst, same = 0.0, True
        for k in np.linspace(0, len(signs) - 1, args.check).round().astype(int):
            _, r = _single(args.motion, plant.perturbed(args.error, signs[k]))
            e = np.max(np.abs(r.error), axis=0)
            worst = max(worst, float(np.max(np.abs(runs.max_error_rad[k] - e))) * COUNTS_PER_RAD)
            same &= runs.run(k)[1:] == (r.status.reason, r.status.joint, r.status.time)
        print(f"check against Drake ({args.check} corners): max error difference "
              f"{worst:.3g} counts, status/joint/time {'equal' if same else 'DIFFER'}")
    if not math.isfinite(batched):
        raise SystemExit(1)


if __name__ == "__main__":
    main()
