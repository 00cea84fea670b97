"""Tests written for the surviving mutants of identification/least_squares.py
(docs/mutation.md).

Eq. 2.5, ``a = Y^+ tau``: the estimate is checked against numpy.linalg.lstsq of the
regressor (eq. 2.3) on a run whose torques are ``Y(q, qd, qdd) a`` for known a1..a6 and an
analytic multisine motion; the sandwich covariance against the same formula written with
an explicit (3n x 3n) noise matrix and a direct sum of autocovariances; the refusal's
message against the directions it is given.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal

from scara_drake import ScaraParameters
from scara_drake.dynamics import regressor
from scara_drake.identification import estimate_base_parameters
from scara_drake.identification.least_squares import (
    _sandwich_covariance,
    _undetermined_message,
    filtered_derivatives,
)

T = 1e-3
#: the default trim, default_trim_s(20 Hz, order 4): ln(1e6) / (2 pi 20 sin(pi / 8)) [s]
TRIM = math.log(1e6) / (2 * math.pi * 20.0 * math.sin(math.pi / 8))
A_TRUE = ScaraParameters.nominal().bps()
NAMES = ("a1", "a2", "a3", "a4", "a5", "a6")


def _motion(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A multisine per joint (0.3 to 1.1 Hz) with its exact derivatives."""
    amp = np.array([[0.8, 0.3], [0.9, 0.4], [1.2, 0.5]])
    freq = np.array([[0.3, 0.7], [0.4, 0.9], [0.5, 1.1]])
    ph = np.array([[0.0, 1.0], [0.5, 2.0], [1.0, 0.3]])
    w = 2 * math.pi * freq
    arg = w[None] * t[:, None, None] + ph[None]
    q = np.sum(amp * np.sin(arg), axis=2)
    qd = np.sum(amp * w * np.cos(arg), axis=2)
    qdd = -np.sum(amp * w ** 2 * np.sin(arg), axis=2)
    return q, qd, qdd


@pytest.fixture(scope="module")
def run():
    t = np.arange(0.0, 6.0, T)
    q, qd, qdd = _motion(t)
    tau = regressor(q, qd, qdd) @ A_TRUE
    noise = 0.02 * np.random.default_rng(11).standard_normal(tau.shape) * [1.0, 0.5, 0.1]
    return t, q, tau + noise


def _by_hand(t, q, tau, fc=20.0, order=4, trim=None, shift=0.0):
    """The pipeline of eq. 2.5 written out: filter, differentiate, trim, stack, lstsq."""
    trim = (math.log(1e6) / (2 * math.pi * fc * math.sin(math.pi / (2 * order)))
            + abs(shift)) if trim is None else trim
    qf, qd, qdd = filtered_derivatives(q, T, fc, order)
    sos = scipy.signal.butter(order, fc / (0.5 / T), output="sos")
    tauf = scipy.signal.sosfiltfilt(sos, tau, axis=0)
    if shift:
        tauf = np.stack([np.interp(t, t + shift, tauf[:, j]) for j in range(3)], axis=1)
    keep = (t >= t[0] + trim - 1e-12) & (t <= t[-1] - trim + 1e-12)
    Y = regressor(qf[keep], qd[keep], qdd[keep])
    a = np.linalg.lstsq(Y.reshape(-1, 6), tauf[keep].reshape(-1), rcond=None)[0]
    return a, Y, tauf[keep], int(np.count_nonzero(keep))


def test_estimate_is_the_least_squares_solution(run):
    t, q, tau = run
    est = estimate_base_parameters(t, q, tau)
    a, Y, y, n = _by_hand(t, q, tau)
    np.testing.assert_allclose(est.bps, a, rtol=1e-9)
    np.testing.assert_allclose(est.bps, A_TRUE, rtol=2e-2)
    assert est.n_samples == n == t.size - 2 * 288          # 0.287 s trimmed at each end
    assert est.cutoff_hz == 20.0
    r = y - Y @ a
    np.testing.assert_allclose(est.residual_rms, np.sqrt(np.mean(r ** 2, axis=0)), rtol=1e-6)
    A = Y.reshape(-1, 6)
    s = np.linalg.svd(A / np.linalg.norm(A, axis=0), compute_uv=False)
    np.testing.assert_allclose(est.singular_values, s, rtol=1e-9)
    assert est.condition_number == pytest.approx(s[0] / s[-1], rel=1e-9)
    np.testing.assert_allclose(est.std, np.sqrt(np.diag(est.covariance)), rtol=1e-12)
    assert np.all(est.std > 0)


def test_options_reach_the_pipeline(run):
    t, q, tau = run
    for kw, hand in [({"cutoff_hz": 10.0, "filter_order": 2}, {"fc": 10.0, "order": 2}),
                     ({"trim_s": 0.5}, {"trim": 0.5}),
                     ({"tau_shift_s": 2e-3}, {"shift": 2e-3})]:
        est = estimate_base_parameters(t, q, tau, **kw)
        a, _, _, n = _by_hand(t, q, tau, **hand)
        np.testing.assert_allclose(est.bps, a, rtol=1e-9, err_msg=str(kw))
        assert est.n_samples == n, kw
    # the default trim adds |shift|: 0.287 s + 2 ms at each end
    assert estimate_base_parameters(t, q, tau, tau_shift_s=-2e-3).n_samples == t.size - 2 * 290


def test_joint_weighting_is_the_inverse_residual_rms(run):
    t, q, tau = run
    first = estimate_base_parameters(t, q, tau)
    est = estimate_base_parameters(t, q, tau, weighting="joint")
    _, Y, y, _ = _by_hand(t, q, tau)
    w = 1.0 / first.residual_rms
    w = w / w.max()
    Aw = (Y * w[None, :, None]).reshape(-1, 6)
    a = np.linalg.lstsq(Aw, (y * w).reshape(-1), rcond=None)[0]
    np.testing.assert_allclose(est.bps, a, rtol=1e-8)
    # weighting the noisy shoulder down helps the wrist's small a6 (noise 10x smaller)
    assert abs(est.bps[5] / A_TRUE[5] - 1) < abs(first.bps[5] / A_TRUE[5] - 1)


def _rho(r: np.ndarray, lags: int) -> float:
    """Variance inflation 1 + 2 sum w(k / L) rho_k by a direct sum (Parzen's w)."""
    r0 = r - r.mean()
    n = r0.size
    var = float(r0 @ r0) / n
    L = min(lags, n // 4)
    def w(x):
        return 1 - 6 * x**2 + 6 * x**3 if x <= 0.5 else 2 * (1 - x) ** 3
    s = sum(w(k / L) * float(r0[:-k] @ r0[k:]) / n / var for k in range(1, L + 1))
    return max(1.0 + 2.0 * s, 1.0)


def test_sandwich_covariance_against_the_explicit_formula():
    rng = np.random.default_rng(5)
    n = 800
    Y = rng.standard_normal((n, 3, 6))
    w = np.array([1.0, 0.4, 0.25])
    # correlated residuals (AR(1), coefficient 0.9 on the shoulder), as a low-pass leaves
    e = rng.standard_normal((n, 3)) * [1.0, 3.0, 0.5]
    r = e.copy()
    for k in range(1, n):
        r[k, 0] = 0.9 * r[k - 1, 0] + e[k, 0]
        r[k, 1] = 0.5 * r[k - 1, 1] + e[k, 1]
    Aw = (Y * w[None, :, None]).reshape(-1, 6)
    fcT = 0.02                                            # lags = ceil(2 / 0.02) = 100
    cov, std = _sandwich_covariance(Y, w, r, Aw, fcT)
    H = np.linalg.inv(Aw.T @ Aw)
    omega = np.tile([w[j] ** 2 * np.mean(r[:, j] ** 2) * _rho(r[:, j], 100)
                     for j in range(3)], n)               # row order: sample, then joint
    want = H @ (Aw.T * omega) @ Aw @ H * (3 * n / (3 * n - 6))
    np.testing.assert_allclose(cov, want, rtol=1e-9)
    np.testing.assert_allclose(std, np.sqrt(np.diag(want)), rtol=1e-9)
    assert _rho(r[:, 0], 100) > 5.0                        # the lags do matter here
    assert abs(_rho(r[:, 0], 150) / _rho(r[:, 0], 100) - 1) > 1e-3


def test_refusal_message_names_the_directions():
    v = np.zeros((6, 1))
    v[2, 0], v[3, 0] = 0.6, -0.8                          # a3 - a4 direction, unit norm
    msg = _undetermined_message(v, 12345.0, 1e3, [])
    assert msg == ("the data do not determine a3, a4 (scaled regressor condition number "
                   "1.23e+04 > 1000); undetermined direction(s) in scaled parameters: "
                   "-0.75 a3 +1 a4. Excite all three joints, e.g. with "
                   "identification.excitation_trajectory")
    # two directions, the largest entry of each scaled to 1 (entries below 0.05 dropped)
    u = np.zeros((6, 2))
    u[:, 0] = [0.0, 0.0, 0.0, 0.0, 0.5, -math.sqrt(0.75)]
    u[:, 1] = [0.99, 0.0, 0.0, 0.0, 0.0, -math.sqrt(1 - 0.99 ** 2)]
    msg = _undetermined_message(u, math.inf, 1e3, ["elbow", "wrist"])
    assert msg == ("the data do not determine a1, a5, a6 (scaled regressor condition number "
                   "inf > 1000; joints at rest: elbow, wrist); undetermined direction(s) in "
                   "scaled parameters: -0.58 a5 +1 a6; +1 a1 -0.14 a6. Excite all three "
                   "joints, e.g. with identification.excitation_trajectory")


def test_refusal_message_shows_three_directions_at_most():
    msg = _undetermined_message(np.eye(6)[:, :4], math.inf, 1e3, ["shoulder"])
    assert msg.split("scaled parameters: ")[1].startswith("+1 a1; +1 a2; +1 a3. Excite")


def test_relative_error_and_dict(run):
    t, q, tau = run
    est = estimate_base_parameters(t, q, tau)
    np.testing.assert_allclose(est.relative_error(A_TRUE), est.bps / A_TRUE - 1, rtol=1e-9)
    np.testing.assert_allclose(est.relative_error(ScaraParameters.nominal()),
                               est.bps / A_TRUE - 1, rtol=1e-9)
    with pytest.raises(ValueError, match=r"^truth must be 6 finite numbers"):
        est.relative_error([1.0, 2.0])
    with pytest.raises(ValueError, match=r"^truth must be 6 numbers"):
        est.relative_error("abc")
    d = est.as_dict()
    assert d == {"bps": dict(zip(NAMES, est.bps.tolist(), strict=True)),
                 "std": dict(zip(NAMES, est.std.tolist(), strict=True)),
                 "condition_number": est.condition_number,
                 "residual_rms_Nm": {"shoulder": est.residual_rms[0],
                                     "elbow": est.residual_rms[1],
                                     "wrist": est.residual_rms[2]},
                 "n_samples": est.n_samples, "cutoff_hz": 20.0}
    assert all(type(x) is float for x in d["bps"].values())


# ------------------------------------------------------------------ refusals, named
def test_series_checks_name_the_column(run):
    t, q, tau = run
    with pytest.raises(ValueError, match=r"^q must be numeric, got str$"):
        estimate_base_parameters(t, "abc", tau)
    with pytest.raises(ValueError, match=r"^tau must have shape \[time, joint\] = \(N, 3\), "
                                         r"got \(6000, 2\)$"):
        estimate_base_parameters(t, q, tau[:, :2])
    with pytest.raises(ValueError, match=r"^q must have shape .* got \(6000,\)$"):
        estimate_base_parameters(t, q[:, 0], tau)
    with pytest.raises(ValueError, match=r"^tau must have one row per sample time \(6000\), "
                                         r"got 5999$"):
        estimate_base_parameters(t, q, tau[:-1])
    bad = tau.copy()
    bad[7, 2] = np.inf
    with pytest.raises(ValueError, match=r"^tau has a non-finite value \(inf\) at sample 7, "
                                         r"joint wrist$"):
        estimate_base_parameters(t, q, bad)
    bad = tau.copy()
    bad[9, 2] = -1.5e5                                     # beyond 1e5 N m: wrong units
    with pytest.raises(ValueError, match=r"^tau column tau_wrist_Nm reaches -1\.5e\+05 at "
                                         r"sample 9, beyond the arm's scale \(\|tau\| <= "
                                         r"100000 Nm\): wrong units or a corrupt run\?$"):
        estimate_base_parameters(t, q, bad)
    bad = q.copy()
    bad[3, 1] = 2e3                                        # beyond 1e3 rad (degrees?)
    with pytest.raises(ValueError, match=r"^q column q_elbow_rad reaches 2000 at sample 3"):
        estimate_base_parameters(t, bad, tau)


def test_scale_limits_are_inclusive(run):
    # |tau| = 1e5 N m exactly is still the arm's scale (a constant offset: the same fit,
    # apart from the offset's share, on every joint)
    t, q, tau = run
    big = tau.copy()
    big[0, 0] = 1e5
    est = estimate_base_parameters(t, q, big, trim_s=1.0)
    assert np.all(np.isfinite(est.bps))


def test_time_checks(run):
    t, q, tau = run
    with pytest.raises(ValueError, match=r"^t must be numeric sample times \[s\], got str$"):
        estimate_base_parameters("t", q, tau)
    with pytest.raises(ValueError, match=r"^t must be 1-D sample times \[s\], got shape "
                                         r"\(6000, 1\)$"):
        estimate_base_parameters(t[:, None], q, tau)
    with pytest.raises(ValueError, match=r"^too few samples: 2 \(at least 50 after "
                                         r"trimming\)$"):
        estimate_base_parameters(t[:2], q[:2], tau[:2])
    bad = t.copy()
    bad[4] = np.nan
    with pytest.raises(ValueError, match=r"^t has a non-finite value \(nan\) at sample 4$"):
        estimate_base_parameters(bad, q, tau)
    bad = t.copy()
    bad[100:] += 2e-4
    with pytest.raises(ValueError, match=r"^t must be uniformly sampled and increasing; the "
                                         r"step at sample 99 is 0\.0012 s against 0\.001 s$"):
        estimate_base_parameters(bad, q, tau)
    with pytest.raises(ValueError, match=r"^t must be uniformly sampled and increasing"):
        estimate_base_parameters(t[::-1].copy(), q, tau)
    # float round-off in the steps (a logger's times in float32-ish decimals) is accepted
    jitter = t + 1e-10 * np.random.default_rng(2).standard_normal(t.size)
    np.testing.assert_allclose(estimate_base_parameters(jitter, q, tau).bps,
                               estimate_base_parameters(t, q, tau).bps, rtol=2e-4)


def test_time_checks_need_three_samples():
    # three samples pass the time checks and reach the count after trimming
    with pytest.raises(ValueError, match=r"^too few samples: 3 given, 0 left after trimming "
                                         r"0\.287 s at each end; at least 50 are needed"):
        estimate_base_parameters([0.0, 1e-3, 2e-3], np.zeros((3, 3)), np.zeros((3, 3)))


@pytest.mark.parametrize("kw, match", [
    ({"cutoff_hz": 0.0}, r"^cutoff_hz must be positive and finite \[Hz\], got 0\.0$"),
    ({"cutoff_hz": -5.0}, r"^cutoff_hz must be positive and finite"),
    ({"cutoff_hz": math.inf}, r"^cutoff_hz must be positive and finite"),
    ({"cutoff_hz": 500.0}, r"^cutoff_hz must lie in \(0, 500\) Hz"),
    ({"filter_order": True}, r"^filter_order must be an integer 1-8, got True$"),
    ({"filter_order": 2.5}, r"^filter_order must be an integer 1-8, got 2\.5$"),
    ({"filter_order": 0}, r"^filter_order must be an integer 1-8, got 0$"),
    ({"filter_order": 9}, r"^filter_order must be an integer 1-8, got 9$"),
    ({"tau_shift_s": math.nan}, r"^tau_shift_s must be finite, got nan$"),
    ({"trim_s": -1e-3}, r"^trim_s must be finite and >= 0, got -0\.001$"),
    ({"trim_s": math.inf}, r"^trim_s must be finite and >= 0"),
    ({"weighting": "Joint"}, r"^weighting must be 'none' or 'joint', got 'Joint'$"),
    ({"min_motion_rad": -1e-3}, r"^min_motion_rad must be finite and >= 0, got -0\.001$"),
    ({"min_motion_rad": math.nan}, r"^min_motion_rad must be finite and >= 0"),
    ({"max_condition": 1.0}, r"^max_condition must be finite and > 1, got 1\.0$"),
    ({"max_condition": math.inf}, r"^max_condition must be finite and > 1"),
])
def test_bad_options_are_named(run, kw, match):
    t, q, tau = run
    with pytest.raises(ValueError, match=match):
        estimate_base_parameters(t, q, tau, **kw)


def test_option_limits_accepted(run):
    t, q, tau = run
    for kw in ({"filter_order": 1}, {"filter_order": 8}, {"min_motion_rad": 0.0},
               {"cutoff_hz": 499.0, "trim_s": 0.1}):
        est = estimate_base_parameters(t, q, tau, **kw)
        np.testing.assert_allclose(est.bps, A_TRUE, rtol=0.2, err_msg=str(kw))
    # no trimming at all: every sample is used (the filter's start-up included)
    assert estimate_base_parameters(t, q, tau, trim_s=0.0).n_samples == t.size


def test_an_arm_estimate_is_unweighted():
    with pytest.raises(ValueError, match=r"^weighting='joint': an Arm's estimate is "
                                         r"unweighted$"):
        estimate_base_parameters([0.0], [[0.0]], [[0.0]], arm=object(), weighting="joint")


def test_no_torque_logged_is_refused(run):
    t, q, _ = run
    with pytest.raises(ValueError, match=r"^tau is zero throughout while the shoulder and "
                                         r"elbow and wrist move: no torque was logged"):
        estimate_base_parameters(t, q, np.zeros_like(q))


def test_a_joint_at_rest_contributes_no_jitter(run):
    # the wrist held at 0.3 rad, its encoder wobbling by +-0.4 mrad at 5 Hz (a range below
    # the 1 mrad default): its velocity and acceleration are set to exactly zero, as the
    # torques saw
    t = run[0]
    q, qd, qdd = _motion(t)
    q[:, 2], qd[:, 2], qdd[:, 2] = 0.3, 0.0, 0.0
    tau = regressor(q, qd, qdd) @ A_TRUE
    q2 = q.copy()
    q2[:, 2] += 4e-4 * np.sin(2 * math.pi * 5.0 * t)
    held = estimate_base_parameters(t, q2, tau)
    np.testing.assert_allclose(held.bps, A_TRUE, rtol=1e-3)
    # below the wobble, the wobble poses as excitation (0.4 rad/s^2) and biases the fit
    fooled = estimate_base_parameters(t, q2, tau, min_motion_rad=1e-4)
    assert np.max(np.abs(fooled.bps / A_TRUE - 1)) > 10 * np.max(np.abs(held.bps / A_TRUE - 1))


def test_an_arm_run_is_handed_on_whole(monkeypatch):
    # with arm=..., the run goes to identification.arm_fit with every option; the SCARA's
    # max_condition default (1e3) becomes the arm's (1e4), any other value passes as is
    from scara_drake.identification import least_squares
    seen = []

    def fake(*args, **kw):
        seen.append((args, kw))
        return "estimate"

    monkeypatch.setattr(least_squares, "estimate_arm_base_parameters", fake)
    arm, t, q, tau = object(), [0.0, 1.0], [[1.0]], [[2.0]]
    assert estimate_base_parameters(t, q, tau, arm=arm) == "estimate"
    assert seen[-1] == ((t, q, tau), {"arm": arm, "cutoff_hz": 20.0, "filter_order": 4,
                                      "trim_s": None, "tau_shift_s": 0.0,
                                      "max_condition": 1e4, "max_samples": 2000})
    estimate_base_parameters(t, q, tau, arm=arm, cutoff_hz=5.0, filter_order=2, trim_s=0.3,
                             tau_shift_s=1e-3, max_condition=50.0, max_samples=7)
    assert seen[-1] == ((t, q, tau), {"arm": arm, "cutoff_hz": 5.0, "filter_order": 2,
                                      "trim_s": 0.3, "tau_shift_s": 1e-3,
                                      "max_condition": 50.0, "max_samples": 7})


def test_repeated_times_are_not_a_sampling():
    z = np.zeros((100, 3))
    with pytest.raises(ValueError, match=r"^t must be uniformly sampled and increasing; the "
                                         r"step at sample 0 is 0 s against 0 s$"):
        estimate_base_parameters(np.zeros(100), z, z)


def test_a_short_step_is_the_one_named(run):
    t, q, tau = run
    bad = t.copy()
    bad[100:] -= 2e-4                                      # one step of 0.8 ms
    with pytest.raises(ValueError, match=r"step at sample 99 is 0\.0008 s against 0\.001 s$"):
        estimate_base_parameters(bad, q, tau)


def test_low_cutoff_and_tight_condition_limits(run):
    t, q, tau = run
    est = estimate_base_parameters(t, q, tau, cutoff_hz=0.5, trim_s=0.5)
    assert est.cutoff_hz == 0.5 and np.all(np.isfinite(est.bps))
    # a limit of 1.5 is a valid limit (> 1) which these data (about 3.1) exceed
    with pytest.raises(ValueError, match=r"^the data do not determine .*condition number "
                                         r"3\.13 > 1\.5\)"):
        estimate_base_parameters(t, q, tau, max_condition=1.5)


def test_a_small_motion_is_still_excitation(run):
    # 0.1 rad of wrist motion is far above the 1 mrad rest threshold: its torques are
    # explained by its accelerations, which must not be zeroed
    t = run[0]
    q, qd, qdd = _motion(t)
    q[:, 2], qd[:, 2], qdd[:, 2] = 0.3 + 0.05 * q[:, 2], 0.05 * qd[:, 2], 0.05 * qdd[:, 2]
    assert 1e-3 < np.ptp(q[:, 2]) < 0.5
    tau = regressor(q, qd, qdd) @ A_TRUE
    np.testing.assert_allclose(estimate_base_parameters(t, q, tau).bps, A_TRUE, rtol=2e-3)


def test_q_rows_are_checked_too(run):
    t, q, tau = run
    with pytest.raises(ValueError, match=r"^q must have one row per sample time \(6000\), "
                                         r"got 5999$"):
        estimate_base_parameters(t, q[:-1], tau)


def test_fifty_samples_are_enough():
    # MIN_SAMPLES = 50 kept samples: 6 s sampled every 0.12 s, a 2 Hz filter, no trim
    t = np.arange(50) * 0.12
    q, qd, qdd = _motion(t)
    tau = regressor(q, qd, qdd) @ A_TRUE
    est = estimate_base_parameters(t, q, tau, cutoff_hz=2.0, trim_s=0.0)
    assert est.n_samples == 50
    with pytest.raises(ValueError, match=r"^too few samples: 49 given, 49 left"):
        estimate_base_parameters(t[:49], q[:49], tau[:49], cutoff_hz=2.0, trim_s=0.0)


def test_a_one_second_torque_shift(run):
    t, q, tau = run
    est = estimate_base_parameters(t, q, tau, tau_shift_s=1.0)
    a, _, _, n = _by_hand(t, q, tau, shift=1.0)
    np.testing.assert_allclose(est.bps, a, rtol=1e-9)
    assert est.n_samples == n == t.size - 2 * 1288


def test_columns_are_scaled_by_their_norm_even_when_small(run):
    # a motion 1e4 times smaller: the regressor's columns have norms below 1; the
    # condition number is still that of the column-normalised regressor
    t = run[0]
    q, qd, qdd = _motion(t)
    q, qd, qdd = 1e-4 * q, 1e-4 * qd, 1e-4 * qdd
    tau = regressor(q, qd, qdd) @ A_TRUE
    est = estimate_base_parameters(t, q, tau, min_motion_rad=0.0)
    _, Y, _, _ = _by_hand(t, q, tau)
    A = Y.reshape(-1, 6)
    norms = np.linalg.norm(A, axis=0)
    assert np.all(norms < 1.0)
    s = np.linalg.svd(A / norms, compute_uv=False)
    np.testing.assert_allclose(est.singular_values, s, rtol=1e-6)
    assert est.condition_number == pytest.approx(s[0] / s[-1], rel=1e-6)


def test_weighted_residuals_are_per_joint(run):
    t, q, tau = run
    est = estimate_base_parameters(t, q, tau, weighting="joint")
    _, Y, y, _ = _by_hand(t, q, tau)
    r = y - Y @ est.bps
    np.testing.assert_allclose(est.residual_rms, np.sqrt(np.mean(r ** 2, axis=0)), rtol=1e-9)
    # the shoulder's noise is 10 times the wrist's (the fixture): so are the residuals
    assert est.residual_rms[0] > 5 * est.residual_rms[2]


def test_singular_regressors_have_an_infinite_condition_number():
    # only the shoulder moves: an exactly singular regressor (no column is zero)
    t = np.arange(0.0, 6.0, T)
    q, qd, qdd = _motion(t)
    q[:, 1:], qd[:, 1:], qdd[:, 1:] = 0.4, 0.0, 0.0
    tau = regressor(q, qd, qdd) @ A_TRUE
    with pytest.raises(ValueError, match=r"do not determine a2, a3, a4, a5, a6 \(scaled "
                                         r"regressor condition number inf > 1000; joints at "
                                         r"rest: elbow, wrist\)"):
        estimate_base_parameters(t, q, tau)
    # nothing moves: every column is zero
    z = np.tile([0.3, 1.0, -0.5], (3000, 1))
    with pytest.raises(ValueError, match=r"condition number inf > 1000"):
        estimate_base_parameters(t[:3000], z, np.ones_like(z))
