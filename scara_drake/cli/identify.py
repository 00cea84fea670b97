"""The ``identify`` command: the base parameter set a1..a6 (eq. 2.4) from a user's CSV
file, by least squares on a run (eq. 2.5) or from clamped-joint spectra (eqs. 2.6-2.7),
beside Table 2.2."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from ..identification import (
    BPS_NAMES,
    TABLE_2_2_SOLIDEDGE,
    TABLE_2_2_SPECTRA_FIT,
    estimate_base_parameters,
    fit_spectra,
    load_run_csv,
    load_spectra_csv,
)
from ..identification.io import RUN_CSV_COLUMNS, SPECTRA_CSV_COLUMNS, run_csv_columns
from . import any_arm
from .shared import (
    JOINTS,
    CliError,
    _common,
    _deg_label,
    _envelope,
    _float,
    _fmt,
    _frequency,
    _json_epilog,
    _positive,
    _positive_list,
    _print_json,
    _table,
)

_IDENTIFY_JSON = ("method, data, bps {a1..a6}, std, table_2_2 {solidedge, spectra_fit}; "
                  "ls: condition_number, residual_rms_Nm, n_samples, cutoff_hz; spectra: "
                  "constraint, rank, measurements [{name, joint, q_rad, inertia, std, "
                  "predicted, compliance_s2}]")


def _add_identify_parser(sub) -> argparse.ArgumentParser:
    """The ``identify`` subcommand: base parameters a1..a6 from a user's CSV file."""

    p = sub.add_parser(
        "identify", help="identify the base parameters a1..a6 from measured data (sec. 2.3)",
        description="Base parameter set a1..a6 (eq. 2.4) from a CSV file. --method ls: "
                    "least squares on a run (eq. 2.5); columns " + ", ".join(RUN_CSV_COLUMNS)
                    + " (what 'simulate --csv' writes). --method spectra: clamped-joint "
                    "FRFs torque -> angle (eqs. 2.6-2.7); columns "
                    + ", ".join(SPECTRA_CSV_COLUMNS) + " and re,im or magnitude_db,phase_deg "
                    "(App. H), optional coherence; one measurement per run of rows with the "
                    "same joint and configuration. Lines starting with # are comments.",
        epilog=_json_epilog(_IDENTIFY_JSON))
    p.add_argument("--method", choices=("ls", "spectra"), required=True,
                   help="ls: run file (eq. 2.5); spectra: clamped-joint FRFs (eq. 2.6)")
    p.add_argument("--data", metavar="FILE.csv", required=True, help="the CSV file")
    g = p.add_argument_group("ls")
    g.add_argument("--cutoff-hz", type=_frequency, metavar="HZ", default=20.0,
                   help="zero-phase Butterworth cut-off before differentiating")
    g.add_argument("--tau-shift-ms", type=_float, metavar="MS", default=0.0,
                   help="the torque acts this long after its angle sample (the loop delay "
                        "Td = Tc + T/2 of App. M for servo logs: 0.708 at 1 kHz)")
    g.add_argument("--weighting", choices=("none", "joint"), default="none",
                   help="'joint': weight each joint's rows by its residual")
    g = p.add_argument_group("spectra")
    g.add_argument("--band-hz", type=_positive_list, metavar="LO,HI", default=[1.0, 8.0],
                   help="low-frequency band of the 1/(J s^2) fit [Hz]")
    g.add_argument("--velocity-fs", type=_frequency, metavar="HZ", default=None,
                   help="the file holds velocity spectra 'per sample' at this rate (App. L)")
    g.add_argument("--r1-over-r2", type=_positive, metavar="RATIO", default=1.0,
                   help="R1/R2 for a3 R2 = a4 R1, used only when the configurations leave "
                        "a1/a3 open (the report's five)")
    _common(p)
    any_arm.add_arm_option(p, "--method ls on columns t_s, q_<joint>_rad, tau_<joint>_Nm of "
                              "its n joints (what 'simulate --arm FILE --csv' writes), the "
                              "arm's numerical base parameters")
    p.set_defaults(func=_cmd_identify)
    return p


def _cmd_identify_arm(args: argparse.Namespace) -> int:
    """``identify --arm FILE --method ls``: the arm's base parameters (its numerical set,
    Gautier-Khalil) by least squares on a run file of its n joints."""
    arm = args._arm
    if args.method != "ls":
        raise CliError("--method: an arm's identification is least squares on a run "
                       "(--method ls); the spectra fit is the SCARA's (eqs. 2.6-2.7)")
    if args.weighting != "none":
        raise CliError("--weighting: 'joint' is the SCARA's; an arm's fit is unweighted")
    try:
        t, q, tau = load_run_csv(args.data, joints=arm.joint_names)
    except ValueError as err:
        raise CliError(f"--data: {err} (an arm's run file has "
                       f"{', '.join(run_csv_columns(arm.joint_names))})") from None
    shift = args.tau_shift_ms * 1e-3
    try:
        res = estimate_base_parameters(t, q, tau, arm=arm, cutoff_hz=args.cutoff_hz,
                                       tau_shift_s=shift)
    except ValueError as err:
        raise CliError(f"--data: {err}") from None
    if args.json:
        settings = {"arm": str(arm.chain.path), "method": "ls", "data": args.data,
                    "cutoff_hz": args.cutoff_hz, "tau_shift_s": shift}
        _print_json(_envelope("identify", settings, names=list(res.names), **res.as_dict()))
        return 0
    print(f"identify --method ls --arm {arm.chain.path.name}: {args.data}, "
          f"{len(res.names)} base parameters")
    print(_table(["base parameter", "estimate", "std"],
                 [[n, _fmt(v, ".6g"), _fmt(sd, ".2g")]
                  for n, v, sd in zip(res.names, res.bps, res.std, strict=True)]))
    print(f"{res.n_samples} samples, scaled regressor condition number "
          f"{res.condition_number:.3g}, residual rms [N m] "
          + ", ".join(f"{j} {v:.3g}" for j, v in zip(arm.joint_names, res.residual_rms,
                                                     strict=True)))
    return 0


def _cmd_identify(args: argparse.Namespace) -> int:
    if getattr(args, "_arm", None) is not None:
        return _cmd_identify_arm(args)

    settings: dict[str, Any] = {"method": args.method, "data": args.data}
    if args.method == "ls":
        t, q, tau = load_run_csv(args.data)
        res = estimate_base_parameters(t, q, tau, cutoff_hz=args.cutoff_hz,
                                       tau_shift_s=args.tau_shift_ms * 1e-3,
                                       weighting=args.weighting)
        settings.update(cutoff_hz=args.cutoff_hz, tau_shift_s=args.tau_shift_ms * 1e-3,
                        weighting=args.weighting)
        extra: dict[str, Any] = {"condition_number": res.condition_number,
                                 "residual_rms_Nm": dict(zip(JOINTS, res.residual_rms,
                                                             strict=True)),
                                 "n_samples": res.n_samples, "cutoff_hz": res.cutoff_hz}
    else:
        if len(args.band_hz) != 2 or args.band_hz[0] >= args.band_hz[1]:
            raise CliError(f"--band-hz: expected LO,HI with LO < HI, got {args.band_hz}")
        ms = load_spectra_csv(args.data, velocity_sample_rate_hz=args.velocity_fs)
        res = fit_spectra(ms, band_hz=tuple(args.band_hz), r1_over_r2=args.r1_over_r2)
        settings.update(band_hz=args.band_hz, velocity_fs_hz=args.velocity_fs,
                        r1_over_r2=args.r1_over_r2)
        extra = {"constraint": res.constraint, "rank": res.rank,
                 "measurements": res.table()}
    bps = dict(zip(BPS_NAMES, res.bps, strict=True))
    std = dict(zip(BPS_NAMES, res.std, strict=True))
    table = {"solidedge": dict(zip(BPS_NAMES, TABLE_2_2_SOLIDEDGE, strict=True)),
             "spectra_fit": dict(zip(BPS_NAMES, TABLE_2_2_SPECTRA_FIT, strict=True))}
    if args.json:
        _print_json(_envelope("identify", settings, bps=bps, std=std, table_2_2=table,
                              **extra))
        return 0
    print(f"identify --method {args.method}: {args.data}")
    rows = [[n, _fmt(bps[n], ".5g"), _fmt(std[n], ".2g"), _fmt(TABLE_2_2_SOLIDEDGE[k], ".4g"),
             _fmt(TABLE_2_2_SPECTRA_FIT[k], ".4g")] for k, n in enumerate(BPS_NAMES)]
    print(_table(["param", "estimate [kg m^2]", "std", "SolidEdge (T2.2)", "spectra fit (T2.2)"],
                 rows))
    if args.method == "ls":
        print(f"{res.n_samples} samples, scaled regressor condition number "
              f"{res.condition_number:.3g}, residual rms [N m] "
              + ", ".join(f"{j} {v:.3g}" for j, v in zip(JOINTS, res.residual_rms,
                                                         strict=True)))
    else:
        print(_table(["measurement", "joint", "q [deg]", "J [kg m^2]", "std", "predicted"],
                     [[r["name"] or "-", r["joint"], _deg_label(np.degrees(r["q_rad"])),
                       _fmt(r["inertia"], ".5g"), _fmt(r["std"], ".2g"),
                       _fmt(r["predicted"], ".5g")] for r in res.table()]))
        print("constraint: " + (res.constraint or "none (the measurements determine a1..a6)"))
