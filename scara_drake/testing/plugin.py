"""pytest plugin of scara-drake: fixtures for system-level controller tests (issue 13).

Registered as the ``pytest11`` entry point ``scara_drake.testing.plugin``, so that after
``pip install scara-drake`` every pytest run has (disable with
``-p no:scara_drake.testing.plugin``):

* ``scara_params`` -- the nominal :class:`scara_drake.ScaraParameters` (Table K.4 "New",
  read from ``sdf/scara.sdf``; immutable, shared by the session);
* ``worst_case_model`` -- a factory ``worst_case_model(q, error=0.07, params=None)``: the
  decoupler model with the App. G worst-case error pattern at configuration q
  (:func:`scara_drake.analysis.worst_case_model`), cached per session;
* ``closed_loop`` -- a factory taking :func:`scara_drake.build_closed_loop`'s keyword
  arguments and returning a :class:`scara_drake.ClosedLoop`, caching built diagrams per
  session (see :class:`ClosedLoopFactory`);
* the option ``--scara-quick``: coarser analysis grids for the assertions of
  :mod:`scara_drake.testing` (sets ``scara_drake.testing.settings.quick``).
"""

from __future__ import annotations

import copy
import dataclasses
import enum
import functools
import types
from collections import OrderedDict
from collections.abc import Hashable, Mapping, Sequence
from typing import Any

import numpy as np
import pytest

from scara_drake import ClosedLoop, ScaraParameters, build_closed_loop
from scara_drake.analysis import worst_case_model as _worst_case_model
from scara_drake.constants import APP_G_ERROR
from scara_drake.testing import settings

__all__ = ["ClosedLoopFactory", "WorstCaseModelFactory", "cache_key"]

_QUICK_HELP = ("coarser analysis grids for the scara_drake.testing assertions: loop FRFs on "
               "200 instead of 800 frequencies, decoupling worst case on the 512 corners "
               "without the interior search (for iterating; sign designs off without it)")
_PREVIOUS_QUICK = pytest.StashKey[bool]()


# ------------------------------------------------------------------------------ hooks
def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("scara-drake", "scara-drake controller tests")
    group.addoption("--scara-quick", action="store_true", default=False, dest="scara_quick",
                    help=_QUICK_HELP)


def pytest_configure(config: pytest.Config) -> None:
    config.stash[_PREVIOUS_QUICK] = settings.quick
    if config.getoption("scara_quick"):
        settings.quick = True


def pytest_unconfigure(config: pytest.Config) -> None:
    settings.quick = config.stash.get(_PREVIOUS_QUICK, settings.quick)


def pytest_report_header(config: pytest.Config) -> str | None:
    if settings.quick:
        return "scara-drake: quick analysis grids (--scara-quick)"
    return None


# ------------------------------------------------------------------------------ cache keys
class _Uncacheable(Exception):
    pass


def _freeze(value: Any, depth: int = 0) -> Hashable:
    """A hashable key equal for equal values (by value, not identity, wherever possible)."""
    if depth > 20:
        raise _Uncacheable("nested too deeply")
    if value is None or isinstance(value, bool | int | float | complex | str | bytes):
        return (type(value).__name__, value)
    if isinstance(value, np.generic):
        return (type(value).__name__, value.item())
    if isinstance(value, enum.Enum):
        return value
    if isinstance(value, np.ndarray):
        if value.dtype == object:
            raise _Uncacheable("object array")
        return ("ndarray", value.dtype.str, value.shape, value.tobytes())
    if isinstance(value, tuple | list):
        return (type(value).__name__, tuple(_freeze(v, depth + 1) for v in value))
    if isinstance(value, Mapping):
        items = [(_freeze(k, depth + 1), _freeze(v, depth + 1)) for k, v in value.items()]
        return ("mapping", tuple(sorted(items, key=repr)))
    if isinstance(value, functools.partial):
        return ("partial", _freeze(value.func, depth + 1), _freeze(value.args, depth + 1),
                _freeze(value.keywords, depth + 1))
    if isinstance(value, types.FunctionType | types.BuiltinFunctionType | type):
        # a wiring function or class: its code is its identity
        return ("callable", value)
    if dataclasses.is_dataclass(value):
        # frozen parameter sets, gains, motions, flexible models: by their init fields
        return (type(value), tuple((f.name, _freeze(getattr(value, f.name), depth + 1))
                                   for f in dataclasses.fields(value) if f.init))
    module = type(value).__module__ or ""
    if not module.startswith("pydrake") and hasattr(value, "__dict__") \
            and not hasattr(value, "__slots__"):
        # a plain Python object (e.g. MoveSequence): by its attributes
        return (type(value), _freeze(vars(value), depth + 1))
    raise _Uncacheable(type(value).__name__)


def cache_key(kwargs: Mapping[str, Any]) -> Hashable | None:
    """The cache key of ``build_closed_loop(**kwargs)``, or None when it cannot be cached.

    Keyed by value: numbers, strings, arrays (by their bytes), sequences, mappings,
    dataclasses (ScaraParameters, OuterLoopGains, PointToPoint, FlexibleModel ... by their
    fields) and plain Python objects (by their attributes), so equal arguments share one
    diagram and an argument changed in place gets a new one. Functions (custom wiring) and
    classes are keyed by identity. Drake objects and a ``meshcat`` (a live visualiser) make
    the call uncacheable.
    """
    if kwargs.get("meshcat") is not None:
        return None
    try:
        return _freeze(dict(kwargs))
    except (_Uncacheable, TypeError):
        return None


# ------------------------------------------------------------------------------ factories
def _detached(loop: ClosedLoop) -> ClosedLoop:
    """A copy of a cached ClosedLoop whose attributes the caller may change freely.

    The Drake objects (diagram, plant, logger) are shared: a built Diagram does not change,
    and :func:`scara_drake.simulate` creates a fresh context per run, so runs on one diagram
    do not see each other.
    """
    out = copy.copy(loop)
    out.signal_slices = dict(loop.signal_slices)
    return out


class ClosedLoopFactory:
    """``closed_loop(**kwargs)``: :func:`scara_drake.build_closed_loop` with a session cache.

    Calls with equal arguments (see :func:`cache_key`) return copies of one built loop, so
    a suite of many small simulations builds each diagram once. Each call returns its own
    :class:`~scara_drake.ClosedLoop` object (attribute changes do not reach the cache or
    other tests); the Drake diagram inside is shared and must not be modified (e.g. by
    changing a Python system's attributes) -- use :meth:`fresh` for a private build.
    At most ``maxsize`` loops are kept (least recently used dropped).
    """

    def __init__(self, maxsize: int = 64) -> None:
        if isinstance(maxsize, bool) or not isinstance(maxsize, int) or maxsize < 0:
            raise ValueError(f"maxsize must be a non-negative integer, got {maxsize!r}")
        self.maxsize = maxsize
        # key -> (loop, the arguments it was built from)
        self._cache: OrderedDict[Hashable, tuple[ClosedLoop, dict[str, Any]]] = OrderedDict()
        self.hits = self.misses = self.uncached = 0

    def __call__(self, **kwargs: Any) -> ClosedLoop:
        key = cache_key(kwargs)
        if key is None or self.maxsize == 0:
            self.uncached += 1
            return build_closed_loop(**kwargs)
        entry = self._cache.get(key)
        if entry is not None and cache_key(entry[1]) != key:
            # an argument of that build was changed in place since (the loop holds it)
            del self._cache[key]
            entry = None
        if entry is None:
            entry = (build_closed_loop(**kwargs), dict(kwargs))
            self.misses += 1
            self._cache[key] = entry
            while len(self._cache) > self.maxsize:
                self._cache.popitem(last=False)
        else:
            self.hits += 1
            self._cache.move_to_end(key)
        return _detached(entry[0])

    def fresh(self, **kwargs: Any) -> ClosedLoop:
        """A newly built loop, bypassing the cache."""
        return build_closed_loop(**kwargs)

    def cache_info(self) -> dict[str, int]:
        """Counts of ``hits``, ``misses``, ``uncached`` calls and the ``size`` of the cache."""
        return {"hits": self.hits, "misses": self.misses, "uncached": self.uncached,
                "size": len(self._cache)}

    def clear(self) -> None:
        """Drop every cached loop (the counts stay)."""
        self._cache.clear()


class WorstCaseModelFactory:
    """``worst_case_model(q, error=0.07, params=None)``: the App. G worst-case decoupler model.

    :func:`scara_drake.analysis.worst_case_model` (the plant parameters ``params``, nominal
    when None, perturbed by ``+/- error`` with the sign pattern of the worst of the 512
    corners at configuration q [rad]), cached per session. Returns an immutable
    :class:`scara_drake.ScaraParameters`.
    """

    def __init__(self) -> None:
        self._cache: dict[Hashable, ScaraParameters] = {}

    def __call__(self, q: Sequence[float], error: float = APP_G_ERROR,
                 params: ScaraParameters | None = None) -> ScaraParameters:
        try:
            qv = np.asarray(q, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"q must be 3 joint angles [rad], got {q!r}") from None
        if qv.shape != (3,) or not np.all(np.isfinite(qv)):
            raise ValueError(f"q must be 3 finite joint angles [rad], got {q!r}")
        if params is not None and not isinstance(params, ScaraParameters):
            raise ValueError(f"params must be a ScaraParameters or None, got "
                             f"{type(params).__name__}")
        key = _freeze((qv, error, params))
        if key not in self._cache:
            self._cache[key] = _worst_case_model(qv, error, params)
        return self._cache[key]


# ------------------------------------------------------------------------------ fixtures
@pytest.fixture(scope="session")
def scara_params() -> ScaraParameters:
    """The nominal SCARA parameters (Table K.4 "New", ``sdf/scara.sdf``); immutable."""
    return ScaraParameters.nominal()


@pytest.fixture(scope="session")
def worst_case_model() -> WorstCaseModelFactory:
    """Factory ``worst_case_model(q, error=0.07, params=None)`` -> the App. G worst-case
    decoupler model at configuration q (cached per session)."""
    return WorstCaseModelFactory()


@pytest.fixture(scope="session")
def closed_loop() -> ClosedLoopFactory:
    """Factory ``closed_loop(outer_loop=..., motion=..., ...)`` -> ClosedLoop with
    :func:`scara_drake.build_closed_loop`'s keyword arguments, diagrams cached per session."""
    return ClosedLoopFactory()
