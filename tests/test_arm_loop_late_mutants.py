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
import pytest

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


def _in(system, ctx, port):
    return system.GetInputPort(port).Eval(system.GetMyContextFromRoot(ctx))


@pytest.mark.parametrize("outer_loop", ["pd", "pd_lowpass", "observer_corrector"])
def test_every_outer_loop_gets_the_move_and_feeds_the_decoupler_eq_3_1(outer_loop):
    """At t = 0.3 s (a sample) the outer loop reads the move's q, qd, qdd there; the
    decoupler gets the loop's q_fb, qd_fb and u and commands tau = M(q) u + h(q, qd) + b qd
    (eq. 3.1 on the model arm), which is what the DAC receives; the logger records them."""
    arm = load_arm(ROOT / "sdf" / "two_link.sdf")
    cl = build_closed_loop(LoopConfig(outer_loop=outer_loop, motion=MOVE, plant_params=arm))
    ctx, _, _ = _moved(cl, np.array([1e-4, -5e-5]), np.array([0.8, -1.3]))
    ctx.SetTime(0.3)
    ref = MOVE.evaluate(0.3)
    pd = cl.subsystem("pd")
    if outer_loop == "pd":
        seen = np.split(pd.get_input_port(0).Eval(pd.GetMyContextFromRoot(ctx)), 4)
        u, qd_fb = np.split(_out(pd, ctx), 2)
        q_fb = seen[3]
    else:
        seen = [_in(pd, ctx, p) for p in ("q_ref", "qd_ref", "qdd_ref")]
        u = pd.GetOutputPort("u").Eval(pd.GetMyContextFromRoot(ctx))
        if outer_loop == "pd_lowpass":
            q_fb, qd_fb = _in(pd, ctx, "q"), _out(cl.subsystem("lowpass"), ctx)
        else:
            cor = cl.subsystem("corrector")
            q_fb, qd_fb = (cor.GetOutputPort(p).Eval(cor.GetMyContextFromRoot(ctx))
                           for p in ("q_substitute", "qd_substitute"))
    for k in range(3):
        np.testing.assert_allclose(seen[k], ref[k], rtol=1e-12, atol=1e-15)
    dec = cl.subsystem("decoupler")
    for port, value in (("q", q_fb), ("qd", qd_fb), ("u", u)):
        np.testing.assert_array_equal(_in(dec, ctx, port), value)
    assert np.max(np.abs(qd_fb)) > 1e-3 and np.max(np.abs(u)) > 1.0
    tau = arm.inverse_dynamics(q_fb, qd_fb, u) + arm.joint_damping * qd_fb
    np.testing.assert_allclose(_out(dec, ctx), tau, rtol=1e-12)
    np.testing.assert_allclose(_in(cl.subsystem("dac"), ctx, "tau_cmd"), tau, rtol=1e-12)
    row = cl.logger.get_input_port().Eval(cl.logger.GetMyContextFromRoot(ctx))
    np.testing.assert_allclose(row[cl.signal_slices["u"]], u, rtol=1e-14)
    np.testing.assert_allclose(row[cl.signal_slices["tau_cmd"]], tau, rtol=1e-12)


def test_either_arm_alone_is_both_and_a_given_model_is_kept():
    """check_arm_config: plant_params or model_params alone is both arms; a model of the
    same file with other parameters stays the model (the plant keeps its own)."""
    from scara_drake.arm_loop import check_arm_config

    arm = load_arm(ROOT / "sdf" / "two_link.sdf")
    model = arm.perturbed(0.07, np.ones(6))
    for kw in ({"plant_params": arm}, {"model_params": arm}):
        plant, mod = check_arm_config(LoopConfig(outer_loop="pd", motion=MOVE, **kw))
        assert plant is arm and mod is arm
    plant, mod = check_arm_config(LoopConfig(outer_loop="pd", motion=MOVE, plant_params=arm,
                                             model_params=model))
    assert plant is arm and mod is model
    assert np.max(np.abs(mod.standard_parameters - arm.standard_parameters)) > 0.01


class _Reference:
    """A reference of the arm's joints that is not an ArmMove (as an ArmExcitation)."""

    def __init__(self, move):
        self._move = move
        self.num_joints, self.duration, self.t_end = move.num_joints, move.duration, move.t_end

    def evaluate(self, t):
        return self._move.evaluate(t)

    def reference_source(self, period):
        return self._move.reference_source(period)


def test_another_reference_of_the_arms_joints_drives_the_loop():
    arm = load_arm(ROOT / "sdf" / "two_link.sdf")
    cl = build_closed_loop(LoopConfig(outer_loop="pd", motion=_Reference(MOVE),
                                      plant_params=arm))
    ctx = cl.create_context()
    ctx.SetTime(0.3)
    pd = cl.subsystem("pd")
    seen = np.split(pd.get_input_port(0).Eval(pd.GetMyContextFromRoot(ctx)), 4)
    for k, ref in enumerate(MOVE.evaluate(0.3)):
        np.testing.assert_allclose(seen[k], ref, rtol=1e-12, atol=1e-15)


def _refusal(**kw) -> str:
    base = {"outer_loop": "pd", "motion": MOVE}
    with pytest.raises(ValueError) as err:
        LoopConfig(**(base | kw))
    return str(err.value)


def test_a_refused_arm_config_names_the_field_and_what_it_got():
    """The culprit: the field, and the type or value given (not the prose)."""
    arm = load_arm(ROOT / "sdf" / "two_link.sdf")
    for field in ("plant_params", "model_params"):
        msg = _refusal(**{field: "puma"}, **{({"plant_params", "model_params"} - {field}).pop():
                                              arm})
        assert msg.startswith(field) and msg.endswith("got str")
    msg = _refusal(plant_params=arm, hardware="fast")
    assert msg.startswith("hardware") and msg.endswith("got str")
    msg = _refusal(plant_params=arm, outer_loop=np.array([1.0, 2.0]))
    assert msg.startswith("outer_loop") and "array([1., 2.])" in msg


def test_a_model_of_another_file_or_other_joints_is_refused(tmp_path):
    """The same arm: the same file and the same joints; a copy elsewhere or one joint of it
    is another arm, named by its file."""
    arm = load_arm(ROOT / "sdf" / "two_link.sdf")
    copy = tmp_path / "copy_of_two_link.sdf"
    copy.write_text((ROOT / "sdf" / "two_link.sdf").read_text())
    other = load_arm(copy)
    assert other.joint_names == arm.joint_names
    msg = _refusal(plant_params=arm, model_params=other)
    assert msg.startswith("model_params") and "copy_of_two_link.sdf" in msg
    one = load_arm(ROOT / "sdf" / "two_link.sdf", joints=("shoulder",))
    msg = _refusal(plant_params=arm, model_params=one)
    assert msg.startswith("model_params") and "two_link.sdf" in msg
