"""The composed runtime (``slip-bringup --compose``): the simulator, the layer nodes and the recorder (with
``interface: hardware``, the controller manager with the estimator and the real-time layer chained into its
tick) as nodes of one process on one executor, the ROS 2 component-container idea.

``python -m slip_sim.nodes.container SPEC``: ``SPEC`` is a JSON file, a list of ``{"name", "module",
"args"}``, one per node: the node module bring-up would have started as a process and the ROS arguments
it would have had (after ``--ros-args``: remaps, parameter file, ``-p`` settings). Every node is built
with those as its own arguments (``Node(..., cli_args=)``), so the nodes, topics, services, parameters,
switching and bags are the multi-process system's; all of them are added to one ``EventsExecutor`` and
the simulator's loop spins it; the recorder, which needs no answer, has an executor of its own that
the simulator's loop spins every 5 ms (``side_work``), so it takes its queues in batches rather than
waking the shared executor three times a tick. The messages still go through the middleware (rclpy has
no intra-process transport); what goes away is one process per node: no process wakeups and context
switches between the simulator, the layers and the recorder on every tick.

SIGINT/SIGTERM ends the simulator's loop; the executor then spins until the recorder has taken nothing
new for :data:`DRAIN_QUIET` s (it has everything published), each node's own clean-up runs (the bag is
closed) and the process exits. A node that cannot be built (a bad configuration) is one line on stderr,
exit code 2.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

from slip_sim.config import ConfigError
from slip_sim.nodes.sim_common import destroy_switcher
from slip_sim.shared.node_main import drain, run_node

SIMULATOR = "slip_sim.nodes.simulator"
RECORDER = "slip_sim.nodes.recorder"
#: wall s without a new message taken by the recorder before the container stops
DRAIN_QUIET = 0.5
DRAIN_LIMIT = 60.0


@dataclass(frozen=True)
class Composable:
    """How the container builds a node module's node and cleans it up (what the module's ``main`` does)."""

    build: Callable[[list[str]], Node]
    cleanup: Callable[[Any], None] | None = None


def _simulator(cli_args: list[str]) -> Node:
    from slip_sim.nodes.simulator import simulator_class

    return simulator_class(cli_args)(cli_args)


def _layer(module: str, cls: str) -> Callable[[list[str]], Node]:
    def build(cli_args: list[str]) -> Node:
        import importlib

        node: Node = getattr(importlib.import_module(module), cls)(cli_args=cli_args)
        return node

    return build


def _controller_manager(cli_args: list[str]) -> Node:
    from slip_control.nodes.controller_manager import ControllerManagerNode

    node = ControllerManagerNode(cli_args)
    if node.chain is None:
        raise ConfigError("composed with interface: hardware, the controller manager runs the estimator and the "
                          "real-time layer in its tick (chain:=estimator,real_time)")
    return node


def _recorder(cli_args: list[str]) -> Node:
    from slip_sim.nodes.recorder import RecorderNode

    return RecorderNode(cli_args)


def _finish_recorder(node: Any) -> None:
    node.finish()


MANAGER = "slip_control.nodes.controller_manager"
#: the node modules the container runs (``interface: hardware``: the controller manager with the estimator and
#: the real-time layer chained into its tick, its work done by the simulator's loop; a separate estimator runs
#: its own loop: not here)
COMPOSABLE: dict[str, Composable] = {
    SIMULATOR: Composable(_simulator, destroy_switcher),
    MANAGER: Composable(_controller_manager),
    "slip_control.nodes.real_time": Composable(_layer("slip_control.nodes.real_time", "RealTimeNode")),
    "slip_control.nodes.event_layer": Composable(_layer("slip_control.nodes.event_layer", "EventLayerNode")),
    "slip_control.nodes.stride_layer": Composable(_layer("slip_control.nodes.stride_layer", "StrideLayerNode")),
    "slip_control.nodes.one_leg_real_time": Composable(
        _layer("slip_control.nodes.one_leg_real_time", "OneLegRealTimeNode")),
    RECORDER: Composable(_recorder, _finish_recorder),
}


@dataclass
class Container:
    """The composed nodes (the simulator first), built from a spec."""

    spec: list[dict[str, Any]]
    nodes: list[tuple[str, Node]]

    def run(self) -> None:
        executor = EventsExecutor()
        recorder = next((node for module, node in self.nodes if module == RECORDER), None)
        for _, node in self.nodes:
            if node is not recorder:
                executor.add_node(node)
        simulator = next(node for module, node in self.nodes if module == SIMULATOR)
        manager = next((node for module, node in self.nodes if module == MANAGER), None)
        if manager is not None:  # interface: hardware: the control side's manager serves the layers' lifecycles
            for chained in manager.chain:  # type: ignore[attr-defined]
                executor.add_node(chained)
            manager.attach(executor)  # type: ignore[attr-defined]
            simulator.companion = manager.work  # type: ignore[attr-defined]
        else:
            simulator.switcher.serving = executor  # type: ignore[attr-defined]  # the layers' lifecycle services
        side = SingleThreadedExecutor()
        if recorder is not None:
            side.add_node(recorder)

            def take() -> None:
                side.spin_once(timeout_sec=0)  # a message's callback takes every queue (take_all)
                side.spin_once(timeout_sec=0)  # and the match report's timer

            simulator.side_work = take  # type: ignore[attr-defined]
        simulator.run(executor)  # type: ignore[attr-defined]
        if recorder is not None:
            def spin() -> None:
                executor.spin_once(timeout_sec=0.01)
                side.spin_once(timeout_sec=0.01)

            drain(spin, lambda: int(recorder.recorder.total), DRAIN_QUIET, DRAIN_LIMIT)  # type: ignore[attr-defined]

    def close(self) -> None:
        for module, node in reversed(self.nodes):
            cleanup = COMPOSABLE[module].cleanup
            if cleanup is not None:
                cleanup(node)
            if module != SIMULATOR:  # run_node destroys the simulator node
                node.destroy_node()


def read_spec(path: str) -> list[dict[str, Any]]:
    try:
        spec = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot read the composition {path}: {exc}") from None
    if not isinstance(spec, list) or not spec or not all(
            isinstance(e, dict) and e.get("module") in COMPOSABLE and isinstance(e.get("args"), list) for e in spec):
        raise ConfigError(f"{path}: expected a list of {{name, module, args}} with modules among {sorted(COMPOSABLE)}")
    if sum(e["module"] == SIMULATOR for e in spec) != 1:
        raise ConfigError(f"{path}: exactly one simulator")
    return spec


def build_container(spec: list[dict[str, Any]]) -> Container:
    ordered = sorted(spec, key=lambda e: e["module"] != SIMULATOR)
    nodes: list[tuple[str, Node]] = []
    for entry in ordered:
        nodes.append((entry["module"], COMPOSABLE[entry["module"]].build(["--ros-args", *entry["args"]])))
    return Container(ordered, nodes)


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv if argv is None else argv)
    if len(args) < 2:
        print("slip-container: error: give the composition file (slip-bringup --compose writes it)", file=sys.stderr)
        return 2
    spec_path = args[1]
    built: list[Container] = []

    def factory() -> Node:
        container = build_container(read_spec(spec_path))
        built.append(container)
        return container.nodes[0][1]  # the simulator: run_node destroys it last

    from slip_control.nodes.layer_node import USER_ERRORS
    from slip_control.runtime.switching import SwitchError
    from slip_sim.bags.errors import RecordingError

    return run_node("slip-container", factory, lambda node: built[0].run(),
                    (*USER_ERRORS, SwitchError, RecordingError, OSError), [args[0]],
                    lambda node: built[0].close(), own_signals=True)


if __name__ == "__main__":
    sys.exit(main())
