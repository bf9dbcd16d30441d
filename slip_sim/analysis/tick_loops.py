"""The basin studies' iteration on the biped's 1 kHz closed loop instead of its stride map.

``loop`` names what carries a sample from one section to the next:

- ``model``: the stride map (the study's ``--engine``; the layers act at the exact events and the real-time
  law's torques are continuous in time);
- ``ticks``: the offline tick loop (:func:`slip_sim.closed_loop.offline.run_layered`): torques held over
  each control period, the layers fed the truth at the events (what the lockstep ROS system runs);
- ``sensed``: the same loop through the sensor models and the state estimator
  (:func:`slip_sim.closed_loop.offline.run_sensed`): the layers see only what a robot would measure.

:class:`TickLoopEngine` offers the :class:`~slip_sim.analysis.engines.Engine` protocol's ``iterate`` (the
basin rule per sample: the first stride whose section is in the neighbourhood, or the fall) on either
tick loop. Sample i's noise is seeded with the sensors' ``seed`` + 1 + i (the unperturbed run that finds
the sensed loop's own orbit with ``seed``), so a verdict is a function of (study, index) alone, however the
samples are split into tasks. The tick loops are the accurate plant stepped in Python (about 0.08 s a
stride from the truth, 0.13 s from sensors, on one core of the 2-core machine): small N only. The box is
centred on the model's fixed point for every loop; the sensed loop returns to its own orbit
(:meth:`TickLoopEngine.steady_orbit`), which biased sensors move away from it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from slip_sim.analysis.engines import IterateResult
from slip_sim.closed_loop.offline import run_layered, run_sensed
from slip_sim.config import ConfigError
from slip_sim.models.common import Vector
from slip_sim.runtime.biped_plant import PlantEvent
from slip_sim.runtime.ticks import RunResult

LOOPS = ("model", "ticks", "sensed")


def loop_label(loop: str, period: float, sensors_source: str = "") -> str:
    """What iterated the samples, as rows and summaries name it."""
    hz = f"{1.0 / period:g} Hz"
    if loop == "ticks":
        return f"tick loop ({hz}, truth)"
    where = f", sensors of {sensors_source}" if sensors_source else ""
    return f"sensed loop ({hz}, sensors and estimator{where})"


def check_loop(loop: str, model: str, has_sensors: bool) -> None:
    """A one-line ConfigError when ``loop`` cannot run on this model or configuration."""
    if loop not in LOOPS:
        raise ConfigError(f"--loop {loop}: choose one of {', '.join(LOOPS)}")
    if loop != "model" and model != "biped":
        raise ConfigError(f"--loop {loop}: the tick loops are the biped's; {model} has only --loop model")
    if loop == "sensed" and not has_sensors:
        raise ConfigError("--loop sensed: the configuration has no 'sensors' section; give --sensors-from FILE "
                          "(e.g. config/biped_sensed.yaml, the nominal sensors)")


class TickLoopEngine:
    """``iterate`` of the basin rule on the biped's tick loop from the truth or from sensors.

    ``config`` is the biped configuration; ``sensors`` and ``estimator`` (``loop == "sensed"``) its sensor
    models and estimator parameters; ``first_index`` the study index of the first sample (its seed)."""

    name = "ticks"
    compiles_first_stride = False

    def __init__(self, config: Any, loop: str, *, sensors: Any = None, estimator: Any = None,
                 first_index: int = 0, period: float | None = None, sensors_source: str = "") -> None:
        from slip_sim.closed_loop import registry

        if loop not in ("ticks", "sensed"):
            raise ValueError(f"TickLoopEngine: loop {loop!r} is not a tick loop")
        self.config = config
        self.loop = loop
        self.sim = registry.build(config)
        self.sensors = sensors
        self.estimator = estimator
        self.first_index = first_index
        self.period = float(config.integrator.control_period) if period is None else period  # the config's tick
        self.label = loop_label(loop, self.period, sensors_source)

    def _run(self, k: int, section: Vector, max_strides: int, center: Vector | None,
             radius: Vector | None) -> tuple[int, int, Vector]:
        """(returned_at, fell_at, final) of one sample (the ``iterate`` conventions)."""
        controller = self.config.control.controller()
        physical = len(self.sim.section_names) - len(controller.memory_names())
        reached: list[int] = []

        def until(event: PlantEvent) -> bool:
            if event.kind != "stride" or center is None or radius is None:
                return False
            x = np.asarray(event.section, dtype=float)
            if np.all(np.abs(x - center[:physical]) < radius[:physical]):
                reached.append(event.stride_index + 1)
                return True
            return False

        result = self._loop_run(controller, section, max_strides, 1 + self.first_index + k, until)
        strides = result.strides
        if result.fallen:
            return -1, len(strides) + 1, np.full(len(section), math.nan)
        last = np.asarray(strides[-1].section, dtype=float) if strides else np.asarray(section, dtype=float)[:physical]
        final = np.concatenate([last, np.asarray(controller.memory(), dtype=float)])
        return (reached[0] if reached else 0), -1, final

    def steady_orbit(self, section: Vector, strides: tuple[int, int]) -> Vector | None:
        """The mean section over ``strides`` (1-based, inclusive) of the unperturbed run from ``section``,
        the layers' memory as at ``section`` (None if it falls first): where this loop settles, which from
        biased sensors is not the model's fixed point."""
        result = self._loop_run(self.config.control.controller(), section, strides[1], 0)
        if result.fallen:
            return None
        physical = result.sections[strides[0] - 1:strides[1]].mean(axis=0)
        return np.concatenate([physical, np.asarray(section, dtype=float)[len(physical):]])

    def _loop_run(self, controller: Any, section: Vector, strides: int, seed_offset: int,
                  until: Callable[[PlantEvent], bool] | None = None) -> RunResult:
        """``strides`` strides of this loop from ``section``: from the truth, or from the sensors with their
        ``seed`` + ``seed_offset``."""
        if self.loop == "ticks":
            return run_layered(self.sim, controller, section, self.period, strides, until=until)
        sensors = dataclasses.replace(self.sensors, seed=float(int(self.sensors.seed) + seed_offset))
        return run_sensed(self.sim, controller, section, self.period, strides, sensors, self.estimator,
                          until=until).result

    def iterate(self, sections: NDArray[np.float64], max_strides: int, center: Vector | None = None,
                radius: Vector | None = None) -> IterateResult:
        sections = np.atleast_2d(np.asarray(sections, dtype=float))
        c = None if center is None else np.asarray(center, dtype=float)
        r = None if radius is None else np.asarray(radius, dtype=float)
        rows = [self._run(k, sections[k], max_strides, c, r) for k in range(sections.shape[0])]
        return IterateResult(np.array([row[0] for row in rows], dtype=np.int64),
                             np.array([row[1] for row in rows], dtype=np.int64),
                             np.array([row[2] for row in rows], dtype=float).reshape(sections.shape))
