"""Crossings solved on the exact loop (analysis.margins.refine_crossings): the SCARA's and an
arm's open loops read every crossover, phase crossing and -3 dB point off the loop itself,
not the straight line between two grid points."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from scara_drake.analysis.loops import open_loop
from scara_drake.analysis.margins import (
    closed_loop_bandwidth,
    joint_bandwidth,
    loop_margins,
    refine_crossings,
    unwrapped_phase_deg,
)
from scara_drake.gains import OuterLoopGains
from scara_drake.systems.flexible import FlexibleMode, FlexibleModel


def _resonant(f: np.ndarray) -> np.ndarray:
    """k (1 + s/wz) / s^2 with a lightly damped mode at 40 Hz (zeta 0.01) of participation
    0.8: |L| crosses 1 three times (5 Hz, then twice around the mode)."""
    s = 2j * math.pi * np.asarray(f, dtype=float)
    wn = 2 * math.pi * 40.0
    mode = 1.0 + 0.8 * s * s / (s * s + 2 * 0.01 * wn * s + wn * wn)
    return (2 * math.pi * 5.0) ** 2 * (1 + s / (2 * math.pi * 2.0)) / s ** 2 * mode \
        * np.exp(-s * 1e-3)


def _exact_root(fun, lo: float, hi: float) -> float:
    return math.exp(brentq(lambda x: fun(math.exp(x)), math.log(lo), math.log(hi),
                           xtol=1e-14, rtol=1e-14))


def test_every_crossing_of_a_resonant_loop_is_the_loops_own():
    """On 80 log points the straight lines between points miss the mode's two crossings
    and its phase crossings by degrees / tenths of a dB; solved on the loop, each matches
    brentq on |L| = 1 or angle L = -180 + k 360 (from the grid's bracket) to 1e-9."""
    f = np.geomspace(0.5, 400.0, 80)
    L = _resonant(f)
    grid = loop_margins(L, f)
    m = refine_crossings([grid], f, L[:, None], lambda x: _resonant(x)[:, None])[0]
    assert len(m.crossovers_hz) == len(grid.crossovers_hz) == 3
    mag = 20 * np.log10(np.abs(L))
    phase = unwrapped_phase_deg(L)
    for fc, pm, fg in zip(m.crossovers_hz, m.phase_margins_deg, grid.crossovers_hz,
                          strict=True):
        i = int(np.searchsorted(f, fg)) - 1
        ref = _exact_root(lambda x: 20 * np.log10(abs(_resonant(np.array([x]))[0])),
                          f[i], f[i + 1])
        assert fc == pytest.approx(ref, rel=1e-9)
        ang = phase[i] + math.degrees(np.angle(_resonant(np.array([ref]))[0] / L[i]))
        assert pm == pytest.approx((180 + ang + 180) % 360 - 180, abs=1e-6)
    for fp, gm, fpg in zip(m.phase_crossovers_hz, m.gain_margins_db,
                           grid.phase_crossovers_hz, strict=True):
        i = int(np.searchsorted(f, fpg)) - 1
        level = 180 + 360 * math.floor((phase[i] - 180) / 360 + 0.5)
        if (phase[i] - level) * (phase[i + 1] - level) > 0:
            level = 180 + 360 * math.floor((phase[i + 1] - 180) / 360 + 0.5)
        ang = lambda x, i=i, level=level: phase[i] + math.degrees(  # noqa: E731
            np.angle(_resonant(np.array([x]))[0] / L[i])) - level
        ref = _exact_root(ang, f[i], f[i + 1])
        assert fp == pytest.approx(ref, rel=1e-9)
        assert gm == pytest.approx(-20 * math.log10(abs(_resonant(np.array([ref]))[0])),
                                   abs=1e-9)
    # the grid's reading is visibly off inside the mode (what the refinement is for)
    # (80 points: 0.83 deg, 0.42 % and 0.008 dB)
    assert max(abs(a - b) for a, b in zip(m.phase_margins_deg, grid.phase_margins_deg,
                                          strict=True)) > 0.5
    assert max(abs(a / b - 1) for a, b in zip(m.crossovers_hz, grid.crossovers_hz,
                                              strict=True)) > 2e-3
    assert max(abs(a - b) for a, b in zip(m.gain_margins_db, grid.gain_margins_db,
                                          strict=True)) > 4e-3
    assert mag.size == f.size


def test_the_bandwidth_is_the_loops_minus_3_db_point():
    f = np.geomspace(0.5, 400.0, 60)
    L = _resonant(f)
    m = refine_crossings([loop_margins(L, f)], f, L[:, None],
                         lambda x: _resonant(x)[:, None])[0]

    def t_db(x: float) -> float:
        v = _resonant(np.array([x]))[0]
        return 20 * math.log10(abs(v / (1 + v))) + 10 * math.log10(2)

    i = int(np.flatnonzero(np.abs(L / (1 + L)) < 2 ** -0.5)[0])
    ref = _exact_root(t_db, f[i - 1], f[i])
    assert m.bandwidth_hz == pytest.approx(ref, rel=1e-9)
    assert closed_loop_bandwidth(L, f, _resonant) == pytest.approx(ref, rel=1e-9)
    assert abs(closed_loop_bandwidth(L, f) - ref) > 1e-4 * ref       # the interpolation's
    assert joint_bandwidth(m, L, f) == m.bandwidth_hz


def test_a_loop_without_crossings_and_one_below_minus_3_db_from_the_start():
    f = np.geomspace(1.0, 100.0, 50)
    low = 0.1 / (1 + 2j * math.pi * f)                   # |L| < 1, |T| < -3 dB everywhere
    m0 = loop_margins(low, f)
    m = refine_crossings([m0], f, low[:, None], lambda x: (0.1 / (1 + 2j * math.pi * x))
                         [:, None])[0]
    assert m == m0 and m.crossover_hz is None and m.bandwidth_hz is None
    assert joint_bandwidth(m, low, f) == 1.0                   # the grid's first point


def test_refine_crossings_checks_its_grid():
    f = np.geomspace(1.0, 100.0, 20)
    L = _resonant(f)
    with pytest.raises(ValueError, match=r"L_diag must be \[frequencies, 1 loops\]"):
        refine_crossings([loop_margins(L, f)], f, L, _resonant)
    with pytest.raises(ValueError, match="freqs_hz must be 1-D with 20 entries"):
        refine_crossings([loop_margins(L, f)], f[:-1], L[:, None], _resonant)


def test_the_scara_loops_margins_are_python_controls_on_its_transfer_function():
    """A collocated 60 Hz elbow mode (damping 0.01, participation 0.8) under a slow PD:
    three unity-gain crossings. Every crossover, phase margin and gain margin equals
    python-control's ``stability_margins(returnall=True)`` on the joint's minimal discrete
    transfer function (polynomial roots: no grid) to 1e-6; the grid's interpolation was
    off by up to several degrees there."""
    import control

    fm = FlexibleModel(modes={"elbow": (FlexibleMode(60.0, 0.01, 0.8),)},
                       reference_inertia={"shoulder": 1.0, "elbow": 0.25, "wrist": 0.05})
    la = open_loop([0.3, 1.2, -0.7], outer_loop="pd", gains=OuterLoopGains(wd_hz=(4, 6, 5)),
                   flexible=fm)
    elbow = la.joint("elbow")
    m = elbow.margins
    gm, pm, _sm, wpc, wgc, _wms = control.stability_margins(elbow.to_control(),
                                                            returnall=True)
    keep = wgc / (2 * math.pi) <= la.freqs_hz[-1]
    # python-control's polynomial roots are good to about 3e-6 here; ours put |L| at 1
    # to 1e-12 on the transfer function itself
    assert sorted(m.crossovers_hz) == pytest.approx(sorted(wgc[keep] / (2 * math.pi)),
                                                    rel=1e-5)
    Lc = elbow.to_control()
    for fc in m.crossovers_hz:
        assert abs(complex(Lc(np.exp(2j * math.pi * fc * 1e-3)))) == pytest.approx(1.0,
                                                                                  abs=1e-12)
    order = np.argsort(wgc[keep])
    assert [abs(p) for p in m.phase_margins_deg] == pytest.approx(
        list(np.abs(pm[keep][order])), abs=1e-4)
    keep_p = (wpc > 2 * math.pi * la.freqs_hz[0]) & (wpc / (2 * math.pi) <= la.freqs_hz[-1])
    assert m.phase_crossovers_hz == pytest.approx(
        sorted(wpc[keep_p] / (2 * math.pi)), rel=1e-5)
    order_p = np.argsort(wpc[keep_p])
    assert m.gain_margins_db == pytest.approx(list(20 * np.log10(gm[keep_p][order_p])),
                                              abs=1e-5)
    # the joint's bandwidth is its margins' -3 dB point, solved on the loop
    assert elbow.bandwidth_hz == m.bandwidth_hz
    z = np.exp(2j * math.pi * elbow.bandwidth_hz * 1e-3)
    Lz = complex(Lc(z))
    assert abs(Lz / (1 + Lz)) == pytest.approx(2 ** -0.5, rel=1e-9)


def test_joint_loops_at_other_frequencies_is_the_loops_own_analysis_there():
    """LoopAnalysis.joint_loops_at(f): L's diagonal at any frequencies, equal to a new
    open_loop on that grid (what the report's Nyquist plots refine with)."""
    q = [0.3, 1.2, -0.7]
    la = open_loop(q, outer_loop="observer_corrector")
    f = np.array([3.3, 47.0, 141.5, 420.0])
    again = open_loop(q, outer_loop="observer_corrector", freqs_hz=f)
    np.testing.assert_allclose(la.joint_loops_at(f),
                               np.diagonal(again.L, axis1=1, axis2=2), rtol=1e-12)
    np.testing.assert_allclose(la.joint_loops_at(la.freqs_hz[::97]),
                               np.diagonal(la.L[::97], axis1=1, axis2=2), rtol=1e-12)


def test_a_loop_value_that_is_not_a_number_leaves_the_grids_crossing():
    """``L_at`` non-finite at the search's points (a solve at a pole, a user's loop): every
    crossing keeps the grid's interpolation, what loop_margins read, not NaN (before: NaN
    crossover, phase margin, gain margin and bandwidth), as the sensitivity peak's
    refinement keeps the grid's peak."""
    f = np.geomspace(0.5, 400.0, 80)
    L = _resonant(f)
    grid = loop_margins(L, f)

    def nan_loop(x):
        return np.full((np.size(x), 1), complex(math.nan, math.nan))

    m = refine_crossings([grid], f, L[:, None], nan_loop)[0]
    assert m == grid
    assert closed_loop_bandwidth(L, f, lambda x: nan_loop(x)[:, 0]) == \
        closed_loop_bandwidth(L, f)

    def inf_above_30_hz(x):                    # finite on some brackets, not on others
        out = _resonant(x)[:, None]
        return np.where(np.asarray(x)[:, None] > 30.0, complex(math.inf, 0.0), out)

    ok = refine_crossings([grid], f, L[:, None], lambda x: _resonant(x)[:, None])[0]
    mixed = refine_crossings([grid], f, L[:, None], inf_above_30_hz)[0]
    for got, fine, coarse in zip(mixed.crossovers_hz, ok.crossovers_hz, grid.crossovers_hz,
                                 strict=True):
        assert got == (fine if coarse < 30.0 else coarse)
    assert all(math.isfinite(v) for v in mixed.gain_margins_db + mixed.phase_margins_deg)


def _two_modes(f: np.ndarray) -> np.ndarray:
    """The resonant PD loop with two lightly damped modes (168 Hz, zeta 3.9e-4, 1.573;
    148.61 Hz, zeta 2.9e-3, 0.82): on 120 log points its phase falls by more than 180 deg
    between two points, which the grid's unwrapping reads the wrong way round."""
    s = 2j * math.pi * np.asarray(f, dtype=float)
    out = (2 * math.pi * 5.0) ** 2 * (1 + s / (2 * math.pi * 2.0)) / s ** 2 * np.exp(-s * 3e-4)
    for fm, z, p in ((168.0, 0.00039, 1.573), (148.61, 0.0029, 0.82)):
        wn = 2 * math.pi * fm
        out = out * (1 + p * s * s / (s * s + 2 * z * wn * s + wn * wn))
    return out


def test_a_crossing_the_search_cannot_put_on_its_level_keeps_the_grids_reading():
    """Where the grid's phase jumps by more than 180 deg between points the continuation
    from the segment's left point breaks and the search ends at the jump, 81 deg away from
    -180 (the grid's own reading is wrong there too): that crossing keeps the grid's
    interpolation; every other solved crossing is on its level."""
    f = np.geomspace(0.5, 400.0, 120)
    L = _two_modes(f)
    grid = loop_margins(L, f)
    m = refine_crossings([grid], f, L[:, None], lambda x: _two_modes(x)[:, None])[0]
    kept = 0
    for fp, fg, gm, gg in zip(m.phase_crossovers_hz, grid.phase_crossovers_hz,
                              m.gain_margins_db, grid.gain_margins_db, strict=True):
        ang = math.degrees(np.angle(_two_modes(np.array([fp]))[0]))
        if abs(abs(ang) - 180.0) > 1e-6:
            assert (fp, gm) == (fg, gg)              # the grid's reading, not the jump's
            kept += 1
        else:
            assert gm == pytest.approx(-20 * math.log10(abs(_two_modes(np.array([fp]))[0])),
                                       abs=1e-9)
    assert kept >= 1
    for fc in m.crossovers_hz:
        assert abs(_two_modes(np.array([fc]))[0]) == pytest.approx(1.0, abs=1e-9)


def _delayed(f: np.ndarray) -> np.ndarray:
    """k / s e^(-s 25 ms) with a lightly damped mode at 60 Hz: the delay takes the phase
    through -540 and -900 deg, so phase crossings of several levels and |L| = 1 twice."""
    s = 2j * math.pi * np.asarray(f, dtype=float)
    wn = 2 * math.pi * 60.0
    return 2 * math.pi * 3.0 / s * np.exp(-s * 0.025) * (1 + 1.5 * s * s / (
        s * s + 2 * 0.004 * wn * s + wn * wn))


def test_phase_crossings_of_every_level_are_solved_on_their_level():
    """Levels -180, -540, -900 (the delay's): every solved phase crossing has angle L =
    -180 mod 360 to 1e-9 deg and its gain margin is -20 log |L| there; the grid holds
    crossings of -540 and -900 (the mode's -540 crossing solved 0.4 Hz from the straight
    line's), all moved off the straight line."""
    f = np.geomspace(0.5, 400.0, 150)
    L = _delayed(f)
    grid = loop_margins(L, f)
    m = refine_crossings([grid], f, L[:, None], lambda x: _delayed(x)[:, None])[0]
    phase = unwrapped_phase_deg(L)
    assert phase.min() < -900.0
    for fp, gm in zip(m.phase_crossovers_hz, m.gain_margins_db, strict=True):
        v = _delayed(np.array([fp]))[0]
        assert (math.degrees(np.angle(v)) % 360.0) == pytest.approx(180.0, abs=1e-9)
        assert gm == pytest.approx(-20 * math.log10(abs(v)), abs=1e-9)
    levels = [np.interp(math.log(fp), np.log(f), phase) for fp in grid.phase_crossovers_hz]
    assert sum(abs(lv + 540) < 20 for lv in levels) >= 1
    assert sum(abs(lv + 900) < 20 for lv in levels) >= 1
    assert all(a != b for a, b in zip(m.phase_crossovers_hz, grid.phase_crossovers_hz,
                                      strict=True))


def test_a_negative_first_phase_margin_gives_its_own_delay_margin():
    """An unstable first crossover (PM < 0): the delay margin is PM / (360 f_c) of that
    crossing, solved (negative), not the minimum over the crossings."""
    def Lf(f):
        s = 2j * math.pi * np.asarray(f, dtype=float)
        return (2 * math.pi * 20.0) ** 2 / s ** 2 * np.exp(-s * 0.002)

    f = np.geomspace(1.0, 200.0, 60)
    L = Lf(f)
    m = refine_crossings([loop_margins(L, f)], f, L[:, None], lambda x: Lf(x)[:, None])[0]
    assert m.phase_margin_deg < 0.0
    fc = _exact_root(lambda x: 20 * np.log10(abs(Lf(np.array([x]))[0])), 10.0, 40.0)
    pm = 180.0 + math.degrees(np.angle(Lf(np.array([fc]))[0]))
    pm = (pm + 180.0) % 360.0 - 180.0
    assert m.crossover_hz == pytest.approx(fc, rel=1e-9)
    assert m.delay_margin_s == pytest.approx(pm / (360.0 * fc), rel=1e-8)


def test_crossings_without_a_bandwidth_on_the_grid_keep_it_none():
    """A grid that ends before |T| falls 3 dB (bandwidth None): the crossings are solved,
    the bandwidth stays None, closed_loop_bandwidth says None too."""
    f = np.geomspace(0.5, 13.0, 40)     # crossover 11.7 Hz, -3 dB point 14.0 Hz
    L = _resonant(f)
    grid = loop_margins(L, f)
    assert grid.bandwidth_hz is None and grid.crossover_hz is not None
    m = refine_crossings([grid], f, L[:, None], lambda x: _resonant(x)[:, None])[0]
    assert m.bandwidth_hz is None and m.crossover_hz != grid.crossover_hz
    assert closed_loop_bandwidth(L, f) is None and closed_loop_bandwidth(L, f, _resonant) is None
    assert joint_bandwidth(m, L, f) is None


def test_closed_loop_bandwidth_interpolates_in_log_f_and_db_and_solves_with_the_loop():
    """Without the loop: the straight line in (log f, dB) between the last point above
    1/sqrt 2 and the first below, by hand; with it, the loop's own -3 dB point; a grid whose
    last point is the only one below still has its crossing."""
    f = np.geomspace(0.5, 400.0, 60)
    L = _resonant(f)
    T_db = 20 * np.log10(np.abs(L / (1 + L)))
    k = int(np.flatnonzero(T_db < -10 * math.log10(2))[0])
    t = (-10 * math.log10(2) - T_db[k - 1]) / (T_db[k] - T_db[k - 1])
    by_hand = math.exp(math.log(f[k - 1]) + t * (math.log(f[k]) - math.log(f[k - 1])))
    assert closed_loop_bandwidth(L, f) == pytest.approx(by_hand, rel=1e-12)
    short = f[:k + 1]                                   # exactly one point below
    assert closed_loop_bandwidth(L[:k + 1], short) == pytest.approx(by_hand, rel=1e-12)
    exact = closed_loop_bandwidth(L[:k + 1], short, _resonant)
    assert exact == pytest.approx(closed_loop_bandwidth(L, f, _resonant), rel=1e-12)
    v = _resonant(np.array([exact]))[0]
    assert abs(v / (1 + v)) == pytest.approx(2 ** -0.5, rel=1e-9)


def test_the_search_raises_no_warning_at_a_zero_or_a_nan_of_the_loop():
    """|L| = 0 at a grid point (log of zero) and NaN from L_at (invalid) stay silent, as
    loop_margins does (numpy's warnings as errors)."""
    import warnings

    f = np.geomspace(0.5, 400.0, 80)
    L = _resonant(f)
    L[3] = 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        grid = loop_margins(L, f)
        m = refine_crossings([grid], f, L[:, None],
                             lambda x: np.full((np.size(x), 1), np.nan + 0j))[0]
        assert m.crossovers_hz == grid.crossovers_hz
        # a loop that is no number: the grid's interpolation, exactly
        assert closed_loop_bandwidth(L, f, lambda x: np.full(np.size(x), np.nan + 0j)) \
            == closed_loop_bandwidth(L, f)


def test_open_loop_without_solved_crossings_is_the_grids_reading_with_the_same_peak():
    """solve_crossings=False (tune's search): the crossings, margins and bandwidth are
    loop_margins' interpolation, the sensitivity peak the refined one, the poles the same;
    tune's result is the same as with every crossing solved (it solves its result's)."""
    q = [0.3, 1.2, -0.7]
    full = open_loop(q, outer_loop="pd_lowpass")
    fast = open_loop(q, outer_loop="pd_lowpass", solve_crossings=False)
    assert fast.closed_loop_stable == full.closed_loop_stable
    for jf, js in zip(fast.joints, full.joints, strict=True):
        assert jf.sensitivity_peak_db == js.sensitivity_peak_db
        j = fast.joints.index(jf)
        grid = loop_margins(fast.L[:, j, j], fast.freqs_hz)
        assert jf.margins.crossovers_hz == grid.crossovers_hz
        assert jf.margins.gain_margins_db == grid.gain_margins_db
        assert jf.bandwidth_hz == grid.bandwidth_hz
        assert js.margins.crossovers_hz != grid.crossovers_hz


def _three_in_one(f: np.ndarray) -> np.ndarray:
    """k / s e^(-2 ms s) crossing 0 dB at 10.1 Hz, with a lightly damped mode at 10 Hz
    (zeta 2e-4, participation 0.01) whose antiresonance dips through 0 dB just below it:
    |L| = 1 at 9.37 (down), 9.97 (up) and 10.80 Hz (down), one 19 % segment of a 40-point
    grid from 0.5 to 400 Hz holds all three."""
    s = 2j * math.pi * np.asarray(f, dtype=float)
    wn = 2 * math.pi * 10.0
    return 2 * math.pi * 10.1 / s * (1 + 0.01 * s * s / (s * s + 2e-4 * wn * s + wn * wn)) \
        * np.exp(-s * 2e-3)


def test_three_crossings_in_one_grid_segment_are_all_solved():
    """The grid sees one sign change of |L| - 1 (one crossing, downward); before, the
    solver returned the last of the three (10.80 Hz) as the crossover and its phase margin.
    Now the segment is checked at 8 interior points and each crossing solved in its own
    sub-bracket: the three of a 200 000-point grid, each to 1e-9 of brentq in its dense
    bracket, with their directions; the crossover the first downward one, 9.37 Hz."""
    f = np.geomspace(0.5, 400.0, 40)
    L = _three_in_one(f)
    grid = loop_margins(L, f)
    assert len(grid.crossovers_hz) == 1
    m = refine_crossings([grid], f, L[:, None], lambda x: _three_in_one(x)[:, None])[0]
    fd = np.geomspace(0.5, 400.0, 200_000)
    d = 20 * np.log10(np.abs(_three_in_one(fd)))
    idx = np.flatnonzero((d[:-1] >= 0) != (d[1:] >= 0))
    assert idx.size == 3 and [bool(d[i] > d[i + 1]) for i in idx] == [True, False, True]
    refs = [_exact_root(lambda x: 20 * np.log10(abs(_three_in_one(np.array([x]))[0])),
                        fd[i], fd[i + 1]) for i in idx]
    assert m.crossovers_hz == pytest.approx(refs, rel=1e-9)
    assert m.crossover_hz == pytest.approx(refs[0], rel=1e-9) and 9.3 < refs[0] < 9.4
    pm = 180 + math.degrees(np.angle(_three_in_one(np.array([refs[0]]))[0]))
    assert m.phase_margin_deg == pytest.approx(pm, abs=1e-6)
    assert m.delay_margin_s == pytest.approx(min(
        ((180 + math.degrees(np.angle(_three_in_one(np.array([r]))[0]))) % 360) / (360 * r)
        for r in refs), rel=1e-6)
