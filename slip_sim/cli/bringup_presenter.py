"""What ``slip-bringup`` prints: the orchestrator's events (:mod:`slip_sim.ros.bringup_events`) as lines.

Progress (the domain, the banner and table, perturbations, switches, supervision, the monitor's headlines)
goes to stdout, flushed line by line, and not with ``--quiet`` (a refused perturbation is printed even
then); warnings, errors and the recorder's repairs go to stderr; the summary ends stdout.
"""

from __future__ import annotations

import sys

from slip_sim.ros.bringup import PROG
from slip_sim.ros.bringup_events import (
    DomainChosen,
    Event,
    Interrupted,
    LayersActive,
    LiveViewStarted,
    MonitorReport,
    NodeBack,
    PerturbationScheduled,
    RecorderDied,
    RecordingResumed,
    ResetAfterFall,
    Respawned,
    RunFailed,
    RunFinished,
    RunWarning,
    SegmentRepaired,
    SegmentsUnrepaired,
    StrideCompleted,
    SwitchRefused,
    SwitchReported,
)
from slip_sim.ros.bringup_models import ModelRun, Units


def error_line(event: Event, units: Units) -> str | None:
    """The stderr line of an event (None: it has none)."""
    match event:
        case RunWarning(text):
            return f"{PROG}: warning: {text}"
        case RunFailed(text, _):
            return f"{PROG}: error: {text}"
        case Interrupted():
            return f"{PROG}: interrupted; all nodes stopped"
        case RecorderDied(summary, ""):
            return f"{PROG}: the recorder died; {summary}"
        case RecorderDied(_, error):
            return f"{PROG}: the recorder died and its bag could not be repaired: {error}"
        case SegmentsUnrepaired(error):
            return f"{PROG}: a killed recorder segment could not be repaired: {error}"
        case SegmentRepaired(summary, None):
            return f"{PROG}: recorder {summary}"
        case SegmentRepaired(summary, lost, following, last_tick, resumed, paused):
            return (f"{PROG}: recorder {summary}; {lost} control ticks lost between it and {following} "
                    f"(t={last_tick:.3f}..{resumed:.3f}{units.time}; the killed recorder's unwritten last chunk "
                    f"and the ticks before the pause: {paused})")
    return None


def perturbation_line(p: PerturbationScheduled, units: Units) -> str:
    ground = f", ground step {p.d_ground:+g}{units.length}" if p.d_ground else ""
    outcome = f"at the section ending stride {p.stride}" if p.successful else f"refused: {p.reason}"
    return (f"{PROG}: perturbation d_speed={p.d_speed:+g}{units.speed}, d_trunk={p.d_trunk:+g} deg, "
            f"d_trunk_rate={p.d_trunk_rate:+g} deg/s{ground} {outcome}")


def summary_lines(end: RunFinished, kind: ModelRun) -> list[str]:
    """The summary after the run (its first line after an empty one)."""
    summary, table, units = end.summary, kind.table, kind.units
    rows = summary.rows
    if not rows:
        return [f"{PROG}: no stride completed ({summary.fall or 'stopped'})"]
    sim_time = float(sum(r.stride_time for r in rows))  # = rows[-1].time without resets
    last = rows[-5:]
    v_avg = sum(r.mean_speed for r in last) / len(last)
    running = ""
    if len(rows) > 2 and summary.arrivals[-1] > summary.arrivals[0]:
        steady = float(sum(r.stride_time for r in rows[1:])) / (summary.arrivals[-1] - summary.arrivals[0])
        running = f"; {steady:.3f} from the first stride on"
    lines = [f"\n{PROG}: {table.summary_label}{len(rows)} strides, {sim_time:.2f}{units.time} simulated in "
             f"{summary.wall:.2f} s wall (real-time factor "
             f"{sim_time / summary.wall if summary.wall else float('nan'):.2f}{running}{table.rtf_note})",
             f"  mean speed over the last {len(last)} strides: {v_avg:.4f}{units.speed}; "
             f"last section {table.section_text(rows[-1])}"]
    if summary.fall:
        lines.append(f"  FALL: {summary.fall}" + (f" ({summary.fall_reason})" if summary.fall_reason else ""))
    if summary.falls and end.reset_after_fall:
        lines.append(f"  falls: {summary.falls}, each followed by a reset to the initial state")
    for r in summary.respawns:
        back = f"back in {r.downtime:.2f} s" if r.downtime is not None else "not back"
        lines.append(f"  respawned {r.node} (exit {r.exit_code}; {back})")
    if end.bag is not None:
        lines.append(f"  recorded to {end.bag} ({end.storage}); inspect with: slip-bag info {end.bag}")
    if end.monitor_json is not None:
        report = end.monitor_json if end.monitor_json_written else "not written (see its log)"
        lines.append(f"  stability monitor: {summary.stability or 'no stride analysed'}; its full report (that of "
                     f"slip-bag analyze --json): {report}")
    if end.segments:
        lines.append(f"  the recorder was respawned: {end.segments + 1} segments in that run directory, read as one "
                     f"run by slip-bag; {end.lost_ticks} control ticks between them unrecorded")
    return lines


class BringupPresenter:
    """The sink of a bring-up (:class:`slip_sim.ros.bringup.Bringup`): prints each event's lines."""

    def __init__(self, kind: ModelRun, quiet: bool = False) -> None:
        self.kind = kind
        self.quiet = quiet
        self.monitor_strides = 0  # strides covered by the monitor's last headline (one printed per 10)

    def __call__(self, event: Event) -> None:
        line = error_line(event, self.kind.units)
        if line is not None:
            print(line, file=sys.stderr)
        elif isinstance(event, RunFinished):
            print("\n".join(summary_lines(event, self.kind)))
        elif isinstance(event, PerturbationScheduled):
            if not self.quiet or not event.successful:
                print(perturbation_line(event, self.kind.units), flush=True)
        elif isinstance(event, MonitorReport):
            if not self.quiet and event.strides // 10 > self.monitor_strides // 10:  # a late monitor: several at once
                print(f"{PROG}: stability monitor: {event.headline}", flush=True)
            self.monitor_strides = max(event.strides, self.monitor_strides)
        elif not self.quiet:
            self.progress(event)

    def progress(self, event: Event) -> None:
        """The lines of the run's progress (stdout, flushed)."""
        units, table = self.kind.units, self.kind.table
        match event:
            case DomainChosen(domain, origin):
                print(f"{PROG}: ROS domain id {domain} ({origin}); from another shell: "
                      f"ROS_DOMAIN_ID={domain} slip-switch --list", flush=True)
            case LiveViewStarted(port):
                print(f"{PROG}: live view: in the Foxglove app, open a Foxglove WebSocket connection to "
                      f"ws://localhost:{port} (layout: config/foxglove/slip_biped.layout.json)", flush=True)
            case LayersActive(reason, log_dir, processes):
                for intro in table.intro(reason, log_dir):
                    print(f"{PROG}: {intro}")
                print(table.header)
                print(f"{PROG}: processes (PID): " + ", ".join(f"{name}={pid}" for name, pid in processes),
                      flush=True)
            case StrideCompleted(row):
                print(table.format_row(row), flush=True)
            case SwitchReported(stride_index, time, source, change):
                print(f"{PROG}: switch at stride {stride_index}, t={time:.3f}{units.time} ({source}): {change}",
                      flush=True)
            case SwitchRefused(text):
                print(f"{PROG}: {text}", flush=True)
            case ResetAfterFall(fall):
                print(f"{PROG}: {fall}; reset to the initial state", flush=True)
            case Respawned() | RecordingResumed() | NodeBack():
                print(f"{PROG}: {event.message}", flush=True)
