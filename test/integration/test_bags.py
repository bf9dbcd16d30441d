"""Recording: a real bring-up run recorded to a bag, read back by rosbags and by the mcap reader."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from slip_msgs_py import biped_wire as wire

from support import ROOT, domain, record

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], Path]:
    """``recorded(storage)``: a real bring-up run (five processes, 2 strides) recorded to a bag of that
    storage, once per module: the lossless test and the independent reader's read the same mcap bag."""
    made: dict[str, Path] = {}

    def bag(storage: str) -> Path:
        if storage not in made:
            made[storage] = record(tmp_path_factory.mktemp(f"recorded_{storage}"), storage)
        return made[storage]

    return bag


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_recorded_run_is_lossless_and_decodes(recorded: Callable[[str], Path], storage: str) -> None:
    bag = recorded(storage)
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        stamps: dict[str, list[int]] = {"/slip/joint_states": [], "/clock": [], "/slip/hip_torque_cmd": []}
        decoded = 0
        last_stride = 0
        for connection, timestamp, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            decoded += 1
            if connection.topic in stamps:
                stamps[connection.topic].append(timestamp)
            if connection.topic == "/slip/joint_states":
                assert timestamp == wire.stamp_ns(msg.header.stamp)
            if connection.topic == "/slip/events/stride":
                last_stride = wire.stamp_ns(msg.header.stamp)
        assert decoded == reader.message_count
    # lossless at full rate: one state, one /clock and one command per tick, every tick (the publisher
    # history is what a lagging recorder relies on: depth 10 on /clock lost one in 21,000) ...
    ticks = stamps["/slip/joint_states"]
    assert len(ticks) > 1000
    assert ticks == [k * 1_000_000 for k in range(len(ticks))]
    assert stamps["/clock"] == ticks and stamps["/slip/hip_torque_cmd"] == ticks
    # ... up to the end: the run is paused after the last stride, and the recorder, stopped first,
    # drains what it has not written yet (a recorder behind a fast run used to lose ~0.2 s of tail)
    assert ticks[-1] + 1_000_000 >= last_stride > 0  # the last event lies inside the last tick (k, k+1]
    assert counts["/slip/events/stride"] == 2
    assert counts["/slip/active_layers"] >= 1
    metadata = (bag / "metadata.yaml").read_text()
    assert "slip_biped.config" in metadata and "biped_speed_regulator.yaml" in metadata
    # analysis from the bag alone: hip work from the recorded torques and hip angles
    proc = subprocess.run([sys.executable, "-m", "slip_sim.cli.bag", "analyze", str(bag), "--json"],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(proc.stdout)["strides"]
    assert [r["index"] for r in rows] == [0, 1]
    for r in rows:  # tick-aligned vs exact event times: within a fraction of one tick's work
        assert r["hip_work"] == pytest.approx(r["hip_work_simulator"], rel=5e-3)
        assert r["cost_of_transport"] == pytest.approx(r["hip_work"] / (75 * 9.81 * r["stride_length"]), rel=1e-9)


def test_bag_opens_in_the_independent_mcap_reader(recorded: Callable[[str], Path]) -> None:
    from mcap_ros2.reader import read_ros2_messages

    bag = recorded("mcap")
    (mcap_file,) = bag.glob("*.mcap")
    topics: dict[str, int] = {}
    for message in read_ros2_messages(str(mcap_file)):
        topics[message.channel.topic] = topics.get(message.channel.topic, 0) + 1
        if message.channel.topic == "/slip/joint_states":
            assert list(message.ros_msg.name) == list(wire.STATE_NAMES)
    with AnyReader([bag]) as reader:
        assert topics == {c.topic: c.msgcount for c in reader.connections if c.msgcount}


@pytest.mark.parametrize("content", ["", "garbage: [", "rosbag2_bagfile_information: {version: 9}"])
def test_bad_bags_give_one_line(tmp_path: Path, content: str) -> None:
    bag = tmp_path / "bad"
    bag.mkdir()
    (bag / "metadata.yaml").write_text(content)
    for target in (bag, tmp_path / "missing"):
        proc = subprocess.run([sys.executable, "-m", "slip_sim.cli.bag", "info", str(target)],
                              capture_output=True, text=True, cwd=ROOT, timeout=60)
        assert proc.returncode == 2
        assert "Traceback" not in proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1


def test_analyze_recovers_the_model_eigenvalue_from_a_perturbation_series(tmp_path: Path) -> None:
    """A ROS run with a series of small perturbations: the empirical return map's max |eig| is the
    model's (config/biped.yaml: 0.915) within 0.02, and the report has the steady state and recoveries.
    The suite's longest recorded run (46 strides: eight perturbations 5 strides apart; 4 apart the fit's
    spread is 0.036), so composed (`--compose`: the same nodes, topics and bag in one process, twice as
    fast); the five-process bring-up records the lossless runs above."""
    bag = record(tmp_path, "mcap", "biped.yaml", strides=46, compose=True, extra=(
        "--perturb-at", "4", "--perturb-every", "5", "--perturb-count", "8", "--perturb-speed",
        "0.06", "--perturb-trunk-deg", "1", "--perturb-trunk-rate-deg", "6"))
    proc = subprocess.run([sys.executable, "-m", "slip_sim.cli.bag", "analyze", str(bag), "--json",
                           "--bootstrap", "100"], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    bag_eig = report["return_map"]["max_abs_eigenvalue"]
    assert report["model"]["max_abs_eigenvalue"] == pytest.approx(0.9148, abs=1e-3)
    assert bag_eig == pytest.approx(report["model"]["max_abs_eigenvalue"], abs=0.02)
    assert report["return_map"]["max_abs_eigenvalue_std"] < 0.02
    assert [r["stride"] for r in report["recoveries"]] == [4 + 5 * i for i in range(8)]
    assert report["recoveries"][0]["perturbation"]["speed"] == pytest.approx(0.06)


def test_final_layered_configuration_through_ros_recovers_like_the_model(tmp_path: Path) -> None:
    """Thesis ch. 5 through ROS: config/biped_speed_regulator_tuned.yaml (all three layers, lockstep 1 kHz,
    composed: the same nodes and bag as five processes at half the CPU) after -0.2 m/s. From the bag alone,
    `slip-bag analyze` finds the recovery within one stride of the model's (the same perturbation replayed
    on the model's stride map and measured alike), and the steady speed at the commanded speed (the speed
    regulator) within 2e-3 m/s: 40 strides (after 30 the tail is still 5e-3 short)."""
    bag = record(tmp_path, "mcap", "biped_speed_regulator_tuned.yaml", strides=40, compose=True, extra=(
        "--perturb-at", "4", "--perturb-speed", "-0.2"))
    proc = subprocess.run([sys.executable, "-m", "slip_sim.cli.bag", "analyze", str(bag), "--json",
                           "--bootstrap", "20"], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["model"]["max_abs_eigenvalue"] == pytest.approx(0.6141, abs=1e-3)
    same = report["model"]["same_estimator"]
    assert same["fell"] == ""
    [bag_recovery] = [r["recovery_strides"] for r in report["recoveries"]]
    [model_recovery] = same["recovery_strides"]
    assert bag_recovery is not None and model_recovery is not None
    assert abs(bag_recovery - model_recovery) <= 1, (bag_recovery, model_recovery)
    assert report["steady_state"]["mean"]["speed"] == pytest.approx(3.75, abs=0.1)
    tail = [r["mean_speed"] for r in report["strides"][-5:]]
    assert np.mean(tail) == pytest.approx(3.70, abs=2e-3)  # v_cmd: the speed regulator's exact tracking


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_killed_recorder_bag_is_repaired(tmp_path: Path, storage: str) -> None:
    """SIGKILL the recorder mid-run (by PID): the bag has no metadata.yaml, `info` says to repair it, and
    `slip-bag repair` recovers every complete chunk (mcap) / committed row (sqlite3) into a new bag,
    with the configuration (from /slip/run_config) and an unbroken state sequence from tick 0."""
    import os
    import signal
    import time

    from slip_control.runtime.switching import DEFAULT_LAYER_NODES
    from slip_sim.bags.writer import COMMIT_EVERY
    from slip_sim.ros import client as ros_client
    from slip_sim.ros.launch import ProcessGroup, child_environment, node_command, start_system

    from support import CONFIG, RosTestClient

    dom = domain(90)
    bag = tmp_path / "killed"
    config = CONFIG / "biped.yaml"
    env = child_environment(dom, str(tmp_path / "ros"))
    probe = RosTestClient(None, "slip_test_kill", domain=dom)
    node = probe.node
    try:
        with ProcessGroup(env, tmp_path / "logs") as group:
            start_system(group, config, ["real_time"], {"wait_for_recorder": True})
            recorder = group.start("recorder", node_command("slip_sim.nodes.recorder", parameters={
                "output": str(bag), "storage": storage, "config": str(config)}))
            client = node.create_client(ros_client.SetParameters, "/slip/switch_controller")
            assert client.wait_for_service(timeout_sec=60), group.tail("simulator")
            assert ros_client.switch(node, [DEFAULT_LAYER_NODES["real_time"]]).successful
            ros_client.pause(node, False)
            deadline = time.monotonic() + 120
            while not list(bag.glob("*.mcap" if storage == "mcap" else "*.db3")) or (
                    (bag / f"{bag.name}.{'mcap' if storage == 'mcap' else 'db3'}").stat().st_size < 3_000_000):
                assert time.monotonic() < deadline, group.tail("recorder")
                time.sleep(0.2)
            os.kill(recorder.process.pid, signal.SIGKILL)
            recorder.process.wait(timeout=10)
    finally:
        probe.close()
    assert not (bag / "metadata.yaml").exists()
    info = subprocess.run([sys.executable, "-m", "slip_sim.cli.bag", "info", str(bag)],
                          capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert info.returncode == 2 and "slip-bag repair" in info.stderr and "Traceback" not in info.stderr
    proc = subprocess.run([sys.executable, "-m", "slip_sim.cli.bag", "repair", str(bag)],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stderr
    repaired = tmp_path / "killed.repaired"
    with AnyReader([repaired]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        ticks = [t for _, t, _ in reader.messages(
            connections=[c for c in reader.connections if c.topic == "/slip/joint_states"])]
    assert ticks == [k * 1_000_000 for k in range(len(ticks))]
    written = (bag / f"{bag.name}.{'mcap' if storage == 'mcap' else 'db3'}").stat().st_size
    assert written >= 3_000_000 and len(ticks) > 2000  # > 3 MB recorded: several 1 MiB chunks / commits
    assert counts["/clock"] == counts["/slip/joint_states"]  # whole ticks: a tick cut in two is dropped
    if storage == "sqlite3":
        dropped = re.search(r"(\d+) messages of an incomplete last tick dropped", proc.stdout)
        recovered = sum(counts.values()) + (int(dropped.group(1)) if dropped else 0)
        assert recovered % COMMIT_EVERY in (0, 1)  # whole commits (+ the config message)
    metadata = (repaired / "metadata.yaml").read_text()
    assert "slip_biped.config" in metadata and "biped.yaml" in metadata


@pytest.mark.alone
def test_real_time_mode_holds_fresh_commands(tmp_path: Path) -> None:
    """mode:=real_time at 1 kHz, paced to the wall clock: the run completes without a fall, the first
    command is waited for (no safety event at the start), and the command in use is about one tick old
    (measured: median 1 ms, 99th percentile 3 ms)."""
    import numpy as np

    bag = record(tmp_path, "mcap", strides=3, extra=("--mode", "real_time", "--perturb-at", "-1"))
    with AnyReader([bag]) as reader:
        ages = np.array([reader.deserialize(raw, c.msgtype).data for c, _, raw in reader.messages(
            connections=[c for c in reader.connections if c.topic == "/slip/command_age"])])
        falls = sum(c.msgcount for c in reader.connections if c.topic == "/slip/events/fall")
        safety = sum(c.msgcount for c in reader.connections if c.topic == "/slip/events/safety")
    assert falls == 0 and safety == 0 and len(ages) > 1500
    assert np.median(ages[ages >= 0]) <= 0.005


@pytest.mark.parametrize(("config", "model"), [("trunk_slip_case_d.yaml", "trunk-slip"),
                                             ("actuated_slip.yaml", "actuated-slip")])
def test_one_leg_bags_analyse_plot_and_animate(tmp_path: Path, config: str, model: str) -> None:
    """The one-leg simulator's bag (its markers included; recorded composed) goes through every slip-bag
    command: the analysis in the model's own section coordinates, with the hip work from the recorded
    torques."""
    bag = record(tmp_path, "mcap", config, strides=4, compose=True)

    def slip_bag(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "slip_sim.cli.bag", *args], capture_output=True, text=True,
                              cwd=ROOT, timeout=300)

    analyzed = slip_bag("analyze", str(bag), "--json")
    assert analyzed.returncode == 0, analyzed.stderr
    report = json.loads(analyzed.stdout)
    assert report["run_model"] == model and len(report["strides"]) == 4
    row = report["strides"][-1]
    assert set(row["section"]) == ({"speed_mps", "velocity_angle_deg", "trunk_angle_deg", "trunk_rate_deg_s"}
                                   if model == "trunk-slip" else {"speed", "velocity_angle_deg"})
    assert row["hip_work"] == pytest.approx(row["hip_work_simulator"], rel=0.01, abs=1e-3)
    text = slip_bag("analyze", str(bag))
    assert text.returncode == 0 and f"({model}; angles in degrees" in text.stdout
    plotted = slip_bag("plot", str(bag), "--out", str(tmp_path / "plots"))
    assert plotted.returncode == 0 and (tmp_path / "plots" / "time_series.png").stat().st_size > 10_000
    gif = tmp_path / "run.gif"
    animated = slip_bag("animate", str(bag), "--out", str(gif), "--duration", "1")
    assert animated.returncode == 0, animated.stderr
    assert gif.read_bytes()[:6] == b"GIF89a"


def test_layout_errors_name_the_topic_of_the_message() -> None:
    """Biped states with a one-leg stride event: the error is about /slip/events/stride and its names;
    one-leg states: about /slip/joint_states and theirs."""
    from types import SimpleNamespace

    from slip_sim.bags.analysis import stride_table
    from slip_sim.bags.decode import JointStateLayoutError, JointStates, decode_each

    def message(names: tuple[str, ...]) -> SimpleNamespace:
        values = np.zeros(len(names))
        return SimpleNamespace(name=list(names), position=values, velocity=values, effort=values,
                               header=SimpleNamespace(stamp=SimpleNamespace(sec=0, nanosec=0)))

    one_leg = ("base_x", "base_z", "trunk_pitch", "hip", "leg_angle", "leg_length", "contact", "stride_index")
    n = len(wire.STATE_NAMES)
    states = JointStates(np.array([0, 1_000_000]), *(np.zeros((2, n)) for _ in range(3)))
    with pytest.raises(wire.WireError, match=r"^/slip/events/stride message 0: .*got \['base_x'.*'stride_index'\]"):
        stride_table([message(one_leg)], states, None)
    with pytest.raises(JointStateLayoutError, match=r"^message 3: .*got \['base_x', 'base_z', 'trunk_pitch', 'hip'"):
        decode_each([message(wire.STATE_NAMES), message(one_leg)], lambda m: m, wire.STATE_NAMES, first_index=2)


def test_the_recorder_reports_missing_ticks(tmp_path: Path) -> None:
    """Drop detection on /clock (one per tick): 0, 1, 2, 5, 6 ms -> one gap of two missing ticks."""
    from rosbags.typesys import Stores, get_typestore

    from slip_sim.bags.writer import BagRecorder

    typestore = get_typestore(Stores.ROS2_JAZZY)
    clock, time_ = typestore.types["rosgraph_msgs/msg/Clock"], typestore.types["builtin_interfaces/msg/Time"]
    with BagRecorder(tmp_path / "bag", "mcap") as recorder:
        recorder.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        for ms in (0, 1, 2, 5, 6):
            msg = clock(clock=time_(sec=0, nanosec=ms * 1_000_000))
            recorder.write("/clock", typestore.serialize_cdr(msg, "rosgraph_msgs/msg/Clock"))
        assert (recorder.clock_step, recorder.clock_gaps, recorder.clock_missing) == (1_000_000, 1, 2)
