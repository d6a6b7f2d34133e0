"""The operator's actions and services on a live lockstep run (issue 19): one run, in order.

``missions/interactive.yaml``: both formations wait on the ground. Against the live
run, as ``ros2 action send_goal`` and ``ros2 service call`` would (a node of the
test's own on the run's domain, rclpy action and service clients):

1. every action and service is listed with its type by the graph API (``ros2 action
   list -t``, ``ros2 service list -t``);
2. ``takeoff`` of both formations to 4 m (footprints 60 m apart in y): both succeed
   with the formation in its slots; a ``follow_path`` of formation 1 through two
   points succeeds at the last, its feedback's distance left falling all the way;
3. goals that break the limits are refused with the reason: formation 1 over
   formation 2 at its height (height separation), formation 2 out of the geofence;
4. ``/formation2/ground_station/hold`` during a ``go_to`` at 1 m/s: the goal ends
   aborted, the virtual leader stops and its mission clock with it; the formation
   overshoots the stop as one body (every quadcopter by the same distance, so its
   shape is kept) and settles in its slots; a new ``go_to`` flies on from the hold,
   and cancelling it mid-leg holds the formation where it is;
5. ``/formation1/quad3/agent/land``: quad3 lands where it is; quads 1 and 2 stay in
   their slots, and the station's ``members`` no longer list quad3 (released);
6. formation 2's station is killed; formation 1's takes formation 2 over and serves
   its actions: a ``go_to`` of formation 2 succeeds;
7. ``land`` of formation 1 ends when its members report landed; ``/qf/land_all``,
   called by ``tools/qf_fleet.py land-all`` as a user types it, lands formation 2 (its
   covering station); a hold after it is refused, with the reason.

Waits are on conditions (sim-time statuses, goal results), never on fixed sleeps.
"""

from __future__ import annotations

import math
import signal
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import rclpy
from geometry_msgs.msg import Point, PoseStamped
from rclpy.action import ActionClient
from rclpy.action.graph import get_action_names_and_types
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from std_srvs.srv import Trigger

from qf_core.names import (
    LAND_ALL_SERVICE,
    agent_land_service,
    hold_service,
    quad_topic,
    station_action,
    station_status_topic,
    virtual_leader_topic,
)
from qf_core.stamps import seconds
from qf_core.vocabulary import StationAction
from qf_interfaces.action import FollowPath, GoTo, Land, Takeoff
from qf_interfaces.msg import AgentStatus, GroundStationStatus
from qf_ros.qos import STATUS_QOS

from .conftest import ROOT, processes_in_domain, run_tool, start_live_run

STARTUP_TIMEOUT = 180.0  # [s; wall] until the run says it flies (a loaded 2-core host)
CONDITION_TIMEOUT = 90.0  # [s; wall] for a service or action server to be matched
CONDITION_SIM = 120.0  # [s; sim] for each awaited condition (the longest takes ~40 s)
STALL = 90.0  # [s; wall] without the stations' clock moving: the run is stuck
GOAL_ANSWER = 10.0  # [s; wall] for a station to answer a goal request
TRIGGER = "std_srvs/srv/Trigger"
ACTIONS = {StationAction.TAKEOFF: Takeoff, StationAction.GO_TO: GoTo,
           StationAction.FOLLOW_PATH: FollowPath, StationAction.LAND: Land}
SUCCEEDED, CANCELED, ABORTED = 4, 5, 6  # action_msgs/msg/GoalStatus
FORMATIONS = {1: (1, 2, 3), 2: (4, 5, 6, 7)}
IN_SLOT = 0.1  # [m] formation error of a quadcopter in its slot (1e-6 m measured)
STOP_OVERSHOOT = 1.5  # [m] formation 2's overshoot when its leader stops from 1 m/s (0.92)
SAME_SHAPE = 0.05  # [m] spread of that overshoot over the formation: its shape is kept
MOVED = 1e-6  # [m] the held leader moves less than this
SETTLED = 10.0  # [s] after its leader's stop the servo formation is in its slots (6 s)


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
        self._clients: list[ActionClient] = []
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

    def sim_now(self) -> float:
        """The latest station status's stamp [s; sim]: the run's clock, which goes on
        while a formation's mission time is held."""
        return max((seconds(m.header.stamp) for m in self.stations.values()), default=0.0)

    def wait_for(self, predicate: Callable[[], bool], what: str) -> None:
        """Spin until ``predicate``: for ``CONDITION_SIM`` of the run's sim time, so a
        loaded machine, which slows lockstep down, cannot fail it; a run whose clock
        stands still for ``STALL`` of wall time fails it."""
        began = moved = self.sim_now()
        moved_at = time.monotonic()
        while not predicate():
            now = self.sim_now()
            if now > moved:
                moved, moved_at = now, time.monotonic()
            assert now - began < CONDITION_SIM, \
                f"{what}: not within {CONDITION_SIM:g} s of sim time"
            assert time.monotonic() - moved_at < STALL, (
                f"timed out waiting for {what}: the run's clock stood at {now:.2f} s "
                f"for {STALL:g} s")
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

    def send(self, formation: int, action: StationAction, goal: Any,
             feedback: list[Any] | None = None) -> Any:
        """Send ``goal`` (as ``ros2 action send_goal``); the accepted goal's handle.

        A request sent while a server is matched that is gone (a killed station, its
        endpoints not yet expired) is lost: it is sent again after ``GOAL_ANSWER``.
        """
        client = ActionClient(self.node, ACTIONS[action], station_action(formation, action))
        self._clients.append(client)
        assert client.wait_for_server(timeout_sec=CONDITION_TIMEOUT), (formation, action)
        deadline = time.monotonic() + CONDITION_TIMEOUT
        while True:
            future = client.send_goal_async(
                goal, feedback_callback=None if feedback is None
                else (lambda message: feedback.append(message.feedback)))
            answer_by = time.monotonic() + GOAL_ANSWER
            while not future.done() and time.monotonic() < answer_by:
                self.executor.spin_once(timeout_sec=0.05)
            if future.done():
                break
            assert time.monotonic() < deadline, f"formation {formation}'s {action} unanswered"
        handle = future.result()
        assert handle.accepted  # the checks answer in the result (refused: <reason>)
        return handle

    def result(self, handle: Any, what: str) -> tuple[int, Any]:
        """Wait for a goal's end: its status and result."""
        future = handle.get_result_async()
        self.wait_for(future.done, what)
        return int(future.result().status), future.result().result

    def fly(self, formation: int, action: StationAction, goal: Any,
            feedback: list[Any] | None = None) -> tuple[int, Any]:
        return self.result(self.send(formation, action, goal, feedback),
                           f"formation {formation}'s {action} to end")

    def mode(self, agent: int) -> str:
        status = self.agents.get(agent)
        return "" if status is None else str(status.mode)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def go_to(x: float, y: float, z: float, speed: float) -> GoTo.Goal:
    return GoTo.Goal(position=Point(x=x, y=y, z=z), speed=speed)


def test_actions_and_services_on_a_live_lockstep_run(tmp_path: Path) -> None:
    run, env = start_live_run("interactive.yaml", tmp_path, "--clock", "lockstep",
                              "--layout", "per-formation", "--duration", "3600",
                              startup_timeout=STARTUP_TIMEOUT)
    op = Operator(int(env["ROS_DOMAIN_ID"]))
    try:
        op.wait_for(lambda: len(op.stations) == 2, "both stations")
        actions = {station_action(f, a): [f"qf_interfaces/action/{ACTIONS[a].__name__}"]
                   for f in FORMATIONS for a in StationAction}
        listed: dict[str, list[str]] = {}
        op.wait_for(lambda: set(actions) <= set(listed.update(
            get_action_names_and_types(op.node)) or listed), "every action to be listed")
        assert {name: listed[name] for name in actions} == actions
        services = {hold_service(1), hold_service(2), LAND_ALL_SERVICE,
                    *(agent_land_service(f, a) for f, agents in FORMATIONS.items()
                      for a in agents)}
        op.wait_for(lambda: services <= set(listed.update(
            op.node.get_service_names_and_types()) or listed), "every service to be listed")
        assert {name: listed[name] for name in services} == {n: [TRIGGER] for n in services}
        assert all(op.mode(a) == "waiting" for a in (1, 4))  # on the ground, waiting

        climb: list[Any] = []
        rising = op.send(1, StationAction.TAKEOFF, Takeoff.Goal(height=4.0, duration=10.0),
                         climb)
        status, result = op.fly(2, StationAction.TAKEOFF, Takeoff.Goal(height=4.0,
                                                                        duration=10.0))
        assert status == SUCCEEDED and result.success, result.message
        status, result = op.result(rising, "formation 1's takeoff")
        assert status == SUCCEEDED and abs(result.position.z - 4.0) < 1e-9, result.message
        assert climb and climb[0].distance_left > 3.0 > climb[-1].distance_left, \
            [f.distance_left for f in climb]  # the members' distance from their slots
        path: list[Any] = []
        status, result = op.fly(1, StationAction.FOLLOW_PATH, FollowPath.Goal(
            waypoints=[Point(x=10.0, y=60.0, z=4.0), Point(x=20.0, y=60.0, z=4.0)],
            speed=2.0), path)
        assert status == SUCCEEDED and result.success, result.message
        assert abs(result.position.x - 20.0) < 1e-9 and "reached" in result.message
        left = [f.distance_left for f in path]  # 21 m of path: 11 to the first, 10 more
        assert len(path) > 10 and left[0] > 15.0 and left[-1] < 1.0, left
        assert all(b <= a + 1e-6 for a, b in zip(left, left[1:])), left
        assert all(f.formation_rms_error < 1.0 for f in path), path
        arrived = op.stations[1].mission_time

        status, result = op.fly(1, StationAction.GO_TO, go_to(20.0, 20.0, 4.0, 2.0))
        assert status == ABORTED and result.message.startswith("refused: altitude separation"), \
            result.message
        status, result = op.fly(2, StationAction.GO_TO, go_to(200.0, 0.0, 4.0, 2.0))
        assert status == ABORTED and result.message.startswith("refused: geofence"), \
            result.message

        moving = op.send(2, StationAction.GO_TO, go_to(-30.0, 0.0, 4.0, 1.0))
        op.wait_for(lambda: op.stations[2].mission_time > 30.0 and op.stations[2].phase
                    == "track", "formation 2 to move")
        op.wait_for(lambda: op.stations[1].mission_time > arrived + SETTLED,
                    "formation 1 to settle at its point")  # it rings after the stop
        op.worst.clear()
        held = op.call(hold_service(2))
        assert held.success and "held at" in held.message, held.message
        status, result = op.result(moving, "the held go_to to end")
        assert status == ABORTED and "hold" in result.message, result.message
        hold_time = op.stations[2].mission_time
        op.leaders[2].clear()
        released = op.call(agent_land_service(1, 3))
        assert released.success, released.message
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

        again = op.send(2, StationAction.GO_TO, go_to(-10.0, -10.0, 4.0, 1.0))
        op.wait_for(lambda: op.stations[2].phase == "track", "formation 2 to fly on")
        cancel = again.cancel_goal_async()
        op.wait_for(cancel.done, "the cancel's answer")
        status, result = op.result(again, "the cancelled go_to to end")
        assert status == CANCELED and result.message.startswith("cancelled: held at"), \
            result.message
        op.leaders[2].clear()
        op.wait_for(lambda: len(op.leaders[2]) > 20, "formation 2's leader after the cancel")
        points = [(p.pose.position.x, p.pose.position.y, p.pose.position.z)
                  for p in op.leaders[2]]
        assert max(math.dist(points[0], p) for p in points) < MOVED, points[:3]

        killed = run_tool(env, str(ROOT / "tools" / "qf_fault.py"), "kill", "station", "2")
        assert killed.returncode == 0, killed.stdout + killed.stderr
        op.wait_for(lambda: 2 in op.stations[1].covering, "formation 1's station to cover 2")
        status, result = op.fly(2, StationAction.GO_TO, go_to(-20.0, 0.0, 4.0, 2.0))
        assert status == SUCCEEDED and result.success, result.message  # served by station 1
        assert abs(result.position.x + 20.0) < 1e-9, result.message

        down: list[Any] = []
        status, result = op.fly(1, StationAction.LAND, Land.Goal(), down)
        assert status == SUCCEEDED and result.message == "landed", result.message
        assert all(op.mode(a) == "landed" for a in (1, 2)) and down
        landing = run_tool(env, str(ROOT / "tools" / "qf_fleet.py"), "land-all")  # as typed
        assert landing.returncode == 0, landing.stdout + landing.stderr
        assert "formation1/ground_station" in landing.stdout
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
