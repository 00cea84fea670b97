"""Tests for the surviving mutants of scara_drake/calibration/targets.py (issue 26,
docs/mutation.md): its cheap functions only (Target, residual, targets_named, the target
lists, _run_metrics, evaluate's bookkeeping, two_link_motion), not the runs.

They live apart from tests/test_calibration.py so that mutmut re-tests only the survivors
when tests are added here.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from scara_drake.calibration import targets as tg
from scara_drake.calibration.targets import Target
from scara_drake.dynamics import mass_matrix
from scara_drake.simulation import SimulationStatus
from scara_drake.trajectory import PointToPoint

# Table 6.4 (max dynamic error [counts], settling [ms], S / E / W) of the motions fitted
_TABLE_6_4 = {1: ((137, 199, 845), (1, 1, 251)), 3: ((188, 852, 350), (1, 531, 285)),
              5: ((350, 727, 479), (1, 879, 378)), 7: ((622, 2433, 3908), (302, 756, 286))}
_JOINTS = ("shoulder", "elbow", "wrist")


def test_table_6_4_targets_are_the_reports_counts_and_seconds():
    got = tg._targets_6_4((1, 3, 5, 7))
    assert len(got) == 4 * 3 * 2
    k = 0
    for n, (err, st) in _TABLE_6_4.items():
        for j, name in enumerate(_JOINTS):
            e, s = got[k], got[k + 1]
            k += 2
            assert (e.name, e.report, e.unit, e.experiment, e.key) == (
                f"table_6_4.m{n}.{name}.error", float(err[j]), "counts", f"table_6_4.m{n}",
                f"{name}.error")
            assert (s.name, s.unit, s.experiment, s.key) == (
                f"table_6_4.m{n}.{name}.settling", "s", f"table_6_4.m{n}", f"{name}.settling")
            assert s.report == pytest.approx(st[j] / 1000.0, rel=1e-15) and s.is_settling
            assert not e.is_settling
    assert got[:18] == [t for t in tg.FIT_TARGETS if t.experiment.startswith("table_6_4")]


def test_table_i_targets_are_the_pd_row_and_its_crossovers():
    """Table I's PD row: wd 3.2 / 1.3 / 4 Hz, crossover 6 / 6 / 7 Hz; the held-out rows give wd
    only."""
    got = tg._targets_i("pd", True)
    assert [(t.name, t.report, t.unit, t.experiment, t.key) for t in got] == [
        (f"table_i.pd.{n}.{w}", v, "Hz", "table_i.pd", f"{n}.{w}")
        for n, wd, xo in zip(_JOINTS, (3.2, 1.3, 4.0), (6.0, 6.0, 7.0), strict=True)
        for w, v in (("wd", wd), ("crossover", xo))]
    assert got == list(tg.FIT_TARGETS[:6])
    low = tg._targets_i("pd_lowpass", False)
    assert [(t.name, t.report) for t in low] == [
        (f"table_i.pd_lowpass.{n}.wd", v) for n, v in zip(_JOINTS, (5.5, 2.2, 2.8),
                                                            strict=True)]
    assert all(t.unit == "Hz" and t.experiment == "table_i.pd_lowpass" for t in low)


def test_the_two_link_motion_is_app_j_at_5_rad_s():
    """Elbow and wrist from folded (0) to extended (pi) at 5 rad/s and 10 rad/s^2 on the 1 ms
    grid, the shoulder held at 0: pi / 5 + 5 / 10 = 1.1283 s, up to 1.129 s on the grid."""
    m = tg.two_link_motion()
    assert m.duration == pytest.approx(math.ceil((math.pi / 5 + 0.5) / 1e-3) * 1e-3, abs=1e-12)
    t = np.arange(0.0, m.duration + 0.2, 1e-4)
    q = m.evaluate(t)[0]
    np.testing.assert_allclose(q[0], 0.0, atol=0)
    np.testing.assert_allclose(q[-1], [0.0, math.pi, math.pi], atol=1e-12)
    assert np.all(q[:, 0] == 0.0)
    v = np.diff(q, axis=0) / 1e-4
    a = np.diff(v, axis=0) / 1e-4
    assert 4.98 < v[:, 1].max() <= 5.0 + 1e-6 and 4.98 < v[:, 2].max() <= 5.0 + 1e-6
    assert 9.5 < np.abs(a[:, 1]).max() <= 10.0 + 1e-3


_MOVE = PointToPoint((0.0,) * 3, (0.1,) * 3, 10.0, 10.0, time_grid=1e-3)   # stops at 0.2 s


def _record(met, settling):
    """A fake result: ``metrics()`` gives ``met``; its error record (60 counts until the stop
    plus ``settling[j]`` s, then 0; None: 60 counts to the end) gives the settling times
    (since 2026-12-25 the twin's own measure, tg.settling_times, reads the record)."""
    t = np.arange(0.0, 1.5, 1e-3)
    e = np.empty((t.size, 3))
    for j, st in enumerate(settling):
        e[:, j] = np.where(st is None or t < _MOVE.t_end + (st or 0.0) - 1e-9,
                           60 * 2 * math.pi / 4e6, 0.0)
    return SimpleNamespace(metrics=lambda: met, t=t, error=e, status=SimulationStatus(True),
                           closed_loop=SimpleNamespace(motion=_MOVE))


def test_run_metrics_reads_error_and_settling_never_settled_as_infinite():
    met = {"shoulder": {"max_error_counts": 12.0}, "elbow": {"max_error_counts": 700.0},
           "wrist": {"max_error_counts": 3.0}}
    got = tg._run_metrics(_record(met, (0.25, None, 0.0)))
    assert got == pytest.approx({"shoulder.error": 12.0, "shoulder.settling": 0.25,
                                 "elbow.error": 700.0, "elbow.settling": math.inf,
                                 "wrist.error": 3.0, "wrist.settling": 0.0}, abs=1e-9)
    stopped = SimpleNamespace(metrics=lambda: met, status=SimulationStatus(False, "diverged"))
    assert tg._run_metrics(stopped)["wrist.settling"] == math.inf


def _t(report, unit="counts"):
    return Target("x", report, unit, "e", "k")


def test_residual_is_the_log_ratio_with_a_settling_floor_and_an_e3_miss():
    assert tg.residual(_t(200.0), 300.0) == pytest.approx(math.log(1.5), rel=1e-15)
    assert tg.residual(_t(0.5, "Hz"), 2.0) == pytest.approx(math.log(4.0), rel=1e-15)
    assert tg.residual(_t(0.0), 1e-12) == pytest.approx(0.0, abs=1e-12)   # floor 1e-12
    assert tg.residual(_t(0.001, "s"), 0.101) == pytest.approx(math.log(0.151 / 0.051))
    assert tg.residual(_t(0.251, "s"), 0.0) == pytest.approx(math.log(0.05 / 0.301))
    for bad in (math.inf, math.nan, 0.0, -1.0, -math.inf):
        assert tg.residual(_t(200.0), bad) == 3.0, bad
    assert tg.residual(_t(0.001, "s"), math.inf) == 3.0          # never settled
    assert tg.residual(_t(0.001, "s"), -0.05) == 3.0


def test_targets_named_keeps_targets_and_order_and_names_every_unknown():
    own = _t(1.0)
    got = tg.targets_named(["table_6_2.wrist.ktau2dac", own, "table_i.pd.elbow.wd"])
    assert got == (tg.ALL_TARGETS["table_6_2.wrist.ktau2dac"], own,
                   tg.ALL_TARGETS["table_i.pd.elbow.wd"])
    assert got[0].report == 408.0 and got[2].report == 1.3
    with pytest.raises(ValueError, match=r"unknown target name\(s\) \['a', 'b'\]; see "
                                         r"calibration.FIT_TARGETS and "
                                         r"calibration.VALIDATION_TARGETS$"):
        tg.targets_named(["a", "table_i.pd.elbow.wd", "b"])


@pytest.mark.parametrize("bad", [True, False, "3", None, -0.001])
def test_a_report_number_must_be_a_non_negative_number(bad):
    with pytest.raises(ValueError, match=r"target 'x': report value must be a finite "
                                         r"non-negative number"):
        _t(bad)


def test_report_numbers_from_zero_are_kept_as_floats():
    for r in (0, 0.0, 0.5, 3, 3908):
        t = _t(r)
        assert t.report == r and type(t.report) is float


def test_evaluate_runs_each_experiment_once_with_the_values(monkeypatch):
    calls = []

    def fake(exp, values):
        calls.append((exp, values))
        return {"a": np.float64(2.5), "b": 7} if exp == "one" else {"a": 1.0}

    monkeypatch.setattr(tg, "_experiment", fake)
    ts = [Target("p", 1.0, "counts", "one", "a"), Target("q", 1.0, "counts", "two", "a"),
          Target("r", 1.0, "counts", "one", "b")]
    v = {"ktau_wrist": 1.1}
    got = tg.evaluate(ts, v)
    assert got == {"p": 2.5, "q": 1.0, "r": 7.0}
    assert all(type(x) is float for x in got.values())
    assert calls == [("one", v), ("two", v)]
    assert tg.evaluate(iter(ts[:1])) == {"p": 2.5} and calls[-1] == ("one", None)


def _fake_result(scale):
    met = {n: {"max_error_counts": scale * (j + 1)} for j, n in enumerate(_JOINTS)}
    return _record(met, (0.1, 0.2, 0.3))


def test_each_experiment_goes_to_its_public_run(monkeypatch):
    """table_6_4.m<n> -> run_motion(n), table_j2.<case> -> run_j2(case), table_i.<structure>
    -> the Table I tuning, table_6_2 -> the amplifier's Ktau2dac (131 / 283 / 408 at the
    effects' starts, Table 6.2's measured column)."""
    calls = []
    monkeypatch.setattr(tg, "run_motion", lambda n, v: calls.append(("motion", n, v))
                        or _fake_result(10.0 * n))
    monkeypatch.setattr(tg, "run_j2", lambda case, v: calls.append(("j2", case, v))
                        or _fake_result(100.0))
    monkeypatch.setattr(tg, "_tune_cached", lambda s, key: calls.append(("i", s, key))
                        or {"shoulder.wd": 3.0})
    v = {"ktau_wrist": 1.25}
    assert tg._experiment("table_6_4.m7", v)["wrist.error"] == 210.0
    assert tg._experiment("table_6_4.m7", v)["elbow.settling"] == pytest.approx(0.2)
    assert tg._experiment("table_j2.two_link", v)["elbow.error"] == 200.0
    assert tg._experiment("table_i.pd_lowpass", v) == {"shoulder.wd": 3.0}
    assert calls == [("motion", 7, v), ("motion", 7, v), ("j2", "two_link", v),
                     ("i", "pd_lowpass", (("ktau_wrist", 1.25),))]
    amp = tg._experiment("table_6_2", None)
    assert amp == pytest.approx({"shoulder.ktau2dac": 131.0, "elbow.ktau2dac": 283.0,
                                 "wrist.ktau2dac": 408.0}, rel=1e-12)
    assert tg._experiment("table_6_2", v)["wrist.ktau2dac"] == pytest.approx(1.25 * 356.0)
    for bad in ("table_6_3", "tablei.pd", ""):
        with pytest.raises(ValueError, match=rf"unknown experiment '{bad}'"):
            tg._experiment(bad, v)


def test_table_i_is_cached_by_the_effects_it_depends_on_only(monkeypatch):
    """Table I's linear analysis leaves friction out (tune_twin): two twins that differ in
    friction only share one analysis; the key holds the other effects, sorted, as floats."""
    keys = []
    monkeypatch.setattr(tg, "_tune_cached", lambda s, key: keys.append(key) or {})
    tg._experiment("table_i.pd", {"viscous_wrist": 0.1, "plant_blend": 1, "coulomb_elbow": 0.3,
                                  "mode_hz_wrist": 90.0, "ktau_elbow": np.float64(0.9)})
    tg._experiment("table_i.pd", None)
    tg._experiment("table_i.pd", {"not_an_effect": 2.0})
    assert keys[0] == (("ktau_elbow", 0.9), ("mode_hz_wrist", 90.0), ("plant_blend", 1.0))
    assert all(type(x) is float for _, x in keys[0])
    assert keys[1] == () and keys[2] == (("not_an_effect", 2.0),)


# Fake loop analysis for tune_twin: in configuration c, joint j's sensitivity peak is
# 6 dB * wd / LIMIT[j][c] (6 dB exactly at the limit); the wrist's loop is unstable in c3
# above 6 Hz; the elbow's worst configuration (c2) reports no crossover.
_LIMIT = {0: (10.0, 5.0, 8.0, 7.0), 1: (3.0, 3.0, 2.5, 3.0), 2: (9.0, 9.0, 9.0, 9.0)}


def _fake_tuning(monkeypatch):
    seen = {}

    def plants(opts, g, freqs):
        seen["plants"] = (opts, np.array(g), freqs)
        return [(c, ("frf", c)) for c in range(4)]

    def peak(P, Pf, structure, gains, freqs, j):
        assert Pf == ("frf", P) and structure == "pd" and freqs is seen["plants"][2]
        wd = gains.wd_hz[j]
        ok = not (j == 2 and P == 3 and wd > 6.0)
        xo = None if (j == 1 and P == 2) else wd * (1.0 + 0.1 * P)
        return SimpleNamespace(sensitivity_peak_db=6.0 * wd / _LIMIT[j][P], crossover_hz=xo), ok

    monkeypatch.setattr(tg, "_plants", plants)
    monkeypatch.setattr(tg, "_peak", peak)
    return seen


@pytest.mark.parametrize("iterations", [10, 3])
def test_tune_twin_bisects_to_the_largest_wd_meeting_6_db_everywhere(monkeypatch, iterations):
    """Section 4.2's rule per joint: the largest scale of Table I's frequencies (log bisection
    on 0.05 .. 8, ``iterations`` halvings) whose worst peak over the configurations stays
    <= 6 dB and whose loop is stable; the crossover of the worst configuration."""
    seen = _fake_tuning(monkeypatch)
    got = tg.tune_twin("pd", {"ktau_wrist": 1.25}, iterations=iterations)
    res = math.log(8.0 / 0.05) / 2 ** iterations                  # the last bracket's width
    want = {"shoulder": 5.0, "elbow": 2.5, "wrist": 6.0}
    for name, limit in want.items():
        assert limit * math.exp(-res) < got[f"{name}.wd"] <= limit * (1 + 1e-12), name
    assert got["shoulder.crossover"] == pytest.approx(1.1 * got["shoulder.wd"], rel=1e-12)
    assert math.isnan(got["elbow.crossover"])
    assert got["wrist.crossover"] == pytest.approx(got["wrist.wd"], rel=1e-12)   # first of ties
    assert list(got) == [f"{n}.{w}" for n in _JOINTS for w in ("wd", "crossover")]
    opts, g, freqs = seen["plants"]
    np.testing.assert_allclose(g, [1.0, 1.0, 0.8], rtol=1e-12)
    assert opts["ktau2dac_amplifier"][2] == pytest.approx(1.25 * 356.0)
    # Table I's grid: 2000 log points 0.5 - 499 Hz and 17 across each lightly damped mode
    from scara_drake.lti.model import freqs_log
    assert freqs[0] == 0.5 and freqs[-1] == pytest.approx(499.0) and np.all(np.diff(freqs) > 0)
    assert np.isin(freqs_log(0.5, 499.0, 2000), freqs).all()
    extra = np.setdiff1d(freqs, freqs_log(0.5, 499.0, 2000))
    assert extra.size % 17 == 0 and extra.size >= 17 * 3, extra.size


def test_tune_twin_stays_at_the_lowest_scale_when_nothing_meets_6_db(monkeypatch):
    _fake_tuning(monkeypatch)
    monkeypatch.setattr(tg, "_peak", lambda P, Pf, s, gains, f, j: (
        SimpleNamespace(sensitivity_peak_db=7.0, crossover_hz=1.0), True))
    got = tg.tune_twin("pd", None, iterations=4)
    assert got["shoulder.wd"] == pytest.approx(3.2 * 0.05, rel=1e-12)       # Table I: 3.2 Hz
    assert got["elbow.wd"] == pytest.approx(1.3 * 0.05, rel=1e-12)


def test_tune_twin_by_default_halves_ten_times_on_the_log_grid(monkeypatch):
    """Ten halvings of log(8 / 0.05) put the scale on the grid 0.05 e^(k r), r = log(160) /
    1024: the result is the largest grid point at or below each limit (a limit 3/4 of a step
    above grid point k: eleven halvings would reach k + 1/2)."""
    _fake_tuning(monkeypatch)
    r = math.log(160.0) / 1024
    base = {0: 3.2, 1: 1.3, 2: 4.0}                               # Table I's PD row
    ks = {0: 600, 1: 650, 2: 700}
    limit = {j: base[j] * 0.05 * math.exp((ks[j] + 0.75) * r) for j in base}
    monkeypatch.setattr(tg, "_peak", lambda P, Pf, s, gains, f, j: (SimpleNamespace(
        sensitivity_peak_db=6.0 * gains.wd_hz[j] / limit[j], crossover_hz=1.0), True))
    got = tg.tune_twin("pd")
    for j, name in enumerate(_JOINTS):
        assert got[f"{name}.wd"] == pytest.approx(base[j] * 0.05 * math.exp(ks[j] * r),
                                                  rel=1e-9)


def test_a_peak_of_exactly_6_db_meets_the_rule(monkeypatch):
    """<= 6 dB: a loop at exactly 6 dB at every scale meets the rule at the bracket's top,
    which is then doubled _TOP_WIDENINGS times (20) and bisected again (4 halvings of one
    octave): 8 x 2^20 x 2^(-1/16) of Table I's 3.2 Hz (with < 6 dB it stays at 0.05x)."""
    _fake_tuning(monkeypatch)
    monkeypatch.setattr(tg, "_peak", lambda P, Pf, s, gains, f, j: (
        SimpleNamespace(sensitivity_peak_db=6.0, crossover_hz=1.0), True))
    got = tg.tune_twin("pd", None, iterations=4)
    assert tg._TOP_WIDENINGS == 20
    assert got["shoulder.wd"] == pytest.approx(3.2 * 8.0 * 2.0 ** 20 * 2.0 ** (-1 / 16),
                                               rel=1e-12)


@pytest.mark.parametrize("scale", [1.0, 6.0])
def test_the_twins_table_i_loop_is_the_public_loop_analysis(scale):
    """With the amplifier's Ktau2dac equal to the controller's (dac gain 1), the twin's
    sampled plant per configuration and its joint loops give the margins and the MIMO
    stability of analysis.loops.open_loop (section 4.2's sampled-data loop with ZOH and
    delay), at Table I's PD gains and at 6 times their frequencies (unstable)."""
    from scara_drake.analysis.loops import CONFIGURATIONS, open_loop, scaled_gains
    from scara_drake.analysis.margins import loop_margins
    from scara_drake.gains import REPORT_GAINS
    from scara_drake.lti.model import freqs_log
    opts = tg.options_for({"ktau_wrist": 1.0, "plant_blend": 0.3, "mode_hz_elbow": 110.0,
                           "mode_part_wrist": -0.05})         # modes off the fitted set
    f = freqs_log(0.5, 499.0, 500)
    gains = REPORT_GAINS["pd"]
    for j in range(3):
        gains = scaled_gains("pd", gains, j, scale)
    plants = tg._plants(opts, np.ones(3), f)
    assert len(plants) == len(CONFIGURATIONS)
    stable = []
    for (P, Pf), q in zip(plants, CONFIGURATIONS.values(), strict=True):
        la = open_loop(tuple(q), outer_loop="pd", gains=gains, plant_params=opts["plant_params"],
                       model_params=opts["model_params"], flexible=opts["flexible"],
                       freqs_hz=tuple(f))
        np.testing.assert_allclose(Pf, P.frf(f), rtol=1e-12)
        for j in range(3):
            m, ok = tg._peak(P, Pf, "pd", gains, f, j)
            assert ok == la.closed_loop_stable
            # the twin reads the peak on its grid; open_loop refines it between the points
            want = loop_margins(la.L[:, j, j], la.freqs_hz)
            assert m.sensitivity_peak_db == pytest.approx(want.sensitivity_peak_db, rel=1e-9)
            assert la.joints[j].margins.sensitivity_peak_db >= want.sensitivity_peak_db
            assert (m.crossover_hz is None) == (want.crossover_hz is None)
            if want.crossover_hz is not None:
                assert m.crossover_hz == pytest.approx(want.crossover_hz, rel=1e-9)
        stable.append(la.closed_loop_stable)
    assert all(stable) == (scale == 1.0)


def test_the_amplifiers_gain_reaches_the_twins_table_i_plant():
    """A true plant equal to the decoupler's model (blend 1) with the amplifier delivering g of
    the torque: at 0.5 Hz, far below the first modes and the hold's phase, the decoupled
    plant is M^-1 diag(g) M / s^2 (loops.decoupled_plant, Tables 6.2-6.3)."""
    from scara_drake.analysis.loops import CONFIGURATIONS
    g = np.array([0.8, 1.0, 1.25])
    opts = tg.options_for({"plant_blend": 1.0, "ktau_shoulder": 1.25, "ktau_elbow": 1.0,
                           "ktau_wrist": 0.8})
    f = np.array([0.5])
    (P, Pf), *_ = tg._plants(opts, g, f)
    q = next(iter(CONFIGURATIONS.values()))
    M = mass_matrix(np.asarray(q, dtype=float), opts["model_params"].bps())
    want = np.linalg.solve(M, np.diag(g) @ M)
    np.testing.assert_allclose(-(2 * math.pi * 0.5) ** 2 * Pf[0].real, want, atol=2e-3)


def test_a_table_6_4_run_is_the_final_pd_loop_with_a_2_s_tail():
    """Motion 3 (1.122 s) under Table 6.1's final PD gains on the twin with these values,
    simulated 2 s past the reference's end so a long settling time stays finite."""
    from scara_drake.gains import FINAL_GAINS
    r = tg.run_motion(3, {"coulomb_wrist": 0.3, "ktau_elbow": 0.9})
    c = r.closed_loop.config
    assert (c.outer_loop, c.motion, c.gains) == ("pd", 3, FINAL_GAINS)
    assert c.joint_friction.fc[2] == 0.3
    assert c.hardware.ktau2dac_amplifier[1] == pytest.approx(0.9 * 283.0)
    assert r.t[-1] == pytest.approx(1.122 + 2.0, abs=1e-9)


@pytest.mark.parametrize("case", ["three_link", "two_link"])
def test_a_table_j2_run_is_the_decentralised_pd_of_app_j(case):
    """App. J: no decoupler (so no model), Table J.1's decentralised gains, a 0.5 rad error
    bound; three links from folded to extended at 2 rad/s and 2 rad/s^2, or elbow and wrist at
    5 rad/s and 10 rad/s^2."""
    r = tg.run_j2(case, {"ktau_wrist": 1.2, "plant_blend": 0.2})
    c = r.closed_loop.config
    assert (c.outer_loop, c.error_bound_rad, c.model_params, c.gains) == (
        "decentralized", 0.5, None, None)
    assert c.hardware.ktau2dac_amplifier == pytest.approx((131.0, 283.0, 1.2 * 356.0))
    assert c.plant_params == tg.options_for({"plant_blend": 0.2})["plant_params"]
    m = c.motion
    q_end, v, a = ((math.pi,) * 3, 2.0, 2.0) if case == "three_link" else \
        ((0.0, math.pi, math.pi), 5.0, 10.0)
    np.testing.assert_allclose(m.q_end, q_end, atol=1e-15)
    np.testing.assert_allclose(m.q_start, 0.0, atol=0)
    assert max(m.v_max) == v and max(m.a_max) == a
    assert r.t[-1] == pytest.approx(m.duration + 1.0, abs=1e-9)   # simulate()'s 1 s tail


def test_table_i_grid_resolves_a_flexible_modes_sensitivity_peak():
    """A lightly damped mode's sensitivity peak is 2 zeta f wide, narrower than a log
    grid's step: the twin's grid puts 17 points across each mode's half-power band, so in
    every configuration the elbow's PD peak it reads is the one a 40000-point log grid
    reads (to 0.05 dB: 0.03 between its points), where the 500-point log grid alone read
    it more than 0.1 dB low somewhere (and tuned that twin's elbow 13 % too fast)."""
    from scara_drake.gains import REPORT_GAINS
    from scara_drake.lti.model import freqs_log
    # the twin shipped until 2026-12-24 (its modes and gains; friction plays no part here)
    v = {"ktau_shoulder": 1.0108, "ktau_elbow": 0.9798, "ktau_wrist": 1.1595,
         "plant_blend": 0.7325, "mode_hz_shoulder": 62.27, "mode_part_shoulder": -0.3012,
         "mode_hz_elbow": 88.0, "mode_part_elbow": -0.1919, "mode_hz_wrist": 82.79,
         "mode_part_wrist": -0.09706}
    opts, g = tg.options_for(v), tg.dac_gain(v)
    gains = tg.scaled_gains("pd", REPORT_GAINS["pd"], 1, 2.70 / 1.3)
    peaks = {}
    for name, f in (("grid", tg._table_i_grid(opts)), ("fine", freqs_log(0.5, 499.0, 40000)),
                    ("log500", freqs_log(0.5, 499.0, 500))):
        peaks[name] = np.array([tg._peak(P, Pf, "pd", gains, f, 1)[0].sensitivity_peak_db
                                for P, Pf in tg._plants(opts, g, f)])
    np.testing.assert_allclose(peaks["grid"], peaks["fine"], atol=0.05)
    assert np.max(peaks["fine"] - peaks["log500"]) > 0.1, peaks
