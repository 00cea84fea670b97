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
    with pytest.raises(ValueError, match="unknown law"):
        compare_controllers(quick=True, laws=["pid"])
    with pytest.raises(ValueError, match="corners"):
        compare_controllers(quick=True, laws=["computed_torque"], corners=0)
