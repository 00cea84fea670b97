"""Report pieces without a full run: the heartbeat, the section timing, the quick-mode
note of a full run, the loop-figure grid refinement, the export warning (issue 20 items
5, 7, 9; issue 24 goal 4)."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest

from scara_drake import report
from scara_drake.analysis.sweeps import default_executor
from scara_drake.cli import main
from scara_drake.progress import Heartbeat
from scara_drake.studies.plotting import refine_grid_for_plot
from scara_drake.studies.study import Study


def test_heartbeat_emits_elapsed_and_done_total_while_the_block_runs():
    lines: list[str] = []
    lock = threading.Lock()

    def emit(line):
        with lock:
            lines.append(line)

    with Heartbeat("[8/10] worst case", emit, interval_s=0.05) as hb:
        hb(3, 12)
        time.sleep(0.3)
    n = len(lines)
    time.sleep(0.15)
    assert len(lines) == n, "no beat after the block"
    assert n >= 2
    assert all(ln.startswith("[8/10] worst case: ") and "s elapsed" in ln for ln in lines)
    assert lines[-1].endswith("3/12 done")


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_heartbeat_refuses_a_bad_interval(bad):
    with pytest.raises(ValueError, match="interval_s"):
        Heartbeat("x", interval_s=bad)


def test_section_timing_refuses_negative_times():
    with pytest.raises(ValueError, match="'parameters'"):
        report.SectionTiming("parameters", -1.0, 0.0)


def test_peak_memory_is_at_least_this_process_now():
    import resource

    now = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    assert report.peak_memory_mib() >= now > 10


def test_a_full_run_never_says_quick_mode(tmp_path, monkeypatch):
    # compare_controllers runs its reduced set in both modes and says "(quick mode)"
    monkeypatch.setattr(report.studies, "compare_controllers", lambda quick: Study(
        "compare_controllers", "t", ["law"], [["pd"]], ["x", "wall time 3 s (quick mode)"]))
    for quick in (False, True):
        w = report.ReportWriter(tmp_path / str(quick), quick=quick, echo=lambda s: None)
        report.section_controllers(w, None)
        text = " ".join(" ".join(it.payload.get("notes", [])) for it in w.items)
        assert ("(quick mode)" in text) == quick


def test_refined_grid_keeps_the_points_and_smooths_a_resonance_loop():
    # a lightly damped mode: on the analysis grid the loop around it is a polygon
    wn, z = 2 * np.pi * 80.0, 0.01
    G = lambda f: np.stack([1e4 / (2j * np.pi * f) ** 2 * (1 + 0.5 * wn**2 / (  # noqa: E731
        (2j * np.pi * f) ** 2 + 2 * z * wn * 2j * np.pi * f + wn**2))] * 3, axis=1)
    f = np.unique(np.r_[np.geomspace(1.0, 200.0, 120), 80 * (1 + z * np.linspace(-4, 4, 17))])
    calls = []
    g, Lg = refine_grid_for_plot(f, G(f), lambda x: calls.append(x.size) or G(x),
                                 max_step=0.03)
    assert set(f) <= set(g) and g.size > f.size and np.all(np.diff(g) > 0)
    assert np.array_equal(Lg, G(g))                 # the curve evaluated where it is drawn
    near = np.minimum(np.abs(Lg[:-1, 0] + 1), np.abs(Lg[1:, 0] + 1)) < 4.0
    assert np.max(np.abs(np.diff(Lg[:, 0]))[near]) <= 0.03
    assert sum(calls) == g.size - f.size
    with pytest.raises(ValueError, match="increasing"):
        refine_grid_for_plot(f[::-1], G(f), G)


def test_export_warns_when_its_gains_fail_the_requirements(tmp_path, capsys):
    # Table I's observer-corrector gains: elbow bandwidth 6.9 Hz < 10 Hz (section 1.1)
    rc = main(["export", "--structure", "observer_corrector", "--gains", "report",
               "--header", str(tmp_path / "c.h")])
    err = capsys.readouterr().err
    assert rc == 0 and (tmp_path / "c.h").is_file()
    assert "warning" in err and "FAIL" in err and "elbow 6.9 Hz" in err


def test_the_comparison_and_ch7_start_in_workers_only_where_processes_are_safe(monkeypatch,
                                                                               tmp_path):
    submitted, started = [], []

    class FakePool:
        def submit(self, fn, *args, **kw):
            submitted.append((fn, args, kw))
            return "future"

    monkeypatch.setattr(report, "default_executor", FakePool)
    monkeypatch.setattr(report, "Chapter7InBackground",
                        lambda *, quick: started.append(quick) or "background")
    monkeypatch.setattr(report.os, "cpu_count", lambda: 2)
    monkeypatch.setattr(report, "processes_are_safe", lambda: False)
    w = report.ReportWriter(tmp_path / "a", quick=True)
    report._start_in_workers(w)
    assert (w.controllers, w.chapter_7, w.twin, submitted, started) == (None, None, None,
                                                                         [], [])
    monkeypatch.setattr(report, "processes_are_safe", lambda: True)
    monkeypatch.setattr(report.os, "cpu_count", lambda: 1)
    report._start_in_workers(w)
    assert (w.controllers, w.chapter_7) == (None, None)
    monkeypatch.setattr(report.os, "cpu_count", lambda: 2)
    report._start_in_workers(w)
    # the reduced comparison in both modes (as section_controllers runs it), ch. 7 quick
    assert submitted == [(report.studies.compare_controllers, (), {"quick": True}),
                         (report.studies.twin_validation, (), {"corners": False})]
    assert started == [True] and (w.controllers, w.chapter_7) == ("future", "background")


def test_a_study_in_a_worker_process_gives_the_numbers_of_this_process():
    """What _start_in_workers hands the pool comes back as computed here (a reduced
    comparison: one law, motion 1, one corner, two moves)."""
    kw = dict(quick=True, laws=["computed_torque"], motions=[1], corners=1, moves=2)
    here = report.studies.compare_controllers(**kw)
    there = default_executor().submit(report.studies.compare_controllers, **kw).result()
    # every number but the measured cost per step [us] (a timing)
    assert [r[:-1] for r in there.rows] == [r[:-1] for r in here.rows]
    assert there.header == here.header and here.rows[0][0] == "computed_torque"
    assert there.extras["tables"][0].rows == here.extras["tables"][0].rows


def test_peak_memory_counts_a_live_worker_larger_than_this_process():
    # the report's pool workers are alive when it asks: a child holding ~300 MiB more than
    # this process must raise the figure (ru_maxrss of RUSAGE_CHILDREN counts only the
    # children already waited for)
    import subprocess
    import sys
    import time

    child = subprocess.Popen([sys.executable, "-c", (
        "import sys, time\n"
        "b = bytearray(int(sys.argv[1]) * 2**20)\n"
        "b[::4096] = b'x' * len(b[::4096])\n"
        "print('ready', flush=True)\n"
        "time.sleep(30)\n"), str(int(report.peak_memory_mib()) + 300)],
        stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "ready"
        time.sleep(0.1)
        import resource
        own = max(resource.getrusage(w).ru_maxrss for w in
                  (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)) / 1024
        assert report.peak_memory_mib() > own + 250
    finally:
        child.kill()
        child.wait()


def _twin_section_text(tmp_path, monkeypatch, twin_file):
    """The calibrated-twin section's first paragraph, with twin.toml replaced by
    ``twin_file`` and the validation by a one-row stand-in."""
    from concurrent.futures import Future

    from scara_drake import calibration

    monkeypatch.setattr(calibration, "load_twin", lambda: calibration.twin.load_twin(twin_file))
    done: Future = Future()
    done.set_result(Study("twin_validation", "t", ["target", "report", "ours", "ratio", "role",
                                                   "within goal"],
                          [["table_6_2.shoulder.ktau2dac", 131.0, 131.0, 1.0, "fitted", "yes"]],
                          []))
    w = report.ReportWriter(tmp_path, quick=True, echo=lambda s: None)
    w.twin = done
    report.section_calibrated_twin(w, None)   # the section reads no parameters
    return next(it.payload["text"] for it in w.items if it.kind == "text")


def test_the_twin_section_names_the_shipped_twins_prior(tmp_path, monkeypatch):
    from scara_drake import calibration

    info = calibration.load_twin()["info"]
    text = _twin_section_text(tmp_path, monkeypatch, calibration.TWIN_FILE)
    assert (f"prior: weight {info['prior_weight']:g} around the effects' documented starts "
            f"({info['prior_choice']})" in text)
    assert "cross-validation" in info["prior_choice"]
    assert f"prior cost {info['prior_cost']:.3g}" in text
    assert f"cost {info['cost']:.4g}" in text
    # a twin file without a prior (the earlier fits) says so
    d = calibration.load_twin()
    chosen = {k: v for k, v in d["info"].items() if k != "prior_choice"}
    f = tmp_path / "unrecorded.toml"
    calibration.twin.write_twin(f, d["values"], d["standard_errors"], chosen)
    text = _twin_section_text(tmp_path, monkeypatch, f)
    assert "documented starts (how it was chosen is not recorded)" in text
    bare = {k: v for k, v in d["info"].items()
            if k not in ("prior_weight", "prior_cost", "prior_choice")}
    f = tmp_path / "bare.toml"
    calibration.twin.write_twin(f, d["values"], d["standard_errors"], bare)
    text = _twin_section_text(tmp_path, monkeypatch, f)
    assert "no prior)" in text and "prior: weight" not in text


def test_a_markdown_table_cell_with_a_pipe_stays_one_cell(tmp_path):
    """Fig. 7.4's 'max |e| moving' split its header into 7 cells over 5 columns in
    report.md (review 26); the HTML escapes nothing of the kind."""
    import re

    w = report.ReportWriter(tmp_path, echo=lambda s: None)
    w.table("t", ["controller", "max |e| moving", "max |e|"], [["PD", 215.3, 215.3]],
            caption="c")
    md = w.write_markdown(1.0).read_text().splitlines()
    lines = [ln for ln in md if ln.startswith("| ")]
    assert [len(re.split(r"(?<!\\)\|", ln.strip()[1:-1])) for ln in lines] == [3, 3]
    assert "max \\|e\\| moving" in lines[0]
    html = w.write_html(1.0).read_text()
    assert "<th>max |e| moving</th>" in html


_TWIN_ROWS = [["table_6_2.shoulder.ktau2dac", 131.0, 133.7, 1.021, "fitted", "yes"],
              ["table_6_4.m1.elbow.settling", 0.001, 0.666, 666.0, "fitted", "MISS"],
              ["table_6_4.m3.shoulder.settling", 0.001, 0.0, 0.0, "fitted", "yes"],
              ["table_6_4.m6.shoulder.settling", 0.092, 0.0, 0.0, "held out", "MISS"],
              ["table_6_4.m4.elbow.error", 709.0, 912.1, 1.286, "held out", "yes"]]


def _twin_section(tmp_path, notes):
    from concurrent.futures import Future

    done: Future = Future()
    done.set_result(Study("twin_validation", "t", ["target", "report", "ours", "ratio",
                                                   "role", "within goal"], _TWIN_ROWS, notes))
    w = report.ReportWriter(tmp_path, quick=True, echo=lambda s: None)
    w.twin = done
    report.section_calibrated_twin(w, None)
    return {Path(it.payload["csv"]).stem: it.payload for it in w.items if it.kind == "table"}


def test_the_twin_tables_carry_units_and_a_miss_note_sits_under_its_own_table(tmp_path):
    """Review 26: the fit and held-out tables mix counts, s and Hz without a unit; the
    held-out misses' notes were printed under the fitted table too."""
    from scara_drake.studies.twin import GOAL_NOTE, TWIN_NOTE

    miss = "table_6_4.m6.shoulder.settling: twin 0 ms, robot 92 ms. Held by ..."
    tables = _twin_section(tmp_path, [TWIN_NOTE, GOAL_NOTE, miss])
    fit, held = tables["twin_fit_targets"], tables["twin_held_out"]
    for t in (fit, held):
        assert t["header"][:2] == ["target", "unit"]
    assert [r[1] for r in fit["cells"]] == ["counts/(N m)", "s", "s"]
    assert [r[1] for r in held["cells"]] == ["s", "counts"]
    assert fit["notes"] == [TWIN_NOTE, GOAL_NOTE]
    assert held["notes"] == [TWIN_NOTE, GOAL_NOTE, miss]
    assert "crossover" in GOAL_NOTE and "Ktau2dac" in GOAL_NOTE
    par = tables["twin_parameters"]
    assert par["header"][:3] == ["effect", "value", "unit"]
    units = {r[0]: r[2] for r in par["cells"]}
    assert units["coulomb_elbow"] == "N m" and units["mode_hz_wrist"] == "Hz"
    assert units["viscous_wrist"] == "N m s/rad"


def test_the_twin_prediction_table_carries_units_and_the_shipped_counts(tmp_path):
    """Session 24: the held-out prediction intervals, each row with its target's unit, the
    study's notes under the table."""
    from scara_drake import calibration, studies

    tables = _twin_section(tmp_path, [])
    t = tables["twin_prediction"]
    assert t["header"][:3] == ["target", "unit", "report"]
    assert len(t["cells"]) == len(calibration.VALIDATION_TARGETS) == 35
    units = {x.name: x.unit for x in calibration.VALIDATION_TARGETS}
    assert all(r[1] == units[r[0]] for r in t["cells"])
    assert t["notes"] == studies.twin_prediction().notes
    assert any("inside 95 %: 31 of 35" in n for n in t["notes"])


def test_the_twin_ratio_plot_shows_every_miss_and_a_zero_ratio(tmp_path):
    """Review 26: the misses looked like the hits (only the counts' factor 2.5 drawn) and a
    twin settling of 0 ms was a bar at the 1e-3 clip like any small ratio."""
    fig = report.twin_ratio_figure(_TWIN_ROWS)
    ax = fig.axes[0]
    bars = ax.patches[:len(_TWIN_ROWS)]
    hatched = [bool(b.get_hatch()) for b in bars]
    assert hatched == [r[5] == "MISS" for r in _TWIN_ROWS]
    assert all(b.get_edgecolor()[:3] == (1.0, 0.0, 0.0)
               for b, h in zip(bars, hatched, strict=True) if h)
    marks = [ln for ln in ax.lines if ln.get_marker() == "v" and len(ln.get_xdata())]
    assert len(marks) == 1 and list(marks[0].get_xdata()) == [2, 3]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert {"fitted", "held out", "outside the goal"} <= set(labels)
    assert any(lb.startswith("ratio below") for lb in labels)
    assert ax.get_ylabel() and ax.get_xlabel() == "target"


@pytest.mark.parametrize("check_interior", [False, True])
def test_table_g_1_says_what_its_interior_worse_column_is(check_interior):
    """Review 26: the column was '-' in every quick row and 'yes' in one full row with no
    word on what it means or by how much the interior point is worse."""
    g1 = report.studies.tables_g(check_interior=check_interior)[0]
    col = [r[-1] for r in g1.rows]
    assert any(n.startswith("interior worse: ") for n in g1.notes)
    if not check_interior:
        assert col == [None] * len(col) and "not searched in this run (-)" in g1.notes[1]
        return
    worse = [r for r in g1.rows if r[-1]]
    named = [n for n in g1.notes if "a model error inside the box gives" in n]
    assert len(named) == len(worse)
    for r, n in zip(worse, named, strict=True):
        assert n.startswith(f"{r[0]} {r[1]}: ") and f"worst corner {r[9]:.2f} dB" in n


def test_the_comparison_in_a_worker_states_its_own_wall_time(tmp_path, monkeypatch):
    """Review 26: 'Comparison computed in 0.0 s (waiting for it: ...)' gave the section's
    wait as the study's time; the study took 45 s in its worker."""
    from concurrent.futures import Future

    done: Future = Future()
    done.set_result(Study("compare_controllers", "t", ["law"], [["pd"]],
                          ["x", "wall time 45 s (quick mode)"]))
    w = report.ReportWriter(tmp_path, quick=True, echo=lambda s: None)
    w.controllers = done
    report.section_controllers(w, None)
    text = [it.payload["text"] for it in w.items if it.kind == "text"][-1]
    assert text.startswith("Comparison computed in a worker process started with the "
                           "report (wall time 45 s; this section waited 0.")
    assert "computed in 0.0 s" not in text


def test_a_figures_data_and_a_caption_less_table_are_linked(tmp_path):
    """Review 26: 15 CSVs of the report folder (the data behind the figures, the mass
    matrices) had no link on the page."""
    from scara_drake.studies import new_figure

    w = report.ReportWriter(tmp_path, echo=lambda s: None)
    w.figure("curve", new_figure()[0], caption="A curve.")
    w.data("curve", {"x": np.arange(3.0)})             # written after the figure, as some are
    w.figure("picture", new_figure()[0], caption="No data.")
    w.table("mass", ["q", "shoulder"], [["shoulder", 1.0]])
    md = w.write_markdown(1.0).read_text()
    html = w.write_html(1.0).read_text()
    assert "*A curve.* ([data csv](curve.csv))" in md and "*No data.*\n" in md
    assert "([csv](mass.csv))" in md
    assert "A curve. (<a href=\"curve.csv\">data csv</a>)</figcaption>" in html
    assert "No data.</figcaption>" in html
    assert "<caption>(<a href=\"mass.csv\">csv</a>)</caption>" in html


def test_the_perfect_models_10_hz_gain_is_taken_at_10_hz(tmp_path):
    """Review 26: the text read the plot grid's nearest point (quick: -71.78 dB, full:
    -71.97 dB beside 1/s^2's -71.93 dB), and its 'largest cross term' was G21 alone."""
    from scara_drake.parameters import ScaraParameters

    w = report.ReportWriter(tmp_path, quick=True, echo=lambda s: None)
    report.section_frfs(w, ScaraParameters.nominal())
    text = next(it.payload["text"] for it in w.items if it.kind == "text"
                and it.payload["text"].startswith("Perfect model"))
    assert text.startswith("Perfect model: |G11| at 10 Hz = -71.93 dB (1/s^2: -71.93 dB;")


def test_the_run_times_say_the_worker_sections_count_only_their_wait(tmp_path):
    """Review 26: 'controllers 0 / 0 s' beside a 45 s comparison run in a worker."""
    for workers in (False, True):
        w = report.ReportWriter(tmp_path / str(workers), quick=True, echo=lambda s: None)
        w.controllers = "future" if workers else None
        report.section_run_times(w, [report.SectionTiming("controllers", 0.0, 0.0)])
        notes = next(it.payload["notes"] for it in w.items if it.kind == "table")
        assert any("not the workers' time" in n for n in notes) == workers
