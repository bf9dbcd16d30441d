"""``slip-sim``: the simulator node, standing in for the robot.

Lockstep (default): every control tick it publishes ``/clock`` and ``/slip/joint_states`` (stamp =
sim time), waits for the active real-time layer's ``/slip/hip_torque_cmd`` stamped for that tick,
and steps the plant one period holding that command. Gait events inside the period are published at
their exact times; after each one the simulator waits for the active upper layer's reference update
(stride-to-stride layer after a stride, event-to-event layer after a touchdown or liftoff) and
applies it at the tick boundary. With no active real-time layer, or when its command does not come
within ``watchdog_timeout`` (wall seconds), the safe policy holds: hip torques ``u = -b q_hip_dot``
(a passive joint damper, ``b = safe_hip_damping``), reported on ``/diagnostics``.

With ``interface: hardware`` in the config it is a ros2_control robot instead: it publishes only what
the sensor models (``sensors`` section) give, on ``/joint_states``, ``/imu/data`` and the feet's
``/*_foot/wrench`` (:mod:`slip_msgs_py.hardware_wire`), takes the hip efforts on
``/effort_controller/commands`` (unstamped: in lockstep the first command after a tick's sensors is
that tick's), and puts its state and exact events under ``/slip/truth/`` for evaluation only. It is a
plant and nothing more: the control side (``slip-controller-manager``: the switch service, the watchdog,
the safe policy; ``slip-estimator``: the estimate and the references) runs as for any robot. It
subscribes to the effort command only; a lockstep tick without one within ``effort_timeout`` (a dead
controller manager) holds zero torque, reported on ``/diagnostics``.

Services: ``/slip/switch_controller`` (truth mode; see :mod:`slip_control.nodes.switching`), ``/slip/pause``
(std_srvs/SetBool), ``/slip/reset`` (std_srvs/Trigger), ``/slip/perturb`` (rcl_interfaces/SetParameters:
``d_speed`` m/s, ``d_trunk_angle_deg``, ``d_trunk_rate_deg_s``, ``d_ground`` m: a step of the ground at the
foot, applied at the next Poincare section).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Mapping, Sequence
from typing import ClassVar

from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.publisher import Publisher
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray
from visualization_msgs.msg import MarkerArray

from slip_control.runtime.references import ReferenceHolder
from slip_control.runtime.safety import (
    CAUSE_NO_LAYER,
    CAUSE_WATCHDOG,
    HipDamper,
    SafetyEvent,
    SafetySupervisor,
    Watchdog,
)
from slip_control.runtime.switching import ROLES, SwitchError
from slip_msgs_py import biped_wire as wire
from slip_msgs_py import hardware_wire as hw
from slip_msgs_py import topics
from slip_msgs_py.markers import BipedGeometry, biped_markers
from slip_sim.closed_loop import registry
from slip_sim.config import ConfigError
from slip_sim.nodes.node_args import configured_legs
from slip_sim.nodes.one_leg_simulator import OneLegSimulatorNode
from slip_sim.nodes.robot_topics import RobotTopics
from slip_sim.nodes.sim_common import NODE_NAME as NODE_NAME  # the same node name for every model
from slip_sim.nodes.sim_common import SimulatorBase, destroy_switcher, spin_simulator, stride_extras
from slip_sim.runtime.biped_plant import BipedPlant, PlantEvent
from slip_sim.runtime.sensors import BipedSensors
from slip_sim.shared.node_main import run_node


class SimulatorNode(SimulatorBase):
    """The biped plant behind ROS topics and services (lockstep with the control layers).

    Large because the biped's simulator speaks both interfaces, ``truth`` (the state and events the layers
    read, its own safe policy on them) and ``hardware`` (the truth on ``/slip/truth/*``), each with its
    command path and its first-tick wait (a little over 300 lines): the robot's topics of ``hardware`` are
    :class:`~slip_sim.nodes.robot_topics.RobotTopics`; the sensor models, the estimator and the runtime it
    composes are plain code elsewhere. The ROS side common to every model is
    :class:`~slip_sim.nodes.sim_common.SimulatorBase`."""

    INITIAL_LEG = "left"
    LAYER_ROLES = ROLES
    #: /slip/perturb limits: m/s, deg, deg/s, m (the plant refuses a step not smaller than the leg length)
    PERTURB_LIMITS: ClassVar[Mapping[str, float] | None] = {
        "d_speed": 10.0, "d_trunk_angle_deg": 90.0, "d_trunk_rate_deg_s": 1000.0, "d_ground": 10.0}

    def __init__(self, cli_args: list[str] | None = None) -> None:
        super().__init__(cli_args)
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
        self.config = self._load_config("a biped model YAML, e.g. config/biped.yaml", ("biped",),
                                        "the simulator node runs the biped")
        self._read_common_parameters()
        self.max_torque = float(self.get_parameter("max_hip_torque").value)
        if not (math.isfinite(self.max_torque) and self.max_torque > 0):
            raise ConfigError(f"max_hip_torque={self.max_torque}: must be a finite number > 0 (N m)")
        self.marker_every = max(0, round(float(self.get_parameter("marker_period").value) / self.period))
        self.odom_every = max(0, round(float(self.get_parameter("odom_period").value) / self.period))
        self.odom_msg = Odometry()
        self.odom_msg.header.frame_id = "world"
        self.odom_msg.child_frame_id = "hip"
        self.mode = str(self.get_parameter("mode").value)
        if self.mode not in ("lockstep", "real_time"):
            raise ConfigError(f"mode={self.mode!r}: allowed lockstep, real_time")
        self.wall_start = None
        self.held_command: tuple[int, tuple[float, float]] | None = None
        self.biped = registry.build(self.config)
        self.geometry = BipedGeometry.from_parameters(self.biped.params)
        self.initial_section = registry.to_internal(self.biped, self.config.guess)
        self.initial_references = registry.initial_references(self.config)
        #: the references in effect (truth mode: the setpoint registers the layers update; hardware: the initial
        #: ones, in the truth's messages: the estimator holds the references)
        self.references = ReferenceHolder(self.initial_references)
        self.hardware = self.config.interface == "hardware"
        self.declare_parameter("effort_timeout", EFFORT_TIMEOUT, ParameterDescriptor(
            description="interface: hardware, lockstep: wall s a tick waits for its effort command before the "
            "drives hold zero torque for it (the controller manager answers every tick within its lockstep_timeout)"))
        if self.hardware:  # a plant: the control side (slip-controller-manager) hosts the manager and safe policy
            effort_timeout = float(self.get_parameter("effort_timeout").value)
            if not (math.isfinite(effort_timeout) and self.watchdog.timeout <= effort_timeout <= 3600.0):
                raise ConfigError(f"effort_timeout={effort_timeout}: must be in [watchdog_timeout, 3600] wall s")
            self.watchdog = Watchdog(self.watchdog.timeout, effort_timeout)
        else:
            self._create_switcher("biped")

        self._create_common_interfaces(truth_only=self.hardware)
        #: ``interface: hardware``: the robot's topics (sensors out, efforts in)
        self.robot = RobotTopics(self, self.config.sensors, self._on_effort) if self.hardware else None
        odom = topics.TRUTH_ODOM if self.hardware else topics.ODOM
        self.pub_odom = self.create_publisher(Odometry, odom.name, topics.RELIABLE)
        self.pub_markers = self.create_publisher(MarkerArray, topics.MARKERS.name, topics.RELIABLE)
        if not self.hardware:  # truth mode: this node holds the references the upper layers update
            try:
                safe_policy = HipDamper(float(self.get_parameter("safe_hip_damping").value))
            except ValueError as exc:
                raise ConfigError(str(exc)) from None
            #: the safe policy on the observation the state message carries (the layers' view of the robot)
            self.safety = SafetySupervisor(safe_policy.command, self._publish_safety)
            self.pub_safety = self.create_publisher(JointState, topics.SAFETY.name, topics.RELIABLE)
            self.create_subscription(
                JointState, topics.EVENT_LAYER_REFERENCES.name,
                lambda m: self._on_reference(m, "event"), topics.RELIABLE,
            )
            self.create_subscription(
                JointState, topics.STRIDE_LAYER_REFERENCES.name,
                lambda m: self._on_reference(m, "stride"), topics.RELIABLE,
            )
        self.pub_age = self.create_publisher(Float64, topics.COMMAND_AGE.name, topics.RELIABLE)

        self.saturated_commands = 0
        self.overruns = 0  # real-time mode: times the simulator fell > 10 ticks behind the wall clock
        self._reset_plant()
        if self.switch_host is not None:
            self.switch_host.publish_active_layers()

    # ---------------------------------------------------------------------------------- state
    def _start_plant(self) -> None:
        self.plant = BipedPlant(self.biped, self.initial_section, self.period, self.config.terrain)
        self.held_command = None  # real-time mode: a new run holds nothing, waits for its first command once
        self.first_command_waited = False
        self.wall_start = None
        if self.config.interface == "hardware":  # a new, seeded sensor suite per run (deterministic)
            self.sensors = BipedSensors(self.config.sensors, self.period, self.biped.params.gravity)
        self.references.reset(self.initial_references)
        self.last_torques = (0.0, 0.0)

    # ------------------------------------------------------------------------------ callbacks
    def _on_effort(self, msg: Float64MultiArray) -> None:
        """``interface: hardware``: an effort command answers the tick whose sensors went out last."""
        try:
            u_l, u_r = hw.effort_from(msg)
        except wire.WireError as exc:
            self._reject_command(exc)
            return
        assert self.robot is not None  # (subscribed by it)
        self._accept_command(self.robot.stamp, u_l, u_r)

    def _accept_command(self, stamp: int, u_l: float, u_r: float) -> None:
        """Saturated at ``max_hip_torque`` (counted, reported the first time and every 1000th), then kept."""
        limit = self.max_torque
        if abs(u_l) > limit or abs(u_r) > limit:
            self.saturated_commands += 1
            if self.saturated_commands == 1 or self.saturated_commands % 1000 == 0:
                self._diagnostic(DiagnosticStatus.WARN, f"saturated command ({u_l:.4g}, {u_r:.4g}) N m to "
                                 f"max_hip_torque={limit:g}", saturated=self.saturated_commands)
            u_l, u_r = min(max(u_l, -limit), limit), min(max(u_r, -limit), limit)
        super()._accept_command(stamp, u_l, u_r)

    def _on_reference(self, msg: JointState, layer: str) -> None:
        try:
            self.references.take(layer, wire.stamp_ns(msg.header.stamp), wire.references_from(msg))
        except wire.WireError as exc:
            self._diagnostic(DiagnosticStatus.WARN, f"rejected {layer} reference update: {exc}")

    # ------------------------------------------------------------------------------- the loop
    def _publish_state(self, stamp: int) -> None:
        lengths, rates, forces = self.plant.leg_readings()
        if self.robot is not None:  # the estimator holds the references; the truth's are the initial ones
            readings = self.sensors.read(self.plant.tick, self.plant.y, lengths, rates, forces, self.last_torques)
            self.robot.publish(stamp, readings, self.period)
        msg = wire.state_message(stamp, self.plant.y, self.plant.stance_leg,
                                 wire.LegReadings(lengths, rates, forces), self.last_torques, self.references.refs,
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
                                                   self.geometry, terrain=self.plant.terrain))

    def _command_for(self, stamp: int) -> tuple[float, float]:
        if self.hardware:
            return self._effort_for(stamp)
        if not self.switcher.active["real_time"]:
            return self._safe(stamp, CAUSE_NO_LAYER)
        if self.mode == "real_time":
            return self._held_command(stamp)
        command = self._await_command(stamp)
        if command is not None:
            return self._commanded(stamp, command)
        if self.watchdog.trips % 100 == 1 or not self.safety.safe_mode:
            self._diagnostic(DiagnosticStatus.ERROR, "watchdog: no command from the real-time layer; safe policy",
                             trips=self.watchdog.trips, tick=self.plant.tick)
        return self._safe(stamp, CAUSE_WATCHDOG)

    def _effort_for(self, stamp: int) -> tuple[float, float]:
        """``interface: hardware``: the effort command answering the tick's sensors; without one (a dead
        controller manager) the drives hold zero torque, reported."""
        if self.mode == "real_time":
            return self._held_command(stamp)
        command = self._await_command(stamp)
        if command is not None:
            return command
        if self.watchdog.trips % 100 == 1:
            self._diagnostic(DiagnosticStatus.ERROR, "no effort command within effort_timeout: the drives hold zero "
                             "torque", trips=self.watchdog.trips, tick=self.plant.tick)
        return DRIVES_OFF

    def _safe(self, stamp: int, cause: float) -> tuple[float, float]:
        """The safe policy's torques on the tick's observation (what its state message says); with
        ``interface: hardware`` (the safe policy is the controller manager's) the drives hold zero torque."""
        if self.hardware:
            return DRIVES_OFF
        return self.safety.safe(stamp, self.plant.observation(), cause)

    def _commanded(self, stamp: int, command: tuple[float, float]) -> tuple[float, float]:
        return command if self.hardware else self.safety.commanded(stamp, command)

    def _publish_safety(self, event: SafetyEvent) -> None:
        lengths, rates, forces = self.plant.leg_readings()
        base = wire.state_message(event.stamp, self.plant.y, self.plant.stance_leg,
                                  wire.LegReadings(lengths, rates, forces), self.last_torques, self.references.refs)
        extras = {"safe_policy": float(event.entered), "watchdog_trips": float(self.watchdog.trips),
                  "cause": event.cause}
        self.pub_safety.publish(wire.event_message(base, self.plant.stance_leg or "", self.plant.stride_index, extras))
        self.get_logger().warning(f"t={event.stamp * 1e-9:.3f} s: safe policy {'on' if event.entered else 'off'}")

    def _publish_event(self, event: PlantEvent) -> int:
        stamp = wire.seconds_to_ns(event.time)
        lengths, rates, forces = self.plant.leg_readings()
        base = wire.state_message(stamp, event.state, self.plant.stance_leg if event.kind != "liftoff" else None,
                                  wire.LegReadings(lengths, rates, forces), self.last_torques, self.references.refs)
        extras: dict[str, float] = {}
        if event.kind == "fall":  # reason "left stance: hip too low" -> fall_reason 1 (wire.FALL_REASONS)
            extras = {"fall_reason": wire.FALL_REASONS.get(event.reason.split(": ")[-1], 0.0)}
        if event.kind == "stride":
            extras = stride_extras(event)
        self.pub_events[event.kind].publish(wire.event_message(base, event.leg, event.stride_index, extras))
        return stamp

    def _held_command(self, stamp: int) -> tuple[float, float]:
        """Real-time mode: zero-order hold of the newest command; its age is published and watched. The
        run's first command is waited for (as in lockstep, up to ``lockstep_timeout``) and the wall clock
        starts from it: a real-time layer that is up but has not answered yet is no watchdog trip."""
        if self.held_command is None and not self.commands and not self.first_command_waited:
            self.first_command_waited = True
            first = self._await_command(stamp)
            if first is not None:
                self.commands[stamp] = first
                self.wall_start = None  # pace from here
        if self.commands:
            newest = max(self.commands)
            self.held_command = (newest, self.commands[newest])
            self.commands.clear()
        age = math.inf if self.held_command is None else (stamp - self.held_command[0]) * 1e-9
        self.pub_age.publish(Float64(data=age if math.isfinite(age) else -1.0))
        held = self.held_command
        if self.watchdog.too_old(age) or held is None:  # (no command yet: age inf, a trip)
            if self.watchdog.trips % 100 == 1:
                then = "the drives hold zero torque" if self.hardware else "safe policy"
                self._diagnostic(DiagnosticStatus.ERROR, f"watchdog: command too old; {then}", age=age,
                                 trips=self.watchdog.trips)
            return self._safe(stamp, CAUSE_WATCHDOG)
        return self._commanded(stamp, held[1])

    def _await_layer(self, layer: str, stamp: int) -> None:
        """Wait for the active ``layer``'s update answering the event ``stamp``; apply it.
        (Real-time mode does not wait: updates are applied at the tick they arrive; neither does the
        hardware interface: the estimator waits for the layers, answering its own events.)"""
        if self.hardware or not self.switcher.active[layer] or self.mode == "real_time":
            return
        if not self.spin_until(lambda: self.references.waiting(layer, stamp), self.lockstep_timeout):
            self._diagnostic(DiagnosticStatus.ERROR, f"{layer} layer did not answer an event; references kept",
                             stamp_ns=stamp)
            return
        self.references.apply(layer, stamp)

    def _handle_event(self, event: PlantEvent) -> None:
        stamp = self._publish_event(event)
        if event.kind == "stride":
            self._await_layer("stride", stamp)
        elif event.kind in ("touchdown", "liftoff"):
            self._await_layer("event", stamp)
        elif event.kind == "fall":
            self._report_fall(event)

    def _republish_tick(self) -> None:
        super()._republish_tick()
        if self.robot is not None:
            self.robot.republish()

    def _await_readers(self) -> None:
        """``interface: hardware``: before the first tick, until every reader the graph shows of ``/clock``
        and the sensor topics is matched (volatile topics: a reader matched late would miss the first
        tick) and an effort publisher is (the recorder's wait then counts it too), at most ``READERS_WAIT``
        wall s (the contract of any lockstep plant, docs/hardware.md)."""
        robot = self.robot
        if robot is None:
            return
        if not self.spin_until(lambda: robot.readers_matched([self.pub_clock]), READERS_WAIT):
            self.get_logger().warning(f"not every sensor topic's reader, or no effort publisher, matched within "
                                      f"{READERS_WAIT:g} s; running anyway")

    def _recorded_publishers(self) -> list[tuple[Publisher, int]]:
        if self.robot is None:
            return super()._recorded_publishers()
        sensors = self.robot.publishers  # the recorder, and the estimator if active
        need = 1  # the recorder; the control side's readers as the graph shows them
        return [(self.pub_clock, need), (self.pub_state, 1), *((p, 1) for p in self.pub_events.values()),
                *((p, need) for p in sensors)]

    def _pace(self) -> None:
        """Real-time mode: apply arrived reference updates, then wait for the tick's wall-clock time."""
        self.references.apply_all()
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


#: wall s the first tick waits for the readers of the hardware interface's topics
READERS_WAIT = 10.0
#: default ``effort_timeout`` (wall s)
EFFORT_TIMEOUT = 30.0
#: the drives' torque on a tick without an effort command (``interface: hardware``)
DRIVES_OFF = (0.0, 0.0)
#: real-time mode: stop waiting on the executor this long before a tick (its timeouts overshoot ~0.1 ms)
SPIN_MARGIN = 2e-4


def simulator_class(argv: Sequence[str]) -> type[SimulatorBase]:
    """The simulator node class of the model the command line's configuration names: by the registry's
    number of legs (:func:`slip_sim.nodes.node_args.configured_legs`), the one-leg node for Trunk-SLIP and
    actuated-SLIP, this module's for the biped."""
    nodes: dict[int, type[SimulatorBase]] = {1: OneLegSimulatorNode, 2: SimulatorNode}
    return nodes[configured_legs(argv)]


def main(argv: Sequence[str] | None = None) -> int:
    node = simulator_class(sys.argv if argv is None else argv)
    return run_node("slip-sim", node, spin_simulator, (ConfigError, SwitchError), argv, destroy_switcher)


if __name__ == "__main__":
    sys.exit(main())

