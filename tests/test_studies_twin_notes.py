"""The twin's validation notes (studies/twin.py): the Table J.2 note states the range the
corners computed, not a fixed one."""

import math

from scara_drake import calibration
from scara_drake.studies import twin as st


def _targets(*names):
    return list(calibration.targets_named(names))


def test_the_j2_note_states_the_corners_range_and_the_wd_it_would_need():
    misses = _targets("table_j2.three_link.shoulder.error", "table_j2.two_link.elbow.error")
    note = st._j2_note(misses, [11.18, 4.54, 6.0])
    assert "are 4.5-11.2 times the robot's" in note
    # e ~ 1 / wd^2: a factor k needs wd sqrt(k) times higher
    assert f"wd sqrt(k) = {math.sqrt(4.54):.1f}-{math.sqrt(11.18):.1f} times" in note
    assert "largest missed robot value 1948 counts" in note       # the two-link elbow
    reached = st._j2_note(misses, [2.4, 5.0])
    assert "a corner reaches the goal's 2.5" in reached and "sqrt" not in reached


def test_the_corner_notes_collect_the_j2_shoulder_and_elbow_ratios(monkeypatch):
    """Each corner reruns the missed experiment (here a fake evaluate: ours = report x a
    factor per corner and joint); the J.2 note's range is the shoulder / elbow ratios over
    the corners (the wrist's left out: the note is about the coupled joints)."""
    factor = {None: 1.0, 0.0: 3.0, 1.0: 5.0}         # plant_blend of the corner
    joint = {"shoulder": 1.0, "elbow": 2.0, "wrist": 10.0}

    def fake_evaluate(targets, values):
        f = factor.get(values.get("plant_blend") if "plant_blend" in values else None, 1.0)
        k = 1.5 if values.get("ktau_wrist") == 1.0 else 1.0
        return {t.name: t.report * f * k * joint[t.key.split(".")[0]] for t in targets}

    monkeypatch.setattr(calibration, "evaluate", fake_evaluate)
    misses = _targets("table_j2.three_link.shoulder.error",
                      "table_j2.three_link.elbow.error", "table_j2.three_link.wrist.error")
    v = {"plant_blend": 0.7, "ktau_wrist": 1.1}
    notes = st._corner_notes(misses, v)
    corner = [n for n in notes if n.startswith("table_j2.three_link with plant = SolidEdge")]
    assert corner == ["table_j2.three_link with plant = SolidEdge (blend 0): ours / report "
                      "shoulder 3.00, elbow 6.00, wrist 30.00 (goal: counts 0.4-2.5, wd "
                      "0.7-1.3)."]
    # corners: blend 0 (x3), blend 1 (x5), ktau_wrist 1 (x1.5 at blend 0.7 -> factor 1)
    ratios = [3.0, 6.0, 5.0, 10.0, 1.5, 3.0]
    assert notes[-1] == st._j2_note(misses, ratios)
    assert "are 1.5-10.0 times" in notes[-1] and "a corner reaches" in notes[-1]


def test_no_j2_note_without_a_missed_coupled_joint(monkeypatch):
    monkeypatch.setattr(calibration, "evaluate", lambda ts, v: {t.name: 9 * t.report
                                                               for t in ts})
    notes = st._corner_notes(_targets("table_j2.two_link.wrist.error"), {})
    assert notes and not any(n.startswith("Table J.2") for n in notes)
    assert notes[-1].startswith("table_j2.two_link with wrist Ktau2dac = final")
    assert notes[-1].endswith("ours / report wrist 9.00 (goal: counts 0.4-2.5, wd 0.7-1.3).")
