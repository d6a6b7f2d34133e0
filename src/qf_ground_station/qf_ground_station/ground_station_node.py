"""Ground station node ``/formation{F}/ground_station``.

It reads the mission file, drives its formation's virtual leader with the
mission planner, and sends a VirtualLeaderCommand on every quadcopter's own
``uplink`` at ``command_rate``. It publishes the virtual leader as a pose and a
GroundStationStatus heartbeat, listens to the peer station's heartbeat, takes
the peer's formation over when the peer falls silent and hands it back when
the peer returns (see ``standby.py``), and holds its altitude whenever the
other formation's last report would break the height separation.

The mission starts when every agent of the formation reports in (and the peer
station is ready too, or ``peer_start_wait`` has passed), so both formations
fly on one mission clock. Uplinks named in ``cut_uplinks`` are not sent: a
real link cut, settable live (``ros2 param set ... cut_uplinks "[2]"``).
"""

from __future__ import annotations

from typing import Any

from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import (
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter
from visualization_msgs.msg import MarkerArray

from qf_common.lifecycle import run_node
from qf_common.names import (
    formation_markers_topic,
    quad_topic,
    station_name,
    station_status_topic,
    virtual_leader_topic,
)
from qf_common.parameters import float_range, int_range
from qf_common.qos import COMMAND_QOS, STATUS_QOS
from qf_interfaces.msg import AgentStatus, GroundStationStatus, VirtualLeaderCommand

from . import conversions as cv
from .commander import PHASE_WAITING, FormationCommander
from .planner import load_mission
from .standby import (
    KIND_HANDBACK,
    KIND_RESUME,
    KIND_SUSPEND,
    KIND_TAKEOVER,
    KIND_YIELD,
    OWN_STANDBY,
    StandbyArbiter,
)

MARKER_PERIOD = 0.5  # [s] visualisation markers: slow, they are for people
PHASE_READY = "ready"
PHASE_STANDBY = "standby"


class GroundStationNode(Node):
    """Ground station of one formation, standby for its peer."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("ground_station", **kwargs)
        d = ParameterDescriptor
        p = self.declare_parameter
        mission_file = str(p("mission_file", "", d(description="mission YAML file",
                                                   read_only=True)).value)
        self.formation = int(p("formation", 1, d(
            description="formation this station owns", read_only=True,
            integer_range=int_range(1, 1000))).value)
        peer = int(p("peer_formation", 0, d(
            description="formation of the peer station (0: no peer)", read_only=True,
            integer_range=int_range(0, 1000))).value)
        command_rate = float(p("command_rate", 20.0, d(
            description="uplink command rate [Hz]", read_only=True,
            floating_point_range=float_range(1.0, 200.0))).value)
        status_rate = float(p("status_rate", 10.0, d(
            description="heartbeat rate [Hz]", read_only=True,
            floating_point_range=float_range(1.0, 100.0))).value)
        heartbeat_timeout = float(p("heartbeat_timeout", 0.5, d(
            description="the peer is presumed dead after this long without a heartbeat [s]",
            read_only=True, floating_point_range=float_range(0.05, 30.0))).value)
        handback_hold = float(p("handback_hold", 3.5, d(
            description="a returning owner must be heard this long before hand-back [s]; "
                        "longer than its discovery_grace, so it has finished listening",
            read_only=True, floating_point_range=float_range(0.0, 60.0))).value)
        discovery_grace = float(p("discovery_grace", 3.0, d(
            description="after start, listen this long for a peer covering this formation "
                        "before commanding it (DDS discovery of a new process) [s]",
            read_only=True, floating_point_range=float_range(0.0, 60.0))).value)
        self.agent_wait_timeout = float(p("agent_wait_timeout", 60.0, d(
            description="start without the agents that did not report after this long [s]",
            read_only=True, floating_point_range=float_range(0.0, 3600.0))).value)
        self.peer_start_wait = float(p("peer_start_wait", 5.0, d(
            description="start without the peer when it is not ready after this long [s]",
            read_only=True, floating_point_range=float_range(0.0, 3600.0))).value)
        p("cut_uplinks", [0], d(description="agents whose uplink is cut (fault injection; 0: none)"))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._cut: set[int] = set()

        if not mission_file:
            raise ValueError("ground station: parameter mission_file is required")
        self.mission = load_mission(mission_file)  # MissionError (a ValueError) names the field
        if self.formation not in self.mission.formation_ids:
            raise ValueError(
                f"ground station: formation {self.formation} is not in {mission_file} "
                f"(formations: {list(self.mission.formation_ids)})"
            )
        self.name = station_name(self.formation)
        self.peer = peer if peer in self.mission.formation_ids and peer != self.formation else 0
        self.commanders = {
            f: FormationCommander(self.mission.formation(f), self.mission.min_altitude_separation,
                                  self.mission.footprint_margin)
            for f in ((self.formation, self.peer) if self.peer else (self.formation,))
        }
        self.arbiter = (
            StandbyArbiter(self.formation, self.peer, heartbeat_timeout, handback_hold=handback_hold,
                           discovery_grace=max(discovery_grace, heartbeat_timeout))
            if self.peer else None
        )
        self._commands: tuple[int, ...] = (self.formation,) if not self.peer else ()
        self._seq = 0
        self._created = self._now()
        self._agents_seen: set[int] = set()
        self._ready_since: float | None = None
        self._note = "waiting for agents"
        self._peer_msg: GroundStationStatus | None = None
        self._peer_received: float | None = None
        self._positions: dict[int, tuple[float, float, float]] = {}

        self._uplinks = {
            (f, a.id): self.create_publisher(VirtualLeaderCommand, quad_topic(f, a.id, "uplink"),
                                             COMMAND_QOS)
            for f in self.commanders for a in self.mission.formation(f).agents
        }
        self._vl_pubs = {
            f: self.create_publisher(PoseStamped, virtual_leader_topic(f), STATUS_QOS)
            for f in self.commanders
        }
        self._marker_pubs = {
            f: self.create_publisher(MarkerArray, formation_markers_topic(f), STATUS_QOS)
            for f in self.commanders
        }
        self._status_pub = self.create_publisher(
            GroundStationStatus, station_status_topic(self.formation), STATUS_QOS)
        for a in self.mission.formation(self.formation).agents:
            self.create_subscription(AgentStatus, quad_topic(self.formation, a.id, "status"),
                                     self._on_agent_status, STATUS_QOS)
        if self.peer:
            self.create_subscription(GroundStationStatus, station_status_topic(self.peer),
                                     self._on_peer_status, STATUS_QOS)
        self.create_timer(1.0 / command_rate, self._send_commands)
        self.create_timer(1.0 / status_rate, self._heartbeat)
        self.create_timer(MARKER_PERIOD, self._publish_markers)
        self.get_logger().info(
            f"{self.name}: mission {self.mission.name!r}, "
            f"{len(self.mission.formation(self.formation).agents)} agents, "
            f"{self.mission.formation(self.formation).duration:.0f} s plan, "
            f"peer {f'formation{self.peer}' if self.peer else 'none'}"
        )

    # -- parameters and inputs ------------------------------------------------
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for param in params:
            if param.name == "cut_uplinks":
                values = [int(v) for v in param.value]
                known = {a for (_, a) in self._uplinks}
                unknown = [v for v in values if v and v not in known]
                if unknown:
                    return SetParametersResult(
                        successful=False,
                        reason=f"cut_uplinks: unknown agents {unknown}; known {sorted(known)}")
                new = {v for v in values if v}
                for agent in sorted(new - self._cut):
                    self.get_logger().warning(f"{self.name}: uplink to quad{agent} cut")
                for agent in sorted(self._cut - new):
                    self.get_logger().info(f"{self.name}: uplink to quad{agent} restored")
                self._cut = new
        return SetParametersResult(successful=True)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_agent_status(self, msg: AgentStatus) -> None:
        self._agents_seen.add(int(msg.agent))
        self._positions[int(msg.agent)] = (msg.position.x, msg.position.y, msg.position.z)

    def _on_peer_status(self, msg: GroundStationStatus) -> None:
        assert self.arbiter is not None
        try:
            status = cv.peer_status(msg)
        except ValueError as error:
            self.get_logger().error(f"{self.name}: refused peer heartbeat: {error}",
                                    throttle_duration_sec=1.0)
            return
        if self.arbiter.on_peer_status(status, self._now()):
            self._peer_msg, self._peer_received = msg, self._now()

    # -- mission start and standby --------------------------------------------
    def _own_start_gate(self, now: float) -> float | None:
        """Mission time to start the own formation at, or None to keep waiting."""
        agents = set(self.mission.formation(self.formation).agent_ids)
        if not agents <= self._agents_seen and now - self._created < self.agent_wait_timeout:
            missing = sorted(agents - self._agents_seen)
            self._note = f"waiting for agents {missing}"
            return None
        if self._ready_since is None:
            self._ready_since = now
            if not agents <= self._agents_seen:
                self.get_logger().warning(
                    f"{self.name}: starting without agents {sorted(agents - self._agents_seen)}")
        peer = self._peer_msg
        if not self.peer or (self.arbiter is not None and not self.arbiter.peer_fresh(now)):
            if self.peer and now - self._ready_since < self.peer_start_wait:
                self._note = "ready, waiting for the peer station"
                return None
            return 0.0
        assert peer is not None
        if peer.phase in (PHASE_WAITING,):
            if now - self._ready_since < self.peer_start_wait:
                self._note = "ready, waiting for the peer's agents"
                return None
            return 0.0
        if peer.phase in (PHASE_READY, PHASE_STANDBY):
            return 0.0
        # the peer flies already: join its mission clock (both plans share t = 0)
        assert self._peer_received is not None
        return float(peer.mission_time) + (now - self._peer_received)

    def _arbitrate(self, now: float) -> None:
        if self.arbiter is None:
            return
        decision = self.arbiter.update(now)
        for t in decision.transitions:
            self.get_logger().warning(
                f"{self.name}: {t.kind} formation{t.formation} ({t.reason})"
                + (f" from mission time {t.mission_time:.2f} s" if t.mission_time is not None else ""))
            commander = self.commanders[t.formation]
            if t.kind in (KIND_TAKEOVER, KIND_RESUME) and t.mission_time is not None:
                commander.start(now, t.mission_time)
            elif t.kind in (KIND_HANDBACK, KIND_YIELD, KIND_SUSPEND) and t.formation != self.formation:
                commander.stop()
            self._note = f"{t.kind} formation{t.formation}"
        self._commands = decision.commands
        if decision.own_state == OWN_STANDBY:
            self._note = decision.note

    # -- periodic work ----------------------------------------------------------
    def _other_formation_report(self, formation: int, now: float) -> tuple[float | None, Any]:
        """Altitude and footprint of the formation other than ``formation``."""
        other = next((f for f in self.mission.formation_ids if f != formation), None)
        if other is None:
            return None, None
        if other in self.commanders and other in self._commands:
            commander = self.commanders[other]
            if commander.last is not None:
                return float(commander.last.position[2]), commander.footprint(commander.last.position)
        peer = self._peer_msg
        if peer is None or self._peer_received is None or other not in self.commanders:
            return None, None
        age = now - self._peer_received
        for f, t, altitude in zip(peer.covering, peer.covering_mission_time, peer.covering_altitude):
            if f == other:
                return float(altitude), self.commanders[other].planned_footprint(t + age)
        return None, None

    def _send_commands(self) -> None:
        now = self._now()
        # decide on fresh information every period: a station out of a freeze
        # must not send commands from a decision made before it
        self._arbitrate(now)
        own = self.commanders[self.formation]
        if self.formation in self._commands and not own.started:
            start_at = self._own_start_gate(now)
            if start_at is not None:
                own.start(now, start_at)
                self._note = f"mission started at mission time {start_at:.2f} s"
                self.get_logger().info(f"{self.name}: {self._note}")
        stamp = self.get_clock().now().to_msg()
        for formation in self._commands:
            commander = self.commanders[formation]
            if not commander.started:
                continue
            altitude, footprint = self._other_formation_report(formation, now)
            # the lower-numbered formation takes the upper side when level
            plan = commander.command(now, altitude, footprint,
                                     prefer_above=formation < max(self.mission.formation_ids))
            if plan.altitude_held:
                self.get_logger().warning(
                    f"{self.name}: formation{formation} altitude held at {plan.position[2]:.2f} m "
                    f"({plan.reason})", throttle_duration_sec=2.0)
            self._seq += 1
            for agent in self.mission.formation(formation).agent_ids:
                if agent in self._cut:
                    continue
                self._uplinks[(formation, agent)].publish(
                    cv.command_message(plan, formation, self.name, self._seq, stamp))
            self._vl_pubs[formation].publish(cv.virtual_leader_pose(plan, stamp))

    def _publish_markers(self) -> None:
        stamp = self.get_clock().now().to_msg()
        for formation in self._commands:
            commander = self.commanders[formation]
            if commander.last is None:
                continue
            plan = self.mission.formation(formation)
            positions = self._positions if formation == self.formation else {}
            links = [(src, dst) for dst, sources in plan.relay_graph for src in sources]
            self._marker_pubs[formation].publish(cv.formation_markers(
                formation, commander.last, {a.id: a.offset for a in plan.agents},
                {a: p for a, p in positions.items() if a in plan.agent_ids}, links, stamp))

    def _heartbeat(self) -> None:
        now = self._now()
        own = self.commanders[self.formation]
        msg = GroundStationStatus()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = "world"
        msg.station, msg.formation = self.name, self.formation
        msg.covering = [int(f) for f in self._commands]
        msg.covering_mission_time = [self.commanders[f].mission_time(now) for f in self._commands]
        msg.covering_altitude = [self.commanders[f].altitude(now) for f in self._commands]
        if self.formation not in self._commands and self.peer:
            msg.phase = PHASE_STANDBY
        elif not own.started:
            msg.phase = PHASE_READY if self._ready_since is not None else PHASE_WAITING
        else:
            msg.phase = own.last.phase if own.last is not None else PHASE_READY
        msg.mission_time = own.mission_time(now)
        msg.commanded_altitude = own.altitude(now)
        msg.altitude_hold = bool(own.last is not None and own.last.altitude_held)
        msg.note = self._note
        self._status_pub.publish(msg)


def main(args: list[str] | None = None) -> int:
    return run_node(GroundStationNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
