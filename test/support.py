"""Shared test helpers: load a shipped configuration and find its fixed point."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import cache
from pathlib import Path
from typing import Any, TypeVar

from slip_sim.analysis.return_map import FixedPoint, find_fixed_point
from slip_sim.closed_loop import registry
from slip_sim.config import ModelConfig, config_dir, load_config

H = TypeVar("H", bound="RosTestClient")

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "config"


def build(name: str, **overrides: object) -> tuple[ModelConfig, Any]:
    config = load_config(config_dir() / name, overrides=overrides)
    return config, registry.build(config)


#: the one-leg configurations the one-leg tests run (Trunk-SLIP case (d), actuated-SLIP)
TRUNK_D, ACTUATED = "trunk_slip_case_d.yaml", "actuated_slip.yaml"


def one_leg_setup(name: str, **overrides: object) -> tuple[ModelConfig, Any, Any, Any]:
    """A one-leg configuration: (config, simulator, its guessed section in internal units, its real-time law)."""
    config, sim = build(name, **overrides)
    law = registry.real_time_law(config.model, config.physical, config.control)
    return config, sim, registry.to_internal(sim, config.guess), law


def joint_state(names: list[str], position: list[float], effort: list[float]) -> Any:
    """A ``sensor_msgs/JointState`` with these names, positions and efforts (a command, or a bad one)."""
    from sensor_msgs.msg import JointState

    msg = JointState()
    msg.name, msg.position, msg.effort = names, position, effort
    return msg


#: width of a test process's band of ROS domain ids: pytest-xdist worker w uses [w * BAND, (w + 1) * BAND)
#: (two bands, 0-229), so the ROS systems of parallel workers never share a domain
DOMAIN_BAND = 115


def domain(offset: int) -> int:
    """The ROS domain id ``offset`` places after this process's own (``ROS_DOMAIN_ID``, set by conftest),
    wrapped inside its band: every domain a test process uses is in its worker's band."""
    base = int(os.environ["ROS_DOMAIN_ID"])
    band = base // DOMAIN_BAND * DOMAIN_BAND
    return band + (base - band + offset) % DOMAIN_BAND


#: what a bring-up's output holds that depends on the machine, the wall clock or the environment (the
#: ROS domain id and where it came from, the log directory, PIDs, wall seconds and real-time factors)
RUN_DEPENDENT = ((re.compile(r"ROS domain id \d+ \([^)]*\)"), "ROS domain id N (...)"),
                 (re.compile(r"ROS_DOMAIN_ID=\d+"), "ROS_DOMAIN_ID=N"), (re.compile(r"logs in \S+"), "logs in DIR"),
                 (re.compile(r"=\d+(?=,|$)"), "=PID"),
                 (re.compile(r"in [\d.]+ s wall \(real-time factor [\d.]+; [\d.]+ from"),
                  "in W s wall (real-time factor R; R from"))


def run_independent(line: str) -> str:
    """``line`` with its :data:`RUN_DEPENDENT` parts replaced by placeholders."""
    for pattern, placeholder in RUN_DEPENDENT:
        line = pattern.sub(placeholder, line)
    return line.rstrip()


def readme_bringup_sample() -> list[str]:
    """The lines of the README's sample of ``./run.sh``'s output (the first ``text`` block; "..." left out)."""
    block = (ROOT / "README.md").read_text().split("```text\n", 1)[1].split("```", 1)[0]
    return [line for line in block.splitlines() if line.strip() and line != "..."]


@cache
def fixed_point(name: str, overrides: tuple[tuple[str, object], ...] = ()) -> tuple[Any, FixedPoint]:
    config, sim = build(name, **dict(overrides))
    return sim, find_fixed_point(sim.stride, registry.to_internal(sim, config.guess))


def record(tmp_path: Path, storage: str = "mcap", config: str = "biped_speed_regulator.yaml", strides: int = 2,
           extra: tuple[str, ...] = (), compose: bool = False) -> Path:
    """Record a real bring-up run (simulator, three layer nodes, recorder: five processes) to a bag.

    ``compose``: the same nodes in one process (``slip-bringup --compose``), for a test about what is in
    the bag rather than about the processes: about half the CPU of five processes on two cores."""
    bag = tmp_path / f"run_{storage}"
    env = {k: v for k, v in os.environ.items() if k not in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH")}
    proc = subprocess.run(
        [sys.executable, "-m", "slip_sim.cli.bringup", str(CONFIG / config), "--strides", str(strides),
         "--quiet", "--bag", str(bag), "--storage", storage, "--log-dir", str(tmp_path / "logs"),
         "--domain-id", str(domain(50)), *(("--compose",) if compose else ()), *extra],
        capture_output=True, text=True, cwd=ROOT, timeout=300, env=env,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return bag


@contextmanager
def activated_system(tmp_path_factory: Any, config: Path, simulator_parameters: dict[str, object],
                     layers: list[str], harness_factory: Callable[[Any], H], timeout: float = 60.0) -> Iterator[H]:
    """A module's ROS system: the simulator and the layer nodes of ``config`` as processes in this test
    process's domain, a client ``harness_factory(group)`` (with a ``node``), the ``layers`` listed on
    /slip/controllers within ``timeout`` s and switched in; everything stopped afterwards."""
    import rclpy
    from rcl_interfaces.srv import SetParameters

    from slip_msgs_py import topics
    from slip_sim.ros import client as ros_client
    from slip_sim.ros.launch import ProcessGroup, child_environment, start_system

    log_dir: Path = tmp_path_factory.mktemp("ros_logs")
    env = child_environment(int(os.environ["ROS_DOMAIN_ID"]), str(log_dir / "ros"))
    with ProcessGroup(env, log_dir) as group:
        start_system(group, config, simulator_parameters=simulator_parameters)
        rclpy.init()
        harness = harness_factory(group)
        try:
            client = harness.node.create_client(SetParameters, topics.SWITCH_CONTROLLER)
            assert client.wait_for_service(timeout_sec=30), group.tail("simulator")
            listing = ros_client.ControllerList(harness.node)
            missing = listing.wait_listed(layers, timeout)
            assert not missing, (missing, [(x.name, x.message) for x in listing.latest or ()])
            listing.close()
            result = ros_client.switch(harness.node, layers)
            assert result.successful, result.reason
            yield harness
        finally:
            harness.close()
            rclpy.try_shutdown()


class RosTestClient:
    """The one test client of a ROS system (:func:`activated_system`'s ``harness_factory``): a node in this
    test process, on an executor of its own, that records every ``/diagnostics`` status (``statuses``: name,
    message and its key/value pairs), spins until a condition holds and drains what is queued. A module's
    harness subclasses it and adds the subscriptions its tests read.

    ``domain``: a ROS domain of the client's own (its own context, for a test that starts a system of its
    own beside the module's); default: this test process's domain (rclpy's default context, initialised by
    the caller)."""

    def __init__(self, group: Any, node_name: str, timeout: float = 60.0, domain: int | None = None) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor

        from slip_msgs_py import topics

        self.group = group
        self.timeout = timeout
        self.context = None
        if domain is not None:
            self.context = rclpy.Context()
            rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(node_name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.statuses: list[dict[str, str]] = []
        self.diagnostics = self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS.name,
                                                         self._on_diagnostics, topics.RELIABLE)

    def _on_diagnostics(self, msg: Any) -> None:
        for status in msg.status:
            self.statuses.append({"name": status.name, "message": status.message,
                                  **{kv.key: kv.value for kv in status.values}})
            self.on_status(status)

    def on_status(self, status: Any) -> None:
        """A subclass's hook for each /diagnostics status."""

    def spin_once(self, timeout: float = 0.05) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def spin_until(self, ready: Callable[[], bool], timeout: float | None = None) -> None:
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        while not ready():
            assert time.monotonic() < deadline, "timed out waiting for the ROS system"
            self.spin_once()

    def drain(self, quiet: float = 0.5) -> None:
        """Process every message still queued (the simulator is paused)."""
        end = time.monotonic() + quiet
        while time.monotonic() < end:
            self.spin_once(0.02)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        if self.context is not None:
            self.context.try_shutdown()
