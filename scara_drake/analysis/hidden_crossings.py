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
    levels are not the loop's)."""
    best = (lo, L0, ph0, -math.inf)
    a, b = lo, hi
    Lp, php = L0, ph0
    for _stage in range(2):
        x = np.geomspace(a, b, _POINTS)
        Lx = np.asarray(L_at(x), dtype=complex).reshape(x.size)
        with np.errstate(divide="ignore", invalid="ignore"):
            ph = php + np.degrees(np.unwrap(np.concatenate([[0.0], np.angle(Lx / Lp)]))[1:])
            y = sign * (_db(Lx) if kind == 0 else ph)
        if not np.all(np.isfinite(y)) or (kind == 1 and _stage == 0
                                             and not abs(ph[-1] - ph_end) < 180.0):
            return best            # (the grid's phase at hi is on another turn: no search)
        i = int(np.argmax(y))
        if y[i] > best[3]:
            best = (float(x[i]), complex(Lx[i]), float(ph[i]), float(y[i]))
        j = max(i - 1, 0)
        a, b, Lp, php = x[j], x[min(i + 1, x.size - 1)], complex(Lx[j]), float(ph[j])
        if _stage == 1 and 0 < i < x.size - 1:          # the parabola's vertex
            den = y[i - 1] - 2.0 * y[i] + y[i + 1]
            if den < 0.0:
                xv = x[i] * math.exp(0.5 * math.log(x[i + 1] / x[i]) * (y[i - 1] - y[i + 1])
                                     / den)
                Lv = complex(np.asarray(L_at(np.array([xv]))).reshape(1)[0])
                phv = float(ph[i] + math.degrees(np.angle(Lv / Lx[i])))
                with np.errstate(divide="ignore", invalid="ignore"):
                    yv = float(sign * (_db(np.array([Lv]))[0] if kind == 0 else phv))
                if math.isfinite(yv) and yv > best[3]:
                    best = (float(xv), Lv, phv, float(yv))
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
    for k, kind, sign, level in cands:
        fx, Lx, phx, yx = _extremum(f[k - 1], f[k + 1], L[k - 1], phase[k - 1],
                                    phase[k + 1], kind, sign, L_at)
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
