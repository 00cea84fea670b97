"""Joint friction of the arm and its compensation in the decoupler (report section 8.2).

Section 8.2 recommends extending the decoupling controller with a friction model. The
vertical stage's :class:`~scara_drake.systems.vertical.FrictionModel` (Coulomb + viscous,
eq. 7.2, regularised sign) generalised per joint:

    tau_f,i(v_i) = -(sgn_eps(v_i) (fc_i + (fs_i - fc_i) exp(-(v_i / vs_i)^2)) + fv_i v_i)

  for i = shoulder, elbow, wrist, with the optional Stribeck peak (fs_i, vs_i) of the
  vertical stage's law (Fig. 7.1; without it fs_i = fc_i: Coulomb + viscous).

  The regularised sign has no stick phase: as v -> 0 its friction goes to 0, so a joint
  under any torque creeps. With ``bristle = (k, c)`` the plant's law is instead an
  elasto-plastic stick-slip law (the "more realistic friction model" section 7.4 asks for,
  the LuGre family it names, in its elasto-plastic form: Dupont et al., IEEE TAC 47(5),
  2002): a bristle deflection d_i (rad) with dd_i/dt = v_i, projected after every servo
  period onto |k_i d_i| <= g_i(v_i), g = fc + (fs - fc) exp(-(v / vs)^2), and

      b_i = k_i d_i + c_i v_i                 (the bristle's spring and damper)
      Ff_i = b_i + fv_i v_i                   while |b_i| < g_i(v_i) (stick),
      Ff_i = g_i(v_i) sgn(b_i) + fv_i v_i     otherwise (slip),

  so a joint at rest holds any torque below its static friction fs_i (at an elastic
  deflection of at most fs_i / k_i once it has come to rest: a step load overshoots it
  briefly, 7.0e-6 against 6.9e-6 rad in audit 16's test) and slides at the Coulomb level
  fc_i once it breaks free.

* :class:`JointFriction` -- fc [N m], fv [N m s/rad] per joint, the optional Stribeck
  peak per joint (fs [N m], vs [rad/s]), the sign's velocity tolerance eps [rad/s] and
  the optional bristle (k [N m/rad], c [N m s/rad]) of the stick-slip law;
  :meth:`JointFriction.torque` the (sliding) friction torque.
* :func:`make_joint_friction` -- the plant's friction as a system named ``joint_friction``
  fed by the plant's state, its output added to the MultibodyPlant's applied generalized
  force (Drake's joint damping would give only the viscous part); with a bristle it has
  the three deflections as continuous state and projects them every ``period`` s.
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
from functools import lru_cache
from typing import Any

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from .. import dynamics
from ..parameters import REVOLUTE_JOINTS
from ..validators import per_joint
from .vertical import FrictionModel

__all__ = ["JointFriction", "bristle_for", "bristle_for_arm", "check_rk2_stable",
           "fastest_coupled_rate", "grid_inverse_inertias", "make_friction_compensation",
           "make_joint_friction", "max_inverse_inertia"]


def _per_joint(name: str, value) -> tuple[float, float, float]:
    return per_joint("JointFriction", name, value, non_negative="friction dissipates")


def _pair(field: str, value: Any, shape: str, labels: tuple[str, str], positive: int
          ) -> tuple[tuple[float, float, float], tuple[float, float, float]] | None:
    """None, or two per-joint triples (non-negative, finite) read from ``value``; the one at
    index ``positive`` must also be positive. ``shape`` describes the pair and ``labels``
    name its members in the messages (``JointFriction.<label> ...``)."""
    if value is None:
        return None
    try:
        a, b = value
    except (TypeError, ValueError):
        raise ValueError(f"JointFriction.{field} must be {shape} per joint, or None, got "
                         f"{value!r}") from None
    pair = (_per_joint(labels[0], a), _per_joint(labels[1], b))
    if not all(x > 0 for x in pair[positive]):
        raise ValueError(f"JointFriction.{labels[positive]} must be positive, got "
                         f"{pair[positive]!r}")
    return pair


def _stribeck(value: Any) -> tuple[tuple[float, float, float],
                                 tuple[float, float, float]] | None:
    return _pair("stribeck", value, "(fs, vs): the static friction fs [N m] and the Stribeck "
                 "velocity vs [rad/s]", ("stribeck fs (static friction [N m])",
                                         "stribeck vs (Stribeck velocity [rad/s])"), 1)


def _bristle(value: Any) -> tuple[tuple[float, float, float],
                                 tuple[float, float, float]] | None:
    return _pair("bristle", value, "(k, c): the bristle stiffness k [N m/rad] and damping c "
                 "[N m s/rad]", ("bristle k (stiffness [N m/rad])",
                                 "bristle c (damping [N m s/rad])"), 0)


def _positive_number(x: Any) -> bool:
    """A finite positive int or float (not a bool, not a string)."""
    return not isinstance(x, bool) and isinstance(x, int | float | np.floating) \
        and math.isfinite(float(x)) and float(x) > 0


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
    c_j = max(fc, fs) / eps + fv (for fs >= fc; a dip, fs < fc, steepens it): with the
    plant's fixed RK2 step h (1 ms at 1 kHz) the joints at rest stay stable while h times
    the largest eigenvalue of M(q)^-1 diag(c) is below 2 at every q. One joint alone
    needs h c_j max_q (M^-1)_jj < 2 (the nominal arm: fc up to 5.2 / 1.2 / 0.38 N m
    without fv; the single-joint 2 eps M_jj / h would say 21.6 / 5.7 / 0.5); together
    they need less (fc = 2 / 1 / 0.3 N m with fv 1 / 0.5 / 0.1 is 1.34 times too much).
    Past it the joints chatter in a limit cycle around eps; ``build_closed_loop`` refuses
    such a law (:func:`check_rk2_stable`).

    ``bristle``: None (the regularised law above), or ``(k, c)``: the stiffness k [N m/rad]
    (3 positive values) and damping c [N m s/rad] (3 non-negative values) of the plant's
    stick-slip law (module docstring); ``velocity_tolerance`` then plays no part in the
    plant, only in :meth:`friction` (the sliding law, also the decoupler's compensation).
    Stuck, a joint is a spring k with damper c, integrated by the plant's fixed RK2 step h:
    :func:`bristle_for_arm` picks k and c from the arm's parameters and h (so that every
    coupled mode is shrunk by a step; :func:`check_rk2_stable` refuses one that is not),
    :func:`bristle_for` from one joint's inertia.
    """

    fc: tuple[float, float, float] = (0.0, 0.0, 0.0)
    fv: tuple[float, float, float] = (0.0, 0.0, 0.0)
    velocity_tolerance: float = 1e-2
    stribeck: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    bristle: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "fc", _per_joint("fc", self.fc))
        object.__setattr__(self, "fv", _per_joint("fv", self.fv))
        eps = self.velocity_tolerance
        if not _positive_number(eps):
            raise ValueError(f"JointFriction.velocity_tolerance must be positive [rad/s], "
                             f"got {eps!r}")
        object.__setattr__(self, "velocity_tolerance", float(eps))
        object.__setattr__(self, "stribeck", _stribeck(self.stribeck))
        _check_resolved(self.stribeck, self.fc, self.velocity_tolerance)
        object.__setattr__(self, "bristle", _bristle(self.bristle))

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

    def level(self, qd: Sequence[float]) -> np.ndarray:
        """The stick-slip law's friction level g(qd) = fc + (fs - fc) exp(-(qd / vs)^2)
        [N m] per joint: the torque a joint at rest holds (fs, at qd = 0) and the Coulomb
        friction it slides at (fc, for |qd| >> vs)."""
        v = np.asarray(qd, dtype=float)
        g = np.asarray(self.fc, dtype=float)
        if self.stribeck is not None:
            fs, vs = (np.asarray(x) for x in self.stribeck)
            g = g + (fs - g) * np.exp(-(v / vs) ** 2)
        return g * np.ones_like(v)

    def stick_slip(self, deflection: Sequence[float], qd: Sequence[float]
                   ) -> tuple[np.ndarray, np.ndarray]:
        """The stick-slip law at bristle deflections d [rad] and velocities qd [rad/s]:
        (Ff [N m], stuck per joint), Ff = b + fv qd with the bristle's force b = k d + c qd
        where |b| < g(qd), else g(qd) sgn(b) + fv qd (module docstring). Raises ValueError
        without a bristle."""
        if self.bristle is None:
            raise ValueError("JointFriction.stick_slip needs a bristle (k, c), got None")
        d = np.asarray(deflection, dtype=float)
        v = np.asarray(qd, dtype=float)
        k, c = (np.asarray(x) for x in self.bristle)
        g = self.level(v)
        bristle = k * d + c * v
        stuck = np.abs(bristle) < g
        ff = np.where(stuck, bristle, g * np.sign(bristle)) + np.asarray(self.fv) * v
        return ff, stuck

    def projected(self, deflection: Sequence[float], qd: Sequence[float]) -> np.ndarray:
        """The deflections after the slip projection: |k d| <= g(qd) [rad]."""
        k = np.asarray(self.bristle[0])
        g = self.level(qd)
        return np.clip(np.asarray(deflection, dtype=float), -g / k, g / k)


def bristle_for(inertia: Sequence[float], *, period: float, omega_h: float = 1.0,
                damping_ratio: float = 1.0) -> tuple[tuple[float, float, float],
                                                     tuple[float, float, float]]:
    """A bristle (k, c) per joint whose stuck joint (inertia M [kg m^2]) rings at omega =
    omega_h / period with damping ratio ``damping_ratio``: k = M omega^2, c = 2 zeta M omega.

    The stuck joint is then x'' + 2 zeta omega x' + omega^2 x = 0, which the plant's
    fixed RK2 step h integrates stably while |1 + lambda h + (lambda h)^2 / 2| < 1 at both
    eigenvalues lambda: for zeta = 1 (a double root at -omega) while omega h < 2. The
    default omega h = 1 keeps a factor 2 from that edge. For a single joint, or decoupled
    inertias; on the coupled arm a torque on joint j meets 1 / (M^-1)_jj, less than M_jj
    (the elbow's 4.7 times less on the extended nominal arm), and the coupled modes ring
    faster still: there use :func:`bristle_for_arm` (:func:`check_rk2_stable` refuses
    this one on the SCARA arm at omega h = 1 on its smallest M_jj)."""
    m = _per_joint("inertia (for the bristle [kg m^2])", inertia)
    for name, x in (("period", period), ("omega_h", omega_h),
                    ("damping_ratio", damping_ratio)):
        if not _positive_number(x):
            raise ValueError(f"bristle_for: {name} must be a positive number, got {x!r}")
    if not all(x > 0 for x in m):
        raise ValueError(f"bristle_for: inertia must be positive [kg m^2], got {m!r}")
    omega = float(omega_h) / float(period)
    k = tuple(x * omega ** 2 for x in m)
    c = tuple(2.0 * float(damping_ratio) * x * omega for x in m)
    return k, c


class _PlantFriction(LeafSystem):
    """Input ``state`` (the plant's [q; v]), output ``tau`` = -Ff(v of the revolute joints)
    placed at the plant's velocity indices (the regularised law: no state)."""

    def __init__(self, friction: JointFriction, n_q: int, n_v: int,
                 v_index: Sequence[int]) -> None:
        super().__init__()
        self.friction = friction
        self._rows = [n_q + k for k in v_index]
        self._v_index = list(v_index)
        self._state = self.DeclareVectorInputPort("state", n_q + n_v)
        self.DeclareVectorOutputPort("tau", n_v, self._calc)

    def _ff(self, context: Context, v: np.ndarray) -> np.ndarray:
        return self.friction.friction(v)

    def _calc(self, context: Context, output: BasicVector) -> None:
        out = np.zeros(output.size())
        out[self._v_index] = -self._ff(context, self._state.Eval(context)[self._rows])
        output.SetFromVector(out)


class _StickSlipFriction(_PlantFriction):
    """The stick-slip law: continuous state d (the three bristle deflections [rad], d' = v,
    zero at the start), projected onto |k d| <= g(v) by an unrestricted update every
    ``period`` s."""

    def __init__(self, friction: JointFriction, n_q: int, n_v: int,
                 v_index: Sequence[int], period: float) -> None:
        super().__init__(friction, n_q, n_v, v_index)
        self.DeclareContinuousState(3)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._project)

    def _ff(self, context: Context, v: np.ndarray) -> np.ndarray:
        d = context.get_continuous_state_vector().CopyToVector()
        return self.friction.stick_slip(d, v)[0]

    def DoCalcTimeDerivatives(self, context: Context, derivatives) -> None:  # noqa: N802
        derivatives.get_mutable_vector().SetFromVector(self._state.Eval(context)[self._rows])

    def _project(self, context: Context, state) -> None:
        v = self._state.Eval(context)[self._rows]
        d = context.get_continuous_state_vector().CopyToVector()
        state.get_mutable_continuous_state().get_mutable_vector().SetFromVector(
            self.friction.projected(d, v))


#: The grid of (q2, q3) on which the RK2 checks look for the worst configuration (M(q)
#: does not depend on q1): 5-degree steps over a full turn.
_GRID = np.linspace(-math.pi, math.pi, 73)


def _key(bps: Sequence[float]) -> tuple[float, ...]:
    return tuple(float(x) for x in np.asarray(bps, dtype=float).ravel())


@lru_cache(maxsize=32)
def grid_inverse_inertias(bps: tuple[float, ...]) -> np.ndarray:
    """M(q)^-1 [1 / (kg m^2)] for the base parameters ``bps`` (a tuple a1..a6) on the RK2
    checks' grid, a 5-degree grid of (q2, q3) with q1 = 0: shape (73^2, 3, 3), read-only
    (cached per parameter set, since every closed loop with friction asks)."""
    q = np.array([[0.0, a, b] for a in _GRID for b in _GRID])
    inv = np.linalg.inv(dynamics.mass_matrix(q, np.asarray(bps, dtype=float)))
    inv.flags.writeable = False
    return inv


def max_inverse_inertia(bps: Sequence[float]) -> np.ndarray:
    """max over q of (M(q)^-1)_jj per joint [1 / (kg m^2)] for the base parameters ``bps``
    (a1..a6): the acceleration of joint j per N m of its own torque on the coupled arm, at
    its worst configuration (a 5-degree grid of q2, q3)."""
    inv = grid_inverse_inertias(_key(bps))
    return np.diagonal(inv, axis1=1, axis2=2).max(axis=0)


def _rk2_growth(z: np.ndarray) -> np.ndarray:
    """|1 + z + z^2 / 2|: what one RK2 step does to a mode e^(lambda t), z = lambda h."""
    return np.abs(1.0 + z + 0.5 * z * z)


def _q23(inv_index: int) -> tuple[float, float]:
    return float(_GRID[inv_index // _GRID.size]), float(_GRID[inv_index % _GRID.size])


def _fmt(x: Sequence[float]) -> str:
    return "(" + ", ".join(f"{float(v):.4g}" for v in x) + ")"


def fastest_coupled_rate(diag: Sequence[float], inv: np.ndarray) -> tuple[float, int]:
    """max over the configurations of the largest eigenvalue of M^-1 D for D = diag(``diag``)
    (non-negative) and ``inv`` the stacked M(q)^-1 [(n, 3, 3)], and the index of the
    configuration that has it: the eigenvalues of M^-1 D are those of the symmetric
    D^1/2 M^-1 D^1/2, real and non-negative. A damper D at rest decays at that rate [1/s];
    a bristle's D = K / omega^2 rings at omega times its square root."""
    root = np.sqrt(np.asarray(diag, dtype=float))
    top = np.linalg.eigvalsh(root[:, None] * inv * root[None, :])[:, -1]
    i = int(np.argmax(top))
    return float(top[i]), i


def _check_damper(friction: JointFriction, bps: Sequence[float], h: float) -> None:
    """The regularised law at rest: a damper C = diag(max(fc, fs) / eps + fv) on the
    coupled arm, v' = -M^-1 C v; its rates are the eigenvalues mu of M^-1 C (those of
    C^1/2 M^-1 C^1/2: real, non-negative), and RK2 needs h mu < 2 for every one."""
    inv = grid_inverse_inertias(_key(bps))
    eps = friction.velocity_tolerance
    slope = np.asarray(friction.static_friction) / eps + np.asarray(friction.fv)
    diag = np.diagonal(inv, axis1=1, axis2=2).max(axis=0)
    for j, name in enumerate(REVOLUTE_JOINTS):
        if h * diag[j] * slope[j] >= 2.0:
            level = friction.static_friction[j]
            cap = (2.0 / (h * diag[j]) - friction.fv[j]) * eps
            raise ValueError(
                f"joint_friction: the {name}'s friction at rest, {level:g} N m (with fv "
                f"{friction.fv[j]:g} N m s/rad), is a damper of slope {slope[j]:.4g} "
                f"N m s/rad inside the sign's tolerance {eps:g} rad/s, which the plant's "
                f"fixed {1e3 * h:g} ms RK2 step cannot integrate on this arm (max_q "
                f"(M^-1)_jj = {diag[j]:.4g} 1/(kg m^2)): the joint would chatter. "
                + (f"Keep max(fc, fs) below {cap:.4g} N m" if cap > 0.0 else
                   f"Keep fv below {2.0 / (h * diag[j]):.4g} N m s/rad (fv alone is too "
                   "large)")
                + ", or raise velocity_tolerance, or the sample rate (a shorter step)")
    rate, worst = fastest_coupled_rate(slope, inv)
    if h * rate < 2.0:
        return
    root = np.sqrt(slope)
    modes = np.linalg.eigh(root[:, None] * inv[worst] * root[None, :])[1]
    joint = REVOLUTE_JOINTS[int(np.argmax(np.abs(modes[:, -1])))]
    q2, q3 = _q23(worst)
    raise ValueError(
        f"joint_friction: together, the friction at rest (max(fc, fs) = "
        f"{_fmt(friction.static_friction)} N m, with fv {_fmt(friction.fv)} N m s/rad) is "
        f"a damper inside the sign's tolerance {eps:g} rad/s whose fastest mode on the "
        f"coupled arm decays at {rate:.4g} 1/s (at q2 = {q2:.3g}, q3 = {q3:.3g} rad, mostly "
        f"the {joint}); the plant's fixed {1e3 * h:g} ms RK2 step needs below "
        f"{2.0 / h:.4g} 1/s: the stopped joints would chatter. Each joint alone is within "
        f"its limit; scale max(fc, fs) and fv together by at most {2.0 / (h * rate):.3g}, "
        "or raise velocity_tolerance, or the sample rate (a shorter step)")


def _check_bristle(friction: JointFriction, bps: Sequence[float], h: float) -> None:
    """The stick-slip law stuck: the bristle (K, C) with fv on the coupled arm,
    q'' = -M^-1 (K q + (C + Fv) q'); RK2 needs |1 + z + z^2 / 2| < 1 at z = lambda h for
    every eigenvalue lambda of [[0, I], [-M^-1 K, -M^-1 (C + Fv)]]."""
    inv = grid_inverse_inertias(_key(bps))
    k, c = (np.asarray(x, dtype=float) for x in friction.bristle)
    damping = c + np.asarray(friction.fv)
    a = np.zeros((inv.shape[0], 6, 6))
    a[:, :3, 3:] = np.eye(3)
    a[:, 3:, :3] = -inv * k[None, None, :]
    a[:, 3:, 3:] = -inv * damping[None, None, :]
    lam, vec = np.linalg.eig(a)
    growth = _rk2_growth(lam * h)
    worst = int(np.argmax(growth.max(axis=1)))
    mode = int(np.argmax(growth[worst]))
    g = float(growth[worst, mode])
    if g < 1.0:
        return
    # the mode's angles weighted by sqrt(k): the share of its bristle energy per joint
    joint = REVOLUTE_JOINTS[int(np.argmax(np.sqrt(k) * np.abs(vec[worst, :3, mode])))]
    q2, q3 = _q23(worst)
    z = lam[worst, mode]
    raise ValueError(
        f"joint_friction: stuck, the bristle (k = {_fmt(k)} N m/rad, c = {_fmt(c)} N m "
        f"s/rad, with fv {_fmt(friction.fv)} N m s/rad) rings on the coupled arm at up to "
        f"lambda = {z.real:.4g}{z.imag:+.4g}j 1/s (at q2 = {q2:.3g}, q3 = {q3:.3g} rad, "
        f"mostly the {joint}), which the plant's fixed {1e3 * h:g} ms RK2 step grows by "
        f"{g:.4g} per step (stable below 1): the stuck joints would ring until the slip "
        "projection clips them, and ring. Size it on the arm with "
        "bristle_for_arm(bps, period=...) at omega_h <= 1 and damping_ratio 1 (bristle_for "
        "takes a single joint's inertia, which the coupled arm's 1 / (M^-1)_jj undercuts), "
        "or raise the sample rate")


def check_rk2_stable(friction: JointFriction, bps: Sequence[float], step_s: float) -> None:
    """Refuse a friction law the plant's fixed RK2 step h cannot integrate at rest.

    The regularised law: inside |v| < eps it is a damper of slope c_j = max(fc, fs) / eps
    + fv per joint, which the coupled arm turns into decay rates, the eigenvalues of
    M^-1 C; RK2 stays stable while h times the largest is below 2, at every configuration.
    One joint alone needs h c_j max_q (M^-1)_jj < 2 (the nominal arm: 5.2 / 1.2 / 0.38 N m
    without fv); several joints at rest together need more, as the coupled modes decay
    faster than any one diagonal entry says. Past it the stopped joints do not diverge:
    they chatter in a limit cycle around eps (a stopped elbow at 0.016 rad/s with fc = 1.3
    N m on the extended nominal arm), which no safety stop sees.

    The stick-slip law: stuck, the bristle is a spring k and damper c (with fv) per joint;
    every mode of the coupled arm's [[0, I], [-M^-1 K, -M^-1 (C + Fv)]] must be shrunk by
    one RK2 step, |1 + lambda h + (lambda h)^2 / 2| < 1. Past it the stuck joints ring up
    until the slip projection clips the bristle and they ring (the single-joint
    :func:`bristle_for` on the arm's smallest M_jj grows 21 to 59 times per step at
    omega h = 1 between Table 2.2's columns); :func:`bristle_for_arm` sizes it on the arm.

    Both on a 5-degree grid of (q2, q3) for the base parameters ``bps``; ValueError naming
    the joint (the one that dominates the offending mode), its configuration and what the
    step allows."""
    h = float(step_s)
    if friction.bristle is None:
        _check_damper(friction, bps, h)
    else:
        _check_bristle(friction, bps, h)


def _worst_unit_mode(omega_h: float, zeta: float) -> tuple[float, float]:
    """The largest RK2 growth |1 + z + z^2 / 2| over the modes s^2 + 2 zeta omega mu s +
    omega^2 mu (z = s h, omega h = ``omega_h``) for mu on a fine grid of (0, 1], and its
    mu: what a bristle of :func:`bristle_for_arm` gives its stuck modes."""
    mu = np.concatenate([np.geomspace(1e-6, 1e-2, 200), np.linspace(1e-2, 1.0, 2000)])
    root = np.sqrt((zeta * mu) ** 2 - mu + 0j)
    z = np.stack([omega_h * (-zeta * mu + root), omega_h * (-zeta * mu - root)])
    g = _rk2_growth(z).max(axis=0)
    i = int(np.argmax(g))
    return float(g[i]), float(mu[i])


def bristle_for_arm(bps: Sequence[float], *, period: float, omega_h: float = 1.0,
                    damping_ratio: float = 1.0) -> tuple[tuple[float, float, float],
                                                         tuple[float, float, float]]:
    """A bristle (k, c) per joint whose stuck coupled arm rings at most at omega =
    omega_h / period, its stiffest mode with damping ratio ``damping_ratio``.

    ``bps``: the base parameters a1..a6 of the arm (shape (6,)), or several sets (shape
    (n, 6); the bristle then suits the worst of them, e.g. the plants between Table 2.2's
    columns). k = omega^2 D and c = 2 zeta omega D with D = alpha diag(1 / max_q
    (M^-1)_jj): the inertia each joint's torque meets at its worst configuration, scaled by
    alpha = 1 / max_q lambda_max(D0^1/2 M^-1 D0^1/2) <= 1 so that no coupled mode is
    stiffer than omega. With K and C both proportional to D the stuck arm's modes are
    s^2 + 2 zeta omega mu s + omega^2 mu = 0 for the eigenvalues mu in (0, 1] of M^-1 D:
    at most omega, damped at zeta sqrt(mu) <= zeta (the softest modes least); for zeta = 1
    the plant's RK2 step shrinks every one while omega h < 2 (the default omega h = 1
    keeps a factor 2). Below zeta = 1 the light damping of the soft modes narrows that:
    a (omega_h, damping_ratio) for which some mu in (0, 1] is grown by one RK2 step of
    ``period`` is a ValueError naming both (omega h = 1.9 needs zeta >= 0.43;
    :func:`check_rk2_stable` then checks the result on the grid)."""
    sets = np.asarray(bps, dtype=float)
    if sets.ndim == 1:
        sets = sets[None, :]
    if sets.ndim != 2 or sets.shape[1] != 6 or sets.shape[0] == 0 \
            or not np.all(np.isfinite(sets)):
        raise ValueError(f"bristle_for_arm: bps must be 6 finite base parameters a1..a6 "
                         f"(or rows of them), got {bps!r}")
    for name, x in (("period", period), ("omega_h", omega_h),
                    ("damping_ratio", damping_ratio)):
        if not _positive_number(x):
            raise ValueError(f"bristle_for_arm: {name} must be a positive number, got "
                             f"{x!r}")
    growth, mu = _worst_unit_mode(float(omega_h), float(damping_ratio))
    if growth >= 1.0:
        raise ValueError(
            f"bristle_for_arm: omega_h = {omega_h!r} with damping_ratio = "
            f"{damping_ratio!r} leaves a stuck mode (mu = {mu:.3g} of the stiffest) that one "
            f"RK2 step of the period grows by {growth:.4g}: lower omega_h or "
            "bring damping_ratio toward 1")
    invs = []
    for row in sets:
        inv = grid_inverse_inertias(_key(row))
        if not np.all(np.isfinite(inv)) or np.any(np.linalg.eigvalsh(inv)[:, 0] <= 0.0):
            raise ValueError(f"bristle_for_arm: the base parameters "
                             f"{tuple(float(x) for x in row)!r} give a "
                             "mass matrix that is not positive definite on the grid")
        invs.append(inv)
    inv = np.concatenate(invs)
    d0 = 1.0 / np.diagonal(inv, axis1=1, axis2=2).max(axis=0)
    d = d0 / fastest_coupled_rate(d0, inv)[0]
    omega = float(omega_h) / float(period)
    k = tuple(float(x) * omega ** 2 for x in d)
    c = tuple(2.0 * float(damping_ratio) * float(x) * omega for x in d)
    return k, c


def make_joint_friction(friction: JointFriction, *, n_positions: int = 3,
                        n_velocities: int = 3, v_index: Sequence[int] = (0, 1, 2),
                        period: float = 1e-3, name: str = "joint_friction") -> LeafSystem:
    """The arm's joint friction as a named system for the MultibodyPlant.

    Input ``state``: the plant's [q; v] (``n_positions``, ``n_velocities``; the revolute
    joints at ``v_index``); output ``tau`` [N m]: -Ff(v) on the revolute joints (for the plant's
    applied generalized force input). With a bristle the system holds the deflections d
    [rad] as continuous state (zero at the start) and projects them every ``period`` [s]
    (the servo period; the plant's fixed RK2 steps divide it, at most 1 ms each:
    :func:`scara_drake.simulation.plant_step_s`). Raises ValueError if ``friction`` is not a
    :class:`JointFriction` or ``period`` is not positive.
    """
    if not isinstance(friction, JointFriction):
        raise ValueError(f"joint_friction must be a JointFriction, got "
                         f"{type(friction).__name__}")
    if not _positive_number(period):
        raise ValueError(f"joint_friction period must be a positive number [s], got "
                         f"{period!r}")
    system = _PlantFriction(friction, n_positions, n_velocities, v_index) \
        if friction.bristle is None else \
        _StickSlipFriction(friction, n_positions, n_velocities, v_index, float(period))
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
