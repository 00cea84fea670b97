"""Deterministic speed benchmark: CPU instructions per simulated second (valgrind callgrind).

Wall-clock figures on a shared two-core machine scatter by +/-15 %; instruction counts do
not (the same total whatever else runs), so this is the figure to compare before and after
a change on the simulation path. For each mode (fused outer loop, named blocks) it builds
the observer-corrector loop on motion 7, simulates 10 ms untimed, then counts only the
next ``--seconds`` of simulation (callgrind's instrumentation switched on and off around
``AdvanceTo`` with ``callgrind_control``). Needs valgrind (apt-get install valgrind); each
mode takes about a minute.

    python scripts/bench_instructions.py [--seconds 0.5] [--modes fused,blocks]
    python scripts/bench_instructions.py --other /tmp/before     # and a second checkout

Prints ``instructions_per_sim_second_<mode>: N`` (millions); with ``--other`` (another
checkout, e.g. a ``git worktree`` of an older commit) also that checkout's figure and
``instruction_ratio_<mode>: r`` (this / other: below 1 is cheaper). Measured on this project
before / after the layered restructuring (every box a named sub-diagram): fused 331 / 369
M/s (+11.6 %), blocks 479 / 492 M/s (+2.8 %); with the single-leaf boxes as leaves (planner,
flexible) and the loop's quantiser without its counts port, in one run against the
pre-restructuring checkout: fused 346.7 / 330.3 (1.050), blocks 475.9 / 478.5 (0.994); with
the DAC's rounding and the fused decoupler's state without Multiplexers and the logger
reading the fused loop's whole output: fused 326.3 / 330.5 (0.987), blocks 469.3 / 478.6
(0.981).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

TARGET = r'''
import os, sys, time
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from scara_drake import build_closed_loop
mode, seconds, flag = sys.argv[1], float(sys.argv[2]), sys.argv[3]
cl = build_closed_loop(outer_loop="observer_corrector", motion=7, fused=(mode == "fused"))
sim = Simulator(cl.diagram, cl.create_context())
ResetIntegratorFromFlags(sim, "runge_kutta2", cl.period)
sim.Initialize()
sim.AdvanceTo(0.01)
def handshake(name):
    open(flag + name, "w").close()
    while not os.path.exists(flag + name + ".ack"):
        time.sleep(0.05)
handshake(".ready")
sim.AdvanceTo(0.01 + seconds)
handshake(".done")
'''


def _wait(path: Path, proc: subprocess.Popen, timeout: float = 1800.0) -> None:
    t0 = time.monotonic()
    while not path.exists():
        if proc.poll() is not None:
            raise RuntimeError(f"the benchmark process ended early (exit {proc.returncode}): "
                               + (path.parent / "valgrind.log").read_text()[-2000:])
        if time.monotonic() - t0 > timeout:
            raise TimeoutError(f"no {path.name} after {timeout:.0f} s")
        time.sleep(0.2)


def count(mode: str, seconds: float, checkout: Path | None = None) -> int:
    """Instructions executed while simulating ``seconds`` of the loop in ``mode``, with
    scara_drake imported from ``checkout`` (this one when None)."""
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        script, flag, out = d / "target.py", str(d / "flag"), d / "callgrind.out"
        script.write_text(TARGET)
        proc = subprocess.Popen(
            ["valgrind", "--tool=callgrind", "--instr-atstart=no",
             f"--callgrind-out-file={out}", sys.executable, str(script), mode, str(seconds),
             flag], stdout=subprocess.DEVNULL, stderr=open(d / "valgrind.log", "w"),
            env=dict(os.environ, PYTHONPATH=str(checkout or ROOT)))
        for name, action in ((".ready", "-i on"), (".done", "-i off")):
            _wait(Path(flag + name), proc)
            subprocess.run(["callgrind_control", *action.split(), str(proc.pid)],
                           check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            if name == ".done":
                subprocess.run(["callgrind_control", "-d", str(proc.pid)], check=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            Path(flag + name + ".ack").touch()
        proc.wait()
        totals = [int(line.split()[1]) for f in d.glob("callgrind.out*")
                  for line in f.read_text().splitlines() if line.startswith("totals:")]
        if not totals:
            raise RuntimeError("callgrind wrote no totals")
        return max(totals)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=0.5, help="simulated seconds counted")
    ap.add_argument("--modes", default="fused,blocks")
    ap.add_argument("--other", type=Path, default=None,
                    help="another checkout to count in the same run")
    args = ap.parse_args()
    if args.other is not None and not (args.other / "scara_drake" / "__init__.py").is_file():
        sys.exit(f"bench_instructions: {args.other} has no scara_drake package")
    if shutil.which("valgrind") is None or shutil.which("callgrind_control") is None:
        sys.exit("valgrind is needed (apt-get install valgrind)")
    for mode in args.modes.split(","):
        n = count(mode, args.seconds)
        print(f"instructions_per_sim_second_{mode}: {n / args.seconds / 1e6:.1f}",
              flush=True)
        if args.other is not None:
            m = count(mode, args.seconds, args.other)
            print(f"instructions_per_sim_second_{mode}_other: {m / args.seconds / 1e6:.1f}")
            print(f"instruction_ratio_{mode}: {n / m:.3f}", flush=True)


if __name__ == "__main__":
    main()
