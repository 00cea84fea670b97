"""The checks of LoopConfig and its parts, stated as a contract (issue 26, docs/mutation.md:
written for the survivors of loop_config.py's run of ``__post_init__``, the parts' checks and
``_check_combinations``; a new file, so that writing it reset no verdict).

What they state: the field a refusal names (``FieldError.name``), the value it shows
(``FieldError.value``) and the limit or type its rule names; the SI value a config holds
after its check (floats, bools, 3-tuples); the report's combination rules (eq. 3.1's
decoupler with the fused or decentralized loops of App. J, the DC motors of section 3.3
with the clamped vertical axis of App. N and the voltage law, torque-side friction
compensation of section 8.2); from_dict's one-line message and its source prefix; equality.
"""

from __future__ import annotations

import math
from types import MappingProxyType

import numpy as np
import pytest

from scara_drake.constants import COMPUTATION_DELAY_S
from scara_drake.datafile import ConfigError
from scara_drake.gains import DECENTRALIZED_GAINS, REPORT_GAINS, OuterLoopGains
from scara_drake.loop_config import (
    OUTER_LOOPS,
    ActuatorConfig,
    FieldError,
    HardwareConfig,
    InnerLoopConfig,
    LoopConfig,
    VerticalConfig,
    resolve_gains,
)
from scara_drake.parameters import ScaraParameters
from scara_drake.systems.actuators import DEFAULT_MOTOR
from scara_drake.systems.flexible import default_flexible_model
from scara_drake.systems.friction import JointFriction
from scara_drake.systems.inner_loops import INNER_LOOPS
from scara_drake.systems.vertical import TABLE_N1_GAINS, VerticalPdGains
from scara_drake.trajectory import resolve_motion

FRICTION = JointFriction(fc=(0.1, 0.1, 0.1))


def _refused(cls, **kw) -> FieldError:
    with pytest.raises(FieldError) as err:
        cls(**kw)
    return err.value


def _wire(builder, **kw):  # a custom outer-loop wiring function (never called here)
    raise AssertionError("not built")


# ------------------------------------------------------------------- FieldError
def test_a_field_error_carries_its_parts_and_formats_them_on_one_line():
    err = FieldError("hardware.delay_s", 0.5, "must lie in [0, 0.001) s")
    assert isinstance(err, ValueError)
    assert (err.name, err.value, err.rule, err.fmt) == ("hardware.delay_s", 0.5,
                                                        "must lie in [0, 0.001) s",
                                                        FieldError.PLAIN)
    assert str(err) == "hardware.delay_s must lie in [0, 0.001) s, got 0.5"
    other = FieldError("a", [1], "r", fmt="{value!r}|{name}|{rule}")
    assert str(other) == "[1]|a|r"


# ------------------------------------------------------------------- HardwareConfig
def test_hardware_defaults_are_section_5_1_and_app_m_in_si_units():
    hw = HardwareConfig()
    assert hw.sample_rate_hz == 1000.0 and hw.delay_s == COMPUTATION_DELAY_S
    assert hw.delay_s == pytest.approx(5e-3 / 24, rel=1e-12)   # App. M: 1/3 ms - 0.125 ms
    assert hw.encoder_counts_per_rev == 4_000_000.0
    assert hw.ktau2dac_controller == (131.0, 283.0, 356.0) and hw.ktau2dac_amplifier is None
    assert hw.period == 1e-3


def test_hardware_numbers_are_kept_as_floats_and_gains_as_float_triples():
    hw = HardwareConfig(sample_rate_hz=np.int64(4000), delay_s=0, encoder_counts_per_rev=4096,
                        quantize=np.bool_(False), dac=np.bool_(False),
                        ktau2dac_controller=2, ktau2dac_amplifier=[1, 2, 3])
    for name, value in (("sample_rate_hz", 4000.0), ("delay_s", 0.0),
                        ("encoder_counts_per_rev", 4096.0)):
        assert getattr(hw, name) == value and type(getattr(hw, name)) is float
    assert hw.quantize is False and hw.dac is False
    assert hw.ktau2dac_controller == (2.0, 2.0, 2.0)
    assert hw.ktau2dac_amplifier == (1.0, 2.0, 3.0)
    assert all(type(k) is float for k in hw.ktau2dac_controller + hw.ktau2dac_amplifier)
    assert HardwareConfig(quantize=True, dac=np.bool_(True)).dac is True


@pytest.mark.parametrize("name, value", [
    ("quantize", 1), ("dac", "yes"),
    ("sample_rate_hz", 0.0), ("sample_rate_hz", -1000.0), ("sample_rate_hz", math.inf),
    ("sample_rate_hz", "1000"), ("delay_s", "2e-4"), ("delay_s", None),
    ("encoder_counts_per_rev", 0.0), ("encoder_counts_per_rev", -4096.0),
    ("encoder_counts_per_rev", True),
    ("ktau2dac_controller", (131.0, -283.0, 356.0)), ("ktau2dac_amplifier", (0.0, 1.0, 1.0)),
])
def test_a_bad_hardware_value_is_named_with_the_value(name, value):
    err = _refused(HardwareConfig, **{name: value})
    assert err.name == name
    assert err.value == value or err.value is value


@pytest.mark.parametrize("rate, delay, ok", [
    (1000.0, 0.0, True), (1000.0, 9.99e-4, True), (1000.0, 1e-3, False),
    (1000.0, 1.5e-3, False), (4000.0, 2.4e-4, True), (4000.0, 2.5e-4, False),
    (500.0, 1.5e-3, True), (500.0, 2.5e-3, False), (1000.0, -1e-6, False),
    (1000.0, math.nan, False), (1000.0, math.inf, False),
])
def test_the_delay_lies_in_zero_to_one_servo_period(rate, delay, ok):
    """App. M: the computation delay Tc is at least 0 and less than one period T = 1/f."""
    if ok:
        hw = HardwareConfig(sample_rate_hz=rate, delay_s=delay)
        assert hw.delay_s == delay and hw.period == 1.0 / rate
        return
    err = _refused(HardwareConfig, sample_rate_hz=rate, delay_s=delay)
    assert err.name == "delay_s"
    assert err.value == delay or math.isnan(delay) and math.isnan(err.value)
    assert f"{1.0 / rate:g}" in err.rule                 # the period it must stay below


# ------------------------------------------------------------------- InnerLoopConfig
def test_every_inner_law_and_option_is_accepted_and_options_are_a_copy():
    for law in INNER_LOOPS:
        assert InnerLoopConfig(law=law).law == law
    given = {"gamma": 3.0}
    inner = InnerLoopConfig(options=given, state="reference", backend="bps",
                            inertia_only=np.bool_(True))
    given["gamma"] = 4.0                                  # the config keeps what it was given
    assert inner.options == {"gamma": 3.0} and type(inner.options) is dict
    assert (inner.state, inner.backend) == ("reference", "bps")
    assert inner.inertia_only is True
    frozen = InnerLoopConfig(options=MappingProxyType({"k": 1}))
    assert type(frozen.options) is dict and frozen.options == {"k": 1}
    plain = InnerLoopConfig()
    assert (plain.law, plain.state, plain.backend, plain.inertia_only) == (
        "computed_torque", "measured", "drake", False)


@pytest.mark.parametrize("name, value, rule", [
    ("law", "pid", str(list(INNER_LOOPS))), ("law", 3, str(list(INNER_LOOPS))),
    ("options", [("gamma", 3.0)], "dict"), ("state", "estimated", "'measured' or 'reference'"),
    ("state", None, "'measured' or 'reference'"), ("inertia_only", 1, "True or False"),
    ("backend", "casadi", "'drake' or 'bps'"),
])
def test_a_bad_inner_loop_value_is_named_with_the_value(name, value, rule):
    err = _refused(InnerLoopConfig, **{name: value})
    assert (err.name, err.value) == (name, value)
    assert rule in err.rule
    if name == "law":                                     # the unknown law, then the choices
        assert str(err).startswith(f"unknown law {value!r}; ")


# ------------------------------------------------------------------- Actuator / Vertical
def test_actuator_kinds_and_motor():
    assert ActuatorConfig().kind == "ideal" and ActuatorConfig().motor is None
    dc = ActuatorConfig(kind="dc_motor", motor=DEFAULT_MOTOR)
    assert dc.kind == "dc_motor" and dc.motor is DEFAULT_MOTOR
    err = _refused(ActuatorConfig, kind="stepper")
    assert (err.name, err.value) == ("kind", "stepper") and err.rule == "'ideal' or 'dc_motor'"
    err = _refused(ActuatorConfig, kind="dc_motor", motor="maxon")
    assert (err.name, err.value) == ("motor", "maxon") and "DCMotorParameters" in err.rule


def test_vertical_modes_position_and_gains():
    v = VerticalConfig(mode="controlled", position_m=np.int64(0))
    assert v.mode == "controlled" and v.position_m == 0.0 and type(v.position_m) is float
    assert VerticalConfig().gains is TABLE_N1_GAINS and VerticalConfig().mode == "clamped"
    gains = VerticalPdGains(gain=2.0)
    assert VerticalConfig(gains=gains).gains is gains
    err = _refused(VerticalConfig, mode="free")
    assert (err.name, err.value) == ("mode", "free") and err.rule == "'clamped' or 'controlled'"
    err = _refused(VerticalConfig, position_m="0.3")
    assert (err.name, err.value) == ("position_m", "0.3")
    err = _refused(VerticalConfig, gains=(1.0, 60.0))
    assert (err.name, err.value) == ("gains", (1.0, 60.0)) and "VerticalPdGains" in err.rule


# ------------------------------------------------------------------- LoopConfig fields
def test_every_built_in_outer_loop_takes_its_report_gains():
    for loop in OUTER_LOOPS:
        cfg = LoopConfig(outer_loop=loop, motion=1)
        assert cfg.outer_loop == loop and cfg.gains is None
        assert resolve_gains(loop, cfg.gains) is (DECENTRALIZED_GAINS if loop == "decentralized"
                                                  else REPORT_GAINS[loop])
    cfg = LoopConfig(outer_loop="pd", motion=1, fused=True, log=np.bool_(False),
                     flexible=np.bool_(True), error_bound_rad=np.int64(1))
    assert cfg.fused is True and cfg.log is False and cfg.flexible is True
    assert type(cfg.flexible) is bool and type(cfg.log) is bool
    assert cfg.error_bound_rad == 1.0 and type(cfg.error_bound_rad) is float
    assert LoopConfig(motion=1, flexible=np.bool_(False)).flexible is False


def test_a_wiring_function_is_an_outer_loop_that_cannot_be_fused():
    cfg = LoopConfig(outer_loop=_wire, motion=1, gains="whatever the function takes")
    assert cfg.outer_loop is _wire and cfg.gains == "whatever the function takes"
    err = _refused(LoopConfig, outer_loop=_wire, motion=1, fused=True)
    assert (err.name, err.value) == ("fused", True) and "built-in" in err.rule
    err = _refused(LoopConfig, outer_loop="pid", motion=1)
    assert (err.name, err.value) == ("outer_loop", "pid")
    assert all(loop in err.rule for loop in OUTER_LOOPS) and "function" in err.rule


def test_gains_the_outer_loop_cannot_take_are_named_with_the_gains():
    bare = OuterLoopGains(wd_hz=(5.5, 2.2, 2.8))                    # no lowpass filter
    err = _refused(LoopConfig, outer_loop="pd_lowpass", motion=1, gains=bare)
    assert err.name == "gains" and err.value is bare
    with pytest.raises(ValueError) as why:
        resolve_gains("pd_lowpass", bare)
    assert err.rule == str(why.value) and str(err) == f"gains: {why.value}"
    err = _refused(LoopConfig, outer_loop="decentralized", motion=1, gains=REPORT_GAINS["pd"])
    assert err.name == "gains" and err.value is REPORT_GAINS["pd"]
    assert LoopConfig(outer_loop="pd_lowpass", motion=1,
                      gains=REPORT_GAINS["pd_lowpass"]).gains is REPORT_GAINS["pd_lowpass"]


def test_a_motion_that_is_no_motion_is_named_with_the_planners_message():
    for bad in (9, True, "seven"):
        with pytest.raises(ValueError) as why:
            resolve_motion(bad)
        err = _refused(LoopConfig, motion=bad)
        assert (err.name, err.value) == ("motion", bad)
        assert err.rule == str(why.value) and str(err) == str(why.value)


@pytest.mark.parametrize("name, value, shown, typename", [
    ("plant_params", "scara.sdf", "str", "ScaraParameters"),
    ("model_params", 3, "int", "ScaraParameters"),
    ("joint_friction", (0.1, 0.1, 0.1), "tuple", "JointFriction"),
    ("decoupler_friction", 0.1, "float", "JointFriction"),
])
def test_an_object_field_of_the_wrong_type_is_named_by_the_type_given(name, value, shown,
                                                                      typename):
    err = _refused(LoopConfig, outer_loop="pd", motion=1, **{name: value})
    assert (err.name, err.value) == (name, shown)
    assert typename in err.rule
    assert str(err).startswith(f"{name} ") and str(err).endswith(f", got {shown}")


@pytest.mark.parametrize("name, value, kind", [
    ("flexible", "yes", "FlexibleModel"), ("flexible", 1, "FlexibleModel"),
    ("fused", 1, "True or False"), ("log", "true", "True or False"),
    ("error_bound_rad", 0.0, "positive"), ("error_bound_rad", -0.05, "positive"),
    ("error_bound_rad", math.inf, "positive"), ("error_bound_rad", "0.05", "number"),
])
def test_a_bad_plain_field_is_named_with_the_value(name, value, kind):
    err = _refused(LoopConfig, outer_loop="pd", motion=1, **{name: value})
    assert (err.name, err.value) == (name, value)
    assert kind in err.rule                               # what the field must be


@pytest.mark.parametrize("name, cls", [("hardware", HardwareConfig), ("inner", InnerLoopConfig),
                                       ("actuators", ActuatorConfig),
                                       ("vertical", VerticalConfig)])
def test_a_part_of_the_wrong_class_is_named(name, cls):
    wrong = VerticalConfig() if cls is not VerticalConfig else HardwareConfig()
    err = _refused(LoopConfig, outer_loop="pd", motion=1, **{name: wrong})
    assert err.name == name and err.value is wrong and cls.__name__ in err.rule


def test_object_fields_of_the_right_type_are_kept():
    p = ScaraParameters.nominal()
    flex = default_flexible_model()
    cfg = LoopConfig(outer_loop="pd", motion=1, plant_params=p, model_params=p, flexible=flex,
                     joint_friction=FRICTION, decoupler_friction=FRICTION)
    assert cfg.plant_params is p and cfg.model_params is p and cfg.flexible is flex
    assert cfg.joint_friction is FRICTION and cfg.decoupler_friction is FRICTION


# ------------------------------------------------------------------- combinations
@pytest.mark.parametrize("position, ok", [(0.0, True), (0.44, True), (0.88, True),
                                          (-0.01, False), (0.8801, False)])
def test_a_held_vertical_axis_lies_in_the_stroke(position, ok):
    """App. N: the PD holds the axis inside its 0..0.88 m stroke; a clamped axis (the
    brake of section 2.1) is not moved, so its position is not checked."""
    vertical = VerticalConfig(mode="controlled", position_m=position)
    if ok:
        assert LoopConfig(motion=1, vertical=vertical).vertical.position_m == position
    else:
        err = _refused(LoopConfig, motion=1, vertical=vertical)
        assert (err.name, err.value) == ("vertical.position_m", position)
        assert "0.88" in err.rule
    clamped = VerticalConfig(mode="clamped", position_m=position)
    assert LoopConfig(motion=1, vertical=clamped).vertical.position_m == position


def test_the_stroke_is_the_plant_robots_own():
    short = ScaraParameters.nominal().replace(z_stroke=0.5)
    at = VerticalConfig(mode="controlled", position_m=0.6)
    assert LoopConfig(motion=1, vertical=at).vertical.position_m == 0.6
    err = _refused(LoopConfig, motion=1, vertical=at, plant_params=short)
    assert (err.name, err.value) == ("vertical.position_m", 0.6) and "0.5" in err.rule
    inside = VerticalConfig(mode="controlled", position_m=0.5)
    assert LoopConfig(motion=1, vertical=inside, plant_params=short).plant_params is short


_DC = ActuatorConfig(kind="dc_motor")


_DECOUPLED = "fused=False and a decoupled outer loop"


@pytest.mark.parametrize("kw, culprit, value, needs", [
    # eq. 3.1's decoupler (the inner loop) needs a decoupled outer loop, not fused (App. J)
    ({"inner": InnerLoopConfig(law="passivity"), "fused": True}, "inner.law", "passivity",
     _DECOUPLED),
    ({"inner": InnerLoopConfig(law="passivity"), "outer_loop": "decentralized"},
     "inner.law", "passivity", _DECOUPLED),
    ({"actuators": _DC, "fused": True}, "inner.law", "computed_torque", _DECOUPLED),
    ({"actuators": _DC, "outer_loop": "decentralized"}, "inner.law", "computed_torque",
     _DECOUPLED),
    # the DC motors of section 3.3 run with the vertical axis clamped
    ({"actuators": _DC, "vertical": VerticalConfig(mode="controlled")},
     "actuators.kind", "dc_motor", "vertical.mode='clamped'"),
    # friction compensation (section 8.2) adds torque: only with ideal actuators
    ({"actuators": _DC, "decoupler_friction": FRICTION}, "decoupler_friction", "JointFriction",
     "actuators.kind='ideal'"),
    # the voltage law drives DC motors
    ({"inner": InnerLoopConfig(law="motor_dynamics")}, "inner.law", "motor_dynamics",
     "actuators.kind='dc_motor'"),
])
def test_combinations_the_report_rules_out_are_named(kw, culprit, value, needs):
    kw = {"outer_loop": "pd", **kw}
    err = _refused(LoopConfig, motion=1, **kw)
    assert (err.name, err.value) == (culprit, value)
    assert needs in err.rule                              # the setting it needs instead
    if culprit != "decoupler_friction":
        assert str(err).startswith(f"{culprit}={value!r} ")
    else:
        # no value to quote (the model is an object): the field and the rule alone
        assert str(err) == f"decoupler_friction {err.rule}" and "'ideal'" in err.rule


@pytest.mark.parametrize("kw", [
    {"outer_loop": "pd", "fused": True},
    {"outer_loop": "decentralized"},
    {"outer_loop": "observer_corrector", "inner": InnerLoopConfig(law="passivity")},
    {"outer_loop": "pd", "actuators": _DC},
    {"outer_loop": "pd", "actuators": _DC, "inner": InnerLoopConfig(law="motor_dynamics")},
    {"outer_loop": "pd", "decoupler_friction": FRICTION, "joint_friction": FRICTION},
    {"outer_loop": "pd_lowpass", "vertical": VerticalConfig(mode="controlled")},
])
def test_combinations_the_report_allows_are_kept(kw):
    cfg = LoopConfig(motion=1, **kw)
    for name, value in kw.items():
        assert getattr(cfg, name) == value


# ------------------------------------------------------------------- from_dict, equality
def test_from_dict_refusals_are_one_line_naming_the_key_and_the_source():
    with pytest.raises(FieldError) as direct:
        LoopConfig(outer_loop="pd", motion=1, error_bound_rad=0.0)
    data = {"outer_loop": "pd", "motion": 1, "error_bound_rad": 0.0}
    with pytest.raises(ConfigError) as err:
        LoopConfig.from_dict(data)
    assert str(err.value) == str(direct.value)            # a plain error: the field's own
    with pytest.raises(ConfigError) as err:
        LoopConfig.from_dict(data, source="run.toml")
    assert str(err.value) == f"run.toml: {direct.value}"
    bad_mode = {"vertical": {"mode": "free"}}
    with pytest.raises(ConfigError) as err:
        LoopConfig.from_dict(bad_mode, source="run.yaml")
    text = str(err.value)
    assert text.startswith("run.yaml: vertical.mode = 'free': vertical.mode must be ")
    assert text.endswith(", got 'free'") and "\n" not in text
    with pytest.raises(ConfigError) as err:
        LoopConfig.from_dict(bad_mode)
    assert str(err.value).startswith("vertical.mode = 'free': ")


def test_equal_configs_compare_by_their_data_and_wiring_functions_by_identity():
    a = LoopConfig(outer_loop=_wire, motion=2)
    assert a == LoopConfig(outer_loop=_wire, motion=2)
    assert a != LoopConfig(outer_loop=lambda builder, **kw: None, motion=2)
    assert a != LoopConfig(outer_loop=_wire, motion=3)
    assert LoopConfig.__eq__(a, 3) is NotImplemented
    assert (a == "observer_corrector") is False
    cfg = LoopConfig(outer_loop="pd", motion=2, hardware=HardwareConfig(delay_s=1e-4))
    back = LoopConfig.from_dict(cfg.to_dict())
    assert back == cfg and back.hardware.delay_s == 1e-4 and back is not cfg
    with pytest.raises(FieldError) as err:
        a.to_dict()
    assert err.value.name == "outer_loop"
