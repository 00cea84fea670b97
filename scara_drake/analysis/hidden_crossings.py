"""Crossing pairs that hide inside one grid segment (audit 12), for
:func:`scara_drake.analysis.margins.refine_crossings`.

A lightly damped mode whose peak lifts |L| through 0 dB between two grid points whose
values both lie below 0 dB (or whose phase swing passes a level -180 + k 360 between two
points both on one side of it) leaves no sign change on the grid: the two crossings are
unseen, and with them the delay margin they set (a random PD on 1/s^2 behind a 1 ms ZOH
with a mode at 346 Hz, zeta 0.006, on a 500-point log grid: 16 ms instead of 2.21 ms;
the twin's shoulder loop grazing 0 dB at its 180 Hz mode: 1.96 ms instead of 1.29 ms).
Each inner local maximum of the grid's |L| below 0 dB and each inner local extremum of its
unwrapped phase is searched on the exact loop between its neighbours (two stages of 17
log-spaced points, the second between the best point's neighbours, then the vertex of the
parabola through the best three); where that extremum passes the level, the segment pair
gets one bracket on each side of it, in the row format of ``margins._Brackets``.
Antiresonances (minima of |L| above 0 dB, dips of |T| below -3 dB) are not searched: see
the audit 12 tests.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

_POINTS = 17


def _db(L: np.ndarray) -> np.ndarray:
    """|L| in dB."""
    return 20.0 * np.log10(np.abs(L))


def _extremum(lo: float, hi: float, L0: complex, ph0: float, ph_end: float, kind: int,
              sign: float, L_at: Callable[[np.ndarray], np.ndarray]
              ) -> tuple[float, complex, float, float]:
    """The exact loop's extremum between lo and hi [Hz] (sign +1 max, -1 min of |L| in dB
    (kind 0) or of the phase continued from (L0, ph0) at lo (kind 1)): (f, L, phase, value);
    value -inf where the loop is not finite or, for the phase, the continued phase does not
    end within 180 deg of the grid's ph_end at hi (a grid too coarse for its phase: its
    levels are not the loop's). One search of :func:`_extrema`."""
    return _extrema([(lo, hi, L0, ph0, ph_end, kind, sign)], L_at)[0]


def _eval(L_at: Callable[[np.ndarray], np.ndarray], xs: list[np.ndarray]) -> list[np.ndarray]:
    """``L_at`` at every array of ``xs`` in one call (the searches' points side by side)."""
    x = np.concatenate(xs)
    Lx = np.asarray(L_at(x), dtype=complex).reshape(x.size)
    return np.split(Lx, np.cumsum([v.size for v in xs])[:-1])


def _extrema(searches: list[tuple], L_at: Callable[[np.ndarray], np.ndarray]
             ) -> list[tuple[float, complex, float, float]]:
    """:func:`_extremum` of every search (lo, hi, L0, ph0, ph_end, kind, sign) at once: each
    stage's points of all searches in one ``L_at`` call (the loop's FRF is solved point by
    point, so every value is the one a search of its own gets), the parabolas' vertices in
    a third."""
    best = [(lo, L0, ph0, -math.inf) for lo, _hi, L0, ph0, *_rest in searches]
    state = [(lo, hi, L0, ph0) for lo, hi, L0, ph0, *_rest in searches]
    live = list(range(len(searches)))
    vertices: list[tuple[int, float, complex, float]] = []     # (search, x_v, L at x_i, ph_i)
    for stage in range(2):
        if not live:
            break
        xs = [np.geomspace(state[i][0], state[i][1], _POINTS) for i in live]
        still = []
        for i, x, Lx in zip(live, xs, _eval(L_at, xs), strict=True):
            _lo, _hi, Lp, php = state[i]
            _l, _h, _L0, _p0, ph_end, kind, sign = searches[i]
            with np.errstate(divide="ignore", invalid="ignore"):
                ph = php + np.degrees(np.unwrap(np.concatenate([[0.0], np.angle(Lx / Lp)]))[1:])
                y = sign * (_db(Lx) if kind == 0 else ph)
            if not np.all(np.isfinite(y)) or (kind == 1 and stage == 0
                                                 and not abs(ph[-1] - ph_end) < 180.0):
                continue           # (the grid's phase at hi is on another turn: no search)
            k = int(np.argmax(y))
            if y[k] > best[i][3]:
                best[i] = (float(x[k]), complex(Lx[k]), float(ph[k]), float(y[k]))
            j = max(k - 1, 0)
            state[i] = (x[j], x[min(k + 1, x.size - 1)], complex(Lx[j]), float(ph[j]))
            still.append(i)
            if stage == 1 and 0 < k < x.size - 1:           # the parabola's vertex
                den = y[k - 1] - 2.0 * y[k] + y[k + 1]
                if den < 0.0:
                    xv = x[k] * math.exp(0.5 * math.log(x[k + 1] / x[k]) * (y[k - 1] - y[k + 1])
                                         / den)
                    vertices.append((i, xv, complex(Lx[k]), float(ph[k])))
        live = still
    if vertices:
        Lvs = _eval(L_at, [np.array([xv]) for _i, xv, _L, _p in vertices])
        for (i, xv, Lk, phk), Lv1 in zip(vertices, Lvs, strict=True):
            Lv = complex(Lv1[0])
            kind, sign = searches[i][5], searches[i][6]
            phv = float(phk + math.degrees(np.angle(Lv / Lk)))
            with np.errstate(divide="ignore", invalid="ignore"):
                yv = float(sign * (_db(np.array([Lv]))[0] if kind == 0 else phv))
            if math.isfinite(yv) and yv > best[i][3]:
                best[i] = (float(xv), Lv, phv, float(yv))
    return best


def hidden_pairs(j: int, f: np.ndarray, L: np.ndarray, mag: np.ndarray, phase: np.ndarray,
                 L_at: Callable[[np.ndarray], np.ndarray]) -> list[tuple]:
    """Bracket rows of loop j (grid f, L, its dB and unwrapped phase) for the crossings the
    grid cannot see: two per extremum of the exact loop that passes a level its grid
    neighbours do not reach; ``L_at`` maps [Hz] to this loop's complex values."""
    rows: list[tuple] = []
    logf = np.log(f)
    cands = []
    inner = np.arange(1, f.size - 1)
    mx = inner[(mag[inner] >= mag[inner - 1]) & (mag[inner] >= mag[inner + 1])
               & (mag[inner] < 0.0)]
    # (not the minima of |L| above 0 dB, nor dips of |T| below -3 dB: an undamped
    # antiresonance, an arm's open joint under gravity-like stiffness, would read as the
    # crossover and the bandwidth -- a question of definition left open in audit 12)
    cands += [(k, 0, 1.0, 0.0) for k in mx]
    for sign in (1.0, -1.0):
        p = sign * phase
        ext = inner[(p[inner] >= p[inner - 1]) & (p[inner] >= p[inner + 1])]
        for k in ext:
            level = 180.0 + 360.0 * (math.ceil((phase[k] - 180.0) / 360.0) if sign > 0
                                     else math.floor((phase[k] - 180.0) / 360.0))
            if level != phase[k]:
                cands.append((k, 1, sign, level))
    found: list[tuple[int, float, float]] = []       # (kind, level, log f) of each pair
    searched = _extrema([(f[k - 1], f[k + 1], L[k - 1], phase[k - 1], phase[k + 1], kind,
                          sign) for k, kind, sign, _level in cands], L_at) if cands else []
    for (k, kind, sign, level), (fx, Lx, phx, yx) in zip(cands, searched, strict=True):
        if not yx > sign * level:
            continue
        # two equal neighbouring grid maxima (a plateau around the hidden peak) both search
        # it: its pair once (mutation scoring 29 found it reported twice)
        half = 0.5 * min(logf[k] - logf[k - 1], logf[k + 1] - logf[k])
        if any(kd == kind and lv == level and abs(lf - math.log(fx)) < half
               for kd, lv, lf in found):
            continue
        found.append((kind, level, math.log(fx)))
        vx = (float(_db(np.array([Lx]))[0]) if kind == 0 else phx) - level
        va, vb = (mag if kind == 0 else phase)[[k - 1, k + 1]] - level
        lx = math.log(fx)
        mx_db = 20.0 * math.log10(abs(Lx))
        rows.append((j, kind, level, bool(va > vx), logf[k - 1], lx, va, vx, L[k - 1],
                     phase[k - 1], 0.5, mag[k - 1], mx_db, phx))
        rows.append((j, kind, level, bool(vx > vb), lx, logf[k + 1], vx, vb, Lx, phx, 0.5,
                     mx_db, mag[k + 1], phase[k + 1]))
    return rows
