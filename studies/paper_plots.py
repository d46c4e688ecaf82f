"""Figures of the paper reproduction (matplotlib ``Figure`` objects: no pyplot, no backend
switch at import)."""

from __future__ import annotations

import numpy as np
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure

from . import data, io

__all__ = ["plot_thickness", "plot_deformed"]


def plot_thickness(result, path) -> object:
    """Fold angle vs gel thickness (left) and vs PDMS thickness (right), model defaults.

    Left: curves at the target h_pdms (0.4 mm) and at the printed samples' mean h_pdms; the
    samples as foldq at their own (h_gel, h_pdms) and as the experimental angles (sample 2
    measured, the others reconstructed from Table 2), each labelled with its h_pdms.
    """
    fig = Figure(figsize=(9.0, 3.6), layout="constrained")
    axs = fig.subplots(1, 2)
    sw, t2 = result.sweeps, result.table2
    exp = dict(zip(range(1, 6), data.theta_exp(), strict=True))
    ax = axs[0]
    for kind, style in (("h_gel", ":"), ("h_gel@printed", "-")):
        s = sw[sw["kind"] == kind]
        if len(s):
            ax.plot(s["h_gel"], s["theta"], style, color="k", lw=1.2,
                    label=f"foldq, h_pdms = {s['h_pdms'].iloc[0]:.3g} mm")
    ax.plot(t2["h_gel"], t2["theta_avg"], "o", color="C0",
            label="foldq at each sample's own h_pdms")
    meas = t2["sample"] == 2
    t_exp = np.array([exp[int(k)] for k in t2["sample"]])
    ax.plot(t2["h_gel"][meas], t_exp[meas.to_numpy()], "s", color="C3",
            label="measured (sample 2)")
    ax.plot(t2["h_gel"][~meas], t_exp[~meas.to_numpy()], "s", mfc="none", color="C3",
            label="experimental, reconstructed from Table 2")
    for (_, r), te in zip(t2.iterrows(), t_exp, strict=True):
        ax.annotate(f"{int(r['sample'])} ({r['h_pdms']:.2f})",
                    (r["h_gel"], max(te, r["theta_avg"])),
                    fontsize=7, xytext=(3, 4), textcoords="offset points")
    ax.set_xlabel("gel thickness h_gel (mm)")
    ax.set_ylabel("fold angle (deg)")
    ax.set_title("samples labelled: number (h_pdms in mm)", fontsize=8)
    ax.legend(fontsize=6)
    ax = axs[1]
    s = sw[sw["kind"] == "h_pdms"]
    ax.plot(s["h_pdms"], s["theta"], "-", color="k", lw=1.2,
            label=f"foldq, h_gel = {s['h_gel'].iloc[0]:.3g} mm" if len(s) else None)
    ax.axhline(data.THETA_T, color="C3", lw=0.8, ls=":", label="paper theta_t at the target")
    ax.set_xlabel("PDMS thickness h_pdms (mm)")
    ax.set_ylabel("fold angle (deg)")
    ax.legend(fontsize=6)
    io.save_figure(fig, path, dpi=90)
    return path


def plot_deformed(results: dict, path) -> object:
    """Deformed hinges (full strip by mirror symmetry) coloured by vertical displacement."""
    fig = Figure(figsize=(4.2 * len(results), 3.2), layout="constrained")
    axs = np.atleast_1d(fig.subplots(1, len(results)))
    for ax, (title, res) in zip(axs, results.items(), strict=True):
        m = res.hmesh.mesh
        nv = m.p.shape[1]
        x = res.doflocs[:, :nv] + res.displacement[:, :nv]
        uy = res.displacement[1, :nv]
        polys, vals = [], []
        for sign in (1.0, -1.0):
            xy = np.vstack([sign * x[0], x[1]])
            polys += [xy[:, t].T for t in m.t.T]
            vals += list(uy[m.t].mean(axis=0))
        pc = PolyCollection(polys, array=np.asarray(vals), cmap="viridis", edgecolors="none")
        ax.add_collection(pc)
        ax.autoscale()
        ax.set_aspect("equal")
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
        ax.set_title(f"{title}: fold angle {res.angle_deg:.1f} deg", fontsize=9)
        fig.colorbar(pc, ax=ax, label="vertical displacement u_y (mm)", shrink=0.8)
    io.save_figure(fig, path, dpi=80)
    return path
