"""analysis.decoupled_frf / coupled_frf / worst_case_decoupling with Arms (issue 23).

Yardsticks: the planar two-link arm's closed form (Spong et al. 2006, sec. 7.4.2; M and the
gravity load g(q), its Jacobian by hand), Drake's own linearisation of plant +
InverseDynamics (tests/test_arm.py), brute force over the corners of a four-link arm, and
the SCARA's own route (ScaraParameters) for the same SCARA read as an Arm.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_arm import (
    FOUR_LINK,
    L1,
    LC1,
    LC2,
    M1,
    M2,
    PUMA,
    TWO_LINK,
    G,
    _brute_margins,
    _drake_decoupled_frf,
    _two_link_closed_form,
)

from scara_drake.analysis import decoupling as dec
from scara_drake.arm import ArmWorstCase, load_arm
from scara_drake.parameters import REVOLUTE_JOINTS, ScaraParameters, default_sdf_path


@pytest.fixture(scope="module")
def two_link():
    return load_arm(TWO_LINK)


def _two_link_dg(q):
    """d g / d q of the closed form's gravity load (by hand)."""
    s1, s12 = math.sin(q[0]), math.sin(q[0] + q[1])
    a = (M1 * LC1 + M2 * L1) * G
    b = M2 * LC2 * G
    return np.array([[-a * s1 - b * s12, -b * s12], [-b * s12, -b * s12]])


def test_coupled_frf_is_the_closed_form_with_gravity_stiffness(two_link):
    q, f = np.array([0.4, 0.9]), np.array([0.5, 10.0, 50.0])
    G_arm = dec.coupled_frf(q, f, params=two_link)
    M, _ = _two_link_closed_form(q, np.zeros(2), np.zeros(2))
    for k, fk in enumerate(f):
        ref = np.linalg.inv(-(2 * math.pi * fk) ** 2 * M + _two_link_dg(q))
        np.testing.assert_allclose(G_arm[k], ref, rtol=1e-9, atol=1e-12 * abs(ref).max())
    # at 0.5 Hz gravity's stiffness is a visible share of the response
    no_g = np.linalg.inv(-(2 * math.pi * 0.5) ** 2 * M)
    assert np.max(np.abs(G_arm[0] - no_g)) > 0.01 * np.max(np.abs(no_g))


def test_decoupled_frf_perfect_model_is_one_over_s_squared(two_link):
    f = np.array([1.0, 10.0])
    G_arm = dec.decoupled_frf([0.4, 0.9], f, plant_params=two_link)
    for k, fk in enumerate(f):
        np.testing.assert_allclose(G_arm[k], -np.eye(2) / (2 * math.pi * fk) ** 2,
                                   rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("path, q", [(TWO_LINK, [0.4, 0.9]),
                                     (PUMA, [0.0, 0.8, 3.0, 0.1, 0.7, 0.0])])
def test_decoupled_frf_is_drakes_linearisation(path, q):
    arm = load_arm(path)
    model = arm.perturbed(0.07, np.resize([1.0, -1.0, -1.0], len(arm.uncertain_parameters)))
    G_arm = dec.decoupled_frf(q, [10.0], plant_params=arm, model_params=model)[0]
    ref = _drake_decoupled_frf(path, model, np.array(q), 10.0)
    assert np.max(np.abs(G_arm - ref)) <= 1e-11 * np.max(np.abs(ref))


def test_worst_case_with_an_arm_equals_brute_force_on_four_links():
    arm = load_arm(FOUR_LINK)
    names = [n for n in arm.uncertain_parameters if not n.startswith("slider.")]
    arm = arm.with_uncertain_parameters(names[:8] + ["arm2.ixz", "hand.my"])
    q = np.array([0.1, 0.5, 0.7, -0.4])
    res = dec.worst_case_decoupling(0.1, q, freq_hz=10.0, params=arm, executor="serial")
    assert isinstance(res, ArmWorstCase) and res.n_corners == 1024
    brute = _brute_margins(arm, 0.1, q, 10.0)
    assert res.margin_db == pytest.approx(brute.min(), abs=1e-7)
    np.testing.assert_allclose(res.all_margins_db, brute, atol=1e-7)


def test_scara_as_an_arm_gives_the_scara_routes_numbers():
    scara = load_arm(default_sdf_path(), joints=REVOLUTE_JOINTS)
    q = [0.0, math.pi / 2, 0.0]
    ours = dec.worst_case_decoupling(0.07, q, params=scara)
    theirs = dec.worst_case_decoupling(0.07, q, check_interior=False)
    assert ours.margin_db == pytest.approx(theirs.margin_db, abs=1e-9)
    G_arm = dec.coupled_frf(q, [10.0], params=scara)
    G_ref = dec.coupled_frf(q, [10.0], params=ScaraParameters.nominal())
    np.testing.assert_allclose(G_arm, G_ref, rtol=1e-9, atol=1e-12 * np.abs(G_ref).max())


def test_arm_analysis_inputs_are_checked(two_link):
    with pytest.raises(ValueError, match="needs Arms"):
        dec.decoupled_frf([0.1, 0.2], [10.0], plant_params=two_link,
                          model_params=ScaraParameters.nominal())
    with pytest.raises(ValueError, match="flexible"):
        dec.coupled_frf([0.1, 0.2], [10.0], params=two_link, flexible=True)
    with pytest.raises(ValueError, match="input_joint"):
        dec.worst_case_decoupling(0.07, [0.1, 0.2], params=two_link, input_joint=0)
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        dec.coupled_frf([0.1, 0.2, 0.3], [10.0], params=two_link)
    with pytest.raises(ValueError, match="freqs_hz"):
        dec.decoupled_frf([0.1, 0.2], [-1.0], plant_params=two_link)
