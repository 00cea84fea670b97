"""Survivor tests of testing/__init__.py's mutation run (audit 13's per-stop bound of
assert_tracks, review 24's signed phase margin of assert_loop_margins; docs/mutation.md)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from scara_drake.testing import _earlier_stops_failures


def _result(stops, settling, starts=None, completed=True, durations=None):
    """A SimulationResult's stand-in: its motion's stops (and moves starting at ``starts``),
    the shoulder's settling time per stop (``stop_metrics()``) and its status."""
    motion = SimpleNamespace(commanded_velocity_zero_time=lambda: np.array(stops, dtype=float))
    if starts is not None:
        durations = durations or [1.0] * len(starts)
        motion.moves = [SimpleNamespace(t_start=s, duration=d)
                        for s, d in zip(starts, durations, strict=True)]
    per_stop = [{"shoulder": {"settling_time_s": s}} for s in settling]
    return SimpleNamespace(closed_loop=SimpleNamespace(motion=motion),
                           stop_metrics=lambda: per_stop,
                           status=SimpleNamespace(completed=completed))


def test_a_motion_without_stops_is_not_judged_per_stop():
    """A motion without ``commanded_velocity_zero_time`` (no stops to name): nothing."""
    res = SimpleNamespace(closed_loop=SimpleNamespace(motion=SimpleNamespace()),
                          status=SimpleNamespace(completed=True))
    assert _earlier_stops_failures(res, 0, 0.5) == []


def test_a_run_that_did_not_complete_is_not_judged_per_stop():
    """Two stops, the first settling in 2 s > 0.5 s, but the run stopped early (its status
    fails on its own): no per-stop failure."""
    assert _earlier_stops_failures(_result([1.0, 3.0], [2.0, 0.1], completed=False), 0,
                                   0.5) == []


def test_a_motion_without_moves_bounds_the_settling_times_it_has():
    """A motion with stops but no ``moves`` (no dwell known): a settling time beyond the
    bound fails with its stop named; one exactly at the bound passes; an unsettled stop is
    not judged."""
    out = _earlier_stops_failures(_result([1.0, 3.0, 5.0], [0.75, None, 0.1]), 0, 0.5)
    assert out == ["shoulder: settling time 0.750 s at stop 1 of 3 (t = 1.000 s) exceeds "
                   "settling_time_s = 0.5 s"]
    assert _earlier_stops_failures(_result([1.0, 3.0], [0.5, 0.1]), 0, 0.5) == []


def test_an_unsettled_stop_fails_when_its_dwell_is_exactly_the_bound():
    """Moves at 0 and 1.5 s, stops at 1 and 2 s: the first stop's dwell is 1.5 - 1 = 0.5 s,
    the bound itself: it fails (a dwell at least the bound long); zero-length moves are no
    moves (their start is not a next move's)."""
    msg = ("shoulder: did not settle (|e| < 8e-05 rad) at stop 1 of 2 (t = 1.000 s) within "
           "its 0.500 s dwell, before the next move; bound settling_time_s = 0.5 s")
    assert _earlier_stops_failures(_result([1.0, 2.0], [None, 0.1], [0.0, 1.5]), 0,
                                   0.5) == [msg]
    assert _earlier_stops_failures(
        _result([1.0, 2.0], [None, 0.1], [0.0, 0.7, 1.5], durations=[1.0, 0.0, 0.5]), 0,
        0.5) == [msg]
    # a dwell shorter than the bound cannot be judged
    assert _earlier_stops_failures(_result([1.0, 2.0], [None, 0.1], [0.0, 1.25]), 0,
                                   0.5) == []


def test_each_stops_dwell_runs_to_the_next_moves_start():
    """Three moves (0, 1.5, 2.5 s), three stops (1, 2, 3 s): the first stop's dwell is
    1.5 - 1 = 0.5 s, the second's 2.5 - 2 = 0.5 s (the last stop is the ``metrics`` one)."""
    out = _earlier_stops_failures(_result([1.0, 2.0, 3.0], [None, None, 0.1],
                                          [0.0, 1.5, 2.5]), 0, 0.5)
    assert [m.split(" within its ")[1][:12] for m in out] == ["0.500 s dwel"] * 2
    assert "at stop 2 of 3 (t = 2.000 s)" in out[1]
