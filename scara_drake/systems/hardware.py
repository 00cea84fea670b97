"""Hardware-boundary blocks: encoder quantiser, DAC, servo-rate zero-order hold, loop delay.

Units: SI everywhere except the ``counts`` ports, which carry encoder or DAC counts and say so.
All blocks are Diagrams of Drake's built-in C++ systems (no Python per evaluation):

* quantiser (section 2.1: 4e6 counts/rev = 1.57e-6 rad; 0.444 um vertical): round to the
  nearest step, built from ``WrapToSystem``: y = x + d/2 - wrap(x + d/2, [0, d)). Its
  derivative is zero, so a linearisation through it would cut the loop: analyses drop it
  (small-signal identity) by building the loop with ``quantize=False``.
* DAC (eq. 2.8, Tables 2.1, 6.2-6.3): counts = sat16(round(tau * Ktau2dac_controller)), the
  amplifier produces counts / Ktau2dac_amplifier; the two constants may differ.
* zero-order hold at the servo rate (section 5.2; 1 kHz default, 4 kHz possible).
* loop delay (App. M): the computation delay Tc after the sample, Td = Tc + Ts/2.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    MatrixGain,
    Multiplexer,
    Saturation,
    WrapToSystem,
    ZeroOrderHold,
)

__all__ = [
    "ENCODER_COUNTS_PER_REV",
    "VERTICAL_M_PER_COUNT",
    "KTAU2DAC_CALCULATED",
    "KTAU2DAC_TUNED",
    "KTAU2DAC_MEASURED",
    "KTAU2DAC_FINAL",
    "DAC_MIN_COUNTS",
    "DAC_MAX_COUNTS",
    "COMPUTATION_DELAY_S",
    "add_dac",
    "add_encoder",
    "add_rounding",
    "make_quantizer",
    "make_encoder",
    "make_dac",
    "make_zoh",
    "make_delay",
    "check_period",
]

ENCODER_COUNTS_PER_REV = 4_000_000
VERTICAL_M_PER_COUNT = 0.444e-6
#: DAC counts per N m (Tables 2.1 and 6.2).
KTAU2DAC_CALCULATED = (104.5, 256.0, 339.0)
KTAU2DAC_TUNED = (118.0, 292.0, 356.0)
KTAU2DAC_MEASURED = (131.0, 283.0, 408.0)
KTAU2DAC_FINAL = (131.0, 283.0, 356.0)
DAC_MIN_COUNTS = -32768
DAC_MAX_COUNTS = 32767
#: Computation delay Tc [s]: App. M measures Td = 1/3 ms from the phase slope of the
#: (4 kHz, App. H) spectra; with Td = Tc + Ts/2 and Ts = 0.25 ms this is Tc = 5/24 ms. Our
#: assumption: the same Tc at 1 kHz, where the ZOH then adds its own Ts/2 = 0.5 ms.
COMPUTATION_DELAY_S = 1.0 / 3000.0 - 0.5 / 4000.0


def check_period(period: float, name: str = "period") -> float:
    p = float(period)
    if not math.isfinite(p) or p <= 0.0:
        raise ValueError(f"{name} must be a positive number of seconds, got {period!r}")
    return p


def _vec(name: str, value, n: int, *, positive: bool = True) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy() \
        if np.ndim(value) == 0 else np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have {n} entries, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or (positive and np.any(arr <= 0)):
        raise ValueError(f"{name} must be finite{' and positive' if positive else ''}, "
                         f"got {arr.tolist()}")
    return arr


def add_rounding(builder: DiagramBuilder, step, size: int, *, prefix: str = ""):
    """Add the rounding y = x - wrap(x, [-d/2, d/2)) = d floor(x / d + 1/2) to ``builder``.

    Three C++ leaf systems (``WrapToSystem``, a Multiplexer, a MatrixGain), added directly
    so that blocks using it stay one level deep. Returns (input ports to connect x to,
    output port y).
    """
    d = _vec("step", step, size)
    wrap = builder.AddNamedSystem(f"{prefix}wrap", WrapToSystem(size))
    for i in range(size):
        wrap.set_interval(i, -float(d[i]) / 2, float(d[i]) / 2)
    mux = builder.AddNamedSystem(f"{prefix}stack", Multiplexer([size, size]))
    out = builder.AddNamedSystem(f"{prefix}subtract",
                                 MatrixGain(np.hstack([np.eye(size), -np.eye(size)])))
    builder.Connect(wrap.get_output_port(0), mux.get_input_port(1))
    builder.Connect(mux.get_output_port(0), out.get_input_port(0))
    return [wrap.get_input_port(0), mux.get_input_port(0)], out.get_output_port(0)


def _export_fanout(builder: DiagramBuilder, ports, name: str) -> None:
    builder.ExportInput(ports[0], name)
    for p in ports[1:]:
        builder.ConnectInput(name, p)


def make_quantizer(step: float | Sequence[float], size: int = 3, *,
                   name: str = "quantizer") -> Diagram:
    """Round each entry to the nearest multiple of ``step`` (half steps round up).

    y = x - wrap(x, [-d/2, d/2)) = d floor(x / d + 1/2), from Drake's C++ ``WrapToSystem``
    (see :func:`add_rounding`). Ports: input ``x``; output ``y`` (same units as x).
    """
    b = DiagramBuilder()
    ins, out = add_rounding(b, step, size)
    _export_fanout(b, ins, "x")
    b.ExportOutput(out, "y")
    diagram = b.Build()
    diagram.set_name(name)
    return diagram


def add_encoder(builder: DiagramBuilder, counts_per_rev=ENCODER_COUNTS_PER_REV,
                size: int = 3, *, prefix: str = "") -> dict[str, Any]:
    """Add the encoders' systems to ``builder`` directly; see :func:`make_encoder`.

    Returns {"q": [input ports], "q_quantized": port, "q_counts": port}.
    """
    cpr = _vec("counts_per_rev", counts_per_rev, size)
    step = 2 * math.pi / cpr
    ins, q_quant = add_rounding(builder, step, size, prefix=f"{prefix}round_to_count_")
    counts = builder.AddNamedSystem(f"{prefix}rad_to_counts", MatrixGain(np.diag(1.0 / step)))
    builder.Connect(q_quant, counts.get_input_port(0))
    return {"q": ins, "q_quantized": q_quant, "q_counts": counts.get_output_port(0)}


def make_encoder(counts_per_rev: float | Sequence[float] = ENCODER_COUNTS_PER_REV,
                 size: int = 3, *, name: str = "quantizer") -> Diagram:
    """Incremental encoders (section 2.1): joint angle to quantised angle and counts.

    Ports: input ``q`` [rad]; outputs ``q_quantized`` [rad] and ``q_counts`` [counts].
    """
    b = DiagramBuilder()
    ports = add_encoder(b, counts_per_rev, size)
    _export_fanout(b, ports["q"], "q")
    b.ExportOutput(ports["q_quantized"], "q_quantized")
    b.ExportOutput(ports["q_counts"], "q_counts")
    diagram = b.Build()
    diagram.set_name(name)
    return diagram


def add_dac(builder: DiagramBuilder, ktau2dac_controller=KTAU2DAC_FINAL,
            ktau2dac_amplifier=None, *, size: int = 3, quantize: bool = True,
            saturate: bool = True, prefix: str = "") -> dict[str, Any]:
    """Add the DAC's systems to ``builder`` directly; see :func:`make_dac`.

    Returns {"tau_cmd": [input ports], "tau": port, "counts": port}.
    """
    kc = _vec("ktau2dac_controller", ktau2dac_controller, size)
    ka = kc if ktau2dac_amplifier is None else _vec("ktau2dac_amplifier",
                                                    ktau2dac_amplifier, size)
    to_counts = builder.AddNamedSystem(f"{prefix}tau_to_counts", MatrixGain(np.diag(kc)))
    port = to_counts.get_output_port(0)
    if quantize:
        ins, rounded = add_rounding(builder, np.ones(size), size,
                                    prefix=f"{prefix}round_to_count_")
        for p in ins:
            builder.Connect(port, p)
        port = rounded
    if saturate:
        sat = builder.AddNamedSystem(f"{prefix}saturation", Saturation(
            np.full(size, float(DAC_MIN_COUNTS)), np.full(size, float(DAC_MAX_COUNTS))))
        builder.Connect(port, sat.get_input_port(0))
        port = sat.get_output_port(0)
    to_tau = builder.AddNamedSystem(f"{prefix}counts_to_tau", MatrixGain(np.diag(1.0 / ka)))
    builder.Connect(port, to_tau.get_input_port(0))
    return {"tau_cmd": [to_counts.get_input_port(0)], "tau": to_tau.get_output_port(0),
            "counts": port}


def make_dac(ktau2dac_controller: Sequence[float] = KTAU2DAC_FINAL,
             ktau2dac_amplifier: Sequence[float] | None = None, *, size: int = 3,
             quantize: bool = True, saturate: bool = True, name: str = "dac") -> Diagram:
    """16-bit DAC between the controller's torque and the amplifier's (eq. 2.8).

    counts = sat(round(tau_cmd * Ktau2dac_controller)) in [-32768, 32767]; the amplifier
    delivers tau = counts / Ktau2dac_amplifier (default: the controller's constants).
    Ports: input ``tau_cmd`` [N m]; outputs ``tau`` [N m] and ``counts`` [DAC counts].
    """
    b = DiagramBuilder()
    ports = add_dac(b, ktau2dac_controller, ktau2dac_amplifier, size=size,
                    quantize=quantize, saturate=saturate)
    _export_fanout(b, ports["tau_cmd"], "tau_cmd")
    b.ExportOutput(ports["tau"], "tau")
    b.ExportOutput(ports["counts"], "counts")
    diagram = b.Build()
    diagram.set_name(name)
    return diagram


def make_zoh(period: float, size: int = 3, *, offset: float = 0.0,
             name: str = "zoh") -> ZeroOrderHold:
    """Zero-order hold latching its input every ``period`` s (first latch at ``offset``)."""
    zoh = ZeroOrderHold(check_period(period), size, offset)
    zoh.set_name(name)
    return zoh


def make_delay(delay_s: float, period: float, size: int = 3, *,
               name: str = "delay") -> ZeroOrderHold:
    """The computation delay Tc (App. M) of a held servo output: 0 <= Tc < period.

    A second hold that latches the servo-rate ZOH's output ``delay_s`` after each sample,
    so the value computed at t_n acts on [t_n + Tc, t_(n+1) + Tc). In the frequency domain
    this is exactly ZOH(s) e^(-s Tc).
    """
    T = check_period(period)
    tc = float(delay_s)
    if not math.isfinite(tc) or tc <= 0.0 or tc >= T:
        raise ValueError(
            f"delay_s must lie in (0, period = {T:g} s) for the delay block, got {delay_s!r} "
            "(a zero delay needs no block; delays of a whole sample or more are not supported)"
        )
    return make_zoh(T, size, offset=tc, name=name)
