"""Any serial arm from a URDF or SDF file (issue 23): model, base parameters, worst case.

Layer 1 ("model"), beside :mod:`scara_drake.parameters` and :mod:`scara_drake.dynamics`:

* :func:`load_arm` (:mod:`.loader` checks the file, :mod:`.model` holds the :class:`Arm`):
  a fixed-base chain of revolute and prismatic joints, its mass matrix, inverse dynamics
  with gravity, exact standard regressor, ``perturbed`` / ``with_payload`` (App. G's m, I,
  L generalised, :mod:`.inertial`);
* :meth:`Arm.base_parameters` -> :class:`BaseParameters` (:mod:`.base`, Gautier-Khalil);
* :func:`arm_worst_case_decoupling` (:mod:`.decoupling`): App. G's worst corner of the
  computed-torque model error, batched over all 2^P corners (P <= 21), a stated search
  beyond;
* :func:`file_limits` (:mod:`.limits`): the file's effort and velocity limits and
  reflected rotor inertia per joint (the arm's hardware defaults read them).

Shipped arms (package data ``scara_drake.sdf``): ``scara.sdf`` (with
``joints=REVOLUTE_JOINTS`` the report's three-link arm), ``two_link.sdf``,
``puma560.urdf``.
"""

from .base import BaseParameters
from .decoupling import ArmWorstCase, arm_worst_case_decoupling, corner_signs
from .limits import JointFileLimits, file_limits, position_limits
from .model import Arm, load_arm

__all__ = ["Arm", "ArmWorstCase", "BaseParameters", "JointFileLimits",
           "arm_worst_case_decoupling", "corner_signs", "file_limits", "load_arm",
           "position_limits"]
