"""Formation 1 flies a short mission through the real ROS graph (issue: foundation).

The bag is read with the independent ``rosbags`` and ``mcap`` libraries. The
flight runs in lockstep sim time, so what it checks does not depend on the
machine's load; every control period is there.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from qf_bag.reader import read_messages, topics
from qf_mission import load_mission

from .conftest import ROOT, FlownMission, fly, long_test

pytestmark = long_test

MISSION = "test_formation1_short.yaml"
SLOT_TOLERANCE = 0.5  # [m] final distance of every quadcopter from its slot
CONTRACT_LEAVES = ("odom", "control", "uplink", "relay", "status")


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> FlownMission:
    return fly(MISSION, tmp_path_factory.mktemp("bags"), "--clock", "lockstep")


def test_mission_succeeds_and_prints_a_summary(flight: FlownMission) -> None:
    assert flight.returncode == 0, flight.stderr
    assert "final error" in flight.stdout
    for agent in (1, 2, 3):
        assert f"quad{agent}" in flight.stdout
    assert "clock lockstep" in flight.stdout


def test_no_control_period_is_missed_in_lockstep(flight: FlownMission) -> None:
    summary = json.loads((flight.bag / "summary.json").read_text())
    assert [q["missed_control_periods"] for q in summary["quads"]] == [0, 0, 0]


def test_bag_holds_every_contract_topic(flight: FlownMission) -> None:
    recorded = topics(flight.bag)
    expected = {f"/formation1/quad{i}/{leaf}" for i in (1, 2, 3) for leaf in CONTRACT_LEAVES}
    expected |= {"/formation1/ground_station/status", "/formation1/virtual_leader"}
    missing = expected - set(recorded)
    assert not missing, f"not recorded: {sorted(missing)}"
    for topic in expected:
        assert recorded[topic][1] > 0, f"{topic} recorded without messages"
    assert recorded["/formation1/quad1/odom"][0] == "nav_msgs/msg/Odometry"
    assert recorded["/formation1/quad1/status"][0] == "qf_interfaces/msg/AgentStatus"


def test_mcap_is_readable_without_qf_and_embeds_definitions(flight: FlownMission) -> None:
    (mcap_file,) = flight.bag.glob("*.mcap")
    with mcap_file.open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    schemas = {s.name: s for s in summary.schemas.values()}
    status = schemas["qf_interfaces/msg/AgentStatus"]
    assert status.encoding == "ros2msg"
    assert b"tracking_error" in status.data and b"geometry_msgs/Point" in status.data


def test_every_quadcopter_reaches_its_slot(flight: FlownMission) -> None:
    mission = load_mission(ROOT / "missions" / MISSION)
    plan = mission.formation(1)
    last_position: dict[int, np.ndarray] = {}
    last_command: dict[int, np.ndarray] = {}
    wanted = [f"/formation1/quad{a}/{leaf}" for a in plan.agent_ids for leaf in ("odom", "uplink")]
    for item in read_messages(flight.bag, wanted):
        agent = int(item.topic.split("/")[2][4:])
        if item.topic.endswith("odom"):
            p = item.message.pose.pose.position
            last_position[agent] = np.array([p.x, p.y, p.z])
        else:
            p = item.message.position
            last_command[agent] = np.array([p.x, p.y, p.z])
    for agent in plan.agent_ids:
        slot = last_command[agent] + np.asarray(plan.agent(agent).offset)
        error = float(np.linalg.norm(last_position[agent] - slot))
        assert error < SLOT_TOLERANCE, f"quad{agent} ended {error:.2f} m from its slot"
    # the virtual leader ended where the plan ends
    np.testing.assert_allclose(last_command[1], plan.end, atol=1e-6)


def test_status_reports_the_servomechanism_from_the_ground_station(flight: FlownMission) -> None:
    seen = set()
    for item in read_messages(flight.bag, ["/formation1/quad2/status"]):
        seen.add((item.message.scheme, item.message.command_source))
    assert ("servo", "ground_station") in seen


def test_bad_mission_is_refused_before_anything_flies(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text((ROOT / "missions" / MISSION).read_text().replace("mass: 2.0", "mass: .nan"))
    import subprocess
    import sys

    result = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "run_mission.py"), "--mission", str(bad),
         "--bag-dir", str(tmp_path / "bags")], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert "formations[0].mass" in result.stderr
    assert not (tmp_path / "bags").exists() or not any((tmp_path / "bags").iterdir())
