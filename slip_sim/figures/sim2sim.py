"""Figure of the sim-to-sim table (``slip-analyze sim2sim --figure``; matplotlib, Agg canvas): one panel
per configuration, each plant's mean speed stride by stride, a cross where a run fell."""

from __future__ import annotations

from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from slip_sim.analysis.sim2sim import Sim2SimTable

DPI = 110


def sim2sim_figure(table: Sim2SimTable, path: Path) -> Path:
    configs = list(dict.fromkeys(row.config for row in table.rows))
    plants = list(dict.fromkeys(row.plant for row in table.rows))
    fig = Figure(figsize=(4.2 * len(configs), 3.6), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(configs), squeeze=False, sharey=True)[0]
    for ax, config in zip(axes, configs, strict=True):
        for row in table.rows:
            if row.config != config:
                continue
            color = f"C{plants.index(row.plant) % 10}"
            strides = range(1, len(row.speeds) + 1)
            ax.plot(strides, row.speeds, ".-", color=color, ms=3, lw=1, label=row.plant)
            if row.fall:
                ax.plot([len(row.speeds) + 1], [row.speeds[-1] if row.speeds else 0.0], "x", color=color, ms=9)
        ax.set_title(Path(config).name, fontsize=10)
        ax.set_xlabel("stride")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("mean speed per stride (m/s)")
    axes[0].legend(fontsize=8, loc="best")
    fig.suptitle("one control stack, three plants (x: fell)", fontsize=11)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path
