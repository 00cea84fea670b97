"""The closed loop of Figs. 3.1 / 5.2 for any serial arm read from a file (issue 23).

:func:`scara_drake.diagrams.build_closed_loop` builds this loop when the
:class:`~scara_drake.loop_config.LoopConfig`'s ``plant_params`` (or ``model_params``) is an
:class:`~scara_drake.arm.Arm`::

    planner -> outer loop -> decoupler -> dac -> zoh -> plant -> delay -> quantizer
                  ^                                                        |
                  +--------------------------------------------------------+

* ``plant``: a continuous ``MultibodyPlant`` parsed from the arm's own file (Drake's
  ``Parser``, the checks of :func:`scara_drake.arm.load_arm`); the plant arm's inertial
  parameters (perturbed, with a payload) are set in the run's context; joints the arm does
  not use are locked at their default positions; the torques enter as generalized forces
  on every joint (a file that declares actuators on some joints only warns,
  :func:`unactuated_joints`); the file's joint damping acts in it;
* ``decoupler``: eq. 3.1 on the model arm plus its file's joint damping (``model_params``,
  default the plant arm: a perfect model),
  :func:`scara_drake.systems.arm_blocks.make_arm_decoupler`;
* the outer loop (``LoopConfig.outer_loop``), the SCARA's blocks sized to n joints:
  "pd": ``pd``, eq. 5.2 with the backward-difference velocity in one LinearSystem;
  "pd_lowpass": ``differentiator`` (eq. 5.1) -> ``lowpass`` (Tustin, eqs. 5.4-5.7) ->
  ``pd``; "observer_corrector": ``differentiator``, ``observer`` (eq. 4.8, driven by the
  pd's u) and ``corrector`` (eqs. 4.11-4.15), whose substitute q_s, qd_s feed ``pd`` and the
  decoupler (:func:`scara_drake.systems.arm_outer_loops.wire_arm_outer_loop`). The logger
  records their signals as the SCARA's loop does (qd_lowpass; q_observed, qd_observed,
  q_substitute, qd_substitute). "decentralized" (App. J) is refused: without the decoupler
  an arm's M(q) and gravity are left uncompensated. Gains
  :class:`~scara_drake.systems.arm_blocks.ArmGains`, default
  :func:`~scara_drake.systems.arm_outer_loops.default_gains` (the 6 dB rule, the filters at
  fixed multiples of wd);
* hardware: :class:`~scara_drake.systems.arm_blocks.ArmHardware` (the LoopConfig's
  ``hardware`` field holds one; a ``HardwareConfig``, as the keyword form's flat
  ``sample_rate_hz``, ``delay_s``, ... make, becomes the ArmHardware of the fields it sets,
  and the SCARA-only parts are refused by name: ``LoopConfig._check_arm``).

The motion is an :class:`~scara_drake.systems.arm_blocks.ArmMove` of the arm's n joints, or
any reference with ``num_joints``, ``duration``, ``t_end``, ``evaluate`` and
``reference_source`` (an :class:`~scara_drake.identification.ArmExcitation`).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import (
    ConstantVectorSource,
    Demultiplexer,
    MatrixGain,
    Multiplexer,
    VectorLogSink,
)

from .arm import Arm, position_limits
from .arm.loader import load_chain
from .arm.model import _spatial
from .systems.arm_blocks import (
    ArmGains,
    ArmHardware,
    ArmMove,
    make_arm_decoupler,
    make_arm_pd,
)
from .systems.arm_outer_loops import (
    check_gains,
    check_gains_stable,
    check_outer_loop,
    default_gains,
    wire_arm_outer_loop,
)
from .systems.hardware import make_dac, make_quantizer, make_zoh
from .systems.stages import add_logger
from .systems.velocity import initialize_differentiator, initialize_observer

__all__ = ["DAMPING_STEP", "ArmClosedLoop", "UnactuatedJointWarning", "build_arm_loop",
           "check_arm_config", "damping_rate", "unactuated_joints"]


@dataclass
class ArmClosedLoop:
    """A built closed loop of an :class:`Arm`: the Drake ``diagram`` and what a run needs.

    ``logger`` records q_true, qd_true (the plant at the sample), q (the encoders), qd_raw,
    u, tau_cmd, dac_counts and the outer loop's own signals at the servo rate;
    ``signal_slices`` names their rows.
    """

    diagram: Diagram
    plant: MultibodyPlant
    plant_arm: Arm
    model_arm: Arm
    gains: ArmGains
    hardware: ArmHardware
    motion: ArmMove
    error_bound_rad: float
    logger: VectorLogSink
    signal_slices: dict[str, slice] = field(default_factory=dict)
    chain: Any = field(default=None, repr=False)
    config: Any = None
    outer_loop: str = "pd"

    @property
    def period(self) -> float:
        return self.hardware.period

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.plant_arm.joint_names

    @property
    def damping_step_s(self) -> float:
        """The longest fixed RK2 step [s] the plant arm's joint damping allows (+inf
        without damping): :data:`DAMPING_STEP` over its fastest rate (:func:`damping_rate`
        along the motion). Within a step the torque is held and the damping -b v is the
        plant's only stiff term: b / M_jj of a light link (5000 1/s on the PUMA's wrist
        with 0.2 N m s/rad) beyond 2 / h made RK2 at 1 ms blow up, reported as the loop
        diverging (until 2026-12-24), where the real loop tracks."""
        times = np.linspace(0.0, float(self.motion.t_end), 33)
        rate = damping_rate(self.plant_arm, np.atleast_2d(self.motion.evaluate(times)[0]))
        return DAMPING_STEP / rate if rate > 0.0 else float("inf")

    def subsystem(self, name: str):
        return self.diagram.GetSubsystemByName(name)

    def has_subsystem(self, name: str) -> bool:
        return self.diagram.HasSubsystemNamed(name)

    def initial_q(self) -> np.ndarray:
        return np.asarray(self.motion.evaluate(0.0)[0], dtype=float)

    def quantize(self, q: Any) -> np.ndarray:
        """What the encoders report for q: the nearest count, half counts up."""
        q = np.asarray(q, dtype=float)
        if not self.hardware.quantize:
            return q
        step = self.hardware.encoder_steps(self.plant_arm)
        return np.floor(q / step + 0.5) * step

    def create_context(self, *, disturbance_torque: Any = None) -> Context:
        """A context at rest at the motion's start: the plant arm's parameters set, unused
        joints locked, the PD's (differentiator's) memory and the observer's estimate at the
        first reading (the filters at rest, zero); ``disturbance_torque`` (n,)
        [N m] on the ``tau_disturbance`` input."""
        context = self.diagram.CreateDefaultContext()
        n = self.plant_arm.num_joints
        d = np.zeros(n) if disturbance_torque is None else np.asarray(disturbance_torque,
                                                                       dtype=float)
        if d.shape != (n,) or not np.all(np.isfinite(d)):
            raise ValueError(f"disturbance_torque must be {n} finite values [N m], got {d!r}")
        self.diagram.GetInputPort("tau_disturbance").FixValue(context, d)
        self.initialize(context)
        return context

    def initialize(self, context: Context) -> None:
        chain, plant = self.chain, self.plant
        ctx = plant.GetMyMutableContextFromRoot(context)
        zero = _spatial(np.zeros(10))
        for body in chain.bodies:
            body.SetSpatialInertiaInBodyFrame(ctx, zero)
        for body, pi in zip(chain.links, self.plant_arm.standard_parameters, strict=True):
            body.SetSpatialInertiaInBodyFrame(ctx, _spatial(pi))
        q0 = self.initial_q()
        qf = chain.q_default.copy()
        for joint, value in zip(chain.joints, q0, strict=True):
            qf[joint.position_start()] = value
        plant.SetPositions(ctx, qf)
        plant.SetVelocities(ctx, np.zeros(plant.num_velocities()))
        used = {j.index() for j in chain.joints}
        for k in plant.GetJointIndices():
            joint = plant.get_joint(k)
            if joint.num_velocities() > 0 and joint.index() not in used:
                joint.Lock(ctx)
        # At rest before t = 0 the held torque balances gravity and the disturbance: the
        # first reading, Tc before the first actuation (q - Tc v + Tc^2/2 a, App. M), is then
        # q0 and not a fall of a Tc^2 / 2 under a zero initial hold.
        hold = -plant.CalcGravityGeneralizedForces(ctx)[_selection(chain, plant)[1]]
        dist = self.diagram.GetInputPort("tau_disturbance")
        if dist.HasValue(context):
            hold = hold - dist.Eval(context)
        self.subsystem("zoh").GetMyMutableContextFromRoot(context).SetDiscreteState(hold)
        q_meas = self.quantize(q0)
        if self.outer_loop == "pd":
            pd = self.subsystem("pd")
            pd.GetMyMutableContextFromRoot(context).SetDiscreteState(q_meas)
            return
        initialize_differentiator(self.subsystem("differentiator"), context, q_meas)
        if self.has_subsystem("observer"):
            initialize_observer(self.subsystem("observer"), context, q_meas)


#: The largest product of the plant's fixed RK2 step and the fastest rate of the file's
#: joint damping (:attr:`ArmClosedLoop.damping_step_s`): RK2 is stable on a decay below
#: 2 and, as an RK4 reference of 20 steps per period showed on the damped PUMA wrist,
#: accurate at 1.
DAMPING_STEP = 1.0


def damping_rate(arm: Arm, q: np.ndarray) -> float:
    """The fastest decay rate [1/s] of the file's joint damping b alone (the largest
    eigenvalue of M(q)^-1 diag(b)) over the configurations ``q`` (N, n); 0 without
    damping."""
    b = arm.joint_damping
    if not np.any(b > 0.0):
        return 0.0
    rates = [np.linalg.eigvals(np.linalg.solve(M, np.diag(b))).real.max()
             for M in arm.mass_matrix(q)]
    return float(max(rates))


#: What a motion of an arm's loop provides besides an ArmMove (an ArmExcitation does).
_REFERENCE = ("num_joints", "duration", "t_end", "evaluate", "reference_source")


def check_arm_config(config: Any) -> tuple[Arm, Arm]:
    """(plant arm, model arm) of a LoopConfig holding an Arm, every arm-specific field
    checked; ValueError naming the field otherwise."""
    plant, model = config.plant_params, config.model_params
    plant = model if plant is None else plant
    model = plant if model is None else model
    for name, a in (("plant_params", plant), ("model_params", model)):
        if not isinstance(a, Arm):
            raise ValueError(f"{name} must be an Arm like the other one, got "
                             f"{type(a).__name__}")
    if model.chain.path != plant.chain.path or model.joint_names != plant.joint_names:
        raise ValueError(f"model_params must be the same arm as plant_params "
                         f"({plant.chain.path.name}), got {model.chain.path.name}")
    outer = config.outer_loop           # a wiring function is refused by its name
    outer = outer if isinstance(outer, str) or callable(outer) else repr(outer)
    check_outer_loop(outer)
    m = config.motion
    if not (isinstance(m, ArmMove) or all(hasattr(m, a) for a in _REFERENCE)) \
            or m.num_joints != plant.num_joints:
        raise ValueError(f"motion must be an ArmMove of the arm's {plant.num_joints} joints "
                         f"({', '.join(plant.joint_names)}) or another reference of them "
                         f"(an identification.ArmExcitation), got {m!r}")
    if not isinstance(config.hardware, ArmHardware):
        raise ValueError(f"hardware must be an ArmHardware for an Arm, got "
                         f"{type(config.hardware).__name__}")
    if config.gains is not None:
        check_gains(outer, config.gains, plant.num_joints)
        check_gains_stable(outer, config.gains, period=config.hardware.period,
                           delay_s=config.hardware.delay_s, joint_names=plant.joint_names)
    if isinstance(m, ArmMove):
        _check_move_within_limits(plant, m)
    return plant, model


def joint_value_text(arm: Arm, k: int, x: float) -> str:
    """``x`` of joint k in the user's unit: degrees for a revolute joint, metres else."""
    if arm.chain.joints[k].type_name() == "revolute":
        return f"{np.degrees(x):.4g} deg"
    return f"{x:.4g} m"


def _check_move_within_limits(arm: Arm, move: ArmMove) -> None:
    """The move's start and end within the file's position limits, on one included (a
    joint's home is often its limit, as a lift's lower end; the quintic moves monotonically
    between the two; a run stops at the first sample strictly past a limit, so a joint held
    on its limit that sags past it stops there); ValueError naming the joint, the value and
    the limits."""
    for what, q in (("q_start", move.q_start), ("q_end", move.q_end)):
        check_within_limits(arm, f"motion.{what}", q)


def check_within_limits(arm: Arm, what: str, q: Any) -> None:
    """Every joint value of ``q`` (n values [rad; m]) within the file's position limits, on
    one included; ValueError ``what``: the joint, the value and the limits otherwise (the
    refusal of a move by :func:`build_arm_loop`, of a configuration by
    :func:`scara_drake.analysis.arm_loops.arm_open_loop`)."""
    lo, hi = position_limits(arm)
    for k, x in enumerate(q):
        if not lo[k] <= x <= hi[k]:
            raise ValueError(
                f"{what}: joint {arm.joint_names[k]!r} at "
                f"{joint_value_text(arm, k, x)} is beyond the limits of "
                f"{arm.chain.path.name} [{joint_value_text(arm, k, lo[k])}, "
                f"{joint_value_text(arm, k, hi[k])}]")


def _selection(chain: Any, plant: MultibodyPlant) -> tuple[np.ndarray, np.ndarray]:
    """(position indices, velocity indices) of the arm's joints in the plant."""
    return (np.array([j.position_start() for j in chain.joints]),
            np.array([j.velocity_start() for j in chain.joints]))


def _add_measurement(b: DiagramBuilder, plant: MultibodyPlant, chain: Any, hw: ArmHardware,
                     arm: Arm) -> dict[str, OutputPort]:
    """``delay``: the joints read Tc before the actuation, q - Tc v + Tc^2/2 a (App. M);
    ``quantizer`` (section 2.1). Returns q (measured), q_true and qd_true."""
    n, nq, nv = arm.num_joints, plant.num_positions(), plant.num_velocities()
    iq, iv = _selection(chain, plant)
    tc = hw.delay_s
    G = np.zeros((3 * n, nq + 2 * nv))
    for k in range(n):
        for row in (k, n + k):
            G[row, iq[k]] = 1.0
            G[row, nq + iv[k]] = -tc
            G[row, nq + nv + iv[k]] = tc * tc / 2
        G[2 * n + k, nq + iv[k]] = 1.0
        G[2 * n + k, nq + nv + iv[k]] = -tc
    mux = b.AddNamedSystem("measurement_inputs", Multiplexer([nq + nv, nv]))
    b.Connect(plant.get_state_output_port(), mux.get_input_port(0))
    b.Connect(plant.get_generalized_acceleration_output_port(), mux.get_input_port(1))
    gain = b.AddNamedSystem("delay", MatrixGain(G))
    b.Connect(mux.get_output_port(0), gain.get_input_port(0))
    split = b.AddNamedSystem("measurement_split", Demultiplexer([n, n, n]))
    b.Connect(gain.get_output_port(0), split.get_input_port(0))
    sig = {"q": split.get_output_port(0), "q_true": split.get_output_port(1),
           "qd_true": split.get_output_port(2)}
    if hw.quantize:
        enc = b.AddSystem(make_quantizer(hw.encoder_steps(arm), n, counts=False))
        b.Connect(sig["q"], enc.GetInputPort("q"))
        sig["q"] = enc.GetOutputPort("q_quantized")
    return sig


def _add_actuation(b: DiagramBuilder, plant: MultibodyPlant, chain: Any, hw: ArmHardware,
                   arm: Arm, period: float) -> tuple[Any, dict[str, OutputPort]]:
    """``dac`` (16 bits, full scale at the torque limit) -> ``zoh`` -> the plant's applied
    generalized force (with the exported ``tau_disturbance``). Returns (DAC input, ports)."""
    n, nv = arm.num_joints, plant.num_velocities()
    dac = b.AddSystem(make_dac(hw.dac_scale(arm), size=n, quantize=hw.dac, saturate=hw.dac))
    zoh = b.AddSystem(make_zoh(period, n))
    b.Connect(dac.GetOutputPort("tau"), zoh.get_input_port())
    both = b.AddNamedSystem("disturbance", Multiplexer([n, n]))
    b.Connect(zoh.get_output_port(), both.get_input_port(0))
    b.ExportInput(both.get_input_port(1), "tau_disturbance")
    _, iv = _selection(chain, plant)
    S = np.zeros((nv, 2 * n))
    for k in range(n):
        S[iv[k], k] = S[iv[k], n + k] = 1.0
    to_plant = b.AddNamedSystem("joint_torques", MatrixGain(S))
    b.Connect(both.get_output_port(0), to_plant.get_input_port(0))
    b.Connect(to_plant.get_output_port(0), plant.get_applied_generalized_force_input_port())
    if plant.num_actuators() > 0:
        none = b.AddNamedSystem("no_actuation", ConstantVectorSource(
            np.zeros(plant.num_actuated_dofs())))
        b.Connect(none.get_output_port(0), plant.get_actuation_input_port())
    return dac.GetInputPort("tau_cmd"), {"dac_counts": dac.GetOutputPort("counts"),
                                         "tau_applied": zoh.get_output_port()}


#: The outer loops' named signals the logger records besides the pd's (as the SCARA's loop).
_OUTER_SIGNALS = ("qd_lowpass", "q_observed", "qd_observed", "q_substitute", "qd_substitute")


def _add_pd(b: DiagramBuilder, gains: ArmGains, T: float, refs: Any,
            q: OutputPort) -> dict[str, OutputPort]:
    """``pd``: eq. 5.2 with the backward difference (:func:`make_arm_pd`) on the encoders."""
    n = gains.num_joints
    pd = b.AddSystem(make_arm_pd(gains, T))
    pd_in = b.AddNamedSystem("pd_inputs", Multiplexer([n, n, n, n]))
    for k in range(3):
        b.Connect(refs.get_output_port(k), pd_in.get_input_port(k))
    b.Connect(q, pd_in.get_input_port(3))
    b.Connect(pd_in.get_output_port(0), pd.get_input_port(0))
    pd_out = b.AddNamedSystem("pd_outputs", Demultiplexer([n, n]))
    b.Connect(pd.get_output_port(0), pd_out.get_input_port(0))
    return {"u": pd_out.get_output_port(0), "qd_raw": pd_out.get_output_port(1),
            "q_fb": q, "qd_fb": pd_out.get_output_port(1)}


class UnactuatedJointWarning(UserWarning):
    """The arm's file declares actuators, but not on every joint the loop drives."""


def unactuated_joints(arm: Arm) -> tuple[str, ...]:
    """The joints of ``arm`` without a Drake actuator when its file declares some (a URDF
    ``<transmission>`` per driven joint, an SDF joint's ``<effort>`` of 0 for a passive
    one): an underactuated robot such as Drake's Acrobot. Empty when every joint has one
    or the file declares none (a URDF without transmissions: all joints taken as driven)."""
    plant = arm.chain.plant
    driven = {plant.get_joint_actuator(i).joint().index()
              for i in plant.GetJointActuatorIndices()}
    if not driven:
        return ()
    return tuple(j.name() for j in arm.chain.joints if j.index() not in driven)


def build_arm_loop(config: Any) -> ArmClosedLoop:
    """The closed loop of ``config`` (a LoopConfig whose parameters are Arms; see the
    module docstring). The plant is parsed anew from the arm's file. Every joint is driven
    (generalized forces); joints the file leaves without an actuator while it declares
    others (:func:`unactuated_joints`) give an :class:`UnactuatedJointWarning` naming them."""
    arm, model = check_arm_config(config)
    passive = unactuated_joints(arm)
    if passive:
        warnings.warn(f"{arm.chain.path.name}: joint(s) {', '.join(map(repr, passive))} have "
                      f"no actuator in the file, which declares others: the loop drives "
                      f"every joint anyway (a fully actuated arm)", UnactuatedJointWarning,
                      stacklevel=3)
    hw: ArmHardware = config.hardware
    outer = config.outer_loop
    gains = default_gains(outer, arm.num_joints, hw) if config.gains is None \
        else config.gains
    motion: ArmMove = config.motion
    n, T = arm.num_joints, hw.period
    chain = load_chain(arm.chain.path, arm.joint_names)
    b = DiagramBuilder()
    plant = b.AddSystem(chain.plant)
    plant.set_name("plant")
    planner = b.AddSystem(motion.reference_source(T))
    refs = b.AddNamedSystem("planner_outputs", Demultiplexer([n, n, n]))
    b.Connect(planner.get_output_port(0), refs.get_input_port(0))
    tau_in, sig = _add_actuation(b, plant, chain, hw, arm, T)
    sig.update(_add_measurement(b, plant, chain, hw, arm))
    if outer == "pd":
        sig.update(_add_pd(b, gains, T, refs, sig["q"]))
    else:
        sig.update(wire_arm_outer_loop(b, outer_loop=outer, gains=gains, period=T,
                                       q_meas=sig["q"], q_ref=refs.get_output_port(0),
                                       qd_ref=refs.get_output_port(1),
                                       qdd_ref=refs.get_output_port(2)))
    dec = b.AddSystem(make_arm_decoupler(model))
    b.Connect(sig["q_fb"], dec.GetInputPort("q"))
    b.Connect(sig["qd_fb"], dec.GetInputPort("qd"))
    b.Connect(sig["u"], dec.GetInputPort("u"))
    sig["tau_cmd"] = dec.GetOutputPort("tau")
    b.Connect(sig["tau_cmd"], tau_in)
    logged = [k for k in ("q_true", "qd_true", "q", "qd_raw", "u", "tau_cmd", "dac_counts")
              + _OUTER_SIGNALS if k in sig]
    logger, slices = add_logger(b, {k: sig[k] for k in logged}, T)
    diagram = b.Build()
    diagram.set_name(f"closed_loop_{arm.chain.path.stem}")
    return ArmClosedLoop(diagram=diagram, plant=plant, plant_arm=arm, model_arm=model,
                         gains=gains, hardware=hw, motion=motion,
                         error_bound_rad=float(config.error_bound_rad), logger=logger,
                         signal_slices=slices, chain=chain, config=config, outer_loop=outer)
