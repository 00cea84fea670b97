"""The tuners return the 6 dB rule's gains, not the top of their search bracket.

Independent fact: eq. 5.2's PD (backward-difference velocity) on the rigid, perfectly
decoupled joint 1/s^2 behind the hold (no delay) is the loop
L(z) = (kp + kd (1 - 1/z) / T) T^2 (z + 1) / (2 (z - 1)^2), kp = wd^2, kd = 2 zeta wd. It
depends on wd T only, so the wd whose sensitivity peak max |1 / (1 + L)| is 6 dB grows in
proportion to the servo rate. Until 2026-12-24 ``tune`` returned its bracket's top
(8x Table I: pd wd 25.6 / 10.4 / 32 Hz, peaks 1.3-4.4 dB without the modes) and
``equal_bandwidth_gains`` 500 Hz at a servo of 12 kHz and up (peak 4.7 dB at 12 kHz).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake.analysis import tune
from scara_drake.systems.arm_blocks import ArmHardware, equal_bandwidth_gains


def _peak_db(wd_hz: float, rate_hz: float, zeta: float = 1.0) -> float:
    """max |1/(1 + L)| [dB] of the closed form above on a dense log grid to Nyquist."""
    T = 1.0 / rate_hz
    w = 2 * math.pi * wd_hz
    kp, kd = w * w, 2 * zeta * w
    f = np.geomspace(1e-3 * wd_hz, 0.49999 * rate_hz, 200_000)
    z = np.exp(2j * math.pi * f * T)
    L = (kp + kd * (1 - 1 / z) / T) * T * T * (z + 1) / (2 * (z - 1) ** 2)
    return float(20 * np.log10(np.max(np.abs(1 / (1 + L)))))


def test_peak_closed_form_is_six_db_near_wd_t_0_0508():
    # the closed form's own 6 dB point, as a cross-check of the helper: wd T = 0.0508
    assert _peak_db(50.78, 1000.0) == pytest.approx(6.0, abs=0.01)
    assert _peak_db(50.78 * 1.01, 1000.0) > 6.05


@pytest.mark.parametrize("rate_hz", [12_000.0, 20_000.0])
def test_arm_default_gains_meet_the_rule_at_a_fast_servo(rate_hz):
    wd = equal_bandwidth_gains(2, ArmHardware(servo_rate_hz=rate_hz)).wd_hz[0]
    assert wd > 500.0                                   # beyond the former bracket
    assert _peak_db(wd, rate_hz) == pytest.approx(6.0, abs=0.01)
    assert _peak_db(1.01 * wd, rate_hz) > 6.05
    base = equal_bandwidth_gains(2, ArmHardware(servo_rate_hz=1000.0)).wd_hz[0]
    assert wd == pytest.approx(base * rate_hz / 1000.0, rel=1e-4)


def test_tune_without_modes_is_the_rule_not_the_bracket():
    res = tune("pd", flexible=False, configurations={"folded": (0.0, 0.0, 0.0)},
               sample_rate_hz=2000.0, delay_s=0.0)
    for wd, ms in zip(res.gains.wd_hz, res.sensitivity_peak_db, strict=True):
        assert wd > 8 * 4.0                             # above 8x Table I (the old top)
        assert ms == pytest.approx(6.0, abs=1e-3)
        assert _peak_db(wd, 2000.0) == pytest.approx(6.0, abs=0.01)
        assert _peak_db(1.01 * wd, 2000.0) > 6.05


def test_tune_bracket_top_that_meets_the_rule_is_widened_not_returned():
    # a top of 1.2x Table I meets the rule without the modes: the result is still the rule's
    res = tune("pd", flexible=False, configurations={"folded": (0.0, 0.0, 0.0)},
               scale_bounds=(0.5, 1.2), iterations=12, delay_s=0.0)
    assert res.gains.wd_hz[1] == pytest.approx(50.78, rel=2e-3)


@pytest.mark.parametrize("outer_loop", ["pd_lowpass", "observer_corrector"])
def test_arm_filtered_loops_scale_with_the_rate_past_the_old_bracket(outer_loop):
    # the filters sit at fixed multiples of wd, the lowpass is Tustin and the observer's
    # poles exp(p T): the whole loop is a function of wd T, so wd(40 kHz) = 40 wd(1 kHz)
    from scara_drake.systems.arm_outer_loops import tuned_gains
    slow = tuned_gains(outer_loop, 2, 1e-3, 0.0)["wd_hz"][0]
    fast = tuned_gains(outer_loop, 2, 1.0 / 40_000.0, 0.0)["wd_hz"][0]
    assert fast > 500.0
    assert fast == pytest.approx(40.0 * slow, rel=1e-4)
