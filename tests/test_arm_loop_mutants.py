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


@pytest.mark.parametrize("d, shown", [([1.0], "[1.]"), ([1.0, 2.0, 3.0], "[1., 2., 3.]"),
                                      ([1.0, math.nan], "nan"), ([math.inf, 0.0], "inf")])
def test_a_disturbance_that_is_not_n_finite_torques_is_named(loop, d, shown):
    """The culprit (the argument, the 2 values it needs, the values given) is named."""
    with pytest.raises(ValueError, match="disturbance_torque") as err:
        loop.create_context(disturbance_torque=d)
    assert "2 " in str(err.value) and shown in str(err.value)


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
    delay = loop.subsystem("delay")                 # the documented block: the same rows
    np.testing.assert_allclose(delay.get_output_port(0).Eval(delay.GetMyContextFromRoot(ctx)),
                               np.concatenate([q_read, q_read, v - TC * a]), rtol=1e-14)


def test_without_quantisation_the_encoders_report_q_itself():
    arm = load_arm(ROOT / "sdf" / "two_link.sdf")
    cl = build_closed_loop(LoopConfig(outer_loop="pd", motion=MOVE, plant_params=arm,
                                      hardware=ArmHardware(quantize=False)))
    q = np.array([0.1234567, -0.7654321])
    np.testing.assert_array_equal(cl.quantize(q), q)
    assert not cl.has_subsystem("quantizer")
    whole = cl.quantize([1, -2])                    # a reading in rad, whatever it is given
    assert whole.dtype == np.float64 and whole.tolist() == [1.0, -2.0]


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


def _logged(cl, ctx) -> dict[str, np.ndarray]:
    """The logger's input at ``ctx``, split by the loop's signal_slices."""
    row = cl.logger.get_input_port().Eval(cl.logger.GetMyContextFromRoot(ctx))
    return {k: row[s] for k, s in cl.signal_slices.items()}


def _moved(cl, dq, v):
    """A context at rest at the start, then the plant moved by dq [rad] at speed v."""
    ctx = cl.create_context()
    pctx = cl.plant.GetMyMutableContextFromRoot(ctx)
    cl.plant.SetPositions(pctx, cl.plant.GetPositions(pctx) + dq)
    cl.plant.SetVelocities(pctx, v)
    a = cl.plant.get_generalized_acceleration_output_port().Eval(pctx)
    return ctx, cl.plant.GetPositions(pctx), a


def test_the_loop_feeds_back_and_logs_the_encoders_whole_counts(loop):
    """q logged (and fed back) is the encoders' reading of q - Tc v + Tc^2/2 a; qd_raw the
    backward difference from the first reading (eq. 5.1); the DAC's counts
    round(Ktau2dac tau_cmd) (eq. 2.8), in range here."""
    v = np.array([0.8, -1.3])
    ctx, q, a = _moved(loop, np.array([1e-4, -5e-5]), v)
    rec = _logged(loop, ctx)
    q_read = q - TC * v + TC * TC / 2 * a
    q_meas = loop.quantize(q_read)
    assert np.max(np.abs(q_meas - q_read)) > 1e-3 * STEP          # a reading, not q itself
    np.testing.assert_array_equal(rec["q"], q_meas)
    np.testing.assert_allclose(rec["q_true"], q_read, rtol=1e-14)
    np.testing.assert_allclose(rec["qd_true"], v - TC * a, rtol=1e-14)
    qd_raw = (q_meas - loop.quantize(MOVE.q_start)) / loop.period
    np.testing.assert_allclose(rec["qd_raw"], qd_raw, rtol=1e-12)
    counts = np.round(rec["tau_cmd"] * loop.hardware.dac_scale(loop.plant_arm))
    assert np.all(np.abs(counts) < 32767) and np.all(np.abs(counts) > 10)
    np.testing.assert_array_equal(rec["dac_counts"], counts)


@pytest.mark.parametrize("dac", [True, False])
def test_the_dac_rounds_and_saturates_only_when_on(dac):
    """hardware.dac: counts sat(round(Ktau2dac tau_cmd)) in [-32768, 32767] (eq. 2.8), or
    Ktau2dac tau_cmd itself, beyond full scale, with the DAC off (small-signal runs)."""
    arm = load_arm(ROOT / "sdf" / "two_link.sdf")
    cl = build_closed_loop(LoopConfig(outer_loop="pd", motion=MOVE, plant_params=arm,
                                      hardware=ArmHardware(delay_s=TC, dac=dac)))
    ctx, _, _ = _moved(cl, np.array([2e-4, -1e-4]), np.array([0.8, -1.3]))
    dac_sys = cl.subsystem("dac")
    dctx = dac_sys.GetMyContextFromRoot(ctx)
    raw = dac_sys.GetInputPort("tau_cmd").Eval(dctx) * cl.hardware.dac_scale(arm)
    counts = dac_sys.GetOutputPort("counts").Eval(dctx)
    assert np.max(np.abs(raw)) > 32768 and np.min(np.abs(raw)) < 32000   # one joint beyond
    if dac:
        np.testing.assert_array_equal(counts, np.clip(np.round(raw), -32768, 32767))
    else:
        np.testing.assert_allclose(counts, raw, rtol=1e-14)
        assert np.any(raw != np.round(raw))


def test_the_unactuated_joint_warning_points_at_the_callers_line():
    """stacklevel: the warning names the line that built the loop (here; mutmut's
    trampoline under a mutation run), not a line of the library."""
    from pydrake.common import FindResourceOrThrow

    import scara_drake
    from scara_drake.arm_loop import UnactuatedJointWarning

    acro = load_arm(FindResourceOrThrow("drake/examples/acrobot/Acrobot.urdf"))
    with pytest.warns(UnactuatedJointWarning) as record:
        build_closed_loop(LoopConfig(outer_loop="pd", motion=MOVE, plant_params=acro))
    library = Path(scara_drake.__file__).resolve().parent
    assert len(record) == 1 and not Path(record[0].filename).resolve().is_relative_to(library)
