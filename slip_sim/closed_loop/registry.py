"""One spec per model: what each model has (parameter types, units, simulator, one-leg laws), and the
user-facing names and units of its section state. Every layer looks a model up here by its config name
(``MODEL_SPECS[config.model]``) instead of comparing model names."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from slip_control.estimation import BipedEstimatorParameters
from slip_control.laws.actuated_slip import ConstantStanceTorque
from slip_control.laws.biped import BipedControlParameters
from slip_control.laws.one_leg import (
    ActuatedSlipRealTimeLaw,
    ExproprioceptiveLegReset,
    OneLegRealTimeLaw,
    SafeLaw,
    TrunkSlipRealTimeLaw,
)
from slip_control.laws.trunk_slip import TrunkSlipControlParameters
from slip_sim.models.actuated_slip import ActuatedSlip, ActuatedSlipParameters
from slip_sim.models.biped import Biped, BipedParameters
from slip_sim.models.common import StrideResult, Trajectory, Vector
from slip_sim.models.hybrid import IntegratorSettings
from slip_sim.models.trunk_slip import TrunkSlip, TrunkSlipParameters
from slip_sim.plants.mujoco.params import MujocoParameters
from slip_sim.runtime.sensors import BipedSensorParameters
from slip_sim.shared.errors import ConfigError
from slip_sim.shared.signals import BipedReferences


class Simulator(Protocol):
    """What every model's stride map offers the analysis tools."""

    section_names: tuple[str, ...]
    section_in_degrees: tuple[bool, ...]

    def stride(self, section: Vector, trajectory: Trajectory | None = None) -> StrideResult: ...


class LoadedConfig(Protocol):
    """What :func:`build` needs of a loaded configuration (:class:`slip_sim.config.ModelConfig`)."""

    model: str
    physical: Any
    control: Any
    integrator: IntegratorSettings

    @property
    def guess(self) -> Mapping[str, float]:
        """The initial section state, in user units."""
        ...


@dataclass(frozen=True)
class ModelSpec:
    """What one model has. ``name`` is the config file's ``model`` key."""

    name: str
    title: str  # how the docs and tables name it
    default_config: str  # the shipped configuration loaded for the bare model name (in config/)
    physical: type  # the physical-parameter dataclass (the config's ``physical`` section)
    control: Any  # the control-parameter dataclass (``control``, with ``from_section``), None: no control section
    dimensionless: bool  # True: m = g = l0 = 1, time in sqrt(l0/g) (actuated-SLIP); False: SI
    legs: int  # 1 (one-leg models: one-leg runtime) or 2 (the biped)
    has_trunk: bool  # a trunk angle in the state (Trunk-SLIP, biped)
    leg_length: Callable[[Any], float]  # l0 of the physical parameters (1 in actuated-SLIP's units)
    simulator: Callable[[Any, Any, IntegratorSettings], Any]  # (physical, control, settings) -> stride map
    real_time_law: Callable[[Any, Any], OneLegRealTimeLaw] | None = None  # one-leg runtime: (physical, control)
    safe_law: Callable[[Any, Any], SafeLaw] | None = None  # one-leg runtime: the simulator's safe policy
    #: the ``sensors`` and ``estimator`` sections' dataclasses (the run from sensors), None: truth only
    sensors: type | None = None
    estimator: type | None = None
    #: the ``mujoco`` section's dataclass (the model in MuJoCo, docs/sim2sim.md), None: no MuJoCo plant
    mujoco: Any = None

    @property
    def time_unit(self) -> str:
        """The unit of time in tables: ``s``, or ``dimensionless``."""
        return "dimensionless" if self.dimensionless else "s"


MODEL_SPECS: dict[str, ModelSpec] = {
    spec.name: spec
    for spec in (
        ModelSpec(
            "actuated-slip", "actuated-SLIP", "actuated_slip.yaml", ActuatedSlipParameters, None,
            dimensionless=True, legs=1, has_trunk=False, leg_length=lambda physical: 1.0,
            simulator=lambda physical, control, settings: ActuatedSlip(
                physical, ConstantStanceTorque(physical.hip_torque), settings),
            real_time_law=lambda physical, control: ActuatedSlipRealTimeLaw(
                ConstantStanceTorque(physical.hip_torque), physical.landing_angle),
            safe_law=lambda physical, control: SafeLaw(ExproprioceptiveLegReset(physical.landing_angle)),
        ),
        ModelSpec(
            "trunk-slip", "Trunk-SLIP", "trunk_slip_case_d.yaml", TrunkSlipParameters, TrunkSlipControlParameters,
            dimensionless=False, legs=1, has_trunk=True, leg_length=lambda physical: physical.leg_length,
            simulator=lambda physical, control, settings: TrunkSlip(physical, control.controller(), settings),
            real_time_law=lambda physical, control: TrunkSlipRealTimeLaw(control.controller()),
            safe_law=lambda physical, control: SafeLaw(control.controller().flight),
        ),
        ModelSpec(
            "biped", "biped", "biped.yaml", BipedParameters, BipedControlParameters,
            dimensionless=False, legs=2, has_trunk=True, leg_length=lambda physical: physical.leg_length,
            simulator=lambda physical, control, settings: Biped(physical, control.controller(), settings),
            sensors=BipedSensorParameters, estimator=BipedEstimatorParameters, mujoco=MujocoParameters,
        ),
    )
}
ONE_LEG_MODELS = tuple(name for name, spec in MODEL_SPECS.items() if spec.legs == 1)


def spec_of(model: str) -> ModelSpec:
    """The spec of a model name (a :class:`ConfigError` naming the known models otherwise)."""
    try:
        return MODEL_SPECS[model]
    except KeyError:
        raise ConfigError(f"unknown model {model!r}; choose one of: {', '.join(MODEL_SPECS)}") from None


def build(config: LoadedConfig, settings: IntegratorSettings | None = None) -> Any:
    """The stride-map simulator of a loaded configuration."""
    return spec_of(config.model).simulator(config.physical, config.control, settings or config.integrator)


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


def real_time_law(model: str, physical: Any, control: Any) -> OneLegRealTimeLaw:
    """The one-leg runtime's configured real-time law of a one-leg model (physical, control sections)."""
    factory = spec_of(model).real_time_law
    if factory is None:
        raise ConfigError(f"no one-leg real-time law for model {model!r} ({', '.join(ONE_LEG_MODELS)})")
    return factory(physical, control)


def initial_references(config: LoadedConfig) -> BipedReferences:
    """The references (alpha_r, phi_des, v_des) a biped configuration's run starts with: its layered
    controller's at the configured initial section (its memory: the landing angle, the speed integral)."""
    biped = build(config)
    controller = config.control.controller()
    controller.set_memory([float(v) for v in to_internal(biped, config.guess)[7:]])
    r = controller.references
    return BipedReferences(r.trunk_reference, r.landing_angle, r.desired_speed)


def safe_law(model: str, physical: Any, control: Any) -> SafeLaw:
    """The one-leg simulator's safe policy of a one-leg model."""
    factory = spec_of(model).safe_law
    if factory is None:
        raise ConfigError(f"no one-leg safe policy for model {model!r} ({', '.join(ONE_LEG_MODELS)})")
    return factory(physical, control)
