"""What LoopConfig builds from data, and what it refuses (issue 26, docs/mutation.md).

Written for the survivors of loop_config.py's part-B mutation run (``_data``, ``_build``,
``_object``, ``_plain``, ``_motion``, ``_flexible``, ``_number``, ``_bool``, ``_choice``,
``_triple``, ``_no_unknown_key``, ``resolve_gains``), kept out of the module's list until
that run ended. What they state: the objects a table becomes (the report's gains, a motion's
samples in SI, a FlexibleModel), the value a check stores (a float, a bool, a tuple of three
floats), a number's accepted range at its edges (0, inf, NaN, a bool, a string), the field a
refusal names (``FieldError.name`` / ``.value``; from a file: the one line naming the dotted
key and the value given) and the round trip ``to_dict`` -> ``from_dict``.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib

import numpy as np
import pytest

from scara_drake.datafile import ConfigError
from scara_drake.gains import DECENTRALIZED_GAINS, REPORT_GAINS, DecentralizedGains, OuterLoopGains
from scara_drake.loop_config import (
    FieldError,
    HardwareConfig,
    InnerLoopConfig,
    LoopConfig,
    VerticalConfig,
    resolve_gains,
)
from scara_drake.systems.flexible import FlexibleMode, FlexibleModel
from scara_drake.systems.vertical import TABLE_N1_GAINS, VerticalPdGains
from scara_drake.trajectory import MoveSequence, PointToPoint

_P2P = {"type": "PointToPoint", "q_start": [0.0, 0.0, 0.0], "q_end": [0.5, -0.25, 1.0],
        "v_max": [1.0, 2.0, 4.0], "a_max": [5.0, 5.0, 10.0]}
_INERTIA = {"shoulder": 0.2, "elbow": 0.1, "wrist": 0.02}
_HW_KEYS = ", ".join(f.name for f in dataclasses.fields(HardwareConfig))


def _message(data) -> str:
    """The one-line ConfigError of ``LoopConfig.from_dict(data)``."""
    with pytest.raises(ConfigError) as err:
        LoopConfig.from_dict(data)
    text = str(err.value)
    assert "\n" not in text
    return text


def _refusal(cls, **kw) -> FieldError:
    with pytest.raises(FieldError) as err:
        cls(**kw)
    return err.value


# ===================================================================== numbers
@pytest.mark.parametrize("value", [0, 0.0, 1e-6])
def test_a_delay_may_be_zero_and_is_kept_as_a_float(value):
    # Tc lies in [0, T): zero is allowed (App. M: a delay below one servo period)
    hw = HardwareConfig(delay_s=value)
    assert hw.delay_s == value and type(hw.delay_s) is float
    assert VerticalConfig(position_m=0).position_m == 0.0


@pytest.mark.parametrize("given, stored", [(4000, 4000.0), (np.int64(500), 500.0),
                                           (np.float32(250.0), 250.0), (0.5, 0.5)])
def test_a_rate_is_stored_as_a_python_float(given, stored):
    hw = HardwareConfig(sample_rate_hz=given, delay_s=0.0)
    assert hw.sample_rate_hz == stored and type(hw.sample_rate_hz) is float
    assert hw.period == 1.0 / stored


@pytest.mark.parametrize("value", [0, 0.0, -5, -1e-9, math.inf, -math.inf, math.nan])
def test_a_positive_number_refuses_zero_negative_and_non_finite(value):
    err = _refusal(HardwareConfig, encoder_counts_per_rev=value)
    assert err.name == "encoder_counts_per_rev" and err.rule == "must be positive"
    assert type(err.value) is float       # the number as checked, a float
    assert err.value == value or (math.isnan(value) and math.isnan(err.value))


@pytest.mark.parametrize("value", [True, False, np.True_, "4000", None, (1000.0,)])
def test_a_number_refuses_a_bool_a_string_and_none(value):
    err = _refusal(HardwareConfig, sample_rate_hz=value)
    assert (err.name, err.value, err.rule) == ("sample_rate_hz", value, "must be a number")
    assert str(err) == f"sample_rate_hz must be a number, got {value!r}"


def test_a_file_number_is_named_with_the_value_written():
    # the refusal shows the file's -5, not the float the check saw
    assert _message({"hardware": {"sample_rate_hz": -5}}) == \
        "hardware.sample_rate_hz must be positive, got -5"
    assert _message({"hardware": {"encoder_counts_per_rev": 0}}) == \
        "hardware.encoder_counts_per_rev must be positive, got 0"
    assert _message({"vertical": {"position_m": True}}) == \
        "vertical.position_m must be a number, got True"


# ===================================================================== booleans, choices
@pytest.mark.parametrize("given", [np.True_, np.False_, True, False])
def test_a_numpy_bool_is_stored_as_a_python_bool(given):
    hw = HardwareConfig(quantize=given, dac=given)
    assert hw.quantize is bool(given) and hw.dac is bool(given)
    assert InnerLoopConfig(inertia_only=given).inertia_only is bool(given)


@pytest.mark.parametrize("value", [1, 0, "yes", None, 1.0])
def test_a_bool_refuses_numbers_and_strings(value):
    err = _refusal(HardwareConfig, dac=value)
    assert (err.name, err.value, err.rule) == ("dac", value, "must be True or False")


@pytest.mark.parametrize("cls, name, value, choices", [
    (VerticalConfig, "mode", "up", "'clamped' or 'controlled'"),
    (VerticalConfig, "mode", "Clamped", "'clamped' or 'controlled'"),
    (InnerLoopConfig, "state", 1, "'measured' or 'reference'"),
    (InnerLoopConfig, "backend", "", "'drake' or 'bps'"),
])
def test_a_choice_refuses_what_is_not_one_of_its_strings(cls, name, value, choices):
    err = _refusal(cls, **{name: value})
    assert (err.name, err.value, err.rule) == (name, value, choices)
    assert str(err) == f"{name} must be {choices}, got {value!r}"


def test_every_choice_is_accepted():
    for mode in ("clamped", "controlled"):
        assert VerticalConfig(mode=mode).mode == mode
    for state in ("measured", "reference"):
        assert InnerLoopConfig(state=state).state == state


# ===================================================================== triples
@pytest.mark.parametrize("given, stored", [([1, 2, 3], (1.0, 2.0, 3.0)),
                                           (np.array([0.5, 2.0, 8.0]), (0.5, 2.0, 8.0)),
                                           (2, (2.0, 2.0, 2.0)),
                                           ((1.0, 0.5, 1e-3), (1.0, 0.5, 1e-3))])
def test_a_triple_is_stored_as_three_python_floats(given, stored):
    hw = HardwareConfig(ktau2dac_controller=given, ktau2dac_amplifier=given)
    for value in (hw.ktau2dac_controller, hw.ktau2dac_amplifier):
        assert value == stored and type(value) is tuple
        assert all(type(x) is float for x in value)


@pytest.mark.parametrize("value", [(1.0, 0.0, 3.0), (1.0, -2.0, 3.0), (1.0, 2.0, math.inf),
                                   (math.nan, 1.0, 1.0), "123", ("a", "b", "c"),
                                   (1.0, 2.0), (1.0, 2.0, 3.0, 4.0), {"a": 1.0}])
def test_a_triple_refuses_what_is_not_three_positive_numbers(value):
    err = _refusal(HardwareConfig, ktau2dac_amplifier=value)
    assert err.name == "ktau2dac_amplifier" and err.value is value
    assert err.rule == "must be 3 positive numbers"


def test_the_amplifiers_ktau2dac_may_be_none():
    assert HardwareConfig(ktau2dac_amplifier=None).ktau2dac_amplifier is None


# ===================================================================== resolve_gains
@pytest.mark.parametrize("outer", ["pd", "pd_lowpass", "observer_corrector"])
def test_no_gains_are_the_reports_tables(outer):
    assert resolve_gains(outer, None) is REPORT_GAINS[outer]
    assert LoopConfig(outer_loop=outer).gains is None        # resolved, not stored


def test_no_decentralized_gains_are_table_j1():
    assert resolve_gains("decentralized", None) is DECENTRALIZED_GAINS
    given = DecentralizedGains(kp=(1.0, 2.0, 3.0), kd=(0.1, 0.2, 0.3))
    assert resolve_gains("decentralized", given) is given


@pytest.mark.parametrize("outer, gains, message", [
    ("pid", None, "outer_loop must be one of ('pd', 'pd_lowpass', 'observer_corrector', "
                  "'decentralized'), got 'pid'"),
    ("decentralized", REPORT_GAINS["pd"],
     "outer_loop='decentralized' needs DecentralizedGains"),
    ("pd", DECENTRALIZED_GAINS, "outer_loop='pd' needs OuterLoopGains, got DecentralizedGains"),
    ("pd_lowpass", REPORT_GAINS["pd"], "outer_loop='pd_lowpass' needs gains.lowpass_hz"),
    ("observer_corrector", REPORT_GAINS["pd"],
     "outer_loop='observer_corrector' needs gains.observer_hz and gains.corrector_hz"),
    ("observer_corrector", dataclasses.replace(REPORT_GAINS["observer_corrector"],
                                               corrector_hz=None),
     "outer_loop='observer_corrector' needs gains.observer_hz and gains.corrector_hz"),
    ("observer_corrector", dataclasses.replace(REPORT_GAINS["observer_corrector"],
                                               observer_hz=None),
     "outer_loop='observer_corrector' needs gains.observer_hz and gains.corrector_hz"),
])
def test_gains_a_structure_cannot_use_are_refused_naming_what_is_missing(outer, gains,
                                                                          message):
    with pytest.raises(ValueError) as err:
        resolve_gains(outer, gains)
    assert str(err.value) == message


def test_gains_given_are_returned_as_given():
    lp = REPORT_GAINS["pd_lowpass"]
    assert resolve_gains("pd_lowpass", lp) is lp
    # a pd takes gains with filters too (it does not use them)
    assert resolve_gains("pd", REPORT_GAINS["observer_corrector"]) is \
        REPORT_GAINS["observer_corrector"]


# ===================================================================== tables -> objects
def test_a_decentralized_gains_table_is_decentralized_gains():
    table = {"kp": [700.0, 220.0, 180.0], "kd": [23.0, 7.0, 5.5]}
    for outer in ("decentralized",):
        cfg = LoopConfig.from_dict({"outer_loop": outer, "motion": 1, "gains": table})
        assert cfg.gains == DecentralizedGains(kp=(700.0, 220.0, 180.0), kd=(23.0, 7.0, 5.5))
    # the same table under a decoupled loop is read as OuterLoopGains, which has no kp
    text = _message({"outer_loop": "pd", "motion": 1, "gains": table})
    assert text.startswith("gains.kp = [700.0, 220.0, 180.0]: unknown key gains.kp (valid: "
                           "wd_hz, zeta, ")


def test_an_outer_loop_gains_table_is_outer_loop_gains():
    table = {"wd_hz": [3.2, 1.3, 4.0], "lowpass_hz": [30.0, 30.0, 30.0]}
    cfg = LoopConfig.from_dict({"outer_loop": "pd_lowpass", "motion": 1, "gains": table})
    assert cfg.gains == OuterLoopGains(wd_hz=(3.2, 1.3, 4.0), lowpass_hz=(30.0, 30.0, 30.0))


def test_none_in_a_file_is_the_none_of_the_field():
    # "none" where None means the default (the report's gains), and where the default is
    # not None (Table N.1's 400 Hz lowpass, Table J.1's 120 Hz one): to_dict writes it so
    cfg = LoopConfig.from_dict({"outer_loop": "pd", "motion": 1, "gains": "none",
                                "plant_params": "none"})
    assert cfg == LoopConfig(outer_loop="pd", motion=1) and cfg.gains is None
    vg = VerticalPdGains(lowpass_hz=None)
    dg = DecentralizedGains(kp=(1.0, 2.0, 3.0), kd=(0.1, 0.2, 0.3), lowpass_hz=None)
    cfg = LoopConfig(outer_loop="decentralized", motion=1, gains=dg,
                     vertical=VerticalConfig(gains=vg))
    data = cfg.to_dict()
    assert data["vertical"]["gains"]["lowpass_hz"] == "none"
    assert data["gains"]["lowpass_hz"] == "none"
    back = LoopConfig.from_dict(tomllib.loads(cfg.to_toml()))
    assert back.vertical.gains == vg and back.vertical.gains.lowpass_hz is None
    assert back.gains == dg and back.gains.lowpass_hz is None


def test_to_dict_leaves_out_the_nones_whose_default_is_none():
    data = LoopConfig(outer_loop="pd", motion=1).to_dict()
    for name in ("gains", "plant_params", "model_params", "joint_friction",
                 "decoupler_friction"):
        assert name not in data
    assert "ktau2dac_amplifier" not in data["hardware"]
    assert "motor" not in data["actuators"]
    # every field after a left-out one is still written
    assert list(data) == ["outer_loop", "motion", "fused", "flexible", "error_bound_rad",
                          "log", "hardware", "inner", "actuators", "vertical"]
    assert data["vertical"]["gains"] == dataclasses.asdict(TABLE_N1_GAINS)


def test_a_point_to_point_table_is_its_move_in_si():
    cfg = LoopConfig.from_dict({"outer_loop": "pd", "motion": dict(_P2P, t_start=0.1)})
    m = cfg.motion
    assert isinstance(m, PointToPoint)
    np.testing.assert_array_equal(m.q_start, [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(m.q_end, [0.5, -0.25, 1.0])
    # the move's samples [rad, rad/s, rad/s^2]: the move written out, at rest at q_start
    # until t_start = 0.1 s, at q_end once done
    direct = PointToPoint([0, 0, 0], [0.5, -0.25, 1.0], [1.0, 2.0, 4.0], [5.0, 5.0, 10.0],
                          t_start=0.1)
    assert m.t_start == 0.1 and m.duration == direct.duration
    t = np.linspace(0.0, direct.t_end + 0.5, 101)
    for got, want in zip(m.evaluate(t), direct.evaluate(t), strict=True):
        np.testing.assert_array_equal(got, want)
    q, qd, _ = m.evaluate(np.array([0.05, m.t_end + 1.0]))
    np.testing.assert_array_equal(q[0], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(q[-1], [0.5, -0.25, 1.0], atol=1e-12)
    np.testing.assert_allclose(qd[-1], 0.0, atol=1e-12)


def test_a_move_sequence_table_is_its_moves_with_their_dwell():
    second = dict(_P2P, q_start=_P2P["q_end"], q_end=[0.0, 0.0, 0.0])
    cfg = LoopConfig.from_dict({"outer_loop": "pd", "motion": {
        "type": "MoveSequence", "moves": [_P2P, second], "dwell": 0.25}})
    seq = cfg.motion
    assert isinstance(seq, MoveSequence) and seq.dwell == 0.25 and len(seq.moves) == 2
    np.testing.assert_array_equal(seq.moves[1].q_end, [0.0, 0.0, 0.0])
    # without a dwell: none
    cfg = LoopConfig.from_dict({"outer_loop": "pd", "motion": {
        "type": "MoveSequence", "moves": [_P2P, second]}})
    assert cfg.motion.dwell == 0.0
    assert cfg.motion.duration == pytest.approx(seq.duration - 0.25)


def test_a_flexible_table_is_its_flexible_model():
    table = {"modes": {"elbow": [{"freq_hz": 40.0, "damping": 0.05, "participation": 0.3}],
                       "wrist": []},
             "reference_inertia": _INERTIA}
    cfg = LoopConfig.from_dict({"outer_loop": "pd", "motion": 1, "flexible": table})
    assert cfg.flexible == FlexibleModel(modes={"elbow": (FlexibleMode(40.0, 0.05, 0.3),),
                                                "wrist": ()},
                                         reference_inertia=_INERTIA)


# ===================================================================== refusals of tables
def test_a_part_that_is_not_a_table_is_named():
    assert _message({"hardware": 5}) == \
        "hardware must be a table of HardwareConfig fields, got 5"
    assert _message({"vertical": "controlled"}) == \
        "vertical must be a table of VerticalConfig fields, got 'controlled'"
    assert _message([1]) == "LoopConfig must be a table of LoopConfig fields, got [1]"


def test_an_unknown_key_is_named_with_the_valid_keys():
    assert _message({"hardware": {"rate": 1000, "delay": 0.0}}) == \
        f"hardware.rate = 1000: unknown key hardware.rate (valid: {_HW_KEYS})"
    text = _message({"outer_loop": "pd", "frobnicate": [1]})
    assert text.startswith("frobnicate = [1]: unknown key frobnicate (valid: outer_loop, "
                           "motion, gains, ")
    assert _message({"motion": dict(_P2P, speed=2.0)}) == \
        ("motion.speed = 2.0: unknown key motion.speed (valid: q_start, q_end, v_max, "
         "a_max, j_max, t_start, time_grid)")


def test_a_bad_motion_table_is_named_by_its_place():
    assert _message({"motion": {"type": "CartesianMove"}}) == \
        ("motion.type must be 'PointToPoint' or 'MoveSequence' (other motions are not data), "
         "got 'CartesianMove'")
    assert _message({"motion": {"moves": [_P2P]}}) == \
        ("motion.type must be 'PointToPoint' or 'MoveSequence' (other motions are not data), "
         "got None")
    assert _message({"motion": {"type": "MoveSequence", "moves": [1]}}) == \
        "motion.moves must be a list of PointToPoint tables, got [1]"
    assert _message({"motion": {"type": "MoveSequence", "moves": _P2P}}) == \
        f"motion.moves must be a list of PointToPoint tables, got {_P2P!r}"
    assert _message({"motion": {"type": "MoveSequence", "moves": [_P2P], "dwel": 1}}) == \
        "motion.dwel = 1: unknown key motion.dwel (valid: moves, dwell)"
    # no moves: MoveSequence's own refusal, the table named
    assert _message({"motion": {"type": "MoveSequence"}}) == \
        "motion = {...}: MoveSequence: moves must not be empty"
    # a move of the sequence: named by its index
    bad = dict(_P2P, v_max=-1.0)
    text = _message({"motion": {"type": "MoveSequence", "moves": [_P2P, bad]}})
    assert text.startswith("motion.moves[1].v_max = -1.0: PointToPoint: v_max ")


def test_a_flexible_table_without_inertia_is_named_by_its_inertia():
    assert _message({"flexible": {}}) == \
        "flexible.reference_inertia = {...}: reference_inertia['shoulder'] must be " \
        "positive, got None"
    assert _message({"flexible": {"reference_inertia": dict(_INERTIA, elbow=-1)}}) == \
        "flexible.reference_inertia = {...}: reference_inertia['elbow'] must be " \
        "positive, got -1"
    assert _message({"flexible": {"reference_inertia": [1.0, 2.0]}}).startswith(
        "flexible.reference_inertia = [1.0, 2.0]: ")


def test_a_refusal_in_a_gains_list_keeps_the_culprits_format():
    # a list given for the gains: the value shown is the file's list, the rule the
    # structure's
    assert _message({"outer_loop": "pd", "motion": 1, "gains": [1, 2]}) == \
        "gains = [1, 2]: gains: outer_loop='pd' needs OuterLoopGains, got tuple"


def test_a_combination_of_parts_not_in_the_file_is_named_by_its_field():
    # inner.law is the default here ("inner" is not in the data): named all the same
    text = _message({"fused": True, "actuators": {"kind": "dc_motor"}})
    assert text.startswith("inner.law = 'computed_torque': inner.law='computed_torque' (or "
                           "actuators.kind other than 'ideal') needs fused=False")


# ===================================================================== to_dict
def test_what_is_not_data_is_named_by_its_dotted_place():
    def my_loop(builder, **kw):
        raise AssertionError

    with pytest.raises(FieldError) as err:
        LoopConfig(outer_loop=my_loop, motion=1).to_dict()
    assert (err.value.name, err.value.value) == ("outer_loop", "function")
    assert str(err.value) == "outer_loop = function is not data (a TOML/YAML file cannot " \
                             "hold it)"
    obj = object()
    for options, name in [({"models": [1.0, obj]}, "inner.options.models[1]"),
                          ({"a": {"b": (obj,)}}, "inner.options.a.b[0]"),
                          ({"gain.": obj}, "inner.options.gain.")]:
        with pytest.raises(FieldError) as err:
            LoopConfig(outer_loop="pd", inner=InnerLoopConfig(options=options)).to_dict()
        assert (err.value.name, err.value.value) == (name, "object")


def test_to_dict_gives_plain_python_data():
    cfg = LoopConfig(outer_loop="pd", motion=np.int64(3), inner=InnerLoopConfig(options={
        "flag": np.True_, "n": np.int32(4), "x": np.float32(0.5), "mixed": ["a", 1, True],
        "arr": np.array([[1.0, 2.0], [3.0, 4.0]]), "nested": (1, [2, 3]),
        "names": np.array(["shoulder", "elbow"])}))
    data = cfg.to_dict()
    opts = data["inner"]["options"]
    assert data["motion"] == 3 and type(data["motion"]) is int
    assert opts["flag"] is True and type(opts["n"]) is int and type(opts["x"]) is float
    assert opts["mixed"] == ["a", 1, True] and type(opts["mixed"][1]) is int
    assert opts["arr"] == [[1.0, 2.0], [3.0, 4.0]] and opts["nested"] == [1, [2, 3]]
    assert type(opts["arr"][0][0]) is float
    # an array of strings gives str, not numpy's str_ (which YAML's safe dumper refuses)
    assert opts["names"] == ["shoulder", "elbow"] and type(opts["names"][0]) is str
    assert "- shoulder" in cfg.to_yaml()


def test_to_dict_of_a_move_sequence():
    second = PointToPoint([0.5, -0.25, 1.0], [0, 0, 0], 1.0, 5.0)
    seq = MoveSequence([PointToPoint([0, 0, 0], [0.5, -0.25, 1.0], 1.0, 5.0), second],
                       dwell=0.5)
    data = LoopConfig(outer_loop="pd", motion=seq).to_dict()["motion"]
    assert list(data) == ["type", "dwell", "moves"]
    assert data["type"] == "MoveSequence" and data["dwell"] == 0.5
    assert [m["type"] for m in data["moves"]] == ["PointToPoint"] * 2
    assert data["moves"][1]["q_start"] == [0.5, -0.25, 1.0]
    assert LoopConfig.from_dict({"outer_loop": "pd", "motion": data}).motion.duration == \
        seq.duration


# ===================================================================== found by this run
def test_the_controllers_ktau2dac_is_never_none():
    # None is the amplifier's default (the controller's constants); the controller has no
    # None: a config holding one was accepted and failed only at build time, on NaN counts
    err = _refusal(HardwareConfig, ktau2dac_controller=None)
    assert (err.name, err.value, err.rule) == ("ktau2dac_controller", None,
                                               "must be 3 positive numbers")
    assert _message({"hardware": {"ktau2dac_controller": "none"}}) == \
        "hardware.ktau2dac_controller must be 3 positive numbers, got 'none'"


def test_a_flexible_mode_on_an_unknown_joint_is_named_by_its_joint():
    # it was named flexible.reference_inertia, whose table was right
    modes = [{"freq_hz": 40.0, "damping": 0.05, "participation": 0.3}]
    text = _message({"flexible": {"modes": {"elbow": modes, "knee": modes},
                                  "reference_inertia": _INERTIA}})
    assert text == (f"flexible.modes.knee = {modes!r}: unknown key flexible.modes.knee "
                    "(valid: shoulder, elbow, wrist)")
