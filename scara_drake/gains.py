"""Controller gains of the report, in SI units (Tables I.1-I.3, 6.1 and J.1).

Outer-loop gains act on the decoupled plant 1/s^2: u [rad/s^2] = qdd_ref + kp e + kd de/dt
(+ ki * integral of e), with kp = wd^2 and kd = 2 zeta wd from pole placement (eqs. 3.4, 4.4).

Conversions we had to make (the report does not state them; see README):

* Table 6.1 gives the tuned PD as "gain" and "zero" acting on ENCODER COUNTS: we read it as
  u = gain * (1 + s / (2 pi zero)) * e_counts, so kp = gain * 4e6 / (2 pi) [1/s^2] and
  kd = kp / (2 pi zero); the static integrator as u_I = Ki * sum_n e_counts[n], i.e.
  ki = Ki * 4e6 / (2 pi) / T [1/s^3] at T = 1 ms. The shoulder's tuned gain 0.0125 then is
  kp = 7958 1/s^2, a closed-loop natural frequency of 14 Hz, consistent with the >10 Hz goal.
* Table J.1 gives the decentralised PD in DAC counts per encoder count: tau = gain *
  (1 + s / (2 pi zero)) * e_counts / Ktau2dac, so kp = gain * 4e6 / (2 pi) / Ktau2dac [N m/rad].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from .constants import COUNTS_PER_RAD, SERVO_PERIOD_S

__all__ = [
    "OuterLoopGains",
    "DecentralizedGains",
    "REPORT_GAINS",
    "FINAL_GAINS",
    "DECENTRALIZED_GAINS",
    "TABLE_I_CROSSOVER_HZ",
]


def _triple(name: str, value, *, allow_zero: bool = False) -> tuple[float, float, float]:
    arr = np.full(3, float(value)) if np.ndim(value) == 0 else np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be a finite scalar or 3 values, got {value!r}")
    if np.any(arr < 0) or (not allow_zero and np.any(arr == 0)):
        raise ValueError(f"{name} must be {'non-negative' if allow_zero else 'positive'}, "
                         f"got {arr.tolist()}")
    return tuple(float(x) for x in arr)


@dataclass(frozen=True)
class OuterLoopGains:
    """Gains of the decoupled outer loop, per joint [shoulder, elbow, wrist].

    ``wd_hz``, ``zeta``: PD by pole placement (eq. 4.4); ``ki``: static integrator [1/s^3]
    (Table 6.1), active when the joint's commanded velocity is zero; ``lowpass_hz`` /
    ``lowpass_damping``: the second-order lowpass of PD + lowpass; ``lowpass_on``:
    "velocity" (default: filter the raw velocity the PD's D acts on, the PD + lowpass of
    ch. 4 and Fig. 4.2; its lag costs tracking even with a perfect model, which is what
    makes it ten times worse than the observer-corrector in Table 4.1) or "feedback"
    (filter the PD's feedback part, feed-forward unfiltered: the 120 Hz filters of ch. 6);
    ``observer_hz`` /
    ``observer_damping``: eq. 4.8; ``corrector_hz`` /
    ``corrector_damping``: eq. 4.12 (xi_c = 1/sqrt 2).
    """

    wd_hz: Sequence[float]
    zeta: Sequence[float] = (1.0, 1.0, 1.0)
    ki: Sequence[float] = (0.0, 0.0, 0.0)
    lowpass_hz: Sequence[float] | None = None
    lowpass_damping: Sequence[float] = (0.7, 0.7, 0.7)
    lowpass_on: str = "velocity"
    observer_hz: Sequence[float] | None = None
    observer_damping: Sequence[float] = (1.0, 1.0, 1.0)
    corrector_hz: Sequence[float] | None = None
    corrector_damping: Sequence[float] = (1 / math.sqrt(2),) * 3
    kp_override: Sequence[float] | None = field(default=None, repr=False)
    kd_override: Sequence[float] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "wd_hz", _triple("wd_hz", self.wd_hz))
        object.__setattr__(self, "zeta", _triple("zeta", self.zeta))
        object.__setattr__(self, "ki", _triple("ki", self.ki, allow_zero=True))
        for name in ("lowpass_hz", "observer_hz", "corrector_hz"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _triple(name, getattr(self, name)))
        for name in ("lowpass_damping", "observer_damping", "corrector_damping"):
            object.__setattr__(self, name, _triple(name, getattr(self, name)))
        if self.lowpass_on not in ("feedback", "velocity"):
            raise ValueError(
                f"lowpass_on must be 'feedback' or 'velocity', got {self.lowpass_on!r}")
        for name in ("kp_override", "kd_override"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _triple(name, getattr(self, name),
                                                       allow_zero=True))

    @property
    def kp(self) -> np.ndarray:
        """Proportional gains wd^2 [1/s^2] (eq. 4.4)."""
        if self.kp_override is not None:
            return np.array(self.kp_override)
        return (2 * math.pi * np.array(self.wd_hz)) ** 2

    @property
    def kd(self) -> np.ndarray:
        """Derivative gains 2 zeta wd [1/s] (eq. 4.4)."""
        if self.kd_override is not None:
            return np.array(self.kd_override)
        return 2 * np.array(self.zeta) * 2 * math.pi * np.array(self.wd_hz)

    def replace(self, **changes) -> OuterLoopGains:
        """A copy with some fields changed (validated like the constructor)."""
        return replace(self, **changes)

    @classmethod
    def from_counts_pd(cls, gain: Sequence[float], zero_hz: Sequence[float],
                       ki_counts: Sequence[float] = (0.0, 0.0, 0.0), *,
                       period: float = SERVO_PERIOD_S, **kw) -> OuterLoopGains:
        """From Table 6.1's PD on encoder counts (see the module docstring)."""
        g = np.asarray(gain, dtype=float)
        kp = g * COUNTS_PER_RAD
        kd = kp / (2 * math.pi * np.asarray(zero_hz, dtype=float))
        wd = np.sqrt(kp) / (2 * math.pi)
        ki = np.asarray(ki_counts, dtype=float) * COUNTS_PER_RAD / period
        return cls(wd_hz=wd, ki=ki, kp_override=kp, kd_override=kd, **kw)


@dataclass(frozen=True)
class DecentralizedGains:
    """Per-joint PD in torque units (App. J): tau = kp e + kd de/dt [N m/rad, N m s/rad]."""

    kp: Sequence[float]
    kd: Sequence[float]
    lowpass_hz: Sequence[float] | None = (120.0, 120.0, 120.0)
    lowpass_damping: Sequence[float] = (0.7, 0.7, 0.7)

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", _triple("kp", self.kp))
        object.__setattr__(self, "kd", _triple("kd", self.kd, allow_zero=True))
        if self.lowpass_hz is not None:
            object.__setattr__(self, "lowpass_hz", _triple("lowpass_hz", self.lowpass_hz))
        object.__setattr__(self, "lowpass_damping",
                           _triple("lowpass_damping", self.lowpass_damping))

    @classmethod
    def from_table_j1(cls, gain: Sequence[float] = (0.15, 0.1, 0.1),
                      zero_hz: Sequence[float] = (5.0, 5.0, 5.0),
                      ktau2dac: Sequence[float] = (131.0, 283.0, 356.0)) -> DecentralizedGains:
        kp = np.asarray(gain, dtype=float) * COUNTS_PER_RAD / np.asarray(ktau2dac, dtype=float)
        return cls(kp=kp, kd=kp / (2 * math.pi * np.asarray(zero_hz, dtype=float)))


#: Tables I.1-I.3 (simulation gains per structure). The corrector cut-off is not given in
#: the report; our assumption: half the observer frequency.
REPORT_GAINS: dict[str, OuterLoopGains] = {
    "pd": OuterLoopGains(wd_hz=(3.2, 1.3, 4.0)),
    "pd_lowpass": OuterLoopGains(wd_hz=(5.5, 2.2, 2.8), lowpass_hz=(25.0, 7.0, 10.0)),
    "observer_corrector": OuterLoopGains(wd_hz=(11.0, 4.0, 12.5),
                                         observer_hz=(12.5, 7.0, 13.0),
                                         corrector_hz=(6.25, 3.5, 6.5)),
}

#: Crossover frequencies [Hz] the report lists in Tables I.1-I.3.
TABLE_I_CROSSOVER_HZ: dict[str, tuple[float, float, float]] = {
    "pd": (6.0, 6.0, 7.0),
    "pd_lowpass": (12.0, 6.0, 5.5),
    "observer_corrector": (8.0, 5.0, 8.0),
}

#: The final controller of ch. 6 (Table 6.1 "tuned on system" with the static integrator,
#: 120 Hz / 0.7 lowpass on the PD output), used for Table 6.4.
FINAL_GAINS = OuterLoopGains.from_counts_pd(
    gain=(0.0125, 0.01, 0.0125), zero_hz=(20.0, 15.0, 30.0),
    ki_counts=(0.000029, 0.000025, 0.0001),
    lowpass_hz=(120.0, 120.0, 120.0), lowpass_on="feedback",
)

#: App. J, Table J.1 (decentralised PD, gains converted with the final Ktau2dac).
DECENTRALIZED_GAINS = DecentralizedGains.from_table_j1()
