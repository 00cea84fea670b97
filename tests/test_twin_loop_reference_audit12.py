"""Audit 12: the public loop analysis on the twin (``calibration.twin_loop_options()``) at a
configuration other than the defaults, against a sampled-data loop of our own: Drake's
CalcMassMatrix of the twin's plant and decoupler model, the rigid ``M^-1 g M_hat / s^2`` plus
the twin's modes ``sum p / J / (s^2 + 2 zeta w s + w^2)`` on the torque ``g M_hat u`` (g the
DAC ratio Ktau2dac_controller / Ktau2dac_amplifier), discretised exactly for the ZOH with the
fractional computation delay (x+ = e^{AT} x + Gamma_1 u_k + Gamma_0 u_{k-1}), closed by the
PD of eq. 5.2 (backward-difference derivative, eq. 4.4's Kp = wd^2, Kd = 2 zeta wd)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from scipy.linalg import expm
from scipy.optimize import brentq

from scara_drake import constants
from scara_drake.analysis import open_loop
from scara_drake.analysis.decoupling.frf import _add_decoupled_scara
from scara_drake.calibration import twin_loop_options
from scara_drake.gains import REPORT_GAINS
from scara_drake.loop_config import HardwareConfig

T = 1e-3
Q = np.array([0.4, 1.1, -0.7])
F = np.array([1.0, 6.0, 30.0, 82.0, 140.0, 300.0])


def _mass(p, q):
    builder = DiagramBuilder()
    plant, _, _ = _add_decoupled_scara(builder, p, p)
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, q)
    return plant.CalcMassMatrix(ctx)


@pytest.fixture(scope="module")
def own():
    o = twin_loop_options()
    M, Mh = _mass(o["plant_params"], Q), _mass(o["model_params"], Q)
    g = np.array(HardwareConfig().ktau2dac_controller) / np.array(o["ktau2dac_amplifier"])
    tau = np.diag(g) @ Mh
    fm = o["flexible"]
    modes = [(i, 2 * math.pi * m.freq_hz, m.damping, m.participation
              / fm.reference_inertia[name])
             for i, name in enumerate(("shoulder", "elbow", "wrist")) for m in fm.modes[name]]
    n = 6 + 2 * len(modes)
    A, B, C = np.zeros((n, n)), np.zeros((n, 3)), np.zeros((3, n))
    A[:3, 3:6], B[3:6], C[:, :3] = np.eye(3), np.linalg.solve(M, tau), np.eye(3)
    for k, (i, w, z, pp) in enumerate(modes):
        s = 6 + 2 * k
        A[s, s + 1], A[s + 1, s], A[s + 1, s + 1] = 1.0, -w * w, -2 * z * w
        B[s + 1], C[i, s] = pp * tau[i], 1.0

    def gamma(t):
        E = expm(np.block([[A, B], [np.zeros((3, n + 3))]]) * t)
        return E[:n, :n], E[:n, n:]
    tc = constants.COMPUTATION_DELAY_S
    Phi, _ = gamma(T)
    E1, G1 = gamma(T - tc)
    _, Gtc = gamma(tc)
    G0 = E1 @ Gtc
    gains = REPORT_GAINS["pd"]
    wd = 2 * math.pi * np.array(gains.wd_hz)
    kp, kd = wd ** 2, 2 * np.array(gains.zeta) * wd

    def L(f):
        """[len(f), 3, 3] open loop C(z) P(z) of the PD (the minus of e = r - q in C)."""
        out = []
        for x in np.atleast_1d(f):
            z = np.exp(2j * math.pi * x * T)
            P = C @ np.linalg.solve(z * np.eye(n) - Phi, G1 + G0 / z)
            out.append(np.diag(kp + kd * (1 - 1 / z) / T) @ P)
        return np.array(out)
    return L, open_loop(Q, outer_loop="pd", **o)


def test_the_twins_loop_is_our_own_sampled_data_loop(own):
    L, la = own
    lib = -np.einsum("fij,fjk->fik", la.controller.frf(F), la.plant.frf(F))
    ref = L(F)
    assert np.max(np.abs(lib - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_the_twins_pd_margins_are_our_loops_crossings(own):
    """Each joint's crossover, phase margin, every phase crossing's gain margin and the -3 dB
    bandwidth solved with brentq on our loop (around the library's reading)."""
    L, la = own
    for j, jl in enumerate(la.joints):
        m = jl.margins

        def Lj(x, j=j):
            return L(np.array([x]))[0, j, j]

        def root(fun, x0):
            return math.exp(brentq(lambda y: fun(math.exp(y)), math.log(x0) - 0.02,
                                   math.log(x0) + 0.02, xtol=1e-14))
        fc = root(lambda x: math.log(abs(Lj(x))), m.crossover_hz)
        assert m.crossover_hz == pytest.approx(fc, rel=1e-8)
        assert m.phase_margin_deg == pytest.approx(
            180 + math.degrees(np.angle(Lj(fc))), abs=1e-6)
        assert len(m.crossovers_hz) == 1
        for fp, gm in zip(m.phase_crossovers_hz, m.gain_margins_db, strict=True):
            x = root(lambda x: np.imag(Lj(x)), fp)          # angle L = +-180: Im L = 0
            assert np.real(Lj(x)) < 0
            assert fp == pytest.approx(x, rel=1e-8)
            assert gm == pytest.approx(-20 * math.log10(abs(Lj(x))), abs=1e-7)
        bw = root(lambda x: abs(Lj(x) / (1 + Lj(x))) - 2 ** -0.5, jl.bandwidth_hz)
        assert jl.bandwidth_hz == pytest.approx(bw, rel=1e-8)
        assert m.delay_margin_s == pytest.approx(m.phase_margin_deg / (360 * fc), rel=1e-8)
