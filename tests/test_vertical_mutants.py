"""Tests for the surviving mutants of scara_drake/vertical.py (issue 26, docs/mutation.md).

Each asserts a value derived independently (section 7.3's numbers, a physical law: the
friction's sign and size, gravity compensation m g, the encoder's read-ahead z(t - Tc),
the DAC's 1 count = 1 N). They live apart from the module's main test files so that
mutmut re-tests only the survivors when tests are added here: editing a test file resets
every verdict of the functions its tests cover (a full re-run of the module).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from scara_drake.constants import GRAVITY, VERTICAL_M_PER_COUNT
from scara_drake.parameters import ScaraParameters
from scara_drake.simulation import SimulationStatus
from scara_drake.vertical import (
    FrictionModel,
    MoveReference,
    SequenceReference,
    VerticalResult,
    _check,
    _integration_step,
    build_vertical_loop,
    lyapunov,
    move_reference,
    sequence_reference,
    simulate_vertical,
    step_reference,
)

M = 20.5
T = 1e-3
STROKE = 0.88
COUNT = VERTICAL_M_PER_COUNT


# ============================================================== references (section 7.3)
@pytest.mark.parametrize(("damping", "expected"), [
    (1.0, 20.0 / (2 * math.pi)),                        # critically damped: the pole w
    (0.5, 20.0 / (0.5 * 2 * math.pi)),                  # underdamped: the envelope zeta w
    (2.0, 20.0 / (2 * math.pi * (2.0 - math.sqrt(3.0)))),   # overdamped: the slow pole
])
def test_step_reference_duration_is_twenty_time_constants_of_its_slowest_mode(damping,
                                                                             expected):
    ref = step_reference(0.01, natural_hz=1.0, damping=damping)
    assert ref.duration == pytest.approx(expected, rel=1e-12)
    # at the end the slowest mode has decayed by e^-20 (2e-9 of the step, the prefactor
    # of the overdamped mode being about 1.08)
    assert abs(ref.evaluate(ref.duration)[0] - 0.01) < 0.01 * 3e-8 * (1 + 20 * (damping == 1))


@pytest.mark.parametrize("damping", [0.3, 1.0, 1.0 + 1e-7, 3.0])
@pytest.mark.parametrize("hz", [0.5, 2.0])
def test_step_reference_scalar_and_array_evaluations_agree(damping, hz):
    """The math (scalar) and numpy (array) branches are one closed form; before t = 0 at
    rest at zero, and at t = 0 still at rest (z'' jumps there: not compared)."""
    ref = step_reference(-0.02, natural_hz=hz, damping=damping)
    t = np.array([-0.5, 0.0, 1e-3, 0.07, 0.31, 1.2, 4.0])
    za, zda, zdda = ref.evaluate(t)
    for k, tk in enumerate(t):
        zs = ref.evaluate(float(tk))
        assert all(isinstance(x, float) for x in zs)
        n = 2 if tk == 0.0 else 3
        np.testing.assert_allclose(zs[:n], (za[k], zda[k], zdda[k])[:n], rtol=1e-12,
                                   atol=1e-18)
    assert (za[:2] == 0).all() and (zda[:2] == 0).all() and zdda[0] == 0.0
    assert ref.evaluate(-1e-9) == (0.0, 0.0, 0.0)
    # the ODE z'' = w^2 (step - z) - 2 zeta w z' and its initial acceleration w^2 step
    w = 2 * math.pi * hz
    np.testing.assert_allclose(zdda[2:], w * w * (-0.02 - za[2:]) - 2 * damping * w * zda[2:],
                               rtol=1e-9, atol=1e-12)
    assert ref.evaluate(1e-12)[2] == pytest.approx(w * w * -0.02, rel=1e-6)


def test_step_reference_velocity_is_the_derivative_of_its_position():
    for damping in (0.3, 1.0, 3.0):
        ref = step_reference(0.01, natural_hz=2.0, damping=damping)
        t = np.linspace(0.01, 2.0, 400)
        h = 1e-6
        z1, _, _ = ref.evaluate(t + h)
        z0, _, _ = ref.evaluate(t - h)
        _, zd, _ = ref.evaluate(t)
        np.testing.assert_allclose((z1 - z0) / (2 * h), zd, atol=1e-8)
        zd1, zd0 = ref.evaluate(t + h)[1], ref.evaluate(t - h)[1]
        np.testing.assert_allclose((zd1 - zd0) / (2 * h), ref.evaluate(t)[2], atol=1e-6)


def test_step_reference_limits_and_their_names():
    assert step_reference(STROKE).step_m == STROKE          # the whole stroke is a step
    assert step_reference(-STROKE).step_m == -STROKE
    for bad, name in ((dict(step_m=STROKE + 1e-9), "step_m"),
                      (dict(step_m=-STROKE - 1e-9), "step_m"),
                      (dict(step_m=0.01, natural_hz=0.0), "natural_hz"),
                      (dict(step_m=0.01, damping=0.0), "damping"),
                      (dict(step_m=0.01, damping=float("inf")), "damping")):
        with pytest.raises(ValueError, match=f"^{name} "):
            step_reference(**bad)
    ref = step_reference(0.01, 3.0, 0.7)
    assert (ref.step_m, ref.natural_hz, ref.damping) == (0.01, 3.0, 0.7)
    # section 7.3's reference model: 1 Hz, critically damped, unless told otherwise
    ref = step_reference(0.01)
    assert (ref.natural_hz, ref.damping) == (1.0, 1.0)
    with pytest.raises(ValueError, match="^step_m must be finite"):
        step_reference(float("nan"))
    with pytest.raises(ValueError, match=r"^step_m = 1\.0 m lies beyond the 0\.88 m stroke of "
                                         r"the vertical axis$"):
        step_reference(1.0)


def test_move_reference_on_and_off_the_servo_grid():
    free = move_reference(0.2, 0.09, 0.45, time_grid=None)
    # 0.2 s ramps at 0.45 m/s^2 to 0.09 m/s, cruise 0.2 / 0.09 - 0.2 s: exactly
    assert free.duration == pytest.approx(0.2 / 0.09 + 0.2, rel=1e-12)
    grid = move_reference(0.2, 0.09, 0.45)
    assert grid.time_grid == pytest.approx(T)
    n = grid.duration / T
    assert abs(n - round(n)) < 1e-6 and free.duration <= grid.duration < free.duration + 3 * T
    assert grid.evaluate(grid.duration)[0] == pytest.approx(0.2, abs=1e-12)
    assert np.max(grid.evaluate(np.linspace(0, grid.duration, 3001))[1]) <= 0.09 + 1e-12
    with pytest.raises(ValueError, match="^time_grid must be positive"):
        move_reference(0.2, 0.09, 0.45, time_grid=0.0)
    with pytest.raises(ValueError, match="^a_max must be positive"):
        move_reference(0.2, 0.09, -1.0)
    with pytest.raises(ValueError, match="^t_start must be non-negative"):
        move_reference(0.2, 0.09, 0.45, t_start=-1.0)
    with pytest.raises(ValueError, match="^distance_m = "):
        move_reference(-STROKE - 1e-6, 0.09, 0.45)
    assert move_reference(-STROKE, 0.09, 0.45).distance_m == -STROKE
    with pytest.raises(ValueError, match="^distance_m must be finite"):
        move_reference(float("nan"), 0.09, 0.45)
    with pytest.raises(ValueError, match=r"^distance_m = 1\.0 m lies beyond the 0\.88 m "
                                         r"stroke$"):
        move_reference(1.0, 0.09, 0.45)
    # a move longer than the longest motion (600 s) is refused, naming the reference
    for grid in (T, None):
        with pytest.raises(ValueError, match="^MoveReference: v_max"):
            move_reference(0.1, 1e-5, 1.0, time_grid=grid)
    with pytest.raises(ValueError, match="^MoveReference: time_grid"):
        move_reference(0.1, 0.1, 1.0, time_grid=700.0)


def test_move_reference_is_shifted_by_t_start_and_mirrored_by_the_sign():
    a = move_reference(0.05, 0.1, 1.0, time_grid=None)
    b = move_reference(-0.05, 0.1, 1.0, t_start=0.7, time_grid=None)
    assert b.duration == pytest.approx(a.duration + 0.7, rel=1e-12)
    t = np.linspace(-0.2, 1.5, 171)
    for x, y in zip(a.evaluate(t), b.evaluate(t + 0.7), strict=True):
        np.testing.assert_allclose(y, -x, atol=1e-15)
    # a scalar time gives floats; the move ends at rest at the distance
    z, zd, zdd = b.evaluate(b.duration + 0.3)
    assert isinstance(z, float) and z == pytest.approx(-0.05) and zd == 0.0 and zdd == 0.0
    np.testing.assert_allclose(b.commanded_velocity_zero_time(), [b.duration])
    still = move_reference(0.0, 0.1, 1.0, t_start=0.5)
    assert still.duration == pytest.approx(0.5)
    assert still.commanded_velocity_zero_time().size == 0
    assert still.evaluate(0.6) == (0.0, 0.0, 0.0)
    assert MoveReference(0.0, 1.0, 1.0).duration == 0.0


def test_sequence_reference_sums_its_moves_and_names_a_bad_one():
    seq = sequence_reference([(0.05, 0.1, 1.0), (-0.02, 0.2, 2.0)], dwell_s=0.25,
                             t_start=0.4)
    m1, m2 = seq.moves
    assert m1.t_start == pytest.approx(0.4) and seq.dwell_s == 0.25
    assert m2.t_start == pytest.approx(m1.duration + 0.25)
    assert seq.duration == pytest.approx(m2.duration)
    np.testing.assert_allclose(seq.commanded_velocity_zero_time(), [m1.duration, m2.duration])
    t = np.linspace(0.0, seq.duration + 0.5, 901)
    want = [x + y for x, y in zip(m1.evaluate(t), m2.evaluate(t), strict=True)]
    for got, w in zip(seq.evaluate(t), want, strict=True):
        assert got.dtype == np.float64 and got.shape == t.shape
        np.testing.assert_allclose(got, w, atol=1e-15)
    z, zd, zdd = seq.evaluate(m1.duration + 0.1)         # dwelling between the moves
    assert isinstance(z, float) and z == pytest.approx(0.05) and zd == 0.0 and zdd == 0.0
    assert seq.evaluate(seq.duration + 1.0)[0] == pytest.approx(0.03)
    assert SequenceReference(()).duration == 0.0
    with pytest.raises(ValueError, match=r"^moves\[1\] must be \(distance_m, v_max, a_max\)"):
        sequence_reference([(0.05, 0.1, 1.0), (0.05, 0.1)])
    with pytest.raises(ValueError, match=r"^moves\[0\] must be"):
        sequence_reference([0.05])
    with pytest.raises(ValueError, match="^moves is empty$"):
        sequence_reference([])
    with pytest.raises(ValueError, match="^dwell_s must be non-negative"):
        sequence_reference([(0.05, 0.1, 1.0)], dwell_s=-0.1)
    with pytest.raises(ValueError, match="^t_start must be non-negative"):
        sequence_reference([(0.05, 0.1, 1.0)], t_start=-0.1)
    with pytest.raises(ValueError, match="^t_start must be non-negative"):
        sequence_reference([], t_start=-0.1)          # the start is checked first
    # by default the first move starts at 0 and the next 0.5 s after the previous ends
    d1, d2 = sequence_reference([(0.05, 0.1, 1.0), (-0.05, 0.1, 1.0)]).moves
    assert d1.t_start == 0.0 and d2.t_start == pytest.approx(d1.duration + 0.5)
    with pytest.raises(ValueError, match="^v_max must be positive"):
        sequence_reference([(0.05, 0.0, 1.0)])


# ============================================================== results: metrics, eq. 7.9
def _result(z_ref, z_measured, *, estimates=None, z=None, zd=None, zd_ref=None,
            loop=None, status=None) -> VerticalResult:
    """A VerticalResult from hand-made series (the loop: only what the methods read)."""
    n = len(z_ref)
    zeros = np.zeros(n)
    loop = loop or SimpleNamespace(moved_mass_kg=20.7, lam=10.0, gamma=np.array([30.0, 0, 0]),
                                   plant_friction=FrictionModel())
    est = None if estimates is None else np.asarray(estimates, float)
    return VerticalResult(
        t=np.arange(n) * T, z=zeros if z is None else np.asarray(z, float),
        zd=zeros if zd is None else np.asarray(zd, float), z_measured=np.asarray(z_measured),
        z_ref=np.asarray(z_ref, float), zd_ref=zeros if zd_ref is None else np.asarray(zd_ref),
        zdd_ref=zeros, force=zeros, dac_counts=zeros,
        mass_estimate=None if est is None else est[:, 0].copy(), estimates=est, s=None,
        status=status or SimulationStatus(True), loop=loop)


def test_metrics_are_the_measured_errors_own_statistics():
    z_ref = np.array([0.40, 0.40, 0.40, 0.40])
    meas = np.array([0.40, 0.40 + 3e-4, 0.40 - 4e-4, 0.40 - 1e-4])
    r = _result(z_ref, meas, estimates=[[18.0, 100, 1200], [19.0, 100, 1200],
                                        [20.0, 100, 1200], [20.4, 100, 1200]],
                status=SimulationStatus(False, "error_bound", "vertical", 0.003, "x"))
    e = np.array([0.0, -3e-4, 4e-4, 1e-4])                  # z_ref - z_measured
    np.testing.assert_allclose(r.error, e, atol=1e-15)
    np.testing.assert_allclose(r.error_counts, e / 0.444e-6, rtol=1e-9)
    m = r.metrics()
    assert m["max_error_m"] == pytest.approx(4e-4, rel=1e-9)
    assert m["final_error_m"] == pytest.approx(1e-4, rel=1e-9)     # signed, last sample
    assert m["rms_error_m"] == pytest.approx(math.sqrt((9 + 16 + 1) / 4) * 1e-4, rel=1e-9)
    assert m["max_error_counts"] == pytest.approx(4e-4 / 0.444e-6, rel=1e-9)
    assert m["final_mass_estimate_kg"] == 20.4
    assert m["true_mass_kg"] == 20.7
    assert m["completed"] is False
    assert set(m) == {"max_error_m", "final_error_m", "rms_error_m", "max_error_counts",
                      "final_mass_estimate_kg", "true_mass_kg", "completed"}
    # the largest error is the largest magnitude, whatever its sign
    assert _result(z_ref, z_ref + np.array([0, 2e-4, -1e-4, 0])).metrics()["max_error_m"] \
        == pytest.approx(2e-4)
    # a PD run has no estimate; an empty run has zero errors
    pd = _result(z_ref, meas).metrics()
    assert pd["final_mass_estimate_kg"] is None and pd["completed"] is True
    empty = _result(np.zeros(0), np.zeros(0), estimates=np.zeros((0, 3))).metrics()
    assert empty["max_error_m"] == empty["final_error_m"] == empty["rms_error_m"] == 0.0
    assert empty["max_error_counts"] == 0.0 and empty["final_mass_estimate_kg"] is None


def test_lyapunov_function_is_eq_7_9_with_the_true_state():
    """V = m s^2 / 2 + sum phi_i^2 / (2 gamma_i), s = (z' - z_ref') + lam (z - z_ref)."""
    m, fc, fv = 20.7, 90.0, 1100.0
    loop = SimpleNamespace(moved_mass_kg=m, lam=10.0, gamma=np.array([30.0, 0.0, 0.0]),
                           plant_friction=FrictionModel(fc, fv))
    z_ref = np.array([0.44, 0.441, 0.443])
    z = np.array([0.44, 0.4405, 0.4428])
    zd = np.array([0.0, 0.01, 0.02])
    zd_ref = np.array([0.0, 0.02, 0.01])
    est = np.array([[18.0, 100.0, 1200.0], [19.0, 95.0, 1150.0], [20.0, 92.0, 1120.0]])
    r = _result(z_ref, z, estimates=est, z=z, zd=zd, zd_ref=zd_ref, loop=loop)
    s = (zd - zd_ref) + 10.0 * (z - z_ref)
    phi = est - [m, fc, fv]
    np.testing.assert_allclose(lyapunov(r), 0.5 * m * s**2 + 0.5 * phi[:, 0]**2 / 30.0,
                               rtol=1e-12)
    # another lambda and all three rates (a rate of 0 leaves its parameter out, eq. 7.10)
    s2 = (zd - zd_ref) + 4.0 * (z - z_ref)
    want = 0.5 * m * s2**2 + 0.5 * (phi[:, 0]**2 / 2.0 + phi[:, 1]**2 / 5.0
                                    + phi[:, 2]**2 / 50.0)
    np.testing.assert_allclose(lyapunov(r, lam=4.0, gamma=[2.0, 5.0, 50.0]), want, rtol=1e-12)
    np.testing.assert_allclose(lyapunov(r, gamma=[0.0, 5.0, 0.0]),
                               0.5 * m * s**2 + 0.5 * phi[:, 1]**2 / 5.0, rtol=1e-12)
    # rates below 1 kg^2 / (N s) and the like count as well (any positive rate adapts)
    np.testing.assert_allclose(lyapunov(r, gamma=[0.5, 1.0, 0.0]),
                               0.5 * m * s**2 + 0.5 * (phi[:, 0]**2 / 0.5 + phi[:, 1]**2),
                               rtol=1e-12)
    # one number is the rate of every parameter
    np.testing.assert_allclose(lyapunov(r, gamma=8.0),
                               0.5 * m * s**2 + 0.5 * (phi**2).sum(axis=1) / 8.0, rtol=1e-12)
    with pytest.raises(ValueError, match="^lam must be positive"):
        lyapunov(r, lam=0.0)
    with pytest.raises(ValueError, match="^lyapunov needs an MRAC run"):
        lyapunov(_result(z_ref, z))


# ============================================================== safety stops (_check)
def _stop_loop(bound=1e-3):
    return SimpleNamespace(plant_params=SimpleNamespace(z_stroke=STROKE), error_bound_m=bound)


def test_check_finds_the_first_stop_from_the_start_sample():
    t = np.arange(6) * T
    z = np.array([0.5, 0.5, 0.5, 0.5, 0.5, 0.5])
    e = np.array([0.0, 2e-3, 0.0, 0.0, -2e-3, 0.0])
    assert _check(_stop_loop(), t, z, np.zeros(6), 0) is None
    st = _check(_stop_loop(), t, z, e, 0)
    assert (st.completed, st.reason, st.joint) == (False, "error_bound", "vertical")
    assert st.time == pytest.approx(1e-3)
    assert "+0.002 m" in st.message and "bound 0.001 m" in st.message and "0.0010 s" in st.message
    st = _check(_stop_loop(), t, z, e, 2)                   # samples before start are seen
    assert st.time == pytest.approx(4e-3) and "-0.002 m" in st.message
    assert _check(_stop_loop(), t, z, e, 5) is None
    assert _check(_stop_loop(bound=2e-3), t, z, e, 0) is None    # |e| = bound is allowed
    # the stroke ends 0 and 0.88 m are inside; beyond them a joint_limit
    edge = np.array([0.0, STROKE, 0.5, 0.5, 0.5, 0.5])
    assert _check(_stop_loop(), t, edge, np.zeros(6), 0) is None
    for zk in (-1e-6, STROKE + 1e-6):
        zz = z.copy()
        zz[3] = zk
        st = _check(_stop_loop(), t, zz, e, 2)
        assert st.reason == "joint_limit" and st.time == pytest.approx(3e-3)
        assert f"z = {zk:.4g} m" in st.message and "0..0.88 m" in st.message


def test_check_calls_an_absurd_or_failed_state_diverged():
    t = np.arange(6) * T
    z = np.full(6, 0.5)
    e = np.zeros(6)
    # beyond a stroke end by more than the stroke: no motion, a divergence
    far = z.copy()
    far[4] = -STROKE - 0.01
    st = _check(_stop_loop(), t, far, e, 0)
    assert st.reason == "diverged" and st.joint == "vertical"
    assert st.time == pytest.approx(4e-3) and "ran away" in st.message
    assert "first" not in st.message                        # nothing was unsafe before
    # ... but a stroke end only just beyond it is a joint limit
    near = z.copy()
    near[4] = 2 * STROKE - 0.01
    assert _check(_stop_loop(), t, near, e, 0).reason == "joint_limit"
    # a non-finite sample after an unsafe one names that one too
    nan = z.copy()
    nan[2], nan[4] = 0.9, np.nan
    st = _check(_stop_loop(), t, nan, e, 0)
    assert st.reason == "diverged" and st.time == pytest.approx(4e-3)
    assert "left the safe range first (z = 0.9 m" in st.message and "t = 0.0020 s" in st.message
    # a failure of the simulation at t = 4.5 ms with a finite record so far
    st = _check(_stop_loop(), t, z, e, 0, (4.5e-3, "step size"))
    assert st.reason == "diverged" and st.time == pytest.approx(4.5e-3)
    assert "the simulation failed (step size)" in st.message
    # ... and an error beyond the bound before it is named
    e2 = e.copy()
    e2[1] = 5e-3
    assert "error +0.005 m" in _check(_stop_loop(), t, z, e2, 0, (4.5e-3, "x")).message


# ============================================================== the loop's physics
@pytest.fixture(scope="module")
def pd_hold():
    """A PD holding mid-stroke on the ideal stage (no DAC, no encoder rounding)."""
    return build_vertical_loop("pd", step_reference(0.0), quantize=False, dac=False)


def test_pd_holds_the_weight_m_g_and_an_upward_disturbance_relieves_it(pd_hold):
    """At rest the motor carries the weight m g = 20.5 * 9.81 = 201.1 N (eq. 7.1 with
    z'' = 0 and no friction at rest); a constant 50 N push upwards (``disturbance_force``,
    + up) leaves m g - 50 N to the motor."""
    mg = M * GRAVITY
    r = simulate_vertical(pd_hold, 0.3)
    assert r.force[-1] == pytest.approx(mg, abs=0.05)
    assert np.max(np.abs(r.z[-50:] - 0.44)) < 1e-6
    r = simulate_vertical(pd_hold, 0.3, disturbance_force=50.0)
    assert r.force[-1] == pytest.approx(mg - 50.0, abs=0.5)
    # the PD yields to it: the stage rises until kp e = 50 N
    assert r.z[-1] > 0.44 + 1e-5


def test_the_moved_mass_and_the_weight_follow_the_payload():
    loop = build_vertical_loop("pd", step_reference(0.0), payload_kg=1.5, initial_mass_kg=22.0,
                               quantize=False, dac=False)
    assert loop.moved_mass_kg == pytest.approx(M + 1.5)
    r = simulate_vertical(loop, 0.3)
    assert r.force[-1] == pytest.approx((M + 1.5) * GRAVITY, abs=0.05)
    assert r.metrics()["true_mass_kg"] == pytest.approx(M + 1.5)


def test_dac_counts_are_the_rounded_command_one_count_one_newton():
    loop = build_vertical_loop("pd", step_reference(0.0))
    r = simulate_vertical(loop, 0.4, disturbance_force=30.3)
    np.testing.assert_array_equal(r.dac_counts, np.floor(r.force + 0.5))
    # settled, the held counts carry the weight less the push: 201.1 - 30.3 = 170.8 N
    assert np.mean(r.dac_counts[-100:]) == pytest.approx(M * GRAVITY - 30.3, abs=0.5)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_friction_opposes_the_motion_with_fc_plus_fv_v(sign):
    """Cruising at v = 0.09 m/s (no adaptation, exact friction model, ideal hardware) the
    motor supplies m g + sign(v) (fc + fv |v|) = 201.1 +- 208 N (eqs. 7.1-7.2); on a
    frictionless stage m g alone."""
    ref = move_reference(sign * 0.1, 0.09, 0.45)
    forces = {}
    for name, fm in (("report", FrictionModel()), ("none", FrictionModel(0.0, 0.0))):
        loop = build_vertical_loop("mrac", ref, gamma=0.0, quantize=False, dac=False,
                                   plant_friction=fm, model_friction=fm)
        r = simulate_vertical(loop, ref.duration)
        cruise = np.abs(r.zd_ref) > 0.0899
        assert np.mean(r.zd[cruise]) == pytest.approx(sign * 0.09, abs=2e-3)
        forces[name] = np.mean(r.force[cruise])
    mg = M * GRAVITY
    assert forces["report"] == pytest.approx(mg + sign * (100.0 + 1200.0 * 0.09), abs=3.0)
    assert forces["none"] == pytest.approx(mg, abs=3.0)


def test_integration_step_keeps_the_friction_stable():
    """h = T / ceil(T / h_max): h_max = m / (fc / eps + fv) for the regularised sign
    (20.5 / 101200 = 0.203 ms -> T / 5), half the stick time with stiction."""
    f = FrictionModel()
    assert _integration_step(T, M, f, stiction=False, stick_time_s=2e-3) == pytest.approx(T / 5)
    assert _integration_step(T, M, f, stiction=True, stick_time_s=2e-3) == T
    assert _integration_step(T, M, f, stiction=True, stick_time_s=1e-3) \
        == pytest.approx(T / 2)
    assert _integration_step(T, M, f, stiction=True, stick_time_s=5e-4) == pytest.approx(T / 4)
    assert _integration_step(T, M, f, stiction=True, stick_time_s=3e-4) == pytest.approx(T / 7)
    slow = FrictionModel(fc=100.0, fv=1200.0, velocity_tolerance=2e-3)   # slope 51200
    assert _integration_step(T, M, slow, stiction=False, stick_time_s=2e-3) \
        == pytest.approx(T / 3)
    assert _integration_step(T, 60.0, slow, stiction=False, stick_time_s=2e-3) == T
    assert _integration_step(T, M, FrictionModel(0.0, 0.0), stiction=False,
                             stick_time_s=2e-3) == T
    # a viscous damper alone: m / fv = 20.5 / 50000 = 0.41 ms -> T / 3; a nearly
    # frictionless stage integrates at the servo period
    assert _integration_step(T, M, FrictionModel(0.0, 50000.0), stiction=False,
                             stick_time_s=2e-3) == pytest.approx(T / 3)
    assert _integration_step(T, M, FrictionModel(0.0, 1e-6), stiction=False,
                             stick_time_s=2e-3) == T
    assert _integration_step(2e-3, M, f, stiction=False, stick_time_s=2e-3) \
        == pytest.approx(2e-3 / 10)
    loop = build_vertical_loop("pd", step_reference(0.0), stiction=True, stick_time_s=5e-4,
                               log=False)
    assert loop.integration_step_s == pytest.approx(T / 4) and loop.logger is None
    with pytest.raises(ValueError, match="log=False"):
        simulate_vertical(loop, 0.1)


def test_measure_rounds_to_the_nearest_encoder_count(pd_hold):
    q = build_vertical_loop("pd", step_reference(0.0), log=False)
    assert q.quantize is True and pd_hold.quantize is False
    for counts in (10.4, 10.6, -3.6, 1000.49):
        z = counts * COUNT
        assert q.measure(z) == pytest.approx(round(counts) * COUNT, abs=1e-18)
        assert pd_hold.measure(z) == z
    assert isinstance(q.measure(0.44), float)


def test_context_starts_at_rest_at_start_m_with_the_disturbance_applied():
    loop = build_vertical_loop("mrac", step_reference(0.0), start_m=0.3, log=False)
    ctx = loop.create_context(disturbance_force=-12.5)
    assert loop.diagram.GetInputPort("f_disturbance").Eval(ctx)[0] == -12.5
    pctx = loop.plant.GetMyContextFromRoot(ctx)
    q = loop.plant.GetPositions(pctx)
    assert q[loop.plant.GetJointByName("joint_vertical").position_start()] == 0.3 \
        if loop.plant.HasJointNamed("joint_vertical") else 0.3 in q
    assert np.count_nonzero(q) == 1 and np.all(loop.plant.GetVelocities(pctx) == 0)
    with pytest.raises(ValueError, match="^disturbance_force must be finite"):
        loop.create_context(disturbance_force=float("nan"))


# ============================================================== what the loop accepts
class _Ref:
    """A hand-made reference: z(t) = amp for t >= t_jump (a displacement from start_m)."""

    def __init__(self, amp, t_jump=0.0, duration=None, scalar=False, size=None):
        self.amp, self.t_jump, self.scalar, self.size = amp, t_jump, scalar, size
        if duration is not None:
            self.duration = duration

    def evaluate(self, t):
        if self.scalar:
            return 0.0, 0.0, 0.0
        tt = np.asarray(t, dtype=float)
        z = np.where(tt >= self.t_jump, self.amp, 0.0)
        if self.size is not None and tt.ndim:
            return z[:self.size], np.zeros(self.size), np.zeros(self.size)
        return z, np.zeros_like(z), np.zeros_like(z)


def test_the_stroke_check_covers_every_instant_a_default_run_simulates():
    """The run lasts the reference's duration + 1 s (10 s + 1 s without one): the check
    sees the reference over that whole time, and the stroke 0..0.88 m is closed."""
    ok = dict(log=False)
    build_vertical_loop("pd", _Ref(0.1, t_jump=0.9, duration=0.0), **ok)    # ... is refused:
    with pytest.raises(ValueError, match="path"):
        build_vertical_loop("pd", _Ref(0.5, t_jump=0.9, duration=0.0), **ok)
    with pytest.raises(ValueError, match="stroke"):
        build_vertical_loop("pd", _Ref(0.5, t_jump=10.9), **ok)
    build_vertical_loop("pd", _Ref(0.5, t_jump=11.5), **ok)    # after the default run
    # both ends of the stroke may be reached
    build_vertical_loop("pd", _Ref(-0.44, duration=1.0), **ok)
    build_vertical_loop("pd", _Ref(0.44, duration=1.0), **ok)
    build_vertical_loop("pd", step_reference(0.0), start_m=0.0, **ok)
    build_vertical_loop("pd", step_reference(0.0), start_m=STROKE, **ok)
    with pytest.raises(ValueError, match=r"0\.\.0\.88 m stroke \(start_m = 0\.44 m, path"):
        build_vertical_loop("pd", _Ref(-0.4401, duration=1.0), **ok)
    with pytest.raises(ValueError, match="stroke"):
        build_vertical_loop("pd", _Ref(0.4401, duration=1.0), **ok)
    # a constant reference may come as plain numbers
    build_vertical_loop("pd", _Ref(0.0, duration=1.0, scalar=True), **ok)


def test_a_reference_must_be_one_finite_value_per_time():
    with pytest.raises(ValueError, match=r"^reference must have evaluate\(t\).*; got object$"):
        build_vertical_loop("pd", object(), log=False)
    with pytest.raises(ValueError, match="at 2000 times gave 5, 5, 5"):
        build_vertical_loop("pd", _Ref(0.0, duration=1.0, size=5), log=False)
    for bad in (-1.0, float("inf"), float("nan")):
        with pytest.raises(ValueError, match=r"^reference\.duration must be finite"):
            build_vertical_loop("pd", _Ref(0.0, duration=bad), log=False)

    class _Bad(_Ref):
        def __init__(self, which):
            super().__init__(0.0, duration=1.0)
            self.which = which

        def evaluate(self, t):
            out = list(super().evaluate(t))
            out[self.which] = out[self.which] + np.inf
            return tuple(out)

    for k, name in enumerate(("z", "zd", "zdd")):
        with pytest.raises(ValueError, match=f"^reference {name} is not finite$"):
            build_vertical_loop("pd", _Bad(k), log=False)


@pytest.mark.parametrize(("kwargs", "name"), [
    (dict(delay_s=T), "delay_s"), (dict(delay_s=-1e-6), "delay_s"),
    (dict(sample_rate_hz=500.0, delay_s=2e-3), "delay_s"),
    (dict(dac=1), "dac"), (dict(log="yes"), "log"), (dict(stiction=0), "stiction"),
    (dict(seed=-1), "seed"), (dict(stick_time_s=0.0), "stick_time_s"),
    (dict(error_bound_m=-1.0), "error_bound_m"), (dict(initial_mass_kg=0.0), "initial_mass_kg"),
    (dict(plant_friction=None), "plant_friction"), (dict(plant_params="nominal"), "plant_params"),
    (dict(start_m=-1e-9), "start_m"), (dict(start_m=float("nan")), "start_m"),
    (dict(sample_rate_hz=-1.0), "sample_rate_hz"),
])
def test_bad_loop_inputs_are_refused_naming_the_value(kwargs, name):
    with pytest.raises(ValueError, match=f"^{name} "):
        build_vertical_loop("pd", step_reference(0.0), **{"log": False, **kwargs})


def test_a_built_loop_records_what_it_was_built_with():
    fm = FrictionModel(90.0, 1100.0)
    loop = build_vertical_loop("mrac", step_reference(0.0), lam=7.0, gamma=[5.0, 0.0, 2.0],
                               sample_rate_hz=500.0, delay_s=0.0, quantize=False,
                               error_bound_m=0.02, plant_friction=fm, start_m=0.3)
    assert loop.controller == "mrac" and loop.diagram.get_name() == "vertical_mrac"
    assert loop.period == pytest.approx(2e-3) and loop.lam == 7.0 and loop.start_m == 0.3
    np.testing.assert_array_equal(loop.gamma, [5.0, 0.0, 2.0])
    assert loop.plant_friction is fm and loop.model_friction == FrictionModel()
    assert loop.quantize is False and loop.error_bound_m == 0.02
    assert loop.plant_params.z_stroke == pytest.approx(STROKE)
    assert set(loop.signal_slices) == {"z_true", "zd_true", "z_measured", "force",
                                       "dac_counts", "estimates", "s"}
    assert loop.signal_slices["estimates"].stop - loop.signal_slices["estimates"].start == 3
    # without Tc the encoder reads the stage at the sample itself
    assert loop.diagram.HasSubsystemNamed("measurement")
    assert not loop.diagram.HasSubsystemNamed("delay")
    assert loop.subsystem("mrac").get_name() == "mrac"
    pd = build_vertical_loop("pd", step_reference(0.0), log=False)
    np.testing.assert_array_equal(pd.gamma, np.zeros(3))
    assert pd.diagram.get_name() == "vertical_pd" and pd.signal_slices == {}
    assert pd.period == pytest.approx(T) and pd.error_bound_m == 0.05
    heavy = ScaraParameters.nominal().with_payload(2.0, ScaraParameters.nominal().R3)
    assert build_vertical_loop("pd", step_reference(0.0), plant_params=heavy, log=False
                               ).moved_mass_kg == pytest.approx(M + 2.0)


def test_a_run_samples_at_the_servo_rate_and_reports_the_reference_from_start_m():
    ref = step_reference(0.002, natural_hz=5.0)
    loop = build_vertical_loop("mrac", ref, start_m=0.3, sample_rate_hz=500.0)
    r = simulate_vertical(loop, 0.25, check_interval_s=0.1)
    assert r.status.completed and r.t.size == 126
    np.testing.assert_allclose(np.diff(r.t), 2e-3, rtol=1e-9)
    z, zd, zdd = ref.evaluate(r.t)
    np.testing.assert_allclose(r.z_ref, 0.3 + z, atol=1e-15)
    np.testing.assert_allclose(r.zd_ref, zd, atol=1e-15)
    np.testing.assert_allclose(r.zdd_ref, zdd, atol=1e-12)
    assert r.mass_estimate.shape == (126,) and r.estimates.shape == (126, 3)
    np.testing.assert_array_equal(r.mass_estimate, r.estimates[:, 0])
    assert r.s.shape == (126,) and r.wall_time_s > 0
    assert r.z_measured[-1] == pytest.approx(0.302, abs=3e-4)      # it followed the step
    # the default duration: the reference's and one second more
    short = build_vertical_loop("pd", move_reference(0.001, 0.1, 1.0, time_grid=None))
    d = short.reference.duration
    r = simulate_vertical(short)
    assert r.t[-1] == pytest.approx(math.floor((d + 1.0) / T) * T, abs=1e-9)
    assert r.metrics()["completed"] and r.mass_estimate is None and r.s is None
    for bad in (dict(integration_step_s=0.0), dict(check_interval_s=-1.0)):
        with pytest.raises(ValueError, match=f"^{next(iter(bad))} must be positive"):
            simulate_vertical(short, 0.1, **bad)
    with pytest.raises(ValueError, match="MAX_DURATION_S"):
        simulate_vertical(short, 600.5)


def test_the_dac_saturates_at_16_bits_and_dac_false_passes_the_command_through():
    """eq. 2.8: 1 count = 1 N, 16-bit saturation at 2^15 - 1 = 32767 counts; without the
    DAC the command reaches the stage unrounded and unlimited."""
    for dac in (True, False):
        loop = build_vertical_loop("pd", step_reference(0.0), error_bound_m=0.5, dac=dac)
        r = simulate_vertical(loop, 0.01, disturbance_force=-60000.0)
        assert np.max(r.force) > 40000.0                    # the PD asks for more
        if dac:
            assert np.max(r.dac_counts) == 32767.0
            np.testing.assert_array_equal(r.dac_counts, np.clip(np.floor(r.force + 0.5),
                                                                -32767, 32767))
        else:
            np.testing.assert_array_equal(r.dac_counts, r.force)


def test_stiction_holds_a_resting_stage_against_a_push_below_its_static_force():
    """The friction sees the whole drive (motor + weight + external push): a 50 N push on a
    held stage is below fs = 100 N, so stiction holds it where it is; without stiction the
    PD yields until kp e = 50 N (about 22 um)."""
    moved = {}
    for stiction in (True, False):
        loop = build_vertical_loop("pd", step_reference(0.0), quantize=False, dac=False,
                                   stiction=stiction)
        r = simulate_vertical(loop, 0.3, disturbance_force=50.0)
        moved[stiction] = abs(r.z[-1] - 0.44)
    assert moved[True] < 1e-6
    assert moved[False] > 1e-5


def test_the_encoder_reports_whole_counts_of_0_444_um():
    """The quantiser's ``q_counts`` is the reading in encoder counts (section 2.1): a whole
    number, the quantised position over 0.444 um, near 0.44 m / 0.444 um = 990991."""
    loop = build_vertical_loop("pd", step_reference(0.0), log=False)
    ctx = loop.create_context()
    enc = loop.subsystem("quantizer")
    sub = loop.diagram.GetSubsystemContext(enc, ctx)
    counts = enc.GetOutputPort("q_counts").Eval(sub)[0]
    z_q = enc.GetOutputPort("q_quantized").Eval(sub)[0]
    assert counts == round(counts) and abs(counts - 0.44 / COUNT) <= 1.0
    assert z_q == pytest.approx(counts * COUNT, abs=1e-15)


# ==================================================== the loop builder's remaining survivors
def test_a_stop_is_never_completed_and_a_far_run_either_way_is_a_divergence():
    """The status of every stop is ``completed is False`` (not merely falsy); a stage far
    ABOVE the stroke (beyond 2 x stroke) diverged as one far below does, and a stage exactly
    one stroke below the bottom is still a stroke-end stop (the bound is strict)."""
    t = np.arange(6) * T
    z, e = np.full(6, 0.5), np.zeros(6)
    up = z.copy()
    up[3] = 2 * STROKE + 0.01
    st = _check(_stop_loop(), t, up, e, 0)
    assert st.completed is False and st.reason == "diverged"
    assert st.time == pytest.approx(3e-3)
    # "ran away; z = ...": no earlier unsafe sample is announced when there was none
    assert f"ran away; z = {2 * STROKE + 0.01:.4g} m, beyond any motion" in st.message
    edge = z.copy()
    edge[3] = -STROKE
    st = _check(_stop_loop(), t, edge, e, 0)
    assert st.completed is False and st.reason == "joint_limit"
    st = _check(_stop_loop(), t, z, np.r_[0.0, 0.0, 5e-3, 0, 0, 0], 0)
    assert st.completed is False and st.reason == "error_bound"


def test_a_non_finite_sample_before_the_failure_is_named_not_the_failure():
    """A NaN recorded before the simulator gave up is the divergence the message names (its
    sample and time), not the failure that followed it."""
    t = np.arange(6) * T
    z = np.full(6, 0.5)
    z[2] = np.nan
    st = _check(_stop_loop(), t, z, np.zeros(6), 0, (4.5e-3, "step size"))
    assert st.time == pytest.approx(2e-3)
    assert "z = nan m" in st.message and "simulation failed" not in st.message


def test_a_default_context_applies_no_disturbance():
    loop = build_vertical_loop("pd", step_reference(0.0), log=False)
    ctx = loop.create_context()
    assert loop.diagram.GetInputPort("f_disturbance").Eval(ctx)[0] == 0.0


def test_the_pd_integrator_is_gated_by_the_commanded_velocity_even_after_seventy_seconds():
    """Table 6.1's rule (the static integrator runs only while zd_ref = 0) holds over the
    whole reference, however late it moves: a move starting at 80 s disables the gate during
    the move and enables it after (the gate is tabulated beyond the reference's end)."""
    from scara_drake.systems.vertical import VerticalPdGains

    ref = sequence_reference([(0.01, 0.09, 0.45)], t_start=80.0)
    assert ref.duration > 80.0
    loop = build_vertical_loop("pd", ref, pd_gains=VerticalPdGains(ki_counts=1e-3), log=False)
    gate = loop.subsystem("pd").GetSubsystemByName("integrator_gate")
    gctx = gate.CreateDefaultContext()
    gate.get_input_port(0).FixValue(gctx, [1.0, 0.25])       # z_ref - z = 0.75

    def enabled(t):
        gctx.SetTime(t)
        return float(gate.get_output_port(0).Eval(gctx)[0])

    v = ref.evaluate(np.array([79.0, 80.1, ref.duration + 5.0]))[1]
    assert v[0] == 0.0 and abs(v[1]) > 0.0 and v[2] == 0.0
    assert enabled(79.0) == pytest.approx(0.75)
    assert enabled(80.1) == 0.0
    assert enabled(ref.duration + 5.0) == pytest.approx(0.75)


@pytest.mark.parametrize(("controller", "kwargs", "expected"), [
    ("pd", dict(log=False), {"pd", "delay", "quantizer"}),
    ("mrac", dict(encoder_noise_counts=1.0), {"mrac", "delay", "quantizer", "encoder_noise",
                                              "noisy_position", "log_signals", "log"}),
    ("pd", dict(quantize=False, delay_s=0.0), {"pd", "measurement", "log_signals", "log"}),
])
def test_the_loops_blocks_are_the_documented_ones(controller, kwargs, expected):
    """Every block of the built diagram carries the name build_vertical_loop's docstring
    gives it (users look them up with loop.subsystem and read them in the diagram's
    picture), and nothing else is in it."""
    common = {"stage", "reference", "dac", "zoh", "actuation", "disturbance", "gravity",
              "drive_force", "friction", "stage_velocity", "external_force",
              "external_to_stage", "measurement_inputs", "measurement_split"}
    loop = build_vertical_loop(controller, step_reference(0.0), **kwargs)
    names = {s.get_name() for s in loop.diagram.GetSystems()}
    assert names == common | expected
    doc = build_vertical_loop.__doc__
    for name in names:
        assert f"``{name}``" in doc, name
    # the blocks do what their names say: the weight is m g downwards, the disturbance passes
    ctx = loop.create_context(disturbance_force=3.0)
    grav = loop.subsystem("gravity")
    weight = grav.get_output_port(0).Eval(grav.GetMyContextFromRoot(ctx))[0]
    assert weight == pytest.approx(-M * GRAVITY, rel=1e-12)
    dist = loop.subsystem("disturbance")
    assert dist.get_output_port(0).Eval(dist.GetMyContextFromRoot(ctx))[0] == 3.0


# ======================================================== simulate_vertical's survivors
def test_a_run_without_a_duration_lasts_eleven_seconds_and_a_logless_loop_is_refused():
    loop = build_vertical_loop("pd", _Ref(0.0), quantize=False, dac=False)
    assert not hasattr(loop.reference, "duration")
    r = simulate_vertical(loop)
    assert r.status.completed is True
    assert r.t[-1] == pytest.approx(11.0, abs=1.5e-3)          # 10 s + 1 s, as documented
    with pytest.raises(ValueError, match="^this loop was built with log=False"):
        simulate_vertical(build_vertical_loop("pd", _Ref(0.0), log=False))
    with pytest.raises(ValueError, match="^duration must be"):
        simulate_vertical(loop, -1.0)


def test_the_longest_run_is_allowed_and_a_stop_at_the_first_sample_is_found():
    """MAX_DURATION_S itself is allowed (only beyond it is refused); a reference 1 mm away
    from the start at t = 0 with a 0.1 mm bound stops the run at its FIRST sample, t = 0,
    however long the run was asked to be."""
    from scara_drake.simulation import MAX_DURATION_S

    loop = build_vertical_loop("pd", _Ref(1e-3, duration=1.0), error_bound_m=1e-4,
                               quantize=False)
    r = simulate_vertical(loop, MAX_DURATION_S)
    assert r.status.reason == "error_bound" and r.status.time == 0.0
    assert r.t.size == 1
    with pytest.raises(ValueError, match=r"beyond the limit of 600 s simulated per run"):
        simulate_vertical(loop, MAX_DURATION_S + 1.0)


class _FailingSimulator(Simulator):
    """Drake's Simulator that gives up at ``t_fail`` as an integrator does (RuntimeError),
    or raises ``error`` there (stand-in for scara_drake.vertical.Simulator)."""

    t_fail = 0.4
    error: BaseException = RuntimeError("Integrator failed: the step size fell below 1e-12")

    def AdvanceTo(self, t):
        if t > self.t_fail:
            Simulator.AdvanceTo(self, self.t_fail)
            raise self.error
        return Simulator.AdvanceTo(self, t)


def test_a_simulator_that_gives_up_ends_the_run_diverged_at_that_instant(monkeypatch):
    """Drake giving up mid-run is a status, not an exception: ``diverged`` at the context's
    time, the cause in the message, the record kept up to it (1 kHz samples, the errors as
    measured); an exception that is not Drake giving up reaches the caller."""
    import scara_drake.vertical as vertical

    monkeypatch.setattr(vertical, "Simulator", _FailingSimulator)
    loop = build_vertical_loop("pd", step_reference(0.002), quantize=False)
    r = simulate_vertical(loop, 2.0, check_interval_s=0.25)   # fails inside the 2nd chunk
    assert r.status.completed is False and r.status.reason == "diverged"
    assert r.status.time == pytest.approx(0.4)
    assert "the simulation failed (" in r.status.message
    assert "step size fell below 1e-12" in r.status.message
    assert "left the safe range" not in r.status.message      # the stage was tracking
    assert r.t[-1] == pytest.approx(0.4) and r.t.size == 401
    # the error is measured, not summed: a 2 mm step tracked to well inside 2 mm
    assert np.max(np.abs(r.z_ref - r.z_measured)) < 2e-3
    monkeypatch.setattr(_FailingSimulator, "error", ZeroDivisionError("a user's bug"))
    with pytest.raises(ZeroDivisionError, match="a user's bug"):
        simulate_vertical(loop, 2.0, check_interval_s=0.25)


def test_a_runaway_mrac_is_a_status_without_numpy_warnings():
    """lam = 1e4 (kp = lam^2 m, far beyond what the 1 kHz loop can hold) runs away within
    ms; the MRAC's Python arithmetic overflows before Drake's NaN check stops the run, and
    that overflow is part of the divergence (a status), not a warning the user sees."""
    import warnings

    loop = build_vertical_loop("mrac", step_reference(0.01), lam=1e4, error_bound_m=1e6,
                               quantize=False, dac=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = simulate_vertical(loop, 2.0)
    assert r.status.completed is False and r.status.reason == "diverged"
    assert r.status.time < 0.05 and np.all(np.isfinite(r.z))
    assert r.t[-1] <= r.status.time + 1e-12          # the record is cut at the stop


def test_a_non_finite_stage_ends_the_record_before_its_first_non_finite_sample(monkeypatch):
    """A stage state that turns NaN (here set so at 0.3 s, as a numerical blow-up would) is
    a divergence at that instant: Drake's own check of the plant's state stops the run
    before any non-finite sample is logged (every logged row needs the plant's acceleration,
    the encoder's read-ahead input), so the record ends at the last finite sample. The
    run's wall time is its own (between 0 and the time measured around the call)."""
    import time

    from pydrake.systems.analysis import Simulator

    import scara_drake.vertical as vertical

    loop = build_vertical_loop("pd", step_reference(0.002), quantize=False)

    class _NanSimulator(Simulator):
        def AdvanceTo(self, t):
            if t > 0.3 and self.get_context().get_time() < 0.3:
                Simulator.AdvanceTo(self, 0.3)
                pctx = loop.plant.GetMyMutableContextFromRoot(self.get_mutable_context())
                q = loop.plant.GetPositions(pctx)
                loop.plant.SetPositions(pctx, np.full_like(q, np.nan))
            return Simulator.AdvanceTo(self, t)

    monkeypatch.setattr(vertical, "Simulator", _NanSimulator)
    t0 = time.perf_counter()
    r = simulate_vertical(loop, 1.0, check_interval_s=0.5)
    elapsed = time.perf_counter() - t0
    assert r.status.completed is False and r.status.reason == "diverged"
    assert r.status.time == pytest.approx(0.3) and "AllFinite" in r.status.message
    assert r.t.size == 301 and r.t[-1] <= r.status.time
    for x in (r.z, r.zd, r.z_measured, r.force):
        assert np.all(np.isfinite(x))
    assert 0.0 <= r.wall_time_s <= elapsed
