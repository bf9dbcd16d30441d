"""Offline multi-stride runs of the closed loop (a tick plant and the control laws): exactly what the
lockstep ROS system does, without ROS (the reference for the ROS-vs-offline exactness test). Composed
here, above both plant (``slip_sim.runtime``) and control (``slip_control``)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from slip_control.estimation import BipedEstimator, BipedEstimatorParameters, EstimatedEvent
from slip_control.laws.biped import LayeredController, RealTimeLaw
from slip_control.laws.bumpless import ActivationRamp
from slip_control.laws.one_leg import OneLegRealTimeLaw
from slip_control.runtime.safety import CAUSE_WATCHDOG, HipDamper, SafetyEvent, SafetySupervisor
from slip_sim.models.biped import Biped
from slip_sim.models.common import Vector
from slip_sim.models.terrain import Terrain
from slip_sim.runtime.biped_plant import BipedPlant, PlantEvent
from slip_sim.runtime.one_leg_plant import OneLegModel, OneLegPlant
from slip_sim.runtime.sensors import BipedSensorParameters, BipedSensors, quantised
from slip_sim.runtime.ticks import RunResult, run_ticks
from slip_sim.shared.signals import BipedObservation


def start_layers(controller: LayeredController, plant: BipedPlant, memory: Vector) -> None:
    """Put the controller in the state it has at a section (as the stride map does)."""
    controller.set_memory([float(v) for v in memory])
    controller.on_touchdown("left", float(plant.y[5]))


def dispatch(controller: LayeredController, event: PlantEvent) -> None:
    """The event-to-event and stride-to-stride layers' reaction to one plant event."""
    if event.kind == "stride":
        controller.on_stride(event.mean_speed)
    elif event.kind == "touchdown":
        controller.on_touchdown(event.leg, float(event.state[5]))
    elif event.kind == "liftoff":
        controller.on_liftoff(event.leg, float(event.state[5]))


@dataclass(frozen=True)
class LawChange:
    """A real-time law switched in at a tick (what a swap on ``/slip/switch_controller`` does)."""

    law: RealTimeLaw
    ramp_ticks: int = 0  # the incoming node's ``activation_ramp_ticks`` (slip_control.laws.bumpless)


class SwitchedRealTime:
    """The real-time layer of a run whose law changes at given ticks: ``changes[k]`` commands tick ``k``
    on (the ramp starting from the torque applied over tick ``k - 1``), as the lockstep simulator does
    when a switch lands between ticks ``k - 1`` and ``k``. ``switch_ticks`` lists the ticks it switched at;
    ``record`` (if given) gets every tick's command."""

    def __init__(self, controller: LayeredController, plant: BipedPlant, changes: Mapping[int, LawChange],
                 record: list[tuple[float, ...]] | None = None) -> None:
        self.controller = controller
        self.plant = plant
        self.changes = dict(changes)
        self.ramp = ActivationRamp(0)
        self.applied: tuple[float, ...] = (0.0, 0.0)
        self.switch_ticks: list[int] = []
        self.record = record

    def __call__(self, obs: BipedObservation) -> tuple[float, ...]:
        change = self.changes.pop(self.plant.tick, None)
        if change is not None:
            self.controller.real_time = change.law
            self.ramp = ActivationRamp(change.ramp_ticks)
            self.ramp.restart()
            self.switch_ticks.append(self.plant.tick)
        self.applied = self.ramp.apply(self.applied, self.controller.torques(obs))
        if self.record is not None:
            self.record.append(self.applied)
        return self.applied


def run_layered(
    biped: Biped,
    controller: LayeredController,
    section: Vector,
    period: float,
    strides: int,
    perturbations: Mapping[int, tuple[float, ...]] | None = None,
    law_changes: Mapping[int, LawChange] | None = None,
    record: list[tuple[float, ...]] | None = None,
    terrain: Terrain | None = None,
    until: Callable[[PlantEvent], bool] | None = None,
) -> RunResult:
    """Run ``strides`` strides in sampled mode (hold per ``period``) from ``section`` on ``terrain``
    (default flat).

    ``perturbations[n] = (d_speed, d_trunk_angle, d_trunk_rate[, d_ground])`` is applied at the section
    that ends stride ``n`` (0-based). ``law_changes[k]``: the real-time law from tick ``k`` on
    (:class:`SwitchedRealTime`); ``controller.real_time`` is replaced. ``record``: gets every tick's command.
    ``until``: ends the run early (:func:`slip_sim.runtime.ticks.run_ticks`)."""
    plant = BipedPlant(biped, section, period, terrain)
    start_layers(controller, plant, np.asarray(section, dtype=float)[7:])
    command = (SwitchedRealTime(controller, plant, law_changes or {}, record)
               if law_changes or record is not None else controller.torques)
    return run_ticks(plant, command, strides, perturbations, lambda event: dispatch(controller, event), until)


def dispatch_estimated(controller: LayeredController, event: EstimatedEvent) -> None:
    """The upper layers' reaction to an event the estimator detected (its estimated speeds)."""
    if event.kind == "stride":
        controller.on_stride(event.mean_speed)
    elif event.kind == "touchdown":
        controller.on_touchdown(event.leg, event.x_dot)
    elif event.kind == "liftoff":
        controller.on_liftoff(event.leg, event.x_dot)


@dataclass
class SensedRun:
    """A run from sensors: the plant's events (truth), and per tick the estimator's observation next to
    the truth's (``observations``: (tick, estimated, true)) when recorded."""

    result: RunResult
    estimated_events: list[EstimatedEvent] = field(default_factory=list)
    observations: list[tuple[int, BipedObservation, BipedObservation]] = field(default_factory=list)


def run_sensed(
    biped: Biped,
    controller: LayeredController,
    section: Vector,
    period: float,
    strides: int,
    sensors: BipedSensorParameters,
    estimator: BipedEstimatorParameters,
    perturbations: Mapping[int, tuple[float, float, float]] | None = None,
    keep_observations: bool = False,
    sub_tick: bool = True,
    until: Callable[[PlantEvent], bool] | None = None,
) -> SensedRun:
    """:func:`run_layered` with the layers fed by the estimator from the sensor models instead of the
    truth: every tick the sensors read the plant, the estimator updates, its events go to the upper
    layers and its observation to the real-time law. ``sub_tick``: the estimator's sub-tick event timing
    (False: events at the tick they are detected, :class:`slip_control.estimation.BipedEstimator`).
    ``until``: ends the run early at a plant (truth) event (:func:`slip_sim.runtime.ticks.run_ticks`)."""
    plant = BipedPlant(biped, section, period)
    controller.set_memory([float(v) for v in np.asarray(section, dtype=float)[7:]])  # the estimator reports the
    suite = BipedSensors(sensors, period, biped.params.gravity)  # touchdown the run starts at (its first update)
    state_estimator = BipedEstimator(estimator, biped.params, period, sub_tick=sub_tick)
    run = SensedRun(RunResult())
    applied = [(0.0, 0.0)]  # the hip torques over the last tick (what the drives report)

    def command(truth: BipedObservation) -> tuple[float, float]:
        lengths, rates, forces = plant.leg_readings()
        readings = suite.read(plant.tick, plant.y, lengths, rates, forces, applied[0])
        obs, events = state_estimator.update(readings, plant.tick)
        for event in events:
            dispatch_estimated(controller, event)
        run.estimated_events += events
        if keep_observations:
            run.observations.append((plant.tick, obs, truth))
        applied[0] = controller.torques(obs)
        return applied[0]

    run.result = run_ticks(plant, command, strides, perturbations, until=until)
    return run


def run_sensed_trunk_slip(plant: Any, law: Any, strides: int, sensors: BipedSensorParameters) -> RunResult:
    """A Trunk-SLIP run (``plant``: a ``one_leg_plant.OneLegPlant``) whose real-time ``law`` sees the trunk
    through an IMU and the leg through the hip encoder, as a robot would.

    Of ``sensors`` the IMU keys (``imu_pitch_*``, ``gyro_*``) and the hip encoder's
    (``encoder_counts``, ``encoder_noise_deg``, ``encoder_rate_noise_deg_s``) apply, and ``seed``;
    contact is the plant's. The estimate: trunk angle and rate from the IMU; the leg's angle from the
    ground ``theta = alpha_imu - phi_encoder + 90 deg`` (phi, the trunk relative to the leg, is the hip
    joint). So a proprioceptive stance law (on phi) does not see an IMU bias, an exproprioceptive one (on
    alpha) does. The landing angle the law commands (from the ground) is placed by the hip joint, relative
    to the trunk it believes in: ``beta_applied = beta + (alpha - alpha_imu)``."""
    rng = np.random.default_rng(int(sensors.seed))
    gyro_bias = [sensors.gyro_bias]

    def command(truth: Any) -> tuple[float, float]:
        noise = sensors.pitch_noise * rng.standard_normal(), sensors.gyro_noise * rng.standard_normal()
        enc = sensors.encoder_noise * rng.standard_normal(), sensors.encoder_rate_noise * rng.standard_normal()
        gyro_bias[0] += sensors.gyro_bias_walk * math.sqrt(plant.period) * rng.standard_normal()
        alpha = truth.trunk_angle + sensors.pitch_bias + noise[0]
        alpha_dot = truth.trunk_rate + gyro_bias[0] + noise[1]
        observation = truth
        if truth.in_stance:
            hip = quantised(truth.trunk_angle - truth.leg_angle + 0.5 * math.pi, sensors.encoder_counts) + enc[0]
            hip_rate = truth.trunk_rate - truth.leg_rate + enc[1]
            observation = dataclasses.replace(truth, trunk_angle=alpha, trunk_rate=alpha_dot,
                                              leg_angle=alpha - hip + 0.5 * math.pi, leg_rate=alpha_dot - hip_rate)
        else:
            observation = dataclasses.replace(truth, trunk_angle=alpha, trunk_rate=alpha_dot)
        torque, beta = law.command(observation)
        return torque, beta + (truth.trunk_angle - alpha)

    return run_ticks(plant, command, strides)


def run_slip(
    model: OneLegModel,
    law: OneLegRealTimeLaw,
    section: Sequence[float] | Vector,
    period: float,
    strides: int,
    perturbations: Mapping[int, tuple[float, ...]] | None = None,
    terrain: Terrain | None = None,
) -> RunResult:
    """Run ``strides`` strides of the tick plant from ``section`` with ``law`` evaluated once per
    ``period`` (what the lockstep ROS system does; the reference of its exactness test). Stops early
    at a fall.

    ``perturbations[n] = (d_speed, d_trunk_angle, d_trunk_rate[, d_ground])`` is applied at the section
    that ends stride ``n`` (0-based); the ground is ``terrain`` (default flat)."""
    return run_ticks(OneLegPlant(model, section, period, terrain=terrain), law.command, strides, perturbations)


class HeldEfforts:
    """The ``write()`` and ``step()`` of :class:`slip_control.runtime.hardware.SystemInterface` for an
    in-process tick plant (anything with ``step(efforts) -> events``): the written efforts are held over the
    stepped tick. Its subclasses say what ``read()`` gives."""

    def __init__(self, plant: Any) -> None:
        self.plant = plant
        self.efforts: tuple[float, float] = (0.0, 0.0)

    def write(self, efforts: Sequence[float]) -> None:
        self.efforts = (float(efforts[0]), float(efforts[1]))

    def step(self) -> list[PlantEvent]:
        events: list[PlantEvent] = self.plant.step(self.efforts)
        return events


class TickPlantInterface(HeldEfforts):
    """The in-process tick plant behind :class:`slip_control.runtime.hardware.SystemInterface` (the truth
    interface: ``read()`` is the observation the state message carries)."""

    plant: BipedPlant

    def __init__(self, plant: BipedPlant) -> None:
        super().__init__(plant)

    def read(self) -> BipedObservation:
        return self.plant.observation()


@dataclass
class SupervisedRun:
    """A run under the control runtime's supervision: the plant's events, the safety events, every
    tick's observation and efforts."""

    result: RunResult
    safety: list[SafetyEvent] = field(default_factory=list)
    observations: list[BipedObservation] = field(default_factory=list)
    efforts: list[tuple[float, float]] = field(default_factory=list)


def run_supervised(
    biped: Biped,
    controller: LayeredController,
    section: Vector,
    period: float,
    strides: int,
    silent_ticks: Callable[[int], bool] = lambda tick: False,
    safe_hip_damping: float = 5.0,
) -> SupervisedRun:
    """:func:`run_layered` driven the way the control runtime drives any plant (read, decide, write,
    step, through :class:`TickPlantInterface`): each tick the real-time layer's command, or, on the ticks
    where ``silent_ticks(tick)`` (the layer is inactive or its command missing), the safe policy's
    (:class:`HipDamper`, ``safe_hip_damping``) on the tick's observation, with a :class:`SafetyEvent` where
    it takes over and where it ends. The upper layers answer every event, as in lockstep. With no silent
    tick it is :func:`run_layered` bit for bit."""
    plant = BipedPlant(biped, section, period)
    hardware = TickPlantInterface(plant)
    run = SupervisedRun(RunResult())
    policy = HipDamper(safe_hip_damping)
    supervisor: SafetySupervisor[tuple[float, float]] = SafetySupervisor(policy.command, run.safety.append)
    start_layers(controller, plant, np.asarray(section, dtype=float)[7:])
    while plant.stride_index < strides and not plant.fallen:
        obs = hardware.read()
        run.observations.append(obs)
        stamp = round(plant.tick * period * 1e9)  # ns, as the tick's messages are stamped
        if silent_ticks(plant.tick):
            efforts = supervisor.safe(stamp, obs, CAUSE_WATCHDOG)
        else:
            efforts = supervisor.commanded(stamp, controller.torques(obs))
        hardware.write(efforts)
        run.efforts.append(hardware.efforts)
        for event in hardware.step():
            run.result.events.append(event)
            dispatch(controller, event)
        run.result.ticks += 1
    run.result.fallen = plant.fallen
    return run
