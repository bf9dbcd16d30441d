"""``slip-bringup --foxglove``: a Foxglove WebSocket client (the ``websockets`` library speaking the
Foxglove WebSocket protocol, as the Foxglove app does) subscribes to the live view of a running biped and
receives the stick figure, the states and the layer switches, each decodable as its ROS 2 message."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

from support import CONFIG, ROOT, domain

pytestmark = [pytest.mark.ros, pytest.mark.slow]

WANTED = ("/slip/markers", "/slip/joint_states", "/slip/active_layers")
ENOUGH = {"/slip/markers": 3, "/slip/joint_states": 3, "/slip/active_layers": 1}  # the last is latched: one
#: what the Foxglove app offers in the WebSocket handshake. The app is closed source since 2024
#: (github.com/foxglove/studio holds a README only); Foxglove Studio 1.x, the last open source, offered
#: "foxglove.websocket.v1" alone (@foxglove/ws-protocol's FoxgloveClient.SUPPORTED_SUBPROTOCOL), which
#: foxglove-sdk servers refuse; the current app offers "foxglove.sdk.v1", which foxglove-sdk servers and
#: foxglove_bridge 3.x require, beside "foxglove.websocket.v1" for older servers (foxglove_bridge 0.8)
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
#: offers the server is tested with: the app's; a client that also offers foxglove.sdk.v1.1 (schemas sent
#: once per connection; foxglove-sdk 0.30 prefers it when offered); Foxglove Studio 1.x's
OFFERS = {"app": SUBPROTOCOLS, "with v1.1": ["foxglove.sdk.v1.1", *SUBPROTOCOLS],
          "studio 1.x": ["foxglove.websocket.v1"]}


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


async def _receive(port: int, deadline: float, errors: list[str] | None = None) -> tuple[
        dict[str, dict[str, object]], dict[str, list[bytes]]]:
    """Connect, subscribe to :data:`WANTED` as they are advertised, collect their messages until each has
    enough (or the deadline, or the server closes): (advertised channels by topic, payloads by topic); the
    server's error statuses (such as "Unknown channel ID" for a refused subscription) go to ``errors``."""
    import websockets

    while True:
        try:
            connection = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=SUBPROTOCOLS,
                                                  max_size=None)
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.5)
    channels: dict[str, dict[str, object]] = {}
    by_subscription: dict[int, str] = {}
    received: dict[str, list[bytes]] = {topic: [] for topic in WANTED}
    async with connection:
        while time.monotonic() < deadline and not all(len(received[t]) >= n for t, n in ENOUGH.items()):
            try:
                frame = await asyncio.wait_for(connection.recv(), timeout=1.0)
            except TimeoutError:
                continue
            except websockets.ConnectionClosed:
                break
            if isinstance(frame, str):
                message = json.loads(frame)
                if message.get("op") == "status" and message.get("level") == 2 and errors is not None:
                    errors.append(str(message.get("message")))
                if message.get("op") == "advertise":
                    subscriptions = []
                    for channel in message["channels"]:
                        channels[channel["topic"]] = channel
                        if channel["topic"] in WANTED:
                            sid = len(by_subscription) + 1
                            by_subscription[sid] = channel["topic"]
                            subscriptions.append({"id": sid, "channelId": channel["id"]})
                    if subscriptions:
                        await connection.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
            elif frame[0] == 0x01:  # message data: subscription id, log time, payload
                sid, _log_time = struct.unpack_from("<IQ", frame, 1)
                received[by_subscription[sid]].append(bytes(frame[13:]))
    return channels, received


def test_the_server_takes_the_apps_subprotocols() -> None:
    """The live view's server (the node, built here) completes the handshake with what the Foxglove app
    offers, choosing foxglove.sdk.v1 (foxglove.sdk.v1.1 where offered) and sending its server info first;
    Foxglove Studio 1.x's offer alone
    (foxglove.websocket.v1) is refused with HTTP 400 (docs/runtime.md says which app it takes)."""
    import rclpy
    import websockets
    from websockets.exceptions import InvalidStatus

    from slip_sim.nodes.live_view import LiveViewNode

    async def handshake(port: int, offer: list[str]) -> tuple[str | None, str]:
        try:
            async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=offer) as connection:  # type: ignore[arg-type]
                first = json.loads(await asyncio.wait_for(connection.recv(), timeout=10))
                return connection.subprotocol, str(first.get("op"))
        except InvalidStatus as exc:
            return None, f"HTTP {exc.response.status_code}"

    rclpy.init(args=["--ros-args", "--disable-rosout-logs", "-p", "port:=0"])
    try:
        node = LiveViewNode()
        try:
            answers = {name: asyncio.run(handshake(node.server.port, offer)) for name, offer in OFFERS.items()}
        finally:
            node.stop()
            node.destroy_node()
    finally:
        rclpy.try_shutdown()
    assert answers == {"app": ("foxglove.sdk.v1", "serverInfo"), "with v1.1": ("foxglove.sdk.v1.1", "serverInfo"),
                       "studio 1.x": (None, "HTTP 400")}


def test_a_foxglove_client_receives_the_live_run(tmp_path: Path) -> None:
    from rosbags.typesys import Stores, get_typestore

    port = _free_port()
    env = {k: v for k, v in os.environ.items() if k not in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH")}
    env["ROS_DOMAIN_ID"] = str(domain(104))
    proc = subprocess.Popen(
        [sys.executable, "-m", "slip_sim.cli.bringup", str(CONFIG / "biped.yaml"), "--strides", "400", "--no-record",
         "--foxglove", str(port), "--log-dir", str(tmp_path / "logs")],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT, env=env, start_new_session=True)
    try:
        errors: list[str] = []
        channels, received = asyncio.run(_receive(port, time.monotonic() + 120, errors))
    finally:
        # SIGTERM stops bring-up like Ctrl-C, also where SIGINT is ignored (a test run started in the background)
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            out, _ = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            raise
    assert f"ws://localhost:{port}" in out, out
    assert errors == [], errors  # every subscription taken (the server starts once its channels exist)
    for topic in WANTED:
        assert channels[topic]["encoding"] == "cdr" and channels[topic]["schemaEncoding"] == "ros2msg", channels[topic]
        assert len(received[topic]) >= 1, (topic, {t: len(v) for t, v in received.items()}, out)
    store = get_typestore(Stores.ROS2_JAZZY)
    figure = store.deserialize_cdr(received["/slip/markers"][-1], "visualization_msgs/msg/MarkerArray")
    assert len(figure.markers) == 8 and figure.markers[0].ns == "slip_biped"  # trunk, legs, joints, feet, ground
    state = store.deserialize_cdr(received["/slip/joint_states"][-1], "sensor_msgs/msg/JointState")
    assert list(state.name[:3]) == ["base_x", "base_z", "trunk_pitch"] and state.velocity[0] > 1.0  # running
    layers = store.deserialize_cdr(received["/slip/active_layers"][0], "diagnostic_msgs/msg/DiagnosticStatus")
    assert "real_time" in {kv.key for kv in layers.values}
