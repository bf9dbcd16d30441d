"""``slip-record``: the recorder node. Raw (serialized) subscriptions to every slip topic, ``/clock``
and ``/parameter_events`` (and the sensor, command and truth topics when the ``config`` has
``interface: hardware``), written byte for byte to a rosbag2 bag by :class:`slip_sim.bags.writer.BagRecorder`
(``rclpy.serialization.serialize_message`` would add trailing bytes to JointState that rosbags rejects).
On shutdown (SIGINT/SIGTERM) the bag is closed and the per-topic counts are logged."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Sequence

from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription

from slip_msgs_py import topics
from slip_msgs_py.status_wire import RecorderMatched
from slip_sim.bags.errors import RecordingError
from slip_sim.bags.writer import BagRecorder
from slip_sim.config import ConfigError, load_config, resolve_config_path
from slip_sim.nodes.recorder_watch import RECORDER_NODE
from slip_sim.shared.node_main import run_node, spin_then_drain, take_all


def get_message(type_name: str) -> type:
    """The Python class of a ROS type name like ``sensor_msgs/msg/JointState``."""
    package, kind, name = type_name.split("/")
    message_class: type = getattr(importlib.import_module(f"{package}.{kind}"), name)
    return message_class


#: 20,000 untaken messages per topic (20 s at 1 kHz) before the reader itself would drop the oldest
RECORD_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=20_000)


class RecorderNode(Node):
    def __init__(self, cli_args: list[str] | None = None) -> None:
        super().__init__(RECORDER_NODE, cli_args=cli_args)
        self.declare_parameter("output", "", ParameterDescriptor(description="bag directory to create"))
        self.declare_parameter("storage", "mcap", ParameterDescriptor(description="mcap | sqlite3"))
        self.declare_parameter("config", "", ParameterDescriptor(description="model YAML stored in the metadata"))
        output = str(self.get_parameter("output").value)
        if not output:
            raise RecordingError("parameter 'output' (the bag directory to create) is required")
        custom: dict[str, str] = {}
        config = str(self.get_parameter("config").value)
        if config:
            custom = {"slip_biped.config_path": config, "slip_biped.config": resolve_config_path(config).read_text()}
        self.recorder = BagRecorder(output, str(self.get_parameter("storage").value), custom).__enter__()
        self.subscriptions_by_topic: dict[str, Subscription] = {}
        hardware = bool(config) and load_config(config).interface == "hardware"
        recorded = (*topics.ALL_TOPICS, *(topics.HARDWARE_TOPICS if hardware else ()), topics.PARAMETER_EVENTS)
        for topic in recorded:
            self.recorder.add_topic(topic.name, topic.type_name)
            msg_type = get_message(topic.type_name)
            qos = topics.LATCHED_HISTORY if topic.latched else RECORD_QOS
            self.subscriptions_by_topic[topic.name] = self.create_subscription(
                msg_type, topic.name, self._writer_for(topic.name), qos, raw=True)
        # The simulator holds its first tick until every publisher it can see is matched here (volatile
        # topics drop what is published before matching; discovery on a loaded machine takes seconds).
        self.pub_matched = self.create_publisher(DiagnosticStatus, topics.RECORDER_STATUS.name, topics.LATCHED)
        self.reported: tuple[int, ...] | None = None
        self.create_timer(0.05, self._report_matched)

    def _report_matched(self) -> None:
        counts = tuple(s.get_publisher_count() for s in self.subscriptions_by_topic.values())
        if counts == self.reported:
            return
        self.reported = counts
        matched = dict(zip(self.subscriptions_by_topic, counts, strict=True))
        self.pub_matched.publish(RecorderMatched(str(self.recorder.path), matched).to_status())

    def _writer_for(self, topic: str) -> Callable[[bytes], None]:
        def write(data: bytes) -> None:
            self.recorder.write(topic, data)
            take_all(self.subscriptions_by_topic, self.recorder.write)  # ~3 messages per 1 kHz tick

        return write

    def finish(self) -> None:
        self.recorder.close()
        counts = ", ".join(f"{t}={n}" for t, n in sorted(self.recorder.counts.items()))
        self.get_logger().info(f"bag {self.recorder.path} closed: {counts}")
        rec = self.recorder
        if rec.clock_gaps:
            self.get_logger().error(f"DROPS: {rec.clock_missing} control ticks missing from /clock in "
                                    f"{rec.clock_gaps} gap(s)")
        else:
            self.get_logger().info("no drops: /clock has every control tick")


def record(node: RecorderNode) -> None:
    """Record until SIGINT/SIGTERM, then drain (bring-up stops the recorder first, publishers still up)."""
    spin_then_drain(node, lambda: node.recorder.total)


def main(argv: Sequence[str] | None = None) -> int:
    return run_node("slip-record", RecorderNode, record, (RecordingError, ConfigError, OSError), argv,
                    RecorderNode.finish, own_signals=True)


if __name__ == "__main__":
    sys.exit(main())
