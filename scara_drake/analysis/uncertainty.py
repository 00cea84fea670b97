"""The decoupler's model under App. G's worst-case parameter error, as a model to simulate.

App. G scales the nine inertial parameters of the decoupler's model by ``1 +/- error`` and
seeks the sign corner with the smallest 10 Hz decoupling margin
(:func:`scara_drake.analysis.decoupling.worst_case_decoupling`). The studies of ch. 4, 6 and
App. I (Tables 4.1, 6.4, I.1-I.3) then simulate with that corner's model: this module turns
the search into the two things they use, the corner's signs
(:func:`worst_case_decoupling_signs`) and the perturbed parameters
(:func:`worst_case_model`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..constants import APP_G_ERROR
from ..parameters import ScaraParameters
from .decoupling import worst_case_decoupling

__all__ = ["worst_case_decoupling_signs", "worst_case_model"]


def worst_case_model(q: Sequence[float], error: float = APP_G_ERROR,
                     params: ScaraParameters | None = None) -> ScaraParameters:
    """The decoupler model with the App. G worst-case error pattern at configuration q.

    ``params`` (nominal when None) perturbed by ``error`` (0.07: App. G's 7 %) at the sign
    corner of :func:`~scara_drake.analysis.decoupling.worst_case_decoupling` (corners only,
    serial; Tables G.1, G.2).
    """

    p = ScaraParameters.nominal() if params is None else params
    wc = worst_case_decoupling(error, q, params=p, check_interior=False, executor="serial")
    return p.perturbed(error, wc.signs)


def worst_case_decoupling_signs(q: Sequence[float], error: float = APP_G_ERROR) -> np.ndarray:
    """The App. G worst-case sign corner (9,) of the decoupler's model error at q (nominal
    plant; the order of :meth:`ScaraParameters.perturbed`)."""
    return worst_case_decoupling(error, q, check_interior=False, executor="serial").signs
