"""The controller manager's ROS side: which layer node is active in each role, switched at runtime after
ros2_control's ``switch_controller`` (the rules: :mod:`slip_control.runtime.switching`). Hosted by the node
that owns the tick loop (:class:`SwitchHost`): the simulator with ``interface: truth``,
``slip-controller-manager`` (:mod:`slip_control.nodes.controller_manager`) with ``interface: hardware``.

**Knowing the layer nodes.** Every layer node announces itself, latched, on
``/slip/layer_announcements`` (name, role, lifecycle state, model; :mod:`slip_control.nodes.layer_node`),
so the manager knows every layer node on the graph whatever its name and whenever it was started. It
republishes what it knows, latched, on ``/slip/controllers`` (one status per node: role, lifecycle
state, active, still on the graph), which ``slip-switch --list`` prints.

**The request** is an ``rcl_interfaces/srv/SetParameters`` call on ``/slip/switch_controller`` (common
interfaces only) with the parameters

* ``activate_controllers`` (string array): layer nodes to activate,
* ``deactivate_controllers`` (string array): layer nodes to deactivate,
* ``strictness`` (integer): 1 = BEST_EFFORT (skip what cannot be done), 2 = STRICT (all or nothing).

**Atomic at a tick boundary.** The switch service lives on a node of its own with its own executor,
which the host spins only between two control ticks (every ``POLL_TICKS`` ticks while running,
continuously while paused), never while it waits for a tick's command; a scheduled switch is made at
the same place. So a request is applied at a tick boundary: the lifecycle transitions (configure if
needed, deactivate, activate) are made, then the active set changes, then the next tick's state is
published. A newly activated real-time node is already subscribed, so it answers that very state;
the host reports the command's jump at that tick (:meth:`SwitchHost.commanded`).
"""

from __future__ import annotations

import math
import statistics
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.msg import Parameter, ParameterType, SetParametersResult
from rcl_interfaces.srv import SetParameters
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node

from slip_control.runtime.switching import (
    BEST_EFFORT,
    STRICT,
    LayerNodeInfo,
    ScheduledSwitch,
    SwitchError,
    active_text,
    plan_switch,
)
from slip_msgs_py import biped_wire as wire
from slip_msgs_py import topics
from slip_msgs_py.status_wire import ActiveLayers, ControllerEntry, LayerAnnouncement, SwitchPoint, SwitchReport

#: wall seconds to wait for a layer node's lifecycle service to appear, and for its answer
SERVICE_TIMEOUT = 3.0
#: wall seconds a switch waits for the announcement of a node it does not know yet (one just started)
ANNOUNCE_WAIT = 2.0
#: wall seconds between checks of which known nodes are still on the graph
GRAPH_CHECK_PERIOD = 0.5
#: while running, switch requests are taken every this many control ticks (a spin of the manager's
#: executor costs ~0.15 ms, measured: every 20 ticks is ~8 us a tick, a 20 ms latency at 1 kHz)
POLL_TICKS = 20
#: wall seconds between takes of the announcements (and graph checks) while running
REFRESH_PERIOD = 0.2
#: wall s between takes of the switch service while a lockstep tick waits longer than the watchdog
SWITCH_POLL_WHILE_WAITING = 0.25
#: ticks of command history behind a switch report's "typical change per tick"
TICK_CHANGE_HISTORY = 200


def parse_switch_request(parameters: Sequence[Parameter]) -> tuple[list[str], list[str], bool]:
    """(activate, deactivate, strict) of a ``/slip/switch_controller`` request."""
    activate: list[str] = []
    deactivate: list[str] = []
    strictness = STRICT
    for p in parameters:
        if p.name in ("activate_controllers", "deactivate_controllers"):
            if p.value.type != ParameterType.PARAMETER_STRING_ARRAY:
                raise SwitchError(f"{p.name} must be a string array")
            (activate if p.name.startswith("activate") else deactivate).extend(p.value.string_array_value)
        elif p.name == "strictness":
            if p.value.type != ParameterType.PARAMETER_INTEGER or p.value.integer_value not in (BEST_EFFORT, STRICT):
                raise SwitchError("strictness must be the integer 1 (BEST_EFFORT) or 2 (STRICT)")
            strictness = p.value.integer_value
        else:
            raise SwitchError(
                f"unknown switch field {p.name!r}; use activate_controllers, deactivate_controllers, strictness"
            )
    overlap = set(activate) & set(deactivate)
    if overlap:
        raise SwitchError(f"both activated and deactivated: {sorted(overlap)}")
    return activate, deactivate, strictness == STRICT


class LayerSwitcher:
    """The controller manager of one simulator: the known layer nodes and the active one per role.

    ``roles``: the roles this simulator runs (the one-leg models: only ``real_time``); ``model``: the
    wire schema its layer nodes must speak; ``sim_time_ns``: the stamp of ``/slip/controllers`` (sim
    time, as every stamped slip message: a bag orders its messages by it)."""

    def __init__(self, owner: Node, roles: Sequence[str], model: str, sim_time_ns: Callable[[], int]) -> None:
        self.roles = tuple(roles)
        self.model = model
        self.sim_time_ns = sim_time_ns
        self.known: dict[str, LayerNodeInfo] = {}
        self.active: dict[str, str] = dict.fromkeys(self.roles, "")
        # the lifecycle clients and the announcements (spun inside a switch), and the switch service (spun
        # between ticks only; its callback spins the other executor, never its own)
        self.node = rclpy.create_node(f"{owner.get_name()}_switcher", context=owner.context,
                                      start_parameter_services=False)
        self.executor = SingleThreadedExecutor(context=owner.context)
        self.executor.add_node(self.node)
        self.front = rclpy.create_node(f"{owner.get_name()}_manager", context=owner.context,
                                       start_parameter_services=False)
        self.front_executor = SingleThreadedExecutor(context=owner.context)
        self.front_executor.add_node(self.front)
        self._clients: dict[tuple[str, str], object] = {}
        #: the executor serving the layer nodes' lifecycle services when they share the simulator's process
        #: (the composed runtime): spun too while a call waits, else the call would wait for itself
        self.serving: Executor | None = None
        self._destroyed = False
        self._announcements = 0
        self._changed = True
        self._graph_checked = 0.0
        self._refreshed = 0.0
        self.node.create_subscription(DiagnosticStatus, topics.LAYER_ANNOUNCEMENTS.name, self._on_announcement,
                                      topics.LATCHED_HISTORY)
        self.pub_list = self.node.create_publisher(DiagnosticArray, topics.CONTROLLERS.name, topics.LATCHED)
        self.publish_list()

    def serve(self, service_type: type, name: str, callback: Any) -> None:
        """A service answered between ticks only (:meth:`poll`): ``/slip/switch_controller``."""
        self.front.create_service(service_type, name, callback)

    def destroy(self) -> None:
        """Destroy the manager's two nodes (once). Until then they keep the context's DDS participant,
        and with it the latched ``/slip/controllers``, alive after the context is shut down."""
        if self._destroyed:
            return
        self._destroyed = True
        for executor, node in ((self.front_executor, self.front), (self.executor, self.node)):
            executor.shutdown(timeout_sec=0.1)
            node.destroy_node()

    # ------------------------------------------------------------------------ what is known
    def _on_announcement(self, msg: DiagnosticStatus) -> None:
        announced = LayerAnnouncement.from_status(msg)
        name = announced.name
        info = LayerNodeInfo(name, announced.role, announced.state, announced.model)
        old = self.known.get(name)
        if old is None or (old.role, old.state, old.model, old.alive) != (info.role, info.state, info.model, True):
            info.seen_on_graph = old is not None and old.seen_on_graph and old.alive
            self.known[name] = info
            self._changed = True
        self._announcements += 1
        for service in ("get_state", "change_state"):  # matched by the time a switch needs them
            self._client(name, service)

    def poll(self) -> None:
        """Between two ticks: take the switch requests that arrived (a request is applied here, by its
        callback) and, every ``REFRESH_PERIOD`` s, :meth:`refresh`."""
        if time.monotonic() - self._refreshed > REFRESH_PERIOD:
            self.refresh()
        self.front_executor.spin_once(timeout_sec=0)

    def refresh(self, force_graph_check: bool = False) -> None:
        """Take the announcements that arrived, check (every ``GRAPH_CHECK_PERIOD`` s) which known nodes
        are still on the graph, and republish ``/slip/controllers`` if anything changed."""
        self._refreshed = time.monotonic()
        for _ in range(100):
            seen = self._announcements
            self.executor.spin_once(timeout_sec=0)
            if self._announcements == seen:
                break
        now = time.monotonic()
        if force_graph_check or now - self._graph_checked > GRAPH_CHECK_PERIOD:
            self._graph_checked = now
            on_graph = {name for name, _ in self.node.get_node_names_and_namespaces()}
            for info in self.known.values():  # gone: listed once, and no longer
                info.seen_on_graph = info.seen_on_graph or info.name in on_graph
                alive = info.name in on_graph or not info.seen_on_graph
                if info.alive != alive:
                    info.alive = alive
                    self._changed = True
        if self._changed:
            self.publish_list()

    def _wait_for_announcements(self, names: Sequence[str]) -> None:
        """Spin until every one of ``names`` has announced itself, or ``ANNOUNCE_WAIT`` s pass."""
        deadline = time.monotonic() + ANNOUNCE_WAIT
        while any(n not in self.known for n in names) and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)

    def publish_list(self) -> None:
        array = DiagnosticArray()
        array.header.stamp = wire.to_time(self.sim_time_ns())
        for name in sorted(self.known):
            info = self.known[name]
            active = self.active.get(info.role) == name
            entry = ControllerEntry(name, info.role, info.state, active, info.model, info.alive)
            array.status.append(entry.to_status())
        self.pub_list.publish(array)
        self._changed = False

    # ------------------------------------------------------------------------ lifecycle calls
    def _client(self, name: str, service: str) -> object:
        key = (name, service)
        if key not in self._clients:
            srv_type = ChangeState if service == "change_state" else GetState
            self._clients[key] = self.node.create_client(srv_type, f"/{name}/{service}")
        return self._clients[key]

    def _call(self, name: str, service: str, request: object) -> object:
        client = self._client(name, service)
        if not client.wait_for_service(timeout_sec=SERVICE_TIMEOUT):  # type: ignore[attr-defined]
            raise SwitchError(f"layer node {name!r} is not running (no /{name}/{service})")
        future = client.call_async(request)  # type: ignore[attr-defined]
        if self.serving is None:
            self.executor.spin_until_future_complete(future, timeout_sec=SERVICE_TIMEOUT)
        else:
            deadline = time.monotonic() + SERVICE_TIMEOUT
            while not future.done() and time.monotonic() < deadline:
                self.serving.spin_once(timeout_sec=0.001)
                self.executor.spin_once(timeout_sec=0.001)
        if not future.done() or future.result() is None:
            raise SwitchError(f"layer node {name!r} did not answer /{name}/{service} within {SERVICE_TIMEOUT:g} s")
        return future.result()

    def lifecycle_state(self, name: str) -> int:
        return int(self._call(name, "get_state", GetState.Request()).current_state.id)  # type: ignore[attr-defined]

    def _transition(self, name: str, transition: int) -> None:
        request = ChangeState.Request()
        request.transition.id = transition
        if not self._call(name, "change_state", request).success:  # type: ignore[attr-defined]
            raise SwitchError(f"layer node {name!r} refused lifecycle transition {transition}")

    def _activate(self, name: str) -> None:
        state = self.lifecycle_state(name)
        if state == State.PRIMARY_STATE_UNCONFIGURED:
            self._transition(name, Transition.TRANSITION_CONFIGURE)
            state = State.PRIMARY_STATE_INACTIVE
        if state == State.PRIMARY_STATE_INACTIVE:
            self._transition(name, Transition.TRANSITION_ACTIVATE)
        elif state != State.PRIMARY_STATE_ACTIVE:
            raise SwitchError(f"layer node {name!r} is in lifecycle state {state}, cannot activate")

    def _deactivate(self, name: str) -> None:
        info = self.known.get(name)
        if info is not None and not info.alive:
            return  # gone: nothing to transition
        if self.lifecycle_state(name) == State.PRIMARY_STATE_ACTIVE:
            self._transition(name, Transition.TRANSITION_DEACTIVATE)

    # ------------------------------------------------------------------------------ switching
    def switch(self, activate: Sequence[str], deactivate: Sequence[str], strict: bool) -> str:
        """Apply a switch; return a one-line report. Raises :class:`SwitchError` (strict) on problems,
        with every reason; nothing is changed then."""
        self.refresh(force_graph_check=True)
        self._wait_for_announcements([*activate, *deactivate])
        new, down, up, problems = plan_switch(self.known, self.active, self.roles, self.model, activate, deactivate)
        if problems and strict:
            raise SwitchError("; ".join(problems))
        # "already active" is the manager's belief: a node restarted under the same name is not, so ask it
        confirm = [n for n in activate if n not in up and n in self.known and new.get(self.known[n].role) == n
                   and self.active.get(self.known[n].role) == n]
        done_down: list[str] = []
        done_up: list[str] = []
        try:
            for name in confirm:
                self._activate(name)
            for name in down:
                self._deactivate(name)
                done_down.append(name)
            for name in up:
                self._activate(name)
                done_up.append(name)
        except SwitchError as exc:
            if strict:
                for name in done_up:  # roll back what was done
                    self._deactivate(name)
                for name in done_down:
                    self._activate(name)
                raise
            problems.append(str(exc))
            for name in up:
                if name not in done_up:
                    new[self.known[name].role] = ""
        self.active = new
        self._changed = True
        self.publish_list()
        report = "active: " + active_text(new)
        return report + (f"; skipped: {'; '.join(problems)}" if problems else "")


@dataclass
class PendingSwitch:
    """A switch that landed before tick ``tick``; reported once that tick's command is known."""

    tick: int
    time: float  # sim time of that tick
    stride_index: int  # strides completed
    active: dict[str, str]
    source: str  # "service" or "scheduled at stride N"


@dataclass(frozen=True)
class TickPosition:
    """Where a run is, for a switch's report: the next tick, its time, the strides completed."""

    tick: int
    time: float
    stride_index: int


class SwitchHost:
    """The controller manager's front, in the node that hosts it (the simulator with ``interface: truth``,
    ``slip-controller-manager`` with ``interface: hardware``): ``/slip/switch_controller`` (taken between
    ticks, :meth:`poll`), the latched ``/slip/active_layers``, the switches scheduled at stride boundaries,
    and the ``slip_biped/switch`` report on ``/diagnostics`` with the command's jump at the switch tick.

    ``position()``: where the run is; ``diagnostic(level, message, status_name=..., **values)``: the
    host's /diagnostics; ``on_change()``: called when a switch changed the active set (the host rearms its
    watchdog); ``on_activation()``: called when a request activated a node (the host may republish a
    waiting tick); ``sim_time_ns()``: the stamp of ``/slip/controllers`` (default: the position's time)."""

    def __init__(self, node: Node, roles: Sequence[str], model: str, position: Callable[[], TickPosition],
                 diagnostic: Callable[..., None], command_fields: Sequence[str], command_unit: str,
                 time_unit: str = " s", schedule: Sequence[ScheduledSwitch] = (),
                 on_change: Callable[[], None] = lambda: None,
                 on_activation: Callable[[], None] = lambda: None,
                 sim_time_ns: Callable[[], int] | None = None) -> None:
        self.node = node
        self.position = position
        self.diagnostic = diagnostic
        self.command_fields = tuple(command_fields)
        self.command_unit = command_unit
        self.time_unit = time_unit
        self.schedule = sorted(schedule, key=lambda s: s.stride)
        self.on_change = on_change
        self.on_activation = on_activation
        self.switcher = LayerSwitcher(node, roles, model, sim_time_ns or (lambda: round(self.position().time * 1e9)))
        self.switcher.serve(SetParameters, topics.SWITCH_CONTROLLER, self._on_switch)
        self.pub_active = node.create_publisher(DiagnosticStatus, topics.ACTIVE_LAYERS.name, topics.LATCHED)
        self.pending: PendingSwitch | None = None
        self.last: PendingSwitch | None = None
        self.tick_changes: deque[float] = deque(maxlen=TICK_CHANGE_HISTORY)

    @property
    def active(self) -> dict[str, str]:
        return self.switcher.active

    def poll(self) -> None:
        self.switcher.poll()

    def poll_while_waiting(self, watchdog_timeout: float) -> tuple[float, Callable[[], None]]:
        """What a lockstep wait for a tick's answer does meanwhile (``wait_until``'s ``every``): take the
        switch requests (a respawned layer) every ``SWITCH_POLL_WHILE_WAITING`` s, or the watchdog's
        timeout if longer."""
        return max(watchdog_timeout, SWITCH_POLL_WHILE_WAITING), self.switcher.poll

    def destroy(self) -> None:
        self.switcher.destroy()

    def publish_active_layers(self) -> None:
        last = self.last
        point = None if last is None else SwitchPoint(last.tick, last.time, last.stride_index)
        self.pub_active.publish(ActiveLayers(dict(self.switcher.active), point).to_status(
            self.node.get_name(), active_text(self.switcher.active)))

    def switch(self, activate: Sequence[str], deactivate: Sequence[str], strict: bool, source: str) -> str:
        """Apply a switch before the next tick (raises :class:`SwitchError`); it is reported on
        ``/diagnostics`` with the command's jump once that tick's command is known (when it changed anything)."""
        before = dict(self.switcher.active)
        report = self.switcher.switch(activate, deactivate, strict)
        if self.switcher.active == before:
            return report
        self.on_change()
        at = self.position()
        self.pending = PendingSwitch(at.tick, at.time, at.stride_index, dict(self.switcher.active), source)
        self.last = self.pending
        self.publish_active_layers()
        self.node.get_logger().info(f"switch ({source}) before tick {at.tick} (t={at.time:.4f}{self.time_unit}, "
                                    f"stride {at.stride_index}): {report}")
        return report

    def _on_switch(self, request: SetParameters.Request, response: SetParameters.Response) -> SetParameters.Response:
        try:
            activate, deactivate, strict = parse_switch_request(request.parameters)
            report = self.switch(activate, deactivate, strict, "service")
            response.results = [SetParametersResult(successful=True, reason=report)]
            if activate:
                self.on_activation()
        except SwitchError as exc:
            response.results = [SetParametersResult(successful=False, reason=str(exc))]
        return response

    def scheduled_switches(self, stride_index: int) -> None:
        """Make the scheduled switches that are due (at the section ending their stride)."""
        while self.schedule and stride_index >= self.schedule[0].stride:
            entry = self.schedule.pop(0)
            try:
                self.switch(entry.activate, entry.deactivate, True, f"scheduled at stride {entry.stride}")
            except SwitchError as exc:
                self.node.get_logger().error(f"scheduled switch at stride {entry.stride} refused: {exc}")
                self.diagnostic(DiagnosticStatus.ERROR, f"scheduled switch at stride {entry.stride} refused: {exc}",
                                status_name=topics.SWITCH_STATUS)

    def commanded(self, command: Sequence[float], last: Sequence[float]) -> None:
        """A tick's command is known (``last``: the one before): the pending switch's report, or one more
        change per tick for the reports' typical change."""
        if self.pending is not None:
            self._report(self.pending, command, last)
            self.pending = None
        else:
            self.tick_changes.append(max(abs(float(c) - float(p)) for c, p in zip(command, last, strict=True)))

    def _report(self, switch: PendingSwitch, command: Sequence[float], last: Sequence[float]) -> None:
        """``slip_biped/switch`` on /diagnostics: the new active set and the command's jump at the switch tick
        (this tick's command minus the last one), beside the median change per tick before it."""
        jump = [float(c) - float(p) for c, p in zip(command, last, strict=True)]
        typical = statistics.median(self.tick_changes) if self.tick_changes else math.nan
        report = SwitchReport(switch.tick, switch.time, switch.stride_index, switch.source, dict(switch.active),
                              dict(zip(self.command_fields, jump, strict=True)), typical, self.command_unit)
        self.diagnostic(DiagnosticStatus.OK, f"switch at tick {switch.tick}: {report.summary()}",
                        status_name=topics.SWITCH_STATUS, **report.values())
