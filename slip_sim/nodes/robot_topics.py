"""``interface: hardware``: the robot side of the biped's simulator node, the topics of docs/hardware.md.
Each tick's four sensor messages (``/joint_states``, ``/imu/data``, ``/left_foot/wrench``,
``/right_foot/wrench``) are published from the sensor models' readings and once more, unchanged, for a
layer activated while a lockstep tick waits. The effort command answers the tick whose sensors went out
last, and the first tick waits until the control side's readers of these topics are matched and an effort
publisher is (docs/hardware.md's contract of a lockstep plant)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rclpy.publisher import Publisher
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray

from slip_msgs_py import biped_wire as wire
from slip_msgs_py import hardware_wire as hw
from slip_msgs_py import topics
from slip_sim.runtime.sensors import BipedSensorParameters
from slip_sim.shared.signals import BipedReadings


class RobotTopics:
    """The sensor publishers and the effort subscription (``on_effort``) of ``node``."""

    def __init__(self, node: Node, sensors: BipedSensorParameters,
                 on_effort: Callable[[Float64MultiArray], None]) -> None:
        self.node = node
        self.joints = node.create_publisher(JointState, topics.HW_JOINT_STATES.name, topics.RELIABLE)
        self.imu = node.create_publisher(Imu, topics.IMU.name, topics.RELIABLE)
        self.wrenches = [node.create_publisher(WrenchStamped, t.name, topics.RELIABLE) for t in topics.FOOT_WRENCHES]
        self.publishers: tuple[Publisher, ...] = (self.joints, self.imu, *self.wrenches)
        self.efforts = node.create_subscription(Float64MultiArray, topics.EFFORT_COMMANDS.name, on_effort,
                                                topics.RELIABLE)
        self.imu_variances = (sensors.pitch_noise ** 2, sensors.gyro_noise ** 2, sensors.accel_noise ** 2)
        self.messages: tuple[JointState | None, Imu | None, WrenchStamped | None, WrenchStamped | None] = (
            None, None, None, None)
        self.stamp = 0  # the tick whose sensors went out last: an effort command arriving now answers it

    def publish(self, stamp: int, readings: BipedReadings, period: float) -> None:
        """Tick ``stamp``'s sensor messages, stamped with the time the readings were taken (the messages
        are reused: building nested messages costs more than publishing them)."""
        taken = wire.seconds_to_ns(readings.stamp * period)
        joints, imu, left, right = self.messages
        joints = hw.joint_states_message(taken, readings, joints)
        imu = hw.imu_message(taken, readings, self.imu_variances, imu)
        left = hw.wrench_message(taken, readings.foot_forces[0], 0, left)
        right = hw.wrench_message(taken, readings.foot_forces[1], 1, right)
        self.messages = (joints, imu, left, right)
        self.stamp = stamp
        self.republish()

    def republish(self) -> None:
        """The last tick's messages (again: the sensors are not read again); none before the first."""
        if self.messages[0] is None:
            return
        for publisher, message in zip(self.publishers, self.messages, strict=True):
            publisher.publish(message)

    def readers_matched(self, also: Sequence[Publisher] = ()) -> bool:
        """Every reader the graph shows of these topics (and of ``also``'s) is matched, and each has one; and
        an effort publisher is matched (the controller manager makes it when the layers are activated)."""
        node = self.node
        return self.efforts.get_publisher_count() >= 1 and all(
            p.get_subscription_count() >= max(1, len(node.get_subscriptions_info_by_topic(p.topic_name)))
            for p in [*also, *self.publishers])
