"""What ``slip-bringup`` (:mod:`slip_sim.cli.bringup`) runs: start the simulator and the control layers as
separate OS processes, run, and shut everything down cleanly.

Default: the biped with all three layers (config/biped_speed_regulator.yaml: real-time layer with
flight speed feedback, transition regulator, speed regulator), starting on its orbit; 30 strides,
a -0.2 m/s speed perturbation at the section ending stride 10; a per-stride table and a summary.
Discovery is localhost-only; the domain is ``--domain-id``, else ``ROS_DOMAIN_ID``, else a fresh one
(printed either way). Extra layer nodes (``--layer``) start inactive beside the default ones, and
scheduled switches (``--switch-at``) are made by the simulator at stride boundaries; every switch is
printed as it happens.
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Generic, Protocol, TypeVar

from slip_control.runtime.switching import ESTIMATOR_ROLE, ROLES
from slip_sim.config import default_output
from slip_sim.ros.biped_bringup import HEADER, StrideRow, format_row
from slip_sim.ros.bringup_events import (
    DomainChosen,
    Fell,
    Interrupted,
    LayersActive,
    LiveViewStarted,
    MonitorReport,
    PerturbationScheduled,
    ResetAfterFall,
    RunFailed,
    RunFinished,
    Sink,
    StrideCompleted,
    SwitchRefused,
    SwitchReported,
)
from slip_sim.ros.bringup_models import ModelRun
from slip_sim.ros.bringup_settings import (
    NODE_NAME_PATTERN,
    BringupSettings,
    ExtraLayer,
    Perturbation,
    check_params_file,
)
from slip_sim.ros.recorder_segments import RecorderSegments
from slip_sim.ros.run_supervisor import LIVE_VIEW, MONITOR, RECORDER_MATCH_WAIT, RunSupervisor
from slip_sim.ros.supervision import RunEndedError
from slip_sim.shared.errors import EXIT_FAILED, EXIT_USAGE

#: (what this module offers beside the orchestrator, from its parts)
__all__ = ["BACKGROUND", "HEADER", "LIVE_VIEW", "MONITOR", "NODE_NAME_PATTERN", "RECORDER_MATCH_WAIT", "Bringup",
           "ExtraLayer", "PlantError", "RunSummary", "StrideRow", "check_params_file", "default_layers", "format_row",
           "model_run", "outside_the_run", "perturbation_schedule", "roles_of"]

PROG = "slip-bringup"
#: the processes off a real-time tick's path: they yield the CPU to it (``--background-nice``)
BACKGROUND = ("recorder", MONITOR, LIVE_VIEW)
#: ``interface: hardware`` adds the state estimator
HARDWARE_ROLES = (*ROLES, ESTIMATOR_ROLE)

Row = TypeVar("Row")


@dataclass
class RunSummary(Generic[Row]):
    rows: list[Row] = field(default_factory=list)
    fall: str = ""
    falls: int = 0
    wall: float = 0.0
    #: wall clock (monotonic s) when each stride row arrived: the real-time factor from the first stride on
    #: leaves out the start (the recorder's matching, the first command)
    arrivals: list[float] = field(default_factory=list)
    switches: int = 0  # switch reports seen (the initial activation included)
    respawns: list[Any] = field(default_factory=list)  # supervision.Respawn, one per restart
    fall_reason: str = ""  # the simulator's text of the last fall's reason (its /diagnostics report)
    stability: str = ""  # the stability monitor's last headline (--monitor)
    stability_strides: int = 0  # and the strides it covers


def roles_of(config: object) -> tuple[str, ...]:
    """The layer roles of a biped configuration (``interface: hardware``: with the estimator)."""
    return HARDWARE_ROLES if getattr(config, "interface", "truth") == "hardware" else ROLES


def default_layers(config: object) -> list[str]:
    control = config.control  # type: ignore[attr-defined]
    layers = ["estimator", "real_time"] if roles_of(config) == HARDWARE_ROLES else ["real_time"]
    if control.transition_regulator:
        layers.append("event")
    if control.speed_regulator:
        layers.append("stride")
    return layers


def model_run(config: Any) -> ModelRun:
    """The bring-up's part for the model of ``config``, by the registry's ``legs`` (with its stride map)."""
    from slip_sim.closed_loop import registry
    from slip_sim.ros.biped_bringup import biped_run
    from slip_sim.ros.one_leg_bringup import one_leg_run

    spec = registry.spec_of(config.model)
    sim = registry.build(config)
    return one_leg_run(spec, sim) if spec.legs == 1 else biped_run(sim)


class Bringup:
    """One slip-bringup run: start the nodes (and the recorder), drive the run, and tell ``sink`` what
    happens (:mod:`slip_sim.ros.bringup_events`); never prints. What differs per model is ``kind``
    (:func:`model_run`); the supervision is :class:`~slip_sim.ros.run_supervisor.RunSupervisor`, the
    recording :class:`~slip_sim.ros.recorder_segments.RecorderSegments`."""

    def __init__(self, settings: BringupSettings, sink: Sink, kind: ModelRun | None = None) -> None:
        self.settings = settings
        self.sink = sink
        self.kind = kind or model_run(settings.config)
        self.log_dir = settings.log_dir or Path(".")  # (set by run: a temporary one if none is given)
        self.bag: Path | None = None  # the bag recorded (set by run)
        self.segments: RecorderSegments | None = None
        self.summary: RunSummary[Any] = RunSummary()

    def main(self) -> int:
        """The run; its exit code (0, 1: a fall, 2: a usage error, 130: interrupted)."""
        from slip_sim.ros.launch import DomainError, choose_domain

        try:
            domain, origin = choose_domain(self.settings.domain_id)
        except DomainError as exc:
            self.sink(RunFailed(str(exc), EXIT_USAGE))
            return EXIT_USAGE
        self.sink(DomainChosen(domain, origin))
        try:
            summary = self.run(domain)
        except KeyboardInterrupt:
            self.sink(Interrupted())
            return 130
        except PlantError as exc:
            self.sink(RunFailed(str(exc), EXIT_USAGE))
            return EXIT_USAGE
        except RuntimeError as exc:
            self.sink(RunFailed(str(exc), EXIT_FAILED))
            if isinstance(exc, RunEndedError) and exc.name == "recorder" and self.segments is not None:
                self.segments.recorder_died()
            return EXIT_FAILED
        finally:
            if self.segments is not None:
                self.segments.finish()
        self.sink(self.finished(summary))
        return 1 if summary.fall else 0

    def finished(self, summary: RunSummary[Any]) -> RunFinished:
        s = self.settings
        monitor_json = self.monitor_json() if s.monitor else None
        segments = self.segments
        return RunFinished(summary, s.reset_after_fall, self.bag if s.record else None, s.storage, monitor_json,
                           monitor_json is not None and monitor_json.exists(),
                           segments.segment if segments else 0, segments.lost_ticks if segments else 0)

    # starting ---------------------------------------------------------------------------------
    def params_file(self) -> str | None:
        """``--params-file``: the ROS 2 parameter file every node is started with (absolute)."""
        return str(self.settings.params_file) if self.settings.params_file else None

    def schedule_parameter(self) -> dict[str, object]:
        """The simulator's ``switch_schedule`` parameter (none when nothing is scheduled)."""
        return {"switch_schedule": list(self.settings.switch_schedule)} if self.settings.switch_schedule else {}

    def start_monitor(self, group: Any) -> None:
        """``--monitor``: the stability monitor (stopped first with the recorder, so it drains its queues);
        ``--foxglove``: the live view."""
        from slip_sim.ros.launch import node_command

        s = self.settings
        # composed: the monitor drains while the container (the simulator, the layers, the recorder) is up
        group.stop_first = (MONITOR, "simulator") if s.compose else ("recorder", MONITOR)
        if s.monitor:
            group.start(MONITOR, node_command("slip_sim.nodes.stability_monitor", parameters={
                "config": str(s.config_path), "json_out": str(self.monitor_json()), "summary_every": 0}))
        if s.foxglove_port is not None:
            group.start(LIVE_VIEW, node_command("slip_sim.nodes.live_view", parameters={"port": s.foxglove_port}))
            self.sink(LiveViewStarted(s.foxglove_port))

    def monitor_json(self) -> Path:
        """Where the stability monitor writes its report."""
        return self.settings.monitor_json or self.log_dir.resolve() / "stability.json"

    def start_extra_layers(self, group: Any) -> None:
        """The ``--layer`` nodes, inactive, with the configuration's defaults and their parameter file."""
        from slip_sim.ros.launch import node_command

        for layer in self.settings.extra_layers:
            parameters: dict[str, object] = {"config": str(self.settings.config_path)}
            group.start(layer.name, node_command(self.kind.layer_module(layer.role), name=layer.name,
                                                 parameters=parameters, params_file=layer.params_file))

    def recorder_command(self, bag: Path) -> list[str]:
        from slip_sim.ros.launch import node_command

        return node_command("slip_sim.nodes.recorder", parameters={
            "output": str(bag.resolve()), "storage": self.settings.storage, "config": str(self.settings.config_path)})

    def run(self, domain: int) -> RunSummary[Any]:
        from slip_sim.ros.launch import Composition, ProcessGroup, child_environment

        s = self.settings
        self.log_dir = log_dir = s.log_dir or Path(tempfile.mkdtemp(prefix="slip_bringup_"))
        env = child_environment(domain, str(log_dir / "ros"), s.network)
        os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_LOG_DIR")})
        if not s.network:
            os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        with ProcessGroup(env, log_dir) as group:
            if s.mode == "real_time" and s.background_nice:
                group.niceness = dict.fromkeys(BACKGROUND, s.background_nice)
            target = Composition(group) if s.compose else group
            self.kind.start_nodes(self, target)
            if s.record:
                bag = s.bag or default_output(time.strftime("slip_%Y%m%d_%H%M%S"))
                if bag.exists():
                    raise RuntimeError(f"bag {bag} exists; choose a new --bag path")
                bag.parent.mkdir(parents=True, exist_ok=True)
                self.bag = bag
                self.segments = RecorderSegments(bag, self.recorder_command, s.period, self.sink)
                target.start("recorder", self.recorder_command(bag))
            if isinstance(target, Composition):
                target.launch()
            return self.drive(group)

    # driving ----------------------------------------------------------------------------------
    def drive(self, group: Any) -> RunSummary[Any]:
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        from slip_msgs_py.discovery import use_discovery_profile
        from slip_sim.ros import client as ros_client

        s = self.settings
        use_discovery_profile()
        # no rclpy signal handlers: SIGINT/SIGTERM raise KeyboardInterrupt here, and the context stays usable
        # to pause the simulator before the recorder drains (rclpy's handler would shut the context down)
        rclpy.init(args=["--ros-args", "--disable-rosout-logs"], signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node("slip_bringup")
        try:
            self.wait_for_nodes(node, group)
            self.activate(node, group)
            supervisor = RunSupervisor(node, group, s.exit_policies, s.respawn_delay, s.respawn_limit, self.segments,
                                       self.sink)
            self.summary.respawns = supervisor.respawns
            RunListener(node, self.summary, self.kind, self.sink, s).subscribe()
            self.loop(node, group, supervisor)
        except (KeyboardInterrupt, RunEndedError):  # stop the robot first, so the recorder drains a quiet system
            if s.plant != "external":
                ros_client.pause_quietly(node)
            raise
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
        return self.summary

    def wait_for_nodes(self, node: Any, group: Any) -> None:
        """Until the switch service answers, the recorder and the monitor listen, and the controller manager
        lists every layer node (within ``timeout``; a child that exits meanwhile ends the run)."""
        from slip_control.runtime.switching import DEFAULT_LAYER_NODES
        from slip_msgs_py import topics
        from slip_sim.ros import client as ros_client

        s = self.settings
        deadline = time.monotonic() + s.timeout
        client = node.create_client(ros_client.SetParameters, topics.SWITCH_CONTROLLER)
        while not client.wait_for_service(timeout_sec=0.5):
            _check_alive(group, deadline)
        while s.record and node.count_subscribers(topics.CLOCK.name) < 1:  # the recorder is listening
            _check_alive(group, deadline)
            time.sleep(0.1)
        if s.monitor:  # its last subscription is /slip/run_config
            while node.count_subscribers(topics.RUN_CONFIG.name) < 1:
                _check_alive(group, deadline)
                time.sleep(0.1)
        layer_nodes = [DEFAULT_LAYER_NODES[r] for r in s.layers] + [x.name for x in s.extra_layers]
        listing = ros_client.ControllerList(node)  # a loaded machine starts a node in seconds
        missing = listing.wait_listed(layer_nodes, max(0.0, deadline - time.monotonic()),
                                      lambda: _check_alive(group, deadline))
        listing.close()
        if missing:
            raise RuntimeError(f"the controller manager does not list the layer node(s) {missing} within "
                               f"{s.timeout:g} s")

    def activate(self, node: Any, group: Any) -> None:
        """Switch the default layers in."""
        from slip_control.runtime.switching import DEFAULT_LAYER_NODES
        from slip_sim.ros import client as ros_client

        result = ros_client.switch(node, [DEFAULT_LAYER_NODES[r] for r in self.settings.layers])
        if not result.successful:
            raise RuntimeError(f"could not activate the layers: {result.reason}")
        self.sink(LayersActive(result.reason, self.log_dir,
                               tuple((p.name, p.process.pid) for p in group.processes)))

    def loop(self, node: Any, group: Any, supervisor: RunSupervisor) -> None:
        """Run the strides: perturb, resume the simulator (or wait for the external plant), spin and
        supervise until the run's end; then pause and let the monitor report the last stride."""
        import rclpy

        from slip_sim.ros import client as ros_client

        s = self.settings
        summary = self.summary
        external = s.plant == "external"
        schedule = s.perturbations  # (none with an external plant)
        self.schedule_perturbations(node, schedule, 0)
        if external:
            wait_for_plant(node, s.plant_timeout, lambda: _check_alive(group, math.inf))
        else:  # the plant's first answer: a simulator still building its plant on a loaded machine takes seconds
            ros_client.pause(node, False, timeout=max(10.0, s.timeout))
        started = time.monotonic()
        while len(summary.rows) < s.strides and not summary.fall:
            rclpy.spin_once(node, timeout_sec=0.1)
            if external and time.monotonic() - (summary.arrivals[-1] if summary.arrivals else started) > \
                    s.plant_timeout:
                raise PlantError(f"no stride from the estimator for {s.plant_timeout:g} s: the plant stopped "
                                 "publishing, or fell")
            supervisor.step()
            if summary.fall and s.reset_after_fall:
                self.sink(ResetAfterFall(summary.fall))
                ros_client.reset(node)
                self.schedule_perturbations(node, schedule, len(summary.rows))
                summary.fall = ""
            if s.duration is not None and summary.rows and summary.rows[-1].time >= s.duration:
                break
        summary.wall = time.monotonic() - started
        if not external:
            ros_client.pause(node, True)
        wait = time.monotonic() + (2.0 if s.monitor else 0.0)  # the monitor's status of the last stride
        while summary.stability_strides < len(summary.rows) and time.monotonic() < wait:
            rclpy.spin_once(node, timeout_sec=0.05)

    def schedule_perturbations(self, node: Any, schedule: Sequence[Perturbation], done: int) -> None:
        """Hand the simulator every perturbation of ``schedule`` from stride ``done`` on (the strides this
        run had completed at the simulator's last reset, which restarted its count), each for the section
        ending its stride: the simulator applies it there however late this process runs. None after the
        last stride (warned at the start)."""
        from slip_sim.ros import client as ros_client

        for p in schedule:
            if not done <= p.stride < self.settings.strides:
                continue
            answer = ros_client.perturb(node, p.d_speed, p.d_trunk, p.d_trunk_rate, p.d_ground,
                                        at_stride=p.stride - done)
            self.sink(PerturbationScheduled(p.stride, p.d_speed, p.d_trunk, p.d_trunk_rate, p.d_ground,
                                            bool(answer.successful), str(answer.reason)))


class RunListener:
    """The bring-up's subscriptions during the run: stride events (the rows), falls, switch reports and
    the stability monitor's headlines, each into the summary and an event."""

    def __init__(self, node: Any, summary: RunSummary[Any], kind: ModelRun, sink: Sink,
                 settings: BringupSettings) -> None:
        self.node = node
        self.summary = summary
        self.kind = kind
        self.sink = sink
        # the fall that ends a run: the plant's (truth mode: the simulator's state is the control side's;
        # hardware: its truth), or with --plant external, which may publish no truth, the estimate's
        self.hardware = getattr(settings.config, "interface", "truth") == "hardware"
        self.estimated = self.hardware and settings.plant == "external"
        self.own_activation = True  # the first switch report answers the bring-up's activation

    def subscribe(self) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import JointState

        from slip_msgs_py import topics

        fall_topic = topics.TRUTH_EVENT_TOPICS["fall"] if self.hardware and not self.estimated else topics.FALL
        node = self.node
        node.create_subscription(JointState, topics.STRIDE.name, self.on_stride, topics.RELIABLE)
        node.create_subscription(JointState, fall_topic.name, self.on_fall, topics.RELIABLE)
        node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS.name, self.on_diagnostics, topics.RELIABLE)
        node.create_subscription(DiagnosticArray, topics.STABILITY.name, self.on_stability, topics.RELIABLE)

    def on_stride(self, msg: Any) -> None:
        row = self.kind.stride_row(msg)
        self.summary.rows.append(row)
        self.summary.arrivals.append(time.monotonic())
        self.sink(StrideCompleted(row))

    def on_fall(self, msg: Any) -> None:
        from slip_msgs_py import biped_wire as wire

        summary = self.summary
        names = list(msg.name)
        stride = int(msg.position[names.index("stride_index")]) if "stride_index" in names else None
        summary.fall = (("the estimate shows a fall" if self.estimated else "fell")
                        + f" at t={wire.stamp_ns(msg.header.stamp) * 1e-9:.3f}{self.kind.units.time}"
                        + (f" in stride {stride}" if stride is not None else ""))
        summary.falls += 1
        if not summary.fall_reason:  # (the plant's FallReport on /diagnostics names the phase too)
            summary.fall_reason = wire.fall_reason_from(msg)
        self.sink(Fell(summary.fall, summary.fall_reason))

    def on_diagnostics(self, msg: Any) -> None:
        from slip_msgs_py import topics
        from slip_msgs_py.status_wire import FallReport, SwitchReport

        for status in msg.status:
            fall = FallReport.from_status(status)
            if fall is not None:
                self.summary.fall_reason = fall.reason
            if status.name != topics.SWITCH_STATUS:
                continue
            self.summary.switches += 1
            if self.own_activation:
                self.own_activation = False
                continue
            if not SwitchReport.is_report(status):  # a refused scheduled switch
                self.sink(SwitchRefused(status.message))
                continue
            report = SwitchReport.from_status(status)
            self.sink(SwitchReported(report.stride_index, report.time, report.source, report.summary()))

    def on_stability(self, msg: Any) -> None:
        from slip_msgs_py.status_wire import StabilityReport

        summary = self.summary
        for status in msg.status:
            report = StabilityReport.from_status(status)
            if report is None:
                continue
            summary.stability = report.headline
            self.sink(MonitorReport(report.headline, report.strides))
            summary.stability_strides = max(report.strides, summary.stability_strides)


class PerturbationOptions(Protocol):
    """The perturbation flags of ``slip-bringup`` (its parsed arguments)."""

    strides: int
    perturb_at: int
    perturb_speed: float
    perturb_trunk_deg: float
    perturb_trunk_rate_deg: float
    perturb_ground: float
    perturb_count: int
    perturb_every: int


SERIES_SIGNS = ((1, 1, 1), (-1, 1, -1), (1, -1, -1), (-1, -1, 1))


def perturbation_schedule(args: PerturbationOptions) -> list[Perturbation]:
    """The perturbations asked for, each at the stride at whose ending section it is applied (the bag's
    stride index)."""
    if args.perturb_at < 0:
        return []
    base = (args.perturb_speed, args.perturb_trunk_deg, args.perturb_trunk_rate_deg)
    schedule = []
    for i in range(args.perturb_count):
        signs = SERIES_SIGNS[i % 4]
        d_speed, d_trunk, d_rate = (b * s for b, s in zip(base, signs, strict=True))
        schedule.append(Perturbation(args.perturb_at + i * args.perturb_every, d_speed, d_trunk, d_rate,
                                     args.perturb_ground * signs[0]))
    return schedule


def outside_the_run(args: PerturbationOptions, schedule: Sequence[Any], perturbations_asked: bool = True) -> list[str]:
    """Warnings for requested perturbations and switches that would land after the last stride
    (``perturbations_asked=False``: the perturbation is the default one, which a shorter run just leaves out)."""
    late = [p.stride for p in perturbation_schedule(args) if p.stride >= args.strides] if perturbations_asked else []
    warnings = [f"the perturbation requested at stride {at} is outside the {args.strides}-stride run (it would "
                f"come after the last stride); it is not applied (use --strides {at + 1} or more)" for at in late]
    warnings += [f"the switch scheduled at stride {s.stride} is outside the {args.strides}-stride run; it is not made"
                 for s in schedule if s.stride >= args.strides]
    return warnings


class PlantError(RuntimeError):
    """``--plant external``: the plant did not appear, or stopped (one line, exit 2)."""


def plant_topics() -> list[str]:
    """What an external plant publishes: ``/clock`` and the sensor topics (docs/hardware.md)."""
    from slip_msgs_py import topics

    return [topics.CLOCK.name, *(t.name for t in topics.SENSOR_TOPICS)]


def wait_for_plant(node: Any, timeout: float, check: Any) -> None:
    """Until every one of :func:`plant_topics` has a publisher; :class:`PlantError` after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while missing := [t for t in plant_topics() if node.count_publishers(t) < 1]:
        if time.monotonic() > deadline:
            raise PlantError(f"--plant external: no plant within {timeout:g} s (no publisher of "
                             f"{', '.join(missing)}); start one that speaks docs/hardware.md's topics")
        check()
        time.sleep(0.1)


def _check_alive(group: object, deadline: float) -> None:
    dead = group.dead()  # type: ignore[attr-defined]
    if dead:
        p = dead[0]
        raise RuntimeError(f"node process {p.name} exited ({p.process.returncode}): "
                           f"{group.tail(p.name, 3).strip()}")  # type: ignore[attr-defined]
    if time.monotonic() > deadline:
        raise RuntimeError("the nodes did not come up in time (see --timeout and the logs)")

