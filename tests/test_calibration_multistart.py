"""calibration.random_starts / fit_multistart: seeded Latin-hypercube starts and the best of
several fits of a cost with more than one minimum (docs/calibration.md, "Multi-start")."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from scara_drake import calibration
from scara_drake.calibration import EFFECTS

TARGET = calibration.targets_named(["table_6_2.shoulder.ktau2dac"])[0]   # report 131


def _r(x: float) -> float:
    """A log residual of the plant blend x in [0, 1], positive everywhere, with two
    minima: about 0.14 near x = 0.25 (the global one) and 0.24 near x = 0.75."""
    return 1.2 + math.cos(4 * math.pi * x) + 0.2 * (x - 0.5)


def _evaluator(targets, values):
    return {t.name: t.report * math.exp(_r(values["plant_blend"])) for t in targets}


def test_starts_are_a_seeded_latin_hypercube_in_the_fit_coordinates():
    names = ("plant_blend", "mode_hz_elbow", "coulomb_wrist")
    a = calibration.random_starts(8, seed=3, effects=names)
    assert a == calibration.random_starts(8, seed=3, effects=names)
    assert a != calibration.random_starts(8, seed=4, effects=names)
    for nm in names:
        e = EFFECTS[nm]
        lo, hi = e.coord_bounds
        c = np.array([e.to_coord(s[nm]) for s in a])
        assert np.all((c >= lo - 1e-12) & (c <= hi + 1e-12))
        # one start in each eighth of the coordinate's range (the hypercube's strata)
        assert sorted(np.floor((c - lo) / (hi - lo) * 8).astype(int)) == list(range(8))
    # the frequency is stratified in its log: 25 * 6^(k/8) Hz are the strata's edges
    hz = sorted(s["mode_hz_elbow"] for s in a)
    for k, f in enumerate(hz):
        assert 25 * 6 ** (k / 8) <= f <= 25 * 6 ** ((k + 1) / 8)


def test_starts_around_a_centre_stay_within_the_spread_and_the_bounds():
    v = calibration.twin_values()
    names = ("mode_hz_shoulder", "coulomb_shoulder", "viscous_wrist")
    got = calibration.random_starts(6, seed=0, effects=names, around=v, spread=0.2)
    for nm in names:
        e = EFFECTS[nm]
        lo, hi = e.coord_bounds
        c0, h = e.to_coord(v[nm]), 0.1 * (hi - lo)
        c = np.array([e.to_coord(s[nm]) for s in got])
        assert np.all(c >= max(lo, c0 - h) - 1e-12) and np.all(c <= min(hi, c0 + h) + 1e-12)
        assert np.ptp(c) > 0.5 * (min(hi, c0 + h) - max(lo, c0 - h))   # spread, not a point
    # at a bound the box is cut: viscous_wrist's 0.029 is within 0.1 * 0.19 of 0
    assert min(s["viscous_wrist"] for s in got) >= 0.0
    # an effect missing from the centre is centred at its documented start
    (s,) = calibration.random_starts(1, seed=0, effects=("plant_blend",), around={},
                                     spread=0.1)
    assert abs(s["plant_blend"] - EFFECTS["plant_blend"].start) <= 0.05


@pytest.mark.parametrize("kw, match", [
    (dict(n=0), r"n must be an integer >= 1, got 0"),
    (dict(n=True), r"n must be an integer >= 1, got True"),
    (dict(seed=-1), r"seed must be an integer >= 0, got -1"),
    (dict(seed=1.5), r"seed must be an integer >= 0, got 1.5"),
    (dict(spread=0.0), r"spread must be in \(0, 1\], got 0.0"),
    (dict(spread=1.5), r"spread must be in \(0, 1\], got 1.5"),
    (dict(spread=math.nan), r"spread must be in \(0, 1\], got nan"),
    (dict(effects=("warp_drive",)), r"unknown effect 'warp_drive'"),
    (dict(effects=()), r"at least one effect"),
    (dict(around={"plant_blend": 1.5}, effects=("plant_blend",)),
     r"centre of 'plant_blend' = 1.5 outside its bounds \[0.0, 1.0\]"),
])
def test_bad_starts_are_named(kw, match):
    args = dict(n=2, seed=0) | kw
    n = args.pop("n")
    with pytest.raises(ValueError, match=match):
        calibration.random_starts(n, **args)


def test_the_best_of_several_starts_is_the_global_minimum():
    """One fit from 0.7 stops in the local minimum near 0.75; four Latin-hypercube starts
    over [0, 1] reach the global one, which scipy's bounded scalar search finds
    independently on [0, 0.5]; the fits come back sorted by cost."""
    glob = minimize_scalar(lambda x: _r(x) ** 2, bounds=(0.0, 0.5), method="bounded",
                           options={"xatol": 1e-10})
    loc = minimize_scalar(lambda x: _r(x) ** 2, bounds=(0.5, 1.0), method="bounded",
                          options={"xatol": 1e-10})
    single = calibration.fit([TARGET], effects=("plant_blend",), start={"plant_blend": 0.7},
                             evaluator=_evaluator, progress=False)
    assert single.values["plant_blend"] == pytest.approx(loc.x, abs=5e-4)
    runs = calibration.fit_multistart([TARGET], n_starts=4, seed=0, effects=("plant_blend",),
                                      evaluator=_evaluator)
    assert len(runs) == 4
    costs = [r.cost for r in runs]
    assert costs == sorted(costs)
    assert runs[0].values["plant_blend"] == pytest.approx(glob.x, abs=5e-4)   # least_squares xtol
    assert runs[0].cost == pytest.approx(0.5 * glob.fun, rel=1e-4)
    assert single.cost == pytest.approx(0.5 * loc.fun, rel=1e-4) and single.cost > \
        1.5 * runs[0].cost
    starts = calibration.random_starts(4, seed=0, effects=("plant_blend",))
    assert sorted(r.start["plant_blend"] for r in runs) == pytest.approx(
        sorted(s["plant_blend"] for s in starts), abs=1e-12)


def test_extra_starts_run_too_and_the_executor_does_not_change_the_result():
    serial = calibration.fit_multistart(
        [TARGET], n_starts=2, seed=1, effects=("plant_blend",), evaluator=_evaluator,
        extra_starts=[{"plant_blend": 0.9, "ktau_wrist": 1.0}])
    assert len(serial) == 3
    assert 0.9 in [r.start["plant_blend"] for r in serial]
    threads = calibration.fit_multistart(
        [TARGET], n_starts=2, seed=1, effects=("plant_blend",), evaluator=_evaluator,
        extra_starts=[{"plant_blend": 0.9}], executor="threads")
    assert [r.values for r in serial] == [r.values for r in threads]
    only = calibration.fit_multistart([TARGET], n_starts=0, seed=0, effects=("plant_blend",),
                                      evaluator=_evaluator,
                                      extra_starts=[{"plant_blend": 0.7}])
    assert [r.start for r in only] == [{"plant_blend": 0.7}]


@pytest.mark.parametrize("kw, match", [
    (dict(start={"plant_blend": 0.5}), r"sets fit's 'start' itself"),
    (dict(progress=True, n_starts=1), None),
    (dict(n_starts=0), r"needs n_starts >= 1 or an extra start"),
    (dict(n_starts=-1), r"n_starts must be an integer >= 0, got -1"),
    (dict(n_starts=0, seed=-2, extra_starts=[{}]), r"seed must be an integer >= 0, got -2"),
    (dict(extra_starts=[{"warp": 1.0}]), r"unknown effect\(s\) \['warp'\]"),
    (dict(extra_starts=[0.5]), r"extra_starts must hold mappings"),
    (dict(targets=["table_9_9.x"]), r"unknown target name"),
])
def test_bad_multistart_arguments_are_named(kw, match):
    args = dict(n_starts=1, seed=0, effects=("plant_blend",), evaluator=_evaluator) | kw
    targets = args.pop("targets", [TARGET])
    if match is None:       # progress is fit_multistart's own (a counter of fits): accepted
        assert len(calibration.fit_multistart(targets, **args)) == 1
        return
    with pytest.raises(ValueError, match=match):
        calibration.fit_multistart(targets, **args)


def test_starts_stay_inside_the_fits_narrower_bounds():
    """fit_multistart(bounds=...) passes them to every fit, which refuses a start outside
    them: the starts are drawn inside them (before: drawn over the physical [0, 1], the
    first start 0.68 refused by fit's [0, 0.5])."""
    b = {"plant_blend": (0.0, 0.5)}
    starts = calibration.random_starts(8, seed=0, effects=("plant_blend",), bounds=b)
    c = sorted(s["plant_blend"] for s in starts)
    assert all(0.0 <= x <= 0.5 for x in c)
    assert sorted(np.floor(np.array(c) / 0.5 * 8).astype(int)) == list(range(8))
    runs = calibration.fit_multistart([TARGET], n_starts=4, seed=0, effects=("plant_blend",),
                                      evaluator=_evaluator, bounds=b)
    assert len(runs) == 4 and all(0.0 <= r.values["plant_blend"] <= 0.5 for r in runs)
    glob = minimize_scalar(lambda x: _r(x) ** 2, bounds=(0.0, 0.5), method="bounded",
                           options={"xatol": 1e-10})
    assert runs[0].values["plant_blend"] == pytest.approx(glob.x, abs=5e-4)
    # a log effect (negative values): mode_part_elbow in [-0.5, -0.1]
    b = {"mode_part_elbow": (-0.5, -0.1)}
    got = calibration.random_starts(6, seed=2, effects=("mode_part_elbow",), bounds=b,
                                    around={"mode_part_elbow": -0.1}, spread=0.5)
    assert all(-0.5 <= s["mode_part_elbow"] <= -0.1 for s in got)
    with pytest.raises(ValueError, match=r"centre of 'plant_blend' = 0.7 outside its bounds "
                                         r"\[0.0, 0.5\]"):
        calibration.random_starts(2, seed=0, effects=("plant_blend",),
                                  bounds={"plant_blend": (0.0, 0.5)},
                                  around={"plant_blend": 0.7})


def test_a_centre_naming_no_effect_is_refused():
    """A misspelt centre was ignored: the starts centred on the documented start (65 Hz)
    instead of the 40 Hz asked for."""
    with pytest.raises(ValueError, match=r"centre with unknown effect\(s\) "
                                         r"\['mode_hz_sholder'\]"):
        calibration.random_starts(2, seed=0, effects=("mode_hz_shoulder",),
                                  around={"mode_hz_sholder": 40.0}, spread=0.1)
    with pytest.raises(ValueError, match=r"centre of 'plant_blend' = 'x' outside"):
        calibration.random_starts(2, seed=0, effects=("plant_blend",),
                                  around={"plant_blend": "x"})


def test_a_bad_extra_start_is_refused_before_any_fit_runs():
    calls = []

    def counting(targets, values):
        calls.append(1)
        return _evaluator(targets, values)

    for bad, kw in ((2.0, {}), (math.nan, {}), (0.7, dict(bounds={"plant_blend": (0.0, 0.5)}))):
        with pytest.raises(ValueError, match=r"extra start of 'plant_blend' = .* outside its "
                                             r"bounds"):
            calibration.fit_multistart([TARGET], n_starts=2, seed=0, effects=("plant_blend",),
                                       evaluator=counting, extra_starts=[{"plant_blend": bad}],
                                       **kw)
    assert calls == []


# ------------------------------------------------------------- survivors of the mutation run
from dataclasses import replace  # noqa: E402

from scara_drake.calibration import multistart as ms  # noqa: E402


def test_messages_are_whole():
    with pytest.raises(ValueError, match=r"^random_starts needs at least one effect$"):
        calibration.random_starts(1, seed=0, effects=())
    with pytest.raises(ValueError, match=r"^fit_multistart needs n_starts >= 1 or an extra "
                                         r"start$"):
        calibration.fit_multistart([TARGET], n_starts=0, seed=0, effects=("plant_blend",),
                                   evaluator=_evaluator)
    with pytest.raises(ValueError, match=r"^spread must be in \(0, 1\], got '0.5'$"):
        calibration.random_starts(1, seed=0, spread="0.5")
    with pytest.raises(ValueError, match=r"^extra start of 'plant_blend' = 1.5 outside its "
                                         r"bounds \[0.0, 1.0\]$"):
        calibration.fit_multistart([TARGET], n_starts=0, seed=0, effects=("plant_blend",),
                                   evaluator=_evaluator, extra_starts=[{"plant_blend": 1.5}])


def test_a_centre_or_an_extra_start_on_a_bound_is_inside():
    """The bounds are closed: a centre or an extra start exactly on either bound is taken
    (fit moves a start on a bound inside by one Jacobian step itself)."""
    for edge in (0.0, 1.0):
        got = calibration.random_starts(3, seed=0, effects=("plant_blend",),
                                        around={"plant_blend": edge}, spread=0.2)
        assert all(abs(s["plant_blend"] - edge) <= 0.1 + 1e-12 for s in got)
        runs = calibration.fit_multistart([TARGET], n_starts=0, seed=0,
                                          effects=("plant_blend",), evaluator=_evaluator,
                                          extra_starts=[{"plant_blend": edge}])
        assert len(runs) == 1 and 0.0 < runs[0].start["plant_blend"] < 1.0


def test_fit_multistart_draws_its_starts_around_the_centre_with_the_spread():
    runs = calibration.fit_multistart([TARGET], n_starts=3, seed=2, effects=("plant_blend",),
                                      around={"plant_blend": 0.8}, spread=0.1,
                                      evaluator=_evaluator, max_nfev=1)
    want = calibration.random_starts(3, seed=2, effects=("plant_blend",),
                                     around={"plant_blend": 0.8}, spread=0.1)
    assert sorted(r.start["plant_blend"] for r in runs) == pytest.approx(
        sorted(s["plant_blend"] for s in want), abs=1e-12)
    assert all(0.75 - 1e-12 <= r.start["plant_blend"] <= 0.85 + 1e-12 for r in runs)


def test_the_fits_are_silent_and_the_pool_gets_the_callers_choices(monkeypatch, capsys):
    """Each fit runs with progress off (a terminal would otherwise get every evaluation of
    every start interleaved); the executor, the fit counter, its label and a task-time
    estimate (so "auto" can choose processes for fits of minutes) reach map_tasks."""
    monkeypatch.setattr("sys.stderr.isatty", lambda: True, raising=False)
    calibration.fit_multistart([TARGET], n_starts=2, seed=0, effects=("plant_blend",),
                               evaluator=_evaluator, progress=False)
    assert "fit: evaluation" not in capsys.readouterr().err
    seen = {}

    def fake_map(fn, tasks, **kw):
        seen.update(kw, fn=fn, n=len(list(tasks)))
        return []

    monkeypatch.setattr(ms, "map_tasks", fake_map)
    calibration.fit_multistart([TARGET], n_starts=2, seed=0, effects=("plant_blend",),
                               evaluator=_evaluator, executor="threads", progress=True)
    assert seen["fn"] is ms._fit_task and seen["n"] == 2
    assert (seen["executor"], seen["progress"], seen["label"]) == ("threads", True,
                                                                   "multi-start fit")
    assert seen["task_seconds"] >= 60.0


def test_non_finite_costs_sort_last_in_start_order(monkeypatch):
    base = calibration.fit([TARGET], effects=("plant_blend",), evaluator=_evaluator,
                           max_nfev=1, progress=False)
    costs = [math.nan, 1.0, math.inf, 0.5, math.nan]
    fake = [replace(base, cost=c, status=str(k)) for k, c in enumerate(costs)]
    monkeypatch.setattr(ms, "map_tasks", lambda fn, tasks, **kw: list(fake))
    got = calibration.fit_multistart([TARGET], n_starts=5, seed=0, effects=("plant_blend",),
                                     evaluator=_evaluator)
    assert [r.status for r in got] == ["3", "1", "0", "2", "4"]
    assert ms._cost_key(math.nan) == math.inf and ms._cost_key(-math.inf) == math.inf
