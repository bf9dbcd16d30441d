"""The basin of attraction's volume in the full section state space, by Monte Carlo (thesis ch. 4-5).

N initial sections are drawn in a box around the fixed point, ``center +- half_width`` per section
component (user units, :data:`HALF_WIDTHS`, overridable); each is iterated until it returns to the
fixed point's neighbourhood (the ``basin`` command's rule, :mod:`slip_sim.analysis.basin`: the first
stride after which every bounded component is within the ch. 4 radius), falls, or reaches
``max_strides``. The result is the fraction that returns, its Wilson 95 % interval, the volume
(fraction x box volume, in the box's units), its convergence with N and the distribution of the
strides to return.

Sampling: scrambled Sobol points (``scipy.stats.qmc.Sobol``, seeded; default) or independent uniform
ones (``numpy``'s PCG64, seeded). Sobol's low discrepancy spreads the samples evenly over the box, so
the estimate converges at least as fast as with independent points (for the discontinuous indicator of
a basin, between N^-1/2 and N^-1); a scrambled Sobol estimate is unbiased, and its variance is no
larger than plain Monte Carlo's for such integrands, so the Wilson interval, exact for independent
samples, is if anything conservative for it. Both samplers give the i-th sample as a function of
(seed, i) alone, so a study run with a larger N keeps the first samples and computes only the rest.

The box is checked against the model's domain (:data:`DOMAIN`: speed > 0, a leg angle in (0, 180) deg):
by default a box that reaches outside it is rejected (:class:`~slip_sim.config.ConfigError` naming the
coordinate); with ``outside="count"`` the samples outside are kept, counted as ``outside`` (not in the
basin, never iterated), never dropped. The layers' memory (the biped's ``landing_angle_deg``,
``speed_integral_mps``) is held at its fixed-point value unless given a half-width, so every layered
biped configuration is measured in the same 7-D box of the physical section.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from slip_sim.analysis import grid
from slip_sim.analysis.constrained import ModelFactory, config_file
from slip_sim.analysis.tick_loops import TickLoopEngine, check_loop, loop_label
from slip_sim.config import ConfigError, load_config

SAMPLERS = ("sobol", "uniform")
#: default box half-widths, user units, by section component (the biped's basin slices' extents for v,
#: delta, alpha, alpha_dot; leg angles and rate about a tenth of their range over a stride); a component
#: not listed (the layers' memory) is held at its fixed-point value
HALF_WIDTHS: dict[str, float] = {
    "speed_mps": 1.5, "velocity_angle_deg": 12.0, "trunk_angle_deg": 40.0, "trunk_rate_deg_s": 400.0,
    "left_leg_angle_deg": 10.0, "right_leg_angle_deg": 10.0, "right_leg_rate_deg_s": 200.0,
    "speed": 0.3, "velocity_angle_rad": 0.1,  # actuated-SLIP (dimensionless speed, radians)
}
#: the model's domain, user units: open intervals (low, high) a section component must lie in
DOMAIN: dict[str, tuple[float, float]] = {
    "speed_mps": (0.0, math.inf), "speed": (0.0, math.inf),
    "left_leg_angle_deg": (0.0, 180.0), "right_leg_angle_deg": (0.0, 180.0), "landing_angle_deg": (0.0, 180.0),
}
OUTSIDE = ("reject", "count")
#: the sensed loop's own orbit, the neighbourhood it returns to: the mean section over these strides of its
#: unperturbed run from the model's fixed point (1-based, inclusive)
ORBIT_STRIDES = (41, 60)
Z95 = 1.959963984540054
STATUSES = ("returned", "fell", "neither", "outside")


def wilson(successes: int, trials: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95 % at the default ``z``); (0, 1) for no trials."""
    if trials <= 0:
        return 0.0, 1.0
    p = successes / trials
    denom = 1.0 + z * z / trials
    mid = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1.0 - p) / trials + z * z / (4.0 * trials * trials)) / denom
    return max(0.0, mid - half), min(1.0, mid + half)


def unit_samples(sampler: str, seed: int, dims: int, start: int, count: int) -> NDArray[np.float64]:
    """Samples ``start .. start + count - 1`` of the seeded sequence in the unit cube (count, dims): the
    same rows however the range is split."""
    if sampler == "sobol":
        from scipy.stats import qmc

        engine = qmc.Sobol(dims, scramble=True, seed=seed)
        if start:
            engine.fast_forward(start)
        with warnings.catch_warnings():  # balance warnings for N not a power of 2: the estimate stays unbiased
            warnings.simplefilter("ignore", UserWarning)
            return np.asarray(engine.random(count), dtype=float)
    if sampler == "uniform":
        bits = np.random.PCG64(seed)
        bits.advance(start * dims)  # one 64-bit draw per double
        return np.random.Generator(bits).random((count, dims))
    raise ConfigError(f"--sampler {sampler}: choose one of {', '.join(SAMPLERS)}")


def parse_half_widths(names: Sequence[str], items: Sequence[str]) -> dict[str, float]:
    """The default :data:`HALF_WIDTHS` of these components with ``NAME=VALUE`` overrides (user units;
    each > 0, else a one-line ConfigError naming the coordinate)."""
    out = {n: HALF_WIDTHS[n] for n in names if n in HALF_WIDTHS}
    for name, value in grid.parse_named(items, "--half-width").items():
        resolved = grid.resolve_section_name(names, name, "--half-width")
        if not value > 0:
            raise ConfigError(f"--half-width {resolved}={value:g}: must be > 0")
        out[resolved] = value
    return out


def domain_violations(model: str, names: Sequence[str], center_user: Sequence[float],
                      half_widths: Mapping[str, float]) -> list[str]:
    """One line per sampled coordinate whose box reaches outside the model's domain."""
    lines = []
    for name, c in zip(names, center_user, strict=True):
        if name not in half_widths or name not in DOMAIN:
            continue
        low, high = DOMAIN[name]
        h = half_widths[name]
        unit = grid.section_unit(model, name)
        bound = f"{name} > {low:g}" if math.isinf(high) else f"{name} in ({low:g}, {high:g})"
        edge = c - h if c - h <= low else c + h if c + h >= high else None
        if edge is not None:
            lines.append(f"--half-width {name}={h:g}: the box reaches {name} = {edge:.4g} {unit}, outside the "
                         f"model's domain ({bound})")
    return lines


# A study's identity (model, configuration text, --set values) is spelled like BasinSpec's and
# ModelFactory's: the fields a study's digest and its rebuild need; each spec adds its own sampling.
@dataclass(frozen=True)
class VolumeSpec:
    """One basin-volume study. ``samples`` (N) is not part of the study's identity: a larger N resumes."""

    model: str
    config_text: str
    sets: tuple[tuple[str, object], ...]
    section_names: tuple[str, ...]
    section_in_degrees: tuple[bool, ...]
    center: tuple[float, ...]  # the fixed point, internal units
    half_widths: tuple[float | None, ...]  # user units per component; None: held at the fixed point
    radius: tuple[float, ...]  # the neighbourhood, internal units (inf: not bounded)
    max_strides: int
    sampler: str
    seed: int
    engine: str
    engine_label: str
    outside: str
    samples: int
    chunk: int = 256
    config_name: str = ""
    loop: str = "model"  # what iterates the samples (slip_sim.analysis.tick_loops.LOOPS)
    sensors_text: str = ""  # the configuration whose sensors and estimator the sensed loop uses ("": its own)
    sensors_name: str = ""
    #: the neighbourhood's centre (internal units) when it is not the box's: the sensed loop's own orbit
    target: tuple[float, ...] | None = None

    def iterator(self, first_index: int) -> Any:
        """What iterates samples from ``first_index`` on: the stride engine (``loop == "model"``) or the
        tick loop (:class:`~slip_sim.analysis.tick_loops.TickLoopEngine`)."""
        factory = self.factory()
        if self.loop == "model":
            return factory.build({})[2]
        config = factory.config({})  # (no stride engine: the tick loop builds its plant)
        source = load_config(config_file(self.sensors_text)) if self.sensors_text else config
        return TickLoopEngine(config, self.loop, sensors=source.sensors, estimator=source.estimator,
                              first_index=first_index, sensors_source=self.sensors_name)

    @property
    def sampled(self) -> tuple[int, ...]:
        """The indices of the sampled components."""
        return tuple(i for i, h in enumerate(self.half_widths) if h is not None)

    def factory(self) -> ModelFactory:
        return ModelFactory(self.model, self.config_text, self.sets, self.engine)

    def center_user(self) -> list[float]:
        return [grid.internal_to_user(d, v) for d, v in zip(self.section_in_degrees, self.center, strict=True)]

    def user_samples(self, start: int, count: int) -> NDArray[np.float64]:
        """Samples ``start ..`` in user units, every component (held ones at the fixed point)."""
        unit = unit_samples(self.sampler, self.seed, len(self.sampled), start, count)
        out = np.tile(np.array(self.center_user()), (count, 1))
        for k, i in enumerate(self.sampled):
            h = self.half_widths[i]
            assert h is not None
            out[:, i] += (2.0 * unit[:, k] - 1.0) * h
        return out

    def to_internal(self, user: NDArray[np.float64]) -> NDArray[np.float64]:
        out = user.copy()
        for i, deg in enumerate(self.section_in_degrees):
            if deg:
                out[:, i] = np.radians(out[:, i])
        return out

    def in_domain(self, user: NDArray[np.float64]) -> NDArray[np.bool_]:
        ok = np.ones(user.shape[0], dtype=bool)
        for i, name in enumerate(self.section_names):
            if name in DOMAIN:
                low, high = DOMAIN[name]
                ok &= (user[:, i] > low) & (user[:, i] < high)
        return ok

    def box_volume(self) -> float:
        return math.prod(2.0 * h for h in self.half_widths if h is not None)

    def box_unit(self) -> str:
        """The box volume's unit, e.g. ``m/s x deg^4 x (deg/s)^2``."""
        counts: dict[str, int] = {}
        for i in self.sampled:
            unit = grid.section_unit(self.model, self.section_names[i])
            counts[unit] = counts.get(unit, 0) + 1
        parts = []
        for unit, n in counts.items():
            base = f"({unit})" if "/" in unit and n > 1 else unit
            parts.append(base if n == 1 else f"{base}^{n}")
        return " x ".join(parts)

    def columns(self) -> list[str]:
        return ["index", *self.section_names, "returned_at", "fell_at", "status", "engine"]

    def study(self) -> dict[str, Any]:
        return {
            "command": "basin-volume", "model": self.model,
            "config_sha256": hashlib.sha256(self.config_text.encode()).hexdigest(),
            "set": [[k, v] for k, v in self.sets], "center": list(self.center),
            "half_widths": dict(zip(self.section_names, self.half_widths, strict=True)),
            "radius": [r if math.isfinite(r) else None for r in self.radius], "max_strides": self.max_strides,
            "sampler": self.sampler, "seed": self.seed, "engine": self.engine_label, "outside": self.outside,
            **({} if self.loop == "model" else {"loop": self.loop}),
            **({} if self.target is None else {"target": list(self.target)}),
            **({"sensors_sha256": hashlib.sha256(self.sensors_text.encode()).hexdigest()} if self.sensors_text else {}),
        }


@dataclass(frozen=True)
class VolumeTask:
    spec: VolumeSpec
    indices: tuple[int, ...]  # contiguous


@dataclass
class VolumeChunk:
    rows: list[dict[str, object]]


def evaluate_chunk(task: VolumeTask) -> VolumeChunk:
    """Iterate a chunk of samples until they return, fall or reach the stride cap (outside: not run)."""
    spec = task.spec
    start, count = task.indices[0], len(task.indices)
    user = spec.user_samples(start, count)
    inside = spec.in_domain(user)
    returned = np.zeros(count, dtype=np.int64)
    fell = np.full(count, -1, dtype=np.int64)
    engine = spec.iterator(start)
    if inside.any():
        target = spec.center if spec.target is None else spec.target
        result = engine.iterate(spec.to_internal(user[inside]), spec.max_strides, np.array(target),
                                np.array(spec.radius))
        returned[inside], fell[inside] = result.returned_at, result.fell_at
    rows: list[dict[str, object]] = []
    for k, index in enumerate(task.indices):
        status = ("outside" if not inside[k] else "returned" if returned[k] > 0 else
                  "fell" if fell[k] > 0 else "neither")
        row: dict[str, object] = {"index": index, "returned_at": int(returned[k]), "fell_at": int(fell[k]),
                                  "status": status, "engine": engine.label}
        row.update({name: float(user[k, i]) for i, name in enumerate(spec.section_names)})
        rows.append(row)
    return VolumeChunk(rows)


def chunks(spec: VolumeSpec, stored: Mapping[int, object]) -> list[VolumeTask]:
    """The missing samples of ``0 .. N-1`` as contiguous tasks of at most ``spec.chunk``."""
    tasks: list[VolumeTask] = []
    run: list[int] = []
    for i in range(spec.samples):
        if i in stored:
            continue
        if run and (i != run[-1] + 1 or len(run) == spec.chunk):
            tasks.append(VolumeTask(spec, tuple(run)))
            run = []
        run.append(i)
    if run:
        tasks.append(VolumeTask(spec, tuple(run)))
    return tasks


@dataclass
class Estimate:
    """The fraction of ``n`` samples that returned, with its Wilson 95 % interval."""

    n: int
    returned: int
    fraction: float
    low: float
    high: float


def estimate(returned: int, n: int) -> Estimate:
    low, high = wilson(returned, n)
    return Estimate(n, returned, returned / n if n else 0.0, low, high)


@dataclass
class VolumeResult:
    """A finished basin-volume study: counts, the estimate, the volume, convergence, return times."""

    spec: VolumeSpec
    counts: dict[str, int]
    estimate: Estimate
    volume: float
    volume_interval: tuple[float, float]
    box_volume: float
    box_unit: str
    convergence: list[Estimate]
    return_times: dict[int, int]  # strides to return -> samples
    computed: int = 0
    reused: int = 0
    runner: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        times = np.repeat(np.array(list(self.return_times), dtype=float), list(self.return_times.values()))
        e = self.estimate
        survived = self.counts.get("returned", 0) + self.counts.get("neither", 0)
        return {
            "samples": e.n, **self.counts, "fraction": e.fraction, "fraction_95": [e.low, e.high],
            "not_fallen_fraction": survived / e.n if e.n else 0.0, "not_fallen_95": list(wilson(survived, e.n)),
            "volume": self.volume, "volume_95": list(self.volume_interval), "box_volume": self.box_volume,
            "box_unit": self.box_unit, "sampler": self.spec.sampler, "seed": self.spec.seed,
            "max_strides": self.spec.max_strides, "engine": self.spec.engine_label,
            "half_widths": {n: h for n, h in zip(self.spec.section_names, self.spec.half_widths, strict=True)
                            if h is not None},
            "median_strides_to_return": float(np.median(times)) if times.size else None,
            "mean_strides_to_return": float(times.mean()) if times.size else None,
            "p90_strides_to_return": float(np.percentile(times, 90)) if times.size else None,
            **self.extra,
        }

    def report(self) -> dict[str, Any]:
        return {"study": self.spec.study(), "summary": self.summary(),
                "convergence": [vars(c) for c in self.convergence],
                "return_times": {str(k): v for k, v in sorted(self.return_times.items())}}


def convergence_sizes(n: int, smallest: int = 16) -> list[int]:
    """Powers of two from ``smallest`` up to ``n``, and ``n``."""
    sizes = []
    size = smallest
    while size < n:
        sizes.append(size)
        size *= 2
    return [*sizes, n] if n else []


def assemble(spec: VolumeSpec, rows: Sequence[Mapping[str, str]]) -> VolumeResult:
    """The estimate from the stored rows of samples ``0 .. N-1``."""
    by_index = {int(r["index"]): r for r in rows}
    statuses = [by_index[i]["status"] for i in range(spec.samples)]
    hits = np.array([s == "returned" for s in statuses], dtype=bool)
    counts = {s: statuses.count(s) for s in STATUSES}
    cumulative = np.cumsum(hits)
    convergence = [estimate(int(cumulative[n - 1]), n) for n in convergence_sizes(spec.samples)]
    final = estimate(int(hits.sum()), spec.samples)
    times: dict[int, int] = {}
    for i in np.flatnonzero(hits):
        k = int(by_index[int(i)]["returned_at"])
        times[k] = times.get(k, 0) + 1
    box = spec.box_volume()
    return VolumeResult(spec, counts, final, final.fraction * box, (final.low * box, final.high * box), box,
                        spec.box_unit(), convergence, dict(sorted(times.items())))


def run_volume(spec: VolumeSpec, store: Any, *, workers: int | None = None, scheduler: str | None = None,
               progress: Any = None) -> VolumeResult:
    """Compute the missing samples (in parallel: local processes or Dask) into ``store`` and assemble."""
    from slip_sim.analysis.parallel import run_into_store

    reused = sum(1 for i in store.rows if i < spec.samples)
    tasks = chunks(spec, store.rows)
    computed, description = run_into_store(evaluate_chunk, tasks, store, workers=workers, scheduler=scheduler,
                                           parallel_tasks=len(tasks), progress=progress)
    result = assemble(spec, store.sorted_rows())
    result.computed, result.reused, result.runner = computed, reused, description
    return result


def measure(spec: VolumeSpec) -> VolumeResult:
    """The study in this process, nothing stored (the tuner's objective): the engine's own threads."""
    rows: list[dict[str, str]] = []
    for task in chunks(spec, {}):
        rows.extend({k: str(v) for k, v in row.items()} for row in evaluate_chunk(task).rows)
    result = assemble(spec, rows)
    result.computed = spec.samples
    return result


def volume_spec(path: Any, model: str, overrides: Mapping[str, object],
                center: Sequence[float] | NDArray[np.float64], *, samples: int, max_strides: int,
                engine: str = "rk8", seed: int = 0) -> VolumeSpec:
    """The default box (:data:`HALF_WIDTHS`, Sobol, ``seed``) around ``center`` of the configuration file
    ``path`` with ``overrides``; samples outside the domain counted (the tuner's trials never fail on it)."""
    from pathlib import Path

    from slip_sim.analysis.basin import default_radius
    from slip_sim.analysis.engines import make_engine
    from slip_sim.closed_loop import registry

    config = load_config(path, model=model, overrides=dict(overrides))
    sim = registry.build(config)
    names = tuple(sim.section_names)
    widths = parse_half_widths(names, ())
    return VolumeSpec(
        model=model, config_text=Path(config.source).read_text(), sets=tuple(sorted(overrides.items())),
        section_names=names, section_in_degrees=tuple(sim.section_in_degrees), center=tuple(map(float, center)),
        half_widths=tuple(widths.get(n) for n in names), radius=default_radius(names), max_strides=max_strides,
        sampler="sobol", seed=seed, engine=engine, engine_label=make_engine(sim, engine).label, outside="count",
        samples=samples, config_name=str(config.source))


# the study: a request in, a result (and its directory) out --------------------------------------------

#: the configurations of ``basin-volume all``: the layered biped and the Trunk-SLIP feedback cases
ALL_CONFIGS = ("biped.yaml", "biped_speed_feedback.yaml", "biped_transition.yaml", "biped_speed_regulator.yaml",
               "trunk_slip_case_a.yaml", "trunk_slip_case_b.yaml", "trunk_slip_case_c.yaml",
               "trunk_slip_case_d.yaml", "trunk_slip_case_combined.yaml")


@dataclass(frozen=True)
class VolumeRequest:
    """A basin-volume study of one configuration (``half_widths``, ``radius``: ``NAME=VALUE`` user units)."""

    model: Any  # a studies.ModelRequest
    samples: int = 10_000
    max_strides: int = 300
    half_widths: tuple[str, ...] = ()
    radius: tuple[str, ...] = ()
    sampler: str = "sobol"
    seed: int = 0
    outside: str = "reject"
    chunk: int = 256
    loop: str = "model"  # slip_sim.analysis.tick_loops.LOOPS
    sensors_from: str = ""  # a configuration file whose sensors and estimator the sensed loop uses


def build_spec(request: VolumeRequest, prep: Any, center: Sequence[float] | NDArray[np.float64]) -> VolumeSpec:
    """The validated spec of a request around the fixed point ``center`` (internal units)."""
    from slip_sim.analysis.studies import neighbourhood

    if request.samples < 1:
        raise ConfigError(f"--samples {request.samples}: must be >= 1")
    if request.max_strides < 1:
        raise ConfigError(f"--max-strides {request.max_strides}: must be >= 1")
    if request.chunk < 1:
        raise ConfigError(f"--chunk {request.chunk}: must be >= 1")
    if request.sampler not in SAMPLERS:
        raise ConfigError(f"--sampler {request.sampler}: choose one of {', '.join(SAMPLERS)}")
    if request.outside not in OUTSIDE:
        raise ConfigError(f"--outside-domain {request.outside}: choose one of {', '.join(OUTSIDE)}")
    sensors_text, sensors_name = _sensors_source(request, prep)
    names = tuple(prep.names)
    widths = parse_half_widths(names, request.half_widths)
    if not widths:
        raise ConfigError("no section component to sample: give --half-width NAME=VALUE")
    radius = neighbourhood(prep, request.radius)
    center_user = [grid.internal_to_user(d, float(v)) for d, v in zip(prep.degrees, center, strict=True)]
    problems = domain_violations(prep.model, names, center_user, widths)
    if problems and request.outside == "reject":
        raise ConfigError(problems[0] + "; narrow it, or --outside-domain count to count such samples")
    spec = VolumeSpec(
        model=prep.model, config_text=prep.config_text, sets=prep.sets(), section_names=names,
        section_in_degrees=tuple(prep.degrees), center=tuple(float(v) for v in center),
        half_widths=tuple(widths.get(n) for n in names), radius=radius, max_strides=request.max_strides,
        sampler=request.sampler, seed=request.seed, engine=prep.engine,
        engine_label=prep.engine_label if request.loop == "model" else loop_label(
            request.loop, float(prep.config.integrator.control_period), sensors_name),
        outside=request.outside, samples=request.samples, chunk=request.chunk,
        config_name=str(prep.config.source), loop=request.loop, sensors_text=sensors_text, sensors_name=sensors_name)
    if request.loop != "sensed":
        return spec
    orbit = spec.iterator(0).steady_orbit(np.array(spec.center), ORBIT_STRIDES)
    if orbit is None:
        raise ConfigError(f"--loop sensed: {prep.config.source} from sensors falls within {ORBIT_STRIDES[1]} strides "
                          "of its fixed point: no orbit to return to")
    return dataclasses.replace(spec, target=tuple(float(v) for v in orbit))


def _sensors_source(request: VolumeRequest, prep: Any) -> tuple[str, str]:
    """(text, name) of ``--sensors-from`` ("", "" for the configuration's own), checked with ``--loop``."""
    from pathlib import Path

    if request.sensors_from and request.loop != "sensed":
        raise ConfigError(f"--sensors-from {request.sensors_from}: only with --loop sensed")
    if not request.sensors_from:
        check_loop(request.loop, prep.model, prep.config.sensors is not None)
        return "", ""
    source = load_config(request.sensors_from)
    check_loop(request.loop, prep.model, source.sensors is not None)
    return Path(source.source).read_text(), Path(source.source).name


@dataclass
class VolumeOutcome:
    """A finished study: its result, the fixed point (user units, max|eig|) and the directory."""

    result: VolumeResult
    fixed_user: dict[str, float]
    max_abs_eigenvalue: float
    seconds: float
    out: Any  # Path

    def report(self) -> dict[str, Any]:
        from slip_sim.analysis.studies import jsonable

        report = self.result.report()
        report["summary"].update({"fixed_point": self.fixed_user, "max_abs_eigenvalue": self.max_abs_eigenvalue,
                                  "computed": self.result.computed, "reused": self.result.reused,
                                  "seconds": self.seconds, "ran_on": self.result.runner})
        out: dict[str, Any] = jsonable(report)
        return out


def run_volume_study(request: VolumeRequest, out: Any = None, *, fresh: bool = False, workers: int | None = None,
                     scheduler: str | None = None, progress: Any = None, write_json: bool = True) -> VolumeOutcome:
    """Run (or resume, or extend to a larger N) a basin-volume study in ``out`` (default
    ``runs/slip-basin-volume-MODEL``); writes ``results.csv``, ``summary.md`` and ``results.json``."""
    from slip_sim.analysis.parallel import check_arguments
    from slip_sim.analysis.store import ResultStore
    from slip_sim.analysis.studies import Prepared, _run_resumable, out_dir, write_report
    from slip_sim.closed_loop import registry

    prep = Prepared(request.model)
    check_arguments(workers, scheduler)
    fp = prep.fixed_point()
    spec = build_spec(request, prep, fp.section)
    directory = out_dir(out, "basin-volume", prep.model)
    store = ResultStore(directory, spec.study(), spec.columns(), fresh=fresh)
    result, elapsed = _run_resumable(store, spec.samples, "samples", progress, lambda sink: run_volume(
        spec, store, workers=workers, scheduler=scheduler, progress=sink))
    outcome = VolumeOutcome(result, registry.to_user(prep.sim, fp.section), fp.max_abs_eigenvalue, elapsed,
                            directory)
    (directory / "summary.md").write_text(markdown([(str(prep.config.source), outcome)]) + "\n")
    if write_json:
        write_report(directory, outcome.report())
    return outcome


def markdown(rows: Sequence[tuple[str, VolumeOutcome]]) -> str:
    """One table row per study: the fraction with its interval, the volume, the return times."""
    lines = ["| configuration | samples | returned | fell | neither | outside | fraction (95 %) | volume (95 %) "
             "| box unit | strides to return (median, p90) | engine |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for name, outcome in rows:
        s = outcome.result.summary()
        times = ("-" if s["median_strides_to_return"] is None else
                 f"{s['median_strides_to_return']:.0f}, {s['p90_strides_to_return']:.0f}")
        lo, hi = s["fraction_95"]
        vlo, vhi = s["volume_95"]
        lines.append(f"| `{name.rsplit('/', 1)[-1]}` | {s['samples']} | {s['returned']} | {s['fell']} | "
                     f"{s['neither']} | {s['outside']} | {100 * s['fraction']:.2f} % ({100 * lo:.2f}-{100 * hi:.2f}) "
                     f"| {s['volume']:.4g} ({vlo:.4g}-{vhi:.4g}) | {s['box_unit']} | {times} | {s['engine']} |")
    return "\n".join(lines)
