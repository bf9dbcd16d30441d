"""The signals that cross between a plant and its controller: the observations the laws read, the
references they track, the sensor readings of a robot. Plain dataclasses and constants, radians and SI;
shared by the plants (``slip_sim.models``, ``slip_sim.runtime``), the control side (``slip_control``) and
the wire schema (``slip_msgs_py``), and importing none of them."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

#: The stance leg as the scalar law functions take it: NO_LEG in flight, else LEFT or RIGHT, which are
#: the positions of phi_l and phi_r in the biped's state (``slip_sim.models.biped`` indexes with them).
NO_LEG, LEFT, RIGHT = 0, 3, 4
STANCE_CODES = {None: NO_LEG, "left": LEFT, "right": RIGHT}

#: The scalar law functions' observation (alpha, alpha_dot, phi_l, phi_l_dot, phi_r, phi_r_dot, x_dot) and
#: references (alpha_r, phi_des, v_des), in the field order of BipedObservation and BipedReferences.
Observation = tuple[float, float, float, float, float, float, float]
References = tuple[float, float, float]


@dataclass
class BipedReferences:
    """The references the real-time layer tracks (radians, m/s)."""

    trunk_reference: float  # alpha_r, clockwise from vertical
    landing_angle: float  # phi_des, counter-clockwise from +x
    desired_speed: float = 0.0  # v_des


#: the keys of a reference update (what an upper layer sends) -> the :class:`BipedReferences` field each sets
REFERENCE_UPDATE_FIELDS = {"trunk_reference": "trunk_reference", "landing_angle_reference": "landing_angle",
                           "desired_speed": "desired_speed"}


@dataclass(frozen=True)
class BipedObservation:
    """What the real-time layer measures (radians, rad/s, m/s): the robot's joint and IMU state."""

    stance_leg: str | None  # "left", "right", or None in flight
    alpha: float  # trunk angle, clockwise from vertical
    alpha_dot: float
    phi_l: float  # left leg angle, counter-clockwise from +x
    phi_l_dot: float
    phi_r: float  # right leg angle
    phi_r_dot: float
    x_dot: float  # forward hip speed


@dataclass(frozen=True)
class StanceObservation:
    """What a stance law may measure (radians, rad/s)."""

    trunk_angle: float  # alpha, clockwise from vertical
    trunk_rate: float  # alpha_dot
    stance_angle: float  # phi = alpha - theta + 90 deg, trunk relative to the leg
    stance_rate: float  # phi_dot


@dataclass(frozen=True)
class OneLegObservation:
    """What the real-time layer of a one-leg model sees (one state message), radians and rad/s.

    ``leg_angle`` is theta, the leg's angle from the ground ahead of the hip (beta at touchdown,
    90 deg with the leg vertical): in stance the actual one, in flight the landing angle in effect.
    ``trunk_angle``/``trunk_rate`` are 0 for actuated-SLIP (no trunk)."""

    in_stance: bool
    trunk_angle: float
    trunk_rate: float
    leg_angle: float
    leg_rate: float


def quaternion_pitch(q: tuple[float, float, float, float]) -> float:
    """The pitch about +y of an orientation (x, y, z, w): exact for a pure pitch (to rounding, and
    beyond 90 deg), the Tait-Bryan pitch otherwise."""
    x, y, z, w = q
    return math.atan2(2.0 * (w * y - x * z), 1.0 - 2.0 * (y * y + x * x))


@dataclass(frozen=True)
class BipedReadings:
    """One tick of sensor readings (the model's conventions, SI and rad)."""

    stamp: int  # the tick the readings describe (latency: older than the tick they arrive at)
    hip_angles: tuple[float, float]  # q_l, q_r (rad)
    hip_rates: tuple[float, float]  # (rad/s)
    orientation: tuple[float, float, float, float]  # the IMU's attitude output, quaternion (x, y, z, w)
    pitch_rate: float  # gyro (rad/s)
    specific_force: tuple[float, float]  # accelerometer, trunk frame (forward, up), m/s^2
    foot_forces: tuple[float, float]  # N along each leg, 0 off the ground
    leg_lengths: tuple[float, float]  # m
    leg_rates: tuple[float, float]  # m/s
    hip_efforts: tuple[float, float] = (0.0, 0.0)  # N m, applied over the tick before ``stamp``

    @property
    def pitch(self) -> float:
        """alpha from the IMU's attitude output (rad): computed from the quaternion the IMU sends, so a
        reading that went through a ROS message is the same bit for bit."""
        return quaternion_pitch(self.orientation)




class BipedControl(Protocol):
    """What the biped's stride map asks of its controller (``slip_control.laws.biped.LayeredController``
    is one): torques from an observation, the event and stride reactions, and its memory (the section's
    entries after the 7 physical ones)."""

    def torques(self, obs: BipedObservation) -> tuple[float, float]: ...

    def on_touchdown(self, leg: str, x_dot: float) -> None: ...

    def on_liftoff(self, leg: str, x_dot: float) -> None: ...

    def on_stride(self, mean_speed: float) -> None: ...

    def memory_names(self) -> tuple[str, ...]: ...

    def memory(self) -> list[float]: ...

    def set_memory(self, values: Sequence[float]) -> None: ...


class TrunkSlipControl(Protocol):
    """What the Trunk-SLIP stride map asks of its controller (``slip_control.laws.trunk_slip
    .TrunkSlipController`` is one): the stance hip torque and the leg reset's landing angle."""

    def stance_torque(self, obs: StanceObservation) -> float: ...

    def landing_angle(self, trunk_angle: float) -> float: ...
