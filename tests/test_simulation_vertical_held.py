"""The SCARA's controlled vertical axis (``vertical="controlled"``: Table N.1's PD holds the
carriage while the arm moves) has the vertical stage's safety stops in ``simulate``: the
stroke ends, an error bound of its own and the DAC's limit cycle. Until 2026-12-24 the
SCARA's run checked the three revolute joints only: Table N.1's PD at 30 times its gain
swung the carriage +-12 mm with its DAC at +-32767 N for 3 s and the run 'completed'."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake.config import is_loop_config
from scara_drake.diagrams import build_closed_loop
from scara_drake.loop_config import FieldError, HardwareConfig, LoopConfig, VerticalConfig
from scara_drake.simulation import simulate
from scara_drake.systems.vertical import VerticalPdGains


def _run(duration: float = 1.0, *, hardware: HardwareConfig | None = None,
         error_bound_rad: float = 0.05, **vertical):
    cfg = LoopConfig(outer_loop="pd", motion=1, error_bound_rad=error_bound_rad,
                     vertical=VerticalConfig(mode="controlled", **vertical),
                     **({} if hardware is None else {"hardware": hardware}))
    return simulate(build_closed_loop(cfg), duration=duration)


def test_the_default_held_axis_completes_and_stays_at_its_position():
    res = _run()
    z = res.signals["z"][:, 0]
    assert res.status.completed and res.t[-1] == pytest.approx(1.0)
    # the PD with gravity compensation holds 0.44 m within 1 um while the shoulder moves
    assert np.max(np.abs(z - 0.44)) < 1e-6
    counts = res.signals["vertical_dac_counts"][:, 0]
    # the DAC carries the moved mass's weight, 20.5 kg x 9.81 N/kg (1 count = 1 N)
    assert np.median(counts) == pytest.approx(20.5 * 9.81, abs=3.0)


def test_an_unstable_vertical_pd_is_a_limit_cycle_at_the_dac_and_its_record_is_cut():
    res = _run(3.0, gains=VerticalPdGains(gain=30.0))
    st = res.status
    assert (st.reason, st.joint) == ("diverged", "vertical")
    assert "DAC command swung between its limits (-32768 / 32767 counts)" in st.message
    assert 0.5 < st.time < 0.6                   # the rule's 0.5 s hold after the first swing
    assert res.t[-1] == pytest.approx(st.time)
    counts = res.signals["vertical_dac_counts"][:, 0]
    assert np.mean(np.abs(counts) >= 32767) > 0.5   # saturated most of the time


def test_without_the_dac_the_unstable_axis_runs_into_its_error_bound():
    """No DAC (no saturation, no limit-cycle rule): the oscillation grows until the
    carriage leaves 0.44 m by more than the 0.05 m bound (0.062 m at 20 ms); the stop is
    the first sample beyond it (an own reading of the logged positions)."""
    res = _run(3.0, gains=VerticalPdGains(gain=30.0), hardware=HardwareConfig(dac=False))
    st = res.status
    assert (st.reason, st.joint) == ("error_bound", "vertical")
    z = res.signals["z"][:, 0]
    # 20 ms: without the DAC's +-32767 N the force of 30 x Table N.1's gain is unbounded
    assert st.time == pytest.approx(0.02)
    assert abs(z[-1] - 0.44) > 0.05 and np.all(np.abs(z[:-1] - 0.44) <= 0.05)
    assert "exceeded the bound 0.05 m" in st.message


def test_the_bound_is_the_configs_and_the_stop_its_first_sample():
    free = _run(0.3, error_bound_m=1.0)
    dev = np.abs(free.signals["z"][:, 0] - 0.44)
    bound = 0.5 * float(np.max(dev))                 # half the run's largest excursion
    k = int(np.argmax(dev > bound))
    res = _run(0.3, error_bound_m=bound)
    assert (res.status.reason, res.status.joint) == ("error_bound", "vertical")
    assert res.status.time == pytest.approx(free.t[k]) and res.t.size == k + 1
    # the tracking error of the held axis, reference minus position (the vertical stage's)
    assert f"vertical tracking error {0.44 - free.signals['z'][k, 0]:+.4g} m exceeded" \
        in res.status.message


def test_a_stroke_end_stops_the_run():
    """Held at the bottom end (0 m), gravity sags it below the stroke in the first sample:
    the vertical stage's stroke-end stop (simulate_vertical's rule)."""
    res = _run(0.2, position_m=0.0)
    assert (res.status.reason, res.status.joint) == ("joint_limit", "vertical")
    assert res.signals["z"][-1, 0] < 0.0 and "stroke 0..0.88 m" in res.status.message


def test_the_earlier_stop_wins_arm_or_vertical():
    """A tight arm bound stops motion 1 long before the vertical limit cycle (0.5 s)."""
    res = _run(3.0, gains=VerticalPdGains(gain=30.0), error_bound_rad=1e-4)
    assert res.status.reason == "error_bound" and res.status.joint != "vertical"
    assert res.status.time < 0.5


@pytest.mark.parametrize("bad", [0.0, -0.01, math.nan, math.inf, "0.05", True])
def test_a_bad_vertical_bound_is_refused_by_name(bad):
    with pytest.raises(FieldError, match="error_bound_m"):
        VerticalConfig(mode="controlled", error_bound_m=bad)


def test_the_bound_round_trips_and_its_keyword_form():
    cfg = LoopConfig(vertical=VerticalConfig(mode="controlled", error_bound_m=0.02))
    assert LoopConfig.from_dict(cfg.to_dict()) == cfg
    cl = build_closed_loop(outer_loop="pd", motion=1, vertical="controlled",
                           vertical_error_bound_m=0.02)
    assert cl.options.vertical_error_bound_m == 0.02
    # a [vertical] table with only error_bound_m is the vertical command's option
    assert not is_loop_config({"vertical": {"error_bound_m": 0.02}})
    assert is_loop_config({"vertical": {"mode": "controlled", "error_bound_m": 0.02}})


def _swinging_record(n: int = 800):
    """A hand-made record: the shoulder's DAC swings between its limits every 20 ms (a limit
    cycle found at 0.520 s), every joint on its reference, the carriage at 0.44 m."""
    from types import SimpleNamespace

    opts = SimpleNamespace(vertical="controlled", dac=True, error_bound_rad=0.05,
                           vertical_position_m=0.44, vertical_error_bound_m=0.05)
    cl = SimpleNamespace(options=opts, plant_params=SimpleNamespace(q_limit=math.radians(320),
                                                                    z_stroke=0.88))
    counts = np.zeros((n, 3))
    counts[:, 0] = np.where((np.arange(n) // 20) % 2 == 0, 32767, -32768)
    sig = dict(q_true=np.zeros((n, 3)), q=np.zeros((n, 3)), q_ref=np.zeros((n, 3)),
               qdd_ref=np.zeros((n, 3)), dac_counts=counts, z=np.full((n, 1), 0.44),
               vertical_dac_counts=np.zeros((n, 1)))
    return cl, np.arange(n) * 1e-3, sig


def test_a_vertical_stop_at_the_sample_of_the_arms_limit_cycle_is_the_stop():
    """The limit-cycle rule's tie (limit_cycle module: a stopper or an error bound at the
    same sample is the stop) holds across the axes: the carriage beyond its bound at the
    sample where the shoulder's limit cycle is found stops the run as the vertical's
    error_bound, as the elbow's own bound there does. Before, the arm's limit cycle won
    over the vertical's bound ('diverged', shoulder, 0.520 s)."""
    from scara_drake.limit_cycle import DacLimitCycle
    from scara_drake.simulation import _check

    cl, t, sig = _swinging_record()
    st = _check(cl, t, sig, 0, cycle=DacLimitCycle(3), vertical_cycle=DacLimitCycle(1))
    assert (st.reason, st.joint) == ("diverged", "shoulder")
    k = int(round(st.time * 1e3))
    assert k == 520
    sig["q"][k:, 1] = 0.06                           # the arm's own bound at that sample
    st = _check(cl, t, sig, 0, cycle=DacLimitCycle(3), vertical_cycle=DacLimitCycle(1))
    assert (st.reason, st.joint, st.time) == ("error_bound", "elbow", t[k])
    sig["q"][:, 1] = 0.0
    sig["z"][k:, 0] = 0.5                            # the vertical's bound at that sample
    st = _check(cl, t, sig, 0, cycle=DacLimitCycle(3), vertical_cycle=DacLimitCycle(1))
    assert (st.reason, st.joint, st.time) == ("error_bound", "vertical", t[k])
    sig["z"][:, 0] = 0.44
    sig["z"][k + 1:, 0] = 0.5                        # one sample later: the limit cycle
    st = _check(cl, t, sig, 0, cycle=DacLimitCycle(3), vertical_cycle=DacLimitCycle(1))
    assert (st.reason, st.joint, st.time) == ("diverged", "shoulder", t[k])
