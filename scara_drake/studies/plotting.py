"""Plotting helpers of the studies: bare Matplotlib figures of Figs. 4.2, 7.3, 7.4 and of
the least-squares accuracy study (eq. 2.5).

:func:`new_figure` is ``plt.subplots`` without pyplot (no global state, any backend); each
``plot_*`` takes the data dict its study returns (:func:`~scara_drake.studies.fig_4_2`,
:func:`~scara_drake.studies.fig_7_3`, :func:`~scara_drake.studies.fig_7_4`,
:func:`~scara_drake.studies.identification_accuracy`) and returns the Figure.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..analysis.margins import plot_bode, plot_nyquist, plot_sensitivity


def new_figure(nrows: int = 1, ncols: int = 1, *, figsize=None, constrained_layout=False,
              **kw):
    """``plt.subplots`` without pyplot: a bare Figure (no global state, any backend)."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=figsize, layout="constrained" if constrained_layout else None)
    return fig, fig.subplots(nrows, ncols, **kw)


def plot_fig_4_2(data: dict[str, np.ndarray]):
    """Matplotlib figure of :func:`fig_4_2`'s signals: the full run, a zoom around the peak
    velocity, and each estimate minus the true velocity (where the curves, on top of each
    other above, differ: the observed and the substitute velocity agree within a few
    mrad/s)."""
    fig, axes = new_figure(3, 1, figsize=(9, 10), constrained_layout=True)
    t = data["t"]
    mid = t[np.argmax(np.abs(data["reference"]))] if t.size else 0.0
    styles = (("raw", dict(lw=0.6, color="0.6")), ("lowpass", dict(lw=1.2, color="C0")),
              ("observed", dict(lw=2.4, color="C1", alpha=0.8)),
              ("substitute", dict(lw=1.0, color="C2", ls="-.")))
    for ax, (lo, hi) in zip(axes[:2], ((t[0], t[-1]), (mid - 0.06, mid + 0.06)), strict=True):
        keep = (t >= lo) & (t <= hi)
        for name, style in (*styles, ("true", dict(lw=1.0, color="k", ls="--"))):
            ax.plot(t[keep], data[name][keep], label=name, **style)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("velocity [rad/s]")
        ax.grid(True, alpha=0.3)
    for name, style in styles[1:]:
        axes[2].plot(t, data[name] - data["true"], label=f"{name} - true", **style)
    err = np.concatenate([data[n] - data["true"] for n in ("observed", "substitute")])
    lim = 1.5 * float(np.max(np.abs(err))) if err.size and np.any(err) else 1.0
    axes[2].set_ylim(-lim, lim)
    axes[2].set_xlabel("time [s]")
    axes[2].set_ylabel("estimate - true [rad/s]")
    axes[2].grid(True, alpha=0.3)
    axes[2].legend(ncol=3, fontsize=11)
    axes[2].set_title("error of each estimate (y range: observed and substitute; the "
                      "lowpass leaves it)")
    axes[0].legend(ncol=5, fontsize=11)
    axes[0].set_title("Fig. 4.2: shoulder velocity signals, Table 4.1 motion, 7 % model")
    axes[1].set_title("zoom around peak velocity")
    return fig


def plot_fig_7_3(data: dict[str, Any]):
    """Matplotlib figure of :func:`fig_7_3`'s data (error and estimate, as the report)."""
    fig, (ax1, ax2) = new_figure(2, 1, figsize=(8, 6), sharex=True, constrained_layout=True)
    for label, c in data["cases"].items():
        n = min(data["t"].size, c["error_m"].size)
        ax1.plot(data["t"][:n], c["error_m"][:n], label=label, lw=1)
        ax2.plot(data["t"][:n], c["mass_kg"][:n], label=label, lw=1)
    ax1.set_ylabel("error z - z_ref [m]")
    ax1.set_title("Fig. 7.3: MRAC, 0.01 m step, influence of the friction parameters")
    ax1.legend()
    ax2.set_ylabel("mass estimate [kg]")
    ax2.set_xlabel("time [s]")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    return fig


def plot_fig_7_4(data: dict[str, Any]):
    """Matplotlib figure of :func:`fig_7_4`'s errors [counts] against time [ms]."""
    fig, ax = new_figure(figsize=(8, 4), constrained_layout=True)
    for name, e in data["errors_counts"].items():
        n = min(e.size, data["t"].size)
        ax.plot(1e3 * data["t"][:n], e[:n], label=name, lw=1)
    ax.set_xlabel("time [ms]")
    ax.set_ylabel("error [counts]")
    ax.set_title("Fig. 7.4: PD versus adaptive control, 90 mm/s")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return fig


def plot_identification_accuracy(data: dict[str, Any]):
    """Matplotlib figure of :func:`identification_accuracy`: three log-log panels."""
    fig, axes = new_figure(1, 3, figsize=(13, 4), constrained_layout=True)
    panels = (("noise", "torque noise [fraction of peak torque]", "4e6 counts/rev, 2 periods"),
              ("resolution", "encoder resolution [counts/rev]", "1 % noise, 2 periods"),
              ("periods", f"excitation length [periods of {1 / data['base_hz']:g} s]",
               "1 % noise, 4e6 counts/rev"))
    for ax, (key, xlabel, title) in zip(axes, panels, strict=True):
        d = data[key]
        x = np.where(d["values"] > 0, d["values"], np.nan)
        for name, style in (("large", "o-"), ("small", "s--")):
            ax.loglog(x, np.maximum(d[name], 1e-9), style,
                      label="a1, a2, a5, a6" if name == "large" else "a3, a4")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("relative error (rms over seeds)")
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend()
    fig.suptitle("Least-squares base parameters (eq. 2.5): accuracy against noise, "
                 "quantisation and excitation length")
    return fig


def refine_grid_for_plot(freqs_hz: np.ndarray, L: np.ndarray,
                         evaluate: Callable[[np.ndarray], np.ndarray], *,
                         max_step: float = 0.03, window: float = 4.0, passes: int = 4,
                         max_new: int = 4000) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies and curves ``L[f, j]`` refined so that the Nyquist curves are smooth
    where they are plotted: each pass gives every interval whose chord in the complex
    plane exceeds ``max_step`` within ``window`` of -1 log-spaced points, evaluated by
    ``evaluate(f) -> L[f, j]`` (the resonance loops, polygons on the analysis grid).
    Keeps every point of ``freqs_hz``; at most ``max_new`` points are added."""
    f = np.asarray(freqs_hz, dtype=float)
    L2 = np.asarray(L).reshape(f.size, -1)
    if f.ndim != 1 or f.size < 2 or np.any(np.diff(f) <= 0):
        raise ValueError(f"freqs_hz must be increasing with at least 2 points, got {f!r}")
    if not (max_step > 0 and window > 0):
        raise ValueError(f"max_step and window must be positive, got {max_step!r}, "
                         f"{window!r}")
    added = 0
    for _ in range(int(passes)):
        chord = np.max(np.abs(np.diff(L2, axis=0)), axis=1)
        near = np.min(np.minimum(np.abs(L2[:-1] + 1), np.abs(L2[1:] + 1)), axis=1) < window
        bad = np.flatnonzero((chord > max_step) & near)
        if bad.size == 0 or added >= max_new:
            break
        new = np.concatenate([np.geomspace(f[k], f[k + 1], int(min(
            np.ceil(chord[k] / max_step), 50)) + 2)[1:-1] for k in bad])
        new = new[:max_new - added]
        added += new.size
        Ln = np.asarray(evaluate(new)).reshape(new.size, -1)
        order = np.argsort(np.concatenate([f, new]), kind="stable")
        f = np.concatenate([f, new])[order]
        L2 = np.concatenate([L2, Ln])[order]
    return f, L2


def plot_loops(title: str, loops: dict[str, tuple[np.ndarray, np.ndarray]],
               joints: tuple[str, ...] = ("shoulder", "elbow", "wrist"),
               limit_db: float = 6.0):
    """The loop figures of Tables I.1-I.3: Bode, |S| and |T| per joint (columns) and
    configuration (colours), and the Nyquist plots.  ``loops[name] = (freqs_hz, L)`` with
    ``L[f, j]`` joint j's open loop.  Returns ``(bode_figure, nyquist_figure)``."""
    from matplotlib.lines import Line2D

    fig, axes = new_figure(3, len(joints), figsize=(13, 10), constrained_layout=True)
    fign, axn = new_figure(1, len(joints), figsize=(13, 4.8), constrained_layout=True)
    for k, (name, (f, L)) in enumerate(loops.items()):
        color = f"C{k}"
        for j in range(len(joints)):
            plot_bode(axes[0, j], axes[1, j], f, L[:, j], label=name, color=color)
            plot_sensitivity(axes[2, j], f, L[:, j], label=name, color=color,
                             limit_db=limit_db if k == 0 else None)
            plot_nyquist(axn[j], L[:, j], label=name, color=color,
                         ms_circle_db=limit_db if k == 0 else None)
    for j, jn in enumerate(joints):
        axes[0, j].set_title(jn, fontsize=13)
        axes[2, j].set_ylabel("|S| solid, |T| dashed [dB]")
        axes[2, j].set_ylim(-60, 12)
        axn[j].set_title(jn, fontsize=13)
        axn[j].set_xlim(-3, 1)
        axn[j].set_ylim(-2, 2)
    handles = [Line2D([], [], color=f"C{k}", label=n) for k, n in enumerate(loops)]
    styles = [Line2D([], [], color="k", label="|S| (solid)"),
              Line2D([], [], color="k", ls="--", label="|T| (dashed)"),
              Line2D([], [], color="k", ls=":", label=f"{limit_db:g} dB limit on |S|")]
    fig.suptitle(title, fontsize=13)
    fig.legend(handles=handles + styles, loc="outside lower center",
               ncol=len(handles) + len(styles), fontsize=12)
    marks = [Line2D([], [], color="k", ls="--", alpha=0.5, label="negative frequencies"),
             Line2D([], [], color="r", marker="+", ls="", ms=10, label="critical point -1"),
             Line2D([], [], color="r", ls=":", label=f"|S| = {limit_db:g} dB circle "
                    f"(radius {10 ** (-limit_db / 20):.2f})")]
    fign.legend(handles=handles + marks, loc="outside lower center",
                ncol=len(handles) + len(marks), fontsize=11)
    return fig, fign
