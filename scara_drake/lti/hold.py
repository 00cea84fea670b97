"""Exact sampled-data equivalents of continuous LTI dynamics behind the servo hold.

The servo loop (section 5.2, App. M) holds each torque from its actuation instant nT on and
reads the encoders the computation delay Tc before each actuation. Two exact discretisations
of that timing, both built on :func:`scara_drake.lti.model.hold_integrals` (the project's
one ZOH-by-``expm``):

* :func:`sampled_plant` -- a plant whose output is sampled at t_n and whose input acts Tc
  later: the modified z-transform of ZOH(s) e^{-s Tc} P(s) (the loop-shaping view);
* :func:`sampled_read_ahead` -- a plant whose input switches at nT and whose output is read
  Tc before the NEXT actuation instant (the simulation view: the flexible modes' deflection
  that the encoders see, :mod:`scara_drake.systems.flexible`).

python-control has no fractional-delay ZOH equivalent, which is why these stay ours.
"""

from __future__ import annotations

import math

import numpy as np

from ..validators import number_or_nan
from .model import LinearModel, hold_integrals

__all__ = ["hold_integrals", "sampled_plant", "sampled_read_ahead"]


def sampled_plant(plant: LinearModel, period: float, delay_s: float = 0.0) -> LinearModel:
    """Exact discrete equivalent of a continuous plant behind the servo hold and delay.

    The input u[n] computed at t_n acts on [t_n + Tc, t_{n+1} + Tc) (ZOH plus computation
    delay Tc = ``delay_s`` < T, App. M). States [x; u_prev]:

        x[n+1] = Phi x[n] + G1 u[n-1] + G0 u[n],   y[n] = C x[n] + D u[n-1]

    with G1 = e^{A (T - Tc)} int_0^Tc e^{A s} ds B and G0 = int_0^(T-Tc) e^{A s} ds B. For
    Tc = 0 this is the ZOH equivalent (no extra states). y is sampled at t_n.
    """
    if plant.dt is not None:
        raise ValueError("sampled_plant needs a continuous plant")
    T = number_or_nan(period)
    tc = number_or_nan(delay_s)
    if not (T > 0 and 0.0 <= tc < T):
        raise ValueError(f"need 0 <= delay_s < period, got delay_s={delay_s!r}, "
                         f"period={period!r}")
    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    n, m = B.shape
    phi_T, gam_T = hold_integrals(A, B, T)
    if tc == 0.0:
        return LinearModel(phi_T, gam_T, C, D, dt=T, input_names=plant.input_names,
                           output_names=plant.output_names)
    phi_rest, g0 = hold_integrals(A, B, T - tc)
    _, g_tc = hold_integrals(A, B, tc)
    g1 = phi_rest @ g_tc
    Ad = np.block([[phi_T, g1], [np.zeros((m, n)), np.zeros((m, m))]])
    Bd = np.vstack([g0, np.eye(m)])
    Cd = np.hstack([C, D])
    Dd = np.zeros_like(D)
    return LinearModel(Ad, Bd, Cd, Dd, dt=T, input_names=plant.input_names,
                       output_names=plant.output_names)


def sampled_read_ahead(model: LinearModel, period: float, delay_s: float = 0.0):
    """Exact sampled dynamics read ``delay_s`` = Tc before the next actuation instant.

    The input u[n] switches at the actuation instants nT and is held; with x[n] the state at
    nT::

        x[n+1] = Phi(T) x[n] + Gamma(T) u[n]
        y[n]   = C Phi(T - Tc) x[n] + C Gamma(T - Tc) u[n]

    so y[n] is the output at (n+1) T - Tc, exact for the held input (Phi(t) = e^{A t},
    Gamma(t) = int_0^t e^{A s} ds B). Returns the matrices (Ad, Bd, Cd, Dd).
    """
    T = number_or_nan(period)
    tc = number_or_nan(delay_s)
    if not (math.isfinite(T) and T > 0):
        raise ValueError(f"period must be a positive number of seconds, got {period!r}")
    if not (math.isfinite(tc) and 0.0 <= tc < T):
        raise ValueError(f"delay_s must lie in [0, period = {T:g} s), got {delay_s!r}")
    A, B, C = np.asarray(model.A), np.asarray(model.B), np.asarray(model.C)
    phi_T, gam_T = hold_integrals(A, B, T)
    phi_r, gam_r = hold_integrals(A, B, T - tc)
    return phi_T, gam_T, C @ phi_r, C @ gam_r
