"""What the two simulator nodes share: the biped's (:mod:`slip_sim.nodes.simulator`) and the one-leg
models' (:mod:`slip_sim.nodes.one_leg_simulator`). Same node name, topics and services; the subclass
supplies the plant and the model's parts of the loop (``_start_plant``, ``_publish_state``,
``_command_for``, ``_on_command``, ``_handle_event``; the biped also ``_pace`` for its real-time mode).

:class:`SimulatorBase` holds the common publishers, subscriptions and services
(``/slip/switch_controller``, ``/slip/pause``, ``/slip/reset``, ``/slip/perturb``), the diagnostics,
the lockstep wait for a command, the recorder wait and the run loop (:meth:`SimulatorBase.run`,
:meth:`SimulatorBase.tick`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor, ParameterType, SetParametersResult
from rcl_interfaces.srv import SetParameters
from rclpy.exceptions import ParameterUninitializedException
from rclpy.executors import Executor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from slip_control.nodes.switching import POLL_TICKS, LayerSwitcher, SwitchHost, TickPosition
from slip_control.runtime.lockstep import take_command, wait_until
from slip_control.runtime.safety import Watchdog
from slip_control.runtime.switching import ScheduledSwitch, SwitchError
from slip_msgs_py import biped_wire as wire
from slip_msgs_py import topics
from slip_msgs_py.status_wire import SIMULATOR_STATUS, FallReport
from slip_sim.config import ConfigError, ModelConfig, load_config
from slip_sim.nodes.recorder_watch import RECORDER_NODE, RecorderWatch
from slip_sim.runtime.biped_plant import PlantEvent
from slip_sim.runtime.perturbations import PerturbationSchedule, parse_request
from slip_sim.shared.node_main import stop_requested

NODE_NAME = "slip_simulator"
#: default ``lockstep_timeout`` (wall s)
LOCKSTEP_TIMEOUT = 10.0


def stride_extras(event: PlantEvent) -> dict[str, float]:
    """The extra fields of a stride event message."""
    return wire.stride_fields(event.stride_time, event.stride_length, event.mean_speed, event.hip_work,
                              event.perturbation, event.ground_step)


def spin_simulator(node: SimulatorBase) -> None:
    """``run_node``'s spin for a simulator node: its loop on an EventsExecutor."""
    executor = EventsExecutor()
    executor.add_node(node)
    node.run(executor)


def destroy_switcher(node: SimulatorBase) -> None:
    if node.switch_host is not None:
        node.switch_host.destroy()


#: wall s between the composed runtime's side work (:attr:`SimulatorBase.side_work`)
SIDE_WORK_PERIOD = 0.005
class SimulatorBase(Node):
    """A plant behind the simulator's ROS topics and services (lockstep with the control layers).

    Large because it is the whole ROS side of a simulator process, and its parts share one tick's state (the
    plant, the commands waiting by stamp, the pause and reset, the recorder's first-tick wait): parameters,
    publishers, the pause/reset/perturb services, the lockstep wait and the tick loop. What is not ROS lives
    outside it and is tested without a process: the plant (:mod:`slip_sim.runtime`), the perturbation
    requests (:mod:`slip_sim.runtime.perturbations`), switching, the watchdog, the safe policy and the
    references (:mod:`slip_control.runtime`); the recorder's report of its matches is read by
    :class:`~slip_sim.nodes.recorder_watch.RecorderWatch`. What differs per model is in the subclasses
    (:class:`slip_sim.nodes.simulator.SimulatorNode`, the one-leg node)."""

    #: after sim times in log and service texts: " s" (the biped, SI) or "" (the one-leg models' own unit)
    TIME_UNIT = " s"
    #: the leg of the touchdown event published before the first tick
    INITIAL_LEG = ""
    #: ``/slip/perturb``: the largest ``|value|`` per field (None: no limit here; the plant checks)
    PERTURB_LIMITS: ClassVar[Mapping[str, float] | None] = None
    #: the layer roles this simulator runs
    LAYER_ROLES: ClassVar[tuple[str, ...]] = ("real_time",)
    #: the command's fields (in the switch report's jump) and their unit
    COMMAND_FIELDS: ClassVar[tuple[str, ...]] = ("left_hip", "right_hip")
    COMMAND_UNIT = "N m"

    plant: Any  # BipedPlant or OneLegPlant: t, tick, state, stride_index, fallen, step(), perturb()
    #: the controller manager's front, when this node hosts it (not with ``interface: hardware``)
    switch_host: SwitchHost | None = None

    @property
    def switcher(self) -> LayerSwitcher:
        """The hosted controller manager's layer switcher (truth mode, the one-leg models)."""
        assert self.switch_host is not None, "this simulator hosts no controller manager (interface: hardware)"
        return self.switch_host.switcher
    initial_event_pending: bool  # set by _reset_plant: publish the touchdown the run starts at
    last_torques: tuple[float, float]
    mode = "lockstep"
    wall_start: float | None = None
    #: work the composed runtime does beside the simulation (the recorder taking its queues), at most every
    #: SIDE_WORK_PERIOD wall s: between ticks and while a tick waits for its command
    side_work: Callable[[], None] | None = None
    _side_work_at = 0.0
    #: the work of a controller manager composed into this process (``interface: hardware``, the chained
    #: manager's :meth:`work`): done after every spin, between ticks and while a tick waits for its command
    companion: Callable[[], object] | None = None

    def __init__(self, cli_args: list[str] | None = None) -> None:
        super().__init__(NODE_NAME, cli_args=cli_args)

    def destroy_node(self) -> None:
        """The controller manager's nodes go with the simulator's (a simulator made in a test process
        would otherwise keep publishing its latched list to every later test in the domain)."""
        if self.switch_host is not None:
            self.switch_host.destroy()
        super().destroy_node()

    # ------------------------------------------------------------------------------ set-up
    def _load_config(self, required: str, models: tuple[str, ...], runs: str) -> ModelConfig:
        """The ``config`` parameter's configuration; a :class:`ConfigError` unless its model is one of ``models``."""
        path = str(self.get_parameter("config").value)
        if not path:
            raise ConfigError(f"parameter 'config' is required ({required})")
        config = load_config(path)
        if config.model not in models:
            raise ConfigError(f"{path}: {runs}; got {config.model}")
        return config

    def _read_common_parameters(self) -> None:
        """``control_period`` (checked), ``watchdog_timeout``, ``lockstep_timeout``, ``start_paused``,
        ``wait_for_recorder``."""
        self.period = float(self.get_parameter("control_period").value)
        if not (math.isfinite(self.period) and 1e-5 <= self.period <= 0.1):
            raise ConfigError(f"control_period={self.period}: must be in [1e-5, 0.1]{self.TIME_UNIT}")
        watchdog = float(self.get_parameter("watchdog_timeout").value)
        if not (math.isfinite(watchdog) and 1e-4 <= watchdog <= 60.0):
            raise ConfigError(f"watchdog_timeout={watchdog}: must be in [1e-4, 60] wall s")
        self.declare_parameter("lockstep_timeout", LOCKSTEP_TIMEOUT, ParameterDescriptor(
            description="wall s a lockstep tick waits for a late command or reference update before the layer is "
            "taken for gone (then the watchdog and the safe policy); late answers within it change nothing"))
        self.lockstep_timeout = float(self.get_parameter("lockstep_timeout").value)
        if not (math.isfinite(self.lockstep_timeout) and watchdog <= self.lockstep_timeout <= 600.0):
            raise ConfigError(f"lockstep_timeout={self.lockstep_timeout}: must be in [watchdog_timeout, 600] wall s")
        #: the control runtime's watchdog (its trip and late counts, the wait of the next lockstep tick)
        self.watchdog = Watchdog(watchdog, self.lockstep_timeout)
        self.waiting_for: int | None = None  # the stamp a lockstep tick is waiting for a command for
        self.paused = bool(self.get_parameter("start_paused").value)
        self.wait_for_recorder = bool(self.get_parameter("wait_for_recorder").value)
        self.declare_parameter("switch_schedule", Parameter.Type.STRING_ARRAY, ParameterDescriptor(
            description="switches made at stride boundaries: STRIDE:ACTIVATE[,DEACTIVATE] (nodes joined by +), "
            "e.g. ['10:slip_real_time_stiff,slip_real_time']"))
        try:
            entries = self.get_parameter("switch_schedule").value or []
        except ParameterUninitializedException:  # not given: nothing scheduled
            entries = []
        try:
            self.schedule = sorted((ScheduledSwitch.parse(str(e)) for e in entries), key=lambda s: s.stride)
        except SwitchError as exc:
            raise ConfigError(f"switch_schedule: {exc}") from None
        #: ``/slip/perturb`` with ``at_stride``: stride -> the plant's perturbation, handed to the plant while
        #: that stride runs (so it is applied at the section ending it); cleared by a reset
        self.perturb_schedule = PerturbationSchedule()

    def _create_switcher(self, model: str, roles: tuple[str, ...] | None = None) -> None:
        """The controller manager for the layer nodes of ``model``'s wire schema (``roles``: default
        ``LAYER_ROLES``), hosted here: this node owns the tick loop."""
        self.switch_host = SwitchHost(
            self, roles or self.LAYER_ROLES, model, self._position, self._diagnostic, self.COMMAND_FIELDS,
            self.COMMAND_UNIT, self.TIME_UNIT, self.schedule, on_change=self.watchdog.rearm,
            on_activation=self._on_activation,
            sim_time_ns=lambda: wire.seconds_to_ns(self.plant.t) if hasattr(self, "plant") else 0)

    def _position(self) -> TickPosition:
        tick = self.plant.tick
        return TickPosition(tick, tick * self.period, self.plant.stride_index)

    def _on_activation(self) -> None:
        if self.waiting_for is not None:  # a layer switched in while a tick waits for it
            self._republish_tick()

    def _create_common_interfaces(self, truth_only: bool = False) -> None:
        """The publishers, subscriptions and services both simulators have, and the command bookkeeping.
        ``truth_only`` (``interface: hardware``): the state and events go to ``/slip/truth/...``, for
        evaluation; the control layers get the estimator's instead."""
        self.clock_msg = Clock()
        self.state_msg: JointState | None = None
        self.pub_clock = self.create_publisher(Clock, topics.CLOCK.name, topics.CLOCK_QOS)
        state_topic = topics.TRUTH_JOINT_STATES if truth_only else topics.JOINT_STATES
        event_topics = topics.TRUTH_EVENT_TOPICS if truth_only else topics.EVENT_TOPICS
        self.pub_state = self.create_publisher(JointState, state_topic.name, topics.RELIABLE)
        self.pub_events = {
            kind: self.create_publisher(JointState, topic.name, topics.RELIABLE)
            for kind, topic in event_topics.items()
        }
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name, topics.RELIABLE)
        self.pub_active = self.create_publisher(DiagnosticStatus, topics.ACTIVE_LAYERS.name, topics.LATCHED)
        if not truth_only:  # (a robot takes efforts instead: the hardware interface's subscription)
            self.create_subscription(JointState, topics.HIP_TORQUE_CMD.name, self._on_command, topics.RELIABLE)
        self.create_service(SetBool, topics.PAUSE, self._on_pause)
        self.create_service(Trigger, topics.RESET, self._on_reset)
        self.create_service(SetParameters, topics.PERTURB, self._on_perturb)
        #: the recorder's latched report of its matched publishers, read before a recorded run's first tick
        self.recorder = RecorderWatch(self) if self.wait_for_recorder else None
        self.commands: dict[int, tuple[float, float]] = {}
        self.rejected_commands = 0
        self.commands_received = 0
        self.ticks = 0
        self.executor_: Executor | None = None

    def _reset_plant(self) -> None:
        """Back to the configured initial section state (at start and on ``/slip/reset``)."""
        self._start_plant()
        self.perturb_schedule = PerturbationSchedule()  # those scheduled were for the run that ended
        self.initial_event_pending = True
        self.commands.clear()
        if self.switch_host is not None:
            self.switch_host.tick_changes.clear()  # a switch report's "typical change per tick": this run's only

    # ------------------------------------------------------------------- the model's parts
    def _start_plant(self) -> None:
        """A new plant at the configured initial section state (and what goes with it)."""
        raise NotImplementedError

    def _on_command(self, msg: JointState) -> None:
        """A command of the real-time layer: kept for its tick, or rejected and counted."""
        try:
            stamp, first, second = self._decode_command(msg)
        except wire.WireError as exc:
            self._reject_command(exc)
            return
        self._accept_command(stamp, first, second)

    def _decode_command(self, msg: JointState) -> tuple[int, float, float]:
        """(stamp ns, the command's two fields) in the model's wire schema (the biped's here)."""
        return wire.command_from(msg)

    def _accept_command(self, stamp: int, first: float, second: float) -> None:
        """A decoded command (``COMMAND_FIELDS``), kept for the tick of ``stamp``."""
        self.commands[stamp] = (first, second)
        self.commands_received += 1

    def _publish_state(self, stamp: int) -> None:
        raise NotImplementedError

    def _command_for(self, stamp: int) -> tuple[float, float]:
        raise NotImplementedError

    def _handle_event(self, event: PlantEvent) -> None:
        raise NotImplementedError

    def _republish_tick(self) -> None:
        """The waiting tick's state and clock once more, for a layer activated during the wait (the
        state topic is volatile: a node that subscribed after it went out has not seen it)."""
        if self.state_msg is not None:
            self.pub_state.publish(self.state_msg)
            self.pub_clock.publish(self.clock_msg)

    def _pace(self) -> None:
        """Real-time mode: wait for the tick's wall-clock time (only the biped has the mode)."""

    # --------------------------------------------------------------------------- reporting
    def _reject_command(self, exc: Exception) -> None:
        """A command message that does not decode: counted, and reported on /diagnostics the first time and
        every 1000th (at most about once a second at 1 kHz)."""
        self.rejected_commands += 1
        if self.rejected_commands == 1 or self.rejected_commands % 1000 == 0:
            self._diagnostic(DiagnosticStatus.WARN, f"rejected command: {exc}", rejected=self.rejected_commands)

    def _diagnostic(self, level: bytes, message: str, status_name: str = SIMULATOR_STATUS,
                    **values: object) -> None:
        status = DiagnosticStatus(level=level, name=status_name, message=message, hardware_id=NODE_NAME)
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        self._publish_status(status)

    def _publish_status(self, status: DiagnosticStatus) -> None:
        """One status on /diagnostics, stamped with the plant's time."""
        array = DiagnosticArray()
        array.header.stamp = wire.to_time(wire.seconds_to_ns(self.plant.t))
        array.status = [status]
        self.pub_diag.publish(array)

    def _report_fall(self, event: PlantEvent) -> None:
        self.get_logger().warning(f"fall at t={event.time:.4f}{self.TIME_UNIT}: {event.reason}")
        self._publish_status(FallReport(event.reason, event.time, NODE_NAME).to_status())

    # --------------------------------------------------------------------------- services
    def _on_pause(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        self.paused = bool(request.data)
        response.success = True
        response.message = f"{'paused' if self.paused else 'running'} at t={self.plant.t:.4f}{self.TIME_UNIT}"
        return response

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._reset_plant()
        response.success = True
        response.message = "reset to the configured initial section state"
        return response

    def _on_perturb(self, request: SetParameters.Request, response: SetParameters.Response) -> SetParameters.Response:
        """``d_*`` (:data:`~slip_sim.runtime.perturbations.PERTURB_SCALE`) at the next section, or with
        ``at_stride`` N (integer) at the section ending stride N (the bag's stride index), however late the
        simulator's loop answers (:mod:`slip_sim.runtime.perturbations` says what is taken)."""
        numbers = {ParameterType.PARAMETER_INTEGER: "integer_value", ParameterType.PARAMETER_DOUBLE: "double_value"}
        fields = [(p.name, getattr(p.value, numbers[p.value.type]) if p.value.type in numbers else None)
                  for p in request.parameters]
        try:
            asked = parse_request(fields, self.PERTURB_LIMITS)
            values = asked.values
            # the plant refuses what it cannot do (actuated-SLIP: no trunk) with a ValueError
            perturbation = self.plant.checked_perturbation(values["d_speed"], values["d_trunk_angle_deg"],
                                                           values["d_trunk_rate_deg_s"], values["d_ground"])
            if asked.at_stride is None:
                self.plant.perturb(*perturbation)
                reason = "applied at the next Poincare section"
            else:
                self.perturb_schedule.add(asked.at_stride, perturbation, self.plant.stride_index)
                reason = f"scheduled at the section ending stride {asked.at_stride}"
        except ValueError as exc:  # PerturbationError among them
            response.results = [SetParametersResult(successful=False, reason=str(exc))]
            return response
        response.results = [SetParametersResult(successful=True, reason=reason)]
        return response

    # ----------------------------------------------------------------------------- the loop
    def _do_side_work(self, now: float) -> None:
        """:attr:`side_work`, when it is due."""
        if self.side_work is not None and now - self._side_work_at >= SIDE_WORK_PERIOD:
            self._side_work_at = now
            self.side_work()

    def spin_until(self, ready: Callable[[], bool], timeout: float,
                   every: tuple[float, Callable[[], None]] | None = None) -> bool:
        """Spin the executor (and the side work) until ``ready()`` is true or ``timeout`` wall seconds pass
        (:func:`slip_control.runtime.lockstep.wait_until`; ``every``: periodic work while waiting)."""
        executor = self.executor_
        assert executor is not None

        companion = self.companion

        def spin(seconds: float) -> None:
            self._do_side_work(time.monotonic())
            executor.spin_once(timeout_sec=seconds)
            if companion is not None:
                companion()

        return wait_until(ready, timeout, spin, every=every)

    def _await_command(self, stamp: int) -> tuple[float, float] | None:
        """Lockstep: the command stamped ``stamp`` (older ones are dropped), or None (a watchdog trip,
        counted here).

        A command later than ``watchdog_timeout`` (the real-time budget) is still waited for, up to
        ``lockstep_timeout``, so a stalled layer or a busy machine does not change a lockstep run; each
        late one is counted and reported on ``/diagnostics``. A layer that misses ``lockstep_timeout`` is
        taken for gone: until it answers again every tick waits only ``watchdog_timeout``, and the switch
        service and announcements are taken every tick.

        During a long wait the switch service and the announcements are taken every
        ``SWITCH_POLL_WHILE_WAITING`` s (:meth:`SwitchHost.poll_while_waiting`); a layer activated then (a
        respawned one: bring-up's supervision) gets this tick's state again, so it answers the tick the dead
        one did not, and the run goes on as if nothing had happened."""
        # a long wait: take switch requests (a respawned layer) meanwhile
        poll = None if self.switch_host is None else self.switch_host.poll_while_waiting(self.watchdog.timeout)
        self.waiting_for = stamp
        try:
            taken = take_command(self.commands, stamp, self.watchdog,
                                 lambda ready, timeout: self.spin_until(ready, timeout, every=poll))
        finally:
            self.waiting_for = None
        command, late = taken
        if late is not None:
            self._report_late(late)
        return command

    def _report_late(self, waited: float) -> None:
        late = self.watchdog.late
        if late == 1 or late % 100 == 0:
            self._diagnostic(DiagnosticStatus.WARN, f"lockstep: a command came {waited * 1e3:.0f} ms late (budget "
                             f"watchdog_timeout {self.watchdog.timeout * 1e3:g} ms); waited for it, the run is "
                             "unchanged", late_commands=late, longest_wait_s=round(self.watchdog.longest_wait, 4),
                             tick=self.plant.tick)

    def tick(self) -> None:
        """One lockstep control tick."""
        host = self.switch_host
        if host is not None and host.schedule:
            host.scheduled_switches(self.plant.stride_index)
        due = self.perturb_schedule.pop_due(self.plant.stride_index) if self.perturb_schedule else None
        if due is not None:
            self.plant.perturb(*due)
        if self.initial_event_pending:
            self.initial_event_pending = False
            start = PlantEvent("touchdown", self.plant.t, self.plant.state, self.INITIAL_LEG, self.plant.stride_index)
            self._handle_event(start)
        stamp = wire.seconds_to_ns(self.plant.tick * self.period)
        self._publish_state(stamp)
        torques = self._command_for(stamp)
        if host is not None:
            host.commanded(torques, self.last_torques)
        self.last_torques = torques
        for event in self.plant.step(torques):
            self._handle_event(event)
        self.ticks += 1

    def _recorder_matched(self) -> bool:
        """Every publisher a recorder listens to has a matched subscription (volatile topics lose
        what is published before matching, so the first tick waits for it). Our own publishers are
        checked here: each has matched as many subscriptions as it needs and every subscription the
        graph shows on its topic, the recorder's among them (a count alone is not enough: the layers
        subscribe to the events too, and on a loaded machine they can match first). The other nodes'
        publishers (the layers' commands and references) by the recorder's report of its matched
        publishers against the publishers this node sees in the graph."""
        for publisher, need in self._recorded_publishers():
            readers = self.get_subscriptions_info_by_topic(publisher.topic_name)
            if not any(r.node_name == RECORDER_NODE for r in readers):
                return False
            if publisher.get_subscription_count() < max(need, len(readers)):
                return False
        assert self.recorder is not None  # (made when wait_for_recorder is set)
        return self.recorder.has_matched(self)

    #: set once the first tick's readers were waited for (:meth:`_await_readers`)
    readers_checked = False

    def _await_readers(self) -> None:
        """Before the first tick: the plant's side of the contract (nothing here; the biped's hardware
        interface waits until the control side's readers of its tick, and an effort publisher, are matched)."""

    def _recorded_publishers(self) -> list[tuple[Publisher, int]]:
        """Our publishers the first tick waits for, each with the subscriptions it needs (the recorder's;
        the state's also the active real-time layer's)."""
        need_rt = 2 if self.switcher.active["real_time"] else 1
        return [(self.pub_clock, 1), (self.pub_state, need_rt), *((p, 1) for p in self.pub_events.values())]

    def run(self, executor: Executor) -> None:
        """The simulation loop, until shutdown (or SIGINT/SIGTERM in a process with its own handlers: the
        composed runtime, :mod:`slip_sim.nodes.container`)."""
        self.executor_ = executor
        while rclpy.ok() and not stop_requested():
            self._do_side_work(time.monotonic())
            if self.switch_host is not None and (self.paused or self.plant.fallen or self.watchdog.silent
                                                 or self.plant.tick % POLL_TICKS == 0):
                self.switch_host.poll()  # switch requests and announcements: only here, between two ticks
            if self.companion is not None:
                self.companion()
            if self.paused or self.plant.fallen:
                self.wall_start = None
                executor.spin_once(timeout_sec=0.002 if self.companion is not None else 0.02)
                continue
            if not self.readers_checked:  # first: the recorder's wait counts the publishers this node sees then
                self.readers_checked = True
                self._await_readers()
            if self.wait_for_recorder:
                if not self.spin_until(self._recorder_matched, 30.0):
                    self.get_logger().warning(f"recorder not matched on every topic within 30 s "
                                              f"({self.recorder and self.recorder.matched}); running anyway")
                self.spin_until(lambda: False, 0.5)  # the publisher ends of those pairs match about as fast
                self.wait_for_recorder = False
            self.tick()
            if self.mode == "real_time":
                self._pace()
