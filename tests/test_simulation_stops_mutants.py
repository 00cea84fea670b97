"""Survivor tests for scara_drake/simulation.py's SimulationResult.stop_metrics
(docs/mutation.md): created empty before its first run, so that tests written for the
survivors re-open only the survivors."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from scara_drake import MoveSequence, build_closed_loop, simulate
from scara_drake.simulation import SimulationStatus

WP = [[0.0, 0.0, 0.0], [1.0, 0.5, 0.5], [1.0, 0.5, 0.6]]
THR = 8e-5                                      # Table 6.4's band (section 6.4)
JOINTS = ("shoulder", "elbow", "wrist")


@pytest.fixture(scope="module")
def run():
    seq = MoveSequence.through(WP, 10.0, 10.0, dwell=0.4, time_grid=1e-3)
    return seq, simulate(build_closed_loop(outer_loop="pd", motion=seq, flexible=False),
                         seq.t_end + 0.5)


def _with(r, *, motion=None, status=None, signals=None, keep=None):
    """A copy of the result with another motion, status, signals or only its first samples."""
    cl = r.closed_loop if motion is None else SimpleNamespace(options=r.closed_loop.options,
                                                              motion=motion)
    sig = dict(r.signals if signals is None else signals)
    t = r.t
    if keep is not None:
        t, sig = t[:keep], {k: v[:keep] for k, v in sig.items()}
    return dataclasses.replace(r, t=t, signals=sig, closed_loop=cl,
                               status=r.status if status is None else status, _metrics=None)


def _own(r, stops, ends):
    """Per stop, by hand: max |e| over [previous end, end), the settling time on the samples
    before ``end`` (the last outside the band from t_stop on; None if it is their last or
    the record ends before t_stop)."""
    t, e = r.t, r.error
    out, begin = [], -math.inf
    for t_stop, end in zip(stops, ends, strict=True):
        span = [k for k in range(t.size) if begin <= t[k] < end]
        win = [k for k in range(t.size) if t[k] < end]
        row = {}
        for j, name in enumerate(JOINTS):
            emax = max((abs(e[k, j]) for k in span), default=None)
            if not win or t[win[-1]] < t_stop:
                settle = None
            else:
                outside = [k for k in win if t[k] >= t_stop - 1e-12 and abs(e[k, j]) >= THR]
                settle = 0.0 if not outside else (
                    None if outside[-1] == win[-1] else t[outside[-1] + 1] - t_stop)
            row[name] = (emax, settle)
        out.append(row)
        begin = end
    return out


def _first_moving_after(r, t_stop):
    """The first sample after t_stop whose reference velocity or acceleration is not 0."""
    qd, qdd = r.signals["qd_ref"], r.signals["qdd_ref"]
    for k in range(r.t.size):
        if r.t[k] > t_stop + 1e-12 and (np.any(qd[k] != 0.0) or np.any(qdd[k] != 0.0)):
            return float(r.t[k])
    return math.inf


def _check(got, want):
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        for name in JOINTS:
            emax, settle = w[name]
            assert g[name]["max_error_rad"] == emax, name
            s = g[name]["settling_time_s"]
            assert s is None if settle is None else s == pytest.approx(settle, abs=1e-9), name


def _no_moves(seq):
    """The sequence's stops without its ``moves``: a motion of the user's own."""
    return SimpleNamespace(commanded_velocity_zero_time=seq.commanded_velocity_zero_time)


def test_a_motion_without_moves_ends_each_window_at_the_first_moving_sample(run):
    """No ``moves``: a window ends at the first sample after the stop whose reference moves
    (here the second move's first sample, the planner's trapezoid accelerating from it),
    the last one with the record."""
    seq, r = run
    mine = _with(r, motion=_no_moves(seq))
    stops = seq.commanded_velocity_zero_time()
    ends = [_first_moving_after(r, stops[0]), _first_moving_after(r, stops[1])]
    assert ends[0] == pytest.approx(seq.moves[1].t_start, abs=1.5e-3) and ends[1] == math.inf
    _check(mine.stop_metrics(), _own(mine, stops, ends))


def test_a_motion_without_stop_times_has_no_stops(run):
    _, r = run
    assert _with(r, motion=SimpleNamespace()).stop_metrics() == []


def test_moving_is_either_the_velocity_or_the_acceleration_and_the_window_ends_before_it(run):
    """A crafted reference of a motion without moves: after the first stop it moves again
    at sample K by its velocity alone (the acceleration 0) and stays moving at K + 1; the
    joint is far outside the band at K. The window ends at t[K], K excluded: the joint
    settled before it and its max error is the move's, not K's 0.1 rad."""
    seq, r = run
    stops = seq.commanded_velocity_zero_time()
    k = int(np.searchsorted(r.t, stops[0] + 0.3))         # 0.3 s into the 0.4 s dwell
    sig = {n: v.copy() for n, v in r.signals.items()}
    sig["qd_ref"][k:k + 2, 0] = 1e-3
    sig["qdd_ref"][k:k + 2] = 0.0
    sig["q"][k] = sig["q_ref"][k] - 0.1
    mine = _with(r, motion=SimpleNamespace(
        commanded_velocity_zero_time=lambda: stops[:1]), signals=sig)
    want = _own(mine, stops[:1], [float(r.t[k])])
    assert want[0]["shoulder"][0] < 0.1 and want[0]["shoulder"][1] == pytest.approx(0.169,
                                                                                    abs=1e-9)
    _check(mine.stop_metrics(), want)
    # a second stop (after K + 1): its window begins on that sample, K included
    stops2 = [stops[0], float(r.t[k + 3])]
    two = _with(r, motion=SimpleNamespace(commanded_velocity_zero_time=lambda: stops2),
                signals=sig)
    ends2 = [float(r.t[k]), _first_moving_after(two, stops2[1])]
    assert ends2[1] == pytest.approx(seq.moves[1].t_start, abs=1.5e-3)
    want2 = _own(two, stops2, ends2)
    assert want2[1]["shoulder"][0] == pytest.approx(0.1, rel=1e-6)
    _check(two.stop_metrics(), want2)


def test_a_zero_length_move_is_no_window(run):
    """A MoveSequence's zero-length move (a repeated waypoint) has no stop and no start:
    the windows still end at the real moves' starts. Crafted: the reference at rest for
    the first 5 samples of the second move, the joint outside the band on the third (the
    first moving sample would end the window 5 samples late and count it)."""
    seq, r = run
    zero = type(seq.moves[0])(WP[1], WP[1], 10.0, 10.0, t_start=seq.moves[0].t_end,
                              time_grid=1e-3)
    assert zero.duration == 0.0
    k1 = int(np.searchsorted(r.t, seq.moves[1].t_start - 1e-9))
    sig = {n: v.copy() for n, v in r.signals.items()}
    sig["qd_ref"][k1:k1 + 5] = 0.0
    sig["qdd_ref"][k1:k1 + 5] = 0.0
    sig["q"][k1 + 2, 2] = sig["q_ref"][k1 + 2, 2] - 0.2
    motion = SimpleNamespace(commanded_velocity_zero_time=seq.commanded_velocity_zero_time,
                             moves=(seq.moves[0], zero, seq.moves[1]))
    mine = _with(r, motion=motion, signals=sig)
    stops = seq.commanded_velocity_zero_time()
    want = _own(mine, stops, [seq.moves[1].t_start - 1e-9, math.inf])
    assert want[0]["wrist"][0] < 0.2
    _check(mine.stop_metrics(), want)


def test_a_record_that_ends_before_a_window_gives_no_error_and_no_settling(run):
    """Cut before the second move: its window holds no sample, so neither a max error nor a
    settling time can be read (None; the max error was 0.0 until 2026-12-25, which read as
    perfect tracking of a stop the run never reached)."""
    seq, r = run
    keep = int(np.searchsorted(r.t, seq.moves[1].t_start - 0.05))
    short = _with(r, keep=keep)
    got = short.stop_metrics()
    assert len(got) == 2
    for name in JOINTS:
        assert got[1][name] == {"max_error_rad": None, "settling_time_s": None}
    _check(got, _own(short, seq.commanded_velocity_zero_time(),
                     [seq.moves[1].t_start - 1e-9, math.inf]))


def test_a_run_that_stopped_early_has_no_settling_times(run):
    seq, r = run
    stopped = _with(r, status=SimulationStatus(completed=False, reason="diverged"))
    got, done = stopped.stop_metrics(), r.stop_metrics()
    for g, d in zip(got, done, strict=True):
        for name in JOINTS:
            assert g[name]["settling_time_s"] is None
            assert g[name]["max_error_rad"] == d[name]["max_error_rad"]


def test_the_stop_sample_itself_never_ends_its_window(run):
    """A planner's round-off can leave the sample at the stop 'moving' (2e-14 rad/s^2, as
    at a jerk-limited start): only samples after t_stop + 1e-12 end a window, so the
    windows are those of the exact reference."""
    seq, r = run
    stops = seq.commanded_velocity_zero_time()
    sig = {n: v.copy() for n, v in r.signals.items()}
    for t_stop in stops:
        k = int(np.argmin(np.abs(r.t - t_stop)))
        assert abs(r.t[k] - t_stop) < 1e-12                  # the stops are on the grid
        sig["qdd_ref"][k, 2] = 2e-14
    mine = _with(r, motion=_no_moves(seq), signals=sig)
    ends = [_first_moving_after(mine, stops[0]), _first_moving_after(mine, stops[1])]
    assert ends == [_first_moving_after(r, stops[0]), math.inf]
    want = _own(mine, stops, ends)
    assert want[0]["shoulder"][1] == pytest.approx(0.169, abs=1e-9)
    _check(mine.stop_metrics(), want)
