"""Gains unstable on the perfectly decoupled plant are refused when the loop is built.

With a perfect model the decoupler (eq. 3.1) leaves 1/s^2 per joint; the outer loop on it
behind the hold and the computation delay (ch. 4, 5.1, App. M) is a property of the gains,
period and delay alone. Gains whose loop has a pole on or outside the unit circle are bad
input: a run diverges or, held by the DAC's saturation, settles into a limit cycle that
completes. The references here are independent of the library's LTI code: the sampled
plant integrated by hand over the two parts of a period, the closed-form characteristic
polynomial without delay, and the analysis layer's loop on Drake's linearised plant.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from scara_drake import build_closed_loop
from scara_drake.analysis.loops import open_loop
from scara_drake.arm import load_arm
from scara_drake.gains import FINAL_GAINS, OuterLoopGains
from scara_drake.systems.arm_blocks import ArmGains, ArmMove

TWO_LINK = Path(__file__).resolve().parents[1] / "sdf" / "two_link.sdf"
T = 1e-3
TC = 0.2083e-3


def _hand_radius(kp: float, kd: float, ki: float = 0.0, *, delay: float = TC,
                 period: float = T) -> float:
    """Spectral radius of the PD (+ backward-Euler integrator) loop on 1/s^2 behind the
    hold and the delay, the plant integrated by hand: the old command acts for the delay,
    the new one for the rest of the period. States [q, v, u_prev, q_prev, I]."""
    T, tc, tr = period, delay, period - delay
    # the plant: x = [q, v, u_prev]; the new u enters the second part of the period
    A_p = np.array([[1.0, T, tc * tc / 2 + tc * tr], [0.0, 1.0, tc], [0.0, 0.0, 0.0]])
    B_p = np.array([tr * tr / 2, tr, 1.0])
    # the controller on e = -q: u = kp e + kd (e - e_prev) / T + ki I, I = I_prev + T e
    #   u = -(kp + kd / T + ki T) q + (kd / T) q_prev + ki I_prev
    g_q, g_m, g_i = -(kp + kd / T + ki * T), kd / T, ki
    M = np.zeros((5, 5))
    M[:3, :3] = A_p
    M[:3, 0] += B_p * g_q
    M[:3, 3] += B_p * g_m
    M[:3, 4] += B_p * g_i
    M[3, 0] = 1.0                             # q_prev <- q
    M[4, 0], M[4, 4] = -T, 1.0                # I <- I_prev + T e
    n = 5 if ki else 4                        # without ki, I is no state of the loop
    return float(np.max(np.abs(np.linalg.eigvals(M[:n, :n]))))


def _no_delay_radius(kp: float, kd: float) -> float:
    """The same without delay, from the closed-form characteristic polynomial
    T z (z-1) 2 (z-1) + ((kp T + kd) z - kd) T^2 (z+1) = 0 (P = T^2 (z+1) / (2 (z-1)^2))."""
    ch = np.poly1d([T, 0.0]) * np.poly1d([2.0, -4.0, 2.0]) + \
        np.poly1d([kp * T + kd, -kd]) * np.poly1d([T * T, T * T])
    return float(np.max(np.abs(np.roots(ch.c))))


def _build(gains, outer_loop="pd", **kw):
    return build_closed_loop(outer_loop=outer_loop, motion=1, gains=gains, **kw)


def _radius_in(err: pytest.ExceptionInfo) -> float:
    return float(re.search(r"\|z\| = ([0-9.]+)", str(err.value)).group(1))


def test_the_pd_limit_is_where_the_hand_loop_crosses_the_unit_circle():
    def r(wd):
        w = 2 * math.pi * wd
        return _hand_radius(w * w, 2 * w, delay=1.0 / 4800)
    assert r(86.5) < 1.0 < r(87.5)


def test_hand_references_agree_with_each_other():
    for wd in (10.0, 57.0, 100.0):
        g = OuterLoopGains(wd_hz=(wd,) * 3)
        assert _hand_radius(g.kp[0], g.kd[0], delay=0.0) == pytest.approx(
            _no_delay_radius(g.kp[0], g.kd[0]), rel=1e-12)


@pytest.mark.parametrize("wd", [80.0, 86.5, 87.5, 100.0])
def test_pd_is_refused_exactly_where_its_hand_derived_loop_is_unstable(wd):
    """The PD's limit with the 5/24 ms delay is 87.03 Hz (hand radius 0.95 at 80, 1.09 at
    100): a joint at 87.5 Hz is refused with its pole's modulus, at 86.5 built."""
    gains = OuterLoopGains(wd_hz=(3.0, wd, 3.0))
    r = _hand_radius(gains.kp[1], gains.kd[1], delay=1.0 / 4800)
    if r < 1.0:
        _build(gains)
    else:
        with pytest.raises(ValueError, match=r"unstable gains: outer_loop='pd'.* while "
                           r"moving: the elbow's loop \(kp = ") as err:
            _build(gains)
        assert _radius_in(err) == pytest.approx(r, rel=1e-5)


def test_the_limit_moves_with_the_delay_and_the_rate():
    """No delay: 100 Hz is stable on a 1 kHz servo (radius 0.93); with half a period of
    delay it is not (1.22); at 500 Hz 55 Hz is not (the 1 kHz servo takes it)."""
    g = OuterLoopGains(wd_hz=(100.0,) * 3)
    assert _no_delay_radius(g.kp[0], g.kd[0]) < 1.0
    _build(g, delay_s=0.0)
    r = _hand_radius(g.kp[0], g.kd[0], delay=0.5e-3)
    assert r > 1.0
    with pytest.raises(ValueError, match="unstable gains") as err:
        _build(g, delay_s=0.5e-3)
    assert _radius_in(err) == pytest.approx(r, rel=1e-5)
    g = OuterLoopGains(wd_hz=(3.0, 3.0, 55.0))
    _build(g)
    r = _hand_radius(g.kp[2], g.kd[2], delay=TC, period=2e-3)
    assert r > 1.0
    with pytest.raises(ValueError, match=r"unstable gains.* at 500 Hz.* the wrist's") as err:
        _build(g, sample_rate_hz=500.0, delay_s=TC)
    assert _radius_in(err) == pytest.approx(r, rel=1e-5)


def test_the_static_integrator_is_checked_at_standstill():
    """Table 6.1's integrator acts only at standstill (its gate): gains stable while moving
    but not with the integrator on are refused, naming the standstill loop; Table 6.1's own
    (with its 120 Hz lowpass) pass."""
    _build(FINAL_GAINS)
    g = OuterLoopGains(wd_hz=(20.0,) * 3, ki=(3e7, 1e6, 1e6))
    r = _hand_radius(g.kp[0], g.kd[0], 3e7, delay=1.0 / 4800)
    assert r > 1.0 and _hand_radius(g.kp[0], g.kd[0], delay=1.0 / 4800) < 1.0
    assert _hand_radius(g.kp[1], g.kd[1], 1e6, delay=1.0 / 4800) < 1.0
    with pytest.raises(ValueError, match=r"at standstill, with the static integrator on: the "
                       r"shoulder's loop \(.*, ki = 3e\+07 1/s\^3\) has a pole") as err:
        _build(g)
    assert _radius_in(err) == pytest.approx(r, rel=1e-5)


@pytest.mark.parametrize("outer_loop", ["pd", "pd_lowpass", "observer_corrector"])
@pytest.mark.parametrize("scale", [0.5, 1.0, 2.0, 4.0])
def test_refusal_equals_the_analysis_layers_rigid_loop_stability(outer_loop, scale):
    """analysis.open_loop composes the loop from Drake's linearised plant (flexible=False,
    perfect model): the builder refuses exactly the gains whose loop it finds unstable."""
    wd = 25.0 * scale
    filt = {"pd": {}, "pd_lowpass": {"lowpass_hz": (4 * wd,) * 3},
            "observer_corrector": {"observer_hz": (1.2 * wd,) * 3,
                                   "corrector_hz": (0.6 * wd,) * 3}}[outer_loop]
    gains = OuterLoopGains(wd_hz=(wd, 0.5 * wd, 1.5 * wd), **filt)
    stable = open_loop([0.0, 0.0, 0.0], outer_loop=outer_loop, gains=gains,
                       flexible=False).closed_loop_stable
    if stable:
        _build(gains, outer_loop)
    else:
        with pytest.raises(ValueError, match=f"unstable gains: outer_loop='{outer_loop}'"):
            _build(gains, outer_loop)


def test_what_the_check_leaves_to_the_run():
    """Not gains: the other inner laws are built whatever the outer loop's gains would do
    on 1/s^2 (their loop is not the double integrator); Table I's gains and Table J.1's
    decentralized ones pass (that loop's own check: the tests below)."""
    from scara_drake.gains import REPORT_GAINS

    for name, g in REPORT_GAINS.items():
        _build(g, name)
    huge = OuterLoopGains(wd_hz=(1e6,) * 3)
    build_closed_loop(outer_loop="pd", motion=1, gains=huge, inner_loop="passivity")
    build_closed_loop(outer_loop="decentralized", motion=1)


def test_an_arms_gains_are_checked_per_joint():
    """An arm's PD on the double integrator (its hardware's rate and delay): the joint
    whose loop is unstable is named; the radius equals the hand-derived one."""
    arm = load_arm(TWO_LINK)
    move = ArmMove(q_start=(0.0, 0.0), q_end=(0.2, 0.1), duration=0.3)
    ok = ArmGains(wd_hz=(20.0, 50.0), zeta=(1.0, 1.0))
    build_closed_loop(plant_params=arm, outer_loop="pd", motion=move, gains=ok, delay_s=2e-4)
    bad = ArmGains(wd_hz=(20.0, 110.0), zeta=(1.0, 1.0))
    w = 2 * math.pi * 110.0
    r = _hand_radius(w * w, 2 * w, delay=2e-4)
    assert r > 1.0
    with pytest.raises(ValueError, match=r"unstable gains: outer_loop='pd' with "
                       f"{arm.joint_names[1]}'s wd_hz = 110") as err:
        build_closed_loop(plant_params=arm, outer_loop="pd", motion=move, gains=bad,
                          delay_s=2e-4)
    assert _radius_in(err) == pytest.approx(r, rel=1e-5)


def test_readmes_statement_is_what_the_library_gives():
    """README (Simulation): the refused example, its pole and the PD's 87 Hz limit."""
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    text = " ".join(readme.split())
    assert "gains=OuterLoopGains(wd_hz=(3, 100, 3)))` raises `ValueError: unstable gains:" \
        in text
    stated = float(re.search(r"while moving: the elbow's loop \(kp = [^)]*\)\) has a pole at "
                             r"\|z\| = ([0-9.]+)`", text).group(1))
    limit = float(re.search(r"the PD's limit at 1 kHz with the 0.21 ms delay is (\d+) Hz",
                            text).group(1))
    with pytest.raises(ValueError, match=r"unstable gains: .* while moving: the elbow's "
                       r"loop \(kp = 394784 1/s\^2, kd = 1256\.64 1/s \(wd = 100 Hz, "
                       r"zeta = 1\)\) has a pole") as err:
        build_closed_loop(outer_loop="pd", motion=1, gains=OuterLoopGains(wd_hz=(3, 100, 3)))
    assert _radius_in(err) == pytest.approx(stated, abs=5e-5)
    _build(OuterLoopGains(wd_hz=(3.0, limit - 0.5, 3.0)))
    with pytest.raises(ValueError, match="unstable gains"):
        _build(OuterLoopGains(wd_hz=(3.0, limit + 0.5, 3.0)))


# ------------------------------------------------------- App. J: the decentralised loop
def _scaled_j1(scale: float):
    from scara_drake.gains import DECENTRALIZED_GAINS, DecentralizedGains
    return DecentralizedGains(kp=tuple(scale * np.asarray(DECENTRALIZED_GAINS.kp)),
                              kd=tuple(scale * np.asarray(DECENTRALIZED_GAINS.kd)))


@pytest.mark.parametrize("scale", [1.0, 1.5, 2.0, 4.0])
def test_decentralized_refusal_equals_the_coupled_rigid_loop_along_the_motion(scale):
    """No decoupler: the loop is the coupled arm M(q)^-1 / s^2 under Table J.1's PD (120 Hz
    lowpass), different at every configuration. The builder refuses a design unstable at
    any of nine configurations along the motion, exactly where analysis.open_loop's
    coupled rigid loop (Drake's linearised plant) is unstable at one of them."""
    from scara_drake.diagrams import DECENTRALIZED_CHECK_POINTS
    from scara_drake.trajectory import resolve_motion

    g = _scaled_j1(scale)
    m = resolve_motion(1)
    qs = np.asarray(m.evaluate(np.linspace(0.0, m.t_end, DECENTRALIZED_CHECK_POINTS))[0])
    stable = all(open_loop(q, outer_loop="decentralized", gains=g,
                           flexible=False).closed_loop_stable for q in qs.reshape(-1, 3))
    if stable:
        build_closed_loop(outer_loop="decentralized", motion=1, gains=g)
    else:
        with pytest.raises(ValueError, match=r"unstable gains: outer_loop='decentralized' "
                           r"with kp = .* at q = \[.*\] deg on the motion has a pole"):
            build_closed_loop(outer_loop="decentralized", motion=1, gains=g)
    # Table J.1 itself is stable; 1.5 times it is not at motion 1's folded elbow and wrist
    assert stable == (scale < 1.5)


def test_decentralized_check_counts_the_amplifiers_gain():
    """Twice Table J.1 through an amplifier delivering half the commanded torque
    (Ktau2dac_amplifier = 2 Ktau2dac_controller) is Table J.1's loop: built."""
    from scara_drake.constants import KTAU2DAC_FINAL

    g = _scaled_j1(2.0)
    with pytest.raises(ValueError, match="unstable gains"):
        build_closed_loop(outer_loop="decentralized", motion=1, gains=g)
    build_closed_loop(outer_loop="decentralized", motion=1, gains=g,
                      ktau2dac_amplifier=tuple(2.0 * np.asarray(KTAU2DAC_FINAL)))


def test_an_unstable_decentralized_design_no_longer_completes_as_a_limit_cycle():
    """The audit's case: 500 Hz, 0.8 ms delay, Table J.1's form with gains 0.1 / 0.06 /
    0.08 and zeros 4 / 4 / 3 Hz completed, its wrist cycling at +-30000 counts held by the
    DAC's saturation; now refused, naming the wrist."""
    from scara_drake.gains import DecentralizedGains

    g = DecentralizedGains.from_table_j1(gain=(0.1, 0.06, 0.08), zero_hz=(4.0, 4.0, 3.0))
    with pytest.raises(ValueError, match=r"unstable gains: .* mostly the wrist's"):
        build_closed_loop(outer_loop="decentralized", motion=1, gains=g,
                          sample_rate_hz=500.0, delay_s=0.8e-3)


def test_decentralized_check_looks_between_the_motions_ends():
    """1.5 times Table J.1 is stable with the elbow at 2.4 rad (and at 2 pi - 2.4, the same
    M(q)) but not folded (pi, the wrist at pi): a move from one to the other through the
    folded configuration starts and ends stable and is refused for its middle."""
    from scara_drake.trajectory import PointToPoint

    g = _scaled_j1(1.5)
    ends = ([0.0, 2.4, math.pi], [0.0, 2 * math.pi - 2.4, math.pi])
    for q in ends:
        assert open_loop(q, outer_loop="decentralized", gains=g,
                         flexible=False).closed_loop_stable
    assert not open_loop([0.0, math.pi, math.pi], outer_loop="decentralized", gains=g,
                         flexible=False).closed_loop_stable
    move = PointToPoint(*ends, 2.0, 2.0)
    with pytest.raises(ValueError, match="unstable gains") as err:
        build_closed_loop(outer_loop="decentralized", motion=move, gains=g)
    q2 = float(re.search(r"at q = \[0\.0, ([0-9.]+), 180\.0\] deg", str(err.value)).group(1))
    assert math.degrees(2.4) + 1.0 < q2 < math.degrees(2 * math.pi - 2.4) - 1.0


def test_readmes_decentralized_statement():
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    text = " ".join(readme.split())
    m = re.search(r"nine configurations along the motion \(([0-9.]+) times Table J\.1's gains "
                  r"is refused: unstable with the elbow and wrist folded\)", text)
    from scara_drake.diagrams import DECENTRALIZED_CHECK_POINTS
    assert DECENTRALIZED_CHECK_POINTS == 9
    with pytest.raises(ValueError, match=r"unstable gains: .* at q = \[[-0-9.]+, 180\.0, "
                       r"180\.0\] deg"):
        build_closed_loop(outer_loop="decentralized", motion=1,
                          gains=_scaled_j1(float(m.group(1))))


# ------------------------------------------------------------ review: per-joint checks
def test_a_static_integrator_on_one_joint_only_is_checked_on_that_joint():
    """ki on the shoulder only: the elbow and wrist keep an integrator state that nothing
    reads (it sits at z = 1 and was refused as 'the outer loop's own dynamics'); only the
    shoulder's standstill loop counts, and its radius is the hand-derived one."""
    from scara_drake.outer_loops import _gains_loop_radii

    g = OuterLoopGains(wd_hz=(20.0,) * 3, ki=(1e6, 0.0, 0.0))
    _build(g)
    _build(FINAL_GAINS.replace(ki=(FINAL_GAINS.ki[0], 0.0, 0.0)))
    moving, still = _gains_loop_radii("pd", g, T, 1.0 / 4800)
    assert still[1] == still[2] == 0.0
    assert still[0] == pytest.approx(_hand_radius(g.kp[0], g.kd[0], 1e6, delay=1.0 / 4800),
                                     rel=1e-9)
    assert moving[0] == pytest.approx(_hand_radius(g.kp[0], g.kd[0], delay=1.0 / 4800),
                                      rel=1e-9)
    with pytest.raises(ValueError, match=r"integrator on: the elbow's loop \(.*ki = 3e\+07"):
        _build(OuterLoopGains(wd_hz=(20.0,) * 3, ki=(0.0, 3e7, 0.0)))


def test_the_message_names_every_unstable_joint_and_its_effective_gains():
    """Equal unstable gains name all three joints; a derivative too weak (Table 6.1's PD in
    counts with the wrist's zero at 300 Hz: kd = 4.2 1/s, zeta 0.024) names the wrist with
    that kd and zeta, not only its wd (which equals Table 6.1's, stable)."""
    with pytest.raises(ValueError) as err:
        _build(OuterLoopGains(wd_hz=(100.0,) * 3))
    text = str(err.value)
    assert all(f"the {j}'s loop (kp = 394784" in text for j in ("shoulder", "elbow", "wrist"))
    g = OuterLoopGains.from_counts_pd(gain=(0.0125, 0.01, 0.0125), zero_hz=(20.0, 15.0, 300.0))
    kp, kd = g.kp[2], g.kd[2]
    assert kd == pytest.approx(kp / (2 * math.pi * 300.0))
    r = _hand_radius(kp, kd, delay=1.0 / 4800)
    assert r > 1.0
    with pytest.raises(ValueError, match=r"the wrist's loop \(kp = 7957\.75 1/s\^2, kd = "
                       r"4\.22172 1/s \(wd = 14\.1976 Hz, zeta = 0\.02366\)\) has a pole") as err:
        _build(g)
    assert "shoulder's" not in str(err.value) and _radius_in(err) == pytest.approx(r, rel=1e-5)


def test_batched_corners_refuse_unstable_gains_before_running():
    """batched.simulate_corners runs build_closed_loop's loop: the same refusal, up front
    (it returned an error-bound stop, or raised from a corner's Drake re-run)."""
    from scara_drake import batched
    from scara_drake.parameters import ScaraParameters

    with pytest.raises(ValueError, match=r"unstable gains: .* the elbow's loop"):
        batched.simulate_corners(1, [ScaraParameters.nominal()], outer_loop="pd",
                                 gains=OuterLoopGains(wd_hz=(3.0, 100.0, 3.0)), duration=0.05)


def test_the_decentralized_message_states_the_amplifiers_gain():
    from scara_drake.constants import KTAU2DAC_FINAL

    with pytest.raises(ValueError, match=r"diag\(Ktau2dac_controller / _amplifier\) = "
                       r"diag\(0\.8, 0\.8, 0\.8\)"):
        build_closed_loop(outer_loop="decentralized", motion=1, gains=_scaled_j1(4.0),
                          ktau2dac_amplifier=tuple(1.25 * np.asarray(KTAU2DAC_FINAL)))
