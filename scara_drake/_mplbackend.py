"""An unusable ``MPLBACKEND`` must not break ``import scara_drake`` (issue 25).

matplotlib validates ``MPLBACKEND`` when it is first imported and raises ``ValueError``
for an unknown name; python-control imports matplotlib, so ``MPLBACKEND=nonexistent
scara-drake loops --plot p`` died with a traceback before the command ran. scara-drake
draws every figure off screen (``matplotlib.figure.Figure`` saved as PNG), so it needs no
backend: an unknown name is dropped from the environment with one warning line on stderr.
A built-in backend, a ``module://`` backend or one registered by a package (the
``matplotlib.backend`` entry points) is kept. Imported first by :mod:`scara_drake`.
"""

from __future__ import annotations

import os
import sys

#: matplotlib's built-in backends (``matplotlib.backends.BackendFilter``; lower case).
BUILTIN_BACKENDS = frozenset({
    "gtk3agg", "gtk3cairo", "gtk4agg", "gtk4cairo", "macosx", "nbagg", "notebook", "qtagg",
    "qtcairo", "qt5agg", "qt5cairo", "tkagg", "tkcairo", "webagg", "wx", "wxagg", "wxcairo",
    "agg", "cairo", "pdf", "pgf", "ps", "svg", "template", "inline", "ipympl", "widget"})


def _registered() -> set[str]:
    from importlib import metadata  # here: only with an unusual MPLBACKEND (0.1 s)

    try:
        return {ep.name.lower() for ep in metadata.entry_points(group="matplotlib.backend")}
    except Exception:  # noqa: BLE001 - a broken distribution must not break the import
        return set()


def drop_unknown_backend() -> str | None:
    """Remove an unknown ``MPLBACKEND`` before matplotlib is imported; returns the name
    dropped (None when it was unset, valid, or matplotlib is already imported)."""
    name = os.environ.get("MPLBACKEND")
    if name is None or "matplotlib" in sys.modules:
        return None
    low = name.strip().lower()
    if low in BUILTIN_BACKENDS or low.startswith("module://") or low in _registered():
        return None
    del os.environ["MPLBACKEND"]
    sys.stderr.write(f"scara-drake: warning: MPLBACKEND={name!r} is not a matplotlib "
                     "backend; ignored (scara-drake draws its figures off screen)\n")
    return name


drop_unknown_backend()
