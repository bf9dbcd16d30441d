"""The biped's state estimator: from what the robot measures (:mod:`slip_sim.runtime.sensors`) to
exactly what the control layers consume today: the real-time layer's observation (stance leg, trunk
pitch and rate, leg angles and rates from the ground, forward hip speed) and the gait events
(touchdown, liftoff, stride with its mean speed), stamped with the tick they are detected at.

* **Trunk pitch and rate**: a complementary filter of the IMU's attitude (pitch) and its gyro,
  ``alpha <- w (alpha + T gyro) + (1 - w) pitch`` with ``w = tau / (tau + T)`` (``tau =
  pitch_filter_tau``, 0: the attitude output alone). The gyro carries the fast motion, the attitude
  output removes the gyro's drift; a robot's IMU computes that attitude on board (accelerometer
  tilt alone is useless while running: the hip accelerates by several g at every touchdown). The
  rate is the gyro's.
* **Leg angles from the ground**: ``phi = pi/2 - q - alpha`` (hip encoder + estimated pitch), rates
  ``-q_dot - alpha_dot``.
* **Contact** per foot from the force reading with hysteresis: on above ``contact_on``, off below
  ``contact_off`` (N); a touchdown or liftoff is the tick the contact flag changes, a stride each
  left touchdown (the Poincare section). With sub-tick timing (``sub_tick``, the default) a foot whose
  force fell below ``contact_off`` stays in stance while it still pushes on the ground (its leg still
  compressed, the model's vertical ground force 5.23 positive and its zero not yet passed: the foot leaves
  at that force's zero, not at the spring force's, and a stance hip torque can hold it down while the spring
  force is small or even negative).
* **Event instants** (sub-tick): a touchdown at the spring's deflection ``(F + c L_dot) / k`` (from the force
  reading) extrapolated back to zero at its rate, the speed extrapolated back to it with the model's stance
  acceleration; a liftoff at the zero of the vertical ground force extrapolated from the last two stance
  ticks, the speed extrapolated forward to it. Events carry the instant (``time``) and that speed
  (``x_dot``); a stride's duration is between two touchdown instants and its distance the trapezoid
  integral of the speed, split at them.
* **Forward speed**: in stance, the stance foot is fixed, so the hip moves as the leg's end:
  ``x_dot = L_dot cos phi - L phi_dot sin phi`` (leg length sensing); in flight the whole body's
  horizontal momentum is conserved, so the last stance tick's momentum, plus the leg force's impulse
  until liftoff (the force falling linearly to zero, its slope from the last two stance ticks), is held
  and the hip speed follows from the trunk's and thighs' motion relative to the hip
  (:func:`slip_sim.models.biped.body_horizontal_momentum`).
* **Mean speed of a stride**: the estimated hip speed integrated over the stride's ticks, divided by
  its duration; its length that integral, its hip work the sum of hip torque times encoder rate.
* **Floating base** (for the state message the layers read, and the section analysis of a bag): the
  hip's forward position is the speed's integral from 0 at start (odometry); its height and vertical
  speed in stance from the stance leg (``z = L sin phi``, ``z_dot = L_dot sin phi + L phi_dot cos
  phi``, flat ground), in flight ballistic from the last stance tick.
* **Start**: the run starts just after a touchdown of ``initial_stance``: the first update reports that
  touchdown (the upper layers react to it as to any other).

**Bad readings** (a NaN or infinite value, or a stamp not newer than the last accepted one: stale or out
of order) are rejected and counted per reason in ``rejected``; the estimate of the last good tick is held
and no event is detected from them.

With ideal sensors (no noise, no latency) the observation at every tick equals the truth's to rounding
(but for the flight speed); the events are detected at the first tick after the true event and their
estimated instants are within 2e-6 s of the true ones, their speeds within 2e-4 m/s (docs/sensing.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from slip_sim.models.biped import (
    LEG_INDEX,
    BipedParameters,
    Constants,
    body_horizontal_momentum,
    derivatives,
    hip_joint_angle,
)
from slip_sim.shared.params import ParameterError, Validated, param
from slip_sim.shared.signals import BipedObservation, BipedReadings

LEGS = ("left", "right")
#: sub-tick timing: the most ticks a foot below ``contact_off`` is kept in stance because the model says it is
#: still loaded (beyond them the force reading decides, as without sub-tick timing)
LOADED_TICKS = 3


# Declared like the sensors' section (slip_sim.runtime.sensors.BipedSensorParameters): a validated
# `param` per key, each with its own unit, range and meaning.
@dataclass(frozen=True)
class BipedEstimatorParameters(Validated):
    """The ``estimator`` section of a biped configuration."""

    pitch_filter_tau: float = param("pitch_filter_tau", 0.0, unit="s", low=0.0, high=100.0, low_inclusive=True,
                                    doc="complementary filter time constant (0: the IMU attitude alone)")
    contact_on: float = param("contact_on", 0.0, unit="N", low=0.0, high=1e5, low_inclusive=True,
                              doc="a foot is on the ground above this force")
    contact_off: float = param("contact_off", 0.0, unit="N", low=0.0, high=1e5, low_inclusive=True,
                               doc="and off it below this one (<= contact_on)")
    touchdown_slip_window: float = param(
        "touchdown_slip_window", 0.0, unit="s", low=0.0, high=0.2, low_inclusive=True,
        doc="after a touchdown, the forward speed from the momentum and the leg's force instead of the stance "
        "leg's odometry, which assumes a still foot (0: odometry from the touchdown on; a foot that skids: ~0.02)")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.contact_off > self.contact_on:
            raise ParameterError(f"contact_off={self.contact_off:g} N must be <= contact_on={self.contact_on:g} N")


@dataclass(frozen=True)
class EstimatedEvent:
    """A gait event as the estimator detects it (at a tick, not at the true time)."""

    kind: str  # "touchdown" | "liftoff" | "stride"
    tick: int
    leg: str
    x_dot: float  # estimated forward speed at detection
    mean_speed: float = math.nan  # "stride": the estimated mean speed of the stride (m/s)
    stride_time: float = math.nan  # "stride": its duration (s)
    stride_length: float = math.nan  # "stride": the distance the hip moved (m)
    hip_work: float = math.nan  # "stride": the hips' work (J)
    #: the estimated instant of the event inside the ticks (s; sub-tick timing), or the detection tick's time
    time: float = math.nan


@dataclass
class BipedEstimator:
    """One run's estimator: :meth:`update` once per tick with that tick's readings."""

    parameters: BipedEstimatorParameters
    model: BipedParameters
    period: float
    initial_stance: str | None = "left"  # the run starts just after a left touchdown
    #: sub-tick event timing: events stamped with the estimated instant inside the tick and their speeds at
    #: it, and a foot still loaded below ``contact_off`` kept in stance (False: events at the detection tick)
    sub_tick: bool = True
    contact: list[bool] = field(init=False)
    alpha: float | None = field(init=False, default=None)
    x_dot: float = field(init=False, default=0.0)
    momentum: float = field(init=False, default=0.0)  # horizontal, last stance tick
    stride_distance: float = field(init=False, default=0.0)
    stride_ticks: int = field(init=False, default=0)
    stride_work: float = field(init=False, default=0.0)
    x: float = field(init=False, default=0.0)  # hip forward position (m, odometry from the start)
    z: float = field(init=False, default=0.0)  # hip height (m)
    z_dot: float = field(init=False, default=0.0)  # (m/s)
    #: the last estimate: alpha, phi_l, phi_r and their rates (rad, rad/s)
    angles: tuple[float, float, float, float, float, float] = field(init=False, default=(0.0,) * 6)
    stance_leg: str | None = field(init=False, default=None)
    #: the stance leg's last two horizontal force readings (N): the impulse after the last stance tick
    stance_forces: tuple[float, float] = field(init=False, default=(0.0, 0.0))
    #: rejected readings per reason ("not finite", "stale"); the last good observation is held for them
    rejected: dict[str, int] = field(init=False, default_factory=dict)
    last_stamp: int | None = field(init=False, default=None)
    last_observation: BipedObservation | None = field(init=False, default=None)
    constants: Constants = field(init=False)  # the model's, for the momentum
    #: per leg, its last two stance ticks above ``contact_off`` as (time s, the estimated angles, the readings)
    loaded: list[list[tuple[float, tuple[float, float, float, float, float, float], BipedReadings]]] = field(
        init=False)
    #: per leg, the ticks it has been kept in stance below ``contact_off`` because still loaded
    kept: list[int] = field(init=False)
    stride_start: float = field(init=False, default=0.0)  # s, the estimated instant the stride began
    touchdown_time: float = field(init=False, default=-math.inf)  # s, the last touchdown's detection
    previous_x_dot: float = field(init=False, default=0.0)  # m/s, the last tick's
    total_mass: float = field(init=False, default=0.0)  # kg

    def __post_init__(self) -> None:
        self.contact = [self.initial_stance == leg for leg in LEGS]
        self.stance_leg = self.initial_stance
        self.constants = self.model.constants()
        self.total_mass = self.model.body_mass + 2.0 * self.model.leg_mass
        self.loaded = [[], []]
        self.kept = [0, 0]

    def _contacts(self, forces: tuple[float, float]) -> list[bool]:
        on, off = self.parameters.contact_on, self.parameters.contact_off
        return [force > on or (was and force > off) if on > 0 else force > 0.0
                for force, was in zip(forces, self.contact, strict=True)]

    def problem(self, r: BipedReadings) -> str:
        """Why a reading is rejected ('' if it is not)."""
        values = (*r.hip_angles, *r.hip_rates, *r.orientation, r.pitch_rate, *r.specific_force, *r.foot_forces,
                  *r.leg_lengths, *r.leg_rates, *r.hip_efforts)
        if not all(math.isfinite(v) for v in values):
            return "not finite"
        if self.last_stamp is not None and r.stamp <= self.last_stamp:
            return "stale"
        return ""

    def update(self, r: BipedReadings, tick: int) -> tuple[BipedObservation, list[EstimatedEvent]]:
        """The observation at ``tick`` from its readings, and the events detected at it (a rejected reading:
        the last good observation, no events; before any good one, a ValueError)."""
        reason = self.problem(r)
        if reason:
            self.rejected[reason] = self.rejected.get(reason, 0) + 1
            if self.last_observation is None:
                raise ValueError(f"the first sensor reading is unusable ({reason})")
            return self.last_observation, []
        self.last_stamp = r.stamp
        observation, events = self._update(r, tick)
        self.last_observation = observation
        return observation, events

    def _stance_dynamics(self, i: int, angles: tuple[float, float, float, float, float, float],
                         r: BipedReadings) -> tuple[float, float, float]:
        """Leg ``i`` in stance at this tick: (x_dot, the vertical ground force, x_ddot), from the model with the
        foot at the leg's end and the hip torques of the last tick (the model's liftoff function 5.23)."""
        alpha, phi_l, phi_r, alpha_dot, phi_l_dot, phi_r_dot = angles
        phi, phi_dot = (phi_l, phi_l_dot) if i == 0 else (phi_r, phi_r_dot)
        length, rate = r.leg_lengths[i], r.leg_rates[i]
        cos, sin = math.cos(phi), math.sin(phi)
        x_dot = rate * cos - length * phi_dot * sin
        z_dot = rate * sin + length * phi_dot * cos
        # the hip placed where the force reading puts it (the spring force is the force sensor's, not the length's)
        loaded = self.model.leg_length - (r.foot_forces[i] + self.model.damping * rate) / self.model.stiffness
        y = (loaded * cos, loaded * sin, alpha, phi_l, phi_r, x_dot, z_dot, alpha_dot, phi_l_dot, phi_r_dot, 0.0, 0.0)
        derivative, ground = derivatives(y, r.hip_efforts[0], r.hip_efforts[1], LEG_INDEX[LEGS[i]], 0.0, 0.0,
                                         self.constants)
        return x_dot, ground, derivative[5]

    def _still_loaded(self, i: int, angles: tuple[float, float, float, float, float, float],
                      r: BipedReadings) -> bool:
        """Sub-tick: a foot whose force fell below ``contact_off`` but that still pushes on the ground has not
        left yet: kept in stance (at most LOADED_TICKS ticks). Still pushing: the leg-length reading is compressed,
        the model's vertical ground force
        is positive now, and its zero extrapolated from the last two stance ticks is not more than half a
        tick behind."""
        # off the ground the leg springs to its rest length: compressed by more than contact_off would compress it
        compressed = self.model.leg_length - r.leg_lengths[i] > self.parameters.contact_off / self.model.stiffness
        if not compressed or len(self.loaded[i]) < 2 or self.kept[i] >= LOADED_TICKS:
            return False
        now = r.stamp * self.period
        ahead = self._liftoff_instant(i, now + self.period)[0] > now - 0.5 * self.period
        return ahead and self._stance_dynamics(i, angles, r)[1] > 0.0

    def _liftoff_instant(self, i: int, now: float) -> tuple[float, float]:
        """Sub-tick: (time, x_dot) of leg ``i``'s liftoff: the vertical ground force of its last two stance
        ticks extrapolated to its zero, the speed extrapolated from the last stance tick to that instant."""
        if len(self.loaded[i]) < 2:
            return now, self.x_dot
        (t1, angles1, r1), (t2, angles2, r2) = self.loaded[i]
        g1 = self._stance_dynamics(i, angles1, r1)[1]
        x_dot, g2, x_ddot = self._stance_dynamics(i, angles2, r2)
        falling = g1 - g2
        instant = t2 + (t2 - t1) * g2 / falling if falling > 0.0 and g2 > 0.0 else t2
        instant = min(max(instant, t2), now)
        return instant, x_dot + (instant - t2) * x_ddot

    def _touchdown_instant(self, i: int, angles: tuple[float, float, float, float, float, float],
                           r: BipedReadings, now: float) -> tuple[float, float]:
        """Sub-tick: (time, post-impact x_dot) of leg ``i``'s touchdown: the spring's deflection from the force
        reading, ``(F + c L_dot) / k``, extrapolated back to zero at its rate ``-L_dot``; the speed extrapolated
        back to that instant with the model's stance acceleration."""
        m = self.model
        deflection = (r.foot_forces[i] + m.damping * r.leg_rates[i]) / m.stiffness
        rate = -r.leg_rates[i]
        elapsed = deflection / rate if rate > 0.0 and deflection > 0.0 else 0.0
        elapsed = min(elapsed, 2.0 * self.period)
        x_dot, _, x_ddot = self._stance_dynamics(i, angles, r)
        return now - elapsed, x_dot - elapsed * x_ddot

    def _update(self, r: BipedReadings, tick: int) -> tuple[BipedObservation, list[EstimatedEvent]]:
        p = self.parameters
        first = self.alpha is None
        now = r.stamp * self.period  # the instant the readings were taken (earlier than ``tick`` by the latency)
        if self.alpha is None or p.pitch_filter_tau <= 0:
            alpha = r.pitch
        else:
            w = p.pitch_filter_tau / (p.pitch_filter_tau + self.period)
            alpha = w * (self.alpha + self.period * r.pitch_rate) + (1.0 - w) * r.pitch
        self.alpha = alpha
        alpha_dot = r.pitch_rate
        phi = [hip_joint_angle(r.hip_angles[i], alpha) for i in range(2)]
        phi_dot = [-r.hip_rates[i] - alpha_dot for i in range(2)]
        angles = (alpha, phi[0], phi[1], alpha_dot, phi_dot[0], phi_dot[1])
        # the first tick keeps the initial contact: just after the touchdown the spring is at rest (no force)
        contacts = list(self.contact) if first else self._contacts(r.foot_forces)
        if self.sub_tick and not first:
            for i in range(2):
                keep = self.contact[i] and not contacts[i] and self._still_loaded(i, angles, r)
                contacts[i] = contacts[i] or keep
                self.kept[i] = self.kept[i] + 1 if keep else 0
        events: list[EstimatedEvent] = []
        lifted = [leg for i, leg in enumerate(LEGS) if self.contact[i] and not contacts[i]]
        landed = [leg for i, leg in enumerate(LEGS) if contacts[i] and not self.contact[i]]
        instants: dict[tuple[str, str], tuple[float, float]] = {}
        if self.sub_tick:
            for leg in lifted:
                instants["liftoff", leg] = self._liftoff_instant(LEGS.index(leg), now)
            for leg in landed:
                instants["touchdown", leg] = self._touchdown_instant(LEGS.index(leg), angles, r, now)
            for i in range(2):  # the line the liftoff is extrapolated on: ticks above contact_off only
                if contacts[i] and not self.kept[i]:  # evaluated when needed (a liftoff is near)
                    self.loaded[i] = [*self.loaded[i][-1:], (now, angles, r)]
                elif not contacts[i]:
                    self.loaded[i] = []
        self.contact = contacts
        if landed:
            self.stance_leg = landed[-1]
        elif self.stance_leg is not None and not contacts[LEGS.index(self.stance_leg)]:
            self.stance_leg = next((leg for i, leg in enumerate(LEGS) if contacts[i]), None)
        relative = body_horizontal_momentum(alpha, alpha_dot, phi[0], phi_dot[0], phi[1], phi_dot[1], self.constants)
        if landed:
            self.touchdown_time = now
        if self.stance_leg is not None:
            i = LEGS.index(self.stance_leg)
            length, rate = r.leg_lengths[i], r.leg_rates[i]
            self.z = length * math.sin(phi[i])
            self.z_dot = rate * math.sin(phi[i]) + length * phi_dot[i] * math.cos(phi[i])
            self.stance_forces = (self.stance_forces[1], r.foot_forces[i] * math.cos(phi[i]))
            if now - self.touchdown_time < p.touchdown_slip_window:  # the foot may still skid: the leg's push
                self.momentum += self.stance_forces[1] * self.period
                self.x_dot = (self.momentum - relative) / self.total_mass
            else:
                self.x_dot = rate * math.cos(phi[i]) - length * phi_dot[i] * math.sin(phi[i])
                self.momentum = self.total_mass * self.x_dot + relative
        else:
            if lifted:  # the impulse between the last stance tick and liftoff
                before, last = self.stance_forces
                falling = before - last
                remaining = min(1.0, max(0.0, last / falling)) if falling * last > 0 else 0.0
                self.momentum += 0.5 * last * remaining * self.period
            self.x_dot = (self.momentum - relative) / self.total_mass
            self.z_dot -= self.model.gravity * self.period
            self.z += self.z_dot * self.period
        if not first:
            self.x += self.x_dot * self.period
        if p.touchdown_slip_window > 0:  # a touchdown's speed from the momentum too, not the skidding foot's odometry
            for leg in landed:
                at, _ = instants.get(("touchdown", leg), (now, self.x_dot))
                instants["touchdown", leg] = (at, self.x_dot)
        self.angles = angles
        if first:
            self.stride_start, self.previous_x_dot = now, self.x_dot
            if self.initial_stance is not None:
                events.append(EstimatedEvent("touchdown", tick, self.initial_stance, self.x_dot, time=now))
        for leg in lifted:
            at, x_dot = instants.get(("liftoff", leg), (now, self.x_dot))
            events.append(EstimatedEvent("liftoff", tick, leg, x_dot, time=at))
        # this tick's share of the stride's distance: the sub-tick estimate integrates the speed by the
        # trapezoid rule and splits the tick at the touchdown instant (the flight speed before it)
        piece = 0.5 * (self.previous_x_dot + self.x_dot) * self.period if self.sub_tick else self.x_dot * self.period
        for leg in landed:
            at, x_dot = instants.get(("touchdown", leg), (now, self.x_dot))
            if leg == "left":
                if self.sub_tick:
                    self.stride_distance += (at - (now - self.period)) * self.previous_x_dot
                    piece = 0.5 * (now - at) * (x_dot + self.x_dot)
                    duration = at - self.stride_start
                else:
                    duration = self.stride_ticks * self.period
                mean = self.stride_distance / duration if duration > 0 else math.nan
                events.append(EstimatedEvent("stride", tick, leg, x_dot, mean, duration, self.stride_distance,
                                             self.stride_work, time=at))
                self.stride_distance, self.stride_ticks, self.stride_work = 0.0, 0, 0.0
                self.stride_start = at
            events.append(EstimatedEvent("touchdown", tick, leg, x_dot, time=at))
        if not first:
            self.stride_distance += piece
        elif not self.sub_tick:
            self.stride_distance += self.x_dot * self.period
        self.stride_ticks += 1
        self.previous_x_dot = self.x_dot
        # the torque applied over the last tick times the joint rate now (the plant's power u q_dot)
        self.stride_work += self.period * (r.hip_efforts[0] * r.hip_rates[0] + r.hip_efforts[1] * r.hip_rates[1])
        return BipedObservation(self.stance_leg, alpha, alpha_dot, phi[0], phi_dot[0], phi[1], phi_dot[1],
                                self.x_dot), events

    def event_state(self, event: EstimatedEvent) -> tuple[float, ...]:
        """The state an event is published with: the last estimate, its forward speed the event's (at the
        event's instant, with sub-tick timing), which is what the upper layers answer."""
        x, z, a, pl, pr, _, z_dot, ad, pld, prd = self.state()
        return (x, z, a, pl, pr, event.x_dot, z_dot, ad, pld, prd)

    def state(self) -> tuple[float, ...]:
        """The last estimate as the model's 10-state [x, z, alpha, phi_l, phi_r, x_dot, z_dot, alpha_dot,
        phi_l_dot, phi_r_dot] (x from the start of the run)."""
        a, pl, pr, ad, pld, prd = self.angles
        return (self.x, self.z, a, pl, pr, self.x_dot, self.z_dot, ad, pld, prd)
