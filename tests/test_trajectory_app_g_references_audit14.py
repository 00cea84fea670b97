"""Audit 14: the trajectory planner, Cartesian moves, App. G and Table 4.1 off the defaults,
against references written here from the physics and the report's definitions (numpy,
scipy), never from the library's helpers.

* the report's bang-bang acceleration (trapezoid / triangle) per joint, synchronised, and the
  7-segment S-curve's duration, at seeded random limits, distances (negative, zero, tiny),
  start times, on and off the 1 ms grid, sequences with dwell;
* CartesianMove's joints against our own inverse kinematics of eq. 2.9 with R1 != R2,
  velocity and acceleration against finite differences of the position;
* App. G's worst corner (3 %, 15 %, a 0.27 kg payload by eqs. G.1-G.3, R1 != R2, off the
  report's four configurations) against our own 512-corner enumeration with our own M(q)
  from the links' kinetic energy;
* Table 4.1's motion at other speeds with the worst-case model against our own nonlinear
  computed-torque simulation.
"""

from __future__ import annotations

import itertools
import math
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from scara_drake.analysis import worst_case_decoupling
from scara_drake.analysis.uncertainty import worst_case_model
from scara_drake.diagrams import build_closed_loop
from scara_drake.parameters import ScaraParameters
from scara_drake.simulation import simulate
from scara_drake.trajectory import CartesianMove, MoveSequence, PointToPoint

FIELDS = ("m1", "I1", "L1", "m2", "I2", "L2", "m3", "I3", "L3")


@pytest.fixture(scope="module")
def nominal() -> ScaraParameters:
    return ScaraParameters.nominal()


# --------------------------------------------------------------------------------------
# our own references
# --------------------------------------------------------------------------------------
def bang_bang(dq, v, a):
    """Synchronised rest-to-rest trapezoid of the report (sections 4.3, 6.3), our own closed
    form: the slowest joint (smallest v_i/|d_i|, a_i/|d_i|) sets one profile of the unit
    distance; triangular when the peak speed is not reached. Returns (T, s(tau) -> (s, sd,
    sdd))."""
    d = np.abs(np.asarray(dq, dtype=float))
    v = np.broadcast_to(np.asarray(v, dtype=float), (3,))
    a = np.broadcast_to(np.asarray(a, dtype=float), (3,))
    if not np.any(d > 0):
        return 0.0, lambda tau: np.zeros((np.size(tau), 3))
    vs, acc = min(v[d > 0] / d[d > 0]), min(a[d > 0] / d[d > 0])
    if vs * vs <= acc:
        ta, T = vs / acc, 1.0 / vs + vs / acc
    else:
        ta = 1.0 / math.sqrt(acc)
        T = 2.0 * ta
    vp = acc * ta

    def s(tau):
        out = np.zeros((np.size(tau), 3))
        for k, t in enumerate(np.atleast_1d(tau)):
            if t < 0.0:                # at rest before; the acceleration starts at 0
                continue
            if t < ta:
                out[k] = acc * t * t / 2.0, acc * t, acc
            elif t < T - ta:
                out[k] = acc * ta * ta / 2.0 + vp * (t - ta), vp, 0.0
            elif t < T:
                r = T - t
                out[k] = 1.0 - acc * r * r / 2.0, acc * r, -acc
            else:
                out[k] = 1.0, 0.0, 0.0
        return out

    return T, s


def s_curve_duration(v, a, j):
    """Time-optimal 7-segment S-curve over unit distance: the largest peak speed vp <= v
    whose acceleration and deceleration phases fit (bisection), then the cruise."""

    def phase(vp):                    # (distance, duration) of the acceleration phase
        t = vp / a + a / j if vp * j >= a * a else 2.0 * math.sqrt(vp / j)
        return vp * t / 2.0, t

    vp = v
    if 2.0 * phase(v)[0] > 1.0:
        lo, hi = 0.0, v
        for _ in range(200):
            mid = (lo + hi) / 2.0
            lo, hi = (mid, hi) if 2.0 * phase(mid)[0] <= 1.0 else (lo, mid)
        vp = lo
    dist, t = phase(vp)
    return 2.0 * t + (1.0 - 2.0 * dist) / vp


def pose(q, R):
    """Eq. 2.9: x1 = R1 cos t1, x2 = x1 - R2 cos(t1 + t2), x3 = x2 + R3 cos(t1 + t2 + t3)."""
    t1, t12 = q[..., 0], q[..., 0] + q[..., 1]
    t123 = t12 + q[..., 2]
    x = R[0] * np.cos(t1) - R[1] * np.cos(t12) + R[2] * np.cos(t123)
    y = R[0] * np.sin(t1) - R[1] * np.sin(t12) + R[2] * np.sin(t123)
    return np.stack([x, y, t123], axis=-1)


def inverse(x, y, th, R, elbow):
    """Our own inverse of eq. 2.9: |w|^2 = R1^2 + R2^2 - 2 R1 R2 cos t2 for the wrist point
    w, and w = e^(i t1) (R1 - R2 e^(i t2)) as complex numbers."""
    w = complex(x - R[2] * math.cos(th), y - R[2] * math.sin(th))
    c2 = (R[0] ** 2 + R[1] ** 2 - abs(w) ** 2) / (2.0 * R[0] * R[1])
    t2 = math.atan2(elbow * math.sqrt(max(0.0, 1.0 - c2 * c2)), c2)
    z = w / (R[0] - R[1] * complex(math.cos(t2), math.sin(t2)))
    t1 = math.atan2(z.imag, z.real)
    return np.array([t1, t2, th - t1 - t2])


def wrap(a):
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def mass_matrix(q, p):
    """M(q) from the links' kinetic energy (the physics behind eq. C.2): centres of mass
    c1 = L1 e(t1), c2 = R1 e(t1) - L2 e(t12), c3 = R1 e(t1) - R2 e(t12) + L3 e(t123), link
    rates w1, w1 + w2, w1 + w2 + w3; p a dict of the nine inertial values and R1, R2."""
    t1, t12 = q[0], q[0] + q[1]
    t123 = t12 + q[2]

    def de(a):
        return np.array([-math.sin(a), math.cos(a)])

    z = np.zeros(2)
    jac = [np.column_stack([p["L1"] * de(t1), z, z]),
           np.column_stack([p["R1"] * de(t1) - p["L2"] * de(t12), -p["L2"] * de(t12), z]),
           np.column_stack([p["R1"] * de(t1) - p["R2"] * de(t12) + p["L3"] * de(t123),
                            -p["R2"] * de(t12) + p["L3"] * de(t123), p["L3"] * de(t123)])]
    rates = [np.array([1.0, 0, 0]), np.array([1.0, 1, 0]), np.array([1.0, 1, 1])]
    M = np.zeros((3, 3))
    for k in range(3):
        M += p[f"m{k + 1}"] * jac[k].T @ jac[k] + p[f"I{k + 1}"] * np.outer(rates[k], rates[k])
    return M


def values(params):
    return {k: float(getattr(params, k)) for k in FIELDS + ("R1", "R2")}


def worst_corner(err, q, plant, model, inputs=(0, 1, 2)):
    """Our enumeration of the 2^9 corners: the decoupled plant M(q)^-1 M_hat(q) / s^2 (the
    1/s^2 cancels in the ratio); margin min over i, j != i of |G_ii| / |G_ji| [dB]."""
    Minv = np.linalg.inv(mass_matrix(q, values(plant)))
    base = values(model)
    margins = []
    for signs in itertools.product((-1.0, 1.0), repeat=9):
        pm = dict(base)
        for k, s in zip(FIELDS, signs, strict=True):
            pm[k] = base[k] * (1.0 + err * s)
        G = Minv @ mass_matrix(q, pm)
        margins.append(min(20.0 * math.log10(abs(G[i, i]) / abs(G[j, i]))
                           for i in inputs for j in range(3) if j != i))
    return np.array(margins)


# --------------------------------------------------------------------------------------
# the joint profiles
# --------------------------------------------------------------------------------------
def test_point_to_point_is_our_synchronised_bang_bang_at_random_moves():
    rng = np.random.default_rng(1401)
    for trial in range(120):
        q0 = rng.uniform(-5.0, 5.0, 3)
        dq = rng.uniform(-3.0, 3.0, 3) * (rng.random(3) > 0.25)      # zero distances too
        if trial % 6 == 0:
            dq = rng.uniform(-1e-3, 1e-3, 3)                          # triangular, short
        q1 = np.clip(q0 + dq, -5.5, 5.5)
        dq = q1 - q0
        v = rng.uniform(0.1, 10.0, 3) if trial % 2 else rng.uniform(0.1, 10.0)
        a = rng.uniform(0.1, 20.0, 3) if trial % 3 else rng.uniform(0.1, 20.0)
        t0 = rng.uniform(-1.0, 2.0)
        m = PointToPoint(q0, q1, v, a, t_start=t0)
        T, s = bang_bang(dq, v, a)
        assert m.duration == pytest.approx(T, rel=1e-12, abs=1e-15)
        tt = t0 + np.concatenate([rng.uniform(-0.5, T + 0.5, 40), [0.0, T, -1e-3, T + 1e-3]])
        q, qd, qdd = m.evaluate(tt)
        S = s(tt - t0)
        np.testing.assert_allclose(q, q0 + S[:, :1] * dq, rtol=0, atol=1e-12)
        np.testing.assert_allclose(qd, S[:, 1:2] * dq, rtol=0, atol=1e-12)
        # the acceleration jumps at the start and the end: compared off them, then at rest
        # from t_end on (t0 + T - t0 may round below T)
        np.testing.assert_allclose(qdd[:40], S[:40, 2:] * dq, rtol=0, atol=1e-9)
        assert not np.any(m.evaluate(m.t_end)[2]) and not np.any(m.evaluate(t0 - 1e-9)[2])
        assert np.all(np.abs(qd) <= np.asarray(v) * (1 + 1e-12))
        assert np.all(np.abs(qdd) <= np.asarray(a) * (1 + 1e-12))


def test_s_curve_and_the_1ms_grid_keep_the_limits_and_our_duration():
    rng = np.random.default_rng(1402)
    for trial in range(60):
        q0 = rng.uniform(-5.0, 5.0, 3)
        q1 = np.clip(q0 + rng.uniform(-3.0, 3.0, 3), -5.5, 5.5)
        d = np.abs(q1 - q0)
        v, a = rng.uniform(0.1, 10.0, 3), rng.uniform(0.1, 20.0, 3)
        j = rng.uniform(0.5, 2e3, 3) if trial % 3 else None
        grid = 1e-3 if trial % 2 else None
        t0 = 1e-3 * rng.integers(0, 2000)
        m = PointToPoint(q0, q1, v, a, j_max=j, t_start=t0, time_grid=grid)
        T = (bang_bang(q1 - q0, v, a)[0] if j is None
             else s_curve_duration(min(v / d), min(a / d), min(j / d)))
        if grid is None:
            assert m.duration == pytest.approx(T, rel=1e-9)
        else:                         # every segment stretched to whole periods
            assert T - 1e-12 <= m.duration <= T + (3 if j is None else 7) * grid + 1e-12
            k = m.switch_times() / grid
            np.testing.assert_allclose(k, np.round(k), rtol=0, atol=1e-6)
        tt = np.linspace(t0 - 0.05, m.t_end + 0.05, 4001)
        dt = tt[1] - tt[0]
        q, qd, qdd = m.evaluate(tt)
        assert np.all(np.abs(qd) <= v * (1 + 1e-9)) and np.all(np.abs(qdd) <= a * (1 + 1e-9))
        if j is not None:            # jerk: acceleration steps between samples
            assert np.all(np.max(np.abs(np.diff(qdd, axis=0)), axis=0) <= j * dt * (1 + 1e-6))
        # velocity is the derivative of the position (central differences, O(dt^2 jerk));
        # position and velocity continuous at every switch
        fd = (q[2:] - q[:-2]) / (2.0 * dt)
        assert np.max(np.abs(fd - qd[1:-1])) <= np.max(a) * dt
        sw = m.switch_times()
        for k in (0, 1):
            jump = m.evaluate(sw - 1e-12)[k] - m.evaluate(sw + 1e-12)[k]
            assert np.max(np.abs(jump)) < 1e-8
        np.testing.assert_array_equal(m.evaluate(m.t_end + 1.0)[0], q1)
        np.testing.assert_array_equal(m.evaluate(t0 - 1.0)[0], q0)


def test_a_sequence_with_dwell_is_our_moves_one_after_the_other():
    rng = np.random.default_rng(1403)
    for _ in range(15):
        wp = rng.uniform(-4.0, 4.0, (4, 3))
        dwell, v, a = rng.uniform(0.0, 0.5), rng.uniform(0.5, 5.0), rng.uniform(0.5, 5.0)
        seq = MoveSequence.through(wp, v, a, dwell=dwell, t_start=0.3)
        t, ends = 0.3, []
        for k in range(3):
            T, s = bang_bang(wp[k + 1] - wp[k], v, a)
            tt = t + np.linspace(0.0, T, 40)
            q, qd, _ = seq.evaluate(tt)
            S = s(tt - t)
            np.testing.assert_allclose(q, wp[k] + S[:, :1] * (wp[k + 1] - wp[k]), atol=1e-9)
            np.testing.assert_allclose(qd, S[:, 1:2] * (wp[k + 1] - wp[k]), atol=1e-9)
            if k < 2 and dwell > 0:
                q, qd, qdd = seq.evaluate(t + T + dwell * np.array([0.25, 0.75]))
                np.testing.assert_allclose(q, np.tile(wp[k + 1], (2, 1)), atol=1e-12)
                assert not np.any(qd) and not np.any(qdd)
            ends.append(t + T)
            t += T + dwell
        np.testing.assert_allclose(seq.commanded_velocity_zero_time(), ends, atol=1e-12)


# --------------------------------------------------------------------------------------
# Cartesian lines with R1 != R2
# --------------------------------------------------------------------------------------
def test_cartesian_joints_are_our_inverse_kinematics_with_unequal_links(nominal):
    rng = np.random.default_rng(1404)
    checked = 0
    for trial in range(30):
        R = (rng.uniform(0.15, 0.3), rng.uniform(0.1, 0.3), rng.uniform(0.0, 0.1))
        p = nominal.replace(R1=R[0], R2=R[1], R3=R[2])
        q0 = np.array([rng.uniform(-2, 2), rng.choice([1, -1]) * rng.uniform(0.5, 2.6),
                       rng.uniform(-2, 2)])
        x0, x1 = pose(q0, R), pose(q0 + rng.uniform(-0.3, 0.3, 3), R)
        kind = ("GL", "RT")[trial % 2]
        extra = {"theta_end": x0[2]} if kind == "GL" else {}
        try:
            m = CartesianMove(x0[:2], x1[:2], rng.uniform(0.1, 1.0), rng.uniform(0.5, 5.0),
                              kind=kind, q_near=q0, params=p, t_start=0.2, **extra)
        except ValueError:
            continue                   # a line through a singularity or out of reach
        checked += 1
        tt = np.linspace(0.2, m.t_end, 601)
        dt = tt[1] - tt[0]
        q, qd, qdd = m.evaluate(tt)
        x = pose(q, R)
        u = (x1[:2] - x0[:2]) / np.hypot(*(x1[:2] - x0[:2]))
        rel = x[:, :2] - x0[:2]
        assert np.max(np.abs(rel[:, 0] * u[1] - rel[:, 1] * u[0])) < 1e-12     # on the line
        np.testing.assert_allclose(x[[0, -1], :2], [x0[:2], x1[:2]], atol=1e-12)
        th = x0[2] if kind == "GL" else np.arctan2(x[:, 1], x[:, 0])
        assert np.max(np.abs(wrap(x[:, 2] - th))) < 1e-12
        elbow = 1 if math.sin(q[0, 1]) > 0 else -1
        for k in range(0, 601, 40):
            mine = inverse(x[k, 0], x[k, 1], x[k, 2], R, elbow)
            assert np.max(np.abs(wrap(mine - q[k]))) < 1e-9
        # velocity and acceleration are the derivatives (away from the profile's switches)
        far = np.min(np.abs(tt[1:-1, None] - (0.2 + m._profile.breaks)[None]), axis=1) > 2 * dt
        for lo, hi in ((q, qd), (qd, qdd)):
            fd = (lo[2:] - lo[:-2]) / (2.0 * dt)
            assert np.max(np.abs(fd - hi[1:-1])[far]) <= 1e-3 * np.max(np.abs(hi))
    assert checked >= 20


@pytest.mark.parametrize("t_start", [600.5, -700.0, 1e20])
def test_cartesian_start_beyond_the_longest_motion_is_refused(t_start):
    """Finding 1 of audit 14: PointToPoint refuses a start beyond +/-MAX_DURATION_S; the
    CartesianMove took t_start = 1e20 and planned a line whose t_end - t_start was 0 (its
    0.63 s lost in the start's round-off)."""
    with pytest.raises(ValueError, match=rf"^CartesianMove: t_start must be within "
                                         rf"\+/-600 s .*got {re.escape(repr(t_start))}$"):
        CartesianMove((0.3, 0.3), (0.3, 0.2), 1.0, 1.0, t_start=t_start)
    assert CartesianMove((0.3, 0.3), (0.3, 0.2), 1.0, 1.0, t_start=600.0).t_start == 600.0


# --------------------------------------------------------------------------------------
# App. G off the report's cases
# --------------------------------------------------------------------------------------
def test_payload_is_huygens_steiner_of_eqs_g1_g3(nominal):
    p = nominal.with_payload(0.27, 0.25)
    m3 = nominal.m3 + 0.27
    L3 = (nominal.m3 * nominal.L3 + 0.27 * 0.25) / m3
    # inertia about the wrist axis, then moved to the new centre of mass
    I3 = nominal.I3 + nominal.m3 * nominal.L3 ** 2 + 0.27 * 0.25 ** 2 - m3 * L3 ** 2
    assert (p.m3, p.L3) == pytest.approx((m3, L3), rel=1e-15)
    assert p.I3 == pytest.approx(I3, rel=1e-12)


@pytest.mark.parametrize("case", ["3 %", "15 %", "R1 != R2, 7 %", "R1 != R2, 15 %",
                                  "0.27 kg payload, 7 %", "0.27 kg payload, 0 %"])
def test_worst_corner_is_our_own_enumeration(nominal, case):
    rng = np.random.default_rng(abs(hash(case)) % 2**32)
    unequal = nominal.replace(R1=0.27, R2=0.16)
    payload = nominal.with_payload(0.27, 0.25)
    err, plant, model = {
        "3 %": (0.03, nominal, None), "15 %": (0.15, nominal, None),
        "R1 != R2, 7 %": (0.07, unequal, None), "R1 != R2, 15 %": (0.15, unequal, None),
        "0.27 kg payload, 7 %": (0.07, payload, nominal),
        "0.27 kg payload, 0 %": (0.0, payload, nominal)}[case]
    q = np.array([rng.uniform(-3, 3), rng.uniform(0.3, 2.8), rng.uniform(-3, 3)])
    for inputs in ((0, 1, 2), (0,), (2,)):
        ij = None if len(inputs) == 3 else inputs[0]
        r = worst_case_decoupling(err, q, params=plant, model_params=model, input_joint=ij,
                                  check_interior=False, executor="serial")
        mine = worst_corner(err, q, plant, model or plant, inputs)
        np.testing.assert_allclose(r.all_margins_db, mine, rtol=0, atol=1e-9)
        assert r.margin_db == pytest.approx(mine.min(), abs=1e-9)
    # the report's gains: the velocity FRF at 10 Hz, |M^-1 M_hat| / w of the worst corner
    pm = values(model or plant)
    for k, s in zip(FIELDS, r.signs, strict=True):
        pm[k] *= 1.0 + err * s
    G = np.linalg.inv(mass_matrix(q, values(plant))) @ mass_matrix(q, pm)
    w = 2.0 * math.pi * 10.0
    np.testing.assert_allclose(r.velocity_gains_db, 20 * np.log10(np.abs(G) / w), atol=1e-9)


# --------------------------------------------------------------------------------------
# Table 4.1's motion at other speeds
# --------------------------------------------------------------------------------------
_S = np.tril(np.ones((3, 3)))        # link rates w1, w1 + w2, w1 + w2 + w3 from qd


def _mass_and_slopes(q, p):
    """M(q) and dM/dq_k in closed form from the same kinetic energy, written in the link
    rates W = S qd: T = W' N W / 2 with N = [[A, -B c2, C c23], [-B c2, D, -E c3],
    [C c23, -E c3, F]] (e_a' . e_b' = cos(a - b) of the link directions), M = S' N S;
    checked against :func:`mass_matrix` by the test."""
    A = p["I1"] + p["m1"] * p["L1"] ** 2 + (p["m2"] + p["m3"]) * p["R1"] ** 2
    B = (p["m2"] * p["L2"] + p["m3"] * p["R2"]) * p["R1"]
    C, E = p["m3"] * p["L3"] * p["R1"], p["m3"] * p["L3"] * p["R2"]
    D = p["I2"] + p["m2"] * p["L2"] ** 2 + p["m3"] * p["R2"] ** 2
    F = p["I3"] + p["m3"] * p["L3"] ** 2
    c2, s2, c3, s3 = math.cos(q[1]), math.sin(q[1]), math.cos(q[2]), math.sin(q[2])
    c23, s23 = math.cos(q[1] + q[2]), math.sin(q[1] + q[2])
    N = np.array([[A, -B * c2, C * c23], [-B * c2, D, -E * c3], [C * c23, -E * c3, F]])
    d2 = np.array([[0.0, B * s2, -C * s23], [B * s2, 0.0, 0.0], [-C * s23, 0.0, 0.0]])
    d3 = np.array([[0.0, 0.0, -C * s23], [0.0, 0.0, E * s3], [-C * s23, E * s3, 0.0]])
    return _S.T @ N @ _S, [np.zeros((3, 3)), _S.T @ d2 @ _S, _S.T @ d3 @ _S]


def _accelerations(q, qd, u, plant, model):
    """qdd of the plant M qdd + h = tau under tau = M_hat u + h_hat, h = dM/dt qd -
    grad_q(qd' M qd) / 2 (Lagrange)."""
    def mass_bias(p):
        M, dM = _mass_and_slopes(q, p)
        h = sum(dM[k] * qd[k] for k in range(3)) @ qd - 0.5 * np.array(
            [qd @ dM[k] @ qd for k in range(3)])
        return M, h

    Mp, hp = mass_bias(plant)
    Mm, hm = mass_bias(model)
    return np.linalg.solve(Mp, Mm @ u + hm - hp)


def test_the_closed_form_mass_matrix_is_the_kinetic_energy_one(nominal):
    rng = np.random.default_rng(1405)
    p = values(nominal.replace(R1=0.27, R2=0.16).perturbed(0.1, rng.choice([-1.0, 1.0], 9)))
    for q in rng.uniform(-3.0, 3.0, (5, 3)):
        M, dM = _mass_and_slopes(q, p)
        np.testing.assert_allclose(M, mass_matrix(q, p), rtol=1e-13, atol=1e-15)
        for k in range(3):
            e = np.zeros(3)
            e[k] = 1e-6
            fd = (mass_matrix(q + e, p) - mass_matrix(q - e, p)) / 2e-6
            np.testing.assert_allclose(dM[k], fd, rtol=0, atol=1e-8)


def _computed_torque_errors(m, plant, model, wd):
    """Max |q_ref - q| per joint of our own continuous computed-torque loop (PD, zeta 1)."""
    pp, pm = values(plant), values(model)

    def rhs(t, x):
        q, qd = x[:3], x[3:]
        r, rd, rdd = m.evaluate(t)
        u = rdd + wd ** 2 * (r - q) + 2.0 * wd * (rd - qd)
        return np.concatenate([qd, _accelerations(q, qd, u, pp, pm)])

    breaks = list(m.switch_times()) + [m.t_end + 1.0]
    err = np.zeros(3)
    x = np.concatenate([m.q_start, np.zeros(3)])
    for t_a, t_b in zip(breaks[:-1], breaks[1:], strict=True):     # smooth pieces
        sol = solve_ivp(rhs, (t_a, t_b), x, rtol=1e-8, atol=1e-11, max_step=5e-2)
        err = np.maximum(err, np.max(np.abs(m.evaluate(sol.t)[0] - sol.y[:3].T), axis=0))
        x = sol.y[:, -1]
    return err


@pytest.mark.parametrize(("v", "a"), [(4.0, 3.0), (6.0, 25.0)])
def test_table_4_1_motion_at_other_speeds_is_our_computed_torque_simulation(nominal, v, a):
    """Shoulder 0 -> pi, the others extended, with the 7 % worst-case decoupler model and
    the PD of Table I.1 (wd 3.2 / 1.3 / 4.0 Hz, zeta 1): the library's loop with the ideal
    hardware (no delay, flexible modes, quantiser, DAC; 10 kHz) against our own
    continuous computed-torque loop tau = M_hat u + h_hat, plant M qdd + h = tau (the
    centrifugal terms matter: a linear model of the leak alone is 5-18 % off the elbow)."""
    q0, q1 = np.array([0.0, math.pi, math.pi]), np.array([math.pi, math.pi, math.pi])
    model = worst_case_model(q0)
    m = PointToPoint(q0, q1, v, a)
    err = _computed_torque_errors(m, nominal, model, 2.0 * math.pi * np.array([3.2, 1.3, 4.0]))
    run = simulate(build_closed_loop(outer_loop="pd", motion=m, model_params=model,
                                     fused=True, delay_s=0.0, flexible=False, quantize=False,
                                     dac=False, sample_rate_hz=10000.0, error_bound_rad=1.0))
    assert run.status.completed
    lib = np.max(np.abs(run.error), axis=0)
    # elbow and wrist to 0.2 %; the shoulder's own error (a 4 % leak, 30x smaller) to 6 %
    np.testing.assert_allclose(lib[1:], err[1:], rtol=2e-3)
    assert lib[0] == pytest.approx(err[0], rel=0.06)


# --------------------------------------------------------------------------------------
# the time-domain worst case off the defaults
# --------------------------------------------------------------------------------------
def test_time_domain_corners_with_unequal_links_are_our_simulation(nominal):
    """time_domain_worst_case at 15 % with R1 = 0.27 m, R2 = 0.16 m, all joints moving, PD,
    ideal hardware at 40 kHz: a corner's max error against our continuous loop (the
    difference is first order in the period: 3 % at 10 kHz, 0.8 % at 40 kHz)."""
    from scara_drake.analysis import corner_signs
    from scara_drake.studies.worst_case import time_domain_worst_case

    plant = nominal.replace(R1=0.27, R2=0.16)
    m = PointToPoint([0.3, 2.0, -1.0], [1.5, 1.2, 0.5], 3.0, 6.0)
    r = time_domain_worst_case(m, error=0.15, outer_loop="pd", plant_params=plant,
                               corners=[77], batched=False, executor="serial",
                               delay_s=0.0, flexible=False, quantize=False, dac=False,
                               sample_rate_hz=40000.0, error_bound_rad=1.0)
    assert r.corner_status == ("completed",)
    wd = 2.0 * math.pi * np.array([3.2, 1.3, 4.0])
    for c, k in enumerate(r.corners):
        mine = _computed_torque_errors(m, plant, plant.perturbed(0.15, corner_signs()[k]), wd)
        np.testing.assert_allclose(r.corner_max_error_rad[c], mine, rtol=1e-2)


@pytest.mark.parametrize("error", [np.float32(0.07), np.int64(0), np.float16(0.15)])
def test_a_numpy_error_level_is_taken_as_by_worst_case_decoupling(error):
    """Finding 2 of audit 14: worst_case_decoupling (and worst_case_model) take a numpy
    scalar error level; time_domain_worst_case and simulate_corners refused np.float32(0.07)
    as not "a fraction in [0, 1)". The next check (the structure, the models) is reached."""
    from scara_drake.batched import simulate_corners
    from scara_drake.studies.worst_case import time_domain_worst_case

    with pytest.raises(ValueError, match="^outer_loop must be a decoupled structure"):
        time_domain_worst_case(1, error=error, outer_loop="decentralized")
    with pytest.raises(ValueError, match="^with error=, models must be an"):
        simulate_corners(1, np.zeros((2, 8)), error=error)
    for bad in (True, "0.07", None, math.nan, 1.0, -0.01):
        with pytest.raises(ValueError, match=r"^error must be a fraction in \[0, 1\)"):
            time_domain_worst_case(1, error=bad)


def test_a_grid_move_starting_off_the_grid_is_refused():
    """Finding 3 of audit 14: ``time_grid`` promises every segment boundary on a multiple of
    the period (the sampled acceleration feed-forward exact between samples), but a
    ``t_start`` off the grid shifted all of them: motion(3, t_start=0.1002) (1 ms grid by
    default) switched 0.2 ms after the servo samples and the elbow's maximum error of the
    observer-corrector loop grew from 3.5e-4 to 5.6e-4 rad (60 %). MoveSequence.through
    refused such a start; PointToPoint, motion(n) and a MoveSequence's dwell now do too."""
    from scara_drake.trajectory import motion

    with pytest.raises(ValueError, match=r"^PointToPoint: t_start = 0\.1002 s is not a "
                                         r"multiple of time_grid = 0\.001 s"):
        motion(3, t_start=0.1002)
    assert motion(3, t_start=0.1002, time_grid=None).t_start == 0.1002
    m = motion(3, t_start=0.25)
    k = m.switch_times() / 1e-3
    np.testing.assert_allclose(k, np.round(k), rtol=0, atol=1e-9)
    a = PointToPoint([0, 0, 0], [1, 0, 0], 2.0, 4.0, time_grid=1e-3)
    b = PointToPoint([1, 0, 0], [1, 1, 0], 2.0, 4.0, time_grid=1e-3)
    with pytest.raises(ValueError, match=r"^MoveSequence: moves\[1\] has time_grid = "
                                         r"0\.001 s but would start at t = 1\.0005 s "
                                         r"\(moves\[0\] ends at 1\.0 s, dwell = 0\.0005 s\)"):
        MoveSequence([a, b], dwell=0.0005)
    seq = MoveSequence([a, b], dwell=0.25)
    k = seq.moves[1].switch_times() / 1e-3
    np.testing.assert_allclose(k, np.round(k), rtol=0, atol=1e-9)
    free = PointToPoint([0, 0, 0], [1, 0, 0], 2.0, 4.0, t_start=0.0003)
    with pytest.raises(ValueError, match=r"^MoveSequence: moves\[1\] has time_grid"):
        MoveSequence([free, b])      # the free move ends off the grid: b would start there
