"""Benchmark: microseconds per evaluation of M(q) + h(q, qd).

Compares the Drake plant (context update + CalcMassMatrix + CalcBiasTerm) with the analytic
BPS model (scara_drake.dynamics), looped one state at a time and vectorised over a batch.
Prints ratios measured in the same run (shared machines are noisy).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from scara_drake import ScaraParameters, dynamics, make_plant, scara_indices


def _best_of(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=2000, help="states per timing")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    params = ScaraParameters.nominal()
    a = params.bps()
    plant = make_plant(params)
    ix = scara_indices(plant)
    ctx = plant.CreateDefaultContext()
    rng = np.random.default_rng(args.seed)
    q = rng.uniform(-np.pi, np.pi, (args.n, 3))
    qd = rng.uniform(-10, 10, (args.n, 3))
    q4 = np.zeros((args.n, plant.num_positions()))
    v4 = np.zeros((args.n, plant.num_velocities()))
    q4[:, list(ix.q_revolute)] = q
    v4[:, list(ix.v_revolute)] = qd

    def drake_loop():
        for k in range(args.n):
            plant.SetPositions(ctx, q4[k])
            plant.SetVelocities(ctx, v4[k])
            plant.CalcMassMatrix(ctx)
            plant.CalcBiasTerm(ctx)

    def analytic_loop():
        for k in range(args.n):
            dynamics.mass_matrix(q[k], a)
            dynamics.bias(q[k], qd[k], a)

    def analytic_batch():
        dynamics.mass_matrix(q, a)
        dynamics.bias(q, qd, a)

    t_drake = _best_of(drake_loop, args.repeats) / args.n * 1e6
    t_loop = _best_of(analytic_loop, args.repeats) / args.n * 1e6
    t_batch = _best_of(analytic_batch, args.repeats) / args.n * 1e6
    print(f"states per timing: {args.n}, best of {args.repeats}")
    print(f"drake_plant_us_per_eval:      {t_drake:8.3f}")
    print(f"analytic_loop_us_per_eval:    {t_loop:8.3f}  ({t_drake / t_loop:5.2f}x vs Drake)")
    print(f"analytic_batch_us_per_eval:   {t_batch:8.3f}  ({t_drake / t_batch:5.2f}x vs Drake)")


if __name__ == "__main__":
    main()
