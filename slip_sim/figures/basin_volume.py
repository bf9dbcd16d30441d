"""Figure of basin-volume studies (:mod:`slip_sim.analysis.basin_volume`): the estimated fraction of the
box that returns against the number of samples N, with its Wilson 95 % band (the convergence), and the
distribution of the strides to return, one line per configuration."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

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
