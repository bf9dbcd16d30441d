"""``slip-real-time``: the real-time layer node. Answers every ``/slip/joint_states`` with the hip
torques of :class:`slip_control.laws.biped.RealTimeLaw` on ``/slip/hip_torque_cmd``, stamped with
the state it answers. Run several under different names (``--ros-args -r __node:=NAME``) to swap laws
at runtime (e.g. without / with speed feedback).

``activation_ramp_ticks`` (default 0): after each activation, blend from the torque the robot applied
(the state's hip ``effort``) to the law's over this many ticks (:mod:`slip_control.laws.bumpless`).

``command_interface`` (read-only, default ``slip``): ``effort_controller`` sends the torques straight to a
ros2_control robot, std_msgs/Float64MultiArray ``[left_hip, right_hip]`` on ``/effort_controller/commands``
(a forward_command_controller), with no controller manager, watchdog or safe policy between; with
``interface: hardware`` slip-bringup keeps the default and ``slip-controller-manager`` forwards the
commands."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from lifecycle_msgs.msg import State
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from slip_control.laws.biped import RealTimeLaw
from slip_control.laws.bumpless import MAX_RAMP_TICKS, ActivationRamp
from slip_control.nodes.layer_node import LayerNode, run_layer
from slip_msgs_py import biped_wire as wire
from slip_msgs_py import hardware_wire as hw
from slip_msgs_py import topics
from slip_sim.config import ConfigError
from slip_sim.shared.params import ParameterError

#: ``command_interface``: where the torques go
COMMAND_INTERFACES = ("slip", "effort_controller")


class RealTimeNode(LayerNode):
    ROLE = "real_time"
    KEYS = ("trunk_kp", "trunk_kd", "leg_kp", "leg_kd", "stance_speed_gain", "flight_speed_gain")

    def __init__(self, name: str = "slip_real_time", cli_args: list[str] | None = None, chained: bool = False) -> None:
        #: chained into the controller manager's tick: it calls :meth:`answer` in memory (no state subscription)
        self.chained = chained
        self.law = RealTimeLaw()
        self.ramp = ActivationRamp(0)
        self.command: JointState | None = None
        self.effort: Float64MultiArray | None = None
        super().__init__(name, cli_args)
        self.declare_parameter("activation_ramp_ticks", 0, ParameterDescriptor(
            description="after each activation, blend from the applied hip torque to the law's over this many "
            "control ticks (0: switch at once)",
            integer_range=[IntegerRange(from_value=0, to_value=MAX_RAMP_TICKS, step=1)]))
        self.rebuild()

    def check_parameter(self, p: Parameter) -> None:
        if p.name == "activation_ramp_ticks":
            try:
                ActivationRamp(p.value)
            except ValueError as exc:
                raise ParameterError(str(exc)) from None

    def rebuild(self) -> None:
        g = self.gains()
        self.law = RealTimeLaw(g.trunk_kp, g.trunk_kd, g.leg_kp, g.leg_kd, g.stance_speed_gain, g.flight_speed_gain)
        if self.has_parameter("activation_ramp_ticks"):
            self.ramp = ActivationRamp(int(self.get_parameter("activation_ramp_ticks").value))

    def on_transition(self, state: int) -> None:
        if state == State.PRIMARY_STATE_ACTIVE:
            self.ramp.restart()

    def make_interfaces(self) -> None:
        interface = self.declare_parameter("command_interface", "slip", ParameterDescriptor(
            description="slip: stamped JointState on /slip/hip_torque_cmd; effort_controller: Float64MultiArray "
            "[left_hip, right_hip] on /effort_controller/commands (a ros2_control robot)", read_only=True)).value
        if interface not in COMMAND_INTERFACES:
            raise ConfigError(f"command_interface:={interface}: allowed {', '.join(COMMAND_INTERFACES)}")
        self.to_effort_controller = interface == "effort_controller"
        if self.to_effort_controller:
            self.pub_effort = self.create_publisher(Float64MultiArray, topics.EFFORT_COMMANDS.name, topics.RELIABLE)
        else:
            self.pub = self.create_publisher(JointState, topics.HIP_TORQUE_CMD.name, topics.RELIABLE)
        if not self.chained:
            self.create_subscription(JointState, topics.JOINT_STATES.name, self._on_state, topics.NEWEST_ONLY)

    def _on_state(self, msg: JointState) -> None:
        if not self.active:
            return
        try:
            self.answer(msg)
        except wire.WireError as exc:
            self.get_logger().error(str(exc))

    def answer(self, msg: JointState) -> tuple[float, float]:
        """The hip torques answering the state ``msg``, published (:class:`wire.WireError`: a bad state)."""
        obs, refs = wire.observation_from(msg)
        left, right = self.ramp.apply(wire.applied_torques(msg), self.law.torques(obs, refs))
        self._publish(msg, (left, right))
        return left, right

    def _publish(self, msg: JointState, torques: tuple[float, float]) -> None:
        if self.to_effort_controller:
            self.effort = hw.effort_command(torques, self.effort)
            self.pub_effort.publish(self.effort)
            return
        self.command = wire.command_message(msg.header.stamp, torques, self.command)
        self.pub.publish(self.command)


def main(argv: Sequence[str] | None = None) -> int:
    return run_layer("slip-real-time", RealTimeNode, argv)


if __name__ == "__main__":
    sys.exit(main())
