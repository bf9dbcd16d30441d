"""Do the RK8 scheme's basin verdicts agree with the replica's? (the check behind ``--engine rk8``.)

On the samples of a basin-volume study (:mod:`slip_sim.analysis.basin_volume`) both engines iterate
every sample; the verdict is *returned* (in the basin) or not. The reference is the model's fast
replica (:func:`~slip_sim.analysis.engines.exact_engine`: the accurate engine's strides to the last bit).
Where the two differ, :func:`near_boundary` probes the replica at ``probes`` random points within the
neighbourhood radius of the sample (the ch. 4 radius on the bounded components, ``fraction`` of the
box half-width on the others) and reports whether both verdicts occur there: the sample sits within
that radius of a boundary of the basin (a fall boundary or the stride cap's), where a scheme of another
step may fall on either side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from slip_sim.analysis.basin_volume import VolumeSpec
from slip_sim.analysis.engines import Engine, exact_engine, make_engine


@dataclass
class Disagreement:
    index: int
    reference: str  # returned / fell / neither
    candidate: str
    near_boundary: bool  # the replica gives both verdicts within the radius
    probes_returned: int  # of the probes, how many the replica brings back
    probes: int


@dataclass
class Agreement:
    samples: int
    agree: int
    reference_label: str
    candidate_label: str
    disagreements: list[Disagreement] = field(default_factory=list)
    reference_fraction: float = 0.0
    candidate_fraction: float = 0.0

    @property
    def share(self) -> float:
        return self.agree / self.samples if self.samples else 1.0

    @property
    def near_boundary(self) -> int:
        return sum(d.near_boundary for d in self.disagreements)


def _status(returned: NDArray[np.int64], fell: NDArray[np.int64]) -> list[str]:
    return ["returned" if r > 0 else "fell" if f > 0 else "neither" for r, f in zip(returned, fell, strict=True)]


def probe_widths(spec: VolumeSpec, fraction: float) -> NDArray[np.float64]:
    """The probe half-widths per component, internal units: the neighbourhood radius where it is
    bounded, else ``fraction`` of the box half-width (0 for a held component)."""
    out = np.zeros(len(spec.section_names))
    for i, (r, h, deg) in enumerate(zip(spec.radius, spec.half_widths, spec.section_in_degrees, strict=True)):
        if math.isfinite(r):
            out[i] = r
        elif h is not None:
            out[i] = math.radians(fraction * h) if deg else fraction * h
    return out


def compare(spec: VolumeSpec, candidate: str = "rk8", probes: int = 32, fraction: float = 0.01,
            seed: int = 1) -> Agreement:
    """The verdicts of the replica and of ``candidate`` (an engine name) on the study's samples; every
    disagreement probed (:func:`near_boundary`). In this process (the engines' own threads)."""
    _, sim, _ = spec.factory().build({})
    reference: Engine = exact_engine(sim)
    other: Engine = make_engine(sim, candidate)
    user = spec.user_samples(0, spec.samples)
    keep = spec.in_domain(user)
    x = spec.to_internal(user[keep])
    indices = np.flatnonzero(keep)
    center, radius = np.array(spec.center), np.array(spec.radius)
    a = reference.iterate(x, spec.max_strides, center, radius)
    b = other.iterate(x, spec.max_strides, center, radius)
    sa, sb = _status(a.returned_at, a.fell_at), _status(b.returned_at, b.fell_at)
    ina, inb = a.returned_at > 0, b.returned_at > 0
    result = Agreement(len(x), int(np.sum(ina == inb)), reference.label, other.label,
                       reference_fraction=float(ina.mean()) if len(x) else 0.0,
                       candidate_fraction=float(inb.mean()) if len(x) else 0.0)
    widths = probe_widths(spec, fraction)
    rng = np.random.default_rng(seed)
    for k in np.flatnonzero(ina != inb):
        cloud = x[k] + (2.0 * rng.random((probes, x.shape[1])) - 1.0) * widths
        back = reference.iterate(cloud, spec.max_strides, center, radius).returned_at > 0
        hits = int(back.sum())
        near = bool(hits) if not ina[k] else hits < probes  # the other verdict occurs within the radius
        result.disagreements.append(Disagreement(int(indices[k]), sa[k], sb[k], near, hits, probes))
    return result
