"""CDR codecs of the two hot messages, with ``struct``: Odometry and ControlInput
(and an encoder of the plants' ``/tf``, a TFMessage of one transform).

``rclpy.serialization.serialize_message`` and ``deserialize_message`` cost tens of
µs per message; these codecs write and read the same bytes in about a µs, for
nodes that publish serialized bytes (``Publisher.publish(bytes)``) and take
them from raw subscriptions (``create_subscription(..., raw=True)``).

Wire format
-----------
What ``serialize_message`` emits under rmw_fastrtps_cpp: the encapsulation
header ``00 01 00 00`` (CDR, little endian; XCDR1), then the fields in
declaration order, each aligned to its own size relative to the first byte
after the header. A string is a uint32 length that counts its terminating NUL,
then the bytes and the NUL.

``nav_msgs/Odometry`` (offsets from the byte after the header)::

    0   int32  header.stamp.sec, uint32 header.stamp.nanosec
    8   string header.frame_id          (uint32 length L1, L1 bytes with the NUL)
    ..  string child_frame_id           (its length aligned to 4)
    ..  float64[85], aligned to 8:
        pose.pose.position x y z, pose.pose.orientation x y z w,
        pose.covariance[36], twist.twist.linear x y z, twist.twist.angular x y z,
        twist.covariance[36]

``qf_interfaces/ControlInput``: the same header, then (aligned to 8) float64
thrust, tau_yaw, tau_pitch, tau_roll.

``tf2_msgs/TFMessage`` of one ``geometry_msgs/TransformStamped``: uint32 1 (the
sequence's count), the header as above from offset 4, string child_frame_id,
then (aligned to 8) float64 translation x y z, rotation x y z w.

Padding bytes are written as zeros (rmw_fastrtps leaves them uninitialised, so
its bytes differ from these in padding only; no reader looks at padding).

Decoding
--------
The decoders accept any bytes and either return the fields or raise
:class:`CdrError` saying what is wrong: too short, an encapsulation header
other than CDR little endian, a string length running past the end, a string
not NUL-terminated, holding a NUL before its end, or not UTF-8. Like Fast CDR,
they read a string of length 0 as empty, ignore the options bytes of the
encapsulation header (bytes 2-3) and bytes after the message (a DDS payload may
be padded to a multiple of 4), and accept any nanosec (the stamp is then
``sec * 10**9 + nanosec``). Stricter than rmw_fastrtps, which reads a string
without its NUL, cuts one at an inner NUL and replaces bytes that are not UTF-8.
:func:`decode_odometry` returns every field; :func:`decode_odometry_motion` skips
the covariances (what a controller needs, a µs cheaper) and accepts the same bytes.

Encoders are plain objects built once per publisher: :class:`OdometryEncoder`
keeps a template of the message and writes the numbers into it (not to be
shared between threads); :class:`ControlEncoder` packs a whole message with one
precompiled ``struct.Struct`` (no shared state).

This module does not import rclpy.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Final, NamedTuple

ENCAPSULATION: Final = b"\x00\x01\x00\x00"
"""CDR little endian (XCDR1), options 0: what ``serialize_message`` writes."""
NS_PER_S: Final = 1_000_000_000
COVARIANCE_SIZE: Final = 36  # row-major 6x6 of (x, y, z, rot x, rot y, rot z)
ODOMETRY_DOUBLES: Final = 3 + 4 + COVARIANCE_SIZE + 3 + 3 + COVARIANCE_SIZE
CONTROL_DOUBLES: Final = 4
_HEADER = len(ENCAPSULATION)  # the CDR body (the origin of alignment) starts here
_SEC_MIN, _SEC_MAX = -(2**31), 2**31 - 1  # builtin_interfaces/Time.sec is int32
_ZERO_COVARIANCE: Final = (0.0,) * COVARIANCE_SIZE

_STAMP = struct.Struct("<iI")
_U32 = struct.Struct("<I")
_POSE = struct.Struct("<7d")  # position x y z, orientation x y z w
_TWIST = struct.Struct("<6d")  # linear x y z, angular x y z
_COVARIANCE = struct.Struct(f"<{COVARIANCE_SIZE}d")
_ODOMETRY_NUMBERS = struct.Struct(f"<{ODOMETRY_DOUBLES}d")
_CONTROL_NUMBERS = struct.Struct(f"<{CONTROL_DOUBLES}d")
# offsets of the numbers from the first double of the Odometry
_TWIST_FROM_POSE = (7 + COVARIANCE_SIZE) * 8
_TWIST_COVARIANCE_FROM_POSE = _TWIST_FROM_POSE + 6 * 8

Vector3 = tuple[float, float, float]
Quaternion = tuple[float, float, float, float]


class CdrError(ValueError):
    """Bytes that are not the CDR of the expected message, or fields that cannot be encoded."""


class OdometryFields(NamedTuple):
    """The fields of a ``nav_msgs/Odometry``, as its CDR carries them."""

    stamp_ns: int
    """header.stamp [ns]: ``sec * 10**9 + nanosec``."""
    frame_id: str
    """header.frame_id: the frame of the pose (``world`` for qf)."""
    child_frame_id: str
    """The frame of the twist (a body frame, REP 105)."""
    position: Vector3
    """pose.pose.position (x, y, z) [m; frame_id]."""
    orientation: Quaternion
    """pose.pose.orientation (x, y, z, w): child frame to frame_id."""
    pose_covariance: tuple[float, ...]
    """pose.covariance, 36 entries, row-major 6x6 [m², rad²]."""
    linear: Vector3
    """twist.twist.linear (x, y, z) [m/s; child_frame_id]."""
    angular: Vector3
    """twist.twist.angular (x, y, z) [rad/s; child_frame_id]."""
    twist_covariance: tuple[float, ...]
    """twist.covariance, 36 entries, row-major 6x6."""


class OdometryMotion(NamedTuple):
    """The stamp, frames, pose and twist of a ``nav_msgs/Odometry``, without covariances."""

    stamp_ns: int
    """header.stamp [ns]: ``sec * 10**9 + nanosec``."""
    frame_id: str
    """header.frame_id: the frame of the pose."""
    child_frame_id: str
    """The frame of the twist."""
    position: Vector3
    """(x, y, z) [m; frame_id]."""
    orientation: Quaternion
    """(x, y, z, w): child frame to frame_id."""
    linear: Vector3
    """(x, y, z) [m/s; child_frame_id]."""
    angular: Vector3
    """(x, y, z) [rad/s; child_frame_id]."""


class ControlFields(NamedTuple):
    """The fields of a ``qf_interfaces/ControlInput`` (eq. 3 of the paper)."""

    stamp_ns: int
    """header.stamp [ns]: when the control was computed (agent clock)."""
    frame_id: str
    """header.frame_id: the body frame of the plant it is addressed to."""
    thrust: float
    """u_1 = u - m g [N]."""
    tau_yaw: float
    """u_2 = tau_psi [rad/s²]."""
    tau_pitch: float
    """u_3 = tau_theta [rad/s²]."""
    tau_roll: float
    """u_4 = tau_phi [rad/s²]."""


def _align(offset: int, size: int) -> int:
    """``offset`` (absolute, in the buffer) rounded up to a multiple of ``size``
    counted from the first byte after the encapsulation header."""
    return _HEADER + (offset - _HEADER + size - 1) // size * size


# the shortest messages: both strings of length 0 (no bytes, not even the NUL)
_SHORTEST_ODOMETRY: Final = _align(_HEADER + 8 + 4 + 4, 8) + _ODOMETRY_NUMBERS.size
_SHORTEST_CONTROL: Final = _align(_HEADER + 8 + 4, 8) + _CONTROL_NUMBERS.size


def _stamp(stamp_ns: int) -> tuple[int, int]:
    """(sec, nanosec) of ``stamp_ns`` [ns], as ``lockstep.time_of`` splits it.

    :raises CdrError: when sec does not fit builtin_interfaces/Time's int32.
    """
    sec, nanosec = divmod(stamp_ns, NS_PER_S)
    if not _SEC_MIN <= sec <= _SEC_MAX:
        raise CdrError(f"stamp {stamp_ns} ns is outside builtin_interfaces/Time "
                       f"(sec {sec} not in int32)")
    return sec, nanosec


def _string_bytes(text: str, name: str) -> bytes:
    """The CDR bytes of a string after its length: UTF-8 and the NUL.

    :raises CdrError: on a NUL inside ``text`` (a reader would cut it there).
    """
    if "\0" in text:
        raise CdrError(f"{name} {text!r} holds a NUL")
    return text.encode("utf-8") + b"\0"


def _string_layout(strings: Sequence[bytes]) -> tuple[str, int]:
    """``struct`` format (after the stamp) and end offset of the strings, from byte 12.

    Each string is its uint32 length, then its bytes; the next length is aligned to 4.
    """
    fmt, at = "", _HEADER + 8
    for i, data in enumerate(strings):
        if i:
            pad = _align(at, 4) - at
            fmt += f"{pad}x" if pad else ""
            at += pad
        fmt += f"I{len(data)}s"
        at += 4 + len(data)
    return fmt, at


def _check_header(buf: bytes, minimum: int, what: str) -> None:
    """Refuse a buffer shorter than ``minimum`` bytes or without the CDR LE header."""
    if len(buf) < minimum:
        raise CdrError(f"{what}: {len(buf)} bytes, fewer than the {minimum} of the "
                       f"shortest message (empty frame ids)")
    if buf[0] != 0 or buf[1] != 1:
        raise CdrError(f"{what}: encapsulation {bytes(buf[:2]).hex(' ')} is not CDR little "
                       f"endian (00 01)")


def _read_string(buf: bytes, at: int, name: str) -> tuple[str, int]:
    """The string whose length field is at byte ``at``, and the offset after it.

    :raises CdrError: when the length or the string runs past the end, or the
        string is not NUL-terminated, holds a NUL before its end or is not UTF-8.
    """
    size = len(buf)
    if at + 4 > size:
        raise CdrError(f"{name}: its length at byte {at} runs past the end ({size} bytes)")
    (length,) = _U32.unpack_from(buf, at)
    start = at + 4
    if length == 0:
        return "", start
    end = start + length
    if end > size:
        raise CdrError(f"{name}: {length} bytes from byte {start} run past the end "
                       f"({size} bytes)")
    nul = buf.find(0, start, end)  # the first NUL must be the last byte
    if nul != end - 1:
        raise CdrError(f"{name}: not NUL-terminated" if nul < 0
                       else f"{name}: holds a NUL before its end (byte {nul})")
    try:
        return buf[start:nul].decode("utf-8"), end
    except UnicodeDecodeError as error:
        raise CdrError(f"{name}: not UTF-8 ({error.reason} at byte "
                       f"{start + error.start})") from None


class OdometryEncoder:
    """CDR of ``nav_msgs/Odometry`` for one publisher: fixed frame ids, new numbers.

    The bytes of the frame ids, the alignment and the covariances are laid out
    once in a template; :meth:`encode` writes the stamp and the numbers into it
    and returns a copy. One encoder per publisher and thread.

    :param frame_id: header.frame_id, the frame of the pose (``world``).
    :param child_frame_id: the frame of the twist (a body frame, REP 105).
    :param pose_covariance: pose.covariance of every message unless
        :meth:`encode` is given one: 36 entries, row-major 6x6 [m², rad²]; zeros.
    :param twist_covariance: twist.covariance likewise; zeros.
    :raises CdrError: on a frame id holding a NUL or a covariance of another size.
    """

    def __init__(self, frame_id: str, child_frame_id: str,
                 pose_covariance: Sequence[float] = _ZERO_COVARIANCE,
                 twist_covariance: Sequence[float] = _ZERO_COVARIANCE) -> None:
        strings = (_string_bytes(frame_id, "frame_id"),
                   _string_bytes(child_frame_id, "child_frame_id"))
        layout, end = _string_layout(strings)
        self._pose_at = _align(end, 8)
        self._twist_at = self._pose_at + _TWIST_FROM_POSE
        self._pose_covariance_at = self._pose_at + 7 * 8
        self._twist_covariance_at = self._pose_at + _TWIST_COVARIANCE_FROM_POSE
        self._template = bytearray(self._pose_at + _ODOMETRY_NUMBERS.size)
        self._template[:_HEADER] = ENCAPSULATION
        struct.pack_into(f"<{layout}", self._template, _HEADER + 8,
                         len(strings[0]), strings[0], len(strings[1]), strings[1])
        self._pose_covariance = tuple(pose_covariance)
        self._twist_covariance = tuple(twist_covariance)
        self._default_covariances = False  # whether the template holds the two above
        self._write_covariances(self._pose_covariance, self._twist_covariance)

    @property
    def size(self) -> int:
        """Length of every message of this encoder [bytes]."""
        return len(self._template)

    def _write_covariances(self, pose: Sequence[float], twist: Sequence[float]) -> None:
        self._default_covariances = False  # until written: a failed pack may write a part
        try:
            _COVARIANCE.pack_into(self._template, self._pose_covariance_at, *pose)
            _COVARIANCE.pack_into(self._template, self._twist_covariance_at, *twist)
        except struct.error as error:
            raise CdrError(f"odometry covariance: {error} (expected 36 floats each)") from None
        self._default_covariances = (pose is self._pose_covariance
                                     and twist is self._twist_covariance)

    def encode(self, stamp_ns: int, position: Sequence[float], orientation: Sequence[float],
               linear: Sequence[float], angular: Sequence[float],
               pose_covariance: Sequence[float] | None = None,
               twist_covariance: Sequence[float] | None = None) -> bytes:
        """The CDR bytes of one Odometry, as ``serialize_message`` gives them.

        :param stamp_ns: header.stamp [ns]; sec = stamp_ns // 10**9 must fit int32.
        :param position: (x, y, z) [m; frame_id].
        :param orientation: (x, y, z, w), child frame to frame_id.
        :param linear: twist linear velocity (x, y, z) [m/s; child_frame_id].
        :param angular: twist angular velocity (x, y, z) [rad/s; child_frame_id].
        :param pose_covariance: 36 entries for this message; None: the encoder's.
        :param twist_covariance: 36 entries for this message; None: the encoder's.
        :return: the message, encapsulation header included.
        :raises CdrError: on a stamp outside builtin_interfaces/Time, or vectors of
            the wrong length or with entries that are not numbers.
        """
        sec, nanosec = _stamp(stamp_ns)
        t = self._template
        if pose_covariance is not None or twist_covariance is not None:
            self._write_covariances(
                self._pose_covariance if pose_covariance is None else pose_covariance,
                self._twist_covariance if twist_covariance is None else twist_covariance)
        elif not self._default_covariances:
            self._write_covariances(self._pose_covariance, self._twist_covariance)
        try:
            _STAMP.pack_into(t, _HEADER, sec, nanosec)
            _POSE.pack_into(t, self._pose_at, *position, *orientation)
            _TWIST.pack_into(t, self._twist_at, *linear, *angular)
        except struct.error as error:
            raise CdrError(f"odometry: {error} (expected position 3, orientation 4, "
                           f"linear 3, angular 3 floats)") from None
        return bytes(t)


def _odometry_head(buf: bytes) -> tuple[int, str, str, int]:
    """Stamp [ns], frame ids and offset of the first number of an Odometry's CDR,
    once the buffer is known to hold all its numbers.

    :raises CdrError: on bytes that are not such a message (see the module docstring).
    """
    _check_header(buf, _SHORTEST_ODOMETRY, "odometry")
    sec, nanosec = _STAMP.unpack_from(buf, _HEADER)
    frame_id, end = _read_string(buf, _HEADER + 8, "odometry header.frame_id")
    child_frame_id, end = _read_string(buf, _align(end, 4), "odometry child_frame_id")
    at = _align(end, 8)
    if at + _ODOMETRY_NUMBERS.size > len(buf):
        raise CdrError(f"odometry: {len(buf)} bytes end before the pose and twist "
                       f"(bytes {at} to {at + _ODOMETRY_NUMBERS.size})")
    return sec * NS_PER_S + nanosec, frame_id, child_frame_id, at


def decode_odometry(buf: bytes) -> OdometryFields:
    """Every field of the CDR of a ``nav_msgs/Odometry`` (what a raw subscription gives).

    :param buf: the serialized message, encapsulation header included; bytes
        after the message are ignored.
    :raises CdrError: on bytes that are not such a message (see the module docstring).
    """
    stamp_ns, frame_id, child_frame_id, at = _odometry_head(buf)
    v = _ODOMETRY_NUMBERS.unpack_from(buf, at)
    return OdometryFields(stamp_ns, frame_id, child_frame_id,
                          v[0:3], v[3:7], v[7:43], v[43:46], v[46:49], v[49:85])


def decode_odometry_motion(buf: bytes) -> OdometryMotion:
    """:func:`decode_odometry` without the covariances (not unpacked: cheaper).

    The same bytes are accepted and refused as by :func:`decode_odometry`.

    :raises CdrError: on bytes that are not such a message (see the module docstring).
    """
    stamp_ns, frame_id, child_frame_id, at = _odometry_head(buf)
    pose = _POSE.unpack_from(buf, at)
    twist = _TWIST.unpack_from(buf, at + _TWIST_FROM_POSE)
    return OdometryMotion(stamp_ns, frame_id, child_frame_id,
                          pose[0:3], pose[3:7], twist[0:3], twist[3:6])


class ControlEncoder:
    """CDR of ``qf_interfaces/ControlInput`` addressed to one frame.

    One precompiled ``struct.Struct`` packs the whole message; no state is
    shared between calls.

    :param frame_id: header.frame_id, the body frame of the plant addressed.
    :raises CdrError: on a frame id holding a NUL.
    """

    def __init__(self, frame_id: str) -> None:
        self.frame_id = frame_id
        data = _string_bytes(frame_id, "frame_id")
        layout, end = _string_layout((data,))
        pad = _align(end, 8) - end
        self._struct = struct.Struct(f"<4siI{layout}{pad}x{CONTROL_DOUBLES}d")
        self._length, self._data = len(data), data

    @property
    def size(self) -> int:
        """Length of every message of this encoder [bytes]."""
        return self._struct.size

    def encode(self, stamp_ns: int, thrust: float, tau_yaw: float, tau_pitch: float,
               tau_roll: float) -> bytes:
        """The CDR bytes of one ControlInput, as ``serialize_message`` gives them.

        :param stamp_ns: header.stamp [ns]; sec = stamp_ns // 10**9 must fit int32.
        :param thrust: u_1 = u - m g [N].
        :param tau_yaw: u_2 [rad/s²].
        :param tau_pitch: u_3 [rad/s²].
        :param tau_roll: u_4 [rad/s²].
        :raises CdrError: on a stamp outside builtin_interfaces/Time or a value
            that is not a number.
        """
        sec, nanosec = _stamp(stamp_ns)
        try:
            return self._struct.pack(ENCAPSULATION, sec, nanosec, self._length, self._data,
                                     thrust, tau_yaw, tau_pitch, tau_roll)
        except struct.error as error:
            raise CdrError(f"control: {error}") from None


class TransformEncoder:
    """CDR of a ``tf2_msgs/TFMessage`` holding one transform between fixed frames.

    What one TF broadcaster of one body sends: ``frame_id`` -> ``child_frame_id``,
    packed by one precompiled ``struct.Struct`` like :class:`ControlEncoder`.

    :param frame_id: the parent frame (``world``).
    :param child_frame_id: the frame it places (a body, a virtual leader).
    :raises CdrError: on a frame id holding a NUL.
    """

    def __init__(self, frame_id: str, child_frame_id: str) -> None:
        strings = (_string_bytes(frame_id, "frame_id"),
                   _string_bytes(child_frame_id, "child_frame_id"))
        layout, end = _string_layout(strings)
        end += 4  # the sequence count before the stamp: alignment to 4 is the same
        pad = _align(end, 8) - end
        self._struct = struct.Struct(f"<4sIiI{layout}{pad}x7d")
        self._strings = (len(strings[0]), strings[0], len(strings[1]), strings[1])

    @property
    def size(self) -> int:
        """Length of every message of this encoder [bytes]."""
        return self._struct.size

    def encode(self, stamp_ns: int, translation: Sequence[float],
               rotation: Sequence[float]) -> bytes:
        """The CDR bytes of the TFMessage, as ``serialize_message`` gives them.

        :param stamp_ns: header.stamp [ns]; sec = stamp_ns // 10**9 must fit int32.
        :param translation: the child frame's origin (x, y, z) [m; frame_id].
        :param rotation: (x, y, z, w), child frame to frame_id.
        :raises CdrError: on a stamp outside builtin_interfaces/Time, or vectors of the
            wrong length or with entries that are not numbers.
        """
        sec, nanosec = _stamp(stamp_ns)
        try:
            return self._struct.pack(ENCAPSULATION, 1, sec, nanosec, *self._strings,
                                     *translation, *rotation)
        except struct.error as error:
            raise CdrError(f"transform: {error} (expected translation 3, rotation 4 "
                           "floats)") from None


def encode_control(stamp_ns: int, frame_id: str, thrust: float, tau_yaw: float,
                   tau_pitch: float, tau_roll: float) -> bytes:
    """The CDR bytes of one ControlInput; :class:`ControlEncoder` for repeated use.

    :raises CdrError: as :class:`ControlEncoder` and its ``encode``.
    """
    return ControlEncoder(frame_id).encode(stamp_ns, thrust, tau_yaw, tau_pitch, tau_roll)


def decode_control(buf: bytes) -> ControlFields:
    """The fields of the CDR of a ``qf_interfaces/ControlInput``.

    :param buf: the serialized message, encapsulation header included; bytes
        after the message are ignored.
    :raises CdrError: on bytes that are not such a message (see the module docstring).
    """
    _check_header(buf, _SHORTEST_CONTROL, "control")
    sec, nanosec = _STAMP.unpack_from(buf, _HEADER)
    frame_id, end = _read_string(buf, _HEADER + 8, "control header.frame_id")
    at = _align(end, 8)
    if at + _CONTROL_NUMBERS.size > len(buf):
        raise CdrError(f"control: {len(buf)} bytes end before the control "
                       f"(bytes {at} to {at + _CONTROL_NUMBERS.size})")
    thrust, tau_yaw, tau_pitch, tau_roll = _CONTROL_NUMBERS.unpack_from(buf, at)
    return ControlFields(sec * NS_PER_S + nanosec, frame_id, thrust, tau_yaw, tau_pitch,
                         tau_roll)
