"""Decoupling by computed torque under model error: FRFs, worst cases and margins (App. G).

The report decouples the arm with the computed-torque law ``tau = M_hat(q) u + h_hat(q, qd)``
(eq. 3.1). With a perfect model the plant seen by the outer loop is ``diag(1/s^2)``
(section 6.1: -72 dB at 10 Hz). App. G asks how much model error the decoupling survives:
all nine inertial parameters (m1 I1 L1 m2 I2 L2 m3 I3 L3; R1 = R2 are known accurately) of
the decoupler's model are scaled by ``1 +/- error``, all ``2^9 = 512`` sign corners are
simulated, and the worst corner is reported (Tables G.1, G.2, at 10 Hz, 20/10/7/5 % error,
four configurations); a payload unknown to the decoupler (eqs. G.1-G.3, Table G.3) breaks
the decoupling.

What this module computes
-------------------------
* :func:`coupled_frf` -- torque [N m] to joint angle [rad] of the undecoupled arm at rest
  (App. B, Fig. 2.2), from Drake's linearisation of the continuous plant.
* :func:`decoupled_frf` -- decoupler input ``u`` [rad/s^2] to joint angle [rad]: ONE Drake
  diagram per process (continuous plant with the vertical axis clamped + the ``bps``
  computed-torque decoupler), linearised at rest with AutoDiffXd. The diagram is converted
  to AutoDiffXd once; per evaluation only the state's value, the plant's link inertias
  (per-context parameters) and the decoupler's base parameter set (a context parameter)
  change, and the Jacobians are read from the gradients of ``EvalTimeDerivatives`` and of
  the outputs. :func:`decoupled_linear_model` offers Drake's
  ``FirstOrderTaylorApproximation`` as a second route.
* :func:`worst_case_decoupling` -- the 512-corner search of App. G.1 for one configuration,
  with an interior search (is a point inside the error box worse than every corner?),
  :func:`margin_map` over elbow x wrist angles and :func:`decoupling_loss_error`, the
  error level at which the worst-case margin reaches 0 dB.

Conventions
-----------
FRF arrays are ``[frequency, output, input]``. The report's ``Gij`` is "input i to output
j", i.e. our ``G[:, j-1, i-1]``. The report's tables are *velocity* spectra (App. L): the
velocity FRF is the position FRF times ``j w``, so perfect decoupling gives ``|1/(j w)|`` =
-36 dB at 10 Hz; :attr:`WorstCaseResult.velocity_gains_db` holds those numbers,
:attr:`WorstCaseResult.gains_db` the position ones (-72 dB for ``1/s^2``).

The decoupling margin of input ``i`` is ``min_{j != i} |G_ii| / |G_ji|`` in dB (how far the
other joints' responses stay below the actuated joint's; the report's "worst case of
decoupling is 8 dB gain difference ... between the joint 1 and joint 3" at 7 %). Over
several frequencies the minimum over the frequencies is taken. ``margin <= 0 dB`` means the
decoupling is lost (another joint moves at least as much as the actuated one).

Flexible modes (section 2.4) act on the torque the decoupler produces: with ``flexible``
the decoupled FRF is ``G_rigid_dec(jw) + G_flex(jw) G_tau(jw)``, ``G_tau`` the FRF from
``u`` to that torque (``M_hat(q)`` at rest).

Payload (App. G.2): :data:`DEFAULT_PAYLOAD_DISTANCE` = 0.25 m, the end-effector point R3 of
``sdf/scara.sdf`` (our choice; the report does not give ``Lp``).

Modules
-------
:mod:`.tables` the report's Tables G.1-G.3; :mod:`.frf` the Drake diagram, its AutoDiff
linearisation and the coupled/decoupled FRFs; :mod:`.corners` the 512-corner sweeps (per
corner and batched); :mod:`.worst_case` the worst case with its interior search;
:mod:`.maps` the margin maps and the decoupling-loss error. Every name is importable from
this package, as it was from the single module it replaces.
"""

from __future__ import annotations

# the public names, and ("_x as _x") the private ones other modules and the tests use
from ._checks import _as_input_joint as _as_input_joint
from ._checks import _as_params as _as_params
from ._checks import _as_q as _as_q
from .arms import ArmMarginMap
from .corners import _batch_tasks as _batch_tasks
from .corners import _batched_frf as _batched_frf
from .corners import _corner_bps as _corner_bps
from .corners import _corner_margins as _corner_margins
from .corners import corner_margins_db
from .frf import _ALL_LINEARIZERS as _ALL_LINEARIZERS
from .frf import _add_decoupled_scara as _add_decoupled_scara
from .frf import _coupled_plant as _coupled_plant
from .frf import _DecoupledLinearizer as _DecoupledLinearizer
from .frf import _frf_stack as _frf_stack
from .frf import _get_linearizer as _get_linearizer
from .frf import (
    corner_signs,
    coupled_frf,
    decoupled_frf,
    decoupled_linear_model,
    decoupling_margins_db,
    linearization_count,
)
from .maps import MarginMap, decoupling_loss_error, margin_map
from .tables import (
    DEFAULT_PAYLOAD_DISTANCE,
    REPORT_CONFIGURATIONS,
    REPORT_TABLE_G1,
    REPORT_TABLE_G2,
    REPORT_TABLE_G3,
)
from .worst_case import WorstCaseResult, worst_case_decoupling, worst_case_sweep
from .worst_case import _interior_task as _interior_task
from .worst_case import _InteriorTask as _InteriorTask

__all__ = [
    "DEFAULT_PAYLOAD_DISTANCE",
    "REPORT_CONFIGURATIONS",
    "REPORT_TABLE_G1",
    "REPORT_TABLE_G2",
    "REPORT_TABLE_G3",
    "ArmMarginMap",
    "MarginMap",
    "WorstCaseResult",
    "corner_margins_db",
    "corner_signs",
    "coupled_frf",
    "decoupled_frf",
    "decoupled_linear_model",
    "decoupling_loss_error",
    "decoupling_margins_db",
    "linearization_count",
    "margin_map",
    "worst_case_decoupling",
    "worst_case_sweep",
]
