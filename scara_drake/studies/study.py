"""The table every study returns: :class:`Study`, the report's value beside ours.

Each study function of :mod:`scara_drake.studies` runs the closed loops of a chapter and
returns a :class:`Study` (header, rows with the report's number beside ours, notes, and the
runs behind them), so that scripts, the ``scara-drake report`` job and tests share one
implementation and one format.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..simulation import SimulationResult


@dataclass
class Study:
    """A reproduced table: header, rows (report beside ours), notes, and the runs."""

    name: str
    title: str
    header: list[str]
    rows: list[list[Any]]
    notes: list[str] = field(default_factory=list)
    runs: dict[str, SimulationResult] = field(default_factory=dict, repr=False)
    extras: dict[str, Any] = field(default_factory=dict, repr=False)

    def format(self) -> str:
        """The table as aligned plain text with its notes (for terminals)."""
        def fmt(v: Any) -> str:
            if v is None:
                return "-"
            if isinstance(v, float):
                return f"{v:.3g}"
            return str(v)

        cells = [[fmt(v) for v in r] for r in self.rows]
        widths = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(self.header)]
        lines = [self.title, "  ".join(h.rjust(w) for h, w in zip(self.header, widths,
                                                                   strict=True))]
        lines += ["  ".join(c.rjust(w) for c, w in zip(row, widths, strict=True))
                  for row in cells]
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)
