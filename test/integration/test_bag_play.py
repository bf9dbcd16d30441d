"""``slip-bag play``: a recorded run, replayed into a fresh recorder (separate OS processes, own domain),
is re-recorded byte for byte: the same messages, in the same order, with the same timestamps.

One real bring-up run (five processes) is recorded once for the module; each replay test starts our
recorder as its own process, plays the bag into its domain with the CLI, stops the recorder with
SIGINT (it closes the bag) and compares the two bags with rosbags' AnyReader.

What the recorder can reproduce bounds what is compared: the timestamp of a stamped type
(JointState, Odometry, Clock, DiagnosticArray) is its header stamp, so it must be the original's
exactly; an unstamped type (MarkerArray, DiagnosticStatus) is stamped with the recorder's latest
/clock, which depends on how far the recorder had got through /clock (without --clock there is none:
0), so for those only payloads and order are compared.
``/slip/active_layers`` is latched with a history of 100 on both ends (player and recorder), so the
switches that go out back to back (same bag time) all come back.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from rosbags.highlevel import AnyReader

from slip_sim.bags.writer import STAMPED_TYPES, BagRecorder
from slip_sim.ros.launch import ProcessGroup, child_environment, node_command

from support import ROOT, RosTestClient, domain, record

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip("rclpy")

#: recorded by the re-recording recorder from the nodes themselves (not the bag), so not compared
NOT_COMPARED = {"/parameter_events", "/slip/recorder/matched", "/slip/run_config"}
RATE = "5"

Messages = dict[str, list[tuple[int, bytes]]]


@pytest.fixture(scope="module")
def original(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Recorded by five processes: a composed bag's messages from nodes of one process lack the CDR padding
    they get between processes, so it would replay equal in content, not in bytes (docs/runtime.md)."""
    return record(tmp_path_factory.mktemp("original"), "mcap", strides=2)


def read_bag(bag: Path) -> tuple[Messages, dict[str, str]]:
    """Every message per topic, in the reader's order: (timestamp, raw bytes); and the type per topic."""
    messages: Messages = {}
    with AnyReader([bag]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for connection, timestamp, raw in reader.messages():
            messages.setdefault(connection.topic, []).append((timestamp, bytes(raw)))
    return messages, types


def wait_discoverable(domain_id: int, group: ProcessGroup, timeout: float = 60.0) -> None:
    """Wait until the recorder's node and its subscriptions are visible in ``domain_id``'s graph."""
    probe = RosTestClient(group, "slip_test_probe", domain=domain_id)
    node = probe.node
    try:
        deadline = time.monotonic() + timeout
        while not ("slip_recorder" in node.get_node_names() and node.count_subscribers("/slip/joint_states")):
            assert not group.dead(), group.tail("recorder")
            assert time.monotonic() < deadline, "the recorder did not become discoverable"
            time.sleep(0.1)
    finally:
        probe.close()


def cpu_ticks(pid: int) -> int:
    """User + system CPU time of a process, in clock ticks (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])


def wait_idle(pid: int, timeout: float = 60.0, window: float = 0.5, ticks: int = 5) -> None:
    """Wait until the process has used at most ``ticks`` CPU ticks in ``window`` s (it drained its queue)."""
    deadline = time.monotonic() + timeout
    before = cpu_ticks(pid)
    while time.monotonic() < deadline:
        time.sleep(window)
        now = cpu_ticks(pid)
        if now - before <= ticks:
            return
        before = now


def replay(original: Path, tmp_path: Path, *play_args: str) -> tuple[Path, subprocess.CompletedProcess[str]]:
    """Start a recorder process in a fresh domain, play ``original`` into it with the CLI, stop the
    recorder with SIGINT; the new bag and the player's completed process."""
    domain_id = domain(120)
    env = child_environment(domain_id, str(tmp_path / "ros"))
    out = tmp_path / "replayed"
    with ProcessGroup(env, tmp_path / "logs") as group:  # stops (SIGINT, then harder) every child on exit
        recorder = group.start("recorder", node_command(
            "slip_sim.nodes.recorder", parameters={"output": str(out), "storage": "mcap"}))
        wait_discoverable(domain_id, group)
        player = subprocess.run(
            [sys.executable, "-m", "slip_sim.cli.bag", "play", str(original), "--rate", RATE,
             "--domain-id", str(domain_id), *play_args],
            capture_output=True, text=True, cwd=ROOT, env=env, timeout=180,
        )
        assert player.returncode == 0, player.stdout + player.stderr
        wait_idle(recorder.process.pid)
        group.stop_all()
        assert recorder.process.returncode == 0, group.tail("recorder")
    return out, player


def assert_replayed(orig: Messages, types: dict[str, str], again: Messages, played: set[str]) -> None:
    """Every played topic: the same payloads in the same order; stamped types: the same timestamps."""
    for topic in sorted(played):
        want, got = orig.get(topic, []), again.get(topic, [])
        assert len(got) == len(want), topic
        assert [raw for _, raw in got] == [raw for _, raw in want], topic
        if types[topic] in STAMPED_TYPES:
            assert [t for t, _ in got] == [t for t, _ in want], topic


def test_play_rerecords_every_topic_byte_for_byte(original: Path, tmp_path: Path) -> None:
    orig, types = read_bag(original)
    bag, player = replay(original, tmp_path)
    again, _ = read_bag(bag)
    assert set(again) - NOT_COMPARED, player.stdout + player.stderr
    played = set(orig) - NOT_COMPARED - {"/clock"}
    assert {"/slip/joint_states", "/slip/hip_torque_cmd", "/slip/events/stride", "/slip/markers"} <= played
    assert_replayed(orig, types, again, played)
    assert "/clock" not in again  # not played without --clock, like ros2 bag play
    total = sum(len(v) for t, v in orig.items() if t != "/clock")
    assert f"published {total} of {total} messages" in player.stdout


def test_play_with_clock_replays_the_recorded_clock(original: Path, tmp_path: Path) -> None:
    orig, types = read_bag(original)
    bag, player = replay(original, tmp_path, "--clock", "--topics", "/slip/joint_states,/slip/markers")
    again, _ = read_bag(bag)
    assert set(again) - NOT_COMPARED, player.stdout + player.stderr
    assert_replayed(orig, types, again, {"/clock", "/slip/joint_states", "/slip/markers"})
    assert set(again) - NOT_COMPARED == {"/clock", "/slip/joint_states", "/slip/markers"}
    # the markers (unstamped) are stamped with the replayed /clock as the recorder had processed it
    # (its executor takes the topics in turns, so not their original times): clock times, in order
    marker_times = [t for t, _ in again["/slip/markers"]]
    assert marker_times == sorted(marker_times) and marker_times[-1] > 0
    assert set(marker_times) <= {t for t, _ in orig["/clock"]}
    total = len(orig["/clock"]) + len(orig["/slip/joint_states"]) + len(orig["/slip/markers"])
    assert f"published {total} of {total} messages" in player.stdout


class ClockListener(RosTestClient):
    """The test client in a domain of its own, spun on a thread of its own while a player runs: every
    /clock and every JointState on one topic (raw)."""

    def __init__(self, domain_id: int, topic: str) -> None:
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState

        from slip_msgs_py import topics

        super().__init__(None, "slip_test_listener", domain=domain_id)
        self.clocks: list[int] = []
        self.raw: list[bytes] = []
        self.node.create_subscription(Clock, "/clock", self._on_clock, topics.RELIABLE)
        self.node.create_subscription(JointState, topic, self.raw.append, topics.RELIABLE, raw=True)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _on_clock(self, msg: Any) -> None:
        self.clocks.append(int(msg.clock.sec) * 1_000_000_000 + int(msg.clock.nanosec))

    def _spin(self) -> None:
        while not self.stop.is_set():
            self.spin_once()

    def wait_for(self, count: int, timeout: float = 30.0) -> None:
        deadline = time.monotonic() + timeout
        while len(self.raw) < count and time.monotonic() < deadline:
            time.sleep(0.05)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=5)
        super().close()


@pytest.fixture
def clockless_bag(original: Path, tmp_path: Path) -> Path:
    """The original's stride events and touchdowns only, without /clock (written with our BagRecorder)."""
    bag = tmp_path / "clockless"
    keep = ("/slip/events/stride", "/slip/events/touchdown")
    with AnyReader([original]) as reader, BagRecorder(bag, "mcap") as out:
        for topic in keep:
            out.add_topic(topic, "sensor_msgs/msg/JointState")
        for connection, timestamp, raw in reader.messages([c for c in reader.connections if c.topic in keep]):
            out.write(connection.topic, raw, timestamp)
    return bag


@pytest.fixture
def listener(clockless_bag: Path) -> Iterator[ClockListener]:
    listener = ClockListener(domain(125), "/slip/events/stride")
    try:
        yield listener
    finally:
        listener.close()


def test_play_in_process_synthesizes_clock(clockless_bag: Path, listener: ClockListener,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    from slip_sim.ros.player import play

    orig, _ = read_bag(clockless_bag)
    default_context_ok = rclpy.ok()
    play(str(clockless_bag), rate=10.0, clock=True, topics=["/slip/events/stride"], domain_id=domain(125))
    listener.wait_for(len(orig["/slip/events/stride"]))
    assert listener.raw == [raw for _, raw in orig["/slip/events/stride"]]
    assert listener.clocks == sorted({t for t, _ in orig["/slip/events/stride"]})  # one per message time
    assert "published 2 of 2 messages (+2 synthesized /clock)" in capsys.readouterr().out
    assert rclpy.ok() == default_context_ok  # the player used its own context, not the default one


def test_ctrl_c_stops_cleanly(original: Path, tmp_path: Path) -> None:
    """SIGINT while playing (into an empty domain): a summary marked interrupted, exit 0, no traceback."""
    env = child_environment(domain(130), str(tmp_path / "ros"))
    # A background job of a non-interactive shell (`./test.sh &`) inherits SIGINT ignored, and so would the
    # player (it keeps an ignored SIGINT ignored, as Unix tools do): give it the default disposition.
    proc = subprocess.Popen([sys.executable, "-m", "slip_sim.cli.bag", "play", str(original), "--rate", "0.2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env,
                            start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        assert proc.stderr is not None
        first = proc.stderr.readline()  # the first progress line: it is playing
        assert first.startswith("slip-bag play: ") and " messages (" in first and ", bag time " in first, first
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, out + err
    assert "Traceback" not in err
    assert "interrupted)" in out and "published" in out


@pytest.mark.parametrize("args", [["/nonexistent"], ["BAG", "--rate", "0"], ["BAG", "--rate", "inf"],
                                  ["BAG", "--topics", "/nope"], ["BAG", "--domain-id", "999"]])
def test_bad_input_gives_one_line(original: Path, args: list[str]) -> None:
    argv = [str(original) if a == "BAG" else a for a in args]
    proc = subprocess.run([sys.executable, "-m", "slip_sim.cli.bag", "play", *argv],
                          capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
