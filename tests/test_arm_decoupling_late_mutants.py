"""Survivor tests for scara_drake/arm/decoupling.py written after its second mutmut run
(issue 26, docs/mutation.md "Killed by tests added after the last run"): kept apart from
tests/test_arm_decoupling_mutants.py so that adding them did not reset that file's verdicts.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_arm import PUMA, TWO_LINK
from test_arm_decoupling_mutants import GEARED, _lapack_frf, _margin

from scara_drake.arm import arm_worst_case_decoupling, load_arm
from scara_drake.arm.decoupling import arm_path_search, corner_signs, corner_signs_of


@pytest.fixture(scope="module")
def two_link():
    return load_arm(TWO_LINK)


def test_corner_signs_of_takes_indices_of_any_shape():
    S = corner_signs(5)
    np.testing.assert_array_equal(corner_signs_of(np.array([[0, 7], [31, 1]]), 5),
                                  S[[0, 7, 31, 1]])


@pytest.mark.parametrize("method", ["exact", "search"])
def test_a_geared_arms_worst_frf_is_lapacks(method):
    """The reflected rotor inertia (2 and 0.25 kg m^2) in M_hat of the reported FRF."""
    arm = load_arm(GEARED)
    q = np.array([0.3, -0.8, 0.5])
    r = arm_worst_case_decoupling(arm, 0.2, q, freq_hz=2.0, method=method)
    ref = _lapack_frf(arm, arm.perturbed(0.2, r.signs), q, 2.0)
    np.testing.assert_allclose(r.frf[0], ref, rtol=1e-6, atol=1e-9 * np.abs(ref).max())
    assert r.margin_db == pytest.approx(_margin(ref).min(), abs=1e-6)


def test_path_search_defaults_extra_corners_and_state_names(two_link):
    qs = np.array([[0.4, 1.1], [-0.3, 0.2]])
    idx, m = arm_path_search(two_link, 0.07, qs, restarts=1)
    idx0, m0 = arm_path_search(two_link, 0.07, qs, restarts=1, seed=0)       # seed 0
    np.testing.assert_array_equal(idx, idx0)
    np.testing.assert_array_equal(m, m0)
    missing = sorted(set(range(64)) - set(idx.tolist()))[:2]
    assert len(missing) == 2                          # corners this search never reached
    for extra in (missing, np.array(missing).reshape(2, 1)):
        more, _ = arm_path_search(two_link, 0.07, qs, restarts=1, extra=extra)
        assert set(more.tolist()) == set(idx.tolist()) | set(missing)
    with pytest.raises(ValueError, match=r"^qs must be finite, got "):
        arm_path_search(two_link, 0.07, [[0.0, np.nan]])
    with pytest.raises(ValueError, match=r"^qs must have shape \(2,\) or \(N, 2\), got "):
        arm_path_search(two_link, 0.07, np.zeros((1, 3)))


def test_path_search_takes_62_parameters():
    """62 signs fit an int64 index (tests/test_arm_decoupling_mutants.py: 63 do not)."""
    puma = load_arm(PUMA)
    arm = puma.with_uncertain_parameters(puma.parameter_choices()[:62])
    idx, m = arm_path_search(arm, 0.01, np.zeros((1, 6)), restarts=0)
    assert idx.size > 62 and np.all(np.isfinite(m))
    assert corner_signs_of(idx[-1:], 62).shape == (1, 62)


def test_dotted_link_names_get_their_own_corners(tmp_path):
    """Links named 'upper.arm' and 'fore.arm' (tests/test_arm_mutants.py's 2R arm): each
    parameter is its link's ('fore.arm.mass' is fore.arm's), every corner LAPACK's."""
    from test_arm_mutants import _planar_2r
    path = tmp_path / "planar.urdf"
    path.write_text(_planar_2r())
    arm = load_arm(path)
    assert arm.uncertain_parameters[0] == "upper.arm.mass"
    q = np.array([0.4, 1.1])
    r = arm_worst_case_decoupling(arm, 0.1, q, freq_hz=1.0)
    S = corner_signs(6)
    for k in (1, 8, 22, 50, 63):
        ref = _margin(_lapack_frf(arm, arm.perturbed(0.1, S[k]), q, 1.0)).min()
        assert r.all_margins_db[k] == pytest.approx(ref, abs=1e-6)


def test_a_cartesian_arm_is_decoupled_at_every_corner_quietly(tmp_path):
    """Two orthogonal horizontal sliders (x, then y; gravity -z): M = diag(m1 + m2, m2)
    whatever the parameters, so G = -M^-1 M_hat / w^2 is diagonal at every corner and
    every ratio |G_ii| / 0 is +inf dB, without a divide-by-zero warning for the user."""
    import warnings

    from test_arm_mutants import _IN, _LIMIT
    links = "".join(f'<link name="{n}">{_IN.format(c=c, m=m, i=0.01)}</link>'
                    for n, c, m in (("cx", "0.1 0.2 0.05", 3.0), ("cy", "-0.1 0.1 0.2", 1.0)))
    joints = "".join(f'<joint name="{j}" type="prismatic"><parent link="{p}"/>'
                     f'<child link="{c}"/><axis xyz="{a}"/>{_LIMIT}</joint>'
                     for j, p, c, a in (("jx", "base", "cx", "1 0 0"),
                                        ("jy", "cx", "cy", "0 1 0")))
    path = tmp_path / "cartesian.urdf"
    path.write_text(f'<robot name="xy"><link name="base"/>{links}{joints}</robot>')
    arm = load_arm(path)
    np.testing.assert_array_equal(arm.mass_matrix([0.1, -0.2]), np.diag([4.0, 1.0]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = arm_worst_case_decoupling(arm, 0.2, [0.1, -0.2])
    assert r.margin_db == np.inf and np.all(r.all_margins_db == np.inf)
    np.testing.assert_array_equal(r.per_input_margin_db, [np.inf, np.inf])


def test_auto_enumerates_up_to_the_limit_and_names_a_foreign_model(two_link, monkeypatch):
    """'auto' is exact at P == MAX_EXACT_PARAMETERS (the limit lowered to the two-link arm's
    6 parameters, as tests/test_arm_search.py raises it) and searches one above it."""
    import scara_drake.arm.decoupling as decoupling
    monkeypatch.setattr(decoupling, "MAX_EXACT_PARAMETERS", 6)
    assert arm_worst_case_decoupling(two_link, 0.07, [0.4, 1.1]).method == "exact"
    seven = two_link.with_uncertain_parameters(list(two_link.uncertain_parameters)
                                               + ["forearm.mx"])
    assert arm_worst_case_decoupling(seven, 0.07, [0.4, 1.1]).method == "search"
    with pytest.raises(ValueError, match=r"^model must be the same arm \(from arm.perturbed / "
                                         r"with_payload / with_uncertain_parameters\), not "
                                         r"another file's$"):
        arm_worst_case_decoupling(two_link, 0.07, [0.4, 1.1], model=load_arm(TWO_LINK))


@pytest.mark.parametrize("method", ["exact", "search"])
def test_a_model_that_is_no_body_at_a_corner_is_refused(two_link, method):
    """forearm.mx scaled by 1.9 at the +1 corner puts the forearm's COM at 0.285 m: central
    Iyy = 0.06375 - 1.5 0.285^2 < 0 (tests/test_arm_model_mutants.py); forearm.iyy scaled
    by 0.1 at the -1 corner: central Iyy = 0.006375 - 1.5 0.15^2 < 0. Both extremes are
    checked, whichever breaks."""
    for name, sign in (("forearm.mx", 1.0), ("forearm.iyy", -1.0)):
        arm = two_link.with_uncertain_parameters([name])
        arm.perturbed(0.9, [-sign])                     # the other extreme is a body
        with pytest.raises(ValueError, match=r"^perturbed\(0.9, ...\) makes link 'forearm''s "
                                             r"central inertia not positive definite"):
            arm_worst_case_decoupling(arm, 0.9, [0.4, 1.1], method=method)
    # at 0.4 the -1 corner is still a body (0.6 0.06375 - 0.03375 > 0): accepted
    arm = two_link.with_uncertain_parameters(["forearm.iyy"])
    assert np.isfinite(arm_worst_case_decoupling(arm, 0.4, [0.4, 1.1], method=method).margin_db)


def test_the_search_records_its_q_and_defaults_to_seed_0(two_link):
    r = arm_worst_case_decoupling(two_link, 0.07, [0.4, 1.1], method="search", restarts=2)
    r0 = arm_worst_case_decoupling(two_link, 0.07, [0.4, 1.1], method="search", restarts=2,
                                   seed=0)
    np.testing.assert_array_equal(r.evaluated_signs, r0.evaluated_signs)
    np.testing.assert_array_equal(r.q, [0.4, 1.1])
