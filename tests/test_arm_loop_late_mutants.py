"""Survivor tests for scara_drake/arm_loop.py written after its full run (issue 26).

Each test builds its own loop: mutmut maps the work of a module-scoped fixture to the first
test that uses it only, so the builders' mutants (``_add_measurement``, ``_add_actuation``,
``_add_pd``) never met the checks of tests/test_arm_loop_mutants.py that share its fixture.

Yardsticks: App. M's reading Tc before the actuation to second order, q - Tc v + Tc^2/2 a
and v - Tc a, a the plant's own generalized acceleration; the encoders' nearest count in
2 pi / 2^20 rad; eq. 5.1's backward difference from the first reading; eq. 2.8's DAC
counts round(Ktau2dac tau_cmd); the disturbance input summed with the ZOH's torque.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from scara_drake.arm import load_arm
from scara_drake.diagrams import build_closed_loop
from scara_drake.loop_config import LoopConfig
from scara_drake.systems.arm_blocks import ArmHardware, ArmMove

ROOT = Path(__file__).resolve().parent.parent
MOVE = ArmMove((0.2, 0.5), (1.0, -0.4), 1.0)
TC = 2e-4
STEP = 2 * np.pi / 2 ** 20


def _two_link(**hardware):
    arm = load_arm(ROOT / "sdf" / "two_link.sdf")
    return build_closed_loop(LoopConfig(outer_loop="pd", motion=MOVE, plant_params=arm,
                                        hardware=ArmHardware(delay_s=TC, **hardware)))


def _moved(cl, dq, v, disturbance=None):
    """A context at rest at the start, then the plant moved by dq [rad] at speed v."""
    ctx = cl.create_context(disturbance_torque=disturbance)
    pctx = cl.plant.GetMyMutableContextFromRoot(ctx)
    cl.plant.SetPositions(pctx, cl.plant.GetPositions(pctx) + dq)
    cl.plant.SetVelocities(pctx, v)
    a = cl.plant.get_generalized_acceleration_output_port().Eval(pctx)
    return ctx, cl.plant.GetPositions(pctx), a


def _out(system, ctx, port=0):
    return system.get_output_port(port).Eval(system.GetMyContextFromRoot(ctx))


def test_the_delay_block_and_the_logger_read_tc_before_the_actuation():
    """``delay`` (documented) gives [q_read; q_read; v - Tc a]; the logger records the
    encoders' reading of q_read as q (fed back to the pd), q_read as q_true, v - Tc a as
    qd_true, the backward difference from the first reading as qd_raw, and the DAC's
    whole counts of tau_cmd."""
    cl = _two_link()
    v = np.array([0.8, -1.3])
    ctx, q, a = _moved(cl, np.array([1e-4, -5e-5]), v, disturbance=[3.0, -2.0])
    assert np.max(np.abs(a)) > 1.0                  # the Tc^2 term's sign is seen
    q_read = q - TC * v + TC * TC / 2 * a
    np.testing.assert_allclose(_out(cl.subsystem("delay"), ctx),
                               np.concatenate([q_read, q_read, v - TC * a]), rtol=1e-14)
    row = cl.logger.get_input_port().Eval(cl.logger.GetMyContextFromRoot(ctx))
    rec = {k: row[s] for k, s in cl.signal_slices.items()}
    q_meas = np.floor(q_read / STEP + 0.5) * STEP
    assert np.max(np.abs(q_meas - q_read)) > 1e-3 * STEP          # a reading, not q itself
    np.testing.assert_array_equal(rec["q"], q_meas)
    pd_in = cl.subsystem("pd").get_input_port(0).Eval(
        cl.subsystem("pd").GetMyContextFromRoot(ctx))
    np.testing.assert_array_equal(pd_in[6:], q_meas)               # [q_ref, qd_ref, qdd_ref, q]
    np.testing.assert_allclose(rec["q_true"], q_read, rtol=1e-14)
    np.testing.assert_allclose(rec["qd_true"], v - TC * a, rtol=1e-14)
    q_first = np.floor(np.asarray(MOVE.q_start) / STEP + 0.5) * STEP
    np.testing.assert_allclose(rec["qd_raw"], (q_meas - q_first) / cl.period, rtol=1e-12)
    counts = np.round(rec["tau_cmd"] * cl.hardware.dac_scale(cl.plant_arm))
    assert np.all(np.abs(counts) < 32767) and np.all(np.abs(counts) > 10)
    np.testing.assert_array_equal(rec["dac_counts"], counts)


def test_the_disturbance_and_the_held_torque_reach_the_joints_summed():
    cl = _two_link()
    d = np.array([0.7, -0.3])
    ctx = cl.create_context(disturbance_torque=d)
    zoh = cl.subsystem("zoh")
    zoh.GetMyMutableContextFromRoot(ctx).SetDiscreteState(np.array([5.0, -4.0]))
    held = _out(zoh, ctx)
    pctx = cl.plant.GetMyContextFromRoot(ctx)
    tau = cl.plant.get_applied_generalized_force_input_port().Eval(pctx)
    np.testing.assert_allclose(tau, held + d, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(held, [5.0, -4.0])                # the torque held
