"""The :class:`Arm`: an immutable serial arm model read from a file, with its dynamics (issue 23).

The report's model (ch. 2, eq. 2.2: ``tau = M(q) qdd + h(q, qd)``) for any chain of revolute
and prismatic joints. In the manner of Pinocchio's model/data split the :class:`Arm` is a
constant (the Drake plant from :func:`load_arm`, the links' standard inertial parameters,
the names of the uncertain ones) and the Drake contexts it computes in are a hidden
workspace, made on first use per thread. ``perturbed`` and ``with_payload`` return new
arms sharing the plant; their parameters enter the workspace as Drake per-context
parameters (``SetSpatialInertiaInBodyFrame``), so nothing is re-parsed.

``inverse_dynamics`` is the rigid-body torque with gravity, ``M(q) vdot + C(q, v) v -
tau_g(q)`` (no joint damping or friction: the file's ``<dynamics>`` damping,
:attr:`Arm.joint_damping`, is not part of it; the closed loop's decoupler adds it), M
including the actuators' reflected inertia ``rotor_inertia * gear_ratio^2`` on its
diagonal where the file has Drake's rotor tags (Drake's plant adds it;
:attr:`Arm.reflected_inertia`). It is linear in the standard parameters;
:meth:`Arm.standard_regressor` gives the matrix ``Y`` with ``Y @ standard_parameters +
reflected_inertia * vdot == inverse_dynamics``, computed from Drake with unit parameter
sets (exact: one unit set per column, every other link massless).
"""

from __future__ import annotations

import math
import os
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.multibody.tree import (
    MultibodyForces,
    MultibodyForces_,
    SpatialInertia,
    SpatialInertia_,
    UnitInertia,
    UnitInertia_,
)

from ..validators import is_real_scalar
from .base import BaseParameters, base_parameters
from .inertial import (
    PHYSICAL_FIELDS,
    STANDARD_FIELDS,
    LinkGeometry,
    perturb,
    to_physical,
    to_standard,
)
from .loader import Chain, load_chain

_DIRECTION_TOL = 1e-9


# --------------------------------------------------------------------------------------
# the chain's constant data (geometry) and its per-thread workspace
# --------------------------------------------------------------------------------------
def _unit(v: np.ndarray) -> np.ndarray | None:
    n = float(np.linalg.norm(v))
    return v / n if n > _DIRECTION_TOL else None


def _geometry(chain: Chain) -> tuple[LinkGeometry, ...]:
    """Joint axis and link direction of every moving link (see :mod:`.inertial`)."""
    plant = chain.plant
    ctx = plant.CreateDefaultContext()
    out = []
    for i, (joint, link) in enumerate(zip(chain.joints, chain.links, strict=True)):
        X_BJ = plant.CalcRelativeTransform(ctx, link.body_frame(), joint.frame_on_child())
        axis_j = (joint.revolute_axis() if joint.type_name() == "revolute"
                  else joint.translation_axis())
        axis = _unit(X_BJ.rotation().matrix() @ np.asarray(axis_j))
        along = None
        if i + 1 < len(chain.joints):
            nxt = chain.joints[i + 1]
            X_BN = plant.CalcRelativeTransform(ctx, link.body_frame(), nxt.frame_on_parent())
            d = X_BN.translation() - X_BJ.translation()
            if joint.type_name() == "revolute":
                d = d - (d @ axis) * axis
            along = _unit(d)
        if along is None:
            along = np.array([1.0, 0.0, 0.0])
        out.append(LinkGeometry(link.name(), axis, along))
    return tuple(out)


class _Workspace:
    """One thread's Drake contexts of a chain: double and AutoDiff, and a zero force set."""

    def __init__(self, chain: Chain) -> None:
        plant = chain.plant
        self.plant = plant
        self.ctx = plant.CreateDefaultContext()
        self.forces = MultibodyForces(plant)
        self.params_key: object = None
        self._ad: tuple | None = None
        self.chain = chain

    def autodiff(self) -> tuple:
        """(plant, context, zero forces) in AutoDiffXd, made on first use."""
        if self._ad is None:
            plant_ad = self.plant.ToAutoDiffXd()
            self._ad = (plant_ad, plant_ad.CreateDefaultContext(), MultibodyForces_[AutoDiffXd](
                plant_ad))
        return self._ad


_WORKSPACES: dict[tuple[int, int], _Workspace] = {}
_WS_LOCK = threading.Lock()


def _workspace(chain: Chain) -> _Workspace:
    key = (id(chain), threading.get_ident())
    ws = _WORKSPACES.get(key)
    if ws is None or ws.chain is not chain:
        ws = _Workspace(chain)
        with _WS_LOCK:
            if len(_WORKSPACES) > 64:
                _WORKSPACES.clear()
            _WORKSPACES[key] = ws
    return ws


def _spatial(pi: np.ndarray, scalar: Any = None) -> Any:
    """A Drake SpatialInertia from one standard vector (10,), unchecked (unit sets too)."""
    m = float(pi[0])
    if m == 0.0:
        p, g = np.zeros(3), np.zeros(6)
    else:
        p, g = pi[1:4] / m, pi[4:10] / m
    if scalar is None:
        return SpatialInertia(m, p, UnitInertia(*g), skip_validity_check=True)
    return SpatialInertia_[scalar](scalar(m), p.astype(object) * scalar(1.0),
                                   UnitInertia_[scalar](*[scalar(x) for x in g]),
                                   skip_validity_check=True)


def _unit_sets() -> np.ndarray:
    """The ten unit sets (10, 10) whose responses, less the first's, are the columns."""
    sets = np.zeros((10, 10))
    sets[:, 0] = 1.0
    for k in range(1, 10):
        sets[k, k] = 1.0
    return sets


_UNIT_SETS = _unit_sets()


# --------------------------------------------------------------------------------------
# input checks
# --------------------------------------------------------------------------------------
def _as_states(name: str, x: Any, n: int) -> np.ndarray:
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of {n} numbers, got {x!r}") from None
    if arr.ndim not in (1, 2) or arr.shape[-1] != n:
        raise ValueError(f"{name} must have shape ({n},) or (N, {n}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def _as_error(error: Any) -> float:
    if not is_real_scalar(error):           # not "0.07", True or [0.07]
        raise ValueError(f"error must be a real number, got {error!r}")
    e = float(error)
    if not math.isfinite(e) or not 0.0 <= e < 1.0:
        raise ValueError(f"error must be in [0, 1), got {error!r}")
    return e


# --------------------------------------------------------------------------------------
# the Arm
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Arm:
    """A fixed-base serial arm (from :func:`load_arm`); immutable, workspace hidden.

    Attributes
    ----------
    standard_parameters
        (L, 10) the moving links' standard parameters (:data:`.inertial.STANDARD_FIELDS`,
        link frame, about its origin), in :attr:`link_names` order.
    uncertain_parameters
        Names of the parameters :meth:`perturbed` scales (App. G's nine for the SCARA):
        by default ``<link>.mass``, ``<link>.inertia``, ``<link>.com`` per moving link (the
        report's m_i, I_i, L_i in ``INERTIAL_FIELDS`` order; see :mod:`.inertial`).
    """

    chain: Chain = field(repr=False)
    standard_parameters: np.ndarray = field(repr=False)
    uncertain_parameters: tuple[str, ...]
    geometry: tuple[LinkGeometry, ...] = field(repr=False)

    def __post_init__(self) -> None:
        pi = np.array(self.standard_parameters, dtype=float)
        n_links = len(self.chain.links)
        if pi.shape != (n_links, 10) or not np.all(np.isfinite(pi)):
            raise ValueError(f"standard_parameters must be a finite ({n_links}, 10) array, "
                             f"got shape {pi.shape}")
        pi.setflags(write=False)
        object.__setattr__(self, "standard_parameters", pi)
        names = tuple(str(n) for n in self.uncertain_parameters)
        valid = set(self.parameter_choices())
        for name in names:
            if name not in valid:
                raise ValueError(f"unknown uncertain parameter {name!r} (use '<link>.<field>',"
                                 f" field one of {PHYSICAL_FIELDS + STANDARD_FIELDS[1:]})")
        if len(set(names)) != len(names):
            raise ValueError(f"uncertain_parameters repeats a name: {list(names)}")
        object.__setattr__(self, "uncertain_parameters", names)

    # ------------------------------------------------------------------ description
    @property
    def num_joints(self) -> int:
        """Number of joints n (the length of q, v, vdot and tau)."""
        return len(self.chain.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The joints, base to tip (the order of q)."""
        return tuple(j.name() for j in self.chain.joints)

    @property
    def joint_damping(self) -> np.ndarray:
        """(n,) the file's viscous joint damping b [N m s/rad, or N s/m for a prismatic
        joint] (URDF ``<dynamics damping>``, SDF ``<damping>``; 0 where none). Drake's plant
        applies -b v; :meth:`inverse_dynamics` (rigid body) leaves it out and the closed
        loop's decoupler adds it back (:func:`scara_drake.systems.arm_blocks.
        make_arm_decoupler`)."""
        return np.array([float(j.default_damping_vector()[0]) for j in self.chain.joints])

    @property
    def link_names(self) -> tuple[str, ...]:
        """The moving links, the child of each joint (rows of :attr:`standard_parameters`);
        a body welded to a link (or held to it by an unused, locked joint) is merged into it,
        as Pinocchio merges fixed joints."""
        return tuple(b.name() for b in self.chain.links)

    @property
    def gravity(self) -> np.ndarray:
        """Gravity [m/s^2] in the world frame, (3,)."""
        return self.chain.gravity.copy()

    @property
    def reflected_inertia(self) -> np.ndarray:
        """(n,) per joint the file's reflected rotor inertia ``rotor_inertia *
        gear_ratio^2`` [kg m^2 or kg] (Drake's ``drake:rotor_inertia`` and
        ``drake:gear_ratio``; zero without them): in M's diagonal, a known constant of the
        arm that :meth:`perturbed` leaves as it is (plant and decoupler share it)."""
        ref = self.chain.reflected_inertia
        return np.zeros(self.num_joints) if ref is None else np.array(ref, dtype=float)

    def standard_names(self) -> tuple[str, ...]:
        """Names of the columns of :meth:`standard_regressor`: ``<link>.<field>``."""
        return tuple(f"{b}.{f}" for b in self.link_names for f in STANDARD_FIELDS)

    def parameter_choices(self) -> tuple[str, ...]:
        """Every name :attr:`uncertain_parameters` may hold."""
        moving = tuple(g.name for g in self.geometry)
        phys = tuple(f"{b}.{f}" for b in moving for f in PHYSICAL_FIELDS)
        std = tuple(f"{b}.{f}" for b in self.link_names for f in STANDARD_FIELDS[1:])
        return phys + std

    def with_uncertain_parameters(self, names: Sequence[str]) -> Arm:
        """The same arm with another set of uncertain parameters (names as above)."""
        return Arm(self.chain, self.standard_parameters, tuple(names), self.geometry)

    # ------------------------------------------------------------------ workspace
    def _ws(self) -> _Workspace:
        ws = _workspace(self.chain)
        if ws.params_key is not self:
            _zero_bodies(self.chain, ws.ctx)
            for body, pi in zip(self.chain.links, self.standard_parameters, strict=True):
                body.SetSpatialInertiaInBodyFrame(ws.ctx, _spatial(pi))
            ws.params_key = self
        return ws

    def _full(self, q: np.ndarray) -> np.ndarray:
        qf = self.chain.q_default.copy()
        for joint, value in zip(self.chain.joints, q, strict=True):
            qf[joint.position_start()] = value
        return qf

    def _full_v(self, v: np.ndarray) -> np.ndarray:
        vf = np.zeros(self.chain.plant.num_velocities())
        vf[self._vidx] = v
        return vf

    @property
    def _vidx(self) -> np.ndarray:
        return np.array([j.velocity_start() for j in self.chain.joints])

    def _tau(self, ws: _Workspace, q, v, vdot) -> np.ndarray:
        plant, ctx = ws.plant, ws.ctx
        plant.SetPositions(ctx, self._full(q))
        plant.SetVelocities(ctx, self._full_v(v))
        tau = (plant.CalcInverseDynamics(ctx, self._full_v(vdot), ws.forces)
               - plant.CalcGravityGeneralizedForces(ctx))
        return tau[self._vidx]

    # ------------------------------------------------------------------ dynamics
    def mass_matrix(self, q: Any) -> np.ndarray:
        """M(q) (n, n), or (N, n, n) for q (N, n) (eq. 2.2)."""
        qs = _as_states("q", q, self.num_joints)
        ws = self._ws()
        idx = self._vidx
        out = []
        for qi in np.atleast_2d(qs):
            ws.plant.SetPositions(ws.ctx, self._full(qi))
            out.append(ws.plant.CalcMassMatrix(ws.ctx)[np.ix_(idx, idx)])
        return out[0] if qs.ndim == 1 else np.array(out)

    def inverse_dynamics(self, q: Any, v: Any, vdot: Any) -> np.ndarray:
        """tau = M(q) vdot + C(q, v) v - tau_g(q) (n,), or (N, n) for (N, n) inputs."""
        qs, vs, ds = self._states(q, v, vdot)
        ws = self._ws()
        out = np.array([self._tau(ws, a, b, c) for a, b, c in zip(qs, vs, ds, strict=True)])
        return out[0] if np.ndim(q) == 1 else out

    def _states(self, q: Any, v: Any, vdot: Any) -> tuple[np.ndarray, ...]:
        n = self.num_joints
        arrs = [_as_states(name, x, n) for name, x in (("q", q), ("v", v), ("vdot", vdot))]
        shapes = {a.shape for a in arrs}
        if len(shapes) != 1:
            raise ValueError(f"q, v and vdot must have the same shape, got "
                             f"{[a.shape for a in arrs]}")
        return tuple(np.atleast_2d(a) for a in arrs)

    def standard_regressor(self, q: Any, v: Any, vdot: Any) -> np.ndarray:
        """Y (n, 10 L), or (N, n, 10 L): ``Y @ standard_parameters.ravel() +
        reflected_inertia * vdot == tau`` (the links' part of the torque).

        Exact: column (link, field) is the torque of the unit set of that field on that link
        less the unit mass's (the unit mass's column less the reflected inertia's torque),
        every other link massless (the dynamics are linear in the standard parameters;
        Drake's inertias are set unchecked).
        """
        qs, vs, ds = self._states(q, v, vdot)
        ws = _workspace(self.chain)
        ws.params_key = None
        zero = _spatial(np.zeros(10))
        _zero_bodies(self.chain, ws.ctx)
        L = len(self.chain.links)
        reflected = self.reflected_inertia
        Y = np.empty((qs.shape[0], self.num_joints, L, 10))
        for k, body in enumerate(self.chain.links):
            for f, unit in enumerate(_UNIT_SETS):
                body.SetSpatialInertiaInBodyFrame(ws.ctx, _spatial(unit))
                Y[:, :, k, f] = [self._tau(ws, a, b, c) for a, b, c in zip(qs, vs, ds,
                                                                          strict=True)]
            Y[:, :, k, 1:] -= Y[:, :, k, :1]
            Y[:, :, k, 0] -= reflected * ds
            body.SetSpatialInertiaInBodyFrame(ws.ctx, zero)
        Y = Y.reshape(qs.shape[0], self.num_joints, 10 * L)
        return Y[0] if np.ndim(q) == 1 else Y

    def rest_terms(self, q: Any) -> dict[str, np.ndarray]:
        """Per standard parameter at rest at q (exact, AutoDiffXd in q): the linearisation's
        ingredients of the computed-torque loop (App. G; :mod:`.decoupling`).

        ``mass`` (P, n, n): M's columns (``M = pi @ mass + diag(reflected_inertia)``);
        ``dmass`` (P, n, n, n): dM/dq_k in the last axis; ``gravity`` (P, n): the columns of
        the gravity torque ``-tau_g``; ``dgravity`` (P, n, n): its Jacobian in q;
        ``reflected`` (n,): :attr:`reflected_inertia`.
        """
        qv = _as_states("q", q, self.num_joints)
        if qv.ndim != 1:
            raise ValueError(f"q must have shape ({self.num_joints},), got {qv.shape}")
        plant, ctx, _ = _workspace(self.chain).autodiff()
        n, idx = self.num_joints, self._vidx
        qf = self._full(qv)
        q_ad = np.array([AutoDiffXd(x) for x in qf], dtype=object)
        seeds = InitializeAutoDiff(qv)
        for joint, k in zip(self.chain.joints, range(n), strict=True):
            q_ad[joint.position_start()] = seeds[k, 0]
        plant.SetPositions(ctx, q_ad)
        zero = _spatial(np.zeros(10), AutoDiffXd)
        for body in self.chain.bodies:
            plant.get_body(body.index()).SetSpatialInertiaInBodyFrame(ctx, zero)
        P = 10 * len(self.chain.links)
        out = {"mass": np.empty((P, n, n)), "dmass": np.empty((P, n, n, n)),
               "gravity": np.empty((P, n)), "dgravity": np.empty((P, n, n))}
        for k, body in enumerate(self.chain.links):
            body_ad = plant.get_body(body.index())
            base = None
            for f, unit in enumerate(_UNIT_SETS):
                body_ad.SetSpatialInertiaInBodyFrame(ctx, _spatial(unit, AutoDiffXd))
                M = plant.CalcMassMatrix(ctx)[np.ix_(idx, idx)]
                g = -plant.CalcGravityGeneralizedForces(ctx)[idx]
                vals = (ExtractValue(M), ExtractGradient(M.reshape(-1)).reshape(n, n, n),
                        ExtractValue(g).reshape(n), ExtractGradient(g))
                if f == 0:
                    base = vals
                else:
                    vals = tuple(a - b for a, b in zip(vals, base, strict=True))
                for key, val in zip(("mass", "dmass", "gravity", "dgravity"), vals,
                                    strict=True):
                    out[key][10 * k + f] = val
            body_ad.SetSpatialInertiaInBodyFrame(ctx, zero)
            out["mass"][10 * k] -= np.diag(self.reflected_inertia)   # in every unit set's M
        out["reflected"] = self.reflected_inertia
        return out

    # ------------------------------------------------------------------ variations
    def corner_parameters(self, error: float, signs: Any) -> np.ndarray:
        """Standard parameters (K, L, 10) of K sign patterns (K, P) of the uncertain set."""
        e = _as_error(error)
        s = np.atleast_2d(np.asarray(signs, dtype=float))
        P = len(self.uncertain_parameters)
        if s.ndim != 2 or s.shape[1] != P or not np.all(np.isfinite(s)):
            raise ValueError(f"signs must have {P} finite entries "
                             f"({', '.join(self.uncertain_parameters)}), got shape {s.shape}")
        return perturb(self.standard_parameters, self.geometry, self.uncertain_parameters,
                       e, s)

    def perturbed(self, error: float, signs: Any) -> Arm:
        """A new Arm with the uncertain parameters scaled by ``1 + error * sign`` (App. G.1).

        ``signs`` has one entry per :attr:`uncertain_parameters` (corners +-1, interior
        points in [-1, 1]). A result with a non-positive mass or a central inertia that is
        not positive definite raises ``ValueError`` naming the link (the triangle
        inequality is not required of a model: the PUMA's link 3 breaks it at +7 %).
        """
        pi = self.corner_parameters(error, signs)[0]
        for name, row in zip(self.link_names, pi, strict=True):
            _check_physical(name, row, f"perturbed({error}, ...)")
        return Arm(self.chain, pi, self.uncertain_parameters, self.geometry)

    def with_payload(self, mass: float, offset: float | Sequence[float]) -> Arm:
        """The arm carrying a point ``mass`` [kg] on its last link (eqs. G.1-G.3).

        ``offset`` [m]: a distance along the last link's direction (the link frame's x;
        the SCARA's L_p) or a 3-vector in the last link's frame.
        """
        try:
            mp = float(mass)
        except (TypeError, ValueError):
            raise ValueError(f"payload mass must be a number [kg], got {mass!r}") from None
        if not math.isfinite(mp) or mp < 0.0:
            raise ValueError(f"payload mass must be finite and non-negative, got {mass!r}")
        off = np.asarray(offset, dtype=float)
        if off.ndim == 0:
            off = float(off) * self.geometry[-1].along
        if off.shape != (3,) or not np.all(np.isfinite(off)):
            raise ValueError(f"payload offset must be a number or 3 finite numbers [m], "
                             f"got {offset!r}")
        point = to_standard(np.array(mp), off, np.zeros((3, 3)))
        pi = self.standard_parameters.copy()
        pi[-1] = pi[-1] + point
        return Arm(self.chain, pi, self.uncertain_parameters, self.geometry)

    def base_parameters(self, *, seed: int = 0, n_states: int | None = None,
                        exclude: Sequence[str] = ()) -> BaseParameters:
        """The base parameter set (Gautier and Khalil; :func:`.base.base_parameters`)."""
        return base_parameters(self, seed=seed, n_states=n_states, exclude=exclude)


def _check_physical(link: str, pi: np.ndarray, what: str) -> None:
    """Positive mass and positive-definite central inertia (as ScaraParameters.perturbed
    checks positivity). The triangle inequality is not required: a decoupler's model is a
    set of numbers, not a body (Drake's check is skipped in the workspace)."""
    m, _, i_com = to_physical(pi)
    if not m > 0.0:
        raise ValueError(f"{what} makes link {link!r}'s mass {float(m):g}, which must be "
                         f"positive")
    moments = np.linalg.eigvalsh(i_com)
    if np.any(moments <= 0.0):
        raise ValueError(f"{what} makes link {link!r}'s central inertia not positive "
                         f"definite (principal moments {moments.tolist()})")


def _zero_bodies(chain: Chain, ctx: Any) -> None:
    """Every moving body massless in ``ctx`` (the links' composites are set after this)."""
    zero = _spatial(np.zeros(10))
    for body in chain.bodies:
        body.SetSpatialInertiaInBodyFrame(ctx, zero)


def _owner(chain: Chain, body: Any) -> int:
    """Index of the link ``body`` moves rigidly with (its nearest used joint's child)."""
    plant = chain.plant
    links = {b.index(): k for k, b in enumerate(chain.links)}
    parents = {plant.get_joint(j).child_body().index(): plant.get_joint(j)
               for j in plant.GetJointIndices()}
    b = body.index()
    while b not in links:
        b = parents[b].parent_body().index()
    return links[b]


def _nominal(chain: Chain) -> np.ndarray:
    """(L, 10) the links' standard parameters, every body moving with a link merged into it
    at the default positions (Drake's ``SpatialInertia.ReExpress`` and ``Shift``)."""
    plant = chain.plant
    ctx = plant.CreateDefaultContext()
    rows = np.zeros((len(chain.links), 10))
    for body in chain.bodies:
        k = _owner(chain, body)
        link = chain.links[k]
        X_LB = plant.CalcRelativeTransform(ctx, link.body_frame(), body.body_frame())
        M_BBo_B = body.default_spatial_inertia()
        M_BLo_L = M_BBo_B.ReExpress(X_LB.rotation()).Shift(-X_LB.translation())
        m = M_BLo_L.get_mass()
        if m == 0.0:
            continue
        h = m * np.asarray(M_BLo_L.get_com())
        J = M_BLo_L.CalcRotationalInertia().CopyToFullMatrix3()
        rows[k] += np.concatenate([[m], h, J[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]])
    return rows


def load_arm(path: str | os.PathLike, *, joints: Sequence[str] | None = None) -> Arm:
    """A fixed-base serial arm from a URDF or SDF file (Drake's ``Parser``).

    ``joints``: the joint names to use, base to tip (default: the whole chain from the
    base); other joints are held at their default positions. Gravity is the file's world's
    (URDF: -9.81 m/s^2 along z). A file that does not exist, is not a serial chain, has a
    floating base, a joint type other than revolute / prismatic / fixed, or a moving link
    without a positive mass and a written inertia (ixx, iyy, izz: SDFormat would take
    1 kg m^2 for one left out) gets a one-line ``ValueError`` naming the file and the
    element (:mod:`.loader`).
    """
    if isinstance(joints, str | bytes):
        raise ValueError(f"joints must be a sequence of joint names, base to tip, got the "
                         f"string {joints!r} (one joint: [{joints!r}])")
    names = None if joints is None else tuple(str(j) for j in joints)
    if names is not None and not names:
        raise ValueError("joints must name at least one joint, got []")
    chain = load_chain(path, names)
    geometry = _geometry(chain)
    uncertain = tuple(f"{g.name}.{f}" for g in geometry for f in PHYSICAL_FIELDS)
    return Arm(chain, _nominal(chain), uncertain, geometry)
