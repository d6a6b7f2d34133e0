"""qf_client: the Python scripting API of a qf run.

    from qf_client import Fleet

    with Fleet() as fleet:
        f1 = fleet.formation(1)
        f1.takeoff(30).wait(timeout=120)
        f1.go_to((40, 60, 30), speed=3).wait(timeout=120)
        fleet.sleep(5)                      # on the run's clock: sim time in lockstep
        f1.land().wait(timeout=120)

:class:`Fleet` finds the run's formations and owns the client's node;
:class:`Formation` sends goals and requests to a formation's ground station and returns
handles (:mod:`qf_client.handles`) whose ``wait()`` gives an :class:`Outcome` or raises
(:mod:`qf_client.errors`). ``run_mission.py --script FILE`` runs such a script against
the run it flies and ends with it.
"""

from qf_core.vocabulary import RunClock

from .errors import ClientError, GoalAborted, GoalPreempted, GoalRefused, GoalTimeout, NotFound
from .fleet import Fleet
from .formation import Formation
from .handles import GoalHandle, Handle, RequestHandle, wait_all
from .outcome import Ending, Feedback, Outcome, Point3
from .script import run_script

__all__ = ["ClientError", "Ending", "Feedback", "Fleet", "Formation", "GoalAborted",
           "GoalHandle", "GoalPreempted", "GoalRefused", "GoalTimeout", "Handle",
           "NotFound", "Outcome", "Point3", "RequestHandle", "RunClock", "run_script",
           "wait_all"]
