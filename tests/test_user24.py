"""Review 24: a control engineer wiring their own controller diagram (findings turned tests)."""

from __future__ import annotations

from pathlib import Path

import pytest

from scara_drake.systems.arm_outer_loops import check_outer_loop

TWO_LINK = Path(__file__).resolve().parents[1] / "sdf" / "two_link.sdf"


def _my_wiring(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    raise AssertionError("never wired")


def test_a_wiring_function_on_an_arm_is_refused_by_its_name_not_its_repr():
    """build_closed_loop(outer_loop=my_fn, plant_params=arm) said "got '<function ...
    at 0x7f...>'"; analysis.open_loop said why. Both now name the function and the reason."""
    with pytest.raises(ValueError) as err:
        check_outer_loop(_my_wiring)
    msg = str(err.value)
    assert "'_my_wiring'" in msg and "0x" not in msg
    assert "SCARA" in msg and "'pd', 'pd_lowpass' or 'observer_corrector'" in msg


def test_a_name_an_arm_lacks_is_still_refused_as_before():
    with pytest.raises(ValueError, match="must be one of .* for an arm, got 'lead_lag'"):
        check_outer_loop("lead_lag")
    assert check_outer_loop("pd") == "pd"


def test_build_closed_loop_refuses_a_wiring_function_on_an_arm_by_name():
    from scara_drake.arm import load_arm
    from scara_drake.diagrams import build_closed_loop
    from scara_drake.systems.arm_blocks import ArmMove

    arm = load_arm(TWO_LINK)
    with pytest.raises(ValueError, match="outer_loop '_my_wiring': a wiring function's loop is "
                                         "the SCARA's") as err:
        build_closed_loop(outer_loop=_my_wiring, motion=ArmMove((0.2, 0.5), (1.0, -0.4), 1.0),
                          plant_params=arm)
    assert "0x" not in str(err.value)


def _arm_plant():
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(0.0)
    Parser(plant).AddModels(str(TWO_LINK))
    plant.Finalize()
    return plant


def test_the_scaras_blocks_refuse_another_plant_by_its_joints():
    """make_delay(plant) on a plant parsed from an arm's own file ended in Drake's
    "GetJointByName(): There is no Joint named 'shoulder'"; it is the SCARA's block, and
    the refusal says so, names the plant's joints and where an arm's loop is built."""
    from scara_drake.constants import COMPUTATION_DELAY_S
    from scara_drake.systems.hardware import make_delay

    with pytest.raises(ValueError) as err:
        make_delay(_arm_plant(), delay_s=COMPUTATION_DELAY_S)
    msg = str(err.value)
    assert "'shoulder', 'elbow', 'wrist'" in msg and "'elbow'" in msg
    assert "SCARA" in msg and "build_closed_loop(plant_params=arm)" in msg
    assert "GetJointByName" not in msg


def test_the_scaras_plant_still_maps():
    from scara_drake.systems.plant import make_plant, scara_indices

    ix = scara_indices(make_plant(vertical="clamped"))
    assert len(ix.q_revolute) == 3 and ix.q_vertical is None
