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


def _correlation_factor(r: np.ndarray, lags: int) -> float:
    """1 + 2 sum_k (1 - k/(L+1)) rho(k): variance inflation of a mean of correlated samples."""
    r = r - r.mean()
    n = r.size
    var = float(r @ r) / n
    if var <= 0.0:
        return 1.0
    L = int(min(lags, n // 4))
    spec = np.fft.rfft(r, 2 * n)
    acov = np.fft.irfft(spec * np.conj(spec))[: L + 1] / n
    k = np.arange(1, L + 1)
    f = 1.0 + 2.0 * float(np.sum((1.0 - k / (L + 1)) * acov[1:] / var))
    return max(f, 1.0)
