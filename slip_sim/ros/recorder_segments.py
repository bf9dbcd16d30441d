"""The bag of a ``slip-bringup`` run whose recorder may be respawned: a killed recorder's bag becomes a
segment of a run directory (``BAG/segment_000.killed``, ``BAG/segment_001`` ...), each respawn records into
the next segment with the simulator paused until it listens, and the killed segments are repaired at the end
(each with the control ticks it lost). A recorder that dies with no respawn leaves its bag repaired as
``BAG.repaired``. What happens is told to the sink as events.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from slip_sim.ros.bringup_events import RecorderDied, SegmentRepaired, SegmentsUnrepaired, Sink
from slip_sim.ros.supervision import RunEndedError


class RecorderSegments:
    """The recording of one run: ``bag`` (a bag, or the run directory once the recorder was respawned)."""

    def __init__(self, bag: Path, recorder_command: Callable[[Path], list[str]], period: float, sink: Sink) -> None:
        self.bag = bag
        self.recorder_command = recorder_command  # (bag) -> the recorder's command
        self.period = period  # control period, s
        self.sink = sink
        self.segment = 0  # the recorder's segment of the run directory (0: one bag, never respawned)
        self.paused_at: dict[int, str] = {}  # segment -> the simulator's answer to the pause before it
        self.lost_ticks = 0  # control ticks between the segments, recorded by no recorder

    def next_segment(self, node: Any, dead: Any) -> list[str]:
        """The recorder died: pause the simulator, move what the dead one wrote aside as
        ``segment_NNN.killed`` of the run directory (the bag's path), and give the command of a recorder
        of the next segment. The run resumes once it listens (:meth:`resume`)."""
        from slip_sim.bags.reader import KILLED_SUFFIX
        from slip_sim.ros import client as ros_client

        self.paused_at[self.segment + 1] = ros_client.pause(node, True)
        run = self.bag.resolve()
        if self.segment == 0:  # the bag becomes the run directory's first segment
            moving = run.with_name(run.name + ".segment_000")
            try:
                if run.exists():
                    run.rename(moving)
                run.mkdir()
                if moving.exists():
                    moving.rename(run / f"segment_000{KILLED_SUFFIX}")
            except OSError as exc:
                raise RunEndedError(f"the recorder died and its bag {run} could not be moved aside: {exc}",
                                    "recorder") from None
        else:
            self.set_aside(run / f"segment_{self.segment:03d}")
        self.segment += 1
        return self.recorder_command(run / f"segment_{self.segment:03d}")

    @staticmethod
    def set_aside(segment: Path) -> None:
        """A killed recorder's segment -> ``segment_NNN.killed`` (repaired at the end); nothing if the
        recorder died before it made its bag."""
        from slip_sim.bags.reader import KILLED_SUFFIX

        if segment.exists():
            segment.rename(segment.with_name(segment.name + KILLED_SUFFIX))

    def resume(self, node: Any, recorder: Any, respawn: Any, timeout: float = 60.0) -> None:
        """Wait until the respawned recorder has matched every publisher (its report names its bag), then
        resume the simulator; :class:`RunEndedError` if it does not within ``timeout`` s."""
        import rclpy

        from slip_sim.ros import client as ros_client

        bag = self.recording_bag()
        deadline = time.monotonic() + timeout
        while not recorder.has_matched(node, bag=bag):
            if time.monotonic() > deadline:
                raise RunEndedError(f"the respawned recorder did not listen within {timeout:g} s", "recorder")
            rclpy.spin_once(node, timeout_sec=0.05)
        end = time.monotonic() + 0.5  # the publisher ends of those pairs match about as fast
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        ros_client.pause(node, False)
        respawn.back_at = time.monotonic()

    def recording_bag(self) -> str:
        """The bag the recorder writes now, as its matched report names it."""
        run = self.bag.resolve()
        return str(run / f"segment_{self.segment:03d}" if self.segment else run)

    def recorder_died(self) -> None:
        """The run ended because the recorder died: set its segment aside (repaired with the others by
        :meth:`finish`), or, never respawned, repair its bag."""
        if self.segment:
            self.set_aside(self.bag.resolve() / f"segment_{self.segment:03d}")
            return
        from slip_sim.bags.errors import BagError
        from slip_sim.bags.repair import repair

        try:
            self.sink(RecorderDied(repair_summary=repair(str(self.bag)).summary()))
        except BagError as exc:
            self.sink(RecorderDied(error=str(exc)))

    def finish(self) -> None:
        """After a run whose recorder was respawned: repair the killed segments and tell what each lost
        (the control ticks between its last complete tick and the next segment's first)."""
        if self.segment == 0:
            return
        from slip_sim.bags.errors import BagError
        from slip_sim.bags.reader import first_stamp
        from slip_sim.bags.repair import repair_run

        run = self.bag
        try:
            reports = repair_run(run)
        except BagError as exc:
            self.sink(SegmentsUnrepaired(str(exc)))
            return
        period_ns = float(self.period) * 1e9
        for report in reports:
            index = int(report.output.name.removeprefix("segment_"))
            following = run / f"segment_{index + 1:03d}"
            try:
                resumed = first_stamp(following, "/clock") if following.exists() else None
            except BagError:  # the following segment is unreadable too
                resumed = None
            if report.last_tick_ns is None or resumed is None:
                self.sink(SegmentRepaired(report.summary()))
                continue
            lost = max(0, round((resumed - report.last_tick_ns) / period_ns) - 1)
            self.lost_ticks += lost
            self.sink(SegmentRepaired(report.summary(), lost, following.name, report.last_tick_ns * 1e-9,
                                      resumed * 1e-9, self.paused_at.get(index + 1, "?")))
