"""Survivor tests of systems/arm_outer_loops.py's `check_outer_loop` (review 24,
docs/mutation.md)."""

from __future__ import annotations

import pytest

from scara_drake.systems.arm_outer_loops import check_outer_loop

_TAIL = ("a wiring function's loop is the SCARA's (3 joints behind its decoupler); an Arm's "
         "loop takes outer_loop 'pd', 'pd_lowpass' or 'observer_corrector'")


def _my_wiring(builder, plant, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    raise AssertionError("never wired")


class _Callable:
    def __call__(self, *args):
        raise AssertionError("never wired")


def _refusal(value):
    with pytest.raises(ValueError) as err:
        check_outer_loop(value)
    return str(err.value)


def test_the_refusals_whole_text():
    assert _refusal(_my_wiring) == f"outer_loop '_my_wiring': {_TAIL}"
    assert _refusal(_Callable()) == f"outer_loop '_Callable': {_TAIL}"   # no __name__
    nameless = _Callable()
    nameless.__name__ = ""
    assert _refusal(nameless) == f"outer_loop '_Callable': {_TAIL}"      # an empty one
    assert _refusal("decentralized") == (
        "outer_loop='decentralized': App. J's torque-unit PDs leave an arm's M(q) and "
        "gravity uncompensated; an arm's loop has pd, pd_lowpass, observer_corrector")
    assert _refusal("lead_lag") == ("outer_loop must be one of ('pd', 'pd_lowpass', "
                                    "'observer_corrector') for an arm, got 'lead_lag'")


@pytest.mark.parametrize("name", ["pd", "pd_lowpass", "observer_corrector"])
def test_each_arm_outer_loop_is_returned_as_its_name(name):
    out = check_outer_loop(name)
    assert out == name and type(out) is str
