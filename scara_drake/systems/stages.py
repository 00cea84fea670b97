"""Builder stages of the hardware boundary (Fig. 5.2), shared by the arm's closed loop
(:mod:`scara_drake.diagrams`) and the vertical stage's (:mod:`scara_drake.vertical`).

Each stage adds named blocks of :mod:`scara_drake.systems.hardware` to a ``DiagramBuilder``
and returns the ports it made; ``prefix`` names a second copy in the same diagram (the arm's
vertical axis: ``vertical_dac``, ``vertical_zoh``, ``vertical_delay``, ...).

* :func:`add_held_dac` -- DAC (eq. 2.8) -> zero-order hold at the servo rate (section 5.2).
* :func:`add_encoder` -- the encoders' quantiser (section 2.1).
* :func:`add_axis_sample` -- one prismatic axis read the computation delay Tc before the
  actuation instant (App. M), as :func:`scara_drake.systems.hardware.make_delay` reads the
  revolute joints.
* :func:`add_logger` -- one Multiplexer ``log_signals`` and one logger ``log`` at the servo
  rate for every logged signal (one publish per sample instead of one per signal).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import (
    Demultiplexer,
    LogVectorOutput,
    MatrixGain,
    Multiplexer,
    VectorLogSink,
    ZeroOrderHold,
)

from ..constants import SERVO_PERIOD_S
from .hardware import check_read_back_delay, make_dac, make_quantizer, make_zoh

__all__ = ["add_axis_sample", "add_encoder", "add_held_dac", "add_logger"]


def add_held_dac(builder: DiagramBuilder, ktau2dac_controller: Sequence[float],
                 ktau2dac_amplifier: Sequence[float] | None = None, *, size: int,
                 period: float, quantize: bool, saturate: bool, prefix: str = ""
                 ) -> tuple[Diagram, ZeroOrderHold]:
    """``dac`` (eq. 2.8: rounding and 16-bit saturation when ``quantize`` / ``saturate``)
    -> ``zoh`` (held from each actuation instant, section 5.2). Returns (dac, zoh): the
    command goes into the DAC's ``tau_cmd``, the held value leaves the hold."""
    dac = builder.AddSystem(make_dac(ktau2dac_controller, ktau2dac_amplifier, size=size,
                                     quantize=quantize, saturate=saturate,
                                     name=f"{prefix}dac"))
    zoh = builder.AddSystem(make_zoh(period, size, name=f"{prefix}zoh"))
    builder.Connect(dac.GetOutputPort("tau"), zoh.get_input_port())
    return dac, zoh


def add_encoder(builder: DiagramBuilder, q: OutputPort, step: float, size: int, *,
                name: str = "quantizer", counts: bool = False) -> OutputPort:
    """The encoders' quantiser (section 2.1) on ``q``; returns the quantised reading."""
    enc = builder.AddSystem(make_quantizer(step, size, counts=counts, name=name))
    builder.Connect(q, enc.GetInputPort("q"))
    return enc.GetOutputPort("q_quantized")


def add_axis_sample(builder: DiagramBuilder, plant: MultibodyPlant, *, q_index: int,
                    v_index: int, delay_s: float, period: float = SERVO_PERIOD_S,
                    prefix: str = "") -> dict[str, OutputPort]:
    """One axis read Tc = ``delay_s`` before the actuation instant (App. M):
    z(nT - Tc) = z - Tc z' + Tc^2 / 2 z'' (exact to Tc^3 / 6 times the jerk under the held
    force), from the plant state and acceleration: ``{prefix}measurement_inputs`` ->
    ``{prefix}delay`` (``{prefix}measurement`` when Tc = 0) -> ``{prefix}measurement_split``.
    Returns the ports z_measured (the reading at the sample), z_true, zd_true (the axis at
    the actuation instant).

    ``period`` [s] is the servo period T (1 ms default): the read-back assumes the force
    held since (n-1)T, so 0 <= Tc < T is required, as :func:`scara_drake.systems.hardware.
    make_delay` requires it of the revolute joints; a longer delay (or a delay that is no
    number, text included) is a ValueError.
    """
    tc = check_read_back_delay(delay_s, period, "the read-back z - Tc z' + Tc^2/2 z'' "
                               "assumes the force held over the last period")
    nq, nv = plant.num_positions(), plant.num_velocities()
    G = np.zeros((3, nq + nv + nv))
    G[0, q_index] = 1.0
    G[0, nq + v_index] = -tc
    G[0, nq + nv + v_index] = tc * tc / 2
    G[1, q_index] = 1.0
    G[2, nq + v_index] = 1.0
    mux = builder.AddNamedSystem(f"{prefix}measurement_inputs", Multiplexer([nq + nv, nv]))
    builder.Connect(plant.get_state_output_port(), mux.get_input_port(0))
    builder.Connect(plant.get_generalized_acceleration_output_port(), mux.get_input_port(1))
    meas = builder.AddNamedSystem(f"{prefix}delay" if tc > 0 else f"{prefix}measurement",
                                  MatrixGain(G))
    builder.Connect(mux.get_output_port(0), meas.get_input_port(0))
    split = builder.AddNamedSystem(f"{prefix}measurement_split", Demultiplexer(3, 1))
    builder.Connect(meas.get_output_port(0), split.get_input_port(0))
    return {"z_measured": split.get_output_port(0), "z_true": split.get_output_port(1),
            "zd_true": split.get_output_port(2)}


def add_logger(builder: DiagramBuilder, signals: Mapping[str, OutputPort], period: float
               ) -> tuple[VectorLogSink, dict[str, slice]]:
    """``log_signals`` (one Multiplexer of every signal, in order) -> ``log`` (one
    VectorLogSink at ``period``). Returns (logger, {name: rows of the log})."""
    names = list(signals)
    sizes = [signals[n].size() for n in names]
    mux = builder.AddNamedSystem("log_signals", Multiplexer(sizes))
    slices, off = {}, 0
    for k, n in enumerate(names):
        builder.Connect(signals[n], mux.get_input_port(k))
        slices[n] = slice(off, off + sizes[k])
        off += sizes[k]
    logger = LogVectorOutput(mux.get_output_port(0), builder, period)
    logger.set_name("log")
    return logger, slices
