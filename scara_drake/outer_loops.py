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
           "wire_outer_loop"]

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
    eigenvector of its largest pole. A mode of the controller alone (no plant state in its
    eigenvector: the command never shows it) counts only outside the unit circle: on it,
    it is the static integrator's accumulator of a joint whose ki is 0 beside another's
    ki > 0 (the integrator has a channel per joint), a state nothing reads."""
    A = np.block([[P.A + P.B @ C.D @ P.C, P.B @ C.C], [C.B @ P.C, C.A]])
    w, v = np.linalg.eig(A)
    mod = np.abs(w)
    plant = np.abs(v[:P.n_states]).max(axis=0) > 1e-9 * np.maximum(1.0, np.abs(v).max(axis=0))
    k = int(np.argmax(np.where(plant | (mod > 1.0 + 1e-9), mod, 0.0)))
    return float(mod[k]), v[:, k]


def _gains_loop_radii(outer_loop: str, gains: Any, period: float, delay_s: float
                      ) -> tuple[tuple[float, int | None], tuple[float, int | None]]:
    """(radius, joint) of the perfectly decoupled loop while moving (the static integrator
    gated off) and at standstill (gated on; radius 0 without one)."""
    eye = np.eye(3)
    P = sampled_plant(LinearModel(np.kron(eye, [[0.0, 1.0], [0.0, 0.0]]),
                                  np.kron(eye, [[0.0], [1.0]]), np.kron(eye, [[1.0, 0.0]]),
                                  np.zeros((3, 3))), period, delay_s)
    # P's states: [q, qd] per joint (six), then u_prev per joint with a delay

    def joint_of(vec: np.ndarray) -> int | None:
        x = np.abs(vec[:P.n_states])
        if not np.any(x > 1e-9 * max(1.0, np.max(np.abs(vec)))):
            return None                        # the controller's own dynamics
        per = [x[2 * j] + x[2 * j + 1] + (x[6 + j] if P.n_states > 6 else 0.0)
               for j in range(3)]
        return int(np.argmax(per))

    ki = np.asarray(gains.ki, dtype=float)
    moving = fused_outer_loop(outer_loop, gains.replace(ki=(0.0, 0.0, 0.0)) if np.any(ki)
                              else gains, period=period)
    o, i = moving.outputs.index("command"), moving.inputs.index("q")
    r, v = _loop_radius(P, moving.model.select(outputs=slice(3 * o, 3 * o + 3),
                                               inputs=slice(3 * i, 3 * i + 3)))
    out = [(r, joint_of(v)), (0.0, None)]
    if np.any(ki):
        fused = fused_outer_loop(outer_loop, gains, period=period)
        full, o = fused.model, fused.outputs.index("command")
        iq, ig = fused.inputs.index("q"), fused.inputs.index("error_gated")
        Cq = full.select(outputs=slice(3 * o, 3 * o + 3), inputs=slice(3 * iq, 3 * iq + 3))
        Cg = full.select(outputs=slice(3 * o, 3 * o + 3), inputs=slice(3 * ig, 3 * ig + 3))
        still = LinearModel(Cq.A, Cq.B - Cg.B, Cq.C, Cq.D - Cg.D, dt=period)
        r, v = _loop_radius(P, still)
        out[1] = (r, joint_of(v))
    return out[0], out[1]


_cached_radii = lru_cache(maxsize=128)(_gains_loop_radii)


def _filters_text(gains: Any) -> str:
    parts = [f"wd_hz = {tuple(round(float(w), 6) for w in gains.wd_hz)}"]
    for name in ("lowpass_hz", "observer_hz", "corrector_hz"):
        v = getattr(gains, name, None)
        if v is not None:
            parts.append(f"{name} = {tuple(round(float(w), 6) for w in v)}")
    return ", ".join(parts)


def check_gains_stable(outer_loop: str, gains: Any, *, period: float, delay_s: float
                       ) -> None:
    """Raise ValueError if ``gains`` make ``outer_loop`` unstable on the perfectly decoupled
    rigid plant (1/s^2 per joint behind the hold and the computation delay, the loop of
    ch. 4 and 5.1 with a perfect model): while moving, and at standstill with the static
    integrator (Table 6.1's ki) gated on. Such gains are bad input, refused before a run
    that would diverge or, held by the DAC's saturation, settle into a limit cycle that
    completes (the plant's flexible modes and a model error can destabilise a loop these
    gains keep stable: that a run shows)."""
    names = ("shoulder", "elbow", "wrist")
    try:
        radii = _cached_radii(outer_loop, gains, float(period), float(delay_s))
    except TypeError:                        # unhashable gains: computed each time
        radii = _gains_loop_radii(outer_loop, gains, float(period), float(delay_s))
    for (r, j), when in zip(radii, ("while moving", "at standstill, with the static integrator "
                                    f"ki = {tuple(gains.ki)}"), strict=True):
        if r >= 1.0:
            who = f"the {names[j]}'s loop" if j is not None else \
                "the outer loop's own dynamics"
            raise ValueError(
                f"unstable gains: outer_loop={outer_loop!r} with {_filters_text(gains)} at "
                f"{1.0 / period:g} Hz (delay {delay_s * 1e3:g} ms): {who} on the perfectly "
                f"decoupled plant (1/s^2 behind the hold and the delay) has a pole at "
                f"|z| = {r:.6g} >= 1 {when}; lower the gains (scara_drake.analysis.tune "
                "gives the largest meeting the 6 dB rule)")
