"""An arm file's position limits in the loop (the SCARA's stoppers for any arm): the
builder refuses a move beyond them, a run that passes one stops there naming the joint,
and a diverged run names the joint that ran away. Yardsticks: the files' own XML read with
ElementTree, the record's own samples, the free fall of a joint pushed by a constant torque.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from scara_drake.arm import load_arm, position_limits
from scara_drake.diagrams import build_closed_loop
from scara_drake.loop_config import LoopConfig
from scara_drake.simulation import simulate
from scara_drake.systems.arm_blocks import ArmGains, ArmHardware, ArmMove

ROOT = Path(__file__).resolve().parent.parent
PUMA = ROOT / "sdf" / "puma560.urdf"
FOUR = ROOT / "tests" / "data" / "four_link.urdf"
GEARED = ROOT / "tests" / "data" / "geared_arm.urdf"
TWO_LINK = ROOT / "sdf" / "two_link.sdf"


def _urdf_limits(path: Path, names) -> tuple[np.ndarray, np.ndarray]:
    joints = {j.get("name"): j for j in ET.parse(path).getroot().iter("joint")
              if j.get("type") is not None}
    lo, hi = [], []
    for n in names:
        lim = joints[n].find("limit")
        if joints[n].get("type") == "continuous" or lim is None:
            lo.append(-math.inf), hi.append(math.inf)
        else:
            lo.append(float(lim.get("lower"))), hi.append(float(lim.get("upper")))
    return np.array(lo), np.array(hi)


@pytest.mark.parametrize("path", [PUMA, FOUR, GEARED])
def test_position_limits_are_the_files(path):
    arm = load_arm(path)
    lo, hi = position_limits(arm)
    want_lo, want_hi = _urdf_limits(path, arm.joint_names)
    np.testing.assert_array_equal(lo, want_lo)
    np.testing.assert_array_equal(hi, want_hi)


def test_the_sdfs_limits_are_read_too():
    arm = load_arm(TWO_LINK)
    lo, hi = position_limits(arm)
    np.testing.assert_array_equal(lo, [-3.14159, -3.14159])
    np.testing.assert_array_equal(hi, [3.14159, 3.14159])


@pytest.mark.parametrize("what, start, end, joint, shown", [
    ("q_end", (0.0, 0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 4.0, 0.0, 0.0, 0.0, 0.0), "joint2",
     "229.2 deg"),
    ("q_start", (0.0, 0.0, 0.0, 0.0, -1.8, 0.0), (0.0,) * 6, "joint5", "-103.1 deg"),
])
def test_a_move_beyond_the_files_limits_is_refused_by_name(what, start, end, joint, shown):
    arm = load_arm(PUMA)
    assert joint in arm.joint_names
    with pytest.raises(ValueError, match=rf"motion\.{what}: joint '{joint}' at {shown} is "
                                         rf"beyond the limits of puma560\.urdf \["):
        build_closed_loop(LoopConfig(outer_loop="pd", motion=ArmMove(start, end, 1.0),
                                     plant_params=arm))
    # on a limit is inside (a joint's home is often its limit); just beyond is not
    lo, hi = position_limits(arm)
    k = arm.joint_names.index(joint)
    q = list(end)
    q[k] = hi[k]
    build_closed_loop(LoopConfig(outer_loop="pd", motion=ArmMove(q, q, 1.0), plant_params=arm))
    q[k] = np.nextafter(hi[k], np.inf)
    with pytest.raises(ValueError, match=rf"motion\.q_start: joint '{joint}' at .* is beyond"):
        build_closed_loop(LoopConfig(outer_loop="pd", motion=ArmMove(q, q, 1.0),
                                     plant_params=arm))


def test_a_prismatic_limit_is_shown_in_metres():
    arm = load_arm(FOUR)
    k = arm.joint_names.index("lift")
    q0 = [0.0] * arm.num_joints
    q1 = list(q0)
    q1[k] = 0.6
    with pytest.raises(ValueError, match=r"joint 'lift' at 0\.6 m is beyond the limits of "
                                         r"four_link\.urdf \[0 m, 0\.5 m\]"):
        build_closed_loop(LoopConfig(outer_loop="pd", motion=ArmMove(q0, q1, 1.0),
                                     plant_params=arm))


@pytest.mark.filterwarnings("ignore::scara_drake.arm_loop.UnactuatedJointWarning")
def test_a_run_that_passes_a_limit_stops_there_naming_the_joint():
    """The geared arm's j2 (limits +/-2.5 rad) held at 2.45 rad by a weak PD (0.3 Hz) while
    a constant 3 N m pushes it up: it passes 2.5 rad, and the run stops at the first sample
    beyond it (the record ends there, every earlier sample inside)."""
    arm = load_arm(GEARED)
    n = arm.num_joints
    k = arm.joint_names.index("j2")
    q0 = [0.0] * n
    q0[k] = 2.45
    hw = ArmHardware(quantize=False, dac=False)
    gains = ArmGains(wd_hz=(0.3,) * n, zeta=(1.0,) * n)
    cl = build_closed_loop(LoopConfig(outer_loop="pd", motion=ArmMove(q0, q0, 0.5),
                                      plant_params=arm, hardware=hw, gains=gains,
                                      error_bound_rad=10.0))
    d = np.zeros(n)
    d[k] = 3.0
    r = simulate(cl, 5.0, disturbance_torque=d)
    assert not r.status.completed and r.status.reason == "joint_limit"
    assert r.status.joint == "j2"
    assert r.q_true[-1, k] > 2.5 and np.all(r.q_true[:-1, k] <= 2.5)
    assert r.status.time == pytest.approx(r.t[-1])
    assert "j2 passed its limit (" in r.status.message and "143.2 deg" in r.status.message
    assert r.t[-1] < 5.0


@pytest.mark.filterwarnings("ignore::scara_drake.arm_loop.UnactuatedJointWarning")
def test_a_diverged_arm_run_names_the_joint_that_ran_away():
    """The geared arm's j3 alone (continuous: no limit; j1, j2 locked), its PD at 110 Hz
    with zeta 0.7 (stable on the double integrator at 1 kHz: pole 0.91, the limit 126.7
    Hz) with a decoupler model 1.99 times the arm (every uncertain parameter +99 %): the
    loop gain doubles and its sampled loop is unstable (pole 1.23 if M doubled exactly;
    gains unstable by themselves are refused when the loop is built). The run diverges,
    names j3, and its record holds finite samples only (a move perturbs the loop: at rest
    with a consistent model an unstable loop stays at its equilibrium). With j2 and j3,
    j2 at 110 Hz and j3 at 5 Hz, it diverges too, j2 named as the joint that passed its
    limit (+/-2.5 rad) first, as the SCARA's runs name the joint that hit a stopper
    first."""
    hw = ArmHardware(quantize=False, dac=False)

    def run(joints, start, end, wd_hz):
        arm = load_arm(GEARED, joints=joints)
        model = arm.perturbed(0.99, np.ones(len(arm.uncertain_parameters)))
        cl = build_closed_loop(LoopConfig(
            outer_loop="pd", motion=ArmMove(start, end, 0.5), plant_params=arm,
            model_params=model, hardware=hw,
            gains=ArmGains(wd_hz=wd_hz, zeta=(0.7,) * len(joints)), error_bound_rad=1e300))
        return simulate(cl, 3.0)

    r = run(("j3",), (0.1,), (0.2,), (110.0,))
    assert r.status.reason == "diverged" and r.status.joint == "j3", r.status
    assert r.status.message.startswith("the loop diverged: j3 ran away; ")
    assert r.t[-1] <= r.status.time < 3.0
    for v in r.signals.values():
        assert np.all(np.isfinite(v))
    r = run(("j2", "j3"), (0.3, 0.1), (0.4, 0.2), (110.0, 5.0))
    assert (r.status.reason, r.status.joint) == ("diverged", "j2"), r.status
    k = int(np.argmax(np.abs(r.q_true[:, 0]) > 2.5))      # the first sample beyond 2.5 rad
    assert k > 0 and np.all(np.abs(r.q_true[:k, 0]) <= 2.5)
    assert (f"j2 ran away; it left the safe range first (its limit at "
            f"{np.degrees(r.q_true[k, 0]):.4g} deg at t = {r.t[k]:.4f} s)") in r.status.message


def test_a_scara_motion_starting_at_a_stopper_is_refused():
    """The SCARA's run stops where |q| >= 320 deg (section 2.1's stoppers): a motion that
    starts there would stop at t = 0, so the builders refuse it; just inside runs."""
    from scara_drake.batched import simulate_corners
    from scara_drake.parameters import ScaraParameters
    from scara_drake.trajectory import PointToPoint
    lim = ScaraParameters.nominal().q_limit
    for start in (lim, -lim):
        move = PointToPoint((0.0, start, 0.0), (0.0, 0.9 * start, 0.0), v_max=1.0, a_max=1.0)
        with pytest.raises(ValueError, match=r"motion starts at or beyond the \+/-320 deg "
                                             r"stoppers"):
            build_closed_loop(LoopConfig(motion=move))
        with pytest.raises(ValueError, match=r"at or beyond the \+/-320 deg stoppers"):
            simulate_corners(move, [ScaraParameters.nominal()])
    inside = np.nextafter(lim, 0.0)
    move = PointToPoint((0.0, inside, 0.0), (0.0, 0.9 * inside, 0.0), v_max=1.0, a_max=1.0)
    r = simulate(build_closed_loop(LoopConfig(motion=move)), 0.05)
    assert r.status.completed


# --- the run's stops, record by record (issue 26: simulation.py's survivors) ---------------

def _geared_loop(joints=None, bound=0.01, t_move=0.5):
    """The geared arm (j1 +/-3 rad, j2 +/-2.5 rad, j3 continuous) held at rest by a 5 Hz PD."""
    import warnings

    from scara_drake.arm_loop import UnactuatedJointWarning
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnactuatedJointWarning)
        arm = load_arm(GEARED, joints=joints)
        n = arm.num_joints
        return build_closed_loop(LoopConfig(
            outer_loop="pd", motion=ArmMove((0.0,) * n, (0.0,) * n, t_move), plant_params=arm,
            hardware=ArmHardware(quantize=False, dac=False),
            gains=ArmGains(wd_hz=(5.0,) * n, zeta=(1.0,) * n), error_bound_rad=bound))


@pytest.fixture(scope="module")
def geared():
    return _geared_loop()


def _record(loop, q_true, error=None, qd_true=None):
    """A record of samples every period: q_true, q_ref = q_true + error, qd_true."""
    q = np.array(q_true, dtype=float)
    e = np.zeros_like(q) if error is None else np.array(error, dtype=float)
    qd = np.zeros_like(q) if qd_true is None else np.array(qd_true, dtype=float)
    return np.arange(q.shape[0]) * loop.period, {"q_true": q, "qd_true": qd, "q_ref": q + e}


def test_the_error_bound_stop_names_the_largest_error_over_the_bound(geared):
    """Bound 0.01 rad: at sample 2 j2 (0.02) and j3 (-0.05) are over it, j1 (0.005, under
    1 rad too) not; the stop is error_bound at t[2], naming j3 with |e| = 0.05."""
    from scara_drake.simulation import _status
    q = [[1.0, 0.5, 2.0]] * 4
    e = [[0.0, 0.0, 0.0], [0.009, -0.009, 0.009], [0.005, 0.02, -0.05], [0.5, 0.5, 0.5]]
    st = _status(geared, *_record(geared, q, e))
    assert st.completed is False
    assert (st.reason, st.joint, st.time) == ("error_bound", "j3", pytest.approx(0.002))
    assert st.message == "j3 tracking error 0.05 beyond 0.01 at t = 0.002 s"


def test_exactly_at_a_limit_or_the_bound_is_inside(geared):
    """q_true exactly at j2's limits and an error of exactly the bound: no stop; the same
    record with a last sample past j2's upper limit stops there (the only row beyond),
    and a record of that one sample stops at t = 0."""
    from scara_drake.simulation import _status
    q = [[0.0, 2.5, 0.0], [0.0, -2.5, 0.0], [-3.0, 0.0, 0.0], [3.0, 0.0, 0.0]]
    e = [[0.01, 0.0, 0.0]] + [[0.0] * 3] * 3
    t, sig = _record(geared, q, e)
    assert sig["q_ref"][0, 0] - sig["q_true"][0, 0] == 0.01
    assert _status(geared, t, sig) is None
    st = _status(geared, *_record(geared, q + [[0.0, 2.6, 0.0]], e + [[0.0] * 3]))
    assert st.completed is False
    assert (st.reason, st.joint, st.time) == ("joint_limit", "j2", pytest.approx(0.004))
    assert st.message == ("j2 passed its limit (149 deg, limits [-143.2 deg, 143.2 deg] of "
                          "geared_arm.urdf) at t = 0.0040 s")
    st = _status(geared, *_record(geared, [[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.02]]))
    assert (st.reason, st.joint, st.time) == ("error_bound", "j3", 0.0)


@pytest.mark.parametrize("field, k, j", [("q_true", 3, 2), ("qd_true", 2, 1),
                                         ("q_true", 3, 0)])
def test_a_non_finite_state_in_the_record_is_diverged_naming_that_joint(geared, field, k, j):
    """A NaN in q_true or qd_true of joint j from sample k (finite again later, and j2
    past its limit only after k): diverged at t[k] naming joint j, nothing before it."""
    from scara_drake.simulation import _status
    q = np.zeros((6, 3))
    qd = np.zeros((6, 3))
    (q if field == "q_true" else qd)[k, j] = np.nan
    q[k + 1:, 1] = 2.6
    st = _status(geared, *_record(geared, q, qd_true=qd))
    name = ("j1", "j2", "j3")[j]
    assert st.completed is False
    assert (st.reason, st.joint, st.time) == ("diverged", name, pytest.approx(k * 0.001))
    assert st.message == (f"the loop diverged: {name} ran away; the state became non-finite "
                          f"at t = {k * 0.001:.4f} s")


def test_a_divergence_names_the_joint_that_left_the_safe_range_first(geared):
    """j3 over the bound at sample 1 (error +0.03 at q = 2 rad), j1 non-finite at 3."""
    from scara_drake.simulation import _status
    q = np.full((5, 3), 2.0)
    e = np.zeros((5, 3))
    e[1, 2] = 0.03
    q[3, 0] = np.inf
    st = _status(geared, *_record(geared, q, e))
    assert (st.completed, st.reason, st.joint) == (False, "diverged", "j3")
    assert st.message == ("the loop diverged: j3 ran away; it left the safe range first "
                          "(tracking error +0.03 beyond the 0.01 bound at t = 0.0010 s); "
                          "the state became non-finite at t = 0.0030 s")


def test_of_joints_leaving_the_safe_range_together_the_largest_error_is_named(geared):
    """j1 (0.02) and j3 (0.05) over the 0.01 bound in the same first sample: j3, as the
    SCARA's _diverged names (the lowest index was named before)."""
    from scara_drake.simulation import _status
    q = np.full((5, 3), 2.0)
    e = np.zeros((5, 3))
    e[2, 0], e[2, 2] = 0.02, -0.05
    q[4, 1] = np.nan
    st = _status(geared, *_record(geared, q, e))
    assert (st.reason, st.joint) == ("diverged", "j3")
    assert "tracking error -0.05 beyond the 0.01 bound at t = 0.0020 s" in st.message


def test_a_failed_run_without_a_non_finite_sample_names_the_largest_last_error(geared):
    """The failure's path (k_bad = the record's length): the last sample's largest
    |q_ref - q| (j2's 0.004 at q = 0.5 rad, not j3's q = 2), a one-sample record's own, and
    j1 for a record without samples."""
    from scara_drake.simulation import _arm_diverged
    q = [[0.0, 0.0, 0.0], [0.3, -0.2, 0.5], [1.0, 0.5, 2.0]]
    e = [[0.009, 0.0, 0.0], [0.001, 0.002, 0.008], [0.001, -0.004, 0.002]]
    t, sig = _record(geared, q, e)
    st = _arm_diverged(geared, sig, 3, 0.0025, "the simulation failed (x)")
    assert (st.completed, st.reason, st.joint, st.time) == (False, "diverged", "j2", 0.0025)
    assert st.message == ("the loop diverged: j2 ran away; the simulation failed (x) at "
                          "t = 0.0025 s")
    t, sig = _record(geared, [[0.0, 0.0, 0.0]], [[0.001, 0.0, -0.003]])
    assert _arm_diverged(geared, sig, 1, 0.0, "c").joint == "j3"
    t, sig = _record(geared, np.zeros((0, 3)))
    assert _arm_diverged(geared, sig, 0, 0.0, "c").joint == "j1"


class _Recorder:
    """The Simulator through which simulate_arm runs, recording each AdvanceTo target (and
    refusing a 200th); ``fail_at`` (call number, error) raises after that call's advance."""

    def __init__(self, monkeypatch, fail_at=None, advance_first=True):
        import pydrake.systems.analysis as analysis

        import scara_drake.simulation as sim_mod
        self.targets, rec = [], self

        class Sim:
            def __init__(self, diagram, context):
                self.real = analysis.Simulator(diagram, context)

            def Initialize(self):
                return self.real.Initialize()

            def AdvanceTo(self, t):
                rec.targets.append(t)
                assert len(rec.targets) < 200, "the run never ends"
                if fail_at and len(rec.targets) == fail_at[0]:
                    if advance_first:
                        self.real.AdvanceTo(t)
                    raise fail_at[1]
                return self.real.AdvanceTo(t)

        monkeypatch.setattr(sim_mod, "Simulator", Sim)
        monkeypatch.setattr(sim_mod, "ResetIntegratorFromFlags",
                            lambda s, *a: analysis.ResetIntegratorFromFlags(s.real, *a))


@pytest.mark.parametrize("duration", [0.0, -1.0, math.nan, math.inf, 601.0, 1e9])
def test_a_duration_outside_the_range_is_refused_naming_it(monkeypatch, duration):
    from scara_drake.simulation import MAX_DURATION_S
    cl = _geared_loop(("j2", "j3"))
    rec = _Recorder(monkeypatch)
    if duration == 601.0:
        duration = MAX_DURATION_S * (1 + 1e-12)
    with pytest.raises(ValueError, match=rf"^duration must be in \(0, {MAX_DURATION_S:g}\] s, "
                                         rf"got {re.escape(repr(duration))}$"):
        simulate(cl, duration)
    assert rec.targets == []


@pytest.mark.parametrize("check", [0.0, -0.5, math.nan, math.inf])
def test_a_check_interval_not_positive_is_refused_naming_it(monkeypatch, check):
    cl = _geared_loop(("j2", "j3"))
    rec = _Recorder(monkeypatch)
    with pytest.raises(ValueError, match=rf"^check_interval_s must be positive, got "
                                         rf"{re.escape(repr(check))}$"):
        simulate(cl, 1.0, check_interval_s=check)
    assert rec.targets == []


def test_a_run_checks_every_half_second_to_the_motion_plus_half_a_second(monkeypatch):
    """simulate_arm's default run of a 0.7 s motion lasts 1.2 s, checked at 0.5, 1.0 and
    1.2 s; it completes with every sample (1 ms) to 1.2 s, the loop and a positive wall
    time (simulate() checks every 1 s)."""
    import time

    from scara_drake.simulation import simulate_arm
    cl = _geared_loop(("j2", "j3"), t_move=0.7)
    rec = _Recorder(monkeypatch)
    t0 = time.perf_counter()
    r = simulate_arm(cl)
    wall = time.perf_counter() - t0
    assert rec.targets == pytest.approx([0.5, 1.0, 1.2])
    assert r.status.completed is True and r.status.reason == "completed"
    assert r.t[0] == 0.0 and r.t[-1] == pytest.approx(1.2) and r.t.size == 1201
    assert r.closed_loop is cl
    assert 0.0 < r.wall_time_s <= wall
    rec.targets.clear()
    r = simulate(cl, 0.7, check_interval_s=0.3)
    assert rec.targets == pytest.approx([0.3, 0.6, 0.7])
    assert r.status.completed is True and r.t[-1] == pytest.approx(0.7, abs=1.5e-3)


@pytest.mark.filterwarnings("ignore::scara_drake.arm_loop.UnactuatedJointWarning")
def test_a_limit_passed_in_a_later_check_chunk_stops_at_its_sample(monkeypatch):
    """As the test above: j2 pushed past 2.5 rad, the run (MAX_DURATION_S, checked every
    0.1 s) stops after the chunk holding the first sample beyond, the record cut there."""
    from scara_drake.simulation import MAX_DURATION_S
    arm = load_arm(GEARED)
    k = arm.joint_names.index("j2")
    q0 = [0.0, 2.45, 0.0]
    cl = build_closed_loop(LoopConfig(
        outer_loop="pd", motion=ArmMove(q0, q0, 0.5), plant_params=arm,
        hardware=ArmHardware(quantize=False, dac=False),
        gains=ArmGains(wd_hz=(0.3,) * 3, zeta=(1.0,) * 3), error_bound_rad=10.0))
    rec = _Recorder(monkeypatch)
    r = simulate(cl, MAX_DURATION_S, check_interval_s=0.1, disturbance_torque=[0.0, 3.0, 0.0])
    assert (r.status.completed, r.status.reason, r.status.joint) == (False, "joint_limit", "j2")
    assert len(rec.targets) > 1
    assert rec.targets[-2] < r.status.time <= rec.targets[-1]
    assert r.t[-1] == r.status.time and r.q_true[-1, k] > 2.5
    assert np.all(r.q_true[:-1, k] <= 2.5)
    assert r.status.message == (f"j2 passed its limit ({np.degrees(r.q_true[-1, k]):.4g} deg, "
                                f"limits [-143.2 deg, 143.2 deg] of geared_arm.urdf) at "
                                f"t = {r.t[-1]:.4f} s")


@pytest.mark.parametrize("err, shown", [(RuntimeError("boom first\nsecond line"), "boom first"),
                                        (RuntimeError(), "RuntimeError"),
                                        (OverflowError(""), "OverflowError"),
                                        (SystemExit("Failure at x.cc:1 in f(): condition "
                                                    "'AllFinite(q_v)' failed."),
                                         "Failure at x.cc:1 in f(): condition 'AllFinite(q_v)' "
                                         "failed."),
                                        (ValueError("q must be finite, got [nan, nan]"),
                                         "q must be finite, got [nan, nan]")])
def test_an_error_inside_advance_to_is_diverged_with_its_first_line(monkeypatch, err, shown):
    """AdvanceTo raising after its second chunk (to 1.0 s): diverged at the context's
    1.0 s with the error's first line (its type's name when empty), the record to 1.0 s --
    for what the SCARA's runs call divergence: Drake giving up (RuntimeError, a failed
    assertion as SystemExit, which would end the process), a Python system's arithmetic
    out of range or its input check refusing a non-finite signal."""
    cl = _geared_loop(("j2", "j3"))
    rec = _Recorder(monkeypatch, fail_at=(2, err))
    r = simulate(cl, 2.0, check_interval_s=0.5)
    assert rec.targets == pytest.approx([0.5, 1.0])
    assert (r.status.completed, r.status.reason, r.status.time) == (False, "diverged", 1.0)
    assert r.status.message.endswith(f"; the simulation failed ({shown}) at t = 1.0000 s")
    assert r.t[-1] == pytest.approx(1.0)


@pytest.mark.parametrize("err", [ValueError("something else"), ZeroDivisionError("x"),
                                 ArithmeticError("")])
def test_a_python_bug_inside_an_arms_run_reaches_the_caller(monkeypatch, err):
    """Not divergence (as the SCARA's runs): the error itself, not a 'diverged' status."""
    cl = _geared_loop(("j2", "j3"))
    _Recorder(monkeypatch, fail_at=(2, err))
    with pytest.raises(type(err)):
        simulate(cl, 2.0, check_interval_s=0.5)


def _nan_from(monkeypatch, t_nan, j, field="q_true"):
    """The record's ``field`` of joint j non-finite from t_nan on (as a loop whose state ran
    away between two checks)."""
    import scara_drake.simulation as sim_mod
    real = sim_mod._collect

    def collect(loop, context):
        t, sig = real(loop, context)
        sig[field][t >= t_nan - 1e-9, j] = np.nan
        return t, sig

    monkeypatch.setattr(sim_mod, "_collect", collect)


@pytest.mark.parametrize("field", ["q_true", "qd_true"])
@pytest.mark.parametrize("fail", [False, True])
def test_a_record_turned_non_finite_is_cut_before_its_first_such_sample(monkeypatch, fail,
                                                                         field):
    """q_true (or only qd_true) of j3 NaN from 0.3 s: diverged naming j3, the record's
    samples all finite and to 0.299 s; found at the 0.5 s check, or by an error after the
    first 1 s chunk (which reads the same state: a velocity gone first names its joint)."""
    cl = _geared_loop(("j2", "j3"))
    _nan_from(monkeypatch, 0.3, 1, field)
    _Recorder(monkeypatch, fail_at=(1, RuntimeError("late")) if fail else None)
    r = simulate(cl, 2.0, check_interval_s=1.0 if fail else 0.5)
    assert (r.status.completed, r.status.reason, r.status.joint) == (False, "diverged", "j3")
    cause = "the simulation failed (late) at t = 1.0000 s" if fail else \
        "the state became non-finite at t = 0.3000 s"
    assert r.status.message == f"the loop diverged: j3 ran away; {cause}"
    assert r.t[-1] == pytest.approx(0.299) and r.t.size == 300
    for v in r.signals.values():
        assert v.shape[0] == 300 and np.all(np.isfinite(v))


def test_a_drake_assertion_while_setting_up_is_a_value_error_naming_the_step(monkeypatch):
    """A failed Drake assertion (SystemExit "Failure at ...") while the run's context is
    made is a ValueError naming the step and Drake's condition."""
    from scara_drake.arm_loop import ArmClosedLoop
    cl = _geared_loop(("j2", "j3"))

    def fail(self, **kwargs):
        raise SystemExit("Failure at multibody.cc:12 in F(): condition 'ok' failed.")

    monkeypatch.setattr(ArmClosedLoop, "create_context", fail)
    with pytest.raises(ValueError, match=r"^simulate: setting up the run: Drake: ok failed$"):
        simulate(cl, 1.0)
