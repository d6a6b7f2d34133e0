"""Signed qf_interfaces messages: every field of the type is covered by the signature.

The fields are enumerated from the message types themselves, so a field added to
``VirtualLeaderCommand.msg``, ``GroundStationStatus.msg`` or ``CommandRelay.msg`` is
tampered with here too, and the test fails if the encoding
(:func:`qf_core.signing.message_tree`) misses it. Stations and agents sign with keys
of their own (Ed25519); the receiver holds only public keys.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import Point

from qf_agent import conversions as agent_cv
from qf_core.signing import (
    RELAYER_SIGNATURE_FIELD,
    SIGNATURE_FIELD,
    Gate,
    Keyring,
    Signer,
    sign_message,
)
from qf_core.vocabulary import Refusal
from qf_ground_station import conversions as station_cv
from qf_interfaces.msg import CommandRelay, GroundStationStatus, VirtualLeaderCommand

STATION1, STATION2 = Signer(bytes(range(32))), Signer(bytes(range(1, 33)))
QUAD2, QUAD3 = Signer(bytes(range(2, 34))), Signer(bytes(range(3, 35)))
KEYRING = Keyring({"formation1/ground_station": STATION1.public_key,
                   "formation2/ground_station": STATION2.public_key,
                   "quad2": QUAD2.public_key, "quad3": QUAD3.public_key})
NOW = 1000.0  # [s] receiver's clock


def _command() -> VirtualLeaderCommand:
    msg = VirtualLeaderCommand()
    msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id = 1000, 5, "world"
    msg.formation, msg.station, msg.seq, msg.session = 1, "formation1/ground_station", 7, 99
    msg.phase, msg.mission_time, msg.yaw = "track", 12.5, 0.25
    msg.position.x, msg.position.y, msg.position.z = 1.0, -2.0, 10.0
    msg.shape, msg.members = "triangle", [1, 2]
    msg.offsets = [Point(x=-10.0, y=0.0, z=0.0), Point(x=20.0, y=-20.0, z=0.0)]
    return sign_message(msg, STATION1)  # type: ignore[no-any-return]


def _heartbeat() -> GroundStationStatus:
    msg = GroundStationStatus()
    msg.header.stamp.sec, msg.header.frame_id = 1000, "world"
    msg.station, msg.formation, msg.covering = "formation2/ground_station", 2, [2, 1]
    msg.covering_mission_time, msg.covering_altitude = [3.0, 4.0], [20.0, 10.0]
    msg.covering_position = [Point(x=5.0, y=6.0, z=20.0), Point(x=7.0, y=8.0, z=10.0)]
    msg.phase, msg.mission_time, msg.commanded_altitude = "track", 3.0, 20.0
    msg.altitude_hold, msg.note, msg.session, msg.seq = False, "covering", 5, 11
    msg.refused_heartbeats = 2
    msg.shape, msg.members, msg.offsets = "grid", [4], [Point(x=1.0, y=2.0, z=0.0)]
    return sign_message(msg, STATION2)  # type: ignore[no-any-return]


def _relay(relayer: int = 2, signer: Signer = QUAD2) -> CommandRelay:
    return agent_cv.relay_message(_command(), relayer, np.array([1.0, 2.0, 10.0]),
                                  _command().header.stamp, signer)


def _leaf_paths(msg: Any, prefix: tuple[str, ...] = (),
                skip: str = SIGNATURE_FIELD) -> list[tuple[str, ...]]:
    """Every leaf field of a message, from its type (``skip``, its signature, left out at
    the top; nested signatures are fields like any other)."""
    paths = []
    for name in type(msg).get_fields_and_field_types():
        if not prefix and name == skip:
            continue
        value = getattr(msg, name)
        if hasattr(value, "get_fields_and_field_types"):
            paths += _leaf_paths(value, (*prefix, name), skip)
        else:
            paths.append((*prefix, name))
    return paths


def _tampered(msg: Any, path: tuple[str, ...]) -> Any:
    out = copy.deepcopy(msg)
    owner = out
    for name in path[:-1]:
        owner = getattr(owner, name)
    value = getattr(owner, path[-1])
    if isinstance(value, bool):
        new: Any = not value
    elif isinstance(value, (int, float)):
        new = value + 1
    elif isinstance(value, str):
        new = value + "x"
    elif len(value) and hasattr(value[0], "x"):  # an array of points: move the first one
        new = [Point(x=value[0].x + 1.0, y=value[0].y, z=value[0].z), *value[1:]]
    else:  # an array: change its first entry, or give an empty one an entry
        items = list(np.asarray(value).tolist())
        new = [items[0] + 1, *items[1:]] if items else [1]
    setattr(owner, path[-1], new)
    return out


COMMAND_PATHS = _leaf_paths(_command())
HEARTBEAT_PATHS = _leaf_paths(_heartbeat())
RELAY_PATHS = _leaf_paths(_relay(), skip=RELAYER_SIGNATURE_FIELD)


def test_the_walk_sees_every_field_the_messages_have_today() -> None:
    assert len(COMMAND_PATHS) == 22 and ("session",) in COMMAND_PATHS
    assert {("shape",), ("offsets",), ("members",)} <= set(COMMAND_PATHS)  # reshapes signed
    assert ("velocity", "x") in COMMAND_PATHS and ("acceleration", "z") in COMMAND_PATHS
    assert len(HEARTBEAT_PATHS) == 21 and ("refused_heartbeats",) in HEARTBEAT_PATHS
    assert ("covering_position",) in HEARTBEAT_PATHS  # where a taken-over formation is
    assert ("agents_lost",) in HEARTBEAT_PATHS  # signed like every other field
    assert {("relayed_by",), ("relayer_position", "x"), ("command", "signature")} \
        <= set(RELAY_PATHS) and len(RELAY_PATHS) == 3 + 1 + 3 + len(COMMAND_PATHS) + 1


def test_a_signed_command_and_heartbeat_are_admitted() -> None:
    assert Gate(KEYRING, 2.0).admit(agent_cv.signed_command(_command()), NOW, "uplink") is None
    assert Gate(KEYRING, 2.0).admit(station_cv.signed_heartbeat(_heartbeat()), NOW, "peer") \
        is None


@pytest.mark.parametrize("path", COMMAND_PATHS, ids=".".join)
def test_changing_any_command_field_breaks_its_signature(path: tuple[str, ...]) -> None:
    forged = _tampered(_command(), path)
    assert Gate(KEYRING, 1e6).admit(agent_cv.signed_command(forged), NOW, "uplink") \
        == Refusal.BAD_SIGNATURE


@pytest.mark.parametrize("path", HEARTBEAT_PATHS, ids=".".join)
def test_changing_any_heartbeat_field_breaks_its_signature(path: tuple[str, ...]) -> None:
    forged = _tampered(_heartbeat(), path)
    assert Gate(KEYRING, 1e6).admit(station_cv.signed_heartbeat(forged), NOW, "peer") \
        == Refusal.BAD_SIGNATURE


def _admit_relay(relay: CommandRelay, gate: Gate | None = None) -> Refusal | None:
    gate = gate or Gate(KEYRING, 1e6)
    return gate.admit(agent_cv.signed_command(relay.command), NOW, int(relay.relayed_by),
                      agent_cv.sealed_relay(relay))


def test_a_relayed_command_keeps_its_station_signature() -> None:
    relay = _relay()
    assert isinstance(relay, CommandRelay)
    assert _admit_relay(relay, Gate(KEYRING, 2.0)) is None
    relay.command.position.z += 5.0  # a relayer moving the formation
    sign_message(relay, QUAD2, RELAYER_SIGNATURE_FIELD)  # its own signature is not enough
    assert _admit_relay(relay, Gate(KEYRING, 2.0)) == Refusal.BAD_SIGNATURE


@pytest.mark.parametrize("path", RELAY_PATHS, ids=".".join)
def test_changing_any_relay_field_breaks_the_relayer_signature(path: tuple[str, ...]) -> None:
    gate = Gate(KEYRING, 1e6)
    assert _admit_relay(_tampered(_relay(), path), gate) == Refusal.BAD_SIGNATURE
    assert gate.counts[Refusal.BAD_SIGNATURE] == 1


def test_a_relay_naming_another_relayer_or_unsigned_is_refused() -> None:
    assert _admit_relay(_relay(relayer=3, signer=QUAD2)) == Refusal.BAD_SIGNATURE
    assert _admit_relay(_relay(relayer=3, signer=QUAD3)) is None
    assert _admit_relay(_relay(relayer=4, signer=QUAD2)) == Refusal.BAD_SIGNATURE  # untrusted
    assert _admit_relay(agent_cv.relay_message(
        _command(), 2, np.zeros(3), _command().header.stamp, None)) == Refusal.UNSIGNED


def test_a_station_command_signed_by_an_agent_key_is_refused() -> None:
    forged = sign_message(_command(), QUAD2)  # a captured agent's key, claiming the station
    gate = Gate(KEYRING, 2.0)
    assert gate.admit(agent_cv.signed_command(forged), NOW, "uplink") == Refusal.BAD_SIGNATURE
    relay = agent_cv.relay_message(forged, 2, np.zeros(3), forged.header.stamp, QUAD2)
    assert _admit_relay(relay, gate) == Refusal.BAD_SIGNATURE  # relayed under its own name
    sign_message(forged, STATION2)  # the peer station may command formation 1, as itself only
    assert gate.admit(agent_cv.signed_command(forged), NOW, "uplink") == Refusal.BAD_SIGNATURE
    assert gate.counts[Refusal.BAD_SIGNATURE] == 3


def test_a_forged_command_without_or_with_a_wrong_signature_is_refused() -> None:
    forged = _command()
    forged.seq = 2**62
    gate = Gate(KEYRING, 2.0)
    assert gate.admit(agent_cv.signed_command(forged), NOW, "uplink") == Refusal.BAD_SIGNATURE
    forged.signature = [0] * 64
    assert gate.admit(agent_cv.signed_command(forged), NOW, "uplink") == Refusal.UNSIGNED
    sign_message(forged, Signer(bytes(32)))
    assert gate.admit(agent_cv.signed_command(forged), NOW, "uplink") == Refusal.BAD_SIGNATURE
    assert gate.admit(agent_cv.signed_command(_command()), NOW, "uplink") is None


def test_the_command_keeps_its_session_for_source_selection() -> None:
    assert agent_cv.command_from_message(_command(), 1).session == 99


def test_a_heartbeat_carries_session_seq_and_refusals_and_verifies_once_signed() -> None:
    from builtin_interfaces.msg import Time

    from qf_ground_station.coordination import StationReport

    report = StationReport(station="formation1/ground_station", formation=1, covering=(1,),
                           covering_mission_time=(2.0,), covering_altitude=(10.0,),
                           phase="track", mission_time=2.0, commanded_altitude=10.0,
                           altitude_hold=False, note="")
    msg = station_cv.status_message(report, Time(sec=1000), session=42, seq=3, refused=5)
    assert (msg.session, msg.seq, msg.refused_heartbeats) == (42, 3, 5)
    assert Gate(KEYRING, 2.0).admit(station_cv.signed_heartbeat(msg), NOW, "peer") \
        == Refusal.UNSIGNED
    sign_message(msg, STATION1)
    assert Gate(KEYRING, 2.0).admit(station_cv.signed_heartbeat(msg), NOW, "peer") is None
