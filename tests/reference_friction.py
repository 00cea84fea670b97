"""Audit 16: the arm's joint friction for the independent loop reference (tests/reference_loop.py),
written from friction.py's module docstring, not from its code.

Regularised law: Ff_i(v) = s_i(v) (fc_i + (fs_i - fc_i) exp(-(v / vs_i)^2)) + fv_i v, with
s(v) = v / eps inside |v| < eps and sign(v) outside (a ramp, continuous at +-eps), fs = fc
without a Stribeck peak. The plant feels -Ff; the decoupler adds +Ff_model(qd_ref).

Stick-slip law (bristle k, c): the deflection d integrates v; b = k d + c v, g(v) = fc +
(fs - fc) exp(-(v / vs)^2); Ff = b + fv v while |b| < g (stuck), g sign(b) + fv v otherwise
(slipping); every servo period d is put back into |k d| <= g(v).
"""

from __future__ import annotations

import math

import numpy as np


class Friction:
    """Per joint fc, fv [N m, N m s/rad], eps [rad/s], optional fs, vs (the Stribeck peak)
    and optional k, c (the bristle); ``stateful`` with a bristle."""

    def __init__(self, fc, fv, eps=1e-2, fs=None, vs=None, k=None, c=None):
        self.fc, self.fv = list(map(float, fc)), list(map(float, fv))
        self.eps = float(eps)
        self.fs = self.fc if fs is None else list(map(float, fs))
        self.vs = [1.0] * 3 if vs is None else list(map(float, vs))
        self.k = None if k is None else list(map(float, k))
        self.c = None if c is None else list(map(float, c))
        self.stateful = k is not None

    def level(self, j: int, v: float) -> float:
        return self.fc[j] + (self.fs[j] - self.fc[j]) * math.exp(-(v / self.vs[j]) ** 2)

    def sliding(self, j: int, v: float) -> float:
        """The regularised law's Ff of joint j at velocity v."""
        s = v / self.eps if abs(v) < self.eps else math.copysign(1.0, v)
        return s * self.level(j, v) + self.fv[j] * v

    def force(self, v, d) -> np.ndarray:
        out = np.zeros(3)
        for j in range(3):
            if not self.stateful:
                out[j] = self.sliding(j, v[j])
                continue
            b = self.k[j] * d[j] + self.c[j] * v[j]
            g = self.level(j, v[j])
            out[j] = (b if abs(b) < g else math.copysign(g, b)) + self.fv[j] * v[j]
        return out

    def project(self, d, v) -> np.ndarray:
        out = np.array(d, dtype=float)
        for j in range(3):
            lim = self.level(j, v[j]) / self.k[j]
            out[j] = min(max(out[j], -lim), lim)
        return out

    def __call__(self, qd_ref) -> np.ndarray:
        """The compensation: Ff(qd_ref) of the regularised law."""
        return np.array([self.sliding(j, qd_ref[j]) for j in range(3)])
