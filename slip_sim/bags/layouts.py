"""What the bag tools read from each model's messages: one :class:`RunLayout` per model family (the biped,
Trunk-SLIP, actuated-SLIP), found from the joint names of a run's messages (:func:`layout_of`).

A layout names the joint-state layout, the section coordinates of the return map (the model's own
section, :meth:`section`, plus the controller state a stride carries: for the biped the landing-angle
reference and the desired speed), their table keys and units, the perturbed coordinates, and the hip
joints whose recorded torque times angle increment is the hip work. The section comes from the model's
own function (``Biped.section_of``, ``TrunkSlip.section_of``, ``ActuatedSlip.section_of``) applied to the
state the wire carries.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from slip_sim.bags.errors import BagError


@dataclass(frozen=True)
class RunLayout:
    model: str  # the configuration's model key
    state_names: tuple[str, ...]  # /slip/joint_states and the event topics' joint names
    section_names: tuple[str, ...]  # the return map's physical coordinates (rad, SI or model units)
    section_keys: tuple[str, ...]  # their keys in the stride table, in its units (angles in degrees)
    carried_names: tuple[str, ...]  # the controller state a stride carries (appended to the map coordinates)
    hip_joints: tuple[str, ...]  # effort x angle increment = hip work
    speed_unit: str  # "m/s", or "" (actuated-SLIP: dimensionless)
    time_unit: str  # "s", or "" (dimensionless)
    _state: Callable[[Any], Sequence[float]]  # an event message -> the model's state
    _section: Callable[[Any], Any]  # the model's state -> its section (a sequence of floats)
    #: a state message -> the references in effect (trunk angle, landing angle: rad; desired speed); None: none
    _references: Callable[[Any], tuple[float, float, float]] | None = None
    #: the joint whose position is 1 in stance, when the hip torque acts only in stance (the one-leg
    #: models: in flight the effort still holds the last stance torque and the leg swings to the landing
    #: angle, which is no work); None: the torque acts in every tick (the biped)
    stance_joint: str | None = None

    def fields(self, msg: Any) -> dict[str, float]:
        """The extra entries of an event message (after the joint names) by name."""
        n = len(self.state_names)
        return {name: float(value) for name, value in zip(msg.name[n:], msg.position[n:], strict=False)}

    def references(self, msg: Any) -> tuple[float, float, float]:
        """(trunk angle reference, landing angle reference: rad; desired speed) in effect; NaN: none."""
        return (math.nan,) * 3 if self._references is None else self._references(msg)

    def carried(self, msg: Any, desired_speed_updates: Mapping[int, float]) -> list[float]:
        """The controller state a stride event carries (:attr:`carried_names`): the landing-angle reference
        and the desired speed after the stride layer's answer (stamp ns -> m/s) for the biped."""
        if not self.carried_names:
            return []
        _, landing, desired = self.references(msg)
        stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        return [landing, desired_speed_updates.get(stamp, desired)]

    @property
    def map_names(self) -> tuple[str, ...]:
        """The return map's coordinates: the section, then the carried controller state."""
        return (*self.section_names, *self.carried_names)

    @property
    def perturbed(self) -> dict[str, int]:
        """Perturbation field -> its coordinate in :attr:`map_names` (those the model has)."""
        coordinates = {"perturbation_speed": "speed", "perturbation_trunk_angle": "trunk_angle",
                       "perturbation_trunk_rate": "trunk_rate"}
        return {field: self.section_names.index(name) for field, name in coordinates.items()
                if name in self.section_names}

    def section(self, msg: Any) -> list[float]:
        """The section coordinates of a stride event (state) message."""
        return [float(v) for v in self._section(self._state(msg))]

    def table_section(self, section: Iterable[float]) -> dict[str, float]:
        """Section coordinates as the stride table shows them (angles in degrees)."""
        return {key: math.degrees(value) if key.endswith(("_deg", "_deg_s")) else float(value)
                for key, value in zip(self.section_keys, section, strict=False)}

    def check(self, messages: Sequence[Any], topic: str) -> None:
        """:class:`~slip_msgs_py.biped_wire.WireError` naming ``topic`` and the message unless every message
        starts with this layout's joint names and has a finite position and velocity for each."""
        from slip_msgs_py.biped_wire import WireError

        n = len(self.state_names)
        for i, msg in enumerate(messages):
            if tuple(msg.name[:n]) != self.state_names:
                raise WireError(f"{topic} message {i}: expected the {self.model} joint names {list(self.state_names)}, "
                                f"got {list(msg.name)[:20]}")
            if min(len(msg.position), len(msg.velocity)) < n:
                raise WireError(f"{topic} message {i}: position or velocity shorter than the {n} names")
            if not (all(map(math.isfinite, msg.position[:n])) and all(map(math.isfinite, msg.velocity[:n]))):
                raise WireError(f"{topic} message {i}: a position or velocity is NaN or infinite")


def _biped() -> RunLayout:
    from slip_msgs_py import biped_wire
    from slip_sim.models.biped import Biped

    return RunLayout(
        "biped", biped_wire.STATE_NAMES,
        ("speed", "velocity_angle", "left_leg_angle", "right_leg_angle", "right_leg_rate", "trunk_angle",
         "trunk_rate"),
        ("speed_mps", "velocity_angle_deg", "left_leg_angle_deg", "right_leg_angle_deg", "right_leg_rate_deg_s",
         "trunk_angle_deg", "trunk_rate_deg_s"),
        ("landing_angle_reference", "desired_speed"), ("left_hip", "right_hip"), "m/s", "s",
        biped_wire.state_from, Biped.section_of, _biped_references)


def _biped_references(msg: Any) -> tuple[float, float, float]:
    from slip_msgs_py import biped_wire

    refs = biped_wire.observation_from(msg)[1]
    return refs.trunk_reference, refs.landing_angle, refs.desired_speed


def _trunk_slip() -> RunLayout:
    from slip_msgs_py import one_leg_wire
    from slip_sim.models.trunk_slip import TrunkSlip

    return RunLayout(
        "trunk-slip", one_leg_wire.TRUNK_STATE_NAMES, ("speed", "velocity_angle", "trunk_angle", "trunk_rate"),
        ("speed_mps", "velocity_angle_deg", "trunk_angle_deg", "trunk_rate_deg_s"), (), ("hip",), "m/s", "s",
        one_leg_wire.state_from, TrunkSlip.section_of, stance_joint="contact")


def _actuated_slip() -> RunLayout:
    from slip_msgs_py import one_leg_wire
    from slip_sim.models.actuated_slip import ActuatedSlip

    return RunLayout(
        "actuated-slip", one_leg_wire.ACTUATED_STATE_NAMES, ("speed", "velocity_angle"),
        ("speed", "velocity_angle_deg"), (), ("hip",), "", "", one_leg_wire.state_from, ActuatedSlip.section_of,
        stance_joint="contact")


#: model key -> how to build its layout (imports on first use)
LAYOUTS: Mapping[str, Callable[[], RunLayout]] = {
    "biped": _biped, "trunk-slip": _trunk_slip, "actuated-slip": _actuated_slip,
}
_BUILT: dict[str, RunLayout] = {}


def layout(model: str) -> RunLayout:
    if model not in _BUILT:
        _BUILT[model] = LAYOUTS[model]()
    return _BUILT[model]


def layout_of(names: Sequence[str], where: str = "") -> RunLayout:
    """The layout whose joint names ``names`` (a message's) start with; :class:`BagError` if none does."""
    for model in LAYOUTS:
        found = layout(model)
        if tuple(names[: len(found.state_names)]) == found.state_names:
            return found
    raise BagError(f"{where or 'a message'}: joint names {list(names)[:12]} are none of the slip_biped models' "
                   f"(biped, trunk-slip, actuated-slip)")
