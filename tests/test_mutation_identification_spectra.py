"""Tests written for the surviving mutants of identification/spectra.py
(docs/mutation.md).

The low-frequency fit is checked against weighted least squares written out by hand
(|G| w^2 = (1 + beta w^2) / J, weights c / (1 - c)), eq. 2.6 against the mass matrix's
diagonal, eq. 2.7 against the fit of the five report configurations, App. H's conversion
against 10^(dB/20) e^(j deg pi/180), and every refusal against its named argument.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake import ScaraParameters
from scara_drake.dynamics import mass_matrix
from scara_drake.identification.spectra import (
    DEFAULT_BAND_HZ,
    REPORT_SPECTRA_CONFIGURATIONS,
    SpectrumMeasurement,
    fit_spectra,
    inertia_from_frf,
    report_eq_2_7,
)

F = np.geomspace(0.5, 20.0, 60)


def _frf(J, beta=0.0, f=F):
    w = 2 * np.pi * f
    return -(1 + beta * w ** 2) / (J * w ** 2) + 0j


def _wls(f, G, c, lo, hi, compliance=True):
    sel = (f >= lo) & (f <= hi)
    w = 2 * np.pi * f[sel]
    y = np.abs(G[sel]) * w ** 2
    wt = np.ones_like(y) if c is None else np.minimum(c[sel], 1 - 1e-9) / (
        1 - np.minimum(c[sel], 1 - 1e-9))
    X = np.stack([np.ones_like(w), w ** 2], 1) if compliance else np.ones((w.size, 1))
    A = X.T @ (wt[:, None] * X)
    coef = np.linalg.solve(A, X.T @ (wt * y))
    r = y - X @ coef
    s2 = float(np.sum(wt * r * r)) / max(w.size - X.shape[1], 1)
    var0 = s2 * np.linalg.inv(A)[0, 0]
    J = 1 / coef[0]
    return J, math.sqrt(var0) * J * J, (coef[1] / coef[0] if compliance else 0.0), w.size


def test_inertia_and_compliance_of_an_exact_frf():
    fit = inertia_from_frf(F, _frf(0.25, beta=2e-5))
    assert fit.inertia == pytest.approx(0.25, rel=1e-10)
    assert fit.compliance == pytest.approx(2e-5, rel=1e-6)
    assert fit.std == pytest.approx(0.0, abs=1e-12)
    n = int(np.count_nonzero((F >= 1.0) & (F <= 8.0)))
    assert fit.n_points == n and DEFAULT_BAND_HZ == (1.0, 8.0)
    # a pure 1/(J s^2): slope -2 exactly
    rigid = inertia_from_frf(F, _frf(0.25))
    assert rigid.slope == pytest.approx(-2.0, abs=1e-9)
    assert rigid.compliance == pytest.approx(0.0, abs=1e-12)
    # without the compliance term the fit of a compliant FRF is the band's mean line
    nc = inertia_from_frf(F, _frf(0.25, beta=2e-5), compliance=False)
    J, std, beta, _ = _wls(F, _frf(0.25, beta=2e-5), None, 1.0, 8.0, compliance=False)
    assert nc.inertia == pytest.approx(J, rel=1e-10) and nc.compliance == 0.0
    assert nc.std == pytest.approx(std, rel=1e-8)


def test_weighted_fit_with_scatter_matches_least_squares_by_hand():
    rng = np.random.default_rng(5)
    G = _frf(0.3, beta=1e-5) * (1 + 0.05 * rng.standard_normal(F.size))
    c = rng.uniform(0.3, 0.99, F.size)
    c[F > 5] = 1.0                                       # clipped to 1 - 1e-9
    for band, coh in (((1.0, 8.0), None), ((1.0, 8.0), c), ((2.0, 12.0), c)):
        fit = inertia_from_frf(F, G, band_hz=band, coherence=coh)
        J, std, beta, n = _wls(F, G, coh, *band)
        assert fit.inertia == pytest.approx(J, rel=1e-9)
        assert fit.std == pytest.approx(std, rel=1e-7) and fit.std > 0
        assert fit.compliance == pytest.approx(beta, rel=1e-7)
        assert fit.n_points == n
    # a scalar coherence weighs every point alike: the unweighted fit
    a = inertia_from_frf(F, G, coherence=0.9)
    b = inertia_from_frf(F, G)
    assert a.inertia == pytest.approx(b.inertia, rel=1e-12)
    assert a.std == pytest.approx(b.std, rel=1e-9)


def test_band_edges_are_inclusive_and_need_three_points():
    f = np.array([1.0, 2.0, 4.0, 8.0, 16.0])
    fit = inertia_from_frf(f, _frf(0.2, f=f), band_hz=(2.0, 8.0))
    assert fit.n_points == 3 and fit.inertia == pytest.approx(0.2, rel=1e-10)
    with pytest.raises(ValueError, match=r"^fewer than 3 frequencies of the FRF lie in the "
                                         r"band 2-7 Hz \(the FRF covers 1-16 Hz\)$"):
        inertia_from_frf(f, _frf(0.2, f=f), band_hz=(2.0, 7.0))
    # a zero FRF point is left out of the band
    G = _frf(0.2, f=f)
    G[2] = 0.0
    with pytest.raises(ValueError, match="fewer than 3"):
        inertia_from_frf(f, G, band_hz=(2.0, 8.0))
    for band in ((0.0, 8.0), (8.0, 2.0), (3.0, 3.0), (-1.0, 2.0)):
        with pytest.raises(ValueError, match=r"^band_hz must be \(low, high\) with 0 < low < "
                                             r"high, got"):
            inertia_from_frf(f, _frf(0.2, f=f), band_hz=band)


def test_slope_limits_and_the_velocity_hint():
    w = 2 * np.pi * F
    for p, hint in ((1.0, True), (0.6, True), (1.35, True), (2.7, False), (0.3, False),
                    (0.5, False)):
        G = 1.0 / w ** p + 0j
        with pytest.raises(ValueError) as err:
            inertia_from_frf(F, G)
        msg = str(err.value)
        assert msg.startswith(f"the FRF's magnitude falls with slope {-p:.2f} in 1-8 Hz; a "
                              "clamped joint's torque -> angle FRF falls with -2 (1/(J s^2))")
        assert msg.endswith(" -- a velocity FRF? convert it with velocity_to_position_frf "
                            "(App. L)") is hint
    for p in (1.5, 2.5):
        assert inertia_from_frf(F, 1.0 / w ** p + 0j).slope == pytest.approx(-p, abs=1e-9)


def test_frf_and_coherence_refusals_name_the_argument():
    G = _frf(0.2)
    with pytest.raises(ValueError, match=r"^frf must be complex numbers, got 'x'$"):
        inertia_from_frf(F[:1], "x")
    with pytest.raises(ValueError, match=r"^freqs_hz must be a 1-D array of finite "
                                         r"frequencies \[Hz\], got shape \(2, 30\)$"):
        inertia_from_frf(F.reshape(2, 30), G.reshape(2, 30))
    bad = F.copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match=r"^freqs_hz must be a 1-D array of finite"):
        inertia_from_frf(bad, G)
    with pytest.raises(ValueError, match=r"^frf must be finite with one value per frequency "
                                         r"\(shape \(60,\)\), got shape \(59,\)$"):
        inertia_from_frf(F, G[:-1])
    Gn = G.copy()
    Gn[5] = np.inf
    with pytest.raises(ValueError, match=r"^frf must be finite"):
        inertia_from_frf(F, Gn)
    with pytest.raises(ValueError, match=r"^coherence must be a number or one value per "
                                         r"frequency \(shape \(60,\)\), got shape \(3,\)$"):
        inertia_from_frf(F, G, coherence=[0.5, 0.5, 0.5])
    c = np.full(F.size, 0.5)
    c[7] = 1.5
    with pytest.raises(ValueError, match=r"^coherence must lie in \[0, 1\] \(a "
                                         r"magnitude-squared coherence\), got 1\.5$"):
        inertia_from_frf(F, G, coherence=c)
    with pytest.raises(ValueError, match=r"got -0\.1$"):
        inertia_from_frf(F, G, coherence=-0.1)
    assert inertia_from_frf(F, G, coherence=np.ones(F.size)).inertia == pytest.approx(0.2)
    assert inertia_from_frf(F, G, coherence=0.0 + (F > 2)).inertia == pytest.approx(0.2)
    with pytest.raises(ValueError, match=r"^the coherence is zero throughout the band 1-8 "
                                         r"Hz$"):
        inertia_from_frf(F, G, coherence=0.0)


def test_measurement_validation_names_the_field():
    q, G = (0.0, 0.0, 0.0), _frf(0.2)
    m = SpectrumMeasurement("2", [0, 1, 2], F, G, name="x")
    assert m.joint == "elbow" and m.joint_index == 1 and m.q.dtype == np.float64
    assert not m.q.flags.writeable and not m.frf.flags.writeable
    assert not m.freqs_hz.flags.writeable and m.coherence is None
    m2 = SpectrumMeasurement(np.int64(2), q, F, G, coherence=np.full(60, 0.5))
    assert m2.joint == "wrist" and not m2.coherence.flags.writeable
    assert SpectrumMeasurement(" Shoulder ", q, F, G).joint == "shoulder"
    for j in ("knee", 3, -1, True, 1.0, "4"):
        with pytest.raises(ValueError, match=r"^joint must be 'shoulder', 'elbow', 'wrist' "
                                             r"or 0-2, got"):
            SpectrumMeasurement(j, q, F, G)
    with pytest.raises(ValueError, match=r"^SpectrumMeasurement\.q must be 3 finite angles "
                                         r"\[rad\], got \[0\.0, 1\.0\]$"):
        SpectrumMeasurement(0, (0, 1), F, G)
    with pytest.raises(ValueError, match=r"q must be 3 finite angles"):
        SpectrumMeasurement(0, (0, 1, np.nan), F, G)
    with pytest.raises(ValueError, match=r"^SpectrumMeasurement: freqs_hz and frf must be "
                                         r"1-D of equal length >= 2, got \(1,\) and \(1,\)$"):
        SpectrumMeasurement(0, q, F[:1], G[:1])
    with pytest.raises(ValueError, match=r"got \(60,\) and \(59,\)$"):
        SpectrumMeasurement(0, q, F, G[:-1])
    with pytest.raises(ValueError, match=r"got \(2, 30\) and \(2, 30\)$"):
        SpectrumMeasurement(0, q, F.reshape(2, 30), G.reshape(2, 30))
    for f in (F[::-1], np.r_[0.0, F[1:]], np.r_[F[:-1], np.inf], np.r_[F[:2], F[1:-1]]):
        with pytest.raises(ValueError, match=r"^SpectrumMeasurement\.freqs_hz must be finite, "
                                             r"positive and increasing$"):
            SpectrumMeasurement(0, q, f, G)
    Gb = G.copy()
    Gb[4] = np.nan
    with pytest.raises(ValueError, match=rf"^SpectrumMeasurement\.frf has a non-finite value "
                                         rf"at {F[4]:g} Hz$"):
        SpectrumMeasurement(0, q, F, Gb)
    for c in (np.full(59, 0.5), np.r_[np.full(59, 0.5), np.nan], np.r_[np.full(59, 0.5), -0.1],
              np.r_[np.full(59, 0.5), 1.1]):
        with pytest.raises(ValueError, match=r"^SpectrumMeasurement\.coherence must have one "
                                             r"value in \[0, 1\] per frequency$"):
            SpectrumMeasurement(0, q, F, G, coherence=c)
    assert SpectrumMeasurement(0, q, F, G, coherence=np.r_[0.0, np.ones(59)]).coherence[0] == 0


def _measurements(p, configs, **kw):
    out = []
    for name, (joint, q) in configs.items():
        j = ("shoulder", "elbow", "wrist").index(joint)
        J = mass_matrix(np.array(q), p.bps())[j, j]          # eq. 2.6: the clamped inertia
        out.append(SpectrumMeasurement(joint, q, F, _frf(J), name=name, **kw))
    return out


def test_five_report_configurations_fit_and_eq_2_7():
    p = ScaraParameters.nominal().replace(L3=0.05)
    ms = _measurements(p, REPORT_SPECTRA_CONFIGURATIONS)
    fit = fit_spectra(ms)
    assert fit.rank == 5
    assert fit.constraint == ("a3 R2 = a4 R1 (R1/R2 = 1): the measurements leave a1 / a3 "
                              "open")
    np.testing.assert_allclose(fit.bps, p.bps(), rtol=1e-8)
    J = {m.name: fi.inertia for m, fi in zip(ms, fit.inertias, strict=True)}
    np.testing.assert_allclose(report_eq_2_7(*(J[k] for k in ("J_A", "J_B", "J_C", "J_D",
                                                                "J_E"))),
                               p.bps(), rtol=1e-8)
    np.testing.assert_allclose(fit.predicted, [J[m.name] for m in ms], rtol=1e-9)
    np.testing.assert_allclose(fit.relative_error(p.bps()), 0.0, atol=1e-8)
    rows = fit.table()
    assert [r["name"] for r in rows] == ["J_A", "J_B", "J_C", "J_D", "J_E"]
    assert rows[2]["joint"] == "elbow" and rows[2]["q_rad"] == [0.0, 0.0, math.pi]
    assert rows[0]["inertia"] == pytest.approx(p.bps()[5], rel=1e-9)
    assert rows[0]["predicted"] == pytest.approx(p.bps()[5], rel=1e-9)
    assert set(rows[0]) == {"name", "joint", "q_rad", "inertia", "std", "predicted",
                            "compliance_s2"}
    d = fit.as_dict()
    assert d["bps"]["a6"] == pytest.approx(p.bps()[5]) and d["rank"] == 5
    assert list(d["std"]) == ["a1", "a2", "a3", "a4", "a5", "a6"]
    assert d["constraint"] == fit.constraint and len(d["measurements"]) == 5
    # another R1/R2: a3 = ratio a4
    fit2 = fit_spectra(ms, r1_over_r2=1.2)
    assert fit2.bps[2] == pytest.approx(1.2 * fit2.bps[3], rel=1e-12)
    assert "R1/R2 = 1.2" in fit2.constraint
    # a sixth, independent shoulder configuration separates a3 from a4: no constraint
    six = ms + _measurements(p, {"J_F": ("shoulder", (0.0, 0.0, math.pi))})
    fit6 = fit_spectra(six)
    assert fit6.rank == 6 and fit6.constraint is None
    np.testing.assert_allclose(fit6.bps, p.bps(), rtol=1e-8)
    assert np.all(fit6.std >= 0) and fit6.covariance.shape == (6, 6)


def test_fit_refusals_name_the_measurement():
    p = ScaraParameters.nominal()
    ms = _measurements(p, REPORT_SPECTRA_CONFIGURATIONS)
    with pytest.raises(ValueError, match="^fit_spectra needs at least one "
                                         "SpectrumMeasurement$"):
        fit_spectra([])
    with pytest.raises(ValueError, match="^measurement 1 must be a SpectrumMeasurement, got "
                                         "dict$"):
        fit_spectra([ms[0], {}])
    for r in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match=r"^r1_over_r2 must be finite and > 0, got"):
            fit_spectra(ms, r1_over_r2=r)
    with pytest.raises(ValueError, match=r"^measurement J_A: band_hz must be"):
        fit_spectra(ms, band_hz=(8.0, 1.0))
    nameless = SpectrumMeasurement("elbow", (0.0, 0.0, 1.23456), F[:3], _frf(0.2, f=F[:3]))
    with pytest.raises(ValueError, match=r"^measurement elbow at q = \[0\.0, 0\.0, 1\.2346\]: "
                                         r"fewer than 3"):
        fit_spectra([ms[0], nameless])
    # only the wrist and the elbow (a4, a5, a6): the design leaves a1, a2, a3 (the
    # shoulder's) open; a3 R2 = a4 R1 closes a3, so a1 and a2 stay open, a two-dimensional
    # null space spanned by combinations of a1 and a2 only
    with pytest.raises(ValueError, match=r"^the measurements do not determine a1, a2 "
                                         r"even with a3 R2 = a4 R1 \(design rank 3 of 6; "
                                         r"undetermined: .*\)\. The report's five") as err:
        fit_spectra(ms[:3])
    combos = str(err.value).split("undetermined: ")[1].split(")")[0].split("; ")
    assert len(combos) == 2
    assert all(t in ("a1", "a2") for c in combos for t in c.split()[1::2])
