"""Figures of the studies (matplotlib, Agg canvas, no pyplot state): every axis labelled with its unit.

- :func:`sweep_figure`: quantities against the first axis, one line per combination of the others
  (objective / CoT, max |eigenvalue| with the unit-stability line, contraction, mean speed, the free
  and minimised-over parameters, the fixed point);
- :func:`basin_figure`: the basin slice shaded, falls and non-returns distinguished, the fixed point
  marked (thesis Figs 4.8, 4.9, 5.7);
- :func:`perturb_figure`: section components against the stride number, the fixed point and its
  neighbourhood, the perturbed stride shaded (Figs 5.6, 5.9, 5.10).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from slip_sim.analysis import grid
from slip_sim.analysis.basin import BasinResult, BasinSpec
from slip_sim.analysis.sweep import SweepSpec
from slip_sim.config import ModelConfig

DPI = 110
MAX_LINES = 12


def _save(fig: Figure, path: Path | None) -> Figure:
    FigureCanvasAgg(fig)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=DPI)
    return fig


def _grid(count: int, width: float = 4.2, height: float = 3.0) -> tuple[Figure, list[Axes]]:
    cols = min(3, max(1, count))
    rows = math.ceil(count / cols)
    fig = Figure(figsize=(width * cols, height * rows))
    axes = [fig.add_subplot(rows, cols, i + 1) for i in range(count)]
    return fig, axes


def axis_label(spec: SweepSpec, config: ModelConfig, index: int) -> str:
    axis, kind = spec.axes[index], spec.axis_kinds[index]
    if kind == "key":
        return grid.key_label(config, axis.name)
    return "target " + grid.quantity_label(spec.model, axis.name)


def sweep_figure(spec: SweepSpec, config: ModelConfig, rows: Sequence[Mapping[str, Any]],
                 path: Path | None = None) -> Figure:
    """Quantities against the first axis (one line per combination of the other axes)."""
    model = spec.model
    panels: list[tuple[str, str]] = []  # (column, y label)
    if spec.minimize is not None:
        panels.append(("objective", "min " + grid.quantity_label(model, spec.minimize)))
    panels.append(("max_abs_eigenvalue", grid.quantity_label(model, "max_abs_eigenvalue")))
    if len(spec.section_names) == 2:
        panels.append(("contraction", grid.quantity_label(model, "contraction")))
    fixed_targets = {name for name, _ in spec.targets}  # constant by construction: no panel
    for name in ("cost_of_transport", "mean_speed"):
        if name != spec.minimize and name not in fixed_targets:
            panels.append((name, grid.quantity_label(model, name)))
    if spec.over is not None:
        panels.append((spec.over.name, "optimal " + grid.key_label(config, spec.over.name)))
    panels += [(name, grid.key_label(config, name)) for name in spec.free]
    panels += [(f"fp_{n}", "fixed point " + grid.section_label(model, n)) for n in spec.section_names]
    fig, axes = _grid(len(panels))
    first = spec.axis_column(spec.axes[0], spec.axis_kinds[0])
    others = [spec.axis_column(a, k) for a, k in zip(spec.axes[1:], spec.axis_kinds[1:], strict=True)]
    groups: dict[tuple[float, ...], list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault(tuple(row[c] for c in others), []).append(row)
    keys = sorted(groups)[:MAX_LINES]
    colors = [f"C{i % 10}" for i in range(len(keys))]
    xlabel = axis_label(spec, config, 0)
    for ax, (column, ylabel) in zip(axes, panels, strict=True):
        for key, color in zip(keys, colors, strict=True):
            group = sorted(groups[key], key=lambda r: r["index"])
            xs = np.array([r[first] for r in group], dtype=float)
            ys = np.array([r.get(column, math.nan) if r.get("status") == "ok" else math.nan for r in group],
                          dtype=float)
            stable = np.array([bool(r.get("stable")) for r in group])
            label = ", ".join(f"{c}={v:g}" for c, v in zip(others, key, strict=True)) or None
            ax.plot(xs, ys, "-", color=color, lw=1.2, label=label)
            ax.plot(xs[stable], ys[stable], "o", color=color, ms=3.5)
            ax.plot(xs[~stable], ys[~stable], "o", color=color, ms=3.5, mfc="none")
        if column == "max_abs_eigenvalue":
            ax.axhline(1.0, color="k", lw=0.9, ls="--", label="unit stability |eig| = 1")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.ticklabel_format(axis="y", useOffset=False)
        ax.grid(alpha=0.3)
    _handles, labels = axes[0].get_legend_handles_labels()
    eig_axes = [ax for ax, (c, _) in zip(axes, panels, strict=True) if c == "max_abs_eigenvalue"]
    if eig_axes:
        eig_axes[0].legend(fontsize=7, loc="best")
    elif labels:
        axes[0].legend(fontsize=7, loc="best")
    title = f"{model} {spec.command}: filled = stable (max|eig| < 1), hollow = unstable"
    if spec.targets:
        title += "; at " + ", ".join(f"{name} = {value:g}" for name, value in spec.targets)
    if spec.minimize is not None and spec.over is not None:
        title += f"\nminimum of {spec.minimize} over {spec.over.name}"
        title += " (stable orbits)" if spec.stable_only else ""
    if len(groups) > MAX_LINES:
        title += f" (first {MAX_LINES} of {len(groups)} lines)"
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def basin_figure(spec: BasinSpec, result: BasinResult, path: Path | None = None, *,
                 fell: np.ndarray | None = None) -> Figure:
    """The basin slice: returned (shaded), fell (white), neither (light grey); the fixed point marked."""
    fig = Figure(figsize=(6.4, 5.0))
    ax = fig.add_subplot(1, 1, 1)
    xs, ys = np.array(spec.x.values), np.array(spec.y.values)
    code = np.where(result.mask, 2, 0)
    if fell is not None:
        code = np.where(~result.mask & ~fell, 1, code)
    cmap = ListedColormap(["white", "0.85", "tab:blue"])
    if xs.size > 1 and ys.size > 1:
        ax.pcolormesh(xs, ys, code, cmap=cmap, vmin=0, vmax=2, shading="nearest")
    else:
        ax.scatter(np.repeat(xs[None, :], ys.size, 0).ravel(), np.repeat(ys[:, None], xs.size, 1).ravel(),
                   c=code.ravel(), cmap=cmap, vmin=0, vmax=2, marker="s", edgecolors="k", linewidths=0.3)
    ix, iy = spec.component(spec.x.name), spec.component(spec.y.name)
    fx = grid.internal_to_user(spec.section_in_degrees[ix], spec.center[ix])
    fy = grid.internal_to_user(spec.section_in_degrees[iy], spec.center[iy])
    ax.plot([fx], [fy], "o", color="red", ms=7, mec="k", label="fixed point")
    ax.set_xlabel(grid.section_label(spec.model, spec.x.name))
    ax.set_ylabel(grid.section_label(spec.model, spec.y.name))
    ux, uy = grid.section_unit(spec.model, spec.x.name), grid.section_unit(spec.model, spec.y.name)
    ax.set_title(
        f"{spec.model} basin of attraction (returns within {spec.max_strides} strides)\n"
        f"area {result.area:.4g} ({ux} x {uy}), {100 * result.fraction:.1f} % of the grid", fontsize=9,
    )
    legend = [Patch(color="tab:blue", label="in basin"), Patch(facecolor="white", edgecolor="k", label="falls")]
    if fell is not None:
        legend.insert(1, Patch(color="0.85", label="no return, no fall"))
    ax.legend(handles=[*legend, *ax.get_legend_handles_labels()[0]], fontsize=7, loc="best")
    return _save(fig, path)


def perturb_figure(model: str, names: Sequence[str], rows: Sequence[Mapping[str, Any]], center_user: Sequence[float],
                   radius_user: Sequence[float], at_stride: int, path: Path | None = None,
                   fell_at: int | None = None, title: str = "") -> Figure:
    """Each section component against the stride number after the perturbation."""
    fig, axes = _grid(len(names), width=4.0, height=2.6)
    strides = np.array([r["stride"] for r in rows], dtype=float)
    for ax, name, c, r in zip(axes, names, center_user, radius_user, strict=True):
        values = np.array([row[name] for row in rows], dtype=float)
        ax.axvspan(at_stride - 0.5, at_stride + 0.5, color="orange", alpha=0.3, lw=0, label="perturbed section")
        if math.isfinite(r):
            ax.axhspan(c - r, c + r, color="green", alpha=0.15, lw=0, label="neighbourhood")
        ax.axhline(c, color="green", lw=0.8, ls="--", label="fixed point")
        ax.plot(strides, values, "o-", ms=3, lw=1.0, color="C0")
        if fell_at is not None:
            ax.axvline(fell_at, color="red", lw=1.0, label=f"fell in stride {fell_at}")
        ax.set_xlabel("stride number")
        ax.set_ylabel(grid.section_label(model, name))
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="best")
    what = f" ({title} at stride {at_stride})" if title else ""
    fig.suptitle(f"{model}: response to a perturbation of the fixed point{what}", fontsize=10)
    return _save(fig, path)
