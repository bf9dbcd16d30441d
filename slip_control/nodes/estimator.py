"""``slip-estimator``: the state-estimator layer of a robot with ``interface: hardware``. It reads what
the robot measures, the ros2_control topics of :mod:`slip_msgs_py.hardware_wire` (``/joint_states``,
``/imu/data``, ``/left_foot/wrench``, ``/right_foot/wrench``), runs
:class:`slip_control.estimation.BipedEstimator` on them once per control tick, and publishes exactly
what the control layers read in truth mode: ``/slip/joint_states`` (the estimated state, with the
references in effect) and ``/slip/events/{touchdown,liftoff,stride}`` stamped with the tick they were
detected at (their estimated instant inside it in the extra field ``event_time``, s, and their state's
forward speed the speed at that instant: :meth:`BipedEstimator.event_state`), and ``/slip/events/fall``
once when the estimate shows a fall (the model's rule on the estimate,
:class:`slip_control.runtime.falls.FallDetector`: a robot knows no truth). The control layers
are unchanged; the real-time layer sends its torques to ``/effort_controller/commands``
(``command_interface:=effort_controller``).

The estimator holds the references as the simulator does in truth mode (a robot's setpoint registers):
after each event it publishes, it waits (lockstep; ``reference_timeout`` wall s at most) for the
active upper layer's update answering it and applies it before the tick's state goes out, so the run is
the offline :func:`slip_sim.closed_loop.offline.run_sensed` to rounding. In ``mode:=real_time`` it does
not wait: updates apply at the tick they arrive. Which layers are active it reads from the simulator's
``/slip/active_layers``.

One tick = one message on each sensor topic and one ``/clock`` (the tick's time, ``tick_time:=clock``,
the default: the simulator's); on a robot without ``/clock``, ``tick_time:=sensor_stamp`` takes the
tick's time from its ``/joint_states`` stamp. The four sensor messages of a tick carry the same stamp
(when their readings were taken); messages are paired in arrival order per topic, and a message
whose stamp differs from the others' is dropped (``unpaired``). Bad input is rejected, counted and
reported on ``/diagnostics`` (status ``slip_biped/estimator``): wrong joint names or lengths and
wrong frames on arrival; NaN or infinite values and stale or out-of-order stamps by the estimator,
which holds its last good estimate for them. A clock that goes back (``/slip/reset``) restarts the estimate.

A managed node (role ``estimator``), switched through ``/slip/switch_controller`` like the other
layers: inactive, it keeps estimating but publishes nothing, so the simulator's watchdog and safe
policy take over exactly as for a dead real-time layer.
"""

from __future__ import annotations

import sys
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import Executor
from rclpy.experimental import EventsExecutor
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from slip_control.estimation import BipedEstimator, BipedEstimatorParameters, EstimatedEvent
from slip_control.nodes.layer_node import USER_ERRORS, LayerNode, tick_settings
from slip_control.runtime.falls import FallDetector
from slip_control.runtime.references import ANSWERED_BY, ReferenceHolder
from slip_msgs_py import biped_wire as wire
from slip_msgs_py import hardware_wire as hw
from slip_msgs_py import topics
from slip_msgs_py.status_wire import ActiveLayers
from slip_sim.closed_loop import registry
from slip_sim.config import ConfigError, load_config
from slip_sim.shared.node_main import run_node
from slip_sim.shared.params import from_mapping, to_mapping
from slip_sim.shared.signals import BipedReadings

#: the per-tick inputs, paired in arrival order
INPUTS = ("clock", "joints", "imu", "left", "right")
SENSORS = INPUTS[1:]
DIAGNOSTIC_NAME = "slip_biped/estimator"


class EstimatorNode(LayerNode):
    ROLE = "estimator"
    KEYS = ("pitch_filter_tau", "contact_on", "contact_off", "touchdown_slip_window")
    gains_class = BipedEstimatorParameters
    CONFIG_DESCRIPTION = "biped model YAML (required): the model, the estimator's defaults, the initial references"

    def __init__(self, name: str = "slip_estimator", cli_args: list[str] | None = None) -> None:
        self.estimator: BipedEstimator | None = None
        super().__init__(name, cli_args)
        self.declare_parameter("control_period", 1e-3, ParameterDescriptor(description="s, the sensors' tick"))
        self.declare_parameter("mode", "lockstep", ParameterDescriptor(
            description="lockstep (wait for the upper layers' answer to each event) | real_time (do not wait)"))
        self.declare_parameter("reference_timeout", 10.0, ParameterDescriptor(
            description="lockstep: wall s to wait for an upper layer's answer to an event"))
        self.declare_parameter("tick_time", "clock", ParameterDescriptor(
            description="clock: a tick's time from /clock (simulation) | sensor_stamp: from its /joint_states stamp"))
        self.period, self.mode, tick_time = tick_settings(self)
        self.reference_timeout = float(self.get_parameter("reference_timeout").value)
        self.inputs = INPUTS if tick_time == "clock" else SENSORS
        self.executor_: Executor | None = None
        self.restart()

    # ------------------------------------------------------------------------------ set-up
    def load_defaults(self, path: str) -> Mapping[str, float]:
        if not path:
            raise ConfigError("parameter 'config' is required (a biped YAML, e.g. config/biped_hardware.yaml)")
        self.model_config = load_config(path, model="biped")
        return to_mapping(self.model_config.estimator or BipedEstimatorParameters())

    def estimator_parameters(self) -> BipedEstimatorParameters:
        return from_mapping(BipedEstimatorParameters, {key: float(self.get_parameter(key).value) for key in self.KEYS})

    def rebuild(self) -> None:
        if self.estimator is not None:  # new settings, same estimate (no restart on a parameter change)
            self.estimator.parameters = self.estimator_parameters()

    def restart(self) -> None:
        """A fresh estimate and the configured initial references (at start and when the clock goes back)."""
        config = self.model_config
        assert config is not None
        biped = registry.build(config)
        self.estimator = BipedEstimator(self.estimator_parameters(), biped.params, self.period)
        self.references = ReferenceHolder(registry.initial_references(config))
        self.falls = FallDetector(biped.hip_floor * biped.params.leg_length)
        self.fallen = ""  # the reason of the fall the estimate showed ('' while running)
        self.queues: dict[str, deque[Any]] = {kind: deque() for kind in INPUTS}
        self.good_readings: BipedReadings | None = None
        self.last_clock: int | None = None
        self.reported_rejections: dict[str, int] = {}
        self.stride_count = 0  # strides completed

    def make_interfaces(self) -> None:
        self.rejected: dict[str, int] = {}  # on arrival: wrong names/lengths/frames; and unpaired
        self.active_layers: dict[str, str] = {}
        self.layers_awaited = False  # the first event's wait for /slip/active_layers is done
        self.state_msg: JointState | None = None
        self.pub_state = self.create_publisher(JointState, topics.JOINT_STATES.name, topics.RELIABLE)
        self.pub_events = {kind: self.create_publisher(JointState, topics.EVENT_TOPICS[kind].name, topics.RELIABLE)
                           for kind in (*ANSWERED_BY, "fall")}
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name, topics.RELIABLE)
        self.create_subscription(Clock, topics.CLOCK.name, lambda m: self._arrive("clock", m), topics.RELIABLE)
        checks: dict[str, tuple[type, str, Callable[[Any], None]]] = {
            "joints": (JointState, topics.HW_JOINT_STATES.name, hw.check_joint_states),
            "imu": (Imu, topics.IMU.name, hw.check_imu),
            "left": (WrenchStamped, topics.FOOT_WRENCHES[0].name, lambda m: hw.check_wrench(m, 0)),
            "right": (WrenchStamped, topics.FOOT_WRENCHES[1].name, lambda m: hw.check_wrench(m, 1)),
        }
        for kind, (msg_type, name, check) in checks.items():
            self.create_subscription(msg_type, name, self._checked(kind, check), topics.RELIABLE)
        self.create_subscription(DiagnosticStatus, topics.ACTIVE_LAYERS.name, self._on_active, topics.LATCHED)
        self.create_subscription(JointState, topics.EVENT_LAYER_REFERENCES.name,
                                 lambda m: self._on_update(m, "event"), topics.RELIABLE)
        self.create_subscription(JointState, topics.STRIDE_LAYER_REFERENCES.name,
                                 lambda m: self._on_update(m, "stride"), topics.RELIABLE)

    # ------------------------------------------------------------------------------ inputs
    def _checked(self, kind: str, check: Callable[[Any], None]) -> Callable[[Any], None]:
        def on_message(msg: Any) -> None:
            try:
                check(msg)
            except wire.WireError as exc:
                self._reject(f"{kind}: {exc}", str(exc))
                return
            self._arrive(kind, msg)

        return on_message

    def _arrive(self, kind: str, msg: Any) -> None:
        if kind in self.inputs:  # not /clock with tick_time:=sensor_stamp
            self.queues[kind].append(msg)

    def _reject(self, reason: str, detail: str) -> None:
        self.rejected[reason] = self.rejected.get(reason, 0) + 1
        count = self.rejected[reason]
        if count == 1 or count % 1000 == 0:  # at most ~1/s at 1 kHz
            self._diagnostic(DiagnosticStatus.WARN, f"rejected sensor message ({count}x): {detail}",
                             reason=reason, count=count)

    def _on_active(self, msg: DiagnosticStatus) -> None:
        self.active_layers = dict(ActiveLayers.from_status(msg).layers)

    def _on_update(self, msg: JointState, layer: str) -> None:
        try:
            self.references.take(layer, wire.stamp_ns(msg.header.stamp), wire.references_from(msg))
        except wire.WireError as exc:
            self._diagnostic(DiagnosticStatus.WARN, f"rejected {layer} reference update: {exc}")

    def _diagnostic(self, level: bytes, message: str, **values: object) -> None:
        array = DiagnosticArray()
        array.header.stamp = wire.to_time(self.last_clock or 0)
        status = DiagnosticStatus(level=level, name=DIAGNOSTIC_NAME, message=message, hardware_id=self.get_name())
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        array.status = [status]
        self.pub_diag.publish(array)

    # ------------------------------------------------------------------------------ the loop
    def next_tick(self) -> tuple[Any, ...] | None:
        """The oldest complete tick (clock and four sensor messages of one stamp), or None; sensor
        messages older than the others at the head of their queue are dropped as ``unpaired``."""
        while all(self.queues[kind] for kind in self.inputs):
            heads = {kind: hw.stamp_of(self.queues[kind][0]) for kind in SENSORS}
            newest = max(heads.values())
            if all(stamp == newest for stamp in heads.values()):
                ticked = tuple(self.queues[kind].popleft() for kind in self.inputs)
                return ticked if self.inputs is INPUTS else (None, *ticked)
            for kind, stamp in heads.items():
                if stamp < newest:
                    self.queues[kind].popleft()
                    self._reject("unpaired", f"{kind} stamped {stamp * 1e-9:.4f} s has no matching messages")
        return None

    def process_ready(self) -> None:
        while (inputs := self.next_tick()) is not None:
            self.process(*inputs)

    def process(self, clock: Clock | None, joints: JointState, imu: Imu, left: WrenchStamped,
                right: WrenchStamped) -> None:
        """One tick: estimate, publish and answer its events, publish the state (``clock`` None:
        ``tick_time:=sensor_stamp``)."""
        now = wire.stamp_ns(clock.clock) if clock is not None else hw.stamp_of(joints)
        if self.last_clock is not None and now < self.last_clock:  # the simulator was reset
            self.get_logger().info(f"clock went back to {now * 1e-9:.4f} s: estimate restarted")
            queued = self.queues
            self.restart()
            self.queues = queued
        self.last_clock = now
        assert self.estimator is not None
        tick = round(now * 1e-9 / self.period)
        readings = hw.readings_from(round(hw.stamp_of(joints) * 1e-9 / self.period), joints, imu, left, right)
        rejected_before = sum(self.estimator.rejected.values())
        try:
            _, events = self.estimator.update(readings, tick)
        except ValueError as exc:  # no good reading yet: nothing to publish
            self._reject("no estimate", str(exc))
            return
        if sum(self.estimator.rejected.values()) == rejected_before:
            self.good_readings = readings
        assert self.good_readings is not None  # the first reading was good, or update() raised
        readings = self.good_readings  # a rejected reading: the last good one's legs and efforts go out too
        for reason, count in self.estimator.rejected.items():
            if count != self.reported_rejections.get(reason, 0) and (count == 1 or count % 1000 == 0):
                self._diagnostic(DiagnosticStatus.WARN, f"rejected sensor reading ({count}x): {reason}; "
                                 "last good estimate held", reason=reason, count=count)
            self.reported_rejections[reason] = count
        if not self.active:
            return
        good = self.estimator.last_observation
        assert good is not None
        legs = wire.LegReadings(readings.leg_lengths, readings.leg_rates, readings.foot_forces)
        if self.mode == "real_time":
            self.references.apply_all()
        state = self.estimator.state()
        for event in events:
            base = wire.state_message(now, self.estimator.event_state(event),
                                      good.stance_leg if event.kind != "liftoff" else None, legs,
                                      readings.hip_efforts, self.references.refs)
            self.pub_events[event.kind].publish(wire.event_message(base, event.leg, self.strides(event),
                                                                   event_extras(event)))
            if self.mode == "lockstep":
                self._await_update(ANSWERED_BY[event.kind], now)
        refs = self.references.refs
        if not self.fallen and (reason := self.falls.reason(state)):
            self._report_fall(reason, wire.state_message(now, state, good.stance_leg, legs, readings.hip_efforts,
                                                         refs), good.stance_leg)
        self.state_msg = wire.state_message(now, state, good.stance_leg, legs, readings.hip_efforts, refs,
                                            self.state_msg)
        self.pub_state.publish(self.state_msg)

    def _report_fall(self, reason: str, base: JointState, stance_leg: str | None) -> None:
        """The estimate shows a fall (:class:`FallDetector`): once per run, on ``/slip/events/fall`` (its
        ``fall_reason`` code) and ``/diagnostics``; the controller manager's safe policy takes over."""
        self.fallen = reason
        extras = {"fall_reason": wire.FALL_REASONS[reason]}
        self.pub_events["fall"].publish(wire.event_message(base, stance_leg or "", self.stride_count, extras))
        self._diagnostic(DiagnosticStatus.ERROR, f"the estimate shows a fall: {reason}", reason=reason)
        self.get_logger().warning(f"t={wire.stamp_ns(base.header.stamp) * 1e-9:.3f} s: the estimate shows a fall "
                                  f"({reason})")

    def strides(self, event: EstimatedEvent) -> int:
        """An event's ``stride_index``, counted as the simulator does: a stride event carries the index
        of the stride it ends (from 0), the others the index of the stride they are in."""
        index = self.stride_count
        if event.kind == "stride":
            self.stride_count += 1
        return index

    def _await_update(self, layer: str, stamp: int) -> None:
        deadline = time.monotonic() + self.reference_timeout
        assert self.executor_ is not None
        # the controller manager's latched /slip/active_layers follows the switch that activated this node:
        # until it has come, which layers answer is unknown (not "none": the first events would go unanswered);
        # waited for once (a node run without a manager hears none)
        if not self.active_layers and not self.layers_awaited:
            self.layers_awaited = True
            while not self.active_layers and time.monotonic() < deadline:
                self.executor_.spin_once(timeout_sec=0.01)
        if not self.active_layers.get(layer):
            return
        while not self.references.waiting(layer, stamp):
            if time.monotonic() > deadline:
                self._diagnostic(DiagnosticStatus.ERROR, f"{layer} layer did not answer an event; references kept",
                                 stamp_ns=stamp)
                return
            self.executor_.spin_once(timeout_sec=0.01)
        self.references.apply(layer, stamp)


#: the extra field of the estimator's event messages with the event's estimated instant (s)
EVENT_TIME_FIELD = "event_time"


def event_extras(event: EstimatedEvent) -> dict[str, float]:
    """An event's extra fields: a stride's as the simulator's (no perturbation is known to the estimator: 0),
    then :data:`EVENT_TIME_FIELD`, the estimated instant of the event (s, sub-tick; the header is the tick's)."""
    extras = {} if event.kind != "stride" else wire.stride_fields(event.stride_time, event.stride_length,
                                                                 event.mean_speed, event.hip_work)
    return {**extras, EVENT_TIME_FIELD: event.time}


def spin_estimator(node: EstimatorNode) -> None:
    """Spin on an EventsExecutor, processing every complete tick between spins (the lockstep wait for
    the upper layers spins the same executor)."""
    executor = EventsExecutor()
    executor.add_node(node)
    node.executor_ = executor
    while rclpy.ok():
        executor.spin_once(timeout_sec=0.05)
        node.process_ready()


def main(argv: Sequence[str] | None = None) -> int:
    return run_node("slip-estimator", EstimatorNode, spin_estimator, USER_ERRORS, argv)


if __name__ == "__main__":
    sys.exit(main())
