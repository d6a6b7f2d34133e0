"""The only place of qf_ground_station that knows message fields: topics, services,
actions and the parameters' answer."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, TypeVar

from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, PoseStamped, Vector3
from rcl_interfaces.msg import SetParametersResult
from std_msgs.msg import ColorRGBA
from std_srvs.srv import Trigger
from unique_identifier_msgs.msg import UUID
from visualization_msgs.msg import Marker, MarkerArray

from qf_core.frames import quaternion_from_euler
from qf_core.names import WORLD_FRAME
from qf_core.signing import Claim, Signed, signed
from qf_core.stamps import seconds
from qf_core.vocabulary import StationAction
from qf_interfaces.msg import AgentStatus, GroundStationStatus, VirtualLeaderCommand
from qf_interfaces.srv import Membership, Reconfigure
from qf_mission import FormationPlan
from qf_mission.reshape import TransitionCheck
from qf_ros.interface_types import ACTION_TYPES as ACTION_TYPES

from .commander import VirtualLeaderCommandPlan
from .coordination import StationReport
from .formation_changes import MembershipRequest, ReshapeRequest
from .goal_runner import GoalOutcome, GoalProgress, GoalRequest
from .standby import PeerStatus

ChangeResponse = TypeVar("ChangeResponse", Reconfigure.Response, Membership.Response)

def command_message(plan: VirtualLeaderCommandPlan, formation: int, station: str, seq: int,
                    stamp: Time, session: int = 0) -> VirtualLeaderCommand:
    """The uplink command of a plan: the virtual leader [m; world], its yaw [rad], its
    velocity [m/s; world] and acceleration [m/s²; world] (the agents' feed-forward).

    It is unsigned: :func:`qf_core.signing.sign_message` signs it.
    """
    msg = VirtualLeaderCommand()
    msg.session = session
    msg.header.stamp = stamp
    msg.header.frame_id = WORLD_FRAME
    msg.formation = formation
    msg.station = station
    msg.seq = seq
    msg.phase = plan.phase
    msg.mission_time = float(plan.mission_time)
    msg.position = _point(plan.position)
    msg.yaw = float(plan.yaw)
    msg.shape = plan.shape
    msg.members = [int(m) for m in plan.members]
    msg.offsets = [] if plan.offsets is None else [_point(o) for o in plan.offsets]
    msg.velocity = _vector(plan.velocity)
    msg.acceleration = _vector(plan.acceleration)
    return msg


def virtual_leader_pose(plan: VirtualLeaderCommandPlan, stamp: Time) -> PoseStamped:
    """The virtual leader as a pose [m; world], yaw about world z."""
    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = WORLD_FRAME
    msg.pose.position = _point(plan.position)
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = quaternion_from_euler(plan.yaw, 0.0, 0.0)
    return msg


def status_message(report: StationReport, stamp: Time, session: int = 0, seq: int = 0,
                   refused: int = 0) -> GroundStationStatus:
    """The heartbeat message of a report, unsigned (see :func:`command_message`).

    :param session: the station's session id; :param seq: the heartbeat's number in it;
    :param refused: peer heartbeats refused so far.
    """
    msg = GroundStationStatus()
    msg.session, msg.seq, msg.refused_heartbeats = session, seq, refused
    msg.header.stamp = stamp
    msg.header.frame_id = WORLD_FRAME
    msg.station, msg.formation = report.station, report.formation
    msg.covering = list(report.covering)
    msg.covering_mission_time = list(report.covering_mission_time)
    msg.covering_altitude = list(report.covering_altitude)
    msg.covering_position = [_point(p) for p in report.covering_position]
    msg.phase = str(report.phase)
    msg.mission_time = report.mission_time
    msg.commanded_altitude = report.commanded_altitude
    msg.altitude_hold = report.altitude_hold
    msg.note = report.note
    msg.agents_lost = list(report.agents_lost)
    msg.shape = report.shape
    msg.members = [int(m) for m in report.members]
    msg.offsets = [_point(o) for o in report.offsets]
    return msg


def station_report(msg: GroundStationStatus) -> StationReport:
    """The report a heartbeat carries (the peer's, for the start gate and separation)."""
    return StationReport(
        station=msg.station, formation=int(msg.formation),
        covering=tuple(int(f) for f in msg.covering),
        covering_mission_time=tuple(float(t) for t in msg.covering_mission_time),
        covering_altitude=tuple(float(a) for a in msg.covering_altitude),
        phase=msg.phase, mission_time=float(msg.mission_time),
        commanded_altitude=float(msg.commanded_altitude),
        altitude_hold=bool(msg.altitude_hold), note=msg.note,
        agents_lost=tuple(int(a) for a in msg.agents_lost), shape=msg.shape,
        members=tuple(int(m) for m in msg.members),
        offsets=tuple((float(p.x), float(p.y), float(p.z)) for p in msg.offsets),
        covering_position=tuple(triple(p) for p in msg.covering_position))


def signed_heartbeat(msg: GroundStationStatus) -> Signed:
    """What the signature gate checks of a heartbeat: every field, and its claim."""
    return signed(msg, Claim(station=msg.station, session=int(msg.session), seq=int(msg.seq),
                             stamp=seconds(msg.header.stamp)))


def peer_status(msg: GroundStationStatus) -> PeerStatus:
    """The standby arbiter's view of a heartbeat.

    :raises ValueError: when the arrays do not match or values are not finite.
    """
    if len(msg.members) != len(msg.offsets):
        raise ValueError(f"members and offsets differ in length: {len(msg.members)} members, "
                         f"{len(msg.offsets)} offsets")
    if msg.covering_position and len(msg.covering_position) != len(msg.covering):
        raise ValueError(f"covering_position: expected {len(msg.covering)} positions (one per "
                         f"covered formation) or none, found {len(msg.covering_position)}")
    if not all(math.isfinite(v) for p in msg.covering_position for v in triple(p)):
        raise ValueError("covering_position: expected finite positions, found NaN or inf")
    return PeerStatus(
        station=msg.station,
        formation=int(msg.formation),
        covering=tuple(int(f) for f in msg.covering),
        mission_time=float(msg.mission_time),
        covering_mission_time=tuple(float(t) for t in msg.covering_mission_time),
        commanded_altitude=float(msg.commanded_altitude),
        covering_altitude=tuple(float(a) for a in msg.covering_altitude),
        stamp=seconds(msg.header.stamp),
    )


def reshape_request(msg: Reconfigure.Request) -> ReshapeRequest:
    """The core's view of a ``Reconfigure`` request."""
    return ReshapeRequest(shape=msg.shape, offsets=tuple(triple(p) for p in msg.offsets),
                          spacing=float(msg.spacing), duration=float(msg.duration))


def membership_request(msg: Membership.Request) -> MembershipRequest:
    """The core's view of a ``Membership`` request."""
    return MembershipRequest(agent=int(msg.agent), action=msg.action, offset=triple(msg.offset),
                             start=triple(msg.start))


def change_answer(response: ChangeResponse, check: TransitionCheck) -> ChangeResponse:
    """``response`` of a ``Reconfigure`` or ``Membership`` request: ``accepted`` and
    ``reason`` of the core's check."""
    response.accepted, response.reason = check.accepted, check.reason
    return response


def trigger_answer(response: Trigger.Response, check: TransitionCheck) -> Trigger.Response:
    """``response`` of a ``std_srvs/Trigger`` command: ``success`` whether it was taken,
    ``message`` what it did or why not."""
    response.success, response.message = check.accepted, check.reason
    return response


def agent_heard(msg: AgentStatus) -> tuple[int, int, tuple[float, float, float], str]:
    """(quadcopter, formation, position [m; world], mode) of an own agent's status; the
    position is NaN before its odometry, the mode an :class:`~qf_core.vocabulary.AgentMode`."""
    return int(msg.agent), int(msg.formation), triple(msg.position), msg.mode


def parameters_answer(refusal: str | None = None) -> SetParametersResult:
    """The answer to a change of parameters: taken (None), or refused for ``refusal``."""
    if refusal is None:
        return SetParametersResult(successful=True)
    return SetParametersResult(successful=False, reason=refusal)


def goal_request(action: StationAction, goal: Any) -> GoalRequest:
    """The core's view of an action's goal message (its type: :data:`ACTION_TYPES`)."""
    if action == StationAction.TAKEOFF:
        return GoalRequest(action, height=float(goal.height), duration=float(goal.duration))
    if action == StationAction.GO_TO:
        return GoalRequest(action, waypoints=(triple(goal.position),), yaw=float(goal.yaw),
                           speed=float(goal.speed))
    if action == StationAction.FOLLOW_PATH:
        return GoalRequest(action, waypoints=tuple(triple(p) for p in goal.waypoints),
                           speed=float(goal.speed))
    return GoalRequest(action)


def goal_key(goal_id: UUID) -> bytes:
    """A goal's key: the 16 bytes of its ``unique_identifier_msgs/UUID``."""
    return bytes(goal_id.uuid)


def goal_feedback(action: StationAction, progress: GoalProgress) -> Any:
    """The feedback of a running goal of ``action``: the leader [m; world], the distance
    left [m], the formation's RMS error [m] and the mission time [s]."""
    feedback = ACTION_TYPES[action].Feedback()
    feedback.leader_position = point(progress.leader_position)
    feedback.distance_left = progress.distance_left
    feedback.formation_rms_error = progress.formation_rms_error
    feedback.mission_time = progress.mission_time
    return feedback


def goal_result(action: StationAction, outcome: GoalOutcome, progress: GoalProgress) -> Any:
    """The result of a goal of ``action`` that ended ``outcome``: ``success`` (succeeded),
    its message and where the leader is [m; world]."""
    result = ACTION_TYPES[action].Result()
    result.success = outcome == GoalOutcome.SUCCEEDED
    result.message = progress.message
    result.position = point(progress.leader_position)
    return result


def triple(p: Point) -> tuple[float, float, float]:
    """(x, y, z) of a Point [m]."""
    return float(p.x), float(p.y), float(p.z)


FORMATION_COLOURS = {1: (0.12, 0.47, 0.71), 2: (1.0, 0.5, 0.05)}  # matplotlib C0, C1
MARKER_LIFETIME = Duration(sec=2)  # markers of a dead station fade out


def formation_markers(formation: FormationPlan, plan: VirtualLeaderCommandPlan,
                      positions: Mapping[int, Sequence[float]], stamp: Time) -> MarkerArray:
    """Slots, virtual leader, quadcopters and relay links for RViz / Foxglove.

    :param formation: the formation's plan (its agents' offsets and relay graph).
    :param plan: the virtual leader commanded last.
    :param positions: agent -> last reported position [m; world]; agents of other
        formations are left out.
    """
    r, g, b = FORMATION_COLOURS.get(formation.id, (0.5, 0.5, 0.5))
    ns = f"formation{formation.id}"
    offsets = ([a.offset for a in formation.agents] if plan.offsets is None
               else [tuple(o) for o in plan.offsets])
    members = plan.members or formation.agent_ids
    positions = {a: p for a, p in positions.items() if a in members}
    links = [(src, dst) for dst, sources in formation.relay_graph for src in sources]

    def marker(marker_id: int, kind: int, scale: float, alpha: float) -> Marker:
        m = Marker()
        m.header.stamp = stamp
        m.header.frame_id = WORLD_FRAME
        m.ns, m.id, m.type, m.action = ns, marker_id, kind, Marker.ADD
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = scale
        m.color = ColorRGBA(r=r, g=g, b=b, a=alpha)
        m.lifetime = MARKER_LIFETIME
        return m

    vl = [float(v) for v in plan.position]
    leader = marker(0, Marker.CUBE, 2.0, 1.0)
    leader.pose.position = _point(vl)
    slots = marker(1, Marker.SPHERE_LIST, 1.5, 0.35)
    slots.points = [_point([vl[0] + o[0], vl[1] + o[1], vl[2] + o[2]]) for o in offsets]
    quads = marker(2, Marker.SPHERE_LIST, 1.0, 1.0)
    quads.points = [_point(p) for p in positions.values()]
    edges = marker(3, Marker.LINE_LIST, 0.15, 0.6)
    for a, c in links:
        if a in positions and c in positions:
            edges.points += [_point(positions[a]), _point(positions[c])]
    label = marker(4, Marker.TEXT_VIEW_FACING, 2.0, 1.0)
    label.pose.position = _point([vl[0], vl[1], vl[2] + 3.0])
    label.text = f"{ns} {plan.phase}"
    return MarkerArray(markers=[leader, slots, quads, edges, label])


def point(values: Sequence[float] | Any) -> Point:
    """A ``geometry_msgs/Point`` of three numbers [m]."""
    return Point(x=float(values[0]), y=float(values[1]), z=float(values[2]))


_point = point


def _vector(values: Sequence[float] | Any) -> Vector3:
    return Vector3(x=float(values[0]), y=float(values[1]), z=float(values[2]))
