"""Every node subscribes to exactly what its kind declares, which the lockstep clock counts.

The nodes are built from the bring-up's own :class:`~qf_bringup.node_spec.NodeSpec`
of a mission (their parameters as a run gives them), each in a private ``Context`` on a
private domain (:data:`DOMAIN_ID`), and their subscriptions read from rclpy. On the
wall clock they are the declaration (:data:`qf_bringup.subscriptions.DECLARATIONS`); in
lockstep the protocol's own topics come on top (``/clock``, the clock's table and, for a
plant, the steps), which the clock counts per process.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from spinning import private_context, spin_until

from qf_bringup import processes as proc
from qf_bringup.node_spec import NodeSpec
from qf_bringup.subscriptions import DECLARATIONS, monitor_subscriptions
from qf_core.node_kinds import ENTRY_POINTS, NodeKind
from qf_lockstep.protocol import CLOCK_TOPIC, STEP_TOPIC, SUBSCRIBERS_TOPIC
from qf_mission import load_mission

ROOT = Path(__file__).resolve().parents[2]
MISSION_FILE = ROOT / "missions" / "test_two_formations.yaml"
MISSION = load_mission(MISSION_FILE)
QUADS = [(f.id, a.id) for f in MISSION.formations for a in f.agents]
DOMAIN_ID = 119
"""Private ROS domain of the test (run_mission.py picks 1-100)."""
TIMEOUT = 15.0  # [s] longest wait for discovery
LOCKSTEP_TOPICS = {NodeKind.PLANT: {CLOCK_TOPIC, SUBSCRIBERS_TOPIC, STEP_TOPIC},
                   NodeKind.AGENT: {CLOCK_TOPIC, SUBSCRIBERS_TOPIC},
                   NodeKind.GROUND_STATION: {CLOCK_TOPIC, SUBSCRIBERS_TOPIC}}
"""What lockstep adds to a node alone in its process: its time source's ``/clock``, the
participant's table until its first acknowledgement, a plant's steps."""


@pytest.fixture
def context() -> Iterator[Any]:
    with private_context(DOMAIN_ID) as made:
        yield made


def spec_of(kind: NodeKind, lockstep: bool) -> NodeSpec:
    """The mission's node of ``kind`` in formation 2 (a station with a peer, an agent with
    relay neighbours and watched neighbours), on the wall clock or in lockstep."""
    nodes = proc.mission_nodes(MISSION, MISSION_FILE, Path("/tmp/bag"), lockstep=lockstep)
    spec = next(n for n in nodes if n.kind == kind and n.formation == 2)
    if kind in (NodeKind.AGENT, NodeKind.GROUND_STATION):
        spec.parameters["signing"] = False  # no keys in a unit test
    return spec


def build(spec: NodeSpec, context: Any) -> Any:
    import importlib

    from rclpy.parameter import Parameter

    entry = ENTRY_POINTS[spec.kind]
    node_class = getattr(importlib.import_module(entry.module), entry.node_class)
    return node_class(context=context, namespace=spec.namespace, parameter_overrides=[
        Parameter(name, value=value) for name, value in spec.parameters.items()])


def subscribed(node: Any) -> set[str]:
    return {s.topic_name for s in node.subscriptions}


@pytest.mark.parametrize("lockstep", [False, True], ids=["wall", "lockstep"])
@pytest.mark.parametrize("kind", [NodeKind.PLANT, NodeKind.AGENT, NodeKind.GROUND_STATION])
def test_a_node_subscribes_to_exactly_its_declared_topics(
        kind: NodeKind, lockstep: bool, context: Any) -> None:
    spec = spec_of(kind, lockstep)
    declared = DECLARATIONS[kind](spec, QUADS)
    assert isinstance(declared, frozenset) and declared
    node = build(spec, context)
    try:
        extra = LOCKSTEP_TOPICS[kind] if lockstep else set()
        assert subscribed(node) == declared | extra
    finally:
        node.destroy_node()


def test_the_declarations_name_each_quadcopter_input() -> None:
    agent = DECLARATIONS[NodeKind.AGENT](spec_of(NodeKind.AGENT, True), QUADS)
    station = DECLARATIONS[NodeKind.GROUND_STATION](spec_of(NodeKind.GROUND_STATION, True),
                                                    QUADS)
    agents = [a for f, a in QUADS if f == 2]
    first = agents[0]
    assert {f"/formation2/quad{first}/odom", f"/formation2/quad{first}/uplink"} <= agent
    assert {f"/formation2/quad{a}/status" for a in agents} <= station
    assert "/formation1/ground_station/status" in station  # its peer's heartbeat


def test_the_monitor_subscribes_to_exactly_its_declared_topics(context: Any) -> None:
    from qf_bringup.monitor import MissionMonitor

    formations = list(MISSION.formation_ids)
    monitor = MissionMonitor(QUADS, formations, live_faults=True, context=context)
    try:
        assert subscribed(monitor) == monitor_subscriptions(QUADS, formations, True).topics
        monitor.watch_agent(2, 99)  # a quadcopter taken in live
        assert subscribed(monitor) == monitor_subscriptions(
            [*QUADS, (2, 99)], formations, True).topics
    finally:
        monitor.destroy_node()


def test_the_recorder_subscribes_to_every_topic_with_a_publisher_it_declares(
        context: Any, tmp_path: Path) -> None:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import String

    spec = NodeSpec(NodeKind.RECORDER, "/", {
        "bag_path": str(tmp_path / "bag"), "discovery_period": 0.05,
        "exclude_topics": ["/rosout", "/parameter_events", "/formation2/quad4/odom"]})
    declared = DECLARATIONS[NodeKind.RECORDER](spec, QUADS)
    recorder = build(spec, context)
    talker = rclpy.create_node("talker", context=context)
    executor = SingleThreadedExecutor(context=context)
    topics = ("/formation2/quad4/status", "/formation2/quad4/odom", "/formation2/quad4/relay")
    try:
        for topic in topics:
            talker.create_publisher(String, topic, 10)
        for node in (recorder, talker):
            executor.add_node(node)
        wanted = {t for t in topics if t in declared}
        assert wanted == {"/formation2/quad4/status", "/formation2/quad4/relay"}
        spin_until(executor, lambda: wanted <= subscribed(recorder), TIMEOUT)
        end = time.monotonic() + 0.3  # some more discovery periods: nothing else comes
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        assert all(t in declared for t in subscribed(recorder))
        assert "/formation2/quad4/odom" not in subscribed(recorder)
    finally:
        executor.shutdown()
        talker.destroy_node()
        recorder.destroy_node()
