"""Passivity-based control (report section 8.2, recommended there; Slotine and Li).

Unlike computed torque (eq. 3.1) the law does not cancel the dynamics; it uses the passivity
of the rigid arm (``M' - 2 C`` skew-symmetric). With ``q~ = q - q_ref``:

    q'_r  = q'_ref - Lambda q~          (reference velocity)
    q''_r = q''_ref - Lambda q~'
    s     = q' - q'_r = q~' + Lambda q~  (sliding variable)
    tau   = M_hat(q) q''_r + C_hat(q, q') q'_r - K_D s         (no gravity: vertical axes)
          = Y(q, q', q'_r, q''_r) a_hat - K_D s

with the base parameter set a_hat (eq. 2.4) and the Slotine-Li regressor
:func:`scara_drake.dynamics.passivity_regressor` (built from the eq. 2.5 regressor). Drake
has no Coriolis matrix; ``C(q, v) w`` is the polarisation of the BPS bias of App. C
(:func:`scara_drake.dynamics.coriolis`), the Christoffel form for which ``M' - 2 C`` is
skew-symmetric.

The adaptive version (Slotine-Li) updates a_hat' = -Gamma Y^T s on the six base parameters;
with V = 1/2 s^T M s + 1/2 a~^T Gamma^-1 a~ (a~ = a_hat - a) a perfect-structure model gives
V' = -s^T K_D s <= 0. Neither M_hat^-1 nor the measured acceleration is needed (the two
objections the report raises against eq. 3.17). The estimate is projected onto
:class:`~scara_drake.systems._laws.BpsBounds` (physically valid estimates; the projection
keeps V' <= 0).

Damping: ``K_D = k_D diag(M_model(q))`` with a rate ``damping_rate`` k_D [1/s] and the
controller's (fixed) model inertia, so that the s-loop M s' = -K_D s has the same
bandwidth in every configuration (V' = -s^T K_D(q) s <= 0 still holds, K_D(q) > 0); or a
constant ``kd`` [N m s/rad]. With perfect model the error dynamics are the cascade
s' = -k_D s (approximately, M nearly diagonal), q~' = -Lambda q~ + s: poles -k_D and
-Lambda. :func:`scara_drake.systems.inner_loops.passivity_gains` maps the outer loop's
wd and zeta onto them (equal bandwidth).

Both are stateless (passivity) or discrete at the servo period (adaptive) and are evaluated
at the samples behind the servo hold.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_, NumericParameterIndex
from pydrake.systems.scalar_conversion import TemplateSystem

from .. import dynamics
from ..parameters import ScaraParameters
from ._laws import (
    BpsBounds,
    adaptation_setup,
    as_estimate,
    as_model_params,
    check_adaptation_velocity,
    check_period,
    positive_vector,
    solve3,
)

__all__ = ["AdaptivePassivity", "AdaptivePassivity_", "Passivity", "Passivity_",
           "PassivityDesign", "make_adaptive_passivity", "make_passivity"]

_INPUTS = ("q", "qd", "q_ref", "qd_ref", "qdd_ref")


@dataclass(frozen=True)
class PassivityDesign:
    """Gains and model of a Slotine-Li law.

    ``Lambda`` [1/s]; ``damping_rate`` k_D [1/s] (K_D = k_D diag(M(q; a_design))) or ``kd``
    [N m s/rad] (constant K_D), exactly one of them; ``a_design`` the model used for K_D(q)
    (and the fixed law's parameters); ``gamma`` the diagonal of Gamma, ``bounds`` the
    projection set and ``a0`` the initial estimate (adaptive only; None: ``a_design``);
    ``period`` [s].
    """

    Lambda: tuple[float, ...]
    damping_rate: tuple[float, ...] | None
    kd: tuple[float, ...] | None
    a_design: tuple[float, ...]
    period: float
    gamma: tuple[float, ...] | None = None
    bounds: BpsBounds | None = None
    a0: tuple[float, ...] | None = None
    #: "diagonal": K_D = k_D diag(M(q)); "inertia": K_D = M(q) diag(k_D) (module docstring)
    damping: str = "diagonal"
    #: the velocity the adaptive update reads: "feedback" (``qd``) or "raw" (``qd_raw``)
    adaptation_velocity: str = "feedback"

    def K_D(self, q, a_model=None) -> np.ndarray:
        """The damping matrix K_D(q) [N m s/rad] from the model ``a_model`` (default
        ``a_design``): diagonal, or M(q) diag(k_D) for ``damping="inertia"``."""
        if self.kd is not None:
            return np.diag(self.kd)
        a = np.asarray(self.a_design if a_model is None else a_model)
        M = dynamics.mass_matrix(q, a)
        if self.damping == "inertia":
            return M * np.asarray(self.damping_rate)[None, :]
        return np.diag(np.asarray(self.damping_rate) * np.diagonal(M))

    def references(self, q, qd, q_ref, qd_ref, qdd_ref):
        """(q'_r, q''_r, s) of the law."""
        lam = np.asarray(self.Lambda)
        qt, qtd = q - q_ref, qd - qd_ref
        qd_r = qd_ref - lam * qt
        qdd_r = qdd_ref - lam * qtd
        return qd_r, qdd_r, qtd + lam * qt

    def lyapunov(self, s: np.ndarray, M: np.ndarray, a_hat: np.ndarray,
                 a_true: np.ndarray) -> np.ndarray:
        """V = 1/2 s^T M s + 1/2 a~^T Gamma^-1 a~ for rows of s, M (n, 3, 3), a_hat."""
        at = np.atleast_2d(a_hat) - np.atleast_2d(a_true)
        g = np.ones(6) if self.gamma is None else np.asarray(self.gamma)
        return 0.5 * np.einsum("ni,nij,nj->n", np.atleast_2d(s), np.asarray(M).reshape(-1, 3, 3),
                               np.atleast_2d(s)) + 0.5 * np.einsum("ni,ni->n", at / g, at)


def _check_inertia_damping(a: np.ndarray, rate: np.ndarray) -> None:
    """K_D = M(q) R is a damping (s^T K_D s > 0, so V' <= 0) where M R + R M > 0: checked
    on the elbow/wrist grid of 5-degree steps (M does not depend on the shoulder angle)."""
    g = np.radians(np.arange(-180.0, 180.0, 5.0))
    q2, q3 = (x.ravel() for x in np.meshgrid(g, g))
    M = dynamics.mass_matrix(np.column_stack([np.zeros_like(q2), q2, q3]), a)
    MR = M * rate[None, None, :]
    worst = np.linalg.eigvalsh(MR + np.swapaxes(MR, 1, 2))[:, 0].min()
    if worst <= 0:
        raise ValueError(f"damping='inertia' with damping_rate={rate.tolist()} is no damping "
                         f"everywhere: M(q) R + R M(q) is indefinite (smallest eigenvalue "
                         f"{worst:.3g}); the rates are too far apart, use damping='diagonal'")


def _design(model_params, period, Lambda, damping_rate, kd, gamma=None, bounds=None,
            damping="diagonal", adaptation_velocity="feedback") -> PassivityDesign:
    params = as_model_params(model_params)
    T = check_period(period)
    lam = positive_vector("Lambda", Lambda)
    if (damping_rate is None) == (kd is None):
        raise ValueError("give exactly one of damping_rate [1/s] (K_D = k_D diag M(q)) and "
                         f"kd [N m s/rad], got damping_rate={damping_rate!r}, kd={kd!r}")
    rate = None if damping_rate is None else tuple(positive_vector("damping_rate",
                                                                   damping_rate).tolist())
    kdv = None if kd is None else tuple(positive_vector("kd", kd).tolist())
    if damping not in ("diagonal", "inertia"):
        raise ValueError(f"damping must be 'diagonal' or 'inertia', got {damping!r}")
    if damping == "inertia":
        if rate is None:
            raise ValueError("damping='inertia' (K_D = M(q) diag(k_D)) needs damping_rate, "
                             f"not kd={kd!r}")
        _check_inertia_damping(params.bps(), np.asarray(rate))
    check_adaptation_velocity(adaptation_velocity)
    return PassivityDesign(tuple(lam.tolist()), rate, kdv, tuple(params.bps().tolist()), T,
                           gamma, bounds, damping=damping,
                           adaptation_velocity=adaptation_velocity)


def _tau(design: PassivityDesign, a, a_model, q, qd, q_ref, qd_ref, qdd_ref):
    qd_r, qdd_r, s = design.references(q, qd, q_ref, qd_ref, qdd_ref)
    tau = dynamics.mass_matrix(q, a) @ qdd_r + dynamics.coriolis(q, qd, qd_r, a) \
        - design.K_D(q, a_model) @ s
    return tau, qd_r, qdd_r, s


def _model_acceleration(design: PassivityDesign, a, a_model, q, qd, q_ref, qd_ref, qdd_ref):
    """q'' that the law's torque gives the robot of its model ``a`` (the ``qdd_model``
    output): M_hat^-1 (tau - C_hat(q, q') q') = q''_r - M_hat^-1 (K_D + C_hat(q, q')) s."""
    _, qdd_r, s = design.references(q, qd, q_ref, qd_ref, qdd_ref)
    damp = design.K_D(q, a_model) @ s + dynamics.coriolis(q, qd, s, a)
    return qdd_r - solve3(dynamics.mass_matrix(q, a), damp)


@TemplateSystem.define("Passivity_")
def Passivity_(T):
    class Impl(LeafSystem_[T]):
        """Slotine-Li: tau = M_hat q''_r + C_hat(q, q') q'_r - K_D s (fixed model)."""

        def _construct(self, design: PassivityDesign, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.design = design
            self._in = {n: self.DeclareVectorInputPort(n, 3) for n in _INPUTS}
            self._a = self.DeclareNumericParameter(BasicVector_[T](np.array(design.a_design)))
            # tau reads every input and the model (declared: no symbolic probe at Build())
            deps = {p.ticket() for p in self._in.values()}
            deps.add(self.numeric_parameter_ticket(NumericParameterIndex(self._a)))
            self.DeclareVectorOutputPort("tau", 3, self._calc_tau, prerequisites_of_calc=deps)
            self.DeclareVectorOutputPort("qdd_model", 3, self._calc_qdd,
                                         prerequisites_of_calc=deps)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.design, converter=converter)

        def _calc_tau(self, context, output):
            a = context.get_numeric_parameter(self._a).CopyToVector()
            v = [self._in[n].Eval(context) for n in _INPUTS]
            output.SetFromVector(_tau(self.design, a, a, *v)[0])

        def _calc_qdd(self, context, output):
            a = context.get_numeric_parameter(self._a).CopyToVector()
            v = [self._in[n].Eval(context) for n in _INPUTS]
            output.SetFromVector(_model_acceleration(self.design, a, a, *v))

    return Impl


Passivity = Passivity_[None]


@TemplateSystem.define("AdaptivePassivity_")
def AdaptivePassivity_(T):
    class Impl(LeafSystem_[T]):
        """Adaptive Slotine-Li: tau = Y a_hat - K_D s, a_hat' = -Gamma Y^T s (projected)."""

        def _construct(self, design: PassivityDesign, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.design = design
            self._in = {n: self.DeclareVectorInputPort(n, 3) for n in _INPUTS}
            self._qd_adapt = self._in["qd"] if design.adaptation_velocity == "feedback" \
                else self.DeclareVectorInputPort("qd_raw", 3)
            a0 = design.a_design if design.a0 is None else design.a0
            self._x = self.DeclareDiscreteState(BasicVector_[T](np.array(a0)))
            # the model of K_D(q) (fixed during a run; a parameter so that one built
            # system serves several models)
            self._a_model = self.DeclareNumericParameter(
                BasicVector_[T](np.array(design.a_design)))
            self.DeclarePeriodicDiscreteUpdateEvent(design.period, 0.0, self._update)
            deps = {p.ticket() for p in self._in.values()}
            deps |= {self.xd_ticket(),
                     self.numeric_parameter_ticket(NumericParameterIndex(self._a_model))}
            self.DeclareVectorOutputPort("tau", 3, self._calc_tau, prerequisites_of_calc=deps)
            self.DeclareVectorOutputPort("bps_estimate", 6, self._calc_a,
                                         prerequisites_of_calc={self.xd_ticket()})
            self.DeclareVectorOutputPort("qdd_model", 3, self._calc_qdd,
                                         prerequisites_of_calc=deps)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.design, converter=converter)

        def _inputs(self, context):
            return [self._in[n].Eval(context) for n in _INPUTS]

        def _calc_tau(self, context, output):
            a = context.get_discrete_state(self._x).CopyToVector()
            a_model = context.get_numeric_parameter(self._a_model).CopyToVector()
            output.SetFromVector(_tau(self.design, a, a_model, *self._inputs(context))[0])

        def _calc_a(self, context, output):
            output.SetFromVector(context.get_discrete_state(self._x).CopyToVector())

        def _calc_qdd(self, context, output):
            a = context.get_discrete_state(self._x).CopyToVector()
            a_model = context.get_numeric_parameter(self._a_model).CopyToVector()
            output.SetFromVector(_model_acceleration(self.design, a, a_model,
                                                     *self._inputs(context)))

        def _update(self, context, discrete_state):
            d = self.design
            a = context.get_discrete_state(self._x).CopyToVector()
            q, _, q_ref, qd_ref, qdd_ref = self._inputs(context)
            qd = self._qd_adapt.Eval(context)
            qd_r, qdd_r, s = d.references(q, qd, q_ref, qd_ref, qdd_ref)
            Y = dynamics.passivity_regressor(q, qd, qd_r, qdd_r)
            a_new = a - d.period * np.asarray(d.gamma) * (Y.T @ s)
            if d.bounds is not None and a_new.dtype != object:
                a_new = d.bounds.project(a_new, q, np.asarray(d.gamma))
            discrete_state.get_mutable_vector(self._x).SetFromVector(a_new)

    return Impl


AdaptivePassivity = AdaptivePassivity_[None]


def make_passivity(*, model_params: ScaraParameters, period: float, Lambda: Sequence[float],
                   damping_rate: Sequence[float] | None = None,
                   kd: Sequence[float] | None = None, damping: str = "diagonal",
                   name: str = "decoupler") -> LeafSystem_:
    """The Slotine-Li passivity-based law (ch. 8.2) as a named Drake system.

    ``model_params``: the controller's model (a1..a6 a numeric parameter of the context);
    ``Lambda`` [1/s] and one of ``damping_rate`` [1/s] / ``kd`` [N m s/rad] (module
    docstring); ``period`` [s] the servo period (the law is static and evaluated behind the
    hold). Ports (size 3): inputs ``q`` [rad], ``qd`` [rad/s] (feedback), ``q_ref`` [rad],
    ``qd_ref`` [rad/s], ``qdd_ref`` [rad/s^2] (planner); output ``tau`` [N m]. Converts to
    AutoDiffXd (linearisation).
    """
    system = Passivity(_design(model_params, period, Lambda, damping_rate, kd,
                               damping=damping))
    system.set_name(name)
    return system


def make_adaptive_passivity(*, model_params: ScaraParameters, period: float,
                            Lambda: Sequence[float],
                            damping_rate: Sequence[float] | None = None,
                            kd: Sequence[float] | None = None,
                            adaptation_rate: float = 500.0,
                            bounds: BpsBounds | None | str = "default",
                            initial_estimate: Sequence[float] | None = None,
                            damping: str = "diagonal", adaptation_velocity: str = "feedback",
                            name: str = "decoupler") -> LeafSystem_:
    """The adaptive Slotine-Li law on the six base parameters as a named Drake system.

    As :func:`make_passivity`, plus ``adaptation_rate`` (Gamma = rate * diag(a_model)^2,
    every parameter adapting at the same relative rate) and ``bounds`` (the projection set;
    "default": :meth:`BpsBounds.around` the model; None: no projection). Discrete at
    ``period``: a_hat[n+1] = Proj(a_hat[n] - T Gamma Y[n]^T s[n]). Outputs ``tau`` [N m] and
    ``bps_estimate`` (6) [kg m^2]; ``system.design.lyapunov`` evaluates V.
    ``initial_estimate`` (6) starts a_hat elsewhere than at the model (a warm start); K_D,
    Gamma and the bounds stay the model's.
    """
    params = as_model_params(model_params)
    rate, box = adaptation_setup(params, adaptation_rate, bounds)
    gamma = tuple((rate * params.bps() ** 2).tolist())
    design = _design(params, period, Lambda, damping_rate, kd, gamma, box, damping,
                     adaptation_velocity)
    if initial_estimate is not None:
        design = dataclasses.replace(design, a0=tuple(as_estimate(initial_estimate).tolist()))
    system = AdaptivePassivity(design)
    system.set_name(name)
    return system
