"""Tests for the surviving mutants of scara_drake/systems/lssvm.py (issue 14, docs/mutation.md).

Each asserts a value derived independently (a hand computation, an analytic formula, a
physical law). They live apart from the module's main test file so that mutmut re-tests
only the survivors when tests are added here: editing a test file resets every verdict of
the functions its tests cover (a full re-run of the module).
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

from scara_drake import ScaraParameters, dynamics
from scara_drake.systems.lssvm import (
    LSSVM,
    TrainingData,
    _features,
    _kernel,
    _solve,
    excitation_data,
    fit_lssvm,
    make_lssvm_decoupler,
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


# --- tests for the survivors of the first mutmut run -------------------------------------
# A reference LS-SVM: the bordered dual system of Suykens, [[0, 1^T], [1, K + I/gamma]]
# [b; alpha] = [0; y], built element by element and solved by numpy's general solver.


def _ref_features(q, qd, qdd):
    q = np.atleast_2d(q)
    return np.column_stack([np.cos(q[:, 1]), np.sin(q[:, 1]), np.cos(q[:, 2]), np.sin(q[:, 2]),
                            np.atleast_2d(qd), np.atleast_2d(qdd)])


def _ref_gram(A, B, sigma):
    d2 = ((A[:, None, :] - B[None, :, :]) ** 2).sum(axis=-1)
    return np.exp(-d2 / sigma**2)


def _ref_dual(Z, y, sigma, gamma):
    n = len(Z)
    M = np.zeros((n + 1, n + 1))
    M[0, 1:] = M[1:, 0] = 1.0
    M[1:, 1:] = _ref_gram(Z, Z, sigma) + np.eye(n) / gamma
    sol = np.linalg.solve(M, np.r_[0.0, y])
    return sol[1:], sol[0]                                  # alpha, b


def _synthetic(n, seed, const_wrist=False):
    """Smooth made-up torques of (q, q', q'') (not the robot's: the fit only sees data)."""
    r = np.random.default_rng(seed)
    q = r.uniform(-math.pi, math.pi, (n, 3))
    qd, qdd = r.normal(0, 1.5, (n, 3)), r.normal(0, 4.0, (n, 3))
    if const_wrist:
        q[:, 2], qd[:, 2] = 0.0, 0.0
    tau = np.column_stack([2 * qdd[:, 0] + np.cos(q[:, 1]) * qdd[:, 1],
                           np.sin(q[:, 1]) * qd[:, 0] ** 2 + 0.5 * qdd[:, 1],
                           0.3 * qdd[:, 2] + 0.2 * np.cos(q[:, 2]) - 0.1 * qd[:, 1]])
    return TrainingData(q, qd, qdd, tau)


def _hand_model(sigma=(1.0, 2.0, 3.0)):
    """Two support points, z = 0 and z = 3 e_4 (3 in the shoulder-velocity feature), raw
    features standardised with mean 0 and scale 1."""
    support = np.zeros((2, 10))
    support[1, 4] = 3.0
    return LSSVM(support=support, alpha=np.array([[1.0, 2.0, -1.0], [0.5, -1.0, 4.0]]),
                 bias=np.array([0.1, 0.2, 0.3]), sigma=np.array(sigma),
                 gamma=np.full(3, 1e3), mean=np.zeros(10), scale=np.ones(10))


def test_solve_is_the_bordered_dual_system():
    """_solve gives the alpha and b of the full (N+1) system solved directly, for each column
    of Y (a 1/gamma ridge, b = 1^T H^-1 y / 1^T H^-1 1)."""
    r = np.random.default_rng(4)
    Z = r.normal(size=(12, 10))
    Y = r.normal(size=(12, 2))
    K = _ref_gram(Z, Z, 3.0)
    alpha, b = _solve(K, Y, 5.0)
    for j in range(2):
        a_ref, b_ref = _ref_dual(Z, Y[:, j], 3.0, 5.0)
        np.testing.assert_allclose(alpha[:, j], a_ref, rtol=1e-9, atol=1e-12)
        assert b[j] == pytest.approx(b_ref, rel=1e-9)


def test_fit_grid_scores_choice_and_refit_against_a_reference():
    """Standardisation with the mean and standard deviation of all the data; each grid
    point's validation RMS from the reference dual fitted on the training rows; each joint's
    pick is its smallest score; the final alpha, b are the reference fit on all rows; and a
    prediction at a new point is the reference kernel expansion."""
    data = _synthetic(40, seed=8)
    sigmas, gammas = (2.0, 5.0), (10.0, 1e3)
    model = fit_lssvm(data, sigmas=sigmas, gammas=gammas, validation_fraction=0.25, seed=3)
    raw = _ref_features(data.q, data.qd, data.qdd)
    mean, std = raw.mean(axis=0), raw.std(axis=0)
    np.testing.assert_allclose(model.mean, mean, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(model.scale, std, rtol=1e-12)
    train, val = data.split(0.25, seed=3)
    zt = (_ref_features(train.q, train.qd, train.qdd) - mean) / std
    zv = (_ref_features(val.q, val.qd, val.qdd) - mean) / std
    ref = {}
    for s in sigmas:
        for g in gammas:
            err = []
            for j in range(3):
                a, b = _ref_dual(zt, train.tau[:, j], s, g)
                err.append(_ref_gram(zv, zt, s) @ a + b - val.tau[:, j])
            ref[(s, g)] = np.sqrt(np.mean(np.square(err), axis=1))
    assert set(model.info["grid"]) == set(ref)
    for key, v in ref.items():
        np.testing.assert_allclose(model.info["grid"][key], v, rtol=1e-7)
    keys = list(ref)
    best = [min(keys, key=lambda k, j=j: ref[k][j]) for j in range(3)]
    assert any(b != (sigmas[0], gammas[0]) for b in best)        # the pick is not the first
    np.testing.assert_array_equal(model.sigma, [b[0] for b in best])
    np.testing.assert_array_equal(model.gamma, [b[1] for b in best])
    np.testing.assert_allclose(model.info["validation_rms_nm"],
                               [ref[best[j]][j] for j in range(3)], rtol=1e-7)
    z_all = (raw - mean) / std
    q, qd, qdd = np.array([0.1, -0.4, 2.0]), np.array([0.3, -1.0, 0.5]), np.array([1.0, 2, -3])
    zq = (_ref_features(q, qd, qdd) - mean) / std
    for j, (s, g) in enumerate(best):
        a, b = _ref_dual(z_all, data.tau[:, j], s, g)
        np.testing.assert_allclose(model.alpha[:, j], a, rtol=1e-7, atol=1e-9 * np.abs(a).max())
        assert model.bias[j] == pytest.approx(b, rel=1e-7, abs=1e-9)
        assert model.predict(q, qd, qdd)[j] == pytest.approx(
            (_ref_gram(zq, z_all, s) @ a)[0] + b, rel=1e-7, abs=1e-9)


def test_constant_features_are_left_unscaled():
    """A feature that never changes in the data (the wrist held at 0, at rest) has no
    spread: it is centred but not scaled (scale 1), so the fit stays finite and a new wrist
    angle enters the kernel in raw units."""
    data = _synthetic(40, seed=9, const_wrist=True)
    model = fit_lssvm(data, sigmas=(3.0,), gammas=(100.0,), seed=1)
    raw = _ref_features(data.q, data.qd, data.qdd)
    std = raw.std(axis=0)
    assert np.all(std[[2, 3, 6]] == 0.0) and np.all(std[[0, 1, 4, 5, 7, 8, 9]] > 0.05)
    scale = np.where(std > 0, std, 1.0)
    np.testing.assert_allclose(model.scale, scale, rtol=1e-12)
    z_all = (raw - raw.mean(axis=0)) / scale
    q, qd, qdd = np.array([0.1, -0.4, 1.2]), np.array([0.3, -1.0, 0.4]), np.array([1.0, 2, -3])
    zq = (_ref_features(q, qd, qdd) - raw.mean(axis=0)) / scale
    for j in range(3):
        a, b = _ref_dual(z_all, data.tau[:, j], 3.0, 100.0)
        assert model.predict(q, qd, qdd)[j] == pytest.approx(
            (_ref_gram(zq, z_all, 3.0) @ a)[0] + b, rel=1e-7, abs=1e-9)


def test_singular_grid_points_are_skipped():
    """sigma = 1e12 makes every kernel entry exactly 1.0 (d^2 / sigma^2 < 1e-16); with
    gamma = 1e20 the ridge 1e-20 is lost against 1, so K + I/gamma is the rank-one matrix of
    ones and its Cholesky factorisation fails at the second pivot (1 - 1 = 0). That point
    scores inf for the three joints, the next gamma of the same sigma and the other sigma are
    still scored; a grid with only singular points is refused by name."""
    data = _synthetic(40, seed=10)
    model = fit_lssvm(data, sigmas=(1e12, 2.0), gammas=(1e20, 1e2), seed=0)
    grid = model.info["grid"]
    assert set(grid) == {(1e12, 1e20), (1e12, 1e2), (2.0, 1e20), (2.0, 1e2)}
    assert grid[(1e12, 1e20)] == [math.inf] * 3
    for key in ((1e12, 1e2), (2.0, 1e20), (2.0, 1e2)):
        assert np.all(np.isfinite(grid[key]))
    assert np.all(np.isfinite(model.alpha)) and np.all(np.isfinite(model.info["validation_rms_nm"]))
    with pytest.raises(ValueError, match=r"^fit_lssvm: the kernel system is singular for every "
                                         r"grid point \(sigmas=\[1000000000000\.0\], "
                                         r"gammas=\[1e\+20\]\); use smaller sigma or gamma$"):
        fit_lssvm(data, sigmas=(1e12,), gammas=(1e20,))


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
def test_a_joint_without_any_finite_validation_error_is_refused():
    """Wrist torques of 1e200 N m: every validation error squared overflows to inf for that
    joint, so no (sigma, gamma) can be chosen for it, although the other joints score."""
    d = _synthetic(40, seed=11)
    tau = d.tau.copy()
    tau[:, 2] *= 1e200
    with pytest.raises(ValueError, match=r"^fit_lssvm: "):
        fit_lssvm(TrainingData(d.q, d.qd, d.qdd, tau), sigmas=(3.0,), gammas=(10.0, 100.0))


def test_fit_argument_checks_defaults_and_time():
    """sigma and gamma must be positive (0 refused, 0.5 accepted); no data is named; the
    default seed is 0 (a different seed gives a different split); the fit time lies between
    zero and the wall time of the call."""
    data = _synthetic(40, seed=12)
    for kwargs in (dict(sigmas=(0.0,)), dict(gammas=(0.0, 1.0))):
        with pytest.raises(ValueError, match=r"^sigmas and gammas must be non-empty and "
                                             r"positive"):
            fit_lssvm(data, **kwargs)
    small = fit_lssvm(data, sigmas=(0.5,), gammas=(0.5,))
    assert small.sigma.tolist() == [0.5] * 3 and small.gamma.tolist() == [0.5] * 3
    with pytest.raises(ValueError, match=r"^fit_lssvm needs training data \(TrainingData or "
                                         r"excitation_data\(\.\.\.\)\)$"):
        fit_lssvm(None)
    grid = dict(sigmas=(3.0,), gammas=(10.0,))
    t0 = time.perf_counter()
    default = fit_lssvm(data, **grid)
    wall = time.perf_counter() - t0
    assert 0 < default.info["fit_time_s"] <= wall
    assert default.info["grid"] == fit_lssvm(data, seed=0, **grid).info["grid"]
    assert default.info["grid"] != fit_lssvm(data, seed=1, **grid).info["grid"]


def test_split_rounds_the_validation_rows_and_floors_them_at_one():
    """round(fraction N) validation rows, at least one; a part below the 10 samples of
    TrainingData is refused with its row count."""
    d = _synthetic(40, seed=13)
    assert [len(p) for p in d.split(0.5, seed=0)] == [20, 20]
    for fraction, rows in ((0.01, 1), (0.04, 2)):        # round(0.4) = 0 -> 1; round(1.6) = 2
        with pytest.raises(ValueError, match=f"^TrainingData needs at least 10 samples, "
                                             f"got {rows}$"):
            d.split(fraction, seed=0)


def test_predict_by_hand_at_a_support_point():
    """At z = 0 (a support point, squared distance exactly 0) and with the other support at
    squared distance 9: tau_j = alpha_0j + alpha_1j exp(-9 / sigma_j^2) + b_j."""
    m = _hand_model()
    q = np.zeros(3)                    # features cos 0 = 1 at indices 0 and 2: shift the mean
    m = LSSVM(m.support, m.alpha, m.bias, m.sigma, m.gamma,
              mean=np.array([1.0, 0, 1.0, 0, 0, 0, 0, 0, 0, 0]), scale=np.ones(10))
    expect = [1.0 + 0.5 * math.exp(-9.0) + 0.1, 2.0 - math.exp(-9 / 4) + 0.2,
              -1.0 + 4.0 * math.exp(-1.0) + 0.3]
    np.testing.assert_allclose(m.predict(q, np.zeros(3), np.zeros(3)), expect, rtol=1e-14)
    np.testing.assert_allclose(m.predict_one(q, np.zeros(3), np.zeros(3)), expect, rtol=1e-14)


def test_single_precision_inputs_are_computed_in_double():
    """float32 inputs are converted before the features are formed: the prediction and the
    Jacobian's value equal the reference expansion of the same (float64) numbers to 1e-13."""
    m = _hand_model()
    q = np.array([0.3, 0.9, -1.3], dtype=np.float32)
    qd = np.array([0.5, 2.7, -0.2], dtype=np.float32)
    qdd = np.array([-0.1, 0.4, 0.3], dtype=np.float32)
    z = _ref_features(*(x.astype(np.float64) for x in (q, qd, qdd)))
    expect = np.array([(_ref_gram(z, m.support, s) @ m.alpha[:, j])[0] + m.bias[j]
                       for j, s in enumerate(m.sigma)])
    np.testing.assert_allclose(m.predict(q, qd, qdd), expect, rtol=1e-13)
    np.testing.assert_allclose(m.predict(q[None], qd[None], qdd[None])[0], expect, rtol=1e-13)
    np.testing.assert_allclose(m.jacobian_one(q, qd, qdd)[0], expect, rtol=1e-13)


def test_decoupler_default_name_and_message():
    law = make_lssvm_decoupler(model=_hand_model())
    assert law.get_name() == "decoupler"
    with pytest.raises(ValueError, match=r"^make_lssvm_decoupler needs a fitted LSSVM model "
                                         r"\(fit_lssvm\(data\)\); got dict$"):
        make_lssvm_decoupler(model={})


def test_excitation_single_harmonic_is_a_sine_with_its_offset_and_amplitude():
    """One harmonic: q = c + A sin(w t + phi), w = 2 pi f0, so in each trajectory (20
    consecutive samples) c = q + q''/w^2 and A^2 = (q'/w)^2 + (q''/w^2)^2 are constants
    (q' and q'' are the derivatives of q); the offsets c are spread over [-pi, pi]; A is the
    velocity bound qd_max / w (it binds here: qd_max w < qdd_max) times a random factor in
    [0.3, 1), drawn per trajectory and joint."""
    f0, qd_max, qdd_max = 0.5, 2.0, 30.0
    w = 2 * math.pi * f0
    d = excitation_data(None, n_samples=160, seed=21, qd_max=qd_max, qdd_max=qdd_max,
                        base_frequency_hz=f0, harmonics=1, samples_per_trajectory=20)
    q, qd, qdd = (x.reshape(8, 20, 3) for x in (d.q, d.qd, d.qdd))
    c = q + qdd / w**2
    amp = np.sqrt((qd / w) ** 2 + (qdd / w**2) ** 2)
    np.testing.assert_allclose(c, np.broadcast_to(c[:, :1], c.shape), atol=1e-12)
    np.testing.assert_allclose(amp, np.broadcast_to(amp[:, :1], amp.shape), rtol=1e-12)
    c, factor = c[:, 0], amp[:, 0] / min(qd_max / w, qdd_max / w**2)
    assert np.all(np.abs(c) <= math.pi) and c.min() < -1.5 and c.max() > 1.5
    assert np.all((factor >= 0.3) & (factor < 1.0)), factor
    assert factor.max() - factor.min() > 0.3


def test_excitation_defaults_plant_and_noise_mean():
    """The documented defaults (1500 samples, 8 rad/s, 30 rad/s^2, 0.2 Hz, 5 harmonics, 25
    samples a trajectory); 10 samples are enough; the torque is the inverse dynamics of the
    given (not the nominal) robot; the torque noise has zero mean."""
    d = excitation_data(None, seed=3)
    explicit = excitation_data(None, seed=3, n_samples=1500, qd_max=8.0, qdd_max=30.0,
                               base_frequency_hz=0.2, harmonics=5, samples_per_trajectory=25)
    assert len(d) == 1500
    for name in ("q", "qd", "qdd", "tau"):
        np.testing.assert_array_equal(getattr(d, name), getattr(explicit, name))
    assert len(excitation_data(None, n_samples=10, seed=0)) == 10
    heavy = ScaraParameters.nominal().with_payload(2.0, 0.1)
    e = excitation_data(heavy, n_samples=20, seed=4)
    np.testing.assert_allclose(e.tau, dynamics.inverse_dynamics(e.q, e.qd, e.qdd, heavy.bps()),
                               atol=1e-9)
    nominal = dynamics.inverse_dynamics(e.q, e.qd, e.qdd, ScaraParameters.nominal().bps())
    assert np.abs(e.tau - nominal).max() > 0.1
    noisy = excitation_data(None, n_samples=400, seed=5, torque_noise_nm=0.5)
    clean = excitation_data(None, n_samples=400, seed=5)
    assert abs(np.mean(noisy.tau - clean.tau)) < 0.1          # 3 x 0.5 / sqrt(1200) = 0.04


def test_excitation_two_harmonics_amplitudes_and_relative_phases():
    """Two harmonics, q = c + A1 sin(th1) + A2 sin(th2), th_k = k w t + phi_k: then
    y = q + q''/w^2 = c - 3 A2 sin th2 and z = 4 q + q''/w^2 = 4 c + 3 A1 sin th1, so 200
    samples of a trajectory (t over one period) give |A1|, |A2| and c from the extremes of y
    and z (to ~1e-3), sin th1, sin th2 from y and z, and the signs of cos th1, cos th2 from
    q' / w = A1 cos th1 + 2 A2 cos th2 (signs of A absorbed in th). Checked: the instants
    cover the period (th1 has no gap over 1 rad in the median trajectory; then the two
    estimates of c agree); the relative phase psi = th2 - 2 th1 = phi2 - 2 phi1 is constant
    along a trajectory (in the median: a tiny A1 or A2 blurs it); the bound factor
    max(sum A w / qd_max, sum A w^2 / qdd_max) lies in [0.3, 1]; the ratio A2 / A1 is
    random (not one value); 2 psi (free of the random signs of A, which add pi to psi)
    differs between the trajectories of a joint and is spread over the circle (no arc of
    3.5 rad holds all 24)."""
    n_traj, n_s, w = 8, 200, math.pi
    d = excitation_data(None, n_samples=n_traj * n_s, seed=22, qd_max=3.0, qdd_max=10.0,
                        base_frequency_hz=0.5, harmonics=2, samples_per_trajectory=n_s)
    q, qd, qdd = (x.reshape(n_traj, n_s, 3) for x in (d.q, d.qd, d.qdd))
    y, z = q + qdd / w**2, 4 * q + qdd / w**2
    a2, c = (y.max(1) - y.min(1)) / 6, (y.max(1) + y.min(1)) / 2
    a1, c4 = (z.max(1) - z.min(1)) / 6, (z.max(1) + z.min(1)) / 8
    s1 = np.clip((z - 4 * c[:, None]) / (3 * a1[:, None]), -1, 1)
    s2 = np.clip((c[:, None] - y) / (3 * a2[:, None]), -1, 1)
    k1, k2 = np.sqrt(1 - s1**2), np.sqrt(1 - s2**2)
    signs = [(1, 1), (1, -1), (-1, 1), (-1, -1)]
    res = np.array([np.abs(a1[:, None] * g1 * k1 + 2 * a2[:, None] * g2 * k2 - qd / w)
                    for g1, g2 in signs])
    pick = res.argmin(axis=0)
    g1, g2 = (np.choose(pick, [g[i] for g in signs]) for i in (0, 1))
    th1, th2 = np.arctan2(s1, g1 * k1), np.arctan2(s2, g2 * k2)
    srt = np.sort(th1, axis=1)
    gaps = np.concatenate([np.diff(srt, axis=1), srt[:, :1] + 2 * math.pi - srt[:, -1:]], 1)
    assert np.median(gaps.max(axis=1)) < 1.0
    np.testing.assert_allclose(c4, c, atol=2e-3)
    rel = np.exp(1j * (th2 - 2 * th1)).mean(axis=1)                # (trajectory, joint)
    assert np.median(np.abs(rel)) > 0.95
    factor = np.maximum((a1 * w + a2 * 2 * w) / 3.0, (a1 * w**2 + a2 * 4 * w**2) / 10.0)
    assert np.all((factor > 0.3 - 1e-2) & (factor < 1 + 1e-2)), factor
    ratio = a2 / a1
    assert ratio.max() / ratio.min() > 2.0
    psi2 = np.angle(rel**2)
    for j in range(3):
        spread = np.abs(np.angle(np.exp(1j * (psi2[:, j, None] - psi2[None, :, j]))))
        assert spread.max() > 0.5, psi2[:, j]
    srt = np.sort(psi2.ravel())
    assert np.diff(np.r_[srt, srt[0] + 2 * math.pi]).max() < 2 * math.pi - 3.5, srt


def test_autodiff_state_with_some_plain_float_entries(small):
    """A state whose shoulder angle is AutoDiffXd but whose elbow and wrist angles are plain
    floats (only some variables differentiated): the value is the float prediction and the
    gradient the Jacobian times the input derivatives, zero rows for the float entries (the
    shoulder column of J is zero: it does not enter)."""
    _, model = small
    x = np.r_[0.2, 2.5, 1.0, 0.5, -1.0, 2.0, 1.0, -2.0, 3.0]
    xa = InitializeAutoDiff(x)[:, 0]
    q = np.array([xa[0], 2.5, 1.0], dtype=object)
    out = model.predict_one(q, xa[3:6], xa[6:])
    tau, J = model.jacobian_one(x[:3], x[3:6], x[6:])
    G = np.eye(9)
    G[1:3] = 0.0
    np.testing.assert_allclose(ExtractValue(out).ravel(), tau, rtol=1e-12)
    np.testing.assert_allclose(ExtractGradient(out), J @ G, rtol=1e-12, atol=1e-15)


# -- the session's refusals (46bf838), their messages in full ----------------------------
@pytest.mark.parametrize("kwargs, message", [
    (dict(n_samples=9), "n_samples must be an integer >= 10, got 9"),
    (dict(harmonics=0), "harmonics must be an integer >= 1, got 0"),
    (dict(samples_per_trajectory=0), "samples_per_trajectory must be an integer >= 1, got 0"),
    (dict(samples_per_trajectory=2.0), "samples_per_trajectory must be an integer >= 1, "
                                       "got 2.0"),
    (dict(qd_max=0.0), "qd_max must be a finite number > 0, got 0.0"),
    (dict(qdd_max=None), "qdd_max must be a finite number > 0, got None"),
    (dict(base_frequency_hz=[0.2]), "base_frequency_hz must be a finite number > 0, "
                                    "got [0.2]"),
    (dict(torque_noise_nm=-0.1), "torque_noise_nm must be a finite number >= 0, got -0.1"),
    (dict(torque_noise_nm=None), "torque_noise_nm must be a finite number >= 0, got None"),
])
def test_excitation_refusals_name_the_value_and_the_bound(kwargs, message):
    """float(None) / float([0.2]) raise TypeError: the same ValueError as a bad number."""
    with pytest.raises(ValueError) as info:
        excitation_data(None, **{"n_samples": 20, "seed": 0, **kwargs})
    assert str(info.value) == message


def test_one_sample_per_trajectory_is_a_trajectory_per_sample():
    """samples_per_trajectory = 1 is allowed (the least): 12 trajectories of one random
    instant each, every sample within the velocity and acceleration bounds."""
    d = excitation_data(None, n_samples=12, seed=4, samples_per_trajectory=1, qd_max=1.5,
                        qdd_max=2.5)
    assert len(d) == 12
    assert np.abs(d.qd).max() <= 1.5 + 1e-12 and np.abs(d.qdd).max() <= 2.5 + 1e-12
    assert len(np.unique(d.q[:, 0])) == 12              # 12 offsets, one per trajectory


def test_predict_refuses_a_non_finite_state_in_full(small):
    _, model = small
    z = np.zeros(3)
    for bad in ((z, np.array([0.0, np.inf, 0.0]), z), (z, z, np.array([np.nan, 0.0, 0.0]))):
        with pytest.raises(ValueError) as info:
            model.predict(*bad)
        assert str(info.value) == "LSSVM.predict: q, qd, qdd must be finite"
