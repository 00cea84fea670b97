"""Survivor tests for scara_drake/systems/arm_outer_loops.py's mutation score (issue 26,
docs/mutation.md).

Yardsticks: the controllers' difference equations stepped by hand (eq. 5.2 with eq. 5.1's
backward difference; the Tustin lowpass of eqs. 5.4-5.7 as scipy.signal.bilinear's
coefficients), the double integrator behind a hold delayed by tau discretised by hand, the
closed loop's characteristic polynomial 1 + C(z) P(z) = 0 solved with numpy.roots, and
the rule's ratios as the module documents them (lowpass 8 wd, observer 2 wd, corrector
wd; damping 0.7, 1, 1/sqrt 2).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from scara_drake.lti.model import LinearModel
from scara_drake.systems.arm_blocks import (
    ArmGains,
    ArmHardware,
    equal_bandwidth_gains,
    sensitivity_peak_db,
)
from scara_drake.systems.arm_outer_loops import (
    ARM_OUTER_LOOPS,
    DEFAULT_DAMPING,
    FILTER_RATIOS,
    check_gains,
    check_outer_loop,
    closed_loop_poles,
    controller_model,
    default_gains,
    gains_at,
    joint_controller,
    structure_sensitivity_peak_db,
    tuned_gains,
    wire_arm_outer_loop,
)
from scara_drake.systems.velocity import tustin_lowpass_coefficients
from tests.test_systems_arm_blocks_mutants import _delayed_double_integrator

T = 1e-3


def _step(model: LinearModel, inputs: np.ndarray) -> np.ndarray:
    """Outputs of a discrete LinearModel from rest for the input rows given."""
    x = np.zeros(model.A.shape[0])
    out = []
    for u in inputs:
        u = np.atleast_1d(u)
        out.append(model.C @ x + model.D @ u)
        x = model.A @ x + model.B @ u
    return np.array(out)


# -------------------------------------------------------------------------- the checks
def test_outer_loops_and_their_refusals():
    assert ARM_OUTER_LOOPS == ("pd", "pd_lowpass", "observer_corrector")
    for name in ARM_OUTER_LOOPS:
        assert check_outer_loop(name) == name
    with pytest.raises(ValueError, match=r"^outer_loop='decentralized': App. J's torque-unit "
                                         r"PDs leave an arm's M\(q\) and gravity "
                                         r"uncompensated; an arm's loop has pd, pd_lowpass, "
                                         r"observer_corrector$"):
        check_outer_loop("decentralized")
    with pytest.raises(ValueError, match=r"^outer_loop must be one of \('pd', 'pd_lowpass', "
                                         r"'observer_corrector'\) for an arm, got 'lqr'$"):
        check_outer_loop("lqr")


def test_filter_rules_are_the_documented_ratios():
    assert FILTER_RATIOS == {"lowpass_hz": 8.0, "observer_hz": 2.0, "corrector_hz": 1.0}
    assert DEFAULT_DAMPING == {"lowpass_damping": 0.7, "observer_damping": 1.0,
                               "corrector_damping": 1.0 / math.sqrt(2.0)}
    lp = gains_at("pd_lowpass", 12.0, 2, zeta=0.9)
    assert lp.wd_hz == (12.0, 12.0) and lp.zeta == (0.9, 0.9)
    assert lp.lowpass_hz == (96.0, 96.0) and lp.lowpass_damping == (0.7, 0.7)
    assert lp.observer_hz is None and lp.corrector_hz is None
    oc = gains_at("observer_corrector", 12.0, 3)
    assert oc.zeta == (1.0,) * 3
    assert oc.observer_hz == (24.0,) * 3 and oc.corrector_hz == (12.0,) * 3
    assert oc.observer_damping == (1.0,) * 3
    assert oc.corrector_damping == (1.0 / math.sqrt(2.0),) * 3 and oc.lowpass_hz is None
    pd = gains_at("pd", 7, 1)
    assert pd == ArmGains((7.0,), (1.0,))
    assert gains_at("pd", 0.5, 1).wd_hz == (0.5,)
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match=r"^wd_hz must be positive, got"):
            gains_at("pd", bad, 2)
    with pytest.raises(ValueError, match=r"^outer_loop must be one of"):
        gains_at("pid", 10.0, 2)


def test_check_gains_names_what_is_missing():
    g = ArmGains((10.0, 10.0), (1.0, 1.0), observer_hz=20.0)
    assert check_gains("pd", g, 2) is g
    with pytest.raises(ValueError, match=r"^gains must be ArmGains of 3 joints or None, got "):
        check_gains("pd", g, 3)
    with pytest.raises(ValueError, match=r"^gains must be ArmGains of 2 joints"):
        check_gains("pd", {"wd_hz": (10.0, 10.0)}, 2)
    with pytest.raises(ValueError, match=r"^outer_loop='pd_lowpass' needs gains.lowpass_hz "
                                         r"\(ArmGains\), got None$"):
        check_gains("pd_lowpass", g, 2)
    with pytest.raises(ValueError, match=r"^outer_loop='observer_corrector' needs "
                                         r"gains.corrector_hz"):
        check_gains("observer_corrector", g, 2)
    full = ArmGains((10.0, 10.0), (1.0, 1.0), observer_hz=20.0, corrector_hz=10.0)
    assert check_gains("observer_corrector", full, 2) is full
    with pytest.raises(ValueError, match=r"^outer_loop='decentralized'"):
        check_gains("decentralized", g, 2)


# --------------------------------------------------------------------- the controllers
def test_pd_controller_is_eq_5_2_stepped_by_hand():
    kp, kd, Ts = 400.0, 30.0, 2e-3
    q = np.array([0.3, -0.1, 0.25, 0.0, 0.7])
    u = _step(controller_model("pd", kp, kd, Ts), q)[:, 0]
    prev = np.r_[0.0, q[:-1]]
    np.testing.assert_allclose(u, -kp * q - kd * (q - prev) / Ts, rtol=1e-12)
    assert controller_model("pd", kp, kd, Ts).dt == Ts


def test_lowpass_controller_is_the_tustin_difference_equation_stepped_by_hand():
    kp, kd, Ts, (f, zeta) = 900.0, 50.0, 1e-3, (60.0, 0.6)
    model = controller_model("pd_lowpass", kp, kd, Ts, lowpass=(f, zeta))
    assert model.dt == Ts
    rng = np.random.default_rng(3)
    q = rng.standard_normal(12)
    raw = (q - np.r_[0.0, q[:-1]]) / Ts
    b, a = tustin_lowpass_coefficients(f, zeta, Ts)
    lp = np.zeros_like(raw)
    for k in range(raw.size):
        lp[k] = (b[0] * raw[k] + (b[1] * raw[k - 1] if k >= 1 else 0.0)
                 + (b[2] * raw[k - 2] if k >= 2 else 0.0)
                 - (a[1] * lp[k - 1] if k >= 1 else 0.0) - (a[2] * lp[k - 2] if k >= 2 else 0.0))
    np.testing.assert_allclose(_step(model, q)[:, 0], -kp * q - kd * lp, rtol=1e-9, atol=1e-9)


def test_controllers_refuse_missing_filters_and_unknown_loops():
    with pytest.raises(ValueError, match=r"^outer_loop='observer_corrector' needs the "
                                         r"observer and the corrector"):
        controller_model("observer_corrector", 1.0, 1.0, T, observer=(20.0, 1.0))
    with pytest.raises(ValueError, match=r"^outer_loop='observer_corrector' needs"):
        controller_model("observer_corrector", 1.0, 1.0, T, corrector=(20.0, 1.0))
    with pytest.raises(ValueError, match=r"^outer_loop='pd_lowpass' needs the lowpass"):
        controller_model("pd_lowpass", 1.0, 1.0, T)
    with pytest.raises(ValueError, match=r"^outer_loop must be one of .*, got 'lqr'$"):
        controller_model("lqr", 1.0, 1.0, T)
    m = controller_model("observer_corrector", 400.0, 40.0, T, observer=(40.0, 1.0),
                         corrector=(20.0, 0.7))
    assert m.dt == T


@pytest.mark.parametrize("outer_loop", ARM_OUTER_LOOPS)
def test_closed_loop_poles_are_the_characteristic_polynomials_roots(outer_loop):
    wd = 2 * math.pi * 20.0
    C = controller_model(outer_loop, wd * wd, 2 * wd, T,
                         **{"pd": {}, "pd_lowpass": {"lowpass": (160.0, 0.7)},
                            "observer_corrector": {"observer": (40.0, 1.0),
                                                   "corrector": (20.0, 0.7)}}[outer_loop])
    from scara_drake.lti.hold import sampled_plant
    P = sampled_plant(LinearModel(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]),
                                  np.array([[1.0, 0.0]]), np.zeros((1, 1))), T, 0.0)
    poles = closed_loop_poles(P, C)
    # independent: 1 - C(z) P(z) = 0 (u = C y), P = T^2 (z + 1) / (2 (z - 1)^2); each pole
    # makes 1 - C P vanish (relative to the terms' size)
    assert poles.size == P.A.shape[0] + C.A.shape[0]
    for p in poles:
        Cz = (C.C @ np.linalg.solve(p * np.eye(C.A.shape[0]) - C.A, C.B) + C.D)[0, 0] \
            if C.A.shape[0] else C.D[0, 0]
        Pz = T * T * (p + 1) / (2 * (p - 1) ** 2)
        assert abs(1 - Cz * Pz) < 1e-6 * max(1.0, abs(Cz * Pz))
    assert np.max(np.abs(poles)) < 1.0


def test_structure_peak_of_pd_and_pd_lowpass_by_hand():
    for wd, tau, zeta in ((25.0, 0.0, 1.0), (15.0, 4e-4, 0.8)):
        f = np.geomspace(0.01, 0.4999 / T, 2000)
        z, P = _delayed_double_integrator(f, T, tau)
        w = 2 * math.pi * wd
        L = (w * w + 2 * zeta * w * (1 - 1 / z) / T) * P
        ref = 20 * np.log10(np.max(np.abs(1 / (1 + L))))
        assert structure_sensitivity_peak_db("pd", wd, zeta=zeta, delay_s=tau) == \
            pytest.approx(ref, abs=1e-9)
        b, a = tustin_lowpass_coefficients(8.0 * wd, 0.7, T)
        lp = np.polyval(b, z) / np.polyval(a, z)
        L = (w * w + 2 * zeta * w * lp * (1 - 1 / z) / T) * P
        ref = 20 * np.log10(np.max(np.abs(1 / (1 + L))))
        assert structure_sensitivity_peak_db("pd_lowpass", wd, zeta=zeta, delay_s=tau) == \
            pytest.approx(ref, abs=1e-9)
    # 50 grid points miss the peak; a 2 kHz servo is another loop
    assert structure_sensitivity_peak_db("pd", 25.0, n_freqs=50) < \
        structure_sensitivity_peak_db("pd", 25.0) - 1e-6
    assert structure_sensitivity_peak_db("pd", 25.0, period=5e-4) < \
        structure_sensitivity_peak_db("pd", 25.0) - 0.1


@pytest.mark.parametrize("outer_loop, wd_hz", [("pd", 150.0), ("pd_lowpass", 120.0),
                                               ("observer_corrector", 180.0)])
def test_an_unstable_structure_has_an_infinite_peak(outer_loop, wd_hz):
    """Loops whose largest closed-loop pole is just outside the unit circle (|z| = 1.21,
    1.22, 1.36 at these wd on the 1 kHz servo) and far outside it."""
    assert structure_sensitivity_peak_db(outer_loop, wd_hz) == math.inf
    assert structure_sensitivity_peak_db(outer_loop, 300.0) == math.inf
    assert math.isfinite(structure_sensitivity_peak_db(outer_loop, 10.0))


# ------------------------------------------------------------------------ the defaults
def test_tuned_gains_are_the_rule_on_the_given_hardware():
    g = default_gains("pd_lowpass", 2, ArmHardware(servo_rate_hz=500.0, delay_s=4e-4),
                      limit_db=5.0, zeta=0.9)
    wd = g.wd_hz[0]
    assert g.wd_hz == (wd, wd) and g.zeta == (0.9, 0.9)
    assert g.lowpass_hz == (8.0 * wd,) * 2 and g.lowpass_damping == (0.7, 0.7)
    peak = structure_sensitivity_peak_db("pd_lowpass", wd, zeta=0.9, period=2e-3,
                                         delay_s=4e-4)
    assert peak <= 5.0 and peak == pytest.approx(5.0, abs=0.01)
    assert structure_sensitivity_peak_db("pd_lowpass", wd * 1.002, zeta=0.9, period=2e-3,
                                         delay_s=4e-4) > 5.0 - 2e-3
    oc = tuned_gains("observer_corrector", 3, 1e-3, 0.0)
    assert set(oc) == {"wd_hz", "zeta", "observer_hz", "observer_damping", "corrector_hz",
                       "corrector_damping"}
    w = oc["wd_hz"][0]
    assert oc["observer_hz"] == (2 * w,) * 3 and oc["corrector_hz"] == (w,) * 3
    assert oc["corrector_damping"] == (1 / math.sqrt(2),) * 3
    assert default_gains("pd", 2, limit_db=5.0, zeta=0.9) == equal_bandwidth_gains(
        2, limit_db=5.0, zeta=0.9)
    slow = ArmHardware(servo_rate_hz=250.0, delay_s=1e-3)
    pd = default_gains("pd", 1, slow)
    assert pd == equal_bandwidth_gains(1, slow) and pd.lowpass_hz is None
    assert sensitivity_peak_db(pd.wd_hz[0], period=4e-3, delay_s=1e-3) == pytest.approx(
        6.0, abs=0.01)
    one = default_gains("pd_lowpass", 1)
    assert one.num_joints == 1 and one.lowpass_hz == (8.0 * one.wd_hz[0],)


def test_default_gains_refuse_bad_joint_counts_and_impossible_limits():
    for bad in (0, 2.5, -1):
        with pytest.raises(ValueError, match=r"^n_joints must be a positive integer, got"):
            default_gains("pd_lowpass", bad)
    with pytest.raises(ValueError, match=r"^outer_loop='decentralized'"):
        default_gains("decentralized", 2)
    with pytest.raises(ValueError, match=r"^no natural frequency above 0.1 Hz meets the "
                                         r"-1.0 dB rule with outer_loop='pd_lowpass' at "
                                         r"1000 Hz$"):
        default_gains("pd_lowpass", 2, limit_db=-1.0)


def test_joint_controller_is_block_diagonal_per_joint():
    g = ArmGains((10.0, 20.0), (1.0, 0.7), lowpass_hz=(80.0, 120.0),
                 lowpass_damping=(0.7, 0.5), observer_hz=(20.0, 30.0))
    C = joint_controller("pd_lowpass", g, T)
    assert C.dt == T and C.A.shape == (6, 6) and C.B.shape == (6, 2)
    for j, (f, d) in enumerate(((80.0, 0.7), (120.0, 0.5))):
        ref = controller_model("pd_lowpass", float(g.kp[j]), float(g.kd[j]), T, lowpass=(f, d))
        rng = np.random.default_rng(j)
        q = rng.standard_normal((6, 2))
        np.testing.assert_allclose(_step(C, q)[:, j], _step(ref, q[:, j])[:, 0], rtol=1e-12)
    # the pd structure ignores the filters the gains carry
    Cp = joint_controller("pd", g, T)
    assert Cp.A.shape == (2, 2)


def test_wire_refuses_the_plain_pd():
    b = DiagramBuilder()
    src = b.AddSystem(ConstantVectorSource(np.zeros(2))).get_output_port(0)
    with pytest.raises(ValueError, match=r"^wire_arm_outer_loop wires pd_lowpass or "
                                         r"observer_corrector, got 'pd'$"):
        wire_arm_outer_loop(b, outer_loop="pd", gains=ArmGains((10.0,) * 2, (1.0,) * 2),
                            period=T, q_meas=src, q_ref=src, qd_ref=src, qdd_ref=src)
