"""The ROS 2 runtime with real processes talking over DDS on this machine (own domain id).

One system (simulator + real-time, event-to-event and stride-to-stride layer nodes, each its own OS
process) serves the tests of this module in order: lockstep vs offline exactness, a second real-time
node started later and swapped in and out while the biped runs (exact against the offline run with the
same law changes), switching the event layer off and on, parameter validation, and finally
deactivating the real-time layer (safe policy, fall) and resetting.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from slip_control.runtime.switching import DEFAULT_LAYER_NODES, ROLES  # noqa: E402
from slip_msgs_py import biped_wire as wire  # noqa: E402
from slip_msgs_py import topics  # noqa: E402
from slip_sim.closed_loop import registry  # noqa: E402
from slip_sim.closed_loop.offline import LawChange, run_layered  # noqa: E402
from slip_sim.ros import client as ros_client  # noqa: E402
from slip_sim.ros.launch import NODE_MODULES, ProcessGroup, child_environment, node_command  # noqa: E402

from support import CONFIG, RosTestClient, activated_system, build, domain  # noqa: E402

pytestmark = pytest.mark.ros

CONFIG_FILE = CONFIG / "biped_speed_regulator.yaml"
LAYERS = {role: DEFAULT_LAYER_NODES[role] for role in ROLES}  # the truth interface: no estimator


class Harness(RosTestClient):
    """The test client: every event and state message, switch reports and late-command reports."""

    def __init__(self, group: ProcessGroup) -> None:
        super().__init__(group, "slip_test_client")
        self.messages: dict[str, list[JointState]] = {"touchdown": [], "liftoff": [], "stride": [], "fall": []}
        self.states: list[JointState] = []
        self.switches: list[dict[str, str]] = []  # the values of every slip_biped/switch report
        self.late: list[dict[str, str]] = []  # the simulator's late-command reports
        for kind, topic in topics.EVENT_TOPICS.items():
            self.node.create_subscription(JointState, topic.name, self.messages[kind].append, topics.RELIABLE)
        self.node.create_subscription(JointState, topics.JOINT_STATES.name, self.states.append, topics.RELIABLE)

    def on_status(self, status: Any) -> None:
        values = {kv.key: kv.value for kv in status.values}
        if status.name == topics.SWITCH_STATUS:
            self.switches.append(values)
        if "late_commands" in values:  # a late-command report (its keys, not its text)
            self.late.append(values)

    def run_strides(self, n: int) -> None:
        target = len(self.messages["stride"]) + n
        ros_client.pause(self.node, False)
        self.spin_until(lambda: len(self.messages["stride"]) >= target or bool(self.messages["fall"]))
        ros_client.pause(self.node, True)
        self.drain()

    def paused_at(self) -> float:
        """Sim time where the paused simulator stands: the last published state started the tick that
        ran before the pause took effect, so its events (stamped later than that state) came before."""
        return wire.stamp_ns(self.states[-1].header.stamp) * 1e-9 + 1e-3


@pytest.fixture(scope="module")
def system(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Harness]:
    with activated_system(tmp_path_factory, CONFIG_FILE, {"watchdog_timeout": 0.5}, list(LAYERS.values()),
                          Harness) as harness:
        yield harness


def _stall(pid: int, times: int, duration: float) -> None:
    """Stop a process (SIGSTOP) for ``duration`` s, ``times`` times, 0.2 s apart: a layer that stalls."""
    for _ in range(times):
        time.sleep(0.2)
        os.kill(pid, signal.SIGSTOP)
        time.sleep(duration)
        os.kill(pid, signal.SIGCONT)


def test_lockstep_run_equals_offline_sampled_run(system: Harness) -> None:
    """Same section states as the offline engine in sampled mode (1 ms), to 1e-9, although the real-time
    layer's process is stopped for 0.8 s (beyond the 0.5 s watchdog) three times during the run: a late
    command is waited for and reported, never replaced by the safe policy."""
    real_time = next(p for p in system.group.processes if p.name == "real_time")
    staller = threading.Thread(target=_stall, args=(real_time.process.pid, 3, 0.8), daemon=True)
    staller.start()
    system.run_strides(4)
    staller.join()
    assert system.late and float(system.late[-1]["longest_wait_s"]) > 0.5, system.late
    ros = [(wire.stamp_ns(m.header.stamp) * 1e-9, wire.state_from(m), wire.event_fields(m))
           for m in system.messages["stride"][:4]]
    config, sim = build(CONFIG_FILE.name)
    offline = run_layered(sim, config.control.controller(), registry.to_internal(sim, config.guess), 1e-3, 4)
    assert len(offline.strides) == 4
    for (t, state, fields), event in zip(ros, offline.strides, strict=True):
        assert t == pytest.approx(event.time, abs=1e-9)
        np.testing.assert_allclose(state, event.state, rtol=0, atol=1e-9)
        assert fields["mean_speed"] == pytest.approx(event.mean_speed, abs=1e-9)
    # the speed regulator is at work: the desired speed moved off v_cmd by k_i * integral
    _, refs = wire.observation_from(system.states[-1])
    assert refs.desired_speed == pytest.approx(3.70 + 0.15 * -4.017, abs=0.01)


STIFF = "slip_real_time_stiff"


def _controllers(system: Harness) -> dict[str, dict[str, str]]:
    return {s.name: {kv.key: kv.value for kv in s.values} for s in ros_client.controllers(system.node)}


def _wait_for_controller(system: Harness, name: str, key: str, value: str, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while _controllers(system).get(name, {}).get(key) != value:
        assert time.monotonic() < deadline, (name, key, value, _controllers(system))
        system.drain(0.2)


def test_a_real_time_node_started_later_is_swapped_in_and_out_while_running(system: Harness) -> None:
    """A third party starts a second real-time node (30 % stiffer legs, 20-tick ramp) into the running
    system, swaps it in and back out while the biped runs; the run equals the offline run with the same
    law changes at the reported ticks (to 1e-9), the reported jumps are the offline ones, nobody falls."""
    strides_before = len(system.messages["stride"])
    # the exactness test ran first: 4 strides from the initial state, and on a loaded machine a stride or two
    # more before its pause took effect (the offline comparison below starts from the initial state)
    assert strides_before >= 4
    stiff = system.group.start(STIFF, node_command(
        NODE_MODULES["real_time"], name=STIFF, parameters={"config": str(CONFIG_FILE)},
        params_file=str(CONFIG / "ros" / "real_time_stiff.params.yaml")))
    _wait_for_controller(system, STIFF, "state", "unconfigured")
    listed = _controllers(system)
    assert listed[STIFF]["role"] == "real_time" and listed[STIFF]["active"] == "false"
    assert listed["slip_real_time"]["active"] == "true"
    refused = ros_client.switch(system.node, activate=[STIFF])  # strict: its role is taken
    assert not refused.successful and "slip_real_time" in refused.reason and "same request" in refused.reason
    skipped = ros_client.switch(system.node, activate=[STIFF], strict=False)
    assert skipped.successful and "skipped" in skipped.reason and "real_time=slip_real_time," in skipped.reason

    reports = len(system.switches)
    ros_client.pause(system.node, False)  # the swaps land while the biped runs
    system.spin_until(lambda: len(system.messages["stride"]) >= strides_before + 1)
    swap_in = ros_client.switch(system.node, activate=[STIFF], deactivate=["slip_real_time"])
    system.spin_until(lambda: len(system.messages["stride"]) >= strides_before + 3)
    swap_out = ros_client.switch(system.node, activate=["slip_real_time"], deactivate=[STIFF])
    system.spin_until(lambda: len(system.messages["stride"]) >= strides_before + 5)
    ros_client.pause(system.node, True)
    system.drain()
    assert swap_in.successful and swap_out.successful, (swap_in.reason, swap_out.reason)
    assert not system.messages["fall"]
    swaps = system.switches[reports:]
    assert [s["active_real_time"] for s in swaps] == [STIFF, "slip_real_time"]

    config, sim = build(CONFIG_FILE.name)
    published = config.control.controller().real_time
    stiffer = dataclasses.replace(published, leg_kp=364.0, leg_kd=39.0)
    tick_in, tick_out = (int(s["tick"]) for s in swaps)
    commands: list[tuple[float, ...]] = []
    offline = run_layered(sim, config.control.controller(), registry.to_internal(sim, config.guess), 1e-3,
                          len(system.messages["stride"]), record=commands,
                          law_changes={tick_in: LawChange(stiffer, 20), tick_out: LawChange(published, 0)})
    for message, event in zip(system.messages["stride"], offline.strides, strict=True):
        assert wire.stamp_ns(message.header.stamp) * 1e-9 == pytest.approx(event.time, abs=1e-9)
        np.testing.assert_allclose(wire.state_from(message), event.state, rtol=0, atol=1e-9)
    for report, tick in zip(swaps, (tick_in, tick_out), strict=True):
        expected = np.subtract(commands[tick], commands[tick - 1])
        measured = [float(report["jump_left_hip"]), float(report["jump_right_hip"])]
        np.testing.assert_allclose(measured, expected, rtol=0, atol=1e-9)
    assert 0 < max(abs(float(swaps[0]["jump_left_hip"])), abs(float(swaps[0]["jump_right_hip"]))) < 10.0  # ramped

    system.group.stop([stiff])  # killed by PID; it leaves the graph, and a switch to it is refused with why
    _wait_for_controller(system, STIFF, "alive", "false")
    gone = ros_client.switch(system.node, activate=[STIFF], deactivate=["slip_real_time"])
    assert not gone.successful and "not running" in gone.reason
    assert _controllers(system)["slip_real_time"]["active"] == "true"


def _touchdown_liftoff_pairs(messages: dict[str, list[JointState]], since: float) -> list[tuple[Any, Any]]:
    tds = [m for m in messages["touchdown"] if wire.stamp_ns(m.header.stamp) * 1e-9 > since]
    los = [m for m in messages["liftoff"] if wire.stamp_ns(m.header.stamp) * 1e-9 > since]
    pairs = []
    for td in tds:
        t_td = wire.stamp_ns(td.header.stamp)
        after = [lo for lo in los if wire.stamp_ns(lo.header.stamp) > t_td]
        if after:
            pairs.append((td, after[0]))
    return pairs


def test_switching_the_event_layer_off_and_on(system: Harness) -> None:
    config, _ = build(CONFIG_FILE.name)
    c = config.control
    result = ros_client.switch(system.node, deactivate=["slip_event_layer"])
    assert result.successful, result.reason
    t_off = system.paused_at()
    system.run_strides(1)
    for td, lo in _touchdown_liftoff_pairs(system.messages, t_off):
        assert wire.observation_from(lo)[1].trunk_reference == wire.observation_from(td)[1].trunk_reference
    result = ros_client.switch(system.node, activate=["slip_event_layer"])
    assert result.successful, result.reason
    t_on = system.paused_at()
    system.run_strides(1)
    pairs = _touchdown_liftoff_pairs(system.messages, t_on)
    assert pairs
    for td, lo in pairs:  # 5.31 at the touchdown, visible in the references of the following liftoff
        obs, refs = wire.observation_from(td)
        expected = c.trunk_base - c.trunk_regulator_gain * (obs.x_dot - refs.desired_speed)
        assert wire.observation_from(lo)[1].trunk_reference == pytest.approx(expected, abs=1e-12)


def test_strict_switch_of_an_unknown_node_is_refused(system: Harness) -> None:
    result = ros_client.switch(system.node, activate=["slip_no_such_layer"])
    assert not result.successful
    assert "slip_no_such_layer" in result.reason


def _set(node: Any, target: str, name: str, value: float) -> Any:
    request = SetParameters.Request()
    request.parameters = [Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                                   double_value=value))]
    return ros_client.call(node, SetParameters, f"/{target}/set_parameters", request).results[0]


def test_out_of_range_gain_is_rejected_with_a_reason(system: Harness) -> None:
    rejected = _set(system.node, "slip_real_time", "trunk_kp", 1e9)
    assert not rejected.successful
    assert rejected.reason
    rejected = _set(system.node, "slip_stride_layer", "speed_reset_window", -1.0)
    assert not rejected.successful
    accepted = _set(system.node, "slip_real_time", "trunk_kp", -400.0)
    assert accepted.successful


def test_without_real_time_layer_the_safe_policy_holds_and_the_fall_is_reported(system: Harness) -> None:
    result = ros_client.switch(system.node, deactivate=["slip_real_time"])
    assert result.successful, result.reason
    start = len(system.states)
    ros_client.pause(system.node, False)
    system.spin_until(lambda: bool(system.messages["fall"]), timeout=60)
    ros_client.pause(system.node, True)
    states = system.states[start:]
    assert len(states) > 10
    i = wire.INDEX["left_hip"]
    checked = 0
    for previous, current in itertools.pairwise(states[1:]):  # u = -b * hip rate at the last tick
        if wire.stamp_ns(current.header.stamp) - wire.stamp_ns(previous.header.stamp) != 1_000_000:
            continue  # the test client may drop state messages at 1 kHz; compare consecutive ticks only
        assert current.effort[i] == pytest.approx(-5.0 * previous.velocity[i], rel=1e-9, abs=1e-12)
        checked += 1
    assert checked > 10
    assert math.isfinite(system.messages["fall"][0].position[0])
    reset = ros_client.call(system.node, Trigger, topics.RESET, Trigger.Request())
    assert reset.success



def test_nodes_run_alone_from_a_ros_parameter_file(tmp_path: Path) -> None:
    """config/ros/biped_speed_regulator.params.yaml (``node: ros__parameters:``, generated by slip-params)
    configures a node started alone, its package:// configuration found from the package."""
    from rcl_interfaces.srv import GetParameters

    dom = domain(100)  # its own domain: the module's system runs too
    env = child_environment(dom, str(tmp_path / "ros"))
    params = str(CONFIG / "ros" / "biped_speed_regulator.params.yaml")
    with ProcessGroup(env, tmp_path) as group:
        group.start("real_time", node_command(NODE_MODULES["real_time"], params_file=params))
        client = RosTestClient(group, "slip_test_params", domain=dom)
        try:
            values = ros_client.call(client.node, GetParameters, "/slip_real_time/get_parameters",
                                     GetParameters.Request(names=["flight_speed_gain", "trunk_kp", "config"]),
                                     30.0).values  # type: ignore[attr-defined]
        except ros_client.ServiceError as exc:
            raise AssertionError(f"{exc}\n{group.tail('real_time')}") from None
        finally:
            client.close()
    assert values[0].double_value == 3.0
    assert values[1].double_value == -400.0
    assert values[2].string_value == "package://slip_biped/config/biped_speed_regulator.yaml"
