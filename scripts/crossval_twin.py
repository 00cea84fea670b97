"""Cross-validate the twin's fit within the fitted targets (issue 21): leave one experiment
of calibration.FIT_TARGETS out (Table I's PD row, Table 6.4 motion 1, 3, 5, Table 6.2),
fit the rest at each prior weight, score the left-out predictions; prints the scores, the
per-fold table and the wall time, and writes them as JSON.

    PYTHONPATH=. python scripts/crossval_twin.py [--weights W ...] [--max-nfev N]
                                                 [--with EFFECT ...] [--without EFFECT ...]
                                                 [--stick-slip OMEGA_H] [--out FILE]

``--with`` adds optional effects (calibration.OPTIONAL_EFFECTS) to the fitted ones, as
fit_twin.py's: the scores then compare that model with the default one. ``--without``
leaves default effects (calibration.DEFAULT_FIT_EFFECTS) out, at their starts; ``--with
wire_shoulder wire_elbow wire_wrist`` scores the 19-effect model the wires' rules compared
with the default one (docs/calibration.md, "The wires"). ``--stick-slip OMEGA_H`` holds
the optional effect ``stick_slip`` fixed at OMEGA_H in every fold fit and prediction (0 <
.. <= 1: the plant's stick-slip law, as fit_twin.py's), so the scores compare the twin
with that friction law against the regularised one.

Every fold fit starts at the effects' documented starts (calibration/effects.py), which
are also the prior's centre; no held-out target (calibration.VALIDATION_TARGETS) is
computed. The fold fits run on the process pool.
"""

from __future__ import annotations

import argparse
import json
import time

from scara_drake import calibration


def _effects(ap: argparse.ArgumentParser, extra: list[str], drop: list[str]
             ) -> tuple[str, ...]:
    """The default effects without ``drop``, then ``extra`` (argparse errors name a bad
    one)."""
    bad = [e for e in extra if e not in calibration.OPTIONAL_EFFECTS]
    if bad:
        ap.error(f"--with takes optional effects {list(calibration.OPTIONAL_EFFECTS)}, got "
                 f"{bad}")
    bad = [e for e in drop if e not in calibration.DEFAULT_FIT_EFFECTS]
    if bad:
        ap.error(f"--without takes default effects {list(calibration.DEFAULT_FIT_EFFECTS)}, "
                 f"got {bad}")
    return tuple(e for e in calibration.DEFAULT_FIT_EFFECTS if e not in drop) \
        + tuple(dict.fromkeys(extra))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--weights", type=float, nargs="+", default=[0.0, 10.0, 100.0])
    ap.add_argument("--max-nfev", type=int, default=10)
    ap.add_argument("--with", dest="extra", nargs="+", default=[], metavar="EFFECT",
                    help="optional effects to fit beside calibration.DEFAULT_FIT_EFFECTS")
    ap.add_argument("--without", dest="drop", nargs="+", default=[], metavar="EFFECT",
                    help="default effects (calibration.DEFAULT_FIT_EFFECTS) to leave out")
    ap.add_argument("--stick-slip", type=float, default=None, metavar="OMEGA_H",
                    help="hold the stick-slip law fixed at this omega h (0 < OMEGA_H <= 1)")
    ap.add_argument("--out", default="crossval_twin.json")
    args = ap.parse_args()
    effects = _effects(ap, args.extra, args.drop)
    fixed = {}
    if args.stick_slip is not None:
        if not 0.0 < args.stick_slip <= 1.0:
            ap.error(f"--stick-slip must be in (0, 1], got {args.stick_slip!r}")
        fixed["stick_slip"] = args.stick_slip
    t0 = time.perf_counter()
    cv = calibration.cross_validate(prior_weights=args.weights, max_nfev=args.max_nfev,
                                    effects=effects, fixed=fixed, executor="processes",
                                    progress=True)
    wall = time.perf_counter() - t0
    print(f"{'weight':>8s} {'score':>8s} {'fitted cost':>12s}  worst fold")
    for w, score, fitted, worst in cv.table():
        print(f"{w:8.3g} {score:8.4f} {fitted:12.4f}  {worst}")
    print("left-out score per fold (mean squared log residual):")
    for f in cv.folds:
        print(f"  {f:14s} " + " ".join(f"{cv.fold_score(w, f):8.4f}" for w in cv.weights))
    print(f"best weight: {cv.best_weight:g}")
    print(f"cross-validation wall time: {wall:.1f} s")
    with open(args.out, "w") as fh:
        json.dump({"weights": list(cv.weights), "scores": {str(w): s for w, s in
                                                            cv.scores.items()},
                   "best_weight": cv.best_weight, "max_nfev": args.max_nfev,
                   "effects": list(effects), "fixed": fixed,
                   "wall_time_s": round(wall, 1),
                   "fold_scores": {f: {str(w): cv.fold_score(w, f) for w in cv.weights}
                                   for f in cv.folds},
                   "left_out_residuals": {str(w): r for w, r in
                                          cv.left_out_residuals.items()},
                   "fits": {f"{w}/{f}": {"values": r.values, "cost": r.cost,
                                         "prior_cost": r.prior_cost,
                                         "n_evaluations": r.n_evaluations,
                                         "status": r.status}
                            for (w, f), r in cv.fits.items()}}, fh, indent=1)


if __name__ == "__main__":
    main()
