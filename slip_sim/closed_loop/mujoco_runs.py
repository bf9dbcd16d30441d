"""Offline runs of the unchanged control stack on the biped in MuJoCo (docs/sim2sim.md): the truth
interface (the layers read MuJoCo's state, as ``run_layered`` reads the project's plant) and the hardware
interface (MuJoCo's own sensors -> the estimator -> the layers -> the efforts, through the runtime's
:class:`slip_control.runtime.hardware.SystemInterface`, as the lockstep hardware run over ROS does).
Composed here, above both the plant (``slip_sim.plants.mujoco``) and control."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from slip_control.estimation import BipedEstimator, BipedEstimatorParameters
from slip_control.laws.biped import LayeredController
from slip_sim.closed_loop.offline import HeldEfforts, SensedRun, dispatch, dispatch_estimated, start_layers
from slip_sim.models.biped import Biped
from slip_sim.models.common import Vector
from slip_sim.plants.mujoco.params import MujocoParameters
from slip_sim.plants.mujoco.plant import MujocoBipedPlant
from slip_sim.runtime.sensors import BipedSensorParameters, BipedSensors
from slip_sim.runtime.ticks import RunResult, run_ticks
from slip_sim.shared.signals import BipedReadings


class MujocoHardwareInterface(HeldEfforts):
    """The MuJoCo plant behind :class:`slip_control.runtime.hardware.SystemInterface` (the hardware
    interface: ``read()`` is the tick's readings of MuJoCo's sensors)."""

    plant: MujocoBipedPlant

    def __init__(self, plant: MujocoBipedPlant) -> None:
        super().__init__(plant)

    def read(self) -> BipedReadings:
        return self.plant.readings()


def run_mujoco_truth(biped: Biped, controller: LayeredController, section: Vector, period: float, strides: int,
                     params: MujocoParameters, perturbations: Mapping[int, tuple[float, ...]] | None = None,
                     ) -> tuple[RunResult, MujocoBipedPlant]:
    """``run_layered`` on MuJoCo: the layers read MuJoCo's true state and answer its events."""
    plant = MujocoBipedPlant(biped, section, period, params)
    start_layers(controller, plant, np.asarray(section, dtype=float)[7:])  # type: ignore[arg-type]
    result = run_ticks(plant, controller.torques, strides, perturbations, lambda event: dispatch(controller, event))
    return result, plant


class ModelledSensorsInterface(MujocoHardwareInterface):
    """The MuJoCo plant read through the project's sensor models (noise, bias, quantisation, latency:
    ``slip_sim.runtime.sensors``) on MuJoCo's state and legs, instead of MuJoCo's own (ideal) sensors."""

    def __init__(self, plant: MujocoBipedPlant, sensors: BipedSensorParameters) -> None:
        super().__init__(plant)
        self.suite = BipedSensors(sensors, plant.period, plant.biped.params.gravity)

    def read(self) -> BipedReadings:
        return self.suite.read(self.plant.tick, self.plant.state, *self.plant.leg_readings(), self.plant.applied)


def run_mujoco_sensed(biped: Biped, controller: LayeredController, section: Vector, period: float, strides: int,
                      params: MujocoParameters, estimator: BipedEstimatorParameters,
                      perturbations: Mapping[int, tuple[float, ...]] | None = None,
                      sensors: BipedSensorParameters | None = None) -> tuple[SensedRun, MujocoBipedPlant]:
    """``run_sensed`` on MuJoCo: every tick the runtime reads MuJoCo's sensors through the hardware
    interface, the estimator updates, its events go to the upper layers and its observation to the
    real-time law, whose efforts are written and held over the tick. The result's events are MuJoCo's
    truth; ``estimated_events`` the estimator's. ``sensors``: read through the project's sensor models with
    these parameters (:class:`ModelledSensorsInterface`) instead of MuJoCo's own."""
    plant = MujocoBipedPlant(biped, section, period, params)
    hardware = (MujocoHardwareInterface(plant) if sensors is None else ModelledSensorsInterface(plant, sensors))
    controller.set_memory([float(v) for v in np.asarray(section, dtype=float)[7:]])
    state_estimator = BipedEstimator(estimator, biped.params, period)
    run = SensedRun(RunResult())
    pending: dict[int, Any] = dict(perturbations or {})
    if 0 in pending:
        plant.perturb(*pending.pop(0))
    while plant.stride_index < strides and not plant.fallen:
        obs, events = state_estimator.update(hardware.read(), plant.tick)
        for event in events:
            dispatch_estimated(controller, event)
        run.estimated_events += events
        hardware.write(controller.torques(obs))
        for plant_event in hardware.step():
            run.result.events.append(plant_event)
            if plant_event.kind == "stride" and plant_event.stride_index + 1 in pending:
                plant.perturb(*pending.pop(plant_event.stride_index + 1))
        run.result.ticks += 1
    run.result.fallen = plant.fallen
    return run, plant
