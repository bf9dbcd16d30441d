"""Trunk-SLIP hip-torque feedback laws, thesis chapter 4 (eqs 4.9-4.17), SI units, radians.

A law has two parts:

* a *stance* part, the hip torque ``tau_n`` from trunk/leg feedback (4.14, 4.15 or 4.17);
* a *flight* part, the leg reset: the massless leg is placed at a landing angle ``beta`` measured
  from the ground (exproprioceptive, 4.11-4.12: ``beta = beta_r``) or at a fixed angle to the trunk
  (proprioceptive: ``beta = theta_r + alpha - 90 deg``; eqs 4.9-4.10 as printed are wrong, see
  docs/conventions.md).

``tau_n > 0`` pushes the body forward and acts as ``-tau_n`` on the trunk (eq 4.7), so the PD laws
with positive gains are restoring.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar, Protocol

from slip_sim.shared.params import ParameterError, Validated, from_mapping, param
from slip_sim.shared.signals import StanceObservation

FEEDBACK_CASES = ("a", "b", "c", "d", "combined")


# ------------------------------------------------------------------------------------------------
# the equations, as scalar functions (the fast engine compiles them)
# ------------------------------------------------------------------------------------------------


def proprioceptive_torque(kp: float, kd: float, stance_reference: float, phi: float, phi_dot: float) -> float:
    """Eq 4.14: tau = K_p (phi - phi_r) + K_d phi_dot."""
    return kp * (phi - stance_reference) + kd * phi_dot


def exproprioceptive_torque(kp: float, kd: float, trunk_reference: float, alpha: float, alpha_dot: float) -> float:
    """Eq 4.15: tau = K_p (alpha - alpha_r) + K_d alpha_dot."""
    return kp * (alpha - trunk_reference) + kd * alpha_dot


def combined_torque(
    kp_ext: float, kd_ext: float, kp_pro: float, kd_pro: float, trunk_reference: float, alpha: float,
    alpha_dot: float, phi: float, phi_dot: float,
) -> float:
    """Eq 4.17: tau = K_p^ext (alpha - alpha_r) + K_d^ext alpha_dot + K_p^pro phi + K_d^pro phi_dot."""
    return kp_ext * (alpha - trunk_reference) + kd_ext * alpha_dot + kp_pro * phi + kd_pro * phi_dot


def proprioceptive_landing_angle(leg_reference: float, trunk_angle: float) -> float:
    """beta = theta_r + alpha - 90 deg (corrected 4.9-4.10)."""
    return leg_reference + trunk_angle - 0.5 * math.pi


class StanceLaw(Protocol):
    def stance_torque(self, obs: StanceObservation) -> float: ...


class LegReset(Protocol):
    def landing_angle(self, trunk_angle: float) -> float: ...


# The three stance laws (eqs 4.14, 4.15, 4.17) are alike in shape: frozen gains and one stance_torque
# each, calling its own scalar law above (what the fast kernels compile).
@dataclass(frozen=True)
class ProprioceptiveStancePD:
    """Eq 4.14: tau = K_p (phi - phi_r) + K_d phi_dot."""

    kp: float  # K_p, N m/rad
    kd: float  # K_d, N m s/rad
    stance_reference: float  # phi_r, rad

    def stance_torque(self, obs: StanceObservation) -> float:
        return proprioceptive_torque(self.kp, self.kd, self.stance_reference, obs.stance_angle, obs.stance_rate)


@dataclass(frozen=True)
class ExproprioceptiveStancePD:
    """Eq 4.15: tau = K_p (alpha - alpha_r) + K_d alpha_dot."""

    kp: float  # K_p, N m/rad
    kd: float  # K_d, N m s/rad
    trunk_reference: float  # alpha_r, rad

    def stance_torque(self, obs: StanceObservation) -> float:
        return exproprioceptive_torque(self.kp, self.kd, self.trunk_reference, obs.trunk_angle, obs.trunk_rate)


@dataclass(frozen=True)
class CombinedStancePD:
    """Eq 4.17: tau = K_p^ext (alpha - alpha_r) + K_d^ext alpha_dot + K_p^pro phi + K_d^pro phi_dot."""

    kp_ext: float
    kd_ext: float
    kp_pro: float
    kd_pro: float
    trunk_reference: float  # alpha_r, rad

    def stance_torque(self, obs: StanceObservation) -> float:
        return combined_torque(
            self.kp_ext, self.kd_ext, self.kp_pro, self.kd_pro, self.trunk_reference, obs.trunk_angle,
            obs.trunk_rate, obs.stance_angle, obs.stance_rate,
        )


@dataclass(frozen=True)
class ProprioceptiveLegReset:
    """Leg held at theta_r to the trunk: beta = theta_r + alpha - 90 deg (corrected 4.9-4.10)."""

    leg_reference: float  # theta_r, rad

    def landing_angle(self, trunk_angle: float) -> float:
        return proprioceptive_landing_angle(self.leg_reference, trunk_angle)


@dataclass(frozen=True)
class ExproprioceptiveLegReset:
    """Leg held at beta_r to the ground (4.11-4.12)."""

    landing_angle_reference: float  # beta_r, rad

    def landing_angle(self, trunk_angle: float) -> float:
        return self.landing_angle_reference


@dataclass(frozen=True)
class TrunkSlipController:
    """A stance law plus a flight leg reset: one of the thesis's feedback cases."""

    case: str
    stance: StanceLaw
    flight: LegReset

    def stance_torque(self, obs: StanceObservation) -> float:
        return self.stance.stance_torque(obs)

    def landing_angle(self, trunk_angle: float) -> float:
        return self.flight.landing_angle(trunk_angle)


@dataclass(frozen=True)
class TrunkSlipControlParameters(Validated):
    """Gains and references of every case (Table 4.2, eq 4.17); a case uses the ones it needs."""

    TEXT_KEYS: ClassVar[tuple[str, ...]] = ("feedback_case",)

    feedback_case: str = "d"

    kp: float = param("kp", 300.0, unit="N m/rad", low=-1e5, high=1e5, doc="K_p of 4.14/4.15")
    kd: float = param("kd", 5.0, unit="N m s/rad", low=-1e4, high=1e4, doc="K_d of 4.14/4.15")
    stance_reference: float = param(
        "stance_reference_deg", math.radians(2.92), unit="deg", low=-180, high=180, degrees=True,
        doc="phi_r, proprioceptive trunk reference (4.14)",
    )
    trunk_reference: float = param(
        "trunk_reference_deg", math.radians(5.0), unit="deg", low=-90, high=90, degrees=True,
        doc="alpha_r, exproprioceptive trunk reference (4.15, 4.17)",
    )
    leg_reference: float = param(
        "leg_reference_deg", math.radians(143.0), unit="deg", low=90, high=270, degrees=True,
        doc="theta_r, proprioceptive leg reference (flight, cases a/b)",
    )
    landing_angle: float = param(
        "landing_angle_deg", math.radians(67.0), unit="deg", low=0, high=90, degrees=True,
        doc="beta_r, exproprioceptive leg reference (flight, cases c/d/combined)",
    )
    kp_ext: float = param("kp_ext", 180.7, unit="N m/rad", low=-1e5, high=1e5, doc="K_p^ext (4.17)")
    kd_ext: float = param("kd_ext", 18.7, unit="N m s/rad", low=-1e4, high=1e4, doc="K_d^ext (4.17)")
    kp_pro: float = param("kp_pro", 60.0, unit="N m/rad", low=-1e5, high=1e5, doc="K_p^pro (4.17)")
    kd_pro: float = param("kd_pro", -3.007, unit="N m s/rad", low=-1e4, high=1e4, doc="K_d^pro (4.17)")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.feedback_case not in FEEDBACK_CASES:
            raise ParameterError(
                f"feedback_case={self.feedback_case!r} is unknown; allowed: {', '.join(FEEDBACK_CASES)}"
            )

    @classmethod
    def from_section(cls, section: Mapping[str, object], where: str = "") -> TrunkSlipControlParameters:
        values = dict(section)
        case = values.pop("feedback_case", "d")
        gains = from_mapping(cls, values, where)
        return dataclasses.replace(gains, feedback_case=str(case))

    def controller(self) -> TrunkSlipController:
        return make_controller(self.feedback_case, self)


def make_controller(case: str, p: TrunkSlipControlParameters) -> TrunkSlipController:
    """The controller of feedback case ``case`` ("a".."d" or "combined")."""
    stance: StanceLaw
    flight: LegReset
    if case in ("a", "c"):
        stance = ProprioceptiveStancePD(p.kp, p.kd, p.stance_reference)
    elif case in ("b", "d"):
        stance = ExproprioceptiveStancePD(p.kp, p.kd, p.trunk_reference)
    elif case == "combined":
        stance = CombinedStancePD(p.kp_ext, p.kd_ext, p.kp_pro, p.kd_pro, p.trunk_reference)
    else:
        raise ParameterError(f"feedback_case={case!r} is unknown; allowed: {', '.join(FEEDBACK_CASES)}")
    if case in ("a", "b"):
        flight = ProprioceptiveLegReset(p.leg_reference)
    else:
        flight = ExproprioceptiveLegReset(p.landing_angle)
    return TrunkSlipController(case, stance, flight)
