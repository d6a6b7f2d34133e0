"""One formation of a run, flown through its ground station (``fleet.formation(F)``).

Goals go to the station's actions, ``/formation{F}/ground_station/{takeoff, go_to,
follow_path, land}`` (:func:`qf_core.names.station_action`); a reshape and a hold to
its services ``reconfigure`` and ``hold``. Only one station serves a formation at a time:
after a takeover the peer serves the same names, and for the few seconds between the
two none does, so every call first waits for a server (``server_timeout``).

Units and frames: positions [m; world frame, ENU, z up], heights [m; world z], yaw [rad;
about world z], speeds [m/s], durations [s; mission time]. A speed or duration of 0 is
the station's default.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from std_srvs.srv import Trigger

from qf_core.names import hold_service, reconfigure_service, station_action
from qf_core.vocabulary import SlotShape, StationAction
from qf_interfaces.srv import Reconfigure

from . import conversions
from .handles import GoalHandle, RequestHandle
from .requests import at_least, path, point3, reshape_request
from .spinner import Spinner

RESHAPE_DURATION = 10.0
"""[s; mission time] of a reshape's transition unless given."""


class Formation:
    """Formation ``formation_id`` of the run (made by :meth:`qf_client.Fleet.formation`).

    :param spinner: the client's node.
    :param formation_id: the formation's number.
    :param server_timeout: [s; wall] to wait for the station's server at each call.
    """

    def __init__(self, spinner: Spinner, formation_id: int, server_timeout: float) -> None:
        self._spinner = spinner
        self.id = formation_id
        self._server_timeout = server_timeout

    def __repr__(self) -> str:
        return f"Formation({self.id})"

    def takeoff(self, height: float, duration: float = 0.0) -> GoalHandle:
        """Climb to ``height`` [m; world z] and take the slots.

        :param duration: of the climb [s]; 0: the station's default (``takeoff_duration``).
        :raises ValueError: ``height`` not > 0 or ``duration`` < 0.
        """
        goal = conversions.takeoff_goal(at_least(height, 0.0, "takeoff height", "m",
                                                 inclusive=False),
                                        at_least(duration, 0.0, "takeoff duration", "s"))
        return self._goal(StationAction.TAKEOFF, goal)

    def go_to(self, position: Sequence[float], *, speed: float = 0.0,
              yaw: float = 0.0) -> GoalHandle:
        """A straight leg of the virtual leader to ``position`` [m; world], then a hover.

        :param speed: along the leg [m/s], at most the mission's ``max_speed``; 0: the
            station's default (``goal_speed``).
        :param yaw: of the virtual leader there [rad; about world z].
        :raises ValueError: not a point, or a negative speed.
        """
        goal = conversions.go_to_goal(point3(position, "go_to position"),
                                      float(yaw), at_least(speed, 0.0, "go_to speed", "m/s"))
        return self._goal(StationAction.GO_TO, goal)

    def follow_path(self, waypoints: Sequence[Sequence[float]], *,
                    speed: float = 0.0) -> GoalHandle:
        """Straight legs through ``waypoints`` [m; world] in turn, then a hover at the last.

        :param speed: along the legs [m/s]; 0: the station's default.
        :raises ValueError: no waypoint, one that is not a point, or a negative speed.
        """
        goal = conversions.follow_path_goal(path(waypoints),
                                            at_least(speed, 0.0, "follow_path speed", "m/s"))
        return self._goal(StationAction.FOLLOW_PATH, goal)

    def land(self) -> GoalHandle:
        """Land where the formation is; the goal ends when every member reports landed."""
        return self._goal(StationAction.LAND, conversions.land_goal())

    def reshape(self, shape: SlotShape | str | None = None, *, spacing: float = 0.0,
                offsets: Sequence[Sequence[float]] | None = None,
                duration: float = RESHAPE_DURATION) -> RequestHandle:
        """Fly into a named shape ``spacing`` [m] apart, or into explicit ``offsets``.

        The station checks the transition (separation in the formation and to the other
        formations at every sampled time) and accepts or refuses it; the handle's
        ``wait()`` raises the refusal, or returns ``duration`` after the acceptance (on the
        run's clock). ``cancel()`` holds the formation, which stops the transition.

        :param shape: ``triangle``, ``parallelogram``, ``line``, ``polygon`` or ``grid``.
        :param offsets: one per member in the formation's agent order [m; world], instead
            of a shape.
        :param duration: of the transition [s; mission time], > 0.
        :raises ValueError: both or neither of a shape and offsets, an unknown shape, a
            spacing or duration not > 0.
        """
        checked = reshape_request(shape, spacing, offsets, duration)
        name = reconfigure_service(self.id)
        what = f"formation {self.id} reshape"
        return RequestHandle(self._spinner, what, self._service(Reconfigure, name),
                             conversions.reconfigure_request(checked),
                             conversions.reconfigure_answer, settle_time=checked.duration,
                             on_cancel=lambda: self.hold().wait())

    def hold(self) -> RequestHandle:
        """Hold: the virtual leader stops where it is, and the mission clock with it."""
        return RequestHandle(self._spinner, f"formation {self.id} hold",
                             self._service(Trigger, hold_service(self.id)),
                             conversions.trigger_request(),
                             conversions.trigger_answer)

    def _service(self, kind: Any, name: str) -> Any:
        client = self._spinner.service_client(kind, name)
        self._spinner.wait_for_server(client.service_is_ready, name, self._server_timeout)
        return client

    def _goal(self, action: StationAction, goal: Any) -> GoalHandle:
        name = station_action(self.id, action)
        client = self._spinner.action_client(conversions.ACTION_TYPES[action], name)
        self._spinner.wait_for_server(client.server_is_ready, name, self._server_timeout)
        return GoalHandle(self._spinner, f"formation {self.id} {action}", client, goal)
