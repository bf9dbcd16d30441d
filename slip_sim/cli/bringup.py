"""``slip-bringup``: start the simulator and the control layers as separate OS processes, run, and
shut everything down cleanly (the run itself: :mod:`slip_sim.ros.bringup`).

Default: the biped with all three layers (config/biped_speed_regulator.yaml: real-time layer with
flight speed feedback, transition regulator, speed regulator), starting on its orbit; 30 strides,
a -0.2 m/s speed perturbation at the section ending stride 10; a per-stride table and a summary.
Trunk-SLIP and actuated-SLIP configurations run the one-leg system (:mod:`slip_sim.ros.one_leg_bringup`).
"""

from __future__ import annotations

import argparse
import math
import signal
from collections.abc import Sequence
from pathlib import Path

from slip_sim.cli.bringup_presenter import BringupPresenter
from slip_sim.cli.common import OneLineParser, fail, given_options
from slip_sim.closed_loop.registry import MODEL_SPECS
from slip_sim.config import ConfigError, config_dir, load_config
from slip_sim.ros.bringup import (
    PROG,
    Bringup,
    ExtraLayer,
    check_params_file,
    default_layers,
    model_run,
    outside_the_run,
    perturbation_schedule,
    roles_of,
)
from slip_sim.ros.bringup_events import RunWarning
from slip_sim.ros.bringup_settings import PLANTS, BringupSettings
from slip_sim.ros.launch import MAX_DOMAIN_ID
from slip_sim.ros.one_leg_bringup import ONE_LEG_ROLES
from slip_sim.ros.supervision import POLICIES, ExitPolicy

#: the options that describe the perturbation(s): one given means the user asked for them
#: ``--chain``: the layers the controller manager runs in its tick (``slip-controller-manager chain:=``), or none
CHAIN_CHOICES = ("estimator,real_time", "none")
PERTURBATION_OPTIONS = ("perturb_at", "perturb_speed", "perturb_trunk_deg", "perturb_trunk_rate_deg", "perturb_ground",
                        "perturb_count", "perturb_every")


# argparse declarations: alike in shape to the other commands' (slip-tune, sim2sim), each option its own.
def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog=PROG,
        description="Bring up the slip_biped ROS 2 system: the simulator node and the real-time, event-to-event "
        "and stride-to-stride layer nodes, each its own process, in lockstep. Prints a per-stride table.",
        epilog="Example: slip-bringup config/biped_transition.yaml --strides 20 --perturb-speed -0.5",
    )
    parser.add_argument("config", nargs="?", default=None,
                        help="model YAML: a biped (default: config/biped_speed_regulator.yaml, all three "
                        "layers), Trunk-SLIP or actuated-SLIP config")
    parser.add_argument("--strides", type=int, default=30, help="strides to run (default 30)")
    parser.add_argument("--duration", type=float, default=None, help="stop after this many sim seconds")
    parser.add_argument("--period", type=float, default=1e-3, help="control period, s (default 1e-3)")
    parser.add_argument("--mode", choices=("lockstep", "real_time"), default="lockstep",
                        help="lockstep (default: wait for each tick's command, deterministic) or real_time "
                        "(paced to the wall clock, newest command held; its age is on /slip/command_age)")
    parser.add_argument("--perturb-at", type=int, default=10,
                        help="apply the perturbation at the section ending this stride (default 10; <0: none)")
    parser.add_argument("--perturb-speed", type=float, default=-0.2, help="speed change, m/s (default -0.2)")
    parser.add_argument("--perturb-trunk-deg", type=float, default=0.0, help="trunk angle change, deg")
    parser.add_argument("--perturb-trunk-rate-deg", type=float, default=0.0, help="trunk rate change, deg/s")
    parser.add_argument("--perturb-ground", type=float, default=0.0, metavar="M",
                        help="a step of the ground at the foot of that section, m (leg lengths in actuated-SLIP), "
                        "+ up, - down: the next touchdowns land on the new level (e.g. --perturb-speed 0 "
                        "--perturb-ground -0.1 for a hidden 10 cm drop)")
    parser.add_argument("--perturb-count", type=int, default=1,
                        help="a series of this many perturbations (default 1), --perturb-every strides apart; "
                        "perturbation i multiplies (speed, trunk, trunk rate) by the signs "
                        "(the ground step by the first) "
                        "(+,+,+), (-,+,-), (+,-,-), (-,-,+) in turn, so a series excites every direction "
                        "(what `slip-bag analyze` needs to fit a return map)")
    parser.add_argument("--perturb-every", type=int, default=8, help="strides between perturbations (default 8)")
    parser.add_argument("--on-fall", choices=("stop", "reset"), default="stop",
                        help="after a fall: stop the run (default; exit code 1) or reset to the initial state "
                        "and go on (falls are counted in the summary)")
    parser.add_argument("--layers", default=None,
                        help="comma list of layers to activate: real_time,event,stride (default: those the "
                        "configuration switches on)")
    parser.add_argument("--layer", action="append", default=[], metavar="ROLE:NAME[:PARAMS_FILE]",
                        help="also start a layer node of ROLE named NAME, inactive, with the configuration's "
                        "defaults and the ROS parameter file PARAMS_FILE (a 'NAME:' or '/**:' section with "
                        "ros__parameters); repeatable. Swap it in with --switch-at or slip-switch")
    parser.add_argument("--switch-at", action="append", default=[], metavar="STRIDE:ACTIVATE[,DEACTIVATE]",
                        help="switch layers at the section ending stride STRIDE (0: before the first tick), made "
                        "by the simulator at that exact tick (reproducible); several nodes joined by +, either "
                        "side may be empty; repeatable. E.g. 10:slip_real_time_stiff,slip_real_time")
    parser.add_argument("--bag", default=None, help="record to this new bag directory (default: runs/<time>; if "
                        "the recorder is respawned it becomes a run directory of segment bags)")
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="bag storage (default mcap)")
    parser.add_argument("--no-record", action="store_true", help="do not record a bag")
    parser.add_argument("--compose", action="store_true",
                        help="run the simulator, the layer nodes and the recorder as nodes of one process on one "
                        "executor (the component-container idea): the same topics, services, switching and bags, "
                        "faster on few cores; a node that dies ends the run (no respawn). Default: a process "
                        "per node, as on a robot")
    parser.add_argument("--domain-id", type=int, default=None,
                        help="ROS domain id (default: ROS_DOMAIN_ID if set, else a fresh one for this run; printed)")
    parser.add_argument("--network", action="store_true", help="allow discovery beyond localhost")
    parser.add_argument("--log-dir", default=None, help="where node logs go (default: a temporary directory)")
    parser.add_argument("--timeout", type=float, default=30.0, help="wall seconds to wait for the nodes to come up")
    parser.add_argument("--plant", choices=PLANTS, default="sim",
                        help="sim: slip-sim is the robot (default); external: start the control side only (controller "
                        "manager, estimator, layers, recorder) for a plant of your own that publishes the hardware "
                        "topics of docs/hardware.md (a configuration with interface: hardware); mujoco: "
                        "slip-mujoco-plant is the robot, the biped in MuJoCo (docs/sim2sim.md; interface: hardware)")
    parser.add_argument("--chain", choices=CHAIN_CHOICES, default=None,
                        help="interface: hardware: 'estimator,real_time' runs the estimator and the real-time layer "
                        "inside the controller manager's tick, in memory (ros2_control's chained controllers: one "
                        "process from sensors to efforts; the event and stride layers, recorder and monitor stay "
                        "nodes on topics); 'none' (default): each in its own process. Chained, lockstep runs ~1.6x "
                        "faster (~2.4x with --compose); see docs/hardware.md for real time")
    parser.add_argument("--background-nice", type=int, default=10, metavar="N",
                        help="--mode real_time: the recorder, the stability monitor and the live view run at this "
                        "niceness (0-19; default 10, 0: as the rest), so the tick's path (the simulator, the "
                        "real-time layer or the controller manager) gets the CPU first, as a robot gives its control "
                        "loop a real-time priority; they keep up on average (a bag loses nothing)")
    parser.add_argument("--plant-timeout", type=float, default=60.0, metavar="S",
                        help="--plant external: wall s to wait for the plant's topics, and for each stride "
                        "(default 60)")
    parser.add_argument("--quiet", action="store_true", help="no per-stride table")
    parser.add_argument("--on-exit", action="append", default=[], metavar="NAME=POLICY",
                        help="what to do when the process NAME (simulator, recorder, real_time, event, stride, "
                        "estimator, stability_monitor or a --layer NAME) exits: respawn (restart it and switch it "
                        "back in if it was active; the recorder: into a new segment of the run directory, the "
                        "simulator paused meanwhile), ignore, or shutdown (end the run); repeatable. Default: "
                        "layers, estimator, monitor and recorder respawn, the simulator shuts down")
    parser.add_argument("--params-file", default=None, metavar="FILE",
                        help="a ROS 2 parameter file given to every node started (NODE: ros__parameters: ...; e.g. "
                        "config/ros/<config>.params.yaml, made by slip-params); this command's own settings "
                        "(config, period, mode) win over it")
    parser.add_argument("--foxglove", type=int, nargs="?", const=8765, default=None, metavar="PORT",
                        help="also start slip-live-view: a Foxglove WebSocket server on localhost:PORT (default "
                        "8765) streaming the stick figure, states, events, layer switches and stability; open "
                        "it in the Foxglove app with the layout config/foxglove/slip_biped.layout.json")
    parser.add_argument("--monitor", action="store_true",
                        help="also start slip-stability-monitor: the bag analysis live on /slip/stability (printed "
                        "every 10 strides and in the summary), its full report written at the end to "
                        "--monitor-json")
    parser.add_argument("--monitor-json", default=None, metavar="PATH",
                        help="where the monitor writes its report (default: LOG_DIR/stability.json)")
    parser.add_argument("--respawn-delay", type=float, default=0.5, help="s before a respawn (default 0.5)")
    parser.add_argument("--respawn-limit", type=int, default=3,
                        help="respawns per process before the run ends (default 3)")
    return parser


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt  # SIGTERM like Ctrl-C: the children are stopped and the bag is closed


def main(argv: Sequence[str] | None = None) -> int:
    signal.signal(signal.SIGTERM, _interrupt)
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        path = Path(args.config) if args.config else config_dir() / "biped_speed_regulator.yaml"
        config = load_config(path)
    except ConfigError as exc:
        fail(PROG, str(exc))
    if args.strides < 1:
        fail(PROG, f"--strides {args.strides}: must be >= 1")
    if not (math.isfinite(args.period) and 1e-5 <= args.period <= 0.1):
        fail(PROG, f"--period {args.period}: must be in [1e-5, 0.1] s")
    for item in args.on_exit:
        name, _, policy = item.partition("=")
        if not name or policy not in POLICIES:
            fail(PROG, f"--on-exit {item!r}: expected NAME=POLICY with POLICY one of {', '.join(POLICIES)}")
    try:
        ExitPolicy("respawn", args.respawn_delay, args.respawn_limit)
    except ValueError as exc:
        fail(PROG, f"--respawn-delay / --respawn-limit: {exc}")
    if args.perturb_count < 0 or args.perturb_every < 1:
        fail(PROG, f"--perturb-count {args.perturb_count} / --perturb-every {args.perturb_every}: need >= 0 / >= 1")
    for flag in ("perturb_speed", "perturb_trunk_deg", "perturb_trunk_rate_deg", "perturb_ground"):
        if not math.isfinite(getattr(args, flag)):
            fail(PROG, f"--{flag.replace('_', '-')} must be a finite number")
    if args.domain_id is not None and not 0 <= args.domain_id <= MAX_DOMAIN_ID:  # (ROS_DOMAIN_ID: checked at start)
        fail(PROG, f"--domain-id {args.domain_id}: must be in [0, {MAX_DOMAIN_ID}]")
    one_leg = MODEL_SPECS[config.model].legs == 1  # Trunk-SLIP / actuated-SLIP: only a real-time layer
    leg = MODEL_SPECS[config.model].leg_length(config.physical)
    if not abs(args.perturb_ground) < leg:
        fail(PROG, f"--perturb-ground {args.perturb_ground:g}: a step must be smaller than the leg length {leg:g}")
    if args.params_file:
        try:
            check_params_file(args.params_file, flag="--params-file")
        except ValueError as exc:
            fail(PROG, str(exc))
    if args.foxglove is not None and not 1 <= args.foxglove <= 65535:
        fail(PROG, f"--foxglove {args.foxglove}: a TCP port in [1, 65535]")
    if args.monitor_json and not args.monitor:
        fail(PROG, "--monitor-json: needs --monitor")
    if args.plant != "sim" and config.interface != "hardware":
        fail(PROG, f"--plant {args.plant}: {path.name} has interface: {config.interface}; that plant speaks "
             "the hardware topics of docs/hardware.md (use interface: hardware, e.g. config/biped_hardware.yaml)")
    if args.plant == "external":
        if not (math.isfinite(args.plant_timeout) and args.plant_timeout > 0):
            fail(PROG, f"--plant-timeout {args.plant_timeout:g}: must be a finite number of seconds > 0")
        if given_options(parser, argv, PERTURBATION_OPTIONS) or args.on_fall == "reset":
            fail(PROG, "--plant external: perturbations and --on-fall reset need the simulator's /slip/perturb and "
                 "/slip/reset (--plant sim)")
    if config.interface == "hardware" and not one_leg:
        chain = args.chain or "none"  # (measured: on 2 cores chained real time at 1 kHz falls, docs/hardware.md)
        args.chain = "" if chain == "none" else chain
        if args.chain:
            if any(x.partition(":")[0] in ("estimator", "real_time") for x in args.layer):
                fail(PROG, "--chain estimator,real_time: a --layer of role estimator or real_time would run outside "
                     "the chain; use --chain none")
            if any(x.partition("=")[0] in ("estimator", "real_time") for x in args.on_exit):
                fail(PROG, "--chain estimator,real_time: the estimator and the real-time layer are the controller "
                     "manager's (--on-exit controller_manager=...); use --chain none")
    elif args.chain not in (None, "none"):
        fail(PROG, f"--chain {args.chain}: chaining is the controller manager's (interface: hardware); "
             f"{path.name} has interface: {getattr(config, 'interface', 'truth')}")
    else:
        args.chain = ""
    if args.compose and args.plant != "sim":
        fail(PROG, f"--compose: the container composes slip-sim with the control side; --plant {args.plant} runs "
             "its plant in a process of its own (run it without --compose)")
    if args.compose and config.interface == "hardware" and not args.chain:
        fail(PROG, "--compose: with interface: hardware the estimator runs in its own loop unless it is chained into "
             "the controller manager's tick; add --chain estimator,real_time")
    if not 0 <= args.background_nice <= 19:
        fail(PROG, f"--background-nice {args.background_nice}: a niceness in [0, 19]")
    if args.compose and args.on_exit:
        fail(PROG, "--compose: one process for every node, so --on-exit policies do not apply")
    roles = ONE_LEG_ROLES if one_leg else roles_of(config)
    if one_leg:
        layers = ["real_time"] if args.layers is None else [x.strip() for x in args.layers.split(",") if x.strip()]
        bad = [x for x in layers if x not in ONE_LEG_ROLES]
        if bad:
            fail(PROG, f"--layers: {config.model} has only the real_time layer; got {bad}")
    else:
        layers = default_layers(config) if args.layers is None else [x.strip() for x in args.layers.split(",") if x]
        bad = [x for x in layers if x not in roles]
        if bad:
            fail(PROG, f"--layers: unknown layer(s) {bad}; allowed: {', '.join(roles)}")
        if args.chain and not {"estimator", "real_time"} <= set(layers):
            fail(PROG, "--chain estimator,real_time: needs the estimator and real_time layers (--layers)")
    extra, schedule = _extra_layers_and_schedule(args, roles, layers)
    asked = bool(given_options(parser, argv, PERTURBATION_OPTIONS))  # (the default one is no request)
    kind = model_run(config)  # the biped's or the one-leg models' nodes, rows, table and units
    presenter = BringupPresenter(kind, quiet=args.quiet)
    for warning in outside_the_run(args, schedule, perturbations_asked=asked):
        presenter(RunWarning(warning))
    try:
        settings = settings_of(args, path, config, layers, extra)
    except ValueError as exc:  # (the checks above come first: not reached from the command line)
        fail(PROG, str(exc))
    return Bringup(settings, presenter, kind).main()


def settings_of(args: argparse.Namespace, path: Path, config: object, layers: Sequence[str],
                extra: Sequence[ExtraLayer]) -> BringupSettings:
    """The run's settings from the checked arguments (``args.chain`` resolved)."""
    policies = {}
    for item in args.on_exit:
        name, _, policy = item.partition("=")
        policies[name] = ExitPolicy(policy, args.respawn_delay, args.respawn_limit)
    return BringupSettings(
        config_path=path.resolve(), config=config, layers=tuple(layers), extra_layers=tuple(extra),
        switch_schedule=tuple(args.switch_at), strides=args.strides, duration=args.duration, period=args.period,
        mode=args.mode,
        perturbations=() if args.plant == "external" else tuple(perturbation_schedule(args)),
        reset_after_fall=args.on_fall == "reset", record=not args.no_record,
        bag=Path(args.bag) if args.bag else None, storage=args.storage, compose=args.compose,
        domain_id=args.domain_id, network=args.network, log_dir=Path(args.log_dir) if args.log_dir else None,
        timeout=args.timeout, plant=args.plant, chain=args.chain, plant_timeout=args.plant_timeout,
        background_nice=args.background_nice,
        exit_policies=policies, respawn_delay=args.respawn_delay, respawn_limit=args.respawn_limit,
        params_file=Path(args.params_file).resolve() if args.params_file else None, foxglove_port=args.foxglove,
        monitor=args.monitor, monitor_json=Path(args.monitor_json).resolve() if args.monitor_json else None)


def _extra_layers_and_schedule(args: argparse.Namespace, roles: Sequence[str], layers: Sequence[str]) -> tuple[
        list[ExtraLayer], list[object]]:
    """The --layer nodes and the --switch-at entries, checked (one-line errors, exit 2)."""
    from slip_control.runtime.switching import DEFAULT_LAYER_NODES, ScheduledSwitch, SwitchError
    from slip_sim.nodes.sim_common import NODE_NAME

    extra: list[ExtraLayer] = []
    started = {DEFAULT_LAYER_NODES[role] for role in layers}
    for text in args.layer:
        try:
            layer = ExtraLayer.parse(text, roles)
        except ValueError as exc:
            fail(PROG, str(exc))
        if layer.name in started or layer.name == NODE_NAME:
            fail(PROG, f"--layer {text}: a node named {layer.name} is already started; choose another NAME")
        started.add(layer.name)
        extra.append(layer)
    schedule: list[object] = []
    for text in args.switch_at:
        try:
            entry = ScheduledSwitch.parse(text)
        except SwitchError as exc:
            fail(PROG, f"--switch-at: {exc}")
        unknown = sorted(set(entry.activate + entry.deactivate) - started)
        if unknown:
            fail(PROG, f"--switch-at {text}: {', '.join(unknown)} not started by this run "
                 f"(started: {', '.join(sorted(started))}; add it with --layer ROLE:NAME)")
        schedule.append(entry)
    return extra, schedule




if __name__ == "__main__":
    import sys

    sys.exit(main())
