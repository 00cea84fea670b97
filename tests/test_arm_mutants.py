"""Tests for the surviving mutants of scara_drake/arm/inertial.py and arm/base.py (issue 26,
docs/mutation.md): standard parameters against a hand-computed parallel-axis theorem, the
report's App. G perturbation, base parameters against the regressor's numerical rank.

They live apart from tests/test_arm.py so that mutmut re-tests only the survivors when
tests are added here (editing a test file resets every verdict of the functions its tests
cover).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from scara_drake.arm import load_arm
from scara_drake.arm.base import (
    _coef_text,
    _name,
    full_regressor,
    parameter_names,
    random_states,
)
from scara_drake.arm.inertial import (
    PHYSICAL_FIELDS,
    STANDARD_FIELDS,
    LinkGeometry,
    from_matrix,
    perturb,
    to_matrix,
    to_physical,
    to_standard,
)
from scara_drake.parameters import default_sdf_path

GEARED = Path(__file__).resolve().parent / "data" / "geared_arm.urdf"

# ------------------------------------------------------------------------------------------
# arm/inertial.py: the parallel-axis theorem and App. G's perturbation, by hand
# ------------------------------------------------------------------------------------------
# a link with a COM off every axis and a full central inertia (positive definite)
_M, _C = 2.5, np.array([0.12, -0.07, 0.31])
_ICOM = np.array([[0.040, 0.003, -0.002],
                  [0.003, 0.055, 0.004],
                  [-0.002, 0.004, 0.030]])


def _standard_by_hand(m: float, c: np.ndarray, i: np.ndarray) -> np.ndarray:
    """Steiner entry by entry: J_xx = I_xx + m (cy^2 + cz^2), J_xy = I_xy - m cx cy, ..."""
    x, y, z = c
    return np.array([m, m * x, m * y, m * z,
                     i[0, 0] + m * (y * y + z * z), i[1, 1] + m * (x * x + z * z),
                     i[2, 2] + m * (x * x + y * y),
                     i[0, 1] - m * x * y, i[0, 2] - m * x * z, i[1, 2] - m * y * z])


def test_field_names_are_the_regressor_columns_and_the_reports_three():
    assert STANDARD_FIELDS == ("mass", "mx", "my", "mz", "ixx", "iyy", "izz", "ixy", "ixz",
                               "iyz")
    assert PHYSICAL_FIELDS == ("mass", "inertia", "com")


def test_to_matrix_places_each_entry_symmetrically_and_from_matrix_inverts_it():
    j6 = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    J = to_matrix(j6)
    np.testing.assert_array_equal(J, [[1.0, 4.0, 5.0], [4.0, 2.0, 6.0], [5.0, 6.0, 3.0]])
    np.testing.assert_array_equal(from_matrix(J), j6)
    batch = np.arange(24.0).reshape(2, 2, 6)
    Jb = to_matrix(batch)
    assert Jb.shape == (2, 2, 3, 3)
    np.testing.assert_array_equal(Jb[1, 0], to_matrix(batch[1, 0]))
    np.testing.assert_array_equal(from_matrix(Jb), batch)


def test_to_standard_is_the_parallel_axis_theorem_and_to_physical_undoes_it():
    expected = _standard_by_hand(_M, _C, _ICOM)
    pi = to_standard(np.array(_M), _C, _ICOM)
    np.testing.assert_allclose(pi, expected, rtol=1e-14, atol=1e-16)
    m, c, i = to_physical(expected)
    assert m == pytest.approx(_M, rel=1e-15)
    np.testing.assert_allclose(c, _C, rtol=1e-14)
    np.testing.assert_allclose(i, _ICOM, rtol=1e-12, atol=1e-15)
    # batched (K, L): each entry its own link
    ms = np.array([[1.0, 2.0], [3.0, 0.5]])
    cs = np.array([[_C, -2.0 * _C], [0.5 * _C, [0.2, 0.0, -0.1]]])
    ii = np.broadcast_to(_ICOM, (2, 2, 3, 3))
    pis = to_standard(ms, cs, ii)
    for k in range(2):
        for l in range(2):
            np.testing.assert_allclose(pis[k, l], _standard_by_hand(ms[k, l], cs[k, l], _ICOM),
                                       rtol=1e-13, atol=1e-16)
    mb, cb, ib = to_physical(pis)
    np.testing.assert_allclose(mb, ms, rtol=1e-15)
    np.testing.assert_allclose(cb, cs, rtol=1e-12, atol=1e-16)
    np.testing.assert_allclose(ib, ii, rtol=1e-10, atol=1e-15)


def test_a_point_mass_on_the_x_axis_has_m_d2_about_y_and_z():
    """A point mass m at (d, 0, 0): J = diag(0, m d^2, m d^2) about the origin."""
    pi = to_standard(np.array(3.0), np.array([0.4, 0.0, 0.0]), np.zeros((3, 3)))
    np.testing.assert_allclose(pi, [3.0, 1.2, 0, 0, 0, 0.48, 0.48, 0, 0, 0], atol=1e-15)


_GEO = (LinkGeometry("link1", np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])),
        LinkGeometry("link2", np.array([0.0, 1.0, 0.0]), np.array([0.6, 0.0, 0.8])))
_C2 = np.array([0.05, 0.02, -0.15])
_I2 = np.array([[0.02, 0.001, 0.0], [0.001, 0.03, -0.002], [0.0, -0.002, 0.025]])
_PI = np.stack([_standard_by_hand(_M, _C, _ICOM), _standard_by_hand(1.2, _C2, _I2)])


def _perturbed_by_hand(e: float, s: dict[str, float]) -> np.ndarray:
    """App. G per link: m (1 + e s_m); c + e s_c (c.u) u; I + e s_I (a^T I a) a a^T; then a
    standard entry times (1 + e s)."""
    out = []
    for geo, (m, c, i) in zip(_GEO, ((_M, _C, _ICOM), (1.2, _C2, _I2)), strict=True):
        n = geo.name
        m = m * (1 + e * s.get(f"{n}.mass", 0.0))
        c = c + e * s.get(f"{n}.com", 0.0) * (c @ geo.along) * geo.along
        i = i + e * s.get(f"{n}.inertia", 0.0) * (geo.axis @ i @ geo.axis) * np.outer(
            geo.axis, geo.axis)
        pi = _standard_by_hand(m, c, i)
        for f, field in enumerate(STANDARD_FIELDS[1:], start=1):   # 'mass' is physical
            pi[f] *= 1 + e * s.get(f"{n}.{field}", 0.0)
        out.append(pi)
    return np.stack(out)


def test_perturb_is_app_g_on_a_general_link_for_every_sign_pattern():
    names = ("link1.mass", "link1.com", "link2.inertia", "link2.com", "link1.inertia",
             "link2.mass", "link2.mx", "link1.iyz", "link2.izz")
    rng = np.random.default_rng(7)
    signs = rng.choice([-1.0, 1.0], size=(4, len(names)))
    signs[3] = 0.5 * signs[3]          # any real scaling, not only +-1
    e = 0.13
    out = perturb(_PI, _GEO, names, e, signs)
    assert out.shape == (4, 2, 10)
    for k in range(4):
        ref = _perturbed_by_hand(e, dict(zip(names, signs[k], strict=True)))
        np.testing.assert_allclose(out[k], ref, rtol=1e-12, atol=1e-15)
    # the nominal is untouched, and one pattern (1-D signs) is one corner
    np.testing.assert_array_equal(_PI[1], _standard_by_hand(1.2, _C2, _I2))
    one = perturb(_PI, _GEO, names, e, signs[2])
    assert one.shape == (1, 2, 10)
    np.testing.assert_allclose(one[0], out[2], rtol=1e-15)


def test_perturb_with_no_names_or_zero_error_is_the_nominal():
    out = perturb(_PI, _GEO, (), 0.2, np.zeros((2, 0)))
    np.testing.assert_allclose(out, np.broadcast_to(_PI, (2, 2, 10)), rtol=1e-12, atol=1e-16)
    out = perturb(_PI, _GEO, ("link1.com", "link2.inertia"), 0.0, np.ones((1, 2)))
    np.testing.assert_allclose(out[0], _PI, rtol=1e-12, atol=1e-16)


@pytest.mark.parametrize("field", ["mass", "com", "inertia"])
def test_each_physical_scaling_moves_only_its_quantity(field):
    """mass: m scaled, COM and central inertia kept; com: only the COM's along-link part;
    inertia: only the central inertia about the joint axis (its a^T I a)."""
    e = 0.25
    out = perturb(_PI, _GEO, (f"link2.{field}",), e, np.array([[-1.0]]))[0]
    np.testing.assert_array_equal(out[0], _PI[0])       # the other link untouched
    m, c, i = to_physical(out[1])
    geo = _GEO[1]
    if field == "mass":
        assert m == pytest.approx(1.2 * (1 - e), rel=1e-14)
        np.testing.assert_allclose(c, _C2, rtol=1e-12)
        np.testing.assert_allclose(i, _I2, rtol=1e-10, atol=1e-15)
    elif field == "com":
        assert m == pytest.approx(1.2, rel=1e-15)
        assert c @ geo.along == pytest.approx((1 - e) * (_C2 @ geo.along), rel=1e-12)
        perp = np.cross(geo.along, [0.0, 1.0, 0.0])
        assert c @ perp == pytest.approx(_C2 @ perp, rel=1e-12)
        assert c[1] == pytest.approx(_C2[1], rel=1e-12)
        np.testing.assert_allclose(i, _I2, rtol=1e-10, atol=1e-15)
    else:
        assert m == pytest.approx(1.2, rel=1e-15)
        np.testing.assert_allclose(c, _C2, rtol=1e-12)
        assert i[1, 1] == pytest.approx((1 - e) * _I2[1, 1], rel=1e-12)
        mask = np.ones((3, 3), dtype=bool)
        mask[1, 1] = False
        np.testing.assert_allclose(i[mask], _I2[mask], rtol=1e-10, atol=1e-15)


def test_a_standard_name_scales_that_one_entry():
    for f, field in enumerate(STANDARD_FIELDS[1:], start=1):
        out = perturb(_PI, _GEO, (f"link1.{field}",), 0.1, np.array([[1.0]]))[0]
        expected = _PI.copy()
        expected[0, f] *= 1.1
        np.testing.assert_allclose(out, expected, rtol=1e-12, atol=1e-16, err_msg=field)
    # 'mass' is the physical scaling (COM and central inertia kept), not the entry alone
    out = perturb(_PI, _GEO, ("link1.mass",), 0.1, np.array([[1.0]]))[0]
    assert out[0, 1] == pytest.approx(1.1 * _PI[0, 1], rel=1e-13)
    assert out[0, 4] == pytest.approx(_ICOM[0, 0] + 1.1 * _M * (_C[1] ** 2 + _C[2] ** 2),
                                      rel=1e-13)


# ------------------------------------------------------------------------------------------
# arm/base.py: the reflected inertias' columns, the random states, the names' text
# ------------------------------------------------------------------------------------------
def test_geared_arm_regressor_has_one_column_per_reflected_inertia():
    """tests/data/geared_arm.urdf: j1 2e-4 * 100^2 = 2 kg m^2, j2 1e-4 * 50^2 = 0.25, j3 none."""
    arm = load_arm(GEARED)
    names = parameter_names(arm)
    assert names == arm.standard_names() + ("j1.reflected_inertia", "j2.reflected_inertia")
    q, v, a = random_states(arm, 20, seed=3)
    W = full_regressor(arm, q, v, a)
    assert W.shape == (20, 3, 10 * 3 + 2)
    np.testing.assert_array_equal(W[..., :30], arm.standard_regressor(q, v, a))
    np.testing.assert_array_equal(W[:, :, 30], a * [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(W[:, :, 31], a * [0.0, 1.0, 0.0])
    pi = np.concatenate([arm.standard_parameters.ravel(), [2.0, 0.25]])
    tau = arm.inverse_dynamics(q, v, a)
    np.testing.assert_allclose(W @ pi, tau, rtol=1e-9, atol=1e-9 * np.abs(tau).max())
    # one state (no batch axis) too
    np.testing.assert_allclose(full_regressor(arm, q[0], v[0], a[0]) @ pi, tau[0],
                               rtol=1e-9, atol=1e-9 * np.abs(tau).max())
    bp = arm.base_parameters()
    assert bp.count == np.linalg.matrix_rank(W.reshape(-1, 32))
    np.testing.assert_allclose(np.einsum("kip,p->ki", bp.regressor(q, v, a), bp.values), tau,
                               rtol=1e-9, atol=1e-9 * np.abs(tau).max())
    np.testing.assert_allclose(bp.values, bp.combination @ pi, rtol=1e-12)
    np.testing.assert_allclose(bp.values_of(arm.standard_parameters), bp.values, rtol=1e-12)
    # j1's reflected inertia adds to the inertia about j1's axis, coefficient 1
    head = next(n for n in bp.names if "j1.reflected_inertia" in n)
    assert head.startswith("link1.izz + ") and head.endswith(" + j1.reflected_inertia")
    assert bp.combination.shape == (bp.count, 32)


def test_values_of_other_standard_parameters_gives_their_torques():
    arm = load_arm(GEARED)
    bp = arm.base_parameters()
    other = arm.with_payload(0.7, 0.05)
    q, v, a = random_states(arm, 15, seed=9)
    tau = other.inverse_dynamics(q, v, a)
    pred = np.einsum("kip,p->ki", bp.regressor(q, v, a), bp.values_of(other.standard_parameters))
    np.testing.assert_allclose(pred, tau, rtol=1e-9, atol=1e-9 * np.abs(tau).max())
    assert not np.allclose(bp.values_of(other.standard_parameters), bp.values)


def test_random_states_span_pi_for_revolute_and_half_a_metre_for_prismatic():
    arm = load_arm(default_sdf_path())          # carriage (prismatic) then three revolute
    q, v, a = random_states(arm, 4000, seed=1)
    assert q.shape == v.shape == a.shape == (4000, 4)
    assert np.abs(q[:, 0]).max() <= 0.5 and np.abs(q[:, 0]).max() > 0.49
    assert np.abs(q[:, 1:]).max() <= math.pi and np.abs(q[:, 1:]).min(axis=0).max() < 0.01
    assert (np.abs(q[:, 1:]).max(axis=0) > 3.1).all()
    assert abs(q[:, 1:].mean()) < 0.1 and (q < 0).any()
    for x in (v, a):
        assert np.std(x) == pytest.approx(1.0, abs=0.05) and abs(np.mean(x)) < 0.05
    assert not np.allclose(v, a)
    again = random_states(arm, 4000, seed=1)
    for x, y in zip((q, v, a), again, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.allclose(random_states(arm, 10, seed=2)[0], q[:10])


def test_base_parameters_n_states_is_checked_and_the_default_seed_is_zero():
    """At least one regressor row per standard parameter: P = 32 columns (30 standard, 2
    reflected inertias) and n = 3 joints need ceil(32 / 3) = 11 states; 10 states (30 rows)
    cannot show the rank (it used to end in "the torques do not depend on any inertial
    parameter")."""
    arm = load_arm(GEARED)
    for bad in (10, 1, 0, -3):
        with pytest.raises(ValueError, match=f"n_states must be at least 11 .*, got {bad}$"):
            arm.base_parameters(n_states=bad)
    least = arm.base_parameters(n_states=11)        # 33 rows >= 32 columns: the full rank
    assert least.names == arm.base_parameters().names and least.count == 15
    # default: max(30, ceil(3 P / n)) states, P = 32 columns and n = 3 joints: 32
    a, b = arm.base_parameters(), arm.base_parameters(seed=0, n_states=32)
    assert a.names == b.names
    np.testing.assert_array_equal(a.combination, b.combination)
    np.testing.assert_array_equal(a.values, b.values)


def test_base_parameters_arrays_are_read_only():
    bp = load_arm(GEARED).base_parameters()
    for arr in (bp.values, bp.independent, bp.combination):
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 1


@pytest.mark.parametrize("c, text", [(0.0441, "0.21^2"), (0.09, "0.3^2"), (0.25, "0.5^2"),
                                     (1.0, "1"), (2.0, "2"), (0.6, "0.6"), (0.5, "0.5"),
                                     (-0.0441, "-0.0441"), (1e-12, "1e-12"),
                                     (0.123456789, "0.123457"), (0.0, "0"),
                                     # 5 decimals are no short number; 2e-9 off 0.21 is
                                     # no square of 0.21 (1e-9 r: 2.1e-10)
                                     (0.12345**2, "0.0152399"), (0.210000002**2, "0.0441")])
def test_a_coefficient_is_a_short_number_squared_where_it_is_one(c, text):
    assert _coef_text(c) == text


def test_a_name_writes_each_term_with_its_sign_and_coefficient():
    terms = [("b", 1.0), ("c", -0.0441), ("d", -1.0), ("e", 0.6), ("f", 1.0 + 1e-12),
             ("g", -(1.0 - 2e-9))]
    assert _name("a", terms) == "a + b - c*0.21^2 - d + e*0.6 + f - g*1"
    assert _name("a", []) == "a"


# ------------------------------------------------------------------------------------------
# arm/base.py: the second round of survivors (issue 26): one base parameter, one reflected
# inertia, the documented order of the heads, link names with dots
# ------------------------------------------------------------------------------------------
_IN = ('<inertial><origin xyz="{c}"/><mass value="{m}"/><inertia ixx="{i}" iyy="{i}" '
       'izz="{i}" ixy="0" ixz="0" iyz="0"/></inertial>')
_LIMIT = '<limit lower="-3" upper="3" effort="10" velocity="1"/>'


def _planar_2r(upper: str = "upper.arm", fore: str = "fore.arm", rotor: str = "") -> str:
    """A 2R arm in the vertical x-z plane (joints about y, gravity -z): l1 = 0.5 m, link 1
    2 kg with its COM at (0.2, 0, 0.01), link 2 1.5 kg at (0.15, 0, -0.02), central
    inertias 0.03 and 0.02 kg m^2 about every axis; ``rotor``: a transmission's actuator."""
    return (f'<robot name="planar" xmlns:drake="http://drake.mit.edu"><link name="base"/>'
            f'<link name="{upper}">{_IN.format(c="0.2 0 0.01", m=2.0, i=0.03)}</link>'
            f'<link name="{fore}">{_IN.format(c="0.15 0 -0.02", m=1.5, i=0.02)}</link>'
            f'<joint name="shoulder" type="revolute"><parent link="base"/>'
            f'<child link="{upper}"/><axis xyz="0 1 0"/>{_LIMIT}</joint>'
            f'<joint name="elbow" type="revolute"><parent link="{upper}"/>'
            f'<child link="{fore}"/><origin xyz="0.5 0 0"/><axis xyz="0 1 0"/>{_LIMIT}'
            f'</joint>{rotor}</robot>')


def test_a_lone_slider_has_one_base_parameter_its_mass(tmp_path):
    """One vertical prismatic joint: tau = m (a + g), whatever the COM and the inertia."""
    path = tmp_path / "slider.urdf"
    path.write_text(f'<robot name="slider"><link name="base"/><link name="carriage">'
                    f'{_IN.format(c="0.1 0.2 0.3", m=3.0, i=0.05)}</link>'
                    f'<joint name="lift" type="prismatic"><parent link="base"/>'
                    f'<child link="carriage"/><axis xyz="0 0 1"/>{_LIMIT}</joint></robot>')
    arm = load_arm(path)
    bp = arm.base_parameters()
    assert bp.names == ("carriage.mass",) and bp.count == 1
    np.testing.assert_allclose(bp.values, [3.0], rtol=1e-12)
    q, v, a = random_states(arm, 7, seed=4)
    np.testing.assert_allclose(bp.regressor(q, v, a)[..., 0], a + 9.81, rtol=1e-12)
    np.testing.assert_allclose(arm.inverse_dynamics(q, v, a), 3.0 * (a + 9.81), rtol=1e-12)


def test_link_names_with_dots_keep_the_textbook_set_and_its_order(tmp_path):
    """Khalil and Dombre's six for a 2R arm in a vertical plane, heads in the documented
    order (inertias, first moments): YY1 + m2 l1^2, YY2, MX1 + m2 l1, MZ1, MX2, MZ2 about
    the joint frames (Steiner by hand), whatever dots the link names hold."""
    path = tmp_path / "planar.urdf"
    path.write_text(_planar_2r())
    arm = load_arm(path)
    bp = arm.base_parameters()
    assert bp.names == ("upper.arm.iyy + fore.arm.mass*0.5^2", "fore.arm.iyy",
                        "upper.arm.mx + fore.arm.mass*0.5", "upper.arm.mz", "fore.arm.mx",
                        "fore.arm.mz")
    yy1 = 0.03 + 2.0 * (0.2**2 + 0.01**2)
    yy2 = 0.02 + 1.5 * (0.15**2 + 0.02**2)
    np.testing.assert_allclose(bp.values, [yy1 + 1.5 * 0.25, yy2, 2.0 * 0.2 + 1.5 * 0.5,
                                           2.0 * 0.01, 1.5 * 0.15, -1.5 * 0.02], rtol=1e-12)
    q, v, a = random_states(arm, 9, seed=5)
    tau = arm.inverse_dynamics(q, v, a)
    np.testing.assert_allclose(np.einsum("kip,p->ki", bp.regressor(q, v, a), bp.values), tau,
                               rtol=1e-9, atol=1e-9 * np.abs(tau).max())


def test_one_reflected_inertia_is_one_more_column(tmp_path):
    """A rotor (1e-4 kg m^2, ratio 30: 0.09 kg m^2) on the elbow only: Drake's inverse
    dynamics gains 0.09 vdot_2 on the elbow's row, and so does the regressor's last column."""
    rotor = ('<transmission type="SimpleTransmission" name="t"><actuator name="m">'
             '<drake:rotor_inertia value="1e-4"/><drake:gear_ratio value="30"/></actuator>'
             '<joint name="elbow"/><mechanicalReduction>1</mechanicalReduction></transmission>')
    (tmp_path / "bare.urdf").write_text(_planar_2r("l1", "l2"))
    (tmp_path / "geared.urdf").write_text(_planar_2r("l1", "l2", rotor))
    bare, geared = load_arm(tmp_path / "bare.urdf"), load_arm(tmp_path / "geared.urdf")
    np.testing.assert_allclose(geared.reflected_inertia, [0.0, 0.09], rtol=1e-12)
    assert parameter_names(geared) == geared.standard_names() + ("elbow.reflected_inertia",)
    q, v, a = random_states(geared, 8, seed=6)
    tau = geared.inverse_dynamics(q, v, a)
    np.testing.assert_allclose(tau - bare.inverse_dynamics(q, v, a),
                               np.stack([0.0 * a[:, 1], 0.09 * a[:, 1]], axis=1),
                               atol=1e-12 * np.abs(tau).max())
    W = full_regressor(geared, q, v, a)
    assert W.shape == (8, 2, 21)
    np.testing.assert_array_equal(W[:, :, 20], a * [0.0, 1.0])
    pi = np.concatenate([geared.standard_parameters.ravel(), [0.09]])
    np.testing.assert_allclose(W @ pi, tau, rtol=1e-9, atol=1e-9 * np.abs(tau).max())
    bp = geared.base_parameters()
    assert bp.count == 7 == np.linalg.matrix_rank(W.reshape(-1, 21))
    np.testing.assert_allclose(np.einsum("kip,p->ki", bp.regressor(q, v, a), bp.values), tau,
                               rtol=1e-9, atol=1e-9 * np.abs(tau).max())


def test_scara_base_parameters_are_app_c_in_the_documented_order():
    """The SCARA's file (carriage, then three revolute joints about z): inertias about the
    axes first (a1 = ZZ1 + (m2 + m3) R1^2, ZZ2 + m3 R2^2, ZZ3), then the first moments, then
    the total mass the carriage lifts; each value by hand from the file's parameters."""
    arm = load_arm(default_sdf_path())
    bp = arm.base_parameters()
    assert bp.names == ("link1.izz + link2.mass*0.21^2 + link3.mass*0.21^2",
                        "link2.izz + link3.mass*0.21^2", "link3.izz",
                        "link2.mx - link3.mass*0.21", "link2.my", "link3.mx", "link3.my",
                        "carriage.mass + link1.mass + link2.mass + link3.mass")
    p = dict(zip(arm.standard_names(), arm.standard_parameters.ravel(), strict=True))
    m2, m3 = p["link2.mass"], p["link3.mass"]
    expected = [p["link1.izz"] + (m2 + m3) * 0.21**2, p["link2.izz"] + m3 * 0.21**2,
                p["link3.izz"], p["link2.mx"] - m3 * 0.21, p["link2.my"], p["link3.mx"],
                p["link3.my"], p["carriage.mass"] + p["link1.mass"] + m2 + m3]
    np.testing.assert_allclose(bp.values, expected, rtol=1e-12, atol=1e-15)
