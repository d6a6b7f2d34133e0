"""Chaos: a seeded random schedule of faults over a lockstep run, and the invariants.

The schedule (:func:`qf_bench.chaos.chaos_schedule`) cuts uplinks and relay links,
kills agents, ground stations and the recorder and restarts them, and this test's
own node publishes forged commands on random uplinks at the drawn times. The run is
lockstep in the per-node layout (a killed agent takes only itself). After it:

* no two quadcopters ever came closer than ``min_separation / 2``;
* no quadcopter was lost without landing: each ends in its slot or on the ground;
* the bag is complete and every message reads with rosbags and with ``mcap``;
* every formation finishes in its slots (the schedule restarts everything it kills,
  so no command source is gone for good), and no forged command took a quadcopter.

Opt-in (``QF_CHAOS=1``, or ``make test-long``): 17 processes per-node take several
minutes of wall time for ``test_two_formations.yaml`` with seed 1 (about 50 s of sim
time), too long for ``make test`` on 2 cores. For a longer run:
``QF_CHAOS=1 QF_CHAOS_MISSION=missions/paper_scenario.yaml QF_CHAOS_SEED=N``.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock

from qf_bench.chaos import chaos_mission, chaos_schedule
from qf_interfaces.msg import VirtualLeaderCommand
from qf_mission import load_mission
from qf_ros.qos import COMMAND_QOS

from .conftest import ROOT, bag_folder, free_domain_id
from .domain_node import DomainNode
from .flight_data import norm, positions_on_grid, run

pytestmark = pytest.mark.skipif(os.environ.get("QF_CHAOS") != "1",
                                reason="chaos run: QF_CHAOS=1 or make test-long")

MISSION_FILE = Path(os.environ.get("QF_CHAOS_MISSION", ROOT / "missions/test_two_formations.yaml"))
SEED = int(os.environ.get("QF_CHAOS_SEED", "1"))
FORGED_POINT = (300.0, 300.0, 50.0)  # [m; world] where a forged command would send a quad
SLOT_TOLERANCE = 1.0  # [m] run_mission's default --tolerance
GROUND = 0.1  # [m] a landed quadcopter's height
STARTUP_TIMEOUT = 300.0  # [s; wall] until sim time runs: 17 processes start on a loaded host
GRID_STEP = 0.05  # [s] of the separation check


class Forger(DomainNode):
    """Publishes the schedule's forgeries when sim time (``/clock``) reaches them."""

    def __init__(self, domain: int, agents: dict[int, int]) -> None:
        super().__init__("chaos_forger", domain, "/formation1/quad1/status")
        self.sim = 0.0
        self.node.create_subscription(Clock, "/clock", self._on_clock, 10)
        self.uplinks = {a: self.node.create_publisher(
            VirtualLeaderCommand, f"/formation{f}/quad{a}/uplink", COMMAND_QOS)
            for a, f in agents.items()}
        self.published = 0

    def _on_clock(self, msg: Clock) -> None:
        self.sim = msg.clock.sec + msg.clock.nanosec * 1e-9

    def forge(self, agent: int, formation: int) -> None:
        msg = VirtualLeaderCommand(formation=formation, seq=2**62, phase="track",
                                   station=f"formation{formation}/ground_station")
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.position.x, msg.position.y, msg.position.z = FORGED_POINT
        for _ in range(3):
            self.uplinks[agent].publish(msg)
        self.published += 1


def read_everything(bag: Path) -> tuple[int, int]:
    """(messages rosbags reads, messages ``mcap`` reads over every split)."""
    with AnyReader([bag]) as reader:
        by_rosbags = sum(1 for _ in reader.messages())
    by_mcap = 0
    for split in sorted(bag.glob("*.mcap")):
        with split.open("rb") as f:
            by_mcap += sum(1 for _ in make_reader(f).iter_messages())
    return by_rosbags, by_mcap


def test_a_seeded_chaos_run_keeps_every_invariant(tmp_path: Path) -> None:
    mission = load_mission(MISSION_FILE)
    schedule = chaos_schedule(mission, SEED)
    print(f"chaos seed {SEED} on {MISSION_FILE.name}:\n{schedule.describe()}")
    chaos_file = tmp_path / f"chaos{SEED}.yaml"
    chaos_file.write_text(yaml.safe_dump(chaos_mission(yaml.safe_load(MISSION_FILE.read_text()),
                                                       schedule), sort_keys=False))
    domain = free_domain_id()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    bags = bag_folder("chaos", tmp_path / "bags")
    flight = subprocess.Popen(
        [sys.executable, str(ROOT / "tools" / "run_mission.py"), "--mission", str(chaos_file),
         "--bag-dir", str(bags), "--quiet", "--clock", "lockstep", "--layout", "per-node",
         "--startup-timeout", str(STARTUP_TIMEOUT)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)
    agents = {a: f.id for f in mission.formations for a in f.agent_ids}
    forger = Forger(domain, agents)
    pending = sorted(schedule.forgeries, key=lambda g: g.at)
    try:
        forger.wait_for(lambda: forger.sim > 0.0 or flight.poll() is not None, "sim time",
                        STARTUP_TIMEOUT)
        while pending and flight.poll() is None:
            forger.executor.spin_once(timeout_sec=0.05)
            while pending and forger.sim >= pending[0].at:
                forgery = pending.pop(0)
                forger.forge(forgery.agent, agents[forgery.agent])
    finally:
        forger.close()
        stdout, stderr = flight.communicate(timeout=1200)
    print(stdout[-2000:])
    assert flight.returncode == 0, f"stdout:\n{stdout[-4000:]}\nstderr:\n{stderr[-3000:]}"
    assert forger.published == len(schedule.forgeries)
    bag = sorted(p for p in bags.iterdir() if (p / "metadata.yaml").is_file())[-1]

    # the bag is complete (a killed recorder's split was rebuilt when its successor
    # stopped): metadata.yaml lists every message, and both readers read them all
    by_rosbags, by_mcap = read_everything(bag)
    listed = yaml.safe_load((bag / "metadata.yaml").read_text())
    assert by_rosbags == by_mcap == listed["rosbag2_bagfile_information"]["message_count"] > 0

    data = run(bag)
    quads = sorted(data.quads)
    t0 = max(float(data.quads[a].odom.t[0]) for a in quads)
    t1 = min(float(data.quads[a].odom.t[-1]) for a in quads)
    p = positions_on_grid(data, quads, np.arange(t0, t1, GRID_STEP))
    d = norm(p[:, :, None, :] - p[:, None, :, :])
    d[:, np.arange(len(quads)), np.arange(len(quads))] = math.inf
    print(f"closest two quadcopters {float(d.min()):.2f} m apart")
    assert float(d.min()) >= mission.min_separation / 2

    lost, landed = [], []
    for agent in quads:
        quad = data.quads[agent]
        error = float(norm(quad.status.formation_error[-1]))
        if error >= SLOT_TOLERANCE:
            on_ground = float(quad.odom.position[-1, 2]) < GROUND
            (landed if on_ground else lost).append(f"quad{agent} {error:.2f} m off its slot")
        # no forged command ever became a commanded slot
        assert float(norm(quad.status.commanded - np.array(FORGED_POINT)).min()) > 100.0
    assert not lost, f"lost without landing: {lost}"
    # the schedule restarts all it kills: no command source is gone for good, so no
    # formation had to land
    assert not landed, f"landed although their command sources came back: {landed}"
