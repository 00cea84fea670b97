"""Audit 13: what a simulation reports, read against our own numpy over the logged arrays
(stoppers, divergence, saturation, the torque it logs)."""

from __future__ import annotations

import numpy as np
import pytest

import scara_drake as sd
from scara_drake.simulation import simulate
from scara_drake.systems.actuators import DEFAULT_MOTOR, DCMotorParameters

JOINTS = ("shoulder", "elbow", "wrist")


@pytest.mark.parametrize("law", ["computed_torque", "motor_dynamics"])
def test_dc_motor_runs_log_the_motors_torque_not_volts_over_ktau2dac(law):
    """Section 3.3's voltage-driven DC motors: the DAC carries volts (32767 counts at the
    supply limit), the torque is K_t i. ``tau`` [N m] and ``peak_torque_Nm`` were
    dac_counts / Ktau2dac (131, 283, 356 counts per N m), a voltage read as a torque: the
    shoulder's 60 V of motion 1 logged as 50 N m where its motor gave 13 N m."""
    motor = DCMotorParameters(resistance_ohm=(4.0, 3.0, 2.5), inductance_h=(0.012, 0.009,
                              0.0075), torque_constant=(8.0, 6.0, 2.0),
                              back_emf=(8.0, 6.0, 2.0), voltage_limit_v=250.0)
    loop = sd.build_closed_loop(outer_loop="pd", motion=1, actuators="dc_motor",
                                motor=motor, inner_loop=law, flexible=False)
    r = simulate(loop, 0.4)
    assert r.t.size > 40                          # (a stop is fine: the record is read)
    own = r.current * np.array([8.0, 6.0, 2.0])              # tau = K_t i, per joint
    assert np.max(np.abs(own[:, 0])) > 5.0                   # the shoulder moves hard
    np.testing.assert_allclose(r.tau, own, rtol=1e-12, atol=1e-12)
    m = r.metrics()
    for j, name in enumerate(JOINTS):
        assert m[name]["peak_torque_Nm"] == pytest.approx(np.max(np.abs(own[:, j])),
                                                          rel=1e-12)


def _adaptive_runaway(error_bound_rad):
    """Adaptive computed torque under the observer-corrector on motion 7, its model 90 %
    off (alternating signs), no DAC: the run the audit's divergence tests share."""
    P = sd.ScaraParameters.nominal()
    return P, sd.build_closed_loop(
        outer_loop="observer_corrector", motion=7, inner_loop="adaptive_computed_torque",
        model_params=P.perturbed(0.9, np.array([1, -1] * 4 + [1.0])), flexible=True,
        dac=False, error_bound_rad=error_bound_rad)


def test_dc_motor_default_motor_torque_constant():
    """The default motors (None): K_t = 10 / 5 / 3 N m/A."""
    loop = sd.build_closed_loop(outer_loop="pd", motion=1, actuators="dc_motor",
                                flexible=False)
    r = simulate(loop, 0.2)
    np.testing.assert_allclose(r.tau, r.current * np.asarray(DEFAULT_MOTOR.torque_constant),
                               rtol=1e-12, atol=1e-12)


def test_an_adaptive_law_whose_estimate_overflows_is_a_divergence_not_a_traceback():
    """The adaptive computed torque with a model 90 % off (alternating signs) under the
    observer-corrector on motion 7, without the DAC: its estimate a1..a6 overflows (the
    error ran away) and the law's own check refused it, "a (base parameter set a1..a6)
    must be finite, got [..., nan, ...]", which simulate() let through as a ValueError --
    the README: "a loop that diverges never takes your script down". Now status
    ``diverged``, the record finite and cut before the time it names."""
    P, loop = _adaptive_runaway(5.0)
    with np.errstate(over="ignore", invalid="ignore"):
        r = simulate(loop, 2.0)
    assert r.status.reason == "diverged", r.status
    assert "Python system" in r.status.message and "must be finite" in r.status.message
    assert r.status.joint in JOINTS
    for name, v in r.signals.items():
        assert np.all(np.isfinite(v)), name
    assert r.t[-1] <= r.status.time
    # our own reading: the error ran away before the estimate did (beyond 1 rad)
    assert np.max(np.abs(r.error)) > 1.0


def test_a_runaway_after_a_stopper_keeps_no_record_beyond_the_stopper():
    """The same run (as above) with check_interval_s = 1 s and 0.05 s: the wrist reaches
    its stopper (342 deg) at 1.069 s and the state turns non-finite at 1.3 s, in the same
    1 s chunk. The short chunks stop at the stopper; the long ones said ``diverged`` and
    kept 0.23 s of runaway past it (errors of 1e147 rad, metrics' max error with them) --
    the record depended on check_interval_s, which the docs say it does not. Now the
    diverged record is cut at its first safety violation: the same samples either way,
    and the status still says diverged, naming the stopper and both times."""
    P, loop = _adaptive_runaway(5.0)
    with np.errstate(over="ignore", invalid="ignore"):
        long, short = (simulate(loop, 2.0, check_interval_s=c) for c in (1.0, 0.05))
    assert (short.status.reason, short.status.joint) == ("joint_limit", "wrist")
    # our own reading of the short run's record: the first sample at the stopper ends it
    k = int(np.argmax(np.any(np.abs(short.q_true) >= P.q_limit, axis=1)))
    assert k == short.t.size - 1 and short.t[k] == pytest.approx(short.status.time)
    assert (long.status.reason, long.status.joint) == ("diverged", "wrist")
    assert f"stopper at 342 deg at t = {short.status.time:.4f} s" in long.status.message
    assert long.t.size == short.t.size
    for name in short.signals:
        np.testing.assert_array_equal(long.signals[name], short.signals[name], err_msg=name)
    assert long.metrics()["wrist"]["max_error_rad"] == short.metrics()["wrist"]["max_error_rad"]
    assert np.max(np.abs(long.error)) < 10.0


def test_an_arms_runaway_after_its_limit_keeps_no_record_beyond_it():
    """An arm from a file (tests/data/geared_arm.urdf, j2 at 110 Hz on a model 99 % off,
    test_arm_position_limits' run): j2 passes its +/-2.5 rad limit and then the state
    turns non-finite. With one 3 s chunk the record ran on past the limit; with 10 ms
    chunks the run stops there. Now both keep the same samples, to the limit's."""
    from pathlib import Path

    from scara_drake.arm import load_arm
    from scara_drake.loop_config import LoopConfig
    from scara_drake.systems.arm_blocks import ArmGains, ArmHardware, ArmMove
    arm = load_arm(Path(__file__).parent / "data" / "geared_arm.urdf", joints=("j2", "j3"))
    cl = sd.build_closed_loop(LoopConfig(
        outer_loop="pd", motion=ArmMove((0.3, 0.1), (0.4, 0.2), 0.5), plant_params=arm,
        model_params=arm.perturbed(0.99, np.ones(len(arm.uncertain_parameters))),
        hardware=ArmHardware(quantize=False, dac=False),
        gains=ArmGains(wd_hz=(110.0, 5.0), zeta=(0.7, 0.7)), error_bound_rad=1e300))
    with np.errstate(over="ignore", invalid="ignore"):
        long, short = (simulate(cl, 3.0, check_interval_s=c) for c in (3.0, 0.01))
    assert (short.status.reason, short.status.joint) == ("joint_limit", "j2"), short.status
    k = int(np.argmax(np.abs(short.q_true[:, 0]) > 2.5))   # our own reading: the first beyond
    assert k == short.t.size - 1
    assert (long.status.reason, long.status.joint) == ("diverged", "j2"), long.status
    assert long.t.size == short.t.size
    for name in short.signals:
        np.testing.assert_array_equal(long.signals[name], short.signals[name], err_msg=name)


def test_a_vertical_stage_runaway_keeps_no_absurd_sample():
    """Round 2's blown-up MRAC stage (lam 1e6, gamma 1e9, no DAC): z jumps from 0.438 m to
    4.7e8 m in one period, status diverged at that sample -- which stayed in the record
    (finite, so the non-finite cut kept it). Now the record ends before it, at the stage's
    last sample inside the stroke."""
    from scara_drake.vertical import build_vertical_loop, simulate_vertical, step_reference
    loop = build_vertical_loop("mrac", step_reference(0.01), lam=1e6, gamma=1e9, dac=False,
                               error_bound_m=1e300)
    with np.errstate(over="ignore", invalid="ignore"):
        r = simulate_vertical(loop, 2.0)
    assert r.status.reason == "diverged" and "4.726e+08" in r.status.message
    assert r.t.size and r.t[-1] < r.status.time
    stroke = loop.plant_params.z_stroke
    assert np.all((r.z >= 0.0) & (r.z <= stroke)), r.z


def _two_stops(dwell):
    from scara_drake.trajectory import MoveSequence
    P = sd.ScaraParameters.nominal()
    seq = MoveSequence.through([[0, 0, 0], [0.5, 0.5, 0.5], [0.2, 0.9, 0.5]], 4, 20,
                               dwell=dwell, time_grid=1e-3)
    loop = sd.build_closed_loop(outer_loop="pd", motion=seq,
                                gains=sd.OuterLoopGains(wd_hz=(20, 20, 5)),
                                model_params=P.perturbed(0.05, np.ones(9)), flexible=False)
    return simulate(loop, seq.t_end + 0.5)


def test_assert_tracks_bounds_every_stop_it_can_judge():
    """A user's wrist PD 4x too slow (5 Hz) on two moves (the wrist moves in the first
    only): with a 0.3 s dwell the wrist settles at the first stop in 0.149 s, at the last
    in 0.085 s; with a 0.12 s dwell it has not settled when the next move starts (so its
    settling there is beyond 0.12 s). assert_tracks(settling_time_s=0.1) read only the
    last stop and passed both. Now both fail naming the wrist and the stop."""
    from scara_drake.testing import assert_tracks
    r = _two_stops(0.3)
    first, last = r.stop_metrics()
    seq = r.closed_loop.motion
    # our own reading of the first stop's window: the last sample outside the band
    w = np.flatnonzero((r.t >= seq.moves[0].t_end - 1e-12) & (r.t < seq.moves[1].t_start))
    out = w[np.abs(r.error[w, 2]) >= 8e-5]
    assert r.t[out[-1] + 1] - seq.moves[0].t_end == pytest.approx(0.149, abs=1e-9)
    assert first["wrist"]["settling_time_s"] == pytest.approx(0.149, abs=1e-9)
    assert last["wrist"]["settling_time_s"] < 0.1
    with pytest.raises(AssertionError, match=r"wrist: settling time 0\.149 s at stop 1 of 2"):
        assert_tracks(r, settling_time_s=0.1)
    assert_tracks(r, settling_time_s=0.1, joints=("shoulder", "elbow"))
    assert_tracks(r, settling_time_s=0.15)
    r = _two_stops(0.12)
    assert r.stop_metrics()[0]["wrist"]["settling_time_s"] is None
    with pytest.raises(AssertionError, match=r"wrist: did not settle .* at stop 1 of 2 .*"
                       r"0\.120 s dwell"):
        assert_tracks(r, settling_time_s=0.1)


def test_assert_tracks_does_not_judge_a_stop_whose_dwell_is_shorter_than_the_bound():
    """With a 0.05 s dwell the first stop's settling within 0.1 s cannot be read: only
    the last stop is bounded, as before."""
    from scara_drake.testing import assert_tracks
    r = _two_stops(0.05)
    assert r.stop_metrics()[0]["wrist"]["settling_time_s"] is None
    assert_tracks(r, settling_time_s=0.1)


def test_a_vertical_stage_runaway_after_its_error_bound_keeps_no_record_beyond_it():
    """Review 25: the cut at the first stop of a diverged vertical record was untested (its
    runaways jump from inside the stroke to 4.7e8 m in one period, so the absurd-sample
    cut alone gave the same record). MRAC lam 1000, gamma 1000, no DAC, error bound
    0.5 mm: the error passes the bound (-0.77 mm at 32 ms), one more sample (+4.2 mm at
    33 ms), then z = 1.9 m. With one 1 s chunk the status is diverged naming the bound;
    1 ms chunks stop at it. Both keep the same 33 samples, the last at the bound."""
    from scara_drake.vertical import build_vertical_loop, simulate_vertical, step_reference
    loop = build_vertical_loop("mrac", step_reference(0.01), lam=1000.0, gamma=1000.0,
                               dac=False, error_bound_m=5e-4)
    with np.errstate(over="ignore", invalid="ignore"):
        long, short = (simulate_vertical(loop, 2.0, check_interval_s=c) for c in (1.0, 1e-3))
    assert (short.status.reason, short.status.time) == ("error_bound", pytest.approx(0.032))
    assert long.status.reason == "diverged"
    assert "error -0.000767 m at t = 0.0320 s" in long.status.message
    # our own reading of the long record: the first sample beyond the bound is its last
    e = long.z_ref - long.z_measured
    assert np.flatnonzero(np.abs(e) > 5e-4).tolist() == [long.t.size - 1]
    assert long.t.size == short.t.size == 33
    np.testing.assert_array_equal(long.z, short.z)
    np.testing.assert_array_equal(long.force, short.force)


def test_a_runaway_after_the_error_bound_keeps_no_record_beyond_the_bound():
    """Review 25: the error-bound half of the diverged record's cut (before_first_stop)
    was untested: keeping only its stopper half passed every test. The adaptive run above
    with error_bound_rad = 2: the wrist's error passes 2 rad at 1.028 s and the estimate
    overflows in the same 1 s chunk. The 10 ms chunks stop at the bound; the long ones
    say diverged, naming it, and keep the same 1029 samples (41 more without the cut)."""
    P, loop = _adaptive_runaway(2.0)
    with np.errstate(over="ignore", invalid="ignore"):
        long, short = (simulate(loop, 2.0, check_interval_s=c) for c in (1.0, 0.01))
    assert (short.status.reason, short.status.joint) == ("error_bound", "wrist")
    assert (long.status.reason, long.status.joint) == ("diverged", "wrist")
    assert f"beyond the 2 rad bound at t = {short.status.time:.4f} s" in long.status.message
    # our own reading: the first sample beyond the bound is the record's last
    assert np.flatnonzero(np.any(np.abs(long.error) > 2.0, axis=1)).tolist() == \
        [long.t.size - 1]
    assert long.t.size == short.t.size == 1029
    for name in short.signals:
        np.testing.assert_array_equal(long.signals[name], short.signals[name], err_msg=name)


def test_an_arms_runaway_after_its_error_bound_keeps_no_record_beyond_it():
    """Review 25: the error-bound half of simulate_arm's diverged cut was untested (the run
    above has error_bound_rad = 1e300). The same run with a 0.05 rad bound: j2's error
    passes it at 38 ms (-0.061 rad), the state turns non-finite at 68 ms in the same 3 s
    chunk. 1 ms chunks stop at the bound; one chunk says diverged naming it, and both keep
    the same 39 samples."""
    from pathlib import Path

    from scara_drake.arm import load_arm
    from scara_drake.loop_config import LoopConfig
    from scara_drake.systems.arm_blocks import ArmGains, ArmHardware, ArmMove
    arm = load_arm(Path(__file__).parent / "data" / "geared_arm.urdf", joints=("j2", "j3"))
    with pytest.warns(UserWarning, match="no actuator"):
        cl = sd.build_closed_loop(LoopConfig(
            outer_loop="pd", motion=ArmMove((0.3, 0.1), (0.4, 0.2), 0.5), plant_params=arm,
            model_params=arm.perturbed(0.99, np.ones(len(arm.uncertain_parameters))),
            hardware=ArmHardware(quantize=False, dac=False),
            gains=ArmGains(wd_hz=(110.0, 5.0), zeta=(0.7, 0.7)), error_bound_rad=0.05))
    with np.errstate(over="ignore", invalid="ignore"):
        long, short = (simulate(cl, 3.0, check_interval_s=c) for c in (3.0, 1e-3))
    assert (short.status.reason, short.status.joint) == ("error_bound", "j2"), short.status
    assert (long.status.reason, long.status.joint) == ("diverged", "j2"), long.status
    assert "beyond the 0.05 bound at t = 0.0380 s" in long.status.message
    err = np.abs(long.signals["q_ref"] - long.signals["q_true"])    # our own reading
    assert np.flatnonzero(np.any(err > 0.05, axis=1)).tolist() == [long.t.size - 1]
    assert long.t.size == short.t.size == 39
    for name in short.signals:
        np.testing.assert_array_equal(long.signals[name], short.signals[name], err_msg=name)
