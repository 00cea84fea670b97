"""Which model-error corners a time-domain worst case simulates (the SCARA's and any arm's)."""

from __future__ import annotations

from typing import Any

import numpy as np

#: Instants along a motion's path at which the frequency-domain worst corner is sought.
_PATH_POINTS = 33


def _choose_corners(corners: Any, frequency_order: np.ndarray) -> np.ndarray:
    n_all = frequency_order.size
    if corners is None:
        return np.arange(n_all)
    if isinstance(corners, int | np.integer) and not isinstance(corners, bool):
        if not 1 <= int(corners) <= n_all:
            raise ValueError(f"corners must be 1..{n_all} (the corners worst in the frequency "
                             f"domain), a list of corner indices or None, got {corners!r}")
        return np.sort(frequency_order[:int(corners)])
    try:
        idx = np.asarray(corners)
    except (TypeError, ValueError):
        idx = np.zeros(0)
    if idx.ndim != 1 or idx.size == 0 or idx.dtype.kind not in "iu" \
            or np.any((idx < 0) | (idx >= n_all)) or np.unique(idx).size != idx.size:
        raise ValueError(f"corners must be None, a count 1..{n_all} or distinct indices "
                         f"0..{n_all - 1} into corner_signs(), got {corners!r}")
    return np.sort(idx)
