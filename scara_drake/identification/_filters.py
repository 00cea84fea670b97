"""Filtering shared by the SCARA's and any arm's least squares (eq. 2.5; see
:mod:`scara_drake.identification.least_squares`'s docstring for the filter's choice)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["MIN_SAMPLES", "default_trim_s", "filtered_derivatives"]

#: Fewest samples left after trimming for an estimate.
MIN_SAMPLES = 50

#: What the default trim leaves of the filter's start-up transient (relative).
TRIM_DECAY = 1e-6


def default_trim_s(cutoff_hz: float, order: int) -> float:
    """Seconds to drop at each end of a run [s]: the zero-phase filter's start-up transient
    decayed to :data:`TRIM_DECAY`.

    sosfiltfilt's odd extension at an end continues q with the mirrored curvature, so qdd
    steps by twice its edge value there; the step's response decays with the Butterworth's
    slowest pole, exp(-sin(pi / (2 order)) 2 pi fc t): ln(1e6) / (2 pi fc sin(pi / 8)) =
    0.287 s at the default 20 Hz, order 4. (The trim used to be 3 / fc = 0.15 s,
    which left 1.5e-3 of the step: an edge qdd error of 8e-3 rad/s^2 on a 5 rad/s^2 run
    that did not start at rest, biasing a3 by 3e-4 relative, 2-3 of its standard errors
    when the encoder's quantisation was the only noise.)
    """
    return math.log(1.0 / TRIM_DECAY) / (2.0 * math.pi * cutoff_hz
                                         * math.sin(math.pi / (2.0 * order)))




def filtered_derivatives(q: np.ndarray, period: float, cutoff_hz: float, order: int = 4
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Zero-phase Butterworth low-pass of q [time, joint], then central differences.

    Returns (q_f, qd, qdd) of the same shape (see the module docstring).
    """
    import scipy.signal
    sos = _lowpass(period, cutoff_hz, order)
    qf = scipy.signal.sosfiltfilt(sos, q, axis=0)
    qd = np.gradient(qf, period, axis=0)
    qdd = np.gradient(qd, period, axis=0)
    return qf, qd, qdd


def _lowpass(period: float, cutoff_hz: float, order: int) -> np.ndarray:
    import scipy.signal
    nyq = 0.5 / period
    if not (0.0 < cutoff_hz < nyq):
        raise ValueError(f"cutoff_hz must lie in (0, {nyq:g}) Hz (Nyquist), got {cutoff_hz!r}")
    return scipy.signal.butter(order, cutoff_hz / nyq, output="sos")


def _parzen(x: np.ndarray) -> np.ndarray:
    """The Parzen lag window at x = k / L in [0, 1]."""
    return np.where(x <= 0.5, 1.0 - 6.0 * x**2 + 6.0 * x**3, 2.0 * (1.0 - x) ** 3)


def _correlation_factor(r: np.ndarray, lags: int) -> float:
    """1 + 2 sum_k w(k / L) rho(k) with the Parzen window w: the variance inflation of a
    mean (a regressor slow beside the noise) of correlated samples, 2 pi S(0) / var.

    Parzen, not Bartlett's 1 - k / (L + 1): Bartlett's bias is first order in 1 / L (sum
    |k| rho_k / L), which the low-pass's slowly decaying autocorrelation makes large. On the
    20 Hz, order-4 zero-phase filter's white noise at 1 kHz (the default; 2 pi S(0) / var =
    1 / mean |H|^4 = 27.84) with L = 100, Bartlett averaged 25.4 (9 % low: the seeded-noise
    fits' normalised errors had a mean square of 1.11 over 6000 draws, 94.0 % within 1.96);
    Parzen's bias is second order: 27.2 (2 % low; 1.04, 94.7 %)."""
    r = r - r.mean()
    n = r.size
    var = float(r @ r) / n
    if var <= 0.0:
        return 1.0
    L = int(min(lags, n // 4))
    spec = np.fft.rfft(r, 2 * n)
    acov = np.fft.irfft(spec * np.conj(spec))[: L + 1] / n
    k = np.arange(1, L + 1)
    f = 1.0 + 2.0 * float(np.sum(_parzen(k / L) * acov[1:] / var))
    return max(f, 1.0)
