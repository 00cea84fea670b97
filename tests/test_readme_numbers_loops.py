"""README numbers of the loop analysis that are prose, not examples: checked here."""

import re
from pathlib import Path

import numpy as np

from scara_drake.analysis import open_loop
from scara_drake.analysis.loops import CONFIGURATIONS
from scara_drake.analysis.margins import loop_margins
from scara_drake.lti.model import freqs_log

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def test_open_loop_refines_the_peak_its_grid_reads_low():
    """README: Table I's PD at the extended configuration on open_loop's grid alone and
    maximised over frequency (here 50000 log points within 3 % of the grid's peak, steps
    of 1.2e-6 relative: far below a mode's width); open_loop's refined peak is the
    maximised one to 1e-5 dB."""
    m = re.search(r"gives ([\d.]+) / ([\d.]+) / ([\d.]+) dB on\s+`open_loop`'s grid alone "
                  r"and\s+([\d.]+) / ([\d.]+) /\s+([\d.]+) dB maximised", README)
    assert m, "the README sentence changed: update this test"
    grid, fine = [float(x) for x in m.groups()[:3]], [float(x) for x in m.groups()[3:]]
    q = CONFIGURATIONS["extended"]
    r = open_loop(q, outer_loop="pd")
    on_grid = [loop_margins(r.L[:, j, j], r.freqs_hz) for j in range(3)]
    assert [round(g.sensitivity_peak_db, 2) for g in on_grid] == grid
    # maximised: 50000 log points within 3 % of each joint's grid peak (the peaks of
    # the flexible modes lie there), with the default grid's own points
    peak = []
    for j, jm in enumerate(on_grid):
        f = np.union1d(r.freqs_hz, freqs_log(0.97 * jm.sensitivity_peak_hz,
                                            1.03 * jm.sensitivity_peak_hz, 50000))
        dense = open_loop(q, outer_loop="pd", freqs_hz=f)
        peak.append(loop_margins(dense.L[:, j, j], f).sensitivity_peak_db)
    assert [round(p, 2) for p in peak] == fine
    assert np.all(np.array(fine) > np.array(grid))
    np.testing.assert_allclose([j.sensitivity_peak_db for j in r.joints], peak, atol=1e-5)


def test_tune_judges_the_loops_peak_not_the_grids():
    """README: tune's observer-corrector elbow read 6.00 dB on the grid where its loop
    peaks at 6.40 dB near 139.5 Hz; tune now gives the README's gains, each joint's worst
    refined peak at most 6 dB and, 1 % above its wd, over it (the bisection's edge)."""
    from scara_drake.analysis import tune
    from scara_drake.analysis.loops import scaled_gains
    m = re.search(r"`tune`'s\s+PD is ([\d.]+) / ([\d.]+) / ([\d.]+) Hz \(the grid's "
                  r"([\d.]+) / ([\d.]+) / ([\d.]+)\) and its\s+observer-corrector elbow "
                  r"([\d.]+) Hz \(([\d.]+)\)", README)
    assert m, "the README sentence changed: update this test"
    pd_now, oc_elbow = [float(x) for x in m.groups()[:3]], float(m.group(7))
    pd = tune("pd")
    assert [round(w, 3) for w in pd.gains.wd_hz] == pd_now
    oc = tune("observer_corrector")
    assert round(oc.gains.wd_hz[1], 2) == oc_elbow
    for res, name in ((pd, "pd"), (oc, "observer_corrector")):
        # the tuned gains' loops, each configuration's analysed once for the three joints
        tuned = [open_loop(q, outer_loop=name, gains=res.gains)
                 for q in CONFIGURATIONS.values()]
        for j in range(3):
            peaks = [la.joints[j].sensitivity_peak_db for la in tuned]
            assert max(peaks) <= 6.0
            up = scaled_gains(name, res.gains, j, 1.01)
            assert max(open_loop(q, outer_loop=name, gains=up).joints[j].sensitivity_peak_db
                       for q in CONFIGURATIONS.values()) > 6.0


def test_the_flexible_models_table_is_the_studys():
    """README and docs/identification.md: the (T), (F), (J), (O) and PD + lowpass rows of the
    flexible models' table are studies.flexible_model_comparison() rounded as printed
    ("unstable" where the MIMO loop is)."""
    import math

    from scara_drake.studies import flexible_model_comparison
    study = flexible_model_comparison()
    got = {(r[0], r[1][:3] if r[1].startswith("(") else "lp"): r[2:5] for r in study.rows}
    docs = (Path(__file__).resolve().parents[1] / "docs" / "identification.md").read_text()
    rows = {"(T)": "(T) largest 6 dB PD", "(F)": "(F) Table 6.1 gains",
            "(J)": "(J) Table J.1", "(O)": "(O) Table I observer-corrector",
            "lp": "Table I PD + lowpass"}
    for text in (README, docs):
        for key, start in rows.items():
            line = next(ln for ln in text.splitlines() if ln.startswith(f"| {start}"))
            cells = [c.strip() for c in line.strip("|").split("|")][1:]
            for model, cell in zip(("Table I", "fitted"), cells, strict=True):
                values = got[(model, key)]
                if all(math.isinf(v) for v in values):
                    assert cell.startswith("unstable"), (key, model, cell)
                    continue
                digits = 2 if key == "(T)" else 1
                printed = [float(x) for x in re.findall(r"[\d.]+", cell)][-3:]
                assert printed == [round(v, digits) for v in values], (key, model, cell)
