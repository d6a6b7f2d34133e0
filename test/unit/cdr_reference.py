"""rclpy's CDR bytes as the reference of qf_ros.cdr, with their padding zeroed.

rmw_fastrtps' ``serialize_message`` leaves padding bytes uninitialised (whatever
was in memory: ``61 62 00 64`` for a frame id ``ab``), so its bytes are compared
with qf's codecs (which write zeros) after zeroing the padding here. The layout
is read from the bytes themselves: after the encapsulation header (4 bytes) and
the stamp (8), ``strings`` strings each a uint32 length and that many bytes, the
next length aligned to 4, then doubles aligned to 8, alignment counted from the
byte after the header.
"""

from __future__ import annotations

HEADER = 4


def zero_padding(buf: bytes, strings: int, first: int = HEADER + 8) -> bytes:
    """``buf`` with the padding bytes after its ``strings`` strings, the first at byte
    ``first`` (after the stamp; after a sequence count too in a TFMessage), set to 0."""
    out = bytearray(buf)
    at = first
    for i in range(strings):
        if i:
            while (at - HEADER) % 4:
                out[at] = 0
                at += 1
        at += 4 + int.from_bytes(out[at:at + 4], "little")
    while (at - HEADER) % 8:
        out[at] = 0
        at += 1
    return bytes(out)
