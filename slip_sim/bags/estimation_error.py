"""The estimation error of a bag recorded with ``interface: hardware``: the state estimator's events
(``/slip/events/*``, what the control layers and the per-stride analysis use) against the simulator's
exact ones (``/slip/truth/events/*``, for evaluation only; a robot's bag has none).

Each estimated event is paired with the true event of the same kind and leg just before it (the
estimator detects an event at the first tick after it, or later with latency and force thresholds).
At a stride the section state is compared: the estimator's at its detection tick against the true one
at the exact touchdown, so the error includes the motion of the detection delay (about one tick).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from slip_msgs_py import biped_wire as wire
from slip_sim.bags.analysis import SECTION_KEYS, section_of
from slip_sim.bags.errors import BagError
from slip_sim.bags.reader import open_bag

KINDS = ("touchdown", "liftoff", "stride")
ESTIMATED_TOPICS = {kind: f"/slip/events/{kind}" for kind in KINDS}
TRUTH_TOPICS = {kind: f"/slip/truth/events/{kind}" for kind in KINDS}
#: an estimated event more than this after the latest true one of its kind and leg is unpaired (s)
MAX_DELAY = 0.1


@dataclass(frozen=True)
class ErrorStats:
    """Estimated minus true over the paired events."""

    mean: float
    rms: float
    max_abs: float

    @classmethod
    def of(cls, errors: Sequence[float]) -> ErrorStats:
        e = np.asarray(errors, dtype=float)
        if e.size == 0:
            return cls(math.nan, math.nan, math.nan)
        return cls(float(e.mean()), float(np.sqrt(np.mean(e * e))), float(np.max(np.abs(e))))


@dataclass
class EstimationError:
    """How far the estimator's events are from the truth's."""

    strides: int  # stride events paired
    section: dict[str, ErrorStats]  # SECTION_KEYS -> error in that key's unit (m/s, deg, deg/s)
    mean_speed: ErrorStats  # m/s, the stride's mean speed
    delay_ms: dict[str, ErrorStats]  # kind -> detection delay (ms)
    paired: dict[str, int]  # kind -> events paired
    unpaired: dict[str, int]  # kind -> estimated events without a true one before them

    def summary(self) -> dict[str, Any]:
        def stats(s: ErrorStats) -> dict[str, float]:
            return {"mean": s.mean, "rms": s.rms, "max_abs": s.max_abs}

        return {"strides": self.strides, "section": {k: stats(v) for k, v in self.section.items()},
                "mean_speed": stats(self.mean_speed), "delay_ms": {k: stats(v) for k, v in self.delay_ms.items()},
                "paired": self.paired, "unpaired": self.unpaired}


Event = tuple[float, Any]  # (stamp s, message)


def read_events(path: str) -> tuple[dict[str, list[Event]], dict[str, list[Event]]] | None:
    """The estimated and true events of a bag, or None when it has no truth (not a hardware-interface
    run from the simulator)."""
    reader = open_bag(path)
    try:
        if not any(c.topic in TRUTH_TOPICS.values() for c in reader.connections):
            return None
        names = {**{t: ("estimated", k) for k, t in ESTIMATED_TOPICS.items()},
                 **{t: ("truth", k) for k, t in TRUTH_TOPICS.items()}}
        out: dict[str, dict[str, list[Event]]] = {"estimated": {k: [] for k in KINDS}, "truth": {k: [] for k in KINDS}}
        wanted = [c for c in reader.connections if c.topic in names]
        for connection, _, raw in reader.messages(connections=wanted):
            msg: Any = reader.deserialize(raw, connection.msgtype)
            side, kind = names[connection.topic]
            out[side][kind].append((wire.stamp_ns(msg.header.stamp) * 1e-9, msg))
    except Exception as exc:
        raise BagError(f"{path}: unreadable events ({type(exc).__name__}: {str(exc)[:80]})") from None
    finally:
        reader.close()
    return out["estimated"], out["truth"]


def _leg(msg: Any) -> float:
    return wire.event_fields(msg).get("event_leg", -1.0)


def pair(estimated: Sequence[Event], truth: Sequence[Event]) -> list[tuple[Event, Event]]:
    """Each estimated event with the latest true event of the same leg at or before it (within
    ``MAX_DELAY``), each true event used once."""
    pairs: list[tuple[Event, Event]] = []
    used: set[int] = set()
    truth_legs = [_leg(msg) for _, msg in truth]  # parsed once, not once per estimated event
    for event in estimated:
        leg = _leg(event[1])
        candidates = [i for i, (t, _) in enumerate(truth)
                      if i not in used and t <= event[0] + 1e-9 and event[0] - t <= MAX_DELAY
                      and truth_legs[i] == leg]
        if candidates:
            best = max(candidates, key=lambda i: truth[i][0])
            used.add(best)
            pairs.append((event, truth[best]))
    return pairs


def estimation_error(estimated: dict[str, list[Event]], truth: dict[str, list[Event]]) -> EstimationError:
    delays: dict[str, ErrorStats] = {}
    paired: dict[str, int] = {}
    unpaired: dict[str, int] = {}
    section_errors: dict[str, list[float]] = {key: [] for key in SECTION_KEYS}
    speed_errors: list[float] = []
    strides = 0
    for kind in KINDS:
        pairs = pair(estimated[kind], truth[kind])
        paired[kind] = len(pairs)
        unpaired[kind] = len(estimated[kind]) - len(pairs)
        delays[kind] = ErrorStats.of([1e3 * (e[0] - t[0]) for e, t in pairs])
        if kind != "stride":
            continue
        strides = len(pairs)
        for (_, e_msg), (_, t_msg) in pairs:
            e_section, t_section = section_of(wire.state_from(e_msg)), section_of(wire.state_from(t_msg))
            for key in SECTION_KEYS:
                section_errors[key].append(e_section[key] - t_section[key])
            speed_errors.append(wire.event_fields(e_msg)["mean_speed"] - wire.event_fields(t_msg)["mean_speed"])
    return EstimationError(strides, {k: ErrorStats.of(v) for k, v in section_errors.items()},
                           ErrorStats.of(speed_errors), delays, paired, unpaired)


def bag_estimation_error(path: str) -> EstimationError | None:
    """The estimation error of the run in ``path``; None when the bag has no truth."""
    events = read_events(path)
    return None if events is None else estimation_error(*events)
