"""Tests written for the surviving mutants of identification/_filters.py
(docs/mutation.md).

The zero-phase low-pass is checked against the digital Butterworth magnitude squared
(filtfilt applies |H|^2): 1 / (1 + (tan(w T / 2) / tan(wc T / 2))^(2 N)); the central
differences against the analytic derivatives of a slow sinusoid; the variance inflation
factor against the autocovariances summed by hand.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake.identification._filters import (
    MIN_SAMPLES,
    _correlation_factor,
    _lowpass,
    filtered_derivatives,
)


def _gain_squared(f, fc, T, order):
    return 1.0 / (1.0 + (math.tan(math.pi * f * T) / math.tan(math.pi * fc * T))
                  ** (2 * order))


def _amplitude(x, f, T):
    """Amplitude of the f [Hz] component of x over whole periods (middle of the record)."""
    n = x.shape[0]
    t = np.arange(n) * T
    sel = slice(n // 4, n // 4 + int(round(n / 2 * f * T)) * int(round(1 / (f * T))))
    c = np.exp(-2j * np.pi * f * t[sel])
    return 2 * abs(np.mean(x[sel] * c[:, None], axis=0))


@pytest.mark.parametrize("order", [2, 4])
def test_zero_phase_lowpass_gain_is_the_butterworth_magnitude_squared(order):
    T, fc = 1e-3, 20.0
    n = 8000
    t = np.arange(n) * T
    for f in (10.0, 20.0, 40.0):
        q = np.column_stack([np.sin(2 * np.pi * f * t), 0.5 * np.cos(2 * np.pi * f * t)])
        kw = {} if order == 4 else {"order": order}
        qf, qd, qdd = filtered_derivatives(q, T, fc, **kw)
        assert qf.shape == qd.shape == qdd.shape == q.shape
        g = _gain_squared(f, fc, T, order)
        np.testing.assert_allclose(_amplitude(qf, f, T), [g, 0.5 * g], rtol=2e-3)
        # zero phase: the filtered sine is the sine scaled, not shifted
        mid = slice(2000, 6000)
        np.testing.assert_allclose(qf[mid, 0], g * q[mid, 0], atol=2e-3 * max(g, 0.01))


def test_derivatives_of_a_slow_sinusoid():
    # well below the cutoff: q_f = q, and the central differences give w cos, -w^2 sin
    # (relative error (w T)^2 / 6 ~ 7e-6 at 2 Hz)
    T, f, fc = 1e-3, 2.0, 50.0
    t = np.arange(4000) * T
    w = 2 * np.pi * f
    q = np.sin(w * t)[:, None]
    qf, qd, qdd = filtered_derivatives(q, T, fc)
    mid = slice(500, 3500)
    np.testing.assert_allclose(qf[mid, 0], np.sin(w * t[mid]), atol=1e-6)
    np.testing.assert_allclose(qd[mid, 0], w * np.cos(w * t[mid]), atol=1e-4 * w)
    np.testing.assert_allclose(qdd[mid, 0], -w * w * np.sin(w * t[mid]), atol=1e-4 * w * w)


def test_cutoff_must_lie_below_nyquist():
    T = 1e-3
    for fc in (0.0, -5.0, 500.0, 600.0, math.nan):
        with pytest.raises(ValueError, match=r"^cutoff_hz must lie in \(0, 500\) Hz "
                                             rf"\(Nyquist\), got {fc!r}$"):
            _lowpass(T, fc, 4)
    sos = _lowpass(T, 499.0, 4)
    assert sos.shape == (2, 6)                       # order 4: two second-order sections
    assert _lowpass(T, 1e-3, 3).shape == (2, 6)
    assert MIN_SAMPLES == 50


def _factor_by_hand(r, lags):
    r = np.asarray(r, float) - np.mean(r)
    n = r.size
    var = float(np.sum(r * r)) / n
    L = min(lags, n // 4)
    acov = [float(np.sum(r[: n - k] * r[k:])) / n for k in range(L + 1)]

    def parzen(x):                                          # the Parzen lag window
        return 1 - 6 * x**2 + 6 * x**3 if x <= 0.5 else 2 * (1 - x) ** 3
    return 1.0 + 2.0 * sum(parzen(k / L) * acov[k] / var for k in range(1, L + 1))


def test_correlation_factor_against_the_autocovariances():
    rng = np.random.default_rng(3)
    e = rng.standard_normal(400)
    ar = np.zeros(400)
    for k in range(1, 400):
        ar[k] = 0.8 * ar[k - 1] + e[k]
    ar += 3.0                                              # the mean is removed first
    for lags in (5, 20, 100, 1000):                        # 1000 > n // 4 = 100
        assert _correlation_factor(ar, lags) == pytest.approx(_factor_by_hand(ar, lags),
                                                              rel=1e-10)
    # AR(1) with rho = 0.8: (1 + rho) / (1 - rho) = 9 for a long record, less with the
    # Parzen weights and the mean removed from 400 samples
    assert 2.0 < _correlation_factor(ar, 100) < 9.0
    # negatively correlated residuals deflate the variance: floored at 1
    alt = np.tile([1.0, -1.0], 50) + 0.1 * rng.standard_normal(100)
    assert _factor_by_hand(alt, 10) < 0.5
    assert _correlation_factor(alt, 10) == 1.0
    # no scatter at all: 1
    assert _correlation_factor(np.full(50, 2.5), 10) == 1.0
