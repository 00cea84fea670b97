"""Base inertial parameters of any serial arm, numerically (report eq. 2.4 / App. C generalised).

The SCARA's six base parameters a1..a6 were derived by hand (App. C). For any arm the same
set comes from the standard regressor ``W`` stacked over random states (seeded): QR with
columns in a preferred order (inertias, first moments, masses: the heads of the report's
combinations), QR of that ``W``: a column whose diagonal ``|R_kk|`` is below a tolerance of
its norm depends on the earlier ones (Gautier's rank test), the ``r`` others are
independent; the dependent columns are combinations ``W2 = W1 K`` of them, so

    tau = W pi = W1 (pi1 + R11^-1 R12 pi2) = W1 beta

(M. Gautier and W. Khalil, "Direct calculation of minimum set of inertial parameters of
serial robots", IEEE Trans. Robotics and Automation 6(3), 1990; M. Gautier, "Numerical
calculation of the base inertial parameters of robots", J. Robotic Systems 8(4), 1991).
Each base parameter is named by its combination, e.g. ``link1.izz + link2.mass*0.21^2``.
The combination depends only on the kinematics (and gravity), so a perturbed arm or one
with a payload has the same :class:`BaseParameters` structure with other values. Where the
file gives a joint reflected rotor inertia (:attr:`Arm.reflected_inertia`, Drake's
``drake:rotor_inertia`` * ``drake:gear_ratio``^2), it is one more standard parameter
``<joint>.reflected_inertia`` (its column: vdot_j on joint j's row, Khalil's armature Ia_j),
grouped like the others (e.g. ``link1.izz + joint1.reflected_inertia`` for a first joint
whose link turns about its own axis).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from .model import Arm

#: Relative tolerance of the numerical rank (|R_kk| / |R_00|), and of a coefficient kept.
RANK_TOL = 1e-9
_COEF_TOL = 1e-9
_PRISMATIC_RANGE = 0.5  # [m] random prismatic positions (the rank does not depend on it)


@dataclass(frozen=True, eq=False)
class BaseParameters:
    """The base parameter set of an :class:`~scara_drake.arm.Arm` (Gautier and Khalil).

    Attributes
    ----------
    names
        (p,) each base parameter as its readable combination of standard parameters.
    values
        (p,) their values for the arm.
    independent
        (p,) indices (into :func:`parameter_names`: ``arm.standard_names()`` and the
        reflected inertias) of the independent columns.
    combination
        (p, P) ``beta = combination @ pi`` for the standard parameters pi (P,) (with the
        reflected inertias last, where the file has them).
    """

    arm: Arm = field(repr=False)
    names: tuple[str, ...]
    values: np.ndarray
    independent: np.ndarray = field(repr=False)
    combination: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        for name in ("values", "independent", "combination"):
            arr = np.array(getattr(self, name))
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def count(self) -> int:
        """p, the number of base parameters."""
        return len(self.names)

    def regressor(self, q: Any, v: Any, vdot: Any) -> np.ndarray:
        """Y (n, p), or (N, n, p): ``Y @ values == arm.inverse_dynamics(q, v, vdot)``."""
        return full_regressor(self.arm, q, v, vdot)[..., self.independent]

    def values_of(self, standard: np.ndarray) -> np.ndarray:
        """The base parameters of other standard parameters (L, 10) of the same chain (its
        reflected inertias, a constant of the chain, as they are)."""
        return self.combination @ np.concatenate([np.asarray(standard, dtype=float).ravel(),
                                                  _reflected_values(self.arm)])


def _reflected_joints(arm: Arm) -> np.ndarray:
    """Indices of the joints with a reflected rotor inertia."""
    return np.flatnonzero(arm.reflected_inertia > 0.0)


def _reflected_values(arm: Arm) -> np.ndarray:
    return arm.reflected_inertia[_reflected_joints(arm)]


def parameter_names(arm: Arm) -> tuple[str, ...]:
    """The regressor's columns: ``arm.standard_names()`` and ``<joint>.reflected_inertia``
    for every joint with a reflected rotor inertia."""
    return arm.standard_names() + tuple(f"{arm.joint_names[j]}.reflected_inertia"
                                        for j in _reflected_joints(arm))


def full_regressor(arm: Arm, q: Any, v: Any, vdot: Any) -> np.ndarray:
    """``arm.standard_regressor`` with one column per reflected inertia (vdot_j on joint
    j's row): ``full_regressor @ [pi; reflected] == arm.inverse_dynamics``."""
    Y = arm.standard_regressor(q, v, vdot)
    joints = _reflected_joints(arm)
    if joints.size == 0:
        return Y
    E = np.eye(arm.num_joints)[:, joints]                               # (n, R)
    A = np.asarray(vdot, dtype=float)[..., :, None] * E
    return np.concatenate([Y, A], axis=-1)


def random_states(arm: Arm, n_states: int, seed: int) -> tuple[np.ndarray, ...]:
    """Seeded random (q, v, vdot) (N, n) each: revolute q in [-pi, pi], prismatic in
    [-0.5, 0.5] m, v and vdot standard normal."""
    rng = np.random.default_rng(seed)
    n = arm.num_joints
    revolute = np.array([j.type_name() == "revolute" for j in arm.chain.joints])
    span = np.where(revolute, math.pi, _PRISMATIC_RANGE)
    q = rng.uniform(-1.0, 1.0, (n_states, n)) * span
    return q, rng.standard_normal((n_states, n)), rng.standard_normal((n_states, n))


def _coef_text(c: float) -> str:
    """0.0441 -> '0.21^2' where c is a short number's square, else '%.6g'."""
    if c > 0.0:
        r = math.sqrt(c)
        short = round(r, 4)
        if short != 0.0 and abs(short - r) <= 1e-9 * r and abs(c - 1.0) > 1e-12:
            return f"{short:g}^2"
    return f"{c:.6g}"


def _name(head: str, terms: list[tuple[str, float]]) -> str:
    text = head
    for name, c in terms:
        sign = "-" if c < 0 else "+"
        mag = abs(c)
        text += f" {sign} {name}" if abs(mag - 1.0) <= _COEF_TOL else \
            f" {sign} {name}*{_coef_text(mag)}"
    return text


def _preference(name: str) -> tuple[int]:
    """Heads of the combinations: inertias first, then first moments, then masses (a mass
    is grouped into the inertia about the joint axis, as a1 = ZZ1 + (m2 + m3) R1^2), then
    reflected inertias (grouped into a link's inertia where they cannot be told apart)."""
    field = name.rsplit(".", 1)[1]
    if field == "reflected_inertia":
        return (3,)
    return (0 if field.startswith("i") else 1 if field.startswith("m") and field != "mass"
            else 2,)


def _split(W: np.ndarray, order: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Greedy in ``order``: a column is independent when QR (no pivoting) leaves it a
    diagonal entry above RANK_TOL times its norm (Gautier 1991's rank test)."""
    from scipy.linalg import qr
    _, R = qr(W, mode="economic")
    norms = np.linalg.norm(W, axis=0)
    diag = np.abs(np.diag(R))           # W has at least as many rows as columns (checked)
    scale = max(float(norms.max(initial=0.0)), 1e-300)
    free = (diag > RANK_TOL * norms) & (norms > RANK_TOL * scale)
    return order[free], order[~free]


def _combine(W1: np.ndarray, W2: np.ndarray) -> np.ndarray:
    """K with W2 = W1 K (exact for dependent columns), small entries set to zero."""
    K = np.linalg.lstsq(W1, W2, rcond=None)[0] if W2.size else np.zeros((W1.shape[1], 0))
    K[np.abs(K) < _COEF_TOL * max(1.0, float(np.abs(K).max(initial=0.0)))] = 0.0
    return K


def _kept(arm: Arm, exclude: Sequence[str]) -> np.ndarray:
    names = parameter_names(arm)
    pi = np.concatenate([arm.standard_parameters.ravel(), _reflected_values(arm)])
    keep = np.ones(len(names), dtype=bool)
    for name in exclude:
        if name not in names:
            raise ValueError(f"exclude: unknown standard parameter {name!r}")
        k = names.index(name)
        if pi[k] != 0.0:
            raise ValueError(f"exclude: {name} = {pi[k]!r} is not zero in the arm (only "
                             f"parameters that are zero can be held at zero)")
        keep[k] = False
    return keep


def base_parameters(arm: Arm, *, seed: int = 0, n_states: int | None = None,
                    exclude: Sequence[str] = ()) -> BaseParameters:
    """Numerical base parameters of ``arm`` (see the module docstring).

    ``n_states`` random states (default: enough for three times as many rows as standard
    parameters, at least 30; fewer than one row per standard parameter raises
    ``ValueError``) drawn with ``numpy.random.default_rng(seed)``. ``exclude``:
    standard parameters (``arm.standard_names()``) held at zero, e.g. the SCARA's
    ``link2.my``, ``link3.my`` for the report's COMs on the link lines (App. C); each must
    be zero in the arm.
    """
    names = parameter_names(arm)
    P = len(names)
    keep = _kept(arm, exclude)
    n_states = max(30, math.ceil(3 * P / arm.num_joints)) if n_states is None else n_states
    least = math.ceil(P / arm.num_joints)      # as many regressor rows as columns
    if n_states < least:
        raise ValueError(f"n_states must be at least {least} (n_states * {arm.num_joints} "
                         f"joints >= the {P} standard parameters), got {n_states!r}")
    W_all = full_regressor(arm, *random_states(arm, n_states, seed)).reshape(-1, P)
    cols = np.flatnonzero(keep)
    order = np.array(sorted(cols, key=lambda c: _preference(names[c]) + (c // 10, c)))
    independent, dependent = _split(W_all[:, order], order)
    if independent.size == 0:
        raise ValueError(f"{arm.chain.path.name}: the torques do not depend on any inertial "
                         f"parameter")
    K = _combine(W_all[:, independent], W_all[:, dependent])        # (r, P - r)
    r = independent.size
    perm = np.concatenate([independent, dependent])
    combination = np.zeros((r, P))
    combination[np.arange(r), independent] = 1.0
    combination[:, dependent] = K         # excluded columns stay zero (held at zero)
    labels = tuple(_name(names[perm[i]], [(names[perm[r + j]], float(K[i, j]))
                                          for j in np.flatnonzero(K[i])])
                   for i in range(r))
    values = combination @ np.concatenate([arm.standard_parameters.ravel(),
                                           _reflected_values(arm)])
    return BaseParameters(arm, labels, values, independent.copy(), combination)
