"""The thesis's figures drawn from their recipes' data (:mod:`slip_sim.analysis.thesis_figures`), with the
thesis's axes, reference lines and shaded biological regions (matplotlib, Agg canvas, no pyplot state).

:data:`DRAWERS` maps each figure number to its drawing (``(data, figure) -> None``); :func:`draw` writes
a recipe's PNG (what :func:`slip_sim.analysis.thesis_figures.make_figures` calls per figure).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle

from slip_sim.analysis import thesis_figures as tf
from slip_sim.analysis.thesis_figures import Data, Recipe

Draw = Callable[[Data, Figure], None]

DPI = 110
STABLE_SHADE = "#d8ecd8"


def _stable_band(ax: Axes) -> None:
    ax.axhspan(0, 1, color=STABLE_SHADE, zorder=0, label="stable (max|eig| < 1)")
    ax.axhline(1, color="k", lw=0.8, ls="--")


def _bio_band(ax: Axes, label: bool = True) -> None:
    ax.axvspan(*tf.BIO_STIFFNESS, color="0.88", zorder=0, label="biological k_rel 7-27" if label else None)


def _cot_axes(ax: Axes, title: str) -> None:
    ax.add_patch(Rectangle(
        (tf.BIO_STIFFNESS[0], tf.BIO_COT[0]), tf.BIO_STIFFNESS[1] - tf.BIO_STIFFNESS[0], tf.BIO_COT[1] - tf.BIO_COT[0],
        color="0.85", zorder=0, label="biological: k_rel 7-27, CoT 0.09-0.2"))
    ax.set_xlabel("relative leg stiffness k_rel = k l0 / (m g)")
    ax.set_ylabel("lowest mechanical CoT (stable orbits)")
    ax.set_ylim(0, 0.5)
    ax.set_xlim(5, 40)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)


def _draw_2_3(data: Data, fig: Figure) -> None:
    ax = fig.add_subplot(1, 1, 1)
    _cot_axes(ax, "beta = 69 deg, mean speed 1.1 (dimensionless)")
    xs, ys = tf.cot_curve(data, "mincot-b69-u1.1")
    ax.plot(xs, ys, "b-", lw=1.6, label="model: min CoT over stable (tau, zeta)")
    ax.plot([tf.HUMAN_STIFFNESS], [tf.HUMAN_COT], "ko", ms=7, label="human running (k_rel ~20, CoT ~0.13)")
    ax.legend(fontsize=8)


def _draw_panels(keys: Sequence[str], titles: Sequence[str]) -> Callable[[Data, Figure], None]:
    def draw(data: Data, fig: Figure) -> None:
        for i, (key, title) in enumerate(zip(keys, titles, strict=True)):
            ax = fig.add_subplot(1, len(keys), i + 1)
            _cot_axes(ax, title)
            xs, ys = tf.cot_curve(data, key)
            ax.plot(xs, ys, "b-", lw=1.6, label="model")
            if i == 0:
                ax.legend(fontsize=7)
    return draw


def _draw_2_6(data: Data, fig: Figure) -> None:
    ax = fig.add_subplot(1, 1, 1)
    _cot_axes(ax, "speeds 0.9-1.7, landing angles 60-70 deg")
    for i, key in enumerate(sorted(data.rows)):
        ax.plot(*tf.cot_curve(data, key), "-", color="0.6", lw=0.7, label="one (speed, angle)" if i == 0 else None)
    ax.plot(*tf.composite(data), "b-", lw=2, label="composite: lowest over all")
    ax.legend(fontsize=8)


def _stab_axes(ax: Axes, ylabel: str, title: str, human_line: bool = True) -> None:
    if human_line:
        ax.axvline(tf.HUMAN_STIFFNESS, color="0.7", lw=3, zorder=0, label="human k_rel 20")
    else:
        _bio_band(ax)
    ax.set_xlabel("relative leg stiffness k_rel")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)


DECAY = "perturbation decay constant max|eig|"
CONTRACTION = "contraction constant r (eq 3.4)"


def _draw_3_2(data: Data, fig: Figure) -> None:
    key = tf.stab_key(69, 1, 0.13)
    for i, (column, label) in enumerate((("max_abs_eigenvalue", DECAY), ("contraction", CONTRACTION))):
        ax = fig.add_subplot(1, 2, i + 1)
        _stab_axes(ax, label, "beta 69 deg, speed 1, CoT 0.13")
        if i == 0:
            ax.axhline(1, color="k", lw=0.8, ls="--", label="|eig| = 1")
        ax.plot(*tf.branch(data, key, "relative_stiffness", column), "b.-", ms=3)
        ax.set_ylim(0, 2.5)
        ax.legend(fontsize=7)


def _grid_3_6(column: str, ylabel: str) -> Callable[[Data, Figure], None]:
    def draw(data: Data, fig: Figure) -> None:
        for i, u in enumerate((0.9, 1.2, 1.5)):
            for j, b in enumerate((60.0, 65.0, 70.0)):
                ax = fig.add_subplot(3, 3, 3 * i + j + 1)
                _stab_axes(ax, ylabel if j == 0 else "", f"beta {b:g} deg, speed {u:g}", human_line=False)
                ax.axhline(1, color="k", lw=0.8, ls="--")
                for c, color in zip((0.1, 0.15, 0.2), ("b", "g", "r"), strict=True):
                    xs, ys = tf.branch(data, tf.stab_key(b, u, c), "relative_stiffness", column)
                    ax.plot(xs, ys, "-", color=color, lw=1.2, label=f"CoT {c:g}")
                ax.set_ylim(0, 2)
                ax.set_xlim(5, 40)
                if i == 0 and j == 0:
                    ax.legend(fontsize=6)
    return draw


def _draw_3_8(data: Data, fig: Figure) -> None:
    axes = [fig.add_subplot(1, 3, i + 1) for i in range(3)]
    labels = []
    for k, (b, u, c) in enumerate(tf.COMBOS_3_6):
        key = tf.stab_key(b, u, c)
        xs, ys = tf.branch(data, key, "relative_stiffness", "max_abs_eigenvalue")
        labels.append(f"{b:g}/{u:g}/{c:g}")
        if xs.size:
            axes[0].plot([xs.min(), xs.max()], [k, k], "-", color="#8060a0", lw=4, solid_capstyle="butt",
                         label="periodic" if k == 0 else None)
            stable = xs[ys < 1]
            if stable.size:
                axes[0].plot(stable, [k] * stable.size, "s", color="#30a030", ms=3,
                             label="stable" if not axes[0].get_legend_handles_labels()[1].count("stable") else None)
                xr, yr = tf.branch(data, key, "relative_stiffness", "contraction")
                mask = np.isin(xr, stable)
                xm, ym = tf.argmin(xr[mask], yr[mask])
                axes[1].plot([xm], [ym], "o", color="C0")
                xe, ye = tf.argmin(stable, ys[ys < 1])
                axes[2].plot([xe], [ye], "o", color="C3")
    for ax in axes:
        _bio_band(ax, label=ax is axes[0])
        ax.grid(alpha=0.3)
        ax.set_xlabel("relative leg stiffness k_rel")
        ax.set_xlim(5, 40)
    axes[0].set_yticks(range(len(labels)), labels, fontsize=5)
    axes[0].set_ylabel("beta deg / speed / CoT")
    axes[0].legend(fontsize=7, loc="lower right")
    axes[0].set_title("(a) where orbits exist and are stable", fontsize=9)
    axes[1].set_ylabel("min r of stable orbits (at its k_rel)")
    axes[1].set_title("(b) min contraction constant", fontsize=9)
    axes[2].set_ylabel("min max|eig| of stable orbits (at its k_rel)")
    axes[2].set_title("(c) min decay constant", fontsize=9)


def _draw_trunk(params: Callable[[str], list[tuple[str, str, float, float, float]]]) -> Callable[[Data, Figure], None]:
    def draw(data: Data, fig: Figure) -> None:
        rows = len(params("d"))
        for j, case in enumerate(tf.TRUNK_CASES):
            for i, (key, label, nominal, low, high) in enumerate(params(case)):
                ax = fig.add_subplot(rows, 4, 4 * i + j + 1)
                _stable_band(ax)
                xs, ys = tf.branch(data, f"trunk-{case}-{key}", key, "max_abs_eigenvalue")
                ax.plot(xs, ys, "b-", lw=1.3)
                ax.axvline(nominal, color="0.5", lw=0.8, ls=":")
                ax.set_xlim(low, high)
                ax.set_ylim(0, 2)
                ax.set_xlabel(label, fontsize=8)
                if j == 0:
                    ax.set_ylabel("max|eig|", fontsize=8)
                if i == 0:
                    ax.set_title(tf.TRUNK_LABEL[case], fontsize=8)
                ax.tick_params(labelsize=7)
    return draw


BASIN_COLORS = ("#eeeeee", "#f3c28b", "#5aae61")  # fell, neither, basin
_BASIN_CMAP = ListedColormap(list(BASIN_COLORS))
_USER_LABEL = {"speed_mps": "v (m/s)", "velocity_angle_deg": "delta (deg)", "trunk_angle_deg": "alpha (deg)",
               "trunk_rate_deg_s": "alpha_dot (deg/s)"}


def _basin_panel(ax: Axes, data: Data, key: str, title: str) -> None:
    rows = data.rows.get(key, [])
    report = data.reports.get(key, {})
    if not rows:
        ax.set_title(title + " (no data)", fontsize=8)
        return
    names = [c for c in rows[0] if c not in ("index", "ix", "iy")][:2]
    xs = sorted({r[names[0]] for r in rows})
    ys = sorted({r[names[1]] for r in rows})
    z = np.zeros((len(ys), len(xs)))
    for r in rows:
        z[int(r["iy"]), int(r["ix"])] = 2 if r["in_basin"] == 1 else (0 if r["fell_at"] >= 0 else 1)
    ax.pcolormesh(xs, ys, z, cmap=_BASIN_CMAP, vmin=0, vmax=2, shading="nearest")
    fp = report.get("summary", {}).get("fixed_point", {})
    if names[0] in fp and names[1] in fp:
        ax.plot([fp[names[0]]], [fp[names[1]]], "ko", ms=5)
    area = report.get("summary", {}).get("area")
    fraction = report.get("summary", {}).get("fraction")
    if area is not None:
        title += f"\narea {area:.4g} {report['summary'].get('area_unit', '')} ({100 * fraction:.0f} % of grid)"
    ax.set_title(title, fontsize=8)
    ax.set_xlabel(_USER_LABEL.get(names[0], names[0]), fontsize=8)
    ax.set_ylabel(_USER_LABEL.get(names[1], names[1]), fontsize=8)
    ax.tick_params(labelsize=7)


_PERTURB_ROWS = (("speed_mps", "v (m/s)"), ("velocity_angle_deg", "delta (deg)"), ("trunk_angle_deg", "alpha (deg)"),
                 ("trunk_rate_deg_s", "alpha_dot (deg/s)"), ("mean_speed", "stride mean speed (m/s)"))


def _draw_5_14(data: Data, fig: Figure) -> None:
    p = tf.config_physical(tf.CONFIG_5_14)
    for i, (name, label) in enumerate(tf.PHYSICAL_5_14):
        ax = fig.add_subplot(3, 3, i + 1)
        _stable_band(ax)
        xs, ys = tf.branch(data, f"biped-{name}", name, "max_abs_eigenvalue")
        ax.plot(xs, ys, "b-", lw=1.4)
        ax.axvline(p[name], color="0.5", lw=0.8, ls=":")
        ax.set_ylim(0, 1.5)
        ax.set_xlabel(label, fontsize=8)
        ax.set_ylabel("max|eig|", fontsize=8)
        ax.tick_params(labelsize=7)


def draw(recipe: Recipe, data: Data, path: Path) -> None:
    """Draw a recipe's data into ``path`` (PNG, the figure's size and title)."""
    panels = {"2.3": (7, 5), "2.6": (7, 5), "3.2": (10, 4), "3.8": (15, 6)}
    size = panels.get(recipe.figure)
    if size is None:
        size = (15, 11) if recipe.figure in ("3.6", "3.7", "5.14") else (13, 7)
        if recipe.figure in ("4.6",):
            size = (15, 11)
        if recipe.figure.startswith("5.") and recipe.figure not in ("5.7", "5.11", "5.13", "5.14"):
            size = (11, 11)
    fig = Figure(figsize=size)
    FigureCanvasAgg(fig)
    DRAWERS[recipe.figure](data, fig)
    fig.suptitle(f"Fig {recipe.figure} (slip_biped): {recipe.title}", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)


def _draw_variation(combos: Sequence[tuple[float, float, float]], labels: Sequence[str]) -> Draw:
    def draw(data: Data, fig: Figure) -> None:
        for j, ((b, u, c), label) in enumerate(zip(combos, labels, strict=True)):
            for i, (column, ylabel) in enumerate((("max_abs_eigenvalue", DECAY), ("contraction", CONTRACTION))):
                ax = fig.add_subplot(2, len(combos), i * len(combos) + j + 1)
                _stab_axes(ax, ylabel if j == 0 else "", label)
                if i == 0:
                    ax.axhline(1, color="k", lw=0.8, ls="--")
                ax.plot(*tf.branch(data, tf.stab_key(b, u, c), "relative_stiffness", column), "b.-", ms=3)
                ax.set_ylim(0, 2.5)
    return draw


def _draw_basins(columns: Sequence[tuple[str, str, object]]) -> Draw:
    def draw(data: Data, fig: Figure) -> None:
        for j, (label, prefix, _make) in enumerate(columns):
            for i, suffix in enumerate(("v-delta", "alpha")):
                ax = fig.add_subplot(2, len(columns), i * len(columns) + j + 1)
                _basin_panel(ax, data, f"{prefix}-{suffix}", label)
                if i == 0 and j == 0:
                    handles: list[Artist] = [
                        Patch(color=BASIN_COLORS[2], label="returns (basin)"),
                        Patch(color=BASIN_COLORS[0], label="falls"),
                        Patch(color=BASIN_COLORS[1], label="neither in 300 strides"),
                        Line2D([], [], color="k", marker="o", ls="", label="fixed point")]
                    ax.legend(handles=handles, fontsize=7, loc="upper left")
    return draw


def _draw_perturb(configs: Sequence[str], delta: str, strides: int) -> Draw:
    def draw(data: Data, fig: Figure) -> None:
        for j, config in enumerate(configs):
            key = tf.perturb_key(config, delta)
            rows = data.rows.get(key, [])
            summary = data.reports.get(key, {}).get("summary", {})
            t = np.array([r["time"] for r in rows], float)
            for i, (column, label) in enumerate(_PERTURB_ROWS):
                ax = fig.add_subplot(len(_PERTURB_ROWS), len(configs), i * len(configs) + j + 1)
                ys = np.array([r.get(column, math.nan) for r in rows], float)
                ax.plot(t, ys, "b.-", ms=3, lw=1)
                perturbed = [r["time"] for r in rows if r["perturbed"] == 1]
                if perturbed and len(t) > 3:
                    ax.axvspan(perturbed[0] - (t[2] - t[1]), perturbed[0], color="0.85", zorder=0)
                if rows and column in rows[0] and column != "mean_speed":
                    ax.axhline(rows[0][column], color="0.5", lw=0.8, ls=":")
                if column == "mean_speed":
                    control = tf.config_control(config)
                    if float(control.get("flight_speed_gain", 0)) or float(control.get("stance_speed_gain", 0)):
                        ax.axhline(float(control["desired_speed"]), color="C1", lw=0.9, ls="--", label="v_des")
                    if control.get("speed_regulator"):
                        ax.axhline(float(control["commanded_speed"]), color="C2", lw=0.9, ls="-.", label="v_cmd")
                    if ax.get_legend_handles_labels()[1]:
                        ax.legend(fontsize=7)
                ax.set_ylabel(label, fontsize=7)
                ax.tick_params(labelsize=7)
                if i == 0:
                    ax.set_title(f"{tf.BIPED_LABEL[config]}\n{tf.outcome_text(summary)}", fontsize=8)
                ax.set_xlabel("time (s)", fontsize=7)
    return draw


def _drawers() -> dict[str, Draw]:
    speeds = [f"speed {u:g}" for u in tf.SPEEDS_2_4]
    angles = [f"beta {b:g}" for b in tf.ANGLES_2_5]
    out: dict[str, Draw] = {
        "2.3": _draw_2_3,
        "2.4": _draw_panels([f"mincot-b65-u{u:g}" for u in tf.SPEEDS_2_4], speeds),
        "2.5": _draw_panels([f"mincot-b{b:g}-u1.2" for b in tf.ANGLES_2_5], angles),
        "2.6": _draw_2_6,
        "3.2": _draw_3_2,
        "3.6": _grid_3_6("max_abs_eigenvalue", "max|eig|"),
        "3.7": _grid_3_6("contraction", "r"),
        "3.8": _draw_3_8,
        "4.6": _draw_trunk(tf.trunk_params),
        "4.7": _draw_trunk(tf.trunk_physical),
        "5.14": _draw_5_14,
    }
    out.update({f: _draw_variation(*v) for f, v in tf.VARIATIONS.items()})
    out.update({f: _draw_basins(c) for f, c in tf.BASINS.items()})
    out.update({f: _draw_perturb(*p) for f, p in tf.PERTURBS.items()})
    return {f: out[f] for f in tf.RECIPES}


#: figure number -> its drawing
DRAWERS = _drawers()
