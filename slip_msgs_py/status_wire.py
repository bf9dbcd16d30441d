"""The structured status messages: what the system says about itself in ``diagnostic_msgs/DiagnosticStatus``
key/value pairs (common_interfaces only: custom messages are hard to build with the wheels). One frozen
dataclass per message kind, with its one encoder (``to_status``) and decoder (``from_status``), used by every
sender and every receiver, so no module reads another's keys or parses its text:

* :class:`LayerAnnouncement`: ``/slip/layer_announcements``, a layer node saying who it is;
* :class:`ControllerEntry`: one status of ``/slip/controllers``, the controller manager's list;
* :class:`ActiveLayers`: ``/slip/active_layers``, the active node per role and the last switch's tick;
* :class:`SwitchReport`: a ``slip_biped/switch`` status on ``/diagnostics``, a switch and its command jump;
* :class:`RecorderMatched`: ``/slip/recorder_status``, the publishers the recorder has matched per topic;
* :class:`FallReport`: a ``slip_biped/fall`` status on ``/diagnostics``, a plant's fall and its reason;
* :class:`StabilityReport`: ``/slip/stability``, the stability monitor's headline numbers of the run so far.

The decoders take any object with a DiagnosticStatus's fields (``name``, ``message``, ``hardware_id``,
``values`` of ``key``/``value``): rclpy's messages and a bag reader's alike."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from slip_control.runtime.switching import active_text

#: the keys of :class:`ActiveLayers` that are not roles (the last switch's place)
SWITCH_POINT_KEYS = ("tick", "time", "stride_index")
#: :class:`SwitchReport`'s key prefixes: the active node per role, the command's jump per field
ACTIVE_PREFIX, JUMP_PREFIX = "active_", "jump_"


def status_values(status: Any) -> dict[str, str]:
    """A status's key/value pairs."""
    return {str(kv.key): str(kv.value) for kv in status.values}


def make_status(name: str, message: str, hardware_id: str, values: Mapping[str, object],
                level: bytes = DiagnosticStatus.OK) -> DiagnosticStatus:
    """A DiagnosticStatus with ``values`` as its key/value pairs (``str()`` of each)."""
    return DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id,
                            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])


def _flag(value: bool) -> str:
    return "true" if value else "false"


@dataclass(frozen=True)
class LayerAnnouncement:
    """A layer node's latched announcement of itself."""

    name: str  # the node's name
    role: str  # real_time, event, stride, estimator
    state: str  # its lifecycle state: unconfigured, inactive, active, finalized
    model: str  # the wire schema it speaks (biped, trunk_slip, actuated_slip)

    def to_status(self) -> DiagnosticStatus:
        return make_status(self.name, self.state, self.role, {"role": self.role, "state": self.state,
                                                              "model": self.model})

    @classmethod
    def from_status(cls, status: Any) -> LayerAnnouncement:
        values = status_values(status)
        return cls(str(status.name), values.get("role", ""), values.get("state", ""), values.get("model", ""))


@dataclass(frozen=True)
class ControllerEntry:
    """One layer node on the controller manager's list."""

    name: str
    role: str
    state: str  # lifecycle state
    active: bool  # the active node of its role
    model: str
    alive: bool  # still on the ROS graph

    def to_status(self) -> DiagnosticStatus:
        message = ("active" if self.active else self.state) + ("" if self.alive else " (not on the graph)")
        return make_status(self.name, message, self.role, {
            "role": self.role, "state": self.state, "active": _flag(self.active), "model": self.model,
            "alive": _flag(self.alive)}, DiagnosticStatus.OK if self.alive else DiagnosticStatus.WARN)

    @classmethod
    def from_status(cls, status: Any) -> ControllerEntry:
        values = status_values(status)
        return cls(str(status.name), values.get("role", ""), values.get("state", ""), values.get("active") == "true",
                   values.get("model", ""), values.get("alive") == "true")


@dataclass(frozen=True)
class SwitchPoint:
    """Where a switch took effect: the first tick the new active set commanded."""

    tick: int
    time: float  # its sim time (s, or the model's time unit)
    stride_index: int  # strides completed before it


@dataclass(frozen=True)
class ActiveLayers:
    """The active layer node of each role ('' for none), and where the last switch took effect."""

    layers: Mapping[str, str]
    switched_at: SwitchPoint | None = None

    def to_status(self, hardware_id: str, message: str) -> DiagnosticStatus:
        values: dict[str, object] = dict(self.layers)
        if self.switched_at is not None:
            p = self.switched_at
            values.update(tick=p.tick, time=repr(p.time), stride_index=p.stride_index)
        return make_status("slip_biped/active_layers", message, hardware_id, values)

    @classmethod
    def from_status(cls, status: Any) -> ActiveLayers:
        values = status_values(status)
        point = (SwitchPoint(int(values["tick"]), float(values["time"]), int(values["stride_index"]))
                 if all(k in values for k in SWITCH_POINT_KEYS) else None)
        return cls({k: v for k, v in values.items() if k not in SWITCH_POINT_KEYS}, point)


@dataclass(frozen=True)
class SwitchReport:
    """One layer switch as the controller manager reported it (``slip_biped/switch`` on /diagnostics)."""

    tick: int  # the first control tick commanded by the new active set
    time: float  # its sim time (s, or the model's time unit)
    stride_index: int  # strides completed before it
    source: str  # "service" (a /slip/switch_controller call) or "scheduled at stride N"
    active: dict[str, str]  # role -> node name ('' = none)
    jump: dict[str, float]  # command field -> this tick's command minus the last one
    typical_change: float = field(default=math.nan)  # median change per tick before it (largest field); nan: none
    command_unit: str = ""  # the command's unit, for the text ("N m"; '' in bags recorded before it was sent)

    def values(self) -> dict[str, object]:
        """The status's key/value pairs."""
        values: dict[str, object] = {"tick": self.tick, "time": repr(self.time), "stride_index": self.stride_index,
                                     "source": self.source, "typical_tick_change": repr(self.typical_change),
                                     "command_unit": self.command_unit}
        values.update({ACTIVE_PREFIX + role: name for role, name in self.active.items()})
        values.update({JUMP_PREFIX + name: repr(j) for name, j in self.jump.items()})
        return values

    def active_text(self) -> str:
        """``real_time=slip_real_time, event=-, ...``: the active node per role (- for none)."""
        return active_text(self.active)

    def jump_text(self) -> str:
        """``left_hip -12.5, right_hip +0.25``: the command's jump per field."""
        return ", ".join(f"{name} {j:+.4g}" for name, j in self.jump.items())

    def summary(self) -> str:
        """The switch in words, the status's message after ``switch at tick N: ``."""
        return (f"{self.active_text()}; command jump {self.jump_text()} {self.command_unit} "
                f"(typical change per tick {self.typical_change:.3g})")

    @staticmethod
    def is_report(status: Any) -> bool:
        """A ``slip_biped/switch`` status that reports a switch (a refused scheduled switch has no tick)."""
        return any(kv.key == "tick" for kv in status.values)

    @classmethod
    def from_status(cls, status: Any) -> SwitchReport:
        values = status_values(status)
        return cls(int(values["tick"]), float(values["time"]), int(values["stride_index"]), values.get("source", ""),
                   {k.removeprefix(ACTIVE_PREFIX): v for k, v in values.items() if k.startswith(ACTIVE_PREFIX)},
                   {k.removeprefix(JUMP_PREFIX): float(v) for k, v in values.items() if k.startswith(JUMP_PREFIX)},
                   float(values.get("typical_tick_change", "nan")), values.get("command_unit", ""))


@dataclass(frozen=True)
class RecorderMatched:
    """The publishers a recorder has matched on each topic it records."""

    bag: str  # the recorder's bag directory (which recorder reports)
    counts: Mapping[str, int]

    def to_status(self) -> DiagnosticStatus:
        return make_status("slip_recorder", "matched publishers per recorded topic", self.bag, self.counts)

    @classmethod
    def from_status(cls, status: Any) -> RecorderMatched:
        return cls(str(status.hardware_id), {k: int(v) for k, v in status_values(status).items()})


#: the /diagnostics status of a plant's fall (:class:`FallReport`), and of the simulator's other reports
FALL_STATUS, SIMULATOR_STATUS = "slip_biped/fall", "slip_biped/simulator"
#: how a fall's message starts (the human-readable text; before the typed report, bags had only this)
FALL_MESSAGE_PREFIX = "fall: "


@dataclass(frozen=True)
class FallReport:
    """A plant's report of its fall on ``/diagnostics``: the model's reason text ("left stance: hip too
    low", the phase first where the model has phases) and the sim time it fell at."""

    reason: str
    time: float
    source: str = ""  # the reporting node

    def to_status(self) -> DiagnosticStatus:
        return make_status(FALL_STATUS, FALL_MESSAGE_PREFIX + self.reason, self.source,
                           {"reason": self.reason, "time": repr(self.time)}, level=DiagnosticStatus.ERROR)

    @classmethod
    def from_status(cls, status: Any) -> FallReport | None:
        """The report in ``status``, or None if it reports no fall. A bag recorded before the typed report
        has the reason only in a ``slip_biped/simulator`` status's message (read as the reason, time NaN)."""
        if status.name == FALL_STATUS:
            values = status_values(status)
            return cls(values["reason"], float(values.get("time", "nan")), str(status.hardware_id))
        if status.name == SIMULATOR_STATUS and str(status.message).startswith(FALL_MESSAGE_PREFIX):
            return cls(str(status.message).removeprefix(FALL_MESSAGE_PREFIX), math.nan, str(status.hardware_id))
        return None


#: the status name of :class:`StabilityReport` on ``/slip/stability``
STABILITY_STATUS = "slip_biped/stability"
#: its values (text; '' where not estimated yet), in order
STABILITY_KEYS = (
    "stride_index", "strides", "time_s", "speed_mps", "mean_speed_mps", "cost_of_transport",  # (speed: model units)
    "steady_first_stride", "steady_last_stride", "steady_speed_mps", "max_abs_eigenvalue",
    "max_abs_eigenvalue_low", "max_abs_eigenvalue_high", "eigenvalue_condition", "identifiable", "pairs",
    "perturbations", "last_recovery_strides", "skipped_messages",
)


@dataclass(frozen=True)
class StabilityReport:
    """The stability monitor's report of the run so far: the headline numbers of ``slip-bag analyze`` as
    text (:data:`STABILITY_KEYS`) and the one-line headline a person reads."""

    values: Mapping[str, str]
    headline: str
    source: str = ""  # the monitor node
    identifiable: bool = True  # the return map's eigenvalues are identifiable (else the status is a warning)

    @property
    def strides(self) -> int:
        """The strides the report covers."""
        return int(self.values.get("strides") or 0)

    def to_status(self) -> DiagnosticStatus:
        return make_status(STABILITY_STATUS, self.headline, self.source, {k: self.values[k] for k in STABILITY_KEYS},
                           level=DiagnosticStatus.OK if self.identifiable else DiagnosticStatus.WARN)

    @classmethod
    def from_status(cls, status: Any) -> StabilityReport | None:
        """The report in ``status``, or None if it is no stability report."""
        if status.name != STABILITY_STATUS:
            return None
        values = status_values(status)
        return cls(values, str(status.message), str(status.hardware_id), values.get("identifiable") != "false")
