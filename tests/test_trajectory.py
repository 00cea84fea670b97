"""Tests of scara_drake.trajectory against hand-derived closed forms (report 4.3, 6.3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake.trajectory import (
    MOTIONS,
    Q_LIMIT_RAD,
    CartesianMove,
    MoveSequence,
    PointToPoint,
    motion,
    table_4_1_motion,
    table_j2_motion,
)

PI = math.pi
RNG = np.random.default_rng(20080024)


def _dense(m, n=4001, pad=0.1):
    return np.linspace(m.t_start - pad, m.t_start + m.duration + pad, n)


def _away_from(t, switch, margin):
    return np.min(np.abs(t[:, None] - np.asarray(switch)[None, :]), axis=1) > margin


# ---------------------------------------------------------------- trapezoid / triangle
def test_triangle_pi_at_10_rad_s():
    # pi rad at 10 rad/s, 10 rad/s^2: sqrt(a D) = 5.605 < 10, so triangular.
    m = PointToPoint([0, 0, 0], [PI, 0, 0], 10.0, 10.0)
    assert m.duration == pytest.approx(2.0 * math.sqrt(PI / 10.0), rel=1e-14)
    assert m.duration == pytest.approx(1.121, abs=5e-4)
    q, qd, qdd = m.evaluate(m.duration / 2)
    assert qd[0] == pytest.approx(math.sqrt(10.0 * PI), rel=1e-12)
    assert qd[0] == pytest.approx(5.605, abs=5e-4)
    assert q[0] == pytest.approx(PI / 2, rel=1e-12)
    assert m.peak_velocity[0] == pytest.approx(math.sqrt(10.0 * PI), rel=1e-12)
    _, qd_all, _ = m.evaluate(_dense(m))
    assert np.max(np.abs(qd_all[:, 0])) <= math.sqrt(10.0 * PI) * (1 + 1e-12)
    np.testing.assert_array_equal(qd_all[:, 1:], 0.0)


def test_trapezoid_closed_form():
    # D = 3, v = 2, a = 4: accelerate 0.5 s over 0.5 rad, cruise 2 rad in 1 s: T = D/v + v/a.
    m = PointToPoint([0.5, 0, 0], [3.5, 0, 0], 2.0, 4.0, t_start=0.25)
    assert m.duration == pytest.approx(3.0 / 2.0 + 2.0 / 4.0, rel=1e-14)
    np.testing.assert_allclose(
        m.switch_times(), 0.25 + np.array([0.0, 0.5, 1.5, 2.0]), rtol=0, atol=1e-14
    )
    for t, v_exp, a_exp, q_exp in [
        (0.25 + 0.25, 1.0, 4.0, 0.5 + 0.5 * 4 * 0.25**2),
        (0.25 + 1.0, 2.0, 0.0, 0.5 + 0.5 + 2.0 * 0.5),
        (0.25 + 1.75, 1.0, -4.0, 3.5 - 0.5 * 4 * 0.25**2),
    ]:
        q, qd, qdd = m.evaluate(t)
        assert q[0] == pytest.approx(q_exp, rel=1e-13)
        assert qd[0] == pytest.approx(v_exp, rel=1e-13)
        assert qdd[0] == pytest.approx(a_exp, rel=1e-13)


def test_single_joint_negative_direction_and_hold_values():
    m = PointToPoint([1.0, -2.0, 0.5], [1.0, -2.0, -2.5], 5.0, 20.0, t_start=1.0)
    # D = 3 > v^2/a = 1.25: trapezoid.
    assert m.duration == pytest.approx(3.0 / 5.0 + 5.0 / 20.0, rel=1e-14)
    q, qd, qdd = m.evaluate(np.array([0.0, 0.999999, m.t_end, m.t_end + 10.0]))
    np.testing.assert_array_equal(q[0], m.q_start)
    np.testing.assert_array_equal(q[1], m.q_start)
    np.testing.assert_array_equal(q[2], m.q_end)  # q(T) == q_end exactly
    np.testing.assert_array_equal(q[3], m.q_end)
    np.testing.assert_array_equal(qd[[0, 1, 2, 3]], 0.0)
    np.testing.assert_array_equal(qdd[[0, 1, 2, 3]], 0.0)
    assert m.evaluate(m.t_start + 0.1)[1][2] < 0.0


def _random_moves(n, jerk):
    out = []
    for _ in range(n):
        q0 = RNG.uniform(-4.0, 4.0, 3)
        q1 = RNG.uniform(-4.0, 4.0, 3)
        v = RNG.uniform(0.5, 10.0, 3)
        a = RNG.uniform(0.5, 20.0, 3)
        j = RNG.uniform(5.0, 200.0, 3) if jerk else None
        out.append(PointToPoint(q0, q1, v, a, j_max=j, t_start=RNG.uniform(0, 1)))
    return out


@pytest.mark.parametrize("jerk", [False, True])
def test_limits_end_and_continuity_random(jerk):
    for m in _random_moves(8, jerk):
        t = _dense(m)
        q, qd, qdd = m.evaluate(t)
        assert np.all(np.abs(qd) <= m.v_max * (1 + 1e-12) + 1e-15)
        assert np.all(np.abs(qdd) <= m.a_max * (1 + 1e-12) + 1e-15)
        # the profile integrates to exactly the end point, with zero velocity there
        qe, qde, qdde = m.evaluate(m.t_end - 1e-12)
        np.testing.assert_allclose(qe, m.q_end, atol=1e-10)
        np.testing.assert_allclose(qde, 0.0, atol=1e-9)
        np.testing.assert_array_equal(m.evaluate(m.t_end)[0], m.q_end)
        # q and qd continuous at every segment joint
        for ts in m.switch_times():
            (qa, qda, qdda), (qb, qdb, qddb) = m.evaluate(ts - 1e-9), m.evaluate(ts + 1e-9)
            np.testing.assert_allclose(qa, qb, atol=1e-7)
            np.testing.assert_allclose(qda, qdb, atol=1e-7)
            if jerk:  # S-curve: acceleration continuous too
                np.testing.assert_allclose(qdda, qddb, atol=1e-6)
        if jerk:  # jerk bounded: qdd is Lipschitz with constant j_max
            dt = t[1] - t[0]
            jerk_fd = np.abs(np.diff(qdd, axis=0)) / dt
            assert np.all(jerk_fd <= m.j_max * (1 + 1e-9) + 1e-9)


@pytest.mark.parametrize("jerk", [False, True])
def test_finite_differences_match_derivatives(jerk):
    h = 1e-5
    for m in _random_moves(4, jerk):
        t = np.linspace(m.t_start + 1e-3, m.t_end - 1e-3, 301)
        t = t[_away_from(t, m.switch_times(), 3 * h)]
        q, qd, qdd = m.evaluate(t)
        qp, qdp, _ = m.evaluate(t + h)
        qm, qdm, _ = m.evaluate(t - h)
        scale_v = np.max(np.abs(qd)) + 1.0
        scale_a = np.max(np.abs(qdd)) + 1.0
        np.testing.assert_allclose((qp - qm) / (2 * h), qd, atol=1e-6 * scale_v)
        np.testing.assert_allclose((qdp - qdm) / (2 * h), qdd, atol=1e-6 * scale_a)


def test_synchronised_profile_and_duration():
    q0 = np.array([0.5, -1.0, 2.0])
    q1 = np.array([2.0, 1.0, -1.0])
    v = np.array([3.0, 2.0, 5.0])
    a = np.array([4.0, 6.0, 8.0])
    m = PointToPoint(q0, q1, v, a)
    dq = np.abs(q1 - q0)
    vs, as_ = np.min(v / dq), np.min(a / dq)  # tightest normalised limits
    t_exp = 1.0 / vs + vs / as_ if vs**2 <= as_ else 2.0 / math.sqrt(as_)
    assert m.duration == pytest.approx(t_exp, rel=1e-13)
    t = np.linspace(0.0, m.duration, 501)
    q, qd, qdd = m.evaluate(t)
    s = (q - q0) / (q1 - q0)
    np.testing.assert_allclose(s, s[:, :1].repeat(3, axis=1), atol=1e-13)
    sd = qd / (q1 - q0)
    np.testing.assert_allclose(sd, sd[:, :1].repeat(3, axis=1), atol=1e-12)
    # every joint is still moving just before the end and arrives exactly at the end
    before = m.evaluate(m.duration - 1e-3)[0]
    assert np.all(np.abs(before - q1) > 0.0)
    np.testing.assert_array_equal(m.evaluate(m.duration)[0], q1)


def test_longest_joint_sets_duration_for_common_limits():
    q0, q1 = np.zeros(3), np.array([0.3, -2.0, 1.0])
    m = PointToPoint(q0, q1, 4.0, 8.0)
    single = [
        PointToPoint(q0, np.where(np.arange(3) == i, q1, 0.0), 4.0, 8.0).duration for i in range(3)
    ]
    assert m.duration == pytest.approx(max(single), rel=1e-14)
    assert m.duration == pytest.approx(single[1], rel=1e-14)


# ---------------------------------------------------------------- S-curve
def test_scurve_all_seven_segments_closed_form():
    # D = pi, v = 2, a = 4, j = 40: Tj = a/j = 0.1, const. accel. v/a - a/j = 0.4,
    # accel. distance v (v/a + a/j)/2 = 0.6 per side, cruise (pi - 1.2)/2: T = D/v + v/a + a/j.
    m = PointToPoint([0, 0, 0], [0, PI, 0], 2.0, 4.0, j_max=40.0)
    assert m.duration == pytest.approx(PI / 2 + 0.5 + 0.1, rel=1e-13)
    tv = (PI - 1.2) / 2
    expected = np.cumsum([0.0, 0.1, 0.4, 0.1, tv, 0.1, 0.4, 0.1])
    np.testing.assert_allclose(m.switch_times(), expected, atol=1e-13)
    t = _dense(m, 20001)
    _, qd, qdd = m.evaluate(t)
    assert np.max(np.abs(qd[:, 1])) == pytest.approx(2.0, rel=1e-12)
    assert np.max(np.abs(qdd[:, 1])) == pytest.approx(4.0, rel=1e-12)
    # jerk = +40 on the first segment: qdd = 40 t, qd = 20 t^2, q = 40 t^3 / 6
    q, qd, qdd = m.evaluate(0.05)
    assert (q[1], qd[1], qdd[1]) == pytest.approx((40 * 0.05**3 / 6, 20 * 0.05**2, 2.0))


def test_scurve_acceleration_not_reached():
    # j small: pure jerk phases, T = 4 (D / (2 j))^(1/3) (D = 2 j Tj^3).
    m = PointToPoint([0, 0, 0], [0, 0, 1.0], 10.0, 10.0, j_max=20.0)
    tj = (1.0 / 40.0) ** (1.0 / 3.0)
    assert m.duration == pytest.approx(4 * tj, rel=1e-13)
    _, _, qdd = m.evaluate(_dense(m))
    assert np.max(np.abs(qdd[:, 2])) <= 20.0 * tj * (1 + 1e-12)
    assert m.evaluate(tj)[2][2] == pytest.approx(20.0 * tj, rel=1e-12)  # peak after Tj
    assert 20.0 * tj < 10.0  # a_max not reached


def test_scurve_velocity_not_reached():
    # a reached, v not: vp^2 + vp a^2/j - a D = 0, T = 2 (vp/a + a/j).
    m = PointToPoint([0, 0, 0], [PI, 0, 0], 10.0, 10.0, j_max=100.0)
    vp = (-1.0 + math.sqrt(1.0 + 40.0 * PI)) / 2.0
    assert m.duration == pytest.approx(2 * (vp / 10.0 + 0.1), rel=1e-13)
    _, qd, qdd = m.evaluate(_dense(m, 20001))
    assert np.max(qd[:, 0]) <= vp * (1 + 1e-12)
    assert m.evaluate(m.duration / 2)[1][0] == pytest.approx(vp, rel=1e-12)
    assert np.max(qdd[:, 0]) == pytest.approx(10.0, rel=1e-12)


def test_scurve_tends_to_trapezoid_for_large_jerk():
    trap = PointToPoint([0, 0, 0], [PI, 0, 0], 2.0, 4.0)
    s = PointToPoint([0, 0, 0], [PI, 0, 0], 2.0, 4.0, j_max=4e6)
    assert s.duration == pytest.approx(trap.duration + 4.0 / 4e6, rel=1e-12)


# ---------------------------------------------------------------- zero length, PP
def test_zero_length_move():
    m = PointToPoint([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], 10.0, 10.0, j_max=50.0)
    assert m.duration == 0.0
    q, qd, qdd = m.evaluate(np.array([-1.0, 0.0, 1.0]))
    np.testing.assert_array_equal(q, np.tile([1.0, 2.0, 3.0], (3, 1)))
    np.testing.assert_array_equal(qd, 0.0)
    assert m.commanded_velocity_zero_time().size == 0
    pp = m.to_piecewise_polynomial()
    np.testing.assert_array_equal(pp.value(0.5).ravel(), [1.0, 2.0, 3.0])


@pytest.mark.parametrize(
    "m",
    [
        PointToPoint([0, 0, 0], [PI, 0, 0], 10.0, 10.0, t_start=0.3),
        PointToPoint([0.5, -1, 2], [2, 1, -1], [3, 2, 5], [4, 6, 8]),
        PointToPoint([0, 0, 0], [PI, PI, PI], 2.0, 4.0, j_max=40.0, t_start=0.1),
    ],
)
def test_piecewise_polynomial_reproduces_evaluate(m):
    pp = m.to_piecewise_polynomial(hold=0.5)
    assert pp.rows() == 3 and pp.cols() == 1
    assert pp.end_time() == pytest.approx(m.t_end + 0.5)
    d1, d2 = pp.derivative(1), pp.derivative(2)
    t = RNG.uniform(0.0, m.t_end + 0.5, 200)
    q, qd, qdd = m.evaluate(t)
    for k, tk in enumerate(t):
        np.testing.assert_allclose(pp.value(tk).ravel(), q[k], atol=1e-12)
        np.testing.assert_allclose(d1.value(tk).ravel(), qd[k], atol=1e-12)
        np.testing.assert_allclose(d2.value(tk).ravel(), qdd[k], atol=1e-12)
    traj, order = m.reference_trajectory()
    assert order == 2 and traj.rows() == 3


def test_evaluate_shapes():
    m = motion(7)
    q, qd, qdd = m.evaluate(0.2)
    assert q.shape == qd.shape == qdd.shape == (3,)
    q, qd, qdd = m.evaluate(np.linspace(0, 1, 7))
    assert q.shape == qd.shape == qdd.shape == (7, 3)
    with pytest.raises(ValueError, match="t must be"):
        m.evaluate(np.zeros((2, 2)))


# ---------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"q_start": [0.0, 0.0]}, "q_start"),
        ({"q_end": [0.0, 0.0, np.nan]}, "q_end"),
        ({"q_end": [0.0, 0.0, np.deg2rad(321.0)]}, "q_end"),
        ({"q_start": [-np.deg2rad(330.0), 0.0, 0.0]}, "q_start"),
        ({"v_max": 0.0}, "v_max"),
        ({"v_max": np.inf}, "v_max"),
        ({"a_max": [1.0, -1.0, 1.0]}, "a_max"),
        ({"a_max": [1.0, 1.0]}, "a_max"),
        ({"j_max": np.nan}, "j_max"),
        ({"t_start": np.inf}, "t_start"),
    ],
)
def test_point_to_point_validation(kwargs, name):
    args = {"q_start": [0.0, 0.0, 0.0], "q_end": [1.0, 1.0, 1.0], "v_max": 1.0, "a_max": 1.0}
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        PointToPoint(
            args.pop("q_start"), args.pop("q_end"), args.pop("v_max"), args.pop("a_max"), **args
        )


def test_limit_is_accepted_exactly():
    m = PointToPoint([-Q_LIMIT_RAD, 0, 0], [Q_LIMIT_RAD, 0, 0], 10.0, 10.0)
    # D = 640 deg = 11.17 rad > v^2/a = 10 rad: trapezoid, T = D/v + v/a
    assert m.duration == pytest.approx(2 * Q_LIMIT_RAD / 10.0 + 1.0, rel=1e-13)
    assert Q_LIMIT_RAD == pytest.approx(320.0 * PI / 180.0, rel=1e-15)


# ---------------------------------------------------------------- sequences
def test_sequence_with_dwell():
    wp = np.array([[0, 0, 0], [1.0, -0.5, 0.2], [1.0, -0.5, 0.2], [-1.0, 0.5, 2.0]])
    seq = MoveSequence.through(wp, 3.0, 6.0, dwell=0.25, t_start=0.5)
    singles = [PointToPoint(wp[k], wp[k + 1], 3.0, 6.0) for k in range(3)]
    assert seq.duration == pytest.approx(sum(m.duration for m in singles) + 2 * 0.25, rel=1e-14)
    assert seq.t_start == 0.5
    ends = seq.commanded_velocity_zero_time()
    np.testing.assert_allclose(
        ends, [0.5 + singles[0].duration, seq.t_end], rtol=0, atol=1e-14
    )  # the zero-length middle move never moves
    # zero velocity and constant position during the first dwell
    t_dwell = np.linspace(ends[0], ends[0] + 0.25, 11)
    q, qd, qdd = seq.evaluate(t_dwell)
    np.testing.assert_array_equal(qd, 0.0)
    np.testing.assert_array_equal(qdd, 0.0)
    np.testing.assert_array_equal(q, np.tile(wp[1], (11, 1)))
    # inside each move the sequence equals the move shifted to its slot
    m2 = seq.moves[2]
    assert m2.t_start == pytest.approx(0.5 + singles[0].duration + 0.5, rel=1e-14)
    t = np.linspace(m2.t_start, m2.t_end, 21)
    q, qd, _ = seq.evaluate(t)
    q_exp, qd_exp, _ = singles[2].evaluate(t - m2.t_start)
    np.testing.assert_allclose(q, q_exp, atol=1e-13)
    np.testing.assert_allclose(qd, qd_exp, atol=1e-13)
    np.testing.assert_array_equal(seq.evaluate(seq.t_end + 1.0)[0], wp[-1])
    np.testing.assert_array_equal(seq.evaluate(0.0)[0], wp[0])


def test_sequence_piecewise_polynomial():
    seq = MoveSequence.through(
        [[0, 0, 0], [PI, 0, 1], [0, 1, 1]], 10.0, 10.0, j_max=200.0, dwell=0.3
    )
    pp, order = seq.reference_trajectory()
    assert order == 2
    d1, d2 = pp.derivative(1), pp.derivative(2)
    t = RNG.uniform(0.0, seq.t_end + 1.0, 100)
    q, qd, qdd = seq.evaluate(t)
    for k, tk in enumerate(t):
        np.testing.assert_allclose(pp.value(tk).ravel(), q[k], atol=1e-12)
        np.testing.assert_allclose(d1.value(tk).ravel(), qd[k], atol=1e-12)
        np.testing.assert_allclose(d2.value(tk).ravel(), qdd[k], atol=1e-12)


def test_sequence_through_on_a_time_grid():
    """time_grid reaches every move: each segment boundary of the whole sequence (moves
    retimed after a dwell included) is a multiple of 1 ms; without it the same waypoints
    give boundaries off the grid. A t_start or dwell off the grid is refused by name."""
    wp = [[0, 0, 0], [1.0, -0.5, 0.2], [-1.0, 0.5, 2.0], [0.3, 0.3, 0.3]]
    h = 1e-3
    seq = MoveSequence.through(wp, 3.0, 6.0, j_max=100.0, dwell=0.25, t_start=0.5,
                               time_grid=h)
    free = MoveSequence.through(wp, 3.0, 6.0, j_max=100.0, dwell=0.25, t_start=0.5)

    def boundaries(sq):
        return np.concatenate([m.t_start + m._profile.breaks for m in sq.moves])

    on = boundaries(seq) / h
    np.testing.assert_allclose(on, np.round(on), atol=1e-6)
    off = boundaries(free) / h
    assert np.abs(off - np.round(off)).max() > 1e-3
    for m in seq.moves:
        assert m.time_grid == h
    # the grid only lengthens a move (durations rounded up), the limits still hold
    for a, b in zip(seq.moves, free.moves, strict=True):
        assert a.duration >= b.duration - 1e-12
        assert a.duration <= b.duration + 7 * h       # at most one step per segment
    t = np.linspace(seq.t_start, seq.t_end, 4001)
    _, qd, qdd = seq.evaluate(t)
    assert np.abs(qd).max() <= 3.0 + 1e-9 and np.abs(qdd).max() <= 6.0 + 1e-9
    with pytest.raises(ValueError, match=r"MoveSequence.through: dwell = 0\.2505 s is not a "
                                         r"multiple of time_grid = 0\.001 s"):
        MoveSequence.through(wp, 3.0, 6.0, dwell=0.2505, time_grid=h)
    with pytest.raises(ValueError, match=r"MoveSequence.through: t_start = 0\.0004 s"):
        MoveSequence.through(wp, 3.0, 6.0, t_start=0.0004, time_grid=h)
    with pytest.raises(ValueError, match="time_grid"):
        MoveSequence.through(wp, 3.0, 6.0, time_grid=0.0)


def test_sequence_validation():
    a = PointToPoint([0, 0, 0], [1, 0, 0], 1.0, 1.0)
    b = PointToPoint([1, 0, 0], [1, 1, 0], 1.0, 1.0)
    c = PointToPoint([1, 1, 0.1], [0, 0, 0], 1.0, 1.0)
    with pytest.raises(ValueError, match=r"moves\[2\]"):
        MoveSequence([a, b, c])
    with pytest.raises(ValueError, match="dwell"):
        MoveSequence([a, b], dwell=-0.1)
    with pytest.raises(ValueError, match="moves"):
        MoveSequence([])
    with pytest.raises(ValueError, match="waypoints"):
        MoveSequence.through([[0, 0, 0]], 1.0, 1.0)


# ---------------------------------------------------------------- the report's motions
EXPECTED_MOTIONS = {
    1: ([0, PI, PI], [PI, PI, PI]),
    2: ([0, 0, 0], [PI, 0, 0]),
    3: ([0, 0, 0], [0, PI, 0]),
    4: ([PI, PI, PI], [PI, 0, PI]),
    5: ([PI, PI, PI], [PI, PI, 0]),
    6: ([0, 0, 0], [0, 0, PI]),
    7: ([0, 0, 0], [PI, PI, PI]),
    8: ([PI, PI, PI], [0, 0, 0]),
}


@pytest.mark.parametrize("number", range(1, 9))
def test_report_motions(number):
    m = motion(number)
    q0, q1 = EXPECTED_MOTIONS[number]
    np.testing.assert_array_equal(m.q_start, q0)
    np.testing.assert_array_equal(m.q_end, q1)
    # every motion moves pi rad per moving joint at 10 rad/s, 10 rad/s^2: triangular,
    # with its switch times on the 1 ms servo grid (accelerate for ceil(sqrt(pi/10)) ms)
    ta = math.ceil(math.sqrt(PI / 10) / 1e-3) * 1e-3
    assert m.duration == pytest.approx(2 * ta, rel=1e-12)
    exact = motion(number, time_grid=None)
    assert exact.duration == pytest.approx(2 * math.sqrt(PI / 10), rel=1e-14)
    assert MOTIONS[number].duration == m.duration
    np.testing.assert_array_equal(MOTIONS[number].q_end, q1)
    np.testing.assert_allclose(m.commanded_velocity_zero_time(), [m.duration])


@pytest.mark.parametrize("bad", [0, 9, -1, 1.5, "1", True])
def test_motion_number_validation(bad):
    with pytest.raises(ValueError, match=f"got {bad!r}".replace("(", r"\(")):
        motion(bad)


def test_table_motions():
    m = table_4_1_motion(time_grid=None)
    np.testing.assert_array_equal(m.q_start, [0, PI, PI])
    np.testing.assert_array_equal(m.q_end, [PI, PI, PI])
    assert m.duration == pytest.approx(2 * math.sqrt(PI / 10), rel=1e-14)
    j2 = table_j2_motion(time_grid=None)
    np.testing.assert_array_equal(j2.q_start, [0, 0, 0])
    np.testing.assert_array_equal(j2.q_end, [PI, PI, PI])
    # 2 rad/s and 2 rad/s^2 over pi: v^2/a = 2 < pi, trapezoid T = pi/2 + 1
    assert j2.duration == pytest.approx(PI / 2 + 1.0, rel=1e-14)
    assert np.max(j2.evaluate(_dense(j2))[1]) == pytest.approx(2.0, rel=1e-14)


# ---------------------------------------------------------------- Cartesian moves
@pytest.fixture(scope="module")
def kin():
    """The kinematics module (the Cartesian tests are skipped while it does not exist)."""
    return pytest.importorskip("scara_drake.kinematics")


def _line_distance(p, a, b):
    d = (b - a) / np.linalg.norm(b - a)
    rel = p - a
    return np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0]), rel @ d


@pytest.fixture(scope="module")
def gl_move(kin):
    q0 = np.array([0.4, 2.0, -1.5])
    return CartesianMove.from_joints(q0, (0.25, -0.2), 1.0, 4.0, kind="GL", t_start=0.2)


def test_cartesian_gl_straight_and_orientation(gl_move, kin):
    m = gl_move
    q0 = np.array([0.4, 2.0, -1.5])
    np.testing.assert_allclose(m.q_start, q0, atol=1e-12)
    x0, y0, th0 = kin.forward(q0)
    a, b = np.array([x0, y0]), np.array([0.25, -0.2])
    L = float(np.linalg.norm(b - a))
    assert m.duration == pytest.approx(
        L / 1.0 + 1.0 / 4.0 if L >= 1.0**2 / 4.0 else 2 * math.sqrt(L / 4.0), rel=1e-13
    )
    t = np.linspace(0.0, m.t_end + 0.1, 157)
    q, _, _ = m.evaluate(t)
    x, y, th = kin.forward(q)
    dist, along = _line_distance(np.stack([x, y], axis=1), a, b)
    assert np.max(dist) < 1e-9
    assert np.min(along) > -1e-9 and np.max(along) < L + 1e-9
    np.testing.assert_allclose(th, th0, atol=1e-9)
    np.testing.assert_allclose(kin.forward(m.q_end)[:2], b, atol=1e-12)
    # continuous joints (no 2 pi jumps), within range
    assert np.max(np.abs(np.diff(q, axis=0))) < 0.1
    assert np.max(np.abs(q)) <= Q_LIMIT_RAD


def test_cartesian_derivatives_consistent(gl_move, kin):
    m = gl_move
    h = 1e-6
    t = np.linspace(m.t_start + 0.01, m.t_end - 0.01, 23)
    q, qd, qdd = m.evaluate(t)
    qp, qdp, _ = m.evaluate(t + h)
    qm, qdm, _ = m.evaluate(t - h)
    np.testing.assert_allclose((qp - qm) / (2 * h), qd, atol=1e-5)
    np.testing.assert_allclose((qdp - qdm) / (2 * h), qdd, atol=1e-4)
    # J(q) qd is the Cartesian velocity of the path, with the kinematics module's Jacobian
    _, vel, _ = m.cartesian(t)
    jq = kin.jacobian(q)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", jq, qd), vel, atol=1e-12)
    np.testing.assert_allclose(vel[:, 2], 0.0, atol=1e-15)
    speed = np.linalg.norm(vel[:, :2], axis=1)
    assert np.max(speed) <= 1.0 * (1 + 1e-12)
    assert m.commanded_velocity_zero_time() == pytest.approx([m.t_end])
    np.testing.assert_allclose(m.evaluate(m.t_end + 0.5)[1], 0.0, atol=1e-15)


def test_cartesian_sampled_trajectory(gl_move):
    m = gl_move
    pp, order = m.reference_trajectory(sample_period=1e-3)
    assert order == 0 and pp.rows() == 9
    t = np.arange(1, 60) * 7e-3 + 0.2  # servo instants inside the move
    t = t[t < m.t_end]
    q, qd, qdd = m.evaluate(t)
    vals = np.array([pp.value(tk).ravel() for tk in t])
    np.testing.assert_allclose(vals, np.hstack([q, qd, qdd]), atol=1e-12)
    np.testing.assert_allclose(pp.value(m.t_end + 0.7).ravel()[:3], m.q_end, atol=1e-12)
    np.testing.assert_allclose(pp.value(m.t_end + 0.7).ravel()[3:], 0.0, atol=1e-12)
    np.testing.assert_allclose(pp.value(0.1).ravel()[:3], m.q_start, atol=1e-12)


def test_cartesian_rt_points_radially(kin):
    m = CartesianMove((0.45, 0.15), (0.2, 0.4), 1.5, 6.0, kind="RT", j_max=100.0)
    t = np.linspace(0.0, m.t_end, 61)
    q, qd, qdd = m.evaluate(t)
    x, y, th = kin.forward(q)
    err = (th - np.arctan2(y, x) + PI) % (2 * PI) - PI
    np.testing.assert_allclose(err, 0.0, atol=1e-9)
    dist, _ = _line_distance(np.stack([x, y], axis=1), np.array([0.45, 0.15]), np.array([0.2, 0.4]))
    assert np.max(dist) < 1e-9
    # theta_end rate of the radial direction d/dt atan2(y, x) = (x ydot - y xdot) / r^2
    _, vel, _ = m.cartesian(t)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", kin.jacobian(q), qd), vel, atol=1e-12)
    h = 1e-6
    qp = m.evaluate(t[5:-5] + h)[1]
    qm = m.evaluate(t[5:-5] - h)[1]
    np.testing.assert_allclose((qp - qm) / (2 * h), qdd[5:-5], atol=1e-4)


def test_cartesian_unreachable_and_singular(kin):
    with pytest.raises(kin.UnreachableError, match="t="):
        CartesianMove((0.4, 0.0), (0.9, 0.0), 1.0, 4.0, kind="GL", theta_end=0.0)
    with pytest.raises(ValueError, match="singular"):
        # theta_end = 0: the wrist point p - R3 (1, 0) passes the shoulder axis (q2 = 0)
        CartesianMove((0.25, -0.1), (0.25, 0.1), 1.0, 4.0, kind="GL", theta_end=0.0)
    with pytest.raises(ValueError, match="kind"):
        CartesianMove((0.4, 0.0), (0.3, 0.1), 1.0, 4.0, kind="XY")
    with pytest.raises(ValueError, match="p_end"):
        CartesianMove((0.4, 0.0), (0.3, np.nan), 1.0, 4.0)
    with pytest.raises(ValueError, match="v_max"):
        CartesianMove((0.4, 0.0), (0.3, 0.1), -1.0, 4.0)


def test_cartesian_joint_range(kin):
    # GL: the shoulder turns about +0.3 rad from 5.4 rad and would pass 320 deg (5.585 rad)
    q0 = np.array([5.4, 1.5, -1.5])
    x0, y0, _ = kin.forward(q0)
    c, s = math.cos(0.3), math.sin(0.3)
    end = (c * x0 - s * y0, s * x0 + c * y0)
    with pytest.raises(kin.UnreachableError, match="320"):
        CartesianMove.from_joints(q0, end, 1.0, 4.0)
    # the same line turned the other way stays in range and starts at q0
    end_back = (c * x0 + s * y0, -s * x0 + c * y0)
    m = CartesianMove.from_joints(q0, end_back, 1.0, 4.0)
    np.testing.assert_allclose(m.q_start, q0, atol=1e-12)
    assert m.q_end[0] < q0[0]


@pytest.mark.parametrize("kwargs", [
    dict(v_max=10.0, a_max=10.0),              # triangle
    dict(v_max=2.0, a_max=10.0),               # trapezoid
    dict(v_max=3.0, a_max=10.0, j_max=200.0),  # S-curve
])
def test_time_grid_puts_switches_on_the_servo_grid(kwargs):
    T = 1e-3
    exact = PointToPoint([0.1, -0.4, 0.0], [2.0, 1.0, -1.0], **kwargs)
    m = PointToPoint([0.1, -0.4, 0.0], [2.0, 1.0, -1.0], **kwargs, time_grid=T)
    k = m.switch_times() / T
    np.testing.assert_allclose(k, np.round(k), atol=1e-9)
    assert exact.duration - 1e-12 <= m.duration < exact.duration + 7 * T
    t = np.linspace(0, m.duration, 20001)
    q, qd, qdd = m.evaluate(t)
    np.testing.assert_allclose(q[-1], m.q_end, atol=1e-12)
    dq = np.abs(m.delta)
    assert np.all(np.abs(qd) <= kwargs["v_max"] * (1 + 1e-9))
    assert np.all(np.abs(qdd) <= kwargs["a_max"] * (1 + 1e-9))
    np.testing.assert_allclose(m.peak_velocity, np.max(np.abs(qd), axis=0), rtol=1e-3)
    assert np.all(dq > 0)
