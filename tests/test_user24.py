"""Review 24: a control engineer wiring their own controller diagram (findings turned tests)."""

from __future__ import annotations

from pathlib import Path

import pytest

from scara_drake.systems.arm_outer_loops import check_outer_loop

TWO_LINK = Path(__file__).resolve().parents[1] / "sdf" / "two_link.sdf"


def _my_wiring(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    raise AssertionError("never wired")


def test_a_wiring_function_on_an_arm_is_refused_by_its_name_not_its_repr():
    """build_closed_loop(outer_loop=my_fn, plant_params=arm) said "got '<function ...
    at 0x7f...>'"; analysis.open_loop said why. Both now name the function and the reason."""
    with pytest.raises(ValueError) as err:
        check_outer_loop(_my_wiring)
    msg = str(err.value)
    assert "'_my_wiring'" in msg and "0x" not in msg
    assert "SCARA" in msg and "'pd', 'pd_lowpass' or 'observer_corrector'" in msg


def test_a_name_an_arm_lacks_is_still_refused_as_before():
    with pytest.raises(ValueError, match="must be one of .* for an arm, got 'lead_lag'"):
        check_outer_loop("lead_lag")
    assert check_outer_loop("pd") == "pd"


def test_build_closed_loop_refuses_a_wiring_function_on_an_arm_by_name():
    from scara_drake.arm import load_arm
    from scara_drake.diagrams import build_closed_loop
    from scara_drake.systems.arm_blocks import ArmMove

    arm = load_arm(TWO_LINK)
    with pytest.raises(ValueError, match="outer_loop '_my_wiring': a wiring function's loop is "
                                         "the SCARA's") as err:
        build_closed_loop(outer_loop=_my_wiring, motion=ArmMove((0.2, 0.5), (1.0, -0.4), 1.0),
                          plant_params=arm)
    assert "0x" not in str(err.value)
