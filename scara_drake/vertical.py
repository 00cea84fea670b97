"""The vertical stage of report ch. 7 and App. N: references, closed loop, simulation.

The stage is the SDF's vertical prismatic axis (:func:`scara_drake.plant.make_plant` with
``vertical="free"``; the revolute joints rest unactuated, the vertical axis does not couple
into them) with gravity, eq. 7.1: m z'' = u - m g - Ff, the motor force u in DAC counts
with 1 count = 1 N (section 7.1), m = 20.5 kg plus the payload. The loop uses the arm's
sampled-data timing (:mod:`scara_drake.diagrams`): the encoder (0.444 um per count) is read
the computation delay Tc before each 1 kHz actuation instant, the controller output is
rounded to DAC counts and held by a zero-order hold::

    reference -> mrac | pd -> dac -> zoh -> stage <- friction
                   ^                           |
                   +---- quantizer <- delay <--+

:func:`build_vertical_loop` builds it (subsystems ``reference``, ``mrac`` or ``pd``,
``friction``, ``stage``, ``dac``, ``zoh``, ``delay``, ``quantizer``),
:func:`simulate_vertical` runs it with the safety stops of the arm (stroke ends, error
bound) and returns a :class:`VerticalResult`.

References (displacements from the loop's ``start_m``): :func:`step_reference`, the
second-order step of section 7.3; :func:`move_reference`, the trapezoidal move of Fig. 7.4;
:func:`sequence_reference`, moves one after the other.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import Context, Diagram, DiagramBuilder
from pydrake.systems.primitives import Adder, ConstantVectorSource, MatrixGain, VectorLogSink

from . import constants
from .limit_cycle import DacLimitCycle
from .parameters import ScaraParameters
from .simulation import (
    MAX_DURATION_S,
    SimulationStatus,
    _drake_failure,
    advance_times,
    limit_cycle_before,
    vertical_axis_stop,
)
from .systems.plant import make_plant, scara_indices
from .systems.stages import add_axis_sample, add_encoder, add_held_dac, add_logger
from .systems.vertical import (
    TABLE_N1_GAINS,
    FrictionModel,
    VerticalPdGains,
    check_number,
    initialize_mrac,
    initialize_vertical_pd,
    make_encoder_noise,
    make_friction,
    make_mrac,
    make_reference_source,
    make_vertical_pd,
)
from .trajectory import SERVO_PERIOD, _make_profile, check_servo_grid
from .trajectory.profiles import _on_the_grid

__all__ = [
    "CONTROLLERS",
    "FrictionModel",
    "VerticalPdGains",
    "TABLE_N1_GAINS",
    "StepReference",
    "MoveReference",
    "SequenceReference",
    "VerticalLoop",
    "VerticalResult",
    "step_reference",
    "move_reference",
    "sequence_reference",
    "build_vertical_loop",
    "simulate_vertical",
    "lyapunov",
]

CONTROLLERS = ("mrac", "pd")
#: eq. 7.2 with the report's fit, fc = 100 N, fv = 1200 N s/m (frozen: a safe default)
_REPORT_FRICTION = FrictionModel()
_STROKE_M = ScaraParameters.__dataclass_fields__["z_stroke"].default


_number = check_number


# ============================================================================== references
def _times(t) -> tuple[np.ndarray, bool]:
    tt = np.asarray(t, dtype=float)
    return np.atleast_1d(tt), tt.ndim == 0


def _out(z, zd, zdd, scalar: bool):
    if scalar:
        return float(z[0]), float(zd[0]), float(zdd[0])
    return z, zd, zdd


@dataclass(frozen=True)
class StepReference:
    """Second-order step of section 7.3: z'' = w^2 (step - z) - 2 zeta w z' from rest.

    ``evaluate(t)`` gives the closed-form response (under-, critically or overdamped)
    [m, m/s, m/s^2]; zero before t = 0. ``duration``: until the slowest mode has decayed
    by e^-20 (about 3.2 s at the default 1 Hz, damping 1).
    """

    step_m: float
    natural_hz: float = 1.0
    damping: float = 1.0

    @property
    def _w(self) -> float:
        return 2 * math.pi * self.natural_hz

    @property
    def duration(self) -> float:
        w, zt = self._w, self.damping
        slow = w * (zt - math.sqrt(zt * zt - 1.0)) if zt >= 1.0 else zt * w
        return 20.0 / slow

    def evaluate(self, t):
        """(z, zd, zdd) at time(s) t [s]: floats for a scalar t, arrays otherwise; from
        t = 0 on the step acts (zdd(0) = step w^2, right-continuous, as for an array)."""
        if np.ndim(t) == 0:
            tf = float(t)
            if tf < 0.0:
                return 0.0, 0.0, 0.0
            return tuple(self.step_m * float(x) for x in self._unit(tf, math))
        tt = np.asarray(t, dtype=float)
        y, yd, ydd = self._unit(np.maximum(tt, 0.0), np)
        return tuple(self.step_m * np.where(tt < 0.0, 0.0, x) for x in (y, yd, ydd))

    def _unit(self, tau, lib):
        """Unit-step response (y, y', y'') at tau >= 0 with ``lib`` = math or numpy."""
        w, zt = self._w, self.damping
        if abs(zt - 1.0) < 1e-9:
            ex = lib.exp(-w * tau)
            return 1 - (1 + w * tau) * ex, w * w * tau * ex, w * w * (1 - w * tau) * ex
        if zt < 1.0:
            wd = w * math.sqrt(1 - zt * zt)
            ex = lib.exp(-zt * w * tau)
            c, s = lib.cos(wd * tau), lib.sin(wd * tau)
            return (1 - ex * (c + zt * w / wd * s), w * w / wd * ex * s,
                    w * w / wd * ex * (wd * c - zt * w * s))
        r = math.sqrt(zt * zt - 1)
        p1, p2 = -w * (zt - r), -w * (zt + r)
        e1, e2 = lib.exp(p1 * tau), lib.exp(p2 * tau)
        return (1 + (p2 * e1 - p1 * e2) / (p1 - p2), p1 * p2 * (e1 - e2) / (p1 - p2),
                p1 * p2 * (p1 * e1 - p2 * e2) / (p1 - p2))


def step_reference(step_m: float, natural_hz: float = 1.0, damping: float = 1.0
                   ) -> StepReference:
    """The second-order step of section 7.3 (report: 0.01 m) as a displacement reference.

    Raises ValueError for a non-finite step, one beyond the 0.88 m stroke, or
    non-positive ``natural_hz`` / ``damping``.
    """
    s = _number("step_m", step_m)
    if abs(s) > _STROKE_M:
        raise ValueError(f"step_m = {s!r} m lies beyond the {_STROKE_M} m stroke of the "
                         "vertical axis")
    return StepReference(s, _number("natural_hz", natural_hz, positive=True),
                         _number("damping", damping, positive=True))


@dataclass(frozen=True)
class MoveReference:
    """Trapezoidal rest-to-rest move of ``distance_m`` at ``v_max`` [m/s], ``a_max``
    [m/s^2] starting at ``t_start`` (triangular when v_max is not reached); switch times on
    the servo grid as the arm's planner (:class:`scara_drake.trajectory.PointToPoint`);
    like it, a ``t_start`` off the ``time_grid`` (to 1e-9 of it) is a ValueError: every
    switch would leave the grid by the offset."""

    distance_m: float
    v_max: float
    a_max: float
    t_start: float = 0.0
    time_grid: float | None = SERVO_PERIOD

    def __post_init__(self) -> None:
        # the factory's checks, so that a MoveReference built directly is refused alike
        # (a time_grid of 0 divided by zero in the profile)
        d = _number("distance_m", self.distance_m)
        if abs(d) > _STROKE_M:
            raise ValueError(f"distance_m = {d!r} m lies beyond the {_STROKE_M} m stroke")
        checked = dict(distance_m=d, v_max=_number("v_max", self.v_max, positive=True),
                       a_max=_number("a_max", self.a_max, positive=True),
                       t_start=_number("t_start", self.t_start, nonnegative=True),
                       time_grid=None if self.time_grid is None
                       else _number("time_grid", self.time_grid, positive=True))
        for k, v in checked.items():
            object.__setattr__(self, k, v)
        _check_on_grid("MoveReference", "t_start", self.t_start, self.time_grid)
        d = abs(self.distance_m)
        prof = _make_profile(self.v_max / d, self.a_max / d, None, self.time_grid,
                             "MoveReference") \
            if d > 0 else _make_profile(math.inf, math.inf, None)
        object.__setattr__(self, "_profile", prof)

    @property
    def duration(self) -> float:
        """End time of the move [s] (t_start + its length)."""
        return self.t_start + self._profile.duration

    def commanded_velocity_zero_time(self) -> np.ndarray:
        """Instants [s] the commanded velocity becomes zero after moving."""
        return np.array([self.duration]) if self._profile.duration > 0 else np.zeros(0)

    def evaluate(self, t):
        """(z, zd, zdd) at time(s) t [s]."""
        tt, scalar = _times(t)
        s, sd, sdd = self._profile.evaluate(tt - self.t_start)
        d = self.distance_m
        return _out(d * s, d * sd, d * sdd, scalar)


def _check_on_grid(owner: str, name: str, value: float, grid: float | None,
                   way_out: str = "start on the grid or pass time_grid=None") -> None:
    """A start or dwell [s] off the moves' time grid: ValueError naming it and ``way_out``
    (the fix the caller's own arguments allow)."""
    if grid is not None and grid > 0 and not _on_the_grid(value, grid):
        raise ValueError(f"{owner}: {name} = {value!r} s is not a multiple of time_grid = "
                         f"{grid!r} s: the move's switch times would leave the servo grid "
                         f"(the sampled feed-forward is exact only on it); {way_out}")


def move_reference(distance_m: float, v_max: float, a_max: float, *, t_start: float = 0.0,
                   time_grid: float | None = SERVO_PERIOD) -> MoveReference:
    """A trapezoidal move (Fig. 7.4: 90 mm/s, 450 mm/s^2 for the PD; 180 mm/s, 1800
    mm/s^2 for the MRAC, section 7.4). ValueError for a distance beyond the stroke or
    non-positive limits."""
    return MoveReference(distance_m, v_max, a_max, t_start, time_grid)   # checks them


@dataclass(frozen=True)
class SequenceReference:
    """Moves one after the other (each starts ``dwell_s`` after the previous ends)."""

    moves: tuple[MoveReference, ...]
    dwell_s: float = 0.5

    @property
    def duration(self) -> float:
        """End of the last move [s]."""
        return self.moves[-1].duration if self.moves else 0.0

    def commanded_velocity_zero_time(self) -> np.ndarray:
        """Instants [s] the commanded velocity becomes zero after each move."""
        return np.concatenate([m.commanded_velocity_zero_time() for m in self.moves])

    def evaluate(self, t):
        """(z, zd, zdd) at time(s) t [s]: the sum of the moves (they never overlap)."""
        tt, scalar = _times(t)
        z, zd, zdd = np.zeros_like(tt), np.zeros_like(tt), np.zeros_like(tt)
        for m in self.moves:
            a, b, c = m.evaluate(tt)
            z, zd, zdd = z + a, zd + b, zdd + c
        return _out(z, zd, zdd, scalar)


def sequence_reference(moves: Sequence[tuple[float, float, float]], *, dwell_s: float = 0.5,
                       t_start: float = 0.0,
                       time_grid: float | None = SERVO_PERIOD) -> SequenceReference:
    """Moves ``(distance_m, v_max, a_max)`` one after the other, ``dwell_s`` apart, each on
    the ``time_grid`` (the 1 ms servo grid, :func:`move_reference`; a loop at another rate
    takes its period, ``None`` the exact profiles): ``t_start`` and ``dwell_s`` off it are a
    ValueError naming them."""
    t = _number("t_start", t_start, nonnegative=True)
    dwell = _number("dwell_s", dwell_s, nonnegative=True)
    grid = None if time_grid is None else _number("time_grid", time_grid, positive=True)
    for name, value in (("t_start", t), ("dwell_s", dwell)):
        _check_on_grid("sequence_reference", name, value, grid,
                       f"make {name} a multiple of {grid!r} s or pass time_grid=None")
    out = []
    for k, mv in enumerate(moves):
        try:
            d, v, a = mv
        except (TypeError, ValueError):
            raise ValueError(f"moves[{k}] must be (distance_m, v_max, a_max), got {mv!r}") \
                from None
        m = move_reference(d, v, a, t_start=t, time_grid=grid)
        out.append(m)
        t = m.duration + dwell
    if not out:
        raise ValueError("moves is empty")
    return SequenceReference(tuple(out), dwell)


# ============================================================================== the loop
@dataclass
class VerticalLoop:
    """A built vertical loop: the Drake ``diagram`` and what simulation needs.

    ``logger`` records at the servo rate the rows in ``signal_slices``: ``z_true`` [m],
    ``zd_true`` [m/s] (the stage at the sample), ``z_measured`` [m] (what the controller
    read), ``force`` [N] (the controller's command at the sample), ``dac_counts``, and for
    the MRAC ``estimates`` [m^ kg, fc^ N, fv^ N s/m] and ``s`` [m/s].
    """

    diagram: Diagram
    controller: str
    reference: Any
    start_m: float
    plant: MultibodyPlant
    plant_params: ScaraParameters
    moved_mass_kg: float
    period: float
    lam: float
    gamma: np.ndarray
    plant_friction: FrictionModel
    model_friction: FrictionModel
    quantize: bool
    error_bound_m: float
    logger: VectorLogSink | None = None
    signal_slices: dict[str, slice] = field(default_factory=dict)
    integration_step_s: float = constants.SERVO_PERIOD_S
    dac: bool = True

    def subsystem(self, name: str):
        """The diagram's subsystem called ``name`` (e.g. "mrac")."""
        return self.diagram.GetSubsystemByName(name)

    def measure(self, z: float) -> float:
        """What the encoder reports for position z [m] (identity without quantisation)."""
        if not self.quantize:
            return float(z)
        d = constants.VERTICAL_M_PER_COUNT
        return float(np.floor(z / d + 0.5) * d)

    def create_context(self, *, disturbance_force: float = 0.0) -> Context:
        """A context at rest at ``start_m`` with every discrete memory set consistently.

        ``disturbance_force`` [N] is a constant external force on the axis (+ up).
        """
        ctx = self.diagram.CreateDefaultContext()
        f = _number("disturbance_force", disturbance_force)
        self.diagram.GetInputPort("f_disturbance").FixValue(ctx, [f])
        ix = scara_indices(self.plant)
        pctx = self.plant.GetMyMutableContextFromRoot(ctx)
        q = np.zeros(self.plant.num_positions())
        q[ix.q_vertical] = self.start_m
        self.plant.SetPositions(pctx, q)
        # At rest before t = 0 the held force balances the weight and the disturbance
        # (eq. 7.1 with z'' = z' = 0): the first reading, Tc before the first actuation
        # (App. M, from the state and the acceleration under that force), is then start_m
        # and not a free fall of g Tc^2 / 2 under a zero initial hold.
        weight = float(self.plant.CalcGravityGeneralizedForces(pctx)[ix.v_vertical])
        zoh = self.subsystem("zoh")
        zoh.GetMyMutableContextFromRoot(ctx).SetDiscreteState([-weight - f])
        z0 = self.measure(self.start_m)
        if self.controller == "mrac":
            initialize_mrac(self.subsystem("mrac"), ctx, z0)
        else:
            initialize_vertical_pd(self.subsystem("pd"), ctx, z0)
        return ctx


def _check_reference(reference: Any, start_m: float, stroke: float) -> None:
    if not hasattr(reference, "evaluate"):
        raise ValueError("reference must have evaluate(t) -> (z, zd, zdd), e.g. "
                         f"step_reference(0.01); got {type(reference).__name__}")
    horizon = float(getattr(reference, "duration", 10.0))
    if not math.isfinite(horizon) or horizon < 0:
        raise ValueError(f"reference.duration must be finite, got {horizon!r}")
    t = np.arange(0.0, horizon + 1.0, constants.SERVO_PERIOD_S)
    # one value per time (a constant may come as one number)
    z, zd, zdd = (np.broadcast_to(v, t.shape) if v.size == 1 else v for v in (
        np.asarray(x, dtype=float).reshape(-1) for x in reference.evaluate(t)))
    if not z.size == zd.size == zdd.size == t.size:
        raise ValueError(f"a vertical reference gives one z, zd and zdd per time: evaluate() "
                         f"at {t.size} times gave {z.size}, {zd.size}, {zdd.size} values")
    for name, x in (("z", z), ("zd", zd), ("zdd", zdd)):
        if not np.all(np.isfinite(x)):
            raise ValueError(f"reference {name} is not finite")
    lo, hi = start_m + float(z.min()), start_m + float(z.max())
    if lo < 0.0 or hi > stroke:
        raise ValueError(f"the reference leaves the 0..{stroke:g} m stroke (start_m = "
                         f"{start_m:g} m, path {lo:.4g}..{hi:.4g} m)")


def build_vertical_loop(controller: str, reference: Any, *, lam: float = 10.0,
                        gamma: float | Sequence[float] = 30.0,
                        initial_mass_kg: float = 20.5, payload_kg: float = 0.0,
                        plant_friction: FrictionModel = _REPORT_FRICTION,
                        model_friction: FrictionModel = _REPORT_FRICTION,
                        sample_rate_hz: float = constants.SERVO_RATE_HZ, quantize: bool = True,
                        delay_s: float = constants.COMPUTATION_DELAY_S, dac: bool = True,
                        pd_gains: VerticalPdGains = TABLE_N1_GAINS,
                        start_m: float = 0.44, encoder_noise_counts: float = 0.0,
                        seed: int = 0, error_bound_m: float = 0.05,
                        stiction: bool = False, stick_time_s: float = 2e-3,
                        plant_params: ScaraParameters | None = None,
                        log: bool = True) -> VerticalLoop:
    """Build the vertical stage's closed loop (ch. 7, Fig. 7.2; App. N).

    Subsystems (``loop.subsystem(name)``): ``stage`` (the SDF's MultibodyPlant),
    ``reference`` (z_ref [m], zd_ref [m/s], zdd_ref [m/s^2] from ``start_m``), ``mrac`` or
    ``pd`` (the force command [N]), ``dac`` (1 count = 1 N, 16 bits; a pass-through with
    ``dac=False``) and ``zoh`` (the force held over the servo period), ``actuation`` (the
    held force onto the stage's vertical actuator), ``disturbance`` (the exported input
    ``f_disturbance`` [N]), ``gravity`` (the stage's weight force, constant [N]),
    ``drive_force`` (held force + weight + disturbance, what stiction holds against),
    ``friction`` (eq. 7.2), ``stage_velocity`` (the axis velocity [m/s] from the plant's
    state), ``external_force`` (friction + disturbance [N]) and ``external_to_stage`` (onto
    the plant's generalized force); the encoder: ``measurement_inputs`` -> ``delay`` (the
    read Tc before the actuation instant; ``measurement`` when ``delay_s=0``) ->
    ``measurement_split``, ``encoder_noise`` and ``noisy_position`` (with
    ``encoder_noise_counts > 0``), ``quantizer`` (``quantize=True``); ``log_signals`` ->
    ``log`` (``log=True``).

    Parameters
    ----------
    controller
        "mrac" (eqs. 7.3-7.8) or "pd" (App. N, Table N.1, with gravity compensation).
    reference
        A displacement reference from ``start_m`` (:func:`step_reference`,
        :func:`move_reference`, :func:`sequence_reference` or any object with
        ``evaluate(t) -> (z, zd, zdd)`` and ``duration``).
    lam, gamma, initial_mass_kg
        MRAC control parameter lambda [1/s], learning rate(s) (one number: mass only;
        three: mass, fc, fv) and the initial mass estimate [kg]; ``initial_mass_kg`` is
        also the PD's gravity-compensation mass.
    payload_kg
        Payload on the end effector (eq. G.1); the stage moves ``20.5 + payload_kg`` kg.
    plant_friction, model_friction
        The stage's friction and the controller's model of it (both default
        ``FrictionModel()``: fc = 100 N, fv = 1200 N s/m, eq. 7.2); the model's fc, fv are
        the MRAC's initial estimates and the regularised sign it compensates with.
    sample_rate_hz, delay_s, quantize, dac
        Servo rate (1 kHz), computation delay Tc (App. M, as the arm), 0.444 um encoder
        quantisation, DAC rounding to 1 N counts with 16-bit saturation.
    pd_gains
        The PD's gains (Table N.1 default; ``ki_counts`` for the static integrator).
    start_m
        Where the stage rests at t = 0 [m] in the 0..0.88 m stroke (default mid-stroke).
    encoder_noise_counts, seed
        Gaussian encoder noise (standard deviation in counts, before quantisation) drawn
        with ``numpy.random.default_rng(seed)``.
    error_bound_m
        Safety stop when |z_ref - z_measured| exceeds it.
    stiction, stick_time_s
        ``stiction=False`` (default) is the memoryless sliding law of eq. 7.2 (no friction
        at rest, sign(0) = 0), the model the report's simulations of section 7.3 behave
        like; ``stiction=True`` holds a resting axis up to its static force, with the stick
        time constant tau (our Table 7.1 and Fig. 7.4 runs; at lam = 10 the axis then
        hunts: kp = lam^2 m cannot break 100 N loose); see
        :func:`scara_drake.systems.vertical.make_friction`.

    Raises
    ------
    ValueError
        Naming the value: unknown controller, negative or non-finite gains, mass or payload,
        a reference that is not finite or leaves the stroke, bad rates.
    """
    if controller not in CONTROLLERS:
        raise ValueError(f"controller must be one of {CONTROLLERS}, got {controller!r}")
    lam_ = _number("lam", lam, positive=True)
    m0 = _number("initial_mass_kg", initial_mass_kg, positive=True)
    mp = _number("payload_kg", payload_kg, nonnegative=True)
    rate = _number("sample_rate_hz", sample_rate_hz, positive=True)
    T = 1.0 / rate
    tc = _number("delay_s", delay_s, nonnegative=True)
    if tc >= T:
        raise ValueError(f"delay_s must lie in [0, {T:g}) s (one servo period), got {delay_s!r}")
    for name, flag in (("quantize", quantize), ("dac", dac), ("log", log),
                       ("stiction", stiction)):
        if not isinstance(flag, bool | np.bool_):
            raise ValueError(f"{name} must be True or False, got {flag!r}")
    sigma = _number("encoder_noise_counts", encoder_noise_counts, nonnegative=True)
    seed = int(_number("seed", seed, nonnegative=True))
    stick_time_s = _number("stick_time_s", stick_time_s, positive=True)
    bound = _number("error_bound_m", error_bound_m, positive=True)
    for name, fm in (("plant_friction", plant_friction), ("model_friction", model_friction)):
        if not isinstance(fm, FrictionModel):
            raise ValueError(f"{name} must be a FrictionModel, got {type(fm).__name__}")
    base = ScaraParameters.nominal() if plant_params is None else plant_params
    if not isinstance(base, ScaraParameters):
        raise ValueError(f"plant_params must be ScaraParameters, got {type(base).__name__}")
    params = base.with_payload(mp, base.R3) if mp > 0 else base
    z0 = _number("start_m", start_m)
    if not 0.0 <= z0 <= params.z_stroke:
        raise ValueError(f"start_m must lie in the 0..{params.z_stroke:g} m stroke, got {z0!r}")
    _check_reference(reference, z0, params.z_stroke)
    check_servo_grid(reference, T, owner="reference")

    b = DiagramBuilder()
    plant, ix, mass, f_gravity = _add_stage(b, params)
    ctrl, gamma3 = _add_controller(b, controller, reference, z0, T, lam=lam_, gamma=gamma,
                                   initial_mass_kg=m0, model_friction=model_friction,
                                   pd_gains=pd_gains, gravity=-f_gravity / mass)
    friction = make_friction(plant_friction, mass_kg=mass, stick_time_s=stick_time_s,
                             stiction=bool(stiction))
    dac_sys = _add_actuation(b, plant, ix, ctrl.GetOutputPort("force"), T, dac=bool(dac),
                             friction=friction, f_gravity=f_gravity)
    ports = _add_measurement(b, plant, ix, T, tc, noise_m=sigma * constants.VERTICAL_M_PER_COUNT,
                             seed=seed, quantize=bool(quantize))
    b.Connect(ports["z_measured"], ctrl.GetInputPort("z"))
    logger, slices = None, {}
    if log:
        signals = {"z_true": ports["z_true"], "zd_true": ports["zd_true"],
                   "z_measured": ports["z_measured"], "force": ctrl.GetOutputPort("force"),
                   "dac_counts": dac_sys.GetOutputPort("counts")}
        if controller == "mrac":
            signals["estimates"] = ctrl.GetOutputPort("estimates")
            signals["s"] = ctrl.GetOutputPort("s")
        logger, slices = add_logger(b, signals, T)
    diagram = b.Build()
    diagram.set_name(f"vertical_{controller}")
    step = _integration_step(T, mass, plant_friction, stiction=bool(stiction),
                             stick_time_s=stick_time_s)
    return VerticalLoop(diagram=diagram, controller=controller, reference=reference,
                        start_m=z0, plant=plant, plant_params=params, moved_mass_kg=mass,
                        period=T, lam=lam_, gamma=gamma3, plant_friction=plant_friction,
                        model_friction=model_friction, quantize=bool(quantize),
                        error_bound_m=bound, logger=logger, signal_slices=slices,
                        integration_step_s=step, dac=bool(dac))


def _add_controller(b: DiagramBuilder, controller: str, reference: Any, z0: float, T: float,
                    *, lam: float, gamma, initial_mass_kg: float,
                    model_friction: FrictionModel, pd_gains: VerticalPdGains, gravity: float):
    """The ``reference`` source and the ``mrac`` (eqs. 7.3-7.8) or the ``pd`` (App. N,
    Table N.1) fed by it; returns (controller, the MRAC's three learning rates or zeros)."""
    ref = b.AddSystem(make_reference_source(reference, start_m=z0))
    if controller == "mrac":
        ctrl = b.AddSystem(make_mrac(lam=lam, gamma=gamma, initial_mass_kg=initial_mass_kg,
                                     model_friction=model_friction, period=T,
                                     gravity=gravity))
        gamma3 = ctrl.learning_rates
    else:
        horizon = float(getattr(reference, "duration", 10.0)) + 60.0
        ctrl = b.AddSystem(make_vertical_pd(pd_gains, period=T, model_mass_kg=initial_mass_kg,
                                            gravity=gravity, reference=reference,
                                            horizon_s=horizon))
        gamma3 = np.zeros(3)
    for port in ("z_ref", "zd_ref", "zdd_ref"):
        b.Connect(ref.GetOutputPort(port), ctrl.GetInputPort(port))
    return ctrl, gamma3


def _add_stage(b: DiagramBuilder, params: ScaraParameters):
    """The SDF plant named ``stage``; returns (plant, indices, moved mass [kg], gravity
    force on the axis [N])."""
    plant = b.AddSystem(make_plant(params, vertical="free"))
    plant.set_name("stage")
    ix = scara_indices(plant)
    ctx = plant.CreateDefaultContext()
    mass = float(plant.CalcMassMatrix(ctx)[ix.v_vertical, ix.v_vertical])
    f_gravity = float(plant.CalcGravityGeneralizedForces(ctx)[ix.v_vertical])
    return plant, ix, mass, f_gravity


def _axis_column(n: int, index: int) -> np.ndarray:
    col = np.zeros((n, 1))
    col[index, 0] = 1.0
    return col


def _add_actuation(b: DiagramBuilder, plant: MultibodyPlant, ix, force, T: float, *,
                   dac: bool, friction: Diagram, f_gravity: float):
    """force -> dac (1 count = 1 N) -> zoh -> stage (the arm's stage,
    :func:`scara_drake.systems.stages.add_held_dac`), and the friction, which sees the drive
    (held motor force + gravity + the exported ``f_disturbance`` [N]) and the axis
    velocity. Returns the DAC."""
    nq, nv = plant.num_positions(), plant.num_velocities()
    dac_sys, zoh = add_held_dac(b, (1.0,), size=1, period=T, quantize=dac, saturate=dac)
    b.Connect(force, dac_sys.GetInputPort("tau_cmd"))
    act = b.AddNamedSystem("actuation", MatrixGain(_axis_column(plant.num_actuators(),
                                                                ix.u_vertical)))
    b.Connect(zoh.get_output_port(), act.get_input_port(0))
    b.Connect(act.get_output_port(0), plant.get_actuation_input_port())
    dist = b.AddNamedSystem("disturbance", MatrixGain(np.eye(1)))
    b.ExportInput(dist.get_input_port(0), "f_disturbance")
    grav = b.AddNamedSystem("gravity", ConstantVectorSource([f_gravity]))
    drive = b.AddNamedSystem("drive_force", Adder(3, 1))
    for k, port in enumerate((zoh.get_output_port(), grav.get_output_port(0),
                              dist.get_output_port(0))):
        b.Connect(port, drive.get_input_port(k))
    fric = b.AddSystem(friction)
    vel = b.AddNamedSystem("stage_velocity", MatrixGain(
        _axis_column(nq + nv, nq + ix.v_vertical).T))
    b.Connect(plant.get_state_output_port(), vel.get_input_port(0))
    b.Connect(vel.get_output_port(0), fric.GetInputPort("v"))
    b.Connect(drive.get_output_port(0), fric.GetInputPort("f_drive"))
    ext = b.AddNamedSystem("external_force", Adder(2, 1))
    b.Connect(fric.GetOutputPort("force"), ext.get_input_port(0))
    b.Connect(dist.get_output_port(0), ext.get_input_port(1))
    gen = b.AddNamedSystem("external_to_stage", MatrixGain(_axis_column(nv, ix.v_vertical)))
    b.Connect(ext.get_output_port(0), gen.get_input_port(0))
    b.Connect(gen.get_output_port(0), plant.get_applied_generalized_force_input_port())
    return dac_sys


def _add_measurement(b: DiagramBuilder, plant: MultibodyPlant, ix, T: float, tc: float, *,
                     noise_m: float, seed: int, quantize: bool) -> dict[str, Any]:
    """The encoder read Tc before the actuation instant, as the arm's
    (:func:`scara_drake.systems.stages.add_axis_sample`), plus noise and the 0.444 um
    rounding (:func:`scara_drake.systems.stages.add_encoder`). Returns the ports
    z_measured [m], z_true [m], zd_true [m/s] at the sample."""
    ports = add_axis_sample(b, plant, q_index=ix.q_vertical, v_index=ix.v_vertical,
                            delay_s=tc, period=T)
    z_enc = ports["z_measured"]
    if noise_m > 0:
        noise = b.AddSystem(make_encoder_noise(noise_m, period=T, seed=seed))
        noisy = b.AddNamedSystem("noisy_position", Adder(2, 1))
        b.Connect(z_enc, noisy.get_input_port(0))
        b.Connect(noise.get_output_port(0), noisy.get_input_port(1))
        z_enc = noisy.get_output_port(0)
    if quantize:
        z_enc = add_encoder(b, z_enc, constants.VERTICAL_M_PER_COUNT, 1, counts=True)
    return dict(ports, z_measured=z_enc)


def _integration_step(T: float, mass: float, friction: FrictionModel, *, stiction: bool,
                      stick_time_s: float) -> float:
    """The servo period or the divisor of it below the largest stable explicit step: half
    the stick time (h / tau = 0.5) or, without stiction, the time constant m / slope of
    the regularised sign (slope fc / eps + fv)."""
    if stiction:
        h_max = 0.5 * stick_time_s
    else:
        slope = friction.fc / friction.velocity_tolerance + friction.fv
        h_max = mass / slope if slope > 0 else T
    return T / math.ceil(T / h_max - 1e-9) if h_max < T else T


# ============================================================================== simulation
@dataclass
class VerticalResult:
    """Time series at the servo rate and how the run ended.

    ``t`` [s]; ``z``, ``zd``: the stage's true position [m] and velocity [m/s] at the
    sample; ``z_measured`` the encoder reading the controller used; ``z_ref``, ``zd_ref``,
    ``zdd_ref`` the reference; ``force`` the controller's command [N] (= DAC counts);
    ``mass_estimate`` m^ [kg] and ``estimates`` [m^, fc^, fv^] (None for the PD);
    ``error = z_ref - z_measured`` [m] (the measured dynamic error, sign as the arm's).
    """

    t: np.ndarray
    z: np.ndarray
    zd: np.ndarray
    z_measured: np.ndarray
    z_ref: np.ndarray
    zd_ref: np.ndarray
    zdd_ref: np.ndarray
    force: np.ndarray
    dac_counts: np.ndarray
    mass_estimate: np.ndarray | None
    estimates: np.ndarray | None
    s: np.ndarray | None
    status: SimulationStatus
    loop: VerticalLoop
    wall_time_s: float = 0.0

    @property
    def error(self) -> np.ndarray:
        return self.z_ref - self.z_measured

    @property
    def error_counts(self) -> np.ndarray:
        """The error in encoder counts (Fig. 7.4)."""
        return self.error / constants.VERTICAL_M_PER_COUNT

    def metrics(self) -> dict[str, float | bool | None]:
        """max_error_m, final_error_m (signed, last sample), rms_error_m, max_error_counts,
        final_mass_estimate_kg (None for the PD), true_mass_kg, completed."""
        e = self.error
        return {
            "max_error_m": float(np.max(np.abs(e))) if e.size else 0.0,
            "final_error_m": float(e[-1]) if e.size else 0.0,
            "rms_error_m": float(np.sqrt(np.mean(e ** 2))) if e.size else 0.0,
            "max_error_counts": float(np.max(np.abs(e)) / constants.VERTICAL_M_PER_COUNT)
            if e.size else 0.0,
            "final_mass_estimate_kg": None if self.mass_estimate is None or not
            self.mass_estimate.size else float(self.mass_estimate[-1]),
            "true_mass_kg": self.loop.moved_mass_kg,
            "completed": self.status.completed,
        }


def _check(loop: VerticalLoop, t, z, e, start: int,
           failure: tuple[float, str] | None = None) -> SimulationStatus | None:
    """First safety stop in samples [start:], or None (as the arm's, simulation._check).

    ``diverged`` when the stage's state turns non-finite or absurd -- beyond a stroke end
    by more than the stroke itself, a distance no stage can travel in the servo periods
    before the stroke-end check sees it -- or ``failure`` = (time, cause) when the
    simulation gave up: at the first such sample, naming a safety stop that came first.
    """
    stroke = loop.plant_params.z_stroke
    zz, ee = z[start:], e[start:]
    with np.errstate(invalid="ignore"):
        bad = ~np.isfinite(zz) | (np.abs(zz - np.clip(zz, 0.0, stroke)) > stroke)
        limit = (zz < 0.0) | (zz > stroke)
        err = np.abs(ee) > loop.error_bound_m
    if bad.any() or failure is not None:
        k_bad = int(np.argmax(bad)) if bad.any() else zz.size
        tb = float(t[start + k_bad]) if k_bad < zz.size else float(failure[0])
        what = "the simulation failed (" + failure[1] + ")" if failure is not None and \
            k_bad == zz.size else f"z = {zz[k_bad]:.4g} m, beyond any motion of the " \
            f"0..{stroke:g} m stroke"
        first = np.nonzero((limit | err)[:k_bad])[0]
        before = "" if not first.size else (
            f"; it left the safe range first (z = {zz[first[0]]:.4g} m, error "
            f"{ee[first[0]]:+.3g} m at t = {float(t[start + first[0]]):.4f} s)")
        return SimulationStatus(False, "diverged", "vertical", tb,
                                f"the loop diverged: vertical ran away{before}; {what} at "
                                f"t = {tb:.4f} s")
    return vertical_axis_stop(t[start:], zz, ee, stroke=stroke, bound=loop.error_bound_m)


def _runaway_cut(loop: VerticalLoop, z: np.ndarray, e: np.ndarray) -> np.ndarray:
    """A diverged record's samples: before the first non-finite or absurd one (beyond a
    stroke end by more than the stroke, :func:`_check`), and up to its first stroke end or
    error-bound sample (audit 13: what a shorter ``check_interval_s`` keeps; the absurd
    sample, z = 4.7e8 m, stayed in the record)."""
    stroke = loop.plant_params.z_stroke
    with np.errstate(invalid="ignore"):
        bad = ~np.isfinite(z) | (np.abs(z - np.clip(z, 0.0, stroke)) > stroke)
        stop = (z < 0.0) | (z > stroke) | (np.abs(e) > loop.error_bound_m)
    keep = np.cumsum(bad) == 0
    if stop.any():
        keep &= np.arange(z.size) <= int(np.argmax(stop))
    return keep


def simulate_vertical(loop: VerticalLoop, duration: float | None = None, *,
                      disturbance_force: float = 0.0, integration_step_s: float | None = None,
                      check_interval_s: float = 1.0) -> VerticalResult:
    """Simulate ``loop`` from rest at its ``start_m``.

    duration: seconds (default: the reference's duration plus 1 s), at most
    :data:`~scara_drake.simulation.MAX_DURATION_S` (600 s) as the arm's. The stage integrates
    with a fixed Runge-Kutta-2 step (default ``loop.integration_step_s``: the servo period,
    over which the force is constant, or the divisor of it that keeps the friction's
    stick time / regularised sign stable). Safety stops (status): a stroke end
    (0 or 0.88 m), |error| beyond ``loop.error_bound_m``; ``diverged`` for a non-finite or
    absurd state (:func:`_check`) or, with the DAC modelled (``loop.dac``), a limit cycle
    at its limits (:mod:`scara_drake.limit_cycle`); the result is cut at that instant.
    """
    if loop.logger is None:
        raise ValueError("this loop was built with log=False; simulate_vertical needs its logger")
    if duration is None:
        duration = float(getattr(loop.reference, "duration", 10.0)) + 1.0
    dur = _number("duration", duration, positive=True)
    if dur > MAX_DURATION_S:
        raise ValueError(f"duration {dur:g} s is beyond the limit of {MAX_DURATION_S:g} s "
                         "simulated per run (MAX_DURATION_S, as the arm's)")
    h = loop.integration_step_s if integration_step_s is None else _number(
        "integration_step_s", integration_step_s, positive=True)
    chk = _number("check_interval_s", check_interval_s, positive=True)
    ctx = loop.create_context(disturbance_force=disturbance_force)
    sim = Simulator(loop.diagram, ctx)
    ResetIntegratorFromFlags(sim, "runge_kutta2", h)
    sim.Initialize()
    log = loop.logger.FindLog(ctx)
    sl = loop.signal_slices
    status, checked = None, 0
    cycle = DacLimitCycle(1)
    wall0 = time.perf_counter()

    def collect():
        data = log.data()
        t = log.sample_times()
        z_ref = np.asarray(loop.reference.evaluate(t)[0], dtype=float).reshape(-1) + \
            loop.start_m
        return t, data, z_ref

    for t_next in advance_times(dur, chk, loop.period):
        try:
            with np.errstate(over="ignore", invalid="ignore"):   # a divergence is a status
                sim.AdvanceTo(t_next)
        except (RuntimeError, SystemExit, ArithmeticError, ValueError) as err:
            cause = _drake_failure(err)
            if cause is None:
                raise
            t, data, z_ref = collect()
            status = _check(loop, t, data[sl["z_true"]][0], z_ref - data[sl["z_measured"]][0],
                            checked, (float(ctx.get_time()), cause))
            break
        t, data, z_ref = collect()
        status = _check(loop, t, data[sl["z_true"]][0], z_ref - data[sl["z_measured"]][0],
                        checked)
        if loop.dac:                    # a limit cycle before the first other stop
            status = limit_cycle_before(
                cycle, t, data[sl["dac_counts"]][0][:, None], checked, status, ("vertical",),
                lambda ts: np.asarray(loop.reference.evaluate(ts)[2], dtype=float)
                .reshape(-1, 1))
        checked = t.size
        if status is not None:
            break
    wall = time.perf_counter() - wall0
    t, data, z_ref = collect()
    if status is not None:
        keep = t <= status.time + 1e-12
        if status.reason == "diverged":   # what follows a non-finite sample is no record,
            keep &= _runaway_cut(loop, data[sl["z_true"]][0], z_ref - data[sl["z_measured"]][0])
        t, data = t[keep], data[:, keep]
    else:
        status = SimulationStatus(True)
    z_ref, zd_ref, zdd_ref = (np.asarray(x, dtype=float).reshape(-1)
                              for x in loop.reference.evaluate(t))
    row = {k: data[s] for k, s in sl.items()}
    est = row["estimates"].T.copy() if "estimates" in row else None
    return VerticalResult(
        t=t, z=row["z_true"][0], zd=row["zd_true"][0], z_measured=row["z_measured"][0],
        z_ref=z_ref + loop.start_m, zd_ref=zd_ref, zdd_ref=zdd_ref, force=row["force"][0],
        dac_counts=row["dac_counts"][0],
        mass_estimate=None if est is None else est[:, 0].copy(), estimates=est,
        s=row["s"][0] if "s" in row else None, status=status, loop=loop, wall_time_s=wall)


def lyapunov(result: VerticalResult, *, lam: float | None = None,
             gamma: float | Sequence[float] | None = None) -> np.ndarray:
    """The Lyapunov function of eq. 7.9 along a run, V = 1/2 m s^2 + 1/2 sum phi_i^2 / gamma_i.

    s = e' + lam e from the TRUE stage state (e = z - z_ref), phi = theta^ - theta with the
    true mass and the plant's fc, fv; parameters with gamma_i = 0 are left out (they are
    not adapted, eq. 7.10). The report writes V = m s^2 + phi^2 / gamma; the factor 1/2
    does not change where V decreases.
    """
    if result.estimates is None:
        raise ValueError("lyapunov needs an MRAC run (the PD has no estimates)")
    loop = result.loop
    lam_ = loop.lam if lam is None else _number("lam", lam, positive=True)
    g = loop.gamma if gamma is None else np.broadcast_to(np.asarray(gamma, float), (3,))
    m = loop.moved_mass_kg
    s = (result.zd - result.zd_ref) + lam_ * (result.z - result.z_ref)
    truth = np.array([m, loop.plant_friction.fc, loop.plant_friction.fv])
    phi = result.estimates - truth
    V = 0.5 * m * s * s
    for i in range(3):
        if g[i] > 0:
            V = V + 0.5 * phi[:, i] ** 2 / g[i]
    return V



