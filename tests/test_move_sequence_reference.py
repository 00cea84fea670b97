"""Audit 9: motions with several stops against our own closed form (tests/reference_loop.py's
trapezoid) and dense-grid checks: continuity at every boundary, the limits met, the stated
peaks reached, the end points exact, time_grid boundaries on the grid, the planner's
polynomial equal to evaluate()."""

from __future__ import annotations

import numpy as np
import pytest
from reference_loop import trapezoid

from scara_drake.trajectory import MoveSequence

WP = np.array([[0.3, 2.0, -1.0], [1.5, 2.0, 0.2], [-0.4, 3.1, 0.2], [-0.4, 1.0, -2.5]])
V, A = np.array([6.0, 4.0, 9.0]), np.array([20.0, 35.0, 50.0])


def test_three_moves_with_dwell_and_late_start_equal_the_closed_form():
    """No grid: each move is the synchronised trapezoid / triangle of its own limits,
    starting dwell = 0.137 s after the previous one ended, from t_start = 0.25 s (a joint
    at rest in a move, the elbow in the first): to 1e-12."""
    seq = MoveSequence.through(WP, V, A, dwell=0.137, t_start=0.25)
    t_start, refs = 0.25, []
    for k in range(3):
        f = trapezoid(WP[k], WP[k + 1], V, A, t_start)
        refs.append(f)
        assert seq.moves[k].t_start == pytest.approx(t_start, abs=1e-12)
        np.testing.assert_allclose(seq.moves[k].peak_velocity, f.peak[0], rtol=1e-12)
        np.testing.assert_allclose(seq.moves[k].peak_acceleration, f.peak[1], rtol=1e-12)
        t_start = f.t_end + 0.137
    t = np.linspace(0.0, refs[-1].t_end + 0.1, 4001)
    q, qd, qdd = seq.evaluate(t)
    for i, ti in enumerate(t):
        f = next(g for g in reversed(refs) if ti >= _start(refs, g))  # the previous end
        rq, rqd, rqdd = f(ti)
        np.testing.assert_allclose(q[i], rq, atol=1e-12)
        np.testing.assert_allclose(qd[i], rqd, atol=1e-11)
        np.testing.assert_allclose(qdd[i], rqdd, atol=1e-9)
    assert seq.commanded_velocity_zero_time() == pytest.approx([g.t_end for g in refs])


def _start(refs, g):
    """When move g takes over: from the end of the previous one (the dwell holds its end)."""
    k = refs.index(g)
    return 0.0 if k == 0 else refs[k - 1].t_end


@pytest.mark.parametrize("jerk", [None, np.array([400.0, 900.0, 2500.0])])
@pytest.mark.parametrize("grid", [5e-4, 2e-3])
def test_through_time_grid_several_stops_dense(jerk, grid):
    """time_grid with 3 moves, a dwell and t_start on the grid: every boundary on it (to
    1e-9 of the grid), q and qd continuous (and qdd for the S-curve), |qd| <= v_max,
    |qdd| <= a_max on 200001 points, the stops exact, the Drake polynomial the planner plays
    equal to evaluate()."""
    seq = MoveSequence.through(WP, V, A, j_max=jerk, dwell=40 * grid, t_start=100 * grid,
                               time_grid=grid)
    for k, m in enumerate(seq.moves):
        b = m.switch_times() / grid
        assert np.max(np.abs(b - np.round(b))) < 1e-9
        np.testing.assert_array_equal(seq.evaluate(m.t_end)[0], WP[k + 1])
    t = np.linspace(0.0, seq.t_end + 0.05, 200001)
    dt = t[1] - t[0]
    q, qd, qdd = seq.evaluate(t)
    assert np.all(np.abs(qd) <= V * (1 + 1e-12)) and np.all(np.abs(qdd) <= A * (1 + 1e-12))
    assert np.all(np.abs(np.diff(q, axis=0)) <= V * dt * (1 + 1e-9))
    assert np.all(np.abs(np.diff(qd, axis=0)) <= A * dt * (1 + 1e-9))
    if jerk is not None:
        assert np.all(np.abs(np.diff(qdd, axis=0)) <= jerk * dt * (1 + 1e-9))
    traj = seq.to_piecewise_polynomial()
    d1, d2 = traj.derivative(1), traj.derivative(2)
    for ti in t[::997]:
        qi, qdi, qddi = seq.evaluate(ti)
        np.testing.assert_allclose(traj.value(ti).ravel(), qi, atol=1e-13)
        np.testing.assert_allclose(d1.value(ti).ravel(), qdi, atol=1e-12)
        np.testing.assert_allclose(d2.value(ti).ravel(), qddi, atol=1e-9)
