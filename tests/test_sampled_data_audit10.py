"""Audit 10: sampled-data items against our own references.

* ``make_delay`` accepted any delay although its read-back q(nT - Tc) = q - Tc v + Tc^2/2 a
  assumes the torque held over the last period: refused now from one period on.
* A period or delay given as a string ("1e-3") was taken by ``float()`` in the builders.
(``stop_metrics()``'s jerk-limited windows: tests/test_simulation_stops.py.)
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake import ScaraParameters
from scara_drake.gains import OuterLoopGains
from scara_drake.systems.adaptive import make_adaptive_computed_torque
from scara_drake.systems.arm_outer_loops import controller_model
from scara_drake.systems.hardware import (
    check_period,
    make_delay,
    make_latched_delay,
    make_zoh,
)
from scara_drake.systems.passivity import make_passivity
from scara_drake.systems.pd import make_pd
from scara_drake.systems.plant import make_plant, scara_indices

# ----------------------------------------------------------------- the delay block


def _exact_before(q, v, accels, T, tc):
    """q and v at nT - tc of a joint whose acceleration was accels[-1] on [(n-1)T, nT],
    accels[-2] on [(n-2)T, (n-1)T], ... (piecewise constant), from q, v at nT: integrate
    backwards one interval at a time (our own, exact)."""
    t_left = tc
    for a in reversed(accels):
        h = min(T, t_left)
        q, v = q - v * h + a * h * h / 2, v - a * h
        t_left -= h
        if t_left <= 0:
            break
    return q, v


@pytest.mark.parametrize("T, tc", [(2.5e-4, 2e-4), (1e-3, 1 / 3 * 1e-3), (5e-4, 0.0)])
def test_delay_reads_the_arm_tc_earlier_at_another_period(T, tc):
    """At 4 kHz / 2 kHz / 1 kHz with Tc below the period: the block's reading is the exact
    state at nT - Tc of an arm whose acceleration changed at (n-1)T."""
    plant = make_plant(vertical="clamped")
    ix = scara_indices(plant)
    block = make_delay(plant, delay_s=tc, period=T)
    nq, nv = plant.num_positions(), plant.num_velocities()
    rng = np.random.default_rng(10)
    x, a = rng.uniform(-2, 2, nq + nv), rng.uniform(-30, 30, nv)
    ctx = block.CreateDefaultContext()
    block.GetInputPort("state").FixValue(ctx, x)
    if tc > 0:
        block.GetInputPort("acceleration").FixValue(ctx, a)
    q, v = x[list(ix.q_revolute)], x[nq + np.array(ix.v_revolute)]
    acc = a[list(ix.v_revolute)]
    earlier = -acc + 7.0                      # another acceleration before (n-1)T
    q_ref, v_ref = _exact_before(q, v, [earlier, acc], T, tc)
    np.testing.assert_allclose(block.GetOutputPort("q_true").Eval(ctx), q_ref, rtol=1e-14,
                               atol=1e-15)
    np.testing.assert_allclose(block.GetOutputPort("qd_true").Eval(ctx), v_ref, rtol=1e-14,
                               atol=1e-15)


@pytest.mark.parametrize("T, tc", [(1e-3, 5e-3), (1e-3, 1e-3), (2.5e-4, 1 / 3 * 1e-3)])
def test_delay_of_a_period_or_more_is_refused(T, tc):
    """5 ms at 1 kHz was accepted. What it would have read, against our exact reference:
    after a 30 rad/s^2 step one period before the actuation instant (at rest before),
    q - Tc v + Tc^2/2 a = 2.4e-4 rad (153 counts) where the arm still stood at 0."""
    q_now, v_now, acc = 15.0 * 1e-6, 30.0 * 1e-3, 30.0      # after 1 ms at 30 rad/s^2
    taylor = q_now - 5e-3 * v_now + (5e-3) ** 2 / 2 * acc
    exact, _ = _exact_before(q_now, v_now, [0.0] * 4 + [acc], 1e-3, 5e-3)
    assert exact == pytest.approx(0.0, abs=1e-18)
    assert taylor / (2 * math.pi / 4e6) == pytest.approx(152.8, abs=0.1)
    with pytest.raises(ValueError, match=rf"delay_s = {tc:g} s must lie below the servo "
                                         rf"period = {T:g} s"):
        make_delay(make_plant(vertical="clamped"), delay_s=tc, period=T)


def test_the_closed_loop_passes_its_period_to_the_delay():
    """A 4 kHz loop's delay block is checked against 0.25 ms, not the default 1 ms."""
    from scara_drake.loop_config import HardwareConfig
    with pytest.raises(ValueError, match="delay_s"):
        HardwareConfig(sample_rate_hz=4000.0, delay_s=3e-4)
    hw = HardwareConfig(sample_rate_hz=4000.0, delay_s=2e-4)
    assert hw.period == 2.5e-4


# ----------------------------------------------------------------- string periods

@pytest.mark.parametrize("value", ["1e-3", b"1e-3", True])
def test_a_period_given_as_text_is_refused_naming_it(value):
    """float("1e-3") took these: every builder below accepted the string."""
    g = OuterLoopGains(wd_hz=(10.0, 10.0, 10.0))
    builders = [
        lambda: check_period(value),
        lambda: make_zoh(value),
        lambda: make_latched_delay(1e-4, value),
        lambda: make_pd(g, value),
        lambda: make_passivity(model_params=ScaraParameters.nominal(), period=value,
                               Lambda=10.0, damping_rate=10.0),
        lambda: make_adaptive_computed_torque(model_params=ScaraParameters.nominal(),
                                              period=value, kp=100.0, kd=20.0),
        lambda: controller_model("pd", 100.0, 20.0, value),
        lambda: make_delay(make_plant(vertical="clamped"), delay_s=1e-4, period=value),
    ]
    for build in builders:
        with pytest.raises(ValueError, match=r"period must be a positive number of seconds, "
                                             rf"got {re_escape(repr(value))}"):
            build()


def re_escape(text: str) -> str:
    import re
    return re.escape(text)


@pytest.mark.parametrize("value", ["3e-4", True])
def test_a_delay_given_as_text_is_refused_naming_it(value):
    with pytest.raises(ValueError, match=rf"delay_s .*got {re_escape(repr(value))}"):
        make_delay(make_plant(vertical="clamped"), delay_s=value)
    with pytest.raises(ValueError, match=rf"delay_s .*got {re_escape(repr(value))}"):
        make_latched_delay(value, 1e-3)
