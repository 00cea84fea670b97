"""`scara-drake report --quick` end to end: every promised file, parseable HTML, values."""

import csv
import math
import subprocess
import sys
from html.parser import HTMLParser

import pytest

from scara_drake import report
from scara_drake.analysis import worst_case_decoupling

PROMISED = [
    "report.md", "report.html", "replay_motion_7.html",
    "table_2_2_bps.csv", "table_4_1.csv", "table_6_4.csv", "table_g_1.csv", "table_g_2.csv",
    "table_g_3.csv", "tables_i.csv", "table_j_2.csv", "coupling_10hz.csv",
    "decoupling_loss_error.csv",
    "inertia_map.png", "fig_2_2_coupling.png", "decoupled_frf_worst_case.png",
    "decoupling_margin_map.png", "loop_pd.png", "loop_pd_lowpass.png",
    "loop_observer_corrector.png", "nyquist_observer_corrector.png",
    "fig_4_2_velocities.png", "motions_time_response.png",
    "fig_4_2_velocities.csv", "decoupling_margin_map.csv", "loop_observer_corrector.csv",
    "section_7_3.csv", "fig_7_3_friction_models.png", "fig_7_3_friction_models.csv",
    "table_7_1.csv", "fig_7_4_pd_vs_mrac.png", "persistence.csv", "pick_and_move.csv",
    "compare_controllers.csv", "controllers_motions.csv", "controllers_timings.csv",
    "time_domain_worst_case_motion_1.csv", "time_domain_worst_case_motion_4.csv",
    "time_domain_worst_case_motion_7.csv", "time_domain_worst_case.png",
    "time_domain_worst_case.csv",
]


class _Checker(HTMLParser):
    """Checks that every opened element is closed in order; counts tables and images."""

    VOID = ("img", "meta", "br")

    def __init__(self):
        super().__init__()
        self.stack, self.tables, self.images = [], 0, 0

    def _count(self, tag, attrs):
        self.tables += tag == "table"
        if tag == "img":
            assert dict(attrs)["src"].startswith("data:image/png;base64,")
            self.images += 1

    def handle_starttag(self, tag, attrs):
        self._count(tag, attrs)
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_startendtag(self, tag, attrs):
        self._count(tag, attrs)

    def handle_endtag(self, tag):
        assert self.stack and self.stack[-1] == tag, (tag, self.stack[-3:])
        self.stack.pop()


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    res = subprocess.run([sys.executable, "-m", "scara_drake.cli", "report", "--quick", "--out",
                          str(out)], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    return out, res


def test_every_promised_file(quick_report):
    out, res = quick_report
    for name in PROMISED:
        assert (out / name).is_file(), name
        assert (out / name).stat().st_size > 0, name
    assert "Run time:" in (out / "report.md").read_text()
    n = len(report.SECTIONS)
    assert f"[{n}/{n}]" in res.stderr  # progress lines


def test_html_parses_and_is_self_contained(quick_report):
    out, _ = quick_report
    checker = _Checker()
    checker.feed((out / "report.html").read_text())
    assert checker.stack == []
    assert checker.tables >= 10
    assert checker.images >= 10
    replay = (out / "replay_motion_7.html").read_text()
    assert "<html" in replay.lower() and len(replay) > 100_000


def test_tables_carry_report_and_our_values(quick_report):
    out, _ = quick_report
    rows = list(csv.DictReader((out / "table_2_2_bps.csv").open()))
    assert float(rows[0]["report SolidEdge"]) == 0.4052
    assert abs(float(rows[0]["ours"]) - 0.4052) < 0.002
    g1 = list(csv.DictReader((out / "table_g_1.csv").open()))
    seven = next(r for r in g1 if r["error"] == "7 %" and r["configuration"].startswith("ext"))
    assert float(seven["margin rep"]) == 8
    assert 5.0 < float(seven["margin ours"]) < 10.0
    t41 = {r["joint"]: r for r in csv.DictReader((out / "table_4_1.csv").open())}
    # the observer-corrector is about ten times better on the moving joint (Table 4.1)
    assert float(t41["shoulder"]["LP/OC ours"]) > 5.0


def test_report_writes_the_bps_and_mass_matrices(quick_report):
    """Issue 2's main job: Table 2.2 beside ours and M(q) at three configurations."""
    out, res = quick_report
    for name in ("mass_matrix_folded.csv", "mass_matrix_extended.csv", "mass_matrix_90.csv"):
        assert (out / name).is_file(), name
    assert (out / "inertia_map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = (out / "report.md").read_text()
    line = next(ln for ln in md.splitlines() if ln.startswith("| a1 |"))
    assert "0.4052" in line and "0.405" in line.split("0.4428")[1]
    # the extended mass matrix: I11 = a1 + a5 + a6 + 2 (a2 + a3 + a4) = 1.082 kg m^2
    ext = list(csv.reader((out / "mass_matrix_extended.csv").open()))
    assert float(ext[1][1]) == pytest.approx(1.082, abs=5e-4)


def test_off_a_terminal_stdout_is_a_summary_and_stderr_the_progress(quick_report):
    """Issue 20 item 5: no report text on stdout, the output path; a line per stage on
    stderr with its time; Drake's Meshcat INFO line never appears."""
    out, res = quick_report
    assert str(out.resolve()) in res.stdout
    assert len(res.stdout.splitlines()) <= 6, res.stdout
    assert "Robot model" not in res.stdout and "| a1 |" not in res.stdout
    n = len(report.SECTIONS)
    for k in range(1, n + 1):
        assert f"[{k}/{n}]" in res.stderr
    assert "done in" in res.stderr and "CPU" in res.stderr and "peak memory" in res.stderr
    assert "Meshcat listening" not in res.stderr + res.stdout
    assert "INFO:drake" not in res.stderr


def test_run_times_and_peak_memory_are_in_the_report(quick_report):
    out, res = quick_report
    rows = {r["section"]: r for r in csv.DictReader((out / "run_times.csv").open())}
    names = [n for n in rows if n != "all sections"]
    assert names == [f.__name__.removeprefix("section_") for f in report.SECTIONS]
    total = sum(float(rows[n]["wall [s]"]) for n in names)
    assert float(rows["all sections"]["wall [s]"]) == pytest.approx(total, abs=0.1 * len(names))
    assert "peak memory" in (out / "report.md").read_text()
    assert "MiB" in res.stdout


def test_requirements_of_table_i_beside_the_tuned_gains(quick_report):
    """Issue 20 item 7: Table I's observer-corrector gains fail the 10 Hz bandwidth (the
    report's own 5 Hz elbow crossover), the tuned ones pass; the verdict follows the rule."""
    out, _ = quick_report
    rows = {r["gains"]: r for r in csv.DictReader(
        (out / "requirements_observer_corrector.csv").open())}
    table_i, tuned = rows["Table I (report)"], rows["tuned (ours, 6 dB rule)"]
    assert [float(table_i[f"wd {j} [Hz]"]) for j in ("shoulder", "elbow", "wrist")] == \
        [11.0, 4.0, 12.5]
    for r in (table_i, tuned):
        bws = [float(r[f"min bandwidth {j} [Hz]"]) for j in ("shoulder", "elbow", "wrist")]
        ok = min(bws) > 10.0 and float(r["worst decoupling margin [dB]"]) > 0
        assert r["requirements (decoupled, > 10 Hz)"] == ("PASSED" if ok else "FAILED")
    assert table_i["requirements (decoupled, > 10 Hz)"] == "FAILED"
    assert float(table_i["min bandwidth elbow [Hz]"]) < 10.0
    assert tuned["requirements (decoupled, > 10 Hz)"] == "PASSED"
    md = (out / "report.md").read_text()
    assert "Why the tuned observer-corrector reaches" in md and "FAIL the > 10 Hz" in md


def test_assumptions_render_as_a_list(quick_report):
    out, _ = quick_report
    page = (out / "report.html").read_text()
    assert "<ul><li>R3 = 0.25 m" in page
    assert "<p>- " not in page


def _meshcat_commands(html: str) -> bytes:
    """The Meshcat commands a static replay embeds (msgpack in base64 data URLs), joined."""
    import base64
    import re

    return b"".join(base64.b64decode(b) for b in re.findall(r"base64,([A-Za-z0-9+/=]+)", html))


def test_replay_has_the_camera_and_the_reference_path(quick_report):
    out, _ = quick_report
    commands = _meshcat_commands((out / "replay_motion_7.html").read_text())
    for path in (b"/reference/tool_path", b"/simulated/tool_path", b"/Cameras/default",
                 b"set_animation"):
        assert path in commands, path


def test_chapter_7_section_beside_the_report(quick_report):
    out, _ = quick_report
    rows = {r["quantity"]: r for r in csv.DictReader((out / "section_7_3.csv").open())}
    lam10 = rows["lam 10: max error [m]"]
    assert float(lam10["report"]) == 0.006
    # section 7.3 with the report's friction model: 6 mm within 10 % (the report's initial
    # estimate is not given; ours is documented in scara_drake.studies)
    assert abs(float(lam10["ours: report model"]) - 0.006) < 0.0006
    # the estimate converges to the moved mass, 20.5 kg, within 0.1 kg
    assert abs(float(rows["lam 10: final estimate [kg]"]["ours: report model"]) - 20.5) < 0.1


def test_controller_comparison_agrees_with_app_g(quick_report):
    """Computed torque's open-loop margin in the comparison (the sampled loop, linearised
    through the law) is App. G's worst case at the extended configuration, computed by the
    decoupling sweep (a different route: M^-1 M_model over the 512 corners)."""
    out, _ = quick_report
    rows = {r["law"]: r for r in csv.DictReader((out / "compare_controllers.csv").open())}
    assert set(rows) >= {"computed_torque", "passivity", "adaptive_passivity", "lssvm"}
    app_g = worst_case_decoupling(0.07, [math.pi] * 3).margin_db
    assert float(rows["computed_torque"]["OL margin 7% [dB]"]) == pytest.approx(app_g, abs=0.1)


def test_every_csv_of_the_folder_is_linked_from_the_page(quick_report):
    """A reader finds each data file from report.html (the motions' time responses had no
    link: report review 26)."""
    out, _ = quick_report
    html = (out / "report.html").read_text()
    unlinked = [p.name for p in sorted(out.glob("*.csv")) if f'href="{p.name}"' not in html]
    assert not unlinked, unlinked
