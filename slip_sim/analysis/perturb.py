"""The response of the section state to a perturbation of the fixed point (thesis Figs 5.6, 5.9, 5.10).

From the fixed point, ``at_stride`` unperturbed strides, then the perturbation (user units, added to
the section at that stride), then strides until ``strides`` in all or a fall. Each row is one section:
the stride index k (section k ends stride k), the time since the start, every component in user
units and its deviation from the fixed point, whether it lies in the ch. 4 neighbourhood, and the
stride that ended there (time, length, mean speed, hip work). Recovery: the first section after the
perturbation from which every later section stays inside the neighbourhood.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from slip_sim.analysis import grid
from slip_sim.analysis.engines import Engine, inside
from slip_sim.models.common import Vector


@dataclass
class PerturbResult:
    rows: list[dict[str, Any]]
    fell_at: int | None  # the stride in which it fell
    fall_reason: str
    recovered_at: int | None  # first section index from which it stays in the neighbourhood
    recovery_time: float | None  # time from the perturbed section to that section


def perturbation_response(
    engine: Engine, sim: Any, center: Vector, delta_user: Mapping[str, float], *, strides: int, at_stride: int,
    radius: Sequence[float],
) -> PerturbResult:
    names = tuple(sim.section_names)
    degrees = tuple(sim.section_in_degrees)
    delta = np.zeros(len(names))
    for name, value in delta_user.items():
        i = names.index(name)
        delta[i] = grid.user_to_internal(degrees[i], value)
    r = np.asarray(radius, dtype=float)
    x = np.array(center, dtype=float)
    rows: list[dict[str, Any]] = []
    t = 0.0
    fell_at: int | None = None
    reason = ""
    stride_info: dict[str, Any] = {}
    for k in range(strides + 1):
        perturbed = k == at_stride
        if perturbed:
            x = x + delta
        row: dict[str, Any] = {"stride": k, "time": t, "perturbed": perturbed,
                               "in_neighbourhood": inside(x, center, r)}
        for i, name in enumerate(names):
            row[name] = grid.internal_to_user(degrees[i], float(x[i]))
            row[f"d_{name}"] = grid.internal_to_user(degrees[i], float(x[i] - center[i]))
        row.update(stride_info)
        rows.append(row)
        if k == strides:
            break
        result = engine.stride(x)
        if result.fell or not np.all(np.isfinite(result.section)):
            fell_at, reason = k + 1, result.fall_reason or "fell"
            break
        t += result.stride_time
        stride_info = {"stride_time": result.stride_time, "stride_length": result.stride_length,
                       "mean_speed": result.mean_speed, "hip_work": result.hip_work}
        x = result.section
    recovered: int | None = None
    if fell_at is None:
        for row in rows:
            if row["stride"] <= at_stride:
                continue
            if all(r2["in_neighbourhood"] for r2 in rows if r2["stride"] >= row["stride"]):
                recovered = row["stride"]
                break
    recovery_time = None
    if recovered is not None:
        recovery_time = rows[recovered]["time"] - rows[at_stride]["time"]
    return PerturbResult(rows, fell_at, reason, recovered, recovery_time)


def columns(names: Sequence[str]) -> list[str]:
    return ["stride", "time", "perturbed", "in_neighbourhood", *names, *(f"d_{n}" for n in names),
            "stride_time", "stride_length", "mean_speed", "hip_work"]
