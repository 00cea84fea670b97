"""Tests of scara_drake.systems.hardware (encoder quantiser, DAC, ZOH, loop delay).

Expected values come from the report's definitions (section 2.1: 4e6 counts/rev; eq. 2.8 and
Tables 2.1, 6.2-6.3: Ktau2dac; App. M: Td = Tc + Ts/2) and from hand-worked timing of a
sample-and-hold chain, never from the blocks' own output.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from scara_drake import constants
from scara_drake.constants import (
    COMPUTATION_DELAY_S,
    DAC_MAX_COUNTS,
    DAC_MIN_COUNTS,
    ENCODER_COUNTS_PER_REV,
    KTAU2DAC_CALCULATED,
    KTAU2DAC_FINAL,
    KTAU2DAC_MEASURED,
    KTAU2DAC_TUNED,
)
from scara_drake.systems.hardware import (
    check_period,
    make_dac,
    make_delay,
    make_latched_delay,
    make_quantizer,
    make_zoh,
)
from scara_drake.systems.plant import make_plant, scara_indices

T = 1e-3  # servo period, section 5.2
RAD_PER_COUNT = 2 * math.pi / 4e6  # section 2.1: 1.57e-6 rad


def _eval(system, values, port=0):
    """Evaluate an output port with the inputs fixed (values: one array per input port)."""
    ctx = system.CreateDefaultContext()
    for k, v in enumerate(values):
        system.get_input_port(k).FixValue(ctx, np.asarray(v, dtype=float))
    if isinstance(port, str):
        return system.GetOutputPort(port).Eval(ctx).copy()
    return system.get_output_port(port).Eval(ctx).copy()


# ------------------------------------------------------------------ constants (report tables)
def test_report_constants():
    assert ENCODER_COUNTS_PER_REV == 4_000_000
    assert constants.VERTICAL_M_PER_COUNT == pytest.approx(0.444e-6)
    assert 2 * math.pi / ENCODER_COUNTS_PER_REV == pytest.approx(1.57e-6, rel=1e-3)
    # Table 6.2: calculated / tuned / measured / final Ktau2dac [counts per N m]
    assert KTAU2DAC_CALCULATED == (104.5, 256.0, 339.0)
    assert KTAU2DAC_TUNED == (118.0, 292.0, 356.0)
    assert KTAU2DAC_MEASURED == (131.0, 283.0, 408.0)
    assert KTAU2DAC_FINAL == (131.0, 283.0, 356.0)
    # 16-bit signed DAC
    assert (DAC_MIN_COUNTS, DAC_MAX_COUNTS) == (-(2**15), 2**15 - 1)
    # App. M: Td = 1/3 ms measured at 4 kHz, Td = Tc + Ts/2 with Ts = 0.25 ms
    assert COMPUTATION_DELAY_S + 0.25e-3 / 2 == pytest.approx(1e-3 / 3, rel=1e-12)
    assert 0 < COMPUTATION_DELAY_S < T


# ------------------------------------------------------------------ quantiser
def test_quantizer_multiple_of_step_and_error_bound(rng):
    step = 0.37
    q = make_quantizer(step, 3)
    ctx = q.CreateDefaultContext()
    for _ in range(200):
        x = rng.uniform(-50.0, 50.0, 3)
        q.get_input_port(0).FixValue(ctx, x)
        y = q.get_output_port(0).Eval(ctx)
        k = y / step
        np.testing.assert_allclose(k, np.round(k), atol=1e-9)
        assert np.all(np.abs(y - x) <= step / 2 * (1 + 1e-9))
        # nearest multiple: the same as numpy's round except at exact half steps
        np.testing.assert_allclose(y, step * np.floor(x / step + 0.5), atol=1e-12)


def test_quantizer_half_steps_round_up_and_negative_values():
    step = 0.25  # a power of two: every value below is exact in binary
    x = np.array([0.125, -0.125, -0.375])
    np.testing.assert_array_equal(_eval(make_quantizer(step, 3), [x]), [0.25, 0.0, -0.25])
    x = np.array([-0.1, -0.13, -1.0])
    np.testing.assert_array_equal(_eval(make_quantizer(step, 3), [x]), [0.0, -0.25, -1.0])
    x = np.array([-7.4, 7.4, -7.6])
    np.testing.assert_array_equal(_eval(make_quantizer(1.0, 3), [x]), [-7.0, 7.0, -8.0])


def test_quantizer_exact_multiples_are_fixed_points():
    step = 2.0**-10
    k = np.array([-12345.0, 0.0, 678.0])
    np.testing.assert_array_equal(_eval(make_quantizer(step, 3), [k * step]), k * step)


def test_quantizer_vector_steps():
    steps = np.array([0.5, 0.1, 2.0])
    x = np.array([0.74, -0.26, 3.2])
    y = _eval(make_quantizer(steps, 3), [x])
    np.testing.assert_allclose(y, [0.5, -0.3, 4.0], atol=1e-12)


def test_quantizer_ramp_is_a_staircase_of_one_count_per_step():
    step = 1e-3
    n = 3
    q = make_quantizer(step, n)
    ctx = q.CreateDefaultContext()
    xs = np.linspace(-0.0203, 0.0197, 4001)  # 0.04 / 4000: ten samples per step
    ys = []
    for x in xs:
        q.get_input_port(0).FixValue(ctx, np.full(n, x))
        ys.append(q.get_output_port(0).Eval(ctx)[0])
    ys = np.array(ys)
    dy = np.diff(ys)
    jumps = dy[np.abs(dy) > step / 2]
    np.testing.assert_allclose(jumps, step, rtol=1e-9)       # one count at a time, upward
    assert np.all(np.abs(dy[np.abs(dy) <= step / 2]) < 1e-15)  # flat in between
    # 40 whole steps crossed between -20.3 and 19.7 counts: levels -20 .. 20
    assert jumps.size == 40
    assert ys[0] == pytest.approx(-0.020) and ys[-1] == pytest.approx(0.020)
    # each jump sits at a half step (x = (k + 1/2) step)
    idx = np.flatnonzero(np.abs(dy) > step / 2)
    mid = (xs[idx] + xs[idx + 1]) / 2
    np.testing.assert_allclose((mid / step) % 1.0, 0.5, atol=0.06)


@pytest.mark.parametrize("bad", [0.0, -1e-3, math.inf, math.nan, (1.0, 2.0), (1.0, 0.0, 1.0)])
def test_quantizer_rejects_bad_steps(bad):
    with pytest.raises(ValueError, match="step"):
        make_quantizer(bad, 3)


# ------------------------------------------------------------------ encoder
def test_encoder_counts_and_quantized_angle(rng):
    enc = make_quantizer()
    ctx = enc.CreateDefaultContext()
    for _ in range(50):
        q = rng.uniform(-5.6, 5.6, 3)  # within +/-320 deg
        enc.get_input_port(0).FixValue(ctx, q)
        qq = enc.GetOutputPort("q_quantized").Eval(ctx)
        counts = enc.GetOutputPort("q_counts").Eval(ctx)
        np.testing.assert_allclose(counts, qq / RAD_PER_COUNT, rtol=1e-12)
        np.testing.assert_allclose(counts, np.round(q / RAD_PER_COUNT), atol=1e-6)
        assert np.all(np.abs(qq - q) <= RAD_PER_COUNT / 2 * (1 + 1e-6))


def test_quantizer_without_counts_port_reads_the_same_angle(rng):
    """counts=False (what the loop builds: it never reads q_counts) drops only the counts
    gain: the same nearest-count angle, including half steps (up) and exact multiples."""
    full, lean = make_quantizer(), make_quantizer(counts=False)
    assert [lean.get_output_port(k).get_name() for k in range(lean.num_output_ports())] == [
        "q_quantized"]
    assert {s.get_name() for s in lean.GetSystems()} == {"wrap", "stack", "subtract"}
    cases = [rng.uniform(-5.6, 5.6, 3) for _ in range(20)]
    cases += [np.array([2.5, -2.5, 7.0]) * RAD_PER_COUNT]
    for q in cases:
        a = _eval(full, [q], "q_quantized")
        b = _eval(lean, [q], "q_quantized")
        np.testing.assert_array_equal(b, a)
        np.testing.assert_allclose(b, np.floor(q / RAD_PER_COUNT + 0.5) * RAD_PER_COUNT,
                                   rtol=0, atol=1e-15)


def test_encoder_hand_values():
    # a quarter turn is exactly 1e6 counts; 1 rad is 636619.77 counts -> 636620
    q = np.array([math.pi / 2, -1.0, 2.5 * RAD_PER_COUNT - 1e-12])
    counts = _eval(make_quantizer(), [q], "q_counts")
    np.testing.assert_allclose(counts, [1e6, -636620.0, 2.0], atol=1e-6)


def test_encoder_per_joint_resolution():
    cpr = (4e6, 1e3, 360.0)
    q = np.array([0.3, 0.3, math.radians(10.4)])
    enc = make_quantizer(2 * math.pi / np.array(cpr))
    counts = _eval(enc, [q], "q_counts")
    qq = _eval(enc, [q], "q_quantized")
    expect = np.round(q / (2 * math.pi / np.array(cpr)))
    np.testing.assert_allclose(counts, expect, atol=1e-6)
    assert counts[2] == pytest.approx(10.0)  # one count per degree
    np.testing.assert_allclose(qq, expect * 2 * math.pi / np.array(cpr), rtol=1e-12)


# ------------------------------------------------------------------ DAC
def test_dac_counts_round_and_amplifier_gain():
    kc = np.array(KTAU2DAC_FINAL)
    ka = np.array(KTAU2DAC_MEASURED)
    dac = make_dac(kc, ka)
    tau_cmd = np.array([1.2345, -0.5, 2.0])
    counts = _eval(dac, [tau_cmd], "counts")
    tau = _eval(dac, [tau_cmd], "tau")
    # hand: 1.2345 * 131 = 161.72 -> 162; -0.5 * 283 = -141.5 -> -141 (half up); 712 exact
    np.testing.assert_array_equal(counts, [162.0, -141.0, 712.0])
    np.testing.assert_allclose(tau, counts / ka, rtol=1e-15)
    assert tau[2] == pytest.approx(712.0 / 408.0)


def test_dac_default_amplifier_equals_controller(rng):
    dac = make_dac()
    tau_cmd = rng.uniform(-20, 20, 3)
    tau = _eval(dac, [tau_cmd], "tau")
    kc = np.array(KTAU2DAC_FINAL)
    np.testing.assert_allclose(tau, np.floor(tau_cmd * kc + 0.5) / kc, rtol=1e-12)
    assert np.all(np.abs(tau - tau_cmd) <= 0.5 / kc + 1e-12)


def test_dac_saturates_at_16_bits():
    kc = np.array(KTAU2DAC_FINAL)
    dac = make_dac(kc)
    big = np.array([1000.0, -1000.0, 32767.4 / 356.0])
    counts = _eval(dac, [big], "counts")
    np.testing.assert_array_equal(counts, [32767.0, -32768.0, 32767.0])
    tau = _eval(dac, [big], "tau")
    np.testing.assert_allclose(tau, counts / kc, rtol=1e-15)
    # the shoulder's torque ceiling: 32767 / 131 = 250.1 N m
    assert tau[0] == pytest.approx(250.13, abs=0.01)
    # just inside the range: not saturated
    inside = np.array([-32767.6 / 131.0, 100.0 / 283.0, 0.0])
    np.testing.assert_array_equal(_eval(dac, [inside], "counts"), [-32768.0, 100.0, 0.0])


def _dac_through_a_multiplexer(kc, ka):
    """The DAC as first built: tau_to_counts -> [x, wrap(x)] stacked by a Multiplexer ->
    [I, -I] -> saturation -> counts_to_tau (the reference for the bit-for-bit check)."""
    from pydrake.systems.primitives import MatrixGain, Multiplexer, Saturation, WrapToSystem
    b = DiagramBuilder()
    gain = b.AddSystem(MatrixGain(np.diag(kc)))
    wrap = b.AddSystem(WrapToSystem(3))
    for i in range(3):
        wrap.set_interval(i, -0.5, 0.5)
    mux = b.AddSystem(Multiplexer([3, 3]))
    sub = b.AddSystem(MatrixGain(np.hstack([np.eye(3), -np.eye(3)])))
    sat = b.AddSystem(Saturation(np.full(3, -32768.0), np.full(3, 32767.0)))
    amp = b.AddSystem(MatrixGain(np.diag(1.0 / ka)))
    b.Connect(gain.get_output_port(0), wrap.get_input_port(0))
    b.Connect(gain.get_output_port(0), mux.get_input_port(0))
    b.Connect(wrap.get_output_port(0), mux.get_input_port(1))
    for a, c in ((mux, sub), (sub, sat), (sat, amp)):
        b.Connect(a.get_output_port(0), c.get_input_port(0))
    b.ExportInput(gain.get_input_port(0), "tau_cmd")
    b.ExportOutput(amp.get_output_port(0), "tau")
    b.ExportOutput(sat.get_output_port(0), "counts")
    return b.Build()


def test_dac_rounding_without_a_multiplexer_is_bit_identical(rng):
    """The DAC's scaling gain emits kc tau twice, so the rounding needs no Multiplexer
    (one system less per servo step): counts and torque equal the stacked form exactly, on
    random torques, exact half counts (rounded up), both saturation limits, signed zeros,
    and non-finite torques (the same NaN pattern: 0 * inf reaches every channel in both)."""
    kc, ka = np.array(KTAU2DAC_FINAL), np.array(KTAU2DAC_MEASURED)
    new, old = make_dac(kc, ka), _dac_through_a_multiplexer(kc, ka)
    assert {s.get_name() for s in new.GetSystems()} >= {"tau_to_counts",
                                                        "round_to_count_wrap"}
    cases = list(rng.uniform(-300, 300, (200, 3))) + list(rng.uniform(-2, 2, (200, 3)))
    cases += [(np.arange(-3, 4)[:3] + 0.5) / kc, np.array([-0.5, 0.5, 1.5]) / kc,
              np.array([-0.0, 0.0, -1e-300]), np.array([1e6, -1e6, 32767.5 / 356.0]),
              np.array([np.inf, 1.0, 2.0]), np.array([1.0, np.nan, 2.0])]
    for tau_cmd in cases:
        for port in ("counts", "tau"):
            a, b = _eval(new, [tau_cmd], port), _eval(old, [tau_cmd], port)
            np.testing.assert_array_equal(a, b, err_msg=f"{port} at {tau_cmd}")
            assert np.array_equal(np.signbit(a), np.signbit(b)), (port, tau_cmd)
    # half counts go up, as section 2.1's encoders: -141.5 -> -141, 0.5 -> 1, 1.5 -> 2
    np.testing.assert_array_equal(_eval(new, [np.array([-141.5, 0.5, 1.5]) / kc], "counts"),
                                  [-141.0, 1.0, 2.0])


def test_dac_without_quantisation_and_saturation_is_a_gain_ratio(rng):
    kc, ka = np.array(KTAU2DAC_CALCULATED), np.array(KTAU2DAC_MEASURED)
    dac = make_dac(kc, ka, quantize=False, saturate=False)
    tau_cmd = np.array([1e4, -3.3e3, 0.0123])  # far beyond saturation on purpose
    np.testing.assert_allclose(_eval(dac, [tau_cmd], "tau"), tau_cmd * kc / ka, rtol=1e-14)
    np.testing.assert_allclose(_eval(dac, [tau_cmd], "counts"), tau_cmd * kc, rtol=1e-14)


def test_dac_saturation_only():
    dac = make_dac((100.0, 100.0, 100.0), quantize=False)
    counts = _eval(dac, [[400.0, -400.0, 0.123]], "counts")
    np.testing.assert_allclose(counts, [32767.0, -32768.0, 12.3], rtol=1e-14)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"ktau2dac_controller": (131.0, 283.0)}, "ktau2dac_controller"),
        ({"ktau2dac_controller": (131.0, 0.0, 356.0)}, "ktau2dac_controller"),
        ({"ktau2dac_controller": (131.0, math.nan, 356.0)}, "ktau2dac_controller"),
        ({"ktau2dac_amplifier": (131.0, -283.0, 356.0)}, "ktau2dac_amplifier"),
        ({"ktau2dac_amplifier": [[131.0, 283.0, 356.0]]}, "ktau2dac_amplifier"),
        ({"ktau2dac_amplifier": 0.0}, "ktau2dac_amplifier"),
    ],
)
def test_dac_rejects_bad_constants(kwargs, name):
    with pytest.raises(ValueError, match=name):
        make_dac(**kwargs)


def test_dac_scalar_constant_broadcasts():
    counts = _eval(make_dac(200.0), [[0.01, 0.02, -0.03]], "counts")
    np.testing.assert_array_equal(counts, [2.0, 4.0, -6.0])


# ------------------------------------------------------------------ ZOH and delay
def _hold_chain(period, delay, values):
    """Steps u(t) = values[k] on [k h, (k+1) h) with h = period / 7 -> zoh -> delay."""
    h = period / 7.0
    breaks = [k * h for k in range(len(values) + 1)]
    samples = np.array([list(values) + [values[-1]]])
    b = DiagramBuilder()
    src = b.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(breaks, samples)))
    zoh = b.AddSystem(make_zoh(period, 1))
    delay_block = b.AddSystem(make_latched_delay(delay, period, 1))
    b.Connect(src.get_output_port(0), zoh.get_input_port(0))
    b.Connect(zoh.get_output_port(0), delay_block.get_input_port(0))
    diagram = b.Build()
    return diagram, src, zoh, delay_block, h


def test_zoh_and_delay_semantics_in_simulation():
    Tc = 0.3e-3
    values = np.arange(1.0, 60.0)  # u = k+1 on the k-th substep: every latch is identifiable
    diagram, _, zoh, delay_block, h = _hold_chain(T, Tc, values)
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()

    def u_at(t):
        return values[int(math.floor(t / h + 1e-9))]

    checked = 0
    for n in range(6):
        tn = n * T
        for frac in (0.05, 0.25, 0.35, 0.6, 0.95):
            t = tn + frac * T
            sim.AdvanceTo(t)
            y_zoh = zoh.get_output_port(0).Eval(zoh.GetMyContextFromRoot(ctx))[0]
            y_del = delay_block.get_output_port(0).Eval(delay_block.GetMyContextFromRoot(ctx))[0]
            # the value latched at t_n is held over [t_n, t_n + T)
            assert y_zoh == u_at(tn)
            # ... and applied over [t_n + Tc, t_n + T + Tc) after the delay
            if frac * T >= Tc:
                assert y_del == u_at(tn)
            else:
                assert y_del == (u_at(tn - T) if n > 0 else 0.0)  # initial state before Tc
            checked += 1
    assert checked == 30


def test_zoh_offset_and_period_from_factory():
    zoh = make_zoh(2.5e-4, 4, offset=1e-4, name="hold")
    assert zoh.get_name() == "hold"
    assert zoh.get_input_port(0).size() == 4
    assert (zoh.period(), zoh.offset()) == (2.5e-4, 1e-4)
    attr = zoh.GetUniquePeriodicDiscreteUpdateAttribute()
    assert (attr.period_sec(), attr.offset_sec()) == (2.5e-4, 1e-4)
    delay = make_latched_delay(COMPUTATION_DELAY_S, T, 3)
    assert delay.period() == T
    assert delay.offset() == pytest.approx(COMPUTATION_DELAY_S, rel=1e-15)
    assert make_zoh(T).offset() == 0.0


def test_zoh_plus_delay_lags_a_ramp_by_td():
    """A ramp through zoh + delay lags the ramp by T/2 + Tc on average (Td = Tc + T/2)."""
    Tc = 0.4e-3
    b = DiagramBuilder()
    src = b.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(
        [0.0, 1.0], np.array([[0.0, 1.0]]))))
    zoh = b.AddSystem(make_zoh(T, 1))
    dl = b.AddSystem(make_latched_delay(Tc, T, 1))
    b.Connect(src.get_output_port(0), zoh.get_input_port(0))
    b.Connect(zoh.get_output_port(0), dl.get_input_port(0))
    diagram = b.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    ts = np.arange(0.0105, 0.0205, T / 50)  # ten whole periods, evenly sampled
    lag = []
    for t in ts:
        sim.AdvanceTo(t)
        lag.append(t - dl.get_output_port(0).Eval(dl.GetMyContextFromRoot(ctx))[0])
    lag = np.array(lag)
    assert lag.mean() == pytest.approx(T / 2 + Tc, rel=2e-2)
    assert lag.min() >= Tc - 1e-12 and lag.max() <= T + Tc + 1e-12


@pytest.mark.parametrize("tc", [0.0, -1e-4, 1e-3, 2e-3, math.nan, math.inf])
def test_delay_rejects_out_of_range(tc):
    with pytest.raises(ValueError, match="delay_s"):
        make_latched_delay(tc, T)


# ------------------------------------------------------------------ delay (App. M)
@pytest.mark.parametrize("vertical", ["free", "clamped"])
@pytest.mark.parametrize("tc", [COMPUTATION_DELAY_S, 0.0])
@pytest.mark.parametrize("flexible", [False, True])
def test_delay_reads_a_uniformly_accelerated_arm_tc_earlier(vertical, tc, flexible, rng):
    """For constant acceleration the Taylor form is exact: q(t - Tc) = q - Tc v + Tc^2/2 a,
    v(t - Tc) = v - Tc a; the encoder side adds the flexible deflection. The plant's own
    index map puts [shoulder, elbow, wrist] where they are (the free plant's vertical axis
    sits among them)."""
    plant = make_plant(vertical=vertical)
    ix = scara_indices(plant)
    block = make_delay(plant, delay_s=tc, flexible=flexible)
    assert block.get_name() == "delay"
    names = [block.get_input_port(k).get_name() for k in range(block.num_input_ports())]
    assert names == ["state"] + (["acceleration"] if tc > 0 else []) + \
        (["q_flex"] if flexible else [])
    nq, nv = plant.num_positions(), plant.num_velocities()
    x, a, flex = rng.uniform(-2, 2, nq + nv), rng.uniform(-30, 30, nv), rng.uniform(-1e-3, 1e-3, 3)
    ctx = block.CreateDefaultContext()
    block.GetInputPort("state").FixValue(ctx, x)
    if tc > 0:
        block.GetInputPort("acceleration").FixValue(ctx, a)
    if flexible:
        block.GetInputPort("q_flex").FixValue(ctx, flex)
    q = x[list(ix.q_revolute)]
    v = x[nq + np.array(ix.v_revolute)]
    acc = a[list(ix.v_revolute)] if tc > 0 else np.zeros(3)
    q_before = q - tc * v + tc**2 / 2 * acc
    np.testing.assert_allclose(block.GetOutputPort("q_true").Eval(ctx), q_before, rtol=1e-14)
    np.testing.assert_allclose(block.GetOutputPort("qd_true").Eval(ctx), v - tc * acc,
                               rtol=1e-14)
    np.testing.assert_allclose(block.GetOutputPort("q_link").Eval(ctx),
                               q_before + (flex if flexible else 0.0), rtol=1e-14)


@pytest.mark.parametrize("tc", [-1e-4, math.nan])
def test_make_delay_rejects_bad_delay(tc):
    with pytest.raises(ValueError, match="^delay_s must be a non-negative number of seconds"):
        make_delay(make_plant(vertical="clamped"), delay_s=tc)


def test_boxes_and_their_inner_blocks_are_named():
    """The names of Fig. 4.1's boxes and of their inner blocks (the block-diagram picture,
    GetSubsystemByName) and the default sizes (three joints)."""
    quant, dac = make_quantizer(), make_dac()
    assert quant.get_name() == "quantizer" and dac.get_name() == "dac"
    assert make_zoh(T).get_name() == "zoh"
    assert make_latched_delay(1e-4, T).get_name() == "latched_delay"
    assert make_zoh(T).get_input_port(0).size() == 3
    assert make_latched_delay(1e-4, T).get_input_port(0).size() == 3
    assert {s.get_name() for s in quant.GetSystems()} == {"wrap", "stack", "subtract",
                                                          "to_counts"}
    assert {s.get_name() for s in dac.GetSystems()} == {
        "tau_to_counts", "round_to_count_wrap", "round_to_count_subtract", "saturation",
        "counts_to_tau"}
    assert {s.get_name() for s in make_dac(quantize=False, saturate=False).GetSystems()} == {
        "tau_to_counts", "counts_to_tau"}
    assert {s.get_name() for s in make_delay(make_plant(), delay_s=1e-4).GetSystems()} == {
        "inputs", "read_before_actuation", "outputs"}
    assert make_delay(make_plant(), delay_s=1e-4).num_input_ports() == 2   # not flexible
    assert quant.get_input_port(0).get_name() == "q"
    assert dac.get_input_port(0).get_name() == "tau_cmd"


@pytest.mark.parametrize("call, match", [
    (lambda: check_period(-1.0), "^period must be a positive number of seconds"),
    (lambda: make_quantizer(step=0.0), r"^step must be finite and positive, got \[0\.0"),
    (lambda: make_dac(ktau2dac_controller=(131.0, -1.0, 356.0)),
     r"^ktau2dac_controller must be finite and positive, got"),
    (lambda: make_dac(ktau2dac_amplifier=(131.0, 283.0, math.nan)),
     "^ktau2dac_amplifier must be finite and positive"),
    (lambda: make_latched_delay(2e-3, T),
     r" s\) for the delay block, got 0\.002 \(a zero delay needs no block; delays of a "
     r"whole sample or more are not supported\)$"),
])
def test_bad_hardware_values_are_named(call, match):
    with pytest.raises(ValueError, match=match):
        call()


@pytest.mark.parametrize("period", [0.0, -1e-3, math.nan, math.inf])
def test_zoh_and_delay_reject_bad_period(period):
    with pytest.raises(ValueError, match="period"):
        make_zoh(period)
    with pytest.raises(ValueError, match="period"):
        make_latched_delay(1e-4, period)


# ------------------------------------------------------------------ scalar conversion
def test_linear_blocks_convert_to_autodiff():
    # the quantiser is left out of analyses (module docstring: quantize=False); the rest of
    # the hardware chain must convert so that a sampled loop can be linearised
    for sys in (make_dac(quantize=False), make_dac(quantize=False, saturate=False),
                make_zoh(T), make_latched_delay(1e-4, T)):
        assert sys.ToAutoDiffXdMaybe() is not None, sys.get_name()
