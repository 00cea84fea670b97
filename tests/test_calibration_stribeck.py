"""The twin's optional Stribeck effects (calibration/effects.py, twin.py; issue 21's
"Coulomb, viscous, optional Stribeck").

``stribeck_<joint>`` places the static friction fs between the joint's Coulomb level (0)
and the cap of fc (1: App. D's push at rest, the plant's RK2 cap for the wrist);
``stribeck_velocity`` (vs [rad/s]) lies between twice the sign's tolerance and a tenth of
Table 6.4's 5.6 rad/s. The shipped fit leaves them out, so the shipped twin's friction
stays Coulomb + viscous; a fit that names them moves them from their start (no peak).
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
    friction_cap,
)
from scara_drake.calibration.targets import Target
from scara_drake.dynamics import mass_matrix
from scara_drake.gains import FINAL_GAINS
from scara_drake.identification.model import spectra_fit_parameters
from scara_drake.parameters import REVOLUTE_JOINTS
from scara_drake.systems.friction import JointFriction
from scara_drake.trajectory import motion


def test_the_bounds_are_app_d_the_rk2_cap_and_the_speeds():
    for name in REVOLUTE_JOINTS:
        e = EFFECTS[f"stribeck_{name}"]
        assert (e.low, e.start, e.high, e.log, e.group) == (0.0, 0.0, 1.0, False, "friction")
        push = APP_D_SMALLEST_FORCE_N[name] * APP_D_RADIUS_M       # 2.1, 2.1, 1.26 N m
        assert friction_cap(name) == min(push, RK2_COULOMB_CAP[name])
        assert friction_cap(name) == EFFECTS[f"coulomb_{name}"].high   # the same cap as fc
    # the RK2 caps on the coupled arm (derived in tests/test_calibration_friction_bounds.py):
    # one fraction of each joint's limit alone 2 eps / (h max_q (M^-1)_jj), the worst plant
    # between Table 2.2's columns being the spectra fit's (written out here on a finer grid
    # of q2, q3 than the library's 5 degrees: within 1 % of it)
    a = spectra_fit_parameters().bps()
    g = np.linspace(-np.pi, np.pi, 181)
    q = np.array([[0.0, x, y] for x in g for y in g])
    inv = np.diagonal(np.linalg.inv(mass_matrix(q, a)), axis1=1, axis2=2).max(axis=0)
    share = [RK2_COULOMB_CAP[n] / (2e-2 / (1e-3 * inv[j]))
             for j, n in enumerate(REVOLUTE_JOINTS)]
    assert share == pytest.approx([share[0]] * 3, rel=0.01)
    assert share[0] == pytest.approx(0.43, abs=0.01)
    assert friction_cap("wrist") == pytest.approx(0.1477, abs=1e-4)   # below 0.5 (M33 alone)
    assert friction_cap("elbow") == pytest.approx(0.3238, abs=1e-4)   # below App. D's 2.1
    assert friction_cap("shoulder") == pytest.approx(1.8685, abs=1e-4)
    vs = EFFECTS["stribeck_velocity"]
    assert (vs.low, vs.high) == pytest.approx((0.02, 0.56)) and vs.log
    assert vs.low == 2 * JointFriction().velocity_tolerance
    assert vs.high == pytest.approx(0.1 * np.max(motion(1).peak_velocity), rel=1e-5)
    assert set(OPTIONAL_EFFECTS) == {"stribeck_shoulder", "stribeck_elbow", "stribeck_wrist",
                                     "stribeck_velocity", "stick_slip", "mode_damping_shoulder",
                                     "mode_damping_elbow", "mode_damping_wrist",
                                     "wire_shoulder", "wire_elbow", "wire_wrist"}
    assert not set(OPTIONAL_EFFECTS) & set(calibration.DEFAULT_FIT_EFFECTS)
    assert set(calibration.DEFAULT_FIT_EFFECTS) | set(OPTIONAL_EFFECTS) == set(EFFECTS)


def test_the_shipped_twin_has_no_peak():
    f = calibration.twin_options()["joint_friction"]
    v = calibration.twin_values()
    assert f.stribeck is None
    assert f.fc == tuple(v[f"coulomb_{n}"] for n in REVOLUTE_JOINTS)


def test_the_peak_lies_between_coulomb_and_the_cap():
    base = calibration.twin_values()
    fc = np.array([base[f"coulomb_{n}"] for n in REVOLUTE_JOINTS])
    cap = np.array([friction_cap(n) for n in REVOLUTE_JOINTS])
    values = dict(base, stribeck_shoulder=0.25, stribeck_wrist=1.0, stribeck_velocity=0.2)
    f = calibration.options_for(values)["joint_friction"]
    fs = np.array(f.stribeck[0])
    np.testing.assert_allclose(fs, [fc[0] + 0.25 * (cap[0] - fc[0]), fc[1], cap[2]],
                               rtol=1e-12)
    assert f.stribeck[1] == (0.2, 0.2, 0.2) and f.fc == tuple(fc)
    # the law at rest and in motion: fs at the sign's tolerance less the peak's decay over
    # eps, fc beyond a few vs
    eps = f.velocity_tolerance
    at_rest = f.friction(np.array([eps, 0.0, 0.0]))[0] - f.fv[0] * eps
    assert at_rest == pytest.approx(fc[0] + (fs[0] - fc[0]) * np.exp(-(eps / 0.2) ** 2),
                                    rel=1e-12)
    assert f.friction(np.array([1.5, 0, 0]))[0] == pytest.approx(fc[0] + f.fv[0] * 1.5,
                                                                   rel=1e-9)
    assert f.static_friction[2] == pytest.approx(friction_cap("wrist"))   # its RK2 cap
    # all three at 0: no peak at all
    assert calibration.options_for(dict(base, stribeck_velocity=0.3))["joint_friction"] \
        .stribeck is None


class _PeakAtRest:
    """A stand-in for the report's runs: one target, the shoulder's friction [N m] at
    0.012 rad/s of the twin built from the effect values, whose report value needs a
    static friction of 1.0 N m and vs = 0.1 rad/s."""

    target = Target("synthetic.peak", 1.0, "N m", "synthetic", "friction at 0.012 rad/s")

    def level(self, values) -> float:
        f = calibration.options_for(values)["joint_friction"]
        return float(f.friction(np.array([0.012, 0.0, 0.0]))[0])

    def __call__(self, targets, values):
        return {t.name: self.level(values) for t in targets}


def test_a_fit_that_names_the_peak_moves_it_from_its_start():
    base = calibration.twin_values()
    ev = _PeakAtRest()
    fixed = {k: v for k, v in base.items() if k != "stribeck_shoulder"}
    fixed["stribeck_velocity"] = 0.1
    want = dict(fixed, stribeck_shoulder=0.0)
    fc, cap = base["coulomb_shoulder"], friction_cap("shoulder")
    # the stribeck fraction that gives the report's 1.0 N m at 0.012 rad/s
    decay = np.exp(-(0.012 / 0.1) ** 2)
    x_true = (1.0 - fc - base["viscous_shoulder"] * 0.012) / decay / (cap - fc)
    assert 0.2 < x_true < 0.8
    assert ev.level(want) < 0.5                       # no peak at the start
    res = calibration.fit([ev.target], effects=("stribeck_shoulder",), fixed=fixed,
                          evaluator=ev, progress=False)
    assert res.values["stribeck_shoulder"] == pytest.approx(x_true, rel=1e-4)
    assert res.ours["synthetic.peak"] == pytest.approx(1.0, rel=1e-6)


def test_the_peak_reaches_the_public_builders_plant():
    """Motion 5 (the wrist moves; Table 6.4's final PD) on the shipped twin with a wrist
    peak at the top of its bound: the wrist's largest error differs from the shipped
    twin's, through the public builder (the same run any user makes)."""
    base = calibration.twin_values()
    peaked = calibration.options_for(dict(base, stribeck_wrist=1.0, stribeck_velocity=0.1))
    assert peaked["joint_friction"].stribeck[0][2] == pytest.approx(friction_cap("wrist"))

    def wrist_error(opts):
        r = sd.simulate(sd.build_closed_loop(outer_loop="pd", motion=5, gains=FINAL_GAINS,
                                             **opts))
        assert r.status.completed, r.status
        return r.metrics()["wrist"]["max_error_counts"]

    assert wrist_error(peaked) != wrist_error(calibration.twin_options())


@pytest.mark.parametrize("values, match", [
    ({"stribeck_elbow": -0.1}, r"'stribeck_elbow' \(the static friction between fc, 0, and "
                               r"the cap of fc, 1\) must be in \[0, 1\]"),
    ({"stribeck_elbow": 1.5}, r"'stribeck_elbow' .* must be in \[0, 1\]"),
    ({"stribeck_velocity": float("nan")}, "stribeck_velocity"),
    ({"stribeck_velocity": 0.005, "stribeck_wrist": 0.3},
     r"stribeck vs .* must be at least velocity_tolerance = 0.01"),
    ({"stribeck_tip": 0.1}, "stribeck_tip"),
])
def test_bad_values_are_named(values, match):
    with pytest.raises(ValueError, match=match):
        calibration.options_for(values)
