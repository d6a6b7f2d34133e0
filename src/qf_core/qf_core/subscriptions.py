"""What each kind of qf node subscribes to, declared once (pure, stdlib only).

A node subscribes from its declaration, and the lockstep clock counts the same
declarations (:mod:`qf_bringup.subscriptions`, :func:`qf_lockstep.clock_side.expected_subscribers`)
to know how many subscribers each topic has once the graph is up: so there is one list of
who hears what, not a second one in the bring-up. Each node package makes its
declaration from its settings (:meth:`qf_agent.settings.AgentSettings.subscriptions`,
:meth:`qf_plant_sim.settings.PlantSettings.subscriptions`,
:meth:`qf_bag.recording.RecorderSettings.subscriptions`; a station from its formation
and its checked peer). ``topic in declaration`` says whether the node subscribes to it;
the finite ones list theirs in ``topics``. The lockstep protocol's own topics (``/clock``,
the steps, the clock's table) are not declared here: :mod:`qf_lockstep` subscribes to
them for the node, once per process.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from .names import LAND_ORDER_TOPIC, quad_topic, station_status_topic


@dataclass(frozen=True)
class AgentSubscriptions:
    """What an agent subscribes to (``qf_agent``'s ``agent_inputs`` and ``agent_node``)."""

    uplink: str  #: its station's commands (``VirtualLeaderCommand``)
    relays: tuple[str, ...]  #: its relay neighbours' relays (``CommandRelay``), ascending
    statuses: tuple[str, ...]  #: its watched neighbours' statuses (``AgentStatus``)
    odometry: str  #: its plant's odometry (``nav_msgs/Odometry``)

    @classmethod
    def of(cls, formation: int, agent: int, neighbours: Iterable[int],
           watched: Iterable[str]) -> AgentSubscriptions:
        """Quadcopter ``agent`` of ``formation``, taking relays from ``neighbours`` (of its
        formation) and watching the statuses of the namespaces ``watched``."""
        return cls(uplink=quad_topic(formation, agent, "uplink"),
                   relays=tuple(quad_topic(formation, n, "relay") for n in sorted(neighbours)),
                   statuses=tuple(f"{namespace}/status" for namespace in watched),
                   odometry=quad_topic(formation, agent, "odom"))

    @property
    def topics(self) -> frozenset[str]:
        return frozenset((self.uplink, *self.relays, *self.statuses, self.odometry))


@dataclass(frozen=True)
class PlantSubscriptions:
    """What a plant subscribes to (``qf_plant_sim``'s ``plant_node``); in a two-phase
    lockstep run its process subscribes to the steps on top
    (:meth:`qf_lockstep.node_side.ProcessLockstep.subscribe_steps`)."""

    control: str  #: its agent's control (``ControlInput``)

    @classmethod
    def of(cls, formation: int, agent: int) -> PlantSubscriptions:
        """The plant of quadcopter ``agent`` of ``formation``."""
        return cls(control=quad_topic(formation, agent, "control"))

    @property
    def topics(self) -> frozenset[str]:
        return frozenset((self.control,))


@dataclass(frozen=True)
class StationSubscriptions:
    """What a ground station subscribes to (``qf_ground_station``'s ``station_links``,
    ``heartbeats`` and ``station_services``).

    :param formation: its own formation.
    :param peer: its hot-standby peer's formation (0: none).
    """

    formation: int
    peer: int
    land_order: str = LAND_ORDER_TOPIC  #: the run's land order (``std_msgs/Empty``, latched)

    def status(self, agent: int) -> str:
        """The status (``AgentStatus``) of ``agent`` of its formation: one subscription
        per agent, made as the agent comes in (from the mission, or taken in)."""
        return quad_topic(self.formation, agent, "status")

    @property
    def peer_status(self) -> str | None:
        """The peer's heartbeat (``GroundStationStatus``); None without a peer."""
        return station_status_topic(self.peer) if self.peer else None

    def topics(self, agents: Iterable[int]) -> frozenset[str]:
        """Every topic, with ``agents`` the quadcopters of its formation."""
        peer = () if self.peer_status is None else (self.peer_status,)
        return frozenset((*(self.status(a) for a in agents), *peer, self.land_order))


@dataclass(frozen=True)
class RecorderSubscriptions:
    """What the recorder subscribes to (``qf_bag``'s ``recorder_node``): every topic with
    a publisher but ``excluded``, as it discovers them."""

    excluded: frozenset[str]  #: never recorded (``exclude_topics``)

    def __contains__(self, topic: object) -> bool:
        return topic not in self.excluded
