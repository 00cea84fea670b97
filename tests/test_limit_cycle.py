"""An unstable loop held by the DAC's saturation is a divergence (scara_drake.limit_cycle).

Yardsticks: square waves whose reversal times are known in closed form (the rule's
arithmetic), the same rule fed sample by sample and chunk by chunk (Hypothesis), and loops
whose record shows the oscillation persisting with no stop (the run before the rule
existed: the state machine switched off by an infinite hold). A stable loop that saturates
the DAC during a hard motion must still complete.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import scara_drake.simulation as simulation
from scara_drake import OuterLoopGains, ScaraParameters, build_closed_loop, simulate
from scara_drake.arm import load_arm
from scara_drake.batched import simulate_corners
from scara_drake.constants import DAC_MAX_COUNTS, DAC_MIN_COUNTS
from scara_drake.limit_cycle import LIMIT_CYCLE_GAP_S, LIMIT_CYCLE_HOLD_S, DacLimitCycle
from scara_drake.loop_config import LoopConfig
from scara_drake.parameters import default_sdf_path
from scara_drake.systems.arm_blocks import ArmGains, ArmMove
from scara_drake.trajectory import PointToPoint

T = 1e-3
HI, LO = float(DAC_MAX_COUNTS), float(DAC_MIN_COUNTS)


def _square(f_hz: float, n: int, t0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """A full-scale square wave of f_hz sampled at 1 kHz from t0: +FS for the first half
    period."""
    t = t0 + T * np.arange(n)
    half = round(0.5 / (f_hz * T))
    c = np.where((np.arange(n) // half) % 2 == 0, HI, LO)
    return t, c


def _first_detection(t, c):
    det = DacLimitCycle(1)
    for k in range(t.size):
        if det.update(float(t[k]), np.array([c[k]]))[0]:
            return k, det
    return None, det


def test_rule_constants():
    assert LIMIT_CYCLE_HOLD_S == 0.5 and LIMIT_CYCLE_GAP_S == 0.1


def test_a_full_scale_square_wave_is_found_half_a_second_after_its_first_reversal():
    # 50 Hz: reversals every 10 ms from t = 10 ms; the chain lasts 0.5 s at t = 0.51 s,
    # its 51st reversal
    t, c = _square(50.0, 2000)
    k, det = _first_detection(t, c)
    assert t[k] == pytest.approx(0.51)
    assert det.reversals[0] == 51 and det.first_reversal[0] == pytest.approx(0.01)
    # 3 Hz: a reversal every 1/6 s (<= 2 x 0.1 s apart), each 1 ms after the last limit
    # sample: found at the first reversal at least 0.5 s after the first one (4th, 0.667 s)
    t, c = _square(3.0, 3000)
    half = round(0.5 / (3.0 * T)) * T
    k, det = _first_detection(t, c)
    assert t[k] == pytest.approx(4 * half) and det.reversals[0] == 4


def test_slow_swings_short_chains_and_one_sided_saturation_are_not_limit_cycles():
    # 2 Hz: reversals 0.25 s apart (> 2 x 0.1 s): every one starts a new chain
    t, c = _square(2.0, 5000)
    assert _first_detection(t, c)[0] is None
    # 50 Hz for 0.45 s, then off the limits: the chain never lasts 0.5 s
    t, c = _square(50.0, 2000)
    c = np.where(t < 0.45, c, 0.0)
    assert _first_detection(t, c)[0] is None
    # a hard motion: +FS while accelerating, -FS while braking, twice: 3 reversals
    t = T * np.arange(3000)
    c = np.select([t < 0.3, (t > 0.6) & (t < 0.9), (t > 1.2) & (t < 1.5), t > 1.8],
                  [HI, LO, HI, LO], 0.0)
    assert _first_detection(t, c)[0] is None


def test_a_swing_slower_than_the_gap_breaks_the_chain():
    # alternate single limit samples: 0.1 s apart is a swing, 0.101 s is not
    def pulses(gap):
        n = 12
        t = np.arange(n) * gap
        return t, np.where(np.arange(n) % 2 == 0, HI, LO)

    t, c = pulses(0.1)
    k, det = _first_detection(t, c)
    assert k == 6 and det.reversals[0] == 6         # reversals at 0.1 ... 0.6 s
    assert _first_detection(*pulses(0.101))[0] is None


def test_each_joint_and_column_is_its_own_chain():
    det = DacLimitCycle((3, 2))
    t, c = _square(50.0, 700)
    found_at = None
    for k in range(t.size):
        counts = np.zeros((3, 2))
        counts[1, 0] = c[k]                            # elbow of corner 0 swings
        counts[2, 1] = c[k] if k % 2 else 0.0          # wrist of corner 1: half the samples
        hit = det.update(float(t[k]), counts)
        if hit.any() and found_at is None:
            found_at = (k, np.argwhere(hit).tolist())
    assert found_at[0] == 510 and found_at[1] == [[1, 0]]
    det.select(np.array([1]))
    assert det.sign.shape == (3, 1) and det.reversals[2, 0] > 40


@settings(max_examples=150, deadline=None)
@given(st.lists(st.sampled_from([-1, 1, 0]), min_size=1, max_size=80),
       st.lists(st.integers(1, 6), min_size=1, max_size=30),
       st.lists(st.integers(1, 50), min_size=1, max_size=20))
def test_feeding_chunks_equals_the_sample_by_sample_rule(levels, lengths, chunks):
    """A piecewise-constant record (levels -1 / 0 / +1 held for random numbers of 20 ms
    samples; three joints, shifted copies) fed in random chunks finds the same first limit
    cycle as the rule fed every sample (gap 0.05 s, hold 0.2 s: chains of a few samples
    count): feed() visits only the samples that can change the outcome."""
    seq = np.repeat(np.array(levels), np.resize(np.array(lengths), len(levels)))
    n = seq.size
    counts = np.stack([np.roll(seq, s) for s in (0, 3, 7)], axis=1)
    counts = np.where(counts > 0, HI, np.where(counts < 0, LO, 0.0))
    t = 0.02 * np.arange(n)

    def rule():
        return DacLimitCycle(3, gap_s=0.05, hold_s=0.2)

    ref, expect = rule(), None
    for k in range(n):
        hit = ref.update(float(t[k]), counts[k])
        if hit.any():
            expect = (k, int(np.argmax(hit)))
            break
    det, start, got, i = rule(), 0, None, 0
    while start < n and got is None:
        stop = min(n, start + chunks[i % len(chunks)])
        r = det.feed(t[start:stop], counts[start:stop])
        got = None if r is None else (start + r[0], r[1])
        start, i = stop, i + 1
    assert got == expect
    if expect is None:     # the whole record fed: the same state, swing by swing
        for name in ("sign", "t_hit", "t_rev", "first_reversal", "reversals"):
            np.testing.assert_array_equal(getattr(det, name), getattr(ref, name), name)


def test_the_chunk_check_of_arms_and_the_vertical_stage_leaves_a_tie_to_the_other_stop():
    """simulation.limit_cycle_before: a 50 Hz square wave is found at 0.51 s; a stop at
    that same sample stays the stop, a stop one sample later gives way to the limit cycle
    (found at 0.51 s, 51 swings), no stop: the limit cycle; samples before ``start`` are
    not fed again (a chunk from 0.3 s: a chain starting at 0.31 s, found at 0.81 s)."""
    from scara_drake.simulation import SimulationStatus, limit_cycle_before
    t, c = _square(50.0, 1000)
    counts = c[:, None]
    for t_stop, expect in ((0.51, "error_bound"), (0.511, "diverged"), (None, "diverged")):
        stop = None if t_stop is None else SimulationStatus(False, "error_bound", "j", t_stop)
        got = limit_cycle_before(DacLimitCycle(1), t, counts, 0, stop, ("j",))
        assert got.reason == expect
        if expect == "diverged":
            assert got.time == pytest.approx(0.51) and "51 times from t = 0.0100 s" in got.message
    got = limit_cycle_before(DacLimitCycle(1), t, counts, 300, None, ("j",))
    assert got.time == pytest.approx(0.81)
    assert limit_cycle_before(DacLimitCycle(1), t, counts, 1000, None, ("j",)) is None


def test_bad_rule_settings_and_shapes_are_refused():
    with pytest.raises(ValueError, match="gap_s must be positive"):
        DacLimitCycle(3, gap_s=0.0)
    with pytest.raises(ValueError, match="hold_s"):
        DacLimitCycle(3, hold_s=math.nan)
    with pytest.raises(ValueError, match="low must be below high"):
        DacLimitCycle(3, low=1.0, high=-1.0)
    with pytest.raises(ValueError, match=r"\(samples, 3\)"):
        DacLimitCycle(3).feed(np.zeros(4), np.zeros((4, 2)))


# ----------------------------------------------------------------- closed loops
HEAVY = ScaraParameters.nominal().perturbed(0.4, np.ones(9))     # a model 40 % heavy
FAST_PD = OuterLoopGains(wd_hz=(70.0, 70.0, 70.0))     # stable on the perfect plant


def _without_rule(monkeypatch):
    monkeypatch.setattr(simulation, "DacLimitCycle",
                        lambda n: DacLimitCycle(n, hold_s=math.inf))


def test_an_unstable_loop_held_by_the_dac_diverges_instead_of_completing(monkeypatch):
    cl = build_closed_loop(outer_loop="pd", motion=1, gains=FAST_PD, model_params=HEAVY,
                           flexible=False)
    r = simulate(cl, 2.0)
    st_ = r.status
    assert st_.reason == "diverged" and not st_.completed
    assert "swung between its limits (-32768 / 32767 counts)" in st_.message
    assert "limit cycle" in st_.message and st_.joint in st_.message
    assert r.t[-1] == pytest.approx(st_.time)       # the record ends where it was found
    j = ("shoulder", "elbow", "wrist").index(st_.joint)
    d = r.dac_counts[:, j]
    assert np.sum(np.diff(np.sign(d[np.abs(d) >= HI])) != 0) > 50   # it does swing
    assert all(m["settling_time_s"] is None for m in r.metrics().values())
    # the chunking does not move it
    assert simulate(cl, 2.0, check_interval_s=0.05).status == st_
    # without the rule the same loop completes with the DAC still swinging at the end:
    # the oscillation persists (the fact the rule reports), 1.5 s after the motion
    _without_rule(monkeypatch)
    r2 = simulate(cl, 2.0)
    assert r2.status.completed
    tail = np.abs(r2.dac_counts[r2.t > 1.5, j]) >= HI
    assert tail.mean() > 0.2
    assert r2.metrics()[st_.joint]["settling_time_s"] is None


def test_readmes_limit_cycle_statement(monkeypatch):
    """README (Simulation): the example's stop time and the errors it completed with."""
    text = " ".join((Path(__file__).resolve().parents[1] / "README.md").read_text().split())
    m = re.search(r"is stopped as diverged at ([0-9.]+) s; before this rule a 2 s run "
                  r"completed with max errors of (\d+) / (\d+) / (\d+) counts", text)
    assert "perturbed(0.4, np.ones(9))`, `flexible=False`)" in text
    cl = build_closed_loop(outer_loop="pd", motion=1, gains=FAST_PD, model_params=HEAVY,
                           flexible=False)
    assert float(m.group(1)) == pytest.approx(simulate(cl, 2.0).status.time, abs=5e-4)
    _without_rule(monkeypatch)
    r2 = simulate(cl, 2.0)
    errs = [r2.metrics()[n]["max_error_counts"] for n in ("shoulder", "elbow", "wrist")]
    np.testing.assert_allclose([float(g) for g in m.groups()[1:]], errs, atol=0.6)


def test_a_stable_loop_that_saturates_the_dac_both_ways_completes():
    # the wrist accelerates at 8000 rad/s^2 for 1 rad: +FS then -FS, twice reversed
    m = PointToPoint([0, 1.0, 0], [0, 1.0, 1.0], 100.0, 8000.0)
    r = simulate(build_closed_loop(outer_loop="pd", motion=m, error_bound_rad=1.0), 1.0)
    assert r.status.completed
    d = r.dac_counts[:, 2]
    assert d.max() == HI and d.min() == LO
    assert r.metrics()["wrist"]["settling_time_s"] is not None


def test_a_fast_infeasible_reference_is_not_a_limit_cycle(monkeypatch):
    """30 back-to-back wrist moves of 0.5 rad at 3400 rad/s^2 (extended, observer-corrector,
    rigid) swing the DAC between its limits at each of the reference's own switches. With
    the 0.05 rad bound the wrist's error stops the run first; with a 1 rad bound the stable
    loop completes and every joint settles, because a swing across two phases of the
    reference's acceleration is not the loop's (review 2026-12-24: without the phases it
    was called diverged at 0.522 s, the elbow)."""
    from scara_drake.trajectory import MoveSequence
    a, b = (0.0, math.pi, math.pi), (0.0, math.pi, math.pi + 0.5)
    m = MoveSequence([PointToPoint(a if k % 2 == 0 else b, b if k % 2 == 0 else a, 100.0,
                                   3400.0) for k in range(30)], dwell=0.0)

    def run(bound):
        return simulate(build_closed_loop(outer_loop="observer_corrector", motion=m,
                                          flexible=False, error_bound_rad=bound))

    st_ = run(0.05).status
    assert (st_.reason, st_.joint, st_.time) == ("error_bound", "wrist", pytest.approx(0.021))
    r = run(1.0)
    assert r.status.completed                 # the motion plus 1 s: every joint settles
    settle = [r.metrics()[n]["settling_time_s"] for n in ("shoulder", "elbow", "wrist")]
    np.testing.assert_allclose(settle, [0.253, 0.517, 0.229], atol=0.01)
    d = r.dac_counts[:, 1]
    assert np.sum(np.diff(np.sign(d[np.abs(d) >= HI])) != 0) > 20   # it does swing
    # the same rule blind to the reference's phases calls the stable loop diverged
    monkeypatch.setattr(simulation, "reference_phase", lambda qdd: np.zeros(len(qdd)))
    st_ = run(1.0).status
    assert (st_.reason, st_.joint, st_.time) == ("diverged", "elbow", pytest.approx(0.522))


def test_a_swing_across_two_reference_phases_neither_counts_nor_breaks_the_chain():
    """A 50 Hz full-scale square wave whose reference switches its acceleration every
    0.1 s, on a reversal: those 5 reversals before 0.51 s are the reference's; the chain
    runs on through them and is found at 0.51 s with 46 reversals. A phase switching at
    every reversal: never found. reference_phase codes the joints' signs."""
    t, c = _square(50.0, 2000)
    phase = np.floor(t / 0.1 + 1e-9)             # switches at 0.1, 0.2, ... (reversals)
    det = DacLimitCycle(1)
    found = next(k for k in range(t.size)
                 if det.update(float(t[k]), np.array([c[k]]), phase[k])[0])
    assert t[found] == pytest.approx(0.51) and det.reversals[0] == 46
    det = DacLimitCycle(1)
    flip = np.floor(t / 0.01 + 1e-9) % 2          # a new phase with every half period
    assert not any(det.update(float(t[k]), np.array([c[k]]), flip[k])[0]
                   for k in range(t.size))
    det, start, got = DacLimitCycle(1), 0, None     # feed() passes the phases alike
    while got is None and start < t.size:
        r = det.feed(t[start:start + 77], c[start:start + 77, None], phase[start:start + 77])
        got = None if r is None else start + r[0]
        start += 77
    assert got == found
    from scara_drake.limit_cycle import reference_phase
    codes = reference_phase(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [-1.0, 0.0, 0.0],
                                      [0.0, 2.0, 0.0], [0.0, 0.0, -3.0], [5e-10, 0.0, 0.0]]))
    assert codes.tolist() == [13.0, 14.0, 12.0, 16.0, 4.0, 13.0]
    edge = reference_phase(np.array([[1e-9, 0.0, 0.0], [-1e-9, 0.0, 0.0]]))   # "within"
    assert edge.tolist() == [13.0, 13.0]
    with pytest.raises(ValueError, match=r"\(samples, joints\)"):
        reference_phase(np.zeros((2, 2, 2)))


def test_batched_corners_report_the_limit_cycle_as_simulate_does():
    models = [ScaraParameters.nominal(), HEAVY]
    runs = simulate_corners(1, models, outer_loop="pd", gains=FAST_PD, flexible=False,
                            duration=1.2, record=True)
    for k, model in enumerate(models):
        r = simulate(build_closed_loop(outer_loop="pd", motion=1, gains=FAST_PD,
                                       model_params=model, flexible=False, fused=True), 1.2,
                     check_interval_s=1.0)
        emax, reason, joint, t_stop = runs.run(k)
        assert (reason, joint) == (r.status.reason, r.status.joint)
        assert t_stop == (None if r.status.completed else pytest.approx(r.status.time))
        np.testing.assert_allclose(emax, np.max(np.abs(r.error), axis=0), rtol=1e-9,
                                   atol=1e-12)
        # the record is cut where simulate cuts it (NaN after the stop's sample)
        kept = np.isfinite(runs.q[k]).all(axis=1)
        assert kept.sum() == r.t.size and kept[:r.t.size].all()
        np.testing.assert_allclose(runs.q[k][kept], r.signals["q"], atol=1e-12)
    assert runs.reason == ("completed", "diverged")


def test_batched_corners_check_the_last_samples_command_as_simulate_does():
    """A run that ends on the sample where the limit cycle is found (0.529 s, the README's
    stop): simulate logs and checks the command of its last sample, so the batched path
    must too (it computed no command there, no step following it: 'completed')."""
    d = 0.529
    r = simulate(build_closed_loop(outer_loop="pd", motion=1, gains=FAST_PD,
                                   model_params=HEAVY, flexible=False, fused=True), d)
    assert r.status.reason == "diverged" and r.status.time == pytest.approx(d)
    runs = simulate_corners(1, [HEAVY], outer_loop="pd", gains=FAST_PD, flexible=False,
                            duration=d)
    assert runs.run(0)[1:] == (r.status.reason, r.status.joint, pytest.approx(d))
    np.testing.assert_allclose(runs.max_error_rad[0], np.max(np.abs(r.error), axis=0),
                               rtol=1e-9, atol=1e-12)


def test_a_bound_and_a_limit_cycle_at_the_same_sample_stop_as_the_bound(monkeypatch):
    """A tie: with a hold of 0.477 s the elbow's chain (from 0.028 s) is found at its
    reversal at 0.505 s, the sample where the wrist's error first exceeds 4.41e-3 rad
    (4.420e-3 there, at most 4.406e-3 before). simulate and the batched path both report
    the bound (whole-record chunks and a chunk ending on that sample alike); the rule alone
    stops there too."""
    import scara_drake.batched as batched

    def rule(shape):
        return DacLimitCycle(shape, hold_s=0.505 - 0.028)

    monkeypatch.setattr(simulation, "DacLimitCycle", rule)
    monkeypatch.setattr(batched, "DacLimitCycle", rule)

    def both(bound, check):
        kw = dict(outer_loop="pd", gains=FAST_PD, flexible=False, error_bound_rad=bound)
        r = simulate(build_closed_loop(motion=1, model_params=HEAVY, fused=True, **kw),
                     0.6, check_interval_s=check)
        runs = simulate_corners(1, [HEAVY], duration=0.6, check_interval_s=check, **kw)
        assert runs.run(0)[1:] == (r.status.reason, r.status.joint,
                                   pytest.approx(r.status.time))
        return r.status

    alone = both(0.05, 1.0)                       # the rule alone: found at 0.505 s
    assert (alone.reason, alone.joint, alone.time) == ("diverged", "elbow",
                                                        pytest.approx(0.505))
    for check in (1.0, 0.505):
        st_ = both(4.41e-3, check)
        assert (st_.reason, st_.joint, st_.time) == ("error_bound", "wrist",
                                                      pytest.approx(0.505))


def test_an_arm_held_in_a_limit_cycle_diverges(monkeypatch):
    arm = load_arm(default_sdf_path().with_name("two_link.sdf"))
    move = ArmMove((0.2, 0.5), (1.0, -0.4), 1.0)
    n = len(arm.uncertain_parameters)

    def run(wd, error, check=0.5):
        return simulate(build_closed_loop(LoopConfig(
            outer_loop="pd", motion=move, plant_params=arm,
            model_params=arm.perturbed(error, np.ones(n)),
            gains=ArmGains(wd_hz=(wd, wd), zeta=(1.0, 1.0)))), 2.0, check_interval_s=check)

    bad = run(80.0, 0.3)
    assert bad.status.reason == "diverged" and "swung between its limits" in bad.status.message
    assert bad.t[-1] == pytest.approx(bad.status.time)
    # the rule's state carries over the chunks: 0.05 s chunks find it at the same sample
    assert run(80.0, 0.3, check=0.05).status == bad.status
    assert run(40.0, 0.2).status.completed        # the same model error at half the gains
    _without_rule(monkeypatch)
    r2 = run(80.0, 0.3)                              # it swings on, long after the move
    j = bad.closed_loop.joint_names.index(bad.status.joint)
    assert r2.status.completed
    assert np.mean(np.abs(r2.dac_counts[r2.t > 1.5, j]) >= HI) > 0.1


def test_the_vertical_stage_held_in_a_limit_cycle_diverges(monkeypatch):
    """App. N's PD at 30 times Table N.1's gain: the stage swings at +-32767 N (1 count =
    1 N) inside its stroke and the error bound; Table N.1's own gain holds the step."""
    import scara_drake.vertical as vertical
    from scara_drake.systems.vertical import VerticalPdGains

    def run(gain, check=1.0):
        return vertical.simulate_vertical(vertical.build_vertical_loop(
            "pd", vertical.step_reference(0.01), pd_gains=VerticalPdGains(gain=gain)), 2.0,
            check_interval_s=check)

    bad = run(30.0)
    assert bad.status.reason == "diverged" and bad.status.joint == "vertical"
    assert "swung between its limits" in bad.status.message
    assert bad.t[-1] == pytest.approx(bad.status.time) and 0.5 < bad.status.time < 0.6
    assert run(30.0, check=0.05).status == bad.status    # chunked: the same sample
    assert run(1.0).status.completed
    monkeypatch.setattr(vertical, "DacLimitCycle", lambda n: DacLimitCycle(n, hold_s=math.inf))
    r2 = run(30.0)
    assert r2.status.completed and np.mean(np.abs(r2.dac_counts[r2.t > 1.0]) >= HI) > 0.5


# ------------------------------------------------------ the rule's edges (mutation work)
def test_a_swing_at_2_5_hz_is_the_slowest_that_counts():
    """Reversals exactly 2 x 0.1 s apart continue the chain (the module's 'above 2.5 Hz'
    includes 2.5 Hz): a full-scale 2.5 Hz square wave reverses at 0.2, 0.4, 0.6, 0.8 s and
    is found at its fourth reversal, 0.6 s after its first."""
    t, c = _square(2.5, 2000)
    k, det = _first_detection(t, c)
    assert t[k] == pytest.approx(0.8) and det.reversals[0] == 4
    assert det.first_reversal[0] == pytest.approx(0.2)


def test_a_broken_chain_forgets_its_start_and_count():
    """+FS at 0, -FS at 0.05, +FS at 0.10 (two swings), then -FS only 0.15 s after the last
    limit sample: no swing, the chain is gone (no first reversal, no count, no last
    reversal); +FS 0.05 s later starts a new chain there, it does not continue the old one
    (0.30 - 0.10 = 0.2 s would have)."""
    det = DacLimitCycle(1)
    steps = [(0.0, HI, 0, None), (0.05, LO, 1, 0.05), (0.10, HI, 2, 0.05),
             (0.25, LO, 0, None), (0.30, HI, 1, 0.30)]
    for t, c, n, first in steps:
        found = det.update(t, np.array([c]))
        assert found.dtype == bool and not found.any()
        assert det.reversals[0] == n and isinstance(det.reversals[0], np.integer)
        if first is None:
            assert math.isnan(det.first_reversal[0])
        else:
            assert det.first_reversal[0] == pytest.approx(first)
    assert det.t_rev[0] == pytest.approx(0.30) and det.t_hit[0] == pytest.approx(0.30)


def test_corners_can_be_dropped_before_any_limit_sample():
    """batched drops the corners that stopped (an error bound at the first chunk end)
    before any DAC limit sample: every state array keeps the columns left."""
    det = DacLimitCycle((3, 4))
    det.update(0.0, np.zeros((3, 4)), 13.0)
    det.select(np.array([0, 2]))
    for name in ("sign", "t_hit", "t_rev", "first_reversal", "reversals", "phase_hit"):
        assert getattr(det, name).shape == (3, 2), name
    assert np.all(np.isnan(det.phase_hit))


def test_no_limit_sample_returns_a_boolean_nothing():
    det = DacLimitCycle((3, 2))
    out = det.update(0.0, np.zeros((3, 2)))
    assert out.dtype == bool and out.shape == (3, 2) and not out.any()
    assert det.reversals.dtype.kind == "i"
    # a non-finite count (a diverging run's last sample) is no limit sample either
    nan = np.full((3, 2), np.nan)
    nan[0, 0] = HI
    assert not det.update(0.001, nan).any()
    assert det.sign[0, 0] == 1.0 and np.all(det.sign.ravel()[1:] == 0.0)
    assert DacLimitCycle(0).update(0.0, np.zeros(0)).shape == (0,)


def test_a_zero_hold_and_equal_limits_are_refused():
    with pytest.raises(ValueError, match="hold_s positive"):
        DacLimitCycle(3, hold_s=0.0)
    with pytest.raises(ValueError, match="low must be below high"):
        DacLimitCycle(3, low=5.0, high=5.0)
