"""The command line end to end: exit codes, one-line errors, JSON schemas, numbers equal to
the library's; ``cli.main`` in this process, the entry point and a run in a subprocess."""

import contextlib
import io
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from scara_drake import cli

JOINTS = ("shoulder", "elbow", "wrist")
ENVELOPE = {"command", "schema_version", "version", "settings"}
METRIC_KEYS = {"max_error_rad", "max_error_counts", "rms_error_rad", "settling_time_s",
               "peak_torque_Nm", "dac_saturated"}


def _run(*args, cwd=None, process=False):
    """The command's exit code, stdout and stderr: ``cli.main`` in this process (what the
    console script calls; about 1 s less per command than a new interpreter importing
    Drake), or with ``process`` in a subprocess (``python -m scara_drake.cli``)."""
    if process:
        # this checkout's package also when cwd is elsewhere (else the installed copy runs)
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(
            [str(Path(__file__).resolve().parents[1]), os.environ.get("PYTHONPATH", "")])}
        return subprocess.run([sys.executable, "-m", "scara_drake.cli", *args],
                              capture_output=True, text=True, cwd=cwd, timeout=300, env=env)
    out, err, here = io.StringIO(), io.StringIO(), os.getcwd()
    try:
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = cli.main(list(args))
            except SystemExit as exc:            # argparse's usage errors and --version
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None
                                                                    else 1)
    finally:
        os.chdir(here)
    return subprocess.CompletedProcess(list(args), code, out.getvalue(), err.getvalue())


def _json(*args, cwd=None, code=0):
    res = _run(*args, "--json", cwd=cwd)
    assert res.returncode == code, res.stderr
    out = json.loads(res.stdout)  # strict JSON: NaN/inf would have been null
    assert ENVELOPE <= set(out)
    assert out["command"] == args[0] and out["schema_version"] == 1
    return out


def _assert_3x3_numbers(m):
    assert len(m) == 3 and all(len(r) == 3 for r in m)
    assert all(v is None or isinstance(v, float) for r in m for v in r)


# ---------------------------------------------------------------------------- basics
def test_unknown_subcommand_exit_2():
    res = _run("frobnicate", process=True)
    assert res.returncode == 2
    assert "invalid choice" in res.stderr
    assert res.stderr.count("\n") == 1


def test_version():
    res = _run("--version", process=True)
    assert res.returncode == 0 and res.stdout.strip() == "scara-drake 0.1.0"


@pytest.mark.parametrize("command", cli.COMMANDS)
def test_every_command_has_help(command, capsys):
    assert cli.main([command, "--help"]) == 0
    text = capsys.readouterr().out
    assert text.startswith(f"usage: scara-drake {command}")
    if command != "report":
        assert "--json" in text and "schema_version 1" in " ".join(text.split())


# ---------------------------------------------------------------------------- errors
BAD_INPUTS = [
    (["simulate", "--motion", "9"], "--motion"),
    (["simulate", "--motion", "x"], "--motion"),
    (["simulate", "--sample-rate-hz", "-1000"], "--sample-rate-hz"),
    (["simulate", "--delay-ms", "2"], "--delay-ms"),
    (["simulate", "--move", "0,0", "1,1,1"], "--move"),
    (["simulate", "--move", "0,0,0", "400,0,0"], "--move"),
    (["simulate", "--frobnicate", "1"], "--frobnicate"),
    (["simulate", "--config", "does_not_exist.toml"], "--config"),
    (["simulate", "--observer-hz", "10", "--outer-loop", "pd"], "--observer-hz"),
    (["simulate", "--outer-loop", "decentralized", "--model-error", "0.07"], "--model-error"),
    (["frf", "--q", "1,2,x"], "--q"),
    (["frf", "--f-min", "10", "--f-max", "5"], "--f-max"),
    (["sweep", "--error", "1.5"], "--error"),
    (["export", "--sample-rate-hz", "0"], "--sample-rate-hz"),
    (["export", "--gains", "final", "--outer-loop", "observer_corrector"], "--gains"),
    (["loops", "--n-freq", "3"], "--n-freq"),
]
#: run these in a subprocess (the rest in-process through cli.main: same code path)
SUBPROCESS = {0, 2, 5, 6, 7, 14}


def _check_error_line(err: str, command: str, option: str) -> None:
    assert err.count("\n") == 1, err
    assert err.startswith(f"scara-drake {command}: error: "), err
    assert option in err
    assert "Traceback" not in err


@pytest.mark.parametrize("k", sorted(SUBPROCESS))
def test_bad_values_in_a_subprocess(k):
    args, option = BAD_INPUTS[k]
    res = _run(*args)
    assert res.returncode == 2, res.stdout
    _check_error_line(res.stderr, args[0], option)
    assert res.stdout == ""


@pytest.mark.parametrize("k", sorted(set(range(len(BAD_INPUTS))) - SUBPROCESS))
def test_bad_values_in_process(k, capsys):
    args, option = BAD_INPUTS[k]
    assert cli.main(args) == 2
    out, err = capsys.readouterr()
    _check_error_line(err, args[0], option)
    assert out == ""


def test_negative_angles_need_no_equals_sign():
    out = _json("frf", "--q", "-90,45,-30", "--n", "4", "--at", "10")
    np.testing.assert_allclose(out["settings"]["q_rad"], np.radians([-90, 45, -30]))


# ---------------------------------------------------------------------------- simulate
def _library_metrics(**kw):
    from scara_drake import build_closed_loop, simulate

    duration = kw.pop("duration")
    return simulate(build_closed_loop(**kw), duration).metrics()


def test_simulate_json_metrics_equal_the_library(tmp_path):
    csv = tmp_path / "run.csv"
    out = _json("simulate", "--outer-loop", "pd", "--motion", "6", "--duration", "0.3",
                "--csv", str(csv))
    assert {"status", "metrics", "n_samples", "t_end_s", "wall_time_s", "csv"} <= set(out)
    assert set(out["status"]) == {"completed", "reason", "joint", "time_s", "message"}
    assert out["status"]["completed"] is True and out["status"]["reason"] == "completed"
    assert set(out["metrics"]) == set(JOINTS)
    for j in JOINTS:
        assert set(out["metrics"][j]) == METRIC_KEYS
    s = out["settings"]
    assert s["outer_loop"] == "pd" and s["motion"]["number"] == 6
    assert s["sample_rate_hz"] == 1000.0 and s["duration_s"] == 0.3
    lib = _library_metrics(outer_loop="pd", motion=6, duration=0.3)
    assert out["metrics"] == lib
    # the CSV: header row, one row per sample, t q q_ref error tau dac_counts velocities
    lines = csv.read_text().splitlines()
    header = lines[0].split(",")
    assert header[0] == "t_s" and "q_shoulder_rad" in header and "error_wrist_rad" in header
    for name in ("q_ref_elbow_rad", "tau_shoulder_Nm", "dac_counts_wrist_counts",
                 "qd_raw_shoulder_rad_s"):
        assert name in header
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert data.shape == (out["n_samples"], len(header))
    col = header.index("error_wrist_rad")
    assert np.max(np.abs(data[:, col])) == pytest.approx(
        out["metrics"]["wrist"]["max_error_rad"], rel=1e-9)


def test_simulate_model_error_payload_and_hardware_options_match_the_library():
    from scara_drake import ScaraParameters
    from scara_drake.studies import worst_case_model
    from scara_drake.trajectory import motion

    out = _json("simulate", "--motion", "1", "--duration", "0.25", "--model-error", "0.07",
                "--payload", "0.2", "--no-flexible", "--sample-rate-hz", "4000",
                "--delay-ms", "0.1", "--wd-hz", "12,5,13")
    nominal = ScaraParameters.nominal()
    m = motion(1)
    g = out["settings"]["gains"]
    assert g["wd_hz"] == [12.0, 5.0, 13.0] and g["observer_hz"] == [12.5, 7.0, 13.0]
    from scara_drake.gains import REPORT_GAINS

    lib = _library_metrics(     # the number: on the 4 kHz loop's 0.25 ms grid, as the CLI's
        outer_loop="observer_corrector", motion=1, duration=0.25,
        plant_params=nominal.with_payload(0.2, nominal.R3),
        model_params=worst_case_model(m.q_start, 0.07, params=nominal),
        gains=REPORT_GAINS["observer_corrector"].replace(wd_hz=(12.0, 5.0, 13.0)),
        flexible=False, sample_rate_hz=4000.0, delay_s=1e-4)
    assert out["metrics"] == lib
    assert out["settings"]["delay_s"] == 1e-4 and out["settings"]["flexible"] is False


def test_simulate_safety_stop_is_reported_and_strict_exits_3():
    out = _json("simulate", "--outer-loop", "pd_lowpass", "--motion", "7",
                "--duration", "0.6")
    st = out["status"]
    assert st["completed"] is False and st["reason"] == "error_bound"
    assert st["joint"] in JOINTS and 0 < st["time_s"] < 0.6 and "clamped" in st["message"]
    assert out["t_end_s"] <= st["time_s"] + 1e-9
    # in a new interpreter, as a user runs it: the exit code reaches the shell
    res = _run("simulate", "--outer-loop", "pd_lowpass", "--motion", "7", "--duration",
               "0.6", "--strict", process=True)
    assert res.returncode == 3
    assert "SAFETY STOP" in res.stdout and "error_bound" in res.stdout


# ---------------------------------------------------------------------------- frf
def test_frf_decoupled_perfect_model_is_minus_71_93_db_at_10_hz(tmp_path):
    csv = tmp_path / "frf.csv"
    out = _json("frf", "--kind", "decoupled", "--q", "180,180,180", "--n", "50",
                "--csv", str(csv))
    assert {"layout", "input_unit", "output_unit", "joints", "freqs_hz", "magnitude_db",
            "phase_deg", "highlights", "csv"} <= set(out)
    assert out["layout"] == "[frequency][output][input]" and out["input_unit"] == "rad/s^2"
    assert len(out["freqs_hz"]) == 50 and len(out["magnitude_db"]) == 50
    h = {x["freq_hz"]: x for x in out["highlights"]}
    assert set(h) == {1.0, 10.0, 100.0}
    _assert_3x3_numbers(h[10.0]["magnitude_db"])
    want = 20 * math.log10(1 / (2 * math.pi * 10) ** 2)          # |1/s^2| at 10 Hz
    assert want == pytest.approx(-71.93, abs=0.005)
    for i in range(3):
        assert h[10.0]["magnitude_db"][i][i] == pytest.approx(want, abs=1e-6)
        assert abs(h[10.0]["phase_deg"][i][i]) == pytest.approx(180.0, abs=1e-6)
        for j in range(3):
            if i != j:
                assert h[10.0]["magnitude_db"][i][j] < -200.0
    header = csv.read_text().splitlines()[0].split(",")
    assert len(header) == 1 + 18 and header[0] == "freq_hz"
    assert "mag_db_out_elbow_in_shoulder" in header and "phase_deg_out_wrist_in_wrist" in header


def test_frf_coupled_text_table():
    res = _run("frf", "--kind", "coupled", "--n", "4", "--at", "10")
    assert res.returncode == 0, res.stderr
    assert "N m -> rad" in res.stdout and "10 Hz" in res.stdout
    from scara_drake.analysis import coupled_frf

    G = coupled_frf([math.pi] * 3, [10.0])[0]
    assert f"{20 * math.log10(abs(G[1, 0])):.2f}" in res.stdout


# ---------------------------------------------------------------------------- sweep
def test_sweep_margin_equals_the_library():
    from scara_drake.analysis import worst_case_decoupling

    out = _json("sweep", "--error", "0.07", "--q", "180,180,180", "--freq-hz", "10",
                "--input-joint", "shoulder")
    assert {"margin_db", "per_input_margin_db", "signs", "sign_fields", "gains_freq_hz",
            "gains_db", "velocity_gains_db", "report_gains", "interior"} <= set(out)
    wc = worst_case_decoupling(0.07, [math.pi] * 3, freq_hz=10.0, input_joint="shoulder",
                               executor="serial")
    assert out["margin_db"] == wc.margin_db
    assert out["signs"] == wc.signs.tolist() and len(out["sign_fields"]) == 9
    _assert_3x3_numbers(out["gains_db"])
    np.testing.assert_allclose(out["velocity_gains_db"], wc.velocity_gains_db, rtol=1e-12)
    assert set(out["report_gains"]) == {"G11", "G12", "G13"}
    assert out["interior"]["checked"] is True
    assert out["interior"]["margin_db"] == pytest.approx(wc.interior_margin_db, abs=1e-9)
    assert out["interior"]["worse"] is False
    # about 7 dB: the report's "8 dB" worst case at 7 % (App. G)
    assert 5.0 < out["margin_db"] < 9.0


# ---------------------------------------------------------------------------- loops etc.
def test_loops_json_and_plots_match_open_loop(tmp_path):
    from scara_drake.analysis import open_loop

    # the default --n-freq 800 is open_loop's own grid (800 log points plus 17 across each
    # flexible mode), where the flexible modes' sensitivity peaks lie
    out = _json("loops", "--outer-loop", "pd", "--q", "180,180,180",
                "--plot", str(tmp_path / "plots"))
    (cfg,) = out["configurations"]
    assert cfg["name"] == "[180,180,180]" and cfg["closed_loop_stable"] is True
    la = open_loop([math.pi] * 3, outer_loop="pd")
    for j, jl in enumerate(cfg["joints"]):
        assert {"joint", "crossover_hz", "phase_margin_deg", "gain_margin_db",
                "sensitivity_peak_db", "bandwidth_hz", "stable"} <= set(jl)
        assert jl["joint"] == JOINTS[j]
        assert jl["crossover_hz"] == pytest.approx(la.joints[j].crossover_hz, rel=1e-12)
        assert jl["sensitivity_peak_db"] == pytest.approx(la.joints[j].sensitivity_peak_db,
                                                          rel=1e-12)
    assert len(out["plots"]) == 3
    for p in out["plots"]:
        with open(p, "rb") as fh:
            assert fh.read(8) == b"\x89PNG\r\n\x1a\n"


def test_tune_json_table():
    out = _json("tune", "--outer-loop", "pd", "--q", "180,180,180", "--iterations", "4",
                "--n-freq", "200")
    assert {"table", "gains"} <= set(out)
    keys = {"joint", "wd_hz", "report_wd_hz", "crossover_hz", "report_crossover_hz",
            "worst_configuration", "sensitivity_peak_db", "bandwidth_hz"}
    assert [r["joint"] for r in out["table"]] == list(JOINTS)
    for row in out["table"]:
        assert keys <= set(row)
        assert row["sensitivity_peak_db"] <= 6.0
    assert [r["report_wd_hz"] for r in out["table"]] == [3.2, 1.3, 4.0]
    assert out["gains"]["wd_hz"] == [r["wd_hz"] for r in out["table"]]


def test_tune_keeps_the_true_sensitivity_peak_at_the_limit():
    """The 6 dB rule judged where the flexible modes put the peaks: each tuned joint's
    1/|1 + L(e^{jwT})|, maximised over frequency by a bounded search on the loop model
    near its resonance (elbow 80 Hz, wrist 85 Hz, zeta 0.01: 1.6 Hz wide), stays within
    0.1 dB of 6 dB. On a plain log grid (0.8 % steps at 800 points) tune read the peaks
    low and gave the elbow 1.42 and the wrist 4.77 Hz, whose true peaks are 7.05 and
    7.80 dB."""
    import scipy.optimize

    from scara_drake import REPORT_GAINS
    from scara_drake.analysis import open_loop
    out = _json("tune", "--outer-loop", "pd", "--q", "180,180,180", "--model-error", "0",
                "--iterations", "10")
    wd = tuple(r["wd_hz"] for r in out["table"])
    la = open_loop([math.pi] * 3, outer_loop="pd",
                   gains=REPORT_GAINS["pd"].replace(wd_hz=wd))
    for j, f0 in ((1, 79.66), (2, 84.65)):
        model = la.joints[j].model()

        def db(f, model=model):
            return 20 * math.log10(abs(1 + complex(np.squeeze(model.frf([f])))))

        best = scipy.optimize.minimize_scalar(db, bounds=(0.98 * f0, 1.02 * f0),
                                              method="bounded", options={"xatol": 1e-6})
        assert 5.5 < -best.fun < 6.1, (JOINTS[j], wd[j], -best.fun)


def test_requirements_json():
    # Table I.2's gains miss the 10 Hz bandwidth (elbow about 7 Hz): exit code 1
    out = _json("requirements", "--q", "180,180,180", "--n-freq", "200", code=1)
    assert out["passed"] is False and out["bandwidth_ok"] is False
    assert {"passed", "decoupled", "worst_decoupling_margin_db",
            "worst_decoupling_configuration", "bandwidth_ok", "min_bandwidth_hz",
            "worst_bandwidth_configuration", "stable_everywhere", "summary",
            "details"} <= set(out)
    assert out["decoupled"] is True and out["stable_everywhere"] is True
    assert out["passed"] == (out["decoupled"] and out["bandwidth_ok"]
                             and out["stable_everywhere"])
    assert 5.0 < out["worst_decoupling_margin_db"] < 9.0
    assert out["summary"].startswith("decoupled: yes")


def test_requirements_of_overridden_gains_say_so_and_name_the_unstable_loops():
    """--wd-hz replaces Table I's wd: the text header names the override (it said 'report
    gains' before), and an unstable design names whose own loop is unstable, in the text
    and in the JSON (one configuration keeps the run short)."""
    res = _run("requirements", "--outer-loop", "pd", "--wd-hz", "60,6,5", "--q",
               "180,180,180", "--n-freq", "200")
    assert res.returncode == 1, res.stderr
    first = res.stdout.splitlines()[0]
    assert first.startswith("requirements pd (report gains, --wd-hz 60,6,5), 0.07 model error")
    assert "the shoulder and elbow's own loop unstable" in res.stdout
    out = _json("requirements", "--outer-loop", "pd", "--wd-hz", "60,6,5", "--q",
                "180,180,180", "--n-freq", "200", code=1)
    assert out["stable_everywhere"] is False
    assert list(out["unstable_configurations"].values()) == [["shoulder", "elbow"]]
    plain = _run("requirements", "--q", "180,180,180", "--n-freq", "200")
    assert plain.stdout.splitlines()[0].startswith("requirements observer_corrector "
                                                   "(report gains), 0.07")


def test_export_writes_header_and_json(tmp_path):
    out = _json("export", "--outer-loop", "pd", "--gains", "final", "--sample-rate-hz",
                "4000", "--header", "ctl.h", "--json-file", "ctl.json", cwd=tmp_path)
    assert {"header", "json_file", "coefficients"} <= set(out)
    saved = json.loads((tmp_path / "ctl.json").read_text())
    assert saved == out["coefficients"]
    assert saved["period_s"] == 2.5e-4 and saved["integrator"]["enabled"] is True
    text = (tmp_path / "ctl.h").read_text()
    assert "#pragma once" in text and "SCARA_FEEDBACK_LOWPASS_B2" in text
    if shutil.which("gcc"):
        res = subprocess.run(["gcc", "-fsyntax-only", "-x", "c", str(tmp_path / "ctl.h")],
                             capture_output=True, text=True)
        assert res.returncode == 0, res.stderr
    res = _run("export", cwd=tmp_path)       # default header name
    assert res.returncode == 0 and (tmp_path / "scara_controller.h").is_file()


# ---------------------------------------------------------------------------- config
def test_toml_config_is_applied_and_a_flag_overrides_it(tmp_path):
    cfg = tmp_path / "scara.toml"
    cfg.write_text('[simulate]\nouter-loop = "pd"\nmotion = 6\nduration = 0.2\n'
                   "no_flexible = true\n\n[frf]\nkind = \"coupled\"\n")
    out = _json("simulate", "--config", str(cfg))
    s = out["settings"]
    assert (s["outer_loop"], s["motion"]["number"], s["duration_s"], s["flexible"]) == \
        ("pd", 6, 0.2, False)
    out = _json("simulate", "--config", str(cfg), "--motion", "3", "--duration", "0.1")
    s = out["settings"]
    assert (s["outer_loop"], s["motion"]["number"], s["duration_s"]) == ("pd", 3, 0.1)
    assert out["t_end_s"] == pytest.approx(0.1)
    cfg.write_text("[simulate]\nmotion = 6\nbogus-key = 1\n")
    res = _run("simulate", "--config", str(cfg))
    assert res.returncode == 2 and res.stderr.count("\n") == 1
    assert "bogus-key" in res.stderr and res.stderr.startswith("scara-drake simulate: error:")
