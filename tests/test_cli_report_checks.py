"""What ``report`` hands to the report's writers for a command line (issue 26, the CLI's
argument checks; docs/mutation.md): the folder, ``--quick``, ``--force``, an arm's
configurations in radians and its outer loop, the echo on a terminal only, the progress on
stderr, the JSON settings and the text summary -- with the report runs
(:func:`scara_drake.report.run_report`, :func:`scara_drake.arm_report.run_arm_report`,
minutes each) replaced by spies; the refusals on one line (exit 2)."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from test_arm_cli import TWO_LINK

from scara_drake import cli


class _Spy:
    """A report writer's stand-in: records its call, prints a progress line."""

    def __init__(self):
        self.calls = []

    def __call__(self, *args, **kw):
        self.calls.append((args, kw))
        if "progress" in kw:
            kw["progress"]("section 1")
        out = Path(args[-1])
        t = [SimpleNamespace(name=n, wall_s=w, cpu_s=w / 2)
             for n, w in (("a", 1.0), ("b", 4.0), ("c", 2.0), ("d", 3.0))]
        return SimpleNamespace(items=[], out_dir=out, files=[out / "report.md"], quick=True,
                               peak_memory_mib=123.4, timings=t, elapsed_s=9.87)


@pytest.fixture
def spies(monkeypatch):
    import scara_drake.arm_report as arm_report
    import scara_drake.report as report

    s = SimpleNamespace(scara=_Spy(), arm=_Spy())
    monkeypatch.setattr(report, "run_report", s.scara)
    monkeypatch.setattr(arm_report, "run_arm_report", s.arm)
    return s


def test_the_scaras_report_gets_the_folder_quick_and_force(capsys, tmp_path, spies):
    out = tmp_path / "rep"
    assert cli.main(["report", "--out", str(out), "--quick", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    (args, kw), = spies.scara.calls
    assert Path(args[0]) == out and kw == {"quick": True, "force": False, "echo": None}
    assert doc["settings"] == {"out": str(out), "quick": True, "force": False}
    assert doc["n_files"] == 1 and doc["out_dir"] == str(out.resolve())
    assert doc["command"] == "report" and 0.0 <= doc["run_time_s"] < 60.0
    assert not spies.arm.calls
    out.mkdir(exist_ok=True)
    (out / "report.md").write_text("old")
    assert cli.main(["report", "--out", str(out), "--force", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["settings"]["force"] is True
    assert spies.scara.calls[-1][1] == {"quick": False, "force": True, "echo": None}


def test_the_default_folder_is_scara_drake_report(capsys, tmp_path, monkeypatch, spies):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["report", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["settings"]["out"] == "scara_drake_report"
    assert Path(spies.scara.calls[0][0][0]).name == "scara_drake_report"


def test_the_text_summary_and_the_three_slowest_sections(capsys, tmp_path, spies):
    out = tmp_path / "rep"
    assert cli.main(["report", "--out", str(out), "--quick"]) == 0
    lines = capsys.readouterr().out.splitlines()
    r = out.resolve()
    assert lines == [f"quick report: 1 files in {r} ({r / 'report.html'}), 9.9 s, peak memory "
                     "123 MiB", "  slowest: b 4.0 s (CPU 2.0 s)",
                     "  slowest: d 3.0 s (CPU 1.5 s)", "  slowest: c 2.0 s (CPU 1.0 s)"]
    assert cli.main(["report", "--out", str(tmp_path / "full")]) == 0
    assert capsys.readouterr().out.startswith("report: 1 files in ")


def test_on_a_terminal_the_report_is_echoed(capsys, tmp_path, monkeypatch, spies):
    monkeypatch.setattr(sys.stdout, "isatty", lambda: True)
    assert cli.main(["report", "--out", str(tmp_path / "a")]) == 0
    assert spies.scara.calls[-1][1]["echo"] is print
    # --json on a terminal: no echo, the JSON alone
    assert cli.main(["report", "--out", str(tmp_path / "b"), "--json"]) == 0
    assert spies.scara.calls[-1][1]["echo"] is None


def test_an_arms_report_gets_its_configurations_in_radians_and_its_outer_loop(
        capsys, tmp_path, spies):
    out = tmp_path / "arm"
    assert cli.main(["report", "--arm", TWO_LINK, "--out", str(out), "--q", "10,20",
                     "--q", "30,-40", "--outer-loop", "observer_corrector", "--json"]) == 0
    cap = capsys.readouterr()
    doc = json.loads(cap.out)
    assert cap.err == "section 1\n"          # the progress lines go to stderr
    (args, kw), = spies.arm.calls
    assert args[0].chain.path == Path(TWO_LINK) and Path(args[1]) == out
    cfgs = kw.pop("configurations")
    assert list(cfgs) == ["[10,20]", "[30,-40]"]
    np.testing.assert_allclose(cfgs["[30,-40]"], np.radians([30.0, -40.0]), rtol=1e-15)
    kw.pop("progress")
    assert kw == {"quick": False, "force": False, "echo": None,
                  "outer_loop": "observer_corrector"}
    assert doc["settings"] == {"out": str(out), "quick": False, "force": False,
                               "arm": TWO_LINK, "outer_loop": "observer_corrector"}
    assert not spies.scara.calls
    # no --q: the writer's own configurations; no --outer-loop: pd
    assert cli.main(["report", "--arm", TWO_LINK, "--out", str(tmp_path / "b"),
                     "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    kw = spies.arm.calls[-1][1]
    assert kw["configurations"] is None and kw["outer_loop"] == "pd"
    assert doc["settings"]["outer_loop"] == "pd"


@pytest.mark.parametrize(("argv", "line"), [
    (["--q", "10,20,30"], "--q: the report's configurations are the SCARA's; --q applies "
                          "with --arm"),
    (["--outer-loop", "pd"], "--outer-loop: the SCARA's report covers every outer loop; "
                             "--outer-loop applies with --arm")])
def test_arm_options_without_an_arm_are_refused(capsys, tmp_path, spies, argv, line):
    assert cli.main(["report", "--out", str(tmp_path / "r"), *argv]) == 2
    out = capsys.readouterr()
    assert out.err == f"scara-drake report: error: {line}\n" and out.out == ""
    assert not spies.scara.calls and not (tmp_path / "r").exists()


def test_a_folder_holding_report_files_needs_force(capsys, tmp_path, spies):
    (tmp_path / "report.md").write_text("old")
    assert cli.main(["report", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("scara-drake report: error: --out") and err.count("\n") == 1
    assert not spies.scara.calls


def test_an_arms_report_on_a_terminal_is_echoed_and_takes_pd_lowpass(capsys, tmp_path,
                                                                     monkeypatch, spies):
    monkeypatch.setattr(sys.stdout, "isatty", lambda: True)
    assert cli.main(["report", "--arm", TWO_LINK, "--out", str(tmp_path / "a"),
                     "--outer-loop", "pd_lowpass"]) == 0
    kw = spies.arm.calls[-1][1]
    assert kw["echo"] is print and kw["outer_loop"] == "pd_lowpass"


def test_a_config_files_report_table_sets_the_folder_and_quick_flags_override_it(
        capsys, tmp_path, spies):
    cfg = tmp_path / "scara.toml"
    cfg.write_text(f'[report]\nout = "{(tmp_path / "from_file").as_posix()}"\nquick = true\n')
    assert cli.main(["report", "--config", str(cfg), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["settings"] == {"out": str(tmp_path / "from_file"), "quick": True,
                               "force": False}
    (args, kw), = spies.scara.calls
    assert Path(args[0]) == tmp_path / "from_file" and kw["quick"] is True
    # a flag wins over the file's value
    assert cli.main(["report", "--config", str(cfg), "--out", str(tmp_path / "flag"),
                     "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["settings"]["out"] == str(tmp_path / "flag")
    assert Path(spies.scara.calls[-1][0][0]) == tmp_path / "flag"
