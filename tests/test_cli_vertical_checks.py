"""What ``vertical`` and ``pick-and-move`` give for a command line (issue 26, the CLI's
argument checks; docs/mutation.md): the settings in SI, the run the library makes of the
same loop (ch. 7, eqs. 7.3-7.8; App. N's PD), each refusal's option and value on one line
(exit 2), and pick-and-move's arguments to the study (App. G.2) through a spy."""

from __future__ import annotations

import numpy as np
import pytest
from cli_capture import cli_error, cli_json

from scara_drake import cli
from scara_drake.constants import SECTION_7_3_INITIAL_MASS_KG
from scara_drake.gains import FINAL_GAINS
from scara_drake.vertical import (
    FrictionModel,
    VerticalPdGains,
    build_vertical_loop,
    move_reference,
    simulate_vertical,
    step_reference,
)


def _same_metrics(printed: dict, run: dict) -> None:
    """The JSON's metrics are the run's: None (no settling) where the run has None, the
    numbers to 1e-12 (pytest's approx refuses None expected values since pytest 9.2)."""
    assert printed.keys() == run.keys()
    for k, v in run.items():
        if v is None:
            assert printed[k] is None, k
        else:
            assert printed[k] == pytest.approx(v, rel=1e-12, abs=1e-15), k


def test_every_vertical_option_reaches_the_loop_in_si(capsys):
    """A PD run with every option off its default: the settings as given in SI (2 kHz,
    0.2 ms, gamma's three values) and the metrics of the library's own run of that loop."""
    out = cli_json(capsys, "vertical", "--controller", "pd", "--step", "0.002",
                "--natural-hz", "2", "--damping", "0.8", "--lam", "5", "--gamma", "10,20,30",
                "--payload", "1", "--fc", "50", "--fv", "600", "--stribeck", "80,0.01",
                "--model-fc", "40", "--model-fv", "500", "--ki-counts", "0.1",
                "--start", "0.3", "--noise-counts", "0.5", "--seed", "3",
                "--sample-rate-hz", "2000", "--delay-ms", "0.2", "--no-quantize", "--no-dac",
                "--error-bound-m", "0.04", "--initial-mass", "19", "--duration", "0.2")
    s = out["settings"]
    assert s == {
        "controller": "pd", "reference": {"kind": "step", "step_m": 0.002, "natural_hz": 2.0,
                                          "damping": 0.8},
        "lam": 5.0, "gamma": [10.0, 20.0, 30.0], "initial_mass_kg": 19.0, "payload_kg": 1.0,
        "plant_friction": {"fc_N": 50.0, "fv_Ns_per_m": 600.0, "stribeck": [80.0, 0.01],
                           "stiction": False},
        "model_friction": {"fc_N": 40.0, "fv_Ns_per_m": 500.0}, "ki_counts": 0.1,
        "start_m": 0.3, "noise_counts": 0.5, "seed": 3, "sample_rate_hz": 2000.0,
        "delay_s": pytest.approx(2e-4, rel=1e-12), "quantize": False, "dac": False,
        "error_bound_m": 0.04, "duration_s": pytest.approx(0.2, abs=1e-9)}
    assert out["notes"] == ["plant friction memoryless (sign(0) = 0), as the report's "
                            "section 7.3 simulation; --stiction holds a resting axis (our "
                            "Table 7.1, Fig. 7.4)"]
    assert out["final_estimates"] is None and out["status"]["completed"]
    loop = build_vertical_loop(
        "pd", step_reference(0.002, 2.0, 0.8), lam=5.0, gamma=(10.0, 20.0, 30.0),
        initial_mass_kg=19.0, payload_kg=1.0,
        plant_friction=FrictionModel(50.0, 600.0, (80.0, 0.01)),
        model_friction=FrictionModel(40.0, 500.0), sample_rate_hz=2000.0, quantize=False,
        delay_s=2e-4, dac=False, pd_gains=VerticalPdGains(ki_counts=0.1), start_m=0.3,
        encoder_noise_counts=0.5, seed=3, error_bound_m=0.04, stiction=False)
    res = simulate_vertical(loop, 0.2)
    _same_metrics(out["metrics"], res.metrics())
    assert out["n_samples"] == res.t.size == 401
    assert out["t_end_s"] == pytest.approx(0.2, abs=1e-9)


def test_an_mrac_move_with_stiction_and_the_friction_model_from_the_stage(capsys):
    """``--move`` at its limits, MRAC from 20.5 kg (17 kg only on a step), one gamma, the
    controller's friction model defaulting to the stage's, the last estimates of eq. 7.8."""
    out = cli_json(capsys, "vertical", "--move", "0.01", "--v-max", "0.1", "--a-max", "0.5",
                "--fc", "80", "--fv", "900", "--stiction", "--lam", "5", "--gamma", "20",
                "--duration", "0.3")
    s = out["settings"]
    assert s["reference"] == {"kind": "move", "distance_m": 0.01, "v_max_m_s": 0.1,
                              "a_max_m_s2": 0.5}
    assert s["gamma"] == 20.0 and s["lam"] == 5.0 and s["initial_mass_kg"] == 20.5
    assert s["plant_friction"] == {"fc_N": 80.0, "fv_Ns_per_m": 900.0, "stribeck": None,
                                   "stiction": True}
    assert s["model_friction"] == {"fc_N": 80.0, "fv_Ns_per_m": 900.0}
    assert s["delay_s"] == pytest.approx(5 / 24 * 1e-3, rel=1e-12)
    assert s["quantize"] is True and s["dac"] is True and s["sample_rate_hz"] == 1000.0
    assert out["notes"] == []
    loop = build_vertical_loop(
        "mrac", move_reference(0.01, 0.1, 0.5), lam=5.0, gamma=20.0, initial_mass_kg=20.5,
        plant_friction=FrictionModel(80.0, 900.0), model_friction=FrictionModel(80.0, 900.0),
        stiction=True)
    res = simulate_vertical(loop, 0.3)
    _same_metrics(out["metrics"], res.metrics())
    est = res.estimates[-1]
    assert out["final_estimates"] == pytest.approx(
        {"mass_kg": est[0], "fc_N": est[1], "fv_Ns_per_m": est[2]}, rel=1e-12)
    assert out["final_estimates"]["mass_kg"] == out["metrics"]["final_mass_estimate_kg"]
    st = res.status
    assert out["status"] == {"completed": st.completed, "reason": st.reason,
                             "joint": st.joint, "time_s": st.time, "message": st.message}
    assert out["command"] == "vertical" and out["wall_time_s"] > 0
    # the text shows the last estimates of MRAC
    assert cli.main(["vertical", "--move", "0.01", "--v-max", "0.1", "--a-max", "0.5",
                     "--fc", "80", "--fv", "900", "--stiction", "--lam", "5", "--gamma",
                     "20", "--duration", "0.3"]) == 0
    text = capsys.readouterr().out
    for label, v in (("final mass estimate [kg]", est[0]), ("final fc estimate [N]", est[1]),
                     ("final fv estimate [N s/m]", est[2])):
        assert f"{label}  " in text and f"{v:.4g}" in text


def test_the_error_bound_stops_the_run_as_the_librarys(capsys):
    out = cli_json(capsys, "vertical", "--controller", "pd", "--error-bound-m", "1e-6",
                "--duration", "0.3")
    loop = build_vertical_loop("pd", step_reference(0.01, 1.0, 1.0), initial_mass_kg=20.5,
                               error_bound_m=1e-6, stiction=False)
    st = simulate_vertical(loop, 0.3).status
    assert st.reason == "error_bound" and not st.completed
    assert out["status"] == {"completed": False, "reason": "error_bound", "joint": st.joint,
                             "time_s": st.time, "message": st.message}
    assert out["settings"]["error_bound_m"] == 1e-6


def test_the_default_step_is_10_mm_from_17_kg_and_the_text_says_it(capsys):
    out = cli_json(capsys, "vertical", "--duration", "0.05")
    assert out["settings"]["reference"] == {"kind": "step", "step_m": 0.01,
                                            "natural_hz": 1.0, "damping": 1.0}
    assert out["settings"]["initial_mass_kg"] == SECTION_7_3_INITIAL_MASS_KG == 17.0
    assert out["notes"][0].startswith("initial mass estimate 17 kg: the start that gives "
                                      "section 7.3's 6 mm")
    assert cli.main(["vertical", "--duration", "0.05"]) == 0
    text = capsys.readouterr().out.splitlines()
    assert text[0].startswith("note: initial mass estimate 17 kg")
    assert text[1].startswith("note: plant friction memoryless")
    assert text[2].startswith("vertical MRAC lam 10, gamma 30: step 0.01 m")


@pytest.mark.parametrize(("argv", "line"), [
    (["--gamma", "1,2"], "--gamma: expected one value or three (mass,fc,fv), got 2"),
    (["--gamma", "1,2,3,4"], "--gamma: expected one value or three (mass,fc,fv), got 4"),
    (["--stribeck", "80"], "--stribeck: expected FS,VS (peak force [N], velocity [m/s])"),
    (["--stribeck", "80,0.01,1"],
     "--stribeck: expected FS,VS (peak force [N], velocity [m/s])"),
    (["--stribeck", "80,0"],
     "--stribeck: FrictionModel.stribeck velocity vs [m/s] must be positive, got 0.0"),
    (["--step", "2"], "--step: step_m = 2.0 m lies beyond the 0.88 m stroke of the "
                      "vertical axis"),
    (["--move", "2"], "--move: distance_m = 2.0 m lies beyond the 0.88 m stroke"),
    (["--move", "0.1", "--a-max", "1e-300"], "--a-max: MoveReference: a_max is too small"),
    (["--move", "0.1", "--v-max", "1e-300"], "--v-max: MoveReference: v_max is too small")])
def test_vertical_refusals_name_the_option_and_the_value(capsys, argv, line):
    err = cli_error(capsys, "vertical", *argv, "--duration", "0.01")
    assert err.startswith(f"scara-drake vertical: error: {line}")


def test_the_edges_gamma_and_stribeck_accept(capsys):
    # one and three gammas, two Stribeck numbers: just inside what is refused above
    for argv in (["--gamma", "5"], ["--gamma", "5,6,7"], ["--stribeck", "80,0.01"]):
        out = cli_json(capsys, "vertical", "--controller", "pd", *argv, "--duration", "0.01")
        assert out["status"]["completed"]


# ------------------------------------------------------------------ pick-and-move
class _Spy:
    def __init__(self):
        self.calls = []

    def __call__(self, payload, motion, **kw):
        self.calls.append((payload, motion, kw))
        if kw["lift_m"] > 0.88:
            raise ValueError(f"lift_m = {kw['lift_m']} m lies beyond the stroke")
        if kw["gamma"] > 1e6:
            raise ValueError(f"lam and gamma: gamma = {kw['gamma']} too large")
        if payload > 10:
            raise ValueError("ScaraParameters.I3 must be positive")
        if payload > 5:
            raise ValueError(f"lift_m = {kw['lift_m']} m with payload_kg = {payload} kg")
        if kw["model_error"] > 0.5:
            raise ValueError(f"model_error = {kw['model_error']} too large")

        class Study:
            def format(self):
                return "THE STUDY"
        case = {"max_error_rad": [1e-3, 2e-3, 3e-3], "payload_estimate_kg": payload,
                "margin_db": 6.0, "worst_case_margin_db": 3.0, "status": "completed"}
        return {"none": case, "mrac": case, "exact": case, "extra": 1, "study": Study(),
                "lift": {"estimates_kg": [payload], "max_error_m": 1e-4}}


@pytest.fixture
def spy(monkeypatch):
    import scara_drake.studies as studies

    s = _Spy()
    monkeypatch.setattr(studies, "pick_and_move", s)
    return s


def test_pick_and_move_hands_its_options_to_the_study(capsys, spy):
    out = cli_json(capsys, "pick-and-move", "--payload", "0.7", "--motion", "3", "--lift", "0.2",
                "--lam", "150", "--gamma", "120", "--model-error", "0.07")
    payload, motion, kw = spy.calls[-1]
    assert (payload, motion) == (0.7, 3)
    assert kw == {"lift_m": 0.2, "lam": 150.0, "gamma": 120.0, "outer_loop": "pd",
                  "gains": FINAL_GAINS, "model_error": 0.07}
    assert out["settings"] == {"payload_kg": 0.7, "motion": 3, "outer_loop": "pd",
                               "lift_m": 0.2, "lam": 150.0, "gamma": 120.0,
                               "model_error": 0.07}
    assert out["command"] == "pick-and-move"
    assert set(out["cases"]) == {"none", "mrac", "exact"}
    assert out["cases"]["mrac"]["payload_estimate_kg"] == 0.7
    assert out["lift"] == {"estimates_kg": [0.7], "max_error_m": 1e-4}
    assert cli.main(["pick-and-move"]) == 0
    assert capsys.readouterr().out == "THE STUDY\n"
    payload, motion, kw = spy.calls[-1]
    assert (payload, motion) == (0.5, 7)
    assert kw == {"lift_m": 0.1, "lam": 200.0, "gamma": 200.0, "outer_loop": "pd",
                  "gains": FINAL_GAINS, "model_error": 0.05}


@pytest.mark.parametrize("outer", ["pd_lowpass", "observer_corrector"])
def test_pick_and_move_gives_the_final_gains_to_pd_only(capsys, spy, outer):
    cli_json(capsys, "pick-and-move", "--outer-loop", outer)
    assert spy.calls[-1][2]["gains"] is None and spy.calls[-1][2]["outer_loop"] == outer


@pytest.mark.parametrize(("argv", "start"), [
    (["--lift", "0.9"], "--lift: lift_m = 0.9 m"),
    (["--gamma", "1e7"], "--lam, --gamma: lam and gamma"),
    (["--payload", "11"], "--payload: ScaraParameters.I3"),
    (["--payload", "6"], "--lift, --payload: lift_m = 0.1 m with payload_kg = 6.0 kg"),
    (["--model-error", "0.6"], "--model-error: model_error = 0.6 too large")])
def test_pick_and_move_blames_the_option_its_study_names(capsys, spy, argv, start):
    err = cli_error(capsys, "pick-and-move", *argv)
    assert err.startswith(f"scara-drake pick-and-move: error: {start}")


def test_the_pd_run_measures_no_mass_and_every_sample_is_counted(capsys):
    out = cli_json(capsys, "vertical", "--controller", "pd", "--duration", "0.05")
    assert out["n_samples"] == 51 and out["settings"]["initial_mass_kg"] == 20.5
    assert np.isfinite(out["metrics"]["max_error_m"])
