"""``slip-analyze reproduce FIGURE|all``: the thesis's figures that our models support, as PNG and CSV.

A figure is a :class:`Recipe`: the ``slip-analyze`` studies that compute its data (run in this process
through :func:`slip_sim.cli.analyze.main`, each in its own resumable directory ``OUT/studies/KEY``,
shared by the figures that need the same data), a drawing with the thesis's axes, reference lines and
shaded biological regions, and a one-line finding computed from the data next to what the thesis
claims. Output per figure: ``OUT/fig_2_3.png``, ``OUT/fig_2_3.csv`` (every row of its studies, with the
study's key in a ``study`` column) and a section of ``OUT/index.md``.

``--quick`` runs every study on a coarse grid (minutes for all figures; for tests and a first look);
its studies live under ``OUT/studies-quick`` so they never mix with full ones.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache, partial
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle

from slip_sim.config import ConfigError, config_dir, load_config

DPI = 110
Row = dict[str, Any]
BIO_STIFFNESS = (7.0, 27.0)  # biologically preferred relative leg stiffness (Figs 2.4, 3.6-3.8)
BIO_COT = (0.09, 0.2)  # biologically observed mechanical CoT (Fig 2.4)
HUMAN_STIFFNESS = 20.0  # human preferred relative leg stiffness [8] (Figs 3.2-3.5)
HUMAN_COT = 0.13  # human mechanical CoT used by the thesis for ch. 3 [80] (the dot of Fig 2.3)
STABLE_SHADE = "#d8ecd8"


@dataclass(frozen=True)
class Study:
    """One ``slip-analyze`` run: its directory key under ``studies/`` and its arguments (without --out)."""

    key: str
    argv: tuple[str, ...]


@dataclass
class Data:
    """The results of a recipe's studies: rows of results.csv and the parsed results.json per key."""

    rows: dict[str, list[Row]] = field(default_factory=dict)
    reports: dict[str, dict[str, Any]] = field(default_factory=dict)

    def ok(self, key: str) -> list[Row]:
        return [r for r in self.rows.get(key, []) if r.get("status", "ok") == "ok"]


@dataclass(frozen=True)
class Recipe:
    figure: str  # "2.3"
    title: str
    claim: str  # what the thesis says, briefly
    studies: Callable[[bool], list[Study]]  # quick -> the studies
    draw: Callable[[Data, Figure], None]
    finding: Callable[[Data], str]

    @property
    def stem(self) -> str:
        return "fig_" + self.figure.replace(".", "_")


class ReproduceError(Exception):
    """A study of a figure failed (the message says which and why)."""


# helpers -------------------------------------------------------------------------------------------


def _number(text: str) -> Any:
    if text == "":
        return math.nan
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def read_rows(path: Path) -> list[Row]:
    with path.open(newline="") as handle:
        return [{k: _number(v) for k, v in row.items()} for row in csv.DictReader(handle)]


@cache
def _raw(config: str) -> dict[str, Any]:
    """A configuration's YAML sections (a name in config/ or a path), as :func:`load_config` reads and
    validates them; read once per figure run."""
    return load_config(config_dir() / config).raw


def _guess(config: str) -> dict[str, float]:
    return {k: float(v) for k, v in _raw(config)["guess"].items()}


def _control(config: str) -> dict[str, Any]:
    return dict(_raw(config)["control"])


def _physical(config: str) -> dict[str, float]:
    return {k: float(v) for k, v in _raw(config)["physical"].items()}


def _cfg(config: str) -> tuple[str, str]:  # a name in config/ or a path
    return ("--config", str(config_dir() / config))


def _span(center: float, half: float, n: int) -> str:
    return f"{center - half:.6g}:{center + half:.6g}:{n}"


def _two_sided(key: str, prefix: str, base: tuple[str, ...], name: str, nominal: float, low: float, high: float,
               n: int) -> list[Study]:
    """A continuation sweep of ``name`` from its nominal value down to ``low`` and up to ``high`` (two
    studies, so both branches start at the configured orbit)."""
    down = max(2, round(n * (nominal - low) / (high - low)) + 1)
    up = max(2, n - down + 2)
    return [Study(f"{key}-down", (prefix, *base, "--range", f"{name}={nominal:.6g}:{low:.6g}:{down}")),
            Study(f"{key}-up", (prefix, *base, "--range", f"{name}={nominal:.6g}:{high:.6g}:{up}"))]


def _branch(data: Data, key: str, x: str, y: str) -> tuple[np.ndarray, np.ndarray]:
    """The ok rows of the -down and -up studies of ``key`` (or of ``key`` itself), sorted by x."""
    rows = data.ok(f"{key}-down") + data.ok(f"{key}-up") + data.ok(key)
    pairs = sorted({(float(r[x]), float(r[y])) for r in rows if math.isfinite(float(r[y]))})
    return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])


def _stable_band(ax: Axes) -> None:
    ax.axhspan(0, 1, color=STABLE_SHADE, zorder=0, label="stable (max|eig| < 1)")
    ax.axhline(1, color="k", lw=0.8, ls="--")


def _bio_band(ax: Axes, label: bool = True) -> None:
    ax.axvspan(*BIO_STIFFNESS, color="0.88", zorder=0, label="biological k_rel 7-27" if label else None)


def _argmin(xs: np.ndarray, ys: np.ndarray) -> tuple[float, float]:
    if xs.size == 0:
        return math.nan, math.nan
    i = int(np.nanargmin(ys))
    return float(xs[i]), float(ys[i])


# chapter 2: minimum cost of transport ---------------------------------------------------------------


def _min_cot(key: str, beta: float, speed: float, quick: bool, lo: float = 5.0, hi: float = 40.0) -> Study:
    n = 8 if quick else round(hi - lo) + 1
    return Study(key, ("min-cot", "--range", f"relative_stiffness={lo:g}:{hi:g}:{n}", "--landing-angle", f"{beta:g}",
                       "--mean-speed", f"{speed:g}", "--set", "step=0.005"))


def _cot_curve(data: Data, key: str) -> tuple[np.ndarray, np.ndarray]:
    rows = [r for r in data.ok(key) if math.isfinite(float(r["objective"]))]
    rows.sort(key=lambda r: r["relative_stiffness"])
    return (np.array([r["relative_stiffness"] for r in rows], float), np.array([r["objective"] for r in rows], float))


def _cot_axes(ax: Axes, title: str) -> None:
    ax.add_patch(Rectangle(
        (BIO_STIFFNESS[0], BIO_COT[0]), BIO_STIFFNESS[1] - BIO_STIFFNESS[0], BIO_COT[1] - BIO_COT[0],
        color="0.85", zorder=0, label="biological: k_rel 7-27, CoT 0.09-0.2"))
    ax.set_xlabel("relative leg stiffness k_rel = k l0 / (m g)")
    ax.set_ylabel("lowest mechanical CoT (stable orbits)")
    ax.set_ylim(0, 0.5)
    ax.set_xlim(5, 40)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)


def _studies_2_3(quick: bool) -> list[Study]:
    return [_min_cot("mincot-b69-u1.1", 69, 1.1, quick)]


def _draw_2_3(data: Data, fig: Figure) -> None:
    ax = fig.add_subplot(1, 1, 1)
    _cot_axes(ax, "beta = 69 deg, mean speed 1.1 (dimensionless)")
    xs, ys = _cot_curve(data, "mincot-b69-u1.1")
    ax.plot(xs, ys, "b-", lw=1.6, label="model: min CoT over stable (tau, zeta)")
    ax.plot([HUMAN_STIFFNESS], [HUMAN_COT], "ko", ms=7, label="human running (k_rel ~20, CoT ~0.13)")
    ax.legend(fontsize=8)


def _find_2_3(data: Data) -> str:
    x, y = _argmin(*_cot_curve(data, "mincot-b69-u1.1"))
    return f"minimum CoT {y:.4f} at k_rel {x:.1f} (grid step 1)"


_SPEEDS_2_4 = (0.9, 1.2, 1.5)
_ANGLES_2_5 = (62.0, 65.0, 68.0)


def _studies_2_4(quick: bool) -> list[Study]:
    return [_min_cot(f"mincot-b65-u{u:g}", 65, u, quick) for u in _SPEEDS_2_4]


def _studies_2_5(quick: bool) -> list[Study]:
    return [_min_cot(f"mincot-b{b:g}-u1.2", b, 1.2, quick) for b in _ANGLES_2_5]


def _draw_panels(keys: Sequence[str], titles: Sequence[str]) -> Callable[[Data, Figure], None]:
    def draw(data: Data, fig: Figure) -> None:
        for i, (key, title) in enumerate(zip(keys, titles, strict=True)):
            ax = fig.add_subplot(1, len(keys), i + 1)
            _cot_axes(ax, title)
            xs, ys = _cot_curve(data, key)
            ax.plot(xs, ys, "b-", lw=1.6, label="model")
            if i == 0:
                ax.legend(fontsize=7)
    return draw


def _find_panels(keys: Sequence[str], labels: Sequence[str]) -> Callable[[Data], str]:
    def find(data: Data) -> str:
        parts = []
        for key, label in zip(keys, labels, strict=True):
            x, y = _argmin(*_cot_curve(data, key))
            parts.append(f"{label}: {y:.3f} at k_rel {x:.0f}")
        return "; ".join(parts)
    return find


_GENERAL_SPEEDS = (0.9, 1.1, 1.3, 1.5, 1.7)
_GENERAL_ANGLES = (60.0, 62.5, 65.0, 67.5, 70.0)


def _studies_2_6(quick: bool) -> list[Study]:
    speeds = (0.9, 1.3, 1.7) if quick else _GENERAL_SPEEDS
    angles = (60.0, 65.0, 70.0) if quick else _GENERAL_ANGLES
    return [_min_cot(f"mincot-b{b:g}-u{u:g}", b, u, quick) for u in speeds for b in angles]


def _composite(data: Data) -> tuple[np.ndarray, np.ndarray]:
    best: dict[float, float] = {}
    for key in data.rows:
        for x, y in zip(*_cot_curve(data, key), strict=True):
            best[float(x)] = min(best.get(float(x), math.inf), float(y))
    xs = np.array(sorted(best))
    return xs, np.array([best[x] for x in xs])


def _draw_2_6(data: Data, fig: Figure) -> None:
    ax = fig.add_subplot(1, 1, 1)
    _cot_axes(ax, "speeds 0.9-1.7, landing angles 60-70 deg")
    for i, key in enumerate(sorted(data.rows)):
        ax.plot(*_cot_curve(data, key), "-", color="0.6", lw=0.7, label="one (speed, angle)" if i == 0 else None)
    ax.plot(*_composite(data), "b-", lw=2, label="composite: lowest over all")
    ax.legend(fontsize=8)


def _find_2_6(data: Data) -> str:
    xs, ys = _composite(data)
    inside = ys[(xs >= BIO_STIFFNESS[0]) & (xs <= BIO_STIFFNESS[1])]
    outside = ys[(xs < BIO_STIFFNESS[0]) | (xs > BIO_STIFFNESS[1])]
    x, y = _argmin(xs, ys)
    return (f"composite minimum {y:.3f} at k_rel {x:.0f}; inside k_rel 7-27 the composite spans "
            f"{np.min(inside):.3f}-{np.max(inside):.3f}; outside it reaches {np.max(outside):.3f}"
            if inside.size and outside.size else f"composite minimum {y:.3f} at k_rel {x:.0f}")


# chapter 3: local stability --------------------------------------------------------------------------


def _stability(key: str, beta: float, speed: float, cot: float, quick: bool) -> list[Study]:
    base = ("--landing-angle", f"{beta:g}", "--mean-speed", f"{speed:g}", "--cot", f"{cot:g}")
    n = 8 if quick else 71
    return _two_sided(key, "stability", base, "relative_stiffness", 20.0, 5.0, 40.0, n)


def _stab_key(beta: float, speed: float, cot: float) -> str:
    return f"stab-b{beta:g}-u{speed:g}-c{cot:g}"


def _stab_axes(ax: Axes, ylabel: str, title: str, human_line: bool = True) -> None:
    if human_line:
        ax.axvline(HUMAN_STIFFNESS, color="0.7", lw=3, zorder=0, label="human k_rel 20")
    else:
        _bio_band(ax)
    ax.set_xlabel("relative leg stiffness k_rel")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)


DECAY = "perturbation decay constant max|eig|"
CONTRACTION = "contraction constant r (eq 3.4)"


def _studies_3_2(quick: bool) -> list[Study]:
    return _stability(_stab_key(69, 1, 0.13), 69, 1, 0.13, quick)


def _draw_3_2(data: Data, fig: Figure) -> None:
    key = _stab_key(69, 1, 0.13)
    for i, (column, label) in enumerate((("max_abs_eigenvalue", DECAY), ("contraction", CONTRACTION))):
        ax = fig.add_subplot(1, 2, i + 1)
        _stab_axes(ax, label, "beta 69 deg, speed 1, CoT 0.13")
        if i == 0:
            ax.axhline(1, color="k", lw=0.8, ls="--", label="|eig| = 1")
        ax.plot(*_branch(data, key, "relative_stiffness", column), "b.-", ms=3)
        ax.set_ylim(0, 2.5)
        ax.legend(fontsize=7)


def _stable_interval(xs: np.ndarray, ys: np.ndarray) -> str:
    stable = xs[ys < 1]
    return f"{stable.min():.4g}-{stable.max():.4g}" if stable.size else "none"


def _find_3_2(data: Data) -> str:
    key = _stab_key(69, 1, 0.13)
    xe, ye = _branch(data, key, "relative_stiffness", "max_abs_eigenvalue")
    xr, yr = _branch(data, key, "relative_stiffness", "contraction")
    x1, y1 = _argmin(xe, ye)
    x2, y2 = _argmin(xr, yr)
    step = float(np.median(np.diff(xe))) if xe.size > 1 else math.nan
    return (f"stable for k_rel {_stable_interval(xe, ye)} (grid {step:.2g}); min max|eig| {y1:.3f} at {x1:.1f}; "
            f"min r {y2:.3f} at {x2:.1f}")


def _variation(combos: Sequence[tuple[float, float, float]], labels: Sequence[str]) -> tuple[
        Callable[[bool], list[Study]], Callable[[Data, Figure], None], Callable[[Data], str]]:
    def studies(quick: bool) -> list[Study]:
        return [s for b, u, c in combos for s in _stability(_stab_key(b, u, c), b, u, c, quick)]

    def draw(data: Data, fig: Figure) -> None:
        for j, ((b, u, c), label) in enumerate(zip(combos, labels, strict=True)):
            for i, (column, ylabel) in enumerate((("max_abs_eigenvalue", DECAY), ("contraction", CONTRACTION))):
                ax = fig.add_subplot(2, len(combos), i * len(combos) + j + 1)
                _stab_axes(ax, ylabel if j == 0 else "", label)
                if i == 0:
                    ax.axhline(1, color="k", lw=0.8, ls="--")
                ax.plot(*_branch(data, _stab_key(b, u, c), "relative_stiffness", column), "b.-", ms=3)
                ax.set_ylim(0, 2.5)

    def find(data: Data) -> str:
        parts = []
        for (b, u, c), label in zip(combos, labels, strict=True):
            key = _stab_key(b, u, c)
            xe, ye = _branch(data, key, "relative_stiffness", "max_abs_eigenvalue")
            xr, yr = _branch(data, key, "relative_stiffness", "contraction")
            parts.append(f"{label}: argmin max|eig| {_argmin(xe, ye)[0]:.1f}, argmin r {_argmin(xr, yr)[0]:.1f}, "
                         f"stable {_stable_interval(xe, ye)}")
        return "; ".join(parts)

    return studies, draw, find


_COMBOS_3_6 = [(b, u, c) for u in (0.9, 1.2, 1.5) for b in (60.0, 65.0, 70.0) for c in (0.1, 0.15, 0.2)]


def _studies_3_6(quick: bool) -> list[Study]:
    combos = [(b, u, c) for b, u, c in _COMBOS_3_6 if not quick or (u == 1.2 and b == 65.0)]
    return [s for b, u, c in combos for s in _stability(_stab_key(b, u, c), b, u, c, quick)]


def _grid_3_6(column: str, ylabel: str) -> Callable[[Data, Figure], None]:
    def draw(data: Data, fig: Figure) -> None:
        for i, u in enumerate((0.9, 1.2, 1.5)):
            for j, b in enumerate((60.0, 65.0, 70.0)):
                ax = fig.add_subplot(3, 3, 3 * i + j + 1)
                _stab_axes(ax, ylabel if j == 0 else "", f"beta {b:g} deg, speed {u:g}", human_line=False)
                ax.axhline(1, color="k", lw=0.8, ls="--")
                for c, color in zip((0.1, 0.15, 0.2), ("b", "g", "r"), strict=True):
                    xs, ys = _branch(data, _stab_key(b, u, c), "relative_stiffness", column)
                    ax.plot(xs, ys, "-", color=color, lw=1.2, label=f"CoT {c:g}")
                ax.set_ylim(0, 2)
                ax.set_xlim(5, 40)
                if i == 0 and j == 0:
                    ax.legend(fontsize=6)
    return draw


def _argmins_3_6(data: Data, column: str) -> list[float]:
    found = []
    for b, u, c in _COMBOS_3_6:
        xs, ys = _branch(data, _stab_key(b, u, c), "relative_stiffness", column)
        if xs.size:
            found.append(_argmin(xs, ys)[0])
    return found


def _find_3_6(column: str) -> Callable[[Data], str]:
    def find(data: Data) -> str:
        found = _argmins_3_6(data, column)
        inside = sum(BIO_STIFFNESS[0] <= x <= BIO_STIFFNESS[1] for x in found)
        return (f"optimal k_rel (argmin) inside 7-27 for {inside} of {len(found)} branches found; "
                f"argmins span {min(found):.1f}-{max(found):.1f}" if found else "no branch found")
    return find


def _draw_3_8(data: Data, fig: Figure) -> None:
    axes = [fig.add_subplot(1, 3, i + 1) for i in range(3)]
    labels = []
    for k, (b, u, c) in enumerate(_COMBOS_3_6):
        key = _stab_key(b, u, c)
        xs, ys = _branch(data, key, "relative_stiffness", "max_abs_eigenvalue")
        labels.append(f"{b:g}/{u:g}/{c:g}")
        if xs.size:
            axes[0].plot([xs.min(), xs.max()], [k, k], "-", color="#8060a0", lw=4, solid_capstyle="butt",
                         label="periodic" if k == 0 else None)
            stable = xs[ys < 1]
            if stable.size:
                axes[0].plot(stable, [k] * stable.size, "s", color="#30a030", ms=3,
                             label="stable" if not axes[0].get_legend_handles_labels()[1].count("stable") else None)
                xr, yr = _branch(data, key, "relative_stiffness", "contraction")
                mask = np.isin(xr, stable)
                xm, ym = _argmin(xr[mask], yr[mask])
                axes[1].plot([xm], [ym], "o", color="C0")
                xe, ye = _argmin(stable, ys[ys < 1])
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


def _find_3_8(data: Data) -> str:
    periodic: list[float] = []
    stable: list[float] = []
    for b, u, c in _COMBOS_3_6:
        xs, ys = _branch(data, _stab_key(b, u, c), "relative_stiffness", "max_abs_eigenvalue")
        periodic += list(xs)
        stable += list(xs[ys < 1])
    share = np.mean([BIO_STIFFNESS[0] <= x <= BIO_STIFFNESS[1] for x in stable]) if stable else math.nan
    return (f"periodic orbits found for k_rel {min(periodic):.1f}-{max(periodic):.1f}; "
            f"{100 * share:.0f} % of the stable grid points lie in k_rel 7-27" if periodic else "no orbit found")


# chapter 4: Trunk-SLIP ------------------------------------------------------------------------------

_TRUNK_CASES = ("a", "b", "c", "d")
_TRUNK_LABEL = {"a": "(a) pro flight, pro stance", "b": "(b) pro flight, expro stance",
                "c": "(c) expro flight, pro stance", "d": "(d) expro flight, expro stance",
                "combined": "combined (eq 4.17)"}


def _trunk_params(case: str) -> list[tuple[str, str, float, float, float]]:
    """(key, label, nominal, low, high) of the control parameters of a case (Fig 4.6 rows)."""
    control = _control(f"trunk_slip_case_{case}.yaml")
    kp, kd = float(control["kp"]), float(control["kd"])
    rows = [("kp", "K_p (N m/rad)", kp, 0.0, 2.0 * kp), ("kd", "K_d (N m s/rad)", kd, 0.0, 4.0 * kd)]
    references = (((("trunk_reference_deg", "alpha_r (deg)"), ("stance_reference_deg", "phi_r (deg)")), 10.0),
                  ((("landing_angle_deg", "beta_r (deg)"), ("leg_reference_deg", "theta_r (deg)")), 5.0))
    for options, half in references:  # the stance reference, then the flight (leg) reference of the case
        key, label = next((k, name) for k, name in options if k in control)
        ref = float(control[key])
        rows.append((key, label, ref, ref - half, ref + half))
    return rows


def _trunk_physical() -> list[tuple[str, str, float, float, float]]:
    p = _physical("trunk_slip_case_d.yaml")
    return [("stiffness", "leg stiffness k (N/m)", p["stiffness"], 0.5 * p["stiffness"], 2.0 * p["stiffness"]),
            ("damping", "leg damping c (N s/m)", p["damping"], 0.0, 4.0 * p["damping"])]


def _trunk_sweeps(params: Callable[[str], list[tuple[str, str, float, float, float]]]) -> Callable[
        [bool], list[Study]]:
    def studies(quick: bool) -> list[Study]:
        out = []
        for case in _TRUNK_CASES:
            for key, _label, nominal, low, high in params(case):
                out += _two_sided(f"trunk-{case}-{key}", "sweep", ("trunk-slip", *_cfg(f"trunk_slip_case_{case}.yaml")),
                                  key, nominal, low, high, 6 if quick else 41)
        return out
    return studies


def _draw_trunk(params: Callable[[str], list[tuple[str, str, float, float, float]]]) -> Callable[[Data, Figure], None]:
    def draw(data: Data, fig: Figure) -> None:
        rows = len(params("d"))
        for j, case in enumerate(_TRUNK_CASES):
            for i, (key, label, nominal, low, high) in enumerate(params(case)):
                ax = fig.add_subplot(rows, 4, 4 * i + j + 1)
                _stable_band(ax)
                xs, ys = _branch(data, f"trunk-{case}-{key}", key, "max_abs_eigenvalue")
                ax.plot(xs, ys, "b-", lw=1.3)
                ax.axvline(nominal, color="0.5", lw=0.8, ls=":")
                ax.set_xlim(low, high)
                ax.set_ylim(0, 2)
                ax.set_xlabel(label, fontsize=8)
                if j == 0:
                    ax.set_ylabel("max|eig|", fontsize=8)
                if i == 0:
                    ax.set_title(_TRUNK_LABEL[case], fontsize=8)
                ax.tick_params(labelsize=7)
    return draw


def _find_trunk(params: Callable[[str], list[tuple[str, str, float, float, float]]]) -> Callable[[Data], str]:
    def find(data: Data) -> str:
        parts = []
        for case in _TRUNK_CASES:
            best = [float(np.min(ys)) for key, *_ in params(case)
                    for ys in [_branch(data, f"trunk-{case}-{key}", key, "max_abs_eigenvalue")[1]] if ys.size]
            parts.append(f"({case}) lowest max|eig| {min(best):.3f}" if best else f"({case}) no orbit")
        return "; ".join(parts)
    return find


def _basin_study(key: str, model: str, config: str, x: tuple[str, float, float], y: tuple[str, float, float],
                 n: int) -> Study:
    return Study(key, ("basin", model, *_cfg(config), "--x", f"{x[0]}={_span(x[1], x[2], n)}",
                       "--y", f"{y[0]}={_span(y[1], y[2], n)}"))


def _trunk_slices(case: str, quick: bool) -> list[Study]:
    g = _guess(f"trunk_slip_case_{case}.yaml")
    n = 8 if quick else 100
    cfg = f"trunk_slip_case_{case}.yaml"
    return [_basin_study(f"basin-trunk-{case}-v-delta", "trunk-slip", cfg, ("speed_mps", g["speed_mps"], 1.0),
                         ("velocity_angle_deg", g["velocity_angle_deg"], 10.0), n),
            _basin_study(f"basin-trunk-{case}-alpha", "trunk-slip", cfg,
                         ("trunk_angle_deg", g["trunk_angle_deg"], 30.0),
                         ("trunk_rate_deg_s", g["trunk_rate_deg_s"], 300.0), n)]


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


def _basin_area(data: Data, key: str) -> str:
    summary = data.reports.get(key, {}).get("summary", {})
    if "area" not in summary:
        return "n/a"
    return f"{summary['area']:.4g} ({100 * summary['fraction']:.0f} %)"


def _basin_recipe(columns: Sequence[tuple[str, str, Callable[[bool], list[Study]]]]) -> tuple[
        Callable[[bool], list[Study]], Callable[[Data, Figure], None], Callable[[Data], str]]:
    """Columns of (label, key prefix, studies): each column two slices, (v, delta) above (alpha, alpha_dot)."""
    def studies(quick: bool) -> list[Study]:
        return [s for _label, _prefix, make in columns for s in make(quick)]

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

    def find(data: Data) -> str:
        return "; ".join(f"{label}: (v, delta) {_basin_area(data, f'{prefix}-v-delta')}, (alpha, alpha_dot) "
                         f"{_basin_area(data, f'{prefix}-alpha')}" for label, prefix, _make in columns)

    return studies, draw, find


# chapter 5: the biped ----------------------------------------------------------------------------------

_BIPED_LABEL = {"biped.yaml": "(a) real-time layer", "biped_speed_feedback.yaml": "(b) + speed feedback",
                "biped_transition.yaml": "(b) + transition regulator",
                "biped_speed_regulator.yaml": "all three layers"}


def biped_slices(config: str, quick: bool = False, n: int | None = None) -> list[Study]:
    """The (v, delta) and (alpha, alpha_dot) basin slices of a biped configuration (a name in config/ or a
    path), centred on its guess: v +- 1.5 m/s, delta +- 12 deg, alpha +- 40 deg, alpha_dot +- 400 deg/s."""
    g = _guess(config)
    n = n if n is not None else (8 if quick else 60)
    prefix = "basin-" + Path(config).stem
    return [_basin_study(f"{prefix}-v-delta", "biped", config, ("speed_mps", g["speed_mps"], 1.5),
                         ("velocity_angle_deg", g["velocity_angle_deg"], 12.0), n),
            _basin_study(f"{prefix}-alpha", "biped", config, ("trunk_angle_deg", g["trunk_angle_deg"], 40.0),
                         ("trunk_rate_deg_s", g["trunk_rate_deg_s"], 400.0), n)]


def _biped_basin(configs: Sequence[str]) -> tuple[Callable[[bool], list[Study]], Callable[[Data, Figure], None],
                                                 Callable[[Data], str]]:
    return _basin_recipe([(_BIPED_LABEL[c], "basin-" + c.removesuffix(".yaml"),
                           partial(biped_slices, c)) for c in configs])


_PERTURB_ROWS = (("speed_mps", "v (m/s)"), ("velocity_angle_deg", "delta (deg)"), ("trunk_angle_deg", "alpha (deg)"),
                 ("trunk_rate_deg_s", "alpha_dot (deg/s)"), ("mean_speed", "stride mean speed (m/s)"))


def _biped_perturb(configs: Sequence[str], delta: str, strides: int) -> tuple[
        Callable[[bool], list[Study]], Callable[[Data, Figure], None], Callable[[Data], str]]:
    def key(config: str) -> str:
        return f"perturb-{config.removesuffix('.yaml')}-{delta.replace('=', '')}"

    def studies(quick: bool) -> list[Study]:
        return [Study(key(c), ("perturb", "biped", *_cfg(c), "--delta", delta, "--at-stride", "2", "--strides",
                               str(min(strides, 12) if quick else strides))) for c in configs]

    def draw(data: Data, fig: Figure) -> None:
        for j, config in enumerate(configs):
            rows = data.rows.get(key(config), [])
            summary = data.reports.get(key(config), {}).get("summary", {})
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
                    control = _control(config)
                    if float(control.get("flight_speed_gain", 0)) or float(control.get("stance_speed_gain", 0)):
                        ax.axhline(float(control["desired_speed"]), color="C1", lw=0.9, ls="--", label="v_des")
                    if control.get("speed_regulator"):
                        ax.axhline(float(control["commanded_speed"]), color="C2", lw=0.9, ls="-.", label="v_cmd")
                    if ax.get_legend_handles_labels()[1]:
                        ax.legend(fontsize=7)
                ax.set_ylabel(label, fontsize=7)
                ax.tick_params(labelsize=7)
                if i == 0:
                    ax.set_title(f"{_BIPED_LABEL[config]}\n{_outcome(summary)}", fontsize=8)
                ax.set_xlabel("time (s)", fontsize=7)

    def find(data: Data) -> str:
        return "; ".join(f"{_BIPED_LABEL[c]}: {_outcome(data.reports.get(key(c), {}).get('summary', {}))}"
                         for c in configs)

    return studies, draw, find


def _outcome(summary: Mapping[str, Any]) -> str:
    if summary.get("fell_at") is not None:
        return f"falls in stride {summary['fell_at']}"
    if summary.get("recovery_time") is not None:
        return f"recovers in {summary['recovery_time']:.1f} s"
    return "not back in the neighbourhood" if summary else "n/a"


_PHYSICAL_5_14 = (("body_mass", "m_b (kg)"), ("leg_mass", "m_l (kg)"), ("body_inertia", "I_b (kg m^2)"),
                  ("leg_inertia", "I_l (kg m^2)"), ("hip_to_body_com", "r0 (m)"), ("hip_to_leg_com", "r_l (m)"),
                  ("stiffness", "k (N/m)"), ("damping", "c (N s/m)"), ("leg_length", "l0 (m)"))
_CONFIG_5_14 = "biped_speed_regulator.yaml"


def _studies_5_14(quick: bool) -> list[Study]:
    p = _physical(_CONFIG_5_14)
    out = []
    for name, _label in (_PHYSICAL_5_14[:3] if quick else _PHYSICAL_5_14):
        nominal = p[name]
        low, high = (0.0, 3 * nominal) if name == "damping" else (0.6 * nominal, 1.4 * nominal)
        if name == "stiffness":
            low, high = 0.8 * nominal, 1.5 * nominal
        if name == "leg_length":
            low, high = 0.9 * nominal, 1.1 * nominal
        out += _two_sided(f"biped-{name}", "sweep", ("biped", *_cfg(_CONFIG_5_14)), name, nominal, low, high,
                          4 if quick else 25)
    return out


def _draw_5_14(data: Data, fig: Figure) -> None:
    p = _physical(_CONFIG_5_14)
    for i, (name, label) in enumerate(_PHYSICAL_5_14):
        ax = fig.add_subplot(3, 3, i + 1)
        _stable_band(ax)
        xs, ys = _branch(data, f"biped-{name}", name, "max_abs_eigenvalue")
        ax.plot(xs, ys, "b-", lw=1.4)
        ax.axvline(p[name], color="0.5", lw=0.8, ls=":")
        ax.set_ylim(0, 1.5)
        ax.set_xlabel(label, fontsize=8)
        ax.set_ylabel("max|eig|", fontsize=8)
        ax.tick_params(labelsize=7)


def _find_5_14(data: Data) -> str:
    parts = []
    for name, label in _PHYSICAL_5_14:
        xs, ys = _branch(data, f"biped-{name}", name, "max_abs_eigenvalue")
        if xs.size:
            parts.append(f"{label.split(' ')[0]} stable {_stable_interval(xs, ys)} (of {xs.min():.3g}-{xs.max():.3g})")
    return "; ".join(parts)


# the registry ----------------------------------------------------------------------------------------


def _recipes() -> dict[str, Recipe]:
    v33 = _variation([(68.5, 1, 0.13), (69, 1, 0.13), (69.5, 1, 0.13)], ["beta 68.5", "beta 69", "beta 69.5"])
    v34 = _variation([(69, 1, 0.12), (69, 1, 0.13), (69, 1, 0.14)], ["CoT 0.12", "CoT 0.13", "CoT 0.14"])
    v35 = _variation([(69, 0.95, 0.13), (69, 1, 0.13), (69, 1.05, 0.13)], ["speed 0.95", "speed 1", "speed 1.05"])
    b48 = _basin_recipe([(_TRUNK_LABEL[c], f"basin-trunk-{c}", partial(_trunk_slices, c))
                         for c in ("c", "d")])
    b49 = _basin_recipe([(_TRUNK_LABEL["combined"], "basin-trunk-combined",
                          partial(_trunk_slices, "combined"))])
    b57 = _biped_basin(["biped.yaml", "biped_speed_feedback.yaml"])
    b511 = _biped_basin(["biped_speed_feedback.yaml", "biped_transition.yaml"])
    b513 = _biped_basin(["biped_transition.yaml", "biped_speed_regulator.yaml"])
    p56 = _biped_perturb(["biped.yaml", "biped_speed_feedback.yaml"], "speed_mps=-0.2", 40)
    p59 = _biped_perturb(["biped_speed_feedback.yaml", "biped_transition.yaml"], "speed_mps=-0.5", 40)
    p510 = _biped_perturb(["biped_speed_feedback.yaml", "biped_transition.yaml"], "trunk_angle_deg=-10", 40)
    p512 = _biped_perturb(["biped_transition.yaml", "biped_speed_regulator.yaml"], "speed_mps=-0.2", 60)
    speeds = [f"speed {u:g}" for u in _SPEEDS_2_4]
    angles = [f"beta {b:g}" for b in _ANGLES_2_5]
    recipes = [
        Recipe("2.3", "Lowest CoT versus relative stiffness, human parameters",
               "a sharp minimum at the human point (k_rel ~20, CoT ~0.115 per conventions.md)",
               _studies_2_3, _draw_2_3, _find_2_3),
        Recipe("2.4", "Lowest CoT versus relative stiffness at speeds 0.9, 1.2, 1.5 (beta 65 deg)",
               "the optimal k_rel rises with speed; min CoT rises a little, then falls; all inside 7-27 / 0.09-0.2",
               _studies_2_4, _draw_panels([f"mincot-b65-u{u:g}" for u in _SPEEDS_2_4], speeds),
               _find_panels([f"mincot-b65-u{u:g}" for u in _SPEEDS_2_4], speeds)),
        Recipe("2.5", "Lowest CoT versus relative stiffness at landing angles 62, 65, 68 deg (speed 1.2)",
               "as beta rises the min CoT falls and the optimal k_rel rises",
               _studies_2_5, _draw_panels([f"mincot-b{b:g}-u1.2" for b in _ANGLES_2_5], angles),
               _find_panels([f"mincot-b{b:g}-u1.2" for b in _ANGLES_2_5], angles)),
        Recipe("2.6", "Composite lowest CoT over animal speeds and landing angles",
               "an energy well over k_rel 7-27 with CoT 0.09-0.2; the overall minimum below 0.09; above 0.2 outside",
               _studies_2_6, _draw_2_6, _find_2_6),
        Recipe("3.2", "Decay and contraction constants versus relative stiffness (beta 69, speed 1, CoT 0.13)",
               "stable only near k_rel 20 (conventions.md: 18.3-19.8), min max|eig| ~0.97 near 18.5, min r ~0.58 "
               "near 21.5", _studies_3_2, _draw_3_2, _find_3_2),
        Recipe("3.3", "Stability versus k_rel at landing angles 68.5, 69, 69.5 deg",
               "the optimal k_rel of both constants rises with beta and stays near 20", *v33),
        Recipe("3.4", "Stability versus k_rel at CoT 0.12, 0.13, 0.14",
               "optimal values close to 20; stable solutions only around 20", *v34),
        Recipe("3.5", "Stability versus k_rel at speeds 0.95, 1, 1.05",
               "optimal k_rel near 20; decay optimum slightly below 20, contraction optimum slightly above", *v35),
        Recipe("3.6", "Decay constant versus k_rel over 27 animal parameter combinations",
               "most stable solutions and every optimum inside or near k_rel 7-27",
               _studies_3_6, _grid_3_6("max_abs_eigenvalue", "max|eig|"), _find_3_6("max_abs_eigenvalue")),
        Recipe("3.7", "Contraction constant versus k_rel over 27 animal parameter combinations",
               "an optimum in every panel, rising with beta and speed, inside k_rel 7-27",
               _studies_3_6, _grid_3_6("contraction", "r"), _find_3_6("contraction")),
        Recipe("3.8", "Where periodic and stable orbits exist, and their best stability",
               "periodic orbits mostly exist within and near k_rel 7-27",
               _studies_3_6, _draw_3_8, _find_3_8),
        Recipe("4.6", "Trunk-SLIP max|eig| versus feedback gains and references, four cases",
               "stable regions for each case (shaded) around the Table 4.2 values",
               _trunk_sweeps(_trunk_params), _draw_trunk(_trunk_params), _find_trunk(_trunk_params)),
        Recipe("4.7", "Trunk-SLIP max|eig| versus leg stiffness and damping, four cases",
               "stable over ranges of k and c for each case",
               _trunk_sweeps(lambda case: _trunk_physical()), _draw_trunk(lambda case: _trunk_physical()),
               _find_trunk(lambda case: _trunk_physical())),
        Recipe("4.8", "Trunk-SLIP basins, proprioceptive vs exproprioceptive stance (cases c, d)",
               "both have basins around the fixed point (cases a, b are unstable here, conventions.md)", *b48),
        Recipe("4.9", "Trunk-SLIP basin with combined feedback", "a basin around the fixed point", *b49),
        Recipe("5.6", "Biped after -0.2 m/s: (a) real-time layer vs (b) + speed feedback",
               "both recover; speed feedback recovers faster (conventions.md: ~15 s vs ~7 s)", *p56),
        Recipe("5.7", "Biped basins: (a) vs (b) + speed feedback", "speed feedback enlarges the basin", *b57),
        Recipe("5.9", "Biped after -0.5 m/s: (b) vs (b) + transition regulator",
               "without the regulator it falls; with it, it recovers", *p59),
        Recipe("5.10", "Biped after -10 deg trunk: (b) vs (b) + transition regulator",
               "the transition regulator recovers faster", *p510),
        Recipe("5.11", "Biped basins: (b) vs (b) + transition regulator",
               "the transition regulator enlarges the basin", *b511),
        Recipe("5.12", "Biped after -0.2 m/s: without vs with the speed regulator",
               "with the regulator the speed settles exactly at v_cmd; without it below v_des", *p512),
        Recipe("5.13", "Biped basins: without vs with the speed regulator", "the basins are almost identical", *b513),
        Recipe("5.14", "Biped max|eig| versus physical parameters (all three layers)",
               "stable over a wide range of every parameter", _studies_5_14, _draw_5_14, _find_5_14),
    ]
    return {r.figure: r for r in recipes}


RECIPES = _recipes()


def resolve(names: Sequence[str]) -> list[Recipe]:
    """The recipes named (``2.3``, ``fig2.3``, ``all``), in thesis order; ConfigError for an unknown one."""
    chosen: list[str] = []
    for name in names:
        key = name.lower().removeprefix("fig").removeprefix("ure").lstrip("_ .").replace("_", ".")
        if key == "all":
            chosen += list(RECIPES)
        elif key in RECIPES:
            chosen.append(key)
        else:
            raise ConfigError(f"unknown figure {name!r}; supported: {', '.join(RECIPES)} or all")
    return [RECIPES[k] for k in dict.fromkeys(chosen)]


# running ------------------------------------------------------------------------------------------------


class _Tee(io.StringIO):
    """Keeps what a study writes to stderr (for the error message and its log) and shows it (progress)."""

    def __init__(self, stream: Any) -> None:
        super().__init__()
        self.stream = stream

    def write(self, text: str) -> int:
        self.stream.write(text)
        return super().write(text)

    def flush(self) -> None:
        self.stream.flush()


def run_study(study: Study, directory: Path, workers: int | None, fresh: bool) -> None:
    """Run (or resume) one study in ``directory``; its printed output goes to ``directory/log.txt``."""
    from slip_sim.cli import analyze as cli

    argv = [*study.argv, "--out", str(directory), "--json", "--no-plot"]
    if study.argv[0] == "perturb":
        if not fresh and (directory / "results.json").exists():
            return  # a finished perturbation response (it has no resume of its own; it takes seconds)
    else:
        argv += ["--workers", str(workers)] if workers else []
        argv += ["--fresh"] if fresh else []
    directory.mkdir(parents=True, exist_ok=True)
    log, errors = io.StringIO(), _Tee(sys.stderr)
    try:
        with contextlib.redirect_stdout(log), contextlib.redirect_stderr(errors):
            code = cli.main(argv)
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 2
    (directory / "log.txt").write_text(log.getvalue() + errors.getvalue())
    if code == cli.EXIT_INTERRUPTED:
        raise KeyboardInterrupt
    if code != 0:
        lines = [ln for ln in errors.getvalue().splitlines() if ln.strip()] or ["(no message)"]
        raise ReproduceError(f"study {study.key} (slip-analyze {' '.join(study.argv)}) failed: {lines[-1]}")


def load(studies: Sequence[Study], root: Path) -> Data:
    data = Data()
    for study in studies:
        directory = root / study.key
        if (directory / "results.csv").exists():
            data.rows[study.key] = read_rows(directory / "results.csv")
        if (directory / "results.json").exists():
            report = json.loads((directory / "results.json").read_text())
            report.pop("rows", None)
            report.pop("returned_at", None)
            data.reports[study.key] = report
    return data


def write_csv(path: Path, data: Data) -> None:
    columns: dict[str, None] = {"study": None}
    for rows in data.rows.values():
        for row in rows[:1]:
            columns.update(dict.fromkeys(row))
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(columns), lineterminator="\n")
        writer.writeheader()
        for key, rows in data.rows.items():
            for row in rows:
                writer.writerow({"study": key, **row})


def draw(recipe: Recipe, data: Data, path: Path) -> None:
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
    recipe.draw(data, fig)
    fig.suptitle(f"Fig {recipe.figure} (slip_biped): {recipe.title}", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)


@dataclass
class Outcome:
    recipe: Recipe
    finding: str
    seconds: float
    error: str = ""


def reproduce(recipes: Sequence[Recipe], out: Path, *, quick: bool = False, workers: int | None = None,
              fresh: bool = False, log: Callable[[str], None] = lambda s: print(s, file=sys.stderr)) -> list[Outcome]:
    """Compute and draw each recipe into ``out``; a failing figure is reported and the others go on."""
    root = out / ("studies-quick" if quick else "studies")
    out.mkdir(parents=True, exist_ok=True)
    outcomes: list[Outcome] = []
    done: set[str] = set()  # studies run in this call (shared between figures)
    for n, recipe in enumerate(recipes, 1):
        start = time.monotonic()
        studies = recipe.studies(quick)
        try:
            for k, study in enumerate(studies, 1):
                if study.key not in done:
                    log(f"[{n}/{len(recipes)}] Fig {recipe.figure}: study {k}/{len(studies)} {study.key}")
                    run_study(study, root / study.key, workers, fresh)
                    done.add(study.key)
            data = load(studies, root)
            write_csv(out / f"{recipe.stem}.csv", data)
            draw(recipe, data, out / f"{recipe.stem}.png")
            finding = recipe.finding(data)
            outcomes.append(Outcome(recipe, finding, time.monotonic() - start))
            log(f"[{n}/{len(recipes)}] Fig {recipe.figure}: {finding} ({time.monotonic() - start:.0f} s)")
        except ReproduceError as exc:
            outcomes.append(Outcome(recipe, "", time.monotonic() - start, str(exc)))
            log(f"[{n}/{len(recipes)}] Fig {recipe.figure}: FAILED: {exc}")
        write_index(out, outcomes[-1:], quick)  # after every figure: an interrupted run keeps what it drew
    return outcomes


def write_index(out: Path, outcomes: Sequence[Outcome], quick: bool) -> None:
    """OUT/index.md: each figure's image, what the thesis claims and what we find (merged with earlier runs)."""
    path = out / "index.md"
    sections: dict[str, str] = {}
    if path.exists():
        for block in path.read_text().split("\n## ")[1:]:
            sections[block.split(" ", 2)[1]] = "## " + block.rstrip("\n") + "\n"
    for o in outcomes:
        found = f"FAILED: {o.error}" if o.error else o.finding
        sections[o.recipe.figure] = (
            f"## Fig {o.recipe.figure} {o.recipe.title}\n\n![Fig {o.recipe.figure}]({o.recipe.stem}.png)\n\n"
            f"- thesis: {o.recipe.claim}\n- slip_biped{' (--quick grid)' if quick else ''}: {found}\n"
            f"- data: [{o.recipe.stem}.csv]({o.recipe.stem}.csv)\n")
    order = list(RECIPES)
    text = "# Thesis figures regenerated by `slip-analyze reproduce`\n\n" + "\n".join(
        sections[k] for k in sorted(sections, key=lambda k: order.index(k) if k in order else len(order)))
    path.write_text(text)
