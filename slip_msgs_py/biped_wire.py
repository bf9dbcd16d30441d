"""Biped messages <-> core objects. Every message is a common_interfaces type.

``/slip/joint_states`` (sensor_msgs/JointState), one per control tick, ``header.stamp`` = sim time:

=========================  ==========================  =====================  ==========================
name                       position                    velocity               effort
=========================  ==========================  =====================  ==========================
base_x                     hip x (m, world, forward)   x_dot (m/s)            0
base_z                     hip height y (m)            y_dot (m/s)            0
trunk_pitch                alpha (rad, about +y,       alpha_dot (rad/s)      0
                           leaning forward positive)
left_hip, right_hip        hip angle pi/2 - phi - alpha   its rate (rad/s)    applied hip torque u (N m,
                           (rad, thigh from the trunk                         trunk on thigh about +y),
                           axis about +y; + = leg back)                       held during the last period
left_leg, right_leg        phi (rad, foot-to-hip line  phi_dot (rad/s)        0
                           from the +x ground line,
                           counter-clockwise; > pi/2 =
                           foot ahead)
left_shank, right_shank    leg (spring) length (m)     its rate (m/s)         spring force f_s (N)
left_contact, right_contact  1.0 in stance, else 0.0   0                      0
trunk_reference            alpha_r in effect (rad)     0                      0
landing_angle_reference    phi_des in effect (rad)     0                      0
desired_speed              v_des in effect (m/s)       0                      0
=========================  ==========================  =====================  ==========================

The references travel with the state so that the real-time layer is a pure function of one message
(no cross-topic synchronisation): the simulator holds them like a robot's setpoint registers and
applies the upper layers' updates at tick boundaries.

``/slip/hip_torque_cmd``: names ``[left_hip, right_hip]``, ``effort`` = hip torques (N m), ``header.stamp``
= the stamp of the state it answers. Event topics carry the state layout above at the exact event
time plus ``event_leg`` (0 left, 1 right), ``stride_index`` and, on ``/slip/events/stride``,
``stride_time`` (s), ``stride_length`` (m), ``mean_speed`` (m/s), ``hip_work`` (J) and the perturbation
applied at this section (``perturbation_speed`` m/s, ``perturbation_trunk_angle`` rad,
``perturbation_trunk_rate`` rad/s; zeros when none): the section state in the message includes it, so
``state - perturbation`` is where the unperturbed stride map took the robot; ``ground_step`` (m, + up)
is a step put into the ground at this section's foot (the next touchdowns land on the new level).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from builtin_interfaces.msg import Time
from sensor_msgs.msg import JointState

from slip_sim.models.biped import hip_joint_angle
from slip_sim.models.terrain import TRIP_REASON
from slip_sim.shared.signals import REFERENCE_UPDATE_FIELDS, BipedObservation, BipedReferences

STATE_NAMES = (
    "base_x", "base_z", "trunk_pitch", "left_hip", "right_hip", "left_leg", "right_leg",
    "left_shank", "right_shank", "left_contact", "right_contact",
    "trunk_reference", "landing_angle_reference", "desired_speed",
)
INDEX = {name: i for i, name in enumerate(STATE_NAMES)}
COMMAND_NAMES = ("left_hip", "right_hip")
REFERENCE_NAMES = tuple(REFERENCE_UPDATE_FIELDS)
PERTURBATION_FIELDS = ("perturbation_speed", "perturbation_trunk_angle", "perturbation_trunk_rate")
#: the step put into the ground at this section's foot (m, + up; leg lengths in actuated-SLIP), 0 if none
GROUND_STEP_FIELD = "ground_step"
STRIDE_FIELDS = ("stride_time", "stride_length", "mean_speed", "hip_work", *PERTURBATION_FIELDS, GROUND_STEP_FIELD)
#: ``fall_reason`` of a fall event (the plant's reason text is also in the /diagnostics message)
FALL_REASONS = {"hip too low": 1.0, "trunk beyond 90 deg": 2.0, "left leg angle out of range": 3.0,
                "right leg angle out of range": 4.0, "phase timeout": 5.0, TRIP_REASON.split(": ")[-1]: 6.0}
LEG_CODE = {"left": 0.0, "right": 1.0}
LEG_NAME = {0: "left", 1: "right"}


class WireError(ValueError):
    """A message does not have the expected names, lengths or finite values."""


def to_time(nanoseconds: int) -> Time:
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def seconds_to_ns(t: float) -> int:
    return round(t * 1e9)


def stamp_ns(stamp: Time) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def new_message(names: Sequence[str], frame_id: str = "") -> JointState:
    """A message with ``names`` in ``frame_id``; the builders take an ``out`` made by an earlier call
    to refill instead (saves rebuilding the name list every tick)."""
    msg = JointState()
    msg.header.frame_id = frame_id
    msg.name = list(names)
    return msg


def append_fields(base: JointState, names: Sequence[str], values: Sequence[float]) -> JointState:
    """``base`` with the entries ``names`` added (position = ``values``, velocity and effort 0): an event's fields."""
    base.name = [*base.name, *names]
    base.position = [*base.position, *values]
    base.velocity = [*base.velocity, *([0.0] * len(names))]
    base.effort = [*base.effort, *([0.0] * len(names))]
    return base


@dataclass(frozen=True)
class LegReadings:
    """Shank length, rate and spring force of both legs (rest length, 0, 0 in flight)."""

    lengths: tuple[float, float]
    rates: tuple[float, float]
    forces: tuple[float, float]


def state_message(
    stamp: int, state: Sequence[float] | Any, stance_leg: str | None, legs: LegReadings,
    torques: Sequence[float], refs: BipedReferences, out: JointState | None = None,
) -> JointState:
    """The per-tick state message (``stamp`` in ns; ``state`` the 10-state of the model).

    ``out``: a message made by an earlier call to refill (saves rebuilding the name list every tick)."""
    x, y, a, pl, pr, xd, yd, ad, pld, prd = (float(v) for v in state[:10])
    msg = out if out is not None else new_message(STATE_NAMES, "world")
    msg.header.stamp = to_time(stamp)
    msg.position = [
        x, y, a, hip_joint_angle(pl, a), hip_joint_angle(pr, a), pl, pr, legs.lengths[0], legs.lengths[1],
        1.0 if stance_leg == "left" else 0.0, 1.0 if stance_leg == "right" else 0.0,
        refs.trunk_reference, refs.landing_angle, refs.desired_speed,
    ]
    msg.velocity = [xd, yd, ad, -pld - ad, -prd - ad, pld, prd, legs.rates[0], legs.rates[1], 0.0, 0.0, 0.0, 0.0, 0.0]
    msg.effort = [0.0, 0.0, 0.0, float(torques[0]), float(torques[1]), 0.0, 0.0, legs.forces[0], legs.forces[1],
                  0.0, 0.0, 0.0, 0.0, 0.0]
    return msg


def _check_layout(msg: JointState, names: Sequence[str], what: str) -> None:
    if tuple(msg.name[: len(names)]) != tuple(names):
        raise WireError(f"{what}: expected joint names {list(names)}, got {list(msg.name)[:20]}")
    n = len(names)
    if len(msg.position) < n or len(msg.velocity) < n:
        raise WireError(f"{what}: position/velocity shorter than the {n} names")
    if not all(map(math.isfinite, msg.position[:n])) or not all(map(math.isfinite, msg.velocity[:n])):
        raise WireError(f"{what}: a position or velocity is NaN or infinite")


def observation_from(msg: JointState) -> tuple[BipedObservation, BipedReferences]:
    """What the real-time layer needs, straight from one state message (no arithmetic: exact)."""
    _check_layout(msg, STATE_NAMES, "joint_states")
    p, v = msg.position, msg.velocity
    left, right = p[INDEX["left_contact"]] > 0.5, p[INDEX["right_contact"]] > 0.5
    stance = "left" if left else ("right" if right else None)
    obs = BipedObservation(
        stance, float(p[2]), float(v[2]), float(p[5]), float(v[5]), float(p[6]), float(v[6]), float(v[0])
    )
    refs = BipedReferences(float(p[11]), float(p[12]), float(p[13]))
    return obs, refs


def applied_torques(msg: JointState) -> tuple[float, float]:
    """The hip torques (N m) applied over the tick before a state message's stamp (its hips' ``effort``)."""
    return float(msg.effort[INDEX["left_hip"]]), float(msg.effort[INDEX["right_hip"]])


def state_from(msg: JointState) -> list[float]:
    """The model's 10-state from a state or event message."""
    _check_layout(msg, STATE_NAMES, "state")
    p, v = msg.position, msg.velocity
    return [float(p[0]), float(p[1]), float(p[2]), float(p[5]), float(p[6]),
            float(v[0]), float(v[1]), float(v[2]), float(v[5]), float(v[6])]


def command_message(stamp: Time, torques: Sequence[float], out: JointState | None = None) -> JointState:
    """A hip-torque command answering the state stamped ``stamp`` (``out``: a message to refill)."""
    msg = out if out is not None else new_message(COMMAND_NAMES)
    msg.header.stamp = stamp
    msg.effort = [float(torques[0]), float(torques[1])]
    return msg


def command_from(msg: JointState) -> tuple[int, float, float]:
    """(stamp ns, u_l, u_r); raises :class:`WireError` for wrong names/lengths or non-finite values."""
    if list(msg.name) != list(COMMAND_NAMES):
        raise WireError(f"hip_torque_cmd: expected names {list(COMMAND_NAMES)}, got {list(msg.name)}")
    if len(msg.effort) != 2:
        raise WireError(f"hip_torque_cmd: expected 2 efforts, got {len(msg.effort)}")
    u_l, u_r = float(msg.effort[0]), float(msg.effort[1])
    if not (math.isfinite(u_l) and math.isfinite(u_r)):
        raise WireError(f"hip_torque_cmd: non-finite torque ({u_l}, {u_r})")
    return stamp_ns(msg.header.stamp), u_l, u_r


def event_message(
    base: JointState, leg: str, stride_index: int, extras: Mapping[str, float] | None = None
) -> JointState:
    """An event: the state layout of ``base`` plus event_leg, stride_index and ``extras``."""
    names = ["event_leg", "stride_index", *(extras or {})]
    values = [LEG_CODE.get(leg, -1.0), float(stride_index), *(float(v) for v in (extras or {}).values())]
    return append_fields(base, names, values)


def event_fields(msg: JointState, required: Sequence[str] = ()) -> dict[str, float]:
    """The extra entries of an event message by name; :class:`WireError` if one of ``required`` is
    missing or not finite."""
    n = len(STATE_NAMES)
    fields = {name: float(value) for name, value in zip(msg.name[n:], msg.position[n:], strict=False)}
    for name in required:
        if name not in fields or not math.isfinite(fields[name]):
            raise WireError(f"event: {name!r} is missing or not finite")
    return fields


def fall_reason_from(msg: JointState) -> str:
    """A fall event's reason (a :data:`FALL_REASONS` text) from its ``fall_reason`` code; '' if it has none
    or an unknown one."""
    code = event_fields(msg).get("fall_reason")
    return next((text for text, value in FALL_REASONS.items() if value == code), "")


def reference_update(stamp: Time, values: Mapping[str, float]) -> JointState:
    """An upper layer's reference update, stamped with the event it answers."""
    unknown = [k for k in values if k not in REFERENCE_NAMES]
    if unknown:
        raise WireError(f"unknown reference(s) {unknown}; allowed {list(REFERENCE_NAMES)}")
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(values)
    msg.position = [float(v) for v in values.values()]
    return msg


def stride_fields(stride_time: float, stride_length: float, mean_speed: float, hip_work: float,
                  perturbation: Sequence[float] = (0.0, 0.0, 0.0), ground_step: float = 0.0) -> dict[str, float]:
    """The extra fields of a stride event message (:data:`STRIDE_FIELDS`)."""
    return {"stride_time": stride_time, "stride_length": stride_length, "mean_speed": mean_speed,
            "hip_work": hip_work, **dict(zip(PERTURBATION_FIELDS, perturbation, strict=True)),
            GROUND_STEP_FIELD: ground_step}


def references_from(msg: JointState) -> dict[str, float]:
    """Validated reference values from an update message."""
    if len(msg.name) != len(msg.position):
        raise WireError("reference update: names and positions differ in length")
    out: dict[str, float] = {}
    for name, value in zip(msg.name, msg.position, strict=True):
        if name not in REFERENCE_NAMES:
            raise WireError(f"reference update: unknown reference {name!r}")
        if not math.isfinite(value):
            raise WireError(f"reference update: {name}={value} is not finite")
        out[name] = float(value)
    return out
