"""What each node of a run subscribes to, as its kind declares it: the lockstep clock's table.

Each kind declares its subscriptions (:mod:`qf_core.subscriptions`) from its settings,
and its node subscribes from that declaration: the agent's
:meth:`~qf_agent.settings.AgentSettings.subscriptions`, the plant's
:meth:`~qf_plant_sim.settings.PlantSettings.subscriptions`, the station's
:class:`~qf_core.subscriptions.StationSubscriptions` of its formation and peer, the
recorder's :meth:`~qf_bag.recording.RecorderSettings.subscriptions`, and the run's
monitor's :func:`monitor_subscriptions` here. This module reads a :class:`~.node_spec.NodeSpec`'s
parameters back into its kind's settings (:func:`qf_ros.parameters.settings_from`) and
hands the declarations to the clock side (:func:`qf_lockstep.clock_side.expected_subscribers`),
so what the clock waits for is the nodes' own list of what they hear, not a second one.
"""

from __future__ import annotations

from collections.abc import Callable, Container, Iterable, Sequence
from dataclasses import dataclass

from qf_agent.settings import AgentSettings
from qf_bag.recording import RecorderSettings
from qf_core.names import FAULT_REQUEST_TOPIC, quad_topic, station_status_topic
from qf_core.node_kinds import NodeKind
from qf_core.subscriptions import StationSubscriptions
from qf_lockstep.clock_side import expected_subscribers
from qf_plant_sim.settings import PlantSettings
from qf_ros.parameters import settings_from

from .node_spec import NodeSpec

Quads = Sequence[tuple[int, int]]
"""(formation, agent) of every quadcopter of the run."""


def _plant(node: NodeSpec, quads: Quads) -> Container[str]:
    return settings_from(PlantSettings, node.parameters).subscriptions().topics


def _agent(node: NodeSpec, quads: Quads) -> Container[str]:
    return settings_from(AgentSettings, node.parameters).subscriptions().topics


def _station(node: NodeSpec, quads: Quads) -> Container[str]:
    """A station listens to every quadcopter of its formation. Its parameters are read
    as they are (the mission model's package is imported by no other:
    test_architecture), its peer is valid in the run (:func:`.processes.standby_peers`)
    as the node checks against the mission."""
    formation = int(node.parameters["formation"])
    peer = int(node.parameters.get("peer_formation", 0))
    return StationSubscriptions(formation, peer).topics(a for f, a in quads if f == formation)


def _recorder(node: NodeSpec, quads: Quads) -> Container[str]:
    return settings_from(RecorderSettings, node.parameters).subscriptions()


DECLARATIONS: dict[NodeKind, Callable[[NodeSpec, Quads], Container[str]]] = {
    NodeKind.PLANT: _plant,
    NodeKind.AGENT: _agent,
    NodeKind.GROUND_STATION: _station,
    NodeKind.RECORDER: _recorder,
}
"""Kind -> what a node of that kind subscribes to (``topic in ...``), given the run's
quadcopters."""


@dataclass(frozen=True)
class MonitorSubscriptions:
    """What the run's monitor (:class:`~.monitor.MissionMonitor`) subscribes to."""

    agents: tuple[str, ...]  #: every quadcopter's status (``AgentStatus``)
    stations: tuple[str, ...]  #: every station's heartbeat (``GroundStationStatus``)
    faults: tuple[str, ...]  #: live fault requests (``std_msgs/String``), run_mission's only

    @property
    def topics(self) -> frozenset[str]:
        return frozenset((*self.agents, *self.stations, *self.faults))


def monitor_subscriptions(quads: Iterable[tuple[int, int]], formations: Iterable[int],
                          live_faults: bool = False) -> MonitorSubscriptions:
    """The monitor's subscriptions: the statuses of ``quads`` ((formation, agent)), the
    heartbeats of the stations of ``formations`` and, with ``live_faults``, the requests."""
    return MonitorSubscriptions(
        tuple(quad_topic(f, a, "status") for f, a in quads),
        tuple(station_status_topic(f) for f in formations),
        (FAULT_REQUEST_TOPIC,) if live_faults else ())


def lockstep_table(processes: Sequence[Sequence[NodeSpec]], quads: Quads,
                   formations: Iterable[int], one_phase: bool = False) -> dict[str, int]:
    """The clock's table of subscription counts over the nodes of ``processes`` and the
    run's monitor (:func:`qf_lockstep.clock_side.expected_subscribers`).

    :param processes: the nodes of each process (those alive, after a crash).
    :param quads: every quadcopter of the run: the monitor and the stations listen to them.
    :param formations: the mission's formations, whose heartbeats the monitor listens to.
    :param one_phase: the plants step on ``/clock``: nobody subscribes to the steps.
    """
    monitor = monitor_subscriptions(quads, formations, live_faults=True)
    return expected_subscribers(processes, lambda node: DECLARATIONS[node.kind](node, quads),
                                [monitor.topics], one_phase)
