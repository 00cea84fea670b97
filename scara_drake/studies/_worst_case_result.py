"""The result of a time-domain worst case over model-error corners (studies.worst_case for
the SCARA, studies.arm_worst_case for any arm): its own module, so that both build on it
without importing each other."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..constants import COUNTS_PER_RAD
from ..parameters import INERTIAL_FIELDS, REVOLUTE_JOINTS

__all__ = ["TimeDomainWorstCase"]


@dataclass(frozen=True, eq=False)
class TimeDomainWorstCase:
    """The worst sign corner of the decoupler's model error found by simulating a motion.

    Per joint (``shoulder``, ``elbow``, ``wrist``): ``max_error_rad[joint]`` the largest
    max |q_ref - q| over the simulated corners, ``signs[joint]`` that corner's nine signs (in
    the order of :meth:`ScaraParameters.perturbed`), ``status[joint]`` how its run ended.
    ``safety_stopped``: corners whose run ended on a safety stop (error bound, stopper or
    divergence; their record is cut there, so their max error is that of the record).
    ``frequency_signs``: the App. G worst corner along the motion's path (smallest 10 Hz
    decoupling margin, all inputs, over 33 instants of the move; ``frequency_margin_db``
    there) and, per joint, ``frequency_is_time_worst[joint]`` whether it is also the
    time-domain worst and ``frequency_rank[joint]`` its rank by max error among the
    simulated corners (1 = worst; None when it was not simulated).
    ``corners`` (n,) the indices into :func:`scara_drake.analysis.corner_signs` that were
    simulated, ``corner_max_error_rad`` (n, 3) and ``corner_status`` their outcomes,
    ``corner_frequency_margin_db`` (n,) their App. G margins along the path.
    """

    motion: Any
    error: float
    outer_loop: str
    corners: np.ndarray
    corner_max_error_rad: np.ndarray
    corner_status: tuple[str, ...]
    corner_frequency_margin_db: np.ndarray
    max_error_rad: dict[str, float]
    signs: dict[str, np.ndarray]
    status: dict[str, str]
    safety_stopped: int
    frequency_signs: np.ndarray
    frequency_margin_db: float
    frequency_is_time_worst: dict[str, bool]
    frequency_rank: dict[str, int | None]
    wall_time_s: float

    @property
    def n_corners(self) -> int:
        return int(self.corners.size)

    def table(self) -> list[list[Any]]:
        """Rows [joint, worst max error [rad], [counts], worst signs, its status, frequency
        worst is time worst, its rank]."""
        counts = COUNTS_PER_RAD
        return [[j, self.max_error_rad[j], round(self.max_error_rad[j] * counts),
                 _signs_text(self.signs[j]), self.status[j],
                 self.frequency_is_time_worst[j], self.frequency_rank[j]]
                for j in REVOLUTE_JOINTS]


def _signs_text(signs: np.ndarray) -> str:
    """``m1- I1+ ...`` for nine signs."""
    return " ".join(f"{n}{'+' if s > 0 else '-'}" for n, s in zip(INERTIAL_FIELDS, signs,
                                                                  strict=True))
