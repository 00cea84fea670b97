"""Assertions for system-level tests of SCARA controllers, in the style of ``numpy.testing``.

A control engineer who changes a gain, a filter or a whole controller diagram asks whether
the system still meets the report's requirements. Each assertion answers one such question
in the report's own terms and, when the answer is no, raises ``AssertionError`` with a
message saying which joint, in which configuration, the value and the bound:

* :func:`assert_tracks` -- a :func:`scara_drake.simulate` run completed (no safety stop of
  section 2.1) and stayed within error and settling bounds (Table 6.4's settling time);
* :func:`assert_decoupled` -- the axes stay decoupled under the App. G worst-case model
  error (the decoupling margin of Tables G.1-G.3);
* :func:`assert_loop_margins` -- section 4.2's loop-shaping rule (sensitivity peak at most
  6 dB) and optional phase-margin and bandwidth bounds on the exact sampled-data loop;
* :func:`assert_requirements` -- the mission's two requirements of section 1.1 (decoupled
  axes; more than 10 Hz bandwidth in any configuration).

Bad arguments raise ``ValueError`` naming the argument, before any computation.

The pytest plugin :mod:`scara_drake.testing.plugin` (registered as a ``pytest11`` entry
point) adds the fixtures ``scara_params``, ``worst_case_model`` and ``closed_loop`` and the
option ``--scara-quick``, which sets :data:`settings` ``.quick``: coarser analysis grids
(see :class:`Settings`). Outside pytest, set ``scara_drake.testing.settings.quick = True``.

Only the package's public API is used (``scara_drake``, ``scara_drake.analysis``,
``scara_drake.simulation``).
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from scara_drake import INERTIAL_FIELDS, REVOLUTE_JOINTS, ScaraParameters, SimulationResult
from scara_drake.analysis import (
    CONFIGURATIONS,
    LoopMargins,
    check_requirements,
    decoupled_plant,
    freqs_log,
    open_loop,
    resonance_grid,
    worst_case_decoupling,
)
from scara_drake.analysis.wiring import wiring_name
from scara_drake.constants import APP_G_ERROR
from scara_drake.simulation import SETTLING_BAND_RAD, settling_start
from scara_drake.validators import as_q, is_real_scalar, renamed_keyword

__all__ = [
    "DECOUPLING_FREQ_HZ",
    "REQUIRED_BANDWIDTH_HZ",
    "SENSITIVITY_PEAK_LIMIT_DB",
    "Settings",
    "assert_decoupled",
    "assert_loop_margins",
    "assert_requirements",
    "assert_tracks",
    "settings",
]

#: Section 4.2, rule 3: the sensitivity peak may be at most 6 dB.
SENSITIVITY_PEAK_LIMIT_DB = 6.0
#: Section 1.1: every axis needs more than 10 Hz bandwidth in any configuration.
REQUIRED_BANDWIDTH_HZ = 10.0
#: App. G judges the decoupling at 10 Hz (Tables G.1-G.3).
DECOUPLING_FREQ_HZ = 10.0

# the sampled-data loop of analysis.open_loop: its own default servo rate, read from its
# signature so that the grids cannot drift from it (the loops, the wiring function's too, are
# open_loop's)
_OPEN_LOOP_DEFAULTS = {k: p.default for k, p in inspect.signature(open_loop).parameters.items()}
_SAMPLE_RATE_HZ = float(_OPEN_LOOP_DEFAULTS["sample_rate_hz"])
#: The configurations the assertions accept: within the +/-320 deg stoppers (section 2.1).
Q_LIMIT = ScaraParameters.q_limit
_FULL_POINTS, _QUICK_POINTS = 800, 200


class Settings:
    """Module-level settings of the assertions (the instance :data:`settings`).

    ``quick`` (False by default; the pytest option ``--scara-quick`` sets it) coarsens the
    analysis grids for fast iteration:

    ========================  =====================================  ======================
    setting                   normal                                 quick
    ========================  =====================================  ======================
    loop FRF grid             800 log-spaced points, 0.1 Hz-Nyquist  200 points
                              (plus 17 across each plant resonance)  (plus the same)
    decoupling worst case     512 corners + interior search          512 corners only
    ========================  =====================================  ======================

    On the coarse grid a sharp resonance's sensitivity peak can be missed by a fraction of
    a dB: use quick runs while iterating, normal runs to sign a design off. Simulations
    (:func:`assert_tracks`) are not affected.
    """

    def __init__(self) -> None:
        self._quick = False

    @property
    def quick(self) -> bool:
        return self._quick

    @quick.setter
    def quick(self, value: bool) -> None:
        if not isinstance(value, bool | np.bool_):
            raise ValueError(f"settings.quick must be True or False, got {value!r}")
        self._quick = bool(value)

    @property
    def loop_freqs_hz(self) -> np.ndarray:
        """The frequency grid [Hz] of the loop analyses (up to just below Nyquist)."""
        n = _QUICK_POINTS if self._quick else _FULL_POINTS
        return freqs_log(0.1, 0.5 * _SAMPLE_RATE_HZ * 0.999, n)

    def loop_grid_hz(self, q: Any) -> np.ndarray:
        """:attr:`loop_freqs_hz` plus 17 points across the half-power band of every lightly
        damped resonance of the decoupled plant at ``q`` (the grid of
        :func:`scara_drake.analysis.open_loop`, which is this one at 800 points): a
        sensitivity peak at a flexible mode is 2 zeta f wide, far narrower than the log
        grid's step, and the plain grid missed Table I.1's PD elbow peak at the extended
        configuration by 0.8 dB (5.44 against 6.22 dB)."""
        n = _QUICK_POINTS if self._quick else _FULL_POINTS
        return resonance_grid(decoupled_plant(as_q(q), flexible=True),
                              0.5 * _SAMPLE_RATE_HZ * 0.999, n)

    @property
    def decoupling_interior_search(self) -> bool:
        """Whether :func:`assert_decoupled` also searches the error box's interior."""
        return not self._quick

    def __repr__(self) -> str:
        return f"Settings(quick={self._quick})"


#: The settings the assertions read (``settings.quick = True`` for coarse grids).
settings = Settings()


# --------------------------------------------------------------------------- arguments
def _number(name: str, value: Any, *, positive: bool = False, allow_none: bool = True
            ) -> float | None:
    if value is None and allow_none:
        return None
    if not is_real_scalar(value):
        raise ValueError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or (positive and v <= 0):
        raise ValueError(f"{name} must be a {'positive' if positive else 'finite'} number, "
                         f"got {value!r}")
    return v


def _joint_index(name: str, value: Any) -> int:
    if isinstance(value, str) and value in REVOLUTE_JOINTS:
        return REVOLUTE_JOINTS.index(value)
    if isinstance(value, int | np.integer) and not isinstance(value, bool) \
            and 0 <= int(value) < 3:
        return int(value)
    raise ValueError(f"{name} must name a joint {REVOLUTE_JOINTS} or index 0-2, got {value!r}")


def _joints(joints: Any) -> list[int]:
    if joints is None:
        return [0, 1, 2]
    if isinstance(joints, str | int | np.integer):
        return [_joint_index("joints", joints)]
    try:
        items = list(joints)
    except TypeError:
        raise ValueError(f"joints must be a joint name, an index or a list of them, got "
                         f"{joints!r}") from None
    if not items:
        raise ValueError("joints is empty")
    return sorted({_joint_index("joints", j) for j in items})


def _per_joint(name: str, value: Any) -> list[float | None]:
    """A bound for each joint: None, one number for all, 3 numbers (shoulder, elbow, wrist)
    or a mapping {joint: number}."""
    if value is None:
        return [None] * 3
    if isinstance(value, Mapping):
        out: list[float | None] = [None] * 3
        for k, v in value.items():
            out[_joint_index(f"{name} key", k)] = _number(f"{name}[{k!r}]", v, positive=True,
                                                          allow_none=False)
        return out
    if isinstance(value, str):
        raise ValueError(f"{name} must be a number, 3 numbers or {{joint: number}}, got "
                         f"{value!r}")
    if np.ndim(value) == 0:
        v = _number(name, value, positive=True, allow_none=False)
        return [v, v, v]
    items = list(value)
    if len(items) != 3:
        raise ValueError(f"{name} needs one bound per joint {REVOLUTE_JOINTS}, got {value!r}")
    return [_number(f"{name}[{j}]", v, positive=True, allow_none=False)
            for j, v in enumerate(items)]


def _configurations(q: Any) -> list[tuple[str, np.ndarray]]:
    """(label, q) pairs from one configuration, a list of them, a name of
    :data:`scara_drake.analysis.CONFIGURATIONS` or a mapping {label: q}."""
    if isinstance(q, str):
        q = [q]
    if isinstance(q, Sequence | np.ndarray) and len(q) == 0:
        raise ValueError("q is empty")
    if isinstance(q, Mapping):
        if not q:
            raise ValueError("q is empty")
        return [(str(k), as_q(v, f"q[{k!r}]", Q_LIMIT)) for k, v in q.items()]
    try:
        single = np.asarray(q, dtype=float).ndim == 1
    except (TypeError, ValueError):
        single = False
    if single:
        qv = as_q(q, "q", Q_LIMIT)
        return [(_fmt_q(qv), qv)]
    try:
        items = list(q)
    except TypeError:
        raise ValueError(f"q must be a configuration (3 angles [rad]), a list of them or a "
                         f"name of {sorted(CONFIGURATIONS)}, got {q!r}") from None
    if not items:
        raise ValueError("q is empty")
    out = []
    for k, item in enumerate(items):
        if isinstance(item, str):
            if item not in CONFIGURATIONS:
                raise ValueError(f"unknown configuration {item!r}; named ones: "
                                 f"{sorted(CONFIGURATIONS)}")
            qv = np.asarray(CONFIGURATIONS[item], dtype=float)
            out.append((f"{item} {_fmt_q(qv)}", qv))
        else:
            qv = as_q(item, f"q[{k}]", Q_LIMIT)
            out.append((_fmt_q(qv), qv))
    return out


def _params(name: str, value: Any) -> ScaraParameters | None:
    if value is not None and not isinstance(value, ScaraParameters):
        raise ValueError(f"{name} must be a ScaraParameters or None, got {type(value).__name__}")
    return value


def _fmt_q(q: np.ndarray) -> str:
    return "q = [" + ", ".join(f"{math.degrees(v):.1f}" for v in q) + "] deg"


def _fail(header: str, failures: list[str]) -> None:
    if failures:
        raise AssertionError(header + "\n  " + "\n  ".join(failures))


# --------------------------------------------------------------------------- tracking
def assert_tracks(result: SimulationResult, *, max_error_rad: Any = None,
                  max_error_counts: Any = None, settling_time_s: Any = None,
                  joints: Any = None) -> None:
    """Assert that a simulation completed and tracked its motion within the bounds.

    Checks, for each joint in ``joints`` (all three by default):

    * the run completed: no safety stop of section 2.1 ended it (tracking error beyond the
      loop's ``error_bound_rad`` -- the brake clamps --, a joint at its +/-320 deg stopper,
      divergence); a stopped run fails with the stop's reason, joint and time;
    * max |e| <= ``max_error_rad`` [rad] and <= ``max_error_counts`` [encoder counts], with
      e = q_ref - q the measured dynamic error of Tables 4.1 and 6.4;
    * the settling time <= ``settling_time_s`` [s], by Table 6.4's definition: from the
      moment the commanded velocity becomes zero until |e| stays below 8e-5 rad (on the
      report's encoder at most 50 counts) for the rest of the record. A joint still outside
      the band at the end of the record fails (simulate longer with
      ``simulate(loop, duration=...)``). With several stops (a MoveSequence) every stop
      is bounded on its own window (``SimulationResult.stop_metrics``: until the next
      move starts; the last as ``metrics``): an earlier stop fails with a settling time
      beyond the bound, or none within a dwell at least the bound long; one whose dwell
      is shorter and that has not settled by its end cannot be judged and is skipped
      (until audit 13 only the last stop was bounded).

    Each bound is None (not checked), one number for every joint, three numbers (shoulder,
    elbow, wrist) or a mapping ``{"elbow": 1e-3}``. With no bound only the completed status
    is asserted.

    Raises
    ------
    AssertionError
        Listing every violated bound: joint, value, bound, and where (time and reference
        configuration of the largest error; the settling window).
    ValueError
        ``result`` not a :class:`scara_drake.SimulationResult`, a bound not positive and
        finite, an unknown joint.
    """
    if not isinstance(result, SimulationResult):
        raise ValueError(f"result must be a SimulationResult from scara_drake.simulate, got "
                         f"{type(result).__name__}")
    idx = _joints(joints)
    b_rad = _per_joint("max_error_rad", max_error_rad)
    b_counts = _per_joint("max_error_counts", max_error_counts)
    b_settle = _per_joint("settling_time_s", settling_time_s)
    loop = result.closed_loop
    what = f"closed loop {loop.outer_loop!r} on {type(loop.motion).__name__}"
    if not result.status.completed:
        st = result.status
        raise AssertionError(f"{what}: the simulation did not complete -- safety stop "
                             f"{st.reason!r}{f' ({st.joint})' if st.joint else ''}: {st.message}")
    counts_per_rad = loop.options.encoder_counts_per_rev / (2 * math.pi)
    metrics = result.metrics()
    err = result.error
    failures: list[str] = []
    for j in idx:
        name = REVOLUTE_JOINTS[j]
        m = metrics[name]
        k = int(np.argmax(np.abs(err[:, j]))) if err.shape[0] else 0
        where = (f"at t = {result.t[k]:.3f} s, q_ref {_fmt_q(result.q_ref[k])[2:]}"
                 if err.shape[0] else "empty record")
        if b_rad[j] is not None and m["max_error_rad"] > b_rad[j]:
            failures.append(f"{name}: max tracking error {m['max_error_rad']:.4g} rad "
                            f"({m['max_error_counts']:.0f} counts) exceeds max_error_rad = "
                            f"{b_rad[j]:.4g} rad; {where}")
        if b_counts[j] is not None and m["max_error_counts"] > b_counts[j]:
            failures.append(f"{name}: max tracking error {m['max_error_counts']:.0f} counts "
                            f"({m['max_error_rad']:.4g} rad) exceeds max_error_counts = "
                            f"{b_counts[j]:g} counts; {where}")
        if b_settle[j] is not None:
            failures += _earlier_stops_failures(result, j, b_settle[j])
            failures += _settling_failure(result, j, m["settling_time_s"], b_settle[j],
                                          counts_per_rad)
    _fail(f"{what}: {len(failures)} tracking bound(s) violated:", failures)


def _earlier_stops_failures(result: SimulationResult, j: int, bound: float) -> list[str]:
    """The stops before the last of a motion with several (``stop_metrics()``, each on its
    window up to the next move's start): a settling time beyond ``bound``, or none within
    a dwell at least ``bound`` long (audit 13: only the last stop was bounded, so a joint
    that never settled between moves passed). A stop whose dwell is shorter than the
    bound and that has not settled by its end cannot be judged and is skipped."""
    motion = result.closed_loop.motion
    stops = np.atleast_1d(motion.commanded_velocity_zero_time()) \
        if hasattr(motion, "commanded_velocity_zero_time") else np.zeros(0)
    if stops.size < 2 or not result.status.completed:
        return []
    starts = [mv.t_start for mv in getattr(motion, "moves", ()) if mv.duration > 0]
    per_stop = result.stop_metrics()
    name = REVOLUTE_JOINTS[j]
    out = []
    for k in range(stops.size - 1):
        settling = per_stop[k][name]["settling_time_s"]
        where = f"at stop {k + 1} of {stops.size} (t = {float(stops[k]):.3f} s)"
        if settling is not None and settling > bound:
            out.append(f"{name}: settling time {settling:.3f} s {where} exceeds "
                       f"settling_time_s = {bound:g} s")
        elif settling is None and len(starts) == stops.size:
            dwell = starts[k + 1] - float(stops[k])
            if dwell >= bound:
                out.append(f"{name}: did not settle (|e| < {SETTLING_BAND_RAD:g} rad) {where} "
                           f"within its {dwell:.3f} s dwell, before the next move; bound "
                           f"settling_time_s = {bound:g} s")
    return out


def _settling_failure(result: SimulationResult, j: int, settling: float | None,
                      bound: float, counts_per_rad: float) -> list[str]:
    name = REVOLUTE_JOINTS[j]
    band = (f"|e| < {SETTLING_BAND_RAD:g} rad = "
            f"{SETTLING_BAND_RAD * counts_per_rad:.4g} counts, Table 6.4")
    t_stop = settling_start(result.closed_loop.motion)
    if settling is None:
        t_end = float(result.t[-1]) if result.t.size else 0.0
        if t_end < t_stop:
            return [f"{name}: cannot judge settling: the record ends at t = {t_end:.3f} s, "
                    f"before the commanded velocity becomes zero at t = {t_stop:.3f} s "
                    f"(simulate longer)"]
        e_end = abs(float(result.error[-1, j])) * counts_per_rad
        return [f"{name}: did not settle ({band}) by the end of the record at t = "
                f"{t_end:.3f} s ({t_end - t_stop:.3f} s after the commanded velocity became "
                f"zero at t = {t_stop:.3f} s; |e| = {e_end:.0f} counts there); bound "
                f"settling_time_s = {bound:g} s"]
    if settling > bound:
        return [f"{name}: settling time {settling:.3f} s (from t = {t_stop:.3f} s, commanded "
                f"velocity zero, until {band}) exceeds settling_time_s = {bound:g} s"]
    return []


# --------------------------------------------------------------------------- decoupling
def assert_decoupled(q: Any, *, error: float = APP_G_ERROR, margin_db: float = 0.0,
                     plant_params: ScaraParameters | None = None,
                     model_params: ScaraParameters | None = None,
                     flexible: Any = False) -> None:
    """Assert that the axes stay decoupled under the App. G worst-case model error.

    App. G.1: every one of the nine inertial parameters (m, I, L of each link) of the
    decoupler's model is off by ``+/- error`` (0.07: the report's 7 %), all 512 sign
    corners are evaluated, and the worst one counts. The decoupling margin of input i is
    min over outputs j != i of |G_ii| / |G_ji| at 10 Hz in dB (how far the other joints
    stay below the actuated one: "8 dB gain difference" at 7 % in Tables G.1-G.2); a margin
    <= 0 dB means the decoupling is lost. Passes when the worst margin exceeds
    ``margin_db`` in every configuration.

    q: one configuration [rad] (3,), a list of them, names of
        :data:`scara_drake.analysis.CONFIGURATIONS` ("extended", "folded", ...) or a mapping
        {label: q}.
    plant_params: the true robot (nominal when None), e.g. ``nominal.with_payload(0.5,
        0.25)`` for a payload the decoupler does not know (App. G.2, Table G.3);
        model_params: the decoupler's model before the error (``plant_params`` when None).
    flexible: add the section-2.4 resonances (True or a FlexibleModel).

    Without :data:`settings` ``.quick`` the interior of the error box is searched too
    (a point inside can be worse than every corner); the smaller margin counts.

    Raises
    ------
    AssertionError
        Per failing configuration: the input and output joints of the worst pair, the
        margin and the bound, and the worst sign pattern of the model error.
    ValueError
        Bad configuration, ``error`` outside [0, 1), non-finite ``margin_db``, parameters
        that are not ScaraParameters, a bad ``flexible``.
    """
    configs = _configurations(q)
    err = _number("error", error, allow_none=False)
    if not 0.0 <= err < 1.0:
        raise ValueError(f"error must be a relative model error in [0, 1), got {error!r}")
    bound = _number("margin_db", margin_db, allow_none=False)
    plant_params = _params("plant_params", plant_params)
    model_params = _params("model_params", model_params)
    failures = []
    for label, qv in configs:
        wc = worst_case_decoupling(err, qv, freq_hz=DECOUPLING_FREQ_HZ, params=plant_params,
                                   model_params=model_params, flexible=flexible,
                                   executor="serial",
                                   check_interior=settings.decoupling_interior_search)
        interior = wc.interior_margin_db if wc.interior_worse else None
        margin = wc.margin_db if interior is None else min(wc.margin_db, interior)
        if margin > bound:
            continue
        i = int(np.argmin(wc.per_input_margin_db))
        others = [j for j in range(3) if j != i]
        o = others[int(np.argmax([wc.gains_db[j, i] for j in others]))]
        pattern = ", ".join(f"{f} {'+' if s > 0 else '-'}{100 * err:g} %"
                            for f, s in zip(INERTIAL_FIELDS, wc.signs, strict=True))
        inp, out = REVOLUTE_JOINTS[i], REVOLUTE_JOINTS[o]
        rel = f"only {wc.margin_db:.1f} dB below" if wc.margin_db > 0 \
            else f"{-wc.margin_db:.1f} dB above"
        line = (f"at {label}: the {out} responds to the {inp} input {rel} the {inp} itself "
                f"at {wc.gains_freq_hz:g} Hz (decoupling margin {wc.margin_db:.1f} dB, bound > "
                f"{bound:g} dB) with the worst-case model error ({pattern})")
        if interior is not None:
            line += f"; inside the error box it drops to {interior:.1f} dB"
        failures.append(line)
    _fail(f"decoupling lost under a {100 * err:g} % worst-case model error (App. G) in "
          f"{len(failures)} of {len(configs)} configuration(s):", failures)


# --------------------------------------------------------------------------- loop shaping
@dataclass(frozen=True)
class _Loop:
    """A loop for :func:`assert_loop_margins`; ``bandwidth_hz`` per joint by
    :func:`scara_drake.analysis.margins.closed_loop_bandwidth` (the grid's first frequency
    when |T| is below 1/sqrt 2 there already: ``LoopMargins.bandwidth_hz`` is None then,
    which the check read as 'above the grid' until 2026-12-24, so a 0.02 Hz PD passed
    ``min_bandwidth_hz = 10``; None, above the grid, only when |T| never falls below)."""

    stable: bool
    margins: tuple[LoopMargins, LoopMargins, LoopMargins]
    bandwidth_hz: tuple[float | None, float | None, float | None]
    top_hz: float


def _loop(q: np.ndarray, outer_loop: str | Callable, gains: Any, f: np.ndarray) -> _Loop:
    """:func:`scara_drake.analysis.open_loop` of a structure or a wiring function (which it
    linearises, :func:`scara_drake.analysis.wiring.wiring_controller`) on the grid f."""
    la = open_loop(q, outer_loop=outer_loop, gains=gains, freqs_hz=f)
    margins = tuple(jl.margins for jl in la.joints)     # peaks refined between the points
    return _Loop(la.closed_loop_stable, margins, tuple(jl.bandwidth_hz for jl in la.joints),
                 float(f[-1]))


def _smallest_phase_margin(m: Any) -> tuple[float, float | None, float]:
    """The phase margin a loop's robustness rests on, its crossover and its signed value:
    the smallest |180 + angle L| over ALL unity-gain crossings (a lightly damped mode above
    crossover lifts |L| through 0 dB again, each crossing a point of the Nyquist curve on
    the unit circle, 2 |sin(PM / 2)| from -1; python-control's ``stability_margins`` picks
    the same crossing and returns its signed margin), not only the first crossing's
    ``phase_margin_deg``; (inf, None, inf) without one."""
    pms = [abs(p) for p in m.phase_margins_deg]
    if not pms:
        return m.phase_margin_deg, m.crossover_hz, m.phase_margin_deg
    k = int(np.argmin(pms))
    return pms[k], m.crossovers_hz[k], float(m.phase_margins_deg[k])


@renamed_keyword("structure", "outer_loop")
def assert_loop_margins(q: Any, *, outer_loop: str | Callable, gains: Any = None,
                        sensitivity_peak_db: float = SENSITIVITY_PEAK_LIMIT_DB,
                        min_phase_margin_deg: float | None = None,
                        min_bandwidth_hz: float | None = None) -> None:
    """Assert section 4.2's loop-shaping rule on the exact sampled-data loop of each joint.

    Section 4.2 shapes each decoupled joint's loop by: stabilise; the largest possible
    crossover; a sensitivity peak max |1/(1 + L)| of at most 6 dB. The loop is
    :func:`scara_drake.analysis.open_loop`'s: the decoupled plant (perfect decoupler, with
    the section-2.4 flexible modes) behind the ZOH and the App. M computation delay at
    1 kHz, in series with the outer loop, L = -C P, broken at the decoupler input.
    Checked per joint and configuration:

    * the MIMO closed loop is stable;
    * sensitivity peak <= ``sensitivity_peak_db`` (6 dB): max |1/(1 + L)| over frequency,
      the grid's three largest local maxima refined on the exact loop
      (:func:`scara_drake.analysis.refine_sensitivity_peak`: a lightly damped mode's peak
      falls between any grid's points);
    * phase margin >= ``min_phase_margin_deg`` (when given): the smallest |PM| over every
      unity-gain crossing of |L| (a lightly damped mode can lift |L| through 0 dB again
      above the first crossover; until 2026-12-24 only the first crossing counted); a
      crossing's negative margin is named with its sign (``phase_margins_deg``'s);
    * closed-loop bandwidth (|T| = |L / (1 + L)| = 1/sqrt 2) >= ``min_bandwidth_hz`` (when
      given; a loop whose |T| stays above -3 dB up to Nyquist counts as that frequency).

    q: one configuration [rad], a list, names of
        :data:`scara_drake.analysis.CONFIGURATIONS` or a mapping {label: q}.
    outer_loop: "pd", "pd_lowpass", "observer_corrector", "decentralized" -- or your own
        wiring function (the ``outer_loop`` callable of :func:`scara_drake.build_closed_loop`;
        its blocks must be discrete and scalar-convertible, it is linearised around zero).
    gains: the outer loop's gains (Tables I.1-I.3 when None; passed to a wiring function).

    The frequency grid follows :data:`settings` (800 points, 200 when quick, plus points
    across every plant resonance: :meth:`Settings.loop_grid_hz`).

    Raises
    ------
    AssertionError
        Each violated bound: joint, configuration, value (and where: frequency), bound.
    ValueError
        Bad configuration, unknown outer-loop name, gains of the wrong kind, bounds that are not
        finite numbers.
    """
    configs = _configurations(q)
    custom = callable(outer_loop)
    if not custom and not isinstance(outer_loop, str):
        raise ValueError(f"outer_loop must be an outer-loop name or a wiring function, got "
                         f"{outer_loop!r}")
    limit = _number("sensitivity_peak_db", sensitivity_peak_db, positive=True,
                    allow_none=False)
    pm_min = _number("min_phase_margin_deg", min_phase_margin_deg)
    bw_min = _number("min_bandwidth_hz", min_bandwidth_hz, positive=True)
    name = wiring_name(outer_loop) if custom else outer_loop
    failures = []
    for label, qv in configs:
        f = settings.loop_grid_hz(qv)
        loop = _loop(qv, outer_loop, gains, f)
        if not loop.stable:
            failures.append(f"at {label}: the closed loop is UNSTABLE (poles outside the unit "
                            f"circle); the margins are meaningless")
            continue
        for j, m in enumerate(loop.margins):
            joint = REVOLUTE_JOINTS[j]
            if m.sensitivity_peak_db > limit:
                failures.append(f"{joint} at {label}: sensitivity peak "
                                f"{m.sensitivity_peak_db:.2f} dB at "
                                f"{m.sensitivity_peak_hz:.1f} Hz exceeds sensitivity_peak_db "
                                f"= {limit:g} dB (section 4.2: at most 6 dB)")
            pm, fc, signed = _smallest_phase_margin(m)
            if pm_min is not None and pm < pm_min:
                xo = f" at the {fc:.1f} Hz crossover" if fc else ""
                many = len(m.crossovers_hz)
                # a negative margin keeps its sign (phase_margins_deg's, python-control's)
                value = f"{signed:.1f} deg (|PM| {pm:.1f} deg)" if signed < 0 else \
                    f"{pm:.1f} deg"
                of = f" (the smallest |PM| of its {many} unity-gain crossings)" if many > 1 \
                    else ""
                failures.append(f"{joint} at {label}: phase margin {value}{xo}{of} is "
                                f"below min_phase_margin_deg = {pm_min:g} deg")
            bw = loop.bandwidth_hz[j]
            bw = loop.top_hz if bw is None else bw
            if bw_min is not None and bw < bw_min:
                failures.append(f"{joint} at {label}: closed-loop bandwidth {bw:.2f} Hz is "
                                f"below min_bandwidth_hz = {bw_min:g} Hz")
    _fail(f"loop shaping of {name!r} (section 4.2): {len(failures)} bound(s) violated:",
          failures)


# --------------------------------------------------------------------------- requirements
@renamed_keyword("structure", "outer_loop")
def assert_requirements(outer_loop: str | Callable, gains: Any = None, *,
                        error: float = APP_G_ERROR,
                        configurations: Mapping[str, Sequence[float]] | None = None,
                        plant_params: Any = None,
                        min_bandwidth_hz: float = REQUIRED_BANDWIDTH_HZ,
                        freq_hz: float = DECOUPLING_FREQ_HZ,
                        **open_loop_kw: Any) -> None:
    """Assert the mission's two requirements (section 1.1) for a design.

    Section 1.1 asks (1) the three axes decoupled and (2) each axis's bandwidth above 10 Hz
    in any configuration. :func:`scara_drake.analysis.check_requirements` judges them in
    the report's four configurations (extended, folded, [90, 90, -90], [45, 45, 45] deg):
    (1) the App. G worst-case decoupling margin at 10 Hz for a 7 % model error is positive
    (for "decentralized", which has no decoupler, the robot's own coupling, App. B); (2)
    every joint's closed-loop bandwidth with that configuration's worst-case decoupler model
    exceeds 10 Hz, and the loop is stable.

    outer_loop: "pd", "pd_lowpass", "observer_corrector" or "decentralized" -- or your own
    wiring function (the ``outer_loop`` callable of :func:`scara_drake.build_closed_loop`,
    linearised as :func:`scara_drake.analysis.open_loop` does; it is called with ``gains``
    as given, None included); gains: the outer_loop's gains (Tables I.1-I.3 / J.1 when
    None). The keywords are check_requirements' and go to it: ``error``, ``configurations``
    (name -> q), ``plant_params``, ``min_bandwidth_hz``, ``freq_hz`` and open_loop's
    (``flexible``, ``sample_rate_hz``, ``delay_s``, ``freqs_hz``; an Arm's ``hardware``,
    ``n_freqs``); the messages quote the values used. The frequency grid follows
    :data:`settings` unless ``freqs_hz`` is given. The report's own observer-corrector
    gains (Table I.2) fail: the elbow reaches about 7 Hz at [45, 45, 45] deg.

    Raises
    ------
    AssertionError
        Naming each requirement missed: joint, configuration, value and the bound.
    ValueError
        Unknown outer-loop name, a callable that is no wiring function, gains of the wrong
        kind, a keyword check_requirements refuses.
    """
    custom = callable(outer_loop)
    if not custom and not isinstance(outer_loop, str):
        raise ValueError(f"outer_loop must be an outer-loop name ('pd', 'pd_lowpass', "
                         f"'observer_corrector', 'decentralized') or a wiring function, got "
                         f"{outer_loop!r}")
    arm = plant_params is not None and not isinstance(plant_params, ScaraParameters)
    if not arm:
        open_loop_kw.setdefault("freqs_hz", settings.loop_freqs_hz)
    rep = check_requirements(outer_loop, gains, error=error, configurations=configurations,
                             plant_params=plant_params, min_bandwidth_hz=min_bandwidth_hz,
                             freq_hz=freq_hz, **open_loop_kw)
    configs = CONFIGURATIONS if configurations is None else configurations
    joints = getattr(rep, "joint_names", REVOLUTE_JOINTS)
    floor = float(min_bandwidth_hz)
    unstable = list(rep.unstable_configurations)     # the MIMO loop unstable there
    decentralized = outer_loop == "decentralized"
    pct = f"{100 * float(error):.4g} %"
    coupling = "the robot's own coupling, no decoupler (App. B)" if decentralized \
        else f"{pct} model error, App. G"
    model = "the nominal robot" if decentralized else f"the {pct} worst-case decoupler model"
    failures = []
    if not rep.decoupled:
        cfg = rep.worst_decoupling_configuration
        failures.append(f"requirement 1, decoupled axes: the worst-case decoupling margin "
                        f"is {rep.worst_decoupling_margin_db:.1f} dB at {cfg} "
                        f"({_fmt_q(np.asarray(configs[cfg], float))}; {coupling}, "
                        f"{float(freq_hz):g} Hz); it must be above 0 dB")
    for j, joint in enumerate(joints):
        bw, cfg = rep.min_bandwidth_hz[j], rep.worst_bandwidth_configuration[j]
        if cfg not in unstable and not bw > floor:
            failures.append(f"requirement 2, bandwidth > {floor:g} Hz: "
                            f"the {joint}'s closed-loop bandwidth is {bw:.1f} Hz at {cfg} "
                            f"({_fmt_q(np.asarray(configs[cfg], float))}) with {model}")
    for cfg in unstable:
        failures.append(f"requirement 2: the closed loop is UNSTABLE at {cfg} "
                        f"({_fmt_q(np.asarray(configs[cfg], float))}) with {model}")
    name = wiring_name(outer_loop) if custom else outer_loop
    what = name if gains is None else f"{name} with the given gains"
    _fail(f"{what} misses the requirements of section 1.1:", failures)
