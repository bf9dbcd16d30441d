"""A control tick's own timing, as a robot's control loop reports it: a tick starts when the loop takes
its inputs (complete: the plant's schedule drives the ticks) and its deadline is one control period later;
it is measured from then to its effort written. Counted and summarised, never absorbed:

* **latency**: wall s from the tick's start to its effort written;
* **overrun** (real time only: in lockstep a tick waits for the layers by design): a tick whose effort was
  written after its deadline (it cost the next tick's time), or never written before the next tick started
  (**dropped**: real time answers the newest tick, as a robot's loop does);
* **jitter** (real time only): how far the interval between two tick starts is from the control period
  (wall s);
* **CPU**: this process's CPU s per tick (``time.process_time``: all its threads, the middleware's too).

The clocks are injectable (tests run on fake ones)."""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

#: ticks in a summary window (1 s at 1 kHz)
WINDOW = 1000


def percentile(values: list[float], q: float) -> float:
    """The ``q``-quantile (0..1) of ``values`` by the nearest rank (nan when empty)."""
    if not values:
        return math.nan
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, max(0, math.ceil(q * len(ordered)) - 1))]


@dataclass(frozen=True)
class TimingSummary:
    """The last window's ticks (``ticks``) and the totals since the start."""

    ticks: int
    latency_p50: float  # wall s
    latency_p99: float
    latency_max: float
    jitter_p99: float  # wall s, |interval - period|
    cpu_per_tick: float  # CPU s
    overruns: int  # in the window (the dropped ones included)
    dropped: int  # in the window
    total_ticks: int
    total_overruns: int

    def values(self) -> dict[str, float]:
        """Named values, ms for times, for ``/diagnostics`` and a bench's JSON."""
        return {"ticks": float(self.ticks), "latency_p50_ms": self.latency_p50 * 1e3,
                "latency_p99_ms": self.latency_p99 * 1e3, "latency_max_ms": self.latency_max * 1e3,
                "jitter_p99_ms": self.jitter_p99 * 1e3, "cpu_per_tick_ms": self.cpu_per_tick * 1e3,
                "overruns": float(self.overruns), "dropped": float(self.dropped),
                "total_ticks": float(self.total_ticks),
                "total_overruns": float(self.total_overruns)}


@dataclass
class TickTimer:
    """:meth:`start` when a tick's inputs are complete, :meth:`written` when its effort is out."""

    period: float  # s, the control period (the deadline after a tick's start)
    clock: Callable[[], float] = time.monotonic
    cpu_clock: Callable[[], float] = time.process_time
    window: int = WINDOW
    paced: bool = True  # the ticks come on the plant's wall-clock schedule (real time): their jitter is measured
    latencies: deque[float] = field(init=False)
    jitters: deque[float] = field(init=False)
    cpu: deque[float] = field(init=False)
    overruns: deque[bool] = field(init=False)
    dropped: deque[bool] = field(init=False)
    total_ticks: int = field(init=False, default=0)
    total_overruns: int = field(init=False, default=0)
    _started: float | None = field(init=False, default=None)
    _started_cpu: float = field(init=False, default=0.0)
    _previous_start: float | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.period) and self.period > 0):
            raise ValueError(f"period={self.period}: must be a finite number > 0 (s)")
        self.latencies, self.jitters = deque(maxlen=self.window), deque(maxlen=self.window)
        self.cpu, self.overruns = deque(maxlen=self.window), deque(maxlen=self.window)
        self.dropped = deque(maxlen=self.window)

    def start(self) -> None:
        """A tick starts; the one before, if its effort was never written, is dropped."""
        if self._started is not None:
            self.drop()
        now = self.clock()
        if self.paced and self._previous_start is not None:
            self.jitters.append(abs(now - self._previous_start - self.period))
        self._previous_start = now
        self._started = now
        self._started_cpu = self.cpu_clock()

    def written(self) -> None:
        """The started tick's effort is out (no started tick: nothing)."""
        if self._started is None:
            return
        latency = self.clock() - self._started
        self.cpu.append(self.cpu_clock() - self._started_cpu)
        self._started = None
        self.latencies.append(latency)
        self._count(self.paced and latency > self.period, dropped=False)

    def drop(self) -> None:
        """The started tick gets no effort: a newer tick's inputs are in (an overrun, counted as dropped)."""
        if self._started is None:
            return
        self.cpu.append(self.cpu_clock() - self._started_cpu)
        self._started = None
        self._count(True, dropped=True)

    def _count(self, overrun: bool, dropped: bool) -> None:
        self.overruns.append(overrun)
        self.dropped.append(dropped)
        self.total_ticks += 1
        self.total_overruns += overrun

    def pause(self) -> None:
        """The plant stopped or restarted (a reset): the interval into the tick just started, if any, and
        into the next one are no jitter."""
        if self._started is not None and self.jitters and self._previous_start == self._started:
            self.jitters.pop()
        self._previous_start = None if self._started is None else self._started

    @property
    def due(self) -> bool:
        """A full window has passed since the last summary (:meth:`summary` starts a new one)."""
        return len(self.overruns) >= self.window

    def summary(self) -> TimingSummary:
        """The window's statistics; the window restarts."""
        latencies, jitters = list(self.latencies), list(self.jitters)
        s = TimingSummary(len(self.overruns), percentile(latencies, 0.5), percentile(latencies, 0.99),
                          max(latencies, default=math.nan), percentile(jitters, 0.99),
                          sum(self.cpu) / len(self.cpu) if self.cpu else math.nan, sum(self.overruns),
                          sum(self.dropped), self.total_ticks, self.total_overruns)
        for window in (self.latencies, self.jitters, self.cpu, self.overruns, self.dropped):
            window.clear()
        return s
