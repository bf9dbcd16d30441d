"""Model name -> simulator, and the user-facing names and units of each model's section state."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Protocol

import numpy as np

from slip_sim.config import ConfigError, ModelConfig
from slip_sim.models.common import StrideResult, Trajectory, Vector


class Simulator(Protocol):
    """What every model's stride map offers the analysis tools."""

    section_names: tuple[str, ...]
    section_in_degrees: tuple[bool, ...]

    def stride(self, section: Vector, trajectory: Trajectory | None = None) -> StrideResult: ...


def build(config: ModelConfig, settings: Any = None) -> Any:
    """The stride-map simulator of a loaded configuration."""
    settings = settings or config.integrator
    if config.model == "actuated-slip":
        from slip_control.laws.actuated_slip import ConstantStanceTorque
        from slip_sim.models.actuated_slip import ActuatedSlip

        return ActuatedSlip(config.physical, ConstantStanceTorque(config.physical.hip_torque), settings)
    if config.model == "trunk-slip":
        from slip_sim.models.trunk_slip import TrunkSlip

        return TrunkSlip(config.physical, config.control.controller(), settings)
    from slip_sim.models.biped import Biped

    return Biped(config.physical, config.control.controller(), settings)


def to_internal(sim: Simulator, values: Mapping[str, float]) -> Vector:
    """Named section components in user units -> the internal section vector (missing = error)."""
    missing = [name for name in sim.section_names if name not in values]
    unknown = [name for name in values if name not in sim.section_names]
    if unknown:
        raise ConfigError(f"unknown section component(s) {', '.join(unknown)}; allowed: {', '.join(sim.section_names)}")
    if missing:
        raise ConfigError(f"the guess lacks {', '.join(missing)} (give them with --guess NAME=VALUE)")
    return np.array(
        [
            math.radians(values[name]) if deg else float(values[name])
            for name, deg in zip(sim.section_names, sim.section_in_degrees, strict=True)
        ]
    )


def to_user(sim: Simulator, section: Vector) -> dict[str, float]:
    """The internal section vector -> named components in user units."""
    return {
        name: (math.degrees(float(value)) if deg else float(value))
        for name, deg, value in zip(sim.section_names, sim.section_in_degrees, section, strict=True)
    }
