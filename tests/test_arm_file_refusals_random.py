"""Arm files load_arm must refuse (naming the element) or handle as Pinocchio does.

Built on the random arms of tests/random_arms.py and small hand-written URDFs: a branch,
a mimic joint, planar and floating joints, a zero-mass moving link at the tip or in the
middle, a link with only a visual, a non-positive or triangle-breaking inertia on a moving
link and on a plate welded to one (Drake replaces such an inertia by one of its own with a
warning, so the merged link would silently differ from the file and from Pinocchio), and
an SDF plate without ``<inertial>`` welded to a moving link (SDFormat takes 1 kg and
1 kg m^2 for it, URDF and Pinocchio 0).
"""

from __future__ import annotations

import numpy as np
import pytest
from random_arms import Joint, Link, PinArm, random_arm, to_sdf, write

from scara_drake.arm import load_arm


def _link(name: str, mass: float = 1.0, moments: str = 'ixx="0.01" iyy="0.01" izz="0.01"'):
    return (f'<link name="{name}"><inertial><origin xyz="0.1 0 0" rpy="0.2 0.1 0"/>'
            f'<mass value="{mass}"/><inertia {moments} ixy="0" ixz="0" iyz="0"/></inertial>'
            f"</link>")


def _joint(name: str, parent: str, child: str, kind: str = "revolute", extra: str = ""):
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="0.2 0 0" rpy="0.3 0 0"/>'
            f'<axis xyz="0 1 1"/><limit lower="-1" upper="1" effort="5" velocity="2"/>'
            f"{extra}</joint>")


def _urdf(tmp_path, body: str, name: str = "arm"):
    path = tmp_path / f"{name}.urdf"
    path.write_text(f'<robot name="{name}">{body}</robot>')
    return path


def _two_link(b: str | None = None, a: str | None = None, extra_b: str = "") -> str:
    return (_link("base") + (a or _link("a")) + (b or _link("b"))
            + _joint("j1", "base", "a") + _joint("j2", "a", "b", extra=extra_b))


def test_a_branch_is_refused_naming_the_joints(tmp_path):
    path = _urdf(tmp_path, _link("base") + _link("a") + _link("b") + _link("c")
                 + _joint("j1", "base", "a") + _joint("j2", "a", "b") + _joint("j3", "a", "c"))
    with pytest.raises(ValueError, match=r"not a serial chain: joints 'j2' and 'j3' both "
                                         r"follow joint 'j1' \(a branch at link 'a'\)"):
        load_arm(path)
    assert load_arm(path, joints=["j1", "j3"]).joint_names == ("j1", "j3")


@pytest.mark.parametrize("kind", ["planar", "floating"])
def test_planar_and_floating_joints_are_refused(tmp_path, kind):
    body = _link("base") + _link("a") + _link("b") + _joint("j1", "base", "a") \
        + _joint("j2", "a", "b", kind)
    with pytest.raises(ValueError, match=f"joint 'j2' of type '{kind}'"):
        load_arm(_urdf(tmp_path, body))


def test_a_mimic_joint_is_refused(tmp_path):
    """Before: accepted as two free joints (Drake adds a coupler constraint that its
    continuous plant's M and inverse dynamics ignore; Pinocchio's default model, too, has
    j2 free), so the arm's M was 2 x 2 where the file's arm has one degree of freedom."""
    path = _urdf(tmp_path, _two_link(extra_b='<mimic joint="j1" multiplier="2" offset="0.1"/>'))
    with pytest.raises(ValueError, match=r"arm.urdf: joint 'j2' mimics joint 'j1'"):
        load_arm(path)
    with pytest.raises(ValueError, match="joint 'j2' mimics joint 'j1'"):
        load_arm(path, joints=["j1"])          # j2 locked would not follow j1 either


def test_a_mimic_joint_outside_the_used_chain_is_allowed(tmp_path):
    body = (_link("base") + _link("a") + _link("b") + _link("f1") + _link("f2")
            + _joint("j1", "base", "a") + _joint("j2", "a", "b")
            + _joint("f1", "b", "f1") + _joint("f2", "b", "f2", extra='<mimic joint="f1"/>'))
    assert load_arm(_urdf(tmp_path, body), joints=["j1", "j2"]).num_joints == 2


@pytest.mark.parametrize("which", ["a", "b"])
def test_a_zero_mass_moving_link_is_refused_naming_it(tmp_path, which):
    """In the middle (a) or at the tip (b): refused (M would be singular at the tip; a
    massless middle link needs its mass on a welded part, which is not merged first)."""
    links = {which: _link(which, 0.0)}
    with pytest.raises(ValueError, match=f"link '{which}': mass must be positive, got 0.0"):
        load_arm(_urdf(tmp_path, _two_link(**links)))


def test_a_moving_link_with_only_a_visual_is_refused(tmp_path):
    b = '<link name="b"><visual><geometry><box size="0.1 0.1 0.1"/></geometry></visual></link>'
    with pytest.raises(ValueError, match="link 'b' moves but has no <inertial> mass"):
        load_arm(_urdf(tmp_path, _two_link(b=b)))


@pytest.mark.parametrize("moments, what", [
    ('ixx="0" iyy="0.01" izz="0.01"', "positive definite"),
    ('ixx="-0.01" iyy="0.01" izz="0.01"', "positive definite"),
    ('ixx="0.01" iyy="0.01" izz="0.05"', "triangle inequality"),
])
def test_a_moving_link_with_a_bad_inertia_is_refused_naming_it(tmp_path, moments, what):
    with pytest.raises(ValueError, match=f"link 'b': inertia .*{what}"):
        load_arm(_urdf(tmp_path, _two_link(b=_link("b", 1.0, moments))))


# --------------------------------------------------------------------------------------
# a plate welded to a moving link (merged into it)
# --------------------------------------------------------------------------------------
def _with_plate(plate: Link):
    spec = random_arm(3, n=3)
    spec.links.append(plate)
    spec.joints.append(Joint("plate_weld", "fixed", "link2", plate.name,
                             np.array([0.1, 0.05, 0.0]), np.array([0.2, 0.0, 0.3]),
                             np.array([0.0, 0.0, 1.0])))
    return spec


@pytest.mark.parametrize("inertia, mass, what", [
    (np.diag([0.01, 0.01, 0.5]), 1.0, "triangle inequality"),
    (np.diag([0.01, 0.01, -0.5]), 1.0, "positive semi-definite"),
    (np.diag([0.1, 0.1, 0.1]), 0.0, "mass 0 with a non-zero inertia"),
])
def test_a_welded_plate_with_an_invalid_inertia_is_refused(tmp_path, inertia, mass, what):
    """Before: accepted with Drake's made-up inertia in the merged link (a warning only):
    M(q)[0, 0] at q = (0.3, 0.5, 0.7) 1.5988 for all three, Pinocchio 1.6761 / 1.5357 /
    1.5448 (the numbers as written), 1.4448 without the plate."""
    spec = _with_plate(Link("sensor", mass, np.array([0.05, 0.0, 0.0]),
                            np.array([0.1, 0.2, 0.3]), inertia))
    with pytest.raises(ValueError, match=f"link 'sensor' .*welded to.*'link2'.*{what}"):
        load_arm(write(spec, tmp_path, "urdf"))


def test_a_welded_point_mass_is_merged_as_pinocchio_does(tmp_path):
    spec = _with_plate(Link("sensor", 0.4, np.array([0.05, 0.0, 0.0]), np.zeros(3),
                            np.zeros((3, 3))))
    path = write(spec, tmp_path, "urdf")
    arm, ref = load_arm(path), PinArm(path)
    q = np.array([0.3, 0.5, 0.7])
    np.testing.assert_allclose(arm.mass_matrix(q), ref.mass_matrix(q), rtol=1e-12,
                               atol=1e-12)


def test_an_sdf_plate_without_inertial_welded_to_a_moving_link_is_refused(tmp_path):
    """SDFormat's default inertial is 1 kg and 1 kg m^2; the URDF (and Pinocchio) take the
    same plate massless. Before: accepted, the plate merged with 1 kg and unit inertia:
    random arm 9's M 0.21 and inverse dynamics 0.27 (relative, worst of 20 random states)
    from Pinocchio."""
    spec = random_arm(9)
    assert spec.link("plate1").mass is None
    text = to_sdf(spec, 9)
    empty = ("<inertial><mass>0</mass><inertia><ixx>0</ixx><iyy>0</iyy><izz>0</izz>"
             "<ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>")
    assert text.count(empty) == 2              # plate0 (on the base) and plate1 (moving)
    path = tmp_path / "plate.sdf"
    path.write_text(text.replace(empty, ""))
    with pytest.raises(ValueError, match=r"link 'plate1' \(welded to the moving link "
                                         r"'link1'\) has no <inertial>.*SDFormat.*1 kg"):
        load_arm(path)


def test_an_sdf_welded_plate_without_mass_or_moments_is_refused(tmp_path):
    spec = random_arm(9)
    text = to_sdf(spec, 9)
    empty = ("<inertial><mass>0</mass><inertia><ixx>0</ixx><iyy>0</iyy><izz>0</izz>"
             "<ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>")
    no_mass = tmp_path / "no_mass.sdf"
    no_mass.write_text(text.replace(empty, "<inertial><inertia><ixx>0</ixx><iyy>0</iyy>"
                                           "<izz>0</izz></inertia></inertial>"))
    with pytest.raises(ValueError, match="link 'plate1' .*no <mass>"):
        load_arm(no_mass)
    no_moments = tmp_path / "no_moments.sdf"
    no_moments.write_text(text.replace(empty, "<inertial><mass>0.2</mass></inertial>"))
    with pytest.raises(ValueError, match="link 'plate1' .*ixx, iyy, izz"):
        load_arm(no_moments)


@pytest.mark.parametrize("value", ["false", "0", " False "])
def test_an_sdf_moving_link_without_gravity_is_refused(tmp_path, value):
    """SDFormat's ``<link><gravity>false</gravity>``: the link feels no gravity. Drake
    applies gravity to every body (a warning only), so it was accepted with the gravity
    torques of a link that has none: random arm 5 at q = linspace(0.2, 1, 5) gave the same
    tau_g with and without the element (29.163, -13.261, 9.881, -1.973, -0.591 N m)."""
    spec = random_arm(5)
    text = to_sdf(spec, 5).replace('<link name="link2">',
                                   f'<link name="link2"><gravity>{value}</gravity>')
    path = tmp_path / "no_gravity.sdf"
    path.write_text(text)
    with pytest.raises(ValueError, match=r"link 'link2': <gravity>false</gravity> "
                                         r"\(no gravity on this link\) is not supported"):
        load_arm(path)


def test_an_sdf_link_with_gravity_true_or_a_fixed_one_without_loads(tmp_path):
    spec = random_arm(5)
    text = to_sdf(spec, 5).replace('<link name="link2">',
                                   '<link name="link2"><gravity>true</gravity>')
    text = text.replace('<link name="base">', '<link name="base"><gravity>false</gravity>')
    path = tmp_path / "gravity_true.sdf"
    path.write_text(text)
    plain = load_arm(write(spec, tmp_path, "sdf", sdf_seed=5))
    q = np.linspace(0.2, 1.0, 5)
    zero = np.zeros(5)
    np.testing.assert_allclose(load_arm(path).inverse_dynamics(q, zero, zero),
                               plain.inverse_dynamics(q, zero, zero), rtol=1e-14)
