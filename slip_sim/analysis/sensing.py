"""A biped run from sensors next to the same run from the truth (``slip-analyze sensed``): the strides
with their true and estimated mean speeds, whether and where it fell, and the estimator's error per
observed quantity (docs/sensing.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slip_sim.config import ConfigError, ModelConfig
from slip_sim.models import registry
from slip_sim.runtime.offline import run_layered, run_sensed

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
    truth = run_layered(sim, config.control.controller(), section, period, strides, perturbations)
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
