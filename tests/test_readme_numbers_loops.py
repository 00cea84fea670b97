"""README numbers of the loop analysis that are prose, not examples: checked here."""

import re
from pathlib import Path

import numpy as np

from scara_drake.analysis import open_loop
from scara_drake.analysis.loops import CONFIGURATIONS
from scara_drake.lti.model import freqs_log

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def test_open_loops_grid_reads_a_flexible_peak_at_most_0_07_db_low():
    """README: Table I's PD at the extended configuration on open_loop's grid and maximised
    over frequency (here 50000 log points within 3 % of the grid's peak, steps of 1.2e-6
    relative: far below a mode's width)."""
    m = re.search(r"gives ([\d.]+) / ([\d.]+) / ([\d.]+) dB on\s+`open_loop`'s grid and "
                  r"([\d.]+) / ([\d.]+) / ([\d.]+) dB maximised", README)
    assert m, "the README sentence changed: update this test"
    grid, fine = [float(x) for x in m.groups()[:3]], [float(x) for x in m.groups()[3:]]
    q = CONFIGURATIONS["extended"]
    r = open_loop(q, outer_loop="pd")
    assert [round(j.sensitivity_peak_db, 2) for j in r.joints] == grid
    # maximised: 50000 log points within 3 % of each joint's grid peak (the peaks of
    # the flexible modes lie there), with the default grid's own points
    peak = []
    for j, jm in enumerate(r.joints):
        f = np.union1d(r.freqs_hz, freqs_log(0.97 * jm.margins.sensitivity_peak_hz,
                                            1.03 * jm.margins.sensitivity_peak_hz, 50000))
        peak.append(open_loop(q, outer_loop="pd", freqs_hz=f).joints[j].sensitivity_peak_db)
    assert [round(p, 2) for p in peak] == fine
    assert max(a - b for a, b in zip(fine, grid, strict=True)) <= 0.07 + 1e-9
