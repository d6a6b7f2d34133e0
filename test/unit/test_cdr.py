"""qf_ros.cdr against rclpy's own serialization, field by field and byte by byte.

The reference is ``rclpy.serialization.serialize_message`` / ``deserialize_message``
(rmw_fastrtps_cpp), whose padding bytes are uninitialised memory: they are zeroed
(:func:`cdr_reference.zero_padding`) before comparing, and qf's padding is zero.
Bad bytes (every truncation, bad headers and strings, seeded random bytes and
random corruptions of real messages) are refused with CdrError, never another
exception; whatever is accepted reads as rclpy reads it.
"""

from __future__ import annotations

import ast
import contextlib
import math
import random
import struct
from pathlib import Path

import pytest
from builtin_interfaces.msg import Time
from cdr_reference import zero_padding
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message

from qf_interfaces.msg import ControlInput
from qf_ros import cdr
from qf_ros.cdr import (
    CdrError,
    ControlEncoder,
    OdometryEncoder,
    decode_control,
    decode_odometry,
    decode_odometry_motion,
    encode_control,
)

NS = 1_000_000_000
SEC_MIN, SEC_MAX = -(2**31), 2**31 - 1
FRAME_IDS = [("world", "quad5/base_link"), ("", ""), ("w", "quad10/base_link"),
             ("abc", "de"), ("odom_frame_7", ""), ("wörld", "quad1/base_link")]
STAMPS = [0, 1, 3 * NS + 500, NS - 1, SEC_MIN * NS, SEC_MAX * NS + NS - 1, -1, -NS]


def distinct(count: int, seed: int) -> list[float]:
    """``count`` distinct floats of every magnitude and sign (seeded)."""
    rng = random.Random(seed)
    return [rng.choice((-1, 1)) * rng.uniform(0.5, 1.0) * 10.0 ** rng.randint(-300, 300)
            + i for i in range(count)]


def odometry(stamp_ns: int, frame_id: str, child: str, v: list[float]) -> Odometry:
    """An Odometry with ``v`` (85 numbers) in its fields, in wire order."""
    msg = Odometry()
    msg.header.stamp = Time(sec=stamp_ns // NS, nanosec=stamp_ns % NS)
    msg.header.frame_id, msg.child_frame_id = frame_id, child
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z, o.x, o.y, o.z, o.w = v[0:7]
    msg.pose.covariance = v[7:43]
    t = msg.twist.twist
    t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z = v[43:49]
    msg.twist.covariance = v[49:85]
    return msg


def encode(encoder: OdometryEncoder, stamp_ns: int, v: list[float]) -> bytes:
    return encoder.encode(stamp_ns, v[0:3], v[3:7], v[43:46], v[46:49], v[7:43], v[49:85])


def control(stamp_ns: int, frame_id: str, v: list[float]) -> ControlInput:
    msg = ControlInput(thrust=v[0], tau_yaw=v[1], tau_pitch=v[2], tau_roll=v[3])
    msg.header.stamp = Time(sec=stamp_ns // NS, nanosec=stamp_ns % NS)
    msg.header.frame_id = frame_id
    return msg


def numbers_of(fields: cdr.OdometryFields) -> list[float]:
    return [*fields.position, *fields.orientation, *fields.pose_covariance, *fields.linear,
            *fields.angular, *fields.twist_covariance]


def bits(values: list[float]) -> bytes:
    """The IEEE 754 bits of floats (NaN compares, -0.0 differs from 0.0)."""
    return struct.pack(f"<{len(values)}d", *values)


@pytest.mark.parametrize(("frame_id", "child"), FRAME_IDS)
def test_odometry_encoder_writes_the_bytes_of_serialize_message(frame_id: str,
                                                                child: str) -> None:
    encoder = OdometryEncoder(frame_id, child)
    for seed, stamp in enumerate(STAMPS):
        v = distinct(85, seed)
        ours = encode(encoder, stamp, v)
        assert ours == zero_padding(serialize_message(odometry(stamp, frame_id, child, v)), 2)
        assert len(ours) == encoder.size


@pytest.mark.parametrize(("frame_id", "child"), FRAME_IDS)
def test_odometry_decoder_reads_every_field_of_serialize_message(frame_id: str,
                                                                 child: str) -> None:
    for seed, stamp in enumerate(STAMPS):
        v = distinct(85, 100 + seed)
        fields = decode_odometry(serialize_message(odometry(stamp, frame_id, child, v)))
        assert (fields.stamp_ns, fields.frame_id, fields.child_frame_id) == (stamp, frame_id,
                                                                             child)
        assert numbers_of(fields) == v
        assert len(fields.pose_covariance) == len(fields.twist_covariance) == 36


def test_rclpy_reads_every_field_the_odometry_encoder_writes() -> None:
    v = distinct(85, 7)
    msg = deserialize_message(encode(OdometryEncoder("world", "quad3/base_link"), 12 * NS + 9, v),
                              Odometry)
    assert msg == odometry(12 * NS + 9, "world", "quad3/base_link", v)


def test_stamps_at_the_extremes_of_sec_and_nanosec_round_trip() -> None:
    encoder = OdometryEncoder("world", "quad1/base_link")
    for sec in (SEC_MIN, -1, 0, SEC_MAX):
        for nanosec in (0, 1, NS - 1):
            stamp = sec * NS + nanosec
            msg = deserialize_message(encode(encoder, stamp, [0.0] * 85), Odometry)
            assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (sec, nanosec)
            assert decode_odometry(serialize_message(msg)).stamp_ns == stamp
            assert decode_control(ControlEncoder("q").encode(stamp, 0, 0, 0, 0)).stamp_ns == stamp


def test_a_nanosec_beyond_a_second_is_read_as_its_nanoseconds() -> None:
    buf = bytearray(ControlEncoder("q").encode(5 * NS, 1.0, 2.0, 3.0, 4.0))
    struct.pack_into("<I", buf, 8, 2**32 - 1)
    assert decode_control(bytes(buf)).stamp_ns == 5 * NS + 2**32 - 1


@pytest.mark.parametrize("stamp", [(SEC_MAX + 1) * NS, SEC_MIN * NS - 1])
def test_a_stamp_outside_builtin_interfaces_time_is_refused_by_the_encoders(stamp: int) -> None:
    with pytest.raises(CdrError, match="outside builtin_interfaces/Time"):
        encode(OdometryEncoder("world", "b"), stamp, [0.0] * 85)
    with pytest.raises(CdrError, match="outside builtin_interfaces/Time"):
        ControlEncoder("b").encode(stamp, 0.0, 0.0, 0.0, 0.0)


def test_nan_inf_and_signed_zero_keep_their_bits_both_ways() -> None:
    special = [math.nan, math.inf, -math.inf, -0.0, 0.0, 5e-324, 1.7976931348623157e308]
    v = [special[i % len(special)] for i in range(85)]
    ours = encode(OdometryEncoder("world", "quad2/base_link"), 1, v)
    reference = serialize_message(odometry(1, "world", "quad2/base_link", v))
    assert ours == zero_padding(reference, 2)
    assert bits(numbers_of(decode_odometry(reference))) == bits(v)
    c = ControlEncoder("quad2/base_link").encode(1, math.nan, math.inf, -math.inf, -0.0)
    assert c == zero_padding(serialize_message(
        control(1, "quad2/base_link", [math.nan, math.inf, -math.inf, -0.0])), 1)
    assert bits(list(decode_control(c)[2:])) == bits([math.nan, math.inf, -math.inf, -0.0])


def test_covariances_are_the_encoders_unless_given_for_one_message() -> None:
    pose, twist = distinct(36, 1), distinct(36, 2)
    encoder = OdometryEncoder("world", "quad1/base_link", pose, twist)
    zero3, unit = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)
    first = decode_odometry(encoder.encode(0, zero3, unit, zero3, zero3))
    assert list(first.pose_covariance) == pose and list(first.twist_covariance) == twist
    once = decode_odometry(encoder.encode(0, zero3, unit, zero3, zero3, twist_covariance=pose))
    assert list(once.pose_covariance) == pose and list(once.twist_covariance) == pose
    again = decode_odometry(encoder.encode(0, zero3, unit, zero3, zero3))
    assert list(again.twist_covariance) == twist
    assert decode_odometry(OdometryEncoder("a", "b").encode(
        0, zero3, unit, zero3, zero3)).pose_covariance == (0.0,) * 36


def test_wrong_vectors_are_refused_by_the_encoders_and_leave_them_usable() -> None:
    encoder = OdometryEncoder("world", "quad1/base_link")
    zero3, unit = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)
    with pytest.raises(CdrError, match="position 3, orientation 4"):
        encoder.encode(0, (0.0, 0.0), unit, zero3, zero3)
    with pytest.raises(CdrError, match="covariance"):
        encoder.encode(0, zero3, unit, zero3, zero3, pose_covariance=[1.0] * 35)
    with pytest.raises(CdrError, match="control"):
        ControlEncoder("q").encode(0, "1", 0.0, 0.0, 0.0)  # type: ignore[arg-type]
    with pytest.raises(CdrError, match="holds a NUL"):
        OdometryEncoder("wor\0ld", "b")
    assert decode_odometry(encoder.encode(0, zero3, unit, zero3, zero3)).pose_covariance == (
        0.0,) * 36


@pytest.mark.parametrize("frame_id", ["quad5/base_link", "", "q", "quad10/base_link", "abcdefg"])
def test_control_codecs_match_rclpy_both_ways(frame_id: str) -> None:
    for seed, stamp in enumerate(STAMPS):
        v = distinct(4, 200 + seed)
        reference = serialize_message(control(stamp, frame_id, v))
        assert ControlEncoder(frame_id).encode(stamp, *v) == zero_padding(reference, 1)
        assert encode_control(stamp, frame_id, *v) == zero_padding(reference, 1)
        assert decode_control(reference) == (stamp, frame_id, *v)
        assert deserialize_message(encode_control(stamp, frame_id, *v), ControlInput) == (
            control(stamp, frame_id, v))


def valid_messages() -> list[tuple[str, bytes]]:
    return [("odometry", serialize_message(odometry(3 * NS, "world", "quad5/base_link",
                                                    distinct(85, 3)))),
            ("odometry", serialize_message(odometry(3 * NS, "", "", distinct(85, 4)))),
            ("control", serialize_message(control(3 * NS, "quad5/base_link", distinct(4, 5)))),
            ("control", serialize_message(control(3 * NS, "", distinct(4, 6))))]


DECODERS = {"odometry": decode_odometry, "control": decode_control}
TYPES = {"odometry": Odometry, "control": ControlInput}


@pytest.mark.parametrize(("kind", "buf"), valid_messages(),  # ids: the bytes' padding varies
                         ids=[f"{kind}-{k}" for k, (kind, _) in enumerate(valid_messages())])
def test_a_message_truncated_at_any_length_is_refused(kind: str, buf: bytes) -> None:
    decoders = [DECODERS[kind]] + ([decode_odometry_motion] if kind == "odometry" else [])
    for decoder in decoders:
        decoder(buf)
        for length in range(len(buf)):
            with pytest.raises(CdrError, match=kind):
                decoder(buf[:length])


def test_the_motion_decoder_reads_the_odometry_without_covariances() -> None:
    for kind, buf in valid_messages():
        if kind == "odometry":
            full = decode_odometry(buf)
            assert decode_odometry_motion(buf) == (*full[:5], full.linear, full.angular)


def test_a_truncation_says_what_was_too_short() -> None:
    buf = valid_messages()[0][1]
    with pytest.raises(CdrError, match="3 bytes, fewer than the 700 of the shortest message"):
        decode_odometry(buf[:3])
    with pytest.raises(CdrError, match="end before the pose and twist"):
        decode_odometry(buf[:-1])


@pytest.mark.parametrize("header", [b"\x00\x00\x00\x00", b"\x00\x07\x00\x00", b"\x01\x01\x00\x00",
                                    b"\x00\x03\x00\x00"])
def test_an_encapsulation_other_than_cdr_little_endian_is_refused(header: bytes) -> None:
    for kind, buf in valid_messages():
        with pytest.raises(CdrError, match="is not CDR little endian"):
            DECODERS[kind](header + buf[4:])


def test_options_of_the_encapsulation_and_bytes_after_the_message_are_ignored() -> None:
    for kind, buf in valid_messages():
        expected = DECODERS[kind](buf)
        assert DECODERS[kind](buf[:2] + b"\x00\x03" + buf[4:] + b"\x00\x00\x00") == expected
        assert DECODERS[kind](bytearray(buf)) == expected


def with_string(buf: bytes, length: int, content: bytes) -> bytes:
    """A control ``buf`` with its frame id replaced (length field and bytes), padded to 8."""
    body = buf[4:12] + struct.pack("<I", length) + content
    body += bytes(-len(body) % 8)
    return buf[:4] + body + buf[-32:]


def test_string_faults_are_refused_with_what_is_wrong() -> None:
    buf = serialize_message(control(0, "quad1/base_link", [1.0, 2.0, 3.0, 4.0]))
    cases = {
        "run past the end": with_string(buf, 2**32 - 1, b"abc\0"),
        "not NUL-terminated": with_string(buf, 4, b"abcd"),
        "holds a NUL before its end": with_string(buf, 4, b"a\0c\0"),
        "not UTF-8": with_string(buf, 4, b"\xff\xfe\xfd\0"),
    }
    for reason, bad in cases.items():
        with pytest.raises(CdrError, match=f"control header.frame_id: .*{reason}"):
            decode_control(bad)
    odom = bytearray(valid_messages()[0][1])
    struct.pack_into("<I", odom, 24, 10_000)  # child_frame_id's length
    with pytest.raises(CdrError, match="odometry child_frame_id: 10000 bytes .* run past"):
        decode_odometry(bytes(odom))


def test_a_string_of_length_zero_reads_as_empty_as_rclpy_reads_it() -> None:
    buf = serialize_message(control(0, "", [1.0, 2.0, 3.0, 4.0]))
    zero = with_string(buf, 0, b"")
    assert decode_control(zero).frame_id == deserialize_message(zero, ControlInput).header.frame_id
    assert decode_control(zero)[2:] == (1.0, 2.0, 3.0, 4.0)


def test_random_bytes_are_refused_with_cdr_error_only() -> None:
    rng = random.Random(17)
    for _ in range(3000):
        buf = rng.randbytes(rng.randrange(0, 800))
        if rng.random() < 0.5:
            buf = cdr.ENCAPSULATION + buf[4:]
        for decoder in DECODERS.values():
            with contextlib.suppress(CdrError):  # anything else fails the test
                decoder(buf)


def test_corrupted_messages_are_refused_or_read_as_rclpy_reads_them() -> None:
    rng = random.Random(23)
    for kind, original in valid_messages():
        for _ in range(1500):
            buf = bytearray(original)
            for _ in range(rng.randint(1, 3)):  # mostly in the header and strings
                buf[rng.choice((rng.randrange(len(buf)), rng.randrange(48)))] = rng.randrange(256)
            data = bytes(buf[:rng.choice((len(buf), rng.randrange(len(buf) + 1)))])
            try:
                ours = DECODERS[kind](data)
            except CdrError:
                if kind == "odometry":
                    with pytest.raises(CdrError):
                        decode_odometry_motion(data)
                continue
            theirs = deserialize_message(data, TYPES[kind])  # accepted: rclpy reads it too
            # repr: a corrupted number may be NaN, which repr compares
            assert repr(DECODERS[kind](serialize_message(theirs))) == repr(ours)


def test_the_codecs_do_not_import_rclpy() -> None:
    tree = ast.parse(Path(cdr.__file__).read_text(encoding="utf-8"))
    imported = {alias.name.split(".")[0] for node in ast.walk(tree)
                if isinstance(node, ast.Import) for alias in node.names}
    imported |= {(node.module or "").split(".")[0] for node in ast.walk(tree)
                 if isinstance(node, ast.ImportFrom)}
    assert not imported & {"rclpy", "rcl_interfaces", "qf_interfaces", "builtin_interfaces"}
