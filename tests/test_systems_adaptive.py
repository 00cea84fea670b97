"""Adaptive computed torque (section 3.1.1, eqs. 3.12-3.18) and the projection of estimates.

Independent references: the scalar Lyapunov equation solved by hand for the default Q; the
robot's true parameters for V = x^T P x + a~^T Gamma a~; Drake's AutoDiff linearisation.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from scara_drake import dynamics
from scara_drake.analysis import worst_case_model
from scara_drake.analysis.inner_loops import simulate_state_feedback
from scara_drake.diagrams import build_closed_loop
from scara_drake.gains import OuterLoopGains
from scara_drake.lti.linearize import linearize_discrete
from scara_drake.simulation import simulate
from scara_drake.systems._laws import BpsBounds
from scara_drake.systems.adaptive import (
    AdaptiveComputedTorque,
    craig_design,
    make_adaptive_computed_torque,
)
from scara_drake.systems.inner_loops import make_inner_loop
from scara_drake.trajectory import MoveSequence, motion

GAINS = OuterLoopGains(wd_hz=(10.0, 10.0, 10.0))


def test_lyapunov_equation_and_update_direction(nominal):
    """P solves A^T P + P A = -Q (eq. 3.14); for Q = diag(K_P, I) the 2 x 2 equations give
    p12 = 1/2, p22 = 1/kd, so B^T P x = e/2 + e'/kd."""
    kp, kd = np.array([3948.0, 2000.0, 900.0]), np.array([125.7, 90.0, 60.0])
    d = craig_design(model_params=nominal, period=1e-3, kp=kp, kd=kd)
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-np.diag(kp), -np.diag(kd)]])
    np.testing.assert_allclose(A.T @ d.P + d.P @ A, -d.Q, atol=1e-9)
    assert np.all(np.linalg.eigvalsh(d.P) > 0)
    e, ed = np.array([1e-3, -2e-3, 3e-4]), np.array([0.1, 0.02, -0.05])
    np.testing.assert_allclose(d.BtP @ np.concatenate([e, ed]), e / 2 + ed / kd, rtol=1e-9)


def test_bad_designs_raise(nominal):
    kw = dict(model_params=nominal, period=1e-3, kd=[100.0] * 3)
    with pytest.raises(ValueError, match="kp"):
        craig_design(kp=[100.0, 0.0, 100.0], **kw)
    with pytest.raises(ValueError, match="Q must be"):
        craig_design(kp=[100.0] * 3, Q=-np.eye(6), **kw)
    with pytest.raises(ValueError, match="Nyquist"):
        craig_design(kp=[100.0] * 3, accel_filter_hz=600.0, **kw)
    with pytest.raises(ValueError, match="outside the projection"):
        craig_design(kp=[100.0] * 3, bounds=BpsBounds((1.0,) * 6, (2.0,) * 6), **kw)
    with pytest.raises(ValueError, match="unstable gains"):
        make_inner_loop("adaptive_computed_torque", nominal,
                        gains=GAINS.replace(kp_override=(0.0, 1.0, 1.0)))


def test_bounds_hold_the_robot_with_payload_and_project_safely(nominal, rng):
    """The default set contains the robot with up to 1 kg; projecting any estimate lands in
    the box with lambda_min(M(q; a)) >= the floor and never moves it away from a point of
    the set (in the Gamma^-1 metric): the property the Lyapunov argument needs."""
    box = BpsBounds.around(nominal)
    a_true = nominal.with_payload(0.5, nominal.R3).bps()
    assert box.contains(a_true) and box.contains(nominal.bps())
    gamma = nominal.bps() ** 2
    lo, hi = np.array(box.lower), np.array(box.upper)
    fixed = 0
    for _ in range(300):
        q = rng.uniform(-np.pi, np.pi, 3)
        a = rng.uniform(0.2 * lo, 1.5 * hi)
        if np.linalg.eigvalsh(dynamics.mass_matrix(q, np.clip(a, lo, hi)))[0] < 4e-3:
            fixed += 1
        p = box.project(a, q, gamma)
        assert box.contains(p)
        assert np.linalg.eigvalsh(dynamics.mass_matrix(q, p))[0] >= 4e-3 - 1e-12
        if np.linalg.eigvalsh(dynamics.mass_matrix(q, a_true))[0] >= 1.001 * box.min_eigenvalue:
            assert np.sum((p - a_true) ** 2 / gamma) <= np.sum((a - a_true) ** 2 / gamma) + 1e-15
    assert fixed > 10          # the eigenvalue condition was exercised, not only the box


def test_adaptation_decouples_at_rest_in_the_linearisation(nominal):
    """At rest the update's Jacobian vanishes (regressor ~ velocity, acceleration; error 0):
    the estimate is a pure integrator uncoupled from the loop, so the law linearises as
    computed torque with its current estimate (what analysis.inner_loops relies on)."""
    law = make_adaptive_computed_torque(model_params=nominal, period=1e-3, kp=[3948.0] * 3,
                                        kd=[125.7] * 3)
    ctx = law.CreateDefaultContext()
    q0 = np.array([0.3, 2.0, -1.0])
    for name, val in (("q", q0), ("qd", np.zeros(3)), ("q_ref", q0), ("qd_ref", np.zeros(3)),
                      ("u", np.zeros(3))):
        law.GetInputPort(name).FixValue(ctx, val)
    ctx.SetDiscreteState(0, np.concatenate([nominal.bps(), np.zeros(6)]))
    lin = linearize_discrete(law, ctx, input_ports=["q", "qd", "q_ref", "qd_ref", "u"],
                             output_ports=["tau"], period=1e-3)
    np.testing.assert_allclose(lin.A[:6, :6], np.eye(6), atol=1e-12)
    np.testing.assert_allclose(lin.A[:6, 6:], 0.0, atol=1e-12)
    np.testing.assert_allclose(lin.B[:6], 0.0, atol=1e-12)
    np.testing.assert_allclose(lin.D[:, 12:15], dynamics.mass_matrix(q0, nominal.bps()),
                               atol=1e-12)                        # tau = M_hat u


def test_lyapunov_function_does_not_increase(nominal):
    """V = x^T P x + a~^T Gamma a~ (eq. 3.15) with the true robot, exact state feedback at
    the samples, acceleration from the law's own filtered difference: V' = -x^T Q x up to
    the hold and the filter's lag (largest step increase measured 0.4 % of V(0));
    tolerance 2 %. With the update's sign flipped V grows over 100-fold."""
    m = motion(1)
    law = make_inner_loop("adaptive_computed_torque", worst_case_model(m.q_end), gains=GAINS)
    run = simulate_state_feedback(law, m, plant_params=nominal, gains=GAINS)
    a_true = nominal.bps()
    V = law.design.lyapunov(run.q_ref - run.q, run.qd_ref - run.qd, run.bps_estimate, a_true)
    assert np.diff(V).max() <= 0.02 * V[0]
    assert V[-1] < 0.2 * V[0]
    flipped = AdaptiveComputedTorque(dataclasses.replace(
        law.design, gamma_inv=tuple(-np.array(law.design.gamma_inv))))
    bad = simulate_state_feedback(flipped, m, plant_params=nominal, gains=GAINS)
    Vb = law.design.lyapunov(bad.q_ref - bad.q, bad.qd_ref - bad.qd, bad.bps_estimate, a_true)
    assert Vb.max() > 10 * V[0]


def test_tracks_motion_1_and_error_falls_over_repetitions(nominal):
    """Full loop (encoder, DAC, delay, backward-difference velocity), 7 % model and a
    0.5 kg payload unknown to the model; motion 1 out, back and out again. Completes with
    errors below 2e-2 rad (the fixed computed torque's wrist error is 1.1e-2 rad with this
    payload); the repeated move's max error is below half the first one's (measured
    5.5e-3 -> 5e-4 rad)."""
    m1 = motion(1)
    back = dataclasses.replace(m1, q_start=m1.q_end, q_end=m1.q_start)
    seq = MoveSequence([m1, back, m1], dwell=0.2)
    plant = nominal.with_payload(0.5, nominal.R3)
    r = simulate(build_closed_loop(outer_loop="pd", motion=seq, gains=GAINS, plant_params=plant,
                                   model_params=worst_case_model(m1.q_end), flexible=False,
                                   inner_loop="adaptive_computed_torque"),
                 duration=seq.t_end + 0.2)
    assert r.status.completed, r.status
    per_move = [np.abs(r.error[(r.t >= mv.t_start) & (r.t < mv.t_end + 0.2)]).max()
                for mv in seq.moves]
    assert max(per_move) < 2e-2
    assert per_move[2] < 0.5 * per_move[0]
