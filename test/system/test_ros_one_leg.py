"""The one-leg models through ROS: a simulator and a real-time layer in their own processes, lockstep equal to
the offline run, the watchdog, the safe policy and reset."""

from __future__ import annotations

import itertools
import math
import os
import signal
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_srvs.srv import SetBool, Trigger  # noqa: E402

from slip_msgs_py import one_leg_wire as wire  # noqa: E402
from slip_msgs_py import topics  # noqa: E402
from slip_msgs_py.status_wire import FALL_STATUS  # noqa: E402
from slip_sim.closed_loop.offline import run_slip  # noqa: E402
from slip_sim.closed_loop.registry import safe_law  # noqa: E402
from slip_sim.ros import client as ros_client  # noqa: E402
from slip_sim.ros.launch import ProcessGroup, child_environment, node_command  # noqa: E402
from slip_sim.runtime.one_leg_plant import OneLegPlant  # noqa: E402
from slip_sim.shared.node_main import drain  # noqa: E402

from support import ACTUATED, CONFIG, TRUNK_D, RosTestClient, domain, joint_state, one_leg_setup  # noqa: E402

D = math.radians


# ----------------------------------------------------------------------------------- ROS system
def _domain(k: int) -> int:
    """Own domain per system test (slots 106-108 of this process's band)."""
    return domain(106 + k)


class Client(RosTestClient):
    """The test client in a domain of its own (each test here starts its own system), recording states,
    events and safety events besides the /diagnostics statuses."""

    def __init__(self, group: ProcessGroup, domain: int) -> None:
        super().__init__(group, "slip_test_client", timeout=120.0, domain=domain)
        self.events: dict[str, list[JointState]] = {kind: [] for kind in topics.EVENT_TOPICS}
        self.states: list[JointState] = []
        self.safety: list[JointState] = []
        self.node.create_subscription(JointState, topics.SAFETY.name, self.safety.append, topics.RELIABLE)
        for kind, topic in topics.EVENT_TOPICS.items():
            self.node.create_subscription(JointState, topic.name, self.events[kind].append, topics.RELIABLE)
        self.node.create_subscription(JointState, topics.JOINT_STATES.name, self.states.append, topics.RELIABLE)
        self.command_pub = self.node.create_publisher(JointState, topics.HIP_TORQUE_CMD.name, topics.RELIABLE)

    def call(self, srv_type: type, name: str, request: Any, timeout: float = 30.0, attempts: int = 1) -> Any:
        """Call ``name`` (:func:`slip_sim.ros.client.call` on this client's executor); an idempotent request
        may be sent up to ``attempts`` times, each given ``timeout / attempts``: a response sent before the
        server has matched a new client's reply reader is lost (DDS discovery), and only a new request gets
        another one."""
        return ros_client.call(self.node, srv_type, name, request, timeout,
                               resend_every=timeout / attempts if attempts > 1 else None)

    def switch(self, activate: list[str]) -> Any:
        request = SetParameters.Request()
        request.parameters = [ros_client.string_array("activate_controllers", activate),
                              ros_client.string_array("deactivate_controllers", [])]
        return self.call(SetParameters, topics.SWITCH_CONTROLLER, request).results[0]

    def perturb(self, d_speed: float, d_trunk_deg: float = 0.0, d_rate_deg: float = 0.0,
                at_stride: float | None = None) -> Any:
        request = SetParameters.Request()
        request.parameters = [ros_client.double("d_speed", d_speed),
                              ros_client.double("d_trunk_angle_deg", d_trunk_deg),
                              ros_client.double("d_trunk_rate_deg_s", d_rate_deg)]
        if isinstance(at_stride, int):
            request.parameters.append(ros_client.integer("at_stride", at_stride))
        elif at_stride is not None:  # a wrong type, to be refused
            request.parameters.append(ros_client.double("at_stride", at_stride))
        return self.call(SetParameters, topics.PERTURB, request).results[0]

    def pause(self, paused: bool) -> None:
        assert self.call(SetBool, topics.PAUSE, SetBool.Request(data=paused), attempts=3).success

    def drain(self, quiet: float = 0.5, limit: float = 20.0) -> None:
        """Take messages until none has come for ``quiet`` s (a loaded machine delivers late), at most ``limit``."""
        drain(lambda: self.spin_once(0.02), lambda: len(self.states) + sum(len(v) for v in self.events.values()),
              quiet, limit, self.context.ok)

    def run(self, ready: Callable[[], bool]) -> None:
        self.pause(False)
        self.spin_until(lambda: ready() or bool(self.events["fall"]))
        self.pause(True)
        self.drain()

    def run_strides(self, n: int) -> None:
        target = len(self.events["stride"]) + n
        self.run(lambda: len(self.events["stride"]) >= target)


@contextmanager
def slip_system(name: str, tmp_path: Path, domain: int, real_time: bool = True,
                watchdog: float = 0.5) -> Iterator[tuple[Client, ProcessGroup]]:
    """The simulator (``slip-sim``: it dispatches on the model) and, optionally, the one-leg real-time
    layer (activated through ``/slip/switch_controller``), each its own process, on ``domain``."""
    config = str(CONFIG / name)
    env = child_environment(domain, str(tmp_path / "ros"))
    with ProcessGroup(env, tmp_path) as group:
        group.start("simulator", node_command("slip_sim.nodes.simulator", parameters={
            "config": config, "watchdog_timeout": watchdog}))
        if real_time:
            group.start("real_time", node_command("slip_control.nodes.one_leg_real_time", name="slip_real_time",
                                                  parameters={"config": config}))
        client = Client(group, domain)
        try:
            client.call(SetBool, topics.PAUSE, SetBool.Request(data=True), timeout=60.0, attempts=6)
            if real_time:
                result = client.switch(["slip_real_time"])
                assert result.successful, result.reason + group.tail("real_time")
            yield client, group
        finally:
            client.close()


def _t(msg: JointState) -> float:
    return wire.stamp_ns(msg.header.stamp) * 1e-9


def _assert_same_events(client: Client, offline: Any, sim: Any) -> None:
    """Every offline event (time, state; strides: section and fields) is in the ROS run, to 1e-9."""
    ros = {kind: [m for m in msgs if _t(m) > 0.0] for kind, msgs in client.events.items()}
    for kind in ("touchdown", "liftoff", "stride", "fall"):
        expected = [e for e in offline.events if e.kind == kind]
        assert len(ros[kind]) >= len(expected), (kind, len(ros[kind]), len(expected))
        for msg, event in zip(ros[kind], expected, strict=False):
            assert _t(msg) == pytest.approx(event.time, abs=1e-9)
            np.testing.assert_allclose(wire.state_from(msg), event.state, rtol=0, atol=1e-9)
            fields = wire.event_fields(msg)
            assert fields["stride_index"] == event.stride_index
            if kind == "stride":
                section = sim.section_of(np.array(wire.state_from(msg)))
                np.testing.assert_allclose(section, event.section, rtol=0, atol=1e-9)
                for key in ("stride_time", "stride_length", "mean_speed", "hip_work"):
                    assert fields[key] == pytest.approx(getattr(event, key), abs=1e-9), key
                perturbation = [fields[k] for k in wire.PERTURBATION_FIELDS]
                np.testing.assert_allclose(perturbation, event.perturbation, rtol=0, atol=1e-12)


@pytest.mark.ros
def test_ros_trunk_slip_lockstep_equals_offline_then_watchdog(tmp_path: Path) -> None:
    """trunk_slip_case_d.yaml, 1 ms: 3 strides (a perturbation at the section ending stride 2) equal the
    offline tick-by-tick run to 1e-9; then the real-time layer is killed: the watchdog trips and the
    safe policy (zero torque, beta_r) holds."""
    with slip_system(TRUNK_D, tmp_path, _domain(0)) as (client, group):
        rejected = client.call(SetParameters, "/slip_real_time/set_parameters", SetParameters.Request(parameters=[
            Parameter(name="kp", value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=1e9))]))
        assert not rejected.results[0].successful and "kp" in rejected.results[0].reason
        client.run_strides(2)
        assert client.perturb(-0.1, 1.0, 5.0).successful
        client.run_strides(1)
        _, sim, section, law = one_leg_setup(TRUNK_D)
        offline = run_slip(sim, law, section, 1e-3, 3, {2: (-0.1, D(1.0), D(5.0))})
        _assert_same_events(client, offline, sim)
        assert client.events["touchdown"][0].header.stamp.sec == 0 and _t(client.events["touchdown"][0]) == 0.0
        assert not [s for s in client.statuses if "trips" in s]  # no watchdog report

        real_time = next(p for p in group.processes if p.name == "real_time")
        os.kill(real_time.process.pid, signal.SIGKILL)
        real_time.process.wait(timeout=10)
        start = len(client.states)
        client.run(lambda: len(client.states) >= start + 5)
        trips = [s for s in client.statuses if "trips" in s]  # the watchdog's reports
        assert len(trips) >= 4
        hip = wire.TRUNK_STATE_NAMES.index("hip")
        for msg in client.states[start + 1:]:
            assert msg.effort[hip] == 0.0
        assert not client.events["fall"]
        fields = [wire.event_fields(msg) for msg in client.safety]  # the takeover, once, by the watchdog
        assert [(f["safe_policy"], f["cause"]) for f in fields] == [(1.0, 2.0)], fields


@pytest.mark.ros
def test_ros_actuated_slip_lockstep_equals_offline(tmp_path: Path) -> None:
    """actuated_slip.yaml, period 1e-3 (dimensionless time): 3 strides with speed perturbations scheduled
    before the run for the sections ending strides 1 and 2 (``at_stride``: exact however late the
    simulator takes the request, as slip-bringup schedules them) equal the offline run to 1e-9; a trunk
    perturbation, a second one for the same stride, one for a stride that has ended and a non-integer
    stride are refused."""
    with slip_system(ACTUATED, tmp_path, _domain(1)) as (client, _):
        refused = client.perturb(0.0, 1.0)
        assert not refused.successful and "no trunk" in refused.reason
        assert client.perturb(0.005, at_stride=1).successful
        assert client.perturb(-0.003, at_stride=2).successful
        twice = client.perturb(0.001, at_stride=2)
        assert not twice.successful and "already scheduled" in twice.reason
        not_integer = client.perturb(0.001, at_stride=3.0)
        assert not not_integer.successful and "integer" in not_integer.reason
        client.run_strides(3)
        ended = client.perturb(0.001, at_stride=1)
        assert not ended.successful and "has ended" in ended.reason
        _, sim, section, law = one_leg_setup(ACTUATED)
        offline = run_slip(sim, law, section, 1e-3, 3, {1: (0.005, 0.0, 0.0), 2: (-0.003, 0.0, 0.0)})
        _assert_same_events(client, offline, sim)


@pytest.mark.ros
def test_ros_without_real_time_layer_safe_policy_equals_offline_and_reset(tmp_path: Path) -> None:
    """No real-time layer: every tick runs the safe policy at once (no watchdog wait); the run until the
    fall equals the offline run with the safe law to 1e-9. A bad command is rejected on /diagnostics.
    Reset restores the configured section state."""
    with slip_system(TRUNK_D, tmp_path, _domain(2), real_time=False) as (client, _):
        client.command_pub.publish(joint_state(["hip", "landing_angle"], [0.0, math.nan], [1.0, 0.0]))
        client.run(lambda: False)
        config, sim, section, _ = one_leg_setup(TRUNK_D)
        offline = run_slip(sim, safe_law(config.model, config.physical, config.control), section, 1e-3, 50)
        assert offline.fallen and client.events["fall"]
        _assert_same_events(client, offline, sim)
        hip = wire.TRUNK_STATE_NAMES.index("hip")
        assert all(msg.effort[hip] == 0.0 for msg in client.states)
        statuses = client.statuses  # told apart by their names and keys, not by their text
        assert any("rejected" in s for s in statuses), statuses  # the rejected command
        assert any(s["name"] == FALL_STATUS for s in statuses), statuses
        assert not any("trips" in s for s in statuses), statuses  # no watchdog trip
        takeover = [(_t(m), wire.event_fields(m)["cause"]) for m in client.safety]
        assert takeover == [(0.0, 1.0)]  # from the first tick, for want of a real-time layer
        fell_at = _t(client.events["fall"][-1])
        assert client.call(Trigger, topics.RESET, Trigger.Request()).success
        start = len(client.states)
        client.run(lambda: any(_t(m) == 0.0 for m in client.states[start:]))
        # on a loaded machine states of the run before the reset can still be arriving: only those
        backlog = list(itertools.takewhile(lambda m: _t(m) != 0.0, client.states[start:]))
        assert all(0.0 < _t(m) <= fell_at + 2e-3 for m in backlog), [_t(m) for m in backlog]  # up to its last tick
        first = client.states[start + len(backlog)]
        assert _t(first) == 0.0
        expected = OneLegPlant(sim, section, 1e-3).state
        np.testing.assert_array_equal(wire.state_from(first), expected)
