"""Tests of the batched solve of arm/decoupling.py written after its run of the 132 mutants
left unchecked (issue 26, docs/mutation.md), kept apart so that writing them reset no
verdict; checked against the survivors by hand.

``_solve_rows``' docstring: Gauss-Jordan without pivoting over a batch stored batch-last,
and a system whose pivot falls below 1e-8 of its diagonal's scale solved again by LAPACK
with pivoting. The yardstick is each system's inverse written out by hand (2 x 2).
"""

from __future__ import annotations

import warnings

import numpy as np

from scara_drake.arm.decoupling import _solve_rows


def _inverse_2x2(a: np.ndarray) -> np.ndarray:
    det = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    return np.array([[a[1, 1], -a[0, 1]], [-a[1, 0], a[0, 0]]]) / det


def _batch(*systems: np.ndarray) -> np.ndarray:
    return np.stack(systems, axis=-1)                              # (n, n, K)


def test_a_zero_pivot_is_solved_by_lapack_quietly():
    """An exactly zero first pivot: no divide-by-zero or invalid-value warning reaches the
    user, and the system gets its exact solution beside a regular one."""
    singular_pivot = np.array([[0.0, 2.0], [3.0, 4.0]])
    regular = np.array([[5.0, 1.0], [1.0, 3.0]])
    B = np.array([[1.0, 2.0], [-1.0, 0.5]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        X = _solve_rows(_batch(singular_pivot, regular), _batch(B, B))
    for k, a in enumerate((singular_pivot, regular)):
        np.testing.assert_allclose(X[..., k], _inverse_2x2(a) @ B, rtol=1e-14)


def test_a_pivot_below_1e_8_of_a_large_diagonal_goes_to_lapack():
    """Pivot 1e-11 beside a diagonal entry of 5e3: below 1e-8 * 5e3, so solved with
    pivoting; Gauss-Jordan without it would lose A[1, 1] against 5e3^2 / 1e-11."""
    a = np.array([[1e-11, 5e3], [5e3, 4e3]])
    B = np.eye(2)
    X = _solve_rows(_batch(a), _batch(B))
    np.testing.assert_allclose(X[..., 0], _inverse_2x2(a), rtol=1e-12)
