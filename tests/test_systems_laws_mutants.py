"""Tests for the surviving mutants of scara_drake/systems/_laws.py (issue 14, docs/mutation.md).

Each asserts a value derived independently (a hand computation, an analytic formula, a
physical law). They live apart from the module's main test file so that mutmut re-tests
only the survivors when tests are added here: editing a test file resets every verdict of
the functions its tests cover (a full re-run of the module).
"""

from __future__ import annotations

import numpy as np
import pytest

from scara_drake import dynamics
from scara_drake.systems._laws import (
    BpsBounds,
    _inertia_basis,
    _positive_definite,
    adaptation_setup,
    as_estimate,
    as_model_params,
    positive_vector,
    solve3,
)


def test_positive_vector_values_and_messages():
    """A scalar is repeated n times, a sequence kept; each failure names the value first
    (the caller's name is the first word of the message)."""
    np.testing.assert_array_equal(positive_vector("kp", 2.5), [2.5, 2.5, 2.5])
    np.testing.assert_array_equal(positive_vector("g", 1, n=6), np.ones(6))
    np.testing.assert_array_equal(positive_vector("kp", [1, 2, 3]), [1.0, 2.0, 3.0])
    assert positive_vector("kp", [1, 2, 3]).dtype == np.float64
    with pytest.raises(ValueError, match=r"^kp must be a positive number or 3 of them, got 'a'"):
        positive_vector("kp", "a")
    with pytest.raises(ValueError, match=r"^kp must be a positive number or 3 of them"):
        positive_vector("kp", [1.0, "x", 2.0])
    with pytest.raises(ValueError, match=r"^kd must be a finite scalar or 3 values"):
        positive_vector("kd", [1.0, 2.0])
    with pytest.raises(ValueError, match=r"^kd must be a finite scalar or 3 values"):
        positive_vector("kd", [1.0, np.nan, 2.0])
    with pytest.raises(ValueError, match=r"^kd must be a finite scalar or 6 values"):
        positive_vector("kd", [1.0, 2.0, 3.0], n=6)
    with pytest.raises(ValueError, match=r"^Lambda must be positive \(a non-positive gain "
                                         r"does not stabilise\), got \[1.0, 0.0, 1.0\]"):
        positive_vector("Lambda", [1.0, 0.0, 1.0])
    with pytest.raises(ValueError, match=r"^Lambda must be positive"):
        positive_vector("Lambda", -1e-300)


def test_model_params_and_estimates(nominal):
    assert as_model_params(None) == nominal
    other = nominal.perturbed(0.07, np.ones(9))
    assert as_model_params(other) is other
    with pytest.raises(ValueError, match=r"^model_params must be a ScaraParameters, got str"):
        as_model_params("nominal")
    np.testing.assert_array_equal(as_estimate([1, 2, 3, 4, 5, 6]), np.arange(1.0, 7.0))
    assert as_estimate([1, 2, 3, 4, 5, 6]).dtype == np.float64
    for bad in ([1.0] * 5, [1.0] * 5 + [np.inf]):
        with pytest.raises(ValueError, match=r"^initial_estimate must be 6 finite numbers"):
            as_estimate(bad)


def test_solve3_adjugate_equals_lu(rng):
    """The adjugate route (object arrays: AutoDiff, Expression) gives M^-1 B as LU does, for
    a general (non-symmetric) M and both a vector and a matrix B."""
    for _ in range(5):
        M = rng.normal(size=(3, 3)) + 3 * np.eye(3)
        for B in (rng.normal(size=3), rng.normal(size=(3, 6))):
            exact = np.linalg.solve(M, B)
            np.testing.assert_allclose(solve3(M, B), exact, rtol=1e-12, atol=1e-14)
            got = solve3(M.astype(object), B.astype(object))
            assert got.dtype == object
            np.testing.assert_allclose(got.astype(float), exact, rtol=1e-10, atol=1e-13)
            got = solve3(M.astype(object), B)            # only one object array: adjugate
            np.testing.assert_allclose(got.astype(float), exact, rtol=1e-10, atol=1e-13)


def test_sylvester_criterion_against_eigenvalues(rng):
    """_positive_definite(A) iff the smallest eigenvalue is positive: random symmetric
    matrices of both kinds, and each leading minor exactly zero (semi-definite: False)."""
    for _ in range(200):
        X = rng.normal(size=(3, 3))
        A = X @ X.T - rng.uniform(0, 2) * np.eye(3)
        assert _positive_definite(A) == (np.linalg.eigvalsh(A)[0] > 0)
    assert _positive_definite(np.diag([1.0, 2.0, 3.0]))
    assert not _positive_definite(np.diag([0.0, 2.0, 3.0]))               # a = 0
    assert not _positive_definite(np.array([[1.0, 1, 0], [1, 1, 0], [0, 0, 1]]))  # ad - b^2 = 0
    assert not _positive_definite(np.diag([1.0, 1.0, 0.0]))               # det = 0
    # positive first two minors, negative determinant through the off-diagonal c, e terms
    A = np.array([[1.0, 0.0, 0.9], [0.0, 1.0, 0.9], [0.9, 0.9, 1.0]])
    assert np.linalg.eigvalsh(A)[0] < 0 and not _positive_definite(A)


def test_inertia_basis_spans_the_mass_matrix(nominal, rng):
    """M is linear in a: M(q; a) = sum_k a_k Y_k(q) for any a, Y_k = M(q; e_k)."""
    q = rng.uniform(-np.pi, np.pi, 3)
    Y = _inertia_basis(q)
    assert Y.shape == (6, 3, 3)
    for a in (nominal.bps(), rng.uniform(0.01, 1.0, 6)):
        np.testing.assert_allclose(np.einsum("k,kij->ij", a, Y), dynamics.mass_matrix(q, a),
                                   rtol=1e-12, atol=1e-15)


def test_bounds_around_the_model_by_hand(nominal):
    """lower = (1 - r) a, upper = (1 + r) a + mp da with the payload terms of eqs. G.1-G.3,
    da = [R1^2, R1 R2, Lp R1, Lp R2, R2^2, Lp^2] (Lp = R3 by default)."""
    a, R1, R2, R3 = nominal.bps(), nominal.R1, nominal.R2, nominal.R3

    def da(lp):
        return np.array([R1 * R1, R1 * R2, lp * R1, lp * R2, R2 * R2, lp * lp])

    box = BpsBounds.around(nominal)
    np.testing.assert_allclose(box.lower, 0.7 * a, rtol=1e-12)
    np.testing.assert_allclose(box.upper, 1.3 * a + 1.0 * da(R3), rtol=1e-9)
    assert box.min_eigenvalue == 4e-3
    box = BpsBounds.around(nominal, relative=0.1, payload_kg=2.0, payload_distance=0.05,
                           min_eigenvalue=1e-3)
    np.testing.assert_allclose(box.lower, 0.9 * a, rtol=1e-12)
    np.testing.assert_allclose(box.upper, 1.1 * a + 2.0 * da(0.05), rtol=1e-9)
    assert box.min_eigenvalue == 1e-3
    for rel in (0.0, 1.0, np.nan):
        with pytest.raises(ValueError, match=r"^relative must lie in \(0, 1\)"):
            BpsBounds.around(nominal, relative=rel)


def test_bounds_checks_and_inclusive_box():
    """Bounds are stored as float tuples; lower = upper is a valid (degenerate) box and
    both ends are inside it; the checks name what is wrong."""
    box = BpsBounds([1, 2, 3, 4, 5, 6], (1, 2, 3, 4, 5, 6), 1)
    assert box.lower == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0) and isinstance(box.lower[0], float)
    assert box.upper == box.lower and isinstance(box.upper[0], float)
    assert box.min_eigenvalue == 1.0
    assert isinstance(box.min_eigenvalue, float)
    assert box.contains(np.arange(1.0, 7.0))
    assert not box.contains(np.arange(1.0, 7.0) - [0, 0, 0, 0, 0, 1e-9])
    assert not box.contains(np.arange(1.0, 7.0) + [1e-9, 0, 0, 0, 0, 0])
    six = (1.0,) * 6
    with pytest.raises(ValueError, match=r"^BpsBounds: lower and upper must be 6 finite"):
        BpsBounds((1.0,) * 5, six)
    with pytest.raises(ValueError, match=r"^BpsBounds: lower and upper must be 6 finite"):
        BpsBounds(six, (1.0,) * 7)
    with pytest.raises(ValueError, match=r"^BpsBounds: lower and upper must be 6 finite"):
        BpsBounds((np.nan,) + six[1:], six)
    with pytest.raises(ValueError, match=r"^BpsBounds: lower and upper must be 6 finite"):
        BpsBounds(six, (np.inf,) + six[1:])
    with pytest.raises(ValueError, match=r"^BpsBounds: need 0 < lower <= upper"):
        BpsBounds((0.0,) + six[1:], six)
    with pytest.raises(ValueError, match=r"^BpsBounds: need 0 < lower <= upper"):
        BpsBounds(six, (0.5,) + six[1:])
    for eig in (0.0, -1.0, np.nan, np.inf):
        with pytest.raises(ValueError, match=r"^BpsBounds.min_eigenvalue must be positive"):
            BpsBounds(six, six, eig)


def test_adaptation_setup_choices(nominal):
    """"default" is BpsBounds.around(model), None no projection, a BpsBounds itself; the
    rate must be positive and finite."""
    rate, box = adaptation_setup(nominal, 200, "default")
    assert rate == 200.0 and isinstance(rate, float)
    assert box == BpsBounds.around(nominal)
    assert adaptation_setup(nominal, 1.0, None) == (1.0, None)
    mine = BpsBounds((1.0,) * 6, (2.0,) * 6)
    assert adaptation_setup(nominal, 1.0, mine)[1] is mine
    for bad in (0.0, -1.0, np.inf, np.nan):
        with pytest.raises(ValueError, match=r"^adaptation_rate must be positive"):
            adaptation_setup(nominal, bad, None)
    for bad in ("around", 3.0):
        with pytest.raises(ValueError, match=r"^bounds must be a BpsBounds, None or 'default'"):
            adaptation_setup(nominal, 1.0, bad)


def test_projection_onto_the_eigenvalue_floor_by_hand(nominal, rng):
    """In a box too wide to bind, an estimate whose M(q; a) has lambda_min below the floor
    is moved in the Gamma metric onto the half-space v^T M(q; a) v >= 1.001 floor of the
    weakest direction v (M is linear in a): afterwards floor <= lambda_min <= v^T M v =
    1.001 floor (Rayleigh). An estimate that meets the floor is left alone."""
    a0 = nominal.bps()
    box = BpsBounds(tuple(1e-6 * a0), tuple(1e3 * a0), min_eigenvalue=4e-3)
    gamma = a0**2
    moved = 0
    for _ in range(60):
        q = rng.uniform(-np.pi, np.pi, 3)
        a = a0 * rng.uniform(0.05, 1.0, 6)
        lam = np.linalg.eigvalsh(dynamics.mass_matrix(q, a))[0]
        p = box.project(a, q, gamma)
        lam_p = np.linalg.eigvalsh(dynamics.mass_matrix(q, p))[0]
        if lam >= 4e-3:
            np.testing.assert_array_equal(p, a)
            continue
        moved += 1
        assert 4e-3 - 1e-12 <= lam_p <= 1.001 * 4e-3 + 1e-12, (lam, lam_p)
    assert moved > 10
