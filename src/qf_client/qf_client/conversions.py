"""Messages to and from the client's types: the only module of qf_client that knows fields.

Goals of ``qf_interfaces/action`` (``Takeoff``, ``GoTo``, ``FollowPath``, ``Land``), their
feedback and results, the ``Reconfigure`` and ``Trigger`` answers, and the heartbeat
(``GroundStationStatus``). Units and frames are the interfaces' (``.action``, ``.srv``,
``.msg`` comments): metres in the world frame (ENU, z up), seconds, radians.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from action_msgs.msg import GoalStatus
from action_msgs.srv import CancelGoal
from geometry_msgs.msg import Point
from std_srvs.srv import Trigger

from qf_interfaces.action import FollowPath, GoTo, Land, Takeoff
from qf_interfaces.msg import GroundStationStatus
from qf_interfaces.srv import Reconfigure
from qf_ros.interface_types import ACTION_TYPES as ACTION_TYPES

from .graph import Heartbeat
from .outcome import Ending, Feedback, Outcome, Point3, aborted_ending
from .requests import ReshapeRequest


def to_point(p: Point3) -> Point:
    return Point(x=p[0], y=p[1], z=p[2])


def from_point(msg: Point) -> Point3:
    return (float(msg.x), float(msg.y), float(msg.z))


def takeoff_goal(height: float, duration: float) -> Takeoff.Goal:
    """Climb to ``height`` [m; world z] in ``duration`` [s] (0: the station's default)."""
    return Takeoff.Goal(height=height, duration=duration)


def go_to_goal(position: Point3, yaw: float, speed: float) -> GoTo.Goal:
    """To ``position`` [m; world], ``yaw`` [rad] there, at ``speed`` [m/s] (0: default)."""
    return GoTo.Goal(position=to_point(position), yaw=yaw, speed=speed)


def follow_path_goal(waypoints: Sequence[Point3], speed: float) -> FollowPath.Goal:
    """Through ``waypoints`` [m; world] at ``speed`` [m/s] (0: the station's default)."""
    return FollowPath.Goal(waypoints=[to_point(p) for p in waypoints], speed=speed)


def land_goal() -> Land.Goal:
    return Land.Goal()


def feedback(msg: Any) -> Feedback:
    """The feedback of any of the four actions (they share its fields)."""
    return Feedback(leader_position=from_point(msg.leader_position),
                    distance_left=float(msg.distance_left),
                    formation_rms_error=float(msg.formation_rms_error),
                    mission_time=float(msg.mission_time))


def outcome(status: int, result: Any) -> Outcome:
    """A finished goal: its ``action_msgs/GoalStatus`` code and the action's result.

    Succeeded with ``success`` false, or any status but succeeded and canceled, is an
    abort, named by its message (:func:`~qf_client.outcome.aborted_ending`).
    """
    message = str(result.message)
    if status == GoalStatus.STATUS_SUCCEEDED and result.success:
        ending = Ending.SUCCEEDED
    elif status == GoalStatus.STATUS_CANCELED:
        ending = Ending.CANCELED
    else:
        ending = aborted_ending(message)
    return Outcome(ending, message, from_point(result.position))


def cancel_refused(response: CancelGoal.Response) -> bool:
    """True when the server refused a cancel (not when the goal had ended meanwhile)."""
    return int(response.return_code) == CancelGoal.Response.ERROR_REJECTED


def rejected() -> Outcome:
    """A goal the action server did not accept (the stations accept and abort instead)."""
    return Outcome(Ending.REFUSED, "refused: rejected by the action server")


def reconfigure_request(request: ReshapeRequest) -> Reconfigure.Request:
    return Reconfigure.Request(shape=str(request.shape or ""), spacing=request.spacing,
                               offsets=[to_point(p) for p in request.offsets],
                               duration=request.duration)


def reconfigure_answer(response: Reconfigure.Response) -> tuple[bool, str]:
    """(accepted, reason) of a ``Reconfigure`` answer."""
    return bool(response.accepted), str(response.reason)


def trigger_request() -> Trigger.Request:
    return Trigger.Request()


def trigger_answer(response: Trigger.Response) -> tuple[bool, str]:
    """(done, what it did or why not) of a ``std_srvs/Trigger`` answer."""
    return bool(response.success), str(response.message)


def heartbeat(msg: GroundStationStatus) -> Heartbeat:
    return Heartbeat(formation=int(msg.formation), phase=str(msg.phase),
                     covering=tuple(int(f) for f in msg.covering))
