"""Writing the user's files safely: check every output path first, never replace a file
without being told to, and never leave a half-written file behind.

Every command and library function that writes files goes through here:

* :func:`check_output_file` -- before any work: the path is not empty, no part of it is
  longer than the file system allows, it is not a folder, its folder exists, and an
  existing file is replaced only with ``force=True``;
* :func:`write_atomically` / :func:`atomic_path` -- the content goes to a temporary file in
  the same folder that is renamed over the target when complete (``os.replace`` is atomic
  on POSIX and Windows), so a failure leaves the old file or nothing;
* :func:`check_output_folder` and :func:`staged_folder` -- a folder of many files (the
  report): refused if it holds files the job writes, unless ``force``; the job writes into
  a hidden staging folder next to it, moved into place only when the job succeeded.

Rules every writer follows:

* Only regular files are ever replaced. A path holding anything else -- a folder, a FIFO,
  a device node, a socket -- is refused by name, with or without ``force`` (``--force
  --csv /dev/null`` must never replace the system's ``/dev/null``).
* A symlink is an existing file, dangling or not: refused without ``force``. With
  ``force`` the LINK ITSELF is replaced by a regular file (``os.replace`` on the link's
  path); its target, which may lie anywhere, is never written to or created.
* Files get mode ``0o666 & ~umask`` (0644 under umask 022) and the report folder
  ``0o777 & ~umask`` (0755), as ``open`` and ``mkdir`` would give them; the temporaries of
  ``mkstemp`` / ``mkdtemp`` (0600 / 0700) are set to it before the rename, so the file
  appears with its final mode in one step.
* Staging names carry their owner: ``.<name>.<pid>-<host>-<boot>.<random>.part`` for a file
  and ``.<name>.partial-<pid>-<host>-<boot>-<random>/`` for a folder, where ``<host>`` and
  ``<boot>`` are 8 hex digits of hashes of the host name and of the kernel's boot id
  (``/proc/sys/kernel/random/boot_id``; ``0`` where there is none). A process killed with
  SIGKILL cannot clean up, so every later write into the same folder
  (:func:`remove_stale_staging`) removes staging files whose owner is dead: same host and
  boot, and ``os.kill(pid, 0)`` raises ``ProcessLookupError``; or same host and an earlier
  boot (every process of that boot is gone). Staging files of a live process, of another
  host (a shared network folder) or without an owner tag are never touched. (A dead
  writer's pid reused by a new process keeps its file until that process ends: the
  conservative side.)

Errors are :class:`OutputError` (a ``ValueError``) naming the path and what is wrong.
"""

from __future__ import annotations

import contextlib
import errno
import fnmatch
import hashlib
import os
import re
import shutil
import socket
import stat
import tempfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

__all__ = ["OutputError", "check_output_file", "check_output_folder", "write_atomically",
           "atomic_path", "staged_folder", "remove_stale_staging", "NAME_MAX"]

#: The longest file name (one path component, in bytes) accepted: POSIX file systems'.
NAME_MAX = 255
#: Errors of a write that ran out of room or hit a broken device: reported naming the target.
_WRITE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EIO,
                 errno.ENAMETOOLONG}


class OutputError(ValueError):
    """An output path that cannot or must not be written; the message names it."""


# ----------------------------------------------------------------------- modes and kinds
def _umask() -> int:
    """The process's umask, read without changing it where the kernel says it (Linux)."""
    with contextlib.suppress(OSError, ValueError):
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _kind(mode: int) -> str | None:
    """What a non-regular file is ("a folder", "a FIFO", ...); None for a regular file."""
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return None if stat.S_ISREG(mode) else "not a regular file"


def _existing_kind(p: Path) -> str | None:
    """None if nothing is at ``p`` or a regular file (or a link to one, or a dangling link);
    otherwise what is there."""
    try:
        st = os.stat(p)
    except (FileNotFoundError, NotADirectoryError):
        return None                       # nothing, a dangling symlink, or a file above
    except OSError as err:
        raise OutputError(f"cannot use {str(p)!r}: {err.strerror or err}") from None
    return _kind(st.st_mode)


def _refuse_non_regular(p: Path, what: str) -> None:
    kind = _existing_kind(p)
    if kind is not None:
        if kind == "a folder":
            raise OutputError(f"{what}: {str(p)!r} is a folder, not a file")
        raise OutputError(f"{what}: {str(p)!r} is {kind}; only regular files are ever "
                          "replaced (with or without --force)")


# ----------------------------------------------------------------------- staging names
def _short_hash(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8", "replace")).hexdigest()[:8]


def _boot_id() -> str:
    with contextlib.suppress(OSError):
        return Path("/proc/sys/kernel/random/boot_id").read_text().strip()
    return ""


def _host_tag() -> str:
    return _short_hash(socket.gethostname())


def _boot_tag() -> str:
    boot = _boot_id()
    return _short_hash(boot) if boot else "0"


def _owner_tag() -> str:
    """``<pid>-<host>-<boot>``: who owns a staging file (module docstring)."""
    return f"{os.getpid()}-{_host_tag()}-{_boot_tag()}"


def _stem(name: str) -> str:
    """The target's name as it appears in a staging name: at most 64 characters, so that
    the staging name stays below :data:`NAME_MAX` whenever the target's name does."""
    return name[:64]


_STALE_FILE = re.compile(r"^\..*\.(\d+)-([0-9a-f]{8})-([0-9a-f]{8}|0)\.[^.]+\.part$")
_STALE_DIR = re.compile(r"^\..*\.partial-(\d+)-([0-9a-f]{8})-([0-9a-f]{8}|0)-[^/]+$")


def _owner_dead(pid: int, host: str, boot: str) -> bool:
    if host != _host_tag():
        return False                      # another machine's: cannot tell, leave it
    if boot != _boot_tag():
        return boot != "0" and _boot_tag() != "0"   # an earlier boot: every process gone
    if pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)  # pragma: no mutate (a mutant would signal live processes)
    except ProcessLookupError:
        return True
    except OSError:
        return False                      # EPERM: alive, another user's
    return False


def remove_stale_staging(folder: str | os.PathLike) -> list[Path]:
    """Remove the staging files and folders in ``folder`` left by writers that died (killed
    with SIGKILL, a power cut): see the module docstring for how an owner is known to be
    dead. Returns what was removed; never raises."""
    removed: list[Path] = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for e in entries:
        m_file, m_dir = _STALE_FILE.match(e.name), _STALE_DIR.match(e.name)
        m = m_file or m_dir
        if m is None or not _owner_dead(int(m.group(1)), m.group(2), m.group(3)):
            continue
        try:
            if m_dir and e.is_dir(follow_symlinks=False):
                shutil.rmtree(e.path)
            elif m_file and e.is_file(follow_symlinks=False):
                os.unlink(e.path)
            else:
                continue
        except OSError:
            continue
        removed.append(Path(e.path))
    return removed


# ----------------------------------------------------------------------- path checks
def _name_max(p: Path) -> int:
    for anc in [p, *p.parents]:
        with contextlib.suppress(OSError, ValueError):
            if anc.is_dir():
                return int(os.pathconf(anc, "PC_NAME_MAX"))
    return NAME_MAX


def _as_path(path: str | os.PathLike, what: str) -> Path:
    text = os.fspath(path) if isinstance(path, str | os.PathLike) else None
    if text is None or isinstance(text, bytes):
        raise OutputError(f"{what}: expected a path, got {path!r}")
    if text.strip() == "":
        raise OutputError(f"{what}: empty path (give a file or folder name)")
    if "\0" in text:
        raise OutputError(f"{what}: the path {text!r} holds a NUL character")
    p = Path(text)
    limit = min(_name_max(p), NAME_MAX)
    for part in p.parts:
        n = len(os.fsencode(part))
        if n > limit:
            raise OutputError(f"{what}: the name {part[:40]!r}... is {n} bytes long; the file "
                              f"system allows at most {limit}")
    return p


def _check_parent(p: Path, what: str) -> None:
    """The folder that will hold ``p`` exists and is a writable folder."""
    parent = p.parent if str(p.parent) != "" else Path(".")
    for anc in [parent, *parent.parents]:
        if anc.exists():
            if not anc.is_dir():
                raise OutputError(f"{what}: {str(anc)!r} is a file, so it cannot hold "
                                  f"{str(p)!r}")
            break
    if not parent.is_dir():
        raise OutputError(f"{what}: cannot write {str(p)!r}: the folder {str(parent)!r} does "
                          "not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{what}: cannot write {str(p)!r}: no permission to write in "
                          f"{str(parent)!r}")


def check_output_file(path: str | os.PathLike, *, force: bool = False,
                      what: str = "output") -> Path:
    """Check that ``path`` can be written as a new file (or replaced, with ``force``).

    Raises :class:`OutputError` for an empty path, a name longer than :data:`NAME_MAX`
    bytes, anything but a regular file at the path (a folder, FIFO, device node, socket:
    refused even with ``force``), a missing or read-only folder, or an existing file or
    symlink (dangling ones included) without ``force``. Returns the path.
    """
    p = _as_path(path, what)
    _refuse_non_regular(p, what)
    if os.path.lexists(p) and not force:
        dangling = p.is_symlink() and not p.exists()
        link = f" (a symlink to {os.readlink(p)!r}, which does not exist)" if dangling else ""
        raise OutputError(f"{what}: {str(p)!r} exists{link}; refusing to replace it (use "
                          "--force, or force=True, to replace it)")
    _check_parent(p, what)
    return p


# ----------------------------------------------------------------------- writers
@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary path next to ``path`` for a writer that takes a file name (``savefig``,
    ``np.savetxt``); renamed over ``path`` when the block completes, removed if it fails
    (an exception, Ctrl-C or SIGTERM turned into one).

    ``path`` may be absent, a regular file or a symlink (the link is replaced); anything
    else raises :class:`OutputError`, before the block and again before the rename. The
    file gets mode ``0o666 & ~umask``; stale staging files of dead writers in the folder
    are removed first (:func:`remove_stale_staging`).
    """
    p = Path(path)
    folder = p.parent if str(p.parent) != "" else Path(".")
    _refuse_non_regular(p, "output")
    remove_stale_staging(folder)
    fd, tmp = tempfile.mkstemp(prefix=f".{_stem(p.name)}.{_owner_tag()}.", suffix=".part",
                               dir=folder)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.chmod(tmp_path, 0o666 & ~_umask())
        _refuse_non_regular(p, "output")
        os.replace(tmp_path, p)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp_path.unlink()
        raise


def write_atomically(path: str | os.PathLike, data: str | bytes, *,
                     encoding: str = "utf-8") -> Path:
    """Write ``data`` to ``path`` through a temporary file renamed over it
    (:func:`atomic_path`: regular files only, mode ``0o666 & ~umask``)."""
    p = Path(path)
    with atomic_path(p) as tmp:
        if isinstance(data, bytes):
            tmp.write_bytes(data)
        else:
            tmp.write_text(data, encoding=encoding)
    return p


def check_output_folder(path: str | os.PathLike, *, force: bool = False,
                        writes: Iterable[str] = (), what: str = "output folder") -> Path:
    """Check that ``path`` can receive the files of a job writing names matching ``writes``
    (file names or glob patterns such as ``"*.csv"``).

    A new folder (its parent must exist or be creatable), an empty one, or one without
    such files are fine; a folder holding some needs ``force`` (then only those files are
    replaced, others are left alone). A file where the folder should be is an error, and so
    is anything but a regular file under a name the job writes (a folder ``report.md``, a
    FIFO ``x.csv``), with or without ``force``: the job would fail after its work.
    """
    p = _as_path(path, what)
    if p.exists() and not p.is_dir():
        raise OutputError(f"{what}: {str(p)!r} is a file, not a folder")
    if p.is_symlink() and not p.exists():
        raise OutputError(f"{what}: {str(p)!r} exists (a symlink to {os.readlink(p)!r}, "
                          "which does not exist); give a folder")
    for anc in p.parents:
        if anc.exists():
            if not anc.is_dir():
                raise OutputError(f"{what}: {str(anc)!r} is a file, so it cannot hold the "
                                  f"folder {str(p)!r}")
            if not os.access(anc, os.W_OK | os.X_OK) and not p.exists():
                raise OutputError(f"{what}: cannot create {str(p)!r}: no permission to write "
                                  f"in {str(anc)!r}")
            break
    if p.is_dir():
        if not os.access(p, os.W_OK | os.X_OK):
            raise OutputError(f"{what}: no permission to write in {str(p)!r}")
        patterns = list(writes)
        matching = sorted(e.name for e in p.iterdir()
                          if any(fnmatch.fnmatch(e.name, pat) for pat in patterns))
        for name in matching:
            kind = _existing_kind(p / name)
            if kind is not None:
                raise OutputError(f"{what}: {str(p / name)!r} is {kind} where this writes a "
                                  "file; only regular files are ever replaced (with or "
                                  "without --force): move it away or choose another folder")
        if matching and not force:
            shown = ", ".join(matching[:5]) + (f" and {len(matching) - 5} more"
                                               if len(matching) > 5 else "")
            raise OutputError(f"{what}: {str(p)!r} holds files this would replace ({shown}); "
                              "use --force (force=True) to replace them, or another folder")
    return p


def _is_within(filename: object, folder: Path) -> bool:
    if not isinstance(filename, str | os.PathLike):
        return False
    with contextlib.suppress(ValueError, OSError):
        Path(os.path.abspath(filename)).relative_to(os.path.abspath(folder))
        return True
    return False


def _move_into(stage: Path, p: Path, force: bool,
               on_move: Callable[[Path, Path], None] | None) -> None:
    names = sorted(f.name for f in stage.iterdir())
    clash = [n for n in names if os.path.lexists(p / n)]
    if clash and not force:
        raise OutputError(f"{str(p)!r} now holds {', '.join(clash[:5])}; nothing was "
                          "replaced (use --force)")
    for n in names:
        kind = _existing_kind(p / n)
        if kind is not None:
            raise OutputError(f"{str(p / n)!r} is {kind}; nothing was replaced")
    for n in names:
        os.replace(stage / n, p / n)
        if on_move is not None:
            on_move(stage / n, p / n)


@contextlib.contextmanager
def staged_folder(path: str | os.PathLike, *, force: bool = False,
                  on_move: Callable[[Path, Path], None] | None = None) -> Iterator[Path]:
    """A hidden staging folder next to ``path``; its files move into ``path`` when the block
    completes (``path`` is created if needed, mode ``0o777 & ~umask``), and it is removed
    either way (an exception, Ctrl-C, or SIGTERM turned into an exception).

    Without ``force`` a file that appeared in ``path`` meanwhile is not replaced: the block
    then fails with :class:`OutputError` and leaves ``path`` as it was. A write in the
    block that fails for lack of room or a broken device (ENOSPC, EDQUOT, EFBIG, EROFS, EIO,
    ENAMETOOLONG), or any OSError on a file of the staging folder, is re-raised as an
    :class:`OutputError` naming ``path``. Stale staging folders of dead runs beside
    ``path`` are removed first (:func:`remove_stale_staging`).
    """
    p = Path(path)
    parent = p.parent if str(p.parent) != "" else Path(".")
    parent.mkdir(parents=True, exist_ok=True)
    remove_stale_staging(parent)
    stage = Path(tempfile.mkdtemp(prefix=f".{_stem(p.name)}.partial-{_owner_tag()}-",
                                  dir=parent))
    try:
        try:
            yield stage
        except OSError as err:
            if err.errno in _WRITE_ERRNOS or _is_within(err.filename, stage):
                raise OutputError(f"cannot write {str(p)!r}: {err.strerror or err}; nothing "
                                  "was written") from None
            raise
        if not p.exists():
            os.chmod(stage, 0o777 & ~_umask())
            os.replace(stage, p)
            return
        _move_into(stage, p, force, on_move)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
