"""An arm's per-joint loop with the other joints closed (``arm_open_loop(others="closed")``,
session 25): the loop-at-a-time L_j = H_jj - H_jo (I + H_oo)^-1 H_oj of H = C P.

The default ("open", as the SCARA's) breaks joint j with the other joints open; with a
model error an open joint's own dynamics shape P_jj (the two-link arm's undamped 0.5215 Hz
zero under its 7 % worst model: audit 12's strict xfails). The closed loop is the one the
running arm sees: its L_j / (1 + L_j) is the MIMO closed loop's T_jj."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from scara_drake.analysis.arm_loops import arm_check_requirements, arm_open_loop
from scara_drake.analysis.decoupling import worst_case_decoupling
from scara_drake.arm import load_arm

SDF = Path(__file__).resolve().parents[1] / "sdf"
TWO_LINK, PUMA = SDF / "two_link.sdf", SDF / "puma560.urdf"
Q = np.radians([20.0, 30.0])


def _worst(arm, q):
    return arm.perturbed(0.07, worst_case_decoupling(0.07, q, params=arm).signs)


def _mimo(la, f):
    """Our own H = C P at f from the analysis' plant and gains (pd), and T = (I + H)^-1 H."""
    T, g = la.hardware.period, la.gains
    z = np.exp(2j * math.pi * f * T)
    c = g.kp[None, :] + g.kd[None, :] * (1 - 1 / z[:, None]) / T
    H = c[:, :, None] * la.plant.frf(f)
    eye = np.eye(H.shape[1])[None]
    return H, np.linalg.solve(eye + H, H)


def test_with_a_perfect_model_the_closed_loop_is_the_open_one():
    arm = load_arm(PUMA)
    q = np.radians([0.0, -45.0, 45.0, 0.0, 30.0, 0.0])
    a, b = arm_open_loop(arm, q), arm_open_loop(arm, q, others="closed")
    assert a.others == "open" and b.others == "closed"
    np.testing.assert_allclose(b.L, a.L, rtol=1e-12, atol=0)
    for ja, jb in zip(a.joints, b.joints, strict=True):
        assert jb.bandwidth_hz == pytest.approx(ja.bandwidth_hz, rel=1e-9)


@pytest.mark.parametrize("path", [TWO_LINK, PUMA], ids=["two_link", "puma"])
def test_the_closed_loops_tracking_response_is_the_mimo_loops_diagonal(path):
    arm = load_arm(path)
    q = Q if path == TWO_LINK else np.radians([0.0, -45.0, 45.0, 0.0, 30.0, 0.0])
    la = arm_open_loop(arm, q, model=_worst(arm, q), others="closed")
    f = la.freqs_hz[::40]
    H, Tm = _mimo(la, f)
    L = la.L[::40]
    np.testing.assert_allclose(L / (1 + L), np.diagonal(Tm, axis1=1, axis2=2), rtol=1e-9,
                               atol=1e-12)
    # and the closed loop differs from the open one by the coupling (a model error)
    assert np.max(np.abs(L - np.diagonal(H, axis1=1, axis2=2)) / np.abs(L)) > 1e-4


def test_the_two_link_shoulder_closed_has_no_notch_on_any_grid():
    """The open elbow's 0.5215 Hz zero is not in the closed loop: the same crossover
    (103.71 Hz), bandwidth (213.58 Hz) on the default grid, with the notch's point added and
    on 3000 points (the open loop reads 0.5215 Hz once a point lands in its band)."""
    arm = load_arm(TWO_LINK)
    model = _worst(arm, Q)
    runs = [arm_open_loop(arm, Q, model=model, others="closed"),
            arm_open_loop(arm, Q, model=model, others="closed",
                          freqs_hz=np.unique(np.concatenate([
                              arm_open_loop(arm, Q, model=model).freqs_hz, [0.52151716]]))),
            arm_open_loop(arm, Q, model=model, others="closed", n_freqs=3000)]
    for la in runs:
        m = la.joints[0].margins
        assert m.crossover_hz == pytest.approx(103.71, abs=0.01)
        assert la.joints[0].bandwidth_hz == pytest.approx(213.58, abs=0.01)
        assert m.delay_margin_s > 0
    for la in runs[1:]:
        assert la.joints[0].margins.crossover_hz == pytest.approx(
            runs[0].joints[0].margins.crossover_hz, rel=1e-9)
    opened = arm_open_loop(arm, Q, model=model, freqs_hz=runs[1].freqs_hz)
    assert opened.joints[0].margins.crossover_hz == pytest.approx(0.5215, abs=1e-3)


def test_the_requirements_with_the_other_joints_closed():
    arm = load_arm(TWO_LINK)
    cfg = {"a": Q, "b": np.radians([-60.0, 100.0])}
    a = arm_check_requirements(arm, cfg)
    b = arm_check_requirements(arm, cfg, others="closed")
    assert a.worst_decoupling_margin_db == b.worst_decoupling_margin_db   # one sweep
    assert a.passed and b.passed
    assert b.min_bandwidth_hz != a.min_bandwidth_hz                      # the coupling's
    np.testing.assert_allclose(b.min_bandwidth_hz, a.min_bandwidth_hz, rtol=0.05)


@pytest.mark.parametrize("bad", ["closed_", "OPEN", None, 1])
def test_an_unknown_others_is_refused_naming_it(bad):
    arm = load_arm(TWO_LINK)
    with pytest.raises(ValueError, match=r"^others must be 'open' or 'closed', got "):
        arm_open_loop(arm, Q, others=bad)
    with pytest.raises(ValueError, match=r"^others must be 'open' or 'closed', got "):
        arm_check_requirements(arm, {"a": Q}, others=bad)


def test_the_loop_at_a_time_of_one_and_of_three_joints_against_own_algebra():
    from scara_drake.analysis.arm_loops import _loop_at_a_time

    rng = np.random.default_rng(7)
    H1 = rng.normal(size=(5, 1, 1)) + 1j * rng.normal(size=(5, 1, 1))
    np.testing.assert_array_equal(_loop_at_a_time(H1), H1[:, :, 0])     # no other joint
    H = rng.normal(size=(4, 3, 3)) + 1j * rng.normal(size=(4, 3, 3))
    S = np.linalg.inv(np.eye(3)[None] + H)                 # S_jj = 1 / (1 + L_j)
    np.testing.assert_allclose(1 / np.diagonal(S, axis1=1, axis2=2) - 1, _loop_at_a_time(H),
                               rtol=1e-10)


def test_arm_open_loop_refuses_a_q_beyond_the_files_limits():
    arm = load_arm(PUMA)                     # joint1 within +/-160 deg (the file's limits)
    with pytest.raises(ValueError, match=r"joint1"):
        arm_open_loop(arm, np.radians([170.0, -45.0, 45.0, 0.0, 30.0, 0.0]))


def test_a_damped_arms_loop_takes_the_decoupler_model_and_sees_instability(tmp_path):
    """A damped joint (b / I = 300 1/s, tests/test_arm_loops.py's rotor): the decoupler's
    model enters the damped plant (a 30 % inertia error moves L), and gains past the
    boundary are unstable (the damped path's own pole check, just past |z| = 1)."""
    from test_arm_loop import damped_rotor_urdf

    from scara_drake.systems.arm_blocks import ArmGains

    path = tmp_path / "damped.urdf"
    path.write_text(damped_rotor_urdf("damped_joint", 1e-3, 0.3))
    arm = load_arm(path)
    model = arm.perturbed(0.3, np.ones(len(arm.uncertain_parameters)))
    a, b = arm_open_loop(arm, [0.0]), arm_open_loop(arm, [0.0], model=model)
    assert np.max(np.abs(b.L[:, 0] / a.L[:, 0] - 1)) > 0.1
    # the damped loop's largest pole: 0.916 at wd 130 Hz, 1.020 at 150 Hz (the
    # closed_loop_poles of the damped plant and its velocity-reading PD, beside the test)
    stable = {wd: arm_open_loop(arm, [0.0], gains=ArmGains((wd,), (1.0,))).closed_loop_stable
              for wd in (130.0, 150.0)}
    assert stable == {130.0: True, 150.0: False}


def test_a_configuration_of_ints_is_the_floats_in_every_loop():
    arm = load_arm(TWO_LINK)
    a, b = arm_open_loop(arm, [0, 1]), arm_open_loop(arm, [0.0, 1.0])
    np.testing.assert_array_equal(a.L, b.L)
    for ja, jb in zip(a.joints, b.joints, strict=True):
        ma, mb = ja.model(), jb.model()
        np.testing.assert_array_equal(ma.A, mb.A)
        assert ja.own_loop_stable() == jb.own_loop_stable()
