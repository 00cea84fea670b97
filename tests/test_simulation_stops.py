"""Audit 9: the settling time and max error of each stop of a motion with several stops,
each on its own window (SimulationResult.stop_metrics); metrics() measures from the last
stop only, which hid a first stop that had not settled when the next move began."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from scara_drake import MoveSequence, build_closed_loop, simulate

WP = [[0.0, 0.0, 0.0], [1.0, 0.5, 0.5], [1.0, 0.5, 0.6]]


@pytest.fixture(scope="module")
def run():
    seq = MoveSequence.through(WP, 10.0, 10.0, dwell=0.4, time_grid=1e-3)
    return seq, simulate(build_closed_loop(outer_loop="pd", motion=seq, flexible=False),
                         seq.t_end + 0.5)


def _own_settling(t, e, t_stop, end, thr):
    """Last sample in [t_stop, end) outside the band, by hand: None if it is the window's
    last, else the next sample's time minus t_stop."""
    idx = [k for k in range(t.size) if t_stop - 1e-12 <= t[k] < end]
    out = [k for k in idx if abs(e[k]) >= thr]
    if not out:
        return 0.0
    return None if out[-1] == idx[-1] else t[out[-1] + 1] - t_stop


def test_each_stop_on_its_own_window(run):
    """Two stops (0.634 s, 1.234 s), Table I.1's PD: the first stop's shoulder settles in
    0.169 s (0.171 with the former |e| < 50 counts band) and the elbow not within the 0.4 s
    dwell (None), where metrics(), from the last stop only, says 0.0 / 0.0 s; the second
    stop's 0.0 / 0.0 / 0.119 s is metrics()'."""
    seq, r = run
    thr = 8e-5                                   # Table 6.4's band (section 6.4)
    stops = seq.commanded_velocity_zero_time()
    ends = [seq.moves[1].t_start, math.inf]
    per = r.stop_metrics()
    assert len(per) == 2
    for k, (t_stop, end) in enumerate(zip(stops, ends, strict=True)):
        begin = 0.0 if k == 0 else ends[k - 1]
        span = (r.t >= begin) & (r.t < end)
        for j, name in enumerate(("shoulder", "elbow", "wrist")):
            own = _own_settling(r.t, r.error[:, j], t_stop, end, thr)
            got = per[k][name]["settling_time_s"]
            assert got == own if own is None else got == pytest.approx(own, abs=1e-9)
            assert per[k][name]["max_error_rad"] == np.abs(r.error[span, j]).max()
    assert per[0]["shoulder"]["settling_time_s"] == pytest.approx(0.169, abs=1e-9)
    assert per[0]["elbow"]["settling_time_s"] is None
    last = r.metrics()
    for name in ("shoulder", "elbow", "wrist"):
        assert per[1][name]["settling_time_s"] == last[name]["settling_time_s"]


# audit 10: a jerk-limited next move starts with zero velocity and acceleration

WP_JERK = [[0.0, 0.0, 0.0], [0.6, 0.4, 0.3], [0.6, 0.4, 0.5]]


@pytest.fixture(scope="module")
def jerk_run():
    seq = MoveSequence.through(WP_JERK, 8.0, 20.0, j_max=400.0, dwell=0.05, time_grid=1e-3)
    return seq, simulate(build_closed_loop(outer_loop="pd", motion=seq, flexible=False),
                         seq.t_end + 0.1)


def _own_windows(t, e, seq, thr):
    """Per stop: [begin, end) from the moves' own start times, the max |e| over it and the
    settling time within it (last sample in [t_stop, end) outside the band; None if it is
    the window's last), by hand."""
    stops = [m.t_end for m in seq.moves]
    ends = [m.t_start for m in seq.moves[1:]] + [math.inf]
    out, begin = [], -math.inf
    for t_stop, end in zip(stops, ends, strict=True):
        span = [k for k in range(t.size) if begin - 1e-9 <= t[k] < end - 1e-9]
        idx = [k for k in span if t[k] >= t_stop - 1e-12]
        outside = [k for k in idx if abs(e[k]) >= thr]
        settle = 0.0 if not outside else (None if outside[-1] == idx[-1]
                                          else t[outside[-1] + 1] - t_stop)
        out.append((max(abs(e[k]) for k in span), settle))
        begin = end
    return out


def test_jerk_limited_next_move_ends_the_window_at_its_start(jerk_run):
    """The next move starts at moves[1].t_start with zero velocity AND acceleration: the
    first moving sample is one later. Against our own windows, on the run and on a copy
    whose elbow leaves the band exactly at the last sample before the next move (the
    window's last sample: None; the old window, one sample longer, said settled)."""
    seq, r = jerk_run
    thr = 50 * 2 * math.pi / 4e6
    t1 = seq.moves[1].t_start
    k1 = int(np.argmin(np.abs(r.t - t1)))
    assert abs(r.t[k1] - t1) < 1e-9
    # at rest at its start: exactly in the move's own evaluation; the planner's polynomial
    # leaves round-off there (6e-31 rad/s, 2e-14 rad/s^2 at the wrist), which happened to
    # end the old window in time on this run: the copy below carries the exact zeros
    _, qd1, qdd1 = seq.evaluate(t1)
    assert not np.any(qd1) and not np.any(qdd1)
    assert np.abs(r.qd_ref[k1]).max() < 1e-12 and np.abs(r.qdd_ref[k1]).max() < 1e-12
    assert np.abs(r.qdd_ref[k1 + 1]).max() > 1e-3
    q, qd_ref, qdd_ref = (r.signals[n].copy() for n in ("q", "qd_ref", "qdd_ref"))
    qd_ref[k1], qdd_ref[k1] = qd1, qdd1
    q[k1 - 1, 1] = r.signals["q_ref"][k1 - 1, 1] - 3 * thr         # outside the band
    q[k1, 1] = r.signals["q_ref"][k1, 1] - 0.1 * thr               # inside again
    crafted = dataclasses.replace(r, signals={**r.signals, "q": q, "qd_ref": qd_ref,
                                              "qdd_ref": qdd_ref})
    for res in (r, crafted):
        own = _own_windows(res.t, res.error[:, 1], seq, thr)
        got = res.stop_metrics()
        assert len(got) == 2
        for (emax, settle), g in zip(own, got, strict=True):
            assert g["elbow"]["max_error_rad"] == emax
            assert g["elbow"]["settling_time_s"] == settle if settle is None else \
                g["elbow"]["settling_time_s"] == pytest.approx(settle, abs=1e-9)
    assert crafted.stop_metrics()[0]["elbow"]["settling_time_s"] is None


def test_a_stop_without_a_dwell_reads_no_settling():
    """dwell=0: the second move starts at the first one's stop, so the first window holds no
    sample after the stop and its settling is None for every joint (stop_metrics' docstring);
    its max error is still read, and the last stop's settling is metrics()'."""
    seq = MoveSequence.through(WP, 10.0, 10.0, dwell=0.0, time_grid=1e-3)
    assert seq.moves[1].t_start == pytest.approx(seq.commanded_velocity_zero_time()[0])
    r = simulate(build_closed_loop(outer_loop="pd", motion=seq, flexible=False),
                 seq.t_end + 0.5)
    per = r.stop_metrics()
    assert [per[0][n]["settling_time_s"] for n in ("shoulder", "elbow", "wrist")] == [None] * 3
    assert per[0]["shoulder"]["max_error_rad"] > 0.0
    last = r.metrics()
    for name in ("shoulder", "elbow", "wrist"):
        assert per[1][name]["settling_time_s"] == last[name]["settling_time_s"]
