"""The mission model: frozen dataclasses of a validated mission, and its error.

A mission describes one or more formations (paper, Sections 2 and 4): for each
formation its control scheme, agent mass, the agents with their offsets from
the formation's virtual leader (VL), an optional relay graph, and the mission
planner's legs (join, track, sweep, hover) that drive the VL.  Missions are
built by :func:`~qf_mission.mission_file.parse_mission`, which
checks them; this module only holds the data and the small properties derived
from it, and imports no other planner module.

Frames and units: positions are in the ``world`` frame (ENU, z up) in metres,
times in seconds of mission time (t = 0 when the mission starts), yaw in
radians about world z, speeds in m/s, masses in kg.

This module does not import rclpy.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace
from enum import StrEnum

import numpy as np

from qf_core.vocabulary import Phase, Scheme
from qf_mission.disturbance import DisturbanceConfig
from qf_mission.geofence import Geofence

DEFAULT_MAX_SPEED = 4.0
"""Default bound on the peak virtual-leader speed of any leg [m/s]."""

DEFAULT_LEADER_BLEND = 2.0
"""Default speed-ramp time at each end of a track leg flown with feed-forward [s].

A formation with ``feedforward: true`` is commanded the VL's velocity and
acceleration and follows them closely only where the vehicle can: a velocity
step (the constant-speed law at a leg boundary) cannot be followed and leaves a
transient of 1.6-1.8 m at 3 m/s.  The ramp (``leader_blend``, see
:mod:`~.virtual_leader`) raises the speed from rest over ``T_b``, with a peak
acceleration of ``1.875 v / T_b``: 3.1 m/s² (a tilt of 17°, thrust 1.05 times
hover, the limit being 2.5 times) for the 3.3 m/s peak of a 3 m/s leg of 24 s.
2 s is long against the attitude response, and keeps the peak speed
``|to - start| / (T - T_b)`` of the shortest shipped legs (30 m in 10 s: 3.75 m/s)
under the default ``max_speed``; it halves the formation error RMS over a 3 m/s
leg against the speed step (0.39 -> 0.20 m servo, 0.43 -> 0.20 m model following,
nonlinear plant, one agent).  Longer ramps lower it further (0.13 m at 4 s) at the
cost of a higher peak speed."""

DEFAULT_MIN_SWEEP_PERIOD = 15.0
"""Default lower bound on a sweep's period [s] (closed-loop bandwidth, see docs)."""

DEFAULT_SAMPLE_DT = 0.5
"""Default step of the plan-time separation grid [s]."""

MISSION_NAME_PATTERN = re.compile(r'^[A-Za-z0-9_][A-Za-z0-9_.-]*$')
"""What ``mission.name`` may be: letters, digits, ``_ . -``, not starting with ``.`` or ``-``."""

Vector3 = tuple[float, float, float]
"""A 3-vector [m; world frame, ENU, z up]."""


class FaultKind(StrEnum):
    """Kinds of injected faults (used by failover and the test harness)."""

    CUT_UPLINK = 'cut_uplink'
    """The ground-station uplink of one quadcopter is cut."""
    CUT_RELAY = 'cut_relay'
    """Relays from one quadcopter to another are cut."""
    STOP_STATION = 'stop_station'
    """The ground station of a formation stops; the peer station takes over."""
    RESTART_STATION = 'restart_station'
    """That station restarts and takes its formation back."""
    KILL = 'kill'
    """The process of an agent, a plant, a station or the recorder is killed (kill -9),
    and restarted ``restart_after`` seconds later when that is given."""


class MissionError(ValueError):
    """A mission file or mapping that must not be flown.

    ``str(error)`` reads ``<source>: <path>: <detail>``.

    :ivar source: file name or label of the mission that was refused.
    :ivar path: field path of the offending value, e.g. ``formations[0].agents[2].offset``.
    :ivar detail: what was expected and what was found.
    """

    def __init__(self, source: str, path: str, detail: str) -> None:
        super().__init__(f'{source}: {path}: {detail}')
        self.source = source
        self.path = path
        self.detail = detail


@dataclass(frozen=True)
class AgentSpec:
    """One quadcopter of a formation.

    :ivar id: global quadcopter number (1-3 formation 1, 4-7 formation 2 in the paper).
    :ivar offset: commanded slot relative to the virtual leader [m; world frame].
        The slot is ``VL position + offset``; the offset does not rotate with yaw.
    :ivar initial_position: where the quadcopter starts (on the ground, z = 0, in the
        shipped missions) [m; world frame].
    """

    id: int
    offset: Vector3
    initial_position: Vector3


@dataclass(frozen=True)
class Leg:
    """One resolved leg of a mission plan, chained from the previous leg's end.

    Times are mission time; the leg covers ``[start_time, end_time)``.

    :ivar phase: ``join`` or ``hover`` (hold ``start``), ``track`` (straight line at
        constant speed, with speed ramps of ``blend`` at both ends) or ``sweep``
        (straight line plus a sinusoid across it in X-Y); one of
        :data:`~qf_core.vocabulary.FLIGHT_PHASES`.
    :ivar start_time: mission time the leg begins [s].
    :ivar duration: length of the leg in time [s], > 0. For track and sweep it is
        ``|end - start| / speed``.
    :ivar start: VL position at the start of the leg [m; world frame].
    :ivar end: VL position at the end of the leg [m; world frame]; equal to ``start``
        for join and hover.
    :ivar speed: progress speed along ``start -> end`` [m/s]; 0 for join and hover.
        For a track with a ``blend`` it is the mean speed ``|end - start| / duration``;
        the peak is :attr:`peak_speed`.
    :ivar amplitude: sweep amplitude across the leg direction [m]; 0 unless sweep.
    :ivar period: sweep period [s]; ``None`` unless sweep.
    :ivar blend: track only: the time of the speed ramp at each end of the leg, from
        and to rest, at most ``duration / 2`` [s]; 0 (the default, and always for
        ``feedforward: false``) is the paper's constant-speed law.  See
        :mod:`~.virtual_leader`.
    :ivar shape: reshape only: the shape flown into (a
        :class:`~qf_core.vocabulary.SlotShape` value); empty otherwise.
    :ivar offsets: reshape only: the offsets flown into over the leg, one per agent in
        the formation's order [m; world frame] (named shapes resolved by
        :func:`~.reshape.requested_offsets`); empty otherwise.
    """

    phase: Phase
    start_time: float
    duration: float
    start: Vector3
    end: Vector3
    speed: float = 0.0
    amplitude: float = 0.0
    period: float | None = None
    shape: str = ''
    offsets: tuple[Vector3, ...] = ()
    blend: float = 0.0

    @property
    def end_time(self) -> float:
        """Mission time the leg ends [s]."""
        return self.start_time + self.duration

    @property
    def peak_speed(self) -> float:
        """Largest VL speed during the leg [m/s].

        For a sweep the along-leg and across-leg velocities are orthogonal, so the
        peak is ``sqrt(speed**2 + (2*pi*amplitude/period)**2)``; for a track with a
        ``blend`` T_b it is ``|end - start| / (duration - T_b)``, reached between the
        ramps.
        """
        if self.blend > 0.0:
            return math.dist(self.start, self.end) / (self.duration - self.blend)
        if self.period is None:
            return self.speed
        return math.hypot(self.speed, 2.0 * math.pi * self.amplitude / self.period)


@dataclass(frozen=True)
class FormationPlan:
    """One formation: its agents, scheme, and the plan its ground station flies.

    :ivar id: formation number (1: triangle, 2: parallelogram in the paper).
    :ivar scheme: ``servo`` (LQR PI servomechanism) or ``model_following``.
    :ivar mass: mass of each quadcopter of the formation [kg] (homogeneous formation).
    :ivar agents: the quadcopters, in file order.
    :ivar relay_graph: ``(agent, neighbours)`` pairs, sorted by agent: the neighbours
        (in file order) whose relays the agent accepts when its uplink is lost.
        Agents not listed accept no relays. See :meth:`relay_sources`.
    :ivar start: VL position of the join [m; world frame].
    :ivar yaw: commanded VL yaw for the whole plan [rad; about world z].
    :ivar legs: the resolved legs; the first is always ``join``.
    :ivar feedforward: the agents use command feed-forward (the default); False flies
        the paper's law exactly.  With feed-forward the track legs have speed ramps
        (:attr:`Leg.blend`).
    :ivar leader_blend: the speed-ramp time asked for the track legs [s] (each leg's
        :attr:`Leg.blend` is this, or half the leg if shorter); 0 without feed-forward.
    :ivar interactive: ``plan: interactive``: no legs; the formation waits on the ground
        for an operator's goals (the station's actions), ``start`` being its ground point
        (the mean of its agents' initial positions less their offsets, at z = 0).
    """

    id: int
    scheme: Scheme
    mass: float
    agents: tuple[AgentSpec, ...]
    relay_graph: tuple[tuple[int, tuple[int, ...]], ...]
    start: Vector3
    yaw: float
    legs: tuple[Leg, ...]
    feedforward: bool = True
    leader_blend: float = 0.0
    interactive: bool = False

    @property
    def duration(self) -> float:
        """Mission time at which the last leg ends [s]; ``inf`` for an interactive plan
        (it ends when the operator's goals do)."""
        return math.inf if self.interactive else self.legs[-1].end_time

    @property
    def end(self) -> Vector3:
        """VL position held after the last leg [m; world frame]; ``start`` when interactive."""
        return self.legs[-1].end if self.legs else self.start

    @property
    def agent_ids(self) -> tuple[int, ...]:
        """Quadcopter numbers of the formation, in file order."""
        return tuple(agent.id for agent in self.agents)

    @property
    def offsets(self) -> np.ndarray:
        """Offsets of the agents from the VL, shape (n_agents, 3) [m; world frame]."""
        return np.array([agent.offset for agent in self.agents], dtype=float)

    def agent(self, agent_id: int) -> AgentSpec:
        """The agent with global number ``agent_id``.

        :raises KeyError: the agent is not in this formation.
        """
        for agent in self.agents:
            if agent.id == agent_id:
                return agent
        raise KeyError(f'agent {agent_id} is not in formation {self.id} '
                       f'(agents {list(self.agent_ids)})')

    def relay_sources(self, agent_id: int) -> tuple[int, ...]:
        """Neighbours whose relays ``agent_id`` accepts, in file order (may be empty)."""
        for agent, neighbours in self.relay_graph:
            if agent == agent_id:
                return neighbours
        return ()

    @property
    def relay_map(self) -> dict[int, tuple[int, ...]]:
        """The relay graph as a fresh dict ``agent -> neighbours`` (every agent present)."""
        return {agent_id: self.relay_sources(agent_id) for agent_id in self.agent_ids}


@dataclass(frozen=True)
class Fault:
    """One injected fault (consumed by failover and the test harness).

    :ivar at: mission time the fault starts [s], >= 0.
    :ivar kind: what fails, a :class:`FaultKind`.
    :ivar agent: quadcopter whose uplink is cut (``cut_uplink``), else ``None``.
    :ivar formation: formation whose station stops or restarts (``stop_station``,
        ``restart_station``), else ``None``.
    :ivar from_agent: relaying quadcopter of a cut relay (``cut_relay``), else ``None``.
    :ivar to_agent: receiving quadcopter of a cut relay (``cut_relay``), else ``None``.
    :ivar duration: how long a cut lasts [s]; ``None`` for "until the end of the
        run" and always ``None`` for station and kill faults.
    :ivar target: what a ``kill`` kills (:class:`~qf_core.vocabulary.KillTarget`:
        ``agent``, ``plant``, ``station``, ``recorder``), else ``None``; the quadcopter
        is ``agent``, the station's formation ``formation``.
    :ivar restart_after: a ``kill``'s process is started again this long after the
        kill [s; mission time]; ``None``: it stays dead.
    """

    at: float
    kind: FaultKind
    agent: int | None = None
    formation: int | None = None
    from_agent: int | None = None
    to_agent: int | None = None
    duration: float | None = None
    target: str | None = None
    restart_after: float | None = None

    @property
    def until(self) -> float:
        """Mission time the fault ends [s]; ``inf`` when it lasts to the end.

        For a ``kill``: when its process is restarted, ``inf`` when it stays dead.
        """
        if self.kind == FaultKind.KILL:
            return math.inf if self.restart_after is None else self.at + self.restart_after
        return math.inf if self.duration is None else self.at + self.duration


@dataclass(frozen=True)
class Mission:
    """A validated mission.

    :ivar name: mission name (letters, digits, ``_ . -``; used in bag folder names).
    :ivar min_separation: least distance between any two commanded slots, of any
        formations, at any commanded point [m].
    :ivar min_altitude_separation: least vertical gap between the slot altitude bands
        of two formations whose footprints overlap horizontally [m].
    :ivar footprint_margin: margin added around each formation's slot hull when
        testing horizontal overlap [m].
    :ivar max_speed: bound on the peak VL speed of every leg [m/s].
    :ivar min_sweep_period: least sweep period [s] (closed-loop bandwidth bound).
    :ivar sample_dt: step of the common mission-time grid of the plan checks [s].
    :ivar formations: the formations, in file order; any number, ids unique.
    :ivar faults: injected faults, sorted by ``at`` (stable).
    :ivar geofence: the volume every slot and start position must stay in, or None.
    :ivar disturbance: wind, gusts and odometry noise of the plants, or None (calm air,
        exact odometry: the paper).
    :ivar source: file name or label the mission came from.
    """

    name: str
    min_separation: float
    min_altitude_separation: float
    footprint_margin: float
    max_speed: float
    min_sweep_period: float
    sample_dt: float
    formations: tuple[FormationPlan, ...]
    faults: tuple[Fault, ...] = ()
    source: str = '<mission>'
    geofence: Geofence | None = None
    disturbance: DisturbanceConfig | None = None

    @property
    def duration(self) -> float:
        """Mission time at which the last formation's last leg ends [s]; ``inf`` when a
        formation is interactive."""
        return max(formation.duration for formation in self.formations)

    @property
    def interactive(self) -> bool:
        """True when a formation flies an operator's goals (``plan: interactive``)."""
        return any(formation.interactive for formation in self.formations)

    def planned(self) -> Mission:
        """This mission with its planned formations only (the interactive ones left out):
        what the plan checks sample."""
        return replace(self, formations=tuple(f for f in self.formations if not f.interactive))

    @property
    def formation_ids(self) -> tuple[int, ...]:
        """Formation numbers, in file order."""
        return tuple(formation.id for formation in self.formations)

    def formation(self, formation_id: int) -> FormationPlan:
        """The formation numbered ``formation_id``.

        :raises KeyError: no such formation in the mission.
        """
        for formation in self.formations:
            if formation.id == formation_id:
                return formation
        raise KeyError(f'formation {formation_id} is not in mission {self.name!r} '
                       f'(formations {list(self.formation_ids)})')

    def formation_of(self, agent_id: int) -> FormationPlan:
        """The formation that quadcopter ``agent_id`` belongs to.

        :raises KeyError: no formation has that agent.
        """
        for formation in self.formations:
            if agent_id in formation.agent_ids:
                return formation
        raise KeyError(f'agent {agent_id} is not in mission {self.name!r}')
