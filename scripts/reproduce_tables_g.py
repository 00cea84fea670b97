"""Reproduce the report's worst-case decoupling tables (App. G, Tables G.1-G.3) side by side.

Velocity amplitudes [dB] at 10 Hz of the decoupled plant at the worst of the 512 sign
corners of the model error (the report's notation: ``Gij`` = input i to output j; perfect
decoupling gives -36 dB). "margin" = min_j |G_ii| / |G_ji| [dB] of the input column.
Differences are expected: our parameters are Table K.4's with R3 = 0.25 m, the report's
numbers come from open-loop simulated identification with encoder quantisation.

Also printed (beyond the report): App. B's coupling without decoupler, the interior search
(is a point inside the error box worse than the worst corner?), the error level at which
the worst-case margin reaches 0 dB per configuration, and a margin map over elbow x wrist.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from scara_drake import ScaraParameters
from scara_drake.analysis import decoupling as dec

EXT = dec.REPORT_CONFIGURATIONS["extended [pi pi pi]"]


def _fmt(values) -> str:
    return " ".join(f"{v:7.1f}" for v in values)


def _report_margin(col, i) -> float:
    return col[i] - max(v for j, v in enumerate(col) if j != i)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--serial", action="store_true", help="run in this process only")
    ap.add_argument("--map-points", type=int, default=13, help="elbow x wrist grid size")
    args = ap.parse_args()
    ex = "serial" if args.serial else None
    nominal = ScaraParameters.nominal()
    t_start = time.perf_counter()

    G = dec.coupled_frf(EXT, [10.0])[0]
    print("App. B / Fig. 2.2 (no decoupler, extended): |q2/q1| for tau1 = "
          f"{20 * math.log10(abs(G[1, 0]) / abs(G[0, 0])):.1f} dB (report: ~6 dB, 'twice')")

    print("\nTable G.1: input to shoulder, worst case, velocity dB at 10 Hz")
    print(f"{'error':>6} {'configuration':22s} {'report G11 G12 G13':>24} | "
          f"{'ours G11 G12 G13':>24} | margin report/ours | interior - corner [dB]")
    for (err, name), rep in dec.REPORT_TABLE_G1.items():
        r = dec.worst_case_decoupling(err, dec.REPORT_CONFIGURATIONS[name], input_joint=0,
                                      executor=ex, progress=False)
        ours = [r.velocity_gains_db[j, 0] for j in range(3)]
        print(f"{100 * err:5.0f}% {name:22s} {_fmt(rep)} | {_fmt(ours)} | "
              f"{_report_margin(rep, 0):6.1f} {r.margin_db:6.1f}    | "
              f"{r.interior_margin_db - r.margin_db:+.4f} (worse: {r.interior_worse})")

    print("\nTable G.2: extended, 7 %, worst case per input")
    for i in (1, 2):
        rep = dec.REPORT_TABLE_G2[i]
        r = dec.worst_case_decoupling(0.07, EXT, input_joint=i, executor=ex, progress=False)
        ours = [r.velocity_gains_db[j, i] for j in range(3)]
        labels = " ".join(f"G{i + 1}{j + 1}" for j in range(3))
        print(f"  input {i + 1} ({labels}): report {_fmt(rep)} (margin "
              f"{_report_margin(rep, i):5.1f}) | ours {_fmt(ours)} (margin {r.margin_db:5.1f})")

    print(f"\nTable G.3: payload unknown to the decoupler at Lp = "
          f"{dec.DEFAULT_PAYLOAD_DISTANCE} m, 5 % error, extended, worst case per input")
    plant = nominal.with_payload(0.5, dec.DEFAULT_PAYLOAD_DISTANCE)
    for i in range(3):
        rep = dec.REPORT_TABLE_G3[i]
        r = dec.worst_case_decoupling(0.05, EXT, params=plant, model_params=nominal,
                                      input_joint=i, executor=ex, check_interior=False,
                                      progress=False)
        ours = [r.velocity_gains_db[j, i] for j in range(3)]
        print(f"  0.5 kg, input {i + 1}: report {_fmt(rep)} (margin "
              f"{_report_margin(rep, i):5.1f}) | ours {_fmt(ours)} (margin {r.margin_db:5.1f})")
    for mp, rep in ((0.0, None), (0.1, 2.0), (0.5, 0.0)):
        plant = nominal.with_payload(mp, dec.DEFAULT_PAYLOAD_DISTANCE)
        r = dec.worst_case_decoupling(0.05, EXT, params=plant, model_params=nominal,
                                      executor=ex, check_interior=False, progress=False)
        rs = "  -" if rep is None else f"{rep:4.1f}"
        print(f"  payload {mp:.1f} kg, all inputs: worst margin report {rs} dB | ours "
              f"{r.margin_db:5.1f} dB")

    print("\nDecoupling-loss error (worst-case corner margin = 0 dB at 10 Hz)")
    for name, q in dec.REPORT_CONFIGURATIONS.items():
        e0 = dec.decoupling_loss_error(q, input_joint=0, executor=ex, progress=False)
        ea = dec.decoupling_loss_error(q, executor=ex, progress=False)
        print(f"  {name:22s} input shoulder {100 * e0:5.1f} %   any input {100 * ea:5.1f} %")

    n = args.map_points
    grid = np.linspace(-math.pi, math.pi, n)
    m = dec.margin_map(0.07, grid, grid, executor=ex, progress=False)
    worst, q2, q3 = m.worst()
    print(f"\nMargin map, 7 %, {n} x {n} elbow x wrist angles over [-pi, pi]: worst "
          f"{worst:.2f} dB at q2 = {q2:.2f}, q3 = {q3:.2f} rad; best "
          f"{m.margins_db.max():.2f} dB; median {np.median(m.margins_db):.2f} dB")
    print(f"\ntotal {time.perf_counter() - t_start:.1f} s")


if __name__ == "__main__":
    main()
