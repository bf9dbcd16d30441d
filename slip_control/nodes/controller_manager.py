"""``slip-controller-manager``: the control side's controller manager for a robot (``interface: hardware``),
after ros2_control's ``controller_manager``. The plant (``slip-sim``, another simulator, a robot) only
publishes what it measures and takes efforts; everything that decides what the drives get lives here:

* **switching**: ``/slip/switch_controller``, ``/slip/controllers``, ``/slip/active_layers`` and the
  switches of ``switch_schedule`` (:class:`slip_control.nodes.switching.SwitchHost`), for the layer roles
  real_time, event, stride and estimator;
* **the tick**: one per ``/clock`` message (``tick_time:=clock``, the default) or per ``/joint_states``
  (``tick_time:=sensor_stamp``, a robot without ``/clock``). In lockstep the tick waits for the active
  real-time layer's ``/slip/hip_torque_cmd`` stamped for it (it answers the estimator's state of that tick)
  and writes it to ``/effort_controller/commands``; in real time each command is forwarded as it arrives
  and every tick checks its age;
* **the watchdog and the safe policy**: with no active real-time layer, or no command within
  ``watchdog_timeout`` (lockstep: a late one is still waited for up to ``lockstep_timeout``, as in truth
  mode), the efforts are a passive damper on the hip encoders' rates, ``u = -b q_dot``
  (``safe_hip_damping``; :class:`slip_control.runtime.safety.HipDamper`), which needs no estimate. Each
  takeover and its end is a safety event on ``/slip/events/safety`` (the estimator's last state, the tick's stamp,
  ``safe_policy``, ``watchdog_trips``, ``cause``), reported on ``/diagnostics`` (``slip_biped/controller_manager``);
* **falls**: when the estimator reports one (``/slip/events/fall``: the estimate shows it), the safe policy
  (``cause`` 3) holds until the run restarts (the plant's clock goes back), whatever the real-time layer sends.

So exactly one effort command answers each lockstep tick, whatever the layers do, from the first
activation on: the effort publisher is made then, so a plant that waits for it (docs/hardware.md) starts
with the layers up. A plant that stops
publishing stops the ticks: the manager waits (a plant that is paused is not an error). Bad sensor messages
are the estimator's to reject; a ``/joint_states`` with the wrong joints is ignored here too (counted)."""

from __future__ import annotations

import math
import sys
import time
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import ParameterUninitializedException
from rclpy.executors import Executor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from slip_control.nodes.estimator import EstimatorNode
from slip_control.nodes.layer_node import USER_ERRORS, tick_settings
from slip_control.nodes.real_time import RealTimeNode
from slip_control.nodes.switching import POLL_TICKS, SwitchHost, TickPosition
from slip_control.runtime.lockstep import take_command, wait_until
from slip_control.runtime.safety import (
    CAUSE_CHAIN,
    CAUSE_FALL,
    CAUSE_NO_LAYER,
    CAUSE_WATCHDOG,
    HipDamper,
    SafetyEvent,
    SafetySupervisor,
    Watchdog,
)
from slip_control.runtime.switching import ESTIMATOR_ROLE, ROLES, ScheduledSwitch, SwitchError
from slip_control.runtime.timing import TickTimer
from slip_msgs_py import biped_wire as wire
from slip_msgs_py import hardware_wire as hw
from slip_msgs_py import topics
from slip_sim.closed_loop import registry
from slip_sim.config import ConfigError, load_config
from slip_sim.shared.node_main import run_node, stop_requested

# The safe policy's parts are imported as the simulator imports them: one implementation
# (slip_control.runtime.safety), hosted by the manager in hardware mode and by the simulator in truth mode.

NODE_NAME = "slip_controller_manager"
DIAGNOSTIC_NAME = "slip_biped/controller_manager"
TIMING_NAME = "slip_biped/controller_manager/timing"
#: ns a fall event may be stamped after the newest tick (a later one is the run's before a reset)
FALL_STALE_NS = 100_000_000
#: ``chain``: the layers run in the manager's tick (ros2_control's chained controllers)
CHAINS = ("", "estimator,real_time")
#: wall s between takes of the switch service while no tick is waiting
IDLE_POLL_PERIOD = 0.02


class ControllerManagerNode(Node):
    """The controller manager of ``interface: hardware`` (module doc).

    Large because it is ros2_control's controller manager in one node: the hardware interface's topics in
    (clock, joints, IMU, feet) and efforts out, the lockstep wait for each tick's command, the watchdog and
    the safe policy on the hip encoders, switching (its :class:`~slip_control.nodes.switching.SwitchHost`),
    timing, and the chained fast path that runs the estimator and the real-time layer in its own tick. The
    decisions are the control runtime's (:mod:`slip_control.runtime`: switching, safety, lockstep, timing),
    tested without a process; what is here is their wiring to the ROS graph."""

    COMMAND_FIELDS = ("left_hip", "right_hip")

    def __init__(self, cli_args: list[str] | None = None) -> None:
        super().__init__(NODE_NAME, cli_args=cli_args)
        self.declare_parameter("config", "", ParameterDescriptor(
            description="biped model YAML with interface: hardware (required), e.g. config/biped_hardware.yaml"))
        self.declare_parameter("control_period", 1e-3, ParameterDescriptor(description="s, the plant's tick"))
        self.declare_parameter("mode", "lockstep", ParameterDescriptor(
            description="lockstep (each tick waits for its command) | real_time (forward commands as they come)"))
        self.declare_parameter("watchdog_timeout", 0.05, ParameterDescriptor(description="wall s"))
        self.declare_parameter("lockstep_timeout", 10.0, ParameterDescriptor(
            description="wall s a lockstep tick waits for a late command before the real-time layer is taken "
            "for gone (then the safe policy)"))
        self.declare_parameter("safe_hip_damping", 5.0, ParameterDescriptor(description="N m s/rad"))
        self.declare_parameter("tick_time", "clock", ParameterDescriptor(
            description="clock: a tick per /clock (simulation) | sensor_stamp: per /joint_states (a robot)"))
        self.declare_parameter("switch_schedule", Parameter.Type.STRING_ARRAY, ParameterDescriptor(
            description="switches made at stride boundaries (the estimator's strides): "
            "STRIDE:ACTIVATE[,DEACTIVATE], nodes joined by +"))
        self.declare_parameter("chain", "", ParameterDescriptor(
            description="'estimator,real_time': run the estimator and the real-time layer in this process, in "
            "each tick, in memory (read -> estimate -> real-time law -> write); '' (default): separate nodes",
            read_only=True))
        path = str(self.get_parameter("config").value)
        if not path:
            raise ConfigError("parameter 'config' is required (a biped YAML with interface: hardware)")
        config = load_config(path, model="biped")
        if config.interface != "hardware":
            raise ConfigError(f"{path}: slip-controller-manager runs interface: hardware; with interface: truth "
                              "the simulator hosts the controller manager")
        self.period, self.mode, tick_time = tick_settings(self)
        chain = str(self.get_parameter("chain").value).replace(" ", "")
        if chain not in CHAINS:
            raise ConfigError(f"chain:={chain!r}: allowed {' or '.join(repr(c) for c in CHAINS)}")
        try:
            self.watchdog = Watchdog(float(self.get_parameter("watchdog_timeout").value),
                                     float(self.get_parameter("lockstep_timeout").value))
            self.safe_policy = HipDamper(float(self.get_parameter("safe_hip_damping").value))
            schedule = [ScheduledSwitch.parse(str(e)) for e in self._schedule_entries()]
        except (ValueError, SwitchError) as exc:
            raise ConfigError(str(exc)) from None
        self.initial_references = registry.initial_references(config)
        self.safety: SafetySupervisor[tuple[float, float]] = SafetySupervisor(self.safe_policy.on_hip_rates,
                                                                              self._publish_safety)
        #: made at the first activation: a plant that waits for it (docs/hardware.md) starts with the layers up
        self.pub_efforts: Publisher | None = None
        self.pub_safety = self.create_publisher(JointState, topics.SAFETY.name, topics.RELIABLE)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name, topics.RELIABLE)
        self.last_stamp = 0  # the newest tick's (ns); the switch host reads the position from the start
        self.strides = 0
        self.host = SwitchHost(self, (*ROLES, ESTIMATOR_ROLE), "biped", self._position, self._diagnostic,
                               self.COMMAND_FIELDS, "N m", schedule=schedule, on_change=self._on_switched)
        self.ticks: deque[int] = deque()  # stamps (ns) of the ticks not processed yet
        self.timer = TickTimer(self.period, paced=self.mode == "real_time")
        self.hip_rates: tuple[float, float] = (0.0, 0.0)  # the encoders' newest (rad/s)
        self.estimate: JointState | None = None  # the estimator's newest state message
        self.commands: dict[int, tuple[float, float]] = {}
        self.newest: tuple[int, tuple[float, float]] | None = None  # real time: the newest command
        self.rejected = 0
        self.chain_failures = 0  # ticks the chained estimator or law raised in
        self._processed = 0  # ticks processed (the switch service is taken every POLL_TICKS of them)
        self._polled = 0.0  # monotonic s of the last idle take of the switch service
        self.restart(0)
        #: the chained layers (``chain``), nodes of this process: the estimator's tick and the law's answer
        #: are called here, in memory; their topics still go out (the bag, the upper layers)
        self.chain: tuple[EstimatorNode, RealTimeNode] | None = None
        if chain:
            estimator, real_time = EstimatorNode(cli_args=cli_args), RealTimeNode(cli_args=cli_args, chained=True)
            self.chain = (estimator, real_time)
        else:
            if tick_time == "clock":
                self.create_subscription(Clock, topics.CLOCK.name, self._on_clock, topics.RELIABLE)
            self.create_subscription(JointState, topics.HW_JOINT_STATES.name,
                                     lambda m: self._on_joints(m, tick_time == "sensor_stamp"), topics.RELIABLE)
            self.create_subscription(JointState, topics.HIP_TORQUE_CMD.name, self._on_command, topics.RELIABLE)
            self.create_subscription(JointState, topics.JOINT_STATES.name, self._on_estimate, topics.NEWEST_ONLY)
        self.create_subscription(JointState, topics.STRIDE.name, self._on_stride, topics.RELIABLE)
        self.create_subscription(JointState, topics.FALL.name, self._on_fall, topics.RELIABLE)
        self.executor_: Executor | None = None
        self.host.publish_active_layers()

    def _on_switched(self) -> None:
        self.watchdog.rearm()  # a new active set: give it the full lockstep wait
        if self.pub_efforts is None and any(self.host.active.values()):
            self.pub_efforts = self.create_publisher(Float64MultiArray, topics.EFFORT_COMMANDS.name,
                                                     topics.RELIABLE)

    def _schedule_entries(self) -> list[str]:
        try:
            return [str(e) for e in self.get_parameter("switch_schedule").value or []]
        except ParameterUninitializedException:
            return []

    def restart(self, stamp: int) -> None:
        """A new run (at start and when the plant's clock goes back: a reset)."""
        self.last_stamp = stamp
        self.strides = 0  # strides the estimator has completed
        self.fallen = False  # the estimator reported a fall: the safe policy holds until the run restarts
        self.last_efforts: tuple[float, float] = (0.0, 0.0)
        self.commands.clear()
        self.newest = None
        self.host.tick_changes.clear()

    def destroy_node(self) -> None:
        self.host.destroy()
        for node in self.chain or ():
            node.destroy_node()
        super().destroy_node()

    # ---------------------------------------------------------------------------------- inputs
    def _position(self) -> TickPosition:
        tick = round(self.last_stamp * 1e-9 / self.period)
        return TickPosition(tick, tick * self.period, self.strides)

    def _tick(self, stamp: int) -> None:
        self.ticks.append(stamp)

    def _on_clock(self, msg: Clock) -> None:
        self._tick(wire.stamp_ns(msg.clock))

    def _on_joints(self, msg: JointState, ticks: bool) -> None:
        try:
            hw.check_joint_states(msg)
        except wire.WireError as exc:
            self.rejected += 1
            if self.rejected == 1 or self.rejected % 1000 == 0:
                self._diagnostic(DiagnosticStatus.WARN, f"ignored /joint_states ({self.rejected}x): {exc}")
            return
        self._take_hip_rates(msg)
        if ticks:
            self._tick(hw.stamp_of(msg))

    def _on_command(self, msg: JointState) -> None:
        try:
            stamp, u_l, u_r = wire.command_from(msg)
        except wire.WireError as exc:
            self._diagnostic(DiagnosticStatus.WARN, f"rejected command: {exc}")
            return
        if self.mode == "lockstep":
            self.commands[stamp] = (u_l, u_r)
            return
        self.newest = (stamp, (u_l, u_r))
        if self.host.active["real_time"] and not self.fallen:  # real time: forward it now, the plant holds it
            self._write(stamp, self.safety.commanded(stamp, (u_l, u_r)))

    def _on_estimate(self, msg: JointState) -> None:
        self.estimate = msg

    def _on_stride(self, msg: JointState) -> None:
        try:
            self.strides = int(wire.event_fields(msg, required=("stride_index",))["stride_index"]) + 1
        except wire.WireError:
            return

    def _on_fall(self, msg: JointState) -> None:
        if wire.stamp_ns(msg.header.stamp) > self.last_stamp + FALL_STALE_NS:  # the run before a reset's
            return
        if not self.fallen:
            self.fallen = True
            self._diagnostic(DiagnosticStatus.ERROR, "the estimator reports a fall; safe policy until the run "
                             "restarts", stamp_ns=wire.stamp_ns(msg.header.stamp))

    def _take_hip_rates(self, joints: JointState) -> None:
        """The hip encoders' rates of a ``/joint_states`` (kept unless finite): the safe policy's input."""
        rates = (float(joints.velocity[0]), float(joints.velocity[1]))
        if all(math.isfinite(r) for r in rates):
            self.hip_rates = rates

    # ------------------------------------------------------------------------------ outputs
    def _write_safe(self, stamp: int, cause: float) -> None:
        """The safe policy's efforts for the tick (entering it, a safety event with ``cause``)."""
        self._write(stamp, self.safety.safe(stamp, self.hip_rates, cause))

    def _write(self, stamp: int, efforts: tuple[float, float]) -> None:
        self.host.commanded(efforts, self.last_efforts)
        self.last_efforts = efforts
        if self.pub_efforts is not None:  # (not before the first activation)
            self.pub_efforts.publish(hw.effort_command(efforts))
        self.timer.written()
        if self.timer.due:
            self._publish_timing()

    def _publish_timing(self) -> None:
        """The last window's tick timing on ``/diagnostics`` (``slip_biped/controller_manager/timing``); a
        window with overruns is a WARN."""
        summary = self.timer.summary()
        level = DiagnosticStatus.WARN if summary.overruns else DiagnosticStatus.OK
        values = summary.values()
        self._diagnostic(level, f"tick latency p99 {values['latency_p99_ms']:.3f} ms, {summary.overruns} overruns "
                         f"({summary.dropped} dropped) in {summary.ticks} ticks", status_name=TIMING_NAME,
                         **{k: round(v, 4) for k, v in values.items()})

    def _diagnostic(self, level: bytes, message: str, status_name: str = DIAGNOSTIC_NAME, **values: object) -> None:
        array = DiagnosticArray()
        array.header.stamp = wire.to_time(self.last_stamp)
        status = DiagnosticStatus(level=level, name=status_name, message=message, hardware_id=NODE_NAME)
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        array.status = [status]
        self.pub_diag.publish(array)

    def _publish_safety(self, event: SafetyEvent) -> None:
        base = self.estimate
        if base is None:  # no estimate yet: the initial references, the efforts, nothing estimated
            legs = wire.LegReadings((0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
            base = wire.state_message(event.stamp, [0.0] * 10, None, legs, self.last_efforts,
                                      self.initial_references)
        base.header.stamp = wire.to_time(event.stamp)
        extras = {"safe_policy": float(event.entered), "watchdog_trips": float(self.watchdog.trips),
                  "cause": event.cause}
        self.pub_safety.publish(wire.event_message(base, "", self.strides, extras))
        self.get_logger().warning(f"t={event.stamp * 1e-9:.3f} s: safe policy {'on' if event.entered else 'off'}")

    # ------------------------------------------------------------------------------ the loop
    def _begin(self, stamp: int) -> None:
        """A tick begins: a new run if the clock went back; the switches due."""
        if stamp < self.last_stamp:
            self.get_logger().info(f"clock went back to {stamp * 1e-9:.4f} s: a new run")
            self.restart(stamp)
            self.timer.pause()
        self.last_stamp = stamp
        if self.host.schedule:
            self.host.scheduled_switches(self.strides)

    def process(self, stamp: int) -> None:
        """One tick of separate layer nodes: the switches due, then its efforts (module doc)."""
        self._begin(stamp)
        if self.fallen:
            self._write_safe(stamp, CAUSE_FALL)
        elif not self.host.active["real_time"]:
            self._write_safe(stamp, CAUSE_NO_LAYER)
        elif self.mode == "real_time":
            age = math.inf if self.newest is None else (stamp - self.newest[0]) * 1e-9
            if self.watchdog.too_old(age):
                self._report_trip("no fresh command from the real-time layer", age=age)
                self._write_safe(stamp, CAUSE_WATCHDOG)
        else:
            command = self._await_command(stamp)
            if command is None:
                self._report_trip("no command from the real-time layer")
                self._write_safe(stamp, CAUSE_WATCHDOG)
            else:
                self._write(stamp, self.safety.commanded(stamp, command))

    def process_chained(self, inputs: tuple[Any, ...], dropped: bool = False) -> None:
        """One tick of the chain (``chain``): the estimator's tick (its state and events go out; in lockstep
        it waits for the upper layers' answers), then the real-time law on that state, in memory, and the
        efforts. An exception in either is the safe policy for the tick, reported with its text.
        ``dropped`` (real time, a newer tick's inputs are already in): the estimate only (it integrates every
        tick), no effort: the newest tick is answered, not a burst of stale ones."""
        assert self.chain is not None
        estimator, real_time = self.chain
        clock, joints = inputs[0], inputs[1]
        stamp = wire.stamp_ns(clock.clock) if clock is not None else hw.stamp_of(joints)
        self._begin(stamp)
        self._take_hip_rates(joints)
        try:
            estimator.process(*inputs)
        except Exception as exc:  # a robot's loop goes on: the safe policy, reported
            self._chain_failed(stamp, "estimator", exc)
            return
        state = estimator.state_msg
        fresh = state is not None and wire.stamp_ns(state.header.stamp) == stamp and estimator.active
        if fresh:
            self.estimate = state
        if dropped:
            self.timer.drop()
        elif self.fallen:
            self._write_safe(stamp, CAUSE_FALL)
        elif self.host.active["real_time"] != real_time.get_name():  # none, or a node outside the chain
            if self.host.active["real_time"] and self.safety.safe_mode is False:
                self._diagnostic(DiagnosticStatus.ERROR, f"the active real-time layer {self.host.active['real_time']} "
                                 f"is not the chained {real_time.get_name()}; safe policy")
            self._write_safe(stamp, CAUSE_NO_LAYER)
        elif not fresh:  # the estimator is inactive or has no estimate yet: no state to answer
            self._report_trip("no state estimate for the real-time law")
            self._write_safe(stamp, CAUSE_WATCHDOG)
        else:
            assert state is not None
            try:
                command = real_time.answer(state)
            except Exception as exc:
                self._chain_failed(stamp, "real-time law", exc)
                return
            self._write(stamp, self.safety.commanded(stamp, command))

    def _chain_failed(self, stamp: int, part: str, exc: Exception) -> None:
        """The chained ``part`` raised in the tick ``stamp``: the safe policy for it, reported."""
        self._write_safe(stamp, CAUSE_CHAIN)
        self.chain_failures += 1
        if self.chain_failures == 1 or self.chain_failures % 100 == 0:
            self._diagnostic(DiagnosticStatus.ERROR, f"chained tick: the {part} raised {type(exc).__name__}: {exc}; "
                             "safe policy for the tick", failures=self.chain_failures)

    def _report_trip(self, what: str, age: float | None = None) -> None:
        if self.watchdog.trips % 100 == 1 or not self.safety.safe_mode:
            message = f"watchdog: {what}; safe policy"
            if age is None:
                self._diagnostic(DiagnosticStatus.ERROR, message, trips=self.watchdog.trips)
            else:
                self._diagnostic(DiagnosticStatus.ERROR, message, trips=self.watchdog.trips, age=age)

    def _await_command(self, stamp: int) -> tuple[float, float] | None:
        poll = self.host.poll_while_waiting(self.watchdog.timeout)
        taken = take_command(self.commands, stamp, self.watchdog,
                             lambda ready, timeout: self._spin_until(ready, timeout, poll))
        command, late = taken
        if late is not None and (self.watchdog.late == 1 or self.watchdog.late % 100 == 0):
            self._diagnostic(DiagnosticStatus.WARN, f"lockstep: a command came {late * 1e3:.0f} ms late; waited for "
                             "it", late_commands=self.watchdog.late,
                             longest_wait_s=round(self.watchdog.longest_wait, 4))
        return command

    def _spin_until(self, ready: Callable[[], bool], timeout: float, poll: tuple[float, Callable[[], None]]) -> bool:
        executor = self.executor_
        assert executor is not None
        return wait_until(ready, timeout, lambda seconds: executor.spin_once(timeout_sec=seconds), every=poll)

    def _next_tick(self) -> tuple[Any, ...] | int | None:
        """The next tick to process: the chained estimator's inputs, or a tick stamp; None if none is ready."""
        if self.chain is not None:
            return self.chain[0].next_tick()
        return self.ticks.popleft() if self.ticks else None

    def attach(self, executor: Executor) -> None:
        """The executor this node (and its chained nodes: their lifecycle services, the estimator's lockstep
        wait for the upper layers) is spun by."""
        self.executor_ = executor
        if self.chain is not None:
            self.chain[0].executor_ = executor
            self.host.switcher.serving = executor

    def work(self) -> bool:
        """The loop's work without blocking: every tick that is ready (the switch service between ticks),
        or, with none ready, the switch service at most every ``IDLE_POLL_PERIOD`` s. False if no tick was
        ready. (Composed into the simulator's process, its loop calls this on every spin.)"""
        tick = self._next_tick()
        if tick is None:
            now = time.monotonic()
            if now - self._polled > IDLE_POLL_PERIOD:  # a spin of the switch service costs ~0.15 ms: not per message
                self._polled = now
                self.host.poll()
            return False
        newest_only = self.chain is not None and self.mode == "real_time"
        while tick is not None:
            following = self._next_tick() if newest_only else None
            if self._processed % POLL_TICKS == 0 or self.watchdog.silent:
                self.host.poll()
            self.timer.start()
            if isinstance(tick, int):
                self.process(tick)
            else:
                self.process_chained(tick, dropped=following is not None)
            self._processed += 1
            tick = following if following is not None else self._next_tick()
        return True

    def run(self, executor: Executor) -> None:
        """Process the ticks as they come, until shutdown; the switch service between ticks."""
        self.attach(executor)
        while rclpy.ok() and not stop_requested():
            if not self.work():
                executor.spin_once(timeout_sec=IDLE_POLL_PERIOD)


def spin_manager(node: ControllerManagerNode) -> None:
    executor = EventsExecutor()
    executor.add_node(node)
    for chained in node.chain or ():
        executor.add_node(chained)
    node.run(executor)


def main(argv: Sequence[str] | None = None) -> int:
    return run_node("slip-controller-manager", ControllerManagerNode, spin_manager, (*USER_ERRORS, SwitchError),
                    argv, lambda node: node.host.destroy())


if __name__ == "__main__":
    sys.exit(main())
