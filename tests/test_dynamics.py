"""Analytic BPS model: regressor identity, symmetry, energy, batching, scalar types."""

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, InitializeAutoDiff

from scara_drake import dynamics


def test_regressor_times_bps_equals_m_qdd_plus_h(nominal, rng):
    for params in (nominal, nominal.perturbed(0.1, rng.choice([-1.0, 1.0], 9)),
                   nominal.with_payload(0.3, 0.2)):
        a = params.bps()
        q = rng.uniform(-6, 6, (50, 3))
        qd = rng.uniform(-10, 10, (50, 3))
        qdd = rng.uniform(-20, 20, (50, 3))
        lhs = dynamics.regressor(q, qd, qdd) @ a
        M = dynamics.mass_matrix(q, a)
        rhs = np.einsum("nij,nj->ni", M, qdd) + dynamics.bias(q, qd, a)
        np.testing.assert_allclose(lhs, rhs, rtol=1e-12, atol=1e-12)


def test_mass_matrix_symmetric_positive_definite(nominal, rng):
    M = dynamics.mass_matrix(rng.uniform(-6, 6, (200, 3)), nominal.bps())
    np.testing.assert_allclose(M, np.swapaxes(M, -1, -2))
    assert np.all(np.linalg.eigvalsh(M) > 0)


def test_diagonal_inertias_eq_2_6_extremes(nominal):
    a = nominal.bps()
    folded = dynamics.mass_matrix([0, 0, 0], a)
    extended = dynamics.mass_matrix([np.pi] * 3, a)
    # eq. 2.7: I22 = a5 - 2 a4 + a6 at t3 = 0, a5 + 2 a4 + a6 at t3 = pi
    assert folded[1, 1] == pytest.approx(a[4] - 2 * a[3] + a[5])
    assert extended[1, 1] == pytest.approx(a[4] + 2 * a[3] + a[5])
    # I11 = a1 + a6 + a5 + 2 a2 + 2 a3 + 2 a4 extended, -2a2 + 2a3 - 2a4 folded (eq. 2.7)
    assert extended[0, 0] == pytest.approx(a[0] + a[5] + a[4] + 2 * a[1] + 2 * a[2] + 2 * a[3])
    assert folded[0, 0] == pytest.approx(a[0] + a[5] + a[4] - 2 * a[1] + 2 * a[2] - 2 * a[3])


def test_bias_is_power_neutral(nominal, rng):
    """qd^T (Mdot/2 qd - h) = 0: the Coriolis/centrifugal forces do no work."""
    a = nominal.bps()
    for _ in range(20):
        q, qd = rng.uniform(-6, 6, 3), rng.uniform(-5, 5, 3)
        eps = 1e-6
        Mdot = (dynamics.mass_matrix(q + eps * qd, a) - dynamics.mass_matrix(q - eps * qd, a)) / (
            2 * eps)
        power = qd @ (0.5 * Mdot @ qd - dynamics.bias(q, qd, a))
        assert abs(power) < 1e-7 * (1 + np.abs(qd).max() ** 3)


def test_energy_conserved_in_free_motion(nominal):
    """Integrate M qdd + h = 0 and check kinetic energy stays constant."""
    from scipy.integrate import solve_ivp

    a = nominal.bps()

    def f(_, x):
        return np.r_[x[3:], dynamics.forward_dynamics(x[:3], x[3:], np.zeros(3), a)]

    x0 = np.array([0.2, 1.0, -0.5, 3.0, -2.0, 4.0])
    sol = solve_ivp(f, (0, 1.0), x0, rtol=1e-11, atol=1e-12)
    E = [0.5 * x[3:] @ dynamics.mass_matrix(x[:3], a) @ x[3:] for x in sol.y.T]
    assert np.ptp(E) < 1e-7 * E[0]


def test_shapes_and_bad_input(nominal):
    a = nominal.bps()
    assert dynamics.mass_matrix(np.zeros(3), a).shape == (3, 3)
    assert dynamics.mass_matrix(np.zeros((4, 5, 3)), a).shape == (4, 5, 3, 3)
    assert dynamics.regressor(np.zeros(3), np.zeros(3), np.zeros(3)).shape == (3, 6)
    with pytest.raises(ValueError, match="q must have shape"):
        dynamics.mass_matrix(np.zeros(4), a)
    with pytest.raises(ValueError, match="qd must be finite"):
        dynamics.bias(np.zeros(3), [np.nan, 0, 0], a)
    with pytest.raises(ValueError, match="a "):
        dynamics.mass_matrix(np.zeros(3), a[:5])
    with pytest.raises(ValueError, match="shape"):
        dynamics.mass_matrix(np.zeros(3), np.ones((2, 6)))       # one model per call
    with pytest.raises(ValueError, match="finite"):
        dynamics.bias(np.zeros(3), np.zeros(3), [np.nan] + [1.0] * 5)
    # ScaraParameters accepted in place of a
    np.testing.assert_allclose(dynamics.mass_matrix(np.ones(3), nominal),
                               dynamics.mass_matrix(np.ones(3), a))


def test_autodiff_derivative_of_mass_matrix(nominal):
    a = nominal.bps()
    q0 = np.array([0.3, 1.1, -0.7])
    q_ad = InitializeAutoDiff(q0).flatten()
    M_ad = dynamics.mass_matrix(q_ad, a)
    assert isinstance(M_ad[0, 0], AutoDiffXd)
    dM = ExtractGradient(M_ad[0, 0:1])[0]
    # d I11 / d q2 = 2 a2 sin q2 - 2 a3 sin(q2+q3)
    assert dM[1] == pytest.approx(2 * a[1] * np.sin(q0[1]) - 2 * a[2] * np.sin(q0[1] + q0[2]))
