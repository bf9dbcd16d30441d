"""Writing runs to rosbag2 bags with ``rosbags`` (no ROS import): the recorder node's core.

Bags are rosbag2 version 9, mcap by default (sqlite3 on request), with the full message definitions
(from rosbags' Jazzy typestore), so they open in off-the-shelf tools without our code. The run's
configuration is stored in the bag metadata (``custom_data``: ``slip_biped.config`` = the model YAML
text, ``slip_biped.config_path``); layer switches are recorded as ``/slip/active_layers`` messages (and
``slip_biped/switch`` statuses on ``/diagnostics``, with the tick and the command jump) and
parameter changes as ``/parameter_events``.

Message timestamps are sim time: the header stamp of the message itself when its type starts with a
stamp (JointState, Odometry, Clock, DiagnosticArray), the first marker's stamp for a MarkerArray, else
the latest ``/clock`` (ParameterEvent stamps are wall time, so parameter events get the latest /clock).
"""

from __future__ import annotations

import struct
from collections import Counter
from collections.abc import Mapping
from pathlib import Path
from types import TracebackType
from typing import Any

from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.typesys import Stores, get_typestore

from slip_msgs_py.topics import CONFIG_KEY, CONFIG_PATH_KEY, RUN_CONFIG
from slip_sim.bags.errors import RecordingError

STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
#: types whose CDR payload starts (after the 4-byte encapsulation header) with builtin_interfaces/Time
STAMPED_TYPES = {
    "sensor_msgs/msg/JointState", "nav_msgs/msg/Odometry", "rosgraph_msgs/msg/Clock",
    "diagnostic_msgs/msg/DiagnosticArray",
}


#: the run's configuration as a message too (std_msgs/String: a path comment line, then the YAML), written
#: when the bag is opened, so a bag repaired after a crash (no metadata.yaml) still has it
RUN_CONFIG_TOPIC = RUN_CONFIG.name
#: sqlite3: commit every this many messages (a killed recorder loses at most these; mcap: the last chunk)
COMMIT_EVERY = 1000
_PATH_PREFIX = f"# {CONFIG_PATH_KEY}: "


def decode_run_config(data: bytes) -> dict[str, str]:
    """The ``custom_data`` entries of a ``/slip/run_config`` message ({} if it is not one)."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    try:
        message: Any = typestore.deserialize_cdr(data, "std_msgs/msg/String")
        text = str(message.data)
    except Exception:  # not a String: nothing to recover
        return {}
    first, _, rest = text.partition("\n")
    if not first.startswith(_PATH_PREFIX):
        return {CONFIG_KEY: text}
    return {CONFIG_PATH_KEY: first[len(_PATH_PREFIX):], CONFIG_KEY: rest}


def leading_stamp(data: bytes | memoryview, offset: int = 4) -> int | None:
    """The builtin_interfaces/Time at ``offset`` of a CDR message (4: just after the encapsulation
    header), in ns (None if too short)."""
    if len(data) < offset + 8:
        return None
    little = bytes(data[1:2]) == b"\x01"
    sec, nanosec = struct.unpack_from("<iI" if little else ">iI", data, offset)
    return int(sec) * 1_000_000_000 + int(nanosec)


def first_marker_stamp(data: bytes | memoryview) -> int | None:
    """The header stamp of the first Marker of a MarkerArray (a uint32 count, then the markers)."""
    if len(data) < 8:
        return None
    count = struct.unpack_from("<I" if bytes(data[1:2]) == b"\x01" else ">I", data, 4)[0]
    return leading_stamp(data, 8) if count else None


class BagRecorder:
    """A context-managed rosbag2 writer that counts what it writes, per topic."""

    def __init__(self, path: str | Path, storage: str = "mcap", custom_data: Mapping[str, str] | None = None,
                 config_message: bool = True) -> None:
        if storage not in STORAGES:
            raise RecordingError(f"storage {storage!r} is unknown; allowed: {', '.join(STORAGES)}")
        self.path = Path(path)
        if self.path.exists():
            raise RecordingError(f"{self.path} exists; choose a new bag path")
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.writer = Writer(self.path, version=9, storage_plugin=STORAGES[storage])
        self.custom_data = dict(custom_data or {})
        self.connections: dict[str, object] = {}
        self.types: dict[str, str] = {}
        self.counts: Counter[str] = Counter()
        self.total = 0
        self.last_clock: int | None = None
        self.clock_step = 0  # ns between /clock messages (the control period), from the first two
        self.clock_gaps = 0
        self.clock_missing = 0
        self.clock_ns = 0
        self.open = False
        self.storage = storage
        self.config_message = config_message

    def __enter__(self) -> BagRecorder:
        try:
            self.writer.open()
        except (WriterError, OSError) as exc:
            raise RecordingError(f"cannot create the bag {self.path}: {exc}") from None
        self.open = True
        for key, value in self.custom_data.items():
            self.writer.set_custom_data(key, value)
        config = self.custom_data.get(CONFIG_KEY)
        if config is not None and self.config_message:
            text = f"{_PATH_PREFIX}{self.custom_data.get(CONFIG_PATH_KEY, '')}\n{config}"
            string = self.typestore.types["std_msgs/msg/String"]
            self.add_topic(RUN_CONFIG_TOPIC, "std_msgs/msg/String")
            self.write(RUN_CONFIG_TOPIC, self.typestore.serialize_cdr(string(data=text), "std_msgs/msg/String"), 0)
        return self

    def add_topic(self, topic: str, msgtype: str) -> None:
        if msgtype not in self.typestore.fielddefs:
            raise RecordingError(f"{topic}: message type {msgtype} is not in the ROS 2 Jazzy typestore")
        self.connections[topic] = self.writer.add_connection(topic, msgtype, typestore=self.typestore)
        self.types[topic] = msgtype

    def write(self, topic: str, data: bytes | memoryview, timestamp: int | None = None) -> int:
        """Write one serialized message; returns the timestamp used (ns, sim time)."""
        msgtype = self.types[topic]
        if timestamp is None:
            stamp = (leading_stamp(data) if msgtype in STAMPED_TYPES
                     else first_marker_stamp(data) if msgtype == "visualization_msgs/msg/MarkerArray" else None)
            timestamp = stamp if stamp is not None else self.clock_ns
        if msgtype == "rosgraph_msgs/msg/Clock":
            self._check_clock(timestamp)
            self.clock_ns = max(self.clock_ns, timestamp)
        self.writer.write(self.connections[topic], timestamp, bytes(data))  # type: ignore[arg-type]
        self.counts[topic] += 1
        self.total += 1
        if self.storage == "sqlite3" and self.total % COMMIT_EVERY == 0:
            self._commit()
        return timestamp

    def _check_clock(self, stamp: int) -> None:
        """Drop detection: /clock comes once per control tick, so a step larger than the first one
        means missing ticks (``clock_gaps`` counts the events, ``clock_missing`` the ticks)."""
        if self.last_clock is not None and stamp > self.last_clock:
            step = stamp - self.last_clock
            if self.clock_step == 0:
                self.clock_step = step
            elif step > 1.5 * self.clock_step:
                self.clock_gaps += 1
                self.clock_missing += round(step / self.clock_step) - 1
        self.last_clock = stamp if self.last_clock is None else max(self.last_clock, stamp)

    def _commit(self) -> None:
        """sqlite3: make what is written so far survive a killed recorder (rosbags commits at close)."""
        connection = getattr(self.writer.storage, "conn", None)
        if connection is not None:
            connection.commit()

    def close(self) -> None:
        if self.open:
            self.writer.close()
            self.open = False

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
