"""Minimal realisations: remove the states an input cannot reach or an output cannot see.

A sub-channel of a MIMO model keeps every state of the whole: one joint's open loop
``-(C P)[j, j]`` of the servo (report section 4.2) still carries the other joints' double
integrators, delay states and flexible modes, poles at z = 1 and on the unit circle that the
channel's zeros cancel exactly. python-control then reports closed-loop poles on the unit
circle and a 0 deg phase margin for a stable loop with 73.6 deg. The Kalman decomposition
removes them without touching the transfer function:

* structurally (:func:`structural_states`): states no input reaches, or from which no
  output is reached, through the non-zero entries of A, B, C. Exact whatever the values,
  and the kept states keep their coordinates (the servo loops need nothing more);
* numerically, on what is left: the controllable subspace by the orthogonal staircase
  (Varga 1981, "Numerically stable algorithm for standard controllability form
  determination", Electronics Letters 17(2); SLICOT TB01PD), an orthonormal basis of
  span [B, A B, A^2 B, ...] grown block by block, each new block the part of A times the
  last block orthogonal to the basis so far, its rank decided by an SVD; the same on the
  dual (A^T, C^T) for the observable part; then the observable part of the controllable
  subspace (:func:`minimal_states`).

The staircase runs on A - (trace A / n) I (the same subspaces; a fast-sampled model has
all its eigenvalues near z = 1, where A v is nearly v) after a diagonal balancing of A
(:func:`scipy.linalg.matrix_balance`, exact powers of 2). Its tolerance is relative: a
direction counts when its singular value exceeds ``rtol`` times the norm of the matrix it
came from (B, or the shifted A). The default ``rtol = 1e-9`` sits between rounding (the
removed directions of the servo loops: about 1e-16) and their weakest genuine direction
(about 1e-3).

python-control's ``minreal`` needs slycot (a Fortran build); this stays in numpy/scipy.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["DEFAULT_RTOL", "controllable_basis", "minimal_states", "structural_states"]

#: Relative rank tolerance of the staircase (see the module docstring).
DEFAULT_RTOL = 1e-9


def _check_rtol(rtol: float) -> float:
    r = float(rtol) if isinstance(rtol, int | float | np.floating) and \
        not isinstance(rtol, bool) else math.nan
    if not (math.isfinite(r) and 0.0 <= r < 1.0):
        raise ValueError(f"rtol must be a number in [0, 1), got {rtol!r}")
    return r


def _new_directions(W: np.ndarray, tol: float) -> np.ndarray:
    """Orthonormal basis of the columns of W whose singular values exceed tol."""
    if W.size == 0:
        return np.zeros((W.shape[0], 0))
    U, s, _ = np.linalg.svd(W, full_matrices=False)
    return U[:, : int(np.sum(s > tol))]


def controllable_basis(A: np.ndarray, B: np.ndarray, *, rtol: float = DEFAULT_RTOL
                       ) -> np.ndarray:
    """Orthonormal basis (n, nc) of the controllable subspace of (A, B) (orthogonal staircase).

    A direction is kept when its singular value exceeds ``rtol * ||B||`` (the first block)
    or ``rtol * ||A||`` (each later block, the part of A V_k orthogonal to the basis so far).
    """
    r = _check_rtol(rtol)
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n = A.shape[0]
    if n == 0:
        return np.zeros((0, 0))
    norm_b = np.linalg.norm(B, 2) if B.size else 0.0
    # span [B, A B, ...] = span [B, (A - s I) B, ...]: the shift s = trace(A) / n keeps
    # the steps well conditioned when the eigenvalues cluster (a fast-sampled discrete
    # model has them all near z = 1, where A v is nearly v)
    A = A - (np.trace(A) / n) * np.eye(n)
    norm_a = np.linalg.norm(A, 2)
    new = _new_directions(B, r * norm_b) if norm_b > 0 else np.zeros((n, 0))
    V = new
    while new.shape[1] and V.shape[1] < n:
        W = A @ new
        for _ in range(2):                        # project twice: orthogonal to rounding
            W = W - V @ (V.T @ W)
        new = _new_directions(W, r * norm_a)
        new = new[:, : n - V.shape[1]]
        V = np.hstack([V, new])
    return V


def _balanced(A: np.ndarray, B: np.ndarray, C: np.ndarray):
    """Diagonal state scaling d (powers of 2, exact) balancing A: returns (A, B, C) of
    x = diag(d) x_b."""
    import scipy.linalg
    if A.shape[0] == 0 or not np.any(A):
        return A, B, C
    _, (d, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    return A * (1.0 / d)[:, None] * d[None, :], B / d[:, None], C * d[None, :]


def structural_states(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Boolean mask of the states an input reaches and an output sees through non-zero
    entries (the graph of A, B, C): the others are exactly uncontrollable or unobservable,
    whatever the values, and dropping their rows and columns leaves the rest untouched."""
    def reached(M: np.ndarray, start: np.ndarray) -> np.ndarray:
        seen = start.copy()
        frontier = start
        while frontier.any():
            frontier = np.any(M[:, frontier] != 0.0, axis=1) & ~seen
            seen |= frontier
        return seen

    A = np.asarray(A, dtype=float)
    return reached(A, np.any(np.asarray(B) != 0.0, axis=1)) & \
        reached(A.T, np.any(np.asarray(C) != 0.0, axis=0))


def minimal_states(A: np.ndarray, B: np.ndarray, C: np.ndarray, *,
                   rtol: float = DEFAULT_RTOL) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C) without the uncontrollable and unobservable states (Kalman decomposition);
    D, the transfer function and the meaning of inputs and outputs are unchanged.

    First the structural pass (:func:`structural_states`: rows and columns dropped, the kept
    states keep their coordinates and values), then the numerical one on what is left:
    V_c, an orthonormal basis of the controllable subspace of (A, B), and V_o, one of the
    complement of the unobservable subspace N (the controllable subspace of (A^T, C^T)),
    both from the same coordinates. A state V_c x_c is unobservable when V_o^T V_c x_c = 0:
    with V_o^T V_c = U S W^T the observable part of the controllable states is spanned by
    the right singular vectors W_r of the singular values above ``rtol`` (cosines of
    principal angles; a zero one is a direction of N). In the orthonormal basis
    Q = V_c W_r the model is (Q^T A Q, Q^T B, C Q): the dropped directions are invariant
    under A (N) or never reached (outside V_c), so the transfer function is unchanged, to
    rounding (Q is orthogonal). When the numerical pass finds nothing more to remove, the
    structural result is returned as it is. ``rtol``: the relative rank tolerance of both
    staircases and of that cut (:data:`DEFAULT_RTOL`).
    """
    r = _check_rtol(rtol)
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    C = np.asarray(C, dtype=float)
    keep = structural_states(A, B, C)
    A0 = A[np.ix_(keep, keep)]
    B0, C0 = B[keep], C[:, keep]
    Ab, Bb, Cb = _balanced(A0, B0, C0)
    # a model whose time scales spread over many decades (a Pade delay beside a slow
    # plant) can push genuine directions below rtol: every cut is checked against the
    # transfer function and retried with a tighter tolerance, else nothing is cut
    for r_try in (r, r * 1e-3, r * 1e-6):
        Vc = controllable_basis(Ab, Bb, rtol=r_try)
        Vo = controllable_basis(Ab.T, Cb.T, rtol=r_try)
        if Vc.shape[1] == 0 or Vo.shape[1] == 0:
            Q = np.zeros((Ab.shape[0], 0))
        else:
            _, s, Wt = np.linalg.svd(Vo.T @ Vc, full_matrices=False)
            Q = Vc @ Wt[: int(np.sum(s > r_try))].T
        if Q.shape[1] == Ab.shape[0]:
            break
        reduced = (Q.T @ Ab @ Q, Q.T @ Bb, Cb @ Q)
        if _same_transfer((Ab, Bb, Cb), reduced):
            return reduced
    return A0, B0, C0


#: Relative mismatch of the transfer functions above which a cut removed genuine states.
_TRANSFER_RTOL = 1e-7


def _same_transfer(full: tuple[np.ndarray, ...], reduced: tuple[np.ndarray, ...]) -> bool:
    """True when C (xI - A)^-1 B of both realisations agree at test points x spread over
    the magnitudes of the full model's eigenvalues (off the real axis, in s or z alike:
    the transfer function is the same rational function of either variable)."""
    A, B, C = full
    lam = np.abs(np.linalg.eigvals(A)) if A.shape[0] else np.ones(1)
    lam = lam[lam > 0.0]
    lo, hi = (float(lam.min()), float(lam.max())) if lam.size else (1.0, 1.0)
    radii = np.unique(np.concatenate([np.geomspace(lo, hi, 12), [1.0]]))
    angles = 0.7 + 2.39996322972865332 * np.arange(radii.size)       # golden angle steps
    def g(x: complex, A_: np.ndarray, B_: np.ndarray, C_: np.ndarray) -> np.ndarray:
        n = A_.shape[0]
        return C_ @ np.linalg.solve(x * np.eye(n) - A_, B_) if n else \
            np.zeros((C_.shape[0], B_.shape[1]))

    worst = 0.0
    for x in radii * np.exp(1j * angles):
        g_full, g_red = g(x, *full), g(x, *reduced)
        scale = max(float(np.max(np.abs(g_full), initial=0.0)), 1e-300)
        worst = max(worst, float(np.max(np.abs(g_full - g_red), initial=0.0)) / scale)
    return bool(np.isfinite(worst) and worst <= _TRANSFER_RTOL)
