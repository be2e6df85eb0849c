"""One vehicle's MAVLink side: its links, parsers, encoder and autopilot; no FMU and no clock.

The bridge (bridge.BridgeVehicle, which adds an FMU host) and the gateway FMU (gateway/slave.py, whose
FMU is elsewhere in the co-simulation) both move messages through this one piece.
"""

from __future__ import annotations

import logging
import time

from ..wire.codec import Decoder, Encoder, RxCounters
from ..wire.link import Endpoint, Link, open_link
from ..wire.tlog import Tlog
from .core import Autopilot

log = logging.getLogger("mavbridge")

RECEIVE_BUDGET = 64  # datagrams (or stream chunks) per link per wake-up


class Station:
    def __init__(self, autopilot: Autopilot, endpoints: list[tuple[Endpoint, int | None]],
                 signing_key: bytes | None = None, link_id: int = 0, tlog: Tlog | None = None) -> None:
        self.autopilot = autopilot
        self.sysid = autopilot.sysid
        self.encoder = Encoder(autopilot.sysid, autopilot.compid, signing_key, link_id=link_id)
        self.signing_key = signing_key
        self.tlog = tlog
        self.links: list[Link] = []
        self._decoders: dict = {}
        self._retired = RxCounters()  # counters of decoders whose source went away (a closed TCP client)
        try:
            for endpoint, local_port in endpoints:
                self.links.append(open_link(endpoint, local_port))
        except OSError as error:
            self.close()
            raise OSError(f"vehicle {self.sysid}: cannot open {endpoint.text}: {error}") from error
        except BaseException:  # e.g. a bad baud rate in a serial connection string
            self.close()
            raise

    def _decoder(self, link: Link, key) -> Decoder:
        d = self._decoders.get((id(link), key))
        if d is None:
            d = self._decoders[(id(link), key)] = Decoder(self.signing_key)
        return d

    def receive(self, link: Link, now_sim: float, now_link: float, budget: int = RECEIVE_BUDGET) -> int:
        """Hand what `link` has (at most `budget` chunks) to the autopilot; returns the chunk count."""
        ap = self.autopilot
        chunks = link.receive(budget)
        for key, data in chunks:
            decoder = self._decoder(link, key)
            for msg in decoder.stream(data) if link.stream else decoder.datagram(data):
                if self.tlog is not None:
                    self.tlog.write(bytes(msg.get_msgbuf()))
                ap.handle(msg, now_sim, now_link)
        self._forget_gone_sources(link)
        self.flush()
        return len(chunks)

    def _forget_gone_sources(self, link: Link) -> None:
        """Drop the parsers of sources that are gone (each TCP connection gets its own), keeping
        their counts: a client reconnecting forever must not grow the bridge."""
        live = link.source_keys()
        if live is None:
            return
        for k in [k for k in self._decoders if k[0] == id(link) and k[1] not in live]:
            self._add_counts(self._retired, self._decoders.pop(k).counters)

    @staticmethod
    def _add_counts(total: RxCounters, counters: RxCounters) -> None:
        for name, value in counters.as_dict().items():
            setattr(total, name, getattr(total, name) + value)

    def receive_all(self, now_sim: float, now_link: float, seconds: float) -> None:
        """Read every link without blocking: one pass of at most RECEIVE_BUDGET chunks each, then
        more passes while data keeps coming and `seconds` of wall time have not run out."""
        deadline = time.monotonic() + seconds
        while True:
            busy = False
            for link in self.links:
                busy |= self.receive(link, now_sim, now_link) > 0
            if not busy or time.monotonic() >= deadline:
                return

    def rx_counters(self) -> RxCounters:
        total = RxCounters()
        self._add_counts(total, self._retired)
        for d in self._decoders.values():
            self._add_counts(total, d.counters)
        return total

    def flush(self) -> None:
        """Encode and send what the autopilot has queued, on every link."""
        for msg in self.autopilot.take_outgoing():
            data = self.encoder.encode(msg)
            for link in self.links:
                link.send(data)
            if self.tlog is not None:
                self.tlog.write(data)
            if msg.get_type() == "STATUSTEXT":
                log.info("vehicle %d: %s", self.sysid, msg.text)

    def close(self) -> None:
        for link in self.links:
            try:
                link.close()
            except OSError:
                pass
        self.links = []
