"""Same machine, same run: the real-time factor of this checkout against another one.

Wall-clock figures on a shared two-core machine drift with the load by +/-15 % within
minutes, so a speed claim compares two versions interleaved in the same run: each round
runs the full observer-corrector loop on motion 7 (flexible modes, quantiser, delay, DAC;
``simulate()``, best of ``--repeats``) once in a fresh process per checkout, alternating
which goes first, and the ratio of the medians is the figure to quote::

    git worktree add /tmp/before <commit>
    python scripts/bench_compare.py /tmp/before --rounds 6

Prints per round ``<label> fused <x> blocks <x>`` and then ``speedup_fused: r`` and
``speedup_blocks: r`` (this checkout's median real-time factor over the other one's; above
1 is faster). For deterministic figures see ``bench_instructions.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

PROBE = r'''
import json, sys
import scara_drake as sd
repeats, motion = int(sys.argv[1]), int(sys.argv[2])
out = {"file": sd.__file__}
for fused in (True, False):
    cl = sd.build_closed_loop(outer_loop="observer_corrector", motion=motion, fused=fused)
    d = cl.motion.t_end + 1.0
    sd.simulate(cl, d)
    out["fused" if fused else "blocks"] = d / min(sd.simulate(cl, d).wall_time_s
                                                  for _ in range(repeats))
print(json.dumps(out))
'''


def run_once(checkout: Path, repeats: int, motion: int) -> dict:
    """Real-time factors of one fresh process importing scara_drake from ``checkout``."""
    env = dict(os.environ, PYTHONPATH=str(checkout))
    proc = subprocess.run([sys.executable, "-c", PROBE, str(repeats), str(motion)],
                          env=env, capture_output=True, text=True, cwd=checkout)
    if proc.returncode != 0:
        raise RuntimeError(f"benchmark in {checkout} failed:\n{proc.stderr[-2000:]}")
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    if not Path(out["file"]).resolve().is_relative_to(checkout.resolve()):
        raise RuntimeError(f"{checkout} imported scara_drake from {out['file']}: check "
                           "that the checkout has a scara_drake/ package")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("other", type=Path, help="the checkout to compare with (a worktree)")
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--repeats", type=int, default=5, help="best of N runs per process")
    ap.add_argument("--motion", type=int, default=7)
    args = ap.parse_args()
    if not (args.other / "scara_drake" / "__init__.py").is_file():
        sys.exit(f"bench_compare: {args.other} has no scara_drake package")
    if args.rounds < 1 or args.repeats < 1:
        sys.exit("bench_compare: --rounds and --repeats must be at least 1")
    sides = {"this": ROOT, "other": args.other}
    results: dict[str, list[dict]] = {k: [] for k in sides}
    for r in range(args.rounds):
        order = list(sides) if r % 2 == 0 else list(sides)[::-1]
        for label in order:
            out = run_once(sides[label], args.repeats, args.motion)
            results[label].append(out)
            print(f"round {r + 1} {label:5s} fused {out['fused']:6.2f} "
                  f"blocks {out['blocks']:6.2f}", flush=True)
    for mode in ("fused", "blocks"):
        med = {k: statistics.median(o[mode] for o in v) for k, v in results.items()}
        print(f"median_{mode}: this {med['this']:.2f} other {med['other']:.2f}")
        print(f"speedup_{mode}: {med['this'] / med['other']:.3f}")


if __name__ == "__main__":
    main()
