"""``slip-event-layer``: the event-to-event layer node. At each touchdown it updates the trunk
reference (5.31) and at each liftoff the landing angle (5.32) with
:class:`slip_control.laws.biped.TransitionRegulator`, answering on ``/slip/event_layer/references``
with the event's stamp. The references in effect and the state come with the event message."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from sensor_msgs.msg import JointState

from slip_control.laws.biped import TransitionRegulator
from slip_control.nodes.layer_node import LayerNode, run_layer
from slip_msgs_py import biped_wire as wire
from slip_msgs_py import topics


class EventLayerNode(LayerNode):
    ROLE = "event"
    KEYS = ("trunk_regulator_gain_deg", "trunk_base_deg", "leg_regulator_gain_deg", "leg_base_deg")

    def __init__(self, name: str = "slip_event_layer", cli_args: list[str] | None = None) -> None:
        self.regulator = TransitionRegulator(0.0, 0.0, 0.0, 0.0)
        super().__init__(name, cli_args)

    def rebuild(self) -> None:
        g = self.gains()
        self.regulator = TransitionRegulator(g.trunk_regulator_gain, g.trunk_base, g.leg_regulator_gain, g.leg_base)

    def make_interfaces(self) -> None:
        self.pub = self.create_publisher(
            JointState, topics.EVENT_LAYER_REFERENCES.name, topics.RELIABLE
        )
        self.create_subscription(JointState, topics.TOUCHDOWN.name, lambda m: self._on_event(m, True),
                                 topics.RELIABLE)
        self.create_subscription(JointState, topics.LIFTOFF.name, lambda m: self._on_event(m, False),
                                 topics.RELIABLE)

    def _on_event(self, msg: JointState, touchdown: bool) -> None:
        if not self.active:
            return
        try:
            obs, refs = wire.observation_from(msg)
        except wire.WireError as exc:  # a malformed event: no update (the simulator keeps its references)
            self.get_logger().error(str(exc))
            return
        if touchdown:
            self.regulator.on_touchdown(obs.x_dot, refs)
            update = {"trunk_reference": refs.trunk_reference}
        else:
            self.regulator.on_liftoff(obs.x_dot, refs)
            update = {"landing_angle_reference": refs.landing_angle}
        self.pub.publish(wire.reference_update(msg.header.stamp, update))


def main(argv: Sequence[str] | None = None) -> int:
    return run_layer("slip-event-layer", EventLayerNode, argv)


if __name__ == "__main__":
    sys.exit(main())
