"""The outer loops of ch. 4 (Figs. 3.1, 4.1; eqs. 3.3, 4.8-4.15, 5.1-5.7) as named blocks.

:func:`wire_outer_loop` adds a structure's blocks (differentiator, lowpass, observer,
corrector, pd) to a builder and returns their :class:`OuterLoopPorts`;
:func:`make_outer_loop` is the same loop alone as a Diagram; :func:`fused_outer_loop`
compiles it into one discrete LTI model (exact: the blocks are LTI; its signals equal the
blocks' to round-off, :data:`FUSED_RTOL`), which
:func:`add_fused_outer_loop` wires as the ``outer_loop`` box of the fast path.
:func:`scara_drake.diagrams.build_closed_loop` uses them; every name is re-exported from
:mod:`scara_drake.diagrams`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder, InputPort, OutputPort
from pydrake.systems.primitives import Demultiplexer, LinearSystem, MatrixGain, Multiplexer

from .constants import SERVO_PERIOD_S
from .loop_config import OUTER_LOOPS, resolve_gains
from .lti import LinearModel, get_all_discrete, linearize_discrete
from .lti.hold import sampled_plant
from .systems.pd import make_decentralized_pd, make_pd
from .systems.planner import PLANNER_OUTPUTS
from .systems.velocity import (
    initialize_differentiator,
    initialize_observer,
    make_corrector,
    make_differentiator,
    make_lowpass,
    make_observer,
)

__all__ = ["FUSED_RTOL", "OUTER_LOOP_INPUTS", "FusedOuterLoop", "OuterLoopPorts",
           "add_fused_outer_loop", "check_gains_stable", "fused_outer_loop", "make_outer_loop",
           "needed_states", "wire_outer_loop"]

#: How closely the fused loop's signals equal the named blocks': the compiled matrices are
#: the blocks' maths exactly but sum in another order, so the commands (u, tau_cmd) and
#: velocity signals (qd_raw, qd_lowpass, qd_observed, qd_substitute) agree to round-off,
#: within this fraction of each signal's peak (measured: 1.7e-11 on motions 1-8 and every
#: outer loop). The DAC's rounding and the encoder absorb it: dac_counts, tau, q, q_true and
#: the error came out bit for bit the same in those runs; a command landing within round-off
#: of a rounding boundary could still differ by one DAC count.
FUSED_RTOL = 1e-10
#: The outer loop's inputs (each of size 3), in the order of :func:`make_outer_loop`.
OUTER_LOOP_INPUTS = ("q", "q_ref", "qd_ref", "qdd_ref")


@dataclass
class OuterLoopPorts:
    """Ports of an outer loop wired into a builder by :func:`wire_outer_loop`.

    ``command``: u [rad/s^2] for the decoupled structures, tau [N m] for decentralized;
    ``q_fb`` / ``qd_fb``: the position and velocity the PD (and a measured-state decoupler)
    use; ``signals``: named intermediate signals (qd_raw, qd_lowpass, q_observed, ...).

    The fused loop (:func:`add_fused_outer_loop`) gives instead of ``signals`` (left
    empty) ``outputs``, its whole output vector, with ``output_rows`` naming the rows of
    each signal ("u" = command): the logger reads it as one input instead of one per
    signal; and, for a stacked decoupler, ``state`` = [q_fb; qd_fb] as one port (q_fb and
    qd_fb are then None).
    """

    command: OutputPort
    q_fb: OutputPort | None
    qd_fb: OutputPort | None
    signals: dict[str, OutputPort]
    state: OutputPort | None = None
    outputs: OutputPort | None = None
    output_rows: dict[str, slice] = field(default_factory=dict)
    #: the observer's ``u`` input left open by ``wire_outer_loop(observer_input="law")``:
    #: the inner law's model acceleration ``qdd_model`` drives it
    observer_u: InputPort | None = None




def wire_outer_loop(builder: DiagramBuilder, *, outer_loop: str, gains, period: float,
                    q_meas: OutputPort, q_ref: OutputPort, qd_ref: OutputPort,
                    qdd_ref: OutputPort, error_gated: OutputPort | None = None,
                    observer_input: str = "pd") -> OuterLoopPorts:
    """Add the named outer-loop blocks of a structure to ``builder`` and connect them.

    Blocks: differentiator (eq. 5.1), lowpass (PD + lowpass), observer and corrector
    (Fig. 4.1), pd (eqs. 3.3, 5.2). ``error_gated`` feeds the static integrator when the
    gains have one. ``observer_input``: what drives the observer's model 1/s^2, "pd" (the
    PD's u: what computed torque makes the joint's acceleration, eq. 3.1) or "law" (left
    open as ``OuterLoopPorts.observer_u``, for an inner law whose joint acceleration is
    not u: the passivity laws' ``qdd_model``, docs/controllers.md).
    """
    if observer_input not in ("pd", "law"):
        raise ValueError(f"observer_input must be 'pd' or 'law', got {observer_input!r}")
    T = period
    signals: dict[str, OutputPort] = {}
    observer_u = None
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
        if observer_input == "pd":
            builder.Connect(pd.GetOutputPort("u"), obs.GetInputPort("u"))
        else:
            observer_u = obs.GetInputPort("u")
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
    return OuterLoopPorts(command=command, q_fb=q_fb, qd_fb=qd_fb, signals=signals,
                          observer_u=observer_u)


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


def add_fused_outer_loop(b: DiagramBuilder, fused: FusedOuterLoop, sig: dict[str, OutputPort],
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


# ------------------------------------------------------------------ the gains' stability
def _loop_radius(P: LinearModel, C: LinearModel) -> tuple[float, np.ndarray]:
    """Spectral radius of the loop u = C y, y = P u (P sampled: no feedthrough) and the
    eigenvector of its largest pole."""
    A = np.block([[P.A + P.B @ C.D @ P.C, P.B @ C.C], [C.B @ P.C, C.A]])
    w, v = np.linalg.eig(A)
    k = int(np.argmax(np.abs(w)))
    return float(abs(w[k])), v[:, k]


def needed_states(A: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Indices of the states the outputs ``C x`` depend on (through ``A``), exactly: the
    rest (a differentiator's memory feeding only an unused output, the static integrator of
    a joint whose ki is 0) cannot reach the outputs."""
    need = np.any(C != 0.0, axis=0)
    while True:
        more = need | np.any(A[need] != 0.0, axis=0)
        if np.array_equal(more, need):
            return np.nonzero(need)[0]
        need = more


def _joint_loop_radius(P: LinearModel, A: np.ndarray, b: np.ndarray, c: np.ndarray,
                       d: float, period: float) -> float:
    """Spectral radius of one joint's loop: P (1/s^2 behind hold and delay) with the
    controller (A, b, c, d) reduced to the states its output depends on."""
    keep = needed_states(A, c[None, :])
    C = LinearModel(A[np.ix_(keep, keep)], b[keep, None], c[None, keep],
                    np.array([[d]]), dt=period)
    return _loop_radius(P, C)[0]


def _gains_loop_radii(outer_loop: str, gains: Any, period: float, delay_s: float
                      ) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Per joint, the spectral radius of the perfectly decoupled loop while moving (the
    static integrator gated off) and at standstill (gated on; 0 for a joint without one).
    The fused controller is block-diagonal by joint: each joint's loop is its row and
    column with the states they depend on."""
    P = sampled_plant(LinearModel(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]),
                                  np.array([[1.0, 0.0]]), np.zeros((1, 1))), period, delay_s)
    ki = np.asarray(gains.ki, dtype=float)
    moving = fused_outer_loop(outer_loop, gains.replace(ki=(0.0, 0.0, 0.0)) if np.any(ki)
                              else gains, period=period)
    m, o, i = moving.model, moving.outputs.index("command"), moving.inputs.index("q")
    r_move = tuple(_joint_loop_radius(P, m.A, m.B[:, 3 * i + j], m.C[3 * o + j],
                                      float(m.D[3 * o + j, 3 * i + j]), period)
                   for j in range(3))
    r_still = [0.0, 0.0, 0.0]
    if np.any(ki):
        fused = fused_outer_loop(outer_loop, gains, period=period)
        f, o = fused.model, fused.outputs.index("command")
        iq, ig = fused.inputs.index("q"), fused.inputs.index("error_gated")
        for j in np.flatnonzero(ki > 0):         # error_gated = q_ref - q at standstill
            b = f.B[:, 3 * iq + j] - f.B[:, 3 * ig + j]
            d = float(f.D[3 * o + j, 3 * iq + j] - f.D[3 * o + j, 3 * ig + j])
            r_still[j] = _joint_loop_radius(P, f.A, b, f.C[3 * o + j], d, period)
    return r_move, tuple(r_still)


_cached_radii = lru_cache(maxsize=128)(_gains_loop_radii)


def _joint_gains_text(gains: Any, j: int) -> str:
    """Joint j's effective gains: kp, kd (whatever set them), their wd and zeta, the
    filters and ki."""
    kp, kd = float(gains.kp[j]), float(gains.kd[j])
    wd = math.sqrt(kp) if kp > 0 else 0.0
    text = f"kp = {kp:.6g} 1/s^2, kd = {kd:.6g} 1/s"
    if wd > 0:
        text += f" (wd = {wd / (2 * math.pi):.6g} Hz, zeta = {kd / (2 * wd):.4g})"
    for name in ("lowpass_hz", "observer_hz", "corrector_hz"):
        v = getattr(gains, name, None)
        if v is not None:
            text += f", {name} = {float(v[j]):.6g}"
    if float(gains.ki[j]) > 0:
        text += f", ki = {float(gains.ki[j]):.6g} 1/s^3"
    return text


def check_gains_stable(outer_loop: str, gains: Any, *, period: float, delay_s: float
                       ) -> None:
    """Raise ValueError if ``gains`` make ``outer_loop`` unstable on the perfectly decoupled
    rigid plant (1/s^2 per joint behind the hold and the computation delay, the loop of
    ch. 4 and 5.1 with a perfect model): while moving, and at standstill with the static
    integrator (Table 6.1's ki) gated on. Such gains are bad input, refused before a run
    that would diverge or, held by the DAC's saturation, settle into a limit cycle that
    completes (the plant's flexible modes and a model error can destabilise a loop these
    gains keep stable: that a run shows). The message names every unstable joint with its
    effective gains and pole modulus."""
    names = ("shoulder", "elbow", "wrist")
    try:
        radii = _cached_radii(outer_loop, gains, float(period), float(delay_s))
    except TypeError:                        # unhashable gains: computed each time
        radii = _gains_loop_radii(outer_loop, gains, float(period), float(delay_s))
    for per_joint, when in zip(radii, ("while moving", "at standstill, with the static "
                                       "integrator on"), strict=True):
        bad = [j for j in range(3) if per_joint[j] >= 1.0]
        if bad:
            loops = "; ".join(f"the {names[j]}'s loop ({_joint_gains_text(gains, j)}) has a "
                              f"pole at |z| = {per_joint[j]:.6g}" for j in bad)
            raise ValueError(
                f"unstable gains: outer_loop={outer_loop!r} at {1.0 / period:g} Hz (delay "
                f"{delay_s * 1e3:g} ms), on the perfectly decoupled plant (1/s^2 behind the "
                f"hold and the delay) {when}: {loops} (>= 1); lower the gains "
                "(scara_drake.analysis.tune gives the largest meeting the 6 dB rule)")
