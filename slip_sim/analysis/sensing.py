"""A biped run from sensors next to the same run from the truth (``slip-analyze sensed``): the strides
with their true and estimated mean speeds, whether and where it fell, and the estimator's error per
observed quantity; and the robustness of a configuration under a sensing level (``--robustness``):
recovery after a speed drop and the largest survivable drop, from sensors and from the truth
(docs/sensing.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slip_sim.analysis.empirical import NEIGHBOURHOOD
from slip_sim.config import ConfigError, ModelConfig
from slip_sim.models import registry
from slip_sim.runtime.offline import RunResult, run_layered, run_sensed

#: the section components of the ch. 4 neighbourhood test: index in the biped's section -> half-width
#: (a tick-sampled run jitters by up to ~1.1 of these half-widths unperturbed, so the tests use BAND x it)
NEIGHBOURHOOD_INDEX = {0: NEIGHBOURHOOD["speed"], 1: NEIGHBOURHOOD["velocity_angle"], 5: NEIGHBOURHOOD["trunk_angle"],
                       6: NEIGHBOURHOOD["trunk_rate"]}
BAND = 2.0

#: the observation's quantities, and whether each is an angle (reported in degrees)
OBSERVED = (("alpha", True), ("alpha_dot", True), ("phi_l", True), ("phi_l_dot", True), ("phi_r", True),
            ("phi_r_dot", True), ("x_dot", False))


@dataclass(frozen=True)
class SensedStride:
    index: int
    time: float  # s, the true section time
    mean_speed: float  # m/s, true
    estimated_mean_speed: float  # m/s, what the stride layer was told


@dataclass(frozen=True)
class SensedOutcome:
    source: str
    period: float
    strides: list[SensedStride]
    fallen: str  # '' if it ran every stride
    truth_strides: int  # strides of the same run from the truth
    truth_fallen: str
    truth_final_speed: float
    #: RMS and largest |estimate - truth| per observed quantity over every tick (deg, deg/s; m/s for x_dot)
    errors: dict[str, tuple[float, float]]
    stance_mismatch_ticks: int  # ticks where the estimated stance leg was not the true one
    ticks: int


def sensed_run(config: ModelConfig, strides: int, perturbations: dict[int, tuple[float, float, float]] | None = None,
               period: float = 1e-3) -> SensedOutcome:
    """Run ``strides`` strides of a biped configuration with a ``sensors`` section from sensors, and from
    the truth; ``perturbations`` as in :func:`slip_sim.runtime.offline.run_layered` (m/s, rad, rad/s)."""
    if config.model != "biped" or config.sensors is None:
        raise ConfigError(f"{config.source}: needs a biped configuration with a 'sensors' section "
                          "(e.g. config/biped_sensed.yaml)")
    sim = registry.build(config)
    section = registry.to_internal(sim, config.guess)
    run = run_sensed(sim, config.control.controller(), section, period, strides, config.sensors, config.estimator,
                     perturbations, keep_observations=True)
    truth = _run(config, strides, perturbations, False, period)
    estimated = [e.mean_speed for e in run.estimated_events if e.kind == "stride"]
    rows = [SensedStride(e.stride_index, e.time, e.mean_speed, estimated[i] if i < len(estimated) else math.nan)
            for i, e in enumerate(run.result.strides)]
    errors: dict[str, tuple[float, float]] = {}
    for name, angle in OBSERVED:
        diff = np.array([getattr(est, name) - getattr(true, name) for _, est, true in run.observations])
        scale = 180.0 / math.pi if angle else 1.0
        errors[name] = (float(np.sqrt(np.mean(diff**2))) * scale if len(diff) else math.nan,
                        float(np.max(np.abs(diff))) * scale if len(diff) else math.nan)
    mismatch = sum(1 for _, est, true in run.observations if est.stance_leg != true.stance_leg)
    final = truth.strides[-1].mean_speed if truth.strides else math.nan
    return SensedOutcome(config.source, period, rows, run.result.fallen, len(truth.strides), truth.fallen, final,
                         errors, mismatch, len(run.observations))


def _run(config: ModelConfig, strides: int, perturbations: dict[int, tuple[float, float, float]] | None,
         sensed: bool, period: float) -> RunResult:
    sim = registry.build(config)
    section = registry.to_internal(sim, config.guess)
    if sensed:
        return run_sensed(sim, config.control.controller(), section, period, strides, config.sensors,
                          config.estimator, perturbations).result
    return run_layered(sim, config.control.controller(), section, period, strides, perturbations)


def steady_section(config: ModelConfig, sensed: bool, strides: int, period: float = 1e-3) -> np.ndarray | None:
    """The last section of the unperturbed run (None if it falls): the centre of the recovery test."""
    reference = _run(config, strides, None, sensed, period)
    return None if reference.fallen else reference.sections[-1]


def recovery_strides(config: ModelConfig, d_speed: float, sensed: bool, at: int = 5, horizon: int = 40,
                     period: float = 1e-3, center: np.ndarray | None = None) -> int | None:
    """Strides after a ``d_speed`` (m/s) perturbation at the section ending stride ``at`` until every later
    section stays within ``BAND`` x the ch. 4 neighbourhood of the unperturbed run's last section
    (``center``, computed if not given); None when it falls or does not get back within ``horizon`` strides."""
    if center is None:
        center = steady_section(config, sensed, at + horizon, period)
    run = _run(config, at + horizon, {at: (d_speed, 0.0, 0.0)}, sensed, period)
    if run.fallen or center is None:
        return None
    sections = run.sections[at:]
    inside = [all(abs(s[i] - center[i]) < BAND * w for i, w in NEIGHBOURHOOD_INDEX.items()) for s in sections]
    for k in range(len(inside)):
        if all(inside[k:]):
            return k if k < len(inside) - 1 else None
    return None


def largest_drop(config: ModelConfig, sensed: bool, high: float = 1.5, resolution: float = 0.02, at: int = 5,
                 horizon: int = 40, period: float = 1e-3) -> float:
    """The largest speed drop (m/s, at the section ending stride ``at``) it recovers from (bisection to
    ``resolution``; 0 if it does not recover from the smallest)."""
    center = steady_section(config, sensed, at + horizon, period)
    if center is None or recovery_strides(config, -resolution, sensed, at, horizon, period, center) is None:
        return 0.0
    low, top = resolution, high
    while top - low > resolution:
        middle = 0.5 * (low + top)
        if recovery_strides(config, -middle, sensed, at, horizon, period, center) is None:
            top = middle
        else:
            low = middle
    return low


@dataclass(frozen=True)
class RobustnessRow:
    config: str
    truth_recovery: int | None  # strides after -0.2 m/s, from the truth
    sensed_recovery: int | None  # the same from sensors
    truth_drop: float  # the largest survivable speed drop, m/s
    sensed_drop: float


def robustness(config: ModelConfig, d_speed: float = -0.2, horizon: int = 40) -> RobustnessRow:
    """Recovery after ``d_speed`` and the largest survivable drop, from the truth and from sensors."""
    if config.model != "biped" or config.sensors is None:
        raise ConfigError(f"{config.source}: needs a biped configuration with a 'sensors' section")
    return RobustnessRow(config.source, recovery_strides(config, d_speed, False, horizon=horizon),
                         recovery_strides(config, d_speed, True, horizon=horizon),
                         largest_drop(config, False, horizon=horizon), largest_drop(config, True, horizon=horizon))
