"""Decoding ``sensor_msgs/JointState`` CDR bytes in bulk, at fixed byte offsets.

Every ``/slip/joint_states`` message of a run has the same byte layout: the same names, frame id and
array lengths; only the stamp and the float64 values change. :class:`JointStateDecoder` takes the
layout from the first message (little-endian CDR), checks it once against the library decoder, and
then decodes a chunk of messages as numpy views at those offsets, after checking that every other
byte of every message equals the first message's. A chunk that differs anywhere is refused (``None``)
and the caller decodes it message by message. bench/bag_decode.py compares this with rosbags' and
mcap-ros2's decoders on a 1,000-stride bag.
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
    """Decoded messages: header stamps (s) and one row of each array per message."""

    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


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
        return JointStates((sec * 1_000_000_000 + nanosec) * 1e-9, floats(layout.position), floats(layout.velocity),
                           floats(layout.effort))
