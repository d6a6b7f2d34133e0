"""The only place of qf_ground_station that knows message fields."""

from __future__ import annotations

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped

from qf_common.frames import quaternion_from_euler
from qf_common.names import WORLD_FRAME
from qf_interfaces.msg import GroundStationStatus, VirtualLeaderCommand

from .commander import VirtualLeaderCommandPlan
from .standby import PeerStatus


def seconds(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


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
