"""Independent reference for the base-parameter identification (section 2.3, eqs. 2.3-2.5).

The torques come from a model written here: M(q) from the link Jacobians of eq. 2.9
(M = sum m J_v^T J_v + I J_w^T J_w) and h from its Christoffel symbols, dM/dq by complex
step (exact to round-off), straight from m, I, L, R1, R2; and, for Table 2.2's spectra fit
column (base parameters only), M and h in base-parameter form (C.2)/(C.3) with REPORT_NOTES'
corrections (h3's factor a3). The library's least squares must recover the parameters
they were made with: noise-free to the accuracy of its numerical derivatives, with seeded
noise within the standard errors it reports.
"""

import math

import numpy as np
import pytest

from scara_drake.dynamics import regressor
from scara_drake.identification import (
    ExcitationLimits,
    estimate_base_parameters,
    excitation_trajectory,
)

T = 1e-3
ENCODER = 2 * math.pi / 4e6                      # rad per count


def _mass_matrix(q, m, inertia, L, R1, R2):
    """M(q) from the link Jacobians of eq. 2.9; complex q allowed (complex step)."""
    t1, t12, t123 = q[0], q[0] + q[1], q[0] + q[1] + q[2]
    s, c = np.sin, np.cos
    z = 0 * t1
    J = [np.array([[-L[0] * s(t1), z, z], [L[0] * c(t1), z, z]]),
         np.array([[-R1 * s(t1) + L[1] * s(t12), L[1] * s(t12), z],
                   [R1 * c(t1) - L[1] * c(t12), -L[1] * c(t12), z]]),
         np.array([[-R1 * s(t1) + R2 * s(t12) - L[2] * s(t123), R2 * s(t12) - L[2] * s(t123),
                    -L[2] * s(t123)],
                   [R1 * c(t1) - R2 * c(t12) + L[2] * c(t123), -R2 * c(t12) + L[2] * c(t123),
                    L[2] * c(t123)]])]
    W = [np.array([[1.0, 0, 0]]), np.array([[1.0, 1, 0]]), np.array([[1.0, 1, 1]])]
    return sum(mi * Ji.T @ Ji + Ii * Wi.T @ Wi
               for mi, Ii, Ji, Wi in zip(m, inertia, J, W, strict=True))


def _torque_physical(q, v, d, phys):
    """tau = M qdd + h, h_i = sum_jk (dM_ij/dq_k - dM_jk/dq_i / 2) v_j v_k."""
    dM = []
    for k in range(3):
        e = np.zeros(3, complex)
        e[k] = 1e-30j
        dM.append(_mass_matrix(q + e, *phys).imag / 1e-30)
    M = _mass_matrix(q, *phys).real
    h = [sum((dM[k][i, j] - 0.5 * dM[i][j, k]) * v[j] * v[k]
             for j in range(3) for k in range(3)) for i in range(3)]
    return M @ d + np.array(h)


def _torque_bps(q, v, d, a):
    """(C.2) and the corrected (C.3) of REPORT_NOTES, in the base parameters a1..a6."""
    a1, a2, a3, a4, a5, a6 = a
    c2, c3, c23 = math.cos(q[1]), math.cos(q[2]), math.cos(q[1] + q[2])
    s2, s3, s23 = math.sin(q[1]), math.sin(q[2]), math.sin(q[1] + q[2])
    M = np.array([
        [a1 + a5 + a6 - 2 * a2 * c2 + 2 * a3 * c23 - 2 * a4 * c3,
         a5 + a6 - a2 * c2 + a3 * c23 - 2 * a4 * c3, a6 + a3 * c23 - a4 * c3],
        [0.0, a5 + a6 - 2 * a4 * c3, a6 - a4 * c3],
        [0.0, 0.0, a6]])
    M = np.triu(M) + np.triu(M, 1).T
    v1, v2, v3 = v
    h = np.array([
        a2 * s2 * (v2**2 + 2 * v1 * v2)
        - a3 * s23 * (v2**2 + v3**2 + 2 * v1 * v2 + 2 * v1 * v3 + 2 * v2 * v3)
        + a4 * s3 * (v3**2 + 2 * v1 * v3 + 2 * v2 * v3),
        -a2 * s2 * v1**2 + a3 * s23 * v1**2 + a4 * s3 * (v3**2 + 2 * v1 * v3 + 2 * v2 * v3),
        a3 * s23 * v1**2 - a4 * s3 * (v1**2 + v2**2 + 2 * v1 * v2)])
    return M @ d + h


def _bps(m, inertia, L, R1, R2):
    """Eq. 2.4."""
    return np.array([inertia[0] + m[0] * L[0]**2 + (m[1] + m[2]) * R1**2,
                     (m[1] * L[1] + m[2] * R2) * R1, m[2] * L[2] * R1, m[2] * L[2] * R2,
                     inertia[1] + m[1] * L[1]**2 + m[2] * R2**2, inertia[2] + m[2] * L[2]**2])


#: Table K.4 "New" (Table 2.2's SolidEdge column, L1 = 0.09152), and an off-table arm with
#: R1 != R2 and a centre of mass behind its joint
K4_NEW = ([5.039, 3.82, 2.1], [0.10176, 0.09054, 0.0229], [0.09152, 0.112, 0.0315], 0.21, 0.21)
OFF_TABLE = ([4.0, 3.0, 1.5], [0.2, 0.05, 0.03], [0.12, -0.05, 0.08], 0.30, 0.18)
SPECTRA_FIT = np.array([0.4428, 0.2011, 0.0110, 0.0110, 0.1789, 0.0250])


def _motion(t):
    """Three sines per joint, 0.1-0.5 Hz, NOT at rest at either end (the filter's edges
    matter), with exact derivatives."""
    amp = np.array([[1.2, 0.5, 0.3], [1.5, 0.4, 0.2], [1.0, 0.6, 0.4]])
    w = 2 * np.pi * np.array([[0.1, 0.3, 0.5], [0.2, 0.4, 0.5], [0.1, 0.2, 0.3]])
    ph = np.array([[0.0, 1.0, 2.0], [0.5, 1.5, 2.5], [1.0, 2.0, 3.0]])
    arg = w[None] * t[:, None, None] + ph[None]
    return (np.sum(amp * np.sin(arg), axis=2), np.sum(amp * w * np.cos(arg), axis=2),
            -np.sum(amp * w**2 * np.sin(arg), axis=2))


@pytest.fixture(scope="module")
def run():
    t = np.arange(0.0, 10.0, T)
    q, qd, qdd = _motion(t)
    states = list(zip(q, qd, qdd, strict=True))
    taus = {"K4_NEW": np.array([_torque_physical(*s, K4_NEW) for s in states]),
            "OFF_TABLE": np.array([_torque_physical(*s, OFF_TABLE) for s in states]),
            "SPECTRA_FIT": np.array([_torque_bps(*s, SPECTRA_FIT) for s in states])}
    truth = {"K4_NEW": _bps(*K4_NEW), "OFF_TABLE": _bps(*OFF_TABLE),
             "SPECTRA_FIT": SPECTRA_FIT}
    return t, q, qd, qdd, taus, truth


def test_regressor_against_the_jacobian_model_and_corrected_c3(run):
    """Y(q, qd, qdd) a = the physical model's torque (R1 != R2) and (C.2)/(C.3)'s, at random
    states and along the run; both round-off (1e-13 of torques of order 10 N m)."""
    rng = np.random.default_rng(8)
    for phys in (K4_NEW, OFF_TABLE):
        a = _bps(*phys)
        for _ in range(25):
            q, v, d = rng.uniform(-5, 5, 3), rng.uniform(-6, 6, 3), rng.uniform(-20, 20, 3)
            want = _torque_physical(q, v, d, phys)
            np.testing.assert_allclose(regressor(q, v, d) @ a, want, rtol=0, atol=1e-12)
            np.testing.assert_allclose(regressor(q[None], v[None], d[None])[0] @ a, want,
                                       rtol=0, atol=1e-12)
            np.testing.assert_allclose(_torque_bps(q, v, d, a), want, rtol=0, atol=1e-12)
    t, q, qd, qdd, taus, truth = run
    Y = regressor(q, qd, qdd)
    for name, tau in taus.items():
        np.testing.assert_allclose(Y @ truth[name], tau, rtol=0, atol=1e-12, err_msg=name)


def test_noise_free_fit_recovers_the_parameters(run):
    """Noise-free: the fit is as exact as its central differences, which err by
    (w T)^2 / 6 per differentiation, 3e-6 on qdd at 0.5 Hz: 3e-5 relative on every a_i
    (the smallest, a3 and a4, are 1/30 of a1). Before the default trim covered the filter's
    start-up (3 / fc = 0.15 s, now 0.287 s), this run's a3 came out 3.3e-4 off."""
    t, q, _, _, taus, truth = run
    for name, tau in taus.items():
        est = estimate_base_parameters(t, q, tau)
        np.testing.assert_allclose(est.bps, truth[name], rtol=3e-5, err_msg=name)
        assert est.condition_number < 5.0


def test_encoder_quantisation_alone_stays_within_the_standard_errors(run):
    """Exact torques, q quantised to the encoder's 1.57e-6 rad: the errors stay within two
    of the standard errors the fit reports (before the trim fix: 2.2-3.1 on a3..a6)."""
    t, q, _, _, taus, truth = run
    qm = np.round(q / ENCODER) * ENCODER
    for name in ("K4_NEW", "OFF_TABLE"):
        est = estimate_base_parameters(t, qm, taus[name])
        z = (est.bps - truth[name]) / est.std
        assert np.all(np.abs(z) < 2.0), (name, z)


def test_noisy_fits_are_covered_by_their_standard_errors(run):
    """Seeded torque noise (0.05 N m, different per joint) plus quantised encoders over 200
    seeds: the 1200 normalised errors have a mean square near 1 and about 95 % lie within
    1.96. A chi-square mean of 1200 draws scatters by 0.04 (more: the six are correlated);
    measured 1.049 and 94.3 % (seeds 200-399: 1.048, 94.7 %; 400-599: 1.076, 94.2 %). With
    the Bartlett window the correlation factor had until 2026-12-25 (9 % low on the filtered
    noise, test below) the 6000 draws of seeds 5000-5999 gave 1.110 and 94.0 %."""
    t, q, _, _, taus, truth = run
    qm = np.round(q / ENCODER) * ENCODER
    z = []
    for seed in range(200):
        r = np.random.default_rng(seed)
        noisy = taus["OFF_TABLE"] + np.array([0.05, 0.03, 0.01]) * r.standard_normal(
            taus["OFF_TABLE"].shape)
        est = estimate_base_parameters(t, qm, noisy)
        z.append((est.bps - truth["OFF_TABLE"]) / est.std)
    z = np.array(z)
    assert 0.9 < float(np.mean(z**2)) < 1.1, np.mean(z**2)
    assert 0.93 <= np.mean(np.abs(z) < 1.96) <= 0.97


def test_correlation_factor_of_the_filtered_noise_is_the_filters_own():
    """The standard errors inflate each joint's residual variance by 2 pi S(0) / var of the
    filtered residual. For white noise through the default zero-phase Butterworth (20 Hz,
    order 4, run both ways: |H|^4) at 1 kHz that is 1 / mean |H|^4 over the band, here from
    scipy's frequency response on 2e5 points (analytically (fs / 2) / (fc (7 / 8) (pi / 8)
    / sin(pi / 8)) = 27.84). Averaged over 100 seeded 9400-sample records the estimate must
    be within 4 %: it is 27.2 (2 % low, the Parzen window's second-order bias); Bartlett's
    1 - k / (L + 1), first order in 1 / L, gave 25.4 (9 % low)."""
    import scipy.signal

    from scara_drake.identification._filters import _correlation_factor

    fs, fc = 1000.0, 20.0
    sos = scipy.signal.butter(4, fc / (fs / 2), output="sos")
    _, h = scipy.signal.sosfreqz(sos, worN=200000, fs=fs)
    want = 1.0 / float(np.mean(np.abs(h) ** 4))
    assert want == pytest.approx(500.0 / (20.0 * 7 / 8 * (math.pi / 8) / math.sin(math.pi / 8)),
                                 rel=1e-3)
    rng = np.random.default_rng(11)
    lags = int(math.ceil(2.0 / (fc / fs)))                 # the estimator's own: 100
    got = np.mean([_correlation_factor(scipy.signal.sosfiltfilt(sos, rng.standard_normal(9400)),
                                       lags) for _ in range(100)])
    assert got == pytest.approx(want, rel=0.04)


def test_excitation_respects_its_limits_on_a_dense_grid():
    """The optimised excitation's own Fourier series, evaluated here from its coefficients
    on 400000 points per period: every peak within its limit (which the design meets with
    a 1e-4 margin), at rest at the start, and evaluate() equal to the series."""
    lim = ExcitationLimits(q_amplitude_rad=(2.0, 1.5, 1.0), qd_max_rad_s=(3.0, 4.0, 5.0),
                           qdd_max_rad_s2=(6.0, 8.0, 10.0), q_center_rad=(0.5, -1.0, 2.0))
    exc = excitation_trajectory(10.0, harmonics=5, base_hz=0.1, limits=lim, candidates=8,
                                refine=False)
    a, b, c = exc.coefficients
    tt = np.linspace(0.0, exc.period, 400000, endpoint=False)
    w = 2 * np.pi * exc.base_hz * np.arange(1, exc.harmonics + 1)
    ph = tt[:, None] * w[None]
    q = c + np.sin(ph) @ a.T + np.cos(ph) @ b.T
    qd = (np.cos(ph) * w) @ a.T - (np.sin(ph) * w) @ b.T
    qdd = -(np.sin(ph) * w**2) @ a.T - (np.cos(ph) * w**2) @ b.T
    assert np.all(np.abs(q - c).max(axis=0) <= np.asarray(lim.q_amplitude_rad))
    assert np.all(np.abs(qd).max(axis=0) <= np.asarray(lim.qd_max_rad_s))
    assert np.all(np.abs(qdd).max(axis=0) <= np.asarray(lim.qdd_max_rad_s2))
    # each joint reaches one of its limits to within the margin: scaled, not just feasible
    use = np.max(np.stack([np.abs(q - c).max(0) / lim.q_amplitude_rad,
                           np.abs(qd).max(0) / lim.qd_max_rad_s,
                           np.abs(qdd).max(0) / lim.qdd_max_rad_s2]), axis=0)
    assert np.all(use > 0.999), use
    np.testing.assert_allclose(qd[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(qdd[0], 0.0, atol=1e-12)
    k = np.arange(0, 400000, 9973)
    got = exc.evaluate(exc.t_start + tt[k])
    for mine, theirs in zip((q[k], qd[k], qdd[k]), got, strict=True):
        np.testing.assert_allclose(theirs[1:], mine[1:], rtol=0, atol=1e-12)


def test_bad_runs_are_refused_naming_the_value(run):
    t, q, _, _, taus, _ = run
    tau = taus["K4_NEW"]
    cases = [
        ((t, q[:, :2], tau), r"q must have shape \[time, joint\] = \(N, 3\), got \(10000, 2\)"),
        ((t, q, tau[:-1]), r"tau must have one row per sample time \(10000\), got 9999"),
        ((t[:, None], q, tau), r"t must be 1-D sample times \[s\], got shape \(10000, 1\)"),
        ((t, np.where(np.arange(10000)[:, None] == 17, np.nan, q), tau),
         r"q has a non-finite value \(nan\) at sample 17, joint shoulder"),
        ((t, q, np.where(np.arange(10000)[:, None] == 5, np.inf, tau)),
         r"tau has a non-finite value \(inf\) at sample 5, joint shoulder"),
        ((t[:600], q[:600], tau[:600]),
         r"too few samples: 600 given, 24 left after trimming 0\.287 s at each end"),
        ((t, q * 1e4, tau), r"q column q_shoulder_rad reaches .* beyond the arm's scale"),
    ]
    for args, msg in cases:
        with pytest.raises(ValueError, match=msg):
            estimate_base_parameters(*args)
    # rank deficient: only the wrist moves (a1, a2, a5 never appear; a3, a4, a6 mix)
    qw = np.zeros_like(q)
    qw[:, 2] = q[:, 2]
    tw = np.array([_torque_physical(*s, K4_NEW) for s in zip(qw, 0 * qw, 0 * qw, strict=True)])
    with pytest.raises(ValueError, match=r"the data do not determine a1, a2, .*joints at "
                                         r"rest: shoulder, elbow"):
        estimate_base_parameters(t, qw, tw + 0.01)
