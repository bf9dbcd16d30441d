"""``slip-real-time``: the real-time layer node. Answers every ``/slip/joint_states`` with the hip
torques of :class:`slip_control.laws.biped.RealTimeLaw` on ``/slip/hip_torque_cmd``, stamped with
the state it answers. Run several under different names (``--ros-args -r __node:=NAME``) to swap laws
at runtime (e.g. without / with speed feedback)."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from sensor_msgs.msg import JointState

from slip_control.laws.biped import RealTimeLaw
from slip_control.nodes.layer_node import LayerNode, run_layer
from slip_msgs_py import biped_wire as wire
from slip_msgs_py import topics


class RealTimeNode(LayerNode):
    KEYS = ("trunk_kp", "trunk_kd", "leg_kp", "leg_kd", "stance_speed_gain", "flight_speed_gain")

    def __init__(self, name: str = "slip_real_time") -> None:
        self.law = RealTimeLaw()
        self.command: JointState | None = None
        super().__init__(name)

    def rebuild(self) -> None:
        g = self.gains()
        self.law = RealTimeLaw(g.trunk_kp, g.trunk_kd, g.leg_kp, g.leg_kd, g.stance_speed_gain, g.flight_speed_gain)

    def make_interfaces(self) -> None:
        self.pub = self.create_publisher(JointState, topics.HIP_TORQUE_CMD.name, topics.RELIABLE)
        self.create_subscription(JointState, topics.JOINT_STATES.name, self._on_state, topics.NEWEST_ONLY)

    def _on_state(self, msg: JointState) -> None:
        if not self.active:
            return
        try:
            obs, refs = wire.observation_from(msg)
        except wire.WireError as exc:
            self.get_logger().error(str(exc))
            return
        self.command = wire.command_message(msg.header.stamp, self.law.torques(obs, refs), self.command)
        self.pub.publish(self.command)


def main(argv: Sequence[str] | None = None) -> int:
    return run_layer("slip-real-time", RealTimeNode, argv)


if __name__ == "__main__":
    sys.exit(main())
