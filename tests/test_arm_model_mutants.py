"""Survivor tests for scara_drake/arm/model.py's mutation score (issue 26, docs/mutation.md).

Yardsticks independent of the code under test: the two-link arm's closed form (Spong et
al. 2006, sec. 7.4.2, as in tests/test_arm.py) with its parameters as arguments, Pinocchio's
CRBA and RNEA for the PUMA 560 (a test-only dependency), central differences of M(q) and
of the gravity torque, and files written to tmp_path whose numbers the loaded arm must give
back.
"""

from __future__ import annotations

import math
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from test_arm import PUMA, TWO_LINK

from scara_drake.arm import Arm, load_arm
from scara_drake.arm import model as model_module
from scara_drake.arm.base import random_states
from scara_drake.arm.inertial import PHYSICAL_FIELDS, STANDARD_FIELDS

G = 9.81
GEARED = Path(__file__).resolve().parent / "data" / "geared_arm.urdf"


def _closed_form(q, v, a, m1=2.0, m2=1.5, lc1=0.2, lc2=0.15, i1=0.05, i2=0.03, l1=0.5):
    """Spong et al. (2006) sec. 7.4.2: (M, tau) of the planar elbow arm."""
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    m11 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + i1 + i2
    m12 = m2 * (lc2**2 + l1 * lc2 * c2) + i2
    M = np.array([[m11, m12], [m12, m2 * lc2**2 + i2]])
    h = m2 * l1 * lc2 * s2
    cv = np.array([-h * (2 * v[0] * v[1] + v[1] ** 2), h * v[0] ** 2])
    g = np.array([(m1 * lc1 + m2 * l1) * G * math.cos(q[0])
                  + m2 * lc2 * G * math.cos(q[0] + q[1]), m2 * lc2 * G * math.cos(q[0] + q[1])])
    return M, M @ a + cv + g


def _payload_form(mp, d):
    """The forearm with a point mass mp at d along it: mass, COM, inertia about the COM."""
    m2 = 1.5 + mp
    lc2 = (1.5 * 0.15 + mp * d) / m2
    i2 = 0.03 + 1.5 * (0.15 - lc2) ** 2 + mp * (d - lc2) ** 2
    return {"m2": m2, "lc2": lc2, "i2": i2}


@pytest.fixture(scope="module")
def two_link() -> Arm:
    return load_arm(TWO_LINK)


def test_the_workspace_follows_the_arm_in_use(two_link):
    """Arms sharing one plant, used in turn (and a second load of the same file): each
    call gives its own arm's closed form, whatever was computed before it."""
    heavy = two_link.with_payload(0.8, 0.4)
    again = load_arm(TWO_LINK)
    q, v, a = random_states(two_link, 4, seed=11)
    ref = {id(two_link): {}, id(heavy): _payload_form(0.8, 0.4), id(again): {}}
    for k in range(4):
        for arm in (two_link, heavy, two_link, again, heavy):
            M, tau = _closed_form(q[k], v[k], a[k], **ref[id(arm)])
            np.testing.assert_allclose(arm.mass_matrix(q[k]), M, rtol=1e-10)
            np.testing.assert_allclose(arm.inverse_dynamics(q[k], v[k], a[k]), tau, rtol=1e-10)
            # the regressor empties the workspace's bodies; the next call refills them
            Y = heavy.standard_regressor(q[k], v[k], a[k])
            np.testing.assert_allclose(Y @ heavy.standard_parameters.ravel(),
                                       _closed_form(q[k], v[k], a[k],
                                                    **_payload_form(0.8, 0.4))[1], rtol=1e-10)


def test_a_payload_is_a_point_mass_on_the_last_link(two_link):
    q, v, a = random_states(two_link, 5, seed=12)
    for off in (0.4, [0.4, 0.0, 0.0], np.array([0.4, 0.3, 0.0])):   # y is the joint axis
        arm = two_link.with_payload(0.8, off)
        for k in range(5):
            M, tau = _closed_form(q[k], v[k], a[k], **_payload_form(0.8, 0.4))
            np.testing.assert_allclose(arm.inverse_dynamics(q[k], v[k], a[k]), tau, rtol=1e-10)
    np.testing.assert_array_equal(two_link.with_payload(0.0, 0.4).standard_parameters,
                                  two_link.standard_parameters)
    assert two_link.with_payload(1, 0).uncertain_parameters == two_link.uncertain_parameters
    # the first link is untouched, the last gains [m, m d, 0, 0, 0, m d^2, m d^2, 0, 0, 0]
    diff = two_link.with_payload(0.8, 0.4).standard_parameters - two_link.standard_parameters
    np.testing.assert_allclose(diff, [[0] * 10, [0.8, 0.32, 0, 0, 0, 0.128, 0.128, 0, 0, 0]],
                               atol=1e-15)


@pytest.mark.parametrize("mass, offset, match", [
    ("heavy", 0.1, r"payload mass must be a number \[kg\], got 'heavy'"),
    (None, 0.1, r"payload mass must be a number \[kg\], got None"),
    (-0.1, 0.1, "payload mass must be finite and non-negative, got -0.1"),
    (math.inf, 0.1, "payload mass must be finite and non-negative, got inf"),
    (math.nan, 0.1, "payload mass must be finite and non-negative, got nan"),
    (1.0, [0.1, 0.2],
     r"payload offset must be a number or 3 finite numbers \[m\], got \[0.1, 0.2\]"),
    (1.0, [0.1, math.nan, 0.0], "payload offset must be a number or 3 finite numbers"),
    (1.0, math.inf, "payload offset must be a number or 3 finite numbers"),
])
def test_payload_refusals_are_named(two_link, mass, offset, match):
    with pytest.raises(ValueError, match=match):
        two_link.with_payload(mass, offset)


def _fd(f, q, h=1e-6):
    return np.stack([(f(q + h * e) - f(q - h * e)) / (2 * h) for e in np.eye(q.size)], axis=-1)


@pytest.mark.parametrize("which", ["puma_wrist_locked", "geared"])
def test_rest_terms_are_m_g_and_their_derivatives(which):
    """M = pi @ mass + diag(reflected), -tau_g = pi @ gravity at q, and their q-derivatives
    against central differences of mass_matrix / inverse_dynamics, per link (each link's
    ten columns, the others' parameters zero)."""
    if which == "geared":
        arm = load_arm(GEARED)
        q = np.array([0.3, -0.8, 0.5])
    else:
        full = load_arm(PUMA)
        arm = load_arm(PUMA, joints=list(full.joint_names[:3]))
        q = np.array([0.3, -0.8, 0.5])
    n, zero = arm.num_joints, np.zeros(arm.num_joints)
    rest = arm.rest_terms(q)
    pi = arm.standard_parameters.ravel()
    np.testing.assert_array_equal(rest["reflected"], arm.reflected_inertia)
    M = arm.mass_matrix(q)
    np.testing.assert_allclose(np.einsum("p,pij->ij", pi, rest["mass"])
                               + np.diag(arm.reflected_inertia), M, rtol=1e-10, atol=1e-12)
    g = arm.inverse_dynamics(q, zero, zero)
    np.testing.assert_allclose(pi @ rest["gravity"], g, rtol=1e-10, atol=1e-10)
    dM = _fd(arm.mass_matrix, q)
    np.testing.assert_allclose(np.einsum("p,pijk->ijk", pi, rest["dmass"]), dM, atol=1e-7)
    dg = _fd(lambda x: arm.inverse_dynamics(x, zero, zero), q)
    np.testing.assert_allclose(np.einsum("p,pij->ij", pi, rest["dgravity"]), dg, atol=1e-6)
    assert np.abs(dg).max() > 1.0 and np.abs(dM).max() > 1e-3       # both have teeth
    # per link: only that link's rows move its torque (a heavier last link)
    last = arm.with_payload(2.0, [0.05, 0.02, 0.01])
    d_pi = (last.standard_parameters - arm.standard_parameters).ravel()
    assert np.all(d_pi[:-10] == 0.0)
    np.testing.assert_allclose(d_pi @ rest["gravity"], last.inverse_dynamics(q, zero, zero) - g,
                               rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(np.einsum("p,pij->ij", d_pi, rest["mass"]),
                               last.mass_matrix(q) - M, rtol=1e-9, atol=1e-12)
    with pytest.raises(ValueError, match=rf"^q must have shape \({n},\), got \(2, {n}\)$"):
        arm.rest_terms(np.zeros((2, n)))


def test_a_locked_wrist_is_pinocchios_arm_with_the_wrist_at_zero():
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromUrdf(str(PUMA))
    data = model.createData()
    full = load_arm(PUMA)
    arm = load_arm(PUMA, joints=list(full.joint_names[:3]))
    assert arm.num_joints == 3 and len(arm.link_names) == 3
    q, v, a = random_states(arm, 6, seed=13)
    M = arm.mass_matrix(q)
    tau = arm.inverse_dynamics(q, v, a)
    assert M.shape == (6, 3, 3) and tau.shape == (6, 3)
    for k in range(6):
        qf, vf, af = (np.r_[x[k], np.zeros(3)] for x in (q, v, a))
        ref = np.triu(pin.crba(model, data, qf))
        ref = ref + np.triu(ref, 1).T
        np.testing.assert_allclose(M[k], ref[:3, :3], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(tau[k], pin.rnea(model, data, qf, vf, af)[:3],
                                   rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(arm.standard_regressor(q[k], v[k], a[k])
                                   @ arm.standard_parameters.ravel(), tau[k],
                                   rtol=1e-9, atol=1e-9)


def test_the_geared_arms_regressor_reproduces_its_torques_in_a_batch():
    arm = load_arm(GEARED)
    q, v, a = random_states(arm, 7, seed=14)
    Y = arm.standard_regressor(q, v, a)
    tau = arm.inverse_dynamics(q, v, a)
    assert Y.shape == (7, 3, 30)
    np.testing.assert_allclose(Y @ arm.standard_parameters.ravel() + arm.reflected_inertia * a,
                               tau, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(arm.reflected_inertia, [2.0, 0.25, 0.0])
    # M's diagonal carries the reflected inertia (Drake's plant adds it)
    M = arm.mass_matrix(q[0])
    np.testing.assert_allclose(M @ a[0], arm.inverse_dynamics(q[0], np.zeros(3), a[0])
                               - arm.inverse_dynamics(q[0], np.zeros(3), np.zeros(3)),
                               rtol=1e-9, atol=1e-9)


def test_names_and_choices_are_in_the_documented_order(two_link):
    links = ("upper_arm", "forearm")
    assert two_link.link_names == links
    assert two_link.standard_names() == tuple(f"{b}.{f}" for b in links
                                              for f in STANDARD_FIELDS)
    assert two_link.parameter_choices() == (
        tuple(f"{b}.{f}" for b in links for f in PHYSICAL_FIELDS)
        + tuple(f"{b}.{f}" for b in links for f in STANDARD_FIELDS[1:]))
    assert len(two_link.parameter_choices()) == 24
    np.testing.assert_array_equal(two_link.gravity, [0.0, 0.0, -9.81])
    np.testing.assert_array_equal(two_link.reflected_inertia, [0.0, 0.0])
    np.testing.assert_array_equal(two_link.joint_damping, [0.0, 0.0])
    g = two_link.gravity
    g[2] = 0.0                                        # a copy
    assert two_link.gravity[2] == -9.81


def test_the_files_damping_is_read(tmp_path):
    text = TWO_LINK.read_text()
    text = text.replace("<axis><xyz>0 -1 0</xyz><limit>",
                        "<axis><xyz>0 -1 0</xyz><dynamics><damping>0.7</damping></dynamics>"
                        "<limit>", 1)
    assert "<damping>0.7" in text
    path = tmp_path / "damped.sdf"
    path.write_text(text)
    arm = load_arm(path)
    np.testing.assert_allclose(arm.joint_damping, [0.7, 0.0])
    # the rigid-body torque leaves it out
    np.testing.assert_allclose(arm.inverse_dynamics([0.1, 0.2], [1.0, 1.0], [0.0, 0.0]),
                               _closed_form([0.1, 0.2], [1.0, 1.0], [0.0, 0.0])[1], rtol=1e-10)


def test_arm_construction_refusals_are_named(two_link):
    chain, pi, geo = two_link.chain, two_link.standard_parameters, two_link.geometry
    with pytest.raises(ValueError, match=r"^standard_parameters must be a finite \(2, 10\) "
                                         r"array, got shape \(3, 10\)$"):
        Arm(chain, np.zeros((3, 10)), (), geo)
    bad = pi.copy()
    bad[1, 4] = np.nan
    with pytest.raises(ValueError, match=r"finite \(2, 10\) array, got shape \(2, 10\)"):
        Arm(chain, bad, (), geo)
    with pytest.raises(ValueError, match=r"^unknown uncertain parameter 'forearm.weight' \(use "
                                         r"'<link>.<field>', field one of \('mass', "):
        two_link.with_uncertain_parameters(["forearm.weight"])
    with pytest.raises(ValueError, match=r"^uncertain_parameters repeats a name: "
                                         r"\['forearm.mass', 'forearm.mass'\]$"):
        two_link.with_uncertain_parameters(["forearm.mass", "forearm.mass"])
    arm = two_link.with_uncertain_parameters(["forearm.mx", "upper_arm.com"])
    assert arm.uncertain_parameters == ("forearm.mx", "upper_arm.com")
    with pytest.raises(ValueError, match="^joints must name at least one joint, got \\[\\]$"):
        load_arm(TWO_LINK, joints=[])


def test_corner_parameters_and_their_refusals(two_link):
    s = np.array([[1.0, -1.0, 0.5, 0.0, 1.0, -1.0], [0.0] * 6])
    pi = two_link.corner_parameters(0.1, s)
    assert pi.shape == (2, 2, 10)
    np.testing.assert_array_equal(pi[1], two_link.standard_parameters)
    np.testing.assert_allclose(pi[0], two_link.perturbed(0.1, s[0]).standard_parameters)
    assert pi[0, 0, 0] == pytest.approx(2.0 * 1.1) and pi[0, 1, 0] == pytest.approx(1.5)
    names = ", ".join(two_link.uncertain_parameters)
    for bad in (np.ones(5), np.ones((2, 7)), [1.0, 1.0, np.nan, 1.0, 1.0, 1.0],
                np.ones((1, 1, 6))):
        with pytest.raises(ValueError, match=rf"^signs must have 6 finite entries \({names}\)"):
            two_link.corner_parameters(0.1, bad)
    for bad, text in (("x", "error must be a real number, got 'x'"),
                      (1.0, r"error must be in \[0, 1\), got 1.0"),
                      (math.nan, r"error must be in \[0, 1\), got nan")):
        with pytest.raises(ValueError, match=f"^{text}$"):
            two_link.perturbed(bad, np.ones(6))
    assert two_link.perturbed(0.0, np.ones(6)).standard_parameters.tolist() == \
        two_link.standard_parameters.tolist()


def test_a_perturbation_that_breaks_the_central_inertia_is_named(two_link):
    """forearm.mx scaled by 1.9: its COM at 0.285 m, central Iyy = 0.06375 - 1.5 0.285^2 < 0."""
    arm = two_link.with_uncertain_parameters(["forearm.mx"])
    with pytest.raises(ValueError, match=r"^perturbed\(0.9, ...\) makes link 'forearm''s "
                                         r"central inertia not positive definite \(principal "
                                         r"moments \["):
        arm.perturbed(0.9, [1.0])
    ok = arm.perturbed(0.9, [-1.0])                     # COM at 0.015 m: still a body
    assert ok.standard_parameters[1, 1] == pytest.approx(0.1 * 1.5 * 0.15)


@pytest.mark.parametrize("bad, match", [
    ("abc", r"^q must be an array of 2 numbers, got 'abc'$"),
    (np.zeros((2, 2, 2)), r"^q must have shape \(2,\) or \(N, 2\), got \(2, 2, 2\)$"),
    ([0.0, np.inf], r"^q must be finite, got \[0.0, inf\]$"),
])
def test_state_refusals_are_named(two_link, bad, match):
    with pytest.raises(ValueError, match=match):
        two_link.mass_matrix(bad)
    with pytest.raises(ValueError, match=r"^q, v and vdot must have the same shape, got "
                                         r"\[\(2,\), \(1, 2\), \(2,\)\]$"):
        two_link.standard_regressor([0.0, 0.0], [[0.0, 0.0]], [0.0, 0.0])


# --------------------------------------------------------------------------------------
# tests written for the survivors of the first run (files written to tmp_path, numbers by hand)
# --------------------------------------------------------------------------------------
_BOX = ("<inertial><pose>{c}</pose><mass>1.0</mass><inertia><ixx>0.01</ixx><iyy>0.01</iyy>"
        "<izz>0.01</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>")
_LIMIT = "<limit><lower>-3</lower><upper>3</upper></limit>"


def _bent_sdf() -> str:
    """Three links whose directions are not their frames' x: joint jb sits 0.05 m along x of
    its child's frame (an SDF joint pose), the next joint is off the axis plane."""
    return f"""<?xml version="1.0"?>
<sdf version="1.9"><model name="bent">
  <link name="base">{_BOX.format(c="0 0 0 0 0 0")}</link>
  <joint name="weld" type="fixed"><parent>world</parent><child>base</child></joint>
  <link name="a">{_BOX.format(c="0.02 0.1 0.03 0 0 0")}</link>
  <joint name="ja" type="revolute"><parent>base</parent><child>a</child>
    <axis><xyz>0 0 1</xyz>{_LIMIT}</axis></joint>
  <link name="b"><pose>0 0.3 0.1 0 0 0</pose>{_BOX.format(c="0.05 -0.1 0 0 0 0")}</link>
  <joint name="jb" type="revolute"><pose>0.05 0 0 0 0 0</pose><parent>a</parent>
    <child>b</child><axis><xyz>0 0 1</xyz>{_LIMIT}</axis></joint>
  <link name="c"><pose>0.1 0.05 0.1 0 0 0</pose>{_BOX.format(c="0.1 0 0 0 0 0")}</link>
  <joint name="jc" type="revolute"><parent>b</parent><child>c</child>
    <axis><xyz>1 0 0</xyz>{_LIMIT}</axis></joint>
</model></sdf>
"""


def test_link_directions_point_to_the_next_joint_across_the_axis(tmp_path):
    """App. G's L_i direction: from the joint to the next joint, less its part along a
    revolute axis; the last link's is its frame's x. By hand from the file: jb is at
    (0.05, 0.3, 0.1) in a's frame (0.1 along the axis z), jc at (0.1, -0.25, 0) in b's frame
    and jb at (0.05, 0, 0) there."""
    path = tmp_path / "bent.sdf"
    path.write_text(_bent_sdf())
    arm = load_arm(path)
    assert [g.name for g in arm.geometry] == ["a", "b", "c"]
    d_a, d_b = np.array([0.05, 0.3, 0.0]), np.array([0.05, -0.25, 0.0])
    expect = [((0, 0, 1), d_a / np.linalg.norm(d_a)), ((0, 0, 1), d_b / np.linalg.norm(d_b)),
              ((1, 0, 0), (1, 0, 0))]
    for geo, (axis, along) in zip(arm.geometry, expect, strict=True):
        np.testing.assert_allclose(geo.axis, axis, atol=1e-12)
        np.testing.assert_allclose(geo.along, along, atol=1e-12)
    # a's COM offset along its direction scaled by 1.2, nothing else (eq. of .inertial)
    e = 0.2
    arm_c = arm.with_uncertain_parameters(["a.com", "c.com"])
    pi = arm_c.perturbed(e, [1.0, -1.0]).standard_parameters
    for k, (c, u) in enumerate(((np.array([0.02, 0.1, 0.03]), expect[0][1]),
                                (np.array([0.1, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])))):
        moved = c + (1.0 + (e if k == 0 else -e) - 1.0) * (c @ u) * u
        row = pi[0 if k == 0 else 2]
        np.testing.assert_allclose(row[1:4] / row[0], moved, atol=1e-12)
        assert row[0] == pytest.approx(1.0)


def _welded_urdf(flange_first: bool) -> str:
    """Link l1 carries a massless flange and, welded to it (turned 90 deg about z), a tool."""
    inertial = ('<inertial><origin xyz="{o}"/><mass value="{m}"/><inertia ixx="{i[0]}" '
                'iyy="{i[1]}" izz="{i[2]}" ixy="0" ixz="0" iyz="0"/></inertial>')
    links = {
        "base": "",
        "l1": inertial.format(o="0.1 0 0", m=1.0, i=(0.01, 0.02, 0.02)),
        "flange": "",
        "tool": inertial.format(o="0.02 0 0", m=0.5, i=(0.001, 0.002, 0.003)),
        "l2": inertial.format(o="0.2 0 0", m=0.8, i=(0.004, 0.03, 0.03)),
    }
    order = ["base", "l1", "flange", "tool", "l2"] if flange_first else \
        ["base", "l1", "tool", "flange", "l2"]
    body = "".join(f'<link name="{n}">{links[n]}</link>' for n in order)
    lim = '<limit lower="-3" upper="3" effort="1" velocity="1"/>'
    body += (f'<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>'
             f'<axis xyz="0 0 1"/>{lim}</joint>'
             '<joint name="f" type="fixed"><parent link="l1"/><child link="flange"/>'
             '<origin xyz="0.3 0 0"/></joint>'
             '<joint name="t" type="fixed"><parent link="flange"/><child link="tool"/>'
             '<origin xyz="0 0.1 0" rpy="0 0 1.5707963267948966"/></joint>'
             f'<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>'
             f'<origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>{lim}</joint>')
    return f'<robot name="welded">{body}</robot>'


def _standard(m: float, c, i_com) -> np.ndarray:
    """[m, m c, J about the origin (xx, yy, zz, xy, xz, yz)] by the parallel-axis theorem."""
    c = np.asarray(c, dtype=float)
    J = np.asarray(i_com, dtype=float) + m * (c @ c * np.eye(3) - np.outer(c, c))
    return np.r_[m, m * c, J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2]]


@pytest.mark.parametrize("flange_first", [True, False])
def test_welded_bodies_are_merged_into_their_link(tmp_path, flange_first):
    """The tool's COM is at (0.3, 0.1, 0) + Rz(90 deg) (0.02, 0, 0) = (0.3, 0.12, 0) in l1's
    frame and its central inertia diag(0.001, 0.002, 0.003) turned is diag(0.002, 0.001,
    0.003); the massless flange adds nothing, in either order."""
    path = tmp_path / "welded.urdf"
    path.write_text(_welded_urdf(flange_first))
    arm = load_arm(path)
    assert arm.link_names == ("l1", "l2")
    l1 = (_standard(1.0, [0.1, 0, 0], np.diag([0.01, 0.02, 0.02]))
          + _standard(0.5, [0.3, 0.12, 0.0], np.diag([0.002, 0.001, 0.003])))
    l2 = _standard(0.8, [0.2, 0, 0], np.diag([0.004, 0.03, 0.03]))
    np.testing.assert_allclose(arm.standard_parameters, [l1, l2], atol=1e-12)
    # and the dynamics are the merged body's: M11 at q2 = 0 about the base axis
    c2 = np.array([0.7, 0.0, 0.0])
    m11 = l1[6] + 0.03 + 0.8 * (c2 @ c2)
    assert arm.mass_matrix([0.3, 0.0])[0, 0] == pytest.approx(m11, rel=1e-12)


def test_integer_parameters_are_numbers_like_any_other(two_link):
    """An arm built from integer standard parameters computes in floats: a 0.5 kg payload at
    0.1 m adds 0.5 kg and 0.05 kg m, not their integer parts."""
    pi = np.ones((2, 10), dtype=int)
    pi[:, 4:7] = 3                       # Ixx = Iyy = Izz = 3 about the origin
    pi[:, 7:] = 0
    arm = Arm(two_link.chain, pi, two_link.uncertain_parameters, two_link.geometry)
    heavy = arm.with_payload(0.5, 0.1)
    np.testing.assert_allclose(heavy.standard_parameters[1, :3], [1.5, 1.05, 1.0])
    np.testing.assert_allclose(heavy.standard_parameters[1, 5:7], [3.005, 3.005])


def test_a_mass_scaled_to_zero_or_below_is_named(two_link):
    """Signs beyond [-1, 1] are allowed (interior and exterior points): 1 + 0.5 (-2) = 0
    makes the forearm massless, 1 + 0.5 (-3) = -0.5 gives it -0.75 kg; both refused."""
    arm = two_link.with_uncertain_parameters(["forearm.mass"])
    with pytest.raises(ValueError, match=r"^perturbed\(0.5, ...\) makes link 'forearm''s mass "
                                         r"0, which must be positive$"):
        arm.perturbed(0.5, [-2.0])
    with pytest.raises(ValueError, match=r"^perturbed\(0.5, ...\) makes link 'forearm''s mass "
                                         r"-0.75, which must be positive$"):
        arm.perturbed(0.5, [-3.0])
    assert arm.perturbed(0.5, [-1.0]).standard_parameters[1, 0] == pytest.approx(0.75)


def test_rest_terms_name_their_q():
    arm = load_arm(TWO_LINK)
    for bad, match in (("abc", r"^q must be an array of 2 numbers, got 'abc'$"),
                       ([0.0, np.nan], r"^q must be finite, got \[0.0, nan\]$")):
        with pytest.raises(ValueError, match=match):
            arm.rest_terms(bad)


def test_an_axis_inertia_scaled_to_zero_is_named(two_link):
    """forearm.inertia scaled by 1 + 0.5 (-2) = 0: its central moment about the joint axis
    (0.03 kg m^2) becomes exactly 0, a body no more."""
    arm = two_link.with_uncertain_parameters(["forearm.inertia"])
    with pytest.raises(ValueError, match=r"^perturbed\(0.5, ...\) makes link 'forearm''s "
                                         r"central inertia not positive definite \(principal "
                                         r"moments \[0.0, 0.003"):
        arm.perturbed(0.5, [-2.0])
    ok = arm.perturbed(0.5, [-1.0])                    # 0.015 kg m^2 about the axis
    assert ok.standard_parameters[1, 5] == pytest.approx(0.015 + 1.5 * 0.15**2)


def test_threads_compute_in_workspaces_of_their_own(two_link):
    """The module docstring: the Drake contexts are made per thread. Four threads, two arms
    sharing one plant, switching as often as Python allows, each get their own closed form."""
    heavy = two_link.with_payload(0.8, 0.4)
    q, v, a = random_states(two_link, 4, seed=15)

    def work(k: int) -> float:
        arm, extra = (two_link, {}) if k % 2 else (heavy, _payload_form(0.8, 0.4))
        M, tau = _closed_form(q[k], v[k], a[k], **extra)
        err = 0.0
        for _ in range(150):
            err = max(err, np.abs(arm.mass_matrix(q[k]) - M).max(),
                      np.abs(arm.inverse_dynamics(q[k], v[k], a[k]) - tau).max())
        return err

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        with ThreadPoolExecutor(max_workers=4) as pool:
            errors = list(pool.map(work, range(4)))
    finally:
        sys.setswitchinterval(old)
    assert max(errors) < 1e-10


def test_the_regressors_unit_sets_are_a_unit_mass_then_one_more_entry_each():
    """Column f of Y is the torque of the unit mass at the origin plus a unit of standard
    entry f, less the unit mass's (module docstring): the sets are that, row f."""
    expect = np.eye(10)
    expect[:, 0] = 1.0
    np.testing.assert_array_equal(model_module._unit_sets(), expect)


def test_an_arm_keeps_its_own_copy_of_the_names(two_link):
    """Immutable: the list a caller built the arm from may change afterwards."""
    names = ["forearm.mass", "upper_arm.mx"]
    arm = Arm(two_link.chain, two_link.standard_parameters, names, two_link.geometry)
    names.append("forearm.com")
    assert arm.uncertain_parameters == ("forearm.mass", "upper_arm.mx")
    assert arm.corner_parameters(0.1, [1.0, 1.0]).shape == (1, 2, 10)


def test_an_unknown_name_lists_every_field(two_link):
    with pytest.raises(ValueError) as info:
        two_link.with_uncertain_parameters(["forearm.weight"])
    for f in PHYSICAL_FIELDS + STANDARD_FIELDS[1:]:
        assert repr(f) in str(info.value)


def test_vdot_is_named_when_it_is_bad(two_link):
    with pytest.raises(ValueError, match=r"^vdot must be finite, got \[0.0, nan\]$"):
        two_link.inverse_dynamics([0.0, 0.0], [0.0, 0.0], [0.0, np.nan])
    with pytest.raises(ValueError, match=r"^vdot must be an array of 2 numbers, got 'x'$"):
        two_link.standard_regressor([0.0, 0.0], [0.0, 0.0], "x")
