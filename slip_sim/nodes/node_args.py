"""Which simulator node a ``slip-sim`` command line asks for, read before rclpy starts.

A node's class must be chosen before the node exists, so before its parameters can be read through rclpy:
the ``config`` parameter is read here from the command line (``-p config:=FILE`` or a ``--params-file``),
its model looked up in the registry, and the model's number of legs picks the node class
(:data:`SIMULATOR_NODES`, in :mod:`slip_sim.nodes.simulator`): ``slip-sim``'s ``main`` and the container
both ask :func:`slip_sim.nodes.simulator.simulator_class`.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path

import yaml

from slip_sim.closed_loop import registry
from slip_sim.config import ConfigError, load_config


def _ros_arguments(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """(``-p``/``--param`` assignments, ``--params-file`` paths) of a node's command line."""
    assignments: list[str] = []
    files: list[str] = []
    for flag, value in itertools.pairwise(argv):
        if flag in ("-p", "--param"):
            assignments.append(value)
        elif flag == "--params-file":
            files.append(value)
    return assignments, files


def configured_path(argv: Sequence[str]) -> str | None:
    """The simulator's ``config`` parameter as given on its command line (``-p config:=FILE``, the last
    one wins, or a ``--params-file`` with ``ros__parameters: {config: FILE}``), or None."""
    assignments, files = _ros_arguments(argv)
    path: str | None = None
    for name in files:
        try:
            data = yaml.safe_load(Path(name).read_text())
        except (OSError, yaml.YAMLError):
            continue
        for section in (data or {}).values() if isinstance(data, dict) else ():
            params = section.get("ros__parameters") if isinstance(section, dict) else None
            if isinstance(params, dict) and isinstance(params.get("config"), str):
                path = params["config"]
    for item in assignments:
        name, sep, value = item.partition(":=")
        if sep and name.split(":")[-1] == "config":
            parsed = yaml.safe_load(value) if value else ""
            path = parsed if isinstance(parsed, str) else value
    return path


def configured_model(argv: Sequence[str]) -> str | None:
    """The model of the configuration the command line names, or None (no config, unreadable: the
    biped node reports the problem)."""
    path = configured_path(argv)
    if not path:
        return None
    try:
        return load_config(path).model
    except ConfigError:
        return None


def configured_legs(argv: Sequence[str]) -> int:
    """The legs of the model the command line's configuration names (the registry's ``legs``); the
    biped's 2 when it names none or an unreadable one (the biped node reports the problem)."""
    model = configured_model(argv)
    return registry.spec_of(model).legs if model in registry.MODEL_SPECS else 2
