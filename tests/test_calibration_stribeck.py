"""The twin's optional Stribeck effects (calibration/effects.py, twin.py; issue 21's
"Coulomb, viscous, optional Stribeck").

``static_<joint>`` (the static friction fs [N m]) and ``stribeck_velocity`` (vs [rad/s])
are bounded by App. D's push at rest and the plant's RK2 cap (fs), twice the sign's
tolerance and a tenth of Table 6.4's 5.6 rad/s (vs); the shipped fit leaves them out, so
the shipped twin's friction stays Coulomb + viscous.
"""

from __future__ import annotations

import numpy as np
import pytest

import scara_drake as sd
from scara_drake import calibration
from scara_drake.calibration.effects import (
    APP_D_RADIUS_M,
    APP_D_SMALLEST_FORCE_N,
    EFFECTS,
    OPTIONAL_EFFECTS,
    RK2_COULOMB_CAP,
)
from scara_drake.gains import FINAL_GAINS
from scara_drake.parameters import REVOLUTE_JOINTS
from scara_drake.systems.friction import JointFriction
from scara_drake.trajectory import motion


def test_the_bounds_are_app_d_the_rk2_cap_and_the_speeds():
    for name in REVOLUTE_JOINTS:
        e = EFFECTS[f"static_{name}"]
        push = APP_D_SMALLEST_FORCE_N[name] * APP_D_RADIUS_M       # 2.1, 2.1, 1.26 N m
        assert (e.low, e.start, e.high) == (0.0, 0.0, min(push, RK2_COULOMB_CAP[name]))
        assert e.high == EFFECTS[f"coulomb_{name}"].high           # the same cap as fc
        assert e.group == "friction" and not e.log
    assert EFFECTS["static_wrist"].high == pytest.approx(2 * 1e-2 * 0.025 / 1e-3)
    vs = EFFECTS["stribeck_velocity"]
    assert (vs.low, vs.high) == pytest.approx((0.02, 0.56)) and vs.log
    assert vs.low == 2 * JointFriction().velocity_tolerance
    assert vs.high == pytest.approx(0.1 * np.max(motion(1).peak_velocity), rel=1e-5)
    assert set(OPTIONAL_EFFECTS) == {"static_shoulder", "static_elbow", "static_wrist",
                                     "stribeck_velocity"}
    assert not set(OPTIONAL_EFFECTS) & set(calibration.DEFAULT_FIT_EFFECTS)
    assert set(calibration.DEFAULT_FIT_EFFECTS) | set(OPTIONAL_EFFECTS) == set(EFFECTS)


def test_the_shipped_twin_has_no_peak():
    f = calibration.twin_options()["joint_friction"]
    v = calibration.twin_values()
    assert f.stribeck is None
    assert f.fc == tuple(v[f"coulomb_{n}"] for n in REVOLUTE_JOINTS)


def test_a_static_level_above_coulomb_is_a_peak_below_it_none():
    base = calibration.twin_values()
    fc = [base[f"coulomb_{n}"] for n in REVOLUTE_JOINTS]
    values = dict(base, static_shoulder=fc[0] + 0.3, static_elbow=0.5 * fc[1],
                  stribeck_velocity=0.2)
    f = calibration.options_for(values)["joint_friction"]
    assert f.stribeck == ((pytest.approx(fc[0] + 0.3), fc[1], fc[2]), (0.2, 0.2, 0.2))
    # the law at rest and in motion: fs at the sign's tolerance, fc beyond a few vs
    eps = f.velocity_tolerance
    at_rest = f.friction(np.array([eps, 0.0, 0.0]))[0] - f.fv[0] * eps
    assert at_rest == pytest.approx(fc[0] + 0.3 * np.exp(-(eps / 0.2) ** 2), rel=1e-12)
    assert f.friction(np.array([1.5, 0, 0]))[0] == pytest.approx(fc[0] + f.fv[0] * 1.5,
                                                                   rel=1e-9)
    assert f.static_friction[0] == pytest.approx(fc[0] + 0.3)
    # only a static level below every joint's Coulomb: no peak at all
    none = calibration.options_for(dict(base, static_wrist=0.5 * fc[2]))["joint_friction"]
    assert none.stribeck is None


def test_the_peak_reaches_the_public_builders_plant():
    """Motion 5 (the wrist moves; Table 6.4's final PD) on the shipped twin with a wrist
    peak at the top of its bound: the settled wrist error differs from the shipped twin's,
    through the public builder (the same run any user makes)."""
    base = calibration.twin_values()
    peaked = calibration.options_for(dict(base, static_wrist=EFFECTS["static_wrist"].high,
                                          stribeck_velocity=0.1))
    assert peaked["joint_friction"].stribeck[0][2] == pytest.approx(0.5)

    def wrist_error(opts):
        r = sd.simulate(sd.build_closed_loop(outer_loop="pd", motion=5, gains=FINAL_GAINS,
                                             **opts))
        assert r.status.completed, r.status
        return r.metrics()["wrist"]["max_error_counts"]

    assert wrist_error(peaked) != wrist_error(calibration.twin_options())


@pytest.mark.parametrize("values, match", [
    ({"static_elbow": -0.1}, r"'static_elbow' \(static friction \[N m\]\) must be "
                             r"non-negative"),
    ({"stribeck_velocity": float("nan")}, "stribeck_velocity"),
    ({"stribeck_velocity": 0.0, "static_wrist": 0.3}, r"stribeck vs"),
    ({"static_tip": 0.1}, "static_tip"),
])
def test_bad_values_are_named(values, match):
    with pytest.raises(ValueError, match=match):
        calibration.options_for(values)
