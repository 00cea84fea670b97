"""scara-drake: modelling and motion-control design of a direct-drive SCARA as Drake systems.

The robot, its controllers and its analyses follow the traineeship report "MIMO Controller
Design for a SCARA Robot" (F.P.M. Dullens, TU/e DCT 2008.024). Units are SI throughout;
encoder and DAC counts appear only at the hardware-boundary blocks.
"""

from . import _mplbackend  # noqa: F401 - first: a bad MPLBACKEND must not break the import
from .diagrams import ClosedLoop, build_closed_loop
from .kinematics import UnreachableError
from .parameters import INERTIAL_FIELDS, REVOLUTE_JOINTS, ScaraParameters, default_sdf_path
from .simulation import SimulationResult, SimulationStatus, simulate
from .systems.plant import add_scara, make_plant, scara_indices

__version__ = "0.1.0"

__all__ = [
    "ClosedLoop",
    "INERTIAL_FIELDS",
    "REVOLUTE_JOINTS",
    "ScaraParameters",
    "SimulationResult",
    "SimulationStatus",
    "UnreachableError",
    "add_scara",
    "build_closed_loop",
    "default_sdf_path",
    "make_plant",
    "scara_indices",
    "simulate",
]
