"""``slip-one-leg-real-time``: the real-time layer of the one-leg models (Trunk-SLIP, actuated-SLIP);
``slip-monopod-real-time`` is its old name (an alias that says so).

Answers every ``/slip/joint_states`` with the command of
:mod:`slip_control.laws.one_leg` (stance hip torque ``hip`` effort, landing angle
``landing_angle`` position; :mod:`slip_msgs_py.one_leg_wire`) on ``/slip/hip_torque_cmd``, stamped with
the state it answers. The law is the configuration's: ``config:=<trunk-slip or actuated-slip YAML>``
is required. Its gains are ROS parameters with the YAML keys, units and ranges (Trunk-SLIP: the
``control`` section, e.g. ``kp``, ``kd``, ``trunk_reference_deg``, ``landing_angle_deg``, plus the text
``feedback_case``; actuated-SLIP: ``hip_torque``, ``landing_angle_deg``); a set outside the range is
rejected with the reason.

A managed node, a :class:`slip_control.nodes.layer_node.LayerNode` (the state machine, the
``~/change_state`` / ``~/get_state`` services, the gains as validated parameters); only where its
gains and their defaults come from is its own (:meth:`OneLegRealTimeNode.load_defaults`). Its default
name is the real-time role's (``slip_real_time``), so ``/slip/switch_controller`` and ``slip-bringup``
activate it as they do the biped's.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from slip_control.laws.one_leg import OneLegRealTimeLaw
from slip_control.laws.trunk_slip import FEEDBACK_CASES, TrunkSlipControlParameters
from slip_control.nodes.layer_node import LayerNode, run_layer
from slip_msgs_py import one_leg_wire as wire
from slip_msgs_py import topics
from slip_sim.closed_loop.registry import MODEL_SPECS, ONE_LEG_MODELS, real_time_law
from slip_sim.config import ConfigError, load_config
from slip_sim.models.actuated_slip import ActuatedSlipParameters
from slip_sim.shared.params import ParameterError, from_mapping, to_mapping

#: the actuated-SLIP parameters its law uses (the rest of ``physical`` is the plant's)
ACTUATED_KEYS = ("hip_torque", "landing_angle_deg")


class OneLegRealTimeNode(LayerNode):
    """The one-leg real-time layer as a managed node."""

    ROLE = "real_time"
    CONFIG_DESCRIPTION = "trunk-slip or actuated-slip model YAML: the law and its default gains"

    def __init__(self, name: str = "slip_real_time", cli_args: list[str] | None = None) -> None:
        self.law: OneLegRealTimeLaw | None = None
        self.command: JointState | None = None
        super().__init__(name, cli_args)

    def load_defaults(self, path: str) -> Mapping[str, float]:
        """The model's gains: ``config`` is required; Trunk-SLIP adds the ``feedback_case`` parameter."""
        if not path:
            raise ConfigError("parameter 'config' is required (config/trunk_slip_*.yaml or config/actuated_slip.yaml)")
        self.model_config = self.slip_config = load_config(path)
        self.model = self.slip_config.model
        if self.model not in ONE_LEG_MODELS:
            raise ConfigError(f"{path}: slip-one-leg-real-time runs {', '.join(ONE_LEG_MODELS)}; got {self.model} "
                              "(the biped's real-time layer is slip-real-time)")
        if MODEL_SPECS[self.model].control is not None:  # Trunk-SLIP: gains in the control section
            self.gains_class = TrunkSlipControlParameters
            defaults = to_mapping(self.slip_config.control)
            self.declare_parameter("feedback_case", str(self.slip_config.control.feedback_case), ParameterDescriptor(
                description=f"Trunk-SLIP feedback case, one of {', '.join(FEEDBACK_CASES)}"))
        else:
            self.gains_class = ActuatedSlipParameters
            defaults = {k: v for k, v in to_mapping(self.slip_config.physical).items() if k in ACTUATED_KEYS}
        self.KEYS = tuple(defaults)
        return defaults

    def wire_model(self) -> str:
        return self.model

    def check_parameter(self, p: Parameter) -> None:
        if p.name == "feedback_case" and p.value not in FEEDBACK_CASES:
            raise ParameterError(f"feedback_case={p.value!r} is unknown; allowed: {', '.join(FEEDBACK_CASES)}")

    def rebuild(self) -> None:
        values = {key: float(self.get_parameter(key).value) for key in self.KEYS}
        config = self.slip_config
        if MODEL_SPECS[self.model].control is not None:
            control = TrunkSlipControlParameters.from_section(
                {**values, "feedback_case": str(self.get_parameter("feedback_case").value)})
            self.law = real_time_law(self.model, config.physical, control)
        else:
            physical = from_mapping(ActuatedSlipParameters, {**to_mapping(config.physical), **values})
            self.law = real_time_law(self.model, physical, None)

    def make_interfaces(self) -> None:
        self.pub = self.create_publisher(JointState, topics.HIP_TORQUE_CMD.name, topics.RELIABLE)
        self.create_subscription(JointState, topics.JOINT_STATES.name, self._on_state, topics.RELIABLE)

    def _on_state(self, msg: JointState) -> None:
        if not self.active or self.law is None:
            return
        try:
            obs = wire.observation_from(msg)
        except wire.WireError as exc:
            self.get_logger().error(str(exc))
            return
        torque, beta = self.law.command(obs)
        self.command = wire.command_message(msg.header.stamp, torque, beta, self.command)
        self.pub.publish(self.command)


def main(argv: Sequence[str] | None = None) -> int:
    return run_layer("slip-one-leg-real-time", OneLegRealTimeNode, argv)


def main_old_name(argv: Sequence[str] | None = None) -> int:
    """``slip-monopod-real-time``: the old name; says so on stderr and runs ``slip-one-leg-real-time``."""
    print("slip-monopod-real-time: this executable is now slip-one-leg-real-time (same arguments); running it",
          file=sys.stderr)
    return main(argv)


if __name__ == "__main__":
    sys.exit(main())
