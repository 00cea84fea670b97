"""Tests for the surviving mutants of scara_drake/arm/loader.py (issue 26, docs/mutation.md).

Created empty before the module's first mutation run, so that tests added here re-open only
the survivors (editing a listed test file resets every verdict of the functions it covers).
"""

from __future__ import annotations

import re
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


def test_two_root_links_are_no_serial_chain(tmp_path):
    """Two URDF links that are nobody's child: two fixed bases, named both."""
    path = _write(tmp_path, "two_roots.urdf",
                  _urdf({"base": "", "a": _INERTIAL, "other": "", "b": _INERTIAL},
                        [("ja", "revolute", "base", "a"), ("jb", "revolute", "other", "b")]))
    _refused(path, "more than one root link ('base', 'other'): not a serial chain")


def test_a_branch_after_a_joint_names_that_joint(tmp_path):
    """jb and jc both hang from link a, below joint ja (not from the world)."""
    path = _write(tmp_path, "branch.urdf",
                  _urdf({"base": "", "a": _INERTIAL, "b": _INERTIAL, "c": _INERTIAL},
                        [("ja", "revolute", "base", "a"), ("jb", "revolute", "a", "b"),
                         ("jc", "revolute", "a", "c")]))
    _refused(path, "not a serial chain: joints 'jb' and 'jc' both follow joint 'ja' (a branch "
                   "at link 'a'); pass joints= to pick one path")
    # and at the world: both joints follow it
    path = _write(tmp_path, "fork.urdf",
                  _urdf({"base": "", "a": _INERTIAL, "b": _INERTIAL},
                        [("ja", "revolute", "base", "a"), ("jb", "revolute", "base", "b")]))
    _refused(path, "not a serial chain: joints 'ja' and 'jb' both follow the world (a branch "
                   "at link 'base'); pass joints= to pick one path")


def test_joints_must_be_moving_distinct_and_known(tmp_path):
    path = _write(tmp_path, "tool.urdf",
                  _urdf({"base": "", "a": _INERTIAL, "b": _INERTIAL, "tool": _INERTIAL},
                        [("ja", "revolute", "base", "a"), ("jb", "prismatic", "a", "b"),
                         ("weld", "fixed", "b", "tool")]))
    arm = load_arm(path, joints=("ja", "jb"))
    assert arm.joint_names == ("ja", "jb")
    _refused(path, "joint 'weld' of type 'weld' cannot be used (revolute or prismatic only)",
             joints=("ja", "weld"))
    _refused(path, "joints= repeats a joint: ['ja', 'jb', 'ja']", joints=("ja", "jb", "ja"))
    with pytest.raises(ValueError) as info:
        load_arm(path, joints=("jx",))
    assert re.fullmatch(r"tool\.urdf: joint 'jx' not found \(joints: (\w+, )+\w+\)",
                        str(info.value))
    assert {"ja", "jb", "weld"} <= set(re.findall(r"\w+", str(info.value).split("joints: ")[1]))
    # a single joint is a chain too
    assert load_arm(path, joints=("jb",)).num_joints == 1
    np.testing.assert_allclose(load_arm(path, joints=("jb",)).gravity, [0.0, 0.0, -9.81])


def test_the_suffix_is_case_blind_and_a_massless_base_loads(tmp_path):
    """'.URDF' is a URDF; the fixed base may have mass 0 (only moving links need one)."""
    base = '<inertial><mass value="0"/><inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" ' \
           'iyz="0"/></inertial>'
    path = _write(tmp_path, "ARM.URDF", _urdf({"base": base, "a": _INERTIAL},
                                               [("ja", "revolute", "base", "a")]))
    arm = load_arm(path)
    assert arm.joint_names == ("ja",) and arm.link_names == ("a",)
    np.testing.assert_allclose(arm.mass_matrix([0.0]), [[0.1]], rtol=1e-12)


def test_files_that_are_no_xml_or_numbers_are_named(tmp_path):
    path = _write(tmp_path, "broken.urdf", '<robot name="r"><link name="a">')
    with pytest.raises(ValueError) as info:
        load_arm(path)
    assert str(info.value).startswith("broken.urdf: not well-formed XML (")
    for text, message in (
            (_INERTIAL.replace('value="1"', 'value="heavy"'),
             "link 'a': mass 'heavy' is not a number"),
            (_INERTIAL.replace('value="1"', 'value="inf"'),
             "link 'a': mass must be positive, got inf"),
            (_INERTIAL.replace('value="1"', 'value="nan"'),
             "link 'a': mass must be positive, got nan")):
        path = _write(tmp_path, "mass.urdf", _urdf({"base": "", "a": text},
                                                    [("ja", "revolute", "base", "a")]))
        _refused(path, message)
    path = _write(tmp_path, "effort.urdf", _urdf({"base": "", "a": _INERTIAL},
                                                 [("ja", "revolute", "base", "a")])
                  .replace('effort="1"', 'effort="strong"'))
    _refused(path, "joint 'ja': effort limit 'strong' is not a number")
    path = _write(tmp_path, "planar.urdf", _urdf({"base": "", "a": _INERTIAL},
                                                 [("ja", "planar", "base", "a")]))
    _refused(path, "joint 'ja' of type 'planar' (a planar joint) is not supported: use "
                   "revolute, continuous, prismatic or fixed joints")


def test_a_body_that_breaks_the_triangle_inequality_is_named(tmp_path):
    """Drake replaces such an inertia by a made-up one (a warning only: M = 0.0015 kg m^2 for
    this link), so the numbers written in the file are checked; the equality still loads."""
    bad = _INERTIAL.replace('izz="0.1"', 'izz="0.5"')        # 0.1 + 0.1 < 0.5
    path = _write(tmp_path, "tri.urdf", _urdf({"base": "", "a": bad},
                                              [("ja", "revolute", "base", "a")]))
    _refused(path, "link 'a': inertia breaks the triangle inequality, principal moments "
                   "[0.1, 0.1, 0.5]")
    lopsided = _INERTIAL.replace('ixx="0.1" iyy="0.1" izz="0.1"',
                                 'ixx="0.01" iyy="0.3" izz="0.5"')      # 0.01 + 0.3 < 0.5
    path = _write(tmp_path, "lop.urdf", _urdf({"base": "", "a": lopsided},
                                              [("ja", "revolute", "base", "a")]))
    _refused(path, "link 'a': inertia breaks the triangle inequality, principal moments "
                   "[0.01, 0.3, 0.5]")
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


def _sdf_world(gravity: str) -> str:
    link = ('<link name="a"><inertial><pose>0.5 0 0 0 0 0</pose><mass>2</mass><inertia>'
            '<ixx>1e-3</ixx><iyy>1e-3</iyy><izz>1e-3</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz>'
            '</inertia></inertial></link>')
    joints = ('<joint name="w" type="fixed"><parent>world</parent><child>base</child></joint>'
              '<joint name="j" type="revolute"><parent>base</parent><child>a</child>'
              '<axis><xyz>0 0 1</xyz></axis></joint>')
    return (f'<sdf version="1.9"><world name="w"><gravity>{gravity}</gravity>'
            f'<model name="m"><link name="base"/>{link}{joints}</model></world></sdf>')


def test_sdf_gravity_is_three_finite_numbers(tmp_path):
    """A 2 kg point 0.5 m out on a joint about z holds 0.5 * 2 * g_y under gravity along y."""
    arm = load_arm(_write(tmp_path, "g.sdf", _sdf_world("0 -3.7 0")))
    np.testing.assert_allclose(arm.gravity, [0.0, -3.7, 0.0])
    assert arm.inverse_dynamics([0.0], [0.0], [0.0])[0] == pytest.approx(0.5 * 2 * 3.7,
                                                                         rel=1e-12)
    # SDFormat itself refuses two numbers, a word or inf; a fourth number reaches our check
    _refused(_write(tmp_path, "bad.sdf", _sdf_world("0 0 -9.81 0")),
             "<gravity> '0 0 -9.81 0' is not three finite numbers")


def test_a_negative_rotor_inertia_is_named_and_an_unused_joints_rotor_is_left_out(tmp_path):
    """geared_arm.urdf: j1's rotor 2e-4 kg m^2 at ratio 100 (2 kg m^2 reflected), j2's 1e-4
    at 50 (0.25). A negative rotor inertia is named with its actuator; with joints= j2, j3
    the locked j1's rotor is no joint's."""
    geared = Path(__file__).resolve().parent / "data" / "geared_arm.urdf"
    path = _write(tmp_path, "rotor.urdf", geared.read_text().replace(
        'drake:rotor_inertia value="2e-4"', 'drake:rotor_inertia value="-2e-4"'))
    _refused(path, "actuator 'm1' of joint 'j1': reflected inertia -2.0 must be finite and "
                   "non-negative")
    np.testing.assert_allclose(load_arm(geared).reflected_inertia, [2.0, 0.25, 0.0],
                               rtol=1e-12)
    np.testing.assert_allclose(load_arm(geared, joints=("j2", "j3")).reflected_inertia,
                               [0.25, 0.0], rtol=1e-12)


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


def test_a_file_drake_cannot_parse_gets_drakes_first_line(tmp_path):
    """URDF has no infinite effort: Drake's own error, its first line, after the file name."""
    path = _write(tmp_path, "inf.urdf", _urdf({"base": "", "a": _INERTIAL},
                                              [("ja", "revolute", "base", "a")])
                  .replace('effort="1"', 'effort="inf"'))
    with pytest.raises(ValueError) as info:
        load_arm(path)
    text = str(info.value)
    assert text.startswith("inf.urdf: Drake could not parse it: ") and "\n" not in text
    assert text.endswith("error: Expected single value for attribute 'effort' got 'inf'")


def test_a_link_from_an_included_file_is_checked_on_drakes_values(tmp_path):
    """An SDF <include> brings a link the file itself does not write: its 0.5 kg, 2e-3 kg m^2
    palm, 0.1 m off the axis, is checked and used from Drake's plant (M = 2e-3 + 0.5 0.1^2)."""
    _write(tmp_path, "hand.sdf",
           '<sdf version="1.9"><model name="hand"><link name="palm"><inertial>'
           '<pose>0.1 0 0 0 0 0</pose><mass>0.5</mass><inertia><ixx>2e-3</ixx><iyy>2e-3</iyy>'
           '<izz>2e-3</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial></link>'
           '</model></sdf>')
    path = _write(tmp_path, "outer.sdf",
                  f'<sdf version="1.9"><model name="arm"><link name="base"/>'
                  f'<joint name="w" type="fixed"><parent>world</parent><child>base</child>'
                  f'</joint><include><uri>file://{tmp_path / "hand.sdf"}</uri><name>hand</name>'
                  f'</include><joint name="j" type="revolute"><parent>base</parent>'
                  f'<child>hand::palm</child><axis><xyz>0 0 1</xyz></axis></joint>'
                  f'</model></sdf>')
    arm = load_arm(path)
    assert arm.link_names == ("palm",)
    np.testing.assert_allclose(arm.mass_matrix([0.0]), [[2e-3 + 0.5 * 0.1**2]], rtol=1e-12)


def test_a_chain_of_chosen_joints_is_the_full_arm_with_the_others_locked():
    """four_link.urdf (lift, swing, pitch, roll, then a welded tool0): joints= swing, roll
    locks lift and pitch at 0, so M and the torques are the full arm's rows and columns of
    swing and roll at lift = pitch = 0 (speeds and accelerations 0); the moving bodies are
    those below swing, the tool0 welded to the hand among them."""
    four = Path(__file__).resolve().parent / "data" / "four_link.urdf"
    full, sub = load_arm(four), load_arm(four, joints=("swing", "roll"))
    assert [b.name() for b in full.chain.bodies] == ["slider", "arm1", "arm2", "hand", "tool0"]
    assert [b.name() for b in sub.chain.bodies] == ["arm1", "arm2", "hand", "tool0"]
    assert sub.link_names == ("arm1", "hand") and sub.joint_names == ("swing", "roll")
    np.testing.assert_array_equal(sub.chain.q_default, np.zeros(4))
    np.testing.assert_allclose(sub.gravity, [0.0, 0.0, -9.81])
    rng = np.random.default_rng(3)
    for _ in range(3):
        q, v, a = rng.uniform(-1, 1, (3, 2))
        qf, vf, af = (np.array([0.0, x[0], 0.0, x[1]]) for x in (q, v, a))
        np.testing.assert_allclose(sub.mass_matrix(q), full.mass_matrix(qf)[np.ix_([1, 3],
                                                                                  [1, 3])],
                                   rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(sub.inverse_dynamics(q, v, a),
                                   full.inverse_dynamics(qf, vf, af)[[1, 3]], rtol=1e-10,
                                   atol=1e-12)


def test_a_joint_may_share_its_links_name(tmp_path):
    """URDF names links and joints apart: a joint 'a' moving link 'a' (1 kg, izz 0.1, COM on
    the axis) is an arm with M = 0.1 kg m^2."""
    path = _write(tmp_path, "same.urdf", _urdf({"base": "", "a": _INERTIAL},
                                               [("a", "revolute", "base", "a")]))
    arm = load_arm(path)
    assert arm.joint_names == ("a",) and arm.link_names == ("a",)
    np.testing.assert_allclose(arm.mass_matrix([0.3]), [[0.1]], rtol=1e-12)


def test_an_empty_sdf_effort_is_named_as_written(tmp_path):
    """<effort></effort> on the shoulder: no number, shown as the empty text it is."""
    two = (ROOT / "sdf" / "two_link.sdf").read_text()
    first = "<upper>3.14159</upper>"
    assert first in two
    path = _write(tmp_path, "empty.sdf", two.replace(first, first + "<effort></effort>", 1))
    _refused(path, "joint 'shoulder': effort limit '' is not a number")
