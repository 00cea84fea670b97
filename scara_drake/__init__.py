"""scara-drake: modelling and motion-control design of a direct-drive SCARA as Drake systems.

The robot, its controllers and its analyses follow the traineeship report "MIMO Controller
Design for a SCARA Robot" (F.P.M. Dullens, TU/e DCT 2008.024). Units are SI throughout;
encoder and DAC counts appear only at the hardware-boundary blocks.

One import line serves the README's examples::

    import scara_drake as sd
    cfg = sd.LoopConfig(outer_loop="observer_corrector", motion=sd.PointToPoint(
        [0, 0, 0], [1, 1, 1], v_max=10, a_max=10, time_grid=1e-3))
    result = sd.simulate(sd.build_closed_loop(cfg))
"""

import importlib

from . import _mplbackend  # noqa: F401 - first: a bad MPLBACKEND must not break the import
from .diagrams import ClosedLoop, build_closed_loop
from .gains import (
    DECENTRALIZED_GAINS,
    FINAL_GAINS,
    REPORT_GAINS,
    DecentralizedGains,
    OuterLoopGains,
)
from .kinematics import UnreachableError
from .loop_config import (
    ActuatorConfig,
    ClosedLoopOptions,
    HardwareConfig,
    InnerLoopConfig,
    LoopConfig,
    VerticalConfig,
    config_fields,
)
from .parameters import INERTIAL_FIELDS, REVOLUTE_JOINTS, ScaraParameters, default_sdf_path
from .simulation import SimulationResult, SimulationStatus, simulate
from .systems.actuators import DEFAULT_MOTOR, DCMotorParameters
from .systems.flexible import FlexibleMode, FlexibleModel
from .systems.lssvm import excitation_data, fit_lssvm
from .systems.plant import add_scara, make_plant, scara_indices
from .systems.vertical import TABLE_N1_GAINS, FrictionModel, VerticalPdGains
from .trajectory import CartesianMove, MoveSequence, PointToPoint, motion
from .vertical import (
    build_vertical_loop,
    move_reference,
    sequence_reference,
    simulate_vertical,
    step_reference,
)

__version__ = "0.1.0"

#: Names loaded on first use (PEP 562): the analysis layer costs about 1 s of imports that
#: a simulation or ``scara-drake --help`` never needs (scripts/bench_startup.py).
_LAZY = {"worst_case_model": ".analysis.uncertainty"}


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])

__all__ = [
    "ActuatorConfig",
    "CartesianMove",
    "ClosedLoop",
    "ClosedLoopOptions",
    "DCMotorParameters",
    "DECENTRALIZED_GAINS",
    "DEFAULT_MOTOR",
    "DecentralizedGains",
    "FINAL_GAINS",
    "FlexibleMode",
    "FlexibleModel",
    "FrictionModel",
    "HardwareConfig",
    "INERTIAL_FIELDS",
    "InnerLoopConfig",
    "LoopConfig",
    "MoveSequence",
    "OuterLoopGains",
    "PointToPoint",
    "REPORT_GAINS",
    "REVOLUTE_JOINTS",
    "ScaraParameters",
    "SimulationResult",
    "SimulationStatus",
    "TABLE_N1_GAINS",
    "UnreachableError",
    "VerticalConfig",
    "VerticalPdGains",
    "add_scara",
    "build_closed_loop",
    "build_vertical_loop",
    "config_fields",
    "default_sdf_path",
    "excitation_data",
    "fit_lssvm",
    "make_plant",
    "motion",
    "move_reference",
    "scara_indices",
    "sequence_reference",
    "simulate",
    "simulate_vertical",
    "step_reference",
    "worst_case_model",
]
