"""Tests written for the surviving mutants of identification/closed_loop.py
(docs/mutation.md).

The logged-data route (eqs. 4.1-4.3) is checked on a sampled loop whose spectra have
closed forms: a ZOH double integrator G(z) = T^2 (z + 1) / (2 J (z - 1)^2) under a
discrete PD C(z) = kp + kd (1 - z^-1) / T, simulated with scipy.signal.lfilter from
u = S v - C S n and y = G S v + S n (n the angle sensor's noise). The simulated-robot
route is checked against the sampled 1/s^2 of a perfect decoupler, the sensitivity of
its 0.5 Hz PD, and the Welch segment count of its record.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import scipy.signal

from scara_drake import ScaraParameters
from scara_drake.analysis import decoupling as dec
from scara_drake.constants import SERVO_PERIOD_S
from scara_drake.identification import closed_loop_frf, identify_closed_loop

J, KP, KD = 0.2, 40.0, 4.0
EXT = (math.pi,) * 3


def _loop(T: float, n: int, *, noise: float = 0.0, seed: int = 1, kp: float = KP,
          kd: float = KD):
    """v, u, y of the sampled loop and its exact G(z), S(z) as functions of f [Hz]."""
    b = np.array([0.0, 1.0, 1.0]) * T * T / (2 * J)           # in powers of z^-1
    a = np.array([1.0, -2.0, 1.0])
    c = np.array([kp + kd / T, -kd / T])
    den = np.r_[a, 0.0] + np.convolve(c, b)
    rng = np.random.default_rng(seed)
    v = rng.standard_normal(n)
    e = noise * rng.standard_normal(n)
    u = scipy.signal.lfilter(a, den, v) - scipy.signal.lfilter(np.convolve(c, a), den, e)
    y = scipy.signal.lfilter(b, den, v) + scipy.signal.lfilter(a, den, e)

    def tf(num, f):
        zi = np.exp(-2j * np.pi * np.asarray(f) * T)              # z^-1
        return np.polyval(num[::-1], zi) / np.polyval(den[::-1], zi)

    def G(f):
        zi = np.exp(-2j * np.pi * np.asarray(f) * T)
        return np.polyval(b[::-1], zi) / np.polyval(a[::-1], zi)

    def S(f):
        return tf(np.r_[a, 0.0], f)

    def coh(f):
        """True squared coherences of u and y with v (sensor noise of variance noise^2)."""
        s, cs, gs = tf(np.r_[a, 0.0], f), tf(np.convolve(c, a), f), tf(b, f)
        return (np.abs(s) ** 2 / (np.abs(s) ** 2 + noise ** 2 * np.abs(cs) ** 2),
                np.abs(gs) ** 2 / (np.abs(gs) ** 2 + noise ** 2 * np.abs(s) ** 2))

    return v, u, y, G, S, coh


def _rel(a, b):
    return np.abs(a / b - 1.0)


def test_sensitivity_and_plant_match_the_sampled_loop_in_phase_too():
    # the angle is pre-whitened by (1 - z^-1)^2 and divided out afterwards: a wrong sign
    # of that operator keeps |G| but shifts its phase by 2 w T (7.2 deg at 10 Hz)
    T = 1e-3
    v, u, y, G, S, _ = _loop(T, 60_000)
    f = np.array([5.0, 10.0, 50.0, 200.0, 400.0])
    est = closed_loop_frf(v, u, y, sample_period=T, nperseg=1000, freqs_hz=f)
    # (the Hann window's bias where S changes fast, below 10 Hz with 1 Hz bins)
    assert np.max(_rel(est.sensitivity[:2], S(f[:2]))) < 3e-2
    assert np.max(_rel(est.sensitivity[2:], S(f[2:]))) < 1e-3
    assert np.max(_rel(est.plant, G(f))) < 2e-3
    assert np.max(np.abs(np.angle(est.plant / G(f)))) < 1e-3
    # the same without pre-whitening (the loop's angle is stationary), less accurate
    # where the 1/s^2 slope leaks through the window
    raw = closed_loop_frf(v, u, y, sample_period=T, nperseg=1000, freqs_hz=f,
                          prewhiten=False)
    assert np.max(_rel(raw.plant, G(f))) < 0.1
    assert np.max(np.abs(np.angle(raw.plant / G(f)))) < 0.05
    np.testing.assert_array_equal(est.freqs_hz, f)
    assert est.plant_eq_4_3 is None                      # no PD given: no eq. 4.3


def test_default_frequencies_are_the_welch_bins_from_two_bins_to_045_fs():
    # T = 1 ms, nperseg = 1000: 1 Hz bins, and 0.45 / T = 450 Hz is a bin; T = 0.9 ms:
    # 1.11 Hz bins, 0.45 / T = 500 Hz the 450th; nperseg = 2000: 0.5 Hz bins from 1 Hz
    for T, m, first, last in ((1e-3, 1000, 2.0, 450.0), (0.9e-3, 1000, 2 / 0.9, 500.0),
                              (1e-3, 2000, 1.0, 450.0)):
        v, u, y, G, S, _ = _loop(T, 20_000)
        est = closed_loop_frf(v, u, y, sample_period=T, nperseg=m)
        df = 1.0 / (m * T)
        assert est.bin_hz == pytest.approx(df, rel=1e-12)
        expected = np.arange(2, int(round(0.45 * m)) + 1) * df
        assert est.freqs_hz.shape == expected.shape
        np.testing.assert_allclose(est.freqs_hz, expected, rtol=1e-12)
        assert est.freqs_hz[0] == pytest.approx(first) and est.freqs_hz[-1] == \
            pytest.approx(last)
        for arr in (est.sensitivity, est.plant, est.coherence_u, est.coherence_y):
            assert arr.shape == expected.shape
        assert np.max(_rel(est.sensitivity[20:], S(est.freqs_hz[20:]))) < 1e-2
        assert np.max(_rel(est.plant, G(est.freqs_hz))) < 2e-2


def test_segment_count_and_bin_of_the_welch_average():
    # Hann segments with half overlap: they start every nperseg - nperseg // 2 samples
    # and must fit in the record (pre-whitening drops two samples); odd nperseg = 1001
    # makes the step 501, not 500.5
    T = 1e-3
    # (20025 samples: (20023 - 1001) / 501 = 37.97 segments after the first, / 500.5 =
    # 38.006)
    for n, nperseg in ((20_025, 1001), (10_002, 1000), (10_001, 1000), (20_000, None)):
        v, u, y, *_ = _loop(T, n)
        kw = {} if nperseg is None else {"nperseg": nperseg}
        est = closed_loop_frf(v, u, y, sample_period=T, **kw)
        m = 4096 if nperseg is None else nperseg               # the default nperseg
        step, count, start = m - m // 2, 0, 0
        while start + m <= n - 2:
            count, start = count + 1, start + step
        assert est.n_segments == count
        assert est.bin_hz == pytest.approx(1.0 / (m * T), rel=1e-12)
    assert count == 8                                  # segments of 4096 in 19998


def test_coherence_with_sensor_noise_against_its_closed_form():
    # sensor noise fed back through the PD: |S|^2 / (|S|^2 + s^2 |C S|^2) for u and
    # |G S|^2 / (|G S|^2 + s^2 |S|^2) for y
    T = 1e-3
    v, u, y, G, S, coh = _loop(T, 200_000, noise=1e-3)
    f = np.array([5.0, 10.0, 20.0, 40.0])       # (below, the window's leakage near the
    est = closed_loop_frf(v, u, y, sample_period=T, nperseg=1000, freqs_hz=f)  # notch)
    cu, cy = coh(f)
    assert cu.max() > 0.95 and cu.min() < 0.6 and cy.max() > 0.9 and cy.min() < 0.6
    np.testing.assert_allclose(est.coherence_u, cu, atol=0.05)
    np.testing.assert_allclose(est.coherence_y, cy, atol=0.05)
    # G = Phi_yv / Phi_uv stays unbiased by the noise (v is uncorrelated with it), with
    # a scatter that grows as the coherence of y falls
    assert np.max(_rel(est.plant[:2], G(f[:2]))) < 0.03
    # u and the angle's second difference exactly proportional to v (no loop): the
    # coherences are 1, not above it by rounding
    v = np.random.default_rng(2).standard_normal(5000)
    y = np.cumsum(np.cumsum(0.2 * v))
    est = closed_loop_frf(v, 0.3 * v, y, sample_period=T, nperseg=1000)
    for c in (est.coherence_u, est.coherence_y):
        assert np.all(c <= 1.0) and np.all(c > 1.0 - 1e-12)
    np.testing.assert_allclose(est.sensitivity, 0.3, rtol=1e-12)
    # there S = 0.3 exactly, so eq. 4.3 is (1 / 0.3 - 1) / C exactly, for a D or a P alone
    f = est.freqs_hz
    d_only = closed_loop_frf(v, 0.3 * v, y, sample_period=T, nperseg=1000, kd=0.01)
    np.testing.assert_allclose(d_only.plant_eq_4_3, (1 / 0.3 - 1) / (2j * np.pi * f * 0.01),
                               rtol=1e-9)
    p_only = closed_loop_frf(v, 0.3 * v, y, sample_period=T, nperseg=1000, kp=0.02)
    np.testing.assert_allclose(p_only.plant_eq_4_3, (1 / 0.3 - 1) / 0.02, rtol=1e-9)
    assert np.max(_rel(est.plant, 0.2 / 0.3 / (1 - np.exp(-2j * np.pi * est.freqs_hz
                                                            * T)) ** 2)) < 1e-9


def test_eq_4_3_with_a_proportional_or_derivative_pd_alone():
    # C(w) = kp + j w kd (eq. 4.3), or either term alone, against the exact S(z) (from
    # 5 Hz: below, the Hann window's bias near the notch of S is larger)
    T = 1e-3
    f = np.array([5.0, 10.0, 20.0])
    v, u, y, G, S, _ = _loop(T, 60_000)
    for kp, kd in ((None, KD), (KP, KD), (KP, None)):
        est = closed_loop_frf(v, u, y, sample_period=T, nperseg=1000, freqs_hz=f,
                              kp=kp, kd=kd)
        C = (kp or 0.0) + 2j * np.pi * f * (kd or 0.0)
        expected = (1.0 / S(f) - 1.0) / C                       # from the exact S(z)
        assert np.max(_rel(est.plant_eq_4_3, expected)) < 4e-2
    # the kd-only C is 2j pi f kd: off G by the missing kp, and in phase by the hold
    assert np.max(_rel((1.0 / S(f) - 1.0) / (2j * np.pi * f * KD), G(f))) > 0.1


def test_requested_frequencies_at_the_ends_of_the_welch_bins():
    # the first bin (1 / (nperseg T), the DC bin dropped) and the Nyquist bin are inside;
    # a constant offset of u is removed per segment (detrend), so it does not leak into
    # the first bin through the Hann window
    T = 1e-3
    v, u, y, G, S, _ = _loop(T, 20_000)
    fb = np.fft.rfftfreq(1000, T)
    ends = np.array([fb[1], fb[-1]])
    est = closed_loop_frf(v, u, y, sample_period=T, nperseg=1000, freqs_hz=ends)
    off = closed_loop_frf(v, u + 5.0, y, sample_period=T, nperseg=1000, freqs_hz=ends)
    np.testing.assert_allclose(off.sensitivity, est.sensitivity, rtol=1e-6)
    np.testing.assert_allclose(off.plant, est.plant, rtol=1e-6)
    one = closed_loop_frf(v, u, y, sample_period=T, nperseg=1000, freqs_hz=[fb[1]])
    assert one.sensitivity.shape == (1,)
    assert one.sensitivity[0] == pytest.approx(est.sensitivity[0], rel=1e-9)
    for bad in ([0.5 * fb[1], 10.0], [10.0, 1.01 * fb[-1]], [[10.0, 20.0]], []):
        with pytest.raises(ValueError, match=r"freqs_hz must be 1-D within the Welch "
                                             r"bins \[1, 500\] Hz"):
            closed_loop_frf(v, u, y, sample_period=T, nperseg=1000, freqs_hz=bad)


def test_a_joint_that_does_not_move_gives_a_zero_plant_without_warnings():
    # a locked joint (constant angle): Phi_yv = Phi_yy = 0, so G = 0 and the coherence
    # of y is undefined (nan), without a numpy warning
    T = 1e-3
    v, u, _, *_ = _loop(T, 5000)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        est = closed_loop_frf(v, u, np.full(5000, 0.3), sample_period=T, nperseg=1000)
    assert np.all(est.plant == 0.0) and np.all(np.isnan(est.coherence_y))
    assert np.all(est.coherence_u <= 1.0)


def test_logged_data_refusals_name_the_value():
    T = 1e-3
    v, u, y, *_ = _loop(T, 3000)
    with pytest.raises(ValueError, match=r"u must be a 1-D time series, got shape "
                                         r"\(1500, 2\)"):
        closed_loop_frf(v, u.reshape(1500, 2), y, sample_period=T)
    y_bad = y.copy()
    y_bad[17] = np.inf
    with pytest.raises(ValueError, match="y has a non-finite value at sample 17"):
        closed_loop_frf(v, u, y_bad, sample_period=T)
    for T_bad in (0.0, -1e-3, math.inf, math.nan):
        with pytest.raises(ValueError, match="sample_period must be finite and > 0, got"):
            closed_loop_frf(v, u, y, sample_period=T_bad)
    for m in (8, 15, 100.5, True):
        with pytest.raises(ValueError, match=r"nperseg must be an integer >= 16, got"):
            closed_loop_frf(v, u, y, sample_period=T, nperseg=m)
    est = closed_loop_frf(v, u, y, sample_period=T, nperseg=16)
    assert est.n_segments == 1 + (3000 - 2 - 16) // 8
    # nperseg + 2 samples are the least (one segment after pre-whitening)
    est = closed_loop_frf(v[:1002], u[:1002], y[:1002], sample_period=T, nperseg=1000)
    assert est.n_segments == 1
    with pytest.raises(ValueError, match="too few samples: 1001 for segments of "
                                         "nperseg = 1000"):
        closed_loop_frf(v[:1001], u[:1001], y[:1001], sample_period=T, nperseg=1000)
    with pytest.raises(ValueError, match="^v is zero: no excitation$"):
        closed_loop_frf(np.zeros(3000), u, y, sample_period=T, nperseg=1000)
    ones = closed_loop_frf(np.ones(3000), u, y, sample_period=T, nperseg=1000)
    assert ones.n_segments == 4                              # a constant v is allowed
    assert closed_loop_frf(v, u, y, sample_period=T, nperseg=1000).joint == ""
    assert closed_loop_frf(v, u, y, sample_period=T, nperseg=1000,
                           joint="wrist").joint == "wrist"


def _s_of_pd(f, pd_hz=0.5, zeta=0.7):
    """S = 1 / (1 + kp G(z) + kd T / (z - 1)) (eq. 4.2): the sampled PD on angle and
    velocity of a ZOH double integrator, G(z) = T^2 (z + 1) / (2 (z - 1)^2)."""
    T, wd = SERVO_PERIOD_S, 2 * np.pi * pd_hz
    z = np.exp(2j * np.pi * np.asarray(f) * T)
    return 1 / (1 + wd * wd * T * T * (z + 1) / (2 * (z - 1) ** 2)
                + 2 * zeta * wd * T / (z - 1))


def test_the_default_experiment_of_section_4_1():
    # nominal robot and perfect model: G is the ZOH-sampled 1/s^2 (exact decoupling), S
    # that of a 0.5 Hz, zeta 0.7 PD around it; 16 s from 2 s on, segments of 4096, seed 0
    f = np.array([0.8, 2.0, 5.0, 10.0])
    est = identify_closed_loop(EXT, joint="elbow", freqs_hz=f)
    T = SERVO_PERIOD_S
    z = np.exp(2j * np.pi * f * T)
    G = T * T * (z + 1) / (2 * (z - 1) ** 2)
    assert np.max(_rel(est.plant, G)) < 1e-3
    # (S against the sampled PD loop from 2 Hz: the window's bias is larger near the
    # PD's notch, 0.24 Hz bins)
    assert np.max(_rel(est.sensitivity[1:], _s_of_pd(f[1:]))) < 2e-2
    assert np.max(_rel(est.sensitivity[2:], _s_of_pd(f[2:]))) < 1e-3
    wd = 2 * np.pi * 0.5
    C = wd * wd + 2j * np.pi * f * 2 * 0.7 * wd
    assert np.max(_rel(est.plant_eq_4_3, (1 / est.sensitivity - 1) / C)) < 1e-12
    assert _rel(est.plant_eq_4_3[1], G[1]) < 0.05
    assert est.joint == "elbow"
    assert est.bin_hz == pytest.approx(1 / (4096 * T), rel=1e-12)
    assert est.n_segments == 1 + (16_001 - 2_000 - 2 - 4096) // 2048
    # the same run with the defaults spelled out, and again: seeded, reproducible
    again = identify_closed_loop(EXT, joint=1, freqs_hz=f, plant_params=None,
                                 model_params=None, pd_hz=0.5, hold_pd_hz=5.0,
                                 pd_damping=0.7, amplitude=0.05, duration=16.0,
                                 settle=2.0, seed=0, nperseg=4096)
    np.testing.assert_array_equal(again.plant, est.plant)
    assert again.max_deviation_rad == est.max_deviation_rad > 0
    other = identify_closed_loop(EXT, joint="elbow", freqs_hz=f, seed=1)
    assert other.max_deviation_rad != est.max_deviation_rad


def test_a_heavier_plant_than_the_model_is_seen():
    # plant with a 2 kg payload 5 cm off the wrist axis, decoupler with the nominal
    # model: the identified G is near the linearised decoupled FRF of that pair, not the
    # 1/s^2 of a perfect model
    nom = ScaraParameters.nominal()
    heavy = nom.with_payload(2.0, 0.05)
    f = np.array([2.0, 5.0, 10.0])
    est = identify_closed_loop(EXT, joint="elbow", plant_params=heavy, duration=6.0,
                               settle=1.0, nperseg=2048, freqs_hz=f)
    est_m = identify_closed_loop(EXT, joint="elbow", plant_params=heavy, model_params=nom,
                                 duration=6.0, settle=1.0, nperseg=2048, freqs_hz=f)
    T = SERVO_PERIOD_S
    z = np.exp(2j * np.pi * f * T)
    G = T * T * (z + 1) / (2 * (z - 1) ** 2)
    Gz = dec.decoupled_linear_model(EXT, plant_params=heavy, model_params=nom).c2d(
        T).frf(f)[:, 1, 1]
    # the linearised pair is 19 % below 1/s^2; the held joints' coupling adds 5 % more
    assert np.max(_rel(Gz, G)) > 0.15
    assert np.max(_rel(est_m.plant, Gz)) < 0.06
    assert np.min(_rel(est_m.plant, G)) > 0.15
    # model = plant by default: perfect decoupling again
    assert np.max(_rel(est.plant, G)) < 2e-3


def test_short_records_and_their_segments():
    # round(duration / T) + 1 samples from t = 0: 0.257 s is nperseg + 2 = 258 samples
    # (the least), 0.384 s is 385 samples: (385 - 2 - 256) // 128 = 0, one segment
    est = identify_closed_loop(EXT, joint="wrist", duration=0.257, settle=0.0,
                               nperseg=256)
    assert est.n_segments == 1 and est.joint == "wrist"
    est = identify_closed_loop(EXT, joint="wrist", duration=0.384, settle=0.0,
                               nperseg=256)
    assert est.n_segments == 1
    est = identify_closed_loop(EXT, joint="wrist", duration=0.385, settle=0.0,
                               nperseg=256)
    assert est.n_segments == 2


def test_experiment_refusals_name_the_value():
    for q in ((0.0, 0.0), (0.0, math.nan, 0.0)):
        with pytest.raises(ValueError, match=r"q must be 3 finite angles \[rad\], got"):
            identify_closed_loop(q, joint="elbow")
    for name in ("pd_hz", "hold_pd_hz", "pd_damping", "amplitude", "duration"):
        for bad in (0.0, -1.0, math.inf, math.nan, "1"):
            with pytest.raises(ValueError, match=f"^{name} must be a positive number, "
                                                 f"got {bad!r}"):
                identify_closed_loop(EXT, joint="elbow", **{name: bad})
    for settle in (-1.0, 16.0, math.inf, math.nan):
        with pytest.raises(ValueError, match=r"settle must lie in \[0, duration\), got"):
            identify_closed_loop(EXT, joint="elbow", settle=settle)
    for seed in (1.5, True, -1, "a", None, math.nan):
        with pytest.raises(ValueError, match=r"seed must be an integer >= 0, got"):
            identify_closed_loop(EXT, joint="elbow", seed=seed)
    # a bool amplitude was 1.0 rad/s^2 and text settle / seed raised unnamed errors
    for name, bad in (("amplitude", True), ("pd_hz", "6"), ("duration", None)):
        with pytest.raises(ValueError, match=f"^{name} must be a positive number, "):
            identify_closed_loop(EXT, joint="elbow", **{name: bad})
    with pytest.raises(ValueError, match=r"settle must lie in \[0, duration\), got 'x'"):
        identify_closed_loop(EXT, joint="elbow", settle="x")


def test_the_other_joints_are_held_by_a_5_hz_pd_by_default():
    # with a 7 % model error the held joints move, and how stiffly they are held shows in
    # the identified joint's record: the default is Table I-like 5 Hz holding
    nom = ScaraParameters.nominal()
    model = nom.perturbed(0.07, (1, -1, 1, -1, 1, -1, 1, -1, 1))
    kw = dict(joint="elbow", model_params=model, duration=1.0, settle=0.2, nperseg=256,
              freqs_hz=[10.0, 50.0])
    dflt = identify_closed_loop(EXT, **kw)
    five = identify_closed_loop(EXT, hold_pd_hz=5.0, **kw)
    stiff = identify_closed_loop(EXT, hold_pd_hz=20.0, **kw)
    np.testing.assert_array_equal(dflt.plant, five.plant)
    assert dflt.max_deviation_rad == five.max_deviation_rad
    assert np.max(np.abs(stiff.plant / five.plant - 1)) > 1e-9


def test_numpy_scalars_are_numbers():
    """np.float32 / np.int64 arguments are the numbers they hold (they were refused as 'no
    positive number' by an isinstance check): the same run, bit for bit."""
    kw = dict(joint="wrist", duration=3.0, settle=0.5, nperseg=512)
    a = identify_closed_loop(EXT, pd_hz=6.0, amplitude=0.05, seed=3, **kw)
    b = identify_closed_loop(EXT, pd_hz=np.float32(6.0), amplitude=np.float64(0.05),
                             seed=np.int64(3), **{**kw, "duration": np.int64(3)})
    np.testing.assert_array_equal(a.plant, b.plant)
    assert a.max_deviation_rad == b.max_deviation_rad
