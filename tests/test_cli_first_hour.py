"""Issue 20, what a new user hit in the first hour (items 1, 3, 4, 6, 12): the command line's
defaults reproduce the report, its exit codes say FAILED, ``report --json`` exists, and the
CLI alone goes from an excitation to an estimate. Every test failed before its fix.
"""

from __future__ import annotations

import argparse
import inspect
import json

import numpy as np
import pytest

from scara_drake import ScaraParameters, report
from scara_drake.analysis.decoupling import worst_case_decoupling
from scara_drake.cli import build_parser, main
from scara_drake.studies import tables_i
from scara_drake.studies.vertical import SECTION_7_3_INITIAL_MASS_KG
from scara_drake.vertical import build_vertical_loop, step_reference


def _run_json(capsys, *argv, code=0):
    assert main([*argv, "--json"]) == code
    return json.loads(capsys.readouterr().out)


def _defaults(command: str) -> dict:
    sub = next(a for a in build_parser()._actions
               if isinstance(a, argparse._SubParsersAction))
    return vars(sub.choices[command].parse_args([]))


# ------------------------------------------------------------------ item 1: vertical
def test_vertical_defaults_are_section_7_3s_plant():
    """The API and the command default to the memoryless friction of section 7.3 (stiction
    an option), the command's MRAC to the 17 kg start the report's 6 mm needs."""
    ref = step_reference(0.01)
    default = build_vertical_loop("mrac", ref)
    assert default.integration_step_s == build_vertical_loop(
        "mrac", ref, stiction=False).integration_step_s
    assert default.integration_step_s != build_vertical_loop(
        "mrac", ref, stiction=True).integration_step_s
    args = _defaults("vertical")
    assert args["stiction"] is False and args["initial_mass"] is None


def test_vertical_readme_example_moves_the_stage(capsys):
    """README "The vertical stage": about 6 mm max error, the estimate near 20.5 kg, final
    error below 1 mm (section 7.3); before, the stiction default gave 13.7 / -10.4 mm."""
    out = _run_json(capsys, "vertical", "--controller", "mrac", "--step", "0.01",
                    "--lam", "10", "--gamma", "30")
    met = out["metrics"]
    assert met["max_error_m"] == pytest.approx(0.006, rel=0.1)
    assert abs(met["final_error_m"]) < 1e-3
    assert met["final_mass_estimate_kg"] == pytest.approx(20.5, abs=0.2)
    assert out["settings"]["initial_mass_kg"] == SECTION_7_3_INITIAL_MASS_KG
    assert out["settings"]["plant_friction"]["stiction"] is False
    # the defaults that differ from what a user may expect are said, one line each
    assert any("memoryless" in n for n in out["notes"])
    assert any("17 kg" in n for n in out["notes"])


# ------------------------------------------------------------------ item 3: requirements
def test_requirements_exit_code_says_failed(capsys):
    """Table I.2's observer-corrector misses 10 Hz (elbow about 7 Hz): exit 1; with a 1 Hz
    floor the same gains pass: exit 0."""
    argv = ["requirements", "--structure", "observer_corrector", "--gains", "report",
            "--q", "45,45,45", "--n-freq", "200"]
    out = _run_json(capsys, *argv, code=1)
    assert out["passed"] is False and out["bandwidth_ok"] is False
    assert main(argv) == 1
    assert "FAILED" in capsys.readouterr().out
    out = _run_json(capsys, *argv, "--min-bandwidth-hz", "1", code=0)
    assert out["passed"] is True


# ------------------------------------------------------------------ item 4: report --json
def test_report_json_summary(capsys, monkeypatch, tmp_path):
    """``report --json``: the files written, run time, the requirements verdicts and each
    table's numbers, stdout nothing but the JSON (two fast sections and a verdict here)."""
    verdict = ("Mission requirements (section 1.1) for the tuned observer-corrector: "
               "decoupled: yes (worst margin 7.3 dB at extended); bandwidth > 10 Hz: NO "
               "(lowest shoulder 12.0 Hz (extended), elbow 6.9 Hz (folded), wrist 11.0 Hz "
               "(folded)); stable in every configuration: yes.")
    monkeypatch.setattr(report, "SECTIONS", [report.section_parameters,
                                             lambda w, p: w.text(verdict),
                                             report.section_assumptions])
    out = _run_json(capsys, "report", "--quick", "--out", str(tmp_path / "rep"))
    assert out["command"] == "report" and out["n_files"] == len(out["files"]) > 0
    for f in out["files"]:
        assert (tmp_path / "rep" / f.rsplit("/", 1)[-1]).exists()
    assert out["run_time_s"] > 0 and out["quick"] is True
    assert out["requirements"] == [{"text": verdict, "passed": False}]
    # each table's numbers as the CSV beside it holds them
    name, table = next(iter(out["tables"].items()))
    csv = (tmp_path / "rep" / f"{name}.csv").read_text().splitlines()
    assert csv[0].split(",") == table["header"]
    first = csv[1].split(",")
    for cell, value in zip(first, table["rows"][0], strict=True):
        if isinstance(value, float):
            assert value == pytest.approx(float(cell), rel=5e-4)


# ------------------------------------------------------------------ item 6: report's settings
def test_tune_defaults_are_tables_i_settings(capsys):
    """``tune`` tunes with the 7 % worst case and the bisection of Tables I.1-I.3 (the report's
    wrist 29.2 Hz, not a perfect model's 38.0 Hz), and says so."""
    sig = inspect.signature(tables_i).parameters
    args = _defaults("tune")
    assert args["model_error"] == sig["model_error"].default
    assert args["iterations"] == sig["iterations"].default
    out = _run_json(capsys, "tune", "--structure", "pd", "--q", "180,180,180",
                    "--iterations", "2", "--n-freq", "100")
    assert out["settings"]["model_error"] == 0.07 and "7 % worst-case" in out["note"]


def test_sweep_default_is_table_g2_per_input(capsys):
    """``sweep``'s gains table is Table G.2's: input i's column at input i's own worst
    corner (elbow 12.11 dB, not the all-input corner's 13.20 dB)."""
    out = _run_json(capsys, "sweep", "--error", "0.07", "--q", "180,180,180",
                    "--no-interior")
    assert out["settings"]["input_joint"] == "each"
    for i in range(3):
        wc = worst_case_decoupling(0.07, [np.pi] * 3, input_joint=i, check_interior=False)
        np.testing.assert_allclose(np.asarray(out["velocity_gains_db"])[:, i],
                                   wc.velocity_gains_db[:, i], rtol=1e-12)
        assert out["per_input_margin_db"][i] == pytest.approx(wc.margin_db, rel=1e-12)
    every = worst_case_decoupling(0.07, [np.pi] * 3, check_interior=False)
    assert out["margin_db"] == pytest.approx(every.margin_db, rel=1e-12)
    assert "Table G.2" in out["note"]


# ------------------------------------------------------------------ item 12: identification
def test_excitation_to_estimate_from_the_command_line(capsys, tmp_path):
    """``simulate --excitation 20 --csv f`` then ``identify --method ls --data f`` with the
    tau shift simulate reports: the nominal robot's base parameters within the accuracy
    docs/identification.md states for a 20 s closed-loop run (0.03 %; measured 3e-5)."""
    f = tmp_path / "run.csv"
    sim = _run_json(capsys, "simulate", "--excitation", "20", "--csv", str(f))
    assert sim["status"]["completed"] and sim["settings"]["motion"]["condition_number"] < 2
    shift = sim["settings"]["motion"]["tau_shift_s"]
    est = _run_json(capsys, "identify", "--method", "ls", "--data", str(f),
                    "--tau-shift-ms", f"{shift * 1e3:.9g}")
    truth = np.asarray(ScaraParameters.nominal().bps())
    got = np.array([est["bps"][f"a{i}"] for i in range(1, 7)])
    assert np.max(np.abs(got / truth - 1)) < 3e-4
