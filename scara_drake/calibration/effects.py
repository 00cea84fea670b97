"""The unknown effects of the calibrated twin: each physical, bounded and documented.

Each :class:`Effect` is one scalar of the real robot that the report does not give as a
number, with the bounds the report's own pages allow, and the value the fit starts from.
A parameter vector is fitted in its *coordinate* (``log``: the natural log of the value
over its start, else the value itself), so least-squares steps are relative for scale
parameters and absolute for the blend.

Groups (see :data:`EFFECTS`):

* ``ktau``: the amplifier's Ktau2dac over the controller's final one (Table 6.2: calculated
  104 / 256 / 339, tuned 118 / 292 / 356, measured 131 / 283 / 408, final 131 / 283 / 356
  counts per N m). The bounds span Table 6.2's three columns widened by 5 %: the report
  says the measurement held the force "at a constant value manually" (ch. 6 summary), and
  the 10 Hz level of Figs. 6.1-6.3 (43 dB against -72 dB + 115 dB, section 6.1) leaves
  about 1 dB (12 %) to "incorrect values for Ktau2dac".
* ``plant``: the true arm's base parameter set between Table 2.2's SolidEdge column (0) and
  its spectra-fit column (1), while the decoupler keeps the spectra-fit model (the report's
  final one: "using the model parameters obtained by fitting the spectra results in better
  performance", ch. 6 summary).
* ``flex``: each joint's first (non-collocated) resonance of
  :mod:`scara_drake.systems.flexible`: frequency and participation (damping stays at the
  fitted set's). Figs. 6.1-6.3 and H.1-H.3 plot the decoupled spectra from 1 Hz to 500 Hz
  and show the first peaks between a few tens of Hz and about 150 Hz (section 2.4: "the
  first resonance is due to vibrations at the base", shifting with the configuration);
  the bounds are 25-150 Hz and a participation of -0.02 to -0.7 (a peak 0.3-10 times the
  rigid line at damping 0.03).
* ``friction``: Coulomb and viscous joint friction per joint (section 8.2: friction,
  "although small", deteriorates the decoupling; App. G's last sentence). The plant has no
  friction field yet (branch wt/laws adds ``joint_friction`` to LoopConfig); until then
  :func:`check_available` refuses this group with a message naming the missing field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..constants import KTAU2DAC_FINAL
from ..loop_config import config_fields
from ..parameters import REVOLUTE_JOINTS

__all__ = ["EFFECTS", "Effect", "FRICTION_FIELD", "check_available", "effect",
           "friction_available"]

#: The LoopConfig field the friction group needs (added on branch wt/laws).
FRICTION_FIELD = "joint_friction"

#: Table 6.2 [counts per N m]: calculated, tuned, measured (final = KTAU2DAC_FINAL).
TABLE_6_2 = {"calculated": (104.0, 256.0, 339.0), "tuned": (118.0, 292.0, 356.0),
             "measured": (131.0, 283.0, 408.0)}


@dataclass(frozen=True)
class Effect:
    """One unknown of the robot: ``start`` value, ``low`` < ``high`` bounds, ``log``
    coordinate or not, its group, unit and the report page that bounds it."""

    name: str
    group: str
    start: float
    low: float
    high: float
    unit: str
    source: str
    log: bool = True

    def __post_init__(self) -> None:
        for k in ("start", "low", "high"):
            v = getattr(self, k)
            if not (isinstance(v, int | float) and math.isfinite(v)):
                raise ValueError(f"effect {self.name!r}: {k} must be finite, got {v!r}")
        if not self.low < self.high:
            raise ValueError(f"effect {self.name!r}: bounds inverted or empty: low "
                             f"{self.low!r} >= high {self.high!r}")
        if not self.low <= self.start <= self.high:
            raise ValueError(f"effect {self.name!r}: start {self.start!r} outside "
                             f"[{self.low!r}, {self.high!r}]")
        if self.log and (self.low * self.high <= 0 or self.start == 0):
            raise ValueError(f"effect {self.name!r}: a log coordinate needs bounds of one "
                             f"sign, got [{self.low!r}, {self.high!r}]")

    def to_coord(self, value: float) -> float:
        return math.log(value / self.start) if self.log else float(value)

    def from_coord(self, x: float) -> float:
        return self.start * math.exp(x) if self.log else float(x)

    @property
    def coord_bounds(self) -> tuple[float, float]:
        lo, hi = self.to_coord(self.low), self.to_coord(self.high)
        return (min(lo, hi), max(lo, hi))


def _ktau() -> list[Effect]:
    out = []
    for j, name in enumerate(REVOLUTE_JOINTS):
        cols = [TABLE_6_2[c][j] / KTAU2DAC_FINAL[j] for c in TABLE_6_2]
        out.append(Effect(f"ktau_{name}", "ktau", TABLE_6_2["measured"][j] / KTAU2DAC_FINAL[j],
                          0.95 * min(cols), 1.05 * max(cols), "amplifier / controller "
                          "Ktau2dac", "Table 6.2; section 6.1 (43 + 72 dB vs 115 dB)"))
    return out


_FLEX_START = {"shoulder": (65.0, -0.30), "elbow": (80.0, -0.353), "wrist": (85.0, -0.109)}


def _flex() -> list[Effect]:
    out = []
    for name in REVOLUTE_JOINTS:
        f0, c0 = _FLEX_START[name]
        out.append(Effect(f"mode_hz_{name}", "flex", f0, 25.0, 150.0, "Hz",
                          "Figs. 6.1-6.3, H.1-H.3; section 2.4"))
        out.append(Effect(f"mode_part_{name}", "flex", c0, -0.7, -0.02, "-",
                          "Figs. 6.1-6.3 (peak height over the rigid line)"))
    return out


def _friction() -> list[Effect]:
    out = []
    for name in REVOLUTE_JOINTS:
        out.append(Effect(f"coulomb_{name}", "friction", 0.05, 0.0, 2.0, "N m",
                          "section 8.2; App. G", log=False))
        out.append(Effect(f"viscous_{name}", "friction", 0.01, 0.0, 0.5, "N m s/rad",
                          "section 8.2; App. G", log=False))
    return out


#: Every effect the twin knows, by name.
EFFECTS: dict[str, Effect] = {e.name: e for e in (
    _ktau() + [Effect("plant_blend", "plant", 0.5, 0.0, 1.0,
                      "0 SolidEdge .. 1 spectra fit", "Table 2.2; ch. 6 summary", log=False)]
    + _flex() + _friction())}


def friction_available() -> bool:
    """True once LoopConfig has the friction field (branch wt/laws)."""
    return FRICTION_FIELD in {f.name.rsplit(".", 1)[-1] for f in config_fields()}


def effect(name: str) -> Effect:
    """The effect called ``name`` (ValueError naming it and the choices otherwise)."""
    if name not in EFFECTS:
        raise ValueError(f"unknown effect {name!r}; choose from {sorted(EFFECTS)}")
    return EFFECTS[name]


def check_available(names) -> None:
    """Raise ValueError for an unknown effect or one whose field the loop lacks."""
    for n in names:
        e = effect(n)
        if e.group == "friction" and not friction_available():
            raise ValueError(f"effect {n!r} needs LoopConfig.{FRICTION_FIELD} (arm joint "
                             "friction, branch wt/laws), which this LoopConfig does not have")
