"""A station's heartbeat: its own out, signed, and its peer's in, checked.

Every ``1 / status_rate`` [s] the station publishes its report
(:meth:`~.coordination.StationCore.heartbeat`) as a signed ``GroundStationStatus`` on
``/formation{F}/ground_station/status``, with its session, the heartbeat's number in
it and the count of peer heartbeats it refused. The peer's heartbeat passes the
signature gate (:class:`qf_core.signing.Gate`: the peer's key, its session, no replay,
a stamp inside ``signature_window``) and its conversion; its stamp is taken onto this
station's clock (the two hosts' clocks may differ) before the core's arbiter reads it
(:mod:`.standby`). Refusals are counted and logged at most once a second per reason.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Final

from rclpy.node import Node
from rclpy.subscription import Subscription

from qf_core.names import station_status_topic
from qf_core.signing import Gate, Keyring, Signer, sign_message
from qf_interfaces.msg import GroundStationStatus
from qf_lockstep.node_side import NodeInputs
from qf_ros.qos import STATUS_QOS

from . import conversions as cv
from .coordination import StationCore

LOG_THROTTLE: Final = 1.0  # [s] between two logs of one repeated refusal


class Heartbeats:
    """The heartbeat publisher of one station, and its subscription to its peer's.

    :param node: the station node.
    :param core: its core.
    :param now: the node clock [s].
    :param name: the station's name, for the log.
    :param keys: its own key, which signs its heartbeat, and the public keys its peer's
        must be signed with; None: signing is off.
    :param window: the signature window of the peer's heartbeats [s].
    :param session: the station's session id.
    :param rate: of its heartbeat [Hz].
    :param inputs: the node's inputs (wall clock or lockstep): they call the peer's
        handler and are released first at every heartbeat.
    :param peer_status: the peer's heartbeat topic; None without a peer
        (:attr:`qf_core.subscriptions.StationSubscriptions.peer_status`).
    """

    def __init__(self, node: Node, core: StationCore, now: Callable[[], float], name: str,
                 keys: tuple[Signer, Keyring] | None, window: float, session: int,
                 rate: float, inputs: NodeInputs, peer_status: str | None) -> None:
        self._node, self._core, self._now, self._name = node, core, now, name
        self._signer = None if keys is None else keys[0]
        self._gate = Gate(None if keys is None else keys[1], window)
        self._session, self._beats, self._inputs = session, 0, inputs
        self._pub = node.create_publisher(GroundStationStatus,
                                          station_status_topic(core.formation), STATUS_QOS)
        self.subscription: Subscription | None = None
        if peer_status is not None:
            self.subscription = node.create_subscription(
                GroundStationStatus, peer_status, inputs.callback(1, self._on_peer_status),
                STATUS_QOS)
        node.create_timer(1.0 / rate, self.beat)

    def beat(self) -> None:
        """Publish the heartbeat now, after the refusals since the last line, if any."""
        self._inputs.release()
        self._log_refusals(self._now())
        report = self._core.heartbeat(self._name, self._now())
        self._beats += 1
        msg = cv.status_message(report, self._node.get_clock().now().to_msg(), self._session,
                                self._beats, self._gate.refused)
        self._pub.publish(sign_message(msg, self._signer))

    def _on_peer_status(self, msg: GroundStationStatus, now: float) -> None:
        gate = self._gate
        if gate.admit(cv.signed_heartbeat(msg), now, "peer") is not None:
            self._log_refusals(now)
            return
        try:  # the peer's stamp on this station's clock: the two hosts' clocks may differ
            status = cv.peer_status(msg)
            status = replace(status, stamp=gate.local(status.station, status.stamp))
        except ValueError as error:
            self._node.get_logger().error(f"{self._name}: refused peer heartbeat: {error}",
                                          throttle_duration_sec=LOG_THROTTLE)
            return
        self._core.on_peer(status, cv.station_report(msg), now)

    def _log_refusals(self, now: float) -> None:
        """At most one line per second and reason (one call site: always a warning)."""
        for refusal, count, station, _ in self._gate.due(now):
            self._node.get_logger().warning(f"{self._name}: refused {count} {refusal} "
                                            f"heartbeat(s) claiming to be from {station!r}")
