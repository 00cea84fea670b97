"""Audit 9: the settling time and max error of each stop of a motion with several stops,
each on its own window (SimulationResult.stop_metrics); metrics() measures from the last
stop only, which hid a first stop that had not settled when the next move began."""

from __future__ import annotations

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
    0.171 s and the elbow not within the 0.4 s dwell (None), where metrics(), from the last
    stop only, says 0.0 / 0.0 s; the second stop's 0.0 / 0.0 / 0.119 s is metrics()'."""
    seq, r = run
    thr = 50 * 2 * math.pi / 4e6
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
    assert per[0]["shoulder"]["settling_time_s"] == pytest.approx(0.171, abs=1e-9)
    assert per[0]["elbow"]["settling_time_s"] is None
    last = r.metrics()
    for name in ("shoulder", "elbow", "wrist"):
        assert per[1][name]["settling_time_s"] == last[name]["settling_time_s"]
