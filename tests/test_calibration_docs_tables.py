"""docs/calibration.md's tables of the shipped twin and README's counts are what the shipped
twin computes: every fitted and held-out target rerun through the public runs
(calibration.evaluate), its printed value and its goal column checked, and the count of
held-out numbers within the issue's goal (written out here, not taken from studies)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from scara_drake import calibration

ROOT = Path(__file__).resolve().parents[1]
DOC = (ROOT / "docs" / "calibration.md").read_text()
ROW = re.compile(r"^\| (table_[\w.]+) \| ([\d.e+-]+) \| ([\d.e+-]+|inf) \| [\d.e+-]+ \| "
                 r"(pass|miss) \|$")


def _table_after(heading: str) -> dict[str, tuple[float, str]]:
    """The target rows of the first table after ``heading``: name -> (ours, goal)."""
    rest = DOC[DOC.index(heading):].splitlines()
    rows, started = {}, False
    for line in rest[1:]:
        m = ROW.match(line)
        if m:
            started = True
            rows[m[1]] = (float(m[3]), m[4])
        elif started and not line.startswith("|"):
            break
    return rows


def _goal(t: calibration.Target, ours: float) -> bool:
    """Issue 21's goal: counts within a factor 2.5, settling within max(50 ms, 60 %),
    Table I wd (and Table 6.2's Ktau2dac, as the studies' table) within 30 %."""
    if not math.isfinite(ours):
        return False
    if t.unit == "s":
        return abs(ours - t.report) <= max(0.050, 0.6 * t.report)
    if t.unit == "counts":
        return t.report / 2.5 <= ours <= 2.5 * t.report
    return abs(ours / t.report - 1.0) <= 0.30


@pytest.fixture(scope="module")
def ours() -> dict[str, float]:
    return calibration.evaluate(calibration.FIT_TARGETS + calibration.VALIDATION_TARGETS,
                                calibration.twin_values())


def _check(rows, targets, ours):
    assert set(rows) == {t.name for t in targets}
    for t in targets:
        printed, goal = rows[t.name]
        o = ours[t.name]
        # printed to 4 significant digits (settling in s to the ms)
        tol = 0.0015 if t.unit == "s" else max(5e-4 * abs(o), 1e-9)
        assert printed == pytest.approx(o, abs=tol), t.name
        assert goal == ("pass" if _goal(t, o) else "miss"), t.name


def test_the_held_out_table_is_the_shipped_twins(ours):
    rows = _table_after("## Held out (the shipped twin's, computed once, after the fit)")
    _check(rows, calibration.VALIDATION_TARGETS, ours)


def test_the_fitted_table_is_the_shipped_twins(ours):
    w = calibration.load_twin()["info"]["prior_weight"]
    rows = _table_after(f"The fitted targets of the shipped (w = {w:g}) twin:")
    _check(rows, calibration.FIT_TARGETS, ours)


def test_the_counts_the_readme_and_docs_state(ours):
    held = sum(_goal(t, ours[t.name]) for t in calibration.VALIDATION_TARGETS)
    fitted = sum(_goal(t, ours[t.name]) for t in calibration.FIT_TARGETS)
    readme = (ROOT / "README.md").read_text()
    assert (f"It meets the issue's goal on\n{held} of the 35 held-out numbers ({fitted} of "
            f"the 27 fitted)") in readme
    assert f"\n{held} of 35 within the goal" in DOC
    assert len(calibration.VALIDATION_TARGETS) == 35 and len(calibration.FIT_TARGETS) == 27
