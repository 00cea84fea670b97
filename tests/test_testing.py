"""scara_drake.testing: the assertions pass on designs that meet their bound and fail, with a
message naming joint, configuration, value and bound, on designs that do not; the pytest
plugin's fixtures work in a foreign project (pytester subprocess); bad arguments are named.

Independent references used below:
* an ideal continuous PD (zeta = 1) on 1/s^2: crossover 2.058 wd, phase margin 76.34 deg;
* the servo's phase lag 360 f (T + Tc) (ZOH T/2, backward difference T/2, delay Tc, App. M),
  and the continuous PD loop with those lags as delays for the closed-loop bandwidth;
* the static error of a PD under a constant disturbance: e = -M(q)^-1 tau_d / kp;
* perfect computed torque decouples exactly (App. G with 0 % error);
* Table 6.4's settling time, recomputed from the logged arrays.
"""

from __future__ import annotations

import functools
import math
import os
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
import scipy.optimize
from pydrake.systems.primitives import Integrator

import scara_drake as sd
from scara_drake.analysis import (
    CONFIGURATIONS,
    check_requirements,
    loop_margins,
    open_loop,
    worst_case_decoupling,
    worst_case_model,
)
from scara_drake.diagrams import OuterLoopPorts, wire_outer_loop
from scara_drake.gains import REPORT_GAINS
from scara_drake.testing import (
    assert_decoupled,
    assert_loop_margins,
    assert_requirements,
    assert_tracks,
    settings,
)
from scara_drake.testing.plugin import ClosedLoopFactory, WorstCaseModelFactory, cache_key
from scara_drake.trajectory import MoveSequence, PointToPoint

pytest_plugins = ["pytester"]

ROOT = Path(__file__).resolve().parents[1]
PI = math.pi
T, TC = 1e-3, 5.0 / 24.0 * 1e-3           # servo period, computation delay (App. M)
COUNTS_PER_RAD = 4e6 / (2 * PI)
BAND_RAD = 8e-5                             # Table 6.4's settling band (section 6.4)
MOVE = PointToPoint((0.0, 0.0, 0.0), (0.3, 0.3, 0.3), v_max=10.0, a_max=10.0, time_grid=1e-3)
EXTENDED = (PI, PI, PI)
# ideal continuous PD, zeta = 1, on 1/s^2 (x = f / f_d)
PD_CROSSOVER = math.sqrt(2 + math.sqrt(5))                      # 2.058
PD_PHASE_MARGIN = math.degrees(math.atan(2 * PD_CROSSOVER))     # 76.34 deg


def _numbers(pattern: str, text: str) -> list[float]:
    return [float(x) for x in re.findall(pattern, text)]


def _pd_bandwidth_with_servo_lag(kp: float, kd: float) -> float:
    """-3 dB bandwidth of T = L / (1 + L) for the continuous approximation of the sampled PD
    loop: L = (kp + kd s e^(-sT/2)) e^(-s (T/2 + Tc)) / s^2 (backward difference, ZOH and
    computation delay as pure delays; rigid, perfectly decoupled plant)."""
    f = np.linspace(0.5, 60.0, 120_000)
    s = 2j * np.pi * f
    L = (kp + kd * s * np.exp(-s * T / 2)) * np.exp(-s * (T / 2 + TC)) / s**2
    return float(f[np.argmax(np.abs(L / (1 + L)) < 2**-0.5)])


@pytest.fixture(scope="module")
def tracked():
    """The shipped observer-corrector on a short move, perfect model."""
    loop = sd.build_closed_loop(outer_loop="observer_corrector", motion=MOVE)
    return sd.simulate(loop, duration=MOVE.t_end + 0.5)


# ------------------------------------------------------------------------ assert_tracks
def test_tracks_passes_at_and_fails_just_below_the_measured_max_error(tracked):
    e = np.abs(tracked.q_ref - tracked.q)       # recomputed from the logged arrays
    worst = e.max(axis=0)
    assert_tracks(tracked, max_error_rad=worst, max_error_counts=worst * COUNTS_PER_RAD)
    with pytest.raises(AssertionError) as info:
        assert_tracks(tracked, max_error_rad=0.99 * worst)
    msg = str(info.value)
    assert "3 tracking bound(s) violated" in msg
    for j, joint in enumerate(sd.REVOLUTE_JOINTS):
        line = next(x for x in msg.splitlines() if x.strip().startswith(joint))
        assert f"{worst[j]:.4g} rad" in line and f"max_error_rad = {0.99 * worst[j]:.4g}" in line
        k = int(np.argmax(e[:, j]))
        assert f"at t = {tracked.t[k]:.3f} s" in line
        assert f"q_ref = [{', '.join(f'{math.degrees(v):.1f}' for v in tracked.q_ref[k])}]" \
            in line


def test_tracks_bounds_per_joint_and_joint_selection(tracked):
    worst = np.abs(tracked.error).max(axis=0) * COUNTS_PER_RAD
    assert worst[1] > max(worst[0], worst[2])        # the elbow leads on this move
    with pytest.raises(AssertionError, match=r"elbow: max tracking error .* counts") as info:
        assert_tracks(tracked, max_error_counts={"elbow": worst[1] - 1})
    assert "shoulder" not in str(info.value) and "wrist" not in str(info.value)
    # the same bounds on joints that meet them
    assert_tracks(tracked, max_error_counts=worst[1] - 1, joints=[0, "wrist"])
    assert_tracks(tracked, max_error_counts={"elbow": worst[1] - 1}, joints="shoulder")
    with pytest.raises(AssertionError, match="1 tracking bound"):
        assert_tracks(tracked, max_error_counts=worst[1] - 1)


SETTLE_MOVE = PointToPoint((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), v_max=10.0, a_max=20.0,
                          time_grid=1e-3)


@pytest.fixture(scope="module")
def settling_run():
    """A faster move with the 7 % worst-case decoupler model: every joint leaves the 50-count
    band after the stop and re-enters it (Table 6.4's situation)."""
    model = worst_case_model(SETTLE_MOVE.q_end, 0.07)
    loop = sd.build_closed_loop(outer_loop="observer_corrector", motion=SETTLE_MOVE,
                                model_params=model)
    return sd.simulate(loop, duration=SETTLE_MOVE.t_end + 0.5)


def test_tracks_settling_time_is_table_6_4s(settling_run):
    # the move's commanded velocity is zero from t_end on; the settling time runs from
    # there until |e| stays smaller than 8e-5 rad, recomputed here from the arrays
    tracked, MOVE = settling_run, SETTLE_MOVE  # noqa: N806
    t = tracked.t
    late = (t >= MOVE.t_end - 1e-12)[:, None] & (np.abs(tracked.error) >= BAND_RAD)
    j = int(np.argmax([np.nonzero(late[:, k])[0].max(initial=-1) for k in range(3)]))
    joint = sd.REVOLUTE_JOINTS[j]                      # the joint that settles last
    outside = np.nonzero(late[:, j])[0]
    assert outside.size and outside[-1] < t.size - 1   # it leaves the band and re-enters
    settling = t[outside[-1] + 1] - MOVE.t_end
    assert_tracks(tracked, settling_time_s={joint: settling})
    with pytest.raises(AssertionError) as info:
        assert_tracks(tracked, settling_time_s=0.5 * settling, joints=joint)
    msg = str(info.value)
    assert f"{joint}: settling time {settling:.3f} s" in msg
    assert f"from t = {MOVE.t_end:.3f} s" in msg and "Table 6.4" in msg
    assert "|e| < 8e-05 rad = 50.93 counts" in msg


def test_tracks_unsettled_joint_with_a_static_disturbance():
    """PD, perfect model, no flexible modes, no DAC rounding (its 1/283 N m steps are half
    the disturbance): a constant elbow disturbance leaves the static error
    e = -M^-1 tau_d / kp, outside the 50-count band: never settles."""
    tau_d = np.array([0.0, 0.007, 0.0])
    loop = sd.build_closed_loop(outer_loop="pd", motion=MOVE, flexible=False, dac=False)
    result = sd.simulate(loop, duration=MOVE.t_end + 1.5, disturbance_torque=tau_d)
    plant = sd.make_plant(sd.ScaraParameters.nominal(), vertical="clamped")
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, MOVE.q_end)
    e_static = -np.linalg.solve(plant.CalcMassMatrix(ctx), tau_d) / REPORT_GAINS["pd"].kp
    counts = abs(e_static[1]) * COUNTS_PER_RAD
    assert counts > 100                          # the case is meaningful
    with pytest.raises(AssertionError, match="elbow: did not settle") as info:
        assert_tracks(result, settling_time_s=1.0)
    (reported,) = _numbers(r"\|e\| = (\d+) counts there", str(info.value))
    # the PD's slowest pole (1.3 Hz, zeta 1) has decayed to < 1e-4 after 1.5 s; the encoder
    # rounds to one count
    assert reported == pytest.approx(counts, rel=0.01, abs=1)
    assert_tracks(result, settling_time_s=1.0, joints=["shoulder", "wrist"])


def test_tracks_cannot_judge_settling_before_the_move_ends():
    loop = sd.build_closed_loop(outer_loop="observer_corrector", motion=MOVE)
    short = sd.simulate(loop, duration=0.5 * MOVE.t_end)
    assert_tracks(short, max_error_rad=0.05)
    with pytest.raises(AssertionError, match="cannot judge settling: the record ends"):
        assert_tracks(short, settling_time_s=1.0)


def test_tracks_fails_on_a_safety_stop_with_its_reason():
    loop = sd.build_closed_loop(outer_loop="observer_corrector", motion=MOVE,
                                error_bound_rad=1e-4)
    result = sd.simulate(loop, duration=MOVE.t_end + 0.5)
    assert not result.status.completed
    with pytest.raises(AssertionError, match="did not complete") as info:
        assert_tracks(result)
    msg = str(info.value)
    assert "'error_bound'" in msg and result.status.joint in msg and result.status.message in msg
    assert "brakes clamped" in msg


@pytest.mark.parametrize("kwargs, name", [
    (dict(max_error_rad=-1e-3), "max_error_rad"),
    (dict(max_error_rad=float("nan")), "max_error_rad"),
    (dict(max_error_counts="100"), "max_error_counts"),
    (dict(max_error_counts=(100, 200)), "max_error_counts"),
    (dict(settling_time_s={"knee": 0.1}), "settling_time_s key"),
    (dict(settling_time_s={"elbow": 0.0}), r"settling_time_s\['elbow'\]"),
    (dict(joints="knee"), "joints"),
    (dict(joints=[]), "joints"),
    (dict(joints=3), "joints"),
])
def test_tracks_bad_arguments(tracked, kwargs, name):
    with pytest.raises(ValueError, match=name):
        assert_tracks(tracked, **kwargs)


def test_tracks_needs_a_simulation_result():
    with pytest.raises(ValueError, match="result must be a SimulationResult"):
        assert_tracks({"t": []})


# ------------------------------------------------------------------------ assert_decoupled
def test_decoupled_with_a_perfect_model_and_the_reports_7_percent(monkeypatch):
    # perfect computed torque decouples exactly: any margin holds
    assert_decoupled(EXTENDED, error=0.0, margin_db=100.0)
    # Tables G.1-G.2: 7 % keeps the axes decoupled in the four configurations (corners only:
    # quick, as the report)
    monkeypatch.setattr(settings, "quick", True)
    assert_decoupled(["extended", "folded", "[90,90,-90]", "[45,45,45]"], error=0.07)


def test_decoupling_lost_with_an_unknown_payload(nominal):
    """App. G.2, Table G.3: 0.5 kg at the end effector, unknown to a 5 % decoupler model:
    the wrist answers the shoulder's input as strongly as the shoulder (G13 = G11)."""
    p = nominal
    heavy = p.with_payload(0.5, 0.25)
    with pytest.raises(AssertionError) as info:
        assert_decoupled({"extended": EXTENDED}, error=0.05, plant_params=heavy,
                         model_params=p)
    msg = str(info.value)
    wc = worst_case_decoupling(0.05, EXTENDED, params=heavy, model_params=p,
                               executor="serial", check_interior=False)
    assert wc.margin_db <= 1.0           # Table G.3: 0 dB (-37 vs -37); the decoupling breaks
    assert "in 1 of 1 configuration(s)" in msg and "at extended:" in msg
    assert "the wrist responds to the shoulder input" in msg
    assert f"decoupling margin {wc.margin_db:.1f} dB, bound > 0 dB" in msg
    assert all(f"{name} " in msg for name in sd.INERTIAL_FIELDS)


def test_decoupled_margin_bound_and_configuration_labels(monkeypatch):
    monkeypatch.setattr(settings, "quick", True)
    wc = worst_case_decoupling(0.07, EXTENDED, executor="serial", check_interior=False)
    assert_decoupled("extended", margin_db=wc.margin_db - 0.01)
    with pytest.raises(AssertionError, match=r"at extended q = \[180.0, 180.0, 180.0\] deg"):
        assert_decoupled("extended", margin_db=wc.margin_db + 0.01)


@pytest.mark.parametrize("q, kwargs, name", [
    ("sideways", {}, "unknown configuration"),
    ((1.0, 2.0), {}, "q"),
    ([(0, 0, 0), (0, float("nan"), 0)], {}, r"q\[1\]"),
    ([], {}, "q is empty"),
    (EXTENDED, dict(error=1.5), "error"),
    (EXTENDED, dict(error="7%"), "error"),
    (EXTENDED, dict(margin_db=float("inf")), "margin_db"),
    (EXTENDED, dict(plant_params="nominal"), "plant_params"),
    (EXTENDED, dict(model_params=1.0), "model_params"),
    (EXTENDED, dict(flexible="yes"), "flexible"),
])
def test_decoupled_bad_arguments(q, kwargs, name):
    with pytest.raises(ValueError, match=name):
        assert_decoupled(q, **kwargs)


# ------------------------------------------------------------------------ loop margins
def test_report_pd_sits_at_the_6_db_rule_everywhere():
    """Section 4.2: Table I.1's PD is designed to the 6 dB rule; with the fitted modes it
    is 4 % above the largest PD meeting it (1.3 against 1.25 Hz on the elbow), so its
    peaks lie within 0.25 dB of 6 dB, the elbow's above it in the extended configuration."""
    assert_loop_margins(["extended", "folded", "[90,90,-90]", "[45,45,45]"], outer_loop="pd",
                        sensitivity_peak_db=6.25)
    with pytest.raises(AssertionError, match=r"elbow at extended .* sensitivity peak 6\.22"):
        assert_loop_margins("extended", outer_loop="pd")


def test_a_sensitivity_peak_at_a_flexible_mode_is_not_missed():
    """The true peak of 1/|1 + L(e^{jwT})|, maximised over frequency (bounded search on the
    joint's loop model around its resonance), is what the assertion judges: a bound 0.005
    dB below it fails, naming the joint, one 0.005 dB above passes. Table I.1's PD at the
    extended configuration: elbow 6.22 dB at 79.7 Hz, wrist 5.99 dB at 84.6 Hz, beside
    their 80 / 85 Hz modes (zeta 0.01). The plain 800-point log grid (0.8 % steps) read
    5.44 and 4.71 dB and passed a loop above 6 dB; the resonance grid alone 6.15 and
    5.92 dB."""
    la = open_loop(EXTENDED, outer_loop="pd", freqs_hz=settings.loop_freqs_hz)
    for j, f0 in ((1, 79.66), (2, 84.65)):
        model = la.joints[j].model()

        def neg_peak(f, model=model):
            return 20 * np.log10(abs(1 + complex(np.squeeze(model.frf([f])))))

        best = scipy.optimize.minimize_scalar(neg_peak, bounds=(0.98 * f0, 1.02 * f0),
                                              method="bounded", options={"xatol": 1e-6})
        peak = -best.fun
        grid = loop_margins(la.L[:, j, j], la.freqs_hz)          # the plain grid alone
        assert peak > grid.sensitivity_peak_db + 0.5             # the plain grid's miss
        # open_loop refines between the grid's points (its three largest maxima)
        assert la.joints[j].sensitivity_peak_db == pytest.approx(peak, abs=1e-6)
        joint = sd.REVOLUTE_JOINTS[j]
        with pytest.raises(AssertionError, match=rf"{joint} at extended .* sensitivity peak"):
            assert_loop_margins("extended", outer_loop="pd", sensitivity_peak_db=peak - 0.005)
        try:
            assert_loop_margins("extended", outer_loop="pd", sensitivity_peak_db=peak + 0.005)
        except AssertionError as err:
            assert f"{joint} at extended" not in str(err)


def test_pd_phase_margin_and_crossover_against_the_ideal_pd():
    """Table I.1's PD is below the ideal continuous PD's 76.34 deg phase margin by the
    servo's lag 360 f_c (T + Tc); its crossover is the ideal 2.058 wd."""
    with pytest.raises(AssertionError) as info:
        assert_loop_margins("extended", outer_loop="pd", min_phase_margin_deg=PD_PHASE_MARGIN,
                            sensitivity_peak_db=6.25)
    msg = str(info.value)
    assert "3 bound(s) violated" in msg
    for j, joint in enumerate(sd.REVOLUTE_JOINTS):
        line = next(x for x in msg.splitlines() if x.strip().startswith(joint))
        found = re.search(r"phase margin ([\d.]+) deg at the ([\d.]+) Hz crossover", line)
        pm, fc = float(found.group(1)), float(found.group(2))
        wd = REPORT_GAINS["pd"].wd_hz[j]
        assert fc == pytest.approx(PD_CROSSOVER * wd, rel=0.02)
        # 0.5 deg: the flexible modes' small phase near crossover
        assert pm == pytest.approx(PD_PHASE_MARGIN - 360 * fc * (T + TC), abs=0.5)


def test_sensitivity_peak_failure_names_joint_value_and_frequency():
    # 1.5 x Table I.1's PD: still stable in the extended configuration, every joint > 6 dB
    g = REPORT_GAINS["pd"].replace(wd_hz=tuple(1.5 * w for w in REPORT_GAINS["pd"].wd_hz))
    la = open_loop(EXTENDED, outer_loop="pd", gains=g, freqs_hz=settings.loop_grid_hz(EXTENDED))
    assert la.closed_loop_stable
    with pytest.raises(AssertionError) as info:
        assert_loop_margins("extended", outer_loop="pd", gains=g)
    msg = str(info.value)
    for jl in la.joints:
        m = jl.margins
        found = re.search(rf"{jl.joint} at extended q = \[180.0, 180.0, 180.0\] deg: "
                          r"sensitivity peak ([\d.]+) dB at ([\d.]+) Hz exceeds "
                          r"sensitivity_peak_db = 6 dB", msg)
        peak, where = float(found.group(1)), float(found.group(2))
        # the maximum of 1/|1 + L| over frequency (bounded search, +-2 % about the grid's
        # peak), not the grid's: the resonance grid reads one of these 0.4 dB low
        model, f0 = jl.model(), m.sensitivity_peak_hz
        best = scipy.optimize.minimize_scalar(
            lambda x, model=model: 20 * np.log10(abs(1 + complex(np.squeeze(model.frf([x]))))),
            bounds=(0.98 * f0, 1.02 * f0), method="bounded", options={"xatol": 1e-6})
        assert peak == pytest.approx(-best.fun, abs=0.006)
        assert where == pytest.approx(best.x, rel=1e-3)


def test_unstable_loop_is_named():
    g = REPORT_GAINS["pd"].replace(wd_hz=tuple(4 * w for w in REPORT_GAINS["pd"].wd_hz))
    with pytest.raises(AssertionError, match=r"at folded q = \[0.0, 0.0, 0.0\] deg: the "
                                             r"closed loop is UNSTABLE"):
        assert_loop_margins("folded", outer_loop="pd", gains=g)


def test_bandwidth_floor_against_the_continuous_approximation():
    """Table I.1's PD: the bandwidths in the failure message are those of the continuous
    approximation with the servo's lags (1.5 %: the flexible modes, the approximation)."""
    with pytest.raises(AssertionError) as info:
        assert_loop_margins("extended", outer_loop="pd", min_bandwidth_hz=100.0)
    bws = _numbers(r"closed-loop bandwidth ([\d.]+) Hz is below min_bandwidth_hz = 100",
                   str(info.value))
    g = REPORT_GAINS["pd"]
    approx = [_pd_bandwidth_with_servo_lag(kp, kd) for kp, kd in zip(g.kp, g.kd, strict=True)]
    assert bws == pytest.approx(approx, rel=0.015)


def test_a_wiring_function_is_analysed_like_the_built_in_structure():
    """The built-in observer-corrector, handed in as a wiring function, gives the same loop
    as open_loop: the assertion passes and fails at the same bound with the same values."""
    wiring = functools.partial(wire_outer_loop, outer_loop="observer_corrector")
    gains = REPORT_GAINS["observer_corrector"]
    la = open_loop(EXTENDED, outer_loop="observer_corrector",
                   freqs_hz=settings.loop_grid_hz(EXTENDED))
    peak = max(jl.sensitivity_peak_db for jl in la.joints)
    msgs = []
    for structure in ("observer_corrector", wiring):
        # + 1e-3: the assertion refines the grid's maxima (this broad 14 Hz peak by less)
        assert_loop_margins("extended", outer_loop=structure, gains=gains,
                            sensitivity_peak_db=peak + 1e-3)
        with pytest.raises(AssertionError) as info:
            assert_loop_margins("extended", outer_loop=structure, gains=gains,
                                sensitivity_peak_db=peak - 0.05, min_phase_margin_deg=40.0,
                                min_bandwidth_hz=10.0)
        msgs.append(str(info.value).split("\n", 1)[1])
    assert msgs[0] == msgs[1]
    assert "elbow at extended" in msgs[0] and "closed-loop bandwidth" in msgs[0]


def test_bandwidth_floor_fails_a_loop_slower_than_the_grid():
    """A PD of wd = 0.02 Hz (zeta = 1) on the decoupled 1/s^2: T = (2 wd s + wd^2) /
    (s + wd)^2, whose -3 dB point solves |T(j w)|^2 = (4 x + 1) / (x + 1)^2 = 1/2 with
    x = (w / wd)^2: x = 3 + sqrt 10, w = 2.48 wd = 0.05 Hz, below the loop grid's 0.1 Hz. Its
    bandwidth is far below a 10 Hz floor, which must fail (|T| already below -3 dB at the
    grid's first point was read as 'above the grid' and passed)."""
    wd = 0.02
    bw_ideal = wd * math.sqrt(3 + math.sqrt(10))
    w = 2 * PI * bw_ideal
    T_ideal = abs((2 * 2 * PI * wd * 1j * w + (2 * PI * wd) ** 2) / (1j * w + 2 * PI * wd) ** 2)
    assert T_ideal == pytest.approx(2 ** -0.5, rel=1e-9) and bw_ideal < 0.1
    gains = sd.OuterLoopGains(wd_hz=(wd, wd, wd))
    # the built-in PD and the same PD as a wiring function (the custom loop's path)
    for structure in ("pd", functools.partial(wire_outer_loop, outer_loop="pd")):
        with pytest.raises(AssertionError) as info:
            assert_loop_margins("folded", outer_loop=structure, gains=gains,
                                min_bandwidth_hz=10.0)
        msg = str(info.value)
        assert "3 bound(s) violated" in msg
        for joint in sd.REVOLUTE_JOINTS:
            line = next(x for x in msg.splitlines() if x.strip().startswith(joint))
            found = re.search(r"closed-loop bandwidth ([\d.]+) Hz is below", line)
            assert float(found.group(1)) <= 0.1           # at most the grid's first point
        assert_loop_margins("folded", outer_loop=structure, gains=gains,
                            min_bandwidth_hz=0.01)


def test_phase_margin_bound_counts_every_crossing_of_a_lifted_mode():
    """A slow elbow PD (wd = 3 Hz) in the folded configuration: the lightly damped 80 Hz
    elbow mode lifts |L| through 0 dB twice more above the 6.2 Hz crossover. The loop is
    stable, but python-control's stability_margins on the joint's own open loop (its
    minimum of |PM| over every crossing) finds a margin far below the first crossover's
    70-odd degrees; min_phase_margin_deg between the two must fail, naming that crossing."""
    import control

    gains = sd.OuterLoopGains(wd_hz=(3.0, 3.0, 4.0))
    la = open_loop(CONFIGURATIONS["folded"], outer_loop="pd", gains=gains)
    assert la.closed_loop_stable
    elbow = la.joint("elbow")
    # python-control's margins on a dense FRD of the joint's loop (its 'poly' method gives
    # up on this loop and its own 'frd' grid misses the 0.8 Hz-wide mode); signed: take |PM|
    w = 2 * PI * np.geomspace(0.5, 499.0, 20000)
    _, pm_signed, _, _, wgc, _ = control.stability_margins(control.frd(elbow.to_control(), w))
    pm_ref = abs(pm_signed)
    first = elbow.margins.phase_margin_deg
    assert pm_ref < 30.0 < 60.0 < first          # the crossings the first one hides
    bound = (pm_ref + 60.0) / 2.0
    with pytest.raises(AssertionError) as info:
        assert_loop_margins("folded", outer_loop="pd", gains=gains, sensitivity_peak_db=40.0,
                            min_phase_margin_deg=bound)
    line = next(x for x in str(info.value).splitlines() if x.strip().startswith("elbow"))
    found = re.search(r"phase margin (-[\d.]+) deg \(\|PM\| ([\d.]+) deg\) at the ([\d.]+) Hz "
                      r"crossover", line)
    # the crossing is solved on the exact loop (refine_crossings): -11.758 deg as the dense
    # FRD's to 1e-5 (until 2026-12-24 interpolated on the grid, -14.0: a 3 deg tolerance
    # here let that pass; review 25); shown to 0.1 deg, negative as python-control's
    assert pm_signed < 0 and float(found.group(1)) == pytest.approx(pm_signed, abs=0.051)
    assert float(found.group(2)) == pytest.approx(pm_ref, abs=0.051)
    assert float(found.group(3)) == pytest.approx(wgc / (2 * PI), rel=1e-3)
    assert elbow.margins.phase_margins_deg[1] == pytest.approx(pm_signed, abs=1e-4)
    assert_loop_margins("folded", outer_loop="pd", gains=gains, sensitivity_peak_db=40.0,
                        min_phase_margin_deg=pm_ref - 0.01)


def _returns_nothing(builder, **kwargs):
    return None


def _continuous(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    integ = builder.AddSystem(Integrator(3))
    builder.Connect(q_meas, integ.get_input_port())
    return OuterLoopPorts(command=integ.get_output_port(), q_fb=q_meas, qd_fb=q_meas,
                          signals={})


@pytest.mark.parametrize("kwargs, name", [
    (dict(outer_loop=3), "outer_loop"),
    (dict(outer_loop="pid"), "outer_loop"),
    (dict(outer_loop="pd", gains="fast"), "OuterLoopGains"),
    (dict(outer_loop="pd", sensitivity_peak_db=-6.0), "sensitivity_peak_db"),
    (dict(outer_loop="pd", min_bandwidth_hz=0.0), "min_bandwidth_hz"),
    (dict(outer_loop="pd", min_phase_margin_deg="40"), "min_phase_margin_deg"),
    (dict(outer_loop=_returns_nothing), "OuterLoopPorts"),
    (dict(outer_loop=_continuous), "continuous states"),
])
def test_loop_margins_bad_arguments(kwargs, name):
    with pytest.raises(ValueError, match=name):
        assert_loop_margins("extended", **kwargs)


def test_loop_margins_quick_grid_is_coarse_but_close(monkeypatch):
    fine = settings.loop_freqs_hz
    monkeypatch.setattr(settings, "quick", True)
    coarse = settings.loop_freqs_hz
    assert (fine.size, coarse.size) == (800, 200)
    assert fine[-1] == coarse[-1] < 0.5 / T
    for name in ("extended", "folded"):
        peaks = [[jl.sensitivity_peak_db for jl in open_loop(
            CONFIGURATIONS[name], outer_loop="observer_corrector", freqs_hz=f).joints]
            for f in (fine, coarse)]
        assert np.max(np.abs(np.subtract(*peaks))) < 0.5      # the docs' "fraction of a dB"
    with pytest.raises(ValueError, match="settings.quick"):
        settings.quick = "yes"


# ------------------------------------------------------------------------ requirements
def test_report_observer_corrector_gains_miss_10_hz_at_the_elbow():
    """Table I.2's elbow (wd = 4 Hz): about 7 Hz at [45, 45, 45] deg, the issue's number
    (7.0 Hz with the earlier flexible modes, 6.9 Hz with the fitted ones: the elbow's first
    mode moved from 27 to 80 Hz; within 0.2 Hz of the issue's either way)."""
    rep = check_requirements("observer_corrector")
    bw = rep.min_bandwidth_hz[1]
    assert abs(bw - 7.0) < 0.2
    assert rep.worst_bandwidth_configuration[1] == "[45,45,45]"
    with pytest.raises(AssertionError) as info:
        assert_requirements("observer_corrector")
    msg = str(info.value)
    assert ("requirement 2, bandwidth > 10 Hz: the elbow's closed-loop bandwidth is "
            f"{bw:.1f} Hz at [45,45,45] (q = [45.0, 45.0, 45.0] deg) with the 7 % worst-case "
            "decoupler model"
            ) in msg
    assert "shoulder" not in msg and "wrist" not in msg and "requirement 1" not in msg


def test_report_pd_misses_10_hz_on_every_joint():
    """Table I.1's PD (3.2 / 1.3 / 4 Hz) stays near its perfect-model bandwidth 8.4 / 3.3 /
    10.6 Hz; each configuration's worst-case model changes the loop gain by
    (M^-1 M_hat)_jj, a few 7 % errors: all three joints miss 10 Hz somewhere."""
    with pytest.raises(AssertionError) as info:
        assert_requirements("pd")
    bws = np.array(_numbers(r"closed-loop bandwidth is ([\d.]+) Hz", str(info.value)))
    g = REPORT_GAINS["pd"]
    approx = np.array([_pd_bandwidth_with_servo_lag(kp, kd)
                       for kp, kd in zip(g.kp, g.kd, strict=True)])
    assert bws.shape == (3,) and np.all(bws / approx > 0.8) and np.all(bws / approx < 1.02)


def test_doubled_elbow_gains_meet_the_requirements():
    # wd = 8 Hz on the elbow (twice Table I.2): the rule of 6 dB still holds (docs example)
    g = REPORT_GAINS["observer_corrector"].replace(
        wd_hz=(11.0, 8.0, 12.5), observer_hz=(12.5, 14.0, 13.0), corrector_hz=(6.25, 7.0, 6.5))
    assert_requirements("observer_corrector", g)


@pytest.mark.parametrize("structure, gains, name", [
    (wire_outer_loop, None, "'wire_outer_loop' is not a wiring function"),   # outer_loop=
    (3.0, None, "or a wiring function, got 3.0"),
    ("pid", None, "outer_loop"),
    ("pd", REPORT_GAINS["observer_corrector"].wd_hz, "OuterLoopGains"),
])
def test_requirements_bad_arguments(structure, gains, name):
    with pytest.raises(ValueError, match=name):
        assert_requirements(structure, gains)


def test_requirements_bad_keyword_is_check_requirements_refusal():
    with pytest.raises(ValueError, match="min_bandwidth_hz must be a positive number"):
        assert_requirements("pd", min_bandwidth_hz="10")


def rebuilt_pd(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    """The library's PD (eq. 5.2, backward-difference velocity) from its own blocks."""
    from scara_drake.systems.pd import make_pd
    from scara_drake.systems.velocity import make_differentiator
    diff = builder.AddSystem(make_differentiator(period))
    builder.Connect(q_meas, diff.GetInputPort("q"))
    pd = builder.AddSystem(make_pd(gains, period))
    for name, src in (("q_ref", q_ref), ("qd_ref", qd_ref), ("qdd_ref", qdd_ref),
                      ("q", q_meas), ("qd", diff.GetOutputPort("qd"))):
        builder.Connect(src, pd.GetInputPort(name))
    return OuterLoopPorts(command=pd.GetOutputPort("u"), q_fb=q_meas,
                          qd_fb=diff.GetOutputPort("qd"), signals={})


def _requirement_failures(structure, gains, **kw):
    with pytest.raises(AssertionError) as info:
        assert_requirements(structure, gains, **kw)
    head, *lines = str(info.value).split("\n")
    return head, [line.strip() for line in lines]


def test_a_wiring_function_fails_the_requirements_exactly_as_the_named_pd():
    """Table I.1's PD rebuilt as a wiring function: the same failures, word for word (all
    three joints below 10 Hz with the 7 % worst-case model), only the name differs."""
    g = REPORT_GAINS["pd"]
    head, mine = _requirement_failures(rebuilt_pd, g)
    named_head, named = _requirement_failures("pd", g)
    assert head == "rebuilt_pd with the given gains misses the requirements of section 1.1:"
    assert named_head == "pd with the given gains misses the requirements of section 1.1:"
    assert mine == named and len(mine) == 3
    assert all("bandwidth > 10 Hz" in line for line in mine)
    # an elbow at 150 Hz on the 1 kHz servo: unstable, named as for "pd"
    fast = g.replace(wd_hz=(3.2, 150.0, 4.0))
    cfg = {"folded": CONFIGURATIONS["folded"]}
    _, mine = _requirement_failures(rebuilt_pd, fast, configurations=cfg)
    assert mine == _requirement_failures("pd", fast, configurations=cfg)[1] == [
        "requirement 2: the closed loop is UNSTABLE at folded (q = [0.0, 0.0, 0.0] deg) "
        "with the 7 % worst-case decoupler model"]


def test_a_wiring_function_passes_the_requirements_where_the_named_pd_does():
    """wd = 4.5 Hz on every joint, rigid loop (flexible=False, a check_requirements keyword):
    about 10.9 / 11.1 / 11.2 Hz, both pass; a 12 Hz floor fails both with the same text."""
    g = REPORT_GAINS["pd"].replace(wd_hz=(4.5, 4.5, 4.5))
    assert check_requirements("pd", g, flexible=False, freqs_hz=settings.loop_freqs_hz).passed
    assert_requirements("pd", g, flexible=False)
    assert_requirements(rebuilt_pd, g, flexible=False)
    _, mine = _requirement_failures(rebuilt_pd, g, flexible=False, min_bandwidth_hz=12.0)
    _, named = _requirement_failures("pd", g, flexible=False, min_bandwidth_hz=12.0)
    assert mine == named and len(mine) == 3
    assert all(line.startswith("requirement 2, bandwidth > 12 Hz: the ") for line in mine)



def test_requirements_of_an_arm_name_its_configurations():
    """plant_params an Arm (check_requirements' keyword): its own configurations and joints;
    a 150 Hz shoulder on the 1 kHz servo is unstable in both."""
    from scara_drake.arm import load_arm
    from scara_drake.systems.arm_blocks import ArmGains

    arm = load_arm(str(Path(sd.__file__).resolve().parents[1] / "sdf" / "two_link.sdf"))
    cfgs = {"zero": np.zeros(2), "b": np.radians([0.0, 90.0])}
    assert_requirements("pd", ArmGains((5.0, 5.0), (1.0, 1.0)), plant_params=arm,
                        configurations=cfgs)
    _, lines = _requirement_failures("pd", ArmGains((150.0, 60.0), (1.0, 1.0)),
                                     plant_params=arm, configurations=cfgs, error=0.05)
    assert lines == [f"requirement 2: the closed loop is UNSTABLE at {c} (q = {q}) with the "
                     "5 % worst-case decoupler model"
                     for c, q in (("zero", "[0.0, 0.0] deg"), ("b", "[0.0, 90.0] deg"))]

# ------------------------------------------------------------------------ plugin, in-process
def test_cache_key_by_value():
    p1, p2 = sd.ScaraParameters.nominal(), sd.ScaraParameters.nominal()
    m1 = PointToPoint((0, 0, 0), (0.3, 0.3, 0.3), v_max=10, a_max=10)
    m2 = PointToPoint(np.zeros(3), [0.3, 0.3, 0.3], v_max=10.0, a_max=10.0)
    assert cache_key(dict(outer_loop="pd", motion=m1, plant_params=p1)) == \
        cache_key(dict(outer_loop="pd", motion=m2, plant_params=p2))
    assert cache_key(dict(motion=m1, plant_params=p1)) != \
        cache_key(dict(motion=m1, plant_params=p1.replace(m1=5.0)))
    assert cache_key(dict(motion=MoveSequence([m1]))) == cache_key(dict(motion=MoveSequence([m2])))
    assert cache_key(dict(quantize=True)) != cache_key(dict(quantize=1))
    assert cache_key(dict(outer_loop="pd", meshcat=object())) is None
    assert cache_key(dict(outer_loop="pd", motion=Integrator(3))) is None      # Drake object


class _MutableMove:
    """A motion whose target the test changes in place."""

    def __init__(self, move):
        self.move = move

    def evaluate(self, t):
        return self.move.evaluate(t)

    def reference_trajectory(self, *a, **k):
        return self.move.reference_trajectory(*a, **k)

    @property
    def duration(self):
        return self.move.duration


def test_closed_loop_factory_caches_copies_and_sees_changes():
    factory = ClosedLoopFactory()
    a = factory(outer_loop="pd", motion=MOVE, flexible=False)
    b = factory(outer_loop="pd", motion=MOVE, flexible=False)
    assert factory.cache_info() == {"hits": 1, "misses": 1, "uncached": 0, "size": 1}
    assert a is not b and a.diagram is b.diagram
    a.signal_slices.clear()
    a.outer_loop = "changed"
    c = factory(outer_loop="pd", motion=MOVE, flexible=False)
    assert c.signal_slices and c.outer_loop == "pd"
    # runs on one shared diagram do not see each other (one context per run)
    r1, r2 = sd.simulate(b, duration=0.2), sd.simulate(c, duration=0.2)
    np.testing.assert_array_equal(r1.q, r2.q)
    np.testing.assert_array_equal(r1.q, sd.simulate(factory.fresh(
        outer_loop="pd", motion=MOVE, flexible=False), duration=0.2).q)
    # an argument changed in place after the build gets a new build
    mm = _MutableMove(MOVE)
    d = factory(outer_loop="pd", motion=mm, flexible=False)
    mm.move = PointToPoint((0, 0, 0), (-0.3, 0.3, 0), v_max=10, a_max=10, time_grid=1e-3)
    e = factory(outer_loop="pd", motion=mm, flexible=False)
    assert e.diagram is not d.diagram and factory.cache_info()["misses"] == 3


def test_closed_loop_factory_limits_and_errors():
    factory = ClosedLoopFactory(maxsize=1)
    factory(outer_loop="pd", motion=MOVE)
    factory(outer_loop="pd_lowpass", motion=MOVE)
    assert factory.cache_info()["size"] == 1
    with pytest.raises(ValueError, match="outer_loop"):
        factory(outer_loop="pid", motion=MOVE)
    assert factory.cache_info()["size"] == 1
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="maxsize"):
            ClosedLoopFactory(maxsize=bad)


def test_worst_case_model_factory():
    factory = WorstCaseModelFactory()
    m = factory(EXTENDED)
    assert m == worst_case_model(EXTENDED, 0.07) and factory(list(EXTENDED), 0.07) is m
    assert m != sd.ScaraParameters.nominal()
    with pytest.raises(ValueError, match="q must be 3"):
        factory((0.0, 1.0))
    with pytest.raises(ValueError, match="params"):
        factory(EXTENDED, 0.07, "nominal")


# ------------------------------------------------------------------------ plugin, subprocess
_PROBE = '''
from scara_drake import ClosedLoop, ScaraParameters
from scara_drake.testing import settings


def test_probe(scara_params, worst_case_model, closed_loop, pytestconfig):
    assert isinstance(scara_params, ScaraParameters) and scara_params.m1 == 5.039
    assert settings.quick is pytestconfig.getoption("scara_quick")
    model = worst_case_model((3.14159, 3.14159, 3.14159))
    assert isinstance(model, ScaraParameters) and model != scara_params
    hits = closed_loop.cache_info()["hits"]
    a = closed_loop(outer_loop="pd", motion=1)
    b = closed_loop(outer_loop="pd", motion=1)
    assert isinstance(a, ClosedLoop) and a is not b and a.diagram is b.diagram
    assert closed_loop.cache_info()["hits"] == hits + 1
'''


def _docs_example() -> str:
    text = (ROOT / "docs" / "testing.md").read_text()
    after = text.split("tests/test_my_design.py", 1)[1]
    return after.split("```python\n", 1)[1].split("```", 1)[0]


@pytest.fixture
def foreign_project(pytester, monkeypatch, tmp_path):
    """A project folder outside the repository that sees this checkout's scara_drake and,
    like after `pip install`, its pytest11 entry point (a dist-info written from
    pyproject.toml)."""
    eps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["entry-points"]
    site = tmp_path / "site"
    dist = site / "scara_drake_checkout-0.0.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: scara-drake-checkout\n"
                                   "Version: 0.0\n")
    (dist / "entry_points.txt").write_text(
        "[pytest11]\n" + "".join(f"{k} = {v}\n" for k, v in eps["pytest11"].items()))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(ROOT), str(site)]))
    for var in ("PYTEST_DISABLE_PLUGIN_AUTOLOAD", "PYTEST_ADDOPTS", "PYTEST_PLUGINS"):
        monkeypatch.delenv(var, raising=False)
    pytester.makepyfile(test_probe=_PROBE)
    return pytester


def test_plugin_entry_point_gives_fixtures_to_a_foreign_project(foreign_project):
    """The docs' example file and a probe run by pytest from an unrelated folder: the
    fixtures come from the entry point alone; --scara-quick reaches the settings."""
    foreign_project.makepyfile(test_my_design=_docs_example())
    res = foreign_project.runpytest_subprocess("--scara-quick")
    res.assert_outcomes(passed=7)
    res.stdout.fnmatch_lines(["scara-drake: quick analysis grids (--scara-quick)"])


def test_plugin_loaded_twice_registers_once(foreign_project):
    # the entry point and an explicit -p (as our pyproject's addopts) together
    res = foreign_project.runpytest_subprocess("-p", "scara_drake.testing.plugin")
    res.assert_outcomes(passed=1)
    res.stdout.no_fnmatch_line("*quick analysis grids*")
