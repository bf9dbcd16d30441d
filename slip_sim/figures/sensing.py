"""Figure of a run from sensors (matplotlib, Agg canvas, no pyplot state).

- :func:`observation_figure` (``slip-analyze sensed --figure FILE``): the state estimator's observation
  against the truth over a stretch of ticks (:class:`~slip_sim.analysis.sensing.ObservationTrace`):
  trunk pitch, left leg angle and forward hip speed against time, the true stance phases shaded per leg
  and the ticks where the estimated stance leg is wrong marked (docs/sensing.md).
- :func:`settling_figure` (``slip-analyze sensed --settling FILE``): the stride mean speed of runs from the
  truth and from sensors (:func:`~slip_sim.analysis.sensing.settling`), and how far each estimated liftoff
  is from the true one.

Angles are radians inside, degrees on the figure (the labels say so).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from slip_msgs_py.markers import LEFT_COLOR, RIGHT_COLOR
from slip_sim.analysis.sensing import SETTLING_WINDOW, ObservationTrace, SettlingRun

DPI = 120
TRUE_COLOR = (0.1, 0.1, 0.1)
ESTIMATE_COLOR = (0.85, 0.33, 0.1)
STANCE_COLORS = {"left": LEFT_COLOR, "right": RIGHT_COLOR}
#: (observed quantity, axis label, scale from SI to the plotted unit, unit of the error in the legend)
PANELS = (("alpha", "trunk pitch alpha (deg)", 180.0 / math.pi, "deg"),
          ("phi_l", "left leg angle phi_l (deg)", 180.0 / math.pi, "deg"),
          ("x_dot", "forward hip speed x_dot (m/s)", 1.0, "m/s"))


def _stance_spans(time: np.ndarray, stance: tuple[str | None, ...]) -> list[tuple[float, float, str]]:
    """(start, end, leg) of each stretch of ticks with the same stance leg."""
    spans: list[tuple[float, float, str]] = []
    start = 0
    for i in range(1, len(stance) + 1):
        if i == len(stance) or stance[i] != stance[start]:
            leg = stance[start]
            if leg is not None:
                end = float(time[i]) if i < len(time) else float(time[-1])
                spans.append((float(time[start]), end, leg))
            start = i
    return spans


def observation_figure(trace: ObservationTrace, path: Path | None = None, title: str = "") -> Figure:
    """Estimated (the layers' input) against true trunk pitch, left leg angle and hip speed."""
    fig = Figure(figsize=(8.0, 7.2))
    FigureCanvasAgg(fig)
    axes: list[Axes] = [fig.add_subplot(len(PANELS), 1, i + 1) for i in range(len(PANELS))]
    spans = _stance_spans(trace.time, trace.true_stance)
    wrong = np.array([e != t for e, t in zip(trace.estimated_stance, trace.true_stance, strict=True)], dtype=bool)
    legs = [Patch(color=STANCE_COLORS[leg], alpha=0.3, label=f"{leg} stance (true)") for leg in ("left", "right")]
    for ax, (name, label, scale, unit) in zip(axes, PANELS, strict=True):
        for start, end, leg in spans:
            ax.axvspan(start, end, color=STANCE_COLORS[leg], alpha=0.12, lw=0)
        true, estimated = trace.true[name] * scale, trace.estimated[name] * scale
        error = estimated - true
        rms = float(np.sqrt(np.mean(error**2))) if len(error) else math.nan
        ax.plot(trace.time, true, color=TRUE_COLOR, lw=1.4, label="truth")
        ax.plot(trace.time, estimated, color=ESTIMATE_COLOR, lw=0.9, label=f"estimate (RMS error {rms:.3g} {unit})")
        if wrong.any():
            ax.plot(trace.time[wrong], estimated[wrong], "x", color=ESTIMATE_COLOR, ms=4,
                    label="estimated stance leg wrong")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        handles = ax.get_legend_handles_labels()[0] + (legs if ax is axes[0] else [])
        ax.legend(handles=handles, loc="best", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    if title:
        axes[0].set_title(title, fontsize=10)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=DPI)
    return fig


#: the runs of :func:`slip_sim.analysis.sensing.settling` in order: their colours and line styles
SETTLING_STYLES = ((TRUE_COLOR, "-"), ((0.8, 0.1, 0.1), "-"), ((0.1, 0.45, 0.8), "--"), ((0.2, 0.6, 0.2), ":"))


def settling_figure(runs: tuple[SettlingRun, ...], path: Path | None = None, title: str = "") -> Figure:
    """Top: the true stride mean speed of each run against the stride, the spread over
    :data:`SETTLING_WINDOW` in the legend. Bottom: the estimated minus the true liftoff instant (ms) of each
    run from sensors, per liftoff."""
    fig = Figure(figsize=(8.0, 6.4))
    FigureCanvasAgg(fig)
    top, bottom = fig.add_subplot(2, 1, 1), fig.add_subplot(2, 1, 2)
    first, last = SETTLING_WINDOW
    top.axvspan(first - 0.5, last + 0.5, color=(0.5, 0.5, 0.5), alpha=0.12, lw=0)
    for run, (color, style) in zip(runs, SETTLING_STYLES, strict=False):
        strides = np.arange(1, len(run.mean_speeds) + 1)
        top.plot(strides, run.mean_speeds, style, color=color, lw=1.2,
                 label=f"{run.label}: spread {run.spread():.3f} m/s over strides {first}-{last}")
        if len(run.liftoff_errors):
            bottom.plot(np.arange(1, len(run.liftoff_errors) + 1), run.liftoff_errors * 1e3, style, color=color,
                        lw=1.0, marker=".", ms=3, label=run.label)
    top.set_xlabel("stride")
    top.set_ylabel("stride mean speed (m/s)")
    top.legend(loc="best", fontsize=8)
    bottom.set_xlabel("liftoff")
    bottom.set_ylabel("estimated - true liftoff (ms)")
    bottom.legend(loc="best", fontsize=8)
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    if title:
        top.set_title(title, fontsize=10)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=DPI)
    return fig
