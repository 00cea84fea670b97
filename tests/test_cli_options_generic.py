"""What a user sees of the options built by cli/options.py's ``_generic``, ``_add_special``
and ``add_outer_loop_option`` (issue 26, docs/mutation.md): the value each flag parses to
and the field it fills, the ranges at their edges, the defaults shown in ``--help`` as
numbers equal to the library's own defaults, and the flags that exclude each other.

The library's defaults are read from the library (LoopConfig's dataclass defaults,
``trajectory.motion``'s signature, ``constants.COMPUTATION_DELAY_S``), not restated.
"""

from __future__ import annotations

import argparse
import inspect
import re

import numpy as np
import pytest

from scara_drake import LoopConfig
from scara_drake.cli import _parse, build_parser
from scara_drake.cli.options import CHOICES, FLAGS, NOT_FLAGS, SPECIAL, loop_config
from scara_drake.cli.shared import DECOUPLED
from scara_drake.constants import COMPUTATION_DELAY_S
from scara_drake.identification import excitation_trajectory
from scara_drake.loop_config import OUTER_LOOPS, config_fields
from scara_drake.trajectory import SERVO_PERIOD, PointToPoint, motion

DEG = np.pi / 180.0
DEFAULT = re.compile(r"\(default:? ([^ )]+)")


def _simulate() -> argparse.ArgumentParser:
    return build_parser()._scara_subparsers["simulate"]


def _action(parser: argparse.ArgumentParser, flag: str) -> argparse.Action:
    return next(a for a in parser._actions if flag in a.option_strings)


def _config(*argv: str) -> LoopConfig:
    return loop_config(_parse(build_parser(), ["simulate", *argv]))[0]


def _field(config: LoopConfig, dotted: str):
    value = config
    for part in dotted.split("."):
        value = getattr(value, part)
    return value


def _shown_default(help_text: str) -> str:
    found = DEFAULT.findall(help_text)
    assert len(found) == 1, help_text
    return found[0]


def _generic_fields():
    return [f for f in config_fields() if f.name not in SPECIAL and f.name not in NOT_FLAGS]


# ------------------------------------------------------------------ _generic
def test_every_number_shown_as_a_default_is_the_loop_configs_own():
    sub = _simulate()
    library = LoopConfig()
    checked = 0
    for f in _generic_fields():
        a = _action(sub, FLAGS[f.name])
        value = _field(library, f.name)
        if isinstance(a, argparse._StoreTrueAction) or a.metavar == "JSON" or value is None:
            assert "(default: " not in a.help, f.name
            continue
        shown = _shown_default(a.help)
        if f.name in CHOICES:
            assert shown == value and value in a.choices, f.name
        elif isinstance(value, tuple):
            np.testing.assert_allclose([float(x) for x in shown.split(",")], value,
                                       rtol=1e-5, err_msg=f.name)
        else:
            assert float(shown) == pytest.approx(value, rel=1e-5), f.name
        checked += 1
    assert checked >= 8


def test_each_generic_flag_fills_its_own_dest_with_a_none_default():
    sub = _simulate()
    defaults = vars(sub.parse_args([]))
    for f in _generic_fields():
        flag = FLAGS[f.name]
        dest = flag[2:].replace("-", "_")
        a = _action(sub, flag)
        assert a.dest == dest, f.name
        if isinstance(a, argparse._StoreTrueAction):
            assert defaults[dest] is False and sub.parse_args([flag]).__dict__[dest] is True
        else:
            assert defaults[dest] is None, f.name     # not given: the file's, else the default


def test_a_float_field_is_positive_at_its_edge_and_a_triple_has_three_numbers():
    sub = _simulate()
    for flag in ("--error-bound-rad", "--sample-rate-hz", "--vertical-position-m",
                 "--encoder-counts-per-rev"):
        dest = flag[2:].replace("-", "_")
        assert getattr(sub.parse_args([flag, "1e-9"]), dest) == 1e-9, flag
        for bad in ("0", "-1e-9", "nan", "inf"):
            with pytest.raises(SystemExit):
                sub.parse_args([flag, bad])
    args = sub.parse_args(["--ktau2dac-controller", "1.5,2,-3"])
    assert args.ktau2dac_controller == (1.5, 2.0, -3.0)
    for bad in ("1,2", "1,2,3,4", "a,b,c"):
        with pytest.raises(SystemExit):
            sub.parse_args(["--ktau2dac-controller", bad])


def test_a_choice_flag_takes_exactly_the_values_its_field_accepts():
    sub = _simulate()
    for name, values in CHOICES.items():
        if name in SPECIAL or name == "outer_loop":
            continue
        flag = FLAGS[name]
        dest = flag[2:].replace("-", "_")
        for v in values:
            assert getattr(sub.parse_args([flag, v]), dest) == v, flag
        with pytest.raises(SystemExit):
            sub.parse_args([flag, values[0].upper() + "x"])


def test_a_help_line_without_a_default_is_the_fields_doc_alone():
    sub = _simulate()
    defaults = {f.name: f.default for f in config_fields()}
    for f in _generic_fields():
        a = _action(sub, FLAGS[f.name])
        if isinstance(a, argparse._StoreTrueAction):
            assert a.help == ("turn off: " if defaults[f.name] else "") + f.doc, f.name
        elif a.metavar == "JSON" or _field(LoopConfig(), f.name) is None:
            assert a.help == f.doc, f.name


def test_a_table_flag_is_a_json_object_that_reaches_its_field():
    sub = _simulate()
    assert sub.parse_args(["--inner-options", '{"a": 2.5}']).inner_options == {"a": 2.5}
    with pytest.raises(SystemExit):
        sub.parse_args(["--inner-options", "[2.5]"])


# ------------------------------------------------------------------ _add_special
def test_the_special_defaults_shown_are_the_librarys():
    sub = _simulate()
    limits = inspect.signature(motion).parameters
    shown_motion = re.search(r"default (\d+)", _action(sub, "--motion").help).group(1)
    assert int(shown_motion) == LoopConfig().motion == 7
    for flag, key in (("--v-max", "v_max"), ("--a-max", "a_max")):
        shown = re.search(r"default (\d+(?:\.\d+)?)", _action(sub, flag).help).group(1)
        assert float(shown) == limits[key].default == 10.0, flag
    # the model error and payload shown as defaults give the default loop
    for flag in ("--model-error", "--payload"):
        shown = re.search(r"default (\d+(?:\.\d+)?)", _action(sub, flag).help).group(1)
        assert float(shown) == 0.0 and _config(flag, shown) == LoopConfig(), flag
    shown = re.search(r"default ([\d.]+) ms", _action(sub, "--delay-ms").help).group(1)
    assert float(shown) * 1e-3 == pytest.approx(LoopConfig().hardware.delay_s, rel=1e-3)
    assert LoopConfig().hardware.delay_s == COMPUTATION_DELAY_S
    # the excitation's whole periods: 1 / base_hz of excitation_trajectory
    period = re.search(r"number of (\d+) s periods", _action(sub, "--excitation").help)
    base_hz = inspect.signature(excitation_trajectory).parameters["base_hz"].default
    assert float(period.group(1)) == pytest.approx(1.0 / base_hz, rel=1e-12)


def test_the_special_help_lines_give_their_units():
    sub = _simulate()
    for flag, unit in (("--move", "in degrees"), ("--excitation", "for S seconds"),
                       ("--v-max", "[rad/s]"), ("--a-max", "[rad/s^2]"), ("--payload", "[kg]"),
                       ("--delay-ms", "[ms]")):
        assert unit in _action(sub, flag).help, flag


def test_a_motion_number_outside_1_to_8_is_named_with_its_range(capsys):
    with pytest.raises(SystemExit):
        _simulate().parse_args(["--motion", "9"])
    err = capsys.readouterr().err
    assert err.endswith("error: argument --motion: must be an integer 1-8, got '9'\n"), err


def test_a_move_is_two_triples_in_degrees_on_the_servo_grid():
    args = _simulate().parse_args(["--move", "0,10,-20", "30,40,50"])
    assert args.move == [(0.0, 10.0, -20.0), (30.0, 40.0, 50.0)]
    got = _config("--move", "0,10,-20", "30,40,50").motion
    want = PointToPoint(np.array([0.0, 10.0, -20.0]) * DEG, np.array([30.0, 40.0, 50.0]) * DEG,
                        10.0, 10.0, time_grid=SERVO_PERIOD)
    assert isinstance(got, PointToPoint)
    np.testing.assert_allclose(got.q_start, want.q_start, rtol=1e-12)
    np.testing.assert_allclose(got.q_end, want.q_end, rtol=1e-12)
    assert got.duration == pytest.approx(want.duration, rel=1e-12)
    for bad in (["--move", "0,0,0"], ["--move", "0,0,0", "1,1,1", "2,2,2"]):
        with pytest.raises(SystemExit):
            _simulate().parse_args(bad)


def test_motion_move_and_excitation_exclude_each_other():
    sub = _simulate()
    for argv in (["--move", "0,0,0", "1,1,1", "--excitation", "10"],
                 ["--excitation", "10", "--move", "0,0,0", "1,1,1"],
                 ["--excitation", "10", "--motion", "2"]):
        with pytest.raises(SystemExit):
            sub.parse_args(argv)
    # the limits and the rest are not in the group
    args = sub.parse_args(["--motion", "2", "--v-max", "3", "--a-max", "4", "--payload", "1"])
    assert (args.motion, args.v_max, args.a_max, args.payload) == (2, 3.0, 4.0, 1.0)


def test_the_special_options_at_the_edges_of_their_ranges():
    sub = _simulate()
    assert sub.parse_args(["--excitation", "1e-9"]).excitation == 1e-9
    assert sub.parse_args(["--v-max", "1e-9"]).v_max == 1e-9
    assert sub.parse_args(["--a-max", "1,2,3"]).a_max == (1.0, 2.0, 3.0)
    assert sub.parse_args(["--model-error", "0"]).model_error == 0.0
    assert sub.parse_args(["--model-error", "0.999"]).model_error == 0.999
    assert sub.parse_args(["--payload", "0"]).payload == 0.0
    assert sub.parse_args(["--delay-ms", "0"]).delay_ms == 0.0
    assert _config("--delay-ms", "0").hardware.delay_s == 0.0
    assert _config("--delay-ms", "0.5").hardware.delay_s == pytest.approx(5e-4, rel=1e-12)
    for bad in (["--excitation", "-1"], ["--v-max", "1,2"], ["--a-max", "0"],
                ["--model-error", "1"], ["--model-error", "-0.01"], ["--payload", "-1e-9"],
                ["--delay-ms", "-1e-9"], ["--motion", "2.5"], ["--motion", "x"]):
        with pytest.raises(SystemExit):
            sub.parse_args(bad)
    assert sub.parse_args(["--model-error-at", "start"]).model_error_at == "start"
    assert _action(sub, "--model-error-at").choices == ("start", "end")


def test_without_gains_the_outer_loops_report_gains_are_used():
    args = _simulate().parse_args([])
    assert "gains" in vars(args) and args.gains is None
    assert _config().gains == LoopConfig().gains


# ------------------------------------------------------------------ add_outer_loop_option
@pytest.mark.parametrize(("command", "choices", "default"), [
    ("loops", OUTER_LOOPS, "observer_corrector"), ("tune", DECOUPLED, "pd"),
    ("requirements", OUTER_LOOPS, "observer_corrector"),
    ("export", OUTER_LOOPS, "observer_corrector")])
def test_outer_loop_choices_default_and_alias(command, choices, default, capsys):
    parser = build_parser()
    sub = parser._scara_subparsers[command]
    assert parser.parse_args([command]).outer_loop == default     # --structure not given
    new = _action(sub, "--outer-loop")
    assert tuple(new.choices) == tuple(choices) and new.default == default
    assert new.help.endswith(": " + ", ".join(choices))
    old = _action(sub, "--structure")
    assert old.dest == "outer_loop" and tuple(old.choices) == tuple(choices)
    for c in choices:
        assert parser.parse_args([command, "--structure", c]).outer_loop == c
        assert parser.parse_args([command, "--outer-loop", c]).outer_loop == c
    for bad in ([command, "--structure", "PD"], [command, "--outer-loop", "PD"]):
        with pytest.raises(SystemExit):
            parser.parse_args(bad)
    capsys.readouterr()
