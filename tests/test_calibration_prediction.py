"""The twin's posterior covariance and prediction intervals (scara_drake/calibration/
prediction.py; docs/calibration.md "How far to trust a prediction").

References: the closed-form linear least-squares (and ridge) covariance, the delta method
on a log-linear target model, the normal quantiles, and the shipped fit's own numbers in
twin.toml (its standard errors were computed by the fit from its Jacobian: the recomputed
posterior must give them back).
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from scara_drake import calibration
from scara_drake.calibration import prediction as pr
from scara_drake.calibration.effects import EFFECTS
from scara_drake.calibration.fit import fit
from scara_drake.calibration.targets import SETTLING_FLOOR_S, Target

EFF = ("mode_hz_shoulder", "mode_part_elbow", "plant_blend")
A = np.array([[1.0, 0.2, 0.5], [0.3, 1.0, -0.4], [0.5, -0.3, 1.0], [1.0, 1.0, 0.0],
              [0.2, 0.1, 0.8], [0.4, -0.6, 0.3]])
X_TRUE = np.array([0.3, -0.5, 0.7])
NOISE = np.array([0.01, -0.02, 0.015, 0.005, -0.01, 0.02])
TARGETS = tuple(Target(f"synthetic.{i}", 100.0 * (i + 1), "counts", "synthetic", f"k{i}")
                for i in range(len(A)))
# Held-out synthetic targets: a count, a settling time (floor 50 ms), a Hz.
B = np.array([[0.5, 0.5, 0.5], [1.0, -1.0, 0.0], [0.0, 0.0, 2.0]])
HELD = (Target("synthetic.held.0", 300.0, "counts", "synthetic_held", "h0"),
        Target("synthetic.held.1.settling", 0.2, "s", "synthetic_held", "h1"),
        Target("synthetic.held.2", 5.0, "Hz", "synthetic_held", "h2"))
# log(ours / report) = B x - offset = 0.01, 0.06, 0.5: inside 68 %, inside 95 % only, out
B_OFFSET = np.array([0.24, 0.74, 0.9])


def _coords(values) -> np.ndarray:
    return np.array([EFFECTS[n].to_coord(values[n]) for n in EFF])


def _values(x) -> dict[str, float]:
    return {n: EFFECTS[n].from_coord(xi) for n, xi in zip(EFF, x, strict=True)}


def evaluator(targets, values):
    """log(ours / report) linear in the coordinates: A x - y for the fitted targets, B x -
    offset for the held-out ones (a settling time's ratio on ours + 50 ms)."""
    x = _coords(values)
    out = {}
    y = A @ X_TRUE + NOISE
    for t in targets:
        if t.experiment == "synthetic":
            k = int(t.name.split(".")[1])
            out[t.name] = t.report * math.exp(A[k] @ x - y[k])
        else:
            k = int(t.key[1])
            r = math.exp(B[k] @ x - B_OFFSET[k])
            out[t.name] = ((t.report + SETTLING_FLOOR_S) * r - SETTLING_FLOOR_S
                           if t.is_settling else t.report * r)
    return out


def _posterior() -> pr.Posterior:
    """The synthetic fit's posterior at X_TRUE (no prior)."""
    return pr.posterior_covariance(_values(X_TRUE), targets=TARGETS, evaluator=evaluator,
                                   progress=False)


def _overriding(values: dict[int, float]):
    """The synthetic evaluator with held-out target HELD[k]'s value replaced by values[k]."""
    def ev(targets, vals):
        out = evaluator(targets, vals)
        out.update({HELD[k].name: v for k, v in values.items()})
        return out
    return ev


def test_the_posterior_at_the_fit_gives_the_fit_s_standard_errors_and_the_closed_form():
    """Without a prior: cov = s^2 (A^T A)^-1, s^2 = |r|^2 / (m - n), as fit() reports."""
    res = fit(TARGETS, effects=EFF, evaluator=evaluator, progress=False)
    post = pr.posterior_covariance(res.values, targets=TARGETS, evaluator=evaluator,
                                   progress=False)
    x = np.linalg.lstsq(A, A @ X_TRUE + NOISE, rcond=None)[0]
    r = A @ x - (A @ X_TRUE + NOISE)
    s2 = float(r @ r) / (6 - 3)
    np.testing.assert_allclose(post.covariance, s2 * np.linalg.inv(A.T @ A), rtol=1e-4,
                               atol=1e-12)
    assert post.residual_variance == pytest.approx(s2, rel=1e-4)
    assert post.effective_parameters == 3.0
    assert post.n_targets == 6 and post.effects == EFF
    assert post.standard_errors == pytest.approx(res.standard_errors, rel=1e-6)


def test_with_a_prior_the_posterior_is_the_ridge_covariance_and_the_fit_s():
    """Stacked J = [A; sqrt(w) I / range]: cov = s^2 (J^T J)^-1 with s^2 = 2 cost /
    (m - tr H), H = A (J^T J)^-1 A^T."""
    w = 3.0
    res = fit(TARGETS, effects=EFF, evaluator=evaluator, progress=False, prior_weight=w)
    post = pr.posterior_covariance(res.values, targets=TARGETS, evaluator=evaluator,
                                   progress=False, prior_weight=w)
    rng = np.array([EFFECTS[n].coord_bounds[1] - EFFECTS[n].coord_bounds[0] for n in EFF])
    Js = np.vstack([A, math.sqrt(w) * np.diag(1 / rng)])
    N = np.linalg.inv(Js.T @ Js)
    p = float(np.trace(A @ N @ A.T))
    r = A @ _coords(res.values) - (A @ X_TRUE + NOISE)
    s2 = float(r @ r) / (6 - p)
    assert post.effective_parameters == pytest.approx(p, rel=1e-6)
    assert p < 3.0
    np.testing.assert_allclose(post.covariance, s2 * N, rtol=1e-4, atol=1e-12)
    assert post.standard_errors == pytest.approx(res.standard_errors, rel=1e-6)
    assert post.prior_weight == w


def test_a_prediction_is_the_delta_method_on_the_log_with_the_residual_scale():
    post = _posterior()
    pred, J = pr.predict(HELD, posterior=post, evaluator=evaluator, progress=False)
    np.testing.assert_allclose(J, B, rtol=1e-6, atol=1e-9)
    C = post.covariance
    s2 = post.residual_variance
    for k, t in enumerate(HELD):
        var_e = float(B[k] @ C @ B[k])
        assert pred.sigma_effects[t.name] == pytest.approx(math.sqrt(var_e), rel=1e-5)
        assert pred.sigma[t.name] == pytest.approx(math.sqrt(var_e + s2), rel=1e-5)
        assert pred.residual[t.name] == pytest.approx(B[k] @ X_TRUE - B_OFFSET[k], abs=1e-9)
    assert pred.residual_scale == pytest.approx(math.sqrt(s2))
    # the held-out count's interval: ours x/ exp(z sigma)
    t0 = HELD[0]
    ours0 = 300.0 * math.exp(B[0] @ X_TRUE - B_OFFSET[0])
    assert pred.ours[t0.name] == pytest.approx(ours0, rel=1e-12)
    lo, hi = pred.interval(t0.name, 0.95)
    k95 = math.exp(1.959963984540054 * pred.sigma[t0.name])
    assert lo == pytest.approx(ours0 / k95) and hi == pytest.approx(ours0 * k95)
    # the settling time's interval lives on ours + 50 ms
    t1 = HELD[1]
    o1 = pred.ours[t1.name]
    lo1, hi1 = pred.interval(t1.name, 0.68)
    k68 = math.exp(0.994457883209753 * pred.sigma[t1.name])
    assert hi1 == pytest.approx((o1 + 0.05) * k68 - 0.05)
    assert lo1 == pytest.approx(max((o1 + 0.05) / k68 - 0.05, 0.0))


def test_inside_is_the_report_within_z_sigma_and_the_counts_follow():
    post = _posterior()
    pred, _ = pr.predict(HELD, posterior=post, evaluator=evaluator, progress=False)
    for level, z in ((0.68, 0.994457883209753), (0.95, 1.959963984540054)):
        want = {t.name: abs(B[k] @ X_TRUE - B_OFFSET[k]) <= z * pred.sigma[t.name]
                for k, t in enumerate(HELD)}
        assert pred.inside(level) == want
        assert pred.count_inside(level) == sum(want.values())
        for t in HELD:      # inside <=> the report's number within the interval
            lo, hi = pred.interval(t.name, level)
            assert (lo <= t.report <= hi) == want[t.name]
    # sigma 0.02-0.05 here: the residuals 0.01, 0.06, 0.5 fall in, in at 95 % only, out
    assert [pred.inside(0.68)[t.name] for t in HELD] == [True, False, False]
    assert [pred.inside(0.95)[t.name] for t in HELD] == [True, True, False]
    assert (pred.count_inside(0.68), pred.count_inside(0.95)) == (1, 2)
    rows = pred.table()
    assert [r[0] for r in rows] == [t.name for t in HELD]
    assert rows[0][6] == pred.inside(0.68)[HELD[0].name]


def test_a_run_that_never_settled_has_no_interval_and_is_not_inside():
    post = _posterior()

    never = _overriding({1: math.inf})
    pred, _ = pr.predict(HELD, posterior=post, evaluator=never, progress=False)
    assert pred.interval(HELD[1].name) is None
    assert pred.inside(0.95)[HELD[1].name] is False
    assert pred.residual[HELD[1].name] == 3.0


def test_a_settling_time_of_0_has_an_interval_a_count_of_0_none():
    """Settled at the stop (0 s) is a value: its log lives on 0 + 50 ms; a count or a
    frequency of 0 (no crossover) is no value, as :func:`.targets.residual` treats them."""
    post = _posterior()

    zero = _overriding({0: 0.0, 1: 0.0})
    pred, _ = pr.predict(HELD, posterior=post, evaluator=zero, progress=False)
    assert pred.interval(HELD[0].name) is None
    assert pred.residual[HELD[0].name] == 3.0
    lo, hi = pred.interval(HELD[1].name, 0.95)
    k = math.exp(1.959963984540054 * pred.sigma[HELD[1].name])
    assert lo == 0.0 and hi == pytest.approx(0.05 * k - 0.05)
    assert pred.residual[HELD[1].name] == pytest.approx(math.log(0.05 / 0.25))
    assert pred.inside(0.95)[HELD[1].name] == (abs(math.log(0.05 / 0.25))
                                               <= 1.959963984540054 * pred.sigma[HELD[1].name])


def test_an_undetermined_effect_makes_a_prediction_that_depends_on_it_unbounded():
    """A fitted target model blind to the blend (A's last column 0), no prior: its
    variance is infinite, and so is any prediction whose j touches the blend."""
    A0 = A.copy()
    A0[:, 2] = 0.0

    def ev(targets, values):
        x = _coords(values)
        out = evaluator(targets, values)
        for t in targets:
            if t.experiment == "synthetic":
                k = int(t.name.split(".")[1])
                out[t.name] = t.report * math.exp(A0[k] @ x - (A0 @ X_TRUE + NOISE)[k])
        return out

    post = pr.posterior_covariance(_values(X_TRUE), targets=TARGETS, evaluator=ev,
                                   progress=False)
    assert math.isinf(post.standard_errors["plant_blend"])
    assert math.isfinite(post.standard_errors["mode_hz_shoulder"])
    # the open effect's whole row and column are infinite, the others' block finite
    assert np.all(np.isposinf(post.covariance[2, :]))
    assert np.all(np.isposinf(post.covariance[:, 2]))
    assert np.all(np.isfinite(post.covariance[:2, :2]))
    pred, _ = pr.predict(HELD, posterior=post, evaluator=ev, progress=False)
    assert math.isinf(pred.sigma[HELD[0].name])       # B[0] touches the blend
    assert math.isfinite(pred.sigma[HELD[1].name])    # B[1] does not
    assert pred.interval(HELD[0].name) is None
    # named as undetermined, not as a secant's jump (sigma_effects is infinite there)
    assert pred.undetermined() == tuple(t.name for t in HELD
                                        if math.isinf(pred.sigma_effects[t.name]))
    assert HELD[0].name in pred.undetermined() and HELD[1].name not in pred.undetermined()
    assert not set(pred.undetermined()) & set(pred.secant_dominated())
    assert pr.twin_prediction().undetermined() == ()      # the prior holds every effect


def test_refusals_name_what_is_wrong():
    good = _values(X_TRUE)
    with pytest.raises(ValueError, match="plant_blend.*outside its physical bounds"):
        pr.posterior_covariance({**good, "plant_blend": 1.5}, targets=TARGETS,
                                evaluator=evaluator)
    with pytest.raises(ValueError, match="mode_hz_shoulder.*nan"):
        pr.posterior_covariance({**good, "mode_hz_shoulder": math.nan}, targets=TARGETS,
                                evaluator=evaluator)
    with pytest.raises(ValueError, match="no value for \\['plant_blend'\\]"):
        pr.posterior_covariance({k: good[k] for k in EFF[:2]}, effects=EFF,
                                targets=TARGETS, evaluator=evaluator)
    with pytest.raises(ValueError, match="unknown effect"):
        pr.posterior_covariance({"no_such": 1.0}, targets=TARGETS, evaluator=evaluator)
    with pytest.raises(ValueError, match="diff_step.*0"):
        pr.posterior_covariance(good, targets=TARGETS, evaluator=evaluator, diff_step=0)
    with pytest.raises(ValueError, match="prior_weight"):
        pr.posterior_covariance(good, targets=TARGETS, evaluator=evaluator,
                                prior_weight=-1.0)
    with pytest.raises(ValueError, match="unknown target"):
        pr.posterior_covariance(good, targets=["table_9.nothing"], evaluator=evaluator)
    post = pr.posterior_covariance(good, targets=TARGETS, evaluator=evaluator,
                                   progress=False)
    pred, J = pr.predict(HELD, posterior=post, evaluator=evaluator, progress=False)
    with pytest.raises(ValueError, match="level must be one of \\[0.68, 0.95\\], got 0.9"):
        pred.interval(HELD[0].name, 0.9)
    with pytest.raises(ValueError, match="unknown target 'nope'"):
        pred.interval("nope")
    with pytest.raises(ValueError, match="jacobian must be 3 x 3"):
        pr.write_prediction("/dev/null", post, pred, J[:2], {})


def test_a_written_prediction_reads_back_the_same(tmp_path):
    post = _posterior()

    never = _overriding({1: math.inf})
    pred, J = pr.predict(HELD, posterior=post, evaluator=never, progress=False)
    path = tmp_path / "p.toml"
    pr.write_prediction(path, post, pred, J, {"note": 'a "quoted" text'})
    back = pr.twin_prediction(path)
    assert back.ours == pred.ours and back.residual == pred.residual
    assert back.sigma == pred.sigma and back.sigma_effects == pred.sigma_effects
    assert back.inside(0.95) == pred.inside(0.95)
    p2 = pr.posterior_of(path)
    np.testing.assert_array_equal(p2.covariance, post.covariance)
    assert p2.values == post.values and p2.effects == post.effects
    assert tomllib.loads(path.read_text())["info"]["note"] == 'a "quoted" text'
    (tmp_path / "bad.toml").write_text("[posterior]\n")
    with pytest.raises(ValueError, match="missing table \\[targets\\]"):
        pr.twin_prediction(tmp_path / "bad.toml")


# ------------------------------------------------------------------ the shipped prediction
def test_the_shipped_posterior_is_the_shipped_fit_s_at_today_s_measurement():
    """twin_prediction.toml's posterior was recomputed at twin.toml's values and prior with
    today's Table 6.4 settling band (the report's 8e-5 rad, adopted after the fit: the
    fitted cost 10.18 is 10.24 with it, docs/calibration.md): s^2 = 2 cost / (m - p) of
    its own cost and p, the standard errors within 20 % of the fit's (a coordinate mapped
    without |value|, or the log steps taken for linear ones, is off by 10-100 times)."""
    twin = calibration.load_twin()
    post = pr.posterior_of()
    assert post.values == twin["values"]
    assert post.effects == calibration.DEFAULT_FIT_EFFECTS
    assert post.prior_weight == twin["info"]["prior_weight"] == 300.0
    assert post.n_targets == twin["info"]["n_targets"] == 27
    assert post.diff_step == 0.03
    assert post.cost == pytest.approx(twin["info"]["cost"], rel=0.02)
    assert post.residual_variance == pytest.approx(
        2 * post.cost / (27 - post.effective_parameters), rel=1e-12)
    assert post.effective_parameters == pytest.approx(
        twin["info"]["effective_parameters"], rel=0.1)
    assert post.standard_errors == pytest.approx(twin["standard_errors"], rel=0.2)
    C = post.covariance
    np.testing.assert_allclose(C, C.T, rtol=0, atol=1e-15)
    assert np.all(np.linalg.eigvalsh(C) > 0)          # the prior determines every effect


def test_the_shipped_prediction_holds_every_held_out_target_once():
    pred = pr.twin_prediction()
    assert [t.name for t in pred.targets] == [t.name for t in calibration.VALIDATION_TARGETS]
    for t in pred.targets:
        assert pred.sigma[t.name] >= pred.residual_scale
        o = pred.ours[t.name]
        rep = t.report + (SETTLING_FLOOR_S if t.is_settling else 0.0)
        if math.isfinite(o) and o > 0:
            base = o + (SETTLING_FLOOR_S if t.is_settling else 0.0)
            assert pred.residual[t.name] == pytest.approx(math.log(base / rep), abs=1e-12)


def test_the_study_and_the_report_table_state_the_shipped_counts():
    from scara_drake import studies

    s = studies.twin_prediction()
    p = s.extras["prediction"]
    assert len(s.rows) == 35 and s.header[0] == "target"
    i68, i95 = p.inside(0.68), p.inside(0.95)
    for row in s.rows:
        assert row[6] == ("yes" if i68[row[0]] else "no")
        assert row[7] == ("yes" if i95[row[0]] else "no")
        assert row[3] == p.sigma[row[0]]
    assert f"Inside 68 %: {p.count_inside(0.68)} of 35" in s.notes[1]
    assert f"inside 95 %: {p.count_inside(0.95)} of 35" in s.notes[1]
    assert f"s = {p.residual_scale:.3f}" in s.notes[0]
    # the shipped numbers, as docs/calibration.md states them
    assert (p.count_inside(0.68), p.count_inside(0.95)) == (21, 31)
    assert [n for n, v in i95.items() if not v] == [
        "table_6_4.m4.elbow.settling", "table_6_4.m6.shoulder.error",
        "table_6_4.m8.elbow.settling", "table_j2.three_link.elbow.error"]


# ------------------------------------------------------------------ edges (mutation work)
class Recording:
    """The synthetic evaluator, recording the values of every call."""

    def __init__(self):
        self.calls: list[dict[str, float]] = []

    def __call__(self, targets, values):
        self.calls.append(dict(values))
        return evaluator(targets, values)


def test_the_steps_are_the_fit_s_and_a_value_on_an_upper_bound_steps_back(capsys):
    """Forward 3 % of the value (log effects), 3 % of the range (linear): one run at the
    point, one per effect; at the blend's upper bound 1 the step goes backward."""
    ev = Recording()
    v = {**_values(X_TRUE), "plant_blend": 1.0}
    post = pr.posterior_covariance(v, targets=TARGETS, evaluator=ev, progress=True)
    err = capsys.readouterr().err.splitlines()
    assert err == [f"posterior: run {k} of 4" for k in range(1, 5)]
    assert len(ev.calls) == 4 and ev.calls[0] == v
    assert ev.calls[1]["mode_hz_shoulder"] == pytest.approx(v["mode_hz_shoulder"]
                                                            * math.exp(0.03), rel=1e-12)
    assert ev.calls[2]["mode_part_elbow"] == pytest.approx(v["mode_part_elbow"]
                                                           * math.exp(0.03), rel=1e-12)
    e = EFFECTS["plant_blend"]
    assert ev.calls[3]["plant_blend"] == pytest.approx(1.0 - 0.03 * (e.high - e.low))
    np.testing.assert_allclose(np.linalg.inv(post.covariance) * post.residual_variance,
                               A.T @ A, rtol=1e-6)
    ev2 = Recording()
    pred, J = pr.predict(HELD, posterior=post, evaluator=ev2, progress=True)
    assert capsys.readouterr().err.splitlines() == [f"predict: run {k} of 4"
                                                     for k in range(1, 5)]
    assert ev2.calls[3]["plant_blend"] == pytest.approx(1.0 - 0.03 * (e.high - e.low))
    np.testing.assert_allclose(J, B, rtol=1e-6, atol=1e-9)
    assert pr.posterior_covariance(v, targets=TARGETS, evaluator=ev,
                                   progress=False).diff_step == 0.03


def test_values_on_the_bounds_are_taken_bools_and_text_are_not():
    lo = {**_values(X_TRUE), "plant_blend": EFFECTS["plant_blend"].low}
    hi = {**_values(X_TRUE), "plant_blend": EFFECTS["plant_blend"].high}
    for v in (lo, hi):
        post = pr.posterior_covariance(v, targets=TARGETS, evaluator=evaluator,
                                       progress=False)
        assert post.values["plant_blend"] == v["plant_blend"]
    for bad in (True, "0.5", None):
        with pytest.raises(ValueError, match=f"plant_blend.*{bad!r}"):
            pr.posterior_covariance({**_values(X_TRUE), "plant_blend": bad},
                                    targets=TARGETS, evaluator=evaluator)


def test_an_effect_not_fitted_is_held_at_its_value_for_every_run():
    ev = Recording()
    v = {**_values(X_TRUE), "coulomb_wrist": 0.05}
    post = pr.posterior_covariance(v, effects=EFF, targets=TARGETS, evaluator=ev,
                                   progress=False)
    assert post.effects == EFF and "coulomb_wrist" not in post.values
    assert [c["coulomb_wrist"] for c in ev.calls] == [0.05] * 4
    assert post.covariance.shape == (3, 3)


def test_fewer_targets_than_effects_without_a_prior_take_s2_as_1():
    """m = 2 <= n = 3: no residual degrees of freedom, s^2 = 1 (as fit), and the effect
    direction the two targets leave open is infinite."""
    post = pr.posterior_covariance(_values(X_TRUE), targets=TARGETS[:2], evaluator=evaluator,
                                   progress=False)
    assert post.residual_variance == 1.0
    assert post.effective_parameters == 3.0
    assert np.all(np.isinf(np.diagonal(post.covariance)))   # every effect touches it


def test_empty_effects_or_targets_and_a_bad_prior_centre_are_named():
    with pytest.raises(ValueError, match="^posterior_covariance needs at least one effect$"):
        pr.posterior_covariance({}, targets=TARGETS, evaluator=evaluator)
    with pytest.raises(ValueError, match="^posterior_covariance needs at least one target$"):
        pr.posterior_covariance(_values(X_TRUE), targets=[], evaluator=evaluator)
    with pytest.raises(ValueError, match="prior centre of 'plant_blend' = 7"):
        pr.posterior_covariance(_values(X_TRUE), targets=TARGETS, evaluator=evaluator,
                                prior_weight=1.0, prior={"plant_blend": 7.0})
    post = _posterior()
    with pytest.raises(ValueError, match="^predict needs at least one target$"):
        pr.predict([], posterior=post, evaluator=evaluator)


def test_the_real_evaluator_on_table_6_2_gives_the_identity_jacobian():
    """Table 6.2's measured Ktau2dac is the amplifier's ratio times the final Ktau2dac: its
    log ratio is the ktau effect's log coordinate plus a constant, so J = I on them (the
    library's own evaluate, no evaluator given)."""
    names = [f"table_6_2.{j}.ktau2dac" for j in ("shoulder", "elbow", "wrist")]
    eff = ("ktau_shoulder", "ktau_elbow", "ktau_wrist")
    v = {e: EFFECTS[e].start for e in eff}
    post = pr.posterior_covariance(v, targets=names, progress=False)
    assert post.residual_variance == 1.0                 # 3 targets, 3 effects
    np.testing.assert_allclose(post.covariance, np.eye(3), rtol=1e-9, atol=1e-12)
    pred, J = pr.predict(names, posterior=post, progress=False)
    np.testing.assert_allclose(J, np.eye(3), rtol=1e-9, atol=1e-12)
    assert pred.ours == pytest.approx({n: t.report for n, t in zip(
        names, calibration.targets_named(names), strict=True)}, rel=1e-12)


def test_the_table_s_interval_columns_and_a_small_positive_count():
    """A count of 0.5 is a value (its interval exists); the table's 95 % columns are the
    interval's ends, None where there is none."""
    post = _posterior()

    small = _overriding({0: 0.5, 2: math.nan})
    pred, _ = pr.predict(HELD, posterior=post, evaluator=small, progress=False)
    lo, hi = pred.interval(HELD[0].name, 0.95)
    assert 0 < lo < 0.5 < hi
    rows = pred.table()
    assert rows[0][4:6] == [lo, hi]
    assert rows[1][4:6] == list(pred.interval(HELD[1].name, 0.95))
    assert rows[1][4] != rows[1][5]
    assert rows[2][4:6] == [None, None]


def test_a_file_whose_target_differs_from_the_library_s_is_refused(tmp_path):
    post = _posterior()
    real = calibration.VALIDATION_TARGETS[0]
    moved = Target(real.name, real.report * 2, real.unit, real.experiment, real.key)

    def ev(targets, values):
        return {t.name: t.report for t in targets}

    pred, J = pr.predict([moved], posterior=post, evaluator=ev, progress=False)
    pr.write_prediction(tmp_path / "p.toml", post, pred, J, {})
    with pytest.raises(ValueError, match=f"targets \\['{real.name}'\\] differ from"):
        pr.twin_prediction(tmp_path / "p.toml")
    same, J2 = pr.predict([real], posterior=post, evaluator=ev, progress=False)
    pr.write_prediction(tmp_path / "q.toml", post, same, J2, {})
    assert pr.twin_prediction(tmp_path / "q.toml").targets == (real,)


def test_non_finite_numbers_survive_the_file(tmp_path):
    post = _posterior()
    C = post.covariance.copy()
    C[0, 1] = -math.inf
    C[1, 0] = math.inf
    odd = pr.Posterior(post.effects, post.values, C, post.residual_variance,
                       post.effective_parameters, post.cost, post.n_targets,
                       post.prior_weight, post.diff_step)

    ev = _overriding({0: math.nan, 1: math.inf})
    pred, J = pr.predict(HELD, posterior=post, evaluator=ev, progress=False)
    pr.write_prediction(tmp_path / "p.toml", odd, pred, J, {"who": "Süß"})
    back = pr.posterior_of(tmp_path / "p.toml")
    assert back.covariance[0, 1] == -math.inf and back.covariance[1, 0] == math.inf
    assert back.covariance.dtype == float
    got = pr.twin_prediction(tmp_path / "p.toml")
    assert math.isnan(got.ours[HELD[0].name]) and got.ours[HELD[1].name] == math.inf
    text = (tmp_path / "p.toml").read_text(encoding="utf-8")
    assert 'who = "Süß"' in text


def test_the_default_level_is_95_percent():
    p = pr.twin_prediction()
    assert p.inside() == p.inside(0.95) != p.inside(0.68)
    assert p.count_inside() == p.count_inside(0.95) == 31
    name = p.targets[0].name
    assert p.interval(name) == p.interval(name, 0.95)


def test_secant_dominated_targets_are_those_whose_effects_part_exceeds_s():
    p = pr.twin_prediction()
    want = tuple(t.name for t in p.targets
                 if p.sigma[t.name] ** 2 - p.residual_scale ** 2 > p.residual_scale ** 2)
    assert p.secant_dominated() == want == ("table_6_4.m7.shoulder.settling",
                                            "table_6_4.m8.wrist.settling")
    # a synthetic held-out target with B's Jacobian row (sigma_effects 0.044 > s 0.020):
    # dominated; with a hundredth of it not
    post = _posterior()

    def scaled(k):
        def ev(targets, values):
            out = evaluator(targets, values)
            x = _coords(values)
            out[HELD[2].name] = HELD[2].report * math.exp(k * (B[2] @ x) - B_OFFSET[2])
            return out
        return ev

    flat = pr.predict(HELD, posterior=post, evaluator=scaled(0.01), progress=False)[0]
    got = pr.predict(HELD, posterior=post, evaluator=scaled(1.0), progress=False)[0]
    for q in (flat, got):
        assert q.secant_dominated() == tuple(
            t.name for t in HELD if q.sigma_effects[t.name] > q.residual_scale)
    assert HELD[2].name not in flat.secant_dominated()
    assert HELD[2].name in got.secant_dominated()
    assert got.sigma_effects[HELD[2].name] == pytest.approx(
        100 * flat.sigma_effects[HELD[2].name], rel=1e-3)
    from scara_drake import studies

    s = studies.twin_prediction()
    assert s.notes[-1].endswith("table_6_4.m7.shoulder.settling, "
                                "table_6_4.m8.wrist.settling.")
    assert "(prior weight 300)" in s.notes[0] and "3 % steps" in s.notes[0]



def test_held_effects_go_through_the_file_and_into_predict(tmp_path):
    """An effect held (not fitted) keeps its value in the posterior, in the file and in
    predict's runs (review 27's fix, here on prediction.py's mutation list)."""
    ev = Recording()
    v = {**_values(X_TRUE), "coulomb_wrist": 0.05, "viscous_elbow": 0.02}
    post = pr.posterior_covariance(v, effects=EFF, targets=TARGETS, evaluator=ev,
                                   progress=False)
    assert post.fixed == {"coulomb_wrist": 0.05, "viscous_elbow": 0.02}
    ev2 = Recording()
    pred, J = pr.predict(HELD, posterior=post, evaluator=ev2, progress=False)
    assert [(c["coulomb_wrist"], c["viscous_elbow"]) for c in ev2.calls] == [(0.05, 0.02)] * 4
    path = tmp_path / "p.toml"
    pr.write_prediction(path, post, pred, J, {})
    text = path.read_text(encoding="utf-8")
    assert 'fixed_effects = ["coulomb_wrist", "viscous_elbow"]' in text
    assert "fixed_values = [0.05, 0.02]" in text
    back = pr.posterior_of(path)
    assert back.fixed == post.fixed and all(type(x) is float for x in back.fixed.values())
    ev3 = Recording()
    pr.predict(HELD, posterior=back, evaluator=ev3, progress=False)
    assert ev3.calls == ev2.calls
    # without held effects the file has no such keys, and reads back as none
    bare = _posterior()
    assert bare.fixed == {}
    pr.write_prediction(tmp_path / "q.toml", bare, pred, J, {})
    assert "fixed_" not in (tmp_path / "q.toml").read_text(encoding="utf-8")
    assert pr.posterior_of(tmp_path / "q.toml").fixed == {}
