"""Layer-by-layer tuning (thesis ch. 5): tune only the parameters of the layer being added, the layers
below kept as they are, for one objective, bounded and seeded (scipy's differential evolution).

Objectives (smaller is better; the reported value is in the objective's own sign):

- ``max-eig``: max |eigenvalue| of the stride map at the fixed point (local stability);
- ``recovery``: strides until the section state is back in the ch. 4 neighbourhood for good after a
  given perturbation of the fixed point (a fall or no such return within ``horizon`` strides:
  ``horizon + 10``);
- ``speed-drop``: minus the largest speed drop at the section (m/s) the robot recovers from in that
  sense (bisection to 0.01 m/s, up to ``max_drop``);
- ``step-down``: minus the largest step down of the ground at the section's stance foot (m) it recovers
  from (bisection to 5 mm, up to ``max_step``), the robustness benchmark's step
  (:mod:`slip_sim.analysis.robustness`);
- ``basin-volume``: minus the share of the basin-volume box (:mod:`slip_sim.analysis.basin_volume`: its
  default half-widths around the trial's fixed point, the layers' memory held) that returns to the
  neighbourhood within ``volume_strides`` strides, on ``volume_samples`` seeded Sobol samples, the same
  for every trial (common random numbers), on the RK8 scheme (its verdicts agree with the replica's on
  >= 99.5 % of samples);
- ``basin-volume+max-eig``: ``weight * max|eig| - (1 - weight) * share``, both in [0, 1] at a stable
  orbit: local stability and basin size together.

Strides and the fixed points of the trials run on the biped's fast replica (:mod:`slip_sim.fast`: the
accurate engine's numbers to the last bit, ~50x faster; the shipped configurations' fixed points and
eigenvalues from it equal the accurate engine's bit for bit); the configuration's own fixed point, whose
touchdown and liftoff events re-basing reads, on the accurate engine.

Recovery and survival are :mod:`slip_sim.analysis.survival`'s, the same rule as the layer story's.

Transition-regulator gains are *re-based*: when ``trunk_regulator_gain_deg`` or
``leg_regulator_gain_deg`` changes, ``trunk_base_deg`` / ``leg_base_deg`` are recomputed from the
current orbit's touchdown and liftoff speeds so that the regulator outputs the same references on the
orbit, which then stays put (the thesis tunes the gains, not the orbit); Newton re-converges the
small remainder (the two steps of a stride are not exactly symmetric).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slip_sim.analysis.engines import Engine, make_engine, resolve_engine
from slip_sim.analysis.plant_names import PLANTS
from slip_sim.analysis.return_map import FixedPoint, FixedPointError, find_fixed_point
from slip_sim.analysis.survival import STEP_DOWN, PerturbationError, largest, perturbed_section, respond
from slip_sim.closed_loop import registry
from slip_sim.config import ConfigError, load_config

OBJECTIVES = ("max-eig", "recovery", "speed-drop", "step-down", "basin-volume", "basin-volume+max-eig")
#: ``plant``: the model's stride map (the default), or a plant of :data:`slip_sim.analysis.sim2sim.PLANTS`
#: (the tick plant or MuJoCo through the estimator), where these objectives are measured from runs
MODEL_PLANT = "model"
PLANT_OBJECTIVES = ("max-eig", "recovery")
VOLUME_OBJECTIVES = ("basin-volume", "basin-volume+max-eig")
REBASED = {"trunk_regulator_gain_deg": "trunk_base_deg", "leg_regulator_gain_deg": "leg_base_deg"}
PENALTY = 10.0  # above any max |eig| or basin objective; recovery's is its own (Tuner.penalty)


def _engine(sim: Any) -> Engine:
    """The biped's fast replica (bit for bit the accurate engine), or its own stride map where it has none."""
    return make_engine(sim, resolve_engine(sim, "auto"))


class TuneError(ValueError):
    """A bad tuning request (the message says what)."""


@dataclass(frozen=True)
class Bound:
    key: str  # a control key of the configuration (user units, as in the YAML)
    low: float
    high: float


@dataclass
class Evaluation:
    values: dict[str, float]  # the tuned keys (and re-based ones), user units
    objective: float
    fixed_point: FixedPoint | None
    note: str = ""


@dataclass
class TuneResult:
    objective: str
    before: Evaluation
    after: Evaluation
    evaluations: int
    history: list[tuple[dict[str, float], float]] = field(default_factory=list)


def parse_bound(text: str) -> Bound:
    """``key=low:high``."""
    match = re.fullmatch(r"\s*([A-Za-z_][A-Za-z0-9_]*)\s*=\s*([^:]+):([^:]+)\s*", text)
    if not match:
        raise TuneError(f"--param {text!r}: expected KEY=LOW:HIGH, e.g. flight_speed_gain=0:10")
    try:
        low, high = float(match[2]), float(match[3])
    except ValueError:
        raise TuneError(f"--param {text!r}: LOW and HIGH must be numbers") from None
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise TuneError(f"--param {text!r}: need finite LOW < HIGH")
    return Bound(match[1], low, high)


class Tuner:
    """Evaluates one objective for parameter values of one configuration (the layers below fixed)."""

    def __init__(self, path: str | Path, bounds: Sequence[Bound], objective: str,
                 perturbation: Mapping[str, float] | None = None, horizon: int = 40, max_drop: float = 2.0,
                 progress: Callable[[str], None] | None = None, max_step: float = 0.45,
                 volume_samples: int = 1024, volume_strides: int = 300, weight: float = 0.5,
                 plant: str = MODEL_PLANT, plant_strides: int = 60) -> None:
        if objective not in OBJECTIVES:
            raise TuneError(f"objective {objective!r}: choose one of {', '.join(OBJECTIVES)}")
        if plant != MODEL_PLANT and plant not in PLANTS:
            raise TuneError(f"--plant {plant}: choose one of {MODEL_PLANT}, {', '.join(PLANTS)}")
        if plant != MODEL_PLANT and objective not in PLANT_OBJECTIVES:
            raise TuneError(f"--objective {objective} is the model's; on --plant {plant}: "
                            f"{', '.join(PLANT_OBJECTIVES)}")
        if plant_strides < 10:
            raise TuneError(f"--plant-strides {plant_strides}: must be >= 10")
        self.plant, self.plant_strides = plant, plant_strides
        self.path = Path(path)
        self.base = load_config(self.path)
        if registry.MODEL_SPECS[self.base.model].legs != 2:
            raise TuneError(f"{path}: the layer-by-layer tuner is for the biped (got {self.base.model})")
        control_keys = set(self.base.raw.get("control", {}))
        unknown = [b.key for b in bounds if b.key not in control_keys]
        if unknown:
            raise TuneError(f"unknown control key(s) {unknown}; the configuration has {sorted(control_keys)}")
        if not bounds:
            raise TuneError("give at least one --param KEY=LOW:HIGH")
        needed = ("trunk_regulator_gain_deg", "leg_regulator_gain_deg", "trunk_base_deg", "leg_base_deg",
                  "desired_speed")
        if any(b.key in REBASED for b in bounds) and not control_keys.issuperset(needed):
            raise TuneError(f"re-basing the transition regulator needs the control keys {list(needed)} in {path}")
        self.bounds = list(bounds)
        self.objective = objective
        self.perturbation = dict(perturbation or {"speed_mps": -0.2})
        if plant != MODEL_PLANT and objective == "recovery" and set(self.perturbation) != {"speed_mps"}:
            raise TuneError(f"--perturb on --plant {plant}: a speed drop only (speed_mps=DELTA)")
        self.horizon = horizon
        #: the objective of a point without a gait (invalid, no fixed point, a run that falls): :data:`PENALTY`,
        #: for ``recovery`` worse than the slowest recovery (``horizon + 10`` strides: not back)
        self.penalty = PENALTY if objective != "recovery" else max(PENALTY, horizon + 20.0)
        self.max_drop = max_drop
        leg = registry.spec_of(self.base.model).leg_length(self.base.physical)
        if not 0.0 < max_step < leg:
            raise TuneError(f"--max-step {max_step:g}: must be in (0, the leg length {leg:g}) m")
        self.max_step = max_step
        if volume_samples < 1 or volume_strides < 1 or not 0.0 <= weight <= 1.0:
            raise TuneError("--volume-samples and --volume-strides must be >= 1, --weight in [0, 1]")
        self.volume_samples, self.volume_strides, self.weight = volume_samples, volume_strides, weight
        self.progress = progress
        self.evaluations = 0
        self.history: list[tuple[dict[str, float], float]] = []
        self._evaluated: dict[tuple[tuple[str, float], ...], Evaluation] = {}
        self._guess: np.ndarray | None = None
        base_sim = registry.build(self.base)
        base_fp = self._fixed_point(base_sim, registry.to_internal(base_sim, self.base.guess), accurate=True)
        if base_fp is None:
            raise TuneError(f"{path}: no periodic orbit from the configuration's guess")
        self.base_fp: FixedPoint = base_fp
        try:
            perturbed_section(base_sim, base_fp, self.perturbation)
        except PerturbationError as exc:
            raise TuneError(str(exc)) from None

    # ---------------------------------------------------------------------------------- pieces
    def _fixed_point(self, sim: Any, guess: np.ndarray, accurate: bool = False) -> FixedPoint | None:
        """The fixed point from ``guess`` (None if Newton fails); ``accurate``: on the accurate engine, whose
        stride has the touchdown and liftoff events that re-basing reads."""
        try:
            return find_fixed_point(sim.stride if accurate else _engine(sim).stride, guess)
        except FixedPointError:
            return None

    def overrides(self, values: Mapping[str, float]) -> dict[str, float]:
        """The tuned values plus the re-based transition-regulator bases."""
        out = dict(values)
        if any(key in REBASED for key in values):
            td_speed, lo_speed = orbit_event_speeds(self.base_fp)
            raw = self.base.raw["control"]
            v_des = float(raw.get("desired_speed", 0.0))
            k_alpha = math.radians(out.get("trunk_regulator_gain_deg", float(raw["trunk_regulator_gain_deg"])))
            k_phi = math.radians(out.get("leg_regulator_gain_deg", float(raw["leg_regulator_gain_deg"])))
            alpha_r = float(self.base.control.trunk_base) - math.radians(
                float(raw["trunk_regulator_gain_deg"])) * (td_speed - v_des)
            phi_des = float(self.base.control.leg_base) - math.radians(float(raw["leg_regulator_gain_deg"])) * lo_speed
            out["trunk_base_deg"] = math.degrees(alpha_r + k_alpha * (td_speed - v_des))
            out["leg_base_deg"] = math.degrees(phi_des + k_phi * lo_speed)
        return out

    def evaluate(self, values: Mapping[str, float]) -> Evaluation:
        """The objective at ``values`` (tuned keys, user units); a point already evaluated is not recomputed
        (the search hands its best point back, which it has evaluated)."""
        point = tuple(sorted((k, float(v)) for k, v in values.items()))
        if point in self._evaluated:
            return self._evaluated[point]
        evaluation = self._evaluate(values)
        self._evaluated[point] = evaluation
        return evaluation

    def _evaluate(self, values: Mapping[str, float]) -> Evaluation:
        self.evaluations += 1
        keys = self.overrides(values)
        try:
            config = load_config(self.path, overrides=keys)
        except ConfigError as exc:
            return self._record(Evaluation(keys, self.penalty, None, f"invalid: {exc}"))
        sim = registry.build(config)
        guess = self._guess if self._guess is not None else self.base_fp.section
        fp = self._fixed_point(sim, guess)
        if fp is None:
            return self._record(Evaluation(keys, self.penalty, None, "no fixed point"))
        if self.plant != MODEL_PLANT:
            value = self._on_plant(keys)
        elif self.objective == "max-eig":
            value = fp.max_abs_eigenvalue
        elif self.objective == "recovery":
            value = float(self._recovery(sim, fp, self.perturbation))
        elif self.objective == "speed-drop":
            value = -largest(sim, fp, "speed_mps", self.max_drop, 0.01, self.horizon, _engine(sim))
        elif self.objective == "step-down":
            value = -largest(sim, fp, STEP_DOWN, self.max_step, 0.005, self.horizon, _engine(sim))
        else:
            share = self.basin_share(keys, fp)
            value = -share if self.objective == "basin-volume" else (
                self.weight * fp.max_abs_eigenvalue - (1.0 - self.weight) * share)
        if value < self.penalty:
            self._guess = fp.section
        return self._record(Evaluation(keys, value, fp))

    def _on_plant(self, keys: Mapping[str, float]) -> float:
        """The objective on ``self.plant`` through the estimator and the hardware interface (sim-to-sim):
        max |eig| of the excited run's fitted return map, or the strides to recover from the speed drop;
        :attr:`penalty` for a run that falls or a fit that fails."""
        from slip_sim.analysis.sim2sim import PlantLoop, loop_fit, loop_recovery  # (MuJoCo: only for a plant)

        loop = PlantLoop.of(str(self.path), self.plant, dict(keys))
        if self.objective == "max-eig":
            fit = loop_fit(loop, self.plant_strides)
            ok = math.isfinite(fit.max_abs_eigenvalue) and not fit.fallen
            return fit.max_abs_eigenvalue if ok else self.penalty
        recovered, fall = loop_recovery(loop, self.perturbation["speed_mps"], horizon=self.horizon)
        return self.penalty if fall else float(self.horizon + 10 if recovered is None else recovered)

    def basin_share(self, keys: Mapping[str, float], fp: FixedPoint) -> float:
        """The share of the basin-volume box around ``fp`` that returns (the configuration with ``keys``)."""
        from slip_sim.analysis.basin_volume import measure, volume_spec

        spec = volume_spec(self.path, self.base.model, keys, fp.section, samples=self.volume_samples,
                           max_strides=self.volume_strides)
        return measure(spec).estimate.fraction

    def _record(self, evaluation: Evaluation) -> Evaluation:
        self.history.append((evaluation.values, evaluation.objective))
        if self.progress is not None:
            best = min(v for _, v in self.history)
            shown = ", ".join(f"{k}={v:.4g}" for k, v in evaluation.values.items())
            self.progress(f"[{self.evaluations}] {shown} -> {self.objective} {evaluation.objective:.4f} "
                          f"(best {best:.4f}){' ' + evaluation.note if evaluation.note else ''}")
        return evaluation

    def _recovery(self, sim: Any, fp: FixedPoint, perturbation: Mapping[str, float]) -> int:
        recovered = respond(sim, fp, perturbation, self.horizon, _engine(sim).stride).recovered_in
        return self.horizon + 10 if recovered is None else recovered

    # ---------------------------------------------------------------------------------- search
    def run(self, seed: int = 0, maxiter: int = 6, popsize: int = 4) -> TuneResult:
        from scipy.optimize import differential_evolution

        before = self.evaluate({b.key: float(self.base.raw["control"][b.key]) for b in self.bounds})

        def cost(x: np.ndarray) -> float:
            return self.evaluate({b.key: float(v) for b, v in zip(self.bounds, x, strict=True)}).objective

        found = differential_evolution(cost, [(b.low, b.high) for b in self.bounds], seed=seed, maxiter=maxiter,
                                       popsize=popsize, polish=False, tol=1e-3, updating="immediate")
        best = {b.key: float(v) for b, v in zip(self.bounds, found.x, strict=True)}
        after = self.evaluate(best)
        if after.objective > before.objective:  # never hand back something worse than what came in
            after = before
        return TuneResult(self.objective, before, after, self.evaluations, self.history)


def orbit_event_speeds(fp: FixedPoint) -> tuple[float, float]:
    """(mean post-impact x_dot at the touchdowns, mean x_dot at the liftoffs) along the orbit."""
    events = fp.stride.events
    td = [float(e.state[5]) for e in events if e.kind == "touchdown"]
    lo = [float(e.state[5]) for e in events if e.kind == "liftoff"]
    if not td or not lo:
        raise TuneError("the orbit's stride has no touchdown/liftoff events to re-base on")
    return sum(td) / len(td), sum(lo) / len(lo)


def write_config(path: str | Path, source: str | Path, result: TuneResult, guess: Mapping[str, float]) -> Path:
    """The source YAML with the tuned control keys and the new fixed point as its guess (comments kept)."""
    text = Path(source).read_text()
    for section, updates in (("control", result.after.values), ("guess", guess)):
        for key, value in updates.items():
            text = _replace_in_section(text, section, key, value, source)
    header = (f"# tuned by slip-tune ({result.objective}: {result.before.objective:.4f} -> "
              f"{result.after.objective:.4f}, {result.evaluations} evaluations) from {source}\n")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(header + text)
    return out


def _replace_in_section(text: str, section: str, key: str, value: float, source: str | Path) -> str:
    lines = text.splitlines(keepends=True)
    try:
        start = next(i for i, line in enumerate(lines) if re.match(rf"{section}:\s*(#.*)?$", line))
    except StopIteration:
        raise TuneError(f"{source}: no {section}: section") from None
    pattern = re.compile(rf"^(\s+{re.escape(key)}:\s*)([^#\n]*?)(\s*(#.*)?)$")
    for i in range(start + 1, len(lines)):
        if lines[i].strip() and not lines[i][0].isspace():
            break  # the next top-level section
        match = pattern.match(lines[i].rstrip("\n"))
        if match:
            lines[i] = f"{match[1]}{value:.10g}{match[3]}\n"
            return "".join(lines)
    raise TuneError(f"{source}: {section}.{key} not found to update")

