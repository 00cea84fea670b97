"""An unstable loop held by the DAC's saturation: a limit cycle found in a run's DAC record.

A loop that is unstable (gains too high for the plant a model error or the flexible modes
leave, an inner law that does not hold) diverges without bound when nothing limits the
torque. With the 16-bit DAC modelled it does not: the DAC clips the command at its limits
(eq. 2.8), the joints swing in a bounded oscillation at full torque, and the run would
complete with finite but meaningless errors (README's example, the PD at 70 Hz on a
model 40 % heavy, motion 1 for 2 s: the DAC at +32767 / -32768 counts in 38-50 % of the
last 0.5 s, max errors of 314 / 972 / 3312 counts). The safety checks of ``simulate``,
``simulate_arm``, ``vertical.simulate_vertical`` and ``batched.simulate_corners`` call
that the loop diverging (status ``diverged``, the record cut where it is found; an error
bound or a stopper reached at the same sample is the stop reported).

The rule (:class:`DacLimitCycle`), per joint: the DAC command alternates between its two
limits for at least :data:`LIMIT_CYCLE_HOLD_S` (0.5 s), every reversal (a limit sample of
the opposite sign to the previous limit sample) within :data:`LIMIT_CYCLE_GAP_S` (0.1 s) of
that previous limit sample and within 2 x :data:`LIMIT_CYCLE_GAP_S` of the previous
reversal (an oscillation above 2.5 Hz at full authority). A stable loop's transient does
not do that: its oscillation decays as exp(-zeta wn t), and inside the 0.05 rad error
bound an error is at most 21 times the one that saturates the DAC (the shoulder, extended,
at wd = 50 Hz: 250 N m / (M11 kp) = 2.3e-3 rad), so full-scale swings of a stable loop
outlast 0.5 s only when zeta wn < ln(21) / 0.5 s = 6.1 1/s (zeta < 0.02 at 50 Hz). A motion that
asks for more torque than the DAC gives saturates with the sign of its acceleration, so
the DAC reverses where the reference's accelerations switch: a swing between two limit
samples of different reference phases (the signs of every joint's commanded acceleration,
:func:`reference_phase`) is the reference's and neither counts nor breaks a chain. 30
back-to-back wrist moves of 0.5 rad at 3400 rad/s^2 without dwell (extended, the
observer-corrector loop, rigid, the error bound raised to 1 rad) swing the DAC at each of
their switches and complete, every joint settling (the elbow last, 0.52 s after the
motion), where the rule blind to the phases stopped that stable loop as diverged at
0.522 s (tests/test_limit_cycle.py). Not told apart: a reference that switches inside
every swing of a real limit cycle (the chain then counts no swing at all).
"""

from __future__ import annotations

import math

import numpy as np

from .constants import DAC_MAX_COUNTS, DAC_MIN_COUNTS

__all__ = ["LIMIT_CYCLE_GAP_S", "LIMIT_CYCLE_HOLD_S", "DacLimitCycle", "reference_phase"]

#: The longest time [s] from a limit sample to the opposite limit that counts as a swing
#: (and half the longest time between two reversals of one oscillation).
LIMIT_CYCLE_GAP_S = 0.1
#: How long [s] a joint's DAC command must keep swinging between its limits.
LIMIT_CYCLE_HOLD_S = 0.5


class DacLimitCycle:
    """The rule of the module docstring, fed sample by sample: ``update(t, counts)`` with
    the DAC counts of one sample (any shape: a joint vector, or joints x corners) returns
    where a limit cycle is found at that sample; ``first_reversal`` / ``reversals`` say
    since when and how many swings. State carries over between calls, so a run's record
    can be fed chunk by chunk (:meth:`feed` takes a chunk)."""

    def __init__(self, shape: int | tuple[int, ...], *, low: float = DAC_MIN_COUNTS,
                 high: float = DAC_MAX_COUNTS, gap_s: float = LIMIT_CYCLE_GAP_S,
                 hold_s: float = LIMIT_CYCLE_HOLD_S) -> None:
        if not (math.isfinite(gap_s) and gap_s > 0 and hold_s > 0):   # NaN fails too
            raise ValueError(f"DacLimitCycle: gap_s must be positive and hold_s positive "
                             f"(inf: never), got {gap_s!r}, {hold_s!r}")
        if not low < high:
            raise ValueError(f"DacLimitCycle: low must be below high, got {low!r}, {high!r}")
        self.low, self.high, self.gap_s, self.hold_s = float(low), float(high), gap_s, hold_s
        self.sign = np.zeros(shape)                  # sign of the last limit sample (0: none)
        self.t_hit = np.full(shape, -math.inf)       # its time
        self.t_rev = np.full(shape, -math.inf)       # the chain's last reversal
        self.first_reversal = np.full(shape, math.nan)   # the chain's first reversal
        self.reversals = np.zeros(shape, dtype=int)  # reversals in the chain
        self.phase_hit = np.full(shape, math.nan)    # the reference's phase at t_hit

    def update(self, t: float, counts: np.ndarray, phase: float | None = None
               ) -> np.ndarray:
        """One sample at time ``t``: True where the chain now lasts ``hold_s``. ``phase``:
        the reference's acceleration phase at the sample (:func:`reference_phase`; None:
        no reference known). A swing between two limit samples of different phases is the
        reference reversing its acceleration, not the loop: it neither counts nor breaks
        the chain."""
        c = np.asarray(counts, dtype=float)
        if not c.size or (c.max() < self.high and c.min() > self.low):   # no limit sample
            return np.zeros(c.shape, dtype=bool)
        up, down = c >= self.high, c <= self.low
        hit = up | down
        s = up * 1.0 - down
        ph = math.nan if phase is None else float(phase)
        swing = hit & (self.sign == -s) & (t - self.t_hit <= self.gap_s + 1e-12)
        ours = swing if phase is None else swing & (self.phase_hit == ph)
        rev = ours                                    # a reversal of the loop's own
        broken = hit & (self.sign == -s) & ~swing     # too slow a swing: the chain ends
        cont = rev & (t - self.t_rev <= 2 * self.gap_s + 1e-12)
        start = rev & ~cont
        self.first_reversal = np.where(start, t, np.where(broken, math.nan,
                                                          self.first_reversal))
        self.reversals = np.where(start, 1, np.where(cont, self.reversals + 1,
                                                     np.where(broken, 0, self.reversals)))
        self.t_rev = np.where(rev, t, np.where(broken, -math.inf, self.t_rev))
        self.sign = np.where(hit, s, self.sign)
        self.t_hit = np.where(hit, t, self.t_hit)
        self.phase_hit = np.where(hit, ph, self.phase_hit)
        return rev & (t - self.first_reversal >= self.hold_s - 1e-12)

    def select(self, cols: np.ndarray) -> None:
        """Keep the columns ``cols`` of the last axis (the corners a batch still runs)."""
        for name in ("sign", "t_hit", "t_rev", "first_reversal", "reversals", "phase_hit"):
            setattr(self, name, getattr(self, name)[..., cols])

    def feed(self, t: np.ndarray, counts: np.ndarray, phase: np.ndarray | None = None
             ) -> tuple[int, int] | None:
        """A chunk of samples ``t`` (n,) with ``counts`` (n, joints) and the reference's
        ``phase`` (n,) (or None): (sample index in the chunk, joint) of the first limit
        cycle found, or None. Only the samples that can
        change the rule's outcome are visited (each joint's first and last limit sample and
        the two sides of every reversal), so a run that stays off the limits costs one
        comparison per sample."""
        c = np.asarray(counts, dtype=float)
        if c.ndim != 2 or c.shape[1:] != self.sign.shape or len(t) != c.shape[0]:
            raise ValueError(f"DacLimitCycle.feed: counts must be (samples, "
                             f"{self.sign.shape[0]}) with one time per sample, got "
                             f"{c.shape} and {len(t)} times")
        s = np.where(c >= self.high, 1, np.where(c <= self.low, -1, 0))
        rows: list[np.ndarray] = []
        for j in range(c.shape[1]):
            k = np.flatnonzero(s[:, j])
            if k.size:
                ch = np.flatnonzero(s[k[1:], j] != s[k[:-1], j])
                rows += [k[[0, -1]], k[ch], k[ch + 1]]
        if not rows:
            return None
        for r in np.unique(np.concatenate(rows)):
            found = self.update(float(t[r]), c[r], None if phase is None else phase[r])
            if found.any():
                return int(r), int(np.argmax(found))
        return None


def reference_phase(qdd_ref: np.ndarray) -> np.ndarray:
    """The reference's acceleration phase per sample: the signs (-, 0, +) of every joint's
    commanded acceleration ``qdd_ref`` (samples, joints), one code per sample (0 within
    1e-9). A reference that accelerates beyond the DAC and reverses faster than 2.5 Hz
    (back-to-back short moves) swings the DAC between its limits at each of its own
    switches; those swings span two phases and are not counted as the loop's."""
    a = np.atleast_2d(np.asarray(qdd_ref, dtype=float))
    if a.ndim > 2:
        raise ValueError(f"reference_phase: qdd_ref must be (samples, joints), got {a.shape}")
    sg = np.where(a > 1e-9, 2.0, np.where(a < -1e-9, 0.0, 1.0))
    return sg @ (3.0 ** np.arange(a.shape[1]))
