"""Tests for the surviving mutants of scara_drake/systems/actuators.py (issue 14, docs/mutation.md).

Each asserts a value derived independently (a hand computation, an analytic formula, a
physical law). They live apart from the module's main test file so that mutmut re-tests
only the survivors when tests are added here: editing a test file resets every verdict of
the functions its tests cover (a full re-run of the module).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from scara_drake import dynamics
from scara_drake.systems.actuators import (
    DCMotorParameters,
    make_dc_motor,
    make_motor_dynamics_decoupler,
    make_torque_to_voltage,
)

# a motor built here, not the module's DEFAULT_MOTOR (built at import, before any mutant)
MOTOR = dict(resistance_ohm=2.0, inductance_h=(0.01, 0.02, 0.03), torque_constant=[4, 5, 6])


def test_motor_parameters_are_stored_as_given():
    """Scalars repeat per joint, values become float tuples, K_e defaults to K_t (equal in
    SI units) or is the given back-EMF; 32767 DAC counts at the voltage limit."""
    m = DCMotorParameters(**MOTOR, back_emf=(1.0, 2.0, 3.0), voltage_limit_v=24)
    assert m.resistance_ohm == (2.0, 2.0, 2.0)
    assert m.inductance_h == (0.01, 0.02, 0.03) and m.torque_constant == (4.0, 5.0, 6.0)
    assert m.back_emf == (1.0, 2.0, 3.0)
    assert m.voltage_limit_v == 24.0 and isinstance(m.voltage_limit_v, float)
    assert m.counts_per_volt == pytest.approx((32767.0 / 24.0,) * 3)
    np.testing.assert_allclose(m.time_constant_s, [0.005, 0.01, 0.015])
    assert DCMotorParameters(**MOTOR).back_emf == (4.0, 5.0, 6.0)
    assert DCMotorParameters(**MOTOR, voltage_limit_v=0.5).voltage_limit_v == 0.5
    for v in (0.0, -5.0, math.inf):
        with pytest.raises(ValueError, match=r"^voltage_limit_v must be positive"):
            DCMotorParameters(**MOTOR, voltage_limit_v=v)
    with pytest.raises(ValueError, match=r"^back_emf must be positive"):
        DCMotorParameters(**MOTOR, back_emf=(1.0, 0.0, 1.0))


def test_circuit_with_its_own_back_emf_and_named_parts():
    """Steady state of L i' = V - R i - K_e q' with K_e != K_t: i = (V - K_e w) / R,
    tau = K_t i; and the free decay of a current set in the ``electrical`` part's state,
    i(t) = i0 exp(-t R / L). Default names: "motor" and its parts."""
    m = DCMotorParameters(**MOTOR, back_emf=(1.0, 2.0, 3.0))
    motor = make_dc_motor(m)
    assert motor.get_name() == "motor"
    assert {s.get_name() for s in motor.GetSystems()} == {"inputs", "electrical", "outputs"}
    V, w = np.array([10.0, -6.0, 3.0]), np.array([2.0, 1.0, -1.0])
    ctx = motor.CreateDefaultContext()
    motor.GetInputPort("voltage").FixValue(ctx, V)
    motor.GetInputPort("qd").FixValue(ctx, w)
    sim = Simulator(motor, ctx)
    sim.get_mutable_integrator().set_target_accuracy(1e-10)
    sim.AdvanceTo(0.3)                                   # 20 time constants of the slowest
    i_inf = (V - np.array([1.0, 2.0, 3.0]) * w) / 2.0
    np.testing.assert_allclose(motor.GetOutputPort("current").Eval(ctx), i_inf, rtol=1e-8)
    np.testing.assert_allclose(motor.GetOutputPort("tau").Eval(ctx), [4, 5, 6] * i_inf,
                               rtol=1e-8)
    ctx = motor.CreateDefaultContext()
    motor.GetInputPort("voltage").FixValue(ctx, np.zeros(3))
    motor.GetInputPort("qd").FixValue(ctx, np.zeros(3))
    elec = motor.GetSubsystemByName("electrical")
    elec.GetMyMutableContextFromRoot(ctx).SetContinuousState([1.0, 1.0, 1.0])
    sim = Simulator(motor, ctx)
    sim.get_mutable_integrator().set_target_accuracy(1e-10)
    sim.AdvanceTo(0.01)
    np.testing.assert_allclose(motor.GetOutputPort("current").Eval(ctx),
                               np.exp(-0.01 / np.array([0.005, 0.01, 0.015])), rtol=1e-6)


def test_static_inverse_by_hand_and_names():
    """V = R tau / K_t + K_e q' with the motor's own K_e; default names."""
    m = DCMotorParameters(**MOTOR, back_emf=(1.0, 2.0, 3.0))
    inv = make_torque_to_voltage(m)
    assert inv.get_name() == "torque_to_voltage"
    assert {s.get_name() for s in inv.GetSystems()} == {"inputs", "static_inverse"}
    ctx = inv.CreateDefaultContext()
    inv.GetInputPort("tau").FixValue(ctx, [8.0, -10.0, 12.0])
    inv.GetInputPort("qd").FixValue(ctx, [1.0, 2.0, 3.0])
    np.testing.assert_allclose(inv.GetOutputPort("voltage").Eval(ctx),
                               [2 * 8 / 4 + 1, -2 * 10 / 5 + 4, 2 * 12 / 6 + 9])


def test_decoupler_with_its_model_and_current_gain(nominal):
    """The voltage law of section 3.3 with a model other than the nominal one and a given
    K_c: V = R i_d + K_e q' + L (i_d - i_d,prev) / T + K_c (i_d - i), i_d = tau_d / K_t,
    tau_d = M_hat u + h_hat (the model's App. C inverse dynamics); default name."""
    model = nominal.perturbed(0.07, np.ones(9))
    m = DCMotorParameters(**MOTOR, back_emf=(1.0, 2.0, 3.0))
    kc = np.array([5.0, 6.0, 7.0])
    law = make_motor_dynamics_decoupler(model_params=model, period=2e-3, motor=m,
                                        current_gain_ohm=kc)
    assert law.get_name() == "decoupler"
    q, qd, u, i = (np.array(v) for v in ([0.1, 2.0, 1.0], [1.0, -1.0, 2.0], [5.0, 1.0, -2.0],
                                         [0.3, 0.1, 0.0]))
    ctx = law.CreateDefaultContext()
    for name, val in (("q", q), ("qd", qd), ("u", u), ("current", i)):
        law.GetInputPort(name).FixValue(ctx, val)
    ctx.SetDiscreteState(0, np.array([0.2, 0.0, -0.1]))
    tau_d = dynamics.inverse_dynamics(q, qd, u, model.bps())
    assert np.abs(tau_d - dynamics.inverse_dynamics(q, qd, u, nominal.bps())).max() > 0.01
    i_d = tau_d / [4.0, 5.0, 6.0]
    V = 2.0 * i_d + [1.0, 2.0, 3.0] * qd + np.array([0.01, 0.02, 0.03]) \
        * (i_d - [0.2, 0.0, -0.1]) / 2e-3 + kc * (i_d - i)
    np.testing.assert_allclose(law.GetOutputPort("voltage").Eval(ctx), V, rtol=1e-12)
    np.testing.assert_allclose(law.GetOutputPort("tau_desired").Eval(ctx), tau_d, rtol=1e-12)
    with pytest.raises(ValueError, match=r"^current_gain_ohm must be positive"):
        make_motor_dynamics_decoupler(model_params=model, period=1e-3, current_gain_ohm=0.0)
