"""Fast module lookup for pydrake's C++-template containers (startup time, issue 20 item 11).

pydrake's ``TemplateSystem.define`` and the ``TemplateMethod``\\ s it adds for scalar
conversion find their defining module by ``inspect.getmodule(inspect.stack()[2][0])``:
``inspect.stack()`` reads the source lines of every frame on the (deep, at import time)
stack, and ``getmodule`` scans ``sys.modules`` for each of them, about 0.1 s per call and
twelve calls for the six templates of :mod:`scara_drake.systems`, 1.2 s of
``import scara_drake``.  The replacement returns the module whose globals the same frame
runs in, which is what ``getmodule`` finds for code defined in a module (it falls back to
pydrake's own lookup otherwise).  Imported first by :mod:`scara_drake.systems`.
"""

from __future__ import annotations

import sys
from types import ModuleType

from pydrake.common import cpp_template
from pydrake.systems import scalar_conversion

_slow = cpp_template._get_module_from_stack


def _get_module_from_stack(frame: int = 2) -> ModuleType | None:
    """``inspect.getmodule`` of the caller ``frame`` levels up, without ``inspect.stack``."""
    f = sys._getframe(frame)
    mod = sys.modules.get(f.f_globals.get("__name__", ""))
    if mod is not None and getattr(mod, "__dict__", None) is f.f_globals:
        return mod
    return _slow(frame + 1)


def install() -> None:
    """Replace pydrake's lookup (idempotent; both modules hold their own reference)."""
    for m in (cpp_template, scalar_conversion):
        if getattr(m, "_get_module_from_stack", None) is not _get_module_from_stack:
            m._get_module_from_stack = _get_module_from_stack


install()
