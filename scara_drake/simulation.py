"""Time-domain simulation of a closed loop, with the safety stops of section 2.1.

:func:`simulate` advances the diagram in short chunks and after each one checks the logged
signals: a tracking error beyond the bound (the brake clamps lock the links), a joint at its
+/-320 deg stopper, a non-finite state, or a limit cycle at the DAC's limits
(:mod:`scara_drake.limit_cycle`) end the run with a :class:`SimulationStatus` saying which
joint and when; the result is cut at that instant instead of running on.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator

from .arm import position_limits
from .arm_loop import ArmClosedLoop, joint_value_text
from .constants import DAC_MAX_COUNTS, DAC_MIN_COUNTS
from .diagrams import ClosedLoop
from .limit_cycle import DacLimitCycle, reference_phase
from .parameters import REVOLUTE_JOINTS
from .progress import ProgressLike, make_progress
from .settling import (
    SETTLING_BAND_RAD,
    SETTLING_THRESHOLD_COUNTS,
    settling_start,
    settling_time,
)
from .sim_record import before_first_stop
from .sim_record import derived_signals as _derived_signals
from .systems.decoupler import set_decoupler_bps
from .systems.plant import MAX_PLANT_STEP_S as _MAX_PLANT_STEP_S
from .systems.plant import fixed_step_s
from .trajectory import motion_end
from .trajectory._common import MAX_DURATION_S as _MAX_DURATION_S

__all__ = ["ArmSimulationResult", "SimulationStatus", "SimulationResult", "simulate",
           "simulate_arm", "settling_time", "settling_start", "plant_step_s", "advance_times",
           "MAX_PLANT_STEP_S", "SETTLING_BAND_RAD", "SETTLING_THRESHOLD_COUNTS",
           "MAX_DURATION_S", "LONG_RUN_S"]

#: Longest run :func:`simulate` accepts [s simulated] (defined with the motions, which it
#: also bounds): ten minutes, about half a minute of wall time at 20x real time; the signals
#: are logged at the servo rate (some 30 values per sample: 0.25 MB per simulated second at
#: 1 kHz, 150 MB for the longest run at 1 kHz and 600 MB at 4 kHz). Longer experiments are
#: runs of their own.
MAX_DURATION_S = _MAX_DURATION_S
#: The longest fixed RK2 step of the plant [s] (:func:`plant_step_s`): the report's 1 ms.
MAX_PLANT_STEP_S = _MAX_PLANT_STEP_S
#: Runs at least this long [s simulated] show a progress line by default (on a terminal).
LONG_RUN_S = 30.0


@dataclass(frozen=True)
class SimulationStatus:
    """How a run ended: ``completed`` or the safety stop that ended it (``diverged``: the
    state turned non-finite, Drake gave up, or the DAC's saturation held an unstable loop
    in a limit cycle, :mod:`scara_drake.limit_cycle`)."""

    completed: bool
    reason: str = "completed"  # "completed" | "error_bound" | "joint_limit" | "diverged"
    joint: str | None = None
    time: float | None = None
    message: str = ""

    def __str__(self) -> str:
        if self.completed:
            return "completed"
        return f"{self.reason}: {self.message}"


@dataclass
class SimulationResult:
    """Time series at the servo rate ([time, joint] arrays) and the run's status.

    Sample n is taken at servo time ``t[n] = n T`` (the encoders are read the computation
    delay before that actuation instant). ``q`` is what the encoders measured (rad),
    ``q_true`` / ``qd_true`` the rigid plant's angle and velocity at the sample,
    ``error = q_ref - q`` (the report's dynamic error, measured); ``tau`` the torque
    computed from the sample [N m] (acting from ``t[n]`` on), ``dac_counts`` its DAC
    value; velocity signals ``qd_raw``, ``qd_lowpass``, ``qd_observed``, ``qd_substitute``
    where the structure has them.
    """

    t: np.ndarray
    signals: dict[str, np.ndarray]
    status: SimulationStatus
    closed_loop: ClosedLoop
    wall_time_s: float = 0.0
    _metrics: dict | None = field(default=None, repr=False)

    def __getattr__(self, name: str) -> np.ndarray:
        signals = self.__dict__.get("signals", {})
        if name in signals:
            return signals[name]
        raise AttributeError(f"{type(self).__name__} has no signal {name!r}; available: "
                             f"{sorted(signals)}")

    @property
    def error(self) -> np.ndarray:
        return self.signals["q_ref"] - self.signals["q"]

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        span = float(self.t[-1] - self.t[0]) if self.t.size else 0.0
        return span / self.wall_time_s if self.wall_time_s > 0 else math.inf

    def metrics(self) -> dict[str, dict[str, float | bool | None]]:
        """Per joint: max/rms error, settling time (Table 6.4's definition), peak torque, DAC
        saturation.

        ``settling_time_s``: from the last instant the commanded velocity becomes zero
        (:func:`settling_start`; the end of the move for a motion without stop times) until
        |e| stays smaller than :data:`SETTLING_BAND_RAD` (8e-5 rad, section 6.4: 50.93 of the
        report's 4,000,000 counts per revolution) for the rest of the run
        (:func:`settling_time`; the report says "until the error is within" 50 counts,
        which we read as entering the band for good); None if it never settles within the
        run or the run was stopped by a safety stop. ``dac_saturated`` is None when the DAC
        is not modelled (``dac=False``).
        """
        if self._metrics is not None:
            return self._metrics
        cl = self.closed_loop
        counts_per_rad = cl.options.encoder_counts_per_rev / (2 * math.pi)
        thr = SETTLING_BAND_RAD
        e = self.error
        t_stop = settling_start(cl.motion)
        out: dict[str, dict[str, float | bool | None]] = {}
        counts = self.signals.get("dac_counts")
        for j, name in enumerate(REVOLUTE_JOINTS):
            ej = e[:, j]
            settling = settling_time(self.t, ej, t_stop, thr) if self.status.completed \
                else None
            # the 16-bit limits only exist when the DAC is modelled
            sat = None if not cl.options.dac or counts is None else bool(np.any(
                (counts[:, j] >= DAC_MAX_COUNTS) | (counts[:, j] <= DAC_MIN_COUNTS)))
            out[name] = {
                "max_error_rad": float(np.max(np.abs(ej))) if ej.size else 0.0,
                "max_error_counts": float(np.max(np.abs(ej)) * counts_per_rad) if ej.size
                else 0.0,
                "rms_error_rad": _rms(ej),
                "settling_time_s": settling,
                "peak_torque_Nm": float(np.max(np.abs(self.signals["tau"][:, j])))
                if ej.size else 0.0,
                "dac_saturated": sat,
            }
        self._metrics = out
        return out

    def stop_metrics(self) -> list[dict[str, dict[str, float | None]]]:
        """Per stop of a motion with several (``commanded_velocity_zero_time()``, e.g. a
        MoveSequence), each on its own window, in the order of the stops: per joint
        ``max_error_rad`` from the previous stop's window end to this one's and
        ``settling_time_s`` (Table 6.4's measure, as :meth:`metrics`) within it; a window
        ends at the next move's ``t_start`` (a jerk-limited move starts at rest), else at the
        first sample moving again, or with the record. None where the joint is still outside
        the band at the window's end (or the run stopped early), and for a stop without a
        dwell (the next move starts at its instant: the window holds no sample after the
        stop, so no settling can be read); ``max_error_rad`` None for a window the record
        never reached (a run stopped before it; until 2026-12-25 0.0, which read as perfect
        tracking). :meth:`metrics`: last stop."""
        cl = self.closed_loop
        thr = SETTLING_BAND_RAD
        stops = np.atleast_1d(cl.motion.commanded_velocity_zero_time()) \
            if hasattr(cl.motion, "commanded_velocity_zero_time") else np.zeros(0)
        starts = [m.t_start - 1e-9 for m in getattr(cl.motion, "moves", ()) if m.duration > 0]
        moving = np.any((self.signals["qd_ref"] != 0.0) | (self.signals["qdd_ref"] != 0.0), 1)
        out, begin = [], -math.inf
        for k, t_stop in enumerate(stops):
            later = np.nonzero((self.t > t_stop + 1e-12) & moving)[0]
            end = (starts + [math.inf])[k + 1] if len(starts) == len(stops) \
                else float(self.t[later[0]]) if later.size else math.inf
            w, span = self.t < end, (self.t >= begin) & (self.t < end)
            out.append({name: {
                "max_error_rad": float(np.max(np.abs(self.error[span, j])))
                if span.any() else None,
                "settling_time_s": settling_time(self.t[w], self.error[w, j], float(t_stop), thr)
                if self.status.completed else None} for j, name in enumerate(REVOLUTE_JOINTS)})
            begin = end
        return out


def _rms(x: np.ndarray) -> float:
    """Root mean square, scaled by the peak so that the huge errors of a diverging run give
    their finite value instead of overflowing (0 for no samples)."""
    if not x.size:
        return 0.0
    with np.errstate(over="ignore"):
        rms = float(np.sqrt(np.mean(x**2)))
    if math.isinf(rms) and np.all(np.isfinite(x)):
        peak = float(np.max(np.abs(x)))
        rms = peak * float(np.sqrt(np.mean((x / peak) ** 2)))
    return rms


def _check(closed_loop: ClosedLoop, t: np.ndarray, sig: dict[str, np.ndarray],
           start: int, failure: tuple[float, str] | None = None,
           cycle: DacLimitCycle | None = None,
           vertical_cycle: DacLimitCycle | None = None) -> SimulationStatus | None:
    """First safety violation in samples [start:], or None.

    A non-finite state anywhere in the samples, or ``failure`` = (time, cause) when Drake
    gave up during the chunk, makes the status ``diverged`` (:func:`_diverged`); so does a
    limit cycle at the DAC's limits that ``cycle`` (fed the samples in order) finds before
    any other violation (:mod:`scara_drake.limit_cycle`). With the vertical axis
    controlled, its stops count too (:func:`_vertical_check`; the earlier one wins, the
    arm's at the same sample). Either axis's limit cycle counts only before the first
    other stop of both axes (a stopper or an error bound at the same sample is the stop,
    as on one axis).
    """
    vertical = closed_loop.options.vertical == "controlled" and "z" in sig
    held = _vertical_check(closed_loop, t[start:], sig["z"][start:]) if vertical else None
    status = _arm_check(closed_loop, t, sig, start, failure, cycle, held)
    if vertical:
        if vertical_cycle is not None and closed_loop.options.dac:
            held = limit_cycle_before(vertical_cycle, t, sig["vertical_dac_counts"], start,
                                      held, ("vertical",))
        if held is not None and (status is None or held.time < status.time):
            status = held
    return status


def _vertical_check(closed_loop: ClosedLoop, t: np.ndarray, z: np.ndarray
                    ) -> SimulationStatus | None:
    """The controlled vertical axis's stops (``vertical="controlled"``: Table N.1's PD holds
    it at ``vertical_position_m``), the vertical stage's own (:func:`vertical_axis_stop`):
    ``joint_limit`` at a stroke end, ``error_bound`` when it leaves the held position by
    more than ``vertical_error_bound_m``, and ``diverged`` at a non-finite position -- the
    first sample of any, or None."""
    opts = closed_loop.options
    zz = z[:, 0]
    bad = ~np.isfinite(zz)
    n = int(np.argmax(bad)) if bad.any() else zz.size
    stop = vertical_axis_stop(t[:n], zz[:n], opts.vertical_position_m - zz[:n],
                              stroke=closed_loop.plant_params.z_stroke,
                              bound=opts.vertical_error_bound_m)
    if stop is not None or n == zz.size:
        return stop
    return SimulationStatus(False, "diverged", "vertical", float(t[n]),
                            f"the loop diverged: the vertical axis's position turned "
                            f"{zz[n]} at t = {float(t[n]):.4f} s")


def vertical_axis_stop(t: np.ndarray, z: np.ndarray, e: np.ndarray, *, stroke: float,
                       bound: float) -> SimulationStatus | None:
    """The vertical stage's safety stops in finite samples ``t`` of its position ``z`` [m]
    and tracking error ``e`` [m]: ``joint_limit`` at a stroke end (z outside 0..stroke,
    first within a sample), ``error_bound`` beyond ``bound``; the first sample of either,
    or None (:func:`scara_drake.vertical.simulate_vertical`'s stops, and the SCARA's
    controlled vertical axis's)."""
    with np.errstate(invalid="ignore"):
        limit = (z < 0.0) | (z > stroke)
        err = np.abs(e) > bound
    row = limit | err
    if not row.any():
        return None
    k = int(np.argmax(row))
    tk = float(t[k])
    if limit[k]:
        return SimulationStatus(False, "joint_limit", "vertical", tk,
                                f"vertical reached a stroke end (z = {z[k]:.4g} m, stroke "
                                f"0..{stroke:g} m) at t = {tk:.4f} s")
    return SimulationStatus(False, "error_bound", "vertical", tk,
                            f"vertical tracking error {e[k]:+.4g} m exceeded the bound "
                            f"{bound:g} m at t = {tk:.4f} s; brake clamped")


def _arm_check(closed_loop: ClosedLoop, t: np.ndarray, sig: dict[str, np.ndarray],
               start: int, failure: tuple[float, str] | None,
               cycle: DacLimitCycle | None, other: SimulationStatus | None = None
               ) -> SimulationStatus | None:
    """:func:`_check` of the three revolute joints; their DAC's limit cycle is looked for
    before ``other`` too (the vertical axis's first stop: a limit cycle at its sample
    leaves that stop)."""
    opts = closed_loop.options
    qlim = closed_loop.plant_params.q_limit
    q_true, q_ref, q = sig["q_true"][start:], sig["q_ref"][start:], sig["q"][start:]
    bad = ~(np.all(np.isfinite(q_true), axis=1) & np.all(np.isfinite(q), axis=1))
    with np.errstate(invalid="ignore"):
        limit = np.abs(q_true) >= qlim
        err = np.abs(q_ref - q) > opts.error_bound_rad
    if failure is not None or bad.any():
        return _diverged(closed_loop, t[start:], q_true, q_ref - q, bad, limit, err, failure)
    status = _bound_status(closed_loop, t[start:], q_true, q_ref - q, limit, err)
    if cycle is not None and opts.dac:      # a limit cycle before it (a tie: the bound)
        cut = status if other is None or (status is not None and status.time <= other.time) \
            else other
        found = limit_cycle_before(cycle, t, sig["dac_counts"], start, cut,
                                   REVOLUTE_JOINTS,
                                   lambda ts: sig["qdd_ref"][start:start + len(ts)])
        if found is not cut:
            status = found
    return status


def _bound_status(closed_loop: ClosedLoop, t: np.ndarray, q_true: np.ndarray, e: np.ndarray,
                  limit: np.ndarray, err: np.ndarray) -> SimulationStatus | None:
    """The first sample's stop of samples ``t`` at a stopper (``limit``) or beyond the
    error bound (``err``; the stopper first within a sample), or None."""
    any_row = limit.any(axis=1) | err.any(axis=1)
    if not any_row.any():
        return None
    qlim, bound = closed_loop.plant_params.q_limit, closed_loop.options.error_bound_rad
    k = int(np.argmax(any_row))
    tk = float(t[k])
    for j, name in enumerate(REVOLUTE_JOINTS):
        if limit[k, j]:
            return SimulationStatus(
                False, "joint_limit", name, tk,
                f"{name} reached its stopper ({math.degrees(q_true[k, j]):.1f} deg, limit "
                f"+/-{math.degrees(qlim):.0f} deg) at t = {tk:.4f} s")
    j = int(np.argmax(err[k]))
    name = REVOLUTE_JOINTS[j]
    return SimulationStatus(
        False, "error_bound", name, tk,
        f"{name} tracking error {e[k, j]:+.4g} rad exceeded the bound "
        f"{bound:g} rad at t = {tk:.4f} s; brakes clamped")


def _diverged(closed_loop: ClosedLoop, t: np.ndarray, q_true: np.ndarray, e: np.ndarray,
              bad: np.ndarray, limit: np.ndarray, err: np.ndarray,
              failure: tuple[float, str] | None) -> SimulationStatus:
    """Status ``diverged``: the time the state became non-finite (or Drake stopped), and
    the joint that left the safe range (error bound, stopper) first -- the one that ran away.

    Without a violation before the blow-up, the joint with the largest tracking error in
    the last finite sample (or the first non-finite one) is named.
    """
    bound = closed_loop.options.error_bound_rad
    k_bad = int(np.argmax(bad)) if bad.any() else t.size
    t_stop = float(t[k_bad]) if k_bad < t.size else float(failure[0])
    viol = (limit | err)[:k_bad]
    rows = np.nonzero(viol.any(axis=1))[0]
    if rows.size:
        k = int(rows[0])
        with np.errstate(invalid="ignore"):
            j = int(np.argmax(np.where(viol[k], np.abs(e[k]), -1.0)))
        what = (f"stopper at {math.degrees(q_true[k, j]):.0f} deg" if limit[k, j] else
                f"tracking error {e[k, j]:+.3g} rad beyond the {bound:g} rad bound")
        first = f"; it left the safe range first ({what} at t = {t[k]:.4f} s)"
    elif k_bad < t.size:
        j = int(np.argmax(~np.isfinite(q_true[k_bad]) | ~np.isfinite(e[k_bad])))
        first = ""
    else:
        j = int(np.argmax(np.abs(e[-1]))) if t.size else 0
        first = ""
    name = REVOLUTE_JOINTS[j]
    cause = "the state became non-finite" if failure is None else \
        f"the simulation failed ({failure[1]})"
    return SimulationStatus(
        False, "diverged", name, t_stop,
        f"the loop diverged: {name} ran away{first}; {cause} at t = {t_stop:.4f} s")


def limit_cycle_status(cycle: DacLimitCycle, names: Any, t_found: float, j: int
                       ) -> SimulationStatus:
    """Status ``diverged`` for the limit cycle ``cycle`` found on joint ``j`` at
    ``t_found`` (:mod:`scara_drake.limit_cycle`): the joint, since when and how often its
    DAC command swung between the limits."""
    name = names[j]
    t0 = float(cycle.first_reversal[j])
    return SimulationStatus(
        False, "diverged", name, t_found,
        f"the loop diverged: the {name}'s DAC command swung between its limits "
        f"({cycle.low:.0f} / {cycle.high:.0f} counts) {int(cycle.reversals[j])} times from "
        f"t = {t0:.4f} s to {t_found:.4f} s, an oscillation that only the DAC's saturation "
        f"bounds (a limit cycle of an unstable loop)")


def limit_cycle_before(cycle: DacLimitCycle, t: np.ndarray, counts: np.ndarray, start: int,
                       status: SimulationStatus | None, names: Any,
                       qdd_ref: Callable[[np.ndarray], np.ndarray] | None = None
                       ) -> SimulationStatus | None:
    """The limit-cycle chunk check of every run (SCARA, arm, vertical stage): ``cycle`` fed the DAC
    ``counts`` (samples, joints) of samples [start:] up to, not including, the sample of
    ``status`` (the chunk's first other stop, None: every sample; a limit cycle found at
    that same sample leaves the stop), and :func:`limit_cycle_status` if it finds one
    there, else ``status``. ``qdd_ref(times)``: the reference's accelerations (samples,
    joints) at those samples, whose phases keep a reference's own reversals out of the
    chain (:func:`scara_drake.limit_cycle.reference_phase`)."""
    n = t.size if status is None else int(np.searchsorted(t, status.time - 1e-12))
    if n <= start:
        return status
    phase = None if qdd_ref is None else reference_phase(qdd_ref(t[start:n]))
    found = cycle.feed(t[start:n], counts[start:n], phase)
    if found is None:
        return status
    return limit_cycle_status(cycle, names, float(t[start + found[0]]), found[1])


#: The input check of :mod:`scara_drake.validators` on a non-finite signal
#: (``as_q``-style: "q must be finite, got [nan, nan, nan]"), and :mod:`scara_drake.dynamics`'
#: on a base parameter set (an adaptive law's estimate overflowed: audit 13).
_NONFINITE_INPUT = re.compile(
    r"^(\w+|a \(base parameter set a1\.\.a6\)) must be finite, got \[")


def _drake_failure(err: BaseException) -> str | None:
    """Drake's message if ``err`` is Drake giving up or a Python system's arithmetic
    running out of range (None for anything else).

    A diverging state overflows the float arithmetic of the Python systems (the analytic
    decoupler, the passivity, adaptive and motor laws evaluate eq. 2.3 in plain floats:
    ``x**2`` raises OverflowError where numpy would give inf, math.cos(inf) a ValueError
    "math domain error", numpy under ``errstate(raise)`` FloatingPointError), or hands
    them a non-finite signal that their input check refuses (``dynamics``' ValueError "q
    must be finite, got [nan, ...]": the plant's state already overflowed; "a (base
    parameter set a1..a6) must be finite": an adaptive law's estimate did): that is the
    loop diverging, as the non-finite state that Drake's own decoupler reports.
    A failed assertion in Drake (e.g. ``AllFinite(q_v)`` when the plant's state turns
    non-finite) arrives as SystemExit whose code is the message "Failure at ...": not an
    Exception, so a user's ``except Exception`` cannot catch it. An integrator that cannot
    meet its step size raises RuntimeError.
    """
    if isinstance(err, OverflowError | FloatingPointError) or (
            isinstance(err, ValueError) and (str(err) == "math domain error"
                                             or _NONFINITE_INPUT.match(str(err)))):
        return f"{type(err).__name__} in a Python system: {' '.join(str(err).split())}"
    if isinstance(err, SystemExit):
        code = err.code
        if not (isinstance(code, str) and code.startswith("Failure at")):
            return None
        msg = code
    elif isinstance(err, RuntimeError):
        msg = str(err)
    else:
        return None
    msg = " ".join(msg.split())
    cond = re.search(r"condition '([^']*)' failed", msg)
    return f"Drake: {cond.group(1)} failed" if cond else f"Drake: {msg[:200]}"


@contextmanager
def drake_assertions_as_errors(what: str) -> Iterator[None]:
    """Turn a failed Drake assertion inside the block (SystemExit "Failure at ...", which
    would end the caller's process) into a ValueError naming ``what`` and the condition."""
    try:
        yield
    except SystemExit as err:
        cause = _drake_failure(err)
        if cause is None:
            raise
        raise ValueError(f"{what}: {cause}") from None


def plant_step_s(period: float, max_step_s: float = MAX_PLANT_STEP_S) -> float:
    """The fixed RK2 step of the plant for a servo ``period`` [s]: the period itself up to
    :data:`MAX_PLANT_STEP_S` (1 ms, the report's 1 kHz), else the period split into the
    fewest equal steps of at most 1 ms, so a slow servo rate keeps the 1 kHz loop's
    integration accuracy (the RK2 error grows with h^2: at 250 Hz one step per period put
    12 encoder counts between the tracking errors of RK2 and of RK3 at 1e-10).
    ``max_step_s``: a shorter bound (an arm's stiff joint damping,
    :attr:`~scara_drake.arm_loop.ArmClosedLoop.damping_step_s`; +inf: none). ValueError
    naming a ``period`` or ``max_step_s`` that is not positive (a NaN, 0 or a negative
    bound was ignored or divided by)."""
    for name, x in (("period", period), ("max_step_s", max_step_s)):
        if not float(x) > 0.0 or (name == "period" and not math.isfinite(float(x))):
            raise ValueError(f"plant_step_s: {name} must be a positive time [s], got {x!r}")
    return fixed_step_s(period, min(MAX_PLANT_STEP_S, float(max_step_s)))


def advance_times(duration: float, check: float, period: float) -> list[float]:
    """The times a run advances to, chunk by chunk (the safety checks run after each).

    Every chunk but the last ends on the servo sample at or before ``i check`` (i = 1, 2,
    ...): the fixed-step integrator is never split between two samples, so a run's record
    does not depend on ``check``. The last chunk ends at ``duration`` or, when that is a
    whole number of periods, on that sample: Drake samples at the float products k
    ``period``, which can overshoot a whole number of periods by an ulp (700 x 1 ms is
    0.7000000000000001 s), and advancing to 0.7 s exactly would end a 0.7 s run's record
    at 0.699 s, one sample short, where a 0.3 s run (300 x 1 ms = 0.3) keeps its sample at
    0.3 s. A run of ``duration`` therefore records every sample k with k ``period`` <=
    ``duration`` (to 1e-6 ``period``)."""
    def on_sample(t: float) -> float:
        k = math.floor(t / period + 1e-6)
        return k * period

    last = on_sample(duration)
    if abs(last - duration) > 1e-6 * period:
        last = duration
    check = max(check, period)                 # a shorter chunk would end on the same sample
    ends, i = [], 1
    while i * check < duration - 1e-12:
        t_k = on_sample(i * check)
        if t_k > (ends[-1] if ends else 0.0) and t_k < last:
            ends.append(t_k)
        i += 1
    ends.append(last)
    return ends


def _make_simulator(closed_loop: ClosedLoop, context: Any, integrator: str,
                    accuracy: float) -> Simulator:
    """A Simulator of ``closed_loop`` in ``context`` with the plant's integrator: fixed
    RK2 steps of :func:`plant_step_s` (one per servo period up to 1 ms), or
    error-controlled RK3 at ``accuracy``."""
    sim = Simulator(closed_loop.diagram, context)
    acc = float(accuracy) if isinstance(accuracy, int | float) else math.nan
    if not (math.isfinite(acc) and 0.0 < acc < 1.0):
        raise ValueError(f"accuracy must be a number in (0, 1), got {accuracy!r}")
    if integrator == "runge_kutta2":
        ResetIntegratorFromFlags(sim, "runge_kutta2", plant_step_s(closed_loop.period))
    elif integrator == "runge_kutta3":
        integ = ResetIntegratorFromFlags(sim, "runge_kutta3", closed_loop.period)
        integ.set_target_accuracy(acc)
    else:
        raise ValueError(f"integrator must be 'runge_kutta2' or 'runge_kutta3', got "
                         f"{integrator!r}")
    return sim


def _collector(closed_loop: ClosedLoop, log: Any, motion: Any, duration: float
               ) -> Callable[[], tuple[np.ndarray, dict[str, np.ndarray]]]:
    """``collect()``: the logged samples so far and their signals, with the motion's
    references at the sample times added."""
    # the references at the samples, filled in as the log grows (preallocated: a long run
    # must not copy its whole record at every check)
    refs = [np.empty((int(duration / closed_loop.period) + 3, 3)) for _ in range(3)]
    filled = [0]

    def collect() -> tuple[np.ndarray, dict[str, np.ndarray]]:
        data = log.data()
        t = log.sample_times()
        sig = {k: data[s].T for k, s in closed_loop.signal_slices.items()}
        # the planner plays the motion: its references at the samples, evaluated exactly
        # (only for the samples added since the last call)
        done = filled[0]
        if t.size > done:
            if t.size > refs[0].shape[0]:
                refs[:] = [np.concatenate([r, np.empty_like(r)]) for r in refs]
            new = motion.evaluate(t[done:])
            for r, x in zip(refs, new, strict=True):
                r[done:t.size] = np.asarray(x, dtype=float).reshape(t.size - done, 3)
            filled[0] = t.size
        sig["q_ref"], sig["qd_ref"], sig["qdd_ref"] = (r[:t.size] for r in refs)
        return t, sig

    return collect


def _trimmed(closed_loop: ClosedLoop, t: np.ndarray, sig: dict[str, np.ndarray],
             status: SimulationStatus | None
             ) -> tuple[np.ndarray, dict[str, np.ndarray], SimulationStatus]:
    """The record cut to a common length with the derived signals added; after a safety
    stop cut at its time (and before the first non-finite sample of a divergence, and
    after its first stopper or error-bound sample: :func:`before_first_stop`)."""
    n = min(len(v) for v in sig.values())
    t = t[:n]
    sig = {k: v[:n] for k, v in sig.items()}
    sig.update(_derived_signals(closed_loop, sig))
    if status is not None:
        keep = t <= status.time + 1e-12
        if status.reason == "diverged":   # what follows a non-finite sample is no record,
            keep &= _finite_prefix(t, sig) & before_first_stop(closed_loop, t, sig)  # nor a stop
        t = t[keep]
        sig = {k: v[keep] for k, v in sig.items()}
    else:
        status = SimulationStatus(True)
    return t, sig, status


def _finite_prefix(t: np.ndarray, sig: dict[str, np.ndarray]) -> np.ndarray:
    """True for the samples before the first one with any non-finite signal (a NaN torque
    of a state that is still finite counts too)."""
    finite = np.ones(t.size, dtype=bool)
    for v in sig.values():
        finite &= np.all(np.isfinite(np.asarray(v).reshape(t.size, -1)), axis=1)
    return np.cumsum(~finite) == 0


def _nonfinite_state(sig: dict[str, np.ndarray]) -> np.ndarray:
    """Per sample: q_true or qd_true not finite."""
    return ~np.all(np.isfinite(sig["q_true"]), axis=1) | ~np.all(np.isfinite(sig["qd_true"]),
                                                              axis=1)


def simulate(closed_loop: ClosedLoop | ArmClosedLoop, duration: float | None = None, *,
             check_interval_s: float = 1.0, integrator: str = "runge_kutta2",
             accuracy: float = 1e-6, disturbance_torque=None,
             decoupler_bps=None, progress: ProgressLike = None) -> SimulationResult:
    """Simulate ``closed_loop`` from rest at its motion's start.

    duration: seconds to simulate (default: until the motion ends plus 1 s to settle), at
        most :data:`MAX_DURATION_S` (600 s).
    integrator: the plant's integrator. "runge_kutta2" (default) takes one fixed step per
        servo period (the torque is constant over it), split into equal steps of at most
        1 ms below 1 kHz (:func:`plant_step_s`); its max tracking errors agree with an
        RK3 run at 1e-10 accuracy to a few encoder counts (6 of 934 on motion 7; with
        joint friction more: a stopped joint inside the sign's band is a stiff damper,
        1.3e-5 rad, 8 counts, on audit 16's arm, 1-2 counts on the calibrated twin's
        motion 4). "runge_kutta3" is error-controlled with ``accuracy``.
    disturbance_torque: a constant external torque [N m] on the joints (tau_v, eq. 3.5).
    decoupler_bps: the decoupler's model for this run, a base parameter set a1..a6 or a
        ScaraParameters (a loop built with ``decoupler_backend="bps"``): set in the run's
        context, so one built loop runs with any model (e.g. an estimated payload, ch. 7).
    check_interval_s: the safety stops are checked (and progress reported) after every
        chunk of this many simulated seconds; a diverging state is caught within the chunk.
        Chunks end on servo samples (:func:`advance_times`): the record does not depend on
        it, and it holds every sample k T <= ``duration``.
    progress: ``progress(t_done, duration)`` called after every chunk, True (a line on
        stderr), False, or None: the line for runs of at least :data:`LONG_RUN_S` (30 s)
        when stderr is a terminal.
    Returns a :class:`SimulationResult`; safety stops end the run early with the status set.
    An :class:`~scara_drake.arm_loop.ArmClosedLoop` (an arm from a file, issue 23) runs in
    :func:`simulate_arm` (``duration``, ``check_interval_s``, ``disturbance_torque``) and
    gives an :class:`ArmSimulationResult`.
    """
    if isinstance(closed_loop, ArmClosedLoop):
        return simulate_arm(closed_loop, duration, check_interval_s=check_interval_s,
                            disturbance_torque=disturbance_torque)
    if closed_loop.logger is None:
        raise ValueError("this closed loop was built with log=False; simulate() needs its logger")
    motion = closed_loop.motion
    if duration is None:
        duration = motion_end(motion) + 1.0
    duration = float(duration)
    if not math.isfinite(duration) or duration <= 0:
        raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
    if duration > MAX_DURATION_S:
        raise ValueError(f"duration {duration:g} s is beyond the limit of {MAX_DURATION_S:g} "
                         "s simulated per run (MAX_DURATION_S: the signals are logged at the "
                         "servo rate)")
    check = float(check_interval_s)
    if not math.isfinite(check) or check <= 0:
        raise ValueError(f"check_interval_s must be positive, got {check_interval_s!r}")

    with drake_assertions_as_errors("simulate: setting up the run"):
        context = closed_loop.create_context(disturbance_torque=disturbance_torque)
        if decoupler_bps is not None:
            if closed_loop.options.decoupler_backend != "bps":
                raise ValueError("decoupler_bps needs a loop built with "
                                 "decoupler_backend='bps'")
            dec = closed_loop.subsystem("decoupler")           # the same box in both modes
            set_decoupler_bps(dec, dec.GetMyMutableContextFromRoot(context), decoupler_bps)
        sim = _make_simulator(closed_loop, context, integrator, accuracy)
        sim.Initialize()
    report = make_progress(progress, long=duration >= LONG_RUN_S, label="simulate",
                           unit="s simulated")
    status: SimulationStatus | None = None
    checked = 0
    wall0 = time.perf_counter()

    log = closed_loop.logger.FindLog(context)

    collect = _collector(closed_loop, log, motion, duration)
    cycle, vertical_cycle = DacLimitCycle(3), DacLimitCycle(1)

    for t_next in advance_times(duration, check, closed_loop.period):
        try:
            sim.AdvanceTo(t_next)
        except (RuntimeError, SystemExit, ArithmeticError, ValueError) as err:
            cause = _drake_failure(err)
            if cause is None:
                raise
            t, sig = collect()
            status = _check(closed_loop, t, sig, checked, (float(context.get_time()), cause))
            break
        t, sig = collect()
        status = _check(closed_loop, t, sig, checked, cycle=cycle,
                        vertical_cycle=vertical_cycle)
        checked = t.size
        report(min(t_next, duration), duration)
        if status is not None:
            break
    wall = time.perf_counter() - wall0
    t, sig = collect()
    t, sig, status = _trimmed(closed_loop, t, sig, status)
    return SimulationResult(t=t, signals=sig, status=status, closed_loop=closed_loop,
                            wall_time_s=wall)


# --------------------------------------------------------------------------------------
# any arm from a file (issue 23, scara_drake.arm_loop)
@dataclass
class ArmSimulationResult:
    """Time series at the servo rate ([time, joint] arrays) and the run's status: ``q``
    (the encoders), ``q_true`` / ``qd_true`` (the plant at the sample), ``q_ref`` /
    ``qd_ref``, ``u`` [rad/s^2], ``tau`` [N m] (computed from the sample, acting from t[n]),
    ``dac_counts``; ``error = q_ref - q``."""

    t: np.ndarray
    signals: dict[str, np.ndarray]
    status: SimulationStatus
    closed_loop: ArmClosedLoop
    wall_time_s: float = 0.0

    def __getattr__(self, name: str) -> np.ndarray:
        signals = self.__dict__.get("signals", {})
        if name in signals:
            return signals[name]
        raise AttributeError(f"{type(self).__name__} has no signal {name!r}")

    @property
    def error(self) -> np.ndarray:
        return self.signals["q_ref"] - self.signals["q"]

    def metrics(self) -> dict[str, dict[str, float | bool]]:
        """Per joint: max and rms error [rad or m] (measured and true), peak torque, DAC
        saturation."""
        out = {}
        e = self.error
        e_true = self.signals["q_ref"] - self.signals["q_true"]
        counts = self.signals["dac_counts"]
        for j, name in enumerate(self.closed_loop.joint_names):
            out[name] = {
                "max_error_rad": float(np.max(np.abs(e[:, j]))),
                "rms_error_rad": float(np.sqrt(np.mean(e[:, j] ** 2))),
                "max_true_error_rad": float(np.max(np.abs(e_true[:, j]))),
                "peak_torque_Nm": float(np.max(np.abs(self.signals["tau"][:, j]))),
                "dac_saturated": bool(self.closed_loop.hardware.dac and np.any(
                    np.abs(counts[:, j]) >= DAC_MAX_COUNTS)),
            }
        return out


def _collect(loop: ArmClosedLoop, context: Any) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    log = loop.logger.FindLog(context)
    t = np.array(log.sample_times())
    data = np.array(log.data())
    sig = {name: data[rows].T for name, rows in loop.signal_slices.items()}
    sig["tau"] = sig.pop("tau_cmd")
    q_ref, qd_ref, _ = loop.motion.evaluate(t)
    sig["q_ref"], sig["qd_ref"] = np.atleast_2d(q_ref), np.atleast_2d(qd_ref)
    return t, sig


def _arm_violations(loop: ArmClosedLoop, sig: dict[str, np.ndarray], k_end: int
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(beyond the file's limits, beyond the error bound) per sample and joint up to
    sample k_end, and the limits (lower, upper)."""
    lo, hi = position_limits(loop.plant_arm)
    q = sig["q_true"][:k_end]
    with np.errstate(invalid="ignore"):
        beyond = (q < lo) | (q > hi)
        over = np.abs(sig["q_ref"][:k_end] - q) > loop.error_bound_rad
    return beyond, over, lo, hi


def _arm_diverged(loop: ArmClosedLoop, sig: dict[str, np.ndarray], k_bad: int,
                  t_stop: float, cause: str) -> SimulationStatus:
    """Status ``diverged`` naming the joint that ran away: the one to leave the safe range
    (its limits, the error bound) first before sample k_bad (of several in that sample,
    the one with the largest tracking error, as the SCARA's ``_diverged``), else the first
    non-finite one at k_bad, else the one with the largest tracking error in the last
    sample."""
    beyond, over, lo, hi = _arm_violations(loop, sig, k_bad)
    viol = beyond | over
    rows = np.flatnonzero(viol.any(axis=1))
    q, first = sig["q_true"], ""
    if rows.size:
        k = int(rows[0])
        with np.errstate(invalid="ignore"):      # of those, the largest error (the SCARA's)
            j = int(np.argmax(np.where(viol[k], np.abs(sig["q_ref"][k] - q[k]), -1.0)))
        arm = loop.plant_arm
        what = (f"its limit at {joint_value_text(arm, j, q[k, j])}" if beyond[k, j] else
                f"tracking error {sig['q_ref'][k, j] - q[k, j]:+.3g} beyond the "
                f"{loop.error_bound_rad:g} bound")
        t_k = k * loop.period
        first = f"; it left the safe range first ({what} at t = {t_k:.4f} s)"
    elif k_bad < q.shape[0]:
        j = int(np.argmax(~np.isfinite(q[k_bad]) | ~np.isfinite(sig["qd_true"][k_bad])))
    elif q.shape[0]:
        with np.errstate(invalid="ignore"):
            j = int(np.nanargmax(np.abs(sig["q_ref"][-1] - q[-1]))) \
                if np.any(np.isfinite(q[-1])) else 0
    else:
        j = 0
    name = loop.joint_names[j]
    return SimulationStatus(False, "diverged", name, t_stop,
                            f"the loop diverged: {name} ran away{first}; {cause} at "
                            f"t = {t_stop:.4f} s")


def _status(loop: ArmClosedLoop, t: np.ndarray, sig: dict[str, np.ndarray]
            ) -> SimulationStatus | None:
    """First safety violation of an arm's run, as the SCARA's: a non-finite state in the
    record makes it ``diverged`` (naming the joint that left the safe range first);
    otherwise the first sample of a joint beyond its file's position limits
    (``joint_limit``) or of a tracking error beyond the bound (``error_bound``)."""
    if t.size == 0:
        return None
    bad = _nonfinite_state(sig)
    if np.any(bad):
        k_bad = int(np.argmax(bad))
        return _arm_diverged(loop, sig, k_bad, float(t[k_bad]), "the state became non-finite")
    beyond, over, lo, hi = _arm_violations(loop, sig, t.size)
    rows = np.flatnonzero(beyond.any(axis=1) | over.any(axis=1))
    if rows.size == 0:
        return None
    k = int(rows[0])
    arm, q = loop.plant_arm, sig["q_true"]
    if beyond[k].any():
        j = int(np.argmax(beyond[k]))
        name = loop.joint_names[j]
        return SimulationStatus(
            False, "joint_limit", name, float(t[k]),
            f"{name} passed its limit ({joint_value_text(arm, j, q[k, j])}, limits "
            f"[{joint_value_text(arm, j, lo[j])}, {joint_value_text(arm, j, hi[j])}] of "
            f"{arm.chain.path.name}) at t = {t[k]:.4f} s")
    e = sig["q_ref"][k] - q[k]
    j = int(np.argmax(np.where(over[k], np.abs(e), -1.0)))
    name = loop.joint_names[j]
    return SimulationStatus(False, "error_bound", name, float(t[k]),
                            f"{name} tracking error {abs(e[j]):.3g} beyond "
                            f"{loop.error_bound_rad:g} at t = {t[k]:.3f} s")


def simulate_arm(loop: ArmClosedLoop, duration: float | None = None, *,
                 check_interval_s: float = 0.5, disturbance_torque: Any = None
                 ) -> ArmSimulationResult:
    """Simulate ``loop`` from rest at its motion's start for ``duration`` s (default: the
    motion plus 0.5 s, at most :data:`~scara_drake.simulation.MAX_DURATION_S`)."""
    d = float(loop.motion.t_end) + 0.5 if duration is None else float(duration)
    if not (math.isfinite(d) and 0.0 < d <= MAX_DURATION_S):
        raise ValueError(f"duration must be in (0, {MAX_DURATION_S:g}] s, got {duration!r}")
    check = float(check_interval_s)
    if not (math.isfinite(check) and check > 0.0):
        raise ValueError(f"check_interval_s must be positive, got {check_interval_s!r}")
    with drake_assertions_as_errors("simulate: setting up the run"):
        context = loop.create_context(disturbance_torque=disturbance_torque)
        sim = Simulator(loop.diagram, context)
        ResetIntegratorFromFlags(sim, "runge_kutta2",
                                 plant_step_s(loop.period, loop.damping_step_s))
        sim.Initialize()
    wall0 = time.perf_counter()
    status = None
    cycle, checked = DacLimitCycle(len(loop.joint_names)), 0
    for t_now in advance_times(d, check, loop.period):
        try:
            sim.AdvanceTo(t_now)
        except (RuntimeError, SystemExit, ArithmeticError, ValueError) as err:
            if _drake_failure(err) is None:      # a bug, not the loop running away
                raise
            tf, sf = _collect(loop, context)
            first = str(err).splitlines()[0] if str(err) else type(err).__name__
            bad = _nonfinite_state(sf) if tf.size else np.zeros(0, bool)
            status = _arm_diverged(loop, sf, int(np.argmax(bad)) if bad.any() else tf.size,
                                   float(context.get_time()),
                                   f"the simulation failed ({first})")
            break
        t, sig = _collect(loop, context)
        status = _status(loop, t, sig)
        if loop.hardware.dac:           # a limit cycle before the first other violation
            status = limit_cycle_before(cycle, t, sig["dac_counts"], checked, status,
                                        loop.joint_names,
                                        lambda ts: np.atleast_2d(loop.motion.evaluate(ts)[2]))
        checked = t.size
        if status is not None:
            break
    t, sig = _collect(loop, context)
    if status is not None and status.time is not None:
        keep = t <= status.time + 1e-12
        if status.reason == "diverged":          # no sample from the first non-finite one on,
            keep &= _finite_prefix(t, sig)       # nor after its first stop (audit 13)
            stop = np.any(np.logical_or(*_arm_violations(loop, sig, t.size)[:2]), axis=1)
            keep &= np.arange(t.size) <= (int(np.argmax(stop)) if stop.any() else t.size)
        t, sig = t[keep], {k: v[keep] for k, v in sig.items()}
    return ArmSimulationResult(t=t, signals=sig, status=status or SimulationStatus(True),
                               closed_loop=loop, wall_time_s=time.perf_counter() - wall0)
