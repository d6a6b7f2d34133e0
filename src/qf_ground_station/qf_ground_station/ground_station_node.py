"""Ground station node ``/formation{F}/ground_station``.

It flies its formation's virtual leader from the mission file and sends a signed
VirtualLeaderCommand on every quadcopter's ``uplink`` at ``command_rate``
(``cut_uplinks``, settable live, are not sent: ``station_links.py``). Its signed
heartbeat goes to the peer station, which covers the formation while the heartbeat
is silent (``heartbeats.py``, ``standby.py``); it holds its altitude whenever the
other formation's report would break the height separation, and starts the mission
when its agents and the peer are in (``coordination.py``). Its services and actions
(an operator's hold, land and goals) are ``station_services.py`` and
``station_actions.py``; what it shows people, ``leader_broadcast.py``. With
``lockstep`` (:mod:`qf_lockstep.node_side`) inputs are held to the tick after their
stamp and every tick is acknowledged.
"""

from __future__ import annotations

from typing import Any, Final

from qf_core.names import station_name
from qf_core.signing import new_session, node_keys, sign_message
from qf_core.subscriptions import StationSubscriptions
from qf_core.vocabulary import AgentMode
from qf_interfaces.msg import AgentStatus
from qf_lockstep.node_clock import HostClockNode
from qf_lockstep.node_side import NodeInputs
from qf_mission import load_mission
from qf_ros.lifecycle import run_node
from qf_ros.parameters import declare_settings

from . import conversions as cv
from . import coordination as co
from .heartbeats import LOG_THROTTLE, Heartbeats
from .leader_broadcast import FormationMarkers, LeaderBroadcast
from .settings import StationSettings
from .station_actions import StationActions
from .station_links import StationLinks
from .station_services import StationServices

HOLD_LOG_THROTTLE: Final = 2.0  # [s] between two logs of an altitude hold


class GroundStationNode(HostClockNode):
    """Ground station of one formation, standby for its peer."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("ground_station", **kwargs)
        s = self.settings = declare_settings(self, StationSettings)
        if not s.mission_file:
            raise ValueError("ground station: parameter mission_file is required")
        self.mission = load_mission(s.mission_file)  # MissionError (a ValueError) names the field
        self.core = co.StationCore(self.mission, s, self._now())
        f, peer, commanders = s.formation, self.core.peer, self.core.commanders
        self.name = station_name(f)
        keys = node_keys(s.key_file, s.public_keys, [station_name(peer)] if peer else [],
                         s.signing, self.name)  # signing on and no key given: refuse to start
        self._signer = None if keys is None else keys[0]
        self.session = new_session()

        self._leaders = LeaderBroadcast(self, commanders)  # pose and /tf
        self._inputs = NodeInputs(self, s.lockstep)
        topics = StationSubscriptions(f, peer)  # its declaration, which the clock counts
        self.links = StationLinks(self, topics, self._inputs.callback(0, self._on_agent_status),
                                  self.name)
        self.add_on_set_parameters_callback(self.links.on_set_parameters)
        inputs = [self.links.listen(a) for a in self.mission.formation(f).agent_ids]
        for g in commanders:
            for a in self.mission.formation(g).agent_ids:
                self.links.uplink(g, a)
        self.links.cut_at_start(s.cut_uplinks)  # unknown quadcopters refused, named
        self.create_timer(1.0 / s.command_rate, self._send_commands)
        heartbeats = Heartbeats(self, self.core, self._now, self.name, keys, s.signature_window,
                                self.session, s.status_rate, self._inputs,
                                topics.peer_status)  # the peer's too
        inputs += [heartbeats.subscription] if heartbeats.subscription is not None else []
        FormationMarkers(self, self.core, self._inputs.release)
        StationServices(self, self.core, self._now, self.links.take_in, topics.land_order)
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

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_agent_status(self, msg: AgentStatus, now: float) -> None:
        agent, formation, position, mode = cv.agent_heard(msg)
        problem = self.core.on_agent(agent, formation, position, now, mode)
        if problem is not None:
            self.get_logger().error(f"{self.name}: refused agent status: {problem}",
                                    throttle_duration_sec=LOG_THROTTLE)
        elif mode == AgentMode.LANDED and self.core.on_landed(agent):
            self.get_logger().info(f"{self.name}: quad{agent} landed: dropped")

    def _send_commands(self) -> None:
        self._inputs.release()
        period = self.core.period(self._now())
        log = self.get_logger()
        for line in period.warning_lines(self.name):  # one call site: always a warning
            log.warning(line)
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
            self.links.send(formation, self.core.recipients(formation), command)
            self._leaders.publish(formation, plan, stamp)


def main(args: list[str] | None = None) -> int:
    return run_node(GroundStationNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
