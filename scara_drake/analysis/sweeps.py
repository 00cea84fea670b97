"""A small executor layer for parameter sweeps (report App. G: 2^9 = 512 simulations per test).

The report's worst-case decoupling search (App. G.1, Tables G.1-G.3) runs one identification
per sign corner of the model error, for several error levels and configurations. Here the
sweeps of :mod:`scara_drake.analysis.decoupling` and the time-domain worst case of
:mod:`scara_drake.studies` hand their work to :func:`map_tasks`, which runs it

* ``executor=None`` (the default, "auto"): in the calling process unless the job is large
  (its estimated serial time, from the caller's ``task_seconds``, is above
  :data:`AUTO_PROCESSES_MIN_S`) and worker processes can start without re-running the
  user's script (see :func:`processes_are_safe`); then on the shared process pool. It
  works in plain scripts without an ``if __name__ == "__main__":`` guard, in notebooks
  and in the REPL, and small jobs never pay a pool's start-up (2-3 s: every worker imports
  pydrake);
* ``"serial"``: in the calling process; ``"threads"``: a thread pool of ``os.cpu_count()``
  threads (one Drake diagram per thread); ``"processes"``: the shared
  :class:`concurrent.futures.ProcessPoolExecutor` (:func:`default_executor`);
* any user-supplied :class:`concurrent.futures.Executor`: a ``ThreadPoolExecutor``, a
  ``ProcessPoolExecutor`` or a Dask ``distributed.Client(...).get_executor()``.

Rules that make the results identical whatever runs them:

* tasks are plain picklable values (numbers, numpy arrays, frozen dataclasses of floats),
  never Drake objects; ``fn`` is a module-level function (pickled by reference);
* a worker builds its Drake diagram once and keeps it in a module-level cache keyed by the
  parameters (see ``decoupling._get_linearizer``);
* a task is the unit of computation: chunking only groups tasks for transport, so the serial
  run computes exactly the same numbers, and results come back in task order (bit-for-bit
  equal to the serial ones).

Worker processes start through a forkserver (spawn where there is none); like every
non-fork start method it re-imports the main module in the workers, so a script that asks
for ``"processes"`` (or passes its own process pool) needs the usual ``if __name__ ==
"__main__":`` guard. The automatic choice checks this itself.

Progress: ``progress`` may be a callable ``progress(done, total)``, ``True`` (a one-line
counter on stderr), ``False`` (silent) or ``None`` (automatic: the counter is shown for
jobs of more than :data:`AUTO_PROGRESS_MIN_TASKS` tasks or about 10 s, when stderr is a
terminal).
"""

from __future__ import annotations

import ast
import atexit
import concurrent.futures as cf
import functools
import math
import multiprocessing
import os
import sys
import threading
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any, TypeVar

from ..progress import ProgressLike, StderrProgress, make_progress

__all__ = [
    "AUTO_PROCESSES_MIN_S",
    "AUTO_PROGRESS_MIN_TASKS",
    "EXECUTORS",
    "ExecutorLike",
    "ProgressLike",
    "StderrProgress",
    "default_executor",
    "executor_workers",
    "map_tasks",
    "processes_are_safe",
    "resolve_executor",
    "shutdown_default_executor",
]

T = TypeVar("T")
R = TypeVar("R")

#: ``progress=None`` shows the stderr counter above this many tasks (when stderr is a tty).
AUTO_PROGRESS_MIN_TASKS = 200

#: What ``executor=`` accepts: None (= "auto"), one of :data:`EXECUTORS`, or an Executor.
ExecutorLike = cf.Executor | str | None
#: The executors named by a string.
EXECUTORS = ("auto", "serial", "threads", "processes")
#: The automatic executor starts worker processes only for jobs estimated above this many
#: serial seconds (a pool's start-up costs 2-3 s; below, one process is the fastest).
AUTO_PROCESSES_MIN_S = 20.0
#: ``progress=None`` also shows the counter for jobs estimated above this many seconds.
AUTO_PROGRESS_MIN_S = 10.0

#: Modules the default pool's worker processes import before their first task, so a sweep
#: does not pay pydrake's import in every task (forkserver preload).
_PRELOAD = ["scara_drake.analysis.decoupling", "scara_drake.simulation"]

_DEFAULT_POOL: cf.ProcessPoolExecutor | None = None
_DEFAULT_POOL_LOCK = threading.Lock()


def _make_progress(progress: ProgressLike, total: int, label: str,
                   seconds: float | None = None) -> Callable[[int, int], Any]:
    long = total > AUTO_PROGRESS_MIN_TASKS or (seconds is not None
                                                and seconds >= AUTO_PROGRESS_MIN_S)
    return make_progress(progress, long=long, label=label)


# --------------------------------------------------------------------------------------
# executors
# --------------------------------------------------------------------------------------
def _mp_context() -> multiprocessing.context.BaseContext:
    """forkserver where it exists (workers never inherit the parent's threads), else spawn."""
    methods = multiprocessing.get_all_start_methods()
    if "forkserver" in methods:
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(_PRELOAD)
        return ctx
    return multiprocessing.get_context("spawn")


def default_executor() -> cf.ProcessPoolExecutor:
    """The shared process pool behind ``executor=None`` (created on first use, then reused).

    ``max_workers = os.cpu_count()``; workers are started through a forkserver that has
    already imported pydrake and this package, and each keeps its Drake diagrams between
    tasks. The pool is shut down at interpreter exit (or by
    :func:`shutdown_default_executor`); a broken pool is replaced on the next call.
    """
    global _DEFAULT_POOL
    with _DEFAULT_POOL_LOCK:
        pool = _DEFAULT_POOL
        if pool is None or getattr(pool, "_broken", False) or getattr(
            pool, "_shutdown_thread", False
        ):
            pool = cf.ProcessPoolExecutor(max_workers=os.cpu_count() or 1,
                                          mp_context=_mp_context())
            _DEFAULT_POOL = pool
        return pool


def shutdown_default_executor(wait: bool = True) -> None:
    """Shut the shared pool down (a later ``executor=None`` call starts a new one)."""
    global _DEFAULT_POOL
    with _DEFAULT_POOL_LOCK:
        pool, _DEFAULT_POOL = _DEFAULT_POOL, None
    if pool is not None:
        pool.shutdown(wait=wait, cancel_futures=True)


atexit.register(shutdown_default_executor, False)


def executor_workers(executor: cf.Executor) -> int:
    """Best guess of how many tasks ``executor`` runs at once (for the default chunk size)."""
    n = getattr(executor, "_max_workers", None)
    if isinstance(n, int) and n > 0:
        return n
    client = getattr(executor, "_client", None)  # distributed.cfexecutor.ClientExecutor
    if client is not None:
        try:
            total = sum(client.nthreads().values())
            if total > 0:
                return int(total)
        except Exception:  # pragma: no cover - client not reachable
            pass
    return os.cpu_count() or 1


def _run_chunk(fn: Callable[[T], R], chunk: Sequence[T]) -> list[R]:
    """Worker side: run ``fn`` over one chunk of tasks, in order."""
    return [fn(task) for task in chunk]


# --------------------------------------------------------------------------------------
# the automatic choice
# --------------------------------------------------------------------------------------
def _is_main_guard(node: ast.stmt) -> bool:
    """``if __name__ == "__main__":`` (either order)."""
    if not isinstance(node, ast.If) or not isinstance(node.test, ast.Compare):
        return False
    t = node.test
    if len(t.ops) != 1 or not isinstance(t.ops[0], ast.Eq):
        return False
    sides = [t.left, t.comparators[0]]
    names = [s for s in sides if isinstance(s, ast.Name) and s.id == "__name__"]
    consts = [s for s in sides if isinstance(s, ast.Constant) and s.value == "__main__"]
    return len(names) == 1 and len(consts) == 1


def _inert(node: ast.expr | None) -> bool:
    """An expression whose evaluation runs no user code (constants, names, attributes,
    containers, arithmetic of those)."""
    if node is None:
        return True
    if isinstance(node, ast.Constant | ast.Name):
        return True
    if isinstance(node, ast.Attribute):
        return _inert(node.value)
    if isinstance(node, ast.Tuple | ast.List | ast.Set):
        return all(_inert(e) for e in node.elts)
    if isinstance(node, ast.Dict):
        return all(_inert(k) and _inert(v) for k, v in zip(node.keys, node.values,
                                                           strict=True))
    if isinstance(node, ast.UnaryOp):
        return _inert(node.operand)
    if isinstance(node, ast.BinOp):
        return _inert(node.left) and _inert(node.right)
    return False


@functools.lru_cache(maxsize=32)
def _import_is_inert(path: str, mtime: float) -> bool:
    """Whether importing the file at ``path`` only defines things: every top-level statement
    is an import, a def or class, a docstring, an assignment of an inert value, or an
    ``if __name__ == "__main__":`` block."""
    try:
        tree = ast.parse(Path(path).read_text(encoding="utf-8"), filename=path)
    except (OSError, SyntaxError, UnicodeDecodeError, ValueError):
        return False
    for node in tree.body:
        if isinstance(node, ast.Import | ast.ImportFrom | ast.FunctionDef
                      | ast.AsyncFunctionDef | ast.ClassDef | ast.Pass):
            continue
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant):
            continue
        if isinstance(node, ast.Assign | ast.AnnAssign) and _inert(node.value):
            continue
        if _is_main_guard(node):
            continue
        return False
    return True


def processes_are_safe() -> bool:
    """Whether worker processes can start here without re-running the user's code.

    Workers started by forkserver or spawn re-import the main module: safe when there is
    none to import (REPL, notebook, ``python -c``) or when importing it only defines things
    (its actions sit under ``if __name__ == "__main__":``), and always under
    ``python -m package`` (workers never re-run a package's ``__main__``: multiprocessing
    skips ``*.__main__``; ``python -m scara_drake.cli report`` is one). Never from inside
    a worker.
    """
    if multiprocessing.parent_process() is not None:
        return False
    main = sys.modules.get("__main__")
    spec = getattr(main, "__spec__", None)
    if str(getattr(spec, "name", "")).endswith(".__main__"):
        return True
    path = getattr(spec, "origin", None) if spec is not None else None
    path = path or getattr(main, "__file__", None)
    if not path:
        return True
    try:
        mtime = os.stat(path).st_mtime
    except OSError:
        return False
    return _import_is_inert(str(path), mtime)


def resolve_executor(executor: ExecutorLike, *, n_tasks: int = 0,
                     task_seconds: float | None = None) -> cf.Executor | str:
    """What ``executor`` means for a job of ``n_tasks`` tasks of about ``task_seconds``
    each (serial estimate): "serial", "threads", or an Executor (the shared pool or the
    caller's own). ``None`` / "auto": the shared process pool only for jobs above
    :data:`AUTO_PROCESSES_MIN_S` that :func:`processes_are_safe` allows, on more than one
    core; else "serial"."""
    if executor is None or (isinstance(executor, str) and executor == "auto"):
        work = n_tasks * task_seconds if task_seconds is not None else 0.0
        if work > AUTO_PROCESSES_MIN_S and n_tasks > 1 and (os.cpu_count() or 1) > 1 \
                and processes_are_safe():
            return default_executor()
        return "serial"
    if isinstance(executor, str):
        if executor in ("serial", "threads"):
            return executor
        if executor == "processes":
            return default_executor()
        raise ValueError(f"executor must be None or one of {EXECUTORS} or an Executor, got "
                         f"{executor!r}")
    if not isinstance(executor, cf.Executor) and not callable(getattr(executor, "submit", None)):
        raise ValueError(
            f"executor must be None, one of {EXECUTORS} or a concurrent.futures.Executor "
            "(e.g. ProcessPoolExecutor, distributed.Client(...).get_executor()), got "
            f"{executor!r}")
    return executor


def map_tasks(
    fn: Callable[[T], R],
    tasks: Iterable[T],
    *,
    executor: ExecutorLike = None,
    chunksize: int | None = None,
    progress: ProgressLike = None,
    label: str = "sweep",
    task_seconds: float | None = None,
) -> list[R]:
    """``[fn(t) for t in tasks]``, run on ``executor``; results in task order.

    Parameters
    ----------
    fn
        A picklable (module-level) function of one task.
    tasks
        Picklable task values (numbers, arrays, frozen dataclasses; no Drake objects).
    executor
        ``None`` / ``"auto"``: this process, or the shared process pool for a large job
        (:func:`resolve_executor`); ``"serial"``; ``"threads"``; ``"processes"`` (the
        shared pool, :func:`default_executor`); or any ``concurrent.futures.Executor``
        (thread pool, process pool, Dask's ``Client.get_executor()``).
    chunksize
        Tasks per submitted unit; default ``ceil(n / (4 * workers))`` so every worker gets a
        few chunks. It changes only the transport, never the numbers.
    progress
        See the module docstring (callable, True, False or None = automatic).
    label
        Prefix of the stderr counter.
    task_seconds
        The caller's estimate of one task's serial run time [s]: sizes the job for the
        automatic executor and the automatic progress line (None: a small job).

    Raises
    ------
    ValueError
        For a bad ``executor``, ``chunksize`` or ``progress``; exceptions raised by ``fn``
        propagate unchanged (the remaining chunks are cancelled).
    """
    if not callable(fn):
        raise ValueError(f"fn must be callable, got {fn!r}")
    task_list = list(tasks)
    n = len(task_list)
    if chunksize is not None and (isinstance(chunksize, bool) or int(chunksize) != chunksize
                                  or chunksize < 1):
        raise ValueError(f"chunksize must be a positive integer or None, got {chunksize!r}")
    if task_seconds is not None and not (isinstance(task_seconds, int | float)
                                         and math.isfinite(task_seconds) and task_seconds >= 0):
        raise ValueError(f"task_seconds must be a non-negative number or None, got "
                         f"{task_seconds!r}")
    ex = resolve_executor(executor, n_tasks=n, task_seconds=task_seconds)
    report = _make_progress(progress, n, label,
                            None if task_seconds is None else n * task_seconds)
    if n == 0:
        return []
    if ex == "serial":
        results = []
        for k, task in enumerate(task_list, start=1):
            results.append(fn(task))
            report(k, n)
        return results
    if ex == "threads":
        with cf.ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
            return _map_on(pool, fn, task_list, chunksize, report)
    return _map_on(ex, fn, task_list, chunksize, report)


def _map_on(ex: cf.Executor, fn: Callable[[T], R], task_list: list[T], chunksize: int | None,
            report: Callable[[int, int], Any]) -> list[R]:
    """Chunks of ``task_list`` submitted to ``ex``; results in task order."""
    n = len(task_list)
    cs = int(chunksize) if chunksize is not None else max(
        1, math.ceil(n / (4 * executor_workers(ex))))
    starts = list(range(0, n, cs))
    futures: dict[cf.Future, int] = {}
    try:
        for idx, start in enumerate(starts):
            futures[ex.submit(_run_chunk, fn, task_list[start:start + cs])] = idx
        parts: list[list[R] | None] = [None] * len(starts)
        done = 0
        for fut in cf.as_completed(futures):
            idx = futures[fut]
            parts[idx] = fut.result()
            done += len(parts[idx])
            report(done, n)
    except BaseException:
        for fut in futures:
            fut.cancel()
        raise
    out: list[R] = []
    for part in parts:
        out.extend(part)  # type: ignore[arg-type]
    return out
