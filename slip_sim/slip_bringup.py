"""``slip-bringup`` for the one-leg models: ``slip-bringup config/trunk_slip_case_d.yaml --strides 10``.

:func:`slip_sim.bringup.main` hands Trunk-SLIP and actuated-SLIP configurations here: the simulator
(``slip-sim``, which runs the one-leg node for these models) and the one-leg real-time layer
(``slip-monopod-real-time``, node ``slip_real_time``), each its own process, in lockstep, plus the
recorder unless ``--no-record``. There are no event-to-event or stride-to-stride layers for these
models: ``--layers`` may name ``real_time`` or nothing (``--layers ''``: the safe policy runs, the
runner falls). Speeds (``--perturb-speed``) and times are in the model's units (dimensionless for
actuated-SLIP, like ``--period``).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from slip_sim.bringup import PROG, _check_alive, perturbation_schedule
from slip_sim.cli_common import EXIT_FAILED, fail
from slip_sim.config import ModelConfig
from slip_sim.models import registry


@dataclass
class SlipStrideRow:
    index: int
    time: float
    section: dict[str, float]  # user units (registry.to_user)
    stride_time: float
    stride_length: float
    mean_speed: float
    hip_work: float
    cot: float


@dataclass
class SlipRunSummary:
    rows: list[SlipStrideRow] = field(default_factory=list)
    fall: str = ""
    wall: float = 0.0


def header(names: tuple[str, ...]) -> str:
    return (f"{'stride':>6} {'t':>8} " + " ".join(f"{n:>18}" for n in names)
            + f" {'T':>7} {'L':>7} {'vavg':>7} {'W':>8} {'CoT':>6}")


def format_row(r: SlipStrideRow) -> str:
    return (f"{r.index:6d} {r.time:8.3f} " + " ".join(f"{v:18.4f}" for v in r.section.values())
            + f" {r.stride_time:7.4f} {r.stride_length:7.4f} {r.mean_speed:7.4f} {r.hip_work:8.3f} {r.cot:6.4f}")


def units(model: str) -> str:
    if model == "actuated-slip":
        return "dimensionless (m = g = l0 = 1): t, T in sqrt(l0/g), L in l0, speeds in sqrt(g l0), W in m g l0"
    return "SI: t, T in s, L in m, vavg in m/s, W (hip work per stride) in J"


def main_slip(args: argparse.Namespace, path: Path, config: ModelConfig) -> int:
    """Bring up and run a Trunk-SLIP / actuated-SLIP configuration (``args``: slip-bringup's)."""
    layers = ["real_time"] if args.layers is None else [x.strip() for x in args.layers.split(",") if x.strip()]
    bad = [x for x in layers if x != "real_time"]
    if bad:
        fail(PROG, f"--layers: {config.model} has only the real_time layer; got {bad}")
    domain = args.domain_id if args.domain_id is not None else 100 + os.getpid() % 100
    if not 0 <= domain <= 232:
        fail(PROG, f"--domain-id {domain}: must be in [0, 232]")
    try:
        summary = run(args, path.resolve(), config, layers, domain)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted; all nodes stopped", file=sys.stderr)
        return 130
    except RuntimeError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    print_summary(summary, args, config)
    return 1 if summary.fall else 0


def run(args: argparse.Namespace, path: Path, config: ModelConfig, layers: list[str], domain: int) -> SlipRunSummary:
    from slip_sim.launch import ProcessGroup, child_environment, node_command
    from slip_sim.nodes.slip_simulator import SLIP_LAYERS

    log_dir = Path(args.log_dir) if args.log_dir else Path(tempfile.mkdtemp(prefix="slip_bringup_"))
    env = child_environment(domain, str(log_dir / "ros"), args.network)
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_LOG_DIR")})
    if not args.network:
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    with ProcessGroup(env, log_dir) as group:
        group.start("simulator", node_command("slip_sim.nodes.simulator", parameters={
            "config": str(path), "layers": SLIP_LAYERS, "control_period": float(args.period),
            "wait_for_recorder": not args.no_record}))
        if layers:
            group.start("real_time", node_command("slip_control.nodes.slip_real_time", name="slip_real_time",
                                                  parameters={"config": str(path)}))
        if not args.no_record:
            bag = Path(args.bag) if args.bag else Path("runs") / time.strftime("slip_%Y%m%d_%H%M%S")
            if bag.exists():
                raise RuntimeError(f"bag {bag} exists; choose a new --bag path")
            bag.parent.mkdir(parents=True, exist_ok=True)
            args.bag = str(bag)
            group.start("recorder", node_command("slip_sim.nodes.recorder", parameters={
                "output": str(bag.resolve()), "storage": args.storage, "config": str(path)}))
        return _drive(args, group, config, layers, log_dir)


def _drive(args: argparse.Namespace, group: Any, config: ModelConfig, layers: list[str],
           log_dir: Path) -> SlipRunSummary:
    import numpy as np
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState

    from slip_msgs_py import slip_wire as wire
    from slip_msgs_py import topics
    from slip_sim import ros_client
    from slip_sim.nodes.switching import DEFAULT_LAYER_NODES

    # no rclpy signal handlers: SIGINT/SIGTERM raise KeyboardInterrupt here, and the context stays usable
    # to pause the simulator before the recorder drains (rclpy's handler would shut the context down)
    rclpy.init(args=["--ros-args", "--disable-rosout-logs"], signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("slip_bringup")
    summary = SlipRunSummary()
    sim = registry.build(config)
    started = time.monotonic()
    try:
        deadline = time.monotonic() + args.timeout
        client = node.create_client(ros_client.SetParameters, topics.SWITCH_CONTROLLER)
        while not client.wait_for_service(timeout_sec=0.5):
            _check_alive(group, deadline)
        while not args.no_record and node.count_subscribers(topics.CLOCK.name) < 1:  # the recorder is listening
            _check_alive(group, deadline)
            time.sleep(0.1)
        result = ros_client.switch(node, [DEFAULT_LAYER_NODES[r] for r in layers])
        if not result.successful:
            raise RuntimeError(f"could not activate the layers: {result.reason}")
        if not args.quiet:
            print(f"{PROG}: {config.model}, {result.reason}; logs in {log_dir}")
            print(f"{PROG}: units {units(config.model)}")
            print(header(sim.section_names))

        def on_stride(msg: JointState) -> None:
            f = wire.event_fields(msg)
            section = registry.to_user(sim, sim.section_of(np.array(wire.state_from(msg))))
            row = SlipStrideRow(int(f["stride_index"]), wire.stamp_ns(msg.header.stamp) * 1e-9, section,
                                f["stride_time"], f["stride_length"], f["mean_speed"], f["hip_work"],
                                f["hip_work"] / (sim.weight * f["stride_length"]))
            summary.rows.append(row)
            if not args.quiet:
                print(format_row(row), flush=True)

        def on_fall(msg: JointState) -> None:
            summary.fall = f"fell at t={wire.stamp_ns(msg.header.stamp) * 1e-9:.3f}"

        node.create_subscription(JointState, topics.STRIDE.name, on_stride, topics.RELIABLE)
        node.create_subscription(JointState, topics.FALL.name, on_fall, topics.RELIABLE)
        ros_client.pause(node, False)
        started = time.monotonic()
        schedule = perturbation_schedule(args)
        while len(summary.rows) < args.strides and not summary.fall:
            rclpy.spin_once(node, timeout_sec=0.1)
            _check_alive(group, math.inf)
            if schedule and args.strides > len(summary.rows) >= schedule[0][0]:
                _, (d_speed, d_trunk, d_rate) = schedule.pop(0)
                answer = ros_client.perturb(node, d_speed, d_trunk, d_rate)
                if not args.quiet:
                    what = "at the next section" if answer.successful else f"refused: {answer.reason}"
                    print(f"{PROG}: perturbation d_speed={d_speed:+g}, d_trunk={d_trunk:+g} deg, "
                          f"d_trunk_rate={d_rate:+g} deg/s {what}", flush=True)
            if args.duration is not None and summary.rows and summary.rows[-1].time >= args.duration:
                break
        summary.wall = time.monotonic() - started
        ros_client.pause(node, True)
        time.sleep(0.5)  # let the recorder take the last messages before everyone is stopped
    except KeyboardInterrupt:  # Ctrl-C / SIGTERM: stop the robot first, so the recorder drains a quiet system
        ros_client.pause_quietly(node)
        raise
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return summary


def print_summary(summary: SlipRunSummary, args: argparse.Namespace, config: ModelConfig) -> None:
    rows = summary.rows
    if not rows:
        print(f"{PROG}: no stride completed ({summary.fall or 'stopped'})")
        return
    sim_time = rows[-1].time
    last = rows[-5:]
    v_avg = sum(r.mean_speed for r in last) / len(last)
    print(f"\n{PROG}: {config.model}, {len(rows)} strides, {sim_time:.2f} simulated in {summary.wall:.2f} s wall "
          f"(real-time factor {sim_time / summary.wall if summary.wall else float('nan'):.2f}"
          f"{', sim time dimensionless' if config.model == 'actuated-slip' else ''})")
    final = ", ".join(f"{k}={v:.4f}" for k, v in rows[-1].section.items())
    print(f"  mean speed over the last {len(last)} strides: {v_avg:.4f}; last section {final}")
    if summary.fall:
        print(f"  FALL: {summary.fall}")
    if not args.no_record:
        print(f"  recorded to {args.bag} ({args.storage}); inspect with: slip-bag info {args.bag}")
