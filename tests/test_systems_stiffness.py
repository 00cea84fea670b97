"""The wires' spring per joint (scara_drake/systems/stiffness.py, section 2.1): the block
against -k (q - q0), the closed loop's static error against the equilibrium derived by
hand, and the config's checks and round trip."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from scara_drake import LoopConfig, build_closed_loop, simulate
from scara_drake.arm import load_arm
from scara_drake.constants import RAD_PER_COUNT
from scara_drake.dynamics import mass_matrix
from scara_drake.gains import REPORT_GAINS
from scara_drake.loop_config import ConfigError
from scara_drake.parameters import ScaraParameters
from scara_drake.systems.stiffness import JointStiffness, make_joint_stiffness
from scara_drake.trajectory import motion_end

TWO_LINK = Path(__file__).resolve().parents[1] / "sdf" / "two_link.sdf"


def test_the_block_is_minus_k_times_the_angle_from_neutral_at_the_plants_indices():
    # a 4-DOF plant state (vertical axis free) with the revolute joints out of order: a
    # mixed-up q / v index or a sign error shows as a wrong entry
    k, q0 = (0.7, 0.2, 0.05), (0.3, -1.1, 2.0)
    sys = make_joint_stiffness(JointStiffness(k), neutral=q0, n_positions=4, n_velocities=4,
                               q_index=(1, 3, 0), v_index=(2, 0, 3))
    assert sys.get_name() == "joint_stiffness"
    assert sys.num_continuous_states() == sys.num_discrete_state_groups() == 0
    ctx = sys.CreateDefaultContext()
    rng = np.random.default_rng(7)
    for _ in range(5):
        x = rng.normal(size=8)
        sys.get_input_port(0).FixValue(ctx, x)
        y = sys.get_output_port(0).Eval(ctx)
        want = np.zeros(4)
        for j, (iq, iv) in enumerate(((1, 2), (3, 0), (0, 3))):
            want[iv] = -k[j] * (x[iq] - q0[j])
        np.testing.assert_allclose(y, want, rtol=0, atol=1e-15)
    assert JointStiffness(k, neutral=q0).torque((0.3, 0.0, 2.5)) == pytest.approx(
        [0.0, -0.2 * 1.1, -0.05 * 0.5])


def test_the_block_converts_to_autodiff_for_linearisation():
    sys = make_joint_stiffness(JointStiffness((1.0, 2.0, 3.0)), neutral=(0.0, 0.0, 0.0),
                               n_positions=3, n_velocities=3)
    ad = sys.ToAutoDiffXd()
    assert ad.get_output_port(0).size() == 3


@pytest.mark.parametrize("neutral", [None, (2.6, 1.0, 3.6)])
def test_the_pd_holds_the_wires_with_the_static_error_of_the_equilibrium(neutral):
    # Motion 4 (elbow pi -> 0 from extended), Table I.1's PD (no integrator), rigid arm, no
    # DAC or encoder quantisation (the DAC's 1 / 356 N m step is 20 % of the wrist's). At
    # rest the decoupler's command M_model kp e balances the wires: M_model(q) diag(kp) e =
    # K (q - q0) at q = q_end - e (solved by fixed-point iteration): the elbow's wire
    # also shows at the shoulder and wrist through M^-1 (a diagonal-only bug misses it),
    # and q0 is the motion's start (pi, pi, pi) unless given.
    K = np.array([0.06, 0.02, 0.004])
    loop = build_closed_loop(outer_loop="pd", motion=4, flexible=False, dac=False,
                             quantize=False,
                             joint_stiffness=JointStiffness(tuple(K), neutral=neutral))
    assert loop.has_subsystem("joint_stiffness")
    res = simulate(loop, motion_end(loop.motion) + 3.0)
    assert res.status.completed, res.status
    q_end = np.array([math.pi, 0.0, math.pi])
    q0 = np.full(3, math.pi) if neutral is None else np.asarray(neutral)
    a = ScaraParameters.nominal()
    kp = np.diag(REPORT_GAINS["pd"].kp)
    e = np.zeros(3)
    for _ in range(3):          # the arm rests at q = q_end - e: M(q) kp e = K (q - q0)
        e = np.linalg.solve(mass_matrix(q_end - e, a) @ kp + np.diag(K), K * (q_end - q0))
    got = res.error[-1]
    np.testing.assert_allclose(got, e, rtol=0.005, atol=3 * RAD_PER_COUNT)
    assert np.all(np.abs(e) > 40 * RAD_PER_COUNT)   # every joint's share is seen


def test_no_wires_no_block_and_zero_wires_no_static_error():
    plain = build_closed_loop(outer_loop="pd", motion=3, flexible=False)
    assert not plain.has_subsystem("joint_stiffness")
    loop = build_closed_loop(outer_loop="pd", motion=3, flexible=False,
                             joint_stiffness=JointStiffness((0.0, 0.0, 0.0)))
    res = simulate(loop, motion_end(loop.motion) + 1.0)
    ref = simulate(plain, motion_end(plain.motion) + 1.0)
    np.testing.assert_allclose(res.error, ref.error, rtol=0, atol=1e-12)


@pytest.mark.parametrize("kwargs, text", [
    ({"stiffness": (-0.1, 0.0, 0.0)}, "non-negative"),
    ({"stiffness": (0.1, math.nan, 0.0)}, "finite"),
    ({"stiffness": (0.1, 0.2)}, "3 numbers"),
    ({"stiffness": "stiff"}, "3 numbers"),
    ({"stiffness": (0.1, 0.2, 0.3), "neutral": (0.0, math.inf, 0.0)}, "finite"),
])
def test_bad_stiffness_is_a_value_error_naming_it(kwargs, text):
    with pytest.raises(ValueError, match=text) as err:
        JointStiffness(**kwargs)
    assert "JointStiffness." in str(err.value)


@pytest.mark.parametrize("kwargs, label", [
    ({"q_index": (0, 1)}, "q_index"), ({"q_index": (0, 0, 1)}, "q_index"),
    ({"v_index": (0, 1, 3)}, "v_index"), ({"q_index": (0, 1, -1)}, "q_index"),
    ({"v_index": (0, 1.0, 2)}, "v_index"),
])
def test_bad_indices_are_named(kwargs, label):
    with pytest.raises(ValueError, match=f"{label} must be 3 distinct indices in \\[0, 3\\)"):
        make_joint_stiffness(JointStiffness((1.0, 1.0, 1.0)), neutral=(0.0, 0.0, 0.0),
                             **kwargs)


def test_torque_without_a_neutral_and_a_non_stiffness_are_refused():
    with pytest.raises(ValueError, match="neutral"):
        JointStiffness((1.0, 1.0, 1.0)).torque((0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="JointStiffness, got float"):
        make_joint_stiffness(1.0)
    with pytest.raises(ValueError, match="joint_stiffness must be a JointStiffness or None"):
        LoopConfig(joint_stiffness=(1.0, 1.0, 1.0))


def test_a_config_with_wires_round_trips_and_a_bad_file_names_the_key():
    for w in (JointStiffness((0.3, 0.1, 0.02)), JointStiffness((0.3, 0.1, 0.02), (1, 2, 3))):
        cfg = LoopConfig(joint_stiffness=w)
        assert LoopConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ConfigError, match="joint_stiffness"):
        LoopConfig.from_dict({"joint_stiffness": {"stiffness": [0.1, -1, 0]}})


def test_an_arm_from_a_file_refuses_the_scaras_wires():
    arm = load_arm(TWO_LINK)
    with pytest.raises(ValueError, match="joint_stiffness"):
        LoopConfig(plant_params=arm, joint_stiffness=JointStiffness((0.1, 0.1, 0.1)))
