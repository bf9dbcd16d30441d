"""The studies of ``slip-analyze`` as library functions: a typed request in, a typed outcome out.

- :class:`ModelRequest`: the base configuration of a study (model, ``--config``, ``--set``, ``--guess``,
  stride engine), loaded by :class:`Prepared`;
- :class:`SweepRequest` (``sweep``; :func:`min_cot_request`, :func:`stability_request` build the
  constrained actuated-SLIP studies), :func:`run_sweep_study` -> :class:`SweepOutcome`;
- :class:`BasinRequest`, :func:`run_basin_study` -> :class:`BasinOutcome`;
- :class:`PerturbRequest`, :func:`run_perturb_study` -> :class:`PerturbOutcome`.

Grid and assignment items are the command-line strings (``KEY=START:STOP:N``, ``NAME=VALUE``); a bad
one is a one-line :class:`~slip_sim.config.ConfigError` naming the option it came from. Sweeps and
basins are resumable in their directory (:mod:`slip_sim.analysis.store`); Ctrl-C closes the store and
raises :class:`StudyInterrupted`. No fixed point to start from is a
:class:`~slip_sim.analysis.return_map.FixedPointError`. Nothing here prints: progress goes to the
``progress`` factory's sink, results to the returned outcome and the study directory.
"""

from __future__ import annotations

import csv
import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from slip_sim.analysis import grid
from slip_sim.analysis.basin import BasinResult, BasinSpec, default_radius
from slip_sim.analysis.basin import run_basin as basin_run
from slip_sim.analysis.constrained import ModelFactory
from slip_sim.analysis.engines import Engine, EngineError, make_engine, resolve_engine
from slip_sim.analysis.parallel import check_arguments
from slip_sim.analysis.perturb import PerturbResult, columns, perturbation_response
from slip_sim.analysis.return_map import FixedPoint, find_fixed_point
from slip_sim.analysis.store import STUDY_FILE, ResultStore, cell, to_float
from slip_sim.analysis.sweep import SweepSpec, run_sweep, summarise
from slip_sim.closed_loop import registry
from slip_sim.config import ConfigError, ModelConfig, default_output, load_config, parse_assignments
from slip_sim.progress import ProgressSink

Row = dict[str, Any]
#: (total, done already, unit) -> the sink a study reports its finished points to
StudyProgress = Callable[[int, int, str], ProgressSink]
MIN_COT_OVER = "damping_ratio=1.5:0.05:30"


class StudyInterrupted(KeyboardInterrupt):
    """Ctrl-C during a resumable study: ``saved`` of ``total`` units are kept in ``out``."""

    def __init__(self, saved: int, total: int, unit: str, out: Path) -> None:
        super().__init__(f"{saved} of {total} {unit} saved in {out}")
        self.saved, self.total, self.unit, self.out = saved, total, unit, out


@dataclass(frozen=True)
class ModelRequest:
    """The base configuration of a study. ``presets`` are keys set unless ``sets`` gives them."""

    model: str
    config: str | None = None
    sets: tuple[str, ...] = ()
    guesses: tuple[str, ...] = ()
    engine: str = "auto"
    presets: tuple[tuple[str, object], ...] = ()


class Prepared:
    """The loaded base configuration of a study: config, simulator, guess, configuration text, engine."""

    def __init__(self, request: ModelRequest) -> None:
        self.overrides: dict[str, object] = dict(parse_assignments(request.sets, "--set"))
        for key, value in request.presets:
            self.overrides.setdefault(key, value)
        guesses = parse_assignments(request.guesses, "--guess")
        self.config: ModelConfig = load_config(request.config, model=request.model, overrides=self.overrides,
                                               guess_overrides=guesses)
        self.model = self.config.model
        self.spec = registry.MODEL_SPECS[self.model]
        self.sim: Any = registry.build(self.config)
        self.guess = registry.to_internal(self.sim, self.config.guess)
        try:
            self.config_text = Path(self.config.source).read_text()
        except OSError as exc:
            raise ConfigError(f"{self.config.source}: cannot read ({exc.strerror})") from None
        try:
            self.engine = resolve_engine(self.sim, request.engine)
            self.stride_engine: Engine = make_engine(self.sim, self.engine)  # this process's, for the fixed point
        except EngineError as exc:
            raise ConfigError(str(exc)) from None
        self.names: tuple[str, ...] = tuple(self.sim.section_names)
        self.degrees: tuple[bool, ...] = tuple(self.sim.section_in_degrees)

    @property
    def engine_label(self) -> str:
        """The engine with its scheme ("fast (rk8)"), as the rows and summaries name it."""
        return self.stride_engine.label

    def sets(self) -> tuple[tuple[str, object], ...]:
        return tuple(sorted(self.overrides.items()))

    def fixed_point(self) -> FixedPoint:
        """The fixed point from the configured guess with the study's engine (FixedPointError if none)."""
        return find_fixed_point(self.stride_engine.stride, self.guess)


def out_dir(out: str | Path | None, command: str, model: str) -> Path:
    """The study directory: ``out``, or ``runs/slip-COMMAND-MODEL`` (:func:`slip_sim.config.default_output`)."""
    return Path(out) if out else default_output(f"slip-{command}-{model}")


def jsonable(value: Any) -> Any:
    """``value`` with non-finite floats as None and numpy scalars as Python numbers (for strict JSON)."""
    if isinstance(value, float):
        return None if not math.isfinite(value) else value
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return jsonable(value.item())
    return value


def write_report(out: Path, report: Mapping[str, Any]) -> str:
    """Write ``out/results.json`` (strict JSON, one line) and return its text."""
    text = json.dumps(report, allow_nan=False)
    (out / "results.json").write_text(text + "\n")
    return text


def _run_resumable(store: ResultStore, total: int, unit: str, progress: StudyProgress | None,
                   work: Callable[[ProgressSink | None], Any]) -> tuple[Any, float]:
    """Open the study's store and run ``work(sink)``: (its result, wall seconds); on Ctrl-C close the store
    (the finished points are kept) and raise :class:`StudyInterrupted`."""
    store.open()
    sink = progress(total, len(store.rows), unit) if progress is not None else None
    start = time.perf_counter()
    try:
        result = work(sink)
    except KeyboardInterrupt:
        store.close()
        raise StudyInterrupted(len(store.rows), total, unit, store.directory) from None
    return result, time.perf_counter() - start


# sweeps -------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepRequest:
    """A grid of configuration values (``ranges``), optionally constrained (``free`` keys solved for as
    many ``targets``) and minimised (``minimize`` over the scanned key ``over``)."""

    model: ModelRequest
    ranges: tuple[str, ...]
    command: str = "sweep"
    free: tuple[str, ...] = ()
    targets: tuple[str, ...] = ()
    minimize: str | None = None
    over: str | None = None
    stable: bool = False
    refine: int = 8
    chain_length: int = 0


def _landing_preset(ranges: Sequence[str], landing_angle: float | None) -> tuple[tuple[str, object], ...]:
    ranged = {grid.parse_axis(item, "--range").name for item in ranges}
    if landing_angle is None:
        return ()
    if "landing_angle_deg" in ranged:
        raise ConfigError("--landing-angle: landing_angle_deg is also a --range axis (give one)")
    return (("landing_angle_deg", landing_angle),)


def min_cot_request(model: ModelRequest, ranges: Sequence[str], mean_speed: str, *,
                    landing_angle: float | None = None, over: str = MIN_COT_OVER, refine: int = 8,
                    chain_length: int = 0) -> SweepRequest:
    """Actuated-SLIP's lowest CoT of stable orbits at a mean speed (thesis Figs 2.3-2.6): the hip torque
    solved for the speed, the CoT minimised over ``over`` among stable solutions; each point's scan
    starts from the configured guess unless ``chain_length`` says otherwise."""
    presets = _landing_preset(ranges, landing_angle)
    return SweepRequest(
        replace(model, model="actuated-slip", presets=presets), tuple(ranges), command="min-cot",
        free=("hip_torque",), targets=(f"mean_speed={mean_speed}",), minimize="cost_of_transport", over=over,
        stable=True, refine=refine, chain_length=chain_length or 1)


def stability_request(model: ModelRequest, ranges: Sequence[str], mean_speed: str, cot: str, *,
                      landing_angle: float | None = None, chain_length: int = 0) -> SweepRequest:
    """Actuated-SLIP's stability at a mean speed and CoT (thesis Figs 3.2-3.8): hip torque and damping
    ratio solved together with the fixed point."""
    presets = _landing_preset(ranges, landing_angle)
    return SweepRequest(
        replace(model, model="actuated-slip", presets=presets), tuple(ranges), command="stability",
        free=("hip_torque", "damping_ratio"), targets=(f"mean_speed={mean_speed}", f"cost_of_transport={cot}"),
        minimize=None, over=None, stable=False, refine=0, chain_length=chain_length)


def _resolve_quantity(prep: Prepared, name: str, flag: str, extra: tuple[str, ...] = ()) -> str:
    allowed = (*grid.STRIDE_QUANTITIES, *extra)
    if name in allowed:
        return name
    try:
        return grid.resolve_section_name(prep.names, name, flag)
    except ConfigError:
        raise ConfigError(
            f"{flag} {name}: unknown quantity; allowed: {', '.join((*allowed, *prep.names))}"
        ) from None


def build_sweep_spec(request: SweepRequest, prep: Prepared) -> SweepSpec:
    """The validated :class:`SweepSpec` of a request (every key value checked against the configuration)."""
    config = prep.config
    axes: list[grid.Axis] = []
    kinds: list[str] = []
    used: set[str] = set()
    given = parse_assignments(request.model.sets, "--set")
    for item in request.ranges:
        axis = grid.parse_axis(item, "--range")
        grid.check_key(config, axis.name, "--range")
        if axis.name in used:
            raise ConfigError(f"--range {axis.name}: given twice")
        if axis.name in given:
            raise ConfigError(f"--range {axis.name}: also given with --set (give one)")
        used.add(axis.name)
        axes.append(axis)
        kinds.append("key")
    targets: list[tuple[str, float]] = []
    for item in request.targets:
        name, value, axis_t = grid.parse_value_or_axis(item, "--target")
        name = _resolve_quantity(prep, name, "--target")
        if name in {t for t, _ in targets} or f"target:{name}" in used:
            raise ConfigError(f"--target {name}: given twice")
        used.add(f"target:{name}")
        if axis_t is not None:
            axes.append(grid.Axis(name, axis_t.values))
            kinds.append("target")
        else:
            assert value is not None
            targets.append((name, value))
    free = tuple(request.free)
    for key in free:
        grid.check_key(config, key, "--free")
        if key in used:
            raise ConfigError(f"--free {key}: is also a --range axis")
        if free.count(key) > 1:
            raise ConfigError(f"--free {key}: given twice")
    n_targets = len(targets) + kinds.count("target")
    if len(free) != n_targets:
        raise ConfigError(f"{len(free)} --free key(s) need as many --target equations (got {n_targets})")
    over_axis = None
    minimize = request.minimize
    if minimize is not None:
        minimize = _resolve_quantity(prep, minimize, "--minimize", grid.STABILITY_QUANTITIES)
        if minimize in ("contraction", "area_ratio") and len(prep.names) != 2:
            raise ConfigError(f"--minimize {minimize}: only for 2-D section maps (actuated-slip)")
        if request.over is None:
            raise ConfigError("--minimize needs --over KEY=START:STOP:N")
        over_axis = grid.parse_axis(request.over, "--over")
        grid.check_key(config, over_axis.name, "--over")
        if over_axis.name in used or over_axis.name in free:
            raise ConfigError(f"--over {over_axis.name}: is also a --range axis or a --free key")
        if request.refine < 0:
            raise ConfigError(f"--refine {request.refine}: must be >= 0")
    elif request.over is not None:
        raise ConfigError("--over needs --minimize QUANTITY")
    if not axes:
        raise ConfigError("give at least one --range KEY=START:STOP:N (or a ranged --target)")
    if request.chain_length < 0:
        raise ConfigError(f"--chain-length {request.chain_length}: must be >= 0")
    factory = ModelFactory(prep.model, prep.config_text, prep.sets(), prep.engine)
    for axis, kind in zip(axes, kinds, strict=True):  # every value of every key axis must be valid
        if kind == "key":
            for value in axis.values:
                factory.config({axis.name: value})
    if over_axis is not None:
        for value in over_axis.values:
            factory.config({over_axis.name: value})
    current = grid.current_values(config)
    base_guess = (*(float(v) for v in prep.guess), *(float(current[k.split(".")[-1]]) for k in free))
    return SweepSpec(
        command=request.command, model=prep.model, config_text=prep.config_text, config_source=config.source,
        sets=prep.sets(), section_names=prep.names, section_in_degrees=prep.degrees, base_guess=base_guess,
        axes=tuple(axes), axis_kinds=tuple(kinds), free=free, targets=tuple(targets), minimize=minimize,
        over=over_axis, stable_only=request.stable, refine=request.refine, engine=prep.engine,
        engine_label=prep.engine_label, chain_length=request.chain_length,
    )


@dataclass
class SweepOutcome:
    """A finished sweep: its spec, typed rows (sorted by point), summary and directory."""

    spec: SweepSpec
    config: ModelConfig
    rows: list[Row]
    summary: dict[str, Any]
    out: Path

    def report(self) -> dict[str, Any]:
        """What ``results.json`` holds."""
        return {"study": self.spec.study(), "summary": self.summary, "rows": jsonable(self.rows)}


def prepare_sweep(request: SweepRequest) -> tuple[SweepSpec, Prepared]:
    """Load the base configuration and validate the request."""
    prep = Prepared(request.model)
    return build_sweep_spec(request, prep), prep


def run_sweep_study(request: SweepRequest, out: str | Path | None = None, *, fresh: bool = False,
                    workers: int | None = None, scheduler: str | None = None,
                    progress: StudyProgress | None = None, write_json: bool = False) -> SweepOutcome:
    """Run (or resume) a sweep in ``out`` (default ``./slip-COMMAND-MODEL``)."""
    spec, prep = prepare_sweep(request)
    check_arguments(workers, scheduler)
    directory = out_dir(out, request.command, prep.model)
    store = ResultStore(directory, spec.study(), spec.columns(), fresh=fresh)
    run, elapsed = _run_resumable(store, spec.size, "points", progress, lambda sink: run_sweep(
        spec, store, workers=workers, scheduler=scheduler, progress=sink))
    summary = summarise(spec, run.rows)
    summary.update({"computed": run.computed, "reused": run.reused, "seconds": elapsed, "ran_on": run.runner,
                    "engine": spec.engine_label})
    outcome = SweepOutcome(spec, prep.config, run.rows, summary, directory)
    if write_json:
        write_report(directory, outcome.report())
    return outcome


# Each study (sweep, basin, perturbation response) has a request, a spec, an outcome and a runner of
# the same shape, ending alike (the outcome, its report written): each with its own content.
# basins -------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BasinRequest:
    """A 2-D slice of the basin of attraction: ``x`` and ``y`` are ``NAME=START:STOP:N`` of section components."""

    model: ModelRequest
    x: str
    y: str
    max_strides: int = 300
    radius: tuple[str, ...] = ()
    chunk: int | None = None


def neighbourhood(prep: Prepared, items: Sequence[str]) -> tuple[float, ...]:
    """The ch. 4 neighbourhood half-widths (internal units), with ``NAME=VALUE`` (user units) overrides."""
    radius = list(default_radius(prep.names))
    for name, value in grid.parse_named(items, "--radius").items():
        resolved = grid.resolve_section_name(prep.names, name, "--radius")
        if not value > 0:
            raise ConfigError(f"--radius {name}={value:g}: must be > 0")
        i = prep.names.index(resolved)
        radius[i] = grid.user_to_internal(prep.degrees[i], value)
    return tuple(radius)


@dataclass
class BasinOutcome:
    """A finished basin slice: the spec, the grid result, falls, the fixed point and a summary."""

    spec: BasinSpec
    result: BasinResult
    fell: np.ndarray  # (ny, nx) bool: fell before returning
    fixed_point: FixedPoint
    fixed_user: dict[str, float]
    summary: dict[str, Any]
    out: Path
    units: tuple[str, str]  # of x and y

    def report(self) -> dict[str, Any]:
        """What ``results.json`` holds."""
        return jsonable({"study": self.spec.study(), "summary": self.summary, "x": self.spec.x.as_json(),
                         "y": self.spec.y.as_json(), "returned_at": self.result.returned_at.tolist()})


def run_basin_study(request: BasinRequest, out: str | Path | None = None, *, fresh: bool = False,
                    workers: int | None = None, scheduler: str | None = None,
                    progress: StudyProgress | None = None, write_json: bool = False) -> BasinOutcome:
    """Run (or resume) a basin slice in ``out`` (default ``runs/slip-basin-MODEL``)."""
    prep = Prepared(request.model)
    axes = []
    for flag, item in (("--x", request.x), ("--y", request.y)):
        axis = grid.parse_axis(item, flag)
        axes.append(grid.Axis(grid.resolve_section_name(prep.names, axis.name, flag), axis.values))
    if axes[0].name == axes[1].name:
        raise ConfigError(f"--x and --y are both {axes[0].name}")
    if request.max_strides < 1:
        raise ConfigError(f"--max-strides {request.max_strides}: must be >= 1")
    chunk = request.chunk if request.chunk is not None else (8 if prep.engine == "accurate" else 256)
    if chunk < 1:
        raise ConfigError(f"--chunk {chunk}: must be >= 1")
    radius = neighbourhood(prep, request.radius)
    check_arguments(workers, scheduler)
    fp = prep.fixed_point()
    spec = BasinSpec(
        model=prep.model, config_text=prep.config_text, sets=prep.sets(), section_names=prep.names,
        section_in_degrees=prep.degrees, x=axes[0], y=axes[1], center=tuple(float(v) for v in fp.section),
        radius=radius, max_strides=request.max_strides, engine=prep.engine, chunk=chunk,
        engine_label=prep.engine_label,
    )
    directory = out_dir(out, "basin", prep.model)
    store = ResultStore(directory, spec.study(), spec.columns(), fresh=fresh)
    result, elapsed = _run_resumable(store, spec.size, "initial conditions", progress, lambda sink: basin_run(
        spec, store, workers=workers, scheduler=scheduler, progress=sink))
    fell = np.zeros_like(result.mask)
    for row in store.sorted_rows():
        if to_float(row["returned_at"]) < 0:
            fell[int(row["iy"]), int(row["ix"])] = True
    returned = result.returned_at[result.mask]
    ux, uy = grid.section_unit(prep.model, spec.x.name), grid.section_unit(prep.model, spec.y.name)
    fixed_user = registry.to_user(prep.sim, fp.section)
    summary: dict[str, Any] = {
        "fixed_point": fixed_user, "max_abs_eigenvalue": fp.max_abs_eigenvalue,
        "radius": {n: (grid.internal_to_user(d, r) if math.isfinite(r) else None)
                   for n, d, r in zip(prep.names, prep.degrees, radius, strict=True)},
        "area": result.area, "area_unit": f"{ux} x {uy}", "fraction": result.fraction, "cell": result.cell,
        "in_basin": int(result.mask.sum()), "fell": int(fell.sum()),
        "neither": int(result.mask.size - result.mask.sum() - fell.sum()),
        "median_strides_to_return": float(np.median(returned)) if returned.size else None,
        "computed": result.computed, "reused": result.reused, "seconds": elapsed, "ran_on": result.runner,
        "engine": prep.engine_label,
    }
    outcome = BasinOutcome(spec, result, fell, fp, fixed_user, summary, directory, (ux, uy))
    if write_json:
        write_report(directory, outcome.report())
    return outcome


# perturbation responses ---------------------------------------------------------------------------


@dataclass(frozen=True)
class PerturbRequest:
    """``delta`` (``NAME=VALUE``, user units) added to the section that ends stride ``at_stride``."""

    model: ModelRequest
    delta: tuple[str, ...]
    strides: int = 30
    at_stride: int = 2
    radius: tuple[str, ...] = ()


@dataclass
class PerturbOutcome:
    """A perturbation response: the rows, the fixed point and neighbourhood in user units, a summary."""

    study: dict[str, Any]
    model: str
    names: tuple[str, ...]
    deltas: dict[str, float]
    result: PerturbResult
    center_user: list[float]
    radius_user: list[float]
    summary: dict[str, Any]
    out: Path
    time_unit: str

    def report(self) -> dict[str, Any]:
        """What ``results.json`` holds."""
        return jsonable({"study": self.study, "summary": self.summary, "rows": self.result.rows})


def run_perturb_study(request: PerturbRequest, out: str | Path | None = None, *,
                      write_json: bool = False) -> PerturbOutcome:
    """Compute the response and write ``study.json`` and ``results.csv`` to ``out`` (default
    ``./slip-perturb-MODEL``)."""
    prep = Prepared(request.model)
    deltas: dict[str, float] = {}
    for name, value in grid.parse_named(request.delta, "--delta").items():
        deltas[grid.resolve_section_name(prep.names, name, "--delta")] = value
    if request.strides < 1:
        raise ConfigError(f"--strides {request.strides}: must be >= 1")
    if not 0 <= request.at_stride <= request.strides:
        raise ConfigError(f"--at-stride {request.at_stride}: must be between 0 and --strides {request.strides}")
    radius = neighbourhood(prep, request.radius)
    directory = out_dir(out, "perturb", prep.model)
    study = directory / STUDY_FILE
    if study.exists():
        try:
            command = json.loads(study.read_text()).get("spec", {}).get("command")
        except (OSError, json.JSONDecodeError):
            command = None
        if command != "perturb":
            raise ConfigError(f"--out {directory} holds a {command or 'different'} study; use another --out")
    fp = prep.fixed_point()
    engine = make_engine(prep.sim, prep.engine)
    result = perturbation_response(engine, prep.sim, fp.section, deltas, strides=request.strides,
                                   at_stride=request.at_stride, radius=radius)
    directory.mkdir(parents=True, exist_ok=True)
    spec = {"command": "perturb", "model": prep.model, "set": [list(kv) for kv in prep.sets()],
            "delta": deltas, "strides": request.strides, "at_stride": request.at_stride,
            "engine": prep.engine_label}
    study.write_text(json.dumps({"spec": spec}, indent=1, sort_keys=True) + "\n")
    cols = columns(prep.names)
    with (directory / "results.csv").open("w", newline="") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(cols)
        for row in result.rows:
            writer.writerow([cell(row.get(c)) for c in cols])
    center_user = [grid.internal_to_user(d, float(v)) for d, v in zip(prep.degrees, fp.section, strict=True)]
    radius_user = [grid.internal_to_user(d, r) if math.isfinite(r) else math.inf
                   for d, r in zip(prep.degrees, radius, strict=True)]
    summary = {"fixed_point": registry.to_user(prep.sim, fp.section), "delta": deltas,
               "fell_at": result.fell_at, "fall_reason": result.fall_reason,
               "recovered_at": result.recovered_at, "recovery_time": result.recovery_time}
    outcome = PerturbOutcome(spec, prep.model, prep.names, deltas, result, center_user, radius_user, summary,
                             directory, prep.spec.time_unit)
    if write_json:
        write_report(directory, outcome.report())
    return outcome
