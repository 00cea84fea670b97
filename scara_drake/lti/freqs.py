"""Frequency grids and their checks: every frequency response of the package is evaluated
on frequencies :func:`validate_freqs` accepts (at most :data:`MAX_FREQS` of them, none above
:data:`MAX_FREQ_HZ`); :func:`freqs_log` builds the log-spaced grids."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["MAX_FREQ_HZ", "MAX_FREQS", "freqs_log", "validate_freqs"]

#: The highest frequency a frequency response is evaluated at [Hz]: 1 MHz, 250 times
#: the firmware's fastest servo rate (4 kHz, App. H), far above the flexible modes
#: (27 Hz and up, section 2.4); far below where 2 pi f overflows or the resolvent
#: ``(jwI - A)`` loses every digit of A.
MAX_FREQ_HZ = 1e6
#: The most frequencies of one frequency response: 100 000 (a [f, 6, 6] resolvent of the
#: decoupled arm is then 58 MB; ``loops`` takes about 20 s). The default grids have
#: 200-800.
MAX_FREQS = 100_000


def validate_freqs(freqs_hz: Any) -> np.ndarray:
    """Return ``freqs_hz`` as a 1-D float array after checking it.

    Parameters
    ----------
    freqs_hz
        Frequencies in Hz: a 1-D sequence of finite, strictly positive numbers (any order).

    Raises
    ------
    ValueError
        If the array is not 1-D, is empty, holds non-finite or non-positive values, more
        than :data:`MAX_FREQS` of them or one above :data:`MAX_FREQ_HZ`.
    """
    f = np.asarray(freqs_hz, dtype=float)
    if f.ndim != 1:
        raise ValueError(f"freqs_hz must be 1-D, got shape {f.shape}")
    if f.size == 0:
        raise ValueError("freqs_hz is empty")
    if f.size > MAX_FREQS:
        raise ValueError(f"freqs_hz has {f.size} frequencies; at most {MAX_FREQS} "
                         f"(MAX_FREQS) per frequency response")
    if not np.all(np.isfinite(f)):
        raise ValueError("freqs_hz must be finite")
    if np.any(f <= 0.0):
        raise ValueError(f"freqs_hz must be positive (min {f.min():g} Hz)")
    if np.any(f > MAX_FREQ_HZ):
        raise ValueError(f"freqs_hz reaches {f.max():g} Hz; at most {MAX_FREQ_HZ:g} Hz "
                         f"(MAX_FREQ_HZ)")
    return f


def freqs_log(f_min: float, f_max: float, n: int) -> np.ndarray:
    """Log-spaced frequency grid ``np.geomspace(f_min, f_max, n)`` in Hz.

    Parameters
    ----------
    f_min, f_max
        Grid limits in Hz, ``0 < f_min < f_max <= MAX_FREQ_HZ``.
    n
        Number of points, ``2 <= n <= MAX_FREQS``.
    """
    if not (math.isfinite(f_min) and math.isfinite(f_max)):
        raise ValueError(f"f_min and f_max must be finite, got {f_min}, {f_max}")
    if f_min <= 0.0:
        raise ValueError(f"f_min must be > 0, got {f_min}")
    if f_max <= f_min:
        raise ValueError(f"f_max must be > f_min, got f_min={f_min}, f_max={f_max}")
    if f_max > MAX_FREQ_HZ:
        raise ValueError(f"f_max must be <= {MAX_FREQ_HZ:g} Hz (MAX_FREQ_HZ), got {f_max}")
    if int(n) != n or not 2 <= n <= MAX_FREQS:
        raise ValueError(f"n must be an integer 2..{MAX_FREQS} (MAX_FREQS), got {n}")
    return np.geomspace(float(f_min), float(f_max), int(n))
