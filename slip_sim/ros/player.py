"""``slip-bag play``: republish a recorded run, like ``ros2 bag play``.

One rclpy node, ``slip_player``, with one publisher per bag connection (same topic, same type); it
publishes the recorded *serialized* bytes as they are, so payloads and header stamps are exactly the
originals. QoS: ``/slip/active_layers`` and ``/slip/controllers`` latched with history
(:data:`slip_msgs_py.topics.LATCHED_HISTORY`), every other topic reliable keep-last with a deep queue
(:data:`PLAY_QOS`).

Timing: message i goes out at wall time ``t0 + (t_i - bag_start) / rate`` (monotonic clock); a late
burst goes out at once, and messages are never reordered (the reader's timestamp order).

``/clock``: without ``clock=True`` the recorded ``/clock`` is not played unless ``topics`` names it
(``ros2 bag play`` publishes ``/clock`` only with ``--clock``). With ``clock=True`` the recorded
``/clock`` messages are played (our bags hold one per tick) even when ``topics`` leaves ``/clock`` out;
a bag without ``/clock`` messages gets a synthesized ``rosgraph_msgs/Clock`` = the bag time of each
played message (one per distinct time, just before the first message of that time).

Before the first message the player waits, up to ``wait_for_subscribers`` seconds in all, until every
subscription the graph shows on a played topic is matched by its publisher (and has been for a
moment): a recorder started first misses nothing of a volatile topic. Discovering the nodes already
running takes ~0.15 s here, ~2.5 s when the first exchange is missed and more than 3 s when two are
(measured, 2-core machine: a recorder then lost the first 0.2 s of a replay), so it waits at least
``settle`` seconds and, while it sees no other node at all, up to :data:`DISCOVERY_WAIT` seconds (an
empty domain costs those 6 s). When a ``slip-record`` is in the graph it also waits for the
recorder's own report that it has matched the player's publishers (:func:`recorder_covers`). A
subscriber that never matches (incompatible QoS) costs the whole wait and a warning. At the end the
player waits (up to :data:`ACK_TIMEOUT`) until the reliable subscribers have acknowledged every message, so a recorder
stopped right after the player exits has them all.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from types import FrameType
from typing import Any

import rclpy
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from slip_msgs_py import topics
from slip_msgs_py.discovery import use_discovery_profile
from slip_sim.bags.errors import BagError
from slip_sim.bags.reader import open_bag
from slip_sim.nodes.recorder import get_message
from slip_sim.nodes.recorder_watch import RECORDER_NODE, RecorderWatch
from slip_sim.progress import Progress
from slip_sim.ros.launch import DomainError, client_environment

PROG = "slip-bag play"
NODE_NAME = "slip_player"
#: every played topic but the latched ones: reliable, a deep queue so a burst is not overwritten
PLAY_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10_000,
    durability=DurabilityPolicy.VOLATILE,
)
CLOCK_TOPIC = topics.CLOCK.name
CLOCK_TYPE = topics.CLOCK.type_name
PROGRESS_PERIOD = 1.0  # wall s between progress lines
DISCOVERY_WAIT = 6.0  # wall s to wait for any other node (one missed discovery exchange: ~2.5 s, measured)
MATCH_STABLE = 0.25  # wall s the matched state must hold (the subscriber ends match our publishers too)
MATCH_GRACE = 2.0  # wall s to wait for the other played topics once one has a subscriber (a node's
# endpoints are discovered one by one)
ACK_TIMEOUT = 10.0  # wall s to wait, at the end, for the subscribers to acknowledge everything
STOP = threading.Event()  # set by SIGINT / SIGTERM while playing


@dataclass
class Selection:
    """What to play: the bag connections, and whether /clock is synthesized."""

    connections: list[Any]
    synthesize_clock: bool
    total: int  # messages in the selected connections


@dataclass
class PlayCounts:
    """What was played, for the summary line (bag times in ns, wall times monotonic s)."""

    total: int
    bag_start: int
    bag_end: int
    published: int = 0
    synthesized: int = 0
    last_time: int | None = None
    started: float | None = None  # the first message's slot
    finished: float | None = None  # after the last publish
    interrupted: bool = False

    def progress_detail(self) -> str:
        """How far the bag time has got, for the progress line."""
        last = self.bag_start if self.last_time is None else self.last_time
        return f"bag time {(last - self.bag_start) * 1e-9:.3f}/{(self.bag_end - self.bag_start) * 1e-9:.3f} s"

    def summary(self, rate: float) -> str:
        """The one-line summary printed at the end."""
        played = 0.0 if self.last_time is None else (self.last_time - self.bag_start) * 1e-9
        end = self.finished if self.finished is not None else time.monotonic()
        wall = 0.0 if self.started is None else end - self.started
        clock = f" (+{self.synthesized} synthesized /clock)" if self.synthesized else ""
        stop = ", interrupted" if self.interrupted else ""
        return (f"{PROG}: published {self.published} of {self.total} messages{clock}, "
                f"{played:.3f} s of bag time in {wall:.3f} s wall (rate {rate:g}{stop})")


def prepare(rate: float, domain_id: int | None) -> int | None:
    """Check the rate (a finite positive number) and the domain, and set this process up as a client
    (:func:`slip_sim.ros.launch.client_environment`); the domain to use. Raises :class:`BagError`."""
    if not (math.isfinite(rate) and rate > 0):
        raise BagError(f"--rate {rate}: must be a finite number > 0")
    try:
        return client_environment(domain_id)
    except DomainError as exc:
        raise BagError(str(exc)) from None


def select(reader: Any, clock: bool, wanted: list[str] | None) -> Selection:
    """The connections to play (``wanted``: topic names, None or empty = all); see the module doc."""
    by_topic = {c.topic for c in reader.connections}
    unknown = sorted(set(wanted or ()) - by_topic)
    if unknown:
        raise BagError(f"--topics: {', '.join(unknown)} not in the bag; it has {', '.join(sorted(by_topic))}")
    named = set(wanted or ())
    chosen = [c for c in reader.connections if c.topic in named or (
        not named and c.topic != CLOCK_TOPIC) or (clock and c.topic == CLOCK_TOPIC)]
    has_clock = any(c.topic == CLOCK_TOPIC and c.msgcount > 0 for c in chosen)
    return Selection(chosen, clock and not has_clock, sum(c.msgcount for c in chosen))


LATCHED_TOPICS = frozenset(t.name for t in topics.ALL_TOPICS if t.latched)


def qos_for(topic: str) -> QoSProfile:
    """Latched for the latched topics (/slip/active_layers, /slip/controllers: as the simulator publishes
    them), :data:`PLAY_QOS` otherwise."""
    return topics.LATCHED_HISTORY if topic in LATCHED_TOPICS else PLAY_QOS


#: the key of the synthesized /clock's publisher
SYNTHESIZED_CLOCK = ""


def create_publishers(node: Node, selection: Selection) -> dict[str, Publisher]:
    """One publisher per selected topic (a run directory has a connection per topic and segment, with ids
    counted per segment), plus /clock when synthesized (key :data:`SYNTHESIZED_CLOCK`)."""
    publishers: dict[str, Publisher] = {}
    for connection in selection.connections:
        if connection.topic in publishers:
            continue
        try:
            msg_type = get_message(connection.msgtype)
        except (ImportError, AttributeError, ValueError):
            raise BagError(f"{connection.topic}: message type {connection.msgtype} is not installed") from None
        publishers[connection.topic] = node.create_publisher(msg_type, connection.topic, qos_for(connection.topic))
    if selection.synthesize_clock:
        publishers[SYNTHESIZED_CLOCK] = node.create_publisher(get_message(CLOCK_TYPE), CLOCK_TOPIC, PLAY_QOS)
    return publishers


@dataclass(frozen=True)
class GraphState:
    """What the player sees: the nodes, and per publisher (topic, matched, subscriptions in the graph)."""

    nodes: tuple[tuple[str, str], ...]
    counts: tuple[tuple[str, int, int], ...]

    @staticmethod
    def of(node: Node, publishers: dict[str, Publisher]) -> GraphState:
        counts = tuple((p.topic_name, p.get_subscription_count(), node.count_subscribers(p.topic_name))
                       for p in publishers.values())
        return GraphState(tuple(sorted(node.get_node_names_and_namespaces())), counts)

    def unmatched(self) -> list[str]:
        """'topic (matched of in-graph)' for each topic with a subscription its publisher has not matched."""
        return [f"{t} ({m} of {n})" for t, m, n in sorted(self.counts) if m < n]

    def partly_subscribed(self) -> bool:
        """Some played topics have a matched subscriber and others none yet."""
        matched = [m > 0 for _, m, _ in self.counts]
        return any(matched) and not all(matched)


def recorder_covers(watch: RecorderWatch, node: Node, played: Iterable[str], graph: GraphState) -> bool:
    """No recorder in the graph, or its report says it has matched every publisher of every played topic
    it records (a recorder seen in the graph whose latched report has not arrived yet: no)."""
    if watch.matched is None:
        return not any(name == RECORDER_NODE for name, _ in graph.nodes)
    return watch.has_matched(node, played)


def await_subscribers(node: Node, publishers: dict[str, Publisher], timeout: float, settle: float,
                      recorder: RecorderWatch | None = None, spin: Callable[[], None] | None = None) -> None:
    """Wait before the first message (see the module doc): at least ``settle`` s, up to
    :data:`DISCOVERY_WAIT` s for any other node to be discovered, then until every subscription the graph
    shows on a played topic is matched and the graph (nodes, counts) has not changed for
    :data:`MATCH_STABLE` s, and, once some played topic has a subscriber, up to :data:`MATCH_GRACE` s
    for every other played topic to have one too; at most ``timeout`` s in all (0: do not wait). Warn on
    stderr about what is still unmatched then."""
    if timeout <= 0:
        return
    start = stable_since = time.monotonic()
    first_match: float | None = None
    state: GraphState | None = None
    while True:
        now = time.monotonic()
        graph = GraphState.of(node, publishers)
        missing = graph.unmatched()
        if missing or graph != state:  # a node that just appeared may not have shown its endpoints yet
            state, stable_since = graph, now
        if first_match is None and any(m > 0 for _, m, _ in graph.counts):
            first_match = now
        discovered = len(graph.nodes) > 1 or now - start >= DISCOVERY_WAIT
        partial = graph.partly_subscribed() and first_match is not None and now - first_match < MATCH_GRACE
        recorded = recorder is None or recorder_covers(recorder, node, (p.topic_name for p in publishers.values()),
                                                       graph)
        if (discovered and not missing and not partial and recorded and now - start >= settle
                and now - stable_since >= MATCH_STABLE):
            return
        if now - start >= timeout:
            if missing:
                print(f"{PROG}: warning: after {timeout:g} s not every subscriber is matched: {', '.join(missing)}",
                      file=sys.stderr, flush=True)
            return
        if STOP.is_set():
            raise KeyboardInterrupt
        if spin is not None:
            spin()  # takes the recorder's report; waits up to 0.02 s
        else:
            time.sleep(0.02)


def clock_message_factory() -> Callable[[int], Any]:
    """A function from a bag time (ns) to a rosgraph_msgs/Clock message with that stamp."""
    clock_type = get_message(CLOCK_TYPE)

    def make(timestamp: int) -> Any:
        msg = clock_type()
        msg.clock.sec, msg.clock.nanosec = divmod(timestamp, 1_000_000_000)
        return msg

    return make


def sleep_until(due: float) -> None:
    """Sleep until the monotonic time ``due`` (at once if it has passed)."""
    delay = due - time.monotonic()
    if delay > 0:
        time.sleep(delay)


def publish_all(reader: Any, selection: Selection, publishers: dict[str, Publisher], rate: float,
                counts: PlayCounts) -> None:
    """Publish every selected message at its due wall time (see the module doc), in bag order, counting
    them in ``counts``; the count and the bag time reached are shown on stderr every
    :data:`PROGRESS_PERIOD` s (one line rewritten in place on a terminal)."""
    make_clock = clock_message_factory() if selection.synthesize_clock else None
    if not selection.connections:  # AnyReader.messages(connections=[]) would read every connection
        return
    progress = Progress(PROG, selection.total, unit="messages", interval=PROGRESS_PERIOD, delay=PROGRESS_PERIOD)
    t0 = time.monotonic()
    last_clock: int | None = None
    try:
        for connection, timestamp, raw in reader.messages(connections=selection.connections):
            sleep_until(t0 + (timestamp - counts.bag_start) * 1e-9 / rate)
            if STOP.is_set():
                raise KeyboardInterrupt
            if make_clock is not None and timestamp != last_clock:
                publishers[SYNTHESIZED_CLOCK].publish(make_clock(timestamp))
                last_clock = timestamp
                counts.synthesized += 1
            publishers[connection.topic].publish(bytes(raw))
            counts.published += 1
            counts.last_time = timestamp
            progress.set(counts.published, counts.progress_detail())
    finally:
        progress.end_line()


def wait_for_acks(publishers: dict[str, Publisher], timeout: float) -> None:
    """Give the reliable subscribers up to ``timeout`` s (in all) to acknowledge what was published,
    so that a subscriber stopped right after the player exits has everything; warn if they do not."""
    deadline = time.monotonic() + timeout
    for publisher in publishers.values():
        left = deadline - time.monotonic()
        if left <= 0 or not publisher.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
            print(f"{PROG}: warning: subscribers did not acknowledge every message within {timeout:g} s",
                  file=sys.stderr, flush=True)
            return


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """While playing (main thread only): SIGTERM, like SIGINT, stops the playback cleanly. Both set
    :data:`STOP` and raise KeyboardInterrupt; the publish and wait loops also check :data:`STOP`, so a
    stop requested while inside a library call is not lost. A SIGINT the parent set to be ignored
    (``cmd &`` in a non-interactive shell) stays ignored, as with other Unix tools."""
    STOP.clear()
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum: int, frame: FrameType | None) -> None:
        STOP.set()
        raise KeyboardInterrupt

    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    for sig, handler in previous.items():
        if handler is not signal.SIG_IGN:
            signal.signal(sig, interrupt)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def play(bag: str, rate: float = 1.0, clock: bool = False, topics: list[str] | None = None,
         domain_id: int | None = None, wait_for_subscribers: float = 10.0, settle: float = 0.5) -> None:
    """Republish the messages of ``bag`` (see the module doc). ``topics``: the topics to play (None or
    empty: all); ``domain_id``: the ROS domain (None: ROS_DOMAIN_ID); ``wait_for_subscribers``,
    ``settle``: the wait for subscribers before the first message (s); discovery is localhost-only unless
    ROS_AUTOMATIC_DISCOVERY_RANGE says otherwise. A user mistake raises
    :class:`BagError`; Ctrl-C (or SIGTERM) stops the playback cleanly. Prints a summary line."""
    domain_id = prepare(rate, domain_id)
    reader = open_bag(bag)
    try:
        selection = select(reader, clock, topics)
        counts = PlayCounts(selection.total, reader.start_time, reader.end_time)
        try:
            with sigterm_as_interrupt():
                _play_on_ros(reader, selection, rate, domain_id, counts, (wait_for_subscribers, settle))
        except KeyboardInterrupt:
            counts.interrupted = True
        counts.interrupted = counts.interrupted or STOP.is_set()
        print(counts.summary(rate), flush=True)
    finally:
        reader.close()


def _play_on_ros(reader: Any, selection: Selection, rate: float, domain_id: int | None, counts: PlayCounts,
                 waits: tuple[float, float]) -> None:
    """Bring up the node on its own context, wait for subscribers, play, and always tear it down."""
    context = rclpy.Context()
    use_discovery_profile()
    rclpy.init(context=context, domain_id=domain_id, args=["--ros-args", "--disable-rosout-logs"])
    node: Node | None = None
    try:
        node = rclpy.create_node(NODE_NAME, context=context, enable_rosout=False, start_parameter_services=False)
        publishers = create_publishers(node, selection)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        await_subscribers(node, publishers, *waits, recorder=RecorderWatch(node),
                          spin=lambda: executor.spin_once(timeout_sec=0.02))
        executor.remove_node(node)
        counts.started = time.monotonic()
        publish_all(reader, selection, publishers, rate, counts)
        counts.finished = time.monotonic()
        wait_for_acks(publishers, ACK_TIMEOUT)
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
