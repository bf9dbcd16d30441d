"""2-D views of a basin-volume study: the cut through the fixed point and the projection of the samples.

The ``basin`` command's slices are *cuts*: two section components on a grid, every other one held at the
fixed point. :func:`cut` draws that cut through a basin-volume study's own box, with its engine, stride
cap and neighbourhood, so the slice and the volume are the same result seen two ways; :func:`projection`
is the other view, from the study's stored samples: the share of samples that return in each cell of the
same two components, every other component anywhere in the box (the marginal over the other 5 dimensions
for the biped). A cut's share is larger than the volume's when the basin is thinner away from the fixed
point in the dimensions the cut holds (docs/thesis-results.md).
"""

from __future__ import annotations

import csv
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from slip_sim.analysis import grid
from slip_sim.analysis.basin_volume import VolumeSpec
from slip_sim.config import ConfigError

#: the default cuts: the thesis's slices (Figs 4.8, 4.9, 5.x): speed and velocity angle, and the trunk
DEFAULT_CUTS = (("speed_mps", "velocity_angle_deg"), ("trunk_angle_deg", "trunk_rate_deg_s"))


@dataclass
class Cut:
    """A 2-D view: ``x`` and ``y`` the cell centres (user units); ``returned[j, i]`` at (x[i], y[j]):
    the cut's verdict (1 returned, 0 not) or the projection's share of the samples in the cell (NaN: none)."""

    x_name: str
    y_name: str
    x: NDArray[np.float64]
    y: NDArray[np.float64]
    returned: NDArray[np.float64]
    share: float  # of the cut's points that return, or of the samples (the volume's fraction)
    samples: int
    center: tuple[float, float]  # the fixed point in (x, y), user units


def parse_cuts(names: Sequence[str], sampled: Collection[str], items: Sequence[str]) -> list[tuple[str, str]]:
    """``X,Y`` pairs of the ``sampled`` section components among ``names`` (default the
    :data:`DEFAULT_CUTS` that are sampled); a one-line ConfigError for a name that is not sampled."""
    if not items:
        return [pair for pair in DEFAULT_CUTS if set(pair) <= set(sampled)]
    pairs = []
    for item in items:
        parts = [p.strip() for p in item.split(",")]
        if len(parts) != 2:
            raise ConfigError(f"--cut {item}: give two section components, X,Y")
        resolved = tuple(grid.resolve_section_name(names, p, "--cut") for p in parts)
        for name in resolved:
            if name not in sampled:
                raise ConfigError(f"--cut {item}: {name} is held at the fixed point (give it a --half-width)")
        pairs.append((resolved[0], resolved[1]))
    return pairs


def check_points(points: int) -> None:
    """A one-line ConfigError for a cut grid under 2 x 2."""
    if points < 2:
        raise ConfigError(f"--cut-points {points}: must be >= 2")


def _axis(spec: VolumeSpec, name: str, points: int) -> NDArray[np.float64]:
    """The centres of ``points`` equal cells over the box's extent in ``name``."""
    edges = np.linspace(*_extent(spec, name), points + 1)
    return np.asarray(0.5 * (edges[:-1] + edges[1:]), dtype=float)


def cut(spec: VolumeSpec, x_name: str, y_name: str, points: int = 40) -> Cut:
    """The cut through the fixed point: a ``points`` x ``points`` grid of cell centres over the box's
    extent in ``x_name`` and ``y_name``, the other components at the centre, each iterated like a sample."""
    check_points(points)
    ix, iy = spec.section_names.index(x_name), spec.section_names.index(y_name)
    x, y = _axis(spec, x_name, points), _axis(spec, y_name, points)
    gx, gy = np.meshgrid(x, y)
    user = np.tile(np.array(spec.center_user()), (gx.size, 1))
    user[:, ix], user[:, iy] = gx.ravel(), gy.ravel()
    inside = spec.in_domain(user)
    returned = np.zeros(gx.size)
    if inside.any():
        target = spec.center if spec.target is None else spec.target
        result = spec.iterator(0).iterate(spec.to_internal(user[inside]), spec.max_strides, np.array(target),
                                          np.array(spec.radius))
        returned[inside] = result.returned_at > 0
    grid_returned = returned.reshape(gx.shape)
    return Cut(x_name, y_name, x, y, grid_returned, float(grid_returned.mean()), int(gx.size), _center(spec, ix, iy))


def projection(spec: VolumeSpec, rows: Sequence[Mapping[str, str]], x_name: str, y_name: str,
               bins: int = 12) -> Cut:
    """The share of the stored samples that return per cell of a ``bins`` x ``bins`` grid over the box in
    ``x_name`` and ``y_name`` (every other component wherever it was drawn)."""
    x_edges = np.linspace(*_extent(spec, x_name), bins + 1)
    y_edges = np.linspace(*_extent(spec, y_name), bins + 1)
    xs = np.array([float(r[x_name]) for r in rows])
    ys = np.array([float(r[y_name]) for r in rows])
    hits = np.array([r["status"] == "returned" for r in rows], dtype=float)
    total, _, _ = np.histogram2d(ys, xs, bins=(y_edges, x_edges))
    back, _, _ = np.histogram2d(ys, xs, bins=(y_edges, x_edges), weights=hits)
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.where(total > 0, back / np.maximum(total, 1), np.nan)
    return Cut(x_name, y_name, 0.5 * (x_edges[:-1] + x_edges[1:]), 0.5 * (y_edges[:-1] + y_edges[1:]), share,
               float(hits.mean()) if hits.size else 0.0, int(hits.size),
               _center(spec, spec.section_names.index(x_name), spec.section_names.index(y_name)))


def _center(spec: VolumeSpec, ix: int, iy: int) -> tuple[float, float]:
    user = spec.center_user()
    return user[ix], user[iy]


def _extent(spec: VolumeSpec, name: str) -> tuple[float, float]:
    i = spec.section_names.index(name)
    h = spec.half_widths[i]
    assert h is not None
    c = spec.center_user()[i]
    return c - h, c + h


def study_views(spec: VolumeSpec, directory: Path, pairs: Sequence[tuple[str, str]], points: int = 40,
                bins: int = 12) -> list[tuple[Cut, Cut]]:
    """(cut, projection) per pair of a finished study in ``directory`` (its ``results.csv``)."""
    with (directory / "results.csv").open(newline="") as handle:
        rows = [r for r in csv.DictReader(handle) if int(r["index"]) < spec.samples]
    return [(cut(spec, x, y, points), projection(spec, rows, x, y, bins)) for x, y in pairs]


def views_report(views: Sequence[tuple[Cut, Cut]]) -> dict[str, dict[str, float]]:
    """``{"X,Y": {"cut_share", "cut_points", "projection_share", "samples"}}`` (``cuts.json``)."""
    return {f"{c.x_name},{c.y_name}": {"cut_share": c.share, "cut_points": c.samples,
                                       "projection_share": p.share, "samples": p.samples} for c, p in views}
