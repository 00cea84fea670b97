"""Tests written for the survivors of identification/spectra.py's second mutation run
(docs/mutation.md), kept apart from tests/test_mutation_identification_spectra.py so that
writing them re-opened only those survivors.

The weighted fit of eq. 2.6 is checked against least squares written out by hand (weights
1 / sigma_i, covariance (X^T S^-2 X)^-1), its units against a scaled arm, the rank decision
against configurations 1e-4 rad apart (their equations differ by 1 - cos(q) ~ 5e-9), the
refusal's undetermined directions against null vectors of eq. 2.6 derived by hand, and
App. H's conversion against 10^(dB/20) e^(j deg pi/180).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake import ScaraParameters
from scara_drake.dynamics import mass_matrix
from scara_drake.identification.spectra import (
    REPORT_SPECTRA_CONFIGURATIONS,
    SpectrumMeasurement,
    fit_spectra,
    frf_from_magnitude_phase,
    inertia_from_frf,
)

PI = math.pi
F = np.geomspace(0.5, 20.0, 60)
P = ScaraParameters.nominal()
#: eq. 2.7's five configurations and a shoulder one with cos(q2 + q3) = -1 (rank 6)
SIX = dict(REPORT_SPECTRA_CONFIGURATIONS, J_F=("shoulder", (0.0, 0.0, PI)))
_JOINTS = ("shoulder", "elbow", "wrist")


def _frf(J, beta=0.0, f=F):
    w = 2 * np.pi * f
    return -(1 + beta * w ** 2) / (J * w ** 2) + 0j


def _row(joint, q):
    """eq. 2.6 by hand: the diagonal entry of M(q) is linear in a1..a6."""
    q2, q3 = q[1], q[2]
    if joint == "shoulder":
        return np.array([1, -2 * math.cos(q2), 2 * math.cos(q2 + q3), -2 * math.cos(q3), 1, 1])
    if joint == "elbow":
        return np.array([0, 0, 0, -2 * math.cos(q3), 1, 1])
    return np.array([0, 0, 0, 0, 0, 1.0])


def _wls(f, G, c=None, lo=1.0, hi=8.0, compliance=True):
    """inertia_from_frf by hand: (J, its standard error) of |G| w^2 = (1 + beta w^2) / J."""
    sel = (f >= lo) & (f <= hi)
    w = 2 * np.pi * f[sel]
    y = np.abs(G[sel]) * w ** 2
    cc = None if c is None else np.minimum(c[sel], 1 - 1e-9)
    wt = np.ones_like(y) if c is None else cc / (1 - cc)
    X = np.stack([np.ones_like(w), w ** 2], 1) if compliance else np.ones((w.size, 1))
    A = X.T @ (wt[:, None] * X)
    coef = np.linalg.solve(A, X.T @ (wt * y))
    r = y - X @ coef
    s2 = float(np.sum(wt * r * r)) / (w.size - X.shape[1])
    return 1 / coef[0], math.sqrt(s2 * np.linalg.inv(A)[0, 0]) / coef[0] ** 2


def _measurements(configs, p=P, scale=1.0, noise=(), beta=0.0, coherence=None):
    rng = np.random.default_rng(11)
    out = []
    for k, (name, (joint, q)) in enumerate(configs.items()):
        J = scale * mass_matrix(np.array(q), p.bps())[_JOINTS.index(joint),
                                                      _JOINTS.index(joint)]
        G = _frf(J, beta)
        if noise:
            G = G * (1 + noise[k] * rng.standard_normal(F.size))
        out.append(SpectrumMeasurement(joint, q, F, G, name=name, coherence=coherence))
    return out


def test_weights_and_standard_errors_are_those_of_the_inertias():
    # noise of 0.2 % .. 3 %: the inertias' errors differ 15-fold, so the weights matter
    noise = (0.002, 0.03, 0.004, 0.015, 0.008, 0.02)
    ms = _measurements(SIX, noise=noise)
    fit = fit_spectra(ms)
    sig = np.array([_wls(F, m.frf)[1] for m in ms])
    J = np.array([_wls(F, m.frf)[0] for m in ms])
    assert sig.max() / sig.min() > 5 and np.all(sig < 0.05 * J)
    X = np.stack([_row(m.joint, m.q) for m in ms])
    A = X.T @ (X / sig[:, None] ** 2)                      # X^T S^-2 X
    bps = np.linalg.solve(A, X.T @ (J / sig ** 2))
    cov = np.linalg.inv(A)
    assert fit.rank == 6 and fit.constraint is None
    np.testing.assert_allclose(fit.bps, bps, rtol=1e-7)
    np.testing.assert_allclose(fit.covariance, cov, rtol=1e-6, atol=1e-12 * abs(cov).max())
    np.testing.assert_allclose(fit.std, np.sqrt(np.diag(cov)), rtol=1e-6)
    assert np.all(fit.std < 0.05)                         # kg m^2: well below one
    np.testing.assert_allclose(fit.predicted, X @ bps, rtol=1e-7)


def test_fit_scales_with_the_arm():
    # every inertia 100-fold (another unit, or a heavier arm): a1..a6 and their errors too,
    # also for noise-free data, whose errors rest on the fit's floor alone
    for noise in ((), (0.01, 0.03, 0.02, 0.01, 0.05, 0.02)):
        small = fit_spectra(_measurements(SIX, noise=noise))
        big = fit_spectra(_measurements(SIX, scale=100.0, noise=noise))
        np.testing.assert_allclose(big.bps, 100 * small.bps, rtol=1e-9)
        np.testing.assert_allclose(big.std, 100 * small.std, rtol=1e-6)
        assert np.all(small.std > 0)
    np.testing.assert_allclose(fit_spectra(_measurements(SIX)).bps, P.bps(), rtol=1e-9)


def test_compliance_and_coherence_reach_every_inertia():
    # resonances above the band: |G| w^2 = (1 + beta w^2) / J, fitted by default
    ms = _measurements(SIX, beta=3e-5)
    np.testing.assert_allclose(fit_spectra(ms).bps, P.bps(), rtol=1e-8)
    rigid = fit_spectra(ms, compliance=False)
    for m, fi in zip(ms, rigid.inertias, strict=True):
        assert fi.inertia == pytest.approx(_wls(F, m.frf, compliance=False)[0], rel=1e-9)
        assert fi.compliance == 0.0
    assert np.max(np.abs(rigid.bps / P.bps() - 1)) > 0.01
    # the measurements' coherence weighs their points
    c = np.clip(np.linspace(0.2, 0.999, F.size) + 0.3 * np.sin(F), 0.05, 1.0)
    noisy = _measurements(SIX, noise=(0.02,) * 6, coherence=c)
    fit = fit_spectra(noisy)
    for m, fi in zip(noisy, fit.inertias, strict=True):
        J, std = _wls(F, m.frf, c)
        assert fi.inertia == pytest.approx(J, rel=1e-9) and fi.std == pytest.approx(std,
                                                                                   rel=1e-7)
        assert fi.inertia != pytest.approx(_wls(F, m.frf)[0], rel=1e-6)


def test_configurations_1e_4_rad_apart_do_not_separate_a3_from_a4():
    # J_F at q2 = 1e-4 instead of J_E's 0: its equation differs by 1 - cos(1e-4) = 5e-9,
    # within the rank tolerance, so a1 / a3 stay open and a3 = a4 is imposed
    near = _measurements(dict(REPORT_SPECTRA_CONFIGURATIONS,
                              J_F=("shoulder", (0.0, 1e-4, 0.0))))
    fit = fit_spectra(near)
    assert fit.rank == 5 and fit.constraint is not None
    assert fit.bps[2] == fit.bps[3]
    np.testing.assert_allclose(fit.bps, P.bps(), rtol=1e-8)
    # 3e-4 and 1e-3 rad apart (4.5e-8, 5e-7): separated, no constraint; the rank is that
    # of the design with every column scaled to one (a1's column is half a2's here)
    for d, rtol in ((3e-4, 1e-5), (1e-3, 1e-6)):
        far = fit_spectra(_measurements(dict(REPORT_SPECTRA_CONFIGURATIONS,
                                             J_F=("shoulder", (0.0, d, 0.0)))))
        assert far.rank == 6 and far.constraint is None
        np.testing.assert_allclose(far.bps, P.bps(), rtol=rtol)
    # without J_D, a shoulder row at q2 = 3e-4, q3 = pi next to J_E's separates a1 from a2
    # (4.5e-8): five equations for the five unknowns a3 = a4 leaves
    five = dict(REPORT_SPECTRA_CONFIGURATIONS, J_F=("shoulder", (0.0, 3e-4, PI)))
    del five["J_D"]
    fit5 = fit_spectra(_measurements(five))
    assert fit5.rank == 5 and fit5.constraint is not None
    np.testing.assert_allclose(fit5.bps, P.bps(), rtol=1e-5)


def _null_directions(message):
    text = message.split("undetermined: ")[1].split("). The")[0]
    out = []
    for combo in text.split("; "):
        parts = combo.split()
        v = np.zeros(6)
        for c, name in zip(parts[::2], parts[1::2], strict=True):
            v[int(name[1]) - 1] = float(c)
        out.append(v)
    return out


def test_a_shoulder_gap_is_named_with_its_null_direction():
    # J_D replaced by q = (0, 0, pi): both shoulder rows have cos q2 = 1, so a1 and a2 enter
    # as a1 - 2 a2 only: the direction a1 : a2 = 2 : 1, which a3 = a4 cannot close
    exact = dict(REPORT_SPECTRA_CONFIGURATIONS)
    del exact["J_D"]
    exact["J_F"] = ("shoulder", (0.0, 0.0, PI))
    # the same with one more shoulder row at q2 = 2.2e-4 (1 - cos = 2.4e-8): still open
    near = dict(exact, J_G=("shoulder", (0.0, 2.2e-4, PI)))
    for configs in (exact, near):
        ms = _measurements(configs)
        with pytest.raises(ValueError) as err:
            fit_spectra(ms)
        msg = str(err.value)
        assert msg.startswith("the measurements do not determine a1, a2 even with a3 R2 = "
                              "a4 R1 (design rank 5 of 6; undetermined: +1 a1 +0.5 a2)")
        (v,) = _null_directions(msg)
        np.testing.assert_allclose(v, [1, 0.5, 0, 0, 0, 0])
        X = np.stack([_row(m.joint, m.q) for m in ms])
        np.testing.assert_allclose(X @ v, 0.0, atol=1e-7)


def test_a_lone_wrist_measurement_leaves_a1_to_a5_open():
    # eq. 2.6: the wrist's row is (0, 0, 0, 0, 0, 1); with a3 = a4 imposed four directions
    # stay open (a1, a2, a3 = a4, a5); the refusal shows three of them, each normalised to
    # a largest coefficient of +1, each with a3 = a4 and a6 = 0, independent of each other
    ms = _measurements({"J_A": REPORT_SPECTRA_CONFIGURATIONS["J_A"]})
    with pytest.raises(ValueError) as err:
        fit_spectra(ms)
    msg = str(err.value)
    assert msg.startswith("the measurements do not determine a1, a2, a3, a4, a5 even with")
    assert "design rank 1 of 6" in msg
    dirs = _null_directions(msg)
    assert len(dirs) == 3
    for v in dirs:
        assert v[5] == 0.0 and np.max(np.abs(v)) == pytest.approx(1.0, abs=1e-3)
        assert v[2] == pytest.approx(v[3], abs=1e-3)
    assert np.linalg.matrix_rank(np.array(dirs), tol=1e-2) == 3


def test_band_fit_details():
    # three points with compliance: one degree of freedom, s^2 = r.r / 1
    rng = np.random.default_rng(3)
    f = np.array([2.0, 4.0, 7.0])
    G = _frf(0.2, 1e-5, f) * (1 + 0.03 * rng.standard_normal(3))
    fit = inertia_from_frf(f, G)
    J, std = _wls(f, G)
    assert fit.n_points == 3 and fit.inertia == pytest.approx(J, rel=1e-9)
    assert fit.std == pytest.approx(std, rel=1e-7) and fit.std > 0
    # a coherence of 0.3 throughout (weights 3/7 < 1) weighs every point alike
    G2 = _frf(0.2) * (1 + 0.05 * rng.standard_normal(F.size))
    assert inertia_from_frf(F, G2, coherence=np.full(F.size, 0.3)).inertia == \
        pytest.approx(inertia_from_frf(F, G2).inertia, rel=1e-12)
    # a rigid line below zero (|G| w^2 rising from a notch at 6.9 Hz) is refused, naming
    # the band to change
    f = np.r_[1.0, np.linspace(7.0, 8.0, 50)]
    u = (2 * np.pi * f) ** 2
    y = u - (2 * np.pi * 6.9) ** 2
    y[0] = y[1:].mean()
    with pytest.raises(ValueError, match=r"non-positive inertia; widen or lower band_hz$"):
        inertia_from_frf(f, y / u + 0j)
    # a slope of -3 is refused without the velocity hint
    w = 2 * np.pi * F
    with pytest.raises(ValueError, match=r"falls with -2 \(1/\(J s\^2\)\)$"):
        inertia_from_frf(F, 1 / w ** 3 + 0j)


def test_refusals_name_the_argument_and_its_first_bad_value():
    G = _frf(0.2)
    with pytest.raises(ValueError, match=r"^freqs_hz\[1\] must be a real number, got 'x'$"):
        inertia_from_frf(["1", "x", "3"], G[:3])
    with pytest.raises(ValueError, match=r"^coherence\[2\] must be a real number, got 'y'$"):
        inertia_from_frf(F[:3], G[:3], coherence=[0.5, 0.5, "y"])
    # the first value outside [0, 1], past a 0 and a 1 that are inside
    c = np.full(F.size, 0.5)
    c[1], c[2], c[9] = 0.0, 1.0, 1.25
    with pytest.raises(ValueError, match=r"got 1\.25$"):
        inertia_from_frf(F, G, coherence=c)
    fit = fit_spectra(_measurements(SIX))
    with pytest.raises(ValueError, match=r"^truth must be 6 finite numbers a1\.\.a6"):
        fit.relative_error([1.0, 2.0])
    with pytest.raises(ValueError, match=r"^magnitude_db and phase_deg must have the same "
                                         r"shape, got \(2,\) and \(3,\)$"):
        frf_from_magnitude_phase([0.0, 1.0], [0.0, 1.0, 2.0])


def test_app_h_conversion_of_the_firmware_columns():
    # 0 dB at +90 deg is +j; -20 dB at -180 deg is -0.1; also from a CSV row's text
    for mag, ph in (([0.0, -20.0, 6.0], [90.0, -180.0, -45.0]), (["0", "-20", "6"],
                                                                 ["90", "-180", "-45"])):
        G = frf_from_magnitude_phase(mag, ph)
        np.testing.assert_allclose(G, [1j, -0.1, 10 ** 0.3 * (1 - 1j) / math.sqrt(2)],
                                   atol=1e-12)


def test_measurement_forms():
    q = (0.0, 0.0, 0.0)
    assert SpectrumMeasurement("1", q, F, _frf(0.2)).joint == "shoulder"
    assert SpectrumMeasurement(" 3", q, F, _frf(0.2)).joint == "wrist"
    # two frequencies are enough for a measurement (its fit needs three in the band)
    two = SpectrumMeasurement("wrist", q, [1.0, 2.0], _frf(0.2, f=np.array([1.0, 2.0])))
    assert two.freqs_hz.tolist() == [1.0, 2.0]
    # integer frequencies, a real FRF and an integer coherence: stored as float / complex
    m = SpectrumMeasurement("wrist", q, [1, 2, 4, 8], [-1.0, -0.25, -0.0625, -0.015625],
                            coherence=[1, 1, 0, 1])
    assert m.freqs_hz.dtype == np.float64 and m.frf.dtype == np.complex128
    assert m.coherence.dtype == np.float64
    # the same from a CSV row's text
    t = SpectrumMeasurement("wrist", q, ["1", "2", "4"], ["-1", "-0.25", "-0.0625"],
                            coherence=["1", "0.5", "1"])
    assert t.freqs_hz.tolist() == [1.0, 2.0, 4.0] and t.frf[1] == -0.25
    assert t.coherence.tolist() == [1.0, 0.5, 1.0]
