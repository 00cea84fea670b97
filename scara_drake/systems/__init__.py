"""The blocks of Figs. 3.1, 4.1 and 5.2 as Drake systems."""

from . import _templates  # noqa: F401  (first: fast module lookup for pydrake templates)
