"""The tick loop every offline run shares: a tick plant stepped one control period at a time under a
command function, until a number of strides or a fall. Plant-side: it knows no controller."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from slip_sim.models.common import Vector
from slip_sim.runtime.biped_plant import PlantEvent


@dataclass
class RunResult:
    """Every event of a run; ``sections`` are the Poincare section states after each stride."""

    events: list[PlantEvent] = field(default_factory=list)
    ticks: int = 0
    fallen: str = ""

    @property
    def strides(self) -> list[PlantEvent]:
        return [e for e in self.events if e.kind == "stride"]

    @property
    def sections(self) -> Vector:
        return np.array([e.section for e in self.strides])


class TickPlant(Protocol):
    """What :func:`run_ticks` needs of a tick plant (:class:`BipedPlant`, ``one_leg_plant.OneLegPlant``)."""

    stride_index: int
    fallen: str

    def observation(self) -> Any: ...

    def step(self, command: Any) -> list[PlantEvent]: ...

    def perturb(
        self, d_speed: float = 0.0, d_trunk_angle: float = 0.0, d_trunk_rate: float = 0.0, d_ground: float = 0.0
    ) -> None: ...


def run_ticks(
    plant: TickPlant,
    command: Callable[[Any], Any],
    strides: int,
    perturbations: Mapping[int, tuple[float, ...]] | None = None,
    on_event: Callable[[PlantEvent], None] | None = None,
    until: Callable[[PlantEvent], bool] | None = None,
) -> RunResult:
    """Step ``plant`` one period at a time with ``command(plant.observation())`` held until ``strides``
    strides are done or it falls; ``on_event`` sees every event (before a perturbation it triggers);
    ``until(event)`` true (asked after ``on_event``) ends the run at the end of that event's tick.

    ``perturbations[n] = (d_speed, d_trunk_angle, d_trunk_rate[, d_ground])`` is applied at the section
    that ends stride ``n`` (0-based)."""
    result = RunResult()
    pending = dict(perturbations or {})
    if 0 in pending:
        plant.perturb(*pending.pop(0))
    done = False
    while plant.stride_index < strides and not plant.fallen and not done:
        events = plant.step(command(plant.observation()))
        result.ticks += 1
        for event in events:
            result.events.append(event)
            if on_event is not None:
                on_event(event)
            if event.kind == "stride" and event.stride_index + 1 in pending:
                plant.perturb(*pending.pop(event.stride_index + 1))
            done = done or (until is not None and until(event))
    result.fallen = plant.fallen
    return result
