"""The only place of qf_agent that knows message fields."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Vector3
from nav_msgs.msg import Odometry
from numpy.typing import NDArray
from rcl_interfaces.msg import SetParametersResult

from qf_core.frames import body_to_world, euler_from_quaternion, euler_rates_from_body_rates
from qf_core.names import WORLD_FRAME, body_frame
from qf_core.signing import (
    RELAYER_SIGNATURE_FIELD,
    Claim,
    Sealed,
    Signed,
    Signer,
    agent_holder,
    sealed,
    sign_message,
    signed,
)
from qf_core.stamps import seconds
from qf_interfaces.msg import AgentStatus, CommandRelay, ControlInput, VirtualLeaderCommand
from qf_ros.cdr import ControlEncoder, decode_odometry_motion

from .agent_core import AgentReport
from .failover.source_selection import Command

FloatArray = NDArray[np.float64]


def state_from_odometry(msg: Odometry) -> FloatArray:
    """x_q = [x, ẋ, y, ẏ, z, ż, ψ, ψ̇, θ, θ̇, φ, φ̇] (paper order) from Odometry.

    The pose is in ``world``; the twist is in the body frame (REP 105) and is
    rotated back to world velocities and Euler rates.
    """
    p = msg.pose.pose.position
    q = msg.pose.pose.orientation
    yaw, pitch, roll = euler_from_quaternion(q.x, q.y, q.z, q.w)
    v = msg.twist.twist.linear
    w = msg.twist.twist.angular
    vx, vy, vz = body_to_world(yaw, pitch, roll, (v.x, v.y, v.z))
    yaw_rate, pitch_rate, roll_rate = euler_rates_from_body_rates((w.x, w.y, w.z), pitch, roll)
    return np.array(
        [p.x, vx, p.y, vy, p.z, vz, yaw, yaw_rate, pitch, pitch_rate, roll, roll_rate], dtype=float
    )


def state_from_odometry_bytes(buf: bytes) -> tuple[FloatArray, int]:
    """x_q (paper order) and header.stamp [ns] of a serialized Odometry (a raw
    subscription's bytes): the fast path of :func:`state_from_odometry`, same formulas.

    :raises qf_ros.cdr.CdrError: on bytes that are not an Odometry.
    """
    o = decode_odometry_motion(buf)
    x, y, z = o.position
    yaw, pitch, roll = euler_from_quaternion(*o.orientation)
    vx, vy, vz = body_to_world(yaw, pitch, roll, o.linear)
    yaw_rate, pitch_rate, roll_rate = euler_rates_from_body_rates(o.angular, pitch, roll)
    return np.array(
        [x, vx, y, vy, z, vz, yaw, yaw_rate, pitch, pitch_rate, roll, roll_rate], dtype=float
    ), o.stamp_ns


def command_from_message(msg: VirtualLeaderCommand, agent: int) -> Command:
    """The source-selection view of a VirtualLeaderCommand, for quadcopter ``agent``.

    Its offset is the entry of ``offsets`` at the place of ``agent`` in ``members``;
    a command with members that do not include ``agent`` releases it.

    :raises ValueError: on non-finite fields, or members and offsets of different
        lengths (the message is then refused).
    """
    members = [int(m) for m in msg.members]
    if len(members) != len(msg.offsets):
        raise ValueError(f"{len(members)} members but {len(msg.offsets)} offsets")
    offset = None
    if agent in members:
        p = msg.offsets[members.index(agent)]
        offset = (float(p.x), float(p.y), float(p.z))
    return Command(
        offset=offset,
        released=bool(members) and offset is None,
        station=msg.station,
        seq=int(msg.seq),
        phase=msg.phase,
        mission_time=float(msg.mission_time),
        position=(msg.position.x, msg.position.y, msg.position.z),
        yaw=float(msg.yaw),
        stamp=seconds(msg.header.stamp),
        session=int(msg.session),
        velocity=_triple(msg.velocity),
        acceleration=_triple(msg.acceleration),
    )


def command_formation(msg: VirtualLeaderCommand) -> int:
    """The formation a VirtualLeaderCommand is meant for."""
    return int(msg.formation)


def signed_command(msg: VirtualLeaderCommand) -> Signed:
    """What the signature gate checks of a command: every field, and its claim."""
    return signed(msg, Claim(station=msg.station, session=int(msg.session), seq=int(msg.seq),
                             stamp=seconds(msg.header.stamp)))


def relay_message(
    command: VirtualLeaderCommand, agent: int, position: FloatArray, stamp: Time,
    signer: Signer | None
) -> CommandRelay:
    """A CommandRelay carrying ``command`` exactly as it was received, signed by the
    relaying agent's own key (``relayer_signature``; None: unsigned)."""
    msg = CommandRelay()
    msg.header.stamp = stamp
    msg.header.frame_id = WORLD_FRAME
    msg.relayed_by = agent
    msg.relayer_position = point(position)
    msg.command = command
    return sign_message(msg, signer, RELAYER_SIGNATURE_FIELD)  # type: ignore[no-any-return]


def sealed_relay(msg: CommandRelay) -> Sealed:
    """What the signature gate checks of a relay's own fields: signed by ``relayed_by``."""
    return sealed(msg, agent_holder(int(msg.relayed_by)), RELAYER_SIGNATURE_FIELD)


def relay_of(msg: CommandRelay) -> tuple[int, VirtualLeaderCommand]:
    """The relaying quadcopter (global number) and the command it relays, as received."""
    return int(msg.relayed_by), msg.command


def relayer_position(msg: CommandRelay) -> FloatArray:
    """Where the relaying quadcopter was when it relayed [m; world]."""
    return position_of(msg.relayer_position)


def control_message(control: FloatArray, stamp: Time, agent: int) -> ControlInput:
    """ControlInput of Υ = [u − m g, τ_ψ, τ_θ, τ_φ], addressed to the plant of ``agent``
    (``header.frame_id`` its body frame: a plant refuses a control meant for another)."""
    msg = ControlInput()
    msg.header.stamp = stamp
    msg.header.frame_id = body_frame(agent)
    msg.thrust, msg.tau_yaw, msg.tau_pitch, msg.tau_roll = (float(u) for u in control)
    return msg


class ControlWriter:
    """Serialized ControlInput for the plant of one quadcopter: the fast path of
    :func:`control_message`, for ``Publisher.publish(bytes)``.

    The bytes equal ``serialize_message(control_message(control, time_of(stamp_ns),
    agent))`` but for padding, which is zeros here.

    :param agent: the quadcopter, whose body frame is ``header.frame_id``.
    """

    def __init__(self, agent: int) -> None:
        self._encoder = ControlEncoder(body_frame(agent))

    def encode(self, control: FloatArray, stamp_ns: int) -> bytes:
        """CDR of Υ = [u − m g, τ_ψ, τ_θ, τ_φ] stamped ``stamp_ns`` [ns].

        :raises ValueError: on a control of another length than 4.
        :raises qf_ros.cdr.CdrError: on a stamp outside builtin_interfaces/Time.
        """
        thrust, tau_yaw, tau_pitch, tau_roll = control.tolist()
        return self._encoder.encode(stamp_ns, thrust, tau_yaw, tau_pitch, tau_roll)


def status_message(report: AgentReport, stamp: Time) -> AgentStatus:
    """AgentStatus of a report; every field as :class:`AgentReport` gives it."""
    msg = AgentStatus()
    msg.header.stamp = stamp
    msg.header.frame_id = WORLD_FRAME
    msg.agent, msg.formation, msg.scheme = report.agent, report.formation, str(report.scheme)
    msg.command_source, msg.mode = str(report.command_source), str(report.mode)
    msg.station, msg.phase = report.station, str(report.phase)
    msg.command_age = report.command_age
    msg.commanded_position = point(report.commanded_position)
    msg.reference = point(report.reference)
    msg.position = point(report.position)
    msg.yaw = report.yaw
    msg.tracking_error = vector(report.tracking_error)
    msg.formation_error = vector(report.formation_error)
    msg.control_effort = report.control_effort
    msg.nearest_neighbour = report.nearest_neighbour
    msg.nearest_neighbour_distance = report.nearest_neighbour_distance
    msg.geofence_clamped = report.geofence_clamped
    msg.separation_hold = report.separation_hold
    msg.refused_inputs = report.refused_inputs
    msg.refused_unsigned = report.refused_unsigned
    msg.refused_bad_signature = report.refused_bad_signature
    msg.refused_replayed = report.refused_replayed
    msg.refused_out_of_window = report.refused_out_of_window
    msg.odometry_age, msg.odometry_lost = report.odometry_age, report.odometry_lost
    msg.control_rate, msg.min_stable_rate = report.control_rate, report.min_stable_rate
    msg.law_period = report.law_period
    return msg


def report_from_status(msg: AgentStatus) -> AgentReport:
    """The report an AgentStatus carries (another agent's, for the nearest neighbour)."""
    return AgentReport(
        agent=int(msg.agent), formation=int(msg.formation), scheme=msg.scheme,
        command_source=msg.command_source, mode=msg.mode, station=msg.station,
        phase=msg.phase, command_age=float(msg.command_age),
        commanded_position=_triple(msg.commanded_position), reference=_triple(msg.reference),
        position=_triple(msg.position), yaw=float(msg.yaw),
        tracking_error=_triple(msg.tracking_error),
        formation_error=_triple(msg.formation_error),
        control_effort=float(msg.control_effort), nearest_neighbour=int(msg.nearest_neighbour),
        nearest_neighbour_distance=float(msg.nearest_neighbour_distance),
        geofence_clamped=bool(msg.geofence_clamped), separation_hold=bool(msg.separation_hold),
        refused_inputs=int(msg.refused_inputs),
        refused_unsigned=int(msg.refused_unsigned),
        refused_bad_signature=int(msg.refused_bad_signature),
        refused_replayed=int(msg.refused_replayed),
        refused_out_of_window=int(msg.refused_out_of_window),
        odometry_age=float(msg.odometry_age), odometry_lost=bool(msg.odometry_lost),
        control_rate=float(msg.control_rate), min_stable_rate=float(msg.min_stable_rate),
        law_period=float(msg.law_period))


def neighbour_of(msg: AgentStatus) -> tuple[int, int, FloatArray]:
    """The quadcopter an AgentStatus names (global number), its formation and its
    position [m; world] (NaN: no odometry yet)."""
    return int(msg.agent), int(msg.formation), position_of(msg.position)


def parameters_taken() -> SetParametersResult:
    """The answer to a change of parameters the agent takes (their descriptors check them)."""
    return SetParametersResult(successful=True)


def point(values: Sequence[float] | FloatArray) -> Point:
    """Point of the first three entries [m; world]."""
    return Point(x=float(values[0]), y=float(values[1]), z=float(values[2]))


def vector(values: Sequence[float] | FloatArray) -> Vector3:
    """Vector3 of the first three entries."""
    return Vector3(x=float(values[0]), y=float(values[1]), z=float(values[2]))


def position_of(msg: Point) -> FloatArray:
    """[x, y, z] of a Point [m; world]."""
    return np.array([msg.x, msg.y, msg.z], dtype=float)


def _triple(msg: Point | Vector3) -> tuple[float, float, float]:
    return float(msg.x), float(msg.y), float(msg.z)
