"""The settings of one ``slip-bringup`` run, typed and checked: built by the command
(:mod:`slip_sim.cli.bringup`) from its arguments, handed to the orchestrator (:class:`slip_sim.ros.bringup.Bringup`).

The command checks the user's input first (one-line errors naming the flag); the checks here hold the
settings' own invariants for any other caller (a ``ValueError`` naming the field).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from slip_sim.ros.supervision import ExitPolicy

#: ``plant``: what bring-up starts as the robot: slip-sim, nothing (a plant of the user's that speaks the
#: hardware topics), or slip-mujoco-plant (the biped in MuJoCo)
PLANTS = ("sim", "external", "mujoco")
MODES = ("lockstep", "real_time")
STORAGES = ("mcap", "sqlite3")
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


@dataclass(frozen=True)
class Perturbation:
    """One perturbation, applied by the simulator at the section ending stride ``stride``."""

    stride: int
    d_speed: float  # model speed units (m/s; sqrt(g l0) in actuated-SLIP)
    d_trunk: float  # deg
    d_trunk_rate: float  # deg/s
    d_ground: float  # a ground step at that section's foot, model length units (+ up)


@dataclass(frozen=True)
class BringupSettings:
    """One run's settings (the command's flags, resolved)."""

    config_path: Path  # the model YAML (absolute)
    config: Any  # the loaded configuration (slip_sim.config.ModelConfig)
    layers: tuple[str, ...]  # the roles activated at the start
    extra_layers: tuple[ExtraLayer, ...] = ()
    switch_schedule: tuple[str, ...] = ()  # --switch-at texts, made by the simulator
    strides: int = 30
    duration: float | None = None  # sim s: stop after it
    period: float = 1e-3  # control period
    mode: str = "lockstep"
    perturbations: tuple[Perturbation, ...] = ()
    reset_after_fall: bool = False  # --on-fall reset
    record: bool = True
    bag: Path | None = None  # None: runs/<time>
    storage: str = "mcap"
    compose: bool = False
    domain_id: int | None = None
    network: bool = False
    log_dir: Path | None = None  # None: a temporary directory
    timeout: float = 30.0  # wall s for the nodes to come up
    plant: str = "sim"
    chain: str = ""  # the layers the controller manager runs in its tick ("" : none)
    plant_timeout: float = 60.0
    background_nice: int = 0  # mode real_time: the niceness of the processes off the tick's path (0: none)
    exit_policies: Mapping[str, ExitPolicy] = field(default_factory=dict)
    respawn_delay: float = 0.5
    respawn_limit: int = 3
    params_file: Path | None = None  # given to every node (absolute)
    foxglove_port: int | None = None  # None: no live view
    monitor: bool = False
    monitor_json: Path | None = None  # None: LOG_DIR/stability.json

    def __post_init__(self) -> None:
        problems = []
        if self.strides < 1:
            problems.append(f"strides {self.strides}: must be >= 1")
        if not (math.isfinite(self.period) and 1e-5 <= self.period <= 0.1):
            problems.append(f"period {self.period}: must be in [1e-5, 0.1] s")
        if self.mode not in MODES or self.plant not in PLANTS or self.storage not in STORAGES:
            problems.append(f"mode {self.mode!r} / plant {self.plant!r} / storage {self.storage!r}: allowed "
                            f"{MODES} / {PLANTS} / {STORAGES}")
        if self.plant == "external" and not (math.isfinite(self.plant_timeout) and self.plant_timeout > 0):
            problems.append(f"plant_timeout {self.plant_timeout:g}: must be a finite number of seconds > 0")
        if self.plant == "external" and (self.perturbations or self.reset_after_fall):
            problems.append("plant external: no perturbations or reset (they are the simulator's)")
        if not 0 <= self.background_nice <= 19:
            problems.append(f"background_nice {self.background_nice}: a niceness in [0, 19]")
        if self.foxglove_port is not None and not 1 <= self.foxglove_port <= 65535:
            problems.append(f"foxglove_port {self.foxglove_port}: a TCP port in [1, 65535]")
        if self.monitor_json is not None and not self.monitor:
            problems.append("monitor_json: needs monitor")
        ExitPolicy("respawn", self.respawn_delay, self.respawn_limit)  # (raises ValueError)
        if problems:
            raise ValueError("bring-up settings: " + "; ".join(problems))
