"""Tests written for the surviving mutants of scara_drake/cli/options.py (issue 26,
docs/mutation.md): the helpers called directly and real ``simulate`` command lines parsed
into the LoopConfig they give: values in SI after parsing, Table 6.1 / I gains where a
structure takes them, the dotted field a flag replaces over a file's value, refusals by the
option they name first."""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
import pytest

from scara_drake import LoopConfig
from scara_drake.analysis import worst_case_model
from scara_drake.cli import _parse, build_parser
from scara_drake.cli.options import (
    FLAGS,
    _culprit,
    _dest,
    _file_data,
    _json_table,
    _put,
    _shown,
    add_outer_loop_option,
    loop_config,
)
from scara_drake.cli.shared import CliError
from scara_drake.constants import COMPUTATION_DELAY_S
from scara_drake.gains import DECENTRALIZED_GAINS, FINAL_GAINS, REPORT_GAINS
from scara_drake.loop_config import HardwareConfig, config_fields
from scara_drake.parameters import ScaraParameters
from scara_drake.trajectory import SERVO_PERIOD, PointToPoint, motion

NOMINAL = ScaraParameters.nominal()
DEG = np.pi / 180.0


def _args(*argv: str) -> argparse.Namespace:
    return _parse(build_parser(), ["simulate", *argv])


def _config(*argv: str) -> tuple[LoopConfig, int | None]:
    return loop_config(_args(*argv))


def _refused(*argv: str) -> str:
    with pytest.raises(CliError) as err:
        _config(*argv)
    return str(err.value)


def _simulate():
    return build_parser()._scara_subparsers["simulate"]


def _action(flag: str) -> argparse.Action:
    return next(a for a in _simulate()._actions if flag in a.option_strings)


# ------------------------------------------------------------------ the parser's pieces
def test_json_table_reads_an_object_and_names_what_is_not_one():
    assert _json_table('{"lam_hz": 5.0, "m": [1, 2]}') == {"lam_hz": 5.0, "m": [1, 2]}
    assert _json_table("{}") == {}
    with pytest.raises(argparse.ArgumentTypeError) as err:
        _json_table("[1, 2]")
    assert "'[1, 2]'" in str(err.value) and "JSON object" in str(err.value)
    with pytest.raises(argparse.ArgumentTypeError) as err:
        _json_table("{lam: 5}")
    # the text given and the decoder's own reason
    assert "'{lam: 5}'" in str(err.value)
    assert "Expecting property name enclosed in double quotes" in str(err.value)


def test_dest_is_the_option_without_dashes():
    assert _dest("hardware.sample_rate_hz") == "sample_rate_hz"
    assert _dest("hardware.dac") == "no_dac"
    assert _dest("inner.state") == "decoupler_state"
    assert _dest("hardware.encoder_counts_per_rev") == "encoder_counts_per_rev"


def test_shown_defaults_print_as_the_numbers_the_user_types():
    assert _shown((131.0, 283.0, 356.0)) == "131,283,356"
    assert _shown((0.5, 1e-7, 2.0)) == "0.5,1e-07,2"
    assert _shown(1000.0) == "1000"
    assert _shown(0.05) == "0.05"
    assert _shown(4000000) == "4000000"
    assert _shown("drake") == "drake"


def test_generic_options_by_field_type():
    sub = _simulate()
    # a float: positive, X, no default of its own (None: the file's or the dataclass's)
    a = _action("--error-bound-rad")
    assert a.metavar == "X" and a.default is None and a.dest == "error_bound_rad"
    assert a.type("0.25") == 0.25
    assert a.help.endswith(" (default: 0.05)")
    assert _action("--sample-rate-hz").help.endswith(" (default: 1000)")
    assert _action("--encoder-counts-per-rev").help.endswith(" (default: 4000000)")
    assert _action("--vertical-position-m").help.endswith(" (default: 0.44)")
    # a triple: a,b,c
    a = _action("--ktau2dac-controller")
    assert a.metavar == "A,B,C" and a.type("1,2,3") == (1.0, 2.0, 3.0)
    assert a.help.endswith(" (default: 131,283,356)")
    assert "default" not in _action("--ktau2dac-amplifier").help      # None: not shown
    # a table: JSON, and no default shown (a dataclass or a dict)
    for flag in ("--inner-options", "--vertical-gains", "--motor", "--joint-friction"):
        a = _action(flag)
        assert a.metavar == "JSON" and a.type('{"x": 1}') == {"x": 1}, flag
        assert "(default" not in a.help, flag
    # a choice: the values __post_init__ accepts, shown as the default
    a = _action("--decoupler-backend")
    assert a.choices == ("drake", "bps") and a.metavar is None
    assert a.help.endswith(" (default: drake)")
    assert _action("--vertical").choices == ("clamped", "controlled")
    # booleans: a store_true flag; "turn off:" only where the default is True
    for flag, off in (("--no-dac", True), ("--no-flexible", True), ("--no-quantize", True),
                      ("--fused", False), ("--inertia-only", False)):
        a = _action(flag)
        assert isinstance(a, argparse._StoreTrueAction), flag
        assert a.help.startswith("turn off: ") is off, flag
    args = sub.parse_args([])
    assert args.no_dac is False and args.fused is False and args.error_bound_rad is None
    for bad in (["--error-bound-rad", "0"], ["--decoupler-backend", "numpy"],
                ["--ktau2dac-controller", "1,2"], ["--inner-options", "[1]"]):
        with pytest.raises(SystemExit):
            sub.parse_args(bad)


def test_the_config_parts_each_have_one_group():
    sub = _simulate()
    titles = [g.title for g in sub._action_groups]
    for part in ("hardware", "inner", "actuators", "vertical"):
        assert titles.count(f"{part} (LoopConfig.{part})") == 1, part
    where = {o: g.title for g in sub._action_groups for a in g._group_actions
             for o in a.option_strings}
    for f in config_fields():
        if f.name == "log":
            continue
        flag = {"hardware.delay_s": "--delay-ms"}.get(f.name)
        flag = flag or FLAGS[f.name]
        part = f.name.partition(".")[0]
        if "." in f.name:
            assert where[flag] == f"{part} (LoopConfig.{part})", f.name
        else:
            assert "LoopConfig." not in str(where.get(flag)), f.name


def test_the_special_options_parse_their_ranges():
    sub = _simulate()
    assert sub.parse_args(["--motion", "1"]).motion == 1
    assert sub.parse_args(["--motion", "8"]).motion == 8
    for bad in ("0", "9"):
        with pytest.raises(SystemExit):
            sub.parse_args(["--motion", bad])
    with pytest.raises(SystemExit):                      # one of motion, move, excitation
        sub.parse_args(["--motion", "3", "--move", "0,0,0", "1,1,1"])
    with pytest.raises(SystemExit):
        sub.parse_args(["--motion", "3", "--excitation", "10"])
    args = sub.parse_args([])
    assert args.motion is None and args.move is None and args.excitation is None
    assert args.gains is None and args.model_error_at == "start"
    assert args.v_max is None and args.a_max is None and args.payload is None
    assert args.model_error is None and args.delay_ms is None
    assert sub.parse_args(["--model-error-at", "end"]).model_error_at == "end"
    assert sub.parse_args(["--v-max", "2,3,4"]).v_max == pytest.approx([2.0, 3.0, 4.0])
    assert sub.parse_args(["--a-max", "5"]).a_max == pytest.approx(5.0)
    assert sub.parse_args(["--payload", "0"]).payload == 0.0
    assert sub.parse_args(["--excitation", "20"]).excitation == 20.0
    assert sub.parse_args(["--model-error", "0.1"]).model_error == pytest.approx(0.1)
    for bad in (["--payload", "-1"], ["--excitation", "0"], ["--v-max", "0"],
                ["--a-max", "-2"], ["--model-error", "1.5"], ["--delay-ms", "-0.1"],
                ["--model-error-at", "middle"]):
        with pytest.raises(SystemExit):
            sub.parse_args(bad)
    delay = next(a for a in sub._actions if "--delay-ms" in a.option_strings)
    assert "[ms]" in delay.help and "[s]" not in delay.help
    assert delay.help.endswith(f" (default {COMPUTATION_DELAY_S * 1e3:.4g} ms)")
    assert delay.help.endswith(" (default 0.2083 ms)") and delay.metavar == "MS"
    hardware = next(g for g in sub._action_groups if g.title == "hardware (LoopConfig.hardware)")
    assert delay in hardware._group_actions


# ------------------------------------------------------------------ the dotted fields
def test_put_sets_a_dotted_key_and_keeps_the_rest_of_the_table():
    inner = {"law": "passivity"}
    data = {"inner": inner, "motion": 3}
    _put(data, "inner.state", "reference")
    assert data == {"inner": {"law": "passivity", "state": "reference"}, "motion": 3}
    assert inner == {"law": "passivity"}                  # the given table is not changed
    data = {"hardware": 5}
    _put(data, "hardware.dac", False)                     # a non-table is replaced
    assert data == {"hardware": {"dac": False}}
    data = {}
    _put(data, "a.b.c", 1.5)
    assert data == {"a": {"b": {"c": 1.5}}}


def test_flags_in_si_and_booleans_turned_around():
    cfg, number = _config("--delay-ms", "0.15", "--sample-rate-hz", "2000", "--no-dac",
                          "--fused", "--no-flexible", "--encoder-counts-per-rev", "1000")
    assert cfg == LoopConfig(fused=True, flexible=False, hardware=HardwareConfig(
        sample_rate_hz=2000.0, delay_s=1.5e-4, dac=False, encoder_counts_per_rev=1000.0))
    assert cfg.hardware.delay_s == pytest.approx(1.5e-4, rel=1e-12)
    assert number == 7


def test_a_flag_beats_the_files_value_and_the_file_fills_the_rest(tmp_path):
    path = tmp_path / "loop.toml"
    LoopConfig(fused=True, error_bound_rad=0.2, hardware=HardwareConfig(
        sample_rate_hz=4000.0, delay_s=1e-4, dac=False)).write(path)
    cfg, number = _config("--config", str(path), "--error-bound-rad", "0.1", "--no-quantize")
    assert cfg == LoopConfig(fused=True, error_bound_rad=0.1, hardware=HardwareConfig(
        sample_rate_hz=4000.0, delay_s=1e-4, dac=False, quantize=False))
    assert number == 7
    # the global --config (before the command) is read the same way
    args = _parse(build_parser(), ["--config", str(path), "simulate", "--motion", "2"])
    assert loop_config(args) == (LoopConfig(fused=True, error_bound_rad=0.2, motion=2,
                                            hardware=HardwareConfig(sample_rate_hz=4000.0,
                                                                    delay_s=1e-4, dac=False)), 2)


def test_file_data_of_each_kind_of_file(tmp_path):
    args = _args()
    assert _file_data(args) == ({}, None)
    per_command = tmp_path / "cmd.toml"
    per_command.write_text("[simulate]\nmotion = 6\n")
    args.config = str(per_command)
    assert _file_data(args) == ({}, None)                # read by scara_drake.config instead
    loop = tmp_path / "loop.toml"
    loop.write_text('outer_loop = "pd"\n[hardware]\nsample_rate_hz = 4000.0\n')
    args.config = str(loop)
    assert _file_data(args) == ({"outer_loop": "pd", "hardware": {"sample_rate_hz": 4000.0}},
                                str(loop))
    args.config, args.global_config = None, str(loop)
    assert _file_data(args)[1] == str(loop)
    args.global_config = str(tmp_path / "missing.toml")
    with pytest.raises(CliError) as err:
        _file_data(args)
    assert str(err.value).startswith("--config: ") and "missing.toml" in str(err.value)
    bad = tmp_path / "bad.toml"
    bad.write_text("[hardware]\ndelay_s = 0.5\n")
    args.global_config = str(bad)
    with pytest.raises(CliError) as err:
        _file_data(args)
    assert str(err.value).startswith("--config: ") and str(bad) in str(err.value)
    assert "hardware.delay_s" in str(err.value)


# ------------------------------------------------------------------ motion
def _move(q0, q1, v=10.0, a=10.0) -> PointToPoint:
    return PointToPoint(np.asarray(q0) * DEG, np.asarray(q1) * DEG, v, a,
                        time_grid=SERVO_PERIOD)


def test_a_move_is_in_degrees_at_the_section_6_3_limits():
    cfg, number = _config("--move", "0,0,0", "90,-45,30")
    assert number is None
    assert cfg == LoopConfig(motion=_move([0, 0, 0], [90, -45, 30]))
    assert cfg.motion.q_end == pytest.approx([np.pi / 2, -np.pi / 4, np.pi / 6])
    assert cfg.motion.v_max == pytest.approx([10.0] * 3)
    assert cfg.motion.a_max == pytest.approx([10.0] * 3)
    assert cfg.motion.time_grid == SERVO_PERIOD
    cfg, _ = _config("--move", "0,0,0", "90,0,0", "--v-max", "2")
    assert cfg == LoopConfig(motion=_move([0, 0, 0], [90, 0, 0], v=2.0))
    cfg, _ = _config("--move", "0,0,0", "90,0,0", "--a-max", "3,4,5")
    assert cfg.motion.a_max == pytest.approx([3.0, 4.0, 5.0])
    assert cfg.motion.v_max == pytest.approx([10.0] * 3)


def test_limits_on_a_motion_number():
    cfg, number = _config("--motion", "3", "--a-max", "2")
    assert number == 3 and cfg == LoopConfig(motion=motion(3, v_max=10.0, a_max=2.0))
    cfg, number = _config("--motion", "3", "--v-max", "1.5")
    assert number == 3 and cfg == LoopConfig(motion=motion(3, v_max=1.5, a_max=10.0))
    assert cfg.motion.v_max == pytest.approx([1.5] * 3)
    cfg, number = _config("--motion", "5")
    assert (cfg, number) == (LoopConfig(motion=5), 5)


def test_limits_on_the_files_motion(tmp_path):
    path = tmp_path / "loop.toml"
    LoopConfig(motion=5).write(path)
    assert _config("--config", str(path)) == (LoopConfig(motion=5), 5)
    cfg, number = _config("--config", str(path), "--v-max", "3")
    assert number == 5 and cfg == LoopConfig(motion=motion(5, v_max=3.0, a_max=10.0))
    assert _config("--config", str(path), "--motion", "2") == (LoopConfig(motion=2), 2)
    table = tmp_path / "move.toml"
    LoopConfig(motion=_move([0, 0, 0], [20, 0, 0])).write(table)
    cfg, number = _config("--config", str(table))
    assert number is None and cfg == LoopConfig(motion=_move([0, 0, 0], [20, 0, 0]))
    msg = _refused("--config", str(table), "--a-max", "3")
    assert msg.startswith("--v-max/--a-max: ") and "motion table" in msg


def test_a_command_line_move_beats_a_configured_motion_and_the_reverse(tmp_path):
    path = tmp_path / "cmd.toml"
    path.write_text("[simulate]\nmotion = 6\n")
    cfg, number = _config("--config", str(path), "--move", "0,0,0", "10,0,0")
    assert number is None and cfg == LoopConfig(motion=_move([0, 0, 0], [10, 0, 0]))
    path.write_text("[simulate]\nmove = [[0, 0, 0], [10, 0, 0]]\n")
    assert _config("--config", str(path), "--motion", "3") == (LoopConfig(motion=3), 3)
    path.write_text("[simulate]\nmove = [[0, 0, 0], [10, 0, 0]]\nmotion = 3\n")
    assert _refused("--config", str(path)).startswith("--motion and --move: ")
    path.write_text("[simulate]\nmotion = 4\n")
    assert _config("--config", str(path)) == (LoopConfig(motion=4), 4)


def test_a_limit_too_small_blames_its_option():
    assert _refused("--motion", "3", "--v-max", "0.001").startswith("--v-max: ")
    assert _refused("--move", "0,0,0", "90,0,0", "--a-max", "1e-7").startswith("--a-max: ")
    assert _refused("--move", "400,0,0", "0,0,0").startswith("--move: ")


def test_the_excitation_is_the_optimised_trajectory_of_the_seconds_given(monkeypatch):
    import scara_drake.identification as ident

    calls = []
    fake = _move([0, 0, 0], [5, 0, 0])
    monkeypatch.setattr(ident, "excitation_trajectory", lambda s: calls.append(s) or fake)
    cfg, number = _config("--excitation", "20")
    assert calls == [20.0] and number is None and cfg == LoopConfig(motion=fake)
    for extra in (["--v-max", "2"], ["--a-max", "2"]):
        msg = _refused("--excitation", "20", *extra)
        assert msg.startswith("--v-max/--a-max: ") and "ExcitationLimits" in msg

    def refuse(seconds):
        raise ValueError(f"duration_s must be whole periods, got {seconds}")

    monkeypatch.setattr(ident, "excitation_trajectory", refuse)
    assert _refused("--excitation", "7").startswith("--excitation: ")


# ------------------------------------------------------------------ gains
def test_gain_frequencies_without_a_base_change_the_report_table():
    cfg, _ = _config("--outer-loop", "pd", "--wd-hz", "5,6,7")
    assert cfg == LoopConfig(outer_loop="pd", gains=REPORT_GAINS["pd"].replace(
        wd_hz=(5.0, 6.0, 7.0)))
    cfg, _ = _config("--observer-hz", "20,20,20")
    assert cfg.gains == REPORT_GAINS["observer_corrector"].replace(
        observer_hz=(20.0, 20.0, 20.0))
    cfg, _ = _config("--outer-loop", "pd", "--gains", "final", "--lowpass-hz", "90,90,90")
    assert cfg.gains == FINAL_GAINS.replace(lowpass_hz=(90.0, 90.0, 90.0))
    assert cfg.gains.kp_override == FINAL_GAINS.kp_override       # Table 6.1 kept
    cfg, _ = _config("--outer-loop", "decentralized", "--lowpass-hz", "50,50,50")
    assert cfg.gains == dataclasses.replace(DECENTRALIZED_GAINS, lowpass_hz=(50.0, 50.0, 50.0))
    assert _config("--outer-loop", "pd")[0].gains is None        # no gain flag: the default


def test_gain_flags_change_the_files_table_and_wd_replaces_table_6_1(tmp_path):
    path = tmp_path / "final.toml"
    LoopConfig(outer_loop="pd", gains=FINAL_GAINS).write(path)
    assert _config("--config", str(path))[0].gains == FINAL_GAINS
    cfg, _ = _config("--config", str(path), "--wd-hz", "5,5,5")
    assert cfg.gains == dataclasses.replace(FINAL_GAINS, wd_hz=(5.0, 5.0, 5.0),
                                            kp_override=None, kd_override=None)
    cfg, _ = _config("--config", str(path), "--gains", "final", "--lowpass-hz", "80,80,80")
    assert cfg.gains == dataclasses.replace(FINAL_GAINS, lowpass_hz=(80.0, 80.0, 80.0))
    assert cfg.gains.kp_override == FINAL_GAINS.kp_override        # only wd replaces them
    dec = tmp_path / "dec.toml"
    LoopConfig(outer_loop="decentralized", gains=DECENTRALIZED_GAINS).write(dec)
    cfg, _ = _config("--config", str(dec), "--lowpass-hz", "60,60,60")
    assert cfg.gains == dataclasses.replace(DECENTRALIZED_GAINS, lowpass_hz=(60.0, 60.0, 60.0))
    # the file's table cannot serve the structure the flag asks for: the file is blamed
    msg = _refused("--config", str(dec), "--outer-loop", "pd", "--wd-hz", "5,5,5")
    assert msg.startswith("--config: ") and "gains.kp" in msg
    msg = _refused("--config", str(dec), "--outer-loop", "pd")
    assert msg.startswith(f"--config {dec}: ") and "gains.kp" in msg


# ------------------------------------------------------------------ payload, model error
def test_a_payload_rides_at_r3_on_the_files_robot_unknown_to_the_decoupler(tmp_path):
    cfg, _ = _config("--payload", "0.5")
    assert cfg.plant_params == NOMINAL.with_payload(0.5, 0.25)    # R3 = 0.25 m (Table 2.1)
    assert cfg.plant_params.m3 == pytest.approx(NOMINAL.m3 + 0.5)
    assert cfg.model_params == NOMINAL
    assert _config("--payload", "0")[0] == LoopConfig()
    heavy = dataclasses.replace(NOMINAL, m3=2 * NOMINAL.m3)
    path = tmp_path / "heavy.toml"
    LoopConfig(plant_params=heavy).write(path)
    cfg, _ = _config("--config", str(path), "--payload", "1")
    assert cfg == LoopConfig(plant_params=heavy.with_payload(1.0, heavy.R3), model_params=heavy)
    both = tmp_path / "both.toml"
    LoopConfig(plant_params=heavy, model_params=NOMINAL.with_payload(0.2, 0.25)).write(both)
    cfg, _ = _config("--config", str(both), "--payload", "1")
    assert cfg.model_params == NOMINAL.with_payload(0.2, 0.25)     # the file's model kept
    assert cfg.plant_params == heavy.with_payload(1.0, heavy.R3)


def test_model_error_at_the_start_or_end_of_the_motion_run():
    cfg, _ = _config("--model-error", "0.1", "--motion", "3", "--model-error-at", "end")
    assert cfg == LoopConfig(motion=3, model_params=worst_case_model(
        motion(3).q_end, 0.1, params=NOMINAL))
    cfg, _ = _config("--model-error", "0.1", "--motion", "3")
    assert cfg.model_params == worst_case_model(motion(3).q_start, 0.1, params=NOMINAL)
    cfg, _ = _config("--model-error", "0.05", "--move", "90,0,0", "0,90,0")
    assert cfg.model_params == worst_case_model(np.array([np.pi / 2, 0, 0]), 0.05,
                                                params=NOMINAL)
    assert _config("--model-error", "0")[0] == LoopConfig()
    msg = _refused("--outer-loop", "decentralized", "--model-error", "0.1")
    assert msg.startswith("--model-error: ") and "decoupler" in msg


# ------------------------------------------------------------------ the culprit
def test_culprit_is_the_first_dotted_field_the_message_names():
    given = {"hardware.delay_s": "--delay-ms", "hardware.sample_rate_hz": "--sample-rate-hz"}
    assert _culprit("hardware.delay_s = 1: beyond hardware.sample_rate_hz", given) == \
        "--delay-ms"
    assert _culprit("hardware.sample_rate_hz = 9: with hardware.delay_s", given) == \
        "--sample-rate-hz"
    assert _culprit("motion = 3: bad", given) is None
    assert _culprit("", {}) is None
    # a name inside a longer dotted name or word is not that name
    given = {"gains": "--gains", "vertical.gains": "--vertical-gains"}
    assert _culprit("vertical.gains.gain = -1: must be positive", given) == "--vertical-gains"
    assert _culprit("vertical.gains: x; gains: y", {"gains": "--gains"}) == "--gains"
    assert _culprit("vertical.gains: x", {"gains": "--gains"}) is None
    assert _culprit("fused_loop: x", {"fused": "--fused"}) is None
    assert _culprit("(fused) x", {"fused": "--fused"}) == "--fused"


def test_a_refusal_names_the_flag_first_in_one_line():
    msg = _refused("--outer-loop", "decentralized", "--inner-loop", "passivity")
    assert msg.startswith("--inner-loop: inner.law = 'passivity'") and "\n" not in msg
    msg = _refused("--vertical", "controlled", "--vertical-position-m", "2")
    assert msg.startswith("--vertical-position-m: vertical.position_m")
    msg = _refused("--delay-ms", "1.5")
    assert msg.startswith("--delay-ms: hardware.delay_s")
    msg = _refused("--sample-rate-hz", "8000")       # the default delay beyond 1/8 ms
    assert msg.startswith("--sample-rate-hz: hardware.delay_s")


def test_a_files_delay_beyond_a_faster_rate_blames_the_rate(tmp_path):
    path = tmp_path / "dl.toml"
    path.write_text("[hardware]\ndelay_s = 0.0009\n")        # 0.9 ms: valid at 1 kHz
    msg = _refused("--config", str(path), "--sample-rate-hz", "2000")
    assert msg.startswith("--sample-rate-hz: hardware.delay_s")
    assert _config("--config", str(path), "--sample-rate-hz", "1000")[0].hardware.delay_s == \
        pytest.approx(9e-4)


# ------------------------------------------------------------------ --structure
def test_the_deprecated_alias_warns_once_per_parser(capsys):
    p = argparse.ArgumentParser(prog="tool")
    add_outer_loop_option(p, ("pd", "pd_lowpass"), "pd_lowpass")
    assert p.parse_args([]).outer_loop == "pd_lowpass"
    action = next(a for a in p._actions if "--outer-loop" in a.option_strings)
    assert action.help == "the outer loop (LoopConfig.outer_loop): pd, pd_lowpass"
    assert p.parse_args(["--structure", "pd"]).outer_loop == "pd"
    assert p.parse_args(["--structure", "pd"]).outer_loop == "pd"
    assert capsys.readouterr().err == "tool: warning: --structure is deprecated; use " \
                                      "--outer-loop\n"
    with pytest.raises(SystemExit):
        p.parse_args(["--structure", "observer_corrector"])
    capsys.readouterr()


def test_a_namespace_parsed_without_main_gives_the_same_config():
    # loop_config of a parser's own namespace (no record of what the command line gave)
    sub = _simulate()
    assert loop_config(sub.parse_args(["--motion", "3"])) == (LoopConfig(motion=3), 3)
    sub.set_defaults(motion=6)
    with pytest.raises(CliError) as err:            # a default motion and a move: both
        loop_config(sub.parse_args(["--move", "0,0,0", "10,0,0"]))
    assert str(err.value).startswith("--motion and --move: ")


def test_an_unreadable_file_is_a_config_error(tmp_path):
    args = _args()
    broken = tmp_path / "broken.toml"
    broken.write_text("[hardware\nsample_rate_hz = 4000\n")
    args.config = str(broken)
    with pytest.raises(CliError) as err:
        _file_data(args)
    assert str(err.value).startswith("--config: ") and "broken.toml" in str(err.value)


def test_the_delay_rule_blames_the_rate_only_when_no_flag_is_named():
    # --delay-ms named first by the message: the rate given too is not blamed
    msg = _refused("--sample-rate-hz", "1000", "--delay-ms", "1.5")
    assert msg.startswith("--delay-ms: hardware.delay_s")
    msg = _refused("--sample-rate-hz", "2000", "--delay-ms", "0.6")
    assert msg.startswith("--delay-ms: hardware.delay_s")


def test_a_refusal_nothing_given_names_is_blamed_on_the_options(monkeypatch, tmp_path):
    import scara_drake.identification as ident

    monkeypatch.setattr(ident, "excitation_trajectory", lambda s: "not a trajectory")
    msg = _refused("--excitation", "10")
    assert msg.startswith("options: motion") and "\n" not in msg
    path = tmp_path / "loop.toml"
    LoopConfig(fused=True).write(path)
    msg = _refused("--config", str(path), "--excitation", "10")
    assert msg.startswith(f"--config {path}: motion")


def test_the_default_motion_given_on_the_command_line_beats_the_files(tmp_path):
    path = tmp_path / "loop.toml"
    LoopConfig(motion=5).write(path)
    assert _config("--config", str(path), "--motion", "7") == (LoopConfig(motion=7), 7)


def test_a_lowpass_change_keeps_the_files_counts_pd(tmp_path):
    # only --wd-hz (pole placement) replaces the kp / kd overrides of a file's table
    counts = dataclasses.replace(REPORT_GAINS["pd_lowpass"], kp_override=(800.0, 600.0, 400.0),
                                 kd_override=(60.0, 50.0, 40.0))
    path = tmp_path / "loop.toml"
    LoopConfig(outer_loop="pd_lowpass", gains=counts).write(path)
    cfg, _ = _config("--config", str(path), "--lowpass-hz", "50,50,50")
    assert cfg.gains == dataclasses.replace(counts, lowpass_hz=(50.0, 50.0, 50.0))
    assert cfg.gains.kp_override == (800.0, 600.0, 400.0)
    assert cfg.gains.kd_override == (60.0, 50.0, 40.0)
