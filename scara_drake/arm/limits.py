"""What an arm's file says about its joints' drives: effort and velocity limits, reflected
inertia (issue 23: the hardware "read from the file where present").

Per used joint, in this order of precedence for the effort limit [N m or N]:

1. a Drake ``JointActuator`` on the joint with a finite ``effort_limit()``: a URDF
   ``<transmission>``'s actuator (its limit is the joint's ``<limit effort>``) or an SDF
   joint with an ``<effort>`` (Drake makes the actuator);
2. else the file's own element: URDF ``<joint><limit effort="..."/>`` (Drake keeps no
   actuator without a transmission, so the value is read from the XML), SDF
   ``<joint><axis><limit><effort>``;
3. else none (``effort`` None).

:class:`~scara_drake.systems.arm_blocks.ArmHardware`'s DAC full scale defaults to case 1
only (``JointFileLimits.actuated``) and to its stated rule elsewhere: URDF requires
``<limit effort>`` on every revolute and prismatic joint, so a bare one (case 2, no
``<transmission>``) is often a placeholder -- our own PUMA file's ``effort="1000"`` is one,
and a 1000 N m full scale (0.03 N m per count) would make its wrist, 4e-5 kg m^2 without
armature, track 240x worse. ``ArmHardware(torque_limit="file")`` takes case 2 as well.

An effort that is not a number (NaN too) makes :func:`~scara_drake.arm.load_arm` raise
``ValueError`` naming the joint (Drake would refuse it without naming it); one that is zero
or negative in a URDF raises ``ValueError`` naming the joint here when it is read as a
limit (the DAC's full scale must be positive; such a file still loads for its dynamics), as
does zero in an SDF, where a negative value is SDFormat's "not enforced" (its default -1)
and counts as none; +inf counts as none. The DAC's default reads actuators only
(``file_limits(arm, check_bare=False)``): there an SDF ``<effort>0</effort>``, SDFormat's
passive joint, is no limit, not an error.
The velocity limit (Drake's ``Joint.velocity_upper_limits()``, from URDF ``velocity`` or SDF
``<velocity>``; None when infinite) is reported, not used by the loop. The reflected inertia
is :attr:`Arm.reflected_inertia` (``drake:rotor_inertia * drake:gear_ratio^2``).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from .model import Arm

__all__ = ["JointFileLimits", "file_limits", "position_limits"]


@dataclass(frozen=True)
class JointFileLimits:
    """One joint's drive data from the file (module docstring): ``effort`` [N m or N] and
    ``effort_source`` (where it came from, or why there is none), ``velocity`` [rad/s or
    m/s] (None: none in the file), ``reflected_inertia`` [kg m^2 or kg]."""

    joint: str
    effort: float | None
    effort_source: str
    velocity: float | None
    reflected_inertia: float
    #: True when ``effort`` is a Drake actuator's (a URDF ``<transmission>``, an SDF joint's
    #: ``<effort>``): what the DAC's full scale defaults to; False for a URDF's bare
    #: ``<limit effort>``, which the format requires on every revolute joint and which is
    #: therefore often a placeholder (``ArmHardware(torque_limit="file")`` takes it too).
    actuated: bool = False


def _number(text: str | None) -> float:
    try:
        return float(text) if text is not None else math.nan
    except ValueError:
        return math.nan


def _xml_efforts(arm: Arm) -> dict[str, tuple[str, float, str]]:
    """joint name -> (the element's text, its value, a description) for every joint
    element of the file with an effort (URDF attribute or SDF element)."""
    root = ET.parse(arm.chain.path).getroot()
    urdf = arm.chain.path.suffix.lower() == ".urdf"
    out = {}
    for joint in root.iter("joint"):
        name = joint.get("name")
        if name is None or joint.get("type") is None:     # a <transmission>'s <joint>
            continue
        if urdf:
            limit = joint.find("limit")
            text = None if limit is None else limit.get("effort")
            where = '<limit effort="...">'
        else:
            effort = joint.find("axis/limit/effort")
            text = None if effort is None else (effort.text or "").strip()
            where = "<axis><limit><effort>"
        if text is not None:
            out[name] = (text, _number(text), where)
    return out


def _actuator_effort(arm: Arm, k: int) -> tuple[float, str] | None:
    plant = arm.chain.plant
    joint = arm.chain.joints[k]
    for a in plant.GetJointActuatorIndices():
        act = plant.get_joint_actuator(a)
        if act.joint().index() == joint.index() and math.isfinite(act.effort_limit()):
            return float(act.effort_limit()), f"file: actuator {act.name()!r} effort_limit"
    return None


def _check_effort(arm: Arm, joint: str, text: str, value: float, urdf: bool) -> None:
    bad = math.isnan(value) or value == 0.0 or (urdf and value < 0.0)
    if bad:
        raise ValueError(f"{arm.chain.path.name}: joint {joint!r}: effort limit {text!r} must "
                         f"be a positive number [N m or N] (the DAC's full scale); fix the "
                         f"file or pass ArmHardware(torque_limit=...)")


def file_limits(arm: Arm, *, check_bare: bool = True) -> tuple[JointFileLimits, ...]:
    """Per joint of ``arm`` (base to tip) its file's effort and velocity limits and
    reflected inertia (module docstring); a bad effort raises ``ValueError`` naming it.
    ``check_bare=False``: a joint element's effort that is no positive limit (an SDF
    ``<effort>0</effort>``, SDFormat's mark of a passive joint) gives ``effort`` None
    instead (what the DAC's default full scale, which reads actuators only, needs)."""
    xml = _xml_efforts(arm)
    urdf = arm.chain.path.suffix.lower() == ".urdf"
    reflected = arm.reflected_inertia
    out = []
    for k, joint in enumerate(arm.chain.joints):
        name = joint.name()
        effort: float | None = None
        source, actuated = "none in the file", False
        if name in xml:
            text, value, where = xml[name]
            if check_bare:
                _check_effort(arm, name, text, value, urdf)
            elif not value > 0.0:
                source = f"file: joint {name!r} {where} = {text!r}, not a limit"
            if math.isfinite(value) and value > 0.0:
                effort, source = value, f"file: joint {name!r} {where}"
        act = _actuator_effort(arm, k)
        if act is not None:
            (effort, source), actuated = act, True
            _check_effort(arm, name, repr(effort), effort, True)
        v = float(joint.velocity_upper_limits()[0])
        out.append(JointFileLimits(name, effort, source, v if math.isfinite(v) else None,
                                   float(reflected[k]), actuated))
    return tuple(out)


def position_limits(arm: Arm) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) (n,) position limits of ``arm``'s joints [rad or m], base to tip, from
    its file (URDF ``<limit lower upper>``, SDF ``<axis><limit><lower>/<upper>``, as Drake
    reads them); -inf / +inf where the file sets none (a URDF ``continuous`` joint). The
    plant does not enforce them (a continuous MultibodyPlant ignores joint limits): the
    loop's builder refuses a move beyond them and a run that passes one stops there, as the
    SCARA's stoppers (:func:`scara_drake.simulation.simulate_arm`)."""
    lo = np.array([float(j.position_lower_limits()[0]) for j in arm.chain.joints])
    hi = np.array([float(j.position_upper_limits()[0]) for j in arm.chain.joints])
    return lo, hi
