"""Table 6.4's settling time: from the instant the commanded velocity becomes zero until the
tracking error stays inside the report's band (sections 6.3 and 6.4).

:class:`~scara_drake.simulation.SimulationResult`'s ``metrics()`` and ``stop_metrics()``,
the twin's targets (:func:`scara_drake.calibration.settling_times`) and the testing
assertions read it here; :mod:`scara_drake.simulation` re-exports every name.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .trajectory import motion_end

__all__ = ["SETTLING_BAND_RAD", "SETTLING_THRESHOLD_COUNTS", "settling_start", "settling_time"]

#: Settling band of Table 6.4 [rad], SI (not scaled with ``encoder_counts_per_rev``):
#: "until the error is smaller than 8e-5 rad" (6.4; "50 encoders", 6.3: 50.93 counts of
#: 4e6 per revolution, so |e| <= 50 counts for a whole-count error, a reference on the
#: encoder's grid). Until 2026-12-25 |e| < 50 counts, which left a joint resting
#: on exactly 50 outside: 7 of the twin's 21 settling times 1-10 ms long (twin_outside.py).
SETTLING_BAND_RAD = 8e-5
#: Table 6.4's "50 encoders" (the count of the report's encoder inside the band).
SETTLING_THRESHOLD_COUNTS = 50.0


def settling_start(motion: Any) -> float:
    """The instant [s] the settling time runs from (section 6.3, Table 6.4): the last of
    the motion's ``commanded_velocity_zero_time()``; for a motion object without it (or
    without a stop), its end ``t_end``, else ``t_start + duration``, else ``duration`` --
    the end of the move, not its length (until 2026-12-24 a trajectory object without
    ``commanded_velocity_zero_time`` starting at t_start > 0 had its settling measured
    from ``duration``, t_start too early)."""
    stops = np.atleast_1d(motion.commanded_velocity_zero_time()) \
        if hasattr(motion, "commanded_velocity_zero_time") else np.zeros(0)
    return float(stops[-1]) if stops.size else motion_end(motion)


def settling_time(t: np.ndarray, error: np.ndarray, t_stop: float, threshold: float
                  ) -> float | None:
    """Time from ``t_stop`` until |error| stays below ``threshold`` (Table 6.4's measure).

    0 if the error is already and remains inside the band; None if it is still outside at
    the end of the record or the record ends before ``t_stop``. ValueError for a
    ``threshold`` that is not positive or a ``t_stop`` that is not finite.
    """
    if not (math.isfinite(float(threshold)) and float(threshold) > 0.0):
        raise ValueError(f"threshold must be a positive band [rad], got {threshold!r}")
    if not math.isfinite(float(t_stop)):
        raise ValueError(f"t_stop must be a finite time [s], got {t_stop!r}")
    t = np.asarray(t, dtype=float)
    e = np.abs(np.asarray(error, dtype=float))
    if t.size == 0 or t[-1] < t_stop:
        return None
    outside = np.nonzero((t >= t_stop - 1e-12) & (e >= threshold))[0]
    if outside.size == 0:
        return 0.0
    if outside[-1] == t.size - 1:
        return None
    return float(t[outside[-1] + 1] - t_stop)
