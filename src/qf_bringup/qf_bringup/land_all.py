"""``/qf/land_all`` (``std_srvs/srv/Trigger``): one server per run, one order to every station.

The run's monitor serves it, once, so ``ros2 service call /qf/land_all
std_srvs/srv/Trigger`` always meets exactly one server (several servers of one name
answer a client once, the first, and rmw implementations differ in who gets the
request). The server publishes the land order on ``/qf/land_order``
(``std_msgs/msg/Empty``, reliable, transient local): every ground station on the
domain subscribes to it, on whichever host it runs, and one started later (a
restart, a respawn) hears it too, so it lands what it commands and starts nothing.
The stations land their formations through their own signed commands
(:mod:`qf_ground_station.station_services`); agents that hear no station land by
themselves after their ``land_timeout``, as they always do.

The answer says which stations subscribe to the order and which the monitor heard
last; ``success`` is false when no station subscribes (the order waits, latched,
for one that starts).
"""

from __future__ import annotations

from std_msgs.msg import Empty
from std_srvs.srv import Trigger

from qf_core.names import LAND_ALL_SERVICE, LAND_ORDER_TOPIC
from qf_ros.qos import LATCHED_QOS

from .monitor import MissionMonitor


def offer_land_all(monitor: MissionMonitor) -> None:
    """Serve ``/qf/land_all`` from the run's ``monitor``."""
    order = monitor.create_publisher(Empty, LAND_ORDER_TOPIC, LATCHED_QOS)

    def on_request(request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        order.publish(Empty())
        listening = sorted(f"{i.node_namespace.rstrip('/')}/{i.node_name}".lstrip("/")
                           for i in monitor.get_subscriptions_info_by_topic(LAND_ORDER_TOPIC)
                           if i.node_name == "ground_station")
        heard = ", ".join(f"formation{f} ({getattr(seen.message, 'phase', '?')})"
                          for f, seen in sorted(monitor.stations.items())) or "none"
        response.success = bool(listening)
        response.message = (
            f"land ordered on {LAND_ORDER_TOPIC} to {', '.join(listening) or 'no station'}; "
            f"stations heard last: {heard}; agents that hear no station land by themselves "
            "after their land_timeout")
        monitor.events.append(f"run_mission: {LAND_ALL_SERVICE}: {response.message}")
        return response

    monitor.create_service(Trigger, LAND_ALL_SERVICE, on_request)
