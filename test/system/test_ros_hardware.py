"""``interface: hardware`` with real processes over DDS: the simulator as a ros2_control robot (sensor
topics in, effort commands out, truth under /slip/truth/), slip-estimator feeding the unchanged control
layers. In order: the lockstep run equals the offline run from sensors bit for bit; no control node
reads a truth topic; malformed sensor messages are rejected and reported while the run goes on; a
deactivated estimator trips the watchdog and the safe policy. And, in this process: NaN and stale
readings are held and reported by the estimator node."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from slip_control.runtime.switching import DEFAULT_LAYER_NODES  # noqa: E402
from slip_msgs_py import biped_wire as wire  # noqa: E402
from slip_msgs_py import hardware_wire as hw  # noqa: E402
from slip_msgs_py import topics  # noqa: E402
from slip_sim.bags.reader import bag_info  # noqa: E402
from slip_sim.closed_loop import registry  # noqa: E402
from slip_sim.closed_loop.offline import run_sensed  # noqa: E402
from slip_sim.ros import client as ros_client  # noqa: E402
from slip_sim.ros.launch import ProcessGroup  # noqa: E402
from slip_sim.runtime.biped_plant import BipedPlant  # noqa: E402
from slip_sim.runtime.sensors import BipedSensors, pitch_quaternion  # noqa: E402

from support import CONFIG, ROOT, RosTestClient, activated_system, build, domain  # noqa: E402

pytestmark = pytest.mark.ros

CONFIG_FILE = CONFIG / "biped_hardware.yaml"
LAYERS = [DEFAULT_LAYER_NODES[role] for role in ("estimator", "real_time", "event", "stride")]
STRIDES = 4
SENSOR_KINDS = ("joints", "imu", "left", "right")


class Harness(RosTestClient):
    """The test client: the estimator's and the truth's stride events and the safety events."""

    def __init__(self, group: ProcessGroup) -> None:
        super().__init__(group, "hardware_test_client", timeout=90.0)
        self.estimated: list[JointState] = []
        self.truth: list[JointState] = []
        self.safety: list[JointState] = []
        self.node.create_subscription(JointState, topics.STRIDE.name, self.estimated.append, topics.RELIABLE)
        self.node.create_subscription(JointState, topics.TRUTH_EVENT_TOPICS["stride"].name, self.truth.append,
                                      topics.RELIABLE)
        self.node.create_subscription(JointState, topics.SAFETY.name, self.safety.append, topics.RELIABLE)


@pytest.mark.parametrize("tick_time", ["clock", "sensor_stamp"])
def test_the_estimator_node_holds_and_reports_nan_and_stale_readings(tick_time: str) -> None:
    """In this process (before the system starts): ticks handed to the node's inputs; a NaN IMU reading
    and a repeated stamp are rejected (counted per reason), the last good estimate goes out for them,
    never a NaN. The tick's time from /clock (simulation) or from the sensors' stamp (a robot)."""
    from lifecycle_msgs.msg import Transition

    from slip_control.nodes.estimator import EstimatorNode

    rclpy.init(args=["--ros-args", "-p", f"config:={CONFIG_FILE}", "-p", "mode:=real_time",
                     "-p", f"tick_time:={tick_time}"])
    try:
        node = EstimatorNode()
        for transition in (Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_ACTIVATE):
            node.apply_transition(transition)
        published: list[tuple[int, list[float], list[float], list[float]]] = []  # copies: the node refills one msg

        def publish(msg: JointState) -> None:
            published.append((wire.stamp_ns(msg.header.stamp), list(msg.position), list(msg.velocity),
                              list(msg.effort)))

        node.pub_state.publish = publish  # type: ignore[method-assign]
        config, sim = build(CONFIG_FILE.name)
        y = BipedPlant(sim, registry.to_internal(sim, config.guess), 1e-3).state
        sensors = BipedSensors(config.sensors, 1e-3)
        ticks = [(0, False), (1, True), (2, False), (2, False)]  # (reading's tick, NaN); tick 2 twice: stale
        for clock_tick, (tick, nan) in enumerate(ticks):
            r = sensors.measure(tick, y, (0.9, 0.9), (0.0, 0.0), (0.0, 0.0))
            if nan:
                r = dataclasses.replace(r, orientation=(0.0, math.nan, 0.0, 1.0))
            node._arrive("clock", Clock(clock=wire.to_time(wire.seconds_to_ns(clock_tick * 1e-3))))
            for kind, msg in zip(SENSOR_KINDS, _sensor_messages(wire.seconds_to_ns(tick * 1e-3), r), strict=True):
                node._arrive(kind, msg)
            node.process_ready()
        assert node.estimator is not None
        assert node.estimator.rejected == {"not finite": 1, "stale": 1}
        assert len(published) == 4
        for _, position, velocity, effort in published:
            assert all(math.isfinite(v) for v in (*position, *velocity, *effort))
        assert published[1][1:] == published[0][1:]  # the good estimate, held
        assert published[3][1:] == published[2][1:]
        assert published[2][1:] != published[1][1:]  # a new good reading: a new estimate
        stamps = [stamp for stamp, *_ in published]
        assert stamps == ([0, 1_000_000, 2_000_000, 3_000_000] if tick_time == "clock" else
                          [0, 1_000_000, 2_000_000, 2_000_000])
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_the_chained_tick_hands_an_exception_to_the_safe_policy_and_goes_on() -> None:
    """In this process: the controller manager with ``chain:=estimator,real_time`` runs the estimator's tick
    and the real-time law in memory; a law that raises is the safe policy for its tick (a safety event
    with cause 4, the exception's text on /diagnostics), and the law's command again at the next tick; a
    real-time node outside the chain switched in gets no tick: the safe policy, reported."""
    from lifecycle_msgs.msg import Transition

    from slip_control.nodes.controller_manager import ControllerManagerNode
    from slip_control.runtime.safety import CAUSE_CHAIN, CAUSE_NO_LAYER, SafetyEvent

    rclpy.init(args=["--ros-args", "-p", f"config:={CONFIG_FILE}", "-p", "mode:=real_time",
                     "-p", "chain:=estimator,real_time"])
    try:
        node = ControllerManagerNode()
        assert node.chain is not None
        estimator, real_time = node.chain
        for layer in (estimator, real_time):
            for transition in (Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_ACTIVATE):
                layer.apply_transition(transition)
        node.host.switcher.active["real_time"] = real_time.get_name()  # (what a switch through the service sets)
        efforts: list[list[float]] = []
        node.pub_efforts = type("Sink", (), {"publish": lambda self, m: efforts.append(list(m.data))})()
        events: list[SafetyEvent] = []
        node.safety.on_event = events.append
        diagnostics: list[str] = []
        node._diagnostic = lambda level, message, **values: diagnostics.append(message)  # type: ignore[method-assign]
        config, sim = build(CONFIG_FILE.name)
        y = BipedPlant(sim, registry.to_internal(sim, config.guess), 1e-3).state
        sensors = BipedSensors(config.sensors, 1e-3)
        answer = real_time.answer

        def tick(k: int) -> None:
            r = sensors.measure(k, y, (0.9, 0.9), (0.0, 0.0), (0.0, 0.0))
            stamp = wire.seconds_to_ns(k * 1e-3)
            node.process_chained((Clock(clock=wire.to_time(stamp)), *_sensor_messages(stamp, r)))

        tick(0)
        real_time.answer = lambda msg: (_ for _ in ()).throw(RuntimeError("boom"))  # type: ignore[method-assign]
        tick(1)
        rates = node.hip_rates  # the tick's encoder rates
        real_time.answer = answer  # type: ignore[method-assign]
        tick(2)
        node.host.switcher.active["real_time"] = "slip_real_time_other"  # a node outside the chain switched in
        tick(3)
        assert len(efforts) == 4 and events == [SafetyEvent(1_000_000, True, CAUSE_CHAIN),
                                                 SafetyEvent(2_000_000, False, 0.0),
                                                 SafetyEvent(3_000_000, True, CAUSE_NO_LAYER)]
        assert efforts[1] == list(node.safe_policy.on_hip_rates(rates))
        assert efforts[3] == list(node.safe_policy.on_hip_rates(node.hip_rates))
        assert efforts[2] != efforts[1] and efforts[0] != efforts[1]
        assert any("real-time law raised RuntimeError: boom" in m for m in diagnostics), diagnostics
        assert any("slip_real_time_other is not the chained" in m for m in diagnostics), diagnostics
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


@pytest.fixture(scope="module")
def system(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Harness]:
    # a generous watchdog: on a loaded machine a tick's chain (estimator, upper layer, real-time layer)
    # must not trip it, or the run is no longer the offline one
    with activated_system(tmp_path_factory, CONFIG_FILE, {"watchdog_timeout": 2.0, "lockstep_timeout": 3.0},
                          LAYERS, Harness, 90) as harness:
        yield harness


def test_hardware_lockstep_run_equals_the_offline_run_from_sensors(system: Harness) -> None:
    """The truth's sections and the estimator's stride events (stamp, mean speed) are the offline
    ``run_sensed`` ones with the same seeded sensors: bit for bit but for the ns stamps."""
    # /diagnostics is volatile: the estimator's reports of the first ticks (the stale reading of the latency
    # fill, checked below) reach this client only once its writer matched it
    system.spin_until(lambda: system.diagnostics.get_publisher_count() >= 3)  # + the controller manager's
    ros_client.pause(system.node, False)
    system.spin_until(lambda: len(system.truth) >= STRIDES and len(system.estimated) >= STRIDES)
    ros_client.pause(system.node, True)
    system.drain()
    config, sim = build(CONFIG_FILE.name)
    offline = run_sensed(sim, config.control.controller(), registry.to_internal(sim, config.guess), 1e-3, STRIDES,
                         config.sensors, config.estimator)
    assert not offline.result.fallen and len(offline.result.strides) == STRIDES
    for message, event in zip(system.truth[:STRIDES], offline.result.strides, strict=True):
        assert wire.stamp_ns(message.header.stamp) * 1e-9 == pytest.approx(event.time, abs=1e-9)
        np.testing.assert_array_equal(wire.state_from(message), event.state)
    estimated = [e for e in offline.estimated_events if e.kind == "stride"]
    for index, (message, detected) in enumerate(zip(system.estimated, estimated, strict=False)):
        assert wire.stamp_ns(message.header.stamp) == wire.seconds_to_ns(detected.tick * 1e-3)
        fields = wire.event_fields(message, required=("mean_speed", "stride_time", "hip_work"))
        assert fields["mean_speed"] == detected.mean_speed
        assert fields["stride_index"] == index
        assert fields["event_time"] == detected.time  # the estimated instant inside the tick (sub-tick timing)
        assert wire.state_from(message)[5] == detected.x_dot  # the speed at it, which the upper layers answer
    assert len(system.estimated) >= STRIDES - 1
    # the first reading repeats while the one-tick latency fills the pipeline: stale once, as offline
    stale = [s for s in system.statuses if s["name"] == "slip_biped/estimator" and s["reason"].startswith("stale")]
    assert stale and stale[-1]["count"] == "1", stale


def test_no_control_node_reads_a_truth_topic(system: Harness) -> None:
    """From the ROS graph: the layers read only the estimator's topics, the estimator only sensors."""
    truth_prefix = topics.TRUTH_NAMESPACE + "/"
    for name in LAYERS:
        subscribed = [topic for topic, _ in system.node.get_subscriber_names_and_types_by_node(name, "/")]
        assert subscribed, name
        assert not [t for t in subscribed if t.startswith(truth_prefix)], (name, subscribed)
    estimator_reads = {t for t, _ in system.node.get_subscriber_names_and_types_by_node("slip_estimator", "/")}
    assert {t.name for t in topics.SENSOR_TOPICS} <= estimator_reads
    assert topics.JOINT_STATES.name not in estimator_reads
    publishers = {info.node_name for info in system.node.get_publishers_info_by_topic(topics.JOINT_STATES.name)}
    assert publishers == {"slip_estimator"}
    commanders = {info.node_name for info in system.node.get_publishers_info_by_topic(topics.EFFORT_COMMANDS.name)}
    assert commanders == {"slip_controller_manager"}  # the real-time layer's commands go through the manager
    torques = {info.node_name for info in system.node.get_publishers_info_by_topic(topics.HIP_TORQUE_CMD.name)}
    assert torques == {"slip_real_time"}


def test_the_robot_is_only_a_plant(system: Harness) -> None:
    """From the ROS graph: the node that publishes /joint_states (the simulator as a robot) serves no switch
    service and subscribes to the effort command only; the control side serves the switch service."""
    robots = {info.node_name for info in system.node.get_publishers_info_by_topic(topics.HW_JOINT_STATES.name)}
    assert robots == {"slip_simulator"}
    subscribed = {t for t, _ in system.node.get_subscriber_names_and_types_by_node("slip_simulator", "/")}
    assert subscribed == {topics.EFFORT_COMMANDS.name}
    services = {name for name, _ in system.node.get_service_names_and_types_by_node("slip_simulator", "/")}
    assert topics.SWITCH_CONTROLLER not in services and {topics.PAUSE, topics.RESET, topics.PERTURB} <= services
    nodes = {name for name, _ in system.node.get_node_names_and_namespaces()}
    hosts = {n for n in nodes if topics.SWITCH_CONTROLLER in
             {name for name, _ in system.node.get_service_names_and_types_by_node(n, "/")}}
    assert hosts == {"slip_controller_manager_manager"}  # the manager's front node (slip_control.nodes.switching)
    safety = {info.node_name for info in system.node.get_publishers_info_by_topic(topics.SAFETY.name)}
    assert safety == {"slip_controller_manager"}


def test_malformed_sensor_messages_are_rejected_and_reported(system: Harness) -> None:
    """A wrong-frame IMU message and a /joint_states with wrong names: counted and reported on
    /diagnostics by the estimator, and the run goes on undisturbed (no safe policy, no fall)."""
    imu_pub = system.node.create_publisher(Imu, topics.IMU.name, topics.RELIABLE)
    joints_pub = system.node.create_publisher(JointState, topics.HW_JOINT_STATES.name, topics.RELIABLE)
    system.spin_until(lambda: imu_pub.get_subscription_count() >= 1 and joints_pub.get_subscription_count() >= 1)
    system.drain(1.0)  # the estimator's end of the pairs matches too
    bad_imu = Imu()
    bad_imu.header.frame_id = "base_link"
    bad_joints = JointState(name=["hip"], position=[0.0], velocity=[0.0], effort=[0.0])
    imu_pub.publish(bad_imu)
    joints_pub.publish(bad_joints)
    def reported() -> dict[str, dict[str, str]]:
        return {s["reason"].split(":")[0]: s for s in system.statuses if s["name"] == "slip_biped/estimator"}

    system.spin_until(lambda: {"imu", "joints"} <= set(reported()), 30)
    statuses = reported()
    assert statuses["imu"]["reason"] == "imu: imu: frame 'base_link', expected 'imu_link'"
    assert statuses["imu"]["count"] == "1" and "rejected sensor message" in statuses["imu"]["message"]
    assert statuses["joints"]["reason"].startswith("joints: joint_states: expected joints"), statuses
    strides = len(system.truth)
    ros_client.pause(system.node, False)
    system.spin_until(lambda: len(system.truth) >= strides + 1)
    ros_client.pause(system.node, True)
    system.drain()
    assert not system.safety


def test_a_deactivated_estimator_trips_the_watchdog_and_the_safe_policy(system: Harness) -> None:
    """Exactly as a dead real-time layer: no estimate, no command, the simulator's safe policy."""
    result = ros_client.switch(system.node, deactivate=["slip_estimator"])
    assert result.successful, result.reason
    ros_client.pause(system.node, False)
    system.spin_until(lambda: bool(system.safety), 60)
    ros_client.pause(system.node, True)
    fields = wire.event_fields(system.safety[0])
    assert fields["safe_policy"] == 1.0 and fields["cause"] == 2.0  # the watchdog


def _sensor_messages(stamp: int, r: object) -> tuple[JointState, Imu, WrenchStamped, WrenchStamped]:
    return (hw.joint_states_message(stamp, r), hw.imu_message(stamp, r),  # type: ignore[arg-type]
            hw.wrench_message(stamp, r.foot_forces[0], 0), hw.wrench_message(stamp, r.foot_forces[1], 1))  # type: ignore[attr-defined]


def test_sensor_messages_round_trip_to_the_readings() -> None:
    config, _ = build(CONFIG_FILE.name)
    sensors = BipedSensors(config.sensors, 1e-3)
    y = np.array([0.0, 0.87, 0.17, 1.94, 1.78, 3.6, -0.9, 0.5, -1.0, 2.6])
    r = sensors.measure(7, y, (0.88, 0.9), (-0.3, 0.0), (1200.0, 0.0), (35.0, -12.0))
    joints, imu, left, right = _sensor_messages(7_000_000, r)
    back = hw.readings_from(7, joints, imu, left, right)
    assert back == r
    assert back.pitch == r.pitch and abs(r.pitch - 0.17) < math.radians(1.0)
    assert (imu.orientation.y, imu.orientation.w) == pitch_quaternion(r.pitch)[1::2] or abs(
        imu.orientation.y - math.sin(0.5 * r.pitch)) < 1e-15
    with pytest.raises(wire.WireError, match="frame"):
        bad = hw.imu_message(0, r)
        bad.header.frame_id = "trunk"
        hw.check_imu(bad)
    with pytest.raises(wire.WireError, match="2 values"):
        hw.effort_from(Float64MultiArray(data=[1.0]))
    with pytest.raises(wire.WireError, match="non-finite"):
        hw.effort_from(hw.effort_command([1.0, math.nan]))
    assert hw.effort_from(hw.effort_command([1.5, -2.0])) == (1.5, -2.0)


def _bringup(tmp_path: Path, name: str, *extra: str) -> tuple[subprocess.CompletedProcess[str], Path]:
    bag = tmp_path / name
    env = {k: v for k, v in os.environ.items() if k not in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH")}
    env["ROS_DOMAIN_ID"] = str(domain(70))
    proc = subprocess.run(
        [sys.executable, "-m", "slip_sim.cli.bringup", str(CONFIG_FILE), "--bag", str(bag),
         "--log-dir", str(tmp_path / f"{name}_logs"), "--quiet", *extra],
        capture_output=True, text=True, cwd=ROOT, timeout=300, env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc, bag


def test_bringup_runs_the_hardware_config_recorded_and_the_bag_is_analysed_from_the_estimator(
        tmp_path: Path) -> None:
    """The shipped config/biped_hardware.yaml through slip-bringup with the estimator and the real-time law
    chained into the controller manager's tick (``--chain estimator,real_time``), composed with the simulator,
    the upper layers and the recorder into one process (``--compose``), recorded: the bag's layout
    is the separate nodes' and its stride events are the offline run from sensors bit for bit (the separate
    nodes' run is, too: ``test_hardware_lockstep_run_equals_the_offline_run_from_sensors``); slip-bag analyze
    reads the estimator's events and reports the estimation error against the truth in the same bag."""
    proc, bag = _bringup(tmp_path, "lockstep", "--strides", "4", "--perturb-at", "9", "--chain",
                         "estimator,real_time", "--compose")
    logs = {p.stem for p in (tmp_path / "lockstep_logs").glob("*.log")}
    assert not logs & {"estimator", "real_time", "controller_manager"}, logs  # (in the container's process)
    counts = {t.topic: t.count for t in bag_info(str(bag)).topics}
    # every tick: the robot's sensors, the real-time layer's command and the manager's effort command
    for topic in (*topics.SENSOR_TOPICS, topics.HIP_TORQUE_CMD, topics.EFFORT_COMMANDS, topics.TRUTH_JOINT_STATES):
        assert counts[topic.name] == counts[topics.CLOCK.name] > 2500, topic.name
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        strides = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(
            connections=[c for c in reader.connections if c.topic == topics.STRIDE.name])]
    config, sim = build(CONFIG_FILE.name)
    offline = run_sensed(sim, config.control.controller(), registry.to_internal(sim, config.guess), 1e-3, 4,
                         config.sensors, config.estimator)
    detected = [e for e in offline.estimated_events if e.kind == "stride"]
    assert len(strides) >= 3
    for message, event in zip(strides, detected, strict=False):
        assert wire.stamp_ns(message.header.stamp) == wire.seconds_to_ns(event.tick * 1e-3)
        assert wire.event_fields(message)["mean_speed"] == event.mean_speed
    proc = subprocess.run([sys.executable, "-m", "slip_sim.cli.bag", "analyze", str(bag), "--json"],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert len(report["strides"]) == 4
    error = report["estimation"]
    assert error["strides"] == 4 and error["unpaired"] == {"touchdown": 0, "liftoff": 0, "stride": 0}
    # nominal sensors: the IMU's 0.2 deg pitch bias shows, detection comes 1-2 ticks (ms) after the event
    assert 0.1 < error["section"]["trunk_angle_deg"]["mean"] < 0.3
    assert abs(error["mean_speed"]["mean"]) < 0.02
    assert 1.0 <= error["delay_ms"]["touchdown"]["mean"] <= 2.5


@pytest.mark.alone
def test_bringup_runs_the_hardware_config_in_real_time(tmp_path: Path) -> None:
    """Paced to the wall clock at 500 Hz (1 kHz is beyond this 2-core machine with the estimator in
    the loop; docs/hardware.md), recorded, no fall: the estimator keeps up. The share of ticks with a
    fresh effort command was 0.897-0.967 in 20 runs on a 2-core Intel Xeon (2026-12-18), the misses spread
    evenly over the run, hence 0.85 (0.9 failed a clean-clone run at 0.897)."""
    proc, bag = _bringup(tmp_path, "real_time", "--strides", "6", "--perturb-at", "9", "--mode", "real_time",
                         "--period", "2e-3")
    assert "FALL" not in proc.stdout
    counts = {t.topic: t.count for t in bag_info(str(bag)).topics}
    assert counts[topics.EFFORT_COMMANDS.name] > 0.85 * counts[topics.CLOCK.name]


def _external_bringup(tmp_path: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH")}
    env["ROS_DOMAIN_ID"] = str(domain(72))
    return subprocess.run(
        [sys.executable, "-m", "slip_sim.cli.bringup", str(CONFIG_FILE), "--plant", "external",
         "--log-dir", str(tmp_path / "logs"), "--quiet", *extra],
        capture_output=True, text=True, cwd=ROOT, timeout=300, env=env)


def test_bringup_drives_an_external_plant_written_from_the_contract(tmp_path: Path) -> None:
    """docs/examples/external_plant.py (not slip-sim: its own node, messages and tick loop, from
    docs/hardware.md) is driven by the unchanged control side for 8 strides, every tick commanded, no
    safe policy; it runs on after bring-up has stopped until no effort command comes."""
    env = {k: v for k, v in os.environ.items() if k not in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH")}
    env["ROS_DOMAIN_ID"] = str(domain(72))
    plant = subprocess.Popen([sys.executable, str(ROOT / "docs" / "examples" / "external_plant.py"), str(CONFIG_FILE),
                              "--strides", "20", "--timeout", "2"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             text=True, cwd=ROOT, env=env)
    try:
        proc = _external_bringup(tmp_path, "--strides", "8", "--no-record")
    finally:
        out, _ = plant.communicate(timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr + out
    assert "slip-bringup: 8 strides" in proc.stdout and "FALL" not in proc.stdout, proc.stdout
    strides, ticks, commanded = (int(v) for v in re.findall(r"(\d+) strides, (\d+) ticks, (\d+) commanded", out)[0])
    assert strides >= 8 and ticks == commanded > 5_000, out  # every tick it published was answered
    manager = (tmp_path / "logs" / "controller_manager.log").read_text()
    assert "switch (service) before tick 0" in manager and "safe policy" not in manager, manager[-2000:]


def test_bringup_without_its_external_plant_ends_naming_the_topics(tmp_path: Path) -> None:
    proc = _external_bringup(tmp_path, "--plant-timeout", "2", "--no-record")
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert proc.stderr.strip().splitlines() == [
        "slip-bringup: error: --plant external: no plant within 2 s (no publisher of /clock, /joint_states, "
        "/imu/data, /left_foot/wrench, /right_foot/wrench); start one that speaks docs/hardware.md's topics"]
