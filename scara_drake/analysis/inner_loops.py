"""Linearised decoupling of every inner law (App. G measures for the laws of ch. 3 and 8).

App. G judges computed torque by the open-loop FRF from the decoupler input u to the joint
angles at rest, at 10 Hz: the margin of input i is min_{j != i} |G_ii| / |G_ji| [dB].
Passivity-based laws have no u (their feedback is part of the law), so every law is also
judged CLOSED-LOOP, at equal bandwidth, by the FRF from a joint's reference to all joints:
the reference r_i(t) enters consistently as q_ref = r, qd_ref = r', qdd_ref = r'', the loop
is closed with exact state feedback at the servo samples (no quantiser, no observer: the
law alone is judged), and the margin is min_{j != i} |T_ii| / |T_ji| at 10 Hz. With a
perfect model every law tracks exactly (T = I, infinite margin); model error, a payload or
learning error leave cross terms.

The loop is linearised at rest with Drake: the arm (vertical axis clamped; with
``motor`` the DC motors of section 3.3) is linearised continuously and sampled exactly
behind the servo hold with the computation delay (:func:`~scara_drake.analysis.linearize.
sampled_plant`); the law's own Drake system (scalar-converted to AutoDiffXd) closes the
loop, and :func:`~scara_drake.analysis.linearize.linearize_discrete` gives the exact
tangent model. At rest an adaptive law's update has zero derivative (its regressor vanishes
with velocity and acceleration and the error is zero), so it linearises as the frozen law
with its current estimate.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, System
from pydrake.systems.primitives import (
    AffineSystem,
    Demultiplexer,
    FirstOrderTaylorApproximation,
    LogVectorOutput,
    MatrixGain,
    Multiplexer,
    ZeroOrderHold,
)

from ..constants import COMPUTATION_DELAY_S, SERVO_PERIOD_S
from ..gains import OuterLoopGains
from ..lti import linearize_discrete, sampled_plant
from ..lti.model import LinearModel
from ..parameters import ScaraParameters
from ..simulation import advance_times
from ..systems.actuators import DCMotorParameters, make_torque_to_voltage
from ..systems.inner_loops import inner_loop_output
from ..systems.planner import make_planner
from ..systems.plant import make_plant, scara_indices
from ..trajectory import motion_end
from .decoupling import decoupling_margins_db

__all__ = ["InnerLoopMargins", "StateFeedbackRun", "inner_loop_frf", "inner_loop_margins",
           "inner_loop_model", "sampled_arm", "simulate_state_feedback"]

_REFS = ("q_ref", "qd_ref", "qdd_ref")


def sampled_arm(q: Sequence[float], *, plant_params: ScaraParameters, period: float,
                delay_s: float = COMPUTATION_DELAY_S,
                motor: DCMotorParameters | None = None) -> LinearModel:
    """The arm at rest at ``q`` behind the servo hold and delay, discrete (sampled_plant).

    Input: torque [N m] (voltage [V] with ``motor``); outputs q [rad], qd [rad/s] (and the
    motor currents [A]) at the samples, as deviations from rest.
    """
    plant = make_plant(plant_params, vertical="clamped")
    ctx = plant.CreateDefaultContext()
    ctx.SetContinuousState(np.concatenate([np.asarray(q, dtype=float), np.zeros(3)]))
    plant.get_actuation_input_port().FixValue(ctx, np.zeros(3))
    lin = FirstOrderTaylorApproximation(
        plant, ctx, input_port_index=plant.get_actuation_input_port().get_index(),
        output_port_index=plant.get_state_output_port().get_index())
    A, B = np.asarray(lin.A()), np.asarray(lin.B())
    if motor is None:
        cont = LinearModel(A, B, np.eye(6), np.zeros((6, 3)))
    else:
        R, L = np.array(motor.resistance_ohm), np.array(motor.inductance_h)
        Kt, Ke = np.array(motor.torque_constant), np.array(motor.back_emf)
        Am = np.zeros((9, 9))
        Am[:6, :6] = A
        Am[:6, 6:] = B @ np.diag(Kt)
        Am[6:, 3:6] = -np.diag(Ke / L)
        Am[6:, 6:] = -np.diag(R / L)
        Bm = np.vstack([np.zeros((6, 3)), np.diag(1 / L)])
        cont = LinearModel(Am, Bm, np.eye(9), np.zeros((9, 3)))
    return sampled_plant(cont, period, delay_s)


def _loop_diagram(law: System, q0: np.ndarray, arm: LinearModel, gains: OuterLoopGains,
                  period: float, motor: DCMotorParameters | None, open_loop: bool):
    b = DiagramBuilder()
    n_out = arm.n_outputs
    y0 = np.zeros(n_out)
    y0[:3] = q0
    plant = b.AddNamedSystem("arm", AffineSystem(arm.A, arm.B, np.zeros(arm.n_states),
                                                 arm.C, arm.D, y0, period))
    split = b.AddNamedSystem("arm_outputs", Demultiplexer([3] * (n_out // 3)))
    b.Connect(plant.get_output_port(), split.get_input_port(0))
    q, qd = split.get_output_port(0), split.get_output_port(1)
    refs = {}
    for name in _REFS:
        sys = b.AddNamedSystem(f"input_{name}", MatrixGain(np.eye(3)))
        b.ExportInput(sys.get_input_port(0), name)
        refs[name] = sys.get_output_port(0)
    b.AddSystem(law)
    if law.HasInputPort("u"):
        if open_loop:
            ext = b.AddNamedSystem("input_u", MatrixGain(np.eye(3)))
            b.ExportInput(ext.get_input_port(0), "u")
            b.Connect(ext.get_output_port(0), law.GetInputPort("u"))
        else:
            kp, kd = np.diag(gains.kp), np.diag(gains.kd)
            pd = b.AddNamedSystem("pd", MatrixGain(np.hstack([kp, kd, np.eye(3), -kp, -kd])))
            mux = b.AddNamedSystem("pd_inputs", Multiplexer([3] * 5))
            for k, src in enumerate([refs["q_ref"], refs["qd_ref"], refs["qdd_ref"], q, qd]):
                b.Connect(src, mux.get_input_port(k))
            b.Connect(mux.get_output_port(0), pd.get_input_port(0))
            b.Connect(pd.get_output_port(0), law.GetInputPort("u"))
    src = {"q": q, "qd": qd, **refs}
    if motor is not None:
        src["current"] = split.get_output_port(2)
    for name, port in src.items():
        if law.HasInputPort(name):
            b.Connect(port, law.GetInputPort(name))
    out = law.GetOutputPort(inner_loop_output(law))
    if motor is not None and inner_loop_output(law) == "tau":
        inv = b.AddSystem(make_torque_to_voltage(motor))
        b.Connect(out, inv.GetInputPort("tau"))
        b.Connect(qd, inv.GetInputPort("qd"))
        out = inv.GetOutputPort("voltage")
    b.Connect(out, plant.get_input_port())
    b.ExportOutput(q, "q")
    with np.errstate(invalid="ignore"):
        return b.Build()


def inner_loop_model(law: System, q: Sequence[float], *, plant_params: ScaraParameters,
                     gains: OuterLoopGains, period: float = SERVO_PERIOD_S,
                     delay_s: float = COMPUTATION_DELAY_S,
                     motor: DCMotorParameters | None = None,
                     open_loop: bool = False) -> LinearModel | None:
    """Discrete tangent model of ``law`` with the arm at rest at ``q`` (module docstring).

    ``open_loop=False``: inputs q_ref, qd_ref, qdd_ref (stacked, 9), output q; the loop is
    closed (the outer loop's PD with ``gains`` drives laws that have a ``u`` input).
    ``open_loop=True``: input u, output q (App. G); None for laws without ``u``. ``law`` is a
    freshly built system (it is added to a new diagram). Its eigenvalues say whether the
    law stabilises the sampled arm (all inside the unit circle).
    """
    if open_loop and not law.HasInputPort("u"):
        return None
    q0 = np.asarray(q, dtype=float)
    if q0.shape != (3,) or not np.all(np.isfinite(q0)):
        raise ValueError(f"q must be 3 finite angles [rad], got {q!r}")
    arm = sampled_arm(q0, plant_params=plant_params, period=period, delay_s=delay_s,
                      motor=motor)
    diagram = _loop_diagram(law, q0, arm, gains, period, motor, open_loop)
    ctx = diagram.CreateDefaultContext()
    diagram.GetInputPort("q_ref").FixValue(ctx, q0)
    for name in ("qd_ref", "qdd_ref"):
        diagram.GetInputPort(name).FixValue(ctx, np.zeros(3))
    inputs = ["u"] if open_loop else list(_REFS)
    if open_loop:
        diagram.GetInputPort("u").FixValue(ctx, np.zeros(3))
    with np.errstate(invalid="ignore"):
        return linearize_discrete(diagram, ctx, input_ports=inputs, output_ports=["q"],
                                  period=period)


def inner_loop_frf(law: System, q: Sequence[float], freqs_hz, *, open_loop: bool = False,
                   **kw) -> np.ndarray | None:
    """FRF [f, 3, 3] of :func:`inner_loop_model`: reference r -> q (closed loop, the
    reference entering as q_ref = r, qd_ref = r', qdd_ref = r'') or u -> q (open loop)."""
    model = inner_loop_model(law, q, open_loop=open_loop, **kw)
    if model is None:
        return None
    G = model.frf(freqs_hz)
    if open_loop:
        return G
    jw = 2j * np.pi * np.asarray(freqs_hz, dtype=float)[:, None, None]
    return G[:, :, 0:3] + jw * G[:, :, 3:6] + jw**2 * G[:, :, 6:9]


@dataclass(frozen=True)
class InnerLoopMargins:
    """Decoupling margins [dB] per input joint at ``freq_hz``: ``closed_loop`` (3,) and
    ``open_loop`` (3,) or None (laws without u). ``worst`` is the smallest closed-loop one."""

    closed_loop: np.ndarray
    open_loop: np.ndarray | None
    freq_hz: float

    @property
    def worst(self) -> float:
        return float(np.min(self.closed_loop))


def inner_loop_margins(make_law, q: Sequence[float], *, plant_params: ScaraParameters,
                       gains: OuterLoopGains, period: float = SERVO_PERIOD_S, freq_hz: float = 10.0,
                       delay_s: float = COMPUTATION_DELAY_S,
                       motor: DCMotorParameters | None = None) -> InnerLoopMargins:
    """Closed- and open-loop margins of the law ``make_law()`` builds (a fresh one per FRF)."""
    f = np.array([float(freq_hz)])
    kw = dict(plant_params=plant_params, gains=gains, period=period, delay_s=delay_s,
              motor=motor)
    closed = inner_loop_frf(make_law(), q, f, **kw)
    opened = inner_loop_frf(make_law(), q, f, open_loop=True, **kw)
    return InnerLoopMargins(decoupling_margins_db(closed),
                            None if opened is None else decoupling_margins_db(opened),
                            float(freq_hz))


@dataclass
class StateFeedbackRun:
    """Samples of :func:`simulate_state_feedback`: time [s] (n,), true q, qd (n, 3), the
    references (n, 3 each) and, for adaptive laws, the estimate a_hat (n, 6) used at each
    sample (None otherwise)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    qdd_ref: np.ndarray
    bps_estimate: np.ndarray | None


def simulate_state_feedback(law: System, motion, *, plant_params: ScaraParameters,
                            gains: OuterLoopGains, period: float = SERVO_PERIOD_S,
                            duration: float | None = None,
                            accuracy: float = 1e-8) -> StateFeedbackRun:
    """Run ``law`` on the rigid arm with exact state feedback at the samples (no encoder,
    DAC, delay or observer): the setting of the Lyapunov arguments (eqs. 3.15-3.18,
    Slotine-Li), where only the servo hold separates the law from its continuous theory.

    The continuous plant (vertical axis clamped) is integrated with error control
    (``accuracy``); the law's torque is held over each period; laws with a ``u`` input get
    u = qdd_ref + kp e + kd e' from ``gains``. Starts at rest at the motion's start.
    """
    b = DiagramBuilder()
    plant = b.AddSystem(make_plant(plant_params, vertical="clamped"))
    ix = scara_indices(plant)
    if ix.q_revolute != (0, 1, 2) or ix.v_revolute != (0, 1, 2):
        raise RuntimeError(f"unexpected joint ordering in the plant: {ix}")
    split = b.AddNamedSystem("state_split", Demultiplexer([3, 3]))
    b.Connect(plant.get_state_output_port(), split.get_input_port(0))
    planner = b.AddSystem(make_planner(motion, sample_period=period))
    b.AddSystem(law)
    src = {"q": split.get_output_port(0), "qd": split.get_output_port(1)}
    src.update({n: planner.GetOutputPort(n) for n in _REFS})
    if law.HasInputPort("u"):
        kp, kd = np.diag(gains.kp), np.diag(gains.kd)
        pd = b.AddNamedSystem("pd", MatrixGain(np.hstack([kp, kd, np.eye(3), -kp, -kd])))
        mux = b.AddNamedSystem("pd_inputs", Multiplexer([3] * 5))
        for k, n in enumerate(("q_ref", "qd_ref", "qdd_ref", "q", "qd")):
            b.Connect(src[n], mux.get_input_port(k))
        b.Connect(mux.get_output_port(0), pd.get_input_port(0))
        src["u"] = pd.get_output_port(0)
    src["qd_raw"] = src["qd"]          # an adaptation_velocity="raw" law: the exact one
    for n, port in src.items():
        if law.HasInputPort(n):
            b.Connect(port, law.GetInputPort(n))
    zoh = b.AddNamedSystem("zoh", ZeroOrderHold(period, 3))
    b.Connect(law.GetOutputPort("tau"), zoh.get_input_port())
    b.Connect(zoh.get_output_port(), plant.get_actuation_input_port())
    log_x = LogVectorOutput(plant.get_state_output_port(), b, period)
    log_a = LogVectorOutput(law.GetOutputPort("bps_estimate"), b, period) \
        if law.HasOutputPort("bps_estimate") else None
    with np.errstate(invalid="ignore"):
        diagram = b.Build()
    ctx = diagram.CreateDefaultContext()
    q0 = np.asarray(motion.evaluate(0.0)[0], dtype=float)
    plant.SetPositions(plant.GetMyMutableContextFromRoot(ctx), q0)
    sim = Simulator(diagram, ctx)
    sim.get_mutable_integrator().set_target_accuracy(float(accuracy))
    d = motion_end(motion) + 0.5 if duration is None else float(duration)
    sim.AdvanceTo(advance_times(d, d, period)[-1])    # the sample at d, if d is one
    lx = log_x.FindLog(ctx)
    t, x = lx.sample_times(), lx.data().T
    refs = motion.evaluate(t)
    a = None if log_a is None else log_a.FindLog(ctx).data().T
    return StateFeedbackRun(t, x[:, :3], x[:, 3:], *(np.asarray(r) for r in refs), a)
