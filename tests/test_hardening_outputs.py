"""Issue 9, rows 3-6 and 11: the user's files are safe.

Every path is checked before any work, an existing file is replaced only with --force,
and content goes through a temporary file renamed into place, so a failed command leaves
nothing half-written. Each CLI test asserts the one-line error (exit code 2) naming the
option, and that the user's files are untouched.
"""

import json

import pytest

from scara_drake import cli, report

MINE = "mine\n"


def _error(capsys, code, option):
    out = capsys.readouterr()
    assert code == 2, out
    assert out.err.count("\n") == 1 and "Traceback" not in out.err
    assert f"error: {option}" in out.err
    return out.err


def _listing(folder):
    return sorted(p.name for p in folder.iterdir())


# ---------------------------------------------------------------------------- row 3
def test_row_3_report_refuses_a_folder_holding_its_files(tmp_path, capsys, monkeypatch):
    d = tmp_path / "d"
    d.mkdir()
    (d / "report.md").write_text(MINE)
    monkeypatch.chdir(tmp_path)
    err = _error(capsys, cli.main(["report", "--quick", "--out", "d"]), "--out")
    assert "report.md" in err and "--force" in err
    assert (d / "report.md").read_text() == MINE
    assert _listing(tmp_path) == ["d"]          # no staging folder left behind


def _tiny_sections(monkeypatch, fail=False):
    def section(w, params):
        w.heading("tiny")
        w.table("tiny_table", ["a"], [[1.0]])
        if fail:
            raise RuntimeError("section failed")

    monkeypatch.setattr(report, "SECTIONS", [section])


def test_row_3_force_replaces_only_the_reports_files(tmp_path, monkeypatch):
    d = tmp_path / "d"
    d.mkdir()
    (d / "report.md").write_text(MINE)
    (d / "notes.txt").write_text(MINE)
    _tiny_sections(monkeypatch)
    with pytest.raises(ValueError, match="report.md"):
        report.run_report(d, quick=True, echo=lambda s: None, progress=lambda s: None)
    w = report.run_report(d, quick=True, force=True, echo=lambda s: None,
                          progress=lambda s: None)
    assert (d / "report.md").read_text() != MINE
    assert (d / "notes.txt").read_text() == MINE
    assert _listing(d) == ["notes.txt", "report.html", "report.md", "run_times.csv",
                           "tiny_table.csv"]
    assert all(p.parent == d and p.is_file() for p in w.files)
    assert _listing(tmp_path) == ["d"]


def test_row_3_a_failing_report_leaves_the_folder_as_it_was(tmp_path, monkeypatch):
    d = tmp_path / "d"
    _tiny_sections(monkeypatch, fail=True)
    with pytest.raises(RuntimeError, match="section failed"):
        report.run_report(d, echo=lambda s: None, progress=lambda s: None)
    assert _listing(tmp_path) == []            # neither d nor a half-written staging folder


# ---------------------------------------------------------------------------- row 4
def test_row_4_export_json_writes_no_file(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "scara_controller.h").write_text(MINE)
    assert cli.main(["export", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["header"] is None and out["json_file"] is None
    assert (tmp_path / "scara_controller.h").read_text() == MINE
    assert _listing(tmp_path) == ["scara_controller.h"]


def test_row_4_export_never_replaces_without_force(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "scara_controller.h").write_text(MINE)
    err = _error(capsys, cli.main(["export"]), "--header")
    assert "scara_controller.h" in err and "--force" in err
    assert (tmp_path / "scara_controller.h").read_text() == MINE
    assert cli.main(["export", "--force"]) == 0
    assert "#ifndef" in (tmp_path / "scara_controller.h").read_text()
    # only what was asked: a JSON file alone
    assert cli.main(["export", "--json-file", "c.json"]) == 0
    assert _listing(tmp_path) == ["c.json", "scara_controller.h"]


# ---------------------------------------------------------------------------- row 5
def test_row_5_every_path_is_checked_before_anything_is_written(tmp_path, capsys,
                                                                monkeypatch):
    monkeypatch.chdir(tmp_path)
    err = _error(capsys, cli.main(["export", "--header", "ok.h", "--json-file",
                                   "/proc/x/a.json"]), "--json-file")
    assert "/proc/x" in err
    assert _listing(tmp_path) == []


def test_row_5_simulate_and_frf_csv_are_checked_before_the_work(tmp_path, capsys,
                                                                monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "run.csv").write_text(MINE)
    _error(capsys, cli.main(["simulate", "--csv", "run.csv", "--duration", "0.01"]), "--csv")
    _error(capsys, cli.main(["simulate", "--csv", "missing/run.csv"]), "--csv")
    _error(capsys, cli.main(["frf", "--csv", "run.csv"]), "--csv")
    assert (tmp_path / "run.csv").read_text() == MINE
    (tmp_path / "plots").mkdir()
    (tmp_path / "plots" / "bode_extended.png").write_text(MINE)
    _error(capsys, cli.main(["loops", "--plot", "plots"]), "--plot")
    assert (tmp_path / "plots" / "bode_extended.png").read_text() == MINE


# ---------------------------------------------------------------------------- row 6
def test_row_6_out_is_a_file(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "f").write_text(MINE)
    err = _error(capsys, cli.main(["report", "--quick", "--out", "f"]), "--out")
    assert "'f' is a file" in err
    err = _error(capsys, cli.main(["report", "--quick", "--out", "f/sub"]), "--out")
    assert "'f' is a file" in err
    assert (tmp_path / "f").read_text() == MINE and _listing(tmp_path) == ["f"]


# ---------------------------------------------------------------------------- row 11
@pytest.mark.parametrize("empty", ["", "  "])
def test_row_11_an_empty_out_is_refused(tmp_path, capsys, monkeypatch, empty):
    monkeypatch.chdir(tmp_path)
    err = _error(capsys, cli.main(["report", "--quick", "--out", empty]), "--out")
    assert "empty" in err
    _error(capsys, cli.main(["export", "--header", empty]), "--header")
    assert _listing(tmp_path) == []
