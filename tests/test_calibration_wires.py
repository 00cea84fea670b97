"""The wires' effects of the twin (calibration/effects.py ``wire_<joint>``, section 2.1):
their bound is section 6.1's 4 dB, options_for builds the plant's JointStiffness, and on
the twin the wire of a joint acts on the motion that moves it only."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import pytest

from scara_drake.calibration import EFFECTS, OPTIONAL_EFFECTS, twin_values
from scara_drake.calibration.effects import MIN_DIAGONAL_INERTIA
from scara_drake.calibration.targets import run_motion
from scara_drake.calibration.twin import options_for
from scara_drake.parameters import REVOLUTE_JOINTS
from scara_drake.systems.stiffness import JointStiffness

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "crossval_twin.py"


@pytest.mark.parametrize("name", REVOLUTE_JOINTS)
def test_a_wire_at_its_bound_lifts_the_spectrum_4_db_at_1_hz(name):
    # |1 / (M s^2 + k)| over |1 / (M s^2)| at s = j 2 pi 1 Hz on the smallest M_jj of
    # section 4.2's configurations: 4 dB at the bound (section 6.1), the same for each joint
    e = EFFECTS[f"wire_{name}"]
    assert (e.start, e.low, e.log, e.group, e.unit) == (0.0, 0.0, False, "wires", "N m/rad")
    assert f"wire_{name}" in OPTIONAL_EFFECTS
    M, w = MIN_DIAGONAL_INERTIA[name], 2 * math.pi
    lift_db = 20 * math.log10(abs(1 / (-M * w ** 2 + e.high)) / abs(1 / (-M * w ** 2)))
    assert lift_db == pytest.approx(4.0, abs=1e-9)
    # and the corner sqrt(k / M) stays at 0.61 Hz (tune_twin's argument for leaving it out)
    assert math.sqrt(e.high / M) / (2 * math.pi) == pytest.approx(0.6075, abs=1e-4)


def test_options_for_puts_the_wires_into_the_plant_and_none_without():
    assert options_for({})["joint_stiffness"] is None
    got = options_for({"wire_elbow": 0.05, "wire_wrist": 0.01})["joint_stiffness"]
    assert got == JointStiffness((0.0, 0.05, 0.01))      # neutral: the motion's start
    with pytest.raises(ValueError, match="'wire_shoulder'.*non-negative"):
        options_for({"wire_shoulder": -0.1})


def test_on_the_twin_a_wire_changes_the_motion_of_its_joint_only():
    # motion 1 moves the shoulder alone: the elbow's wire torque changes by k (q_e - q0_e)
    # with q_e off its start by the disturbance only (<= 200 counts), so motion 1 is the
    # twin's to 1 %; the shoulder's own wire of the same k changes it by far more
    base = twin_values()
    ref = run_motion(1, base).metrics()
    elbow = run_motion(1, {**base, "wire_elbow": 0.1}).metrics()
    shoulder = run_motion(1, {**base, "wire_shoulder": 0.1}).metrics()
    for j in REVOLUTE_JOINTS:
        assert elbow[j]["max_error_counts"] == pytest.approx(ref[j]["max_error_counts"],
                                                             rel=0.01)
    assert shoulder["shoulder"]["max_error_counts"] > 1.3 * ref["shoulder"]["max_error_counts"]


def test_crossval_script_refuses_a_non_optional_effect(monkeypatch, capsys):
    spec = importlib.util.spec_from_file_location("crossval_twin", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    monkeypatch.setattr(sys, "argv", ["crossval_twin.py", "--with", "ktau_elbow"])
    with pytest.raises(SystemExit) as err:
        mod.main()
    assert err.value.code == 2
    assert "ktau_elbow" in capsys.readouterr().err
