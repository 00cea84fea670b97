"""The shipped twin's prediction intervals of the held-out targets (issue 21,
docs/calibration.md "How far to trust a prediction"); writes
scara_drake/calibration/twin_prediction.toml and prints the table.

    PYTHONPATH=. python scripts/predict_twin.py [--out FILE]

1. calibration.posterior_covariance at the shipped values (twin.toml, its prior weight):
   17 runs of the 27 fitted targets; the standard errors it gives beside twin.toml's.
2. calibration.predict of calibration.VALIDATION_TARGETS: 17 runs of the held-out ones.
Prints per target report, ours, sigma of log(ours), the 95 % interval and whether the
report's number lies inside the 68 % and 95 % intervals, the counts, and the wall time.
"""

from __future__ import annotations

import argparse
import datetime
import time

from scara_drake import calibration
from scara_drake.calibration import prediction as pr


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=str(pr.PREDICTION_FILE))
    args = ap.parse_args()
    t0 = time.perf_counter()
    twin = calibration.load_twin()
    w = float(twin["info"].get("prior_weight", 0.0))
    post = pr.posterior_covariance(twin["values"], prior_weight=w, progress=True)
    print(f"posterior: s^2 = {post.residual_variance:.6g} (s = "
          f"{post.residual_variance ** 0.5:.4f}), p = {post.effective_parameters:.4f}, "
          f"cost {post.cost:.6g} (twin.toml: {twin['info'].get('cost')!r})")
    print(f"{'effect':22s} {'value':>12s} {'s.e. now':>12s} {'twin.toml':>12s}")
    for n, se in post.standard_errors.items():
        print(f"{n:22s} {post.values[n]:12.5g} {se:12.5g} "
              f"{twin['standard_errors'].get(n, float('nan')):12.5g}")
    pred, J = pr.predict(calibration.VALIDATION_TARGETS, posterior=post, progress=True)
    wall = time.perf_counter() - t0
    pr.write_prediction(args.out, post, pred, J, {
        "written": datetime.date.today().isoformat(),
        "twin": "the shipped twin.toml at the time of writing",
        "wall_time_s": f"{wall:.0f}"})
    print(f"{'target':42s} {'report':>9s} {'ours':>9s} {'sigma':>6s} {'95 % low':>9s} "
          f"{'95 % high':>9s}  68 %  95 %")
    for name, rep, ours, sg, lo, hi, i68, i95 in pred.table():
        lo_s = "-" if lo is None else f"{lo:9.4g}"
        hi_s = "-" if hi is None else f"{hi:9.4g}"
        print(f"{name:42s} {rep:9.4g} {ours:9.4g} {sg:6.3f} {lo_s:>9s} {hi_s:>9s}  "
              f"{'in ' if i68 else 'OUT'}   {'in ' if i95 else 'OUT'}")
    n = len(pred.targets)
    print(f"inside 68 %: {pred.count_inside(0.68)} of {n}; inside 95 %: "
          f"{pred.count_inside(0.95)} of {n}; residual scale s = {pred.residual_scale:.4f}; "
          f"{wall:.0f} s wall; written to {args.out}")


if __name__ == "__main__":
    main()
