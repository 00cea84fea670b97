"""Coupled and decoupled FRFs from Drake's linearisation (App. B, eq. 3.1, App. G).

ONE Drake diagram per process and thread (continuous plant with the vertical axis clamped +
the ``bps`` computed-torque decoupler), converted to AutoDiffXd once and linearised at rest;
the FRF stack and the pair margins of many decoupler models at once.
"""

from __future__ import annotations

import itertools
import threading
from collections.abc import Sequence
from typing import Any

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, InitializeAutoDiff
from pydrake.multibody.tree import RotationalInertia_, SpatialInertia_
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, FirstOrderTaylorApproximation

from ...lti.model import LinearModel
from ...parameters import INERTIAL_FIELDS, LINK_BODIES, REVOLUTE_JOINTS, ScaraParameters
from ...systems.decoupler import make_decoupler
from ...systems.flexible import FlexibleModel, default_flexible_model
from ...systems.plant import make_plant, scara_indices
from ._checks import _as_freqs, _as_params, _as_q
from .arms import arm_coupled_frf, arm_decoupled_frf, is_arm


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
    ``params`` may be an :class:`~scara_drake.arm.Arm` (any arm, [f, n, n], with gravity's
    stiffness: :func:`.arms.arm_coupled_frf`).
    """
    if is_arm(params):
        return arm_coupled_frf(params, q, freqs_hz, flexible=flexible)
    p = _as_params(params, "params")
    qv = _as_q(q, p)
    f = _as_freqs(freqs_hz, "freqs_hz")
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
    plant = _as_params(plant_params, "plant_params")
    qv = _as_q(q, plant)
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
    ``plant_params`` / ``model_params`` may be :class:`~scara_drake.arm.Arm` objects (any
    arm, [f, n, n]: :func:`.arms.arm_decoupled_frf`).
    """
    if is_arm(plant_params, model_params):
        return arm_decoupled_frf(plant_params if plant_params is not None else model_params,
                                 model_params, q, freqs_hz, flexible=flexible)
    plant = _as_params(plant_params, "plant_params")
    qv = _as_q(q, plant)
    f = _as_freqs(freqs_hz, "freqs_hz")
    model = plant if model_params is None else _as_params(model_params, "model_params")
    lin = _get_linearizer(plant)
    mats = lin.linearize(qv, plant, model.bps()[None])
    return _frf_stack(mats, f, _flex_frf(flexible, plant, f))[0]

