"""Swing-leg retraction in the flight phase (an experiment against one-sided contact, docs/sim2sim.md; not
part of the thesis's laws, off unless asked for).

The thesis's flight law holds the swing leg at the landing angle ``phi_des`` with a PD (5.26/5.27), so the
foot lands still swinging forward and the plastic impact needs the ground to pull it (docs/conventions.md).
With retraction the swing leg's PD tracks a reference that moves back at ``rate`` (rad/s) over the last
``window`` (s) before the touchdown expected from the previous flight's duration, reaching ``phi_des``
then: ``phi_ref = phi_des + rate * min(window, T_prev - tau)``, ``phi_dot_ref = -rate`` inside the window
(``tau`` the time since liftoff). The added hip torque is ``-k_p^phi (phi_ref - phi_des) - k_d^phi
phi_dot_ref`` (u = +tau off the ground). A first flight expects ``first_flight`` (0: it is not retracted)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from slip_sim.shared.signals import BipedObservation

Torques = Callable[[BipedObservation], tuple[float, float]]


@dataclass
class SwingRetraction:
    """Wraps a controller's ``torques`` (one call per control tick of ``period`` s)."""

    rate: float  # rad/s the swing leg's reference moves back at the end of a flight
    window: float  # s before the expected touchdown over which it does
    period: float  # s, the control tick
    leg_kp: float  # k_p^phi of the real-time law (N m/rad)
    leg_kd: float  # k_d^phi (N m s/rad)
    first_flight: float = 0.0  # s, the flight expected before any was seen (0: the first is not retracted)
    _flight_ticks: int = field(default=0, init=False)
    _last_flight: int = field(default=0, init=False)
    _last_stance: str = field(default="left", init=False)

    def __post_init__(self) -> None:
        self._last_flight = round(self.first_flight / self.period)

    def wrap(self, torques: Torques) -> Torques:
        def retracted(obs: BipedObservation) -> tuple[float, float]:
            u = torques(obs)
            if obs.stance_leg is not None:
                if self._flight_ticks:
                    self._last_flight = self._flight_ticks
                self._flight_ticks = 0
                self._last_stance = obs.stance_leg
                return u
            self._flight_ticks += 1
            if not self._last_flight:
                return u
            left_to_go = (self._last_flight - self._flight_ticks) * self.period
            if left_to_go > self.window:
                offset, rate = self.rate * self.window, 0.0
            else:
                offset, rate = self.rate * max(left_to_go, 0.0), self.rate
            extra = -self.leg_kp * offset + self.leg_kd * rate
            # the swing leg is the one that was not the last in stance
            return (u[0] + extra, u[1]) if self._last_stance == "right" else (u[0], u[1] + extra)

        return retracted
