"""Shared test helpers: load a shipped configuration and find its fixed point."""

from __future__ import annotations

import os
import subprocess
import sys
from functools import cache
from pathlib import Path
from typing import Any

from slip_sim.analysis.return_map import FixedPoint, find_fixed_point
from slip_sim.config import ModelConfig, config_dir, load_config
from slip_sim.models import registry

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "config"


def build(name: str, **overrides: object) -> tuple[ModelConfig, Any]:
    config = load_config(config_dir() / name, overrides=overrides)
    return config, registry.build(config)


@cache
def fixed_point(name: str, overrides: tuple[tuple[str, object], ...] = ()) -> tuple[Any, FixedPoint]:
    config, sim = build(name, **dict(overrides))
    return sim, find_fixed_point(sim.stride, registry.to_internal(sim, config.guess))


def record(tmp_path: Path, storage: str = "mcap", config: str = "biped_speed_regulator.yaml", strides: int = 2,
           extra: tuple[str, ...] = ()) -> Path:
    """Record a real bring-up run (simulator, three layer nodes, recorder: five processes) to a bag."""
    bag = tmp_path / f"run_{storage}"
    env = {k: v for k, v in os.environ.items() if k not in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH")}
    proc = subprocess.run(
        [sys.executable, "-m", "slip_sim.cli.bringup", str(CONFIG / config), "--strides", str(strides),
         "--quiet", "--bag", str(bag), "--storage", storage, "--log-dir", str(tmp_path / "logs"),
         "--domain-id", str((int(os.environ["ROS_DOMAIN_ID"]) + 50) % 230), *extra],
        capture_output=True, text=True, cwd=ROOT, timeout=300, env=env,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return bag
