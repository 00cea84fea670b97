"""DC motors and the decoupler with motor dynamics (section 3.3).

References: the first-order circuit L i' = V - R i - K_e q' solved by hand (steady state,
63.2 % at one time constant), the static inverse, and the closed loop with the motors.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from scara_drake import dynamics
from scara_drake.analysis import worst_case_model
from scara_drake.diagrams import build_closed_loop
from scara_drake.gains import OuterLoopGains
from scara_drake.simulation import simulate
from scara_drake.systems.actuators import (
    DEFAULT_MOTOR,
    DCMotorParameters,
    make_dc_motor,
    make_motor_dynamics_decoupler,
    make_torque_to_voltage,
)
from scara_drake.trajectory import motion

GAINS = OuterLoopGains(wd_hz=(10.0, 10.0, 10.0))


def _run_motor(voltage, qd, t_end):
    motor = make_dc_motor(DEFAULT_MOTOR)
    ctx = motor.CreateDefaultContext()
    motor.GetInputPort("voltage").FixValue(ctx, voltage)
    motor.GetInputPort("qd").FixValue(ctx, qd)
    sim = Simulator(motor, ctx)
    sim.get_mutable_integrator().set_target_accuracy(1e-10)
    sim.AdvanceTo(t_end)
    return (motor.GetOutputPort("current").Eval(ctx), motor.GetOutputPort("tau").Eval(ctx))


def test_motor_circuit_time_constant_and_back_emf():
    R, L = np.array(DEFAULT_MOTOR.resistance_ohm), np.array(DEFAULT_MOTOR.inductance_h)
    Kt, Ke = np.array(DEFAULT_MOTOR.torque_constant), np.array(DEFAULT_MOTOR.back_emf)
    V, w = np.array([20.0, -10.0, 5.0]), np.array([1.0, 0.5, -2.0])
    np.testing.assert_allclose(DEFAULT_MOTOR.time_constant_s, L / R)
    i_inf = (V - Ke * w) / R
    i_tau, _ = _run_motor(V, w, float(DEFAULT_MOTOR.time_constant_s[0]))
    # every default motor has L/R = 3 ms: at one time constant 1 - e^-1 of the final current
    np.testing.assert_allclose(i_tau, (1 - math.exp(-1)) * i_inf, rtol=1e-6)
    i_end, tau_end = _run_motor(V, w, 0.1)
    np.testing.assert_allclose(i_end, i_inf, rtol=1e-8)
    np.testing.assert_allclose(tau_end, Kt * i_inf, rtol=1e-8)


def test_static_inverse_gives_the_commanded_torque_in_steady_state():
    inv = make_torque_to_voltage(DEFAULT_MOTOR)
    ctx = inv.CreateDefaultContext()
    tau, w = np.array([30.0, -8.0, 2.0]), np.array([3.0, -1.0, 4.0])
    inv.GetInputPort("tau").FixValue(ctx, tau)
    inv.GetInputPort("qd").FixValue(ctx, w)
    V = inv.GetOutputPort("voltage").Eval(ctx)
    _, tau_end = _run_motor(V, w, 0.1)
    np.testing.assert_allclose(tau_end, tau, rtol=1e-8)


def test_motor_parameters_are_checked():
    with pytest.raises(ValueError, match="resistance_ohm"):
        DCMotorParameters(resistance_ohm=(0.0, 1.0, 1.0), inductance_h=0.01, torque_constant=1)
    with pytest.raises(ValueError, match="voltage_limit_v"):
        DCMotorParameters(resistance_ohm=1, inductance_h=0.01, torque_constant=1,
                          voltage_limit_v=-5)
    with pytest.raises(ValueError, match="current_gain_ohm"):
        make_motor_dynamics_decoupler(model_params=None, period=1e-3,
                                      current_gain_ohm=(1.0, -1.0, 1.0))


def test_voltage_law_at_a_sample(nominal):
    """V = R i_d + K_e q' + L (i_d - i_d,prev) / T + K_c (i_d - i), i_d = (M u + h) / K_t;
    default K_c = 0.5 R alpha / (1 - alpha), alpha = exp(-R T / L)."""
    law = make_motor_dynamics_decoupler(model_params=nominal, period=1e-3)
    ctx = law.CreateDefaultContext()
    q, qd, u, i = (np.array(v) for v in ([0.1, 2.0, 1.0], [1.0, -1.0, 2.0], [5.0, 1.0, -2.0],
                                         [0.3, 0.1, 0.0]))
    for name, val in (("q", q), ("qd", qd), ("u", u), ("current", i)):
        law.GetInputPort(name).FixValue(ctx, val)
    ctx.SetDiscreteState(0, np.array([0.2, 0.0, -0.1]))
    R, L = np.array(DEFAULT_MOTOR.resistance_ohm), np.array(DEFAULT_MOTOR.inductance_h)
    Kt, Ke = np.array(DEFAULT_MOTOR.torque_constant), np.array(DEFAULT_MOTOR.back_emf)
    tau_d = dynamics.inverse_dynamics(q, qd, u, nominal.bps())
    i_d = tau_d / Kt
    alpha = np.exp(-R * 1e-3 / L)
    V = R * i_d + Ke * qd + L * (i_d - [0.2, 0.0, -0.1]) / 1e-3 \
        + 0.5 * R * alpha / (1 - alpha) * (i_d - i)
    np.testing.assert_allclose(law.GetOutputPort("voltage").Eval(ctx), V, rtol=1e-12)
    np.testing.assert_allclose(law.GetOutputPort("tau_desired").Eval(ctx), tau_d, rtol=1e-12)


def test_motor_dynamics_beats_computed_torque_with_motors():
    """Section 3.3's claim, with the 7 % model and our motors (L/R = 3 ms): motion 1 with the
    decoupler that includes the motors has a smaller shoulder error than computed torque
    through the motors' static inverse (measured 8e-5 against 3.5e-4 rad); both complete."""
    m = motion(1)
    model = worst_case_model(m.q_end)
    err = {}
    for law in ("computed_torque", "motor_dynamics"):
        r = simulate(build_closed_loop(outer_loop="pd", motion=m, gains=GAINS,
                                       model_params=model, flexible=False, inner_loop=law,
                                       actuators="dc_motor"))
        assert r.status.completed, r.status
        assert "current" in r.signals and np.abs(r.current).max() > 0.1
        err[law] = np.abs(r.error).max(axis=0)
    assert np.all(err["motor_dynamics"] < 3e-3)
    assert err["motor_dynamics"][0] < 0.5 * err["computed_torque"][0]


def test_wrong_combinations_raise():
    with pytest.raises(ValueError, match="needs actuators='dc_motor'"):
        build_closed_loop(outer_loop="pd", motion=1, gains=GAINS, inner_loop="motor_dynamics")
    with pytest.raises(ValueError, match="actuators must be"):
        build_closed_loop(outer_loop="pd", motion=1, gains=GAINS, actuators="hydraulic")
    with pytest.raises(ValueError, match="decoupler_state='measured'"):
        build_closed_loop(outer_loop="pd", motion=1, gains=GAINS, inner_loop="passivity",
                          decoupler_state="reference")
    with pytest.raises(ValueError, match="unknown inner_loop 'pid'"):
        build_closed_loop(outer_loop="pd", motion=1, gains=GAINS, inner_loop="pid")
    with pytest.raises(ValueError, match="vertical='clamped'"):
        build_closed_loop(outer_loop="pd", motion=1, gains=GAINS, actuators="dc_motor",
                          vertical="controlled")
