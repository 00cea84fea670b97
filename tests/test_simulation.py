"""Closed-loop properties of simulated runs (not snapshots): eq. 3.6, gains, safety stops."""

import math
import warnings

import numpy as np
import pytest

from scara_drake import build_closed_loop, dynamics, simulate
from scara_drake.gains import OuterLoopGains
from scara_drake.trajectory import PointToPoint

IDEAL = dict(flexible=False, quantize=False, dac=False, delay_s=0.0)
COUNT = 2 * math.pi / 4e6


@pytest.fixture(scope="module")
def move():
    return PointToPoint([0.3, 2.0, -1.0], [1.3, 2.8, -0.2], 3.0, 15.0, time_grid=1e-3)


def test_perfect_model_observer_loop_tracks_exactly():
    """A shoulder move with the arm extended (M constant, h = 0 along it: sin q2 =
    sin(q2 + q3) = 0), perfect model, ideal hardware and a
    servo-grid profile: the digital observer is exact at the samples and the held computed
    torque decouples exactly, so the error is round-off."""
    m = PointToPoint([0.3, math.pi, math.pi], [2.3, math.pi, math.pi], 3.0, 15.0,
                     time_grid=1e-3)
    r = simulate(build_closed_loop(outer_loop="observer_corrector", motion=m, **IDEAL), 1.2)
    assert r.status.completed
    assert np.max(np.abs(r.error)) < 1e-10
    # with the exact (off-grid) time-optimal profile the sampled feed-forward is off by up
    # to one sample at each acceleration switch: a visible error
    m2 = PointToPoint([0.3, math.pi, math.pi], [2.3, math.pi, math.pi], 3.0, 15.0)
    r2 = simulate(build_closed_loop(outer_loop="observer_corrector", motion=m2, **IDEAL), 1.2)
    assert np.max(np.abs(r2.error)) > 1e-6


def test_error_shrinks_with_higher_gains(move):
    errs = []
    for scale in (1.0, 2.0, 4.0):
        g = OuterLoopGains(wd_hz=tuple(scale * np.array([3.2, 1.3, 4.0])))
        r = simulate(build_closed_loop(outer_loop="pd", motion=move, gains=g, **IDEAL), 1.0)
        assert r.status.completed
        errs.append(np.max(np.abs(r.error), axis=0))
    errs = np.array(errs)
    assert np.all(np.diff(errs, axis=0) < 0), errs
    # a PD with backward-difference velocity: error roughly ~ 1/wd (not 1/wd^2)
    assert np.all(errs[0] / errs[2] > 2.0)


def test_error_dynamics_match_eq_3_6_for_a_constant_disturbance(nominal):
    """e'' + kd e' + kp e = -M^-1 tau_v (eq. 3.6 with e = q_ref - q) from rest."""
    q0 = np.array([0.4, 1.7, -0.6])
    hold = PointToPoint(q0, q0, 1.0, 1.0)
    wd = np.array([8.0, 6.0, 10.0])
    g = OuterLoopGains(wd_hz=tuple(wd))
    d = np.array([2.0, -1.0, 0.3])
    r = simulate(build_closed_loop(outer_loop="pd", motion=hold, gains=g, **IDEAL), 1.5,
                 disturbance_torque=d)
    # the decoupler and the plant both use M at the displaced configuration
    acc = np.linalg.solve(dynamics.mass_matrix(r.q_true[-1], nominal.bps()), d)
    w = 2 * math.pi * wd
    e_ss = -acc / w**2
    np.testing.assert_allclose(r.error[-1], e_ss, rtol=2e-3)
    # critically damped transient e(t) = e_ss (1 - (1 + w t) e^{-w t}); the sampled loop
    # (1 ms, backward-difference derivative) follows it to a few per cent of e_ss
    t = r.t[:, None]
    e_cont = e_ss * (1 - (1 + w * t) * np.exp(-w * t))
    assert np.max(np.abs(r.error - e_cont) / np.abs(e_ss)) < 0.06


def test_static_integrator_removes_the_steady_error(nominal):
    q0 = np.array([0.4, 1.7, -0.6])
    hold = PointToPoint(q0, q0, 1.0, 1.0)
    d = np.array([1.0, 0.5, 0.2])
    base = OuterLoopGains(wd_hz=(8.0, 6.0, 10.0))
    with_i = base.replace(ki=(20000.0, 10000.0, 30000.0))
    r0 = simulate(build_closed_loop(outer_loop="pd", motion=hold, gains=base, **IDEAL), 3.0,
                  disturbance_torque=d)
    r1 = simulate(build_closed_loop(outer_loop="pd", motion=hold, gains=with_i, **IDEAL), 3.0,
                  disturbance_torque=d)
    assert np.all(np.abs(r0.error[-1]) > 1e-4)
    assert np.all(np.abs(r1.error[-1]) < 1e-3 * np.abs(r0.error[-1]))


def test_unstable_gains_trigger_the_safety_stop(move):
    g = OuterLoopGains(wd_hz=(60.0, 60.0, 60.0))
    cl = build_closed_loop(outer_loop="pd", motion=move, gains=g)
    r = simulate(cl, 2.0)
    assert not r.status.completed
    assert r.status.reason == "error_bound"
    assert r.status.joint in ("shoulder", "elbow", "wrist")
    assert r.status.time < 2.0
    assert r.t[-1] == pytest.approx(r.status.time)
    j = ("shoulder", "elbow", "wrist").index(r.status.joint)
    assert abs(r.error[-1, j]) > cl.options.error_bound_rad
    assert np.all(np.abs(r.error[:-1]) <= cl.options.error_bound_rad)
    assert "brakes" in str(r.status)


def test_joint_stopper_ends_the_run():
    """A push on the wrist parked 1 deg from its stopper, under a soft, underdamped PD."""
    limit = math.radians(320)
    q0 = [0.0, 1.0, limit - math.radians(1.0)]
    hold = PointToPoint(q0, q0, 1.0, 1.0)
    g = OuterLoopGains(wd_hz=(5.0, 5.0, 3.0), zeta=(1.0, 1.0, 0.05))
    cl = build_closed_loop(outer_loop="pd", motion=hold, gains=g, error_bound_rad=1.0,
                           **IDEAL)
    r = simulate(cl, 2.0, disturbance_torque=[0.0, 0.0, 0.5])
    assert r.status.reason == "joint_limit"
    assert r.status.joint == "wrist"
    assert abs(r.q_true[-1, 2]) >= limit


def test_encoder_quantisation_in_the_loop(move):
    r = simulate(build_closed_loop(outer_loop="pd", motion=move), 0.5)
    counts = r.q / COUNT
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
    np.testing.assert_allclose(r.q_counts, np.round(r.q_counts), atol=1e-6)
    assert np.max(np.abs(r.q - r.q_true)) < 5e-3  # flexible deflection + half a count


def test_metrics_follow_the_report_definitions(move):
    r = simulate(build_closed_loop(outer_loop="observer_corrector", motion=move), 1.6)
    m = r.metrics()
    t_stop = move.t_end
    thr = 8e-5                  # section 6.4: 'until the error is smaller than 8e-5 rad'
    for j, name in enumerate(("shoulder", "elbow", "wrist")):
        e = r.error[:, j]
        assert m[name]["max_error_rad"] == pytest.approx(np.max(np.abs(e)))
        assert m[name]["max_error_counts"] == pytest.approx(np.max(np.abs(e)) / COUNT)
        assert m[name]["rms_error_rad"] == pytest.approx(np.sqrt(np.mean(e**2)))
        # settled: inside the band from t_stop + settling on, outside just before
        st = m[name]["settling_time_s"]
        assert st is not None
        assert np.all(np.abs(e[r.t >= t_stop + st - 1e-12]) < thr)
        if st > 0:
            k = np.searchsorted(r.t, t_stop + st - 1e-12) - 1
            assert abs(e[k]) >= thr
        assert m[name]["peak_torque_Nm"] == pytest.approx(np.max(np.abs(r.tau[:, j])))
        assert m[name]["dac_saturated"] is False


def test_dac_saturation_is_reported():
    m = PointToPoint([0, 1.0, 0], [0, 1.0, 1.0], 100.0, 8000.0)
    r = simulate(build_closed_loop(outer_loop="pd", motion=m, error_bound_rad=1.0), 0.2)
    assert r.metrics()["wrist"]["dac_saturated"] is True
    assert np.max(r.dac_counts[:, 2]) == 32767 or np.min(r.dac_counts[:, 2]) == -32768


def test_runs_are_deterministic(move):
    cl = build_closed_loop(outer_loop="observer_corrector", motion=move, fused=True)
    a, b = simulate(cl, 0.5), simulate(cl, 0.5)
    np.testing.assert_array_equal(a.q, b.q)
    assert a.real_time_factor > 0


def test_simulate_bad_input(move):
    cl = build_closed_loop(outer_loop="pd", motion=move)
    with pytest.raises(ValueError, match="duration"):
        simulate(cl, -1.0)
    with pytest.raises(ValueError, match="integrator"):
        simulate(cl, 0.1, integrator="euler")
    with pytest.raises(ValueError, match="disturbance_torque"):
        simulate(cl, 0.1, disturbance_torque=[1.0, 2.0])
    with pytest.raises(ValueError, match="log=False"):
        simulate(build_closed_loop(outer_loop="pd", motion=move, log=False), 0.1)
    with pytest.raises(AttributeError, match="no signal"):
        _ = simulate(cl, 0.05).qd_observed


def test_one_event_delay_model_equals_the_literal_two_event_loop():
    """The loop reads the encoders Tc before each actuation instant (one event per period,
    rigid angles back-extrapolated by Tc). Against the literal timing -- sample at nT, the
    torque latched by a second hold Tc later, flexible modes integrated continuously -- the
    sampled error sequences agree to far below one encoder count."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import (
        Adder,
        Demultiplexer,
        LinearSystem,
        LogVectorOutput,
        Multiplexer,
    )

    from scara_drake import add_scara, constants
    from scara_drake.diagrams import wire_outer_loop
    from scara_drake.gains import REPORT_GAINS
    from scara_drake.systems import hardware
    from scara_drake.systems.decoupler import make_decoupler
    from scara_drake.systems.flexible import default_flexible_model
    from scara_drake.systems.planner import make_planner
    from scara_drake.systems.velocity import initialize_differentiator, initialize_observer

    T, tc = 1e-3, constants.COMPUTATION_DELAY_S
    m = PointToPoint([0.0, 0.5, 0.0], [1.0, 1.5, 1.0], 8.0, 40.0, time_grid=T)
    fast = simulate(build_closed_loop(outer_loop="observer_corrector", motion=m,
                                      quantize=False, dac=False), 0.5,
                    integrator="runge_kutta3", accuracy=1e-10)

    b = DiagramBuilder()
    plant, _ = add_scara(b, vertical="clamped")
    split = b.AddSystem(Demultiplexer([3, 3]))
    b.Connect(plant.get_state_output_port(), split.get_input_port(0))
    planner = b.AddSystem(make_planner(m))
    zoh = b.AddSystem(hardware.make_zoh(T))
    latch = b.AddSystem(hardware.make_latched_delay(tc, T))
    b.Connect(zoh.get_output_port(), latch.get_input_port())
    b.Connect(latch.get_output_port(), plant.get_actuation_input_port())
    lin = default_flexible_model().linear_model()
    flex = b.AddSystem(LinearSystem(lin.A, lin.B, lin.C, lin.D))      # continuous
    b.Connect(latch.get_output_port(), flex.get_input_port(0))
    link = b.AddSystem(Adder(2, 3))
    b.Connect(split.get_output_port(0), link.get_input_port(0))
    b.Connect(flex.get_output_port(0), link.get_input_port(1))
    refs = [planner.GetOutputPort(n) for n in ("q_ref", "qd_ref", "qdd_ref")]
    ports = wire_outer_loop(b, outer_loop="observer_corrector",
                            gains=REPORT_GAINS["observer_corrector"], period=T,
                            q_meas=link.get_output_port(0), q_ref=refs[0], qd_ref=refs[1],
                            qdd_ref=refs[2])
    dec = b.AddSystem(make_decoupler())
    b.Connect(ports.q_fb, dec.GetInputPort("q"))
    b.Connect(ports.qd_fb, dec.GetInputPort("qd"))
    b.Connect(ports.command, dec.GetInputPort("u"))
    b.Connect(dec.GetOutputPort("tau"), zoh.get_input_port())
    mux = b.AddSystem(Multiplexer([3, 3]))
    b.Connect(refs[0], mux.get_input_port(0))
    b.Connect(link.get_output_port(0), mux.get_input_port(1))
    logger = LogVectorOutput(mux.get_output_port(0), b, T)
    d = b.Build()
    ctx = d.CreateDefaultContext()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(ctx), m.q_start)
    initialize_differentiator(d.GetSubsystemByName("differentiator"), ctx, m.q_start)
    initialize_observer(d.GetSubsystemByName("observer"), ctx, m.q_start)
    sim = Simulator(d, ctx)
    sim.get_mutable_integrator().set_target_accuracy(1e-10)
    sim.AdvanceTo(0.5)
    data = logger.FindLog(ctx).data()
    literal = (data[:3] - data[3:]).T
    n = min(literal.shape[0], fast.error.shape[0])
    assert np.max(np.abs(fast.error[:n])) > 1e-3          # a real tracking error to compare
    np.testing.assert_allclose(fast.error[:n], literal[:n], rtol=0, atol=2e-8)


def test_settling_time_on_hand_made_sequences():
    from scara_drake.simulation import settling_time

    t = np.arange(0.0, 1.0, 0.001)
    thr = 1.0
    e = np.where(t < 0.3, 5.0, 0.5)                       # enters the band at 0.3 s for good
    assert settling_time(t, e, 0.2, thr) == pytest.approx(0.1)
    e2 = e.copy()
    e2[(t >= 0.5) & (t < 0.52)] = 2.0                     # leaves again 0.50-0.519 s
    assert settling_time(t, e2, 0.2, thr) == pytest.approx(0.32)
    assert settling_time(t, np.full_like(t, 0.1), 0.2, thr) == 0.0
    assert settling_time(t, np.full_like(t, 3.0), 0.2, thr) is None   # never settles
    assert settling_time(t, e, 2.0, thr) is None                      # record too short


def test_metrics_of_a_stopped_or_undigitised_run(move):
    g = OuterLoopGains(wd_hz=(60.0, 60.0, 60.0))
    r = simulate(build_closed_loop(outer_loop="pd", motion=move, gains=g), 2.0)
    assert not r.status.completed
    assert all(m["settling_time_s"] is None for m in r.metrics().values())
    r2 = simulate(build_closed_loop(outer_loop="pd", motion=move, **IDEAL), 0.2)
    assert all(m["dac_saturated"] is None for m in r2.metrics().values())


@pytest.mark.parametrize("kwargs, match", [
    (dict(quantize="no"), "quantize"),
    (dict(flexible="yes"), "flexible"),
    (dict(sample_rate_hz="1000"), "sample_rate_hz"),
    (dict(error_bound_rad="a"), "error_bound_rad"),
    (dict(vertical="controlled", vertical_position_m=5.0), "vertical_position_m"),
    (dict(vertical_gains=(-1.0, 1.0)), "vertical_gains"),
])
def test_bad_options_are_named(move, kwargs, match):
    with pytest.raises(ValueError, match=match):
        build_closed_loop(outer_loop="pd", motion=move, **kwargs)


def test_motion_must_start_at_rest():
    m = PointToPoint([0, 1, 0], [1, 2, 1], 2.0, 5.0, t_start=-0.2)
    with pytest.raises(ValueError, match="start at rest"):
        build_closed_loop(outer_loop="pd", motion=m)


def test_simulate_rejects_bad_accuracy(move):
    cl = build_closed_loop(outer_loop="pd", motion=move)
    for bad in (-1.0, 0.0, float("nan"), "tight"):
        with pytest.raises(ValueError, match="accuracy"):
            simulate(cl, 0.01, integrator="runge_kutta3", accuracy=bad)


def test_settling_time_runs_from_the_last_stop_of_a_move_sequence():
    """Three moves with dwells (Table 6.4's settling time starts when the commanded velocity
    becomes zero for the last time): every joint's settling_time_s is settling_time() from
    the LAST stop, which is the sum of the three triangular profiles (2 sqrt(d / a_max),
    d the largest joint distance; v_max is not reached) and the two dwells."""
    from scara_drake.simulation import settling_time
    from scara_drake.trajectory import MoveSequence

    wp = np.array([[0.2, 1.0, -0.5], [0.5, 1.3, -0.2], [0.3, 1.1, -0.4], [0.45, 1.25, -0.25]])
    a_max, dwell = 20.0, 0.15
    seq = MoveSequence.through(wp, 4.0, a_max, dwell=dwell)
    d = np.max(np.abs(np.diff(wp, axis=0)), axis=1)
    stops = np.cumsum(2 * np.sqrt(d / a_max)) + dwell * np.arange(3)
    np.testing.assert_allclose(seq.commanded_velocity_zero_time(), stops, rtol=0, atol=1e-9)
    r = simulate(build_closed_loop(outer_loop="observer_corrector", motion=seq, fused=True),
                 stops[-1] + 0.6)
    assert r.status.completed
    m = r.metrics()
    thr = 8e-5                                         # Table 6.4's band (section 6.4)
    for j, name in enumerate(("shoulder", "elbow", "wrist")):
        e = r.error[:, j]
        st = m[name]["settling_time_s"]
        assert st is not None
        assert st == settling_time(r.t, e, stops[-1], thr)
        # the error left the band during the later moves, so an earlier stop would differ
        assert np.max(np.abs(e[(r.t > stops[0]) & (r.t < stops[-1])])) > thr


# ------------------------------------------------------------------ metrics and stops by hand
Q_LIMIT = math.radians(320)


def _fake_loop(motion, *, dac=True, q_limit=Q_LIMIT, error_bound=0.1):
    from types import SimpleNamespace

    return SimpleNamespace(
        motion=motion, plant_params=SimpleNamespace(q_limit=q_limit),
        options=SimpleNamespace(encoder_counts_per_rev=4e6, dac=dac,
                                error_bound_rad=error_bound, vertical="clamped"))


def _hand_result(t, e, *, status=None, counts=None, motion=None, dac=True):
    from types import SimpleNamespace

    from scara_drake.simulation import SimulationResult, SimulationStatus

    n = len(t)
    e = np.asarray(e, dtype=float).reshape(n, 3)
    sig = {"q_ref": e.copy(), "q": np.zeros((n, 3)),
           "tau": np.tile([1.0, -3.0, 2.0], (n, 1)) * np.arange(n)[:, None] if n else
           np.zeros((0, 3))}
    if counts is not None:
        sig["dac_counts"] = np.asarray(counts, dtype=float).reshape(n, 3)
    motion = SimpleNamespace(duration=0.5) if motion is None else motion
    return SimulationResult(t=np.asarray(t, dtype=float), signals=sig,
                            status=status or SimulationStatus(True),
                            closed_loop=_fake_loop(motion, dac=dac))


def test_metrics_by_hand_without_stop_times():
    """A motion without commanded_velocity_zero_time settles from its duration; the DAC's
    limits count when reached exactly; metrics are cached."""
    t = np.arange(0.0, 1.0, 0.1)
    e = np.zeros((10, 3))
    e[:7, 0] = 1e-3                            # shoulder outside 50 counts until 0.6 s
    e[:, 1] = 2e-5                             # elbow inside the band throughout
    e[3, 2] = -4e-3                            # wrist: one spike before the end of motion
    counts = np.zeros((10, 3))
    counts[4, 0] = 32767                       # DAC_MAX_COUNTS exactly
    counts[5, 2] = -32768                      # DAC_MIN_COUNTS exactly
    r = _hand_result(t, e, counts=counts)
    m = r.metrics()
    assert m is r.metrics()
    assert m["shoulder"]["settling_time_s"] == pytest.approx(0.7 - 0.5)
    assert m["elbow"]["settling_time_s"] == 0.0 and m["wrist"]["settling_time_s"] == 0.0
    assert m["wrist"]["max_error_rad"] == pytest.approx(4e-3)
    assert m["wrist"]["max_error_counts"] == pytest.approx(4e-3 * 4e6 / (2 * math.pi))
    assert m["shoulder"]["rms_error_rad"] == pytest.approx(1e-3 * math.sqrt(0.7))
    assert m["elbow"]["peak_torque_Nm"] == pytest.approx(3.0 * 9)
    assert [m[j]["dac_saturated"] for j in ("shoulder", "elbow", "wrist")] == \
        [True, False, True]


def test_metrics_settle_from_the_end_of_a_user_motion_that_starts_late():
    """A trajectory object of the planner protocol without commanded_velocity_zero_time
    that starts at t_start = 0.3 s and lasts 0.5 s stops commanding at 0.8 s (section 6.3:
    the settling time runs from there), not at its duration 0.5 s, whether it says so by
    t_end or only by t_start."""
    from types import SimpleNamespace

    t = np.arange(0.0, 1.2, 0.1)
    e = np.zeros((t.size, 3))
    e[:10, 0] = 1e-3            # shoulder outside 50 counts (7.9e-5 rad) until t = 0.9 s
    e[:6, 1] = 1e-3             # elbow inside from t = 0.6 s, before the end of the motion
    for motion in (SimpleNamespace(duration=0.5, t_start=0.3, t_end=0.8),
                   SimpleNamespace(duration=0.5, t_start=0.3)):
        m = _hand_result(t, e, motion=motion).metrics()
        assert m["shoulder"]["settling_time_s"] == pytest.approx(1.0 - 0.8)
        assert m["elbow"]["settling_time_s"] == 0.0      # inside for good from the stop
        assert m["wrist"]["settling_time_s"] == 0.0


def test_metrics_of_an_empty_or_stopped_record():
    from scara_drake.simulation import SimulationStatus

    empty = _hand_result(np.zeros(0), np.zeros((0, 3)), counts=np.zeros((0, 3))).metrics()
    for v in empty.values():
        assert (v["max_error_rad"], v["max_error_counts"], v["rms_error_rad"],
                v["peak_torque_Nm"]) == (0.0, 0.0, 0.0, 0.0)
    stopped = SimulationStatus(False, "error_bound", "elbow", 0.3, "stopped")
    m = _hand_result(np.arange(0.0, 1.0, 0.1), np.zeros((10, 3)), status=stopped).metrics()
    assert all(v["settling_time_s"] is None for v in m.values())     # even if inside


def test_status_text_and_missing_signals():
    from scara_drake.simulation import SimulationResult, SimulationStatus

    assert str(SimulationStatus(True)) == "completed"
    assert str(SimulationStatus(False, "diverged", None, 1.0, "boom")) == "diverged: boom"
    bare = SimulationResult.__new__(SimulationResult)          # e.g. while unpickling
    with pytest.raises(AttributeError, match="^SimulationResult has no signal 'q'"):
        _ = bare.q


def test_settling_time_edges():
    from scara_drake.simulation import settling_time

    thr = 1.0
    assert settling_time([0.5], [0.1], 0.5, thr) == 0.0               # one sample, at the stop
    assert settling_time([0.0, 1.0], [0.1, 0.1], 0.5, thr) == 0.0     # two samples
    t = np.arange(0.0, 1.0001, 0.1)
    e = np.full(t.size, 0.1)
    assert settling_time(t, e, 1.0, thr) == 0.0                        # record ends at t_stop
    e_stop = e.copy()
    e_stop[5] = 2.0                                                    # outside AT t_stop = 0.5
    assert settling_time(t, e_stop, t[5], thr) == pytest.approx(0.1)
    e_before = e.copy()
    e_before[2] = 2.0                                                  # outside before the stop
    assert settling_time(t, e_before, t[5], thr) == 0.0
    e_edge = e.copy()
    e_edge[7] = thr                                                    # |e| = threshold: outside
    assert settling_time(t, e_edge, t[5], thr) == pytest.approx(t[8] - t[5])
    # a band that is no band or a stop that is no instant: refused, not None / 0.0
    for bad in (-1.0, 0.0, float("nan")):
        with pytest.raises(ValueError, match=f"threshold must be a positive band.*{bad!r}"):
            settling_time(t, e, 0.5, bad)
    with pytest.raises(ValueError, match="t_stop must be a finite time.*nan"):
        settling_time(t, e, float("nan"), thr)


def test_safety_checks_at_their_exact_limits():
    """A joint exactly at its stopper stops the run; an error exactly at the bound does not
    (the bound is exceeded only beyond it); a non-finite state is a divergence with time."""
    from scara_drake.simulation import SimulationStatus, _check

    cl = _fake_loop(None, q_limit=2.0, error_bound=0.1)
    t = np.array([0.0, 0.001, 0.002])
    zeros = np.zeros((3, 3))

    def sig(q_true=zeros, q_ref=zeros):
        return {"q_true": q_true, "q_ref": q_ref, "q": zeros}

    at_stop = zeros.copy()
    at_stop[1, 2] = -2.0
    s = _check(cl, t, sig(q_true=at_stop), 0)
    assert (s.completed, s.reason, s.joint, s.time) == (False, "joint_limit", "wrist", 0.001)
    assert s.message == "wrist reached its stopper (-114.6 deg, limit +/-115 deg) at t = 0.0010 s"
    at_bound = zeros.copy()
    at_bound[:, 0] = 0.1
    assert _check(cl, t, sig(q_ref=at_bound), 0) is None
    at_bound[2, 0] = 0.1000001
    assert _check(cl, t, sig(q_ref=at_bound), 0).reason == "error_bound"
    q_ref, q = zeros.copy(), zeros.copy()
    q_ref[2, 1], q[2, 1] = 0.3, 0.1999
    s = _check(cl, t, {"q_true": zeros, "q_ref": q_ref, "q": q}, 0)
    assert (s.completed, s.reason, s.joint) == (False, "error_bound", "elbow")
    assert s.message == ("elbow tracking error +0.1001 rad exceeded the bound 0.1 rad at "
                         "t = 0.0020 s; brakes clamped")
    nan = zeros.copy()
    nan[2, 1] = np.nan
    # the joint whose state turned non-finite (the elbow, at sample 2) is named
    assert _check(cl, t, sig(q_true=nan), 0) == SimulationStatus(
        False, "diverged", "elbow", 0.002,
        "the loop diverged: elbow ran away; the state became non-finite at t = 0.0020 s")
    assert _check(cl, t, sig(q_true=nan), 3) is None                  # only samples [start:]


def test_metrics_start_at_the_last_stop_time_not_the_duration():
    from types import SimpleNamespace

    motion = SimpleNamespace(duration=0.5, commanded_velocity_zero_time=lambda: np.array([0.3]))
    t = np.arange(0.0, 1.0, 0.1)
    e = np.zeros((10, 3))
    e[:5, 0] = 1e-3                                   # outside until 0.4 s
    m = _hand_result(t, e, motion=motion).metrics()
    assert m["shoulder"]["settling_time_s"] == pytest.approx(0.5 - 0.3)


def test_derived_signals_by_hand():
    """tau = counts / Ktau2dac of the amplifier (the controller's when not given); encoder
    counts = round(q 4e6 / 2 pi)."""
    from types import SimpleNamespace

    from scara_drake.simulation import _derived_signals

    counts = np.array([[131.0, -283.0, 712.0]])
    q = np.array([[1e-3, -2.0, 0.5]])
    for amp, k in ((None, [131.0, 283.0, 356.0]), ((262.0, 283.0, 178.0), [262.0, 283.0, 178.0])):
        opts = SimpleNamespace(ktau2dac_amplifier=amp, ktau2dac_controller=(131.0, 283.0, 356.0),
                               quantize=True, encoder_counts_per_rev=4e6)
        out = _derived_signals(SimpleNamespace(options=opts), {"dac_counts": counts, "q": q})
        np.testing.assert_allclose(out["tau"], counts / np.array(k), rtol=1e-15)
        np.testing.assert_array_equal(out["q_counts"], np.round(q * 4e6 / (2 * math.pi)))


# ------------------------------------------------------------------ divergence, Drake failures
def test_drake_failure_messages():
    """Drake's failed assertion (SystemExit "Failure at ...") and an integrator's
    RuntimeError become one line (the condition when there is one, else the message with
    its whitespace collapsed, at most 200 characters); anything else is not Drake's."""
    from scara_drake.simulation import _drake_failure

    cond = SystemExit("Failure at multibody/plant/multibody_plant.cc:3000 in CalcX(): "
                      "condition 'AllFinite(q_v)' failed.")
    assert _drake_failure(cond) == "Drake: AllFinite(q_v) failed"
    plain = SystemExit("Failure at a.cc:1 in f():\n   the   step\tfailed")
    assert _drake_failure(plain) == "Drake: Failure at a.cc:1 in f(): the step failed"
    long = "Failure at " + "x" * 300
    assert _drake_failure(SystemExit(long)) == "Drake: " + long[:200]
    step = RuntimeError("Error control wants to select step smaller than minimum allowed")
    assert _drake_failure(step) == ("Drake: Error control wants to select step smaller than "
                                    "minimum allowed")
    for other in (SystemExit(0), SystemExit("failure at a.cc"), SystemExit(None),
                  ValueError("Failure at a.cc"), KeyboardInterrupt()):
        assert _drake_failure(other) is None


def test_divergence_names_the_joint_that_left_the_safe_range_first():
    """_check hands a chunk with a non-finite sample (or a Drake failure) to _diverged: the
    status time is the first non-finite sample (or Drake's time); the joint named is the one
    whose violation (stopper or error bound) came first -- among several at that sample the
    violating one with the largest error -- else the largest error at the end."""
    from scara_drake.simulation import SimulationStatus, _check

    cl = _fake_loop(None, q_limit=2.0, error_bound=0.1)
    t = np.array([0.0, 0.001, 0.002, 0.003, 0.004])
    z = np.zeros((5, 3))
    q_true, q_ref, q = z.copy(), z.copy(), z.copy()
    q_ref[1, 1], q[1, 1] = 0.5, 0.3                    # elbow error +0.2 rad at 1 ms
    q_true[2, 2] = -2.0                                # then the wrist at its stopper
    q[3, 0] = np.nan                                   # the measured shoulder turns NaN
    s = _check(cl, t, {"q_true": q_true, "q_ref": q_ref, "q": q}, 0)
    assert s == SimulationStatus(
        False, "diverged", "elbow", 0.003,
        "the loop diverged: elbow ran away; it left the safe range first (tracking error "
        "+0.2 rad beyond the 0.1 rad bound at t = 0.0010 s); the state became non-finite at "
        "t = 0.0030 s")
    # the stopper first, while another joint has a larger (allowed) error
    q_true2, q_ref2 = z.copy(), z.copy()
    q_true2[1, 2] = -2.0
    q_ref2[1, 0] = 0.09
    q_true2[4, 1] = np.inf
    s = _check(cl, t, {"q_true": q_true2, "q_ref": q_ref2, "q": z}, 0)
    assert (s.joint, s.time) == ("wrist", 0.004)
    assert "(stopper at -115 deg at t = 0.0010 s)" in s.message
    # Drake gave up within the chunk, every sample finite, no violation: the largest error
    q_ref3 = z.copy()
    q_ref3[-1] = [0.01, -0.05, 0.02]
    s = _check(cl, t, {"q_true": z, "q_ref": q_ref3, "q": z}, 0, (0.0042, "Drake: X failed"))
    assert s == SimulationStatus(
        False, "diverged", "elbow", 0.0042,
        "the loop diverged: elbow ran away; the simulation failed (Drake: X failed) at "
        "t = 0.0042 s")
    # ... or with no sample in the chunk at all: the shoulder is named
    empty = np.zeros((0, 3))
    s = _check(cl, t[:0], {"q_true": empty, "q_ref": empty, "q": empty}, 0, (0.5, "Drake: Y"))
    assert (s.reason, s.joint, s.time) == ("diverged", "shoulder", 0.5)


def test_simulate_defaults_and_limits():
    """Default duration: the motion's end (t_start + duration) plus 1 s; the safety checks
    (and the progress calls) come every simulated second by default; a run of exactly
    MAX_DURATION_S is allowed, a zero duration or check interval is not."""
    from scara_drake.simulation import MAX_DURATION_S

    move = PointToPoint([0, 0, 0], [0.01, 0, 0], 10.0, 10.0, t_start=0.3, time_grid=1e-3)
    cl = build_closed_loop(outer_loop="pd", motion=move, fused=True, **IDEAL)
    calls = []
    r = simulate(cl, progress=lambda d, n: calls.append((d, n)))
    end = 0.3 + move.duration + 1.0
    assert r.status.completed and r.t[-1] == pytest.approx(end, abs=cl.period)
    assert 1.0 < end < 2.0
    # (pytest >= 9.2's approx refuses nested sequences: compare as an array)
    np.testing.assert_allclose(np.array(calls), [[1.0, end], [end, end]], rtol=1e-12)
    with pytest.raises(ValueError, match=r"^duration must be a positive number of seconds, "
                                         r"got 0\.0$"):
        simulate(cl, 0.0)
    with pytest.raises(ValueError, match=r"^duration 1e\+07 s is beyond the limit of 600 s "
                       r"simulated per run \(MAX_DURATION_S: the signals are logged at the "
                       r"servo rate\)$"):
        simulate(cl, 1e7)
    for bad in (0.0, math.nan):
        with pytest.raises(ValueError, match=r"^check_interval_s must be positive, got "):
            simulate(cl, 0.1, check_interval_s=bad)
    with pytest.raises(ValueError, match=r"^this closed loop was built with log=False; "
                                         r"simulate\(\) needs its logger$"):
        simulate(build_closed_loop(outer_loop="pd", motion=move, log=False), 0.1)
    # MAX_DURATION_S itself is allowed: an unstable loop ends it within its first second
    # (the flexible modes destabilise the 60 Hz PD: its wrist swings at the DAC's limits
    # from 0.364 s, a limit cycle found at 0.864 s, before the error bound at 0.873 s)
    unstable = build_closed_loop(outer_loop="pd", motion=move, fused=True,
                                 gains=OuterLoopGains(wd_hz=(60.0, 60.0, 60.0)))
    s = simulate(unstable, MAX_DURATION_S).status
    assert s.reason == "diverged" and "swung between its limits" in s.message \
        and s.time < 1.0


def test_decoupler_model_set_for_one_run(nominal):
    """decoupler_bps sets the decoupler's model of a "bps" loop for one run: the payload
    known to the decoupler tracks better than the unaware nominal model; a loop with
    Drake's decoupler refuses it."""
    plant = nominal.with_payload(0.5, nominal.R3)
    move = PointToPoint([0.0, 1.0, 0.0], [0.4, 1.6, 0.5], 3.0, 15.0, time_grid=1e-3)
    cl = build_closed_loop(outer_loop="pd", motion=move, plant_params=plant,
                           model_params=nominal, decoupler_backend="bps", fused=True, **IDEAL)
    aware = simulate(cl, 0.3, decoupler_bps=plant)
    unaware = simulate(cl, 0.3)
    assert np.max(np.abs(unaware.error)) > 2 * np.max(np.abs(aware.error))
    with pytest.raises(ValueError, match=r"^decoupler_bps needs a loop built with "
                                         r"decoupler_backend='bps'$"):
        simulate(build_closed_loop(outer_loop="pd", motion=move, fused=True, **IDEAL), 0.1,
                 decoupler_bps=plant)


def test_default_duration_of_a_motion_without_t_end():
    """A user's motion need not have ``t_end`` (the planner protocol is evaluate,
    reference_trajectory, duration): the default run is its duration plus 1 s."""

    class Bare:                                        # everything but t_end
        def __init__(self, move):
            self._move = move

        def __getattr__(self, name):
            if name == "t_end":
                raise AttributeError(name)
            return getattr(self._move, name)

    move = PointToPoint([0, 0, 0], [0.01, 0, 0], 10.0, 10.0, time_grid=1e-3)
    bare = Bare(move)
    assert not hasattr(bare, "t_end")
    r = simulate(build_closed_loop(outer_loop="pd", motion=bare, fused=True, **IDEAL))
    assert r.status.completed
    assert r.t[-1] == pytest.approx(move.duration + 1.0, abs=1e-3)


def test_accuracy_must_lie_below_one_and_references_are_recorded(move):
    """accuracy is a fraction in (0, 1): 1 and 1.5 are refused; the recorded velocity and
    acceleration references are the derivatives of the recorded position reference."""
    cl = build_closed_loop(outer_loop="pd", motion=move, fused=True, **IDEAL)
    for bad in (1.0, 1.5):
        with pytest.raises(ValueError, match=r"^accuracy must be a number in \(0, 1\)"):
            simulate(cl, 0.01, integrator="runge_kutta3", accuracy=bad)
    r = simulate(cl, 0.3)
    dt = np.diff(r.t)
    np.testing.assert_allclose(np.diff(r.q_ref, axis=0) / dt[:, None],
                               0.5 * (r.qd_ref[1:] + r.qd_ref[:-1]), rtol=0, atol=1e-3)
    dqd = np.diff(r.qd_ref, axis=0) / dt[:, None]         # except at the acceleration jumps
    assert np.mean(np.abs(dqd - 0.5 * (r.qdd_ref[1:] + r.qdd_ref[:-1])) < 0.5) > 0.98
    assert np.max(np.abs(r.qdd_ref)) > 1.0                 # the move accelerates


def test_wall_time_is_the_run_time(move):
    """wall_time_s is the run's own wall time: positive and below the time the call took;
    the real-time factor is the simulated span over it."""
    import time

    cl = build_closed_loop(outer_loop="pd", motion=move, fused=True, **IDEAL)
    t0 = time.perf_counter()
    r = simulate(cl, 0.2)
    elapsed = time.perf_counter() - t0
    assert 0.0 < r.wall_time_s <= elapsed
    assert r.real_time_factor == pytest.approx((r.t[-1] - r.t[0]) / r.wall_time_s)


def test_rms_error_of_huge_finite_errors_is_finite():
    """The metrics' rms of a diverging run's huge but finite errors: sqrt(mean(e^2)) would
    overflow to inf (with a RuntimeWarning); the scaled form gives the true value. For
    e = (3, 4) * 1e200: rms = 1e200 * sqrt((9 + 16) / 2)."""
    from scara_drake.simulation import _rms

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _rms(np.array([3e200, -4e200])) == pytest.approx(1e200 * math.sqrt(12.5),
                                                                 rel=1e-14)
        assert _rms(np.array([3.0, 4.0])) == math.sqrt(12.5)
        assert _rms(np.zeros(0)) == 0.0
        assert math.isinf(_rms(np.array([1.0, math.inf])))


def test_the_plants_rk2_step_is_at_most_a_millisecond():
    """plant_step_s: the servo period up to 1 ms, else the fewest equal steps of at most
    1 ms (an integer number per period, so the discrete updates fall on step ends)."""
    from scara_drake.simulation import MAX_PLANT_STEP_S, plant_step_s
    assert MAX_PLANT_STEP_S == 1e-3
    for period, n in ((1e-3, 1), (5e-4, 1), (1e-4, 1), (4e-3, 4), (1 / 300, 4),
                      (1.0005e-3, 2), (2e-3, 2)):
        h = plant_step_s(period)
        assert h <= 1e-3 * (1 + 1e-12) and period / h == pytest.approx(n, rel=1e-12), period
    assert plant_step_s(1e-3) == 1e-3           # the report's 1 kHz: one step, bit for bit
    # a shorter bound (an arm's stiff damping) splits the period; +inf is no bound
    assert plant_step_s(1e-3, 3e-4) == pytest.approx(2.5e-4, rel=1e-12)
    assert plant_step_s(1e-3, math.inf) == 1e-3
    for bad in (0.0, -1e-3, math.nan):          # 0 divided, -1e-3 and NaN were ignored
        with pytest.raises(ValueError, match=rf"max_step_s must be a positive time \[s\], "
                                             rf"got {bad!r}"):
            plant_step_s(1e-3, bad)
    for bad in (0.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="period must be a positive time"):
            plant_step_s(bad)


def test_a_slow_servo_rate_keeps_the_plants_integration_accurate():
    """Motion 7 (all joints, Coriolis and a changing M) at 250 Hz without quantiser or DAC:
    the fixed RK2 plant's tracking errors against error-controlled RK3 at 1e-10. One step
    per 4 ms period put 11 counts between them (the RK2 error grows with h^2); 1 ms steps
    leave under 1 count, as at 1 kHz (0.65)."""
    kw = dict(outer_loop="pd", motion=7, gains=OuterLoopGains(wd_hz=(2.0, 1.0, 2.0)),
              flexible=False, quantize=False, dac=False)
    per_rate = {}
    for rate in (1000.0, 250.0):
        cl = build_closed_loop(sample_rate_hz=rate, **kw)
        e2 = simulate(cl, 1.5).error
        e3 = simulate(cl, 1.5, integrator="runge_kutta3", accuracy=1e-10).error
        per_rate[rate] = np.max(np.abs(e2 - e3)) * 2 ** 20 / (2 * math.pi)
    assert per_rate[250.0] < 1.0 and per_rate[1000.0] < 1.0, per_rate
