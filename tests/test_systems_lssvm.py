"""LS-SVM decoupler (section 3.4): learning the inverse dynamics, the dual system, the
hyper-parameter choice, the Drake system and its gradient, the closed loop.

The "known inverse dynamics" is the analytic BPS model of App. C
(``scara_drake.dynamics.inverse_dynamics``); the training torques come from Drake's
``CalcInverseDynamics`` of the plant, so the two sides are independent.
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

from scara_drake import dynamics
from scara_drake.diagrams import build_closed_loop
from scara_drake.gains import OuterLoopGains
from scara_drake.simulation import simulate
from scara_drake.systems.inner_loops import make_inner_loop
from scara_drake.systems.lssvm import (
    TrainingData,
    _kernel,
    excitation_data,
    fit_lssvm,
    make_lssvm_decoupler,
)
from scara_drake.trajectory import motion

# a small grid keeps the fit fast on a loaded machine (the default grid has 15 points)
GRID = dict(sigmas=(13.0, 20.0), gammas=(1e7, 1e9))


@pytest.fixture(scope="module")
def model():
    from scara_drake import ScaraParameters

    return fit_lssvm(excitation_data(ScaraParameters.nominal(), n_samples=600, seed=1), **GRID)


def test_recovers_the_inverse_dynamics_on_held_out_data(nominal, model):
    """600 training samples; 300 held-out samples of another excitation (other seed). RMS
    error relative to each joint's torque spread: shoulder and elbow within 5 % (measured
    2.3 / 1.3 %), the wrist, whose torque is small (std 0.45 N m) within 25 % (12 %; 4 % with
    1500 samples)."""
    test = excitation_data(nominal, n_samples=300, seed=2)
    truth = dynamics.inverse_dynamics(test.q, test.qd, test.qdd, nominal.bps())
    np.testing.assert_allclose(test.tau, truth, atol=1e-6)         # Drake = App. C
    err = model.predict(test.q, test.qd, test.qdd) - truth
    rel = np.sqrt(np.mean(err**2, axis=0)) / np.std(truth, axis=0)
    assert np.all(rel < [0.05, 0.05, 0.25]), rel
    assert model.info["n_samples"] == 600 and model.info["fit_time_s"] > 0


def test_dual_system_is_solved_and_grid_choice_is_the_best(model):
    """[[0, 1^T], [1, K + I/gamma]] [b; alpha] = [0; y] holds for every joint, and each
    joint's (sigma, gamma) has the smallest validation error of the grid."""
    from scara_drake import ScaraParameters

    data = excitation_data(ScaraParameters.nominal(), n_samples=600, seed=1)
    for j in range(3):
        K = _kernel(model.support, model.sigma[j])
        a = model.alpha[:, j]
        assert abs(a.sum()) < 1e-6 * np.abs(a).sum()
        resid = K @ a + a / model.gamma[j] + model.bias[j] - data.tau[:, j]
        assert np.abs(resid).max() < 1e-6 * (1 + np.abs(data.tau[:, j]).max())
        scores = {k: v[j] for k, v in model.info["grid"].items()}
        assert scores[(model.sigma[j], model.gamma[j])] == min(scores.values())


def test_drake_system_and_its_gradient(nominal, model):
    """The decoupler's tau is the model's prediction; its AutoDiff Jacobian w.r.t. u at rest
    is the learned inertia, close to M(q) (within 10 % of |M|; the gradient is analytic and
    equals a finite difference)."""
    law = make_lssvm_decoupler(model=model)
    q0 = np.array([0.2, 2.5, 1.0])
    ad = law.ToAutoDiffXd()
    ctx = ad.CreateDefaultContext()
    x = InitializeAutoDiff(np.concatenate([q0, np.zeros(6)]))[:, 0]
    for k, name in enumerate(("q", "qd", "u")):
        ad.GetInputPort(name).FixValue(ctx, x[3 * k:3 * k + 3])
    J = ExtractGradient(ad.GetOutputPort("tau").Eval(ctx))
    M = dynamics.mass_matrix(q0, nominal.bps())
    assert np.abs(J[:, 6:9] - M).max() < 0.1 * np.abs(M).max()
    u = np.array([1.0, -2.0, 3.0])
    h = 1e-2          # the large alphas of a wide kernel put round-off in small steps
    fd = np.column_stack([(model.predict_one(q0, np.zeros(3), u + h * e)
                           - model.predict_one(q0, np.zeros(3), u - h * e)) / (2 * h)
                          for e in np.eye(3)])
    _, Jf = model.jacobian_one(q0, np.zeros(3), u)
    np.testing.assert_allclose(Jf[:, 6:9], fd, atol=1e-4)


def test_tracks_motion_1(model):
    """The learned decoupler in the full loop (no model: the 7 % error of the model-based
    laws has no counterpart here; its error is the learning error). Completes and settles
    with errors below 2e-3 rad."""
    r = simulate(build_closed_loop(outer_loop="pd", motion=motion(1),
                                   gains=OuterLoopGains(wd_hz=(10.0, 10.0, 10.0)),
                                   flexible=False, inner_loop="lssvm",
                                   inner_options={"model": model}))
    assert r.status.completed, r.status
    assert np.all(np.abs(r.error).max(axis=0) < 2e-3)


def test_missing_or_bad_training_data(nominal):
    gains = OuterLoopGains(wd_hz=(10.0, 10.0, 10.0))
    with pytest.raises(ValueError, match="needs training data"):
        make_inner_loop("lssvm", nominal, gains=gains)
    with pytest.raises(ValueError, match="needs training data"):
        fit_lssvm(None)
    with pytest.raises(ValueError, match="fitted LSSVM"):
        make_lssvm_decoupler(model=None)
    z = np.zeros((20, 3))
    with pytest.raises(ValueError, match=r"tau must have shape \(N, 3\)"):
        TrainingData(z, z, z, np.zeros((20, 2)))
    with pytest.raises(ValueError, match="finite"):
        TrainingData(z, z, np.full((20, 3), np.nan), z)
    with pytest.raises(ValueError, match="at least 10"):
        TrainingData(z[:5], z[:5], z[:5], z[:5])
    with pytest.raises(ValueError, match="same length"):
        TrainingData(z, z, z, z[:15])
    with pytest.raises(ValueError, match="n_samples"):
        excitation_data(nominal, n_samples=3, seed=0)


def test_fit_refuses_a_split_with_a_part_below_ten_samples(nominal):
    """The hold-out split takes round(fraction * n) validation rows: 38 samples at the default
    0.25 give 28 + 10 (fits), 37 give 28 + round(9.25) = 9: refused, naming the split,
    before any fitting (it used to fail inside the split with "TrainingData needs at least 10
    samples, got 9"). 20 samples at 0.5 give 10 + 10 (fits), 21 at 0.55 give 9 + 12."""
    data = excitation_data(nominal, n_samples=60, seed=4)

    def first(n):
        return TrainingData(data.q[:n], data.qd[:n], data.qdd[:n], data.tau[:n])

    fit_lssvm(first(38), sigmas=(9.0,), gammas=(1e7,))
    with pytest.raises(ValueError, match=r"^fit_lssvm splits the 37 samples into 28 for "
                                         r"training and 9 for validation \(validation_fraction"
                                         r"=0\.25\); each part needs at least 10 samples"):
        fit_lssvm(first(37), sigmas=(9.0,), gammas=(1e7,))
    fit_lssvm(first(20), sigmas=(9.0,), gammas=(1e7,), validation_fraction=0.5)
    with pytest.raises(ValueError, match=r"into 9 for training and 12 for validation"):
        fit_lssvm(first(21), sigmas=(9.0,), gammas=(1e7,), validation_fraction=0.55)
