"""Tests written after cli/any_arm.py's second mutation run (issue 26, docs/mutation.md),
kept apart so that writing them reset no verdict; their kills are checked through the
trampoline ("by hand")."""

from __future__ import annotations

import argparse
import json
from types import SimpleNamespace

import numpy as np
import pytest
from test_cli_any_arm_mutants import TWO_LINK, _args, _arm_file

from scara_drake import cli
from scara_drake.arm import load_arm
from scara_drake.cli import any_arm, shared
from scara_drake.cli.shared import CliError
from scara_drake.systems.arm_blocks import ArmHardware
from scara_drake.systems.arm_outer_loops import default_gains, gains_at


def test_a_move_and_an_excitation_together_are_refused_by_the_excitation():
    """The parser keeps them exclusive; a namespace with both (a configured move) too."""
    args = _args("simulate", "--arm", TWO_LINK, "--excitation", "10")
    args.move = [shared.Angles((0.0, 0.0), "0,0"), shared.Angles((1.0, 1.0), "1,1")]
    with pytest.raises(CliError) as exc:
        any_arm.arm_loop_config(args)
    assert str(exc.value) == "--excitation: give either --move or --excitation"


@pytest.mark.parametrize("opt", ["--v-max", "--a-max"])
def test_an_excitations_limits_are_one_value_for_every_joint(opt):
    with pytest.raises(CliError) as exc:
        any_arm.arm_loop_config(_args("simulate", "--arm", TWO_LINK, "--excitation", "10",
                                      opt, "1,2,3"))
    assert str(exc.value) == f"{opt}: give one value for every joint of an arm, got 1,2,3"


def test_an_excitation_keeps_90_percent_of_the_room_below_a_negative_range(tmp_path,
                                                                          monkeypatch):
    """A joint in [-1.5, -0.5] rad is centred at -1 rad with 0.5 rad of room either side:
    the amplitude is 0.9 x 0.5 rad when that room is the least."""
    seen = {}
    real = any_arm.arm_excitation_trajectory

    def spy(arm, duration, **kw):
        seen.update(kw)
        return real(arm, duration, **kw)

    monkeypatch.setattr(any_arm, "arm_excitation_trajectory", spy)
    path = _arm_file(tmp_path, {"lift": (-1.0, 1.0), "swing": (-1.5, -0.5)})
    any_arm.arm_loop_config(_args("simulate", "--arm", path, "--excitation", "10"))
    np.testing.assert_allclose(seen["q_center"], [0.0, -1.0, 0.0, 0.0], rtol=1e-15, atol=0)
    assert seen["q_amplitude"] == pytest.approx(0.45, rel=1e-12)


def test_a_refused_worst_model_is_blamed_on_model_error():
    """A model error of 100 % scales a mass to 0: the library's refusal names the option."""
    with pytest.raises(CliError, match=r"^--model-error: "):
        any_arm._worst_model(load_arm(TWO_LINK), np.zeros(2), 1.0)


def test_an_excitations_duration_not_whole_periods_is_blamed_on_excitation():
    with pytest.raises(CliError) as exc:
        any_arm.arm_loop_config(_args("simulate", "--arm", TWO_LINK, "--excitation", "4"))
    assert str(exc.value).startswith("--excitation: duration_s must be a positive whole "
                                     "number of periods 1/base_hz = 10 s, got 4.0"), exc.value


@pytest.mark.parametrize("at", ["start", "end"])
def test_an_excitations_worst_model_is_app_gs_corner_at_its_centre(at):
    """The excitation starts and ends at its centre: the worst model there either way."""
    cfg = any_arm.arm_loop_config(_args("simulate", "--arm", TWO_LINK, "--excitation", "10",
                                        "--model-error", "0.07", "--model-error-at", at))
    arm = cfg.plant_params
    wc = any_arm.worst_case_decoupling(0.07, np.zeros(2), params=arm)
    probe = np.radians([25.0, 35.0])
    np.testing.assert_allclose(cfg.model_params.mass_matrix(probe),
                               arm.perturbed(0.07, wc.signs).mass_matrix(probe), rtol=1e-14)


def test_a_filter_without_wd_takes_the_default_gains_at_the_loops_own_rate():
    cfg = any_arm.arm_loop_config(_args("simulate", "--arm", TWO_LINK, "--move", "0,0", "1,1",
                                        "--outer-loop", "pd_lowpass", "--lowpass-hz", "150",
                                        "--sample-rate-hz", "500"))
    ref = default_gains("pd_lowpass", 2, ArmHardware(servo_rate_hz=500.0))
    assert cfg.gains.lowpass_hz == (150.0, 150.0) and cfg.gains.wd_hz == ref.wd_hz
    assert ref.wd_hz != default_gains("pd_lowpass", 2).wd_hz


def test_a_refused_hardware_is_blamed_on_the_option_its_message_names():
    args = _args("simulate", "--arm", TWO_LINK, "--move", "0,0", "1,1")
    args.sample_rate_hz = -5.0
    with pytest.raises(CliError, match=r"^--sample-rate-hz: servo_rate_hz"):
        any_arm.arm_loop_config(args)
    args = _args("simulate", "--arm", TWO_LINK, "--move", "0,0", "1,1", "--delay-ms", "1")
    with pytest.raises(CliError, match=r"^--delay-ms: delay_s must lie in \[0, the servo "):
        any_arm.arm_loop_config(args)


def test_a_namespace_without_the_optional_options_gives_their_defaults():
    """The helpers read what a command's parser may not define as not given: no gain
    filter options (a command with --wd-hz only), no record of the given options."""
    arm = load_arm(TWO_LINK)
    g = any_arm.wd_gains(argparse.Namespace(wd_hz=(30.0,)), arm, "pd")
    assert g.wd_hz == (30.0, 30.0) and g.lowpass_hz is None
    assert any_arm.refuse_options(argparse.Namespace(), _args("frf")._sub_actions, set(),
                                  "why") is None
    with pytest.raises(CliError, match=r"^--flexible: not available with --arm \(why\)$"):
        any_arm.refuse_options(argparse.Namespace(_config_dests={"flexible"}),
                               _args("frf")._sub_actions, set(), "why")
    with pytest.raises(CliError, match=r"^--flexible: not available with --arm \(why\)$"):
        any_arm.refuse_options(argparse.Namespace(_cli_dests={"flexible"}),
                               _args("frf")._sub_actions, set(), "why")


def test_one_joints_gains_and_a_rate_too_slow_for_the_rule():
    """wd_gains reads only the arm's joint count: one joint gets one of everything; default
    gains the 6 dB rule cannot meet at the loop's rate are blamed on --sample-rate-hz."""
    one = SimpleNamespace(num_joints=1)
    g = any_arm.wd_gains(argparse.Namespace(wd_hz=(30.0,)), one, "pd_lowpass")
    ref = gains_at("pd_lowpass", 30.0, 1)
    assert (g.wd_hz, g.lowpass_hz, g.lowpass_damping) == (ref.wd_hz, ref.lowpass_hz,
                                                          ref.lowpass_damping)
    with pytest.raises(CliError, match=r"^--sample-rate-hz: no natural frequency"):
        any_arm.wd_gains(argparse.Namespace(lowpass_hz=(150.0,)), load_arm(TWO_LINK),
                         "pd_lowpass", ArmHardware(servo_rate_hz=0.001))


def test_simulates_json_motion_and_csv_columns_are_the_runs_in_si(capsys, tmp_path):
    """The settings' motion (a move's ends and duration; an excitation's periods, base
    frequency, condition number and centre) and the CSV's columns, each with its unit."""
    csv = tmp_path / "run.csv"
    assert cli.main(["simulate", "--arm", TWO_LINK, "--move", "0,0", "10,-10", "--json",
                     "--csv", str(csv)]) == 0
    out = json.loads(capsys.readouterr().out)
    m = out["settings"]["motion"]
    assert set(m) == {"q_start_rad", "q_end_rad", "duration_s"}
    np.testing.assert_array_equal(m["q_start_rad"], [0.0, 0.0])
    np.testing.assert_allclose(m["q_end_rad"], np.radians([10.0, -10.0]), rtol=1e-15)
    names = ("shoulder", "elbow")
    want = ["t_s"] + [f"{s}_{j}_{u}" for s, u in (("q", "rad"), ("q_ref", "rad"),
                                                  ("error", "rad"), ("tau", "Nm"),
                                                  ("dac_counts", "counts")) for j in names]
    assert csv.read_text().splitlines()[0].split(",") == want
    cfg = any_arm.arm_loop_config(_args("simulate", "--arm", TWO_LINK, "--excitation", "10"))
    ex = cfg.motion
    assert any_arm._motion_settings(ex) == {
        "excitation_s": ex.duration, "periods": ex.periods, "base_hz": ex.base_hz,
        "condition_number": ex.condition_number, "q_center_rad": ex.q0,
        "duration_s": ex.duration}
