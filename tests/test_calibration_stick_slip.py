"""The twin's optional stick-slip law (calibration effect ``stick_slip``; issue 21).

0 keeps the regularised sign (the shipped twin); above 0 the plant's joints get the
elasto-plastic bristle of ``bristle_for_arm`` at omega h = the value on the plants between
Table 2.2's columns and the servo period. Independent references: the stuck coupled arm's
modes on a 2-degree grid of those plants (none faster than omega = omega_h / h, one at
it, critically damped); the closed loop's held joint (a joint at rest stays within fs / k
of where it stopped).
"""

from __future__ import annotations

import numpy as np
import pytest

from scara_drake import calibration
from scara_drake.calibration.effects import EFFECTS, OPTIONAL_EFFECTS
from scara_drake.dynamics import mass_matrix
from scara_drake.identification.model import TABLE_2_2_SOLIDEDGE, TABLE_2_2_SPECTRA_FIT


def test_the_effect_is_optional_off_at_its_start_and_bounded_by_the_rk2_step():
    e = EFFECTS["stick_slip"]
    assert (e.group, e.start, e.low, e.high, e.log) == ("friction", 0.0, 0.0, 1.0, False)
    assert "stick_slip" in OPTIONAL_EFFECTS
    assert "stick_slip" not in calibration.DEFAULT_FIT_EFFECTS
    assert calibration.twin_options()["joint_friction"].bristle is None


@pytest.mark.parametrize("omega_h", [1.0, 0.4])
def test_the_stuck_arm_rings_at_most_at_omega_h_critically_damped(omega_h):
    values = dict(calibration.twin_values(), stick_slip=omega_h)
    f = calibration.options_for(values)["joint_friction"]
    k, c = (np.array(x) for x in f.bristle)
    omega = omega_h / 1e-3
    np.testing.assert_allclose(c, 2 * k / omega, rtol=1e-12)     # c = 2 zeta omega D, k = omega^2 D
    # the stuck arm q'' = -M^-1 (K q + C q') on a 2-degree grid of every blended plant: its
    # modes are s^2 + 2 omega mu s + omega^2 mu with mu the eigenvalues of M^-1 D, at most
    # 1 (1 at the stiffest: a double root at -omega)
    g = np.linspace(-np.pi, np.pi, 91)
    q = np.array([[0.0, a, b] for a in g for b in g])
    mu = []
    for blend in (0.0, 0.5, 1.0):
        p = (1 - blend) * np.asarray(TABLE_2_2_SOLIDEDGE) + blend * np.asarray(
            TABLE_2_2_SPECTRA_FIT)
        inv = np.linalg.inv(mass_matrix(q, p))
        mu.append(np.linalg.eigvals(inv * (k / omega ** 2)[None, None, :]).real.max())
    assert max(mu) == pytest.approx(1.0, rel=2e-3)
    # the former sizing on the smallest M_jj made the elbow's 10.6 times stiffer
    assert k[1] < 0.2 * 0.1819 * omega ** 2
    base = calibration.twin_options()["joint_friction"]
    assert (f.fc, f.fv, f.stribeck) == (base.fc, base.fv, base.stribeck)


@pytest.mark.parametrize("bad", [-0.1, 1.5])
def test_a_value_outside_zero_to_one_is_refused_by_name(bad):
    with pytest.raises(ValueError, match=r"effect 'stick_slip'.*must be in \[0, 1\]"):
        calibration.options_for({"stick_slip": bad})


def test_the_effect_by_hand():
    """`_stick_slip()` called directly (EFFECTS is built from it at import): one linear
    effect from 0 (the regularised sign) to 1 (omega h = 1), its unit and the page that
    names the law; the same as the one EFFECTS holds."""
    from scara_drake.calibration import effects as eff

    (e,) = eff._stick_slip()
    assert (e.name, e.group, e.start, e.low, e.high, e.log) == (
        "stick_slip", "friction", 0.0, 0.0, 1.0, False)
    assert e.unit == "0 regularised sign .. 1 stick-slip bristle at omega h = 1"
    assert e.source == "section 7.4 (LuGre); the plant's 1 ms RK2 step"
    assert e == eff.EFFECTS["stick_slip"]
    assert eff.OPTIONAL_EFFECTS[4] == "stick_slip"   # after the four Stribeck effects
