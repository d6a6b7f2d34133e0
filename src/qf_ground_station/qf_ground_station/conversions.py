"""The only place of qf_ground_station that knows message fields."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, PoseStamped
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from qf_common.frames import quaternion_from_euler
from qf_common.names import WORLD_FRAME
from qf_common.stamps import seconds
from qf_interfaces.msg import GroundStationStatus, VirtualLeaderCommand

from .commander import VirtualLeaderCommandPlan
from .standby import PeerStatus


def command_message(plan: VirtualLeaderCommandPlan, formation: int, station: str, seq: int,
                    stamp: Time) -> VirtualLeaderCommand:
    msg = VirtualLeaderCommand()
    msg.header.stamp = stamp
    msg.header.frame_id = WORLD_FRAME
    msg.formation = formation
    msg.station = station
    msg.seq = seq
    msg.phase = plan.phase
    msg.mission_time = float(plan.mission_time)
    msg.position.x, msg.position.y, msg.position.z = (float(v) for v in plan.position)
    msg.yaw = float(plan.yaw)
    return msg


def virtual_leader_pose(plan: VirtualLeaderCommandPlan, stamp: Time) -> PoseStamped:
    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = WORLD_FRAME
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in plan.position)
    q = quaternion_from_euler(plan.yaw, 0.0, 0.0)
    msg.pose.orientation.x, msg.pose.orientation.y, msg.pose.orientation.z, msg.pose.orientation.w = q
    return msg


def peer_status(msg: GroundStationStatus) -> PeerStatus:
    """The standby arbiter's view of a heartbeat.

    :raises ValueError: when the arrays do not match or values are not finite.
    """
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


FORMATION_COLOURS = {1: (0.12, 0.47, 0.71), 2: (1.0, 0.5, 0.05)}  # matplotlib C0, C1
MARKER_LIFETIME = Duration(sec=2)  # markers of a dead station fade out


def formation_markers(formation: int, plan: VirtualLeaderCommandPlan,
                      offsets: Mapping[int, Sequence[float]],
                      positions: Mapping[int, Sequence[float]],
                      links: Sequence[tuple[int, int]], stamp: Time) -> MarkerArray:
    """Slots, virtual leader, quadcopters and relay links for RViz / Foxglove.

    :param offsets: agent -> formation offset [m; world].
    :param positions: agent -> last reported position [m; world].
    :param links: relay edges (from, to) of the formation.
    """
    r, g, b = FORMATION_COLOURS.get(formation, (0.5, 0.5, 0.5))
    ns = f"formation{formation}"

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
    leader.pose.position = Point(x=vl[0], y=vl[1], z=vl[2])
    slots = marker(1, Marker.SPHERE_LIST, 1.5, 0.35)
    slots.points = [Point(x=vl[0] + o[0], y=vl[1] + o[1], z=vl[2] + o[2]) for o in offsets.values()]
    quads = marker(2, Marker.SPHERE_LIST, 1.0, 1.0)
    quads.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in positions.values()]
    edges = marker(3, Marker.LINE_LIST, 0.15, 0.6)
    for a, c in links:
        if a in positions and c in positions:
            edges.points += [Point(x=float(positions[a][0]), y=float(positions[a][1]), z=float(positions[a][2])),
                             Point(x=float(positions[c][0]), y=float(positions[c][1]), z=float(positions[c][2]))]
    label = marker(4, Marker.TEXT_VIEW_FACING, 2.0, 1.0)
    label.pose.position = Point(x=vl[0], y=vl[1], z=vl[2] + 3.0)
    label.text = f"{ns} {plan.phase}"
    return MarkerArray(markers=[leader, slots, quads, edges, label])
