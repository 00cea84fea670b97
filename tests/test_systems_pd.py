"""Tests of scara_drake.systems.pd (PD with feed-forward, static integrator, gate, App. J PD).

Expected values: eqs. 3.3 / 4.4 (u = qdd_ref + kp e + kd de, kp = wd^2, kd = 2 zeta wd with
wd = 2 pi f), eq. 5.3 (backward-Euler integrator), eqs. 5.4-5.7 (Tustin lowpass, coefficients
worked out by hand), Table 6.1 (integrator enabled while the commanded velocity is zero).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal

from scara_drake.gains import (
    DECENTRALIZED_GAINS,
    FINAL_GAINS,
    REPORT_GAINS,
    DecentralizedGains,
    OuterLoopGains,
)
from scara_drake.systems.pd import (
    integrator_enable,
    make_decentralized_pd,
    make_integrator_gate,
    make_pd,
)
from scara_drake.trajectory import PointToPoint

T = 1e-3
PORTS = ("q_ref", "qd_ref", "qdd_ref", "q", "qd")


def _run(system, inputs, n, context=None):
    """y[n] = g(x[n], u[n]) then x[n+1] = f(x[n], u[n]); inputs: port -> callable(k)."""
    ctx = system.CreateDefaultContext() if context is None else context
    out = []
    for k in range(n):
        for port, f in inputs.items():
            system.GetInputPort(port).FixValue(ctx, np.asarray(f(k), dtype=float))
        out.append(system.get_output_port(0).Eval(ctx).copy())
        system.ExecuteForcedEvents(ctx, publish=False)
    return np.array(out)


def _tustin_hand(f_hz, zeta, period):
    w = 2 * math.pi * f_hz
    K = 2.0 / period
    a2 = K * K + 2 * zeta * w * K + w * w
    return (np.array([w * w, 2 * w * w, w * w]) / a2,
            np.array([a2, 2 * w * w - 2 * K * K, K * K - 2 * zeta * w * K + w * w]) / a2)


def _signals(rng):
    return {p: rng.standard_normal(3) for p in PORTS}


# ------------------------------------------------------------------ plain PD (eqs. 3.3, 4.4)
@pytest.mark.parametrize("structure", ["pd", "pd_lowpass", "observer_corrector"])
def test_pd_law_at_fixed_inputs(structure, rng):
    gains = REPORT_GAINS[structure].replace(lowpass_hz=None)
    wd = 2 * math.pi * np.array(gains.wd_hz)  # Hz -> rad/s
    kp, kd = wd**2, 2 * np.array(gains.zeta) * wd
    pd = make_pd(gains, T)
    assert [pd.get_input_port(i).get_name() for i in range(pd.num_input_ports())] == list(PORTS)
    assert pd.get_output_port(0).get_name() == "u"
    ctx = pd.CreateDefaultContext()
    for _ in range(5):
        s = _signals(rng)
        for p, v in s.items():
            pd.GetInputPort(p).FixValue(ctx, v)
        u = pd.get_output_port(0).Eval(ctx)
        expect = s["qdd_ref"] + kp * (s["q_ref"] - s["q"]) + kd * (s["qd_ref"] - s["qd"])
        np.testing.assert_allclose(u, expect, rtol=1e-12, atol=1e-9)


def test_pd_hand_numbers():
    # wd = 3.2 Hz, zeta = 1: kp = (2 pi 3.2)^2 = 404.26 1/s^2, kd = 4 pi 3.2 = 40.21 1/s
    pd = make_pd(OuterLoopGains(wd_hz=(3.2, 1.3, 4.0)), T)
    ctx = pd.CreateDefaultContext()
    for p in PORTS:
        pd.GetInputPort(p).FixValue(ctx, np.zeros(3))
    pd.GetInputPort("q_ref").FixValue(ctx, [1e-3, 0.0, 0.0])
    pd.GetInputPort("qd").FixValue(ctx, [0.0, 0.1, 0.0])
    pd.GetInputPort("qdd_ref").FixValue(ctx, [0.0, 0.0, 2.5])
    u = pd.get_output_port(0).Eval(ctx)
    np.testing.assert_allclose(u, [0.40426, -1.63363, 2.5], rtol=1e-4)


def test_pd_has_no_state_without_integrator_and_lowpass():
    pd = make_pd(OuterLoopGains(wd_hz=3.0, lowpass_hz=20.0, lowpass_on="velocity"), T)
    assert pd.CreateDefaultContext().num_total_states() == 0
    assert not pd.HasInputPort("error_gated")


# ------------------------------------------------------------------ static integrator (eq. 5.3)
def test_static_integrator_is_backward_euler(rng):
    ki = np.array([50.0, 0.0, 200.0])
    gains = OuterLoopGains(wd_hz=(3.0, 2.0, 4.0), ki=ki)
    pd = make_pd(gains, T)
    assert pd.HasInputPort("error_gated")
    n = 40
    g = rng.standard_normal((n, 3)) * 1e-3
    fixed = {p: np.zeros(3) for p in PORTS}
    fixed["qdd_ref"] = np.array([1.0, 2.0, 3.0])
    inputs = {p: (lambda k, v=v: v) for p, v in fixed.items()}
    inputs["error_gated"] = lambda k: g[k]
    u = _run(pd, inputs, n)
    # x[n] = x[n-1] + T g[n] (the current sample included), u = qdd_ref + ki x[n]
    x = np.cumsum(T * g, axis=0)
    np.testing.assert_allclose(u, fixed["qdd_ref"] + ki * x, rtol=1e-10, atol=1e-14)
    # a constant error ramps u by ki T e per sample from the first sample on
    u = _run(make_pd(gains, T), {**inputs, "error_gated": lambda k: np.full(3, 1e-3)}, 5)
    steps = np.diff(np.vstack([fixed["qdd_ref"], u]), axis=0)
    np.testing.assert_allclose(steps, np.tile(ki * T * 1e-3, (5, 1)), rtol=1e-10, atol=1e-15)


def test_final_gains_integrator_from_counts():
    """Table 6.1: Ki = 2.9e-5 on counts per sample -> 2.9e-5 * 4e6 / (2 pi) / T [1/s^3]."""
    pd = make_pd(FINAL_GAINS.replace(lowpass_hz=None), T)
    fixed = {p: (lambda k: np.zeros(3)) for p in PORTS}
    e = 50 * 2 * math.pi / 4e6  # 50 counts
    u = _run(pd, {**fixed, "error_gated": lambda k: np.full(3, e)}, 10)
    # the module's reading of Table 6.1: u_I = Ki * sum_n e_counts[n]; after n samples of a
    # 50-count error that is Ki * 50 n
    ki_counts = np.array([0.000029, 0.000025, 0.0001])
    n = np.arange(1, 11)[:, None]
    np.testing.assert_allclose(u, ki_counts * 50 * n, rtol=1e-9)


# ------------------------------------------------------------------ feedback lowpass
def test_feedback_lowpass_filters_feedback_but_not_feedforward():
    f_lp = np.array([25.0, 7.0, 120.0])
    gains = OuterLoopGains(wd_hz=(5.5, 2.2, 2.8), lowpass_hz=f_lp, lowpass_damping=0.7,
                           lowpass_on="feedback")
    wd = 2 * math.pi * np.array([5.5, 2.2, 2.8])
    kp, kd = wd**2, 2 * wd
    pd = make_pd(gains, T)
    n = 200
    e = np.array([1e-3, -2e-3, 5e-4])
    ed = np.array([0.01, 0.0, -0.02])
    qdd = np.array([3.0, -1.0, 0.5])
    inputs = {"q_ref": lambda k: e, "qd_ref": lambda k: ed, "qdd_ref": lambda k: qdd,
              "q": lambda k: np.zeros(3), "qd": lambda k: np.zeros(3)}
    u = _run(pd, inputs, n)
    fb = kp * e + kd * ed
    for j in range(3):
        b, a = _tustin_hand(f_lp[j], 0.7, T)
        y = scipy.signal.lfilter(b, a, np.full(n, fb[j]))
        np.testing.assert_allclose(u[:, j], qdd[j] + y, rtol=1e-9, atol=1e-12)
    # the feed-forward acts at once: at the first sample u = qdd_ref + b2 fb
    b2 = np.array([_tustin_hand(f, 0.7, T)[0][0] for f in f_lp])
    np.testing.assert_allclose(u[0], qdd + b2 * fb, rtol=1e-9)


def test_velocity_lowpass_option_leaves_pd_unfiltered(rng):
    gains = OuterLoopGains(wd_hz=4.0, lowpass_hz=10.0, lowpass_on="velocity")
    pd = make_pd(gains, T)
    s = _signals(rng)
    u = _run(pd, {p: (lambda k, v=v: v) for p, v in s.items()}, 1)[0]
    wd = 2 * math.pi * 4.0
    expect = s["qdd_ref"] + wd**2 * (s["q_ref"] - s["q"]) + 2 * wd * (s["qd_ref"] - s["qd"])
    np.testing.assert_allclose(u, expect, rtol=1e-12)


# ------------------------------------------------------------------ integrator gate
def _gate_output(gate, t, q_ref, q):
    ctx = gate.CreateDefaultContext()
    ctx.SetTime(t)
    gate.GetInputPort("q_ref").FixValue(ctx, q_ref)
    gate.GetInputPort("q").FixValue(ctx, q)
    return gate.get_output_port(0).Eval(ctx).copy()


def test_integrator_gate_passes_error_only_while_commanded_velocity_is_zero():
    # shoulder and wrist move, the elbow stays: the elbow's integrator is always enabled
    move = PointToPoint([0.0, 1.0, 0.0], [1.0, 1.0, -0.5], 10.0, 10.0, t_start=0.2003)
    t_end = move.t_end
    gate = make_integrator_gate(move, T)
    assert gate.get_output_port(0).get_name() == "error_gated"
    q_ref, q = np.array([0.3, 1.2, -0.1]), np.array([0.1, 1.0, 0.2])
    err = q_ref - q
    # before the move (commanded velocity zero): all joints pass
    for t in (0.0, 0.1, 0.2003 - 0.5 * T):
        np.testing.assert_allclose(_gate_output(gate, t, q_ref, q), err, rtol=1e-15)
    # during the move the moving joints are blocked, the resting elbow passes
    for t in (0.25, 0.5, t_end - 1.5 * T):
        np.testing.assert_allclose(_gate_output(gate, t, q_ref, q), [0.0, err[1], 0.0],
                                   atol=1e-15)
    # enabled again from the first servo sample at or after the end of the move
    t_on = math.ceil(t_end / T) * T
    for t in (t_on + 0.5 * T, t_end + 0.3, t_end + 5.0):
        np.testing.assert_allclose(_gate_output(gate, t, q_ref, q), err, rtol=1e-15)
    np.testing.assert_allclose(_gate_output(gate, t_on - 0.5 * T, q_ref, q),
                               [0.0, err[1], 0.0], atol=1e-15)


def test_integrator_enable_breaks():
    move = PointToPoint([0.0, 1.0, 0.0], [1.0, 1.0, -0.5], 10.0, 10.0, t_start=0.2003)
    breaks, values = integrator_enable(move, T)
    # samples t_k = k T: enabled up to t_start, disabled for t_start < t_k < t_end
    k_off = math.floor(0.2003 / T) + 1
    k_on = math.ceil(move.t_end / T)
    np.testing.assert_allclose(breaks, [0.0, k_off * T, k_on * T], atol=1e-12)
    np.testing.assert_array_equal(values, [[1, 1, 1], [0, 1, 0], [1, 1, 1]])


def test_integrator_enable_of_a_zero_move_is_always_on():
    move = PointToPoint([0.5, 0.5, 0.5], [0.5, 0.5, 0.5], 1.0, 1.0)
    breaks, values = integrator_enable(move, T)
    np.testing.assert_array_equal(breaks, [0.0])
    np.testing.assert_array_equal(values, [[1.0, 1.0, 1.0]])
    gate = make_integrator_gate(move, T)
    np.testing.assert_allclose(_gate_output(gate, 3.0, np.ones(3), np.zeros(3)), np.ones(3))


def test_integrator_gate_on_grid_move_enables_at_the_end_sample():
    move = PointToPoint([0.0, 0.0, 0.0], [1.0, 0.0, -0.5], 10.0, 10.0, t_start=0.2,
                        time_grid=T)
    k_end = round(move.t_end / T)
    assert move.t_end == pytest.approx(k_end * T, abs=1e-12)  # the move ends on the grid
    breaks, values = integrator_enable(move, T)
    # the commanded velocity is zero from t_end = k_end T on: enabled at that sample
    assert breaks[-1] == pytest.approx(k_end * T, abs=1e-12)


class _RestRoundOff:
    """``move`` with a velocity round-off ``eps`` [rad/s] on every joint at rest (as a
    profile computed on another grid carries), exact while it moves."""

    def __init__(self, move, eps):
        self.move, self.eps = move, eps
        self.duration, self.t_start, self.t_end = move.duration, move.t_start, move.t_end

    def evaluate(self, t):
        q, qd, qdd = self.move.evaluate(t)
        return q, np.where(qd == 0.0, self.eps, qd), qdd


def test_integrator_enable_zero_is_relative_to_the_peak_speed():
    """"Zero" is |qd| <= 1e-12 of the profile's peak speed (here 4.47 rad/s on the shoulder,
    sqrt(a d) of a 2 rad triangle at 10 rad/s^2): a rest velocity of 1e-12 rad/s (within
    4.47e-12) still enables the integrator, as for the exact profile; 1e-11 rad/s does not."""
    move = PointToPoint([0.0, 1.0, 0.0], [2.0, 1.0, -0.5], 10.0, 10.0, t_start=0.2003)
    k_off = math.floor(0.2003 / T) + 1
    k_on = math.ceil(move.t_end / T)
    breaks, values = integrator_enable(_RestRoundOff(move, 1e-12), T)
    np.testing.assert_allclose(breaks, [0.0, k_off * T, k_on * T], atol=1e-12)
    np.testing.assert_array_equal(values, [[1, 1, 1], [0, 1, 0], [1, 1, 1]])
    breaks, values = integrator_enable(_RestRoundOff(move, 1e-11), T)
    np.testing.assert_array_equal(breaks, [0.0])
    np.testing.assert_array_equal(values, [[0, 0, 0]])


def test_integrator_enable_of_a_late_move_and_an_explicit_horizon():
    """The default horizon covers a move that starts late (t_start 2 s after a 0.5 s move
    would end at t = 0): enabled, disabled from t_start, enabled again from t_end. An
    explicit t_end is the horizon: up to t_end the last switch is included, before it not."""
    move = PointToPoint([0.0, 0.0, 0.0], [0.5, 0.0, 0.0], 10.0, 10.0, t_start=2.0,
                        time_grid=T)
    k_end = round(move.t_end / T)
    breaks, values = integrator_enable(move, T)
    np.testing.assert_allclose(breaks, [0.0, 2.0 + T, k_end * T], atol=1e-12)
    np.testing.assert_array_equal(values[:, 0], [1, 0, 1])
    at_end, _ = integrator_enable(move, T, t_end=k_end * T)
    assert at_end[-1] == pytest.approx(k_end * T, abs=1e-12)
    before, vals = integrator_enable(move, T, t_end=2.2)
    assert before[-1] == pytest.approx(2.0 + T) and vals[-1, 0] == 0.0


def test_pd_blocks_and_their_inner_blocks_are_named():
    """Names of the boxes and inner blocks (Graphviz pictures, GetSubsystemByName); a small
    positive ki (0.5) still adds the integrator."""
    move = PointToPoint([0.0] * 3, [1.0, 0.0, 0.0], 1.0, 1.0)
    gate = make_integrator_gate(move, T)
    assert gate.get_name() == "integrator_gate"
    assert {s.get_name() for s in gate.GetSystems()} == {"gate", "inputs"}
    gains = REPORT_GAINS["pd_lowpass"].replace(ki=(0.5, 0.0, 0.0), lowpass_on="feedback")
    pd = make_pd(gains, T)
    assert pd.get_name() == "pd" and pd.HasInputPort("error_gated")
    assert {s.get_name() for s in pd.GetSystems()} == {
        "inputs", "pd_law", "static_integrator", "pd_plus_integral", "feedback_lowpass",
        "feedforward", "command"}
    lp = pd.GetSubsystemByName("feedback_lowpass")
    assert (lp.get_input_port(0).get_name(), lp.get_output_port(0).get_name()) == (
        "u_raw", "u_filtered")
    dec = make_decentralized_pd(DECENTRALIZED_GAINS, T)
    assert dec.get_name() == "pd"
    assert {s.get_name() for s in dec.GetSystems()} == {"inputs", "pd_law", "output_lowpass"}
    assert dec.GetSubsystemByName("output_lowpass").get_output_port(0).get_name() == \
        "tau_filtered"


# ------------------------------------------------------------------ decentralised PD (App. J)
def test_decentralized_pd_law(rng):
    gains = DecentralizedGains(kp=(700.0, 220.0, 180.0), kd=(20.0, 7.0, 5.0), lowpass_hz=None)
    pd = make_decentralized_pd(gains, T)
    assert pd.get_output_port(0).get_name() == "tau"
    s = _signals(rng)
    tau = _run(pd, {p: (lambda k, v=v: v) for p, v in s.items()}, 1)[0]
    expect = (np.array([700.0, 220.0, 180.0]) * (s["q_ref"] - s["q"])
              + np.array([20.0, 7.0, 5.0]) * (s["qd_ref"] - s["qd"]))
    np.testing.assert_allclose(tau, expect, rtol=1e-12)  # qdd_ref has no effect


def test_decentralized_pd_with_table_j1_lowpass():
    pd = make_decentralized_pd(DECENTRALIZED_GAINS, T)
    n = 100
    e = np.array([1e-3, 1e-3, 1e-3])
    inputs = {"q_ref": lambda k: e, "qd_ref": lambda k: np.zeros(3),
              "qdd_ref": lambda k: np.full(3, 100.0), "q": lambda k: np.zeros(3),
              "qd": lambda k: np.zeros(3)}
    tau = _run(pd, inputs, n)
    kp = np.array([0.15, 0.1, 0.1]) * 4e6 / (2 * math.pi) / np.array([131.0, 283.0, 356.0])
    b, a = _tustin_hand(120.0, 0.7, T)
    y = scipy.signal.lfilter(b, a, np.ones(n))
    np.testing.assert_allclose(tau, np.outer(y, kp * e), rtol=1e-9)


@pytest.mark.parametrize("period", [0.0, -1.0, math.nan])
def test_bad_period(period):
    move = PointToPoint([0.0] * 3, [1.0, 0.0, 0.0], 1.0, 1.0)
    for make in (lambda: make_pd(REPORT_GAINS["pd"], period),
                 lambda: make_decentralized_pd(DECENTRALIZED_GAINS, period),
                 lambda: make_integrator_gate(move, period),
                 lambda: integrator_enable(move, period)):
        with pytest.raises(ValueError, match="period"):
            make()


def test_pd_blocks_convert_to_autodiff():
    move = PointToPoint([0.0] * 3, [1.0, 0.0, 0.0], 1.0, 1.0)
    for sys in (make_pd(REPORT_GAINS["pd"], T), make_pd(FINAL_GAINS, T),
                make_integrator_gate(move, T), make_decentralized_pd(DECENTRALIZED_GAINS, T)):
        assert sys.ToAutoDiffXdMaybe() is not None
