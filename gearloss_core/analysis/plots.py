"""Plots: loss maps (paper Fig. 3), loss breakdown at one operating point (paper Fig. 4).

matplotlib is an optional dependency (extra ``plot``); it is imported only when a plot is made.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np

from ..chain import LossMap
from ..extras import require
from ..evaluation.powerflow import PowerFlowResult
from ..gearbox.transmission_data import gear_label

from ..units import RPM


def _pyplot():
    """matplotlib.pyplot on the Agg backend; MissingExtraError (install gearloss[plot]) if
    matplotlib is not installed."""
    matplotlib = require("matplotlib", "plots")
    matplotlib.use("Agg")
    return require("matplotlib.pyplot", "plots")


def _save(plt, fig, path, title: str) -> Path:
    if title:
        fig.suptitle(title, fontsize=10)
    path = Path(path)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def plot_loss_maps(maps: Sequence[LossMap], path: str | Path, title: str = "") -> Path:
    """Heat maps of total loss over input speed × input torque, one panel per gear (Fig. 3)."""
    plt = _pyplot()
    n = len(maps)
    cols = min(4, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.0 * rows), squeeze=False,
                             constrained_layout=True)
    vmax = max(float(np.nanmax(m.total_loss)) for m in maps)
    for ax, m in zip(axes.flat, maps):
        im = ax.pcolormesh(m.input_speeds / RPM, m.input_torques, m.total_loss.T / 1e3,
                           shading="gouraud", vmin=0, vmax=vmax / 1e3, cmap="viridis")
        if np.nanmax(m.total_loss) > 0:
            cs = ax.contour(m.input_speeds / RPM, m.input_torques, m.total_loss.T / 1e3,
                            levels=6, colors="w", linewidths=0.6)
            ax.clabel(cs, fontsize=6, fmt="%.2f")
        else:  # direct drive: nothing meshes under load
            ax.text(0.5, 0.5, "no load-dependent loss\n(direct drive)", color="w",
                    ha="center", va="center", transform=ax.transAxes, fontsize=8)
        ax.set_title(f"G{gear_label(m.gear)}  max {np.nanmax(m.total_loss) / 1e3:.2f} kW",
                     fontsize=9)
        ax.set_xlabel("input speed [rpm]", fontsize=8)
        ax.set_ylabel("input torque [N·m]", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    fig.colorbar(im, ax=axes, label="total mechanical loss [kW]", shrink=0.8)
    return _save(plt, fig, path, title)


def plot_breakdown(results: Sequence[PowerFlowResult], path: str | Path, title: str = "") -> Path:
    """Loss breakdown per gear at one operating point, like paper Fig. 4: (a) total by stage,
    (b) meshes vs bearings, (c) external (sun–planet) vs internal (ring–planet) meshes."""
    plt = _pyplot()
    labels = [f"G{gear_label(r.gear)}" for r in results]
    x = np.arange(len(results))
    fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True, constrained_layout=True)
    bottom = np.zeros(len(results))
    for k, name in enumerate(r.name for r in results[0].stages):
        vals = np.array([r.stages[k].total_w[0] for r in results])
        axes[0].bar(x, vals, bottom=bottom, label=name)
        bottom += vals
    spin = np.array([r.load_independent_loss[0] for r in results])
    if np.any(spin > 0):  # scope "total": the load-independent losses on top, hatched
        axes[0].bar(x, spin, bottom=bottom, label="load-independent", color="0.8", hatch="//")
    axes[0].set_ylabel("loss [W]")
    axes[0].set_title("(a) total, by stage" + (" + load-independent (drag, no-load, seals)"
                                                 if np.any(spin > 0) else ""), fontsize=9)
    axes[0].legend(fontsize=8, ncol=4)
    w = 0.38
    mesh = np.array([r.mesh_loss[0] for r in results])
    bear = np.array([r.bearing_loss[0] for r in results])
    axes[1].bar(x - w / 2, mesh, w, label="gear meshes")
    axes[1].bar(x + w / 2, bear, w, label="planet bearings")
    axes[1].set_ylabel("loss [W]")
    axes[1].set_title("(b) gear meshes vs bearings", fontsize=9)
    axes[1].legend(fontsize=8)
    ext = np.array([r.external_mesh_loss[0] for r in results])
    inte = np.array([r.internal_mesh_loss[0] for r in results])
    axes[2].bar(x - w / 2, ext, w, label="external (sun–planet)")
    axes[2].bar(x + w / 2, inte, w, label="internal (ring–planet)")
    axes[2].set_ylabel("loss [W]")
    axes[2].set_title("(c) external vs internal meshes", fontsize=9)
    axes[2].legend(fontsize=8)
    axes[2].set_xticks(x, labels)
    return _save(plt, fig, path, title)
