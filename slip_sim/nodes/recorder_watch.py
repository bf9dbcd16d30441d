"""What a node knows of a running ``slip-record``: its latched report (``/slip/recorder/matched``) of
how many publishers its subscription on each topic has matched.

The two ends of a publisher/subscriber pair match at different times, and a volatile reliable topic
loses what is sent before the subscriber's end has matched, so the simulator (before its first tick)
and ``slip-bag play`` (before its first message) wait until the recorder reports every publisher they
can see as matched. Light on purpose (rclpy and diagnostic_msgs only): the simulator imports it.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node

from slip_msgs_py import topics
from slip_msgs_py.status_wire import RecorderMatched

RECORDER_NODE = "slip_recorder"  # slip-record's node name


class RecorderWatch:
    """The latest recorder report seen by ``node`` (None until one arrives)."""

    def __init__(self, node: Node) -> None:
        self.matched: dict[str, int] | None = None
        #: the latest report of each recorder, by its bag directory (a respawned recorder writes a new one)
        self.by_bag: dict[str, dict[str, int]] = {}
        node.create_subscription(DiagnosticStatus, topics.RECORDER_STATUS.name, self._on_status, topics.LATCHED)

    def _on_status(self, msg: Any) -> None:
        report = RecorderMatched.from_status(msg)
        self.matched = dict(report.counts)
        self.by_bag[report.bag] = self.matched

    def has_matched(self, node: Node, played: Iterable[str] | None = None, bag: str | None = None) -> bool:
        """A report has come (from the recorder writing ``bag``, if given), and the recorder has matched
        every publisher ``node`` sees on each of ``played`` that it records (default: every topic it
        records but ``/parameter_events``, whose publishers are every node's)."""
        matched = self.matched if bag is None else self.by_bag.get(bag)
        if matched is None:
            return False
        names = ([t for t in matched if t != topics.PARAMETER_EVENTS.name] if played is None
                 else [t for t in played if t in matched])
        return all(matched[t] >= node.count_publishers(t) for t in names)
