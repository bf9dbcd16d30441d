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

import argparse
import math
import os
import re
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Generic, TypeVar

from slip_control.runtime.switching import ESTIMATOR_ROLE, ROLES
from slip_sim.bags.topics import FALL_PREFIX
from slip_sim.config import default_output
from slip_sim.ros.supervision import ExitPolicy, RunEndedError, Supervisor
from slip_sim.shared.errors import EXIT_FAILED, EXIT_USAGE

PROG = "slip-bringup"
#: ``interface: hardware`` adds the state estimator
HARDWARE_ROLES = (*ROLES, ESTIMATOR_ROLE)
#: s a respawned layer's re-activation waits (from its restart) for the recorder to match its publishers;
#: a command the simulator uses before then is not recorded (measured: 956 ticks once, in a 1000-stride soak)
RECORDER_MATCH_WAIT = 3.0
#: the stability monitor's process (``--monitor``): respawned like a layer, but not switched (a respawned
#: one starts its analysis afresh)
MONITOR = "stability_monitor"
#: the live view's process (``--foxglove``): respawned, not switched
LIVE_VIEW = "live_view"
#: the processes off a real-time tick's path: they yield the CPU to it (``--background-nice``)
BACKGROUND = ("recorder", MONITOR, LIVE_VIEW)
#: a ROS node name (no namespace)
NODE_NAME_PATTERN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


@dataclass(frozen=True)
class ExtraLayer:
    """``--layer ROLE:NAME[:PARAMS_FILE]``: a layer node started inactive beside the default ones."""

    role: str
    name: str
    params_file: str | None = None

    @classmethod
    def parse(cls, text: str, roles: Sequence[str]) -> ExtraLayer:
        """Raises ValueError (one line) for a bad role, node name or parameter file."""
        role, _, rest = text.partition(":")
        name, _, params = rest.partition(":")
        if role not in roles:
            raise ValueError(f"--layer {text}: ROLE must be one of {', '.join(roles)} (ROLE:NAME[:PARAMS_FILE])")
        if not NODE_NAME_PATTERN.fullmatch(name):
            raise ValueError(f"--layer {text}: {name!r} is not a ROS node name (letters, digits, _)")
        if params:
            check_params_file(params, name)
        return cls(role, name, str(Path(params).resolve()) if params else None)


def check_params_file(path: str, node: str | None = None, flag: str = "--layer parameter file") -> None:
    """A ROS 2 parameter file with a ``ros__parameters`` section for ``node`` (or ``/**``; None: for any
    node); ValueError (one line, naming ``flag``) if not."""
    import yaml

    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f"{flag} {path}: {type(exc).__name__}: {str(exc).splitlines()[0]}") from None
    sections = [k for k, v in data.items() if isinstance(v, dict) and "ros__parameters" in v] if isinstance(
        data, dict) else []
    keys = [k for k in sections if node is None or k in (node, f"/{node}", "/**")]
    if not keys:
        where = f"'{node}:' (or '/**:')" if node else "node"
        found = sorted(data) if isinstance(data, dict) else []
        raise ValueError(f"{flag} {path}: no {where} section with ros__parameters (it has {found or 'none'})")


@dataclass
class StrideRow:
    index: int
    time: float
    section: list[float]
    stride_time: float
    stride_length: float
    mean_speed: float
    cot: float
    refs: tuple[float, float, float]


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


HEADER = (f"{'stride':>6} {'t[s]':>8} {'v[m/s]':>7} {'delta':>7} {'alpha':>7} {'adot':>8} {'T[s]':>6} "
          f"{'L[m]':>6} {'vavg':>6} {'CoT':>6} {'alpha_r':>7} {'phi_des':>7} {'v_des':>6}")


def format_row(r: StrideRow) -> str:
    d = math.degrees
    s = r.section
    return (f"{r.index:6d} {r.time:8.3f} {s[0]:7.4f} {d(s[1]):7.3f} {d(s[5]):7.3f} {d(s[6]):8.3f} "
            f"{r.stride_time:6.4f} {r.stride_length:6.4f} {r.mean_speed:6.4f} {r.cot:6.4f} "
            f"{d(r.refs[0]):7.3f} {d(r.refs[1]):7.3f} {r.refs[2]:6.3f}")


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


class Bringup:
    """One slip-bringup run: start the nodes (and the recorder), drive the run, print the summary.

    This is the biped's; :class:`slip_sim.ros.one_leg_bringup.SlipBringup` overrides the parts that differ for
    the one-leg models (which nodes, the stride rows and table, the texts' units)."""

    #: after sim times and speeds in the printed texts (the one-leg models print their own units once)
    TIME_UNIT = " s"
    SPEED_UNIT = " m/s"
    LENGTH_UNIT = " m"

    def __init__(self, args: argparse.Namespace, path: Path, config: Any, layers: list[str],
                 extra_layers: Sequence[ExtraLayer] = (), schedule: Sequence[str] = ()) -> None:
        self.args = args
        self.path = path.resolve()
        self.config = config
        self.layers = layers
        self.extra_layers = list(extra_layers)
        self.schedule = list(schedule)
        self.segment = 0  # the recorder's segment of the run directory (0: one bag, never respawned)
        self.paused_at: dict[int, str] = {}  # segment -> the simulator's answer to the pause before it
        self.lost_ticks = 0  # control ticks between the segments, recorded by no recorder

    def main(self) -> int:
        from slip_sim.ros.launch import DomainError, choose_domain

        args = self.args
        try:
            domain, origin = choose_domain(args.domain_id)
        except DomainError as exc:
            print(f"{PROG}: error: {exc}", file=sys.stderr)
            return EXIT_USAGE
        if not args.quiet:
            print(f"{PROG}: ROS domain id {domain} ({origin}); from another shell: "
                  f"ROS_DOMAIN_ID={domain} slip-switch --list", flush=True)
        try:
            summary = self.run(domain)
        except KeyboardInterrupt:
            print(f"{PROG}: interrupted; all nodes stopped", file=sys.stderr)
            return 130
        except PlantError as exc:
            print(f"{PROG}: error: {exc}", file=sys.stderr)
            return EXIT_USAGE
        except RuntimeError as exc:
            print(f"{PROG}: error: {exc}", file=sys.stderr)
            if isinstance(exc, RunEndedError) and exc.name == "recorder" and args.bag:
                if self.segment:  # its segment is repaired with the others (finish_segments)
                    self.set_aside(Path(args.bag).resolve() / f"segment_{self.segment:03d}")
                else:
                    self.repair_bag(args.bag)
            return EXIT_FAILED
        finally:
            self.finish_segments()
        self.print_summary(summary)
        return 1 if summary.fall else 0

    # the parts a model changes ---------------------------------------------------------------
    def start_nodes(self, group: Any) -> None:
        """Start the simulator and the layer nodes."""
        from slip_sim.ros.launch import start_system

        args = self.args
        sim_params = {"control_period": float(args.period), "wait_for_recorder": not args.no_record,
                      "mode": args.mode, **self.schedule_parameter()}
        start_system(group, self.path, self.layers, sim_params, self.params_file(), plant=self.args.plant,
                     chain=getattr(args, "chain", ""))
        self.start_extra_layers(group)
        self.start_monitor(group)

    def params_file(self) -> str | None:
        """``--params-file``: the ROS 2 parameter file every node is started with (absolute)."""
        return str(Path(self.args.params_file).resolve()) if self.args.params_file else None

    def start_monitor(self, group: Any) -> None:
        """``--monitor``: the stability monitor (stopped first with the recorder, so it drains its queues);
        ``--foxglove``: the live view."""
        from slip_sim.ros.launch import node_command

        # composed: the monitor drains while the container (the simulator, the layers, the recorder) is up
        group.stop_first = (MONITOR, "simulator") if self.args.compose else ("recorder", MONITOR)
        if self.args.monitor:
            group.start(MONITOR, node_command("slip_sim.nodes.stability_monitor", parameters={
                "config": str(self.path), "json_out": str(self.monitor_json()), "summary_every": 0}))
        if self.args.foxglove is not None:
            group.start(LIVE_VIEW, node_command("slip_sim.nodes.live_view", parameters={"port": self.args.foxglove}))
            if not self.args.quiet:
                print(f"{PROG}: live view: in the Foxglove app, open a Foxglove WebSocket connection to "
                      f"ws://localhost:{self.args.foxglove} (layout: config/foxglove/slip_biped.layout.json)",
                      flush=True)

    def monitor_json(self) -> Path:
        """Where the stability monitor writes its report."""
        if self.args.monitor_json:
            return Path(self.args.monitor_json).resolve()
        return Path(self.args.log_dir).resolve() / "stability.json"

    def layer_module(self, role: str) -> str:
        """The module of a layer node of ``role`` for this model."""
        from slip_sim.ros.launch import NODE_MODULES

        return NODE_MODULES[role]

    def schedule_parameter(self) -> dict[str, object]:
        """The simulator's ``switch_schedule`` parameter (none when nothing is scheduled)."""
        return {"switch_schedule": self.schedule} if self.schedule else {}

    def start_extra_layers(self, group: Any) -> None:
        """The ``--layer`` nodes, inactive, with the configuration's defaults and their parameter file."""
        from slip_sim.ros.launch import node_command

        for layer in self.extra_layers:
            parameters: dict[str, object] = {"config": str(self.path)}
            group.start(layer.name, node_command(self.layer_module(layer.role), name=layer.name,
                                                 parameters=parameters,
                                                 params_file=layer.params_file))

    def banner(self, reason: str, log_dir: Path) -> None:
        """What is printed once the layers are active (not with --quiet)."""
        print(f"{PROG}: {reason}; logs in {log_dir}")
        print(HEADER)

    def stride_row(self, msg: Any) -> Any:
        """The table row of a stride event message."""
        import numpy as np

        from slip_msgs_py import biped_wire as wire
        from slip_sim.models.biped import Biped

        f = wire.event_fields(msg)
        _, refs = wire.observation_from(msg)
        section = [float(v) for v in Biped.section_of(np.array(wire.state_from(msg)))]
        return StrideRow(int(f["stride_index"]), wire.stamp_ns(msg.header.stamp) * 1e-9, section,
                         f["stride_time"], f["stride_length"], f["mean_speed"],
                         f["hip_work"] / (self.model.weight * f["stride_length"]),
                         (refs.trunk_reference, refs.landing_angle, refs.desired_speed))

    def format_row(self, row: Any) -> str:
        return format_row(row)

    def resets_after_fall(self) -> bool:
        """--on-fall reset: reset the simulator after a fall and go on."""
        return bool(self.args.on_fall == "reset")

    def schedule_perturbations(self, node: Any, schedule: list[tuple[int, tuple[float, float, float, float]]],
                               done: int) -> None:
        """Hand the simulator every perturbation of ``schedule`` from stride ``done`` on (the strides this
        run had completed at the simulator's last reset, which restarted its count), each for the section
        ending its stride: the simulator applies it there however late this process runs. None after the
        last stride (warned at the start)."""
        from slip_sim.ros import client as ros_client

        for at, (d_speed, d_trunk, d_rate, d_ground) in schedule:
            if not done <= at < self.args.strides:
                continue
            answer = ros_client.perturb(node, d_speed, d_trunk, d_rate, d_ground, at_stride=at - done)
            if not self.args.quiet or not answer.successful:
                ground = f", ground step {d_ground:+g}{self.LENGTH_UNIT}" if d_ground else ""
                outcome = f"at the section ending stride {at}" if answer.successful else f"refused: {answer.reason}"
                print(f"{PROG}: perturbation d_speed={d_speed:+g}{self.SPEED_UNIT}, d_trunk={d_trunk:+g} deg, "
                      f"d_trunk_rate={d_rate:+g} deg/s{ground} {outcome}", flush=True)

    def sim_time(self, rows: list[Any]) -> float:
        return float(sum(r.stride_time for r in rows))  # = rows[-1].time without resets

    def summary_label(self) -> str:
        """Before the stride count in the summary's headline."""
        return ""

    def rtf_note(self) -> str:
        """After the real-time factor in the summary's headline."""
        return ""

    def section_text(self, row: Any) -> str:
        """The last section state in the summary."""
        return f"v={row.section[0]:.4f} m/s, alpha={math.degrees(row.section[5]):.3f} deg"

    # the shared run ---------------------------------------------------------------------------
    def run(self, domain: int) -> RunSummary[Any]:
        from slip_sim.ros.launch import Composition, ProcessGroup, child_environment

        args = self.args
        log_dir = Path(args.log_dir) if args.log_dir else Path(tempfile.mkdtemp(prefix="slip_bringup_"))
        args.log_dir = str(log_dir)
        env = child_environment(domain, str(log_dir / "ros"), args.network)
        os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_LOG_DIR")})
        if not args.network:
            os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        with ProcessGroup(env, log_dir) as group:
            if args.mode == "real_time" and getattr(args, "background_nice", 0):
                group.niceness = dict.fromkeys(BACKGROUND, args.background_nice)
            target = Composition(group) if args.compose else group
            self.start_nodes(target)
            if not args.no_record:
                bag = Path(args.bag) if args.bag else default_output(time.strftime("slip_%Y%m%d_%H%M%S"))
                if bag.exists():
                    raise RuntimeError(f"bag {bag} exists; choose a new --bag path")
                bag.parent.mkdir(parents=True, exist_ok=True)
                args.bag = str(bag)
                target.start("recorder", self.recorder_command(bag))
            if isinstance(target, Composition):
                target.launch()
            return self.drive(group, log_dir)

    def recorder_command(self, bag: Path) -> list[str]:
        from slip_sim.ros.launch import node_command

        return node_command("slip_sim.nodes.recorder", parameters={
            "output": str(bag.resolve()), "storage": self.args.storage, "config": str(self.path)})

    def next_segment(self, node: Any, dead: Any) -> list[str]:
        """The recorder died: pause the simulator, move what the dead one wrote aside as
        ``segment_NNN.killed`` of the run directory (the bag's path), and give the command of a recorder
        of the next segment. The run resumes once it listens (:meth:`resume_recording`)."""
        from slip_sim.bags.reader import KILLED_SUFFIX
        from slip_sim.ros import client as ros_client

        self.paused_at[self.segment + 1] = ros_client.pause(node, True)
        run = Path(self.args.bag).resolve()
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

    def resume_recording(self, node: Any, recorder: Any, respawn: Any, timeout: float = 60.0) -> None:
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
        run = Path(self.args.bag).resolve()
        return str(run / f"segment_{self.segment:03d}" if self.segment else run)

    def finish_segments(self) -> None:
        """After a run whose recorder was respawned: repair the killed segments and print what each lost
        (the control ticks between its last complete tick and the next segment's first)."""
        if self.segment == 0:
            return
        from slip_sim.bags.errors import BagError
        from slip_sim.bags.reader import first_stamp
        from slip_sim.bags.repair import repair_run

        run = Path(self.args.bag)
        try:
            reports = repair_run(run)
        except BagError as exc:
            print(f"{PROG}: a killed recorder segment could not be repaired: {exc}", file=sys.stderr)
            return
        period_ns = float(self.args.period) * 1e9
        for report in reports:
            index = int(report.output.name.removeprefix("segment_"))
            following = run / f"segment_{index + 1:03d}"
            try:
                resumed = first_stamp(following, "/clock") if following.exists() else None
            except BagError:  # the following segment is unreadable too
                resumed = None
            if report.last_tick_ns is None or resumed is None:
                print(f"{PROG}: recorder {report.summary()}", file=sys.stderr)
                continue
            lost = max(0, round((resumed - report.last_tick_ns) / period_ns) - 1)
            self.lost_ticks += lost
            print(f"{PROG}: recorder {report.summary()}; {lost} control ticks lost between it and "
                  f"{following.name} (t={report.last_tick_ns * 1e-9:.3f}..{resumed * 1e-9:.3f}{self.TIME_UNIT}; "
                  f"the killed recorder's unwritten last chunk and the ticks before the pause: "
                  f"{self.paused_at.get(index + 1, '?')})", file=sys.stderr)

    def drive(self, group: Any, log_dir: Path) -> RunSummary[Any]:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.signals import SignalHandlerOptions
        from sensor_msgs.msg import JointState

        from slip_control.runtime.switching import DEFAULT_LAYER_NODES
        from slip_msgs_py import biped_wire as wire
        from slip_msgs_py import topics
        from slip_msgs_py.discovery import use_discovery_profile
        from slip_sim.closed_loop import registry
        from slip_sim.nodes.recorder_watch import RecorderWatch
        from slip_sim.ros import client as ros_client

        args = self.args
        use_discovery_profile()
        # no rclpy signal handlers: SIGINT/SIGTERM raise KeyboardInterrupt here, and the context stays usable
        # to pause the simulator before the recorder drains (rclpy's handler would shut the context down)
        rclpy.init(args=["--ros-args", "--disable-rosout-logs"], signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node("slip_bringup")
        summary: RunSummary[Any] = RunSummary()
        self.model = registry.build(self.config)
        started = time.monotonic()
        try:
            deadline = time.monotonic() + args.timeout
            client = node.create_client(ros_client.SetParameters, topics.SWITCH_CONTROLLER)
            while not client.wait_for_service(timeout_sec=0.5):
                _check_alive(group, deadline)
            while not args.no_record and node.count_subscribers(topics.CLOCK.name) < 1:  # the recorder is listening
                _check_alive(group, deadline)
                time.sleep(0.1)
            if args.monitor:  # its last subscription is /slip/run_config
                while node.count_subscribers(topics.RUN_CONFIG.name) < 1:
                    _check_alive(group, deadline)
                    time.sleep(0.1)
            layer_nodes = [DEFAULT_LAYER_NODES[r] for r in self.layers] + [x.name for x in self.extra_layers]
            listing = ros_client.ControllerList(node)  # a loaded machine starts a node in seconds
            missing = listing.wait_listed(layer_nodes, max(0.0, deadline - time.monotonic()),
                                          lambda: _check_alive(group, deadline))
            listing.close()
            if missing:
                raise RuntimeError(f"the controller manager does not list the layer node(s) {missing} within "
                                   f"{args.timeout:g} s")
            result = ros_client.switch(node, [DEFAULT_LAYER_NODES[r] for r in self.layers])
            if not result.successful:
                raise RuntimeError(f"could not activate the layers: {result.reason}")
            if not args.quiet:
                self.banner(result.reason, log_dir)
                print(f"{PROG}: processes (PID): " + ", ".join(
                    f"{p.name}={p.process.pid}" for p in group.processes), flush=True)
            supervisor = Supervisor(group, self.exit_policies(), args.respawn_delay, args.respawn_limit,
                                    prepare={"recorder": lambda dead: self.next_segment(node, dead)})
            summary.respawns = supervisor.respawns
            watch = ros_client.ControllerList(node)
            recorder = RecorderWatch(node)
            pub_diag = node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name, topics.RELIABLE)

            def on_stride(msg: JointState) -> None:
                row = self.stride_row(msg)
                summary.rows.append(row)
                summary.arrivals.append(time.monotonic())
                if not args.quiet:
                    print(self.format_row(row), flush=True)

            # the fall that ends a run: the plant's (truth mode: the simulator's state is the control side's;
            # hardware: its truth), or with --plant external, which may publish no truth, the estimate's
            hardware = getattr(self.config, "interface", "truth") == "hardware"
            estimated = hardware and args.plant == "external"
            fall_topic = topics.TRUTH_EVENT_TOPICS["fall"] if hardware and not estimated else topics.FALL

            def on_fall(msg: JointState) -> None:
                names = list(msg.name)
                stride = int(msg.position[names.index("stride_index")]) if "stride_index" in names else None
                summary.fall = (("the estimate shows a fall" if estimated else "fell")
                                + f" at t={wire.stamp_ns(msg.header.stamp) * 1e-9:.3f}{self.TIME_UNIT}"
                                + (f" in stride {stride}" if stride is not None else ""))
                summary.falls += 1
                if not summary.fall_reason:  # (the simulator's /diagnostics text names the phase too)
                    summary.fall_reason = wire.fall_reason_from(msg)

            own_activation = [True]  # the first switch report answers the activation above (in the banner)

            def on_diagnostics(msg: DiagnosticArray) -> None:
                for status in msg.status:
                    if status.message.startswith(FALL_PREFIX):  # the simulator's text of the fall's reason
                        summary.fall_reason = status.message.removeprefix(FALL_PREFIX)
                    if status.name != topics.SWITCH_STATUS:
                        continue
                    summary.switches += 1
                    if own_activation[0]:
                        own_activation[0] = False
                        continue
                    if not args.quiet:
                        print(self.switch_line(status), flush=True)

            node.create_subscription(JointState, topics.STRIDE.name, on_stride, topics.RELIABLE)
            node.create_subscription(JointState, fall_topic.name, on_fall, topics.RELIABLE)
            node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS.name, on_diagnostics, topics.RELIABLE)

            def on_stability(msg: DiagnosticArray) -> None:
                for status in msg.status:
                    summary.stability = status.message
                    strides = int(dict((kv.key, kv.value) for kv in status.values).get("strides") or 0)
                    # every 10 strides; a monitor that fell behind reports several strides at once
                    if not args.quiet and strides // 10 > summary.stability_strides // 10:
                        print(f"{PROG}: stability monitor: {status.message}", flush=True)
                    summary.stability_strides = max(strides, summary.stability_strides)

            node.create_subscription(DiagnosticArray, topics.STABILITY.name, on_stability, topics.RELIABLE)
            external = args.plant == "external"
            schedule = [] if external else perturbation_schedule(args)
            self.schedule_perturbations(node, schedule, 0)
            if external:
                wait_for_plant(node, args.plant_timeout, lambda: _check_alive(group, math.inf))
            else:
                ros_client.pause(node, False)
            started = time.monotonic()
            while len(summary.rows) < args.strides and not summary.fall:
                rclpy.spin_once(node, timeout_sec=0.1)
                if external and time.monotonic() - (summary.arrivals[-1] if summary.arrivals else started) > \
                        args.plant_timeout:
                    raise PlantError(f"no stride from the estimator for {args.plant_timeout:g} s: the plant stopped "
                                     "publishing, or fell")
                self.supervise(node, supervisor, watch, pub_diag, recorder)
                if summary.fall and self.resets_after_fall():
                    if not args.quiet:
                        print(f"{PROG}: {summary.fall}; reset to the initial state", flush=True)
                    ros_client.reset(node)
                    self.schedule_perturbations(node, schedule, len(summary.rows))
                    summary.fall = ""
                if args.duration is not None and summary.rows and summary.rows[-1].time >= args.duration:
                    break
            summary.wall = time.monotonic() - started
            if not external:
                ros_client.pause(node, True)
            wait = time.monotonic() + (2.0 if args.monitor else 0.0)  # the monitor's status of the last stride
            while summary.stability_strides < len(summary.rows) and time.monotonic() < wait:
                rclpy.spin_once(node, timeout_sec=0.05)
        except (KeyboardInterrupt, RunEndedError):  # stop the robot first, so the recorder drains a quiet system
            if args.plant != "external":
                ros_client.pause_quietly(node)
            raise
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
        return summary

    def repair_bag(self, bag: str) -> None:
        """The recorder died (one bag, never respawned): its bag has no metadata; copy what it holds into
        ``BAG.repaired``."""
        from slip_sim.bags.errors import BagError
        from slip_sim.bags.repair import repair

        try:
            print(f"{PROG}: the recorder died; {repair(bag).summary()}", file=sys.stderr)
        except BagError as exc:
            print(f"{PROG}: the recorder died and its bag could not be repaired: {exc}", file=sys.stderr)

    def exit_policies(self) -> dict[str, ExitPolicy]:
        """``--on-exit NAME=POLICY`` (checked by the CLI), with the delay and limit of the command line."""
        policies: dict[str, ExitPolicy] = {}
        for item in self.args.on_exit:
            name, _, policy = item.partition("=")
            policies[name] = ExitPolicy(policy, self.args.respawn_delay, self.args.respawn_limit)
        return policies

    def supervise(self, node: Any, supervisor: Supervisor, watch: Any, pub_diag: Any, recorder: Any) -> None:
        """Respawn what exited (per its policy), and switch each restarted node back in once listed (a
        recorder: resume the simulator once it listens)."""
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        from slip_msgs_py.status_wire import ControllerEntry
        from slip_sim.ros import client as ros_client

        def report(level: bytes, message: str, **values: object) -> None:
            if not self.args.quiet:
                print(f"{PROG}: {message}", flush=True)
            array = DiagnosticArray()
            status = DiagnosticStatus(level=level, name="slip_biped/bringup", message=message, hardware_id=PROG)
            status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
            array.status = [status]
            pub_diag.publish(array)

        listed = {e.name: e for e in map(ControllerEntry.from_status, watch.latest or ())}
        active = [name for name, entry in listed.items() if entry.active]
        for respawn in supervisor.check(active):
            if respawn.name in (MONITOR, LIVE_VIEW):
                respawn.back_at = respawn.restarted_at
            report(DiagnosticStatus.WARN, f"node process {respawn.name} exited ({respawn.exit_code}); respawned "
                   f"as PID {respawn.pid} ({sum(r.name == respawn.name for r in supervisor.respawns)} of at most "
                   f"{supervisor.policy(respawn.name).limit})", node=respawn.node, exit_code=respawn.exit_code,
                   pid=respawn.pid)
            if respawn.name == "recorder":
                self.resume_recording(node, recorder, respawn)
                report(DiagnosticStatus.OK, f"recording again into segment_{self.segment:03d}, "
                       f"{respawn.downtime:.2f} s after the recorder exited; the run resumed",
                       node=respawn.node, downtime_s=respawn.downtime)
        for respawn in supervisor.pending():
            entry = listed.get(respawn.node)
            fresh = entry is not None and entry.alive and entry.state == "unconfigured"
            if not fresh or time.monotonic() < respawn.next_try:
                continue
            if (respawn.reactivate and not self.args.no_record and time.monotonic() < respawn.restarted_at
                    + RECORDER_MATCH_WAIT and not recorder.has_matched(node, bag=self.recording_bag())):
                continue  # its command publisher is matched by the simulator before the recorder: wait for both
            if respawn.reactivate:
                result = ros_client.switch(node, activate=[respawn.node])
                if not result.successful:
                    respawn.next_try = time.monotonic() + 1.0
                    continue
            respawn.back_at = time.monotonic()
            report(DiagnosticStatus.OK, f"{respawn.node} is back{' and active' if respawn.reactivate else ''}, "
                   f"{respawn.downtime:.2f} s after it exited", node=respawn.node, downtime_s=respawn.downtime)

    def switch_line(self, status: Any) -> str:
        """The line printed for a switch (a ``slip_biped/switch`` status on /diagnostics)."""
        from slip_msgs_py.status_wire import SwitchReport

        if not SwitchReport.is_report(status):  # a refused scheduled switch
            return f"{PROG}: {status.message}"
        report = SwitchReport.from_status(status)
        return (f"{PROG}: switch at stride {report.stride_index}, t={report.time:.3f}{self.TIME_UNIT} "
                f"({report.source}): {status.message.partition(': ')[2]}")

    def print_summary(self, summary: RunSummary[Any]) -> None:
        args = self.args
        rows = summary.rows
        if not rows:
            print(f"{PROG}: no stride completed ({summary.fall or 'stopped'})")
            return
        sim_time = self.sim_time(rows)
        last = rows[-5:]
        v_avg = sum(r.mean_speed for r in last) / len(last)
        running = ""
        if len(rows) > 2 and summary.arrivals[-1] > summary.arrivals[0]:
            steady = self.sim_time(rows[1:]) / (summary.arrivals[-1] - summary.arrivals[0])
            running = f"; {steady:.3f} from the first stride on"
        print(f"\n{PROG}: {self.summary_label()}{len(rows)} strides, {sim_time:.2f}{self.TIME_UNIT} simulated in "
              f"{summary.wall:.2f} s wall (real-time factor "
              f"{sim_time / summary.wall if summary.wall else float('nan'):.2f}{running}{self.rtf_note()})")
        print(f"  mean speed over the last {len(last)} strides: {v_avg:.4f}{self.SPEED_UNIT}; "
              f"last section {self.section_text(rows[-1])}")
        if summary.fall:
            print(f"  FALL: {summary.fall}" + (f" ({summary.fall_reason})" if summary.fall_reason else ""))
        if summary.falls and self.resets_after_fall():
            print(f"  falls: {summary.falls}, each followed by a reset to the initial state")
        for r in summary.respawns:
            back = f"back in {r.downtime:.2f} s" if r.downtime is not None else "not back"
            print(f"  respawned {r.node} (exit {r.exit_code}; {back})")
        if not args.no_record:
            print(f"  recorded to {args.bag} ({args.storage}); inspect with: slip-bag info {args.bag}")
        if args.monitor:
            written = self.monitor_json().exists()
            print(f"  stability monitor: {summary.stability or 'no stride analysed'}; its full report (that of "
                  f"slip-bag analyze --json): {self.monitor_json() if written else 'not written (see its log)'}")
        if self.segment:
            print(f"  the recorder was respawned: {self.segment + 1} segments in that run directory, read as one "
                  f"run by slip-bag; {self.lost_ticks} control ticks between them unrecorded")


SERIES_SIGNS = ((1, 1, 1), (-1, 1, -1), (1, -1, -1), (-1, -1, 1))


def perturbation_schedule(args: argparse.Namespace) -> list[tuple[int, tuple[float, float, float, float]]]:
    """(the stride at whose ending section it is applied (the bag's stride index), (d_speed m/s, d_trunk
    deg, d_trunk_rate deg/s, d_ground m)) per perturbation."""
    if args.perturb_at < 0:
        return []
    base = (args.perturb_speed, args.perturb_trunk_deg, args.perturb_trunk_rate_deg)
    schedule = []
    for i in range(args.perturb_count):
        signs = SERIES_SIGNS[i % 4]
        d_speed, d_trunk, d_rate = (b * s for b, s in zip(base, signs, strict=True))
        schedule.append((args.perturb_at + i * args.perturb_every,
                         (d_speed, d_trunk, d_rate, args.perturb_ground * signs[0])))
    return schedule


def outside_the_run(args: argparse.Namespace, schedule: Sequence[Any], perturbations_asked: bool = True) -> list[str]:
    """Warnings for requested perturbations and switches that would land after the last stride
    (``perturbations_asked=False``: the perturbation is the default one, which a shorter run just leaves out)."""
    warnings = [f"the perturbation requested at stride {at} is outside the {args.strides}-stride run (it would "
                f"come after the last stride); it is not applied (use --strides {at + 1} or more)"
                for at, _ in perturbation_schedule(args) if at >= args.strides] if perturbations_asked else []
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

