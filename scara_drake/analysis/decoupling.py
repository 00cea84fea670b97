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
"""

from __future__ import annotations

import itertools
import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, InitializeAutoDiff
from pydrake.multibody.tree import RotationalInertia_, SpatialInertia_
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, FirstOrderTaylorApproximation
from scipy.optimize import brentq, minimize

from .. import dynamics
from ..lti.model import LinearModel, validate_freqs
from ..parameters import INERTIAL_FIELDS, LINK_BODIES, REVOLUTE_JOINTS, ScaraParameters
from ..systems.decoupler import make_decoupler
from ..systems.flexible import FlexibleModel, default_flexible_model
from ..systems.plant import make_plant, scara_indices
from .sweeps import ExecutorLike, ProgressLike, map_tasks

__all__ = [
    "DEFAULT_PAYLOAD_DISTANCE",
    "REPORT_CONFIGURATIONS",
    "REPORT_TABLE_G1",
    "REPORT_TABLE_G2",
    "REPORT_TABLE_G3",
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

PI = math.pi

#: The four configurations of Table G.1 (q = [shoulder, elbow, wrist] in rad).
REPORT_CONFIGURATIONS: dict[str, tuple[float, float, float]] = {
    "extended [pi pi pi]": (PI, PI, PI),
    "folded [0 0 0]": (0.0, 0.0, 0.0),
    "[pi/2 pi/2 -pi/2]": (PI / 2, PI / 2, -PI / 2),
    "[pi/4 pi/4 pi/4]": (PI / 4, PI / 4, PI / 4),
}

#: Table G.1 (input to shoulder, worst case, velocity amplitude [dB] at 10 Hz):
#: (error, configuration name) -> (G11, G12, G13).
REPORT_TABLE_G1: dict[tuple[float, str], tuple[float, float, float]] = {
    (0.20, "extended [pi pi pi]"): (-39.0, -37.0, -34.0),
    (0.10, "extended [pi pi pi]"): (-37.0, -43.0, -41.0),
    (0.07, "extended [pi pi pi]"): (-37.0, -47.0, -45.0),
    (0.05, "extended [pi pi pi]"): (-37.0, -90.0, -62.0),
    (0.07, "folded [0 0 0]"): (-38.0, -94.0, -49.0),
    (0.07, "[pi/2 pi/2 -pi/2]"): (-37.0, -68.0, -45.0),
    (0.07, "[pi/4 pi/4 pi/4]"): (-37.0, -62.0, -87.0),
}

#: Table G.2 (extended, 7 %, worst case): input index (0-based: 1 elbow, 2 wrist) ->
#: (Gi1, Gi2, Gi3) [dB] velocity amplitudes at 10 Hz.
REPORT_TABLE_G2: dict[int, tuple[float, float, float]] = {
    1: (-88.0, -36.0, -51.0),
    2: (-118.0, -71.0, -37.0),
}

#: Table G.3 (payload 0.5 kg unknown to the decoupler, 5 % error, extended, worst case):
#: input index (0-based) -> (Gi1, Gi2, Gi3) [dB].
REPORT_TABLE_G3: dict[int, tuple[float, float, float]] = {
    0: (-37.0, -56.0, -37.0),
    1: (-77.0, -37.0, -39.0),
    2: (-111.0, -71.0, -40.0),
}

#: Payload distance from the wrist axis [m] used for App. G.2: the end-effector point R3.
DEFAULT_PAYLOAD_DISTANCE = 0.25

_N_CORNERS = 2 ** len(INERTIAL_FIELDS)
_BLOCK = 64  # corners per sweep task
_INTERIOR_TOL_DB = 1e-6


# --------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------
def _as_q(q: Any, name: str = "q") -> np.ndarray:
    try:
        arr = np.asarray(q, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be 3 real joint angles [rad], got {q!r}") from None
    if arr.shape != (3,):
        raise ValueError(f"{name} must have shape (3,) (shoulder, elbow, wrist), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def _as_freqs(freqs: Any, name: str) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(freqs, dtype=float)) if np.ndim(freqs) == 0 else freqs
    try:
        return validate_freqs(arr)
    except ValueError as err:
        raise ValueError(f"{name}: {err}") from None


def _as_error(error: Any, name: str = "error") -> float:
    try:
        e = float(error)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real fraction (e.g. 0.07), got {error!r}") from None
    if not math.isfinite(e) or e < 0.0:
        raise ValueError(f"{name} must be finite and non-negative, got {error!r}")
    if e >= 1.0:
        raise ValueError(f"{name} must be < 1 (a -100 % mass is not a model), got {error!r}")
    return e


def _as_method(method: Any) -> str:
    if method not in ("batched", "drake"):
        raise ValueError(f"method must be 'batched' or 'drake', got {method!r}")
    return method


def _as_params(params: Any, name: str) -> ScaraParameters:
    if params is None:
        return ScaraParameters.nominal()
    if not isinstance(params, ScaraParameters):
        raise ValueError(f"{name} must be a ScaraParameters or None, got {type(params).__name__}")
    return params


def _as_input_joint(input_joint: Any) -> int | None:
    if input_joint is None:
        return None
    if isinstance(input_joint, str):
        if input_joint not in REVOLUTE_JOINTS:
            raise ValueError(f"input_joint must be one of {REVOLUTE_JOINTS} or 0/1/2, "
                             f"got {input_joint!r}")
        return REVOLUTE_JOINTS.index(input_joint)
    if isinstance(input_joint, bool) or not isinstance(input_joint, (int, np.integer)) \
            or not 0 <= int(input_joint) <= 2:
        raise ValueError(f"input_joint must be None, 0, 1, 2 or a joint name, got {input_joint!r}")
    return int(input_joint)


def _flex_frf(flexible: Any, plant_params: ScaraParameters, freqs: np.ndarray) -> np.ndarray | None:
    """G_flex(jw) [f, 3, 3] for ``flexible`` (False/None, True = default model, a model)."""

    if flexible is None or flexible is False:
        return None
    if flexible is True:
        flexible = default_flexible_model(plant_params)
    if not isinstance(flexible, FlexibleModel):
        raise ValueError(f"flexible must be a bool or a FlexibleModel, got {flexible!r}")
    if flexible.is_empty:
        return None
    return flexible.frf(freqs)


def corner_signs() -> np.ndarray:
    """The 512 sign corners (512, 9) in :data:`INERTIAL_FIELDS` order (App. G.1).

    Row ``k`` is ``itertools.product((-1, 1), repeat=9)``'s k-th pattern (row 0 all -1).
    """
    return np.array(list(itertools.product((-1.0, 1.0), repeat=len(INERTIAL_FIELDS))))


# --------------------------------------------------------------------------------------
# Drake: the decoupled diagram and its fast AutoDiff linearisation
# --------------------------------------------------------------------------------------
def _set_link_inertias(plant: Any, context: Any, params: ScaraParameters, scalar: Any) -> None:
    """Write params' link masses, COMs and inertias into ``context`` (per-context parameters).

    Same convention as ``plant.sdf_text``: COM at ``(L1, 0, 0)``, ``(-L2, 0, 0)``,
    ``(L3, 0, 0)`` in the link frames (link 2 points back, eq. 2.9) and central inertia
    ``diag(I/10, I, I)`` (only Izz enters the planar dynamics).
    """

    spatial, rotational = SpatialInertia_[scalar], RotationalInertia_[scalar]
    p = params
    for name, m, izz, xc in zip(LINK_BODIES, (p.m1, p.m2, p.m3), (p.I1, p.I2, p.I3),
                                (p.L1, -p.L2, p.L3), strict=True):
        body = plant.GetBodyByName(name)
        inertia = spatial.MakeFromCentralInertia(
            float(m), np.array([float(xc), 0.0, 0.0]),
            rotational(float(izz) / 10.0, float(izz), float(izz)))
        body.SetSpatialInertiaInBodyFrame(context, inertia)


def _add_decoupled_scara(builder: Any, plant_params: ScaraParameters,
                         model_params: ScaraParameters):
    """Add plant (continuous, vertical clamped) + bps decoupler, wired q/qd -> decoupler -> tau.

    Returns ``(plant, decoupler, state_demux)``; the decoupler's ``u`` input is left open.
    """


    plant = builder.AddSystem(make_plant(plant_params, vertical="clamped"))
    idx = scara_indices(plant)
    if idx.q_revolute != (0, 1, 2) or idx.v_revolute != (0, 1, 2) or idx.u_revolute != (0, 1, 2):
        raise RuntimeError(f"unexpected joint ordering in the plant: {idx}")
    # Build() of the Python decoupler inspects it symbolically; numpy then reports spurious
    # "invalid value" floating-point flags from the Expression arithmetic.
    with np.errstate(invalid="ignore"):
        dec = builder.AddSystem(make_decoupler(model_params, backend="bps"))
    demux = builder.AddNamedSystem("state_demux", Demultiplexer([3, 3]))
    builder.Connect(plant.get_state_output_port(), demux.get_input_port(0))
    builder.Connect(demux.get_output_port(0), dec.GetInputPort("q"))
    builder.Connect(demux.get_output_port(1), dec.GetInputPort("qd"))
    builder.Connect(dec.GetOutputPort("tau"), plant.get_actuation_input_port())
    return plant, dec, demux


class _DecoupledLinearizer:
    """One Drake diagram (plant + bps decoupler), its AutoDiffXd copy and their contexts.

    Geometry (R1, R2) is fixed at construction; the link inertias of the plant and the
    decoupler's base parameter set are context parameters set per evaluation.
    """

    def __init__(self, R1: float, R2: float) -> None:

        base = ScaraParameters.nominal().replace(R1=R1, R2=R2)
        builder = DiagramBuilder()
        plant, dec, demux = _add_decoupled_scara(builder, base, base)
        builder.ExportInput(dec.GetInputPort("u"), "u")
        builder.ExportOutput(demux.get_output_port(0), "q")
        builder.ExportOutput(dec.GetOutputPort("tau"), "tau")
        with np.errstate(invalid="ignore"):
            diagram = builder.Build()
        diagram.set_name("decoupled_scara")
        self.diagram = diagram
        self._plant_name = plant.get_name()
        self._dec_name = dec.get_name()
        # double route (FirstOrderTaylorApproximation)
        self.context = diagram.CreateDefaultContext()
        self.plant = plant
        self._ct = dec.GetSubsystemByName("computed_torque")
        # AutoDiff route: convert ONCE (the conversion re-inspects the Python decoupler)
        with np.errstate(invalid="ignore"):
            self.diagram_ad = diagram.ToAutoDiffXd()
        self.context_ad = self.diagram_ad.CreateDefaultContext()
        self.plant_ad = self.diagram_ad.GetSubsystemByName(self._plant_name)
        dec_ad = self.diagram_ad.GetSubsystemByName(self._dec_name)
        self._ct_ad = dec_ad.GetSubsystemByName("computed_torque")
        self._plant_ctx_ad = self.diagram_ad.GetMutableSubsystemContext(
            self.plant_ad, self.context_ad)
        self._ct_ctx_ad = dec_ad.GetMutableSubsystemContext(
            self._ct_ad, self.diagram_ad.GetMutableSubsystemContext(dec_ad, self.context_ad))
        # input u = 0 with derivative seeds 6..8 (x takes 0..5): fixed once
        self.diagram_ad.get_input_port(0).FixValue(
            self.context_ad, InitializeAutoDiff(np.zeros(3), 9, 6)[:, 0])
        self._q_port_ad = self.diagram_ad.GetOutputPort("q")
        self._tau_port_ad = self.diagram_ad.GetOutputPort("tau")
        self._ad = AutoDiffXd
        self._init_ad = InitializeAutoDiff
        self._q_set: tuple[float, ...] | None = None
        self._plant_set: tuple[float, ...] | None = None
        self.evaluations = 0

    # ---------------------------------------------------------------- AutoDiff route
    def _set_q(self, q: np.ndarray) -> None:
        key = tuple(q.tolist())
        if key != self._q_set:
            x = np.concatenate([q, np.zeros(3)])
            self.context_ad.SetContinuousState(self._init_ad(x, 9, 0)[:, 0])
            self._q_set = key

    def _set_plant(self, plant_params: ScaraParameters) -> None:
        key = tuple(plant_params.inertial_vector().tolist())
        if key != self._plant_set:
            _set_link_inertias(self.plant_ad, self._plant_ctx_ad, plant_params, self._ad)
            self._plant_set = key

    def linearize(self, q: np.ndarray, plant_params: ScaraParameters,
                  bps_block: np.ndarray) -> tuple[np.ndarray, ...]:
        """Jacobians at rest for each row of ``bps_block`` (K, 6).

        Returns ``A (K,6,6), B (K,6,3), Cq (K,3,6), Dq (K,3,3), Ct (K,3,6), Dt (K,3,3)``
        of ``x' = A x + B u``, ``q = Cq x + Dq u``, ``tau = Ct x + Dt u``.
        """

        self._set_q(q)
        self._set_plant(plant_params)
        k = bps_block.shape[0]
        AB = np.empty((k, 6, 9))
        CDq = np.empty((k, 3, 9))
        CDt = np.empty((k, 3, 9))
        diagram, ctx = self.diagram_ad, self.context_ad
        for r in range(k):
            self._ct_ctx_ad.get_mutable_numeric_parameter(0).SetFromVector(bps_block[r])
            AB[r] = ExtractGradient(diagram.EvalTimeDerivatives(ctx).CopyToVector())
            CDq[r] = ExtractGradient(self._q_port_ad.Eval(ctx))
            CDt[r] = ExtractGradient(self._tau_port_ad.Eval(ctx))
        self.evaluations += k
        return (AB[:, :, :6], AB[:, :, 6:], CDq[:, :, :6], CDq[:, :, 6:],
                CDt[:, :, :6], CDt[:, :, 6:])

    # ---------------------------------------------------------------- Taylor route
    def linearize_taylor(self, q: np.ndarray, plant_params: ScaraParameters,
                         bps: np.ndarray) -> tuple[np.ndarray, ...]:
        """Same Jacobians from Drake's FirstOrderTaylorApproximation (double diagram)."""

        ctx = self.context
        plant_ctx = self.diagram.GetMutableSubsystemContext(self.plant, ctx)
        _set_link_inertias(self.plant, plant_ctx, plant_params, float)
        dec = self.diagram.GetSubsystemByName(self._dec_name)
        ct_ctx = dec.GetMutableSubsystemContext(
            self._ct, self.diagram.GetMutableSubsystemContext(dec, ctx))
        ct_ctx.get_mutable_numeric_parameter(0).SetFromVector(np.asarray(bps, dtype=float))
        ctx.SetContinuousState(np.concatenate([q, np.zeros(3)]))
        self.diagram.get_input_port(0).FixValue(ctx, np.zeros(3))
        out = []
        for port in ("q", "tau"):
            with np.errstate(invalid="ignore"):  # the approximation converts the diagram
                sys = FirstOrderTaylorApproximation(
                    self.diagram, ctx,
                    input_port_index=self.diagram.get_input_port(0).get_index(),
                    output_port_index=self.diagram.GetOutputPort(port).get_index())
            if port == "q":
                out += [sys.A(), sys.B()]
            out += [sys.C(), sys.D()]
        return tuple(np.asarray(m, dtype=float) for m in out)


# Module-level cache of diagrams, one per thread (a Drake context must not be shared by
# threads that run at the same time: a ThreadPoolExecutor gets one diagram per thread).
_LOCAL = threading.local()
_ALL_LINEARIZERS: list[_DecoupledLinearizer] = []


def _get_linearizer(params: ScaraParameters) -> _DecoupledLinearizer:
    """This thread's diagram for the geometry (R1, R2) of ``params`` (built once)."""
    cache = getattr(_LOCAL, "linearizers", None)
    if cache is None:
        cache = _LOCAL.linearizers = {}
    key = (float(params.R1), float(params.R2))
    lin = cache.get(key)
    if lin is None:
        lin = _DecoupledLinearizer(*key)
        cache[key] = lin
        _ALL_LINEARIZERS.append(lin)
    return lin


def linearization_count() -> int:
    """Number of AutoDiff linearisations done in this process (for benchmarks)."""
    return sum(lin.evaluations for lin in _ALL_LINEARIZERS)


# --------------------------------------------------------------------------------------
# vectorised FRFs and margins
# --------------------------------------------------------------------------------------
def _frf_stack(mats: tuple[np.ndarray, ...], freqs: np.ndarray,
               flex: np.ndarray | None) -> np.ndarray:
    """G [K, f, 3, 3] of u -> q (+ G_flex @ (u -> tau)) for K linearisations at once.

    Exact ``C (jwI - A)^-1 B + D``. When all K share A, Cq and Ct (always at rest), the
    resolvent is inverted once per frequency; otherwise one batched solve per corner.
    numpy's own einsum loops are used (not BLAS) so that every process computes the same
    bits.
    """
    A, B, Cq, Dq, Ct, Dt = mats
    jw = 2j * np.pi * freqs
    n_f, n = freqs.size, A.shape[-1]
    eye = np.eye(n)
    shared = (np.array_equal(A, np.broadcast_to(A[0], A.shape))
              and np.array_equal(Cq, np.broadcast_to(Cq[0], Cq.shape))
              and np.array_equal(Ct, np.broadcast_to(Ct[0], Ct.shape)))
    if shared:
        # G_k(f) = H(f) B_k + D_k with H = (Cq + G_flex Ct) (jwI - A)^-1 shared by all k.
        # Per-k products [3f, n] @ [n, 3] stay below OpenBLAS's threading threshold, so
        # the bits do not depend on the number of BLAS threads of the process.
        R = np.linalg.inv(jw[:, None, None] * eye - A[0])            # [f, n, n]
        H = Cq[0] @ R                                                # [f, 3, n]
        if flex is not None:
            H = H + flex @ (Ct[0] @ R)
        H = np.ascontiguousarray(H.reshape(n_f * 3, n))
        G = np.matmul(H[None], B.astype(complex)).reshape(-1, n_f, 3, 3) + Dq[:, None]
        if flex is not None:
            F = np.ascontiguousarray(flex.reshape(n_f * 3, 3))
            G = G + np.matmul(F[None], Dt.astype(complex)).reshape(-1, n_f, 3, 3)
        return G
    else:
        M = jw[None, :, None, None] * eye - A[:, None]               # [K, f, n, n]
        X = np.linalg.solve(M, np.broadcast_to(B[:, None], M.shape[:2] + B.shape[1:])
                            .astype(complex))
        Gq = np.einsum("kij,kfjl->kfil", Cq, X) + Dq[:, None]
        if flex is not None:
            Gt = np.einsum("kij,kfjl->kfil", Ct, X) + Dt[:, None]
    if flex is not None:
        Gq = Gq + np.einsum("fij,kfjl->kfil", flex, Gt)
    return Gq


def _pair_margins(G: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pair margins ``P[k, j, i] = min_f (|G_ii| / |G_ji|)`` [dB] and the argmin frequency.

    ``G`` is [K, f, 3, 3] (output, input); the diagonal ``P[k, i, i]`` is ``+inf``.
    """
    with np.errstate(divide="ignore", invalid="ignore"):             # log10(0); -inf - -inf
        mag = 20.0 * np.log10(np.abs(G))
        diag = np.diagonal(mag, axis1=-2, axis2=-1)                  # [K, f, 3] (input i)
        pair = diag[:, :, None, :] - mag                             # [K, f, j, i]
    pair = np.where(np.isnan(pair), np.inf, pair)
    pair[:, :, np.arange(3), np.arange(3)] = np.inf
    idx = np.argmin(pair, axis=1)                                    # [K, j, i]
    return np.take_along_axis(pair, idx[:, None], axis=1)[:, 0], idx


def decoupling_margins_db(frf: np.ndarray) -> np.ndarray:
    """Per-input decoupling margin ``min_{f, j != i} |G_ii| / |G_ji|`` [dB], shape (3,).

    ``frf`` is one decoupled FRF [f, 3, 3] (output, input), position or velocity alike.
    """
    G = np.asarray(frf)
    if G.ndim != 3 or G.shape[1:] != (3, 3):
        raise ValueError(f"frf must have shape [f, 3, 3], got {G.shape}")
    pair, _ = _pair_margins(G[None])
    return pair[0].min(axis=0)


# --------------------------------------------------------------------------------------
# coupled and decoupled FRFs
# --------------------------------------------------------------------------------------
def _coupled_plant(params: ScaraParameters):
    """This thread's (plant, context) for ``params`` (a few kept, like the linearisers)."""

    cache = getattr(_LOCAL, "coupled", None)
    if cache is None:
        cache = _LOCAL.coupled = {}
    cached = cache.get(params)
    if cached is None:
        plant = make_plant(params, vertical="clamped")
        cached = (plant, plant.CreateDefaultContext())
        if len(cache) >= 16:
            cache.clear()
        cache[params] = cached
    return cached


def coupled_frf(q: Sequence[float], freqs_hz: Any, *, params: ScaraParameters | None = None,
                flexible: Any = False) -> np.ndarray:
    """FRF of the UNdecoupled arm at rest: torque [N m] -> joint angle [rad], [f, 3, 3].

    Drake's ``FirstOrderTaylorApproximation`` of the continuous plant (vertical axis
    clamped) at ``(q, qd = 0)``: the rigid part is ``M(q)^-1 / s^2``. ``flexible=True`` (or a
    :class:`~scara_drake.systems.flexible.FlexibleModel`) adds ``G_flex`` on the diagonal
    (section 2.4). App. B / Fig. 2.2: in the extended configuration ``[pi, pi, pi]`` the
    shoulder torque moves the elbow about twice as much as the shoulder (~6 dB).
    """

    qv = _as_q(q)
    f = _as_freqs(freqs_hz, "freqs_hz")
    p = _as_params(params, "params")
    plant, ctx = _coupled_plant(p)
    ctx.SetContinuousState(np.concatenate([qv, np.zeros(3)]))
    plant.get_actuation_input_port().FixValue(ctx, np.zeros(3))
    lin = FirstOrderTaylorApproximation(
        plant, ctx, input_port_index=plant.get_actuation_input_port().get_index(),
        output_port_index=plant.get_state_output_port().get_index())
    model = LinearModel(lin.A(), lin.B(), np.asarray(lin.C())[:3], np.asarray(lin.D())[:3])
    G = model.frf(f)
    flex = _flex_frf(flexible, p, f)
    return G if flex is None else G + flex


def decoupled_linear_model(q: Sequence[float], *, plant_params: ScaraParameters | None = None,
                           model_params: ScaraParameters | None = None,
                           method: str = "autodiff",
                           include_torque: bool = False) -> LinearModel:
    """Linearisation at rest of plant + computed-torque decoupler, input ``u`` [rad/s^2].

    Outputs ``q`` [rad] (and, with ``include_torque``, the decoupler torque [N m] after
    them). ``method="autodiff"``: the process's AutoDiffXd diagram (converted once; state,
    plant inertias and the decoupler's a1..a6 set in its context, Jacobians from the
    gradients of ``EvalTimeDerivatives`` and of the outputs). ``method="taylor"``: Drake's
    ``FirstOrderTaylorApproximation`` of the double diagram (same numbers, slower).
    With a perfect model ``B = [0; I]``: ``diag(1/s^2)`` (section 6.1).
    """
    qv = _as_q(q)
    plant = _as_params(plant_params, "plant_params")
    model = plant if model_params is None else _as_params(model_params, "model_params")
    if method not in ("autodiff", "taylor"):
        raise ValueError(f"method must be 'autodiff' or 'taylor', got {method!r}")
    lin = _get_linearizer(plant)
    bps = model.bps()
    if method == "autodiff":
        mats = tuple(m[0] for m in lin.linearize(qv, plant, bps[None]))
    else:
        mats = lin.linearize_taylor(qv, plant, bps)
    A, B, Cq, Dq, Ct, Dt = mats
    names_q = tuple(f"q_{n}" for n in REVOLUTE_JOINTS)
    if include_torque:
        C, D = np.vstack([Cq, Ct]), np.vstack([Dq, Dt])
        names = names_q + tuple(f"tau_{n}" for n in REVOLUTE_JOINTS)
    else:
        C, D, names = Cq, Dq, names_q
    return LinearModel(A, B, C, D, input_names=tuple(f"u_{n}" for n in REVOLUTE_JOINTS),
                       output_names=names)


def decoupled_frf(q: Sequence[float], freqs_hz: Any, *,
                  plant_params: ScaraParameters | None = None,
                  model_params: ScaraParameters | None = None,
                  flexible: Any = False) -> np.ndarray:
    """FRF [f, 3, 3] of the decoupled arm at rest: decoupler input u [rad/s^2] -> q [rad].

    ``plant_params``: the true robot (nominal when None); ``model_params``: the decoupler's
    model (= plant_params when None, perfect decoupling: ``diag(1/s^2)``, -71.93 dB at
    10 Hz, section 6.1). Rigid part ``M(q)^-1 M_hat(q) / s^2``; with ``flexible`` the
    resonances act on the decoupler torque: ``+ G_flex(jw) M_hat(q)`` (section 2.4).
    """
    qv = _as_q(q)
    f = _as_freqs(freqs_hz, "freqs_hz")
    plant = _as_params(plant_params, "plant_params")
    model = plant if model_params is None else _as_params(model_params, "model_params")
    lin = _get_linearizer(plant)
    mats = lin.linearize(qv, plant, model.bps()[None])
    return _frf_stack(mats, f, _flex_frf(flexible, plant, f))[0]


# --------------------------------------------------------------------------------------
# sweep tasks (picklable: numbers only)
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _CornerTask:
    q: np.ndarray                 # (3,)
    plant: ScaraParameters
    bps: np.ndarray               # (K, 6) decoupler models
    freqs_hz: np.ndarray          # (f,)
    flex: np.ndarray | None       # (f, 3, 3) or None


def _corner_task(task: _CornerTask) -> tuple[np.ndarray, np.ndarray]:
    """Worker: pair margins [K, 3, 3] (min over frequencies) and their frequency indices."""
    lin = _get_linearizer(task.plant)
    mats = lin.linearize(task.q, task.plant, task.bps)
    return _pair_margins(_frf_stack(mats, task.freqs_hz, task.flex))


def _corner_bps(model: ScaraParameters, error: float) -> np.ndarray:
    return np.array([model.perturbed(error, s).bps() for s in corner_signs()])


def _sweep(configs: np.ndarray, plant: ScaraParameters, model: ScaraParameters, error: float,
           freqs: np.ndarray, flex: np.ndarray | None, executor: ExecutorLike,
           progress: ProgressLike, chunksize: int | None = None,
           label: str = "corners", method: str = "batched") -> tuple[np.ndarray, np.ndarray]:
    """Pair margins [n_cfg, 512, 3, 3] and frequency indices for every config and corner."""
    bps = _corner_bps(model, error)
    if method == "batched":
        tasks = _batch_tasks(configs, plant, bps, freqs, flex, None)
        out = map_tasks(_batch_task, tasks, executor=executor, chunksize=chunksize,
                        progress=progress, label=label, task_seconds=_BATCH_TASK_S)
    else:
        tasks = [_CornerTask(np.array(c, dtype=float), plant, bps[s:s + _BLOCK], freqs, flex)
                 for c in configs for s in range(0, _N_CORNERS, _BLOCK)]
        out = map_tasks(_corner_task, tasks, executor=executor, chunksize=chunksize,
                        progress=progress, label=label, task_seconds=_CORNER_TASK_S)
    pair = np.concatenate([o[0] for o in out]).reshape(len(configs), _N_CORNERS, 3, 3)
    fidx = np.concatenate([o[1] for o in out]).reshape(len(configs), _N_CORNERS, 3, 3)
    return pair, fidx


# --------------------------------------------------------------------------------------
# batched: every corner and configuration at once, from the linearisation's closed form
# --------------------------------------------------------------------------------------
#: Linearised at rest (qd = 0, u = 0), the plant + computed-torque diagram has
#: ``A = [[0, I], [0, 0]]``, ``B = [0; M(q)^-1 M_hat(q)]``, ``q = [I 0] x`` and a torque
#: output ``tau = M_hat(q) u`` (Ct = 0: the bias terms are quadratic in qd), so
#: ``G(jw) = (G_flex(jw) - M(q)^-1 / w^2) M_hat(q)`` -- the same numbers as the per-corner
#: Drake linearisation (tests/test_hardening_scale.py checks 1e-9 dB). ``M_hat`` is linear
#: in the base parameters a1..a6 (eq. C.2): ``M_hat = sum_p a_p Y_p(q)``, so all 512
#: corners are one weighted sum of six matrices per configuration and frequency.
#: Complex entries per task (configurations x corners x frequencies x 9): about 16 MB.
_BATCH_ENTRIES = 1_000_000
#: Estimated serial seconds per task (the automatic executor's job size): a batched task
#: of about 200 configurations x 512 corners takes ~0.05 s; a Drake corner task (64
#: linearisations + FRFs) ~0.03 s.
_BATCH_TASK_S = 0.05
_CORNER_TASK_S = 0.03


@dataclass(frozen=True)
class _BatchTask:
    q: np.ndarray                 # (C, 3) configurations
    plant: ScaraParameters
    bps: np.ndarray               # (K, 6) decoupler models
    freqs_hz: np.ndarray          # (f,)
    flex: np.ndarray | None       # (f, 3, 3) or None
    input_joint: int | None       # with reduce: the margin selected as _select_margin does
    reduce: bool                  # True: margins (C, K) only (the margin map)


def _batch_tasks(configs: np.ndarray, plant: ScaraParameters, bps: np.ndarray,
                 freqs: np.ndarray, flex: np.ndarray | None, input_joint: int | None,
                 reduce: bool = False) -> list[_BatchTask]:
    per = max(1, _BATCH_ENTRIES // (bps.shape[0] * freqs.size * 9))
    return [_BatchTask(np.array(configs[s:s + per], dtype=float), plant, bps, freqs, flex,
                       input_joint, reduce) for s in range(0, len(configs), per)]


def _plant_mass_matrices(plant: ScaraParameters, q: np.ndarray) -> np.ndarray:
    """M(q) [C, 3, 3] of the Drake plant with ``plant``'s parameters (this thread's)."""
    mbp, ctx = _coupled_plant(plant)
    out = np.empty((q.shape[0], 3, 3))
    for c in range(q.shape[0]):
        mbp.SetPositions(ctx, q[c])
        out[c] = mbp.CalcMassMatrix(ctx)
    return out


def _batched_frf(q: np.ndarray, plant: ScaraParameters, bps: np.ndarray, freqs: np.ndarray,
                 flex: np.ndarray | None) -> np.ndarray:
    """G [C, K, f, 3, 3] (u -> q at rest) for configurations q (C, 3) and models bps (K, 6).

    Per configuration two stacks of small products (numpy's matmul: one product per
    configuration, whatever the batch), so a configuration's numbers do not depend on the
    task it is computed in.
    """
    return _combine(_config_terms(q, plant, freqs, flex), bps)


def _config_terms(q: np.ndarray, plant: ScaraParameters, freqs: np.ndarray,
                  flex: np.ndarray | None) -> np.ndarray:
    """W [C, 6, f, 3, 3]: the model-independent factors, ``G = sum_p a_p W[:, p]``."""
    Minv = np.linalg.inv(_plant_mass_matrices(plant, q))                      # [C, 3, 3]
    Y = np.stack([dynamics.mass_matrix(q, e) for e in np.eye(6)], axis=1)     # [C, 6, 3, 3]
    w2 = (2.0 * np.pi * freqs) ** 2
    Q = -Minv[:, None] / w2[None, :, None, None]                              # [C, f, 3, 3]
    if flex is not None:
        Q = Q + flex[None]
        Y = Y.astype(complex)
    return np.matmul(Q[:, None], Y[:, :, None])                               # [C, 6, f, 3, 3]


def _combine(W: np.ndarray, bps: np.ndarray) -> np.ndarray:
    """G [C, K, f, 3, 3] = sum_p bps[k, p] W[c, p] (one small product per configuration)."""
    C, F, K = W.shape[0], W.shape[2], bps.shape[0]
    G = np.matmul(bps.astype(W.dtype)[None], W.reshape(C, 6, F * 9))          # [C, K, f*9]
    return G.reshape(C, K, F, 3, 3)


def _corner_margins(G: np.ndarray, input_joint: int | None) -> np.ndarray:
    """The margin of every corner [C, K] (dB): as ``_select_margin(_pair_margins(G)...)``,
    computed on the ratios |G_ii|^2 / |G_ji|^2 with one logarithm per corner and input."""
    a2 = G.real ** 2 + G.imag ** 2 if np.iscomplexobj(G) else G * G           # [C, K, f, 3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        per_input = []
        for i in range(3):
            r = np.stack([a2[..., i, i] / a2[..., j, i] for j in range(3) if j != i])
            r = np.where(np.isnan(r), np.inf, r)
            per_input.append(r.min(axis=(0, 3)))                              # [C, K]
        ratio = np.stack(per_input, axis=-1)                                  # [C, K, 3]
        margin_db = 10.0 * np.log10(ratio)
    return _select_margin(margin_db, input_joint)


def _batch_task(task: _BatchTask) -> tuple[np.ndarray, ...]:
    """Worker: pair margins and frequency indices [C, K, 3, 3], or (reduce) the selected
    margin of every corner [C, K]."""
    G = _batched_frf(task.q, task.plant, task.bps, task.freqs_hz, task.flex)
    if task.reduce:
        return (_corner_margins(G, task.input_joint),)
    C, K = G.shape[:2]
    pair, idx = _pair_margins(G.reshape((C * K,) + G.shape[2:]))
    return pair.reshape(C, K, 3, 3), idx.reshape(C, K, 3, 3)


@dataclass(frozen=True)
class _InteriorTask:
    q: np.ndarray
    plant: ScaraParameters
    model: ScaraParameters
    error: float
    pair: tuple[int, int]        # (j output, i input)
    freq_hz: float
    flex: np.ndarray | None      # (1, 3, 3)
    x0: np.ndarray               # (9,) start in [-1, 1]^9
    maxiter: int
    method: str = "batched"


def _interior_seconds(method: str, maxiter: int) -> float:
    """Estimated serial seconds of one local search, at most ``maxiter`` L-BFGS-B iterations
    of about 14 evaluations each (a finite-difference gradient over the 9 errors plus the
    line search). Per evaluation, measured on this project's machine: 46 us batched,
    420 us through Drake (a 7 % search at [0, pi/2, 0]: 550 evaluations in 40 iterations,
    0.025 s and 0.23 s)."""
    return maxiter * 14 * (4.6e-5 if method == "batched" else 4.2e-4)


def _interior_task(task: _InteriorTask) -> tuple[float, np.ndarray]:
    """Worker: minimise one pair's ratio |G_ii|/|G_ji| [dB] over the error box (L-BFGS-B)."""

    j, i = task.pair
    freqs = np.array([task.freq_hz])
    if task.method == "batched":
        W = _config_terms(task.q[None], task.plant, freqs, task.flex)

        def frf(bps: np.ndarray) -> np.ndarray:
            return _combine(W, bps)[0, 0, 0]
    else:
        lin = _get_linearizer(task.plant)

        def frf(bps: np.ndarray) -> np.ndarray:
            return _frf_stack(lin.linearize(task.q, task.plant, bps), freqs, task.flex)[0, 0]

    def fun(s: np.ndarray) -> float:
        s = np.clip(s, -1.0, 1.0)
        G = frf(task.model.perturbed(task.error, s).bps()[None])
        with np.errstate(divide="ignore", invalid="ignore"):   # an exact zero: +-inf, nan
            val = float(20.0 * np.log10(abs(G[i, i])) - 20.0 * np.log10(abs(G[j, i])))
        return val if math.isfinite(val) else 1e3

    res = minimize(fun, np.asarray(task.x0, dtype=float), method="L-BFGS-B",
                   bounds=[(-1.0, 1.0)] * len(INERTIAL_FIELDS),
                   options={"maxiter": task.maxiter})
    x = np.clip(res.x, -1.0, 1.0)
    return float(fun(x)), x


# --------------------------------------------------------------------------------------
# worst case
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class WorstCaseResult:
    """Worst corner of the model-error box (App. G.1, Tables G.1-G.3).

    Attributes
    ----------
    error, q, freqs_hz, input_joint
        The question: relative error of the nine model parameters, configuration [rad],
        the frequencies the margin is taken over [Hz], the input considered (None = all).
    signs
        (9,) worst sign pattern, :data:`INERTIAL_FIELDS` order (+1: model parameter too big).
    margin_db
        Decoupling margin at that pattern: min over the considered inputs i, outputs
        ``j != i`` and frequencies of ``|G_ii| / |G_ji|`` [dB]; <= 0 means lost.
    per_input_margin_db
        (3,) the same per input at that pattern.
    all_margins_db
        (512,) margin of every corner (rows of :func:`corner_signs`).
    all_per_input_margins_db
        (512, 3) per-input margins of every corner.
    gains_freq_hz
        The frequency of ``gains_db`` (where the worst margin occurs; ``freqs_hz[0]`` for a
        single frequency).
    gains_db, velocity_gains_db
        (3, 3) ``[output, input]`` magnitudes [dB] of the decoupled position FRF
        (rad per rad/s^2) and velocity FRF (times ``j w``; the report's tables) at the worst
        pattern and ``gains_freq_hz``. Report notation ``Gij`` = ``velocity_gains_db[j-1,
        i-1]`` (see :meth:`report_gains`).
    frf
        [f, 3, 3] decoupled position FRF of the worst pattern at ``freqs_hz``.
    interior_margin_db, interior_signs, interior_worse
        Result of the interior search (None when ``check_interior=False``): the smallest
        margin found inside ``[-1, 1]^9`` by L-BFGS-B, its point, and whether it is below the
        worst corner's by more than 1e-6 dB.
    interior_evaluations
        Number of local searches run (pairs x starts).
    """

    error: float
    q: np.ndarray
    freqs_hz: np.ndarray
    input_joint: int | None
    signs: np.ndarray
    margin_db: float
    per_input_margin_db: np.ndarray
    all_margins_db: np.ndarray
    all_per_input_margins_db: np.ndarray
    gains_freq_hz: float
    gains_db: np.ndarray
    velocity_gains_db: np.ndarray
    frf: np.ndarray
    interior_margin_db: float | None = None
    interior_signs: np.ndarray | None = None
    interior_worse: bool | None = None
    interior_evaluations: int = field(default=0)

    def report_gains(self, input_joint: int | None = None) -> dict[str, float]:
        """Velocity gains in the report's notation ``{"G11": ..., "G12": ...}`` [dB].

        ``Gij`` is input ``i`` to output ``j``; only column ``input_joint`` (default: the
        result's input joint, or all three) is returned.
        """
        cols = ([self.input_joint] if input_joint is None and self.input_joint is not None
                else range(3) if input_joint is None else [_as_input_joint(input_joint)])
        return {f"G{i + 1}{j + 1}": float(self.velocity_gains_db[j, i])
                for i in cols for j in range(3)}


def _select_margin(per_input: np.ndarray, input_joint: int | None) -> np.ndarray:
    return per_input[..., input_joint] if input_joint is not None else per_input.min(axis=-1)


def worst_case_decoupling(
    error: float,
    q: Sequence[float],
    *,
    freq_hz: float | Sequence[float] = 10.0,
    params: ScaraParameters | None = None,
    model_params: ScaraParameters | None = None,
    input_joint: int | str | None = None,
    flexible: Any = False,
    executor: ExecutorLike = None,
    check_interior: bool = True,
    progress: ProgressLike = None,
    n_random_starts: int = 3,
    seed: int = 0,
    interior_maxiter: int = 60,
    method: str = "batched",
) -> WorstCaseResult:
    """Worst of the 512 sign corners of the decoupler's model error (App. G.1).

    The plant keeps ``params`` (nominal when None); the decoupler's model is
    ``(model_params or params).perturbed(error, signs)`` for every sign corner (R1, R2
    exact). Pass ``params=nominal.with_payload(m, DEFAULT_PAYLOAD_DISTANCE)`` and
    ``model_params=nominal`` for a payload the decoupler does not know (App. G.2, Table G.3).

    Parameters
    ----------
    error
        Relative parameter error, ``0 <= error < 1`` (0.07 for the report's 7 %).
    q
        Configuration [rad] (3,).
    freq_hz
        Frequency [Hz] of the tables (10 Hz) or a 1-D grid; the margin is the minimum over it.
    input_joint
        Only this input's column (0/1/2 or "shoulder"/"elbow"/"wrist"; Table G.1 is input
        0, Table G.2 inputs 1 and 2); None takes the minimum over all three.
    flexible
        Add the flexible modes (True: default model of the plant; or a FlexibleModel).
    executor, progress
        See :func:`scara_drake.analysis.sweeps.map_tasks` (None: automatic -- this process
        for jobs of a few seconds, a process pool for large ones; "serial", "threads",
        "processes" or an Executor).
    method
        "batched" (default): every corner at once from the closed form of the
        linearisation at rest, ``G = (G_flex - M^-1 / w^2) M_hat`` (exact: the same numbers
        as Drake's, to round-off); "drake": one Drake AutoDiff linearisation per corner
        (what "batched" is tested against).
    check_interior
        Also minimise each relevant pair ratio ``|G_ii|/|G_ji|`` over the interior of the
        box ``[-1, 1]^9`` (L-BFGS-B, from that pair's worst corner and ``n_random_starts``
        starts drawn with ``numpy.random.default_rng(seed)``), at the frequency where that
        corner's ratio is smallest. The min over pairs of those minima is the margin's
        minimum over the box (exact decomposition of a min of smooth functions).

    Raises
    ------
    ValueError
        Negative or non-finite ``error``, ``q`` not 3 finite numbers, bad ``freq_hz``,
        ``input_joint``, ``flexible``, ``n_random_starts`` or ``interior_maxiter``.
    """
    return worst_case_sweep(
        error, [_as_q(q)], freq_hz=freq_hz, params=params, model_params=model_params,
        input_joint=input_joint, flexible=flexible, executor=executor,
        check_interior=check_interior, progress=progress, n_random_starts=n_random_starts,
        seed=seed, interior_maxiter=interior_maxiter, method=method)[0]


def _as_configs(qs: Any) -> np.ndarray:
    try:
        arr = np.asarray(qs, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"configurations must be an (n, 3) array of angles, got {qs!r}") \
            from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"configurations must have shape (n, 3), got {arr.shape}")
    if arr.shape[0] == 0:
        raise ValueError("configurations is empty")
    if not np.all(np.isfinite(arr)):
        raise ValueError("configurations must be finite")
    return arr


def worst_case_sweep(
    error: float,
    configurations: Sequence[Sequence[float]],
    *,
    freq_hz: float | Sequence[float] = 10.0,
    params: ScaraParameters | None = None,
    model_params: ScaraParameters | None = None,
    input_joint: int | str | None = None,
    flexible: Any = False,
    executor: ExecutorLike = None,
    check_interior: bool = True,
    progress: ProgressLike = None,
    n_random_starts: int = 3,
    seed: int = 0,
    interior_maxiter: int = 60,
    method: str = "batched",
) -> list[WorstCaseResult]:
    """:func:`worst_case_decoupling` for several configurations (n, 3) in one task pool.

    All ``n * 512`` corner linearisations (and then all interior searches) go through one
    :func:`~scara_drake.analysis.sweeps.map_tasks` call each, so a process pool stays busy.
    Returns one :class:`WorstCaseResult` per configuration, in order.
    """
    _as_method(method)
    e = _as_error(error)
    configs = _as_configs(configurations)
    freqs = _as_freqs(freq_hz, "freq_hz")
    plant = _as_params(params, "params")
    model = plant if model_params is None else _as_params(model_params, "model_params")
    ij = _as_input_joint(input_joint)
    if isinstance(n_random_starts, bool) or int(n_random_starts) != n_random_starts \
            or n_random_starts < 0:
        raise ValueError(f"n_random_starts must be a non-negative integer, got {n_random_starts!r}")
    if isinstance(interior_maxiter, bool) or int(interior_maxiter) != interior_maxiter \
            or interior_maxiter < 1:
        raise ValueError(f"interior_maxiter must be a positive integer, got {interior_maxiter!r}")
    flex = _flex_frf(flexible, plant, freqs)
    pair_all, fidx_all = _sweep(configs, plant, model, e, freqs, flex, executor, progress,
                                method=method)
    corners = corner_signs()
    inputs = [ij] if ij is not None else [0, 1, 2]
    rng = np.random.default_rng(seed)
    partial = []
    interior_tasks: list[list[_InteriorTask]] = []
    for c, qv in enumerate(configs):
        pair, fidx = pair_all[c], fidx_all[c]                         # [512, j, i]
        per_input = pair.min(axis=1)                                  # [512, i]
        margins = _select_margin(per_input, ij)
        k = int(np.argmin(margins))
        i_star = inputs[int(np.argmin(per_input[k, inputs]))]
        j_star = int(np.argmin(pair[k, :, i_star]))
        f_star = float(freqs[fidx[k, j_star, i_star]])
        partial.append((qv, per_input, margins, k, f_star))
        tasks = []
        if check_interior and e > 0.0:
            for i in inputs:
                for j in range(3):
                    if j == i:
                        continue
                    kc = int(np.argmin(pair[:, j, i]))
                    fi = int(fidx[kc, j, i])
                    fl = None if flex is None else flex[[fi]]
                    starts = [corners[kc]] + [rng.uniform(-1.0, 1.0, len(INERTIAL_FIELDS))
                                              for _ in range(int(n_random_starts))]
                    tasks += [_InteriorTask(qv, plant, model, e, (j, i), float(freqs[fi]), fl,
                                            x0, int(interior_maxiter), method)
                              for x0 in starts]
        interior_tasks.append(tasks)
    flat = [t for tasks in interior_tasks for t in tasks]
    flat_res = map_tasks(_interior_task, flat, executor=executor, chunksize=1,
                         progress=progress, label="interior",
                         task_seconds=_interior_seconds(method, interior_maxiter)) \
        if flat else []

    results = []
    pos = 0
    for c, (qv, per_input, margins, k, f_star) in enumerate(partial):
        signs = corners[k]
        frf = decoupled_frf(qv, freqs, plant_params=plant, model_params=model.perturbed(e, signs),
                            flexible=flexible)
        g = frf[int(np.argmin(np.abs(freqs - f_star)))]
        with np.errstate(divide="ignore"):
            gains_db = 20.0 * np.log10(np.abs(g))
            vel_db = 20.0 * np.log10(np.abs(g) * 2.0 * np.pi * f_star)
        n_t = len(interior_tasks[c])
        interior_margin = interior_signs = interior_worse = None
        if n_t:
            res = flat_res[pos:pos + n_t]
            pos += n_t
            best = int(np.argmin([r[0] for r in res]))
            interior_margin = float(res[best][0])
            interior_signs = res[best][1]
            interior_worse = bool(interior_margin < float(margins[k]) - _INTERIOR_TOL_DB)
        results.append(WorstCaseResult(
            error=e, q=qv.copy(), freqs_hz=freqs, input_joint=ij, signs=signs,
            margin_db=float(margins[k]), per_input_margin_db=per_input[k].copy(),
            all_margins_db=margins, all_per_input_margins_db=per_input,
            gains_freq_hz=f_star, gains_db=gains_db, velocity_gains_db=vel_db, frf=frf,
            interior_margin_db=interior_margin, interior_signs=interior_signs,
            interior_worse=interior_worse, interior_evaluations=n_t))
    return results


# --------------------------------------------------------------------------------------
# beyond the report: margin maps and the decoupling-loss error level
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class MarginMap:
    """Worst-case (corner) margin over elbow x wrist angles.

    ``margins_db[a, b]`` belongs to ``q = (q1, q2_grid[a], q3_grid[b])``; ``signs[a, b]`` is
    the worst sign pattern there. The shoulder angle q1 does not enter the dynamics.
    """

    error: float
    q1: float
    q2_grid: np.ndarray
    q3_grid: np.ndarray
    input_joint: int | None
    margins_db: np.ndarray
    signs: np.ndarray

    def worst(self) -> tuple[float, float, float]:
        """(margin [dB], q2, q3) of the worst grid point."""
        a, b = np.unravel_index(int(np.argmin(self.margins_db)), self.margins_db.shape)
        return float(self.margins_db[a, b]), float(self.q2_grid[a]), float(self.q3_grid[b])


def _as_grid(x: Any, name: str) -> np.ndarray:
    try:
        arr = np.atleast_1d(np.asarray(x, dtype=float))
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a 1-D array of angles [rad], got {x!r}") from None
    if arr.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"{name} is empty")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return arr


def margin_map(
    error: float,
    q2_grid: Sequence[float],
    q3_grid: Sequence[float],
    *,
    q1: float = 0.0,
    freq_hz: float | Sequence[float] = 10.0,
    params: ScaraParameters | None = None,
    model_params: ScaraParameters | None = None,
    input_joint: int | str | None = None,
    flexible: Any = False,
    executor: ExecutorLike = None,
    progress: ProgressLike = None,
    method: str = "batched",
) -> MarginMap:
    """Worst-case corner margin (as :func:`worst_case_decoupling`) on an elbow x wrist grid.

    All ``len(q2_grid) * len(q3_grid) * 512`` corners go through one
    :func:`~scara_drake.analysis.sweeps.map_tasks` call. With the default
    ``method="batched"`` (see :func:`worst_case_decoupling`) a 72 x 72 grid (5-degree steps,
    2.65 million corners) at one frequency takes a few seconds in one process
    (``scripts/bench_sweeps.py`` prints ``map_seconds``); ``method="drake"`` linearises
    every corner with Drake (about 13 minutes for that grid).
    """
    _as_method(method)
    e = _as_error(error)
    g2, g3 = _as_grid(q2_grid, "q2_grid"), _as_grid(q3_grid, "q3_grid")
    try:
        q1f = float(q1)
    except (TypeError, ValueError):
        raise ValueError(f"q1 must be a real angle, got {q1!r}") from None
    if not math.isfinite(q1f):
        raise ValueError(f"q1 must be finite, got {q1!r}")
    freqs = _as_freqs(freq_hz, "freq_hz")
    plant = _as_params(params, "params")
    model = plant if model_params is None else _as_params(model_params, "model_params")
    ij = _as_input_joint(input_joint)
    flex = _flex_frf(flexible, plant, freqs)
    configs = np.array([(q1f, a, b) for a in g2 for b in g3])
    if method == "batched":
        margins = _batched_margins(configs, plant, model, e, freqs, flex, ij, executor,
                                   progress, "margin map")                # [cfg, 512]
    else:
        pair, _ = _sweep(configs, plant, model, e, freqs, flex, executor, progress,
                         label="margin map", method=method)
        margins = _select_margin(pair.min(axis=2), ij)                 # [cfg, 512]
    worst = np.argmin(margins, axis=1)
    shape = (g2.size, g3.size)
    return MarginMap(error=e, q1=q1f, q2_grid=g2, q3_grid=g3, input_joint=ij,
                     margins_db=margins[np.arange(len(configs)), worst].reshape(shape),
                     signs=corner_signs()[worst].reshape(shape + (9,)))


def _batched_margins(configs: np.ndarray, plant: ScaraParameters, model: ScaraParameters,
                     error: float, freqs: np.ndarray, flex: np.ndarray | None,
                     input_joint: int | None, executor: ExecutorLike, progress: ProgressLike,
                     label: str) -> np.ndarray:
    """The margin [dB] of every corner at every configuration, [n_cfg, 512] (batched)."""
    tasks = _batch_tasks(configs, plant, _corner_bps(model, error), freqs, flex, input_joint,
                         reduce=True)
    out = map_tasks(_batch_task, tasks, executor=executor, progress=progress, label=label,
                    task_seconds=_BATCH_TASK_S)
    return np.concatenate([o[0] for o in out])


def corner_margins_db(
    error: float,
    configurations: Sequence[Sequence[float]],
    *,
    freq_hz: float | Sequence[float] = 10.0,
    params: ScaraParameters | None = None,
    model_params: ScaraParameters | None = None,
    input_joint: int | str | None = None,
    flexible: Any = False,
    executor: ExecutorLike = None,
    progress: ProgressLike = None,
) -> np.ndarray:
    """The decoupling margin [dB] of all 512 sign corners at every configuration, shape
    (n, 512) (rows of :func:`corner_signs`), as :func:`worst_case_decoupling` defines it.

    Batched (the closed form of the linearisation at rest): every corner and configuration
    at once, with nothing else computed -- e.g. the worst corner along a motion's path is
    ``corner_signs()[corner_margins_db(e, path).min(axis=0).argmin()]``.
    """
    e = _as_error(error)
    configs = _as_configs(configurations)
    freqs = _as_freqs(freq_hz, "freq_hz")
    plant = _as_params(params, "params")
    model = plant if model_params is None else _as_params(model_params, "model_params")
    ij = _as_input_joint(input_joint)
    flex = _flex_frf(flexible, plant, freqs)
    return _batched_margins(configs, plant, model, e, freqs, flex, ij, executor, progress,
                            "corners")


def decoupling_loss_error(
    q: Sequence[float],
    *,
    freq_hz: float | Sequence[float] = 10.0,
    params: ScaraParameters | None = None,
    model_params: ScaraParameters | None = None,
    input_joint: int | str | None = None,
    flexible: Any = False,
    bracket: tuple[float, float] = (1e-4, 0.5),
    xtol: float = 1e-4,
    executor: ExecutorLike = None,
    progress: ProgressLike = None,
    method: str = "batched",
) -> float:
    """Error level at which the worst-case corner margin at ``q`` crosses 0 dB.

    Root of ``e -> worst_case_decoupling(e, q, ...).margin_db`` by Brent's method on
    ``log e`` inside ``bracket`` (each evaluation is a 512-corner sweep). Returns
    ``bracket[0]`` when the margin is already <= 0 there (e.g. an unknown payload) and
    ``math.inf`` when it stays > 0 up to ``bracket[1]``.
    """

    _as_method(method)
    qv = _as_q(q)
    try:
        lo, hi = (float(b) for b in bracket)
    except (TypeError, ValueError):
        raise ValueError(f"bracket must be two error levels (lo, hi), got {bracket!r}") from None
    _as_error(lo, "bracket[0]")
    _as_error(hi, "bracket[1]")
    if not 0.0 < lo < hi:
        raise ValueError(f"bracket must satisfy 0 < lo < hi, got {bracket!r}")
    if not (math.isfinite(xtol) and xtol > 0):
        raise ValueError(f"xtol must be positive, got {xtol!r}")
    freqs = _as_freqs(freq_hz, "freq_hz")
    plant = _as_params(params, "params")
    model = plant if model_params is None else _as_params(model_params, "model_params")
    ij = _as_input_joint(input_joint)
    flex = _flex_frf(flexible, plant, freqs)

    def margin(log_e: float) -> float:
        pair, _ = _sweep(qv[None], plant, model, math.exp(log_e), freqs, flex, executor,
                         progress, label="loss error", method=method)
        return float(_select_margin(pair[0].min(axis=1), ij).min())

    m_lo, m_hi = margin(math.log(lo)), margin(math.log(hi))
    if m_lo <= 0.0:
        return lo
    if m_hi > 0.0:
        return math.inf
    root = brentq(margin, math.log(lo), math.log(hi), xtol=xtol / hi, maxiter=60)
    return float(math.exp(root))
