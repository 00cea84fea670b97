"""compare_controllers (issue 12) on a reduced set: the study runs, its margins agree with
App. G and its repeated moves show what adaptation does (and what a fixed law does not)."""

from __future__ import annotations

import pytest

from scara_drake.studies import compare_controllers


def test_reduced_comparison():
    st = compare_controllers(quick=True, laws=["computed_torque", "adaptive_passivity"],
                             motions=(1,), corners=1)
    rows = {r[0]: r for r in st.rows}
    assert set(rows) == {"computed_torque", "adaptive_passivity"}
    # open-loop margin of computed torque at 7 %, extended: App. G's 7.3 dB
    assert rows["computed_torque"][2] == pytest.approx(7.3, abs=0.1)
    assert rows["adaptive_passivity"][2] is None          # no u input, no open loop
    per, _ = st.extras["repeats"]["computed_torque"]
    assert max(per) < 1.05 * min(per)                      # a fixed law repeats its error
    per, after = st.extras["repeats"]["adaptive_passivity"]
    assert per[-1] < 0.5 * per[0]                          # the adaptive one learns
    assert after > st.extras["margins"]["adaptive_passivity"]["payload"].worst
    assert any("Report (ch. 3.5, 8.1)" in n for n in st.notes)
    # every law with every decoupled outer loop, none refused (no untrained LS-SVM here)
    pairs = st.extras["pairs"]
    assert {(r[0], r[1]) for r in pairs.rows} == {
        (law, o) for law in rows for o in ("pd", "pd_lowpass", "observer_corrector")}
    assert all(r[-1] == "completed" for r in pairs.rows) and pairs.refused == []
    table = next(t for t in st.extras["tables"] if t.name == "controllers_pairs")
    assert table.notes[0].startswith("refused: none")
    # wall-clock figures only in their own table (issue 25: compare_controllers.csv's
    # cost column made two report runs differ)
    from scara_drake.report import TIMING_CSVS

    timed = [t for t in [st, *st.extras["tables"]] if any("[us]" in h for h in t.header)]
    assert [t.name for t in timed] == ["controllers_timings"]
    assert f"{timed[0].name}.csv" in TIMING_CSVS
    assert {r[0] for r in timed[0].rows} == set(rows)
    assert all(0 < r[1] < 1e5 for r in timed[0].rows)      # microseconds per step
    with pytest.raises(ValueError, match="unknown law"):
        compare_controllers(quick=True, laws=["pid"])
    with pytest.raises(ValueError, match="corners"):
        compare_controllers(quick=True, laws=["computed_torque"], corners=0)


def test_pairs_table_names_the_refused_pairs():
    """An LS-SVM without training data is refused with every outer loop, and the pairs
    table says so and why (the study itself always trains it)."""
    from scara_drake.studies.inner_laws import PairRuns, _pairs_table
    from scara_drake.systems.inner_loops import pair_refusal

    why = pair_refusal("lssvm", "pd_lowpass")
    table = _pairs_table(PairRuns([["lssvm", "pd_lowpass", None, None, None,
                                    f"refused: {why}"]], [("lssvm", "pd_lowpass", why)]))
    assert "lssvm + pd_lowpass" in table.notes[0] and "section 3.4" in table.notes[0]
    assert pair_refusal("lssvm", "pd", {"model": object()}) is None
