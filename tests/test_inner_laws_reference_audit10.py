"""Audit 10: the inner laws other than computed torque against our own references.

The reference is written here from the report's equations and the laws' published forms,
without ``scara_drake.dynamics``: M(q) from the link Jacobians of the geometry of eq. 2.9
(physical parameters m, I, L, R), the same M in base parameters a1..a6 (eq. 2.4, the
entries of eq. 2.6 / App. C.2, checked against the Jacobian form with R1 != R2 and a
payload), the Christoffel Coriolis matrix from complex-step derivatives of M (exact to
round-off), the Slotine-Li law (Slotine and Li 1991, ch. 9: q'_r = q'_d - Lambda q~,
s = q' - q'_r, tau = M q''_r + C q'_r - K_D s, a_hat' = -Gamma Y^T s), Craig's adaptive
computed torque (eqs. 3.12-3.17, P from a Kronecker solve of A^T P + P A = -Q, not scipy)
and the LS-SVM dual system solved as one bordered linear system. Non-default inputs
throughout: a controller model other than the plant, R1 != R2, a payload, own gains,
another sample period.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake import ScaraParameters
from scara_drake.gains import OuterLoopGains
from scara_drake.systems.adaptive import make_adaptive_computed_torque
from scara_drake.systems.inner_loops import make_inner_loop, pair_refusal
from scara_drake.systems.passivity import make_adaptive_passivity, make_passivity

# ----------------------------------------------------------------- our own rigid-body model


def _u(t):
    return np.array([np.cos(t), np.sin(t)])


def _du(t):
    return np.array([-np.sin(t), np.cos(t)])


def mass_matrix_physical(q, p: ScaraParameters) -> np.ndarray:
    """M = sum_i m_i Jv_i^T Jv_i + I_i Jw_i^T Jw_i from eq. 2.9's geometry (complex q ok):
    COM 1 at L1 u(t1), COM 2 at R1 u(t1) - L2 u(t12), COM 3 at R1 u(t1) - R2 u(t12)
    + L3 u(t123), link i turning at t1 + ... + ti."""
    t1, t12, t123 = q[0], q[0] + q[1], q[0] + q[1] + q[2]
    z = np.zeros(2, dtype=np.result_type(q, float))
    J1 = np.column_stack([p.L1 * _du(t1), z, z])
    J2 = np.column_stack([p.R1 * _du(t1) - p.L2 * _du(t12), -p.L2 * _du(t12), z])
    d3 = p.L3 * _du(t123)
    J3 = np.column_stack([p.R1 * _du(t1) - p.R2 * _du(t12) + d3, -p.R2 * _du(t12) + d3, d3])
    W = np.tril(np.ones((3, 3)))
    M = np.zeros((3, 3), dtype=J1.dtype)
    for m, inertia, J, w in zip((p.m1, p.m2, p.m3), (p.I1, p.I2, p.I3), (J1, J2, J3), W,
                                strict=True):
        M = M + m * J.T @ J + inertia * np.outer(w, w)
    return M


def bps_of(p: ScaraParameters) -> np.ndarray:
    """a1..a6 of eq. 2.4 written out again."""
    return np.array([p.I1 + p.m1 * p.L1**2 + (p.m2 + p.m3) * p.R1**2,
                     (p.m2 * p.L2 + p.m3 * p.R2) * p.R1, p.m3 * p.L3 * p.R1,
                     p.m3 * p.L3 * p.R2, p.I2 + p.m2 * p.L2**2 + p.m3 * p.R2**2,
                     p.I3 + p.m3 * p.L3**2])


def mass_matrix_bps(q, a) -> np.ndarray:
    """M(q; a) of eq. 2.6 / C.2 (complex q ok)."""
    a1, a2, a3, a4, a5, a6 = a
    c2, c3, c23 = np.cos(q[1]), np.cos(q[2]), np.cos(q[1] + q[2])
    m11 = a1 + a5 + a6 - 2 * a2 * c2 + 2 * a3 * c23 - 2 * a4 * c3
    m12 = a5 + a6 - a2 * c2 + a3 * c23 - 2 * a4 * c3
    m13 = a6 + a3 * c23 - a4 * c3
    m22 = a5 + a6 - 2 * a4 * c3
    m23 = a6 - a4 * c3
    return np.array([[m11, m12, m13], [m12, m22, m23], [m13, m23, a6 + 0 * c2]])


def dM(q, a) -> np.ndarray:
    """dM/dq_k (3, 3, 3) by the complex step (no subtraction: exact to round-off)."""
    h = 1e-30
    return np.stack([mass_matrix_bps(np.asarray(q, complex) + 1j * h * e, a).imag / h
                     for e in np.eye(3)])


def coriolis_matrix(q, v, a) -> np.ndarray:
    """C(q, v) with C_ij = sum_k G_ijk v_k, G_ijk = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i)/2."""
    D = dM(q, a)                                          # D[k, i, j] = dM_ij / dq_k
    G = 0.5 * (np.einsum("kij->ijk", D) + np.einsum("jik->ijk", D) - np.einsum("ijk->ijk", D))
    return np.einsum("ijk,k->ij", G, v)


def slotine_li_regressor(q, qd, qd_r, qdd_r) -> np.ndarray:
    """Y (3 x 6) with Y a = M(q; a) q''_r + C(q, q'; a) q'_r (the law is linear in a)."""
    return np.column_stack([mass_matrix_bps(q, e) @ qdd_r + coriolis_matrix(q, qd, e) @ qd_r
                            for e in np.eye(6)])


def lyapunov_solve(A, Q) -> np.ndarray:
    """P with A^T P + P A = -Q by the Kronecker form (row-major vec)."""
    n = A.shape[0]
    K = np.kron(A.T, np.eye(n)) + np.kron(np.eye(n), A.T)
    return np.linalg.solve(K, -Q.ravel()).reshape(n, n)


# ----------------------------------------------------------------- inputs away from defaults

PLANT = ScaraParameters.nominal().replace(R2=0.25).with_payload(0.4, 0.3)
MODEL = PLANT.perturbed(0.07, np.array([1, -1, 1, -1, 1, 1, -1, 1, -1.0]))
T = 5e-4
LAMBDA = np.array([7.0, 11.0, 13.0])
RATE = np.array([20.0, 15.0, 30.0])
X = dict(q=np.array([0.3, 2.1, -1.2]), qd=np.array([1.5, -2.5, 3.0]),
         q_ref=np.array([0.32, 2.05, -1.17]), qd_ref=np.array([1.2, -2.0, 3.5]),
         qdd_ref=np.array([4.0, -6.0, 9.0]))


def _fix(law, ctx, vals):
    for name, v in vals.items():
        law.GetInputPort(name).FixValue(ctx, np.asarray(v, float))


def _slotine_li(a, a_kd, x, damping="diagonal", kd=None):
    q, qd = x["q"], x["qd"]
    qt, qtd = q - x["q_ref"], qd - x["qd_ref"]
    qd_r, qdd_r, s = x["qd_ref"] - LAMBDA * qt, x["qdd_ref"] - LAMBDA * qtd, qtd + LAMBDA * qt
    Mk = mass_matrix_bps(q, a_kd)
    KD = np.diag(kd) if kd is not None else (Mk @ np.diag(RATE) if damping == "inertia"
                                             else np.diag(RATE * np.diag(Mk)))
    M, C = mass_matrix_bps(q, a), coriolis_matrix(q, qd, a)
    tau = M @ qdd_r + C @ qd_r - KD @ s
    qdd_model = np.linalg.solve(M, tau - C @ qd)
    return tau, qdd_model, s, qd_r, qdd_r


def test_own_model_agrees_with_itself_and_the_library_inputs():
    """The BPS form of M equals the Jacobian form (R1 != R2, payload); M' - 2C is skew."""
    rng = np.random.default_rng(10)
    a = bps_of(PLANT)
    for _ in range(5):
        q, v = rng.uniform(-math.pi, math.pi, 3), rng.normal(0, 3, 3)
        np.testing.assert_allclose(mass_matrix_bps(q, a), mass_matrix_physical(q, PLANT),
                                   rtol=1e-13, atol=1e-14)
        Md = np.einsum("kij,k->ij", dM(q, a), v)
        N = Md - 2 * coriolis_matrix(q, v, a)
        np.testing.assert_allclose(N, -N.T, atol=1e-13)
    np.testing.assert_allclose(PLANT.bps(), bps_of(PLANT), rtol=1e-15)


@pytest.mark.parametrize("damping", ["diagonal", "inertia", "kd"])
def test_passivity_torque_and_model_acceleration(damping):
    """Fixed Slotine-Li at non-default inputs: tau and qdd_model to round-off."""
    kd = np.array([3.0, 1.5, 0.4]) if damping == "kd" else None
    kw = dict(kd=kd) if kd is not None else dict(damping_rate=RATE, damping=damping)
    law = make_passivity(model_params=MODEL, period=T, Lambda=LAMBDA, **kw)
    ctx = law.CreateDefaultContext()
    _fix(law, ctx, X)
    a = bps_of(MODEL)
    tau, qdd, *_ = _slotine_li(a, a, X, damping=damping if kd is None else "diagonal", kd=kd)
    np.testing.assert_allclose(law.GetOutputPort("tau").Eval(ctx), tau, rtol=1e-12,
                               atol=1e-12)
    np.testing.assert_allclose(law.GetOutputPort("qdd_model").Eval(ctx), qdd, rtol=1e-11,
                               atol=1e-11)


@pytest.mark.parametrize("velocity", ["feedback", "raw"])
def test_adaptive_passivity_torque_and_update(velocity):
    """Adaptive Slotine-Li with an estimate away from the model: tau = Y a_hat - K_D s with
    K_D from the (fixed) model, and a_hat+ = a_hat - T Gamma Y^T s, Gamma = rate diag(a)^2
    (no projection), the update reading ``qd_raw`` when asked to."""
    rate = 300.0
    a_model = bps_of(MODEL)
    a_hat = a_model * np.array([1.1, 0.95, 1.2, 0.8, 1.05, 0.9])
    law = make_adaptive_passivity(model_params=MODEL, period=T, Lambda=LAMBDA,
                                  damping_rate=RATE, adaptation_rate=rate, bounds=None,
                                  initial_estimate=a_hat, adaptation_velocity=velocity)
    ctx = law.CreateDefaultContext()
    _fix(law, ctx, X)
    qd_raw = X["qd"] + np.array([0.1, -0.2, 0.05])
    if velocity == "raw":
        law.GetInputPort("qd_raw").FixValue(ctx, qd_raw)
    tau, qdd, *_ = _slotine_li(a_hat, a_model, X)
    np.testing.assert_allclose(law.GetOutputPort("tau").Eval(ctx), tau, rtol=1e-12,
                               atol=1e-12)
    np.testing.assert_allclose(law.GetOutputPort("qdd_model").Eval(ctx), qdd, rtol=1e-11,
                               atol=1e-11)
    xa = dict(X, qd=qd_raw) if velocity == "raw" else X
    _, _, s, qd_r, qdd_r = _slotine_li(a_hat, a_model, xa)
    Y = slotine_li_regressor(xa["q"], xa["qd"], qd_r, qdd_r)
    expected = a_hat - T * rate * a_model**2 * (Y.T @ s)
    got = law.EvalUniquePeriodicDiscreteUpdate(ctx).get_vector(0).CopyToVector()
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-15)
    assert np.max(np.abs(got - a_hat)) > 1e-6            # the update did something


def test_adaptive_computed_torque_torque_and_update():
    """Craig's law: tau = M(a_hat) u + h(a_hat) and a_hat+ = a_hat + T Gamma^-1 Phi^T B^T P x,
    Phi = M(a_hat)^-1 Y(q, q', q''_est), q''_est = alpha q''_f + (1 - alpha)(q' - q'_prev)/T,
    alpha = exp(-2 pi f_c T); own kp, kd, Q, rate, filter and state."""
    kp, kd, rate, fc = np.array([900.0, 400.0, 1600.0]), np.array([60.0, 45.0, 70.0]), 150.0, 80
    Q = np.diag([2.0, 3.0, 1.0, 0.5, 0.7, 1.1])
    a_model = bps_of(MODEL)
    a_hat = a_model * np.array([0.9, 1.1, 1.15, 0.85, 0.95, 1.05])
    law = make_adaptive_computed_torque(model_params=MODEL, period=T, kp=kp, kd=kd,
                                        adaptation_rate=rate, Q=Q, bounds=None,
                                        accel_filter_hz=fc, initial_estimate=a_hat)
    ctx = law.CreateDefaultContext()
    qd_prev, qdd_f = np.array([1.4, -2.4, 3.1]), np.array([30.0, -10.0, 50.0])
    ctx.SetDiscreteState(0, np.concatenate([a_hat, qd_prev, qdd_f]))
    u = np.array([5.0, -3.0, 8.0])
    _fix(law, ctx, dict(q=X["q"], qd=X["qd"], q_ref=X["q_ref"], qd_ref=X["qd_ref"], u=u))
    q, qd = X["q"], X["qd"]
    M, C = mass_matrix_bps(q, a_hat), coriolis_matrix(q, qd, a_hat)
    np.testing.assert_allclose(law.GetOutputPort("tau").Eval(ctx), M @ u + C @ qd,
                               rtol=1e-12, atol=1e-12)
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-np.diag(kp), -np.diag(kd)]])
    P = lyapunov_solve(A, Q)
    np.testing.assert_allclose(law.design.P, P, rtol=1e-9, atol=1e-12)
    alpha = math.exp(-2 * math.pi * fc * T)
    qdd = alpha * qdd_f + (1 - alpha) * (qd - qd_prev) / T
    Yr = np.column_stack([mass_matrix_bps(q, e) @ qdd + coriolis_matrix(q, qd, e) @ qd
                          for e in np.eye(6)])
    x = np.concatenate([X["q_ref"] - q, X["qd_ref"] - qd])
    Phi = np.linalg.solve(M, Yr)
    a_new = a_hat + T * rate * a_model**2 * (Phi.T @ (P[3:, :] @ x))
    got = law.EvalUniquePeriodicDiscreteUpdate(ctx).get_vector(0).CopyToVector()
    np.testing.assert_allclose(got[:6], a_new, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(got[6:9], qd, rtol=1e-15)
    np.testing.assert_allclose(got[9:], qdd, rtol=1e-12)


# ----------------------------------------------------------------- closed-loop properties

def _ref(t):
    """A smooth reference of our own (rad, rad/s, rad/s^2)."""
    w = np.array([3.0, 4.0, 5.0])
    amp = np.array([0.4, 0.5, 0.6])
    return (np.array([0.2, 1.9, -0.9]) + amp * np.sin(w * t), amp * w * np.cos(w * t),
            -amp * w**2 * np.sin(w * t))


def _plant_accel(q, qd, tau, p=PLANT):
    a = bps_of(p)
    return np.linalg.solve(mass_matrix_bps(q, a), tau - coriolis_matrix(q, qd, a) @ qd)


def test_passivity_lyapunov_function_decreases_as_theory_says():
    """Perfect model, continuous evaluation (no sampling), our own plant and RK4:
    V = 1/2 s^T M s obeys V' = -s^T K_D s (checked at every step to the integrator's
    accuracy) and so never increases."""
    law = make_passivity(model_params=PLANT, period=T, Lambda=LAMBDA, damping_rate=RATE)
    ctx = law.CreateDefaultContext()
    a = bps_of(PLANT)

    def tau_of(t, q, qd):
        qr, qdr, qddr = _ref(t)
        _fix(law, ctx, dict(q=q, qd=qd, q_ref=qr, qd_ref=qdr, qdd_ref=qddr))
        return law.GetOutputPort("tau").Eval(ctx)

    def f(t, x):
        q, qd = x[:3], x[3:]
        return np.concatenate([qd, _plant_accel(q, qd, tau_of(t, q, qd))])

    def V_and_dV(t, x):
        q, qd = x[:3], x[3:]
        qr, qdr, _ = _ref(t)
        s = qd - qdr + LAMBDA * (q - qr)
        M = mass_matrix_bps(q, a)
        return 0.5 * s @ M @ s, -s @ np.diag(RATE * np.diag(M)) @ s

    x = np.concatenate([_ref(0)[0] + [0.05, -0.04, 0.06], [0.3, -0.2, 0.4]])
    h, t = 1e-3, 0.0
    V0, _ = V_and_dV(0, x)
    Vs = [V0]
    for _ in range(400):
        k1 = f(t, x)
        k2 = f(t + h / 2, x + h / 2 * k1)
        k3 = f(t + h / 2, x + h / 2 * k2)
        k4 = f(t + h, x + h * k3)
        x_new = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        # V(t+h) - V(t) against the trapezoid of V' (error O(h^3))
        Va, dVa = V_and_dV(t, x)
        Vb, dVb = V_and_dV(t + h, x_new)
        assert abs((Vb - Va) - h / 2 * (dVa + dVb)) < 1e-3 * h * abs(dVa) + 1e-14
        x, t = x_new, t + h
        Vs.append(Vb)
    assert np.all(np.diff(Vs) <= 1e-15)
    assert Vs[-1] < 1e-3 * V0


def test_adaptive_passivity_converges_with_bounded_parameter_error():
    """Adaptive Slotine-Li on a plant with a payload the model lacks, period 2e-4 s (the law
    holds its torque over each period; RK4 inside it): V = 1/2 s^T M s + 1/2 a~^T Gamma^-1 a~
    never rises by more than the sampling's tolerance, ends far below V0, the parameter
    distance stays within 2 V0, the tracking error falls."""
    Ts, rate = 2e-4, 500.0
    model = PLANT.replace(m3=PLANT.m3 - 0.3)             # the plant carries 0.3 kg more
    a_m, a_true = bps_of(model), bps_of(PLANT)
    gamma = rate * a_m**2
    law = make_adaptive_passivity(model_params=model, period=Ts, Lambda=LAMBDA,
                                  damping_rate=RATE, adaptation_rate=rate)
    ctx = law.CreateDefaultContext()
    x = np.concatenate([_ref(0)[0] + [0.03, -0.02, 0.04], np.zeros(3)])

    def V(t, x, a_hat):
        qr, qdr, _ = _ref(t)
        s = x[3:] - qdr + LAMBDA * (x[:3] - qr)
        at = a_hat - a_true
        return 0.5 * s @ mass_matrix_bps(x[:3], a_true) @ s + 0.5 * at @ (at / gamma)

    t, a_hat = 0.0, a_m.copy()
    Vs, err = [V(0, x, a_hat)], []
    n = 2000
    for k in range(n):
        qr, qdr, qddr = _ref(t)
        _fix(law, ctx, dict(q=x[:3], qd=x[3:], q_ref=qr, qd_ref=qdr, qdd_ref=qddr))
        tau = law.GetOutputPort("tau").Eval(ctx).copy()
        ctx.SetDiscreteState(0, law.EvalUniquePeriodicDiscreteUpdate(ctx).get_vector(0)
                             .CopyToVector())
        h = Ts / 2
        for _ in range(2):
            def f(y, tau=tau):
                return np.concatenate([y[3:], _plant_accel(y[:3], y[3:], tau)])
            k1 = f(x)
            k2 = f(x + h / 2 * k1)
            k3 = f(x + h / 2 * k2)
            k4 = f(x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t = (k + 1) * Ts
        a_hat = ctx.get_discrete_state(0).CopyToVector()
        Vs.append(V(t, x, a_hat))
        err.append(np.max(np.abs(x[:3] - _ref(t)[0])))
    Vs = np.array(Vs)
    assert np.max(np.diff(Vs)) < 2e-3 * Vs[0]
    assert Vs[-1] < 0.05 * Vs[0]
    at = a_hat - a_true
    assert at @ (at / gamma) <= 2 * Vs[0] * (1 + 1e-3)
    # the slow pole Lambda = 7 1/s: e^(-7 * 0.4) = 0.06 of the initial 0.04 rad, plus the
    # adaptation transient
    assert max(err[-100:]) < 0.15 * max(err)


def test_adaptive_computed_torque_converges_with_bounded_parameter_error():
    """Craig's law with the outer loop u = qdd_ref + kd e' + kp e on the same plant, period
    2e-4 s, no acceleration filter: V = x^T P x + a~^T Gamma a~ (eq. 3.15) falls to the
    sampling's tolerance, the parameter distance stays bounded by V0, the error converges."""
    Ts, rate = 2e-4, 200.0
    wd = 2 * math.pi * np.array([8.0, 10.0, 12.0])
    kp, kd = wd**2, 2 * wd
    model = PLANT.replace(m3=PLANT.m3 - 0.3)
    a_m, a_true = bps_of(model), bps_of(PLANT)
    gamma_inv = rate * a_m**2
    law = make_adaptive_computed_torque(model_params=model, period=Ts, kp=kp, kd=kd,
                                        adaptation_rate=rate, accel_filter_hz=None)
    P = law.design.P
    ctx = law.CreateDefaultContext()
    x = np.concatenate([_ref(0)[0] + [0.03, -0.02, 0.04], _ref(0)[1]])
    ctx.SetDiscreteState(0, np.concatenate([a_m, x[3:], np.zeros(3)]))

    def V(t, x, a_hat):
        qr, qdr, _ = _ref(t)
        e = np.concatenate([qr - x[:3], qdr - x[3:]])
        at = a_true - a_hat
        return e @ P @ e + at @ (at / gamma_inv)

    t, a_hat = 0.0, a_m.copy()
    Vs, err = [V(0, x, a_hat)], []
    for k in range(2500):
        qr, qdr, qddr = _ref(t)
        u = qddr + kd * (qdr - x[3:]) + kp * (qr - x[:3])
        _fix(law, ctx, dict(q=x[:3], qd=x[3:], q_ref=qr, qd_ref=qdr, u=u))
        tau = law.GetOutputPort("tau").Eval(ctx).copy()
        ctx.SetDiscreteState(0, law.EvalUniquePeriodicDiscreteUpdate(ctx).get_vector(0)
                             .CopyToVector())

        def f(y, tau=tau):
            return np.concatenate([y[3:], _plant_accel(y[:3], y[3:], tau)])
        k1 = f(x)
        k2 = f(x + Ts / 2 * k1)
        k3 = f(x + Ts / 2 * k2)
        k4 = f(x + Ts * k3)
        x = x + Ts / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t = (k + 1) * Ts
        a_hat = ctx.get_discrete_state(0).CopyToVector()[:6]
        Vs.append(V(t, x, a_hat))
        err.append(np.max(np.abs(x[:3] - _ref(t)[0])))
    Vs = np.array(Vs)
    # (the first step's acceleration estimate starts from the state's q'_prev: exact here)
    assert np.max(np.diff(Vs)) < 5e-3 * Vs[0]
    assert Vs[-1] < 0.1 * Vs[0]
    at = a_true - a_hat
    assert at @ (at / gamma_inv) <= Vs[0] * (1 + 5e-3)
    assert max(err[-100:]) < 0.05 * max(err)


# ----------------------------------------------------------------- registry and pairs

@pytest.mark.parametrize("name", ["passivity", "adaptive_passivity", "adaptive_computed_torque"])
def test_registry_maps_the_outer_loops_gains(name):
    """make_inner_loop with zeta = 1: Lambda = k_D = wd (the double root of s^2 + kd s +
    kp); with zeta = 1.5: Lambda, k_D the two real roots; adaptive CT gets kp, kd."""
    for zeta in (1.0, 1.5):
        g = OuterLoopGains(wd_hz=(6.0, 9.0, 14.0), zeta=(zeta,) * 3)
        law = make_inner_loop(name, MODEL, gains=g, period=T)
        wd = 2 * math.pi * np.array([6.0, 9.0, 14.0])
        kp, kd = wd**2, 2 * zeta * wd
        if name == "adaptive_computed_torque":
            np.testing.assert_allclose(law.design.kp, kp, rtol=1e-12)
            np.testing.assert_allclose(law.design.kd, kd, rtol=1e-12)
            continue
        r = np.sort(np.roots([1, kd[1], kp[1]]).real)
        lam, rate = np.array(law.design.Lambda), np.array(law.design.damping_rate)
        np.testing.assert_allclose(lam * rate, kp, rtol=1e-9)
        np.testing.assert_allclose(lam + rate, kd, rtol=1e-9)
        np.testing.assert_allclose([-lam[1], -rate[1]], r[::-1], rtol=1e-6)
        assert law.design.period == T


@pytest.mark.parametrize("outer", ["pd", "pd_lowpass", "observer_corrector"])
def test_pairs_the_documents_accept_and_refuse(outer):
    """docs/controllers.md: every law with every decoupled outer loop; the LS-SVM without
    data refused with a message naming both."""
    for law in ("computed_torque", "adaptive_computed_torque", "passivity",
                "adaptive_passivity", "motor_dynamics"):
        assert pair_refusal(law, outer) is None
    msg = pair_refusal("lssvm", outer)
    assert msg is not None and "'lssvm'" in msg and repr(outer) in msg
    assert pair_refusal("lssvm", outer, {"model": object()}) is None


# ----------------------------------------------------------------- LS-SVM

def _own_data(n, seed):
    """Samples of OUR inverse dynamics of PLANT (R1 != R2, payload): the known function."""
    from scara_drake.systems.lssvm import TrainingData
    rng = np.random.default_rng(seed)
    q = rng.uniform(-math.pi, math.pi, (n, 3))
    qd, qdd = rng.uniform(-3, 3, (n, 3)), rng.uniform(-10, 10, (n, 3))
    a = bps_of(PLANT)
    tau = np.array([mass_matrix_bps(q[k], a) @ qdd[k] + coriolis_matrix(q[k], qd[k], a) @ qd[k]
                    for k in range(n)])
    return TrainingData(q, qd, qdd, tau)


def test_lssvm_learns_a_known_function_within_its_stated_accuracy():
    """Fitted on 800 samples of our inverse dynamics: on 300 fresh samples its relative RMS
    error per joint is within 1.5x the validation error it states (and below 10 %); the
    dual system is our own bordered solve; the same data and seed give the same model."""
    from scara_drake.systems.lssvm import _kernel, fit_lssvm
    data, test = _own_data(800, 1), _own_data(300, 2)
    model = fit_lssvm(data, sigmas=(4.0, 8.0), gammas=(1e4, 1e6))
    err = model.predict(test.q, test.qd, test.qdd) - test.tau
    rel = np.sqrt(np.mean(err**2, axis=0)) / np.std(test.tau, axis=0)
    assert np.all(rel < 0.1), rel
    assert np.all(rel < 1.5 * np.array(model.info["validation_relative"])), (
        rel, model.info["validation_relative"])
    for j in range(3):                                    # [[0, 1^T], [1, K + I/g]] [b; a]
        K = _kernel(model.support, model.sigma[j])
        n = len(K)
        H = np.block([[np.zeros((1, 1)), np.ones((1, n))],
                      [np.ones((n, 1)), K + np.eye(n) / model.gamma[j]]])
        sol = np.linalg.solve(H, np.concatenate([[0.0], data.tau[:, j]]))
        np.testing.assert_allclose(model.bias[j], sol[0], rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(model.alpha[:, j], sol[1:], rtol=1e-5,
                                   atol=1e-7 * np.abs(sol[1:]).max())
    again = fit_lssvm(data, sigmas=(4.0, 8.0), gammas=(1e4, 1e6))
    np.testing.assert_array_equal(again.alpha, model.alpha)


def test_lssvm_excitation_is_seeded_and_reproducible():
    from scara_drake.systems.lssvm import excitation_data
    a, b = (excitation_data(n_samples=40, seed=7) for _ in range(2))
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.tau, b.tau)
    assert not np.array_equal(a.q, excitation_data(n_samples=40, seed=8).q)


@pytest.mark.parametrize("kw, word", [
    (dict(seed=None), "seed"),                  # was accepted: a new random draw every call
    (dict(seed=True), "seed"),                  # was accepted as seed 1
    (dict(seed=1, harmonics=0), "harmonics"),   # was accepted: constant q, no excitation
    (dict(seed=1, samples_per_trajectory=0), "samples_per_trajectory"),  # ZeroDivisionError
    (dict(seed=1, qd_max="8"), "qd_max"),       # TypeError from a ufunc
    (dict(seed=1, n_samples=40.7), "n_samples"),  # was silently 40
    (dict(seed=1, n_samples="40"), "n_samples"),
])
def test_lssvm_excitation_refuses_bad_input_naming_it(kw, word):
    from scara_drake.systems.lssvm import excitation_data
    kw = {"n_samples": 40, **kw}
    with pytest.raises(ValueError, match=word):
        excitation_data(**kw)


def test_lssvm_predict_refuses_bad_input_naming_it():
    """Wrong shapes gave numpy's broadcast error, a NaN state a NaN torque."""
    from scara_drake.systems.lssvm import fit_lssvm
    model = fit_lssvm(_own_data(60, 3), sigmas=(6.0,), gammas=(1e5,))
    z = np.zeros(3)
    for bad in ((np.zeros((2, 2)), np.zeros((2, 2)), np.zeros((2, 2))),
                (np.zeros(4), np.zeros(4), np.zeros(4)), (z, np.zeros((2, 3)), z)):
        with pytest.raises(ValueError, match="shape"):
            model.predict(*bad)
    with pytest.raises(ValueError, match="finite"):
        model.predict(np.array([0.0, np.nan, 0.0]), z, z)
    assert model.predict(z, z, z).shape == (3,)
    assert model.predict(np.zeros((5, 3)), np.zeros((5, 3)), np.zeros((5, 3))).shape == (5, 3)
