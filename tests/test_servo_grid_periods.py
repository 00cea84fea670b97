"""Grid moves on loops that do not run at 1 kHz (session 25).

A grid move (``time_grid``) switches its acceleration only at ``t_start + k time_grid``;
audit 14 showed that a switch between two servo samples makes the sampled feed-forward
late (the elbow's error +60 % for a start 0.2 ms off). Until session 25 a loop at another
servo rate still took the 1 ms grid: a report motion number on a 500 Hz loop switched at
odd milliseconds, between its 2 ms samples. Now a motion number switches on the loop's own
period, a grid that is not a multiple of the period is refused early (LoopConfig, a config
file, the vertical loop) with the value and the way out, and the command lines build their
moves on the configured period."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake import LoopConfig, build_closed_loop, simulate
from scara_drake.cli import _parse, build_parser
from scara_drake.cli.options import loop_config
from scara_drake.config import ConfigError
from scara_drake.loop_config import HardwareConfig
from scara_drake.systems.planner import make_reference_source
from scara_drake.trajectory import (
    CartesianMove,
    MoveSequence,
    PointToPoint,
    check_servo_grid,
    motion,
    resolve_motion,
)
from scara_drake.vertical import build_vertical_loop, move_reference, sequence_reference


def _breaks(m: PointToPoint) -> np.ndarray:
    return np.asarray(m.to_piecewise_polynomial().get_segment_times())


def _on(times, period) -> bool:
    k = np.asarray(times) / period
    return bool(np.all(np.abs(k - np.round(k)) <= 1e-9))


@pytest.mark.parametrize(("grid", "period"), [(1e-3, 1e-3), (1e-3, 2.5e-4), (1e-3, 5e-4),
                                              (3e-3, 1e-3), (2e-3, 2e-3), (1e-3, 1e-3 / 3)])
def test_a_grid_that_is_a_multiple_of_the_period_passes(grid, period):
    m = motion(3, time_grid=grid)
    check_servo_grid(m, period)
    assert _on(_breaks(m), period)          # what the rule guarantees: switches on samples


@pytest.mark.parametrize(("grid", "period"), [(1e-3, 2e-3), (1e-3, 1 / 300), (5e-4, 1e-3),
                                              (1e-3, 1e-3 * 1.000001)])
def test_a_grid_off_the_period_is_refused_naming_both_and_the_way_out(grid, period):
    m = motion(3, time_grid=grid)
    assert not _on(_breaks(m), period)      # the switches do leave the samples
    with pytest.raises(ValueError) as err:
        check_servo_grid(m, period, owner="my_motion")
    msg = str(err.value)
    assert msg.startswith(f"my_motion: time_grid = {grid!r} s is not a multiple of the "
                          f"servo period {period!r} s")
    assert f"time_grid={period!r} (the period) or time_grid=None" in msg


def test_motions_without_a_grid_and_sequences_with_one_bad_move():
    check_servo_grid(motion(3, time_grid=None), 2e-3)
    check_servo_grid(CartesianMove((0.30, 0.05), (0.10, 0.25), 0.3, 1.0), 2e-3)
    check_servo_grid(object(), 2e-3)                           # a user object: no grid
    m3 = motion(3, time_grid=2e-3)
    good = PointToPoint(m3.q_end, m3.q_start, 10.0, 10.0, time_grid=2e-3)
    check_servo_grid(MoveSequence([m3, good], dwell=0.2), 2e-3)
    bad = PointToPoint(m3.q_end, m3.q_start, 10.0, 10.0, time_grid=1e-3)
    with pytest.raises(ValueError, match=r"time_grid = 0\.001 s .* period 0\.002 s"):
        check_servo_grid(MoveSequence([m3, bad], dwell=0.2), 2e-3)
    first_bad = PointToPoint(m3.q_start, m3.q_end, 10.0, 10.0, time_grid=1e-3)
    back = PointToPoint(m3.q_end, m3.q_start, 10.0, 10.0, time_grid=2e-3)
    with pytest.raises(ValueError, match=r"time_grid = 0\.001 s .* period 0\.002 s"):
        check_servo_grid(MoveSequence([first_bad, back], dwell=0.2), 2e-3)  # every move's


def test_a_motion_number_takes_the_period_it_is_resolved_for():
    assert resolve_motion(3).time_grid == 1e-3                  # the report's 1 kHz
    m = resolve_motion(3, time_grid=2e-3)
    assert m.time_grid == 2e-3 and _on(_breaks(m), 2e-3)
    assert resolve_motion(3, time_grid=None).time_grid is None
    own = motion(5)
    assert resolve_motion(own, time_grid=2e-3) is own           # an object as it is


@pytest.mark.parametrize("rate", [500.0, 300.0])
def test_a_loop_off_1_khz_plays_a_motion_number_on_its_own_samples(rate):
    T = 1.0 / rate
    hw = HardwareConfig(sample_rate_hz=rate, delay_s=0.3e-3)
    cl = build_closed_loop(LoopConfig(motion=3, hardware=hw, flexible=False))
    assert cl.motion.time_grid == pytest.approx(T, rel=1e-15)
    assert _on(_breaks(cl.motion), T)
    # the same run as the motion built on the period by hand (nothing else changes)
    own = build_closed_loop(LoopConfig(motion=motion(3, time_grid=T), hardware=hw,
                                       flexible=False))
    a, b = simulate(cl), simulate(own)
    np.testing.assert_array_equal(a.error, b.error)
    # on the period's grid the feed-forward switches on samples: the elbow's peak error
    # lies below the exact (grid-less) profile's, whose switches fall between samples
    exact = simulate(build_closed_loop(LoopConfig(motion=motion(3, time_grid=None),
                                                  hardware=hw, flexible=False)))
    assert np.abs(a.error[:, 1]).max() < np.abs(exact.error[:, 1]).max()


def test_loop_config_refuses_a_1_ms_grid_on_a_500_hz_loop_and_takes_it_at_4_khz():
    hw = HardwareConfig(sample_rate_hz=500.0, delay_s=0.3e-3)
    with pytest.raises(ValueError) as err:
        LoopConfig(motion=motion(3), hardware=hw)
    assert str(err.value).startswith("motion: time_grid = 0.001 s is not a multiple of the "
                                     "servo period 0.002 s (500 Hz)")
    LoopConfig(motion=motion(3), hardware=HardwareConfig(sample_rate_hz=4000.0,
                                                         delay_s=1e-4))
    LoopConfig(motion=motion(3, time_grid=None), hardware=hw)
    LoopConfig(motion=motion(3, time_grid=2e-3), hardware=hw)


def test_a_config_file_names_the_moves_grid_it_refuses():
    p2p = {"type": "PointToPoint", "q_start": [0, 0, 0], "q_end": [1, 1, 1], "v_max": 10,
           "a_max": 10, "time_grid": 0.001}
    hw = {"sample_rate_hz": 500, "delay_s": 0.0003}
    with pytest.raises(ConfigError, match=r"^motion\.time_grid = 0\.001: motion: time_grid"):
        LoopConfig.from_dict({"motion": p2p, "hardware": hw})
    seq = {"type": "MoveSequence", "moves": [
        dict(p2p, time_grid=0.002), dict(p2p, q_start=[1, 1, 1], q_end=[0, 0, 0])]}
    with pytest.raises(ConfigError, match=r"^motion\.moves\[1\]\.time_grid = 0\.001: "):
        LoopConfig.from_dict({"motion": seq, "hardware": hw})
    with pytest.raises(ConfigError) as err:            # no rate in the file: 1 kHz's
        LoopConfig.from_dict({"motion": dict(p2p, time_grid=2.5e-4)})
    assert str(err.value).endswith("(or set the file's hardware.sample_rate_hz: checked at "
                                   "1000 Hz)")
    assert LoopConfig.from_dict({"motion": dict(p2p, time_grid=2.5e-4), "hardware": {
        "sample_rate_hz": 4000, "delay_s": 1e-4}}).motion.time_grid == 2.5e-4
    ok = LoopConfig.from_dict({"motion": dict(p2p, time_grid=0.002), "hardware": hw})
    assert ok.motion.time_grid == 0.002
    # an off-grid start is the start's fault, not the grid's (the message names both)
    with pytest.raises(ConfigError, match=r"^motion\.t_start = 0\.1002: "):
        LoopConfig.from_dict({"motion": dict(p2p, t_start=0.1002)})


@pytest.mark.parametrize("argv", [["--move", "0,0,0", "1,1,1"],
                                  ["--motion", "3", "--v-max", "5"]])
def test_the_command_line_builds_its_moves_on_the_configured_period(argv):
    args = _parse(build_parser(), ["simulate", *argv, "--sample-rate-hz", "500",
                                   "--delay-ms", "0.3"])
    cfg = loop_config(args)[0]
    assert cfg.motion.time_grid == 0.002 and _on(_breaks(cfg.motion), 0.002)
    default = loop_config(_parse(build_parser(), ["simulate", *argv]))[0]
    assert default.motion.time_grid == 0.001


def test_the_planner_block_resolves_a_number_on_its_sample_period():
    src = make_reference_source(3, sample_period=2e-3)
    ctx = src.CreateDefaultContext()
    m = motion(3, time_grid=2e-3)
    for t in (0.05, 0.1, 0.4, 0.95):
        ctx.SetTime(t)
        q, qd, qdd = m.evaluate(t)
        np.testing.assert_allclose(src.get_output_port(0).Eval(ctx),
                                   np.concatenate([q, qd, qdd]), atol=1e-12)
    # the 1 ms grid's motion differs from it (1.122 s against 1.124 s long)
    assert motion(3).duration != pytest.approx(m.duration, abs=1e-4)


def test_the_vertical_loop_refuses_a_reference_off_its_period():
    ref = move_reference(0.05, 0.09, 0.45)                          # 1 ms grid
    with pytest.raises(ValueError, match=r"^reference: time_grid = 0\.001 s is not a "
                                         r"multiple of the servo period 0\.002 s.*; build "
                                         r"the reference with time_grid=0\.002 \(the "
                                         r"period\) or time_grid=None$"):
        build_vertical_loop("mrac", ref, sample_rate_hz=500.0, delay_s=3e-4)
    build_vertical_loop("pd", ref, sample_rate_hz=2000.0, delay_s=1e-4)
    build_vertical_loop("mrac", move_reference(0.05, 0.09, 0.45, time_grid=2e-3),
                        sample_rate_hz=500.0, delay_s=3e-4)
    seq = sequence_reference([(0.02, 0.18, 1.8), (-0.02, 0.09, 0.45)], time_grid=2e-3,
                             dwell_s=0.302)
    assert [m.time_grid for m in seq.moves] == [2e-3, 2e-3]
    assert _on([m.t_start for m in seq.moves] + [seq.duration], 2e-3)
    build_vertical_loop("mrac", seq, sample_rate_hz=500.0, delay_s=3e-4)
    with pytest.raises(ValueError, match=r"dwell_s = 0\.301 s is not a multiple of "
                                         r"time_grid = 0\.002 s.*make dwell_s a multiple "
                                         r"of 0\.002 s or pass time_grid=None"):
        sequence_reference([(0.02, 0.18, 1.8), (-0.02, 0.09, 0.45)], time_grid=2e-3,
                           dwell_s=0.301)
    with pytest.raises(ValueError, match="time_grid"):
        sequence_reference([(0.02, 0.18, 1.8)], time_grid=0.0)
    free = sequence_reference([(0.02, 0.18, 1.8), (-0.02, 0.09, 0.45)], time_grid=None,
                              dwell_s=0.3001)
    assert free.moves[1].t_start == pytest.approx(free.moves[0].duration + 0.3001)
    assert not math.isclose(free.moves[0].duration / 1e-3, round(free.moves[0].duration
                                                                  / 1e-3), abs_tol=1e-6)


def test_the_vertical_command_moves_on_its_servo_period(capsys):
    from cli_capture import cli_json

    from scara_drake.vertical import simulate_vertical

    argv = ["vertical", "--controller", "mrac", "--move", "0.02", "--v-max", "0.18",
            "--a-max", "1.8", "--sample-rate-hz", "500", "--delay-ms", "0.3",
            "--duration", "0.4"]
    out = cli_json(capsys, *argv)
    assert out["status"]["completed"] is True
    loop = build_vertical_loop("mrac", move_reference(0.02, 0.18, 1.8, time_grid=2e-3),
                               sample_rate_hz=500.0, delay_s=3e-4,
                               initial_mass_kg=out["settings"]["initial_mass_kg"])
    run = simulate_vertical(loop, 0.4).metrics()
    assert out["metrics"]["max_error_m"] == pytest.approx(run["max_error_m"], rel=1e-12)


def test_the_batched_corners_take_the_loops_grid_as_the_drake_diagram():
    """simulate_corners at 500 Hz resolved a motion number on the 1 ms grid while the Drake
    diagram it stands for (and falls back to) takes the period's: now both on 2 ms, equal."""
    from scara_drake import ScaraParameters
    from scara_drake.batched import simulate_corners

    signs = np.ones((1, 9))
    opts = dict(sample_rate_hz=500.0, delay_s=3e-4, flexible=False)
    r = simulate_corners(3, signs, error=0.07, **opts)
    model = ScaraParameters.nominal().perturbed(0.07, signs[0])
    d = simulate(build_closed_loop(outer_loop="observer_corrector", motion=3, fused=True,
                                   model_params=model, **opts))
    np.testing.assert_allclose(r.max_error_rad[0], np.abs(d.error).max(0), rtol=1e-6)
    with pytest.raises(ValueError, match=r"^motion: time_grid = 0\.001 s is not a multiple"):
        simulate_corners(motion(3), signs, error=0.07, **opts)


@pytest.mark.parametrize(("grid", "rule"), [(0.0, "positive"), (-1e-3, "positive"),
                                            (math.nan, "finite")])
def test_sequence_reference_refuses_a_bad_grid_itself(grid, rule):
    """Refused by sequence_reference's own check, even with no move to pass it on to."""
    for moves in ([], [(0.02, 0.18, 1.8)]):
        with pytest.raises(ValueError, match=rf"^time_grid must be {rule}, got "):
            sequence_reference(moves, time_grid=grid)


@pytest.mark.parametrize(("rate", "period"), [(500, 2e-3), (0.5, 2.0), (4000.0, 2.5e-4),
                                              (0, 1e-3), (-500.0, 1e-3), (math.inf, 1e-3),
                                              (math.nan, 1e-3), (True, 1e-3), ("500", 1e-3),
                                              (None, 1e-3)])
def test_a_files_servo_period(rate, period):
    from scara_drake.loop_config import file_servo_period

    assert file_servo_period({"hardware": {"sample_rate_hz": rate}}) == pytest.approx(
        period, rel=1e-15)
    assert file_servo_period({}) == 1e-3
    assert file_servo_period({"hardware": 500}) == 1e-3


def test_a_file_sequence_without_a_dwell_that_leaves_the_grid_names_its_dwell():
    """A MoveSequence table without ``dwell`` (0 s) whose first move (no grid) ends off the
    second move's grid: the dwell is what to change, named with its value 0.0."""
    first = {"type": "PointToPoint", "q_start": [0, 0, 0], "q_end": [0.3, 0, 0],
             "v_max": 1.0, "a_max": 7.0}
    second = {"type": "PointToPoint", "q_start": [0.3, 0, 0], "q_end": [0, 0, 0],
              "v_max": 1.0, "a_max": 7.0, "time_grid": 0.001}
    end = PointToPoint(**{k: v for k, v in first.items() if k != "type"}).t_end
    assert abs(end / 1e-3 - round(end / 1e-3)) > 1e-6          # off the 1 ms grid
    with pytest.raises(ConfigError) as err:
        LoopConfig.from_dict({"motion": {"type": "MoveSequence", "moves": [first, second]}})
    assert str(err.value).startswith("motion.dwell = 0.0: MoveSequence: moves[1] has "
                                     "time_grid = 0.001 s but would start at t =")


def test_a_files_off_grid_start_reads_in_full():
    p2p = {"type": "PointToPoint", "q_start": [0, 0, 0], "q_end": [1, 1, 1], "v_max": 10,
           "a_max": 10, "time_grid": 0.001, "t_start": 0.1002}
    with pytest.raises(ConfigError) as err:
        LoopConfig.from_dict({"motion": p2p})
    assert str(err.value) == (
        "motion.t_start = 0.1002: PointToPoint: t_start = 0.1002 s is not a multiple of "
        "time_grid = 0.001 s: the profile's switch times would leave the servo grid (the "
        "sampled feed-forward is exact only on it); start on the grid or pass time_grid=None")


def test_the_culprit_quoted_by_its_value_reads_in_full():
    """A message that names no key but quotes a value: that key, the message as it is."""
    from scara_drake.loop_config import _culprit

    err = _culprit({"alpha": 5, "beta": 7}, "x.", ValueError("got 7, which is too much"))
    assert (err.name, err.value, str(err)) == ("x.beta", 7, "got 7, which is too much")
    head = _culprit({"beta": 7}, "x.", ValueError("Owner: beta = 7 is bad"))
    assert (head.name, head.value, str(head)) == ("x.beta", 7, "Owner: beta = 7 is bad")
