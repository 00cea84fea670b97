"""Survivor tests for scara_drake/systems/arm_blocks.py's mutation score (issue 26,
docs/mutation.md).

Yardsticks: eq. 5.2's PD with eq. 5.1's backward difference stepped by hand; the quintic
s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 and its derivatives written out; the double
integrator behind a hold delayed by tau in [0, T) discretised by hand (the input u[k-1]
for tau, then u[k] for T - tau); the planar two-link arm's closed form (Spong et al. 2006,
sec. 7.4.2, tests/test_arm.py) with a viscous damping b written into a copy of its file;
the SCARA's own file (prismatic vertical axis first) loaded as an Arm.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from test_arm import _two_link_closed_form

from scara_drake.arm import load_arm
from scara_drake.arm.base import random_states
from scara_drake.constants import DAC_MAX_COUNTS
from scara_drake.parameters import default_sdf_path
from scara_drake.systems.arm_blocks import (
    DEFAULT_ENCODER_COUNTS_PER_REV,
    DEFAULT_PRISMATIC_M_PER_COUNT,
    DEFAULT_TORQUE_ACCEL,
    ArmGains,
    ArmHardware,
    ArmMove,
    equal_bandwidth_gains,
    make_arm_decoupler,
    make_arm_pd,
    quintic_duration,
    sampled_reference_source,
    sensitivity_peak_db,
)

ROOT = Path(__file__).resolve().parent.parent
TWO_LINK = ROOT / "sdf" / "two_link.sdf"


@pytest.fixture(scope="module")
def two_link():
    return load_arm(TWO_LINK)


@pytest.fixture(scope="module")
def scara():
    return load_arm(default_sdf_path())


# ------------------------------------------------------------------------------ hardware
def test_hardware_defaults_are_the_documented_numbers(two_link, scara):
    hw = ArmHardware()
    assert (hw.servo_rate_hz, hw.delay_s, hw.quantize, hw.dac) == (1000.0, 0.0, True, True)
    assert hw.torque_limit is None
    assert DEFAULT_ENCODER_COUNTS_PER_REV == 2 ** 20
    assert DEFAULT_PRISMATIC_M_PER_COUNT == 1e-6 and DEFAULT_TORQUE_ACCEL == 50.0
    assert ArmHardware(servo_rate_hz=4000.0).period == 2.5e-4
    # the SCARA: prismatic vertical axis first, then three revolute joints
    np.testing.assert_array_equal(hw.encoder_steps(scara),
                                  [1e-6] + [2 * math.pi / 2 ** 20] * 3)
    per_joint = ArmHardware(encoder_counts_per_rev=(1.0, 4096.0, 2000.0, 1000.0),
                            prismatic_m_per_count=(5e-6, 1.0, 1.0, 1.0))
    np.testing.assert_allclose(per_joint.encoder_steps(scara),
                               [5e-6, 2 * math.pi / 4096, 2 * math.pi / 2000,
                                2 * math.pi / 1000], rtol=1e-15)


@pytest.mark.parametrize("kw, bad", [
    ({"servo_rate_hz": -1000.0}, "servo_rate_hz"),
    ({"servo_rate_hz": math.inf}, "servo_rate_hz"),
    ({"servo_rate_hz": math.nan}, "servo_rate_hz"),
    ({"delay_s": -1e-6}, "delay_s"),
    ({"delay_s": math.nan}, "delay_s"),
    ({"servo_rate_hz": 500.0, "delay_s": 2e-3},
     r"delay_s must lie in \[0, the servo period 0.002 s\), got 0.002"),
    ({"dac": 0}, "dac"),
    ({"quantize": "yes"}, "quantize"),
    ({"torque_limit": "max"}, "torque_limit"),
])
def test_bad_hardware_is_a_value_error_naming_it(kw, bad):
    with pytest.raises(ValueError, match=rf"^{bad}"):
        ArmHardware(**kw)


def test_a_delay_just_under_the_period_and_a_slow_servo_are_accepted():
    hw = ArmHardware(servo_rate_hz=500.0, delay_s=1.999e-3)
    assert hw.delay_s == 1.999e-3 and hw.period == 2e-3
    assert ArmHardware(servo_rate_hz=0.5, delay_s=1.5).period == 2.0
    assert ArmHardware(quantize=False, dac=False).quantize is False


@pytest.mark.parametrize("counts", [0.0, -4096.0, math.nan, math.inf, (4096.0,) * 3])
def test_bad_encoders_are_refused_by_name(two_link, counts):
    with pytest.raises(ValueError, match=r"^encoder_counts_per_rev must be a positive number "
                                         r"or 2 positive numbers"):
        ArmHardware(encoder_counts_per_rev=counts).encoder_steps(two_link)
    with pytest.raises(ValueError, match=r"^prismatic_m_per_count"):
        ArmHardware(prismatic_m_per_count=counts).encoder_steps(two_link)


def test_a_missing_per_joint_value_is_a_value_error(two_link):
    """None among per-joint numbers is refused by name (not a TypeError of numpy's);
    numbers given as ints or text are numbers."""
    with pytest.raises(ValueError, match=r"^torque_limit must be a positive number or 2 "
                                         r"positive numbers, got \(None, 5.0\)"):
        ArmHardware(torque_limit=(None, 5.0)).torque_limits(two_link)
    with pytest.raises(ValueError, match=r"^encoder_counts_per_rev must be"):
        ArmHardware(encoder_counts_per_rev=[4096, None]).encoder_steps(two_link)
    np.testing.assert_allclose(ArmHardware(encoder_counts_per_rev=["4096", "1024"])
                               .encoder_steps(two_link), [2 * math.pi / 4096,
                                                          2 * math.pi / 1024], rtol=1e-15)
    np.testing.assert_array_equal(ArmHardware(torque_limit=[3, 4]).torque_limits(two_link),
                                  [3.0, 4.0])


def test_torque_limits_given_rule_and_file(two_link, scara):
    q, _, _ = random_states(two_link, 64, seed=0)
    ref = np.zeros((64, 2))
    inertia = np.zeros((64, 2))
    for k in range(64):
        M, tau = _two_link_closed_form(q[k], np.zeros(2), np.zeros(2))
        ref[k], inertia[k] = np.abs(tau), np.diag(M)
    rule = 2.0 * ref.max(axis=0) + 50.0 * inertia.max(axis=0)
    np.testing.assert_allclose(ArmHardware(torque_limit="rule").torque_limits(two_link), rule,
                               rtol=1e-9)
    np.testing.assert_allclose(ArmHardware().torque_limits(two_link), rule, rtol=1e-9)
    np.testing.assert_allclose(ArmHardware(torque_limit="file").torque_limits(two_link), rule,
                               rtol=1e-9)
    np.testing.assert_array_equal(ArmHardware(torque_limit=12.5).torque_limits(two_link),
                                  [12.5, 12.5])
    np.testing.assert_allclose(ArmHardware(torque_limit=(10.0, 4.0)).dac_scale(two_link),
                               [DAC_MAX_COUNTS / 10.0, DAC_MAX_COUNTS / 4.0])
    src = ArmHardware(torque_limit=12.5).torque_limit_sources(two_link)
    assert src == {"shoulder": "torque_limit", "elbow": "torque_limit"}
    with pytest.raises(ValueError, match=r"^torque_limit must be a positive number or 2"):
        ArmHardware(torque_limit=(1.0, 0.0)).torque_limit_sources(two_link)
    with pytest.raises(ValueError, match=r"^torque_limit must be a positive number or 2"):
        ArmHardware(torque_limit=(1.0, 2.0, 3.0)).torque_limits(two_link)
    rule_text = "rule: 2 max|g_j| + 50 max M_jj over 64 seeded configurations"
    assert ArmHardware(torque_limit="rule").torque_limit_sources(two_link) == dict.fromkeys(
        ("shoulder", "elbow"), rule_text + " (torque_limit='rule')")
    assert ArmHardware().torque_limit_sources(two_link) == dict.fromkeys(
        ("shoulder", "elbow"), rule_text + " (no effort limit in the file)")


# --------------------------------------------------------------------------------- gains
def test_gains_are_eq_4_4_per_joint_and_their_filters_broadcast():
    g = ArmGains((10.0, 20.0), (0.5, 1.0), lowpass_hz=80.0, observer_hz=(30.0, 40.0))
    np.testing.assert_allclose(g.kp, [(2 * math.pi * 10) ** 2, (2 * math.pi * 20) ** 2])
    np.testing.assert_allclose(g.kd, [2 * 0.5 * 2 * math.pi * 10, 2 * 1.0 * 2 * math.pi * 20])
    assert g.num_joints == 2
    assert g.lowpass_hz == (80.0, 80.0) and g.observer_hz == (30.0, 40.0)
    assert g.corrector_hz is None
    assert g.lowpass_damping == (0.7, 0.7) and g.observer_damping == (1.0, 1.0)
    assert g.corrector_damping == (1.0 / math.sqrt(2.0),) * 2
    one = ArmGains(5.0, 1.0)
    assert one.wd_hz == (5.0,) and one.zeta == (1.0,) and one.lowpass_hz is None


@pytest.mark.parametrize("kw, name", [
    ({"wd_hz": (10.0, 0.0), "zeta": 1.0}, "wd_hz"),
    ({"wd_hz": (10.0, 10.0), "zeta": (1.0, -1.0)}, "zeta"),
    ({"wd_hz": (10.0, 10.0), "zeta": (1.0, 1.0, 1.0)}, "zeta"),
    ({"wd_hz": (10.0, 10.0), "zeta": 1.0, "lowpass_hz": math.nan}, "lowpass_hz"),
    ({"wd_hz": (10.0, 10.0), "zeta": 1.0, "observer_damping": 0.0}, "observer_damping"),
    ({"wd_hz": (10.0, 10.0), "zeta": 1.0, "corrector_hz": -3.0}, "corrector_hz"),
])
def test_bad_gains_are_value_errors_naming_the_field(kw, name):
    with pytest.raises(ValueError, match=rf"^{name} must be a positive number or 2 "):
        ArmGains(**kw)


# --------------------------------------------------------------------------------- tuner
def _delayed_double_integrator(f, T, tau):
    """P(e^{j w T}) of 1/s^2 behind a hold delayed by tau, discretised by hand."""
    def gamma(h):
        return np.array([h * h / 2.0, h])

    def phi(h):
        return np.array([[1.0, h], [0.0, 1.0]])

    b0, b1 = gamma(T - tau), phi(T - tau) @ gamma(tau)
    z = np.exp(2j * math.pi * f * T)
    out = np.empty(z.size, complex)
    for k, zk in enumerate(z):
        x = np.linalg.solve(zk * np.eye(2) - phi(T), b0 + b1 / zk)
        out[k] = x[0]
    return z, out


@pytest.mark.parametrize("wd, zeta, T, tau", [(30.0, 1.0, 1e-3, 4e-4), (12.0, 0.6, 2e-3, 0.0),
                                              (5.0, 1.3, 5e-3, 1e-3)])
def test_sensitivity_peak_is_the_pd_on_the_delayed_double_integrator(wd, zeta, T, tau):
    w = 2 * math.pi * wd

    def s_db(f):
        z, P = _delayed_double_integrator(f, T, tau)
        return 20 * np.log10(np.abs(1 / (1 + (w * w + 2 * zeta * w * (1 - 1 / z) / T) * P)))

    f = np.geomspace(0.01, 0.4999 / T, 2000)
    grid = s_db(f)
    k = int(np.argmax(grid))
    dense = np.max(s_db(np.geomspace(f[k - 1], f[k + 1], 20001)))   # 1e-4 of a grid step
    got = sensitivity_peak_db(wd, zeta=zeta, period=T, delay_s=tau)
    # the peak between the grid's points: above the grid's largest value, at the dense one
    assert got == pytest.approx(dense, abs=1e-9) and got > grid[k] + 1e-9
    # a grid of 50 points on [0.01 Hz, Nyquist] alone misses the peak by more than 1e-4 dB;
    # the search between its points finds it to 1e-5 dB
    f50 = np.geomspace(0.01, 0.4999 / T, 50)
    assert np.max(s_db(f50)) < got - 1e-4
    coarse = sensitivity_peak_db(wd, zeta=zeta, period=T, delay_s=tau, n_freqs=50)
    assert coarse == pytest.approx(got, abs=1e-5)


def test_sensitivity_peak_is_infinite_for_an_unstable_loop():
    # kp = (2 pi 400)^2 on a 1 kHz servo: far beyond the sampled loop's stability; at
    # 150 Hz the closed loop's largest pole has |z| = 1.21, just outside the unit circle
    assert sensitivity_peak_db(400.0) == math.inf
    assert sensitivity_peak_db(150.0) == math.inf
    assert math.isfinite(sensitivity_peak_db(50.0))


def test_tuner_meets_its_limit_and_refuses_an_impossible_one():
    hw = ArmHardware(servo_rate_hz=500.0, delay_s=5e-4)
    g = equal_bandwidth_gains(3, hw, limit_db=4.0, zeta=0.8)
    assert g.zeta == (0.8,) * 3 and g.num_joints == 3 and len(set(g.wd_hz)) == 1
    wd = g.wd_hz[0]
    peak = sensitivity_peak_db(wd, zeta=0.8, period=2e-3, delay_s=5e-4)
    assert peak <= 4.0 and peak == pytest.approx(4.0, abs=0.01)
    assert sensitivity_peak_db(wd * 1.001, zeta=0.8, period=2e-3, delay_s=5e-4) > 4.0 - 1e-3
    # the default hardware is 1 kHz without delay
    g0 = equal_bandwidth_gains(1)
    assert sensitivity_peak_db(g0.wd_hz[0]) == pytest.approx(6.0, abs=0.01)
    for bad in (0, 1.5, -2):
        with pytest.raises(ValueError, match=r"^n_joints must be a positive integer"):
            equal_bandwidth_gains(bad)
    with pytest.raises(ValueError, match=r"^no natural frequency above 0.1 Hz meets the "
                                         r"0.0 dB rule at 1000 Hz"):
        equal_bandwidth_gains(2, limit_db=0.0)


def test_tuner_scales_with_the_servo_rate():
    # a 10 Hz servo: wd near 1/20 of the rate, at the 6 dB peak
    g = equal_bandwidth_gains(1, ArmHardware(servo_rate_hz=10.0), limit_db=6.0)
    assert 0.1 <= g.wd_hz[0] < 1.0
    assert sensitivity_peak_db(g.wd_hz[0], period=0.1) == pytest.approx(6.0, abs=0.01)


# ---------------------------------------------------------------------------------- move
def test_move_is_the_quintic_and_its_derivatives_at_any_time():
    move = ArmMove((0.1, -0.3, 2.0), (0.7, 0.5, 2.0), 0.8)
    assert move.num_joints == 3 and move.t_end == 0.8
    t = np.array([-0.1, 0.0, 0.13, 0.37, 0.5, 0.8, 1.3])
    q, qd, qdd = move.evaluate(t)
    x = np.clip(t / 0.8, 0, 1)
    s = 10 * x**3 - 15 * x**4 + 6 * x**5
    sd = (30 * x**2 - 60 * x**3 + 30 * x**4) / 0.8
    sdd = (60 * x - 180 * x**2 + 120 * x**3) / 0.64
    delta = np.array([0.6, 0.8, 0.0])
    np.testing.assert_allclose(q, np.array([0.1, -0.3, 2.0]) + s[:, None] * delta, atol=1e-15)
    np.testing.assert_allclose(qd, sd[:, None] * delta, atol=1e-14)
    np.testing.assert_allclose(qdd, sdd[:, None] * delta, atol=1e-13)
    q1, qd1, qdd1 = move.evaluate(0.37)
    assert q1.shape == qd1.shape == qdd1.shape == (3,)
    np.testing.assert_allclose(q1, q[3], rtol=1e-15)


@pytest.mark.parametrize("args", [((0.0, 1.0), (1.0,), 1.0), (((0.0, 1.0),), ((1.0, 2.0),), 1.0),
                                  ((0.0, math.nan), (1.0, 2.0), 1.0),
                                  ((0.0, 1.0), (math.inf, 2.0), 1.0)])
def test_bad_move_ends_are_refused(args):
    with pytest.raises(ValueError, match=r"^q_start and q_end must be finite and of one length"):
        ArmMove(*args)


@pytest.mark.parametrize("duration", [0.0, -1.0, math.nan, math.inf])
def test_bad_move_durations_are_refused(duration):
    with pytest.raises(ValueError, match=r"^duration must be positive \[s\]"):
        ArmMove((0.0,), (1.0,), duration)


def test_move_keeps_floats():
    move = ArmMove(0, 1, 2)
    assert move.q_start == (0.0,) and move.q_end == (1.0,) and move.duration == 2.0
    assert type(move.duration) is float and type(move.q_start[0]) is float


def test_reference_source_holds_each_sample_and_the_end():
    move = ArmMove((0.2, -0.1), (0.5, 0.3), 0.05)
    T = 0.01
    src = move.reference_source(T)
    assert src.get_name() == "planner" and src.get_output_port(0).size() == 6
    ctx = src.CreateDefaultContext()
    for k in range(7):
        for t in (k * T + 1e-9, k * T + 0.7 * T):
            ctx.SetTime(t)
            y = src.get_output_port(0).Eval(ctx)
            q, qd, qdd = move.evaluate(k * T)
            np.testing.assert_allclose(y, np.concatenate([q, qd, qdd]), atol=1e-12)
    ctx.SetTime(1.0)
    np.testing.assert_allclose(src.get_output_port(0).Eval(ctx),
                               [0.5, 0.3, 0, 0, 0, 0], atol=1e-12)
    # the samples run to the end of the move and one period on
    traj = src.get_mutable_trajectory() if hasattr(src, "get_mutable_trajectory") else None
    if traj is not None:
        assert traj.end_time() == pytest.approx(0.06)


def test_sampled_reference_of_any_motion():
    class Line:
        duration = 0.02

        def evaluate(self, t):
            t = np.asarray(t)[:, None]
            return t * [1.0], 0 * t + 1.0, 0 * t

    src = sampled_reference_source(Line(), 0.005)
    ctx = src.CreateDefaultContext()
    ctx.SetTime(0.0126)
    np.testing.assert_allclose(src.get_output_port(0).Eval(ctx), [0.01, 1.0, 0.0])
    # from the end of the motion on, its sample at t = duration is held (Drake's zero-order
    # hold keeps the value of its last segment, which starts there)
    for t in (0.0201, 0.0251, 0.5):
        ctx.SetTime(t)
        np.testing.assert_allclose(src.get_output_port(0).Eval(ctx), [0.02, 1.0, 0.0])


def test_quintic_duration_is_the_binding_limit():
    # velocity binds: 15/8 d / T = v_max
    assert quintic_duration([0.4, -2.0], 1.0, 1e3) == pytest.approx(1.875 * 2.0)
    # acceleration binds: 10/sqrt(3) d / T^2 = a_max
    T = quintic_duration((1.0, -3.0), 1e3, 2.0)
    assert T == pytest.approx(math.sqrt(10 / math.sqrt(3) * 3.0 / 2.0))
    assert 10 / math.sqrt(3) * 3.0 / T**2 == pytest.approx(2.0)
    # the floor of 0.1 s
    assert quintic_duration([1e-4], 1.0, 1.0) == 0.1
    assert quintic_duration(0.5, 100.0, 1e4) == 0.1


# -------------------------------------------------------------------------------- blocks
def test_pd_steps_eq_5_2_with_the_backward_difference():
    g = ArmGains((10.0, 25.0), (0.7, 1.1))
    T = 2e-3
    pd = make_arm_pd(g, T)
    assert pd.get_name() == "pd" and pd.time_period() == T
    assert pd.get_input_port(0).size() == 8 and pd.get_output_port(0).size() == 4
    ctx = pd.CreateDefaultContext()
    kp, kd = g.kp, g.kd
    rng = np.random.default_rng(7)
    q_prev = np.zeros(2)
    ctx.SetDiscreteState(q_prev)
    for _ in range(4):
        q_ref, qd_ref, qdd_ref, q = rng.standard_normal((4, 2))
        pd.get_input_port(0).FixValue(ctx, np.concatenate([q_ref, qd_ref, qdd_ref, q]))
        y = pd.get_output_port(0).Eval(ctx)
        qd_hat = (q - q_prev) / T
        u = qdd_ref + kp * (q_ref - q) + kd * (qd_ref - qd_hat)
        np.testing.assert_allclose(y, np.concatenate([u, qd_hat]), rtol=1e-12, atol=1e-9)
        nxt = pd.EvalUniquePeriodicDiscreteUpdate(ctx).get_vector().CopyToVector()
        np.testing.assert_allclose(nxt, q, rtol=1e-15)
        ctx.SetDiscreteState(nxt)
        q_prev = q


def _damped_two_link(tmp_path: Path, b: tuple[float, float]) -> Path:
    text = TWO_LINK.read_text()
    parts = text.split("<axis><xyz>0 -1 0</xyz>")
    assert len(parts) == 3
    out = (parts[0] + f"<axis><xyz>0 -1 0</xyz><dynamics><damping>{b[0]}</damping></dynamics>"
           + parts[1] + f"<axis><xyz>0 -1 0</xyz><dynamics><damping>{b[1]}</damping>"
           "</dynamics>" + parts[2])
    path = tmp_path / "two_link_damped.sdf"
    path.write_text(out)
    return path


def test_decoupler_adds_the_files_damping_to_the_closed_form(tmp_path):
    arm = load_arm(_damped_two_link(tmp_path, (0.3, 0.8)))
    np.testing.assert_allclose(arm.joint_damping, [0.3, 0.8])
    dec = make_arm_decoupler(arm)
    assert dec.get_name() == "decoupler"
    assert [dec.get_input_port(i).get_name() for i in range(3)] == ["q", "qd", "u"]
    assert dec.get_output_port(0).get_name() == "tau"
    ctx = dec.CreateDefaultContext()
    q, v, a = random_states(arm, 4, seed=11)
    for k in range(4):
        for name, x in (("q", q[k]), ("qd", v[k]), ("u", a[k])):
            dec.GetInputPort(name).FixValue(ctx, x)
        tau = dec.GetOutputPort("tau").Eval(ctx)
        M, rigid = _two_link_closed_form(q[k], v[k], a[k])
        np.testing.assert_allclose(tau, rigid + np.array([0.3, 0.8]) * v[k], rtol=1e-9)


RULE = "rule: 2 max|g_j| + 50 max M_jj over 64 seeded configurations"


def test_limit_sources_say_where_each_number_came_from(tmp_path):
    """The DAC's full scale per joint and its source: a bare URDF effort of 0 is no limit
    by default (the rule, saying why) and refused with torque_limit='file'; the other bare
    efforts are not used by default and used with 'file'; an SDF effort of 12 N m makes an
    actuator whose limit is the full scale; an SDF effort of -1 is no limit."""
    four = tmp_path / "four_zero.urdf"
    four.write_text((ROOT / "tests" / "data" / "four_link.urdf").read_text()
                    .replace('effort="50"', 'effort="0"'))
    arm = load_arm(four)
    rule = ArmHardware(torque_limit="rule").torque_limits(arm)
    np.testing.assert_array_equal(ArmHardware().torque_limits(arm), rule)
    unused = (" (the file's joint '{}' <limit effort=\"...\"> without an actuator is not "
              "used: torque_limit='file' takes it)")
    assert ArmHardware().torque_limit_sources(arm) == {
        "lift": RULE + unused.format("lift"), "swing": RULE + unused.format("swing"),
        "pitch": RULE + " (joint 'pitch' <limit effort=\"...\"> = '0', not a limit)",
        "roll": RULE + unused.format("roll")}
    for call in (ArmHardware(torque_limit="file").torque_limits,
                 ArmHardware(torque_limit="file").torque_limit_sources):
        with pytest.raises(ValueError, match=r"joint 'pitch': effort limit '0' must be a "
                                             r"positive number"):
            call(arm)
    text = TWO_LINK.read_text()
    first = "<upper>3.14159</upper>"
    for value, limit, source in (
            ("12", 12.0, "file: actuator 'shoulder' effort_limit"),
            ("-1", None, RULE + " (joint 'shoulder' <axis><limit><effort> = '-1', not a "
                                "limit)")):
        path = tmp_path / f"two_link_{value}.sdf"
        path.write_text(text.replace(first, first + f"<effort>{value}</effort>", 1))
        arm = load_arm(path)
        rule = ArmHardware(torque_limit="rule").torque_limits(arm)
        got = ArmHardware().torque_limits(arm)
        assert got[0] == (rule[0] if limit is None else limit) and got[1] == rule[1]
        assert ArmHardware().torque_limit_sources(arm) == {
            "shoulder": source, "elbow": RULE + " (no effort limit in the file)"}
        np.testing.assert_allclose(ArmHardware().dac_scale(arm), DAC_MAX_COUNTS / got,
                                   rtol=1e-15)
