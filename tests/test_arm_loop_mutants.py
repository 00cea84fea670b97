"""Survivor tests for scara_drake/arm_loop.py's mutation score (issue 26, docs/mutation.md).

Yardsticks: App. M's reading Tc before the actuation to second order, q - Tc v + Tc^2/2 a
and v - Tc a, with a the plant's own generalized acceleration; the encoder's nearest count
(half counts up) in 2 pi / 2^20 rad; the context's initial state (the move's start at rest,
the pd's memory at the first reading); the disturbance input summed with the ZOH's torque.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from scara_drake.arm import load_arm
from scara_drake.diagrams import build_closed_loop
from scara_drake.loop_config import LoopConfig
from scara_drake.systems.arm_blocks import ArmHardware, ArmMove

ROOT = Path(__file__).resolve().parent.parent
MOVE = ArmMove((0.2, 0.5), (1.0, -0.4), 1.0)
TC = 2e-4
STEP = 2 * math.pi / 2 ** 20


@pytest.fixture(scope="module")
def loop():
    arm = load_arm(ROOT / "sdf" / "two_link.sdf")
    return build_closed_loop(LoopConfig(outer_loop="pd", motion=MOVE, plant_params=arm,
                                        hardware=ArmHardware(delay_s=TC)))


def test_the_loops_accessors(loop):
    assert loop.period == 1e-3 and loop.joint_names == ("shoulder", "elbow")
    q0 = loop.initial_q()
    assert q0.dtype == np.float64 and q0.tolist() == [0.2, 0.5]
    assert loop.has_subsystem("pd") and loop.has_subsystem("quantizer")
    assert not loop.has_subsystem("lowpass")
    assert loop.subsystem("plant") is loop.plant


def test_the_encoders_round_to_the_nearest_count_half_counts_up(loop):
    k = np.array([12345.0, -777.0])
    for frac, counts in ((0.5, k + 1), (0.49, k), (-0.49, k), (-0.51, k - 1)):
        np.testing.assert_allclose(loop.quantize((k + frac) * STEP), counts * STEP,
                                   rtol=1e-15, atol=0)


def test_the_context_starts_at_rest_with_the_disturbance_on_the_joints(loop):
    d = np.array([0.7, -0.3])
    ctx = loop.create_context(disturbance_torque=d)
    pctx = loop.plant.GetMyContextFromRoot(ctx)
    np.testing.assert_allclose(loop.plant.GetPositions(pctx), MOVE.q_start, atol=0)
    np.testing.assert_array_equal(loop.plant.GetVelocities(pctx), np.zeros(2))
    pd = loop.subsystem("pd")
    np.testing.assert_array_equal(pd.GetMyContextFromRoot(ctx).get_discrete_state_vector()
                                  .CopyToVector(), loop.quantize(MOVE.q_start))
    tau = loop.subsystem("joint_torques").get_output_port(0).Eval(
        loop.subsystem("joint_torques").GetMyContextFromRoot(ctx))
    zoh = loop.subsystem("disturbance").get_input_port(0).Eval(
        loop.subsystem("disturbance").GetMyContextFromRoot(ctx))
    np.testing.assert_allclose(tau, zoh + d, rtol=0, atol=1e-12)
    ctx0 = loop.create_context()                     # default: no disturbance
    np.testing.assert_array_equal(
        loop.diagram.GetInputPort("tau_disturbance").Eval(ctx0), np.zeros(2))


@pytest.mark.parametrize("d", [[1.0], [1.0, 2.0, 3.0], [1.0, math.nan], [math.inf, 0.0]])
def test_a_disturbance_that_is_not_n_finite_torques_is_named(loop, d):
    with pytest.raises(ValueError, match=r"^disturbance_torque must be 2 finite values \[N m\]"):
        loop.create_context(disturbance_torque=d)


def test_the_encoders_read_tc_before_the_actuation(loop):
    """q_true = q - Tc v + Tc^2/2 a, qd_true = v - Tc a (App. M), a the plant's own."""
    ctx = loop.create_context(disturbance_torque=[3.0, -2.0])
    pctx = loop.plant.GetMyMutableContextFromRoot(ctx)
    v = np.array([0.8, -1.3])
    loop.plant.SetVelocities(pctx, v)
    q = loop.plant.GetPositions(pctx)
    a = loop.plant.get_generalized_acceleration_output_port().Eval(pctx)
    split = loop.subsystem("measurement_split")
    sctx = split.GetMyContextFromRoot(ctx)
    q_read = q - TC * v + TC * TC / 2 * a
    np.testing.assert_allclose(split.get_output_port(0).Eval(sctx), q_read, rtol=1e-14)
    np.testing.assert_allclose(split.get_output_port(1).Eval(sctx), q_read, rtol=1e-14)
    np.testing.assert_allclose(split.get_output_port(2).Eval(sctx), v - TC * a, rtol=1e-14)
    assert np.max(np.abs(a)) > 1.0                  # the test sees the Tc^2 term's sign


def test_without_quantisation_the_encoders_report_q_itself():
    arm = load_arm(ROOT / "sdf" / "two_link.sdf")
    cl = build_closed_loop(LoopConfig(outer_loop="pd", motion=MOVE, plant_params=arm,
                                      hardware=ArmHardware(quantize=False)))
    q = np.array([0.1234567, -0.7654321])
    np.testing.assert_array_equal(cl.quantize(q), q)
    assert not cl.has_subsystem("quantizer")


@pytest.mark.parametrize("outer_loop", ["pd_lowpass", "observer_corrector"])
def test_the_filtered_loops_start_at_the_first_reading(outer_loop):
    """The backward difference's memory q[n-1] and the observer's estimate theta_o (v_o = 0)
    are the encoders' first reading of the move's start: the loop starts at rest."""
    arm = load_arm(ROOT / "sdf" / "two_link.sdf")
    cl = build_closed_loop(LoopConfig(outer_loop=outer_loop, motion=MOVE, plant_params=arm))
    ctx = cl.create_context()
    q_meas = cl.quantize(MOVE.q_start)
    assert np.max(np.abs(q_meas - MOVE.q_start)) > 0        # a reading, not q itself
    diff = cl.subsystem("differentiator").GetSubsystemByName("backward_difference")
    np.testing.assert_array_equal(
        diff.GetMyContextFromRoot(ctx).get_discrete_state_vector().CopyToVector(), q_meas)
    if outer_loop == "observer_corrector":
        obs = cl.subsystem("observer").GetSubsystemByName("observer_dynamics")
        x = obs.GetMyContextFromRoot(ctx).get_discrete_state_vector().CopyToVector()
        np.testing.assert_array_equal(x[0::2], q_meas)
        np.testing.assert_array_equal(x[1::2], np.zeros(2))
