"""The studies' notes state what they computed: off the defaults (another model error, a
perfect model, other gains) a note must not keep claiming the default's 7 % worst case or
Table 6.1's gains. Table 6.4's entries are recomputed from the run's own record."""

from __future__ import annotations

import math

import numpy as np

from scara_drake import studies
from scara_drake.constants import COUNTS_PER_RAD
from scara_drake.gains import FINAL_GAINS


def _by_hand(run, t_stop: float, joint: int) -> tuple[float, float | None]:
    """Max |e| [counts] and Table 6.4's settling time [s]: from t_stop until |e| stays
    smaller than 8e-5 rad (section 6.4; None if it is outside at the end)."""
    e = np.abs(run.error[:, joint]) * COUNTS_PER_RAD
    after = run.t >= t_stop - 1e-12
    outside = np.nonzero(after & (e >= 8e-5 * COUNTS_PER_RAD))[0]
    if outside.size == 0:
        return float(e.max()), 0.0
    if outside[-1] == e.size - 1:
        return float(e.max()), None
    return float(e.max()), float(run.t[outside[-1] + 1] - t_stop)


def test_table_6_4_notes_follow_model_error_and_gains():
    perfect = studies.table_6_4([6], model_error=None)
    assert "perfect decoupler model" in perfect.notes[0] and "7 %" not in perfect.notes[0]
    assert "Final controller of ch. 6" in perfect.notes[0]
    other = studies.table_6_4([6], model_error=0.1, gains=FINAL_GAINS.replace(ki=(0, 0, 0)))
    assert "10 % App. G worst-case pattern" in other.notes[0]
    assert "Table 6.1's" in other.notes[0] and "Final controller" not in other.notes[0]
    for st in (perfect, other):
        run = st.runs["motion_6"]
        t_stop = run.closed_loop.motion.t_end
        row = st.rows[0]
        for j in range(3):
            err, settle = _by_hand(run, t_stop, j)
            assert row[2 + 2 * j] == round(err)
            assert row[8 + 2 * j] == (None if settle is None else round(1000 * settle))


def test_tables_i_note_follows_model_error():
    st = studies.tables_i(configurations={"extended": [math.pi] * 3}, model_error=0.0,
                          iterations=1)
    assert "7 %" not in st.notes[0] and "perfect decoupler model" in st.notes[0]



def test_table_6_4_knows_table_6_1s_gains_by_value_and_a_zero_error_as_perfect():
    """An equal copy of Table 6.1's gains is Table 6.1's (the note compared identity), and a
    model error of 0 is a perfect decoupler model, as tables_i says."""
    copy = FINAL_GAINS.replace()
    assert copy is not FINAL_GAINS and copy == FINAL_GAINS
    st = studies.table_6_4([6], model_error=0.0, gains=copy)
    assert "Final controller of ch. 6" in st.notes[0]
    assert "perfect decoupler model" in st.notes[0] and "App. G" not in st.notes[0]
