"""Tests for the surviving mutants of scara_drake/systems/adaptive.py (issue 14, docs/mutation.md).

Each asserts a value derived independently (a hand computation, an analytic formula, a
physical law). They live apart from the module's main test file so that mutmut re-tests
only the survivors when tests are added here: editing a test file resets every verdict of
the functions its tests cover (a full re-run of the module).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake.systems._laws import BpsBounds
from scara_drake.systems.adaptive import craig_design, make_adaptive_computed_torque

KP, KD = np.array([3948.0, 2000.0, 900.0]), np.array([125.7, 90.0, 60.0])


def _p_by_hand(kp, kd):
    """P of A^T P + P A = -diag(kp, 1) per joint, A = [[0, 1], [-kp, -kd]], worked by hand:
    p12 = 1/2 (entry 1,1), p22 = 1/kd (entry 2,2), p11 = kd/2 + kp p22 (entry 1,2)."""
    P = np.zeros((6, 6))
    for j in range(3):
        P[j, j] = kd[j] / 2 + kp[j] / kd[j]
        P[j, 3 + j] = P[3 + j, j] = 0.5
        P[3 + j, 3 + j] = 1 / kd[j]
    return P


def test_design_numbers_by_hand(nominal):
    """Default design: Q = diag(K_P, I), P by hand, Gamma^-1 = 200 diag(a)^2, a_hat(0) = the
    model, the 50 Hz acceleration filter alpha = exp(-2 pi 50 T), the default bounds."""
    d = craig_design(model_params=nominal, period=1e-3, kp=KP, kd=KD)
    a = nominal.bps()
    np.testing.assert_allclose(d.Q, np.diag(np.r_[KP, 1, 1, 1]))
    np.testing.assert_allclose(d.P, _p_by_hand(KP, KD), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(d.gamma_inv, 200.0 * a**2, rtol=1e-12)
    np.testing.assert_allclose(d.a0, a)
    assert d.accel_alpha == pytest.approx(math.exp(-2 * math.pi * 50.0 * 1e-3), rel=1e-12)
    assert d.period == 1e-3 and d.kp == tuple(KP) and d.kd == tuple(KD)
    assert d.bounds == BpsBounds.around(nominal)


def test_lyapunov_function_by_hand(nominal):
    """V = x^T P x + a~^T Gamma a~ (eq. 3.15), Gamma = diag(1 / gamma_inv): per joint
    (kd/2 + kp/kd) e^2 + e e' + e'^2 / kd, plus sum (a - a_hat)^2 / (200 a^2)."""
    d = craig_design(model_params=nominal, period=1e-3, kp=KP, kd=KD)
    a = nominal.bps()
    e, ed = np.array([1e-3, -2e-3, 3e-4]), np.array([0.1, 0.02, -0.05])
    x_part = np.sum((KD / 2 + KP / KD) * e**2 + e * ed + ed**2 / KD)
    a_hat = a * np.array([1.1, 0.9, 1.0, 1.0, 1.2, 1.0])
    a_part = np.sum((a - a_hat) ** 2 / (200.0 * a**2))       # = (0.01 + 0.01 + 0.04) / 200
    V = d.lyapunov(np.stack([e, 0 * e]), np.stack([ed, 0 * ed]), np.stack([a_hat, a]), a)
    np.testing.assert_allclose(V, [x_part + a_part, 0.0], rtol=1e-9, atol=1e-15)
    assert a_part == pytest.approx(0.06 / 200)


def test_options_reach_the_design(nominal):
    """Every option of make_adaptive_computed_torque reaches its design: another rate, Q,
    no bounds, no acceleration filter, a warm start; the name; P solves eq. 3.14 for Q."""
    a = nominal.bps()
    Q = np.diag([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]) + 0.1 * (np.ones((6, 6)) - np.eye(6))
    law = make_adaptive_computed_torque(model_params=nominal, period=2e-3, kp=KP, kd=KD,
                                        adaptation_rate=50.0, Q=Q, bounds=None,
                                        accel_filter_hz=None, initial_estimate=0.5 * a,
                                        name="act")
    d = law.design
    assert law.get_name() == "act"
    np.testing.assert_allclose(d.gamma_inv, 50.0 * a**2, rtol=1e-12)
    np.testing.assert_allclose(d.Q, Q)
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-np.diag(KP), -np.diag(KD)]])
    np.testing.assert_allclose(A.T @ d.P + d.P @ A, -Q, atol=1e-9)
    np.testing.assert_allclose(d.P, d.P.T, atol=0)
    assert d.bounds is None and d.accel_alpha == 0.0 and d.period == 2e-3
    np.testing.assert_allclose(d.a0, 0.5 * a)
    ctx = law.CreateDefaultContext()
    np.testing.assert_allclose(law.GetOutputPort("bps_estimate").Eval(ctx), 0.5 * a)
    default = make_adaptive_computed_torque(model_params=nominal, period=1e-3, kp=KP, kd=KD)
    assert default.get_name() == "decoupler"
    np.testing.assert_allclose(default.design.gamma_inv, 200.0 * a**2, rtol=1e-12)
    assert default.design.accel_alpha == pytest.approx(math.exp(-2 * math.pi * 50 * 1e-3))
    d = craig_design(model_params=nominal, period=1e-3, kp=KP, kd=KD, accel_filter_hz=100.0,
                     initial_estimate=1.1 * a)
    assert d.accel_alpha == pytest.approx(math.exp(-2 * math.pi * 0.1), rel=1e-12)
    np.testing.assert_allclose(d.a0, 1.1 * a)


def test_design_checks_name_the_value(nominal):
    kw = dict(model_params=nominal, period=1e-3, kp=KP, kd=KD)
    for Q in (np.eye(5), np.eye(6) + np.triu(np.ones((6, 6)), 1), np.diag([1.0] * 5 + [0.0])):
        with pytest.raises(ValueError, match=r"^Q must be a symmetric positive definite 6 x 6"):
            craig_design(Q=Q, **kw)
    for fc in (0.0, 500.0, -1.0, np.nan):
        with pytest.raises(ValueError, match=r"^accel_filter_hz must lie in \(0, 500\) Hz "
                                             r"\(Nyquist\)"):
            craig_design(accel_filter_hz=fc, **kw)
    assert craig_design(accel_filter_hz=499.0, **kw).accel_alpha > 0
    assert craig_design(accel_filter_hz=0.5, **kw).accel_alpha == pytest.approx(
        math.exp(-math.pi * 1e-3), rel=1e-12)                     # below 1 Hz is valid
    with pytest.raises(ValueError, match=r"^kp must be positive"):
        craig_design(**(kw | {"kp": [1.0, 0.0, 1.0]}))
    with pytest.raises(ValueError, match=r"^kd must be positive"):
        craig_design(**(kw | {"kd": [1.0, 1.0, -1.0]}))
    with pytest.raises(ValueError, match=r"^the initial estimate a = .* lies outside the "
                                         r"projection bounds"):
        craig_design(initial_estimate=2.0 * nominal.bps(), **kw)
    # no bounds: any finite estimate is accepted
    assert craig_design(initial_estimate=2.0 * nominal.bps(), bounds=None, **kw).bounds is None
