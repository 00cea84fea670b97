"""calibration.fit's prior (a regularised fit) and calibration.cross_validate (leave one
experiment out over prior weights), checked against the closed-form ridge solution of a
model whose log residuals are linear in the fit coordinates (docs/calibration.md,
"Cross-validation")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake import calibration
from scara_drake.calibration import EFFECTS, Target

#: two linear effects (ranges 1 and the shoulder's Coulomb cap, 1.87 N m) and a log one
#: (range ln 6)
NAMES = ("plant_blend", "coulomb_shoulder", "mode_hz_elbow")
SCALE = np.array([EFFECTS[n].coord_bounds[1] - EFFECTS[n].coord_bounds[0] for n in NAMES])
X0 = np.array([EFFECTS[n].to_coord(EFFECTS[n].start) for n in NAMES])   # the prior centre
CAP = EFFECTS["coulomb_shoulder"].high


def _problem(m: int, folds: int, seed: int, x_true, noise: float):
    """``m`` targets in ``folds`` experiments whose log residual is a_i . x + c_i at the fit
    coordinates x; the report values make x_true exact up to ``noise`` (seeded)."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(m, len(NAMES)))
    c = -A @ np.asarray(x_true) + noise * rng.normal(size=m)
    targets = [Target(f"t{i}", 100.0 + i, "counts", f"exp{i % folds}", "k") for i in range(m)]
    return A, c, targets


def _evaluator(A, c, targets):
    row = {t.name: i for i, t in enumerate(targets)}

    def ev(tg, values):
        x = np.array([EFFECTS[n].to_coord(values[n]) for n in NAMES])
        return {t.name: t.report * math.exp(A[row[t.name]] @ x + c[row[t.name]]) for t in tg}
    return ev


def _ridge(A, c, w):
    """argmin |A x + c|^2 + w |(x - X0) / SCALE|^2, written out."""
    D = np.diag(1.0 / SCALE)
    return np.linalg.solve(A.T @ A + w * D @ D, -A.T @ c + w * D @ D @ X0)


def _coords(values):
    return np.array([EFFECTS[n].to_coord(values[n]) for n in NAMES])


X_TRUE = X0 + np.array([0.2, 0.3, 0.25])      # inside every bound


@pytest.mark.parametrize("w", [0.0, 0.5, 20.0])
def test_a_prior_gives_the_closed_form_ridge_solution_and_its_costs(w):
    A, c, tg = _problem(8, 4, seed=1, x_true=X_TRUE, noise=0.05)
    r = calibration.fit(tg, effects=NAMES, prior_weight=w, evaluator=_evaluator(A, c, tg))
    x = _ridge(A, c, w)
    np.testing.assert_allclose(_coords(r.values), x, atol=2e-6)
    # cost: the targets' alone; prior_cost: the prior's part, 0.5 w |(x - x0) / scale|^2
    assert r.cost == pytest.approx(0.5 * float(np.sum((A @ x + c) ** 2)), rel=1e-6, abs=1e-12)
    assert r.prior_cost == pytest.approx(0.5 * w * float(np.sum(((x - X0) / SCALE) ** 2)),
                                         rel=1e-5, abs=1e-12)
    assert r.prior_weight == w
    if w:   # the prior pulls toward x0: the data's cost rises, the distance falls
        x_free = _ridge(A, c, 0.0)
        assert np.linalg.norm((x - X0) / SCALE) < np.linalg.norm((x_free - X0) / SCALE)


def test_a_prior_centre_given_by_value_moves_the_solution_there():
    A, c, tg = _problem(3, 3, seed=2, x_true=X_TRUE, noise=0.3)
    centre = {"plant_blend": 0.9, "coulomb_shoulder": 1.5}
    r = calibration.fit(tg, effects=NAMES, prior_weight=1e6, prior=centre,
                        evaluator=_evaluator(A, c, tg))
    assert r.values["plant_blend"] == pytest.approx(0.9, abs=2e-3)
    assert r.values["coulomb_shoulder"] == pytest.approx(1.5, abs=5e-3)
    assert r.values["mode_hz_elbow"] == pytest.approx(EFFECTS["mode_hz_elbow"].start, rel=1e-2)


def _ridge_errors(A, c, w, values):
    """Closed form: cov = s^2 (A^T A + w D^2)^-1, s^2 = |A x + c|^2 / (m - tr H) with the hat
    matrix H = A (A^T A + w D^2)^-1 A^T (penalised least squares' residual degrees of
    freedom); the log effect's error by its value. Returns (errors, tr H)."""
    x = _ridge(A, c, w)
    inv = np.linalg.inv(A.T @ A + w * np.diag(SCALE ** -2.0))
    p = float(np.trace(A @ inv @ A.T))
    s2 = float(np.sum((A @ x + c) ** 2)) / (len(c) - p)
    se = np.sqrt(np.diag(s2 * inv))
    return [se[0], se[1], values["mode_hz_elbow"] * se[2]], p


@pytest.mark.parametrize("w", [2.0, 200.0])
def test_standard_errors_with_a_prior_are_the_stacked_jacobians(w):
    A, c, tg = _problem(8, 4, seed=3, x_true=X_TRUE, noise=0.05)
    r = calibration.fit(tg, effects=NAMES, prior_weight=w, evaluator=_evaluator(A, c, tg))
    expected, p = _ridge_errors(A, c, w, r.values)
    assert 0 < p < 3 and r.effective_parameters == pytest.approx(p, rel=1e-6)
    got = [r.standard_errors[n] for n in NAMES]
    np.testing.assert_allclose(got, expected, rtol=1e-4)


def test_a_prior_with_fewer_targets_than_effects_has_the_closed_form_errors():
    # m = 2 < n = 3: no m - n degrees of freedom, but m - tr H > 0 with the prior
    A, c, tg = _problem(2, 2, seed=12, x_true=X_TRUE, noise=0.2)
    r = calibration.fit(tg, effects=NAMES, prior_weight=3.0, evaluator=_evaluator(A, c, tg))
    expected, p = _ridge_errors(A, c, 3.0, r.values)
    assert 0 < p < 2 and r.effective_parameters == pytest.approx(p, rel=1e-6)
    np.testing.assert_allclose([r.standard_errors[n] for n in NAMES], expected, rtol=1e-4)


def test_without_a_prior_the_degrees_of_freedom_stay_m_minus_n():
    A, c, tg = _problem(8, 4, seed=3, x_true=X_TRUE, noise=0.05)
    r = calibration.fit(tg, effects=NAMES, evaluator=_evaluator(A, c, tg))
    x = _ridge(A, c, 0.0)
    s2 = float(np.sum((A @ x + c) ** 2)) / (8 - 3)
    se = np.sqrt(np.diag(s2 * np.linalg.inv(A.T @ A)))
    expected = [se[0], se[1], r.values["mode_hz_elbow"] * se[2]]
    np.testing.assert_allclose([r.standard_errors[n] for n in NAMES], expected, rtol=1e-4)
    assert r.effective_parameters == 3.0


def test_a_prior_determines_what_the_targets_do_not():
    # one target, three effects: without a prior two directions are in J's null space
    A, c, tg = _problem(1, 1, seed=4, x_true=X_TRUE, noise=0.0)
    free = calibration.fit(tg, effects=NAMES, evaluator=_evaluator(A, c, tg))
    assert all(math.isinf(v) for v in free.standard_errors.values())
    held = calibration.fit(tg, effects=NAMES, prior_weight=1.0, evaluator=_evaluator(A, c, tg))
    assert all(0 < v < math.inf for v in held.standard_errors.values())
    np.testing.assert_allclose(_coords(held.values), _ridge(A, c, 1.0), atol=2e-6)


def test_the_cross_validation_score_is_the_left_out_residuals_of_the_fold_fits():
    A, c, tg = _problem(12, 4, seed=5, x_true=X_TRUE, noise=0.2)
    weights = (0.0, 1.0, 30.0)
    cv = calibration.cross_validate(tg, prior_weights=weights, effects=NAMES,
                                    evaluator=_evaluator(A, c, tg))
    assert cv.folds == ("exp0", "exp1", "exp2", "exp3")
    fold = np.arange(12) % 4
    for w in weights:
        pred = np.empty(12)
        for k in range(4):
            x = _ridge(A[fold != k], c[fold != k], w)
            pred[fold == k] = A[fold == k] @ x + c[fold == k]
        assert cv.scores[w] == pytest.approx(float(np.mean(pred ** 2)), rel=1e-5)
        for i in range(12):
            assert cv.left_out_residuals[w][f"t{i}"] == pytest.approx(pred[i], abs=1e-5)
        # every fold fit saw the other folds' targets only
        for k in range(4):
            assert set(cv.fits[w, f"exp{k}"].residuals) == {
                f"t{i}" for i in range(12) if fold[i] != k}
        assert cv.fold_score(w, "exp1") == pytest.approx(
            float(np.mean(pred[fold == 1] ** 2)), rel=1e-5)
    assert cv.best_weight == min(weights, key=lambda w: cv.scores[w])
    rows = cv.table()
    assert [r[0] for r in rows] == list(weights)
    assert [r[1] for r in rows] == [cv.scores[w] for w in weights]


def test_cross_validation_chooses_no_prior_for_clean_data_far_from_it():
    # exact data, many targets per effect, the truth far from the prior: any prior biases
    A, c, tg = _problem(12, 3, seed=6, x_true=X_TRUE, noise=0.0)
    cv = calibration.cross_validate(tg, prior_weights=(0.0, 3.0, 100.0), effects=NAMES,
                                    evaluator=_evaluator(A, c, tg))
    assert cv.best_weight == 0.0
    assert cv.scores[0.0] < 1e-9 < cv.scores[3.0] < cv.scores[100.0]


def test_cross_validation_chooses_the_prior_for_noisy_data_at_the_prior():
    # the truth is the prior's centre, the data noisy and barely more than the effects:
    # a free fit follows the noise, the strong prior predicts better
    A, c, tg = _problem(6, 3, seed=7, x_true=X0, noise=0.5)
    cv = calibration.cross_validate(tg, prior_weights=(0.0, 1e4), effects=NAMES,
                                    evaluator=_evaluator(A, c, tg))
    assert cv.best_weight == 1e4
    assert cv.scores[1e4] < cv.scores[0.0]


def test_cross_validation_runs_the_same_on_a_thread_pool():
    A, c, tg = _problem(6, 3, seed=8, x_true=X_TRUE, noise=0.1)
    kw = dict(prior_weights=(0.0, 5.0), effects=NAMES, evaluator=_evaluator(A, c, tg))
    a = calibration.cross_validate(tg, **kw)
    b = calibration.cross_validate(tg, executor="threads", **kw)
    assert a.scores == b.scores


def test_the_fitted_targets_fold_by_experiment():
    folds = calibration.experiment_folds()
    assert list(folds) == ["table_i.pd", "table_6_4.m1", "table_6_4.m3", "table_6_4.m5",
                           "table_6_2"]
    assert [len(v) for v in folds.values()] == [6, 6, 6, 6, 3]
    assert sorted(t.name for v in folds.values() for t in v) == sorted(
        t.name for t in calibration.FIT_TARGETS)


@pytest.mark.parametrize("w", [-1.0, math.nan, math.inf, True, "1"])
def test_a_bad_prior_weight_is_named(w):
    A, c, tg = _problem(3, 3, seed=0, x_true=X_TRUE, noise=0.0)
    with pytest.raises(ValueError, match=r"prior_weight must be a finite number >= 0, got"):
        calibration.fit(tg, effects=NAMES, prior_weight=w, evaluator=_evaluator(A, c, tg))
    with pytest.raises(ValueError, match=r"prior_weight must be a finite number >= 0, got"):
        calibration.cross_validate(tg, prior_weights=(0.0, w), effects=NAMES,
                                   evaluator=_evaluator(A, c, tg))


@pytest.mark.parametrize("prior, match", [
    ({"viscous_wrist": 0.1}, r"prior given for \['viscous_wrist'\], which is not fitted"),
    ({"plant_blend": 1.5}, r"prior centre of 'plant_blend' = 1.5 outside its physical range"),
    ({"plant_blend": math.nan}, r"prior centre of 'plant_blend' = nan"),
])
def test_a_bad_prior_centre_is_named(prior, match):
    A, c, tg = _problem(3, 3, seed=0, x_true=X_TRUE, noise=0.0)
    with pytest.raises(ValueError, match=match):
        calibration.fit(tg, effects=NAMES, prior_weight=1.0, prior=prior,
                        evaluator=_evaluator(A, c, tg))


def test_bad_folds_are_named():
    A, c, tg = _problem(6, 3, seed=0, x_true=X_TRUE, noise=0.0)
    ev = _evaluator(A, c, tg)
    kw = dict(prior_weights=(0.0,), effects=NAMES, evaluator=ev)
    with pytest.raises(ValueError, match=r"at least two folds"):
        calibration.cross_validate(tg, folds={"all": tg}, **kw)
    with pytest.raises(ValueError, match=r"'t0' is in folds 'a' and 'b'"):
        calibration.cross_validate(tg, folds={"a": tg[:3], "b": tg[:1] + tg[3:]}, **kw)
    with pytest.raises(ValueError, match=r"target\(s\) \['t5'\] in no fold"):
        calibration.cross_validate(tg, folds={"a": tg[:3], "b": tg[3:5]}, **kw)
    with pytest.raises(ValueError, match=r"fold 'b' is empty"):
        calibration.cross_validate(tg, folds={"a": tg, "b": ()}, **kw)
    with pytest.raises(ValueError, match=r"fold 'b' holds 'table_6_2.wrist.ktau2dac', which "
                                         r"is not among the targets"):
        calibration.cross_validate(tg, folds={"a": tg, "b": ["table_6_2.wrist.ktau2dac"]},
                                   **kw)
    with pytest.raises(ValueError, match=r"distinct and at least one"):
        calibration.cross_validate(tg, effects=NAMES, evaluator=ev, prior_weights=())
    with pytest.raises(ValueError, match=r"distinct and at least one"):
        calibration.cross_validate(tg, effects=NAMES, evaluator=ev, prior_weights=(1, 1.0))
    with pytest.raises(ValueError, match=r"sets fit's 'prior_weight'"):
        calibration.cross_validate(tg, prior_weight=1.0, **kw)
    with pytest.raises(ValueError, match=r"unknown effect 'warp_drive'"):
        calibration.cross_validate(tg, prior_weights=(0.0,), effects=("warp_drive",),
                                   evaluator=ev)


def _two_minima(targets, values):
    """A log residual of the plant blend with two minima, 0.14 near 0.25 and 0.24 near 0.75
    (as tests/test_calibration_multistart.py's)."""
    x = values["plant_blend"]
    r = 1.2 + math.cos(4 * math.pi * x) + 0.2 * (x - 0.5)
    return {t.name: t.report * math.exp(r) for t in targets}


def test_multistart_with_a_prior_sorts_by_the_fits_objective():
    tg = calibration.targets_named(["table_6_2.shoulder.ktau2dac"])
    runs = calibration.fit_multistart(tg, n_starts=0, seed=0, effects=("plant_blend",),
                                      extra_starts=({"plant_blend": 0.2},
                                                    {"plant_blend": 0.8}),
                                      prior_weight=1.0, prior={"plant_blend": 1.0},
                                      evaluator=_two_minima)
    near = [r.values["plant_blend"] for r in runs]
    assert near[0] > 0.5 > near[1]      # the minimum near the prior's centre comes first
    # ... though the targets alone prefer the other one
    assert runs[0].cost > runs[1].cost
    assert runs[0].cost + runs[0].prior_cost < runs[1].cost + runs[1].prior_cost


def test_the_table_gives_each_weights_mean_fitted_cost_and_worst_fold():
    A, c, tg = _problem(9, 3, seed=9, x_true=X_TRUE, noise=0.3)
    cv = calibration.cross_validate(tg, prior_weights=(0.0, 50.0), effects=NAMES,
                                    evaluator=_evaluator(A, c, tg))
    for w, score, fitted, worst in cv.table():
        assert score == cv.scores[w]
        assert fitted == pytest.approx(np.mean([cv.fits[w, f].cost for f in cv.folds]),
                                       rel=1e-12)
        per_fold = {f: cv.fold_score(w, f) for f in cv.folds}
        assert worst == max(per_fold, key=per_fold.get)
        assert len(set(per_fold.values())) == 3      # the worst fold is a real choice


def test_a_non_finite_score_is_never_the_best_weight():
    from dataclasses import replace
    A, c, tg = _problem(6, 3, seed=0, x_true=X_TRUE, noise=0.1)
    cv = calibration.cross_validate(tg, prior_weights=(0.0, 1.0), effects=NAMES,
                                    evaluator=_evaluator(A, c, tg))
    assert replace(cv, scores={0.0: math.nan, 1.0: 2.0}).best_weight == 1.0
    assert replace(cv, scores={0.0: 2.0, 1.0: math.nan}).best_weight == 0.0
    assert replace(cv, scores={0.0: math.inf, 1.0: 2.0}).best_weight == 1.0
    assert replace(cv, scores={0.0: 2.0, 1.0: 2.0}).best_weight == 0.0     # a tie: the smaller


def test_the_fold_fits_are_silent_and_the_pool_gets_the_callers_choices(monkeypatch, capsys):
    from scara_drake.calibration import crossval as cvm
    A, c, tg = _problem(6, 3, seed=1, x_true=X_TRUE, noise=0.1)
    ev = _evaluator(A, c, tg)
    monkeypatch.setattr("sys.stderr.isatty", lambda: True, raising=False)
    calibration.cross_validate(tg, prior_weights=(0.0,), effects=NAMES, evaluator=ev,
                               progress=False)
    assert "fit: evaluation" not in capsys.readouterr().err
    seen = {}

    def fake_map(fn, tasks, **kw):
        tasks = list(tasks)
        seen.update(kw, fn=fn, n=len(tasks))
        return [fn(t) for t in tasks]

    monkeypatch.setattr(cvm, "map_tasks", fake_map)
    calibration.cross_validate(tg, prior_weights=(0.0, 2.0), effects=NAMES, evaluator=ev,
                               executor="threads", progress=True)
    assert seen["fn"] is cvm._cv_task and seen["n"] == 6          # 2 weights x 3 folds
    assert (seen["executor"], seen["progress"], seen["label"]) == (
        "threads", True, "cross-validation fit")
    assert seen["task_seconds"] >= 60.0


def test_a_prior_weight_keyword_is_refused_in_full():
    A, c, tg = _problem(6, 3, seed=0, x_true=X_TRUE, noise=0.0)
    with pytest.raises(ValueError, match=r"^cross_validate sets fit's 'prior_weight' from "
                                         r"prior_weights; got prior_weight=3\.0$"):
        calibration.cross_validate(tg, prior_weights=(0.0,), prior_weight=3.0,
                                   effects=NAMES, evaluator=_evaluator(A, c, tg))


def test_a_prior_centre_on_a_bound_is_accepted_and_a_non_number_named():
    A, c, tg = _problem(4, 2, seed=0, x_true=X_TRUE, noise=0.0)
    ev = _evaluator(A, c, tg)
    r = calibration.fit(tg, effects=NAMES, prior_weight=1e6, evaluator=ev,
                        prior={"plant_blend": 0.0, "coulomb_shoulder": CAP})
    assert r.values["plant_blend"] == pytest.approx(0.0, abs=2e-3)
    assert r.values["coulomb_shoulder"] == pytest.approx(CAP, abs=5e-3)
    for bad in ("0.5", None, True):
        with pytest.raises(ValueError, match=r"prior centre of 'plant_blend' = "):
            calibration.fit(tg, effects=NAMES, prior_weight=1.0, evaluator=ev,
                            prior={"plant_blend": bad})


def test_the_result_records_the_fits_start():
    A, c, tg = _problem(4, 2, seed=0, x_true=X_TRUE, noise=0.0)
    start = {"plant_blend": 0.3, "coulomb_shoulder": 0.7, "mode_hz_elbow": 60.0}
    r = calibration.fit(tg, effects=NAMES, start=start, prior_weight=1.0,
                        evaluator=_evaluator(A, c, tg))
    assert r.start == pytest.approx(start, rel=1e-12)


def test_folds_by_name_are_the_callers_targets():
    # the caller's own targets (names the registry does not hold) named in the folds
    A, c, tg = _problem(6, 3, seed=13, x_true=X_TRUE, noise=0.2)
    ev = _evaluator(A, c, tg)
    by_exp = calibration.cross_validate(tg, prior_weights=(0.0, 4.0), effects=NAMES,
                                        evaluator=ev)
    named = calibration.cross_validate(
        tg, prior_weights=(0.0, 4.0), effects=NAMES, evaluator=ev,
        folds={f"exp{k}": [t.name for t in tg if t.experiment == f"exp{k}"]
               for k in range(3)})
    assert named.scores == by_exp.scores
    assert named.left_out_residuals == by_exp.left_out_residuals


def test_a_fold_named_target_is_scored_against_the_callers_report():
    # a caller's Table 6.2 target with its own report value, its fold given by name: the
    # left-out residual is log(ours / the caller's report), not the registry's 131
    reg = calibration.targets_named([t.name for t in calibration.FIT_TARGETS[-3:]])
    mine = tuple(Target(t.name, 2.0 * t.report, t.unit, t.experiment, t.key) for t in reg)

    def ev(targets, values):
        return {t.name: 100.0 * math.exp(values["plant_blend"]) for t in targets}

    cv = calibration.cross_validate(mine, prior_weights=(0.0,), effects=("plant_blend",),
                                    evaluator=ev, folds={"a": [mine[0].name],
                                                         "b": [t.name for t in mine[1:]]})
    ours = 100.0 * math.exp(cv.fits[0.0, "a"].values["plant_blend"])
    assert cv.left_out_residuals[0.0][mine[0].name] == pytest.approx(
        math.log(ours / mine[0].report), rel=1e-12)
    # a registry Target where the caller's of that name differs is refused, not mixed in
    with pytest.raises(ValueError, match=r"fold 'a' holds a target "
                                         r"'table_6_2.shoulder.ktau2dac' other than the "
                                         r"targets' one"):
        calibration.cross_validate(mine, prior_weights=(0.0,), effects=("plant_blend",),
                                   evaluator=ev, folds={"a": [reg[0]], "b": mine[1:]})


def test_fold_names_that_repeat_as_text_are_refused():
    A, c, tg = _problem(6, 3, seed=0, x_true=X_TRUE, noise=0.0)
    with pytest.raises(ValueError, match=r"fold names \[1, '1'\] repeat '1' as text"):
        calibration.cross_validate(tg, prior_weights=(0.0,), effects=NAMES,
                                   evaluator=_evaluator(A, c, tg),
                                   folds={1: tg[:3], "1": tg[3:]})


def test_a_fold_leaving_an_effect_without_targets_keeps_it_at_the_start_or_the_prior():
    # the elbow mode acts on exp0's targets only: leaving exp0 out, no target sees it
    A, c, tg = _problem(9, 3, seed=11, x_true=X_TRUE, noise=0.0)
    fold = np.arange(9) % 3
    A[fold != 0, 2] = 0.0
    c = -A @ X_TRUE + 0.1 * np.random.default_rng(1).normal(size=9)
    ev = _evaluator(A, c, tg)
    cv = calibration.cross_validate(tg, prior_weights=(0.0, 5.0), effects=NAMES, evaluator=ev)
    start = EFFECTS["mode_hz_elbow"].start
    free, held = cv.fits[0.0, "exp0"], cv.fits[5.0, "exp0"]
    # no prior: the value stays at its start, its error is infinite, the others' finite
    assert free.values["mode_hz_elbow"] == pytest.approx(start, rel=1e-9)
    assert math.isinf(free.standard_errors["mode_hz_elbow"])
    assert all(math.isfinite(free.standard_errors[n]) for n in NAMES[:2])
    # with the prior: the prior's width s range / sqrt(w), s^2 = 2 cost / (m - tr H)
    s = math.sqrt(2 * held.cost / (held.n_targets - held.effective_parameters))
    assert held.standard_errors["mode_hz_elbow"] == pytest.approx(
        start * s * SCALE[2] / math.sqrt(5.0), rel=1e-6)
    # the left-out fold is predicted at the closed form: the other two effects' ridge fit
    # on the other folds, the elbow mode at its start (the prior's centre)
    tr, left = fold != 0, fold == 0
    D2 = np.diag(SCALE[:2] ** -2.0)
    for w in (0.0, 5.0):
        a = A[tr][:, :2]
        x = np.append(np.linalg.solve(a.T @ a + w * D2, -a.T @ c[tr] + w * D2 @ X0[:2]),
                      X0[2])
        pred = A[left] @ x + c[left]
        got = [cv.left_out_residuals[w][f"t{i}"] for i in np.flatnonzero(left)]
        # scipy's ftol test (1e-8 of the cost) stops the free fit 6e-6 from the closed form
        # in its coordinates, 1.3e-5 in these residuals; a wrong fold or prior moves them
        # by 1e-2 and more
        np.testing.assert_allclose(got, pred, atol=5e-5)


def test_fixed_effects_and_the_prior_centre_reach_every_fold_fit_and_prediction():
    # the evaluator needs a fixed effect; the prior centre given by value moves every fit
    A, c, tg = _problem(6, 3, seed=14, x_true=X_TRUE, noise=0.3)
    lin = _evaluator(A, c, tg)
    seen = []

    def ev(targets, values):
        seen.append(values["viscous_wrist"])
        return lin(targets, values)

    centre = {"plant_blend": 0.9}
    cv = calibration.cross_validate(tg, prior_weights=(1e6,), effects=NAMES, evaluator=ev,
                                    fixed={"viscous_wrist": 0.07}, prior=centre)
    assert seen and set(seen) == {0.07}
    for f in cv.folds:
        assert cv.fits[1e6, f].fixed == {"viscous_wrist": 0.07}
        assert cv.fits[1e6, f].values["plant_blend"] == pytest.approx(0.9, abs=2e-3)


def test_an_evaluator_returning_nan_counts_as_a_factor_e3_miss():
    A, c, tg = _problem(6, 3, seed=15, x_true=X_TRUE, noise=0.1)
    lin = _evaluator(A, c, tg)

    def ev(targets, values):
        return {k: (math.nan if k == "t0" else v) for k, v in lin(targets, values).items()}

    cv = calibration.cross_validate(tg, prior_weights=(0.0,), effects=NAMES, evaluator=ev)
    assert cv.left_out_residuals[0.0]["t0"] == 3.0
    assert math.isfinite(cv.scores[0.0]) and cv.fold_score(0.0, "exp0") >= 9.0 / 2


def test_a_negative_zero_weight_is_zero():
    A, c, tg = _problem(6, 3, seed=0, x_true=X_TRUE, noise=0.1)
    cv = calibration.cross_validate(tg, prior_weights=(-0.0, np.float64(2.0)), effects=NAMES,
                                    evaluator=_evaluator(A, c, tg))
    assert [math.copysign(1.0, w) for w in cv.weights] == [1.0, 1.0]
    assert all(type(w) is float for w in cv.weights)
    assert math.copysign(1.0, cv.fits[0.0, "exp0"].prior_weight) == 1.0
