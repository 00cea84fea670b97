"""Survivor tests for scara_drake/systems/hardware.py's mutation score of the session's
refusals (check_period, make_delay's period check; docs/mutation.md): what float() cannot
read is the same ValueError as a non-positive period, and the delay's refusal in full."""

from __future__ import annotations

import math

import pytest

from scara_drake.systems.hardware import check_period, make_delay
from scara_drake.systems.plant import make_plant


@pytest.mark.parametrize("value", [None, [1e-3], object(), complex(1e-3, 0.0)])
def test_a_period_float_cannot_read_is_refused_naming_it(value):
    """float(None), float([1e-3]), float(object()) raise TypeError: the period is NaN for
    the check, one ValueError naming the value (not a TypeError from math.isfinite)."""
    with pytest.raises(ValueError) as info:
        check_period(value, "servo period")
    assert str(info.value) == f"servo period must be a positive number of seconds, got {value!r}"


def test_check_period_returns_the_float():
    assert check_period(2.5e-4) == 2.5e-4 and type(check_period(1)) is float
    for bad in (0.0, -1e-3, math.inf, math.nan):
        with pytest.raises(ValueError, match=r"^period must be a positive number of seconds"):
            check_period(bad)


def test_a_delay_of_the_period_is_refused_with_the_read_back_named():
    """Tc = T exactly (0.5 ms at 2 kHz): the whole message, the read-back and its bound."""
    with pytest.raises(ValueError) as info:
        make_delay(make_plant(vertical="clamped"), delay_s=5e-4, period=5e-4)
    assert str(info.value) == (
        "delay_s = 0.0005 s must lie below the servo period = 0.0005 s: the encoder "
        "read-back q - Tc v + Tc^2/2 a assumes the torque held over the last period (a delay "
        "of a period or more is not supported)")
