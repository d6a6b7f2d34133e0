"""Process layouts: the same nodes, grouped into processes by the layout."""

from __future__ import annotations

from pathlib import Path

import pytest

from qf_bringup.container import SpecError, parse_spec
from qf_bringup.processes import (
    DEFAULT_LAYOUTS,
    LAYOUTS,
    group_processes,
    mission_nodes,
    resolve_layout,
    standby_peers,
)
from qf_mission import load_mission

ROOT = Path(__file__).resolve().parents[2]
MISSION = load_mission(ROOT / "missions" / "paper_scenario.yaml")


def _nodes() -> list:  # type: ignore[type-arg]
    return mission_nodes(MISSION, ROOT / "missions" / "paper_scenario.yaml", Path("/tmp/bag"))


@pytest.mark.parametrize("layout", LAYOUTS)
def test_every_layout_hosts_every_node_exactly_once(layout: str) -> None:
    nodes = _nodes()
    processes = group_processes(nodes, layout, cores=2)
    hosted = [n.name for p in processes for n in p.nodes]
    assert sorted(hosted) == sorted(n.name for n in nodes)
    assert processes[0].nodes[0].kind == "recorder", "the recorder starts first and stops last"


@pytest.mark.parametrize("layout", LAYOUTS)
def test_stations_and_recorder_always_run_alone(layout: str) -> None:
    for process in group_processes(_nodes(), layout, cores=2):
        kinds = {n.kind for n in process.nodes}
        if kinds & {"recorder", "ground_station"}:
            assert len(process.nodes) == 1, process.label


def test_layouts_group_plants_and_agents_as_named() -> None:
    nodes = _nodes()
    per_node = group_processes(nodes, "per-node", cores=2)
    assert len(per_node) == len(nodes) == 1 + 2 + 2 * 7
    per_quad = group_processes(nodes, "per-quadcopter", cores=2)
    assert len(per_quad) == 3 + 7
    assert all({n.agent for n in p.nodes} == {p.nodes[0].agent} for p in per_quad[3:])
    per_formation = group_processes(nodes, "per-formation", cores=2)
    assert [len(p.nodes) for p in per_formation[3:]] == [6, 8]
    pool = group_processes(nodes, "pool", cores=2)
    assert [len(p.nodes) for p in pool[3:]] == [8, 6]  # quads 1,3,5,7 and 2,4,6
    # a quadcopter's plant and agent are never split by the pool
    for p in pool[3:]:
        agents = [n.agent for n in p.nodes]
        assert all(agents.count(a) == 2 for a in agents)


def test_unknown_layout_is_refused_with_the_choices() -> None:
    with pytest.raises(ValueError, match="layout: expected one of per-node.*found 'flat'"):
        group_processes(_nodes(), "flat", cores=2)


def test_container_spec_names_the_bad_field() -> None:
    good = {"nodes": [{"kind": "plant", "namespace": "/formation1/quad1", "parameters": {}}]}
    assert parse_spec(good).nodes[0].kind == "plant"
    with pytest.raises(SpecError, match=r"spec.nodes\[0\].kind: expected one of .*found 'rotor'"):
        parse_spec({"nodes": [{"kind": "rotor"}]})
    with pytest.raises(SpecError, match=r"spec.nodes\[0\].namespace: expected an absolute"):
        parse_spec({"nodes": [{"kind": "agent", "namespace": "formation1"}]})
    with pytest.raises(SpecError, match="spec.executor"):
        parse_spec({**good, "executor": "threads"})


def test_stations_back_each_other_up_in_pairs() -> None:
    assert standby_peers((1, 2)) == {1: 2, 2: 1}
    assert standby_peers((1,)) == {1: 0}
    assert standby_peers((1, 2, 3, 4, 5)) == {1: 2, 2: 1, 3: 4, 4: 3, 5: 0}


def test_each_node_gets_its_own_private_key_only_and_the_public_folder() -> None:
    from qf_core.signing import RunKeys

    keys = RunKeys(Path("/run/keys"))
    nodes = mission_nodes(MISSION, ROOT / "missions" / "paper_scenario.yaml", Path("/tmp/bag"),
                          keys=keys)
    for node in nodes:
        if node.kind == "agent":
            assert node.parameters["key_file"] == f"/run/keys/quad{node.agent}.key"
            assert node.parameters["peer_formation"] == (2 if node.formation == 1 else 1)
        elif node.kind == "ground_station":
            assert node.parameters["key_file"] \
                == f"/run/keys/formation{node.formation}_ground_station.key"
        else:  # the recorder and the plants never see a key
            assert not {"key_file", "public_keys"} & set(node.parameters)
            continue
        assert node.parameters["public_keys"] == "/run/keys/public"
    # no station private key reaches a process of quadcopters (a quadcopter host)
    for process in group_processes(nodes, "per-formation", 2):
        files = {str(n.parameters.get("key_file", "")) for n in process.nodes}
        if any(n.kind == "agent" for n in process.nodes):
            assert not any("ground_station" in f for f in files), process.name


def test_a_run_writes_one_owner_only_key_pair_per_station_and_agent_beside_the_bag(
        tmp_path: Path) -> None:
    from qf_bringup.run import Run
    from qf_core.signing import read_public_key, read_signer

    bag = tmp_path / "bags" / "20260101T000000Z_paper"
    run = Run(MISSION, ROOT / "missions" / "paper_scenario.yaml", bag, domain=7)
    assert run.key_dir.parent == bag.parent and not bag.exists()  # the recorder makes the bag
    assert oct(run.key_dir.stat().st_mode & 0o777) == "0o700"
    files = sorted(f.name for f in run.key_dir.iterdir() if f.is_file())
    assert files == sorted(["formation1_ground_station.key", "formation2_ground_station.key",
                            *(f"quad{i}.key" for i in range(1, 8))])
    assert all(oct(f.stat().st_mode & 0o777) == "0o600"
               for f in run.key_dir.iterdir() if f.is_file())
    agent = run.node("agent", 1, 1)
    assert agent.parameters["key_file"] == str(run.key_dir / "quad1.key")
    assert read_signer(agent.parameters["key_file"]).public_key \
        == read_public_key(run.keys.public_key("quad1"))


def test_auto_is_the_measured_default_of_each_clock_and_a_named_layout_is_kept() -> None:
    assert set(DEFAULT_LAYOUTS) == {"wall", "lockstep"}
    for clock, layout in DEFAULT_LAYOUTS.items():
        assert layout in LAYOUTS
        assert resolve_layout("auto", clock) == layout
        for named in LAYOUTS:
            assert resolve_layout(named, clock) == named


def test_an_unknown_layout_or_clock_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match="layout: expected auto or one of per-node"):
        resolve_layout("per-planet", "wall")
    with pytest.raises(ValueError, match="clock: expected one of wall, lockstep, found 'sun'"):
        resolve_layout("auto", "sun")


def test_a_composed_process_records_its_quadcopters_odometry_and_control_itself(
        tmp_path: Path) -> None:
    import json

    from qf_bringup.processes import record_where_produced
    from qf_bringup.subscriptions import lockstep_table

    nodes = _nodes()
    processes = group_processes(nodes, "per-formation", cores=2)
    recorded = record_where_produced(processes)
    assert len(recorded) == 3 * 7  # odometry, control and relays of the paper's 7 quadcopters
    recorder = processes[0].nodes[0]
    excluded = recorder.parameters["exclude_topics"]
    assert isinstance(excluded, list) and set(recorded) <= set(excluded)
    assert "/rosout" in excluded  # the recorder's own exclusions are kept
    formation2 = next(p for p in processes if p.label == "container_formation2")
    assert formation2.recorded == tuple(f"/formation2/quad{i}/{t}" for i in (4, 5, 6, 7)
                                        for t in ("odom", "control", "relay"))
    spec = parse_spec(json.loads(Path(formation2.command(tmp_path)[-1]).read_text()))
    assert spec.record is not None and spec.record.part == "container_formation2"
    assert spec.record.topics == formation2.recorded and spec.record.bag == "/tmp/bag"
    # the clock waits for no recorder subscription on those topics
    quads = [(f.id, a.id) for f in MISSION.formations for a in f.agents]
    counts = lockstep_table([p.nodes for p in processes], quads, MISSION.formation_ids)
    assert counts["/formation2/quad5/odom"] == 1 and counts["/formation2/quad5/status"] >= 2


def test_nodes_alone_in_their_processes_leave_every_topic_to_the_recorder() -> None:
    from qf_bringup.processes import record_where_produced

    processes = group_processes(_nodes(), "per-node", cores=2)
    assert record_where_produced(processes) == ()
    assert all(not p.recorded for p in processes)
    assert "exclude_topics" not in processes[0].nodes[0].parameters


def test_a_record_block_that_names_no_bag_is_refused_with_its_field() -> None:
    spec = {"nodes": [{"kind": "plant", "namespace": "/formation1/quad1"}],
            "record": {"bag": "", "part": "p", "topics": []}}
    with pytest.raises(SpecError, match=r"spec\.record\.bag"):
        parse_spec(spec)
