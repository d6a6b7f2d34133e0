"""Authenticated commands, heartbeats and relays: Ed25519 keys, canonical encoding, replay window.

DDS security (SROS2) is not available with the Fast DDS of the PyPI wheels, so
qf signs at the application level, as MAVLink 2 message signing does
(docs/security.md has the threat model):

Keys
    One Ed25519 key pair per *holder* and run: each ground station
    (``formation{F}/ground_station``) and each agent (``quad{i}``). The run's set-up
    (:func:`write_run_keys`) writes every private key, 32 bytes of seed as
    hexadecimal, into a file of its own of mode 0600 in a folder of mode 0700, and
    every public key into the folder's ``public/`` (:class:`RunKeys`). A node is
    given the path of its own private key and the public folder, and reads from it
    only the public keys of those it trusts (:func:`node_keys`): an agent its
    station's, its hot-standby peer station's and its relay neighbours'; a station
    its peer's. Nobody holds a private key but its owner, so a captured agent signs
    as itself only.
Signature
    Ed25519 (RFC 8032, libsodium through PyNaCl) over the encoding
    :func:`canonical_bytes`: a domain tag (:data:`DOMAIN`), the message type's name,
    then every field of the message but the signature being made, in the order of
    the ``.msg``, each as its name and a typed, length-prefixed value. The fields are
    read from the message type (:func:`message_tree`, rosidl's
    ``get_fields_and_field_types``), so a field added to the ``.msg`` later is signed
    without anyone remembering to. A signature of all zero bytes means *unsigned*.
    A relay carries the station's command verbatim, its station signature
    included, and the relayer's own signature (``relayer_signature``) over every
    other field of the relay: ``relayed_by`` and ``relayer_position`` are the
    relayer's word, bound to the command it passes on.
Replay window
    :class:`ReplayWindow`, one per channel (an agent's uplink, each relayer, a
    station's peer): a message is refused when its stamp, mapped to the
    receiver's clock by the offset estimated for its station
    (:class:`~qf_core.clock_offset.ClockOffsets`: hosts' clocks differ), is more
    than ``window`` seconds from the receiver's clock; per station, within the station's current
    session, when its ``seq`` is not above the newest accepted; and when it is of a
    session the station has left. A new session (a restarted station draws a new
    random one) is accepted when it is stamped after the newest accepted message of
    that station, so a ``seq`` counted before the restart cannot lock it out.

The signature algorithm was chosen by its measured cost
(``python -m qf_bench.signing``, docs/performance.md). This module does not
import rclpy. Times are seconds on the receiver's clock.
"""

from __future__ import annotations

import math
import os
import secrets
import struct
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final, TypeAlias

from nacl.exceptions import BadSignatureError
from nacl.signing import SigningKey, VerifyKey

from .clock_offset import ClockOffsets
from .vocabulary import Refusal

__all__ = [
    "DOMAIN",
    "Encoding",
    "KEY_BYTES",
    "PUBLIC_FOLDER",
    "RELAYER_SIGNATURE_FIELD",
    "SIGNATURE_BYTES",
    "SIGNATURE_FIELD",
    "Claim",
    "Gate",
    "KeyFileError",
    "Keyring",
    "ReplayWindow",
    "RunKeys",
    "Sealed",
    "Signed",
    "Signer",
    "Tree",
    "UNSIGNED",
    "agent_holder",
    "canonical_bytes",
    "message_encoding",
    "message_tree",
    "new_session",
    "node_keys",
    "read_public_key",
    "read_signer",
    "sealed",
    "sign_message",
    "signed",
    "write_key_pair",
    "write_run_keys",
]

KEY_BYTES: Final = 32
"""Length of an Ed25519 private key's seed and of a public key [bytes]."""
SIGNATURE_BYTES: Final = 64
"""Length of an Ed25519 signature [bytes]."""
SIGNATURE_FIELD: Final = "signature"
"""The field of a station's signature (commands, heartbeats)."""
RELAYER_SIGNATURE_FIELD: Final = "relayer_signature"
"""The field of a relayer's signature (CommandRelay)."""
DOMAIN: Final = b"qf-signing-v2\x00"
"""First bytes of every encoding: a signature of another scheme or version never verifies
(v1 was the HMAC of one formation key)."""
UNSIGNED: Final = bytes(SIGNATURE_BYTES)
"""The signature of an unsigned message: all zero."""
PUBLIC_FOLDER: Final = "public"
"""Sub-folder of a run's key folder with every holder's public key."""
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


_PACK_I = struct.Struct(">I").pack
_PACK_D = struct.Struct(">d").pack


def _encode(value: Tree, out: list[bytes]) -> None:
    if isinstance(value, bool):  # before int: bool is an int
        _boolean(value, out)
    elif isinstance(value, int):
        _integer(value, out)  # uint64 and int64
    elif isinstance(value, float):
        _real(value, out)
    elif isinstance(value, str):
        _text(value, out)
    elif isinstance(value, bytes):
        out.append(b"b" + _PACK_I(len(value)) + value)
    elif isinstance(value, Mapping):
        out.append(b"m" + _PACK_I(len(value)))
        for name, item in value.items():
            _text(str(name), out)
            _encode(item, out)
    else:
        items = list(value)
        out.append(b"l" + _PACK_I(len(items)))
        for item in items:
            _encode(item, out)


def _integer(value: int, out: list[bytes]) -> None:
    out.append(b"i" + value.to_bytes(9, "big", signed=True))


def _real(value: float, out: list[bytes]) -> None:
    out.append(b"d" + _PACK_D(value))


def _boolean(value: bool, out: list[bytes]) -> None:
    out.append(b"?\x01" if value else b"?\x00")


def _text(value: str, out: list[bytes]) -> None:
    data = value.encode("utf-8")
    out.append(b"s" + _PACK_I(len(data)) + data)


def canonical_bytes(kind: str, fields: Mapping[str, Tree] | Encoding) -> bytes:
    """The bytes a signature covers: :data:`DOMAIN`, ``kind``, then ``fields``.

    Every value is tagged with its type and strings, byte strings and collections
    are length-prefixed, so two different trees never give the same bytes.

    :param kind: the message type's name (``VirtualLeaderCommand``), so that the
        signature of one type is never valid for another.
    :param fields: the message as :func:`message_tree` gives it, or already encoded
        (:func:`message_encoding`).
    """
    out = [DOMAIN]
    _encode(kind, out)
    if isinstance(fields, Encoding):
        out.append(fields)
    else:
        _encode(fields, out)
    return b"".join(out)


class Encoding(bytes):
    """A message's fields already encoded as :func:`_encode` encodes their mapping:
    what :func:`message_encoding` gives, accepted by :func:`canonical_bytes` as is."""


def message_encoding(message: Any, exclude: Iterable[str] = (SIGNATURE_FIELD,)) -> Encoding:
    """``message_tree(message, exclude)`` encoded, byte for byte, without building the tree.

    The signed messages are encoded on every send and receive; walking them field by
    field through :func:`message_tree` cost 85-144 µs per message (bench/signing).
    Here each message type's fields are compiled once into encoders of their declared
    types (:func:`_fields_encoder`), a field type it does not know falling back to
    :func:`_value` and :func:`_encode`. ``test_signing`` checks the bytes are equal.
    """
    out: list[bytes] = []
    _fields_encoder(type(message), tuple(exclude))(message, out)
    return Encoding(b"".join(out))


_INTEGERS: Final = frozenset({"int8", "uint8", "int16", "uint16", "int32", "uint32",
                              "int64", "uint64", "char"})
_FLOATS: Final = frozenset({"float", "double", "float32", "float64", "long double"})
_SMALL_INTS: Final = tuple(b"i" + n.to_bytes(9, "big", signed=True) for n in range(256))
_Put: TypeAlias = "Callable[[Any, list[bytes]], None]"
_COMPILED: dict[tuple[type, tuple[str, ...]], _Put] = {}


def _fields_encoder(message_type: type, exclude: tuple[str, ...]) -> _Put:
    """The encoder of ``message_type``'s fields but ``exclude``, as a mapping (cached)."""
    key = (message_type, exclude)
    put = _COMPILED.get(key)
    if put is None:
        fields = [(name, _label(name), _typed(kind))
                  for name, kind in message_type.get_fields_and_field_types().items()  # type: ignore[attr-defined]
                  if name not in exclude]
        head = b"m" + _PACK_I(len(fields))

        def put(message: Any, out: list[bytes]) -> None:
            out.append(head)
            for name, label, value in fields:
                out.append(label)
                value(getattr(message, name), out)

        _COMPILED[key] = put
    return put


def _label(name: str) -> bytes:
    """A field's name as :func:`_encode` writes a mapping's key."""
    out: list[bytes] = []
    _text(name, out)
    return out[0]


def _typed(kind: str) -> _Put:
    """The encoder of a field declared ``kind`` (rosidl's ``get_fields_and_field_types``)."""
    element = kind[len("sequence<"):-1].split(",")[0] if kind.startswith("sequence<") else (
        kind[:kind.index("[")] if kind.endswith("]") else None)
    if element is None:
        return _scalar(kind)
    if element == "uint8":
        return _bytes_like
    one = _scalar(element)

    def many(value: Any, out: list[bytes]) -> None:
        items = value.tolist() if hasattr(value, "tolist") else list(value)
        out.append(b"l" + _PACK_I(len(items)))
        for item in items:
            one(item, out)

    return many


def _scalar(kind: str) -> _Put:
    if kind in _INTEGERS:
        return _integer
    if kind in _FLOATS:
        return _real
    if kind == "boolean":
        return _boolean
    if kind.startswith("string") or kind.startswith("wstring"):
        return _text
    if "/" in kind:
        return _nested
    return _any


def _bytes_like(value: Any, out: list[bytes]) -> None:  # uint8 arrays: signatures
    items = value.tolist() if hasattr(value, "tolist") else list(value)
    out.append(b"l" + _PACK_I(len(items)))
    out.extend(map(_SMALL_INTS.__getitem__, items))


def _nested(value: Any, out: list[bytes]) -> None:
    _fields_encoder(type(value), ())(value, out)


def _any(value: Any, out: list[bytes]) -> None:
    _encode(_value(value), out)


class Signer:
    """The private key of one holder: signs what it sends.

    :param seed: the Ed25519 private key's seed, :data:`KEY_BYTES` bytes.
    :raises KeyFileError: when ``seed`` is not :data:`KEY_BYTES` bytes.
    """

    def __init__(self, seed: bytes) -> None:
        if len(seed) != KEY_BYTES:
            raise KeyFileError(f"private key: expected {KEY_BYTES} bytes but found {len(seed)}")
        self._key = SigningKey(seed)
        self.public_key = bytes(self._key.verify_key)
        """The matching public key, :data:`KEY_BYTES` bytes."""

    @classmethod
    def generate(cls) -> Signer:
        """A fresh random key (seed from :mod:`secrets`)."""
        return cls(secrets.token_bytes(KEY_BYTES))

    def sign(self, kind: str, fields: Mapping[str, Tree] | Encoding) -> bytes:
        """The Ed25519 signature of :func:`canonical_bytes` (:data:`SIGNATURE_BYTES`)."""
        return self._key.sign(canonical_bytes(kind, fields)).signature


class Keyring:
    """The public keys a receiver trusts, by holder name; checks signatures with them.

    :param keys: holder (``formation1/ground_station``, ``quad3``) -> public key.
    :raises KeyFileError: naming the holder whose key is not :data:`KEY_BYTES` bytes.
    """

    def __init__(self, keys: Mapping[str, bytes]) -> None:
        self._keys: dict[str, VerifyKey] = {}
        for holder, key in keys.items():
            if len(key) != KEY_BYTES:
                raise KeyFileError(f"public key of {holder}: expected {KEY_BYTES} bytes but "
                                   f"found {len(key)}")
            self._keys[holder] = VerifyKey(key)

    @property
    def holders(self) -> frozenset[str]:
        """Whose signatures this keyring can check."""
        return frozenset(self._keys)

    def check(self, signer: str, kind: str, fields: Mapping[str, Tree] | Encoding,
              signature: bytes) -> Refusal | None:
        """None when ``signature`` is ``signer``'s over ``fields``, else why not.

        :param signer: who must have signed: the station the message claims, or
            ``quad{n}`` for a relay by n.
        :return: :attr:`Refusal.UNSIGNED` for an all-zero signature,
            :attr:`Refusal.BAD_SIGNATURE` when it does not verify with ``signer``'s
            public key, or the keyring has none for ``signer`` (who is then not trusted).
        """
        signature = bytes(signature)
        if signature == UNSIGNED:
            return Refusal.UNSIGNED
        key = self._keys.get(signer)
        if key is None or len(signature) != SIGNATURE_BYTES:
            return Refusal.BAD_SIGNATURE
        try:
            key.verify(canonical_bytes(kind, fields), signature)
        except BadSignatureError:
            return Refusal.BAD_SIGNATURE
        return None


# -- keys and sessions -------------------------------------------------------------------


def new_session() -> int:
    """A random session id for a station start: 64 bits, never 0."""
    return secrets.randbits(64) or 1


def agent_holder(agent: int) -> str:
    """The holder name of quadcopter ``agent``'s key pair: ``quad{i}``."""
    return f"quad{agent}"


def _stem(holder: str) -> str:
    # a station's holder name is its node name, formation1/ground_station
    return holder.replace("/", "_")


def _write_hex(path: Path, data: bytes, mode: int) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, mode)
    with os.fdopen(fd, "w", encoding="ascii") as out:
        out.write(data.hex() + "\n")


@dataclass(frozen=True)
class RunKeys:
    """Where a run's keys are: ``folder/<holder>.key`` (private, 0600) and
    ``folder/public/<holder>.pub``; ``/`` of a holder's name is written ``_``.

    :param folder: the run's key folder (mode 0700).
    """

    folder: Path

    def private(self, holder: str) -> Path:
        """The private key file of ``holder``: only that holder's node is given it."""
        return self.folder / f"{_stem(holder)}.key"

    @property
    def public(self) -> Path:
        """The folder of every holder's public key, given to every node."""
        return self.folder / PUBLIC_FOLDER

    def public_key(self, holder: str) -> Path:
        """The public key file of ``holder``."""
        return self.public / f"{_stem(holder)}.pub"


def write_key_pair(keys: RunKeys, holder: str) -> Path:
    """A new key pair for ``holder`` into ``keys``; return the private key's file.

    Also for a quadcopter taken into a running mission (``qf_fleet.py add-quad``).

    :raises FileExistsError: when ``holder`` has a key already (a key is never overwritten).
    """
    seed = secrets.token_bytes(KEY_BYTES)
    private = keys.private(holder)
    _write_hex(private, seed, 0o600)
    _write_hex(keys.public_key(holder), Signer(seed).public_key, 0o644)
    return private


def write_run_keys(folder: Path, holders: Iterable[str]) -> RunKeys:
    """Create ``folder`` (mode 0700) with a new key pair per holder.

    :param holders: station node names and ``quad{i}`` (:func:`agent_holder`).
    :raises FileExistsError: when ``folder`` exists already (keys belong to one run).
    """
    folder.mkdir(mode=0o700, parents=False, exist_ok=False)
    folder.chmod(0o700)  # mkdir's mode is masked by the umask
    keys = RunKeys(folder)
    keys.public.mkdir(mode=0o755)
    keys.public.chmod(0o755)
    for holder in holders:
        write_key_pair(keys, holder)
    return keys


def _read_hex(path: Path, what: str, forbidden: int, allowed: str) -> bytes:
    try:
        mode = path.stat().st_mode
        text = path.read_text(encoding="ascii").strip()
    except (OSError, UnicodeDecodeError) as error:
        raise KeyFileError(f"{what} {path}: cannot be read ({error})") from None
    if mode & forbidden:
        raise KeyFileError(f"{what} {path}: expected mode {allowed} but found "
                           f"{mode & 0o777:04o}")
    try:
        data = bytes.fromhex(text)
    except ValueError:
        raise KeyFileError(
            f"{what} {path}: expected {2 * KEY_BYTES} hexadecimal digits") from None
    if len(data) != KEY_BYTES:
        raise KeyFileError(f"{what} {path}: expected {KEY_BYTES} bytes but found {len(data)}")
    return data


def read_signer(path: str | Path) -> Signer:
    """The private key in a file written by :func:`write_key_pair`.

    :raises KeyFileError: naming the file when it is missing or unreadable, readable or
        writable by group or others, or not :data:`KEY_BYTES` bytes of hexadecimal.
    """
    return Signer(_read_hex(Path(path), "private key file", 0o077, "0600 (owner only)"))


def read_public_key(path: str | Path) -> bytes:
    """The public key in a file written by :func:`write_key_pair`.

    :raises KeyFileError: naming the file when it is missing or unreadable, writable by
        group or others (anyone could put their own key there), or not a key.
    """
    return _read_hex(Path(path), "public key file", 0o022, "0644 (owner writes)")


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
class Sealed:
    """A received message's signature and what it covers, for :meth:`Gate.verify`.

    :param signer: who must have signed it (a station's node name, ``quad{n}``).
    :param kind: its type's name (see :func:`canonical_bytes`).
    :param fields: every field but the signature (:func:`message_tree`).
    :param signature: the signature it carries.
    """

    signer: str
    kind: str
    fields: Mapping[str, Tree] | Encoding
    signature: bytes


@dataclass(frozen=True)
class Signed(Sealed):
    """A received station message, ready for :meth:`Gate.admit`: signed by the station
    its claim names.

    :param claim: its origin and order.
    """

    claim: Claim


def sealed(message: Any, signer: str, signature_field: str = SIGNATURE_FIELD) -> Sealed:
    """The :class:`Sealed` view of a ROS message signed in ``signature_field`` by ``signer``."""
    signature = _value(getattr(message, signature_field))
    return Sealed(signer, type(message).__name__, message_encoding(message, (signature_field,)),
                  bytes(signature))  # type: ignore[arg-type]


def signed(message: Any, claim: Claim) -> Signed:
    """The :class:`Signed` view of a station's ROS message with a ``signature`` field."""
    seal = sealed(message, claim.station)
    return Signed(seal.signer, seal.kind, seal.fields, seal.signature, claim)


def sign_message(message: Any, signer: Signer | None,
                 signature_field: str = SIGNATURE_FIELD) -> Any:
    """Set ``signature_field`` of ``message`` (in place) with ``signer``'s key; return it.

    The signature covers every other field, nested messages and their own signatures
    included. With ``signer`` None (signing off) it stays all zero: unsigned.
    """
    if signer is not None:
        setattr(message, signature_field, list(signer.sign(
            type(message).__name__, message_encoding(message, (signature_field,)))))
    return message


def node_keys(key_file: str, public_keys: str, trusted: Iterable[str], enabled: bool,
              who: str) -> tuple[Signer, Keyring] | None:
    """The private key a node signs with and the public keys it checks with; None when
    signing is off.

    :param key_file: the node's own private key file (parameter ``key_file``).
    :param public_keys: the run's public key folder (parameter ``public_keys``).
    :param trusted: the holders whose messages the node accepts.
    :param enabled: the node's ``signing`` parameter.
    :param who: the node, for the message.
    :raises KeyFileError: when signing is on and a file is not given or cannot be read;
        the message names the parameter or the file that fixes it.
    """
    if not enabled:
        return None
    for name, value in (("key_file", key_file), ("public_keys", public_keys)):
        if not value:
            raise KeyFileError(
                f"{who}: no {name} given, and messages are signed by default: pass its "
                "own private key file and the run's public key folder (run_mission.py "
                "does), or signing:=false to run unsigned")
    folder = Path(public_keys)
    return read_signer(key_file), Keyring(
        {holder: read_public_key(folder / f"{_stem(holder)}.pub") for holder in trusted})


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

    :param keyring: the public keys of those whose messages are accepted; None: signing
        is off and every message is let through unchecked (``signing: false``).
    :param window: the replay window [s] (:class:`ReplayWindow`).
    """

    def __init__(self, keyring: Keyring | None, window: float) -> None:
        self.keyring, self.window = keyring, window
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
        return self.keyring is not None

    def verify(self, message: Sealed, channel: object) -> Refusal | None:
        """Check a signature only (a relay's own, by its relayer); count it when refused.

        :param channel: where it came from, for the log line (a relayer's number).
        :return: None when it verifies (or signing is off), else the reason.
        """
        if self.keyring is None:
            return None
        refusal = self.keyring.check(message.signer, message.kind, message.fields,
                                     message.signature)
        if refusal is not None:
            self._count(refusal, message.signer, channel)
        return refusal

    def admit(self, message: Signed, now: float, channel: object,
              relay: Sealed | None = None) -> Refusal | None:
        """Check one message; count it when refused.

        :param message: the received message.
        :param now: arrival time [s; receiver's clock].
        :param channel: where it came from (uplink, a relayer, a peer): each channel
            has its own replay window, since one command arrives on several.
        :param relay: the relay ``message`` came in: its relayer's own signature is
            checked first (:meth:`verify`).
        :return: None when accepted, else the reason.
        """
        if relay is not None and (refusal := self.verify(relay, channel)) is not None:
            return refusal
        claim = message.claim
        refusal = (None if self.keyring is None else self.keyring.check(
            claim.station, message.kind, message.fields, message.signature))
        if refusal is None:
            self.clocks.hear(claim.station, claim.stamp, now)
            if self.keyring is None:
                return None
            window = self._channels.get(channel)
            if window is None:
                window = self._channels[channel] = ReplayWindow(self.window)
            stamp = self.local(claim.station, claim.stamp)
            refusal = window.admit(Claim(claim.station, claim.session, claim.seq, stamp), now)
        if refusal is not None:
            self._count(refusal, claim.station, channel)
        return refusal

    def _count(self, refusal: Refusal, station: str, channel: object) -> None:
        self.counts[refusal] += 1
        self._unlogged[refusal] += 1
        self._claimed[refusal] = (station, channel)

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
