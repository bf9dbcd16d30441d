"""``slip-sim``: the simulator node, standing in for the robot.

Lockstep (default): every control tick it publishes ``/clock`` and ``/slip/joint_states`` (stamp =
sim time), waits for the active real-time layer's ``/slip/hip_torque_cmd`` stamped for that tick,
and steps the plant one period holding that command. Gait events inside the period are published at
their exact times; after each one the simulator waits for the active upper layer's reference update
(stride-to-stride layer after a stride, event-to-event layer after a touchdown or liftoff) and
applies it at the tick boundary. With no active real-time layer, or when its command does not come
within ``watchdog_timeout`` (wall seconds), the safe policy holds: hip torques ``u = -b q_hip_dot``
(a passive joint damper, ``b = safe_hip_damping``), reported on ``/diagnostics``.

Services: ``/slip/switch_controller`` (see :mod:`slip_sim.nodes.switching`), ``/slip/pause``
(std_srvs/SetBool), ``/slip/reset`` (std_srvs/Trigger), ``/slip/perturb`` (rcl_interfaces/SetParameters:
``d_speed`` m/s, ``d_trunk_angle_deg``, ``d_trunk_rate_deg_s``, applied at the next Poincare section).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor, ParameterType, SetParametersResult
from rcl_interfaces.srv import SetParameters
from rclpy.executors import Executor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger
from visualization_msgs.msg import MarkerArray

from slip_control.laws.biped import BipedReferences, LayeredController
from slip_msgs_py import biped_wire as wire
from slip_msgs_py import topics
from slip_msgs_py.markers import BipedGeometry, biped_markers
from slip_sim.config import ConfigError, load_config
from slip_sim.models import registry
from slip_sim.nodes.node_main import run_node
from slip_sim.nodes.switching import ROLES, LayerSwitcher, SwitchError, layer_specs, parse_switch_request
from slip_sim.runtime.biped_plant import BipedPlant, PlantEvent

NODE_NAME = "slip_simulator"


class SimulatorNode(Node):
    """The biped plant behind ROS topics and services (lockstep with the control layers)."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.declare_parameter("config", "", ParameterDescriptor(description="model YAML (config/biped*.yaml)"))
        self.declare_parameter("control_period", 1e-3, ParameterDescriptor(description="s"))
        self.declare_parameter("watchdog_timeout", 0.05, ParameterDescriptor(description="wall s"))
        self.declare_parameter("safe_hip_damping", 5.0, ParameterDescriptor(description="N m s/rad"))
        self.declare_parameter("max_hip_torque", 1000.0, ParameterDescriptor(
            description="N m; larger commands are saturated, counted and reported (normal running peaks ~340)"))
        self.declare_parameter("marker_period", 0.02, ParameterDescriptor(description="sim s; 0 = off"))
        self.declare_parameter("odom_period", 0.01, ParameterDescriptor(description="sim s; 0 = off"))
        self.declare_parameter("start_paused", True)
        self.declare_parameter("wait_for_recorder", False, ParameterDescriptor(
            description="before the first tick, wait until a recorder is matched on /clock, the state and events"))
        self.declare_parameter("mode", "lockstep", ParameterDescriptor(
            description="lockstep (wait for each command) | real_time (paced to the wall clock, hold the latest)"))
        self.declare_parameter("layers", layer_specs())
        path = str(self.get_parameter("config").value)
        if not path:
            raise ConfigError("parameter 'config' is required (a biped model YAML, e.g. config/biped.yaml)")
        self.config = load_config(path)
        if self.config.model != "biped":
            raise ConfigError(f"{path}: the simulator node runs the biped; got {self.config.model}")
        self.period = float(self.get_parameter("control_period").value)
        if not (math.isfinite(self.period) and 1e-5 <= self.period <= 0.1):
            raise ConfigError(f"control_period={self.period}: must be in [1e-5, 0.1] s")
        self.watchdog = float(self.get_parameter("watchdog_timeout").value)
        self.safe_damping = float(self.get_parameter("safe_hip_damping").value)
        self.max_torque = float(self.get_parameter("max_hip_torque").value)
        if not (math.isfinite(self.max_torque) and self.max_torque > 0):
            raise ConfigError(f"max_hip_torque={self.max_torque}: must be a finite number > 0 (N m)")
        self.marker_every = max(0, round(float(self.get_parameter("marker_period").value) / self.period))
        self.odom_every = max(0, round(float(self.get_parameter("odom_period").value) / self.period))
        self.clock_msg = Clock()
        self.state_msg: JointState | None = None
        self.odom_msg = Odometry()
        self.odom_msg.header.frame_id = "world"
        self.odom_msg.child_frame_id = "hip"
        self.paused = bool(self.get_parameter("start_paused").value)
        self.wait_for_recorder = bool(self.get_parameter("wait_for_recorder").value)
        self.mode = str(self.get_parameter("mode").value)
        if self.mode not in ("lockstep", "real_time"):
            raise ConfigError(f"mode={self.mode!r}: allowed lockstep, real_time")
        self.wall_start: float | None = None
        self.held_command: tuple[int, tuple[float, float]] | None = None
        self.biped = registry.build(self.config)
        self.geometry = BipedGeometry.from_parameters(self.biped.params)
        self.initial_section = registry.to_internal(self.biped, self.config.guess)
        self.switcher = LayerSwitcher(self, [str(v) for v in self.get_parameter("layers").value])

        self.pub_clock = self.create_publisher(Clock, topics.CLOCK.name, topics.CLOCK_QOS)
        self.pub_state = self.create_publisher(JointState, topics.JOINT_STATES.name, topics.RELIABLE)
        self.pub_odom = self.create_publisher(Odometry, topics.ODOM.name, topics.RELIABLE)
        self.pub_markers = self.create_publisher(MarkerArray, topics.MARKERS.name, topics.RELIABLE)
        self.pub_events = {
            kind: self.create_publisher(JointState, topic.name, topics.RELIABLE)
            for kind, topic in topics.EVENT_TOPICS.items()
        }
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name, topics.RELIABLE)
        self.pub_safety = self.create_publisher(JointState, topics.SAFETY.name, topics.RELIABLE)
        self.safe_mode = False
        self.pub_active = self.create_publisher(DiagnosticStatus, topics.ACTIVE_LAYERS.name, topics.LATCHED)
        self.create_subscription(JointState, topics.HIP_TORQUE_CMD.name, self._on_command, topics.RELIABLE)
        self.create_subscription(
            JointState, topics.EVENT_LAYER_REFERENCES.name,
            lambda m: self._on_reference(m, "event"), topics.RELIABLE,
        )
        self.create_subscription(
            JointState, topics.STRIDE_LAYER_REFERENCES.name,
            lambda m: self._on_reference(m, "stride"), topics.RELIABLE,
        )
        self.create_service(SetParameters, topics.SWITCH_CONTROLLER, self._on_switch)
        self.create_service(SetBool, topics.PAUSE, self._on_pause)
        self.create_service(Trigger, topics.RESET, self._on_reset)
        self.create_service(SetParameters, topics.PERTURB, self._on_perturb)
        self.pub_age = self.create_publisher(Float64, topics.COMMAND_AGE.name, topics.RELIABLE)
        self.recorder_matched: dict[str, int] | None = None
        self.create_subscription(DiagnosticStatus, topics.RECORDER_STATUS.name, self._on_recorder_status,
                                 topics.LATCHED)

        self.commands: dict[int, tuple[float, float]] = {}
        self.reference_updates: dict[str, dict[int, dict[str, float]]] = {"event": {}, "stride": {}}
        self.rejected_commands = 0
        self.saturated_commands = 0
        self.overruns = 0  # real-time mode: times the simulator fell > 10 ticks behind the wall clock
        self.commands_received = 0
        self.watchdog_trips = 0
        self.ticks = 0
        self.executor_: Executor | None = None
        self._reset_plant()
        self.publish_active_layers()

    # ---------------------------------------------------------------------------------- state
    def _reset_plant(self) -> None:
        self.plant = BipedPlant(self.biped, self.initial_section, self.period)
        controller: LayeredController = self.config.control.controller()
        controller.set_memory([float(v) for v in self.initial_section[7:]])
        self.refs = BipedReferences(
            controller.references.trunk_reference, controller.references.landing_angle,
            controller.references.desired_speed,
        )
        self.last_torques = (0.0, 0.0)
        self.initial_event_pending = True
        self.commands.clear()

    def publish_active_layers(self) -> None:
        status = DiagnosticStatus(name="slip_biped/active_layers", hardware_id="slip_simulator")
        status.values = [KeyValue(key=role, value=self.switcher.active[role]) for role in ROLES]
        status.message = ", ".join(f"{r}={self.switcher.active[r] or '-'}" for r in ROLES)
        self.pub_active.publish(status)

    def _diagnostic(self, level: bytes, message: str, **values: object) -> None:
        array = DiagnosticArray()
        array.header.stamp = wire.to_time(wire.seconds_to_ns(self.plant.t))
        status = DiagnosticStatus(level=level, name="slip_biped/simulator", message=message,
                                  hardware_id="slip_simulator")
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        array.status = [status]
        self.pub_diag.publish(array)

    # ------------------------------------------------------------------------------ callbacks
    def _on_command(self, msg: JointState) -> None:
        try:
            stamp, u_l, u_r = wire.command_from(msg)
        except wire.WireError as exc:
            self.rejected_commands += 1
            if self.rejected_commands == 1 or self.rejected_commands % 1000 == 0:  # at most ~1/s at 1 kHz
                self._diagnostic(DiagnosticStatus.WARN, f"rejected command: {exc}", rejected=self.rejected_commands)
            return
        limit = self.max_torque
        if abs(u_l) > limit or abs(u_r) > limit:
            self.saturated_commands += 1
            if self.saturated_commands == 1 or self.saturated_commands % 1000 == 0:
                self._diagnostic(DiagnosticStatus.WARN, f"saturated command ({u_l:.4g}, {u_r:.4g}) N m to "
                                 f"max_hip_torque={limit:g}", saturated=self.saturated_commands)
            u_l, u_r = min(max(u_l, -limit), limit), min(max(u_r, -limit), limit)
        self.commands[stamp] = (u_l, u_r)
        self.commands_received += 1

    def _on_reference(self, msg: JointState, layer: str) -> None:
        try:
            values = wire.references_from(msg)
        except wire.WireError as exc:
            self._diagnostic(DiagnosticStatus.WARN, f"rejected {layer} reference update: {exc}")
            return
        self.reference_updates[layer][wire.stamp_ns(msg.header.stamp)] = values

    def _on_switch(self, request: SetParameters.Request, response: SetParameters.Response) -> SetParameters.Response:
        try:
            activate, deactivate, strict = parse_switch_request(request.parameters)
            report = self.switcher.switch(activate, deactivate, strict)
            self.publish_active_layers()
            response.results = [SetParametersResult(successful=True, reason=report)]
            self.get_logger().info(f"switch at t={self.plant.t:.4f} s (tick {self.plant.tick}): {report}")
        except SwitchError as exc:
            response.results = [SetParametersResult(successful=False, reason=str(exc))]
        return response

    def _on_pause(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        self.paused = bool(request.data)
        response.success = True
        response.message = f"{'paused' if self.paused else 'running'} at t={self.plant.t:.4f} s"
        return response

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._reset_plant()
        response.success = True
        response.message = "reset to the configured initial section state"
        return response

    def _on_perturb(self, request: SetParameters.Request, response: SetParameters.Response) -> SetParameters.Response:
        allowed = {"d_speed": 1.0, "d_trunk_angle_deg": math.pi / 180, "d_trunk_rate_deg_s": math.pi / 180}
        limits = {"d_speed": 10.0, "d_trunk_angle_deg": 90.0, "d_trunk_rate_deg_s": 1000.0}  # m/s, deg, deg/s
        values = {"d_speed": 0.0, "d_trunk_angle_deg": 0.0, "d_trunk_rate_deg_s": 0.0}
        for p in request.parameters:
            numeric = (ParameterType.PARAMETER_INTEGER, ParameterType.PARAMETER_DOUBLE)
            is_double = p.value.type == ParameterType.PARAMETER_DOUBLE
            value = p.value.double_value if is_double else float(p.value.integer_value)
            if p.name not in allowed or p.value.type not in numeric or not math.isfinite(value):
                response.results = [SetParametersResult(
                    successful=False, reason=f"perturb takes finite numbers {sorted(allowed)}; got {p.name!r}")]
                return response
            if abs(value) > limits[p.name]:
                response.results = [SetParametersResult(
                    successful=False, reason=f"{p.name}={value:g}: |value| must be <= {limits[p.name]:g}")]
                return response
            values[p.name] = value * allowed[p.name]
        self.plant.perturb(values["d_speed"], values["d_trunk_angle_deg"], values["d_trunk_rate_deg_s"])
        response.results = [SetParametersResult(successful=True, reason="applied at the next Poincare section")]
        return response

    # ------------------------------------------------------------------------------- the loop
    def spin_until(self, ready: object, timeout: float) -> bool:
        """Spin the executor until ``ready()`` is true or ``timeout`` wall seconds pass."""
        assert self.executor_ is not None
        deadline = time.monotonic() + timeout
        while not ready():  # type: ignore[operator]
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            self.executor_.spin_once(timeout_sec=min(remaining, 0.01))
        return True

    def _publish_state(self, stamp: int) -> None:
        lengths, rates, forces = self.plant.leg_readings()
        msg = wire.state_message(stamp, self.plant.y, self.plant.stance_leg,
                                 wire.LegReadings(lengths, rates, forces), self.last_torques, self.refs,
                                 self.state_msg)
        self.state_msg = msg
        self.pub_state.publish(msg)  # first: the real-time layer computes while we publish the rest
        self.clock_msg.clock = msg.header.stamp  # messages reused: building nested messages costs more
        self.pub_clock.publish(self.clock_msg)  # than publishing them
        if self.odom_every and self.plant.tick % self.odom_every == 0:
            odom = self.odom_msg
            odom.header.stamp = msg.header.stamp
            odom.pose.pose.position.x = float(self.plant.y[0])
            odom.pose.pose.position.z = float(self.plant.y[1])
            odom.twist.twist.linear.x = float(self.plant.y[5])
            odom.twist.twist.linear.z = float(self.plant.y[6])
            self.pub_odom.publish(odom)
        if self.marker_every and self.plant.tick % self.marker_every == 0:
            contacts = (self.plant.stance_leg == "left", self.plant.stance_leg == "right")
            self.pub_markers.publish(biped_markers(self.plant.y[:10], lengths, contacts, msg.header.stamp,
                                                   self.geometry))

    def _safe_torques(self) -> tuple[float, float]:
        y = self.plant.y
        return (-self.safe_damping * (-y[8] - y[7]), -self.safe_damping * (-y[9] - y[7]))

    def _command_for(self, stamp: int) -> tuple[float, float]:
        if not self.switcher.active["real_time"]:
            return self._safe(stamp, CAUSE_NO_LAYER)
        if self.mode == "real_time":
            return self._held_command(stamp)
        if self.spin_until(lambda: stamp in self.commands, self.watchdog):
            command = self.commands.pop(stamp)
            for old in [s for s in self.commands if s < stamp]:
                del self.commands[old]
            return self._commanded(stamp, command)
        self.watchdog_trips += 1
        if self.watchdog_trips % 100 == 1 or not self.safe_mode:
            self._diagnostic(DiagnosticStatus.ERROR, "watchdog: no command from the real-time layer; safe policy",
                             trips=self.watchdog_trips, tick=self.plant.tick)
        return self._safe(stamp, CAUSE_WATCHDOG)

    def _safe(self, stamp: int, cause: float) -> tuple[float, float]:
        """The safe policy's torques; on entering it, a safety event."""
        if not self.safe_mode:
            self.safe_mode = True
            self._publish_safety(stamp, 1.0, cause)
        return self._safe_torques()

    def _commanded(self, stamp: int, command: tuple[float, float]) -> tuple[float, float]:
        """A real-time layer's command; if the safe policy was on, a safety event (it ends)."""
        if self.safe_mode:
            self.safe_mode = False
            self._publish_safety(stamp, 0.0, 0.0)
        return command

    def _publish_safety(self, stamp: int, entered: float, cause: float) -> None:
        lengths, rates, forces = self.plant.leg_readings()
        base = wire.state_message(stamp, self.plant.y, self.plant.stance_leg, wire.LegReadings(lengths, rates, forces),
                                  self.last_torques, self.refs)
        extras = {"safe_policy": entered, "watchdog_trips": float(self.watchdog_trips), "cause": cause}
        self.pub_safety.publish(wire.event_message(base, self.plant.stance_leg or "", self.plant.stride_index, extras))
        self.get_logger().warning(f"t={stamp * 1e-9:.3f} s: safe policy {'on' if entered else 'off'}")

    def _publish_event(self, event: PlantEvent) -> int:
        stamp = wire.seconds_to_ns(event.time)
        lengths, rates, forces = self.plant.leg_readings()
        base = wire.state_message(stamp, event.state, self.plant.stance_leg if event.kind != "liftoff" else None,
                                  wire.LegReadings(lengths, rates, forces), self.last_torques, self.refs)
        extras: dict[str, float] = {}
        if event.kind == "fall":  # reason "left stance: hip too low" -> fall_reason 1 (wire.FALL_REASONS)
            extras = {"fall_reason": wire.FALL_REASONS.get(event.reason.split(": ")[-1], 0.0)}
        if event.kind == "stride":
            extras = {"stride_time": event.stride_time, "stride_length": event.stride_length,
                      "mean_speed": event.mean_speed, "hip_work": event.hip_work,
                      **dict(zip(wire.PERTURBATION_FIELDS, event.perturbation, strict=True))}
        self.pub_events[event.kind].publish(wire.event_message(base, event.leg, event.stride_index, extras))
        return stamp

    def _held_command(self, stamp: int) -> tuple[float, float]:
        """Real-time mode: zero-order hold of the newest command; its age is published and watched."""
        if self.commands:
            newest = max(self.commands)
            self.held_command = (newest, self.commands[newest])
            self.commands.clear()
        age = math.inf if self.held_command is None else (stamp - self.held_command[0]) * 1e-9
        self.pub_age.publish(Float64(data=age if math.isfinite(age) else -1.0))
        if self.held_command is None or age > self.watchdog:
            self.watchdog_trips += 1
            if self.watchdog_trips % 100 == 1:
                self._diagnostic(DiagnosticStatus.ERROR, "watchdog: command too old; safe policy",
                                 age=age, trips=self.watchdog_trips)
            return self._safe(stamp, CAUSE_WATCHDOG)
        return self._commanded(stamp, self.held_command[1])

    def _apply_updates(self, values: dict[str, float]) -> None:
        self.refs.trunk_reference = values.get("trunk_reference", self.refs.trunk_reference)
        self.refs.landing_angle = values.get("landing_angle_reference", self.refs.landing_angle)
        self.refs.desired_speed = values.get("desired_speed", self.refs.desired_speed)

    def _await_layer(self, layer: str, stamp: int) -> None:
        """Wait for the active ``layer``'s update answering the event ``stamp``; apply it.
        (Real-time mode does not wait: updates are applied at the tick they arrive.)"""
        if not self.switcher.active[layer] or self.mode == "real_time":
            return
        updates = self.reference_updates[layer]
        if not self.spin_until(lambda: stamp in updates, self.watchdog * 20):
            self._diagnostic(DiagnosticStatus.ERROR, f"{layer} layer did not answer an event; references kept",
                             stamp_ns=stamp)
            return
        self._apply_updates(updates.pop(stamp))

    def _handle_event(self, event: PlantEvent) -> None:
        stamp = self._publish_event(event)
        if event.kind == "stride":
            self._await_layer("stride", stamp)
        elif event.kind in ("touchdown", "liftoff"):
            self._await_layer("event", stamp)
        elif event.kind == "fall":
            self.get_logger().warning(f"fall at t={event.time:.4f} s: {event.reason}")
            self._diagnostic(DiagnosticStatus.ERROR, f"fall: {event.reason}", time=event.time)

    def tick(self) -> None:
        """One lockstep control tick."""
        if self.initial_event_pending:
            self.initial_event_pending = False
            start = PlantEvent("touchdown", self.plant.t, self.plant.state, "left", self.plant.stride_index)
            self._handle_event(start)
        stamp = wire.seconds_to_ns(self.plant.tick * self.period)
        self._publish_state(stamp)
        torques = self._command_for(stamp)
        self.last_torques = torques
        for event in self.plant.step(torques):
            self._handle_event(event)
        self.ticks += 1

    def _pace(self) -> None:
        """Real-time mode: apply arrived reference updates, then wait for the tick's wall-clock time."""
        for layer in ("stride", "event"):
            updates = self.reference_updates[layer]
            for stamp in sorted(updates):
                self._apply_updates(updates.pop(stamp))
        now = time.monotonic()
        if self.wall_start is None or now - (self.wall_start + self.plant.tick * self.period) > 10 * self.period:
            if self.wall_start is not None:  # more than 10 ticks late: re-anchor instead of a catch-up burst
                self.overruns += 1
            self.wall_start = now - self.plant.tick * self.period
        target = self.wall_start + self.plant.tick * self.period
        assert self.executor_ is not None
        # EventsExecutor.spin_once costs ~0.1 ms and overshoots its timeout by ~0.1 ms: take what has
        # arrived even when late (else a late simulator never reads the commands), wait on the executor
        # until just before the tick, then sleep the rest
        self.executor_.spin_once(timeout_sec=0)
        while (remaining := target - time.monotonic()) > SPIN_MARGIN:
            self.executor_.spin_once(timeout_sec=remaining - SPIN_MARGIN)
        if remaining > 0:
            time.sleep(remaining)

    def _on_recorder_status(self, msg: DiagnosticStatus) -> None:
        self.recorder_matched = {kv.key: int(kv.value) for kv in msg.values}

    def _recorder_matched(self) -> bool:
        """Every publisher a recorder listens to has a matched subscription (volatile topics lose
        what is published before matching, so the first tick waits for it). Our own publishers are
        checked here; the other nodes' ones (the layers' commands and references) by the recorder's
        report of its matched publishers against the publishers this node sees in the graph."""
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
                self.wall_start = None
                executor.spin_once(timeout_sec=0.02)
                continue
            if self.wait_for_recorder:
                if not self.spin_until(self._recorder_matched, 30.0):
                    self.get_logger().warning(f"recorder not matched on every topic within 30 s "
                                              f"({self.recorder_matched}); running anyway")
                self.spin_until(lambda: False, 0.5)  # the publisher ends of those pairs match about as fast
                self.wait_for_recorder = False
            self.tick()
            if self.mode == "real_time":
                self._pace()


#: ``cause`` of a safety event: no active real-time layer, or the watchdog (no / too old a command)
CAUSE_NO_LAYER, CAUSE_WATCHDOG = 1.0, 2.0
#: real-time mode: stop waiting on the executor this long before a tick (its timeouts overshoot ~0.1 ms)
SPIN_MARGIN = 2e-4


def main(argv: Sequence[str] | None = None) -> int:
    from slip_sim.nodes import slip_simulator  # Trunk-SLIP / actuated-SLIP configs: the one-leg simulator node

    if slip_simulator.configured_model(sys.argv if argv is None else argv) in slip_simulator.MODELS:
        return slip_simulator.main(argv)

    def spin(node: SimulatorNode) -> None:
        executor = EventsExecutor()
        executor.add_node(node)
        node.run(executor)

    return run_node("slip-sim", SimulatorNode, spin, (ConfigError,), argv, lambda node: node.switcher.destroy())


if __name__ == "__main__":
    sys.exit(main())

