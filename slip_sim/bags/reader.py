"""Opening and reading recorded runs (rosbag2, mcap or sqlite3) with rosbags' ``AnyReader``.

:func:`open_bag` checks that a path is a readable slip_biped bag and raises :class:`BagError` with a
one-line reason otherwise (missing, no metadata.yaml after a killed recorder, foreign or truncated
files, no ``/slip/`` topics). :func:`bag_info` is what ``slip-bag info`` shows, :func:`read_run` the
messages the per-stride analysis needs, :func:`stored_config` and :func:`stored_model` the
configuration the recorder stored in the bag's metadata. The joint states are decoded in chunks by
:class:`slip_sim.bags.decode.ChunkDecoder`. The heavier libraries (rosbags, the model registry, the
wire schema) are imported by the functions that use them, so ``slip-bag --help`` and ``slip-bag
info`` start quickly.
"""

from __future__ import annotations

import contextlib
import re
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from slip_msgs_py.status_wire import FallReport, SwitchReport
from slip_msgs_py.topics import (
    ACTIVE_LAYERS,
    CONFIG_KEY,
    CONFIG_PATH_KEY,
    DIAGNOSTICS,
    FALL,
    JOINT_STATES,
    STRIDE,
    STRIDE_LAYER_REFERENCES,
    SWITCH_STATUS,
)
from slip_sim.bags.decode import ChunkDecoder, JointStateLayoutError, JointStates
from slip_sim.bags.errors import BagError
from slip_sim.bags.layouts import RunLayout, layout_of
from slip_sim.progress import CountedProgressSink

if TYPE_CHECKING:
    from rosbags.highlevel import AnyReader

    from slip_sim.config import ModelConfig

CHUNK_MESSAGES = 20_000  # state messages decoded at once


#: the bags of a run directory (a run whose recorder was respawned): ``segment_000``, ``segment_001``, ...
SEGMENT_PATTERN = re.compile(r"segment_\d{3}")
#: a killed recorder's segment, as it left it, until it is repaired into ``segment_NNN``
KILLED_SUFFIX = ".killed"


def is_run_directory(path: Path) -> bool:
    """A directory of segment bags (no bag of its own)?"""
    return (path.is_dir() and not (path / "metadata.yaml").exists()
            and any(SEGMENT_PATTERN.fullmatch(p.name.removesuffix(KILLED_SUFFIX)) for p in path.iterdir()))


def segments(path: str | Path) -> list[Path]:
    """The bags of a run, in recording order: ``[path]`` for one bag; the ``segment_NNN`` bags of a run
    directory. :class:`BagError` for a killed segment not repaired yet."""
    bag = Path(path)
    if not is_run_directory(bag):
        return [bag]
    killed = sorted(p for p in bag.iterdir() if p.name.endswith(KILLED_SUFFIX)
                    and not (bag / p.name.removesuffix(KILLED_SUFFIX)).exists())
    if killed:
        raise BagError(f"{bag}: segment {killed[0].name} is not repaired yet; run `slip-bag repair {bag}`")
    found = sorted(p for p in bag.iterdir() if SEGMENT_PATTERN.fullmatch(p.name))
    missing = [p.name for p in found if not (p / "metadata.yaml").exists()]
    if missing:
        raise BagError(f"{bag}: segment {missing[0]} has no metadata.yaml; run `slip-bag repair {bag}`")
    return found


def topic_connections(reader: AnyReader, topic: str) -> tuple[list[Any], int]:
    """(the connections of ``topic``, one per segment; their message count)."""
    found = [c for c in reader.connections if c.topic == topic]
    return found, sum(c.msgcount for c in found)


def open_bag(path: str | Path) -> AnyReader:
    """An open reader of the bag at ``path``, or of every segment of a run directory as one run (close
    it); :class:`BagError` if it is not a readable slip_biped bag."""
    from rosbags.highlevel import AnyReader

    bag = Path(path)
    if not bag.exists():
        raise BagError(f"{bag}: no such bag")
    if bag.is_dir() and not (bag / "metadata.yaml").exists() and (any(bag.glob("*.mcap")) or any(bag.glob("*.db3"))):
        raise BagError(f"{bag}: no metadata.yaml (the recorder did not close it); recover it with "
                       f"`slip-bag repair {bag}`")
    paths = segments(bag)
    reader: AnyReader | None = None
    try:
        reader = AnyReader(paths)
        reader.open()
    except Exception as exc:  # rosbags raises several types for foreign files
        if reader is not None:
            with contextlib.suppress(Exception):  # the segments opened before the one that failed
                reader.close()
        raise BagError(f"{bag}: not a readable rosbag2 bag ({type(exc).__name__}: {str(exc)[:80]})") from None
    if not any(c.topic.startswith("/slip/") for c in reader.connections):
        reader.close()
        raise BagError(f"{bag}: has no /slip/ topics (not a slip_biped run)")
    return reader


def first_stamp(path: str | Path, topic: str) -> int | None:
    """The bag timestamp (ns) of the first message on ``topic`` (None: none recorded)."""
    reader = open_bag(path)
    try:
        connections, count = topic_connections(reader, topic)
        if not count:
            return None
        return next(timestamp for _, timestamp, _ in reader.messages(connections=connections))
    finally:
        reader.close()


def stored_config(path: str) -> dict[str, str]:
    """The ``custom_data`` of the bag's metadata ({} without metadata.yaml); the recorder stores the
    configuration there (also in ``/slip/run_config``, see :data:`slip_sim.bags.writer.RUN_CONFIG_TOPIC`)."""
    import yaml

    metadata = segments(path)[0] / "metadata.yaml"
    if not metadata.exists():
        return {}
    information = (yaml.safe_load(metadata.read_text()) or {}).get("rosbag2_bagfile_information", {})
    return dict(information.get("custom_data", {}) or {})


def stored_model(custom: dict[str, str]) -> tuple[ModelConfig, Any] | None:
    """(configuration, model) of the configuration stored in the bag, when there is one that loads."""
    from slip_sim.closed_loop import registry
    from slip_sim.config import ConfigError, load_config

    text = custom.get(CONFIG_KEY)
    if not text:
        return None
    with tempfile.NamedTemporaryFile("w", suffix=".yaml") as handle:
        handle.write(text)
        handle.flush()
        try:
            config = load_config(handle.name)
            return config, registry.build(config)
        except ConfigError:
            return None


@dataclass(frozen=True)
class TopicInfo:
    """One connection of a bag: topic, type and message count."""

    topic: str
    msgtype: str
    count: int


#: one layer switch as the controller manager reported it (``slip_biped/switch`` on /diagnostics)
LayerSwitch = SwitchReport


@dataclass(frozen=True)
class BagInfo:
    """What ``slip-bag info`` shows (times in ns of sim time)."""

    path: str
    duration: int
    start_time: int
    end_time: int
    message_count: int
    config_path: str | None  # the configuration file the run was started with (None: not stored)
    topics: list[TopicInfo]  # sorted by topic
    #: (bag time, the /slip/active_layers status message) of every layer switch; None: no such topic
    active_layers: list[tuple[int, str]] | None
    #: every switch with the tick it landed on and the command's jump (empty: none reported)
    switches: list[LayerSwitch]
    #: the segment bags of a run directory (a respawned recorder), in order; empty for one bag
    segments: list[str] = field(default_factory=list)
    falls: list[Fall] = field(default_factory=list)


@dataclass(frozen=True)
class Fall:
    """A fall event, with its stride and the simulator's reason."""

    time: float  # sim s (or the model's unit)
    stride_index: int  # the stride it fell in (strides completed before)
    reason: str  # the simulator's text ("left stance: hip too low"), from /diagnostics; "" if not recorded


def _falls(reader: Any, diagnostics: list[Any]) -> list[Fall]:
    """The fall events of a bag, each with the reason reported on /diagnostics closest in time (1 s)."""
    events = [c for c in reader.connections if c.topic == FALL.name]
    if not events:
        return []
    reports = [(timestamp, report.reason)
               for connection, timestamp, raw in (reader.messages(connections=diagnostics) if diagnostics else ())
               for report in map(FallReport.from_status, reader.deserialize(raw, connection.msgtype).status)
               if report is not None]
    found: list[Fall] = []
    for connection, timestamp, raw in reader.messages(connections=events):
        msg = reader.deserialize(raw, connection.msgtype)
        names = list(msg.name)
        stride = int(msg.position[names.index("stride_index")]) if "stride_index" in names else -1
        near = [(abs(t - timestamp), text) for t, text in reports if abs(t - timestamp) <= 1_000_000_000]
        found.append(Fall(timestamp * 1e-9, stride, min(near)[1] if near else ""))
    return found


def bag_info(path: str) -> BagInfo:
    """Topics, counts, duration, the stored configuration and the layer switches of a bag."""
    reader = open_bag(path)
    try:
        counts: dict[tuple[str, str], int] = {}
        for c in reader.connections:  # a run directory has one connection per topic and segment
            counts[c.topic, c.msgtype] = counts.get((c.topic, c.msgtype), 0) + c.msgcount
        topics = [TopicInfo(topic, msgtype, n) for (topic, msgtype), n in sorted(counts.items())]
        layers = [c for c in reader.connections if c.topic == ACTIVE_LAYERS.name]
        diagnostics = [c for c in reader.connections if c.topic == DIAGNOSTICS.name]
        try:
            active = [(timestamp, _status_text(reader.deserialize(raw, connection.msgtype)))
                      for connection, timestamp, raw in reader.messages(connections=layers)] if layers else None
            switches = [SwitchReport.from_status(status)
                        for connection, _, raw in reader.messages(connections=diagnostics)
                        for status in reader.deserialize(raw, connection.msgtype).status  # type: ignore[attr-defined]
                        if status.name == SWITCH_STATUS and SwitchReport.is_report(status)
                        ] if diagnostics else []  # messages(connections=[]) would read every connection
            falls = _falls(reader, diagnostics)
        except Exception as exc:  # a truncated file surfaces mid-iteration
            raise BagError(f"{path}: {ACTIVE_LAYERS.name} or {DIAGNOSTICS.name} unreadable "
                           f"({type(exc).__name__}: {str(exc)[:80]}); try slip-bag repair") from None
        return BagInfo(path, reader.duration, reader.start_time, reader.end_time, reader.message_count,
                       stored_config(path).get(CONFIG_PATH_KEY), topics, active, switches,
                       [p.name for p in segments(path)] if is_run_directory(Path(path)) else [], falls)
    finally:
        reader.close()


def _status_text(status: Any) -> str:
    """The ``message`` of a diagnostic_msgs/DiagnosticStatus."""
    return str(status.message)


@dataclass
class RunMessages:
    """What the per-stride analysis reads of a run."""

    strides: list[Any]  # /slip/events/stride (rosbags' decoded messages)
    states: JointStates  # /slip/joint_states: stamps and the joint arrays, in the layout's joint order
    desired_speed_updates: dict[int, float]  # the stride layer's desired-speed updates by stamp (ns)
    layout: RunLayout | None = None  # the model's (None: no message told yet)


class RunAccumulator:
    """Builds the :class:`RunMessages` of a run from its raw (CDR) messages, in their order: what
    :func:`read_run` does with a bag's messages and the stability monitor node with those it receives,
    so both decode the same bytes with the same functions (rosbags' Jazzy typestore). The model's layout
    (:mod:`slip_sim.bags.layouts`) is taken from the joint names of the first state or stride message.
    Raises :class:`~slip_msgs_py.biped_wire.WireError` when the joint states do not keep that layout, and
    :class:`BagError` when the names are no model's."""

    TOPICS = (STRIDE.name, JOINT_STATES.name, STRIDE_LAYER_REFERENCES.name)

    def __init__(self, state_type: str = JOINT_STATES.type_name, skip_bad_states: bool = False) -> None:
        from rosbags.typesys import Stores, get_typestore

        self.skip_bad_states = skip_bad_states  # True (the live monitor): drop a bad state and go on
        self.rejected: list[str] = []  # why each dropped state was dropped
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.state_type = state_type
        self.strides: list[Any] = []
        self.updates: dict[int, float] = {}
        self.layout: RunLayout | None = None
        self.states: _StateBuffer | None = None
        self.decoder: ChunkDecoder | None = None
        self.pending: list[bytes] = []

    def _set_layout(self, names: Sequence[str], topic: str) -> None:
        if self.layout is None:
            self.layout = layout_of(names, topic)
            self.states = _StateBuffer(len(self.layout.state_names))
            self.decoder = ChunkDecoder(lambda raw: self.deserialize(raw, self.state_type), self.layout.state_names)

    def deserialize(self, raw: bytes, msgtype: str = JOINT_STATES.type_name) -> Any:
        return self.typestore.deserialize_cdr(raw, msgtype)

    def add(self, topic: str, raw: bytes, msgtype: str = JOINT_STATES.type_name) -> None:
        """One message of ``topic`` (joint states are decoded in chunks)."""
        if topic == JOINT_STATES.name:
            self.add_state(raw)
        else:
            self.add_decoded(topic, self.deserialize(raw, msgtype))

    def add_state(self, raw: bytes) -> None:
        if self.layout is None:
            self._set_layout(self.deserialize(raw, self.state_type).name, JOINT_STATES.name)
        self.pending.append(raw)
        if len(self.pending) == CHUNK_MESSAGES:
            self._decode_pending()

    def add_decoded(self, topic: str, msg: Any) -> None:
        """A decoded stride event or stride-layer reference update."""
        from slip_msgs_py import biped_wire as wire

        if topic == STRIDE.name:
            self._set_layout(msg.name, STRIDE.name)
            self.strides.append(msg)
        elif topic == STRIDE_LAYER_REFERENCES.name and "desired_speed" in msg.name:
            speed = msg.position[list(msg.name).index("desired_speed")]
            self.updates[wire.stamp_ns(msg.header.stamp)] = float(speed)

    def _decode_pending(self) -> None:
        from slip_msgs_py import biped_wire as wire

        assert self.layout is not None and self.decoder is not None and self.states is not None
        pending, self.pending = self.pending, []
        try:
            self.states.append(self.decoder.decode(pending))
        except Exception as exc:
            if not self.skip_bad_states:
                if isinstance(exc, JointStateLayoutError):
                    raise wire.WireError(f"{JOINT_STATES.name} message {exc.index}: expected the {self.layout.model} "
                                         f"joint names {list(self.layout.state_names)}, got {exc.names[:20]}") from None
                raise
            for raw in pending:  # one at a time: keep the good ones
                try:
                    self.states.append(self.decoder.decode([raw]))
                except Exception as bad:  # the layout's, or an undecodable message
                    self.rejected.append(f"{JOINT_STATES.name}: {type(bad).__name__}: {str(bad)[:80]}")

    def run(self) -> RunMessages:
        """Everything added so far (the joint states decoded up to the last one; views, no copy)."""
        if self.pending:
            self._decode_pending()
        width = len(self.layout.state_names) if self.layout is not None else 0
        states = self.states.view() if self.states is not None else JointStates.concatenate([], width)
        return RunMessages(list(self.strides), states, dict(self.updates), self.layout)


class _StateBuffer:
    """Decoded joint states in arrays that double when full: the live monitor asks for all of them after
    every stride, which must not copy the whole run each time."""

    def __init__(self, width: int) -> None:
        self.width = width
        self.size = 0
        self.data = JointStates.concatenate([], width)

    def append(self, part: JointStates) -> None:
        import numpy as np

        end = self.size + len(part)
        if end > len(self.data):
            capacity = max(end, 2 * len(self.data), 1024)
            grown = JointStates(np.empty(capacity, dtype=np.int64),
                                *(np.empty((capacity, self.width)) for _ in range(3)))
            for key in ("stamp", "position", "velocity", "effort"):
                getattr(grown, key)[:self.size] = getattr(self.data, key)[:self.size]
            self.data = grown
        self.data.stamp[self.size:end] = part.stamp
        for key in ("position", "velocity", "effort"):
            getattr(self.data, key)[self.size:end] = getattr(part, key)[:, :self.width]
        self.size = end

    def view(self) -> JointStates:
        return JointStates(self.data.stamp[:self.size], self.data.position[:self.size],
                           self.data.velocity[:self.size], self.data.effort[:self.size])


def read_run(path: str, progress: CountedProgressSink | None = None) -> RunMessages:
    """The stride events, joint states and stride-layer desired-speed updates of a bag. Raises
    :class:`BagError` for a bag that cannot be read to the end or has no complete stride, and
    :class:`~slip_msgs_py.biped_wire.WireError` when the messages do not keep one model's joint layout.
    ``progress`` gets the number of messages to read as its ``total`` and is told of every 10,000 read."""
    from slip_msgs_py import biped_wire as wire

    reader = open_bag(path)
    read = 0
    try:
        wanted = [c for c in reader.connections if c.topic in RunAccumulator.TOPICS]
        if progress is not None:
            progress.total = sum(c.msgcount for c in wanted)
        state_type = next((c.msgtype for c in wanted if c.topic == JOINT_STATES.name), JOINT_STATES.type_name)
        run = RunAccumulator(state_type)
        for connection, _, raw in reader.messages(connections=wanted):
            run.add(connection.topic, raw, connection.msgtype)
            read += 1
            if progress is not None and read % 10_000 == 0:
                progress.update(10_000)
        found = run.run()
    except (wire.WireError, BagError):
        raise
    except Exception as exc:  # a truncated file surfaces mid-iteration
        raise BagError(f"{path}: unreadable past {len(run.strides) if read else 0} strides ({type(exc).__name__}: "
                       f"{str(exc)[:80]}); try slip-bag repair") from None
    finally:
        reader.close()
    if progress is not None and read % 10_000:
        progress.update(read % 10_000)
    if not found.strides or len(found.states) < 2:
        raise BagError(f"{path}: no complete stride recorded")
    return found
