"""ROS 2 parameter files of the shipped configurations, and the table of every node's parameters, read
from the nodes themselves.

Each node a configuration runs (the simulator and its layer nodes, with their default names) is built
in this process with ``config:=package://slip_biped/config/NAME`` (a file outside ``config/``: its path)
and whatever else ``slip-bringup`` gives it, without rosout logging (nothing is published); its declared
parameters, with their values, types, ranges and descriptions, are then read back. So a parameter file
holds exactly what the nodes would use with the model YAML alone (the gains are the YAML's, converted as
the nodes convert them), and the table lists what the nodes declare.
``package://`` paths resolve in a checkout and in any install (:func:`slip_sim.config.resolve_config_path`).
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from slip_sim.closed_loop.registry import MODEL_SPECS
from slip_sim.config import PACKAGE_PREFIX, load_config
from slip_sim.shared.params import specs

#: not in the tables and files: ROS's own
LEFT_OUT = ("use_sim_time", "start_type_description_service")
#: not written to parameter files: fixed by the executable (a layer's role)
FIXED = ("role",)


@dataclass(frozen=True)
class NodeSpec:
    """One node of a bring-up: its name, its class (module:Class), the executable that runs it."""

    name: str
    node_class: str
    executable: str
    overrides: tuple[tuple[str, object], ...] = ()  # what slip-bringup gives it beside config
    #: keyword arguments of the class when it is built to read its parameters (the live view: no server)
    build: tuple[tuple[str, object], ...] = ()


@dataclass(frozen=True)
class ParameterInfo:
    name: str
    type: str  # bool, integer, double, string, string_array, ...
    value: Any  # None: declared without a value
    description: str
    #: the allowed range, in the notation of the errors (a layer's gains: their spec's
    #: :meth:`~slip_sim.shared.params.ParamSpec.describe_range`, open or closed as they are checked; ROS's own
    #: ranges: closed, "[low, high]"), or ""
    range: str
    read_only: bool


def config_parameter(config_name: str) -> str:
    """The nodes' ``config`` parameter for a configuration: ``package://slip_biped/config/NAME`` for the
    name of a shipped one, the path itself for any other file (given as a path)."""
    return config_name if Path(config_name).name != config_name else f"{PACKAGE_PREFIX}config/{config_name}"


def nodes_of(config_name: str) -> list[NodeSpec]:
    """The nodes ``slip-bringup`` can start for a configuration (a shipped one's name, or a path): every
    layer role it has."""
    from slip_control.runtime.switching import DEFAULT_LAYER_NODES, ESTIMATOR_ROLE

    config = load_config(config_parameter(config_name))
    if MODEL_SPECS[config.model].legs == 1:
        return [NodeSpec("slip_simulator", "slip_sim.nodes.one_leg_simulator:OneLegSimulatorNode", "slip-sim"),
                NodeSpec(DEFAULT_LAYER_NODES["real_time"], "slip_control.nodes.one_leg_real_time:OneLegRealTimeNode",
                         "slip-one-leg-real-time")]
    hardware = config.interface == "hardware"
    nodes = [NodeSpec("slip_simulator", "slip_sim.nodes.simulator:SimulatorNode", "slip-sim"),
             NodeSpec(DEFAULT_LAYER_NODES["real_time"], "slip_control.nodes.real_time:RealTimeNode", "slip-real-time"),
             NodeSpec(DEFAULT_LAYER_NODES["event"], "slip_control.nodes.event_layer:EventLayerNode",
                      "slip-event-layer"),
             NodeSpec(DEFAULT_LAYER_NODES["stride"], "slip_control.nodes.stride_layer:StrideLayerNode",
                      "slip-stride-layer")]
    if hardware:
        nodes.append(NodeSpec(DEFAULT_LAYER_NODES[ESTIMATOR_ROLE], "slip_control.nodes.estimator:EstimatorNode",
                              "slip-estimator"))
        nodes.append(NodeSpec("slip_controller_manager",
                              "slip_control.nodes.controller_manager:ControllerManagerNode", "slip-controller-manager"))
    return nodes


def declared_parameters(spec: NodeSpec, config_name: str, params_file: str | None = None) -> list[ParameterInfo]:
    """Build the node ``spec`` in this process with the configuration (or with ``params_file`` alone) and
    read back every parameter it declared, in declaration order. Uses (and shuts down) rclpy's default
    context: call it where no other node runs (``slip-params`` does)."""
    import rclpy
    from rcl_interfaces.msg import ParameterType

    module, _, name = spec.node_class.partition(":")
    node_class = getattr(importlib.import_module(module), name)
    # no rosout: the parameters are read in this process, and a node class built again under its name
    # would warn that its rosout publisher is already registered
    base = ["--ros-args", "--disable-rosout-logs", "-r", f"__node:={spec.name}"]
    if params_file is not None:
        args = [*base, "--params-file", params_file]
    else:
        given = ["-p", f"config:={config_parameter(config_name)}"] if config_name else []  # "": none
        args = [*base, *given, *(item for key, value in spec.overrides for item in ("-p", f"{key}:={value}"))]
    types = {getattr(ParameterType, n): n.removeprefix("PARAMETER_").lower() for n in dir(ParameterType)
             if n.startswith("PARAMETER_")}
    rclpy.init(args=args)  # the node classes take no arguments: each is built in a fresh default context
    try:
        node = node_class(**dict(spec.build))
        try:
            found: list[ParameterInfo] = []
            gains = {key: param_spec.describe_range() for key, (_, param_spec) in specs(node.gains_class).items()
                     if key in node.KEYS} if hasattr(node, "gains_class") else {}
            for parameter_name, parameter in node._parameters.items():
                descriptor = node.describe_parameter(parameter_name)
                ranges = [*descriptor.floating_point_range, *descriptor.integer_range]
                span = gains.get(parameter_name) or (
                    f"[{ranges[0].from_value:g}, {ranges[0].to_value:g}]" if ranges else "")
                found.append(ParameterInfo(parameter_name, types.get(descriptor.type, str(descriptor.type)),
                                           parameter.value, descriptor.description, span, descriptor.read_only))
            return found
        finally:
            node.destroy_node()  # (a simulator's controller manager with it)
    finally:
        rclpy.try_shutdown()


def _yaml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ".nan"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_yaml_value(v) for v in value) + "]"
    return str(value)


def params_file_text(config_name: str) -> str:
    """The parameter file of a configuration (a shipped one's name: ``config/ros/STEM.params.yaml``; or
    the path of any other): one ``NODE: ros__parameters:`` section per node, every parameter with a value
    (the executable's role left out)."""
    nodes = nodes_of(config_name)
    if Path(config_name).name == config_name:  # shipped
        stem = config_name.removesuffix(".yaml")
        shown, loaded = f"config/{config_name}", f"config/ros/{stem}.params.yaml     (or its installed copy)"
        note = "(do not edit: regenerate; the test suite checks it)"
    else:
        shown, loaded, note = config_name, "THIS_FILE", "(regenerate it when the model YAML changes)"
    lines = [
        f"# ROS 2 parameters of every node of {shown}, generated by `slip-params {config_name}`",
        f"# {note}. Each node loads it with",
        f"#   --ros-args --params-file {loaded}",
        f"# and `slip-bringup {config_name} --params-file FILE` gives it to every node it starts.",
        "# Units and ranges: docs/parameters.md.",
    ]
    for spec in nodes:
        lines += [f"{spec.name}:", "  ros__parameters:"]
        for info in declared_parameters(spec, config_name):
            if info.name in LEFT_OUT or info.name in FIXED or info.value is None:
                continue  # (read-only ones are kept: a file may set them at start, e.g. command_interface)
            lines.append(f"    {info.name}: {_yaml_value(info.value)}")
    return "\n".join(lines) + "\n"


#: the configuration each executable's defaults are listed for in the table
TABLE_CONFIGS = ("biped_speed_regulator.yaml", "biped_hardware.yaml", "trunk_slip_case_d.yaml")


#: the nodes beside a configuration's (``slip-bringup --monitor``, ``--foxglove``), in the table only (the
#: live view built without its server)
OTHER_NODES = (
    NodeSpec("slip_stability_monitor", "slip_sim.nodes.stability_monitor:StabilityMonitorNode",
             "slip-stability-monitor"),
    NodeSpec("slip_live_view", "slip_sim.nodes.live_view:LiveViewNode", "slip-live-view", build=(("serve", False),)),
)


def parameter_table(configs: Sequence[str] = TABLE_CONFIGS) -> str:
    """Markdown: every node's parameters (name, type, default, range, description), one table per
    executable, the defaults those of the first configuration in ``configs`` that runs it."""
    seen: dict[str, tuple[NodeSpec, str]] = {}
    for config_name in configs:
        for spec in nodes_of(config_name):
            seen.setdefault(spec.node_class, (spec, config_name))
    for spec in OTHER_NODES:
        seen[spec.node_class] = (spec, "")
    out: list[str] = []
    for spec, config_name in seen.values():
        given = ", ".join([*([f"`config:=package://slip_biped/config/{config_name}`"] if config_name else []),
                           *(f"`{key}:={value}`" for key, value in spec.overrides)]) or "nothing"
        out += [f"### `{spec.executable}` (node `{spec.name}`)", "", f"Defaults with {given} given.", "",
                "| parameter | type | default | range | description |", "| --- | --- | --- | --- | --- |"]
        for info in declared_parameters(spec, config_name):
            if info.name in LEFT_OUT:
                continue
            default = "(none)" if info.value is None else _yaml_value(info.value).replace("|", "\\|")
            flag = " (read-only: set at start only)" if info.read_only and "read-only" not in info.description else ""
            # (a gain's description ends with its range: in the range column instead)
            description = info.description.removesuffix(f" allowed {info.range}").replace("|", "\\|").replace("\n", " ")
            out.append(f"| `{info.name}` | {info.type} | `{default}` | {info.range} | {description}{flag} |")
        out.append("")
    return "\n".join(out)
