"""open_loop's closed-loop bandwidth is the half-power point |T| = 1/sqrt 2 (-3.0103 dB).

Independent loop: with a perfect decoupler and no modes each joint is 1/s^2 behind the hold,
its input Tc late. Sampled at the servo instants, x = [q, qd] moves over one period T as
x+ = Phi x + G1 u[n-1] + G0 u[n] with Phi = [[1, T], [0, 1]], a = T - Tc,
G0 = [a^2 / 2, a], G1 = Phi(a) [Tc^2 / 2, Tc] = [Tc^2 / 2 + a Tc, Tc], so
P(z) = c (zI - Phi)^-1 (G0 + G1 / z), and eq. 5.2's PD with the backward difference is
C(z) = kp + kd (1 - 1/z) / T. The bandwidth is where |L / (1 + L)| = 1/sqrt 2 (brentq).
Until 2026-12-24 open_loop's JointLoop took -3.0000 dB instead: 0.15 % low on Table I's pd,
and unequal to its own margins' (and an arm's) half-power bandwidth.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from scara_drake.analysis import open_loop
from scara_drake.gains import OuterLoopGains

RATE, TC = 2000.0, 0.1e-3


def _L(f: float, wd_hz: float, zeta: float) -> complex:
    T = 1.0 / RATE
    z = np.exp(2j * math.pi * f * T)
    a = T - TC

    def through(gq: float, gv: float) -> complex:     # c (zI - Phi)^-1 [gq, gv]
        return gq / (z - 1) + T * gv / (z - 1) ** 2

    P = through(a * a / 2, a) + through(TC * TC / 2 + a * TC, TC) / z
    w = 2 * math.pi * wd_hz
    return complex((w * w + 2 * zeta * w * (1 - 1 / z) / T) * P)


def test_bandwidth_is_the_half_power_point_of_the_sampled_loop():
    g = OuterLoopGains(wd_hz=(9.0, 6.5, 11.0), zeta=(0.8, 1.0, 1.3))
    la = open_loop((0.4, 1.9, -0.8), outer_loop="pd", gains=g, flexible=False,
                   sample_rate_hz=RATE, delay_s=TC)
    for j, jl in enumerate(la.joints):
        def t_minus_half(f, j=j):
            L = _L(f, g.wd_hz[j], g.zeta[j])
            return abs(L / (1 + L)) - 2 ** -0.5
        ref = brentq(t_minus_half, 0.5 * g.wd_hz[j], 0.49 * RATE, xtol=1e-12)
        assert jl.bandwidth_hz == pytest.approx(ref, rel=2e-5)
        assert jl.bandwidth_hz == pytest.approx(jl.margins.bandwidth_hz, rel=1e-12)
        assert jl.as_dict()["bandwidth_hz"] == jl.bandwidth_hz
