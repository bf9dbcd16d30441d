"""Runtime layer switching, after ros2_control's ``switch_controller``.

The request is an ``rcl_interfaces/srv/SetParameters`` call on ``/slip/switch_controller`` (common
interfaces only) with the parameters

* ``activate_controllers`` (string array): layer nodes to activate,
* ``deactivate_controllers`` (string array): layer nodes to deactivate,
* ``strictness`` (integer): 1 = BEST_EFFORT (skip what cannot be done), 2 = STRICT (all or nothing).

Each layer node has a role (``real_time``, ``event``, ``stride``; at most one active per role) given
by the simulator's ``layers`` parameter (``"role:node_name"``). The simulator applies a switch inside
its service callback, which runs between two control ticks, so the switch is atomic at one tick
boundary: the lifecycle transitions of the nodes (configure if needed, activate / deactivate) are
made, then the simulator's active set changes, then the next tick's state is published. A newly
activated real-time layer is already subscribed (nodes subscribe at configure), so it answers that
very state: the first command after a switch is the new law's command at the current state (bumpless
in the sense that there is never a stale or zero command; a law with different gains may still
command a different torque).
"""

from __future__ import annotations

from collections.abc import Sequence

import rclpy
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.msg import Parameter, ParameterType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

ROLES = ("real_time", "event", "stride")
#: the node name of each role in a standard bring-up (tests, bench, slip-bringup, the simulator default)
DEFAULT_LAYER_NODES = {"real_time": "slip_real_time", "event": "slip_event_layer", "stride": "slip_stride_layer"}


def layer_specs(nodes: dict[str, str] | None = None) -> list[str]:
    """The simulator's ``layers`` parameter (``"role:node_name"``) for ``nodes`` (default: the standard set)."""
    return [f"{role}:{name}" for role, name in (nodes or DEFAULT_LAYER_NODES).items()]
BEST_EFFORT, STRICT = 1, 2
SERVICE_TIMEOUT = 3.0


class SwitchError(RuntimeError):
    """A switch request that cannot be applied (the message says why)."""


def parse_switch_request(parameters: Sequence[Parameter]) -> tuple[list[str], list[str], bool]:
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
    """The simulator's controller manager: which layer node is active in each role."""

    def __init__(self, owner: Node, layer_specs: Sequence[str]) -> None:
        self.roles: dict[str, str] = {}
        for spec in layer_specs:
            role, sep, name = spec.partition(":")
            if not sep or role not in ROLES or not name:
                raise SwitchError(f"layers entry {spec!r}: expected ROLE:NODE_NAME with ROLE in {ROLES}")
            self.roles[name] = role
        self.active: dict[str, str] = dict.fromkeys(ROLES, "")
        self.node = rclpy.create_node(f"{owner.get_name()}_switcher", context=owner.context)
        self.executor = SingleThreadedExecutor(context=owner.context)
        self.executor.add_node(self.node)
        self._clients: dict[tuple[str, str], object] = {}

    def destroy(self) -> None:
        self.executor.shutdown(timeout_sec=0.1)
        self.node.destroy_node()

    def _call(self, name: str, service: str, request: object) -> object:
        key = (name, service)
        if key not in self._clients:
            srv_type = ChangeState if service == "change_state" else GetState
            self._clients[key] = self.node.create_client(srv_type, f"/{name}/{service}")
        client = self._clients[key]
        if not client.wait_for_service(timeout_sec=SERVICE_TIMEOUT):  # type: ignore[attr-defined]
            raise SwitchError(f"layer node {name!r} is not running (no /{name}/{service})")
        future = client.call_async(request)  # type: ignore[attr-defined]
        self.executor.spin_until_future_complete(future, timeout_sec=SERVICE_TIMEOUT)
        if not future.done() or future.result() is None:
            raise SwitchError(f"layer node {name!r} did not answer /{name}/{service}")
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
        if self.lifecycle_state(name) == State.PRIMARY_STATE_ACTIVE:
            self._transition(name, Transition.TRANSITION_DEACTIVATE)

    def switch(self, activate: Sequence[str], deactivate: Sequence[str], strict: bool) -> str:
        """Apply a switch; return a one-line report. Raises :class:`SwitchError` (strict) on problems."""
        skipped: list[str] = []
        unknown = [n for n in [*activate, *deactivate] if n not in self.roles]
        if unknown and strict:
            raise SwitchError(f"unknown layer node(s) {unknown}; known: {sorted(self.roles)}")
        skipped += unknown
        activate = [n for n in activate if n in self.roles]
        deactivate = [n for n in deactivate if n in self.roles]
        new = dict(self.active)
        for name in deactivate:
            if new[self.roles[name]] == name:
                new[self.roles[name]] = ""
            elif strict:
                raise SwitchError(f"{name!r} is not active")
        for name in activate:
            role = self.roles[name]
            if new[role] and new[role] != name:
                if strict:
                    raise SwitchError(f"{new[role]!r} is active as {role}; deactivate it in the same request")
                deactivate = [*deactivate, new[role]]
            new[role] = name
        roles_taken = [self.roles[n] for n in activate]
        if len(roles_taken) != len(set(roles_taken)):
            raise SwitchError("two layer nodes of the same role cannot be active together")
        done_down: list[str] = []
        done_up: list[str] = []
        try:
            for name in deactivate:
                self._deactivate(name)
                done_down.append(name)
            for name in activate:
                self._activate(name)
                done_up.append(name)
        except SwitchError as exc:
            if strict:
                for name in done_up:  # roll back what was done
                    self._deactivate(name)
                for name in done_down:
                    self._activate(name)
                raise
            skipped.append(str(exc))
            for name in activate:
                if name not in done_up:
                    new[self.roles[name]] = self.active[self.roles[name]]
        self.active = new
        report = "active: " + ", ".join(f"{r}={new[r] or '-'}" for r in ROLES)
        return report + (f"; skipped: {skipped}" if skipped else "")
