"""The one-leg models (Trunk-SLIP, actuated-SLIP) advanced one control period at a time, as the
simulator node and the offline run both do (the stride maps in ``slip_sim.models`` are for analysis).

``OneLegPlant.step((tau, beta))`` integrates one control period holding the command (zero-order hold):
``tau`` is the stance hip torque, applied while the leg is in stance and ignored in flight (massless
leg), ``beta`` the landing angle (rad, from the ground ahead of the hip) that sets the touchdown
condition in flight. Touchdowns, liftoffs and falls inside the period are located at their exact
times (``integrate_phase(..., t_stop=)``); every touchdown is a Poincare section and ends a stride.
Tick times are ``k * period`` (from the integer ``k``, never accumulated), so the offline run and the
ROS run step through bit-identical floats. A guard the *command change* crosses at a tick boundary
(e.g. a new torque making the vertical ground force negative, or a new landing angle putting the
foot below the ground) fires at that boundary.

The ground is a :class:`slip_sim.models.terrain.Terrain` in the run's frame (the first foot at x = 0,
flat by default); ``perturb(..., d_ground=)`` adds a step at the foot of the next section: the
touchdowns after it land on the new level.

Units are the model's: SI for Trunk-SLIP; actuated-SLIP is dimensionless (m = g = l0 = 1), so its
control period, times and stamps are in dimensionless time (1 unit = sqrt(l0 / g)).

Events are :class:`slip_sim.runtime.biped_plant.PlantEvent` (``leg`` is ""); ``state`` is the model's
state without the work integrator: Trunk-SLIP ``[x, y, alpha, x_dot, y_dot, alpha_dot]`` (centre of
mass), actuated-SLIP ``[x, y, x_dot, y_dot]``; a stride event's ``section`` is the model's own section
state (``[v, delta, alpha, alpha_dot]`` / ``[v, delta]``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from slip_sim.models import actuated_slip, trunk_slip
from slip_sim.models.actuated_slip import ActuatedSlip
from slip_sim.models.common import Vector
from slip_sim.models.hybrid import ControlMode, ControlSignal, Phase, PhaseResult, integrate_phase
from slip_sim.models.terrain import TRIP_REASON, Terrain, tripped
from slip_sim.models.trunk_slip import TrunkSlip
from slip_sim.runtime.biped_plant import PlantEvent
from slip_sim.shared.signals import OneLegObservation

OneLegModel = TrunkSlip | ActuatedSlip


def _crossed(direction: int, before: float, after: float) -> bool:
    """The zero crossing test of the integrator (:mod:`slip_sim.models.hybrid`)."""
    down = before > 0.0 and after <= 0.0
    up = before < 0.0 and after >= 0.0
    return down if direction < 0 else up if direction > 0 else down or up


class OneLegPlant:
    """The simulated one-leg runner: state, contact phase, and one-period steps under a held command."""

    def __init__(self, model: OneLegModel, section: Sequence[float] | Vector, period: float,
                 landing_angle: float | None = None, terrain: Terrain | None = None) -> None:
        if not (math.isfinite(period) and period > 0):
            raise ValueError(f"control period {period!r} must be a finite number > 0")
        if not isinstance(model, (TrunkSlip, ActuatedSlip)):
            raise TypeError(f"OneLegPlant runs TrunkSlip or ActuatedSlip, not {type(model).__name__}")
        self.model = model
        self.trunk = isinstance(model, TrunkSlip)
        self.period = period
        self.initial_terrain = terrain or Terrain()
        self.reset(section, landing_angle)

    def _set_terrain(self, terrain: Terrain) -> None:
        self.terrain = terrain
        self._ground = terrain.packed()

    # ------------------------------------------------------------------------------- state
    def reset(self, section: Sequence[float] | Vector, landing_angle: float | None = None) -> None:
        """Start at touchdown (foot at x = 0) at the section state ``section``, the leg at
        ``landing_angle`` (default: the model's: Trunk-SLIP the controller's leg reset, actuated-SLIP beta)."""
        section = np.asarray(section, dtype=float)
        self._set_terrain(self.initial_terrain)
        if isinstance(self.model, TrunkSlip):
            self.y, beta = self.model.initial_state(section[:4], landing_angle)
        else:
            beta = self.model.params.landing_angle if landing_angle is None else landing_angle
            self.y = self.model.initial_state(section[:2], beta)
        self.landing_angle = float(beta)  # in effect: where the leg is placed in flight
        self.foot_x = 0.0
        self.foot_y = self.terrain.height(0.0)
        self.y[1] += self.foot_y
        self.in_stance = True
        self.tick = 0
        self.t = 0.0
        self.phase_start = 0.0
        self.stride_index = 0
        self._work = 0.0  # actuated-SLIP hip work (Trunk-SLIP integrates it in y[6])
        self.stride_start = (0.0, float(self.y[0]), 0.0)  # time, x, hip work
        self.fallen = ""
        self.pending_perturbation: tuple[float, float, float, float] | None = None
        self.last_command = (0.0, self.landing_angle)
        self.last_section = self.model.section_of(self.y)
        self._carry: tuple[str, list[float]] | None = None  # guard values at the end of the last period

    @property
    def state(self) -> Vector:
        """Trunk-SLIP ``[x, y, alpha, x_dot, y_dot, alpha_dot]`` (CoM), actuated-SLIP ``[x, y, x_dot, y_dot]``."""
        out: Vector = self.y[:6].copy() if self.trunk else self.y[:4].copy()
        return out

    @property
    def hip_work(self) -> float:
        """Hip work since the start (J in Trunk-SLIP, dimensionless in actuated-SLIP)."""
        return float(self.y[6]) if self.trunk else self._work

    def hip_position(self) -> tuple[float, float]:
        """Where the leg is attached: the hip (Trunk-SLIP, r0 below the CoM) or the point mass."""
        if isinstance(self.model, TrunkSlip):
            r0 = self.model.params.hip_to_com
            return float(self.y[0] - r0 * math.sin(self.y[2])), float(self.y[1] - r0 * math.cos(self.y[2]))
        return float(self.y[0]), float(self.y[1])

    def observation(self) -> OneLegObservation:
        """What the real-time layer sees now (see :meth:`observe`)."""
        return self.observe(self.y, self.in_stance)

    def observe(self, y: Vector, in_stance: bool) -> OneLegObservation:
        """The observation of the state ``y`` (stance on the current foot, or flight): contact, trunk
        angle/rate (0 in actuated-SLIP), leg angle/rate (in flight: the landing angle in effect, rate 0)."""
        alpha, alpha_dot = (float(y[2]), float(y[5])) if self.trunk else (0.0, 0.0)
        if not in_stance:
            return OneLegObservation(False, alpha, alpha_dot, self.landing_angle, 0.0)
        if isinstance(self.model, TrunkSlip):
            geometry = trunk_slip.leg_geometry(y, self.foot_x, self.foot_y, self.model.params.hip_to_com)
            _, _, cth, sth, theta_dot, _ = geometry
            return OneLegObservation(True, alpha, alpha_dot, math.atan2(sth, cth), float(theta_dot))
        ahead, height = self.foot_x - float(y[0]), float(y[1]) - self.foot_y
        rate = (ahead * float(y[3]) + height * float(y[2])) / (ahead * ahead + height * height)
        return OneLegObservation(True, alpha, alpha_dot, actuated_slip.leg_angle(y, self.foot_x, self.foot_y), rate)

    def leg_readings(self, y: Vector | None = None, in_stance: bool | None = None) -> tuple[float, float, float]:
        """(length, rate, spring force) of the leg (default: now); (rest length, 0, 0) in flight."""
        y = self.y if y is None else y
        in_stance = self.in_stance if in_stance is None else in_stance
        if isinstance(self.model, TrunkSlip):
            p = self.model.params
            if not in_stance:
                return p.leg_length, 0.0, 0.0
            l, l_dot, *_ = trunk_slip.leg_geometry(y, self.foot_x, self.foot_y, p.hip_to_com)
            return l, l_dot, p.stiffness * (p.leg_length - l) - p.damping * l_dot
        if not in_stance:
            return 1.0, 0.0, 0.0
        a = self.model.params
        dx, yy = float(y[0]) - self.foot_x, float(y[1]) - self.foot_y
        l = math.hypot(dx, yy)
        l_dot = (dx * float(y[2]) + yy * float(y[3])) / l
        return l, l_dot, a.relative_stiffness * (1.0 - l) - a.damping * l_dot

    # ------------------------------------------------------------------------- perturbation
    def perturb(
        self, d_speed: float = 0.0, d_trunk_angle: float = 0.0, d_trunk_rate: float = 0.0, d_ground: float = 0.0
    ) -> None:
        """At the next Poincare section (the next touchdown), add ``d_speed`` to the speed and (Trunk-SLIP)
        ``d_trunk_angle`` (rad), ``d_trunk_rate`` (rad/s) to the trunk state, and raise the ground from
        that foot on by ``d_ground`` (|d_ground| below the leg length); the foot stays where it landed,
        at the same landing angle."""
        self.pending_perturbation = self.checked_perturbation(d_speed, d_trunk_angle, d_trunk_rate, d_ground)

    def checked_perturbation(self, d_speed: float, d_trunk_angle: float, d_trunk_rate: float,
                             d_ground: float) -> tuple[float, float, float, float]:
        """The arguments of :meth:`perturb` as it stores them; ValueError for one it refuses."""
        values = (float(d_speed), float(d_trunk_angle), float(d_trunk_rate), float(d_ground))
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"perturbation {values} must be finite")
        if not self.trunk and (values[1] or values[2]):
            raise ValueError("actuated-SLIP has no trunk: only d_speed and d_ground can be perturbed")
        if not abs(values[3]) < self._leg_length:
            raise ValueError(f"d_ground={values[3]:g}: a step must be smaller than the leg length")
        return values

    @property
    def _leg_length(self) -> float:
        return self.model.params.leg_length if isinstance(self.model, TrunkSlip) else 1.0

    # Starts as BipedPlant's (a step under the stance foot, then the perturbed section); the section's
    # layout and the state rebuilt from it are each model's own.
    def _apply_perturbation(self, d_speed: float, d_trunk_angle: float, d_trunk_rate: float, d_ground: float) -> None:
        if d_ground:
            self._set_terrain(self.terrain.with_step_at_foot(self.foot_x, d_ground))
        if not (d_speed or d_trunk_angle or d_trunk_rate):
            return
        section = self.model.section_of(self.y)
        section[0] += d_speed
        if isinstance(self.model, TrunkSlip):
            section[2] += d_trunk_angle
            section[3] += d_trunk_rate
            state, _ = self.model.initial_state(section, self.landing_angle)
            state[6] = self.y[6]
        else:
            state = self.model.initial_state(section, self.landing_angle)
        state[0] += self.foot_x
        state[1] += self.foot_y
        self.y = state

    # --------------------------------------------------------------------------------- step
    def _phase(self) -> Phase:
        if self.in_stance:
            return self.model.stance_phase(self.foot_x, self.foot_y)
        return self.model.flight_phase(self.landing_angle, self._ground)

    def step(self, command: Sequence[float] | Vector) -> list[PlantEvent]:
        """Advance one control period holding ``command = (tau, beta)``; return the events in it."""
        if self.fallen:
            raise RuntimeError(f"the runner has fallen ({self.fallen}); reset it first")
        tau, beta = float(command[0]), float(command[1])
        if not (math.isfinite(tau) and math.isfinite(beta) and 0.0 < beta < math.pi):
            raise ValueError(f"command (tau={tau}, beta={beta}): need finite values and 0 < beta < pi")
        self.landing_angle = beta
        u = np.array([tau, beta])
        hold = ControlSignal(lambda t, y: u, ControlMode.CONTINUOUS, self.period)
        t_stop = (self.tick + 1) * self.period
        settings = self.model.settings
        events: list[PlantEvent] = []
        while True:
            phase = self._phase()
            boundary = self._boundary_event(phase, u)
            res = boundary or integrate_phase(phase, self.t, self.y, hold, settings, t_stop=t_stop)
            if self.in_stance and not self.trunk:
                self._work += tau * (actuated_slip.leg_angle(res.y, self.foot_x, self.foot_y)
                                     - actuated_slip.leg_angle(self.y, self.foot_x, self.foot_y))
            self.t, self.y = res.t, res.y
            if res.event == "stopped":
                if self.t - self.phase_start > settings.max_phase_time:
                    events.append(self._fall("phase timeout"))
                else:
                    self._carry = (phase.name, [ev.value(self.t, self.y, u) for ev in phase.events])
                break
            self._carry = None
            if res.event == "liftoff":
                events.append(PlantEvent("liftoff", self.t, self.state, "", self.stride_index))
                self.in_stance = False
                self.phase_start = self.t
            elif res.event == "touchdown":
                # a touchdown the new command's landing angle puts at the tick boundary is no trip
                if boundary is None and tripped(float(phase.events[0].value(self.t, self.y, u)), self._ground):
                    events.append(self._fall(TRIP_REASON))
                    break
                events.extend(self._touchdown())
            else:
                events.append(self._fall(res.event))
                break
        self.tick += 1
        self.last_command = (tau, beta)
        self.t = t_stop if not self.fallen else self.t
        return events

    def _boundary_event(self, phase: Phase, u: Vector) -> PhaseResult | None:
        """A guard of the continuing phase that the new command crosses at this tick boundary."""
        if self._carry is None or self._carry[0] != phase.name:
            return None
        for ev, before in zip(phase.events, self._carry[1], strict=True):
            if _crossed(ev.direction, before, ev.value(self.t, self.y, u)):
                return PhaseResult(self.t, self.y, ev.name, u)
        return None

    def _touchdown(self) -> list[PlantEvent]:
        xh, _ = self.hip_position()
        self.foot_x = xh + self._leg_length * math.cos(self.landing_angle)
        self.foot_y = self.terrain.height(self.foot_x)
        self.in_stance = True
        self.phase_start = self.t
        applied = (0.0, 0.0, 0.0, 0.0)
        if self.pending_perturbation is not None:
            applied = self.pending_perturbation
            self._apply_perturbation(*applied)
            self.pending_perturbation = None
        stride = self._stride_done(applied)
        return [stride, PlantEvent("touchdown", self.t, self.state, "", self.stride_index)]

    def _stride_done(self, perturbation: tuple[float, float, float, float]) -> PlantEvent:
        t0, x0, w0 = self.stride_start
        section = self.model.section_of(self.y)
        event = PlantEvent(
            "stride", self.t, self.state, "", self.stride_index, section=section,
            stride_time=self.t - t0, stride_length=float(self.y[0]) - x0, hip_work=self.hip_work - w0,
            perturbation=perturbation[:3], ground_step=perturbation[3],
        )
        self.stride_index += 1
        self.stride_start = (self.t, float(self.y[0]), self.hip_work)
        self.last_section = section
        return event

    def _fall(self, reason: str) -> PlantEvent:
        self.fallen = f"{'stance' if self.in_stance else 'flight'}: {reason}"
        return PlantEvent("fall", self.t, self.state, "", self.stride_index, self.fallen)

