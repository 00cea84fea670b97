"""Flexible dynamics added to the diagonal of the rigid model (report section 2.4).

The report models each joint as G = G_rigid + G_flex, with the flexible part added to the
diagonal terms only (the off-diagonal flexible dynamics are unknown and set to zero). Its
fits exist only as pictures (Figs. 2.5, 6.1-6.3, H.1-H.3), so the default mode set here is
OUR documented assumption:

Each mode k of joint i adds   G_flex,ii(s) += c_k / (J_i (s^2 + 2 zeta_k w_k s + w_k^2))

to the torque-to-angle transfer function, where J_i is a reference inertia of the joint
(the diagonal inertia in the extended configuration, the report's critical case) and c_k the
dimensionless modal participation: above w_k the mode adds c_k / (J_i s^2) to the rigid line,
and its peak rises |c_k| / (2 zeta_k) above it at w_k. Negative c_k is a non-collocated mode
(resonance before antiresonance, the phase drops by 180 deg), the kind that limits a PD loop;
positive c_k a collocated one. Each joint has a lightly damped non-collocated base/bearing
mode (section 2.4: "the first resonance is due to vibrations at the base") and a higher
collocated link mode (zeta 0.02, 180 / 140 / 250 Hz).

Two mode sets:

* :data:`TABLE_I_MODES` (our first assumption): first modes at 65 / 27 / 80 Hz, damping
  0.03, participation -0.3, chosen so that the largest plain PD meeting the 6 dB rule
  (``analysis.loops.tune``) is Table I's, wd = 3.2 / 1.3 / 4.0 Hz. With them the gains that
  ran on the robot -- Table 6.1 (elbow mode) and App. J's decentralised PD (wrist mode,
  extended configuration) -- are unstable.
* :data:`FITTED_MODES`, the DEFAULT: fitted to Table I's limit AND the stability of the
  Table 6.1 and J.1 gains (:mod:`scara_drake.identification.flexible_fit`): the elbow's first
  mode at 80 Hz (damping 0.01, participation -0.353), the wrist's at 85 Hz (0.01, -0.109),
  the shoulder's unchanged. Table I's PD still sits at the 6 dB limit, the observer-corrector
  meets it, and the chapter-6 and decentralised loops are stable in every configuration.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.primitives import LinearSystem

from ..dynamics import mass_matrix
from ..lti.hold import sampled_read_ahead
from ..lti.model import LinearModel
from ..parameters import REVOLUTE_JOINTS, ScaraParameters
from .hardware import check_period

__all__ = [
    "FITTED_MODES",
    "TABLE_I_MODES",
    "FlexibleMode",
    "FlexibleModel",
    "default_flexible_model",
    "fitted_flexible_model",
    "table_i_flexible_model",
    "make_flexible",
]


@dataclass(frozen=True)
class FlexibleMode:
    """One resonance: natural frequency [Hz], damping ratio [-], modal participation [-]."""

    freq_hz: float
    damping: float
    participation: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.freq_hz) and self.freq_hz > 0):
            raise ValueError(f"FlexibleMode.freq_hz must be positive, got {self.freq_hz!r}")
        if not (math.isfinite(self.damping) and self.damping > 0):
            raise ValueError(f"FlexibleMode.damping must be positive, got {self.damping!r}")
        if not (math.isfinite(self.participation) and self.participation > -1.0):
            raise ValueError(
                "FlexibleMode.participation must be finite and > -1 (the high-frequency "
                f"inertia must stay positive), got {self.participation!r}"
            )


@dataclass(frozen=True)
class FlexibleModel:
    """Per-joint resonances added to the diagonal of the rigid model (section 2.4).

    ``modes`` maps "shoulder", "elbow", "wrist" to sequences of :class:`FlexibleMode`;
    ``reference_inertia`` maps the same names to J_i [kg m^2].
    """

    modes: Mapping[str, Sequence[FlexibleMode]]
    reference_inertia: Mapping[str, float]
    _frozen: tuple = field(default=(), repr=False, compare=False)

    def __post_init__(self) -> None:
        for name, modes in self.modes.items():
            if name not in REVOLUTE_JOINTS:
                raise ValueError(f"unknown joint {name!r} in flexible modes")
            if isinstance(modes, FlexibleMode) or not isinstance(modes, Sequence) \
                    or not all(isinstance(m, FlexibleMode) for m in modes):
                raise ValueError(f"modes[{name!r}] must be a sequence of FlexibleMode, got "
                                 f"{modes!r}")
        for name in REVOLUTE_JOINTS:
            j = self.reference_inertia.get(name)
            if isinstance(j, bool | str) or not isinstance(j, int | float | np.number) \
                    or not (math.isfinite(j) and j > 0):
                raise ValueError(f"reference_inertia[{name!r}] must be positive, got {j!r}")

    def linear_model(self) -> LinearModel:
        """Continuous LinearModel, 3 inputs (torque [N m]) to 3 outputs (angle [rad])."""
        blocks = []
        for i, name in enumerate(REVOLUTE_JOINTS):
            for mode in self.modes.get(name, ()):
                w = 2 * math.pi * mode.freq_hz
                blocks.append((i, w, mode.damping, mode.participation
                               / self.reference_inertia[name]))
        n = 2 * len(blocks)
        A = np.zeros((n, n))
        B = np.zeros((n, 3))
        C = np.zeros((3, n))
        for k, (i, w, z, g) in enumerate(blocks):
            s = slice(2 * k, 2 * k + 2)
            A[s, s] = [[0.0, 1.0], [-w * w, -2 * z * w]]
            B[2 * k + 1, i] = g
            C[i, 2 * k] = 1.0
        return LinearModel(A, B, C, np.zeros((3, 3)),
                           input_names=tuple(f"tau_{n}" for n in REVOLUTE_JOINTS),
                           output_names=tuple(f"q_flex_{n}" for n in REVOLUTE_JOINTS))

    def frf(self, freqs_hz) -> np.ndarray:
        """G_flex(j w) [frequency, output, input] in rad / (N m)."""
        return self.linear_model().frf(freqs_hz)

    @property
    def is_empty(self) -> bool:
        return not any(len(m) for m in self.modes.values())


#: Modes calibrated to Table I alone (the largest 6 dB PD is Table I's), our first
#: assumption and former default (see the module docstring); they make the Table 6.1 and
#: J.1 gains unstable.
TABLE_I_MODES: dict[str, tuple[FlexibleMode, ...]] = {
    "shoulder": (FlexibleMode(65.0, 0.03, -0.30), FlexibleMode(180.0, 0.02, 0.60)),
    "elbow": (FlexibleMode(27.0, 0.03, -0.30), FlexibleMode(140.0, 0.02, 0.60)),
    "wrist": (FlexibleMode(80.0, 0.03, -0.30), FlexibleMode(250.0, 0.02, 0.60)),
}

#: Fitted modes (scara_drake.identification.flexible_fit.fit_flexible_model): Table I's
#: set with the elbow's and the wrist's first mode moved up and lightened so that Table I's
#: PD still sits at the 6 dB limit while the chapter-6 gains (Table 6.1) and the
#: decentralised PD (Table J.1), which ran on the robot, are stable in every configuration.
FITTED_MODES: dict[str, tuple[FlexibleMode, ...]] = {
    "shoulder": (FlexibleMode(65.0, 0.03, -0.30), FlexibleMode(180.0, 0.02, 0.60)),
    "elbow": (FlexibleMode(80.0, 0.01, -0.353), FlexibleMode(140.0, 0.02, 0.60)),
    "wrist": (FlexibleMode(85.0, 0.01, -0.109), FlexibleMode(250.0, 0.02, 0.60)),
}

#: Default modes: the fitted set (see the module docstring).
DEFAULT_MODES: dict[str, tuple[FlexibleMode, ...]] = FITTED_MODES


def _model(modes: dict[str, tuple[FlexibleMode, ...]],
           params: ScaraParameters | None) -> FlexibleModel:
    p = ScaraParameters.nominal() if params is None else params
    M = mass_matrix(np.array([math.pi] * 3), p.bps())
    return FlexibleModel(modes=modes,
                         reference_inertia={n: float(M[i, i])
                                            for i, n in enumerate(REVOLUTE_JOINTS)})


def default_flexible_model(params: ScaraParameters | None = None) -> FlexibleModel:
    """The default mode set with reference inertias of the extended configuration."""
    return _model(DEFAULT_MODES, params)


def table_i_flexible_model(params: ScaraParameters | None = None) -> FlexibleModel:
    """:data:`TABLE_I_MODES` (calibrated to Tables I.1-I.3 only), extended-configuration
    reference inertias."""
    return _model(TABLE_I_MODES, params)


def fitted_flexible_model(params: ScaraParameters | None = None) -> FlexibleModel:
    """The fitted mode set (:data:`FITTED_MODES`) with the extended configuration's
    reference inertias: one model for Table I's limits AND the stability of the Table 6.1
    and Table J.1 gains (see :mod:`scara_drake.identification.flexible_fit`)."""
    return _model(FITTED_MODES, params)


def make_flexible(model: FlexibleModel | LinearModel, period: float, *,
                  delay_s: float = 0.0, name: str = "flexible") -> LinearSystem:
    """The flexible dynamics as an exact sampled Drake system: one discrete LinearSystem
    named ``name`` (no wrapper diagram, which would cost every simulated period a context).

    Ports: input 0, tau (the held torque acting on the arm, [N m], the ZOH's output);
    output 0, q_flex [rad]: the deflection at the sampling instant, ``delay_s`` before the
    current actuation instant (:func:`scara_drake.lti.hold.sampled_read_ahead`), added to
    the rigid joint angles the encoders read. ``LinearModel.from_drake`` reads it back.
    """
    period = check_period(period)            # "1e-3" or a bool: refused, naming it
    lin = model.linear_model() if isinstance(model, FlexibleModel) else model
    Ad, Bd, Cd, Dd = sampled_read_ahead(lin, period, delay_s)
    if Ad.shape[0] == 0:
        # no modes: a zero output (keep the ports so diagrams stay uniform)
        Ad, Bd, Cd, Dd = np.zeros((1, 1)), np.zeros((1, 3)), np.zeros((3, 1)), np.zeros((3, 3))
    sys = LinearSystem(Ad, Bd, Cd, Dd, period)
    sys.set_name(name)
    return sys
