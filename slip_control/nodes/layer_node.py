"""Common plumbing of the three control-layer nodes: a managed (lifecycle) node whose gains are
ROS parameters with declared ranges, validated by the same :mod:`slip_sim.shared.params` specs as the YAML
files (an out-of-range set is rejected with the reason), and a law object rebuilt on every change.

Lifecycle: the node serves the standard ``~/change_state`` and ``~/get_state`` services
(lifecycle_msgs, the same ids as rclpy/rclcpp lifecycle nodes: unconfigured -> configure -> inactive
-> activate -> active -> deactivate -> inactive -> cleanup / shutdown). It implements the small state
machine itself (rather than ``rclpy.lifecycle.LifecycleNode``) because rcl_lifecycle's services are not
served by ``rclpy.experimental.EventsExecutor`` in these wheels, and the EventsExecutor (driven by
``spin_once`` in a loop: its ``spin()`` ignored SIGTERM here) raised the lockstep real-time factor from
~1.0 to ~1.7 (bench/lockstep_rtf.py).

Subscriptions and publishers are created with the node (before it is configured), so an inactive
node is already matched with the simulator and answers the very next message once activated
(bumpless switching); callbacks do nothing unless the node is active.

Role: every layer node has a read-only ``role`` parameter (``real_time``, ``event`` or ``stride``, fixed
by its class) and announces itself, latched, on ``/slip/layer_announcements`` (name, role, lifecycle
state, model) at start and after every transition. The simulator's controller manager learns every
layer node from these, whatever its name and whenever it was started.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterValueException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from slip_control.laws.biped import BipedControlParameters
from slip_msgs_py import topics
from slip_msgs_py.status_wire import LayerAnnouncement
from slip_sim.config import ConfigError, ModelConfig, load_config
from slip_sim.shared.node_main import run_node, spin_with
from slip_sim.shared.params import ParameterError, from_mapping, specs, to_mapping

STATE_LABELS = {
    State.PRIMARY_STATE_UNCONFIGURED: "unconfigured", State.PRIMARY_STATE_INACTIVE: "inactive",
    State.PRIMARY_STATE_ACTIVE: "active", State.PRIMARY_STATE_FINALIZED: "finalized",
}
#: (from state, transition) -> to state
TRANSITIONS = {
    (State.PRIMARY_STATE_UNCONFIGURED, Transition.TRANSITION_CONFIGURE): State.PRIMARY_STATE_INACTIVE,
    (State.PRIMARY_STATE_INACTIVE, Transition.TRANSITION_CLEANUP): State.PRIMARY_STATE_UNCONFIGURED,
    (State.PRIMARY_STATE_INACTIVE, Transition.TRANSITION_ACTIVATE): State.PRIMARY_STATE_ACTIVE,
    (State.PRIMARY_STATE_ACTIVE, Transition.TRANSITION_DEACTIVATE): State.PRIMARY_STATE_INACTIVE,
    (State.PRIMARY_STATE_UNCONFIGURED, Transition.TRANSITION_UNCONFIGURED_SHUTDOWN): State.PRIMARY_STATE_FINALIZED,
    (State.PRIMARY_STATE_INACTIVE, Transition.TRANSITION_INACTIVE_SHUTDOWN): State.PRIMARY_STATE_FINALIZED,
    (State.PRIMARY_STATE_ACTIVE, Transition.TRANSITION_ACTIVE_SHUTDOWN): State.PRIMARY_STATE_FINALIZED,
}


class LayerNode(Node):
    """A control layer as a managed node. Subclasses set ``KEYS`` and implement the hooks.

    The gains are the biped's (:class:`BipedControlParameters`) unless a subclass says otherwise:
    :meth:`load_defaults` reads the ``config`` parameter and gives the gains' defaults (it may set
    ``KEYS``, ``gains_class`` and declare more parameters, checked by :meth:`check_parameter`)."""

    KEYS: tuple[str, ...] = ()
    #: the layer's role (a switch activates at most one node per role)
    ROLE = ""
    #: the dataclass whose parameter specs declare and validate ``KEYS``
    gains_class: type[Any] = BipedControlParameters
    #: the ``config`` parameter's description
    CONFIG_DESCRIPTION = "optional biped model YAML whose control section gives the default gains"

    def __init__(self, name: str, cli_args: list[str] | None = None) -> None:
        super().__init__(name, cli_args=cli_args)
        self.lifecycle_state = State.PRIMARY_STATE_UNCONFIGURED
        role = self.declare_parameter("role", self.ROLE, ParameterDescriptor(
            description="this node's layer role (read-only: fixed by the executable)", read_only=True)).value
        if role != self.ROLE:
            raise ConfigError(f"role:={role}: this executable's role is {self.ROLE} (the parameter is read-only)")
        self.declare_parameter("config", "", ParameterDescriptor(description=self.CONFIG_DESCRIPTION))
        self.declare_parameter("autostart", False, ParameterDescriptor(
            description="configure and activate at start (running a node alone)"))
        defaults = self.load_defaults(str(self.get_parameter("config").value))
        table = specs(self.gains_class)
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
        self.make_interfaces()
        self.create_service(ChangeState, f"{self.get_name()}/change_state", self._on_change_state)
        self.create_service(GetState, f"{self.get_name()}/get_state", self._on_get_state)
        self.pub_announce = self.create_publisher(DiagnosticStatus, topics.LAYER_ANNOUNCEMENTS.name, topics.LATCHED)
        self.announce()
        if self.get_parameter("autostart").value:
            for transition in (Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_ACTIVATE):
                self.apply_transition(transition)

    def wire_model(self) -> str:
        """The model whose wire schema the node speaks (the biped's unless a subclass says otherwise)."""
        return "biped"

    def announce(self) -> None:
        """Publish (latched) who this node is: name, role, lifecycle state, model."""
        label = STATE_LABELS[self.lifecycle_state]
        self.pub_announce.publish(LayerAnnouncement(self.get_name(), self.ROLE, label, self.wire_model()).to_status())

    def load_defaults(self, path: str) -> Mapping[str, float]:
        """Load ``path`` (the ``config`` parameter; optional here: a biped YAML) into ``model_config``
        and return the default of each of ``KEYS``."""
        self.model_config: ModelConfig | None = None
        if not path:
            return to_mapping(BipedControlParameters())
        self.model_config = load_config(path, model="biped")
        return to_mapping(self.model_config.control)

    @property
    def active(self) -> bool:
        return self.lifecycle_state == State.PRIMARY_STATE_ACTIVE

    # parameters ------------------------------------------------------------------------------
    def _validate(self, params: Sequence[Parameter]) -> SetParametersResult:
        table = specs(self.gains_class)
        for p in params:
            try:
                if p.name in self.KEYS:
                    table[p.name][1].check(p.value)
                else:
                    self.check_parameter(p)
            except ParameterError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def check_parameter(self, p: Parameter) -> None:
        """Validate a parameter other than the gains (raise :class:`ParameterError`); any value is fine here."""

    def gains(self) -> BipedControlParameters:
        """The layer's parameters as the validated dataclass (other keys at their defaults)."""
        values = {key: float(self.get_parameter(key).value) for key in self.KEYS}
        return from_mapping(BipedControlParameters, values)

    def rebuild(self) -> None:
        """(Re)build the law objects from the current parameters."""

    # lifecycle -------------------------------------------------------------------------------
    def make_interfaces(self) -> None:
        """Create the subscriptions and publishers (called once, at construction)."""

    def apply_transition(self, transition: int) -> bool:
        target = TRANSITIONS.get((self.lifecycle_state, transition))
        if target is None:
            return False
        if target in (State.PRIMARY_STATE_INACTIVE, State.PRIMARY_STATE_ACTIVE):
            self.rebuild()
        self.get_logger().info(
            f"{STATE_LABELS[self.lifecycle_state]} -> {STATE_LABELS[target]}")
        self.lifecycle_state = target
        self.on_transition(target)
        self.announce()
        return True

    def on_transition(self, state: int) -> None:
        """Called after each transition with the new state (the real-time node restarts its ramp)."""

    def _on_change_state(self, request: ChangeState.Request, response: ChangeState.Response) -> ChangeState.Response:
        response.success = self.apply_transition(int(request.transition.id))
        return response

    def _on_get_state(self, request: GetState.Request, response: GetState.Response) -> GetState.Response:
        response.current_state = State(id=self.lifecycle_state, label=STATE_LABELS[self.lifecycle_state])
        return response


def tick_settings(node: Node) -> tuple[float, str, str]:
    """``control_period`` (checked), ``mode`` and ``tick_time`` of a control node that runs once per plant tick
    (the estimator, the controller manager); :class:`ConfigError` for a bad one."""
    period = float(node.get_parameter("control_period").value)
    if not (math.isfinite(period) and 1e-5 <= period <= 0.1):
        raise ConfigError(f"control_period={period}: must be in [1e-5, 0.1] s")
    mode = str(node.get_parameter("mode").value)
    if mode not in ("lockstep", "real_time"):
        raise ConfigError(f"mode={mode!r}: allowed lockstep, real_time")
    tick_time = str(node.get_parameter("tick_time").value)
    if tick_time not in ("clock", "sensor_stamp"):
        raise ConfigError(f"tick_time={tick_time!r}: allowed clock, sensor_stamp")
    return period, mode, tick_time


#: launch mistakes (bad config, an out-of-range gain in -p / --params-file): one line, exit 2
USER_ERRORS = (ConfigError, ParameterError, InvalidParameterValueException)


def run_layer(prog: str, factory: Callable[[], Any], argv: Sequence[str] | None = None) -> int:
    """``main()`` of a layer node: spin until Ctrl-C / SIGTERM; one-line errors for bad configs."""
    return run_node(prog, factory, lambda node: spin_with(EventsExecutor(), node), USER_ERRORS, argv)
