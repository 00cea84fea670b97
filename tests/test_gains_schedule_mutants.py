"""Survivor tests of the gains' stability check and the run's chunk schedule (docs/mutation.md).

Created empty before the first mutation run of ``outer_loops`` (``_loop_radius``,
``_gains_loop_radii``, ``_filters_text``, ``check_gains_stable``; rewritten per joint after
the run, e10ab88: its tests here follow the new messages, the facts unchanged), ``simulation``
(``advance_times``, ``_drake_failure``, ``_arm_diverged``) and ``systems/arm_outer_loops``
(``_joint_model``, ``check_gains_stable``), so that its tests re-open only the survivors.
"""

from __future__ import annotations

import math
import re

import pytest
from test_gains_stability import TC, T, _hand_radius

from scara_drake import build_closed_loop
from scara_drake.gains import OuterLoopGains
from scara_drake.outer_loops import _cached_radii, _gains_loop_radii, check_gains_stable


# ------------------------------------------------------------ outer_loops: the gains' check
def test_an_integrator_on_some_joints_only_is_checked_on_those():
    """Table 6.1's integrator is one block of three channels: a joint with ki = 0 beside
    another's ki > 0 keeps an accumulator that nothing reads (a mode at exactly z = 1 the
    command never shows). It is no pole of the loop: each joint's standstill radius is its
    hand-derived loop's, 0 where ki = 0 (the check refused such gains as 'the outer loop's
    own dynamics ... |z| = 1')."""
    g = OuterLoopGains(wd_hz=(20.0, 12.0, 30.0), ki=(3e3, 0.0, 1e4))
    kp, kd = g.kp, g.kd
    r_move, r_still = _gains_loop_radii("pd", g, T, TC)
    assert r_still[0] == pytest.approx(_hand_radius(kp[0], kd[0], 3e3), rel=1e-9)
    assert r_still[1] == 0.0
    assert r_still[2] == pytest.approx(_hand_radius(kp[2], kd[2], 1e4), rel=1e-9)
    for j in range(3):
        assert r_move[j] == pytest.approx(_hand_radius(kp[j], kd[j]), rel=1e-9)
    build_closed_loop(outer_loop="pd", motion=1, gains=g)
    # and an unstable integrator beside switched-off ones is still refused, by its joint
    bad = g.replace(ki=(0.0, 0.0, 3e7))
    assert _hand_radius(kp[2], kd[2], 3e7) > 1.0
    with pytest.raises(ValueError, match=r"at standstill, with the static integrator on: the "
                       r"wrist's loop \(.*, ki = 3e\+07 1/s\^3\) has a pole"):
        build_closed_loop(outer_loop="pd", motion=1, gains=bad)


def _joint(kp, kd, filters="", ki=0.0):
    """A joint's gains as the refusal writes them (check_gains_stable's docstring)."""
    text = f"kp = {kp:.6g} 1/s^2, kd = {kd:.6g} 1/s"
    if kp > 0:
        w = math.sqrt(kp)
        text += f" (wd = {w / (2 * math.pi):.6g} Hz, zeta = {kd / (2 * w):.4g})"
    text += filters
    if ki > 0:
        text += f", ki = {ki:.6g} 1/s^3"
    return text


def _message(outer_loop, rate_hz, delay_ms, when, loops):
    """The refusal a user reads, written out; ``loops``: (joint, its gains' text, r)."""
    named = "; ".join(f"the {j}'s loop ({t}) has a pole at |z| = {r:.6g}" for j, t, r in loops)
    return (f"unstable gains: outer_loop={outer_loop!r} at {rate_hz} Hz (delay {delay_ms} "
            f"ms), on the perfectly decoupled plant (1/s^2 behind the hold and the delay) "
            f"{when}: {named} (>= 1); lower the gains (scara_drake.analysis.tune gives the "
            "largest meeting the 6 dB rule)")


def _w(hz):
    return 2 * math.pi * hz


def test_the_refusal_reads_the_gains_rate_delay_joint_and_pole_in_full():
    """A PD whose elbow is unstable with a 0.25 ms delay: the message names the elbow with
    its kp = wd^2 and kd = 2 wd (zeta 1) to six digits, the 1 kHz rate, the delay in ms and
    the hand-derived pole; the stable shoulder (wd 3.1234567 Hz) and wrist are not named."""
    g = OuterLoopGains(wd_hz=(3.1234567, 95.0, 3.0))
    r = _hand_radius(g.kp[1], g.kd[1], delay=0.25e-3)
    assert r > 1.0
    with pytest.raises(ValueError) as err:
        check_gains_stable("pd", g, period=T, delay_s=0.25e-3)
    assert str(err.value) == _message("pd", 1000, 0.25, "while moving", [
        ("elbow", _joint(_w(95.0) ** 2, 2 * _w(95.0)), r)])


@pytest.mark.parametrize("outer_loop, extra, shown", [
    ("pd_lowpass", dict(lowpass_hz=(30.0, 40.1234567, 50.1234567)),
     ", lowpass_hz = 50.1235"),
    ("observer_corrector", dict(observer_hz=(10.0, 12.7654321, 14.7654321),
                                corrector_hz=(5.0, 6.1111111, 7.1111111)),
     ", observer_hz = 14.7654, corrector_hz = 7.11111")])
def test_the_refusal_names_each_filter_of_the_structure(outer_loop, extra, shown):
    """The unstable joint's filters follow its kp and kd, each to six digits, joined by ', ';
    at 400 Hz an 80 Hz wrist is unstable for either structure."""
    g = OuterLoopGains(wd_hz=(3.0, 3.0, 80.0), **extra)
    with pytest.raises(ValueError) as err:
        check_gains_stable(outer_loop, g, period=2.5e-3, delay_s=0.0)
    text = str(err.value)
    r = float(re.search(r"\|z\| = ([0-9.]+)", text).group(1))
    assert r > 1.0
    assert text == _message(outer_loop, 400, 0, "while moving", [
        ("wrist", _joint(_w(80.0) ** 2, 2 * _w(80.0), shown), r)])


def test_gains_without_any_feedback_leave_the_double_integrator_on_the_unit_circle():
    """kp = kd = 0: the loop is the sampled 1/s^2 itself, double pole at z = 1 exactly (the
    arm drifts at any speed it is given): refused, the check being |z| >= 1, every joint."""
    g = OuterLoopGains(wd_hz=(3.0, 3.0, 3.0), kp_override=(0.0, 0.0, 0.0),
                       kd_override=(0.0, 0.0, 0.0))
    assert _gains_loop_radii("pd", g, T, TC)[0] == (1.0, 1.0, 1.0)
    with pytest.raises(ValueError) as err:
        check_gains_stable("pd", g, period=T, delay_s=TC)
    assert str(err.value) == _message("pd", 1000, f"{TC * 1e3:g}", "while moving", [
        (j, _joint(0.0, 0.0), 1.0) for j in ("shoulder", "elbow", "wrist")])


def test_without_delay_the_unstable_joint_is_named():
    """No delay (the sampled plant has no held-command state): the elbow at 200 Hz is
    unstable (the closed-form polynomial's root), the shoulder and wrist at 3 Hz are not;
    the message names the elbow and its pole."""
    g = OuterLoopGains(wd_hz=(3.0, 200.0, 3.0))
    r = _hand_radius(g.kp[1], g.kd[1], delay=0.0)
    r0 = _hand_radius(g.kp[0], g.kd[0], delay=0.0)
    assert r > 1.0 > r0
    assert _gains_loop_radii("pd", g, T, 0.0)[0] == (pytest.approx(r0, rel=1e-9),
                                                     pytest.approx(r, rel=1e-9),
                                                     pytest.approx(r0, rel=1e-9))
    with pytest.raises(ValueError) as err:
        check_gains_stable("pd", g, period=T, delay_s=0.0)
    assert str(err.value) == _message("pd", 1000, 0, "while moving", [
        ("elbow", _joint(_w(200.0) ** 2, 2 * _w(200.0)), r)])


def test_the_standstill_loop_runs_at_the_servo_rate():
    """At 500 Hz the integrator's backward Euler step is 2 ms (eq. 5.3): each joint's
    standstill radius is its hand loop's at T = 2 ms with its ki, not the 1 kHz one."""
    g = OuterLoopGains(wd_hz=(8.0, 6.0, 5.0), ki=(2e3, 1e3, 4e2))
    hand = [_hand_radius(g.kp[j], g.kd[j], g.ki[j], period=2e-3, delay=TC) for j in range(3)]
    still = _gains_loop_radii("pd", g, 2e-3, TC)[1]
    assert still == tuple(pytest.approx(h, rel=1e-9) for h in hand)


class _UnhashableGains(OuterLoopGains):
    __hash__ = None                                   # type: ignore[assignment]


def test_the_check_of_the_same_gains_is_computed_once_and_unhashable_gains_each_time():
    """The radii are cached per (structure, gains, period, delay): a second check of the
    same gains is a cache hit; gains that cannot be hashed get the same verdict computed
    directly."""
    _cached_radii.cache_clear()
    g = OuterLoopGains(wd_hz=(3.0, 20.0, 4.0))
    check_gains_stable("pd", g, period=T, delay_s=TC)
    check_gains_stable("pd", g, period=T, delay_s=TC)
    info = _cached_radii.cache_info()
    assert (info.hits, info.misses, info.currsize) == (1, 1, 1)
    check_gains_stable("pd", _UnhashableGains(wd_hz=(3.0, 20.0, 4.0)), period=T, delay_s=TC)
    bad = _UnhashableGains(wd_hz=(3.0, 3.0, 95.0), ki=(1e3, 0.0, 0.0))
    with pytest.raises(TypeError):
        hash(bad)
    r = _hand_radius(bad.kp[2], bad.kd[2], delay=0.25e-3)
    with pytest.raises(ValueError) as err:
        check_gains_stable("pd", bad, period=T, delay_s=0.25e-3)
    assert str(err.value) == _message("pd", 1000, 0.25, "while moving", [
        ("wrist", _joint(_w(95.0) ** 2, 2 * _w(95.0)), r)])
    assert _cached_radii.cache_info().currsize == 1


# ------------------------------------------------------------ simulation: the chunk schedule
def test_a_check_interval_equal_to_a_duration_between_samples_is_one_chunk():
    """advance_times' definition: chunks end at the samples before i * check for the i with
    i * check < duration, the last at the duration. A check interval equal to a duration
    of 0.7005 s (between two samples) has no such i: one chunk, to 0.7005 s."""
    from scara_drake.simulation import advance_times

    assert advance_times(0.7005, 0.7005, 1e-3) == [0.7005]
    assert advance_times(0.7005, 0.7005 / 2, 1e-3) == [350 * 1e-3, 0.7005]


def test_a_check_ending_within_an_ulp_of_the_last_sample_adds_no_empty_chunk():
    """A nominal end 2e-12 s before a 0.7 s duration rounds to the last sample itself
    (700 T, the run's last): the schedule stays one chunk, never a chunk of length 0."""
    from scara_drake.simulation import advance_times

    assert advance_times(0.7, 0.7 - 2e-12, 1e-3) == [700 * 1e-3]
    assert advance_times(1.4, 0.7 - 2e-12, 1e-3) == [700 * 1e-3, 1400 * 1e-3]


# ----------------------------------------------------- simulation: the failures a user reads
@pytest.mark.parametrize("err, shown", [
    (OverflowError("(34,\n  'Numerical result out of range')"),
     "OverflowError in a Python system: (34, 'Numerical result out of range')"),
    (FloatingPointError("overflow  encountered in multiply"),
     "FloatingPointError in a Python system: overflow encountered in multiply"),
    (ValueError("math domain error"), "ValueError in a Python system: math domain error"),
    (ValueError("q must be finite, got [nan,\n nan, inf]"),
     "ValueError in a Python system: q must be finite, got [nan, nan, inf]")])
def test_a_python_systems_arithmetic_failure_is_named_with_its_message_on_one_line(err, shown):
    from scara_drake.simulation import _drake_failure

    assert _drake_failure(err) == shown


# ---------------------------------------------------- systems/arm_outer_loops: an arm's check
@pytest.mark.parametrize("names, who", [(None, "joint 1"), (("base", "arm"), "arm")])
def test_an_arms_refusal_reads_the_joint_rate_delay_and_pole_in_full(names, who):
    """The joint is the caller's name for it, else 'joint j' (0-based, the gains' order);
    the 2 kHz servo, the 0.1 ms delay and the hand-derived pole of the 300 Hz PD as shown."""
    from scara_drake.systems.arm_blocks import ArmGains
    from scara_drake.systems.arm_outer_loops import check_gains_stable as arm_check

    gains = ArmGains(wd_hz=(20.0, 300.0), zeta=(1.0, 1.0))
    w = 2 * math.pi * 300.0
    r = _hand_radius(w * w, 2 * w, delay=1e-4, period=5e-4)
    assert r > 1.0
    with pytest.raises(ValueError) as err:
        arm_check("pd", gains, period=5e-4, delay_s=1e-4, joint_names=names)
    assert str(err.value) == (
        f"unstable gains: outer_loop='pd' with {who}'s wd_hz = 300, zeta = 1 (kp = "
        f"{w * w:.6g} 1/s^2, kd = {2 * w:.6g} 1/s; 2000 Hz servo, delay 0.1 ms): its loop on "
        f"the perfectly decoupled plant (1/s^2 behind the hold and the delay) has a pole at "
        f"|z| = {r:.6g} >= 1; lower the gains (gains=None gives the largest meeting the 6 dB "
        "rule)")


# ------------------------------------ outer_loops: re-scored after e10ab88's per-joint check
def test_needed_states_is_the_closure_of_the_outputs_through_a():
    """needed_states' definition: the states C reads, then every state those read through
    A, to a fixed point. A chain 0 <- 1 <- 2 (C reads state 0 only) needs all three; a
    state only read by an unneeded one (3 -> 4), or reading itself only (5), is not kept."""
    import numpy as np

    from scara_drake.outer_loops import needed_states

    A = np.zeros((6, 6))
    A[0, 1] = 0.5                              # x0' depends on x1
    A[1, 2] = -2.0                             # x1' depends on x2
    A[4, 3] = 1.0                              # x4' depends on x3: nothing reads x4
    A[5, 5] = 1.0                              # an accumulator nothing reads
    C = np.array([[3.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    assert needed_states(A, C).tolist() == [0, 1, 2]
    C2 = np.array([[0.0, 0.0, 0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 7.0, 0.0, 0.0, 0.0]])
    assert needed_states(A, C2).tolist() == [2, 3, 4]


def test_the_refusal_shows_wd_zeta_and_ki_below_one_in_si_units():
    """kp = 0.5 1/s^2 (wd = sqrt(0.5) rad/s, below 1) and ki = 0.5 1/s^3 (below 1) are
    shown like any other: wd in Hz and zeta beside kp, ki after them, in the 'while
    moving' refusal too (the moving loop has the integrator gated off, the text is the
    joint's gains). kd = 3000 1/s at 1 kHz is unstable (the hand-derived pole)."""
    g = OuterLoopGains(wd_hz=(3.0, 3.0, 3.0), ki=(0.0, 0.5, 0.0),
                       kp_override=(_w(3.0) ** 2, 0.5, _w(3.0) ** 2),
                       kd_override=(2 * _w(3.0), 3000.0, 2 * _w(3.0)))
    r = _hand_radius(0.5, 3000.0)
    assert r > 1.0
    with pytest.raises(ValueError) as err:
        check_gains_stable("pd", g, period=T, delay_s=TC)
    w = math.sqrt(0.5)
    text = (f"kp = 0.5 1/s^2, kd = 3000 1/s (wd = {w / (2 * math.pi):.6g} Hz, zeta = "
            f"{3000.0 / (2 * w):.4g}), ki = 0.5 1/s^3")
    assert str(err.value) == _message("pd", 1000, f"{TC * 1e3:g}", "while moving",
                                      [("elbow", text, r)])


def test_an_integrator_gain_of_one_or_less_is_checked_at_standstill():
    """Any ki > 0 is a loop at standstill, ki = 0.5 and 1 1/s^3 too: their radii are the
    hand-derived loops' with that ki (just below the PD's own, the integrator pole near
    z = 1 inside), not the 0 of a joint without an integrator."""
    g = OuterLoopGains(wd_hz=(10.0, 10.0, 10.0), ki=(0.0, 0.5, 1.0))
    still = _gains_loop_radii("pd", g, T, TC)[1]
    assert still[0] == 0.0
    for j, ki in ((1, 0.5), (2, 1.0)):
        assert still[j] == pytest.approx(_hand_radius(g.kp[j], g.kd[j], ki), rel=1e-9)
        assert 0.99 < still[j] < 1.0
