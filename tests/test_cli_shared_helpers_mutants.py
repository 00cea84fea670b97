"""Tests for the surviving mutants of the rest of scara_drake/cli/shared.py (issue 26,
docs/mutation.md): its output helpers and the arm's common inputs (the argument types are
tests/test_cli_shared_mutants.py's).

Kept apart from the CLI's other test files (created empty before the first mutmut run of
these functions) so that adding tests here re-tests only the survivors.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import scara_drake
from scara_drake.analysis import worst_case_model
from scara_drake.cli import shared
from scara_drake.cli.any_arm import check_joint_values
from scara_drake.cli.shared import CliError
from scara_drake.constants import COMPUTATION_DELAY_S, SERVO_RATE_HZ
from scara_drake.export import gains_as_dict
from scara_drake.gains import DECENTRALIZED_GAINS, FINAL_GAINS, REPORT_GAINS
from scara_drake.parameters import ScaraParameters

DATA = Path(__file__).parent / "data"


# ================================================================= output: tables, JSON
def test_a_table_left_aligns_its_first_column_and_right_aligns_the_others():
    text = shared._table(["joint", "kp", "margin_db"],
                         [["shoulder", 728.9, "6.2"], ["elbow", 5, None]])
    assert text.split("\n") == [
        "joint        kp  margin_db",
        "shoulder  728.9        6.2",
        "elbow         5       None",
    ]
    # without rows, the header alone (each column its own width)
    assert shared._table(["a", "bb"], []) == "a  bb"
    # a cell wider than its header widens the column
    assert shared._table(["q", "x"], [["wrist", 12345]]) == "q          x\nwrist  12345"


@pytest.mark.parametrize(("value", "spec", "text"), [
    (None, ".4g", "-"), (True, ".4g", "yes"), (np.bool_(False), ".4g", "no"),
    (3.14159265, ".4g", "3.142"), (np.float64(2.0e-7), ".4g", "2e-07"),
    (7, ".4g", "7"), (np.int64(123456), ".4g", "1.235e+05"), (1.23456, ".2f", "1.23"),
    (float("nan"), ".4g", "-"), (float("inf"), ".4g", "-"), (np.float64(-np.inf), ".4g", "-"),
    ("pd_lowpass", ".4g", "pd_lowpass"),
])
def test_fmt_prints_four_significant_digits_yes_no_and_a_dash_for_no_number(value, spec,
                                                                             text):
    assert shared._fmt(value, spec) == text


def test_fmt_default_is_four_significant_digits():
    assert shared._fmt(1234.5678) == "1235" and shared._fmt(0.000123456) == "0.0001235"


def test_clean_makes_every_value_plain_json():
    out = shared._clean({1: np.array([1.5, np.nan]), "t": (np.int64(3), np.bool_(True)),
                         "p": Path("a/b.csv"), "none": None, "s": "x", "inf": float("inf"),
                         "obj": complex(1, 2), "nested": [{"k": np.float32(0.5)}]})
    assert out == {"1": [1.5, None], "t": [3, True], "p": "a/b.csv", "none": None, "s": "x",
                   "inf": None, "obj": "(1+2j)", "nested": [{"k": 0.5}]}
    assert type(out["t"][0]) is int and type(out["t"][1]) is bool
    assert type(out["nested"][0]["k"]) is float


def test_the_json_envelope_and_its_printing(capsys):
    env = shared._envelope("margins", {"structure": "pd"}, rows=[1, 2])
    assert env == {"command": "margins", "schema_version": 1,
                   "version": scara_drake.__version__, "settings": {"structure": "pd"},
                   "rows": [1, 2]}
    shared._print_json({"x": np.float64(np.nan), "a": np.arange(2)})
    out = capsys.readouterr().out
    assert out == '{\n  "x": null,\n  "a": [\n    0,\n    1\n  ]\n}\n'
    assert json.loads(out) == {"x": None, "a": [0, 1]}


def test_degree_labels_and_radians():
    assert shared._deg_label([10.0, -20.5, 0.0]) == "[10,-20.5,0]"
    np.testing.assert_allclose(shared._rad([180, 90, -45]), [math.pi, math.pi / 2, -math.pi / 4],
                               rtol=1e-15)
    assert shared._rad((1, 2, 3)).dtype == float


# ================================================================= output files
def test_csv_columns_side_by_side_under_their_header(tmp_path):
    path = tmp_path / "run.csv"
    t = np.array([[0.0], [1e-3]])
    q = np.array([[0.123456789012, -2.0], [1.0 / 3.0, 4e-12]])
    assert shared._write_csv(str(path), [t, q], ["t", "q1", "q2"]) == path
    lines = path.read_text().splitlines()
    assert lines[0] == "t,q1,q2"
    assert lines[1:] == ["0,0.123456789,-2", "0.001,0.3333333333,4e-12"]
    back = np.loadtxt(path, delimiter=",", skiprows=1)
    np.testing.assert_allclose(back, np.hstack([t, q]), rtol=1e-9)


def test_a_csv_that_cannot_be_written_is_one_line_naming_the_file(tmp_path):
    target = tmp_path / "no_such_dir" / "x.csv"
    with pytest.raises(CliError) as err:
        shared._write_csv(target, [np.zeros((1, 1))], ["t"])
    assert str(err.value) == f"--csv: cannot write {target}: No such file or directory"


def test_frf_csv_holds_magnitude_in_db_and_phase_in_degrees(tmp_path):
    f = np.array([1.0, 10.0])
    G = np.zeros((2, 2, 2), dtype=complex)
    G[:, 0, 0] = [10.0, 1j]          # 20 dB, 0 deg; 0 dB, 90 deg
    G[:, 0, 1] = [-0.1, 0.0]         # -20 dB, 180 deg; a zero: -inf dB (no warning)
    G[:, 1, 0] = [1 - 1j, 2.0]
    G[:, 1, 1] = [100.0, -1j]
    with np.errstate(divide="raise"):
        path = shared._write_frf_csv(str(tmp_path / "frf.csv"), f, G, ["shoulder", "elbow"])
    header = path.read_text().splitlines()[0].split(",")
    assert header == ["freq_hz",
                      "mag_db_out_shoulder_in_shoulder", "mag_db_out_shoulder_in_elbow",
                      "mag_db_out_elbow_in_shoulder", "mag_db_out_elbow_in_elbow",
                      "phase_deg_out_shoulder_in_shoulder", "phase_deg_out_shoulder_in_elbow",
                      "phase_deg_out_elbow_in_shoulder", "phase_deg_out_elbow_in_elbow"]
    data = np.genfromtxt(path, delimiter=",", skip_header=1)
    np.testing.assert_allclose(data[:, 0], f)
    np.testing.assert_allclose(data[:, 1], [20.0, 0.0], atol=1e-9)
    assert data[0, 2] == pytest.approx(-20.0) and data[1, 2] == -np.inf
    np.testing.assert_allclose(data[:, 3], [10 * math.log10(2.0), 20 * math.log10(2.0)])
    np.testing.assert_allclose(data[:, 4], [40.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(data[:, 5], [0.0, 90.0], atol=1e-9)
    np.testing.assert_allclose(data[0, 6], 180.0)
    np.testing.assert_allclose(data[:, 7], [-45.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(data[:, 8], [0.0, -90.0], atol=1e-9)


@pytest.fixture()
def outputs():
    shared._reset_outputs()
    yield
    shared._reset_outputs()


def test_two_outputs_of_one_command_on_one_file_are_refused(tmp_path, outputs):
    a = tmp_path / "a.csv"
    assert shared._out_file("--csv", str(a), False) == a
    # the same option again (a config value and a flag) is the same output
    assert shared._out_file("--csv", str(a), False) == a
    link = tmp_path / "sub" / ".." / "a.csv"
    (tmp_path / "sub").mkdir()
    with pytest.raises(CliError) as err:
        shared._out_file("--plot", str(link), False)
    assert str(err.value) == (f"--plot: {str(link)!r} is the same file as the --csv output "
                              f"({a}); give each output its own file")
    assert shared._out_file("--plot", str(tmp_path / "b.png"), False) == tmp_path / "b.png"


def test_an_existing_output_file_needs_force(tmp_path, outputs):
    old = tmp_path / "old.csv"
    old.write_text("keep")
    with pytest.raises(CliError) as err:
        shared._out_file("--csv", str(old), False)
    assert str(err.value).startswith("--csv") and "--force" in str(err.value)
    shared._reset_outputs()
    assert shared._out_file("--csv", str(old), True) == old
    assert old.read_text() == "keep"


def test_an_output_folder_notes_the_folders_it_creates_and_a_failure_removes_them(
        tmp_path, outputs):
    deep = tmp_path / "a" / "b" / "c"
    got = shared._out_folder("--out", str(deep), False, ["*.csv"])
    assert Path(got).resolve() == deep
    other = tmp_path / "a" / "d"
    shared._out_folder("--plots", str(other), False, ["*.png"])
    assert set(shared._MISSING_FOLDERS) == {tmp_path / "a", tmp_path / "a" / "b", deep, other}
    for folder in (deep, other):
        folder.mkdir(parents=True, exist_ok=True)
    shared._remove_missing_folders()
    assert not (tmp_path / "a").exists() and shared._MISSING_FOLDERS == []
    assert tmp_path.is_dir()


def test_folders_are_removed_deepest_first_whatever_order_they_were_noted_in(tmp_path,
                                                                             outputs):
    # a folder the command created after its check, then a sub-folder checked in it
    top = tmp_path / "top"
    shared._out_folder("--out", str(top), False, ["*.csv"])
    top.mkdir()
    shared._out_folder("--plots", str(top / "plots"), False, ["*.png"])
    (top / "plots").mkdir()
    assert shared._MISSING_FOLDERS == [top, top / "plots"]
    shared._remove_missing_folders()
    assert not top.exists()


def test_a_created_folder_that_holds_a_file_is_kept(tmp_path, outputs):
    deep = tmp_path / "x" / "y"
    shared._out_folder("--out", str(deep), False, ["*.csv"])
    deep.mkdir(parents=True)
    (deep / "r.csv").write_text("1")
    shared._remove_missing_folders()           # no error: only empty folders go
    assert (deep / "r.csv").read_text() == "1"


def test_an_output_folder_holding_the_jobs_files_needs_force(tmp_path, outputs):
    (tmp_path / "r.csv").write_text("1")
    with pytest.raises(CliError) as err:
        shared._out_folder("--out", str(tmp_path), False, ["*.csv"])
    assert str(err.value).startswith("--out") and "--force" in str(err.value)
    shared._reset_outputs()
    assert shared._out_folder("--out", str(tmp_path), True, ["*.csv"]) == tmp_path
    assert shared._MISSING_FOLDERS == []
    # a folder without the job's files is fine without force
    shared._reset_outputs()
    assert shared._out_folder("--out", str(tmp_path), False, ["*.png"]) == tmp_path
    # a file where the folder should be: refused with or without force
    shared._reset_outputs()
    with pytest.raises(CliError, match="^--out"):
        shared._out_folder("--out", str(tmp_path / "r.csv"), True, ["*.csv"])


def test_path_options_are_the_file_and_folder_ones(tmp_path):
    p = argparse.ArgumentParser()
    shared._common(p)
    shared._force_option(p)
    acts = {a.dest: a for a in p._actions}
    acts["csv"] = p.add_argument("--csv", metavar="FILE.csv")
    acts["plots"] = p.add_argument("--plots", metavar="DIR")
    acts["out"] = p.add_argument("--out")
    acts["arm"] = p.add_argument("--arm", metavar="FILE")
    acts["n"] = p.add_argument("--n", metavar="N")
    acts["pair"] = p.add_argument("--pair", nargs=2, metavar=("FILE", "DIR"))
    acts["file"] = p.add_argument("file", metavar="FILE")
    is_path = {k: shared._is_path_option(a) for k, a in acts.items()}
    assert is_path == {"help": False, "json": False, "config": True, "force": False,
                       "csv": True, "plots": True, "out": True, "arm": True, "n": False,
                       "pair": False, "file": False}
    is_out = {k: shared._is_output_option(a) for k, a in acts.items()}
    assert {k for k, v in is_out.items() if v} == {"csv", "plots", "out"}


# ================================================================= option groups
def test_common_force_and_rate_options_parse_to_their_documented_defaults():
    p = argparse.ArgumentParser()
    shared._common(p)
    shared._force_option(p)
    shared._rate_options(p)
    a = p.parse_args([])
    assert (a.json, a.config, a.force, a.delay_ms, a.no_flexible) == (False, None, False,
                                                                      None, False)
    assert a.sample_rate_hz == SERVO_RATE_HZ == 1000.0
    a = p.parse_args(["--json", "--config", "c.toml", "--force", "--sample-rate-hz", "4000",
                      "--delay-ms", "0.1", "--no-flexible"])
    assert (a.json, a.config, a.force, a.no_flexible) == (True, "c.toml", True, True)
    assert a.sample_rate_hz == 4000.0 and isinstance(a.sample_rate_hz, float)
    assert a.delay_ms == 0.1 and isinstance(a.delay_ms, float)
    for argv in (["--delay-ms", "-1"], ["--sample-rate-hz", "0"], ["--force", "yes"]):
        with pytest.raises(SystemExit):
            p.parse_args(argv)
    rigid = argparse.ArgumentParser()
    shared._rate_options(rigid, flexible=False)
    assert not any(a.dest == "no_flexible" for a in rigid._actions)


def test_the_force_option_takes_the_commands_help_text():
    p = argparse.ArgumentParser()
    shared._force_option(p, "replace the report folder's files")
    (force,) = [a for a in p._actions if a.dest == "force"]
    assert force.help == "replace the report folder's files"
    q = argparse.ArgumentParser()
    shared._force_option(q)
    (default,) = [a for a in q._actions if a.dest == "force"]
    assert default.help and default.help != force.help


def test_gain_options_parse_report_or_final_and_one_or_three_frequencies():
    p = argparse.ArgumentParser()
    shared._gain_options(p)
    a = p.parse_args([])
    assert a.gains == "report"
    assert (a.wd_hz, a.observer_hz, a.corrector_hz, a.lowpass_hz) == (None,) * 4
    assert p.parse_args(["--gains", "final"]).gains == "final"
    assert p.parse_args(["--gains", "report"]).gains == "report"
    with pytest.raises(SystemExit):
        p.parse_args(["--gains", "tuned"])
    a = p.parse_args(["--wd-hz", "10", "--observer-hz", "1,2,3", "--corrector-hz", "40",
                      "--lowpass-hz", "120,130,140"])
    for name, values in (("wd_hz", (10.0,)), ("observer_hz", (1.0, 2.0, 3.0)),
                         ("corrector_hz", (40.0,)), ("lowpass_hz", (120.0, 130.0, 140.0))):
        got = getattr(a, name)
        assert isinstance(got, shared.Angles) and tuple(got) == values


def test_gain_values_become_the_scara_triples_after_parsing_or_the_arms_per_joint_values():
    p = argparse.ArgumentParser()
    p.add_argument("--wd-hz", type=shared._gain_values_type())
    p.add_argument("--arm", default=None)
    a = p.parse_args(["--wd-hz", "10"])
    check_joint_values(p, a)
    assert a.wd_hz == 10.0                    # one value for every joint (_positive_triple)
    a = p.parse_args(["--wd-hz", "10,12,14"])
    check_joint_values(p, a)
    assert a.wd_hz == (10.0, 12.0, 14.0)
    for bad in ("0", "1,2"):
        with pytest.raises(SystemExit):
            check_joint_values(p, p.parse_args(["--wd-hz", bad]))
    # with --arm (4 joints): one positive frequency for all joints, or four
    arm = str(DATA / "four_link.urdf")
    for ok in ("10", "1,2,3,4"):
        a = p.parse_args(["--wd-hz", ok, "--arm", arm])
        check_joint_values(p, a)
        assert tuple(a.wd_hz) == tuple(float(v) for v in ok.split(","))
    with pytest.raises(SystemExit):
        check_joint_values(p, p.parse_args(["--wd-hz", "1,2,3", "--arm", arm]))


def test_a_repeated_option_replaces_the_configured_list():
    p = argparse.ArgumentParser()
    p.add_argument("--freq", action=shared._Repeat, type=float)
    p.set_defaults(freq=[1.0, 2.0])          # e.g. a config file's list
    assert p.parse_args([]).freq == [1.0, 2.0]
    assert p.parse_args(["--freq", "5"]).freq == [5.0]
    assert p.parse_args(["--freq", "5", "--freq", "6", "--freq", "7"]).freq == [5.0, 6.0, 7.0]


# ================================================================= errors naming options
def test_a_library_error_blames_the_options_it_names_in_its_order():
    kw = {"wd_hz": "--wd-hz", "lowpass_hz": "--lowpass-hz", "kp": "--kp"}
    assert shared._blamed("lowpass_hz 5 is below wd_hz", "--x", kw) == "--lowpass-hz, --wd-hz"
    assert shared._blamed("wd_hz bad; wd_hz again", "--x", kw) == "--wd-hz"
    # whole words only: not g.kp, kpx or wd_hz2
    assert shared._blamed("g.kp and kpx and wd_hz2", "--x", kw) == "--x"
    assert shared._blamed("no option here", "--payload", {}) == "--payload"
    with pytest.raises(CliError) as err:
        with shared._option("--x", kw):
            raise ValueError("kp must be positive, got -1")
    assert str(err.value) == "--kp: kp must be positive, got -1"


# ================================================================= the arm's common inputs
@pytest.mark.parametrize(("rate", "delay_ms", "expected"), [
    (1000.0, None, COMPUTATION_DELAY_S), (1000.0, 0.5, 5e-4), (1000.0, 0.0, 0.0),
    (4000.0, 0.2, 2e-4), (4000.0, None, COMPUTATION_DELAY_S),
])
def test_the_computation_delay_is_tc_or_the_given_milliseconds(rate, delay_ms, expected):
    assert COMPUTATION_DELAY_S == pytest.approx(5 / 24 * 1e-3)
    assert shared._delay_s(SimpleNamespace(delay_ms=delay_ms), rate) == pytest.approx(
        expected, rel=1e-12)


def test_a_delay_of_one_period_or_more_is_refused_naming_the_option():
    with pytest.raises(CliError) as err:
        shared._delay_s(SimpleNamespace(delay_ms=1.0), 1000.0)
    assert str(err.value) == ("--delay-ms: must lie in [0, 1) ms (one servo period at "
                              "1000 Hz), got 1")
    with pytest.raises(CliError) as err:
        shared._delay_s(SimpleNamespace(delay_ms=0.3), 4000.0)
    assert str(err.value) == ("--delay-ms: must lie in [0, 0.25) ms (one servo period at "
                              "4000 Hz), got 0.3")
    # the default Tc = 0.2083 ms is beyond the period of 5 kHz
    with pytest.raises(CliError) as err:
        shared._delay_s(SimpleNamespace(delay_ms=None), 5000.0)
    assert str(err.value) == ("--sample-rate-hz: the default computation delay 0.2083 ms "
                              "must stay below one period (0.2 ms); lower the rate or give "
                              "--delay-ms")


def test_the_plant_carries_the_payload_at_r3_and_the_nominal_does_not():
    nominal = ScaraParameters.nominal()
    plant, nom = shared._plant_params(0.0)
    assert plant == nominal and nom == nominal
    plant, nom = shared._plant_params(0.5)
    assert nom == nominal
    # eqs. G.1-G.2: m3p = m3 + mp, L3p = (m3 L3 + mp R3) / m3p
    assert plant.m3 == pytest.approx(nominal.m3 + 0.5, rel=1e-12)
    assert plant.L3 == pytest.approx((nominal.m3 * nominal.L3 + 0.5 * nominal.R3)
                                     / (nominal.m3 + 0.5), rel=1e-12)
    assert plant == nominal.with_payload(0.5, nominal.R3)
    with pytest.raises(CliError) as err:
        shared._plant_params(float("inf"))
    assert str(err.value).startswith("--payload: payload mass must be finite")


def test_the_worst_model_is_app_gs_pattern_around_the_given_nominal():
    q = np.radians([30.0, 60.0, 0.0])
    heavy = ScaraParameters.nominal().with_payload(1.0, ScaraParameters.nominal().R3)
    assert shared._worst_model(q, 0.03, heavy) == worst_case_model(q, 0.03, params=heavy)
    with pytest.raises(CliError) as err:
        shared._worst_model(q, -0.1, heavy)
    assert str(err.value) == "--model-error: error must be finite and non-negative, got -0.1"


def _args(gains="report", **given):
    names = ("wd_hz", "observer_hz", "corrector_hz", "lowpass_hz")
    return SimpleNamespace(gains=gains, **{n: given.get(n) for n in names})


@pytest.mark.parametrize("structure", ["pd", "pd_lowpass", "observer_corrector"])
def test_base_gains_are_tables_i1_to_i3_and_decentralized_is_table_j1(structure):
    assert shared._gains(structure, _args()) == REPORT_GAINS[structure]
    assert shared._gains("decentralized", _args()) == DECENTRALIZED_GAINS
    assert shared._gains("pd", _args("final")) == FINAL_GAINS


def test_decentralized_takes_only_a_lowpass():
    g = shared._gains("decentralized", _args(lowpass_hz=(90.0, 100.0, 110.0)))
    assert g == dataclasses.replace(DECENTRALIZED_GAINS, lowpass_hz=(90.0, 100.0, 110.0))
    assert g.kp == DECENTRALIZED_GAINS.kp and g.lowpass_hz == (90.0, 100.0, 110.0)
    with pytest.raises(CliError) as err:
        shared._gains("decentralized", _args("final"))
    assert str(err.value) == ("--gains: 'final' (Table 6.1) is a pd design; decentralized "
                              "uses Table J.1")
    for name in ("wd_hz", "observer_hz", "corrector_hz"):
        with pytest.raises(CliError) as err:
            shared._gains("decentralized", _args(**{name: 10.0}))
        option = "--" + name.replace("_", "-")
        assert str(err.value) == (f"{option}: not a gain of the decentralized structure "
                                  "(Table J.1 PD in torque units)")
    with pytest.raises(CliError, match="^--lowpass-hz: "):
        shared._gains("decentralized", _args(lowpass_hz=-5.0))


def test_final_gains_are_a_pd_design():
    for structure in ("pd_lowpass", "observer_corrector"):
        with pytest.raises(CliError) as err:
            shared._gains(structure, _args("final"))
        assert str(err.value) == f"--gains: 'final' (Table 6.1) is a pd design, not {structure}"


def test_wd_hz_places_the_poles_in_place_of_table_6_1s_counts():
    g = shared._gains("pd", _args("final", wd_hz=(10.0, 11.0, 12.0)))
    assert g.wd_hz == (10.0, 11.0, 12.0)
    assert g.kp_override is None and g.kd_override is None
    assert FINAL_GAINS.kp_override is not None and FINAL_GAINS.kd_override is not None
    # kp = wd^2 (rad/s), kd = 2 zeta wd: the placement, not the counts
    np.testing.assert_allclose(g.kp, (2 * np.pi * np.array([10.0, 11.0, 12.0])) ** 2)
    assert g.ki == FINAL_GAINS.ki and g.lowpass_hz == FINAL_GAINS.lowpass_hz
    r = shared._gains("pd_lowpass", _args(wd_hz=7.0))
    assert r == REPORT_GAINS["pd_lowpass"].replace(wd_hz=7.0)
    with pytest.raises(CliError, match="^--wd-hz: "):
        shared._gains("pd", _args(wd_hz=-1.0))


def test_observer_and_corrector_frequencies_belong_to_observer_corrector():
    base = REPORT_GAINS["observer_corrector"]
    g = shared._gains("observer_corrector", _args(observer_hz=(50.0, 60.0, 70.0),
                                                   corrector_hz=5.0))
    assert g == base.replace(observer_hz=(50.0, 60.0, 70.0), corrector_hz=5.0)
    assert g.wd_hz == base.wd_hz
    only = shared._gains("observer_corrector", _args(corrector_hz=5.0))
    assert only.observer_hz == base.observer_hz and only.corrector_hz != base.corrector_hz
    for name in ("observer_hz", "corrector_hz"):
        option = "--" + name.replace("_", "-")
        for structure in ("pd", "pd_lowpass"):
            with pytest.raises(CliError) as err:
                shared._gains(structure, _args(**{name: 10.0}))
            assert str(err.value) == (f"{option}: only the observer_corrector structure has "
                                      f"it, not {structure}")
        with pytest.raises(CliError, match=f"^{option}: "):
            shared._gains("observer_corrector", _args(**{name: -1.0}))


def test_a_lowpass_needs_pd_lowpass_or_the_final_feedback_lowpass():
    g = shared._gains("pd_lowpass", _args(lowpass_hz=80.0))
    assert g == REPORT_GAINS["pd_lowpass"].replace(lowpass_hz=80.0)
    f = shared._gains("pd", _args("final", lowpass_hz=(90.0, 95.0, 99.0)))
    assert f == FINAL_GAINS.replace(lowpass_hz=(90.0, 95.0, 99.0))
    assert f.lowpass_on == "feedback" and f.kp_override == FINAL_GAINS.kp_override
    for structure in ("pd", "observer_corrector"):
        with pytest.raises(CliError) as err:
            shared._gains(structure, _args(lowpass_hz=80.0))
        assert str(err.value) == (f"--lowpass-hz: the {structure} structure has no lowpass "
                                  "(use pd_lowpass, or --gains final)")
    with pytest.raises(CliError, match="^--lowpass-hz: "):
        shared._gains("pd_lowpass", _args(lowpass_hz=0.0))


def test_gain_settings_are_the_exported_dictionary():
    assert shared._gains_settings(FINAL_GAINS) == gains_as_dict(FINAL_GAINS)
    assert shared._gains_settings(FINAL_GAINS) != gains_as_dict(REPORT_GAINS["pd"])


def test_every_shared_option_is_explained_in_help_with_its_unit():
    # the CLI's convention (scara_drake.cli): every option has a help line, frequencies
    # in [Hz], the delay in [ms]; the gains form a group of their own in --help
    p = argparse.ArgumentParser()
    shared._common(p)
    shared._force_option(p)
    shared._rate_options(p)
    shared._gain_options(p)
    actions = {a.dest: a for a in p._actions}
    for dest, action in actions.items():
        assert isinstance(action.help, str) and action.help.strip(), dest
    for dest in ("sample_rate_hz", "wd_hz", "observer_hz", "corrector_hz", "lowpass_hz"):
        assert "[Hz]" in actions[dest].help, dest
    assert "[ms]" in actions["delay_ms"].help
    (gains,) = [g for g in p._action_groups if actions["wd_hz"] in g._group_actions]
    assert gains.title and gains is not p._optionals
    assert {a.dest for a in gains._group_actions} == {"gains", "wd_hz", "observer_hz",
                                                      "corrector_hz", "lowpass_hz"}


def test_fmt_default_spec_writes_small_numbers_with_a_lower_case_exponent():
    assert shared._fmt(2.5e-7) == "2.5e-07" and shared._fmt(6.02e23) == "6.02e+23"


def test_a_table_row_longer_than_its_header_is_an_error_not_cut():
    with pytest.raises(ValueError):
        shared._table(["a", "b"], [["1", "2", "3"]])


def test_one_option_may_name_its_folder_twice_but_another_output_may_not(tmp_path, outputs):
    out = tmp_path / "report"
    shared._out_folder("--out", str(out), False, ["*.md"])
    shared._out_folder("--out", str(out), False, ["*.md"])   # config value, then the flag
    with pytest.raises(CliError) as err:
        shared._out_file("--csv", str(out), False)
    assert str(err.value).startswith(f"--csv: {str(out)!r} is the same file as the --out "
                                     "output")
