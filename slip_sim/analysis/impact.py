"""The touchdown's feasibility on a real ground (docs/conventions.md): the model's plastic impact stops the
foot in both directions at once; a one-sided ground with Coulomb friction can only push (normal impulse
>= 0) and only within its friction cone (|tangential| <= mu normal)."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

#: the friction coefficient compared with when none is given (the ``mujoco`` section's default)
DEFAULT_FRICTION = 1.0


@dataclass(frozen=True)
class ImpactFeasibility:
    """One touchdown's impulse on the foot (flat ground: y is the normal) against a friction coefficient."""

    leg: str
    impulse_x: float  # N s, the ground's on the foot, + forward
    impulse_y: float  # N s, + up: the normal impulse
    friction: float  # mu compared with

    @property
    def ground_must_pull(self) -> bool:
        """The normal impulse is negative: only a ground that pulls the foot down stops it."""
        return self.impulse_y < 0.0

    @property
    def friction_needed(self) -> float:
        """|tangential| / normal: the smallest mu that holds the foot (inf when the normal is not > 0)."""
        return abs(self.impulse_x) / self.impulse_y if self.impulse_y > 0.0 else math.inf

    @property
    def feasible(self) -> bool:
        """A one-sided ground with friction ``friction`` can deliver this impulse."""
        return not self.ground_must_pull and self.friction_needed <= self.friction

    def verdict(self) -> str:
        if self.ground_must_pull:
            return "the ground must pull (normal impulse < 0)"
        if self.friction_needed > self.friction:
            return f"needs friction {self.friction_needed:.3g} > mu {self.friction:g}"
        return f"feasible (needs friction {self.friction_needed:.3g} <= mu {self.friction:g})"

    def report(self) -> dict[str, Any]:
        return {"leg": self.leg, "impulse_x": self.impulse_x, "impulse_y": self.impulse_y,
                "friction": self.friction, "friction_needed": self.friction_needed,
                "ground_must_pull": self.ground_must_pull, "feasible": self.feasible}


def touchdown_impacts(events: Iterable[Any], friction: float = DEFAULT_FRICTION) -> list[ImpactFeasibility]:
    """The feasibility of every touchdown among ``events`` (GaitEvent or PlantEvent) that carries an impulse
    (the section's own touchdown, at time 0 of a stride map, is the previous stride's and carries none)."""
    out = []
    for event in events:
        impulse = getattr(event, "impulse", None)
        if event.kind == "touchdown" and impulse is not None and impulse != (0.0, 0.0):
            out.append(ImpactFeasibility(event.leg, float(impulse[0]), float(impulse[1]), friction))
    return out
