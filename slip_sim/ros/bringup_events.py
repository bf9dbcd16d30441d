"""What a ``slip-bringup`` run reports as it goes: one frozen dataclass per kind of happening, handed to the
sink the orchestrator (:class:`slip_sim.ros.bringup.Bringup`) is given. The orchestrator never prints; the
command's presenter (:mod:`slip_sim.cli.bringup_presenter`) turns these into its lines.

The supervision events carry their one-line ``message``: the same text goes to /diagnostics
(``slip_biped/bringup``) and to the terminal. (The events look alike by shape, as small frozen dataclasses do:
one per kind, so a sink can tell them apart by type.)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class DomainChosen:
    """The ROS domain of the run and where it came from (``--domain-id``, ``ROS_DOMAIN_ID``, fresh)."""

    domain: int
    origin: str


@dataclass(frozen=True)
class LiveViewStarted:
    """``--foxglove``: the live view's WebSocket port."""

    port: int


@dataclass(frozen=True)
class LayersActive:
    """The default layers are active: the switch service's answer, the log directory, the processes."""

    reason: str
    log_dir: Path
    processes: tuple[tuple[str, int], ...]  # (process group name, PID)


@dataclass(frozen=True)
class PerturbationScheduled:
    """A perturbation handed to the simulator (or refused by it)."""

    stride: int  # applied at the section ending this stride
    d_speed: float  # model speed units
    d_trunk: float  # deg
    d_trunk_rate: float  # deg/s
    d_ground: float  # model length units
    successful: bool
    reason: str = ""


@dataclass(frozen=True)
class StrideCompleted:
    """One stride event: its table row (:class:`slip_sim.ros.bringup.StrideRow` or the one-leg row)."""

    row: Any


@dataclass(frozen=True)
class SwitchReported:
    """A switch made during the run (the simulator's switch report), not the bring-up's own activation."""

    stride_index: int
    time: float  # sim time, model units
    source: str
    change: str  # what changed, as the report says it


@dataclass(frozen=True)
class SwitchRefused:
    """A scheduled switch the simulator refused (its text)."""

    text: str


@dataclass(frozen=True)
class Fell:
    """A fall event: its description (``fell at t=...``) and the simulator's reason, if known yet."""

    description: str
    reason: str


@dataclass(frozen=True)
class ResetAfterFall:
    """``--on-fall reset``: the simulator was reset to the initial state after ``fall``."""

    fall: str


@dataclass(frozen=True)
class MonitorReport:
    """The stability monitor's headline and the strides it covers."""

    headline: str
    strides: int


@dataclass(frozen=True)
class Respawned:
    """A node process exited and was restarted (its policy: respawn)."""

    name: str  # in the process group
    node: str
    exit_code: int
    pid: int
    count: int  # restarts of that process so far, this one included
    limit: int

    @property
    def message(self) -> str:
        return (f"node process {self.name} exited ({self.exit_code}); respawned as PID {self.pid} "
                f"({self.count} of at most {self.limit})")


@dataclass(frozen=True)
class RecordingResumed:
    """The respawned recorder listens: the run resumed, recording into a new segment."""

    node: str
    segment: int
    downtime: float  # s from the exit seen

    @property
    def message(self) -> str:
        return (f"recording again into segment_{self.segment:03d}, {self.downtime:.2f} s after the recorder "
                "exited; the run resumed")


@dataclass(frozen=True)
class NodeBack:
    """A restarted node is listed again (and re-activated, if it was active)."""

    node: str
    reactivated: bool
    downtime: float

    @property
    def message(self) -> str:
        return f"{self.node} is back{' and active' if self.reactivated else ''}, {self.downtime:.2f} s after it exited"


@dataclass(frozen=True)
class RecorderDied:
    """The recorder died (one bag, never respawned): what repairing its bag gave, or why it could not."""

    repair_summary: str = ""
    error: str = ""


@dataclass(frozen=True)
class SegmentsUnrepaired:
    """The killed segments of a respawned recorder could not be repaired."""

    error: str


@dataclass(frozen=True)
class SegmentRepaired:
    """A killed recorder's segment, repaired; ``lost``: control ticks between it and the next one (None:
    unknown)."""

    summary: str
    lost: int | None = None
    following: str = ""  # the next segment's name
    last_tick: float = 0.0  # sim time of its last complete tick
    resumed: float = 0.0  # sim time of the next segment's first
    paused: str = "?"  # the simulator's answer to the pause before the next segment


@dataclass(frozen=True)
class RunWarning:
    """Something asked for that the run will not do (e.g. a perturbation after the last stride)."""

    text: str


@dataclass(frozen=True)
class RunFailed:
    """The run ended with an error (one line) and this exit code."""

    text: str
    exit_code: int


@dataclass(frozen=True)
class Interrupted:
    """Ctrl-C or SIGTERM: every node stopped."""


@dataclass(frozen=True)
class RunFinished:
    """The run's end: its summary and what the summary lines need."""

    summary: Any  # slip_sim.ros.bringup.RunSummary
    reset_after_fall: bool
    bag: Path | None  # None: not recorded
    storage: str
    monitor_json: Path | None  # None: no monitor
    monitor_json_written: bool
    segments: int  # recorder segments (0: one bag, never respawned)
    lost_ticks: int


Event = (DomainChosen | LiveViewStarted | LayersActive | PerturbationScheduled | StrideCompleted | SwitchReported
         | SwitchRefused | Fell | ResetAfterFall | MonitorReport | Respawned | RecordingResumed | NodeBack
         | RecorderDied | SegmentsUnrepaired | SegmentRepaired | RunWarning | RunFailed | Interrupted | RunFinished)
#: where the orchestrator hands its events
Sink = Callable[[Event], None]
