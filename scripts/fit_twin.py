"""Fit the calibrated twin (issue 21) to calibration.FIT_TARGETS and ship it as
scara_drake/calibration/twin.toml; prints the residual table and the wall time.

    PYTHONPATH=. python scripts/fit_twin.py [--max-nfev N] [--out FILE] [--fresh]
                                           [--stick-slip OMEGA_H] [--with EFFECT ...]
                                           [--starts N [--seed S] [--spread X]]
                                           [--prior-weight W [--prior-choice TEXT]]

The effects of calibration.DEFAULT_FIT_EFFECTS are fitted (Ktau2dac, plant blend, first
modes, joint Coulomb and viscous friction; not the optional Stribeck peak). The start is
the shipped twin's value of each effect it has (the previous fit to the same targets) and
the effect's documented start otherwise; ``--fresh`` starts every effect at its documented
start. ``--max-nfev`` counts least-squares iterations' function
evaluations (the finite-difference Jacobian's are extra: about n + 1 per iteration).
``--stick-slip OMEGA_H`` holds the optional effect ``stick_slip`` fixed at OMEGA_H (0 < .. <=
1: the plant's elasto-plastic stick-slip friction, calibration/effects.py) while the same
effects are fitted; the file written then lists it among the values and under
``info.fixed``. ``--with EFFECT ...`` fits optional effects (calibration.OPTIONAL_EFFECTS,
e.g. the first modes' damping ``mode_damping_shoulder``) beside the default ones.
``--starts N`` runs calibration.fit_multistart: N seeded Latin-hypercube starts (``--seed``,
default 0) within ``--spread`` (default 0.25) of each coordinate's range around the start
above, on the process pool, and writes the fit of the lowest objective (the cost, plus the
prior's part with ``--prior-weight``); every start's cost (and prior cost) is printed.
``--prior-weight W`` fits with calibration.fit's prior of weight W around the effects'
documented starts (a regularised fit; scripts/crossval_twin.py chooses W); the file
records it under ``info.prior_weight``, and ``--prior-choice TEXT`` (how W was chosen, e.g.
the cross-validation that chose it) under ``info.prior_choice``, which the report prints.
"""

from __future__ import annotations

import argparse
import time

from scara_drake import calibration
from scara_drake.calibration.twin import write_twin


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--max-nfev", type=int, default=40)
    ap.add_argument("--out", default=str(calibration.TWIN_FILE))
    ap.add_argument("--fresh", action="store_true", help="start from the effects' starts")
    ap.add_argument("--stick-slip", type=float, default=None, metavar="OMEGA_H",
                    help="hold the stick-slip law fixed at this omega h (0 < OMEGA_H <= 1)")
    ap.add_argument("--with", dest="extra", nargs="+", default=[], metavar="EFFECT",
                    help="optional effects to fit beside calibration.DEFAULT_FIT_EFFECTS")
    ap.add_argument("--starts", type=int, default=0, metavar="N",
                    help="multi-start: N Latin-hypercube starts around the start")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--spread", type=float, default=0.25)
    ap.add_argument("--prior-weight", type=float, default=0.0, metavar="W")
    ap.add_argument("--prior-choice", default=None, metavar="TEXT",
                    help="how the prior weight was chosen (recorded in the file)")
    args = ap.parse_args()
    if args.prior_choice is not None and not args.prior_weight:
        ap.error("--prior-choice needs --prior-weight W > 0")
    bad = [e for e in args.extra if e not in calibration.OPTIONAL_EFFECTS]
    if bad:
        ap.error(f"--with takes optional effects {list(calibration.OPTIONAL_EFFECTS)}, got "
                 f"{bad}")
    effects = tuple(calibration.DEFAULT_FIT_EFFECTS) + tuple(dict.fromkeys(args.extra))
    fixed = {}
    if args.stick_slip is not None:
        if not 0.0 < args.stick_slip <= 1.0:
            ap.error(f"--stick-slip must be in (0, 1], got {args.stick_slip!r}")
        fixed["stick_slip"] = args.stick_slip
    start = {}
    if not args.fresh:
        shipped = calibration.load_twin()["values"]
        start = {k: float(v) for k, v in shipped.items() if k in calibration.EFFECTS}
    t0 = time.perf_counter()
    if args.starts:
        runs = calibration.fit_multistart(
            effects=effects, n_starts=args.starts, seed=args.seed, around=start,
            spread=args.spread, executor="processes", progress=True,
            max_nfev=args.max_nfev, fixed=fixed, prior_weight=args.prior_weight)
        for k, r in enumerate(runs):
            prior = f" + prior {r.prior_cost:.4g}" if r.prior_weight else ""
            print(f"start {k}: cost {r.cost:.4g}{prior}, {r.n_evaluations} evaluations, "
                  f"{r.status}; "
                  f"from " + ", ".join(f"{n}={x:.4g}" for n, x in r.start.items()))
        res = runs[0]
    else:
        res = calibration.fit(effects=effects, max_nfev=args.max_nfev, progress=True,
                              start=start, fixed=fixed, prior_weight=args.prior_weight)
    wall = time.perf_counter() - t0
    for row in res.table():
        print(f"{row[0]:40s} report {row[1]:10.4g} ours {row[2]:10.4g} "
              f"ratio {row[3]:7.3f}")
    for k, v in res.values.items():
        print(f"{k:22s} {v:10.4g} +- {res.standard_errors[k]:.3g}")
    print(f"{res.n_parameters} parameters, {res.n_targets} targets, cost {res.cost:.4g}, "
          f"{res.n_evaluations} evaluations, {res.status}")
    print(f"fit wall time: {wall:.1f} s")
    info = {"fixed": ", ".join(fixed)} if fixed else {}
    if args.prior_weight:
        info.update(prior_weight=args.prior_weight, prior_cost=res.prior_cost,
                    effective_parameters=res.effective_parameters)
        if args.prior_choice:
            info["prior_choice"] = args.prior_choice
    write_twin(args.out, {**res.values, **fixed}, res.standard_errors,
               {**info, "cost": res.cost, "n_parameters": res.n_parameters,
                "n_targets": res.n_targets, "n_evaluations": res.n_evaluations,
                "wall_time_s": round(wall, 1), "status": res.status,
                "start": ("fresh" if args.fresh else "previous twin") + (
                    f", best of {args.starts} Latin-hypercube starts (seed {args.seed}, "
                    f"spread {args.spread})" if args.starts else "")})


if __name__ == "__main__":
    main()
