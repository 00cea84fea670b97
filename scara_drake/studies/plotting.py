"""Plotting helpers of the studies: bare Matplotlib figures of Figs. 4.2, 7.3, 7.4 and of
the least-squares accuracy study (eq. 2.5).

:func:`new_figure` is ``plt.subplots`` without pyplot (no global state, any backend); each
``plot_*`` takes the data dict its study returns (:func:`~scara_drake.studies.fig_4_2`,
:func:`~scara_drake.studies.fig_7_3`, :func:`~scara_drake.studies.fig_7_4`,
:func:`~scara_drake.studies.identification_accuracy`) and returns the Figure.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def new_figure(nrows: int = 1, ncols: int = 1, *, figsize=None, constrained_layout=False,
              **kw):
    """``plt.subplots`` without pyplot: a bare Figure (no global state, any backend)."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=figsize, layout="constrained" if constrained_layout else None)
    return fig, fig.subplots(nrows, ncols, **kw)


def plot_fig_4_2(data: dict[str, np.ndarray]):
    """Matplotlib figure of :func:`fig_4_2`'s signals (full run and a zoom, as in the report)."""
    fig, axes = new_figure(2, 1, figsize=(9, 7), constrained_layout=True)
    t = data["t"]
    mid = t[np.argmax(np.abs(data["reference"]))] if t.size else 0.0
    for ax, (lo, hi) in zip(axes, ((t[0], t[-1]), (mid - 0.06, mid + 0.06)), strict=True):
        keep = (t >= lo) & (t <= hi)
        for name, style in (("raw", dict(lw=0.6, color="0.6")),
                            ("lowpass", dict(lw=1.2)), ("observed", dict(lw=1.2)),
                            ("substitute", dict(lw=1.2)),
                            ("true", dict(lw=1.0, color="k", ls="--"))):
            ax.plot(t[keep], data[name][keep], label=name, **style)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("velocity [rad/s]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(ncol=5, fontsize=8)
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
