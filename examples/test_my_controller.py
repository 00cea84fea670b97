"""System-level tests of the custom controller of ``examples/my_controller.py``.

The controller: PD on the measured angle with the observed velocity (no corrector) and a
decoupler fed by the reference state -- the structure of ``scripts/custom_controller.py``.
The tests use the fixtures of the scara-drake pytest plugin (``closed_loop``,
``worst_case_model``) and the assertions of :mod:`scara_drake.testing`; each states the
requirement it checks. Run ``python -m pytest examples/`` (``--scara-quick`` for coarse
analysis grids).
"""

import math

import pytest
from my_controller import MY_GAINS, MY_LOOP, wire_observer_pd

from scara_drake import simulate
from scara_drake.testing import assert_decoupled, assert_loop_margins, assert_tracks
from scara_drake.trajectory import PointToPoint

PI = math.pi
#: Short moves of every joint (0.3 rad at 10 rad/s, 10 rad/s^2, on the 1 ms servo grid),
#: out of the folded and out of the extended configuration.
MOVES = {
    "from folded": PointToPoint((0.0, 0.0, 0.0), (0.3, 0.3, 0.3), v_max=10.0, a_max=10.0,
                                time_grid=1e-3),
    "from extended": PointToPoint((PI, PI, PI), (PI - 0.3, PI - 0.3, PI - 0.3), v_max=10.0,
                                  a_max=10.0, time_grid=1e-3),
}
REPORT_CONFIGURATIONS = ["extended", "folded", "[90,90,-90]", "[45,45,45]"]


@pytest.fixture(params=sorted(MOVES))
def move(request):
    return MOVES[request.param]


def run(loop, move):
    """Simulate the move and one second of settling."""
    return simulate(loop, duration=move.t_end + 1.0)


def test_settles_with_the_worst_case_model(closed_loop, worst_case_model, move):
    """With the 7 % worst-case decoupler model of App. G the run completes (no safety stop)
    and every joint is inside Table 6.4's 50-count band 0.6 s after the move ends."""
    loop = closed_loop(motion=move, model_params=worst_case_model(move.q_end), **MY_LOOP)
    assert_tracks(run(loop, move), settling_time_s=0.6)


def test_no_worse_than_the_shipped_observer_corrector(closed_loop, worst_case_model, move):
    """Dropping the corrector may cost at most 10 % of the shipped observer-corrector's max
    tracking error (same gains, same worst-case model), on every joint."""
    model = worst_case_model(move.q_end)
    shipped = run(closed_loop(outer_loop="observer_corrector", motion=move,
                              model_params=model), move)
    bound = {joint: 1.1 * m["max_error_rad"] for joint, m in shipped.metrics().items()}
    mine = run(closed_loop(motion=move, model_params=model, **MY_LOOP), move)
    assert_tracks(mine, max_error_rad=bound)


def test_meets_the_loop_shaping_rule():
    """Section 4.2: sensitivity peak at most 6 dB in the report's four configurations, and
    at least 40 deg phase margin."""
    assert_loop_margins(REPORT_CONFIGURATIONS, outer_loop=wire_observer_pd, gains=MY_GAINS,
                        min_phase_margin_deg=40.0)


def test_axes_stay_decoupled_where_the_moves_end():
    """App. G: with a 7 % error on every inertial parameter of the decoupler's model the
    other joints stay below the actuated one where the moves end (their worst-case models
    are the ones the tracking tests use)."""
    assert_decoupled({name: m.q_end for name, m in MOVES.items()}, error=0.07)


@pytest.mark.xfail(strict=True, raises=AssertionError,
                   reason="Table I.2's elbow gains (wd = 4 Hz) give about 7 Hz bandwidth, "
                          "short of section 1.1's 10 Hz; strict, so that a fix shows up")
def test_elbow_bandwidth_meets_the_requirement():
    assert_loop_margins(REPORT_CONFIGURATIONS, outer_loop=wire_observer_pd, gains=MY_GAINS,
                        min_bandwidth_hz=10.0)
