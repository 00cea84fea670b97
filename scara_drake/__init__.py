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
import importlib.util
from typing import TYPE_CHECKING

from . import _mplbackend  # noqa: F401 - first: a bad MPLBACKEND must not break the import

if TYPE_CHECKING:  # the same names for type checkers and IDEs
    from .analysis.uncertainty import (  # noqa: F401
        worst_case_model,
    )
    from .diagrams import (  # noqa: F401
        ClosedLoop,
        build_closed_loop,
    )
    from .gains import (  # noqa: F401
        DECENTRALIZED_GAINS,
        FINAL_GAINS,
        REPORT_GAINS,
        DecentralizedGains,
        OuterLoopGains,
    )
    from .kinematics import (  # noqa: F401
        UnreachableError,
    )
    from .loop_config import (  # noqa: F401
        ActuatorConfig,
        ClosedLoopOptions,
        HardwareConfig,
        InnerLoopConfig,
        LoopConfig,
        VerticalConfig,
        config_fields,
    )
    from .parameters import (  # noqa: F401
        INERTIAL_FIELDS,
        REVOLUTE_JOINTS,
        ScaraParameters,
        default_sdf_path,
    )
    from .simulation import (  # noqa: F401
        SimulationResult,
        SimulationStatus,
        simulate,
    )
    from .systems.actuators import (  # noqa: F401
        DEFAULT_MOTOR,
        DCMotorParameters,
    )
    from .systems.flexible import (  # noqa: F401
        FlexibleMode,
        FlexibleModel,
    )
    from .systems.lssvm import (  # noqa: F401
        excitation_data,
        fit_lssvm,
    )
    from .systems.plant import (  # noqa: F401
        add_scara,
        make_plant,
        scara_indices,
    )
    from .systems.vertical import (  # noqa: F401
        TABLE_N1_GAINS,
        FrictionModel,
        VerticalPdGains,
    )
    from .trajectory import (  # noqa: F401
        CartesianMove,
        MoveSequence,
        PointToPoint,
        motion,
    )
    from .vertical import (  # noqa: F401
        build_vertical_loop,
        move_reference,
        sequence_reference,
        simulate_vertical,
        step_reference,
    )

__version__ = "0.1.0"

#: Every public name -> the module that defines it, imported on first use (PEP 562):
#: ``import scara_drake`` costs only what the names used need (scripts/bench_startup.py),
#: and ``from scara_drake import X`` works as with eager imports.
_LAZY = {
    "ActuatorConfig": ".loop_config",
    "CartesianMove": ".trajectory",
    "ClosedLoop": ".diagrams",
    "ClosedLoopOptions": ".loop_config",
    "DCMotorParameters": ".systems.actuators",
    "DECENTRALIZED_GAINS": ".gains",
    "DEFAULT_MOTOR": ".systems.actuators",
    "DecentralizedGains": ".gains",
    "FINAL_GAINS": ".gains",
    "FlexibleMode": ".systems.flexible",
    "FlexibleModel": ".systems.flexible",
    "FrictionModel": ".systems.vertical",
    "HardwareConfig": ".loop_config",
    "INERTIAL_FIELDS": ".parameters",
    "InnerLoopConfig": ".loop_config",
    "LoopConfig": ".loop_config",
    "MoveSequence": ".trajectory",
    "OuterLoopGains": ".gains",
    "PointToPoint": ".trajectory",
    "REPORT_GAINS": ".gains",
    "REVOLUTE_JOINTS": ".parameters",
    "ScaraParameters": ".parameters",
    "SimulationResult": ".simulation",
    "SimulationStatus": ".simulation",
    "TABLE_N1_GAINS": ".systems.vertical",
    "UnreachableError": ".kinematics",
    "VerticalConfig": ".loop_config",
    "VerticalPdGains": ".systems.vertical",
    "add_scara": ".systems.plant",
    "build_closed_loop": ".diagrams",
    "build_vertical_loop": ".vertical",
    "config_fields": ".loop_config",
    "default_sdf_path": ".parameters",
    "excitation_data": ".systems.lssvm",
    "fit_lssvm": ".systems.lssvm",
    "make_plant": ".systems.plant",
    "motion": ".trajectory",
    "move_reference": ".vertical",
    "scara_indices": ".systems.plant",
    "sequence_reference": ".vertical",
    "simulate": ".simulation",
    "simulate_vertical": ".vertical",
    "step_reference": ".vertical",
    "worst_case_model": ".analysis.uncertainty",
}

def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
    elif not name.startswith("__") and importlib.util.find_spec(f"{__name__}.{name}"):
        value = importlib.import_module(f".{name}", __name__)   # sd.analysis, sd.lti, ...
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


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
