"""The wires' spring in every plant layout build_closed_loop makes (review 21): the vertical
axis clamped (3 DOF) or controlled (4 DOF, the carriage first), beside the joint friction
and the exported disturbance, with a decoupler model other than the plant, on the fused,
DC-motor and custom-wiring paths; the paths without wires refuse them.

The static law is derived by hand: at rest (qd = 0, no gravity on the revolute joints,
Table I.1's PD without integrator) the decoupler commands M_model(q) kp e, which balances
the wires and the disturbance d on the plant's applied force:

    M_model(q) diag(kp) e - K (q - q0) + d = 0,   q = q_end - e

(viscous friction is zero at rest). The plant's own inertia does not enter.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from scara_drake import build_closed_loop, simulate
from scara_drake.batched import simulate_corners
from scara_drake.constants import RAD_PER_COUNT
from scara_drake.dynamics import mass_matrix
from scara_drake.gains import REPORT_GAINS
from scara_drake.outer_loops import wire_outer_loop
from scara_drake.parameters import ScaraParameters
from scara_drake.studies.worst_case import time_domain_worst_case
from scara_drake.systems.friction import JointFriction
from scara_drake.systems.stiffness import JointStiffness
from scara_drake.trajectory import motion_end

K = np.array([0.06, 0.02, 0.004])
NEUTRAL = (2.6, 1.0, 3.6)
Q_END = np.array([math.pi, 0.0, math.pi])          # motion 4's end


def _static_error(model: ScaraParameters, d: np.ndarray) -> np.ndarray:
    kp = np.diag(REPORT_GAINS["pd"].kp)
    e = np.zeros(3)
    for _ in range(4):                       # fixed point of the law above, M at q_end - e
        e = np.linalg.solve(mass_matrix(Q_END - e, model.bps()) @ kp + np.diag(K),
                            K * (Q_END - np.asarray(NEUTRAL)) - d)
    return e


@pytest.mark.parametrize("vertical", ["clamped", "controlled"])
def test_the_wires_act_at_the_revolute_indices_in_both_plant_layouts(vertical):
    # the block inside the built loop, on a plant state set by hand: the wires' torque at
    # the revolute joints' velocity indices from their position indices, nothing on the
    # carriage (a (0, 1, 2) layout in the 4-DOF plant would read z and push the carriage)
    loop = build_closed_loop(outer_loop="pd", motion=4, flexible=False, vertical=vertical,
                             joint_stiffness=JointStiffness(tuple(K), neutral=NEUTRAL))
    ctx = loop.create_context()
    plant = loop.plant
    n = plant.num_positions()
    assert n == (3 if vertical == "clamped" else 4)
    q = np.array([0.4, 2.2, -0.3, 1.7])[:n]
    plant.SetPositions(plant.GetMyMutableContextFromRoot(ctx), q)
    block = loop.subsystem("joint_stiffness")
    got = block.get_output_port(0).Eval(block.GetMyContextFromRoot(ctx))
    rev = [plant.GetJointByName(j).position_start() for j in ("shoulder", "elbow", "wrist")]
    want = np.zeros(n)
    want[rev] = -K * (q[rev] - np.asarray(NEUTRAL))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-15)
    if vertical == "controlled":
        assert rev == [1, 2, 3] and got[0] == 0.0


@pytest.mark.parametrize("vertical", ["clamped", "controlled"])
def test_static_error_with_friction_and_a_disturbance_in_both_plant_layouts(vertical):
    # clamped: friction, wires and the disturbance meet in one Adder on the plant's applied
    # force; controlled: friction and wires there, the disturbance on the actuation. Either
    # way the rest is the law of the module docstring, and the carriage stays where held.
    d = np.array([0.004, -0.003, 0.0005])
    loop = build_closed_loop(outer_loop="pd", motion=4, flexible=False, dac=False,
                             quantize=False, vertical=vertical,
                             joint_friction=JointFriction(fv=(0.05, 0.05, 0.01)),
                             joint_stiffness=JointStiffness(tuple(K), neutral=NEUTRAL))
    assert loop.has_subsystem("joint_friction") and loop.has_subsystem("joint_stiffness")
    res = simulate(loop, motion_end(loop.motion) + 3.0, disturbance_torque=d)
    assert res.status.completed, res.status
    e = _static_error(ScaraParameters.nominal(), d)
    np.testing.assert_allclose(res.error[-1], e, rtol=0.005, atol=3 * RAD_PER_COUNT)
    # the disturbance's share is seen on every joint: several times the tolerance
    assert np.all(np.abs(e - _static_error(ScaraParameters.nominal(), 0 * d))
                  > 20 * RAD_PER_COUNT)
    if vertical == "controlled":
        z = res.signals["z"][-1]
        assert z == pytest.approx(loop.options.vertical_position_m, abs=1e-5)


def test_the_static_error_is_the_decoupler_models_not_the_plants():
    # the decoupler's model 10 % lighter in every parameter than the plant: the rest is set
    # by M_model (the law); the plant's M would give an error about 10 % smaller
    plant = ScaraParameters.nominal()
    model = plant.perturbed(0.1, -np.ones(9))
    loop = build_closed_loop(outer_loop="pd", motion=4, flexible=False, dac=False,
                             quantize=False, plant_params=plant, model_params=model,
                             error_bound_rad=0.2,
                             joint_stiffness=JointStiffness(tuple(K), neutral=NEUTRAL))
    res = simulate(loop, motion_end(loop.motion) + 3.0)
    assert res.status.completed, res.status
    e_model, e_plant = _static_error(model, np.zeros(3)), _static_error(plant, np.zeros(3))
    np.testing.assert_allclose(res.error[-1], e_model, rtol=0.005, atol=3 * RAD_PER_COUNT)
    assert np.all(np.abs(e_model - e_plant) > 0.05 * np.abs(e_plant))


@pytest.mark.parametrize("variant", ["fused", "dc_motor", "custom wiring"])
def test_every_build_path_keeps_the_wires(variant):
    # the fused outer loop, the DC motors' actuation and a wiring function of the user's
    # all reach the plant through the same actuation stage: same static law
    kw = {"fused": {"fused": True}, "dc_motor": {"actuators": "dc_motor"},
          "custom wiring": {"outer_loop": functools.partial(wire_outer_loop, outer_loop="pd"),
                            "gains": REPORT_GAINS["pd"]}}[variant]
    args = {"outer_loop": "pd", "motion": 4, "flexible": False, "dac": False,
            "quantize": False, "joint_stiffness": JointStiffness(tuple(K), neutral=NEUTRAL)}
    loop = build_closed_loop(**{**args, **kw})
    assert loop.has_subsystem("joint_stiffness")
    res = simulate(loop, motion_end(loop.motion) + 3.0)
    assert res.status.completed, res.status
    np.testing.assert_allclose(res.error[-1], _static_error(ScaraParameters.nominal(),
                                                            np.zeros(3)),
                               rtol=0.005, atol=3 * RAD_PER_COUNT)


def test_the_paths_without_the_wires_refuse_them_by_name():
    # the batched corners and the time-domain worst case model no wires: a JointStiffness
    # given to them is an error naming it, never dropped
    w = JointStiffness(tuple(K))
    with pytest.raises(ValueError, match=r"unknown closed-loop option\(s\) \['joint_stiffness'\]"):
        simulate_corners(4, np.ones((1, 9)), error=0.07, outer_loop="pd", joint_stiffness=w)
    for batched in (None, False):
        with pytest.raises(ValueError, match=r"option\(s\) \['joint_stiffness'\]"):
            time_domain_worst_case(4, outer_loop="pd", corners=1, batched=batched,
                                   joint_stiffness=w)
