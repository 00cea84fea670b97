"""LoopConfig (scara_drake/loop_config.py): one typed configuration of the closed loop.

Round trips through dict, TOML and YAML over the fields (Hypothesis); the config form of
``build_closed_loop`` against the keyword form bit for bit on the 12 configurations of the
bit-identity check; config-file errors as one line naming the dotted key and its value.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, reject, settings
from hypothesis import strategies as st

import scara_drake as sd
from scara_drake.datafile import ConfigError
from scara_drake.diagrams import ClosedLoopOptions as DiagramsOptions
from scara_drake.loop_config import (
    OUTER_LOOPS,
    ActuatorConfig,
    ClosedLoopOptions,
    FieldError,
    HardwareConfig,
    InnerLoopConfig,
    LoopConfig,
    VerticalConfig,
    config_fields,
)
from scara_drake.systems.actuators import DCMotorParameters
from scara_drake.systems.flexible import FlexibleMode, FlexibleModel
from scara_drake.systems.inner_loops import INNER_LOOPS
from scara_drake.systems.vertical import VerticalPdGains
from scara_drake.trajectory import MoveSequence, PointToPoint

NOMINAL = sd.ScaraParameters.nominal()
#: text a file can hold (no lone surrogates)
TEXT = st.text(st.characters(blacklist_categories=("Cs",)), max_size=5)


# ===================================================================== strategies
def _f(lo: float, hi: float):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def _triple(lo: float, hi: float):
    return st.tuples(_f(lo, hi), _f(lo, hi), _f(lo, hi))


@st.composite
def hardware(draw):
    rate = draw(_f(100.0, 1e4))
    return HardwareConfig(sample_rate_hz=rate, delay_s=draw(_f(0.0, 0.99)) / rate,
                          quantize=draw(st.booleans()),
                          encoder_counts_per_rev=draw(_f(1.0, 1e8)), dac=draw(st.booleans()),
                          ktau2dac_controller=draw(_triple(1.0, 1e3)),
                          ktau2dac_amplifier=draw(st.none() | _triple(1.0, 1e3)))


@st.composite
def gains(draw, outer_loop: str):
    if draw(st.booleans()):
        return None
    if outer_loop == "decentralized":
        return sd.DecentralizedGains(kp=draw(_triple(0.1, 1e4)), kd=draw(_triple(0.1, 1e3)),
                                     lowpass_hz=draw(st.none() | _triple(1.0, 500.0)))
    need_lp, need_obs = outer_loop == "pd_lowpass", outer_loop == "observer_corrector"
    def opt(s):
        return s | st.none()

    return sd.OuterLoopGains(
        wd_hz=draw(_triple(0.5, 50.0)), zeta=draw(_triple(0.2, 3.0)),
        ki=draw(_triple(0.0, 100.0)),
        lowpass_hz=draw(_triple(1.0, 500.0) if need_lp else opt(_triple(1.0, 500.0))),
        lowpass_on=draw(st.sampled_from(["velocity", "feedback"])),
        observer_hz=draw(_triple(1.0, 100.0) if need_obs else opt(_triple(1.0, 100.0))),
        corrector_hz=draw(_triple(1.0, 100.0) if need_obs else opt(_triple(1.0, 100.0))),
        kp_override=draw(st.none() | _triple(0.0, 1e4)))


@st.composite
def point_to_point(draw, q_start=None):
    q0 = draw(_triple(-3.0, 3.0)) if q_start is None else q_start
    grid = draw(st.sampled_from([None, 1e-3, 2.5e-4]))
    t0 = draw(_f(0.0, 1.0))
    return PointToPoint(q0, draw(_triple(-3.0, 3.0)), draw(_triple(0.5, 20.0)),
                        draw(_triple(0.5, 50.0)), j_max=draw(st.none() | _f(10.0, 1e3)),
                        t_start=t0 if grid is None else round(t0 / grid) * grid,  # on it
                        time_grid=grid)


@st.composite
def motions(draw):
    kind = draw(st.sampled_from(["number", "p2p", "sequence"]))
    if kind == "number":
        return draw(st.integers(1, 8))
    first = draw(point_to_point())
    if kind == "p2p":
        return first
    second = draw(point_to_point(q_start=tuple(first.q_end)))
    dwell = draw(_f(0.0, 1.0))
    if second.time_grid is not None:    # the second move starts on its grid
        g = second.time_grid
        dwell = max(math.ceil((first.t_end + dwell) / g) * g - first.t_end, 0.0)
    return MoveSequence([first, second], dwell=dwell)


@st.composite
def flexible(draw):
    kind = draw(st.sampled_from(["bool", "model"]))
    if kind == "bool":
        return draw(st.booleans())
    mode = st.builds(FlexibleMode, _f(1.0, 500.0), _f(0.01, 0.5), _f(-0.9, 5.0))
    modes = draw(st.dictionaries(st.sampled_from(list(sd.REVOLUTE_JOINTS)),
                                 st.lists(mode, max_size=2)))
    inertia = {j: draw(_f(0.01, 10.0)) for j in sd.REVOLUTE_JOINTS}
    return FlexibleModel(modes=modes, reference_inertia=inertia)


@st.composite
def params(draw):
    if draw(st.booleans()):
        return None
    return NOMINAL.replace(m1=NOMINAL.m1 * draw(_f(0.5, 1.5)),
                           I2=NOMINAL.I2 * draw(_f(0.5, 1.5)),
                           m_carriage=NOMINAL.m_carriage * draw(_f(0.5, 1.5)))


@st.composite
def loop_configs(draw):
    outer = draw(st.sampled_from(OUTER_LOOPS))
    motor = draw(st.none() | st.builds(DCMotorParameters, _triple(0.5, 10.0),
                                       _triple(1e-3, 0.1), _triple(0.5, 20.0),
                                       st.none() | _triple(0.5, 20.0), _f(10.0, 1e3)))
    vgains = draw(st.builds(VerticalPdGains, _f(0.1, 10.0), _f(1.0, 200.0),
                            st.none() | _f(10.0, 1e3), _f(0.3, 1.5), _f(0.0, 1.0)))
    try:
        return LoopConfig(
            outer_loop=outer, motion=draw(motions()), gains=draw(gains(outer)),
            fused=draw(st.booleans()), flexible=draw(flexible()),
            plant_params=draw(params()), model_params=draw(params()),
            error_bound_rad=draw(_f(1e-4, 1.0)), log=draw(st.booleans()),
            hardware=draw(hardware()),
            inner=InnerLoopConfig(law=draw(st.sampled_from(list(INNER_LOOPS))),
                                  options=draw(st.dictionaries(
                                      st.sampled_from(["gamma", "lam", "mode"]),
                                      _f(0.0, 10.0) | TEXT, max_size=2)),
                                  state=draw(st.sampled_from(["measured", "reference"])),
                                  inertia_only=draw(st.booleans()),
                                  backend=draw(st.sampled_from(["drake", "bps"]))),
            actuators=ActuatorConfig(kind=draw(st.sampled_from(["ideal", "dc_motor"])),
                                     motor=motor),
            vertical=VerticalConfig(mode=draw(st.sampled_from(["clamped", "controlled"])),
                                    position_m=draw(_f(0.0, 0.5)), gains=vgains))
    except FieldError:                       # a combination the loop does not allow
        reject()


SETTINGS = settings(max_examples=60, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


# ===================================================================== round trips
@SETTINGS
@given(loop_configs())
def test_dict_round_trip_is_exact(cfg):
    data = cfg.to_dict()
    back = LoopConfig.from_dict(data)
    assert back == cfg
    assert back.to_dict() == data
    if isinstance(cfg.motion, PointToPoint):  # the arrays themselves, not only their data
        for name in ("q_start", "q_end", "v_max", "a_max"):
            assert np.array_equal(getattr(back.motion, name), getattr(cfg.motion, name))
        assert back.motion.duration == cfg.motion.duration
    assert back.hardware == cfg.hardware and back.vertical == cfg.vertical
    assert back.plant_params == cfg.plant_params and back.gains == cfg.gains


@SETTINGS
@given(loop_configs())
def test_toml_round_trip_is_exact(cfg):
    text = cfg.to_toml()
    assert tomllib.loads(text) == cfg.to_dict()
    assert LoopConfig.from_dict(tomllib.loads(text)) == cfg


@SETTINGS
@given(loop_configs())
def test_yaml_round_trip_is_exact(cfg):
    text = cfg.to_yaml()
    assert yaml.safe_load(text) == cfg.to_dict()
    assert LoopConfig.from_dict(yaml.safe_load(text)) == cfg


@pytest.mark.parametrize("suffix", [".toml", ".yaml"])
def test_file_round_trip(tmp_path, suffix):
    cfg = LoopConfig(outer_loop="pd_lowpass", motion=PointToPoint([0, 0, 0], [1, -1, 0.5],
                                                                  10, 10, time_grid=1e-3),
                     flexible=FlexibleModel(modes={"elbow": (FlexibleMode(40.0, 0.05, 0.3),)},
                                            reference_inertia={"shoulder": 1.0, "elbow": 0.5,
                                                               "wrist": 0.1}),
                     hardware=HardwareConfig(sample_rate_hz=4000.0, delay_s=1e-4),
                     vertical=VerticalConfig(mode="controlled", position_m=0.3))
    path = tmp_path / f"loop{suffix}"
    cfg.write(path)
    assert LoopConfig.from_file(path) == cfg


def test_what_is_not_data_is_refused_naming_the_field():
    def my_loop(builder, **kw):
        raise AssertionError

    with pytest.raises(ValueError, match="outer_loop = function is not data"):
        LoopConfig(outer_loop=my_loop, motion=1).to_dict()
    with pytest.raises(ValueError, match=r"inner.options.model = object is not data"):
        LoopConfig(outer_loop="pd", inner=InnerLoopConfig(options={"model": object()})).to_dict()
    # a config that is not data still compares: the object by identity
    obj = object()
    a = LoopConfig(outer_loop="pd", inner=InnerLoopConfig(options={"model": obj}))
    assert a == a.replace() and a != a.replace(inner=InnerLoopConfig(options={"model": 1}))


# ===================================================================== fields
def test_every_field_has_a_doc_and_a_dotted_name_from_dict_reads():
    fields = config_fields()
    names = [f.name for f in fields]
    assert len(names) == len(set(names))
    assert {"hardware.sample_rate_hz", "inner.law", "vertical.gains", "actuators.motor",
            "outer_loop", "motion", "fused"} <= set(names)
    for f in fields:
        assert f.doc.strip(), f.name
    # every leaf of LoopConfig and its parts is listed once
    n_leaves = sum(len(dataclasses.fields(c)) for c in (HardwareConfig, InnerLoopConfig,
                                                        ActuatorConfig, VerticalConfig))
    assert len(fields) == len(dataclasses.fields(LoopConfig)) - 4 + n_leaves
    # the defaults the helper lists are the config's
    default = LoopConfig()
    for f in fields:
        obj = default
        for part in f.name.split("."):
            obj = getattr(obj, part)
        assert obj == f.default, f.name


def test_one_dotted_key_from_a_cli_lands_in_its_part():
    cfg = LoopConfig.from_dict({"hardware": {"sample_rate_hz": 4000}, "vertical": {
        "mode": "controlled"}, "outer_loop": "pd", "motion": 3})
    assert cfg.period == 2.5e-4 and cfg.vertical.mode == "controlled"
    assert cfg.hardware.sample_rate_hz == 4000.0 and isinstance(cfg.hardware.sample_rate_hz,
                                                                  float)


# ===================================================================== file errors
def _error(tmp_path, text: str, suffix: str = ".toml") -> str:
    path = tmp_path / f"bad{suffix}"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        LoopConfig.from_file(path)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(str(path))
    return msg


def test_unknown_key_is_one_line_naming_it(tmp_path):
    msg = _error(tmp_path, '[hardware]\nsample_rate = 1000\n')
    assert "unknown key hardware.sample_rate" in msg and "1000" in msg
    assert "sample_rate_hz" in msg                       # the valid keys
    msg = _error(tmp_path, 'outer_loop = "pd"\nfrobnicate = true\n')
    assert "unknown key frobnicate" in msg
    msg = _error(tmp_path, 'vertical:\n  gains:\n    gian: 1.0\n', ".yaml")
    assert "vertical.gains.gian" in msg and "1.0" in msg


def test_wrong_type_is_one_line_naming_it(tmp_path):
    msg = _error(tmp_path, '[hardware]\nquantize = "yes"\n')
    assert msg.endswith("hardware.quantize must be True or False, got 'yes'")
    msg = _error(tmp_path, '[hardware]\nsample_rate_hz = "fast"\n')
    assert "hardware.sample_rate_hz" in msg and "'fast'" in msg
    msg = _error(tmp_path, 'motion = "seven"\n')
    assert "motion" in msg and "'seven'" in msg
    msg = _error(tmp_path, 'outer_loop = "pd"\n[gains]\nwd_hz = "fast"\n')
    assert "gains.wd_hz = 'fast'" in msg


def test_out_of_range_value_is_one_line_naming_it(tmp_path):
    msg = _error(tmp_path, '[hardware]\nsample_rate_hz = -5\n')
    assert "hardware.sample_rate_hz" in msg and "-5" in msg and "positive" in msg
    msg = _error(tmp_path, '[hardware]\ndelay_s = 0.002\n')
    assert "hardware.delay_s" in msg and "0.002" in msg and "one servo period" in msg
    msg = _error(tmp_path, '[vertical]\nmode = "controlled"\nposition_m = 5.0\n')
    assert "vertical.position_m" in msg and "5.0" in msg and "stroke" in msg
    msg = _error(tmp_path, '[vertical.gains]\nzero_hz = -60\n')
    assert "vertical.gains.zero_hz = -60" in msg
    msg = _error(tmp_path, 'motion = 9\n')
    assert "motion = 9" in msg and "1-8" in msg
    msg = _error(tmp_path, 'error_bound_rad = 0.0\n')
    assert "error_bound_rad" in msg and "0.0" in msg


def test_file_level_errors_are_the_readers(tmp_path):
    assert "invalid TOML" in _error(tmp_path, "[hardware\n")
    assert "invalid YAML" in _error(tmp_path, "a: [1\n", ".yaml")
    path = tmp_path / "latin1.toml"
    path.write_bytes('motion = 1 # caf\xe9\n'.encode("latin-1"))
    with pytest.raises(ConfigError, match="not UTF-8"):
        LoopConfig.from_file(path)
    with pytest.raises(FileNotFoundError):
        LoopConfig.from_file(tmp_path / "missing.toml")


# ===================================================================== the flat view
def test_closed_loop_options_is_the_flat_view_with_the_same_checks():
    assert DiagramsOptions is ClosedLoopOptions            # still importable where it was
    cfg = LoopConfig(hardware=HardwareConfig(sample_rate_hz=4000.0, delay_s=1e-4),
                     vertical=VerticalConfig(mode="controlled"))
    o = cfg.options
    assert o.sample_rate_hz == 4000.0 and o.delay_s == 1e-4 and o.vertical == "controlled"
    assert o.period == 2.5e-4
    assert o.vertical_gains == VerticalPdGains()
    for kwargs, match in [(dict(sample_rate_hz=-1.0), "sample_rate_hz must be positive"),
                          (dict(vertical="up"), "vertical must be"),
                          (dict(decoupler_backend="c"), "decoupler_backend must be"),
                          (dict(vertical_gains=(4e5, 4e3)), "vertical_gains must be")]:
        with pytest.raises(ValueError, match=match):
            ClosedLoopOptions(**kwargs)


def test_keyword_and_config_forms_refuse_mixing():
    with pytest.raises(ValueError, match="not both"):
        sd.build_closed_loop(LoopConfig(), outer_loop="pd")
    with pytest.raises(ValueError, match="outer_loop="):
        sd.build_closed_loop(motion=1)
    with pytest.raises(ValueError, match="must be a LoopConfig"):
        sd.build_closed_loop({"outer_loop": "pd"})


# ===================================================================== bit identity
#: The 12 configurations of the bit-identity check (tools/snapshot.py), keyword form.
CONFIGS = {
    "pd_m1": dict(outer_loop="pd", motion=1),
    "pdlp_m3": dict(outer_loop="pd_lowpass", motion=3),
    "oc_m7": dict(outer_loop="observer_corrector", motion=7),
    "oc_m7_fused": dict(outer_loop="observer_corrector", motion=7, fused=True),
    "pd_m2_fused": dict(outer_loop="pd", motion=2, fused=True),
    "dec_m1": dict(outer_loop="decentralized", motion=1),
    "oc_bps_m5": dict(outer_loop="observer_corrector", motion=5, decoupler_backend="bps"),
    "pd_noflex_noq": dict(outer_loop="pd", motion=4, flexible=False, quantize=False, dac=False),
    "oc_ref_state": dict(outer_loop="observer_corrector", motion=6,
                         decoupler_state="reference"),
    "pd_passivity": dict(outer_loop="pd", motion=1, inner_loop="passivity"),
    "pd_adaptive_ct": dict(outer_loop="pd", motion=1, inner_loop="adaptive_computed_torque"),
    "oc_vertical": dict(outer_loop="observer_corrector", motion=8, vertical="controlled"),
}


@pytest.mark.parametrize("name", list(CONFIGS))
def test_config_form_equals_keyword_form_bit_for_bit(name):
    kw = CONFIGS[name]
    # the config goes through its TOML text, as a file would
    cfg = LoopConfig.from_dict(tomllib.loads(LoopConfig.from_keywords(**kw).to_toml()))
    a = sd.simulate(sd.build_closed_loop(**kw), 0.15)
    b = sd.simulate(sd.build_closed_loop(cfg), 0.15)
    assert a.status.completed and b.status.completed
    assert np.array_equal(a.t, b.t)
    assert a.signals.keys() == b.signals.keys() and len(a.signals) >= 8
    for key in a.signals:
        assert np.array_equal(a.signals[key], b.signals[key]), key
    assert b.closed_loop.config == cfg and b.closed_loop.options == cfg.options


def test_keyword_form_errors_keep_the_flat_names():
    for kwargs, match in [(dict(vertical="controlled", vertical_position_m=5.0),
                           "vertical_position_m must lie in the 0..0.88 m stroke"),
                          (dict(inner_loop="motor_dynamics"),
                           "inner_loop='motor_dynamics' drives voltage: it needs "
                           "actuators='dc_motor'"),
                          (dict(actuators="dc_motor", vertical="controlled"),
                           "actuators='dc_motor' needs vertical='clamped'")]:
        with pytest.raises(ValueError, match=match):
            sd.build_closed_loop(outer_loop="pd", motion=1, **kwargs)
    assert math.isclose(LoopConfig.from_keywords(outer_loop="pd", motion=1,
                                                 delay_s=1e-4).hardware.delay_s, 1e-4)
