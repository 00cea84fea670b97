"""What the SCARA's ``simulate --csv``, ``frf`` and ``sweep`` give for a command line (issue
26, the CLI's argument checks; docs/mutation.md): the defaults ``--help`` documents after
parsing, in SI; frf's responses against App. B's coupled and section 6.1's decoupled FRF of
the library at the same configuration, payload (eqs. G.1-G.3) and worst model (App. G);
the ``--f-min`` / ``--f-max`` rule at its edge; simulate's CSV columns holding the run's
signals; each refusal on one line naming its option (exit 2)."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from cli_capture import cli_error, cli_json

from scara_drake import cli
from scara_drake.analysis import worst_case_model
from scara_drake.analysis.decoupling import coupled_frf, decoupled_frf
from scara_drake.cli import arm as cli_arm
from scara_drake.cli.app import _parse, build_parser
from scara_drake.constants import APP_G_ERROR
from scara_drake.lti.model import freqs_log
from scara_drake.parameters import ScaraParameters

JOINTS = ("shoulder", "elbow", "wrist")


def _arr(x) -> np.ndarray:
    """A JSON array back to floats (null, a zero's -inf dB, as -inf)."""
    return np.array(json.loads(json.dumps(x).replace("null", "-1e999")), dtype=float)


def _db(x):
    with np.errstate(divide="ignore"):
        return 20 * np.log10(np.abs(x))


# ------------------------------------------------------------------ the parsers' defaults
def test_frf_and_sweep_defaults_are_the_documented_ones():
    p = build_parser()
    a = _parse(p, ["frf"])
    assert (tuple(a.q), a.kind, a.model_error, a.payload, a.flexible) == (
        (180.0, 180.0, 180.0), "decoupled", 0.0, 0.0, False)
    assert (a.f_min, a.f_max, a.n, list(a.at), a.csv) == (1.0, 500.0, 200, [1.0, 10.0, 100.0],
                                                         None)
    s = _parse(build_parser(), ["sweep"])
    assert (s.error, tuple(s.q), list(s.freq_hz), s.input_joint, s.payload) == (
        APP_G_ERROR, (180.0, 180.0, 180.0), [10.0], "each", 0.0)
    assert (s.flexible, s.no_interior, s.executor) == (False, False, "auto")
    m = _parse(build_parser(), ["simulate"])
    assert (m.duration, m.csv, m.strict, m.force, m.json) == (None, None, False, False, False)


def test_the_help_says_the_defaults(capsys):
    assert cli.main(["frf", "--help"]) == 0
    h = " ".join(capsys.readouterr().out.split())
    for text in ("configuration [deg] (default: 180,180,180)", "(default: decoupled)",
                 "lowest frequency [Hz] (default: 1.0)", "highest frequency [Hz] "
                 "(default: 500.0)", "log-spaced frequencies (default: 200)",
                 "(evaluated exactly) (default: 1,10,100)", "unknown to the decoupler "
                 "(default: 0.0)"):
        assert text in h, text
    assert cli.main(["sweep", "--help"]) == 0
    h = " ".join(capsys.readouterr().out.split())
    for text in (f"model error fraction (default: {APP_G_ERROR})",
                 "the margin is the minimum over them (default: 10)", "(default: auto)"):
        assert text in h, text
    assert cli.main(["simulate", "--help"]) == 0
    h = " ".join(capsys.readouterr().out.split())
    assert "simulated time [s], at most 600 (default: the motion plus 1 s)" in h


@pytest.mark.parametrize(("argv", "option"), [
    (["frf", "--model-error", "1"], "--model-error"), (["frf", "--payload", "-0.1"],
                                                      "--payload"),
    (["frf", "--f-min", "0"], "--f-min"), (["frf", "--n", "1"], "--n"),
    (["frf", "--at", "0"], "--at"), (["frf", "--kind", "rigid"], "--kind"),
    (["sweep", "--error", "1"], "--error"), (["sweep", "--payload", "-1"], "--payload"),
    (["sweep", "--freq-hz", "0"], "--freq-hz"), (["sweep", "--input-joint", "z"],
                                                 "--input-joint"),
    (["sweep", "--executor", "gpu"], "--executor"), (["simulate", "--duration", "601"],
                                                     "--duration")])
def test_each_option_outside_its_range_is_refused_by_name(capsys, argv, option):
    err = cli_error(capsys, *argv)
    assert err.startswith(f"scara-drake {argv[0]}: error: argument {option}"), err


def test_each_option_at_its_edge_parses():
    a = _parse(build_parser(), ["frf", "--model-error", "0.999", "--payload", "0", "--n",
                                "2", "--f-min", "1e-3"])
    assert (a.model_error, a.payload, a.n, a.f_min) == (0.999, 0.0, 2, 1e-3)
    s = _parse(build_parser(), ["sweep", "--error", "0", "--input-joint", "all"])
    assert (s.error, s.input_joint) == (0.0, "all")
    assert _parse(build_parser(), ["simulate", "--duration", "600"]).duration == 600.0


# ------------------------------------------------------------------ frf
def test_frf_json_is_the_librarys_decoupled_frf(capsys):
    doc = cli_json(capsys, "frf", "--n", "5", "--at", "100,10,10")
    q = np.radians([180.0] * 3)
    f = freqs_log(1.0, 500.0, 5)
    assert doc["settings"] == {"kind": "decoupled", "q_rad": pytest.approx(q, rel=1e-15),
                               "model_error": 0.0, "payload_kg": 0.0, "flexible": False,
                               "f_min_hz": 1.0, "f_max_hz": 500.0, "n": 5}
    assert doc["input_unit"] == "rad/s^2" and doc["output_unit"] == "rad"
    assert doc["layout"] == "[frequency][output][input]" and doc["joints"] == list(JOINTS)
    assert doc["freqs_hz"] == pytest.approx(f, rel=1e-15)
    G = decoupled_frf(q, f)
    assert _arr(doc["magnitude_db"]) == pytest.approx(_db(G), rel=1e-12)
    assert np.array(doc["phase_deg"]) == pytest.approx(np.degrees(np.angle(G)), rel=1e-12,
                                                       abs=1e-9)
    # --at sorted, each once, evaluated exactly: section 6.1's -71.93 dB at 10 Hz
    assert [h["freq_hz"] for h in doc["highlights"]] == [10.0, 100.0]
    H = decoupled_frf(q, np.array([10.0, 100.0]))
    assert np.array(doc["highlights"][0]["magnitude_db"]) == pytest.approx(_db(H[0]),
                                                                           rel=1e-12)
    assert np.array(doc["highlights"][1]["phase_deg"]) == pytest.approx(
        np.degrees(np.angle(H[1])), rel=1e-12, abs=1e-9)
    assert doc["highlights"][0]["magnitude_db"][0][0] == pytest.approx(-71.93, abs=0.01)
    assert doc["csv"] is None


def test_frf_coupled_with_a_payload_and_flexible_modes(capsys):
    doc = cli_json(capsys, "frf", "--kind", "coupled", "--q", "10,20,30", "--payload", "0.5",
                "--flexible", "--f-min", "2", "--f-max", "50", "--n", "7", "--at", "5")
    q = np.radians([10.0, 20.0, 30.0])
    f = freqs_log(2.0, 50.0, 7)
    nominal = ScaraParameters.nominal()
    plant = nominal.with_payload(0.5, nominal.R3)
    G = coupled_frf(q, f, params=plant, flexible=True)
    assert doc["input_unit"] == "N m"
    assert _arr(doc["magnitude_db"]) == pytest.approx(_db(G), rel=1e-12)
    assert not np.allclose(G, coupled_frf(q, f), rtol=1e-3)       # the payload is felt
    assert doc["settings"]["payload_kg"] == 0.5 and doc["settings"]["flexible"] is True
    assert doc["settings"]["f_min_hz"] == 2.0 and doc["settings"]["n"] == 7


def test_frf_decoupled_with_a_payload_and_a_worst_model(capsys):
    doc = cli_json(capsys, "frf", "--q", "0,90,0", "--payload", "0.3", "--model-error", "0.05",
                "--n", "3", "--at", "10")
    q = np.radians([0.0, 90.0, 0.0])
    f = freqs_log(1.0, 500.0, 3)
    nominal = ScaraParameters.nominal()
    G = decoupled_frf(q, f, plant_params=nominal.with_payload(0.3, nominal.R3),
                      model_params=worst_case_model(q, 0.05, params=nominal))
    assert _arr(doc["magnitude_db"]) == pytest.approx(_db(G), rel=1e-12)
    assert doc["settings"]["model_error"] == 0.05


def test_frf_text_and_csv(capsys, tmp_path):
    csv = tmp_path / "g.csv"
    assert cli.main(["frf", "--kind", "coupled", "--payload", "0.5", "--flexible", "--n",
                     "4", "--at", "10", "--csv", str(csv)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == ("frf coupled at q = [180,180,180] deg: N m -> rad, |G| [dB] per "
                        "[output, input], payload 0.5 kg, flexible")
    assert lines[1:3] == ["", "10 Hz"]
    q = np.radians([180.0] * 3)
    nominal = ScaraParameters.nominal()
    H = coupled_frf(q, np.array([10.0]), params=nominal.with_payload(0.5, nominal.R3),
                    flexible=True)[0]
    assert lines[3].split() == ["in", "shoulder", "in", "elbow", "in", "wrist"]
    for o, name in enumerate(JOINTS):
        assert lines[4 + o].split() == ["out", name, *(f"{_db(H[o, i]):.2f}"
                                                       for i in range(3))]
    assert lines[-1] == f"wrote {csv} (4 frequencies 1-500 Hz)"
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert rows.shape[0] == 4
    assert cli.main(["frf", "--model-error", "0.05", "--n", "2", "--at", "10"]) == 0
    assert capsys.readouterr().out.splitlines()[0] == (
        "frf decoupled at q = [180,180,180] deg: rad/s^2 -> rad, |G| [dB] per [output, "
        "input], model error 0.05")


@pytest.mark.parametrize(("argv", "line"), [
    (["--f-min", "10", "--f-max", "10"], "--f-max: must exceed --f-min (10 Hz), got 10"),
    (["--f-min", "10", "--f-max", "5"], "--f-max: must exceed --f-min (10 Hz), got 5"),
    (["--kind", "coupled", "--model-error", "0.05"],
     "--model-error: applies to --kind decoupled (the coupled arm has no decoupler)")])
def test_frf_refusals(capsys, argv, line):
    assert cli_error(capsys, "frf", *argv) == f"scara-drake frf: error: {line}"


def test_frf_f_max_just_above_f_min_and_coupled_without_error_run(capsys):
    doc = cli_json(capsys, "frf", "--f-min", "10", "--f-max", "10.001", "--n", "2", "--at", "10")
    assert doc["freqs_hz"] == pytest.approx([10.0, 10.001], rel=1e-12)
    doc = cli_json(capsys, "frf", "--kind", "coupled", "--model-error", "0", "--n", "2")
    assert doc["settings"]["model_error"] == 0.0 and doc["input_unit"] == "N m"


def test_frf_refuses_an_existing_csv_without_force(capsys, tmp_path):
    csv = tmp_path / "g.csv"
    csv.write_text("old")
    err = cli_error(capsys, "frf", "--n", "2", "--csv", str(csv))
    assert err.startswith("scara-drake frf: error: --csv") and csv.read_text() == "old"


def test_frf_at_a_singular_configuration_blames_q(capsys, monkeypatch):
    def bad(*a, **k):
        raise ValueError("q is singular")
    monkeypatch.setattr(cli_arm, "coupled_frf", bad)
    monkeypatch.setattr(cli_arm, "decoupled_frf", bad)
    for kind in ("coupled", "decoupled"):
        assert cli_error(capsys, "frf", "--kind", kind, "--n", "2") == (
            "scara-drake frf: error: --q: q is singular")


# ------------------------------------------------------------------ simulate --csv
def _spy_on_simulate(monkeypatch) -> list:
    """The runs the CLI's simulate makes, in order (the real simulate, recorded)."""
    runs = []
    real = cli_arm.simulate

    def spy(*a, **k):
        runs.append(real(*a, **k))
        return runs[-1]
    monkeypatch.setattr(cli_arm, "simulate", spy)
    return runs


def test_simulates_csv_holds_the_runs_signals(capsys, tmp_path, monkeypatch):
    runs = _spy_on_simulate(monkeypatch)
    csv = tmp_path / "run.csv"
    doc = cli_json(capsys, "simulate", "--duration", "0.02", "--csv", str(csv))
    assert doc["csv"] == str(csv)
    res = runs[-1]
    header = csv.read_text().splitlines()[0].split(",")
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    groups = [("q", "rad"), ("q_ref", "rad"), ("error", "rad"), ("tau", "Nm"),
              ("dac_counts", "counts"), ("qd_ref", "rad_s"), ("qd_raw", "rad_s"),
              ("qd_lowpass", "rad_s"), ("qd_observed", "rad_s"), ("qd_substitute", "rad_s")]
    want = ["t_s"]
    for sig, unit in groups:
        if sig == "error" or res.signals.get(sig) is not None:
            want += [f"{sig}_{j}_{unit}" for j in JOINTS]
    assert header == want and len(want) == 28           # observer-corrector: no lowpass
    np.testing.assert_allclose(data[:, 0], res.t, rtol=1e-12)
    for k, name in enumerate(header[1:], start=1):
        joint = next(j for j in JOINTS if f"_{j}_" in name)
        sig, j = name.split(f"_{joint}_")[0], JOINTS.index(joint)
        ref = res.error if sig == "error" else res.signals[sig]
        np.testing.assert_allclose(data[:, k], np.asarray(ref)[:, j], rtol=1e-9, atol=1e-15)
    assert cli.main(["simulate", "--duration", "0.02", "--csv", str(csv), "--force"]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == f"wrote {csv}"


def test_write_sim_csv_skips_the_signals_a_run_lacks_and_blames_csv(tmp_path):
    t = np.arange(3) * 1e-3
    three = np.arange(9.0).reshape(3, 3)
    res = SimpleNamespace(t=t, error=three + 100, signals={"q": three, "tau": three * 2,
                                                           "qd_lowpass": None})
    path = cli_arm._write_sim_csv(res, str(tmp_path / "a.csv"))
    lines = path.read_text().splitlines()
    assert lines[0].split(",") == ["t_s", *(f"q_{j}_rad" for j in JOINTS),
                                   *(f"error_{j}_rad" for j in JOINTS),
                                   *(f"tau_{j}_Nm" for j in JOINTS)]
    np.testing.assert_allclose(np.loadtxt(path, delimiter=",", skiprows=1)[1],
                               [1e-3, 3, 4, 5, 103, 104, 105, 6, 8, 10])
    bad = SimpleNamespace(t=t, error=np.zeros((2, 3)), signals={})
    with pytest.raises(cli.CliError, match=r"^--csv: "):
        cli_arm._write_sim_csv(bad, str(tmp_path / "b.csv"))
    assert math.isfinite(float(lines[1].split(",")[0]))


# ---------------------------------------------------------------- added after the first run
def test_frf_arm_is_the_arms_rigid_frf_and_refuses_the_scara_options(capsys):
    """``frf --arm``: the two-link arm's coupled FRF (App. B on its own model) at its q,
    two joints; ``--flexible`` and ``--payload`` are the SCARA's, refused by name."""
    from test_arm_cli import TWO_LINK

    from scara_drake.arm import load_arm
    arm = load_arm(TWO_LINK)
    doc = cli_json(capsys, "frf", "--arm", TWO_LINK, "--kind", "coupled", "--q", "10,20",
                   "--n", "3", "--at", "10")
    q = np.radians([10.0, 20.0])
    assert doc["command"] == "frf" and doc["joints"] == ["shoulder", "elbow"]
    G = coupled_frf(q, freqs_log(1.0, 500.0, 3), params=arm)
    assert _arr(doc["magnitude_db"]) == pytest.approx(_db(G), rel=1e-12)
    why = "not available with --arm (an arm's FRF is rigid, without a payload)"
    for option, extra in (("--flexible", []), ("--payload", ["0.5"])):
        assert cli_error(capsys, "frf", "--arm", TWO_LINK, option, *extra) == (
            f"scara-drake frf: error: {option}: {why}")


def test_frf_decoupled_flexible_with_a_payload_and_a_worst_model(capsys, tmp_path):
    """Every input reaches both the grid and the ``--at`` highlights: the flexible plant
    with 0.3 kg behind the 5 % worst decoupler (App. G) at [0,90,0]; the JSON names the CSV
    written beside it."""
    csv = tmp_path / "g.csv"
    csv.write_text("old")
    doc = cli_json(capsys, "frf", "--q", "0,90,0", "--payload", "0.3", "--model-error",
                   "0.05", "--flexible", "--n", "3", "--at", "10,3", "--csv", str(csv),
                   "--force")
    q = np.radians([0.0, 90.0, 0.0])
    nominal = ScaraParameters.nominal()
    kw = dict(plant_params=nominal.with_payload(0.3, nominal.R3),
              model_params=worst_case_model(q, 0.05, params=nominal), flexible=True)
    G = decoupled_frf(q, freqs_log(1.0, 500.0, 3), **kw)
    assert _arr(doc["magnitude_db"]) == pytest.approx(_db(G), rel=1e-12)
    H = decoupled_frf(q, np.array([3.0, 10.0]), **kw)
    assert [h["freq_hz"] for h in doc["highlights"]] == [3.0, 10.0]
    for h, Hk in zip(doc["highlights"], H, strict=True):
        assert _arr(h["magnitude_db"]) == pytest.approx(_db(Hk), rel=1e-12)
    rigid = decoupled_frf(q, np.array([3.0, 10.0]), **{**kw, "flexible": False})
    assert not np.allclose(H, rigid, rtol=1e-6)                    # the modes are felt
    assert doc["command"] == "frf" and doc["csv"] == str(csv)
    assert np.loadtxt(csv, delimiter=",", skiprows=1).shape[0] == 3   # replaced (--force)


def test_frf_text_prints_two_decimals(capsys):
    """The tables are in dB to two decimals, also for values of one or three digits."""
    assert cli.main(["frf", "--kind", "coupled", "--n", "2", "--at", "1,100"]) == 0
    lines = capsys.readouterr().out.splitlines()
    q = np.radians([180.0] * 3)
    H = _db(coupled_frf(q, np.array([1.0, 100.0])))
    assert lines[1:3] == ["", "1 Hz"] and lines[7:9] == ["", "100 Hz"]
    cells = []
    for block, Hk in ((lines[4:7], H[0]), (lines[10:13], H[1])):
        for o, (line, name) in enumerate(zip(block, JOINTS, strict=True)):
            assert line.split() == ["out", name, *(f"{Hk[o, i]:.2f}" for i in range(3))]
            cells += list(Hk[o])
    assert any(f"{v:.2f}" != f"{v:.4g}" for v in cells)      # 2.48 and -100.25 dB


def test_simulates_csv_of_pd_lowpass_has_the_lowpass_velocities(capsys, tmp_path,
                                                                 monkeypatch):
    """pd_lowpass logs the lowpass-filtered velocity: its three columns in rad/s."""
    runs = _spy_on_simulate(monkeypatch)
    csv = tmp_path / "run.csv"
    assert cli.main(["simulate", "--outer-loop", "pd_lowpass", "--duration", "0.02", "--csv",
                     str(csv)]) == 0
    capsys.readouterr()
    header = csv.read_text().splitlines()[0].split(",")
    names = [f"qd_lowpass_{j}_rad_s" for j in JOINTS]
    assert set(names) <= set(header)
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    got = data[:, [header.index(n) for n in names]]
    np.testing.assert_allclose(got, np.asarray(runs[-1].signals["qd_lowpass"]), rtol=1e-9,
                               atol=1e-15)


def test_every_documented_choice_parses():
    """Each choice ``--help`` lists is accepted as given (a default is never checked
    against the choices, so only an explicit one shows a misspelt choice)."""
    for kind in ("coupled", "decoupled"):
        assert _parse(build_parser(), ["frf", "--kind", kind]).kind == kind
    for joint in (*JOINTS, "each", "all"):
        assert _parse(build_parser(), ["sweep", "--input-joint", joint]).input_joint == joint
    for ex in ("auto", "serial", "threads", "processes"):
        assert _parse(build_parser(), ["sweep", "--executor", ex]).executor == ex


def _epilog_keys(capsys, command: str) -> list[str]:
    assert cli.main([command, "--help"]) == 0
    h = " ".join(capsys.readouterr().out.split())
    keys = h.split("JSON (--json, schema_version 1): ", 1)[1].split(". Joint angles", 1)[0]
    return keys.split(", ")


def test_the_help_names_the_json_keys_and_each_default(capsys):
    """The epilog of ``--help`` lists the keys of the JSON object, in order; every option
    with a default shows it."""
    doc = cli_json(capsys, "frf", "--n", "2", "--at", "10")
    assert _epilog_keys(capsys, "frf") == list(doc)
    doc = cli_json(capsys, "simulate", "--duration", "0.01")
    assert _epilog_keys(capsys, "simulate") == list(doc)
    doc = cli_json(capsys, "sweep", "--no-interior")
    assert _epilog_keys(capsys, "sweep") == list(doc)
    assert cli.main(["frf", "--help"]) == 0
    h = " ".join(capsys.readouterr().out.split())
    assert "--model-error FRACTION decoupler model error with the worst-case pattern at q " \
           "(decoupled) (default: 0.0)" in h
    assert cli.main(["sweep", "--help"]) == 0
    h = " ".join(capsys.readouterr().out.split())
    assert "--q A,B,C configuration [deg] (default: 180,180,180)" in h
    assert "--payload KG payload [kg] at R3 unknown to the decoupler (App. G.2) " \
           "(default: 0.0)" in h
    assert "'each' (default): every input at its own worst corner" in h


def test_sweep_runs_the_librarys_worst_case(capsys):
    """``sweep`` one input at [0,90,0] without the interior search: App. G's worst corner
    of the library, the settings as given."""
    from scara_drake.analysis.decoupling import worst_case_decoupling
    doc = cli_json(capsys, "sweep", "--q", "0,90,0", "--input-joint", "elbow",
                   "--no-interior", "--error", "0.05", "--freq-hz", "5")
    q = np.radians([0.0, 90.0, 0.0])
    wc = worst_case_decoupling(0.05, q, freq_hz=5.0, input_joint="elbow",
                               check_interior=False)
    assert doc["command"] == "sweep"
    assert doc["margin_db"] == pytest.approx(wc.margin_db, rel=1e-12)
    assert doc["signs"] == list(wc.signs)
    s = doc["settings"]
    assert (s["error"], s["input_joint"], s["check_interior"], s["freq_hz"]) == (
        0.05, "elbow", False, [5.0])
