"""Review 28: the off-grid refusals of audits 14 and 15 name the value *and a way out that
exists*. sequence_reference had no time_grid argument, yet its refusal told the user to
"pass time_grid=None" (a TypeError; since session 25 it has one, and the message names
it); MoveSequence's refusal gave no way out at all, and a LoopConfig file's MoveSequence
with an off-grid dwell was reported as ``motion.moves`` (the whole list of moves quoted)
instead of ``motion.dwell``."""

from __future__ import annotations

import pytest

from scara_drake.config import ConfigError
from scara_drake.loop_config import LoopConfig
from scara_drake.trajectory import MoveSequence, PointToPoint, motion
from scara_drake.vertical import sequence_reference

MOVE = (0.05, 0.09, 0.45)


@pytest.mark.parametrize("kw", [dict(dwell_s=0.3002), dict(t_start=0.0005)])
def test_sequence_reference_names_a_way_out_it_takes(kw):
    with pytest.raises(ValueError) as err:
        sequence_reference([MOVE, (-0.05, 0.09, 0.45)], **kw)
    msg = str(err.value)
    assert "a multiple of 0.001 s or pass time_grid=None" in msg
    name = next(iter(kw))
    assert f"{name} = {kw[name]!r} s" in msg
    # the way out named is one the function takes (session 25 gave it a time_grid)
    seq = sequence_reference([MOVE, (-0.05, 0.09, 0.45)], **kw, time_grid=None)
    assert seq.moves[0].time_grid is None and seq.moves[1].time_grid is None


def test_move_sequence_off_the_grid_names_the_way_out():
    m3 = motion(3)
    back = PointToPoint(m3.q_end, m3.q_start, 10.0, 10.0, time_grid=0.001)
    with pytest.raises(ValueError, match=r"dwell = 0\.3002 s") as err:
        MoveSequence([m3, back], dwell=0.3002)
    assert "make dwell" in str(err.value) and "time_grid=None" in str(err.value)


def test_a_config_files_off_grid_dwell_is_named_as_the_dwell():
    p = {"type": "PointToPoint", "q_start": [0, 0, 0], "q_end": [0.5, 0.5, 0.5],
         "v_max": 10, "a_max": 10, "time_grid": 0.001}
    back = dict(p, q_start=[0.5] * 3, q_end=[0, 0, 0])
    with pytest.raises(ConfigError) as err:
        LoopConfig.from_dict({"motion": {"type": "MoveSequence", "moves": [p, back],
                                         "dwell": 0.3002}})
    assert str(err.value).startswith("motion.dwell = 0.3002: MoveSequence: moves[1]")
    # a gap between the moves is still the moves' fault
    with pytest.raises(ConfigError, match=r"^motion\.moves = "):
        LoopConfig.from_dict({"motion": {"type": "MoveSequence",
                                         "moves": [p, dict(back, q_start=[0.4] * 3)]}})
