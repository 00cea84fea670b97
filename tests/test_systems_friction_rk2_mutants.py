"""Survivor tests of the coupled-arm RK2 checks (systems/friction.py: _check_damper,
_check_bristle, _worst_unit_mode, bristle_for_arm): the refusals' full messages, the
viscous part of the stuck check, the overdamped bristle, the empty and indefinite inputs,
and the bristle's direction D ~ 1 / max_q (M^-1)_jj. Independent references: the stuck
arm's 6 x 6 eigenvalues written out, and the scalar mode s^2 + 2 zeta omega s + omega^2."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake import ScaraParameters
from scara_drake.dynamics import mass_matrix
from scara_drake.systems.friction import JointFriction, bristle_for_arm, check_rk2_stable

BPS = ScaraParameters.nominal().bps()
H = 1e-3
G = np.linspace(-math.pi, math.pi, 37)
INV = np.linalg.inv(mass_matrix(np.array([[0.0, a, b] for a in G for b in G]), BPS))


def _growth(k, c) -> float:
    a = np.zeros((len(INV), 6, 6))
    a[:, :3, 3:] = np.eye(3)
    a[:, 3:, :3] = -INV * np.asarray(k)[None, None, :]
    a[:, 3:, 3:] = -INV * np.asarray(c)[None, None, :]
    z = np.linalg.eigvals(a) * H
    return float(np.abs(1 + z + z * z / 2).max())


def test_the_viscous_part_adds_to_the_bristles_damping():
    # a lightly damped arm bristle (zeta 0.2) with fv 5 N m s/rad on the wrist: with the
    # damping c + fv the stuck arm is stable; c - fv would grow 1.06 a step
    k, c = bristle_for_arm(BPS, period=H, omega_h=1.0, damping_ratio=0.2)
    fv = np.array([0.0, 0.0, 5.0])
    assert _growth(k, np.array(c) + fv) < 0.995
    assert _growth(k, np.array(c) - fv) > 1.05
    check_rk2_stable(JointFriction(fv=tuple(fv), bristle=(k, c)), BPS, H)


def test_the_stuck_refusal_in_full():
    k1, c1 = bristle_for_arm(BPS, period=H)
    k, c = tuple(2.2 ** 2 * x for x in k1), tuple(2.2 * x for x in c1)
    with pytest.raises(ValueError) as err:
        check_rk2_stable(JointFriction(bristle=(k, c)), BPS, H)
    text = str(err.value)
    assert "which the plant's fixed 1 ms RK2 step grows by 1.22 per step (stable below 1)" \
        in text
    assert text.endswith(
        "(stable below 1): the stuck joints would ring until the slip projection clips "
        "them, and ring. Size it on the arm with bristle_for_arm(bps, period=...) at "
        "omega_h <= 1 and damping_ratio 1 (bristle_for takes a single joint's inertia, "
        "which the coupled arm's 1 / (M^-1)_jj undercuts), or raise the sample rate")
    # a 0.5 ms step names itself
    with pytest.raises(ValueError, match=r"fixed 0\.5 ms RK2 step grows by"):
        check_rk2_stable(JointFriction(bristle=(tuple(4 * x for x in k),
                                                tuple(2 * x for x in c))), BPS, 5e-4)


def test_the_damper_refusal_in_full():
    law = JointFriction(fc=(2.0, 1.0, 0.3), fv=(1.0, 0.5, 0.1))
    with pytest.raises(ValueError) as err:
        check_rk2_stable(law, BPS, H)
    text = str(err.value)
    assert "the plant's fixed 1 ms RK2 step needs below 2000 1/s: the stopped joints " \
           "would chatter. Each joint alone is within its limit; scale max(fc, fs) and fv " \
           "together by at most 0.748, or raise velocity_tolerance, or the sample rate " \
           "(a shorter step)" in text
    with pytest.raises(ValueError, match=r"fixed 0\.25 ms RK2 step needs below 8000 1/s"):
        check_rk2_stable(JointFriction(fc=tuple(4 * x for x in law.fc),
                                       fv=tuple(4 * x for x in law.fv)), BPS, 2.5e-4)


@pytest.mark.parametrize("omega_h, zeta, growth", [(2.2, 1.0, 1.22), (1.0, 2.0, 4.232),
                                                   (1.9, 0.3, 1.308)])
def test_bristle_for_arm_refuses_by_the_stiffest_modes_growth(omega_h, zeta, growth):
    """The stiffest stuck mode (mu = 1) is s^2 + 2 zeta omega s + omega^2: its two roots
    written out; an overdamped bristle (zeta 2) fails too, by its fast real root."""
    r = np.roots([1.0, 2 * zeta * omega_h, omega_h ** 2])
    assert np.abs(1 + r + r * r / 2).max() == pytest.approx(growth, abs=1e-3)
    with pytest.raises(ValueError) as err:
        bristle_for_arm(BPS, period=H, omega_h=omega_h, damping_ratio=zeta)
    assert str(err.value) == (
        f"bristle_for_arm: omega_h = {omega_h!r} with damping_ratio = {zeta!r} leaves a "
        f"stuck mode (mu = 1 of the stiffest) that one RK2 step of the period grows by "
        f"{growth:.4g}: lower omega_h or bring damping_ratio toward 1")


def test_bristle_for_arm_refuses_no_rows_and_a_mass_matrix_with_one_negative_eigenvalue():
    with pytest.raises(ValueError, match=r"bristle_for_arm: bps must be 6 finite"):
        bristle_for_arm(np.zeros((0, 6)), period=H)
    bad = BPS.copy()
    bad[0] = -bad[0]                    # M(q) then has exactly one negative eigenvalue
    ev = np.linalg.eigvalsh(np.linalg.inv(mass_matrix(np.zeros(3), bad)))
    assert (ev < 0).sum() == 1
    with pytest.raises(ValueError) as err:
        bristle_for_arm(bad, period=H)
    assert str(err.value) == (
        f"bristle_for_arm: the base parameters {tuple(float(x) for x in bad)!r} give a mass "
        "matrix that is not positive definite on the grid")


def test_the_bristles_direction_is_the_inverse_of_the_worst_inverse_inertia():
    # D ~ diag(1 / max_q (M^-1)_jj), written out on a 5-degree grid (the library's)
    g = np.linspace(-math.pi, math.pi, 73)
    inv = np.linalg.inv(mass_matrix(np.array([[0.0, a, b] for a in g for b in g]), BPS))
    d0 = 1.0 / np.diagonal(inv, axis1=1, axis2=2).max(axis=0)
    k, _ = bristle_for_arm(BPS, period=H)
    np.testing.assert_allclose(np.array(k) / k[0], d0 / d0[0], rtol=1e-12)
