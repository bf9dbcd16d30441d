"""Figure of basin-volume studies (:mod:`slip_sim.analysis.basin_volume`): the estimated fraction of the
box that returns against the number of samples N, with its Wilson 95 % band (the convergence), and the
distribution of the strides to return, one line per configuration; and a study's 2-D cuts next to the
projections of its samples (:mod:`slip_sim.analysis.basin_cuts`)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from slip_sim.analysis.basin_cuts import Cut
from slip_sim.analysis.basin_volume import VolumeResult

DPI = 110


def volume_figure(results: Sequence[tuple[str, VolumeResult]], path: Path | None = None) -> Figure:
    """(left) fraction returned vs N, log N, 95 % band; (right) strides-to-return histogram (share of N)."""
    fig = Figure(figsize=(11.0, 4.2))
    FigureCanvasAgg(fig)
    conv, times = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    for label, result in results:
        ns = [c.n for c in result.convergence]
        line, = conv.plot(ns, [100 * c.fraction for c in result.convergence], marker=".", label=label)
        conv.fill_between(ns, [100 * c.low for c in result.convergence], [100 * c.high for c in result.convergence],
                          color=line.get_color(), alpha=0.18, linewidth=0)
        if result.return_times:
            strides = sorted(result.return_times)
            share = [100 * result.return_times[k] / result.estimate.n for k in strides]
            times.step(strides, share, where="mid", color=line.get_color(), label=label)
    conv.set_xscale("log", base=2)
    conv.set_xlabel("samples N (-)")
    conv.set_ylabel("share of the box that returns (%)")
    conv.set_title("convergence, Wilson 95 % band")
    conv.grid(True, alpha=0.3)
    times.set_xlabel("strides to return (-)")
    times.set_ylabel("samples (% of N)")
    times.set_title("return-time distribution")
    times.grid(True, alpha=0.3)
    if results:
        conv.legend(fontsize=7)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=DPI)
    return fig


def cuts_figure(title: str, views: Sequence[tuple[Cut, Cut]], path: Path | None = None) -> Figure:
    """One row per pair of components: (left) the cut through the fixed point, returned cells filled;
    (right) the projection of the samples, the share that returns per cell, with the cut's edge drawn on it."""
    fig = Figure(figsize=(10.0, 4.0 * max(1, len(views))))
    FigureCanvasAgg(fig)
    for row, (cut, projection) in enumerate(views):
        left, right = fig.add_subplot(len(views), 2, 2 * row + 1), fig.add_subplot(len(views), 2, 2 * row + 2)
        left.pcolormesh(cut.x, cut.y, cut.returned, cmap="Greens", vmin=0.0, vmax=1.25, shading="nearest")
        left.set_title(f"cut through the fixed point: {100 * cut.share:.1f} % of {cut.samples} return", fontsize=9)
        top = float(np.nanmax(projection.returned)) if np.isfinite(projection.returned).any() else 1.0
        mesh = right.pcolormesh(projection.x, projection.y, projection.returned, cmap="viridis", vmin=0.0,
                                vmax=max(top, 0.01), shading="nearest")
        fig.colorbar(mesh, ax=right, label="share of the samples in the cell that return (-)")
        if 0.0 < cut.returned.mean() < 1.0:
            right.contour(cut.x, cut.y, cut.returned, levels=[0.5], colors="white", linewidths=1.0)
        right.set_title(f"projection of {projection.samples} samples: {100 * projection.share:.1f} % return "
                        "(white: the cut's edge)", fontsize=9)
        for axes in (left, right):
            axes.plot([cut.center[0]], [cut.center[1]], marker="+", color="red", markersize=10)
            axes.set_xlabel(cut.x_name)
            axes.set_ylabel(cut.y_name)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=DPI)
    return fig
