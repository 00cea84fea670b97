"""The SCARA as a Drake ``MultibodyPlant`` loaded from ``sdf/scara.sdf``.

One plant per parameter set: a parameter set other than the file's is written into a copy of
the SDF text (Drake 1.51 cannot change a parsed body's default inertia), so the "true" plant of
a simulation and the model plant inside a controller can carry different parameters.
Gravity acts along -z, so only the vertical axis feels it.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import DiagramBuilder

from ..parameters import (
    CARRIAGE_BODY,
    END_EFFECTOR_FRAME,
    LINK_BODIES,
    REVOLUTE_JOINTS,
    VERTICAL_JOINT,
    ScaraParameters,
    _check_sdf_path,
    make_parser,
)

MODEL_NAME = "scara"


@dataclass(frozen=True)
class ScaraIndices:
    """Where the SCARA's joints sit in a plant's state and actuation vectors.

    ``q_revolute`` / ``v_revolute``: indices of [shoulder, elbow, wrist] in the plant's
    positions / velocities; ``q_vertical`` / ``v_vertical`` likewise for the vertical axis;
    ``u_revolute`` / ``u_vertical``: indices in the actuation input vector.
    """

    q_revolute: tuple[int, int, int]
    v_revolute: tuple[int, int, int]
    q_vertical: int | None
    v_vertical: int | None
    u_revolute: tuple[int, int, int]
    u_vertical: int | None


def scara_indices(plant: MultibodyPlant) -> ScaraIndices:
    """Index map of a plant made by :func:`make_plant` / :func:`add_scara`.

    With the vertical axis clamped the ``*_vertical`` entries are None. Another plant (an
    arm's own file parsed into a ``MultibodyPlant``) is a ValueError naming its joints: the
    blocks that read this map (``hardware.make_delay``, the vertical stage's) are the
    SCARA's; an :class:`~scara_drake.arm.Arm`'s loop is ``build_closed_loop(plant_params=arm)``.
    """
    missing = [n for n in REVOLUTE_JOINTS if not plant.HasJointNamed(n)]
    if missing:
        names = [plant.get_joint(i).name() for i in plant.GetJointIndices()]
        raise ValueError(
            f"the plant is not the SCARA's: it has no joint {', '.join(map(repr, missing))} "
            f"(the SCARA's: {', '.join(map(repr, REVOLUTE_JOINTS))}; this plant's: "
            f"{', '.join(map(repr, names))}); make the plant with make_plant / add_scara, "
            "or build an Arm's loop with build_closed_loop(plant_params=arm)")
    joints = [plant.GetJointByName(n) for n in REVOLUTE_JOINTS]
    act = {plant.get_joint_actuator(i).joint().name(): plant.get_joint_actuator(i)
           for i in plant.GetJointActuatorIndices()}
    clamped = not plant.HasJointNamed(VERTICAL_JOINT) or \
        plant.GetJointByName(VERTICAL_JOINT).num_velocities() == 0
    vert = None if clamped else plant.GetJointByName(VERTICAL_JOINT)
    return ScaraIndices(
        q_revolute=tuple(j.position_start() for j in joints),
        v_revolute=tuple(j.velocity_start() for j in joints),
        q_vertical=None if vert is None else vert.position_start(),
        v_vertical=None if vert is None else vert.velocity_start(),
        u_revolute=tuple(act[n].input_start() for n in REVOLUTE_JOINTS),
        u_vertical=None if vert is None else act[VERTICAL_JOINT].input_start(),
    )


def _fmt(x: float) -> str:
    # Plain decimals only: Drake's SDF parser refuses numpy reprs such as "np.float64(..)".
    return repr(float(x))


def _set_pose_x(elem: ET.Element, x: float) -> None:
    pose = elem.find("pose")
    vals = pose.text.split()
    vals[0] = _fmt(x)
    pose.text = " ".join(vals)


VERTICAL_MODES = ("free", "clamped")


def sdf_text(params: ScaraParameters, *, sdf_path: str | os.PathLike | None = None,
             vertical: str = "free") -> str:
    """The SDF of the SCARA with ``params`` written in (geometry, masses, inertias, limits).

    ``vertical="clamped"`` turns the vertical joint into a fixed one (the brake clamp of
    section 2.1), leaving a three-degree-of-freedom arm.
    """
    path = _check_sdf_path(sdf_path)
    return _sdf_text_cached(str(path.resolve()), params, _check_vertical(vertical))


def _check_vertical(vertical: str) -> str:
    if vertical not in VERTICAL_MODES:
        raise ValueError(f"vertical must be one of {VERTICAL_MODES}, got {vertical!r}")
    return vertical


@lru_cache(maxsize=64)
def _sdf_text_cached(path: str, params: ScaraParameters, vertical: str = "free") -> str:
    tree = ET.parse(path)
    model = tree.getroot().find("model")
    links = {link.get("name"): link for link in model.findall("link")}
    joints = {j.get("name"): j for j in model.findall("joint")}
    p = params
    masses = (p.m1, p.m2, p.m3)
    inertias = (p.I1, p.I2, p.I3)
    # Centre-of-mass offsets along each link's x axis: link 2 points back (eq. 2.9).
    coms = (p.L1, -p.L2, p.L3)
    for name, m, izz, xc in zip(LINK_BODIES, masses, inertias, coms, strict=True):
        inertial = links[name].find("inertial")
        inertial.find("mass").text = _fmt(m)
        _set_pose_x(inertial, xc)
        inertia = inertial.find("inertia")
        inertia.find("izz").text = _fmt(izz)
        inertia.find("iyy").text = _fmt(izz)
        inertia.find("ixx").text = _fmt(izz / 10.0)
    links[CARRIAGE_BODY].find("inertial").find("mass").text = _fmt(p.m_carriage)
    # Link frames at q = 0 in the model frame: elbow at x = R1, wrist at x = R1 - R2.
    _set_pose_x(links["link2"], p.R1)
    _set_pose_x(links["link3"], p.R1 - p.R2)
    for frame in model.findall("frame"):
        if frame.get("name") == END_EFFECTOR_FRAME:
            _set_pose_x(frame, p.R3)
    for name in REVOLUTE_JOINTS:
        limit = joints[name].find("axis").find("limit")
        limit.find("lower").text = _fmt(-p.q_limit)
        limit.find("upper").text = _fmt(p.q_limit)
    vlim = joints[VERTICAL_JOINT].find("axis").find("limit")
    vlim.find("upper").text = _fmt(float(vlim.find("lower").text) + p.z_stroke)
    if vertical == "clamped":
        vjoint = joints[VERTICAL_JOINT]
        vjoint.set("type", "fixed")
        vjoint.remove(vjoint.find("axis"))
    return ET.tostring(tree.getroot(), encoding="unicode")


def _add_model(plant: MultibodyPlant, params: ScaraParameters | None,
               sdf_path: str | os.PathLike | None, vertical: str = "free") -> None:
    path = _check_sdf_path(sdf_path)
    _check_vertical(vertical)
    parser = make_parser(plant)
    try:
        if params is None and vertical == "free":
            parser.AddModels(str(path))
        else:
            if params is None:
                params = ScaraParameters.nominal(path)
            parser.AddModelsFromString(sdf_text(params, sdf_path=path, vertical=vertical),
                                       "sdf")
    except RuntimeError as err:
        raise ValueError(f"cannot parse SCARA model file {str(path)!r}: {err}") from err


def _finalize(plant: MultibodyPlant) -> None:
    if plant.time_step() > 0.0:
        # Sampled output ports (abstract state) would block linearisation (DRAKE_NOTES).
        plant.SetUseSampledOutputPorts(False)
    plant.Finalize()


def _check_time_step(time_step: float) -> float:
    ts = float(time_step)
    if not np.isfinite(ts) or ts < 0.0:
        raise ValueError(f"time_step must be finite and >= 0, got {time_step!r}")
    return ts


def make_plant(params: ScaraParameters | None = None, *, time_step: float = 0.0,
               vertical: str = "free",
               sdf_path: str | os.PathLike | None = None) -> MultibodyPlant:
    """A finalized ``MultibodyPlant`` of the SCARA with ``params`` (nominal when None).

    ``time_step = 0`` gives a continuous plant (what linearisation wants); a positive step a
    discrete plant whose outputs are not sampled, so it can still be linearised.
    ``vertical="clamped"`` welds the vertical carriage (three degrees of freedom).
    """
    plant = MultibodyPlant(_check_time_step(time_step))
    plant.set_name("plant")
    _add_model(plant, params, sdf_path, vertical)
    _finalize(plant)
    return plant


def add_scara(builder: DiagramBuilder, params: ScaraParameters | None = None, *,
              time_step: float = 0.0, vertical: str = "free",
              sdf_path: str | os.PathLike | None = None):
    """Add the SCARA plant (named ``plant``) and a SceneGraph to ``builder``.

    Returns ``(plant, scene_graph)``; the plant is finalized.
    """
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, _check_time_step(time_step))
    plant.set_name("plant")
    _add_model(plant, params, sdf_path, vertical)
    _finalize(plant)
    return plant, scene_graph


#: The longest fixed RK2 step of the plant [s]: the report's 1 ms.
MAX_PLANT_STEP_S = 1e-3


def fixed_step_s(period: float, max_step_s: float = MAX_PLANT_STEP_S) -> float:
    """The plant's fixed RK2 step for a servo ``period`` [s]: the period itself up to
    ``max_step_s``, else the period split into the fewest equal steps of at most that
    (:func:`scara_drake.simulation.plant_step_s` checks its arguments and calls this)."""
    return float(period) / max(1, math.ceil(float(period) / float(max_step_s) - 1e-9))
