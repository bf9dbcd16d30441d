"""Shared test helpers: load a shipped configuration and find its fixed point."""

from __future__ import annotations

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
