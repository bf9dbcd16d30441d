"""The biped in MuJoCo as a tick plant: the protocol of ``slip_sim.runtime.biped_plant.BipedPlant``
(``step(command)`` one control period under a held command, the gait events in it, ``observation()``,
``leg_readings()``, ``perturb``, ``stride_index``, ``fallen``), so the offline runs, the estimator and the
layers drive it unchanged; and :meth:`MujocoBipedPlant.readings`, the tick's measurements from MuJoCo's
own sensors (docs/hardware.md's readings).

A control period is ``substeps`` MuJoCo steps (``implicitfast``), each as ``mj_step2`` then ``mj_step1``, so
the positions, velocities, contacts and their sensors read after it belong to the state they describe
(``mj_step`` leaves them one step old); the acceleration stage's sensors (accelerometer, forces) are
brought to the tick's end state when read. The gait events are detected at the steps:

* The swing foot passes through the ground from its liftoff until it is above the ground in the flight it
  lands in, as the model's does (its massless shank is free in swing; a robot would retract it).
* ``physical`` contact: a foot is on the ground while MuJoCo has a contact on its sphere (only the watched
  foot's contact is on). The swing foot's first contact in flight is a touchdown; the stance foot lifts
  off after it has been out of contact for ``LIFTOFF_DEBOUNCE`` (s). A shorter break is a bounce, counted
  in :attr:`ContactStats.contact_breaks`.
* ``model`` contact: in flight the swing foot's centre reaching the ground (z <= 0) is the touchdown; the
  foot is pinned there by its equality constraint. The pin is released (liftoff) when its vertical force
  turns negative after the stance has begun (the force exceeded ``PIN_ARM_FORCE`` after the touchdown's
  transient of ``PIN_ARM_TIME_CONSTANTS`` contact time constants: the touchdown's own impulse needs a
  pull, as the model's plastic impact does).

A state that goes non-finite (MuJoCo resets it, and its clock) is a fall with reason ``numerical``, with
the last good state; the other falls are the model's (the hip below 0.3 l0, |alpha| > 90 deg, a leg angle out of
(0, 180) deg, a phase timeout)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from slip_sim.models.biped import Biped, observe, section_values
from slip_sim.models.common import Vector, as_state
from slip_sim.models.terrain import Terrain
from slip_sim.plants.mujoco.body import MujocoBiped
from slip_sim.plants.mujoco.mjcf import SIDES
from slip_sim.plants.mujoco.params import MujocoParameters
from slip_sim.runtime.biped_plant import PlantEvent
from slip_sim.shared.signals import BipedObservation, BipedReadings

#: s a stance foot must be out of contact before it counts as lifted off (physical contact)
LIFTOFF_DEBOUNCE = 2e-3
#: N: a pin's vertical force must have exceeded this, after the touchdown's transient (this many of the
#: contact's time constants), before its turning negative releases it
PIN_ARM_FORCE = 50.0
PIN_ARM_TIME_CONSTANTS = 5.0
NUMERICAL = "numerical"
#: s after a touchdown over which the foot's impulse is summed (:attr:`ContactStats.impulses`)
IMPULSE_WINDOW = 0.01
OTHER = {"left": "right", "right": "left"}


def _clipped(torque: float, limit: float) -> float:
    """A hip motor's torque: the command clipped to +- ``limit``; none for a non-finite command."""
    return min(max(torque, -limit), limit) if math.isfinite(torque) else 0.0


@dataclass
class ContactStats:
    """What the one-sided contact does that the model's does not: per stance the foot's slip (m, its
    centre's x at liftoff minus at touchdown), bounces (short contact breaks) and the peak hip torque."""

    slips: list[float] = field(default_factory=list)
    contact_breaks: int = 0
    peak_hip_torque: float = 0.0
    #: per touchdown, the pin's or contact's impulse on the foot over the first 10 ms (x, z), N s
    impulses: list[tuple[float, float]] = field(default_factory=list)


class MujocoBipedPlant:
    """The biped of ``biped`` (its parameters; its controller is not used) in MuJoCo with ``params``: the
    tick plant interface (reset, step, state, readings, perturb: what
    :class:`~slip_sim.runtime.biped_plant.BipedPlant` offers) and the hybrid events the control side and the
    analysis expect (touchdown, liftoff, stride, fall), from MuJoCo's contacts. What it reads and writes of
    MuJoCo's model and data is :class:`~slip_sim.plants.mujoco.body.MujocoBiped` (``body``)."""

    def __init__(self, biped: Biped, section: Vector, period: float, params: MujocoParameters) -> None:
        if not (math.isfinite(period) and period > 0):
            raise ValueError(f"control period {period!r} must be a finite number > 0")
        self.biped = biped
        self.params = params
        self.period = period
        self.substeps = params.substeps(period)
        self.body = MujocoBiped(biped.params, params)
        self.pinned_contact = self.body.pinned_contact
        self.xml, self.model, self.data = self.body.xml, self.body.model, self.body.data
        self._dt = self.body.dt
        self._arm_time = PIN_ARM_TIME_CONSTANTS * params.contact_time_constant
        #: the ground (flat, height 0 at the feet's centres), for the markers
        self.terrain = Terrain()
        self.reset(section)

    # state -------------------------------------------------------------------------------------
    def reset(self, section: Vector) -> None:
        """Start at the section state ``section[:7]`` (as ``BipedPlant.reset``: just after a left touchdown,
        the hip at x = 0), the left foot on the ground at rest, both shanks at their rest length."""
        state = self.biped.initial_state(np.asarray(section, dtype=float)[:7])
        body = self.body
        body.start_at(state)
        self.tick = 0
        self.t = 0.0
        self.hip_work = 0.0
        self.stance_leg: str | None = "left"
        self.swing_leg = "right"
        self.fallen = ""
        self.stride_index = 0
        self.phase_start = 0.0
        self.stride_start = (0.0, float(state[0]), 0.0)
        self.stats = ContactStats()
        self.applied = (0.0, 0.0)
        self.pending_perturbation: tuple[float, float, float] | None = None
        self._out_of_contact = 0.0
        self._touchdown_foot_x = body.foot_position("left")[0]
        self._impulse: list[float] = [0.0, 0.0, 0.0]  # x, z, time left (s)
        self._armed = False
        self._time = body.clock  # MuJoCo's clock, as it should be
        self._last_state = self.state  # at the last tick's end
        self._swing_clear = True  # (the start is in stance)
        if self.pinned_contact:
            body.set_pin("left", True)
        else:
            body.set_contact("left", True)
            body.set_contact("right", False)
        body.forward()
        self.last_section: Vector = np.array(section_values(as_state(self.state)))

    @property
    def time(self) -> float:
        return self.t

    @property
    def state(self) -> Vector:
        """The model's 10-state [x, y, alpha, phi_l, phi_r, x_dot, y_dot, alpha_dot, phi_l_dot, phi_r_dot]."""
        return self.body.state

    @property
    def y(self) -> Vector:
        """The 10-state followed by the hip work (as ``BipedPlant.y``'s first 11 entries)."""
        return np.concatenate([self.state, [self.hip_work]])

    def foot_position(self, side: str) -> tuple[float, float]:
        """(x, z) of the foot's centre (the model's point foot), m."""
        return self.body.foot_position(side)

    def observation(self) -> BipedObservation:
        return observe(self.stance_leg, self.state)

    def leg_readings(self) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
        """(lengths, rates, forces) of the (left, right) shanks from MuJoCo's sensors
        (:meth:`MujocoBiped.leg_readings <slip_sim.plants.mujoco.body.MujocoBiped.leg_readings>`)."""
        return self.body.leg_readings()

    def readings(self) -> BipedReadings:
        """The tick's measurements from MuJoCo's sensors (ideal: no noise, bias or latency), in the
        model's conventions (docs/hardware.md)."""
        return self.body.readings(self.tick)

    # perturbations -----------------------------------------------------------------------------
    def perturb(self, d_speed: float = 0.0, d_trunk_angle: float = 0.0, d_trunk_rate: float = 0.0,
                d_ground: float = 0.0) -> None:
        """At the next left touchdown add ``d_speed`` to the hip's forward speed, ``d_trunk_angle`` (rad)
        and ``d_trunk_rate`` (rad/s) to the trunk's (the thighs keep their angles and rates from the
        ground). A ground step is not modelled here (ValueError)."""
        self.pending_perturbation = self.checked_perturbation(d_speed, d_trunk_angle, d_trunk_rate, d_ground)[:3]

    def checked_perturbation(self, d_speed: float, d_trunk_angle: float, d_trunk_rate: float,
                             d_ground: float) -> tuple[float, float, float, float]:
        """The arguments of :meth:`perturb` as it stores them; ValueError for a ground step."""
        if d_ground:
            raise ValueError("d_ground: the MuJoCo plant's ground is flat (a step is not modelled)")
        return (d_speed, d_trunk_angle, d_trunk_rate, 0.0)

    # stepping ------------------------------------------------------------------------------------
    def step(self, command: tuple[float, float] | Vector) -> list[PlantEvent]:
        """Advance one control period holding ``command`` = (u_l, u_r) (clipped to the torque limit, a
        non-finite one as 0); return the gait events in it."""
        if self.fallen:
            raise RuntimeError(f"the robot has fallen ({self.fallen}); reset it first")
        body = self.body
        limit = self.params.hip_torque_limit
        u = (_clipped(float(command[0]), limit), _clipped(float(command[1]), limit))
        self.applied = u
        self.stats.peak_hip_torque = max(self.stats.peak_hip_torque, abs(u[0]), abs(u[1]))
        body.set_torques(u)
        events: list[PlantEvent] = []
        dt = self._dt
        hips = body.hip_angles()
        for _ in range(self.substeps):
            body.step()
            self.t += dt
            self._time += dt
            if not self._clock_ok():
                break  # MuJoCo reset a bad state: no contact events from the reset one (a numerical fall below)
            events += self._contact_events(dt)
        # the hip work of a held torque: u times the hip joint's travel (q = the motor's angle)
        after = body.hip_angles()
        self.hip_work += float(u[0] * (after[0] - hips[0]) + u[1] * (after[1] - hips[1]))
        self.tick += 1
        self.t = self.tick * self.period
        reason = self._fall_reason()
        if reason:
            events.append(self._fall(reason))
        return events

    def _clock_ok(self) -> bool:
        """MuJoCo's clock is where the steps put it: it resets a state whose position, velocity or
        acceleration went bad (and warns), and its clock goes back to 0."""
        clock = self.body.clock
        return math.isfinite(clock) and abs(clock - self._time) < 0.5 * self._dt

    def _fall_reason(self) -> str:
        if not self._clock_ok():
            return NUMERICAL
        state = self._last_state = self.state
        l0 = self.biped.params.leg_length
        if state[1] < self.biped.hip_floor * l0:
            return "hip too low"
        if abs(state[2]) > 0.5 * math.pi:
            return "trunk beyond 90 deg"
        for side, phi in zip(SIDES, state[3:5], strict=True):
            if not 0.0 < phi < math.pi:
                return f"{side} leg angle out of range"
        if self.t - self.phase_start > self.biped.settings.max_phase_time:
            return "phase timeout"
        return ""

    def _contact_events(self, dt: float) -> list[PlantEvent]:
        body = self.body
        events: list[PlantEvent] = []
        if self._impulse[2] > 0:
            self._accumulate_impulse(dt)
        if self.stance_leg is None and not self._swing_clear:
            # the swing foot is retracted (it passes through the ground) until it is above it in flight
            if body.foot_position(self.swing_leg)[1] > 0.0:
                self._swing_clear = True
                if not self.pinned_contact:
                    body.set_contact(self.swing_leg, True)
            return events
        if self.pinned_contact:
            if self.stance_leg is not None:
                fz = body.pin_force(self.stance_leg)[1]
                if fz > PIN_ARM_FORCE and self.t - self.phase_start >= self._arm_time:
                    self._armed = True
                elif fz < 0 and self._armed:
                    leg = self.stance_leg
                    body.set_pin(leg, False)
                    events.append(self._liftoff(leg))
            elif body.foot_position(self.swing_leg)[1] <= 0.0:
                leg = self.swing_leg
                body.set_pin(leg, True)
                self._armed = False
                events += self._touchdown(leg)
            return events
        # only the watched foot's contact is on (the other foot's swing passes through the ground)
        touching = body.touching
        if self.stance_leg is None:
            if touching:
                events += self._touchdown(self.swing_leg)
        elif touching:
            if self._out_of_contact > 0:
                self.stats.contact_breaks += 1
            self._out_of_contact = 0.0
        else:
            self._out_of_contact += dt
            if self._out_of_contact >= LIFTOFF_DEBOUNCE:
                leg = self.stance_leg
                events.append(self._liftoff(leg))
        return events

    def _accumulate_impulse(self, dt: float) -> None:
        force = self.body.foot_force(self.stance_leg or self.swing_leg)
        if force is not None:
            self._impulse[0] += force[0] * dt
            self._impulse[1] += force[1] * dt
        self._impulse[2] -= dt
        if self._impulse[2] <= 0:
            self.stats.impulses.append((self._impulse[0], self._impulse[1]))

    def _liftoff(self, leg: str) -> PlantEvent:
        self.stats.slips.append(self.foot_position(leg)[0] - self._touchdown_foot_x)
        event = PlantEvent("liftoff", self.t, self.state, leg, self.stride_index)
        self.stance_leg = None
        self.swing_leg = OTHER[leg]
        self.phase_start = self.t
        self._out_of_contact = 0.0
        self._swing_clear = False
        if not self.pinned_contact:
            self.body.set_contact(leg, False)
        return event

    def _touchdown(self, leg: str) -> list[PlantEvent]:
        events: list[PlantEvent] = []
        self.stance_leg = leg
        self.phase_start = self.t
        self._touchdown_foot_x = self.foot_position(leg)[0]
        self._impulse = [0.0, 0.0, IMPULSE_WINDOW]
        if leg == "left":  # the perturbation first: the stride event's section includes it (as BipedPlant's)
            applied = self.pending_perturbation or (0.0, 0.0, 0.0)
            if self.pending_perturbation is not None:
                self.body.kick(*self.pending_perturbation)
                self.pending_perturbation = None
            events.append(self._stride_done(applied))
        events.append(PlantEvent("touchdown", self.t, self.state, leg, self.stride_index))
        return events

    def _stride_done(self, applied: tuple[float, float, float]) -> PlantEvent:
        t0, x0, w0 = self.stride_start
        state = self.state
        section = np.array(section_values(as_state(state)))
        perturbation = applied
        event = PlantEvent("stride", self.t, state, "left", self.stride_index, section=section,
                           stride_time=self.t - t0, stride_length=float(state[0]) - x0,
                           hip_work=self.hip_work - w0, perturbation=perturbation)
        self.stride_index += 1
        self.stride_start = (self.t, float(state[0]), self.hip_work)
        self.last_section = section
        return event

    def _fall(self, reason: str) -> PlantEvent:
        phase = f"{self.stance_leg} stance" if self.stance_leg else "flight"
        self.fallen = f"{phase}: {reason}"
        # (a numerical failure: the last good state; MuJoCo has reset its own)
        return PlantEvent("fall", self.t, self.state if reason != NUMERICAL else self._last_state,
                          self.stance_leg or "", self.stride_index, self.fallen)
