"""scara_drake.arm: any serial arm from a URDF/SDF file (issue 23).

Yardsticks independent of the code under test: the closed form of the planar two-link arm
(Spong, Hutchinson and Vidyasagar 2006, sec. 7.4.2, written out below), Pinocchio's RNEA and
CRBA for the PUMA 560 (a test-only dependency), the SCARA's App. C model
(``scara_drake.dynamics``, ``ScaraParameters``) and its App. G worst case
(``scara_drake.analysis.decoupling``), and a brute-force enumeration of corners.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from scara_drake import dynamics
from scara_drake.analysis import decoupling as scara_decoupling
from scara_drake.arm import Arm, load_arm
from scara_drake.arm.base import random_states
from scara_drake.arm.decoupling import (
    MAX_EXACT_PARAMETERS,
    arm_worst_case_decoupling,
    corner_signs,
)
from scara_drake.parameters import REVOLUTE_JOINTS, ScaraParameters, default_sdf_path

ROOT = Path(__file__).resolve().parent.parent
SDF = ROOT / "sdf"
TWO_LINK = SDF / "two_link.sdf"
PUMA = SDF / "puma560.urdf"
FOUR_LINK = Path(__file__).resolve().parent / "data" / "four_link.urdf"
G = 9.81

# the two-link arm's numbers, as stated in sdf/two_link.sdf's comment
L1, M1, M2, LC1, LC2, I1, I2 = 0.5, 2.0, 1.5, 0.2, 0.15, 0.05, 0.03


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


@pytest.fixture(scope="module")
def two_link() -> Arm:
    return load_arm(TWO_LINK)


@pytest.fixture(scope="module")
def puma() -> Arm:
    return load_arm(PUMA)


@pytest.fixture(scope="module")
def scara() -> Arm:
    return load_arm(default_sdf_path(), joints=REVOLUTE_JOINTS)


# --------------------------------------------------------------------------------------
# dynamics against independent implementations
# --------------------------------------------------------------------------------------
def _two_link_closed_form(q, v, a):
    """Spong et al. (2006) sec. 7.4.2: tau = M(q) a + C(q, v) v + g(q)."""
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    m11 = M1 * LC1**2 + M2 * (L1**2 + LC2**2 + 2 * L1 * LC2 * c2) + I1 + I2
    m12 = M2 * (LC2**2 + L1 * LC2 * c2) + I2
    m22 = M2 * LC2**2 + I2
    M = np.array([[m11, m12], [m12, m22]])
    h = M2 * L1 * LC2 * s2
    cv = np.array([-h * (2 * v[0] * v[1] + v[1] ** 2), h * v[0] ** 2])
    g = np.array([(M1 * LC1 + M2 * L1) * G * math.cos(q[0]) + M2 * LC2 * G * math.cos(q[0] + q[1]),
                  M2 * LC2 * G * math.cos(q[0] + q[1])])
    return M, M @ a + cv + g


def test_two_link_matches_closed_form(two_link):
    assert two_link.joint_names == ("shoulder", "elbow")
    q, v, a = random_states(two_link, 25, seed=3)
    tau = two_link.inverse_dynamics(q, v, a)
    M = two_link.mass_matrix(q)
    for k in range(len(q)):
        M_ref, tau_ref = _two_link_closed_form(q[k], v[k], a[k])
        assert _rel(M[k], M_ref) < 1e-9
        assert _rel(tau[k], tau_ref) < 1e-9
        assert _rel(two_link.inverse_dynamics(q[k], v[k], a[k]), tau_ref) < 1e-9


def _pinocchio():
    return pytest.importorskip("pinocchio")


def test_puma_matches_pinocchio(puma):
    pin = _pinocchio()
    model = pin.buildModelFromUrdf(str(PUMA))
    data = model.createData()
    assert tuple(model.names[1:]) == puma.joint_names
    q, v, a = random_states(puma, 20, seed=4)
    tau = puma.inverse_dynamics(q, v, a)
    M = puma.mass_matrix(q)
    for k in range(len(q)):
        tau_ref = pin.rnea(model, data, q[k], v[k], a[k])
        M_ref = np.triu(pin.crba(model, data, q[k]))
        M_ref = M_ref + np.triu(M_ref, 1).T
        assert _rel(tau[k], tau_ref) < 1e-9
        assert _rel(M[k], M_ref) < 1e-9


def test_puma_gravity_load_is_the_toolbox_value(puma):
    """Corke's Robotics Toolbox: gravload at qn = [0, pi/4, pi, 0, pi/4, 0] is
    [0, 31.6399, 6.0351, 0, 0.0283, 0] N m (Robotics, Vision and Control, 2011, sec. 9.2);
    our two changes to the published set (see the file) do not enter the gravity load."""
    qn = np.array([0, math.pi / 4, math.pi, 0, math.pi / 4, 0])
    g = puma.inverse_dynamics(qn, np.zeros(6), np.zeros(6))
    np.testing.assert_allclose(g, [0, 31.6399, 6.0351, 0, 0.0283, 0], atol=5e-5)


def test_scara_arm_is_the_app_c_model(scara):
    p = ScaraParameters.nominal()
    q, v, a = random_states(scara, 10, seed=5)
    assert _rel(scara.inverse_dynamics(q, v, a), dynamics.inverse_dynamics(q, v, a, p.bps())) \
        < 1e-9
    assert _rel(scara.mass_matrix(q), dynamics.mass_matrix(q, p)) < 1e-9
    assert scara.uncertain_parameters == tuple(
        f"link{i}.{f}" for i in (1, 2, 3) for f in ("mass", "inertia", "com"))


@pytest.mark.parametrize("seed", [0, 1])
def test_scara_perturbed_and_payload_match_scara_parameters(scara, seed):
    rng = np.random.default_rng(seed)
    signs = rng.uniform(-1, 1, 9)
    q = rng.uniform(-3, 3, 3)
    p = ScaraParameters.nominal()
    ref = dynamics.mass_matrix(q, p.perturbed(0.1, signs))
    assert _rel(scara.perturbed(0.1, signs).mass_matrix(q), ref) < 1e-9
    ref = dynamics.mass_matrix(q, p.with_payload(0.5, 0.25))
    assert _rel(scara.with_payload(0.5, 0.25).mass_matrix(q), ref) < 1e-9


def test_arm_is_immutable_and_shares_nothing_mutable(scara):
    with pytest.raises(AttributeError):
        scara.uncertain_parameters = ()
    with pytest.raises(ValueError):
        scara.standard_parameters[0, 0] = 1.0
    heavy = scara.with_payload(2.0, 0.25)
    q = np.array([0.1, 0.2, 0.3])
    assert not np.allclose(heavy.mass_matrix(q), scara.mass_matrix(q))
    assert _rel(scara.mass_matrix(q), dynamics.mass_matrix(q, ScaraParameters.nominal())) < 1e-9


@pytest.mark.parametrize("bad, match", [
    ({"q": [0.0, 0.0]}, r"q must have shape \(3,\)"),
    ({"v": [0.0, np.nan, 0.0]}, "v must be finite"),
    ({"vdot": [[0.0, 0.0, 0.0]]}, "same shape"),
    ({"q": "abc"}, "q must be an array"),
])
def test_dynamics_inputs_are_checked(scara, bad, match):
    args = {"q": np.zeros(3), "v": np.zeros(3), "vdot": np.zeros(3)} | bad
    with pytest.raises(ValueError, match=match):
        scara.inverse_dynamics(args["q"], args["v"], args["vdot"])


def test_perturbed_checks_its_inputs(scara):
    with pytest.raises(ValueError, match="signs must have 9"):
        scara.perturbed(0.07, np.ones(8))
    with pytest.raises(ValueError, match="error must be in"):
        scara.perturbed(1.5, np.ones(9))
    with pytest.raises(ValueError, match="unknown uncertain parameter 'link9.mass'"):
        scara.with_uncertain_parameters(["link9.mass"])


# --------------------------------------------------------------------------------------
# base parameters
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("path, joints", [(TWO_LINK, None), (PUMA, None), (FOUR_LINK, None),
                                          (default_sdf_path(), REVOLUTE_JOINTS),
                                          (default_sdf_path(), None)])
def test_base_parameters_count_is_the_rank_and_reproduce_the_torques(path, joints):
    arm = load_arm(path, joints=joints)
    bp = arm.base_parameters()
    q, v, a = random_states(arm, 60, seed=11)          # other states than the QR's
    W = arm.standard_regressor(q, v, a).reshape(-1, 10 * arm.num_joints)
    assert bp.count == np.linalg.matrix_rank(W)
    tau = arm.inverse_dynamics(q, v, a)
    assert _rel(np.einsum("kip,p->ki", bp.regressor(q, v, a), bp.values), tau) < 1e-9
    assert _rel(W @ arm.standard_parameters.ravel(), tau.ravel()) < 1e-9
    assert len(set(bp.names)) == bp.count


def test_two_link_base_parameters_are_the_textbook_ones(two_link):
    """Planar 2R arm in a vertical plane: 6 base parameters (Khalil and Dombre 2002, 3n for
    n = 2 with gravity in the plane), e.g. ZZ1 + m2 l1^2 and MX1 + m2 l1."""
    bp = two_link.base_parameters()
    assert bp.count == 6
    values = dict(zip(bp.names, bp.values, strict=True))
    assert values["upper_arm.iyy + forearm.mass*0.5^2"] == pytest.approx(
        I1 + M1 * LC1**2 + M2 * L1**2, rel=1e-12)
    assert values["upper_arm.mx + forearm.mass*0.5"] == pytest.approx(M1 * LC1 + M2 * L1,
                                                                     rel=1e-12)


def test_scara_base_parameters_map_onto_a1_to_a6(scara):
    """App. C's a1..a6 are exact linear combinations of the numerical set.

    The numerical set has 7 members, the rank of the general 3R horizontal arm (3n - 2:
    link2.my and link3.my, zero in the file, are identifiable). a1..a6 assume the COMs on
    the link lines (my = 0); held at zero, the set has 5 members and a3 = R1 (link3.mx),
    a4 = R2 (link3.mx): App. C's six are one more than the minimum because a3 / a4 = R1 / R2
    is fixed by the geometry.
    """
    full = scara.base_parameters()
    assert full.count == 7
    assert {"link2.my", "link3.my"} <= set(full.names)
    bp = scara.base_parameters(exclude=("link2.my", "link3.my"))
    assert bp.count == 5
    rng = np.random.default_rng(7)
    nominal = ScaraParameters.nominal()
    betas, a_ref = [], []
    for _ in range(12):
        s = rng.uniform(-1, 1, 9)
        betas.append(bp.values_of(scara.perturbed(0.3, s).standard_parameters))
        a_ref.append(nominal.perturbed(0.3, s).bps())
    betas, a_ref = np.array(betas), np.array(a_ref)
    T = np.linalg.lstsq(betas, a_ref, rcond=None)[0]              # a = beta @ T
    assert _rel(betas @ T, a_ref) < 1e-9
    col = {name: T[k] for k, name in enumerate(bp.names)}
    np.testing.assert_allclose(col["link3.mx"][[2, 3]], [nominal.R1, nominal.R2], rtol=1e-9)
    np.testing.assert_allclose(col["link3.izz"], [0, 0, 0, 0, 0, 1], atol=1e-9)
    # the full set's regressor reproduces App. C's torques, state by state
    q, v, a = random_states(scara, 10, seed=8)
    assert _rel(np.einsum("kip,p->ki", full.regressor(q, v, a), full.values),
                dynamics.inverse_dynamics(q, v, a, nominal.bps())) < 1e-9


def test_base_parameters_exclude_is_checked(scara):
    with pytest.raises(ValueError, match="link1.mx .* is not zero"):
        scara.base_parameters(exclude=("link1.mx",))
    with pytest.raises(ValueError, match="unknown standard parameter 'x.mass'"):
        scara.base_parameters(exclude=("x.mass",))


def _quantised_noisy(tau: np.ndarray, rng, step: float, noise: float) -> np.ndarray:
    noisy = tau + noise * np.std(tau, axis=0) * rng.standard_normal(tau.shape)
    return np.round(noisy / step) * step


def _identify_and_predict(arm, tau_of, seed):
    bp = arm.base_parameters()
    rng = np.random.default_rng(seed)
    q, v, a = random_states(arm, 400, seed=seed)
    tau = np.array([tau_of(*s) for s in zip(q, v, a, strict=True)])
    train, test = slice(0, 300), slice(300, None)
    meas = _quantised_noisy(tau[train], rng, step=1e-3, noise=0.01)
    Y = bp.regressor(q[train], v[train], a[train]).reshape(-1, bp.count)
    est = np.linalg.lstsq(Y, meas.ravel(), rcond=None)[0]
    pred = np.einsum("kip,p->ki", bp.regressor(q[test], v[test], a[test]), est)
    return float(np.linalg.norm(pred - tau[test]) / np.linalg.norm(tau[test]))


def test_identification_two_link_from_the_closed_form(two_link):
    err = _identify_and_predict(two_link, lambda q, v, a: _two_link_closed_form(q, v, a)[1], 1)
    assert err < 0.01


def test_identification_puma_from_pinocchio(puma):
    pin = _pinocchio()
    model = pin.buildModelFromUrdf(str(PUMA))
    data = model.createData()
    err = _identify_and_predict(puma, lambda q, v, a: pin.rnea(model, data, q, v, a).copy(), 2)
    assert err < 0.01


# --------------------------------------------------------------------------------------
# the App. G worst case
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(scara_decoupling.REPORT_CONFIGURATIONS))
def test_scara_worst_case_equals_analysis(scara, name):
    q = scara_decoupling.REPORT_CONFIGURATIONS[name]
    ours = arm_worst_case_decoupling(scara, 0.07, q)
    ref = scara_decoupling.worst_case_decoupling(0.07, q, check_interior=False,
                                                 executor="serial")
    np.testing.assert_allclose(ours.all_margins_db, ref.all_margins_db, rtol=0, atol=1e-9)
    assert ours.margin_db == pytest.approx(ref.margin_db, abs=1e-9)
    np.testing.assert_array_equal(ours.signs, ref.signs)
    np.testing.assert_allclose(ours.per_input_margin_db, ref.per_input_margin_db, atol=1e-9)


def test_scara_payload_worst_case_equals_analysis(scara):
    q = scara_decoupling.REPORT_CONFIGURATIONS["extended [pi pi pi]"]
    nominal = ScaraParameters.nominal()
    ours = arm_worst_case_decoupling(scara.with_payload(0.5, 0.25), 0.05, q, model=scara)
    ref = scara_decoupling.worst_case_decoupling(
        0.05, q, params=nominal.with_payload(0.5, 0.25), model_params=nominal,
        check_interior=False, executor="serial")
    np.testing.assert_allclose(ours.all_margins_db, ref.all_margins_db, rtol=0, atol=1e-9)


def _brute_margins(arm: Arm, error: float, q: np.ndarray, freq_hz: float) -> np.ndarray:
    """Per corner: its own perturbed Arm, mass matrix and gravity stiffness by central
    differences of M(q)^-1 (g_hat(q) - g(q)) (step 1e-5: error ~1e-10 of K, whose share
    of -w^2 + K at 10 Hz is ~1e-2), the FRF G = (-w^2 1 - K)^-1 M^-1 M_hat and the margin."""
    n, h, w = arm.num_joints, 1e-5, 2 * math.pi * freq_hz
    zero = np.zeros(n)

    def f(model, qq):
        delta = (model.inverse_dynamics(qq, zero, zero) - arm.inverse_dynamics(qq, zero, zero))
        return np.linalg.solve(arm.mass_matrix(qq), delta)

    Minv = np.linalg.inv(arm.mass_matrix(q))
    out = []
    for s in corner_signs(len(arm.uncertain_parameters)):
        model = arm.perturbed(error, s)
        K = np.column_stack([(f(model, q + h * e) - f(model, q - h * e)) / (2 * h)
                             for e in np.eye(n)])
        Gm = np.linalg.solve(-w * w * np.eye(n) - K, Minv @ model.mass_matrix(q))
        mag = np.abs(Gm)
        out.append(min(20 * math.log10(mag[i, i] / mag[j, i])
                       for i in range(n) for j in range(n) if j != i))
    return np.array(out)


def test_worst_case_equals_brute_force_on_a_four_link_arm():
    arm = load_arm(FOUR_LINK)
    assert arm.joint_names == ("lift", "swing", "pitch", "roll")
    # ten of the twelve defaults plus two standard entries: 2^10 corners
    names = [n for n in arm.uncertain_parameters if not n.startswith("slider.")]
    names = names[:8] + ["arm2.ixz", "hand.my"]
    arm = arm.with_uncertain_parameters(names)
    q = np.array([0.1, 0.5, 0.7, -0.4])
    ours = arm_worst_case_decoupling(arm, 0.1, q)
    brute = _brute_margins(arm, 0.1, q, 10.0)
    assert ours.n_corners == 1024
    np.testing.assert_allclose(ours.all_margins_db, brute, rtol=0, atol=1e-7)
    assert int(np.argmin(brute)) == int(np.argmin(ours.all_margins_db))
    assert np.ptp(brute) > 1.0                # the corners differ: the check has teeth


def test_worst_case_refuses_too_many_parameters(puma):
    names = puma.parameter_choices()[:MAX_EXACT_PARAMETERS + 1]
    with pytest.raises(ValueError, match="limited to 21"):
        arm_worst_case_decoupling(puma.with_uncertain_parameters(names), 0.07, np.zeros(6),
                                  method="exact")


@pytest.mark.parametrize("kwargs, match", [
    ({"error": -0.1}, "error must be in"), ({"q": [0, 0]}, r"q must have shape \(3,\)"),
    ({"freq_hz": 0.0}, "freq_hz must be positive"),
])
def test_worst_case_checks_inputs(scara, kwargs, match):
    args = {"error": 0.07, "q": np.zeros(3)} | kwargs
    with pytest.raises(ValueError, match=match):
        arm_worst_case_decoupling(scara, args.pop("error"), args.pop("q"), **args)


def test_worst_case_refuses_another_files_model(scara, two_link):
    with pytest.raises(ValueError, match="same arm"):
        arm_worst_case_decoupling(scara, 0.07, np.zeros(3), model=load_arm(default_sdf_path(),
                                                                          joints=REVOLUTE_JOINTS))


# --------------------------------------------------------------------------------------
# files that are not a serial arm
# --------------------------------------------------------------------------------------
_INERTIAL = ('<inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" '
             'ixz="0" iyz="0"/></inertial>')


def _urdf(links: dict[str, str], joints: list[tuple[str, str, str, str]]) -> str:
    body = "".join(f'<link name="{n}">{inner}</link>' for n, inner in links.items())
    for name, kind, parent, child in joints:
        body += (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
                 f'<child link="{child}"/><axis xyz="0 0 1"/>'
                 f'<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>')
    return f'<robot name="bad">{body}</robot>'


def _sdf(extra_links: str, joints: str) -> str:
    return (f'<sdf version="1.9"><model name="bad"><link name="base"/>{extra_links}'
            f'{joints}</model></sdf>')


_SDF_LINK = ('<link name="{n}"><inertial><mass>1</mass><inertia><ixx>0.1</ixx><iyy>0.1</iyy>'
             '<izz>0.1</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial></link>')
_SDF_JOINT = ('<joint name="{n}" type="{t}"><parent>{p}</parent><child>{c}</child>'
              '<axis><xyz>0 0 1</xyz></axis></joint>')

BAD_FILES = {
    "branch": ("bad.urdf", _urdf({"base": "", "a": _INERTIAL, "b": _INERTIAL},
                                 [("ja", "revolute", "base", "a"),
                                  ("jb", "revolute", "base", "b")]),
               r"bad.urdf: not a serial chain: joints 'ja' and 'jb'"),
    "floating urdf": ("bad.urdf", _urdf({"world": "", "a": _INERTIAL, "b": _INERTIAL},
                                        [("free", "floating", "world", "a"),
                                         ("j", "revolute", "a", "b")]),
                      r"joint 'free' of type 'floating' \(a floating base\)"),
    "floating sdf": ("bad.sdf", _sdf(_SDF_LINK.format(n="a"),
                                     _SDF_JOINT.format(n="j", t="revolute", p="base", c="a")),
                     r"bad.sdf: link 'base' is not attached to the world \(a floating base\)"),
    "ball joint": ("bad.sdf", _sdf(_SDF_LINK.format(n="a"),
                                   _SDF_JOINT.format(n="w", t="fixed", p="world", c="base")
                                   + _SDF_JOINT.format(n="shoulder", t="ball", p="base",
                                                       c="a")),
                   r"joint 'shoulder' of type 'ball.*' is not supported"),
    "missing mass urdf": ("bad.urdf", _urdf({"base": "", "a": ""},
                                            [("j", "revolute", "base", "a")]),
                          r"link 'a' moves but has no <inertial> mass"),
    "missing mass sdf": ("bad.sdf", _sdf('<link name="a"/>',
                                         _SDF_JOINT.format(n="w", t="fixed", p="world",
                                                           c="base")
                                         + _SDF_JOINT.format(n="j", t="revolute", p="base",
                                                             c="a")),
                         r"link 'a' moves but has no <inertial> mass"),
    "negative mass": ("bad.urdf", _urdf({"base": "", "a": _INERTIAL.replace('"1"', '"-2"')},
                                        [("j", "revolute", "base", "a")]),
                      r"link 'a': mass must be positive, got -2"),
    "zero mass": ("bad.urdf", _urdf({"base": "", "a": _INERTIAL.replace('"1"', '"0"')},
                                    [("j", "revolute", "base", "a")]),
                  r"link 'a': mass must be positive, got 0"),
    "zero inertia": ("bad.urdf", _urdf({"base": "", "a": _INERTIAL.replace('izz="0.1"',
                                                                           'izz="0"')},
                                       [("j", "revolute", "base", "a")]),
                     r"link 'a': inertia"),
    "no joint": ("bad.urdf", _urdf({"base": _INERTIAL}, []),
                 r"bad.urdf: has no revolute or prismatic joint"),
    "suffix": ("bad.xacro", "<robot/>", r"bad.xacro: unsupported file type '.xacro'"),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_bad_files_get_a_one_line_value_error(tmp_path, case):
    name, text, match = BAD_FILES[case]
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(ValueError, match=match) as info:
        load_arm(path)
    assert "\n" not in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(ValueError, match="arm file not found: .*nope.urdf"):
        load_arm(tmp_path / "nope.urdf")


def test_joints_selects_a_path_and_checks_it(tmp_path):
    path = tmp_path / "branchy.urdf"
    path.write_text(_urdf({"base": "", "a": _INERTIAL, "b": _INERTIAL, "c": _INERTIAL},
                          [("ja", "revolute", "base", "a"), ("jb", "revolute", "a", "b"),
                           ("jc", "revolute", "a", "c")]))
    arm = load_arm(path, joints=["ja", "jc"])
    assert arm.joint_names == ("ja", "jc") and arm.link_names == ("a", "c")
    with pytest.raises(ValueError, match="joint 'ja' does not follow joint 'jc'"):
        load_arm(path, joints=["jc", "ja"])
    with pytest.raises(ValueError, match="joint 'jx' not found"):
        load_arm(path, joints=["jx"])


def test_sdf_world_gravity_is_used(tmp_path):
    """Drake ignores <world><gravity>; load_arm reads it: a horizontal 1 kg point at 0.5 m
    on a joint about z under gravity along -y holds 0.5 * 9.81 N m."""
    link = ('<link name="a"><inertial><pose>0.5 0 0 0 0 0</pose><mass>1</mass><inertia>'
            '<ixx>1e-3</ixx><iyy>1e-3</iyy><izz>1e-3</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz>'
            '</inertia></inertial></link>')
    model = _sdf(link, _SDF_JOINT.format(n="w", t="fixed", p="world", c="base")
                 + _SDF_JOINT.format(n="j", t="revolute", p="base", c="a"))
    text = model.replace('<sdf version="1.9">', '<sdf version="1.9"><world name="w">'
                         '<gravity>0 -9.81 0</gravity>').replace("</sdf>", "</world></sdf>")
    path = tmp_path / "world.sdf"
    path.write_text(text)
    arm = load_arm(path)
    np.testing.assert_allclose(arm.gravity, [0, -9.81, 0])
    tau = arm.inverse_dynamics([0.0], [0.0], [0.0])
    assert tau[0] == pytest.approx(0.5 * 9.81, rel=1e-12)


def _drake_decoupled_frf(path: Path, model: Arm, q: np.ndarray, freq_hz: float) -> np.ndarray:
    """u -> q at rest from Drake alone: a freshly parsed plant, Drake's InverseDynamics
    controller on a second plant whose context carries the model's inertias, linearised by
    FirstOrderTaylorApproximation; G = C (jw - A)^-1 B."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import SpatialInertia, UnitInertia
    from pydrake.systems.controllers import InverseDynamics
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import FirstOrderTaylorApproximation

    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(0.0))
    Parser(plant).AddModels(str(path))
    plant.Finalize()
    mplant = MultibodyPlant(0.0)
    Parser(mplant).AddModels(str(path))
    mplant.Finalize()
    mctx = mplant.CreateDefaultContext()
    for name, pi in zip(model.link_names, model.standard_parameters, strict=True):
        mplant.GetBodyByName(name).SetSpatialInertiaInBodyFrame(
            mctx, SpatialInertia(pi[0], pi[1:4] / pi[0], UnitInertia(*(pi[4:] / pi[0])),
                                 skip_validity_check=True))
    idc = builder.AddSystem(InverseDynamics(
        mplant, InverseDynamics.InverseDynamicsMode.kInverseDynamics, mctx))
    builder.Connect(plant.get_state_output_port(), idc.get_input_port_estimated_state())
    builder.Connect(idc.get_output_port_generalized_force(),
                    plant.get_applied_generalized_force_input_port())
    builder.ExportInput(idc.get_input_port_desired_acceleration(), "u")
    builder.ExportOutput(plant.get_state_output_port(), "x")
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    n = q.size
    plant.SetPositions(plant.GetMyMutableContextFromRoot(ctx), q)
    diagram.get_input_port(0).FixValue(ctx, np.zeros(n))
    lin = FirstOrderTaylorApproximation(
        diagram, ctx, input_port_index=diagram.get_input_port(0).get_index(),
        output_port_index=diagram.get_output_port(0).get_index())
    jw = 2j * math.pi * freq_hz
    G = np.asarray(lin.C())[:n] @ np.linalg.solve(jw * np.eye(2 * n) - lin.A(), lin.B())
    assert np.abs(G.imag).max() == 0.0
    return G.real


@pytest.mark.parametrize("path, q", [
    (TWO_LINK, np.array([0.4, 0.9])),
    (PUMA, np.array([0.0, math.pi / 4, math.pi, 0.0, math.pi / 4, 0.0])),
])
def test_worst_case_frf_is_drakes_linearisation_with_gravity(path, q):
    """The worst corner's FRF equals Drake's own linearisation of plant + InverseDynamics,
    and the gravity stiffness K matters (dropping it moves G by >1e-4 of its size)."""
    arm = load_arm(path)
    res = arm_worst_case_decoupling(arm, 0.2, q)
    model = arm.perturbed(0.2, res.signs)
    ref = _drake_decoupled_frf(path, model, q, 10.0)
    assert _rel(res.frf[0], ref) < 1e-12
    no_k = -np.linalg.solve(arm.mass_matrix(q), model.mass_matrix(q)) / (2 * math.pi * 10) ** 2
    assert _rel(no_k, ref) > 1e-4
