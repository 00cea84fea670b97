"""Tests written for the surviving mutants of identification/model.py
(docs/mutation.md).

``parameters_from_bps`` inverts eq. 2.4 for a prior's masses and lengths; these tests
check it against the forward map (``ScaraParameters.bps``, eq. 2.4 written out), with a
prior whose R1 != R2 so that a3 and a4 weigh differently, the least-squares compromise
of m3 L3 against ``numpy.linalg.lstsq``, Tables 2.2 and K.4, and the refusals.
"""

from __future__ import annotations

import numpy as np
import pytest

from scara_drake import ScaraParameters
from scara_drake.identification.model import (
    BPS_NAMES,
    TABLE_2_2_SOLIDEDGE,
    TABLE_2_2_SPECTRA_FIT,
    TABLE_K4_OLD,
    as_bps,
    bps_mismatch,
    parameters_from_bps,
    prototype1_parameters,
    spectra_fit_parameters,
)

SOLVED = ("I1", "L2", "I2", "L3", "I3")
KEPT = ("m1", "L1", "m2", "m3", "R1", "R2", "R3", "m_carriage", "z_stroke")


def _prior() -> ScaraParameters:
    """Table K.4 "Old" with R1 = 0.20 m, R2 = 0.26 m (R1 != R2)."""
    return prototype1_parameters().replace(R1=0.20, R2=0.26)


def test_round_trip_recovers_the_solved_parameters_of_a_prior():
    p = _prior()
    # a different starting point for the solved fields: they must come from the bps
    start = p.replace(I1=0.3, L2=0.05, I2=0.2, L3=0.01, I3=0.1)
    got = parameters_from_bps(p.bps(), prior=start)
    for name in SOLVED:
        assert getattr(got, name) == pytest.approx(getattr(p, name), rel=1e-12), name
    for name in KEPT:
        assert getattr(got, name) == getattr(start, name), name
    np.testing.assert_array_equal(got.q_limit, start.q_limit)
    np.testing.assert_allclose(got.bps(), p.bps(), rtol=1e-13)
    np.testing.assert_allclose(bps_mismatch(p.bps(), got), 0.0, atol=1e-15)
    # a ScaraParameters as bps gives its own base parameters
    got2 = parameters_from_bps(p, prior=start)
    np.testing.assert_allclose(got2.bps(), p.bps(), rtol=1e-13)


def test_default_prior_is_the_nominal_robot():
    nom = ScaraParameters.nominal()
    got = parameters_from_bps(TABLE_2_2_SOLIDEDGE)
    for name in KEPT:
        assert getattr(got, name) == getattr(nom, name), name
    np.testing.assert_allclose(got.bps(), TABLE_2_2_SOLIDEDGE, rtol=1e-12)


def test_a3_a4_off_their_ratio_give_the_least_squares_m3_l3():
    # a3 = m3 L3 R1 and a4 = m3 L3 R2 cannot both hold: m3 L3 is the least-squares
    # solution of [R1; R2] x = [a3; a4], the rest exact
    p = _prior()
    bps = p.bps() + np.array([0.0, 0.0, 0.004, -0.002, 0.0, 0.0])
    got = parameters_from_bps(bps, prior=p)
    x, *_ = np.linalg.lstsq(np.array([[p.R1], [p.R2]]), bps[2:4], rcond=None)
    assert got.m3 * got.L3 == pytest.approx(float(x[0]), rel=1e-12)
    mis = bps_mismatch(bps, got)
    np.testing.assert_allclose(mis[[0, 1, 4, 5]], 0.0, atol=1e-15)
    np.testing.assert_allclose(mis[2:4], x[0] * np.array([p.R1, p.R2]) - bps[2:4],
                               rtol=1e-10)
    assert mis[2] * p.R1 + mis[3] * p.R2 == pytest.approx(0.0, abs=1e-15)
    assert abs(mis[2]) > 1e-3                        # params.bps() - bps, not zero


def test_a_non_positive_inertia_is_refused_by_name():
    p = _prior()
    a = p.bps()
    cases = (("I1", 0, p.I1 + 0.01, r"a1 > m1 L1\^2 \+ \(m2 \+ m3\) R1\^2"),
             ("I2", 4, p.I2 + 0.02, r"a5 > m2 L2\^2 \+ m3 R2\^2"),
             ("I3", 5, p.I3 + 0.03, r"a6 > m3 L3\^2"))
    for name, k, drop, needs in cases:
        bad = a.copy()
        bad[k] -= drop
        value = -(drop - getattr(p, name))
        text = f"{value:.4g}".replace("-", r"\-")
        with pytest.raises(ValueError, match=rf"^base parameters \[.*\] give {name} = "
                                             rf"{text} kg m\^2 with the prior's masses and "
                                             rf"lengths \({needs} is needed\)$"):
            parameters_from_bps(bad, prior=p)
    # the message shows the base parameters to 6 decimals
    nom = ScaraParameters.nominal()
    bad = [0.1, 0.1824564, 0.0138917, 0.0138917, 0.2310681, 0.0249837]
    i1 = 0.1 - nom.m1 * nom.L1 ** 2 - (nom.m2 + nom.m3) * nom.R1 ** 2
    assert -0.21 < i1 < -0.2
    with pytest.raises(ValueError, match=r"^base parameters \[0\.1, 0\.182456, 0\.013892, "
                                         r"0\.013892, 0\.231068, 0\.024984\] give I1 = "
                                         rf"\{i1:.4g} kg m\^2"):
        parameters_from_bps(bad)
    # exactly zero is refused too: m3 = 2, R1 = R2 = 1/4, a3 = a4 = 1/8 give m3 L3 = 1/2,
    # L3 = 1/4 and m3 L3^2 = 1/8 = a6 (all exact in binary)
    q = p.replace(m3=2.0, R1=0.25, R2=0.25)
    b = q.bps()
    b[2:4] = 0.125
    b[5] = 0.125
    with pytest.raises(ValueError, match=r"give I3 = 0 kg m\^2"):
        parameters_from_bps(b, prior=q)
    b[5] = 0.125 + 1e-9
    assert parameters_from_bps(b, prior=q).I3 == pytest.approx(1e-9, rel=1e-6)


def test_bad_base_parameters_and_prior_are_named():
    with pytest.raises(ValueError, match=r"^bps must be 6 numbers a1\.\.a6, got 'abc'$"):
        as_bps("abc")
    with pytest.raises(ValueError, match=r"^target must be 6 numbers a1\.\.a6, got"):
        as_bps([1.0, None, [2.0]], "target")
    with pytest.raises(ValueError, match=r"^bps must be 6 finite numbers a1\.\.a6, got "
                                         r"\[1\.0, 2\.0, 3\.0, 4\.0, 5\.0\]$"):
        as_bps([1, 2, 3, 4, 5])
    with pytest.raises(ValueError, match=r"^bps must be 6 finite numbers a1\.\.a6, got "
                                         r"\[1\.0, 2\.0, 3\.0, 4\.0, 5\.0, 6\.0\]$"):
        as_bps([[1, 2, 3], [4, 5, 6]])
    with pytest.raises(ValueError, match=r"^x must be 6 finite numbers a1\.\.a6, got "
                                         r"\[1\.0, 2\.0, 3\.0, 4\.0, 5\.0, nan\]$"):
        as_bps([1, 2, 3, 4, 5, np.nan], "x")
    a = as_bps([1, 2, 3, 4, 5, 6])
    assert a.dtype == np.float64 and a.tolist() == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    nom = ScaraParameters.nominal()
    np.testing.assert_array_equal(as_bps(nom), nom.bps())
    with pytest.raises(ValueError, match=r"^prior must be a ScaraParameters, got dict$"):
        parameters_from_bps(TABLE_2_2_SOLIDEDGE, prior={"m1": 5.0})


def test_tables_2_2_and_k4_and_their_robots():
    assert BPS_NAMES == ("a1", "a2", "a3", "a4", "a5", "a6")
    assert TABLE_2_2_SOLIDEDGE == (0.4052, 0.1830, 0.0139, 0.0139, 0.2317, 0.0250)
    assert TABLE_2_2_SPECTRA_FIT == (0.4428, 0.2011, 0.0110, 0.0110, 0.1789, 0.0250)
    assert TABLE_K4_OLD == {"m1": 5.14, "I1": 0.0589, "L1": 0.0901, "m2": 3.87,
                            "I2": 0.04233, "L2": 0.11, "m3": 2.356, "I3": 0.0516,
                            "L3": 0.0635}
    p = ScaraParameters.nominal().replace(m1=5.5, R3=0.3)
    fit = spectra_fit_parameters(prior=p)
    np.testing.assert_allclose(fit.bps(), TABLE_2_2_SPECTRA_FIT, rtol=1e-12)
    assert (fit.m1, fit.R3) == (5.5, 0.3)
    np.testing.assert_allclose(spectra_fit_parameters().bps(), TABLE_2_2_SPECTRA_FIT,
                               rtol=1e-12)
    old = prototype1_parameters(prior=ScaraParameters.nominal().replace(R2=0.3))
    assert old.inertial_vector().tolist() == [5.14, 0.0589, 0.0901, 3.87, 0.04233, 0.11,
                                              2.356, 0.0516, 0.0635]
    assert old.R2 == 0.3 and prototype1_parameters().R2 == ScaraParameters.nominal().R2
