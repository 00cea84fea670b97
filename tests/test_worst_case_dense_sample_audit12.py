"""Audit 12: App. G's worst-case 7 % model error (analysis.decoupling.worst_case_decoupling)
against a dense seeded sample of the error box, on a mass matrix of our own (a planar
three-link arm, sum m Jv^T Jv + I Jw^T Jw, checked against Drake's CalcMassMatrix).

Rigid decoupled plant at 10 Hz (the tables' question, and what ``worst_case_model`` uses):
the 512 corners hold the worst case -- no point of 60 000 uniform samples or of 60 000
near-corner samples (each coordinate at a bound with probability 0.8) is below it. With the
flexible modes and frequencies near them, an interior point can be worse (0.07-0.11 dB at
[0, 2.6, 1.4]); the interior search reports that (``interior_worse``)."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from scara_drake import ScaraParameters
from scara_drake.analysis.decoupling import corner_signs, worst_case_decoupling
from scara_drake.analysis.decoupling.frf import _add_decoupled_scara
from scara_drake.systems.flexible import default_flexible_model

E = 0.07


def _own_mass(v, R1, R2, q):
    """M(q) [n, 3, 3] for inertial vectors v [n, 9] (m1 I1 L1 m2 I2 L2 m3 I3 L3): link 2
    points back from joint 2 (angle q2 + pi), the third link's centre of mass at -L3."""
    v = np.atleast_2d(v)
    m, inertia = v[:, [0, 3, 6]], v[:, [1, 4, 7]]
    L = v[:, [2, 5, 8]] * np.array([1.0, 1.0, -1.0])
    th = np.cumsum(np.asarray(q, dtype=float) + np.array([0.0, np.pi, 0.0]))
    perp = np.stack([-np.sin(th), np.cos(th)], axis=1)          # [3 links, 2]
    M = np.zeros((v.shape[0], 3, 3))
    for i in range(3):
        cols = []
        for k in range(i + 1):
            c = sum(R * perp[ll] for ll, R in list(enumerate((R1, R2)))[k:i])
            cols.append(c + L[:, i:i + 1] * perp[i])
        for k in range(i + 1):
            for kk in range(i + 1):
                M[:, k, kk] += m[:, i] * np.sum(cols[k] * cols[kk], axis=1) + inertia[:, i]
    return M


def _drake_mass(p, q):
    builder = DiagramBuilder()
    plant, _, _ = _add_decoupled_scara(builder, p, p)
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, q)
    return plant.CalcMassMatrix(ctx)


def _margins(p, q, S, freqs=None, flexible=None):
    """min over inputs i, outputs j != i (and frequencies) of |G_ii| / |G_ji| [dB] for the
    model p.perturbed(E, s) of every row s of S; G = (G_flex - M^-1 / w^2) M_hat."""
    M = _own_mass(p.inertial_vector(), p.R1, p.R2, q)[0]
    Mh = _own_mass(p.inertial_vector() * (1 + E * S), p.R1, p.R2, q)
    f = np.array([10.0]) if freqs is None else np.asarray(freqs)
    w = 2 * np.pi * f
    base = -np.linalg.inv(M)[None] / (w ** 2)[:, None, None] + 0j
    if flexible is not None:
        s = 1j * w
        for i, name in enumerate(("shoulder", "elbow", "wrist")):
            for mode in flexible.modes.get(name, ()):
                wn = 2 * np.pi * mode.freq_hz
                base[:, i, i] += mode.participation / flexible.reference_inertia[name] / (
                    s * s + 2 * mode.damping * wn * s + wn * wn)
    A = np.abs(np.einsum("fab,nbc->nfac", base, Mh))
    r = [20 * np.log10(A[..., i, i] / A[..., j, i]) for i in range(3) for j in range(3)
         if j != i]
    return np.min(np.min(r, axis=0), axis=1)


def test_our_mass_matrix_is_drakes():
    p = ScaraParameters.nominal()
    for q, s in (([0.4, 1.1, -0.7], 0), ([0.0, 2.6, 1.4], 1)):
        pm = p.perturbed(E, np.random.default_rng(s).uniform(-1, 1, 9))
        assert _own_mass(pm.inertial_vector(), p.R1, p.R2, q)[0] == pytest.approx(
            _drake_mass(pm, np.array(q)), rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("q", [[0.4, 1.1, -0.7], [0.0, 2.6, 1.4]])
def test_the_corners_hold_the_worst_case_of_a_dense_sample(q):
    p = ScaraParameters.nominal()
    wc = worst_case_decoupling(E, q, check_interior=False, executor="serial")
    assert _margins(p, q, corner_signs()) == pytest.approx(wc.all_margins_db, abs=1e-9)
    rng = np.random.default_rng(1212)
    uniform = rng.uniform(-1, 1, (60_000, 9))
    near = np.sign(rng.uniform(-1, 1, (60_000, 9)))
    inside = rng.random(near.shape) < 0.2
    near[inside] = rng.uniform(-1, 1, inside.sum())
    for S in (uniform, near):
        assert _margins(p, q, S).min() >= wc.margin_db - 1e-9


def test_near_a_mode_an_interior_point_is_worse_and_the_interior_search_says_so():
    p, q = ScaraParameters.nominal(), [0.0, 2.6, 1.4]
    f = [10.0, 50.0, 75.0, 130.0]
    fm = default_flexible_model(p)
    wc = worst_case_decoupling(E, q, freq_hz=f, flexible=True, executor="serial")
    assert _margins(p, q, corner_signs(), f, fm) == pytest.approx(wc.all_margins_db, abs=1e-9)
    sample = _margins(p, q, np.random.default_rng(12).uniform(-1, 1, (30_000, 9)), f, fm)
    assert sample.min() < wc.margin_db - 0.05            # the corners miss it ...
    assert wc.interior_worse                             # ... and the search reports it
    assert wc.interior_margin_db <= sample.min() + 1e-9
