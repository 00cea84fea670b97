"""The twin's friction bounds on the coupled arm (calibration/effects.py; docs/calibration.md,
"The friction bounds on the coupled arm").

Independent references written here: the decoupler's (M_hat^-1)_jj at section 4.2's four
configurations for the viscous bound (4 dB of section 6.1 at 1 Hz), and the regularised
law's damper on a 2-degree grid (the library's is 5 degrees) of every plant between Table
2.2's columns for the Coulomb caps: the eigenvalues of M^-1 C, all joints at rest at once.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from scara_drake.calibration import effects as eff
from scara_drake.configurations import CONFIGURATIONS
from scara_drake.dynamics import mass_matrix
from scara_drake.identification.model import (
    TABLE_2_2_SOLIDEDGE,
    TABLE_2_2_SPECTRA_FIT,
    spectra_fit_parameters,
)
from scara_drake.parameters import REVOLUTE_JOINTS
from scara_drake.systems.friction import (
    JointFriction,
    check_rk2_stable,
    fastest_coupled_rate,
)

H, EPS = 1e-3, 1e-2
PLANTS = [(1 - b) * np.asarray(TABLE_2_2_SOLIDEDGE) + b * np.asarray(TABLE_2_2_SPECTRA_FIT)
          for b in (0.0, 0.25, 0.5, 0.75, 1.0)]
G = np.linspace(-math.pi, math.pi, 181)
Q = np.array([[0.0, a, b] for a in G for b in G])
INV = np.concatenate([np.linalg.inv(mass_matrix(Q, p)) for p in PLANTS])


def _fastest(slope) -> float:
    """max over the grid and plants of the largest eigenvalue of M^-1 diag(slope) [1/s]."""
    return max(np.linalg.eigvals(m * np.asarray(slope)[None, :]).real.max() for m in INV)


def test_the_viscous_bound_is_4_db_at_1_hz_on_the_decoupled_plant():
    # fv enters joint j's decoupled plant as 1 / (s^2 + fv (M_hat^-1)_jj s): 4 dB below
    # 1 / s^2 at w where fv (M_hat^-1)_jj / w = sqrt(10^0.4 - 1)
    a = spectra_fit_parameters().bps()
    inv = np.array([np.diag(np.linalg.inv(mass_matrix(np.asarray(q, float), a)))
                    for q in CONFIGURATIONS.values()]).max(axis=0)
    for j, name in enumerate(REVOLUTE_JOINTS):
        fv = eff.EFFECTS[f"viscous_{name}"].high
        w = 2 * math.pi
        drop = 20 * math.log10(abs(1 / (1j * w) ** 2) / abs(1 / ((1j * w) ** 2
                                                                + fv * inv[j] * 1j * w)))
        assert drop == pytest.approx(4.0, abs=1e-9)
        assert fv == eff.viscous_cap(name)
    got = [eff.EFFECTS[f"viscous_{n}"].high for n in REVOLUTE_JOINTS]
    np.testing.assert_allclose(got, [1.674, 0.290, 0.132], atol=1e-3)
    # the single-joint 1 / M_jj the bound had until session 21 was 1.13 / 4.86 / 1.46 wider
    old = [1.889, 1.405, 0.193]
    assert all(o > 1.1 * g for o, g in zip(old, got, strict=True))


def test_the_starts_are_those_of_every_fit_since_2026_12_23():
    for name, fc, fv in zip(REVOLUTE_JOINTS, (0.21, 0.21, 0.05), (0.03778, 0.02811, 0.003863),
                            strict=True):
        c, v = eff.EFFECTS[f"coulomb_{name}"], eff.EFFECTS[f"viscous_{name}"]
        assert c.start == fc and v.start == pytest.approx(fv, rel=1e-3)
        assert c.low == v.low == 0.0 and not c.log and not v.log
        assert c.start < c.high and v.start < v.high


def test_the_coulomb_box_corner_decays_at_95_percent_of_the_rk2_limit():
    caps = np.array([eff.friction_cap(n) for n in REVOLUTE_JOINTS])
    fv = np.array([eff.viscous_cap(n) for n in REVOLUTE_JOINTS])
    corner = H * _fastest(caps / EPS + fv)
    assert corner == pytest.approx(0.95 * 2.0, rel=3e-3)        # the 2-degree grid's
    # one common fraction of each joint's own limit 2 eps / (h max (M^-1)_jj)
    alone = 2 * EPS / (H * np.diagonal(INV, axis1=1, axis2=2).max(axis=0))
    fraction = caps / alone
    np.testing.assert_allclose(fraction, fraction[0], rtol=1e-3)
    assert fraction[0] == pytest.approx(0.43, abs=0.01)
    np.testing.assert_allclose(caps, [1.869, 0.324, 0.148], atol=2e-3)
    assert caps[0] < eff.APP_D_SMALLEST_FORCE_N["shoulder"] * eff.APP_D_RADIUS_M  # 2.1 N m
    # the per-joint caps of session 20 (each joint's limit alone) put the corner at 1.7
    # times RK2's limit: one eigenvalue of the three joints at once, not three diagonals
    assert H * _fastest(np.array([2.1, 0.7133, 0.3255]) / EPS) == pytest.approx(3.44, abs=0.01)


def test_every_corner_of_the_box_passes_the_plants_check_and_a_larger_one_is_refused():
    caps = [eff.friction_cap(n) for n in REVOLUTE_JOINTS]
    fv = [eff.viscous_cap(n) for n in REVOLUTE_JOINTS]
    for plant in PLANTS:
        for mask in itertools.product((0, 1), repeat=3):
            fc = tuple(c * m for c, m in zip(caps, mask, strict=True))
            check_rk2_stable(JointFriction(fc=fc, fv=tuple(fv)), plant, H)
    with pytest.raises(ValueError, match="together, the friction at rest"):
        check_rk2_stable(JointFriction(fc=tuple(1.1 * c for c in caps), fv=tuple(fv)),
                         PLANTS[-1], H)


def test_the_caps_functions_by_hand():
    """The import-time functions called directly (mutation testing sees only what a test
    calls): the caps, the stacked grid of the five blended plants and the coupled rate."""
    caps = eff._rk2_coulomb_cap()
    assert caps == eff.RK2_COULOMB_CAP
    np.testing.assert_allclose([caps[n] for n in REVOLUTE_JOINTS], [1.86854, 0.323768,
                                                                     0.147722], rtol=1e-5)
    inv = eff._worst_inverse_inertias()
    assert inv.shape == (5 * 73 * 73, 3, 3)
    np.testing.assert_allclose(eff.BLENDED_PLANTS[0], TABLE_2_2_SOLIDEDGE, rtol=1e-12)
    np.testing.assert_allclose(eff.BLENDED_PLANTS[-1], TABLE_2_2_SPECTRA_FIT, rtol=1e-12)
    np.testing.assert_allclose(eff.BLENDED_PLANTS[2], 0.5 * (np.asarray(TABLE_2_2_SOLIDEDGE)
                                                           + TABLE_2_2_SPECTRA_FIT), rtol=1e-12)
    # the blends' grids in order: the extended arm (q2 = q3 = pi, the grid's last point) of
    # the SolidEdge plant, then of the spectra fit
    ext = np.full(3, math.pi)
    np.testing.assert_allclose(inv[73 * 73 - 1], np.linalg.inv(mass_matrix(ext, PLANTS[0])),
                               rtol=1e-9)
    np.testing.assert_allclose(inv[-1], np.linalg.inv(mass_matrix(ext, PLANTS[-1])), rtol=1e-9)
    fv = np.array([eff.viscous_cap(n) for n in REVOLUTE_JOINTS])
    slope = np.array([caps[n] for n in REVOLUTE_JOINTS]) / EPS + fv
    assert H * fastest_coupled_rate(slope, inv)[0] == pytest.approx(0.95 * 2.0, rel=1e-9)
    # the rate is the largest eigenvalue of M^-1 C, written out at one configuration
    one = inv[-1:]
    assert fastest_coupled_rate(slope, one)[0] == pytest.approx(
        np.linalg.eigvals(one[0] @ np.diag(slope)).real.max(), rel=1e-10)
    assert eff.RK2_MARGIN == 0.95


def test_app_d_push_binds_in_the_corner_when_the_step_allows_more(monkeypatch):
    """At a 0.25 ms step each joint's own RK2 limit is 4 times the 1 ms one, so the
    shoulder's cap would pass App. D's 10 N x 0.21 m = 2.1 N m: the corner then holds the
    shoulder at 2.1 and the common fraction is set by the elbow and wrist with it there."""
    monkeypatch.setattr(eff, "_STEP_S", 2.5e-4)
    caps = eff._rk2_coulomb_cap()
    assert caps["shoulder"] > 2.1                  # App. D's push binds for the shoulder
    fv = np.array([eff.viscous_cap(n) for n in REVOLUTE_JOINTS])
    corner = np.array([2.1, caps["elbow"], caps["wrist"]])
    assert 2.5e-4 * _fastest(corner / EPS + fv) == pytest.approx(0.95 * 2.0, rel=3e-3)
    # without the push the shoulder at its fraction would put the corner past the limit
    free = np.array([caps[n] for n in REVOLUTE_JOINTS])
    assert 2.5e-4 * _fastest(free / EPS + fv) > 0.95 * 2.0 * 1.01
