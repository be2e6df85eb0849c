"""MAVLink 2 encoder and robust parser (development dialect), with message signing.

The parser frames each UDP datagram on its own (MAVLink packets never span datagrams), so a
truncated or corrupted datagram can cost at most its own packets; stream links (TCP, serial)
keep a bounded remainder. Every failure is counted, nothing raises.

Signing is checked here rather than by pymavlink, whose check stores a stream's timestamp before
verifying the signature (one forged packet with a far-future timestamp would lock a genuine
stream out). A packet is accepted only if its HMAC is right, and then only with a timestamp
newer than the last one of its (link id, system, component) stream.
"""

from __future__ import annotations

import hashlib
import hmac
import logging
import time
from collections import OrderedDict
from dataclasses import dataclass, fields

from .dialect import mavlink as M

log = logging.getLogger(__name__)

MAGIC_V1, MAGIC_V2 = 0xFE, 0xFD
HEADER_V1, HEADER_V2, CRC_LEN, SIGNATURE_LEN = 6, 10, 2, 13
IFLAG_SIGNED = 0x01
SIGNING_EPOCH = 1420070400  # 2015-01-01 UTC; signing timestamps count 10 us from here
STREAM_MAX_AGE = 60 * 100_000  # a new stream's first timestamp may be at most 60 s old
MAX_STREAMS = 256
MAX_STREAM_REMAINDER = 1024
# What one datagram (or one stream chunk) may cost, checked before and while parsing: no ground
# station sends more in one datagram, and a flood of big or crafted ones must not starve telemetry.
MAX_DATAGRAM = 2048  # bytes; a bigger datagram is dropped unparsed (several MAVLink 2 packets fit)
MAX_MESSAGES_PER_DATAGRAM = 32  # messages taken from one datagram; the rest is dropped
MAX_RESYNC = 32  # failed decode attempts in one datagram or stream chunk before the rest is dropped
MAX_CHUNK = MAX_DATAGRAM  # bytes read from a stream (TCP, serial) at a time


def signing_timestamp(now: float | None = None) -> int:
    """The MAVLink signing timestamp for a wall-clock time (10 us units since 2015)."""
    return int(((time.time() if now is None else now) - SIGNING_EPOCH) * 100_000)


def parse_signing_key(text: str) -> bytes:
    """A 32-byte key from 64 hex digits; raises ValueError naming the problem."""
    t = text.strip()
    try:
        key = bytes.fromhex(t)
    except ValueError:
        raise ValueError(f"signing key {text!r} is not hexadecimal") from None
    if len(key) != 32:
        raise ValueError(f"signing key {text!r} has {len(key)} bytes, needs 32 (64 hex digits)")
    return key


@dataclass
class RxCounters:
    """What the parser saw: accepted messages and every kind of reject."""

    datagrams: int = 0
    messages: int = 0
    bad: int = 0  # garbage, truncated, bad CRC or length, unknown incompat flags
    unknown: int = 0  # well-framed packets of a message id not in the dialect
    unsigned: int = 0  # unsigned packets while signing is required
    bad_signature: int = 0
    replayed: int = 0  # good signature, timestamp not newer than the stream's last
    oversize: int = 0  # datagrams over MAX_DATAGRAM, or datagrams and chunks cut short by the limits

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @property
    def rejected(self) -> int:
        return self.bad + self.unknown + self.unsigned + self.bad_signature + self.replayed + self.oversize


class Encoder:
    """Packs outgoing messages as one system/component: sequence numbers, MAVLink 2, signing."""

    def __init__(self, sysid: int, compid: int, signing_key: bytes | None = None, link_id: int = 0) -> None:
        self.mav = M.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.signed = signing_key is not None
        if self.signed:
            self.mav.signing.secret_key = signing_key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = link_id
            self.mav.signing.timestamp = signing_timestamp()

    def encode(self, msg) -> bytes:
        if self.signed:  # keep the timestamp at wall-clock time (pymavlink only adds 1 per packet)
            self.mav.signing.timestamp = max(self.mav.signing.timestamp, signing_timestamp())
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        return bytes(buf)


class Decoder:
    """Frames and decodes incoming bytes; verifies signatures when a key is set."""

    def __init__(self, signing_key: bytes | None = None) -> None:
        self.mav = M.MAVLink(None)  # no key: pymavlink only decodes, the signature is checked here
        self.key = signing_key
        self.counters = RxCounters()
        self._streams: OrderedDict = OrderedDict()  # (link_id, sysid, compid) -> last timestamp
        self._remainder = b""

    def datagram(self, data: bytes) -> list:
        """Messages in one datagram; nothing carries over to the next."""
        self.counters.datagrams += 1
        if len(data) > MAX_DATAGRAM:
            self.counters.oversize += 1
            return []
        messages, _ = self._frame(data, final=True)
        return messages

    def stream(self, data: bytes) -> list:
        """Messages in the next chunk of a byte stream; an incomplete packet waits for more."""
        messages, rest = self._frame(self._remainder + data, final=False)
        self._remainder = rest[-MAX_STREAM_REMAINDER:]
        return messages

    # --- framing ----------------------------------------------------------------------------
    def _frame(self, data: bytes, final: bool):
        out = []
        n = len(data)
        i = 0
        garbage = False
        failures = 0
        while i < n:
            if failures >= MAX_RESYNC or (final and len(out) >= MAX_MESSAGES_PER_DATAGRAM):
                self.counters.oversize += 1
                return out, b""
            b = data[i]
            header = HEADER_V2 if b == MAGIC_V2 else HEADER_V1 if b == MAGIC_V1 else 0
            if not header:
                garbage = True
                i += 1
                continue
            if n - i < header:
                if not final:
                    break  # the rest of this header is still on its way
                garbage = True
                i += 1
                continue
            flags = data[i + 2] if b == MAGIC_V2 else 0  # MAVLink 1 has no flags
            total = header + data[i + 1] + CRC_LEN + (SIGNATURE_LEN if flags & IFLAG_SIGNED else 0)
            if i + total > n:
                if not final:
                    break  # the rest of this packet is still on its way
                garbage = True  # truncated, or a stray magic byte: look further
                i += 1
                continue
            if garbage:
                self.counters.bad += 1
                garbage = False
            packet = bytearray(data[i:i + total])
            msg = self._decode(packet, b == MAGIC_V2, flags)
            if msg is False:  # not a valid packet here: resynchronise on the next magic byte
                self.counters.bad += 1
                failures += 1
                i += 1
                continue
            i += total
            if msg is not None:
                out.append(msg)
        if garbage:
            self.counters.bad += 1
        return out, data[i:]

    def _decode(self, packet: bytearray, v2: bool, flags: int):
        """A message, None (well-formed but not accepted) or False (not a packet at all)."""
        if flags & ~IFLAG_SIGNED:
            return False  # an incompatibility flag we do not know: must not be processed
        try:
            msg = self.mav.decode(packet)
        except Exception:
            log.debug("undecodable packet dropped (%d bytes)", len(packet), exc_info=True)
            return False
        if isinstance(msg, M.MAVLink_unknown):
            self.counters.unknown += 1
            return None
        if self.key is not None and not self._signature_ok(packet, v2, flags, msg):
            return None
        self.counters.messages += 1
        return msg

    def _signature_ok(self, packet: bytearray, v2: bool, flags: int, msg) -> bool:
        if not (v2 and flags & IFLAG_SIGNED):
            self.counters.unsigned += 1
            return False
        digest = hashlib.sha256(self.key + bytes(packet[:-6])).digest()[:6]
        if not hmac.compare_digest(digest, bytes(packet[-6:])):
            self.counters.bad_signature += 1
            return False
        link_id = packet[-13]
        stamp = int.from_bytes(packet[-12:-6], "little")
        stream = (link_id, msg.get_srcSystem(), msg.get_srcComponent())
        last = self._streams.get(stream)
        if last is None:
            if stamp + STREAM_MAX_AGE < signing_timestamp():
                self.counters.replayed += 1
                return False
        elif stamp <= last:
            self.counters.replayed += 1
            return False
        self._streams[stream] = stamp
        self._streams.move_to_end(stream)
        while len(self._streams) > MAX_STREAMS:
            self._streams.popitem(last=False)
        return True
