"""What ``slip-bringup`` does when one of its node processes exits, like ros2 launch's ``respawn``: a
policy per process (``respawn`` after a delay, up to a limit; ``ignore``; ``shutdown`` the run).

The defaults: a control layer or the estimator is respawned (0.5 s delay, at most 3 times per
process) and, if it was active, re-activated through ``/slip/switch_controller`` once the simulator
lists it again; meanwhile the simulator's lockstep wait and watchdog hold the safe policy. A dead
recorder is respawned too, into a new segment of the run directory, with the simulator paused until it
listens (:meth:`~slip_sim.ros.recorder_segments.RecorderSegments.next_segment`). A dead simulator ends the
run (every other child stopped, the bag closed).

This module decides; the bring-up's :class:`~slip_sim.ros.run_supervisor.RunSupervisor` acts (with the ROS node
that calls the switch and pause services).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

from slip_sim.ros.launch import ManagedProcess, ProcessGroup

POLICIES = ("respawn", "ignore", "shutdown")
#: the processes (by their name in the process group) whose exit ends the run by default
ENDS_THE_RUN = ("simulator", "controller_manager")
#: before a process is restarted: given the dead one, returns the command to start (None: the same)
Prepare = Callable[[ManagedProcess], "Sequence[str] | None"]


@dataclass(frozen=True)
class ExitPolicy:
    policy: str = "respawn"
    delay: float = 0.5  # s before the restart
    limit: int = 3  # restarts per process name

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            raise ValueError(f"exit policy {self.policy!r}: allowed {', '.join(POLICIES)}")
        if not (0.0 <= self.delay <= 60.0):
            raise ValueError(f"respawn delay {self.delay:g} s: must be in [0, 60]")
        if not (0 <= self.limit <= 1000):
            raise ValueError(f"respawn limit {self.limit}: must be in [0, 1000]")


def default_policy(name: str, delay: float = 0.5, limit: int = 3) -> ExitPolicy:
    return ExitPolicy("shutdown" if name in ENDS_THE_RUN else "respawn", delay, limit)


class RunEndedError(RuntimeError):
    """A process exited under the ``shutdown`` policy, or beyond its respawn limit."""

    def __init__(self, message: str, name: str = "") -> None:
        super().__init__(message)
        self.name = name  # the process group name of the one that exited


@dataclass
class Respawn:
    """One restart: which process, how it had exited, and when it was back (switched in)."""

    name: str  # in the process group
    node: str  # the ROS node name
    exit_code: int
    died_at: float  # time.monotonic() when the exit was seen
    restarted_at: float = 0.0
    reactivate: bool = False  # it was active: switch it in once listed
    back_at: float | None = None  # listed again (and re-activated if it was active)
    next_try: float = 0.0  # a failed re-activation is retried from then on
    pid: int = 0  # the new process

    @property
    def downtime(self) -> float | None:
        """s from the exit seen to the node listed (and active) again."""
        return None if self.back_at is None else self.back_at - self.died_at


@dataclass
class Supervisor:
    group: ProcessGroup
    policies: Mapping[str, ExitPolicy] = field(default_factory=dict)
    delay: float = 0.5
    limit: int = 3
    respawns: list[Respawn] = field(default_factory=list)
    ignored: list[str] = field(default_factory=list)
    #: per process name, what is done before its restart (the recorder: pause, a new segment)
    prepare: Mapping[str, Prepare] = field(default_factory=dict)

    def policy(self, name: str) -> ExitPolicy:
        return self.policies.get(name) or default_policy(name, self.delay, self.limit)

    def check(self, active: Sequence[str] = ()) -> list[Respawn]:
        """Handle every child that exited since the last call; the restarts started now. ``active``:
        the node names active when last listed (those are switched back in). Raises :class:`RunEndedError`."""
        started: list[Respawn] = []
        for dead in self.group.dead():
            if dead.name in self.ignored:
                continue
            code = dead.process.returncode
            policy = self.policy(dead.name)
            if policy.policy == "ignore":
                self.ignored.append(dead.name)
                continue
            done = sum(r.name == dead.name for r in self.respawns)
            if policy.policy == "shutdown" or done >= policy.limit:
                why = "its policy is shutdown" if policy.policy == "shutdown" else f"respawned {done} times already"
                raise RunEndedError(f"node process {dead.name} exited ({code}; {why}): "
                                    f"{self.group.tail(dead.name, 3).strip()}", dead.name)
            node = node_name(dead)
            respawn = Respawn(dead.name, node, int(code), time.monotonic(), reactivate=node in active)
            command = self.prepare[dead.name](dead) if dead.name in self.prepare else None
            time.sleep(policy.delay)
            respawn.pid = self.group.restart(dead, command).process.pid
            respawn.restarted_at = time.monotonic()
            self.respawns.append(respawn)
            started.append(respawn)
        return started

    def pending(self) -> list[Respawn]:
        """Restarted processes not listed (and re-activated) yet."""
        return [r for r in self.respawns if r.back_at is None]


def node_name(process: ManagedProcess) -> str:
    """The ROS node name a child runs under (``-r __node:=NAME`` in its command), else its group name."""
    for word in process.command:
        if word.startswith("__node:="):
            return word.split(":=", 1)[1]
    return process.name
