"""MAVLink 2 framing for the few messages of PX4's simulator link, at the cost of one struct call.

The plant sends HIL_SENSOR (and HIL_GPS, HIL_STATE_QUATERNION) and receives one
HIL_ACTUATOR_CONTROLS per physics step. Building pymavlink message objects and running its
per-byte Python CRC for each of them costs more than a native FMU's step, so these messages are
packed and checked here with struct layouts compiled once; every other message still goes
through mavbridge's codec. The bytes are the ones pymavlink would write (tests/plant checks
both ways).

The CRC is MAVLink's X.25 (CRC-16/MCRF4XX: polynomial 0x1021 reflected, initial 0xFFFF). It is
computed by binascii.crc_hqx, which is CRC-16 with the same polynomial unreflected: a reflected CRC
of some bytes is the bit-reversed unreflected CRC of the bit-reversed bytes (0xFFFF is its own
reversal), so one bytes.translate and one crc_hqx, both in C, give it.
"""

from __future__ import annotations

import struct
from binascii import crc_hqx

from ..wire.dialect import mavlink as M

MAGIC_V2 = 0xFD
HEADER = struct.Struct("<BBBBBBBHB")  # magic, len, incompat, compat, seq, sysid, compid, msgid (24 bit)
HEADER_LEN, CRC_LEN = 10, 2
_REVERSED = bytes(int(f"{i:08b}"[::-1], 2) for i in range(256))


def x25_crc(data: bytes) -> int:
    """MAVLink's CRC-16/MCRF4XX of `data`."""
    crc = crc_hqx(data.translate(_REVERSED), 0xFFFF)
    return (_REVERSED[crc & 0xFF] << 8) | _REVERSED[crc >> 8]


class Layout:
    """One message's wire layout: id, CRC_EXTRA and the payload's struct (fields in wire order)."""

    __slots__ = ("msg_id", "crc_extra", "payload", "name")

    def __init__(self, message_class) -> None:
        self.msg_id = message_class.id
        self.crc_extra = bytes((message_class.crc_extra,))
        self.payload = struct.Struct(message_class.unpacker.format)
        self.name = message_class.msgname


HIL_SENSOR = Layout(M.MAVLink_hil_sensor_message)
HIL_GPS = Layout(M.MAVLink_hil_gps_message)
HIL_STATE_QUATERNION = Layout(M.MAVLink_hil_state_quaternion_message)
HIL_ACTUATOR_CONTROLS = Layout(M.MAVLink_hil_actuator_controls_message)


class FrameWriter:
    """MAVLink 2 frames from one system/component, with their sequence numbers (unsigned)."""

    def __init__(self, system: int, component: int) -> None:
        self.system = system
        self.component = component
        self.seq = 0

    def frame(self, layout: Layout, fields: tuple) -> bytes:
        """One frame of `fields` (wire order). As MAVLink 2 asks, trailing zero bytes of the payload
        are left out (at least one byte stays)."""
        payload = layout.payload.pack(*fields).rstrip(b"\0") or b"\0"
        msg_id = layout.msg_id
        header = HEADER.pack(MAGIC_V2, len(payload), 0, 0, self.seq, self.system, self.component,
                             msg_id & 0xFFFF, msg_id >> 16)
        self.seq = (self.seq + 1) & 0xFF
        body = header[1:] + payload
        return header[:1] + body + x25_crc(body + layout.crc_extra).to_bytes(2, "little")


def actuator_frames(data: bytes) -> list[tuple] | None:
    """The HIL_ACTUATOR_CONTROLS payloads (time_usec, flags, controls x16, mode) if `data` is
    exactly a run of whole, unsigned, CRC-correct MAVLink 2 frames of that message; else None (the
    caller hands the bytes to the general decoder, which counts and skips what is not MAVLink)."""
    layout = HIL_ACTUATOR_CONTROLS
    size = layout.payload.size
    found = []
    i, end = 0, len(data)
    while i < end:
        if end - i < HEADER_LEN + CRC_LEN or data[i] != MAGIC_V2 or data[i + 2] != 0:
            return None
        length = data[i + 1]
        stop = i + HEADER_LEN + length + CRC_LEN
        if stop > end or length > size or int.from_bytes(data[i + 7:i + 10], "little") != layout.msg_id:
            return None
        body = data[i + 1:stop - CRC_LEN]
        if x25_crc(body + layout.crc_extra) != int.from_bytes(data[stop - CRC_LEN:stop], "little"):
            return None
        payload = body[HEADER_LEN - 1:]
        if length < size:
            payload += bytes(size - length)
        found.append(layout.payload.unpack(payload))
        i = stop
    return found
