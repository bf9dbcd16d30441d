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

import mujoco  # type: ignore[import-untyped]
import numpy as np

from slip_sim.models.biped import Biped, observe, section_values
from slip_sim.models.common import Vector, as_state
from slip_sim.models.terrain import Terrain
from slip_sim.plants.mujoco.mjcf import SIDES, biped_mjcf
from slip_sim.plants.mujoco.params import MujocoParameters
from slip_sim.runtime.biped_plant import PlantEvent
from slip_sim.shared.signals import BipedObservation, BipedReadings

#: the ``efc_type`` of an equality constraint's rows (the pins of ``contact: model``)
EQUALITY = mujoco.mjtConstraint.mjCNSTR_EQUALITY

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
    """The biped of ``biped`` (its parameters; its controller is not used) in MuJoCo with ``params``.

    Large because it is the tick plant interface (reset, step, state, readings, perturb: what
    :class:`~slip_sim.runtime.biped_plant.BipedPlant` offers) over one MuJoCo model, and the hybrid events the
    control side and the analysis expect (touchdown, liftoff, stride, fall) come from MuJoCo's contacts: the
    pins of ``model`` contact, the forces and impulses of both contact modes and the fall checks share the
    model's data and the plant's per-leg contact state. The MJCF and the ``mujoco:`` section are in
    :mod:`~slip_sim.plants.mujoco.mjcf` and :mod:`~slip_sim.plants.mujoco.params`."""

    def __init__(self, biped: Biped, section: Vector, period: float, params: MujocoParameters) -> None:
        if not (math.isfinite(period) and period > 0):
            raise ValueError(f"control period {period!r} must be a finite number > 0")
        self.biped = biped
        self.params = params
        self.period = period
        self.substeps = params.substeps(period)
        self.pinned_contact = params.contact == "model"
        self.xml = biped_mjcf(biped.params, params)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        joint = {name: m.joint(name) for name in ("root_x", "root_z", "pitch", "left_hip", "right_hip",
                                                  "left_shank", "right_shank")}
        self._qpos = {name: int(j.qposadr[0]) for name, j in joint.items()}
        self._dof = {name: int(j.dofadr[0]) for name, j in joint.items()}
        self._foot_body = {side: m.body(f"{side}_foot").id for side in SIDES}
        self._foot_geom = {side: m.geom(f"{side}_foot").id for side in SIDES}
        self._pin = {side: m.equality(f"{side}_pin").id for side in SIDES} if self.pinned_contact else {}
        self._dt = float(m.opt.timestep)
        self._arm_time = PIN_ARM_TIME_CONSTANTS * params.contact_time_constant
        #: the ground (flat, height 0 at the feet's centres), for the markers
        self.terrain = Terrain()
        #: each sensor's first index in ``data.sensordata``
        self._at = {m.sensor(i).name: int(m.sensor_adr[i]) for i in range(m.nsensor)}
        self.reset(section)

    # state -------------------------------------------------------------------------------------
    def reset(self, section: Vector) -> None:
        """Start at the section state ``section[:7]`` (as ``BipedPlant.reset``: just after a left touchdown,
        the hip at x = 0), the left foot on the ground at rest, both shanks at their rest length."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        state = self.biped.initial_state(np.asarray(section, dtype=float)[:7])
        x, yy, alpha, phi_l, phi_r, xd, yd, ad, pld, prd = (float(v) for v in state)
        q, v = self._qpos, self._dof
        d.qpos[q["root_x"]], d.qpos[q["root_z"]], d.qpos[q["pitch"]] = x, yy, alpha
        d.qpos[q["left_hip"]] = 0.5 * math.pi - phi_l - alpha
        d.qpos[q["right_hip"]] = 0.5 * math.pi - phi_r - alpha
        d.qvel[v["root_x"]], d.qvel[v["root_z"]], d.qvel[v["pitch"]] = xd, yd, ad
        d.qvel[v["left_hip"]], d.qvel[v["right_hip"]] = -pld - ad, -prd - ad
        # the left foot at rest on the ground: the shank compresses at the hip's speed along the leg
        d.qvel[v["left_shank"]] = -(xd * math.cos(phi_l) + yd * math.sin(phi_l))
        mujoco.mj_forward(m, d)
        self.tick = 0
        self.t = 0.0
        self.hip_work = 0.0
        self.stance_leg: str | None = "left"
        self.swing_leg = "right"
        self.fallen = ""
        self.stride_index = 0
        self.phase_start = 0.0
        self.stride_start = (0.0, x, 0.0)
        self.stats = ContactStats()
        self.applied = (0.0, 0.0)
        self.pending_perturbation: tuple[float, float, float] | None = None
        self._out_of_contact = 0.0
        self._touchdown_foot_x = self.foot_position("left")[0]
        self._impulse: list[float] = [0.0, 0.0, 0.0]  # x, z, time left (s)
        self._armed = False
        self._time = float(d.time)  # MuJoCo's clock, as it should be
        self._last_state = self.state  # at the last tick's end
        self._fresh = True
        self._swing_clear = True  # (the start is in stance)
        if self.pinned_contact:
            self._pin_at("left")
        else:
            self._set_contact("left", True)
            self._set_contact("right", False)
        mujoco.mj_forward(m, d)
        self.last_section: Vector = np.array(section_values(as_state(self.state)))

    @property
    def time(self) -> float:
        return self.t

    @property
    def state(self) -> Vector:
        """The model's 10-state [x, y, alpha, phi_l, phi_r, x_dot, y_dot, alpha_dot, phi_l_dot, phi_r_dot]."""
        q, v = self.data.qpos.tolist(), self.data.qvel.tolist()
        i, j = self._qpos, self._dof
        alpha, ad = q[i["pitch"]], v[j["pitch"]]
        return np.array([
            q[i["root_x"]], q[i["root_z"]], alpha,
            0.5 * math.pi - q[i["left_hip"]] - alpha, 0.5 * math.pi - q[i["right_hip"]] - alpha,
            v[j["root_x"]], v[j["root_z"]], ad, -v[j["left_hip"]] - ad, -v[j["right_hip"]] - ad,
        ])

    @property
    def y(self) -> Vector:
        """The 10-state followed by the hip work (as ``BipedPlant.y``'s first 11 entries)."""
        return np.concatenate([self.state, [self.hip_work]])

    def foot_position(self, side: str) -> tuple[float, float]:
        """(x, z) of the foot's centre (the model's point foot), m."""
        p = self.data.xpos[self._foot_body[side]]
        return float(p[0]), float(p[2])

    def observation(self) -> BipedObservation:
        return observe(self.stance_leg, self.state)

    def _refresh(self) -> None:
        """The acceleration stage (and its sensors: accelerometer, forces) of the state now; after a
        tick it is its last step's."""
        if not self._fresh:
            mujoco.mj_forwardSkip(self.model, self.data, mujoco.mjtStage.mjSTAGE_VEL, 0)
            self._fresh = True

    def _sensor_data(self) -> list[float]:
        """MuJoCo's sensor readings of the state now (index them with ``self._at``)."""
        self._refresh()
        values: list[float] = self.data.sensordata.tolist()
        return values

    def leg_readings(self) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
        """(lengths, rates, forces) of the (left, right) shanks from MuJoCo's sensors: the leg length is
        l0 minus the shank's compression; the force along the leg (+ compressing) is minus the foot
        sensor's z (the shank's force on the foot, in the foot's frame whose z points up the leg)."""
        return self._legs(self._sensor_data())

    def _legs(self, s: list[float]) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
        l0, at = self.biped.params.leg_length, self._at
        return ((l0 - s[at["left_shank_pos"]], l0 - s[at["right_shank_pos"]]),
                (-s[at["left_shank_vel"]], -s[at["right_shank_vel"]]),
                (-s[at["left_foot_force"] + 2], -s[at["right_foot_force"] + 2]))

    def readings(self) -> BipedReadings:
        """The tick's measurements from MuJoCo's sensors (ideal: no noise, bias or latency), in the
        model's conventions (docs/hardware.md): hip encoders, IMU (its orientation as (x, y, z, w)), the
        legs' compression force, length and rate, and the hip torques applied over the last tick."""
        s, at = self._sensor_data(), self._at
        quat, accel = at["imu_quat"], at["imu_accel"]
        lengths, rates, forces = self._legs(s)
        return BipedReadings(
            self.tick, (s[at["left_hip_pos"]], s[at["right_hip_pos"]]), (s[at["left_hip_vel"]], s[at["right_hip_vel"]]),
            (s[quat + 1], s[quat + 2], s[quat + 3], s[quat]), s[at["imu_gyro"] + 1], (s[accel], s[accel + 2]),
            forces, lengths, rates, (s[at["left_hip_effort"]], s[at["right_hip_effort"]]))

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

    def _apply_perturbation(self, d_speed: float, d_trunk_angle: float, d_trunk_rate: float) -> None:
        d, q, v = self.data, self._qpos, self._dof
        d.qvel[v["root_x"]] += d_speed
        d.qpos[q["pitch"]] += d_trunk_angle
        d.qvel[v["pitch"]] += d_trunk_rate
        for side in SIDES:
            d.qpos[q[f"{side}_hip"]] -= d_trunk_angle
            d.qvel[v[f"{side}_hip"]] -= d_trunk_rate
        mujoco.mj_forward(self.model, d)

    # contact -------------------------------------------------------------------------------------
    def _pin_at(self, side: str) -> None:
        """Pin the foot where its centre is now (it acts from the next step on)."""
        pin = self._pin[side]
        self.model.eq_data[pin, 3:6] = self.data.xpos[self._foot_body[side]]
        self.data.eq_active[pin] = 1
        self._armed = False

    def _pin_force(self, side: str) -> tuple[float, float]:
        """The pin's force on the foot (x, z), N (0, 0 while it is off)."""
        d, pin = self.data, self._pin[side]
        # MuJoCo puts the equality rows first; one pin is active at a time, so its three rows are 0-2 (checked;
        # otherwise searched: the search over every row cost 20 us of the tick's ~100 us, 2026-12-22)
        if (d.nefc >= 3 and d.efc_type[0] == EQUALITY and d.efc_type[2] == EQUALITY and d.efc_id[0] == pin
                and d.efc_id[2] == pin):
            return float(d.efc_force[0]), float(d.efc_force[2])
        rows = np.nonzero((d.efc_type[:d.nefc] == EQUALITY) & (d.efc_id[:d.nefc] == pin))[0]
        if len(rows) != 3:
            return 0.0, 0.0
        return float(d.efc_force[rows[0]]), float(d.efc_force[rows[2]])

    def _contact_force(self, side: str) -> tuple[float, float] | None:
        """The ground's force on the foot (x, z) in world axes, None while the sphere has no contact."""
        d, geom = self.data, self._foot_geom[side]
        total: np.ndarray | None = None
        wrench = np.zeros(6)
        for i in range(d.ncon):
            contact = d.contact[i]
            if geom not in (contact.geom1, contact.geom2):
                continue
            mujoco.mj_contactForce(self.model, d, i, wrench)
            world = contact.frame.reshape(3, 3).T @ wrench[:3]  # on geom2, from geom1
            if contact.geom1 == geom:
                world = -world
            total = world if total is None else total + world
        return None if total is None else (float(total[0]), float(total[2]))

    def _foot_force(self, side: str) -> tuple[float, float] | None:
        """The ground's (or the pin's) force on a foot, None while it has none."""
        if self.pinned_contact:
            return self._pin_force(side) if self.data.eq_active[self._pin[side]] else None
        return self._contact_force(side)

    # stepping ------------------------------------------------------------------------------------
    def step(self, command: tuple[float, float] | Vector) -> list[PlantEvent]:
        """Advance one control period holding ``command`` = (u_l, u_r) (clipped to the torque limit, a
        non-finite one as 0); return the gait events in it."""
        if self.fallen:
            raise RuntimeError(f"the robot has fallen ({self.fallen}); reset it first")
        m, d = self.model, self.data
        limit = self.params.hip_torque_limit
        u = (_clipped(float(command[0]), limit), _clipped(float(command[1]), limit))
        self.applied = u
        self.stats.peak_hip_torque = max(self.stats.peak_hip_torque, abs(u[0]), abs(u[1]))
        d.ctrl[0], d.ctrl[1] = u
        events: list[PlantEvent] = []
        dt = self._dt
        left_hip, right_hip = self._qpos["left_hip"], self._qpos["right_hip"]
        hips = d.qpos[left_hip], d.qpos[right_hip]
        for _ in range(self.substeps):
            # step2 then step1: the positions, velocities, contacts and their sensors are this step's
            mujoco.mj_step2(m, d)
            mujoco.mj_step1(m, d)
            self.t += dt
            self._time += dt
            if not (math.isfinite(d.time) and abs(d.time - self._time) < 0.5 * dt):
                break  # MuJoCo reset a bad state: no contact events from the reset one (a numerical fall below)
            events += self._contact_events(dt)
        # the hip work of a held torque: u times the hip joint's travel (q = the motor's angle)
        self.hip_work += float(u[0] * (d.qpos[left_hip] - hips[0]) + u[1] * (d.qpos[right_hip] - hips[1]))
        self._fresh = False  # the acceleration-stage sensors are the last step's (see readings())
        self.tick += 1
        self.t = self.tick * self.period
        reason = self._fall_reason()
        if reason:
            events.append(self._fall(reason))
        return events

    def _fall_reason(self) -> str:
        d = self.data
        # MuJoCo resets a state whose position, velocity or acceleration went bad (and warns): its clock
        # goes back to 0
        if not (math.isfinite(d.time) and abs(d.time - self._time) < 0.5 * self._dt):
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

    def _set_contact(self, side: str, on: bool) -> None:
        """Physical contact: the foot's sphere touches the ground (on) or passes through it (the swing)."""
        geom = self._foot_geom[side]
        self.model.geom_contype[geom] = self.model.geom_conaffinity[geom] = 1 if on else 0

    def _contact_events(self, dt: float) -> list[PlantEvent]:
        d = self.data
        events: list[PlantEvent] = []
        if self._impulse[2] > 0:
            self._accumulate_impulse(dt)
        if self.stance_leg is None and not self._swing_clear:
            # the swing foot is retracted (it passes through the ground) until it is above it in flight
            if d.xpos[self._foot_body[self.swing_leg], 2] > 0.0:
                self._swing_clear = True
                if not self.pinned_contact:
                    self._set_contact(self.swing_leg, True)
            return events
        if self.pinned_contact:
            if self.stance_leg is not None:
                fz = self._pin_force(self.stance_leg)[1]
                if fz > PIN_ARM_FORCE and self.t - self.phase_start >= self._arm_time:
                    self._armed = True
                elif fz < 0 and self._armed:
                    leg = self.stance_leg
                    d.eq_active[self._pin[leg]] = 0
                    events.append(self._liftoff(leg))
            elif d.xpos[self._foot_body[self.swing_leg], 2] <= 0.0:
                leg = self.swing_leg
                self._pin_at(leg)
                events += self._touchdown(leg)
            return events
        # only the watched foot's contact is on (the other foot's swing passes through the ground)
        touching = d.ncon > 0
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
        force = self._foot_force(self.stance_leg or self.swing_leg)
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
            self._set_contact(leg, False)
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
                self._apply_perturbation(*self.pending_perturbation)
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
