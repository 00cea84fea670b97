"""Adaptive computed torque (report section 3.1.1, eqs. 3.12-3.18; Craig, Hsu and Sastry).

The decoupler ``tau = M(q; a_hat) u + h(q, qd; a_hat)`` (eq. 3.12) with the base parameter
estimate a_hat of eq. 2.4 adapted online. With e = q_ref - q and the outer loop
``u = qdd_ref + K_D e' + K_P e`` the error obeys (eq. 3.13)

    x' = A x + B Phi a_tilde,   x = [e; e'],  A = [[0, I], [-K_P, -K_D]],  B = [0; I],
    Phi = M(q; a_hat)^-1 Y(q, q', q''),   a_tilde = a - a_hat,

with Y the regressor of eq. 2.5. P solves A^T P + P A = -Q (eq. 3.14, scipy), and with
V = x^T P x + a_tilde^T Gamma a_tilde (eq. 3.15) the update

    a_hat' = Gamma^-1 Phi^T B^T P x                                   (eq. 3.17)

gives V' = -x^T Q x (eq. 3.18). (The extracted eq. 3.17 reads "a' = -Gamma^-1 Phi^T B^T P e"
with its accent lost: it is the update of a_tilde = a - a_hat, as eq. 3.16 needs, i.e.
a_hat' = +Gamma^-1 ...; the report's factors 1/2 and 2 are absorbed in Gamma.)

The report's two objections (end of 3.1.1) and what this implementation does about them:

1. *The inverse of the estimated inertia online.* It is a 3 x 3 solve (a few microseconds;
   ``scripts/compare_controllers.py`` prints the cost per control step). What can really
   go wrong is an estimate whose M_hat is singular or indefinite: the estimate is projected
   after every update onto :class:`~scara_drake.systems._laws.BpsBounds` (a box of
   physically plausible a1..a6 and lambda_min(M_hat(q)) >= a floor). The projection is onto
   convex sets that contain the true parameters, so it does not break the Lyapunov
   argument.
2. *The acceleration needed in Y.* Only positions are measured. The law estimates q'' from
   the velocity it is given (the outer loop's backward difference or observer) by a
   backward difference and a first-order low-pass at ``accel_filter_hz``; the lag and noise
   of that estimate are what the adaptation pays (tests and the comparison measure it).
   :mod:`scara_drake.systems.passivity`'s adaptive Slotine-Li law needs neither M_hat^-1
   nor q''.

Discrete at the servo period T: the output uses a_hat[n], the update is
a_hat[n+1] = Proj(a_hat[n] + T Gamma^-1 Phi[n]^T B^T P x[n]).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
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

__all__ = ["AdaptiveComputedTorque", "AdaptiveComputedTorque_", "CraigDesign",
           "craig_design", "make_adaptive_computed_torque"]


@dataclass(frozen=True)
class CraigDesign:
    """Numbers of the adaptive computed-torque law (eqs. 3.13-3.17).

    ``kp``, ``kd``: the outer loop's gains [1/s^2, 1/s] (they define A); ``P`` (6 x 6) the
    Lyapunov solution for ``Q``; ``gamma_inv`` the diagonal of Gamma^-1 [(kg m^2)^2 ...];
    ``a0`` the initial estimate; ``bounds`` the projection set; ``accel_alpha`` the
    low-pass pole of the acceleration estimate (0: none); ``period`` [s].
    """

    kp: tuple[float, ...]
    kd: tuple[float, ...]
    P: np.ndarray
    Q: np.ndarray
    gamma_inv: tuple[float, ...]
    a0: tuple[float, ...]
    bounds: BpsBounds | None
    accel_alpha: float
    period: float
    #: the velocity the update reads: "feedback" (the ``qd`` input, eq. 3.17) or "raw"
    #: (an input ``qd_raw``, the backward difference of eq. 5.1: a lowpassed velocity
    #: lags the error model of eq. 3.13 and turns the gradient update unstable)
    adaptation_velocity: str = "feedback"

    @property
    def BtP(self) -> np.ndarray:
        """B^T P (3 x 6): the error combination driving the update."""
        return self.P[3:, :]

    def lyapunov(self, e: np.ndarray, ed: np.ndarray, a_hat: np.ndarray,
                 a_true: np.ndarray) -> np.ndarray:
        """V = x^T P x + a_tilde^T Gamma a_tilde (eq. 3.15) for rows of e, e', a_hat."""
        x = np.concatenate([np.atleast_2d(e), np.atleast_2d(ed)], axis=-1)
        at = np.atleast_2d(a_true) - np.atleast_2d(a_hat)
        return (np.einsum("ni,ij,nj->n", x, self.P, x)
                + np.einsum("ni,ni->n", at / np.array(self.gamma_inv), at))


def craig_design(*, model_params: ScaraParameters, period: float, kp: Sequence[float],
                 kd: Sequence[float], adaptation_rate: float = 200.0,
                 Q: np.ndarray | None = None, bounds: BpsBounds | None | str = "default",
                 accel_filter_hz: float | None = 50.0,
                 initial_estimate: Sequence[float] | None = None,
                 adaptation_velocity: str = "feedback") -> CraigDesign:
    """Build and check the numbers of eqs. 3.13-3.17 (see :class:`CraigDesign`).

    ``adaptation_rate`` scales Gamma^-1 = rate * diag(a_model)^2 (relative adaptation:
    every a_i adapts at the same rate relative to its size). ``Q`` defaults to
    diag(K_P, I), which makes B^T P x = K_D^-1 (e' + (K_D / 2) e): for zeta = 1 the
    Slotine-Li combination e' + wd e, scaled by 1 / K_D.
    ``initial_estimate`` (6) starts a_hat elsewhere than at the model's a1..a6 (a warm start
    from an earlier run); Gamma and the bounds stay the model's.
    ``adaptation_velocity``: "feedback" (the update reads the ``qd`` input) or "raw" (an
    extra input ``qd_raw``, the backward difference, feeds the update; the torque still
    uses ``qd``: what PD + lowpass needs, docs/controllers.md).
    Raises ValueError for gains that do not make A Hurwitz, a non-positive rate, a Q that is
    not symmetric positive definite, or an initial estimate outside ``bounds``.
    """
    import scipy.linalg
    check_adaptation_velocity(adaptation_velocity)
    params = as_model_params(model_params)
    T = check_period(period)
    kp_v, kd_v = positive_vector("kp", kp), positive_vector("kd", kd)
    rate, box = adaptation_setup(params, adaptation_rate, bounds)
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-np.diag(kp_v), -np.diag(kd_v)]])
    Qm = np.diag(np.concatenate([kp_v, np.ones(3)])) if Q is None \
        else np.asarray(Q, dtype=float)
    if Qm.shape != (6, 6) or not np.allclose(Qm, Qm.T) or np.linalg.eigvalsh(Qm)[0] <= 0:
        raise ValueError(f"Q must be a symmetric positive definite 6 x 6 matrix, got {Qm!r}")
    P = scipy.linalg.solve_continuous_lyapunov(A.T, -Qm)
    P = 0.5 * (P + P.T)
    a_model = params.bps()
    a0 = a_model if initial_estimate is None else as_estimate(initial_estimate)
    if box is not None and not box.contains(a0):
        raise ValueError(f"the initial estimate a = {a0.tolist()} lies outside the "
                         f"projection bounds {box}")
    if accel_filter_hz is None:
        alpha = 0.0
    else:
        fc = float(accel_filter_hz)
        if not (math.isfinite(fc) and 0 < fc < 0.5 / T):
            raise ValueError(f"accel_filter_hz must lie in (0, {0.5 / T:g}) Hz (Nyquist), "
                             f"got {accel_filter_hz!r}")
        alpha = math.exp(-2 * math.pi * fc * T)
    return CraigDesign(tuple(kp_v), tuple(kd_v), P, Qm, tuple(rate * a_model**2), tuple(a0),
                       box, alpha, T, adaptation_velocity)


@TemplateSystem.define("AdaptiveComputedTorque_")
def AdaptiveComputedTorque_(T):
    class Impl(LeafSystem_[T]):
        """tau = M(q; a_hat) u + h(q, q'; a_hat) with a_hat adapted by eq. 3.17."""

        def _construct(self, design: CraigDesign, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.design = design
            self._q = self.DeclareVectorInputPort("q", 3)
            self._qd = self.DeclareVectorInputPort("qd", 3)
            self._q_ref = self.DeclareVectorInputPort("q_ref", 3)
            self._qd_ref = self.DeclareVectorInputPort("qd_ref", 3)
            self._u = self.DeclareVectorInputPort("u", 3)
            self._qd_adapt = self._qd if design.adaptation_velocity == "feedback" \
                else self.DeclareVectorInputPort("qd_raw", 3)
            # state: a_hat (6), previous velocity (3), filtered acceleration (3)
            x0 = np.concatenate([design.a0, np.zeros(6)])
            self._x = self.DeclareDiscreteState(BasicVector_[T](x0))
            self.DeclarePeriodicDiscreteUpdateEvent(design.period, 0.0, self._update)
            # tau reads q, qd, u and a_hat (declared: no symbolic probe at Build())
            self.DeclareVectorOutputPort("tau", 3, self._calc_tau, prerequisites_of_calc={
                self._q.ticket(), self._qd.ticket(), self._u.ticket(), self.xd_ticket()})
            self.DeclareVectorOutputPort("bps_estimate", 6, self._calc_a,
                                         prerequisites_of_calc={self.xd_ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.design, converter=converter)

        def _calc_tau(self, context, output):
            a = context.get_discrete_state(self._x).CopyToVector()[:6]
            q = self._q.Eval(context)
            tau = dynamics.mass_matrix(q, a) @ self._u.Eval(context) \
                + dynamics.bias(q, self._qd.Eval(context), a)
            output.SetFromVector(tau)

        def _calc_a(self, context, output):
            output.SetFromVector(context.get_discrete_state(self._x).CopyToVector()[:6])

        def _update(self, context, discrete_state):
            d = self.design
            x = context.get_discrete_state(self._x).CopyToVector()
            a, qd_prev, qdd_f = x[:6], x[6:9], x[9:]
            q, qd = self._q.Eval(context), self._qd_adapt.Eval(context)
            qdd = d.accel_alpha * qdd_f + (1 - d.accel_alpha) * (qd - qd_prev) / d.period
            err = np.concatenate([self._q_ref.Eval(context) - q, self._qd_ref.Eval(context) - qd])
            r = d.BtP @ err                                     # B^T P x
            Phi = solve3(dynamics.mass_matrix(q, a), dynamics.regressor(q, qd, qdd))
            a_new = a + d.period * np.asarray(d.gamma_inv) * (Phi.T @ r)
            if d.bounds is not None and a_new.dtype != object:
                a_new = d.bounds.project(a_new, q, np.asarray(d.gamma_inv))
            discrete_state.get_mutable_vector(self._x).SetFromVector(
                np.concatenate([a_new, qd, qdd]))

    return Impl


AdaptiveComputedTorque = AdaptiveComputedTorque_[None]


def make_adaptive_computed_torque(*, model_params: ScaraParameters, period: float,
                                  kp: Sequence[float], kd: Sequence[float],
                                  adaptation_rate: float = 200.0,
                                  Q: np.ndarray | None = None,
                                  bounds: BpsBounds | None | str = "default",
                                  accel_filter_hz: float | None = 50.0,
                                  initial_estimate: Sequence[float] | None = None,
                                  adaptation_velocity: str = "feedback",
                                  name: str = "decoupler") -> LeafSystem_:
    """The adaptive computed-torque decoupler of section 3.1.1 as a named Drake system.

    Parameters: ``model_params`` the initial model (its a1..a6 start the estimate);
    ``period`` the servo period [s]; ``kp``, ``kd`` the outer loop's PD gains [1/s^2, 1/s]
    (eq. 3.4), which define A of eq. 3.13; see :func:`craig_design` for the rest.

    Ports (size 3 unless noted): inputs ``q`` [rad], ``qd`` [rad/s] (feedback), ``q_ref``
    [rad], ``qd_ref`` [rad/s] (planner), ``u`` [rad/s^2] (outer-loop command); outputs
    ``tau`` [N m] (eq. 3.12) and ``bps_estimate`` (6) [kg m^2] (a_hat). The attribute
    ``design`` (:class:`CraigDesign`) holds P, Gamma and the Lyapunov function.
    """
    design = craig_design(model_params=model_params, period=period, kp=kp, kd=kd,
                          adaptation_rate=adaptation_rate, Q=Q, bounds=bounds,
                          accel_filter_hz=accel_filter_hz, initial_estimate=initial_estimate,
                          adaptation_velocity=adaptation_velocity)
    system = AdaptiveComputedTorque(design)
    system.set_name(name)
    return system
