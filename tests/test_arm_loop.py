"""The closed loop of any arm from a file (issue 23): build_closed_loop / simulate with Arms.

Yardsticks: the planar two-link arm's closed form (Spong et al. 2006, sec. 7.4.2, in
tests/test_arm.py), Pinocchio's RNEA for the PUMA 560 (test-only), the z-transform of the
double integrator behind a zero-order hold, T^2 (z + 1) / (2 (z - 1)^2), for the tuner.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from test_arm import _two_link_closed_form

from scara_drake.arm import arm_worst_case_decoupling, load_arm
from scara_drake.arm.base import random_states
from scara_drake.arm_loop import ArmClosedLoop
from scara_drake.constants import DAC_MAX_COUNTS
from scara_drake.diagrams import build_closed_loop
from scara_drake.loop_config import LoopConfig
from scara_drake.parameters import REVOLUTE_JOINTS, default_sdf_path
from scara_drake.simulation import ArmSimulationResult, simulate
from scara_drake.systems.arm_blocks import (
    ArmGains,
    ArmHardware,
    ArmMove,
    equal_bandwidth_gains,
    make_arm_decoupler,
    sensitivity_peak_db,
)

ROOT = Path(__file__).resolve().parent.parent
TWO_LINK = ROOT / "sdf" / "two_link.sdf"
PUMA = ROOT / "sdf" / "puma560.urdf"
TWO_MOVE = ArmMove((0.2, 0.5), (1.0, -0.4), 1.0)
PUMA_MOVE = ArmMove((0.0, 0.3, -0.5, 0.0, 0.4, 0.0), (0.5, -0.2, 0.3, 0.4, -0.3, 0.6), 1.0)


@pytest.fixture(scope="module")
def two_link():
    return load_arm(TWO_LINK)


@pytest.fixture(scope="module")
def puma():
    return load_arm(PUMA)


def _run(arm, move, model=None, **kw):
    cl = build_closed_loop(LoopConfig(outer_loop="pd", motion=move, plant_params=arm,
                                      model_params=model, **kw))
    return cl, simulate(cl)


# ------------------------------------------------------------------------- the blocks
def test_tuner_is_the_6_db_rule_on_the_sampled_double_integrator():
    T = 1e-3
    g = equal_bandwidth_gains(4, ArmHardware())
    assert g.num_joints == 4 and len(set(g.wd_hz)) == 1 and g.zeta == (1.0,) * 4
    wd = g.wd_hz[0]
    # independent: P(z) = T^2 (z + 1) / (2 (z - 1)^2), C(z) = kp + kd (1 - 1/z) / T
    f = np.geomspace(0.01, 0.4999 / T, 20000)
    z = np.exp(2j * math.pi * f * T)
    w = 2 * math.pi * wd
    L = (w * w + 2 * w * (1 - 1 / z) / T) * T * T * (z + 1) / (2 * (z - 1) ** 2)
    assert 20 * np.log10(np.max(np.abs(1 / (1 + L)))) == pytest.approx(6.0, abs=0.01)
    assert sensitivity_peak_db(wd * 1.02) > 6.0
    assert 40.0 < wd < 60.0                   # about 1/20 of the 1 kHz servo rate
    slower = equal_bandwidth_gains(2, ArmHardware(delay_s=5e-4)).wd_hz[0]
    assert slower < 0.9 * wd                  # a delay costs bandwidth


def test_hardware_defaults_and_checks(two_link):
    hw = ArmHardware()
    assert hw.period == 1e-3
    np.testing.assert_allclose(hw.encoder_steps(two_link), 2 * math.pi / 2 ** 20)
    q, _, _ = random_states(two_link, 64, seed=0)
    g = np.abs(two_link.inverse_dynamics(q, 0 * q, 0 * q)).max(axis=0)
    m = np.diagonal(two_link.mass_matrix(q), axis1=1, axis2=2).max(axis=0)
    np.testing.assert_allclose(hw.torque_limits(two_link), 2 * g + 50 * m)
    fixed = ArmHardware(torque_limit=(10.0, 5.0))
    np.testing.assert_allclose(fixed.dac_scale(two_link), [DAC_MAX_COUNTS / 10,
                                                           DAC_MAX_COUNTS / 5])
    for bad, match in (({"delay_s": 1e-3}, "delay_s"), ({"servo_rate_hz": 0}, "servo_rate"),
                       ({"quantize": 1}, "quantize")):
        with pytest.raises(ValueError, match=match):
            ArmHardware(**bad)
    with pytest.raises(ValueError, match="torque_limit"):
        ArmHardware(torque_limit=(1.0, -1.0)).torque_limits(two_link)


def test_move_is_a_rest_to_rest_quintic():
    q, qd, qdd = TWO_MOVE.evaluate(np.array([0.0, 0.5, 1.0, 2.0]))
    np.testing.assert_allclose(q[0], [0.2, 0.5])
    np.testing.assert_allclose(q[1], [0.6, 0.05])        # half way at half time
    np.testing.assert_allclose(q[2:], [[1.0, -0.4]] * 2)
    np.testing.assert_allclose(qd[[0, 2, 3]], 0.0, atol=1e-15)
    np.testing.assert_allclose(qd[1], 1.875 * np.array([0.8, -0.9]))   # 30/16 delta / d
    np.testing.assert_allclose(qdd[[0, 2, 3]], 0.0, atol=1e-12)
    with pytest.raises(ValueError, match="q_start and q_end"):
        ArmMove((0.0,), (1.0, 2.0), 1.0)


def test_decoupler_is_the_closed_form_on_the_model(two_link):
    model = two_link.perturbed(0.07, np.ones(6))
    dec = make_arm_decoupler(model)
    ctx = dec.CreateDefaultContext()
    q, v, a = random_states(two_link, 5, seed=3)
    for k in range(5):
        for name, x in (("q", q[k]), ("qd", v[k]), ("u", a[k])):
            dec.GetInputPort(name).FixValue(ctx, x)
        tau = dec.GetOutputPort("tau").Eval(ctx)
        np.testing.assert_allclose(tau, model.inverse_dynamics(q[k], v[k], a[k]), rtol=1e-12)
        nominal = _two_link_closed_form(q[k], v[k], a[k])[1]
        assert np.max(np.abs(tau - nominal)) > 1e-3          # the model, not the plant


def test_decoupler_is_pinocchios_rnea_on_the_puma(puma):
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromUrdf(str(PUMA))
    data = model.createData()
    dec = make_arm_decoupler(puma)
    ctx = dec.CreateDefaultContext()
    q, v, a = random_states(puma, 4, seed=5)
    for k in range(4):
        for name, x in (("q", q[k]), ("qd", v[k]), ("u", a[k])):
            dec.GetInputPort(name).FixValue(ctx, x)
        ref = pin.rnea(model, data, q[k], v[k], a[k])
        tau = dec.GetOutputPort("tau").Eval(ctx)
        assert np.max(np.abs(tau - ref)) <= 1e-9 * np.max(np.abs(ref))


# --------------------------------------------------------------------- the closed loop
def test_two_link_tracks_with_the_perfect_model_and_stays_stable_at_7_percent(two_link):
    cl, res = _run(two_link, TWO_MOVE)
    assert isinstance(cl, ArmClosedLoop) and isinstance(res, ArmSimulationResult)
    assert res.status.completed
    assert cl.gains == equal_bandwidth_gains(2, ArmHardware())
    err = np.max(np.abs(res.q_ref - res.q_true), axis=0)
    assert np.all(err < 5e-5)                       # a few 6e-6 rad encoder counts
    assert res.t[-1] == pytest.approx(1.5)
    np.testing.assert_allclose(res.q_true[-1], TWO_MOVE.q_end, atol=2e-5)
    # at rest the torque is, on average over the encoder's limit cycle, the closed form's
    # gravity torque there
    g_end = _two_link_closed_form(res.q_true[-1], np.zeros(2), np.zeros(2))[1]
    np.testing.assert_allclose(res.tau[-400:].mean(axis=0), g_end, rtol=2e-3)
    wc = arm_worst_case_decoupling(two_link, 0.07, np.array(TWO_MOVE.q_start))
    _, bad = _run(two_link, TWO_MOVE, two_link.perturbed(0.07, wc.signs))
    e_bad = np.max(np.abs(bad.q_ref - bad.q_true), axis=0)
    assert bad.status.completed and np.all(e_bad < 5e-4)
    assert np.max(e_bad) > 1.2 * np.max(err)        # the model error shows
    # at rest the PD holds the model's gravity error: M^-1 (g - g_hat) / kp, about 1e-4
    assert 1e-5 < abs(bad.q_true[-1] - TWO_MOVE.q_end).max() < 2e-4


def test_puma_tracks_with_the_perfect_model_and_stays_stable_at_7_percent(puma):
    # the default hardware: the DAC's full scale by the rule (the file's bare effort="1000"
    # is a placeholder; tests/test_arm_limits.py shows what it would do to the wrist)
    hw = ArmHardware()
    _, res = _run(puma, PUMA_MOVE, hardware=hw)
    err = np.max(np.abs(res.q_ref - res.q_true), axis=0)
    assert res.status.completed and np.all(err < 5e-5)
    wc = arm_worst_case_decoupling(puma, 0.07, np.array(PUMA_MOVE.q_start))
    assert wc.n_corners == 2 ** 18
    _, bad = _run(puma, PUMA_MOVE, puma.perturbed(0.07, wc.signs), hardware=hw)
    e_bad = np.max(np.abs(bad.q_ref - bad.q_true), axis=0)
    assert bad.status.completed and np.all(e_bad < 5e-4)
    assert not any(m["dac_saturated"] for m in bad.metrics().values())


def test_a_resting_puma_stays_at_rest_under_gravity_with_a_computation_delay(puma):
    """Computed torque with a perfect model holds a resting arm exactly: M q'' = tau - g(q)
    = 0 at every sample. The first reading is taken Tc before the first actuation; the arm
    was at rest there (the held torque before t = 0 balanced gravity), so it is q0 -- a
    zero initial hold read a fall of M^-1 g Tc^2 / 2 (1.7e-6 rad on joint 5 at Tc =
    0.4 ms) and the PD's reaction then moved the arm."""
    q0 = (0.1, -0.7, 0.6, 0.2, 0.5, 0.1)
    hw = ArmHardware(delay_s=0.4e-3, quantize=False, dac=False)
    cl = build_closed_loop(LoopConfig(outer_loop="pd", motion=ArmMove(q0, q0, 1.0),
                                      plant_params=puma, hardware=hw))
    r = simulate(cl, 0.02)
    np.testing.assert_allclose(r.q[0], q0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(r.q_true, np.tile(q0, (len(r.t), 1)), rtol=0, atol=1e-12)


def test_plant_carries_the_plant_arm_and_a_payload_costs_tracking(two_link):
    heavy = two_link.with_payload(2.0, 0.3)
    cl = build_closed_loop(LoopConfig(outer_loop="pd", motion=TWO_MOVE, plant_params=heavy,
                                      model_params=two_link))
    ctx = cl.create_context()
    plant_ctx = cl.plant.GetMyContextFromRoot(ctx)
    np.testing.assert_allclose(cl.plant.CalcMassMatrix(plant_ctx),
                               heavy.mass_matrix(np.array(TWO_MOVE.q_start)), rtol=1e-12)
    res = simulate(cl)
    _, ref = _run(two_link, TWO_MOVE)
    assert np.max(np.abs(res.error)) > 3 * np.max(np.abs(ref.error))


def test_an_arm_with_an_unused_joint_keeps_it_locked():
    scara = load_arm(default_sdf_path(), joints=REVOLUTE_JOINTS)
    move = ArmMove((0.0, 0.5, 0.0), (0.3, 0.2, -0.4), 0.3)
    cl, res = _run(scara, move, gains=ArmGains((20.0,) * 3, (1.0,) * 3))
    assert res.status.completed
    assert np.max(np.abs(res.q_ref - res.q_true)) < 5e-4
    ctx = cl.create_context()
    unused = [cl.plant.get_joint(j) for j in cl.plant.GetJointIndices()
              if cl.plant.get_joint(j).num_velocities() and cl.plant.get_joint(j).name()
              not in scara.joint_names]
    assert unused and all(j.is_locked(cl.plant.GetMyContextFromRoot(ctx)) for j in unused)


@pytest.mark.parametrize("change, match", [
    ({"outer_loop": "decentralized"}, "'decentralized'.*uncompensated"),
    ({"outer_loop": "pid"}, "outer_loop.*'pid'"),
    ({"outer_loop": "pd_lowpass", "gains": ArmGains((10.0,) * 2, (1.0,) * 2)},
     "needs gains.lowpass_hz"),
    ({"outer_loop": "observer_corrector",
      "gains": ArmGains((10.0,) * 2, (1.0,) * 2, observer_hz=20.0)},
     "needs gains.corrector_hz"),
    ({"motion": ArmMove((0.0,), (1.0,), 1.0)}, "ArmMove of the arm's 2 joints"),
    ({"motion": 7}, "ArmMove"),
    ({"hardware": "fast"}, "ArmHardware"),
    ({"gains": ArmGains((10.0,) * 3, (1.0,) * 3)}, "ArmGains of 2 joints"),
    ({"model_params": "puma"}, "model_params must be an Arm"),
])
def test_arm_configs_are_checked(two_link, change, match):
    kw = dict(outer_loop="pd", motion=TWO_MOVE, plant_params=two_link) | change
    with pytest.raises(ValueError, match=match):
        LoopConfig(**kw)


def test_model_of_another_file_is_refused(two_link, puma):
    with pytest.raises(ValueError, match="same arm"):
        LoopConfig(outer_loop="pd", motion=TWO_MOVE, plant_params=two_link,
                   model_params=puma)


def damped_rotor_urdf(name: str, inertia: float, damping: float) -> str:
    """A one-joint URDF: a rotor of inertia ``inertia`` [kg m^2] about z on a continuous
    joint with the file's viscous ``damping`` [N m s/rad]."""
    return f"""<?xml version="1.0"?>
<robot name="{name}">
  <link name="base"/>
  <link name="rotor">
    <inertial><origin xyz="0 0 0"/><mass value="0.1"/>
      <inertia ixx="{inertia:g}" iyy="{inertia:g}" izz="{inertia:g}"
               ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="spin" type="continuous">
    <parent link="base"/><child link="rotor"/><axis xyz="0 0 1"/>
    <dynamics damping="{damping:g}"/>
  </joint>
</robot>
"""


_STIFF_JOINT = damped_rotor_urdf("stiff_damping", 1e-4, 0.5)


def test_a_stiff_joint_damping_is_integrated_not_reported_diverged(tmp_path):
    """One joint about the vertical, I = 1e-4 kg m^2, damping b = 0.5 N m s/rad: the damping
    alone decays at b / I = 5000 1/s, beyond RK2's 2 / h at h = 1 ms (the run blew up and
    was reported as the loop diverging). Reference: I v' = tau - b v under a held torque
    solved in closed form, v(t) = tau/b + (v0 - tau/b) e^(-t b/I), with the loop's sampled
    PD, computed torque tau = I u + b qd (a perfect model) and no delay."""
    path = tmp_path / "stiff.urdf"
    path.write_text(_STIFF_JOINT)
    arm = load_arm(path)
    inertia, b, T = 1e-4, 0.5, 1e-3
    assert arm.joint_damping[0] == b
    assert arm.mass_matrix([0.0])[0, 0] == pytest.approx(inertia, rel=1e-12)
    move = ArmMove((0.0,), (0.5,), 0.3)
    gains = ArmGains(wd_hz=(20.0,), zeta=(1.0,))
    hw = ArmHardware(quantize=False, dac=False)
    res = simulate(build_closed_loop(LoopConfig(outer_loop="pd", motion=move,
                                                plant_params=arm, hardware=hw,
                                                gains=gains)), 0.5)
    assert res.status.completed
    lam = b / inertia
    kp, kd = float(gains.kp[0]), float(gains.kd[0])
    q, v, prev, ref = 0.0, 0.0, 0.0, []
    for k in range(res.t.size):
        ref.append(q)
        qr, qdr, qddr = (float(x[0]) for x in move.evaluate(k * T))
        qd_hat = (q - prev) / T
        prev = q
        tau = inertia * (qddr + kp * (qr - q) + kd * (qdr - qd_hat)) + b * qd_hat
        decay = math.exp(-lam * T)
        q += tau / b * T + (v - tau / b) * (1.0 - decay) / lam
        v = tau / b + (v - tau / b) * decay
    ref = np.array(ref)
    err_ref = move.evaluate(res.t)[0][:, 0] - ref
    assert np.max(np.abs(res.q_true[:, 0] - ref)) < 1e-3 * np.max(np.abs(err_ref))


def test_an_arms_plant_steps_at_most_a_millisecond(two_link, monkeypatch):
    """simulate_arm takes the SCARA's plant step (simulation.plant_step_s): one RK2 step
    per period at 1 kHz and faster, four 1 ms steps per period at 250 Hz."""
    from scara_drake import simulation
    steps = []
    real = simulation.ResetIntegratorFromFlags

    def spy(sim, scheme, h):
        steps.append((scheme, h))
        return real(sim, scheme, h)

    monkeypatch.setattr(simulation, "ResetIntegratorFromFlags", spy)
    for rate in (2000.0, 1000.0, 250.0):
        cl = build_closed_loop(LoopConfig(outer_loop="pd", motion=TWO_MOVE,
                                          plant_params=two_link,
                                          hardware=ArmHardware(servo_rate_hz=rate)))
        res = simulate(cl, 0.2)
        assert res.status.completed and res.t.size == round(0.2 * rate) + 1
    assert steps == [("runge_kutta2", 5e-4), ("runge_kutta2", 1e-3), ("runge_kutta2", 1e-3)]
