"""Survivor tests of systems/plant.py's `scara_indices` refusal (review 24, docs/mutation.md)."""

from __future__ import annotations

from pathlib import Path

import pytest

from scara_drake.systems.plant import scara_indices

TWO_LINK = Path(__file__).resolve().parents[1] / "sdf" / "two_link.sdf"


def _plant(sdf=None):
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(0.0)
    if sdf is not None:
        Parser(plant).AddModels(str(sdf))
    plant.Finalize()
    return plant


def test_a_plant_without_the_wrist_is_refused_naming_it_and_the_plants_joints():
    """sdf/two_link.sdf has the joints base_weld, shoulder and elbow: the wrist is missing."""
    with pytest.raises(ValueError) as err:
        scara_indices(_plant(TWO_LINK))
    assert str(err.value) == (
        "the plant is not the SCARA's: it has no joint 'wrist' (the SCARA's: 'shoulder', "
        "'elbow', 'wrist'; this plant's: 'base_weld', 'shoulder', 'elbow'); make the plant "
        "with make_plant / add_scara, or build an Arm's loop with "
        "build_closed_loop(plant_params=arm)")


def test_an_empty_plant_is_refused_naming_all_three_joints():
    with pytest.raises(ValueError) as err:
        scara_indices(_plant())
    assert str(err.value).startswith(
        "the plant is not the SCARA's: it has no joint 'shoulder', 'elbow', 'wrist' (the "
        "SCARA's: 'shoulder', 'elbow', 'wrist'; this plant's: ); make the plant")
