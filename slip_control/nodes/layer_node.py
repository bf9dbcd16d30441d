"""Common plumbing of the three control-layer nodes: a lifecycle (managed) node whose gains are
ROS parameters with declared ranges, validated by the same :mod:`slip_sim.params` specs as the YAML
files (an out-of-range set is rejected with the reason), and a law object rebuilt on every change.

Subscriptions are created at *configure*, so an inactive node is already matched with the
simulator and answers the very next message once activated (bumpless switching); outputs go through
lifecycle publishers and callbacks do nothing while inactive.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter

from slip_control.laws.biped import BipedControlParameters
from slip_sim.config import ConfigError, ModelConfig, load_config
from slip_sim.params import ParameterError, from_mapping, specs, to_mapping


class LayerNode(LifecycleNode):
    """A control layer as a lifecycle node. Subclasses set ``KEYS`` and implement the hooks."""

    KEYS: tuple[str, ...] = ()

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.active = False
        self.declare_parameter("config", "", ParameterDescriptor(
            description="optional biped model YAML whose control section gives the default gains"))
        defaults = to_mapping(BipedControlParameters())
        path = str(self.get_parameter("config").value)
        self.model_config: ModelConfig | None = None
        if path:
            self.model_config = load_config(path, model="biped")
            defaults = to_mapping(self.model_config.control)
        table = specs(BipedControlParameters)
        for key in self.KEYS:
            _, spec = table[key]
            descriptor = ParameterDescriptor(
                description=f"{spec.doc} [{spec.unit}] allowed {spec.describe_range()}",
                floating_point_range=[FloatingPointRange(from_value=spec.low, to_value=spec.high)],
            )
            self.declare_parameter(key, float(defaults[key]), descriptor)
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(lambda params: self.rebuild())
        self.rebuild()

    # parameters ------------------------------------------------------------------------------
    def _validate(self, params: Sequence[Parameter]) -> SetParametersResult:
        table = specs(BipedControlParameters)
        for p in params:
            if p.name not in self.KEYS:
                continue
            try:
                table[p.name][1].check(p.value)
            except ParameterError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def gains(self) -> BipedControlParameters:
        """The layer's parameters as the validated dataclass (other keys at their defaults)."""
        values = {key: float(self.get_parameter(key).value) for key in self.KEYS}
        return from_mapping(BipedControlParameters, values)

    def rebuild(self) -> None:
        """(Re)build the law objects from the current parameters."""

    # lifecycle -------------------------------------------------------------------------------
    def make_interfaces(self) -> None:
        """Create subscriptions and lifecycle publishers (called at configure)."""

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.make_interfaces()
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.rebuild()
        self.active = True
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = False
        return super().on_deactivate(state)


def run_layer(prog: str, factory: Callable[[], Any], argv: Sequence[str] | None = None) -> int:
    """``main()`` of a layer node: spin until Ctrl-C / SIGTERM; one-line errors for bad configs."""
    rclpy.init(args=list(argv) if argv is not None else sys.argv)
    node = None
    try:
        node = factory()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (ConfigError, ParameterError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
