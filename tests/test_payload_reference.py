"""An independent reference for App. G.2: a payload on the end effector (eqs. G.1-G.3).

The expected values are computed here: G.1-G.3 written out; M(q) of the arm from the link
Jacobians of eq. 2.9 (link i's centre of mass at Li along its link, link 2 pointing back)
with the payload as a SEPARATE point mass at Lp along link 3 -- not merged by
Huygens-Steiner, so the merge is checked, not repeated; and the decoupling margins of an
unknown payload from the rigid closed form G(jw) = -M_plant^-1 M_model / w^2 (computed
torque with q' = 0), over the 512 sign corners of App. G.1 done by brute force. The payload
distances are other than the default R3 = 0.25 m.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from scara_drake.analysis import decoupling as dec
from scara_drake.parameters import ScaraParameters
from scara_drake.systems.plant import make_plant, scara_indices
from scara_drake.systems.vertical import payload_bps_matrices

NOM = ScaraParameters.nominal()
PAYLOADS = (0.1, 0.2, 0.3, 0.4, 0.5)
DISTANCES = (0.12, 0.18, 0.31)


def _mass_matrix(q, links, point_masses=()):
    """Planar M(q) = sum m J_v^T J_v + I a a^T (eq. 2.9's geometry); ``links`` =
    [(m, I, L)] * 3 about each centre of mass, ``point_masses`` = [(m, Lp)] on link 3."""
    q1, q2, q3 = q
    a1, a12, a123 = q1, q1 + q2, q1 + q2 + q3
    R1, R2 = NOM.R1, NOM.R2

    def jac(link, dist):
        # d/dq of the point's (x, y); columns q1, q2, q3
        if link == 0:
            return dist * np.array([[-math.sin(a1), 0, 0], [math.cos(a1), 0, 0]])
        j1 = R1 * np.array([[-math.sin(a1), 0, 0], [math.cos(a1), 0, 0]])
        if link == 1:               # x2 = x1 - dist cos(q1 + q2)
            return j1 + dist * np.array([[math.sin(a12), math.sin(a12), 0],
                                         [-math.cos(a12), -math.cos(a12), 0]])
        j2 = j1 + R2 * np.array([[math.sin(a12), math.sin(a12), 0],
                                 [-math.cos(a12), -math.cos(a12), 0]])
        return j2 + dist * np.array([[-math.sin(a123)] * 3, [math.cos(a123)] * 3])

    axes = (np.array([1.0, 0, 0]), np.array([1.0, 1, 0]), np.array([1.0, 1, 1]))
    M = np.zeros((3, 3))
    for i, (m, inertia, L) in enumerate(links):
        J = jac(i, L)
        M += m * J.T @ J + inertia * np.outer(axes[i], axes[i])
    for m, lp in point_masses:
        J = jac(2, lp)
        M += m * J.T @ J
    return M


def _links(p: ScaraParameters):
    return [(p.m1, p.I1, p.L1), (p.m2, p.I2, p.L2), (p.m3, p.I3, p.L3)]


def _drake_mass_matrix(params: ScaraParameters, q) -> np.ndarray:
    plant = make_plant(params, vertical="clamped")
    ix = scara_indices(plant)
    ctx = plant.CreateDefaultContext()
    x = np.zeros(plant.num_positions())
    x[list(ix.q_revolute)] = q
    plant.SetPositions(ctx, x)
    v = list(ix.v_revolute)
    return plant.CalcMassMatrix(ctx)[np.ix_(v, v)]


@pytest.mark.parametrize("mp", PAYLOADS)
@pytest.mark.parametrize("lp", DISTANCES)
def test_g1_g3_parameters(mp, lp):
    p = NOM.with_payload(mp, lp)
    m3p = NOM.m3 + mp                                               # G.1
    l3p = (NOM.m3 * NOM.L3 + lp * mp) / m3p                         # G.2
    i3p = NOM.I3 + NOM.m3 * NOM.L3 ** 2 + mp * lp ** 2 - m3p * l3p ** 2   # G.3
    assert p.m3 == pytest.approx(m3p, rel=1e-15)
    assert p.L3 == pytest.approx(l3p, rel=1e-14)
    assert p.I3 == pytest.approx(i3p, rel=1e-12)
    # the parallel-axis form of the same: I3p = I3 + m3 (L3 - L3p)^2 + mp (Lp - L3p)^2
    assert p.I3 == pytest.approx(NOM.I3 + NOM.m3 * (NOM.L3 - l3p) ** 2
                                 + mp * (lp - l3p) ** 2, rel=1e-12)
    # the rest is untouched; the vertical axis carries the payload too
    for f in ("m1", "I1", "L1", "m2", "I2", "L2", "R1", "R2", "R3"):
        assert getattr(p, f) == getattr(NOM, f)
    assert p.vertical_mass == pytest.approx(NOM.vertical_mass + mp, rel=1e-15)


@pytest.mark.parametrize("mp", (0.1, 0.5))
@pytest.mark.parametrize("lp", DISTANCES)
def test_mass_matrix_equals_arm_plus_a_separate_point_mass(mp, lp):
    rng = np.random.default_rng(int(100 * lp + 10 * mp))
    params = NOM.with_payload(mp, lp)
    a0, da = payload_bps_matrices(NOM, lp)
    a = a0 + mp * da
    for q in [np.zeros(3), np.full(3, math.pi), *rng.uniform(-math.pi, math.pi, (4, 3))]:
        mine = _mass_matrix(q, _links(NOM), [(mp, lp)])
        # M(q) of the merged link 3 (G.1-G.3), of the Drake plant and of the BPS (C.2)
        np.testing.assert_allclose(_mass_matrix(q, _links(params)), mine, rtol=1e-12,
                                   atol=1e-15)
        np.testing.assert_allclose(_drake_mass_matrix(params, q), mine, rtol=1e-10,
                                   atol=1e-12)
        c2, c3, c23 = math.cos(q[1]), math.cos(q[2]), math.cos(q[1] + q[2])
        # eq. C.2 with the notes' signs: link 2 points back, so a2 enters with -cos q2
        m11 = a[0] - 2 * a[1] * c2 + 2 * a[2] * c23 - 2 * a[3] * c3 + a[4] + a[5]
        assert m11 == pytest.approx(mine[0, 0], rel=1e-12)
        assert a[5] == pytest.approx(mine[2, 2], rel=1e-12)          # a6 = I3 + m3 L3^2


def _corner_margins(plant_params, model_params, q, error, input_joint):
    """Min over the 512 corners of min_{j != i} |P_ii| / |P_ji| [dB], P = M^-1 M_hat."""
    M = _mass_matrix(q, _links(plant_params))
    Minv = np.linalg.inv(M)
    worst = math.inf
    for signs in itertools.product((-1.0, 1.0), repeat=9):
        s = np.array(signs)
        m1, i1, l1, m2, i2, l2, m3, i3, l3 = (np.array([
            model_params.m1, model_params.I1, model_params.L1, model_params.m2,
            model_params.I2, model_params.L2, model_params.m3, model_params.I3,
            model_params.L3]) * (1 + error * s))
        P = Minv @ _mass_matrix(q, [(m1, i1, l1), (m2, i2, l2), (m3, i3, l3)])
        i = input_joint
        for j in range(3):
            if j != i:
                worst = min(worst, 20 * math.log10(abs(P[i, i]) / abs(P[j, i])))
    return worst


@pytest.mark.parametrize(("mp", "lp", "error"), [(0.1, 0.18, 0.0), (0.5, 0.31, 0.0),
                                                 (0.3, 0.12, 0.05), (0.5, 0.31, 0.05)])
def test_unknown_payload_decoupling_margins_match_the_brute_force_corners(mp, lp, error):
    """Extended configuration (Table G.3's), payload unknown to the decoupler; the
    library's batched worst case against our 512-corner brute force on our own M(q):
    equal to 1e-9 dB (both are the same rigid closed form, evaluated independently)."""
    q = dec.REPORT_CONFIGURATIONS["extended [pi pi pi]"]
    plant = NOM.with_payload(mp, lp)
    for i in range(3):
        r = dec.worst_case_decoupling(error, q, params=plant, model_params=NOM,
                                      input_joint=i, check_interior=False,
                                      executor="serial")
        mine = _corner_margins(plant, NOM, q, error, i)
        assert float(r.margin_db) == pytest.approx(mine, abs=1e-9)
    if error == 0.0:
        # the velocity gain of the perfect model: |G_ji| = |P_ji| / w at 10 Hz
        w = 2 * math.pi * 10.0
        P = np.linalg.inv(_mass_matrix(q, _links(plant))) @ _mass_matrix(q, _links(NOM))
        r = dec.worst_case_decoupling(0.0, q, params=plant, model_params=NOM,
                                      check_interior=False, executor="serial")
        np.testing.assert_allclose(r.velocity_gains_db, 20 * np.log10(np.abs(P) / w),
                                   atol=1e-9)
