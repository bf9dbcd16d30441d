"""The simulator node for the one-leg models (Trunk-SLIP, actuated-SLIP): ``slip-sim`` runs it when its
``config`` is a ``trunk-slip`` or ``actuated-slip`` YAML (:func:`slip_sim.nodes.simulator.main`
dispatches on the configuration's model; the biped is the default).

Lockstep, as for the biped: every control tick k it publishes ``/slip/joint_states`` (stamp ``k T``)
and ``/clock``, waits for the active real-time layer's ``/slip/hip_torque_cmd`` stamped for that tick
(names ``hip``, ``landing_angle``; :mod:`slip_msgs_py.slip_wire`), and steps
:class:`slip_sim.runtime.slip_plant.SlipPlant` one period holding it; every touchdown, liftoff,
stride (each touchdown is a Poincare section) and fall inside the period is published at its exact
time. There are no event-to-event or stride-to-stride layers for these models.

**Safe policy**: with no active real-time layer, or when its command does not come within
``watchdog_timeout`` (wall seconds, default 0.05), the command is zero hip torque with the leg placed at
the configured landing angle (Trunk-SLIP: the configured leg reset, beta_r or theta_r + alpha - 90 deg;
actuated-SLIP: ``landing_angle_deg``) — a passive spring leg; watchdog trips are reported on
``/diagnostics``. Without hip torque the runner loses its trunk or its energy and falls; the fall
is published with its reason.

Units are the model's: ``control_period`` is in s for Trunk-SLIP and in dimensionless time
(sqrt(l0 / g)) for actuated-SLIP, and so are the stamps and ``/clock``.

Services, as for the biped: ``/slip/switch_controller`` (the ``real_time`` role only), ``/slip/pause``,
``/slip/reset`` (back to the configured section state), ``/slip/perturb`` (``d_speed`` in the model's
speed unit, ``d_trunk_angle_deg``, ``d_trunk_rate_deg_s``; Trunk-SLIP only for the trunk; applied at
the next touchdown).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor, ParameterType, SetParametersResult
from rcl_interfaces.srv import SetParameters
from rclpy.executors import Executor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from slip_control.laws.slip_real_time import safe_law
from slip_msgs_py import slip_wire as wire
from slip_msgs_py import topics
from slip_sim.config import ConfigError, load_config
from slip_sim.models import registry
from slip_sim.models.common import Vector
from slip_sim.nodes.node_main import run_node
from slip_sim.nodes.switching import DEFAULT_LAYER_NODES, LayerSwitcher, SwitchError, parse_switch_request
from slip_sim.runtime.biped_plant import PlantEvent
from slip_sim.runtime.slip_plant import SlipPlant

NODE_NAME = "slip_simulator"
MODELS = ("trunk-slip", "actuated-slip")
#: the simulator's ``layers`` default: only a real-time layer
SLIP_LAYERS = [f"real_time:{DEFAULT_LAYER_NODES['real_time']}"]


def _ros_arguments(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """(``-p``/``--param`` assignments, ``--params-file`` paths) of a node's command line."""
    assignments: list[str] = []
    files: list[str] = []
    for flag, value in itertools.pairwise(argv):
        if flag in ("-p", "--param"):
            assignments.append(value)
        elif flag == "--params-file":
            files.append(value)
    return assignments, files


def configured_path(argv: Sequence[str]) -> str | None:
    """The simulator's ``config`` parameter as given on its command line (``-p config:=FILE``, the last
    one wins, or a ``--params-file`` with ``ros__parameters: {config: FILE}``), or None."""
    assignments, files = _ros_arguments(argv)
    path: str | None = None
    for name in files:
        try:
            data = yaml.safe_load(Path(name).read_text())
        except (OSError, yaml.YAMLError):
            continue
        for section in (data or {}).values() if isinstance(data, dict) else ():
            params = section.get("ros__parameters") if isinstance(section, dict) else None
            if isinstance(params, dict) and isinstance(params.get("config"), str):
                path = params["config"]
    for item in assignments:
        name, sep, value = item.partition(":=")
        if sep and name.split(":")[-1] == "config":
            parsed = yaml.safe_load(value) if value else ""
            path = parsed if isinstance(parsed, str) else value
    return path


def configured_model(argv: Sequence[str]) -> str | None:
    """The model of the configuration the command line names, or None (no config, unreadable: the
    biped node reports the problem)."""
    path = configured_path(argv)
    if not path:
        return None
    try:
        return load_config(path).model
    except ConfigError:
        return None


class SlipSimulatorNode(Node):
    """The Trunk-SLIP / actuated-SLIP plant behind ROS topics and services (lockstep with a real-time layer)."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.declare_parameter("config", "", ParameterDescriptor(
            description="model YAML (config/trunk_slip_*.yaml, config/actuated_slip.yaml)"))
        self.declare_parameter("control_period", 1e-3, ParameterDescriptor(
            description="s (actuated-SLIP: dimensionless time)"))
        self.declare_parameter("watchdog_timeout", 0.05, ParameterDescriptor(description="wall s"))
        self.declare_parameter("start_paused", True)
        self.declare_parameter("wait_for_recorder", False, ParameterDescriptor(
            description="before the first tick, wait until a recorder is matched on /clock, the state and events"))
        self.declare_parameter("layers", SLIP_LAYERS)
        path = str(self.get_parameter("config").value)
        if not path:
            raise ConfigError("parameter 'config' is required (a model YAML, e.g. config/trunk_slip_case_d.yaml)")
        self.config = load_config(path)
        if self.config.model not in MODELS:
            raise ConfigError(f"{path}: this simulator node runs {', '.join(MODELS)}; got {self.config.model}")
        self.model = self.config.model
        self.period = float(self.get_parameter("control_period").value)
        if not (math.isfinite(self.period) and 1e-5 <= self.period <= 0.1):
            raise ConfigError(f"control_period={self.period}: must be in [1e-5, 0.1]")
        self.watchdog = float(self.get_parameter("watchdog_timeout").value)
        if not (math.isfinite(self.watchdog) and self.watchdog > 0):
            raise ConfigError(f"watchdog_timeout={self.watchdog}: must be a finite number > 0 (wall s)")
        self.paused = bool(self.get_parameter("start_paused").value)
        self.wait_for_recorder = bool(self.get_parameter("wait_for_recorder").value)
        self.sim = registry.build(self.config)
        self.initial_section = registry.to_internal(self.sim, self.config.guess)
        self.safe = safe_law(self.model, self.config.physical, self.config.control)
        try:
            self.switcher = LayerSwitcher(self, [str(v) for v in self.get_parameter("layers").value])
        except SwitchError as exc:
            raise ConfigError(str(exc)) from None
        self.clock_msg = Clock()
        self.state_msg: JointState | None = None

        self.pub_clock = self.create_publisher(Clock, topics.CLOCK.name, topics.CLOCK_QOS)
        self.pub_state = self.create_publisher(JointState, topics.JOINT_STATES.name, topics.RELIABLE)
        self.pub_events = {
            kind: self.create_publisher(JointState, topic.name, topics.RELIABLE)
            for kind, topic in topics.EVENT_TOPICS.items()
        }
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name, topics.RELIABLE)
        self.pub_active = self.create_publisher(DiagnosticStatus, topics.ACTIVE_LAYERS.name, topics.LATCHED)
        self.create_subscription(JointState, topics.HIP_TORQUE_CMD.name, self._on_command, topics.RELIABLE)
        self.create_service(SetParameters, topics.SWITCH_CONTROLLER, self._on_switch)
        self.create_service(SetBool, topics.PAUSE, self._on_pause)
        self.create_service(Trigger, topics.RESET, self._on_reset)
        self.create_service(SetParameters, topics.PERTURB, self._on_perturb)
        self.recorder_matched: dict[str, int] | None = None
        self.create_subscription(DiagnosticStatus, topics.RECORDER_STATUS.name, self._on_recorder_status,
                                 topics.LATCHED)

        self.commands: dict[int, tuple[float, float]] = {}
        self.rejected_commands = 0
        self.commands_received = 0
        self.watchdog_trips = 0
        self.ticks = 0
        self.executor_: Executor | None = None
        self._reset_plant()
        self.publish_active_layers()

    # ---------------------------------------------------------------------------------- state
    def _reset_plant(self) -> None:
        self.plant = SlipPlant(self.sim, self.initial_section, self.period)
        self.initial_event_pending = True
        self.commands.clear()

    def publish_active_layers(self) -> None:
        status = DiagnosticStatus(name="slip_biped/active_layers", hardware_id=NODE_NAME)
        status.values = [KeyValue(key=role, value=self.switcher.active[role]) for role in self.switcher.active]
        status.message = ", ".join(f"{r}={n or '-'}" for r, n in self.switcher.active.items())
        self.pub_active.publish(status)

    def _diagnostic(self, level: bytes, message: str, **values: object) -> None:
        array = DiagnosticArray()
        array.header.stamp = wire.to_time(wire.seconds_to_ns(self.plant.t))
        status = DiagnosticStatus(level=level, name="slip_biped/simulator", message=message, hardware_id=NODE_NAME)
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        array.status = [status]
        self.pub_diag.publish(array)

    # ------------------------------------------------------------------------------ callbacks
    def _on_command(self, msg: JointState) -> None:
        try:
            stamp, torque, beta = wire.command_from(msg)
        except wire.WireError as exc:
            self.rejected_commands += 1
            self._diagnostic(DiagnosticStatus.WARN, f"rejected command: {exc}", rejected=self.rejected_commands)
            return
        self.commands[stamp] = (torque, beta)
        self.commands_received += 1

    def _on_switch(self, request: SetParameters.Request, response: SetParameters.Response) -> SetParameters.Response:
        try:
            activate, deactivate, strict = parse_switch_request(request.parameters)
            report = self.switcher.switch(activate, deactivate, strict)
            self.publish_active_layers()
            response.results = [SetParametersResult(successful=True, reason=report)]
            self.get_logger().info(f"switch at t={self.plant.t:.4f} (tick {self.plant.tick}): {report}")
        except SwitchError as exc:
            response.results = [SetParametersResult(successful=False, reason=str(exc))]
        return response

    def _on_pause(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        self.paused = bool(request.data)
        response.success = True
        response.message = f"{'paused' if self.paused else 'running'} at t={self.plant.t:.4f}"
        return response

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._reset_plant()
        response.success = True
        response.message = "reset to the configured initial section state"
        return response

    def _on_perturb(self, request: SetParameters.Request, response: SetParameters.Response) -> SetParameters.Response:
        scale = {"d_speed": 1.0, "d_trunk_angle_deg": math.pi / 180, "d_trunk_rate_deg_s": math.pi / 180}
        values = dict.fromkeys(scale, 0.0)
        numeric = (ParameterType.PARAMETER_INTEGER, ParameterType.PARAMETER_DOUBLE)
        for p in request.parameters:
            is_double = p.value.type == ParameterType.PARAMETER_DOUBLE
            value = p.value.double_value if is_double else float(p.value.integer_value)
            if p.name not in scale or p.value.type not in numeric or not math.isfinite(value):
                response.results = [SetParametersResult(
                    successful=False, reason=f"perturb takes finite numbers {sorted(scale)}; got {p.name!r}")]
                return response
            values[p.name] = value * scale[p.name]
        try:
            self.plant.perturb(values["d_speed"], values["d_trunk_angle_deg"], values["d_trunk_rate_deg_s"])
        except ValueError as exc:
            response.results = [SetParametersResult(successful=False, reason=str(exc))]
            return response
        response.results = [SetParametersResult(successful=True, reason="applied at the next Poincare section")]
        return response

    def _on_recorder_status(self, msg: DiagnosticStatus) -> None:
        self.recorder_matched = {kv.key: int(kv.value) for kv in msg.values}

    # ------------------------------------------------------------------------------- the loop
    def spin_until(self, ready: Callable[[], bool], timeout: float) -> bool:
        """Spin the executor until ``ready()`` is true or ``timeout`` wall seconds pass."""
        assert self.executor_ is not None
        deadline = time.monotonic() + timeout
        while not ready():
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            self.executor_.spin_once(timeout_sec=min(remaining, 0.01))
        return True

    def _message(self, stamp: int, state: Vector, in_stance: bool, out: JointState | None = None) -> JointState:
        obs = self.plant.observe(state, in_stance)
        legs = self.plant.leg_readings(state, in_stance)
        return wire.state_message(stamp, self.model, state, obs, legs, self.plant.last_command[0], out)

    def _command_for(self, stamp: int) -> tuple[float, float]:
        if not self.switcher.active["real_time"]:
            return self.safe.command(self.plant.observation())
        if self.spin_until(lambda: stamp in self.commands, self.watchdog):
            command = self.commands.pop(stamp)
            for old in [s for s in self.commands if s < stamp]:
                del self.commands[old]
            return command
        self.watchdog_trips += 1
        self._diagnostic(DiagnosticStatus.ERROR, "watchdog: no command from the real-time layer; safe policy",
                         trips=self.watchdog_trips, tick=self.plant.tick)
        return self.safe.command(self.plant.observation())

    def _publish_event(self, event: PlantEvent) -> None:
        in_stance = event.kind in ("touchdown", "stride") or (event.kind == "fall" and self.plant.in_stance)
        base = self._message(wire.seconds_to_ns(event.time), event.state, in_stance)
        extras: dict[str, float] = {}
        if event.kind == "stride":
            extras = {"stride_time": event.stride_time, "stride_length": event.stride_length,
                      "mean_speed": event.mean_speed, "hip_work": event.hip_work,
                      **dict(zip(wire.PERTURBATION_FIELDS, event.perturbation, strict=True))}
        self.pub_events[event.kind].publish(wire.event_message(base, event.stride_index, extras))
        if event.kind == "fall":
            self.get_logger().warning(f"fall at t={event.time:.4f}: {event.reason}")
            self._diagnostic(DiagnosticStatus.ERROR, f"fall: {event.reason}", time=event.time)

    def tick(self) -> None:
        """One lockstep control tick."""
        if self.initial_event_pending:
            self.initial_event_pending = False
            self._publish_event(PlantEvent("touchdown", self.plant.t, self.plant.state, "", self.plant.stride_index))
        stamp = wire.seconds_to_ns(self.plant.tick * self.period)
        self.state_msg = self._message(stamp, self.plant.state, self.plant.in_stance, self.state_msg)
        self.pub_state.publish(self.state_msg)  # first: the real-time layer computes while we publish the clock
        self.clock_msg.clock = self.state_msg.header.stamp
        self.pub_clock.publish(self.clock_msg)
        command = self._command_for(stamp)
        for event in self.plant.step(command):
            self._publish_event(event)
        self.ticks += 1

    def _recorder_ready(self) -> bool:
        """A recorder is matched on our topics and has matched every publisher we see on its topics
        (as the biped simulator checks; volatile topics drop what is published before matching)."""
        need_rt = 2 if self.switcher.active["real_time"] else 1
        if not (self.pub_clock.get_subscription_count() >= 1
                and self.pub_state.get_subscription_count() >= need_rt
                and all(p.get_subscription_count() >= 1 for p in self.pub_events.values())
                and self.recorder_matched is not None):
            return False
        return all(matched >= self.count_publishers(topic)
                   for topic, matched in self.recorder_matched.items() if topic != "/parameter_events")

    def run(self, executor: Executor) -> None:
        self.executor_ = executor
        while rclpy.ok():
            if self.paused or self.plant.fallen:
                executor.spin_once(timeout_sec=0.02)
                continue
            if self.wait_for_recorder:
                if not self.spin_until(self._recorder_ready, 30.0):
                    self.get_logger().warning(f"recorder not matched on every topic within 30 s "
                                              f"({self.recorder_matched}); running anyway")
                self.spin_until(lambda: False, 0.5)  # the publisher ends of those pairs match about as fast
                self.wait_for_recorder = False
            self.tick()


def main(argv: Sequence[str] | None = None) -> int:
    def spin(node: SlipSimulatorNode) -> None:
        executor = EventsExecutor()
        executor.add_node(node)
        node.run(executor)

    return run_node("slip-sim", SlipSimulatorNode, spin, (ConfigError,), argv, lambda node: node.switcher.destroy())
