"""The run a script flies: its formations, land-all and the run's clock (``Fleet``).

A :class:`Fleet` is one rclpy node on the run's domain (``ROS_DOMAIN_ID``; discovery as
``ROS_AUTOMATIC_DISCOVERY_RANGE`` says, ``LOCALHOST`` for a qf run), spun in a thread of
its own, so that a script reads top to bottom::

    with Fleet() as fleet:
        fleet.formation(1).takeoff(30).wait()
        fleet.sleep(5)
        fleet.formation(1).land().wait()

The clock.  :meth:`Fleet.sleep` and every ``wait(timeout)`` count on the run's clock:
sim time in a lockstep run, else the wall clock (as Crazyswarm2's ``timeHelper``). The
run says which in ``QF_CLOCK`` (``run_mission.py --script`` sets it); without it the
fleet takes sim time when ``/clock`` has a publisher (:mod:`qf_client.run_clock`).
Discovery and the stations' answers are waited for on the wall clock.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Collection
from types import TracebackType

from std_srvs.srv import Trigger

from qf_core.names import LAND_ALL_SERVICE, station_status_topic
from qf_core.vocabulary import RunClock
from qf_interfaces.msg import GroundStationStatus
from qf_ros.qos import STATUS_QOS

from . import conversions
from .errors import NotFound
from .formation import Formation
from .graph import Heartbeat, formations_seen, missing_line, ready, status_formation
from .handles import RequestHandle
from .outcome import Outcome
from .run_clock import CLOCK_TOPIC, clock_from_env, uses_sim_time
from .spinner import SERVER_POLL, Spinner

DISCOVERY_TIMEOUT = 30.0
"""[s; wall] to find the formations (discovery is slow on a loaded host)."""
SERVER_TIMEOUT = 15.0
"""[s; wall] to wait for a station's server at each call (a takeover leaves a formation
without one for a few seconds)."""
CLOCK_LOOK = 1.0
"""[s; wall] to look for a ``/clock`` publisher once the formations are found, when
``QF_CLOCK`` does not say the clock."""


class Fleet:
    """The formations of a running mission, and its clock.

    :param formations: the formations to wait for; None: the first found (the others
        are waited for by :meth:`formation`).
    :param timeout: [s; wall] to find them (and, in sim time, the first ``/clock``).
    :param clock: the run's clock; None: ``QF_CLOCK``, else ``/clock`` looked for.
    :param domain_id: the ROS domain; None: ``ROS_DOMAIN_ID``.
    :param server_timeout: [s; wall] to wait for a station's server at each call.
    :raises NotFound: no formation (or not all of ``formations``) within ``timeout``.
    :raises ValueError: ``QF_CLOCK`` is neither ``wall`` nor ``lockstep``.
    """

    def __init__(self, formations: Collection[int] | None = None, *,
                 timeout: float = DISCOVERY_TIMEOUT, clock: RunClock | None = None,
                 domain_id: int | None = None, server_timeout: float = SERVER_TIMEOUT) -> None:
        chosen = clock if clock is not None else clock_from_env(os.environ)
        self._spinner = Spinner(f"qf_client_{os.getpid()}", domain_id)
        self._timeout, self._server_timeout = timeout, server_timeout
        self._lock = threading.Lock()
        self._heartbeats: dict[int, Heartbeat] = {}  # by the station's own formation
        self._published: set[int] = set()  # formations whose station's heartbeat is there
        self._formations: dict[int, Formation] = {}
        try:
            self._await_formations(formations, timeout)
            self.clock = chosen if chosen is not None else self._look_for_clock()
            if uses_sim_time(self.clock):
                self._await_sim_time(timeout)
        except BaseException:
            self._spinner.close()
            raise

    # -- discovery ----------------------------------------------------------------
    def _on_heartbeat(self, message: GroundStationStatus) -> None:
        beat = conversions.heartbeat(message)
        with self._lock:
            self._heartbeats[beat.formation] = beat

    def _look(self) -> None:
        """One look at the graph (in the spinning thread): subscribe to the heartbeat of
        every station newly publishing one."""
        node = self._spinner.node
        for topic, _ in node.get_topic_names_and_types():
            formation = status_formation(topic)
            if (formation is not None and formation not in self._published
                    and node.count_publishers(topic) > 0):
                node.create_subscription(GroundStationStatus, topic, self._on_heartbeat,
                                         STATUS_QOS)
                with self._lock:
                    self._published.add(formation)

    def _ready(self, wanted: Collection[int] | None) -> bool:
        self._spinner.call(self._look)
        with self._lock:
            beats, published = dict(self._heartbeats), set(self._published)
        if wanted is None:
            return any(ready(f, beats) for f in formations_seen(published, beats))
        return all(ready(f, beats) for f in wanted)

    def _await_formations(self, wanted: Collection[int] | None, timeout: float) -> None:
        if self._spinner.wait_wall(lambda: self._ready(wanted), timeout, SERVER_POLL):
            return
        seen = self.formations
        domain = f"ROS_DOMAIN_ID={self._spinner.domain_id}"
        if wanted is None:
            raise NotFound(f"no formation on {domain} after {timeout:g} s: no station "
                           f"heartbeat ({station_status_topic(1)}, ...) heard; is the run up?")
        lost = [f for f in wanted if f not in seen]
        if lost:
            raise NotFound(f"no {missing_line(lost, seen)} on {domain} after {timeout:g} s")
        with self._lock:
            beats = dict(self._heartbeats)
        waiting = ", ".join(str(f) for f in wanted if not ready(f, beats))
        raise NotFound(f"formation {waiting}: no station commands it past waiting (for its "
                       f"agents or its peer) after {timeout:g} s")

    def _look_for_clock(self) -> RunClock:
        node = self._spinner.node
        sim = self._spinner.wait_wall(
            lambda: self._spinner.call(lambda: node.count_publishers(CLOCK_TOPIC)) > 0,
            CLOCK_LOOK, SERVER_POLL)
        return RunClock.LOCKSTEP if sim else RunClock.WALL

    def _await_sim_time(self, timeout: float) -> None:
        self._spinner.use_sim_time()
        if not self._spinner.wait_wall(lambda: self._spinner.now() > 0.0, timeout):
            raise NotFound(f"the run's clock is {self.clock}, but no {CLOCK_TOPIC} message "
                           f"came within {timeout:g} s")

    # -- the run -----------------------------------------------------------------
    @property
    def formations(self) -> tuple[int, ...]:
        """The formations found so far, in number order."""
        with self._lock:
            beats, published = dict(self._heartbeats), set(self._published)
        return tuple(sorted(formations_seen(published, beats)))

    def formation(self, formation_id: int, timeout: float | None = None) -> Formation:
        """Formation ``formation_id``, waited for if not found yet.

        :param timeout: [s; wall] to wait for it; None: the fleet's ``timeout``.
        :raises NotFound: not found, or its station still waiting, within the timeout.
        """
        if formation_id not in self._formations:
            self._await_formations((formation_id,),
                                   self._timeout if timeout is None else timeout)
            self._formations[formation_id] = Formation(self._spinner, formation_id,
                                                       self._server_timeout)
        return self._formations[formation_id]

    def land_all(self) -> Outcome:
        """Land every formation now (``/qf/land_all``, served by the run).

        :return: once the run has answered, with what it did (the landings take a while:
            a formation's ``land()`` waits for its members).
        :raises GoalRefused: the run refused, with its reason.
        """
        client = self._spinner.service_client(Trigger, LAND_ALL_SERVICE)
        self._spinner.wait_for_server(client.service_is_ready, LAND_ALL_SERVICE,
                                      self._server_timeout)
        return RequestHandle(self._spinner, "land all", client, conversions.trigger_request(),
                             conversions.trigger_answer).wait()

    @property
    def now(self) -> float:
        """The run's clock [s]: sim time in a lockstep run, else the system's."""
        return self._spinner.now()

    def sleep(self, seconds: float) -> None:
        """Sleep ``seconds`` on the run's clock (sim seconds in a lockstep run)."""
        if self.clock == RunClock.WALL:
            time.sleep(max(0.0, seconds))
            return
        end = self.now + seconds
        self._spinner.wait_run(lambda: self.now >= end, None)

    def close(self) -> None:
        """Leave the run: the goals sent go on. Idempotent."""
        self._spinner.close()

    def __enter__(self) -> Fleet:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        self.close()
