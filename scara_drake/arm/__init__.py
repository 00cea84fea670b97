"""Any serial arm from a URDF or SDF file (issue 23): model, base parameters, worst case."""

from .model import Arm, load_arm

__all__ = ["Arm", "load_arm"]
