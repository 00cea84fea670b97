"""The inner law ``motor_dynamics`` (section 3.3, Zhu et al.; docs/controllers.md:
V = R i_d + K_e q' + L i_d' + K_c (i_d - i), i_d = tau_d / K_t, tau_d = M_hat u + h_hat)
against our own reference: tau_d from the physical parameters' Jacobian mass matrix and its
complex-step Christoffel bias (no ``scara_drake.dynamics``, no base parameters), L i_d' the
backward difference over the period, the state i_d of the last sample. Non-default inputs
throughout: a model other than the plant with R1 != R2 and a payload, our own motors
(K_e != K_t), our own K_c, a 4 kHz period. Closed loop: the law, a held voltage and the
motor model (plant motor = model motor), rotor velocity held: the sampled current error
obeys e[n+1] = (alpha - (1 - alpha) K_c / R) e[n] after the first sample (alpha / 2 with
the default K_c, half the deadbeat gain), the sequence from the first sample on equal to
the exact ZOH recursion of the motor."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, ZeroOrderHold
from test_inner_laws_reference_audit10 import mass_matrix_physical

from scara_drake import ScaraParameters
from scara_drake.systems.actuators import (
    DCMotorParameters,
    make_dc_motor,
    make_motor_dynamics_decoupler,
)

T = 2.5e-4                                            # a 4 kHz servo (section 5.1)
MOTOR = DCMotorParameters(resistance_ohm=(3.0, 2.0, 1.5), inductance_h=(0.006, 0.01, 0.003),
                          torque_constant=(8.0, 4.0, 2.0), back_emf=(7.5, 4.2, 1.8))
_P = ScaraParameters.nominal()
MODEL = _P.replace(R1=0.5, R2=0.35, m3=_P.m3 + 2.0, I2=1.2 * _P.I2)     # R1 != R2, payload
Q, QD, U = np.array([0.3, -1.1, 2.0]), np.array([0.8, -0.5, 1.2]), np.array([4.0, -3.0, 6.0])
R, L = np.array(MOTOR.resistance_ohm), np.array(MOTOR.inductance_h)
KT, KE = np.array(MOTOR.torque_constant), np.array(MOTOR.back_emf)
ALPHA = np.exp(-R * T / L)


def tau_ref(q, qd, u, p) -> np.ndarray:
    """M(q) u + h(q, qd): h_i = sum_jk (dM_ij/dq_k - 1/2 dM_jk/dq_i) qd_j qd_k, dM/dq_k by
    the complex step of the Jacobian mass matrix (exact to round-off)."""
    dM = np.array([np.imag(mass_matrix_physical(q + 1e-30j * np.eye(3)[k], p)) / 1e-30
                   for k in range(3)])
    h = np.einsum("kij,j,k->i", dM, qd, qd) - 0.5 * np.einsum("ijk,j,k->i", dM, qd, qd)
    return np.real(mass_matrix_physical(q.astype(complex), p)) @ u + h


def _law(**kw):
    return make_motor_dynamics_decoupler(model_params=MODEL, period=T, motor=MOTOR, **kw)


@pytest.mark.parametrize("kc", [None, (7.0, 0.5, 12.0)])
def test_voltage_and_state_update_against_our_reference(kc):
    law = _law(current_gain_ohm=kc)
    ctx = law.CreateDefaultContext()
    i_meas, i_prev = np.array([0.4, -0.2, 0.9]), np.array([0.1, 0.3, -0.5])
    for name, val in (("q", Q), ("qd", QD), ("u", U), ("current", i_meas)):
        law.GetInputPort(name).FixValue(ctx, val)
    ctx.SetDiscreteState(0, i_prev)
    tau_d = tau_ref(Q, QD, U, MODEL)
    assert np.abs(tau_d - tau_ref(Q, QD, U, _P)).max() > 0.05     # the model matters
    i_d = tau_d / KT
    k_c = 0.5 * R * ALPHA / (1 - ALPHA) if kc is None else np.array(kc)
    v = R * i_d + KE * QD + L * (i_d - i_prev) / T + k_c * (i_d - i_meas)
    np.testing.assert_allclose(law.GetOutputPort("tau_desired").Eval(ctx), tau_d,
                               rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(law.GetOutputPort("voltage").Eval(ctx), v, rtol=1e-12,
                               atol=1e-9)
    # the update keeps i_d of this sample, every T from t = 0
    nxt = law.EvalUniquePeriodicDiscreteUpdate(ctx)
    np.testing.assert_allclose(nxt.get_vector(0).CopyToVector(), i_d, rtol=1e-13, atol=1e-13)
    timing = law.GetUniquePeriodicDiscreteUpdateAttribute()
    assert (timing.period_sec(), timing.offset_sec()) == (T, 0.0)


def _current_loop(kc):
    """Law -> ZOH at T -> motors; the law sees the motors' current; q, qd, u held."""
    b = DiagramBuilder()
    law = b.AddSystem(_law(current_gain_ohm=kc))
    mot = b.AddSystem(make_dc_motor(MOTOR))
    zoh = b.AddSystem(ZeroOrderHold(T, 3))
    for port, v in ((law.GetInputPort("q"), Q), (law.GetInputPort("qd"), QD),
                    (law.GetInputPort("u"), U), (mot.GetInputPort("qd"), QD)):
        b.Connect(b.AddSystem(ConstantVectorSource(v)).get_output_port(0), port)
    b.Connect(law.GetOutputPort("voltage"), zoh.get_input_port())
    b.Connect(zoh.get_output_port(), mot.GetInputPort("voltage"))
    b.Connect(mot.GetOutputPort("current"), law.GetInputPort("current"))
    sim = Simulator(b.Build())
    sim.get_mutable_integrator().set_target_accuracy(1e-12)
    currents = []
    for n in range(10):
        sim.AdvanceTo(n * T)
        currents.append(mot.GetOutputPort("current").Eval(
            mot.GetMyContextFromRoot(sim.get_context())).copy())
    return np.array(currents)


@pytest.mark.parametrize("kc", [None, (7.0, 0.5, 12.0)])
def test_the_sampled_current_loop_has_the_designed_pole(kc):
    i = _current_loop(kc)
    i_d = tau_ref(Q, QD, U, MODEL) / KT
    k_c = 0.5 * R * ALPHA / (1 - ALPHA) if kc is None else np.array(kc)
    # our recursion: the motor under a held voltage (exact), V of the law, i_d[-1] = 0
    want, prev = [np.zeros(3)], np.zeros(3)
    for _ in range(9):
        v = R * i_d + KE * QD + L * (i_d - prev) / T + k_c * (i_d - want[-1])
        want.append(ALPHA * want[-1] + (1 - ALPHA) / R * (v - KE * QD))
        prev = i_d
    np.testing.assert_allclose(i, want, rtol=1e-8, atol=1e-10)
    e = i_d - i
    pole = ALPHA - (1 - ALPHA) * k_c / R
    np.testing.assert_allclose(e[2:6] / e[1:5], np.broadcast_to(pole, (4, 3)), rtol=1e-6)
    if kc is None:
        np.testing.assert_allclose(pole, ALPHA / 2, rtol=1e-12)
