"""Survivor tests of scara_drake/cli/any_arm.py's mutation run (issue 26, docs/mutation.md):
the ``--arm FILE`` commands' joint values and their checks after parsing.

Kept apart from the CLI's other test files (created empty before the first mutmut run of
the module) so that adding tests here re-tests only the survivors. The command lines are
parsed by the CLI's own parser (:func:`scara_drake.cli.app._parse`, which runs
:func:`~scara_drake.cli.any_arm.check_joint_values`); the yardsticks are the files' own
limits (``sdf/scara.sdf``: the 0.88 m stroke and the +/-320 deg stoppers of section 2.1,
written in radians) and the degree-to-radian conversion by hand.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import pytest

from scara_drake import cli
from scara_drake.analysis.decoupling import worst_case_decoupling
from scara_drake.arm import load_arm
from scara_drake.cli import any_arm, shared
from scara_drake.cli.any_arm import (
    arm_loop_config,
    arm_outer_loop,
    arm_q,
    check_joint_values,
    default_q,
    joint_limits_deg,
    wd_gains,
)
from scara_drake.cli.app import _parse, build_parser
from scara_drake.cli.parsing import _Parser
from scara_drake.cli.shared import CliError
from scara_drake.loop_config import LoopConfig
from scara_drake.systems.arm_blocks import ArmHardware
from scara_drake.systems.arm_outer_loops import FILTER_RATIOS, default_gains, gains_at

ROOT = Path(__file__).resolve().parent.parent
SCARA = str(ROOT / "sdf" / "scara.sdf")
TWO_LINK = str(ROOT / "sdf" / "two_link.sdf")
FOUR_LINK = str(ROOT / "tests" / "data" / "four_link.urdf")
STOPPER_DEG = math.degrees(5.585053606381854)     # scara.sdf's limit, 320 deg


def _args(*argv: str) -> argparse.Namespace:
    return _parse(build_parser(), list(argv))


def _refused(capsys, *argv: str) -> str:
    """The one error line of a command line refused at parse time (exit code 2)."""
    with pytest.raises(SystemExit) as exc:
        _args(*argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    return err


def _arm_file(tmp_path: Path, limits: dict[str, tuple[float, float]]) -> str:
    """tests/data/four_link.urdf with other joint limits [rad; m]."""
    text = (ROOT / "tests" / "data" / "four_link.urdf").read_text()
    old = {"lift": ("0", "0.5"), "swing": ("-3", "3"), "pitch": ("-2", "2"),
           "roll": ("-3", "3")}
    for name, (lo, hi) in limits.items():
        a, b = old[name]
        head, sep, tail = text.partition(f'<joint name="{name}"')
        tail = tail.replace(f'lower="{a}" upper="{b}"', f'lower="{lo!r}" upper="{hi!r}"', 1)
        text = head + sep + tail
    path = tmp_path / "limits.urdf"
    path.write_text(text, encoding="utf-8")
    return str(path)


# ---------------------------------------------------------------- values in SI, limits
def test_parsed_joint_values_are_si_metres_kept_degrees_to_radians(capsys):
    args = _args("frf", "--arm", SCARA, "--q", "0.3,30,-45,90")
    assert args._arm.joint_names == ("vertical", "shoulder", "elbow", "wrist")
    assert tuple(args.q) == (0.3, 30.0, -45.0, 90.0) and args.q.text == "0.3,30,-45,90"
    np.testing.assert_array_equal(arm_q(args._arm, args.q),
                                  [0.3, math.pi / 6, -math.pi / 4, math.pi / 2])
    four = load_arm(FOUR_LINK)                      # lift (m), swing, pitch, roll (deg)
    np.testing.assert_array_equal(arm_q(four, [0.25, 90.0, -45.0, 180.0]),
                                  [0.25, math.pi / 2, -math.pi / 4, math.pi])
    assert arm_q(four, [0.25, 90.0, -45.0, 180.0]).dtype == np.float64
    # and what the command computes at: the same q in SI
    out = cli.main(["frf", "--arm", SCARA, "--q", "0.3,30,-45,90", "--n", "2", "--json"])
    assert out == 0

    q = json.loads(capsys.readouterr().out)["settings"]["q_rad"]
    np.testing.assert_array_equal(q, [0.3, math.pi / 6, -math.pi / 4, math.pi / 2])


def test_the_files_limits_in_command_line_units():
    lo, hi = joint_limits_deg(load_arm(SCARA))
    np.testing.assert_allclose(lo, [0.0, -320.0, -320.0, -320.0], rtol=1e-14, atol=0)
    np.testing.assert_allclose(hi, [0.88, 320.0, 320.0, 320.0], rtol=1e-14, atol=0)
    lo, hi = joint_limits_deg(load_arm(FOUR_LINK))
    np.testing.assert_allclose(lo, [0.0] + [-math.degrees(v) for v in (3, 2, 3)], rtol=1e-14)
    np.testing.assert_allclose(hi, [0.5] + [math.degrees(v) for v in (3, 2, 3)], rtol=1e-14)


@pytest.mark.parametrize("joint", range(4))
def test_each_limit_is_allowed_to_1e_9_and_refused_just_beyond(capsys, joint):
    """The file's limits in deg (m) with 1e-9 for the rad -> deg rounding: the limit itself
    and the limit + 1e-9 are inside, the next float beyond that is outside."""
    arm = load_arm(SCARA)
    lo, hi = joint_limits_deg(arm)
    name = arm.joint_names[joint]
    for edge, step in ((lo[joint], -1e-9), (hi[joint], 1e-9)):
        for v in (edge, edge + step):
            q = ["0"] * 4
            q[joint] = repr(float(v))
            args = _args("sweep", "--arm", SCARA, "--q", ",".join(q))
            assert args.q[joint] == v
        beyond = np.nextafter(edge + step, math.copysign(math.inf, step))
        q = ["0"] * 4
        q[joint] = repr(float(beyond))
        err = _refused(capsys, "sweep", "--arm", SCARA, "--q", ",".join(q))
        assert err.startswith(f"scara-drake sweep: error: --q: {name} {beyond:g} is beyond "
                              "the file's joint limits"), err


def test_a_refusal_names_the_joint_its_value_and_the_limits_in_file_units(capsys):
    err = _refused(capsys, "sweep", "--arm", SCARA, "--q", "0,320.001,0,0")
    assert err == ("scara-drake sweep: error: --q: shoulder 320.001 is beyond the file's joint "
                   "limits [-320, 320] (deg; m for a prismatic joint), got '0,320.001,0,0'\n")
    err = _refused(capsys, "sweep", "--arm", SCARA, "--q", "-0.5,0,0,0")
    assert err == ("scara-drake sweep: error: --q: vertical -0.5 is beyond the file's joint "
                   "limits [0, 0.88] (deg; m for a prismatic joint), got '-0.5,0,0,0'\n")
    err = _refused(capsys, "sweep", "--arm", SCARA, "--q", "1.4,0,0,0")
    assert "vertical 1.4 is beyond" in err and "[0, 0.88]" in err
    err = _refused(capsys, "sweep", "--arm", SCARA, "--q", "0,0,0,-321")
    assert "--q: wrist -321 is beyond" in err
    # every value of a list is checked: the second --move end, the second --q
    err = _refused(capsys, "simulate", "--arm", TWO_LINK, "--move", "0,0", "0,200")
    assert err.startswith("scara-drake simulate: error: --move: elbow 200 is beyond the "
                          "file's joint limits [-180, 180]"), err
    err = _refused(capsys, "requirements", "--arm", TWO_LINK, "--q", "0,0", "--q", "-190,0")
    assert "--q: shoulder -190 is beyond" in err and "got '-190,0'" in err


def test_the_count_is_the_files_joints(capsys):
    err = _refused(capsys, "frf", "--arm", SCARA, "--q", "1,2,3")
    assert err == ("scara-drake frf: error: --q: expected 4 comma-separated values [deg] for "
                   "scara.sdf (4 joints: vertical, shoulder, elbow, wrist), got '1,2,3'\n")
    err = _refused(capsys, "frf", "--arm", SCARA, "--q", "0,0,0,0,0")
    assert "expected 4 comma-separated values" in err and "got '0,0,0,0,0'" in err
    err = _refused(capsys, "simulate", "--arm", TWO_LINK, "--move", "0,0", "1,2,3")
    assert err.startswith("scara-drake simulate: error: --move: expected 2 comma-separated "
                          "values [deg] for two_link.sdf (2 joints: shoulder, elbow)"), err
    assert tuple(_args("frf", "--arm", SCARA, "--q", "0,0,0,0").q) == (0.0,) * 4


# ---------------------------------------------------------------- gains with --arm
def test_an_arms_gain_option_takes_one_or_n_positive_values(capsys):
    for text, values in (("0.5", (0.5,)), ("0.5,0.25", (0.5, 0.25)), ("1e-3", (1e-3,))):
        args = _args("loops", "--arm", TWO_LINK, "--wd-hz", text)
        assert isinstance(args.wd_hz, shared.Angles) and tuple(args.wd_hz) == values
    assert tuple(_args("loops", "--arm", FOUR_LINK, "--wd-hz", "5").wd_hz) == (5.0,)
    assert tuple(_args("loops", "--arm", FOUR_LINK, "--wd-hz", "1,2,3,4").wd_hz) == (1, 2, 3, 4)
    err = _refused(capsys, "loops", "--arm", TWO_LINK, "--wd-hz", "0")
    assert err == ("scara-drake loops: error: --wd-hz: expected one or 2 comma-separated "
                   "positive values [Hz] for two_link.sdf (2 joints: shoulder, elbow), got "
                   "'0'\n")
    err = _refused(capsys, "loops", "--arm", TWO_LINK, "--wd-hz", "10,0")
    assert "--wd-hz: expected one or 2" in err and "got '10,0'" in err
    for bad in ("1,2", "1,2,3"):
        err = _refused(capsys, "loops", "--arm", FOUR_LINK, "--wd-hz", bad)
        assert "--wd-hz: expected one or 4 comma-separated positive values" in err
    # a joint value with --arm is not a gain: zeros and negatives are angles
    assert tuple(_args("sweep", "--arm", TWO_LINK, "--q", "0,-30").q) == (0.0, -30.0)


# ---------------------------------------------------------------- the SCARA's values
def test_the_scaras_values_keep_every_entry_of_a_list():
    """Without --arm the SCARA's checks run on each value; a list (--move's two ends, a
    repeated --q) keeps both of them as given."""
    args = _args("simulate", "--move", "0,0,0", "10,20,30")
    assert [tuple(m) for m in args.move] == [(0.0, 0.0, 0.0), (10.0, 20.0, 30.0)]
    assert all(isinstance(m, shared.Angles) for m in args.move)
    args = _args("requirements", "--q", "0,0,0", "--q", "10,20,30")
    assert [tuple(q) for q in args.q] == [(0.0, 0.0, 0.0), (10.0, 20.0, 30.0)]
    assert args._arm is None


def test_a_configured_value_is_blamed_on_the_file(capsys, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[frf]\nq = "1,2"\n', encoding="utf-8")
    msg = ("expected 3 comma-separated values a,b,c (shoulder, elbow, wrist), got '1,2'\n")
    err = _refused(capsys, "frf", "--config", str(cfg))
    assert err == f"scara-drake frf: error: --config: {cfg}: [frf] q: {msg}"
    err = _refused(capsys, "--config", str(cfg), "frf")              # the global --config
    assert err == f"scara-drake frf: error: --config: {cfg}: [frf] q: {msg}"
    # the command line's value replaces the file's, and is blamed on the option
    err = _refused(capsys, "frf", "--config", str(cfg), "--q", "1,2")
    assert err == f"scara-drake frf: error: argument --q: {msg}"
    assert tuple(_args("frf", "--config", str(cfg), "--q", "1,2,3").q) == (1.0, 2.0, 3.0)
    cfg.write_text('[frf]\nq = [0, 0, 400]\n', encoding="utf-8")
    err = _refused(capsys, "frf", "--config", str(cfg))
    assert err.startswith(f"scara-drake frf: error: --config: {cfg}: [frf] q: wrist 400 deg "
                          "is beyond the +/-320 deg joint range"), err


def test_an_option_with_an_alias_is_named_in_full(capsys):
    p = _Parser(prog="t")
    p.add_argument("--arm", default=None)
    p.add_argument("--q", "--pose", type=shared._pose_values, default=None)
    with pytest.raises(SystemExit):
        check_joint_values(p, p.parse_args(["--pose", "1,2"]))
    assert capsys.readouterr().err == ("t: error: argument --q/--pose: expected 3 "
                                       "comma-separated values a,b,c (shoulder, elbow, "
                                       "wrist), got '1,2'\n")
    a = p.parse_args(["--pose", "1,2"])
    # the file gave it and the command line did not (no _argv_dests: nothing was given)
    a._config_dests, a.config, a.command = {"q"}, "c.toml", "sweep"
    with pytest.raises(SystemExit):
        check_joint_values(p, a)
    assert capsys.readouterr().err == ("t: error: --config: c.toml: [sweep] pose: expected 3 "
                                       "comma-separated values a,b,c (shoulder, elbow, "
                                       "wrist), got '1,2'\n")
    # a parser without its own --config: the global one's file
    a = p.parse_args(["--pose", "1,2"])
    a._config_dests, a.global_config, a.command = {"q"}, "g.toml", "sweep"
    with pytest.raises(SystemExit):
        check_joint_values(p, a)
    assert capsys.readouterr().err.startswith("t: error: --config: g.toml: [sweep] pose: ")
    with pytest.raises(SystemExit):
        check_joint_values(p, p.parse_args(["--pose", "1,2,3", "--arm", TWO_LINK]))
    assert capsys.readouterr().err.startswith("t: error: --q/--pose: expected 2 ")


def test_a_bad_arm_file_is_one_line_naming_arm(capsys, tmp_path):
    err = _refused(capsys, "sweep", "--arm", str(tmp_path / "none.urdf"))
    assert err.startswith("scara-drake sweep: error: --arm: ") and "none.urdf" in err


# ---------------------------------------------------------------- the default q
def test_the_default_q_is_zero_or_the_middle_of_a_range_that_excludes_it(tmp_path, capsys):
    assert default_q(load_arm(SCARA)) == (0.0, 0.0, 0.0, 0.0)      # the stroke [0, 0.88] m
    assert default_q(load_arm(FOUR_LINK)) == (0.0, 0.0, 0.0, 0.0)  # lift [0, 0.5] m
    path = _arm_file(tmp_path, {"lift": (0.1, 0.3), "swing": (0.5, 1.5), "pitch": (-0.4, 0.0)})
    q = default_q(load_arm(path))
    np.testing.assert_allclose(q, [0.2, math.degrees(1.0), 0.0, 0.0], rtol=1e-14, atol=0)
    assert cli.main(["frf", "--arm", path, "--n", "2", "--json"]) == 0

    np.testing.assert_allclose(json.loads(capsys.readouterr().out)["settings"]["q_rad"],
                               [0.2, 1.0, 0.0, 0.0], rtol=1e-14, atol=0)


# ---------------------------------------------------------------- outer loop and gains
def test_an_arms_outer_loop_is_pd_unless_given_by_any_means(tmp_path):
    """loops' SCARA default (observer_corrector) is not an arm's: pd unless --outer-loop is
    written (even at that default), abbreviated, or set by the --config file."""
    assert arm_outer_loop(_args("loops", "--arm", TWO_LINK)) == "pd"
    assert arm_outer_loop(_args("loops", "--arm", TWO_LINK, "--outer-loop",
                                "observer_corrector")) == "observer_corrector"
    assert arm_outer_loop(_args("loops", "--arm", TWO_LINK, "--outer", "pd_lowpass")) \
        == "pd_lowpass"
    cfg = tmp_path / "o.toml"
    cfg.write_text('[loops]\nouter_loop = "pd_lowpass"\n', encoding="utf-8")
    assert arm_outer_loop(_args("loops", "--arm", TWO_LINK, "--config", str(cfg))) \
        == "pd_lowpass"
    # a namespace that records no given option: the value is a default, pd
    assert arm_outer_loop(argparse.Namespace(outer_loop="pd_lowpass")) == "pd"
    with pytest.raises(CliError, match=r"^--outer-loop: .*'decentralized'"):
        arm_outer_loop(argparse.Namespace(outer_loop="decentralized",
                                          _cli_dests={"outer_loop"}))


def test_options_an_arm_does_not_take_are_refused_from_the_file_too(capsys, tmp_path):
    cfg = tmp_path / "p.toml"
    cfg.write_text("[simulate]\npayload = 1\n", encoding="utf-8")
    rc = cli.main(["simulate", "--arm", TWO_LINK, "--config", str(cfg)])
    err = capsys.readouterr().err
    assert rc == 2 and err == ("scara-drake simulate: error: --payload: not available with "
                               "--arm (an arm's loop is its outer loop + computed torque on "
                               "ArmHardware; see scara_drake.arm_loop)\n")
    for opt in ("--v-max", "--a-max"):
        rc = cli.main(["simulate", "--arm", TWO_LINK, opt, "1,2.5,3"])
        err = capsys.readouterr().err
        assert rc == 2 and err == (f"scara-drake simulate: error: {opt}: give one value for "
                                   "every joint of an arm, got 1,2.5,3\n")


def _gain_args(**given) -> argparse.Namespace:
    base = {"wd_hz": None, "lowpass_hz": None, "observer_hz": None, "corrector_hz": None}
    return argparse.Namespace(**{**base, **given})


def test_wd_gains_are_the_rule_at_each_joints_wd_and_the_filters_given():
    arm = load_arm(TWO_LINK)
    assert wd_gains(_gain_args(), arm, "pd") is None
    for outer in ("pd", "pd_lowpass", "observer_corrector"):
        for wd in ((30.0,), (30.0, 20.0)):
            g = wd_gains(_gain_args(wd_hz=wd), arm, outer)
            w = wd * 2 if len(wd) == 1 else wd
            ref = [gains_at(outer, x, 1) for x in w]
            assert g.wd_hz == w and g.zeta == tuple(r.zeta[0] for r in ref)
            for f in ("lowpass_hz", "lowpass_damping", "observer_hz", "observer_damping",
                      "corrector_hz", "corrector_damping"):
                want = None if getattr(ref[0], f) is None else tuple(getattr(r, f)[0]
                                                                      for r in ref)
                assert getattr(g, f) == want, (outer, f)
    # a filter given replaces the rule's, per joint; its damping and the others are kept
    g = wd_gains(_gain_args(wd_hz=(30.0, 20.0), observer_hz=(80.0, 90.0)), arm,
                 "observer_corrector")
    assert g.observer_hz == (80.0, 90.0)
    assert g.corrector_hz == pytest.approx((30.0 * FILTER_RATIOS["corrector_hz"],
                                            20.0 * FILTER_RATIOS["corrector_hz"]), rel=1e-12)
    g = wd_gains(_gain_args(wd_hz=(30.0,), corrector_hz=(200.0,)), arm, "observer_corrector")
    assert g.corrector_hz == (200.0, 200.0) and g.observer_hz == pytest.approx(
        (30.0 * FILTER_RATIOS["observer_hz"],) * 2, rel=1e-12)
    # without --wd-hz: the outer loop's default gains on the loop's own hardware
    hw = ArmHardware(servo_rate_hz=500.0)
    g = wd_gains(_gain_args(lowpass_hz=(150.0,)), arm, "pd_lowpass", hw)
    ref = default_gains("pd_lowpass", 2, hw)
    assert g.lowpass_hz == (150.0, 150.0) and g.wd_hz == ref.wd_hz
    assert g.lowpass_damping == ref.lowpass_damping
    assert ref.wd_hz != default_gains("pd_lowpass", 2).wd_hz       # 500 Hz: a lower wd


@pytest.mark.parametrize("key, outer, needs", [
    ("lowpass_hz", "pd", "pd_lowpass"), ("observer_hz", "pd_lowpass", "observer_corrector"),
    ("corrector_hz", "pd", "observer_corrector")])
def test_a_filter_of_another_outer_loop_is_refused_by_its_option(key, outer, needs):
    arm = load_arm(TWO_LINK)
    opt = "--" + key.replace("_", "-")
    with pytest.raises(CliError) as exc:
        wd_gains(_gain_args(**{key: (100.0,)}), arm, outer)
    assert str(exc.value) == f"{opt}: only the {needs} outer loop has it, not {outer}"


def test_a_bad_frequency_is_blamed_on_its_option():
    arm = load_arm(TWO_LINK)
    with pytest.raises(CliError, match=r"^--wd-hz: wd_hz must be positive"):
        wd_gains(_gain_args(wd_hz=(-1.0,)), arm, "pd")
    with pytest.raises(CliError, match=r"^--lowpass-hz: "):
        wd_gains(_gain_args(wd_hz=(30.0,), lowpass_hz=(-5.0,)), arm, "pd_lowpass")
    with pytest.raises(CliError, match=r"^--observer-hz: "):
        wd_gains(_gain_args(observer_hz=(-5.0, 1.0)), arm, "observer_corrector")


# ---------------------------------------------------------------- simulate --arm's loop
def _quintic_s(d: float, v: float, a: float) -> float:
    """The shortest quintic of excursion d within v and a: 15/8 d/T and 10/sqrt(3) d/T^2."""
    return max(0.1, 1.875 * d / v, math.sqrt(10.0 / math.sqrt(3.0) * d / a))


def test_the_default_move_is_20_deg_from_the_default_q_away_from_a_near_limit(tmp_path):
    cfg = arm_loop_config(_args("simulate", "--arm", TWO_LINK))
    m = cfg.motion
    assert m.q_start == (0.0, 0.0)
    np.testing.assert_array_equal(m.q_end, [math.radians(20.0)] * 2)
    assert m.duration == pytest.approx(_quintic_s(math.radians(20.0), 1.0, 2.0), rel=1e-15)
    # an upper limit 20 deg above the start exactly: still up; 19 deg: down
    up = 0.3490658503988659                       # math.degrees(up) == 20.0 exactly
    assert math.degrees(up) == 20.0
    path = _arm_file(tmp_path, {"swing": (-1.0, up), "pitch": (-1.0, math.radians(19.0))})
    m = arm_loop_config(_args("simulate", "--arm", path)).motion
    np.testing.assert_allclose(m.q_end, [0.05, up, -math.radians(20.0), math.radians(20.0)],
                               rtol=1e-15, atol=0)
    np.testing.assert_allclose(m.q_start, [0.0] * 4, atol=0)


def test_the_move_limits_and_the_hardware_options_reach_the_loop():
    cfg = arm_loop_config(_args("simulate", "--arm", TWO_LINK, "--move", "10,20", "40,-10",
                                "--v-max", "0.5", "--a-max", "4", "--sample-rate-hz", "500",
                                "--delay-ms", "0.25", "--no-quantize", "--no-dac",
                                "--wd-hz", "12,9", "--error-bound-rad", "0.2"))
    m = cfg.motion
    np.testing.assert_array_equal(m.q_start, np.radians([10.0, 20.0]))
    np.testing.assert_array_equal(m.q_end, np.radians([40.0, -10.0]))
    assert m.duration == pytest.approx(_quintic_s(math.radians(30.0), 0.5, 4.0), rel=1e-15)
    hw = cfg.hardware
    assert (hw.servo_rate_hz, hw.delay_s, hw.quantize, hw.dac) == (500.0, 2.5e-4, False, False)
    assert cfg.gains.wd_hz == (12.0, 9.0) and cfg.error_bound_rad == 0.2
    assert cfg.outer_loop == "pd" and cfg.model_params is cfg.plant_params
    cfg = arm_loop_config(_args("simulate", "--arm", TWO_LINK, "--move", "0,0", "1,1"))
    hw = cfg.hardware
    assert (hw.servo_rate_hz, hw.delay_s, hw.quantize, hw.dac) == (1000.0, 0.0, True, True)
    assert cfg.gains is None and cfg.error_bound_rad == LoopConfig().error_bound_rad
    # 1 deg: the 0.1 s floor of quintic_duration
    assert cfg.motion.duration == pytest.approx(_quintic_s(math.radians(1.0), 1.0, 2.0))


@pytest.mark.parametrize("at", ["start", "end"])
def test_the_worst_model_is_app_gs_corner_at_the_start_or_the_end(at):
    cfg = arm_loop_config(_args("simulate", "--arm", TWO_LINK, "--move", "-60,120", "60,30",
                                "--model-error", "0.07", "--model-error-at", at))
    arm = cfg.plant_params
    ends = {"start": np.radians([-60.0, 120.0]), "end": np.radians([60.0, 30.0])}
    wc = worst_case_decoupling(0.07, ends[at], params=arm)
    probe = np.radians([25.0, 35.0])
    np.testing.assert_allclose(cfg.model_params.mass_matrix(probe),
                               arm.perturbed(0.07, wc.signs).mass_matrix(probe), rtol=1e-14)
    # the two ends have different worst corners, so the end used is seen
    other = worst_case_decoupling(0.07, ends["end" if at == "start" else "start"], params=arm)
    assert not np.array_equal(other.signs, wc.signs)
    assert not np.allclose(arm.perturbed(0.07, other.signs).mass_matrix(probe),
                           cfg.model_params.mass_matrix(probe), rtol=1e-9)


def test_the_excitation_is_about_the_default_q_within_90_percent_of_the_limits(
        tmp_path, monkeypatch):
    calls = []
    real = any_arm.arm_excitation_trajectory

    def spy(arm, duration, **kw):
        calls.append((duration, kw))
        return real(arm, duration, **kw)

    monkeypatch.setattr(any_arm, "arm_excitation_trajectory", spy)
    path = _arm_file(tmp_path, {"lift": (-0.1, 0.5), "swing": (-0.5, 0.25),
                                 "pitch": (0.5, 1.5)})
    cfg = arm_loop_config(_args("simulate", "--arm", path, "--excitation", "10",
                                "--v-max", "1.5", "--a-max", "3"))
    (duration, kw), = calls
    assert duration == 10.0 and kw["qd_max"] == 1.5 and kw["qdd_max"] == 3.0
    np.testing.assert_allclose(kw["q_center"], [0.0, 0.0, 1.0, 0.0], rtol=1e-15, atol=0)
    # the room on either side of the centre: 0.1 m, 0.25 rad, 0.5 rad, 3 rad
    assert kw["q_amplitude"] == pytest.approx(0.9 * 0.1, rel=1e-12)
    np.testing.assert_array_equal(cfg.motion.q0, kw["q_center"])
    assert cfg.model_params is cfg.plant_params and cfg.outer_loop == "pd"
