"""Issue 25 (files destroyed or replaced, leftovers after a kill, one-line errors, names)
and issue 20 item 2 (files unreadable by others): the rules of scara_drake.outputs and
the CLI's output checks.

Every CLI test runs ``main([...])`` in-process on tiny inputs and asserts the exit code,
ONE line on stderr without a traceback, and what is (not) left on disk; the kill tests run
a small writer in a subprocess that imports only scara_drake/outputs.py.
"""

import errno
import os
import signal
import stat
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from scara_drake import cli, outputs, report
from scara_drake.cli.shared import _is_output_option
from scara_drake.identification import io as ident_io
from scara_drake.outputs import (
    OutputError,
    atomic_path,
    check_output_file,
    check_output_folder,
    remove_stale_staging,
    staged_folder,
    write_atomically,
)

MINE = "mine\n"
OUTPUTS_PY = Path(outputs.__file__)
ROOT = OUTPUTS_PY.parents[1]


def _one_line(capsys, code, expected_code=2):
    """The exit code, and one line on stderr besides the report's progress lines."""
    out = capsys.readouterr()
    assert code == expected_code, out
    lines = [ln for ln in out.err.splitlines() if not ln.startswith("[")]
    assert len(lines) == 1 and "Traceback" not in out.err, out.err
    return lines[0]


def _listing(folder):
    return sorted(p.name for p in Path(folder).iterdir())


def _no_sections(monkeypatch, calls=None, action=None):
    """Replace the report's sections by one tiny table (records that it ran)."""
    def section(w, params):
        if calls is not None:
            calls.append("ran")
        w.table("tiny_table", ["a"], [[1.0]])
        if action is not None:
            action()

    monkeypatch.setattr(report, "SECTIONS", [section])


@pytest.fixture(params=[0o022, 0o077], ids=["umask022", "umask077"])
def umask(request):
    old = os.umask(request.param)
    yield request.param
    os.umask(old)


def _mode(p):
    return stat.S_IMODE(os.stat(p).st_mode)


# ------------------------------------------------------------------ 1. the umask (#20.2)
def test_files_and_the_report_folder_honour_the_umask(tmp_path, umask):
    write_atomically(tmp_path / "a.txt", "x")
    assert _mode(tmp_path / "a.txt") == 0o666 & ~umask      # 0644 under 022, 0600 under 077
    with atomic_path(tmp_path / "b.bin") as tmp:
        np.save(tmp.open("wb"), np.zeros(2))
    assert _mode(tmp_path / "b.bin") == 0o666 & ~umask
    with staged_folder(tmp_path / "rep") as stage:
        (stage / "r.md").write_text("x")
    assert _mode(tmp_path / "rep") == 0o777 & ~umask         # 0755 under 022
    assert _mode(tmp_path / "rep" / "r.md") == 0o666 & ~umask


def test_the_cli_writes_readable_files(tmp_path, monkeypatch, capsys, umask):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["export", "--header", "c.h", "--json-file", "c.json"]) == 0
    _no_sections(monkeypatch)
    assert cli.main(["report", "--quick", "--out", "rep"]) == 0
    assert {_mode(tmp_path / n) for n in ("c.h", "c.json")} == {0o666 & ~umask}
    assert _mode(tmp_path / "rep") == 0o777 & ~umask
    assert {_mode(p) for p in (tmp_path / "rep").iterdir()} == {0o666 & ~umask}


# ------------------------------------------------------------------ 2. only regular files
def _special_files(tmp_path):
    """A FIFO, and a character device (1, 3 = /dev/null's numbers) when run as root."""
    fifo = tmp_path / "fifo.h"
    os.mkfifo(fifo)
    found = [(fifo, "FIFO", stat.S_ISFIFO)]
    if os.geteuid() == 0:
        dev = tmp_path / "mynull.h"
        os.mknod(dev, stat.S_IFCHR | 0o666, os.makedev(1, 3))
        found.append((dev, "character device", stat.S_ISCHR))
    return found


def test_force_never_replaces_a_fifo_or_a_device(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    for path, kind, is_kind in _special_files(tmp_path):
        for force in ([], ["--force"]):
            err = _one_line(capsys, cli.main(["export", "--header", path.name, *force]))
            assert "--header" in err and path.name in err and kind in err
            assert is_kind(os.lstat(path).st_mode)
        with pytest.raises(OutputError, match=kind):
            check_output_file(path, force=True)
        with pytest.raises(OutputError, match=kind):
            write_atomically(path, "x")                      # the writer itself refuses
        assert is_kind(os.lstat(path).st_mode)
        link = tmp_path / f"link_to_{path.name}"
        link.symlink_to(path.name)                           # a link to one: the same
        with pytest.raises(OutputError, match=kind):
            check_output_file(link, force=True)
    if os.geteuid() != 0:
        pytest.skip("device nodes need root (the FIFO was checked)")


def test_a_folder_of_outputs_refuses_special_files_under_its_names(tmp_path):
    os.mkfifo(tmp_path / "t.csv")
    for force in (False, True):
        with pytest.raises(OutputError, match=r"t\.csv.*FIFO"):
            check_output_folder(tmp_path, writes=["*.csv"], force=force)


# ------------------------------------------------------------------ 3. two outputs, one file
@pytest.mark.parametrize("header, json_file", [
    ("same.h", "same.h"),
    ("sub/../same.h", "same.h"),            # through ..
    ("same.h", "link.h"),                   # through a symlink (link.h -> same.h)
])
def test_two_outputs_resolving_to_one_file_are_refused(tmp_path, monkeypatch, capsys,
                                                       header, json_file):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    (tmp_path / "link.h").symlink_to("same.h")
    for force in ([], ["--force"]):
        err = _one_line(capsys, cli.main(["export", "--header", header,
                                          "--json-file", json_file, *force]))
        assert "--json-file" in err and "--header" in err and "same file" in err
    assert sorted(_listing(tmp_path)) == ["link.h", "sub"]   # nothing written


def test_every_command_with_two_outputs_shares_the_rule():
    """The commands with two or more output options: each is checked by _out_file /
    _out_folder, which refuse a second output on a path already claimed."""
    parser = cli.build_parser()
    multi = {}
    for name, sub in parser._scara_subparsers.items():
        outs = [a.option_strings[0] for a in sub._actions
                if a.option_strings and _is_output_option(a)]
        if len(outs) >= 2:
            multi[name] = outs
    assert multi == {"export": ["--header", "--json-file"]}


# ------------------------------------------------------------------ 4. dangling symlinks
def test_a_dangling_symlink_is_an_existing_file(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "dangling.h").symlink_to("missing.h")
    err = _one_line(capsys, cli.main(["export", "--header", "dangling.h"]))
    assert "--header" in err and "exists" in err and "missing.h" in err
    assert (tmp_path / "dangling.h").is_symlink()
    # with --force the link itself is replaced; its target is never created
    assert cli.main(["export", "--header", "dangling.h", "--force"]) == 0
    assert not (tmp_path / "dangling.h").is_symlink()
    assert (tmp_path / "dangling.h").is_file()
    assert not (tmp_path / "missing.h").exists()
    (tmp_path / "out").symlink_to("nowhere")
    with pytest.raises(OutputError, match="nowhere"):
        check_output_folder(tmp_path / "out", writes=["*.csv"])


# ------------------------------------------------------------------ 5. clashes before work
def test_report_clashes_are_found_before_any_section_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "d" / "report.md").mkdir(parents=True)
    calls = []
    _no_sections(monkeypatch, calls)
    err = _one_line(capsys, cli.main(["report", "--quick", "--out", "d", "--force"]))
    assert "report.md" in err and "folder" in err and "--out" in err
    assert calls == []
    assert _listing(tmp_path) == ["d"] and _listing(tmp_path / "d") == ["report.md"]


def test_loops_plot_clashes_are_found_before_the_analysis(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "p" / "bode_0_0_0.png").mkdir(parents=True)

    def no_analysis(*a, **k):
        raise AssertionError("the analysis ran before the output check")

    monkeypatch.setattr(cli.design, "open_loop", no_analysis)
    err = _one_line(capsys, cli.main(["loops", "--q", "0,0,0", "--n-freq", "20",
                                      "--plot", "p", "--force"]))
    assert "--plot" in err and "bode_0_0_0.png" in err


# ------------------------------------------------------------------ 6. empty paths
@pytest.mark.parametrize("argv, option", [
    (["simulate", "--motion", "1", "--duration", "0.05", "--csv", ""], "--csv"),
    (["frf", "--n", "5", "--csv", ""], "--csv"),
    (["loops", "--q", "0,0,0", "--n-freq", "20", "--plot", ""], "--plot"),
    (["simulate", "--motion", "1", "--duration", "0.05", "--config", ""], "--config"),
    (["--config", " ", "simulate", "--motion", "1", "--duration", "0.05"], "--config"),
    (["report", "--out", ""], "--out"),
    (["export", "--header", ""], "--header"),
    (["export", "--json-file", ""], "--json-file"),
    (["identify", "--method", "ls", "--data", ""], "--data"),
])
def test_an_empty_path_is_an_error_naming_the_option(tmp_path, monkeypatch, capsys, argv,
                                                     option):
    monkeypatch.chdir(tmp_path)
    err = _one_line(capsys, cli.main(argv))
    assert option in err and "empty" in err
    assert _listing(tmp_path) == []


# ------------------------------------------------------------------ 7. one line, no traceback
def test_report_on_a_full_disk_is_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    _no_sections(monkeypatch)

    def full(self, elapsed):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(report.ReportWriter, "write_markdown", full)
    err = _one_line(capsys, cli.main(["report", "--quick", "--out", "d"]))
    assert "No space left on device" in err and "'d'" in err
    assert _listing(tmp_path) == []                         # no d, no staging folder


@pytest.mark.parametrize("argv, option", [
    (["frf", "--n", "5", "--csv", "a" * 300 + ".csv"], "--csv"),
    (["export", "--header", "h" * 256], "--header"),
    (["report", "--quick", "--out", "r" * 300], "--out"),
    (["loops", "--q", "0,0,0", "--n-freq", "20", "--plot", "p" * 300 + "/x"], "--plot"),
])
def test_a_name_over_255_bytes_is_one_line(tmp_path, monkeypatch, capsys, argv, option):
    monkeypatch.chdir(tmp_path)
    err = _one_line(capsys, cli.main(argv))
    assert "255" in err and option in err
    assert _listing(tmp_path) == []


def test_a_long_name_within_the_limit_is_written(tmp_path):
    p = tmp_path / ("n" * 255)                 # the staging name must not overflow
    write_atomically(p, "x")
    assert p.read_text() == "x" and _listing(tmp_path) == [p.name]


class _FullStdout:
    """sys.stdout on a full device: every write fails with ENOSPC."""

    def write(self, text):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def flush(self):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_stdout_on_a_full_device_is_one_line(monkeypatch, capsys):
    monkeypatch.setattr(sys, "stdout", _FullStdout())
    # the final PD gains: the default observer-corrector's export also warns (on stderr)
    # that its report gains fail the bandwidth requirement
    err = _one_line(capsys, cli.main(["export", "--json", "--outer-loop", "pd", "--gains",
                                      "final"]))
    assert "standard output" in err and "No space left" in err


def _run_cli(args, tmp_path, env=None, **kw):
    e = dict(os.environ, PYTHONPATH=str(ROOT), **(env or {}))
    return subprocess.run([sys.executable, "-m", "scara_drake.cli", *args], cwd=tmp_path,
                          env=e, capture_output=True, text=True, timeout=120, **kw)


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_frf_json_into_dev_full_is_one_line(tmp_path):
    with open("/dev/full", "w") as full:
        e = dict(os.environ, PYTHONPATH=str(ROOT))
        r = subprocess.run([sys.executable, "-m", "scara_drake.cli", "frf", "--n", "50",
                            "--json"], cwd=tmp_path, env=e, stdout=full,
                           stderr=subprocess.PIPE, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "standard output" in r.stderr, r.stderr


def test_an_unknown_mplbackend_does_not_break_loops_plot(tmp_path):
    r = _run_cli(["loops", "--q", "0,0,0", "--n-freq", "20", "--plot", "p"], tmp_path,
                 env={"MPLBACKEND": "nonexistent"})
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr and r.stderr.count("\n") <= 1
    assert "MPLBACKEND" in r.stderr
    assert len(_listing(tmp_path / "p")) == 3


def test_loops_plot_on_a_full_disk_leaves_no_empty_folder(tmp_path, monkeypatch, capsys):
    from matplotlib.figure import Figure

    monkeypatch.chdir(tmp_path)

    def full(self, *a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(Figure, "savefig", full)
    err = _one_line(capsys, cli.main(["loops", "--q", "0,0,0", "--n-freq", "20",
                                      "--plot", "plots"]))
    assert "--plot" in err and "No space left" in err
    assert _listing(tmp_path) == []                         # no empty plots/


def test_an_existing_plot_folder_is_kept_after_a_failure(tmp_path, monkeypatch, capsys):
    from matplotlib.figure import Figure

    monkeypatch.chdir(tmp_path)
    (tmp_path / "plots").mkdir()
    monkeypatch.setattr(Figure, "savefig", lambda *a, **k: (_ for _ in ()).throw(
        OSError(errno.ENOSPC, "No space left on device")))
    _one_line(capsys, cli.main(["loops", "--q", "0,0,0", "--n-freq", "20", "--plot",
                                "plots"]))
    assert _listing(tmp_path) == ["plots"]                  # the user's folder stays


# ------------------------------------------------------------------ 8. Ctrl-C and SIGTERM
def _interrupt():
    raise KeyboardInterrupt


def _sigterm():
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(5)                          # the handler raises before this returns


@pytest.mark.parametrize("action, code, word", [(_interrupt, 130, "interrupted"),
                                                (_sigterm, 143, "SIGTERM")])
def test_ctrl_c_and_sigterm_during_report(tmp_path, monkeypatch, capsys, action, code, word):
    monkeypatch.chdir(tmp_path)
    _no_sections(monkeypatch, action=action)
    before = signal.getsignal(signal.SIGTERM)
    t0 = time.perf_counter()
    err = _one_line(capsys, cli.main(["report", "--quick", "--out", "d"]), code)
    assert time.perf_counter() - t0 < 4
    assert word in err and "report" in err
    assert _listing(tmp_path) == []                         # staging folder removed
    assert signal.getsignal(signal.SIGTERM) is before       # handler restored


def test_ctrl_c_during_an_atomic_write_leaves_the_old_file(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "c.h").write_text(MINE)
    monkeypatch.setattr(cli.design, "controller_coefficients",
                        lambda *a, **k: _interrupt())
    _one_line(capsys, cli.main(["export", "--header", "c.h", "--force"]), 130)
    assert (tmp_path / "c.h").read_text() == MINE and _listing(tmp_path) == ["c.h"]


_SLOW_WRITER = textwrap.dedent("""
    import importlib.util, sys, time
    spec = importlib.util.spec_from_file_location("outputs", sys.argv[1])
    outputs = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(outputs)
    folder = sys.argv[2]
    with outputs.staged_folder(folder + "/rep") as stage:
        (stage / "report.md").write_text("half")
        with outputs.atomic_path(folder + "/sim.csv") as tmp:
            tmp.write_text("half")
            print("ready", flush=True)
            time.sleep(60)
""")


def test_staging_files_of_a_killed_writer_are_removed_by_the_next_write(tmp_path):
    script = tmp_path / "slow.py"
    script.write_text(_SLOW_WRITER)
    work = tmp_path / "work"
    work.mkdir()
    proc = subprocess.Popen([sys.executable, str(script), str(OUTPUTS_PY), str(work)],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
    finally:
        proc.kill()                                          # SIGKILL: no cleanup runs
        proc.wait()
        proc.stdout.close()
    left = _listing(work)
    assert len(left) == 2 and all(f"{proc.pid}-" in n for n in left), left
    assert any(n.startswith(".sim.csv.") and n.endswith(".part") for n in left)
    assert any(n.startswith(".rep.partial-") for n in left)
    write_atomically(work / "other.txt", "x")                # the next write cleans up
    assert _listing(work) == ["other.txt"]


def test_staging_files_of_live_or_foreign_owners_are_kept(tmp_path):
    host, boot = outputs._host_tag(), outputs._boot_tag()
    live = f".a.csv.{os.getpid()}-{host}-{boot}.xyz.part"         # this process: alive
    parent = f".b.csv.{os.getppid()}-{host}-{boot}.xyz.part"      # our parent: alive
    foreign = f".c.csv.{2**22 + 7}-{'f' * 8}-{boot}.xyz.part"     # another host's
    untagged = ".d.csv.abc123.part"                               # an old-style name
    for n in (live, parent, foreign, untagged):
        (tmp_path / n).write_text("x")
    dead = _dead_pid()
    stale = f".e.csv.{dead}-{host}-{boot}.xyz.part"
    (tmp_path / stale).write_text("x")
    (tmp_path / f".rep.partial-{dead}-{host}-{boot}-q1w2").mkdir()
    removed = remove_stale_staging(tmp_path)
    assert sorted(p.name for p in removed) == sorted(
        [stale, f".rep.partial-{dead}-{host}-{boot}-q1w2"])
    assert _listing(tmp_path) == sorted([live, parent, foreign, untagged])


def _dead_pid():
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


# ------------------------------------------------------------------ 9. identify's CSV
def _run_csv(path, t, header_extra=""):
    cols = ["t_s", "q_shoulder_rad", "q_elbow_rad", "q_wrist_rad", "tau_shoulder_Nm",
            "tau_elbow_Nm", "tau_wrist_Nm"]
    rows = [",".join(f"{v:g}" for v in [tk, 0.1 * k, 0, 0, 1, 0, 0])
            for k, tk in enumerate(t)]
    path.write_text(",".join(cols) + header_extra + "\n"
                    + "\n".join(r + (",9" if header_extra else "") for r in rows) + "\n")
    return path


def test_identify_refuses_a_duplicated_column(tmp_path, monkeypatch, capsys):
    p = _run_csv(tmp_path / "run.csv", np.arange(10) * 1e-3, header_extra=",t_s")
    with pytest.raises(ValueError, match="t_s.*(twice|more than once)"):
        ident_io.load_run_csv(p)
    err = _one_line(capsys, cli.main(["identify", "--method", "ls", "--data", str(p)]))
    assert "t_s" in err


def test_identify_says_a_reversed_time_column_decreases(tmp_path, capsys):
    p = _run_csv(tmp_path / "run.csv", np.arange(10)[::-1] * 1e-3)
    with pytest.raises(ValueError, match="t_s.*decreas"):
        ident_io.load_run_csv(p)
    err = _one_line(capsys, cli.main(["identify", "--method", "ls", "--data", str(p)]))
    assert "decreas" in err and "t_s" in err


def test_identify_refuses_a_repeated_time(tmp_path):
    t = np.arange(10) * 1e-3
    t[5] = t[4]
    with pytest.raises(ValueError, match="t_s.*row 7"):
        ident_io.load_run_csv(_run_csv(tmp_path / "run.csv", t))

