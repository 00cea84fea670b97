"""Tests for the surviving mutants of scara_drake/arm/limits.py (issue 26, docs/mutation.md).

Created empty before the module's first mutation run, so that tests added here re-open only
the survivors (editing a listed test file resets every verdict of the functions it covers).
What they state: each of the module docstring's cases read from a file written here, with
the value, its source and whether a Drake actuator carries it -- an SDF ``<effort>`` that is
positive (an actuator), negative (SDFormat's "not enforced": none), zero (passive: refused
when read as a limit, none for the DAC's default), a URDF bare ``<limit effort>`` below
1 N m, and a file whose ``<transmission>`` comes before its joints.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from scara_drake.arm import load_arm
from scara_drake.arm.limits import file_limits

ROOT = Path(__file__).resolve().parent.parent
TWO_LINK = ROOT / "sdf" / "two_link.sdf"
DATA = Path(__file__).resolve().parent / "data"
FOUR = DATA / "four_link.urdf"
GEARED = DATA / "geared_arm.urdf"
SDF_WHERE = "file: joint 'shoulder' <axis><limit><effort>"


def _two_link_with_effort(tmp_path: Path, value: str) -> Path:
    """tests' sdf/two_link.sdf with ``<effort>value</effort>`` on the shoulder."""
    first = "<upper>3.14159</upper>"
    path = tmp_path / f"effort_{value}.sdf"
    path.write_text(TWO_LINK.read_text().replace(first, f"{first}<effort>{value}</effort>", 1))
    return path


@pytest.mark.parametrize("check_bare", [True, False])
@pytest.mark.parametrize("value", ["12", "0.5"])
def test_a_positive_sdf_effort_is_its_actuators_limit(tmp_path, value, check_bare):
    """Drake makes an actuator of an SDF <effort>: its limit, below 1 N m too."""
    shoulder, elbow = file_limits(load_arm(_two_link_with_effort(tmp_path, value)),
                                  check_bare=check_bare)
    assert shoulder.effort == float(value) and shoulder.actuated
    assert shoulder.effort_source == "file: actuator 'shoulder' effort_limit"
    assert elbow.effort is None and not elbow.actuated
    assert elbow.effort_source == "none in the file"


def test_a_negative_sdf_effort_is_no_limit(tmp_path):
    """-1 is SDFormat's default, "not enforced": no limit, read as a limit or not."""
    arm = load_arm(_two_link_with_effort(tmp_path, "-1"))
    shoulder = file_limits(arm)[0]
    assert shoulder.effort is None and not shoulder.actuated
    assert shoulder.effort_source == "none in the file"
    shoulder = file_limits(arm, check_bare=False)[0]
    assert shoulder.effort is None and not shoulder.actuated
    assert shoulder.effort_source == f"{SDF_WHERE} = '-1', not a limit"


def test_a_zero_sdf_effort_is_refused_as_a_limit_and_is_none_for_the_dac(tmp_path):
    """0 is SDFormat's passive joint (Drake makes no actuator): refused by default (the DAC's
    full scale must be positive), none with check_bare=False, saying why."""
    arm = load_arm(_two_link_with_effort(tmp_path, "0"))
    assert arm.chain.plant.num_actuators() == 1                 # the elbow's only
    with pytest.raises(ValueError, match=r"effort_0.sdf: joint 'shoulder': effort limit '0' "
                                         r"must be a positive number"):
        file_limits(arm)
    shoulder = file_limits(arm, check_bare=False)[0]
    assert shoulder.effort is None and not shoulder.actuated
    assert shoulder.effort_source == f"{SDF_WHERE} = '0', not a limit"


def test_a_bare_urdf_effort_below_one_is_a_limit(tmp_path):
    """four_link's pitch with <limit effort="0.5"> and no transmission: 0.5 N m, from the
    element (not an actuator), velocity 3 rad/s as written."""
    path = tmp_path / "small.urdf"
    path.write_text(FOUR.read_text().replace('effort="50"', 'effort="0.5"'))
    limits = {lim.joint: lim for lim in file_limits(load_arm(path))}
    pitch = limits["pitch"]
    assert pitch.effort == 0.5 and not pitch.actuated and pitch.velocity == 3.0
    assert pitch.effort_source == 'file: joint \'pitch\' <limit effort="...">'
    assert [lim.effort for lim in limits.values()] == [100.0, 100.0, 0.5, 20.0]


def test_transmissions_before_the_joints_hide_no_joint(tmp_path):
    """The geared arm with its <transmission>s moved to the top of the file (their <joint>
    children come first) and a bare limit of 7 N m on j3: every joint is still read."""
    text = GEARED.read_text().replace('<axis xyz="1 0 0"/>',
                                      '<axis xyz="1 0 0"/><limit effort="7" velocity="3"/>')
    trans = re.findall(r"<transmission type=.*?</transmission>", text, flags=re.S)
    assert len(trans) == 2
    for t in trans:
        text = text.replace(t, "")
    text = text.replace('xmlns:drake="http://drake.mit.edu">',
                        'xmlns:drake="http://drake.mit.edu">' + "".join(trans), 1)
    path = tmp_path / "first.urdf"
    path.write_text(text)
    j1, j2, j3 = file_limits(load_arm(path))
    assert (j1.effort, j1.actuated, j1.velocity) == (80.0, True, 2.5)
    assert (j2.effort, j2.actuated, j2.velocity) == (30.0, True, 4.0)
    assert (j3.effort, j3.actuated, j3.velocity) == (7.0, False, 3.0)
    assert j3.effort_source == 'file: joint \'j3\' <limit effort="...">'
    assert (j1.reflected_inertia, j2.reflected_inertia, j3.reflected_inertia) == pytest.approx(
        (2.0, 0.25, 0.0), rel=1e-12)
