"""The batched corner simulation (scara_drake.batched) against the Drake diagram, its
reference: every corner's max error per joint, status reason, joint and stop time equal
those of that corner's own ``simulate(build_closed_loop(..., fused=True))``.

Measured on the corners below: trajectories agree to 2e-14 rad, encoder readings and max
errors bit for bit. The tests allow one encoder count (a rounding flip), far inside the
issue's 2 % / 2 counts.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from scara_drake.analysis.decoupling import corner_signs
from scara_drake.batched import (
    BATCHED_OUTER_LOOPS,
    UNMODELLED_OPTIONS,
    simulate_corners,
    unsupported,
)
from scara_drake.constants import RAD_PER_COUNT
from scara_drake.diagrams import build_closed_loop
from scara_drake.gains import REPORT_GAINS
from scara_drake.parameters import REVOLUTE_JOINTS, ScaraParameters
from scara_drake.simulation import simulate
from scara_drake.trajectory import PointToPoint

ERROR = 0.07
#: App. G's 512 sign corners, in time_domain_worst_case's order.
SIGNS = corner_signs()
NOMINAL = ScaraParameters.nominal()
#: Motion 1 with the default 0.05 rad bound (all complete); motion 7 with a 0.03 rad
#: bound, which corners 0 and 300 exceed (elbow, about 0.04 rad) and 85, 411 do not.
CASES = {1: ([170, 255, 480, 511], {}), 7: ([0, 85, 300, 411], {"error_bound_rad": 0.03})}


def _drake(motion, model, duration=None, **options):
    cl = build_closed_loop(outer_loop="observer_corrector", motion=motion, model_params=model,
                           fused=True, **options)
    return simulate(cl, duration)


@pytest.fixture(scope="module")
def references():
    """Per motion: the batched runs and each corner's own Drake run."""
    out = {}
    for motion, (idx, opts) in CASES.items():
        batched = simulate_corners(motion, SIGNS[idx], error=ERROR, **opts)
        drake = [_drake(motion, NOMINAL.perturbed(ERROR, SIGNS[k]), **opts) for k in idx]
        out[motion] = (batched, drake)
    return out


def test_signs_are_app_g_corners():
    assert SIGNS.shape == (512, 9) and np.unique(SIGNS, axis=0).shape[0] == 512
    assert np.all(SIGNS[0] == -1) and np.all(SIGNS[-1] == 1)


@pytest.mark.parametrize("motion", sorted(CASES))
def test_corners_equal_their_drake_runs(references, motion):
    batched, drake = references[motion]
    for k, r in enumerate(drake):
        e = np.max(np.abs(r.error), axis=0)
        np.testing.assert_allclose(batched.max_error_rad[k], e, rtol=0, atol=RAD_PER_COUNT)
        assert batched.reason[k] == r.status.reason
        assert batched.joint[k] == r.status.joint
        assert batched.time[k] == r.status.time
        assert not batched.via_drake[k]


def test_error_bound_corners_stop_as_drake(references):
    batched, drake = references[7]
    stopped = [k for k, r in enumerate(drake) if r.status.reason == "error_bound"]
    assert stopped == [0, 2]                      # corners 0 and 300; 85 and 411 complete
    for k in stopped:
        # the record ends at the first sample beyond the bound: its error is the max
        assert batched.max_error_rad[k][REVOLUTE_JOINTS.index(batched.joint[k])] > 0.03
        assert batched.time[k] == pytest.approx(drake[k].t[-1], abs=0)


def test_trajectory_matches_drake_without_rounding():
    """The plant, delay and controller maths: 1e-12 rad over the whole motion (measured
    1.3e-14) when no encoder or DAC rounding can amplify a last-bit difference."""
    model = NOMINAL.perturbed(ERROR, SIGNS[300])
    r = _drake(1, model, quantize=False, dac=False)
    b = simulate_corners(1, [model], record=True, quantize=False, dac=False)
    assert b.t.size == r.t.size and np.array_equal(b.t, r.t)
    np.testing.assert_allclose(b.q_true[0], r.signals["q_true"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.q[0], r.signals["q"], rtol=0, atol=1e-12)


def test_trajectory_matches_drake_with_rounding():
    model = NOMINAL.perturbed(ERROR, SIGNS[85])
    r = _drake(7, model)
    b = simulate_corners(7, [model], record=True)
    np.testing.assert_allclose(b.q_true[0], r.signals["q_true"], rtol=0, atol=1e-9)
    assert np.max(np.abs(b.q[0] - r.signals["q"])) <= 1.5 * RAD_PER_COUNT


def test_joint_limit_and_divergence_as_drake():
    """Unstable gains: the stopper (same joint and time) and, without the DAC's range and
    with the stop checked once, a run that blows up: that corner is Drake's to decide."""
    g = dataclasses.replace(REPORT_GAINS["observer_corrector"], wd_hz=(11.0, 40.0, 12.5),
                            observer_hz=(12.5, 70.0, 13.0), corrector_hz=(6.25, 35.0, 6.5))
    for opts, check in (({"error_bound_rad": 1e3}, 1.0), ({"dac": False}, 1.0)):
        r = simulate(build_closed_loop(outer_loop="observer_corrector", motion=1, gains=g,
                                       fused=True, **opts), 1.0, check_interval_s=check)
        b = simulate_corners(1, [NOMINAL], gains=g, duration=1.0, check_interval_s=check,
                             record=True, **opts)
        # the record is the corner's own run's, cut where simulate cuts it
        assert np.array_equal(b.q[0, :r.t.size], r.q) and np.all(np.isnan(b.q[0, r.t.size:]))
        assert (b.reason[0], b.joint[0], b.time[0]) == \
            (r.status.reason, r.status.joint, r.status.time)
        np.testing.assert_allclose(b.max_error_rad[0], np.max(np.abs(r.error), axis=0),
                                   rtol=1e-12)
        assert b.via_drake[0] == (r.status.reason == "diverged")
    assert r.status.reason == "diverged"


def test_independent_of_batching_and_reruns():
    """A corner alone, in a batch of 512, and rerun: bit for bit."""
    all_ = simulate_corners(7, SIGNS, error=ERROR, duration=0.25)
    for k in (0, 37, 511):
        alone = simulate_corners(7, SIGNS[[k]], error=ERROR, duration=0.25)
        assert np.array_equal(alone.max_error_rad[0], all_.max_error_rad[k])
    some = simulate_corners(7, SIGNS[[511, 3, 37]], error=ERROR, duration=0.25)
    assert np.array_equal(some.max_error_rad, all_.max_error_rad[[511, 3, 37]])
    again = simulate_corners(7, SIGNS[[511, 3, 37]], error=ERROR, duration=0.25)
    assert np.array_equal(again.max_error_rad, some.max_error_rad)
    # the corners differ from each other: the model error matters at 0.25 s
    assert np.unique(all_.max_error_rad[:, 1]).size > 100


def test_models_or_signs_give_the_same_runs():
    a = simulate_corners(1, SIGNS[[5, 6]], error=ERROR, duration=0.2)
    b = simulate_corners(1, [NOMINAL.perturbed(ERROR, SIGNS[k]) for k in (5, 6)],
                         duration=0.2)
    assert np.array_equal(a.max_error_rad, b.max_error_rad)
    assert len(a) == 2 and a.run(1)[1:] == ("completed", None, None)


@pytest.mark.parametrize("kwargs, match", [
    ({"models": np.ones((3, 8)), "error": ERROR}, r"\(n, 9\)"),
    ({"models": np.ones(9), "error": ERROR}, r"\(n, 9\)"),
    ({"models": np.full((2, 9), math.nan), "error": ERROR}, "finite"),
    ({"models": SIGNS[:2], "error": 1.5}, "error must be"),
    ({"models": SIGNS[:2], "error": math.nan}, "error must be"),
    ({"models": []}, "non-empty"),
    ({"models": NOMINAL}, "non-empty sequence"),
    ({"models": [NOMINAL, 3]}, r"models\[1\]"),
    ({"models": [NOMINAL], "duration": -1.0}, "duration"),
    ({"models": [NOMINAL], "duration": math.nan}, "duration"),
    ({"models": [NOMINAL], "check_interval_s": 0.0}, "check_interval_s"),
    ({"models": [NOMINAL], "outer_loop": "decentralized"}, "outer_loop"),
    ({"models": [NOMINAL], "plant_params": "nominal"}, "plant_params"),
    ({"models": [NOMINAL], "frobnicate": 1}, "frobnicate"),
    ({"models": [NOMINAL], "error_bound_rad": math.nan}, "error_bound_rad"),
    ({"models": [NOMINAL], "inertia_only": True}, "does not model.*inertia_only"),
    ({"models": [NOMINAL], "decoupler_state": "reference"}, "decoupler_state"),
    ({"models": [NOMINAL], "decoupler_backend": "bps"}, "decoupler_backend"),
    ({"models": [NOMINAL], "gains": dataclasses.replace(
        REPORT_GAINS["observer_corrector"], ki=(1.0, 0.0, 0.0))}, "static integrator"),
])
def test_bad_inputs_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        simulate_corners(1, **kwargs)


def test_declared_coverage():
    assert set(BATCHED_OUTER_LOOPS) == {"pd", "pd_lowpass", "observer_corrector"}
    assert "error_bound_rad" not in UNMODELLED_OPTIONS


def test_unsupported_names_what_needs_drake():
    assert unsupported() == [] and unsupported("pd", error_bound_rad=0.01, quantize=False) == []
    assert unsupported(inertia_only=True) == ["inertia_only=True"]
    assert unsupported("decentralized") == ["outer_loop='decentralized'"]
    g = dataclasses.replace(REPORT_GAINS["pd"], ki=(2.0, 0.0, 0.0))
    assert "static integrator" in unsupported("pd", g, vertical="controlled")[1]


def test_progress_after_every_chunk():
    seen = []
    simulate_corners(1, SIGNS[:2], error=ERROR, duration=0.5, check_interval_s=0.2,
                     progress=lambda done, total: seen.append((done, total)))
    assert [d for d, _ in seen] == pytest.approx([0.2, 0.4, 0.5])
    assert all(t == 0.5 for _, t in seen)


def test_slow_servo_rate_integrates_as_simulate():
    """Below 1 kHz ``simulate`` splits each servo period into RK2 steps of at most 1 ms
    (``plant_step_s``); the batched path must too. With one 2 ms step per period the
    trajectories of this 500 Hz run (R1 != R2, a payload) drifted 6e-5 rad apart."""
    plant = NOMINAL.replace(R1=0.25, R2=0.18).with_payload(0.4, 0.1)
    move = PointToPoint([0.2, -0.4, 0.3], [0.9, 0.5, -0.6], v_max=6, a_max=12)
    model = plant.perturbed(ERROR, SIGNS[300])
    opts = {"sample_rate_hz": 500.0, "quantize": False, "dac": False}
    r = simulate(build_closed_loop(outer_loop="observer_corrector", motion=move,
                                   plant_params=plant, model_params=model, fused=True,
                                   **opts), 0.8)
    b = simulate_corners(move, [model], plant_params=plant, duration=0.8, record=True,
                         **opts)
    assert np.array_equal(b.t, r.t)
    np.testing.assert_allclose(b.q_true[0], r.signals["q_true"], rtol=0, atol=1e-12)


def test_record_ends_at_the_stop():
    """``record=True`` keeps a stopped corner's samples up to its stop only (NaN after),
    as ``simulate`` cuts its record; here at 250 Hz, where a period is four RK2 steps."""
    move = PointToPoint([0.2, -0.4, 0.3], [0.9, 0.5, -0.6], v_max=6, a_max=12)
    model = NOMINAL.perturbed(ERROR, SIGNS[0])
    opts = {"sample_rate_hz": 250.0, "error_bound_rad": 2e-3}
    r = simulate(build_closed_loop(outer_loop="observer_corrector", motion=move,
                                   model_params=model, fused=True, **opts), 1.5)
    b = simulate_corners(move, [model], duration=1.5, record=True, **opts)
    assert r.status.reason == "error_bound" and b.reason[0] == r.status.reason
    assert b.time[0] == r.status.time == r.t[-1]
    n = r.t.size
    assert np.all(np.isfinite(b.q[0, :n])) and np.all(np.isnan(b.q[0, n:]))
    assert np.max(np.abs(b.q[0, :n] - r.q)) <= RAD_PER_COUNT


def test_a_substeps_non_finite_flag_is_kept_by_the_later_substeps(monkeypatch):
    """Below 1 kHz the period is split into RK2 steps; a corner flagged non-finite in one
    substep stays flagged when a later substep's plant flags none (None)."""
    import types

    import scara_drake.batched as batched
    s = types.SimpleNamespace(times=np.array([0.0, 2e-3]), plant_step=1e-3, a_plant=None)
    st = types.SimpleNamespace(q=np.zeros((3, 1)), v=np.zeros((3, 1)))
    cof = (np.ones(1),) * 6 + (np.ones(1),)
    flags = iter([np.array([True]), None, None])      # substep 0's midpoint, then nothing

    def plant(q, v, a):
        return cof, np.zeros((3, 1)), next(flags)

    monkeypatch.setattr(batched, "_plant", plant)
    monkeypatch.setattr(batched, "_solve", lambda c, r: np.zeros_like(r))
    got = batched._rk2(s, st, 0, cof, np.zeros((3, 1)), np.zeros((3, 1)))
    np.testing.assert_array_equal(got, [True])
