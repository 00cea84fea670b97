"""Load a fixed-base serial arm from a URDF or SDF file (issue 23; the report's model, ch. 2,
generalised from the SCARA's three links to any chain of revolute and prismatic joints).

:func:`load_chain` parses the file with Drake's ``Parser`` into a ``MultibodyPlant`` and
checks everything the rest of :mod:`scara_drake.arm` relies on, so that a file that is not
a serial arm fails here with a one-line ``ValueError`` naming the file and the element:

* the file exists and is ``.urdf`` or ``.sdf``;
* no free (floating-base) body: a URDF's root link is the fixed base (the URDF convention,
  as Pinocchio's ``buildModel`` and MATLAB's ``importrobot``); an SDF model must be attached
  to ``world`` by a joint (SDFormat's convention: an unattached model is free); a URDF
  ``floating`` or ``planar`` joint is refused;
* only revolute (URDF ``continuous`` too), prismatic and fixed joints, and no used joint
  that mimics another or is mimicked (``<mimic>``: Drake's continuous plant ignores it);
* the moving joints form one chain (no branch), and ``joints=`` lies on it, base to tip;
* every moving link (the child of a used joint) has an ``<inertial>`` with a positive mass
  and an ``<inertia>`` that writes ixx, iyy and izz (SDFormat would take 1 kg m^2 for each
  left out), positive principal moments that satisfy the triangle inequality;
* a body welded to a moving link (merged into it) has a valid written inertial: no
  negative moment, the triangle inequality, no zero mass with a non-zero inertia (Drake
  would replace each with a made-up inertia and only warn), and in an SDF an
  ``<inertial>`` with its mass and moments (SDFormat's defaults are 1 kg and 1 kg m^2;
  a URDF part without one is massless, as in Pinocchio);
* no moving link has SDFormat's ``<gravity>false</gravity>`` (Drake ignores it);
* a joint's effort limit, where given, is a number (:mod:`.limits` reads it).

Reflected rotor inertia (an actuator's ``drake:rotor_inertia`` and ``drake:gear_ratio``,
URDF ``<transmission><actuator>``) is Drake's: its ``MultibodyPlant`` adds
``rotor_inertia * gear_ratio^2`` to the joint's diagonal of M (and so to the inverse
dynamics); :attr:`Chain.reflected_inertia` holds it per used joint, a known constant of the
arm (not an inertial parameter of a link: App. G's model error does not scale it).

Gravity is the file's: SDFormat ``<world><gravity>`` (which Drake ignores, so it is read
here), otherwise Drake's default -9.81 m/s^2 along z (URDF has no gravity element).
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

SUPPORTED_SUFFIXES = (".urdf", ".sdf")
MOVING_TYPES = ("revolute", "prismatic")
_FLOATING_TYPES = ("quaternion_floating", "rpy_floating")


@dataclass(frozen=True, eq=False)
class Chain:
    """The parsed, checked arm: Drake plant (finalised, shared) and its chain's indices.

    ``joints`` are the used joints base to tip; ``bodies`` every body that moves with them
    (the links, and bodies welded or held by a locked joint to them); ``links[i]`` the
    child body of ``joints[i]``. Unused joints are locked at their default position.
    """

    path: Path
    plant: MultibodyPlant
    joints: tuple            # Drake Joint objects
    bodies: tuple            # Drake RigidBody objects that move
    links: tuple             # child body of each used joint
    q_default: np.ndarray    # full position vector of the plant (locked joints' values)
    gravity: np.ndarray      # (3,) in the world frame
    reflected_inertia: np.ndarray | None = None   # (n,) rotor_inertia * gear_ratio^2


def _fail(path: Path, what: str) -> ValueError:
    return ValueError(f"{path.name}: {what}")


def _check_file(path: str | os.PathLike) -> Path:
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"arm file not found: {str(p)!r}")
    if p.suffix.lower() not in SUPPORTED_SUFFIXES:
        raise ValueError(f"{p.name}: unsupported file type {p.suffix!r} (use .urdf or .sdf)")
    return p


def _xml(path: Path) -> ET.Element:
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise _fail(path, f"not well-formed XML ({exc})") from None


def _xml_links(path: Path, root: ET.Element) -> dict[str, ET.Element]:
    return {link.get("name"): link for link in root.iter("link") if link.get("name")}


def _xml_mass(path: Path, link: ET.Element) -> float | None:
    """The link's declared mass, None when it has no <inertial><mass>."""
    inertial = link.find("inertial")
    mass = None if inertial is None else inertial.find("mass")
    if mass is None:
        return None
    text = mass.get("value") if mass.get("value") is not None else mass.text
    try:
        return float(text)
    except (TypeError, ValueError):
        raise _fail(path, f"link {link.get('name')!r}: mass {text!r} is not a number") \
            from None


def _xml_inertia(link: ET.Element) -> np.ndarray | None:
    """The link's declared central inertia (3, 3) [kg m^2] as written (URDF attributes, SDF
    elements), None where it has none or an entry is missing or no number (Drake's values
    are checked then). Drake replaces an inertia that breaks the triangle inequality by a
    made-up one and only warns, so the declared numbers are checked too."""
    inertia = link.find("inertial/inertia")
    if inertia is None:
        return None
    values = []
    for name in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz"):
        child = inertia.find(name)
        text = inertia.get(name) if child is None else child.text
        try:
            values.append(float(text))
        except (TypeError, ValueError):
            return None
    xx, yy, zz, xy, xz, yz = values
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def _unwritten_moments(link: ET.Element) -> list[str]:
    """The principal moments ixx, iyy, izz the link's ``<inertial>`` leaves out (all three
    without an ``<inertia>``): the parsers fill them in silently, SDFormat with 1 kg m^2."""
    inertia = link.find("inertial/inertia")
    return [m for m in ("ixx", "iyy", "izz")
            if inertia is None or (inertia.find(m) is None and inertia.get(m) is None)]


def _check_xml(path: Path, root: ET.Element) -> None:
    """Refusals Drake would make silently (a URDF floating joint) or with a bad message."""
    for joint in root.iter("joint"):
        jtype = joint.get("type", "")
        if jtype in ("floating", "planar"):
            what = "a floating base" if jtype == "floating" else "a planar joint"
            raise _fail(path, f"joint {joint.get('name')!r} of type {jtype!r} ({what}) is "
                        f"not supported: use revolute, continuous, prismatic or fixed joints")
    for joint in root.iter("joint"):
        limit = joint.find("limit")
        effort = joint.find("axis/limit/effort")
        text = (limit.get("effort") if limit is not None else
                None if effort is None else (effort.text or "").strip())
        if text is not None and joint.get("type") is not None:
            try:
                ok = not math.isnan(float(text))
            except ValueError:
                ok = False
            if not ok:
                raise _fail(path, f"joint {joint.get('name')!r}: effort limit {text!r} is not "
                            f"a number")
    for name, link in _xml_links(path, root).items():
        mass = _xml_mass(path, link)
        if mass is not None and not (math.isfinite(mass) and mass >= 0.0):
            raise _fail(path, f"link {name!r}: mass must be positive, got {mass!r}")


def _gravity(root: ET.Element, path: Path) -> np.ndarray | None:
    world = root.find("world")
    g = None if world is None else world.find("gravity")
    if g is None:
        return None
    try:
        vec = np.array([float(x) for x in (g.text or "").split()])
    except ValueError:
        raise _fail(path, f"<gravity> {g.text!r} is not three numbers") from None
    if vec.shape != (3,) or not np.all(np.isfinite(vec)):
        raise _fail(path, f"<gravity> {g.text!r} is not three finite numbers")
    return vec


def _weld_urdf_roots(plant: MultibodyPlant, path: Path) -> None:
    """Weld a URDF's root link to the world (the URDF convention for a fixed-base arm)."""
    children = {plant.get_joint(j).child_body().index() for j in plant.GetJointIndices()}
    world = plant.world_body().index()
    roots = [plant.get_body(b) for b in _all_bodies(plant)
             if b not in children and b != world]
    if len(roots) > 1:
        raise _fail(path, f"more than one root link ({', '.join(repr(r.name()) for r in roots)})"
                    f": not a serial chain")
    for body in roots:
        plant.WeldFrames(plant.world_frame(), body.body_frame())


def _all_bodies(plant: MultibodyPlant) -> list:
    return [b for m in range(plant.num_model_instances())
            for b in plant.GetBodyIndices(ModelInstanceIndex(m))]


def _parse(path: Path, root: ET.Element) -> MultibodyPlant:
    plant = MultibodyPlant(0.0)
    try:
        Parser(plant).AddModels(str(path))
    except Exception as exc:  # Drake's parse errors are RuntimeErrors with long texts
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise _fail(path, f"Drake could not parse it: {first}") from None
    if path.suffix.lower() == ".urdf":
        _weld_urdf_roots(plant, path)
    gravity = _gravity(root, path)
    if gravity is not None:
        plant.mutable_gravity_field().set_gravity_vector(gravity)
    plant.Finalize()
    for b in plant.GetFloatingBaseBodies():
        raise _fail(path, f"link {plant.get_body(b).name()!r} is not attached to the world "
                    f"(a floating base): add a fixed joint from 'world'")
    return plant


def _parent_joint(plant: MultibodyPlant) -> dict:
    """body index -> the joint whose child it is."""
    return {plant.get_joint(j).child_body().index(): plant.get_joint(j)
            for j in plant.GetJointIndices()}


def _moving_parent(joint, parents: dict, world) -> object | None:
    """The nearest moving joint above ``joint`` (None: the world)."""
    body = joint.parent_body().index()
    while body != world:
        j = parents[body]
        if j.type_name() in MOVING_TYPES:
            return j
        body = j.parent_body().index()
    return None


def _chain(plant: MultibodyPlant, path: Path) -> list:
    """The moving joints, base to tip; a branch raises."""
    parents = _parent_joint(plant)
    world = plant.world_body().index()
    moving = []
    for j in plant.GetJointIndices():
        joint = plant.get_joint(j)
        if joint.type_name() in MOVING_TYPES:
            moving.append(joint)
    above = {j.index(): _moving_parent(j, parents, world) for j in moving}
    followers: dict = {}
    for j in moving:
        key = None if above[j.index()] is None else above[j.index()].index()
        if key in followers:
            other = followers[key]
            where = ("the world" if key is None
                     else f"joint {plant.get_joint(key).name()!r}")
            raise _fail(path, f"not a serial chain: joints {other.name()!r} and {j.name()!r} "
                        f"both follow {where} (a branch at link "
                        f"{j.parent_body().name()!r}); pass joints= to pick one path")
        followers[key] = j
    ordered, key = [], None
    while key in followers:
        ordered.append(followers[key])
        key = followers[key].index()
    return ordered


def _chain_with_branches(plant: MultibodyPlant, path: Path, names: tuple[str, ...]) -> list:
    """The named joints, checked to lie base to tip on one path."""
    parents = _parent_joint(plant)
    world = plant.world_body().index()
    chosen = []
    for name in names:
        if not plant.HasJointNamed(name):
            raise _fail(path, f"joint {name!r} not found (joints: "
                        f"{', '.join(plant.get_joint(j).name() for j in plant.GetJointIndices())})")
        joint = plant.GetJointByName(name)
        if joint.type_name() not in MOVING_TYPES:
            raise _fail(path, f"joint {name!r} of type {joint.type_name()!r} cannot be used "
                        f"(revolute or prismatic only)")
        chosen.append(joint)
    if len({j.index() for j in chosen}) != len(chosen):
        raise _fail(path, f"joints= repeats a joint: {list(names)}")
    for lower, upper in zip(chosen[:-1], chosen[1:], strict=True):
        body = upper.parent_body().index()
        ancestors = set()
        while body != world:
            j = parents[body]
            ancestors.add(j.index())
            body = j.parent_body().index()
        if lower.index() not in ancestors:
            raise _fail(path, f"joint {upper.name()!r} does not follow joint {lower.name()!r} "
                        f"on one chain: joints= must run base to tip")
    return chosen


def _moving_bodies(plant: MultibodyPlant, first) -> list:
    """Bodies below the first used joint (they move with the chain)."""
    parents = _parent_joint(plant)
    world = plant.world_body().index()
    out = []
    for b in _all_bodies(plant):
        body = b
        while body != world:
            j = parents[body]
            if j.index() == first.index():
                out.append(plant.get_body(b))
                break
            body = j.parent_body().index()
    return out


def _check_link(path: Path, body, xml_links: dict) -> None:
    name = body.name()
    element = xml_links.get(name)
    declared = None if element is None else _xml_mass(path, element)
    if element is not None and declared is None:
        raise _fail(path, f"link {name!r} moves but has no <inertial> mass")
    mass = body.default_mass() if declared is None else declared
    if not (math.isfinite(mass) and mass > 0.0):
        raise _fail(path, f"link {name!r}: mass must be positive, got {mass!r}")
    missing = None if element is None else _unwritten_moments(element)
    if missing:
        raise _fail(path, f"link {name!r} moves but its <inertial> does not give "
                    f"{', '.join(missing)} (SDFormat would take 1 kg m^2 for each, "
                    f"URDF 0)")
    inertia = body.default_spatial_inertia().CalcRotationalInertia()
    central = inertia.ShiftToCenterOfMass(mass, body.default_com())
    written = None if element is None else _xml_inertia(element)
    moments = np.linalg.eigvalsh(central.CopyToFullMatrix3() if written is None else written)
    if not np.all(moments > 0.0):
        raise _fail(path, f"link {name!r}: inertia must be positive definite, principal "
                    f"moments {moments.tolist()}")
    triangle = moments[0] + moments[1] >= moments[2] * (1.0 - 1e-12)   # ascending moments
    if not (triangle and central.CouldBePhysicallyValid()):
        raise _fail(path, f"link {name!r}: inertia breaks the triangle inequality, principal "
                    f"moments {moments.tolist()}")


def _check_mimic(path: Path, root: ET.Element, used: set[str]) -> None:
    """A joint that mimics another (URDF ``<mimic>``, SDF ``<axis><mimic>``) where either
    is used: Drake's continuous plant ignores the coupler constraint it adds (M and the
    inverse dynamics are those of free joints), and a locked follower would not follow."""
    for joint in root.iter("joint"):
        mimic = joint.find("mimic")
        mimic = joint.find("axis/mimic") if mimic is None else mimic
        if mimic is None:
            continue
        name, leader = joint.get("name"), mimic.get("joint")
        if name in used or leader in used:
            raise _fail(path, f"joint {name!r} mimics joint {leader!r} (<mimic>): coupled "
                        f"joints are not supported (Drake's plant would treat them as "
                        f"independent); remove the <mimic> or leave both out of joints=")


def _check_link_gravity(path: Path, body, xml_links: dict) -> None:
    """SDFormat's ``<link><gravity>false</gravity>`` (no gravity on the link): Drake applies
    gravity to every body and only warns, so a moving link that has it is refused."""
    element = xml_links.get(body.name())
    flag = None if element is None else element.find("gravity")
    if flag is not None and (flag.text or "").strip().lower() in ("false", "0"):
        raise _fail(path, f"link {body.name()!r}: <gravity>false</gravity> (no gravity on "
                    f"this link) is not supported: Drake applies gravity to every body; "
                    f"remove it, or set the world's <gravity> to 0 0 0 for none at all")


def _owner_link(plant: MultibodyPlant, body, links: tuple) -> object:
    """The used joint's child ``body`` is welded (or held) to."""
    parents = _parent_joint(plant)
    ids = {b.index() for b in links}
    b = body.index()
    while b not in ids:
        b = parents[b].parent_body().index()
    return plant.get_body(b)


def _check_welded(path: Path, body, owner, xml_links: dict) -> None:
    """A body merged into the moving link ``owner``: its written inertial is what is merged.

    Drake replaces an inertia that is not physically valid (a negative moment, the triangle
    inequality broken, a zero mass with a non-zero inertia) by one of its own with only a
    warning, and SDFormat gives a part without ``<inertial>`` (or without its mass or
    moments) 1 kg and 1 kg m^2; URDF (and Pinocchio) take it massless. Each of them would
    change the merged link silently, so they are refused."""
    element = xml_links.get(body.name())
    if element is None:
        return
    where = f"link {body.name()!r} (welded to the moving link {owner.name()!r})"
    sdf = path.suffix.lower() == ".sdf"
    if element.find("inertial") is None:
        if sdf:
            raise _fail(path, f"{where} has no <inertial>: SDFormat takes 1 kg and 1 kg m^2 "
                        f"for it (URDF: massless); write its <inertial> (<mass>0</mass> "
                        f"and a zero <inertia> for a massless part)")
        return
    mass = _xml_mass(path, element)
    if mass is None:
        raise _fail(path, f"{where}: its <inertial> has no <mass> (SDFormat takes 1 kg)")
    missing = _unwritten_moments(element)
    if missing:
        raise _fail(path, f"{where}: its <inertial> does not give {', '.join(missing)} "
                    f"(SDFormat would take 1 kg m^2 for each, URDF 0)")
    written = _xml_inertia(element)
    if written is None:
        return
    if mass == 0.0:
        if np.any(written != 0.0):
            raise _fail(path, f"{where}: mass 0 with a non-zero inertia "
                        f"{np.diag(written).tolist()} (Drake would replace it)")
        return
    moments = np.linalg.eigvalsh(written)
    tol = 1e-12 * max(float(np.max(np.abs(moments))), 1e-300)
    if moments[0] < -tol:
        raise _fail(path, f"{where}: inertia must be positive semi-definite, principal "
                    f"moments {moments.tolist()}")
    if moments[0] + moments[1] < moments[2] - tol:
        raise _fail(path, f"{where}: inertia breaks the triangle inequality, principal "
                    f"moments {moments.tolist()}")


def load_chain(path: str | os.PathLike, joints: tuple[str, ...] | None = None) -> Chain:
    """Parse and check ``path`` (see the module docstring); ``joints``: names base to tip."""
    p = _check_file(path)
    root = _xml(p)
    _check_xml(p, root)
    plant = _parse(p, root)
    _check_types(plant, p)
    ordered = _chain(plant, p) if joints is None else _chain_with_branches(plant, p, joints)
    if not ordered:
        raise _fail(p, "has no revolute or prismatic joint")
    _check_mimic(p, root, {j.name() for j in ordered})
    links = tuple(j.child_body() for j in ordered)
    xml_links = _xml_links(p, root)
    for body in links:
        _check_link(p, body, xml_links)
    bodies = tuple(_moving_bodies(plant, ordered[0]))
    used = {b.index() for b in links}
    for body in bodies:
        _check_link_gravity(p, body, xml_links)
        if body.index() not in used:
            _check_welded(p, body, _owner_link(plant, body, links), xml_links)
    context = plant.CreateDefaultContext()
    return Chain(path=p, plant=plant, joints=tuple(ordered), bodies=bodies, links=links,
                 q_default=np.array(plant.GetPositions(context)),
                 gravity=np.array(plant.gravity_field().gravity_vector()),
                 reflected_inertia=_reflected(plant, ordered, p))


def _reflected(plant: MultibodyPlant, joints: list, path: Path) -> np.ndarray:
    """(n,) per used joint its actuator's rotor_inertia * gear_ratio^2 (Drake's reflected
    inertia, in M's diagonal); an unused joint's actuators do not count (the joint is held at
    its default position). A used joint with two actuators raises ``ValueError``: Drake's M
    then holds only one of them, which no regressor column could match."""
    used = {j.index(): k for k, j in enumerate(joints)}
    out = np.zeros(len(joints))
    owner: dict[int, str] = {}
    for a in plant.GetJointActuatorIndices():
        act = plant.get_joint_actuator(a)
        ref = float(act.default_reflected_inertia())
        if not (math.isfinite(ref) and ref >= 0.0):
            raise _fail(path, f"actuator {act.name()!r} of joint {act.joint().name()!r}: "
                        f"reflected inertia {ref!r} must be finite and non-negative")
        k = used.get(act.joint().index())
        if k is not None:
            if k in owner:      # Drake's M takes one actuator's reflected inertia, not the sum
                raise _fail(path, f"joint {act.joint().name()!r} has two actuators "
                            f"({owner[k]!r}, {act.name()!r}): Drake's mass matrix keeps only "
                            f"one's reflected inertia; give the joint one actuator")
            owner[k] = act.name()
            out[k] = ref
    return out


def _check_types(plant: MultibodyPlant, path: Path) -> None:
    """Only revolute, prismatic and fixed joints (also where ``joints=`` leaves them)."""
    for j in plant.GetJointIndices():
        joint = plant.get_joint(j)
        if joint.type_name() in _FLOATING_TYPES:
            raise _fail(path, f"link {joint.child_body().name()!r} has a floating base")
        if joint.type_name() not in MOVING_TYPES + ("weld",):
            raise _fail(path, f"joint {joint.name()!r} of type {joint.type_name()!r} is not "
                        f"supported (revolute, prismatic or fixed only)")
