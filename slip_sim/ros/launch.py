"""Process management for bring-up and tests: start ROS nodes as separate OS processes, stop them all.

There is no ``ros2 launch`` in the PyPI wheels, so this is ours. Children get a clean environment:
``_ROS_WHEELS_BOOTSTRAP_COMPLETE`` and ``LD_LIBRARY_PATH`` are dropped so the venv's bootstrap sets the
library path afresh, discovery is localhost-only and the domain id is the run's own.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType

#: the largest ROS domain id (rmw_fastrtps on Linux)
MAX_DOMAIN_ID = 232


class DomainError(ValueError):
    """A ROS domain id outside [0, MAX_DOMAIN_ID] (or not a number)."""


def check_domain_id(value: object, where: str = "--domain-id") -> int:
    """``value`` as a domain id; :class:`DomainError` (one line) if it is not one."""
    try:
        domain = int(str(value).strip())
    except ValueError:
        raise DomainError(f"{where} {value!r}: must be an integer in [0, {MAX_DOMAIN_ID}]") from None
    if not 0 <= domain <= MAX_DOMAIN_ID:
        raise DomainError(f"{where} {domain}: must be in [0, {MAX_DOMAIN_ID}]")
    return domain


def environment_domain() -> int | None:
    """``ROS_DOMAIN_ID`` checked (:class:`DomainError` if it is not a domain id), or None when it is unset."""
    from_env = os.environ.get("ROS_DOMAIN_ID", "").strip()
    return check_domain_id(from_env, "ROS_DOMAIN_ID") if from_env else None


def choose_domain(explicit: int | None) -> tuple[int, str]:
    """The domain a bring-up uses and where it came from: ``explicit`` (``--domain-id``), else
    ``ROS_DOMAIN_ID`` when it is set, else a fresh one for this run (100 + pid % 100)."""
    if explicit is not None:
        return check_domain_id(explicit), "--domain-id"
    from_env = environment_domain()
    if from_env is not None:
        return from_env, "ROS_DOMAIN_ID"
    return 100 + os.getpid() % 100, "chosen for this run: ROS_DOMAIN_ID is not set"


def client_environment(domain_id: int | None, network: bool = False) -> int | None:
    """Prepare this process to join a running system as a client (``slip-switch``, ``slip-bag play``):
    localhost-only discovery unless ``network`` (or ROS_AUTOMATIC_DISCOVERY_RANGE says otherwise), as
    bring-up's nodes use; returns the domain id to pass to ``rclpy.init`` (None: ROS_DOMAIN_ID, else 0)."""
    if not network:
        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if domain_id is not None:
        return check_domain_id(domain_id)
    return environment_domain()


NODE_MODULES = {
    "simulator": "slip_sim.nodes.simulator",
    "mujoco_plant": "slip_sim.nodes.mujoco_plant",
    "real_time": "slip_control.nodes.real_time",
    "event": "slip_control.nodes.event_layer",
    "stride": "slip_control.nodes.stride_layer",
    "estimator": "slip_control.nodes.estimator",
    "controller_manager": "slip_control.nodes.controller_manager",
}
#: the plants bring-up starts (as its process ``simulator``) by ``--plant``; ``external``: none
PLANT_NODES = {"sim": "simulator", "mujoco": "mujoco_plant"}
#: the parameters the simulator's settings give the controller manager (``interface: hardware``)
MANAGER_PARAMETERS = ("control_period", "mode", "watchdog_timeout", "lockstep_timeout", "safe_hip_damping",
                      "switch_schedule")


def child_environment(domain_id: int, log_dir: str | None = None, network: bool = False) -> dict[str, str]:
    """The environment of a child ROS process."""
    from slip_msgs_py.discovery import with_discovery_profile

    env = {k: v for k, v in os.environ.items() if k not in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH")}
    env["ROS_DOMAIN_ID"] = str(domain_id)
    with_discovery_profile(env)
    if not network:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("ROS_LOG_DIR", log_dir or str(Path.cwd() / ".ros_log"))
    env["PYTHONUNBUFFERED"] = "1"
    return env


def node_command(module: str, name: str | None = None, parameters: Mapping[str, object] | None = None,
                 params_file: str | None = None) -> list[str]:
    """``python -m module --ros-args [-r __node:=name] [--params-file F] [-p k:=v ...]``."""
    cmd = [sys.executable, "-m", module, "--ros-args"]
    if name:
        cmd += ["-r", f"__node:={name}"]
    if params_file:
        cmd += ["--params-file", params_file]
    for key, value in (parameters or {}).items():
        cmd += ["-p", f"{key}:={_ros_value(value)}"]
    return cmd


def start_system(
    group: ProcessGroup, config: str | Path, roles: Sequence[str] | None = None,
    simulator_parameters: Mapping[str, object] | None = None, params_file: str | None = None,
    plant: str = "sim", chain: str = "",
) -> None:
    """Start the simulator and the layer nodes of ``roles`` (default: all), each with its default node
    name (:data:`slip_control.runtime.switching.DEFAULT_LAYER_NODES`) and ``config`` for its defaults
    (``params_file``: given to every node first; the ``-p`` settings here win over it).

    With ``interface: hardware`` in ``config`` the simulator is a plant only: the controller manager
    (``slip-controller-manager``, process ``controller_manager``) gets the control settings
    (:data:`MANAGER_PARAMETERS`) and serves the switch service, and all roles include the estimator (given
    the simulator's ``control_period`` and ``mode``). ``plant="external"``: no simulator (a plant of the
    user's publishes the hardware topics); ``plant="mujoco"``: ``slip-mujoco-plant`` in the simulator's
    place (docs/sim2sim.md). ``chain="estimator,real_time"``: those two run inside the controller manager's
    process and tick (its ``chain`` parameter), not as processes of their own."""
    from slip_control.runtime.switching import DEFAULT_LAYER_NODES, ESTIMATOR_ROLE, ROLES
    from slip_sim.config import load_config

    parameters: dict[str, object] = {"config": str(config)}
    parameters.update(simulator_parameters or {})
    hardware = load_config(config).interface == "hardware"
    layer_parameters: dict[str, dict[str, object]] = {}
    if hardware:
        layer_parameters = {ESTIMATOR_ROLE: {key: parameters[key] for key in ("control_period", "mode")
                                             if key in parameters}}
        manager = {key: value for key, value in parameters.items() if key in ("config", *MANAGER_PARAMETERS)}
        if chain:
            manager["chain"] = chain
        parameters.pop("switch_schedule", None)  # made by the controller manager
        group.start("controller_manager", node_command(NODE_MODULES["controller_manager"], parameters=manager,
                                                       params_file=params_file))
    if plant in PLANT_NODES:
        group.start("simulator", node_command(NODE_MODULES[PLANT_NODES[plant]], parameters=parameters,
                                              params_file=params_file))
    chained = set(chain.split(",")) if hardware and chain else set()
    for role in roles if roles is not None else (*ROLES, *((ESTIMATOR_ROLE,) if hardware else ())):
        if role in chained:
            continue
        group.start(role, node_command(NODE_MODULES[role], name=DEFAULT_LAYER_NODES[role], params_file=params_file,
                                       parameters={"config": str(config), **layer_parameters.get(role, {})}))


class Composition:
    """What bring-up starts, composed (``slip-bringup --compose``): the node processes the container
    runs (:data:`slip_sim.nodes.container.COMPOSABLE`) are collected and started by :meth:`launch` as one
    process named ``simulator`` (its exit ends the run, as the simulator's does); the others (the
    stability monitor, the live view) are started as processes of ``group`` at once."""

    def __init__(self, group: ProcessGroup) -> None:
        self.group = group
        self.entries: list[dict[str, object]] = []

    @property
    def stop_first(self) -> tuple[str, ...]:
        return self.group.stop_first

    @stop_first.setter
    def stop_first(self, names: tuple[str, ...]) -> None:
        self.group.stop_first = names

    def start(self, name: str, command: Sequence[str]) -> ManagedProcess | None:
        from slip_sim.nodes.container import COMPOSABLE

        module = command[2] if len(command) > 3 and command[1] == "-m" and command[3] == "--ros-args" else ""
        if module not in COMPOSABLE:
            return self.group.start(name, command)
        self.entries.append({"name": name, "module": module, "args": list(command[4:])})
        return None

    def launch(self) -> ManagedProcess:
        """Start the container with every collected node (its composition written to the log directory)."""
        self.group.log_dir.mkdir(parents=True, exist_ok=True)
        spec = self.group.log_dir / "composition.json"
        spec.write_text(json.dumps(self.entries, indent=1))
        return self.group.start("simulator", [sys.executable, "-m", "slip_sim.nodes.container", str(spec)])


def _ros_value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(f"'{v}'" if isinstance(v, str) else str(v) for v in value) + "]"
    if isinstance(value, float):
        return repr(value)
    return str(value)


@dataclass
class ManagedProcess:
    name: str
    process: subprocess.Popen[bytes]
    log_path: Path
    command: tuple[str, ...] = ()


@dataclass
class ProcessGroup:
    """Children started together and always stopped together (context manager: no orphans)."""

    env: dict[str, str]
    log_dir: Path
    processes: list[ManagedProcess] = field(default_factory=list)
    #: stopped (and waited for, up to ``stop_first_timeout`` s each) one after the other, before the others:
    #: the recorder, then the stability monitor, so each drains its queues while the publishers are still up
    stop_first: tuple[str, ...] = ()
    stop_first_timeout: float = 60.0
    starts: dict[str, int] = field(default_factory=dict)  # name -> processes started under it
    #: name -> the niceness increment its processes run at (restarts too): what is off a real-time tick's path
    #: yields the CPU to what is on it, as a robot gives its control loop a real-time priority
    niceness: dict[str, int] = field(default_factory=dict)

    def start(self, name: str, command: Sequence[str]) -> ManagedProcess:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        log_path = self.log_dir / f"{name}.log"
        starts = self.starts.get(name, 0)
        self.starts[name] = starts + 1
        if starts:  # a restart: its own log, the dead one's kept
            log_path = self.log_dir / f"{name}.{starts}.log"
        log = log_path.open("wb")
        process = subprocess.Popen(
            list(command), env=self.env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
        log.close()
        if self.niceness.get(name):
            with contextlib.suppress(OSError):  # (already gone: its exit is seen as any other)
                os.setpriority(os.PRIO_PROCESS, process.pid, os.getpriority(os.PRIO_PROCESS, 0) + self.niceness[name])
        managed = ManagedProcess(name, process, log_path, tuple(command))
        self.processes.append(managed)
        return managed

    def restart(self, dead: ManagedProcess, command: Sequence[str] | None = None) -> ManagedProcess:
        """Start ``dead``'s command (or ``command``) again under its name (the dead one leaves the group)."""
        started = self.start(dead.name, dead.command if command is None else command)
        self.processes.remove(dead)
        return started

    def dead(self) -> list[ManagedProcess]:
        return [p for p in self.processes if p.process.poll() is not None]

    def stop_all(self, timeout: float = 5.0) -> None:
        """SIGINT every child (the nodes shut down cleanly), then SIGTERM, then SIGKILL; the
        ``stop_first`` children first."""
        for name in self.stop_first:  # one after the other: each drains undisturbed, the publishers still up
            first = [p for p in self.processes if p.name == name]
            if first:
                self.stop(first, self.stop_first_timeout)
        self.stop(self.processes, timeout)

    def stop(self, processes: list[ManagedProcess], timeout: float = 5.0) -> None:
        """Stop these children: SIGINT (a clean shutdown), then SIGTERM, then SIGKILL, to each by PID."""
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
            alive = [p for p in processes if p.process.poll() is None]
            if not alive:
                return
            for p in alive:
                try:
                    os.killpg(p.process.pid, sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + wait
            for p in alive:
                try:
                    p.process.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.stop_all()

    def tail(self, name: str, lines: int = 20) -> str:
        for p in self.processes:
            if p.name == name and p.log_path.exists():
                return "\n".join(p.log_path.read_text(errors="replace").splitlines()[-lines:])
        return ""
