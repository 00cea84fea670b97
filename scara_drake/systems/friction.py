"""Joint friction of the arm and its compensation in the decoupler (report section 8.2).

Section 8.2 recommends extending the decoupling controller with a friction model. The
vertical stage's :class:`~scara_drake.systems.vertical.FrictionModel` (Coulomb + viscous,
eq. 7.2, regularised sign) generalised per joint:

    tau_f,i(v_i) = -(sgn_eps(v_i) (fc_i + (fs_i - fc_i) exp(-(v_i / vs_i)^2)) + fv_i v_i)

  for i = shoulder, elbow, wrist, with the optional Stribeck peak (fs_i, vs_i) of the
  vertical stage's law (Fig. 7.1; without it fs_i = fc_i: Coulomb + viscous).

* :class:`JointFriction` -- fc [N m], fv [N m s/rad] per joint, the optional Stribeck
  peak per joint (fs [N m], vs [rad/s]) and the sign's velocity tolerance eps [rad/s];
  :meth:`JointFriction.torque` the friction torque.
* :func:`make_joint_friction` -- the plant's friction as a system named ``joint_friction``
  fed by the plant's state, its output added to the MultibodyPlant's applied generalized
  force (Drake's joint damping would give only the viscous part).
* :func:`make_friction_compensation` -- the decoupler's compensation, named
  ``friction_compensation``: tau_cmd = tau_law + Ff(qd_ref) (the law above, its Stribeck
  term included: fc sgn_eps(qd_ref) + fv qd_ref without one) on the REFERENCE velocity.
  The measured velocity (a backward difference of one-count encoder steps, 1.5e-3 rad/s
  per count at 1 kHz) changes sign on noise at rest, so a Coulomb term on it chatters
  between +fc and -fc; the reference velocity is exact, zero at rest and known a sample
  ahead. At rest the compensation is zero, as the friction of a resting joint is.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from .vertical import FrictionModel

__all__ = ["JointFriction", "make_friction_compensation", "make_joint_friction"]


def _per_joint(name: str, value) -> tuple[float, float, float]:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"JointFriction.{name} must be 3 numbers (shoulder, elbow, wrist), "
                         f"got {value!r}") from None
    if arr.shape != (3,):
        raise ValueError(f"JointFriction.{name} must be 3 numbers (shoulder, elbow, wrist), "
                         f"got {value!r}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"JointFriction.{name} must be finite, got {value!r}")
    if np.any(arr < 0):
        raise ValueError(f"JointFriction.{name} must be non-negative (friction dissipates), "
                         f"got {value!r}")
    return tuple(float(x) for x in arr)


def _stribeck(value: Any) -> tuple[tuple[float, float, float],
                                 tuple[float, float, float]] | None:
    if value is None:
        return None
    try:
        fs, vs = value
    except (TypeError, ValueError):
        raise ValueError("JointFriction.stribeck must be (fs, vs): the static friction fs "
                         "[N m] and the Stribeck velocity vs [rad/s] per joint, or None, got "
                         f"{value!r}") from None
    fs = _per_joint("stribeck fs (static friction [N m])", fs)
    vs = _per_joint("stribeck vs (Stribeck velocity [rad/s])", vs)
    if not all(v > 0 for v in vs):
        raise ValueError(f"JointFriction.stribeck vs (Stribeck velocity [rad/s]) must be "
                         f"positive, got {vs!r}")
    return fs, vs


def _check_resolved(stribeck, fc: tuple[float, float, float], eps: float) -> None:
    """A peak narrower than the sign's tolerance lies inside the band where the law is
    linear in v, and the law never reaches it: refused, naming both."""
    if stribeck is None:
        return
    fs, vs = stribeck
    short = [k for k in range(3) if vs[k] < eps and fs[k] != fc[k]]
    if short:
        raise ValueError(f"JointFriction.stribeck vs (Stribeck velocity [rad/s]) {vs!r} must "
                         f"be at least velocity_tolerance = {eps!r} rad/s: a narrower peak "
                         f"lies inside the regularised sign's band and is not resolved")


@dataclass(frozen=True)
class JointFriction:
    """Coulomb + viscous friction per joint, with an optional Stribeck peak (eq. 7.2 per
    joint, module docstring).

    ``fc`` [N m] and ``fv`` [N m s/rad]: 3 non-negative finite values (shoulder, elbow,
    wrist); ``stribeck``: None, or ``(fs, vs)`` with the static friction fs [N m] (3
    non-negative values: the friction reached as the speed goes to 0; fs > fc is the
    Stribeck peak, fs = fc none) and the Stribeck velocity vs [rad/s] (3 positive values)
    over which the peak decays to fc, as the vertical stage's
    :class:`~scara_drake.systems.vertical.FrictionModel`; ``velocity_tolerance`` eps
    [rad/s] of the regularised sign (default 1e-2 rad/s, about seven encoder counts per
    1 ms sample). A bad value is a ValueError naming it.

    ``vs`` must be at least eps where fs differs from fc: a narrower peak lies inside the
    band |v| < eps where the regularised sign is linear and the law never reaches it.

    Inside |v| < eps the regularised sign makes the friction a damper of slope up to
    max(fc, fs) / eps + fv (for fs >= fc; a dip, fs < fc, steepens it): with the plant's
    fixed 1 ms RK2 step (h) a joint of inertia M stays stable while max(fc, fs) < 2 eps M / h
    (0.5 N m for the wrist's 0.025 kg m^2).
    """

    fc: tuple[float, float, float] = (0.0, 0.0, 0.0)
    fv: tuple[float, float, float] = (0.0, 0.0, 0.0)
    velocity_tolerance: float = 1e-2
    stribeck: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "fc", _per_joint("fc", self.fc))
        object.__setattr__(self, "fv", _per_joint("fv", self.fv))
        eps = self.velocity_tolerance
        if isinstance(eps, bool) or not isinstance(eps, int | float | np.floating) \
                or not (math.isfinite(float(eps)) and float(eps) > 0):
            raise ValueError(f"JointFriction.velocity_tolerance must be positive [rad/s], "
                             f"got {eps!r}")
        object.__setattr__(self, "velocity_tolerance", float(eps))
        object.__setattr__(self, "stribeck", _stribeck(self.stribeck))
        _check_resolved(self.stribeck, self.fc, self.velocity_tolerance)

    @property
    def static_friction(self) -> tuple[float, float, float]:
        """The level the law tends to as the speed goes to 0, per joint [N m]: max(fc, fs),
        fc without a peak (the regularised sign reaches it only to within the peak's decay
        over eps, a factor exp(-(eps / vs)^2))."""
        if self.stribeck is None:
            return self.fc
        return tuple(max(c, s) for c, s in zip(self.fc, self.stribeck[0], strict=True))

    @property
    def models(self) -> tuple[FrictionModel, ...]:
        """The per-joint :class:`FrictionModel` (the vertical stage's law, eq. 7.2)."""
        peaks = [None] * 3 if self.stribeck is None else list(zip(*self.stribeck, strict=True))
        return tuple(FrictionModel(fc=c, fv=v, velocity_tolerance=self.velocity_tolerance,
                                   stribeck=p)
                     for c, v, p in zip(self.fc, self.fv, peaks, strict=True))

    def friction(self, qd: Sequence[float]) -> np.ndarray:
        """The friction magnitude law Ff(qd) = sgn_eps(qd) (fc + (fs - fc)
        exp(-(qd / vs)^2)) + fv qd [N m] per joint (it opposes the motion: the torque on
        the joint is -Ff)."""
        v = np.asarray(qd, dtype=float)
        level = np.asarray(self.fc)
        if self.stribeck is not None:
            fs, vs = (np.asarray(x) for x in self.stribeck)
            level = level + (fs - level) * np.exp(-(v / vs) ** 2)
        return np.clip(v / self.velocity_tolerance, -1.0, 1.0) * level \
            + np.asarray(self.fv) * v

    def torque(self, qd: Sequence[float]) -> np.ndarray:
        """The friction torque on the joints at velocities qd [N m]: -Ff(qd)."""
        return -self.friction(qd)


class _PlantFriction(LeafSystem):
    """Input ``state`` (the plant's [q; v]), output ``tau`` = -Ff(v of the revolute joints)
    placed at the plant's velocity indices."""

    def __init__(self, friction: JointFriction, n_q: int, n_v: int,
                 v_index: Sequence[int]) -> None:
        super().__init__()
        self.friction = friction
        self._rows = [n_q + k for k in v_index]
        self._v_index = list(v_index)
        self._state = self.DeclareVectorInputPort("state", n_q + n_v)
        self.DeclareVectorOutputPort("tau", n_v, self._calc)

    def _calc(self, context: Context, output: BasicVector) -> None:
        x = self._state.Eval(context)
        out = np.zeros(output.size())
        out[self._v_index] = self.friction.torque(x[self._rows])
        output.SetFromVector(out)


def make_joint_friction(friction: JointFriction, *, n_positions: int = 3,
                        n_velocities: int = 3, v_index: Sequence[int] = (0, 1, 2),
                        name: str = "joint_friction") -> LeafSystem:
    """The arm's joint friction as a named system for the MultibodyPlant.

    Input ``state``: the plant's [q; v] (``n_positions``, ``n_velocities``; the revolute
    joints at ``v_index``); output ``tau`` [N m]: -Ff(v) on the revolute joints (for the plant's
    applied generalized force input). Raises ValueError if ``friction`` is not a
    :class:`JointFriction`.
    """
    if not isinstance(friction, JointFriction):
        raise ValueError(f"joint_friction must be a JointFriction, got "
                         f"{type(friction).__name__}")
    system = _PlantFriction(friction, n_positions, n_velocities, v_index)
    system.set_name(name)
    return system


class _Compensation(LeafSystem):
    def __init__(self, friction: JointFriction) -> None:
        super().__init__()
        self.friction = friction
        self._tau = self.DeclareVectorInputPort("tau", 3)
        self._qd_ref = self.DeclareVectorInputPort("qd_ref", 3)
        self.DeclareVectorOutputPort("tau_compensated", 3, self._calc)

    def _calc(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._tau.Eval(context)
                             + self.friction.friction(self._qd_ref.Eval(context)))


def make_friction_compensation(friction: JointFriction, *,
                               name: str = "friction_compensation") -> LeafSystem:
    """The decoupler's friction compensation on the reference velocity (module docstring).

    Inputs ``tau`` (the inner law's torque [N m]) and ``qd_ref`` [rad/s]; output
    ``tau_compensated`` = tau + Ff_model(qd_ref) [N m]. Raises ValueError if ``friction``
    is not a :class:`JointFriction`.
    """
    if not isinstance(friction, JointFriction):
        raise ValueError(f"decoupler_friction must be a JointFriction, got "
                         f"{type(friction).__name__}")
    system = _Compensation(friction)
    system.set_name(name)
    return system
