"""The biped's MuJoCo model and data in the model's terms, with no gait logic: the 10-state read and
written through the joints, the feet, MuJoCo's sensors as a tick's readings, the hip motors, the pins of
``model`` contact and the feet's contacts and forces. :class:`~slip_sim.plants.mujoco.plant.MujocoBipedPlant`
makes the tick plant (steps, gait events, falls) of it."""

from __future__ import annotations

import math

import mujoco  # type: ignore[import-untyped]
import numpy as np

from slip_sim.models.biped import BipedParameters
from slip_sim.models.common import Vector
from slip_sim.plants.mujoco.mjcf import SIDES, biped_mjcf
from slip_sim.plants.mujoco.params import MujocoParameters
from slip_sim.shared.signals import BipedReadings

#: the ``efc_type`` of an equality constraint's rows (the pins of ``contact: model``)
EQUALITY = mujoco.mjtConstraint.mjCNSTR_EQUALITY
JOINTS = ("root_x", "root_z", "pitch", "left_hip", "right_hip", "left_shank", "right_shank")


class MujocoBiped:
    """The MJCF of ``biped`` (the model's parameters) with ``params``, loaded: ``model``, ``data`` and the
    addresses of its joints, feet, pins and sensors."""

    def __init__(self, biped: BipedParameters, params: MujocoParameters) -> None:
        self.leg_length = biped.leg_length
        self.pinned_contact = params.contact == "model"
        self.xml = biped_mjcf(biped, params)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        joint = {name: m.joint(name) for name in JOINTS}
        self._qpos = {name: int(j.qposadr[0]) for name, j in joint.items()}
        self._dof = {name: int(j.dofadr[0]) for name, j in joint.items()}
        self._foot_body = {side: m.body(f"{side}_foot").id for side in SIDES}
        self._foot_geom = {side: m.geom(f"{side}_foot").id for side in SIDES}
        self._pin = {side: m.equality(f"{side}_pin").id for side in SIDES} if self.pinned_contact else {}
        self.dt = float(m.opt.timestep)
        #: each sensor's first index in ``data.sensordata``
        self._at = {m.sensor(i).name: int(m.sensor_adr[i]) for i in range(m.nsensor)}
        self._fresh = True

    # the state ------------------------------------------------------------------------------------
    def start_at(self, state: Vector) -> None:
        """MuJoCo's data reset to the model's 10-state ``state`` with the left foot at rest on the ground:
        its shank compresses at the hip's speed along the leg (the other shank at rest)."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        x, yy, alpha, phi_l, phi_r, xd, yd, ad, pld, prd = (float(v) for v in state)
        q, v = self._qpos, self._dof
        d.qpos[q["root_x"]], d.qpos[q["root_z"]], d.qpos[q["pitch"]] = x, yy, alpha
        d.qpos[q["left_hip"]] = 0.5 * math.pi - phi_l - alpha
        d.qpos[q["right_hip"]] = 0.5 * math.pi - phi_r - alpha
        d.qvel[v["root_x"]], d.qvel[v["root_z"]], d.qvel[v["pitch"]] = xd, yd, ad
        d.qvel[v["left_hip"]], d.qvel[v["right_hip"]] = -pld - ad, -prd - ad
        d.qvel[v["left_shank"]] = -(xd * math.cos(phi_l) + yd * math.sin(phi_l))
        self.forward()

    def forward(self) -> None:
        """MuJoCo's derived quantities (contacts, sensors) of the state as it is now."""
        mujoco.mj_forward(self.model, self.data)
        self._fresh = True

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

    def foot_position(self, side: str) -> tuple[float, float]:
        """(x, z) of the foot's centre (the model's point foot), m."""
        p = self.data.xpos[self._foot_body[side]]
        return float(p[0]), float(p[2])

    def hip_angles(self) -> tuple[float, float]:
        """The (left, right) hip motors' angles, rad."""
        d, q = self.data, self._qpos
        return float(d.qpos[q["left_hip"]]), float(d.qpos[q["right_hip"]])

    def kick(self, d_speed: float, d_trunk_angle: float, d_trunk_rate: float) -> None:
        """Add ``d_speed`` to the hip's forward speed, ``d_trunk_angle`` (rad) and ``d_trunk_rate`` (rad/s)
        to the trunk's; the thighs keep their angles and rates from the ground."""
        d, q, v = self.data, self._qpos, self._dof
        d.qvel[v["root_x"]] += d_speed
        d.qpos[q["pitch"]] += d_trunk_angle
        d.qvel[v["pitch"]] += d_trunk_rate
        for side in SIDES:
            d.qpos[q[f"{side}_hip"]] -= d_trunk_angle
            d.qvel[v[f"{side}_hip"]] -= d_trunk_rate
        self.forward()

    # stepping ---------------------------------------------------------------------------------------
    def set_torques(self, torques: tuple[float, float]) -> None:
        """The (left, right) hip motors' torques for the steps to come, N m."""
        self.data.ctrl[0], self.data.ctrl[1] = torques

    def step(self) -> None:
        """One MuJoCo step as ``mj_step2`` then ``mj_step1``: the positions, velocities, contacts and their
        sensors are this step's (the acceleration stage's sensors are brought up to date when read)."""
        mujoco.mj_step2(self.model, self.data)
        mujoco.mj_step1(self.model, self.data)
        self._fresh = False

    @property
    def clock(self) -> float:
        """MuJoCo's own time (it goes back to 0 when MuJoCo resets a state that went bad)."""
        return float(self.data.time)

    # sensors ----------------------------------------------------------------------------------------
    def _sensor_data(self) -> list[float]:
        """MuJoCo's sensor readings of the state now (index them with ``self._at``): the acceleration
        stage (accelerometer, forces) is computed for it first if a step left it behind."""
        if not self._fresh:
            mujoco.mj_forwardSkip(self.model, self.data, mujoco.mjtStage.mjSTAGE_VEL, 0)
            self._fresh = True
        values: list[float] = self.data.sensordata.tolist()
        return values

    def leg_readings(self) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
        """(lengths, rates, forces) of the (left, right) shanks from MuJoCo's sensors: the leg length is
        l0 minus the shank's compression; the force along the leg (+ compressing) is minus the foot
        sensor's z (the shank's force on the foot, in the foot's frame whose z points up the leg)."""
        return self._legs(self._sensor_data())

    def _legs(self, s: list[float]) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
        l0, at = self.leg_length, self._at
        return ((l0 - s[at["left_shank_pos"]], l0 - s[at["right_shank_pos"]]),
                (-s[at["left_shank_vel"]], -s[at["right_shank_vel"]]),
                (-s[at["left_foot_force"] + 2], -s[at["right_foot_force"] + 2]))

    def readings(self, tick: int) -> BipedReadings:
        """Tick ``tick``'s measurements from MuJoCo's sensors (ideal: no noise, bias or latency), in the
        model's conventions (docs/hardware.md): hip encoders, IMU (its orientation as (x, y, z, w)), the
        legs' compression force, length and rate, and the hip torques applied over the last tick."""
        s, at = self._sensor_data(), self._at
        quat, accel = at["imu_quat"], at["imu_accel"]
        lengths, rates, forces = self._legs(s)
        return BipedReadings(
            tick, (s[at["left_hip_pos"]], s[at["right_hip_pos"]]), (s[at["left_hip_vel"]], s[at["right_hip_vel"]]),
            (s[quat + 1], s[quat + 2], s[quat + 3], s[quat]), s[at["imu_gyro"] + 1], (s[accel], s[accel + 2]),
            forces, lengths, rates, (s[at["left_hip_effort"]], s[at["right_hip_effort"]]))

    # contact ----------------------------------------------------------------------------------------
    def set_pin(self, side: str, on: bool) -> None:
        """``model`` contact: pin the foot where its centre is now (on; it acts from the next step on), or
        release it."""
        pin = self._pin[side]
        if on:
            self.model.eq_data[pin, 3:6] = self.data.xpos[self._foot_body[side]]
        self.data.eq_active[pin] = 1 if on else 0

    def pin_force(self, side: str) -> tuple[float, float]:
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

    def set_contact(self, side: str, on: bool) -> None:
        """``physical`` contact: the foot's sphere touches the ground (on) or passes through it (the swing)."""
        geom = self._foot_geom[side]
        self.model.geom_contype[geom] = self.model.geom_conaffinity[geom] = 1 if on else 0

    @property
    def touching(self) -> bool:
        """``physical`` contact: MuJoCo has a contact (only the watched foot's sphere has contact on)."""
        return bool(self.data.ncon > 0)

    def contact_force(self, side: str) -> tuple[float, float] | None:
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

    def foot_force(self, side: str) -> tuple[float, float] | None:
        """The ground's (or the pin's) force on a foot, None while it has none."""
        if self.pinned_contact:
            return self.pin_force(side) if self.data.eq_active[self._pin[side]] else None
        return self.contact_force(side)
