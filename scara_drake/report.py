"""``scara-drake report``: reproduce the report end to end into an output folder.

Writes ``report.md`` and a self-contained ``report.html`` (figures embedded) with every table
side by side (report value, ours, and why they differ), each figure as PNG, the data behind
them as CSV, and a 3-D replay of motion 7 (``replay_motion_7.html``, Drake's Meshcat
recording). ``quick=True`` uses coarser grids and fewer motions (what the tests run).
"""

from __future__ import annotations

import base64
import csv
import html
import logging
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.geometry import Meshcat, Rgba

from . import dynamics, studies
from .analysis import coupled_frf, decoupled_frf, freqs_log, worst_case_model
from .analysis.loops import CONFIGURATIONS as LOOP_CONFIGS
from .analysis.loops import check_requirements, open_loop
from .analysis.sweeps import default_executor, processes_are_safe
from .configurations import APP_B_CONFIGURATIONS
from .constants import APP_G_ERROR, COUNTS_PER_RAD
from .diagrams import build_closed_loop
from .gains import REPORT_GAINS, TABLE_I_CROSSOVER_HZ
from .identification.model import TABLE_2_2_SOLIDEDGE, TABLE_2_2_SPECTRA_FIT
from .outputs import check_output_folder, staged_folder
from .parameters import REVOLUTE_JOINTS, ScaraParameters
from .progress import Heartbeat, peak_memory_mib
from .report_twin import (  # re-exported: the section and its figure lived here
    RATIO_AXIS,  # noqa: F401
    section_calibrated_twin,
    twin_ratio_figure,  # noqa: F401
)
from .simulation import simulate
from .studies import new_figure
from .studies.plotting import plot_loops, refine_grid_for_plot
from .studies.vertical import Chapter7InBackground

#: The margin map's grid: 5-degree steps over elbow x wrist, both ends (73 x 73).
MARGIN_MAP_POINTS = 73
#: Motions of the time-domain worst case, and the corners per motion in quick mode.
TIME_DOMAIN_MOTIONS = (1, 4, 7)
TIME_DOMAIN_QUICK_CORNERS = 4

#: The names the report writes (glob patterns): a folder holding such files is refused
#: unless ``force`` (then only they are replaced).
REPORT_WRITES = ("report.md", "report.html", "replay_*.html", "*.csv", "*.png")
#: The CSVs of wall-clock figures (they differ from run to run): every other CSV of a
#: report is the same in every run with the same settings.
TIMING_CSVS = ("run_times.csv", "controllers_timings.csv")

# Table 2.2 of the report: base parameter set by SolidEdge and by fitting the spectra.
TABLE_2_2 = {"SolidEdge": TABLE_2_2_SOLIDEDGE, "Spectra fit": TABLE_2_2_SPECTRA_FIT}

#: The coupled-FRF configurations of App. B (Fig. 2.2).
CONFIGURATIONS = APP_B_CONFIGURATIONS

ASSUMPTIONS = [
    "R3 = 0.25 m (wrist axis to the wafer centre); the report does not give it.",
    "Vertical carriage 9.541 kg so that the vertical axis moves 20.5 kg (ch. 7); the arm "
    "studies clamp the vertical axis.",
    "Flexible modes (section 2.4, fits only as pictures): per joint a non-collocated mode "
    "(shoulder 65 Hz / 0.03 / -0.3, elbow 80 Hz / 0.01 / -0.353, wrist 85 Hz / 0.01 / -0.109: "
    "frequency, damping, participation) and a collocated one (180/140/250 Hz), fitted so that "
    "the largest PD meeting the 6 dB rule is Table I's PD AND the Table 6.1 and J.1 gains, "
    "which ran on the robot, are stable (see scara_drake.identification.flexible_fit).",
    "Motions 1-8 (Fig. 6.6 is a picture): single-axis moves of pi rad (1 shoulder extended, "
    "2 shoulder folded, 3 elbow from folded, 4 elbow from extended, 5 wrist extended, 6 wrist "
    "folded), 7 folded -> extended, 8 back; 10 rad/s, 10 rad/s^2, switch times on the 1 ms "
    "servo grid.",
    "Loop delay: computation delay Tc = 5/24 ms after each sample (App. M's Td = 1/3 ms "
    "= Tc + Ts/2 at 4 kHz); the ZOH adds its own Ts/2.",
    "Gains in counts (Tables 6.1, J.1) converted as described in scara_drake.gains; the "
    "corrector cut-off (not in Table I) is half the observer frequency.",
    "PD + lowpass filters the raw velocity (ch. 4, Fig. 4.2); the 120 Hz filters of ch. 6 "
    "filter the PD's feedback.",
    "Observer (eq. 4.8) implemented digitally with its poles mapped by z = exp(sT).",
]


@dataclass
class _Item:
    kind: str
    payload: dict[str, Any]


@dataclass
class ReportWriter:
    """Collects headings, text, tables (also written as CSV) and figures in ``out_dir``."""

    out_dir: Path
    quick: bool = False
    echo: Callable[[str], None] = print
    items: list[_Item] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    #: ``progress(done, total)`` for the running section's study (set by run_report).
    progress: Callable[[float, float], Any] | None = None
    timings: list[SectionTiming] = field(default_factory=list)
    #: ch. 7's vertical runs, the controller comparison and the twin's validation (Futures)
    #: started in worker processes when the report starts (:func:`_start_in_workers`), or
    #: None
    chapter_7: Any = None
    controllers: Any = None
    twin: Any = None
    elapsed_s: float = math.nan
    peak_memory_mib: float = math.nan

    def __post_init__(self) -> None:
        self.out_dir = Path(self.out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)

    # -- content ------------------------------------------------------------------------
    def heading(self, text: str, level: int = 2) -> None:
        """Add a heading (level 2 = section)."""
        self.items.append(_Item("heading", dict(text=text, level=level)))
        self.echo(f"\n{text}\n{('=' if level <= 2 else '-') * len(text)}")

    def text(self, text: str) -> None:
        """Add a paragraph."""
        self.items.append(_Item("text", dict(text=text)))
        self.echo(text)

    def bullets(self, items: Sequence[str]) -> None:
        """Add a bulleted list (``- item`` in markdown, ``<ul>`` in HTML)."""
        self.items.append(_Item("list", dict(items=list(items))))
        for it in items:
            self.echo(f"- {it}")

    def table(self, name: str, header: Sequence[str], rows: Sequence[Sequence[object]],
              *, caption: str = "", notes: Sequence[str] = ()) -> Path:
        """Add a table (markdown/HTML) and write it as ``<name>.csv``."""
        cells = [[_fmt(v) for v in r] for r in rows]
        self.items.append(_Item("table", dict(caption=caption, header=list(header),
                                              cells=cells, notes=list(notes),
                                              csv=f"{name}.csv")))
        if caption:
            self.echo(caption)
        widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h)
                  for i, h in enumerate(header)]
        self.echo("  ".join(h.rjust(w) for h, w in zip(header, widths, strict=True)))
        for r in cells:
            self.echo("  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)))
        for n in notes:
            self.echo(f"note: {n}")
        path = self.out_dir / f"{name}.csv"
        with path.open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(header)
            writer.writerows([[("" if v is None else v) for v in r] for r in rows])
        self.files.append(path)
        return path

    def study(self, study) -> Path:
        """Add a :class:`scara_drake.studies.Study` as a table with its notes."""
        return self.table(study.name, study.header, study.rows, caption=study.title,
                          notes=study.notes)

    def data(self, name: str, columns: dict[str, np.ndarray]) -> Path:
        """A CSV of named equal-length columns (the data behind a figure)."""
        path = self.out_dir / f"{name}.csv"
        names = list(columns)
        arr = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
        np.savetxt(path, arr, delimiter=",", header=",".join(names), comments="", fmt="%.9g")
        self.files.append(path)
        return path

    def figure(self, name: str, fig, *, caption: str = "") -> Path:
        """Save a matplotlib figure as ``<name>.png`` and add it."""
        path = self.out_dir / f"{name}.png"
        fig.savefig(path, dpi=100, bbox_inches="tight")
        self.items.append(_Item("figure", dict(path=path.name, caption=caption,
                                               data=f"{name}.csv")))
        self.files.append(path)
        self.echo(f"figure: {path.name}")
        return path

    def link(self, text: str, target: str) -> None:
        """Add a link to another file in the output folder."""
        self.items.append(_Item("link", dict(text=text, target=target)))
        self.echo(f"{text}: {target}")

    # -- output -------------------------------------------------------------------------
    def _preamble(self, elapsed_s: float) -> list[str]:
        mode = " (quick mode: coarser grids, fewer motions)" if self.quick else ""
        return ["Reproduction of \"MIMO Controller Design for a SCARA Robot\" (F.P.M. Dullens, "
                "TU/e DCT 2008.024) with scara-drake.",
                f"Run time: {elapsed_s:.1f} s{mode}."]

    def _figure_data(self, p: dict[str, Any]) -> str | None:
        """The CSV of the data behind a figure (:meth:`data` under the figure's name, written
        before or after it), or None."""
        return p.get("data") if p.get("data") in {f.name for f in self.files} else None

    def write_markdown(self, elapsed_s: float) -> Path:
        """Write ``report.md``."""
        out = ["# scara-drake report", ""]
        out += [p + "\n" for p in self._preamble(elapsed_s)]
        for it in self.items:
            p = it.payload
            if it.kind == "heading":
                out += [f"{'#' * p['level']} {p['text']}", ""]
            elif it.kind == "text":
                out += [p["text"], ""]
            elif it.kind == "list":
                out += [f"- {x}" for x in p["items"]] + [""]
            elif it.kind == "table":
                out += [f"**{p['caption']}** ([csv]({p['csv']}))" if p["caption"] else
                        f"([csv]({p['csv']}))", ""]
                out.append("| " + " | ".join(map(_md_cell, p["header"])) + " |")
                out.append("|" + "---|" * len(p["header"]))
                out += ["| " + " | ".join(map(_md_cell, r)) + " |" for r in p["cells"]]
                out.append("")
                out += [f"- {n}" for n in p["notes"]]
                out.append("")
            elif it.kind == "figure":
                data = self._figure_data(p)
                out += [f"![{p['caption']}]({p['path']})", "", f"*{p['caption']}*"
                        + (f" ([data csv]({data}))" if data else ""), ""]
            elif it.kind == "link":
                out += [f"[{p['text']}]({p['target']})", ""]
        path = self.out_dir / "report.md"
        path.write_text("\n".join(out) + "\n")
        self.files.append(path)
        return path

    def write_html(self, elapsed_s: float) -> Path:
        """Write the self-contained ``report.html`` (figures embedded as base64)."""
        e = html.escape
        body = ["<h1>scara-drake report</h1>"]
        body += [f"<p>{e(p)}</p>" for p in self._preamble(elapsed_s)]
        for it in self.items:
            p = it.payload
            if it.kind == "heading":
                lv = min(6, p["level"])
                body.append(f"<h{lv}>{e(p['text'])}</h{lv}>")
            elif it.kind == "text":
                body.append(f"<p>{e(p['text'])}</p>")
            elif it.kind == "list":
                body.append("<ul>" + "".join(f"<li>{e(x)}</li>" for x in p["items"]) + "</ul>")
            elif it.kind == "table":
                rows = "".join("<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>"
                               for r in p["cells"])
                head = "".join(f"<th>{e(h)}</th>" for h in p["header"])
                cap = (f"<caption>{e(p['caption'])} (<a href=\"{e(p['csv'])}\">csv</a>)"
                       "</caption>") if p["caption"] else (
                    f"<caption>(<a href=\"{e(p['csv'])}\">csv</a>)</caption>")
                notes = "".join(f"<li>{e(n)}</li>" for n in p["notes"])
                body.append(f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{rows}"
                            f"</tbody></table>" + (f"<ul class=\"notes\">{notes}</ul>"
                                                   if notes else ""))
            elif it.kind == "figure":
                data = base64.b64encode((self.out_dir / p["path"]).read_bytes()).decode()
                csv_ = self._figure_data(p)
                link = f" (<a href=\"{e(csv_)}\">data csv</a>)" if csv_ else ""
                body.append(f"<figure><img alt=\"{e(p['caption'])}\" "
                            f"src=\"data:image/png;base64,{data}\"/><figcaption>"
                            f"{e(p['caption'])}{link}</figcaption></figure>")
            elif it.kind == "link":
                body.append(f"<p><a href=\"{e(p['target'])}\">{e(p['text'])}</a></p>")
        style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}"
                 "table{border-collapse:collapse;margin:1em 0;font-size:90%}"
                 "td,th{border:1px solid #bbb;padding:2px 6px;text-align:right}"
                 "caption{font-weight:bold;text-align:left;padding:4px 0}"
                 "img{max-width:100%}.notes{font-size:85%;color:#444}")
        doc = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"/>"
               f"<title>scara-drake report</title><style>{style}</style></head><body>"
               + "\n".join(body) + "</body></html>\n")
        path = self.out_dir / "report.html"
        path.write_text(doc)
        self.files.append(path)
        return path


def _md_cell(text: str) -> str:
    """A markdown table cell: a literal ``|`` (``max |e|``) escaped, else it splits the cell."""
    return text.replace("|", "\\|")


def _fmt(v: object) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool | np.bool_):
        return "yes" if v else "no"
    if isinstance(v, float | np.floating):
        if not math.isfinite(v):
            return str(v)
        return f"{v:.4g}" if abs(v) < 1e4 else f"{v:.4e}"
    return str(v)


# --------------------------------------------------------------------------------- sections
def section_parameters(w: ReportWriter, params: ScaraParameters) -> None:
    """Table 2.2 (base parameter set) and the mass matrix at three configurations (eq. C.2)."""
    w.heading("Robot model: base parameter set (eq. 2.4, Table 2.2)")
    a = params.bps()
    se = np.array(TABLE_2_2["SolidEdge"])
    rows = [(f"a{i + 1}", se[i], TABLE_2_2["Spectra fit"][i], float(a[i]),
             f"{100 * (a[i] - se[i]) / se[i]:+.2f} %") for i in range(6)]
    w.table("table_2_2_bps", ["BPS", "report SolidEdge", "report spectra fit", "ours",
                              "ours vs SolidEdge"], rows,
            caption="Table 2.2: base parameter set [kg m^2]",
            notes=["Ours from Table K.4 'New' (L1 = 0.09152 m) read from sdf/scara.sdf. The "
                   "report rounds to 4 decimals, so differences up to 0.5 % are rounding of "
                   "the printed inputs."])
    w.heading("Mass matrix M(q) [kg m^2] (eq. C.2)", level=3)
    for label, q in CONFIGURATIONS.items():
        M = dynamics.mass_matrix(np.array(q), a)
        w.table(f"mass_matrix_{label.split()[0].strip('[],')}",
                ["q = " + label, "shoulder", "elbow", "wrist"],
                [(name, *map(float, M[i])) for i, name in enumerate(REVOLUTE_JOINTS)])
    n = 61 if w.quick else 181
    q2 = np.linspace(-np.pi, np.pi, n)
    Q2, Q3 = np.meshgrid(q2, q2, indexing="ij")
    M = dynamics.mass_matrix(np.stack([np.zeros_like(Q2), Q2, Q3], axis=-1), a)
    fig, axes = new_figure(1, 2, figsize=(10, 4), constrained_layout=True)
    for ax, (i, name) in zip(axes, ((0, "I11 (shoulder)"), (1, "I22 (elbow)")), strict=True):
        im = ax.pcolormesh(np.degrees(q2), np.degrees(q2), M[..., i, i].T, shading="auto")
        fig.colorbar(im, ax=ax, label="kg m$^2$")
        ax.set_xlabel("elbow angle q2 [deg]")
        ax.set_ylabel("wrist angle q3 [deg]")
        ax.set_title(name)
    w.figure("inertia_map", fig, caption="Diagonal inertias I11 and I22 (eq. 2.6) over elbow "
             "and wrist angles; the shoulder angle does not enter the dynamics.")
    w.data("inertia_map", {"q2_rad": Q2.ravel(), "q3_rad": Q3.ravel(),
                           "I11": M[..., 0, 0].ravel(), "I22": M[..., 1, 1].ravel()})
    w.text(f"I11 ranges {M[..., 0, 0].min():.4f} .. {M[..., 0, 0].max():.4f} kg m^2, "
           f"I22 {M[..., 1, 1].min():.4f} .. {M[..., 1, 1].max():.4f} kg m^2.")


def section_frfs(w: ReportWriter, params: ScaraParameters) -> None:
    """App. B coupling (Fig. 2.2) and the decoupled FRFs (section 6.1, App. G)."""

    w.heading("Coupling and decoupled FRFs (App. B, Fig. 2.2, section 6.1)")
    f = freqs_log(1.0, 500.0, 150 if w.quick else 400)
    jw = 2j * np.pi * f[:, None, None]
    rows = []
    for label, q in CONFIGURATIONS.items():
        G = coupled_frf(q, [10.0], params=params)[0]
        rows.append([label, *(20 * np.log10(abs(G[j, 0])) for j in range(3)),
                     20 * np.log10(abs(G[1, 0]) / abs(G[0, 0]))])
    w.table("coupling_10hz", ["configuration", "q1/tau1 [dB]", "q2/tau1 [dB]", "q3/tau1 [dB]",
                              "q2 vs q1 [dB]"], rows,
            caption="Undecoupled robot at 10 Hz, torque to angle (App. B)",
            notes=["Report (Fig. 2.2): in the extended configuration tau1 drives q2 about twice "
                   "(6 dB) as hard as q1."])
    ext = CONFIGURATIONS["extended [180, 180, 180] deg"]
    Gc = coupled_frf(ext, f, params=params, flexible=True)
    fig, ax = new_figure(figsize=(8, 4), constrained_layout=True)
    for j in range(3):
        ax.semilogx(f, 20 * np.log10(np.abs(jw[:, 0, 0] * Gc[:, j, 0])),
                    label=f"tau1 -> {REVOLUTE_JOINTS[j]}")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("velocity / torque [dB]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    ax.set_title("Fig. 2.2: velocity spectra from tau1, extended, with flexible modes")
    w.figure("fig_2_2_coupling", fig, caption="Transfer from tau1 to every joint velocity, "
             "extended configuration (App. B), rigid model plus our flexible modes.")
    w.data("fig_2_2_coupling", {"f_hz": f, **{f"db_tau1_to_{n}": 20 * np.log10(np.abs(
        jw[:, 0, 0] * Gc[:, j, 0])) for j, n in enumerate(REVOLUTE_JOINTS)}})
    model = worst_case_model(ext, APP_G_ERROR, params)
    Gp = decoupled_frf(ext, f, plant_params=params, model_params=params)
    Gw = decoupled_frf(ext, f, plant_params=params, model_params=model, flexible=True)
    # at 10 Hz itself, not at the plot grid's nearest point (10.2 Hz in quick mode: -71.78)
    G10 = decoupled_frf(ext, [10.0], plant_params=params, model_params=params)[0]
    cross = max(abs(G10[j, i]) for i in range(3) for j in range(3) if j != i)
    w.text(f"Perfect model: |G11| at 10 Hz = {20 * np.log10(abs(G10[0, 0])):.2f} dB "
           f"(1/s^2: {20 * np.log10(1 / (2 * np.pi * 10.0) ** 2):.2f} dB; section 6.1 quotes "
           f"-72 dB); largest cross term {20 * np.log10(max(cross, 1e-300)):.0f} dB.")
    fig, axes = new_figure(1, 3, figsize=(13, 4), sharey=True, constrained_layout=True)
    for i, ax in enumerate(axes):
        for j in range(3):
            ax.semilogx(f, 20 * np.log10(np.abs(Gw[:, j, i])), label=f"-> {REVOLUTE_JOINTS[j]}")
        ax.semilogx(f, 20 * np.log10(np.abs(Gp[:, i, i])), "k--", lw=0.8, label="1/s^2")
        ax.set_title(f"input u_{REVOLUTE_JOINTS[i]}")
        ax.set_xlabel("frequency [Hz]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("|q / u| [dB]")
    axes[0].legend(fontsize=8)
    w.figure("decoupled_frf_worst_case", fig, caption="Decoupled plant u -> q, extended, 7 % "
             "worst-case model, with flexible modes (the resonances act on M_hat u, so they "
             "are not decoupled).")
    w.data("decoupled_frf_worst_case", {"f_hz": f, **{
        f"db_u{i + 1}_to_q{j + 1}": 20 * np.log10(np.abs(Gw[:, j, i]))
        for i in range(3) for j in range(3)}})


def section_decoupling(w: ReportWriter, params: ScaraParameters) -> None:
    """Tables G.1-G.3, the margin map and the loss-of-decoupling error level."""

    w.heading("Worst-case parameter error and payload (App. G)")
    for st in studies.tables_g(check_interior=not w.quick):
        w.study(st)
    beyond = studies.decoupling_beyond_the_report(
        n=MARGIN_MAP_POINTS, configurations=["extended [pi pi pi]"] if w.quick else None)
    mm, grid = beyond["map"], beyond["grid"]
    w.table("decoupling_loss_error", ["configuration", "error where margin reaches 0 dB"],
            [[k, f"{100 * v:.1f} %"] for k, v in beyond["loss_error"].items()],
            caption="Beyond the report: model error at which decoupling is lost (10 Hz)")
    fig, ax = new_figure(figsize=(6, 5), constrained_layout=True)
    im = ax.pcolormesh(np.degrees(grid), np.degrees(grid), np.asarray(mm.margins_db).T,
                       shading="auto")
    fig.colorbar(im, ax=ax, label="worst-case margin [dB]")
    ax.set_xlabel("elbow angle q2 [deg]")
    ax.set_ylabel("wrist angle q3 [deg]")
    worst, q2, q3 = mm.worst()
    ax.set_title(f"7 % worst-case decoupling margin at 10 Hz (min {worst:.1f} dB)")
    w.figure("decoupling_margin_map", fig, caption="Beyond the report: the worst-case "
             f"decoupling margin over the configuration space (7 % error, 10 Hz; "
             f"{grid.size} x {grid.size} grid, 5-degree steps, all 512 corners per point: "
             f"{beyond['map_seconds']:.1f} s).")
    Q2, Q3 = np.meshgrid(grid, grid, indexing="ij")
    w.data("decoupling_margin_map", {"q2_rad": Q2.ravel(), "q3_rad": Q3.ravel(),
                                     "margin_db": np.asarray(mm.margins_db).ravel()})
    w.text(f"Worst margin {worst:.2f} dB at q2 = {math.degrees(q2):.0f} deg, "
           f"q3 = {math.degrees(q3):.0f} deg.")


def section_loop_shaping(w: ReportWriter, params: ScaraParameters) -> None:
    """Tables I.1-I.3 by the 6 dB rule; Bode, sensitivity and Nyquist plots; requirements."""

    w.heading("Loop shaping of the decoupled joints (section 4.2, Tables I.1-I.3)")
    cfgs = {k: LOOP_CONFIGS[k] for k in (("extended", "folded") if w.quick else LOOP_CONFIGS)}
    st = studies.tables_i(configurations=cfgs, iterations=8 if w.quick else 14)
    w.study(st)
    models = st.extras["models"]
    for structure, res in st.extras["tuned"].items():
        cols, loops = {}, {}
        for name, q in cfgs.items():
            kw = dict(outer_loop=structure, gains=res.gains, model_params=models[name])
            la = open_loop(q, **kw)
            cols["f_hz"] = la.freqs_hz
            L = np.stack([la.L[:, j, j] for j in range(3)], axis=1)
            for j in range(3):
                cols[f"{name}_{REVOLUTE_JOINTS[j]}_L_db"] = 20 * np.log10(np.abs(L[:, j]))
                cols[f"{name}_{REVOLUTE_JOINTS[j]}_S_db"] = 20 * np.log10(np.abs(
                    1 / (1 + L[:, j])))
            loops[name] = refine_grid_for_plot(   # smooth resonance loops for the plots
                la.freqs_hz, L, la.joint_loops_at)
        fig, fign = plot_loops(f"{structure}: tuned gains, 7 % worst-case model", loops)
        w.figure(f"loop_{structure}", fig, caption=f"{structure}: open loop C G_ii (Bode) and "
                 "sensitivity per joint and configuration, tuned gains, 7 % worst-case model, "
                 "sampled-data loop with ZOH, delay and flexible modes.")
        w.figure(f"nyquist_{structure}", fign, caption=f"{structure}: Nyquist plots (the "
                 "resonance loops on a grid refined for plotting).")
        w.data(f"loop_{structure}", cols)
    _requirements_of_both_gains(w, st, cfgs, params)


def _requirements_of_both_gains(w: ReportWriter, st, cfgs: dict, params: ScaraParameters
                                ) -> None:
    """The section 1.1 requirements for Table I's observer-corrector gains beside the tuned
    ones, and why the tuned wd is 2-5x Table I's (issue 20 item 7)."""
    tuned = st.extras["tuned"]["observer_corrector"]
    table_i = REPORT_GAINS["observer_corrector"]
    rows, reps = [], {}
    for label, g in (("Table I (report)", table_i), ("tuned (ours, 6 dB rule)", tuned.gains)):
        rep = check_requirements("observer_corrector", g, configurations=cfgs,
                                 plant_params=params)
        reps[label] = rep
        rows.append([label, *(float(x) for x in g.wd_hz),
                     *(float(b) for b in rep.min_bandwidth_hz),
                     rep.worst_decoupling_margin_db, "yes" if rep.stable_everywhere else "NO",
                     "PASSED" if rep.passed else "FAILED"])
    w.table("requirements_observer_corrector",
            ["gains", "wd shoulder [Hz]", "wd elbow [Hz]", "wd wrist [Hz]",
             "min bandwidth shoulder [Hz]", "min bandwidth elbow [Hz]",
             "min bandwidth wrist [Hz]", "worst decoupling margin [dB]", "stable",
             "requirements (decoupled, > 10 Hz)"], rows,
            caption="Mission requirements (section 1.1) of the observer-corrector: the "
                    "report's Table I gains beside our tuned gains",
            notes=[f"{k}: {r.summary()}" for k, r in reps.items()])
    # why: the sensitivity peak and crossover Table I's gains give in our loop
    ms, xo = [-math.inf] * 3, [None] * 3
    for name, q in cfgs.items():
        la = open_loop(q, outer_loop="observer_corrector", gains=table_i,
                       model_params=st.extras["models"][name])
        for j, jl in enumerate(la.joints):
            if jl.sensitivity_peak_db > ms[j]:
                ms[j], xo[j] = jl.sensitivity_peak_db, jl.crossover_hz
    ratio = np.asarray(tuned.gains.wd_hz) / np.asarray(table_i.wd_hz)
    rep_xo = TABLE_I_CROSSOVER_HZ["observer_corrector"]
    txt = lambda v: "/".join("-" if x is None else f"{x:.1f}" for x in v)  # noqa: E731
    w.text("Why the tuned observer-corrector reaches "
           f"{ratio.min():.1f}-{ratio.max():.1f}x Table I's wd: with Table I's gains our "
           f"loop's worst sensitivity peaks are {txt(ms)} dB (shoulder/elbow/wrist) at "
           f"crossovers {txt(xo)} Hz; the report lists crossovers of {txt(rep_xo)} Hz: it "
           "chose the crossover (5 Hz for the elbow) and stopped below the 6 dB rule it "
           "states. Our tuner raises wd, the observer and the corrector together until the "
           "worst peak reaches 6 dB; scaling all three is a time scaling of the controller, "
           "so the loop keeps its shape and its peak, and only the delay, the ZOH and the "
           "65-85 Hz flexible modes raise the peak: it reaches 6 dB at crossovers of "
           f"{txt(tuned.crossover_hz)} Hz, wd ratios {txt(ratio)}. Table I's gains "
           f"{'pass' if reps['Table I (report)'].passed else 'FAIL'} the > 10 Hz bandwidth "
           f"requirement (lowest: {txt(reps['Table I (report)'].min_bandwidth_hz)} Hz): "
           "a 5 Hz crossover cannot give a 10 Hz closed-loop bandwidth.")


def section_time_domain(w: ReportWriter, params: ScaraParameters) -> None:
    """Tables 4.1, 6.4, J.2; Fig. 4.2; time responses of the motions."""

    w.heading("Time-domain simulations (Tables 4.1, 6.4, J.2; Fig. 4.2)")
    w.study(studies.table_4_1())
    data = studies.fig_4_2()
    w.figure("fig_4_2_velocities", studies.plot_fig_4_2(data),
             caption="Fig. 4.2: raw, lowpass, observed and substitute shoulder velocity "
                     "against the true one.")
    w.data("fig_4_2_velocities", data)
    motions = (1, 7) if w.quick else tuple(range(1, 9))
    st = studies.table_6_4(motions)
    w.study(st)
    fig, axes = new_figure(len(motions), 1, figsize=(9, 1.9 * len(motions)), sharex=True,
                             constrained_layout=True)
    axes = np.atleast_1d(axes)
    counts = COUNTS_PER_RAD
    for ax, n in zip(axes, motions, strict=True):
        r = st.runs[f"motion_{n}"]
        for j in range(3):
            ax.plot(r.t, r.error[:, j] * counts, lw=0.8, label=REVOLUTE_JOINTS[j])
        ax.set_ylabel(f"motion {n}\nerror [counts]")
        ax.grid(True, alpha=0.3)
        w.data(f"motion_{n}_time_response", {"t_s": r.t, **{
            f"q_ref_{jn}": r.q_ref[:, k] for k, jn in enumerate(REVOLUTE_JOINTS)}, **{
            f"error_counts_{jn}": r.error[:, k] * counts
            for k, jn in enumerate(REVOLUTE_JOINTS)}})
    axes[0].legend(ncol=3, fontsize=8)
    axes[-1].set_xlabel("time [s]")
    w.figure("motions_time_response", fig, caption="Tracking error of the motions of "
             "Table 6.4 (final controller, 7 % worst-case model).")
    for n in motions:                        # the figure's data: one CSV per motion
        w.link(f"motion {n}: t, q_ref and the error [counts] (csv)",
               f"motion_{n}_time_response.csv")
    w.study(studies.table_j2())


def section_vertical(w: ReportWriter, params: ScaraParameters) -> None:
    """Chapter 7 and App. N: the vertical stage's MRAC and PD, and pick and move."""
    w.heading("The vertical stage (ch. 7, App. N)")
    t0 = time.perf_counter()
    bg = w.chapter_7
    data = studies.chapter_7(quick=w.quick) if bg is None else \
        {**bg.result(), "pick_and_move": studies.pick_and_move()}
    w.study(data["section_7_3"])
    f73 = data["fig_7_3"]
    w.figure("fig_7_3_friction_models", studies.plot_fig_7_3(f73),
             caption="Fig. 7.3: error and mass estimate for three controller friction models.")
    w.data("fig_7_3_friction_models", {"t_s": f73["t"], **{
        f"{k}_{label.replace(' ', '_').replace('=', '')}": v[k]
        for label, v in f73["cases"].items()
        for k in ("error_m", "mass_kg")}})
    if "study" in f73:
        w.study(f73["study"])
    w.study(data["table_7_1"])
    f74 = data["fig_7_4"]
    w.figure("fig_7_4_pd_vs_mrac", studies.plot_fig_7_4(f74),
             caption="Fig. 7.4: PD (App. N) against MRAC on the 90 mm/s move.")
    if "study" in f74:
        w.study(f74["study"])
    w.study(data["persistence"])
    w.study(data["pick_and_move"]["study"])
    w.text(f"Chapter 7 section computed in {time.perf_counter() - t0:.1f} s"
           + ("" if bg is None else f" (waiting for its vertical runs: {bg.wall_s:.1f} s in "
              "worker processes from the start of the report, beside the sections before it)")
           + f"{' (quick: 5 s runs, three Table 7.1 motions)' if w.quick else ''}.")


def section_controllers(w: ReportWriter, params: ScaraParameters) -> None:
    """Chapters 3 and 8: every inner law at equal bandwidth on the same loop."""
    w.heading("Inner laws of ch. 3 and 8 side by side")
    t0 = time.perf_counter()
    # the reduced set in both modes: the full study (all motions, 512 corners, 6 moves)
    # takes about 26 minutes on two cores and is scripts/compare_controllers.py
    fut = w.controllers
    st = studies.compare_controllers(quick=True) if fut is None else fut.result()
    if not w.quick:  # the study says "(quick mode)" of its reduced set
        st.notes[:] = [n.replace("(quick mode)", "(reduced set)") for n in st.notes]
    w.study(st)
    for table in st.extras.get("tables", []):
        w.study(table)
    waited = time.perf_counter() - t0
    # in a worker the section only waits: its own time says nothing of the study's
    wall = next((n.split(" (")[0] for n in st.notes if n.startswith("wall time ")),
                "wall time not recorded")
    w.text((f"Comparison computed in {waited:.1f} s" if fut is None else
            f"Comparison computed in a worker process started with the report ({wall}; "
            f"this section waited {waited:.1f} s for it)") + " on the reduced set "
           "(motions 1 and 7, 4 model-error corners, 3 repeated moves); the full study is "
           "scripts/compare_controllers.py (about 26 minutes).")


def section_time_domain_worst_case(w: ReportWriter, params: ScaraParameters) -> None:
    """Beyond the report: App. G's 512 model-error corners simulated on motions 1, 4, 7."""

    w.heading("Time-domain worst case over the model-error corners (beyond App. G)")
    n = TIME_DOMAIN_QUICK_CORNERS if w.quick else None
    ts = time.perf_counter()
    fig, axes = new_figure(1, len(TIME_DOMAIN_MOTIONS), figsize=(13, 4), sharey=True,
                           constrained_layout=True)
    cols: dict[str, np.ndarray] = {}
    for ax, m in zip(np.atleast_1d(axes), TIME_DOMAIN_MOTIONS, strict=True):
        r = studies.time_domain_worst_case(m, error=APP_G_ERROR, corners=n, plant_params=params,
                                           progress=w.progress or False)
        corners = ("all 512 sign corners" if r.n_corners == 512 else
                   f"quick mode: only the {r.n_corners} corners with the smallest App. G "
                   "margin along the path, not all 512")
        w.table(f"time_domain_worst_case_motion_{m}",
                ["joint", "worst max error [rad]", "[counts]", "worst corner", "run ended",
                 "App. G worst is it", "App. G worst's rank"], r.table(),
                caption=f"Motion {m}: worst tracking error over the 7 % model-error corners "
                        "(observer-corrector, Table I gains)",
                notes=[f"{corners}; each the full sampled-data loop (flexible modes, "
                       "quantiser, delay, DAC) for the motion plus 1 s; "
                       f"{r.wall_time_s:.1f} s.",
                       f"{r.safety_stopped} of {r.n_corners} corners ended on a safety stop "
                       "(tracking error beyond the 0.05 rad brake bound, a stopper, or "
                       "divergence); their error is that of the record up to the stop.",
                       "App. G's worst corner along the path (10 Hz, all inputs, 33 "
                       f"instants): {studies._signs_text(r.frequency_signs)}, "
                       f"{r.frequency_margin_db:.2f} dB; rank 1 = it is also the time-domain "
                       "worst for that joint."])
        ax.semilogy(r.corner_frequency_margin_db, r.corner_max_error_rad[:, 1], ".", ms=3)
        stop = np.array([s != "completed" for s in r.corner_status])
        ax.semilogy(r.corner_frequency_margin_db[stop], r.corner_max_error_rad[stop, 1],
                    "rx", ms=4, label="safety stop")
        ax.set_title(f"motion {m}")
        ax.set_xlabel("App. G margin along the path [dB]")
        ax.grid(True, which="both", alpha=0.3)
        cols[f"motion_{m}_app_g_margin_db"] = r.corner_frequency_margin_db
        for j, jn in enumerate(REVOLUTE_JOINTS):
            cols[f"motion_{m}_max_error_rad_{jn}"] = r.corner_max_error_rad[:, j]
    np.atleast_1d(axes)[0].set_ylabel("elbow max error [rad]")
    np.atleast_1d(axes)[0].legend(fontsize=8)
    w.figure("time_domain_worst_case", fig, caption="Per model-error corner: its App. G "
             "(frequency-domain) margin against the elbow's simulated max error.")
    if len({v.size for v in cols.values()}) == 1:
        w.data("time_domain_worst_case", cols)
    w.text(f"Time-domain worst case of motions {', '.join(map(str, TIME_DOMAIN_MOTIONS))}: "
           f"{time.perf_counter() - ts:.1f} s in all.")


def _quiet_meshcat() -> Meshcat:
    """A Meshcat without Drake's ``Meshcat listening for connections at ...`` INFO line
    (the replay is a file; nobody connects to the server)."""
    log = logging.getLogger("drake")
    old = log.level
    log.setLevel(max(logging.WARNING, log.getEffectiveLevel()))
    try:
        return Meshcat()
    finally:
        log.setLevel(old)


#: Replay camera: above the arm's base and oblique (from -y), looking at its reach [m].
REPLAY_CAMERA_M = (0.45, -0.5, 2.3)
REPLAY_TARGET_M = (0.0, 0.0, 0.2)
#: Its vertical field of view [deg]: the 1.3 m reach circle fills about 3/4 of the width.
REPLAY_FOV_DEG = 36.0


def _replay_view(meshcat: Meshcat, cl, r) -> None:
    """Camera above and oblique framing the arm's reach; the reference tool path (orange)
    and the simulated one (blue) as lines, so the replay shows where the arm should go."""
    plant = cl.plant
    ctx = plant.CreateDefaultContext()
    frame = plant.GetFrameByName("end_effector")
    step = max(1, r.t.size // 600)

    def tool_path(q: np.ndarray) -> np.ndarray:
        pts = []
        for qk in q[::step]:
            plant.SetPositions(ctx, qk[:plant.num_positions()])
            pts.append(frame.CalcPoseInWorld(ctx).translation())
        return np.array(pts).T

    meshcat.SetLine("/reference/tool_path", tool_path(r.q_ref), 4.0, Rgba(1.0, 0.5, 0.0, 1.0))
    meshcat.SetLine("/simulated/tool_path", tool_path(r.q), 2.0, Rgba(0.1, 0.3, 1.0, 0.8))
    meshcat.SetCamera(Meshcat.PerspectiveCamera(fov=REPLAY_FOV_DEG))
    meshcat.SetCameraPose(np.array(REPLAY_CAMERA_M), np.array(REPLAY_TARGET_M))


def section_replay(w: ReportWriter, params: ScaraParameters) -> None:
    """3-D replay of motion 7 (Meshcat recording as a self-contained HTML file)."""

    w.heading("3-D replay")
    allowed = os.environ.get("DRAKE_ALLOW_NETWORK")
    if allowed is not None and "meshcat" not in allowed.split(":"):
        w.text(f"Meshcat is disabled (DRAKE_ALLOW_NETWORK={allowed}): no replay written.")
        return

    meshcat = _quiet_meshcat()
    cl = build_closed_loop(outer_loop="observer_corrector", motion=7, meshcat=meshcat,
                           fused=True, plant_params=params)
    viz = cl.diagram.GetSubsystemByName("visualizer")
    viz.StartRecording(False)
    r = simulate(cl)
    viz.StopRecording()
    anim = viz.get_mutable_recording()   # loop the replay so that a reader sees it move
    anim.set_loop_mode(anim.LoopMode.kLoopRepeat)
    anim.set_repetitions(1000)
    viz.PublishRecording()
    _replay_view(meshcat, cl, r)
    path = w.out_dir / "replay_motion_7.html"
    path.write_text(meshcat.StaticHtml())
    w.files.append(path)
    w.link(f"Motion 7 (folded -> extended), observer-corrector, {r.t[-1]:.2f} s replay",
           path.name)


def section_assumptions(w: ReportWriter, params: ScaraParameters) -> None:
    """The modelling assumptions where the report is silent."""
    w.heading("Assumptions where the report is silent")
    w.bullets(ASSUMPTIONS)


SECTIONS: list[Callable[[ReportWriter, ScaraParameters], Any]] = [
    section_parameters,
    section_frfs,
    section_decoupling,
    section_loop_shaping,
    section_time_domain,
    section_vertical,
    section_controllers,
    section_time_domain_worst_case,
    section_replay,
    section_assumptions,
    section_calibrated_twin,
]


@dataclass(frozen=True)
class SectionTiming:
    """Wall and CPU time of one report section (CPU: this process, the machine is shared)."""

    name: str
    wall_s: float
    cpu_s: float

    def __post_init__(self) -> None:
        if not (self.wall_s >= 0 and self.cpu_s >= 0):
            raise ValueError(f"section {self.name!r}: times must be >= 0, got wall "
                             f"{self.wall_s!r} s, cpu {self.cpu_s!r} s")


def _stderr_line(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _start_in_workers(w: ReportWriter) -> None:
    """The controller comparison and the twin's validation (one task each) and ch. 7's
    vertical runs (many) on the shared process pool, started before the first section so
    that they run beside the serial sections (issue 24: on two cores those left one core
    idle); their sections wait for the results. The same numbers as in this process
    (deterministic studies). Only where worker processes are safe and there is more than
    one core."""
    if (os.cpu_count() or 1) < 2 or not processes_are_safe():
        return
    if section_controllers in SECTIONS:     # the longest single task first
        w.controllers = default_executor().submit(studies.compare_controllers, quick=True)
    if section_calibrated_twin in SECTIONS:
        w.twin = default_executor().submit(studies.twin_validation, corners=not w.quick)
    if section_vertical in SECTIONS:
        w.chapter_7 = Chapter7InBackground(quick=w.quick)


def _run_sections(w: ReportWriter, params: ScaraParameters, prog: Callable[[str], None],
                  heartbeat_s: float) -> list[SectionTiming]:
    """Every section into ``w``: a line when each starts and ends, and a heartbeat line
    (elapsed, and done/total where the section's study reports it) every ``heartbeat_s``.
    The comparison of inner laws and ch. 7's vertical runs start first, in worker
    processes (:func:`_start_in_workers`)."""
    timings = []
    _start_in_workers(w)
    for k, section in enumerate(SECTIONS, start=1):
        name = section.__name__.removeprefix("section_")
        label = f"[{k}/{len(SECTIONS)}] {name}"
        prog(f"{label} ...")
        ts, cs = time.perf_counter(), time.process_time()
        with Heartbeat(label, prog, interval_s=heartbeat_s) as hb:
            w.progress = hb
            try:
                section(w, params)
            finally:
                w.progress = None
        t = SectionTiming(name, time.perf_counter() - ts, time.process_time() - cs)
        timings.append(t)
        prog(f"{label} done in {t.wall_s:.1f} s (CPU {t.cpu_s:.1f} s, peak memory "
             f"{peak_memory_mib():.0f} MiB)")
    return timings


def section_run_times(w: ReportWriter, timings: Sequence[SectionTiming]) -> None:
    """The run time and CPU time of every section and the peak memory (issue 24)."""
    w.heading("Run time of this report")
    rows = [[t.name, round(t.wall_s, 1), round(t.cpu_s, 1)] for t in timings]
    rows.append(["all sections", round(sum(t.wall_s for t in timings), 1),
                 round(sum(t.cpu_s for t in timings), 1)])
    w.table("run_times", ["section", "wall [s]", "CPU [s]"], rows,
            caption="Wall-clock and CPU time per section (CPU of this process: on a shared "
                    "machine the wall time also counts other jobs)",
            notes=[f"peak memory (resident) {peak_memory_mib():.0f} MiB"] + (
                [] if w.chapter_7 is None and w.controllers is None and w.twin is None else
                ["vertical, controllers and calibrated_twin ran their studies in worker "
                 "processes started with the report: their rows count this process's wait "
                 "for them, not the workers' time (the ch. 7 and comparison texts state "
                 "theirs)."]))


def run_report(out_dir: str | Path = "scara_drake_report", *, quick: bool = False,
               params: ScaraParameters | None = None,
               echo: Callable[[str], None] | None = None,
               progress: Callable[[str], None] | None = None,
               force: bool = False, heartbeat_s: float = 30.0) -> ReportWriter:
    """Run every report section into ``out_dir`` and return the writer (files it wrote).

    ``out_dir``: a new folder, an empty one or one without files named like the report's
    (:data:`REPORT_WRITES`); with ``force`` those are replaced and other files left alone.
    The report is written into a hidden staging folder beside it and moved in only when
    every section succeeded: a failed run -- an exception, a full disk (reported as an
    OutputError naming ``out_dir``), Ctrl-C, or SIGTERM under the CLI -- leaves ``out_dir``
    as it was and removes the staging folder; one left by a killed run (SIGKILL) is removed
    by the next run into the same parent folder (:func:`scara_drake.outputs.staged_folder`).
    ``progress`` receives a line when each section starts and ends and at least one every
    ``heartbeat_s`` seconds while it runs (default: stderr).  ``echo`` receives the report's
    text as it is made (default: nothing; the CLI echoes it on a terminal).  The writer's
    ``timings`` and ``peak_memory_mib`` say what the run cost. Wall-clock figures are kept
    to the CSVs of :data:`TIMING_CSVS` (and the text of report.md/.html): the other CSVs
    reproduce from run to run.
    Raises :class:`scara_drake.outputs.OutputError` (a ValueError) naming the folder.
    """
    t0 = time.perf_counter()
    target = check_output_folder(out_dir, force=force, writes=REPORT_WRITES,
                                 what="out_dir")
    params = ScaraParameters.nominal() if params is None else params
    prog = progress if progress is not None else _stderr_line
    with staged_folder(target, force=force) as stage:
        w = ReportWriter(stage, quick=quick,
                         echo=echo if echo is not None else (lambda s: None))
        w.timings = _run_sections(w, params, prog, heartbeat_s)
        section_run_times(w, w.timings)
        elapsed = time.perf_counter() - t0
        w.write_markdown(elapsed)
        w.write_html(elapsed)
    w.out_dir = target
    w.files = [target / f.name for f in w.files]
    w.elapsed_s = elapsed
    w.peak_memory_mib = peak_memory_mib()
    return w
