"""Faults survived, with real processes (killed by PID, never by name): a real-time layer SIGKILLed mid-run
and replaced, bring-up stopped by SIGTERM, a fall ending the run or reset."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from rosbags.highlevel import AnyReader

from slip_msgs_py import biped_wire as wire
from slip_msgs_py import topics

from support import CONFIG, ROOT, RosTestClient, domain

pytestmark = [pytest.mark.ros, pytest.mark.slow]

rclpy = pytest.importorskip("rclpy")


def wait_for(condition: Callable[[], bool], spin: Callable[[], None], timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        spin()


def test_killed_real_time_layer_gives_the_safe_policy_and_a_new_one_takes_over(tmp_path: Path) -> None:
    """SIGKILL the real-time layer: within the watchdog the simulator applies the safe policy, publishes a
    diagnostic and a safety event (safe_policy 1, cause 2 = watchdog); a new real-time layer process
    activated by the switch service ends it (safe_policy 0) and the run goes on without a fall."""
    from sensor_msgs.msg import JointState

    from slip_sim.ros import client as ros_client
    from slip_sim.ros.launch import NODE_MODULES, ProcessGroup, child_environment, node_command, start_system

    dom = domain(130)
    config = CONFIG / "biped_speed_feedback.yaml"
    env = child_environment(dom, str(tmp_path / "ros"))
    probe = RosTestClient(None, "slip_test_faults", domain=dom)
    node = probe.node
    safety: list[dict[str, float]] = []
    strides: list[int] = []
    falls: list[Any] = []
    node.create_subscription(JointState, topics.SAFETY.name, lambda m: safety.append(wire.event_fields(m)),
                             topics.RELIABLE)
    node.create_subscription(JointState, topics.STRIDE.name,
                             lambda m: strides.append(int(wire.event_fields(m)["stride_index"])), topics.RELIABLE)
    node.create_subscription(JointState, topics.FALL.name, falls.append, topics.RELIABLE)
    spin = probe.spin_once

    try:
        with ProcessGroup(env, tmp_path / "logs") as group:
            # a dead layer is waited for 0.5 s (lockstep_timeout), then every tick 0.2 s (the watchdog) under
            # the safe policy: the outage costs few sim ticks while the new process starts
            start_system(group, config, ["real_time"], {"watchdog_timeout": 0.2, "lockstep_timeout": 0.5})
            first = group.processes[-1]
            client = node.create_client(ros_client.SetParameters, topics.SWITCH_CONTROLLER)
            assert client.wait_for_service(timeout_sec=60), group.tail("simulator")
            assert ros_client.switch(node, ["slip_real_time"]).successful
            ros_client.pause(node, False)
            wait_for(lambda: len(strides) >= 2, spin, 60, "two strides")
            os.kill(first.process.pid, signal.SIGKILL)
            first.process.wait(timeout=10)
            wait_for(lambda: any(e["safe_policy"] == 1.0 for e in safety), spin, 30, "the safety event")
            assert safety[-1]["cause"] == 2.0
            wait_for(lambda: any("trips" in status for status in probe.statuses), spin, 30,
                     "the watchdog diagnostic")  # told by its keys, not its text
            group.start("real_time_2", node_command(NODE_MODULES["real_time"], name="slip_real_time",
                                                    parameters={"config": str(config)}))
            deadline = time.monotonic() + 60
            while True:  # the new process must be up before the switch can configure and activate it
                result = ros_client.switch(node, ["slip_real_time"])
                if result.successful:
                    break
                assert time.monotonic() < deadline, result.reason
                time.sleep(0.5)
            wait_for(lambda: safety[-1]["safe_policy"] == 0.0, spin, 30, "the end of the safe policy")
            resumed = strides[-1]
            wait_for(lambda: strides[-1] >= resumed + 3 or bool(falls), spin, 90, "three more strides")
            assert not falls
            ros_client.pause(node, True)
    finally:
        probe.close()


def bringup(tmp_path: Path, *args: str) -> subprocess.Popen[str]:
    env = {k: v for k, v in os.environ.items() if k not in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH")}
    return subprocess.Popen(
        [sys.executable, "-m", "slip_sim.cli.bringup", *args, "--log-dir", str(tmp_path / "logs"),
         "--domain-id", str(domain(160))], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
        env=env)


def children_of(tmp_path: Path) -> list[int]:
    """PIDs of processes whose command line names this test's directory (bring-up's children)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if str(tmp_path) in (entry / "cmdline").read_bytes().decode(errors="replace"):
                    found.append(int(entry.name))
            except OSError:
                continue
    return found


def ticks_and_last_stride(bag: Path) -> tuple[list[int], int]:
    with AnyReader([bag]) as reader:
        states = [c for c in reader.connections if c.topic == "/slip/joint_states"]
        ticks = [t for _, t, _ in reader.messages(connections=states)]
        stride_events = [c for c in reader.connections if c.topic == "/slip/events/stride"]
        last = max((t for _, t, _ in reader.messages(connections=stride_events)), default=0)
    return ticks, last


def test_sigterm_to_bringup_stops_everything_and_closes_the_bag(tmp_path: Path) -> None:
    bag = tmp_path / "run"
    proc = bringup(tmp_path, str(CONFIG / "biped_speed_regulator.yaml"), "--strides", "1000", "--bag", str(bag))
    assert proc.stdout is not None
    for line in proc.stdout:  # wait for a few strides of the table
        if line.strip().startswith("3 "):
            break
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    time.sleep(0.5)
    assert children_of(tmp_path) == []  # no orphans
    assert (bag / "metadata.yaml").exists()  # the recorder closed the bag
    ticks, last_stride = ticks_and_last_stride(bag)
    assert ticks == [k * 1_000_000 for k in range(len(ticks))] and ticks[-1] + 1_000_000 >= last_stride > 0


@pytest.mark.parametrize("on_fall", ["stop", "reset"])
def test_a_fall_ends_the_run_cleanly_or_resets(tmp_path: Path, on_fall: str) -> None:
    """-3 m/s at the section ending stride 1 makes the biped fall: published with its reason; bring-up
    stops (exit 1) with the bag closed, or resets to the initial state and completes its strides."""
    bag = tmp_path / "run"
    proc = bringup(tmp_path, str(CONFIG / "biped_speed_feedback.yaml"), "--strides", "4", "--perturb-at", "1",
                   "--perturb-speed", "-3", "--on-fall", on_fall, "--bag", str(bag), "--quiet")
    out, err = proc.communicate(timeout=180)
    assert "Traceback" not in err
    with AnyReader([bag]) as reader:
        falls = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(
            connections=[c for c in reader.connections if c.topic == "/slip/events/fall"])]
        strides = sum(c.msgcount for c in reader.connections if c.topic == "/slip/events/stride")
    assert len(falls) >= 1
    if on_fall == "stop":
        assert proc.returncode == 1 and "FALL" in out
        assert strides == 2
        # the summary and slip-bag info name the stride and the simulator's reason
        summary = re.search(r"FALL: fell at t=[\d.]+ s in stride (\d+) \((.+)\)", out)
        assert summary and int(summary.group(1)) >= 2 and summary.group(2).split(": ")[-1] in wire.FALL_REASONS, out
        info = subprocess.run([sys.executable, "-m", "slip_sim.cli.bag", "info", str(bag)], capture_output=True,
                              text=True, cwd=ROOT, timeout=60)
        assert f"in stride {summary.group(1)}: {summary.group(2)}" in info.stdout, info.stdout
    else:
        assert proc.returncode == 0 and "falls: " in out
        assert strides >= 4
