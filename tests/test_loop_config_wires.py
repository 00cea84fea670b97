"""LoopConfig.joint_stiffness through its files (review 21): TOML and YAML round trips with
the neutral left to the motion's start (no key: TOML has no null) and given, the one-line
errors naming the dotted key, and an arm from a file refusing the SCARA's wires on either
side (plant or decoupler model)."""

from __future__ import annotations

from pathlib import Path

import pytest

from scara_drake import LoopConfig, build_closed_loop
from scara_drake.arm import load_arm
from scara_drake.loop_config import ConfigError
from scara_drake.systems.stiffness import JointStiffness

TWO_LINK = Path(__file__).resolve().parents[1] / "sdf" / "two_link.sdf"


@pytest.mark.parametrize("suffix", [".toml", ".yaml"])
@pytest.mark.parametrize("neutral", [None, (1.5, -0.25, 3.0)])
def test_a_file_round_trips_the_wires(tmp_path, suffix, neutral):
    cfg = LoopConfig(outer_loop="pd", motion=4,
                     joint_stiffness=JointStiffness((0.3, 0.1, 0.02), neutral=neutral))
    path = tmp_path / f"loop{suffix}"
    cfg.write(path)
    text = path.read_text()
    assert "joint_stiffness" in text and ("neutral" in text) == (neutral is not None)
    back = LoopConfig.from_file(path)
    assert back == cfg and back.joint_stiffness.neutral == neutral
    # and the loop it builds has the block; without the field, none
    assert build_closed_loop(back).has_subsystem("joint_stiffness")
    plain = tmp_path / f"plain{suffix}"
    LoopConfig(outer_loop="pd", motion=4).write(plain)
    assert "joint_stiffness" not in plain.read_text()
    assert LoopConfig.from_file(plain).joint_stiffness is None


@pytest.mark.parametrize("table, message", [
    ({"stiffness": [0.1, -1, 0]}, "loop.toml: joint_stiffness.stiffness = [0.1, -1, 0]: "
     "JointStiffness.stiffness must be non-negative (a wire pulls the joint back), got "
     "(0.1, -1, 0)"),
    ({"stiffness": [0.1, 1, 0], "neutral": [1, 2]}, "loop.toml: joint_stiffness.neutral = "
     "[1, 2]: JointStiffness.neutral must be 3 numbers (shoulder, elbow, wrist), got (1, 2)"),
    ({"stiffnes": [0.1, 1, 0]}, "loop.toml: joint_stiffness.stiffnes = [0.1, 1, 0]: unknown "
     "key joint_stiffness.stiffnes (valid: stiffness, neutral)"),
    ([0.1, 1, 0], "loop.toml: joint_stiffness = [0.1, 1, 0]: joint_stiffness must be a "
     "JointStiffness or None, got [0.1, 1, 0]"),
])
def test_a_bad_wires_table_is_one_line_naming_the_key(table, message):
    with pytest.raises(ConfigError) as err:
        LoopConfig.from_dict({"joint_stiffness": table}, source="loop.toml")
    assert str(err.value) == message


@pytest.mark.parametrize("side", ["plant_params", "model_params"])
def test_an_arm_on_either_side_refuses_the_wires(side):
    arm = load_arm(TWO_LINK)
    with pytest.raises(ValueError, match=r"joint_stiffness .*section 2\.1, its wires"):
        LoopConfig(**{side: arm}, joint_stiffness=JointStiffness((0.1, 0.1, 0.1)))
