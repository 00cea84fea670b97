"""``scara-drake report``: reproduce the report's tables and figures into an output folder.

Each section is a function that takes the :class:`ReportWriter` and adds text, tables and
figures; the writer collects them into ``report.md`` and prints the tables to the terminal.
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import dynamics
from .parameters import ScaraParameters

# Table 2.2 of the report: base parameter set by SolidEdge and by fitting the spectra.
TABLE_2_2 = {
    "SolidEdge": (0.4052, 0.1830, 0.0139, 0.0139, 0.2317, 0.0250),
    "Spectra fit": (0.4428, 0.2011, 0.0110, 0.0110, 0.1789, 0.0250),
}

CONFIGURATIONS = {
    "folded [0, 0, 0]": (0.0, 0.0, 0.0),
    "extended [180, 180, 180] deg": (math.pi, math.pi, math.pi),
    "[90, 90, 90] deg": (math.pi / 2, math.pi / 2, math.pi / 2),
}


@dataclass
class ReportWriter:
    """Collects markdown, tables (also written as CSV) and figures in ``out_dir``."""

    out_dir: Path
    quick: bool = False
    echo: Callable[[str], None] = print
    lines: list[str] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.out_dir = Path(self.out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)

    def heading(self, text: str, level: int = 2) -> None:
        self.lines += [f"{'#' * level} {text}", ""]
        self.echo(f"\n{text}\n{'=' * len(text) if level <= 2 else '-' * len(text)}")

    def text(self, text: str) -> None:
        self.lines += [text, ""]
        self.echo(text)

    def table(self, name: str, header: Sequence[str], rows: Sequence[Sequence[object]],
              *, caption: str = "") -> Path:
        def fmt(v: object) -> str:
            if isinstance(v, float | np.floating):
                return f"{v:.4g}" if abs(v) < 1e4 else f"{v:.4e}"
            return str(v)

        str_rows = [[fmt(v) for v in r] for r in rows]
        md = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        md += ["| " + " | ".join(r) + " |" for r in str_rows]
        if caption:
            self.lines += [f"*{caption}*", ""]
        self.lines += md + [""]
        widths = [max(len(h), *(len(r[i]) for r in str_rows)) for i, h in enumerate(header)]
        self.echo("  ".join(h.rjust(w) for h, w in zip(header, widths, strict=True)))
        for r in str_rows:
            self.echo("  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)))
        path = self.out_dir / f"{name}.csv"
        with path.open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(header)
            writer.writerows(rows)
        self.files.append(path)
        return path

    def figure(self, name: str, fig, *, caption: str = "") -> Path:
        path = self.out_dir / f"{name}.png"
        fig.savefig(path, dpi=110, bbox_inches="tight")
        import matplotlib.pyplot as plt

        plt.close(fig)
        self.lines += [f"![{caption or name}]({path.name})", ""]
        if caption:
            self.lines += [f"*{caption}*", ""]
        self.files.append(path)
        self.echo(f"figure: {path}")
        return path

    def write_markdown(self, elapsed_s: float) -> Path:
        path = self.out_dir / "report.md"
        head = ["# scara-drake report", "",
                "Reproduction of \"MIMO Controller Design for a SCARA Robot\" (DCT 2008.024).",
                "", f"Run time: {elapsed_s:.1f} s{' (quick mode)' if self.quick else ''}.", ""]
        path.write_text("\n".join(head + self.lines) + "\n")
        self.files.append(path)
        return path


def section_parameters(w: ReportWriter, params: ScaraParameters) -> None:
    """Table 2.2 (base parameter set) and the mass matrix at three configurations (eq. C.2)."""
    w.heading("Base parameter set (eq. 2.4, Table 2.2)")
    a = params.bps()
    se = np.array(TABLE_2_2["SolidEdge"])
    rows = [(f"a{i + 1}", se[i], TABLE_2_2["Spectra fit"][i], float(a[i]),
             f"{100 * (a[i] - se[i]) / se[i]:+.2f} %") for i in range(6)]
    w.table("table_2_2_bps", ["BPS", "report SolidEdge", "report spectra fit", "ours",
                              "ours vs SolidEdge"], rows,
            caption="Ours from Table K.4 'New' (L1 = 0.09152 m). The report rounds to 4 "
                    "decimals, so differences up to 0.5 % are rounding of the printed inputs.")
    w.heading("Mass matrix M(q) [kg m^2] (eq. C.2)", level=3)
    for label, q in CONFIGURATIONS.items():
        M = dynamics.mass_matrix(np.array(q), a)
        w.table(f"mass_matrix_{label.split()[0].strip('[],')}",
                ["q = " + label, "shoulder", "elbow", "wrist"],
                [(name, *map(float, M[i])) for i, name in
                 enumerate(("shoulder", "elbow", "wrist"))])


def section_inertia_map(w: ReportWriter, params: ScaraParameters) -> None:
    """Diagonal inertias I11, I22 over the elbow and wrist angles (eq. 2.6)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = 61 if w.quick else 181
    q2 = np.linspace(-np.pi, np.pi, n)
    q3 = np.linspace(-np.pi, np.pi, n)
    Q2, Q3 = np.meshgrid(q2, q3, indexing="ij")
    q = np.stack([np.zeros_like(Q2), Q2, Q3], axis=-1)
    M = dynamics.mass_matrix(q, params.bps())
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for ax, (i, name) in zip(axes, ((0, "I11 (shoulder)"), (1, "I22 (elbow)")), strict=True):
        im = ax.pcolormesh(np.degrees(q2), np.degrees(q3), M[..., i, i].T, shading="auto")
        fig.colorbar(im, ax=ax, label="kg m$^2$")
        ax.set_xlabel("elbow angle q2 [deg]")
        ax.set_ylabel("wrist angle q3 [deg]")
        ax.set_title(name)
    w.figure("inertia_map", fig, caption="Diagonal inertias I11 and I22 (eq. 2.6) over the "
             "elbow and wrist angles; the shoulder angle does not enter the dynamics.")
    w.text(f"I11 ranges {M[..., 0, 0].min():.4f} .. {M[..., 0, 0].max():.4f} kg m^2, "
           f"I22 {M[..., 1, 1].min():.4f} .. {M[..., 1, 1].max():.4f} kg m^2.")


SECTIONS: list[Callable[[ReportWriter, ScaraParameters], None]] = [
    section_parameters,
    section_inertia_map,
]


def run_report(out_dir: str | Path = "scara_drake_report", *, quick: bool = False,
               params: ScaraParameters | None = None,
               echo: Callable[[str], None] = print) -> ReportWriter:
    """Run every report section into ``out_dir`` and return the writer (files it wrote)."""
    t0 = time.perf_counter()
    params = ScaraParameters.nominal() if params is None else params
    w = ReportWriter(Path(out_dir), quick=quick, echo=echo)
    echo(f"scara-drake report -> {w.out_dir.resolve()}")
    for section in SECTIONS:
        section(w, params)
    elapsed = time.perf_counter() - t0
    w.write_markdown(elapsed)
    echo(f"\nwrote {len(w.files)} files to {w.out_dir.resolve()} in {elapsed:.1f} s")
    return w
