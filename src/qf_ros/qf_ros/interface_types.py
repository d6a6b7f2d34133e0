"""qf's ROS interface type of each word of the vocabulary that names an interface.

One table for the station that serves the actions and the clients that call
them, so the two cannot name different types for one action.
"""

from __future__ import annotations

from typing import Any, Final

from qf_core.vocabulary import StationAction
from qf_interfaces.action import FollowPath, GoTo, Land, Takeoff

ACTION_TYPES: Final[dict[StationAction, Any]] = {
    StationAction.TAKEOFF: Takeoff, StationAction.GO_TO: GoTo,
    StationAction.FOLLOW_PATH: FollowPath, StationAction.LAND: Land,
}
"""The ``qf_interfaces/action`` type of each action of a station."""
