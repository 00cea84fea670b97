"""DC-motor actuators and the decoupler that includes them (report section 3.3, Zhu et al.).

The report's SCARA has current-controlled AC amplifiers (the torque follows the DAC
almost at once, eq. 2.8); section 3.3 discusses a scheme for direct-drive arms with DC
motors driven by VOLTAGE, where the electrical dynamics sit between controller and torque:

    L i' = V - R i - K_e q'        tau = K_t i                 (per joint)

:func:`make_dc_motor` is that model as a Drake ``LinearSystem`` (state: the current).
:func:`make_torque_to_voltage` is what a computed-torque design that assumes a torque
source would use with such motors: the motor's static inverse V = R tau / K_t + K_e q'
(inductance ignored). :func:`make_motor_dynamics_decoupler` is the decoupler that uses the
motor model (after Zhu et al.): the computed torque tau_d = M_hat u + h_hat, its current
i_d = tau_d / K_t, and the voltage

    V = R i_d + K_e q' + L (i_d[n] - i_d[n-1]) / T + K_c (i_d - i)

which needs the measured current i and the derivative of i_d (through u' it contains the
third derivative of q, the report's objection). K_c defaults to half the deadbeat gain of
the sampled current loop, K_c = 0.5 R alpha / (1 - alpha), alpha = exp(-R T / L).

Motor values (:data:`DEFAULT_MOTOR`): OUR ASSUMPTION, neither the report nor the summary
of Zhu et al. gives them. A direct-drive torque motor per joint sized for the peak torque
that the report's amplifier chain implies (DAC full scale / final Ktau2dac = 32767 /
(131, 283, 356) = 250, 116, 92 N m), torque constants 10 / 5 / 3 N m/A (back-EMF constant
K_e = K_t in SI units), resistances 4 / 3 / 2.5 Ohm (motor constants K_t / sqrt(R) of
5.0 / 2.9 / 1.9 N m / sqrt(W), in the range of brushless torque motors of that size) and an
electrical time constant L / R = 3 ms (L = 12 / 9 / 7.5 mH), with a 300 V supply.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import (
    BasicVector_,
    Diagram,
    DiagramBuilder,
    LeafSystem_,
    NumericParameterIndex,
)
from pydrake.systems.primitives import Demultiplexer, LinearSystem, MatrixGain, Multiplexer
from pydrake.systems.scalar_conversion import TemplateSystem

from .. import dynamics
from ..parameters import ScaraParameters
from ._laws import as_model_params, check_period, positive_vector

__all__ = ["DCMotorParameters", "DEFAULT_MOTOR", "MotorDynamics", "MotorDynamics_",
           "make_dc_motor", "make_motor_dynamics_decoupler", "make_torque_to_voltage"]


@dataclass(frozen=True)
class DCMotorParameters:
    """Per-joint DC motor: resistance [Ohm], inductance [H], torque constant [N m/A],
    back-EMF constant [V s/rad] (defaults to the torque constant, equal in SI units) and the
    supply voltage limit [V] (the DAC's full scale in the voltage-driven loop)."""

    resistance_ohm: Sequence[float]
    inductance_h: Sequence[float]
    torque_constant: Sequence[float]
    back_emf: Sequence[float] | None = None
    voltage_limit_v: float = 300.0

    def __post_init__(self) -> None:
        for name in ("resistance_ohm", "inductance_h", "torque_constant"):
            object.__setattr__(self, name, tuple(positive_vector(name, getattr(self, name))))
        ke = self.torque_constant if self.back_emf is None else self.back_emf
        object.__setattr__(self, "back_emf", tuple(positive_vector("back_emf", ke)))
        v = float(self.voltage_limit_v)
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"voltage_limit_v must be positive, got {self.voltage_limit_v!r}")
        object.__setattr__(self, "voltage_limit_v", v)

    @property
    def time_constant_s(self) -> np.ndarray:
        """Electrical time constants L / R [s]."""
        return np.array(self.inductance_h) / np.array(self.resistance_ohm)

    @property
    def counts_per_volt(self) -> tuple[float, float, float]:
        """16-bit DAC scale when it carries the voltage: 32767 counts at the voltage limit."""
        return (32767.0 / self.voltage_limit_v,) * 3


#: Our assumed direct-drive DC motors (module docstring).
DEFAULT_MOTOR = DCMotorParameters(resistance_ohm=(4.0, 3.0, 2.5),
                                  inductance_h=(0.012, 0.009, 0.0075),
                                  torque_constant=(10.0, 5.0, 3.0))


def make_dc_motor(motor: DCMotorParameters = DEFAULT_MOTOR, *, name: str = "motor") -> Diagram:
    """Three DC motors (section 3.3) as a continuous Drake ``LinearSystem`` in a Diagram.

    Inputs ``voltage`` [V] and ``qd`` [rad/s] (the joint velocity, for the back-EMF);
    outputs ``tau`` [N m] (K_t i) and ``current`` [A]; state: the three currents.
    """
    R, L = np.array(motor.resistance_ohm), np.array(motor.inductance_h)
    Kt, Ke = np.array(motor.torque_constant), np.array(motor.back_emf)
    A = np.diag(-R / L)
    B = np.hstack([np.diag(1 / L), np.diag(-Ke / L)])
    C = np.vstack([np.diag(Kt), np.eye(3)])
    b = DiagramBuilder()
    mux = b.AddNamedSystem("inputs", Multiplexer([3, 3]))
    lin = b.AddNamedSystem("electrical", LinearSystem(A, B, C, np.zeros((6, 6))))
    demux = b.AddNamedSystem("outputs", Demultiplexer([3, 3]))
    b.Connect(mux.get_output_port(0), lin.get_input_port())
    b.Connect(lin.get_output_port(), demux.get_input_port(0))
    b.ExportInput(mux.get_input_port(0), "voltage")
    b.ExportInput(mux.get_input_port(1), "qd")
    b.ExportOutput(demux.get_output_port(0), "tau")
    b.ExportOutput(demux.get_output_port(1), "current")
    diagram = b.Build()
    diagram.set_name(name)
    return diagram


def make_torque_to_voltage(motor: DCMotorParameters = DEFAULT_MOTOR, *,
                           name: str = "torque_to_voltage") -> Diagram:
    """The motor's static inverse V = R tau / K_t + K_e qd (C++ MatrixGain).

    Inputs ``tau`` [N m] (a torque command), ``qd`` [rad/s]; output ``voltage`` [V]. Exact
    in steady state; ignores the inductance (a lag of L / R on the torque).
    """
    R, Kt, Ke = (np.array(x) for x in (motor.resistance_ohm, motor.torque_constant,
                                         motor.back_emf))
    b = DiagramBuilder()
    mux = b.AddNamedSystem("inputs", Multiplexer([3, 3]))
    gain = b.AddNamedSystem("static_inverse", MatrixGain(np.hstack([np.diag(R / Kt),
                                                                     np.diag(Ke)])))
    b.Connect(mux.get_output_port(0), gain.get_input_port(0))
    b.ExportInput(mux.get_input_port(0), "tau")
    b.ExportInput(mux.get_input_port(1), "qd")
    b.ExportOutput(gain.get_output_port(0), "voltage")
    diagram = b.Build()
    diagram.set_name(name)
    return diagram


@dataclass(frozen=True)
class _MotorLaw:
    a: tuple[float, ...]
    R: tuple[float, ...]
    L: tuple[float, ...]
    Kt: tuple[float, ...]
    Ke: tuple[float, ...]
    Kc: tuple[float, ...]
    period: float


@TemplateSystem.define("MotorDynamics_")
def MotorDynamics_(T):
    class Impl(LeafSystem_[T]):
        """Computed torque through the DC-motor model: V from tau_d, i_d and its derivative."""

        def _construct(self, law: _MotorLaw, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.law = law
            self._q = self.DeclareVectorInputPort("q", 3)
            self._qd = self.DeclareVectorInputPort("qd", 3)
            self._u = self.DeclareVectorInputPort("u", 3)
            self._i = self.DeclareVectorInputPort("current", 3)
            self._x = self.DeclareDiscreteState(3)               # i_d at the last sample
            self._a = self.DeclareNumericParameter(BasicVector_[T](np.array(law.a)))
            self.DeclarePeriodicDiscreteUpdateEvent(law.period, 0.0, self._update)
            # what each output reads, declared (Build() would otherwise probe the law with
            # symbolic inputs, and numpy warns on those)
            tau_deps = {p.ticket() for p in (self._q, self._qd, self._u)}
            tau_deps.add(self.numeric_parameter_ticket(NumericParameterIndex(self._a)))
            self.DeclareVectorOutputPort("voltage", 3, self._calc_v, prerequisites_of_calc=(
                tau_deps | {self._i.ticket(), self.xd_ticket()}))
            self.DeclareVectorOutputPort("tau_desired", 3, self._calc_tau,
                                         prerequisites_of_calc=tau_deps)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.law, converter=converter)

        def _tau_d(self, context):
            a = context.get_numeric_parameter(self._a).CopyToVector()
            q = self._q.Eval(context)
            return dynamics.mass_matrix(q, a) @ self._u.Eval(context) \
                + dynamics.bias(q, self._qd.Eval(context), a)

        def _calc_tau(self, context, output):
            output.SetFromVector(self._tau_d(context))

        def _calc_v(self, context, output):
            law = self.law
            i_d = self._tau_d(context) / np.asarray(law.Kt)
            i_prev = context.get_discrete_state(self._x).CopyToVector()
            v = (np.asarray(law.R) * i_d + np.asarray(law.Ke) * self._qd.Eval(context)
                 + np.asarray(law.L) * (i_d - i_prev) / law.period
                 + np.asarray(law.Kc) * (i_d - self._i.Eval(context)))
            output.SetFromVector(v)

        def _update(self, context, discrete_state):
            discrete_state.get_mutable_vector(self._x).SetFromVector(
                self._tau_d(context) / np.asarray(self.law.Kt))

    return Impl


MotorDynamics = MotorDynamics_[None]


def make_motor_dynamics_decoupler(*, model_params: ScaraParameters, period: float,
                                  motor: DCMotorParameters = DEFAULT_MOTOR,
                                  current_gain_ohm: Sequence[float] | None = None,
                                  name: str = "decoupler") -> LeafSystem_:
    """The decoupler including the motor dynamics (section 3.3) as a named Drake system.

    ``model_params``: the arm model of tau_d = M_hat u + h_hat (eq. 3.1); ``motor``: the
    motor model; ``current_gain_ohm`` K_c [V/A] (default: half the sampled deadbeat gain).
    Ports (size 3): inputs ``q`` [rad], ``qd`` [rad/s], ``u`` [rad/s^2], ``current`` [A]
    (the measured motor currents); outputs ``voltage`` [V] and ``tau_desired`` [N m].
    Discrete at ``period`` (it remembers i_d of the last sample).
    """
    params = as_model_params(model_params)
    T = check_period(period)
    R, L = np.array(motor.resistance_ohm), np.array(motor.inductance_h)
    if current_gain_ohm is None:
        alpha = np.exp(-R * T / L)
        kc = 0.5 * R * alpha / (1 - alpha)
    else:
        kc = positive_vector("current_gain_ohm", current_gain_ohm)
    law = _MotorLaw(tuple(params.bps().tolist()), motor.resistance_ohm, motor.inductance_h,
                    motor.torque_constant, motor.back_emf, tuple(np.asarray(kc).tolist()), T)
    system = MotorDynamics(law)
    system.set_name(name)
    return system

