"""The QoS profiles of the slip_biped runtime's topics (rclpy's): :mod:`slip_msgs_py.topics` names them for
each topic and re-exports them, so the topic table itself imports without rclpy."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def _reliable(depth: int, durability: DurabilityPolicy = DurabilityPolicy.VOLATILE) -> QoSProfile:
    """Reliable, keeping the last ``depth`` samples: the profiles below differ in depth and durability."""
    return QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=depth,
                      durability=durability)


#: Lockstep traffic: every message matters, keep a deep queue. The depth is also the publisher's
#: history: a reliable KEEP_LAST writer drops samples a slow reader has not acknowledged once the
#: history is full (depth 10 on /clock lost one message in a 30-stride run; 1000 lost 58 of 278,000
#: in a 400-stride soak on a heavily loaded machine), so 10,000 = 10 s of slack at 1 kHz (~3 MB).
RELIABLE = _reliable(10_000)
#: The real-time layer's view of the state: only the newest matters. In lockstep there is one state in
#: flight anyway; in real-time mode a layer that falls behind answers the newest state instead of
#: working through a backlog (with a deep queue the command age grew to the queue depth).
NEWEST_ONLY = _reliable(1)
#: Latched state (configuration, active layers): late joiners get the last sample.
LATCHED = _reliable(1, DurabilityPolicy.TRANSIENT_LOCAL)
#: Latched with history, for readers and re-publishers of every latched sample (the recorder, the
#: player): switches that go out back to back (a replayed bag) all land.
LATCHED_HISTORY = _reliable(100, DurabilityPolicy.TRANSIENT_LOCAL)
#: /clock (best-effort subscribers, depth 1, are compatible; the deep history is for the recorder).
CLOCK_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10_000)
