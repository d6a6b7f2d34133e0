"""Ground station node ``/formation{F}/ground_station``.

It flies its formation's virtual leader from the mission file and sends a signed
VirtualLeaderCommand on every quadcopter's ``uplink`` at ``command_rate``
(``cut_uplinks``, settable live, are not sent). Its signed heartbeat goes to the
peer station, which covers the formation while the heartbeat is silent
(``standby.py``); it holds its altitude whenever the other formation's report
would break the height separation, and starts the mission when its agents and
the peer are in (``coordination.py``). Its services and actions (an operator's hold,
land and goals) are ``station_services.py`` and ``station_actions.py``. With
``lockstep`` (:mod:`qf_common.lockstep`) inputs are held to the tick after their
stamp and every tick is acknowledged.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, Final

from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from visualization_msgs.msg import MarkerArray

from qf_common.lockstep import NodeInputs
from qf_common.node_clock import HostClockNode
from qf_core.links import change_cuts, unknown_agents
from qf_core.names import formation_markers_topic, station_name, station_status_topic
from qf_core.signing import Gate, new_session, node_keys, sign_message
from qf_core.vocabulary import AgentMode
from qf_interfaces.msg import AgentStatus, GroundStationStatus
from qf_mission import load_mission
from qf_ros.lifecycle import run_node
from qf_ros.parameters import declare_settings
from qf_ros.qos import STATUS_QOS

from . import conversions as cv
from . import coordination as co
from .leader_broadcast import LeaderBroadcast
from .settings import StationSettings
from .station_actions import StationActions
from .station_services import StationLinks, StationServices

MARKER_PERIOD: Final = 0.5  # [s] visualisation markers: slow, they are for people
LOG_THROTTLE: Final = 1.0  # [s] between two logs of one repeated refusal
HOLD_LOG_THROTTLE: Final = 2.0  # [s] between two logs of an altitude hold


class GroundStationNode(HostClockNode):
    """Ground station of one formation, standby for its peer."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("ground_station", **kwargs)
        s = self.settings = declare_settings(self, StationSettings)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._cut: frozenset[int] = frozenset()
        if not s.mission_file:
            raise ValueError("ground station: parameter mission_file is required")
        self.mission = load_mission(s.mission_file)  # MissionError (a ValueError) names the field
        self.core = co.StationCore(self.mission, s, self._now())
        f, peer, commanders = s.formation, self.core.peer, self.core.commanders
        self.name = station_name(f)
        keys = node_keys(s.key_file, s.public_keys, [station_name(peer)] if peer else [],
                         s.signing, self.name)  # signing on and no key given: refuse to start
        self._signer = None if keys is None else keys[0]
        self._peer_gate = Gate(None if keys is None else keys[1], s.signature_window)
        self.session, self._beats = new_session(), 0

        self._leaders = LeaderBroadcast(self, commanders)  # pose and /tf
        self._marker_pubs = {g: self.create_publisher(MarkerArray, formation_markers_topic(g),
                                                      STATUS_QOS) for g in commanders}
        self._status_pub = self.create_publisher(GroundStationStatus, station_status_topic(f),
                                                 STATUS_QOS)
        self._inputs = NodeInputs(self, s.lockstep)
        self.links = StationLinks(self, f, self._inputs.callback(0, self._on_agent_status))
        inputs = [self.links.listen(a) for a in self.mission.formation(f).agent_ids]
        for g in commanders:
            for a in self.mission.formation(g).agent_ids:
                self.links.uplink(g, a)
        if peer:
            inputs.append(self.create_subscription(
                GroundStationStatus, station_status_topic(peer),
                self._inputs.callback(1, self._on_peer_status), STATUS_QOS))
        self.create_timer(1.0 / s.command_rate, self._send_commands)
        self.create_timer(1.0 / s.status_rate, self._heartbeat)
        self.create_timer(MARKER_PERIOD, self._publish_markers)
        StationServices(self, self.core, self._now, self.links.take_in)
        StationActions(self, self.core, self._now, self.name, s.feedback_rate,
                       self._inputs.release)
        self._inputs.take_part(inputs)  # last: acknowledges after the other timers
        own = self.mission.formation(f)
        self.get_logger().info(
            f"{self.name}: mission {self.mission.name!r}, {len(own.agents)} agents, "
            f"{own.duration:.0f} s plan, peer {f'formation{peer}' if peer else 'none'}")
        if not s.signing:
            self.get_logger().warning(f"{self.name}: signing:=false: sending UNSIGNED commands")
        else:
            self.get_logger().info(f"{self.name}: signing, session {self.session:016x}")

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for param in params:
            if param.name == "cut_uplinks":
                unknown = unknown_agents(param.value, known := self.links.agents)
                if unknown:
                    return SetParametersResult(
                        successful=False,
                        reason=f"cut_uplinks: unknown agents {unknown}; known {sorted(known)}")
                change = change_cuts(self._cut, param.value)
                log = self.get_logger()
                change.announce(log.warning, log.info, f"{self.name}: uplink to quad{{}}")
                self._cut = change.now_cut
        return SetParametersResult(successful=True)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_agent_status(self, msg: AgentStatus, now: float) -> None:
        p = msg.position
        problem = self.core.on_agent(int(msg.agent), int(msg.formation), (p.x, p.y, p.z), now,
                                     msg.mode)
        if problem is not None:
            self.get_logger().error(f"{self.name}: refused agent status: {problem}",
                                    throttle_duration_sec=LOG_THROTTLE)
        elif msg.mode == AgentMode.LANDED and self.core.on_landed(int(msg.agent)):
            self.get_logger().info(f"{self.name}: quad{msg.agent} landed: dropped")

    def _on_peer_status(self, msg: GroundStationStatus, now: float) -> None:
        gate = self._peer_gate
        if gate.admit(cv.signed_heartbeat(msg), now, "peer") is not None:
            self._log_refusals(now)
            return
        try:  # the peer's stamp on this station's clock: the two hosts' clocks may differ
            status = cv.peer_status(msg)
            status = replace(status, stamp=gate.local(status.station, status.stamp))
        except ValueError as error:
            self.get_logger().error(f"{self.name}: refused peer heartbeat: {error}",
                                    throttle_duration_sec=LOG_THROTTLE)
            return
        self.core.on_peer(status, cv.station_report(msg), now)

    def _log_refusals(self, now: float) -> None:
        """At most one line per second and reason (one call site: always a warning)."""
        for refusal, count, station, _ in self._peer_gate.due(now):
            self.get_logger().warning(f"{self.name}: refused {count} {refusal} heartbeat(s) "
                                      f"claiming to be from {station!r}")

    def _send_commands(self) -> None:
        self._inputs.release()
        period = self.core.period(self._now())
        log = self.get_logger()
        for t in period.transitions:
            since = "" if t.mission_time is None else f" from mission time {t.mission_time:.2f} s"
            log.warning(f"{self.name}: {t.kind} formation{t.formation} ({t.reason}){since}")
        for line in period.agent_lines:  # lost or heard again: one severity
            log.warning(line)
        if period.gate is not None and period.gate.started_without:
            log.warning(f"{self.name}: starting without agents "
                        f"{list(period.gate.started_without)}")
        if period.gate is not None and period.gate.start_at is not None:
            log.info(f"{self.name}: {self.core.note}")
        stamp = self.get_clock().now().to_msg()
        for formation, plan, seq in period.commands:
            if plan.altitude_held:
                log.warning(f"{self.name}: formation{formation} altitude held at "
                            f"{plan.position[2]:.2f} m ({plan.reason})",
                            throttle_duration_sec=HOLD_LOG_THROTTLE)
            command = sign_message(cv.command_message(plan, formation, self.name, seq, stamp,
                                                      self.session), self._signer)
            for agent in self.core.recipients(formation):
                if agent not in self._cut:
                    self.links.uplink(formation, agent).publish(command)
            self._leaders.publish(formation, plan, stamp)

    def _publish_markers(self) -> None:
        self._inputs.release()
        stamp = self.get_clock().now().to_msg()
        for formation in self.core.commanding:
            last = self.core.commanders[formation].last
            if last is not None:
                positions = self.core.positions if formation == self.core.formation else {}
                self._marker_pubs[formation].publish(cv.formation_markers(
                    self.mission.formation(formation), last, positions, stamp))

    def _heartbeat(self) -> None:
        self._inputs.release()
        self._log_refusals(self._now())  # the refusals since the last line, if any
        report = self.core.heartbeat(self.name, self._now())
        self._beats += 1
        msg = cv.status_message(report, self.get_clock().now().to_msg(), self.session,
                                self._beats, self._peer_gate.refused)
        self._status_pub.publish(sign_message(msg, self._signer))


def main(args: list[str] | None = None) -> int:
    return run_node(GroundStationNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
