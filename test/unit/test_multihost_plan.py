"""Which node runs on which network host, and the options of run_multihost.py (no namespaces
are built here, except in the root-only test of the clean-up of a crashed run)."""

from __future__ import annotations

import argparse
import subprocess
from pathlib import Path

import pytest
from synthetic_runs import tool

from qf_bench.libraries import ip_commands
from qf_bringup.multihost import netns
from qf_bringup.multihost.plan import MultihostRun, clock_offset, host_of, link_fault
from qf_bringup.processes import mission_nodes
from qf_mission import load_mission

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "missions" / "test_multihost.yaml"


def _run(tmp_path: Path, hosts: str = "per-formation", layout: str = "per-quadcopter",
         **options: object) -> MultihostRun:
    bag = tmp_path / f"bag{len(list(tmp_path.iterdir()))}"  # each run its own keys folder
    return MultihostRun(load_mission(MISSION), MISSION, bag, 7, layout, "single",
                        "wall", hosts, "multicast", options.get("links", []),  # type: ignore[arg-type]
                        options.get("offsets", {}))  # type: ignore[arg-type]


def test_every_station_the_recorder_and_each_formation_or_quadcopter_get_a_host() -> None:
    nodes = mission_nodes(load_mission(MISSION), MISSION, Path("/tmp/bag"))
    per_formation = {n.name: host_of(n, "per-formation") for n in nodes}
    assert per_formation["/recorder"] == "ground"
    assert per_formation["/formation2/ground_station"] == "gs2"
    assert per_formation["/formation2/quad5/agent"] == per_formation["/formation2/quad5/plant"]
    assert per_formation["/formation2/quad5/agent"] == "f2"
    assert {host_of(n, "per-quadcopter") for n in nodes if n.agent == 5} == {"q5"}
    assert {host_of(n, "single") for n in nodes} == {"ground"}


def test_each_process_runs_in_its_hosts_namespace_with_udp_only(tmp_path: Path) -> None:
    run = _run(tmp_path, offsets={"gs2": -2.0})
    assert list(run.network.hosts) == ["ground", "f1", "f2", "gs1", "gs2"]
    station = run.process("ground_station", 2)
    assert station.netns == run.network.hosts["gs2"].netns
    assert station.host_env["QF_CLOCK_OFFSET"] == "-2.0"
    assert station.host_env["FASTDDS_BUILTIN_TRANSPORTS"] == "UDPv4"
    assert "QF_CLOCK_OFFSET" not in run.process("agent", 1, 1).host_env
    assert run.process("agent", 1, 1).netns.endswith("-f1")
    assert len({h.address for h in run.network.hosts.values()}) == 5


def test_a_process_across_two_hosts_or_an_unknown_host_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="per-formation puts nodes of hosts"):
        _run(tmp_path, hosts="per-quadcopter", layout="per-formation")
    with pytest.raises(ValueError, match="--link-down: no host 'gs9'"):
        _run(tmp_path, links=[link_fault("gs9@3")])
    with pytest.raises(ValueError, match="--clock-offset: no host 'q1'"):
        _run(tmp_path, offsets={"q1": 1.0})


def test_link_faults_and_clock_offsets_are_read_or_refused_with_the_format() -> None:
    assert link_fault("gs1@20+8").until == 28.0
    assert link_fault("f2@3.5").duration is None
    assert clock_offset("gs2=-2") == ("gs2", -2.0)
    for bad in ("gs1", "gs1@x", "GS1@2"):
        with pytest.raises(argparse.ArgumentTypeError, match="HOST@AT"):
            link_fault(bad)
    for bad in ("gs2", "gs2=soon", "gs2=100"):
        with pytest.raises(argparse.ArgumentTypeError, match="HOST=SECONDS"):
            clock_offset(bad)


def test_host_names_are_checked() -> None:
    with pytest.raises(ValueError, match="a-z and 0-9"):
        netns.Network(["ground", "net"])
    with pytest.raises(ValueError, match="distinct"):
        netns.Network(["a", "a"])


def test_the_network_is_built_by_the_ip_commands_the_library_bench_times(
        monkeypatch: pytest.MonkeyPatch) -> None:
    run: list[tuple[str, ...]] = []

    def record(*args: str) -> str:
        run.append(args)
        return ""

    monkeypatch.setattr(netns, "_ip", record)
    network = netns.Network(["ground", "gs1", "f1"], pid=4242)
    network.create()
    assert run == ip_commands(network.bridge,
                              tuple((h.netns, h.address) for h in network.hosts.values()))


def test_without_root_the_script_says_so_and_exits_2(monkeypatch: pytest.MonkeyPatch,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(netns.os, "geteuid", lambda: 1000)
    assert netns.permitted() is not None
    assert tool("run_multihost").main(["--mission", str(MISSION)]) == 2
    assert "need root" in capsys.readouterr().err


@pytest.mark.skipif(netns.permitted() is not None, reason="needs ip netns (root)")
def test_namespaces_a_crashed_run_left_are_removed_by_the_next() -> None:
    gone = subprocess.Popen(["true"])
    gone.wait()  # a pid no process has now
    left = netns.Network(["ground"], pid=gone.pid)
    left.create()
    assert len(netns.ours(gone.pid)) == 2  # the host and the bridge
    removed = netns.remove_stale()
    assert sorted(removed) == sorted([left.bridge, left.hosts["ground"].netns])
    assert netns.ours(gone.pid) == []
