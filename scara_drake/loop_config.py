"""One typed configuration of the closed loop of Figs. 3.1, 4.1 and 5.2: :class:`LoopConfig`.

Everything :func:`scara_drake.diagrams.build_closed_loop` takes, as one frozen dataclass with
a nested part per box of the figure (as ``manipulation``'s ``Scenario`` for its hardware
station)::

    outer_loop, motion, gains, fused, flexible, plant_params, model_params,
    error_bound_rad, log
    hardware   sample rate, Tc (App. M), encoders (2.1), DAC and Ktau2dac (eq. 2.8)
    inner      the inner law (ch. 3, 8) and its decoupler options (eq. 3.1, Kostic 8.2)
    actuators  ideal or DC motors (section 3.3)
    vertical   clamped, or held by Table N.1's PD (App. N)

Every field carries its doc (:func:`config_fields` lists them, dotted, for a command line).
:meth:`LoopConfig.to_dict` gives plain TOML/YAML data and :meth:`LoopConfig.from_dict` reads
it back, exactly (``LoopConfig.from_dict(c.to_dict()) == c``); :meth:`LoopConfig.from_file`
reads a TOML or YAML file. A bad value is one line naming the dotted key and the value.

Data (round-trips through a file): numbers, strings, booleans, the gains
(:class:`~scara_drake.gains.OuterLoopGains`, :class:`~scara_drake.gains.DecentralizedGains`),
:class:`~scara_drake.parameters.ScaraParameters`, a
:class:`~scara_drake.systems.flexible.FlexibleModel`, a
:class:`~scara_drake.systems.actuators.DCMotorParameters`, a
:class:`~scara_drake.systems.vertical.VerticalPdGains`, and a motion given as a report motion
number 1-8, a :class:`~scara_drake.trajectory.PointToPoint` or a
:class:`~scara_drake.trajectory.MoveSequence`. Not data (a config holds them, ``to_dict``
refuses them naming the field): a custom outer-loop wiring function, other trajectory
objects (``CartesianMove``, your own), inner-law options holding objects (a fitted LS-SVM).
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from .arm import Arm
from .arm_loop import check_arm_config
from .constants import COMPUTATION_DELAY_S, ENCODER_COUNTS_PER_REV, KTAU2DAC_FINAL, SERVO_RATE_HZ
from .datafile import ConfigError, read_data_file
from .gains import DECENTRALIZED_GAINS, REPORT_GAINS, DecentralizedGains, OuterLoopGains
from .parameters import REVOLUTE_JOINTS, ScaraParameters
from .systems.actuators import DCMotorParameters
from .systems.arm_blocks import ArmHardware
from .systems.flexible import FlexibleMode, FlexibleModel
from .systems.friction import JointFriction
from .systems.inner_loops import INNER_LOOPS
from .systems.stiffness import JointStiffness
from .systems.vertical import TABLE_N1_GAINS, VerticalPdGains
from .trajectory import MoveSequence, PointToPoint, check_servo_grid, resolve_motion

__all__ = ["OUTER_LOOPS", "ActuatorConfig", "ClosedLoopOptions", "ConfigField", "FieldError",
           "HardwareConfig", "InnerLoopConfig", "LoopConfig", "VerticalConfig",
           "config_fields", "resolve_gains"]

OUTER_LOOPS = ("pd", "pd_lowpass", "observer_corrector", "decentralized")
_STROKE_M = ScaraParameters.__dataclass_fields__["z_stroke"].default


class FieldError(ValueError):
    """A bad value of one field: ``name`` (dotted once nested), ``value`` and the rule."""

    PLAIN = "{name} {rule}, got {value!r}"

    def __init__(self, name: str, value: Any, rule: str, fmt: str = PLAIN) -> None:
        self.name, self.value, self.rule, self.fmt = name, value, rule, fmt
        super().__init__(fmt.format(name=name, value=value, rule=rule))

    def renamed(self, name: str) -> FieldError:
        return FieldError(name, self.value, self.rule, self.fmt)


def _doc(default: Any, doc: str, **kw: Any) -> Any:
    return field(default=default, metadata={"doc": doc}, **kw)


def _bool(obj: Any, name: str) -> None:
    value = getattr(obj, name)
    if not isinstance(value, bool | np.bool_):
        raise FieldError(name, value, "must be True or False")
    object.__setattr__(obj, name, bool(value))


def _number(obj: Any, name: str, *, positive: bool = False) -> float:
    value = getattr(obj, name)
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise FieldError(name, value, "must be a number")
    x = float(value)
    if positive and not (math.isfinite(x) and x > 0):
        raise FieldError(name, x, "must be positive")
    object.__setattr__(obj, name, x)
    return x


def _choice(obj: Any, name: str, choices: tuple[str, ...]) -> None:
    value = getattr(obj, name)
    if not isinstance(value, str) or value not in choices:
        raise FieldError(name, value, " or ".join(repr(c) for c in choices),
                         fmt="{name} must be {rule}, got {value!r}")


def _triple(obj: Any, name: str) -> None:
    value = getattr(obj, name)
    if value is None and obj.__dataclass_fields__[name].default is None:
        return                          # None where it is the default (the amplifier's)
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=float), (3,))
    except (TypeError, ValueError):
        raise FieldError(name, value, "must be 3 positive numbers") from None
    if isinstance(value, str) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise FieldError(name, value, "must be 3 positive numbers")
    object.__setattr__(obj, name, tuple(float(x) for x in arr))


# ================================================================================= parts
@dataclass(frozen=True)
class HardwareConfig:
    """The sampled-data hardware of Fig. 5.2: servo rate, delay, encoders, DAC."""

    sample_rate_hz: float = _doc(SERVO_RATE_HZ, "servo rate [Hz] (1 kHz; 4 kHz possible, "
                                 "section 5.1)")
    delay_s: float = _doc(COMPUTATION_DELAY_S, "computation delay Tc between sample and "
                          "actuation [s], below one servo period (App. M)")
    quantize: bool = _doc(True, "encoder quantisation (section 2.1)")
    encoder_counts_per_rev: float = _doc(ENCODER_COUNTS_PER_REV, "encoder resolution "
                                         "[counts per revolution] (section 2.1)")
    dac: bool = _doc(True, "16-bit DAC rounding and saturation (eq. 2.8)")
    ktau2dac_controller: tuple[float, float, float] = _doc(
        tuple(float(k) for k in KTAU2DAC_FINAL), "the controller's Ktau2dac [counts per N m] "
        "per joint (Tables 6.2-6.3)")
    ktau2dac_amplifier: tuple[float, float, float] | None = _doc(
        None, "the amplifier's Ktau2dac [counts per N m] (None: the controller's)")

    def __post_init__(self) -> None:
        for name in ("quantize", "dac"):
            _bool(self, name)
        rate = _number(self, "sample_rate_hz", positive=True)
        tc = _number(self, "delay_s")
        _number(self, "encoder_counts_per_rev", positive=True)
        _triple(self, "ktau2dac_controller")
        _triple(self, "ktau2dac_amplifier")
        T = 1.0 / rate
        if not (math.isfinite(tc) and 0.0 <= tc < T):
            raise FieldError("delay_s", tc, f"must lie in [0, {T:g}) s (one servo period)")

    @property
    def period(self) -> float:
        """The servo period T [s]."""
        return 1.0 / self.sample_rate_hz


@dataclass(frozen=True)
class InnerLoopConfig:
    """The inner loop: the decoupling law (eq. 3.1 and the laws of ch. 3 and 8)."""

    law: str = _doc("computed_torque", "the inner law: " + ", ".join(INNER_LOOPS))
    options: Mapping[str, Any] = field(default_factory=dict, metadata={
        "doc": "keyword options of the law's factory (e.g. {'model': fitted_lssvm})"})
    state: str = _doc("measured", "the decoupler's state: 'measured' (eq. 3.1) or "
                      "'reference' (Kostic, section 8.2)")
    inertia_only: bool = _doc(False, "compensate the inertia only (section 4.1)")
    backend: str = _doc("drake", "'drake' (C++ InverseDynamics) or 'bps' (the analytic "
                        "model, its a1..a6 changeable during a run)")

    def __post_init__(self) -> None:
        if not isinstance(self.law, str) or self.law not in INNER_LOOPS:
            raise FieldError("law", self.law, str(list(INNER_LOOPS)),
                             fmt="unknown {name} {value!r}; choose one of {rule}")
        if not isinstance(self.options, Mapping):
            raise FieldError("options", self.options, "must be a dict")
        object.__setattr__(self, "options", dict(self.options))
        _choice(self, "state", ("measured", "reference"))
        _bool(self, "inertia_only")
        _choice(self, "backend", ("drake", "bps"))


@dataclass(frozen=True)
class ActuatorConfig:
    """What turns the DAC's output into joint torque (section 3.3)."""

    kind: str = _doc("ideal", "'ideal' (the amplifier delivers the DAC's torque) or "
                     "'dc_motor' (voltage-driven DC motors, section 3.3)")
    motor: DCMotorParameters | None = _doc(None, "the DC motors (None: "
                                           "systems.actuators.DEFAULT_MOTOR)")

    def __post_init__(self) -> None:
        _choice(self, "kind", ("ideal", "dc_motor"))
        if self.motor is not None and not isinstance(self.motor, DCMotorParameters):
            raise FieldError("motor", self.motor, "must be a DCMotorParameters or None")


@dataclass(frozen=True)
class VerticalConfig:
    """The vertical axis during arm motions: brake clamped, or held by the PD of App. N."""

    mode: str = _doc("clamped", "'clamped' (brake locked, 3-DOF plant) or 'controlled' "
                     "(Table N.1's PD with gravity compensation holds it at position_m)")
    position_m: float = _doc(0.44, "where the vertical axis is held [m] (0..0.88 m stroke)")
    gains: VerticalPdGains = _doc(TABLE_N1_GAINS, "the vertical PD (App. N, Table N.1)")
    error_bound_m: float = _doc(0.05, "safety stop when the controlled vertical axis leaves "
                                "position_m by more than this [m] (the vertical stage's "
                                "default, simulate_vertical)")

    def __post_init__(self) -> None:
        _choice(self, "mode", ("clamped", "controlled"))
        _number(self, "position_m")
        _number(self, "error_bound_m", positive=True)
        if not isinstance(self.gains, VerticalPdGains):
            raise FieldError("gains", self.gains, "must be VerticalPdGains (App. N, Table N.1)")


_PARTS = {"hardware": HardwareConfig, "inner": InnerLoopConfig, "actuators": ActuatorConfig,
          "vertical": VerticalConfig}


def resolve_gains(outer_loop: str, gains: Any) -> OuterLoopGains | DecentralizedGains:
    """The gains for a built-in structure: the report's defaults when None, else checked
    (type and the filters the structure needs), raising ValueError naming what is missing."""
    if outer_loop not in OUTER_LOOPS:
        raise ValueError(f"outer_loop must be one of {OUTER_LOOPS}, got {outer_loop!r}")
    if gains is None:
        gains = DECENTRALIZED_GAINS if outer_loop == "decentralized" else REPORT_GAINS[outer_loop]
    if outer_loop == "decentralized":
        if not isinstance(gains, DecentralizedGains):
            raise ValueError("outer_loop='decentralized' needs DecentralizedGains")
        return gains
    if not isinstance(gains, OuterLoopGains):
        raise ValueError(f"outer_loop={outer_loop!r} needs OuterLoopGains, got "
                         f"{type(gains).__name__}")
    if outer_loop == "pd_lowpass" and gains.lowpass_hz is None:
        raise ValueError("outer_loop='pd_lowpass' needs gains.lowpass_hz")
    if outer_loop == "observer_corrector" and (gains.observer_hz is None
                                               or gains.corrector_hz is None):
        raise ValueError("outer_loop='observer_corrector' needs gains.observer_hz and "
                         "gains.corrector_hz")
    return gains


# ================================================================================= config
@dataclass(frozen=True, eq=False)
class LoopConfig:
    """Everything :func:`scara_drake.diagrams.build_closed_loop` takes (Figs. 3.1, 4.1, 5.2).

    Equal configs (``==``) are the same configuration: compared in their data form
    (:meth:`to_dict`), objects that are not data by identity.
    """

    outer_loop: str | Callable[..., Any] = _doc(
        "observer_corrector", "the outer loop: " + ", ".join(OUTER_LOOPS) + " (App. J: no "
        "decoupler), or your wiring function f(builder, *, gains, period, q_meas, q_ref, "
        "qd_ref, qdd_ref) -> OuterLoopPorts")
    motion: Any = _doc(7, "a report motion number 1-8 (Fig. 6.6; switching on the servo "
                       "grid) or a trajectory (PointToPoint, MoveSequence, CartesianMove, "
                       "...; a time_grid must be a multiple of the servo period)")
    gains: OuterLoopGains | DecentralizedGains | None = _doc(
        None, "the outer loop's gains (None: Tables I.1-I.3, Table J.1 for decentralized)")
    fused: bool = _doc(False, "compile the outer loop into one LinearSystem (faster; the "
                       "same signals to round-off: commands and velocities within 1e-10 "
                       "of their peak, FUSED_RTOL)")
    flexible: bool | FlexibleModel = _doc(True, "the section-2.4 resonances: True (default "
                                          "modes), False, or a FlexibleModel")
    plant_params: ScaraParameters | None = _doc(None, "the true robot (None: nominal, from "
                                                "sdf/scara.sdf; or an Arm from a file)")
    model_params: ScaraParameters | None = _doc(None, "the decoupler's model (None: "
                                                "plant_params, a perfect model)")
    error_bound_rad: float = _doc(0.05, "safety stop when any joint's tracking error "
                                  "exceeds this [rad] (the brake clamps of section 2.1)")
    log: bool = _doc(True, "log every signal (needed by scara_drake.simulate)")
    hardware: HardwareConfig = _doc(HardwareConfig(), "the sampled-data hardware (Fig. 5.2)")
    inner: InnerLoopConfig = _doc(InnerLoopConfig(), "the inner loop (eq. 3.1, ch. 3, 8)")
    actuators: ActuatorConfig = _doc(ActuatorConfig(), "the actuators (section 3.3)")
    vertical: VerticalConfig = _doc(VerticalConfig(), "the vertical axis (App. N)")
    # joint friction of the arm and its compensation (section 8.2; systems/friction.py)
    joint_friction: JointFriction | None = _doc(
        None, "the arm's joint friction in the plant, Coulomb + viscous per joint "
        "(a JointFriction; None: frictionless)")
    decoupler_friction: JointFriction | None = _doc(
        None, "the friction model the decoupler compensates, on the reference velocity "
        "(a JointFriction; None: no compensation)")
    joint_stiffness: JointStiffness | None = _doc(
        None, "the wires' spring torque per joint in the plant, -k (q - q0), not "
        "compensated (a JointStiffness, q0 None: the motion's start; None: no wires)")

    def __post_init__(self) -> None:
        if isinstance(self.plant_params, Arm) or isinstance(self.model_params, Arm):
            self._check_arm()
            return
        custom = callable(self.outer_loop)
        if not custom and self.outer_loop not in OUTER_LOOPS:
            raise FieldError("outer_loop", self.outer_loop, f"must be one of {OUTER_LOOPS} "
                             "or a wiring function")
        _check_motion(self.motion)
        for name in ("fused", "log"):
            _bool(self, name)
        if custom and self.fused:
            name = getattr(self.outer_loop, "__name__", None) or type(self.outer_loop).__name__
            raise FieldError("fused", True, f"needs one of the built-in outer loops "
                             f"{OUTER_LOOPS} (it compiles their blocks into one "
                             f"LinearSystem), not the wiring function {name!r}: build it "
                             "with fused=False", fmt="{name}=True {rule}")
        if not custom:
            try:
                resolve_gains(self.outer_loop, self.gains)
            except ValueError as err:
                raise FieldError("gains", self.gains, str(err), fmt="{name}: {rule}") from None
        if not isinstance(self.flexible, bool | np.bool_ | FlexibleModel):
            raise FieldError("flexible", self.flexible, "must be True, False or a FlexibleModel")
        if isinstance(self.flexible, np.bool_):
            object.__setattr__(self, "flexible", bool(self.flexible))
        for name in ("plant_params", "model_params"):
            p = getattr(self, name)
            if p is not None and not isinstance(p, ScaraParameters):
                raise FieldError(name, type(p).__name__, "must be a ScaraParameters",
                                 fmt="{name} {rule}, got {value}")
        bound = _number(self, "error_bound_rad", positive=True)
        if not math.isfinite(bound):
            raise FieldError("error_bound_rad", bound, "must be positive")
        for name, cls in _PARTS.items():
            if not isinstance(getattr(self, name), cls):
                raise FieldError(name, getattr(self, name), f"must be a {cls.__name__}")
        try:   # a grid move's switches on the servo samples (a motion number: on its grid)
            check_servo_grid(self.motion, self.period)
        except ValueError as err:
            raise FieldError("motion", self.motion, str(err), fmt="{rule}") from None
        for name in ("joint_friction", "decoupler_friction"):
            f = getattr(self, name)
            if f is not None and not isinstance(f, JointFriction):
                raise FieldError(name, type(f).__name__, "must be a JointFriction or None",
                                 fmt="{name} {rule}, got {value}")
        w = self.joint_stiffness
        if w is not None and not isinstance(w, JointStiffness):
            raise FieldError("joint_stiffness", type(w).__name__,
                             "must be a JointStiffness or None", fmt="{name} {rule}, got {value}")
        self._check_combinations()

    def _check_arm(self) -> None:
        """An arm from a file (issue 23, :mod:`scara_drake.arm_loop`): a HardwareConfig
        becomes the ArmHardware of the fields set away from the SCARA's defaults
        (:func:`_arm_hardware`); the SCARA-only parts (inner law, actuators, vertical axis,
        joint friction, flexible modes) must keep their defaults, FieldError naming the
        first one that does not (the arm's loop would not use it)."""
        if isinstance(self.hardware, HardwareConfig):
            object.__setattr__(self, "hardware", _arm_hardware(self.hardware))
        if not isinstance(self.flexible, bool | np.bool_):
            raise FieldError("flexible", type(self.flexible).__name__, "is the SCARA's "
                             "section-2.4 model: an Arm's plant is rigid", fmt=_ARM_FMT)
        for name in ("inner", "actuators", "vertical"):
            part, default = getattr(self, name), _PARTS[name]()
            for f in dataclasses.fields(part):
                value = getattr(part, f.name)
                if value != getattr(default, f.name):
                    raise FieldError(f"{name}.{f.name}", value, _ARM_ONLY[name],
                                     fmt=_ARM_FMT)
        for name in ("joint_friction", "decoupler_friction"):
            if getattr(self, name) is not None:
                raise FieldError(name, type(getattr(self, name)).__name__,
                                 "is the SCARA's (section 8.2): an Arm's loop has none",
                                 fmt=_ARM_FMT)
        if self.joint_stiffness is not None:
            raise FieldError("joint_stiffness", "JointStiffness", "is the SCARA's (section "
                             "2.1, its wires): an Arm's loop has none", fmt=_ARM_FMT)
        _bool(self, "log")
        bound = _number(self, "error_bound_rad", positive=True)
        if not math.isfinite(bound):
            raise FieldError("error_bound_rad", bound, "must be positive")
        check_arm_config(self)

    def _check_combinations(self) -> None:
        """The choices that only work together (ch. 3, 7, 8)."""
        v, a, law = self.vertical, self.actuators.kind, self.inner.law
        stroke = _STROKE_M if self.plant_params is None else self.plant_params.z_stroke
        if v.mode == "controlled" and not 0.0 <= v.position_m <= stroke:
            raise FieldError("vertical.position_m", v.position_m,
                             f"must lie in the 0..{stroke} m stroke")
        plain = law == "computed_torque" and a == "ideal"
        pair = "{name}={value!r} {rule}"
        if not plain and (self.fused or self.outer_loop == "decentralized"):
            raise FieldError("inner.law", law, "(or actuators.kind other than 'ideal') needs "
                             "fused=False and a decoupled outer loop", fmt=pair)
        if a == "dc_motor" and v.mode != "clamped":
            raise FieldError("actuators.kind", a, "needs vertical.mode='clamped'", fmt=pair)
        if self.decoupler_friction is not None and a != "ideal":
            raise FieldError("decoupler_friction", "JointFriction", "compensates torque: it "
                             "needs actuators.kind='ideal'", fmt="{name} {rule}")
        if law == "motor_dynamics" and a != "dc_motor":
            raise FieldError("inner.law", law, "drives voltage: it needs "
                             "actuators.kind='dc_motor'", fmt=pair)

    # ----------------------------------------------------------------------- views
    @property
    def period(self) -> float:
        """The servo period T [s]."""
        return self.hardware.period

    def replace(self, **changes: Any) -> LoopConfig:
        """A copy with some fields changed (validated like the constructor)."""
        return dataclasses.replace(self, **changes)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, LoopConfig):
            return NotImplemented
        return _data(self, strict=False) == _data(other, strict=False)

    __hash__ = None  # type: ignore[assignment]

    # ----------------------------------------------------------------------- data
    def to_dict(self) -> dict[str, Any]:
        """Plain TOML/YAML data: numbers, strings, booleans, lists and tables; None fields
        left out (written ``"none"`` where the default is not None). ValueError naming the
        field for what is not data (a wiring function, a CartesianMove, objects in
        ``inner.options``)."""
        return _data(self, strict=True)

    @classmethod
    def from_keywords(cls, *, outer_loop: Any, motion: Any, **keywords: Any) -> LoopConfig:
        """The config of the keyword form of ``build_closed_loop``: ``plant_params``,
        ``model_params``, ``gains``, ``fused``, ``inner_loop``, ``inner_options``,
        ``actuators``, ``motor`` and the :class:`ClosedLoopOptions` fields, under their flat
        names (errors name them so)."""
        valid = set(_FLAT) | set(_KEYWORDS) | {"plant_params", "model_params", "gains",
                                                "fused", "joint_friction",
                                                "decoupler_friction", "joint_stiffness"}
        unknown = set(keywords) - valid
        if unknown:
            raise ValueError(f"unknown option(s) {sorted(unknown)}; valid: "
                             f"{sorted(valid)}")
        if keywords.get("inner_options") is None:
            keywords.pop("inner_options", None)
        try:
            return cls(outer_loop=outer_loop, motion=motion, **_nested(keywords))
        except FieldError as err:
            rule = re.sub(r"\b(?:inner|actuators|vertical|hardware)\.\w+",
                          lambda m: _TO_FLAT.get(m.group(0), m.group(0)), err.rule)
            raise FieldError(_TO_FLAT.get(err.name, err.name), err.value, rule,
                             err.fmt) from None

    @property
    def options(self) -> ClosedLoopOptions:
        """The hardware and option fields under their flat names (``ClosedLoop.options``)."""
        return ClosedLoopOptions(**{k: _get(self, d) for k, d in _FLAT.items()})

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str | None = None) -> LoopConfig:
        """The config of :meth:`to_dict`'s data (missing keys: defaults). Raises ValueError
        on one line naming the dotted key and its value (an unknown key, a wrong type, a
        value out of range), prefixed with ``source`` when given."""
        try:
            return _build(cls, data, "")
        except FieldError as err:
            where = f"{source}: " if source else ""
            text = str(err) if err.fmt == FieldError.PLAIN else \
                f"{err.name} = {_show(err.value)}: {err}"
            raise ConfigError(where + text) from None

    @classmethod
    def from_file(cls, path: str | Path) -> LoopConfig:
        """A config from a TOML or YAML file (see :meth:`from_dict`; file errors as
        :func:`scara_drake.datafile.read_data_file`)."""
        data = read_data_file(path)
        if not isinstance(data, Mapping):
            raise ConfigError(f"{path}: the file must hold a table of LoopConfig fields, got "
                              f"{type(data).__name__}")
        return cls.from_dict(data, source=str(path))

    def to_toml(self) -> str:
        """The config as TOML text (read back by :meth:`from_file`)."""
        return _toml(self.to_dict())

    def to_yaml(self) -> str:
        """The config as YAML text (needs PyYAML)."""
        import yaml
        return yaml.safe_dump(self.to_dict(), sort_keys=False)

    def write(self, path: str | Path) -> None:
        """Write the config to ``path``: YAML for .yaml/.yml, else TOML."""
        p = Path(path)
        text = self.to_yaml() if p.suffix.lower() in (".yaml", ".yml") else self.to_toml()
        p.write_text(text, encoding="utf-8")


#: Why an Arm's loop refuses a SCARA-only part set away from its default.
_ARM_ONLY = {"inner": "is the SCARA's: an Arm's loop decouples by eq. 3.1 (computed torque "
                      "on the measured state, the model arm's whole dynamics)",
             "actuators": "is the SCARA's: an Arm's joints take the DAC's torque (ideal "
                          "actuators)",
             "vertical": "is the SCARA's vertical stage: an Arm has none"}
_ARM_FMT = "{name} = {value!r} {rule}"
#: HardwareConfig field -> ArmHardware field (the others are the SCARA's DAC scale).
_TO_ARM_HARDWARE = {"sample_rate_hz": "servo_rate_hz", "delay_s": "delay_s",
                    "quantize": "quantize", "dac": "dac",
                    "encoder_counts_per_rev": "encoder_counts_per_rev"}


def _arm_hardware(hw: HardwareConfig) -> ArmHardware:
    """The ArmHardware of a HardwareConfig (the keyword form's flat ``sample_rate_hz``,
    ``delay_s``, ``quantize``, ``dac``, ``encoder_counts_per_rev``): the fields set away from
    the SCARA's defaults carry over, the others take ArmHardware's defaults (not the
    SCARA's 5/24 ms delay and 4e6 counts). Ktau2dac is the SCARA's: FieldError."""
    default = HardwareConfig()
    for name in ("ktau2dac_controller", "ktau2dac_amplifier"):
        if getattr(hw, name) != getattr(default, name):
            raise FieldError(f"hardware.{name}", getattr(hw, name), "is the SCARA's DAC "
                             "scale: an Arm's DAC is full scale at ArmHardware.torque_limit",
                             fmt=_ARM_FMT)
    changed = {arm: getattr(hw, name) for name, arm in _TO_ARM_HARDWARE.items()
               if getattr(hw, name) != getattr(default, name)}
    try:
        return ArmHardware(**changed)
    except ValueError as err:
        raise FieldError("hardware", changed, str(err), fmt="{name}: {rule}") from None


#: ClosedLoopOptions field (build_closed_loop's keyword) -> its place in LoopConfig.
_FLAT = {
    "sample_rate_hz": "hardware.sample_rate_hz", "delay_s": "hardware.delay_s",
    "flexible": "flexible", "quantize": "hardware.quantize",
    "encoder_counts_per_rev": "hardware.encoder_counts_per_rev", "dac": "hardware.dac",
    "ktau2dac_controller": "hardware.ktau2dac_controller",
    "ktau2dac_amplifier": "hardware.ktau2dac_amplifier", "decoupler_state": "inner.state",
    "inertia_only": "inner.inertia_only", "decoupler_backend": "inner.backend",
    "vertical": "vertical.mode", "vertical_position_m": "vertical.position_m",
    "vertical_gains": "vertical.gains", "vertical_error_bound_m": "vertical.error_bound_m",
    "error_bound_rad": "error_bound_rad", "log": "log",
}
#: build_closed_loop's own keywords that live in a part of LoopConfig.
_KEYWORDS = {"inner_loop": "inner.law", "inner_options": "inner.options",
             "actuators": "actuators.kind", "motor": "actuators.motor"}
_TO_FLAT = {v: k for k, v in {**_FLAT, **_KEYWORDS}.items()}


def _get(obj: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def _nested(flat: Mapping[str, Any]) -> dict[str, Any]:
    """LoopConfig's arguments from flat keyword names (the parts built; a FieldError in a
    part named by its flat keyword)."""
    top: dict[str, Any] = {}
    parts: dict[str, dict[str, Any]] = {p: {} for p in _PARTS}
    for key, value in flat.items():
        head, _, leaf = {**_FLAT, **_KEYWORDS}.get(key, key).partition(".")
        if leaf:
            parts[head][leaf] = value
        else:
            top[head] = value
    for name, kw in parts.items():
        try:
            top[name] = _PARTS[name](**kw)
        except FieldError as err:
            dotted = f"{name}.{err.name}"
            raise err.renamed(_TO_FLAT.get(dotted, dotted)) from None
    return top


@dataclass(frozen=True)
class ClosedLoopOptions:
    """The hardware and option fields of :class:`LoopConfig` under the flat names of
    ``build_closed_loop(**options)`` (``ClosedLoop.options``; :attr:`LoopConfig.options`
    builds it). Defaults and checks are LoopConfig's (its parts' field docs say what each
    is): ``vertical_gains`` is Table N.1's PD (:class:`VerticalPdGains`), ``vertical`` the
    vertical axis mode, ``decoupler_state`` / ``decoupler_backend`` the inner loop's.
    """

    sample_rate_hz: float = HardwareConfig.sample_rate_hz
    delay_s: float = HardwareConfig.delay_s
    flexible: bool | FlexibleModel = True
    quantize: bool = HardwareConfig.quantize
    encoder_counts_per_rev: float = HardwareConfig.encoder_counts_per_rev
    dac: bool = HardwareConfig.dac
    ktau2dac_controller: tuple[float, float, float] = HardwareConfig.ktau2dac_controller
    ktau2dac_amplifier: tuple[float, float, float] | None = None
    decoupler_state: str = InnerLoopConfig.state
    inertia_only: bool = InnerLoopConfig.inertia_only
    decoupler_backend: str = InnerLoopConfig.backend
    vertical: str = VerticalConfig.mode
    vertical_position_m: float = VerticalConfig.position_m
    vertical_gains: VerticalPdGains = VerticalConfig.gains
    vertical_error_bound_m: float = VerticalConfig.error_bound_m
    error_bound_rad: float = 0.05
    log: bool = True

    def __post_init__(self) -> None:
        flat = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        cfg = LoopConfig.from_keywords(outer_loop="pd", motion=1, **flat)
        for name, dotted in _FLAT.items():             # the checked, normalised values
            object.__setattr__(self, name, _get(cfg, dotted))

    @property
    def period(self) -> float:
        """The servo period T [s]."""
        return 1.0 / self.sample_rate_hz


def _check_motion(motion: Any) -> None:
    """A motion number 1-8 or a trajectory object (:func:`scara_drake.trajectory.
    resolve_motion`'s rule and message)."""
    try:
        resolve_motion(motion)
    except ValueError as err:
        raise FieldError("motion", motion, str(err), fmt="{rule}") from None


# ================================================================================= fields
class ConfigField(NamedTuple):
    """One leaf of :class:`LoopConfig` for a command line: ``name`` dotted (``hardware.
    sample_rate_hz``), ``type`` as written in the class, ``default`` and ``doc``."""

    name: str
    type: str
    default: Any
    doc: str


def config_fields(cls: type = LoopConfig, prefix: str = "") -> list[ConfigField]:
    """Every field of :class:`LoopConfig` with its dotted name, type, default and doc, the
    nested parts (hardware, inner, actuators, vertical) flattened: what a CLI builds its
    options and help text from (a ``--hardware.sample-rate-hz`` or ``--sample-rate-hz`` per
    field, parsed into :meth:`LoopConfig.from_dict`'s data)."""
    out = []
    for f in dataclasses.fields(cls):
        name = prefix + f.name
        if f.name in _PARTS and cls is LoopConfig:
            out.extend(config_fields(_PARTS[f.name], name + "."))
            continue
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        out.append(ConfigField(name, str(f.type), default, f.metadata.get("doc", "")))
    return out


# ================================================================================= to data
def _fields(obj: Any) -> list[dataclasses.Field]:
    return [f for f in dataclasses.fields(obj) if f.init and f.compare]


def _data(value: Any, *, strict: bool, where: str = "") -> Any:
    """``value`` as plain data; what is not data raises FieldError (strict) or stays."""
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return float(value)
    if isinstance(value, np.ndarray | list | tuple):
        return [_data(v, strict=strict, where=f"{where}[{k}]")
                for k, v in enumerate(np.asarray(value).tolist()
                                      if isinstance(value, np.ndarray) else value)]
    if isinstance(value, Mapping):
        return {str(k): _data(v, strict=strict, where=f"{where}.{k}".lstrip("."))
                for k, v in value.items()}
    if isinstance(value, MoveSequence):
        return {"type": "MoveSequence", "dwell": value.dwell,
                "moves": [_data(m, strict=strict, where=f"{where}.moves")
                          for m in value.moves]}
    if isinstance(value, PointToPoint | LoopConfig | FlexibleModel | FlexibleMode
                  | ScaraParameters | OuterLoopGains | DecentralizedGains | VerticalPdGains
                  | DCMotorParameters | HardwareConfig | InnerLoopConfig | ActuatorConfig
                  | VerticalConfig | JointFriction | JointStiffness):
        out = {"type": "PointToPoint"} if isinstance(value, PointToPoint) else {}
        for f in _fields(value):
            v = getattr(value, f.name)
            if v is None:
                if f.default is not None:          # else left out: the default
                    out[f.name] = "none"
                continue
            out[f.name] = _data(v, strict=strict, where=f"{where}.{f.name}".lstrip("."))
        return out
    if strict:
        raise FieldError(where or "value", type(value).__name__, "is not data (a TOML/YAML "
                         "file cannot hold it)", fmt="{name} = {value} {rule}")
    return value


# ================================================================================= from data
#: How a table becomes an object, per field name (besides motion and gains, whose class
#: depends on the table or the outer loop).
_TABLES = {"plant_params": ScaraParameters, "model_params": ScaraParameters,
           "motor": DCMotorParameters, "flexible": FlexibleModel,
           "joint_friction": JointFriction, "decoupler_friction": JointFriction,
           "joint_stiffness": JointStiffness}


def _show(value: Any) -> str:
    if isinstance(value, Mapping) or dataclasses.is_dataclass(value):
        return "{...}"
    return repr(value)


def _build(cls: type, data: Any, prefix: str) -> Any:
    """``cls`` from ``data``, every error a FieldError named by its dotted key."""
    if not isinstance(data, Mapping):
        raise FieldError(prefix.rstrip(".") or cls.__name__, data,
                         f"must be a table of {cls.__name__} fields")
    fields = {f.name: f for f in _fields(cls)}
    _no_unknown_key(data, fields, prefix)
    kwargs = {}
    for name, value in data.items():
        f = fields[name]
        if value == "none" and (f.default is not None or "None" in str(f.type)):
            value = None
        kwargs[name] = _object(cls, name, value, data, prefix)
    try:
        return cls(**kwargs)
    except FieldError as err:
        name = err.name if err.name.startswith(prefix) else prefix + err.name
        key = name[len(prefix):].split(".")[0]
        if key in data and err.value is not data[key] and not isinstance(data[key], Mapping):
            err = FieldError(name, data[key], err.rule, err.fmt)
        raise err.renamed(name) from None
    except (ValueError, TypeError) as err:
        raise _culprit(data, prefix, err) from None


def _no_unknown_key(table: Mapping, valid, prefix: str) -> None:
    unknown = [k for k in table if k not in valid]
    if unknown:
        raise FieldError(prefix + str(unknown[0]), table[unknown[0]], ", ".join(valid),
                         fmt="unknown key {name} (valid: {rule})")


def _object(cls: type, name: str, value: Any, data: Mapping, prefix: str) -> Any:
    """One field's value from its data: the nested tables made objects."""
    where = prefix + name
    if cls is LoopConfig and name in _PARTS:
        return _build(_PARTS[name], value, where + ".")
    if isinstance(value, list):
        value = tuple(value)
    if not isinstance(value, Mapping) or (cls is InnerLoopConfig and name == "options"):
        return value
    if name == "motion":
        return _motion(value, where, file_servo_period(data))
    if name == "gains" and cls is LoopConfig:
        target = DecentralizedGains if data.get("outer_loop") == "decentralized" \
            else OuterLoopGains
    elif name == "gains":
        target = VerticalPdGains
    elif name in _TABLES:
        target = _TABLES[name]
    else:
        return value
    if target is FlexibleModel:
        return _flexible(value, where)
    return _plain(target, value, where)


def _plain(cls: type, table: Mapping, where: str) -> Any:
    """A dataclass of plain fields from a table (lists become tuples)."""
    _no_unknown_key(table, [f.name for f in _fields(cls)], where + ".")
    kwargs = {k: None if v == "none" else tuple(v) if isinstance(v, list) else v
              for k, v in table.items()}
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as err:
        raise _culprit(table, where + ".", err) from None


def _culprit(table: Mapping, prefix: str, err: Exception) -> FieldError:
    """The FieldError for ``err``, raised by a dataclass built from ``table``: named by the
    key the message opens with ("Owner: key = value ..."), else by the longest key of the
    table the message mentions, else by the key whose value it quotes, else by the table
    itself."""
    msg = " ".join(str(err).split())
    head = re.match(r"[\w.]+: (\w+) = ", msg)    # an off-grid t_start names time_grid too
    if head and head.group(1) in table:
        return FieldError(prefix + head.group(1), table[head.group(1)], msg, fmt="{rule}")
    for key in sorted(table, key=lambda k: -len(str(k))):
        if re.search(rf"(?<![A-Za-z0-9_]){re.escape(str(key))}(?![A-Za-z0-9_])", msg):
            return FieldError(prefix + str(key), table[key], msg, fmt="{rule}")
    for key, value in table.items():         # else the key whose value the message quotes
        if not isinstance(value, Mapping) and repr(value) in msg:
            return FieldError(prefix + str(key), value, msg, fmt="{rule}")
    return FieldError(prefix.rstrip("."), dict(table), msg, fmt="{rule}")


def _flexible(table: Mapping, where: str) -> FlexibleModel:
    _no_unknown_key(table, ("modes", "reference_inertia"), where + ".")
    modes = table.get("modes", {})
    if not isinstance(modes, Mapping):
        raise FieldError(f"{where}.modes", modes, "must be a table joint -> list of modes")
    _no_unknown_key(modes, REVOLUTE_JOINTS, f"{where}.modes.")
    out = {}
    for joint, lst in modes.items():
        if not isinstance(lst, list | tuple):
            raise FieldError(f"{where}.modes.{joint}", lst, "must be a list of modes")
        out[joint] = tuple(_plain(FlexibleMode, m, f"{where}.modes.{joint}[{k}]")
                           if isinstance(m, Mapping) else _bad_mode(where, joint, k, m)
                           for k, m in enumerate(lst))
    inertia = table.get("reference_inertia", {})
    try:
        return FlexibleModel(modes=out, reference_inertia=dict(inertia))
    except (ValueError, TypeError) as err:
        raise FieldError(f"{where}.reference_inertia", inertia, str(err), fmt="{rule}") from None


def _bad_mode(where: str, joint: str, k: int, m: Any) -> None:
    raise FieldError(f"{where}.modes.{joint}[{k}]", m, "must be a table (freq_hz, damping, "
                     "participation)")


def file_servo_period(data: Mapping[str, Any]) -> float:
    """The servo period [s] of a LoopConfig table's ``hardware.sample_rate_hz``; the 1 ms
    default for a rate that is absent or no positive number (its own field names that)."""
    hw = data.get("hardware")
    rate = hw.get("sample_rate_hz") if isinstance(hw, Mapping) else None
    if isinstance(rate, int | float) and not isinstance(rate, bool) and 0 < rate < math.inf:
        return 1.0 / rate
    return 1.0 / SERVO_RATE_HZ


def _motion(table: Mapping, where: str, period: float) -> Any:
    """A file's motion table as the object, each grid move's ``time_grid`` checked against
    the file's servo ``period`` (named as ``motion.time_grid`` or ``motion.moves[k].
    time_grid``, not as the whole motion)."""
    kind = table.get("type")
    rest = {k: v for k, v in table.items() if k != "type"}
    if kind == "PointToPoint":
        move = _plain(PointToPoint, rest, where)
        try:
            check_servo_grid(move, period)
        except ValueError as err:       # the rate it was checked at: the file's own
            raise FieldError(f"{where}.time_grid", move.time_grid,
                             f"{err} (or set the file's hardware.sample_rate_hz: checked "
                             f"at {1.0 / period:g} Hz)", fmt="{rule}") from None
        return move
    if kind == "MoveSequence":
        _no_unknown_key(rest, ("moves", "dwell"), where + ".")
        moves = rest.get("moves", [])
        if not isinstance(moves, list | tuple) or not all(isinstance(m, Mapping) for m in moves):
            raise FieldError(f"{where}.moves", moves, "must be a list of PointToPoint tables")
        objs = [_motion(m, f"{where}.moves[{k}]", period) for k, m in enumerate(moves)]
        try:
            return MoveSequence(objs, dwell=rest.get("dwell", 0.0))
        except (ValueError, TypeError) as err:
            if "would start at t =" in str(err):    # off the grid: the dwell's to change
                raise FieldError(f"{where}.dwell", rest.get("dwell", 0.0),
                                 " ".join(str(err).split()), fmt="{rule}") from None
            raise _culprit(rest, where + ".", err) from None
    raise FieldError(f"{where}.type", kind, "must be 'PointToPoint' or 'MoveSequence' (other "
                     "motions are not data)")


# ================================================================================= TOML
_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE.match(k) else json.dumps(k)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        return ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):                       # TOML's basic string: JSON's escapes + DEL
        return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"not TOML data: {v!r}")


def _toml(data: Mapping[str, Any], path: str = "") -> str:
    """TOML text of nested tables: each table's values, then its sub-tables."""
    lines = [f"{_key(k)} = {_value(v)}" for k, v in data.items()
             if not isinstance(v, Mapping)]
    text = "\n".join(lines) + ("\n" if lines else "")
    for k, v in data.items():
        if isinstance(v, Mapping):
            sub = f"{path}.{_key(k)}" if path else _key(k)
            text += f"\n[{sub}]\n" + _toml(v, sub)
    return text
