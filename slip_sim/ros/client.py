"""Small synchronous helpers for calling the simulator's services from a client node."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue, SetParametersResult
from rcl_interfaces.srv import SetParameters
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node
from std_srvs.srv import SetBool, Trigger

from slip_control.runtime.switching import BEST_EFFORT, STRICT
from slip_msgs_py import topics


class ServiceError(RuntimeError):
    pass


def _executor(node: Node) -> Executor:
    """The node's own executor if it has one (adding it to another would take it away from that one),
    else one of the node's context (works for a node of any context)."""
    return node.executor or SingleThreadedExecutor(context=node.context)


def call(node: Node, srv_type: type, name: str, request: object, timeout: float = 10.0,
         resend_every: float | None = None) -> object:
    """``request`` to the service ``name``, its answer within ``timeout`` s. ``resend_every`` (s; for an
    idempotent request only): send it again on the same client that often while no answer has come (a
    service can be discovered before its response reader is matched with this client, and on a loaded
    machine that first answer can be lost)."""
    client = node.create_client(srv_type, name)
    try:
        if not client.wait_for_service(timeout_sec=timeout):
            raise ServiceError(f"service {name} is not available")
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            future = client.call_async(request)
            wait = left if resend_every is None else min(resend_every, left)
            rclpy.spin_until_future_complete(node, future, executor=_executor(node), timeout_sec=wait)
            if future.done() and future.result() is not None:
                return future.result()
            client.remove_pending_request(future)  # a late answer to it is not waited for
            if resend_every is None:
                break
        raise ServiceError(f"service {name} did not answer within {timeout} s")
    finally:
        node.destroy_client(client)


def string_array(name: str, values: Sequence[str]) -> Parameter:
    return Parameter(name=name, value=ParameterValue(
        type=ParameterType.PARAMETER_STRING_ARRAY, string_array_value=list(values)))


def double(name: str, value: float) -> Parameter:
    return Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(value)))


def integer(name: str, value: int) -> Parameter:
    return Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=int(value)))


def switch(node: Node, activate: Sequence[str] = (), deactivate: Sequence[str] = (),
           strict: bool = True, timeout: float = 10.0) -> SetParametersResult:
    request = SetParameters.Request()
    request.parameters = [
        string_array("activate_controllers", activate),
        string_array("deactivate_controllers", deactivate),
        integer("strictness", STRICT if strict else BEST_EFFORT),
    ]
    response = call(node, SetParameters, topics.SWITCH_CONTROLLER, request, timeout)
    return response.results[0]  # type: ignore[attr-defined]


def controllers(node: Node, timeout: float = 10.0) -> list[DiagnosticStatus]:
    """The simulator's list of layer nodes (the latched ``/slip/controllers``; one status per node)."""
    received: list[DiagnosticArray] = []
    subscription = node.create_subscription(DiagnosticArray, topics.CONTROLLERS.name, received.append, topics.LATCHED)
    executor = _executor(node)
    deadline = time.monotonic() + timeout
    try:
        while not received and time.monotonic() < deadline:
            rclpy.spin_once(node, executor=executor, timeout_sec=0.05)
    finally:
        node.destroy_subscription(subscription)
    if not received:
        raise ServiceError(f"no {topics.CONTROLLERS.name} within {timeout:g} s")
    return list(received[-1].status)


class ControllerList:
    """The simulator's latest ``/slip/controllers`` list, from one subscription held open (a new
    latched subscription per question has to be matched anew each time: on a loaded machine that can
    take longer than any short wait, every time). Spin ``node`` for it to fill."""

    def __init__(self, node: Node) -> None:
        self.node = node
        self.latest: list[DiagnosticStatus] | None = None
        self.subscription = node.create_subscription(
            DiagnosticArray, topics.CONTROLLERS.name, self._on_list, topics.LATCHED)

    def _on_list(self, msg: DiagnosticArray) -> None:
        self.latest = list(msg.status)

    def unlisted(self, names: Sequence[str]) -> list[str]:
        """Those of the layer nodes ``names`` not on the list yet (all of them while there is none):
        a node just started is switchable once it is listed."""
        listed = {status.name for status in self.latest or ()}
        return [name for name in names if name not in listed]

    def wait_listed(self, names: Sequence[str], timeout: float, check: Callable[[], None] = lambda: None) -> list[str]:
        """Spin until every one of ``names`` is listed or ``timeout`` s pass (calling ``check`` between
        spins, e.g. to notice a child that died); the ones still missing."""
        executor = _executor(self.node)
        deadline = time.monotonic() + timeout
        while (missing := self.unlisted(names)) and time.monotonic() < deadline:
            check()
            rclpy.spin_once(self.node, executor=executor, timeout_sec=0.05)
        return missing

    def close(self) -> None:
        self.node.destroy_subscription(self.subscription)


def reset(node: Node) -> None:
    call(node, Trigger, topics.RESET, Trigger.Request())


def pause(node: Node, paused: bool, timeout: float = 10.0) -> str:
    """Pause or resume the simulator; its answer ("paused at t=..."), within ``timeout`` s (the request is
    resent every ``PAUSE_RETRY`` s: pausing is idempotent)."""
    answer = call(node, SetBool, topics.PAUSE, SetBool.Request(data=paused), timeout, resend_every=PAUSE_RETRY)
    return str(answer.message)  # type: ignore[attr-defined]


#: s between the requests of :func:`pause`
PAUSE_RETRY = 5.0


def pause_quietly(node: Node) -> None:
    """Pause the simulator if it still answers (on the way out after Ctrl-C; never raises)."""
    try:
        call(node, SetBool, topics.PAUSE, SetBool.Request(data=True), timeout=2.0)
    except Exception:  # the simulator may be gone already; the children are stopped either way
        pass


def perturb(node: Node, d_speed: float = 0.0, d_trunk_angle_deg: float = 0.0, d_trunk_rate_deg_s: float = 0.0,
            d_ground: float = 0.0, at_stride: int | None = None) -> SetParametersResult:
    """``/slip/perturb``: at the next section, or at the section ending stride ``at_stride`` (the
    simulator's count since its start or last reset)."""
    request = SetParameters.Request()
    request.parameters = [double("d_speed", d_speed), double("d_trunk_angle_deg", d_trunk_angle_deg),
                          double("d_trunk_rate_deg_s", d_trunk_rate_deg_s), double("d_ground", d_ground)]
    if at_stride is not None:
        request.parameters.append(integer("at_stride", at_stride))
    return call(node, SetParameters, topics.PERTURB, request).results[0]  # type: ignore[attr-defined]
