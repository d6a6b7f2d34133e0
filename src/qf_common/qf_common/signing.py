"""Authenticated commands and heartbeats: keys, canonical encoding, HMAC, replay window.

DDS security (SROS2) is not available with the Fast DDS of the PyPI wheels, so
qf signs at the application level, as MAVLink 2 message signing does
(docs/security.md has the threat model):

Keys
    One secret key per formation and run, :data:`KEY_BYTES` random bytes, written
    by the run's set-up as hexadecimal into a file of mode 0600 in a folder of
    mode 0700 (:func:`write_run_keys`). The agents of formation F hold key F; the
    station of formation F holds key F and its hot-standby peer's key.
Signature
    ``HMAC-SHA256(key, encoding)`` where the encoding (:func:`canonical_bytes`) is
    a domain tag (:data:`DOMAIN`, the message type's name) followed by every field
    of the message but ``signature`` itself, in the order of the ``.msg``, each as
    its name and a typed, length-prefixed value. The fields are read from the
    message type (:func:`message_tree`, rosidl's ``get_fields_and_field_types``),
    so a field added to the ``.msg`` later is signed without anyone remembering to.
    A signature of all zero bytes means *unsigned*.
Replay window
    :class:`ReplayWindow`, one per channel (an agent's uplink, each relayer, a
    station's peer): a message is refused when its stamp, mapped to the
    receiver's clock by the offset estimated for its station
    (:class:`~qf_common.clock_offset.ClockOffsets`: hosts' clocks differ), is more
    than ``window`` seconds from the receiver's clock; per station, within the station's current
    session, when its ``seq`` is not above the newest accepted; and when it is of a
    session the station has left. A new session (a restarted station draws a new
    random one) is accepted when it is stamped after the newest accepted message of
    that station, so a ``seq`` counted before the restart cannot lock it out.

This module does not import rclpy. Times are seconds on the receiver's clock.
"""

from __future__ import annotations

import hashlib
import hmac
import math
import os
import secrets
import struct
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final, TypeAlias

from .clock_offset import ClockOffsets
from .vocabulary import Refusal

__all__ = [
    "DOMAIN",
    "KEY_BYTES",
    "SIGNATURE_BYTES",
    "SIGNATURE_FIELD",
    "Claim",
    "Gate",
    "KeyFileError",
    "ReplayWindow",
    "Signed",
    "Tree",
    "UNSIGNED",
    "canonical_bytes",
    "check_signature",
    "key_file_name",
    "message_tree",
    "new_key",
    "new_session",
    "node_key",
    "read_key",
    "sign",
    "sign_message",
    "signed",
    "write_key",
    "write_run_keys",
]

KEY_BYTES: Final = 32
"""Length of a formation key [bytes] (the HMAC-SHA256 block is 64, the digest 32)."""
SIGNATURE_BYTES: Final = 32
"""Length of a signature [bytes]: an HMAC-SHA256 digest."""
SIGNATURE_FIELD: Final = "signature"
"""The one field a signed message leaves out of its encoding."""
DOMAIN: Final = b"qf-signing-v1\x00"
"""First bytes of every encoding: a signature of another scheme or version never verifies."""
UNSIGNED: Final = bytes(SIGNATURE_BYTES)
"""The signature of an unsigned message: all zero."""
LOG_PERIOD: Final = 1.0
"""[s] at most one log line per refusal reason and period (:meth:`Gate.should_log`)."""

Leaf: TypeAlias = bool | int | float | str | bytes
Tree: TypeAlias = "Leaf | Sequence[Tree] | Mapping[str, Tree]"
"""What :func:`canonical_bytes` encodes: a message as nested name -> value mappings."""


class KeyFileError(ValueError):
    """A key file is missing, unreadable, too open or not a key; the message says which."""


# -- encoding ----------------------------------------------------------------------------


def message_tree(message: Any, exclude: Iterable[str] = (SIGNATURE_FIELD,)) -> dict[str, Tree]:
    """Every field of a ROS message as a nested mapping, in the order of its ``.msg``.

    Nested messages become mappings, arrays and sequences lists of plain Python
    values (numpy and ``array.array`` are unpacked). Only top-level ``exclude``
    fields are left out.

    :param message: an instance of a rosidl-generated message class.
    :param exclude: top-level field names to leave out (the signature).
    """
    skip = set(exclude)
    return {name: _value(getattr(message, name))
            for name in message.get_fields_and_field_types() if name not in skip}


def _value(value: Any) -> Tree:
    if hasattr(value, "get_fields_and_field_types"):
        return message_tree(value, ())
    if isinstance(value, (bool, int, float, str, bytes)):
        return value
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return _value(value.tolist())
    return [_value(v) for v in value]


def _encode(value: Tree, out: list[bytes]) -> None:
    if isinstance(value, bool):  # before int: bool is an int
        out.append(b"?" + (b"\x01" if value else b"\x00"))
    elif isinstance(value, int):
        out.append(b"i" + value.to_bytes(9, "big", signed=True))  # uint64 and int64
    elif isinstance(value, float):
        out.append(b"d" + struct.pack(">d", value))
    elif isinstance(value, str):
        data = value.encode("utf-8")
        out.append(b"s" + struct.pack(">I", len(data)) + data)
    elif isinstance(value, bytes):
        out.append(b"b" + struct.pack(">I", len(value)) + value)
    elif isinstance(value, Mapping):
        out.append(b"m" + struct.pack(">I", len(value)))
        for name, item in value.items():
            _encode(str(name), out)
            _encode(item, out)
    else:
        items = list(value)
        out.append(b"l" + struct.pack(">I", len(items)))
        for item in items:
            _encode(item, out)


def canonical_bytes(kind: str, fields: Mapping[str, Tree]) -> bytes:
    """The bytes a signature covers: :data:`DOMAIN`, ``kind``, then ``fields``.

    Every value is tagged with its type and strings, byte strings and collections
    are length-prefixed, so two different trees never give the same bytes.

    :param kind: the message type's name (``VirtualLeaderCommand``), so that the
        signature of one type is never valid for another.
    :param fields: the message as :func:`message_tree` gives it.
    """
    out = [DOMAIN]
    _encode(kind, out)
    _encode(fields, out)
    return b"".join(out)


def sign(key: bytes, kind: str, fields: Mapping[str, Tree]) -> bytes:
    """HMAC-SHA256 of :func:`canonical_bytes` with ``key`` (:data:`SIGNATURE_BYTES`)."""
    return hmac.new(key, canonical_bytes(kind, fields), hashlib.sha256).digest()


def check_signature(key: bytes, kind: str, fields: Mapping[str, Tree],
                    signature: bytes) -> Refusal | None:
    """None when ``signature`` is the one of ``fields`` under ``key``, else why not.

    :return: :attr:`Refusal.UNSIGNED` for an all-zero signature,
        :attr:`Refusal.BAD_SIGNATURE` for any other mismatch (compared in constant time).
    """
    signature = bytes(signature)
    if signature == UNSIGNED:
        return Refusal.UNSIGNED
    if not hmac.compare_digest(signature, sign(key, kind, fields)):
        return Refusal.BAD_SIGNATURE
    return None


# -- keys and sessions -------------------------------------------------------------------


def new_key() -> bytes:
    """A fresh random formation key (:data:`KEY_BYTES` bytes from :mod:`secrets`)."""
    return secrets.token_bytes(KEY_BYTES)


def new_session() -> int:
    """A random session id for a station start: 64 bits, never 0."""
    return secrets.randbits(64) or 1


def key_file_name(formation: int) -> str:
    """``formation{F}.key``."""
    return f"formation{formation}.key"


def write_key(path: Path, key: bytes) -> None:
    """Write ``key`` as hexadecimal into a new file of mode 0600.

    :raises FileExistsError: when ``path`` exists (a key is never overwritten).
    """
    if len(key) != KEY_BYTES:
        raise KeyFileError(f"key: expected {KEY_BYTES} bytes but found {len(key)}")
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w", encoding="ascii") as out:
        out.write(key.hex() + "\n")


def write_run_keys(folder: Path, formations: Iterable[int]) -> dict[int, Path]:
    """Create ``folder`` (mode 0700) with a new key per formation; return formation -> file.

    :raises FileExistsError: when ``folder`` exists already (keys belong to one run).
    """
    folder.mkdir(mode=0o700, parents=False, exist_ok=False)
    folder.chmod(0o700)  # mkdir's mode is masked by the umask
    files = {}
    for formation in formations:
        files[formation] = folder / key_file_name(formation)
        write_key(files[formation], new_key())
    return files


def read_key(path: str | Path) -> bytes:
    """The key in a file written by :func:`write_key`.

    :raises KeyFileError: naming the file when it is missing or unreadable, readable by
        group or others, or not :data:`KEY_BYTES` bytes of hexadecimal.
    """
    path = Path(path)
    try:
        mode = path.stat().st_mode
        text = path.read_text(encoding="ascii").strip()
    except (OSError, UnicodeDecodeError) as error:
        raise KeyFileError(f"key file {path}: cannot be read ({error})") from None
    if mode & 0o077:
        raise KeyFileError(f"key file {path}: expected mode 0600 (owner only) but found "
                        f"{mode & 0o777:04o}")
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise KeyFileError(
            f"key file {path}: expected {2 * KEY_BYTES} hexadecimal digits") from None
    if len(key) != KEY_BYTES:
        raise KeyFileError(f"key file {path}: expected {KEY_BYTES} bytes but found {len(key)}")
    return key


# -- replay window -----------------------------------------------------------------------


@dataclass(frozen=True)
class Claim:
    """What a signed message says about its origin and order.

    :param station: issuing station, e.g. ``formation1/ground_station``.
    :param session: the station's session id (random per start).
    :param seq: sequence number within the session.
    :param stamp: when it was issued [s; issuer's clock, the shared ROS clock].
    """

    station: str
    session: int
    seq: int
    stamp: float


@dataclass
class _Station:
    session: int
    seq: int
    stamp: float  # newest accepted stamp of the station [s]
    left: set[int] = field(default_factory=set)  # sessions the station has left


class ReplayWindow:
    """Which signed messages of one channel are new (see the module docstring).

    :param window: largest accepted ``|now - stamp|`` [s].
    :raises ValueError: when ``window`` is not a finite number > 0.
    """

    def __init__(self, window: float) -> None:
        if not (math.isfinite(window) and window > 0.0):
            raise ValueError(f"signature window: expected a number > 0 but found {window!r}")
        self.window = window
        self._stations: dict[str, _Station] = {}

    def admit(self, claim: Claim, now: float) -> Refusal | None:
        """Accept ``claim`` (and remember it) or say why not.

        :param claim: the message's origin and order; its signature already verified.
        :param now: arrival time [s; receiver's clock].
        :return: None when accepted, :attr:`Refusal.OUT_OF_WINDOW` or
            :attr:`Refusal.REPLAYED`.
        """
        if not (math.isfinite(claim.stamp) and abs(now - claim.stamp) <= self.window):
            return Refusal.OUT_OF_WINDOW
        known = self._stations.get(claim.station)
        if known is None:
            self._stations[claim.station] = _Station(claim.session, claim.seq, claim.stamp)
            return None
        if claim.session == known.session:
            if claim.seq <= known.seq:
                return Refusal.REPLAYED
        elif claim.session in known.left or claim.stamp <= known.stamp:
            return Refusal.REPLAYED  # an old session, or not after what was accepted
        else:
            known.left.add(known.session)
            known.session = claim.session
        known.seq, known.stamp = claim.seq, max(known.stamp, claim.stamp)
        return None


@dataclass(frozen=True)
class Signed:
    """A received message, ready for :meth:`Gate.admit`.

    :param kind: its type's name (see :func:`canonical_bytes`).
    :param fields: every field but the signature (:func:`message_tree`).
    :param signature: the signature it carries.
    :param claim: its origin and order.
    """

    kind: str
    fields: Mapping[str, Tree]
    signature: bytes
    claim: Claim


def signed(message: Any, claim: Claim) -> Signed:
    """The :class:`Signed` view of a ROS message with a ``signature`` field."""
    signature = _value(getattr(message, SIGNATURE_FIELD))
    return Signed(type(message).__name__, message_tree(message),
                  bytes(signature), claim)  # type: ignore[arg-type]


def sign_message(message: Any, key: bytes | None) -> Any:
    """Set the ``signature`` of ``message`` (in place) under ``key``; return it.

    With ``key`` None (signing off) the signature stays all zero: unsigned.
    """
    if key is not None:
        setattr(message, SIGNATURE_FIELD,
                list(sign(key, type(message).__name__, message_tree(message))))
    return message


def node_key(key_file: str, enabled: bool, who: str) -> bytes | None:
    """The key a node signs or checks with; None when signing is off.

    :param key_file: the node's key file parameter.
    :param enabled: the node's ``signing`` parameter.
    :param who: the node, for the message.
    :raises KeyFileError: when signing is on and no key file is given or it cannot be
        read; the message names the parameters that fix it.
    """
    if not enabled:
        return None
    if not key_file:
        raise KeyFileError(
            f"{who}: no key file given, and commands are signed by default: pass the "
            "formation key (run_mission.py does), or signing:=false to run unsigned")
    return read_key(key_file)


MAX_CLOCK_OFFSET: Final = 5.0
"""[s] a station's clock further than this from the receiver's is not learnt (a fault)."""
OFFSET_HORIZON: Final = 10.0
"""[s] the clock offset of a station is the least ``arrival - stamp`` of this long."""


class Gate:
    """Signature check, clock offsets, replay windows per channel and refusal counts.

    Every message whose signature checks out (every message, with signing off)
    teaches :attr:`clocks` the offset of its station's clock; the replay window
    then judges its stamp mapped to the receiver's clock, and so should every
    other check of the message's age (:meth:`local`).

    :param key: the key messages must be signed with; None: signing is off and every
        message is let through unchecked (``signing: false``).
    :param window: the replay window [s] (:class:`ReplayWindow`).
    """

    def __init__(self, key: bytes | None, window: float) -> None:
        self.key, self.window = key, window
        self.clocks = ClockOffsets(MAX_CLOCK_OFFSET, OFFSET_HORIZON)
        ReplayWindow(window)  # checks the window now, not at the first message
        self._channels: dict[object, ReplayWindow] = {}
        self.counts: dict[Refusal, int] = dict.fromkeys(Refusal, 0)
        self._logged: dict[Refusal, float] = {}
        self._unlogged: dict[Refusal, int] = dict.fromkeys(Refusal, 0)
        self._claimed: dict[Refusal, tuple[str, object]] = {}  # latest (station, channel)

    @property
    def enabled(self) -> bool:
        """True when messages are checked."""
        return self.key is not None

    def admit(self, message: Signed, now: float, channel: object) -> Refusal | None:
        """Check one message; count it when refused.

        :param message: the received message.
        :param now: arrival time [s; receiver's clock].
        :param channel: where it came from (uplink, a relayer, a peer): each channel
            has its own replay window, since one command arrives on several.
        :return: None when accepted, else the reason.
        """
        claim = message.claim
        refusal = (None if self.key is None else
                   check_signature(self.key, message.kind, message.fields, message.signature))
        if refusal is None:
            self.clocks.hear(claim.station, claim.stamp, now)
            if self.key is None:
                return None
            window = self._channels.get(channel)
            if window is None:
                window = self._channels[channel] = ReplayWindow(self.window)
            stamp = self.local(claim.station, claim.stamp)
            refusal = window.admit(Claim(claim.station, claim.session, claim.seq, stamp), now)
        if refusal is not None:
            self.counts[refusal] += 1
            self._unlogged[refusal] += 1
            self._claimed[refusal] = (message.claim.station, channel)
        return refusal

    def local(self, station: str, stamp: float) -> float:
        """``stamp`` of ``station`` on the receiver's clock [s]: plus its estimated offset."""
        return self.clocks.local(station, stamp)

    def should_log(self, refusal: Refusal, now: float) -> int:
        """How many refusals for ``refusal`` to report in a log line now; 0: none yet.

        At most one line per reason every :data:`LOG_PERIOD` seconds; the number
        counts the refusals since the previous line of that reason.
        """
        last = self._logged.get(refusal)
        if not self._unlogged[refusal] or (last is not None and now - last < LOG_PERIOD):
            return 0
        self._logged[refusal] = now
        count, self._unlogged[refusal] = self._unlogged[refusal], 0
        return count

    def due(self, now: float) -> list[tuple[Refusal, int, str, object]]:
        """The log lines due now: (reason, refusals since its last line, the station the
        latest of them claimed, its channel), by :meth:`should_log`. Called on every
        refusal and periodically, so refusals after a line are reported a period later.
        """
        lines = []
        for refusal in Refusal:
            count = self.should_log(refusal, now)
            if count:
                station, channel = self._claimed[refusal]
                lines.append((refusal, count, station, channel))
        return lines

    @property
    def refused(self) -> int:
        """All refusals so far."""
        return sum(self.counts.values())
