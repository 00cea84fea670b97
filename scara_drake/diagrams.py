"""Closed-loop diagrams of the report's control structures (Figs. 3.1, 4.1 and 5.2).

:func:`build_closed_loop` wires the named blocks of :mod:`scara_drake.systems` with a
``DiagramBuilder``, one stage per part of the figure::

    planner -> pd -> decoupler -> dac -> zoh -> plant (+ flexible) -> delay -> quantizer
                ^                                                                  |
                +---- velocity source (differentiator / lowpass / observer+corrector) <--+

The controller blocks are discrete at the servo period T (1 kHz default); the ``zoh``
holds the DAC output from each actuation instant nT on, and the ``delay`` block gives the
controller the encoder reading of s_n = nT - Tc: the computation delay Tc between sample
and actuation (App. M), so one servo step is exactly ZOH(s) e^(-s Tc), with one event per
period (:func:`scara_drake.systems.hardware.make_delay`). The fast path (``fused=True``)
compiles only the outer loop into one ``LinearSystem``; every other box keeps its name.
Users build other diagrams from the same blocks (see ``scripts/custom_controller.py``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydrake.geometry import MeshcatVisualizer
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    Demultiplexer,
    LinearSystem,
    LogVectorOutput,
    MatrixGain,
    Multiplexer,
    VectorLogSink,
)

from .constants import (
    COMPUTATION_DELAY_S,
    ENCODER_COUNTS_PER_REV,
    KTAU2DAC_FINAL,
    SERVO_PERIOD_S,
    SERVO_RATE_HZ,
    VERTICAL_M_PER_COUNT,
)
from .gains import DECENTRALIZED_GAINS, REPORT_GAINS, DecentralizedGains, OuterLoopGains
from .lti import LinearModel, get_all_discrete, linearize_discrete
from .parameters import ScaraParameters
from .systems.actuators import DEFAULT_MOTOR, make_dc_motor, make_torque_to_voltage
from .systems.decoupler import make_decoupler
from .systems.flexible import FlexibleModel, default_flexible_model, make_flexible
from .systems.hardware import make_dac, make_delay, make_quantizer, make_zoh
from .systems.inner_loops import INNER_LOOPS, inner_loop_output, make_inner_loop
from .systems.pd import make_decentralized_pd, make_integrator_gate, make_pd
from .systems.planner import PLANNER_OUTPUTS, make_reference_source
from .systems.plant import add_scara, make_plant, scara_indices
from .systems.velocity import (
    initialize_differentiator,
    initialize_observer,
    make_corrector,
    make_differentiator,
    make_lowpass,
    make_observer,
)
from .trajectory import resolve_motion

__all__ = ["OUTER_LOOPS", "ClosedLoop", "ClosedLoopOptions", "FusedOuterLoop",
           "OuterLoopPorts", "build_closed_loop", "fused_outer_loop", "make_outer_loop",
           "resolve_gains", "wire_outer_loop"]

OUTER_LOOPS = ("pd", "pd_lowpass", "observer_corrector", "decentralized")
#: The outer loop's inputs (each of size 3), in the order of :func:`make_outer_loop`.
OUTER_LOOP_INPUTS = ("q", "q_ref", "qd_ref", "qdd_ref")


@dataclass(frozen=True)
class ClosedLoopOptions:
    """Everything :func:`build_closed_loop` accepts besides structure, motion and parameters.

    sample_rate_hz: servo rate (1 kHz; 4 kHz possible, section 5.1).
    delay_s: computation delay Tc between sample and actuation (App. M), < one period.
    flexible: add the section-2.4 resonances (True: default modes; or a FlexibleModel).
    quantize: encoder quantisation (section 2.1); encoder_counts_per_rev.
    dac: 16-bit DAC rounding and saturation; ktau2dac_controller / ktau2dac_amplifier
        [counts per N m] (Tables 6.2-6.3; the amplifier's defaults to the controller's).
    decoupler_state: "measured" (eq. 3.1) or "reference" (Kostic, section 8.2).
    inertia_only: compensate inertia only (section 4.1).
    decoupler_backend: "drake" (C++ InverseDynamics) or "bps" (parameters changeable at
        run time).
    vertical: "clamped" (brake locked, 3-DOF plant) or "controlled" (its own PD with
        gravity compensation holds it at ``vertical_position_m``).
    error_bound_rad: safety stop when any joint's tracking error exceeds this.
    log: add loggers for every signal (needed by :func:`scara_drake.simulate`).
    """

    sample_rate_hz: float = SERVO_RATE_HZ
    delay_s: float = COMPUTATION_DELAY_S
    flexible: bool | FlexibleModel = True
    quantize: bool = True
    encoder_counts_per_rev: float = ENCODER_COUNTS_PER_REV
    dac: bool = True
    ktau2dac_controller: tuple[float, float, float] = KTAU2DAC_FINAL
    ktau2dac_amplifier: tuple[float, float, float] | None = None
    decoupler_state: str = "measured"
    inertia_only: bool = False
    decoupler_backend: str = "drake"
    vertical: str = "clamped"
    vertical_position_m: float = 0.44
    vertical_gains: tuple[float, float] = (4.0e5, 4.0e3)
    error_bound_rad: float = 0.05
    log: bool = True

    def __post_init__(self) -> None:
        for name in ("quantize", "dac", "inertia_only", "log"):
            if not isinstance(getattr(self, name), bool | np.bool_):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if not isinstance(self.flexible, bool | np.bool_ | FlexibleModel):
            raise ValueError("flexible must be True, False or a FlexibleModel, got "
                             f"{self.flexible!r}")
        for name in ("sample_rate_hz", "delay_s", "encoder_counts_per_rev",
                     "vertical_position_m", "error_bound_rad"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
                raise ValueError(f"{name} must be a number, got {value!r}")
            object.__setattr__(self, name, float(value))
        if not (math.isfinite(self.sample_rate_hz) and self.sample_rate_hz > 0):
            raise ValueError(f"sample_rate_hz must be positive, got {self.sample_rate_hz!r}")
        if not (math.isfinite(self.encoder_counts_per_rev) and self.encoder_counts_per_rev > 0):
            raise ValueError("encoder_counts_per_rev must be positive, got "
                             f"{self.encoder_counts_per_rev!r}")
        gains = np.asarray(self.vertical_gains, dtype=float) \
            if np.ndim(self.vertical_gains) == 1 else np.zeros(0)
        if gains.shape != (2,) or not np.all(np.isfinite(gains)) or np.any(gains <= 0):
            raise ValueError(f"vertical_gains must be (kp, kd) > 0, got {self.vertical_gains!r}")
        T = 1.0 / self.sample_rate_hz
        if not (math.isfinite(self.delay_s) and 0.0 <= self.delay_s < T):
            raise ValueError(f"delay_s must lie in [0, {T:g}) s (one servo period), "
                             f"got {self.delay_s!r}")
        if self.decoupler_state not in ("measured", "reference"):
            raise ValueError("decoupler_state must be 'measured' or 'reference', "
                             f"got {self.decoupler_state!r}")
        if self.vertical not in ("clamped", "controlled"):
            raise ValueError(f"vertical must be 'clamped' or 'controlled', got {self.vertical!r}")
        if not (math.isfinite(self.error_bound_rad) and self.error_bound_rad > 0):
            raise ValueError(f"error_bound_rad must be positive, got {self.error_bound_rad!r}")

    @property
    def period(self) -> float:
        return 1.0 / self.sample_rate_hz


@dataclass
class ClosedLoop:
    """A built closed loop: the Drake ``diagram`` plus what simulation and analysis need.

    ``logger`` records every signal at the servo rate; ``signal_slices`` maps signal
    names to their rows (rad, rad/s, rad/s^2, N m; ``dac_counts`` in DAC counts).
    ``subsystem(name)`` finds every box of Figs. 4.1 / 5.2 by name in both modes:
    planner, decoupler, dac, zoh, plant, flexible, delay, quantizer, and the outer loop's
    pd, differentiator, lowpass, observer, corrector (block mode) or ``outer_loop`` (fused).
    """

    diagram: Diagram
    outer_loop: str
    motion: Any
    plant: MultibodyPlant
    plant_params: ScaraParameters
    model_params: ScaraParameters
    gains: OuterLoopGains | DecentralizedGains
    options: ClosedLoopOptions
    logger: VectorLogSink | None = None
    signal_slices: dict[str, slice] = field(default_factory=dict)
    fused: FusedOuterLoop | None = None

    @property
    def period(self) -> float:
        return self.options.period

    def subsystem(self, name: str):
        """The diagram's subsystem called ``name`` (e.g. "observer")."""
        return self.diagram.GetSubsystemByName(name)

    def has_subsystem(self, name: str) -> bool:
        """Whether the diagram has a subsystem called ``name``."""
        return self.diagram.HasSubsystemNamed(name)

    def graphviz(self, *, max_depth: int = 1) -> str:
        """The diagram's Graphviz source with Drake's per-process system ids renumbered in
        order of appearance, so that the same loop always gives the same text."""
        dot = self.diagram.GetGraphvizString(max_depth=max_depth)
        ids: dict[str, str] = {}

        def renumber(m: re.Match) -> str:
            return m.group(1) + ids.setdefault(m.group(2), str(len(ids)))

        lines = re.sub(r"\b(clusters|cluster|_|s)(\d+)", renumber, dot).splitlines()
        edges = sorted(line for line in lines if " -> " in line)
        it = iter(edges)
        return "\n".join(next(it) if " -> " in line else line for line in lines) + "\n"

    def initial_q(self) -> np.ndarray:
        """The motion's start configuration [rad] (where the run starts at rest)."""
        return np.asarray(self.motion.evaluate(0.0)[0], dtype=float)

    def create_context(self, *, disturbance_torque=None) -> Context:
        """A context with every state set consistently for a start at rest (see initialize).

        ``disturbance_torque`` [N m] (3,) is fixed on the ``tau_disturbance`` input
        (zero by default).
        """
        context = self.diagram.CreateDefaultContext()
        d = np.zeros(3) if disturbance_torque is None else np.asarray(disturbance_torque,
                                                                       dtype=float)
        if d.shape != (3,) or not np.all(np.isfinite(d)):
            raise ValueError(f"disturbance_torque must be 3 finite values [N m], got {d!r}")
        self.diagram.GetInputPort("tau_disturbance").FixValue(context, d)
        self.initialize(context)
        return context

    def initialize(self, context: Context) -> None:
        """Set plant and controller states for a start at rest at the motion's start.

        Discrete states default to zero (DRAKE_NOTES): the differentiator's memory and the
        observer would otherwise see a jump from q = 0 and kick the loop.
        """
        q0 = self.initial_q()
        ix = scara_indices(self.plant)
        plant_ctx = self.plant.GetMyMutableContextFromRoot(context)
        qfull = np.zeros(self.plant.num_positions())
        qfull[list(ix.q_revolute)] = q0
        if ix.q_vertical is not None:
            qfull[ix.q_vertical] = self.options.vertical_position_m
        self.plant.SetPositions(plant_ctx, qfull)
        self.plant.SetVelocities(plant_ctx, np.zeros(self.plant.num_velocities()))
        q_meas = self.quantize(q0)
        if self.fused is not None:
            sys = self.subsystem("outer_loop")
            sys.GetMyMutableContextFromRoot(context).SetDiscreteState(
                self.fused.rest_state(q_meas))
            return
        if self.has_subsystem("differentiator"):
            initialize_differentiator(self.subsystem("differentiator"), context, q_meas)
        if self.has_subsystem("observer"):
            initialize_observer(self.subsystem("observer"), context, q_meas)

    def quantize(self, q) -> np.ndarray:
        """What the encoders report for joint angles q: the nearest count, half counts up
        (identity without quantisation)."""
        q = np.asarray(q, dtype=float)
        if not self.options.quantize:
            return q
        step = 2 * math.pi / self.options.encoder_counts_per_rev
        return np.floor(q / step + 0.5) * step


@dataclass
class OuterLoopPorts:
    """Ports of an outer loop wired into a builder by :func:`wire_outer_loop`.

    ``command``: u [rad/s^2] for the decoupled structures, tau [N m] for decentralized;
    ``q_fb`` / ``qd_fb``: the position and velocity the PD (and a measured-state decoupler)
    use; ``signals``: named intermediate signals (qd_raw, qd_lowpass, q_observed, ...).

    The fused loop (``_add_fused``) gives instead of ``signals`` (left empty) ``outputs``,
    its whole output vector, with ``output_rows`` naming the rows of each signal ("u" =
    command): the logger reads it as one input instead of one per signal; and, for a
    stacked decoupler, ``state`` = [q_fb; qd_fb] as one port (q_fb and qd_fb are then None).
    """

    command: OutputPort
    q_fb: OutputPort | None
    qd_fb: OutputPort | None
    signals: dict[str, OutputPort]
    state: OutputPort | None = None
    outputs: OutputPort | None = None
    output_rows: dict[str, slice] = field(default_factory=dict)


def resolve_gains(outer_loop: str, gains):
    """The gains for a built-in structure: the report's defaults when None, else checked
    (type and the filters the structure needs), raising ValueError naming what is missing."""
    if outer_loop not in OUTER_LOOPS:
        raise ValueError(f"structure must be one of {OUTER_LOOPS}, got {outer_loop!r}")
    if gains is None:
        gains = DECENTRALIZED_GAINS if outer_loop == "decentralized" else REPORT_GAINS[outer_loop]
    if outer_loop == "decentralized":
        if not isinstance(gains, DecentralizedGains):
            raise ValueError("outer_loop='decentralized' needs DecentralizedGains")
        return gains
    if not isinstance(gains, OuterLoopGains):
        raise ValueError(f"outer_loop={outer_loop!r} needs OuterLoopGains, got "
                         f"{type(gains).__name__}")
    if outer_loop == "pd_lowpass" and gains.lowpass_hz is None:
        raise ValueError("outer_loop='pd_lowpass' needs gains.lowpass_hz")
    if outer_loop == "observer_corrector" and (gains.observer_hz is None
                                               or gains.corrector_hz is None):
        raise ValueError("outer_loop='observer_corrector' needs gains.observer_hz and "
                         "gains.corrector_hz")
    return gains


def wire_outer_loop(builder: DiagramBuilder, *, outer_loop: str, gains, period: float,
                    q_meas: OutputPort, q_ref: OutputPort, qd_ref: OutputPort,
                    qdd_ref: OutputPort, error_gated: OutputPort | None = None
                    ) -> OuterLoopPorts:
    """Add the named outer-loop blocks of a structure to ``builder`` and connect them.

    Blocks: differentiator (eq. 5.1), lowpass (PD + lowpass), observer and corrector
    (Fig. 4.1), pd (eqs. 3.3, 5.2). ``error_gated`` feeds the static integrator when the
    gains have one.
    """
    T = period
    signals: dict[str, OutputPort] = {}
    diff = builder.AddSystem(make_differentiator(T))
    builder.Connect(q_meas, diff.GetInputPort("q"))
    qd_raw = diff.GetOutputPort("qd")
    signals["qd_raw"] = qd_raw
    q_fb, qd_fb = q_meas, qd_raw
    if outer_loop == "decentralized":
        pd = builder.AddSystem(make_decentralized_pd(gains, T))
    else:
        pd = builder.AddSystem(make_pd(gains, T))
        if pd.HasInputPort("error_gated"):
            if error_gated is None:
                raise ValueError("the static integrator (ki > 0) needs the gated error")
            builder.Connect(error_gated, pd.GetInputPort("error_gated"))
    for port, src in (("q_ref", q_ref), ("qd_ref", qd_ref), ("qdd_ref", qdd_ref)):
        builder.Connect(src, pd.GetInputPort(port))
    if gains is not None and getattr(gains, "lowpass_hz", None) is not None \
            and outer_loop == "pd_lowpass":
        # the lowpass applied to the raw velocity: the feedback velocity of the "velocity"
        # variant, and the "lowpass" signal of Fig. 4.2 in either variant
        lp = builder.AddSystem(make_lowpass(gains.lowpass_hz, gains.lowpass_damping, T))
        builder.Connect(qd_raw, lp.get_input_port(0))
        signals["qd_lowpass"] = lp.get_output_port(0)
        if gains.lowpass_on == "velocity":
            qd_fb = lp.get_output_port(0)
    if outer_loop == "observer_corrector":
        obs = builder.AddSystem(make_observer(gains.observer_hz, gains.observer_damping, T))
        cor = builder.AddSystem(make_corrector(gains.corrector_hz, gains.corrector_damping, T))
        builder.Connect(q_meas, obs.GetInputPort("q"))
        builder.Connect(pd.GetOutputPort("u"), obs.GetInputPort("u"))
        builder.Connect(q_meas, cor.GetInputPort("q"))
        builder.Connect(obs.GetOutputPort("q_observed"), cor.GetInputPort("q_observed"))
        builder.Connect(obs.GetOutputPort("qd_observed"), cor.GetInputPort("qd_observed"))
        q_fb, qd_fb = cor.GetOutputPort("q_substitute"), cor.GetOutputPort("qd_substitute")
        signals.update(q_observed=obs.GetOutputPort("q_observed"),
                       qd_observed=obs.GetOutputPort("qd_observed"),
                       q_substitute=q_fb, qd_substitute=qd_fb)
    builder.Connect(q_fb, pd.GetInputPort("q"))
    builder.Connect(qd_fb, pd.GetInputPort("qd"))
    command = pd.GetOutputPort("tau" if outer_loop == "decentralized" else "u")
    return OuterLoopPorts(command=command, q_fb=q_fb, qd_fb=qd_fb, signals=signals)


def make_outer_loop(outer_loop: str, gains=None, *, period: float = SERVO_PERIOD_S,
                    integrator: bool | None = None) -> Diagram:
    """The outer loop of a structure alone, as a Diagram named ``outer_loop``.

    Inputs ``q`` (measured [rad]), ``q_ref``, ``qd_ref``, ``qdd_ref`` and, with a static
    integrator, ``error_gated``; outputs ``command`` (u [rad/s^2], or tau [N m] for
    decentralized), ``q_fb``, ``qd_fb`` and every named signal. All-discrete and LTI, so
    :func:`scara_drake.lti.linearize_discrete` gives its exact state space.
    """
    if outer_loop not in OUTER_LOOPS:
        raise ValueError(f"outer_loop must be one of {OUTER_LOOPS}, got {outer_loop!r}")
    gains = resolve_gains(outer_loop, gains)
    has_integrator = outer_loop != "decentralized" and np.any(np.array(gains.ki) > 0)
    if integrator is not None and bool(integrator) != bool(has_integrator):
        raise ValueError(f"integrator={integrator} does not match gains.ki")
    b = DiagramBuilder()
    ins = {}
    for name in OUTER_LOOP_INPUTS:
        ins[name] = b.AddNamedSystem(f"input_{name}", MatrixGain(np.eye(3)))
        b.ExportInput(ins[name].get_input_port(0), name)
    gated = None
    if has_integrator:
        g = b.AddNamedSystem("input_error_gated", MatrixGain(np.eye(3)))
        b.ExportInput(g.get_input_port(0), "error_gated")
        gated = g.get_output_port(0)
    ports = wire_outer_loop(b, outer_loop=outer_loop, gains=gains, period=period,
                            q_meas=ins["q"].get_output_port(0),
                            q_ref=ins["q_ref"].get_output_port(0),
                            qd_ref=ins["qd_ref"].get_output_port(0),
                            qdd_ref=ins["qdd_ref"].get_output_port(0), error_gated=gated)
    b.ExportOutput(ports.command, "command")
    b.ExportOutput(ports.q_fb, "q_fb")
    b.ExportOutput(ports.qd_fb, "qd_fb")
    for name, port in ports.signals.items():
        if name not in ("q_substitute", "qd_substitute"):
            b.ExportOutput(port, name)
    diagram = b.Build()
    diagram.set_name("outer_loop")
    return diagram


@dataclass(frozen=True)
class FusedOuterLoop:
    """An outer loop compiled into one discrete LTI model (:func:`fused_outer_loop`).

    ``model``: inputs stacked in the order ``inputs``, outputs in the order ``outputs``
    (the port names of :func:`make_outer_loop`); ``rest_map`` (n_states, 3): the state of a
    loop at rest at measured angles q is ``rest_map @ q`` (differentiator memory q,
    observer estimate [q, 0], filters at zero).
    """

    model: LinearModel
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    rest_map: np.ndarray

    def rest_state(self, q_meas) -> np.ndarray:
        """The fused loop's discrete state for a start at rest at measured angles q_meas."""
        return self.rest_map @ np.asarray(q_meas, dtype=float)


def fused_outer_loop(outer_loop: str, gains=None, *,
                     period: float = SERVO_PERIOD_S) -> FusedOuterLoop:
    """The outer loop compiled into ONE discrete LTI model (same maths, fewer blocks).

    Exact: the blocks of :func:`make_outer_loop` are LTI, so their linearisation is the
    loop itself. The rest-state map is read from the same blocks' initialisation.
    """
    diagram = make_outer_loop(outer_loop, gains, period=period)
    ins = tuple(diagram.get_input_port(i).get_name() for i in range(diagram.num_input_ports()))
    outs = tuple(diagram.get_output_port(i).get_name()
                 for i in range(diagram.num_output_ports()))
    model = linearize_discrete(diagram, input_ports=ins, output_ports=outs, period=period)
    columns = []
    for e in np.eye(3):
        ctx = diagram.CreateDefaultContext()
        if diagram.HasSubsystemNamed("differentiator"):
            initialize_differentiator(diagram.GetSubsystemByName("differentiator"), ctx, e)
        if diagram.HasSubsystemNamed("observer"):
            initialize_observer(diagram.GetSubsystemByName("observer"), ctx, e)
        columns.append(get_all_discrete(ctx))
    return FusedOuterLoop(model=model, inputs=ins, outputs=outs,
                          rest_map=np.column_stack(columns))


# ------------------------------------------------------------------------------ assembly
class _Signals(dict):
    """Every named signal of the figure: name -> OutputPort.

    The planner is one leaf whose output is the stacked reference [q_ref; qd_ref; qdd_ref]
    (``"reference"``); the first stage that asks for one of the three parts adds the
    Demultiplexer ``planner_outputs`` that splits it. The fused loop takes the stacked
    reference as it is, so its diagram has no split (one system and its Drake bookkeeping
    less per period).
    """

    def __init__(self, builder: DiagramBuilder):
        super().__init__()
        self._builder = builder

    def __missing__(self, key: str) -> OutputPort:
        if key not in PLANNER_OUTPUTS or "reference" not in self:
            raise KeyError(key)
        split = self._builder.AddNamedSystem("planner_outputs", Demultiplexer([3, 3, 3]))
        self._builder.Connect(self["reference"], split.get_input_port(0))
        for k, name in enumerate(PLANNER_OUTPUTS):
            self[name] = split.get_output_port(k)
        return self[key]


@dataclass
class _Spec:
    """Validated arguments of :func:`build_closed_loop`."""

    outer_loop: str | Callable[..., OuterLoopPorts]
    name: str
    motion: Any
    plant_params: ScaraParameters
    model_params: ScaraParameters
    gains: Any
    opts: ClosedLoopOptions
    fused: bool
    meshcat: Any
    inner_loop: str = "computed_torque"
    inner_options: dict = field(default_factory=dict)
    actuators: str = "ideal"
    motor: Any = None

    @property
    def custom(self) -> bool:
        return callable(self.outer_loop)

    @property
    def decentralized(self) -> bool:
        return self.outer_loop == "decentralized"

    @property
    def plain_inner(self) -> bool:
        """Today's decoupler (eq. 3.1) on ideal actuators."""
        return self.inner_loop == "computed_torque" and self.actuators == "ideal"

    @property
    def stacked_decoupler(self) -> bool:
        """The fused loop feeds a Drake decoupler on the measured state [q_fb; qd_fb] as
        one port (``make_decoupler(stacked_state=True)``): one Multiplexer less per step."""
        o = self.opts
        return (self.fused and not self.custom and not self.decentralized
                and self.plain_inner and o.decoupler_backend == "drake"
                and not o.inertia_only and o.decoupler_state == "measured")


def build_closed_loop(*, outer_loop: str | Callable[..., OuterLoopPorts], motion: Any,
                      plant_params: ScaraParameters | None = None,
                      model_params: ScaraParameters | None = None,
                      gains: OuterLoopGains | DecentralizedGains | None = None,
                      fused: bool = False, meshcat: Any = None,
                      inner_loop: str = "computed_torque", inner_options: dict | None = None,
                      actuators: str = "ideal", motor: Any = None,
                      **options: Any) -> ClosedLoop:
    """Build the closed loop of one of the report's structures.

    outer_loop: "pd" (Fig. 3.1 with eq. 5.2), "pd_lowpass", "observer_corrector" (Fig. 4.1)
        or "decentralized" (App. J: no decoupler, per-joint PD of Table J.1) -- or your own
        wiring function ``f(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref) ->
        OuterLoopPorts`` whose ``command`` is the decoupler input u [rad/s^2] (the same
        signature as :func:`wire_outer_loop` minus its structure arguments): alternative
        controllers drop into the same plant, hardware and simulation.
    motion: a motion number 1-8 (Fig. 6.6) or a trajectory object, e.g.
        ``scara_drake.trajectory.PointToPoint(q_start, q_end, v_max, a_max)``.
    plant_params: the true robot (nominal when None); model_params: the decoupler's model
        (defaults to plant_params: a perfect model).
    gains: defaults to Tables I.1-I.3 for the structure (Table J.1 for decentralized).
    fused: the fast path with identical signals: the (LTI) outer loop compiled into one
        LinearSystem named ``outer_loop`` instead of the differentiator / lowpass /
        observer / corrector / pd blocks; every other box keeps its name.
    meshcat: a ``pydrake.geometry.Meshcat`` to visualise the arm in (adds a
        ``MeshcatVisualizer`` named ``visualizer``; record with its StartRecording).
    inner_loop: the decoupler stage, a name of
        :data:`scara_drake.systems.inner_loops.INNER_LOOPS` ("computed_torque" default;
        "adaptive_computed_torque", "passivity", "adaptive_passivity", "lssvm",
        "motor_dynamics"), built from ``gains`` at equal bandwidth with ``inner_options``
        passed to its factory (e.g. ``{"model": fitted_lssvm}``).
    actuators: "ideal" (the amplifier delivers the DAC's torque) or "dc_motor" (section 3.3:
        voltage-driven DC motors, ``motor`` a DCMotorParameters; the DAC then carries volts,
        and torque-output laws drive it through the motor's static inverse).
    options: fields of :class:`ClosedLoopOptions`.

    Subsystems are named planner, pd, decoupler, differentiator, lowpass, observer,
    corrector, dac, zoh, flexible, delay, quantizer, plant (those the structure uses).
    """
    spec = _resolve(outer_loop, motion, plant_params, model_params, gains, fused, meshcat,
                    options)
    _resolve_inner(spec, inner_loop, inner_options, actuators, motor)
    b = DiagramBuilder()
    sig = _Signals(b)                        # every named signal of the figure
    plant = _add_plant(b, spec)
    _add_references(b, spec, sig)
    tau_cmd_input = _add_actuation(b, spec, plant, sig)
    _add_measurement(b, spec, plant, sig)
    outer, fused_model = _add_outer_loop(b, spec, sig)
    _add_inner_loop(b, spec, sig, outer, tau_cmd_input)
    logger, slices = _add_logging(b, spec, sig, outer)
    diagram = b.Build()
    diagram.set_name(f"closed_loop_{spec.name}")
    return ClosedLoop(diagram=diagram, outer_loop=spec.name, motion=spec.motion, plant=plant,
                      plant_params=spec.plant_params, model_params=spec.model_params,
                      gains=spec.gains, options=spec.opts, logger=logger,
                      signal_slices=slices, fused=fused_model)


def _resolve(outer_loop, motion, plant_params, model_params, gains, fused, meshcat,
             options) -> _Spec:
    """Check every argument of :func:`build_closed_loop` before anything is built."""
    custom = callable(outer_loop)
    if not custom and outer_loop not in OUTER_LOOPS:
        raise ValueError(f"outer_loop must be one of {OUTER_LOOPS} or a wiring function, got "
                         f"{outer_loop!r}")
    if custom and fused:
        raise ValueError("fused=True needs one of the built-in outer loops")
    unknown = set(options) - set(ClosedLoopOptions.__dataclass_fields__)
    if unknown:
        raise ValueError(f"unknown option(s) {sorted(unknown)}; valid: "
                         f"{sorted(ClosedLoopOptions.__dataclass_fields__)}")
    opts = ClosedLoopOptions(**options)
    motion = resolve_motion(motion)
    plant_params = ScaraParameters.nominal() if plant_params is None else plant_params
    model_params = plant_params if model_params is None else model_params
    for name, p in (("plant_params", plant_params), ("model_params", model_params)):
        if not isinstance(p, ScaraParameters):
            raise ValueError(f"{name} must be a ScaraParameters, got {type(p).__name__}")
    if not custom:
        gains = resolve_gains(outer_loop, gains)
    q0, qd0, _ = (np.asarray(x, dtype=float) for x in motion.evaluate(0.0))
    if np.any(np.abs(qd0) > 1e-9):
        raise ValueError(f"the motion must start at rest at t = 0 (the loop starts from rest), "
                         f"got qd_ref(0) = {qd0.tolist()} rad/s")
    if opts.vertical == "controlled" and not 0.0 <= opts.vertical_position_m <= \
            plant_params.z_stroke:
        raise ValueError(f"vertical_position_m must lie in the 0..{plant_params.z_stroke} m "
                         f"stroke, got {opts.vertical_position_m!r}")
    if np.any(np.abs(q0) > plant_params.q_limit):
        raise ValueError(f"motion starts beyond the +/-{math.degrees(plant_params.q_limit):.0f}"
                         f" deg joint range: q_start = {q0.tolist()}")
    name = getattr(outer_loop, "__name__", "custom") if custom else outer_loop
    return _Spec(outer_loop=outer_loop, name=name, motion=motion, plant_params=plant_params,
                 model_params=model_params, gains=gains, opts=opts, fused=bool(fused),
                 meshcat=meshcat)


def _resolve_inner(spec: _Spec, inner_loop: str, inner_options: dict | None, actuators: str,
                   motor: Any) -> None:
    """Check the inner law and actuator choice (ch. 3, 8) and record them in ``spec``."""
    if inner_loop not in INNER_LOOPS:
        raise ValueError(f"unknown inner_loop {inner_loop!r}; choose one of {list(INNER_LOOPS)}")
    if actuators not in ("ideal", "dc_motor"):
        raise ValueError(f"actuators must be 'ideal' or 'dc_motor', got {actuators!r}")
    if inner_options is not None and not isinstance(inner_options, dict):
        raise ValueError(f"inner_options must be a dict, got {type(inner_options).__name__}")
    spec.inner_loop, spec.actuators = inner_loop, actuators
    spec.inner_options = dict(inner_options or {})
    spec.motor = DEFAULT_MOTOR if motor is None else motor
    if not spec.plain_inner and (spec.fused or spec.decentralized):
        raise ValueError("inner_loop / actuators other than the default need fused=False and a "
                         "decoupled outer loop")
    if actuators == "dc_motor" and spec.opts.vertical != "clamped":
        raise ValueError("actuators='dc_motor' needs vertical='clamped'")
    if inner_loop == "motor_dynamics" and actuators != "dc_motor":
        raise ValueError("inner_loop='motor_dynamics' drives voltage: it needs "
                         "actuators='dc_motor'")


def _add_plant(b: DiagramBuilder, spec: _Spec) -> MultibodyPlant:
    """The SCARA as a MultibodyPlant named ``plant`` (section 2.2; vertical axis clamped or
    free). No SceneGraph unless a visualiser looks at the geometry (fewer contexts)."""
    vertical = "clamped" if spec.opts.vertical == "clamped" else "free"
    if spec.meshcat is None:
        return b.AddSystem(make_plant(spec.plant_params, vertical=vertical))
    plant, scene_graph = add_scara(b, spec.plant_params, vertical=vertical)
    viz = MeshcatVisualizer.AddToBuilder(b, scene_graph, spec.meshcat)
    viz.set_name("visualizer")
    return plant


def _add_references(b: DiagramBuilder, spec: _Spec, sig: dict[str, OutputPort]) -> None:
    """The ``planner``: [q_ref; qd_ref; qdd_ref] of the motion (sections 3.1, 6.3), split
    into its parts where a stage asks for them (:class:`_Signals`)."""
    planner = b.AddSystem(make_reference_source(spec.motion, sample_period=spec.opts.period))
    sig["reference"] = planner.get_output_port(0)


def _add_actuation(b: DiagramBuilder, spec: _Spec, plant: MultibodyPlant,
                   sig: dict[str, OutputPort]):
    """``dac`` -> ``zoh`` -> plant: the torque switches at the actuation instants (eq. 2.8,
    section 5.2). The exported ``tau_disturbance`` input is the external torque tau_v of eq.
    3.5 (the plant's applied generalized force on the 3-DOF arm, else added to the motors').
    Returns the DAC's ``tau_cmd`` input port."""
    opts = spec.opts
    k_ctrl, k_amp = (opts.ktau2dac_controller, opts.ktau2dac_amplifier) \
        if spec.actuators == "ideal" else (spec.motor.counts_per_volt, None)  # dc_motor: volts
    dac = b.AddSystem(make_dac(k_ctrl, k_amp, quantize=opts.dac, saturate=opts.dac))
    zoh = b.AddSystem(make_zoh(opts.period, 3))
    b.Connect(dac.GetOutputPort("tau"), zoh.get_input_port())
    sig["dac_counts"] = dac.GetOutputPort("counts")
    sig["tau_applied"] = zoh.get_output_port()
    if spec.actuators == "dc_motor":
        _add_motors(b, spec, plant, sig)
    if opts.vertical == "clamped":
        b.Connect(sig["tau_applied"], plant.get_actuation_input_port())
        b.ExportInput(plant.get_applied_generalized_force_input_port(), "tau_disturbance")
    else:
        dist = b.AddNamedSystem("disturbance", Adder(2, 3))
        b.Connect(sig["tau_applied"], dist.get_input_port(0))
        b.ExportInput(dist.get_input_port(1), "tau_disturbance")
        _add_vertical_controller(b, plant, dist.get_output_port(0), spec, sig)
    return dac.GetInputPort("tau_cmd")


def _add_motors(b: DiagramBuilder, spec: _Spec, plant: MultibodyPlant,
                sig: dict[str, OutputPort]) -> None:
    """Section 3.3: DC motors (``motor``) between the held voltage and the arm; their torque
    becomes the applied torque, their current a signal."""
    ix = scara_indices(plant)
    nq, nv = plant.num_positions(), plant.num_velocities()
    motors = b.AddSystem(make_dc_motor(spec.motor))
    b.Connect(sig["tau_applied"], motors.GetInputPort("voltage"))
    pick_v = np.zeros((3, nq + nv))
    for k in range(3):
        pick_v[k, nq + ix.v_revolute[k]] = 1.0
    vel = b.AddNamedSystem("motor_velocity", MatrixGain(pick_v))
    b.Connect(plant.get_state_output_port(), vel.get_input_port(0))
    b.Connect(vel.get_output_port(0), motors.GetInputPort("qd"))
    sig["tau_applied"] = motors.GetOutputPort("tau")
    sig["current"] = motors.GetOutputPort("current")


def _add_measurement(b: DiagramBuilder, spec: _Spec, plant: MultibodyPlant,
                     sig: dict[str, OutputPort]) -> None:
    """What the controller reads: ``flexible`` modes (section 2.4) driven by the held torque,
    the ``delay`` (Tc before actuation, App. M) and the encoders' ``quantizer`` (2.1)."""
    opts = spec.opts
    fmodel = None
    if opts.flexible:
        fmodel = opts.flexible if isinstance(opts.flexible, FlexibleModel) \
            else default_flexible_model(spec.plant_params)
    has_flex = fmodel is not None and not fmodel.is_empty
    delay = b.AddSystem(make_delay(plant, delay_s=opts.delay_s, flexible=has_flex))
    b.Connect(plant.get_state_output_port(), delay.GetInputPort("state"))
    if delay.HasInputPort("acceleration"):
        b.Connect(plant.get_generalized_acceleration_output_port(),
                  delay.GetInputPort("acceleration"))
    if has_flex:
        flex = b.AddSystem(make_flexible(fmodel, opts.period, delay_s=opts.delay_s))
        b.Connect(sig["tau_applied"], flex.get_input_port(0))
        b.Connect(flex.get_output_port(0), delay.GetInputPort("q_flex"))
    sig["q_true"] = delay.GetOutputPort("q_true")
    sig["qd_true"] = delay.GetOutputPort("qd_true")
    sig["q"] = delay.GetOutputPort("q_link")
    if opts.quantize:
        step = 2 * math.pi / opts.encoder_counts_per_rev
        enc = b.AddSystem(make_quantizer(step, 3, counts=False))
        b.Connect(sig["q"], enc.GetInputPort("q"))
        sig["q"] = enc.GetOutputPort("q_quantized")


def _add_outer_loop(b: DiagramBuilder, spec: _Spec, sig: dict[str, OutputPort]
                    ) -> tuple[OuterLoopPorts, FusedOuterLoop | None]:
    """The outer loop of ch. 4 on the measured angle: named blocks, the fused fast path or
    the user's wiring function; with a static integrator its ``integrator_gate``."""
    T = spec.opts.period
    if spec.custom:
        refs = {n: sig[n] for n in PLANNER_OUTPUTS}
        ports = spec.outer_loop(b, gains=spec.gains, period=T, q_meas=sig["q"], **refs)
        if not isinstance(ports, OuterLoopPorts):
            raise ValueError("a custom outer_loop must return OuterLoopPorts, got "
                             f"{type(ports).__name__}")
        return ports, None
    gated = None
    if not spec.decentralized and np.any(np.array(spec.gains.ki) > 0):
        gate = b.AddSystem(make_integrator_gate(spec.motion, T))
        b.Connect(sig["q_ref"], gate.GetInputPort("q_ref"))
        b.Connect(sig["q"], gate.GetInputPort("q"))
        gated = gate.GetOutputPort("error_gated")
    if spec.fused:
        fused = fused_outer_loop(spec.outer_loop, spec.gains, period=T)
        if gated is not None:
            sig["error_gated"] = gated
        return _add_fused(b, fused, sig, spec.outer_loop,
                          stacked_state=spec.stacked_decoupler), fused
    refs = {n: sig[n] for n in PLANNER_OUTPUTS}
    return wire_outer_loop(b, outer_loop=spec.outer_loop, gains=spec.gains, period=T,
                           q_meas=sig["q"], error_gated=gated, **refs), None


def _add_fused(b: DiagramBuilder, fused: FusedOuterLoop, sig: dict[str, OutputPort],
               outer_loop: str, *, stacked_state: bool) -> OuterLoopPorts:
    """The compiled outer loop: ``outer_loop_inputs`` -> ``outer_loop`` (one LinearSystem)
    -> ``outer_loop_outputs``, which splits off the decoupler's inputs only: the command
    and [q_fb; qd_fb], as one port when ``stacked_state`` (the decoupler's
    ``stacked_state`` form), else apart. The logger reads the whole output (``outputs``,
    with ``output_rows``): every split port is a system's worth of Drake bookkeeping per
    step."""
    T = fused.model.dt
    groups = list(fused.inputs)                  # the stacked reference where it fits
    start = next((i for i in range(len(groups) - 2)
                  if tuple(groups[i:i + 3]) == PLANNER_OUTPUTS), None)
    if start is not None:
        groups[start:start + 3] = ["reference"]
    mux = b.AddNamedSystem("outer_loop_inputs", Multiplexer([sig[n].size() for n in groups]))
    for k, name in enumerate(groups):
        b.Connect(sig[name], mux.get_input_port(k))
    m = fused.model
    sys = b.AddNamedSystem("outer_loop", LinearSystem(m.A, m.B, m.C, m.D, T))
    b.Connect(mux.get_output_port(0), sys.get_input_port(0))
    head = ("command", "q_fb", "qd_fb")
    if fused.outputs[:3] != head:
        raise ValueError(f"a fused outer loop's outputs must start with {head}, got "
                         f"{fused.outputs}")
    rest = 3 * (len(fused.outputs) - 3)
    sizes = [3, 6] if stacked_state else [3, 3, 3]
    demux = b.AddNamedSystem("outer_loop_outputs", Demultiplexer(sizes + [rest] * (rest > 0)))
    b.Connect(sys.get_output_port(0), demux.get_input_port(0))
    names = {} if outer_loop == "decentralized" else {"command": "u"}   # u: the decoupler's
    if outer_loop == "observer_corrector":
        names.update(q_fb="q_substitute", qd_fb="qd_substitute")
    rows = {names.get(n, n): slice(3 * k, 3 * k + 3) for k, n in enumerate(fused.outputs)
            if n not in head or n in names}
    split = [demux.get_output_port(k) for k in range(len(sizes))]
    return OuterLoopPorts(command=split[0], q_fb=None if stacked_state else split[1],
                          qd_fb=None if stacked_state else split[2], signals={},
                          state=split[1] if stacked_state else None,
                          outputs=sys.get_output_port(0), output_rows=rows)


def _add_inner_loop(b: DiagramBuilder, spec: _Spec, sig: dict[str, OutputPort],
                    outer: OuterLoopPorts, tau_cmd_input) -> None:
    """The ``decoupler`` (eq. 3.1) from the outer loop's command to the DAC; its state is
    the measured (eq. 3.1) or the reference one (Kostic, 8.2). Decentralised control (App.
    J) has none: the PD's torque goes to the DAC."""
    opts = spec.opts
    if spec.decentralized:
        sig["tau_cmd"] = outer.command
        b.Connect(sig["tau_cmd"], tau_cmd_input)
        return
    if spec.plain_inner:                     # stacked: the fused loop's [q_fb; qd_fb]
        dec = b.AddSystem(make_decoupler(spec.model_params, backend=opts.decoupler_backend,
                                         inertia_only=opts.inertia_only,
                                         stacked_state=spec.stacked_decoupler))
    else:
        dec = b.AddSystem(make_inner_loop(spec.inner_loop, spec.model_params, gains=spec.gains,
                                          period=opts.period, **spec.inner_options))
        if opts.decoupler_state == "reference" and dec.HasInputPort("q_ref"):
            raise ValueError(f"inner_loop={spec.inner_loop!r} closes its own feedback on q: "
                             "it needs decoupler_state='measured'")
    state = (sig["q_ref"], sig["qd_ref"]) if opts.decoupler_state == "reference" \
        else (outer.q_fb, outer.qd_fb)
    sources = dict(sig, q=state[0], qd=state[1], u=outer.command, state=outer.state)
    for k in range(dec.num_input_ports()):
        port = dec.get_input_port(k)
        if sources.get(port.get_name()) is None:    # e.g. "state" of a split outer loop
            raise ValueError(f"inner_loop={spec.inner_loop!r} has an input "
                             f"{port.get_name()!r} that no stage provides")
        b.Connect(sources[port.get_name()], port)
    sig["u"] = outer.command
    sig["tau_cmd"] = dec.GetOutputPort(inner_loop_output(dec))
    if dec.HasOutputPort("bps_estimate"):
        sig["bps_estimate"] = dec.GetOutputPort("bps_estimate")
    if spec.actuators == "dc_motor" and inner_loop_output(dec) == "tau":
        # torque-output laws drive the motors through their static inverse
        inv = b.AddSystem(make_torque_to_voltage(spec.motor))
        b.Connect(sig["tau_cmd"], inv.GetInputPort("tau"))
        b.Connect(state[1], inv.GetInputPort("qd"))
        sig["tau_cmd"] = inv.GetOutputPort("voltage")
    b.Connect(sig["tau_cmd"], tau_cmd_input)


#: Signals :func:`scara_drake.simulate` reads from the logger (besides the outer loop's
#: velocity signals qd_*). The references are not logged: simulate() evaluates the motion
#: at the samples.
_LOGGED = ("z", "u", "q_true", "qd_true", "q", "tau_cmd", "dac_counts", "bps_estimate",
           "current")


def _add_logging(b: DiagramBuilder, spec: _Spec, sig: dict[str, OutputPort],
                 outer: OuterLoopPorts) -> tuple[VectorLogSink | None, dict[str, slice]]:
    """One Multiplexer ``log_signals`` and one VectorLogSink ``log`` at the servo rate for
    every logged signal (one publish per sample instead of one per signal): the velocity
    signals of Fig. 4.2 (the observer's position estimates stay unnamed) and
    :data:`_LOGGED`. The fused loop's whole output is one input, its rows named by
    ``output_rows`` (the rows block mode does not log, e.g. q_observed, are recorded but not
    returned), so both modes give the same signals. Returns (logger, {name: rows})."""
    if not spec.opts.log:
        return None, {}
    ports: list[OutputPort] = []
    slices: dict[str, slice] = {}
    if outer.outputs is not None:            # the fused loop's whole output, one input
        ports.append(outer.outputs)
        slices.update({n: r for n, r in outer.output_rows.items()
                       if n == "u" or n.startswith("qd_")})
    logged = {n: p for n, p in outer.signals.items() if n.startswith("qd_")}
    logged.update({n: sig[n] for n in _LOGGED if n in sig and n not in slices})
    off = sum(p.size() for p in ports)
    for name, port in logged.items():
        ports.append(port)
        slices[name] = slice(off, off + port.size())
        off += port.size()
    mux = b.AddNamedSystem("log_signals", Multiplexer([p.size() for p in ports]))
    for k, port in enumerate(ports):
        b.Connect(port, mux.get_input_port(k))
    logger = LogVectorOutput(mux.get_output_port(0), b, spec.opts.period)
    logger.set_name("log")
    return logger, slices


def _add_vertical_controller(b: DiagramBuilder, plant: MultibodyPlant, applied: OutputPort,
                             spec: _Spec, sig: dict[str, OutputPort]) -> None:
    """The vertical axis held by its own PD with gravity compensation (ch. 7 model).

    f = m_hat g + kp (z_hold - z_enc) - kd zdot, z_enc quantised to the vertical encoder's
    0.444 um when ``quantize``; ``sig["z"]`` is the carriage position [m].
    """
    opts = spec.opts
    ix = scara_indices(plant)
    nq, nx = plant.num_positions(), plant.num_positions() + plant.num_velocities()
    kp, kd = opts.vertical_gains
    g = float(np.linalg.norm(plant.gravity_field().gravity_vector()))
    pick_z = np.zeros((1, nx))
    pick_z[0, ix.q_vertical] = 1.0
    sel_z = b.AddNamedSystem("vertical_position", MatrixGain(pick_z))
    b.Connect(plant.get_state_output_port(), sel_z.get_input_port(0))
    z = sel_z.get_output_port(0)
    sig["z"] = z
    if opts.quantize:
        enc = b.AddSystem(make_quantizer(VERTICAL_M_PER_COUNT, 1, name="vertical_quantizer"))
        b.Connect(z, enc.GetInputPort("q"))
        z = enc.GetOutputPort("q_quantized")
    row_v = np.zeros((1, nx))
    row_v[0, nq + ix.v_vertical] = -kd
    damp = b.AddNamedSystem("vertical_damping", MatrixGain(row_v))
    b.Connect(plant.get_state_output_port(), damp.get_input_port(0))
    stiff = b.AddNamedSystem("vertical_stiffness", MatrixGain(np.array([[-kp]])))
    b.Connect(z, stiff.get_input_port(0))
    ff = b.AddNamedSystem("vertical_feedforward", ConstantVectorSource(
        [spec.model_params.vertical_mass * g + kp * opts.vertical_position_m]))
    force = b.AddNamedSystem("vertical_force", Adder(3, 1))
    b.Connect(stiff.get_output_port(0), force.get_input_port(0))
    b.Connect(damp.get_output_port(0), force.get_input_port(1))
    b.Connect(ff.get_output_port(0), force.get_input_port(2))
    mux = b.AddNamedSystem("actuation_mux", Multiplexer([1, 3]))
    b.Connect(force.get_output_port(0), mux.get_input_port(0))
    b.Connect(applied, mux.get_input_port(1))
    order = np.zeros((plant.num_actuators(), 4))
    order[ix.u_vertical, 0] = 1.0
    for k in range(3):
        order[ix.u_revolute[k], 1 + k] = 1.0
    perm = b.AddNamedSystem("actuation_order", MatrixGain(order))
    b.Connect(mux.get_output_port(0), perm.get_input_port(0))
    b.Connect(perm.get_output_port(0), plant.get_actuation_input_port())
