"""A 2-D slice of the basin of attraction of a fixed point (thesis Figs 4.8, 4.9, 5.7).

Two section components are set on a grid (user units, ``--x speed=3.5:5.5:100``), the others stay at
their fixed-point values. An initial condition is in the basin if the stride map brings it inside the
neighbourhood of the fixed point within ``max_strides`` strides (300, the thesis's rule). The default
neighbourhood is the thesis's ch. 4 one, component by component in the model's internal units:

- speed |dv| < 0.05 (m/s; in actuated-SLIP the same number in its dimensionless speed, sqrt(g l0));
- velocity angle |d delta| < 0.035 rad; trunk angle |d alpha| < 0.018 rad; trunk rate
  |d alpha_dot| < 0.018 rad/s;
- every other component (the biped's leg angles and rate, a controller memory) is not bounded.

``radius`` overrides it per component (user units). The area is the number of grid points in the basin
times the grid cell (dx dy, user units).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from slip_sim.analysis import grid
from slip_sim.analysis.constrained import ModelFactory
from slip_sim.analysis.empirical import NEIGHBOURHOOD
from slip_sim.analysis.store import to_float


def default_radius(names: Sequence[str]) -> tuple[float, ...]:
    """The ch. 4 neighbourhood for these section components (internal units; inf: not bounded)."""
    return tuple(NEIGHBOURHOOD.get(grid.base_name(name), math.inf) for name in names)


@dataclass(frozen=True)
class BasinSpec:
    model: str
    config_text: str
    sets: tuple[tuple[str, object], ...]
    section_names: tuple[str, ...]
    section_in_degrees: tuple[bool, ...]
    x: grid.Axis
    y: grid.Axis
    center: tuple[float, ...]  # the fixed point, internal units
    radius: tuple[float, ...]  # internal units
    max_strides: int
    engine: str
    chunk: int
    engine_label: str = "accurate"  # the engine with its scheme ("fast (rk8)"), in the rows and the study

    @property
    def size(self) -> int:
        return self.x.size * self.y.size

    def ij(self, index: int) -> tuple[int, int]:
        return index % self.x.size, index // self.x.size

    def factory(self) -> ModelFactory:
        return ModelFactory(self.model, self.config_text, self.sets, self.engine)

    def component(self, name: str) -> int:
        return self.section_names.index(name)

    def section(self, index: int) -> np.ndarray:
        i, j = self.ij(index)
        out = np.array(self.center, dtype=float)
        for axis, k in ((self.x, i), (self.y, j)):
            c = self.component(axis.name)
            out[c] = grid.user_to_internal(self.section_in_degrees[c], axis.values[k])
        return out

    def columns(self) -> list[str]:
        return ["index", "ix", "iy", self.x.name, self.y.name, "returned_at", "fell_at", "in_basin", "engine",
                *(f"final_{n}" for n in self.section_names)]

    def study(self) -> dict[str, Any]:
        return {
            "command": "basin", "model": self.model,
            "config_sha256": hashlib.sha256(self.config_text.encode()).hexdigest(),
            "set": [[k, v] for k, v in self.sets], "x": self.x.as_json(), "y": self.y.as_json(),
            "center": list(self.center), "radius": [r if math.isfinite(r) else None for r in self.radius],
            "max_strides": self.max_strides, "engine": self.engine_label,
        }


@dataclass(frozen=True)
class BasinTask:
    spec: BasinSpec
    indices: tuple[int, ...]


@dataclass
class BasinOutcome:
    rows: list[dict[str, object]]


def evaluate_chunk(task: BasinTask) -> BasinOutcome:
    """Iterate a chunk of initial conditions until they return, fall or run out of strides."""
    spec = task.spec
    _, _, engine = spec.factory().build({})
    sections = np.array([spec.section(i) for i in task.indices])
    result = engine.iterate(sections, spec.max_strides, np.array(spec.center), np.array(spec.radius))
    rows: list[dict[str, object]] = []
    for k, index in enumerate(task.indices):
        i, j = spec.ij(index)
        row: dict[str, object] = {
            "index": index, "ix": i, "iy": j, spec.x.name: spec.x.values[i], spec.y.name: spec.y.values[j],
            "returned_at": int(result.returned_at[k]), "fell_at": int(result.fell_at[k]),
            "in_basin": bool(result.returned_at[k] > 0), "engine": engine.label,
        }
        for name, deg, value in zip(spec.section_names, spec.section_in_degrees, result.final[k], strict=True):
            row[f"final_{name}"] = grid.internal_to_user(deg, float(value))
        rows.append(row)
    return BasinOutcome(rows)


def chunks(spec: BasinSpec, stored: Mapping[int, object]) -> list[BasinTask]:
    missing = [i for i in range(spec.size) if i not in stored]
    return [BasinTask(spec, tuple(missing[k:k + spec.chunk])) for k in range(0, len(missing), spec.chunk)]


@dataclass
class BasinResult:
    mask: np.ndarray  # (ny, nx) bool: in the basin
    returned_at: np.ndarray  # (ny, nx) int
    area: float  # user units of x times y
    fraction: float
    cell: float
    computed: int
    reused: int
    runner: str


def assemble(spec: BasinSpec, rows: Sequence[Mapping[str, str]]) -> tuple[np.ndarray, np.ndarray]:
    returned = np.zeros((spec.y.size, spec.x.size), dtype=np.int64)
    for row in rows:
        i, j = int(row["ix"]), int(row["iy"])
        value = to_float(row["returned_at"])
        returned[j, i] = int(value) if math.isfinite(value) else 0
    return returned > 0, returned


def area_of(spec: BasinSpec, mask: np.ndarray) -> tuple[float, float, float]:
    """(area, fraction of the grid, cell area) of the basin slice."""
    dx = spec.x.spacing if spec.x.size > 1 else 1.0
    dy = spec.y.spacing if spec.y.size > 1 else 1.0
    cell = dx * dy
    count = int(mask.sum())
    return count * cell, count / mask.size if mask.size else 0.0, cell


def run_basin(spec: BasinSpec, store: Any, *, workers: int | None = None, scheduler: str | None = None,
              progress: Any = None) -> BasinResult:
    from slip_sim.analysis.parallel import run_into_store

    reused = len(store.rows)
    tasks = chunks(spec, store.rows)
    computed, description = run_into_store(evaluate_chunk, tasks, store, workers=workers, scheduler=scheduler,
                                           parallel_tasks=len(tasks), progress=progress)
    mask, returned = assemble(spec, store.sorted_rows())
    area, fraction, cell = area_of(spec, mask)
    return BasinResult(mask, returned, area, fraction, cell, computed, reused, description)
