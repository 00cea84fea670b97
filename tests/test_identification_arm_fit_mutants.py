"""Survivor tests for scara_drake/identification/arm_fit.py's mutation score (issue 26,
docs/mutation.md).

The two-link arm's torques come from its closed form (Spong et al., tests/test_arm.py), never
from the code under test; the estimate's covariance is the sandwich form written out again
from the filtered rows; the excitation's condition number is recomputed from the arm's base
regressor, its scaling against the three limits, its rest and periodicity from the Fourier
series itself.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal
from test_arm import TWO_LINK, _two_link_closed_form

from scara_drake.arm import load_arm
from scara_drake.identification import _filters
from scara_drake.identification.arm_fit import (
    ArmExcitation,
    arm_excitation_trajectory,
    estimate_arm_base_parameters,
)

T = 1e-3
#: the default trim, default_trim_s(20 Hz, order): ln(1e6) / (2 pi 20 sin(pi / (2 order)))
TRIM = math.log(1e6) / (2 * math.pi * 20.0 * math.sin(math.pi / 8))      # 0.287 s
TRIM2 = math.log(1e6) / (2 * math.pi * 20.0 * math.sin(math.pi / 4))     # 0.155 s, order 2
ARM = load_arm(TWO_LINK)
BASE = ARM.base_parameters()


def _tau(q, v, a):
    return np.array([_two_link_closed_form(*s)[1] for s in zip(q, v, a, strict=True)])


@pytest.fixture(scope="module")
def run():
    ex = arm_excitation_trajectory(ARM, 10.0, seed=2, candidates=2)
    t = np.arange(0.0, ex.duration, T)
    q, qd, qdd = ex.evaluate(t)
    return ex, t, q, _tau(q, qd, qdd)


def test_noise_free_run_gives_the_closed_forms_parameters(run):
    ex, t, q, tau = run
    est = estimate_arm_base_parameters(t, q, tau, arm=ARM, max_samples=300)
    np.testing.assert_allclose(est.bps, BASE.values, rtol=1e-4, atol=1e-5)
    # by default the 9700 rows left after trimming are thinned to 2000
    assert estimate_arm_base_parameters(t, q, tau, arm=ARM).n_samples == 2000
    assert est.names == BASE.names and est.n_samples == 300 and est.cutoff_hz == 20.0
    assert np.all(est.residual_rms < 1e-3) and 1.0 < est.condition_number < 1e3
    # the estimate's own methods
    qq, vv, aa = ex.evaluate(np.linspace(0.0, 10.0, 7))
    np.testing.assert_allclose(est.predict(qq, vv, aa), _tau(qq, vv, aa), rtol=1e-3, atol=1e-4)
    nz = BASE.values != 0
    with np.errstate(divide="ignore", invalid="ignore"):            # two values are 0
        rel = est.relative_error()
    np.testing.assert_allclose(rel[nz], est.bps[nz] / BASE.values[nz] - 1)
    truth = BASE.values + 1.0
    np.testing.assert_allclose(est.relative_error(list(truth)), (est.bps - truth) / truth)
    d = est.as_dict()
    assert list(d["bps"]) == list(BASE.names) and d["bps"][BASE.names[0]] == est.bps[0]
    assert d["std"][BASE.names[1]] == est.std[1]
    assert d["residual_rms_Nm"] == {"shoulder": est.residual_rms[0],
                                    "elbow": est.residual_rms[1]}
    assert d["n_samples"] == 300 and d["cutoff_hz"] == 20.0
    assert d["condition_number"] == est.condition_number


def test_rows_kept_after_trimming_and_thinning(run):
    _, t, q, tau = run
    # default trim TRIM (+ |shift|) at each end, every row kept below max_samples (the
    # first 1.5 s, at most 1200 rows)
    ts, qs, taus = t[:1500], q[:1500], tau[:1500]
    for kw, trim in (({}, TRIM), ({"cutoff_hz": 10.0}, 2 * TRIM), ({"trim_s": 0.5}, 0.5),
                     ({"trim_s": 0.0}, 0.0), ({"tau_shift_s": -0.05}, TRIM + 0.05)):
        est = estimate_arm_base_parameters(ts, qs, taus, arm=ARM, max_samples=5000,
                                           max_condition=1e12, **kw)
        n = int(np.count_nonzero((ts >= trim - 1e-12) & (ts <= ts[-1] - trim + 1e-12)))
        assert est.n_samples == n
    # the torque logged 5 ms ahead of the angle: shifted back, the estimate is exact again
    ex = run[0]
    q5, v5, a5 = ex.evaluate(t + 0.005)
    lead = _tau(q5, v5, a5)
    good = estimate_arm_base_parameters(t, q, lead, arm=ARM, max_samples=300,
                                        tau_shift_s=0.005)
    bad = estimate_arm_base_parameters(t, q, lead, arm=ARM, max_samples=300)
    err = np.abs(good.bps - BASE.values).max()
    assert err < 1e-4 and np.abs(bad.bps - BASE.values).max() > 10 * err
    # a whole second ahead, and a 2nd-order filter
    q1, v1, a1 = ex.evaluate(t + 1.0)
    one = estimate_arm_base_parameters(t, q, _tau(q1, v1, a1), arm=ARM, max_samples=300,
                                       tau_shift_s=1.0)
    np.testing.assert_allclose(one.bps, BASE.values, rtol=1e-3, atol=1e-4)
    qf, qd, qdd = _filters.filtered_derivatives(q, T, 20.0, 2)
    sos = scipy.signal.butter(2, 20.0, fs=1 / T, output="sos")
    keep = np.flatnonzero((t >= TRIM2 - 1e-12) & (t <= t[-1] - TRIM2 + 1e-12))
    keep = keep[np.unique(np.linspace(0, keep.size - 1, 300).round().astype(int))]
    A = BASE.regressor(qf[keep], qd[keep], qdd[keep]).reshape(-1, BASE.count)
    y = scipy.signal.sosfiltfilt(sos, tau, axis=0)[keep].reshape(-1)
    np.testing.assert_allclose(estimate_arm_base_parameters(t, q, tau, arm=ARM, filter_order=2,
                                                            max_samples=300).bps,
                               np.linalg.lstsq(A, y, rcond=None)[0], rtol=1e-8, atol=1e-10)


def test_covariance_is_the_sandwich_of_the_filtered_rows(run):
    _, t, q, tau = run
    rng = np.random.default_rng(1)
    noisy = tau + np.array([0.05, 0.01]) * rng.standard_normal(tau.shape)
    est = estimate_arm_base_parameters(t, q, noisy, arm=ARM, max_samples=400)
    # the same rows by hand: zero-phase 4th-order Butterworth at 20 Hz, trimmed 0.287 s,
    # thinned evenly to 400
    keep = np.flatnonzero((t >= TRIM - 1e-12) & (t <= t[-1] - TRIM + 1e-12))
    keep = keep[np.unique(np.linspace(0, keep.size - 1, 400).round().astype(int))]
    qf, qd, qdd = _filters.filtered_derivatives(q, T, 20.0, 4)
    sos = scipy.signal.butter(4, 20.0, fs=1 / T, output="sos")
    y = scipy.signal.sosfiltfilt(sos, noisy, axis=0)[keep]
    Y = BASE.regressor(qf[keep], qd[keep], qdd[keep])
    A = Y.reshape(-1, BASE.count)
    bps = np.linalg.lstsq(A, y.reshape(-1), rcond=None)[0]
    np.testing.assert_allclose(est.bps, bps, rtol=1e-8, atol=1e-10)
    r = y - Y @ bps
    lags = math.ceil(2.0 / (20.0 * T * np.mean(np.diff(keep))))
    H = np.linalg.inv(A.T @ A)
    meat = sum(np.mean(r[:, j] ** 2) * _filters._correlation_factor(r[:, j], lags)
               * Y[:, j, :].T @ Y[:, j, :] for j in range(2))
    cov = H @ meat @ H * A.shape[0] / (A.shape[0] - BASE.count)
    np.testing.assert_allclose(est.covariance, cov, rtol=1e-6, atol=1e-14)
    np.testing.assert_allclose(est.std, np.sqrt(np.diag(cov)), rtol=1e-6)
    np.testing.assert_allclose(est.residual_rms, np.sqrt(np.mean(r ** 2, axis=0)), rtol=1e-8)
    s = np.linalg.svd(A / np.linalg.norm(A, axis=0), compute_uv=False)
    assert est.condition_number == pytest.approx(s[0] / s[-1], rel=1e-9)


def test_estimate_refusals_name_the_value(run):
    _, t, q, tau = run
    with pytest.raises(ValueError, match=r"^arm must be an Arm, got str$"):
        estimate_arm_base_parameters(t, q, tau, arm="two_link")
    with pytest.raises(ValueError, match=r"^t must be a 1-D array of finite sample times, got "
                                         r"shape \(1,\)$"):
        estimate_arm_base_parameters(t[:1], q[:1], tau[:1], arm=ARM)
    tn = t.copy()
    tn[3] = np.nan
    with pytest.raises(ValueError, match=r"got shape \(10000,\)$"):
        estimate_arm_base_parameters(tn, q, tau, arm=ARM)
    tj = t.copy()
    tj[5] += 2e-9                                   # 2e-6 of a step: not uniform
    with pytest.raises(ValueError, match=r"^t must be uniformly spaced and increasing$"):
        estimate_arm_base_parameters(tj, q, tau, arm=ARM)
    with pytest.raises(ValueError, match=r"^t must be uniformly spaced"):
        estimate_arm_base_parameters(t[::-1], q, tau, arm=ARM)
    with pytest.raises(ValueError, match=r"^t must be uniformly spaced"):
        estimate_arm_base_parameters(np.zeros(t.size), q, tau, arm=ARM)
    with pytest.raises(ValueError, match=r"^too few samples: 2 given"):
        estimate_arm_base_parameters(t[:2], q[:2], tau[:2], arm=ARM)
    # exactly uniform times (2^-10 s) are uniform
    tb = np.arange(1024) * 2.0 ** -10
    qb, vb, ab = run[0].evaluate(tb)
    assert estimate_arm_base_parameters(tb, qb, _tau(qb, vb, ab), arm=ARM, max_samples=100,
                                        max_condition=1e12).n_samples == 100
    with pytest.raises(ValueError, match=r"^tau must have shape \[time, joint\] = \(10000, 2\), "
                                         r"got \(10000, 3\)$"):
        estimate_arm_base_parameters(t, q, np.zeros((t.size, 3)), arm=ARM)
    with pytest.raises(ValueError, match=r"^q must be numeric, got str$"):
        estimate_arm_base_parameters(t, "q", tau, arm=ARM)
    bad = q.copy()
    bad[7, 1] = np.inf
    with pytest.raises(ValueError, match=r"^q has a non-finite value at sample 7, joint "
                                         r"elbow$"):
        estimate_arm_base_parameters(t, bad, tau, arm=ARM)
    with pytest.raises(ValueError, match=r"^tau has a non-finite value at sample 7, joint "
                                         r"elbow$"):
        estimate_arm_base_parameters(t, q, np.where(bad == np.inf, np.nan, tau), arm=ARM)
    for kw in ({"trim_s": -0.1}, {"trim_s": math.nan}, {"tau_shift_s": math.inf}):
        with pytest.raises(ValueError, match=r"^trim_s and tau_shift_s must be finite \(trim "
                                             r">= 0\), got"):
            estimate_arm_base_parameters(t, q, tau, arm=ARM, **kw)
    for m in (True, 49, 60.5):
        with pytest.raises(ValueError, match=rf"^max_samples must be an integer >= 50, got "
                                             rf"{m!r}$"):
            estimate_arm_base_parameters(t, q, tau, arm=ARM, max_samples=m)
    assert estimate_arm_base_parameters(t, q, tau, arm=ARM, max_samples=50).n_samples == 50
    with pytest.raises(ValueError, match=r"^too few samples: 300 given, 0 left after trimming "
                                         r"0\.287 s at each end; at least 50 are needed$"):
        estimate_arm_base_parameters(t[:300], q[:300], tau[:300], arm=ARM)
    # 49 rows left are too few, 50 enough
    with pytest.raises(ValueError, match=r"^too few samples: 625 given, 49 left"):
        estimate_arm_base_parameters(t[:625], q[:625], tau[:625], arm=ARM, max_condition=1e12)
    est = estimate_arm_base_parameters(t[:626], q[:626], tau[:626], arm=ARM, max_condition=1e12)
    assert est.n_samples == 50
    with pytest.raises(ValueError, match=r"^the data do not determine the 6 base parameters "
                                         r"\(scaled regressor condition number inf > 10000\)"):
        estimate_arm_base_parameters(t, np.zeros_like(q), tau, arm=ARM)
    good = estimate_arm_base_parameters(t, q, tau, arm=ARM, max_samples=100)
    with pytest.raises(ValueError, match=r"condition number [0-9.]+ > 1\.5\)"):
        estimate_arm_base_parameters(t, q, tau, arm=ARM, max_samples=100, max_condition=1.5)
    assert estimate_arm_base_parameters(t, q, tau, arm=ARM, max_samples=100,
                                        max_condition=good.condition_number).n_samples == 100


def _scaled_cond(ex, points):
    grid = np.linspace(0.0, 1.0 / ex.base_hz, points, endpoint=False)
    Y = BASE.regressor(*ex.evaluate(grid)).reshape(-1, BASE.count)
    s = np.linalg.svd(Y / np.linalg.norm(Y, axis=0), compute_uv=False)
    return s[0] / s[-1]


def test_excitation_design():
    ex = arm_excitation_trajectory(ARM, 20.0, harmonics=4, base_hz=0.1, seed=3, candidates=3,
                                   points=100, q_center=[0.3, -0.2], q_amplitude=0.5,
                                   qd_max=1.0, qdd_max=3.0)
    assert ex.a.shape == ex.b.shape == (2, 4) and ex.periods == 2 and ex.num_joints == 2
    assert ex.duration == pytest.approx(20.0) and ex.t_end == ex.duration
    # at rest at the centre at both ends and after the end, one period long
    q, qd, qdd = ex.evaluate(0.0)
    np.testing.assert_allclose(q, [0.3, -0.2], atol=1e-12)
    np.testing.assert_allclose(np.r_[qd, qdd], 0.0, atol=1e-12)
    for late in (20.0, 25.0):
        ql, qdl, qddl = ex.evaluate(late)
        np.testing.assert_allclose(ql, [0.3, -0.2], atol=1e-12)
        np.testing.assert_allclose(np.r_[qdl, qddl], 0.0, atol=1e-12)
    tt = np.linspace(0.0, 10.0, 41)
    np.testing.assert_allclose(ex.evaluate(tt)[0], ex.evaluate(tt + 10.0)[0], atol=1e-12)
    # the series by hand: q0 + a sin(k w t) + b (cos(k w t) - 1), w = 2 pi 0.1
    k = np.arange(1, 5)
    ph = 2 * np.pi * 0.1 * 3.7 * k
    np.testing.assert_allclose(ex.evaluate(3.7)[0],
                               [0.3, -0.2] + ex.a @ np.sin(ph) + ex.b @ (np.cos(ph) - 1))
    # scaled to 0.99 of the tightest limit on the 20 x points grid, within all three
    fine = np.linspace(0.0, 10.0, 2000, endpoint=False)
    qf, qdf, qddf = ex.evaluate(fine)
    ratios = np.array([np.abs(qf - [0.3, -0.2]).max() / 0.5, np.abs(qdf).max() / 1.0,
                       np.abs(qddf).max() / 3.0])
    assert ratios.max() == pytest.approx(0.99, rel=1e-9)
    # the condition number over one period's 100 points, the best of the 3 seeded designs
    assert ex.condition_number == pytest.approx(_scaled_cond(ex, 100), rel=1e-9)
    one = arm_excitation_trajectory(ARM, 20.0, harmonics=4, seed=3, candidates=1, points=100,
                                    q_center=[0.3, -0.2], q_amplitude=0.5, qd_max=1.0,
                                    qdd_max=3.0)
    assert ex.condition_number <= one.condition_number
    same = arm_excitation_trajectory(ARM, 20.0, harmonics=4, seed=3, candidates=3, points=100,
                                     q_center=[0.3, -0.2], q_amplitude=0.5, qd_max=1.0,
                                     qdd_max=3.0)
    np.testing.assert_array_equal(same.a, ex.a)


def test_excitation_defaults_and_refusals():
    ex = arm_excitation_trajectory(ARM, 10.0, candidates=1)
    assert ex.a.shape == (2, 5) and ex.base_hz == 0.1 and ex.periods == 1
    np.testing.assert_allclose(ex.q0, [0.0, 0.0])
    qf, qdf, qddf = ex.evaluate(np.linspace(0.0, 10.0, 4000, endpoint=False))
    ratios = [np.abs(qf).max() / 1.0, np.abs(qdf).max() / 2.0, np.abs(qddf).max() / 5.0]
    assert max(ratios) == pytest.approx(0.99, rel=1e-9)
    assert ex.condition_number == pytest.approx(_scaled_cond(ex, 200), rel=1e-9)
    with pytest.raises(ValueError, match=r"^duration_s must be a positive whole number of "
                                         r"periods 1/base_hz = 10 s, got 7\.0$"):
        arm_excitation_trajectory(ARM, 7.0)
    for d, f in ((0.0, 0.1), (-10.0, 0.1), (4.0, 0.1)):
        with pytest.raises(ValueError, match=r"whole number of periods"):
            arm_excitation_trajectory(ARM, d, base_hz=f)
    with pytest.raises(ValueError, match=r"periods 1/base_hz = inf s, got 10\.0$"):
        arm_excitation_trajectory(ARM, 10.0, base_hz=0.0)
    assert arm_excitation_trajectory(ARM, 2.0, base_hz=0.5, candidates=1).periods == 1
    assert arm_excitation_trajectory(ARM, 1.0, base_hz=1.0, candidates=1).periods == 1
    # the defaults: seed 0, 8 candidates
    default = arm_excitation_trajectory(ARM, 10.0)
    np.testing.assert_array_equal(default.a, arm_excitation_trajectory(ARM, 10.0, seed=0,
                                                                       candidates=8).a)
    assert not np.array_equal(default.a, arm_excitation_trajectory(ARM, 10.0, seed=1).a)
    # small limits: some regressor columns have norms below 1, still scaled to one
    small = arm_excitation_trajectory(ARM, 10.0, q_amplitude=0.01, qd_max=0.01,
                                      qdd_max=0.01, candidates=1)
    assert small.condition_number == pytest.approx(_scaled_cond(small, 200), rel=1e-9)
    for h in (2, True, 3.5):
        with pytest.raises(ValueError, match=rf"^harmonics must be an integer >= 3, got "
                                             rf"{h!r}$"):
            arm_excitation_trajectory(ARM, 10.0, harmonics=h)
    assert arm_excitation_trajectory(ARM, 10.0, harmonics=3, candidates=1).a.shape == (2, 3)
    with pytest.raises(ValueError, match=r"^q_center must have 2 entries, got \[0\.0\]$"):
        arm_excitation_trajectory(ARM, 10.0, q_center=[0.0])
    for kw, text in (({"q_amplitude": 0.0}, r"\[0\.0, 2\.0, 5\.0\]"),
                     ({"qd_max": -1.0}, r"\[1\.0, -1\.0, 5\.0\]"),
                     ({"qdd_max": math.nan}, r"\[1\.0, 2\.0, nan\]")):
        with pytest.raises(ValueError, match=r"^q_amplitude, qd_max, qdd_max must be positive, "
                                             r"got " + text + "$"):
            arm_excitation_trajectory(ARM, 10.0, **kw)


def test_an_excitation_built_by_hand():
    a = np.array([[0.2, -0.1, 0.0]])
    b = np.array([[0.1, 0.0, -1 / 90]])
    ex = ArmExcitation(a, b, np.array([0.5]), 0.5, 3)
    assert ex.duration == 6.0 and ex.num_joints == 1 and math.isnan(ex.condition_number)
    t = np.array([0.3, 1.1])
    w = np.pi * np.arange(1, 4)
    q, qd, qdd = ex.evaluate(t)
    ph = t[:, None] * w
    np.testing.assert_allclose(q[:, 0], 0.5 + np.sin(ph) @ a[0] + (np.cos(ph) - 1) @ b[0])
    np.testing.assert_allclose(qd[:, 0], (np.cos(ph) * w) @ a[0] - (np.sin(ph) * w) @ b[0])
    np.testing.assert_allclose(qdd[:, 0], -(np.sin(ph) * w * w) @ a[0]
                               - (np.cos(ph) * w * w) @ b[0])
    np.testing.assert_allclose(ex.evaluate(-1.0)[0], [0.5])           # before the start: q0
    # the arm loop's reference: [q; qd; qdd] held from each sample k T
    src = ex.reference_source(0.25)
    ctx = src.CreateDefaultContext()
    ctx.SetTime(1.3)
    np.testing.assert_allclose(src.get_output_port(0).Eval(ctx),
                               np.concatenate([x[0] for x in ex.evaluate(np.array([1.25]))]))


def test_small_motions_condition_number_is_of_the_column_scaled_regressor():
    # limits of 0.01: the inertia columns have norms 0.07-0.9 over the 300 rows; each column
    # is still scaled to one (10.24, against 50.6 with the columns below 1 left as they are)
    ex = arm_excitation_trajectory(ARM, 10.0, q_amplitude=0.01, qd_max=0.01, qdd_max=0.01,
                                   candidates=1)
    t = np.arange(0.0, ex.duration, T)
    q, qd, qdd = ex.evaluate(t)
    est = estimate_arm_base_parameters(t, q, _tau(q, qd, qdd), arm=ARM, max_samples=300)
    keep = np.flatnonzero((t >= TRIM - 1e-12) & (t <= t[-1] - TRIM + 1e-12))
    keep = keep[np.unique(np.linspace(0, keep.size - 1, 300).round().astype(int))]
    Y = BASE.regressor(q[keep], qd[keep], qdd[keep]).reshape(-1, BASE.count)
    norms = np.linalg.norm(Y, axis=0)
    assert norms.min() < 0.1 and np.count_nonzero(norms < 1.0) == 4
    s = np.linalg.svd(Y / norms, compute_uv=False)
    assert est.condition_number == pytest.approx(s[0] / s[-1], rel=1e-3)
    np.testing.assert_allclose(est.bps, BASE.values, rtol=1e-3, atol=1e-5)


def test_one_candidate_is_the_seeded_series_with_harmonics_falling_as_1_over_k():
    # Swevers et al.'s design: coefficients N(0, 1) / k, a and b drawn in that order, the
    # components along k (a) and k^2 (b) removed for rest at t = 0, one factor for the limits
    ex = arm_excitation_trajectory(ARM, 10.0, seed=5, candidates=1)
    rng = np.random.default_rng(5)
    k = np.arange(1.0, 6.0)
    a = rng.standard_normal((2, 5)) / k
    a -= np.outer(a @ k, k) / (k @ k)
    b = rng.standard_normal((2, 5)) / k
    b -= np.outer(b @ k ** 2, k ** 2) / (k ** 2 @ k ** 2)
    q, qd, qdd = ArmExcitation(a, b, np.zeros(2), 0.1, 1).evaluate(
        np.linspace(0.0, 10.0, 4000, endpoint=False))
    scale = 0.99 * min(1.0 / np.abs(q).max(), 2.0 / np.abs(qd).max(), 5.0 / np.abs(qdd).max())
    np.testing.assert_allclose(ex.a, scale * a, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(ex.b, scale * b, rtol=1e-12, atol=1e-15)


def test_the_default_is_eight_candidates_where_a_ninth_would_win():
    # seed 1: the 9th design (3.12) beats the best of the first 8 (3.34)
    default = arm_excitation_trajectory(ARM, 10.0, seed=1)
    eight = arm_excitation_trajectory(ARM, 10.0, seed=1, candidates=8)
    nine = arm_excitation_trajectory(ARM, 10.0, seed=1, candidates=9)
    assert nine.condition_number < eight.condition_number - 0.1
    assert default.condition_number == eight.condition_number
    np.testing.assert_array_equal(default.a, eight.a)


def test_rank_deficient_data_have_an_infinite_condition_number(tmp_path):
    # the two-link arm under gravity along its joint axes (no gravity torque), the elbow held
    # at 0 while the shoulder moves: the scaled regressor's smallest singular value is 2e-16
    # of the largest (rounding; 8e15 as a ratio), which is a dependency, reported as inf
    text = TWO_LINK.read_text().replace(
        '<sdf version="1.9">', '<sdf version="1.9"><world name="w"><gravity>0 -9.81 0'
        '</gravity>').replace("</sdf>", "</world></sdf>")
    path = tmp_path / "two_link_axial_gravity.sdf"
    path.write_text(text)
    arm = load_arm(path)
    base = arm.base_parameters()
    t = np.arange(0.0, 3.0, T)
    q, qd, qdd = arm_excitation_trajectory(arm, 10.0, seed=2, candidates=2).evaluate(t)
    q[:, 1], qd[:, 1], qdd[:, 1] = 0.0, 0.0, 0.0
    tau = np.array([arm.inverse_dynamics(*s) for s in zip(q, qd, qdd, strict=True)])
    qf, v, a = _filters.filtered_derivatives(q, T, 20.0, 4)
    A = base.regressor(qf[288:-288], v[288:-288], a[288:-288]).reshape(-1, base.count)
    s = np.linalg.svd(A / np.linalg.norm(A, axis=0), compute_uv=False)
    assert 0.0 < s[-1] < 1e-15 * s[0]
    est = estimate_arm_base_parameters(t, q, tau, arm=arm, max_samples=300,
                                       max_condition=math.inf)
    assert est.condition_number == math.inf and est.n_samples == 300
    with pytest.raises(ValueError, match=r"condition number inf > 10000\)"):
        estimate_arm_base_parameters(t, q, tau, arm=arm, max_samples=300)


def test_unthinned_rows_correlate_over_2_over_fc_t_lags(run):
    # 1500 rows, none thinned: the residuals' correlation is counted over ceil(2 / (fc T))
    # = 100 lags of one sample each
    _, t, q, tau = run
    ts, qs = t[:1500], q[:1500]
    noisy = tau[:1500] + np.array([0.05, 0.01]) * np.random.default_rng(4).standard_normal(
        (1500, 2))
    est = estimate_arm_base_parameters(ts, qs, noisy, arm=ARM, max_samples=5000)
    keep = np.arange(288, 1500 - 288)
    assert est.n_samples == keep.size
    qf, qd, qdd = _filters.filtered_derivatives(qs, T, 20.0, 4)
    sos = scipy.signal.butter(4, 20.0, fs=1 / T, output="sos")
    y = scipy.signal.sosfiltfilt(sos, noisy, axis=0)[keep]
    Y = BASE.regressor(qf[keep], qd[keep], qdd[keep])
    A = Y.reshape(-1, BASE.count)
    r = y - Y @ np.linalg.lstsq(A, y.reshape(-1), rcond=None)[0]
    H = np.linalg.inv(A.T @ A)
    meat = sum(np.mean(r[:, j] ** 2) * _filters._correlation_factor(r[:, j], 100)
               * Y[:, j, :].T @ Y[:, j, :] for j in range(2))
    cov = H @ meat @ H * A.shape[0] / (A.shape[0] - BASE.count)
    np.testing.assert_allclose(est.std, np.sqrt(np.diag(cov)), rtol=1e-6)
    half = sum(np.mean(r[:, j] ** 2) * _filters._correlation_factor(r[:, j], 50)
               * Y[:, j, :].T @ Y[:, j, :] for j in range(2))
    assert not np.allclose(np.diag(H @ half @ H), np.diag(H @ meat @ H), rtol=1e-3)
