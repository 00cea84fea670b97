"""margins.own_loop_model / own_loop_stable / own_loop_verdicts against their definitions
(survivors of the mutation run of 2026-12-24: a plant with feedthrough and delays, the
closed-loop pole on the unit circle, mismatched name lists) and refine_crossings' quiet
numerics (no RuntimeWarning from a loop with an exact zero or -1 on its grid)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from scara_drake.analysis import margins
from scara_drake.lti.model import LinearModel


def _random(n, m, p, seed, **kw):
    """A stable continuous model with feedthrough: random A shifted left of -1."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + 1.0) * np.eye(n)
    return LinearModel(A, rng.normal(size=(n, m)), rng.normal(size=(p, n)),
                       rng.normal(size=(p, m)), **kw)


@pytest.mark.parametrize("j, name", [(0, "shoulder"), (2, "wrist")])
def test_own_loop_is_minus_c_row_times_p_column_with_delays_and_feedthrough(j, name):
    """L_jj(f) = -sum_k C_jk(f) P_kj(f), written out from the two FRFs, for a plant with
    feedthrough D and input / output delays (the library's sampled plants have neither a D
    nor, once discretised, a fractional delay: a defect in either would hide there)."""
    P = _random(4, 3, 3, seed=1, input_delay_s=[1e-3, 0.0, 2.5e-3], output_delay_s=0.0)
    C = _random(2, 3, 3, seed=2, input_delay_s=0.0, output_delay_s=[0.5e-3, 0.0, 1.5e-3])
    f = np.array([0.3, 2.0, 11.0, 40.0])
    want = -np.einsum("fk,fk->f", C.frf(f)[:, j, :], P.frf(f)[:, :, j])
    L = margins.own_loop_model(P, C, j, name)
    np.testing.assert_allclose(L.frf(f)[:, 0, 0], want, rtol=1e-10, atol=1e-12)
    assert (L.input_names, L.output_names) == ((f"u_{name}",), (f"u_{name}_returned",))
    assert np.any(L.D != 0.0)


def _siso(pole: float) -> LinearModel:
    """A discrete loop whose unity-feedback closed loop has the single pole ``pole``:
    L = k / (z - a) closes to z = a - k."""
    a, k = 0.5, 0.5 - pole
    return LinearModel([[a]], [[1.0]], [[k]], [[0.0]], dt=1e-3)


def test_a_closed_loop_pole_on_the_unit_circle_is_not_stable():
    assert margins.own_loop_stable(_siso(0.99))
    assert not margins.own_loop_stable(_siso(1.0))          # on the circle: not stable
    assert not margins.own_loop_stable(_siso(-1.0))
    assert not margins.own_loop_stable(_siso(1.01))
    # a loop with a single state is not one without states: its pole decides
    assert not margins.own_loop_stable(_siso(1.5))


def test_verdicts_need_one_name_per_loop():
    class J:
        def __init__(self, ok):
            self.ok = ok

        def own_loop_stable(self):
            return self.ok

    own, bad = margins.own_loop_verdicts([J(True), J(False)], ("shoulder", "elbow"))
    assert (own, bad) == ([True, False], ("elbow",))
    with pytest.raises(ValueError):
        margins.own_loop_verdicts([J(True), J(False)], ("shoulder",))
    with pytest.raises(ValueError):
        margins.own_loop_verdicts([J(False)], ("shoulder", "elbow"))


def test_refine_crossings_is_quiet_on_a_loop_through_zero_and_minus_one():
    """An integrator loop whose grid holds an exact 0 (log of 0) and an exact -1 (|1 + L| =
    0 in the closed loop's magnitude): the crossings are solved with no RuntimeWarning
    reaching the user (the library silences its own divisions by zero) and the exact loop
    is never asked for a non-finite frequency (before: NaN from the chord of a bracket
    whose ends were both at -inf dB)."""
    f = np.geomspace(0.5, 50.0, 60)

    def L_at(fq):
        fq = np.atleast_1d(fq)
        assert np.all(np.isfinite(fq)), fq
        return (5.0 / (1j * fq) * np.exp(-1j * 2 * np.pi * fq * 4e-3)).reshape(-1, 1)

    L = L_at(f)[:, 0].copy()
    L[3] = 0.0
    L[40] = -1.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = margins.loop_margins(L, f)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        got = margins.refine_crossings([m], f, L[:, None], L_at)
    # the true crossover (|L| = 5 / f = 1) solved on the exact loop; the grid's spurious
    # pair around its exact 0 (0.58 Hz), which the exact loop does not confirm, keeps the
    # grid's reading as the documented fallback
    assert min(got[0].crossovers_hz, key=lambda x: abs(x - 5.0)) == pytest.approx(5.0,
                                                                                  rel=1e-9)
    assert got[0].crossovers_hz[0] == pytest.approx(m.crossovers_hz[0], rel=1e-12)


# ------------------------------------------------------------------ the bracketing solver
class _Counted:
    """g(x) = fn(x), counting calls and refusing a non-finite argument."""

    def __init__(self, fn):
        self.fn, self.calls = fn, 0

    def __call__(self, x):
        assert np.all(np.isfinite(x)), x
        self.calls += 1
        return self.fn(np.asarray(x, dtype=float))


def test_illinois_keeps_an_end_that_is_already_a_root_without_calling_g():
    g = _Counted(lambda x: x - 0.3)
    x = margins._illinois([0.3, 0.0], [1.0, 0.7], [0.0, -0.3], [0.7, 0.0], g)
    assert x.tolist() == [0.3, 0.7] and g.calls == 0


def test_illinois_solves_a_linear_bracket_in_one_chord():
    g = _Counted(lambda x: 2.0 * (x - 0.3))
    x = margins._illinois([0.0], [1.0], [-0.6], [1.4], g)
    assert x[0] == pytest.approx(0.3, abs=1e-15) and g.calls == 1


def test_illinois_bisects_a_bracket_with_an_infinite_end():
    """An end at -inf (a loop value of exactly 0 read in dB): bisection until the chord is
    finite, then false position; the root to the solver's tolerance, g never asked for a
    non-finite point, every iterate inside the bracket."""
    seen = []

    def fn(x):
        seen.extend(x.tolist())
        return np.tanh(4.0 * (x - 0.3))

    g = _Counted(fn)
    x = margins._illinois([0.0], [1.0], [-np.inf], [np.tanh(2.8)], g)
    assert abs(np.tanh(4.0 * (x[0] - 0.3))) <= margins._ROOT_GTOL
    assert seen[0] == 0.5 and all(0.0 <= s <= 1.0 for s in seen)
    y = margins._illinois([1.0], [0.0], [np.tanh(2.8)], [-np.inf], _Counted(fn))  # reversed
    assert y[0] == pytest.approx(0.3, abs=1e-10)


def test_illinois_stops_on_the_bracket_width_at_a_jump():
    """A sign change without a root (a jump at 0.3): |g| never falls below the tolerance,
    the bracket's width stops the search well before the step limit, at the jump."""
    g = _Counted(lambda x: np.where(x < 0.3, -1.0, 1.0))
    x = margins._illinois([0.0], [1.0], [-1.0], [1.0], g)
    assert x[0] == pytest.approx(0.3, abs=2e-12)
    assert g.calls < margins._ROOT_STEPS


def test_illinois_solves_every_bracket_in_each_call():
    """Brackets are solved together: one g call per step for all of them, each root to the
    tolerance, including a bracket finished at the start (gb = 0) kept at its end."""
    roots = np.array([0.2, 0.45, 0.8])

    def fn(x):
        return np.sin(3.0 * (x - roots[: x.size])) if x.size == 3 else None

    g = _Counted(fn)
    a, b = np.array([0.0, 0.4, 0.5]), np.array([0.5, 0.6, 0.8])
    x = margins._illinois(a, b, fn(a), np.where(b == 0.8, 0.0, fn(b)), g)
    np.testing.assert_allclose(x, roots, atol=1e-10)
    assert g.calls <= 12


# ------------------------------------------------------- the delay margin over crossings
def test_delay_margin_is_the_smallest_delay_over_every_crossing():
    """A delay tau rotates the loop's phase at a crossing f by 360 f tau degrees: the loop
    becomes unstable at the smallest tau > 0 that uses up a crossing's margin pm (mod 360,
    a negative margin 360 + pm away), tau = (pm mod 360) / (360 f), over every crossing, the
    first downward crossing's own among them."""
    s = margins._crossing_summary([(2.0, 0.5, True), (10.0, 0.4, False)], [])
    assert s["phase_margin_deg"] == 0.5 and s["crossover_hz"] == 2.0
    assert s["delay_margin_s"] == pytest.approx(0.4 / 3600.0, rel=1e-12)   # the later one
    s = margins._crossing_summary([(2.0, 30.0, True), (100.0, -20.0, False)], [])
    assert s["delay_margin_s"] == pytest.approx(340.0 / 36000.0, rel=1e-12)
    s = margins._crossing_summary([(2.0, 30.0, True), (5.0, -20.0, False)], [])
    assert s["delay_margin_s"] == pytest.approx(30.0 / 720.0, rel=1e-12)   # its own smaller
    # a loop unstable at its crossover (negative first margin): the delay margin is that
    # negative number's delay, not a minimum over the others
    s = margins._crossing_summary([(2.0, -10.0, True), (5.0, 40.0, False)], [])
    assert s["delay_margin_s"] == pytest.approx(-10.0 / 720.0, rel=1e-12)


def test_a_joint_loops_signals_are_named_as_the_plants_input():
    """The decoupled loop's joint is broken at its command u_<joint>; App. J's decentralized
    one at its torque, tau_<joint>, as LoopAnalysis.plant names it (review 25: both read
    u_<joint>)."""
    from scara_drake.analysis import CONFIGURATIONS, open_loop

    for outer_loop, prefix in (("pd", "u"), ("decentralized", "tau")):
        la = open_loop(CONFIGURATIONS["extended"], outer_loop=outer_loop)
        for j, jl in enumerate(la.joints):
            L = jl.to_control()
            assert la.plant.input_names[j] == f"{prefix}_{jl.joint}"
            assert (L.input_labels, L.output_labels) == (
                [f"{prefix}_{jl.joint}"], [f"{prefix}_{jl.joint}_returned"])
