"""Figures of the fold-angle UQ study (matplotlib ``Figure`` objects, no pyplot, no backend
switch: importing this module changes no global state)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from . import io

__all__ = ["plot_band", "plot_sobol", "plot_mc_hist", "BAND_COLOURS"]

#: Opaque fills, so that the legend patch shows exactly the colour seen on the plot.
BAND_COLOURS = {"q": "#c6dbef", "sd": "#fdae6b", "median": "#08306b", "mean": "#a63603"}


def plot_band(band, path) -> object:
    """Fold angle vs target gel thickness: 5-95 % band, mean +/- sd, median and mean."""
    b = band.to_frame().reset_index()
    sv = b[band.sweep_name].to_numpy(dtype=float)
    qcols = [c for c in b.columns if c.startswith("q")]
    fig = Figure(figsize=(5.5, 3.8), layout="constrained")
    ax = fig.add_subplot()
    handles = []
    if len(qcols) >= 3:
        lo, hi = f"{qcols[0]}", f"{qcols[-1]}"
        ax.fill_between(sv, b[lo], b[hi], color=BAND_COLOURS["q"], lw=0)
        handles.append(Patch(color=BAND_COLOURS["q"],
                             label=f"{lo[1:]}-{hi[1:]} % predictive band"))
    ax.fill_between(sv, b["mean"] - b["sd"], b["mean"] + b["sd"], color=BAND_COLOURS["sd"],
                    lw=0)
    handles.append(Patch(color=BAND_COLOURS["sd"], label="mean +/- sd"))
    if len(qcols) >= 3:
        (h,) = ax.plot(sv, b[qcols[len(qcols) // 2]], "-", color=BAND_COLOURS["median"],
                       label="median")
        handles.append(h)
    (h,) = ax.plot(sv, b["mean"], "--", color=BAND_COLOURS["mean"], label="mean")
    handles.append(h)
    ax.set_xlabel("target gel thickness h_gel (mm)")
    ax.set_ylabel("fold angle (deg)")
    ax.set_title(f"{band.n} runs per thickness (printing + material scatter)", fontsize=9)
    ax.legend(handles=handles, fontsize=8)
    io.save_figure(fig, path, dpi=110)
    return path


def plot_sobol(res, path) -> object:
    """First-order (S1) and total (ST) Sobol indices, PCE (primary) and Saltelli (check)."""
    f = res.indices_frame()
    x = np.arange(len(f))
    fig = Figure(figsize=(10, 3.6), layout="constrained")
    axs = fig.subplots(1, 2, sharey=True)
    for ax, idx in zip(axs, ("S1", "ST"), strict=True):
        ax.bar(x - 0.2, f[f"pce_{idx}"], 0.4, yerr=f[f"pce_{idx}_ci"],
               label=f"PCE ({res.pce.n_evals} runs)", capsize=3, color="C0")
        ax.bar(x + 0.2, f[f"saltelli_{idx}"], 0.4, yerr=f[f"saltelli_{idx}_ci"],
               label=f"Saltelli check ({res.saltelli.n_evals} runs)", capsize=3, color="C1")
        ax.set_xticks(x, f["input"], rotation=30)
        ax.set_title(f"{idx} (bars: 95 % CI)")
    axs[0].set_ylabel("share of the fold-angle variance")
    axs[0].legend(fontsize=8)
    io.save_figure(fig, path, dpi=110)
    return path


def plot_mc_hist(res, path) -> object:
    """Histogram of the Monte Carlo fold angles."""
    y = np.asarray(res.mc_eval.outputs, dtype=float)
    fig = Figure(figsize=(5, 3.5), layout="constrained")
    ax = fig.add_subplot()
    ax.hist(y[np.isfinite(y)], bins=30, color="C0", alpha=0.8)
    ax.set_xlabel("fold angle (deg)")
    ax.set_ylabel("number of runs")
    ax.set_title(f"Monte Carlo, n = {res.mc.n} ({res.mc.n_failed} failed)", fontsize=9)
    io.save_figure(fig, path, dpi=110)
    return path
