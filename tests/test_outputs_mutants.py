"""Tests for the surviving mutants of scara_drake/outputs.py (issue 26, docs/mutation.md).

They live apart from the module's main test files so that mutmut re-tests only the
survivors when tests are added here: editing a test file resets every verdict of the
functions its tests cover (a full re-run of the module).
"""

from __future__ import annotations

import errno
import hashlib
import io
import os
import socket
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from scara_drake import outputs
from scara_drake.outputs import (
    OutputError,
    check_output_file,
    check_output_folder,
    remove_stale_staging,
    staged_folder,
)


def _names(folder):
    return sorted(p.name for p in folder.iterdir())


def test_staging_files_of_an_earlier_boot_are_removed_whatever_their_pid(tmp_path):
    """Same host, another boot: every process of that boot is gone, even if its pid is
    alive now (this process's own pid here). A boot tag "0" (no boot id) proves nothing."""
    host, boot = outputs._host_tag(), outputs._boot_tag()
    if boot == "0":
        pytest.skip("this system has no boot id")
    other_boot = "0123abcd" if boot != "0123abcd" else "89abcdef"
    earlier = f".a.csv.{os.getpid()}-{host}-{other_boot}.xyz.part"
    earlier_dir = f".rep.partial-{os.getpid()}-{host}-{other_boot}-q1w2"
    unknown = f".b.csv.{os.getpid()}-{host}-0.xyz.part"
    (tmp_path / earlier).write_text("x")
    (tmp_path / earlier_dir).mkdir()
    (tmp_path / unknown).write_text("x")
    removed = remove_stale_staging(tmp_path)
    assert sorted(p.name for p in removed) == sorted([earlier, earlier_dir])
    assert _names(tmp_path) == [unknown]


def test_a_file_that_appeared_meanwhile_is_not_replaced_without_force(tmp_path):
    folder = tmp_path / "rep"
    folder.mkdir()
    names = [f"f{i}.csv" for i in range(7)]
    with pytest.raises(OutputError) as err, staged_folder(folder) as stage:
        for n in names:
            (stage / n).write_text("new")
            (folder / n).write_text("old")          # another writer, meanwhile
        (stage / "z.md").write_text("new")
    assert str(err.value) == (f"{str(folder)!r} now holds f0.csv, f1.csv, f2.csv, f3.csv, "
                              "f4.csv; nothing was replaced (use --force)")
    assert _names(folder) == names and all((folder / n).read_text() == "old" for n in names)
    assert _names(tmp_path) == ["rep"]               # the staging folder is gone


def test_with_force_every_file_moves_in_and_is_reported_in_order(tmp_path):
    folder = tmp_path / "rep"
    folder.mkdir()
    (folder / "b.csv").write_text("old")
    (folder / "keep.txt").write_text("mine")
    moved = []
    with staged_folder(folder, force=True,
                       on_move=lambda src, dst: moved.append((src.name, dst))) as stage:
        for n in ("c.csv", "a.csv", "b.csv"):
            (stage / n).write_text(n)
    assert moved == [(n, folder / n) for n in ("a.csv", "b.csv", "c.csv")]
    assert _names(folder) == ["a.csv", "b.csv", "c.csv", "keep.txt"]
    assert (folder / "b.csv").read_text() == "b.csv" and (folder / "keep.txt").read_text() == "mine"


def test_a_folder_where_a_file_goes_is_never_replaced(tmp_path):
    folder = tmp_path / "rep"
    (folder / "a.csv").mkdir(parents=True)
    with pytest.raises(OutputError) as err, staged_folder(folder, force=True) as stage:
        (stage / "b.csv").write_text("new")
        (stage / "a.csv").write_text("new")
    assert str(err.value) == f"{str(folder / 'a.csv')!r} is a folder; nothing was replaced"
    assert _names(folder) == ["a.csv"] and (folder / "a.csv").is_dir()


def test_write_failures_in_the_stage_name_the_target(tmp_path):
    target = tmp_path / "rep"
    with pytest.raises(OutputError) as err, staged_folder(target) as stage:
        raise PermissionError(errno.EACCES, "Permission denied", str(stage / "x.csv"))
    assert str(err.value) == f"cannot write {str(target)!r}: Permission denied; nothing was written"
    with pytest.raises(OutputError, match="No space left"), staged_folder(target):
        raise OSError(errno.ENOSPC, "No space left on device")
    # an OSError about a file elsewhere is not the report's: it passes through unchanged
    with pytest.raises(FileNotFoundError) as err, staged_folder(target):
        raise FileNotFoundError(errno.ENOENT, "No such file", str(tmp_path / "input.csv"))
    assert err.value.filename == str(tmp_path / "input.csv")
    with pytest.raises(PermissionError), staged_folder(target):
        raise PermissionError(errno.EACCES, "Permission denied", 42)
    assert not target.exists() and _names(tmp_path) == []


@pytest.mark.parametrize("fmt,name", [
    (stat.S_IFDIR, "a folder"), (stat.S_IFIFO, "a FIFO (named pipe)"),
    (stat.S_IFCHR, "a character device"), (stat.S_IFBLK, "a block device"),
    (stat.S_IFSOCK, "a socket"), (stat.S_IFLNK, "not a regular file"), (stat.S_IFREG, None),
])
def test_every_kind_of_file_is_named(fmt, name):
    assert outputs._kind(fmt | 0o644) == name


def test_a_socket_is_refused_by_name(tmp_path):
    path = tmp_path / "s.csv"
    with socket.socket(socket.AF_UNIX) as sock:
        try:
            sock.bind(str(path))
        except OSError:
            pytest.skip("no Unix sockets here")
        with pytest.raises(OutputError) as err:
            check_output_file(path, force=True)
    assert str(err.value) == (f"output: {str(path)!r} is a socket; only regular files are "
                              "ever replaced (with or without --force)")


def test_output_folder_errors_name_the_folder(tmp_path):
    link = tmp_path / "rep"
    link.symlink_to("gone")
    with pytest.raises(OutputError) as err:
        check_output_folder(link)
    assert str(err.value) == (f"output folder: {str(link)!r} exists (a symlink to 'gone', "
                              "which does not exist); give a folder")
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputError) as err:
        check_output_folder(tmp_path / "f" / "rep")
    assert str(err.value) == (f"output folder: {str(tmp_path / 'f')!r} is a file, so it cannot "
                              f"hold the folder {str(tmp_path / 'f' / 'rep')!r}")
    folder = tmp_path / "out"
    folder.mkdir()
    os.mkfifo(folder / "a.csv")
    with pytest.raises(OutputError) as err:
        check_output_folder(folder, writes=["*.csv"], what="--out")
    assert str(err.value) == (f"--out: {str(folder / 'a.csv')!r} is a FIFO (named pipe) where "
                              "this writes a file; only regular files are ever replaced (with "
                              "or without --force): move it away or choose another folder")
    os.unlink(folder / "a.csv")
    for n in ("b.csv", "a.csv"):
        (folder / n).write_text("x")
    with pytest.raises(OutputError, match=r"holds files this would replace \(a\.csv, b\.csv\); "):
        check_output_folder(folder, writes=["*.csv"])


def _read_only(monkeypatch, *read_only):
    """os.access as on a file system where ``read_only`` folders cannot be written."""
    real = os.access

    def access(path, mode):
        if os.path.abspath(path) in {os.path.abspath(p) for p in read_only} and mode & os.W_OK:
            return False
        return real(path, mode)

    monkeypatch.setattr(outputs.os, "access", access)


def test_an_output_folder_needs_write_permission(tmp_path, monkeypatch):
    ro = tmp_path / "ro"
    ro.mkdir()
    _read_only(monkeypatch, ro)
    with pytest.raises(OutputError) as err:
        check_output_folder(ro / "rep")
    assert str(err.value) == (f"output folder: cannot create {str(ro / 'rep')!r}: no permission "
                              f"to write in {str(ro)!r}")
    with pytest.raises(OutputError) as err:
        check_output_folder(ro)
    assert str(err.value) == f"output folder: no permission to write in {str(ro)!r}"
    (ro / "rep").mkdir()                      # an existing folder inside: its own rights count
    assert check_output_folder(ro / "rep") == ro / "rep"


def test_bad_paths_are_named(tmp_path):
    for bad in (b"x.csv", 42):
        with pytest.raises(OutputError) as err:
            check_output_file(bad)
        assert str(err.value) == f"output: expected a path, got {bad!r}"
    with pytest.raises(OutputError) as err:
        check_output_file("  ")
    assert str(err.value) == "output: empty path (give a file or folder name)"
    with pytest.raises(OutputError) as err:
        check_output_file("a\0b.csv")
    assert str(err.value) == "output: the path 'a\\x00b.csv' holds a NUL character"
    limit = min(outputs.NAME_MAX, os.pathconf(tmp_path, "PC_NAME_MAX"))
    longest = "n" * limit
    assert check_output_file(tmp_path / longest) == tmp_path / longest
    with pytest.raises(OutputError) as err:
        check_output_file(tmp_path / (longest + "é"))
    assert str(err.value) == (f"output: the name {'n' * 40!r}... is {limit + 2} bytes long; the "
                              f"file system allows at most {limit}")


def test_the_file_systems_name_limit_is_read_from_the_nearest_folder(tmp_path, monkeypatch):
    sub = tmp_path / "sub"
    sub.mkdir()
    real = os.pathconf

    def pathconf(path, name):
        if os.path.abspath(path) == str(sub):
            raise ValueError("no such configuration value here")
        return 100 if name == "PC_NAME_MAX" else real(path, name)

    monkeypatch.setattr(outputs.os, "pathconf", pathconf)
    assert check_output_file(sub / ("n" * 100)) == sub / ("n" * 100)
    with pytest.raises(OutputError, match="is 101 bytes long; the file system allows at most 100$"):
        check_output_file(sub / ("n" * 101))


def test_output_file_errors_name_the_file_and_its_folder(tmp_path, monkeypatch):
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputError) as err:
        check_output_file(tmp_path / "f" / "x.csv")
    assert str(err.value) == (f"output: {str(tmp_path / 'f')!r} is a file, so it cannot hold "
                              f"{str(tmp_path / 'f' / 'x.csv')!r}")
    with pytest.raises(OutputError) as err:
        check_output_file(tmp_path / "no" / "x.csv", what="--csv")
    assert str(err.value) == (f"--csv: cannot write {str(tmp_path / 'no' / 'x.csv')!r}: the "
                              f"folder {str(tmp_path / 'no')!r} does not exist")
    p = tmp_path / "old.csv"
    p.write_text("mine")
    with pytest.raises(OutputError) as err:
        check_output_file(p)
    assert str(err.value) == (f"output: {str(p)!r} exists; refusing to replace it (use "
                              "--force, or force=True, to replace it)")
    ro = tmp_path / "ro"
    ro.mkdir()
    _read_only(monkeypatch, ro)
    with pytest.raises(OutputError) as err:
        check_output_file(ro / "x.csv")
    assert str(err.value) == (f"output: cannot write {str(ro / 'x.csv')!r}: no permission to "
                              f"write in {str(ro)!r}")


def test_the_staging_name_carries_64_characters_of_the_target_and_its_owner(tmp_path):
    name = "abcdefghij" * 10 + ".csv"
    with outputs.atomic_path(tmp_path / name) as tmp:
        assert tmp.parent == tmp_path
        assert tmp.name.startswith(f".{name[:64]}.{outputs._owner_tag()}.")
        assert tmp.name.endswith(".part")
        tmp.write_text("x")
    assert (tmp_path / name).read_text() == "x"


def test_the_umask_is_read_without_changing_it(monkeypatch):
    status = Path("/proc/self/status")
    if not status.is_file() or "Umask:" not in status.read_text():
        pytest.skip("no Umask line in /proc/self/status")
    old = os.umask(0o027)
    try:
        def no_umask(mask):
            raise AssertionError("os.umask called although the kernel tells the umask")

        with monkeypatch.context() as m:
            m.setattr(outputs.os, "umask", no_umask)
            assert outputs._umask() == 0o027
    finally:
        os.umask(old)


@pytest.mark.parametrize("status", [None, "Name:\tpython\nUmask:\tzz\n"])
def test_without_the_kernels_word_the_umask_is_read_and_restored(monkeypatch, status):
    real_open = open

    def fake_open(path, *args, **kwargs):
        if str(path) == "/proc/self/status":
            if status is None:
                raise FileNotFoundError(errno.ENOENT, "No such file", str(path))
            return io.StringIO(status)
        return real_open(path, *args, **kwargs)

    monkeypatch.setattr("builtins.open", fake_open)
    old = os.umask(0o027)
    try:
        assert outputs._umask() == 0o027
        assert os.umask(0o027) == 0o027          # left as it was
    finally:
        os.umask(old)


def test_tags_of_odd_host_names_and_of_a_system_without_a_boot_id(monkeypatch):
    tag = outputs._short_hash("host\udcff")                  # undecodable bytes in a name
    assert tag == hashlib.sha256(b"host?").hexdigest()[:8]
    real = Path.read_text

    def read_text(self, *args, **kwargs):
        if str(self) == "/proc/sys/kernel/random/boot_id":
            raise FileNotFoundError(errno.ENOENT, "No such file", str(self))
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Path, "read_text", read_text)
    assert outputs._boot_id() == "" and outputs._boot_tag() == "0"


def test_a_path_that_cannot_be_examined_is_named(tmp_path):
    loop = tmp_path / "loop.csv"
    loop.symlink_to("other.csv")
    (tmp_path / "other.csv").symlink_to("loop.csv")
    with pytest.raises(OutputError) as err:
        check_output_file(loop, force=True)
    assert str(err.value) == (f"cannot use {str(loop)!r}: "
                              f"{os.strerror(errno.ELOOP)}")
    with pytest.raises(OutputError) as err:
        check_output_file(tmp_path, force=True)
    assert str(err.value) == f"output: {str(tmp_path)!r} is a folder, not a file"


def test_only_staging_entries_of_the_right_kind_are_removed(tmp_path, monkeypatch):
    """A dead writer's staging names are removed only as what they are (a file name as a
    regular file, a folder name as a real folder): a folder, a symlink or a regular file
    under another kind's name is kept, and one kept or unremovable entry stops nothing."""
    host, boot = outputs._host_tag(), outputs._boot_tag()
    dead = _dead_pid()

    def file_name(i):
        return f".f{i}.csv.{dead}-{host}-{boot}.xyz.part"

    def dir_name(i):
        return f".r{i}.partial-{dead}-{host}-{boot}-q{i}"

    (tmp_path / "mine.csv").write_text("the user's")
    odd = [file_name(0), dir_name(0), file_name(1)]
    (tmp_path / odd[0]).mkdir()                              # a folder under a file's name
    (tmp_path / odd[1]).write_text("x")                      # a file under a folder's name
    (tmp_path / odd[2]).symlink_to("mine.csv")               # a link under a file's name
    stale = [file_name(i) for i in range(2, 8)]
    for n in stale:
        (tmp_path / n).write_text("x")
    stuck = [dir_name(i) for i in range(1, 4)]
    for n in stuck:
        (tmp_path / n).mkdir()
    odd2 = file_name(9)
    (tmp_path / odd2).mkdir()
    removed = remove_stale_staging(tmp_path)
    assert sorted(p.name for p in removed) == sorted([*stale, *stuck])
    assert _names(tmp_path) == sorted([*odd, odd2, "mine.csv"])
    for n in stale:
        (tmp_path / n).write_text("x")
    for n in stuck:
        (tmp_path / n).mkdir()

    def rmtree(path, *args, **kwargs):
        raise PermissionError(errno.EACCES, "Permission denied", str(path))

    monkeypatch.setattr(outputs.shutil, "rmtree", rmtree)
    removed = remove_stale_staging(tmp_path)
    assert sorted(p.name for p in removed) == sorted(stale)
    assert _names(tmp_path) == sorted([*odd, *stuck, odd2, "mine.csv"])
    assert (tmp_path / "mine.csv").read_text() == "the user's"


def _dead_pid():
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_a_long_list_of_clashes_shows_five_and_counts_the_rest(tmp_path):
    for count, shown in ((5, "a.csv, b.csv, c.csv, d.csv, e.csv"),
                         (6, "a.csv, b.csv, c.csv, d.csv, e.csv and 1 more"),
                         (7, "a.csv, b.csv, c.csv, d.csv, e.csv and 2 more")):
        folder = tmp_path / f"out{count}"
        folder.mkdir()
        for n in "abcdefg"[:count]:
            (folder / f"{n}.csv").write_text("x")
        with pytest.raises(OutputError) as err:
            check_output_folder(folder, writes=["*.csv"])
        assert str(err.value) == (f"output folder: {str(folder)!r} holds files this would "
                                  f"replace ({shown}); use --force (force=True) to replace "
                                  "them, or another folder")


def test_without_a_boot_id_no_other_boot_is_known_to_be_over(tmp_path, monkeypatch):
    """On a system that gives no boot id (tag "0") a staging file tagged with a boot id
    cannot be told to be older than this boot: kept, whatever its pid."""
    monkeypatch.setattr(outputs, "_boot_id", lambda: "")
    host = outputs._host_tag()
    name = f".a.csv.{_dead_pid()}-{host}-0123abcd.xyz.part"
    (tmp_path / name).write_text("x")
    assert remove_stale_staging(tmp_path) == [] and _names(tmp_path) == [name]


def test_a_symlink_to_an_existing_file_is_refused_as_an_existing_file(tmp_path):
    (tmp_path / "target.csv").write_text("x")
    link = tmp_path / "link.csv"
    link.symlink_to("target.csv")
    with pytest.raises(OutputError) as err:
        check_output_file(link)
    assert str(err.value) == (f"output: {str(link)!r} exists; refusing to replace it (use "
                              "--force, or force=True, to replace it)")


def test_an_error_about_a_relative_path_passes_through_when_the_cwd_is_gone(tmp_path,
                                                                         monkeypatch):
    gone = tmp_path / "gone"
    gone.mkdir()
    monkeypatch.chdir(gone)
    gone.rmdir()
    with pytest.raises(PermissionError), staged_folder(tmp_path / "rep"):
        raise PermissionError(errno.EACCES, "Permission denied", "input.csv")
