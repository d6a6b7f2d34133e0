"""One registry of node kinds: the container, a node alone and setup.py all use it."""

from __future__ import annotations

import ast
import importlib
import runpy
from pathlib import Path

import pytest

from qf_bringup.container import node_class
from qf_bringup.node_spec import NodeSpec, SpecError
from qf_core.node_kinds import ENTRY_POINTS, NodeKind, console_scripts

ROOT = Path(__file__).resolve().parents[2]


def test_every_kind_has_an_entry_point() -> None:
    assert set(ENTRY_POINTS) == set(NodeKind)


@pytest.mark.parametrize("kind", list(NodeKind))
def test_the_container_builds_the_class_and_a_node_alone_runs_the_module(kind: NodeKind) -> None:
    entry = ENTRY_POINTS[kind]
    assert node_class(kind).__name__ == entry.node_class
    assert callable(importlib.import_module(entry.module).main)
    spec = NodeSpec(kind, "/formation1/quad1", {"formation": 1})
    assert spec.command()[3] == entry.module  # python -m qf_ros.bootstrap MODULE
    assert f"__node:={kind}" in spec.command() and spec.name == f"/formation1/quad1/{kind}"


@pytest.mark.parametrize("package", sorted({e.package for e in ENTRY_POINTS.values()}))
def test_setup_py_declares_the_registry_s_executables(package: str) -> None:
    setup = ROOT / "src" / package / "setup.py"
    calls = [n for n in ast.walk(ast.parse(setup.read_text(encoding="utf-8")))
             if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "console_scripts"]
    assert calls, f"{setup} does not take its executables from qf_core.node_kinds"
    registry = runpy.run_path(str(ROOT / "src/qf_core/qf_core/node_kinds.py"))
    assert registry["console_scripts"](package) == console_scripts(package)
    assert console_scripts(package)


def test_a_node_spec_reads_back_what_it_writes_and_names_a_bad_field() -> None:
    spec = NodeSpec(NodeKind.AGENT, "/formation2/quad5", {"agent": 5, "mass": 2.0}, 2, 5)
    assert NodeSpec.from_json(spec.as_json(), "spec.nodes[0]") == spec
    with pytest.raises(SpecError, match=r"spec\.nodes\[3\]\.agent: expected a number >= 0"):
        NodeSpec.from_json({**spec.as_json(), "agent": -1}, "spec.nodes[3]")
