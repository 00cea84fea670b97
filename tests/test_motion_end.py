"""A motion object's end (trajectory.motion_end): the default run lengths and the settling
start of a user trajectory that starts late and has no ``t_end``.

The reference is the wrapped PointToPoint's own end, t_start + duration (its ``t_end``):
a user object exposing only the planner protocol and ``t_start`` must end there too.
"""

from __future__ import annotations

import pytest

from scara_drake import batched, build_closed_loop, simulate
from scara_drake.analysis.inner_loops import simulate_state_feedback
from scara_drake.gains import REPORT_GAINS
from scara_drake.parameters import ScaraParameters
from scara_drake.simulation import settling_start
from scara_drake.systems.inner_loops import make_inner_loop
from scara_drake.trajectory import PointToPoint, motion_end


class _Late:
    """The planner protocol and ``t_start`` of a PointToPoint, no ``t_end`` and no
    ``commanded_velocity_zero_time``."""

    def __init__(self, inner: PointToPoint):
        self._m = inner
        self.t_start, self.duration = inner.t_start, inner.duration
        self.q_start, self.q_end = inner.q_start, inner.q_end

    def evaluate(self, t):
        return self._m.evaluate(t)

    def reference_trajectory(self, sample_period):
        return self._m.reference_trajectory(sample_period)


INNER = PointToPoint([0.0, 1.0, 0.0], [0.3, 1.2, -0.2], 3.0, 15.0, t_start=0.4)
LATE = _Late(INNER)


def test_the_end_of_a_motion_object():
    assert motion_end(INNER) == INNER.t_end == pytest.approx(0.4 + INNER.duration)
    assert motion_end(LATE) == pytest.approx(INNER.t_end, abs=1e-15)
    assert not hasattr(LATE, "t_end")

    class NoStart:
        duration = 1.25
    assert motion_end(NoStart()) == 1.25
    assert settling_start(LATE) == pytest.approx(INNER.t_end, abs=1e-15)


def test_default_run_lengths_count_from_the_end():
    r = simulate(build_closed_loop(outer_loop="pd", motion=LATE, fused=True))
    assert r.t[-1] == pytest.approx(INNER.t_end + 1.0, abs=1e-3)    # was duration + 1 (0.4 s short)
    assert r.metrics()["shoulder"]["settling_time_s"] is not None
    nominal = ScaraParameters.nominal()
    law = make_inner_loop("computed_torque", nominal, gains=REPORT_GAINS["pd"])
    run = simulate_state_feedback(law, LATE, plant_params=nominal, gains=REPORT_GAINS["pd"])
    assert run.t[-1] == pytest.approx(INNER.t_end + 0.5, abs=1e-3)  # was duration + 0.5
    corners = batched.simulate_corners(LATE, [nominal], outer_loop="pd", record=True)
    assert corners.t[-1] == pytest.approx(INNER.t_end + 1.0, abs=1e-3)
