"""The lockstep clock's table comes from the nodes' declared subscriptions, and equals the
hand-written table it replaced, for every shipped mission, layout and crash.

``hand_written_table`` is the bring-up's former ``expected_subscribers``: who subscribes
to what, written out a second time. It is kept here only as the reference.
"""

from __future__ import annotations

from collections.abc import Collection
from pathlib import Path

import pytest

from qf_bringup import processes as proc
from qf_bringup.node_spec import NodeSpec
from qf_bringup.subscriptions import DECLARATIONS, lockstep_table
from qf_core.names import quad_namespace, quad_topic, station_status_topic
from qf_core.node_kinds import QUADCOPTER_KINDS, NodeKind
from qf_lockstep.protocol import CLOCK_TOPIC, STEP_TOPIC
from qf_mission import Mission, load_mission

ROOT = Path(__file__).resolve().parents[2]
MISSIONS = sorted((ROOT / "missions").glob("*.yaml"))


def hand_written_table(nodes: list[NodeSpec], processes: list[list[NodeSpec]],
                       recorded_where_produced: Collection[str]) -> dict[str, int]:
    """The table as it was written by hand before the nodes declared their subscriptions."""
    quads = [n for n in nodes if n.kind == NodeKind.AGENT]
    kinds = {(n.kind, n.formation, n.agent) for n in nodes}
    recorder = int(any(n.kind == NodeKind.RECORDER for n in nodes))
    monitor = 1

    def listed(node: NodeSpec, name: str) -> list[object]:
        value = node.parameters.get(name, [])
        return list(value) if isinstance(value, list | tuple) else []

    def alive(kind: NodeKind, formation: int, agent: int = 0) -> int:
        return int((kind, formation, agent) in kinds)

    expected: dict[str, int] = {"/clock": len(processes),
                                STEP_TOPIC: sum(any(n.kind == NodeKind.PLANT for n in g)
                                                for g in processes)}
    for f, i in sorted({(n.formation, n.agent) for n in nodes if n.kind in QUADCOPTER_KINDS}):
        for name, reader in (("odom", NodeKind.AGENT), ("control", NodeKind.PLANT)):
            topic = quad_topic(f, i, name)
            expected[topic] = (alive(reader, f, i)
                               + (0 if topic in recorded_where_produced else recorder))
        expected[quad_topic(f, i, "uplink")] = alive(NodeKind.AGENT, f, i) + recorder
        watchers = sum(quad_namespace(f, i) in listed(b, "watch_namespaces") for b in quads)
        expected[quad_topic(f, i, "status")] = (recorder + monitor
                                                + alive(NodeKind.GROUND_STATION, f)
                                                + watchers)
        listeners = sum(i in listed(b, "relay_neighbours") for b in quads if b.formation == f)
        relay = quad_topic(f, i, "relay")
        expected[relay] = (0 if relay in recorded_where_produced else recorder) + listeners
    for st in (n for n in nodes if n.kind == NodeKind.GROUND_STATION):
        peer = int(st.parameters.get("peer_formation", 0))
        expected[station_status_topic(st.formation)] = (recorder + monitor
                                                        + (alive(NodeKind.GROUND_STATION, peer)
                                                           if peer else 0))
    return expected


def lockstep_run(mission_file: Path, layout: str) -> tuple[Mission, list[proc.NodeProcess],
                                                             tuple[str, ...]]:
    """The processes of a lockstep run of the mission, as :class:`qf_bringup.run.Run` makes
    them (composed processes record their own topics)."""
    mission = load_mission(mission_file)
    nodes = proc.mission_nodes(mission, mission_file, Path("/tmp/bag"), lockstep=True)
    processes = proc.group_processes(nodes, layout, cores=2)
    return mission, processes, proc.record_where_produced(processes)


def both_tables(mission: Mission, processes: list[proc.NodeProcess],
                recorded: tuple[str, ...]) -> tuple[dict[str, int], dict[str, int]]:
    groups = [p.nodes for p in processes]
    quads = [(f.id, a.id) for f in mission.formations for a in f.agents]
    derived = lockstep_table(groups, quads, mission.formation_ids)
    return derived, hand_written_table([n for g in groups for n in g], groups, recorded)


def test_every_kind_of_node_declares_its_subscriptions() -> None:
    assert set(DECLARATIONS) == set(NodeKind)


@pytest.mark.parametrize("layout", proc.LAYOUTS)
@pytest.mark.parametrize("mission_file", MISSIONS, ids=[m.stem for m in MISSIONS])
def test_the_declared_table_equals_the_hand_written_one(mission_file: Path, layout: str) -> None:
    derived, reference = both_tables(*lockstep_run(mission_file, layout))
    assert derived == reference
    assert derived[CLOCK_TOPIC] >= 2 and any(n > 1 for n in derived.values())


@pytest.mark.parametrize("layout", proc.LAYOUTS)
@pytest.mark.parametrize("mission_file", MISSIONS, ids=[m.stem for m in MISSIONS])
def test_the_table_of_the_processes_still_alive_equals_the_hand_written_one(
        mission_file: Path, layout: str) -> None:
    mission, processes, recorded = lockstep_run(mission_file, layout)
    for dead in processes:  # the table made again after one process died
        alive = [p for p in processes if p is not dead]
        derived, reference = both_tables(mission, alive, recorded)
        assert derived == reference, dead.label


def test_a_composed_formation_counts_no_recorder_on_what_it_records_itself() -> None:
    mission, processes, recorded = lockstep_run(ROOT / "missions" / "paper_scenario.yaml",
                                                "per-formation")
    derived, _ = both_tables(mission, processes, recorded)
    assert "/formation2/quad5/odom" in recorded
    assert derived["/formation2/quad5/odom"] == 1  # its agent only
    assert derived["/formation2/quad5/uplink"] == 2  # its agent and the recorder
