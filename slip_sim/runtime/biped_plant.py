"""The biped advanced one control period at a time, as the simulator node and the offline
sampled run both do (the stride map in ``slip_sim.models.biped`` is for analysis).

``BipedPlant.step(command)`` integrates one control period holding the hip-torque command
(zero-order hold); touchdowns (with their impacts), liftoffs and falls inside the period are handled
at their exact times and returned. Tick times are ``k * period`` (computed from the integer ``k``,
never accumulated), so the offline run and the ROS run step through bit-identical floats.

The ground is a :class:`slip_sim.models.terrain.Terrain` in the run's frame (the hip at x = 0 at the
start, the first stance foot l0 |cos phi_l| ahead of it; flat by default); ``perturb(..., d_ground=)``
adds a step at the foot of the next section: the touchdowns after it land on the new level.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

# The plant locates an event from its first stride on, with scipy.optimize, which slip_sim.models.hybrid
# imports only there (it is most of a layer node's import time). Loaded with the plant, so a simulator in
# real-time mode does not stall ~0.3 s at its first touchdown (the one-leg plant imports this module).
import scipy.optimize  # noqa: F401

from slip_sim.models.biped import LEG_INDEX, OTHER, Biped, observe, touchdown_height, touchdown_impulse
from slip_sim.models.common import Vector, as_state
from slip_sim.models.hybrid import ControlMode, ControlSignal, integrate_phase
from slip_sim.models.terrain import TRIP_REASON, Terrain, tripped
from slip_sim.shared.signals import BipedObservation


@dataclass
class PlantEvent:
    """A touchdown (post-impact state), liftoff, completed stride or fall, at its exact time."""

    kind: str  # "touchdown" | "liftoff" | "stride" | "fall"
    time: float
    state: Vector  # the 10-state [q, q_dot] at the event
    leg: str = ""
    stride_index: int = 0
    reason: str = ""
    section: Vector = field(default_factory=lambda: np.zeros(0))  # "stride": the new section state
    stride_time: float = 0.0
    stride_length: float = 0.0
    hip_work: float = 0.0
    #: "stride": (d_speed, d_trunk_angle, d_trunk_rate) added to ``section`` at this section, zeros if none
    perturbation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: "stride": the step (m, + up) put into the ground at this section's foot, 0 if none
    ground_step: float = 0.0
    #: "touchdown" and "stride": the ground's impulse on the landing foot (x, y; N s) in the plastic impact
    #: (``slip_sim.models.biped.touchdown_impulse``; y < 0: the ground would have to pull)
    impulse: tuple[float, float] = (0.0, 0.0)

    @property
    def mean_speed(self) -> float:
        return self.stride_length / self.stride_time if self.stride_time > 0 else math.nan


class BipedPlant:
    """The simulated robot: state, contact phase, and one-period steps under a held command."""

    def __init__(self, biped: Biped, section: Vector, period: float, terrain: Terrain | None = None) -> None:
        if not (math.isfinite(period) and period > 0):
            raise ValueError(f"control period {period!r} must be a finite number > 0")
        self.biped = biped
        self.period = period
        self.initial_terrain = terrain or Terrain()
        self.reset(section)

    def _set_terrain(self, terrain: Terrain) -> None:
        self.terrain = terrain
        self._ground = terrain.packed()

    def reset(self, section: Vector) -> None:
        """Start just after a left-touchdown impact at the section state ``section[:7]``, on the
        configured ground (the first foot on its level there)."""
        self._set_terrain(self.initial_terrain)
        state = self.biped.initial_state(np.asarray(section, dtype=float)[:7])
        self.y = np.concatenate([state, [0.0, 0.0]])
        self.tick = 0
        self.t = 0.0
        self.stance_leg: str | None = "left"
        self.swing_leg = "right"
        l0 = self.biped.params.leg_length
        self.foot_x = float(state[0]) - l0 * math.cos(float(state[3]))
        self.foot_y = self.terrain.height(self.foot_x)
        self.y[1] += self.foot_y
        self.phase_start = 0.0
        self.stride_index = 0
        self.stride_start = (0.0, float(state[0]), 0.0)  # time, hip x, hip work
        self.fallen = ""
        self.pending_perturbation: tuple[float, float, float, float] | None = None
        self.last_section = self.biped.section_of(self.y)

    @property
    def state(self) -> Vector:
        """The 10-state [x, y, alpha, phi_l, phi_r, x_dot, y_dot, alpha_dot, phi_l_dot, phi_r_dot]."""
        out: Vector = self.y[:10].copy()
        return out

    @property
    def hip_work(self) -> float:
        """Hip work since the start (J)."""
        return float(self.y[10])

    def observation(self) -> BipedObservation:
        return observe(self.stance_leg, self.y)

    def leg_readings(self) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
        """(lengths, rates, spring forces) of the (left, right) shanks; rest length, 0, 0 in flight."""
        p = self.biped.params
        lengths, rates, forces = [p.leg_length, p.leg_length], [0.0, 0.0], [0.0, 0.0]
        if self.stance_leg is not None:
            i = 0 if self.stance_leg == "left" else 1
            dx, yy = float(self.y[0]) - self.foot_x, float(self.y[1]) - self.foot_y
            l = math.hypot(dx, yy)
            l_dot = (dx * float(self.y[5]) + yy * float(self.y[6])) / l
            lengths[i], rates[i] = l, l_dot
            forces[i] = p.stiffness * (p.leg_length - l) - p.damping * l_dot
        return (lengths[0], lengths[1]), (rates[0], rates[1]), (forces[0], forces[1])

    def perturb(
        self, d_speed: float = 0.0, d_trunk_angle: float = 0.0, d_trunk_rate: float = 0.0, d_ground: float = 0.0
    ) -> None:
        """At the next Poincare section (just after the next left-touchdown impact), add ``d_speed`` to
        the hip speed, ``d_trunk_angle`` (rad) and ``d_trunk_rate`` (rad/s) to the trunk state, and
        raise the ground from that foot on by ``d_ground`` (m; |d_ground| below the leg length)."""
        self.pending_perturbation = self.checked_perturbation(d_speed, d_trunk_angle, d_trunk_rate, d_ground)

    def checked_perturbation(self, d_speed: float, d_trunk_angle: float, d_trunk_rate: float,
                             d_ground: float) -> tuple[float, float, float, float]:
        """The arguments of :meth:`perturb` as it stores them; ValueError for one it refuses."""
        if not abs(d_ground) < self.biped.params.leg_length:
            raise ValueError(f"d_ground={d_ground:g} m: a step must be smaller than the leg length")
        return (d_speed, d_trunk_angle, d_trunk_rate, d_ground)

    def _apply_perturbation(self, d_speed: float, d_trunk_angle: float, d_trunk_rate: float, d_ground: float) -> None:
        if d_ground:
            self._set_terrain(self.terrain.with_step_at_foot(self.foot_x, d_ground))
        if not (d_speed or d_trunk_angle or d_trunk_rate):
            return
        section = self.biped.section_of(self.y)
        section[0] += d_speed
        section[5] += d_trunk_angle
        section[6] += d_trunk_rate
        x = float(self.y[0])
        state = self.biped.initial_state(section)
        state[0] += x
        state[1] += self.foot_y
        self.foot_x = x - self.biped.params.leg_length * math.cos(float(state[3]))
        self.y = np.concatenate([state, self.y[10:]])

    def step(self, command: tuple[float, float] | Vector) -> list[PlantEvent]:
        """Advance one control period holding ``command`` = (u_l, u_r); return the events in it."""
        if self.fallen:
            raise RuntimeError(f"the robot has fallen ({self.fallen}); reset it first")
        u = np.array([float(command[0]), float(command[1])])
        hold = ControlSignal(lambda t, y: u, ControlMode.CONTINUOUS, self.period)
        t_stop = (self.tick + 1) * self.period
        settings = self.biped.settings
        events: list[PlantEvent] = []
        while True:
            if self.stance_leg is not None:
                phase = self.biped.stance_phase(self.stance_leg, self.foot_x, self.foot_y)
            else:
                phase = self.biped.flight_phase(self.swing_leg, self._ground)
            res = integrate_phase(phase, self.t, self.y, hold, settings, t_stop=t_stop)
            self.t, self.y = res.t, res.y
            if res.event == "stopped":
                if self.t - self.phase_start > settings.max_phase_time:
                    events.append(self._fall("phase timeout"))
                break
            if res.event == "liftoff":
                assert self.stance_leg is not None
                events.append(PlantEvent("liftoff", self.t, self.state, self.stance_leg, self.stride_index))
                self.swing_leg = OTHER[self.stance_leg]
                self.stance_leg = None
                self.phase_start = self.t
            elif res.event == "touchdown":
                leg = self.swing_leg
                l0 = self.biped.params.leg_length
                self.foot_x = float(self.y[0]) - l0 * math.cos(float(self.y[LEG_INDEX[leg]]))
                self.foot_y = self.terrain.height(self.foot_x)
                if tripped(touchdown_height(as_state(self.y), LEG_INDEX[leg], l0, self._ground), self._ground):
                    events.append(self._fall(TRIP_REASON))
                    break
                pre = self.y
                self.y = np.concatenate([self.biped.impact(self.y, leg, self.foot_x, self.foot_y), self.y[10:]])
                impulse = touchdown_impulse(pre, self.y, leg, self.biped.params.constants(), self.foot_x, self.foot_y)
                self.stance_leg = leg
                self.phase_start = self.t
                if leg == "left":
                    applied = (0.0, 0.0, 0.0, 0.0)
                    if self.pending_perturbation is not None:
                        applied = self.pending_perturbation
                        self._apply_perturbation(*applied)
                        self.pending_perturbation = None
                    events.append(self._stride_done(applied, impulse))
                events.append(PlantEvent("touchdown", self.t, self.state, leg, self.stride_index, impulse=impulse))
            else:
                events.append(self._fall(res.event))
                break
        self.tick += 1
        self.t = t_stop if not self.fallen else self.t
        return events

    def _stride_done(self, perturbation: tuple[float, float, float, float],
                     impulse: tuple[float, float] = (0.0, 0.0)) -> PlantEvent:
        t0, x0, w0 = self.stride_start
        section = self.biped.section_of(self.y)
        event = PlantEvent(
            "stride", self.t, self.state, "left", self.stride_index, section=section,
            stride_time=self.t - t0, stride_length=float(self.y[0]) - x0, hip_work=float(self.y[10]) - w0,
            perturbation=perturbation[:3], ground_step=perturbation[3], impulse=impulse,
        )
        self.stride_index += 1
        self.stride_start = (self.t, float(self.y[0]), float(self.y[10]))
        self.last_section = section
        return event

    def _fall(self, reason: str) -> PlantEvent:
        phase = f"{self.stance_leg} stance" if self.stance_leg else "flight"
        self.fallen = f"{phase}: {reason}"
        return PlantEvent("fall", self.t, self.state, self.stance_leg or "", self.stride_index, self.fallen)
