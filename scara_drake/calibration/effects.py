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
  :mod:`scara_drake.systems.flexible`: frequency and participation, and (optional, not in
  the shipped fit unless its twin file lists it) damping. Figs. 6.1-6.3 and H.1-H.3 plot
  the decoupled spectra from 1 Hz to 500 Hz and show the first peaks between a few tens of
  Hz and about 150 Hz (section 2.4: "the first resonance is due to vibrations at the
  base", shifting with the configuration); the bounds are 25-150 Hz and a participation of
  -0.02 to -0.7 (a peak 0.3-10 times the rigid line at damping 0.03).
  ``mode_damping_<joint>`` (:data:`OPTIONAL_EFFECTS`): the first mode's damping ratio,
  starting at the fitted set's (0.03 / 0.01 / 0.01, :data:`~scara_drake.systems.flexible.
  FITTED_MODES`), so a twin without it is unchanged. No page gives a damping; the report's
  spectra show each first resonance as a peak above the rigid line. Bounds [0.005, 0.1]:
  0.5 % is the low end of a bolted steel / aluminium frame's structural damping, and above
  0.1 a mode of the largest participation (0.7) rises at most 0.7 / (2 * 0.1) = 3.5 times
  (11 dB) above the rigid line, the least of the peaks the figures are read to show (a
  participation of 0.3 at 0.1: 1.5 times, 3.5 dB, hardly a peak). The peak height |c| /
  (2 zeta) at the corners of the box spans 0.1 (-20 dB) to 70 (37 dB): the box is the
  physical bound of each number alone, not of their ratio.
* ``friction``: Coulomb fc and viscous fv joint friction per joint in the plant
  (:class:`~scara_drake.systems.friction.JointFriction`, eq. 7.2 per joint, via
  ``build_closed_loop(joint_friction=...)``); the decoupler keeps the report's: no
  compensation. Section 2.1 calls the friction of the direct drives "very low" and 8.2 says
  that, "although small", it influences the dynamic behaviour. Bounds:

  - fc in [0, App. D's smallest applied torque]: the Ktau2dac measurement (section 2.3,
    App. D, Figs. D.1-D.3) pushes each joint at rest in closed loop with 10 N (shoulder,
    elbow) and 6 N (wrist) at R = 0.21 m and reads a DAC level from that force on; a
    static friction as large as that torque (2.1, 2.1, 1.26 N m) would have held the push
    with no DAC change. All three are further capped by the simulation, not the robot:
    inside the sign's tolerance (eps = 1e-2 rad/s) the plant's regularised law is a damper
    C = diag(max(fc, fs) / eps + fv) on the joints at rest, whose decay rates on the
    coupled arm are the eigenvalues of M(q)^-1 C; the fixed 1 ms RK2 step needs h times the
    largest below 2 (:func:`~scara_drake.systems.friction.check_rk2_stable`, which the
    plant applies). One joint alone allows 2 eps / (h max_q (M^-1)_jj); the caps are one
    fraction s of those (App. D's push where lower) for which the box's corner (every joint
    at its cap, fv at its bound) decays at 95 % of 2 / h on the worst plant between Table
    2.2's columns (:data:`BLENDED_PLANTS`): s = 0.43, 1.869, 0.324, 0.148 N m
    (:data:`RK2_COULOMB_CAP`; the rates grow with every slope, so the whole box is stable).
    Until 2026-12-25 the caps were each joint's alone (2.1, 0.71, 0.33 N m; before that
    the single-joint 2 eps M_jj / h), whose corner decays 1.7 times too fast; a fit never
    came near (Coulomb <= 0.23 N m), but a Stribeck peak at the former single-joint cap
    made the wrist chatter in a limit cycle no safety stop saw. The starts stay those of
    every fit since 2026-12-23 (:data:`COULOMB_START`, 0.21, 0.21, 0.05 N m).
  - fv in [0, 1.23 * 2 pi * 1 Hz / max_q (M_hat^-1)_jj] (:func:`viscous_cap`): section 6.1
    finds the decoupled spectra (Figs. 6.1-6.3) within 4 dB of 1/s^2 at low frequency,
    from 1 Hz; the decoupled loop commands accelerations, so a viscous term enters joint
    j's decoupled plant as 1 / (s^2 + fv (M_hat^-1)_jj s), which lies below 1 / s^2 by
    sqrt(1 + (fv (M_hat^-1)_jj / w)^2), 4 dB at 1.23. On the largest (M_hat^-1)_jj of the
    four configurations of section 4.2 (:data:`MAX_INVERSE_DIAGONAL`) this is 1.674,
    0.290, 0.132 N m s/rad. (Until 2026-12-25 the single-joint 1 / min_q M_jj, 1.89, 1.41,
    0.19; the starts stay 2 % of those, :data:`VISCOUS_START`.)

  - optional, not in the shipped fit (:data:`OPTIONAL_EFFECTS`): a Stribeck peak per
    joint, ``JointFriction(stribeck=(fs, vs))`` (Fig. 7.1 shows one on the vertical
    axis; no page measures one on the arm). ``stribeck_<joint>`` in [0, 1] places the
    static friction fs between the joint's Coulomb level (0: no peak) and the cap of fc
    (1): fs = fc + stribeck (cap - fc), so fs stays within App. D's push at rest (which
    bounds exactly the friction at rest) and within the RK2 cap, which holds for
    max(fc, fs), the slope of the regularised sign. ``stribeck_velocity``: one vs [rad/s]
    for the three joints in [0.02, 0.56]: below twice the sign's tolerance (1e-2 rad/s)
    the peak lies inside the band where the plant's law is linear and is not resolved;
    above a tenth of Table 6.4's peak joint speed (5.6 rad/s) it would be a speed-dependent
    level over the whole move rather than the low-speed end of the friction curve.
    Starting at 0, they leave the twin's friction Coulomb + viscous; the fit's first step
    (3 % of the range) already puts a peak in, so both have a derivative from the second
    iteration on (vs none while there is no peak: its standard error is then inf).
  - optional, not in the shipped fit: ``stick_slip`` in [0, 1], the plant's friction law.
    0 is the regularised sign (no stick phase: a joint under any torque creeps); above 0
    the elasto-plastic stick-slip law of ``JointFriction(bristle=...)`` (section 7.4 asks
    for a more realistic friction model and names LuGre), its bristle from
    :func:`~scara_drake.systems.friction.bristle_for_arm` at omega h = ``stick_slip`` on
    :data:`BLENDED_PLANTS` and the 1 ms servo period: no mode of the stuck coupled arm
    rings faster than omega, critically damped at its stiffest, stiffer with the value, 1
    the stiffest the plant's RK2 step keeps a factor 2 from its edge (omega h = 2). Until
    2026-12-25 the bristle was sized on each joint's smallest M_jj
    (:func:`~scara_drake.systems.friction.bristle_for`), which the coupled arm's modes
    outran: RK2 grew them 21-59 times a step until the slip projection clipped the
    bristle, and the stopped joints rang at 1e-3 to 7e-3 rad/s (now 1.9e-5 to 4.0e-4 on
    motions 1 and 7). The robot's pre-sliding stiffness is not measured on any page; the
    value is the numerical bound, as the Coulomb caps are. A fit holds it ``fixed``
    (``scripts/fit_twin.py --stick-slip 1``): at 0 the law switches.
* ``wires``: the wires across each joint (section 2.1: the stoppers are there so that the
  links "cannot rotate infinitely which prevents the electrical wires to brake"; section
  2.2: the SolidEdge model "does not contain wires"), a linear spring per joint in the
  plant, ``wire_<joint>`` = k [N m/rad] of
  :class:`~scara_drake.systems.stiffness.JointStiffness` (``build_closed_loop(
  joint_stiffness=...)``), relaxed at the motion's start; the decoupler does not know it.
  Start 0 (no wires); optional (:data:`OPTIONAL_EFFECTS`): the cross-validation of
  2026-12-25 with the bounds below gave the model with them a higher left-out score than
  the one without (0.958 against 0.919 with the friction ranges on the coupled arm; 1.183
  against 1.043 with the former ones; 0.985 with the too-wide bounds of before review
  21), so the shipped twin has none (docs/calibration.md, "The wires"). Bounds [0, (1 -
  10^(-4/20)) (2 pi 1 Hz)^2 / max_q (M_hat^-1)_jj]: the decoupled loop acts on
  accelerations, so joint j's wire enters its decoupled plant as 1 / (s^2 + k
  (M_hat^-1)_jj), which rises over the rigid 1 / s^2 by 1 / (1 - k (M_hat^-1)_jj / w^2);
  section 6.1 finds the decoupled spectra within 4 dB of 1/s^2 from 1 Hz. On the largest
  (M_hat^-1)_jj of section 4.2's four configurations (spectra-fit model,
  :data:`MAX_INVERSE_DIAGONAL`; the elbow's and the wrist's at the extended arm) this is
  3.16, 0.55, 0.25 N m/rad. (Until review 21 the bounds were the single-joint form on 1 /
  min_q M_jj, 3.56 / 2.65 / 0.36, too wide by 1.13 / 4.85 / 1.46 and a 1.34 Hz mode of the
  extended arm at the elbow's.) Table I's loop
  analysis leaves the wires out (:func:`~scara_drake.calibration.targets.tune_twin` says
  by how much that matters).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..configurations import CONFIGURATIONS
from ..constants import KTAU2DAC_FINAL
from ..dynamics import mass_matrix
from ..identification.model import (
    TABLE_2_2_SOLIDEDGE,
    TABLE_2_2_SPECTRA_FIT,
    spectra_fit_parameters,
)
from ..loop_config import config_fields
from ..parameters import REVOLUTE_JOINTS
from ..systems.flexible import FITTED_MODES
from ..systems.friction import JointFriction, fastest_coupled_rate, grid_inverse_inertias

__all__ = ["EFFECTS", "MODE_DAMPING_BOUNDS", "OPTIONAL_EFFECTS", "Effect", "FRICTION_FIELD",
           "check_available", "effect", "friction_available"]

#: The LoopConfig field the friction group drives.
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


#: The first-mode damping ratio's bounds (module docstring).
MODE_DAMPING_BOUNDS = (0.005, 0.1)


def _damping() -> list[Effect]:
    lo, hi = MODE_DAMPING_BOUNDS
    return [Effect(f"mode_damping_{name}", "flex", FITTED_MODES[name][0].damping, lo, hi,
                   "-", "Figs. 6.1-6.3, H.1-H.3 (peak width); section 2.4")
            for name in REVOLUTE_JOINTS]


#: App. D: the smallest force pushed at R = 0.21 m per joint [N] (Figs. D.1-D.3).
APP_D_SMALLEST_FORCE_N = {"shoulder": 10.0, "elbow": 10.0, "wrist": 6.0}
#: App. D's lever [m].
APP_D_RADIUS_M = 0.21
#: The smallest M_jj over section 4.2's four configurations, spectra-fit model [kg m^2].
MIN_DIAGONAL_INERTIA = {"shoulder": 0.2445, "elbow": 0.1819, "wrist": 0.025}
#: 4 dB of section 6.1: fv / (M w) where sqrt(1 + x^2) = 10^(4/20).
SPECTRA_4DB_RATIO = math.sqrt(10.0 ** (4.0 / 10.0) - 1.0)
#: The plants between Table 2.2's columns (SolidEdge 0 .. spectra fit 1, the
#: ``plant_blend`` effect) on which the simulation's numerical caps are sized: their base
#: parameters a1..a6, rows for the blends 0, 0.25, 0.5, 0.75, 1.
BLENDED_PLANTS = np.array([(1.0 - b) * np.asarray(TABLE_2_2_SOLIDEDGE)
                           + b * np.asarray(TABLE_2_2_SPECTRA_FIT)
                           for b in (0.0, 0.25, 0.5, 0.75, 1.0)])
#: The plant's fixed RK2 step [s] (1 kHz) and the regularised sign's tolerance [rad/s].
_STEP_S, _SIGN_EPS = 1e-3, JointFriction().velocity_tolerance
#: The fraction of the RK2 limit the caps keep (a 5 % margin).
RK2_MARGIN = 0.95


def _worst_inverse_inertias() -> np.ndarray:
    """M(q)^-1 of every blended plant on the friction check's grid, stacked."""
    return np.concatenate([grid_inverse_inertias(tuple(map(float, row)))
                           for row in BLENDED_PLANTS])


def _rk2_coulomb_cap() -> dict[str, float]:
    """The Coulomb caps [N m] (module docstring): s times each joint's own limit 2 eps /
    (h max (M^-1)_jj), App. D's push where lower (the shoulder), with the one factor s for
    which the box's corner (every joint at its cap, fv at its bound) decays at 95 % of the
    RK2 limit 2 / h on the worst blended plant; every point of the box is then stable (the
    rates grow with every slope)."""
    inv = _worst_inverse_inertias()
    alone = 2.0 * _SIGN_EPS / (_STEP_S * np.diagonal(inv, axis1=1, axis2=2).max(axis=0))
    push = np.array([APP_D_SMALLEST_FORCE_N[n] * APP_D_RADIUS_M for n in REVOLUTE_JOINTS])
    fv = np.array([viscous_cap(n) for n in REVOLUTE_JOINTS])

    def rate(s: float) -> float:
        return fastest_coupled_rate(np.minimum(push, s * alone) / _SIGN_EPS + fv, inv)[0]

    lo, hi, target = 0.0, 1.0, RK2_MARGIN * 2.0 / _STEP_S
    for _ in range(60):                       # bisection: rate(s) grows with s
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if rate(mid) <= target else (lo, mid)
    return {n: float(lo * alone[j]) for j, n in enumerate(REVOLUTE_JOINTS)}


#: The Coulomb effects' starts [N m]: a tenth of App. D's torque (the wrist's of the former
#: 0.5 N m cap), those of every fit since 2026-12-23.
COULOMB_START = {"shoulder": 0.21, "elbow": 0.21, "wrist": 0.05}


#: The viscous effects' starts [N m s/rad]: 2 % of the former single-joint bound 1.23 (2 pi
#: 1 Hz) M_min (0.038, 0.028, 0.0039), those of every fit since 2026-12-23.
VISCOUS_START = {n: 0.02 * SPECTRA_4DB_RATIO * 2.0 * math.pi * MIN_DIAGONAL_INERTIA[n]
                 for n in REVOLUTE_JOINTS}


def _friction() -> list[Effect]:
    out = []
    for name in REVOLUTE_JOINTS:
        out.append(Effect(f"coulomb_{name}", "friction", COULOMB_START[name], 0.0,
                          friction_cap(name), "N m",
                          "App. D (Figs. D.1-D.3); sections 2.1, 8.2", log=False))
        out.append(Effect(f"viscous_{name}", "friction", VISCOUS_START[name], 0.0,
                          viscous_cap(name), "N m s/rad",
                          "section 6.1 (4 dB from 1 Hz); Figs. 6.1-6.3", log=False))
    return out


#: The Stribeck velocity's bounds [rad/s] (module docstring): twice the plant's sign
#: tolerance, a tenth of Table 6.4's peak joint speed.
STRIBECK_VELOCITY_BOUNDS = (2.0 * JointFriction().velocity_tolerance, 0.1 * 5.6)


def friction_cap(name: str) -> float:
    """The bound of joint ``name``'s friction at rest [N m]: App. D's smallest pushed
    torque, or the plant's RK2 cap where lower (the wrist)."""
    return min(APP_D_SMALLEST_FORCE_N[name] * APP_D_RADIUS_M, RK2_COULOMB_CAP[name])


#: 4 dB of section 6.1 for a spring: k / (M w^2) where 1 / (1 - x) = 10^(4/20).
SPECTRA_4DB_SPRING_RATIO = 1.0 - 10.0 ** (-4.0 / 20.0)


def _max_inverse_diagonal() -> dict[str, float]:
    """max over section 4.2's four configurations of (M_hat^-1)_jj [1 / (kg m^2)], the
    decoupler's spectra-fit model: what a joint torque does to its decoupled acceleration."""
    a = spectra_fit_parameters().bps()
    inv = np.array([np.diag(np.linalg.inv(mass_matrix(np.asarray(q, dtype=float), a)))
                    for q in CONFIGURATIONS.values()])
    return {n: float(inv[:, j].max()) for j, n in enumerate(REVOLUTE_JOINTS)}


#: The largest (M_hat^-1)_jj over section 4.2's four configurations [1 / (kg m^2)].
MAX_INVERSE_DIAGONAL = _max_inverse_diagonal()


def viscous_cap(name: str) -> float:
    """The bound of joint ``name``'s viscous friction [N m s/rad] (module docstring): 4 dB
    of its decoupled plant at 1 Hz on the largest (M_hat^-1)_jj."""
    return SPECTRA_4DB_RATIO * 2.0 * math.pi / MAX_INVERSE_DIAGONAL[name]


#: The Coulomb caps of the simulation [N m] (module docstring; :func:`_rk2_coulomb_cap`).
RK2_COULOMB_CAP = _rk2_coulomb_cap()


def wire_cap(name: str) -> float:
    """The bound of joint ``name``'s wire stiffness [N m/rad] (module docstring): 4 dB of
    its decoupled plant at 1 Hz on the largest (M_hat^-1)_jj."""
    return SPECTRA_4DB_SPRING_RATIO * (2.0 * math.pi) ** 2 / MAX_INVERSE_DIAGONAL[name]


def _wires() -> list[Effect]:
    return [Effect(f"wire_{name}", "wires", 0.0, 0.0, wire_cap(name), "N m/rad",
                   "sections 2.1 (the wires and stoppers), 2.2, 6.1 (4 dB from 1 Hz)",
                   log=False)
            for name in REVOLUTE_JOINTS]


def _stribeck() -> list[Effect]:
    out = [Effect(f"stribeck_{name}", "friction", 0.0, 0.0, 1.0,
                  "0 no peak (fs = fc) .. 1 fs at the cap of fc",
                  "App. D (Figs. D.1-D.3, the push at rest); Fig. 7.1", log=False)
           for name in REVOLUTE_JOINTS]
    lo, hi = STRIBECK_VELOCITY_BOUNDS
    out.append(Effect("stribeck_velocity", "friction", 0.1, lo, hi, "rad/s",
                      "Fig. 7.1; Table 6.4's 5.6 rad/s"))
    return out


def _stick_slip() -> list[Effect]:
    return [Effect("stick_slip", "friction", 0.0, 0.0, 1.0,
                   "0 regularised sign .. 1 stick-slip bristle at omega h = 1",
                   "section 7.4 (LuGre); the plant's 1 ms RK2 step", log=False)]


#: Every effect the twin knows, by name.
EFFECTS: dict[str, Effect] = {e.name: e for e in (
    _ktau() + [Effect("plant_blend", "plant", 0.5, 0.0, 1.0,
                      "0 SolidEdge .. 1 spectra fit", "Table 2.2; ch. 6 summary", log=False)]
    + _flex() + _friction() + _stribeck() + _stick_slip() + _damping() + _wires())}

#: The effects a fit leaves out unless asked for (the Stribeck peak, the stick-slip law,
#: the first modes' damping and the wires, module docstring).
OPTIONAL_EFFECTS: tuple[str, ...] = tuple(e.name for e in _stribeck() + _stick_slip()
                                          + _damping() + _wires())


def friction_available() -> bool:
    """True when LoopConfig has the joint friction field (it has since issue 22)."""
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
                             "friction), which this LoopConfig does not have")
