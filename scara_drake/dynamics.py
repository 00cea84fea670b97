"""Analytic rigid-body model of the three revolute joints in base-parameter form.

Implements eq. 2.3, ``tau = M(q) qdd + h(q, qd) = Y(q, qd, qdd) a``, with M from (C.2) and h
from (C.3) with the misprint corrected (h3's first term lacks the factor a3 in the report;
see REPORT_NOTES). ``q`` is [shoulder, elbow, wrist] in rad.

All functions broadcast over leading batch dimensions: ``q`` of shape (3,) gives a (3, 3)
mass matrix, ``q`` of shape (N, 3) gives (N, 3, 3). They use only numpy ufuncs, so they also
evaluate on object arrays of ``AutoDiffXd`` or symbolic ``Expression`` (no derivatives are
dropped).
"""

from __future__ import annotations

import math

import numpy as np

from .parameters import ScaraParameters
from .validators import as_q_batch

__all__ = ["mass_matrix", "bias", "regressor", "inverse_dynamics", "forward_dynamics",
           "coriolis", "coriolis_matrix", "passivity_regressor"]


def _as_a(a) -> np.ndarray:
    if type(a) is np.ndarray and a.dtype == np.float64 and a.shape == (6,):
        if all(map(math.isfinite, a.tolist())):
            return a
        raise ValueError(f"a (base parameter set a1..a6) must be finite, got {a.tolist()}")
    if isinstance(a, ScaraParameters):
        return a.bps()
    arr = np.asarray(a)
    if arr.dtype != object:
        arr = arr.astype(float, copy=False)
        if arr.shape == (6,) and not np.all(np.isfinite(arr)):
            raise ValueError(f"a (base parameter set a1..a6) must be finite, got {arr.tolist()}")
    if arr.shape != (6,):
        raise ValueError(f"a (base parameter set a1..a6) must have shape (6,), got {arr.shape}")
    return arr


def _single_state(*arrays: np.ndarray) -> bool:
    return all(a.ndim == 1 and a.dtype == np.float64 for a in arrays)


def _trig(q: np.ndarray):
    q2, q3 = q[..., 1], q[..., 2]
    return np.cos(q2), np.cos(q3), np.cos(q2 + q3), np.sin(q2), np.sin(q3), np.sin(q2 + q3)


def mass_matrix(q, a) -> np.ndarray:
    """Inertia matrix M(q) of eq. C.2, shape (..., 3, 3).

    ``a`` is the base parameter set a1..a6 (eq. 2.4) or a :class:`ScaraParameters`.
    """
    q = as_q_batch(q, "q")
    a = _as_a(a)
    single = _single_state(q, a)
    if single:
        # Fast path for one float state (a controller's inner loop): plain floats.
        a1, a2, a3, a4, a5, a6 = a.tolist()
        q2, q3 = float(q[1]), float(q[2])
        c2, c3, c23 = math.cos(q2), math.cos(q3), math.cos(q2 + q3)
    else:
        a1, a2, a3, a4, a5, a6 = (a[..., k] for k in range(6))
        c2, c3, c23, _, _, _ = _trig(q)
    i11 = a1 + a5 + a6 - 2 * a2 * c2 + 2 * a3 * c23 - 2 * a4 * c3
    i22 = a5 + a6 - 2 * a4 * c3
    i33 = a6 + 0 * c3
    i12 = a5 + a6 - a2 * c2 + a3 * c23 - 2 * a4 * c3
    i13 = a6 + a3 * c23 - a4 * c3
    i23 = a6 - a4 * c3
    if single:
        return np.array([[i11, i12, i13], [i12, i22, i23], [i13, i23, i33]])
    rows = [[i11, i12, i13], [i12, i22, i23], [i13, i23, i33]]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def bias(q, qd, a) -> np.ndarray:
    """Centrifugal and Coriolis torques h(q, qd) of eq. C.3 (h3 corrected), shape (..., 3)."""
    q = as_q_batch(q, "q")
    qd = as_q_batch(qd, "qd")
    a = _as_a(a)
    single = _single_state(q, qd, a)
    if single:
        _, a2, a3, a4, _, _ = a.tolist()
        q2, q3 = float(q[1]), float(q[2])
        s2, s3, s23 = math.sin(q2), math.sin(q3), math.sin(q2 + q3)
        v1, v2, v3 = qd.tolist()
    else:
        _, a2, a3, a4, _, _ = (a[..., k] for k in range(6))
        _, _, _, s2, s3, s23 = _trig(q)
        v1, v2, v3 = qd[..., 0], qd[..., 1], qd[..., 2]
    w23 = v3**2 + 2 * v1 * v3 + 2 * v2 * v3
    w123 = v2**2 + v3**2 + 2 * v1 * v2 + 2 * v1 * v3 + 2 * v2 * v3
    h1 = a2 * s2 * (v2**2 + 2 * v1 * v2) - a3 * s23 * w123 + a4 * s3 * w23
    h2 = -a2 * s2 * v1**2 + a3 * s23 * v1**2 + a4 * s3 * w23
    h3 = a3 * s23 * v1**2 - a4 * s3 * (v1**2 + v2**2 + 2 * v1 * v2)
    if single:
        return np.array([h1, h2, h3])
    return np.stack([h1, h2, h3], axis=-1)


def regressor(q, qd, qdd) -> np.ndarray:
    """Regressor Y(q, qd, qdd) of eq. 2.3, shape (..., 3, 6): ``Y @ a = M qdd + h``."""
    q = as_q_batch(q, "q")
    qd = as_q_batch(qd, "qd")
    qdd = as_q_batch(qdd, "qdd")
    if _single_state(q, qd, qdd):
        return _passivity_regressor_single(q, qd, qd, qdd)   # C(q, v) v = h(q, v)
    c2, c3, c23, s2, s3, s23 = _trig(q)
    v1, v2, v3 = qd[..., 0], qd[..., 1], qd[..., 2]
    d1, d2, d3 = qdd[..., 0], qdd[..., 1], qdd[..., 2]
    zero = 0 * d1
    w23 = v3**2 + 2 * v1 * v3 + 2 * v2 * v3
    w123 = v2**2 + v3**2 + 2 * v1 * v2 + 2 * v1 * v3 + 2 * v2 * v3
    col_a4 = -c3 * (2 * d1 + 2 * d2 + d3) + s3 * w23
    row1 = [
        d1,
        -c2 * (2 * d1 + d2) + s2 * (v2**2 + 2 * v1 * v2),
        c23 * (2 * d1 + d2 + d3) - s23 * w123,
        col_a4,
        d1 + d2,
        d1 + d2 + d3,
    ]
    row2 = [
        zero,
        -c2 * d1 - s2 * v1**2,
        c23 * d1 + s23 * v1**2,
        col_a4,
        d1 + d2,
        d1 + d2 + d3,
    ]
    row3 = [
        zero,
        zero,
        c23 * d1 + s23 * v1**2,
        -c3 * (d1 + d2) - s3 * (v1**2 + v2**2 + 2 * v1 * v2),
        zero,
        d1 + d2 + d3,
    ]
    return np.stack([np.stack(r, axis=-1) for r in (row1, row2, row3)], axis=-2)


def inverse_dynamics(q, qd, qdd, a) -> np.ndarray:
    """tau = M(q) qdd + h(q, qd) (eq. 2.2 without the perturbation torque), shape (..., 3)."""
    qdd = as_q_batch(qdd, "qdd")
    return np.einsum("...ij,...j->...i", mass_matrix(q, a), qdd) + bias(q, qd, a)


def forward_dynamics(q, qd, tau, a) -> np.ndarray:
    """qdd = M(q)^-1 (tau - h(q, qd)) for float inputs, shape (..., 3)."""
    tau = as_q_batch(tau, "tau")
    rhs = tau - bias(q, qd, a)
    return np.linalg.solve(mass_matrix(q, a), rhs[..., None])[..., 0]


# ----------------------------------------------------------------------------- Coriolis
# The bias h(q, v) = C(q, v) v is a quadratic form in v. Its polarisation
# C(q, v) w = [h(q, v + w) - h(q, v - w)] / 4 is the symmetric bilinear form built from the
# Christoffel symbols (c_kj = sum_i Gamma_ijk v_i with Gamma_ijk = Gamma_jik), the one
# choice of C for which dM/dt - 2 C is skew-symmetric (passivity, Slotine and Li).
def coriolis(q, v, w, a) -> np.ndarray:
    """C(q, v) w [N m], shape (..., 3): the Christoffel Coriolis matrix times ``w``.

    ``C(q, v) v = h(q, v)`` (eq. C.3) and ``dM/dt - 2 C(q, v)`` is skew-symmetric. Used by the
    passivity-based laws with ``w = q'_r`` (Slotine-Li).
    """
    v = as_q_batch(v, "v")
    w = as_q_batch(w, "w")
    return 0.25 * (bias(q, v + w, a) - bias(q, v - w, a))


def coriolis_matrix(q, v, a) -> np.ndarray:
    """The 3 x 3 Christoffel Coriolis matrix C(q, v), shape (..., 3, 3); see :func:`coriolis`."""
    v = as_q_batch(v, "v")
    cols = [coriolis(q, v, np.broadcast_to(np.eye(3)[k], v.shape), a) for k in range(3)]
    return np.stack(cols, axis=-1)


def passivity_regressor(q, qd, qd_r, qdd_r) -> np.ndarray:
    """Slotine-Li regressor Y(q, q', q'_r, q''_r), shape (..., 3, 6).

    ``Y @ a = M(q) q''_r + C(q, q') q'_r`` for the base parameter set ``a``, built from the
    eq. 2.5 regressor :func:`regressor` (which gives ``M qdd + h``): the inertia part is
    ``regressor(q, 0, q''_r)`` and the Coriolis part its polarised velocity part.
    """
    q = as_q_batch(q, "q")
    qd = as_q_batch(qd, "qd")
    qd_r = as_q_batch(qd_r, "qd_r")
    qdd_r = as_q_batch(qdd_r, "qdd_r")
    if _single_state(q, qd, qd_r, qdd_r):
        return _passivity_regressor_single(q, qd, qd_r, qdd_r)
    zero = 0 * qd
    return (regressor(q, zero, qdd_r)
            + 0.25 * (regressor(q, qd + qd_r, zero) - regressor(q, qd - qd_r, zero)))


def _passivity_regressor_single(q, qd, qd_r, qdd_r) -> np.ndarray:
    """Fast path of :func:`passivity_regressor` for one float state (a controller's step):
    the quadratic velocity terms of eq. 2.5 replaced by their polarised (bilinear) forms,
    v_i v_j -> (v_i w_j + v_j w_i) / 2."""
    q2, q3 = float(q[1]), float(q[2])
    c2, c3, c23 = math.cos(q2), math.cos(q3), math.cos(q2 + q3)
    s2, s3, s23 = math.sin(q2), math.sin(q3), math.sin(q2 + q3)
    v1, v2, v3 = qd.tolist()
    w1, w2, w3 = qd_r.tolist()
    d1, d2, d3 = qdd_r.tolist()
    p11, p22, p33 = v1 * w1, v2 * w2, v3 * w3
    p12, p13, p23 = v1 * w2 + v2 * w1, v1 * w3 + v3 * w1, v2 * w3 + v3 * w2
    b2 = p22 + p12                          # v2^2 + 2 v1 v2
    b23 = p33 + p13 + p23                   # v3^2 + 2 v1 v3 + 2 v2 v3
    b123 = p22 + p33 + p12 + p13 + p23      # v2^2 + v3^2 + 2 v1 v2 + 2 v1 v3 + 2 v2 v3
    b12 = p11 + p22 + p12                   # v1^2 + v2^2 + 2 v1 v2
    col_a4 = -c3 * (2 * d1 + 2 * d2 + d3) + s3 * b23
    return np.array([
        [d1, -c2 * (2 * d1 + d2) + s2 * b2, c23 * (2 * d1 + d2 + d3) - s23 * b123, col_a4,
         d1 + d2, d1 + d2 + d3],
        [0.0, -c2 * d1 - s2 * p11, c23 * d1 + s23 * p11, col_a4, d1 + d2, d1 + d2 + d3],
        [0.0, 0.0, c23 * d1 + s23 * p11, -c3 * (d1 + d2) - s3 * b12, 0.0, d1 + d2 + d3],
    ])
