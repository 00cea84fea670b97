"""Audit 15 (leftover of audit 14): the vertical axis's moves put their switch times on the
1 ms servo grid (``time_grid``, default SERVO_PERIOD) like the arm's PointToPoint, which
refuses a ``t_start`` off its grid. A vertical move or sequence starting off the grid
shifted every switch by the offset silently (t_start = 0.2 ms: the acceleration's switch
at 0.2 / 556.2 ms, sampled 0.8 ms late by the 1 kHz servo's feed-forward); it is refused
the same way now, naming the argument."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake.vertical import MoveReference, move_reference, sequence_reference

MOVE = (0.05, 0.09, 0.45)


def test_a_move_off_the_grid_is_refused_naming_t_start():
    with pytest.raises(ValueError, match=r"t_start = 0\.0002 s is not a multiple of "
                                         r"time_grid = 0\.001 s"):
        move_reference(*MOVE, t_start=0.0002)
    with pytest.raises(ValueError, match="t_start"):
        MoveReference(*MOVE, t_start=0.0125)


def test_a_sequence_off_the_grid_is_refused_naming_the_argument():
    with pytest.raises(ValueError, match=r"dwell_s = 0\.3002 s is not a multiple"):
        sequence_reference([MOVE, (-0.05, 0.09, 0.45)], dwell_s=0.3002)
    with pytest.raises(ValueError, match=r"t_start = 0\.0005 s is not a multiple"):
        sequence_reference([MOVE], t_start=0.0005)


def test_on_the_grid_or_without_a_grid_the_moves_stand():
    """Round-off of a sum on the grid (0.1 + 0.2) passes; time_grid=None takes any start,
    its switch times where the limits put them."""
    m = move_reference(*MOVE, t_start=0.1 + 0.2)
    assert m.t_start == pytest.approx(0.3)
    s = sequence_reference([MOVE, (-0.05, 0.09, 0.45)], dwell_s=0.1 + 0.2, t_start=0.003)
    assert [round(x.t_start, 9) for x in s.moves] == [0.003, 1.059]   # 0.756 s move
    free = move_reference(*MOVE, t_start=0.0002, time_grid=None)
    v, a = MOVE[1] / MOVE[0], MOVE[2] / MOVE[0]
    assert free.duration == pytest.approx(0.0002 + v / a + 1 / v)   # trapezoid, no grid
    z = free.evaluate(np.array([0.0002 + 1e-9, free.duration]))[0]
    assert z[-1] == pytest.approx(0.05) and abs(z[0]) < 1e-12 and math.isfinite(z[0])


def test_a_move_reference_built_directly_is_checked_as_the_factory_checks_it():
    """Audit 15's left-open: MoveReference(time_grid=0.0) divided by zero in the profile;
    built directly it took a NaN distance or a negative limit too."""
    for kw, match in ((dict(time_grid=0.0), "time_grid"), (dict(time_grid=-1e-3), "time_grid"),
                      (dict(distance_m=math.nan), "distance_m"),
                      (dict(distance_m=0.9), "beyond the 0.88 m stroke"),
                      (dict(v_max=0.0), "v_max"), (dict(a_max=-1.0), "a_max"),
                      (dict(t_start=-1e-3), "t_start")):
        args = {**dict(distance_m=0.1, v_max=0.09, a_max=0.45), **kw}
        with pytest.raises(ValueError, match=match):
            MoveReference(**args)
        with pytest.raises(ValueError, match=match):
            move_reference(args.pop("distance_m"), args.pop("v_max"), args.pop("a_max"),
                           **args)
    m = MoveReference(0.1, 0.09, 0.45, t_start=0.002)
    f = move_reference(0.1, 0.09, 0.45, t_start=0.002)
    assert m == f and type(m.t_start) is float
    z, zd, _ = m.evaluate(m.duration)
    assert z == pytest.approx(0.1) and zd == pytest.approx(0.0, abs=1e-12)


def test_the_grid_refusals_read_in_full_and_the_fields_are_floats():
    with pytest.raises(ValueError) as e:
        MoveReference(0.1, 0.09, 0.45, t_start=0.0005)
    assert str(e.value) == (
        "MoveReference: t_start = 0.0005 s is not a multiple of time_grid = 0.001 s: the "
        "move's switch times would leave the servo grid (the sampled feed-forward is exact "
        "only on it); start on the grid or pass time_grid=None")
    with pytest.raises(ValueError) as e:
        sequence_reference([(0.1, 0.09, 0.45)], dwell_s=0.3002)
    assert str(e.value).startswith("sequence_reference: dwell_s = 0.3002 s is not a multiple")
    assert str(e.value).endswith("; make dwell_s a multiple of 0.001 s or pass time_grid=None")
    m = MoveReference(np.float32(0.25), 1, 2, t_start=0, time_grid=np.float64(0.001))
    assert [type(x) for x in (m.distance_m, m.v_max, m.a_max, m.t_start, m.time_grid)] \
        == [float] * 5
    assert m.distance_m == float(np.float32(0.25))
    z = MoveReference(0.0, 0.09, 0.45)                  # no motion: no profile to plan
    assert z.duration == 0.0 and z.commanded_velocity_zero_time().size == 0
    assert [float(x) for x in z.evaluate(0.3)] == [0.0, 0.0, 0.0]
