"""Physical parameters of the SCARA (report section 2.2, Table K.4, eqs. 2.4 and G.1-G.3).

The nominal numbers live in one place, ``sdf/scara.sdf``; :meth:`ScaraParameters.nominal`
reads them from there through Drake's parser, so the analytic model, the controller's model
and the simulated plant can never silently disagree about the nominal robot.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from .validators import is_real_scalar

#: The nine inertial parameters in the order of :meth:`ScaraParameters.perturbed`
#: (the report's App. G varies exactly these; R1 and R2 are known accurately).
INERTIAL_FIELDS: tuple[str, ...] = ("m1", "I1", "L1", "m2", "I2", "L2", "m3", "I3", "L3")

#: Names of the SDF joints, in the order the library uses for the revolute joints.
REVOLUTE_JOINTS: tuple[str, ...] = ("shoulder", "elbow", "wrist")
VERTICAL_JOINT = "vertical"
LINK_BODIES: tuple[str, ...] = ("link1", "link2", "link3")
CARRIAGE_BODY = "carriage"
END_EFFECTOR_FRAME = "end_effector"


def default_sdf_path() -> Path:
    """Path of the packaged ``scara.sdf`` (the repository's ``sdf/`` folder)."""
    try:
        path = Path(str(resources.files("scara_drake.sdf").joinpath("scara.sdf")))
        if path.is_file():
            return path
    except (ModuleNotFoundError, TypeError):  # pragma: no cover - broken install
        pass
    return Path(__file__).resolve().parent.parent / "sdf" / "scara.sdf"


def _check_sdf_path(path: str | os.PathLike | None) -> Path:
    p = default_sdf_path() if path is None else Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"SCARA model file not found: {str(p)!r}")
    return p


@dataclass(frozen=True)
class ScaraParameters:
    """Immutable parameter set of the three-link SCARA on its vertical stage.

    Units are SI. ``m_i`` [kg], ``I_i`` [kg m^2] about link i's centre of mass (vertical axis),
    ``L_i`` [m] the signed distance of that centre of mass from joint i along the link
    (negative behind the joint; link 2 points back, eq. 2.9), ``R_i`` [m] link lengths
    (``R3``: wrist axis to end-effector point, our choice, see ``sdf/scara.sdf``).
    ``m_carriage`` [kg] is the vertical carriage, so that the
    vertical axis moves :attr:`vertical_mass` = m_carriage + m1 + m2 + m3 (20.5 kg nominal).
    ``q_limit`` [rad] is the revolute range +/-q_limit, ``z_stroke`` [m] the vertical stroke.

    Every value is checked on construction; an invalid one raises ``ValueError`` naming it.
    """

    m1: float
    I1: float
    L1: float
    m2: float
    I2: float
    L2: float
    m3: float
    I3: float
    L3: float
    R1: float
    R2: float
    R3: float
    m_carriage: float
    q_limit: float = math.radians(320.0)
    z_stroke: float = 0.88

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            try:
                fvalue = float(value)
            except (TypeError, ValueError):
                raise ValueError(
                    f"ScaraParameters.{f.name} must be a real number, got {value!r}"
                ) from None
            if not math.isfinite(fvalue):
                raise ValueError(f"ScaraParameters.{f.name} must be finite, got {value!r}")
            object.__setattr__(self, f.name, fvalue)
        for name in ("m1", "m2", "m3", "m_carriage"):
            if getattr(self, name) <= 0.0:
                raise ValueError(
                    f"ScaraParameters.{name} (a mass) must be positive, got {getattr(self, name)!r}"
                )
        for name in ("I1", "I2", "I3"):
            if getattr(self, name) <= 0.0:
                raise ValueError(
                    f"ScaraParameters.{name} (an inertia) must be positive, "
                    f"got {getattr(self, name)!r}"
                )
        for name in ("R1", "R2", "q_limit", "z_stroke"):
            if getattr(self, name) <= 0.0:
                raise ValueError(
                    f"ScaraParameters.{name} must be positive, got {getattr(self, name)!r}"
                )
        if self.R3 < 0.0:
            raise ValueError(f"ScaraParameters.R3 must be non-negative, got {self.R3!r}")

    # ------------------------------------------------------------------ constructors
    @classmethod
    def nominal(cls, sdf_path: str | os.PathLike | None = None) -> ScaraParameters:
        """The nominal parameters, read from ``sdf/scara.sdf`` (Table K.4 "New").

        Raises ``FileNotFoundError`` for a missing file and ``ValueError`` for a file that
        Drake cannot parse or that lacks the SCARA's links, joints or end-effector frame.
        """
        return _read_sdf(str(_check_sdf_path(sdf_path).resolve()))

    # ------------------------------------------------------------------ derived values
    @property
    def vertical_mass(self) -> float:
        """Total mass [kg] the vertical axis moves (20.5 kg nominal, report ch. 7)."""
        return self.m_carriage + self.m1 + self.m2 + self.m3

    def inertial_vector(self) -> np.ndarray:
        """The nine inertial parameters as an array, in :data:`INERTIAL_FIELDS` order."""
        return np.array([getattr(self, n) for n in INERTIAL_FIELDS])

    def bps(self) -> np.ndarray:
        """Base parameter set a1..a6 of eq. 2.4 [kg m^2], shape (6,)."""
        m1, I1, L1, m2, I2, L2, m3, I3, L3 = self.inertial_vector()
        R1, R2 = self.R1, self.R2
        return np.array(
            [
                I1 + m1 * L1**2 + (m2 + m3) * R1**2,
                (m2 * L2 + m3 * R2) * R1,
                m3 * L3 * R1,
                m3 * L3 * R2,
                I2 + m2 * L2**2 + m3 * R2**2,
                I3 + m3 * L3**2,
            ]
        )

    # ------------------------------------------------------------------ variations
    def replace(self, **changes: float) -> ScaraParameters:
        """A copy with some fields changed (validated like the constructor)."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ValueError(f"unknown ScaraParameters field(s): {sorted(unknown)}")
        return dataclasses.replace(self, **changes)

    def perturbed(self, fraction: float, signs: Sequence[float] | np.ndarray) -> ScaraParameters:
        """Scale the nine inertial parameters by ``1 + fraction * sign`` (App. G.1).

        ``signs`` has nine entries in the order m1, I1, L1, m2, I2, L2, m3, I3, L3; corners of
        the error box are +/-1, interior points any value in [-1, 1]. R1, R2, R3 stay exact.
        A perturbation that makes a mass or an inertia non-positive raises ``ValueError``.
        """
        if not is_real_scalar(fraction):      # not "0.07", True or [0.07]
            raise ValueError(f"fraction must be a real number, got {fraction!r}")
        fraction = float(fraction)
        if not math.isfinite(fraction) or fraction < 0.0:
            raise ValueError(f"fraction must be finite and non-negative, got {fraction!r}")
        s = np.asarray(signs, dtype=float)
        if s.shape != (9,):
            raise ValueError(
                f"signs must have 9 entries (m1, I1, L1, m2, I2, L2, m3, I3, L3), "
                f"got shape {s.shape}"
            )
        if not np.all(np.isfinite(s)):
            raise ValueError(f"signs must be finite, got {s.tolist()}")
        scaled = self.inertial_vector() * (1.0 + fraction * s)
        changes = dict(zip(INERTIAL_FIELDS, scaled.tolist(), strict=True))
        for name, value in changes.items():
            if name[0] in "mI" and value <= 0.0:
                raise ValueError(
                    f"perturbed({fraction}, ...) makes {name} = {value:g}, which must be positive"
                )
        return dataclasses.replace(self, **changes)

    def with_payload(self, mass: float, distance: float) -> ScaraParameters:
        """Add a point payload ``mass`` [kg] at ``distance`` [m] from the wrist axis along link 3.

        Eqs. G.1-G.3: m3p = m3 + mp; L3p = (m3 L3 + mp Lp) / m3p;
        I3p = I3 + m3 L3^2 + mp Lp^2 - m3p L3p^2 (Huygens-Steiner). The payload also rides
        on the vertical axis, whose moved mass grows by ``mass``.
        """
        try:
            mp = float(mass)
        except (TypeError, ValueError):
            raise ValueError(f"payload mass must be a number [kg], got {mass!r}") from None
        try:
            lp = float(distance)
        except (TypeError, ValueError):
            raise ValueError(f"payload distance must be a number [m], got {distance!r}") from None
        if not math.isfinite(mp) or mp < 0.0:
            raise ValueError(f"payload mass must be finite and non-negative, got {mass!r}")
        if not math.isfinite(lp):
            raise ValueError(f"payload distance must be finite, got {distance!r}")
        m3p = self.m3 + mp
        l3p = (self.m3 * self.L3 + mp * lp) / m3p
        i3p = self.I3 + self.m3 * self.L3**2 + mp * lp**2 - m3p * l3p**2
        return dataclasses.replace(self, m3=m3p, L3=l3p, I3=i3p)

    def as_dict(self) -> dict[str, float]:
        """All fields as a plain dict (for JSON and reports)."""
        return dataclasses.asdict(self)


def make_parser(plant) -> Parser:
    """Drake's Parser for ``plant``, with a clear error where the environment stops it.

    In pydrake 1.51 a Parser cannot even be constructed with ``DRAKE_ALLOW_NETWORK=none``
    (its default package map registers the remote ``drake_models``); Meshcat alone is
    switched off with ``DRAKE_ALLOW_NETWORK=package_map``.
    """
    try:
        return Parser(plant)
    except RuntimeError as err:
        if "DRAKE_ALLOW_NETWORK" in str(err):
            raise RuntimeError(
                f"DRAKE_ALLOW_NETWORK={os.environ.get('DRAKE_ALLOW_NETWORK', '')!r} stops "
                "Drake's model parser (pydrake 1.51 needs its package map); to disable only "
                "Meshcat set DRAKE_ALLOW_NETWORK=package_map") from err
        raise


def _signed_offset(path: str, i: int, com: np.ndarray, end: np.ndarray) -> float:
    """L_i of eq. 2.4: link i's centre of mass along the link, from joint i towards its end
    (the next joint or the end-effector point; link 3 without one: its +x, as the packaged
    file), negative behind the joint. The model of App. C has no term for a centre of mass
    off that line: ValueError naming the link."""
    length = float(np.hypot(*end))
    u = end / length if length > 0.0 else np.array([1.0, 0.0])
    along = float(com @ u)
    off = float(abs(com[0] * u[1] - com[1] * u[0]))
    if off > 1e-9:
        raise ValueError(f"SCARA model file {path!r}: link{i}'s centre of mass lies {off:.3g} m "
                         f"off the line from its joint to its end; the model of eqs. 2.4 and "
                         f"C.2 needs it on that line")
    return along


@lru_cache(maxsize=8)
def _read_sdf(path: str) -> ScaraParameters:
    """Parse the SDF with Drake and extract the parameters (cached per resolved path)."""

    plant = MultibodyPlant(0.0)
    try:
        make_parser(plant).AddModels(path)
        plant.Finalize()
    except RuntimeError as err:
        raise ValueError(f"cannot parse SCARA model file {path!r}: {err}") from err
    try:
        links = [plant.GetBodyByName(n) for n in LINK_BODIES]
        carriage = plant.GetBodyByName(CARRIAGE_BODY)
        joints = [plant.GetJointByName(n) for n in REVOLUTE_JOINTS]
        vertical = plant.GetJointByName(VERTICAL_JOINT)
        ee = plant.GetFrameByName(END_EFFECTOR_FRAME)
    except RuntimeError as err:
        raise ValueError(f"SCARA model file {path!r} lacks a required element: {err}") from err

    # R1: elbow axis in link1; R2: wrist axis in link2; R3: end-effector point in link3.
    ends = [np.asarray(f.GetFixedPoseInBodyFrame().translation()[:2], dtype=float)
            for f in (joints[1].frame_on_parent(), joints[2].frame_on_parent(), ee)]
    values: dict[str, float] = {}
    for i, (body, end) in enumerate(zip(links, ends, strict=True), start=1):
        m = body.default_mass()
        com = np.asarray(body.default_com()[:2], dtype=float)
        # default_rotational_inertia() is about the body origin Bo (the joint axis);
        # shift it to the centre of mass (Huygens-Steiner about z).
        izz_bo = body.default_rotational_inertia().get_moments()[2]
        dist = float(np.hypot(com[0], com[1]))
        values[f"m{i}"] = m
        values[f"I{i}"] = izz_bo - m * dist**2
        values[f"L{i}"] = _signed_offset(path, i, com, end)
    values["R1"], values["R2"], values["R3"] = (float(np.hypot(*end)) for end in ends)
    values["m_carriage"] = carriage.default_mass()
    values["q_limit"] = float(min(min(-j.position_lower_limits()[0], j.position_upper_limits()[0])
                                  for j in joints))
    values["z_stroke"] = float(vertical.position_upper_limits()[0]
                               - vertical.position_lower_limits()[0])
    return ScaraParameters(**values)
