"""Survivor tests of cli/any_arm.py's four commands (sweep, frf, simulate, tune --arm;
issue 26, docs/mutation.md): what a user gets, checked against the library on the same arm.

Each test parses a real command line through :func:`scara_drake.cli.main` (in process, so
that mutmut sees it) and compares what is printed -- the JSON fields, the table cells with
the units their headers name, the CSV's columns, the exit code -- with the library called
directly: :func:`worst_case_decoupling` (App. G.1), :func:`coupled_frf` /
:func:`decoupled_frf`, the closed loop of :func:`build_closed_loop` on the same
:class:`LoopConfig` and its metrics, :func:`equal_bandwidth_gains` /
:func:`default_gains` with :func:`sensitivity_peak_db` (eq. 4.4, App. I). The planar
two-link arm (``sdf/two_link.sdf``, 2 joints, 6 uncertain parameters) and short
``--duration`` keep each run well under a second.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from scara_drake import cli
from scara_drake.analysis.decoupling import coupled_frf, decoupled_frf, worst_case_decoupling
from scara_drake.arm import load_arm
from scara_drake.cli import any_arm
from scara_drake.cli.shared import EXIT_DIVERGED, EXIT_SAFETY_STOP, _table
from scara_drake.diagrams import build_closed_loop
from scara_drake.loop_config import LoopConfig
from scara_drake.lti.model import freqs_log
from scara_drake.simulation import simulate
from scara_drake.systems.arm_blocks import (
    ArmHardware,
    ArmMove,
    equal_bandwidth_gains,
    quintic_duration,
    sensitivity_peak_db,
)
from scara_drake.systems.arm_outer_loops import (
    default_gains,
    structure_sensitivity_peak_db,
)

ROOT = Path(__file__).resolve().parent.parent
TWO_LINK = str(ROOT / "sdf" / "two_link.sdf")
LABEL = "two_link.sdf (2 joints: shoulder, elbow)"
NAMES = ("shoulder", "elbow")
ENVELOPE = {"command", "schema_version", "version", "settings"}


def _run(capsys, *argv: str, code: int = 0) -> str:
    rc = cli.main(list(argv))
    out = capsys.readouterr()
    assert rc == code, out
    assert out.err == "", out.err
    return out.out


def _json(capsys, *argv: str, code: int = 0) -> dict:
    return json.loads(_run(capsys, *argv, "--json", code=code))


def _refused(capsys, *argv: str) -> str:
    """The one error line of a refused command line (exit code 2, nothing on stdout)."""
    rc = cli.main(list(argv))
    out = capsys.readouterr()
    assert rc == 2 and out.out == "", out
    assert out.err.count("\n") == 1 and "Traceback" not in out.err, out.err
    return out.err


def _cells(table: str) -> list[list[str]]:
    return [re.split(r"\s{2,}", line.strip()) for line in table.splitlines()]


# =============================================================================== sweep
def _sweep_ref(error: float, q_deg, freqs):
    arm = load_arm(TWO_LINK)
    q = np.radians(q_deg)
    return arm, q, worst_case_decoupling(error, q, freq_hz=freqs[0] if len(freqs) == 1
                                         else list(freqs), params=arm)


def test_sweep_json_is_the_librarys_worst_case_with_the_first_frequencys_gains(capsys):
    """Two frequencies: the margin is the minimum over both (1 Hz governs here), the gains
    are the worst corner's at the first; velocity gains = position + 20 log10(2 pi f0)."""
    out = _json(capsys, "sweep", "--arm", TWO_LINK, "--q", "30,60", "--error", "0.3",
                "--freq-hz", "10,1")
    arm, q, wc = _sweep_ref(0.3, [30.0, 60.0], [10.0, 1.0])
    only10 = worst_case_decoupling(0.3, q, freq_hz=10.0, params=arm)
    assert wc.margin_db < only10.margin_db - 0.1       # the second frequency governs
    assert set(out) == ENVELOPE | {"joints", "margin_db", "per_input_margin_db", "signs",
                                   "sign_fields", "n_corners", "method", "gains_freq_hz",
                                   "gains_db", "velocity_gains_db", "wall_time_s"}
    assert out["command"] == "sweep"
    s = out["settings"]
    assert set(s) == {"arm", "error", "q_rad", "freq_hz", "executor"}
    assert s["arm"] == TWO_LINK and s["error"] == 0.3 and s["freq_hz"] == [10.0, 1.0]
    assert s["executor"] == "auto"
    np.testing.assert_allclose(s["q_rad"], q, rtol=1e-15)
    assert out["joints"] == list(NAMES) and out["sign_fields"] == list(wc.parameters)
    assert out["margin_db"] == pytest.approx(wc.margin_db, abs=1e-9)
    np.testing.assert_allclose(out["per_input_margin_db"], wc.per_input_margin_db, atol=1e-9)
    assert out["signs"] == wc.signs.tolist()
    assert out["n_corners"] == 64 and out["method"] == "exact"
    assert out["gains_freq_hz"] == 10.0
    g = 20 * np.log10(np.abs(wc.frf[0]))
    np.testing.assert_allclose(out["gains_db"], g, atol=1e-9)
    np.testing.assert_allclose(out["velocity_gains_db"], g + 20 * math.log10(20 * math.pi),
                               atol=1e-9)
    assert 0.0 <= out["wall_time_s"] < 60.0


def test_sweep_json_of_one_frequency_and_a_given_executor(capsys):
    out = _json(capsys, "sweep", "--arm", TWO_LINK, "--q", "-20,45", "--freq-hz", "25",
                "--executor", "serial")
    arm, q, wc = _sweep_ref(0.07, [-20.0, 45.0], [25.0])
    assert out["settings"]["executor"] == "serial" and out["settings"]["freq_hz"] == [25.0]
    assert out["settings"]["error"] == 0.07
    assert out["margin_db"] == pytest.approx(wc.margin_db, abs=1e-9)
    assert out["gains_freq_hz"] == 25.0
    g = 20 * np.log10(np.abs(wc.frf[0]))
    np.testing.assert_allclose(out["velocity_gains_db"], g + 20 * math.log10(50 * math.pi),
                               atol=1e-9)


def _sweep_text(capsys, error: str, freqs: str) -> tuple[list[str], object]:
    text = _run(capsys, "sweep", "--arm", TWO_LINK, "--q", "30,60", "--error", error,
                "--freq-hz", freqs)
    f = [float(x) for x in freqs.split(",")]
    return text.splitlines(), _sweep_ref(float(error), [30.0, 60.0], f)[2]


def _check_sweep_tables(lines: list[str], wc, f0: float, how: str, error: str,
                        freqs: str) -> None:
    head = re.fullmatch(
        re.escape(f"worst-case decoupling of {LABEL}: {error} model error at q = [30,60] "
                  f"deg, {freqs} Hz, {how} (") + r"(\d+\.\d\d) s\)", lines[0])
    assert head is not None, lines[0]
    assert 0.0 <= float(head.group(1)) < 60.0
    assert lines[1] == "" and lines[2] == (f"velocity gains [dB] at {f0:g} Hz, worst corner, "
                                           "[output, input]")
    vel = 20 * np.log10(np.abs(wc.frf[0])) + 20 * math.log10(2 * math.pi * f0)
    table = _table(["", "in shoulder", "in elbow"],
                   [[f"out {o}", *(f"{vel[i, k]:.2f}" for k in range(2))]
                    for i, o in enumerate(NAMES)])
    assert "\n".join(lines[3:6]) == table
    per = ", ".join(f"{n} {v:.2f}" for n, v in zip(NAMES, wc.per_input_margin_db, strict=True))
    lost = "  DECOUPLING LOST" if wc.margin_db <= 0 else ""
    assert lines[6] == ""
    assert lines[7] == f"margin: {wc.margin_db:.2f} dB ({per}){lost}"
    signs = " ".join(f"{p}{'+' if s > 0 else '-'}"
                     for p, s in zip(wc.parameters, wc.signs, strict=True))
    assert "+" in signs and "-" in signs
    assert lines[8] == f"worst signs: {signs}" and len(lines) == 9


@pytest.mark.parametrize("error, lost", [("0.07", False), ("0.6", True)])
def test_sweep_text_is_the_worst_corners_velocity_gains_and_margin(capsys, error, lost):
    lines, wc = _sweep_text(capsys, error, "10,20")
    assert (wc.margin_db <= 0) == lost
    _check_sweep_tables(lines, wc, 10.0, "all 2^6 = 64 corners", error, "10, 20")
    assert lines[7].endswith("  DECOUPLING LOST") == lost


def test_sweep_text_flags_a_margin_just_above_zero_as_kept(capsys):
    """A margin of a fraction of a dB is still decoupled: only <= 0 dB is 'lost'."""
    lines, wc = _sweep_text(capsys, "0.2", "10")
    assert 0.0 < wc.margin_db < 1.0
    assert not lines[7].endswith("DECOUPLING LOST")
    _check_sweep_tables(lines, wc, 10.0, "all 2^6 = 64 corners", "0.2", "10")


def test_sweep_text_of_a_search_says_it_is_a_local_worst(capsys, monkeypatch):
    """method "search" (P > 21): the corners evaluated, not an enumeration."""
    real = any_arm.worst_case_decoupling

    def search(*a, **kw):
        wc = real(*a, **kw)
        return dataclasses.replace(wc, method="search", all_margins_db=wc.all_margins_db[:5])

    monkeypatch.setattr(any_arm, "worst_case_decoupling", search)
    lines, wc = _sweep_text(capsys, "0.07", "10")
    _check_sweep_tables(lines, wc, 10.0, "a coordinate-wise search of the 2^6 corners (5 "
                        "evaluated; a local worst, not an enumeration)", "0.07", "10")


def test_sweep_refusals_name_their_option(capsys):
    err = _refused(capsys, "sweep", "--arm", TWO_LINK, "--input-joint", "elbow")
    assert err == ("scara-drake sweep: error: --input-joint: 'elbow' names a SCARA joint; an "
                   "arm's worst case takes every input (each / all)\n")
    err = _refused(capsys, "sweep", "--arm", TWO_LINK, "--payload", "1")
    assert err == ("scara-drake sweep: error: --payload: not available with --arm (the arm's "
                   "worst case is over its uncertain parameters, rigid, without a payload)\n")
    for ok in ("each", "all"):
        out = _json(capsys, "sweep", "--arm", TWO_LINK, "--q", "30,60", "--input-joint", ok)
        assert out["n_corners"] == 64


def test_sweep_without_q_is_at_the_default_configuration(capsys):
    out = _json(capsys, "sweep", "--arm", TWO_LINK)
    np.testing.assert_array_equal(out["settings"]["q_rad"], [0.0, 0.0])
    ref = worst_case_decoupling(0.07, np.zeros(2), freq_hz=10.0, params=load_arm(TWO_LINK))
    assert out["margin_db"] == pytest.approx(ref.margin_db, abs=1e-9)
    assert _run(capsys, "sweep", "--arm", TWO_LINK).startswith(
        f"worst-case decoupling of {LABEL}: 0.07 model error at q = [0,0] deg, 10 Hz, ")


# =============================================================================== frf
def _frf_ref(kind: str, q_deg, f, model_error: float = 0.0):
    arm = load_arm(TWO_LINK)
    q = np.radians(q_deg)
    if kind == "coupled":
        return coupled_frf(q, f, params=arm)
    model = arm
    if model_error:
        wc = worst_case_decoupling(model_error, q, params=arm)
        model = arm.perturbed(model_error, wc.signs)
    return decoupled_frf(q, f, plant_params=arm, model_params=model)


def _db(G):
    with np.errstate(divide="ignore"):
        return 20 * np.log10(np.abs(G))


@pytest.mark.parametrize("kind, error, unit", [("coupled", 0.0, "N m"),
                                               ("decoupled", 0.0, "rad/s^2"),
                                               ("decoupled", 0.07, "rad/s^2")])
def test_frf_json_is_the_librarys_frf_on_the_log_grid(capsys, kind, error, unit):
    argv = ["frf", "--arm", TWO_LINK, "--kind", kind, "--q", "20,50", "--f-min", "0.5",
            "--f-max", "50", "--n", "5", "--at", "10,2,10"]
    if error:
        argv += ["--model-error", str(error)]
    out = _json(capsys, *argv)
    f = freqs_log(0.5, 50.0, 5)
    G = _frf_ref(kind, [20.0, 50.0], f, error)
    assert set(out) == ENVELOPE | {"layout", "input_unit", "output_unit", "joints", "freqs_hz",
                                   "magnitude_db", "phase_deg", "highlights", "csv"}
    assert out["command"] == "frf" and out["csv"] is None
    assert out["settings"] == {"arm": TWO_LINK, "kind": kind,
                               "q_rad": pytest.approx(np.radians([20.0, 50.0]), rel=1e-15),
                               "model_error": error, "f_min_hz": 0.5, "f_max_hz": 50.0, "n": 5}
    assert out["layout"] == "[frequency][output][input]"
    assert out["input_unit"] == unit and out["output_unit"] == "rad"
    assert out["joints"] == list(NAMES)
    np.testing.assert_allclose(out["freqs_hz"], f, rtol=1e-15)
    np.testing.assert_allclose(out["magnitude_db"], _db(G), atol=1e-9)
    np.testing.assert_allclose(out["phase_deg"], np.degrees(np.angle(G)), atol=1e-9)
    # the --at frequencies once each, ascending, evaluated exactly (not on the grid)
    H = _frf_ref(kind, [20.0, 50.0], [2.0, 10.0], error)
    assert [h["freq_hz"] for h in out["highlights"]] == [2.0, 10.0]
    for h, Hk in zip(out["highlights"], H, strict=True):
        assert set(h) == {"freq_hz", "magnitude_db", "phase_deg"}
        np.testing.assert_allclose(h["magnitude_db"], _db(Hk), atol=1e-9)
        np.testing.assert_allclose(h["phase_deg"], np.degrees(np.angle(Hk)), atol=1e-9)


def test_frf_text_prints_each_at_frequencys_magnitudes_and_the_csv(capsys, tmp_path):
    csv = tmp_path / "frf.csv"
    text = _run(capsys, "frf", "--arm", TWO_LINK, "--q", "20,50", "--model-error", "0.07",
                "--n", "4", "--f-min", "2", "--f-max", "200", "--at", "10,3,3",
                "--csv", str(csv))
    H = _frf_ref("decoupled", [20.0, 50.0], [3.0, 10.0], 0.07)
    expected = [f"frf decoupled of {LABEL} at q = [20,50] deg: rad/s^2 -> rad, |G| [dB] per "
                "[output, input], model error 0.07"]
    for fk, Hk in zip((3.0, 10.0), H, strict=True):
        m = _db(Hk)
        expected += ["", f"{fk:g} Hz", *_table(
            ["", "in shoulder", "in elbow"],
            [[f"out {o}", *(f"{m[i, k]:.2f}" for k in range(2))]
             for i, o in enumerate(NAMES)]).splitlines()]
    expected += ["", f"wrote {csv} (4 frequencies 2-200 Hz)"]
    assert text.splitlines() == expected
    # the CSV: frequency, then magnitude [dB] and phase [deg] of every [output, input]
    f = freqs_log(2.0, 200.0, 4)
    G = _frf_ref("decoupled", [20.0, 50.0], f, 0.07)
    header = csv.read_text().splitlines()[0].split(",")
    pairs = [(o, i) for o in range(2) for i in range(2)]
    assert header == ["freq_hz", *(f"mag_db_out_{NAMES[o]}_in_{NAMES[i]}" for o, i in pairs),
                      *(f"phase_deg_out_{NAMES[o]}_in_{NAMES[i]}" for o, i in pairs)]
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    np.testing.assert_allclose(data[:, 0], f, rtol=1e-9)
    for c, (o, i) in enumerate(pairs):
        np.testing.assert_allclose(data[:, 1 + c], _db(G[:, o, i]), rtol=1e-8)
        np.testing.assert_allclose(data[:, 5 + c], np.degrees(np.angle(G[:, o, i])),
                                   rtol=1e-8, atol=1e-8)


def test_frf_text_of_the_perfect_coupled_arm_and_the_json_csv(capsys, tmp_path):
    text = _run(capsys, "frf", "--arm", TWO_LINK, "--kind", "coupled", "--q", "20,50",
                "--at", "10")
    m = _db(_frf_ref("coupled", [20.0, 50.0], [10.0])[0])
    assert text.splitlines() == [
        f"frf coupled of {LABEL} at q = [20,50] deg: N m -> rad, |G| [dB] per [output, input]",
        "", "10 Hz", *_table(["", "in shoulder", "in elbow"],
                             [[f"out {o}", *(f"{m[i, k]:.2f}" for k in range(2))]
                              for i, o in enumerate(NAMES)]).splitlines()]
    csv = tmp_path / "c.csv"
    out = _json(capsys, "frf", "--arm", TWO_LINK, "--kind", "coupled", "--n", "3",
                "--csv", str(csv))
    assert out["csv"] == str(csv) and out["settings"]["n"] == 3
    assert out["settings"]["f_min_hz"] == 1.0 and out["settings"]["f_max_hz"] == 500.0
    np.testing.assert_array_equal(out["settings"]["q_rad"], [0.0, 0.0])
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    np.testing.assert_allclose(data[:, 1:5], _db(_frf_ref("coupled", [0.0, 0.0],
                                                          [1.0, math.sqrt(500), 500.0])
                                             ).reshape(3, 4), rtol=1e-8)


def test_frf_of_the_scaras_decoupled_vertical_axis_is_minus_infinity_without_a_warning(capsys):
    """sdf/scara.sdf: the prismatic vertical axis is not coupled to the horizontal joints
    (section 2.2), so those entries of G are exactly 0: -inf dB, printed "-" and written
    as null, with no divide-by-zero warning on the user's terminal."""
    argv = ["frf", "--arm", str(ROOT / "sdf" / "scara.sdf"), "--kind", "coupled", "--q",
            "0.3,0,0,0", "--at", "10", "--n", "2"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        text = _run(capsys, *argv)
        out = _json(capsys, *argv)
    rows = _cells(text.split("10 Hz\n")[1])
    assert rows[0] == ["in vertical", "in shoulder", "in elbow", "in wrist"]
    assert rows[1][0] == "out vertical" and rows[1][2:] == ["-"] * 3
    assert [r[1] for r in rows[2:]] == ["-"] * 3
    for mag in (out["highlights"][0]["magnitude_db"], *out["magnitude_db"]):
        assert mag[0][1:] == [None] * 3 and [r[0] for r in mag[1:]] == [None] * 3
        assert all(v is not None for r in mag[1:] for v in r[1:])


def test_frf_refusals_name_their_option(capsys):
    err = _refused(capsys, "frf", "--arm", TWO_LINK, "--kind", "coupled", "--model-error",
                   "0.07")
    assert err == ("scara-drake frf: error: --model-error: applies to --kind decoupled (the "
                   "coupled arm has no decoupler)\n")
    err = _refused(capsys, "frf", "--arm", TWO_LINK, "--payload", "1")
    assert err == ("scara-drake frf: error: --payload: not available with --arm (an arm's FRF "
                   "is rigid, without a payload)\n")


# =============================================================================== simulate
MOVE = ("--move", "10,20", "40,-10")


def _sim_ref(duration: float, *, error: float = 0.0, at: str = "start",
             rate: float = 1000.0, delay_s: float = 0.0, quantize: bool = True,
             dac: bool = True, outer: str = "pd", error_bound: float | None = None):
    """The library's run of MOVE: the quintic at 1 rad/s, 2 rad/s^2 (ARM_V_MAX, ARM_A_MAX),
    App. G's worst model at the move's start or end."""
    arm = load_arm(TWO_LINK)
    s, e = np.radians([10.0, 20.0]), np.radians([40.0, -10.0])
    move = ArmMove(tuple(s), tuple(e), quintic_duration(e - s, 1.0, 2.0))
    model = arm
    if error:
        wc = worst_case_decoupling(error, s if at == "start" else e, params=arm)
        model = arm.perturbed(error, wc.signs)
    hw = ArmHardware(servo_rate_hz=rate, delay_s=delay_s, quantize=quantize, dac=dac)
    kw = {} if error_bound is None else {"error_bound_rad": error_bound}
    config = LoopConfig(outer_loop=outer, motion=move, plant_params=arm, model_params=model,
                        hardware=hw, **kw)
    cl = build_closed_loop(config)
    return move, cl, simulate(cl, duration)


def _metrics_match(printed: dict, res) -> None:
    ref = res.metrics()
    assert list(printed) == list(NAMES) == list(ref)
    for n in NAMES:
        assert set(printed[n]) == set(ref[n])
        for k, v in ref[n].items():
            assert printed[n][k] == (pytest.approx(v, rel=1e-9, abs=1e-15)
                                     if isinstance(v, float) else v), (n, k)


def test_simulate_json_is_the_librarys_run_on_the_same_config(capsys):
    """Every setting named, in SI, and the metrics of the library's own run of the same
    LoopConfig (2 kHz, a 0.2 ms delay, no quantiser or DAC, the observer-corrector's
    filters, App. G's 7 % corner at the move's end)."""
    out = _json(capsys, "simulate", "--arm", TWO_LINK, *MOVE, "--duration", "0.2",
                "--no-quantize", "--no-dac", "--sample-rate-hz", "2000", "--delay-ms", "0.2",
                "--model-error", "0.07", "--model-error-at", "end", "--outer-loop",
                "observer_corrector")
    move, cl, res = _sim_ref(0.2, error=0.07, at="end", rate=2000.0, delay_s=2e-4,
                             quantize=False, dac=False, outer="observer_corrector")
    assert set(out) == ENVELOPE | {"status", "metrics", "n_samples", "t_end_s", "wall_time_s",
                                   "csv"}
    assert out["command"] == "simulate" and out["csv"] is None
    s = out["settings"]
    g, hw = cl.gains, cl.hardware
    assert s == {
        "arm": TWO_LINK, "outer_loop": "observer_corrector",
        "motion": {"q_start_rad": pytest.approx(list(move.q_start), rel=1e-15),
                   "q_end_rad": pytest.approx(list(move.q_end), rel=1e-15),
                   "duration_s": pytest.approx(move.duration, rel=1e-15)},
        "model_error": 0.07, "wd_hz": list(g.wd_hz), "zeta": list(g.zeta),
        "observer_hz": list(g.observer_hz), "corrector_hz": list(g.corrector_hz),
        "sample_rate_hz": 2000.0, "delay_s": pytest.approx(2e-4, rel=1e-15),
        "quantize": False, "dac": False,
        "torque_limit": pytest.approx(list(hw.torque_limits(load_arm(TWO_LINK))), rel=1e-12),
        "torque_limit_source": hw.torque_limit_sources(load_arm(TWO_LINK))}
    assert g.lowpass_hz is None and g.observer_hz[0] == pytest.approx(2 * g.wd_hz[0])
    assert out["status"] == {"completed": True, "reason": "completed", "joint": None,
                             "time_s": None, "message": ""}
    _metrics_match(out["metrics"], res)
    assert out["n_samples"] == res.t.size == 401
    assert out["t_end_s"] == pytest.approx(0.2, abs=1e-12)
    assert 0.0 < out["wall_time_s"] < 60.0


def test_simulate_text_is_the_runs_settings_status_and_metrics(capsys, tmp_path):
    csv = tmp_path / "run.csv"
    text = _run(capsys, "simulate", "--arm", TWO_LINK, *MOVE, "--duration", "0.15",
                "--model-error", "0.07", "--csv", str(csv))
    move, cl, res = _sim_ref(0.15, error=0.07)
    lines = text.splitlines()
    assert lines[0] == (f"simulate pd on {LABEL}: move [10,20] -> [40,-10] deg in "
                        f"{move.duration:.4g} s, 0.07 worst-case model (start); 1000 Hz, "
                        f"delay 0 ms, wd {cl.gains.wd_hz[0]:.4g} Hz, quantised, DAC")
    d = math.radians(30.0)         # the quintic's peaks 15/8 d/T <= 1, 10/sqrt(3) d/T^2 <= 2
    assert move.duration == pytest.approx(max(1.875 * d, math.sqrt(10 / math.sqrt(3) * d / 2)))
    st = re.fullmatch(r"status: completed \(0\.15 s simulated, 151 samples, (\d+\.\d\d) s "
                      r"wall\)", lines[1])
    assert st is not None, lines[1]
    assert 0.0 < float(st.group(1)) < 60.0
    m = res.metrics()
    table = _table(["joint", "max|e| [rad]", "rms e [rad]", "peak |tau| [N m]",
                    "DAC saturated"],
                   [[n, f"{m[n]['max_error_rad']:.4g}", f"{m[n]['rms_error_rad']:.4g}",
                     f"{m[n]['peak_torque_Nm']:.4g}", "yes" if m[n]["dac_saturated"] else "no"]
                    for n in NAMES])
    assert "\n".join(lines[2:5]) == table
    assert lines[5:] == [f"wrote {csv}"]
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert data.shape == (151, 11)
    np.testing.assert_allclose(data[:, 0], res.t, atol=1e-12)
    np.testing.assert_allclose(data[:, 1:3], res.signals["q"], rtol=1e-9, atol=1e-12)


def test_simulate_text_of_an_unquantised_delayed_run_without_dac(capsys):
    text = _run(capsys, "simulate", "--arm", TWO_LINK, *MOVE, "--duration", "0.05",
                "--no-quantize", "--no-dac", "--sample-rate-hz", "2000", "--delay-ms", "0.25",
                "--wd-hz", "40")
    assert text.splitlines()[0] == (
        f"simulate pd on {LABEL}: move [10,20] -> [40,-10] deg in 1.229 s, perfect model; "
        "2000 Hz, delay 0.25 ms, wd 40 Hz")
    assert text.splitlines()[1].startswith("status: completed (0.05 s simulated, 101 samples, ")


def test_simulate_json_csv_and_default_model_and_hardware(capsys, tmp_path):
    csv = tmp_path / "run.csv"
    out = _json(capsys, "simulate", "--arm", TWO_LINK, *MOVE, "--duration", "0.1",
                "--csv", str(csv))
    move, cl, res = _sim_ref(0.1)
    s = out["settings"]
    assert out["csv"] == str(csv) and csv.is_file()
    assert s["model_error"] == 0.0 and s["outer_loop"] == "pd"
    assert s["sample_rate_hz"] == 1000.0 and s["delay_s"] == 0.0
    assert s["quantize"] is True and s["dac"] is True
    assert s["wd_hz"] == list(cl.gains.wd_hz) and "observer_hz" not in s
    assert "lowpass_hz" not in s and "corrector_hz" not in s
    _metrics_match(out["metrics"], res)


def test_a_safety_stop_exits_3_only_with_strict(capsys):
    """A 1e-6 rad error bound stops the run within a few samples: status and metrics are
    the library's; the exit code is EXIT_SAFETY_STOP with --strict, 0 without."""
    argv = ["simulate", "--arm", TWO_LINK, *MOVE, "--duration", "0.1", "--error-bound-rad",
            "1e-6"]
    move, cl, res = _sim_ref(0.1, error_bound=1e-6)
    st = res.status
    assert not st.completed and st.reason == "error_bound"
    for strict, code in ((False, 0), (True, EXIT_SAFETY_STOP)):
        extra = ["--strict"] if strict else []
        out = _json(capsys, *argv, *extra, code=code)
        assert out["status"] == {"completed": False, "reason": "error_bound",
                                 "joint": st.joint, "time_s": pytest.approx(st.time),
                                 "message": st.message}
        assert out["n_samples"] == res.t.size < 20
        assert out["t_end_s"] == pytest.approx(float(res.t[-1]))
        _metrics_match(out["metrics"], res)
        lines = _run(capsys, *argv, *extra, code=code).splitlines()
        assert lines[1].startswith(f"status: SAFETY STOP (error_bound): {st.message} "
                                   f"({float(res.t[-1]):.4g} s simulated, {res.t.size} "
                                   "samples, ")
        assert lines[2].startswith("joint ") and len(lines) == 5


def test_a_diverged_run_exits_4_and_prints_no_metrics(capsys):
    """wd 110 Hz at a 1 kHz servo rate (stable on the double integrator) with the 99 %
    worst-case model and without the DAC's saturation: the loop runs away; EXIT_DIVERGED
    with or without --strict, and no table of the non-finite record. (wd 1 kHz, unstable
    by itself, is refused before the run: exit 2.)"""
    argv = ["simulate", "--arm", TWO_LINK, *MOVE, "--duration", "0.1", "--wd-hz", "110",
            "--model-error", "0.99", "--no-dac", "--error-bound-rad", "1e300"]
    assert "unstable gains" in _refused(capsys, "simulate", "--arm", TWO_LINK, *MOVE,
                                        "--wd-hz", "1000")
    for extra in ([], ["--strict"]):
        lines = _run(capsys, *argv, *extra, code=EXIT_DIVERGED).splitlines()
        assert len(lines) == 2 and lines[1].startswith("status: SAFETY STOP (diverged): ")
        out = _json(capsys, *argv, *extra, code=EXIT_DIVERGED)
        assert out["status"]["reason"] == "diverged" and out["status"]["completed"] is False


def test_simulate_text_of_an_excitation_names_its_periods(capsys, monkeypatch):
    made = []
    real = any_arm.arm_excitation_trajectory

    def spy(*a, **kw):
        made.append(real(*a, **kw))
        return made[-1]

    monkeypatch.setattr(any_arm, "arm_excitation_trajectory", spy)
    text = _run(capsys, "simulate", "--arm", TWO_LINK, "--excitation", "10", "--duration",
                "0.02")
    (ex,) = made
    assert ex.duration == 10.0 and ex.periods == 1 and ex.base_hz == pytest.approx(0.1)
    assert text.splitlines()[0] == (
        f"simulate pd on {LABEL}: excitation of 10 s (1 x 10 s period, regressor condition "
        f"number {ex.condition_number:.3g}), perfect model; 1000 Hz, delay 0 ms, wd "
        f"{equal_bandwidth_gains(2, ArmHardware()).wd_hz[0]:.4g} Hz, quantised, DAC")


def test_simulate_refuses_a_scara_option_naming_it(capsys):
    err = _refused(capsys, "simulate", "--arm", TWO_LINK, "--inertia-only")
    assert err == ("scara-drake simulate: error: --inertia-only: not available with --arm (an "
                   "arm's loop is its outer loop + computed torque on ArmHardware; see "
                   "scara_drake.arm_loop)\n")


# =============================================================================== tune
def _tune_ref(outer: str, rate: float, delay_s: float, limit: float):
    hw = ArmHardware(servo_rate_hz=rate, delay_s=delay_s)
    if outer == "pd":
        g = equal_bandwidth_gains(2, hw, limit_db=limit)
        peak = sensitivity_peak_db(g.wd_hz[0], zeta=g.zeta[0], period=1 / rate,
                                   delay_s=delay_s)
    else:
        g = default_gains(outer, 2, hw, limit_db=limit)
        peak = structure_sensitivity_peak_db(outer, g.wd_hz[0], zeta=g.zeta[0],
                                             period=1 / rate, delay_s=delay_s)
    return g, peak


TUNE_CASES = [  # outer loop, options, rate, delay, limit, filters
    ("pd", [], 1000.0, 0.0, 6.0, []),
    ("pd", ["--sample-rate-hz", "2000", "--delay-ms", "0.1", "--limit-db", "5"], 2000.0, 1e-4,
     5.0, []),
    ("pd_lowpass", ["--delay-ms", "0.3"], 1000.0, 3e-4, 6.0, ["lowpass_hz"]),
    ("observer_corrector", ["--sample-rate-hz", "4000", "--limit-db", "4"], 4000.0, 0.0, 4.0,
     ["observer_hz", "corrector_hz"]),
]


@pytest.mark.parametrize("outer, opts, rate, delay, limit, filters", TUNE_CASES)
def test_tune_json_is_the_equal_bandwidth_rule_at_the_given_hardware(capsys, outer, opts,
                                                                     rate, delay, limit,
                                                                     filters):
    argv = ["tune", "--arm", TWO_LINK, *opts]
    if outer != "pd":
        argv += ["--outer-loop", outer]
    out = _json(capsys, *argv)
    g, peak = _tune_ref(outer, rate, delay, limit)
    assert peak == pytest.approx(limit, abs=1e-3)          # the rule's own 6 dB (or limit)
    assert set(out) == ENVELOPE | {"table", "rule"}
    assert out["command"] == "tune"
    assert out["settings"] == {"arm": TWO_LINK, "outer_loop": outer, "sample_rate_hz": rate,
                               "delay_s": pytest.approx(delay, rel=1e-15)}
    assert out["rule"] == f"equal bandwidth, {limit:g} dB sensitivity peak"
    assert [r["joint"] for r in out["table"]] == list(NAMES)
    for j, r in enumerate(out["table"]):
        assert set(r) == {"joint", "wd_hz", "zeta", "kp", "kd", "sensitivity_peak_db",
                          *filters}
        assert r["wd_hz"] == pytest.approx(g.wd_hz[j], rel=1e-12)
        assert r["zeta"] == pytest.approx(g.zeta[j], rel=1e-12)
        w = 2 * math.pi * g.wd_hz[j]
        assert r["kp"] == pytest.approx(w ** 2, rel=1e-9)          # kp = wd^2
        assert r["kd"] == pytest.approx(2 * g.zeta[j] * w, rel=1e-9)  # kd = 2 zeta wd
        for k in filters:
            assert r[k] == pytest.approx(getattr(g, k)[j], rel=1e-12)
        assert r["sensitivity_peak_db"] == pytest.approx(peak, abs=1e-9)


@pytest.mark.parametrize("outer, opts, rate, delay, limit, filters",
                         [TUNE_CASES[1], TUNE_CASES[3]])
def test_tune_text_is_the_rules_table_with_its_units(capsys, outer, opts, rate, delay, limit,
                                                     filters):
    argv = ["tune", "--arm", TWO_LINK, *opts]
    if outer != "pd":
        argv += ["--outer-loop", outer]
    lines = _run(capsys, *argv).splitlines()
    g, peak = _tune_ref(outer, rate, delay, limit)
    ratios = {"observer_hz": "observer 2 wd", "corrector_hz": "corrector 1 wd"}
    assert lines[0] == (f"tune {outer} for {LABEL}: equal bandwidth, the largest wd with a "
                        f"{limit:g} dB sensitivity peak on the rigid decoupled loop at "
                        f"{rate:g} Hz, delay {delay * 1e3:g} ms"
                        + "".join(", " + ratios[k] for k in filters))
    w = [2 * math.pi * x for x in g.wd_hz]
    table = _table(["joint", "wd [Hz]", "zeta", "kp [1/s^2]", "kd [1/s]",
                    *(f"{k[:-3]} [Hz]" for k in filters), "|S| peak [dB]"],
                   [[n, f"{g.wd_hz[j]:.4g}", f"{g.zeta[j]:.3g}", f"{w[j] ** 2:.5g}",
                     f"{2 * g.zeta[j] * w[j]:.5g}", *(f"{getattr(g, k)[j]:.4g}" for k in filters),
                     f"{peak:.3f}"] for j, n in enumerate(NAMES)])
    assert lines[1:] == table.splitlines()


def test_tune_refuses_a_gain_option_naming_it(capsys):
    err = _refused(capsys, "tune", "--arm", TWO_LINK, "--wd-hz", "30")
    assert err == ("scara-drake tune: error: --wd-hz: not available with --arm (an arm's gains "
                   "follow the equal-bandwidth 6 dB rule on its rigid model)\n")
    err = _refused(capsys, "tune", "--arm", TWO_LINK, "--outer-loop", "decentralized")
    assert "--outer-loop" in err and "decentralized" in err


def test_tune_takes_its_settings_from_a_config_file(capsys, tmp_path):
    """--config FILE's [tune] table (the command's own --config) reaches the rule."""
    cfg = tmp_path / "tune.toml"
    cfg.write_text("[tune]\nlimit_db = 5.0\nsample_rate_hz = 2000.0\n", encoding="utf-8")
    out = _json(capsys, "tune", "--arm", TWO_LINK, "--config", str(cfg))
    g, peak = _tune_ref("pd", 2000.0, 0.0, 5.0)
    assert out["rule"] == "equal bandwidth, 5 dB sensitivity peak"
    assert out["settings"]["sample_rate_hz"] == 2000.0
    assert [r["wd_hz"] for r in out["table"]] == pytest.approx(list(g.wd_hz), rel=1e-12)


# ============================================ defects found while scoring (fixed since)
@pytest.mark.parametrize("argv", [["frf", "--arm", TWO_LINK, "--n", "3"],
                                  ["simulate", "--arm", TWO_LINK, *MOVE, "--duration", "0.02"]])
def test_an_arms_csv_replaces_an_existing_file_only_with_force(capsys, tmp_path, argv):
    """--force: "replace existing output files (refused otherwise)", as on the SCARA's
    path; frf --arm and simulate --arm overwrote the user's file without it."""
    csv = tmp_path / "old.csv"
    csv.write_text("the user's data\n", encoding="utf-8")
    err = _refused(capsys, *argv, "--csv", str(csv))
    assert err.startswith(f"scara-drake {argv[0]}: error: --csv: '{csv}' exists; "), err
    assert csv.read_text(encoding="utf-8") == "the user's data\n"
    _run(capsys, *argv, "--csv", str(csv), "--force")
    assert csv.read_text(encoding="utf-8").startswith(("freq_hz,", "t_s,"))


def test_an_arms_frf_names_an_f_max_below_f_min(capsys):
    """As the SCARA's frf (the arm's named no option: "f_max must be > f_min")."""
    err = _refused(capsys, "frf", "--arm", TWO_LINK, "--f-min", "100", "--f-max", "10")
    assert err == "scara-drake frf: error: --f-max: must exceed --f-min (100 Hz), got 10\n"


def test_a_prismatic_joints_value_is_printed_with_its_metres(capsys):
    """sdf/scara.sdf's vertical joint at 0.3 m: sweep and frf printed "[0.3,30,0,0] deg"
    (and sweep warned of a division by zero: the vertical axis's couplings are exactly 0)."""
    scara = str(ROOT / "sdf" / "scara.sdf")
    for argv in (["sweep"], ["frf", "--n", "2"]):
        with warnings.catch_warnings():   # nor a divide-by-zero warning for its exact zeros
            warnings.simplefilter("error")
            first = _run(capsys, *argv, "--arm", scara, "--q", "0.3,30,0,0").splitlines()[0]
        assert " at q = [0.3,30,0,0] deg; m" in first, first
    first = _run(capsys, "sweep", "--arm", TWO_LINK, "--q", "30,60").splitlines()[0]
    assert " at q = [30,60] deg, " in first, first


def test_simulate_prints_every_joints_wd_when_they_differ(capsys):
    """--wd-hz 40,60: the text printed the first joint's 40 Hz alone (the JSON had both)."""
    argv = ["simulate", "--arm", TWO_LINK, *MOVE, "--duration", "0.02", "--wd-hz", "40,60"]
    first = _run(capsys, *argv).splitlines()[0]
    assert first.endswith("; 1000 Hz, delay 0 ms, wd [40,60] Hz, quantised, DAC"), first
    assert _json(capsys, *argv)["settings"]["wd_hz"] == [40.0, 60.0]


def test_simulate_names_a_prismatic_joints_metres_and_newtons(capsys):
    """tests/data/four_link.urdf's lift is prismatic: its error is in m and its actuator
    effort in N; the table's header said [rad] and [N m] for every joint."""
    text = _run(capsys, "simulate", "--arm", str(ROOT / "tests" / "data" / "four_link.urdf"),
                "--duration", "0.02")
    header = _cells(text.splitlines()[2])[0]
    assert header == ["joint", "max|e| [rad; m]", "rms e [rad; m]", "peak |tau| [N m; N]",
                      "DAC saturated"], header
