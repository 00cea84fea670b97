"""Tests for the surviving mutants of scara_drake/systems/lssvm.py (issue 14, docs/mutation.md).

Each asserts a value derived independently (a hand computation, an analytic formula, a
physical law). They live apart from the module's main test file so that mutmut re-tests
only the survivors when tests are added here: editing a test file resets every verdict of
the functions its tests cover (a full re-run of the module).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

from scara_drake import ScaraParameters, dynamics
from scara_drake.systems.lssvm import (
    TrainingData,
    _features,
    _kernel,
    excitation_data,
    fit_lssvm,
)


@pytest.fixture(scope="module")
def small():
    """A small fit (80 samples, one grid point) for the model's own algebra."""
    data = excitation_data(None, n_samples=80, seed=11)
    return data, fit_lssvm(data, sigmas=(6.0,), gammas=(1e5,), validation_fraction=0.25,
                           seed=2)


def test_features_and_kernel_by_hand():
    q = np.array([0.3, 0.5, -1.2])
    qd, qdd = np.array([1.0, 2.0, 3.0]), np.array([4.0, 5.0, 6.0])
    np.testing.assert_allclose(_features(q, qd, qdd), [math.cos(0.5), math.sin(0.5),
                                                       math.cos(-1.2), math.sin(-1.2),
                                                       1, 2, 3, 4, 5, 6])
    Z = np.array([[0.0, 0.0], [3.0, 4.0]])
    np.testing.assert_allclose(_kernel(Z, 5.0), [[1, math.exp(-1)], [math.exp(-1), 1]])


def test_training_data_checks_and_split():
    z = np.zeros((20, 3))
    d = TrainingData(z.tolist(), z, z, z)
    assert len(d) == 20 and d.q.dtype == np.float64
    with pytest.raises(ValueError, match=r"^TrainingData.qd must be numeric"):
        TrainingData(z, [["a"] * 3] * 20, z, z)
    with pytest.raises(ValueError, match=r"^TrainingData.q must have shape \(N, 3\), got "
                                         r"\(20,\)"):
        TrainingData(np.zeros(20), z, z, z)
    with pytest.raises(ValueError, match=r"^TrainingData.qdd must be finite"):
        TrainingData(z, z, np.full((20, 3), np.inf), z)
    with pytest.raises(ValueError, match=r"^TrainingData arrays must have the same length, "
                                         r"qd has 15, q has 20"):
        TrainingData(z, z[:15], z, z)
    assert len(TrainingData(z[:10], z[:10], z[:10], z[:10])) == 10
    data = TrainingData(*(np.arange(120.0).reshape(40, 3) + k for k in range(4)))
    train, val = data.split(0.25, seed=3)
    assert (len(train), len(val)) == (30, 10)
    rows = np.sort(np.r_[train.q[:, 0], val.q[:, 0]])
    np.testing.assert_array_equal(rows, data.q[:, 0])          # a partition of the rows
    np.testing.assert_array_equal(val.tau - val.q, 3.0)         # rows stay together
    assert len(data.split(0.26, seed=0)[1]) == 10                 # round(10.4)


def test_excitation_respects_its_bounds_and_seed():
    """|q'| <= qd_max and |q''| <= qdd_max (the amplitude scaling), and the bounds are
    used (not far below); tau is the robot's inverse dynamics (App. C); n samples, the seed
    repeats them, the torque noise has the given standard deviation."""
    d = excitation_data(None, n_samples=130, seed=5, qd_max=2.0, qdd_max=3.0,
                        base_frequency_hz=0.5, harmonics=3, samples_per_trajectory=20)
    assert len(d) == 130
    assert np.abs(d.qd).max() <= 2.0 + 1e-12 and np.abs(d.qdd).max() <= 3.0 + 1e-12
    assert np.abs(d.qd).max() > 0.3 * 2.0 or np.abs(d.qdd).max() > 0.3 * 3.0
    np.testing.assert_allclose(d.tau, dynamics.inverse_dynamics(
        d.q, d.qd, d.qdd, ScaraParameters.nominal().bps()), atol=1e-9)
    again = excitation_data(None, n_samples=130, seed=5, qd_max=2.0, qdd_max=3.0,
                            base_frequency_hz=0.5, harmonics=3, samples_per_trajectory=20)
    np.testing.assert_array_equal(again.q, d.q)
    noisy = excitation_data(None, n_samples=400, seed=5, torque_noise_nm=0.5)
    clean = excitation_data(None, n_samples=400, seed=5)
    np.testing.assert_array_equal(noisy.q, clean.q)
    assert np.std(noisy.tau - clean.tau) == pytest.approx(0.5, rel=0.1)
    for kwargs, name in ((dict(qd_max=0.0), "qd_max"), (dict(qdd_max=-1.0), "qdd_max"),
                         (dict(base_frequency_hz=math.nan), "base_frequency_hz"),
                         (dict(torque_noise_nm=-0.1), "torque_noise_nm")):
        with pytest.raises(ValueError, match=f"^{name} must be"):
            excitation_data(None, n_samples=20, seed=0, **kwargs)


def test_jacobian_and_prediction_paths_agree(small):
    """The analytic Jacobian in q (through cos/sin of q2, q3; the shoulder does not enter)
    and q' equals central differences; predict (batch), predict_one (float, AutoDiff) agree."""
    _, model = small
    q, qd, u = np.array([0.2, 2.5, 1.0]), np.array([0.5, -1.0, 2.0]), np.array([1.0, -2, 3])
    tau, J = model.jacobian_one(q, qd, u)
    np.testing.assert_allclose(tau, model.predict_one(q, qd, u), rtol=1e-12)
    np.testing.assert_allclose(model.predict(np.stack([q, q]), np.stack([qd, qd]),
                                             np.stack([u, u]))[1], tau, rtol=1e-10)
    np.testing.assert_allclose(model.predict(q, qd, u), tau, rtol=1e-10)
    h = 1e-5
    x = np.r_[q, qd, u]
    fd = np.column_stack([(model.predict_one(*np.split(x + h * e, 3))
                           - model.predict_one(*np.split(x - h * e, 3))) / (2 * h)
                          for e in np.eye(9)])
    np.testing.assert_allclose(J, fd, rtol=1e-5, atol=1e-6 * np.abs(J).max())
    np.testing.assert_allclose(J[:, 0], 0.0, atol=1e-12)
    xa = InitializeAutoDiff(x)[:, 0]
    out = model.predict_one(xa[:3], xa[3:6], xa[6:])
    np.testing.assert_allclose(ExtractValue(out).ravel(), tau, rtol=1e-12)
    np.testing.assert_allclose(ExtractGradient(out), J, rtol=1e-12, atol=1e-15)


def test_fit_info_and_checks(small):
    """info: the sample count, the validation RMS of the held-out quarter and its ratio to
    the held-out torque's spread; bad grids and fractions are named."""
    data, model = small
    _, val = data.split(0.25, seed=2)
    rms = np.array(model.info["validation_rms_nm"])
    np.testing.assert_allclose(model.info["validation_relative"],
                               rms / np.std(val.tau, axis=0), rtol=1e-12)
    assert model.info["n_samples"] == 80 and list(model.info["grid"]) == [(6.0, 1e5)]
    np.testing.assert_array_equal(model.sigma, [6.0] * 3)
    np.testing.assert_array_equal(model.gamma, [1e5] * 3)
    for kwargs in (dict(sigmas=()), dict(gammas=(0.0,)), dict(sigmas=(-1.0, 2.0))):
        with pytest.raises(ValueError, match=r"^sigmas and gammas must be non-empty and "
                                             r"positive"):
            fit_lssvm(data, **kwargs)
    for frac in (0.0, 1.0):
        with pytest.raises(ValueError, match=r"^validation_fraction must lie in \(0, 1\)"):
            fit_lssvm(data, validation_fraction=frac)
    with pytest.raises(ValueError, match=r"^data must be a TrainingData, got dict"):
        fit_lssvm({})
