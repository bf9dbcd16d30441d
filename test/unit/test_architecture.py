"""The layers import downward only, and no module imports itself back (docs/architecture.md).

Every ``import`` counts, at module level or inside a function (a lazy import that hides a cycle is still a
cycle); ``if TYPE_CHECKING:`` blocks do not run and are skipped.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from support import ROOT

PACKAGES = ("slip_sim", "slip_control", "slip_msgs_py")

#: layer of each module, by the longest matching dotted prefix; lower numbers are lower layers
LAYERS: dict[str, tuple[int, str]] = {
    "slip_sim": (0, "core"),
    "slip_sim.shared": (0, "core"),
    "slip_sim.shared.node_main": (3, "ROS adapters"),
    "slip_sim.config": (0, "core"),
    "slip_sim.closed_loop": (0, "core"),
    "slip_sim.progress": (0, "core"),
    "slip_sim.models": (0, "core"),
    "slip_sim.runtime": (0, "core"),
    "slip_sim.plants": (0, "core"),
    "slip_sim.fast": (0, "core"),
    "slip_control": (0, "core"),
    "slip_control.laws": (0, "core"),
    "slip_msgs_py": (1, "wire schema"),
    "slip_sim.analysis": (2, "analysis"),
    "slip_sim.bags": (2, "analysis"),
    "slip_sim.nodes": (3, "ROS adapters"),
    "slip_sim.ros": (3, "ROS adapters"),
    "slip_control.nodes": (3, "ROS adapters"),
    "slip_sim.figures": (4, "presentation"),
    "slip_sim.cli": (4, "presentation"),
}
ROS_MESSAGES = ("builtin_interfaces", "sensor_msgs", "std_msgs", "geometry_msgs", "nav_msgs", "visualization_msgs",
                "diagnostic_msgs", "lifecycle_msgs", "rosgraph_msgs", "rcl_interfaces", "std_srvs")
#: third-party packages a layer must not import
BANNED: dict[str, tuple[str, ...]] = {
    "core": ("rclpy", "matplotlib", "PIL", "argparse", "rosbags", "mcap", *ROS_MESSAGES),
    "wire schema": ("matplotlib", "PIL", "argparse", "rosbags", "mcap"),
    "analysis": ("rclpy", "matplotlib", "PIL", "argparse"),
    "ROS adapters": ("matplotlib", "PIL"),
    "presentation": (),
}
#: layers that compute and return: they never write to the terminal themselves
QUIET = ("core", "wire schema", "analysis")
#: the one core module whose job is writing progress lines (to the stream it is given)
WRITERS = ("slip_sim.progress",)


def modules() -> dict[str, Path]:
    found: dict[str, Path] = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            found[name] = path
    return found


MODULES = modules()


def layer_of(module: str) -> tuple[int, str]:
    prefixes = [p for p in LAYERS if module == p or module.startswith(p + ".")]
    if not prefixes:
        raise AssertionError(f"{module} is in no layer: add its package to LAYERS (and docs/architecture.md)")
    return LAYERS[max(prefixes, key=len)]


def _skip_type_checking(tree: ast.Module) -> Iterator[ast.AST]:
    """Every node, except those under ``if TYPE_CHECKING:``."""
    stack: list[ast.AST] = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            stack.extend(node.orelse)
            continue
        yield node
        stack.extend(ast.iter_child_nodes(node))


def imports(module: str, path: Path) -> tuple[set[str], set[str]]:
    """(project modules, top-level third-party/stdlib packages) that ``module`` imports."""
    ours: set[str] = set()
    others: set[str] = set()
    for node in _skip_type_checking(ast.parse(path.read_text(), str(path))):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                if path.name != "__init__.py":
                    base = base[:-1]
                base = base[: len(base) - (node.level - 1)]
                target = ".".join([*base, *([node.module] if node.module else [])])
            else:
                target = node.module or ""
            names = [target, *(f"{target}.{alias.name}" for alias in node.names)]
        for name in names:
            if name.split(".")[0] in PACKAGES:
                if name in MODULES and name != module:
                    ours.add(name)
            elif name:
                others.add(name.split(".")[0])
    return ours, others


GRAPH = {module: imports(module, path) for module, path in MODULES.items()}


def test_every_module_has_a_layer() -> None:
    for module in MODULES:
        layer_of(module)


def test_layers_import_downward_only() -> None:
    upward = []
    for module, (ours, _) in GRAPH.items():
        level, name = layer_of(module)
        for target in sorted(ours):
            target_level, target_name = layer_of(target)
            if target_level > level:
                upward.append(f"{module} ({name}) imports {target} ({target_name})")
    assert not upward, "\n".join(upward)


@pytest.mark.parametrize("layer", sorted(BANNED))
def test_layer_keeps_out_of_banned_packages(layer: str) -> None:
    found = []
    for module, (_, others) in GRAPH.items():
        if layer_of(module)[1] == layer:
            found += [f"{module} imports {package}" for package in sorted(others & set(BANNED[layer]))]
    assert not found, "\n".join(found)


def test_libraries_do_not_print() -> None:
    found = []
    for module, path in MODULES.items():
        if layer_of(module)[1] not in QUIET or module in WRITERS:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "print":
                found.append(f"{module}:{node.lineno} calls print")
            if (isinstance(node, ast.Attribute) and node.attr in ("stdout", "stderr")
                    and isinstance(node.value, ast.Name) and node.value.id == "sys"):
                found.append(f"{module}:{node.lineno} uses sys.{node.attr}")
    assert not found, "\n".join(found)


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components with more than one module (the import cycles)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []
    counter = 0

    def visit(v: str) -> None:
        nonlocal counter
        index[v] = low[v] = counter
        counter += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return cycles


#: the plant side: models, tick plants and sensor models; they never import control
PLANT = ("slip_sim.models", "slip_sim.runtime", "slip_sim.plants")
#: the simulator nodes host, with ``interface: truth``, the control runtime's objects (the controller
#: manager's front, references, watchdog, safe policy) in their process, and use nothing else of the control
#: side; with ``interface: hardware`` the biped's is a plant only (test_ros_hardware checks its graph)
SIMULATOR_NODES = ("slip_sim.nodes.simulator", "slip_sim.nodes.one_leg_simulator", "slip_sim.nodes.sim_common",
                   "slip_sim.nodes.mujoco_plant")
SIMULATOR_NODES_MAY_USE = ("slip_control.runtime", "slip_control.nodes.switching")
#: what the control side's core (laws, estimator, control runtime) may import of slip_sim: the shared core
#: and the models' physics functions (model-based control: kinematics, momentum), never a plant or a node
CONTROL_CORE = ("slip_control", "slip_control.laws", "slip_control.estimation", "slip_control.runtime")
CONTROL_MAY_USE = ("slip_sim.shared", "slip_sim.models")
#: what the control side's ROS nodes may import of slip_sim besides: the configuration loader (a layer
#: node reads its default gains from a model YAML) and the model registry it uses
CONTROL_NODES_MAY_USE = (*CONTROL_MAY_USE, "slip_sim.config", "slip_sim.closed_loop.registry")


def _under(module: str, prefixes: tuple[str, ...]) -> bool:
    return any(module == p or module.startswith(p + ".") for p in prefixes)


def _targets(module: str) -> list[str]:
    """What ``module`` imports, without a package it only names in ``from package import module``."""
    ours = GRAPH[module][0]
    return sorted(t for t in ours if not any(o.startswith(t + ".") for o in ours))


def test_plants_never_import_control() -> None:
    found = [f"{m} imports {t}" for m in GRAPH if _under(m, PLANT) for t in _targets(m) if _under(t, ("slip_control",))]
    assert not found, "\n".join(found)


def test_the_simulator_nodes_use_only_the_runtime_and_the_manager_front_of_the_control_side() -> None:
    found = [f"{m} imports {t}" for m in GRAPH if _under(m, SIMULATOR_NODES) for t in _targets(m)
             if _under(t, ("slip_control",)) and not _under(t, SIMULATOR_NODES_MAY_USE)]
    assert not found, "\n".join(found)


@pytest.mark.parametrize(("side", "allowed"), [(CONTROL_CORE, CONTROL_MAY_USE),
                                               (("slip_control.nodes",), CONTROL_NODES_MAY_USE)])
def test_control_imports_only_the_shared_core_and_physics(side: tuple[str, ...], allowed: tuple[str, ...]) -> None:
    nodes = ("slip_control.nodes",)
    modules = [m for m in GRAPH if _under(m, side) and not (side == CONTROL_CORE and _under(m, nodes))]
    assert modules
    found = [f"{m} imports {t}" for m in modules for t in _targets(m)
             if _under(t, ("slip_sim",)) and not _under(t, allowed)]
    assert not found, "\n".join(found)


def test_the_shared_core_imports_neither_side() -> None:
    sides = (*PLANT, "slip_sim.nodes", "slip_sim.closed_loop", "slip_sim.fast", "slip_control")
    found = [f"{m} imports {t}" for m in GRAPH if _under(m, ("slip_sim.shared",)) for t in _targets(m)
             if _under(t, sides)]
    assert not found, "\n".join(found)


def test_no_import_cycles() -> None:
    cycles = strongly_connected({module: ours for module, (ours, _) in GRAPH.items()})
    assert not cycles, "\n".join(" <-> ".join(c) for c in cycles)


def test_cycle_finder_finds_a_cycle() -> None:
    assert strongly_connected({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert strongly_connected({"a": {"b"}, "b": set()}) == []


#: no class over this many lines or methods without a reason written at its top (its docstring has a line
#: starting with LARGE_BECAUSE), or listed in LARGE_CLASSES
MAX_CLASS_LINES = 300
MAX_CLASS_METHODS = 20
LARGE_BECAUSE = "Large because"
SIZE_CHECKED = ("slip_sim", "slip_control")
#: large classes whose reason is not (yet) at their top: none; a new entry needs a reason here
LARGE_CLASSES: dict[str, str] = {}


@dataclass(frozen=True)
class ClassSize:
    name: str  # dotted, within its module (Outer.Inner)
    lines: int
    methods: int
    reason: str  # its docstring's line starting with LARGE_BECAUSE, or ""

    @property
    def large(self) -> bool:
        return self.lines > MAX_CLASS_LINES or self.methods > MAX_CLASS_METHODS


def class_sizes(source: str) -> list[ClassSize]:
    """Every class of ``source`` (nested ones too): its lines, its own methods (defs in its body), its reason."""
    sizes: list[ClassSize] = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.ClassDef):
                doc = ast.get_docstring(child) or ""
                reason = next((line.strip() for line in doc.splitlines()
                               if line.strip().startswith(LARGE_BECAUSE)), "")
                methods = sum(isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) for n in child.body)
                sizes.append(ClassSize(prefix + child.name, (child.end_lineno or child.lineno) - child.lineno + 1,
                                       methods, reason))
                visit(child, f"{prefix}{child.name}.")
            else:
                visit(child, prefix)

    visit(ast.parse(source), "")
    return sizes


def large_classes() -> dict[str, ClassSize]:
    """The classes of slip_sim and slip_control over the limits, by ``module.Class``."""
    return {f"{module}.{size.name}": size for module, path in MODULES.items() if _under(module, SIZE_CHECKED)
            for size in class_sizes(path.read_text()) if size.large}


def test_no_class_is_large_without_a_reason_at_its_top() -> None:
    found = [f"{name}: {size.lines} lines, {size.methods} methods (limits {MAX_CLASS_LINES}, {MAX_CLASS_METHODS}): "
             f"split it, or say why at its top ('{LARGE_BECAUSE} ...' in its docstring)"
             for name, size in large_classes().items() if not size.reason and name not in LARGE_CLASSES]
    assert not found, "\n".join(found)


def test_every_listed_large_class_is_still_large() -> None:
    """An entry of LARGE_CLASSES whose class was split (or moved) goes."""
    large = large_classes()
    assert [name for name in LARGE_CLASSES if name not in large] == []


def test_the_class_size_rule_counts_lines_methods_and_reasons() -> None:
    many = "class Many:\n" + "".join(f"    def m{i}(self) -> None:\n        pass\n" for i in range(21))
    long = "class Long:\n    '''Long.\n\n    Large because it must be.'''\n" + "    x = 1\n" * 300
    small = "class Small:\n    class Inner:\n        def a(self) -> None: ...\n    def b(self) -> None: ...\n"
    sizes = {s.name: s for s in class_sizes(many + long + small)}
    assert (sizes["Many"].methods, sizes["Many"].large, sizes["Many"].reason) == (21, True, "")
    assert (sizes["Long"].lines, sizes["Long"].large, sizes["Long"].reason) == (304, True, "Large because it must be.")
    assert (sizes["Small"].methods, sizes["Small.Inner"].methods, sizes["Small"].large) == (1, 1, False)
