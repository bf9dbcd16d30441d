"""A recorded run as time series and event times, read in one pass with bounded memory (for figures).

:func:`read_run_record` reads ``/slip/joint_states`` and the event topics. Long runs are kept as a
min/max envelope of at most ``max_points`` points per signal, built while the bag is read, plus the
first :data:`DETAIL_SECONDS` at full resolution. The state messages are decoded in chunks by
:class:`slip_sim.bags.decode.ChunkDecoder` (fixed byte offsets; a chunk that does not allow them goes
through rosbags message by message), so the cost is mostly rosbags' raw read.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from slip_msgs_py import biped_wire as wire
from slip_msgs_py.topics import EVENT_TOPIC_NAMES, FALL, JOINT_STATES, LIFTOFF, STRIDE, TOUCHDOWN
from slip_sim.bags.decode import ChunkDecoder, JointStateLayoutError, JointStates
from slip_sim.bags.errors import BagError
from slip_sim.bags.layouts import RunLayout, layout, layout_of
from slip_sim.bags.reader import open_bag, topic_connections
from slip_sim.progress import CountedProgressSink

MAX_POINTS_PER_LINE = 20_000
DETAIL_SECONDS = 5.0  # sim s of the start of a long run kept at full resolution
CHUNK_MESSAGES = 20_000  # state messages decoded at once
PROGRESS_EVERY = 10_000  # state messages between progress updates


@dataclass
class Trace:
    """One signal: sim time (s) and values, already reduced to a min/max envelope when long."""

    time: np.ndarray
    value: np.ndarray


@dataclass
class RunSeries:
    """The per-tick signals of ``/slip/joint_states`` (angles in radians)."""

    ticks: int  # messages read
    bucket: int  # ticks per min/max bucket (1: every tick kept)
    forward_speed: Trace  # x_dot, m/s (base_x velocity)
    hip_height: Trace  # y, m (base_z position)
    trunk_pitch: Trace  # alpha, rad
    left_leg_angle: Trace  # phi_l, rad
    right_leg_angle: Trace  # phi_r, rad
    left_hip_torque: Trace  # u_l, N m
    right_hip_torque: Trace  # u_r, N m
    trunk_reference: Trace  # alpha_r in effect, rad
    desired_speed: Trace  # v_des in effect, m/s


@dataclass
class RunEvents:
    """Event times (sim s) from the event topics."""

    touchdown: dict[str, np.ndarray]  # leg name -> times
    liftoff: dict[str, np.ndarray]
    stride: np.ndarray  # the Poincare sections (left touchdown, post-impact)
    fall: np.ndarray
    perturbation: np.ndarray  # the sections at which a perturbation was applied

    def step_count(self) -> int:
        """Touchdowns and liftoffs of both legs."""
        return sum(len(v) for v in (*self.touchdown.values(), *self.liftoff.values()))


@dataclass
class StrideSections:
    """The section state at the end of every recorded stride (``/slip/events/stride``)."""

    index: np.ndarray  # stride_index
    time: np.ndarray  # s
    section: dict[str, np.ndarray]  # the layout's section keys -> values (m/s, deg, deg/s)
    mean_speed: np.ndarray  # m/s over the stride
    desired_speed: np.ndarray  # v_des in effect, m/s (NaN: the one-leg models have none)
    perturbed: np.ndarray  # bool: a perturbation was applied at this section (included in ``section``)


@dataclass
class RunRecord:
    """Everything the run figures draw."""

    bag: str
    series: RunSeries  # the whole run (a min/max envelope when long)
    head: RunSeries  # its first DETAIL_SECONDS at full resolution
    bag_end: float  # s, sim time of the bag's last message (any topic)
    events: RunEvents
    strides: StrideSections
    model: str = "biped"  # the run's model (its layout)


def min_max_envelope(t: np.ndarray, y: np.ndarray, bucket: int) -> tuple[np.ndarray, np.ndarray]:
    """The minimum and the maximum of every ``bucket`` consecutive samples, in time order (two points
    per bucket; the last bucket may be shorter). ``bucket <= 2`` returns the samples unchanged."""
    n = len(y)
    if bucket <= 2 or n <= 2:
        return t, y
    full = n // bucket
    picks: list[np.ndarray] = []
    if full:
        block = y[: full * bucket].reshape(full, bucket)
        offsets = np.arange(full) * bucket
        i_min, i_max = np.argmin(block, axis=1), np.argmax(block, axis=1)
        pair = np.stack([np.minimum(i_min, i_max), np.maximum(i_min, i_max)], axis=1) + offsets[:, None]
        picks.append(pair.ravel())
    if n > full * bucket:
        rest = y[full * bucket:]
        i_min, i_max = int(np.argmin(rest)), int(np.argmax(rest))
        picks.append(np.array(sorted({i_min, i_max})) + full * bucket)
    index = np.concatenate(picks)
    return t[index], y[index]


# the columns of /slip/joint_states that are kept: (RunSeries field, array, joint name)
_COLUMNS = (
    ("forward_speed", "velocity", "base_x"), ("hip_height", "position", "base_z"),
    ("trunk_pitch", "position", "trunk_pitch"), ("left_leg_angle", "position", "left_leg"),
    ("right_leg_angle", "position", "right_leg"), ("left_hip_torque", "effort", "left_hip"),
    ("right_hip_torque", "effort", "right_hip"), ("trunk_reference", "position", "trunk_reference"),
    ("desired_speed", "position", "desired_speed"),
)
#: the one-leg models' joints for those fields (the one leg drawn as the left one; the leg angle theta is
#: from the ground ahead, the hip height the CoM's); a field without a joint is NaN
_ONE_LEG_JOINTS = {"left_leg_angle": "leg_angle", "left_hip_torque": "hip", "right_leg_angle": "",
                   "right_hip_torque": "", "trunk_reference": "", "desired_speed": ""}


def _joint(layout: RunLayout, field: str, joint: str) -> int | None:
    """The column of ``field`` in ``layout``'s joint states (None: this model has no such signal)."""
    if layout.model != "biped":
        joint = _ONE_LEG_JOINTS.get(field, joint)
    return layout.state_names.index(joint) if joint in layout.state_names else None
_Parts = dict[str, list[tuple[np.ndarray, np.ndarray]]]


class StateReducer:
    """Decodes ``/slip/joint_states`` in chunks and keeps the min/max envelope of each column."""

    def __init__(self, bag: str, reader: Any, msgtype: str, expected: int, max_points: int) -> None:
        self.bag = bag
        self.bucket = max(1, math.ceil(2 * expected / max_points)) if expected > max_points else 1
        self.chunk_size = self.bucket * max(1, CHUNK_MESSAGES // self.bucket)
        self.deserialize = lambda raw: reader.deserialize(raw, msgtype)
        self.layout: RunLayout | None = None  # from the first message's joint names
        self.decoder: ChunkDecoder | None = None
        self.pending: list[bytes] = []
        self.ticks = 0
        self.values: _Parts = {name: [] for name, _, _ in _COLUMNS}
        self.head_end: float | None = None  # sim s: ticks before it are also kept at full resolution
        self.head_ticks = 0
        self.head: _Parts = {name: [] for name, _, _ in _COLUMNS}

    def add(self, raw: bytes) -> None:
        """Take one raw message (decoded when a chunk is full)."""
        if self.layout is None:
            self.layout = layout_of(self.deserialize(raw).name, f"{self.bag}: {JOINT_STATES.name}")
            self.decoder = ChunkDecoder(self.deserialize, self.layout.state_names, effort_required=False)
        self.pending.append(raw)
        if len(self.pending) >= self.chunk_size:
            self.flush()

    def _decode(self, chunk: list[bytes]) -> JointStates:
        assert self.decoder is not None  # made by the first add
        try:
            return self.decoder.decode(chunk)
        except JointStateLayoutError as exc:
            raise BagError(f"{self.bag}: {JOINT_STATES.name} message {exc.index} does not have the slip_biped joint "
                           f"layout (names {exc.names[:4]}...)") from None

    def flush(self) -> None:
        """Decode the pending messages and add them to the envelopes (and the head)."""
        if not self.pending:
            return
        chunk, self.pending = self.pending, []
        states = self._decode(chunk)
        t = states.time
        arrays = {"position": states.position, "velocity": states.velocity, "effort": states.effort}
        self.ticks += len(chunk)
        if self.head_end is None:
            self.head_end = float(t[0]) + DETAIL_SECONDS
        in_head = t < self.head_end
        self.head_ticks += int(np.count_nonzero(in_head))
        assert self.layout is not None
        for name, array, joint in _COLUMNS:
            index = _joint(self.layout, name, joint)
            column = arrays[array][:, index] if index is not None else np.full(len(t), np.nan)
            self.values[name].append(min_max_envelope(t, column, self.bucket))
            if in_head.any():
                self.head[name].append((t[in_head], column[in_head]))

    @staticmethod
    def _series(ticks: int, bucket: int, values: _Parts) -> RunSeries:
        def trace(name: str) -> Trace:
            parts = values[name]
            return Trace(np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]))

        return RunSeries(ticks, bucket, **{name: trace(name) for name, _, _ in _COLUMNS})

    def series(self) -> tuple[RunSeries, RunSeries]:
        """(the whole run, its first :data:`DETAIL_SECONDS` at full resolution)."""
        self.flush()
        return self._series(self.ticks, self.bucket, self.values), self._series(self.head_ticks, 1, self.head)


def read_run_record(bag: str, max_points: int = MAX_POINTS_PER_LINE,
                    progress: CountedProgressSink | None = None) -> RunRecord:
    """Everything the run figures draw, in one pass over the bag. Raises :class:`BagError` for a missing
    or foreign bag, or one without ``/slip/joint_states``. ``progress`` gets the number of state
    messages as its ``total`` and counts those read."""
    reader = open_bag(bag)
    try:
        states, state_count = topic_connections(reader, JOINT_STATES.name)
        if state_count < 2:
            raise BagError(f"{bag}: no {JOINT_STATES.name} recorded (nothing to plot)")
        if progress is not None:
            progress.total = state_count
        reducer = StateReducer(bag, reader, states[0].msgtype, state_count, max_points)
        events: dict[str, list[Any]] = {topic: [] for topic in EVENT_TOPIC_NAMES}
        wanted = [c for c in reader.connections if c.topic == JOINT_STATES.name or c.topic in EVENT_TOPIC_NAMES]
        read = 0
        try:
            for connection, _, raw in reader.messages(connections=wanted):
                if connection.topic == JOINT_STATES.name:
                    reducer.add(raw)
                    read += 1
                    if progress is not None and read % PROGRESS_EVERY == 0:
                        progress.update(PROGRESS_EVERY)
                else:
                    events[connection.topic].append(reader.deserialize(raw, connection.msgtype))
            series, head = reducer.series()
        except BagError:
            raise
        except Exception as exc:  # a truncated or corrupt file surfaces mid-iteration
            raise BagError(f"{bag}: unreadable after {reducer.ticks} {JOINT_STATES.name} messages "
                           f"({type(exc).__name__}: {str(exc)[:80]})") from None
        if progress is not None and read % PROGRESS_EVERY:
            progress.update(read % PROGRESS_EVERY)
        bag_end = reader.end_time * 1e-9
    finally:
        reader.close()
    if series.ticks < 2:
        raise BagError(f"{bag}: fewer than two {JOINT_STATES.name} messages (nothing to plot)")
    try:
        return RunRecord(bag, series=series, head=head, bag_end=bag_end, events=_event_times(events),
                         strides=_stride_sections(events[STRIDE.name]),
                         model=reducer.layout.model if reducer.layout is not None else "biped")
    except (wire.WireError, KeyError, IndexError) as exc:
        raise BagError(f"{bag}: an event message does not have the slip_biped layout ({exc})") from None


def _stamp_s(msg: Any) -> float:
    return wire.stamp_ns(msg.header.stamp) * 1e-9


def _fields(msg: Any) -> dict[str, float]:
    return layout_of(msg.name, "an event message").fields(msg)


def _event_times(events: Mapping[str, list[Any]]) -> RunEvents:
    def per_leg(messages: list[Any]) -> dict[str, np.ndarray]:  # the one-leg models' events: "left"
        legs = [(wire.LEG_NAME.get(int(_fields(m).get("event_leg", 0.0)), ""), _stamp_s(m)) for m in messages]
        return {leg: np.array([t for name, t in legs if name == leg]) for leg in ("left", "right")}

    return RunEvents(
        per_leg(events[TOUCHDOWN.name]), per_leg(events[LIFTOFF.name]),
        np.array([_stamp_s(m) for m in events[STRIDE.name]]), np.array([_stamp_s(m) for m in events[FALL.name]]),
        np.array([_stamp_s(m) for m in events[STRIDE.name] if _is_perturbed(m)]),
    )


def _is_perturbed(stride: Any) -> bool:
    fields = _fields(stride)
    return any(fields.get(name, 0.0) != 0.0 for name in (*wire.PERTURBATION_FIELDS, wire.GROUND_STEP_FIELD))


def _stride_sections(strides: list[Any]) -> StrideSections:
    found = layout_of(strides[0].name, STRIDE.name) if strides else layout("biped")
    sections = [found.table_section(found.section(m)) for m in strides]
    fields = [found.fields(m) for m in strides]
    return StrideSections(
        np.array([int(f["stride_index"]) for f in fields], dtype=int),
        np.array([_stamp_s(m) for m in strides]),
        {key: np.array([s[key] for s in sections]) for key in found.section_keys},
        np.array([f.get("mean_speed", math.nan) for f in fields]),
        np.array([found.references(m)[2] for m in strides]),
        np.array([_is_perturbed(m) for m in strides], dtype=bool),
    )
