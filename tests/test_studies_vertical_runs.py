"""Ch. 7's vertical runs through the executor layer (issue 24): the same numbers on any
executor, and the runs keep the loop's description without its Drake objects."""

import threading
import time

import numpy as np
import pytest

from scara_drake.studies import vertical as sv
from scara_drake.studies.vertical import fig_7_3, fig_7_4


def test_fig_7_4_is_the_same_serial_and_on_threads():
    a, b = fig_7_4(settle_s=0.2, executor="serial"), fig_7_4(settle_s=0.2, executor="threads")
    for name in ("PD", "MRAC"):
        np.testing.assert_array_equal(a["errors_counts"][name], b["errors_counts"][name])
    assert a["study"].rows == b["study"].rows
    # the PD and the MRAC are different loops: a swapped result would show here
    assert not np.array_equal(a["errors_counts"]["PD"], a["errors_counts"]["MRAC"])
    run = a["study"].runs["MRAC"]
    assert run.loop.diagram is None and run.loop.logger is None
    assert run.loop.controller == "mrac" and a["study"].runs["PD"].loop.controller == "pd"
    assert run.metrics()["true_mass_kg"] == 20.5          # the loop's description stays


def test_fig_7_3_cases_keep_their_order_on_threads():
    a = fig_7_3(duration=0.3, executor="serial")
    b = fig_7_3(duration=0.3, executor="threads")
    assert list(a["cases"]) == list(b["cases"]) == ["fc=95 fv=1100", "fc=100 fv=1200",
                                                     "fc=0 fv=0"]
    for k in a["cases"]:
        np.testing.assert_array_equal(a["cases"][k]["mass_kg"], b["cases"][k]["mass_kg"])
    # no friction compensation differs from the exact one from the first samples on
    assert not np.array_equal(a["cases"]["fc=0 fv=0"]["mass_kg"],
                              a["cases"]["fc=100 fv=1200"]["mass_kg"])


def test_chapter_7_in_background_hands_back_the_runs_and_their_errors(monkeypatch):
    gate = threading.Event()
    calls = []

    def part(name, wait=False):
        def run(*, executor):
            calls.append((name, executor))
            if wait:
                gate.wait(5.0)
            return f"{name} data"
        return run

    # every study starts at once (their runs queue together), results in the studies' order
    monkeypatch.setattr(sv, "_chapter_7_parts", lambda quick: {
        "slow": part("slow", wait=True), "fast": part(f"fast quick={quick}")})
    bg = sv.Chapter7InBackground(quick=True)
    time.sleep(0.1)
    assert sorted(calls) == [("fast quick=True", "processes"), ("slow", "processes")]
    gate.set()
    assert list(bg.result().items()) == [("slow", "slow data"),
                                         ("fast", "fast quick=True data")]
    assert bg.wall_s >= 0.1

    def broken(*, executor):
        raise ValueError("a bad vertical run")

    monkeypatch.setattr(sv, "_chapter_7_parts", lambda quick: {"ok": part("ok"),
                                                               "bad": broken})
    with pytest.raises(ValueError, match="^a bad vertical run$"):
        sv.Chapter7InBackground(quick=False).result()


def test_chapter_7_runs_are_its_parts_in_order(monkeypatch):
    monkeypatch.setattr(sv, "_chapter_7_parts", lambda quick: {
        "b": lambda *, executor: ("b", quick, executor),
        "a": lambda *, executor: ("a", quick, executor)})
    assert list(sv.chapter_7_runs(quick=True, executor="serial").items()) == [
        ("b", ("b", True, "serial")), ("a", ("a", True, "serial"))]
    # the real parts: the five studies, quick runs 5 s and three Table 7.1 motions
    monkeypatch.undo()
    parts = sv._chapter_7_parts(True)
    assert list(parts) == ["section_7_3", "fig_7_3", "table_7_1", "fig_7_4", "persistence"]
    assert parts["section_7_3"].keywords == {"duration": 5.0}
    assert parts["table_7_1"].keywords == {"motions": sv.TABLE_7_1_MOTIONS[:3]}
    assert sv._chapter_7_parts(False)["persistence"].keywords == {"duration": 20.0}


def test_chapter_7_is_its_runs_plus_pick_and_move(monkeypatch):
    monkeypatch.setattr(sv, "chapter_7_runs", lambda *, quick, executor: {"a": (quick, executor)})
    monkeypatch.setattr(sv, "pick_and_move", lambda: "pm")
    assert sv.chapter_7(quick=True, executor="serial") == {"a": (True, "serial"),
                                                          "pick_and_move": "pm"}


def _fig_7_3_claim(text: str):
    import re
    m = re.search(r"memoryless plant friction\): max error ([\d.]+) / ([\d.]+) / ([\d.]+) mm;"
                  r" the estimate stays within 0\.5 kg\s+of 20\.5 kg from ([\d.]+) s / "
                  r"([\d.]+) s / never", text)
    assert m, "the Fig. 7.3 sentence changed: update this test"
    return [float(x) for x in m.groups()]


def test_fig_7_3_numbers_the_readme_and_docs_state():
    """README / docs/vertical.md state Fig. 7.3's max errors and the time from which the
    estimate stays within 0.5 kg of the true 20.5 kg. The max errors fall in the first
    0.6 s and the estimates enter the band by 1.7 s, so a 2 s run gives the 20 s run's
    figures (the third case, no compensation, stays out of the band: 'never')."""
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    claims = [_fig_7_3_claim((root / f).read_text()) for f in ("README.md",
                                                               "docs/vertical.md")]
    assert claims[0] == claims[1]
    rows = fig_7_3(duration=2.0, executor="serial")["study"].rows
    e1, e2, e3, s1, s2 = claims[0]
    assert [round(r[1] * 1e3, 1) for r in rows] == [e1, e2, e3]
    assert [round(rows[0][4], 2), round(rows[1][4], 1)] == [s1, s2]
    assert rows[2][4] is None
