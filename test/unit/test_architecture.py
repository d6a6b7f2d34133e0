"""The tree keeps its architecture: no import cycles, pure cores, thin nodes and tools.

Read from the source files (ast), so a change that breaks a rule fails here
with the module named, before any graph runs.
"""

from __future__ import annotations

import ast
import re
import xml.etree.ElementTree as ET
from graphlib import CycleError, TopologicalSorter
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = sorted(p for p in (ROOT / "src").iterdir() if (p / "setup.py").is_file())
TOOLS = sorted((ROOT / "tools").glob("*.py"))
NODE_FILES = sorted((ROOT / "src").glob("*/*/*_node.py"))
MAX_TOOL_LINES = 300
MAX_NODE_LINES = 160
# Modules that hold the maths and the decisions: never rclpy (STYLE.md, habit 1).
PURE = [
    "qf_model",
    "qf_plant_sim.simulator",
    "qf_plant_sim.disturbance",
    "qf_agent.control",
    "qf_agent.failover",
    "qf_agent.agent_core",
    "qf_agent.guidance",
    "qf_agent.neighbours",
    "qf_agent.rate_guard",
    "qf_mission",
    "qf_ground_station.standby",
    "qf_ground_station.commander",
    "qf_ground_station.coordination",
    "qf_ground_station.formation_changes",
    "qf_analysis",
    "qf_bringup.clock_choice",
    "qf_client.errors",
    "qf_client.graph",
    "qf_client.outcome",
    "qf_client.requests",
    "qf_client.run_clock",
    "qf_core",
    "qf_agent.input_checks",
    "qf_agent.separation_guard",
    "qf_plant_sim.failsafe",
    "qf_plant_sim.control_gate",
    "qf_ground_station.goal_runner",
    "qf_bag.recording",
    "qf_bringup.crashes",
    "qf_bringup.node_spec",
    "qf_lockstep.clock_side",
    "qf_lockstep.inbox",
    "qf_lockstep.protocol",
    "qf_ros.cdr",
]


LAYERS = {
    "qf_core": 0,
    "qf_model": 1, "qf_mission": 1, "qf_ros": 1,
    "qf_lockstep": 2,
    "qf_agent": 3, "qf_plant_sim": 3, "qf_ground_station": 3, "qf_bag": 3,
    "qf_analysis": 4, "qf_client": 4,
    "qf_bench": 5,
    "qf_bringup": 6,
}
"""Each qf package's layer: a package imports only packages of lower layers.

0 the pure core (vocabulary, names, checks, signing, stamps); 1 the models (the
quadcopter, the mission) and the ROS runtime; 2 lockstep sim time (both sides); 3 the
nodes; 4 what reads their bags or drives their graph; 5 the benchmarks; 6 the
bring-up of a run (whose ``--clock auto`` times the maths of the bench)."""
MESSAGES = {"qf_interfaces", "tf2_msgs"}  # message packages, below every layer
RCLPY_INTERNALS = "qf_ros"
"""The one package that may use rclpy's private names (:mod:`qf_ros.rclpy_internals`)."""


def modules(package: Path) -> dict[str, Path]:
    """Dotted module name -> file, for every module of one src/ package."""
    found = {}
    for path in sorted((package / package.name).rglob("*.py")):
        parts = list(path.relative_to(package).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        found[".".join(parts)] = path
    return found


ALL_MODULES = {name: path for package in PACKAGES for name, path in modules(package).items()}


def imports_of(name: str, path: Path) -> set[str]:
    """Every module (dotted, absolute) that ``name`` imports, at any depth of its file."""
    is_package = path.name == "__init__.py"
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".")
                base = base[: len(base) - node.level + (1 if is_package else 0)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            found.add(module)
            found.update(f"{module}.{alias.name}" for alias in node.names)
    return {m for m in found if m}


def test_no_package_has_an_import_cycle_among_its_modules() -> None:
    for package in PACKAGES:
        own = modules(package)
        graph = {name: {m for m in imports_of(name, path) if m in own and m != name}
                 for name, path in own.items()}
        # a package importing its submodules to re-export them is not a cycle
        for name in graph:
            graph[name] -= {p for p in graph[name] if name.startswith(p + ".")}
        try:
            tuple(TopologicalSorter(graph).static_order())
        except CycleError as error:
            pytest.fail(f"{package.name}: import cycle {' -> '.join(error.args[1])}")


def test_the_flight_controller_does_not_depend_on_the_simulator() -> None:
    manifest = ET.parse(ROOT / "src/qf_agent/package.xml").getroot()
    depends = {e.text for e in manifest if e.tag.endswith("depend")}
    assert "qf_plant_sim" not in depends and "qf_model" in depends
    for name, path in modules(ROOT / "src/qf_agent").items():
        bad = {m for m in imports_of(name, path) if m.split(".")[0] == "qf_plant_sim"}
        assert not bad, f"{name} imports {sorted(bad)}"


@pytest.mark.parametrize("core", PURE)
def test_pure_cores_do_not_import_rclpy(core: str) -> None:
    members = {n: p for n, p in ALL_MODULES.items() if n == core or n.startswith(core + ".")}
    assert members, f"no module {core}"
    for name, path in members.items():
        ros = {m for m in imports_of(name, path)
               if m.split(".")[0] in ("rclpy", "rcl_interfaces", "qf_interfaces")}
        assert not ros, f"{name} imports {sorted(ros)}"


@pytest.mark.parametrize("tool", TOOLS, ids=[t.name for t in TOOLS])
def test_tools_are_thin_command_lines(tool: Path) -> None:
    lines = len(tool.read_text(encoding="utf-8").splitlines())
    assert lines < MAX_TOOL_LINES, f"{tool.name}: {lines} lines; move the logic into a package"


@pytest.mark.parametrize("node", NODE_FILES, ids=[n.name for n in NODE_FILES])
def test_node_files_are_thin_adapters(node: Path) -> None:
    lines = len(node.read_text(encoding="utf-8").splitlines())
    assert lines < MAX_NODE_LINES, f"{node.name}: {lines} lines; move logic into a pure core"


MESSAGE_MODULES = ("msg", "srv", "action")
"""The last part of the modules that hold ROS interface types (``qf_interfaces.msg``, ...)."""


def message_types(tree: ast.AST) -> set[str]:
    """The names a module imports from message modules (``from std_srvs.srv import Trigger``)."""
    return {alias.asname or alias.name for node in ast.walk(tree)
            if isinstance(node, ast.ImportFrom) and node.module
            and node.module.split(".")[-1] in MESSAGE_MODULES for alias in node.names}


def field_accesses(path: Path) -> list[str]:
    """Where a module reads or writes a field of a ROS message, as ``line: what``.

    A message is a parameter annotated with a message type (``msg: AgentStatus``,
    ``response: Trigger.Response``, ``CommandRelay | None``) or with ``Any`` (rclpy leaves
    an action's goal untyped), or a local made by calling a message type. An attribute of
    one read or written is a field access; so are a message type called with arguments
    (fields set by keyword) and an attribute set on anything but ``self``.
    """
    tree = ast.parse(path.read_text(encoding="utf-8"))
    types = message_types(tree)

    def is_type(expr: ast.expr) -> bool:
        return (isinstance(expr, ast.Name) and expr.id in types
                or isinstance(expr, ast.Attribute) and is_type(expr.value))

    def is_message(annotation: ast.expr | None) -> bool:
        return annotation is not None and (
            isinstance(annotation, ast.Name) and annotation.id == "Any"
            or any(is_type(n) for n in ast.walk(annotation) if isinstance(n, ast.expr)))

    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and is_type(node.func) and (node.args or node.keywords):
            found.add(f"{node.lineno}: {ast.unparse(node.func)}(...) sets fields")
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store) \
                and not (isinstance(node.value, ast.Name) and node.value.id == "self"):
            found.add(f"{node.lineno}: sets {ast.unparse(node)}")
    for function in ast.walk(tree):
        if not isinstance(function, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        arguments = function.args
        messages = {a.arg for a in arguments.posonlyargs + arguments.args + arguments.kwonlyargs
                    if is_message(a.annotation)}
        messages |= {target.id for node in ast.walk(function) if isinstance(node, ast.Assign)
                     and isinstance(node.value, ast.Call) and is_type(node.value.func)
                     for target in node.targets if isinstance(target, ast.Name)}
        found |= {f"{node.lineno}: reads {node.value.id}.{node.attr}"
                  for node in ast.walk(function) if isinstance(node, ast.Attribute)
                  and isinstance(node.ctx, ast.Load)
                  and isinstance(node.value, ast.Name) and node.value.id in messages
                  and not node.attr.startswith("_")}  # a ROS field begins with a letter
    return sorted(found, key=lambda line: int(line.split(":")[0]))


def touches_ros(name: str, path: Path) -> bool:
    return any(m.split(".")[0] == "rclpy" or m.split(".")[-1] in MESSAGE_MODULES
               for m in imports_of(name, path))


NODE_PACKAGES = sorted({n.parents[1] for n in NODE_FILES} - {ROOT / "src" / RCLPY_INTERNALS})
ADAPTERS = sorted(set(NODE_FILES) | {
    path for package in NODE_PACKAGES for name, path in modules(package).items()
    if path.name != "conversions.py" and touches_ros(name, path)})
"""The node files and every module of a node's package that uses rclpy or message types,
but its conversions module (qf_ros is the ROS runtime, not a node's package)."""
@pytest.mark.parametrize("adapter", ADAPTERS,
                         ids=[f"{a.parents[1].name}/{a.name}" for a in ADAPTERS])
def test_nodes_and_their_adapters_leave_message_fields_to_conversions(adapter: Path) -> None:
    accesses = field_accesses(adapter)
    assert not accesses, (f"{adapter.name} reads or writes message fields: {accesses}; "
                          "convert in the package's conversions.py")


def package_of(module: str) -> str:
    return module.split(".")[0]


def test_every_package_has_a_layer() -> None:
    assert {p.name for p in PACKAGES} - MESSAGES == set(LAYERS)


def test_no_package_imports_a_package_of_its_own_layer_or_above() -> None:
    for name, path in ALL_MODULES.items():
        own = package_of(name)
        for imported in imports_of(name, path):
            other = package_of(imported)
            assert other not in LAYERS or other == own or LAYERS[other] < LAYERS[own], (
                f"{name} (layer {LAYERS[own]}) imports {imported} (layer {LAYERS[other]})")


def test_the_mission_model_is_imported_from_qf_mission_only() -> None:
    for name, path in ALL_MODULES.items():
        if package_of(name) == "qf_ground_station":
            continue
        station = {m for m in imports_of(name, path) if package_of(m) == "qf_ground_station"}
        assert not station, f"{name} imports {sorted(station)}: the mission model is qf_mission"


def module_imports(name: str, path: Path) -> set[str]:
    """The qf modules ``name`` imports; ``from pkg import submodule`` imports the submodule
    only, ``from module import name`` the module."""
    is_package = path.name == "__init__.py"
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ""
            if node.level:
                base = name.split(".")
                base = base[: len(base) - node.level + (1 if is_package else 0)]
                module = ".".join(base + ([node.module] if node.module else []))
            for alias in node.names:
                sub = f"{module}.{alias.name}"
                found.add(sub if sub in ALL_MODULES else module)
    return {m for m in found if m in ALL_MODULES and m != name}


def test_the_tree_has_no_import_cycle() -> None:
    graph = {name: module_imports(name, path) for name, path in ALL_MODULES.items()}
    try:
        tuple(TopologicalSorter(graph).static_order())
    except CycleError as error:
        pytest.fail(f"import cycle {' -> '.join(error.args[1])}")


def rclpy_private_names() -> set[str]:
    """Private attribute names that rclpy's own classes set (``self._name = ...``)."""
    import rclpy

    found: set[str] = set()
    for path in Path(rclpy.__file__).parent.rglob("*.py"):
        found.update(re.findall(r"self\.(_[A-Za-z]\w*)\s*[:=]", path.read_text(encoding="utf-8")))
    return {n for n in found if not n.startswith("__")}


def own_attributes(tree: ast.AST) -> set[str]:
    """Attribute names a module's own classes set: ``self.x = ...`` (tuples too) and
    class-level ``x = ...`` or ``x: T``."""
    found: set[str] = set()
    for node in ast.walk(tree):
        targets: list[ast.expr] = []
        if isinstance(node, ast.Assign):
            targets = list(node.targets)
        elif isinstance(node, ast.AnnAssign | ast.AugAssign):
            targets = [node.target]
        for target in targets:
            for leaf in ast.walk(target):
                if isinstance(leaf, ast.Attribute) and isinstance(leaf.value, ast.Name) \
                        and leaf.value.id == "self":
                    found.add(leaf.attr)
                elif isinstance(leaf, ast.Name):
                    found.add(leaf.id)
    return found


def test_only_qf_ros_uses_private_names_of_rclpy() -> None:
    private = rclpy_private_names()
    assert "_time_source" in private  # the scan finds what qf_ros.rclpy_internals uses
    for name, path in ALL_MODULES.items():
        if package_of(name) == RCLPY_INTERNALS:
            continue
        text = path.read_text(encoding="utf-8")
        imported = {m for m in imports_of(name, path) if m.startswith("rclpy.impl")}
        assert not imported, f"{name} imports {sorted(imported)}: use qf_ros.rclpy_internals"
        own = own_attributes(ast.parse(text))
        used = {m for m in re.findall(r"\w\.(_[A-Za-z]\w*)\b", text) if m in private} - own
        assert not used, f"{name} reads rclpy's private {sorted(used)}: use qf_ros.rclpy_internals"
