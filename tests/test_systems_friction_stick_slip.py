"""The stick-slip joint friction (JointFriction.bristle; systems/friction.py).

Independent reference: three decoupled inertias M_j (a double integrator written here,
not the library's plant) under the friction system and a known applied torque, integrated
by the same fixed 1 ms RK2 step as the closed loop. What the law must give is known in
closed form: a joint at rest holds any torque below its static friction fs at the elastic
deflection tau / k; above fs it breaks free and slides at the Coulomb level fc, to the
terminal velocity (tau - fc) / fv; the regularised sign (no bristle) cannot hold it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import VectorLogSink

from scara_drake.diagrams import build_closed_loop
from scara_drake.loop_config import LoopConfig
from scara_drake.parameters import ScaraParameters
from scara_drake.simulation import simulate
from scara_drake.systems.friction import (
    JointFriction,
    bristle_for,
    bristle_for_arm,
    make_joint_friction,
)

H = 1e-3
M = np.array([0.25, 0.2, 0.025])          # the arm's smallest diagonal inertias, rounded


class _Inertias(LeafSystem):
    """x = [q; v], M v' = tau_friction + tau_applied(t)."""

    def __init__(self, applied):
        super().__init__()
        self._applied = applied
        self.DeclareContinuousState(3, 3, 0)
        self._tau = self.DeclareVectorInputPort("tau", 3)
        self.DeclareVectorOutputPort("state", 6, self._out, {self.all_state_ticket()})

    def _out(self, context, output: BasicVector):
        output.SetFromVector(context.get_continuous_state_vector().CopyToVector())

    def DoCalcTimeDerivatives(self, context, derivatives):  # noqa: N802
        x = context.get_continuous_state_vector().CopyToVector()
        tau = self._tau.Eval(context) + self._applied(context.get_time())
        derivatives.get_mutable_vector().SetFromVector(np.concatenate([x[3:], tau / M]))


def _run(friction, applied, duration, v0=(0.0, 0.0, 0.0)):
    """(t, q, v) of the three inertias under ``friction`` and ``applied(t)`` [N m]."""
    b = DiagramBuilder()
    body = b.AddSystem(_Inertias(applied))
    fr = b.AddSystem(make_joint_friction(friction, period=H))
    b.Connect(body.GetOutputPort("state"), fr.GetInputPort("state"))
    b.Connect(fr.GetOutputPort("tau"), body.GetInputPort("tau"))
    log = b.AddSystem(VectorLogSink(6, H))
    b.Connect(body.GetOutputPort("state"), log.get_input_port())
    sim = Simulator(b.Build())
    ctx = sim.get_mutable_context()
    body_ctx = body.GetMyMutableContextFromRoot(ctx)
    body_ctx.SetContinuousState(np.concatenate([np.zeros(3), v0]))
    ResetIntegratorFromFlags(sim, "runge_kutta2", H)
    sim.AdvanceTo(duration)
    data = log.FindLog(sim.get_context()).data()
    return log.FindLog(sim.get_context()).sample_times(), data[:3].T, data[3:].T


FC = (0.2, 0.15, 0.08)
FS = (0.3, 0.25, 0.12)
FV = (0.5, 0.4, 0.05)
BRISTLE = bristle_for(M, period=H)
STICKY = JointFriction(fc=FC, fv=FV, stribeck=(FS, (0.05,) * 3), bristle=BRISTLE)
#: On the coupled SCARA arm (the closed loops below) the bristle is sized on the arm.
ARM_BRISTLE = bristle_for_arm(ScaraParameters.nominal().bps(), period=H)
ARM_STICKY = JointFriction(fc=FC, fv=FV, stribeck=(FS, (0.05,) * 3), bristle=ARM_BRISTLE)


def test_bristle_for_is_a_critically_damped_ring_at_omega():
    k, c = bristle_for([0.25, 0.2, 0.025], period=1e-3, omega_h=0.5, damping_ratio=0.7)
    omega = 500.0
    np.testing.assert_allclose(k, np.array([0.25, 0.2, 0.025]) * omega ** 2, rtol=1e-12)
    np.testing.assert_allclose(c, 2 * 0.7 * np.array([0.25, 0.2, 0.025]) * omega, rtol=1e-12)


def test_a_joint_at_rest_holds_a_torque_below_fs_at_the_elastic_deflection():
    """A push ramped over 0.1 s to tau = 0.9 fs on every joint, then held to 1 s (as App.
    D pushes a joint at rest): each settles at q = tau / k (the bristle's deflection) and
    stays; the regularised law (no bristle) creeps off by far more. (A step would slip:
    the damper's share of the bristle force overshoots tau by e^-2 = 13.5 % on the way.)"""
    tau = 0.9 * np.array(FS)

    def push(t):
        return tau * min(t / 0.1, 1.0)

    t, q, v = _run(STICKY, push, 1.0)
    np.testing.assert_allclose(q[-1], tau / np.array(BRISTLE[0]), rtol=1e-3)
    assert np.all(np.abs(v[-1]) < 1e-9)
    # held: the deflection over the last half second moves by less than a thousandth of it
    late = t >= 0.5
    assert np.all(np.ptp(q[late], axis=0) < 1e-3 * tau / np.array(BRISTLE[0]))
    creep = JointFriction(fc=FS, fv=FV)      # Coulomb at fs, regularised sign
    _, q_reg, _ = _run(creep, push, 1.0)
    assert np.all(np.abs(q_reg[-1]) > 100 * tau / np.array(BRISTLE[0]))


@pytest.mark.parametrize("fraction, slips", [(0.97, False), (1.03, True)])
def test_breakaway_is_at_the_static_friction(fraction, slips):
    tau = fraction * np.array(FS)
    _, q, _ = _run(STICKY, lambda t: tau, 0.5)
    moved = np.abs(q[-1]) > 10 * np.array(FS) / np.array(BRISTLE[0])
    assert np.all(moved == slips), (fraction, q[-1])


def test_sliding_is_at_the_coulomb_level_to_the_terminal_velocity():
    """tau = 2 fs: after breakaway the joint slides at g(v) -> fc (the Stribeck peak decays
    over vs = 0.05 rad/s) plus fv v, so it reaches (tau - fc) / fv (the static level fs
    would give (tau - fs) / fv: 0.6 / 0.5 vs 0.4 / 0.5 rad/s on the shoulder)."""
    tau = 2.0 * np.array(FS)
    t, _, v = _run(STICKY, lambda t: tau, 3.0)
    terminal = (tau - np.array(FC)) / np.array(FV)
    # time constants M / fv: 0.5, 0.5, 0.5 s; 3 s is 6 of them (e^-6 = 0.25 %)
    np.testing.assert_allclose(v[-1], terminal, rtol=5e-3)


def test_below_fs_an_oscillating_torque_gives_presliding_without_drift():
    """tau = 0.8 fs sin(2 pi 2 t): the joint follows tau / k elastically, back to the
    start every period: no ratcheting (the mean over whole periods is zero)."""
    amp = 0.8 * np.array(FS)
    t, q, _ = _run(STICKY, lambda t: amp * math.sin(2 * math.pi * 2.0 * t), 2.0)
    k = np.array(BRISTLE[0])
    np.testing.assert_allclose(np.abs(q).max(axis=0), amp / k, rtol=0.02)
    whole = t < 2.0
    assert np.all(np.abs(q[whole].mean(axis=0)) < 0.02 * amp / k)


def test_a_kicked_stuck_joint_rings_down_and_a_too_stiff_bristle_diverges():
    """A joint at rest, kicked with v0 = 1e-3 rad/s (the spring's elastic range: k d stays
    below fs): with omega h = 1, critically damped, it is at rest again within 20 ms; with
    omega h = 2.2 the RK2 step's root 1 - omega h + (omega h)^2 / 2 = 1.22 exceeds 1 and
    the ring grows (the limit bristle_for keeps a factor 2 from)."""
    fr = JointFriction(fc=(5.0,) * 3, bristle=bristle_for(M, period=H))
    t, _, v = _run(fr, lambda t: np.zeros(3), 0.05, v0=(1e-3,) * 3)
    assert np.all(np.abs(v[t >= 0.02]) < 1e-8)
    stiff = JointFriction(fc=(5.0,) * 3, bristle=bristle_for(M, period=H, omega_h=2.2))
    t, _, v = _run(stiff, lambda t: np.zeros(3), 0.05, v0=(1e-9,) * 3)
    assert np.all(np.abs(v[-1]) > 1e-9)


def test_without_friction_levels_the_bristle_is_the_viscous_law_in_the_closed_loop():
    """fc = fs = 0: g = 0, the joint always slips and Ff = fv v, the regularised law's
    value there too: motion 1 on the report's loop gives the same signals to round-off."""
    viscous = JointFriction(fv=(0.03, 0.09, 0.05))
    with_bristle = JointFriction(fv=(0.03, 0.09, 0.05), bristle=ARM_BRISTLE)
    a = simulate(build_closed_loop(outer_loop="pd", motion=1, joint_friction=viscous))
    b = simulate(build_closed_loop(outer_loop="pd", motion=1, joint_friction=with_bristle))
    assert a.status.completed and b.status.completed
    np.testing.assert_allclose(b.q_true, a.q_true, rtol=0, atol=1e-12)


def test_a_stuck_uncommanded_joint_does_not_move_in_the_closed_loop():
    """A move of the shoulder and elbow only, with a static friction on the wrist that
    the decoupled loop's residual torques do not reach (0.02 N m): the wrist's true angle
    stays within the elastic deflection fs / k; frictionless, the model error of the
    decoupler moves it by more than ten times that."""
    from scara_drake.trajectory import PointToPoint

    m = PointToPoint((0.0, 0.0, 0.0), (0.5, -0.5, 0.0), 2.0, 10.0, time_grid=1e-3)
    fs = 0.02
    fr = JointFriction(fc=(0.0, 0.0, fs), bristle=ARM_BRISTLE)
    r = simulate(build_closed_loop(outer_loop="pd", motion=m, joint_friction=fr,
                                   flexible=False))
    assert r.status.completed
    assert np.abs(r.q_true[:, 2]).max() <= fs / fr.bristle[0][2] * 1.0001
    free = simulate(build_closed_loop(outer_loop="pd", motion=m, flexible=False))
    assert np.abs(free.q_true[:, 2]).max() > 10 * fs / fr.bristle[0][2]


def test_law_values_and_projection():
    d = np.array([1e-6, -2e-5, 1e-5])
    v = np.array([0.0, 0.0, 1.0])
    ff, stuck = STICKY.stick_slip(d, v)
    k, c = (np.array(x) for x in BRISTLE)
    g = np.array([FS[0], FS[1], FC[2] + (FS[2] - FC[2]) * math.exp(-(1.0 / 0.05) ** 2)])
    b = k * d + c * v
    expected_stuck = np.abs(b) < g
    np.testing.assert_array_equal(stuck, expected_stuck)
    assert list(expected_stuck) == [True, False, False]   # both branches and a slip at speed
    expected = np.where(expected_stuck, b, g * np.sign(b)) + np.array(FV) * v
    np.testing.assert_allclose(ff, expected, rtol=1e-12)
    p = STICKY.projected(d * 1e3, v)
    np.testing.assert_allclose(np.abs(k * p), np.minimum(np.abs(k * d * 1e3), g), rtol=1e-12)
    with pytest.raises(ValueError, match="needs a bristle"):
        JointFriction(fc=FC).stick_slip(d, v)


@pytest.mark.parametrize("bristle, match", [
    ((1.0, 2.0), "JointFriction.bristle k"),
    (((1e4,) * 3,), "JointFriction.bristle must be"),
    (((1e4, 0.0, 1e4), (1.0,) * 3), r"bristle k \(stiffness \[N m/rad\]\) must be positive"),
    (((1e4,) * 3, (1.0, -1.0, 1.0)), r"bristle c \(damping \[N m s/rad\]\) must be "
                                     "non-negative"),
    (((1e4, math.nan, 1e4), (1.0,) * 3), r"bristle k \(stiffness \[N m/rad\]\) must be "
                                         "finite"),
])
def test_bad_bristles_are_named(bristle, match):
    with pytest.raises(ValueError, match=match):
        JointFriction(fc=FC, bristle=bristle)


@pytest.mark.parametrize("kwargs, match", [
    (dict(inertia=(0.2, 0.0, 0.1), period=1e-3), "inertia must be positive"),
    (dict(inertia=(0.2, 0.1), period=1e-3), "inertia"),
    (dict(inertia=(0.2, 0.1, 0.1), period=0.0), "period must be a positive number"),
    (dict(inertia=(0.2, 0.1, 0.1), period=1e-3, omega_h=math.nan), "omega_h"),
    (dict(inertia=(0.2, 0.1, 0.1), period=1e-3, damping_ratio=-1.0), "damping_ratio"),
])
def test_bad_bristle_for_inputs_are_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        bristle_for(**kwargs)


def test_a_config_file_keeps_the_bristle(tmp_path):
    cfg = LoopConfig(outer_loop="pd", motion=1, joint_friction=STICKY)
    path = tmp_path / "sticky.toml"
    cfg.write(path)
    back = LoopConfig.from_file(path)
    assert back == cfg
    assert back.joint_friction.bristle == STICKY.bristle
    with pytest.raises(ValueError, match="joint_friction"):
        LoopConfig.from_dict({"outer_loop": "pd", "motion": 1, "joint_friction": {
            "fc": [0.1, 0.1, 0.1], "bristle": [[1e4, -1.0, 1e4], [1, 1, 1]]}})


def test_make_joint_friction_refuses_a_bad_period():
    with pytest.raises(ValueError, match="period must be a positive number"):
        make_joint_friction(STICKY, period=-1e-3)


def test_the_fused_loop_sees_the_same_stick_slip_plant():
    """The bristle is part of the plant side: the fused outer loop gives the block
    diagram's true angles bit for bit on Table 6.4's motion 1 with the final gains (the
    compiled controller changes nothing on the plant's side)."""
    from scara_drake.gains import FINAL_GAINS

    kw = dict(outer_loop="pd", motion=1, gains=FINAL_GAINS, joint_friction=ARM_STICKY)
    blocks = simulate(build_closed_loop(**kw))
    fused = simulate(build_closed_loop(fused=True, **kw))
    assert blocks.status.completed and fused.status.completed
    np.testing.assert_array_equal(fused.q_true, blocks.q_true)
