"""One flexible model for everything the report says about the resonances (section 2.4).

The report's resonance fits exist only as pictures, but it states four facts that any
flexible model (:class:`~scara_drake.systems.flexible.FlexibleModel`) must honour:

(T) **Table I limits** (ch. 4): the plain PD of Tables I.1-I.3 (wd = 3.2 / 1.3 / 4.0 Hz)
    is the largest meeting the 6 dB sensitivity rule (section 4.2) -- a resonance, not the
    rigid loop (whose peak is about 1.6 dB), must stop it there;
(F) **the chapter-6 gains were stable**: the PD "tuned on the system" of Table 6.1 with the
    120 Hz lowpass and static integrator ran motions 1-8 (Tables 6.3, 6.4);
(J) **the decentralised PD was stable** (App. J: "stable for all configurations", Table J.2
    was measured with it);
(O) the Table I observer-corrector gains meet the 6 dB rule.

The first model (:func:`~scara_drake.systems.flexible.table_i_flexible_model`,
:data:`~scara_drake.systems.flexible.TABLE_I_MODES`) was calibrated to (T) alone, and (F)
fails on its 27 Hz elbow mode, (J) on its 80 Hz wrist mode. :func:`scan_first_mode` shows
why. A lightly damped non-collocated mode adds to the PD loop a Nyquist circle through the
origin whose diameter grows like
``kd |c| / (2 zeta w)`` (kd the derivative gain, c the participation); (T) fixes that
diameter for the Table I PD, so |c| / zeta grows in proportion to the mode frequency along
the (T) curve. The chapter-6 elbow PD has about 4.7 times Table I's high-frequency gain
(kd 67.5 against 16.3 1/s) and the decentralised wrist PD about 4.5 times; their
circles are therefore larger than 1 and the loop is stable only if the circle points away
from -1, which the 120 Hz lowpass and the loop delay (phase lag growing with frequency)
achieve only for modes well above the Table I ones: elbow above about 65 Hz, wrist above
about 80-100 Hz (depending on damping). With Table I's mode shape (damping 0.03,
participation -0.3)
(T) puts the elbow's mode at 27 Hz: (T) and (F) CONFLICT for that mode shape; they are
reconciled by a lighter damped mode at a higher frequency (the report itself warns that the
chapter-4 model, from shifted open-loop spectra, "is not necessarily" the decoupled robot's,
section 4.1/4.3, so where they differ the robot's evidence (F), (J) is preferred).

:func:`fit_flexible_model` keeps each joint's Table I modes when they already satisfy
(T), (F), (J), and otherwise replaces its non-collocated mode by the LOWEST frequency (on
a 5 Hz grid) and HIGHEST damping (0.03, 0.02, 0.01) for which the participation that puts
Table I's PD exactly at the 6 dB limit (:func:`participation_for_limit`) is at most 0.5
in magnitude and leaves the chapter-6 and decentralised loops stable with sensitivity
peaks within 3 dB of their rigid-plant values. :func:`check_flexible_model` verifies a
model with the full MIMO sampled-data analysis of :mod:`scara_drake.analysis.loops`
(tuner with the 7 % worst-case models, stability in the four configurations).

The per-joint scan uses a fast SISO version of the loop (rigid 1/s^2 with a perfect
decoupler, the joint's modes scaled by M_jj(q) / J_ref as in
:func:`~scara_drake.analysis.loops.decoupled_plant`; for the decentralised loop
(M^-1)_jj(q) / s^2 plus the modes), exactly sampled with the ZOH and the computation
delay, closed with the exact discrete outer loop.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import constants
from ..analysis.decoupling import worst_case_decoupling
from ..analysis.loops import (
    CONFIGURATIONS,
    open_loop,
    outer_loop_controller,
    scaled_gains,
    tune,
)
from ..dynamics import mass_matrix
from ..gains import DECENTRALIZED_GAINS, FINAL_GAINS, REPORT_GAINS
from ..lti.hold import sampled_plant
from ..lti.model import LinearModel, freqs_log
from ..parameters import REVOLUTE_JOINTS, ScaraParameters
from ..systems.flexible import TABLE_I_MODES, FlexibleMode, FlexibleModel
from ..validators import renamed_keyword

__all__ = ["FirstModeScan", "FlexibleModelCheck", "check_flexible_model",
           "fit_flexible_model", "joint_loop", "participation_for_limit", "scan_first_mode"]

_T = constants.SERVO_PERIOD_S
_F = freqs_log(0.1, 499.5, 3000)
Mode = tuple[float, float, float]          # (freq_hz, damping, participation)


def _as_modes(modes: Sequence[FlexibleMode] | Sequence[Mode]) -> list[Mode]:
    out = []
    for m in modes:
        if isinstance(m, FlexibleMode):
            out.append((m.freq_hz, m.damping, m.participation))
        else:
            f, z, c = m
            out.append((float(f), float(z), float(c)))
    return out


def _siso_plant(joint: int, q: np.ndarray, modes: list[Mode], params: ScaraParameters,
                decentralized: bool) -> LinearModel:
    bps = params.bps()
    M = mass_matrix(np.asarray(q, dtype=float), bps)
    j_ref = float(mass_matrix(np.array([math.pi] * 3), bps)[joint, joint])
    if decentralized:
        rigid, scale = float(np.linalg.inv(M)[joint, joint]), 1.0        # torque input
    else:
        rigid, scale = 1.0, float(M[joint, joint])                       # u [rad/s^2]
    n = 2 + 2 * len(modes)
    A, B, C = np.zeros((n, n)), np.zeros((n, 1)), np.zeros((1, n))
    A[0, 1], B[1, 0], C[0, 0] = 1.0, rigid, 1.0
    for k, (f, z, c) in enumerate(modes):
        w, s = 2 * math.pi * f, 2 + 2 * k
        A[s, s + 1], A[s + 1, s], A[s + 1, s + 1] = 1.0, -w * w, -2 * z * w
        B[s + 1, 0], C[0, s] = c * scale / j_ref, 1.0
    return LinearModel(A, B, C, np.zeros((1, 1)))


@renamed_keyword("structure", "outer_loop")
def joint_loop(outer_loop: str, gains: Any, joint: int, q: Sequence[float],
               modes: Sequence[FlexibleMode] | Sequence[Mode], *,
               params: ScaraParameters | None = None,
               delay_s: float = constants.COMPUTATION_DELAY_S) -> tuple[bool, float]:
    """(closed-loop stable, sensitivity peak [dB]) of one joint's sampled loop (1 kHz).

    ``outer_loop``: "pd", "pd_lowpass", "observer_corrector" (decoupled, perfect model) or
    "decentralized" (the robot's own M^-1 diagonal); ``modes`` the joint's flexible modes;
    the peak is +inf for an unstable loop.
    """
    p = ScaraParameters.nominal() if params is None else params
    dec = outer_loop == "decentralized"
    P = sampled_plant(_siso_plant(int(joint), np.asarray(q, dtype=float), _as_modes(modes),
                                  p, dec), _T, delay_s)
    Cj = outer_loop_controller(outer_loop, gains, _T).select(outputs=[joint], inputs=[joint])
    loop = P.series(Cj)
    poles = np.linalg.eigvals(loop.A + loop.B @ np.linalg.solve(np.eye(1) - loop.D, loop.C))
    stable = bool(np.all(np.abs(poles) < 1.0))
    L = -(Cj.frf(_F)[:, 0, 0] * P.frf(_F)[:, 0, 0])
    ms = float(np.max(-20 * np.log10(np.abs(1 + L)))) if stable else math.inf
    return stable, ms


def _ti_pd_peak(joint: int, modes: list[Mode], params: ScaraParameters,
                scale: float = 1.0) -> float:
    # behind a perfect decoupler the rigid part is 1/s^2 everywhere and the modes scale
    # with M_jj(q) / M_jj(extended) <= 1: the extended configuration is the worst
    g = scaled_gains("pd", REPORT_GAINS["pd"], joint, scale)
    return joint_loop("pd", g, joint, CONFIGURATIONS["extended"], modes, params=params)[1]


def participation_for_limit(joint: int, freq_hz: float, damping: float, *,
                            other_modes: Sequence[FlexibleMode] | Sequence[Mode] = (),
                            params: ScaraParameters | None = None,
                            limit_db: float = 6.0) -> float | None:
    """The non-collocated participation c (-0.95 < c < 0) of a mode (freq_hz, damping) that
    puts Table I's PD of ``joint`` exactly at the ``limit_db`` sensitivity limit (fact T).

    None when even c = -0.95 keeps the PD inside the limit (the mode is too high or too
    damped to be Table I's limiting resonance); 0.0 when even c = -1e-4 puts it beyond
    (the rigid loop or ``other_modes`` exceed the limit already: no participation of this
    mode reaches it from below). Bisection to 2^-16 of the bracket (1.4e-5).
    """
    p = ScaraParameters.nominal() if params is None else params
    rest = _as_modes(other_modes)

    def excess(c: float) -> float:
        return _ti_pd_peak(joint, [(freq_hz, damping, c), *rest], p) - limit_db

    lo, hi = -0.95, -1e-4
    if excess(lo) < 0:
        return None
    if excess(hi) > 0:
        return 0.0
    for _ in range(16):
        mid = 0.5 * (lo + hi)
        if excess(mid) > 0:
            lo = mid
        else:
            hi = mid
    return hi


@dataclass(frozen=True)
class FirstModeScan:
    """One row of :func:`scan_first_mode`: a candidate first (non-collocated) mode whose
    participation puts Table I's PD at the limit, and what the other gains make of it.
    Peaks are the worst over the four configurations [dB] (inf: unstable)."""

    joint: str
    freq_hz: float
    damping: float
    participation: float | None
    final_stable: bool
    final_peak_db: float
    decentralized_stable: bool
    decentralized_peak_db: float
    observer_corrector_peak_db: float


def _worst(outer_loop: str, gains: Any, joint: int, modes: list[Mode],
           params: ScaraParameters) -> tuple[bool, float]:
    res = [joint_loop(outer_loop, gains, joint, q, modes, params=params)
           for q in CONFIGURATIONS.values()]
    return all(s for s, _ in res), max(m for _, m in res)


def scan_first_mode(joint: Any, freqs_hz: Sequence[float], dampings: Sequence[float], *,
                    collocated: Sequence[FlexibleMode] | None = None,
                    params: ScaraParameters | None = None) -> list[FirstModeScan]:
    """For each (frequency, damping): the participation that satisfies fact (T) and whether
    the chapter-6 final gains (F), the decentralised PD (J) and the Table I
    observer-corrector (O) then stay stable / within the rule."""
    j = REVOLUTE_JOINTS.index(joint) if isinstance(joint, str) else int(joint)
    name = REVOLUTE_JOINTS[j]
    p = ScaraParameters.nominal() if params is None else params
    coll = _as_modes(TABLE_I_MODES[name][1:] if collocated is None else collocated)
    rows = []
    for z in dampings:
        for f in freqs_hz:
            c = participation_for_limit(j, f, z, other_modes=coll, params=p)
            if c is None:
                rows.append(FirstModeScan(name, f, z, None, False, math.nan, False, math.nan,
                                          math.nan))
                continue
            modes = [(f, z, c), *coll]
            fs, fm = _worst("pd", FINAL_GAINS, j, modes, p)
            ds, dm = _worst("decentralized", DECENTRALIZED_GAINS, j, modes, p)
            _, om = _worst("observer_corrector", REPORT_GAINS["observer_corrector"], j, modes, p)
            rows.append(FirstModeScan(name, f, z, c, fs, fm, ds, dm, om))
    return rows


def _rigid_peaks(joint: int, params: ScaraParameters) -> tuple[float, float]:
    return (_worst("pd", FINAL_GAINS, joint, [], params)[1],
            _worst("decentralized", DECENTRALIZED_GAINS, joint, [], params)[1])


def fit_flexible_model(*, params: ScaraParameters | None = None,
                       freqs_hz: Sequence[float] = tuple(range(20, 205, 5)),
                       dampings: Sequence[float] = (0.03, 0.02, 0.01),
                       max_participation: float = 0.5, peak_slack_db: float = 3.0
                       ) -> dict[str, tuple[FlexibleMode, ...]]:
    """The mode table of the fitted model (the rule in the module docstring).

    Returns ``{joint: (first mode, collocated mode)}`` like
    :data:`~scara_drake.systems.flexible.TABLE_I_MODES`. Raises ``ValueError`` naming the
    joint when no candidate on the grid satisfies (T), (F) and (J).
    """
    p = ScaraParameters.nominal() if params is None else params
    out: dict[str, tuple[FlexibleMode, ...]] = {}
    for j, name in enumerate(REVOLUTE_JOINTS):
        default = _as_modes(TABLE_I_MODES[name])          # start from the Table I set
        coll = default[1:]
        rf, rd = _rigid_peaks(j, p)

        def ok(modes: list[Mode], rf: float = rf, rd: float = rd, j: int = j) -> bool:
            fs, fm = _worst("pd", FINAL_GAINS, j, modes, p)
            ds, dm = _worst("decentralized", DECENTRALIZED_GAINS, j, modes, p)
            return fs and ds and fm <= rf + peak_slack_db and dm <= rd + peak_slack_db

        if ok(default) and abs(_ti_pd_peak(j, default, p) - 6.0) < 0.25:
            out[name] = tuple(TABLE_I_MODES[name])
            continue
        chosen = None
        for f in freqs_hz:
            for z in dampings:
                c = participation_for_limit(j, f, z, other_modes=coll, params=p)
                if c is None or abs(c) > max_participation:
                    continue
                if ok([(f, z, c), *coll]):
                    chosen = FlexibleMode(float(f), float(z), round(float(c), 3))
                    break
            if chosen is not None:
                break
        if chosen is None:
            raise ValueError(f"no first mode for the {name} on the grid satisfies Table I's "
                             f"limit and the stability of the chapter-6 and App. J gains")
        out[name] = (chosen, *TABLE_I_MODES[name][1:])
    return out


@dataclass
class FlexibleModelCheck:
    """Full MIMO check of a flexible model against facts (T), (F), (J), (O).

    ``tuned_pd_wd_hz``: the tuner's largest 6 dB PD (7 % worst-case models per
    configuration, as Tables I.1-I.3) beside Table I's 3.2 / 1.3 / 4.0 Hz;
    ``final_stable`` / ``decentralized_stable``: per configuration (nominal decoupler; the
    final gains also with the configuration's 7 % worst-case model); ``*_peak_db``: per
    joint worst sensitivity peaks; ``observer_corrector_peak_db`` (Table I OC) and
    ``pd_lowpass_peak_db`` (Table I PD + lowpass, which exceed 6 dB for any flexible
    model: the rigid loop already does, with our reading of that structure).
    """

    tuned_pd_wd_hz: tuple[float, float, float]
    final_stable: dict[str, bool]
    final_worst_case_stable: dict[str, bool]
    decentralized_stable: dict[str, bool]
    final_peak_db: tuple[float, float, float]
    decentralized_peak_db: tuple[float, float, float]
    observer_corrector_peak_db: tuple[float, float, float]
    pd_lowpass_peak_db: tuple[float, float, float]
    details: dict[str, Any] = field(default_factory=dict)

    @property
    def table_i_limit_ok(self) -> bool:
        """The tuned PD within 15 % of Table I's (fact T)."""
        rep = REPORT_GAINS["pd"].wd_hz
        return all(abs(w / r - 1) <= 0.15 for w, r in zip(self.tuned_pd_wd_hz, rep,
                                                           strict=True))

    @property
    def passed(self) -> bool:
        return (self.table_i_limit_ok and all(self.final_stable.values())
                and all(self.final_worst_case_stable.values())
                and all(self.decentralized_stable.values())
                and max(self.observer_corrector_peak_db) <= 6.0)

    def rows(self) -> list[list[Any]]:
        """[fact, shoulder, elbow, wrist, the report's, ok] rows for printing."""
        return [
            ["(T) largest 6 dB PD wd [Hz], 7 % worst case", *self.tuned_pd_wd_hz,
             "3.2 / 1.3 / 4.0", self.table_i_limit_ok],
            ["(F) Table 6.1 final gains: sensitivity peak [dB]", *self.final_peak_db,
             "stable on the robot", all(self.final_stable.values())
             and all(self.final_worst_case_stable.values())],
            ["(J) Table J.1 decentralised: sensitivity peak [dB]", *self.decentralized_peak_db,
             "stable, all configurations", all(self.decentralized_stable.values())],
            ["(O) Table I observer-corrector: peak [dB]", *self.observer_corrector_peak_db,
             "<= 6", max(self.observer_corrector_peak_db) <= 6.0],
            ["Table I PD + lowpass: peak [dB]", *self.pd_lowpass_peak_db, "<= 6",
             max(self.pd_lowpass_peak_db) <= 6.0],
        ]


def check_flexible_model(model: FlexibleModel, *, model_error: float = constants.APP_G_ERROR,
                         configurations: Mapping[str, Sequence[float]] | None = None,
                         tune_iterations: int = 12) -> FlexibleModelCheck:
    """Check ``model`` against facts (T), (F), (J), (O) with the full MIMO loop analysis."""
    cfgs = dict(CONFIGURATIONS if configurations is None else configurations)
    nom = ScaraParameters.nominal()
    worst = {}
    for name, q in cfgs.items():
        wc = worst_case_decoupling(model_error, q, params=nom, check_interior=False,
                                   executor="serial")
        worst[name] = nom.perturbed(model_error, wc.signs)
    tuned = tune("pd", configurations=cfgs, model_params=worst, flexible=model,
                 iterations=tune_iterations)
    fin, fin_wc, dec = {}, {}, {}
    peaks: dict[str, np.ndarray] = {k: np.full(3, -math.inf) for k in
                                    ("final", "dec", "oc", "lp")}

    def upd(key: str, la) -> None:
        vals = [jl.sensitivity_peak_db if la.closed_loop_stable else math.inf
                for jl in la.joints]
        peaks[key] = np.maximum(peaks[key], vals)

    peak_only = dict(flexible=model, solve_crossings=False)   # peaks and stability only
    for name, q in cfgs.items():
        a = open_loop(q, outer_loop="pd", gains=FINAL_GAINS, **peak_only)
        fin[name] = a.closed_loop_stable
        upd("final", a)
        b = open_loop(q, outer_loop="pd", gains=FINAL_GAINS, model_params=worst[name],
                      **peak_only)
        fin_wc[name] = b.closed_loop_stable
        upd("final", b)
        d = open_loop(q, outer_loop="decentralized", gains=DECENTRALIZED_GAINS, **peak_only)
        dec[name] = d.closed_loop_stable
        upd("dec", d)
        upd("oc", open_loop(q, outer_loop="observer_corrector", model_params=worst[name],
                            **peak_only))
        upd("lp", open_loop(q, outer_loop="pd_lowpass", model_params=worst[name],
                            **peak_only))

    def t3(x: np.ndarray) -> tuple[float, float, float]:
        return (float(x[0]), float(x[1]), float(x[2]))

    return FlexibleModelCheck(
        tuned_pd_wd_hz=t3(np.array(tuned.gains.wd_hz)), final_stable=fin,
        final_worst_case_stable=fin_wc, decentralized_stable=dec,
        final_peak_db=t3(peaks["final"]), decentralized_peak_db=t3(peaks["dec"]),
        observer_corrector_peak_db=t3(peaks["oc"]), pd_lowpass_peak_db=t3(peaks["lp"]),
        details={"tune": tuned})
