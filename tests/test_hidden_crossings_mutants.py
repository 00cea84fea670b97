"""Survivor tests of analysis/hidden_crossings.py's mutation run (docs/mutation.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake.analysis.hidden_crossings import _db, _extremum, hidden_pairs

X0 = np.geomspace(1.0, 100.0, 17)          # the first stage's points on [1, 100] Hz
S = math.log(100.0) / 16 / 8                # the second stage's log step (2 steps / 16)


def _recording(g, column=False):
    """L_at of |L| = 10^(g(ln f) / 20), phase 0; records the frequencies it is asked for."""
    calls = []

    def L_at(x):
        x = np.asarray(x, dtype=float)
        calls.append(x.copy())
        v = (10.0 ** (g(np.log(x)) / 20.0)).astype(complex)
        return v.reshape(-1, 1) if column else v
    return L_at, calls


def test_db_is_20_log10_of_the_magnitude():
    assert _db(np.array([10.0, 0.1j, -1000.0])) == pytest.approx([20.0, -20.0, 60.0], abs=1e-12)


@pytest.mark.parametrize("column", [False, True])
def test_a_parabola_in_log_f_is_found_at_its_vertex_after_two_17_point_stages(column):
    """dB = 3 - 2 (ln f - ln 7.3)^2: its maximum 3 dB at 7.3 Hz exactly (the vertex of the
    parabola through the second stage's best three is exact for a parabola in ln f). The
    first stage: 17 points on [1, 100]; the nearest, 10^(7/8) Hz (index 7), and its
    neighbours bracket the second: 17 points on [10^(6/8), 10^(8/8)]; then the vertex. An
    L_at that answers a column (n, 1) is read the same."""
    u0 = math.log(7.3)
    L_at, calls = _recording(lambda u: 3.0 - 2.0 * (u - u0) ** 2, column)
    fx, Lx, phx, yx = _extremum(1.0, 100.0, complex(L_at(np.array([1.0])).ravel()[0]), 0.0,
                                0.0, 0, 1.0, L_at)
    calls = calls[1:]
    assert [c.size for c in calls] == [17, 17, 1]
    assert calls[0] == pytest.approx(X0, rel=1e-15)
    assert calls[1] == pytest.approx(np.geomspace(X0[6], X0[8], 17), rel=1e-15)
    assert fx == pytest.approx(7.3, rel=1e-9)
    assert yx == pytest.approx(3.0, abs=1e-9)
    assert Lx == pytest.approx(10 ** (3 / 20), rel=1e-9)
    assert phx == 0.0


def test_a_maximum_at_the_lower_end_stays_there_without_a_vertex():
    """dB = -ln f on [1, 100]: the maximum is the first point (0 dB at 1 Hz); the second stage
    searches [X0[0], X0[1]], finds it again there, and no vertex is tried (no inner best)."""
    L_at, calls = _recording(lambda u: -u)
    best = _extremum(1.0, 100.0, 1.0 + 0j, 0.0, 0.0, 0, 1.0, L_at)
    assert [c.size for c in calls] == [17, 17]
    assert calls[1] == pytest.approx(np.geomspace(X0[0], X0[1], 17), rel=1e-15)
    assert best[0] == 1.0 and best[3] == pytest.approx(0.0, abs=1e-12)


def test_a_maximum_at_the_upper_end_stays_there_without_a_vertex():
    """dB = ln f on [1, 100]: the maximum is the last point; the second stage searches
    [X0[15], X0[16]] and tries no vertex."""
    L_at, calls = _recording(lambda u: u)
    best = _extremum(1.0, 100.0, 1.0 + 0j, 0.0, 0.0, 0, 1.0, L_at)
    assert [c.size for c in calls] == [17, 17]
    assert calls[1] == pytest.approx(np.geomspace(X0[15], X0[16], 17), rel=1e-15)
    assert best[0] == pytest.approx(100.0, rel=1e-15)
    assert best[3] == pytest.approx(math.log(100.0), rel=1e-12)


@pytest.mark.parametrize("index", [1, 15])
def test_a_vertex_is_tried_next_to_either_end_of_the_second_stage(index):
    """A skewed peak (200 times steeper on one side) 0.3 steps beyond the second stage's point
    1 (or 15), on its shallow side: the first stage's best is X0[7] (index 7), the second
    stage's best its point 1 (15), an inner point: the vertex is tried (a third call)."""
    u_lo = math.log(X0[6])
    us = u_lo + (index - 0.3 if index == 1 else index + 0.3) * S
    steep = -1.0 if index == 1 else 1.0

    def g(u):
        d = u - us
        return -np.where(steep * d > 0, 200.0, 1.0) * d * d
    L_at, calls = _recording(g)
    _extremum(1.0, 100.0, complex(L_at(np.array([1.0]))[0]), 0.0, 0.0, 0, 1.0, L_at)
    calls = calls[1:]
    assert int(np.argmax(g(np.log(calls[0])))) == 7
    assert int(np.argmax(g(np.log(calls[1])))) == index
    assert [c.size for c in calls] == [17, 17, 1]


def test_a_vertex_worse_than_the_best_point_is_not_taken():
    """The parabola of the first test with a 40 dB notch 1e-7 wide at its vertex: the vertex
    lands in the notch (37 dB below), so the best second-stage point is kept."""
    u0 = math.log(7.3)

    def g(u):
        return 3.0 - 2.0 * (u - u0) ** 2 - 40.0 * np.exp(-((u - u0) / 1e-7) ** 2)
    L_at, calls = _recording(g)
    fx, _Lx, _phx, yx = _extremum(1.0, 100.0, complex(L_at(np.array([1.0]))[0]), 0.0, 0.0,
                                  0, 1.0, L_at)
    stage = calls[2]
    assert np.min(np.abs(np.log(stage) - u0)) > 1e-4         # no grid point in the notch
    k = int(np.argmin(np.abs(np.log(stage) - u0)))
    assert fx == stage[k]
    assert yx == pytest.approx(3.0 - 2.0 * (math.log(stage[k]) - u0) ** 2, abs=1e-12)
    assert calls[3].size == 1 and 2.9 < yx < 3.0


@pytest.mark.filterwarnings("error")
def test_a_zero_of_the_loop_in_the_search_ends_it_without_a_warning():
    """L = (f - X0[4]) / X0[4] is exactly 0 at the first stage's point 4 (-inf dB): no
    extremum (value -inf, the lower end returned), and no divide-by-zero warning."""
    z = X0[4]

    def L_at(x):
        return ((np.asarray(x, dtype=float) - z) / z).astype(complex)
    best = _extremum(1.0, 100.0, complex((1.0 - z) / z), 180.0, 180.0, 0, 1.0, L_at)
    assert best == (1.0, complex((1.0 - z) / z), 180.0, -math.inf)


@pytest.mark.filterwarnings("error")
def test_a_vertex_where_the_loop_is_zero_is_dropped_without_a_warning():
    """The parabola of the first test, its L_at 0 at the vertex alone: the vertex's -inf dB
    is not finite, the best second-stage point is kept, and no warning."""
    u0 = math.log(7.3)

    def L_at(x):
        x = np.asarray(x, dtype=float)
        v = (10.0 ** ((3.0 - 2.0 * (np.log(x) - u0) ** 2) / 20.0)).astype(complex)
        return np.zeros(1, complex) if x.size == 1 else v
    fx, _Lx, _phx, yx = _extremum(1.0, 100.0, 10 ** ((3 - 2 * u0 ** 2) / 20) + 0j, 0.0, 0.0, 0,
                                  1.0, L_at)
    assert math.isfinite(yx) and 2.9 < yx < 3.0 and fx != pytest.approx(7.3, rel=1e-9)


@pytest.mark.parametrize("ph_end", [180.0, 180.5, -180.0])
def test_a_phase_search_whose_grid_end_is_180_deg_or_more_off_is_not_made(ph_end):
    """Phase 0 everywhere (L = 0.5): the continued phase ends at 0, the grid says ph_end at
    hi: 180 deg or more apart, the grid is on another turn: no search (value -inf)."""
    def L_at(x):
        return np.full(np.size(x), 0.5 + 0j)
    assert _extremum(1.0, 100.0, 0.5 + 0j, 0.0, ph_end, 1, 1.0, L_at) == \
        (1.0, 0.5 + 0j, 0.0, -math.inf)
    # within 180 deg (the grid's phase): the search is made and finds phase 0
    assert _extremum(1.0, 100.0, 0.5 + 0j, 0.0, 179.0, 1, 1.0, L_at)[3] == 0.0


def test_the_phase_check_compares_the_last_point_of_the_first_stage():
    """A 4 ms delay on [1, 100] Hz: phase -1.44 f deg, -144 deg at 100 Hz (36 deg over the
    last step). The grid's phase 170 deg below that at hi is within 180 deg of the continued
    phase's last point (not of its second or second-to-last): the search (of the phase
    minimum, sign -1) runs and ends at 100 Hz, -144 deg."""
    def L_at(x):
        return np.exp(-2j * math.pi * np.asarray(x, dtype=float) * 0.004)
    fx, _Lx, phx, yx = _extremum(1.0, 100.0, complex(L_at(np.array([1.0]))[0]), -1.44,
                                 -144.0 - 170.0, 1, -1.0, L_at)
    assert fx == pytest.approx(100.0, rel=1e-15)
    assert phx == pytest.approx(-144.0, abs=1e-9)
    assert yx == pytest.approx(144.0, abs=1e-9)


def test_a_resonance_peak_between_two_grid_points_gives_its_two_rows():
    """0.05 wn^2 / (s^2 + 2 zeta wn s + wn^2), 104 Hz, zeta 0.005, on 61 log points over
    [1, 1000] Hz: the peak, 0.05 / (2 zeta sqrt(1 - zeta^2)) (+13.98 dB) at
    104 sqrt(1 - 2 zeta^2) Hz, lies between grid points below 0 dB: one upward and one
    downward bracket on the 0 dB level, in margins._Brackets' row format."""
    wn, zeta = 2 * math.pi * 104.0, 0.005

    def L_at(x):
        s = 2j * math.pi * np.asarray(x, dtype=float)
        return 0.05 * wn ** 2 / (s * s + 2 * zeta * wn * s + wn * wn)
    f = np.geomspace(1.0, 1000.0, 61)
    L = L_at(f)
    mag = 20 * np.log10(np.abs(L))
    phase = np.degrees(np.unwrap(np.angle(L)))
    k = int(np.argmax(mag))
    assert mag[k] < 0.0
    rows = hidden_pairs(3, f, L, mag, phase, L_at)
    assert len(rows) == 2
    peak_db = 20 * math.log10(0.05 / (2 * zeta * math.sqrt(1 - zeta ** 2)))
    f_peak = 104.0 * math.sqrt(1 - 2 * zeta ** 2)
    up, down = rows
    assert up[:4] == (3, 0, 0.0, False) and down[:4] == (3, 0, 0.0, True)
    assert up[4] == math.log(f[k - 1]) and down[5] == math.log(f[k + 1])
    assert up[5] == down[4] == pytest.approx(math.log(f_peak), abs=5e-5)
    assert up[6] == mag[k - 1] and down[7] == mag[k + 1]
    assert up[7] == down[6] == pytest.approx(peak_db, abs=1e-4)
    assert up[8] == L[k - 1] and up[9] == phase[k - 1]
    assert abs(down[8]) == pytest.approx(0.05 / (2 * zeta * math.sqrt(1 - zeta ** 2)), rel=1e-5)
    assert up[10] == down[10] == 0.5
    assert up[11] == mag[k - 1] and down[12] == mag[k + 1]
    assert up[12] == down[11] == pytest.approx(peak_db, abs=1e-4)
    assert up[12] == 20 * math.log10(abs(down[8]))
    assert up[13] == down[9] == pytest.approx(
        -math.degrees(math.atan2(math.sqrt(1 - 2 * zeta ** 2), zeta)), abs=0.5)
    assert down[13] == phase[k + 1]


def _phase_bump(theta_peak, grid_value, sign):
    """L = (0.1 / f) e^{j theta}, theta = theta_peak - sign c (ln f - u0)^2 deg, u0 0.4 of
    the way from grid point 30 to 31 of 61 log points on [1, 1000] Hz, c such that
    theta(f[30]) = grid_value."""
    f = np.geomspace(1.0, 1000.0, 61)
    u = np.log(f)
    u0 = u[30] + 0.4 * (u[31] - u[30])
    c = sign * (theta_peak - grid_value) / (u[30] - u0) ** 2

    def theta(x):
        return theta_peak - sign * c * (np.log(np.asarray(x, dtype=float)) - u0) ** 2

    def L_at(x):
        return 0.1 / np.asarray(x, dtype=float) * np.exp(1j * np.radians(theta(x)))
    return f, L_at(f), -20 * np.log10(f) - 20.0, theta(f), L_at, u0


def test_a_phase_maximum_above_minus_180_between_grid_points_gives_its_two_rows():
    """theta peaks at -175 deg between grid points read at -180.5 deg and below: the phase
    crosses -180 twice inside one segment pair; vx = 5 deg above the level, exactly (the
    vertex of a parabola in ln f)."""
    f, L, mag, phase, L_at, u0 = _phase_bump(-175.0, -180.5, 1.0)
    rows = hidden_pairs(0, f, L, mag, phase, L_at)
    assert len(rows) == 2
    up, down = rows
    assert up[:4] == (0, 1, -180.0, False) and down[:4] == (0, 1, -180.0, True)
    assert up[4] == math.log(f[29]) and down[5] == math.log(f[31])
    assert up[5] == down[4] == pytest.approx(u0, abs=1e-9)
    assert up[6] == phase[29] + 180.0 and down[7] == phase[31] + 180.0
    assert up[7] == down[6] == pytest.approx(5.0, abs=1e-7)
    assert up[8] == L[29] and up[9] == phase[29] and down[13] == phase[31]
    assert up[11] == mag[29] and down[12] == mag[31]
    assert up[12] == down[11] == pytest.approx(-20 * u0 / math.log(10) - 20.0, abs=1e-7)
    assert up[13] == down[9] == pytest.approx(-175.0, abs=1e-7)


def test_a_phase_maximum_whose_grid_point_is_above_the_level_has_the_next_level_up():
    """The grid point at -179.5 deg is already above -180: the next level is +180, which the
    -175 deg peak does not reach: no hidden pair."""
    f, L, mag, phase, L_at, _u0 = _phase_bump(-175.0, -179.5, 1.0)
    assert hidden_pairs(0, f, L, mag, phase, L_at) == []


def test_a_phase_minimum_below_minus_180_between_grid_points_gives_its_two_rows():
    """theta dips to -185 deg between grid points read at -179.5 deg and above: the level
    below -179.5 is -180 (floor), crossed twice; vx = -5 deg."""
    f, L, mag, phase, L_at, u0 = _phase_bump(-185.0, -179.5, -1.0)
    rows = hidden_pairs(0, f, L, mag, phase, L_at)
    assert len(rows) == 2
    up, down = rows
    assert up[:4] == (0, 1, -180.0, True) and down[:4] == (0, 1, -180.0, False)
    assert up[7] == pytest.approx(-5.0, abs=1e-7)
    assert up[5] == pytest.approx(u0, abs=1e-9)


def _resonance(f):
    wn, zeta = 2 * math.pi * 104.0, 0.005
    s = 2j * math.pi * np.asarray(f, dtype=float)
    return 0.05 * wn ** 2 / (s * s + 2 * zeta * wn * s + wn * wn)


def _grid(f):
    f = np.asarray(f, dtype=float)
    L = _resonance(f)
    return f, L, 20 * np.log10(np.abs(L)), np.degrees(np.unwrap(np.angle(L)))


def test_the_grids_first_and_last_inner_points_are_searched():
    """The 61-point grid's three points around the 104 Hz peak alone (its only inner point
    is both the first and the last): the same two rows as on the whole grid."""
    f, L, mag, phase = _grid(np.geomspace(1.0, 1000.0, 61))
    k = int(np.argmax(mag))
    whole = hidden_pairs(0, f, L, mag, phase, _resonance)
    three = hidden_pairs(0, *(a[k - 1:k + 2] for a in (f, L, mag, phase)), _resonance)
    assert len(three) == 2
    for a, b in zip(three, whole, strict=True):
        assert a[:5] == b[:5] and a[6:12] == b[6:12] and a[13] == b[13]
        assert a[5] == pytest.approx(b[5], abs=1e-12)


def test_a_grid_point_above_0_db_is_no_hidden_candidate():
    """At 101.5 Hz the resonance reads between 0 and 1 dB: the grid itself has both
    crossings (margins' rows), so no hidden pair is searched."""
    f, L, mag, phase = _grid([50.0, 101.5, 112.0])
    assert 0.0 < mag[1] < 1.0
    assert hidden_pairs(0, f, L, mag, phase, _resonance) == []


def test_a_phase_minimum_whose_grid_point_is_below_the_level_has_the_next_level_down():
    """The grid point at -180.5 deg is already below -180: the next level down is -540,
    which the -185 deg dip does not reach: no hidden pair."""
    f, L, mag, phase, L_at, _u0 = _phase_bump(-185.0, -180.5, -1.0)
    assert hidden_pairs(0, f, L, mag, phase, L_at) == []


def test_the_phase_search_checks_its_end_against_the_grid_at_the_upper_neighbour():
    """A steep phase bump (grid -200 deg at point 30, -481 deg at 29, -231 at 31; peak -175):
    the continued phase ends within 180 deg of the grid's phase at the upper neighbour
    (point 31; the lower one is 250 deg from it): the pair is found, vx = 5 deg."""
    f, L, mag, phase, L_at, u0 = _phase_bump(-175.0, -200.0, 1.0)
    assert phase[29] == pytest.approx(-175.0 - 25.0 * 1.4 ** 2 / 0.4 ** 2, abs=1e-9)
    rows = hidden_pairs(0, f, L, mag, phase, L_at)
    assert len(rows) == 2
    assert rows[0][2] == -180.0 and rows[0][7] == pytest.approx(5.0, abs=1e-7)
    assert rows[0][5] == pytest.approx(u0, abs=1e-9)


def test_a_plateau_of_two_equal_grid_maxima_gives_its_hidden_pair_once():
    """The 104 Hz resonance on [50, 100, 108.2, 150] Hz with the dB of the third point set to
    the second's (an exact tie around the hidden peak): one pair of crossings, not two."""
    f, L, mag, phase = _grid([50.0, 100.0, 108.2, 150.0])
    mag[2] = mag[1]
    rows = hidden_pairs(0, f, L, mag, phase, _resonance)
    assert len(rows) == 2
    assert rows[0][5] == rows[1][4]                      # one extremum, both brackets' end
    # the bracket's inner end: the search's best point near the peak (two 17-point stages
    # and a parabola: within 0.1 %; any point above 0 dB splits the pair)
    assert math.exp(rows[0][5]) == pytest.approx(104.0 * math.sqrt(1 - 2 * 0.005 ** 2),
                                                 rel=1e-3)


def test_a_plateau_whose_peak_lies_beyond_its_second_point_is_found_once():
    """The tie on [50, 95, 100, 150] Hz (the 100 Hz point's dB set to the 95 Hz one's): the
    first point's window (50-100 Hz) holds no peak, the second's (95-150 Hz) the 104 Hz one;
    the de-duplication keeps that pair."""
    f, L, mag, phase = _grid([50.0, 95.0, 100.0, 150.0])
    mag[2] = mag[1]
    rows = hidden_pairs(0, f, L, mag, phase, _resonance)
    assert len(rows) == 2
    # the bracket's inner end: the search's best point near the peak (two 17-point stages
    # and a parabola: within 0.1 %; any point above 0 dB splits the pair)
    assert math.exp(rows[0][5]) == pytest.approx(104.0 * math.sqrt(1 - 2 * 0.005 ** 2),
                                                 rel=1e-3)


def _resonances(*fn_hz, scale=1.0, gains=None):
    """A sum of the 104 Hz resonance's shape at the frequencies ``fn_hz`` (each +14 dB at
    its peak with its gain 0.05, zeta 0.005) as an exact loop L_at; ``scale`` multiplies
    the frequency axis (1e-3: the resonances at fn_hz / 1000)."""
    gains = [0.05] * len(fn_hz) if gains is None else gains

    def L_at(f):
        s = 2j * math.pi * np.asarray(f, dtype=float) / scale
        return sum(g * (2 * math.pi * fn) ** 2
                   / (s * s + 2 * 0.005 * 2 * math.pi * fn * s + (2 * math.pi * fn) ** 2)
                   for fn, g in zip(fn_hz, gains, strict=True))
    return L_at


def _on(f, L_at, mag):
    f = np.asarray(f, dtype=float)
    L = np.asarray(L_at(f))
    return f, L, np.asarray(mag, dtype=float), np.degrees(np.unwrap(np.angle(L)))


def _peaks(rows):
    return [math.exp(r[5]) for r in rows[::2]]


def test_two_hidden_peaks_in_neighbouring_segments_are_two_pairs():
    """Grid maxima at 90 and 114 Hz (grid dB set by hand below 0 dB), the loop's peaks at
    104 and 111 Hz, 0.065 in ln f apart, more than half of the second window's smaller
    segment (0.026): two pairs, not one taken for the other's duplicate."""
    L_at = _resonances(104.0, 111.0)
    f, L, mag, ph = _on([50.0, 90.0, 108.2, 114.0, 150.0], L_at, [-30, -5, -20, -5, -30])
    rows = [r for r in hidden_pairs(0, f, L, mag, ph, L_at) if r[1] == 0]
    assert len(rows) == 4
    assert _peaks(rows) == [pytest.approx(104.0, rel=2e-3), pytest.approx(111.0, rel=2e-3)]


def test_a_plateau_below_1_hz_gives_its_pair_once():
    """The plateau of the 104 Hz test scaled to 0.104 Hz (ln f below zero)."""
    L_at = _resonances(104.0, scale=1e-3)
    f = np.array([0.05, 0.1, 0.1082, 0.15])
    L = np.asarray(L_at(f))
    mag = 20 * np.log10(np.abs(L))
    mag[2] = mag[1]
    rows = hidden_pairs(0, f, L, mag, np.degrees(np.unwrap(np.angle(L))), L_at)
    assert len(rows) == 2
    assert _peaks(rows) == [pytest.approx(0.104, rel=2e-3)]


def test_a_plateau_then_another_hidden_peak_gives_both_pairs():
    """The 104 Hz plateau, then a grid maximum at 190 Hz over the loop's 200 Hz peak: the
    duplicate is skipped and the search goes on."""
    L_at = _resonances(104.0, 200.0)
    f, L, mag, ph = _on([50.0, 100.0, 108.2, 150.0, 190.0, 230.0], L_at,
                        [-30, -4, -4, -30, -6, -30])
    rows = [r for r in hidden_pairs(0, f, L, mag, ph, L_at) if r[1] == 0]
    assert len(rows) == 4
    assert _peaks(rows) == [pytest.approx(104.0, rel=2e-3), pytest.approx(200.0, rel=2e-3)]


def test_a_grid_maximum_is_judged_against_its_own_neighbours():
    """100 Hz is a grid maximum (-5 dB between -20 and -10) though 80 Hz, two points to
    its left, is higher (-2 dB): its window holds the 104 Hz peak."""
    L_at = _resonances(104.0)
    f, L, mag, ph = _on([50.0, 80.0, 95.0, 100.0, 108.2, 150.0], L_at,
                        [-30, -2, -20, -5, -10, -30])
    rows = [r for r in hidden_pairs(0, f, L, mag, ph, L_at) if r[1] == 0]
    assert len(rows) == 2 and _peaks(rows) == [pytest.approx(104.0, rel=2e-3)]


def test_the_grids_first_point_is_no_candidate():
    """The first grid point above its right neighbour and the grid's last point: it has no
    left neighbour, so it is not searched (taken with the last point as its left one, its
    window would span 60-150 Hz and find the loop's 140 Hz peak, hidden from the grid's
    maximum at 100 Hz, whose window finds the 104 Hz one)."""
    L_at = _resonances(104.0, 140.0, gains=[0.05, 0.1])
    f, L, mag, ph = _on([50.0, 60.0, 100.0, 108.2, 150.0], L_at, [-3, -10, -4, -6, -30])
    rows = [r for r in hidden_pairs(0, f, L, mag, ph, L_at) if r[1] == 0]
    assert len(rows) == 2 and _peaks(rows) == [pytest.approx(104.0, rel=2e-3)]


def test_a_search_that_gives_up_leaves_the_others_of_its_call_searching():
    """The searches of one loop share each stage's evaluation: one whose loop is not finite
    in its window (below 60 Hz here) gives up alone; the next one still finds the 104 Hz
    peak (+14 dB)."""
    from scara_drake.analysis.hidden_crossings import _extrema

    def L_at(f):
        f = np.asarray(f, dtype=float)
        return np.where(f < 60.0, np.nan, _resonance(f))

    bad, good = (50.0, 58.0), (100.0, 108.2)
    out = _extrema([(lo, hi, complex(_resonance(np.array([lo]))[0]), 0.0, 0.0, 0, 1.0)
                    for lo, hi in (bad, good)], L_at)
    assert out[0][3] == -math.inf and out[0][0] == 50.0
    peak_db = 20 * math.log10(0.05 / (2 * 0.005 * math.sqrt(1 - 0.005 ** 2)))
    assert out[1][3] == pytest.approx(peak_db, abs=1e-3)
    assert out[1][0] == pytest.approx(104.0 * math.sqrt(1 - 2 * 0.005 ** 2), rel=1e-3)
