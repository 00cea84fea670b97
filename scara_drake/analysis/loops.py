"""Sampled-data loop shaping of the decoupled joints (report section 4.2, Tables I.1-I.3).

For a structure (PD, PD + lowpass, PD + observer-corrector), its gains and a configuration,
:func:`open_loop` builds the exact discrete open loop of the servo: the continuous decoupled
plant (Drake linearisation of plant + decoupler at rest, plus the section-2.4 flexible modes
acting on the decoupler torque) behind the ZOH and computation delay
(:func:`~scara_drake.lti.hold.sampled_plant`), in series with the outer loop's
exact state space (:func:`scara_drake.diagrams.fused_outer_loop`). Per joint it gives the
crossover, phase and gain margins, sensitivity peak (the 6 dB rule) and closed-loop bandwidth.

:func:`tune` finds the largest gains whose sensitivity peak stays at or under 6 dB in every
configuration of a grid with the worst-case model; :func:`check_requirements` evaluates the
mission's two requirements (decoupled axes; bandwidth > 10 Hz in any configuration).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, is_dataclass, replace
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import constants
from ..arm import Arm
from ..configurations import CONFIGURATIONS as _CONFIGURATIONS
from ..diagrams import fused_outer_loop
from ..gains import DECENTRALIZED_GAINS, REPORT_GAINS, TABLE_I_CROSSOVER_HZ, OuterLoopGains
from ..loop_config import OUTER_LOOPS, HardwareConfig, resolve_gains
from ..lti.hold import sampled_plant
from ..lti.linearize import linearize_continuous
from ..lti.minimal import DEFAULT_RTOL
from ..lti.model import LinearModel, freqs_log
from ..parameters import REVOLUTE_JOINTS, ScaraParameters
from ..systems.arm_blocks import ArmHardware, widen_and_bisect
from ..systems.flexible import FlexibleModel, default_flexible_model
from ..systems.plant import make_plant
from ..validators import as_q, number_or_nan, renamed_keyword
from .arm_loops import (
    ArmLoopAnalysis,
    ArmRequirementReport,
    ArmTuneResult,
    arm_check_requirements,
    arm_open_loop,
    arm_tune,
)
from .decoupling import (
    coupled_frf,
    decoupled_linear_model,
    decoupling_margins_db,
    worst_case_decoupling,
)
from .margins import (
    LoopMargins,
    _check_grid,
    loop_margins,
    own_loop_model,
    own_loop_stable,
    own_loop_verdicts,
    refine_crossings,
    refine_sensitivity_peaks,
    unstable_note,
)
from .margins import joint_bandwidth as _joint_bandwidth
from .wiring import wiring_controller, wiring_name

if TYPE_CHECKING:
    import control

__all__ = [
    "DECOUPLED_STRUCTURES",
    "JointLoop",
    "LoopAnalysis",
    "open_loop",
    "resonance_grid",
    "analyze_loops",
    "tune",
    "TuneResult",
    "check_requirements",
    "RequirementReport",
    "CONFIGURATIONS",
]

DECOUPLED_STRUCTURES = ("pd", "pd_lowpass", "observer_corrector")
STRUCTURES = DECOUPLED_STRUCTURES + ("decentralized",)
#: How often :func:`tune` doubles the top of ``scale_bounds`` that still meets the rule.
_WIDENINGS = 40

#: Configurations of the report's studies (App. G, I) by short key: a view of
#: :data:`scara_drake.configurations.CONFIGURATIONS`.
CONFIGURATIONS = _CONFIGURATIONS


def _flex(flexible: Any, params: ScaraParameters) -> FlexibleModel | None:
    if flexible is False or flexible is None:
        return None
    if flexible is True:
        return default_flexible_model(params)
    if isinstance(flexible, FlexibleModel):
        return flexible
    raise ValueError(f"flexible must be a bool or a FlexibleModel, got {flexible!r}")


def decoupled_plant(q: Sequence[float], *, plant_params: ScaraParameters | None = None,
                    model_params: ScaraParameters | None = None,
                    flexible: Any = True,
                    dac_gain: Sequence[float] | None = None) -> LinearModel:
    """Continuous decoupled plant u [rad/s^2] -> measured joint angle [rad] at rest at q.

    Rigid part from Drake's linearisation (:func:`decoupling.decoupled_linear_model`),
    flexible modes acting on the decoupler torque M_hat(q) u; ``dac_gain`` multiplies the
    torque by Ktau2dac_controller / Ktau2dac_amplifier (Tables 6.2-6.3) when they differ.
    """

    p = ScaraParameters.nominal() if plant_params is None else plant_params
    lin = decoupled_linear_model(q, plant_params=p, model_params=model_params,
                                 include_torque=True)
    n = lin.n_states
    rigid = LinearModel(lin.A, lin.B, lin.C[:3], lin.D[:3])
    m_hat = lin.D[3:] + lin.C[3:] @ np.zeros((n, 3))
    g = np.ones(3) if dac_gain is None else np.asarray(dac_gain, dtype=float)
    if not np.allclose(g, 1.0):
        # the amplifier delivers g * tau: the rigid response scales by M^-1 (g * M_hat)
        rigid = LinearModel(lin.A, lin.B @ np.linalg.solve(m_hat, np.diag(g) @ m_hat),
                            lin.C[:3], lin.D[:3])
    fm = _flex(flexible, p)
    if fm is None or fm.is_empty:
        return rigid
    torque = LinearModel(np.zeros((0, 0)), np.zeros((0, 3)), np.zeros((3, 0)),
                         np.diag(g) @ m_hat)
    return rigid.parallel(torque.series(fm.linear_model()))


def coupled_plant(q: Sequence[float], *, plant_params: ScaraParameters | None = None,
                  flexible: Any = True) -> LinearModel:
    """Continuous UNdecoupled plant tau [N m] -> measured joint angle [rad] at rest at q.

    Drake's linearisation of the (vertical-clamped) plant: M(q)^-1 / s^2 (App. B), plus the
    flexible modes of section 2.4 on the diagonal.
    """

    p = ScaraParameters.nominal() if plant_params is None else plant_params
    plant = make_plant(p, vertical="clamped")
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, np.asarray(q, dtype=float))
    plant.get_actuation_input_port().FixValue(ctx, np.zeros(3))
    lin = linearize_continuous(plant, ctx, input_port=plant.get_actuation_input_port().get_index(),
                               output_port=plant.get_state_output_port().get_index())
    rigid = LinearModel(lin.A, lin.B, lin.C[:3], lin.D[:3])
    fm = _flex(flexible, p)
    if fm is None or fm.is_empty:
        return rigid
    return rigid.parallel(fm.linear_model())


@dataclass(frozen=True)
class JointLoop:
    """One joint's sampled-data loop: margins (section 4.2) and closed-loop bandwidth."""

    joint: str
    margins: LoopMargins
    bandwidth_hz: float | None
    stable: bool
    #: the loop's sampled plant and outer-loop controller (:class:`LoopAnalysis` sets them)
    sampled_data: tuple[LinearModel, LinearModel] | None = field(default=None, repr=False,
                                                                 compare=False)

    @property
    def crossover_hz(self) -> float | None:
        return self.margins.crossover_hz

    @property
    def sensitivity_peak_db(self) -> float:
        return self.margins.sensitivity_peak_db

    def as_dict(self) -> dict[str, Any]:
        d = self.margins.as_dict()
        d.update(joint=self.joint, bandwidth_hz=self.bandwidth_hz, stable=self.stable)
        return d

    def model(self) -> LinearModel:
        """This joint's open loop L_jj = -C_j P_j (the loop broken at its command u_j, the
        other joints open), discrete, with every state of the MIMO loop: the other joints'
        integrators, delays and modes stay, uncontrollable or unobservable from u_j
        (:func:`~scara_drake.analysis.margins.own_loop_model`)."""
        if self.sampled_data is None:
            raise ValueError(f"JointLoop {self.joint!r} was made without its sampled plant "
                             "and controller (take it from a LoopAnalysis)")
        plant, controller = self.sampled_data
        return own_loop_model(plant, controller, REVOLUTE_JOINTS.index(self.joint),
                              self.joint)

    def own_loop_stable(self, *, rtol: float = DEFAULT_RTOL) -> bool:
        """Whether this joint's own loop is stable: negative unity feedback around the
        minimal :meth:`model` (u_j -> u_j with the other joints open; their uncontrollable
        integrators left out, :meth:`scara_drake.lti.LinearModel.minimal`;
        :func:`~scara_drake.analysis.margins.own_loop_stable`). With a perfect
        decoupler it is the joint's double integrator under its outer loop; with a model
        error its diagonal gain (M^-1 M_model)_jj scales the loop. A MIMO loop unstable while
        every joint's own loop is stable is unstable through the coupling between them."""
        return own_loop_stable(self.model(), rtol=rtol)

    def to_control(self, *, rtol: float = DEFAULT_RTOL) -> control.StateSpace:
        """This joint's open loop as a minimal discrete ``control.StateSpace`` (section 4.2).

        :meth:`model` without the states u_j cannot reach or the loop cannot see
        (:meth:`scara_drake.lti.LinearModel.minimal`, tolerance ``rtol``): the joint's double
        integrator, its flexible modes and hold delay, and its controller's states. So
        ``control.feedback(L, 1).poles()`` are the joint's closed-loop poles and
        ``control.stability_margins(L)`` finds this joint's margins, which
        ``(-(C * P))[j, j]`` of the MIMO models does not (its cancelled poles at z = 1).
        Input ``u_<joint>`` (``tau_<joint>`` for "decentralized", the plant's torque),
        output that name + ``_returned`` (= -C P u, negative feedback).
        """
        return self.model().to_control(minimal=True, rtol=rtol)


@dataclass
class LoopAnalysis:
    """Sampled-data open loops of one design at one configuration."""

    q: np.ndarray
    outer_loop: str               # a structure's name, or a wiring function's __name__
    freqs_hz: np.ndarray
    L: np.ndarray                 # [f, 3, 3] discrete open loop (break at u), L = -C P
    joints: tuple[JointLoop, JointLoop, JointLoop]
    closed_loop_stable: bool
    plant: LinearModel = field(repr=False)
    controller: LinearModel = field(repr=False)

    def __post_init__(self) -> None:
        # each joint carries the loop's models for JointLoop.model / to_control
        self.joints = tuple(jl if jl.sampled_data is not None else
                            replace(jl, sampled_data=(self.plant, self.controller))
                            for jl in self.joints)

    def joint(self, name: str) -> JointLoop:
        return self.joints[REVOLUTE_JOINTS.index(name)]

    def sensitivity(self) -> np.ndarray:
        """Per-joint sensitivity 1 / (1 + L_ii), shape [f, 3]."""
        d = np.diagonal(self.L, axis1=1, axis2=2)
        return 1.0 / (1.0 + d)

    def joint_loops_at(self, freqs_hz: Any) -> np.ndarray:
        """Every joint's loop L_jj = -(C P)_jj, shape [len(freqs_hz), 3], on the exact
        sampled loop at any frequencies [Hz] (below Nyquist): what :attr:`L`'s diagonal
        holds on :attr:`freqs_hz`, without a new analysis (the loop's margins and poles)."""
        f = np.atleast_1d(np.asarray(freqs_hz, dtype=float))
        return _diagonal_loop(self.plant, self.controller)(f)

    @property
    def structure(self) -> str:
        """Deprecated name of :attr:`outer_loop` (issue 27: one name for the choice)."""
        warnings.warn(f"{type(self).__name__}.structure is deprecated, use .outer_loop",
                      DeprecationWarning, stacklevel=2)
        return self.outer_loop


@lru_cache(maxsize=256)
@renamed_keyword("structure", "outer_loop")
def _arm_route(*params: Any) -> bool:
    """Whether an Arm is among ``params`` (then none may be a ScaraParameters)."""
    arms = [p for p in params if isinstance(p, Arm)]
    if arms and any(p is not None and not isinstance(p, Arm) for p in params):
        raise ValueError("plant_params and model_params must both be Arms (or None) for an "
                         "Arm's loop")
    return bool(arms)


def _refuse_wiring_on_arm(outer_loop: Any) -> None:
    if callable(outer_loop):
        raise ValueError(f"outer_loop {wiring_name(outer_loop)!r}: a wiring function's loop is "
                         "the SCARA's (3 joints behind its decoupler); an Arm's loop takes "
                         "outer_loop 'pd', 'pd_lowpass' or 'observer_corrector'")


def outer_loop_controller(outer_loop: str, gains, period: float) -> LinearModel:
    """The outer loop's map from the measured angle q to the command u (refs at zero).

    The static integrator (Table 6.1) only acts at standstill, through its gate; loop
    shaping is done without it, as in the report (its states would be uncontrollable from
    q and sit at z = 1).
    """
    if gains is None and outer_loop in OUTER_LOOPS:    # the defaults as they are now,
        gains = resolve_gains(outer_loop, None)       # not as cached under None
    if isinstance(gains, OuterLoopGains) and np.any(np.array(gains.ki) > 0):
        gains = gains.replace(ki=(0.0, 0.0, 0.0))
    try:                 # one build per gains: tune asks for it at every configuration
        hash((outer_loop, gains, period))
    except TypeError:
        return _outer_loop_controller(outer_loop, gains, period)
    return _cached_controller(outer_loop, gains, period)


def _outer_loop_controller(outer_loop: str, gains, period: float) -> LinearModel:
    fused = fused_outer_loop(outer_loop, gains, period=period)
    i = fused.inputs.index("q")
    o = fused.outputs.index("command")
    return fused.model.select(outputs=list(range(3 * o, 3 * o + 3)),
                        inputs=list(range(3 * i, 3 * i + 3)))


# a LinearModel is immutable (read-only arrays): the cached one is shared
_cached_controller = lru_cache(maxsize=64)(_outer_loop_controller)


def resonance_grid(plant: LinearModel, f_max: float, n: int = 800) -> np.ndarray:
    """A log grid 0.1 Hz .. f_max plus 17 points across the half-power band of every lightly
    damped plant resonance (zeta < 0.2): a sensitivity peak of a mode with zeta = 0.01 is
    2 zeta f wide, narrower than the log grid's 1 % step at 100 Hz."""
    f = freqs_log(0.1, f_max, n)
    extra = []
    for p in np.linalg.eigvals(plant.A) if plant.n_states else ():
        wn = abs(p)
        if p.imag <= 0 or wn == 0:
            continue
        zeta = -p.real / wn
        fn = wn / (2 * math.pi)
        if zeta < 0.2 and 0.1 < fn < f_max:
            extra.append(fn * (1.0 + zeta * np.linspace(-4.0, 4.0, 17)))
    if not extra:
        return f
    g = np.unique(np.concatenate([f, *extra]))
    return g[(g >= 0.1) & (g <= f_max)]


def _sampled_loop_plant(q, coupled: bool, plant_params, model_params, flexible, T: float,
                        delay_s: float, freqs_hz, dac_gain: tuple[float, ...] | None = None
                        ) -> tuple[LinearModel, np.ndarray, np.ndarray, np.ndarray]:
    """The loop's plant P (behind ZOH + delay), its frequency grid, P's FRF on it and the
    default grid (:func:`resonance_grid`; the grid itself without ``freqs_hz``).

    P does not depend on the gains: tuning (:func:`tune`) asks for the same configuration's
    plant hundreds of times, so it is computed once per (q, parameters, period, delay) and
    kept (:func:`_cached_loop_plant`), with its FRF on the default grid; the values are the
    very ones a fresh computation gives. An explicit grid reuses P and solves its FRF anew.
    """
    qt = tuple(float(x) for x in np.asarray(q, dtype=float).ravel())
    try:
        cached = _cached_loop_plant(qt, coupled, plant_params, model_params, flexible, T,
                                    delay_s, dac_gain)
    except TypeError:                        # an unhashable argument (a FlexibleModel)
        cached = _loop_plant(qt, coupled, plant_params, model_params, flexible, T, delay_s,
                             dac_gain)
    P, f, Pf = cached
    if freqs_hz is None:
        return P, f.copy(), Pf, f
    user = np.asarray(freqs_hz, dtype=float)
    return P, user, P.frf(user), f


def _loop_plant(q: tuple, coupled: bool, plant_params, model_params, flexible, T: float,
                delay_s: float, dac_gain: tuple[float, ...] | None = None
                ) -> tuple[LinearModel, np.ndarray, np.ndarray]:
    if coupled:
        Pc = coupled_plant(q, plant_params=plant_params, flexible=flexible)
        if dac_gain is not None:             # the amplifier delivers g * tau
            g = np.diag(dac_gain)
            Pc = LinearModel(Pc.A, Pc.B @ g, Pc.C, Pc.D @ g)
    else:
        Pc = decoupled_plant(q, plant_params=plant_params, model_params=model_params,
                             flexible=flexible, dac_gain=dac_gain)
    f = resonance_grid(Pc, 0.5 / T * 0.999)
    # python-control's signal names (to_control): u_<joint> (tau_<joint>) -> q_<joint>
    P = replace(sampled_plant(Pc, T, delay_s),
                input_names=tuple(f"{'tau' if coupled else 'u'}_{j}" for j in REVOLUTE_JOINTS),
                output_names=tuple(f"q_{j}" for j in REVOLUTE_JOINTS))
    Pf = P.frf(f)
    Pf.setflags(write=False)                 # shared between callers: never written
    return P, f, Pf


_cached_loop_plant = lru_cache(maxsize=64)(_loop_plant)


def _margins_grid(f: np.ndarray, L_at: Callable[[np.ndarray], np.ndarray],
                  f_default: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The grid a user's ``freqs_hz`` is judged on: theirs joined with the default grid's
    points inside its range (:func:`resonance_grid`: 17 points across every lightly damped
    mode), and the loop there. On a user's grid alone a mode between two points turned the
    phase by more than 180 deg unseen, and its crossings went wrong or missing; the margins
    are the loop's, not the grid's (its range is kept: no crossing outside it is sought)."""
    f = _check_grid(f, f.size)
    extra = f_default[(f_default > f[0]) & (f_default < f[-1])]
    fm = np.unique(np.concatenate([f, extra]))
    return fm, np.asarray(L_at(fm)).reshape(fm.size, -1)


def _diagonal_loop(P: LinearModel, C: LinearModel):
    """f [Hz] -> [L_jj] = -diag(C P) on the exact sampled loop (for the peaks' refinement)."""
    def L_at(x: np.ndarray) -> np.ndarray:
        return -np.einsum("fjk,fkj->fj", C.frf(x), P.frf(x))
    return L_at


def _dac_gain(controller: Any, amplifier: Any) -> tuple[float, ...] | None:
    """Ktau2dac_controller / Ktau2dac_amplifier per joint (None: the same scale), both
    checked as :class:`~scara_drake.loop_config.HardwareConfig` checks them."""
    kw = {} if controller is None else {"ktau2dac_controller": controller}
    hw = HardwareConfig(ktau2dac_amplifier=amplifier, **kw)
    if hw.ktau2dac_amplifier is None:
        return None
    g = tuple(float(c / a) for c, a in zip(hw.ktau2dac_controller, hw.ktau2dac_amplifier,
                                           strict=True))
    return None if g == (1.0, 1.0, 1.0) else g


@renamed_keyword("structure", "outer_loop")
def open_loop(q: Sequence[float], *, outer_loop: str | Callable | None = None,
              gains: Any = None,
              plant_params: ScaraParameters | Arm | None = None,
              model_params: ScaraParameters | Arm | None = None, flexible: Any = True,
              sample_rate_hz: float = constants.SERVO_RATE_HZ,
              delay_s: float = constants.COMPUTATION_DELAY_S,
              freqs_hz: Sequence[float] | None = None,
              hardware: ArmHardware | None = None,
              solve_crossings: bool = True,
              ktau2dac_controller: Sequence[float] | None = None,
              ktau2dac_amplifier: Sequence[float] | None = None
              ) -> LoopAnalysis | ArmLoopAnalysis:
    """The exact sampled-data open loop of an outer loop (``outer_loop``) at configuration q.

    L(z) = -C(z) P(z): P is the decoupled plant (u -> q; for "decentralized" the coupled
    plant tau -> q) behind ZOH + delay (exact), C the outer loop from measured angle to its
    command. Returns per-joint margins, the closed-loop bandwidth
    (|T| = |L/(1+L)| at -3 dB) and the MIMO closed-loop stability (poles of the feedback).
    The default grid adds points across every lightly damped plant resonance
    (:func:`resonance_grid`), and on the SCARA's loop each joint's sensitivity peak is
    searched between the grid's points around its three largest maxima
    (:func:`~scara_drake.analysis.margins.refine_sensitivity_peak`), so that the 6 dB rule
    is judged on the loop's peak, not the grid's, and every crossover, phase crossing and
    the -3 dB point are solved on the exact loop in the grid segment that holds them
    (:func:`~scara_drake.analysis.margins.refine_crossings`; until 2026-12-24 they were
    interpolated: inside a lightly damped mode that was off by up to 3 dB in a gain margin,
    0.14 dB in the Table I loops' smallest one). ``outer_loop`` None: "observer_corrector".
    A ``freqs_hz`` of your own is the grid of ``L`` and ``freqs_hz`` in the result; the
    margins are found on it joined with the default grid's points inside its range
    (:func:`resonance_grid`), so a coarse grid that steps over a mode gives the loop's
    margins (until 2026-12-25 the grid's: 40 points read the twin's wrist PD gain margin
    15.62 dB instead of 7.32). ``solve_crossings=False`` leaves the crossings, margins and
    bandwidth the grid's
    interpolation (a fifth faster; the sensitivity peak is refined either way): what
    :func:`tune`'s search reads, which only needs the peak.

    ``outer_loop`` may also be your own wiring function (the ``outer_loop`` callable of
    :func:`scara_drake.build_closed_loop`, called with ``gains`` as given, None included):
    C is then its diagram linearised around zero (:func:`scara_drake.analysis.wiring.
    wiring_controller`; discrete blocks at the servo period that convert to AutoDiffXd),
    behind the same decoupled plant, with every keyword honoured as for the named
    structures (``plant_params`` / ``model_params``, ``flexible``, ``sample_rate_hz``,
    which sets the ``period`` it is given, ``delay_s``, ``freqs_hz``);
    :attr:`LoopAnalysis.outer_loop` is its ``__name__``. A callable that is no wiring
    function, returns no OuterLoopPorts or holds a block that cannot be linearised is a
    ValueError naming it, and so is one on an Arm.

    ``ktau2dac_amplifier`` (and ``ktau2dac_controller``, default Table 6.3's): the DAC scales
    of :func:`scara_drake.build_closed_loop`'s keywords of the same names (Tables 6.2-6.3):
    where they differ the amplifier delivers Ktau2dac_controller / Ktau2dac_amplifier of
    each commanded torque, and P carries that gain (``decoupled_plant``'s ``dac_gain``; the
    coupled plant's inputs for "decentralized"). ``calibration.twin_loop_options()`` gives
    the twin's with its plant, model and flexible modes.

    With ``plant_params`` (or ``model_params``) an :class:`~scara_drake.arm.Arm` (issue
    23): :func:`scara_drake.analysis.arm_loops.arm_open_loop`, the loop of ``outer_loop``
    (None: "pd"; "pd_lowpass", "observer_corrector") on the rigid arm, ``gains`` ArmGains
    (default that outer loop's rule),
    its hardware ``hardware`` (an ArmHardware; ``sample_rate_hz``, ``delay_s`` and a
    FlexibleModel are the SCARA's and refused when changed).
    """
    custom = callable(outer_loop)
    if _arm_route(plant_params, model_params):
        _refuse_wiring_on_arm(outer_loop)
        if flexible not in (True, False, None) \
                or sample_rate_hz != constants.SERVO_RATE_HZ \
                or delay_s != constants.COMPUTATION_DELAY_S \
                or ktau2dac_controller is not None or ktau2dac_amplifier is not None:
            raise ValueError("an Arm's open loop is on its rigid model: pass "
                             "hardware=ArmHardware(...), not the SCARA's flexible, "
                             "sample_rate_hz, delay_s or ktau2dac_controller / _amplifier")
        plant = plant_params if plant_params is not None else model_params
        return arm_open_loop(plant, q, model=model_params, gains=gains, hardware=hardware,
                             freqs_hz=freqs_hz,
                             outer_loop="pd" if outer_loop is None else outer_loop)
    if hardware is not None:
        raise ValueError("hardware: an ArmHardware is for an Arm's loop; the SCARA's rate and "
                         "delay are sample_rate_hz and delay_s")
    q = as_q(q)                              # one configuration, (3,)
    outer_loop = "observer_corrector" if outer_loop is None else outer_loop
    if not custom and outer_loop not in STRUCTURES:
        raise ValueError(f"outer_loop must be one of {STRUCTURES} or a wiring function, got "
                         f"{outer_loop!r}")
    if gains is None and not custom:
        gains = DECENTRALIZED_GAINS if outer_loop == "decentralized" else REPORT_GAINS[outer_loop]
    rate = number_or_nan(sample_rate_hz)           # text or a bool: NaN, refused
    if not (math.isfinite(rate) and rate > 0):
        raise ValueError(f"sample_rate_hz must be positive, got {sample_rate_hz!r}")
    T = 1.0 / rate
    tc = number_or_nan(delay_s)
    if not (math.isfinite(tc) and 0.0 <= tc < T):
        raise ValueError(f"delay_s must lie in [0, period = {T:g} s), got {delay_s!r}")
    top = np.asarray(freqs_hz if freqs_hz is not None else [], dtype=float)
    if np.all(np.isfinite(top)) and np.any(top > 0.5 * rate):
        # a sampled loop's FRF repeats (mirrored) beyond it: its crossings, margins and
        # peaks there would be the ones below again
        raise ValueError(f"freqs_hz must lie at or below the Nyquist frequency "
                         f"{0.5 * rate:g} Hz of the {rate:g} Hz loop, got up to "
                         f"{np.max(top):g} Hz")
    g = _dac_gain(ktau2dac_controller, ktau2dac_amplifier)
    P, f, Pf, f_default = _sampled_loop_plant(q, outer_loop == "decentralized",
                                              plant_params, model_params, flexible, T, tc,
                                              freqs_hz, g)
    if custom:                               # the user's wiring, linearised (wiring.py)
        C, outer_loop = wiring_controller(outer_loop, gains, T), wiring_name(outer_loop)
    else:
        C = outer_loop_controller(outer_loop, gains, T)
    Cf = C.frf(f)
    L = -np.einsum("fij,fjk->fik", Cf, Pf)
    # MIMO closed loop: x_P, x_C with u = C y (C already carries the minus of e = r - q)
    loop = P.series(C)                      # u -> y -> C -> u'
    cl_poles = np.linalg.eigvals(loop.A + loop.B @ np.linalg.solve(
        np.eye(3) - loop.D, loop.C)) if loop.n_states else np.zeros(0)
    stable = bool(np.all(np.abs(cl_poles) < 1.0))
    Ld = np.diagonal(L, axis1=1, axis2=2)
    L_at = _diagonal_loop(P, C)
    fm, Lm = f, Ld
    if freqs_hz is not None:
        fm, Lm = _margins_grid(f, L_at, f_default)
    margins = refine_sensitivity_peaks([loop_margins(Lm[:, j], fm) for j in range(3)], fm,
                                       Lm, L_at)
    if solve_crossings:
        margins = refine_crossings(margins, fm, Lm, L_at)
    joints = [JointLoop(joint=name, margins=margins[j],
                        bandwidth_hz=_joint_bandwidth(margins[j], Lm[:, j], fm), stable=stable)
              for j, name in enumerate(REVOLUTE_JOINTS)]
    # python-control's signal names (to_control): the controller q_<joint> -> the plant's
    # input names (_loop_plant's)
    C = replace(C, input_names=P.output_names, output_names=P.input_names)
    return LoopAnalysis(q=np.asarray(q, dtype=float), outer_loop=outer_loop, freqs_hz=f, L=L,
                        joints=tuple(joints), closed_loop_stable=stable, plant=P,
                        controller=C)


def analyze_loops(configurations: dict[str, Sequence[float]] | None = None, **kw
                  ) -> dict[str, LoopAnalysis]:
    """:func:`open_loop` at several named configurations (default :data:`CONFIGURATIONS`)."""
    configs = CONFIGURATIONS if configurations is None else configurations
    return {name: open_loop(q, **kw) for name, q in configs.items()}


# ------------------------------------------------------------------------------ tuning
#: What :func:`tune` scales per structure: the PD's wd alone where a fixed filter sets the
#: phase budget (PD + lowpass: scaling the lowpass with wd keeps its lag, so it never meets
#: the rule), wd with observer and corrector for the observer-corrector.
TUNED_FIELDS: dict[str, tuple[str, ...]] = {
    "pd": ("wd_hz",),
    "pd_lowpass": ("wd_hz",),
    "observer_corrector": ("wd_hz", "observer_hz", "corrector_hz"),
}


@renamed_keyword("structure", "outer_loop")
def scaled_gains(outer_loop: str | Callable, base: Any, joint: int, scale: float,
                 fields: Sequence[str] | None = None) -> Any:
    """Scale one joint's frequencies (``fields``, default :data:`TUNED_FIELDS`; a wiring
    function's gains: ``fields`` required). ``base`` is replaced by its ``replace`` method
    (OuterLoopGains) or, for a user's dataclass, :func:`dataclasses.replace`."""
    fields = TUNED_FIELDS[outer_loop] if fields is None else fields

    def sc(values):
        if values is None:
            return None
        v = list(values)
        v[joint] *= scale
        return tuple(v)

    new = {f: sc(getattr(base, f)) for f in fields}
    return base.replace(**new) if hasattr(base, "replace") else replace(base, **new)


def _tuned_fields(outer_loop: str | Callable, base: Any, fields: Any) -> tuple[str, ...]:
    """The fields :func:`tune` scales: ``fields`` as given (names of per-joint frequency
    triples of ``base``) or :data:`TUNED_FIELDS`' for a named structure; ValueError naming
    what is missing, not a field of ``base`` or not three positive numbers."""
    if fields is None:
        if callable(outer_loop):
            raise ValueError(f"tune of the wiring function {wiring_name(outer_loop)!r} needs "
                             "tuned_fields: the names of base_gains' per-joint frequencies "
                             "to scale, e.g. ('wd_hz',)")
        return TUNED_FIELDS[outer_loop]
    names = (fields,) if isinstance(fields, str) else tuple(fields)
    if not names or not all(isinstance(n, str) for n in names):
        raise ValueError(f"tuned_fields must be field names of base_gains, got {fields!r}")
    if not (hasattr(base, "replace") or is_dataclass(base)):
        raise ValueError(f"base_gains must be a dataclass (or have replace()) for tune to scale "
                         f"{names}, got {type(base).__name__}")
    for n in names:
        try:
            v = np.asarray(getattr(base, n), dtype=float)
        except AttributeError:
            raise ValueError(f"tuned_fields: {n!r} is not a field of "
                             f"{type(base).__name__}") from None
        except (TypeError, ValueError):
            v = np.full(0, np.nan)
        if v.shape != (3,) or not np.all(np.isfinite(v) & (v > 0)):
            raise ValueError(f"tuned_fields: base_gains.{n} must be three positive numbers "
                             f"(one per joint) to scale, got {getattr(base, n)!r}")
    return names


@dataclass
class TuneResult:
    """Largest gains meeting the 6 dB rule in every configuration of the grid
    (``outer_loop`` a structure's name or the wiring function tuned; ``tuned_fields`` the
    gains' fields that were scaled)."""

    outer_loop: str | Callable
    gains: Any
    crossover_hz: tuple[float | None, float | None, float | None]
    bandwidth_hz: tuple[float | None, float | None, float | None]
    worst_configuration: tuple[str, str, str]
    sensitivity_peak_db: tuple[float, float, float]
    tuned_fields: tuple[str, ...] = ("wd_hz",)

    def table(self) -> list[dict[str, Any]]:
        """One row per joint; beside Table I (``report_*``) for a named structure, the tuned
        fields' values for a wiring function."""
        if callable(self.outer_loop):
            return [dict(joint=name, **{f: getattr(self.gains, f)[j] for f in self.tuned_fields},
                         crossover_hz=self.crossover_hz[j],
                         worst_configuration=self.worst_configuration[j],
                         sensitivity_peak_db=self.sensitivity_peak_db[j])
                    for j, name in enumerate(REVOLUTE_JOINTS)]
        rep = REPORT_GAINS[self.outer_loop]
        rows = []
        for j, name in enumerate(REVOLUTE_JOINTS):
            rows.append(dict(joint=name, wd_hz=self.gains.wd_hz[j],
                             report_wd_hz=rep.wd_hz[j],
                             crossover_hz=self.crossover_hz[j],
                             report_crossover_hz=TABLE_I_CROSSOVER_HZ[self.outer_loop][j],
                             worst_configuration=self.worst_configuration[j],
                             sensitivity_peak_db=self.sensitivity_peak_db[j]))
        return rows

    @property
    def structure(self) -> str:
        """Deprecated name of :attr:`outer_loop` (issue 27: one name for the choice)."""
        warnings.warn(f"{type(self).__name__}.structure is deprecated, use .outer_loop",
                      DeprecationWarning, stacklevel=2)
        return self.outer_loop


@renamed_keyword("structure", "outer_loop")
def tune(outer_loop: str | Callable, *, base_gains: Any = None,
         configurations: dict[str, Sequence[float]] | None = None,
         plant_params: ScaraParameters | Arm | None = None,
         model_params: ScaraParameters | Arm | dict[str, Any] | None = None,
         limit_db: float = 6.0, scale_bounds: tuple[float, float] = (0.05, 8.0),
         iterations: int = 18, tuned_fields: Sequence[str] | None = None,
         **kw) -> TuneResult | ArmTuneResult:
    """Largest per-joint gain scale with sensitivity peak <= ``limit_db`` everywhere.

    A joint's frequencies (:data:`TUNED_FIELDS`: wd, and for the observer-corrector its
    observer and corrector) scale together from ``base_gains`` (Tables I.1-I.3 by default);
    bisection on the scale
    (log) finds the largest stable design whose worst sensitivity peak over the
    ``configurations`` is within the limit. ``scale_bounds`` brackets the search: a top that
    still meets the rule is doubled until it does not (rigid loops without the modes, a
    faster servo: until 2026-12-24 the top itself came back, 8x Table I with the pd's
    peaks at 1.3-4.4 dB). ``model_params`` may be one model for all
    configurations or a dict per configuration (e.g. each configuration's worst-case
    pattern of App. G). Joints are tuned one at a time (the loops are decoupled).
    ``tuned_fields`` names the per-joint frequency triples of the gains to scale instead of
    :data:`TUNED_FIELDS`' (e.g. ``("wd_hz",)`` for the observer-corrector's PD alone).

    ``outer_loop`` may be your own wiring function (:func:`open_loop`'s callable, as
    ``build_closed_loop`` calls it): ``base_gains`` (the gains it is given) and
    ``tuned_fields`` are then required; the gains are a dataclass (or have ``replace``)
    whose named fields hold three positive frequencies. ``TuneResult.outer_loop`` is the
    function, and its table has no report columns.

    With ``plant_params`` an :class:`~scara_drake.arm.Arm` (issue 23; ``outer_loop`` "pd",
    "pd_lowpass" or "observer_corrector", no ``base_gains``; ``kw``: ``hardware``, ``zeta``,
    ``n_freqs``):
    :func:`scara_drake.analysis.arm_loops.arm_tune`, the equal-bandwidth rule's gains (as
    ``tune --arm``) and each joint's loop at ``configurations`` (required names -> q, or
    None: q = 0).
    """
    models = model_params.values() if isinstance(model_params, dict) else [model_params]
    if _arm_route(plant_params, *models):
        _refuse_wiring_on_arm(outer_loop)          # the reason, before its base_gains
        if tuned_fields is not None:
            raise ValueError("an Arm's tune takes no tuned_fields (its equal-bandwidth rule "
                             f"scales one wd for every joint), got {tuned_fields!r}")
        if base_gains is not None or not isinstance(plant_params, Arm):
            raise ValueError("an Arm's tune: no base_gains (the equal-bandwidth rule), "
                             "plant_params the Arm")
        unknown = sorted(set(kw) - {"hardware", "zeta", "n_freqs"})
        if unknown:
            raise ValueError(f"unknown option(s) {unknown} for an Arm's tune (it takes "
                             "hardware, zeta, n_freqs)")
        return arm_tune(plant_params, configurations=configurations,
                        model_params=model_params, limit_db=limit_db, outer_loop=outer_loop,
                        **kw)
    if callable(outer_loop):
        if base_gains is None:
            raise ValueError(f"tune of the wiring function {wiring_name(outer_loop)!r} needs "
                             "base_gains: the gains it is called with, to scale")
    elif outer_loop not in DECOUPLED_STRUCTURES:
        raise ValueError(f"outer_loop must be one of {DECOUPLED_STRUCTURES} or your wiring "
                         f"function, got {outer_loop!r}")
    configs = CONFIGURATIONS if configurations is None else configurations
    gains = REPORT_GAINS[outer_loop] if base_gains is None else base_gains
    fields = _tuned_fields(outer_loop, gains, tuned_fields)
    lo_b, hi_b = scale_bounds
    if not (0 < lo_b < hi_b):
        raise ValueError(f"scale_bounds must satisfy 0 < low < high, got {scale_bounds!r}")

    def worst(g, joint, solve_crossings=False):
        """The joint's worst peak over the configurations (the search reads the peak only:
        the crossings are solved for the result, ``solve_crossings``)."""
        wst, wname, res = -math.inf, "", None
        for name, q in configs.items():
            mp = model_params.get(name) if isinstance(model_params, dict) else model_params
            la = open_loop(q, outer_loop=outer_loop, gains=g, plant_params=plant_params,
                           model_params=mp, solve_crossings=solve_crossings, **kw)
            jl = la.joints[joint]
            ms = jl.sensitivity_peak_db if la.closed_loop_stable else math.inf
            if ms > wst:
                wst, wname, res = ms, name, jl
        return wst, wname, res

    xo, bw, wn, ms_out = [None] * 3, [None] * 3, [""] * 3, [math.inf] * 3
    for j in range(3):
        def ok(x: float, j: int = j, g: OuterLoopGains = gains) -> bool:
            return worst(scaled_gains(outer_loop, g, j, math.exp(x), fields), j)[0] <= limit_db

        outcome, x = widen_and_bisect(ok, math.log(lo_b), math.log(hi_b),
                                      bisections=iterations, widenings=_WIDENINGS)
        if outcome == "bottom":
            raise ValueError(f"no scale in {scale_bounds} meets the {limit_db} dB rule for the "
                             f"{REVOLUTE_JOINTS[j]}")
        if outcome == "top":
            raise ValueError(f"every scale up to {math.exp(x):g} meets the {limit_db} dB rule "
                             f"for the {REVOLUTE_JOINTS[j]}")
        gains = scaled_gains(outer_loop, gains, j, math.exp(x), fields)
        w, name, res = worst(gains, j, solve_crossings=True)
        xo[j], bw[j], wn[j], ms_out[j] = res.crossover_hz, res.bandwidth_hz, name, w
    return TuneResult(outer_loop=outer_loop, gains=gains, crossover_hz=tuple(xo),
                      bandwidth_hz=tuple(bw), worst_configuration=tuple(wn),
                      sensitivity_peak_db=tuple(ms_out), tuned_fields=fields)


# ------------------------------------------------------------------------ requirements
@dataclass
class RequirementReport:
    """The mission's two requirements (section 1.1) for one design."""

    decoupled: bool
    worst_decoupling_margin_db: float
    worst_decoupling_configuration: str
    bandwidth_ok: bool
    min_bandwidth_hz: tuple[float, float, float]
    worst_bandwidth_configuration: tuple[str, str, str]
    stable_everywhere: bool
    details: dict[str, Any] = field(default_factory=dict)
    #: Each configuration whose MIMO closed loop is unstable -> the joints whose own loop
    #: (:meth:`JointLoop.own_loop_stable`, the others open) is unstable there; an empty
    #: tuple: every joint's own loop is stable and the coupling between them is to blame.
    #: (Every joint's bandwidth counts 0 Hz in an unstable configuration.)
    unstable_configurations: dict[str, tuple[str, ...]] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return self.decoupled and self.bandwidth_ok and self.stable_everywhere

    def summary(self) -> str:
        bw = ", ".join(f"{n} {b:.1f} Hz ({c})" for n, b, c in zip(
            REVOLUTE_JOINTS, self.min_bandwidth_hz, self.worst_bandwidth_configuration,
            strict=True))
        return (f"decoupled: {'yes' if self.decoupled else 'NO'} (worst margin "
                f"{self.worst_decoupling_margin_db:.1f} dB at "
                f"{self.worst_decoupling_configuration}); bandwidth > 10 Hz: "
                f"{'yes' if self.bandwidth_ok else 'NO'} (lowest {bw}); stable in every "
                f"configuration: {'yes' if self.stable_everywhere else 'NO'}"
                + unstable_note(self.unstable_configurations))


@renamed_keyword("structure", "outer_loop")
def check_requirements(outer_loop: str | Callable, gains: OuterLoopGains | None = None, *,
                       error: float = constants.APP_G_ERROR,
                       configurations: dict[str, Sequence[float]] | None = None,
                       plant_params: ScaraParameters | Arm | None = None,
                       min_bandwidth_hz: float = 10.0, freq_hz: float = 10.0,
                       **kw) -> RequirementReport | ArmRequirementReport:
    """Evaluate (1) decoupled axes and (2) > 10 Hz bandwidth in every configuration.

    (1): the worst-case decoupling margin (App. G, all 512 corners of ``error``) at
    ``freq_hz`` is positive in every configuration (for "decentralized", which has no
    decoupler, the margin of the coupled robot itself, App. B). (2): every joint's closed-loop
    bandwidth with that configuration's worst-case model exceeds ``min_bandwidth_hz``.
    ``outer_loop`` may be a wiring function (:func:`open_loop`; ``gains`` passed to it):
    (1) is then the decoupler's, as for the named structures, and (2) its loop's.

    ``plant_params`` an :class:`~scara_drake.arm.Arm` (issue 23; ``outer_loop`` "pd",
    "pd_lowpass" or "observer_corrector",
    ``gains`` ArmGains or None, ``configurations`` required, ``kw`` ``hardware`` and
    ``n_freqs``): :func:`scara_drake.analysis.arm_loops.arm_check_requirements`.
    ``kw``: :func:`open_loop`'s keywords except ``model_params`` (a ValueError: the model
    is each configuration's worst case). ValueError for a ``min_bandwidth_hz`` that is not
    a positive number.
    """
    try:
        bw_floor = math.nan if isinstance(min_bandwidth_hz, bool | str) \
            else float(min_bandwidth_hz)
    except (TypeError, ValueError):
        bw_floor = math.nan
    if not (math.isfinite(bw_floor) and bw_floor > 0):
        raise ValueError(f"min_bandwidth_hz must be a positive number of Hz, got "
                         f"{min_bandwidth_hz!r}")
    if configurations is not None and not isinstance(configurations, Mapping):
        raise ValueError(f"configurations must be a mapping name -> q, e.g. "
                         f"{{'folded': [0, 0, 0]}}, got {type(configurations).__name__} "
                         f"{configurations!r:.60}")
    if isinstance(plant_params, Arm):
        _refuse_wiring_on_arm(outer_loop)
        if configurations is None or set(kw) - {"hardware", "n_freqs"}:
            raise ValueError("an Arm's requirements: its configurations (name -> q) and "
                             "only hardware / n_freqs besides; got options "
                             f"{sorted(kw)}")
        return arm_check_requirements(plant_params, configurations, error=error, gains=gains,
                                      min_bandwidth_hz=min_bandwidth_hz, freq_hz=freq_hz,
                                      outer_loop=outer_loop, **kw)
    if "model_params" in kw:
        raise ValueError("check_requirements: model_params is not an option: each "
                         "configuration's decoupler model is the worst case of error= around "
                         "plant_params (App. G); leave it out (e.g. of "
                         "calibration.twin_loop_options())")
    configs = CONFIGURATIONS if configurations is None else configurations
    p = ScaraParameters.nominal() if plant_params is None else plant_params
    worst_margin, worst_cfg = math.inf, ""
    min_bw = [math.inf] * 3
    bw_cfg = [""] * 3
    stable = True
    details: dict[str, Any] = {}
    unstable: dict[str, tuple[str, ...]] = {}
    for name, q in configs.items():
        if outer_loop == "decentralized":
            # no decoupler: the axes are as coupled as the robot (App. B)

            margin = float(np.min(decoupling_margins_db(coupled_frf(q, [freq_hz], params=p))))
            model = p
        else:
            wc = worst_case_decoupling(error, q, freq_hz=freq_hz, params=p,
                                       check_interior=False, executor="serial")
            margin = float(wc.margin_db)
            model = p.perturbed(error, wc.signs)
        if margin < worst_margin:
            worst_margin, worst_cfg = margin, name
        la = open_loop(q, outer_loop=outer_loop, gains=gains, plant_params=p,
                       model_params=model, **kw)
        stable &= la.closed_loop_stable
        details[name] = dict(margin_db=margin, joints=[jl.as_dict() for jl in la.joints])
        if not la.closed_loop_stable:       # whose own loop, or the coupling between them
            own, unstable[name] = own_loop_verdicts(la.joints, REVOLUTE_JOINTS)
            details[name]["own_loop_stable"] = own
        for j, jl in enumerate(la.joints):
            if not la.closed_loop_stable:
                b = 0.0
            elif jl.bandwidth_hz is None:
                # |T| never falls 3 dB below within the grid: at least its top frequency
                b = float(la.freqs_hz[-1])
            else:
                b = jl.bandwidth_hz
            if b < min_bw[j]:
                min_bw[j], bw_cfg[j] = b, name
    return RequirementReport(
        decoupled=worst_margin > 0.0, worst_decoupling_margin_db=worst_margin,
        worst_decoupling_configuration=worst_cfg,
        bandwidth_ok=all(b > min_bandwidth_hz for b in min_bw),
        min_bandwidth_hz=tuple(min_bw), worst_bandwidth_configuration=tuple(bw_cfg),
        stable_everywhere=stable, details=details, unstable_configurations=unstable)
