"""The twin's optional stick-slip law (calibration effect ``stick_slip``; issue 21).

0 keeps the regularised sign (the shipped twin); above 0 the plant's joints get the
elasto-plastic bristle of ``bristle_for`` at omega h = the value on the smallest diagonal
inertias and the servo period. Independent references: k = M (omega_h / h)^2 and
c = 2 M omega_h / h by hand; the closed loop's held joint (a joint at rest stays within
fs / k of where it stopped).
"""

from __future__ import annotations

import numpy as np
import pytest

from scara_drake import calibration
from scara_drake.calibration.effects import EFFECTS, MIN_DIAGONAL_INERTIA, OPTIONAL_EFFECTS
from scara_drake.parameters import REVOLUTE_JOINTS


def test_the_effect_is_optional_off_at_its_start_and_bounded_by_the_rk2_step():
    e = EFFECTS["stick_slip"]
    assert (e.group, e.start, e.low, e.high, e.log) == ("friction", 0.0, 0.0, 1.0, False)
    assert "stick_slip" in OPTIONAL_EFFECTS
    assert "stick_slip" not in calibration.DEFAULT_FIT_EFFECTS
    assert calibration.twin_options()["joint_friction"].bristle is None


@pytest.mark.parametrize("omega_h", [1.0, 0.4])
def test_the_bristle_is_critically_damped_at_omega_h_on_the_smallest_inertias(omega_h):
    values = dict(calibration.twin_values(), stick_slip=omega_h)
    f = calibration.options_for(values)["joint_friction"]
    m = np.array([MIN_DIAGONAL_INERTIA[n] for n in REVOLUTE_JOINTS])
    omega = omega_h / 1e-3
    np.testing.assert_allclose(f.bristle[0], m * omega ** 2, rtol=1e-12)
    np.testing.assert_allclose(f.bristle[1], 2 * m * omega, rtol=1e-12)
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
