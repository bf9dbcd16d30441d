"""The ``mujoco:`` section of a biped configuration: what MuJoCo's biped has and the thesis model does not
(a foot with mass and size, contact softness and friction, a torque limit, the engine's step). Plain data,
no MuJoCo import: the configuration loader validates it without the engine."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import ClassVar

from slip_sim.shared.params import ParameterError, Validated, from_mapping, param

#: ``physical``: the feet touch the ground through MuJoCo's one-sided frictional contact (what a robot
#: meets); ``model``: a foot is pinned by an equality constraint where it first reaches the ground and
#: released when the pin's vertical force turns negative (the thesis's plastic impact, a bilateral pin)
CONTACT_MODES = ("physical", "model")


@dataclass(frozen=True)
class MujocoParameters(Validated):
    """The ``mujoco`` section (SI units). Each default's reason is in docs/sim2sim.md."""

    foot_mass: float = param("foot_mass", 0.2, unit="kg", low=0.0, high=100.0,
                             doc="the shank's moving mass below the spring (MuJoCo bodies need mass > 0)")
    foot_radius: float = param("foot_radius", 0.02, unit="m", low=0.0, high=0.2,
                               doc="sphere foot; its centre is the model's point foot")
    friction: float = param("friction", 1.0, low=0.0, high=10.0, low_inclusive=True,
                            doc="Coulomb coefficient of the foot on the ground (physical contact)")
    contact_time_constant: float = param("contact_time_constant", 0.002, unit="s", low=0.0, high=1.0,
                                         doc="solref[0] of the foot contact and the pin (>= 2 substeps)")
    contact_damping_ratio: float = param("contact_damping_ratio", 1.0, low=0.0, high=100.0,
                                         doc="solref[1] of the foot contact and the pin")
    substep: float = param("substep", 2.5e-4, unit="s", low=0.0, high=0.1,
                           doc="MuJoCo's time step (implicitfast); divides the control period")
    hip_torque_limit: float = param("hip_torque_limit", 1000.0, unit="N m", low=0.0, high=1e6,
                                    doc="each hip motor's torque is clipped to +- this")
    contact: str = "physical"  # one of CONTACT_MODES

    TEXT_KEYS: ClassVar[tuple[str, ...]] = ("contact",)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.contact not in CONTACT_MODES:
            raise ParameterError(f"contact={self.contact!r}; allowed: {', '.join(CONTACT_MODES)}")
        if self.contact_time_constant < 2.0 * self.substep:
            raise ParameterError(f"contact_time_constant={self.contact_time_constant:g}: must be >= 2 substeps "
                                 f"({2.0 * self.substep:g} s; MuJoCo clamps a stiffer one)")

    @classmethod
    def from_section(cls, section: Mapping[str, object], where: str = "") -> MujocoParameters:
        values = dict(section)
        contact = values.pop("contact", "physical")
        prefix = f"{where}: " if where else ""
        if contact not in CONTACT_MODES:
            raise ParameterError(f"{prefix}contact={contact!r}; allowed: {', '.join(CONTACT_MODES)}")
        base = from_mapping(cls, values, where)
        try:
            return replace(base, contact=str(contact))
        except ParameterError as exc:
            raise ParameterError(f"{prefix}{exc}") from None

    def substeps(self, period: float) -> int:
        """How many MuJoCo steps make one control ``period``; ParameterError unless the substep divides it."""
        n = round(period / self.substep)
        if n < 1 or abs(n * self.substep - period) > 1e-9 * period:
            raise ParameterError(f"substep={self.substep:g}: must divide the control period {period:g} s")
        return n
