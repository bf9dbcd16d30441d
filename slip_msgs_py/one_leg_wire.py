"""One-leg model (Trunk-SLIP, actuated-SLIP) messages <-> core objects. common_interfaces only.

Same topics as the biped (:mod:`slip_msgs_py.topics`), with the one-leg layouts below; REP-103: x
forward, z up, pitch about +y (leaning forward positive). Units are the model's: SI for Trunk-SLIP,
dimensionless for actuated-SLIP (lengths in l0, times in sqrt(l0/g), torques in m g l0; stamps and
``/clock`` carry the dimensionless time).

``/slip/joint_states`` (sensor_msgs/JointState), one per control tick, ``header.stamp`` = sim time:

============  ===========================================  =======================  =======================
name          position                                     velocity                 effort
============  ===========================================  =======================  =======================
base_x        CoM x (Trunk-SLIP) / point mass x            x_dot                    0
base_z        CoM height / point mass height               z_dot                    0
trunk_pitch   alpha (rad, Trunk-SLIP only)                 alpha_dot (rad/s)        0
hip           theta - alpha - pi/2 (rad, leg from the      its rate                 stance hip torque tau
              trunk axis about +y; + = leg back)                                    commanded for the last
                                                                                    period (trunk on leg)
leg_angle     theta (rad, leg from the ground ahead of     theta_dot                0
              the hip: beta at touchdown, pi/2 vertical);
              in flight the landing angle in effect
leg_length    spring length (rest length in flight)        its rate                 spring force (leg axis)
contact       1.0 in stance, else 0.0                      0                        0
============  ===========================================  =======================  =======================

``/slip/hip_torque_cmd``: names ``[hip, landing_angle]``; ``effort[0]`` = tau (stance hip torque,
applied while in stance), ``position[1]`` = beta (landing angle for the coming touchdown, rad, in
(0, pi)); the other entries 0; ``header.stamp`` = the stamp of the state it answers.

Event topics carry the state layout at the exact event time plus ``stride_index`` and, on
``/slip/events/stride``, ``stride_time``, ``stride_length``, ``mean_speed``, ``hip_work`` and the
perturbation applied at this section (``perturbation_speed``, ``perturbation_trunk_angle`` rad,
``perturbation_trunk_rate`` rad/s; zeros when none; the state includes it), and ``ground_step`` (leg
lengths or m, + up), a step put into the ground at this section's foot.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from builtin_interfaces.msg import Time
from sensor_msgs.msg import JointState

from slip_msgs_py.biped_wire import (
    GROUND_STEP_FIELD,
    PERTURBATION_FIELDS,
    WireError,
    append_fields,
    new_message,
    seconds_to_ns,
    stamp_ns,
    to_time,
)
from slip_sim.closed_loop.registry import MODEL_SPECS
from slip_sim.shared.signals import OneLegObservation

__all__ = [
    "ACTUATED_STATE_NAMES", "COMMAND_NAMES", "PERTURBATION_FIELDS", "STATE_NAMES", "STRIDE_FIELDS",
    "TRUNK_STATE_NAMES", "WireError", "command_from", "command_message", "event_fields", "event_message",
    "model_of", "observation_from", "seconds_to_ns", "stamp_ns", "state_from", "state_message", "to_time",
]

TRUNK_STATE_NAMES = ("base_x", "base_z", "trunk_pitch", "hip", "leg_angle", "leg_length", "contact")
ACTUATED_STATE_NAMES = ("base_x", "base_z", "hip", "leg_angle", "leg_length", "contact")
STATE_NAMES = {"trunk-slip": TRUNK_STATE_NAMES, "actuated-slip": ACTUATED_STATE_NAMES}
COMMAND_NAMES = ("hip", "landing_angle")
STRIDE_FIELDS = ("stride_time", "stride_length", "mean_speed", "hip_work", *PERTURBATION_FIELDS, GROUND_STEP_FIELD)


def state_message(
    stamp: int, model: str, state: Sequence[float] | Any, obs: OneLegObservation,
    leg: tuple[float, float, float], torque: float, out: JointState | None = None,
) -> JointState:
    """The per-tick state message (``stamp`` in ns). ``state`` is the plant's state (Trunk-SLIP
    ``[x, y, alpha, x_dot, y_dot, alpha_dot]``, actuated-SLIP ``[x, y, x_dot, y_dot]``), ``obs`` its
    observation, ``leg`` (length, rate, spring force), ``torque`` the stance torque of the last period.

    ``out``: a message made by an earlier call to refill (saves rebuilding the name list every tick)."""
    msg = out if out is not None else new_message(STATE_NAMES[model], "world")
    msg.header.stamp = to_time(stamp)
    trunk = MODEL_SPECS[model].has_trunk
    x, z = float(state[0]), float(state[1])
    xd, zd = (float(state[3]), float(state[4])) if trunk else (float(state[2]), float(state[3]))
    a, ad = obs.trunk_angle, obs.trunk_rate
    hip, hip_rate = obs.leg_angle - a - 0.5 * math.pi, obs.leg_rate - ad
    contact = 1.0 if obs.in_stance else 0.0
    length, rate, force = (float(v) for v in leg)
    if trunk:
        msg.position = [x, z, a, hip, obs.leg_angle, length, contact]
        msg.velocity = [xd, zd, ad, hip_rate, obs.leg_rate, rate, 0.0]
        msg.effort = [0.0, 0.0, 0.0, float(torque), 0.0, force, 0.0]
    else:
        msg.position = [x, z, hip, obs.leg_angle, length, contact]
        msg.velocity = [xd, zd, hip_rate, obs.leg_rate, rate, 0.0]
        msg.effort = [0.0, 0.0, float(torque), 0.0, force, 0.0]
    return msg


def model_of(msg: JointState) -> str:
    """``trunk-slip`` or ``actuated-slip`` from a state or event message's names."""
    names = tuple(msg.name)
    for model, layout in STATE_NAMES.items():
        if names[: len(layout)] == layout:
            if len(msg.position) < len(layout) or len(msg.velocity) < len(layout):
                raise WireError(f"joint_states: position/velocity shorter than the {len(layout)} names")
            return model
    raise WireError(f"joint_states: expected the joint names {list(TRUNK_STATE_NAMES)} (Trunk-SLIP) or "
                    f"{list(ACTUATED_STATE_NAMES)} (actuated-SLIP), got {list(msg.name)}")


def _finite(values: Sequence[float], what: str) -> None:
    if not all(math.isfinite(v) for v in values):
        raise WireError(f"{what}: non-finite value in {list(values)}")


def observation_from(msg: JointState) -> OneLegObservation:
    """What the real-time layer needs, straight from one state message (no arithmetic: exact)."""
    model = model_of(msg)
    p, v = msg.position, msg.velocity
    if MODEL_SPECS[model].has_trunk:
        values = (float(p[2]), float(v[2]), float(p[4]), float(v[4]), float(p[6]))
    else:
        values = (0.0, 0.0, float(p[3]), float(v[3]), float(p[5]))
    _finite(values, "joint_states")
    return OneLegObservation(values[4] > 0.5, *values[:4])


def state_from(msg: JointState) -> list[float]:
    """The plant's state from a state or event message (Trunk-SLIP 6, actuated-SLIP 4 values)."""
    model = model_of(msg)
    p, v = msg.position, msg.velocity
    if MODEL_SPECS[model].has_trunk:
        state = [float(p[0]), float(p[1]), float(p[2]), float(v[0]), float(v[1]), float(v[2])]
    else:
        state = [float(p[0]), float(p[1]), float(v[0]), float(v[1])]
    _finite(state, "state")
    return state


def command_message(stamp: Time, torque: float, landing_angle: float, out: JointState | None = None) -> JointState:
    """A command answering the state stamped ``stamp`` (``out``: a message to refill)."""
    msg = out if out is not None else new_message(COMMAND_NAMES)
    msg.header.stamp = stamp
    msg.position = [0.0, float(landing_angle)]
    msg.effort = [float(torque), 0.0]
    return msg


def command_from(msg: JointState) -> tuple[int, float, float]:
    """(stamp ns, tau, beta); raises :class:`WireError` for wrong names/lengths, non-finite values or a
    landing angle outside (0, pi)."""
    if list(msg.name) != list(COMMAND_NAMES):
        raise WireError(f"hip_torque_cmd: expected names {list(COMMAND_NAMES)}, got {list(msg.name)}")
    if len(msg.effort) != 2 or len(msg.position) != 2:
        raise WireError(f"hip_torque_cmd: expected 2 efforts and 2 positions, got {len(msg.effort)} and "
                        f"{len(msg.position)}")
    torque, beta = float(msg.effort[0]), float(msg.position[1])
    if not (math.isfinite(torque) and math.isfinite(beta)):
        raise WireError(f"hip_torque_cmd: non-finite command (hip torque {torque}, landing angle {beta})")
    if not 0.0 < beta < math.pi:
        raise WireError(f"hip_torque_cmd: landing angle {beta} rad outside (0, pi)")
    return stamp_ns(msg.header.stamp), torque, beta


def event_message(base: JointState, stride_index: int, extras: Mapping[str, float] | None = None) -> JointState:
    """An event: the state layout of ``base`` plus stride_index and ``extras``."""
    names = ["stride_index", *(extras or {})]
    values = [float(stride_index), *(float(v) for v in (extras or {}).values())]
    return append_fields(base, names, values)


def event_fields(msg: JointState) -> dict[str, float]:
    """The extra entries of an event message by name."""
    n = len(STATE_NAMES[model_of(msg)])
    return {name: float(value) for name, value in zip(msg.name[n:], msg.position[n:], strict=False)}
