"""What :func:`scara_drake.simulate` keeps of a run's log: the signals derived from the
logged ones, and the cut of a diverged record at its first safety stop (audit 13)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .systems.actuators import DEFAULT_MOTOR

__all__ = ["derived_signals", "before_first_stop"]


def derived_signals(closed_loop: Any, sig: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Signals that follow exactly from logged ones (kept out of the per-sample logger):
    the amplifier's torque tau = counts / Ktau2dac_amplifier and the encoder counts. With
    section 3.3's DC motors the DAC carries volts: tau = K_t i, the motors' torque at the
    sample (until audit 13 counts / Ktau2dac, a voltage read as a torque)."""
    opts = closed_loop.options
    out = {}
    if opts.quantize:
        out["q_counts"] = np.round(sig["q"] * opts.encoder_counts_per_rev / (2 * math.pi))
    cfg = getattr(closed_loop, "config", None)
    if cfg is not None and cfg.actuators.kind == "dc_motor" and "current" in sig:
        motor = cfg.actuators.motor if cfg.actuators.motor is not None else DEFAULT_MOTOR
        out["tau"] = sig["current"] * np.asarray(motor.torque_constant, dtype=float)
        return out
    k_amp = np.asarray(opts.ktau2dac_amplifier if opts.ktau2dac_amplifier is not None
                       else opts.ktau2dac_controller, dtype=float)
    out["tau"] = sig["dac_counts"] / k_amp
    return out


def before_first_stop(closed_loop: Any, t: np.ndarray, sig: dict[str, np.ndarray]
                      ) -> np.ndarray:
    """True for the samples up to and including the first one at a stopper (|q_true| >=
    q_limit) or beyond the error bound (|q_ref - q| > ``error_bound_rad``), every sample
    when there is none. A diverged run's record ends there: a chunk that found the state
    non-finite after such a stop kept the runaway past it (1e147 rad), where a shorter
    ``check_interval_s`` stopped the same run at that sample."""
    with np.errstate(invalid="ignore"):
        stop = np.any(np.abs(sig["q_true"]) >= closed_loop.plant_params.q_limit, axis=1) | \
            np.any(np.abs(sig["q_ref"] - sig["q"]) > closed_loop.options.error_bound_rad,
                   axis=1)
    if not stop.any():
        return np.ones(t.size, dtype=bool)
    return np.arange(t.size) <= int(np.argmax(stop))
