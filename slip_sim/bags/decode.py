"""Decoding ``sensor_msgs/JointState`` CDR bytes in bulk, at fixed byte offsets.

Every ``/slip/joint_states`` message of a run has the same byte layout: the same names, frame id and
array lengths; only the stamp and the float64 values change. :class:`JointStateDecoder` takes the
layout from the first message (little-endian CDR), checks it once against the library decoder, and
then decodes a chunk of messages as numpy views at those offsets, after checking that every other
byte of every message equals the first message's. A chunk that differs anywhere is refused (``None``);
:class:`ChunkDecoder` then decodes it message by message with the library decoder (:func:`decode_each`).

On a 1,000-stride bag (700,000 states, bench/bag_decode.py) this takes ~2 s where rosbags'
``deserialize_cdr`` takes ~35 s and mcap-ros2-support's decoder ~60 s (2-core machine).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

_BODY = 4  # the CDR encapsulation header; alignment is relative to what follows it
_LITTLE_ENDIAN_CDR = b"\x00\x01"


@dataclass(frozen=True)
class JointStates:
    """Decoded messages: header stamps (ns, int64) and one row of each array per message."""

    stamp: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray

    @property
    def time(self) -> np.ndarray:
        """The stamps in s."""
        return self.stamp * 1e-9

    def __len__(self) -> int:
        return len(self.stamp)

    @staticmethod
    def concatenate(parts: Sequence[JointStates], width: int) -> JointStates:
        """``parts`` one after the other, each array cut to its first ``width`` columns."""
        if not parts:
            return JointStates(np.empty(0, dtype=np.int64), *(np.empty((0, width)) for _ in range(3)))
        return JointStates(np.concatenate([p.stamp for p in parts]),
                           *(np.concatenate([getattr(p, key)[:, :width] for p in parts])
                             for key in ("position", "velocity", "effort")))


class JointStateLayoutError(ValueError):
    """A message does not start with the expected joint names, or lacks values for them."""

    def __init__(self, index: int, names: Sequence[str], expected: Sequence[str]) -> None:
        super().__init__(f"message {index}: expected the joint names {list(expected)}, got {list(names)[:20]}")
        self.index = index
        self.names = list(names)


@dataclass(frozen=True)
class JointStateLayout:
    """Byte offsets of one little-endian CDR sensor_msgs/JointState (the stamp at bytes 4 and 8)."""

    size: int
    names: tuple[str, ...]
    position: int
    velocity: int
    effort: int
    fixed: np.ndarray  # bool per byte: must equal the first message's (all but the stamp and the values)


def joint_state_layout(raw: bytes) -> JointStateLayout | None:
    """The layout of ``raw``; None when it is not the plain layout (another encapsulation, array lengths
    other than the number of names, trailing bytes)."""

    def u32(rel: int) -> int:
        if _BODY + rel + 4 > len(raw):
            raise ValueError("truncated")
        return int.from_bytes(raw[_BODY + rel: _BODY + rel + 4], "little")

    def align(rel: int, n: int) -> int:
        return rel + (-rel) % n

    if bytes(raw[:2]) != _LITTLE_ENDIAN_CDR:
        return None
    try:
        rel = 8 + 4 + u32(8)  # stamp (sec, nanosec), then frame_id
        rel = align(rel, 4)
        count = u32(rel)
        rel += 4
        names = []
        for _ in range(count):
            rel = align(rel, 4)
            length = u32(rel)
            names.append(bytes(raw[_BODY + rel + 4: _BODY + rel + 3 + length]).decode())
            rel += 4 + length
        offsets = []
        for _ in range(3):  # position, velocity, effort
            rel = align(rel, 4)
            if u32(rel) != count:
                return None
            rel += 4
            if count:
                rel = align(rel, 8)
            offsets.append(_BODY + rel)
            rel += 8 * count
    except (ValueError, UnicodeDecodeError):
        return None
    if _BODY + rel != len(raw):
        return None
    fixed = np.ones(len(raw), dtype=bool)
    fixed[_BODY: _BODY + 8] = False
    for offset in offsets:
        fixed[offset: offset + 8 * count] = False
    return JointStateLayout(len(raw), tuple(names), offsets[0], offsets[1], offsets[2], fixed)


class JointStateDecoder:
    """Decodes chunks of messages with the layout of one first message (see the module doc)."""

    def __init__(self, layout: JointStateLayout, first: bytes) -> None:
        self.layout = layout
        self.first = np.frombuffer(first, dtype=np.uint8)

    @classmethod
    def for_message(cls, first: bytes, deserialize: Callable[[bytes], Any],
                    names: Sequence[str] = ()) -> JointStateDecoder | None:
        """A decoder for messages laid out like ``first``, or None when ``first`` does not have a plain
        layout, its names do not start with ``names``, or ``deserialize`` (the library decoder) reads
        other names or positions from it."""
        layout = joint_state_layout(first)
        if layout is None or layout.names[: len(names)] != tuple(names):
            return None
        msg = deserialize(first)
        fast = np.frombuffer(first, dtype="<f8", count=len(layout.names), offset=layout.position)
        if tuple(msg.name) != layout.names or not np.array_equal(fast, np.asarray(msg.position), equal_nan=True):
            return None
        return cls(layout, first)

    def decode(self, chunk: Sequence[bytes]) -> JointStates | None:
        """The messages of ``chunk``, or None if one of them differs from the layout."""
        layout = self.layout
        if not chunk or any(len(raw) != layout.size for raw in chunk):
            return None
        rows = np.frombuffer(b"".join(chunk), dtype=np.uint8).reshape(len(chunk), layout.size)
        if not (rows[:, layout.fixed] == self.first[layout.fixed]).all():
            return None
        n = len(layout.names)

        def floats(offset: int) -> np.ndarray:
            return np.ascontiguousarray(rows[:, offset: offset + 8 * n]).view("<f8")

        sec = np.ascontiguousarray(rows[:, 4:8]).view("<i4").ravel().astype(np.int64)
        nanosec = np.ascontiguousarray(rows[:, 8:12]).view("<u4").ravel().astype(np.int64)
        return JointStates(sec * 1_000_000_000 + nanosec, floats(layout.position), floats(layout.velocity),
                           floats(layout.effort))


def decode_each(chunk: Sequence[bytes], deserialize: Callable[[bytes], Any], names: Sequence[str],
                first_index: int = 0, effort_required: bool = True) -> JointStates:
    """The first ``len(names)`` columns of every message of ``chunk``, one message at a time with the
    library decoder ``deserialize``; :class:`JointStateLayoutError` (its index counted from
    ``first_index``) for a message that does not start with ``names`` or has fewer positions or
    velocities (or efforts, when ``effort_required``; else missing efforts are zeros)."""
    n = len(names)
    expected = tuple(names)
    stamp = np.empty(len(chunk), dtype=np.int64)
    position, velocity, effort = (np.empty((len(chunk), n)) for _ in range(3))
    for i, raw in enumerate(chunk):
        msg = deserialize(raw)
        short_effort = len(msg.effort) < n
        if (tuple(msg.name[:n]) != expected or min(len(msg.position), len(msg.velocity)) < n
                or (effort_required and short_effort)):
            raise JointStateLayoutError(first_index + i, msg.name, names)
        stamp[i] = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        position[i] = msg.position[:n]
        velocity[i] = msg.velocity[:n]
        effort[i] = 0.0 if short_effort else msg.effort[:n]
    return JointStates(stamp, position, velocity, effort)


class ChunkDecoder:
    """Decodes the chunks of one topic in order: at fixed offsets (:class:`JointStateDecoder`, its
    layout from the first message) where a chunk allows it, else with :func:`decode_each`."""

    def __init__(self, deserialize: Callable[[bytes], Any], names: Sequence[str], effort_required: bool = True) -> None:
        self.deserialize = deserialize
        self.names = tuple(names)
        self.effort_required = effort_required
        self.fast: JointStateDecoder | None = None
        self.decoded = 0  # messages decoded so far

    def decode(self, chunk: Sequence[bytes]) -> JointStates:
        """The messages of ``chunk``; :class:`JointStateLayoutError` for one without the expected names."""
        if not chunk:
            return JointStates.concatenate([], len(self.names))
        if self.decoded == 0:
            self.fast = JointStateDecoder.for_message(chunk[0], self.deserialize, self.names)
        states = self.fast.decode(chunk) if self.fast is not None else None
        if states is None:
            states = decode_each(chunk, self.deserialize, self.names, self.decoded, self.effort_required)
        self.decoded += len(chunk)
        return states
