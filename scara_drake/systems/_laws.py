"""Shared pieces of the inner (decoupling) laws of chapter 3 and the passivity laws of ch. 8.

Validation of gains and periods, a 3 x 3 solve that works for every Drake scalar type, and
:class:`BpsBounds`, the set of physically valid base-parameter estimates onto which the
adaptive laws project their estimates (:mod:`scara_drake.systems.adaptive`,
:mod:`scara_drake.systems.passivity`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .. import dynamics
from ..parameters import ScaraParameters
from .hardware import check_period

__all__ = ["BpsBounds", "adaptation_setup", "as_estimate", "as_model_params",
           "check_adaptation_velocity", "check_period", "positive_vector", "solve3"]


def positive_vector(name: str, value, n: int = 3) -> np.ndarray:
    """``value`` as n positive finite floats (a scalar is repeated); ValueError naming it."""
    try:
        arr = np.full(n, float(value)) if np.ndim(value) == 0 else np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number or {n} of them, got {value!r}") \
            from None
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be a finite scalar or {n} values, got {value!r}")
    if np.any(arr <= 0):
        raise ValueError(f"{name} must be positive (a non-positive gain does not stabilise), "
                         f"got {arr.tolist()}")
    return arr


def as_model_params(model_params) -> ScaraParameters:
    """The controller's model: a :class:`ScaraParameters` (nominal when None)."""
    if model_params is None:
        return ScaraParameters.nominal()
    if not isinstance(model_params, ScaraParameters):
        raise ValueError(f"model_params must be a ScaraParameters, got "
                         f"{type(model_params).__name__}")
    return model_params


def solve3(M: np.ndarray, B: np.ndarray) -> np.ndarray:
    """M^-1 B for a 3 x 3 ``M`` and a (3,) or (3, k) ``B`` of any scalar type (adjugate)."""
    if M.dtype != object and B.dtype != object:
        return np.linalg.solve(M, B)
    c00 = M[1, 1] * M[2, 2] - M[1, 2] * M[2, 1]
    c01 = M[1, 2] * M[2, 0] - M[1, 0] * M[2, 2]
    c02 = M[1, 0] * M[2, 1] - M[1, 1] * M[2, 0]
    det = M[0, 0] * c00 + M[0, 1] * c01 + M[0, 2] * c02
    adj = np.array([
        [c00, M[0, 2] * M[2, 1] - M[0, 1] * M[2, 2], M[0, 1] * M[1, 2] - M[0, 2] * M[1, 1]],
        [c01, M[0, 0] * M[2, 2] - M[0, 2] * M[2, 0], M[0, 2] * M[1, 0] - M[0, 0] * M[1, 2]],
        [c02, M[0, 1] * M[2, 0] - M[0, 0] * M[2, 1], M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]],
    ], dtype=object)
    return (adj @ B) / det


def _positive_definite(A: np.ndarray) -> bool:
    """Sylvester's criterion for a symmetric 3 x 3 matrix (leading minors positive)."""
    (a, b, c), (_, d, e), (_, _, f) = A.tolist()
    return a > 0 and a * d - b * b > 0 and (a * (d * f - e * e) - b * (b * f - c * e)
                                            + c * (b * e - c * d)) > 0


def _inertia_basis(q: np.ndarray) -> np.ndarray:
    """Y_k(q) with M(q; a) = sum_k a_k Y_k(q), shape (6, 3, 3) (M is linear in a)."""
    return np.stack([dynamics.mass_matrix(q, e) for e in np.eye(6)])


@dataclass(frozen=True)
class BpsBounds:
    """Physically valid base-parameter estimates a1..a6 for the adaptive laws.

    The set is ``lower <= a <= upper`` (each a_i of eq. 2.4 is a positive inertia or moment)
    intersected with "the estimated inertia matrix is positive definite with
    ``lambda_min(M(q; a)) >= min_eigenvalue`` [kg m^2] at the current configuration". Both
    are convex and contain the true robot's a when the bounds do (and ``min_eigenvalue``
    stays below the robot's smallest inertia eigenvalue, 0.018 kg m^2 nominal). The
    projection onto a convex set that contains the true value never increases the distance
    ``(a_hat - a)^T Gamma^-1 (a_hat - a)``, so the Lyapunov arguments of eqs. 3.15-3.18 and
    of Slotine-Li still hold with it; and an estimate inside the set always has an invertible,
    well-conditioned M_hat (the report's first objection to eq. 3.17: M_hat^-1 online).
    """

    lower: tuple[float, ...]
    upper: tuple[float, ...]
    min_eigenvalue: float = 4e-3

    def __post_init__(self) -> None:
        lo = np.asarray(self.lower, dtype=float)
        hi = np.asarray(self.upper, dtype=float)
        if lo.shape != (6,) or hi.shape != (6,) or not (np.all(np.isfinite(lo))
                                                        and np.all(np.isfinite(hi))):
            raise ValueError(f"BpsBounds: lower and upper must be 6 finite numbers, got "
                             f"{self.lower!r}, {self.upper!r}")
        if np.any(lo <= 0) or np.any(hi < lo):
            raise ValueError(f"BpsBounds: need 0 < lower <= upper, got lower={lo.tolist()}, "
                             f"upper={hi.tolist()}")
        eig = float(self.min_eigenvalue)
        if not (math.isfinite(eig) and eig > 0):
            raise ValueError(f"BpsBounds.min_eigenvalue must be positive, got "
                             f"{self.min_eigenvalue!r}")
        object.__setattr__(self, "lower", tuple(lo.tolist()))
        object.__setattr__(self, "upper", tuple(hi.tolist()))
        object.__setattr__(self, "min_eigenvalue", eig)

    @classmethod
    def around(cls, model_params: ScaraParameters, *, relative: float = 0.3,
               payload_kg: float = 1.0, payload_distance: float | None = None,
               min_eigenvalue: float = 4e-3) -> BpsBounds:
        """Bounds around a model: ``(1 - relative) a_model`` up to ``(1 + relative) a_model``
        plus what a payload of up to ``payload_kg`` at ``payload_distance`` (the
        end-effector point R3 by default) adds (eqs. G.1-G.3)."""
        rel = float(relative)
        if not (math.isfinite(rel) and 0 < rel < 1):
            raise ValueError(f"relative must lie in (0, 1), got {relative!r}")
        a = model_params.bps()
        dist = model_params.R3 if payload_distance is None else payload_distance
        extra = model_params.with_payload(payload_kg, dist).bps() - a
        return cls(tuple((1 - rel) * a), tuple((1 + rel) * a + extra), min_eigenvalue)

    def contains(self, a: Sequence[float]) -> bool:
        """Whether ``a`` lies inside the box (the eigenvalue condition is per configuration)."""
        a = np.asarray(a, dtype=float)
        return bool(np.all(a >= np.array(self.lower)) and np.all(a <= np.array(self.upper)))

    def project(self, a: np.ndarray, q: np.ndarray, gamma: np.ndarray,
                iterations: int = 8) -> np.ndarray:
        """Project ``a`` (float) in the metric ``Gamma^-1`` (``gamma``: Gamma's diagonal).

        Clip to the box (the exact projection for a diagonal Gamma), then, while
        ``lambda_min(M(q; a)) < min_eigenvalue``, project onto the half-space
        ``v^T M(q; a) v >= 1.001 min_eigenvalue`` of the weakest direction v (it contains the
        set),
        and clip again.
        """
        lo, hi = np.array(self.lower), np.array(self.upper)
        a = np.clip(a, lo, hi)
        basis = None
        for _ in range(iterations):
            M = dynamics.mass_matrix(q, a)
            if _positive_definite(M - self.min_eigenvalue * np.eye(3)):
                break                       # (Sylvester: cheaper than an eigen solve)
            w, V = np.linalg.eigh(M)
            if w[0] >= self.min_eigenvalue:
                break
            if basis is None:
                basis = _inertia_basis(q)
            v = V[:, 0]
            g = np.einsum("i,kij,j->k", v, basis, v)       # v^T M(q; a) v = g . a
            # aim slightly inside (1.001 x the floor): the new weakest direction differs
            target = 1.001 * self.min_eigenvalue
            a = a + gamma * g * (target - g @ a) / (g @ (gamma * g))
            a = np.clip(a, lo, hi)
        return a


def as_estimate(a) -> np.ndarray:
    """An initial estimate a1..a6 as 6 finite floats; ValueError naming it otherwise."""
    arr = np.asarray(a, dtype=float)
    if arr.shape != (6,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"initial_estimate must be 6 finite numbers a1..a6, got {a!r}")
    return arr


def adaptation_setup(params: ScaraParameters, adaptation_rate: float,
                     bounds) -> tuple[float, BpsBounds | None]:
    """Checked adaptation rate and projection set ("default": :meth:`BpsBounds.around`
    the model; None: no projection; or a BpsBounds)."""
    rate = float(adaptation_rate)
    if not (math.isfinite(rate) and rate > 0):
        raise ValueError(f"adaptation_rate must be positive, got {adaptation_rate!r}")
    box = BpsBounds.around(params) if isinstance(bounds, str) and bounds == "default" \
        else bounds
    if box is not None and not isinstance(box, BpsBounds):
        raise ValueError(f"bounds must be a BpsBounds, None or 'default', got {bounds!r}")
    return rate, box


def check_adaptation_velocity(value) -> str:
    """An adaptive law's ``adaptation_velocity``: "feedback" or "raw"; ValueError naming it."""
    if not isinstance(value, str) or value not in ("feedback", "raw"):
        raise ValueError(f"adaptation_velocity must be 'feedback' (the qd input) or 'raw' "
                         f"(a qd_raw input, the backward difference), got {value!r}")
    return value
