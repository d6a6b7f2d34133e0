"""The words qf's messages and logs use for schemes, phases, modes and sources.

One place for them, so that the planner, the nodes, the monitor and the analysis
agree. Every member is a :class:`enum.StrEnum`: it compares equal to, and is
written into messages as, the plain string the interfaces document
(``docs/interfaces.md``), so recorded bags and ``ros2 topic echo`` keep showing
``servo``, ``track``, ``relay:quad4``.

This module does not import rclpy.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Final


class Scheme(StrEnum):
    """Control scheme of a formation (paper, Section 3)."""

    SERVO = "servo"
    """LQR PI servomechanism: the reference model is a pass-through, y_r = r."""
    MODEL_FOLLOWING = "model_following"
    """LQR PI explicit model following with an on-board reference model."""


class FormationShape(StrEnum):
    """Regular geometry of a generated formation (``tools/make_mission.py --shape``)."""

    POLYGON = "polygon"
    """The slots on a circle, neighbours one spacing apart (three slots: a triangle)."""
    GRID = "grid"
    """Rows and columns one spacing apart, as square as the number of slots allows."""
    LINE = "line"
    """One row one spacing apart, across the direction of flight (line abreast)."""


class FleetPlan(StrEnum):
    """The plan of a generated fleet mission (``make_mission.py --plan``)."""

    FULL = "full"
    """Join, climb, sweep, descend, hover: about 90 s."""
    SHORT = "short"
    """Join, climb, hover: 27 s, for tests and benchmarks of large fleets."""


class SlotShape(StrEnum):
    """Shape in force of a formation's slots (``VirtualLeaderCommand.shape``, reconfigure)."""

    TRIANGLE = "triangle"
    """Three slots, an equilateral triangle pointing east."""
    PARALLELOGRAM = "parallelogram"
    """Four slots, a parallelogram of 60° with sides of one spacing."""
    LINE = "line"
    """As :attr:`FormationShape.LINE`."""
    POLYGON = "polygon"
    """As :attr:`FormationShape.POLYGON`."""
    GRID = "grid"
    """As :attr:`FormationShape.GRID`."""
    CUSTOM = "custom"
    """Explicit offsets (a reconfigure without a shape, a joined or released member)."""
    MISSION = "mission"
    """The offsets of the mission file."""


class Phase(StrEnum):
    """Phase of a mission, as a ground station commands it (``VirtualLeaderCommand.phase``)."""

    JOIN = "join"
    """The virtual leader holds its start; the quadcopters fly to their slots."""
    TRACK = "track"
    """The virtual leader moves on a straight line at constant speed."""
    SWEEP = "sweep"
    """A straight line with a sinusoidal lateral excursion."""
    HOVER = "hover"
    """The virtual leader holds its position."""
    RESHAPE = "reshape"
    """The virtual leader holds its position while the slots fly into a new shape."""
    DONE = "done"
    """The plan is over; the virtual leader holds its last position."""
    HOLD = "hold"
    """An operator's hold (service ``hold``): the virtual leader stops where it is and
    the mission clock stops with it; the slots stay."""
    LAND = "land"
    """An operator's land (``/qf/land_all``): the virtual leader stops where it is and
    every agent lands from where it is (:mod:`qf_agent.guidance`)."""


FLIGHT_PHASES: Final[tuple[Phase, ...]] = (Phase.JOIN, Phase.TRACK, Phase.SWEEP, Phase.HOVER,
                                           Phase.RESHAPE)
"""The phases a mission file may name as legs."""

HOLD_PHASES: Final[tuple[Phase, ...]] = (Phase.JOIN, Phase.HOVER, Phase.RESHAPE)
"""The legs in which the virtual leader holds its position."""


class StationAction(StrEnum):
    """The actions of a ground station (``/formation{F}/ground_station/<name>``)."""

    TAKEOFF = "takeoff"
    """``qf_interfaces/action/Takeoff``: climb to a height and take the slots."""
    GO_TO = "go_to"
    """``qf_interfaces/action/GoTo``: a straight leg to a point, then hover there."""
    FOLLOW_PATH = "follow_path"
    """``qf_interfaces/action/FollowPath``: straight legs through waypoints."""
    LAND = "land"
    """``qf_interfaces/action/Land``: every quadcopter lands where it is."""


class StationPhase(StrEnum):
    """Phases a ground station reports before or instead of commanding."""

    WAITING = "waiting"
    """Waiting for its agents (and the peer station) before the mission starts."""
    READY = "ready"
    """Everything heard; the mission starts on the next command period."""
    STANDBY = "standby"
    """Alive but not commanding its own formation (the peer covers it)."""


class AgentMode(StrEnum):
    """What an agent does with its command source (``AgentStatus.mode``)."""

    WAITING = "waiting"
    """No command heard yet: on the ground, motors idle."""
    TRACKING = "tracking"
    """Tracking its slot: virtual leader + formation offset."""
    HOLDING = "holding"
    """No fresh source: holding the last commanded slot."""
    LANDING = "landing"
    """No source for ``land_timeout``: descending."""
    LANDED = "landed"
    """On the ground after a landing."""
    OVERRUN = "overrun"
    """The control rate it achieves is below the rate its design is stable at
    (``AgentStatus.min_stable_rate``): holding position, then landing."""


class FenceShape(StrEnum):
    """Horizontal shape of a geofence (mission ``geofence``, parameter ``geofence_shape``)."""

    NONE = "none"
    """No geofence."""
    BOX = "box"
    """Axis-aligned box: ``[x_min, x_max, y_min, y_max]`` [m; world]."""
    CYLINDER = "cylinder"
    """Vertical cylinder: ``[x_centre, y_centre, radius]`` [m; world]."""


class PlantControl(StrEnum):
    """Whose control a plant applies (its failsafe, ``qf_plant_sim.failsafe``)."""

    AGENT = "agent"
    """The agent's: valid control arrives."""
    HOLD = "hold"
    """The failsafe's: no valid control; hold the height and brake horizontally."""
    LAND = "land"
    """The failsafe's: held too long, or out of the geofence; brake, descend, motors off."""


class KillTarget(StrEnum):
    """What a ``kill`` fault kills (mission ``faults``, ``tools/qf_fault.py kill``)."""

    AGENT = "agent"
    """The agent node of one quadcopter (and every node of its process, when composed)."""
    PLANT = "plant"
    """The plant node of one quadcopter (and every node of its process, when composed)."""
    STATION = "station"
    """The ground station of one formation."""
    RECORDER = "recorder"
    """The recorder; restarted, it records the next split of the same bag."""


class CommandSource(StrEnum):
    """Where an agent's command comes from (``AgentStatus.command_source``).

    A relay is named ``relay:quadN``; :func:`relay_source` and :func:`relayer_of`
    convert between the name and N.
    """

    GROUND_STATION = "ground_station"
    """The agent's own uplink from a ground station."""
    NONE = "none"
    """No fresh source."""


class Refusal(StrEnum):
    """Why a signed message was refused (``AgentStatus.refused_*``, docs/security.md)."""

    UNSIGNED = "unsigned"
    """It carries no signature (all zero)."""
    BAD_SIGNATURE = "bad_signature"
    """Its signature does not verify with the receiver's key."""
    REPLAYED = "replayed"
    """Already seen, older than the newest of its session, or of a session left."""
    OUT_OF_WINDOW = "out_of_window"
    """Stamped further than the signature window from the receiver's clock."""


RELAY_PREFIX: Final = "relay:quad"


def relay_source(agent: int) -> str:
    """Source name of the relay of quadcopter ``agent`` (global number): ``relay:quadN``."""
    return f"{RELAY_PREFIX}{int(agent)}"


def relayer_of(source: str) -> int | None:
    """Number of the relaying quadcopter of a ``relay:quadN`` source, else None."""
    if source.startswith(RELAY_PREFIX):
        suffix = source[len(RELAY_PREFIX):]
        if suffix.isdigit():
            return int(suffix)
    return None


class RunClock(StrEnum):
    """``run_mission.py --clock``."""

    AUTO = "auto"
    """Measure the machine at start: wall where it holds the rates, else lockstep."""
    WALL = "wall"
    """Real time (what a field deployment runs)."""
    LOCKSTEP = "lockstep"
    """Sim time over ``/clock``, stepped by ``run_mission.py``."""
