"""``slip-analyze figures FIGURE|all``: the thesis's figures that our models support, as recipes of studies.

A figure is a :class:`Recipe`: the studies that compute its data (:mod:`slip_sim.analysis.studies`,
each in its own resumable directory ``OUT/studies/KEY``, shared by the figures that need the same data)
and a one-line finding computed from the data next to what the thesis claims; its drawing, with the
thesis's axes, reference lines and shaded biological regions, is :mod:`slip_sim.figures.thesis`.
Output per figure (:func:`make_figures`): ``OUT/fig_2_3.png``, ``OUT/fig_2_3.csv`` (every row of its
studies, with the study's key in a ``study`` column) and a section of ``OUT/index.md``.

``quick`` runs every study on a coarse grid (minutes for all figures; for tests and a first look);
its studies live under ``OUT/studies-quick`` so they never mix with full ones.
"""

from __future__ import annotations

import csv
import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache, partial
from pathlib import Path
from typing import Any

import numpy as np

from slip_sim.analysis.engines import EngineError
from slip_sim.analysis.parallel import ParallelError, PoolRunner, default_workers
from slip_sim.analysis.return_map import FixedPointError
from slip_sim.analysis.studies import (
    BasinRequest,
    ModelRequest,
    PerturbRequest,
    StudyProgress,
    SweepRequest,
    min_cot_request,
    run_basin_study,
    run_perturb_study,
    run_sweep_study,
    stability_request,
)
from slip_sim.config import ConfigError, config_dir, load_config
from slip_sim.progress import ProgressSink

# (the study requests and runners above are imported as slip-analyze's commands import them)
Row = dict[str, Any]
BIO_STIFFNESS = (7.0, 27.0)  # biologically preferred relative leg stiffness (Figs 2.4, 3.6-3.8)
BIO_COT = (0.09, 0.2)  # biologically observed mechanical CoT (Fig 2.4)
HUMAN_STIFFNESS = 20.0  # human preferred relative leg stiffness [8] (Figs 3.2-3.5)
HUMAN_COT = 0.13  # human mechanical CoT used by the thesis for ch. 3 [80] (the dot of Fig 2.3)


StudyRequest = SweepRequest | BasinRequest | PerturbRequest
#: (command, total, done already, unit) -> the sink a study reports to
FigureProgress = Callable[[str, int, int, str], ProgressSink]
#: draws a recipe's data into a PNG (:func:`slip_sim.figures.thesis.draw`)
Drawer = Callable[["Recipe", "Data", Path], None]


@dataclass(frozen=True)
class Study:
    """One study: its directory key under ``studies/``, the equivalent ``slip-analyze`` command line
    (without --out) and the request it runs."""

    key: str
    argv: tuple[str, ...]
    request: StudyRequest

    @property
    def command(self) -> str:
        return self.argv[0]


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
    finding: Callable[[Data], str]

    @property
    def stem(self) -> str:
        return "fig_" + self.figure.replace(".", "_")


class FigureError(Exception):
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


def config_guess(config: str) -> dict[str, float]:
    return {k: float(v) for k, v in _raw(config)["guess"].items()}


def config_control(config: str) -> dict[str, Any]:
    return dict(_raw(config)["control"])


def config_physical(config: str) -> dict[str, float]:
    return {k: float(v) for k, v in _raw(config)["physical"].items()}


def _cfg(config: str) -> str:  # a name in config/ or a path
    return str(config_dir() / config)


def _sweep_study(model: str, config: str, key: str, item: str) -> Study:
    """``sweep MODEL --config CONFIG --range ITEM``."""
    return Study(key, ("sweep", model, "--config", _cfg(config), "--range", item),
                 SweepRequest(ModelRequest(model, _cfg(config)), (item,)))


def _span(center: float, half: float, n: int) -> str:
    return f"{center - half:.6g}:{center + half:.6g}:{n}"


def _two_sided(key: str, make: Callable[[str, str], Study], name: str, nominal: float, low: float, high: float,
               n: int) -> list[Study]:
    """A continuation sweep of ``name`` from its nominal value down to ``low`` and up to ``high`` (two
    studies, so both branches start at the configured orbit); ``make(key, range item)`` builds each."""
    down = max(2, round(n * (nominal - low) / (high - low)) + 1)
    up = max(2, n - down + 2)
    return [make(f"{key}-down", f"{name}={nominal:.6g}:{low:.6g}:{down}"),
            make(f"{key}-up", f"{name}={nominal:.6g}:{high:.6g}:{up}")]


def branch(data: Data, key: str, x: str, y: str) -> tuple[np.ndarray, np.ndarray]:
    """The ok rows of the -down and -up studies of ``key`` (or of ``key`` itself), sorted by x."""
    rows = data.ok(f"{key}-down") + data.ok(f"{key}-up") + data.ok(key)
    pairs = sorted({(float(r[x]), float(r[y])) for r in rows if math.isfinite(float(r[y]))})
    return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])


def argmin(xs: np.ndarray, ys: np.ndarray) -> tuple[float, float]:
    if xs.size == 0:
        return math.nan, math.nan
    i = int(np.nanargmin(ys))
    return float(xs[i]), float(ys[i])


# chapter 2: minimum cost of transport ---------------------------------------------------------------


def _min_cot(key: str, beta: float, speed: float, quick: bool, lo: float = 5.0, hi: float = 40.0) -> Study:
    n = 8 if quick else round(hi - lo) + 1
    item = f"relative_stiffness={lo:g}:{hi:g}:{n}"
    request = min_cot_request(ModelRequest("actuated-slip", sets=("step=0.005",)), (item,), f"{speed:g}",
                              landing_angle=float(f"{beta:g}"))
    return Study(key, ("min-cot", "--range", item, "--landing-angle", f"{beta:g}", "--mean-speed", f"{speed:g}",
                       "--set", "step=0.005"), request)


def cot_curve(data: Data, key: str) -> tuple[np.ndarray, np.ndarray]:
    rows = [r for r in data.ok(key) if math.isfinite(float(r["objective"]))]
    rows.sort(key=lambda r: r["relative_stiffness"])
    return (np.array([r["relative_stiffness"] for r in rows], float), np.array([r["objective"] for r in rows], float))


def _studies_2_3(quick: bool) -> list[Study]:
    return [_min_cot("mincot-b69-u1.1", 69, 1.1, quick)]


def grid_step(data: Data, key: str, column: str) -> float:
    """The median spacing of a study's grid values of ``column`` (every row, converged or not)."""
    values = np.unique([float(r[column]) for r in data.rows.get(key, [])])
    return float(np.median(np.diff(values))) if values.size > 1 else math.nan


def _find_2_3(data: Data) -> str:
    x, y = argmin(*cot_curve(data, "mincot-b69-u1.1"))
    step = grid_step(data, "mincot-b69-u1.1", "relative_stiffness")
    return f"minimum CoT {y:.4f} at k_rel {x:.1f} (grid step {step:.3g})"


SPEEDS_2_4 = (0.9, 1.2, 1.5)
ANGLES_2_5 = (62.0, 65.0, 68.0)


def _studies_2_4(quick: bool) -> list[Study]:
    return [_min_cot(f"mincot-b65-u{u:g}", 65, u, quick) for u in SPEEDS_2_4]


def _studies_2_5(quick: bool) -> list[Study]:
    return [_min_cot(f"mincot-b{b:g}-u1.2", b, 1.2, quick) for b in ANGLES_2_5]


def _find_panels(keys: Sequence[str], labels: Sequence[str]) -> Callable[[Data], str]:
    def find(data: Data) -> str:
        parts = []
        for key, label in zip(keys, labels, strict=True):
            x, y = argmin(*cot_curve(data, key))
            parts.append(f"{label}: {y:.3f} at k_rel {x:.0f}")
        return "; ".join(parts)
    return find


_GENERAL_SPEEDS = (0.9, 1.1, 1.3, 1.5, 1.7)
_GENERAL_ANGLES = (60.0, 62.5, 65.0, 67.5, 70.0)


def _studies_2_6(quick: bool) -> list[Study]:
    speeds = (0.9, 1.3, 1.7) if quick else _GENERAL_SPEEDS
    angles = (60.0, 65.0, 70.0) if quick else _GENERAL_ANGLES
    return [_min_cot(f"mincot-b{b:g}-u{u:g}", b, u, quick) for u in speeds for b in angles]


def composite(data: Data) -> tuple[np.ndarray, np.ndarray]:
    best: dict[float, float] = {}
    for key in data.rows:
        for x, y in zip(*cot_curve(data, key), strict=True):
            best[float(x)] = min(best.get(float(x), math.inf), float(y))
    xs = np.array(sorted(best))
    return xs, np.array([best[x] for x in xs])


def _find_2_6(data: Data) -> str:
    xs, ys = composite(data)
    inside = ys[(xs >= BIO_STIFFNESS[0]) & (xs <= BIO_STIFFNESS[1])]
    outside = ys[(xs < BIO_STIFFNESS[0]) | (xs > BIO_STIFFNESS[1])]
    x, y = argmin(xs, ys)
    return (f"composite minimum {y:.3f} at k_rel {x:.0f}; inside k_rel 7-27 the composite spans "
            f"{np.min(inside):.3f}-{np.max(inside):.3f}; outside it reaches {np.max(outside):.3f}"
            if inside.size and outside.size else f"composite minimum {y:.3f} at k_rel {x:.0f}")


# chapter 3: local stability --------------------------------------------------------------------------


def _stability(key: str, beta: float, speed: float, cot: float, quick: bool) -> list[Study]:
    def make(study_key: str, item: str) -> Study:
        argv = ("stability", "--landing-angle", f"{beta:g}", "--mean-speed", f"{speed:g}", "--cot", f"{cot:g}",
                "--range", item)
        return Study(study_key, argv, stability_request(ModelRequest("actuated-slip"), (item,), f"{speed:g}",
                                                        f"{cot:g}", landing_angle=float(f"{beta:g}")))

    n = 8 if quick else 71
    return _two_sided(key, make, "relative_stiffness", 20.0, 5.0, 40.0, n)


def stab_key(beta: float, speed: float, cot: float) -> str:
    return f"stab-b{beta:g}-u{speed:g}-c{cot:g}"


def _studies_3_2(quick: bool) -> list[Study]:
    return _stability(stab_key(69, 1, 0.13), 69, 1, 0.13, quick)


def stable_interval(xs: np.ndarray, ys: np.ndarray) -> str:
    stable = xs[ys < 1]
    return f"{stable.min():.4g}-{stable.max():.4g}" if stable.size else "none"


def _find_3_2(data: Data) -> str:
    key = stab_key(69, 1, 0.13)
    xe, ye = branch(data, key, "relative_stiffness", "max_abs_eigenvalue")
    xr, yr = branch(data, key, "relative_stiffness", "contraction")
    x1, y1 = argmin(xe, ye)
    x2, y2 = argmin(xr, yr)
    step = float(np.median(np.diff(xe))) if xe.size > 1 else math.nan
    return (f"stable for k_rel {stable_interval(xe, ye)} (grid {step:.2g}); min max|eig| {y1:.3f} at {x1:.1f}; "
            f"min r {y2:.3f} at {x2:.1f}")


Triple = tuple[float, float, float]
#: Figs 3.3-3.5: (landing angle, speed, CoT) per panel and the panel labels
VARIATIONS: dict[str, tuple[list[Triple], list[str]]] = {
    "3.3": ([(68.5, 1, 0.13), (69, 1, 0.13), (69.5, 1, 0.13)], ["beta 68.5", "beta 69", "beta 69.5"]),
    "3.4": ([(69, 1, 0.12), (69, 1, 0.13), (69, 1, 0.14)], ["CoT 0.12", "CoT 0.13", "CoT 0.14"]),
    "3.5": ([(69, 0.95, 0.13), (69, 1, 0.13), (69, 1.05, 0.13)], ["speed 0.95", "speed 1", "speed 1.05"]),
}


def _variation(combos: Sequence[Triple], labels: Sequence[str]) -> tuple[
        Callable[[bool], list[Study]], Callable[[Data], str]]:
    def studies(quick: bool) -> list[Study]:
        return [s for b, u, c in combos for s in _stability(stab_key(b, u, c), b, u, c, quick)]

    def find(data: Data) -> str:
        parts = []
        for (b, u, c), label in zip(combos, labels, strict=True):
            key = stab_key(b, u, c)
            xe, ye = branch(data, key, "relative_stiffness", "max_abs_eigenvalue")
            xr, yr = branch(data, key, "relative_stiffness", "contraction")
            parts.append(f"{label}: argmin max|eig| {argmin(xe, ye)[0]:.1f}, argmin r {argmin(xr, yr)[0]:.1f}, "
                         f"stable {stable_interval(xe, ye)}")
        return "; ".join(parts)

    return studies, find


COMBOS_3_6 = [(b, u, c) for u in (0.9, 1.2, 1.5) for b in (60.0, 65.0, 70.0) for c in (0.1, 0.15, 0.2)]


def _studies_3_6(quick: bool) -> list[Study]:
    combos = [(b, u, c) for b, u, c in COMBOS_3_6 if not quick or (u == 1.2 and b == 65.0)]
    return [s for b, u, c in combos for s in _stability(stab_key(b, u, c), b, u, c, quick)]


def _argmins_3_6(data: Data, column: str) -> list[float]:
    found = []
    for b, u, c in COMBOS_3_6:
        xs, ys = branch(data, stab_key(b, u, c), "relative_stiffness", column)
        if xs.size:
            found.append(argmin(xs, ys)[0])
    return found


def _find_3_6(column: str) -> Callable[[Data], str]:
    def find(data: Data) -> str:
        found = _argmins_3_6(data, column)
        inside = sum(BIO_STIFFNESS[0] <= x <= BIO_STIFFNESS[1] for x in found)
        return (f"optimal k_rel (argmin) inside 7-27 for {inside} of {len(found)} branches found; "
                f"argmins span {min(found):.1f}-{max(found):.1f}" if found else "no branch found")
    return find


def _find_3_8(data: Data) -> str:
    periodic: list[float] = []
    stable: list[float] = []
    for b, u, c in COMBOS_3_6:
        xs, ys = branch(data, stab_key(b, u, c), "relative_stiffness", "max_abs_eigenvalue")
        periodic += list(xs)
        stable += list(xs[ys < 1])
    share = np.mean([BIO_STIFFNESS[0] <= x <= BIO_STIFFNESS[1] for x in stable]) if stable else math.nan
    return (f"periodic orbits found for k_rel {min(periodic):.1f}-{max(periodic):.1f}; "
            f"{100 * share:.0f} % of the stable grid points lie in k_rel 7-27" if periodic else "no orbit found")


# chapter 4: Trunk-SLIP ------------------------------------------------------------------------------

TRUNK_CASES = ("a", "b", "c", "d")
TRUNK_LABEL = {"a": "(a) pro flight, pro stance", "b": "(b) pro flight, expro stance",
                "c": "(c) expro flight, pro stance", "d": "(d) expro flight, expro stance",
                "combined": "combined (eq 4.17)"}


def trunk_params(case: str) -> list[tuple[str, str, float, float, float]]:
    """(key, label, nominal, low, high) of the control parameters of a case (Fig 4.6 rows)."""
    control = config_control(f"trunk_slip_case_{case}.yaml")
    kp, kd = float(control["kp"]), float(control["kd"])
    rows = [("kp", "K_p (N m/rad)", kp, 0.0, 2.0 * kp), ("kd", "K_d (N m s/rad)", kd, 0.0, 4.0 * kd)]
    references = (((("trunk_reference_deg", "alpha_r (deg)"), ("stance_reference_deg", "phi_r (deg)")), 10.0),
                  ((("landing_angle_deg", "beta_r (deg)"), ("leg_reference_deg", "theta_r (deg)")), 5.0))
    for options, half in references:  # the stance reference, then the flight (leg) reference of the case
        key, label = next((k, name) for k, name in options if k in control)
        ref = float(control[key])
        rows.append((key, label, ref, ref - half, ref + half))
    return rows


def trunk_physical(case: str = "d") -> list[tuple[str, str, float, float, float]]:
    """(key, label, nominal, low, high) of the leg stiffness and damping (Fig 4.7 rows; case d's values for
    every case: the four cases share the physical parameters)."""
    p = config_physical("trunk_slip_case_d.yaml")
    return [("stiffness", "leg stiffness k (N/m)", p["stiffness"], 0.5 * p["stiffness"], 2.0 * p["stiffness"]),
            ("damping", "leg damping c (N s/m)", p["damping"], 0.0, 4.0 * p["damping"])]


def _trunk_sweeps(params: Callable[[str], list[tuple[str, str, float, float, float]]]) -> Callable[
        [bool], list[Study]]:
    def studies(quick: bool) -> list[Study]:
        out = []
        for case in TRUNK_CASES:
            for key, _label, nominal, low, high in params(case):
                out += _two_sided(f"trunk-{case}-{key}",
                                  partial(_sweep_study, "trunk-slip", f"trunk_slip_case_{case}.yaml"),
                                  key, nominal, low, high, 6 if quick else 41)
        return out
    return studies


def _find_trunk(params: Callable[[str], list[tuple[str, str, float, float, float]]]) -> Callable[[Data], str]:
    def find(data: Data) -> str:
        parts = []
        for case in TRUNK_CASES:
            best = [float(np.min(ys)) for key, *_ in params(case)
                    for ys in [branch(data, f"trunk-{case}-{key}", key, "max_abs_eigenvalue")[1]] if ys.size]
            parts.append(f"({case}) lowest max|eig| {min(best):.3f}" if best else f"({case}) no orbit")
        return "; ".join(parts)
    return find


def _basin_study(key: str, model: str, config: str, x: tuple[str, float, float], y: tuple[str, float, float],
                 n: int) -> Study:
    x_item, y_item = f"{x[0]}={_span(x[1], x[2], n)}", f"{y[0]}={_span(y[1], y[2], n)}"
    return Study(key, ("basin", model, "--config", _cfg(config), "--x", x_item, "--y", y_item),
                 BasinRequest(ModelRequest(model, _cfg(config)), x_item, y_item))


def _trunk_slices(case: str, quick: bool) -> list[Study]:
    g = config_guess(f"trunk_slip_case_{case}.yaml")
    n = 8 if quick else 100
    cfg = f"trunk_slip_case_{case}.yaml"
    return [_basin_study(f"basin-trunk-{case}-v-delta", "trunk-slip", cfg, ("speed_mps", g["speed_mps"], 1.0),
                         ("velocity_angle_deg", g["velocity_angle_deg"], 10.0), n),
            _basin_study(f"basin-trunk-{case}-alpha", "trunk-slip", cfg,
                         ("trunk_angle_deg", g["trunk_angle_deg"], 30.0),
                         ("trunk_rate_deg_s", g["trunk_rate_deg_s"], 300.0), n)]


def _basin_area(data: Data, key: str) -> str:
    summary = data.reports.get(key, {}).get("summary", {})
    if "area" not in summary:
        return "n/a"
    return f"{summary['area']:.4g} ({100 * summary['fraction']:.0f} %)"


BasinColumn = tuple[str, str, Callable[[bool], list[Study]]]


def _basin_recipe(columns: Sequence[BasinColumn]) -> tuple[Callable[[bool], list[Study]], Callable[[Data], str]]:
    """Columns of (label, key prefix, studies): each column two slices, (v, delta) above (alpha, alpha_dot)."""
    def studies(quick: bool) -> list[Study]:
        return [s for _label, _prefix, make in columns for s in make(quick)]

    def find(data: Data) -> str:
        return "; ".join(f"{label}: (v, delta) {_basin_area(data, f'{prefix}-v-delta')}, (alpha, alpha_dot) "
                         f"{_basin_area(data, f'{prefix}-alpha')}" for label, prefix, _make in columns)

    return studies, find


# chapter 5: the biped ----------------------------------------------------------------------------------

BIPED_LABEL = {"biped.yaml": "(a) real-time layer", "biped_speed_feedback.yaml": "(b) + speed feedback",
                "biped_transition.yaml": "(b) + transition regulator",
                "biped_speed_regulator.yaml": "all three layers"}


def biped_slices(config: str, quick: bool = False, n: int | None = None) -> list[Study]:
    """The (v, delta) and (alpha, alpha_dot) basin slices of a biped configuration (a name in config/ or a
    path), centred on its guess: v +- 1.5 m/s, delta +- 12 deg, alpha +- 40 deg, alpha_dot +- 400 deg/s."""
    g = config_guess(config)
    n = n if n is not None else (8 if quick else 60)
    prefix = "basin-" + Path(config).stem
    return [_basin_study(f"{prefix}-v-delta", "biped", config, ("speed_mps", g["speed_mps"], 1.5),
                         ("velocity_angle_deg", g["velocity_angle_deg"], 12.0), n),
            _basin_study(f"{prefix}-alpha", "biped", config, ("trunk_angle_deg", g["trunk_angle_deg"], 40.0),
                         ("trunk_rate_deg_s", g["trunk_rate_deg_s"], 400.0), n)]


def _biped_columns(configs: Sequence[str]) -> list[BasinColumn]:
    return [(BIPED_LABEL[c], "basin-" + c.removesuffix(".yaml"), partial(biped_slices, c)) for c in configs]


#: the basin figures: their columns of (label, key prefix, studies)
BASINS: dict[str, list[BasinColumn]] = {
    "4.8": [(TRUNK_LABEL[c], f"basin-trunk-{c}", partial(_trunk_slices, c)) for c in ("c", "d")],
    "4.9": [(TRUNK_LABEL["combined"], "basin-trunk-combined", partial(_trunk_slices, "combined"))],
    "5.7": _biped_columns(["biped.yaml", "biped_speed_feedback.yaml"]),
    "5.11": _biped_columns(["biped_speed_feedback.yaml", "biped_transition.yaml"]),
    "5.13": _biped_columns(["biped_transition.yaml", "biped_speed_regulator.yaml"]),
}
#: the perturbation figures: (configurations, perturbation, strides)
PERTURBS: dict[str, tuple[list[str], str, int]] = {
    "5.6": (["biped.yaml", "biped_speed_feedback.yaml"], "speed_mps=-0.2", 40),
    "5.9": (["biped_speed_feedback.yaml", "biped_transition.yaml"], "speed_mps=-0.5", 40),
    "5.10": (["biped_speed_feedback.yaml", "biped_transition.yaml"], "trunk_angle_deg=-10", 40),
    "5.12": (["biped_transition.yaml", "biped_speed_regulator.yaml"], "speed_mps=-0.2", 60),
}


def perturb_key(config: str, delta: str) -> str:
    """The study key of a perturbation response of a configuration."""
    return f"perturb-{config.removesuffix('.yaml')}-{delta.replace('=', '')}"


def _biped_perturb(configs: Sequence[str], delta: str, strides: int) -> tuple[
        Callable[[bool], list[Study]], Callable[[Data], str]]:
    def studies(quick: bool) -> list[Study]:
        out = []
        for c in configs:
            n = min(strides, 12) if quick else strides
            out.append(Study(perturb_key(c, delta), ("perturb", "biped", "--config", _cfg(c), "--delta", delta,
                                                     "--at-stride", "2", "--strides", str(n)),
                             PerturbRequest(ModelRequest("biped", _cfg(c)), (delta,), strides=n, at_stride=2)))
        return out

    def find(data: Data) -> str:
        return "; ".join(f"{BIPED_LABEL[c]}: "
                         f"{outcome_text(data.reports.get(perturb_key(c, delta), {}).get('summary', {}))}"
                         for c in configs)

    return studies, find


def outcome_text(summary: Mapping[str, Any]) -> str:
    if summary.get("fell_at") is not None:
        return f"falls in stride {summary['fell_at']}"
    if summary.get("recovery_time") is not None:
        return f"recovers in {summary['recovery_time']:.1f} s"
    return "not back in the neighbourhood" if summary else "n/a"


PHYSICAL_5_14 = (("body_mass", "m_b (kg)"), ("leg_mass", "m_l (kg)"), ("body_inertia", "I_b (kg m^2)"),
                  ("leg_inertia", "I_l (kg m^2)"), ("hip_to_body_com", "r0 (m)"), ("hip_to_leg_com", "r_l (m)"),
                  ("stiffness", "k (N/m)"), ("damping", "c (N s/m)"), ("leg_length", "l0 (m)"))
CONFIG_5_14 = "biped_speed_regulator.yaml"


def _studies_5_14(quick: bool) -> list[Study]:
    p = config_physical(CONFIG_5_14)
    out = []
    for name, _label in (PHYSICAL_5_14[:3] if quick else PHYSICAL_5_14):
        nominal = p[name]
        low, high = (0.0, 3 * nominal) if name == "damping" else (0.6 * nominal, 1.4 * nominal)
        if name == "stiffness":
            low, high = 0.8 * nominal, 1.5 * nominal
        if name == "leg_length":
            low, high = 0.9 * nominal, 1.1 * nominal
        out += _two_sided(f"biped-{name}", partial(_sweep_study, "biped", CONFIG_5_14), name,
                          nominal, low, high, 4 if quick else 25)
    return out


def _find_5_14(data: Data) -> str:
    parts = []
    for name, label in PHYSICAL_5_14:
        xs, ys = branch(data, f"biped-{name}", name, "max_abs_eigenvalue")
        if xs.size:
            parts.append(f"{label.split(' ')[0]} stable {stable_interval(xs, ys)} (of {xs.min():.3g}-{xs.max():.3g})")
    return "; ".join(parts)


# the registry ----------------------------------------------------------------------------------------


def _recipes() -> dict[str, Recipe]:
    v33, v34, v35 = (_variation(*VARIATIONS[f]) for f in ("3.3", "3.4", "3.5"))
    b48, b49, b57, b511, b513 = (_basin_recipe(BASINS[f]) for f in ("4.8", "4.9", "5.7", "5.11", "5.13"))
    p56, p59, p510, p512 = (_biped_perturb(*PERTURBS[f]) for f in ("5.6", "5.9", "5.10", "5.12"))
    speeds = [f"speed {u:g}" for u in SPEEDS_2_4]
    angles = [f"beta {b:g}" for b in ANGLES_2_5]
    recipes = [
        Recipe("2.3", "Lowest CoT versus relative stiffness, human parameters",
               "a sharp minimum at the human point (k_rel ~20, CoT ~0.115 per docs/conventions.md)",
               _studies_2_3, _find_2_3),
        Recipe("2.4", "Lowest CoT versus relative stiffness at speeds 0.9, 1.2, 1.5 (beta 65 deg)",
               "the optimal k_rel rises with speed; min CoT rises a little, then falls; all inside 7-27 / 0.09-0.2",
               _studies_2_4, _find_panels([f"mincot-b65-u{u:g}" for u in SPEEDS_2_4], speeds)),
        Recipe("2.5", "Lowest CoT versus relative stiffness at landing angles 62, 65, 68 deg (speed 1.2)",
               "as beta rises the min CoT falls and the optimal k_rel rises",
               _studies_2_5, _find_panels([f"mincot-b{b:g}-u1.2" for b in ANGLES_2_5], angles)),
        Recipe("2.6", "Composite lowest CoT over animal speeds and landing angles",
               "an energy well over k_rel 7-27 with CoT 0.09-0.2; the overall minimum below 0.09; above 0.2 outside",
               _studies_2_6, _find_2_6),
        Recipe("3.2", "Decay and contraction constants versus relative stiffness (beta 69, speed 1, CoT 0.13)",
               "stable only near k_rel 20 (docs/conventions.md: 18.3-19.8), min max|eig| ~0.97 near 18.5, min r ~0.58 "
               "near 21.5", _studies_3_2, _find_3_2),
        Recipe("3.3", "Stability versus k_rel at landing angles 68.5, 69, 69.5 deg",
               "the optimal k_rel of both constants rises with beta and stays near 20", *v33),
        Recipe("3.4", "Stability versus k_rel at CoT 0.12, 0.13, 0.14",
               "optimal values close to 20; stable solutions only around 20", *v34),
        Recipe("3.5", "Stability versus k_rel at speeds 0.95, 1, 1.05",
               "optimal k_rel near 20; decay optimum slightly below 20, contraction optimum slightly above", *v35),
        Recipe("3.6", "Decay constant versus k_rel over 27 animal parameter combinations",
               "most stable solutions and every optimum inside or near k_rel 7-27",
               _studies_3_6, _find_3_6("max_abs_eigenvalue")),
        Recipe("3.7", "Contraction constant versus k_rel over 27 animal parameter combinations",
               "an optimum in every panel, rising with beta and speed, inside k_rel 7-27",
               _studies_3_6, _find_3_6("contraction")),
        Recipe("3.8", "Where periodic and stable orbits exist, and their best stability",
               "periodic orbits mostly exist within and near k_rel 7-27",
               _studies_3_6, _find_3_8),
        Recipe("4.6", "Trunk-SLIP max|eig| versus feedback gains and references, four cases",
               "stable regions for each case (shaded) around the Table 4.2 values",
               _trunk_sweeps(trunk_params), _find_trunk(trunk_params)),
        Recipe("4.7", "Trunk-SLIP max|eig| versus leg stiffness and damping, four cases",
               "stable over ranges of k and c for each case",
               _trunk_sweeps(trunk_physical), _find_trunk(trunk_physical)),
        Recipe("4.8", "Trunk-SLIP basins, proprioceptive vs exproprioceptive stance (cases c, d)",
               "both have basins around the fixed point (cases a, b are unstable here, docs/conventions.md)", *b48),
        Recipe("4.9", "Trunk-SLIP basin with combined feedback", "a basin around the fixed point", *b49),
        Recipe("5.6", "Biped after -0.2 m/s: (a) real-time layer vs (b) + speed feedback",
               "both recover; speed feedback recovers faster (docs/conventions.md: ~15 s vs ~7 s)", *p56),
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
               "stable over a wide range of every parameter", _studies_5_14, _find_5_14),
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


def run_study(study: Study, directory: Path, workers: int | None = None, fresh: bool = False,
              progress: StudyProgress | None = None) -> None:
    """Run (or resume) one study in ``directory`` (``results.csv`` and ``results.json``, no figure); a failure
    is a :class:`FigureError` naming the study and its command line."""
    request = study.request
    try:
        if isinstance(request, PerturbRequest):
            if not fresh and (directory / "results.json").exists():
                return  # a finished perturbation response (it has no resume of its own; it takes seconds)
            directory.mkdir(parents=True, exist_ok=True)
            run_perturb_study(request, directory, write_json=True)
        elif isinstance(request, BasinRequest):
            run_basin_study(request, directory, fresh=fresh, workers=workers or None, progress=progress,
                            write_json=True)
        else:
            run_sweep_study(request, directory, fresh=fresh, workers=workers or None, progress=progress,
                            write_json=True)
    except FixedPointError as exc:
        raise FigureError(f"study {study.key} (slip-analyze {' '.join(study.argv)}) failed: "
                             f"no fixed point: {exc}") from None
    except (ConfigError, EngineError, ParallelError) as exc:
        raise FigureError(f"study {study.key} (slip-analyze {' '.join(study.argv)}) failed: {exc}") from None


def load(studies: Sequence[Study], root: Path) -> Data:
    """The rows and reports (results.json without its rows) of the studies found under ``root``."""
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
    """Every row of every study, with the study's key in a ``study`` column."""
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


@dataclass
class Outcome:
    recipe: Recipe
    finding: str
    seconds: float
    error: str = ""


def make_figures(recipes: Sequence[Recipe], out: Path, draw: Drawer, *, quick: bool = False, workers: int | None = None,
              fresh: bool = False, log: Callable[[str], None] | None = None,
              progress: FigureProgress | None = None) -> list[Outcome]:
    """Compute each recipe's studies, write its CSV, ``draw`` its PNG and its section of index.md into ``out``;
    a failing figure is reported (``log``, the outcome's error) and the others go on."""
    def say(line: str) -> None:
        if log is not None:
            log(line)

    root = out / ("studies-quick" if quick else "studies")
    out.mkdir(parents=True, exist_ok=True)
    outcomes: list[Outcome] = []
    done: set[str] = set()  # studies run in this call (shared between figures)
    size = default_workers() if workers is None else workers
    pool: _StudyPool | None = None
    try:
        for n, recipe in enumerate(recipes, 1):
            start = time.monotonic()
            studies = recipe.studies(quick)
            head = f"[{n}/{len(recipes)}] Fig {recipe.figure}"
            try:
                pending = [s for s in studies if s.key not in done]
                side = [s for s in pending if not isinstance(s.request, BasinRequest)] if size > 1 else []
                if len(side) > 1:  # each its own chain: the studies side by side, one per process
                    pool = pool or _StudyPool(size)
                    pool.run(side, root, fresh, done, partial(_prefixed, say, head))
                for k, study in enumerate(studies, 1):
                    if study.key not in done:
                        say(f"{head}: study {k}/{len(studies)} {study.key}")
                        run_study(study, root / study.key, workers, fresh,
                                  partial(progress, study.command) if progress is not None else None)
                        done.add(study.key)
                data = load(studies, root)
                write_csv(out / f"{recipe.stem}.csv", data)
                draw(recipe, data, out / f"{recipe.stem}.png")
                finding = recipe.finding(data)
                outcomes.append(Outcome(recipe, finding, time.monotonic() - start))
                say(f"{head}: {finding} ({time.monotonic() - start:.0f} s)")
            except FigureError as exc:
                outcomes.append(Outcome(recipe, "", time.monotonic() - start, str(exc)))
                say(f"{head}: FAILED: {exc}")
            write_index(out, outcomes[-1:], quick)  # after every figure: an interrupted run keeps what it drew
    except BaseException:
        if pool is not None:
            pool.runner.abort()
        raise
    if pool is not None:
        pool.runner.close()
    return outcomes


def _prefixed(say: Callable[[str], None], head: str, line: str) -> None:
    say(f"{head}: {line}")


def _study_task(task: tuple[Study, Path, bool]) -> tuple[str, float, str]:
    """One study in a worker process, alone there: (key, seconds, error or "")."""
    study, directory, fresh = task
    start = time.monotonic()
    try:
        run_study(study, directory, 1, fresh)
    except FigureError as exc:
        return study.key, time.monotonic() - start, str(exc)
    return study.key, time.monotonic() - start, ""


class _StudyPool:
    """Worker processes that each run whole studies. A sweep is one continuation chain, which one
    process follows point by point; a figure's many sweeps (54 for Fig 3.6) therefore run side by side,
    one per process. Every study is a pure function of its request and writes only its own directory,
    so its rows are the same as when it runs alone."""

    def __init__(self, size: int) -> None:
        self.runner = PoolRunner(size)

    def run(self, studies: Sequence[Study], root: Path, fresh: bool, done: set[str],
            say: Callable[[str], None]) -> None:
        """Run ``studies`` to the end (a failed one does not stop the others), add the finished ones to
        ``done``; then the first failure, if any, as a :class:`FigureError`."""
        pending = {self.runner.submit(_study_task, (s, root / s.key, fresh)): s for s in studies}
        say(f"{len(studies)} studies on {self.runner.description}")
        errors: list[str] = []
        while pending:
            try:
                finished_now = self.runner.wait_any(set(pending))
            except ParallelError as exc:  # not a study's own failure: a worker died or a task raised
                for handle in pending:
                    handle.cancel()
                raise FigureError(str(exc)) from None
            for handle, (key, seconds, error) in finished_now:
                pending.pop(handle)
                if error:
                    errors.append(error)
                else:
                    done.add(key)
                finished = len(studies) - len(pending)
                say(f"study {finished}/{len(studies)} {key} {'FAILED' if error else 'done'} ({seconds:.0f} s)")
        if errors:
            raise FigureError(errors[0])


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
    text = "# Thesis figures regenerated by `slip-analyze figures`\n\n" + "\n".join(
        sections[k] for k in sorted(sections, key=lambda k: order.index(k) if k in order else len(order)))
    path.write_text(text)
