"""Sim-to-sim (docs/sim2sim.md): the unchanged estimator and layers of a biped configuration on the
project's plant and on MuJoCo (``model`` and ``physical`` contact), all from ideal sensors, through the
hardware interface; per run whether it survives, the gait over its last strides, the peak hip torque and
the foot's slip per stance."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from slip_control.estimation import BipedEstimatorParameters
from slip_control.laws.retraction import SwingRetraction
from slip_sim.analysis.plant_names import PLANTS, PROJECT
from slip_sim.analysis.sensing import (
    MapFit,
    RecordingController,
    excitation,
    fit_map,
    section_series,
    strides_to_recover,
)
from slip_sim.closed_loop import registry
from slip_sim.closed_loop.mujoco_runs import run_mujoco_sensed
from slip_sim.closed_loop.offline import SensedRun, run_sensed
from slip_sim.config import ModelConfig, load_config
from slip_sim.plants.mujoco.plant import MujocoBipedPlant
from slip_sim.runtime.sensors import BipedSensorParameters

#: the layered configurations: real-time layer only, + speed feedback, + transition regulator, + speed
#: regulator, the hardware configuration, and it with the smallest change that runs one-sided contact
CONFIGS = ("biped.yaml", "biped_speed_feedback.yaml", "biped_transition.yaml", "biped_speed_regulator.yaml",
           "biped_hardware.yaml", "biped_mujoco.yaml")
#: the strides the gait statistics are taken over (the last of a run)
LAST = 20
#: the estimator of a configuration without an ``estimator`` section: a real force sensor needs contact
#: thresholds (MuJoCo's foot reads a few N off the ground: its mass against the shank's stop), those of
#: config/biped_hardware.yaml; the default 0 N reads the project's plant's exact 0 in the air only
ESTIMATOR = BipedEstimatorParameters(contact_on=50.0, contact_off=20.0)


@dataclass(frozen=True)
class Sim2SimRow:
    """One configuration on one plant: ``strides`` completed (of the run's ``target``), the fall's reason
    ('' if none), and over the last :data:`LAST` strides (or all, if fewer) the mean speed and its spread
    (std), stride time and length, the cost of transport; the peak hip torque commanded; the foot's mean
    and largest |slip| per stance (m; the project's plant pins it: 0) and the stance foot's contact breaks."""

    config: str
    plant: str
    target: int
    strides: int
    fall: str
    mean_speed: float
    speed_spread: float
    stride_time: float
    stride_length: float
    cost_of_transport: float
    peak_hip_torque: float
    mean_slip: float
    max_slip: float
    contact_breaks: int
    wall: float = 0.0  # s this run took
    #: every completed stride's mean speed (m/s), in order
    speeds: tuple[float, ...] = ()

    @property
    def survived(self) -> bool:
        return not self.fall and self.strides >= self.target


@dataclass
class Sim2SimTable:
    rows: list[Sim2SimRow] = field(default_factory=list)
    wall: float = 0.0


def _summary(config_name: str, plant: str, target: int, run: SensedRun, weight: float, peak: float,
             slips: Sequence[float], breaks: int, wall: float) -> Sim2SimRow:
    strides = run.result.strides
    last = strides[-LAST:]
    speeds = np.array([e.mean_speed for e in last]) if last else np.array([math.nan])
    length = float(np.mean([e.stride_length for e in last])) if last else math.nan
    work = float(np.mean([e.hip_work for e in last])) if last else math.nan
    slip = np.abs(np.asarray(slips, dtype=float)) if len(slips) else np.zeros(1)
    return Sim2SimRow(
        config_name, plant, target, len(strides), run.result.fallen, float(np.mean(speeds)), float(np.std(speeds)),
        float(np.mean([e.stride_time for e in last])) if last else math.nan, length,
        work / (weight * length) if last else math.nan, peak, float(np.mean(slip)), float(np.max(slip)), breaks, wall,
        tuple(float(e.mean_speed) for e in strides))


@dataclass
class PlantLoop:
    """One configuration's closed loop through the hardware interface on one of :data:`PLANTS`, from ideal
    sensors or (``sensors``) the configuration's sensor models: what every sim-to-sim run shares."""

    config: ModelConfig
    plant: str
    biped: Any
    section: np.ndarray
    estimator: BipedEstimatorParameters
    sensors: BipedSensorParameters | None

    @classmethod
    def of(cls, config_name: str, plant: str, overrides: dict[str, object] | None = None,
           nominal: bool = False) -> PlantLoop:
        if plant not in PLANTS:
            raise ValueError(f"plant {plant!r}; allowed: {', '.join(PLANTS)}")
        config = load_config(config_name, overrides=overrides)
        if nominal and config.sensors is None:
            raise ValueError(f"{config_name}: no sensors section for nominal sensors")
        biped = registry.build(config)
        return cls(config, plant, biped, registry.to_internal(biped, config.guess), config.estimator or ESTIMATOR,
                   config.sensors if nominal else None)

    @property
    def period(self) -> float:
        return float(self.config.integrator.control_period)

    @property
    def name(self) -> str:
        """The plant as the tables name it."""
        return self.plant + (" (nominal sensors)" if self.sensors is not None else "")

    def run(self, controller: Any, strides: int, perturbations: Mapping[int, tuple[float, float, float]] | None = None
            ) -> tuple[SensedRun, MujocoBipedPlant | None]:
        """``strides`` strides with ``perturbations`` (``run_layered``'s); the MuJoCo plant, None on the project's."""
        if self.plant == PROJECT:
            return run_sensed(self.biped, controller, self.section, self.period, strides,
                              self.sensors or BipedSensorParameters(), self.estimator, perturbations), None
        params = replace(self.config.mujoco, contact=self.plant.split()[1])
        return run_mujoco_sensed(self.biped, controller, self.section, self.period, strides, params, self.estimator,
                                 perturbations, sensors=self.sensors)


def run_one(config_name: str, plant: str, strides: int, overrides: dict[str, object] | None = None,
            retraction: tuple[float, float] | None = None, nominal: bool = False) -> Sim2SimRow:
    """One configuration (a shipped file name or a path) on one of :data:`PLANTS` for ``strides`` strides,
    from ideal sensors (the project's sensor models with no noise, bias or latency; MuJoCo's sensors).
    ``retraction``: (rate rad/s, window s) of a swing-leg retraction in flight
    (:class:`slip_control.laws.retraction.SwingRetraction`), none by default. ``nominal``: from the
    configuration's ``sensors`` section instead (the project's sensor models on either plant's state)."""
    loop = PlantLoop.of(config_name, plant, overrides, nominal)
    controller = loop.config.control.controller()
    period = loop.period
    peak = [0.0]
    torques = controller.torques
    if retraction is not None:
        law = controller.real_time
        torques = SwingRetraction(retraction[0], retraction[1], period, law.leg_kp, law.leg_kd).wrap(torques)

    def recorded(obs: Any) -> tuple[float, float]:
        u = torques(obs)
        peak[0] = max(peak[0], abs(float(u[0])), abs(float(u[1])))
        return u

    controller.torques = recorded
    started = time.perf_counter()
    run, mujoco_plant = loop.run(controller, strides)
    slips: Sequence[float] = [] if mujoco_plant is None else mujoco_plant.stats.slips
    breaks = 0 if mujoco_plant is None else mujoco_plant.stats.contact_breaks
    return _summary(config_name, loop.name, strides, run, loop.biped.weight, peak[0], slips, breaks,
                    time.perf_counter() - started)


def sim2sim_table(configs: Sequence[str] = CONFIGS, plants: Sequence[str] = PLANTS, strides: int = 100,
                  overrides: dict[str, object] | None = None,
                  progress: Callable[[Sim2SimRow], None] | None = None, nominal: bool = False) -> Sim2SimTable:
    """Every configuration on every plant (:func:`run_one`; ``nominal``: from each configuration's
    ``sensors`` section); ``progress`` sees each row as it is done."""
    table = Sim2SimTable()
    started = time.perf_counter()
    for config_name in configs:
        for plant in plants:
            row = run_one(config_name, plant, strides, overrides, nominal=nominal)
            table.rows.append(row)
            if progress is not None:
                progress(row)
    table.wall = time.perf_counter() - started
    return table


COLUMNS = ("config", "plant", "survives", "mean speed (spread) m/s", "stride time s", "stride length m", "CoT",
           "peak hip torque N m", "foot slip per stance mm (max)", "contact breaks")


def markdown_rows(table: Sim2SimTable) -> list[str]:
    """The table in Markdown (docs/sim2sim.md's layout)."""
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + " --- |" * len(COLUMNS)]
    for r in table.rows:
        survives = f"{r.strides} strides" if r.survived else f"falls in stride {r.strides}: {r.fall}"
        gait = (f"{r.mean_speed:.3f} ({r.speed_spread:.3f})", f"{r.stride_time:.4f}", f"{r.stride_length:.4f}",
                f"{r.cost_of_transport:.4f}") if r.strides else ("-", "-", "-", "-")
        lines.append("| " + " | ".join([r.config, r.plant, survives, *gait, f"{r.peak_hip_torque:.0f}",
                                        f"{1e3 * r.mean_slip:.2f} ({1e3 * r.max_slip:.2f})",
                                        str(r.contact_breaks)]) + " |")
    return lines


# stability on each plant: max |eig| of the empirical return map, the recovery after a speed drop -------------
#: the speed drop of the recovery test (m/s) and the section it is applied at (ending this stride)
RECOVERY_DROP, RECOVERY_AT, RECOVERY_HORIZON = -0.2, 20, 40


@dataclass(frozen=True)
class StabilityRow:
    """One configuration's stability on one plant: max |eig| (and its bootstrap std) of the empirical return
    map of a ``strides``-stride run with the perturbation series of ``slip-analyze sensed --eig``
    (:func:`slip_sim.analysis.sensing.excitation`; the fit of ``slip-bag analyze``), and the strides to
    recover after :data:`RECOVERY_DROP` at stride :data:`RECOVERY_AT` (None: fell or not back within
    :data:`RECOVERY_HORIZON`; the rule of ``slip-analyze robustness``)."""

    config: str
    plant: str
    strides: int
    max_abs_eigenvalue: float  # nan when the fit failed or the run fell first
    eigenvalue_std: float
    pairs: int
    excited_fall: str  # '' if the excited run ran every stride
    recovery: int | None
    recovery_fall: str  # '' if neither the reference nor the perturbed run fell
    wall: float = 0.0


def stability_one(config_name: str, plant: str, strides: int = 100, overrides: dict[str, object] | None = None,
                  nominal: bool = False, bootstrap: int = 200) -> StabilityRow:
    """:class:`StabilityRow` of one configuration on one plant (three runs: excited, reference, perturbed)."""
    loop = PlantLoop.of(config_name, plant, overrides, nominal)
    started = time.perf_counter()
    fit = loop_fit(loop, strides, bootstrap)
    recovery, fall = loop_recovery(loop)
    return StabilityRow(config_name, loop.name, strides, fit.max_abs_eigenvalue, fit.std, fit.pairs,
                        fit.fallen, recovery, fall, time.perf_counter() - started)


def loop_fit(loop: PlantLoop, strides: int, bootstrap: int = 200) -> MapFit:
    """The empirical return map's fit of a ``strides``-stride run on ``loop`` under the excitation series."""
    recorder = RecordingController.of(loop.config.control.controller())
    excited, _ = loop.run(recorder, strides, excitation(strides))
    return fit_map(section_series(excited.result, recorder), excited.result.fallen, bootstrap)


def loop_recovery(loop: PlantLoop, d_speed: float = RECOVERY_DROP, at: int = RECOVERY_AT,
                  horizon: int = RECOVERY_HORIZON) -> tuple[int | None, str]:
    """(strides to recover from ``d_speed`` at the section ending stride ``at``, or None; the fall of the
    reference or the perturbed run, '' if neither fell)."""
    reference, _ = loop.run(loop.config.control.controller(), at + horizon)
    perturbed, _ = loop.run(loop.config.control.controller(), at + horizon, {at: (d_speed, 0.0, 0.0)})
    fall = reference.result.fallen or perturbed.result.fallen
    if fall:
        return None, fall
    return strides_to_recover(perturbed.result.sections[at:], reference.result.sections[-1]), ""


STABILITY_COLUMNS = ("config", "plant", "max abs eig (std, pairs)", f"strides to recover from {RECOVERY_DROP:g} m/s")


def stability_markdown(rows: Sequence[StabilityRow]) -> list[str]:
    """The stability table in Markdown."""
    lines = ["| " + " | ".join(STABILITY_COLUMNS) + " |", "|" + " --- |" * len(STABILITY_COLUMNS)]
    for r in rows:
        eig = (f"{r.max_abs_eigenvalue:.3f} ({r.eigenvalue_std:.3f}, {r.pairs})" if math.isfinite(r.max_abs_eigenvalue)
               else f"- (falls: {r.excited_fall})" if r.excited_fall else "- (no fit)")
        recovery = (str(r.recovery) if r.recovery is not None
                    else f"- (falls: {r.recovery_fall})" if r.recovery_fall else f"- (not back in {RECOVERY_HORIZON})")
        lines.append(f"| {r.config} | {r.plant} | {eig} | {recovery} |")
    return lines
