"""``slip-stride-layer``: the stride-to-stride layer node. After each stride it updates the desired
speed with :class:`slip_control.laws.biped.SpeedRegulator` (5.33-5.34) from the stride's mean speed,
answering on ``/slip/stride_layer/references`` with the stride event's stamp."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from rcl_interfaces.msg import ParameterDescriptor
from sensor_msgs.msg import JointState

from slip_control.laws.biped import SpeedRegulator
from slip_control.nodes.layer_node import LayerNode, run_layer
from slip_msgs_py import biped_wire as wire
from slip_msgs_py import topics


class StrideLayerNode(LayerNode):
    ROLE = "stride"
    KEYS = ("commanded_speed", "speed_integral_gain", "speed_reset_window")

    def __init__(self, name: str = "slip_stride_layer", cli_args: list[str] | None = None) -> None:
        self.regulator = SpeedRegulator(0.0, 0.0)
        super().__init__(name, cli_args)
        initial = 0.0
        if self.model_config is not None:
            initial = float(self.model_config.guess.get("speed_integral_mps", 0.0))
        self.declare_parameter("initial_integral", initial, ParameterDescriptor(
            description="speed integrator at start, sum of (v_cmd - v_avg) [m/s]"))
        self.regulator.integral = float(self.get_parameter("initial_integral").value)

    def rebuild(self) -> None:
        g = self.gains()
        integral = self.regulator.integral
        self.regulator = SpeedRegulator(g.commanded_speed, g.speed_integral_gain, g.speed_reset_window, integral)

    def make_interfaces(self) -> None:
        self.pub = self.create_publisher(
            JointState, topics.STRIDE_LAYER_REFERENCES.name, topics.RELIABLE
        )
        self.create_subscription(JointState, topics.STRIDE.name, self._on_stride, topics.RELIABLE)

    def _on_stride(self, msg: JointState) -> None:
        if not self.active:
            return
        try:
            fields = wire.event_fields(msg, required=("mean_speed",))
        except wire.WireError as exc:  # a malformed stride event must not poison the integrator
            self.get_logger().error(str(exc))
            return
        desired = self.regulator.on_stride(fields["mean_speed"])
        self.pub.publish(wire.reference_update(msg.header.stamp, {"desired_speed": desired}))


def main(argv: Sequence[str] | None = None) -> int:
    return run_layer("slip-stride-layer", StrideLayerNode, argv)


if __name__ == "__main__":
    sys.exit(main())
