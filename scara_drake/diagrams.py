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
What to build is one :class:`scara_drake.loop_config.LoopConfig` (``build_closed_loop(config)``;
the keyword form builds it for you); the outer loop's blocks live in
:mod:`scara_drake.outer_loops`, the hardware stages shared with the vertical stage's loop in
:mod:`scara_drake.systems.stages`. Users build other diagrams from the same blocks (see
``scripts/custom_controller.py``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
from pydrake.geometry import MeshcatVisualizer
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    Demultiplexer,
    MatrixGain,
    Multiplexer,
    VectorLogSink,
)

from . import dynamics
from .arm import Arm
from .arm_loop import ArmClosedLoop, build_arm_loop
from .constants import VERTICAL_M_PER_COUNT
from .gains import DecentralizedGains, OuterLoopGains
from .loop_config import OUTER_LOOPS, ClosedLoopOptions, LoopConfig, resolve_gains
from .lti.hold import sampled_plant
from .lti.model import LinearModel
from .outer_loops import (
    FUSED_RTOL,
    OUTER_LOOP_INPUTS,
    FusedOuterLoop,
    OuterLoopPorts,
    _loop_radius,
    add_fused_outer_loop,
    check_gains_stable,
    fused_outer_loop,
    make_outer_loop,
    wire_outer_loop,
)
from .parameters import REVOLUTE_JOINTS, ScaraParameters
from .systems.actuators import DEFAULT_MOTOR, make_dc_motor, make_torque_to_voltage
from .systems.decoupler import make_decoupler
from .systems.flexible import FlexibleModel, default_flexible_model, make_flexible
from .systems.friction import (
    check_rk2_stable,
    make_friction_compensation,
    make_joint_friction,
)
from .systems.hardware import make_delay
from .systems.inner_loops import (
    inner_loop_output,
    law_options,
    make_inner_loop,
    observer_input,
    pair_refusal,
)
from .systems.pd import make_integrator_gate
from .systems.planner import PLANNER_OUTPUTS, make_reference_source
from .systems.plant import add_scara, fixed_step_s, make_plant, scara_indices
from .systems.stages import add_axis_sample, add_encoder, add_held_dac, add_logger
from .systems.stiffness import make_joint_stiffness
from .systems.velocity import initialize_differentiator, initialize_observer
from .systems.vertical import initialize_vertical_pd, make_vertical_pd
from .trajectory import motion_end, resolve_motion

__all__ = ["FUSED_RTOL", "OUTER_LOOPS", "OUTER_LOOP_INPUTS", "ClosedLoop", "ClosedLoopOptions",
           "FusedOuterLoop", "LoopConfig", "OuterLoopPorts", "build_closed_loop",
           "fused_outer_loop", "make_outer_loop", "resolve_gains", "wire_outer_loop"]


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
    config: LoopConfig | None = None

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
        observer would otherwise see a jump from q = 0 and kick the loop. Set here: the
        plant, the fused outer loop and the blocks named ``differentiator`` and
        ``observer`` (a wiring function's too); a wiring function's other states keep zero.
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
        if self.has_subsystem("differentiator"):
            initialize_differentiator(self.subsystem("differentiator"), context, q_meas)
        if self.has_subsystem("observer"):
            initialize_observer(self.subsystem("observer"), context, q_meas)
        if self.has_subsystem("vertical_pd"):
            # at rest before t = 0 the held force carries the stage's weight (eq. 7.1), so
            # the first reading Tc before actuation is the start, not a free fall g Tc^2/2
            weight = float(self.plant.CalcGravityGeneralizedForces(plant_ctx)[ix.v_vertical])
            self.subsystem("vertical_zoh").GetMyMutableContextFromRoot(context) \
                .SetDiscreteState([-weight])
            z = self.options.vertical_position_m
            if self.options.quantize:
                z = math.floor(z / VERTICAL_M_PER_COUNT + 0.5) * VERTICAL_M_PER_COUNT
            initialize_vertical_pd(self.subsystem("vertical_pd"), context, z)

    def quantize(self, q) -> np.ndarray:
        """What the encoders report for joint angles q: the nearest count, half counts up
        (identity without quantisation)."""
        q = np.asarray(q, dtype=float)
        if not self.options.quantize:
            return q
        step = 2 * math.pi / self.options.encoder_counts_per_rev
        return np.floor(q / step + 0.5) * step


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
class _Loop:
    """A :class:`LoopConfig` with what it leaves open resolved (the motion object, the
    parameters, the gains) and the visualiser: what every stage reads."""

    config: LoopConfig
    motion: Any
    plant_params: ScaraParameters
    model_params: ScaraParameters
    gains: Any
    meshcat: Any = None

    @property
    def period(self) -> float:
        return self.config.period

    @property
    def custom(self) -> bool:
        return callable(self.config.outer_loop)

    @property
    def name(self) -> str:
        o = self.config.outer_loop
        return getattr(o, "__name__", "custom") if callable(o) else o

    @property
    def decentralized(self) -> bool:
        return self.config.outer_loop == "decentralized"

    @property
    def plain_inner(self) -> bool:
        """Today's decoupler (eq. 3.1) on ideal actuators."""
        return self.config.inner.law == "computed_torque" and \
            self.config.actuators.kind == "ideal"

    @property
    def motor(self):
        m = self.config.actuators.motor
        return DEFAULT_MOTOR if m is None else m

    @property
    def stacked_decoupler(self) -> bool:
        """The fused loop feeds a Drake decoupler on the measured state [q_fb; qd_fb] as
        one port (``make_decoupler(stacked_state=True)``): one Multiplexer less per step."""
        c = self.config
        return (c.fused and not self.custom and not self.decentralized and self.plain_inner
                and c.inner.backend == "drake" and not c.inner.inertia_only
                and c.inner.state == "measured")


def build_closed_loop(config: LoopConfig | None = None, /, *, meshcat: Any = None,
                      **keywords: Any) -> ClosedLoop | ArmClosedLoop:
    """Build the closed loop that ``config`` describes (Figs. 3.1, 4.1, 5.2).

    config: a :class:`LoopConfig` (outer loop, motion, gains, inner law, actuators,
        hardware, flexible modes, vertical axis, parameters, fused; its fields' docs say
        each, :func:`scara_drake.loop_config.config_fields` lists them).
    meshcat: a ``pydrake.geometry.Meshcat`` to visualise the arm in (adds a
        ``MeshcatVisualizer`` named ``visualizer``; record with its StartRecording).
    keywords: instead of ``config``, the keyword form
        ``build_closed_loop(outer_loop=..., motion=..., plant_params=, model_params=,
        gains=, fused=, inner_loop=, inner_options=, actuators=, motor=, **options)``
        with ``options`` the :class:`ClosedLoopOptions` fields: it builds the LoopConfig
        (:meth:`LoopConfig.from_keywords`) and gives the same loop bit for bit.

    outer_loop "pd" (Fig. 3.1 with eq. 5.2), "pd_lowpass", "observer_corrector" (Fig. 4.1)
    or "decentralized" (App. J: no decoupler, per-joint PD of Table J.1) -- or your own
    wiring function ``f(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref) ->
    OuterLoopPorts`` whose ``command`` is the decoupler input u [rad/s^2] (the signature of
    :func:`wire_outer_loop` minus its structure arguments). ``fused``: the (LTI) outer loop
    compiled into one LinearSystem named ``outer_loop``. Inner laws: a name of
    :data:`scara_drake.systems.inner_loops.INNER_LOOPS` built from the gains at equal
    bandwidth; DC motors (section 3.3) make the DAC carry volts, torque-output laws drive
    them through the motors' static inverse.

    Subsystems are named planner, pd, decoupler, differentiator, lowpass, observer,
    corrector, dac, zoh, flexible, delay, quantizer, plant (those the structure uses).

    A config whose ``plant_params`` / ``model_params`` is an :class:`~scara_drake.arm.Arm`
    (any arm from a URDF/SDF file, issue 23) builds :mod:`scara_drake.arm_loop`'s loop and
    returns an :class:`~scara_drake.arm_loop.ArmClosedLoop`.
    """
    if config is None:
        for name in ("outer_loop", "motion"):
            if name not in keywords:
                raise ValueError(f"build_closed_loop needs a LoopConfig or {name}=")
        config = LoopConfig.from_keywords(**keywords)
    elif keywords:
        raise ValueError(f"give a LoopConfig or keywords, not both: got {sorted(keywords)}")
    elif not isinstance(config, LoopConfig):
        raise ValueError(f"config must be a LoopConfig, got {type(config).__name__}")
    if isinstance(config.plant_params, Arm) or isinstance(config.model_params, Arm):
        if meshcat is not None:
            raise ValueError("meshcat: an Arm's loop has no visualiser")
        return build_arm_loop(config)          # any arm from a file (issue 23)
    loop = _resolve(config, meshcat)
    b = DiagramBuilder()
    sig = _Signals(b)                        # every named signal of the figure
    plant = _add_plant(b, loop)
    _add_references(b, loop, sig)
    tau_cmd_input = _add_actuation(b, loop, plant, sig)
    _add_measurement(b, loop, plant, sig)
    outer, fused_model = _add_outer_loop(b, loop, sig)
    _add_inner_loop(b, loop, sig, outer, tau_cmd_input)
    logger, slices = _add_logging(b, loop, sig, outer)
    diagram = b.Build()
    diagram.set_name(f"closed_loop_{loop.name}")
    return ClosedLoop(diagram=diagram, outer_loop=loop.name, motion=loop.motion, plant=plant,
                      plant_params=loop.plant_params, model_params=loop.model_params,
                      gains=loop.gains, options=config.options, logger=logger,
                      signal_slices=slices, fused=fused_model, config=config)


def _resolve(config: LoopConfig, meshcat: Any) -> _Loop:
    """What the config leaves open, checked before anything is built: the motion (from
    rest, inside the joint range), the parameters and the gains."""
    motion = resolve_motion(config.motion, time_grid=config.period)   # its grid: checked
    plant_params = ScaraParameters.nominal() if config.plant_params is None \
        else config.plant_params
    model_params = plant_params if config.model_params is None else config.model_params
    gains = config.gains if callable(config.outer_loop) else \
        resolve_gains(config.outer_loop, config.gains)
    q0, qd0, _ = (np.asarray(x, dtype=float) for x in motion.evaluate(0.0))
    if np.any(np.abs(qd0) > 1e-9):
        raise ValueError(f"the motion must start at rest at t = 0 (the loop starts from rest), "
                         f"got qd_ref(0) = {qd0.tolist()} rad/s")
    refusal = pair_refusal(config.inner.law, config.outer_loop, config.inner.options)
    if refusal is not None:
        raise ValueError(refusal)
    v = config.vertical
    if v.mode == "controlled" and not 0.0 <= v.position_m <= plant_params.z_stroke:
        raise ValueError(f"vertical_position_m must lie in the 0..{plant_params.z_stroke} m "
                         f"stroke, got {v.position_m!r}")
    if np.any(np.abs(q0) >= plant_params.q_limit):    # at a stopper: the run's first stop
        raise ValueError(f"motion starts at or beyond the +/-"
                         f"{math.degrees(plant_params.q_limit):.0f} deg stoppers (a run stops "
                         f"there): q_start = {q0.tolist()}")
    if not callable(config.outer_loop) and config.outer_loop != "decentralized" \
            and config.inner.law == "computed_torque":
        # the outer loop on the double integrator the decoupler leaves (a perfect model)
        check_gains_stable(config.outer_loop, gains, period=config.period,
                           delay_s=config.hardware.delay_s)
    if config.outer_loop == "decentralized":
        o = config.options
        k_ctrl = np.asarray(o.ktau2dac_controller, dtype=float)
        k_amp = k_ctrl if o.ktau2dac_amplifier is None else np.asarray(o.ktau2dac_amplifier,
                                                                       dtype=float)
        _check_decentralized_stable(gains, motion, plant_params, period=config.period,
                                    delay_s=config.hardware.delay_s, dac_gain=k_ctrl / k_amp)
    return _Loop(config=config, motion=motion, plant_params=plant_params,
                 model_params=model_params, gains=gains, meshcat=meshcat)


#: Configurations along a decentralized loop's motion at which its frozen rigid loop is
#: checked (the motion's start, its end and evenly spaced times between).
DECENTRALIZED_CHECK_POINTS = 9


@lru_cache(maxsize=32)
def _decentralized_controller(gains: DecentralizedGains, period: float) -> LinearModel:
    c = fused_outer_loop("decentralized", gains, period=period)
    o, i = c.outputs.index("command"), c.inputs.index("q")
    return c.model.select(outputs=slice(3 * o, 3 * o + 3), inputs=slice(3 * i, 3 * i + 3))


@lru_cache(maxsize=32)
def _unit_sampled_arm(period: float, delay_s: float) -> LinearModel:
    """1/s^2 per joint (unit input gain) behind the hold and the delay: states [q, qd,
    u_prev] (:func:`~scara_drake.lti.hold.sampled_plant`'s layout)."""
    zero, eye = np.zeros((3, 3)), np.eye(3)
    return sampled_plant(LinearModel(np.block([[zero, eye], [zero, zero]]),
                                     np.vstack([zero, eye]), np.hstack([eye, zero]), zero),
                         period, delay_s)


def _check_decentralized_stable(gains: Any, motion: Any, plant_params: ScaraParameters, *,
                                period: float, delay_s: float, dac_gain: np.ndarray) -> None:
    """ValueError if App. J's decentralised PD (torque units, no decoupler) is unstable on
    the rigid arm M(q)^-1 diag(dac_gain) / s^2 behind the hold and the delay (dac_gain:
    the amplifier's torque per commanded torque, Ktau2dac_controller / _amplifier), frozen
    at any of :data:`DECENTRALIZED_CHECK_POINTS` configurations along the motion (its
    coupled MIMO loop, eq. 2.3 at rest). A frozen-configuration check: necessary for a
    stable run, not sufficient (the flexible modes and the motion's own dynamics are the
    run's to show). The hold and the delay commute with the static input gain B0 =
    M(q)^-1 diag(dac_gain): the unit plant is sampled once and its input columns scaled."""
    try:
        C = _decentralized_controller(gains, float(period))
    except TypeError:                        # unhashable gains
        C = _decentralized_controller.__wrapped__(gains, float(period))
    U = _unit_sampled_arm(float(period), float(delay_s))
    t_end = motion_end(motion)
    qs = np.asarray(motion.evaluate(np.linspace(0.0, t_end, DECENTRALIZED_CHECK_POINTS))[0],
                    dtype=float).reshape(-1, 3)
    a, k = plant_params.bps(), np.asarray(dac_gain, dtype=float)
    for q in qs:
        b0 = np.linalg.inv(dynamics.mass_matrix(q, a)) * k[None, :]
        A, B = U.A.copy(), U.B.copy()
        if U.n_states > 6:                   # [q, qd, u_prev]: u_prev acts through G1
            A[:6, 6:] = U.A[:6, 6:] @ b0
        B[:6] = U.B[:6] @ b0
        P = LinearModel(A, B, U.C, U.D, dt=U.dt)
        r, vec = _loop_radius(P, C)
        if r >= 1.0:
            x = np.abs(vec[:6])
            j = int(np.argmax(x[:3] + x[3:6]))
            lp = "" if gains.lowpass_hz is None else \
                f", lowpass_hz = {tuple(float(f) for f in gains.lowpass_hz)}"
            raise ValueError(
                f"unstable gains: outer_loop='decentralized' with kp = "
                f"{tuple(round(float(v), 6) for v in gains.kp)} N m/rad, kd = "
                f"{tuple(round(float(v), 6) for v in gains.kd)} N m s/rad{lp} at "
                f"{1.0 / period:g} Hz (delay {delay_s * 1e3:g} ms): the loop on the rigid arm "
                f"(M(q)^-1 diag(Ktau2dac_controller / _amplifier) = diag("
                f"{', '.join(f'{v:.4g}' for v in k)}) / s^2 behind the hold and the delay) "
                f"at q = {np.round(np.degrees(q), 2).tolist()} deg on the motion has a pole "
                f"at |z| = {r:.6g} >= 1, mostly the {REVOLUTE_JOINTS[j]}'s; lower the gains")


def _add_plant(b: DiagramBuilder, loop: _Loop) -> MultibodyPlant:
    """The SCARA as a MultibodyPlant named ``plant`` (section 2.2; vertical axis clamped or
    free). No SceneGraph unless a visualiser looks at the geometry (fewer contexts)."""
    vertical = "clamped" if loop.config.vertical.mode == "clamped" else "free"
    if loop.meshcat is None:
        return b.AddSystem(make_plant(loop.plant_params, vertical=vertical))
    plant, scene_graph = add_scara(b, loop.plant_params, vertical=vertical)
    viz = MeshcatVisualizer.AddToBuilder(b, scene_graph, loop.meshcat)
    viz.set_name("visualizer")
    return plant


def _add_references(b: DiagramBuilder, loop: _Loop, sig: dict[str, OutputPort]) -> None:
    """The ``planner``: [q_ref; qd_ref; qdd_ref] of the motion (sections 3.1, 6.3), split
    into its parts where a stage asks for them (:class:`_Signals`)."""
    planner = b.AddSystem(make_reference_source(loop.motion, sample_period=loop.period))
    sig["reference"] = planner.get_output_port(0)


def _add_actuation(b: DiagramBuilder, loop: _Loop, plant: MultibodyPlant,
                   sig: dict[str, OutputPort]):
    """``dac`` -> ``zoh`` -> plant: the torque switches at the actuation instants (eq. 2.8,
    section 5.2). The exported ``tau_disturbance`` input is the external torque tau_v of eq.
    3.5 (the plant's applied generalized force on the 3-DOF arm, else added to the motors').
    Returns the DAC's ``tau_cmd`` input port."""
    hw, ideal = loop.config.hardware, loop.config.actuators.kind == "ideal"
    k_ctrl, k_amp = (hw.ktau2dac_controller, hw.ktau2dac_amplifier) if ideal \
        else (loop.motor.counts_per_volt, None)                  # dc_motor: volts
    dac, zoh = add_held_dac(b, k_ctrl, k_amp, size=3, period=loop.period, quantize=hw.dac,
                            saturate=hw.dac)
    sig["dac_counts"] = dac.GetOutputPort("counts")
    sig["tau_applied"] = zoh.get_output_port()
    if not ideal:
        _add_motors(b, loop, plant, sig)
    if loop.config.vertical.mode == "clamped":
        b.Connect(sig["tau_applied"], plant.get_actuation_input_port())
        b.ExportInput(_add_joint_friction(b, loop, plant), "tau_disturbance")
    else:
        _add_joint_friction(b, loop, plant)
        dist = b.AddNamedSystem("disturbance", Adder(2, 3))
        b.Connect(sig["tau_applied"], dist.get_input_port(0))
        b.ExportInput(dist.get_input_port(1), "tau_disturbance")
        _add_vertical_controller(b, plant, dist.get_output_port(0), loop, sig)
    return dac.GetInputPort("tau_cmd")


def _add_joint_friction(b: DiagramBuilder, loop: _Loop, plant: MultibodyPlant):
    """The arm's ``joint_friction`` (section 8.2, :mod:`scara_drake.systems.friction`) and
    the wires' ``joint_stiffness`` (section 2.1, :mod:`scara_drake.systems.stiffness`),
    fed by the plant's state into its applied generalized force, beside the disturbance
    (``joint_loads_sum``). Returns the port the disturbance drives (the plant's own
    input without friction and wires)."""
    applied = plant.get_applied_generalized_force_input_port()
    loads = _joint_loads(b, loop, plant)
    if not loads:
        return applied
    clamped = loop.config.vertical.mode == "clamped"   # else the disturbance enters the
    if len(loads) == 1 and not clamped:                # actuation
        b.Connect(loads[0], applied)
        return None
    total = b.AddNamedSystem("joint_loads_sum",
                             Adder(len(loads) + int(clamped), plant.num_velocities()))
    for k, port in enumerate(loads):
        b.Connect(port, total.get_input_port(k))
    b.Connect(total.get_output_port(0), applied)
    return total.get_input_port(len(loads)) if clamped else None


def _joint_loads(b: DiagramBuilder, loop: _Loop, plant: MultibodyPlant) -> list[OutputPort]:
    """The outputs of ``joint_friction`` and ``joint_stiffness`` (those configured), each
    fed by the plant's state; the wires' neutral defaults to the motion's start."""
    ix, cfg, out = scara_indices(plant), loop.config, []
    if cfg.joint_friction is not None:
        check_rk2_stable(cfg.joint_friction, loop.plant_params.bps(), fixed_step_s(loop.period))
        fr = b.AddSystem(make_joint_friction(cfg.joint_friction,
                                             n_positions=plant.num_positions(),
                                             n_velocities=plant.num_velocities(),
                                             v_index=ix.v_revolute, period=loop.period))
        b.Connect(plant.get_state_output_port(), fr.GetInputPort("state"))
        out.append(fr.GetOutputPort("tau"))
    if cfg.joint_stiffness is not None:
        q0 = None if cfg.joint_stiffness.neutral is not None else \
            np.asarray(loop.motion.evaluate(0.0)[0], dtype=float)
        w = b.AddSystem(make_joint_stiffness(cfg.joint_stiffness, neutral=q0,
                                             n_positions=plant.num_positions(),
                                             n_velocities=plant.num_velocities(),
                                             q_index=ix.q_revolute, v_index=ix.v_revolute))
        b.Connect(plant.get_state_output_port(), w.get_input_port(0))
        out.append(w.get_output_port(0))
    return out


def _compensated(b: DiagramBuilder, loop: _Loop, sig: dict[str, OutputPort]) -> OutputPort:
    """The command with the decoupler's ``friction_compensation`` (on the reference
    velocity, :func:`scara_drake.systems.friction.make_friction_compensation`)."""
    if loop.config.decoupler_friction is None:
        return sig["tau_cmd"]
    comp = b.AddSystem(make_friction_compensation(loop.config.decoupler_friction))
    b.Connect(sig["tau_cmd"], comp.GetInputPort("tau"))
    b.Connect(sig["qd_ref"], comp.GetInputPort("qd_ref"))
    return comp.GetOutputPort("tau_compensated")


def _add_motors(b: DiagramBuilder, loop: _Loop, plant: MultibodyPlant,
                sig: dict[str, OutputPort]) -> None:
    """Section 3.3: DC motors between the held voltage and the arm; their torque becomes
    the applied torque, their current a signal."""
    ix = scara_indices(plant)
    nq, nv = plant.num_positions(), plant.num_velocities()
    motors = b.AddSystem(make_dc_motor(loop.motor))
    b.Connect(sig["tau_applied"], motors.GetInputPort("voltage"))
    pick_v = np.zeros((3, nq + nv))
    for k in range(3):
        pick_v[k, nq + ix.v_revolute[k]] = 1.0
    vel = b.AddNamedSystem("motor_velocity", MatrixGain(pick_v))
    b.Connect(plant.get_state_output_port(), vel.get_input_port(0))
    b.Connect(vel.get_output_port(0), motors.GetInputPort("qd"))
    sig["tau_applied"] = motors.GetOutputPort("tau")
    sig["current"] = motors.GetOutputPort("current")


def _add_measurement(b: DiagramBuilder, loop: _Loop, plant: MultibodyPlant,
                     sig: dict[str, OutputPort]) -> None:
    """What the controller reads: ``flexible`` modes (section 2.4) driven by the held torque,
    the ``delay`` (Tc before actuation, App. M) and the encoders' ``quantizer`` (2.1)."""
    cfg, hw = loop.config, loop.config.hardware
    fmodel = None
    if cfg.flexible:
        fmodel = cfg.flexible if isinstance(cfg.flexible, FlexibleModel) \
            else default_flexible_model(loop.plant_params)
    has_flex = fmodel is not None and not fmodel.is_empty
    delay = b.AddSystem(make_delay(plant, delay_s=hw.delay_s, period=loop.period,
                                   flexible=has_flex))
    b.Connect(plant.get_state_output_port(), delay.GetInputPort("state"))
    if delay.HasInputPort("acceleration"):
        b.Connect(plant.get_generalized_acceleration_output_port(),
                  delay.GetInputPort("acceleration"))
    if has_flex:
        flex = b.AddSystem(make_flexible(fmodel, loop.period, delay_s=hw.delay_s))
        b.Connect(sig["tau_applied"], flex.get_input_port(0))
        b.Connect(flex.get_output_port(0), delay.GetInputPort("q_flex"))
    sig["q_true"] = delay.GetOutputPort("q_true")
    sig["qd_true"] = delay.GetOutputPort("qd_true")
    sig["q"] = delay.GetOutputPort("q_link")
    if hw.quantize:
        sig["q"] = add_encoder(b, sig["q"], 2 * math.pi / hw.encoder_counts_per_rev, 3)


def _add_outer_loop(b: DiagramBuilder, loop: _Loop, sig: dict[str, OutputPort]
                    ) -> tuple[OuterLoopPorts, FusedOuterLoop | None]:
    """The outer loop of ch. 4 on the measured angle: named blocks, the fused fast path or
    the user's wiring function; with a static integrator its ``integrator_gate``."""
    T, outer_loop = loop.period, loop.config.outer_loop
    if loop.custom:
        refs = {n: sig[n] for n in PLANNER_OUTPUTS}
        ports = outer_loop(b, gains=loop.gains, period=T, q_meas=sig["q"], **refs)
        if not isinstance(ports, OuterLoopPorts):
            raise ValueError("a custom outer_loop must return OuterLoopPorts, got "
                             f"{type(ports).__name__}")
        return ports, None
    gated = None
    if not loop.decentralized and np.any(np.array(loop.gains.ki) > 0):
        gate = b.AddSystem(make_integrator_gate(loop.motion, T))
        b.Connect(sig["q_ref"], gate.GetInputPort("q_ref"))
        b.Connect(sig["q"], gate.GetInputPort("q"))
        gated = gate.GetOutputPort("error_gated")
    if loop.config.fused:
        fused = fused_outer_loop(outer_loop, loop.gains, period=T)
        if gated is not None:
            sig["error_gated"] = gated
        return add_fused_outer_loop(b, fused, sig, outer_loop,
                                    stacked_state=loop.stacked_decoupler), fused
    refs = {n: sig[n] for n in PLANNER_OUTPUTS}
    return wire_outer_loop(b, outer_loop=outer_loop, gains=loop.gains, period=T,
                           q_meas=sig["q"], error_gated=gated,
                           observer_input=observer_input(loop.config.inner.law),
                           **refs), None


def _add_inner_loop(b: DiagramBuilder, loop: _Loop, sig: dict[str, OutputPort],
                    outer: OuterLoopPorts, tau_cmd_input) -> None:
    """The ``decoupler`` (eq. 3.1) from the outer loop's command to the DAC; its state is
    the measured (eq. 3.1) or the reference one (Kostic, 8.2). Decentralised control (App.
    J) has none: the PD's torque goes to the DAC."""
    inner = loop.config.inner
    if loop.decentralized:
        sig["tau_cmd"] = outer.command
        sig["tau_cmd"] = _compensated(b, loop, sig)
        b.Connect(sig["tau_cmd"], tau_cmd_input)
        return
    if loop.plain_inner:                     # stacked: the fused loop's [q_fb; qd_fb]
        dec = b.AddSystem(make_decoupler(loop.model_params, backend=inner.backend,
                                         inertia_only=inner.inertia_only,
                                         stacked_state=loop.stacked_decoupler))
    else:
        opts = law_options(inner.law, loop.config.outer_loop, inner.options)
        dec = b.AddSystem(make_inner_loop(inner.law, loop.model_params, gains=loop.gains,
                                          period=loop.period, **opts))
        if inner.state == "reference" and dec.HasInputPort("q_ref"):
            raise ValueError(f"inner_loop={inner.law!r} closes its own feedback on q: "
                             "it needs decoupler_state='measured'")
    state = (sig["q_ref"], sig["qd_ref"]) if inner.state == "reference" \
        else (outer.q_fb, outer.qd_fb)
    sources = dict(sig, q=state[0], qd=state[1], u=outer.command, state=outer.state,
                   qd_raw=outer.signals.get("qd_raw"))
    for k in range(dec.num_input_ports()):
        port = dec.get_input_port(k)
        if sources.get(port.get_name()) is None:    # e.g. "state" of a split outer loop
            fb = {"q": "q_fb", "qd": "qd_fb"}.get(port.get_name())
            custom = loop.config.outer_loop
            if fb is not None and inner.state == "measured" and callable(custom):
                name = getattr(custom, "__name__", None) or type(custom).__name__
                raise ValueError(
                    f"outer loop {name!r} gives no {fb} (None in its OuterLoopPorts), which "
                    f"inner_loop={inner.law!r} on the measured state reads as its "
                    f"{port.get_name()!r}: return it, or build with "
                    "decoupler_state='reference' (the planner's state)")
            raise ValueError(f"inner_loop={inner.law!r} has an input "
                             f"{port.get_name()!r} that no stage provides")
        b.Connect(sources[port.get_name()], port)
    if outer.observer_u is not None:        # the loop the law leaves (docs/controllers.md)
        b.Connect(dec.GetOutputPort("qdd_model"), outer.observer_u)
    sig["u"] = outer.command
    sig["tau_cmd"] = dec.GetOutputPort(inner_loop_output(dec))
    if dec.HasOutputPort("bps_estimate"):
        sig["bps_estimate"] = dec.GetOutputPort("bps_estimate")
    if loop.config.actuators.kind == "dc_motor" and inner_loop_output(dec) == "tau":
        # torque-output laws drive the motors through their static inverse
        inv = b.AddSystem(make_torque_to_voltage(loop.motor))
        b.Connect(sig["tau_cmd"], inv.GetInputPort("tau"))
        b.Connect(state[1], inv.GetInputPort("qd"))
        sig["tau_cmd"] = inv.GetOutputPort("voltage")
    sig["tau_cmd"] = _compensated(b, loop, sig)
    b.Connect(sig["tau_cmd"], tau_cmd_input)


#: Signals :func:`scara_drake.simulate` reads from the logger (besides the outer loop's
#: velocity signals qd_*). The references are not logged: simulate() evaluates the motion
#: at the samples.
_LOGGED = ("z", "vertical_dac_counts", "u", "q_true", "qd_true", "q", "tau_cmd",
           "dac_counts", "bps_estimate", "current")


def _add_logging(b: DiagramBuilder, loop: _Loop, sig: dict[str, OutputPort],
                 outer: OuterLoopPorts) -> tuple[VectorLogSink | None, dict[str, slice]]:
    """One Multiplexer ``log_signals`` and one VectorLogSink ``log`` at the servo rate for
    every logged signal (:func:`scara_drake.systems.stages.add_logger`): the velocity
    signals of Fig. 4.2 (the observer's position estimates stay unnamed) and
    :data:`_LOGGED`. The fused loop's whole output is one input, its rows named by
    ``output_rows`` (the rows block mode does not log, e.g. q_observed, are recorded but not
    returned), so both modes give the same signals under the same names (their values equal
    to round-off, :data:`FUSED_RTOL`). Returns (logger, {name: rows})."""
    if not loop.config.log:
        return None, {}
    ports: dict[str, OutputPort] = {}
    fused_rows = {}
    if outer.outputs is not None:            # the fused loop's whole output, one input
        ports["outer_loop"] = outer.outputs
        fused_rows = {n: r for n, r in outer.output_rows.items()
                      if n == "u" or n.startswith("qd_")}
    ports.update({n: p for n, p in outer.signals.items() if n.startswith("qd_")})
    ports.update({n: sig[n] for n in _LOGGED if n in sig and n not in fused_rows})
    logger, slices = add_logger(b, ports, loop.period)
    if slices.pop("outer_loop", None) is not None:   # its rows come first
        slices.update(fused_rows)
    return logger, slices


class _Hold:
    """The vertical axis's reference while the arm moves: hold still (zd_ref = 0)."""

    duration = 0.0

    @staticmethod
    def evaluate(t):
        z = np.zeros(np.shape(t))
        return z, z, z


def _add_vertical_controller(b: DiagramBuilder, plant: MultibodyPlant, applied: OutputPort,
                             loop: _Loop, sig: dict[str, OutputPort]) -> None:
    """The vertical axis held at ``vertical.position_m`` by the stage's own loop of ch. 7:
    the encoder read Tc before actuation (``vertical_delay``) and quantised to 0.444 um
    (``vertical_quantizer``), Table N.1's PD with gravity compensation by the model's
    moved mass (``vertical_pd``, App. N), its force [N = DAC counts, section 7.1] through
    ``vertical_dac`` -> ``vertical_zoh``; ``sig["z"]`` is the carriage position [m],
    ``sig["vertical_dac_counts"]`` the DAC's command (the limit-cycle rule's)."""
    cfg, v = loop.config, loop.config.vertical
    ix = scara_indices(plant)
    g = float(np.linalg.norm(plant.gravity_field().gravity_vector()))
    meas = add_axis_sample(b, plant, q_index=ix.q_vertical, v_index=ix.v_vertical,
                           delay_s=cfg.hardware.delay_s, period=loop.period,
                           prefix="vertical_")
    sig["z"] = meas["z_true"]
    z = meas["z_measured"]
    if cfg.hardware.quantize:
        z = add_encoder(b, z, VERTICAL_M_PER_COUNT, 1, name="vertical_quantizer")
    pd = b.AddSystem(make_vertical_pd(v.gains, period=loop.period, gravity=g,
                                      model_mass_kg=loop.model_params.vertical_mass,
                                      reference=_Hold(), name="vertical_pd"))
    z_ref = b.AddNamedSystem("vertical_reference", ConstantVectorSource([v.position_m]))
    rest = b.AddNamedSystem("vertical_rest", ConstantVectorSource([0.0]))
    b.Connect(z, pd.GetInputPort("z"))
    b.Connect(z_ref.get_output_port(0), pd.GetInputPort("z_ref"))
    b.Connect(rest.get_output_port(0), pd.GetInputPort("zd_ref"))
    b.Connect(rest.get_output_port(0), pd.GetInputPort("zdd_ref"))
    dac, zoh = add_held_dac(b, (1.0,), size=1, period=loop.period, quantize=cfg.hardware.dac,
                            saturate=cfg.hardware.dac, prefix="vertical_")
    b.Connect(pd.GetOutputPort("force"), dac.GetInputPort("tau_cmd"))
    sig["vertical_dac_counts"] = dac.GetOutputPort("counts")
    mux = b.AddNamedSystem("actuation_mux", Multiplexer([1, 3]))
    b.Connect(zoh.get_output_port(), mux.get_input_port(0))
    b.Connect(applied, mux.get_input_port(1))
    order = np.zeros((plant.num_actuators(), 4))
    order[ix.u_vertical, 0] = 1.0
    for k in range(3):
        order[ix.u_revolute[k], 1 + k] = 1.0
    perm = b.AddNamedSystem("actuation_order", MatrixGain(order))
    b.Connect(mux.get_output_port(0), perm.get_input_port(0))
    b.Connect(perm.get_output_port(0), plant.get_actuation_input_port())
