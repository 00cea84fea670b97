"""The LTI core at the bottom of the stack (no other scara_drake module below it).

* :mod:`.model` -- :class:`LinearModel` (state space with exact transport delays, exact
  FRFs, c2d, interconnection through python-control, ``to_control`` / ``from_control``)
  and :func:`hold_integrals`, the project's one ZOH-exact discretisation;
* :mod:`.minimal` -- the Kalman decomposition (structural zeros, then an orthogonal
  staircase): :meth:`LinearModel.minimal`, and ``to_control()`` minimal by default;
* :mod:`.hold` -- the servo loop's exact hold + fractional computation delay
  (:func:`sampled_plant`, :func:`sampled_read_ahead`);
* :mod:`.linearize` -- Drake linearisation helpers, including all-discrete diagrams of any
  number of state groups by AutoDiff (:func:`linearize_discrete`).
"""

from .hold import sampled_plant, sampled_read_ahead
from .linearize import (
    get_all_discrete,
    linearize_continuous,
    linearize_discrete,
    port_indices,
    set_all_discrete,
)
from .model import (
    MAX_FREQ_HZ,
    MAX_FREQS,
    LinearModel,
    as_linear_model,
    freqs_log,
    frf,
    hold_integrals,
    validate_freqs,
)

__all__ = [
    "MAX_FREQ_HZ",
    "MAX_FREQS",
    "LinearModel",
    "as_linear_model",
    "freqs_log",
    "frf",
    "get_all_discrete",
    "hold_integrals",
    "linearize_continuous",
    "linearize_discrete",
    "port_indices",
    "sampled_plant",
    "sampled_read_ahead",
    "set_all_discrete",
    "validate_freqs",
]
