"""Position-dependent joint torque of the arm: the wires across each joint.

Section 2.1: every link has a stopper "such that the links cannot rotate infinitely which
prevents the electrical wires to brake": the motor, encoder and brake wires cross each
joint, and section 2.2 notes that the SolidEdge model "does not contain wires". A wire
loop bent by the joint's rotation pulls the joint back towards where it is relaxed; for
the small bend of a loop over one joint's travel, a linear spring per joint:

    tau_w,i(q_i) = -k_i (q_i - q0_i)        i = shoulder, elbow, wrist

with k_i [N m/rad] >= 0 and the neutral angle q0_i [rad]. The decoupler does not know the
wires (as it does not know the friction), so the torque stays uncompensated: the PD holds
it with a static error and the static integrator of Table 6.1, enabled when the commanded
velocity becomes zero, takes it out after a motion (the settling times of Table 6.4).

Only the change of the wire torque over a motion shows there: the arm rests at the
motion's start before it (whatever holds it there on the robot: the integrator of the
previous motion's end), so ``neutral=None`` puts q0 at the motion's start configuration
(:func:`scara_drake.build_closed_loop` does).

* :class:`JointStiffness` -- k per joint and the optional neutral angles.
* :func:`make_joint_stiffness` -- the torque as Drake's built-in
  :class:`~pydrake.systems.primitives.AffineSystem` named ``joint_stiffness`` (no state,
  feedthrough from the plant's state: scalar conversion and linearisation for free), its
  output added to the MultibodyPlant's applied generalized force.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.systems.primitives import AffineSystem

from ..validators import per_joint

__all__ = ["JointStiffness", "make_joint_stiffness"]


def _three(label: str, value, *, non_negative: bool) -> tuple[float, float, float]:
    return per_joint("JointStiffness", label, value,
                     non_negative="a wire pulls the joint back" if non_negative else None)


@dataclass(frozen=True)
class JointStiffness:
    """A linear spring per joint, tau_i = -k_i (q_i - q0_i) (module docstring).

    ``stiffness`` k [N m/rad]: 3 non-negative finite values (shoulder, elbow, wrist);
    ``neutral`` q0 [rad]: 3 finite angles, or None for the motion's start configuration
    (the closed loop resolves it). A bad value is a ValueError naming it.
    """

    stiffness: tuple[float, float, float] = (0.0, 0.0, 0.0)
    neutral: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "stiffness",
                           _three("stiffness", self.stiffness, non_negative=True))
        if self.neutral is not None:
            object.__setattr__(self, "neutral",
                               _three("neutral", self.neutral, non_negative=False))

    def torque(self, q: Sequence[float], neutral: Sequence[float] | None = None,
               ) -> np.ndarray:
        """The wires' torque -k (q - q0) [N m] at joint angles ``q`` [rad]; q0 is
        ``neutral`` if given, else the field (ValueError if both are None)."""
        q0 = self._neutral(neutral)
        qv = np.asarray(q, dtype=float)
        if qv.shape != (3,):
            raise ValueError(f"JointStiffness.torque: q must be 3 angles [rad], got {q!r}")
        return -np.asarray(self.stiffness) * (qv - q0)

    def _neutral(self, neutral: Sequence[float] | None) -> np.ndarray:
        if neutral is not None:
            return np.asarray(_three("neutral", neutral, non_negative=False))
        if self.neutral is None:
            raise ValueError("JointStiffness: neutral is None (the motion's start); pass "
                             "the neutral angles [rad]")
        return np.asarray(self.neutral)


def _check_index(label: str, index: Sequence[int], size: int) -> None:
    idx = list(index)
    if len(idx) != 3 or len(set(idx)) != 3 or not all(
            isinstance(i, int | np.integer) and 0 <= i < size for i in idx):
        raise ValueError(f"make_joint_stiffness: {label} must be 3 distinct indices in "
                         f"[0, {size}), got {index!r}")


def make_joint_stiffness(stiffness: JointStiffness, *, neutral: Sequence[float] | None = None,
                         n_positions: int = 3, n_velocities: int = 3,
                         q_index: Sequence[int] = (0, 1, 2),
                         v_index: Sequence[int] = (0, 1, 2),
                         name: str = "joint_stiffness") -> AffineSystem:
    """The wires' torque as a stateless AffineSystem named ``name``.

    Input 0: the plant's state [q; v] (``n_positions`` + ``n_velocities``; the revolute
    joints' angles at ``q_index``); output 0 [N m] (``n_velocities``): -k (q - q0) at the
    revolute joints' ``v_index``, zero elsewhere (for the plant's applied generalized
    force). q0 is ``neutral`` if given, else ``stiffness.neutral`` (ValueError if both
    are None, ``stiffness`` is not a JointStiffness, or an index list is not 3 distinct
    indices inside its vector).
    """
    if not isinstance(stiffness, JointStiffness):
        raise ValueError(f"joint_stiffness must be a JointStiffness, got "
                         f"{type(stiffness).__name__}")
    q0 = stiffness._neutral(neutral)
    k = np.asarray(stiffness.stiffness)
    _check_index("q_index", q_index, n_positions)
    _check_index("v_index", v_index, n_velocities)
    n_x = int(n_positions) + int(n_velocities)
    D = np.zeros((int(n_velocities), n_x))
    y0 = np.zeros(int(n_velocities))
    for j, (iq, iv) in enumerate(zip(q_index, v_index, strict=True)):
        D[iv, iq] = -k[j]
        y0[iv] = k[j] * q0[j]
    system = AffineSystem(np.zeros((0, 0)), np.zeros((0, n_x)), np.zeros(0),
                          np.zeros((int(n_velocities), 0)), D, y0)
    system.set_name(name)
    return system

