"""Tests for the surviving mutants of scara_drake/arm/loader.py (issue 26, docs/mutation.md).

Created empty before the module's first mutation run, so that tests added here re-open only
the survivors (editing a listed test file resets every verdict of the functions it covers).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from scara_drake.arm import load_arm

ROOT = Path(__file__).resolve().parent.parent

_INERTIAL = ('<inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" '
             'ixz="0" iyz="0"/></inertial>')


def _urdf(links: dict[str, str], joints: list[tuple[str, str, str, str]]) -> str:
    """A URDF of ``links`` (name -> inner XML) and ``joints`` (name, type, parent, child),
    every moving joint about z with limits."""
    body = "".join(f'<link name="{n}">{inner}</link>' for n, inner in links.items())
    for name, kind, parent, child in joints:
        limit = ('<limit lower="-1" upper="1" effort="1" velocity="1"/>'
                 if kind != "fixed" else "")
        body += (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
                 f'<child link="{child}"/><axis xyz="0 0 1"/>{limit}</joint>')
    return f'<robot name="r">{body}</robot>'


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _refused(path: Path, message: str, **kwargs) -> None:
    """load_arm raises ValueError with exactly ``message`` after the file's name."""
    with pytest.raises(ValueError) as info:
        load_arm(path, **kwargs)
    assert str(info.value) == f"{path.name}: {message}"


def test_a_body_that_breaks_the_triangle_inequality_is_named(tmp_path):
    """Drake replaces such an inertia by a made-up one (a warning only: M = 0.0015 kg m^2 for
    this link), so the numbers written in the file are checked; the equality still loads."""
    bad = _INERTIAL.replace('izz="0.1"', 'izz="0.5"')        # 0.1 + 0.1 < 0.5
    path = _write(tmp_path, "tri.urdf", _urdf({"base": "", "a": bad},
                                              [("ja", "revolute", "base", "a")]))
    _refused(path, "link 'a': inertia breaks the triangle inequality, principal moments "
                   "[0.1, 0.1, 0.5]")
    edge = _INERTIAL.replace('izz="0.1"', 'izz="0.2"')       # 0.1 + 0.1 = 0.2: a flat plate
    path = _write(tmp_path, "plate.urdf", _urdf({"base": "", "a": edge},
                                                [("ja", "revolute", "base", "a")]))
    np.testing.assert_allclose(load_arm(path).mass_matrix([0.0]), [[0.2]], rtol=1e-12)
    sdf = (ROOT / "sdf" / "two_link.sdf").read_text()
    written = "<ixx>0.005</ixx><iyy>0.05</iyy><izz>0.05</izz>"
    assert written in sdf
    path = _write(tmp_path, "tri.sdf", sdf.replace(
        written, "<ixx>0.005</ixx><iyy>0.05</iyy><izz>0.2</izz>", 1))
    _refused(path, "link 'upper_arm': inertia breaks the triangle inequality, principal "
                   "moments [0.005, 0.05, 0.2]")


def test_two_actuators_on_one_joint_are_refused(tmp_path):
    """A second transmission on j1 (1e-4 kg m^2 at ratio 10: 0.01 kg m^2): Drake's M then
    holds 0.01 on j1's diagonal, not 2 + 0.01, so no reflected-inertia column could match
    it; the file is refused, naming the joint and both actuators."""
    geared = Path(__file__).resolve().parent / "data" / "geared_arm.urdf"
    second = ('<transmission type="SimpleTransmission" name="t1b"><actuator name="m1b">'
              '<drake:rotor_inertia value="1e-4"/><drake:gear_ratio value="10"/></actuator>'
              '<joint name="j1"/><mechanicalReduction>1</mechanicalReduction></transmission>')
    path = _write(tmp_path, "two.urdf", geared.read_text().replace("</robot>",
                                                                   second + "</robot>"))
    _refused(path, "joint 'j1' has two actuators ('m1', 'm1b'): Drake's mass matrix keeps "
                   "only one's reflected inertia; give the joint one actuator")
    # j1 left out (locked): its two actuators are no joint's
    np.testing.assert_allclose(load_arm(path, joints=("j2", "j3")).reflected_inertia,
                               [0.25, 0.0], rtol=1e-12)
