"""Tests of identification.excitation: the Swevers excitation as a limited, periodic motion."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake import build_closed_loop, simulate
from scara_drake.dynamics import regressor
from scara_drake.identification import (
    ExcitationLimits,
    FourierExcitation,
    excitation_trajectory,
    scaled_condition_number,
)
from scara_drake.systems.planner import make_planner

LIMITS = ExcitationLimits(q_amplitude_rad=(2.0, 2.5, 3.0), qd_max_rad_s=(3.0, 4.0, 5.0),
                          qdd_max_rad_s2=(6.0, 8.0, 10.0), q_center_rad=(0.5, 0.0, -0.3))


@pytest.fixture(scope="module")
def exc():
    return excitation_trajectory(20.0, harmonics=5, base_hz=0.1, limits=LIMITS, seed=1,
                                 candidates=16)


def test_respects_every_limit_on_a_dense_grid(exc):
    # independent of the class's own peak search: evaluate densely over the whole motion
    t = np.linspace(0.0, exc.duration, 200_001)
    q, qd, qdd = exc.evaluate(t)
    assert np.all(np.abs(q - LIMITS.q_center_rad) <= np.asarray(LIMITS.q_amplitude_rad))
    assert np.all(np.abs(qd) <= np.asarray(LIMITS.qd_max_rad_s))
    assert np.all(np.abs(qdd) <= np.asarray(LIMITS.qdd_max_rad_s2))
    assert exc.within(LIMITS)
    # and it uses them: each joint reaches one of its limits (within 1 %)
    peaks = exc.peaks()
    used = np.max(np.stack([peaks[k] / np.asarray(getattr(LIMITS, k)) for k in peaks]), axis=0)
    assert np.all(used > 0.99)


def test_derivatives_are_consistent(exc):
    t = np.linspace(1.0, 2.0, 2001)
    q, qd, qdd = exc.evaluate(t)
    dt = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(q, dt, axis=0)[5:-5], qd[5:-5], atol=1e-4)
    np.testing.assert_allclose(np.gradient(qd, dt, axis=0)[5:-5], qdd[5:-5], atol=1e-3)


def test_starts_and_ends_at_rest_and_is_periodic(exc):
    assert exc.duration == pytest.approx(20.0) and exc.periods == 2
    for t in (0.0, exc.duration, exc.period):
        _, qd, qdd = exc._series(np.array([t]))             # the series itself, not the hold
        assert np.all(np.abs(qd) < 1e-9) and np.all(np.abs(qdd) < 1e-9)
    q0, _, _ = exc.evaluate(0.0)
    q1, qd1, _ = exc.evaluate(exc.duration + 0.5)
    np.testing.assert_allclose(q0, q1, atol=1e-12)
    np.testing.assert_allclose(qd1, 0.0)
    np.testing.assert_allclose(exc.evaluate(7.3)[0], exc.evaluate(17.3)[0], atol=1e-12)


def test_condition_number_is_small_and_reported(exc):
    # recomputed independently over both periods
    t = np.arange(0.0, exc.duration, 0.01)
    k = scaled_condition_number(regressor(*exc.evaluate(t)))
    assert k == pytest.approx(exc.condition_number, rel=0.02)
    assert exc.condition_number < 2.0
    # the optimisation is worth it: an unoptimised random series of the same family
    rough = excitation_trajectory(20.0, limits=LIMITS, seed=1, candidates=1, refine=False)
    assert rough.condition_number > exc.condition_number


def test_drives_the_closed_loop_as_a_motion(exc):
    # the planner plays exactly the series at the servo instants
    planner = make_planner(exc)
    ctx = planner.CreateDefaultContext()
    for t in (0.0, 3.217, 12.5, exc.duration, exc.duration + 0.4):
        ctx.SetTime(t)
        ref = [planner.GetOutputPort(n).Eval(ctx) for n in ("q_ref", "qd_ref", "qdd_ref")]
        tk = round(t / 1e-3) * 1e-3
        if abs(t - tk) < 1e-12:
            for got, want in zip(ref, exc.evaluate(t), strict=True):
                np.testing.assert_allclose(got, want, atol=1e-9)
    short = excitation_trajectory(5.0, base_hz=0.2, limits=ExcitationLimits(
        q_amplitude_rad=0.5, qd_max_rad_s=1.0, qdd_max_rad_s2=2.0), candidates=2,
        refine=False)
    res = simulate(build_closed_loop(outer_loop="pd", motion=short, flexible=False,
                                     fused=True), 5.5)
    assert res.status.completed
    assert np.max(np.abs(res.error)) < 1e-3


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="whole number of periods"):
        excitation_trajectory(15.0, base_hz=0.1)
    with pytest.raises(ValueError, match="harmonics"):
        excitation_trajectory(10.0, harmonics=1)
    with pytest.raises(ValueError, match="320 deg"):
        ExcitationLimits(q_amplitude_rad=3.0, q_center_rad=3.0)
    with pytest.raises(ValueError, match="qd_max_rad_s must be > 0"):
        ExcitationLimits(qd_max_rad_s=(1.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="start at rest"):
        FourierExcitation(np.ones((3, 3)), np.zeros((3, 3)), 0.0, base_hz=0.1)
    with pytest.raises(ValueError, match="shape"):
        FourierExcitation(np.zeros((2, 3)), np.zeros((2, 3)), 0.0, base_hz=0.1)


def test_single_harmonic_pair_is_the_hand_derivation():
    # two harmonics, constraints force a2 = -a1/2 and b2 = -b1/4; check q(0) and qd
    a = np.array([[0.2, -0.1]] * 3)
    b = np.array([[0.4, -0.1]] * 3)
    ex = FourierExcitation(a, b, (0.1, 0.0, -0.1), base_hz=0.5)
    q0, _, _ = ex.evaluate(0.0)
    np.testing.assert_allclose(q0, np.array([0.1, 0.0, -0.1]) + 0.3)
    w = 2 * math.pi * 0.5
    t = 0.3
    _, qd, _ = ex.evaluate(t)
    want = 0.2 * w * math.cos(w * t) - 0.1 * 2 * w * math.cos(2 * w * t) \
        - 0.4 * w * math.sin(w * t) + 0.1 * 2 * w * math.sin(2 * w * t)
    np.testing.assert_allclose(qd, want)


# velocity binds first on every joint: a wide excursion and a loose acceleration limit
VELOCITY_BOUND = ExcitationLimits(q_amplitude_rad=3.0, qd_max_rad_s=(0.6, 0.8, 1.0),
                                  qdd_max_rad_s2=50.0, q_center_rad=(0.0, 0.1, -0.1))


@pytest.mark.parametrize("refine", [False, True])
def test_a_binding_velocity_limit_is_reached_and_never_exceeded(refine):
    """With qd_max the tightest limit, the trajectory's peak speed equals it (to 0.1 %: the
    generator keeps a 1e-4 margin) and never exceeds it. The speed comes from the sampled
    positions alone (central differences at 1 ms, error h^2/6 q''' ~ 1e-7 relative), not
    from the generator's own derivative, which a velocity scaling error would share."""
    exc = excitation_trajectory(20.0, harmonics=5, base_hz=0.1, limits=VELOCITY_BOUND, seed=3,
                                candidates=8, refine=refine)
    h = 1e-3
    t = np.arange(0.0, exc.duration + h / 2, h)
    q = exc.evaluate(t)[0]
    qd = (q[2:] - q[:-2]) / (2 * h)
    qdd = (q[2:] - 2 * q[1:-1] + q[:-2]) / h**2
    limit = np.asarray(VELOCITY_BOUND.qd_max_rad_s)
    speed = np.max(np.abs(qd), axis=0)
    assert np.all(speed <= limit), f"peak speed {speed} rad/s above the limit {limit}"
    assert np.all(speed >= limit * (1 - 1e-3)), f"peak speed {speed} rad/s, limit {limit}"
    # the other limits do not bind (so it is the velocity scaling that set the size)
    assert np.all(np.max(np.abs(qdd), axis=0) < 0.5 * 50.0)
    assert np.all(np.max(np.abs(q - VELOCITY_BOUND.q_center_rad), axis=0) < 0.5 * 3.0)
