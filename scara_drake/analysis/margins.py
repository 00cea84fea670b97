"""Loop-shaping quantities from sampled FRF data (section 4.2) and Bode/Nyquist plots.

Section 4.2 designs each outer loop (PD, PD + lowpass, observer-corrector) on the
decoupled plant ``1/s^2`` (plus resonances and the App. M delay) by the standard rules:
(1) stabilise, (2) the largest possible crossover frequency, (3) a sensitivity peak of at
most 6 dB, (4) little influence of unmodelled dynamics.  :func:`loop_margins` measures
those quantities on an open loop ``L = C G`` sampled on a fine, log-spaced grid, so it works
equally for models and for measured spectra (with the App. M delay included).

All quantities are read off the grid with linear interpolation in (log f, dB) or
(log f, deg); peaks are the largest grid values.  Their accuracy is therefore that of the
grid: use a few thousand log-spaced points for sharp resonances, or, given the exact loop
as a function of frequency, refine the sensitivity peak between the points
(:func:`refine_sensitivity_peak`) and solve every crossing on it (:func:`refine_crossings`),
as :func:`scara_drake.analysis.open_loop`, ``arm_open_loop`` and the testing plugin's
``assert_loop_margins`` do.

The plotting helpers draw on given matplotlib axes, return the artists and never call
``plt.show()``; they do not import ``pyplot`` (so they work with any backend, e.g. Agg).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np

from scara_drake.analysis.hidden_crossings import hidden_pairs
from scara_drake.lti.minimal import DEFAULT_RTOL
from scara_drake.lti.model import LinearModel, as_linear_model

__all__ = [
    "REFINED_MAXIMA",
    "closed_loop_bandwidth",
    "SENSITIVITY_PEAK_LIMIT_DB",
    "LoopMargins",
    "closed_loop_poles",
    "joint_bandwidth",
    "loop_margins",
    "nyquist_stable",
    "own_loop_model",
    "own_loop_stable",
    "own_loop_verdicts",
    "unstable_note",
    "plot_bode",
    "plot_nyquist",
    "plot_sensitivity",
    "refine_crossings",
    "refine_sensitivity_peak",
    "refine_sensitivity_peaks",
    "unwrapped_phase_deg",
]

#: Section 4.2, rule 3: allowed peaking of the sensitivity function [dB].
SENSITIVITY_PEAK_LIMIT_DB: float = 6.0
#: -3 dB point of a closed loop: ``|T| = 1/sqrt(2)``, i.e. -3.0103 dB.
_HALF_POWER_DB = -10.0 * math.log10(2.0)


@dataclass(frozen=True)
class LoopMargins:
    """Loop-shaping quantities of a SISO open loop ``L`` (section 4.2).

    Attributes
    ----------
    crossover_hz
        First frequency where ``|L|`` crosses 1 from above (None if it never does).
    phase_margin_deg
        ``180 + angle L`` at ``crossover_hz`` from the unwrapped phase, wrapped into
        (-180, 180]; ``inf`` without a crossover.
    delay_margin_s
        Extra delay that uses up the phase margin, ``PM / (360 f_c)`` (App. M: a delay
        costs ``360 Td f`` degrees): the smallest over EVERY unity-gain crossing k of the
        lag that brings it onto -1, ``((180 + angle L_k) mod 360) / (360 f_k)`` (a delay
        leaves |L| alone, so the loop first loses stability where some crossing's phase
        reaches -180: a mode that lifts |L| through 0 dB above the first crossover can set
        it; until 2026-12-24 only the first crossover counted); ``PM / (360 f_c)``, negative,
        when the first crossover's PM is not positive; ``inf`` without a crossover.
    gain_margin_db
        ``-20 log10 |L|`` at the phase crossings of ``-180 + k 360`` degrees, the one of
        smallest magnitude (for an ordinary loop: the smallest); ``inf`` if none.
    phase_crossover_hz
        Frequency of that phase crossing (None if none).
    sensitivity_peak_db, sensitivity_peak_hz
        ``Ms = max |1/(1 + L)|`` in dB and where it occurs: the largest grid value
        (:func:`refine_sensitivity_peak` searches between the points).
    modulus_margin
        ``min |1 + L| = 1/Ms`` (linear), the distance of the Nyquist curve to -1.
    complementary_peak_db, complementary_peak_hz
        ``Mt = max |L/(1 + L)|`` in dB and where it occurs.
    bandwidth_hz
        First frequency where ``|T| = |L/(1 + L)|`` drops below -3 dB (``1/sqrt 2``),
        interpolated; None if that does not happen within the grid.
    crossovers_hz, phase_margins_deg
        All unity-gain crossings (either direction) and the phase margin at each.
    phase_crossovers_hz, gain_margins_db
        All phase crossings of ``-180 + k 360`` degrees and the gain margin at each.
    """

    crossover_hz: float | None
    phase_margin_deg: float
    delay_margin_s: float
    gain_margin_db: float
    phase_crossover_hz: float | None
    sensitivity_peak_db: float
    sensitivity_peak_hz: float
    modulus_margin: float
    complementary_peak_db: float
    complementary_peak_hz: float
    bandwidth_hz: float | None
    crossovers_hz: tuple[float, ...] = ()
    phase_margins_deg: tuple[float, ...] = ()
    phase_crossovers_hz: tuple[float, ...] = ()
    gain_margins_db: tuple[float, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        """Plain-Python dict (floats, None, lists), e.g. for JSON output."""
        out: dict[str, Any] = {}
        for key, value in asdict(self).items():
            out[key] = [float(v) for v in value] if isinstance(value, tuple) else value
        return out

    def meets_sensitivity_limit(self, limit_db: float = SENSITIVITY_PEAK_LIMIT_DB) -> bool:
        """Section 4.2 rule 3: sensitivity peak at most ``limit_db`` (6 dB)."""
        return bool(self.sensitivity_peak_db <= limit_db)


# --------------------------------------------------------------------------------------
def _siso(L_frf: Any) -> np.ndarray:
    L = np.asarray(L_frf)
    if L.ndim == 3:
        if L.shape[1:] != (1, 1):
            raise ValueError(
                f"loop FRF must be SISO; got shape {L.shape} (select one channel first)"
            )
        L = L[:, 0, 0]
    if L.ndim != 1:
        raise ValueError(f"loop FRF must have shape [f] or [f, 1, 1], got {L.shape}")
    return L.astype(complex)


def _check_grid(freqs_hz: Any, n: int, *, increasing: bool = True) -> np.ndarray:
    f = np.asarray(freqs_hz, dtype=float)
    if f.ndim != 1 or f.shape[0] != n:
        raise ValueError(f"freqs_hz must be 1-D with {n} entries, got shape {f.shape}")
    if not np.all(np.isfinite(f)) or np.any(f <= 0.0):
        raise ValueError("freqs_hz must be finite and positive")
    if increasing and np.any(np.diff(f) <= 0.0):
        raise ValueError("freqs_hz must be strictly increasing")
    return f


def unwrapped_phase_deg(L: np.ndarray) -> np.ndarray:
    """Unwrapped phase in degrees, shifted by whole turns so it starts in (-270, 90].

    The start branch makes a double integrator (-180 deg) read -180 and not +180.
    """
    ph = np.degrees(np.unwrap(np.angle(L)))
    if ph.size:
        ph = ph - 360.0 * np.ceil((ph[0] - 90.0) / 360.0)
    return ph


def _crossings(y: np.ndarray, level: float) -> list[tuple[int, float, bool]]:
    """Crossings of ``y`` through ``level``: (segment index, fraction t, downward)."""
    d = y - level
    out = []
    for i in np.nonzero((d[:-1] >= 0.0) != (d[1:] >= 0.0))[0]:
        # an end at -inf dB (the loop exactly 0 there): the crossing at the other end, the
        # limit of the straight line (until 2026-12-24 a zero at a grid point read NaN)
        if math.isinf(d[i]):
            t = 1.0
        elif math.isinf(d[i + 1]):
            t = 0.0
        else:
            t = d[i] / (d[i] - d[i + 1])
        out.append((int(i), float(t), bool(d[i] > d[i + 1])))
    return out


def _lerp(a: np.ndarray, i: int, t: float) -> float:
    return float(a[i] + t * (a[i + 1] - a[i]))


def _wrap180(x: float) -> float:
    """Wrap an angle into (-180, 180]."""
    return float(-((-x + 180.0) % 360.0) + 180.0)


def loop_margins(L_frf: Any, freqs_hz: Any) -> LoopMargins:
    """Crossover, margins, sensitivity peaks and bandwidth of a SISO open loop (section 4.2).

    Parameters
    ----------
    L_frf
        Open-loop FRF ``L = C G`` (negative unity feedback assumed: ``S = 1/(1 + L)``),
        shape ``[f]`` or ``[f, 1, 1]``.
    freqs_hz
        Strictly increasing positive frequencies [Hz]; fine and log-spaced (the phase is
        unwrapped along the grid, so successive points must not jump by 180 degrees).

    Returns
    -------
    LoopMargins

    Notes
    -----
    The crossover is interpolated linearly in (log f, dB), the phase there linearly in
    (log f, deg).  Phase crossings of every odd multiple of 180 degrees count for the gain
    margin (a delay's phase falls through -540 degrees too).  ``Ms <= 6 dB`` is the
    report's rule 3; ``Ms = 6 dB`` means the Nyquist curve stays 0.5 away from -1.
    """
    L = _siso(L_frf)
    f = _check_grid(freqs_hz, L.shape[0])
    if f.size < 2:
        raise ValueError("need at least 2 frequencies")
    if not np.all(np.isfinite(L)):
        raise ValueError("L_frf has non-finite entries")
    logf = np.log(f)
    with np.errstate(divide="ignore"):
        mag_db = 20.0 * np.log10(np.abs(L))
    phase = unwrapped_phase_deg(L)

    crossings = _crossings_on_grid(mag_db, phase)
    raw = [(math.exp(_lerp(logf, i, t)), _wrap180(180.0 + _lerp(phase, i, t)), down)
           for i, t, down in crossings[0]]
    pcs = [(math.exp(_lerp(logf, i, t)), -_lerp(mag_db, i, t)) for i, t, _lv in crossings[1]]
    summary = _crossing_summary(raw, pcs)

    # sensitivity and complementary sensitivity
    one_plus = 1.0 + L
    with np.errstate(divide="ignore"):
        S_db = -20.0 * np.log10(np.abs(one_plus))
        T_db = 20.0 * np.log10(np.abs(L)) + S_db
    iS = int(np.argmax(S_db))
    iT = int(np.argmax(T_db))
    modulus = float(np.min(np.abs(one_plus)))

    bandwidth = None
    for i, t, down in _crossings(T_db, _HALF_POWER_DB):
        if down and T_db[0] >= _HALF_POWER_DB:
            bandwidth = math.exp(_lerp(logf, i, t))
            break

    return LoopMargins(
        **summary,
        sensitivity_peak_db=float(S_db[iS]),
        sensitivity_peak_hz=float(f[iS]),
        modulus_margin=modulus,
        complementary_peak_db=float(T_db[iT]),
        complementary_peak_hz=float(f[iT]),
        bandwidth_hz=bandwidth,
    )


def _crossings_on_grid(mag_db: np.ndarray, phase: np.ndarray
                       ) -> tuple[list[tuple[int, float, bool]], list[tuple[int, float, float]]]:
    """The grid segments of the unity-gain crossings (index, fraction, downward) and of the
    phase crossings of -180 + k 360 degrees (index, fraction, level [deg])."""
    k_lo = math.floor((phase.min() - 180.0) / 360.0)
    k_hi = math.ceil((phase.max() - 180.0) / 360.0)
    levels = [180.0 + 360.0 * k for k in range(k_lo, k_hi + 1)]
    phase_x = [(i, t, level) for level in levels for i, t, _down in _crossings(phase, level)]
    return _crossings(mag_db, 0.0), phase_x


def _crossing_summary(crossings: Sequence[tuple[float, float, bool]],
                      phase_crossings: Sequence[tuple[float, float]]) -> dict[str, Any]:
    """The crossing fields of :class:`LoopMargins` from the unity-gain crossings
    (f [Hz], phase margin [deg], downward) and the phase crossings (f [Hz], gain margin
    [dB]), each in grid order."""
    crossovers = [fc for fc, _pm, _down in crossings]
    pms = [pm for _fc, pm, _down in crossings]
    first_down = next(((fc, pm) for fc, pm, down in crossings if down), None)
    if first_down is None:
        crossover_hz, pm_deg, dm_s = None, math.inf, math.inf
    else:
        crossover_hz, pm_deg = first_down
        dm_s = pm_deg / (360.0 * crossover_hz)
        if pm_deg > 0.0:
            dm_s = min(dm_s, *((pm % 360.0) / (360.0 * fc) for fc, pm in zip(crossovers, pms,
                                                                              strict=True)))
    ordered = sorted(phase_crossings, key=lambda c: c[0])
    pcs = [fp for fp, _gm in ordered]
    gms = [gm for _fp, gm in ordered]
    if gms:
        j = int(np.argmin(np.abs(gms)))
        gm_db, pc_hz = gms[j], pcs[j]
    else:
        gm_db, pc_hz = math.inf, None
    return dict(crossover_hz=crossover_hz, phase_margin_deg=pm_deg, delay_margin_s=dm_s,
                gain_margin_db=gm_db, phase_crossover_hz=pc_hz,
                crossovers_hz=tuple(crossovers), phase_margins_deg=tuple(pms),
                phase_crossovers_hz=tuple(pcs), gain_margins_db=tuple(gms))


#: How many of the grid's largest local maxima of |S| :func:`refine_sensitivity_peak` refines.
REFINED_MAXIMA = 3
#: Points per stage of the refinement (two stages: steps of 1/16 of the bracket, then 1/128).
_REFINE_POINTS = 17


def _ranked(s_db: np.ndarray) -> np.ndarray:
    """|S| in dB with NaN (a loop value that is not a number) ranked below everything; +inf
    (the loop through -1) stays the largest."""
    return np.where(np.isnan(s_db), -np.inf, s_db)


def refine_sensitivity_peak(margins: LoopMargins, freqs_hz: Any, L_frf: Any,
                            L_at: Callable[[np.ndarray], np.ndarray]) -> LoopMargins:
    """``margins`` (of :func:`loop_margins` on ``freqs_hz``, ``L_frf``) with the sensitivity
    peak Ms = max |1/(1 + L)| searched between grid points.

    Near a lightly damped mode the Nyquist curve sweeps past -1 within a fraction of the
    closed loop's half-power band, which need not be the plant's: the grid, even with
    points across every plant resonance, reads the peak low (Table I.2's observer-corrector
    tuned elbow at the extended configuration: 6.00 dB on the grid, 6.40 dB between its
    points at 139.5 Hz). Each of the grid's :data:`REFINED_MAXIMA` largest inner local
    maxima is refined on the exact loop ``L_at(f)`` (vectorised: frequencies [Hz] ->
    complex L) in two stages of 17 log-spaced points, the bracket between the maximum's
    neighbours and then between the best point's neighbours (a step of 1/64 of the
    grid's), and at last at the vertex of the parabola through the best three points in
    (log f, dB). Ms only grows; the modulus margin follows.
    """
    L = _siso(L_frf)
    return refine_sensitivity_peaks([margins], freqs_hz, L[:, None],
                                    lambda x: np.asarray(L_at(x)).reshape(-1, 1))[0]


def refine_sensitivity_peaks(margins: Sequence[LoopMargins], freqs_hz: Any, L_diag: Any,
                             L_at: Callable[[np.ndarray], np.ndarray]) -> list[LoopMargins]:
    """:func:`refine_sensitivity_peak` for n SISO loops at once: ``L_diag`` [f, n] on the
    grid, ``L_at(x)`` [len(x), n] (each stage evaluates every loop's points in one call)."""
    Ld = np.asarray(L_diag)
    if Ld.ndim != 2 or Ld.shape[1] != len(margins):
        raise ValueError(f"L_diag must be [frequencies, {len(margins)} loops] (one column per "
                         f"margins), got shape {Ld.shape}")
    f = _check_grid(freqs_hz, Ld.shape[0])
    with np.errstate(divide="ignore", invalid="ignore"):
        s = _ranked(-20.0 * np.log10(np.abs(1.0 + Ld)))
    brackets = []                                   # (loop, lo, hi)
    for j in range(len(margins)):
        sj = s[:, j]
        inner = np.flatnonzero((sj[1:-1] >= sj[:-2]) & (sj[1:-1] >= sj[2:])) + 1
        brackets += [(j, f[k - 1], f[k + 1])
                     for k in inner[np.argsort(sj[inner])[::-1][:REFINED_MAXIMA]]]
    best = [(m.sensitivity_peak_db, m.sensitivity_peak_hz) for m in margins]
    vertex: list[tuple[int, float]] = []
    for _stage in range(2):
        if not brackets:
            break
        x = np.concatenate([np.geomspace(lo, hi, _REFINE_POINTS) for _, lo, hi in brackets])
        Lx = np.asarray(L_at(x)).reshape(x.size, len(margins))
        nxt, vertex = [], []
        for b, (j, _lo, _hi) in enumerate(brackets):
            xb = x[b * _REFINE_POINTS:(b + 1) * _REFINE_POINTS]
            with np.errstate(divide="ignore", invalid="ignore"):
                sx = _ranked(-20.0 * np.log10(np.abs(1.0 + Lx[b * _REFINE_POINTS:
                                                               (b + 1) * _REFINE_POINTS, j])))
            i = int(np.argmax(sx))
            if sx[i] > best[j][0]:
                best[j] = (float(sx[i]), float(xb[i]))
            nxt.append((j, xb[max(i - 1, 0)], xb[min(i + 1, xb.size - 1)]))
            if 0 < i < xb.size - 1:        # the parabola's vertex in (log f, dB)
                y0, y1, y2 = sx[i - 1], sx[i], sx[i + 1]
                den = y0 - 2.0 * y1 + y2
                if den < 0.0:
                    h = math.log(xb[i + 1] / xb[i])
                    vertex.append((j, float(xb[i] * math.exp(0.5 * h * (y0 - y2) / den))))
        brackets = nxt
    if vertex:                              # one last point per bracket: the vertex
        xv = np.array([v for _, v in vertex])
        with np.errstate(divide="ignore", invalid="ignore"):
            sv = _ranked(-20.0 * np.log10(np.abs(1.0 + np.asarray(L_at(xv)).reshape(
                xv.size, len(margins)))))
        for b, (j, v) in enumerate(vertex):
            if sv[b, j] > best[j][0]:
                best[j] = (float(sv[b, j]), v)
    return [m if db == m.sensitivity_peak_db else
            replace(m, sensitivity_peak_db=db, sensitivity_peak_hz=hz,
                    modulus_margin=10.0 ** (-db / 20.0))
            for m, (db, hz) in zip(margins, best, strict=True)]

# --------------------------------------------------------------------------------------
def closed_loop_poles(L_model: Any) -> np.ndarray:
    """Poles of the negative unity-feedback loop ``L/(1 + L)`` of a SISO LinearModel.

    Continuous models must be delay-free; discrete models may carry delays that are
    integer multiples of ``dt`` (absorbed as states).
    """
    model = as_linear_model(L_model)
    if (model.n_inputs, model.n_outputs) != (1, 1):
        raise ValueError("closed_loop_poles needs a SISO loop")
    return model.feedback(None, sign=-1).poles()


def nyquist_stable(L_model: Any) -> bool:
    """True if negative unity feedback around the (model of the) loop ``L`` is stable.

    Computed from the closed-loop poles (equivalent to the Nyquist criterion for a
    rational loop).  A continuous loop with a transport delay is not rational: discretise
    it first (``c2d``) so the App. M delay becomes ``z^-k`` states.
    """
    model = as_linear_model(L_model)
    if (model.n_inputs, model.n_outputs) != (1, 1):
        raise ValueError("nyquist_stable needs a SISO loop")
    cl = model.feedback(None, sign=-1)
    return cl.is_stable()


def own_loop_model(plant: LinearModel, controller: LinearModel, j: int,
                   name: str) -> LinearModel:
    """Joint j's own open loop L_jj = -C_j P_j of a MIMO loop u = C y, y = P u (C carries
    the minus of e = r - y), broken at its command u_j with the other joints open: every
    state of the MIMO loop kept (the other joints' states uncontrollable or unobservable
    from u_j); input ``u_<name>`` (the plant's name of its input j where it has names:
    ``tau_<name>`` for the decentralized loop's torque), output that name + ``_returned``."""
    loop = plant.select(inputs=[j]).series(controller.select(outputs=[j]))
    u = plant.input_names[j] if plant.input_names else f"u_{name}"
    return LinearModel(loop.A, loop.B, -loop.C, -loop.D, dt=loop.dt,
                       input_delay_s=loop.input_delay_s, output_delay_s=loop.output_delay_s,
                       input_names=(u,), output_names=(f"{u}_returned",))


def own_loop_stable(loop: LinearModel, *, rtol: float = DEFAULT_RTOL) -> bool:
    """Whether negative unity feedback around a joint's own loop (:func:`own_loop_model`)
    is stable, on its minimal realisation (:meth:`~scara_drake.lti.LinearModel.minimal`:
    the other joints' states, which u_j cannot reach or the loop cannot see, left out).
    A MIMO loop unstable while every joint's own loop is stable is unstable through the
    coupling between them."""
    poles = closed_loop_poles(loop.minimal(rtol=rtol))
    return bool(poles.size == 0 or np.max(np.abs(poles)) < 1.0)


def own_loop_verdicts(joint_loops: Sequence[Any], names: Sequence[str]
                      ) -> tuple[list[bool], tuple[str, ...]]:
    """Every joint's ``own_loop_stable()`` and the names of those whose own loop is
    unstable (empty: the coupling), for a requirements report's unstable configuration."""
    own = [jl.own_loop_stable() for jl in joint_loops]
    return own, tuple(n for n, ok in zip(names, own, strict=True) if not ok)


def unstable_note(unstable_configurations: dict[str, tuple[str, ...]]) -> str:
    """The requirements summary's note on its unstable configurations (configuration ->
    the joints whose own loop is unstable; an empty tuple: the coupling), "" for none."""
    if not unstable_configurations:
        return ""
    return " (" + "; ".join(
        f"{c}: " + (f"the {' and '.join(j)}'s own loop unstable" if j else
                    "every joint's own loop stable, unstable through the coupling")
        for c, j in unstable_configurations.items()) + ")"


#: Illinois (modified false position) steps of :func:`refine_crossings`; each bracket is
#: one grid segment (1.4 % wide on 500 log points), and a bracket's steps stop once it is
#: narrower than :data:`_ROOT_TOL` in log f or its function is within :data:`_ROOT_GTOL`
#: (dB or deg) of the level.
_ROOT_STEPS = 60
_ROOT_TOL = 1e-12
_ROOT_GTOL = 1e-10
#: A solved crossing further than this from its level [dB or deg] is no crossing of the
#: exact loop (:func:`refine_crossings` keeps the grid's reading there).
_ROOT_OFF_LEVEL = 1e-6


def _illinois(a: np.ndarray, b: np.ndarray, ga: np.ndarray, gb: np.ndarray,
              g: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """Roots of g inside the brackets [a, b] (g(a), g(b) of opposite signs or zero), all at
    once: ``g`` takes every bracket's point in one call (vectorised)."""
    a, b, ga, gb = (np.array(v, dtype=float) for v in (a, b, ga, gb))
    x = np.where(ga == 0.0, a, b)
    live = (ga != 0.0) & (gb != 0.0)
    for _step in range(_ROOT_STEPS):
        if not np.any(live):
            break
        # false position where the chord is finite; bisection where it is not (an end at
        # -inf dB: a loop value of exactly 0 on the grid; a NaN end), so g is never asked
        # for a non-finite frequency
        with np.errstate(invalid="ignore"):
            den = gb - ga
            chord = (den != 0.0) & np.isfinite(den)
            c = np.where(chord, b - gb * (b - a) / np.where(chord, den, 1.0), 0.5 * (a + b))
        c = np.clip(c, np.minimum(a, b), np.maximum(a, b))
        gc = np.where(live, g(np.where(live, c, x)), 0.0)
        x = np.where(live, c, x)
        flip = live & (gc * gb < 0.0)
        keep = live & ~flip
        a = np.where(flip, b, a)
        ga = np.where(flip, gb, np.where(keep, 0.5 * ga, ga))
        b = np.where(live, c, b)
        gb = np.where(live, gc, gb)
        live = live & (np.abs(gc) > _ROOT_GTOL) & (np.abs(b - a) > _ROOT_TOL)
    return x


def refine_crossings(margins: Sequence[LoopMargins], freqs_hz: Any, L_diag: Any,
                     L_at: Callable[[np.ndarray], np.ndarray]) -> list[LoopMargins]:
    """``margins`` (of :func:`loop_margins` per column of ``L_diag`` [f, n] on ``freqs_hz``)
    with every crossing solved on the exact loop ``L_at(x)`` ([Hz] -> [len(x), n]).

    :func:`loop_margins` reads a crossing by linear interpolation between the grid's two
    points around it; inside a lightly damped mode, where |L| and its phase bend sharply
    between points, that is off by degrees (a slow elbow PD whose mode crosses 0 dB three
    times: 2-6 deg in phase, 0.13 dB in gain margin on the 500-point grid). Here each
    unity-gain crossing (|L| = 1), each phase crossing of -180 + k 360 degrees and the
    bandwidth's -3 dB crossing of |T| are solved in the grid segment that holds them
    (modified false position in log f, every loop's brackets in one ``L_at`` call per step,
    to 1e-10 dB or deg, or a bracket of 1e-12 in log f); the phase there continues the
    grid's unwrapped phase from the segment's left point. Each such segment is first
    checked on the exact loop at 8 interior points (one ``L_at`` call): where it crosses
    the level more than once there (a lightly damped mode's antiresonance dipping through
    0 dB beside the crossover: three crossings in one segment, which the grid reads as
    one), each crossing is solved in its own sub-bracket with its own direction (the -3 dB
    row: its first downward one); two crossings closer than 1/9 of a segment stay unseen.
    A pair hidden between grid points on one side of the level (a mode's peak lifting |L|
    through 0 dB, or its phase swing through a level, between two points: the delay margin
    7x too large before audit 12) is found at the grid's local extrema of |L| below 0 dB and
    of the phase, searched on the exact loop (:mod:`~scara_drake.analysis.hidden_crossings`).
    Segments crossed once are solved as
    before, to the bit (the SCARA's Table I loops: every margin unchanged; the split check
    cost about 5 % more time; the search of the extrema, some 20 per SCARA open loop,
    shares one ``L_at`` call per stage among a loop's searches: ``open_loop`` of the twin's
    12 Table I loops 0.55 s against 0.99 s with two or three calls per search, measured
    back to back). Phase margins, delay margin, gain margins, the first
    crossover and the bandwidth follow from the solved points. A crossing whose search meets
    a non-finite ``L_at`` value, or ends off its level (more than 1e-6 dB or deg: a grid
    whose phase jumps by more than 180 deg between two points, which breaks the
    continuation), keeps the grid's interpolation (as :func:`refine_sensitivity_peak`
    keeps the grid's peak).
    """
    Ld = np.asarray(L_diag)
    if Ld.ndim != 2 or Ld.shape[1] != len(margins):
        raise ValueError(f"L_diag must be [frequencies, {len(margins)} loops] (one column per "
                         f"margins), got shape {Ld.shape}")
    f = _check_grid(freqs_hz, Ld.shape[0])
    logf = np.log(f)
    # brackets: (loop, kind, segment, level, downward); kind 0 |L|, 1 phase, 2 |T|
    rows: list[tuple[int, int, int, float, bool]] = []
    fracs: list[float] = []             # the grid's fraction of each crossing (fallback)
    phases, mags = [], []
    with np.errstate(divide="ignore", invalid="ignore"):
        for j in range(len(margins)):
            L = Ld[:, j]
            mag_db = 20.0 * np.log10(np.abs(L))
            phase = unwrapped_phase_deg(L)
            phases.append(phase)
            mags.append(mag_db)
            unity, phase_x = _crossings_on_grid(mag_db, phase)
            rows += [(j, 0, i, 0.0, down) for i, _t, down in unity]
            rows += [(j, 1, i, level, False) for i, _t, level in phase_x]
            fracs += [t for _i, t, _d in unity] + [t for _i, t, _lv in phase_x]
            T_db = mag_db - 20.0 * np.log10(np.abs(1.0 + L))
            if margins[j].bandwidth_hz is not None:
                i, t = next((i, t) for i, t, down in _crossings(T_db, _HALF_POWER_DB)
                            if down)
                rows.append((j, 2, i, _HALF_POWER_DB, True))
                fracs.append(t)
    n = len(margins)
    hidden = [r for j in range(n) for r in hidden_pairs(
        j, f, Ld[:, j], mags[j], phases[j],
        lambda x, j=j: np.asarray(L_at(x)).reshape(np.size(x), n)[:, j])]
    if not rows and not hidden:
        return list(margins)
    new = []
    if rows:
        br = _Brackets.of_grid(rows, fracs, Ld, logf, phases, mags).split(L_at, n)
        new = [br._row(r) for r in range(br.a.size)]
    new = sorted(new + hidden, key=lambda r: (r[0], r[4]))     # each loop's in f order
    br = _Brackets(*(np.array(c) for c in zip(*new, strict=True)))

    def g(x: np.ndarray) -> np.ndarray:
        Lx = np.asarray(L_at(np.exp(x))).reshape(x.size, len(margins))
        return br.values(Lx[np.arange(x.size), br.loop])

    x = _illinois(br.a, br.b, br.ga, br.gb, g)
    Lx = np.asarray(L_at(np.exp(x))).reshape(x.size, len(margins))[np.arange(x.size), br.loop]
    with np.errstate(divide="ignore", invalid="ignore"):
        mag_x = 20.0 * np.log10(np.abs(Lx))
        ph_x = br.ph_left + np.degrees(np.angle(Lx / br.L_left))
    # a loop value that is not a number (L_at non-finite at an iterate), or a search that
    # did not end on the level (a grid whose phase jumps by more than 180 deg between two
    # points breaks the continuation: the search ends at the jump), leaves that crossing
    # the straight line's reading in its bracket (the grid's, as loop_margins reads it)
    with np.errstate(invalid="ignore"):
        bad = ~(np.abs(br.values(Lx)) <= _ROOT_OFF_LEVEL)          # NaN / inf are off too
    if bad.any():
        t = br.t
        x = np.where(bad, br.a + t * (br.b - br.a), x)
        with np.errstate(invalid="ignore"):      # an end at -inf dB (L = 0 there)
            mag_x = np.where(bad, br.mag_a + t * (br.mag_b - br.mag_a), mag_x)
            ph_x = np.where(bad, br.ph_left + t * (br.ph_b - br.ph_left), ph_x)
    out = []
    for j, m in enumerate(margins):
        mine = np.flatnonzero(br.loop == j)
        unity = [(float(np.exp(x[r])), _wrap180(180.0 + float(ph_x[r])), bool(br.down[r]))
                 for r in mine if br.kind[r] == 0]
        pcs = [(float(np.exp(x[r])), -float(mag_x[r])) for r in mine if br.kind[r] == 1]
        bw = [float(np.exp(x[r])) for r in mine if br.kind[r] == 2]
        out.append(replace(m, **_crossing_summary(unity, pcs),
                           bandwidth_hz=bw[0] if bw else m.bandwidth_hz))
    return out


#: Interior points at which :func:`refine_crossings` looks for further crossings of the
#: exact loop inside a crossing's grid segment (equally spaced in log f).
_SPLIT_POINTS = 8


@dataclass
class _Brackets:
    """The crossings' brackets of :func:`refine_crossings`, one row each: loop, kind
    (0 |L|, 1 phase, 2 |T|), level, downward; ends a, b [log f], the function's values
    there ga, gb, the loop and its continued phase at a (L_left, ph_left), the straight
    line's fraction t and its ends' dB and phase (mag_a, mag_b, ph_b) for the fallback."""

    loop: np.ndarray
    kind: np.ndarray
    level: np.ndarray
    down: np.ndarray
    a: np.ndarray
    b: np.ndarray
    ga: np.ndarray
    gb: np.ndarray
    L_left: np.ndarray
    ph_left: np.ndarray
    t: np.ndarray
    mag_a: np.ndarray
    mag_b: np.ndarray
    ph_b: np.ndarray

    @classmethod
    def of_grid(cls, rows, fracs, Ld, logf, phases, mags) -> _Brackets:
        loop, kind, seg, level, down = (np.array([r[k] for r in rows]) for k in range(5))
        pick = lambda arrs, k: np.array([arrs[j][i] for j, i in  # noqa: E731
                                         zip(loop, k, strict=True)])
        br = cls(loop, kind, level.astype(float), down.astype(bool), logf[seg], logf[seg + 1],
                 np.zeros(len(rows)), np.zeros(len(rows)), Ld[seg, loop], pick(phases, seg),
                 np.array(fracs, dtype=float), pick(mags, seg), pick(mags, seg + 1),
                 pick(phases, seg + 1))
        br.ga = br.values(br.L_left)                   # a phase row's: ph_left - level
        # a phase row's right end as the grid unwrapped it (where the crossing was found)
        br.gb = np.where(kind == 1, br.ph_b - level, br.values(Ld[seg + 1, loop]))
        return br

    def values(self, Lx: np.ndarray) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            mag = 20.0 * np.log10(np.abs(Lx))
            ph = self.ph_left + np.degrees(np.angle(Lx / self.L_left))
            T = mag - 20.0 * np.log10(np.abs(1.0 + Lx))
        return np.select([self.kind == 0, self.kind == 1], [mag, ph], T) - self.level

    def split(self, L_at: Callable[[np.ndarray], np.ndarray], n: int) -> _Brackets:
        """Each bracket in which the exact loop crosses its level more than once, at
        :data:`_SPLIT_POINTS` interior points, replaced by one bracket per crossing seen
        (the -3 dB row by its first downward one); the others as they were."""
        k = np.arange(1, _SPLIT_POINTS + 1) / (_SPLIT_POINTS + 1)
        xs = self.a[:, None] + k[None, :] * (self.b - self.a)[:, None]
        Ls = np.asarray(L_at(np.exp(xs.ravel()))).reshape(xs.size, n)[
            np.arange(xs.size), np.repeat(self.loop, _SPLIT_POINTS)].reshape(xs.shape)
        new: list[tuple] = []
        for r in range(self.a.size):
            new += self._split_row(r, xs[r], Ls[r]) or [self._row(r)]
        return _Brackets(*(np.array(c) for c in zip(*new, strict=True)))

    def _row(self, r: int) -> tuple:
        return tuple(getattr(self, f.name)[r] for f in fields(self))

    def _split_row(self, r: int, xs: np.ndarray, Ls: np.ndarray) -> list[tuple]:
        """The sub-brackets of row r ([] when it crosses once, or the check cannot tell:
        a non-finite value, a phase that does not come back to the grid's at b)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            mag = 20.0 * np.log10(np.abs(Ls))
            rel = np.unwrap(np.concatenate([[0.0], np.angle(Ls / self.L_left[r])]))
        ph = self.ph_left[r] + np.degrees(rel[1:])
        kind, level = self.kind[r], self.level[r]
        if not (np.all(np.isfinite(mag)) and np.all(np.isfinite(ph))):
            return []
        if kind == 1:
            if not abs(self.ph_b[r] - ph[-1]) < 180.0:     # not the grid's turn at b
                return []
            inner = ph - level
        else:
            inner = mag - level if kind == 0 else \
                mag - 20.0 * np.log10(np.abs(1.0 + Ls)) - level
        v = np.concatenate([[self.ga[r]], inner, [self.gb[r]]])
        x = np.concatenate([[self.a[r]], xs, [self.b[r]]])
        L = np.concatenate([[self.L_left[r]], Ls])
        p = np.concatenate([[self.ph_left[r]], ph, [self.ph_b[r]]])
        m = np.concatenate([[self.mag_a[r]], mag, [self.mag_b[r]]])
        ch = np.flatnonzero((v[:-1] >= 0.0) != (v[1:] >= 0.0))
        if ch.size <= 1:
            return []
        if kind == 2:
            ch = ch[v[ch] > v[ch + 1]][:1]
        return [(self.loop[r], kind, level, bool(v[c] > v[c + 1]), x[c], x[c + 1], v[c],
                 v[c + 1], L[c], p[c], float(v[c] / (v[c] - v[c + 1])), m[c], m[c + 1],
                 p[c + 1]) for c in ch]


# --------------------------------------------------------------------------------------
def _pick(frf: Any, output: int, input: int) -> np.ndarray:
    G = np.asarray(frf)
    if G.ndim == 3:
        G = G[:, output, input]
    if G.ndim != 1:
        raise ValueError(f"FRF must have shape [f] or [f, out, in], got {np.shape(frf)}")
    return G


def plot_bode(
    ax_mag: Any,
    ax_phase: Any,
    freqs: Any,
    frf: Any,
    label: str | None = None,
    *,
    output: int = 0,
    input: int = 0,
    unwrap: bool = True,
    **line_kwargs: Any,
) -> tuple[Any, Any]:
    """Bode plot (magnitude in dB, phase in degrees, log frequency axis in Hz).

    Parameters
    ----------
    ax_mag, ax_phase
        Matplotlib axes for magnitude and phase (``ax_phase`` may be None).
    freqs, frf
        Frequencies [Hz] and FRF ``[f]`` or ``[f, out, in]`` (channel ``output, input``).
    label
        Legend label of both lines.
    unwrap
        Unwrap the phase (as :func:`loop_margins` does) instead of (-180, 180].

    Returns
    -------
    (Line2D, Line2D or None)
    """
    G = _pick(frf, output, input)
    f = _check_grid(freqs, G.shape[0], increasing=False)
    with np.errstate(divide="ignore"):
        mag = 20.0 * np.log10(np.abs(G))
    (line_mag,) = ax_mag.semilogx(f, mag, label=label, **line_kwargs)
    ax_mag.set_ylabel("magnitude [dB]")
    ax_mag.grid(True, which="both", alpha=0.3)
    line_phase = None
    if ax_phase is not None:
        ph = unwrapped_phase_deg(G) if unwrap else np.degrees(np.angle(G))
        (line_phase,) = ax_phase.semilogx(f, ph, label=label, **line_kwargs)
        ax_phase.set_ylabel("phase [deg]")
        ax_phase.set_xlabel("frequency [Hz]")
        ax_phase.grid(True, which="both", alpha=0.3)
    else:
        ax_mag.set_xlabel("frequency [Hz]")
    return line_mag, line_phase


def plot_sensitivity(
    ax: Any,
    freqs: Any,
    L_frf: Any,
    *,
    label: str | None = None,
    complementary: bool = True,
    limit_db: float | None = SENSITIVITY_PEAK_LIMIT_DB,
    **line_kwargs: Any,
) -> list[Any]:
    """Plot ``|S| = |1/(1 + L)|`` (and ``|T|``) in dB with the section 4.2 limit of 6 dB.

    Returns
    -------
    list
        The artists: S line, T line (if ``complementary``), limit line (if ``limit_db``).
    """
    L = _siso(L_frf)
    f = _check_grid(freqs, L.shape[0], increasing=False)
    with np.errstate(divide="ignore"):
        S_db = -20.0 * np.log10(np.abs(1.0 + L))
        T_db = 20.0 * np.log10(np.abs(L)) + S_db
    s_label = "S" if label is None else f"S {label}"
    artists = list(ax.semilogx(f, S_db, label=s_label, **line_kwargs))
    if complementary:
        t_label = "T" if label is None else f"T {label}"
        t_kwargs = {"color": artists[0].get_color(), **line_kwargs}  # T in S's colour
        artists += ax.semilogx(f, T_db, "--", label=t_label, **t_kwargs)
    if limit_db is not None:
        artists.append(
            ax.axhline(
                limit_db, color="k", linestyle=":", linewidth=1.0, label=f"{limit_db:g} dB limit"
            )
        )
        ax.annotate(f"{limit_db:g} dB limit", (0.01, limit_db), xytext=(0, 3),
                    xycoords=("axes fraction", "data"), textcoords="offset points",
                    fontsize="small")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("magnitude [dB]")
    ax.grid(True, which="both", alpha=0.3)
    return artists


def plot_nyquist(
    ax: Any,
    L_frf: Any,
    *,
    label: str | None = None,
    mirror: bool = True,
    ms_circle_db: float | None = SENSITIVITY_PEAK_LIMIT_DB,
    **line_kwargs: Any,
) -> list[Any]:
    """Nyquist curve of ``L`` with the critical point -1 and the ``Ms`` circle.

    The circle of radius ``1/Ms`` around -1 (``Ms = 6 dB`` -> radius 0.5) is the region
    the curve must avoid for the section 4.2 sensitivity rule.

    Returns
    -------
    list
        The artists: curve, mirrored curve (negative frequencies, if ``mirror``),
        critical-point marker, circle (if ``ms_circle_db``).
    """
    L = _siso(L_frf)
    artists = list(ax.plot(L.real, L.imag, label=label, **line_kwargs))
    if mirror:
        color = artists[0].get_color()
        artists += ax.plot(L.real, -L.imag, linestyle="--", color=color, alpha=0.5)
    artists += ax.plot([-1.0], [0.0], "r+", markersize=10, label="_-1")
    if ms_circle_db is not None:
        r = 10.0 ** (-ms_circle_db / 20.0)
        th = np.linspace(0.0, 2.0 * np.pi, 181)
        artists += ax.plot(-1.0 + r * np.cos(th), r * np.sin(th), "r:", linewidth=1.0,
                           label=f"_|S| = {ms_circle_db:g} dB circle")
    ax.set_xlabel("Re L")
    ax.set_ylabel("Im L")
    ax.grid(True, alpha=0.3)
    return artists


def closed_loop_bandwidth(L: np.ndarray, f: np.ndarray,
                          L_at: Callable[[np.ndarray], np.ndarray] | None = None
                          ) -> float | None:
    """The first frequency where |T| = |L/(1 + L)| falls below the half-power point
    1/sqrt 2 (-3.0103 dB, as :func:`loop_margins`; the bandwidth of the SCARA's and an
    arm's joint loops, :mod:`scara_drake.analysis.loops`, ``arm_loops``; until 2026-12-24 this
    took -3.0000 dB, 0.15 % higher |T|: Table I's pd bandwidths read 0.15 % low and the
    JointLoop's bandwidth_hz differed from its own margins' bandwidth_hz); f[0] if it is
    below there already, None if never on the grid. Between the grid's points the crossing
    is interpolated in (log f, dB), or, given the exact loop ``L_at`` (vectorised: [Hz] ->
    complex L), solved on it in that segment (:func:`refine_crossings`)."""
    Tc = np.abs(L / (1 + L))
    below = np.nonzero(Tc < 2 ** -0.5)[0]
    if below.size == 0:
        return None
    k = below[0]
    if k == 0:
        return float(f[0])
    # log-linear interpolation of the -3 dB crossing (|T| = 0 at a point: -inf dB there)
    with np.errstate(divide="ignore"):
        y0, y1 = 20 * np.log10(Tc[k - 1]), 20 * np.log10(Tc[k])
    if L_at is not None:
        def g(x: np.ndarray) -> np.ndarray:
            Lx = np.asarray(L_at(np.exp(x)), dtype=complex).reshape(x.size)
            with np.errstate(divide="ignore", invalid="ignore"):
                return 20.0 * np.log10(np.abs(Lx / (1.0 + Lx))) - _HALF_POWER_DB
        x = _illinois(np.log(f[k - 1:k]), np.log(f[k:k + 1]), np.array([y0 - _HALF_POWER_DB]),
                      np.array([y1 - _HALF_POWER_DB]), g)
        with np.errstate(invalid="ignore"):
            on_level = bool(np.abs(g(x)[0]) <= _ROOT_OFF_LEVEL)
        if on_level:                    # else (L_at not a number there) the interpolation
            return float(np.exp(x[0]))
    t = (_HALF_POWER_DB - y0) / (y1 - y0)    # y0 >= -3.01 dB > y1
    return float(np.exp(np.log(f[k - 1]) + t * (np.log(f[k]) - np.log(f[k - 1]))))


def joint_bandwidth(margins: LoopMargins, L: np.ndarray, f: np.ndarray) -> float | None:
    """:func:`closed_loop_bandwidth` of a loop whose ``margins`` went through
    :func:`refine_crossings`: its solved -3 dB crossing where |T| starts above the
    half-power point on the grid (the same crossing), f[0] where it starts below, None where
    it never falls below on the grid."""
    if margins.bandwidth_hz is not None:
        return margins.bandwidth_hz
    return closed_loop_bandwidth(L, f)
