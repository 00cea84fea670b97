"""Issue 25, the numerical and API parts: diverging loops give a status, not a crash;
Drake's assertions never reach the caller; limits and errors that name the right option.

Each test reproduces what the issue saw and states what the user needs instead.
"""


import math

import numpy as np
import pytest

from scara_drake import PointToPoint, build_closed_loop, simulate
from scara_drake.gains import OuterLoopGains
from scara_drake.parameters import ScaraParameters

JOINTS = ("shoulder", "elbow", "wrist")
#: wd = 1 MHz on a 1 kHz servo: the discrete loop's poles are far outside the unit circle;
#: the state grows by orders of magnitude per sample and overflows the float range within a
#: few samples -- in the Python systems' plain-float arithmetic (``x**2`` raises
#: OverflowError) before Drake's plant sees a non-finite value.
HUGE = OuterLoopGains(wd_hz=(1e6, 1e6, 1e6))
#: The same loop for computed torque, whose builder refuses gains unstable on the perfectly
#: decoupled plant: Table I's gains with a decoupler model 1e12 times the robot's (every
#: mass, first moment and inertia), so the loop gain, wd^2, is 1e12 times theirs.
HUGE_MODEL = ScaraParameters.nominal().perturbed(1e12 - 1.0, np.ones(9))


# ------------------------------------------------------- 1. diverging loops: a status
LAWS = [("computed_torque", "drake"), ("computed_torque", "bps"), ("passivity", None),
        ("adaptive_passivity", None), ("adaptive_computed_torque", None),
        ("motor_dynamics", None)]


def _diverging(law: str, backend: str | None, **kw):
    opts = dict(outer_loop="pd", motion=1, dac=False, error_bound_rad=1e300,
                inner_loop=law, **kw)
    if law == "computed_torque":
        opts["model_params"] = HUGE_MODEL
    else:
        opts["gains"] = HUGE
    if backend is not None:
        opts["decoupler_backend"] = backend
    if law == "motor_dynamics":
        opts["actuators"] = "dc_motor"
    return build_closed_loop(**opts)


def _assert_diverged(r, cl):
    st = r.status
    assert not st.completed and st.reason == "diverged", str(st)
    assert st.joint in JOINTS and st.joint in st.message
    assert st.time is not None and f"{st.time:.4f}" in st.message
    # within a few servo periods of the last finite sample of the record, or (audit 13)
    # at the first safety stop before it, where a shorter check_interval_s stops the run
    assert r.t.size > 0 and np.all(np.isfinite(r.q_true))
    stop = np.any(np.abs(r.q_true) >= cl.plant_params.q_limit, axis=1) | \
        np.any(np.abs(r.error) > cl.options.error_bound_rad, axis=1)
    assert not stop[:-1].any()
    assert r.t[-1] <= st.time + 1e-12 and (stop[-1] or st.time < r.t[-1] + 3 * cl.period)
    # the record is every signal's last finite samples: no NaN torque of a finite state
    for name, v in r.signals.items():
        assert np.all(np.isfinite(v)), name


@pytest.mark.parametrize(("law", "backend"), LAWS)
def test_every_law_and_backend_returns_diverged(law, backend):
    """Used to raise OverflowError from dynamics.py (bps decoupler, passivity, adaptive and
    motor laws); Drake's own decoupler already gave "diverged"."""
    cl = _diverging(law, backend)
    _assert_diverged(simulate(cl, duration=0.3), cl)


def test_computed_torque_refuses_gains_unstable_on_the_decoupled_plant():
    """A perfect model leaves 1/s^2 per joint: gains whose sampled loop on it is unstable
    are bad input, named before anything is built."""
    with pytest.raises(ValueError, match=r"unstable gains: outer_loop='pd' .* the shoulder's "
                       r"loop \(kp = .* \(wd = 1e\+06 Hz, zeta = 1\)\)"):
        build_closed_loop(outer_loop="pd", motion=1, gains=HUGE)


def test_diverged_record_and_metrics_are_finite():
    """Gains of 3 / 40 / 3 Hz are stable on the decoupled plant (the elbow's pole 0.86 at
    1 kHz with the 5/24 ms delay), but a decoupler model three times the robot's (M and C
    are linear in the inertial parameters) triples kp and kd: the elbow's pole is then
    1.08 (tests/test_gains_stability.py's hand-derived loop); without the DAC the state
    overflows. The sample where the state is still
    finite but the torque computed from it is not (v^2 overflows in h(q, qd)) used to stay
    in the record: metrics gave a NaN peak torque."""
    g = OuterLoopGains(wd_hz=(3.0, 40.0, 3.0))
    mv = PointToPoint([0, 0, 0], [0.3, 0.3, 0.3], v_max=2, a_max=5)
    cl = build_closed_loop(outer_loop="pd", motion=mv, gains=g, flexible=False, dac=False,
                           error_bound_rad=1e6,
                           model_params=ScaraParameters.nominal().perturbed(2.0, np.ones(9)))
    r = simulate(cl, 1.5)
    _assert_diverged(r, cl)
    for joint, m in r.metrics().items():
        assert math.isfinite(m["peak_torque_Nm"]) and math.isfinite(m["max_error_rad"]), joint


def test_bps_decoupler_with_a_nonsense_model_diverges():
    cl = build_closed_loop(outer_loop="pd", motion=1, decoupler_backend="bps", dac=False,
                           error_bound_rad=1e300)
    r = simulate(cl, duration=0.3, decoupler_bps=[-1.0] * 6)
    _assert_diverged(r, cl)


def test_a_python_bug_is_not_reported_as_divergence():
    """Only arithmetic out of range is divergence: other errors still reach the caller."""
    from scara_drake.simulation import _drake_failure

    assert _drake_failure(OverflowError("x")) is not None
    assert _drake_failure(ValueError("math domain error")) is not None
    assert _drake_failure(ValueError("something else")) is None
    # a Python system's input check refusing a non-finite signal: the state ran away
    assert _drake_failure(ValueError("q must be finite, got [nan, nan, nan]")) is not None
    assert _drake_failure(ValueError("q must be finite, got 'a'")) is None
    assert _drake_failure(ZeroDivisionError("x")) is None
    assert _drake_failure(SystemExit(2)) is None


# ------------------------------------------ 2. Drake's assertions never reach the caller
@pytest.mark.parametrize(("kw", "name"), [
    (dict(v_max=10.0, a_max=1e-300), "a_max"), (dict(v_max=1e-300, a_max=10.0), "v_max"),
    (dict(v_max=1e-20, a_max=10.0), "v_max"),
    (dict(v_max=10.0, a_max=10.0, j_max=1e-300), "j_max"),
    (dict(v_max=10.0, a_max=10.0, time_grid=1e300), "time_grid"),
    (dict(v_max=10.0, a_max=10.0, t_start=1e20), "t_start")])
def test_a_move_too_long_to_represent_is_a_value_error(kw, name):
    """a_max=1e-300 used to end the process (SystemExit from Drake's PiecewiseTrajectory),
    v_max=1e-300 a ZeroDivisionError on the servo grid."""
    from scara_drake.trajectory import PointToPoint
    from scara_drake.trajectory._common import MAX_DURATION_S

    with pytest.raises(ValueError, match=name):
        PointToPoint([0, 0, 0], [1, 1, 1], **kw).to_piecewise_polynomial()
    # the bound is the duration: the slowest move that fits is accepted
    # (unit distance at v = 1/(0.9 MAX) rad/s, a plenty: T ~ 0.9 MAX)
    m = PointToPoint([0, 0, 0], [1, 0, 0], v_max=1 / (0.9 * MAX_DURATION_S), a_max=1.0)
    assert 0.9 * MAX_DURATION_S <= m.duration <= MAX_DURATION_S
    m.to_piecewise_polynomial()


@pytest.mark.parametrize("kw", [dict(t_start=1e-300), dict(hold=1e-300)])
def test_segments_below_drakes_time_resolution_are_a_value_error(kw):
    from scara_drake.trajectory import PointToPoint

    kw = dict(kw)                       # the parametrized dict is shared by every run
    hold = kw.pop("hold", 1.0)
    m = PointToPoint([0, 0, 0], [1, 1, 1], 10.0, 10.0, **kw)
    with pytest.raises(ValueError, match="time resolution"):
        m.to_piecewise_polynomial(hold=hold)


def test_huge_acceleration_with_a_jerk_limit_does_not_overflow():
    """a^2/j squared overflowed (OverflowError); the acceleration limit is then irrelevant
    and the S-curve is the bang-bang jerk profile of duration (32 d / j)^(1/3)."""
    from scara_drake.trajectory import PointToPoint

    m = PointToPoint([0, 0, 0], [1, 0, 0], v_max=1e3, a_max=1e100, j_max=10.0)
    assert m.duration == pytest.approx((32 / 10.0) ** (1 / 3), rel=1e-12)


def test_drake_assertion_in_the_simulation_setup_is_a_value_error():
    from scara_drake.simulation import drake_assertions_as_errors

    with pytest.raises(ValueError, match="setup: Drake: x > 0 failed"):
        with drake_assertions_as_errors("setup"):
            raise SystemExit("Failure at a.cc:1 in f(): condition 'x > 0' failed.")
    with pytest.raises(SystemExit):        # not Drake's: left alone
        with drake_assertions_as_errors("setup"):
            raise SystemExit(3)


@pytest.mark.parametrize("argv", [
    ["simulate", "--a-max", "1e-300"], ["simulate", "--v-max", "1e-300"],
    ["simulate", "--v-max", "1e-20"],
    ["vertical", "--controller", "pd", "--move", "0.1", "--v-max", "1e-300"]])
def test_cli_too_slow_a_move_is_one_line_exit_2(argv, capsys):
    from scara_drake import cli

    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "_max is too small" in err
    # the option named is the one given (it used to be --motion / --move)
    assert f"error: {argv[-2]}:" in err


# ----------------------------------------------- 3. the vertical stage: diverged, bounded
def _blown_up_stage():
    from scara_drake.vertical import build_vertical_loop, step_reference

    return build_vertical_loop("mrac", step_reference(0.01), lam=1e6, gamma=1e9, dac=False,
                               error_bound_m=1e300)


def test_vertical_stage_blown_up_by_its_gains_is_diverged():
    """Was "SAFETY STOP (joint_limit) ... z = 4.959e+08 m": 500 000 km above a 0.88 m
    stroke in 2 ms is no stroke end but a runaway."""
    from scara_drake.vertical import simulate_vertical

    loop = _blown_up_stage()
    with np.errstate(over="raise", invalid="raise"):   # no warnings leak either
        r = simulate_vertical(loop, 2.0)
    st = r.status
    assert st.reason == "diverged" and st.joint == "vertical"
    assert f"{st.time:.4f}" in st.message and 0 < st.time < 0.1
    assert r.t.size and np.all(np.isfinite(r.z)) and r.t[-1] <= st.time + 1e-12


def test_vertical_stroke_end_within_reach_is_still_a_joint_limit():
    """A stage that overshoots its stroke end by less than the stroke: a safety stop."""
    from scara_drake.vertical import _check

    loop = _blown_up_stage()
    stroke = loop.plant_params.z_stroke
    t = np.arange(4) * 1e-3
    z = np.array([0.5, 0.8, stroke + 0.5 * stroke, 3 * stroke])
    st = _check(loop, t, z, np.zeros(4), 0)
    assert st.reason == "diverged" and st.time == t[3] and "left the safe range first" \
        in st.message
    st = _check(loop, t[:3], z[:3], np.zeros(3), 0)
    assert st.reason == "joint_limit" and st.time == t[2]


@pytest.mark.parametrize("duration", [601.0, 1e12, 1e300])
def test_vertical_duration_has_the_arms_limit(duration):
    from scara_drake.simulation import MAX_DURATION_S
    from scara_drake.vertical import simulate_vertical

    assert duration > MAX_DURATION_S
    with pytest.raises(ValueError, match="MAX_DURATION_S"):
        simulate_vertical(_blown_up_stage(), duration)


def test_cli_vertical_divergence_exits_4_and_duration_is_bounded(capsys):
    from scara_drake import cli

    argv = ["vertical", "--lam", "1e6", "--gamma", "1e9", "--no-dac", "--error-bound-m",
            "1e300", "--duration", "2"]
    assert cli.main(argv) == cli.EXIT_DIVERGED == 4
    out = capsys.readouterr()
    assert "DIVERGED" in out.out and out.err == ""
    assert cli.main([*argv, "--json"]) == 4
    capsys.readouterr()
    assert cli.main(["vertical", "--duration", "700"]) == 2
    assert "600" in capsys.readouterr().err


# ------------------------------------------------------------- 4. sizes and frequencies
@pytest.mark.parametrize(("argv", "option"), [
    (["frf", "--n", "100000000"], "--n"), (["loops", "--n-freq", "100000000"], "--n-freq"),
    (["frf", "--f-max", "1e308"], "--f-max"), (["frf", "--at", "1e308"], "--at"),
    (["sweep", "--freq-hz", "1e308"], "--freq-hz")])
def test_cli_sizes_and_frequencies_beyond_the_stated_limits(argv, option, capsys):
    """frf --n 1e8 allocated 53.6 GiB, loops --n-freq 1e8 ran for minutes, 1e308 Hz printed
    overflow warnings and tables of "-"."""
    from scara_drake import cli

    with np.errstate(all="raise"):
        assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and option in err


def test_library_frequency_limits_are_stated_and_enforced():
    """Every frequency response (validate_freqs: the arm's FRFs, LinearModel.frf, the loops)
    and every grid (freqs_log) keeps to MAX_FREQ_HZ and MAX_FREQS."""
    from scara_drake.analysis.decoupling import decoupled_frf
    from scara_drake.lti import MAX_FREQ_HZ, MAX_FREQS, LinearModel, freqs_log

    q = [0.0, 0.5, 0.5]
    G = decoupled_frf(q, [MAX_FREQ_HZ])                   # the limit itself is allowed
    w = 2 * np.pi * MAX_FREQ_HZ                           # perfect decoupling: -1/w^2
    assert G[0] == pytest.approx(-np.eye(3) / w**2, rel=1e-6, abs=1e-12 / w**2)
    with pytest.raises(ValueError, match="MAX_FREQ_HZ"):
        decoupled_frf(q, [10.0, 2 * MAX_FREQ_HZ])
    with pytest.raises(ValueError, match="MAX_FREQS"):
        decoupled_frf(q, np.linspace(1.0, 100.0, MAX_FREQS + 1))
    integrator = LinearModel([[0.0]], [[1.0]], [[1.0]], [[0.0]])
    with pytest.raises(ValueError, match="MAX_FREQ_HZ"):
        integrator.frf([1e308])
    with pytest.raises(ValueError, match="MAX_FREQ_HZ"):
        freqs_log(1.0, 1e308, 10)
    with pytest.raises(ValueError, match="MAX_FREQS"):
        freqs_log(1.0, 10.0, MAX_FREQS + 1)
    from scara_drake.arm import load_arm
    from scara_drake.arm.decoupling import arm_worst_case_decoupling
    from scara_drake.parameters import REVOLUTE_JOINTS, default_sdf_path

    arm = load_arm(default_sdf_path(), joints=REVOLUTE_JOINTS)
    with pytest.raises(ValueError, match="freq_hz.*MAX_FREQ_HZ"):
        arm_worst_case_decoupling(arm, 0.07, [0.0, 0.5, 0.5], freq_hz=1e308)


def _run(scale_q=1.0, scale_tau=1.0, zero_tau=False):
    from scara_drake import dynamics
    from scara_drake.parameters import ScaraParameters

    t = np.arange(3000) * 1e-3
    w = 2 * np.pi * np.array([0.7, 1.1, 1.3])
    q = 0.5 * np.sin(w * t[:, None])
    qd = 0.5 * w * np.cos(w * t[:, None])
    qdd = -0.5 * w**2 * np.sin(w * t[:, None])
    tau = dynamics.inverse_dynamics(q, qd, qdd, ScaraParameters.nominal())
    return t, q * scale_q, np.zeros_like(tau) if zero_tau else tau * scale_tau


@pytest.mark.parametrize(("kw", "column"), [(dict(scale_tau=1e300), "tau_shoulder_Nm"),
                                            (dict(scale_q=1e300), "q_shoulder_rad")])
def test_identify_data_beyond_the_arms_scale_names_the_column(kw, column):
    """1e300 data printed 24 warnings, then "SVD did not converge"."""
    from scara_drake.identification import estimate_base_parameters

    with np.errstate(all="raise"), pytest.raises(ValueError, match=column):
        estimate_base_parameters(*_run(**kw))


# ------------------------------------------------------- 5. errors name the right option
def test_estimate_base_parameters_negative_cutoff_names_cutoff():
    from scara_drake.identification import estimate_base_parameters

    with pytest.raises(ValueError, match="cutoff_hz"):
        estimate_base_parameters(*_run(), cutoff_hz=-1)


def test_pick_and_move_lift_beyond_the_stroke_names_lift(capsys):
    from scara_drake import cli

    assert cli.main(["pick-and-move", "--lift", "2"]) == 2
    err = capsys.readouterr().err
    assert "--lift" in err and "--payload" not in err


def test_pick_and_move_a_non_physical_estimate_says_so():
    """Used to blame --payload with "ScaraParameters.I3 must be positive"."""
    from scara_drake.studies import pick_and_move

    with pytest.raises(ValueError, match="payload estimate|no mass estimate") as info:
        pick_and_move(0.5, 1, lam=1e6, gamma=1e9)
    assert "lam = 1e+06" in str(info.value)


# ------------------------------------------------------------------ 6. missing API checks
def test_configurations_beyond_the_stoppers_are_refused():
    from scara_drake.analysis.decoupling import decoupled_frf
    from scara_drake.testing import assert_decoupled

    with pytest.raises(ValueError, match="stoppers"):
        assert_decoupled([0, 0, 100])
    with pytest.raises(ValueError, match="stoppers"):
        decoupled_frf([0, 0, 100], [10.0])
    decoupled_frf([0, 0, math.radians(320.0)], [10.0])      # at the stopper: allowed


def test_all_zero_torque_is_no_data():
    from scara_drake.identification import estimate_base_parameters

    with pytest.raises(ValueError, match="no torque"):
        estimate_base_parameters(*_run(zero_tau=True))


def _frf():
    f = np.linspace(1.0, 8.0, 30)
    return f, -1 / (0.5 * (2 * np.pi * f) ** 2)


@pytest.mark.parametrize(("kw", "name"), [
    (dict(coherence=2.0), "coherence"), (dict(coherence=[0.9] * 29 + [1.5]), "coherence"),
    (dict(coherence=[0.9, 0.9]), "coherence"), (dict(frf_len=5), "frf")])
def test_inertia_from_frf_checks_its_arguments(kw, name):
    from scara_drake.identification import inertia_from_frf

    f, G = _frf()
    kw = dict(kw)                       # the parametrized dict is shared by every run
    G = G[:kw.pop("frf_len", G.size)]
    with pytest.raises(ValueError, match=f"^{name} must"):
        inertia_from_frf(f, G, **kw)
    assert inertia_from_frf(*_frf(), coherence=0.9).inertia == pytest.approx(0.5)


def test_estimate_ktau2dac_names_a_non_numeric_argument():
    from scara_drake.identification import estimate_ktau2dac

    with pytest.raises(ValueError, match=r"dac_counts\[0\]"):
        estimate_ktau2dac([1.0, 2.0], dac_counts=["a", "b"])
    with pytest.raises(ValueError, match="force_n"):
        estimate_ktau2dac(["x"], dac_counts=[1.0])


# --------------------------------------------------------------- 7. the same signals
@pytest.mark.parametrize("outer_loop", ["pd", "observer_corrector"])
def test_fused_signals_equal_the_blocks_to_the_stated_round_off(outer_loop):
    """--fused's help said "identical signals" while motion 7 differed by up to 1e-11 in
    qd_observed_* / qd_substitute_*: the promise is now FUSED_RTOL of each signal's peak,
    and after the DAC's rounding and the encoder the signals are the same bits."""
    from scara_drake.diagrams import FUSED_RTOL
    from scara_drake.loop_config import LoopConfig

    a = simulate(build_closed_loop(outer_loop=outer_loop, motion=7))
    b = simulate(build_closed_loop(outer_loop=outer_loop, motion=7, fused=True))
    assert a.status.completed and b.status.completed and set(a.signals) == set(b.signals)
    for name in sorted(a.signals):
        peak = float(np.abs(a.signals[name]).max())
        np.testing.assert_allclose(b.signals[name], a.signals[name], rtol=0,
                                   atol=FUSED_RTOL * peak, err_msg=name)
    for name in ("dac_counts", "tau", "q", "q_true"):
        np.testing.assert_array_equal(b.signals[name], a.signals[name], err_msg=name)
    help_text = LoopConfig.__dataclass_fields__["fused"].metadata.get("doc", "")
    assert "identical" not in help_text and "FUSED_RTOL" in help_text
