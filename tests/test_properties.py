"""Property-based tests (Hypothesis) of the public entry points: each property is a physical
or contractual law that must hold for every input Hypothesis finds, not "does not crash".

Model (parameters, perturbed, with_payload), kinematics (forward then inverse on either
branch), trajectories (limits, rest at both ends), gains (pole placement), closed-loop
options (the period and the delay rule) and the batched margins (invariances).
"""

import math

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from scara_drake import ScaraParameters, build_closed_loop, dynamics, kinematics, simulate
from scara_drake.analysis import corner_margins_db
from scara_drake.diagrams import ClosedLoopOptions
from scara_drake.gains import OuterLoopGains
from scara_drake.parameters import INERTIAL_FIELDS
from scara_drake.trajectory import Q_LIMIT_RAD, PointToPoint

NOMINAL = ScaraParameters.nominal()
FAST = settings(max_examples=60, deadline=None)
SLOW = settings(max_examples=12, deadline=None)      # Drake builds or simulates

positive = st.floats(1e-3, 50.0)
angle = st.floats(-Q_LIMIT_RAD, Q_LIMIT_RAD)
pose = st.tuples(angle, angle, angle)
#: strictly inside the stoppers (a joint AT its stopper is a safety stop, section 2.1)
inside = st.floats(-Q_LIMIT_RAD * (1 - 1e-9), Q_LIMIT_RAD * (1 - 1e-9))
signs = st.lists(st.floats(-1.0, 1.0), min_size=9, max_size=9)
corner = st.lists(st.sampled_from([-1.0, 1.0]), min_size=9, max_size=9)


@st.composite
def parameters(draw):
    """Physically possible links: positive masses and central inertias, any COM offsets."""
    kw = {f"m{i}": draw(st.floats(0.05, 20.0)) for i in (1, 2, 3)}
    kw |= {f"I{i}": draw(st.floats(1e-4, 2.0)) for i in (1, 2, 3)}
    kw |= {f"L{i}": draw(st.floats(0.0, 0.6)) for i in (1, 2, 3)}
    kw |= {"R1": draw(st.floats(0.05, 0.6)), "R2": draw(st.floats(0.05, 0.6)),
           "R3": draw(st.floats(0.0, 0.5)), "m_carriage": draw(st.floats(0.5, 20.0))}
    return ScaraParameters(**kw)


# ---------------------------------------------------------------------------- parameters
@FAST
@given(parameters(), pose)
def test_mass_matrix_is_symmetric_positive_definite(p, q):
    """Kinetic energy qd' M qd / 2 > 0 for any physical links and configuration (eq. C.2)."""
    M = dynamics.mass_matrix(np.array(q), p.bps())
    np.testing.assert_array_equal(M, M.T)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    # the base parameters of eq. 2.4 that are inertias are positive
    a = p.bps()
    assert a[0] > 0 and a[4] > 0 and a[5] > 0


@FAST
@given(st.sampled_from(["m1", "I2", "m_carriage", "R1", "I3"]),
       st.one_of(st.floats(max_value=0.0), st.just(math.nan), st.just(math.inf)))
def test_an_impossible_parameter_is_refused_by_name(name, value):
    with pytest.raises(ValueError, match=name):
        NOMINAL.replace(**{name: value})


@FAST
@given(parameters(), st.floats(0.0, 0.95), signs)
def test_perturbed_scales_exactly_the_nine_inertial_parameters(p, fraction, s):
    q = p.perturbed(fraction, s)
    np.testing.assert_allclose(q.inertial_vector(), p.inertial_vector() * (1 + fraction *
                                                                            np.array(s)),
                               rtol=1e-15)
    assert (q.R1, q.R2, q.R3, q.m_carriage) == (p.R1, p.R2, p.R3, p.m_carriage)
    assert p.perturbed(0.0, s) == p


@FAST
@given(st.floats(1.0, 3.0), corner)
def test_perturbed_refuses_a_non_positive_mass_by_name(fraction, s):
    assume(any(v < 0 for k, v in zip(INERTIAL_FIELDS, s, strict=True) if k[0] in "mI"))
    with pytest.raises(ValueError, match=r"makes (m|I)\d"):
        NOMINAL.perturbed(fraction, s)


@FAST
@given(parameters(), st.floats(0.0, 10.0), st.floats(-0.5, 0.8))
@example(ScaraParameters(m1=1.0, I1=1.0, L1=0.0, m2=1.0, I2=1.0, L2=0.0, m3=8.0, I3=1e-4,
                         L3=0.25, R1=0.5, R2=0.5, R3=0.0, m_carriage=1.0), 1e-15, 0.234375)
def test_with_payload_conserves_mass_moment_and_inertia_about_the_wrist(p, mp, lp):
    """Eqs. G.1-G.3: the payload adds its mass, its first moment and (Huygens-Steiner) its
    inertia about the wrist axis; the link's central inertia stays positive."""
    q = p.with_payload(mp, lp)
    assert q.m3 == pytest.approx(p.m3 + mp, rel=1e-14)
    assert q.m3 * q.L3 == pytest.approx(p.m3 * p.L3 + mp * lp, rel=1e-12, abs=1e-14)
    about_wrist = p.I3 + p.m3 * p.L3**2 + mp * lp**2
    assert q.I3 + q.m3 * q.L3**2 == pytest.approx(about_wrist, rel=1e-12)
    # parallel axes: the point mass can only add inertia about the new centre of mass (to the
    # round-off of the Huygens-Steiner subtraction, relative to the inertia about the wrist)
    assert q.I3 >= p.I3 - 1e-12 * about_wrist
    assert q.vertical_mass == pytest.approx(p.vertical_mass + mp, rel=1e-14)


# ---------------------------------------------------------------------------- kinematics
@FAST
@given(pose, st.sampled_from([1, -1]))
def test_inverse_recovers_the_pose_on_either_branch(q, branch):
    """forward(inverse(pose)) is the pose; the branch sets the sign of sin(q2); asked for the
    branch q itself is on, near q, inverse returns q."""
    q = np.array(q)
    x, y, th = kinematics.forward(q)
    s2 = math.sin(q[1])
    assume(abs(s2) > 1e-6)                    # away from the stretched/folded singularity
    try:
        qi = kinematics.inverse(x, y, th, elbow=branch, near=q)
    except kinematics.UnreachableError:      # the other branch may leave the +/-320 deg range
        assume(False)
    xi, yi, thi = kinematics.forward(qi)
    assert math.hypot(xi - x, yi - y) < 1e-9
    assert abs(math.remainder(thi - th, 2 * math.pi)) < 1e-9
    assert branch * math.sin(qi[1]) >= -1e-9
    assert np.all(np.abs(qi) <= Q_LIMIT_RAD + 1e-9)
    if branch * s2 > 0:
        np.testing.assert_allclose(qi, q, atol=1e-7)


# ---------------------------------------------------------------------------- trajectories
limit = st.floats(0.1, 50.0)


@FAST
@given(pose, pose, st.tuples(limit, limit, limit), st.tuples(limit, limit, limit),
       st.one_of(st.none(), st.floats(1.0, 500.0)), st.sampled_from([None, 1e-3, 2.5e-4]),
       st.floats(0.0, 2.0))
def test_point_to_point_respects_its_limits_and_rests_at_both_ends(q0, q1, v, a, j, grid,
                                                                   t0):
    if grid is not None:            # a grid move starts on its grid (audit 14)
        t0 = round(t0 / grid) * grid
    m = PointToPoint(q0, q1, v, a, j_max=j, time_grid=grid, t_start=t0)
    t = np.concatenate([np.linspace(t0 - 0.1, m.t_end + 0.1, 1500), m.switch_times()])
    q, qd, qdd = m.evaluate(t)
    assert np.all(np.abs(qd) <= np.array(v) * (1 + 1e-9) + 1e-12)
    assert np.all(np.abs(qdd) <= np.array(a) * (1 + 1e-9) + 1e-9)
    for tt, qq in ((t0, q0), (m.t_end, q1)):
        qe, qde, qdde = m.evaluate(tt)
        np.testing.assert_allclose(qe, qq, atol=1e-12)
        np.testing.assert_allclose(qde, 0.0, atol=1e-9)
    # no overshoot: every joint stays between its end points
    lo, hi = np.minimum(q0, q1), np.maximum(q0, q1)
    assert np.all((q >= lo - 1e-12) & (q <= hi + 1e-12))
    if grid is not None:
        k = m.duration / grid
        assert abs(k - round(k)) < 1e-6


# ---------------------------------------------------------------------------- gains
@FAST
@given(st.tuples(positive, positive, positive), st.tuples(*[st.floats(0.05, 1.0)] * 3))
def test_pd_gains_place_the_error_poles(wd, zeta):
    """e'' + kd e' + kp e = 0 (eq. 3.6 with a perfect model) has its poles at natural
    frequency 2 pi wd with damping zeta (pole placement, eq. 4.4)."""
    g = OuterLoopGains(wd_hz=wd, zeta=zeta)
    for k in range(3):
        poles = np.roots([1.0, g.kd[k], g.kp[k]])
        w = 2 * math.pi * wd[k]
        np.testing.assert_allclose(np.abs(poles), w, rtol=1e-6)
        np.testing.assert_allclose(-poles.real / np.abs(poles), zeta[k], rtol=1e-6, atol=1e-9)


@FAST
@given(st.sampled_from(["wd_hz", "observer_hz", "zeta", "lowpass_hz"]),
       st.one_of(st.floats(max_value=0.0), st.just(math.nan)))
def test_impossible_gains_are_refused_by_name(name, value):
    with pytest.raises(ValueError, match=name):
        OuterLoopGains(wd_hz=(3.0, 1.0, 4.0)).replace(**{name: (value, 1.0, 1.0)})


# ---------------------------------------------------------------------------- options
@FAST
@given(st.floats(100.0, 20000.0), st.floats(0.0, 2.0))
def test_closed_loop_options_period_and_delay_rule(rate, delay_periods):
    """The period is 1 / rate; a computation delay must stay below one period (App. M)."""
    T = 1.0 / rate
    delay = delay_periods * T
    if delay < T:
        o = ClosedLoopOptions(sample_rate_hz=rate, delay_s=delay)
        assert o.period == T and o.delay_s == delay
    else:
        with pytest.raises(ValueError, match="delay_s"):
            ClosedLoopOptions(sample_rate_hz=rate, delay_s=delay)


@FAST
@given(st.sampled_from(["error_bound_rad", "sample_rate_hz", "encoder_counts_per_rev"]),
       st.one_of(st.floats(max_value=0.0), st.just(math.nan), st.just(math.inf)))
def test_closed_loop_options_refuse_impossible_values_by_name(name, value):
    with pytest.raises(ValueError, match=name):
        ClosedLoopOptions(**{name: value})


@SLOW
@given(st.tuples(inside, inside, inside), st.booleans(), st.booleans())
def test_a_loop_at_rest_stays_at_rest(q, flexible, fused):
    """Equilibrium: a zero-length move with a perfect model holds still within an encoder
    count, whatever the start pose (every discrete state starts at rest, DRAKE_NOTES)."""
    m = PointToPoint(q, q, 1.0, 1.0, time_grid=1e-3)
    r = simulate(build_closed_loop(outer_loop="observer_corrector", motion=m,
                                   flexible=flexible, fused=fused), 0.15)
    assert r.status.completed
    assert np.max(np.abs(r.error)) <= 2 * math.pi / 4e6 * (1 + 1e-9)


# ---------------------------------------------------------------------------- margins
@SLOW
@given(pose, st.integers(-1, 1), st.integers(-1, 1), st.floats(-3.0, 3.0),
       st.floats(0.005, 0.3))
def test_margins_ignore_the_shoulder_and_are_periodic(q, k2, k3, q1, error):
    """The dynamics depend on the elbow and wrist angles only, 2 pi periodically: so do the
    margins of every corner; a perfect model decouples (only round-off couples: > 200 dB).
    Both poses within the +/-320 deg stoppers (the analysis refuses others)."""
    q = np.array(q)
    moved = q + np.array([0.0, 2 * math.pi * k2, 2 * math.pi * k3])
    moved[0] = q1
    assume(np.all(np.abs(moved) <= Q_LIMIT_RAD))
    a, b = corner_margins_db(error, [q, moved])
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
    assert np.all(corner_margins_db(0.0, [q, moved]) > 200.0)
