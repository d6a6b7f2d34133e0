"""The mission model's modules (``qf_mission``) form layers: top-level imports only, no
cycle, the model at the bottom with the geofence and the disturbance beneath it."""

from __future__ import annotations

import ast
from graphlib import CycleError, TopologicalSorter
from pathlib import Path

import pytest

import qf_mission

PACKAGE = 'qf_mission'
SOURCES = {path.stem: path for path in Path(qf_mission.__file__).parent.glob('*.py')}


def imported_modules(node: ast.Import | ast.ImportFrom) -> list[str]:
    """Mission modules one import statement names (``__init__`` for the package itself)."""
    if isinstance(node, ast.Import):
        targets = [alias.name for alias in node.names]
    else:
        module = PACKAGE if node.level else node.module or ''
        if node.level and node.module:
            module = f'{PACKAGE}.{node.module}'
        if module != PACKAGE:
            targets = [module]
        else:  # from the package: a submodule by name, or a name the package exports
            targets = [f'{PACKAGE}.{alias.name}' if alias.name in SOURCES else PACKAGE
                       for alias in node.names]
    found = []
    for target in targets:
        if target == PACKAGE:
            found.append('__init__')
        elif target.startswith(PACKAGE + '.'):
            found.append(target[len(PACKAGE) + 1:].split('.')[0])
    return found


def import_graph() -> dict[str, set[str]]:
    """Mission module -> the mission modules it imports."""
    graph: dict[str, set[str]] = {}
    for name, path in SOURCES.items():
        tree = ast.parse(path.read_text(encoding='utf-8'))
        graph[name] = {module for node in ast.walk(tree)
                       if isinstance(node, (ast.Import, ast.ImportFrom))
                       for module in imported_modules(node)} - {name}
    return graph


def test_mission_modules_import_each_other_without_a_cycle() -> None:
    graph = import_graph()
    try:
        order = list(TopologicalSorter(graph).static_order())
    except CycleError as error:  # pragma: no cover - the failure message is the point
        pytest.fail(f'import cycle among the mission modules: {error.args[1]}')
    assert order.index('model') < order.index('virtual_leader') < order.index('separation')
    assert order.index('separation') < order.index('checks') < order.index('mission_file')


LEAVES = {'geofence', 'disturbance'}
"""Mission settings the model is made of; they import no other mission module."""


def test_the_model_imports_only_the_leaves_and_the_leaves_nothing() -> None:
    graph = import_graph()
    assert graph['model'] <= LEAVES
    assert all(graph[leaf] == set() for leaf in LEAVES)


def test_trajectory_and_separation_import_only_the_model_and_each_other() -> None:
    graph = import_graph()
    assert graph['virtual_leader'] == {'model'}
    assert graph['separation'] == {'model', 'virtual_leader'}


@pytest.mark.parametrize('name', sorted(SOURCES))
def test_mission_module_imports_only_at_its_top_level(name: str) -> None:
    tree = ast.parse(SOURCES[name].read_text(encoding='utf-8'))
    top = {id(node) for node in tree.body}
    nested = [node.lineno for node in ast.walk(tree)
              if isinstance(node, (ast.Import, ast.ImportFrom)) and id(node) not in top]
    assert nested == [], f'{name}.py imports inside a function or class at lines {nested}'


@pytest.mark.parametrize('name', sorted(SOURCES))
def test_mission_module_does_not_import_rclpy(name: str) -> None:
    tree = ast.parse(SOURCES[name].read_text(encoding='utf-8'))
    modules = {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import)
               for alias in node.names}
    modules |= {node.module or '' for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    assert not any(m == 'rclpy' or m.startswith('rclpy.') for m in modules)
