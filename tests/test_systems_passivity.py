"""Slotine-Li passivity-based laws (report section 8.2): Coriolis matrix, skew symmetry,
the law's linearisation, the adaptive law's Lyapunov function, closed-loop tracking.

Independent references: Drake's MultibodyPlant (CalcMassMatrix, CalcBiasTerm) for the
Coriolis matrix, including a geometry with R1 != R2 that the report's robot does not have;
the Lyapunov function V = 1/2 s^T M s + 1/2 a~^T Gamma^-1 a~ evaluated with the TRUE robot.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

from scara_drake import dynamics
from scara_drake.analysis import worst_case_model
from scara_drake.analysis.inner_loops import simulate_state_feedback
from scara_drake.diagrams import build_closed_loop
from scara_drake.gains import OuterLoopGains
from scara_drake.simulation import simulate
from scara_drake.systems.inner_loops import make_inner_loop, passivity_gains
from scara_drake.systems.passivity import (
    AdaptivePassivity,
    make_adaptive_passivity,
    make_passivity,
)
from scara_drake.systems.plant import make_plant
from scara_drake.trajectory import MoveSequence, motion

pytestmark = pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")

GAINS = OuterLoopGains(wd_hz=(10.0, 10.0, 10.0))


def _drake_terms(params, q, v):
    """M(q) and the bias c(q, v) = C(q, v) v from Drake's plant (vertical axis clamped)."""
    plant = make_plant(params, vertical="clamped")
    ctx = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(ctx, np.concatenate([q, v]))
    return plant.CalcMassMatrix(ctx), plant.CalcBiasTerm(ctx), plant, ctx


@pytest.mark.parametrize("geometry", ["report", "R1 != R2"])
def test_coriolis_matrix_skew_symmetry_and_drake(nominal, rng, geometry):
    """M' - 2 C skew-symmetric, C v = h, and C equals the polarised Drake bias (ours is from
    the BPS closed form: a wrong a3/a4 split or a missing R2 would show with R1 != R2)."""
    params = nominal if geometry == "report" else nominal.replace(R1=0.26, R2=0.17)
    a = params.bps()
    plant = make_plant(params, vertical="clamped")
    ctx = plant.CreateDefaultContext()

    def drake_bias(q, v):
        plant.SetPositionsAndVelocities(ctx, np.concatenate([q, v]))
        return plant.CalcBiasTerm(ctx)

    for _ in range(8):
        q, v = rng.uniform(-np.pi, np.pi, 3), rng.uniform(-6, 6, 3)
        C = dynamics.coriolis_matrix(q, v, a)
        eps = 1e-6
        Mdot = (dynamics.mass_matrix(q + eps * v, a) - dynamics.mass_matrix(q - eps * v, a)) \
            / (2 * eps)
        N = Mdot - 2 * C
        assert np.abs(N + N.T).max() < 1e-8 * (1 + np.abs(Mdot).max())
        np.testing.assert_allclose(C @ v, dynamics.bias(q, v, a), atol=1e-12)
        # Drake's polarised bias, column by column
        C_drake = np.column_stack([(drake_bias(q, v + e) - drake_bias(q, v - e)) / 4
                                   for e in np.eye(3)])
        np.testing.assert_allclose(C, C_drake, atol=1e-9)
        plant.SetPositions(ctx, q)
        np.testing.assert_allclose(dynamics.mass_matrix(q, a), plant.CalcMassMatrix(ctx),
                                   atol=1e-12)


def test_passivity_regressor_is_linear_in_the_parameters(nominal, rng):
    """Y(q, q', q'_r, q''_r) a = M q''_r + C(q, q') q'_r for three different robots."""
    for params in (nominal, nominal.with_payload(0.5, 0.25), nominal.replace(R1=0.3, R2=0.15)):
        a = params.bps()
        q, qd, qdr, qddr = rng.normal(0, 2, (4, 3))
        lhs = dynamics.passivity_regressor(q, qd, qdr, qddr) @ a       # one-state fast path
        rhs = dynamics.mass_matrix(q, a) @ qddr + dynamics.coriolis(q, qd, qdr, a)
        np.testing.assert_allclose(lhs, rhs, atol=1e-12)
        batch = dynamics.passivity_regressor(*(np.stack([x, -x]) for x in (q, qd, qdr, qddr)))
        np.testing.assert_allclose(batch[0] @ a, rhs, atol=1e-12)
        # the eq. 2.5 regressor's one-state fast path: Y(q, q', q'') a = M q'' + h
        np.testing.assert_allclose(dynamics.regressor(q, qd, qddr) @ a,
                                   dynamics.inverse_dynamics(q, qd, qddr, a), atol=1e-12)


def test_law_linearisation_at_rest(nominal):
    """At rest tau = M_hat (q''_ref - Lambda q~') - K_D (q~' + Lambda q~): the Jacobians of
    the Drake system (AutoDiff) against that formula, K_D = k_D diag M_hat(q)."""
    model = nominal.perturbed(0.07, np.ones(9))
    lam, rate = np.array([50.0, 60.0, 70.0]), np.array([80.0, 90.0, 100.0])
    law = make_passivity(model_params=model, period=1e-3, Lambda=lam, damping_rate=rate)
    ad = law.ToAutoDiffXd()
    ctx = ad.CreateDefaultContext()
    q0 = np.array([0.4, 2.0, -1.0])
    x = InitializeAutoDiff(np.concatenate([q0, np.zeros(3), q0, np.zeros(6)]))[:, 0]
    for k, name in enumerate(("q", "qd", "q_ref", "qd_ref", "qdd_ref")):
        ad.GetInputPort(name).FixValue(ctx, x[3 * k:3 * k + 3])
    J = ExtractGradient(ad.GetOutputPort("tau").Eval(ctx))
    M = dynamics.mass_matrix(q0, model.bps())
    KD = np.diag(rate * np.diag(M))
    np.testing.assert_allclose(J[:, 12:15], M, atol=1e-12)                   # qdd_ref
    np.testing.assert_allclose(J[:, 3:6], -(M * lam[None, :] + KD), atol=1e-10)  # qd
    np.testing.assert_allclose(J[:, 9:12], M * lam[None, :] + KD, atol=1e-10)     # qd_ref
    np.testing.assert_allclose(J[:, 6:9], KD * lam[None, :], atol=1e-10)          # q_ref


def test_gain_mapping_equal_bandwidth():
    """Lambda and k_D are the roots of s^2 + kd s + kp (poles of computed torque's error
    dynamics); complex poles map to the natural frequency on both."""
    g = OuterLoopGains(wd_hz=(10.0, 5.0, 3.0), zeta=(1.0, 2.0, 0.5))
    lam, rate = passivity_gains(g)
    wd = 2 * np.pi * np.array([10.0, 5.0, 3.0])
    np.testing.assert_allclose(lam[0], wd[0]) and np.testing.assert_allclose(rate[0], wd[0])
    roots = np.sort(np.roots([1.0, g.kd[1], g.kp[1]]).real)
    np.testing.assert_allclose([-roots[1], -roots[0]], [lam[1], rate[1]])
    np.testing.assert_allclose([lam[2], rate[2]], [wd[2], wd[2]])


def test_bad_gains_raise(nominal):
    with pytest.raises(ValueError, match="Lambda"):
        make_passivity(model_params=nominal, period=1e-3, Lambda=[-1, 1, 1], damping_rate=10)
    with pytest.raises(ValueError, match="exactly one"):
        make_passivity(model_params=nominal, period=1e-3, Lambda=10)
    with pytest.raises(ValueError, match="unstable gains"):
        make_inner_loop("passivity", nominal, gains=GAINS.replace(kd_override=(0.0, 1, 1)))
    with pytest.raises(ValueError, match="adaptation_rate"):
        make_adaptive_passivity(model_params=nominal, period=1e-3, Lambda=10, damping_rate=10,
                                adaptation_rate=0.0)


@pytest.mark.parametrize("law", ["passivity", "adaptive_passivity"])
def test_tracks_motion_1_with_the_7_percent_model(law):
    """Full loop (encoder, DAC, delay, backward-difference velocity) at 10 Hz with the App. G
    worst-case model: the run completes, settles, and the errors stay far below the 0.05 rad
    brake bound (measured: 3e-4 / 5e-4 / 7e-4 rad for passivity, about half of that
    adaptive; the bound 2e-3 is 3x the largest). Stability with the nominal plant: the
    linearised loops in test_systems_inner_loops."""
    m = motion(1)
    r = simulate(build_closed_loop(outer_loop="pd", motion=m, gains=GAINS,
                                   model_params=worst_case_model(m.q_end), flexible=False,
                                   inner_loop=law))
    assert r.status.completed, r.status
    assert np.all(np.abs(r.error).max(axis=0) < 2e-3)
    assert all(v["settling_time_s"] is not None for v in r.metrics().values())


def _lyapunov(law, run, a_true):
    _, _, s = law.design.references(run.q, run.qd, run.q_ref, run.qd_ref, run.qdd_ref)
    M = dynamics.mass_matrix(run.q, a_true)
    return law.design.lyapunov(s, M, run.bps_estimate, a_true)


def test_adaptive_lyapunov_function_does_not_increase(nominal):
    """V = 1/2 s^T M s + 1/2 a~^T Gamma^-1 a~ with the true robot, exact state feedback:
    V' = -s^T K_D s <= 0 in continuous time; the servo hold adds O(T^2) per step (2 % of
    V(0) at 1 kHz, 0.1 % at 4 kHz measured). Tolerance 5 % per step; the same law with the
    update's sign flipped grows V 50-fold in one step and 1800-fold over the move."""
    m = motion(1)
    model = worst_case_model(m.q_end)
    law = make_inner_loop("adaptive_passivity", model, gains=GAINS)
    run = simulate_state_feedback(law, m, plant_params=nominal, gains=GAINS)
    V = _lyapunov(law, run, nominal.bps())
    assert np.diff(V).max() <= 0.05 * V[0]
    assert V[-1] < 0.2 * V[0]
    flipped = AdaptivePassivity(dataclasses.replace(
        law.design, gamma=tuple(-np.array(law.design.gamma))))
    bad = simulate_state_feedback(flipped, m, plant_params=nominal, gains=GAINS,
                                  duration=0.6)
    assert _lyapunov(law, bad, nominal.bps()).max() > 10 * V[0]


def test_adaptive_error_falls_over_repetitions(nominal):
    """Motion 1 out, back and out again with the 7 % model and a 0.5 kg payload the model
    does not know (full loop): the adaptive law's max error on the repeated move is below
    half that of the first (measured 4.1e-3 -> 4.2e-4 rad, wrist); the fixed law repeats its
    error (9.8e-3 rad both times)."""
    m1 = motion(1)
    back = dataclasses.replace(m1, q_start=m1.q_end, q_end=m1.q_start)
    seq = MoveSequence([m1, back, m1], dwell=0.2)
    plant = nominal.with_payload(0.5, nominal.R3)
    model = worst_case_model(m1.q_end)

    def per_move(law):
        r = simulate(build_closed_loop(outer_loop="pd", motion=seq, gains=GAINS,
                                       plant_params=plant, model_params=model, flexible=False,
                                       inner_loop=law), duration=seq.t_end + 0.2)
        assert r.status.completed, r.status
        out = [np.abs(r.error[(r.t >= mv.t_start) & (r.t < mv.t_end + 0.2)]).max()
               for mv in seq.moves]
        return np.array(out), r

    adaptive, run = per_move("adaptive_passivity")
    fixed, _ = per_move("passivity")
    assert adaptive[2] < 0.5 * adaptive[0]
    assert fixed[2] > 0.9 * fixed[0]
    # the estimate moved toward the robot with its payload (a3 = m3 L3 R1 grows 3x)
    a_true, a0 = plant.bps(), model.bps()
    assert abs(run.bps_estimate[-1][2] - a_true[2]) < 0.5 * abs(a0[2] - a_true[2])
