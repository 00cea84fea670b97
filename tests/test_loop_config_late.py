"""Tests written for the survivors of loop_config.py's first mutation run (issue 26,
docs/mutation.md), kept apart from the module's list until that run ended.

What they state: a refusal's culprit (``FieldError.name``) and its value
(``FieldError.value``), not its prose; TOML text that tomllib reads back to the same data,
non-finite numbers and keys that need quoting included; YAML in the fields' own order; the
file format chosen by the suffix.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
import yaml

from scara_drake.arm import load_arm
from scara_drake.loop_config import FieldError, HardwareConfig, InnerLoopConfig, LoopConfig
from scara_drake.systems.arm_blocks import ArmMove
from scara_drake.systems.flexible import default_flexible_model
from scara_drake.systems.friction import JointFriction

TWO_LINK = Path(__file__).resolve().parents[1] / "sdf" / "two_link.sdf"


@pytest.fixture(scope="module")
def arm():
    return load_arm(TWO_LINK)


@pytest.fixture(scope="module")
def move():
    return ArmMove(q_start=(0.0, 0.0), q_end=(0.1, 0.3), duration=0.5)


def _refusal(**kw) -> FieldError:
    with pytest.raises(FieldError) as err:
        LoopConfig(**kw)
    return err.value


# ------------------------------------------------------------------- an Arm's config
@pytest.mark.parametrize("field, value, shown", [
    ("flexible", default_flexible_model(), "FlexibleModel"),
    ("joint_friction", JointFriction(fc=(0.1, 0.1, 0.1)), "JointFriction"),
    ("decoupler_friction", JointFriction(fc=(0.1, 0.1, 0.1)), "JointFriction"),
])
def test_an_arm_refuses_the_scaras_parts_by_field_and_type(arm, move, field, value, shown):
    err = _refusal(outer_loop="pd", motion=move, plant_params=arm, **{field: value})
    assert (err.name, err.value) == (field, shown)
    # the message shows the culprit and the type given, one line
    assert str(err).startswith(f"{field} = {shown!r} ") and "\n" not in str(err)


@pytest.mark.parametrize("bound", [-0.1, 0.0, math.inf, math.nan])
def test_an_arms_error_bound_must_be_a_positive_finite_angle(arm, move, bound):
    err = _refusal(outer_loop="pd", motion=move, plant_params=arm, error_bound_rad=bound)
    assert err.name == "error_bound_rad"
    assert err.value == bound or (math.isnan(bound) and math.isnan(err.value))
    assert "positive" in err.rule
    # and a positive one is kept, as a float
    cfg = LoopConfig(outer_loop="pd", motion=move, plant_params=arm, error_bound_rad=1)
    assert cfg.error_bound_rad == 1.0 and isinstance(cfg.error_bound_rad, float)


@pytest.mark.parametrize("name", ["ktau2dac_controller", "ktau2dac_amplifier"])
def test_an_arm_refuses_the_scaras_dac_scale_by_its_dotted_name(arm, move, name):
    hw = HardwareConfig(**{name: (1.0, 2.0, 3.0)})
    err = _refusal(outer_loop="pd", motion=move, plant_params=arm, hardware=hw)
    assert (err.name, err.value) == (f"hardware.{name}", (1.0, 2.0, 3.0))
    assert str(err).startswith(f"hardware.{name} = (1.0, 2.0, 3.0) ")


# ------------------------------------------------------------------- the culprit of a table
_P2P = {"type": "PointToPoint", "q_start": [0.0, 0.0, 0.0], "q_end": [0.1, 0.2, 0.3],
        "v_max": [1.0, 1.0, 1.0], "a_max": [5.0, 5.0, 5.0]}


@pytest.mark.parametrize("key, value", [("v_max", -1.0), ("a_max", [0.0, 1.0, 1.0]),
                                        ("q_end", [0.1, 0.2])])
def test_a_bad_motion_table_is_named_by_the_key_the_error_mentions(key, value):
    data = {"outer_loop": "pd", "motion": dict(_P2P, **{key: value})}
    with pytest.raises(ValueError) as err:
        LoopConfig.from_dict(data)
    assert str(err.value).startswith(f"motion.{key} = {value!r}: PointToPoint: {key} ")


def test_a_bad_move_sequence_dwell_is_named():
    data = {"outer_loop": "pd", "motion": {"type": "MoveSequence", "moves": [_P2P],
                                           "dwell": -1.0}}
    with pytest.raises(ValueError) as err:
        LoopConfig.from_dict(data)
    assert str(err.value).startswith("motion.dwell = -1.0: MoveSequence: dwell ")


def test_an_error_that_names_no_key_of_its_table_blames_the_table():
    # ScaraParameters(m2=-1.0) misses its other fields: the message names those (m1, I1,
    # ...), not m2, and does not quote -1.0: the culprit is the table, shown as {...}
    data = {"outer_loop": "pd", "motion": 1, "plant_params": {"m2": -1.0}}
    with pytest.raises(ValueError) as err:
        LoopConfig.from_dict(data)
    text = str(err.value)
    assert text.startswith("plant_params = {...}: ScaraParameters.__init__() missing 12 ")
    assert "\n" not in text


def test_a_mode_that_is_not_a_table_is_named_by_its_place():
    data = {"outer_loop": "pd", "motion": 1,
            "flexible": {"modes": {"shoulder": [1.5]}}}
    with pytest.raises(ValueError) as err:
        LoopConfig.from_dict(data)
    text = str(err.value)
    assert "flexible.modes.shoulder[0]" in text and "1.5" in text


# ------------------------------------------------------------------- TOML and YAML text
def test_toml_text_keeps_non_finite_numbers_and_quotes_keys():
    opts = {"gain": math.inf, "floor": -math.inf, "unset": math.nan, "two words": 1,
            "flag": True, "off": False, "name": "caf\u00e9\x7f", "list": [1.5, -math.inf]}
    cfg = LoopConfig(outer_loop="pd", motion=1, inner=InnerLoopConfig(options=opts))
    text = cfg.to_toml()
    back = tomllib.loads(text)["inner"]["options"]
    assert back["gain"] == math.inf and back["floor"] == -math.inf
    assert math.isnan(back["unset"])
    assert back["two words"] == 1 and back["flag"] is True and back["off"] is False
    assert back["name"] == "caf\u00e9\x7f" and back["list"] == [1.5, -math.inf]
    assert '"two words" = 1' in text


def test_yaml_keeps_the_fields_order_and_yml_is_yaml(tmp_path):
    cfg = LoopConfig(outer_loop="pd", motion=3)
    text = cfg.to_yaml()
    data = yaml.safe_load(text)
    assert list(data) == list(cfg.to_dict())            # the dataclass's order, not sorted
    assert list(data) != sorted(data)
    for suffix in (".yml", ".YML", ".yaml"):
        path = tmp_path / f"c{suffix}"
        cfg.write(path)
        assert yaml.safe_load(path.read_text(encoding="utf-8")) == cfg.to_dict()
        with pytest.raises(tomllib.TOMLDecodeError):
            tomllib.loads(path.read_text(encoding="utf-8"))
        assert LoopConfig.from_file(path) == cfg
    path = tmp_path / "c.toml"
    cfg.write(path)
    assert tomllib.loads(path.read_text(encoding="utf-8")) == cfg.to_dict()


def test_a_file_that_holds_no_table_is_refused_naming_the_file(tmp_path):
    path = tmp_path / "list.yaml"
    path.write_text("- 1\n- 2\n", encoding="utf-8")
    with pytest.raises(ValueError) as err:
        LoopConfig.from_file(path)
    assert str(err.value).startswith(f"{path}: ") and str(err.value).endswith("got list")


def test_config_fields_give_every_field_a_doc():
    from scara_drake.loop_config import config_fields

    fields = config_fields()
    assert all(isinstance(f.doc, str) for f in fields)
    assert {f.name for f in fields} >= {"hardware.sample_rate_hz", "inner.law", "motion"}
    np.testing.assert_equal([f.doc == "" for f in fields if f.name == "hardware.delay_s"],
                            [False])


# ------------------------------------------------------------------- the flexible table
_INERTIA = {"shoulder": 0.2, "elbow": 0.1, "wrist": 0.02}


def test_a_flexible_table_without_modes_is_a_rigid_flexible_model():
    from scara_drake.systems.flexible import FlexibleModel

    cfg = LoopConfig.from_dict({"outer_loop": "pd", "motion": 1,
                                "flexible": {"reference_inertia": _INERTIA}})
    assert cfg.flexible == FlexibleModel(modes={}, reference_inertia=_INERTIA)


@pytest.mark.parametrize("flexible, name, value", [
    ({"modes": [1], "reference_inertia": _INERTIA}, "flexible.modes", [1]),
    ({"modes": {"shoulder": 3}, "reference_inertia": _INERTIA}, "flexible.modes.shoulder", 3),
])
def test_a_bad_flexible_table_is_named_by_its_place(flexible, name, value):
    with pytest.raises(ValueError) as err:
        LoopConfig.from_dict({"outer_loop": "pd", "motion": 1, "flexible": flexible})
    assert str(err.value).startswith(f"{name} must be a ")
    assert str(err.value).endswith(f", got {value!r}")


def test_an_unknown_key_of_the_flexible_table_is_named_with_its_table():
    with pytest.raises(ValueError) as err:
        LoopConfig.from_dict({"outer_loop": "pd", "motion": 1, "flexible": {"mode": {}}})
    assert "unknown key flexible.mode (valid: modes, reference_inertia)" in str(err.value)


# ------------------------------------------------------------------- the keyword form
def test_the_keyword_form_takes_every_documented_keyword():
    from scara_drake import ScaraParameters
    from scara_drake.gains import REPORT_GAINS

    P = ScaraParameters.nominal()
    kw = {"model_params": P.with_payload(0.5, 0.1), "plant_params": P, "fused": False,
          "gains": REPORT_GAINS["observer_corrector"],
          "joint_friction": JointFriction(fc=(0.1, 0.1, 0.1)),
          "decoupler_friction": JointFriction(fc=(0.1, 0.1, 0.1))}
    cfg = LoopConfig.from_keywords(outer_loop="observer_corrector", motion=2, **kw)
    assert cfg.outer_loop == "observer_corrector" and cfg.motion == 2
    for name, value in kw.items():
        assert getattr(cfg, name) == value, name
    # inner_options given reach the inner loop's options; None is the default (no options)
    opts = LoopConfig.from_keywords(outer_loop="pd", motion=1, inner_options={"gamma": 2.0})
    assert opts.inner.options == {"gamma": 2.0}
    none = LoopConfig.from_keywords(outer_loop="pd", motion=1, inner_options=None)
    assert none == LoopConfig(outer_loop="pd", motion=1) and none.inner.options == {}


def test_an_unknown_keyword_is_refused_with_the_valid_names():
    with pytest.raises(ValueError) as err:
        LoopConfig.from_keywords(outer_loop="pd", motion=1, bogus=1, sample_rate=2)
    text = str(err.value)
    assert text.startswith("unknown option(s) ['bogus', 'sample_rate']; valid: [")
    assert "'sample_rate_hz'" in text and "'error_bound_rad'" in text
    # every keyword the form takes is named, the loads of the plant too
    for name in ("joint_friction", "decoupler_friction", "joint_stiffness", "plant_params",
                 "gains", "inner_options", "motor"):
        assert f"'{name}'" in text


def test_a_parts_refusal_in_the_keyword_form_uses_the_flat_names():
    with pytest.raises(FieldError) as err:
        LoopConfig.from_keywords(outer_loop="pd", motion=1, sample_rate_hz=-1.0)
    assert (err.value.name, err.value.value) == ("sample_rate_hz", -1.0)
    with pytest.raises(FieldError) as err:
        LoopConfig.from_keywords(outer_loop="pd", motion=1, inner_loop="passivity", fused=True)
    assert err.value.name == "inner_loop"
    assert "(or actuators other than 'ideal')" in str(err.value)


def test_toml_text_is_a_text_file_without_runs_of_blank_lines():
    # a table that holds only sub-tables ([flexible] of the default flexible model) and the
    # last table's values: one newline at the end, never two blank lines in a row
    from scara_drake.systems.flexible import default_flexible_model

    for cfg in (LoopConfig(outer_loop="pd", motion=1),
                LoopConfig(outer_loop="pd", motion=1, flexible=default_flexible_model())):
        text = cfg.to_toml()
        assert text.endswith("\n") and not text.endswith("\n\n")
        assert "\n\n\n" not in text
        assert LoopConfig.from_dict(tomllib.loads(text)) == cfg
