"""Does each control layer help? (thesis ch. 5, measured.) For each layered biped configuration: the
fixed point, max |eig|, recovery (strides) and overshoot after -0.2 m/s, -0.5 m/s and -10 deg trunk
perturbations, the largest survivable speed drop and trunk perturbation (bisection), the
steady-state speed error against the commanded speed, and the areas of two basin slices, (v, delta)
and (alpha, alpha_dot) (basin studies: back in the ch. 4 neighbourhood within 300 strides, on a
``basin_grid`` square grid, see :func:`slip_sim.analysis.thesis_figures.biped_slices` for the extents).
:func:`story` computes one :class:`LayerStory`, :func:`markdown` tabulates them
(``slip-analyze story`` prints the table).

"Survives" = returns to the ch. 4 neighbourhood within ``horizon`` strides without a fall, and stays.
Everything runs on the biped's fast replica (the accurate engine's strides to the last bit), as in the
tuner (:mod:`slip_sim.analysis.tune`).
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from slip_sim.analysis.engines import make_engine, resolve_engine
from slip_sim.analysis.return_map import find_fixed_point
from slip_sim.analysis.survival import Response, largest, respond
from slip_sim.analysis.thesis_figures import biped_slices, load, run_study
from slip_sim.closed_loop import registry
from slip_sim.config import ConfigError, load_config

CONFIGS = ("biped.yaml", "biped_speed_feedback.yaml", "biped_transition.yaml", "biped_speed_regulator.yaml")
PERTURBATIONS = {"dv=-0.2 m/s": {"speed_mps": -0.2}, "dv=-0.5 m/s": {"speed_mps": -0.5},
                 "d_alpha=-10 deg": {"trunk_angle_deg": -10.0}}


@dataclass
class LayerStory:
    config: str
    layers: str
    fixed_point: dict[str, float]
    max_abs_eigenvalue: float
    mean_speed: float
    speed_error: float | None  # mean speed - commanded speed (speed regulator on), m/s
    responses: dict[str, Response]
    largest_speed_drop: float  # m/s
    largest_trunk_drop: float  # deg (negative perturbation of the trunk angle)
    seconds: float
    basin_areas: dict[str, tuple[float, float]] | None = None  # slice -> (area in its units, fraction of grid)


BASIN_SLICES = {"v-delta": "(v, delta) m/s x deg", "alpha": "(alpha, alpha_dot) deg x deg/s"}


def basin_areas(path: Path, grid_size: int) -> dict[str, tuple[float, float]]:
    """Area and grid fraction of the (v, delta) and (alpha, alpha_dot) basin slices of a configuration
    (a :class:`~slip_sim.analysis.thesis_figures.FigureError` if one fails)."""
    studies = biped_slices(str(path.resolve()), n=grid_size)
    with tempfile.TemporaryDirectory(prefix="slip_story_") as tmp:
        for study in studies:
            run_study(study, Path(tmp) / study.key)
        data = load(studies, Path(tmp))
    out = {}
    for study, name in zip(studies, BASIN_SLICES, strict=True):
        summary = data.reports[study.key]["summary"]
        out[name] = (float(summary["area"]), float(summary["fraction"]))
    return out


def story(path: Path, horizon: int, basin_grid: int = 0) -> LayerStory:
    """The layer story of one biped configuration (``basin_grid`` 0: no basin slices)."""
    start = time.perf_counter()
    config = load_config(path)
    if registry.MODEL_SPECS[config.model].legs != 2:
        raise ConfigError(f"{path}: the layer story is for biped configurations (got {config.model})")
    sim = registry.build(config)
    engine = make_engine(sim, resolve_engine(sim, "auto"))
    fp = find_fixed_point(engine.stride, registry.to_internal(sim, config.guess))
    control = config.control
    layers = "real-time" + (" + speed feedback" if control.flight_speed_gain else "") + (
        " + transition regulator" if control.transition_regulator else "") + (
        " + speed regulator" if control.speed_regulator else "")
    error = (fp.stride.mean_speed - control.commanded_speed) if control.speed_regulator else None
    responses = {name: respond(sim, fp, delta, horizon, engine.stride) for name, delta in PERTURBATIONS.items()}
    speed_drop = largest(sim, fp, "speed_mps", 2.0, 0.01, horizon, engine)
    trunk_drop = largest(sim, fp, "trunk_angle_deg", 60.0, 0.25, horizon, engine)
    areas = basin_areas(path, basin_grid) if basin_grid else None
    return LayerStory(
        path.name, layers, registry.to_user(sim, fp.section), fp.max_abs_eigenvalue, fp.stride.mean_speed, error,
        responses, speed_drop, trunk_drop, time.perf_counter() - start, areas)


def markdown(rows: Sequence[LayerStory]) -> str:
    """The stories as one markdown table."""
    def rec(r: Response) -> str:
        if r.recovered_in is not None:
            return f"{r.recovered_in} ({r.overshoot_speed:.3f})"
        return f"falls at {r.fell_at}" if r.fell_at else "no return"

    head = ("| configuration | layers | max abs eig | mean speed (m/s) | " + " | ".join(PERTURBATIONS)
            + " | largest speed drop (m/s) | largest trunk drop (deg) |")
    basins = any(s.basin_areas for s in rows)
    if basins:
        head += "".join(f" basin {label} |" for label in BASIN_SLICES.values())
    lines = [head, "|" + " --- |" * (6 + len(PERTURBATIONS) + (len(BASIN_SLICES) if basins else 0))]
    for s in rows:
        speed = f"{s.mean_speed:.4f}" + (f" (error {s.speed_error:+.1e})" if s.speed_error is not None else "")
        lines.append(f"| `{s.config}` | {s.layers} | {s.max_abs_eigenvalue:.3f} | {speed} | "
                     + " | ".join(rec(s.responses[n]) for n in PERTURBATIONS)
                     + f" | {s.largest_speed_drop:.2f} | {s.largest_trunk_drop:.2f} |"
                     + ("".join(f" {a:.3g} ({100 * f:.0f} %) |" for a, f in (s.basin_areas or {}).values())
                        if basins else ""))
    return "\n".join(lines)
