"""The real-time command of the one-leg models (Trunk-SLIP, actuated-SLIP): a pure function of one
observation, shared by the offline tick-by-tick run and the ROS real-time layer node.

The command is ``(tau, beta)``: the stance hip torque and the landing angle for the coming touchdown
(rad, from the ground ahead of the hip). The plant (:mod:`slip_sim.runtime.one_leg_plant`) applies
``tau`` whenever the leg is in stance during the control period and ignores it in flight (the leg is
massless: a hip torque in flight only places the leg, which ``beta`` describes); ``beta`` sets the
touchdown condition in flight. So the law commands its stance torque in every phase: in flight it is
the stance law evaluated on the current trunk state with the leg held at the landing angle it
commands, which is what takes effect if the foot lands within the period.

* Trunk-SLIP (SI): :class:`TrunkSlipRealTimeLaw` wraps a
  :class:`~slip_control.laws.trunk_slip.TrunkSlipController` (stance PD law + leg reset).
* actuated-SLIP (dimensionless): :class:`ActuatedSlipRealTimeLaw` wraps
  :class:`~slip_control.laws.actuated_slip.ConstantStanceTorque`; the landing angle is the model's
  parameter beta.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from slip_control.laws.actuated_slip import ConstantStanceTorque
from slip_control.laws.trunk_slip import ExproprioceptiveLegReset, LegReset, ProprioceptiveLegReset, TrunkSlipController
from slip_sim.shared.signals import OneLegObservation, StanceObservation


class OneLegRealTimeLaw(Protocol):
    def command(self, obs: OneLegObservation) -> tuple[float, float]:
        """(stance hip torque, landing angle for the coming touchdown)."""
        ...


def landing_angle_rate(reset: LegReset, trunk_angle: float, trunk_rate: float) -> float:
    """d(beta)/dt of a leg reset while the trunk turns at ``trunk_rate``."""
    if isinstance(reset, ExproprioceptiveLegReset):
        return 0.0
    if isinstance(reset, ProprioceptiveLegReset):
        return trunk_rate
    h = 1e-6
    return (reset.landing_angle(trunk_angle + h) - reset.landing_angle(trunk_angle - h)) / (2 * h) * trunk_rate


@dataclass(frozen=True)
class TrunkSlipRealTimeLaw:
    """Trunk-SLIP: ``tau`` from the controller's stance law, ``beta`` from its leg reset."""

    controller: TrunkSlipController

    def command(self, obs: OneLegObservation) -> tuple[float, float]:
        alpha, alpha_dot = obs.trunk_angle, obs.trunk_rate
        beta = self.controller.landing_angle(alpha)
        if obs.in_stance:
            theta, theta_dot = obs.leg_angle, obs.leg_rate
        else:  # the leg held at the commanded landing angle
            theta, theta_dot = beta, landing_angle_rate(self.controller.flight, alpha, alpha_dot)
        stance = StanceObservation(alpha, alpha_dot, alpha - theta + 0.5 * math.pi, alpha_dot - theta_dot)
        return float(self.controller.stance_torque(stance)), float(beta)


@dataclass(frozen=True)
class ActuatedSlipRealTimeLaw:
    """actuated-SLIP: the constant stance torque tau~ and the landing angle beta (both dimensionless/rad)."""

    law: ConstantStanceTorque
    landing_angle: float

    def command(self, obs: OneLegObservation) -> tuple[float, float]:
        return float(self.law.stance_torque()), float(self.landing_angle)


@dataclass(frozen=True)
class SafeLaw:
    """The simulator's safe policy: zero hip torque, the leg placed by ``landing_angle(trunk_angle)``
    (the configured leg reset of Trunk-SLIP, the parameter beta of actuated-SLIP)."""

    reset: LegReset

    def command(self, obs: OneLegObservation) -> tuple[float, float]:
        return 0.0, float(self.reset.landing_angle(obs.trunk_angle))
