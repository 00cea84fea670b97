"""What ``identify`` gives for a command line (issue 26, the CLI's argument checks;
docs/mutation.md): every option reaches the library's fit (eq. 2.5's least squares, eqs.
2.6-2.7's spectra fit) in SI, the settings and tables as printed, the ``--band-hz`` rule at
its edges and the arm path's refusals, each on one line naming its option (exit 2)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_arm_cli import TWO_LINK
from test_arm_cli_identify import run_csv as arm_run_csv  # noqa: F401 (a fixture)
from test_identification_cli import TRUTH, run_csv  # noqa: F401 (a fixture)

from scara_drake import cli
from scara_drake.arm import load_arm
from scara_drake.identification import (
    BPS_NAMES,
    REPORT_SPECTRA_CONFIGURATIONS,
    TABLE_2_2_SOLIDEDGE,
    TABLE_2_2_SPECTRA_FIT,
    clamped_inertia,
    estimate_base_parameters,
    fit_spectra,
)
from scara_drake.identification.io import load_run_csv, load_spectra_csv


def _run(capsys, *argv: str, code: int = 0) -> str:
    assert cli.main(["identify", *argv]) == code
    out = capsys.readouterr()
    if code == 2:
        assert out.out == "" and out.err.count("\n") == 1, out.err
        return out.err.strip()
    return out.out


@pytest.fixture(scope="module")
def spectra_csv(tmp_path_factory):
    """Clamped-joint FRFs 1/(J s^2) of the truth at the report's five configurations,
    with a 1-2 % slope across 1-8 Hz so that the band changes the fitted inertia."""
    path = tmp_path_factory.mktemp("spectra") / "spectra.csv"
    f = np.geomspace(0.5, 30.0, 40)
    lines = ["joint,q_shoulder_rad,q_elbow_rad,q_wrist_rad,freq_hz,re,im"]
    for joint, q in REPORT_SPECTRA_CONFIGURATIONS.values():
        J = clamped_inertia(TRUTH, joint, q)
        for fk in f:
            g = 1.0 / (J * (1 + 0.002 * fk) * (2j * np.pi * fk) ** 2)
            lines.append(",".join([joint, *(repr(float(x)) for x in (*q, fk, g.real,
                                                                     g.imag))]))
    path.write_text("\n".join(lines) + "\n")
    return path


def test_ls_options_reach_the_fit_in_si(capsys, run_csv):  # noqa: F811
    path, (t, q, tau) = run_csv
    doc = json.loads(_run(capsys, "--method", "ls", "--data", str(path), "--cutoff-hz", "15",
                          "--tau-shift-ms", "0.7", "--weighting", "joint", "--json"))
    assert doc["settings"] == {"method": "ls", "data": str(path), "cutoff_hz": 15.0,
                               "tau_shift_s": pytest.approx(7e-4, rel=1e-12),
                               "weighting": "joint"}
    t, q, tau = load_run_csv(path)
    lib = estimate_base_parameters(t, q, tau, cutoff_hz=15.0, tau_shift_s=7e-4,
                                   weighting="joint")
    plain = estimate_base_parameters(t, q, tau)
    assert not np.allclose(lib.bps, plain.bps, rtol=1e-9, atol=0)  # the options matter
    assert [doc["bps"][n] for n in BPS_NAMES] == pytest.approx(lib.bps, rel=1e-12)
    assert [doc["std"][n] for n in BPS_NAMES] == pytest.approx(lib.std, rel=1e-12)
    assert doc["residual_rms_Nm"] == pytest.approx(
        dict(zip(("shoulder", "elbow", "wrist"), lib.residual_rms, strict=True)), rel=1e-12)
    assert doc["n_samples"] == lib.n_samples and doc["cutoff_hz"] == 15.0
    assert doc["condition_number"] == pytest.approx(lib.condition_number, rel=1e-12)
    assert doc["table_2_2"]["solidedge"] == dict(zip(BPS_NAMES, TABLE_2_2_SOLIDEDGE,
                                                     strict=True))
    assert doc["table_2_2"]["spectra_fit"] == dict(zip(BPS_NAMES, TABLE_2_2_SPECTRA_FIT,
                                                       strict=True))


def test_ls_text_is_the_estimate_table_and_the_fit_line(capsys, run_csv):  # noqa: F811
    path = run_csv[0]
    lines = _run(capsys, "--method", "ls", "--data", str(path)).splitlines()
    t, q, tau = load_run_csv(path)
    lib = estimate_base_parameters(t, q, tau)
    assert lines[0] == f"identify --method ls: {path}"
    assert lines[1].split() == ["param", "estimate", "[kg", "m^2]", "std", "SolidEdge",
                                "(T2.2)", "spectra", "fit", "(T2.2)"]
    rows = [ln.split() for ln in lines[2:8]]
    for k, (name, row) in enumerate(zip(BPS_NAMES, rows, strict=True)):
        assert row == [name, f"{lib.bps[k]:.5g}", f"{lib.std[k]:.2g}",
                       f"{TABLE_2_2_SOLIDEDGE[k]:.4g}", f"{TABLE_2_2_SPECTRA_FIT[k]:.4g}"]
    rms = lib.residual_rms
    assert lines[8] == (f"{lib.n_samples} samples, scaled regressor condition number "
                        f"{lib.condition_number:.3g}, residual rms [N m] shoulder "
                        f"{rms[0]:.3g}, elbow {rms[1]:.3g}, wrist {rms[2]:.3g}")


def test_spectra_options_reach_the_fit(capsys, spectra_csv):
    doc = json.loads(_run(capsys, "--method", "spectra", "--data", str(spectra_csv),
                          "--band-hz", "2,6", "--r1-over-r2", "1.5", "--json"))
    assert doc["settings"] == {"method": "spectra", "data": str(spectra_csv),
                               "band_hz": [2.0, 6.0], "velocity_fs_hz": None,
                               "r1_over_r2": 1.5}
    lib = fit_spectra(load_spectra_csv(spectra_csv), band_hz=(2.0, 6.0), r1_over_r2=1.5)
    plain = fit_spectra(load_spectra_csv(spectra_csv))
    assert not np.allclose(lib.bps, plain.bps, rtol=1e-6, atol=0)
    assert [doc["bps"][n] for n in BPS_NAMES] == pytest.approx(lib.bps, rel=1e-12)
    assert doc["rank"] == lib.rank == 5 and doc["constraint"] == lib.constraint
    assert len(doc["measurements"]) == 5
    for got, want in zip(doc["measurements"], lib.table(), strict=True):
        assert got["inertia"] == pytest.approx(want["inertia"], rel=1e-12)
        assert got["joint"] == want["joint"]
    # --velocity-fs reads the file as velocity spectra per sample (App. L): these position
    # FRFs, integrated once more, then fall with slope -3 instead of eq. 2.6's -2
    err = _run(capsys, "--method", "spectra", "--data", str(spectra_csv), "--velocity-fs",
               "1000", code=2)
    assert "the FRF's magnitude falls with slope -3.0" in err


def test_velocity_spectra_per_sample_are_read_at_their_rate(capsys, tmp_path):
    """The firmware's velocity spectra at 1 kHz (App. L, eqs. L.1-L.2), made from the
    truth's clamped-joint FRFs: ``--velocity-fs 1000`` recovers Table 2.2's spectra fit."""
    from scara_drake.analysis.units import velocity_to_position_frf

    path = tmp_path / "velocity.csv"
    f = np.geomspace(0.5, 30.0, 40)
    per_sample = 1.0 / velocity_to_position_frf(np.ones(f.size, complex), f,
                                                sample_rate_hz=1000.0)
    lines = ["joint,q_shoulder_rad,q_elbow_rad,q_wrist_rad,freq_hz,re,im"]
    for joint, q in REPORT_SPECTRA_CONFIGURATIONS.values():
        J = clamped_inertia(TRUTH, joint, q)
        g = per_sample / (J * (2j * np.pi * f) ** 2)
        for fk, gk in zip(f, g, strict=True):
            lines.append(",".join([joint, *(repr(float(x)) for x in (*q, fk, gk.real,
                                                                     gk.imag))]))
    path.write_text("\n".join(lines) + "\n")
    doc = json.loads(_run(capsys, "--method", "spectra", "--data", str(path),
                          "--velocity-fs", "1000", "--json"))
    assert doc["settings"]["velocity_fs_hz"] == 1000.0
    np.testing.assert_allclose([doc["bps"][n] for n in BPS_NAMES], TRUTH.bps(), rtol=1e-9)


def test_spectra_text_is_the_estimates_the_measurements_and_the_constraint(capsys,
                                                                         spectra_csv):
    lines = _run(capsys, "--method", "spectra", "--data", str(spectra_csv)).splitlines()
    lib = fit_spectra(load_spectra_csv(spectra_csv))
    assert lines[0] == f"identify --method spectra: {spectra_csv}"
    assert lines[2].split()[:2] == ["a1", f"{lib.bps[0]:.5g}"]
    head = next(k for k, ln in enumerate(lines) if ln.startswith("measurement"))
    assert lines[head].split() == ["measurement", "joint", "q", "[deg]", "J", "[kg", "m^2]",
                                   "std", "predicted"]
    for k, r in enumerate(lib.table()):
        row = lines[head + 1 + k].split()
        assert row[:-5] == (r["name"] or "-").split() and row[-5] == r["joint"]
        assert row[-3:] == [f"{r['inertia']:.5g}", f"{r['std']:.2g}",
                            f"{r['predicted']:.5g}"]
    assert lines[-1] == f"constraint: {lib.constraint}"


@pytest.mark.parametrize("band", ["8,1", "2,2", "1,2,3", "4"])
def test_a_band_that_is_not_lo_below_hi_is_refused(capsys, spectra_csv, band):
    err = _run(capsys, "--method", "spectra", "--data", str(spectra_csv), "--band-hz", band,
               code=2)
    values = [float(x) for x in band.split(",")]
    assert err == ("scara-drake identify: error: --band-hz: expected LO,HI with LO < HI, "
                   f"got {values}")


def test_a_band_just_inside_is_fitted(capsys, spectra_csv):
    doc = json.loads(_run(capsys, "--method", "spectra", "--data", str(spectra_csv),
                          "--band-hz", "2,3", "--json"))
    assert doc["settings"]["band_hz"] == [2.0, 3.0]


def test_the_defaults_are_those_of_the_help(capsys, run_csv):  # noqa: F811
    doc = json.loads(_run(capsys, "--method", "ls", "--data", str(run_csv[0]), "--json"))
    assert doc["settings"] == {"method": "ls", "data": str(run_csv[0]), "cutoff_hz": 20.0,
                               "tau_shift_s": 0.0, "weighting": "none"}
    assert cli.main(["identify", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "Butterworth cut-off before differentiating (default: 20.0)" in text
    assert "0.708 at 1 kHz) (default: 0.0)" in text
    assert "fit [Hz] (default: 1,8)" in text and "(the report's five) (default: 1.0)" in text


# ------------------------------------------------------------------ an arm's run file
def test_identify_arm_json_and_text(capsys, arm_run_csv):  # noqa: F811
    arm = load_arm(TWO_LINK)
    doc = json.loads(_run(capsys, "--arm", TWO_LINK, "--method", "ls", "--data",
                          str(arm_run_csv), "--cutoff-hz", "15", "--tau-shift-ms", "0.5",
                          "--json"))
    assert doc["command"] == "identify"
    assert doc["settings"] == {"arm": str(arm.chain.path), "method": "ls",
                               "data": str(arm_run_csv), "cutoff_hz": 15.0,
                               "tau_shift_s": pytest.approx(5e-4, rel=1e-12)}
    t, q, tau = load_run_csv(arm_run_csv, joints=arm.joint_names)
    lib = estimate_base_parameters(t, q, tau, arm=arm, cutoff_hz=15.0, tau_shift_s=5e-4)
    assert doc["names"] == list(lib.names)
    assert doc["bps"] == pytest.approx(dict(zip(lib.names, lib.bps, strict=True)), rel=1e-12)
    lines = _run(capsys, "--arm", TWO_LINK, "--method", "ls", "--data",
                 str(arm_run_csv)).splitlines()
    lib = estimate_base_parameters(t, q, tau, arm=arm)
    assert lines[0] == (f"identify --method ls --arm two_link.sdf: {arm_run_csv}, "
                        f"{len(lib.names)} base parameters")
    assert lines[1].split() == ["base", "parameter", "estimate", "std"]
    for k, name in enumerate(lib.names):
        assert lines[2 + k].split() == [*name.split(), f"{lib.bps[k]:.6g}",
                                        f"{lib.std[k]:.2g}"]
    rms = lib.residual_rms
    assert lines[-1] == (f"{lib.n_samples} samples, scaled regressor condition number "
                         f"{lib.condition_number:.3g}, residual rms [N m] shoulder "
                         f"{rms[0]:.3g}, elbow {rms[1]:.3g}")


def test_identify_arm_refusals(capsys, tmp_path, arm_run_csv):  # noqa: F811
    base = ["--arm", TWO_LINK, "--data"]
    err = _run(capsys, *base, str(arm_run_csv), "--method", "spectra", code=2)
    assert err == ("scara-drake identify: error: --method: an arm's identification is least "
                   "squares on a run (--method ls); the spectra fit is the SCARA's (eqs. "
                   "2.6-2.7)")
    err = _run(capsys, *base, str(arm_run_csv), "--method", "ls", "--weighting", "joint",
               code=2)
    assert err == ("scara-drake identify: error: --weighting: 'joint' is the SCARA's; an "
                   "arm's fit is unweighted")
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,q_a\n0,1\n")
    err = _run(capsys, *base, str(bad), "--method", "ls", code=2)
    assert err.startswith(f"scara-drake identify: error: --data: {bad}: missing column(s) ")
    assert err.endswith("(an arm's run file has t_s, q_shoulder_rad, q_elbow_rad, "
                        "tau_shoulder_Nm, tau_elbow_Nm)")
    err = _run(capsys, *base, str(arm_run_csv), "--method", "ls", "--cutoff-hz", "4000",
               code=2)
    assert err.startswith("scara-drake identify: error: --data: ")


# ------------------------------------------------------------------ the parser itself
def test_the_parser_gives_the_documented_defaults_in_si(tmp_path):
    from scara_drake.cli import identify as cli_identify
    from scara_drake.cli.app import _parse, build_parser

    data = tmp_path / "run.csv"
    data.write_text("t_s\n")
    a = _parse(build_parser(), ["identify", "--method", "ls", "--data", str(data)])
    assert (a.method, a.data, a.cutoff_hz, a.tau_shift_ms, a.weighting) == (
        "ls", str(data), 20.0, 0.0, "none")
    assert (a.band_hz, a.velocity_fs, a.r1_over_r2, a.json, a.arm) == (
        [1.0, 8.0], None, 1.0, False, None)
    assert a.func is cli_identify._cmd_identify
    b = _parse(build_parser(), ["identify", "--method", "spectra", "--data", str(data),
                                "--weighting", "joint", "--band-hz", "0.5,4",
                                "--velocity-fs", "1e6", "--r1-over-r2", "1e-9",
                                "--cutoff-hz", "1e6", "--tau-shift-ms", "-0.25"])
    assert (b.method, b.weighting, b.band_hz, b.velocity_fs, b.r1_over_r2) == (
        "spectra", "joint", [0.5, 4.0], 1e6, 1e-9)
    assert (b.cutoff_hz, b.tau_shift_ms) == (1e6, -0.25)


def test_the_usage_and_the_groups_name_each_option_with_its_unit(capsys):
    import re

    from scara_drake.identification.io import RUN_CSV_COLUMNS, SPECTRA_CSV_COLUMNS

    assert cli.main(["identify", "--help"]) == 0
    text = capsys.readouterr().out
    usage = " ".join(text.split("\n\n")[0].split())
    assert usage.startswith("usage: scara-drake identify [-h] --method {ls,spectra} "
                            "--data FILE.csv [")
    assert re.findall(r"\[([^\[\]]+)\]", usage) == [
        "-h", "--cutoff-hz HZ", "--tau-shift-ms MS", "--weighting {none,joint}",
        "--band-hz LO,HI", "--velocity-fs HZ", "--r1-over-r2 RATIO", "--json",
        "--config FILE", "--arm FILE"]
    # the options of each method in its own group, in that order
    ls = text.index("\nls:\n")
    spectra = text.index("\nspectra:\n")
    assert ls < text.index("--cutoff-hz HZ", ls) < text.index("--weighting", ls) < spectra
    assert spectra < text.index("--band-hz LO,HI  ", spectra)
    assert spectra < text.index("--r1-over-r2 RATIO", spectra)
    flat = " ".join(text.split())
    # the files' columns: the run file's, the spectra file's, the arm's (SI: Nm, rad)
    assert "columns " + ", ".join(RUN_CSV_COLUMNS) + " (what 'simulate --csv' writes)" in flat
    assert "columns " + ", ".join(SPECTRA_CSV_COLUMNS) + " and re,im or " in flat
    assert "--method ls on columns t_s, q_<joint>_rad, tau_<joint>_Nm of its n joints" in flat
    assert flat.endswith("Joint angles on the command line are in degrees; output is SI.")
    assert "settings, method" in flat
    # the parser's one-line help is the one the fast top-level --help prints
    import argparse

    from scara_drake.cli.app import build_parser

    sub = next(a for a in build_parser()._actions
               if isinstance(a, argparse._SubParsersAction))
    assert {a.dest: a.help for a in sub._choices_actions}["identify"] == \
        cli.COMMAND_HELP["identify"]
    # the weighting's default as --help states it (the other defaults: test_the_defaults_...)
    assert re.search(r"--weighting \{none,joint\} [^-]*\(default: none\)", flat)


@pytest.mark.parametrize("argv, shown", [
    (["--method", "LS"], "argument --method: invalid choice: 'LS'"),
    (["--method", "ls", "--weighting", "JOINT"], "argument --weighting: invalid choice"),
    (["--method", "ls", "--cutoff-hz", "0"], "argument --cutoff-hz: must be positive"),
    (["--method", "ls", "--cutoff-hz", "1.1e6"], "argument --cutoff-hz: at most 1e+06 Hz"),
    (["--method", "ls", "--tau-shift-ms", "nan"], "argument --tau-shift-ms: must be finite"),
    (["--method", "ls", "--tau-shift-ms", "x"], "argument --tau-shift-ms: expected a number"),
    (["--method", "spectra", "--band-hz", "0,8"], "argument --band-hz: must be positive"),
    (["--method", "spectra", "--velocity-fs", "0"], "argument --velocity-fs: must be positive"),
    (["--method", "spectra", "--r1-over-r2", "0"], "argument --r1-over-r2: must be positive"),
    (["--data"], "argument --data: expected one argument"),
])
def test_values_outside_the_options_ranges_are_one_line_naming_the_option(
        capsys, tmp_path, argv, shown):
    data = tmp_path / "run.csv"
    data.write_text("t_s\n")
    full = [*argv, "--data", str(data)] if "--data" not in argv else ["--method", "ls", *argv]
    err = _run(capsys, *full, code=2)
    assert err.startswith("scara-drake identify: error: ") and shown in err, err


@pytest.mark.parametrize("argv, missing", [
    (["--data", "x.csv"], "--method"), (["--method", "ls"], "--data")])
def test_the_method_and_the_data_are_required(capsys, argv, missing):
    err = _run(capsys, *argv, code=2)
    assert err == ("scara-drake identify: error: the following arguments are required: "
                   f"{missing}")
