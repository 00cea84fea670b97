"""Seeded random serial arms written as URDF and as SDF, and their Pinocchio models.

Shared by the tests that audit :func:`scara_drake.arm.load_arm` against Pinocchio on arm
files the library has never seen (``tests/test_arm_random_pinocchio.py``,
``tests/test_arm_random_base.py``). An arm (:func:`random_arm`) is a chain of 2-6 moving
joints (revolute, continuous, prismatic) whose axes are random, non-unit vectors (URDF and
SDF take the direction), joint origins with xyz and rpy, links whose ``<inertial>`` has an
xyz and an rpy (a rotated principal frame) and a full, physically valid inertia (the
central inertia of positive second moments, so the triangle inequality holds), fixed
joints between moving links (a plate with or without mass, merged into the link it is
welded to), an optional ``world`` link welded to the base with an offset, and limits.

:func:`to_sdf` writes the same arm in SDFormat 1.9 with its own conventions: a link's pose
in the model frame or ``relative_to`` its parent link, and, where the SDF link frame is
moved by a random offset ``T`` from the URDF's, the joint pose in the child link frame
(``T^-1``) and the inertial pose in the moved link frame; some axes are written
``expressed_in="__model__"``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

_PI_PARAMS = ("m", "mcx", "mcy", "mcz", "ixx", "ixy", "iyy", "ixz", "iyz", "izz")


def rpy_matrix(rpy) -> np.ndarray:
    """URDF / SDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                              math.cos(y), math.sin(y))
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def matrix_rpy(R: np.ndarray) -> np.ndarray:
    """The inverse of :func:`rpy_matrix` (pitch inside (-pi/2, pi/2))."""
    pitch = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    roll = math.atan2(R[2, 1], R[2, 2])
    yaw = math.atan2(R[1, 0], R[0, 0])
    return np.array([roll, pitch, yaw])


def pose(xyz, rpy) -> np.ndarray:
    X = np.eye(4)
    X[:3, :3] = rpy_matrix(rpy)
    X[:3, 3] = xyz
    return X


def pose_text(X: np.ndarray) -> str:
    rpy = matrix_rpy(X[:3, :3])
    assert np.allclose(rpy_matrix(rpy), X[:3, :3], atol=1e-13)
    return " ".join(f"{x:.17g}" for x in list(X[:3, 3]) + list(rpy))


def _vec(v) -> str:
    return " ".join(f"{x:.17g}" for x in v)


@dataclass
class Link:
    name: str
    mass: float | None          # None: no <inertial> at all
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rpy: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))   # in the rpy frame


@dataclass
class Joint:
    name: str
    type: str                   # revolute, continuous, prismatic, fixed
    parent: str
    child: str
    xyz: np.ndarray
    rpy: np.ndarray
    axis: np.ndarray
    lower: float = -2.5
    upper: float = 2.5


@dataclass
class RandomArm:
    seed: int
    links: list[Link]
    joints: list[Joint]
    world_offset: np.ndarray | None      # X_W_base when a 'world' link is written
    gravity: np.ndarray                  # for the SDF world (URDF: Drake's -9.81 z)

    @property
    def moving(self) -> list[Joint]:
        return [j for j in self.joints if j.type != "fixed"]

    def link(self, name: str) -> Link:
        return next(k for k in self.links if k.name == name)


def random_inertia(rng: np.random.Generator, mass: float) -> np.ndarray:
    """A physically valid central inertia of ``mass`` in a random frame: m (tr(S) 1 - S) of
    positive second moments S (triangle inequality holds), rotated."""
    s = rng.uniform(0.002, 0.05, 3)
    R = rpy_matrix(rng.uniform(-math.pi, math.pi, 3))
    S = R @ np.diag(s) @ R.T
    return mass * (np.trace(S) * np.eye(3) - S)


def _random_link(rng, name: str, mass_range=(0.3, 4.0)) -> Link:
    m = float(rng.uniform(*mass_range))
    return Link(name, m, rng.uniform(-0.15, 0.15, 3), rng.uniform(-1.4, 1.4, 3),
                random_inertia(rng, m))


def _random_axis(rng, kind: str) -> np.ndarray:
    """Mostly oblique, non-unit; sometimes a frame axis (parallel / perpendicular pairs)."""
    if kind == "oblique":
        a = rng.normal(size=3)
        return a / np.linalg.norm(a) * rng.uniform(0.3, 3.0)
    e = np.zeros(3)
    e[int(rng.integers(3))] = rng.choice([-1.0, 1.0]) * rng.uniform(0.5, 2.0)
    return e


def random_arm(seed: int, n: int | None = None, types: tuple[str, ...] | None = None,
               aligned: bool = False) -> RandomArm:
    """A seeded random arm (see the module docstring). ``types``: the moving joints' types
    (default random); ``aligned``: joint origins (welds too) without rpy and axes along a
    frame axis (consecutive axes parallel or perpendicular)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 7)) if n is None else n
    if types is None:
        types = tuple(rng.choice(["revolute", "continuous", "prismatic"], p=[0.5, 0.25, 0.25])
                      for _ in range(n))
    links = [_random_link(rng, "base")]
    joints: list[Joint] = []
    parent = "base"
    for i, kind in enumerate(types):
        if rng.uniform() < 0.35:                  # a plate welded between moving links
            plate = (_random_link(rng, f"plate{i}", (0.05, 0.5)) if rng.uniform() < 0.7
                     else Link(f"plate{i}", None))
            links.append(plate)
            rpy = rng.uniform(-1.5, 1.5, 3)
            joints.append(Joint(f"weld{i}", "fixed", parent, plate.name,
                                rng.uniform(-0.2, 0.2, 3), 0.0 * rpy if aligned else rpy,
                                np.array([0.0, 0, 1])))
            parent = plate.name
        link = _random_link(rng, f"link{i + 1}")
        links.append(link)
        rpy = np.zeros(3) if aligned else rng.uniform(-1.5, 1.5, 3)
        axis = _random_axis(rng, "frame" if aligned else "oblique")
        joints.append(Joint(f"joint{i + 1}", str(kind), parent, link.name,
                            rng.uniform(-0.4, 0.4, 3), rpy, axis,
                            *sorted(rng.uniform(-3.0, 3.0, 2))))
        parent = link.name
    if rng.uniform() < 0.5:                       # a sensor plate at the tip
        tip = _random_link(rng, "tool_plate", (0.05, 0.5))
        links.append(tip)
        joints.append(Joint("tool_weld", "fixed", parent, tip.name, rng.uniform(-0.1, 0.1, 3),
                            rng.uniform(-1.5, 1.5, 3), np.array([0.0, 0, 1])))
    world = pose(rng.uniform(-0.5, 0.5, 3), rng.uniform(-1.0, 1.0, 3)) \
        if rng.uniform() < 0.4 else None
    gravity = (np.zeros(3) if rng.uniform() < 0.3
               else rng.normal(size=3) / 1.0 * rng.uniform(1.0, 12.0))
    return RandomArm(seed, links, joints, world, gravity)


# --------------------------------------------------------------------------------------
# writers
# --------------------------------------------------------------------------------------
def _urdf_inertial(link: Link) -> str:
    if link.mass is None:
        return ""
    I = link.inertia
    return (f'<inertial><origin xyz="{_vec(link.com)}" rpy="{_vec(link.rpy)}"/>'
            f'<mass value="{link.mass:.17g}"/>'
            f'<inertia ixx="{I[0, 0]:.17g}" iyy="{I[1, 1]:.17g}" izz="{I[2, 2]:.17g}" '
            f'ixy="{I[0, 1]:.17g}" ixz="{I[0, 2]:.17g}" iyz="{I[1, 2]:.17g}"/></inertial>')


def to_urdf(arm: RandomArm) -> str:
    out = ['<?xml version="1.0"?>', f'<robot name="random{arm.seed}">']
    if arm.world_offset is not None:
        X = arm.world_offset
        rpy = matrix_rpy(X[:3, :3])
        out.append('<link name="world"/>')
        out.append(f'<joint name="world_weld" type="fixed"><parent link="world"/>'
                   f'<child link="base"/><origin xyz="{_vec(X[:3, 3])}" rpy="{_vec(rpy)}"/>'
                   f'</joint>')
    for link in arm.links:
        out.append(f'<link name="{link.name}">{_urdf_inertial(link)}'
                   f'<visual><geometry><box size="0.05 0.05 0.05"/></geometry></visual></link>')
    for j in arm.joints:
        text = (f'<joint name="{j.name}" type="{j.type}"><parent link="{j.parent}"/>'
                f'<child link="{j.child}"/><origin xyz="{_vec(j.xyz)}" rpy="{_vec(j.rpy)}"/>')
        if j.type != "fixed":
            text += f'<axis xyz="{_vec(j.axis)}"/>'
            lim = "" if j.type == "continuous" else \
                f' lower="{j.lower:.17g}" upper="{j.upper:.17g}"'
            text += f'<limit{lim} effort="50" velocity="4"/>'
        out.append(text + "</joint>")
    out.append("</robot>")
    return "\n".join(out) + "\n"


def to_sdf(arm: RandomArm, seed: int = 0) -> str:
    """The arm in SDFormat 1.9 (see the module docstring), the world's gravity written.
    ``seed`` picks which links are posed in the model frame and which SDF link frames are
    moved from the URDF's."""
    rng = np.random.default_rng(seed)
    parent_of = {j.child: j for j in arm.joints}
    X_M: dict[str, np.ndarray] = {}           # URDF link frames in the model frame, q = 0

    def urdf_frame(name: str) -> np.ndarray:
        if name not in X_M:
            j = parent_of.get(name)
            X_M[name] = np.eye(4) if j is None else urdf_frame(j.parent) @ pose(j.xyz, j.rpy)
        return X_M[name]

    moved = {k.name: (pose(rng.uniform(-0.3, 0.3, 3), rng.uniform(-1.2, 1.2, 3))
                      if rng.uniform() < 0.6 else np.eye(4)) for k in arm.links}
    in_model = {k.name: bool(rng.uniform() < 0.5) for k in arm.links}
    base = arm.world_offset if arm.world_offset is not None else np.eye(4)
    out = ['<?xml version="1.0"?>', '<sdf version="1.9">', '<world name="w">',
           f"<gravity>{_vec(arm.gravity)}</gravity>", f'<model name="random{arm.seed}">',
           f"<pose>{pose_text(base)}</pose>"]
    for link in arm.links:
        T = moved[link.name]                   # X_urdf_sdf: the SDF link frame in the URDF's
        j = parent_of.get(link.name)
        if j is None or in_model[link.name]:
            text = f"<pose>{pose_text(urdf_frame(link.name) @ T)}</pose>"
        else:
            T_parent = moved[j.parent]
            X_PS = np.linalg.inv(T_parent) @ pose(j.xyz, j.rpy) @ T
            text = f'<pose relative_to="{j.parent}">{pose_text(X_PS)}</pose>'
        if link.mass is None:      # SDFormat's default is 1 kg: a massless plate says so
            text += ("<inertial><mass>0</mass><inertia><ixx>0</ixx><iyy>0</iyy><izz>0</izz>"
                     "<ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>")
        else:
            X_SI = np.linalg.inv(T) @ pose(link.com, link.rpy)
            I = link.inertia
            text += (f"<inertial><pose>{pose_text(X_SI)}</pose><mass>{link.mass:.17g}</mass>"
                     f"<inertia><ixx>{I[0, 0]:.17g}</ixx><iyy>{I[1, 1]:.17g}</iyy>"
                     f"<izz>{I[2, 2]:.17g}</izz><ixy>{I[0, 1]:.17g}</ixy>"
                     f"<ixz>{I[0, 2]:.17g}</ixz><iyz>{I[1, 2]:.17g}</iyz></inertia></inertial>")
        out.append(f'<link name="{link.name}">{text}</link>')
    out.append('<joint name="world_weld" type="fixed"><parent>world</parent>'
               '<child>base</child></joint>')
    for j in arm.joints:
        T = moved[j.child]
        # the joint frame is the URDF child frame: in the SDF child frame it is T^-1
        text = (f'<joint name="{j.name}" type="{"fixed" if j.type == "fixed" else j.type}">'
                f"<parent>{j.parent}</parent><child>{j.child}</child>"
                f"<pose>{pose_text(np.linalg.inv(T))}</pose>")
        if j.type != "fixed":
            lim = ("" if j.type == "continuous" else
                   f"<lower>{j.lower:.17g}</lower><upper>{j.upper:.17g}</upper>")
            if rng.uniform() < 0.3:     # the axis in the model frame instead of the joint's
                xyz = (f'<xyz expressed_in="__model__">'
                       f"{_vec(urdf_frame(j.child)[:3, :3] @ j.axis)}</xyz>")
            else:
                xyz = f"<xyz>{_vec(j.axis)}</xyz>"
            text += (f"<axis>{xyz}<limit>{lim}<effort>50</effort>"
                     f"<velocity>4</velocity></limit></axis>")
        out.append(text + "</joint>")
    out += ["</model>", "</world>", "</sdf>"]
    return "\n".join(out) + "\n"


def write(arm: RandomArm, folder: Path, kind: str = "urdf", sdf_seed: int = 0) -> Path:
    path = Path(folder) / f"random{arm.seed}.{kind}"
    path.write_text(to_urdf(arm) if kind == "urdf" else to_sdf(arm, sdf_seed))
    return path


# --------------------------------------------------------------------------------------
# Pinocchio side
# --------------------------------------------------------------------------------------
class PinArm:
    """Pinocchio's model of a URDF, with the library's q (one angle per continuous joint)
    mapped to Pinocchio's configuration (cos, sin)."""

    def __init__(self, urdf: Path, gravity=None) -> None:
        import pinocchio as pin
        self.pin = pin
        self.model = pin.buildModelFromUrdf(str(urdf))
        if gravity is not None:
            self.model.gravity.linear = np.asarray(gravity, dtype=float)
        self.data = self.model.createData()
        self.names = tuple(self.model.names[1:])

    def config(self, q: np.ndarray) -> np.ndarray:
        out = np.zeros(self.model.nq)
        for k, jm in enumerate(self.model.joints[1:]):
            if jm.nq == 2:
                out[jm.idx_q:jm.idx_q + 2] = math.cos(q[k]), math.sin(q[k])
            else:
                out[jm.idx_q] = q[k]
        return out

    def mass_matrix(self, q):
        M = self.pin.crba(self.model, self.data, self.config(q))
        return np.triu(M) + np.triu(M, 1).T

    def rnea(self, q, v, a):
        return self.pin.rnea(self.model, self.data, self.config(q), v, a).copy()

    def nle(self, q, v):
        return self.pin.nonLinearEffects(self.model, self.data, self.config(q), v).copy()

    def regressor(self, q, v, a):
        return self.pin.computeJointTorqueRegressor(self.model, self.data, self.config(q),
                                                    v, a).copy()
