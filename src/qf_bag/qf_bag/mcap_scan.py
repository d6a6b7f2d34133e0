"""The messages of some topics of a bag's MCAP splits, read in one sequential pass.

rosbags' MCAP reader hands out one message at a time through a heap merge of
its chunks, about 6 µs a message in Python; a 10-minute run of the paper's
seven quadcopters records some 700,000 messages, so that iteration alone was
several seconds of ``analyze_bag.py``. :func:`scan_messages` walks each split
front to back instead: a chunk is decompressed once and its records are
sliced with ``struct`` (about 1 µs a record), keeping only the messages of the
wanted topics. It reads exactly what rosbags reads, which ``test_columns.py``
checks message by message.

MCAP (https://mcap.dev/spec): after the 8-byte magic, records of ``opcode``
(uint8), ``length`` (uint64, little endian) and content. Used here: Channel
(0x04: id uint16, schema id uint16, topic string, ...), Message (0x05: channel
id uint16, sequence uint32, log time uint64 [ns], publish time uint64, data to
the end of the record), Chunk (0x06: start and end time, uncompressed size
uint64, CRC-32 of the uncompressed records or 0, compression string, records
byte array), Data End (0x0F).
Strings are a uint32 length and UTF-8 bytes. A channel's id is only valid in
its own file.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Collection, Sequence
from pathlib import Path

import lz4.frame  # type: ignore[import-untyped]
import zstandard

MAGIC = b"\x89MCAP0\r\n"
"""First (and last) bytes of an MCAP file."""
_RECORD = struct.Struct("<BQ")  # opcode, content length
_CHANNEL = struct.Struct("<HHI")  # id, schema id, topic length
_MESSAGE = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_CHUNK = struct.Struct("<QQQII")  # start, end, uncompressed size, CRC, compression length
_U64 = struct.Struct("<Q")
_OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_DATA_END = 0x04, 0x05, 0x06, 0x0F

Messages = dict[str, tuple[list[int], list[bytes]]]
"""topic -> (log times [ns], serialized messages), in file order."""


class ScanError(ValueError):
    """The file is not MCAP as this reader knows it (truncated, unknown compression)."""


def scan_messages(files: Sequence[Path], topics: Collection[str]) -> Messages:
    """The messages of ``topics`` in ``files`` (a bag's splits, in order), per topic.

    Within a topic the messages are in file order; the caller sorts by log time
    where splits or chunks overlap in time.

    :raises ScanError: on a file that is not complete, well-formed MCAP.
    """
    out: Messages = {topic: ([], []) for topic in topics}
    for file in files:
        try:
            _scan_file(file.read_bytes(), out, str(file))
        except ScanError:
            raise
        except (struct.error, UnicodeDecodeError, ValueError, RuntimeError,
                zstandard.ZstdError) as error:  # damaged content inside a record
            raise ScanError(f"{file}: {error}") from error
    return out


def _scan_file(buf: bytes, out: Messages, name: str) -> None:
    if buf[:len(MAGIC)] != MAGIC:
        raise ScanError(f"{name}: not an MCAP file")
    channels: dict[int, tuple[list[int], list[bytes]]] = {}
    _records(buf, len(MAGIC), len(buf), out, channels, name, top=True)


def _records(buf: bytes, pos: int, end: int, out: Messages,
             channels: dict[int, tuple[list[int], list[bytes]]], name: str, top: bool) -> None:
    record, message = _RECORD.unpack_from, _MESSAGE.unpack_from
    while pos < end:
        if pos + 9 > end:
            raise ScanError(f"{name}: truncated record at byte {pos}")
        opcode, length = record(buf, pos)
        pos += 9
        stop = pos + length
        if stop > end:
            raise ScanError(f"{name}: truncated record at byte {pos - 9}")
        if opcode == _OP_MESSAGE:
            sink = channels.get(buf[pos] | buf[pos + 1] << 8)
            if sink is not None:
                sink[0].append(message(buf, pos)[2])
                sink[1].append(buf[pos + 22:stop])
        elif opcode == _OP_CHUNK and top:
            _records(*_chunk(buf, pos, stop, name), out, channels, name, top=False)
        elif opcode == _OP_CHANNEL:
            channel, _, size = _CHANNEL.unpack_from(buf, pos)
            topic = buf[pos + 8:pos + 8 + size].decode()
            if topic in out:
                channels[channel] = out[topic]
        elif opcode == _OP_DATA_END and top:
            return  # the summary section repeats what was read
        pos = stop
    if top:
        raise ScanError(f"{name}: no data end record (the file is not closed)")


def _chunk(buf: bytes, pos: int, stop: int, name: str) -> tuple[bytes, int, int]:
    """(records, 0, their length) of the chunk whose content is buf[pos:stop]."""
    _, _, size, crc, compression_length = _CHUNK.unpack_from(buf, pos)
    at = pos + _CHUNK.size
    compression = buf[at:at + compression_length].decode()
    at += compression_length
    (records_length,) = _U64.unpack_from(buf, at)
    at += 8
    if at + records_length > stop:
        raise ScanError(f"{name}: truncated chunk at byte {pos - 9}")
    raw = buf[at:at + records_length]
    if compression == "":
        data = raw
    elif compression == "zstd":
        data = zstandard.ZstdDecompressor().decompress(raw, max_output_size=size)
    elif compression == "lz4":
        data = lz4.frame.decompress(raw)
    else:
        raise ScanError(f"{name}: chunk compression {compression!r} unknown")
    if len(data) != size:
        raise ScanError(f"{name}: chunk of {len(data)} bytes, {size} announced")
    if crc and zlib.crc32(data) != crc:  # 0: the writer did not compute it
        raise ScanError(f"{name}: chunk at byte {pos - 9} fails its CRC")
    return data, 0, len(data)
