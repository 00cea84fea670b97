"""Tests for the surviving mutants of scara_drake/calibration/fit.py (issue 26,
docs/mutation.md).

They live apart from tests/test_calibration.py so that mutmut re-tests only the survivors
when tests are added here.
"""

from __future__ import annotations

import math
import re
import sys
import time

import numpy as np
import pytest

from scara_drake.calibration.effects import EFFECTS, Effect
from scara_drake.calibration.fit import fit, residual_table
from scara_drake.calibration.targets import Target

# Three effects of each kind of coordinate: log of a positive value (65 Hz start), log of a
# negative one (participation -0.353), linear (the blend, start 0.5).
EFF = ("mode_hz_shoulder", "mode_part_elbow", "plant_blend")
A = np.array([[1.0, 0.2, 0.5], [0.3, 1.0, -0.4], [0.5, -0.3, 1.0], [1.0, 1.0, 0.0],
              [0.2, 0.1, 0.8]])
X_TRUE = np.array([0.3, -0.5, 0.7])
NOISE = np.array([0.01, -0.02, 0.015, 0.005, -0.01])
TARGETS = tuple(Target(f"synthetic.{i}", 100.0 * (i + 1), "counts", "synthetic", f"k{i}")
                for i in range(len(A)))


def _coords(values) -> np.ndarray:
    return np.array([EFFECTS[n].to_coord(values[n]) for n in EFF])


class Linear:
    """A target model whose log-residuals are linear in the effects' coordinates:
    log(ours / report) = A x - y, so the fit is a linear least-squares problem."""

    def __init__(self, a=A, y=None, quantum=None):
        self.a = np.asarray(a)
        self.y = self.a @ X_TRUE + NOISE[:len(self.a)] if y is None else np.asarray(y)
        self.quantum = quantum
        self.calls: list[dict] = []
        self.costs: list[float] = []

    def __call__(self, targets, values):
        self.calls.append(dict(values))
        r = self.a @ _coords(values) - self.y
        if self.quantum:                               # whole "counts" of the log ratio
            r = np.round(r / self.quantum) * self.quantum
        self.costs.append(0.5 * float(r @ r))
        return {t.name: t.report * math.exp(ri) for t, ri in zip(targets, r, strict=True)}


def _values(x) -> dict[str, float]:
    return {n: EFFECTS[n].from_coord(xi) for n, xi in zip(EFF, x, strict=True)}


def test_a_linear_problem_gives_the_least_squares_solution_and_its_covariance():
    """x* = (A^T A)^-1 A^T y; cov = s^2 (A^T A)^-1 with s^2 = |r|^2 / (m - n); the standard
    error of a log-coordinate value is |value| se_x, of a linear one se_x."""
    ev = Linear()
    t0 = time.perf_counter()
    res = fit(TARGETS, effects=EFF, evaluator=ev, progress=False)
    elapsed = time.perf_counter() - t0
    x = np.linalg.lstsq(A, ev.y, rcond=None)[0]
    r = A @ x - ev.y
    s2 = float(r @ r) / (5 - 3)
    se_x = np.sqrt(np.diag(s2 * np.linalg.inv(A.T @ A)))
    want = _values(x)
    assert list(res.values) == list(EFF)
    np.testing.assert_allclose(_coords(res.values), x, atol=1e-6)
    assert want["mode_hz_shoulder"] == pytest.approx(65.0 * math.exp(x[0]), rel=1e-12)
    se = [want["mode_hz_shoulder"] * se_x[0], 0.353 * math.exp(x[1]) * se_x[1], se_x[2]]
    np.testing.assert_allclose([res.standard_errors[n] for n in EFF], se, rtol=1e-4)
    assert res.cost == pytest.approx(0.5 * float(r @ r), rel=1e-6)
    assert res.residuals == pytest.approx(
        {t.name: ri for t, ri in zip(TARGETS, r, strict=True)}, abs=1e-6)
    assert res.ours == pytest.approx({t.name: t.report * math.exp(ri)
                                      for t, ri in zip(TARGETS, r, strict=True)}, rel=1e-6)
    assert ev.calls[-1] == res.values                     # ours: the run at the solution
    assert (res.n_parameters, res.n_targets) == (3, 5)
    assert res.n_evaluations == len(ev.calls)
    assert 0.0 < res.wall_time_s <= elapsed
    assert res.fixed == {} and res.targets == TARGETS
    assert isinstance(res.status, str) and "termination" in res.status
    assert res.table() == residual_table(TARGETS, res.ours)


def test_as_many_targets_as_parameters_use_unit_variance():
    """m = n: the fit is exact (cost 0) and s^2 = 1, so se_x = sqrt(diag (A^T A)^-1)."""
    a = A[:3]
    ev = Linear(a)
    res = fit(TARGETS[:3], effects=EFF, evaluator=ev, progress=False)
    np.testing.assert_allclose(_coords(res.values), np.linalg.solve(a, ev.y), atol=1e-6)
    assert res.cost < 1e-12
    se_x = np.sqrt(np.diag(np.linalg.inv(a.T @ a)))
    np.testing.assert_allclose(res.standard_errors["plant_blend"], se_x[2], rtol=1e-4)
    assert res.standard_errors["mode_hz_shoulder"] == pytest.approx(
        res.values["mode_hz_shoulder"] * se_x[0], rel=1e-4)


def test_fewer_targets_than_parameters_leave_every_mixed_effect_undetermined():
    """Two targets, three effects: the null space of A (2 x 3) is cross(A_0, A_1), which has
    a part in every coordinate, so no effect has a finite standard error."""
    a = A[:2]
    assert np.all(np.abs(np.cross(a[0], a[1])) > 0.1)
    res = fit(TARGETS[:2], effects=EFF, evaluator=Linear(a), progress=False)
    assert res.standard_errors == {n: math.inf for n in EFF}
    assert res.cost < 1e-12


def test_an_effect_no_target_depends_on_has_an_infinite_standard_error():
    """The blend alone moves the targets; the elbow's Coulomb friction moves none (as
    friction against Table I's linear analysis): its error is infinite, not 0, and the
    blend's is that of the one-parameter least squares."""
    a = np.zeros_like(A)
    a[:, 2] = col = A[:, 2]
    ev = Linear(a, col * 0.7 + NOISE)
    res = fit(TARGETS, effects=("plant_blend", "coulomb_elbow"), evaluator=ev, progress=False,
              fixed={"mode_hz_shoulder": 65.0, "mode_part_elbow": -0.353})
    x = float(col @ ev.y) / float(col @ col)
    r = col * x - ev.y
    assert res.values["plant_blend"] == pytest.approx(x, abs=1e-6)
    assert res.standard_errors["plant_blend"] == pytest.approx(
        math.sqrt(float(r @ r) / (5 - 2) / float(col @ col)), rel=1e-4)
    assert res.standard_errors["coulomb_elbow"] == math.inf


def test_no_covariance_gives_infinite_standard_errors(monkeypatch):
    def fail(m):
        raise np.linalg.LinAlgError("Eigenvalues did not converge")
    monkeypatch.setattr(np.linalg, "eigh", fail)
    res = fit(TARGETS, effects=EFF, evaluator=Linear(), progress=False)
    assert res.standard_errors == {n: math.inf for n in EFF}
    assert res.values["plant_blend"] == pytest.approx(
        np.linalg.lstsq(A, A @ X_TRUE + NOISE, rcond=None)[0][2], abs=1e-6)


def test_the_physical_bound_holds_an_optimum_beyond_it():
    """The blend's unconstrained optimum 1.4 lies beyond its bound 1: the fit stops on the
    bound, the others are the least squares with the blend held there."""
    y = A @ np.array([0.3, -0.5, 1.4])
    res = fit(TARGETS, effects=EFF, evaluator=Linear(y=y), progress=False)
    assert res.values["plant_blend"] == pytest.approx(1.0, abs=1e-6)
    rest = np.linalg.lstsq(A[:, :2], y - A[:, 2], rcond=None)[0]
    np.testing.assert_allclose(_coords(res.values)[:2], rest, atol=1e-5)


def test_narrower_bounds_and_the_start_reach_the_solver():
    """bounds=: the frequency's optimum 65 e^0.3 = 87.7 Hz is held at 60 Hz; start=: the first
    run is at the given start, the other effects at theirs; fixed=: every run sees it."""
    ev = Linear()
    res = fit(TARGETS, effects=EFF, evaluator=ev, progress=False,
              bounds={"mode_hz_shoulder": (40.0, 60.0)}, start={"mode_hz_shoulder": 50.0},
              fixed={"ktau_wrist": 1.1})
    assert res.values["mode_hz_shoulder"] == pytest.approx(60.0, rel=1e-6)
    rest = np.linalg.lstsq(A[:, 1:], ev.y - A[:, 0] * math.log(60.0 / 65.0), rcond=None)[0]
    np.testing.assert_allclose(_coords(res.values)[1:], rest, atol=1e-5)
    first = ev.calls[0]
    assert first["mode_hz_shoulder"] == pytest.approx(50.0, rel=1e-12)
    assert first["mode_part_elbow"] == pytest.approx(EFFECTS["mode_part_elbow"].start,
                                                     rel=1e-12)
    assert first["plant_blend"] == 0.5
    assert all(c["ktau_wrist"] == 1.1 for c in ev.calls)
    assert res.fixed == {"ktau_wrist": 1.1} and "ktau_wrist" not in res.values
    # the default start (65 Hz) lies outside the narrower bounds
    with pytest.raises(ValueError, match=r"start of 'mode_hz_shoulder' = 65.0 outside its "
                                         r"bounds \[40.0, 60.0\]"):
        fit(TARGETS, effects=EFF, evaluator=Linear(), progress=False,
            bounds={"mode_hz_shoulder": (40.0, 60.0)})


@pytest.mark.parametrize("v", [25.0, 150.0])
def test_a_start_on_a_physical_bound_is_accepted(v):
    """... and no run, the Jacobian's steps included, leaves the physical bounds (the step
    goes backward at the upper bound)."""
    ev = Linear()
    res = fit(TARGETS, effects=EFF, evaluator=ev, progress=False,
              start={"mode_hz_shoulder": v})
    for n in EFF:
        e = EFFECTS[n]
        assert all(e.low - 1e-12 * abs(e.low) <= c[n] <= e.high + 1e-12 * abs(e.high)
                   for c in ev.calls), n
    assert res.values["mode_hz_shoulder"] == pytest.approx(65.0 * math.exp(
        np.linalg.lstsq(A, A @ X_TRUE + NOISE, rcond=None)[0][0]), rel=1e-5)


@pytest.mark.parametrize("v", [24.9, 150.1, math.nan, math.inf])
def test_a_start_outside_the_bounds_is_named(v):
    with pytest.raises(ValueError, match=rf"start of 'mode_hz_shoulder' = {v!r} outside its "
                                         r"bounds \[25.0, 150.0\]"):
        fit(TARGETS, effects=EFF, evaluator=Linear(), progress=False,
            start={"mode_hz_shoulder": v})


def test_bounds_equal_to_the_physical_range_are_accepted():
    res = fit(TARGETS, effects=EFF, evaluator=Linear(), progress=False,
              bounds={"plant_blend": (0.0, 1.0), "mode_hz_shoulder": (25.0, 150.0)})
    x = np.linalg.lstsq(A, A @ X_TRUE + NOISE, rcond=None)[0]
    assert res.values["plant_blend"] == pytest.approx(x[2], abs=1e-6)


@pytest.mark.parametrize("b", [(0.9, math.inf), (math.nan, 1.0), (-math.inf, 0.5), (0.4, 0.4),
                               (0.6, 0.4)])
def test_non_finite_or_empty_bounds_are_named(b):
    with pytest.raises(ValueError, match=rf"bounds of 'plant_blend' must be finite with low < "
                                         rf"high, got {re.escape(repr(b))}"):
        fit(TARGETS, effects=EFF, evaluator=Linear(), progress=False,
            bounds={"plant_blend": b})


@pytest.mark.parametrize("b", [(-0.01, 1.0), (0.0, 1.01)])
def test_bounds_outside_the_physical_range_name_the_report_page(b):
    with pytest.raises(ValueError, match=rf"bounds of 'plant_blend' {re.escape(repr(b))} leave "
                                         r"the physical range \[0.0, 1.0\] \(Table 2.2; ch. 6 "
                                         r"summary\)"):
        fit(TARGETS, effects=EFF, evaluator=Linear(), progress=False,
            bounds={"plant_blend": b})


def test_bounds_of_an_effect_not_fitted_are_named():
    with pytest.raises(ValueError, match=r"bounds given for 'ktau_wrist', which is not fitted "
                                         r"\(\['mode_hz_shoulder', 'mode_part_elbow', "
                                         r"'plant_blend'\]\)"):
        fit(TARGETS, effects=EFF, evaluator=Linear(), progress=False,
            bounds={"ktau_wrist": (1.0, 1.1)})


def test_no_target_and_unknown_fixed_effects_are_refused():
    with pytest.raises(ValueError, match=r"^fit needs at least one target$"):
        fit([], effects=EFF, evaluator=Linear(), progress=False)
    with pytest.raises(ValueError, match="unknown effect 'ktau_base'"):
        fit(TARGETS, effects=EFF, evaluator=Linear(), progress=False,
            fixed={"ktau_base": 1.0})


def test_max_nfev_stops_the_solver():
    ev = Linear()
    res = fit(TARGETS, effects=EFF, evaluator=ev, progress=False, max_nfev=1)
    assert "maximum number of function evaluations" in res.status
    assert res.n_evaluations == len(ev.calls)
    full = fit(TARGETS, effects=EFF, evaluator=Linear(), progress=False)
    assert res.cost > full.cost


def test_finite_differences_step_over_a_quantised_output():
    """The targets are whole counts: a Jacobian step of 3 % of the coordinate sees the slope
    where a step of 1e-8 sees a flat staircase and the fit would stay at its start."""
    ev = Linear(y=A @ X_TRUE, quantum=0.002)
    res = fit(TARGETS, effects=EFF, evaluator=ev, progress=False)
    np.testing.assert_allclose(_coords(res.values), X_TRUE, atol=0.02)


def test_the_standard_error_is_that_of_the_local_slope():
    """A nonlinear target, log ratio a_t e^x - y_t in the frequency's log coordinate x: the
    standard error is s / |J| with J_t = a_t e^x at the solution, within the 1.5 % of the
    3 % difference step."""
    a = np.array([1.0, 0.7, 1.3, 0.4])
    x_true, noise = 0.3, np.array([0.02, -0.01, -0.015, 0.01])
    y = a * math.exp(x_true) + noise

    def ev(targets, values):
        x = math.log(values["mode_hz_shoulder"] / 65.0)
        return {t.name: t.report * math.exp(a[i] * math.exp(x) - y[i])
                for i, t in enumerate(targets)}

    res = fit(TARGETS[:4], effects=("mode_hz_shoulder",), evaluator=ev, progress=False)
    x = math.log(res.values["mode_hz_shoulder"] / 65.0)
    r = a * math.exp(x) - y
    assert x == pytest.approx(math.log(float(a @ y) / float(a @ a)), abs=1e-5)
    se_x = math.sqrt(float(r @ r) / 3) / (math.exp(x) * math.sqrt(float(a @ a)))
    assert res.standard_errors["mode_hz_shoulder"] == pytest.approx(
        res.values["mode_hz_shoulder"] * se_x, rel=0.03)


_EVAL = re.compile(r"fit: evaluation (\d+), cost (\S+), (\d+) s")
_DONE = re.compile(r"fit: done, (\d+) evaluations, (\d+) s, status (-?\d+)")


def test_progress_prints_each_evaluation_and_the_end_on_stderr(capsys):
    ev = Linear()
    res = fit(TARGETS, effects=EFF, evaluator=ev, progress=True)
    out, err = capsys.readouterr()
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == res.n_evaluations
    for k, (line, cost) in enumerate(zip(lines[:-1], ev.costs, strict=False), start=1):
        m = _EVAL.fullmatch(line)
        assert m, line
        assert int(m[1]) == k and int(m[3]) <= res.wall_time_s + 1
        assert float(m[2]) == pytest.approx(cost, rel=1e-3, abs=1e-12)
    m = _DONE.fullmatch(lines[-1])
    assert m and int(m[1]) == res.n_evaluations and int(m[2]) <= res.wall_time_s + 1


class _Terminal:
    def __init__(self, tty: bool):
        self.tty, self.text, self.flushes = tty, "", 0

    def write(self, s):
        self.text += s

    def flush(self):
        self.flushes += 1

    def isatty(self):
        return self.tty


@pytest.mark.parametrize("tty", [True, False])
def test_progress_by_default_only_on_a_terminal_and_flushed(monkeypatch, tty):
    term = _Terminal(tty)
    monkeypatch.setattr(sys, "stderr", term)
    res = fit(TARGETS, effects=EFF, evaluator=Linear())
    lines = term.text.splitlines()
    assert len(lines) == (res.n_evaluations if tty else 0)
    assert term.flushes >= len(lines)
    if tty:
        assert _DONE.fullmatch(lines[-1])
    term2 = _Terminal(True)
    monkeypatch.setattr(sys, "stderr", term2)
    fit(TARGETS, effects=EFF, evaluator=Linear(), progress=False)
    assert term2.text == ""


def test_residual_table_rows_and_the_ratio_of_a_zero_report():
    t = (Target("a", 200.0, "counts", "e", "a"), Target("b", 0.5, "Hz", "e", "b"),
         Target("c", 0.0, "counts", "e", "c"), Target("d", 0.001, "s", "e", "d"))
    ours = {"a": 300.0, "b": 2.0, "c": 5.0, "d": 0.101}
    rows = residual_table(t, ours)
    assert rows[0] == [pytest.approx(x) for x in ["a", 200.0, 300.0, 1.5, math.log(1.5)]] \
        or rows[0] == ["a", 200.0, 300.0, pytest.approx(1.5), pytest.approx(math.log(1.5))]
    assert rows[1][3] == pytest.approx(4.0) and rows[1][4] == pytest.approx(math.log(4.0))
    assert rows[2][:4] == ["c", 0.0, 5.0, math.inf]
    assert rows[2][4] == pytest.approx(math.log(5.0 / 1e-12))
    assert rows[3][3] == pytest.approx(101.0)
    assert rows[3][4] == pytest.approx(math.log(0.151 / 0.051))


@pytest.mark.parametrize("step", [0.0, -0.03, math.nan, math.inf, "0.03"])
def test_a_bad_difference_step_is_named(step):
    with pytest.raises(ValueError, match=rf"diff_step must be a finite positive step, got "
                                         rf"{re.escape(repr(step))}"):
        fit(TARGETS, effects=EFF, evaluator=Linear(), progress=False, diff_step=step)


def test_the_difference_step_is_absolute_in_each_coordinate():
    """diff_step in a log coordinate (3 % of the value) and times the physical range in a
    linear one (0.03 of the blend's 0..1), from every start, 0 included."""
    ev = Linear()
    fit(TARGETS, effects=EFF, evaluator=ev, progress=False, max_nfev=1)
    x0 = _coords(ev.calls[0])
    steps = sorted(abs(_coords(c) - x0).max() for c in ev.calls[1:4])
    assert steps == pytest.approx([0.03] * 3, rel=1e-9)
    ev = Linear()
    fit(TARGETS, effects=("coulomb_wrist",), evaluator=lambda t, v: ev(
        t, {**v, "mode_hz_shoulder": 65.0, "mode_part_elbow": -0.353, "plant_blend": 0.5}),
        progress=False, max_nfev=1, diff_step=0.1)
    cap = EFFECTS["coulomb_wrist"].high                    # the RK2 cap, 0.148 N m
    assert cap == pytest.approx(0.1477, abs=1e-4)
    assert ev.calls[1]["coulomb_wrist"] - ev.calls[0]["coulomb_wrist"] == pytest.approx(
        0.1 * cap, rel=1e-9)                               # 10 % of 0 .. cap


def _steps(ev, names=EFF):
    """The Jacobian's step of each coordinate from the first run (max_nfev=1)."""
    x0 = _coords(ev.calls[0])
    return [float((_coords(c) - x0)[k]) for k, c in enumerate(ev.calls[1:1 + len(names)])]


@pytest.mark.parametrize(("blend", "step"), [(0.9, 0.03), (0.97, 0.03), (0.99, -0.03),
                                             (0.995, -0.03), (0.0, 0.03)])
def test_the_step_is_forward_unless_it_would_leave_the_upper_bound(blend, step):
    ev = Linear()
    fit(TARGETS, effects=EFF, evaluator=ev, progress=False, max_nfev=1,
        start={"plant_blend": blend})
    assert _steps(ev)[2] == pytest.approx(step, rel=1e-6)


@pytest.mark.parametrize(("blend", "first"), [(1.0, 0.97), (0.0, 0.03), (0.5, 0.5)])
def test_a_start_on_a_bound_is_moved_inside_by_one_step(blend, first):
    """scipy's trust region starts with the size of the start vector: a start on a bound
    (1e-10 inside, scipy's) would leave a one-effect fit there; it is moved in by one step."""
    ev = Linear()
    fit(TARGETS, effects=EFF, evaluator=ev, progress=False, max_nfev=1,
        start={"plant_blend": blend})
    assert ev.calls[0]["plant_blend"] == pytest.approx(first, abs=1e-9)


def test_a_linear_effect_steps_by_its_physical_range(monkeypatch):
    """3 % of high - low for a linear effect whose range does not start at 0."""
    monkeypatch.setitem(EFFECTS, "offset_test", Effect("offset_test", "test", 0.5, -1.0, 3.0,
                                                       "-", "test", log=False))
    seen = []

    def ev(targets, values):
        seen.append(values["offset_test"])
        return {t.name: t.report * math.exp(values["offset_test"] - 1.0) for t in targets}

    res = fit(TARGETS[:2], effects=("offset_test",), evaluator=ev, progress=False, max_nfev=1)
    assert seen[1] - seen[0] == pytest.approx(0.03 * 4.0, rel=1e-9)
    res = fit(TARGETS[:2], effects=("offset_test",), evaluator=ev, progress=False)
    assert res.values["offset_test"] == pytest.approx(1.0, abs=1e-6)


def test_no_target_depending_on_any_effect_leaves_them_all_undetermined():
    ev = Linear(np.zeros_like(A), NOISE)
    res = fit(TARGETS, effects=EFF, evaluator=ev, progress=False)
    assert res.standard_errors == {n: math.inf for n in EFF}
    assert _coords(res.values) == pytest.approx(_coords(ev.calls[0]), abs=0)


def test_a_weakly_determined_effect_keeps_its_large_finite_error():
    """Targets that move by 1e-9 per unit of coordinate: J^T J ~ 1e-18, still of full rank,
    so the errors are s (A^T A)^-1/2 scaled by 1e9, not infinite."""
    a = 1e-9 * A
    res = fit(TARGETS, effects=EFF, evaluator=Linear(a, NOISE), progress=False)
    s2 = 2 * res.cost / (5 - 3)
    se_x = np.sqrt(s2 * np.diag(np.linalg.inv(a.T @ a)))
    assert res.standard_errors["plant_blend"] == pytest.approx(se_x[2], rel=1e-4)
    assert 1e6 < res.standard_errors["plant_blend"] < math.inf


def test_the_jacobian_steps_backward_near_an_upper_bound_with_a_negative_lower_one():
    """The mode frequency's log coordinate: bounds ln(25/65) = -0.955 .. ln(150/65) = 0.836,
    a point 0.01 below the top with a step of 0.03: the forward step would leave the bound,
    the room below (1.78) exceeds the room above, so the difference is taken backward."""
    from scara_drake.calibration.fit import _forward_jacobian

    e = EFFECTS["mode_hz_shoulder"]
    lb, ub = np.array(e.coord_bounds[:1]), np.array(e.coord_bounds[1:])
    assert lb[0] == pytest.approx(math.log(25 / 65)) and ub[0] == pytest.approx(math.log(150 / 65))
    x = ub - 0.01
    seen = []

    def fun(xk):
        seen.append(float(xk[0]))
        return np.array([xk[0] ** 2, 3.0 * xk[0]])

    r0 = fun(x)
    J = _forward_jacobian(fun, x, r0, np.array([0.03]), lb, ub)
    assert seen[1] == pytest.approx(x[0] - 0.03, rel=1e-12) and max(seen) <= ub[0]
    np.testing.assert_allclose(J[:, 0], [2 * x[0] - 0.03, 3.0], rtol=1e-9)
