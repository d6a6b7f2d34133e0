"""The mission planner: mission files, the virtual-leader trajectory and separation.

Import the public API from here::

    from qf_mission import load_mission, Mission, MissionError

The modules are layered, each importing only the ones above it:

``model``
    frozen dataclasses of a validated mission (:class:`Mission`,
    :class:`FormationPlan`, :class:`AgentSpec`, :class:`Leg`, :class:`Fault`)
    and :class:`MissionError`;
``virtual_leader``
    the VL position of a formation as a function of mission time;
``separation``
    footprints, slot and altitude separation on the plan, and the run-time
    altitude guard :func:`safe_altitude`;
``fleet``
    generated missions of F formations of N quadcopters, as the mapping
    :func:`parse_mission` accepts (:func:`fleet_mission`), and their slot shapes;
``reshape``
    the slot table of a formation in flight (:class:`~.reshape.SlotTable`), named
    shapes and the checks of a reshape or a join (:func:`~.reshape.check_transition`);
``checks``
    the checks of a built mission as a whole (:func:`check_plan`);
``mission_file``
    YAML and decoded mappings to the model, field by field
    (:func:`load_mission`, :func:`parse_mission`), reshape legs included.

No module of the package imports rclpy.
"""

from qf_mission.checks import check_plan
from qf_mission.fleet import (
    FleetError,
    default_name,
    fleet_mission,
    relay_neighbours,
    relay_range,
    slot_offsets,
)
from qf_mission.mission_file import (
    MISSION_NAME_PATTERN,
    load_mission,
    parse_live_fault,
    parse_mission,
)
from qf_mission.model import (
    AgentSpec,
    Fault,
    FaultKind,
    FormationPlan,
    Leg,
    Mission,
    MissionError,
    Vector3,
)
from qf_mission.separation import (
    AltitudeConflict,
    AltitudeDecision,
    Footprint,
    SlotDistance,
    check_altitude_separation,
    footprint,
    footprints_overlap,
    formation_footprint,
    min_slot_distance,
    plan_times,
    safe_altitude,
)
from qf_mission.virtual_leader import (
    VirtualLeaderSample,
    VirtualLeaderTrajectory,
)

__all__ = [
    'MISSION_NAME_PATTERN',
    'AgentSpec',
    'AltitudeConflict',
    'AltitudeDecision',
    'Fault',
    'FaultKind',
    'FleetError',
    'parse_live_fault',
    'Footprint',
    'FormationPlan',
    'Leg',
    'Mission',
    'MissionError',
    'SlotDistance',
    'Vector3',
    'VirtualLeaderSample',
    'VirtualLeaderTrajectory',
    'check_altitude_separation',
    'check_plan',
    'default_name',
    'fleet_mission',
    'footprint',
    'footprints_overlap',
    'formation_footprint',
    'load_mission',
    'min_slot_distance',
    'parse_mission',
    'plan_times',
    'relay_neighbours',
    'relay_range',
    'safe_altitude',
    'slot_offsets',
]
