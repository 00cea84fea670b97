"""Every inner law with every decoupled outer loop (ch. 3, 4, 8): track or refuse.

Independent references: computed torque (eq. 3.1) with the same outer loop for the tracking
bound; Drake's AutoDiff linearisation of plant + law for the loop each observer models; the
true robot's parameters for the adaptive laws' Lyapunov functions.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Demultiplexer

from scara_drake import dynamics
from scara_drake.analysis import worst_case_model
from scara_drake.analysis.inner_loops import simulate_state_feedback
from scara_drake.diagrams import build_closed_loop
from scara_drake.gains import REPORT_GAINS, OuterLoopGains
from scara_drake.parameters import ScaraParameters
from scara_drake.simulation import simulate
from scara_drake.systems.inner_loops import law_options, make_inner_loop, observer_input
from scara_drake.systems.plant import make_plant
from scara_drake.trajectory import motion

pytestmark = pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")

LAWS = ("computed_torque", "adaptive_computed_torque", "passivity", "adaptive_passivity",
        "lssvm")
OUTER = ("pd", "pd_lowpass", "observer_corrector")
MODEL = worst_case_model([math.pi] * 3, 0.07)       # the 7 % worst case


@functools.cache
def _max_error(law: str, outer: str) -> float:
    """Motion 1, 7 % worst-case model, the issue's full loop, safety bound lifted: max |e|
    [rad] over the joints."""
    r = simulate(build_closed_loop(outer_loop=outer, motion=1, model_params=MODEL,
                                   inner_loop=law, error_bound_rad=100.0))
    assert r.status.completed, r.status
    return float(np.abs(r.error).max())


@pytest.mark.parametrize("outer", OUTER)
@pytest.mark.parametrize("law", LAWS)
def test_every_pair_tracks_or_is_refused(law, outer):
    """Within twice computed torque's max error with the same outer loop, or 0.03 rad
    (before: adaptive computed torque + PD-lowpass 4.6 rad, passivity + observer 1.5 rad);
    the LS-SVM without data is refused at build time, naming both."""
    if law == "lssvm":
        with pytest.raises(ValueError, match=rf"inner_loop='lssvm' with outer_loop='{outer}'"):
            build_closed_loop(outer_loop=outer, motion=1, inner_loop=law)
        return
    bound = max(2.0 * _max_error("computed_torque", outer), 0.03)
    assert _max_error(law, outer) <= bound


def _linearised_accelerations(law_name: str, x: np.ndarray, inputs: dict[str, np.ndarray]):
    """d/d[x; inputs] of the plant's acceleration and of the observer's input signal, from
    Drake's AutoDiff of the diagram plant + law (perfect model, the law on the true state)."""
    params = ScaraParameters.nominal()
    gains = REPORT_GAINS["observer_corrector"]
    b = DiagramBuilder()
    plant = b.AddSystem(make_plant(params, vertical="clamped"))
    law = b.AddSystem(make_inner_loop(law_name, params, gains=gains, period=1e-3,
                                      **law_options(law_name, "observer_corrector")))
    split = b.AddSystem(Demultiplexer([3, 3]))
    b.Connect(plant.get_state_output_port(), split.get_input_port(0))
    b.Connect(split.get_output_port(0), law.GetInputPort("q"))
    b.Connect(split.get_output_port(1), law.GetInputPort("qd"))
    names = [n for n in inputs if law.HasInputPort(n)]
    for n in names:
        b.ExportInput(law.GetInputPort(n), n)
    b.Connect(law.GetOutputPort("tau"), plant.get_actuation_input_port())
    b.ExportInput(plant.get_applied_generalized_force_input_port(), "tau_disturbance")
    b.ExportOutput(plant.get_generalized_acceleration_output_port(), "qdd")
    if observer_input(law_name) == "law":
        b.ExportOutput(law.GetOutputPort("qdd_model"), "observer_u")
    ad = b.Build().ToAutoDiffXd()
    ctx = ad.CreateDefaultContext()
    values = np.concatenate([x] + [inputs[n] for n in inputs])
    v = InitializeAutoDiff(values).ravel()
    ad_plant = ad.GetSubsystemByName(plant.get_name())
    ad_plant.SetPositionsAndVelocities(ad_plant.GetMyMutableContextFromRoot(ctx), v[:6])
    k = 6
    for n in inputs:
        if n in names:
            ad.GetInputPort(n).FixValue(ctx, v[k:k + 3])
        k += 3
    ad.GetInputPort("tau_disturbance").FixValue(ctx, np.zeros(3) * v[0])
    qdd = ExtractGradient(ad.GetOutputPort("qdd").Eval(ctx))
    if observer_input(law_name) == "law":
        obs = ExtractGradient(ad.GetOutputPort("observer_u").Eval(ctx))
    else:                                   # the PD's u: the exported input u itself
        obs = np.zeros_like(qdd)
        obs[:, 6 + 3 * list(inputs).index("u"):][:, :3] = np.eye(3)
    return qdd, obs


@pytest.mark.parametrize("law", ["computed_torque", "adaptive_computed_torque", "passivity",
                                 "adaptive_passivity"])
@pytest.mark.parametrize("moving", [False, True])
def test_observer_models_the_loop_the_law_leaves(law, moving):
    """The observer of Fig. 4.1 models the joint as 1/s^2 driven by its u input: that input
    (the PD's u for the computed-torque laws, the law's qdd_model for the passivity laws)
    must be the plant's acceleration to first order in the state and every input, at rest
    and moving (the Jacobians from Drake's AutoDiff agree to 1e-9). The PD's u does NOT
    model the passivity laws' loop: their acceleration does not depend on u at all."""
    q = np.array([0.3, 2.0, 1.0])
    qd = np.array([1.0, 0.5, -0.5]) if moving else np.zeros(3)
    inputs = {"q_ref": q + [1e-3, -2e-3, 5e-4], "qd_ref": qd + [0.01, -0.02, 0.0],
              "qdd_ref": np.array([2.0, -1.0, 3.0]), "u": np.array([2.5, -0.7, 2.0])}
    qdd, obs = _linearised_accelerations(law, np.concatenate([q, qd]), inputs)
    np.testing.assert_allclose(obs, qdd, atol=1e-9 * max(1.0, np.abs(qdd).max()))
    if observer_input(law) == "law":
        u_cols = slice(6 + 9, 6 + 12)
        np.testing.assert_allclose(qdd[:, u_cols], 0.0, atol=1e-12)


GAINS = OuterLoopGains(wd_hz=(10.0, 10.0, 10.0))


@pytest.mark.parametrize("outer", OUTER)
@pytest.mark.parametrize("law", ["adaptive_computed_torque", "adaptive_passivity"])
def test_adaptive_lyapunov_functions_with_each_outer_loops_options(nominal, law, outer):
    """The adaptive laws as each outer loop builds them (PD + lowpass: adaptation on the raw
    velocity; adaptive passivity there damps with K_D = M(q) diag(k_D)) keep their
    Lyapunov functions non-increasing under exact state feedback at the samples (eq. 3.15
    / Slotine-Li with the true robot; tolerances as test_systems_adaptive and
    test_systems_passivity: 2 % and 5 % of V(0) per step, V falls below 20 %)."""
    m = motion(1)
    opts = law_options(law, outer)
    ctl = make_inner_loop(law, worst_case_model(m.q_end), gains=GAINS, **opts)
    run = simulate_state_feedback(ctl, m, plant_params=nominal, gains=GAINS)
    a_true = nominal.bps()
    if law == "adaptive_passivity":
        _, _, s = ctl.design.references(run.q, run.qd, run.q_ref, run.qd_ref, run.qdd_ref)
        V = ctl.design.lyapunov(s, dynamics.mass_matrix(run.q, a_true), run.bps_estimate,
                                a_true)
        tol = 0.05
    else:
        V = ctl.design.lyapunov(run.q_ref - run.q, run.qd_ref - run.qd, run.bps_estimate,
                                a_true)
        tol = 0.02
    assert np.diff(V).max() <= tol * V[0]
    assert V[-1] < 0.2 * V[0]


def test_inertia_damping_refuses_rates_that_do_not_damp(nominal):
    """K_D = M(q) R damps only where M R + R M > 0: the observer-corrector's rates
    (69 / 25 / 79 1/s) break it somewhere in the workspace, a named ValueError."""
    with pytest.raises(ValueError, match="damping='inertia' with damping_rate"):
        make_inner_loop("passivity", nominal, gains=REPORT_GAINS["observer_corrector"],
                        damping="inertia")
    with pytest.raises(ValueError, match="adaptation_velocity must be"):
        make_inner_loop("adaptive_passivity", nominal, gains=GAINS,
                        adaptation_velocity="lowpass")
