"""``/qf_monitor/start_quad`` (``qf_interfaces/srv/Membership``): a quadcopter taken in live.

``tools/qf_fleet.py add-quad`` (:mod:`qf_bringup.fleet`) asks the run to start the
plant and agent of a new quadcopter of a formation; the run starts them
(:meth:`~qf_bringup.run.Run.start_quad`) and its monitor listens to the new
agent's status from then on. The answer says whether it was started, or why not;
the run prints the same line.
"""

from __future__ import annotations

from collections.abc import Callable

from qf_interfaces.srv import Membership

from .monitor import START_QUAD_SERVICE, MissionMonitor


class StartQuadService:
    """Serves :data:`~qf_bringup.monitor.START_QUAD_SERVICE` on the run's monitor.

    :param monitor: the run's monitor: the service's node, and the listener of the
        started quadcopter's status; its :attr:`~.monitor.MissionMonitor.events`
        get the line of each request.
    :param start: starts the quadcopter's nodes and returns '' or why not.
    """

    def __init__(self, monitor: MissionMonitor,
                 start: Callable[[Membership.Request], str]) -> None:
        self.monitor, self.start = monitor, start
        monitor.create_service(Membership, START_QUAD_SERVICE, self._on_request)

    def _on_request(self, request: Membership.Request,
                    response: Membership.Response) -> Membership.Response:
        problem = (self.start(request) if request.action == "start"
                   else f"action: expected start, found {request.action!r}")
        response.accepted = not problem
        response.reason = problem or (f"quad{request.agent} of formation "
                                      f"{request.formation} started")
        if not problem:
            self.monitor.watch_agent(request.formation, request.agent)
        self.monitor.events.append(f"run_mission: start quad{request.agent}: {response.reason}")
        return response
