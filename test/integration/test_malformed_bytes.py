"""Malformed CDR on every subscribed topic kind of a flying formation: survived, skipped, counted.

While ``test_formation1_short.yaml`` flies in lockstep, a node of this test on the
run's domain publishes serialized bytes that are not the messages they claim to be
(rclpy publishes ``bytes`` as they are): a message cut in half, random bytes behind
a valid CDR header, and a buffer of the right length whose ``header.frame_id``
length runs past its end. It does so on quad1's odometry, control and uplink,
quad2's relay and status, and the ground station's heartbeat: every kind of topic
a node subscribes to. The recorder stores them as they came.

No process may die, the mission must complete with the verdict 0, the summary
must print how many undecodable messages it skipped and ``summary.json`` count
them per topic; ``analyze_bag.py`` on the bag must exit 0 and show the counts of
the topics it reads (it never reads relays). Odometry and control are recorded by
the composed process that produces them (``qf_bringup.processes.record_where_produced``),
which records a foreign publisher's bytes on them as it receives them.
"""

from __future__ import annotations

import json
import os
import random
import struct
import subprocess
import sys
from pathlib import Path
from typing import Any

from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message

from qf_interfaces.msg import (
    AgentStatus,
    CommandRelay,
    ControlInput,
    GroundStationStatus,
    VirtualLeaderCommand,
)
from qf_ros.qos import COMMAND_QOS, CONTROL_QOS, RELIABLE_ODOMETRY_QOS, STATUS_QOS

from .conftest import BEHAVIOUR_RUN, ROOT, bag_folder, finish, free_domain_id, run_tool
from .domain_node import DomainNode

Q1, Q2 = "/formation1/quad1", "/formation1/quad2"
STATION = "/formation1/ground_station/status"
TOPICS: dict[str, tuple[Any, Any]] = {  # topic -> (message type, QoS its subscribers use)
    f"{Q1}/odom": (Odometry, RELIABLE_ODOMETRY_QOS),
    f"{Q1}/control": (ControlInput, CONTROL_QOS),
    f"{Q1}/uplink": (VirtualLeaderCommand, COMMAND_QOS),
    f"{Q2}/relay": (CommandRelay, COMMAND_QOS),
    f"{Q2}/status": (AgentStatus, STATUS_QOS),
    STATION: (GroundStationStatus, STATUS_QOS),
}
PRODUCED = (f"{Q1}/odom", f"{Q1}/control")
"""Recorded by the composed process that produces them, not by the recorder."""
SUMMARY_READS = (f"{Q2}/status", STATION, f"{Q1}/control")
"""Topics above that the run summary reads (status, heartbeats; control too) and the
recorder records in every layout."""
ANALYSIS_READS = (f"{Q1}/uplink", f"{Q2}/status", STATION, *PRODUCED)
"""Likewise for the analysis (it reads odometry too, and never relays)."""
ROUNDS = 4  # bursts of malformed messages, one sim step apart at least
STARTUP_TIMEOUT = 150.0  # [s; wall] until quad1 tracks on its uplink (a loaded machine)
CONDITION_TIMEOUT = 30.0  # [s; wall] for each awaited condition
RUN_TIMEOUT = 300.0  # [s; wall] for the whole run
FRAME_ID_LENGTH_AT = 12  # CDR header 4 + stamp 8: where header.frame_id's length is


def malformed(kind: Any, rng: random.Random) -> list[bytes]:
    """Three buffers a broken publisher could send as ``kind`` (all start with a Header)."""
    raw = serialize_message(kind())
    bad_length = bytearray(raw)
    struct.pack_into("<I", bad_length, FRAME_ID_LENGTH_AT, 0x7FFF_FFF0)
    return [raw[:len(raw) // 2], b"\x00\x01\x00\x00" + rng.randbytes(len(raw) - 4),
            bytes(bad_length)]


class Prober(DomainNode):
    """A node on the run's domain that publishes malformed bytes and watches quad1's status."""

    def __init__(self, domain: int) -> None:
        super().__init__("malformed_prober", domain, f"{Q1}/status")
        self.publishers = {topic: self.node.create_publisher(kind, topic, qos)
                           for topic, (kind, qos) in TOPICS.items()}
        self.sent = dict.fromkeys(TOPICS, 0)

    def stamp(self) -> float:
        s = self.status
        return -1.0 if s is None else s.header.stamp.sec + s.header.stamp.nanosec * 1e-9

    def burst(self, rng: random.Random) -> None:
        """Every malformed buffer on every topic, then wait for quad1's next status."""
        for topic, publisher in self.publishers.items():
            for data in malformed(TOPICS[topic][0], rng):
                publisher.publish(data)  # serialized bytes: published as they are
                self.sent[topic] += 1
        before = self.stamp()
        self.wait_for(lambda: self.stamp() > before, "quad1's next status", CONDITION_TIMEOUT)


def test_malformed_bytes_on_every_input_are_survived_skipped_and_counted(tmp_path: Path) -> None:
    tmp_path = bag_folder("malformed_bytes", tmp_path)  # kept for docs/faults.md when asked
    domain = free_domain_id()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    flight = subprocess.Popen(
        [sys.executable, str(ROOT / "tools" / "run_mission.py"), "--mission",
         str(ROOT / "missions" / "test_formation1_short.yaml"), "--bag-dir", str(tmp_path),
         "--quiet", *BEHAVIOUR_RUN], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env=env, cwd=ROOT)
    prober = Prober(domain)
    rng = random.Random(18)
    try:
        prober.wait_for(lambda: prober.status is not None
                        and prober.status.command_source == "ground_station",
                        "quad1 on its uplink", STARTUP_TIMEOUT)
        prober.wait_for(lambda: all(p.get_subscription_count() > 0
                                    for p in prober.publishers.values()),
                        "a subscriber (the recorder at least) on every topic", CONDITION_TIMEOUT)
        for _ in range(ROUNDS):
            prober.burst(rng)
    finally:
        prober.close()
        stdout, stderr = finish(flight, RUN_TIMEOUT)
    output = f"stdout:\n{stdout}\nstderr:\n{stderr}"
    assert flight.returncode == 0, output
    assert "died unexpectedly" not in stdout and "did not end cleanly" not in stderr, output
    assert "Traceback" not in stderr, output
    bag = sorted(p for p in tmp_path.iterdir() if (p / "metadata.yaml").is_file())[-1]

    skipped = json.loads((bag / "summary.json").read_text())["skipped_messages"]
    print(f"published {prober.sent}; the summary skipped {skipped}")
    assert set(SUMMARY_READS) == set(skipped), output
    assert all(0 < skipped[t] <= prober.sent[t] for t in SUMMARY_READS), skipped
    assert (f"skipped {sum(skipped.values())} messages that could not be decoded" in stdout
            ), output
    for topic, count in skipped.items():
        assert f"  {topic}: {count} (first at " in stdout, output

    analysis = run_tool(env, "tools/analyze_bag.py", str(bag), timeout=120.0)
    assert analysis.returncode == 0, analysis.stderr
    counted = json.loads((bag / "analysis" / "metrics.json").read_text())["skipped_messages"]
    print(f"the analysis skipped {counted}")
    assert set(ANALYSIS_READS) == set(counted), counted
    assert all(0 < counted[t] <= prober.sent[t] for t in ANALYSIS_READS), counted
    assert {t: counted[t] for t in skipped} == skipped
    assert f"skipped {sum(counted.values())} messages that could not be decoded" in analysis.stdout
    for topic, count in counted.items():
        assert f"  {topic}: {count} (" in analysis.stdout, analysis.stdout
