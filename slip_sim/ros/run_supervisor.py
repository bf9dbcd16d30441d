"""The supervision of a running ``slip-bringup``: respawn what exited (per its policy,
:class:`slip_sim.ros.supervision.Supervisor` decides), switch each restarted node back in once the
controller manager lists it fresh, and a respawned recorder: resume the simulator once it listens
(:class:`slip_sim.ros.recorder_segments.RecorderSegments`). Each step is an event to the sink and a status
on /diagnostics (``slip_biped/bringup``).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

from slip_sim.ros.bringup_events import NodeBack, RecordingResumed, Respawned, Sink
from slip_sim.ros.recorder_segments import RecorderSegments
from slip_sim.ros.supervision import ExitPolicy, Respawn, Supervisor

#: s a respawned layer's re-activation waits (from its restart) for the recorder to match its publishers;
#: a command the simulator uses before then is not recorded (measured: 956 ticks once, in a 1000-stride soak)
RECORDER_MATCH_WAIT = 3.0
#: the stability monitor's process (``--monitor``): respawned like a layer, but not switched (a respawned
#: one starts its analysis afresh)
MONITOR = "stability_monitor"
#: the live view's process (``--foxglove``): respawned, not switched
LIVE_VIEW = "live_view"
#: who reports on /diagnostics
HARDWARE_ID = "slip-bringup"


class RunSupervisor:
    """Respawns and re-activations of one run, checked on every :meth:`step` of its loop."""

    def __init__(self, node: Any, group: Any, policies: Mapping[str, ExitPolicy], delay: float, limit: int,
                 segments: RecorderSegments | None, sink: Sink) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        from slip_msgs_py import topics
        from slip_sim.nodes.recorder_watch import RecorderWatch
        from slip_sim.ros import client as ros_client

        self.node = node
        self.segments = segments  # None: not recorded
        self.sink = sink
        prepare = {"recorder": lambda dead: segments.next_segment(node, dead)} if segments else {}
        self.supervisor = Supervisor(group, policies, delay, limit, prepare=prepare)
        self.watch = ros_client.ControllerList(node)
        self.recorder = RecorderWatch(node)
        self.pub_diag = node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name, topics.RELIABLE)

    @property
    def respawns(self) -> list[Respawn]:
        return self.supervisor.respawns

    def report(self, level: bytes, event: Respawned | RecordingResumed | NodeBack, **values: object) -> None:
        """Tell the sink, and /diagnostics (the event's message, ``values`` as key-values)."""
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        self.sink(event)
        array = DiagnosticArray()
        status = DiagnosticStatus(level=level, name="slip_biped/bringup", message=event.message,
                                  hardware_id=HARDWARE_ID)
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        array.status = [status]
        self.pub_diag.publish(array)

    def step(self) -> None:
        """Respawn what exited (per its policy), and switch each restarted node back in once listed (a
        recorder: resume the simulator once it listens)."""
        from diagnostic_msgs.msg import DiagnosticStatus

        from slip_msgs_py.status_wire import ControllerEntry

        supervisor = self.supervisor
        listed = {e.name: e for e in map(ControllerEntry.from_status, self.watch.latest or ())}
        active = [name for name, entry in listed.items() if entry.active]
        for respawn in supervisor.check(active):
            if respawn.name in (MONITOR, LIVE_VIEW):
                respawn.back_at = respawn.restarted_at
            count = sum(r.name == respawn.name for r in supervisor.respawns)
            self.report(DiagnosticStatus.WARN, Respawned(respawn.name, respawn.node, respawn.exit_code, respawn.pid,
                                                         count, supervisor.policy(respawn.name).limit),
                        node=respawn.node, exit_code=respawn.exit_code, pid=respawn.pid)
            if respawn.name == "recorder" and self.segments is not None:
                self.segments.resume(self.node, self.recorder, respawn)
                self.report(DiagnosticStatus.OK, RecordingResumed(respawn.node, self.segments.segment,
                                                                  float(respawn.downtime or 0.0)),
                            node=respawn.node, downtime_s=respawn.downtime)
        for respawn in supervisor.pending():
            self.switch_back(respawn, listed.get(respawn.node))

    def switch_back(self, respawn: Respawn, entry: Any) -> None:
        """Once the restarted node is listed fresh: re-activate it if it was active (after the recorder
        matched its publishers, or :data:`RECORDER_MATCH_WAIT`), and report it back."""
        from diagnostic_msgs.msg import DiagnosticStatus

        from slip_sim.ros import client as ros_client

        fresh = entry is not None and entry.alive and entry.state == "unconfigured"
        if not fresh or time.monotonic() < respawn.next_try:
            return
        if (respawn.reactivate and self.segments is not None
                and time.monotonic() < respawn.restarted_at + RECORDER_MATCH_WAIT
                and not self.recorder.has_matched(self.node, bag=self.segments.recording_bag())):
            return  # its command publisher is matched by the simulator before the recorder: wait for both
        if respawn.reactivate:
            result = ros_client.switch(self.node, activate=[respawn.node])
            if not result.successful:
                respawn.next_try = time.monotonic() + 1.0
                return
        respawn.back_at = time.monotonic()
        self.report(DiagnosticStatus.OK, NodeBack(respawn.node, respawn.reactivate, float(respawn.downtime or 0.0)),
                    node=respawn.node, downtime_s=respawn.downtime)
