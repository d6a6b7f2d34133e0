"""The operator's services on a live lockstep run (issue 19 item 2): one run, in order.

``missions/test_operator.yaml``: both formations at 4 m, formation 2's leader moving at
1 m/s. Against the live run, as ``ros2 service call`` would (a node of the test's own
on the run's domain, std_srvs/srv/Trigger clients):

1. every service is listed with its type by the graph API (``ros2 service list -t``);
2. ``/formation1/quad3/agent/land``: quad3 lands where it is; quads 1 and 2 stay in
   their slots, and the station's ``members`` no longer list quad3 (released);
3. ``/formation2/ground_station/hold``: the virtual leader stops and its mission clock
   with it; the formation overshoots the stop from 1 m/s as one body (every quadcopter
   by the same distance, so its shape is kept) and settles in its slots;
4. ``/qf/land_all``, called by ``tools/qf_fleet.py land-all`` as a user types it: every
   quadcopter lands; a hold after it is refused, with the reason.

Waits are on conditions (sim-time statuses), never on fixed sleeps.
"""

from __future__ import annotations

import math
import signal
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from std_srvs.srv import Trigger

from qf_common.names import (
    LAND_ALL_SERVICE,
    agent_land_service,
    hold_service,
    quad_topic,
    station_status_topic,
    virtual_leader_topic,
)
from qf_common.qos import STATUS_QOS
from qf_interfaces.msg import AgentStatus, GroundStationStatus

from .conftest import ROOT, processes_in_domain, run_tool, start_live_run

STARTUP_TIMEOUT = 180.0  # [s; wall] until the run says it flies (a loaded 2-core host)
CONDITION_TIMEOUT = 90.0  # [s; wall] for each awaited condition
TRIGGER = "std_srvs/srv/Trigger"
FORMATIONS = {1: (1, 2, 3), 2: (4, 5, 6, 7)}
IN_SLOT = 0.1  # [m] formation error of a quadcopter in its slot (1e-6 m measured)
STOP_OVERSHOOT = 1.5  # [m] formation 2's overshoot when its leader stops from 1 m/s (0.92)
SAME_SHAPE = 0.05  # [m] spread of that overshoot over the formation: its shape is kept
MOVED = 1e-6  # [m] the held leader moves less than this


def in_slot(status: AgentStatus) -> bool:
    e = status.formation_error
    return math.hypot(e.x, e.y, e.z) < IN_SLOT


class Operator:
    """A node on the run's domain: latest statuses, virtual leaders, Trigger calls."""

    def __init__(self, domain: int) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("test_operator", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.agents: dict[int, AgentStatus] = {}
        self.stations: dict[int, GroundStationStatus] = {}
        self.leaders: dict[int, list[PoseStamped]] = {1: [], 2: []}
        self.worst: dict[int, float] = {}  # largest formation error since the last reset [m]
        for f, agents in FORMATIONS.items():
            self.node.create_subscription(GroundStationStatus, station_status_topic(f),
                                          self._station, STATUS_QOS)
            self.node.create_subscription(PoseStamped, virtual_leader_topic(f),
                                          self.leaders[f].append, STATUS_QOS)
            for a in agents:
                self.node.create_subscription(AgentStatus, quad_topic(f, a, "status"),
                                              self._agent, STATUS_QOS)

    def _station(self, msg: GroundStationStatus) -> None:
        self.stations[int(msg.formation)] = msg

    def _agent(self, msg: AgentStatus) -> None:
        agent = int(msg.agent)
        self.agents[agent] = msg
        e = msg.formation_error
        if msg.mode == "tracking":
            self.worst[agent] = max(self.worst.get(agent, 0.0), math.hypot(e.x, e.y, e.z))

    def wait_for(self, predicate: Callable[[], bool], what: str) -> None:
        deadline = time.monotonic() + CONDITION_TIMEOUT
        while not predicate():
            assert time.monotonic() < deadline, f"timed out waiting for {what}"
            self.executor.spin_once(timeout_sec=0.05)

    def call(self, service: str) -> Any:
        client = self.node.create_client(Trigger, service)
        try:
            assert client.wait_for_service(timeout_sec=CONDITION_TIMEOUT), service
            future = client.call_async(Trigger.Request())
            self.wait_for(future.done, f"an answer from {service}")
            return future.result()
        finally:
            self.node.destroy_client(client)

    def mode(self, agent: int) -> str:
        status = self.agents.get(agent)
        return "" if status is None else str(status.mode)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def test_hold_one_quadcopter_s_land_and_land_all_on_a_live_lockstep_run(tmp_path: Path
                                                                         ) -> None:
    run, env = start_live_run("test_operator.yaml", tmp_path, "--clock", "lockstep",
                              "--layout", "per-formation", "--duration", "3600",
                              startup_timeout=STARTUP_TIMEOUT)
    op = Operator(int(env["ROS_DOMAIN_ID"]))
    try:
        op.wait_for(lambda: all(s.mission_time > 12.0 for s in op.stations.values())
                    and len(op.stations) == 2, "both formations past their join")
        expected = {hold_service(1), hold_service(2), LAND_ALL_SERVICE,
                    *(agent_land_service(f, a) for f, agents in FORMATIONS.items()
                      for a in agents)}
        listed: dict[str, list[str]] = {}
        op.wait_for(lambda: expected <= set(listed.update(
            op.node.get_service_names_and_types()) or listed), "every service to be listed")
        assert {name: listed[name] for name in expected} == {n: [TRIGGER] for n in expected}

        op.worst.clear()
        released = op.call(agent_land_service(1, 3))
        assert released.success, released.message
        held = op.call(hold_service(2))
        assert held.success and "held at" in held.message, held.message
        hold_time = op.stations[2].mission_time
        op.leaders[2].clear()
        op.wait_for(lambda: op.mode(3) == "landed", "quad3 to land")
        assert list(op.stations[1].members) == [1, 2]
        op.wait_for(lambda: len(op.leaders[2]) > 20 and op.stations[2].phase == "hold",
                    "formation 2's held leader")
        points = [(p.pose.position.x, p.pose.position.y, p.pose.position.z)
                  for p in op.leaders[2]]
        assert max(math.dist(points[0], p) for p in points) < MOVED, points[:3]
        assert abs(op.stations[2].mission_time - hold_time) < 0.1  # the clock stopped
        op.wait_for(lambda: all(in_slot(op.agents[a]) for a in FORMATIONS[2]),
                    "formation 2 to settle in its slots at the held leader")
        kept = {a: round(op.worst[a], 3) for a in (1, 2, 4, 5, 6, 7)}
        print(f"\nlargest formation error while quad3 landed and formation 2 held: {kept}")
        assert max(kept[1], kept[2]) < IN_SLOT, kept  # quad3's neighbours kept their slots
        stop = [kept[a] for a in FORMATIONS[2]]  # the stop from 1 m/s: one overshoot for all
        assert max(stop) < STOP_OVERSHOOT and max(stop) - min(stop) < SAME_SHAPE, kept

        landing = run_tool(env, str(ROOT / "tools" / "qf_fleet.py"), "land-all")  # as typed
        assert landing.returncode == 0, landing.stdout + landing.stderr
        assert "formation1/ground_station" in landing.stdout
        assert "formation2/ground_station" in landing.stdout
        op.wait_for(lambda: all(op.mode(a) == "landed" for agents in FORMATIONS.values()
                                for a in agents), "every quadcopter to land")
        refused = op.call(hold_service(1))
        assert not refused.success and "in land already" in refused.message, refused.message
    finally:
        op.close()
        run.send_signal(signal.SIGINT)
        _, stderr = run.communicate(timeout=180)
    assert run.returncode == 130, stderr[-3000:]
    assert not processes_in_domain(env["ROS_DOMAIN_ID"]), "orphan node processes"
