"""Hardware-boundary blocks of Fig. 5.2: quantiser, DAC, zero-order hold, loop delay.

Units: SI everywhere except the ``counts`` ports, which carry encoder or DAC counts and say
so. The constants (resolutions, DAC range, Ktau2dac, Tc) live in :mod:`scara_drake.constants`.
Every block is built from Drake's C++ systems (no Python per evaluation):

* :func:`make_quantizer` -- the encoders (section 2.1: 4e6 counts/rev = 1.57e-6 rad; 0.444 um
  vertical): round to the nearest step, y = x - wrap(x, [-d/2, d/2)) from ``WrapToSystem``.
  Its derivative is zero, so a linearisation through it would cut the loop: analyses build
  the loop with ``quantize=False`` (small-signal identity).
* :func:`make_dac` -- eq. 2.8, Tables 2.1, 6.2-6.3: counts = sat16(round(tau Ktau2dac_c)),
  the amplifier produces counts / Ktau2dac_a; the two constants may differ.
* :func:`make_zoh` -- the servo-rate hold (section 5.2; 1 kHz default, 4 kHz possible).
* :func:`make_delay` -- the loop delay (App. M): what the encoders read the computation
  delay Tc before each actuation instant, with one event per servo period.
* :func:`make_latched_delay` -- the same delay in its literal two-event form (a second hold
  latching Tc after each sample), for checks and for users who want that timing.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Diagram, DiagramBuilder, InputPort, OutputPort
from pydrake.systems.primitives import (
    Demultiplexer,
    MatrixGain,
    Multiplexer,
    Saturation,
    WrapToSystem,
    ZeroOrderHold,
)

from ..constants import (
    DAC_MAX_COUNTS,
    DAC_MIN_COUNTS,
    KTAU2DAC_FINAL,
    RAD_PER_COUNT,
    SERVO_PERIOD_S,
)
from ..validators import number_or_nan
from .plant import scara_indices

__all__ = [
    "check_period",
    "make_dac",
    "make_delay",
    "make_latched_delay",
    "make_quantizer",
    "make_zoh",
]


def check_period(period: float, name: str = "period") -> float:
    """``period`` as a positive finite float [s]; ValueError naming it otherwise.

    A string ("1e-3") or a bool is refused too (:func:`scara_drake.validators.number_or_nan`):
    ``float("1e-3")`` would take it, so a period read from a text field reached the builders
    unconverted and silently worked in one place while failing in the next."""
    p = number_or_nan(period)
    if not math.isfinite(p) or p <= 0.0:
        raise ValueError(f"{name} must be a positive number of seconds, got {period!r}")
    return p


def check_read_back_delay(delay_s: float, period: float, read_back: str) -> float:
    """``delay_s`` = Tc [s] as a float in [0, T) for a block that reads the state back Tc
    before the actuation instant (``read_back`` says how, for the message); ValueError
    naming it otherwise: no number (text and bools included), negative, or a period or
    more (the read-back assumes the input held over the last period)."""
    tc = number_or_nan(delay_s)
    if not (math.isfinite(tc) and tc >= 0.0):
        raise ValueError(f"delay_s must be a non-negative number of seconds, got {delay_s!r}")
    T = check_period(period)
    if tc >= T:
        raise ValueError(f"delay_s = {tc:g} s must lie below the servo period = {T:g} s: "
                         f"{read_back} (a delay of a period or more is not supported)")
    return tc


def _size(size) -> int:
    """``size`` as a positive int, else a ValueError naming it (Drake's own check of a
    non-positive size is an assertion that ends the process, SystemExit)."""
    if isinstance(size, bool) or not isinstance(size, int | np.integer) or size < 1:
        raise ValueError(f"size must be a positive integer (channels), got {size!r}")
    return int(size)


def _vec(name: str, value, n: int, *, positive: bool = True) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy() \
        if np.ndim(value) == 0 else np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have {n} entries, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or (positive and np.any(arr <= 0)):
        raise ValueError(f"{name} must be finite{' and positive' if positive else ''}, "
                         f"got {arr.tolist()}")
    return arr


def _add_rounding(builder: DiagramBuilder, step: np.ndarray, size: int, *, prefix: str = ""
                  ) -> tuple[list[InputPort], OutputPort]:
    """Add y = x - wrap(x, [-d/2, d/2)) = d floor(x / d + 1/2) (three C++ leaf systems).

    Returns (the input ports x must be connected to, the output port y).
    """
    wrap = builder.AddNamedSystem(f"{prefix}wrap", WrapToSystem(size))
    for i in range(size):
        wrap.set_interval(i, -float(step[i]) / 2, float(step[i]) / 2)
    mux = builder.AddNamedSystem(f"{prefix}stack", Multiplexer([size, size]))
    out = builder.AddNamedSystem(f"{prefix}subtract",
                                 MatrixGain(np.hstack([np.eye(size), -np.eye(size)])))
    builder.Connect(wrap.get_output_port(0), mux.get_input_port(1))
    builder.Connect(mux.get_output_port(0), out.get_input_port(0))
    return [wrap.get_input_port(0), mux.get_input_port(0)], out.get_output_port(0)


def _add_scaled_rounding(builder: DiagramBuilder, gain: np.ndarray, *, scale_name: str,
                         prefix: str) -> tuple[InputPort, OutputPort]:
    """Add y = round(K x) = K x - wrap(K x, [-1/2, 1/2)) for a diagonal K (three C++ leaves).

    The scaling gain emits K x twice, so the wrap leaves the second copy untouched and the
    subtraction needs no Multiplexer: the same values bit for bit as scaling followed by
    :func:`_add_rounding` (the same products, the same subtraction), one system and its
    per-step bookkeeping less. (The quantiser has no scaling gain to duplicate: a copy gain
    in place of its Multiplexer saved only 0.4 M of its 327 M instructions per simulated
    second, so it keeps :func:`_add_rounding`.)

    Returns (the input port x must be connected to, the output port y).
    """
    n = gain.size
    scale = builder.AddNamedSystem(scale_name, MatrixGain(np.vstack([np.diag(gain)] * 2)))
    wrap = builder.AddNamedSystem(f"{prefix}wrap", WrapToSystem(2 * n))
    for i in range(n):                               # the second copy passes through
        wrap.set_interval(i, -0.5, 0.5)
    out = builder.AddNamedSystem(f"{prefix}subtract",
                                 MatrixGain(np.hstack([-np.eye(n), np.eye(n)])))
    builder.Connect(scale.get_output_port(0), wrap.get_input_port(0))
    builder.Connect(wrap.get_output_port(0), out.get_input_port(0))
    return scale.get_input_port(0), out.get_output_port(0)


def _export_fanout(builder: DiagramBuilder, ports: Sequence[InputPort], name: str) -> None:
    builder.ExportInput(ports[0], name)
    for p in ports[1:]:
        builder.ConnectInput(name, p)


def _named(builder: DiagramBuilder, name: str) -> Diagram:
    diagram = builder.Build()
    diagram.set_name(name)
    return diagram


def make_quantizer(step: float | Sequence[float] = RAD_PER_COUNT, size: int = 3, *,
                   counts: bool = True, name: str = "quantizer") -> Diagram:
    """Incremental encoders (section 2.1): round to the nearest step, half steps up.

    ``step`` is the resolution per channel: ``RAD_PER_COUNT`` (2 pi / 4e6 rad) for the
    revolute joints, ``VERTICAL_M_PER_COUNT`` (0.444 um) for the vertical axis.
    Ports: input ``q`` [rad or m]; outputs ``q_quantized`` (same unit) and ``q_counts``
    [encoder counts].
    """
    size = _size(size)
    d = _vec("step", step, size)
    b = DiagramBuilder()
    ins, q_quant = _add_rounding(b, d, size)
    _export_fanout(b, ins, "q")
    b.ExportOutput(q_quant, "q_quantized")
    if counts:
        to_counts = b.AddNamedSystem("to_counts", MatrixGain(np.diag(1.0 / d)))
        b.Connect(q_quant, to_counts.get_input_port(0))
        b.ExportOutput(to_counts.get_output_port(0), "q_counts")
    return _named(b, name)


def make_dac(ktau2dac_controller: Sequence[float] = KTAU2DAC_FINAL,
             ktau2dac_amplifier: Sequence[float] | None = None, *, size: int = 3,
             quantize: bool = True, saturate: bool = True, name: str = "dac") -> Diagram:
    """16-bit DAC between the controller's torque and the amplifier's (eq. 2.8).

    counts = sat(round(tau_cmd * Ktau2dac_controller)) in [-32768, 32767]; the amplifier
    delivers tau = counts / Ktau2dac_amplifier (default: the controller's constants).
    ``quantize`` / ``saturate`` switch the rounding and the range off (small-signal
    analysis). Ports: input ``tau_cmd`` [N m]; outputs ``tau`` [N m] and ``counts``
    [DAC counts].
    """
    size = _size(size)
    kc = _vec("ktau2dac_controller", ktau2dac_controller, size)
    ka = kc if ktau2dac_amplifier is None else _vec("ktau2dac_amplifier",
                                                    ktau2dac_amplifier, size)
    b = DiagramBuilder()
    if quantize:                 # round(kc tau): tau_to_counts (twice) -> wrap -> subtract
        tau_in, port = _add_scaled_rounding(b, kc, scale_name="tau_to_counts",
                                            prefix="round_to_count_")
    else:
        to_counts = b.AddNamedSystem("tau_to_counts", MatrixGain(np.diag(kc)))
        tau_in, port = to_counts.get_input_port(0), to_counts.get_output_port(0)
    b.ExportInput(tau_in, "tau_cmd")
    if saturate:
        sat = b.AddNamedSystem("saturation", Saturation(
            np.full(size, float(DAC_MIN_COUNTS)), np.full(size, float(DAC_MAX_COUNTS))))
        b.Connect(port, sat.get_input_port(0))
        port = sat.get_output_port(0)
    to_tau = b.AddNamedSystem("counts_to_tau", MatrixGain(np.diag(1.0 / ka)))
    b.Connect(port, to_tau.get_input_port(0))
    b.ExportOutput(to_tau.get_output_port(0), "tau")
    b.ExportOutput(port, "counts")
    return _named(b, name)


def make_zoh(period: float, size: int = 3, *, offset: float = 0.0,
             name: str = "zoh") -> ZeroOrderHold:
    """Zero-order hold latching its input every ``period`` s (first latch at ``offset``).

    ValueError naming the value for a period that is not positive, a size that is not a
    positive integer or an offset that is not a finite non-negative number of seconds
    (Drake's own checks end the process)."""
    T, n = check_period(period), _size(size)
    off = number_or_nan(offset)                  # text and bools too (True: a 1 s latch)
    if not (math.isfinite(off) and off >= 0.0):
        raise ValueError(f"offset must be a finite non-negative number of seconds, "
                         f"got {offset!r}")
    zoh = ZeroOrderHold(T, n, off)
    zoh.set_name(name)
    return zoh


def make_latched_delay(delay_s: float, period: float, size: int = 3, *,
                       name: str = "latched_delay") -> ZeroOrderHold:
    """The computation delay Tc (App. M) in its literal two-event form: 0 < Tc < period.

    A second hold that latches the servo-rate ZOH's output ``delay_s`` after each sample,
    so the value computed at t_n acts on [t_n + Tc, t_(n+1) + Tc). In the frequency domain
    this is exactly ZOH(s) e^(-s Tc).
    """
    T = check_period(period)
    tc = number_or_nan(delay_s)
    if not math.isfinite(tc) or tc <= 0.0 or tc >= T:
        raise ValueError(
            f"delay_s must lie in (0, period = {T:g} s) for the delay block, got {delay_s!r} "
            "(a zero delay needs no block; delays of a whole sample or more are not supported)"
        )
    return make_zoh(T, size, offset=tc, name=name)


def make_delay(plant: MultibodyPlant, *, delay_s: float, period: float = SERVO_PERIOD_S,
               flexible: bool = False, name: str = "delay") -> Diagram:
    """What the encoders see, ``delay_s`` = Tc before each actuation instant (App. M).

    The servo reads the encoders at s_n = nT - Tc and its torque acts from nT (the ZOH's
    update instant) on: the computation delay between sample and actuation, with a single
    event per period. The rigid angles at s_n come from the plant state and acceleration
    at nT (held torque since (n-1)T, a smooth interval): q(t - Tc) = q - Tc v + Tc^2/2 a,
    exact to Tc^3/6 |jerk| (about 1e-11 rad here, well under one encoder count); the
    flexible deflection at s_n comes exactly from the ``flexible`` block
    (:func:`scara_drake.systems.flexible.make_flexible`). With Tc = 0 this is the plain
    sample at nT. (A disturbance acting before t = 0 would show as 0.5 a Tc^2 in the first
    sample; the loop starts at rest.)

    ``period`` [s] is the servo period T (1 ms default): the read-back assumes the torque
    held since (n-1)T, so 0 <= Tc < T (as ``HardwareConfig`` requires). A longer delay is
    refused: across a torque change the extrapolation is wrong (5 ms at 1 kHz after a
    30 rad/s^2 step one period earlier reads 2.4e-4 rad, 153 counts, where the arm was
    still at rest), and a delay of whole periods is the controller's, not this block's.

    ``plant`` is the SCARA's (:func:`~scara_drake.systems.plant.make_plant` /
    ``add_scara``: its joints shoulder, elbow, wrist); another plant is a ValueError naming
    its joints (an Arm's loop has its own read-back: ``build_closed_loop(plant_params=arm)``).

    Ports: inputs ``state`` (the plant's [q; v]), ``acceleration`` (the plant's generalized
    acceleration; only when Tc > 0) and ``q_flex`` [rad] (only with ``flexible``); outputs
    ``q_link`` (encoder-side angle, rigid + flexible [rad]), ``q_true`` (rigid angle at the
    sample [rad]) and ``qd_true`` (rigid velocity at the sample [rad/s]).
    """
    tc = check_read_back_delay(delay_s, period, "the encoder read-back q - Tc v + Tc^2/2 a "
                               "assumes the torque held over the last period")
    ix = scara_indices(plant)
    nq, nv = plant.num_positions(), plant.num_velocities()
    names, sizes = ["state"], [nq + nv]
    if tc > 0.0:
        names.append("acceleration")
        sizes.append(nv)
    if flexible:
        names.append("q_flex")
        sizes.append(3)
    off = dict(zip(names, np.cumsum([0] + sizes[:-1]).tolist(), strict=True))
    G = np.zeros((9, sum(sizes)))
    for k in range(3):
        iq, iv = ix.q_revolute[k], nq + ix.v_revolute[k]
        for row in (k, 3 + k):                       # q_link, q_true
            G[row, iq] = 1.0
            G[row, iv] = -tc
            if tc > 0.0:
                G[row, off["acceleration"] + ix.v_revolute[k]] = tc * tc / 2
        if flexible:
            G[k, off["q_flex"] + k] = 1.0            # + flexible deflection
        G[6 + k, iv] = 1.0                           # qd_true
        if tc > 0.0:
            G[6 + k, off["acceleration"] + ix.v_revolute[k]] = -tc
    b = DiagramBuilder()
    mux = b.AddNamedSystem("inputs", Multiplexer(sizes))
    gain = b.AddNamedSystem("read_before_actuation", MatrixGain(G))
    split = b.AddNamedSystem("outputs", Demultiplexer([3, 3, 3]))
    b.Connect(mux.get_output_port(0), gain.get_input_port(0))
    b.Connect(gain.get_output_port(0), split.get_input_port(0))
    for k, n in enumerate(names):
        b.ExportInput(mux.get_input_port(k), n)
    for k, n in enumerate(("q_link", "q_true", "qd_true")):
        b.ExportOutput(split.get_output_port(k), n)
    return _named(b, name)
