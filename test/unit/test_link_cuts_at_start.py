"""Link cuts given at start-up (``-p cut_uplinks:=[2]``, ``-p cut_relays_from:=[1]``) hold
from the first message, as the same values set live do; an unknown quadcopter is refused
before anything flies, named.

The station and the agent are the real node classes, built in a private rclpy
``Context`` on a private domain (:data:`DOMAIN_ID`, outside the range
``run_mission.py`` picks from), from the mission's own node specs.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from spinning import private_context

from qf_bringup import processes as proc
from qf_core.node_kinds import ENTRY_POINTS, NodeKind
from qf_mission import load_mission

ROOT = Path(__file__).resolve().parents[2]
MISSION_FILE = ROOT / "missions" / "test_two_formations.yaml"
DOMAIN_ID = 121
"""Private ROS domain of the test (run_mission.py picks 1-100)."""


@pytest.fixture
def context() -> Iterator[Any]:
    with private_context(DOMAIN_ID) as made:
        yield made


def build(kind: NodeKind, context: Any, **parameters: object) -> Any:
    """The mission's node of ``kind`` in formation 1, unsigned, with ``parameters`` set."""
    from rclpy.parameter import Parameter

    mission = load_mission(MISSION_FILE)
    nodes = proc.mission_nodes(mission, MISSION_FILE, Path("/tmp/bag"), lockstep=False)
    spec = next(n for n in nodes if n.kind == kind and n.formation == 1)
    values = {**spec.parameters, "signing": False, **parameters}  # no keys in a unit test
    entry = ENTRY_POINTS[kind]
    node_class = getattr(importlib.import_module(entry.module), entry.node_class)
    return node_class(context=context, namespace=spec.namespace, parameter_overrides=[
        Parameter(name, value=value) for name, value in values.items()])


def test_a_station_started_with_cut_uplinks_sends_nothing_on_them(context: Any) -> None:
    station = build(NodeKind.GROUND_STATION, context, cut_uplinks=[2])
    try:
        assert station.links.cut == {2}
    finally:
        station.destroy_node()


def test_a_station_refuses_a_start_up_cut_to_a_quadcopter_it_has_no_uplink_to(
        context: Any) -> None:
    with pytest.raises(ValueError, match=r"cut_uplinks: unknown agents \[9\]"):
        build(NodeKind.GROUND_STATION, context, cut_uplinks=[9])


def test_an_agent_started_with_cut_relays_drops_them_from_the_first(context: Any) -> None:
    agent = build(NodeKind.AGENT, context, cut_relays_from=[2, 0])
    try:
        assert agent._commands.cut_relays == {2}
    finally:
        agent.destroy_node()
    plain = build(NodeKind.AGENT, context)
    try:
        assert plain._commands.cut_relays == frozenset()  # the default [0]: none
    finally:
        plain.destroy_node()
