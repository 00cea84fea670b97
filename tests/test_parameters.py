"""ScaraParameters: SDF reading, BPS against Table 2.2, perturbations, payload, validation."""

import dataclasses
import math

import numpy as np
import pytest

from scara_drake import INERTIAL_FIELDS, ScaraParameters

# Table 2.2, SolidEdge column.
TABLE_2_2_SOLIDEDGE = np.array([0.4052, 0.1830, 0.0139, 0.0139, 0.2317, 0.0250])
# Table K.4 "New" with the L1 misprint corrected (REPORT_NOTES).
TABLE_K4_NEW = dict(m1=5.039, I1=0.10176, L1=0.09152, m2=3.82, I2=0.09054, L2=0.112,
                    m3=2.1, I3=0.0229, L3=0.0315)


def test_nominal_reads_table_k4_from_sdf(nominal):
    for name, value in TABLE_K4_NEW.items():
        assert getattr(nominal, name) == pytest.approx(value, rel=1e-12), name
    assert nominal.R1 == pytest.approx(0.21)
    assert nominal.R2 == pytest.approx(0.21)
    assert nominal.R3 == pytest.approx(0.25)
    assert nominal.vertical_mass == pytest.approx(20.5, rel=1e-12)
    assert math.degrees(nominal.q_limit) == pytest.approx(320.0)
    assert nominal.z_stroke == pytest.approx(0.88)


def test_bps_matches_table_2_2_solidedge(nominal):
    a = nominal.bps()
    assert a.shape == (6,)
    np.testing.assert_allclose(a, TABLE_2_2_SOLIDEDGE, rtol=5e-3)
    # R1 = R2 makes a3 = a4 (section 2.3).
    assert a[2] == pytest.approx(a[3])


def test_bps_hand_values(nominal):
    # a2 = (m2 L2 + m3 R2) R1 by hand: (3.82*0.112 + 2.1*0.21)*0.21
    assert nominal.bps()[1] == pytest.approx((0.42784 + 0.441) * 0.21, rel=1e-12)
    # a6 = I3 + m3 L3^2
    assert nominal.bps()[5] == pytest.approx(0.0229 + 2.1 * 0.0315**2, rel=1e-12)


def test_perturbed_scales_in_documented_order(nominal):
    signs = np.array([1, -1, 1, -1, 1, -1, 1, -1, 1])
    p = nominal.perturbed(0.07, signs)
    for name, s in zip(INERTIAL_FIELDS, signs, strict=True):
        assert getattr(p, name) == pytest.approx(getattr(nominal, name) * (1 + 0.07 * s))
    assert (p.R1, p.R2, p.R3, p.m_carriage) == (nominal.R1, nominal.R2, nominal.R3,
                                                nominal.m_carriage)
    # interior points of the box are allowed
    q = nominal.perturbed(0.2, np.linspace(-1, 1, 9))
    assert q.m1 == pytest.approx(nominal.m1 * 0.8)


@pytest.mark.parametrize("signs, match", [
    (np.ones(8), "9 entries"),
    (np.ones((3, 3)), "9 entries"),
    ([np.nan] + [1] * 8, "finite"),
])
def test_perturbed_bad_signs(nominal, signs, match):
    with pytest.raises(ValueError, match=match):
        nominal.perturbed(0.07, signs)


def test_perturbed_nonpositive_mass_names_field(nominal):
    signs = -np.ones(9)
    with pytest.raises(ValueError, match="m1"):
        nominal.perturbed(1.0, signs)
    with pytest.raises(ValueError, match="fraction"):
        nominal.perturbed(-0.1, np.ones(9))


def test_with_payload_equations_g1_g3(nominal):
    mp, lp = 0.5, 0.25
    p = nominal.with_payload(mp, lp)
    assert p.m3 == pytest.approx(2.6)
    assert p.L3 == pytest.approx((2.1 * 0.0315 + 0.5 * 0.25) / 2.6)
    # Inertia about the wrist axis is additive (parallel-axis theorem):
    assert p.I3 + p.m3 * p.L3**2 == pytest.approx(nominal.I3 + 2.1 * 0.0315**2 + 0.5 * 0.25**2)
    assert p.vertical_mass == pytest.approx(21.0)
    # A payload on the wrist axis only adds mass.
    q = nominal.with_payload(0.3, 0.0)
    assert q.I3 + q.m3 * q.L3**2 == pytest.approx(nominal.I3 + nominal.m3 * nominal.L3**2)
    assert nominal.with_payload(0.0, 0.3) == nominal


def test_with_payload_validation(nominal):
    with pytest.raises(ValueError, match="payload mass"):
        nominal.with_payload(-0.1, 0.2)
    with pytest.raises(ValueError, match="distance"):
        nominal.with_payload(0.1, float("inf"))


@pytest.mark.parametrize("field, value, match", [
    ("m2", -3.82, "m2"),
    ("m_carriage", 0.0, "m_carriage"),
    ("I3", 0.0, "I3"),
    ("L1", float("nan"), "L1"),
    ("R1", -0.21, "R1"),
    ("R2", 0.0, "R2"),            # a link of zero length: rejected, not only negative ones
    ("z_stroke", 0.0, "z_stroke"),
    ("R3", -0.01, "R3 must be non-negative"),
    ("m1", "heavy", "m1"),
])
def test_invalid_fields_raise_naming_field(nominal, field, value, match):
    with pytest.raises(ValueError, match=match):
        nominal.replace(**{field: value})


def test_small_but_valid_values_are_accepted(nominal):
    """The checks reject non-positive masses and lengths, nothing else: a 0.5 kg link,
    an end-effector point on the wrist axis (R3 = 0) are physical."""
    assert nominal.replace(m3=0.5).m3 == 0.5
    assert nominal.replace(m_carriage=0.2).vertical_mass == pytest.approx(
        0.2 + nominal.m1 + nominal.m2 + nominal.m3)
    assert nominal.replace(R3=0.0).R3 == 0.0


def test_perturbed_edge_cases_name_the_value(nominal):
    # zero error is the model itself
    assert nominal.perturbed(0.0, np.ones(9)) == nominal
    with pytest.raises(ValueError, match="fraction must be a real number"):
        nominal.perturbed("seven percent", np.ones(9))
    # a -100 % mass is zero: perturbed names it before the constructor does
    signs = np.ones(9)
    signs[0] = -1.0
    with pytest.raises(ValueError, match=r"perturbed\(1.0, ...\) makes m1 = 0"):
        nominal.perturbed(1.0, signs)
    # an inertia driven negative is named too (I1 is the second field)
    signs = np.ones(9)
    signs[1] = -1.0
    with pytest.raises(ValueError, match=r"makes I1 = -0.0508"):
        nominal.perturbed(1.5, signs)


def test_with_payload_non_numbers_are_named(nominal):
    with pytest.raises(ValueError, match=r"payload mass must be a number \[kg\]"):
        nominal.with_payload("heavy", 0.2)
    with pytest.raises(ValueError, match=r"payload distance must be a number \[m\]"):
        nominal.with_payload(0.1, "far")


def test_as_dict_holds_every_field(nominal):
    d = nominal.as_dict()
    assert list(d) == [f.name for f in dataclasses.fields(ScaraParameters)]
    assert ScaraParameters(**d) == nominal


def test_replace_unknown_field(nominal):
    with pytest.raises(ValueError, match="unknown"):
        nominal.replace(mass=3.0)


def test_missing_sdf_path(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.sdf"):
        ScaraParameters.nominal(tmp_path / "nope.sdf")


def test_malformed_sdf(tmp_path):
    bad = tmp_path / "bad.sdf"
    bad.write_text("<sdf version='1.9'><model name='x'><link name='a'>")
    with pytest.raises(ValueError, match="bad.sdf"):
        ScaraParameters.nominal(bad)


def test_sdf_without_scara_links(tmp_path):
    other = tmp_path / "other.sdf"
    other.write_text(
        "<?xml version='1.0'?><sdf version='1.9'><model name='box'><link name='a'>"
        "<inertial><mass>1</mass></inertial></link></model></sdf>"
    )
    with pytest.raises(ValueError, match="lacks"):
        ScaraParameters.nominal(other)


def test_parameters_are_immutable_and_hashable(nominal):
    with pytest.raises(AttributeError):
        nominal.m1 = 3.0
    assert hash(nominal) == hash(ScaraParameters.nominal())


def _link3_com_moved(tmp_path, pose: str):
    from scara_drake import default_sdf_path

    text = default_sdf_path().read_text()
    old = "<pose>0.0315 0 0 0 0 0</pose>"
    assert text.count(old) == 1
    path = tmp_path / "moved_com.sdf"
    path.write_text(text.replace(old, f"<pose>{pose}</pose>"))
    return path


def test_a_centre_of_mass_behind_its_joint_is_read_with_its_sign(tmp_path):
    """Link 3's centre of mass 0.02 m behind the wrist axis (x = -0.02 in its frame, the
    link pointing along +x): L3 = -0.02, so the analytic M equals the file's. At q = 0 the
    elbow is at x = R1, the wrist at R1 - R2, the CoM at R1 - R2 + L3 (eq. 2.9), so
    M23 = I3 + m3 (p3 - elbow) . (p3 - wrist) = I3 + m3 L3 (L3 - R2); the distance |L3|
    gave I3 - 0.0080 instead of I3 + 0.0097."""
    from scara_drake.dynamics import mass_matrix

    p = ScaraParameters.nominal(_link3_com_moved(tmp_path, "-0.02 0 0 0 0 0"))
    assert p.L3 == pytest.approx(-0.02, abs=1e-15)
    M = mass_matrix([0.0, 0.0, 0.0], p)
    assert M[1, 2] == pytest.approx(0.0229 + 2.1 * -0.02 * (-0.02 - 0.21), rel=1e-12)


def test_a_centre_of_mass_off_the_link_line_is_refused(tmp_path):
    """Eqs. 2.4 / C.2 put each centre of mass on its link's line; 5 mm beside it would
    shift every cos term's phase: refused, naming the link."""
    with pytest.raises(ValueError, match="link3's centre of mass lies 0.005 m off"):
        ScaraParameters.nominal(_link3_com_moved(tmp_path, "0.0315 0.005 0 0 0 0"))
