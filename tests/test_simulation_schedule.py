"""A run of ``duration`` records every servo sample k T <= duration, its last included.

Drake samples at the float products k T, which overshoot a whole number of periods by an
ulp for some k (700 x 1e-3 = 0.7000000000000001): advancing to the duration itself lost
that last sample (``simulate(cl, 0.7)`` ended at 0.699 s with 700 samples, a 0.3 s run at
0.3 s with 301). ``simulation.advance_times`` is the one schedule of every simulator.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from scara_drake import batched, build_closed_loop, simulate
from scara_drake.arm import load_arm
from scara_drake.parameters import ScaraParameters
from scara_drake.simulation import advance_times
from scara_drake.systems.arm_blocks import ArmMove
from scara_drake.vertical import build_vertical_loop, simulate_vertical, step_reference

TWO_LINK = Path(__file__).resolve().parents[1] / "sdf" / "two_link.sdf"

#: Durations a user types: 0.7 and 1.13 overshoot (k T > d by an ulp), 0.3 and 1.1 do not,
#: 0.7005 lies between two samples.
DURATIONS = (0.3, 0.7, 1.1, 1.13, 0.7005)


def _expected_samples(duration: float, period: float) -> int:
    """The samples k = 0 .. floor(d / T) (d a whole number of periods counts its last)."""
    return math.floor(duration / period + 1e-6) + 1


@given(n=st.integers(1, 600_000), rate=st.sampled_from([1000.0, 4000.0, 500.0, 250.0,
                                                        3000.0, 1500.0]),
       check=st.sampled_from([1.0, 0.5, 0.35, 0.1, 7.0, 0.3335, 1e-4]))
@settings(max_examples=300, deadline=None)
def test_the_schedule_ends_on_the_last_sample_a_duration_names(n, rate, check):
    duration, period = n / rate, 1.0 / rate
    ends = advance_times(duration, check, period)
    last = ends[-1]
    # the n-th sample, as Drake times it, lies inside the run; the next one does not
    assert n * period <= last < (n + 1) * period
    assert last == pytest.approx(duration, abs=1e-9)
    assert all(b > a for a, b in zip(ends, ends[1:], strict=False))
    # every other chunk ends exactly on a sample (Drake's k * period), the one at or
    # before the nominal end i * check: the fixed-step integrator is never split
    for t in ends[:-1]:
        k = round(t / period)
        assert t == k * period
        c = max(check, period)
        i = math.ceil(t / c - 1e-9)          # the nominal end i c this sample stands for
        assert i >= 1 and i * c - period < t <= i * c + 1e-9
    if check >= period:      # one chunk per check interval (none lost, none repeated)
        assert len(ends) == math.ceil(duration / check - 1e-12)


def test_the_schedule_keeps_a_duration_between_two_samples_and_chunks_on_samples():
    assert advance_times(0.7, 1.0, 1e-3) == [700 * 1e-3]
    assert 700 * 1e-3 > 0.7                    # why: the ulp this schedule is about
    assert advance_times(0.7005, 1.0, 1e-3) == [0.7005]
    assert advance_times(2.5, 1.0, 1e-3) == [1.0, 2.0, 2.5]
    # a chunk end of 0.35 s is the sample 350 T (0.35000000000000003), not a step before it
    assert advance_times(0.7, 0.35, 1e-3) == [350 * 1e-3, 700 * 1e-3]
    # between samples: the sample before (333 T, 667 T), never a split period
    assert advance_times(0.7005, 0.3335, 1e-3) == [333 * 1e-3, 667 * 1e-3, 0.7005]
    # shorter than a period: one chunk per sample
    assert advance_times(0.004, 1e-4, 1e-3) == [k * 1e-3 for k in (1, 2, 3, 4)]


@pytest.fixture(scope="module")
def scara_loop():
    return build_closed_loop(outer_loop="pd", motion=1)


@pytest.mark.parametrize("duration", DURATIONS)
def test_scara_record_holds_its_last_sample(scara_loop, duration):
    r = simulate(scara_loop, duration)
    n = _expected_samples(duration, scara_loop.period)
    assert r.status.completed
    assert r.t.size == n
    assert r.t[-1] == pytest.approx((n - 1) * scara_loop.period, abs=1e-12)
    assert all(v.shape[0] == n for v in r.signals.values())
    assert np.all(np.isfinite(r.signals["q_ref"][-1]))


@pytest.mark.parametrize("check", [0.35, 0.3335, 0.0015])
def test_the_record_does_not_depend_on_the_check_interval(scara_loop, check):
    """Chunks end on samples (0.35 s = 350 T; 0.3335 s on 333 T; 1.5 ms on every first or
    second sample): the run integrates exactly as in one chunk, bit for bit (a chunk end
    between two samples split the fixed RK2 step there)."""
    one = simulate(scara_loop, 0.7)
    other = simulate(scara_loop, 0.7, check_interval_s=check)
    np.testing.assert_array_equal(one.t, other.t)
    for k in ("q_true", "qd_true", "tau", "u"):
        np.testing.assert_array_equal(one.signals[k], other.signals[k], err_msg=k)


@pytest.mark.parametrize("duration", (0.7, 1.13))
def test_batched_record_equals_drakes_to_the_last_sample(duration):
    nominal = ScaraParameters.nominal()
    runs = batched.simulate_corners(1, [nominal], outer_loop="pd", duration=duration,
                                    record=True)
    ref = simulate(build_closed_loop(outer_loop="pd", motion=1, model_params=nominal,
                                     fused=True), duration)
    assert runs.t.size == ref.t.size == _expected_samples(duration, 1e-3)
    np.testing.assert_array_equal(runs.t, ref.t)
    np.testing.assert_allclose(runs.q_true[0], ref.signals["q_true"], rtol=0, atol=1e-12)


@pytest.mark.parametrize("duration", (0.3, 0.7))
def test_arm_record_holds_its_last_sample(duration):
    arm = load_arm(TWO_LINK)
    loop = build_closed_loop(plant_params=arm, outer_loop="pd",
                             motion=ArmMove(q_start=(0.0, 0.0), q_end=(0.2, 0.1),
                                            duration=0.3))
    r = simulate(loop, duration)
    n = _expected_samples(duration, loop.period)
    assert r.status.completed and r.t.size == n
    assert r.t[-1] == pytest.approx(duration, abs=1e-12)


@pytest.mark.parametrize("duration", (0.3, 0.7))
def test_vertical_record_holds_its_last_sample(duration):
    loop = build_vertical_loop("pd", step_reference(0.002))
    r = simulate_vertical(loop, duration)
    n = _expected_samples(duration, loop.period)
    assert r.status.completed and r.t.size == n
    assert r.t[-1] == pytest.approx(duration, abs=1e-12)


def test_readmes_statement_is_what_the_library_gives(scara_loop):
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    text = " ".join(readme.split())
    m = re.search(r"`simulate\(cl, ([0-9.]+)\)` ends at t = ([0-9.]+) s with (\d+) samples",
                  text)
    r = simulate(scara_loop, float(m.group(1)))
    assert r.t.size == int(m.group(3))
    assert r.t[-1] == pytest.approx(float(m.group(2)), abs=1e-12)


def test_state_feedback_runs_keep_their_last_sample_too():
    """analysis.inner_loops.simulate_state_feedback (a law under exact state feedback)."""
    from scara_drake.analysis.inner_loops import simulate_state_feedback
    from scara_drake.gains import REPORT_GAINS
    from scara_drake.systems.inner_loops import make_inner_loop
    from scara_drake.trajectory import resolve_motion

    nominal = ScaraParameters.nominal()
    law = make_inner_loop("computed_torque", nominal, gains=REPORT_GAINS["pd"])
    run = simulate_state_feedback(law, resolve_motion(1), plant_params=nominal,
                                  gains=REPORT_GAINS["pd"], duration=0.7)
    assert run.t.size == 701 and run.t[-1] == pytest.approx(0.7, abs=1e-12)
