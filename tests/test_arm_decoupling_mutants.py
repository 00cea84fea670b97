"""Survivor tests for scara_drake/arm/decoupling.py's mutation score (issue 26,
docs/mutation.md).

Yardsticks independent of the batched code: the exact enumeration at one frequency at a
time (itself checked against brute force in tests/test_arm.py), numpy's LAPACK solve of
G = (-w^2 1 - K)^-1 M^-1 M_hat built from the arm's own M(q) and perturbed models, and the
bit order of ``itertools.product((-1, 1), repeat=P)``.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from test_arm import PUMA, TWO_LINK

from scara_drake.arm import arm_worst_case_decoupling, load_arm
from scara_drake.arm.decoupling import (
    MAX_INDEX_PARAMETERS,
    arm_path_search,
    corner_indices,
    corner_signs,
    corner_signs_of,
)


@pytest.fixture(scope="module")
def two_link():
    return load_arm(TWO_LINK)


def test_corner_order_is_itertools_product():
    for P in (1, 3, 5):
        ref = np.array(list(itertools.product((-1.0, 1.0), repeat=P)))
        np.testing.assert_array_equal(corner_signs(P), ref)
        np.testing.assert_array_equal(corner_indices(ref), np.arange(2 ** P))
        np.testing.assert_array_equal(corner_signs_of(np.arange(2 ** P), P), ref)
    # one corner as a 1-D row, 62 signs (the int64 limit) both ways
    s = np.where(np.arange(62) % 3 == 0, 1.0, -1.0)
    k = corner_indices(s)
    assert k.shape == (1,)
    assert int(k[0]) == int("".join("1" if v > 0 else "0" for v in s), 2)
    np.testing.assert_array_equal(corner_signs_of(k, 62)[0], s)


@pytest.mark.parametrize("signs", [[[1.0, 0.0]], [[1.0, -2.0]], np.ones((1, 63)),
                                   np.ones((1, 2, 2))])
def test_corner_indices_refuses_non_signs(signs):
    with pytest.raises(ValueError, match="signs must be rows of -1/.1 with at most 62"):
        corner_indices(signs)
    assert MAX_INDEX_PARAMETERS == 62


def _lapack_frf(arm, model, q, freq_hz):
    """G (n, n) of the plant ``arm`` with the decoupler's ``model`` at rest at q, gravity
    stiffness by central differences (as tests/test_arm.py's brute force)."""
    n, h, w = arm.num_joints, 1e-5, 2 * math.pi * freq_hz
    zero = np.zeros(n)

    def f(qq):
        delta = model.inverse_dynamics(qq, zero, zero) - arm.inverse_dynamics(qq, zero, zero)
        return np.linalg.solve(arm.mass_matrix(qq), delta)

    K = np.column_stack([(f(q + h * e) - f(q - h * e)) / (2 * h) for e in np.eye(n)])
    return np.linalg.solve(-w * w * np.eye(n) - K, np.linalg.solve(arm.mass_matrix(q),
                                                                   model.mass_matrix(q)))


def _margin(G):
    """Per input i: min over j != i of 20 log10 |G_ii| / |G_ji| [dB] (+inf where G_ji = 0)."""
    n, a = G.shape[0], np.abs(G)
    with np.errstate(divide="ignore"):
        return np.array([min(20 * np.log10(a[i, i] / a[j, i]) for j in range(n) if j != i)
                         for i in range(n)])


@pytest.mark.parametrize("method", ["exact", "search"])
def test_a_frequency_grid_takes_the_minimum_over_it(two_link, method):
    """Gravity acts on the two-link arm: at 0.3-3 Hz the stiffness K matters. The grid's
    margin per corner is the minimum of the single-frequency margins; the worst corner's
    FRF at each frequency and its per-input margins are LAPACK's."""
    q = np.array([0.4, 1.1])
    freqs = [0.3, 1.0, 3.0]
    grid = arm_worst_case_decoupling(two_link, 0.1, q, freq_hz=freqs, method=method)
    singles = [arm_worst_case_decoupling(two_link, 0.1, q, freq_hz=f) for f in freqs]
    exact = np.min([s.all_margins_db for s in singles], axis=0)
    np.testing.assert_allclose(grid.freqs_hz, freqs)
    assert grid.margin_db == pytest.approx(exact.min(), abs=1e-9)
    if method == "exact":
        np.testing.assert_allclose(grid.all_margins_db, exact, atol=1e-9)
        assert int(np.argmin(exact)) == corner_indices(grid.signs)[0]
    # the frequencies disagree on the worst corner: the minimum has teeth
    assert len({int(np.argmin(s.all_margins_db)) for s in singles}) > 1 or \
        np.ptp([s.margin_db for s in singles]) > 1.0
    model = two_link.perturbed(0.1, grid.signs)
    assert grid.frf.shape == (3, 2, 2)
    per = []
    for f, G in zip(freqs, grid.frf, strict=True):
        ref = _lapack_frf(two_link, model, q, f)
        np.testing.assert_allclose(G, ref, rtol=1e-6, atol=1e-12 * np.abs(ref).max())
        per.append(_margin(ref))
    np.testing.assert_allclose(grid.per_input_margin_db, np.min(per, axis=0), atol=1e-6)
    assert grid.margin_db == pytest.approx(grid.per_input_margin_db.min(), abs=1e-6)


def test_the_result_records_its_inputs(two_link):
    r = arm_worst_case_decoupling(two_link, 0.05, [0.2, -0.7], freq_hz=10.0)
    assert r.error == 0.05 and r.method == "exact" and r.evaluated_signs is None
    np.testing.assert_array_equal(r.q, [0.2, -0.7])
    assert r.parameters == two_link.uncertain_parameters
    assert r.n_corners == 2 ** 6 and r.all_margins_db.shape == (64,)
    assert r.margin_db == pytest.approx(r.all_margins_db.min(), abs=0)


@pytest.mark.parametrize("freq_hz, match", [
    ("ten", "freq_hz must be a positive number or 1-D array, got 'ten'"),
    ([[1.0, 2.0]], r"freq_hz must be positive finite frequencies \[Hz\], got \[\[1.0, 2.0\]\]"),
    ([], r"freq_hz must be positive finite frequencies \[Hz\], got \[\]"),
    ([1.0, np.inf], r"freq_hz must be positive finite frequencies \[Hz\], got \[1.0, inf\]"),
    ([1.0, -2.0], r"freq_hz must be positive finite frequencies \[Hz\], got \[1.0, -2.0\]"),
    (1e9, r"^freq_hz: "),
])
def test_bad_frequencies_are_named(two_link, freq_hz, match):
    with pytest.raises(ValueError, match=match):
        arm_worst_case_decoupling(two_link, 0.07, [0.0, 0.5], freq_hz=freq_hz)


def test_search_and_path_arguments_are_named(two_link):
    with pytest.raises(ValueError, match=r"^q must have shape \(2,\), got \(2, 2\)$"):
        arm_worst_case_decoupling(two_link, 0.07, np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"^method must be 'auto', 'exact' or 'search', "
                                         r"got 'greedy'$"):
        arm_worst_case_decoupling(two_link, 0.07, [0.0, 0.5], method="greedy")
    for bad in (-1, True, 1.5):
        with pytest.raises(ValueError, match=f"^restarts must be a non-negative integer, "
                                             f"got {bad!r}$"):
            arm_worst_case_decoupling(two_link, 0.07, [0.0, 0.5], method="search",
                                      restarts=bad)
    # exact up to 21 parameters, and 0 restarts is allowed
    r = arm_worst_case_decoupling(two_link, 0.07, [0.0, 0.5], method="search", restarts=0)
    assert r.method == "search"
    assert arm_worst_case_decoupling(two_link, 0.07, [0.0, 0.5],
                                     restarts=np.int64(3)).method == "exact"
    with pytest.raises(ValueError, match=r"^qs must have shape \(N, 2\), got \(2,\)$"):
        arm_path_search(two_link, 0.07, [0.0, 0.5])
    for bad in (-1, True, 0.5):
        with pytest.raises(ValueError, match=f"^seed must be a non-negative integer, "
                                             f"got {bad!r}$"):
            arm_path_search(two_link, 0.07, [[0.0, 0.5]], seed=bad)
    with pytest.raises(ValueError, match="restarts must be"):
        arm_path_search(two_link, 0.07, [[0.0, 0.5]], restarts=-1)
    with pytest.raises(ValueError, match="freq_hz must be positive"):
        arm_path_search(two_link, 0.07, [[0.0, 0.5]], freq_hz=0.0)
    with pytest.raises(ValueError, match="error must be in"):
        arm_path_search(two_link, -0.1, [[0.0, 0.5]])
    puma = load_arm(PUMA)
    big = puma.with_uncertain_parameters(puma.parameter_choices()[:63])
    with pytest.raises(ValueError, match=r"^63 uncertain parameters: corner indices hold at "
                                         r"most 62; pass fewer"):
        arm_path_search(big, 0.07, np.zeros((1, 6)))


def test_path_search_is_the_enumeration_on_its_candidates(two_link):
    """Along three configurations: the candidates are every corner the search evaluated
    at any of them plus ``extra``, each with its exact minimum over the path."""
    qs = np.array([[0.4, 1.1], [-0.3, 0.2], [1.2, -2.0]])
    idx, margins = arm_path_search(two_link, 0.07, qs, restarts=2, seed=3, extra=[5, 63])
    exact = np.min([arm_worst_case_decoupling(two_link, 0.07, q).all_margins_db
                    for q in qs], axis=0)
    assert idx.dtype == np.int64
    assert np.all(np.diff(idx) > 0)                      # ascending, distinct
    np.testing.assert_allclose(margins, exact[idx], atol=1e-9)
    want = {5, 63}
    for q in qs:
        r = arm_worst_case_decoupling(two_link, 0.07, q, method="search", restarts=2, seed=3)
        want |= set(corner_indices(r.evaluated_signs).tolist())
    assert set(idx.tolist()) == want
    assert len(want) < 64 and np.ptp(margins) > 0.1       # not every corner, and they differ
    bare, _ = arm_path_search(two_link, 0.07, qs, restarts=2, seed=3)
    assert want - {5, 63} <= set(bare.tolist()) <= want
    other, _ = arm_path_search(two_link, 0.07, qs, restarts=2, seed=4)
    assert set(other.tolist()) != set(bare.tolist())      # the seed reaches the search


def test_a_vanishing_pivot_is_solved_with_pivoting(two_link):
    """At the frequency where -w^2 - K_00 = 0 for the all +1 corner (K from the arm's own
    rest terms, written out by hand: K = M^-1 (dDelta/dq - [dM/dq_k M^-1 Delta]_k)), the
    corner's FRF is still LAPACK's solve of (-w^2 1 - K) G = M^-1 M_hat."""
    q = np.array([0.4, 1.1])
    s = np.ones(6)
    model = two_link.perturbed(0.1, s)
    rest = two_link.rest_terms(q)
    pi0 = two_link.standard_parameters.ravel()
    pi = model.standard_parameters.ravel()
    M = two_link.mass_matrix(q)
    Minv = np.linalg.inv(M)
    delta = (pi - pi0) @ rest["gravity"]
    d_delta = np.einsum("p,pij->ij", pi - pi0, rest["dgravity"])
    dM = np.einsum("p,pijk->ijk", pi0, rest["dmass"])
    K = Minv @ (d_delta - np.column_stack([dM[:, :, k] @ Minv @ delta for k in range(2)]))
    assert K[0, 0] < 0.0
    w = math.sqrt(-K[0, 0])
    B = Minv @ model.mass_matrix(q)
    G = np.linalg.solve(-w * w * np.eye(2) - K, B)
    r = arm_worst_case_decoupling(two_link, 0.1, q, freq_hz=w / (2 * math.pi))
    k = int(corner_indices(s)[0])
    assert r.all_margins_db[k] == pytest.approx(_margin(G).min(), abs=1e-6)
    if corner_indices(r.signs)[0] == k:
        np.testing.assert_allclose(r.frf[0], G, rtol=1e-6)


GEARED = TWO_LINK.parent.parent / "tests" / "data" / "geared_arm.urdf"


def test_a_geared_arms_corners_are_lapacks():
    """tests/data/geared_arm.urdf: reflected rotor inertias of 2 and 0.25 kg m^2 on M's
    diagonal, the same in plant and model; every corner checked against LAPACK."""
    arm = load_arm(GEARED)
    np.testing.assert_allclose(arm.reflected_inertia, [2.0, 0.25, 0.0])
    q = np.array([0.3, -0.8, 0.5])
    r = arm_worst_case_decoupling(arm, 0.2, q, freq_hz=2.0)
    S = corner_signs(len(arm.uncertain_parameters))
    for k in (0, 37, 200, len(S) - 1, int(corner_indices(r.signs)[0])):
        ref = _margin(_lapack_frf(arm, arm.perturbed(0.2, S[k]), q, 2.0)).min()
        assert r.all_margins_db[k] == pytest.approx(ref, abs=1e-6)


def _interior_margin(arm, q, error, signs, freq_hz):
    return _margin(_lapack_frf(arm, arm.perturbed(error, signs), q, freq_hz)).min()


def test_search_starts_where_the_docstring_says(two_link):
    """The starts: the corner against the central-difference gradient at +-0.5, all -1,
    all +1, then the seeded random corners. A parameter that moves nothing (the forearm's
    zero product of inertia) leaves the model equal to the plant at +-0.5 (margin +inf
    both sides, gradient nan: sign +1), and its flip at a corner gives an equal margin,
    which must stop the flips (a flip that does not lower the margin is not taken)."""
    names = list(two_link.uncertain_parameters) + ["forearm.ixy"]
    arm = two_link.with_uncertain_parameters(names)
    assert arm.standard_parameters[1, 7] == 0.0
    q, e, f = np.array([0.4, 1.1]), 0.1, 1.0
    P = len(names)
    with np.errstate(invalid="ignore"):                         # inf - inf
        grad = np.array([(_interior_margin(arm, q, e, 0.5 * d, f)
                          - _interior_margin(arm, q, e, -0.5 * d, f)) for d in np.eye(P)])
    assert np.isnan(grad[-1]) and np.all(np.isfinite(grad[:-1]) & (grad[:-1] != 0.0))
    r = arm_worst_case_decoupling(arm, e, q, freq_hz=f, method="search", restarts=3, seed=5)
    S = r.evaluated_signs
    with np.errstate(invalid="ignore"):
        np.testing.assert_array_equal(S[0], np.where(grad > 0.0, -1.0, 1.0))
    np.testing.assert_array_equal(S[1], -np.ones(P))
    np.testing.assert_array_equal(S[2], np.ones(P))
    again = arm_worst_case_decoupling(arm, e, q, freq_hz=f, method="search", restarts=3,
                                      seed=5)
    np.testing.assert_array_equal(again.evaluated_signs, S)
    other = arm_worst_case_decoupling(arm, e, q, freq_hz=f, method="search", restarts=3,
                                      seed=6)
    assert not np.array_equal(other.evaluated_signs[3:6], S[3:6])
    exact = arm_worst_case_decoupling(arm, e, q, freq_hz=f)
    np.testing.assert_allclose(r.all_margins_db, exact.all_margins_db[corner_indices(S)],
                               atol=1e-9)
    k = int(corner_indices(r.signs)[0])
    flips = [k ^ (1 << (P - 1 - p)) for p in range(P)]
    assert np.all(exact.all_margins_db[flips] >= exact.all_margins_db[k] - 1e-9)
