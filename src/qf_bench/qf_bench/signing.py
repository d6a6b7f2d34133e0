"""Micro-benchmark of message signing: what each signed message costs its sender and receiver.

``python -m qf_bench.signing [--number N] [--repeat R]`` prints the time per
message [µs] of:

* the **encoding** every scheme signs (:func:`qf_core.signing.message_encoding` and
  :func:`~qf_core.signing.canonical_bytes`; the same bytes by way of
  :func:`~qf_core.signing.message_tree`, the reference, for comparison), for the
  three signed messages: a
  station's ``VirtualLeaderCommand`` (20 Hz per quadcopter), its
  ``GroundStationStatus`` heartbeat, and an agent's ``CommandRelay``;
* **sign** and **verify** of those bytes with HMAC-SHA256 (the shared formation key
  qf used before; a verify is one more HMAC), Ed25519 from PyNaCl (libsodium) and
  Ed25519 from ``cryptography`` (OpenSSL), when installed; qf pins the one whose
  verify is cheaper (requirements/python.txt), a receiver verifying far more than
  a station signs;
* what an agent pays per received message with qf's signing (PyNaCl): an uplink
  command (encoding and verify) and a relay (the relayer's signature over the relay,
  then the station's over the command it carries).

Each figure is the best of ``repeat`` runs of ``number`` calls (the machine is shared;
the least disturbed run is the closest to the code's cost). Speed is only printed,
never asserted.
"""

from __future__ import annotations

import hashlib
import hmac
import importlib.util
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point

from qf_agent import conversions as agent_cv
from qf_core.signing import (
    RELAYER_SIGNATURE_FIELD,
    Gate,
    Keyring,
    Signer,
    canonical_bytes,
    message_encoding,
    message_tree,
    sign_message,
)
from qf_interfaces.msg import GroundStationStatus, VirtualLeaderCommand

from .codecs import best_us, micro_main

Timer = Callable[[Callable[[], object]], float]
"""The cost of one call [µs] (:func:`~.codecs.best_us` of the run's number and repeat)."""

STATION = "formation2/ground_station"
RELAYER = 5
SEED = bytes(range(32))
WINDOW = 1e9  # [s] a replay window that admits the repeated message's stamp
"""The timed admissions repeat one message; only its seq is raised each call."""


@dataclass(frozen=True)
class Row:
    """One operation's cost per message [µs]; None: its library is not installed."""

    name: str
    us: float | None


def _command() -> VirtualLeaderCommand:
    """A command of formation 2 (4 members, a sweep), as a station sends it."""
    msg = VirtualLeaderCommand(formation=2, station=STATION, seq=1234, phase="sweep",
                               mission_time=42.5, yaw=0.3, shape="parallelogram",
                               members=[4, 5, 6, 7], session=2**63 + 17)
    msg.header.stamp, msg.header.frame_id = Time(sec=1_734_000_000, nanosec=5), "world"
    msg.position = Point(x=12.0, y=-3.0, z=20.0)
    msg.offsets = [Point(x=float(x), y=float(y), z=0.0)
                   for x, y in ((-10, 0), (10, 0), (-5, -8), (5, -8))]
    return msg


def _heartbeat() -> GroundStationStatus:
    msg = GroundStationStatus(station=STATION, formation=2, covering=[2], phase="sweep",
                              covering_mission_time=[42.5], covering_altitude=[20.0],
                              mission_time=42.5, commanded_altitude=20.0, note="own",
                              shape="parallelogram", members=[4, 5, 6, 7], session=17, seq=9)
    msg.offsets = [Point(x=1.0, y=2.0, z=0.0)] * 4
    return msg


def _hmac_rows(name: str, data: bytes, time: Timer) -> list[Row]:
    key = bytes(32)
    us = time(lambda: hmac.new(key, data, hashlib.sha256).digest())
    return [Row(f"{name}: HMAC-SHA256 sign", us), Row(f"{name}: HMAC-SHA256 verify", us)]


def _pynacl_rows(name: str, data: bytes, time: Timer) -> list[Row]:
    from nacl.signing import SigningKey

    key = SigningKey(SEED)
    signature, verify_key = key.sign(data).signature, key.verify_key
    return [Row(f"{name}: Ed25519 PyNaCl sign", time(lambda: key.sign(data))),
            Row(f"{name}: Ed25519 PyNaCl verify",
                time(lambda: verify_key.verify(data, signature)))]


def _cryptography_rows(name: str, data: bytes, time: Timer) -> list[Row]:
    if importlib.util.find_spec("cryptography") is None:
        return [Row(f"{name}: Ed25519 cryptography sign", None),
                Row(f"{name}: Ed25519 cryptography verify", None)]
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

    key = Ed25519PrivateKey.from_private_bytes(SEED)
    signature, public = key.sign(data), key.public_key()
    return [Row(f"{name}: Ed25519 cryptography sign", time(lambda: key.sign(data))),
            Row(f"{name}: Ed25519 cryptography verify",
                time(lambda: public.verify(signature, data)))]


def _agent_rows(time: Timer) -> list[Row]:
    """An agent's admission of an uplink command and of a relay, signing with PyNaCl."""
    station, relayer = Signer(SEED), Signer(bytes(range(1, 33)))
    gate = Gate(Keyring({STATION: station.public_key, f"quad{RELAYER}": relayer.public_key}),
                WINDOW)
    command = sign_message(_command(), station)
    relay = agent_cv.relay_message(command, RELAYER, np.array([1.0, 2.0, 20.0]),
                                   command.header.stamp, relayer)
    seq = iter(range(10**9))

    def admit_uplink() -> object:
        command.seq = next(seq)  # a new seq each time: the replay window admits it
        return gate.admit(agent_cv.signed_command(command), 0.0, "uplink")

    def admit_relay() -> object:  # refused as replayed after both signatures verify
        return gate.admit(agent_cv.signed_command(relay.command), 0.0, RELAYER,
                          agent_cv.sealed_relay(relay))

    return [Row("agent: uplink command, encode + verify", time(admit_uplink)),
            Row("agent: relay, encode + verify both", time(admit_relay)),
            Row("agent: sign a relay, encode + sign", time(
                lambda: sign_message(relay, relayer, RELAYER_SIGNATURE_FIELD)))]


def _signing_rows(name: str, data: bytes, time: Timer) -> list[Row]:
    return (_hmac_rows(name, data, time) + _pynacl_rows(name, data, time)
            + _cryptography_rows(name, data, time))


def measure(number: int, repeat: int) -> list[Row]:
    """Every row (see the module docstring)."""
    def time(call: Callable[[], object]) -> float:
        return best_us(call, number, repeat)

    command = sign_message(_command(), Signer(SEED))
    relay = agent_cv.relay_message(command, RELAYER, np.zeros(3), command.header.stamp, None)
    heartbeat = _heartbeat()
    messages: list[tuple[str, object, tuple[str, ...]]] = [
        ("VirtualLeaderCommand", command, ("signature",)),
        ("GroundStationStatus", heartbeat, ("signature",)),
        ("CommandRelay", relay, (RELAYER_SIGNATURE_FIELD,))]
    rows = []
    for name, message, exclude in messages:
        def encode(name: str = name, message: object = message,
                   exclude: tuple[str, ...] = exclude) -> bytes:
            return canonical_bytes(name, message_encoding(message, exclude))

        def by_tree(name: str = name, message: object = message,
                    exclude: tuple[str, ...] = exclude) -> bytes:
            return canonical_bytes(name, message_tree(message, exclude))

        data = encode()
        rows.append(Row(f"{name}: encode ({len(data)} bytes)", time(encode)))
        rows.append(Row(f"{name}: encode by message_tree", time(by_tree)))
        rows += _signing_rows(name, data, time)
    return rows + _agent_rows(time)


def table(rows: list[Row]) -> str:
    """The figures as a small text table."""
    lines = [f"{'operation, per message':<52} {'µs':>8}", "-" * 61]
    lines += [f"{r.name:<52} {'not installed' if r.us is None else f'{r.us:8.2f}':>8}"
              for r in rows]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    return micro_main(argv, "qf_bench.signing",
                      "µs per message of the signed messages' encoding, sign and verify", 2000,
                      lambda number, repeat: table(measure(number, repeat)))


if __name__ == "__main__":
    raise SystemExit(main())
