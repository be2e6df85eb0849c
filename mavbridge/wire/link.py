"""Links: pymavlink connection strings -> non-blocking transports that move bytes, nothing else.

    udpout:HOST:PORT   send to HOST:PORT (always there), take packets from anyone (PX4 SITL's links)
    udpin:HOST:PORT    listen on HOST:PORT, send to the last peer heard (also `udp:`)
    udpbcast:HOST:PORT broadcast to HOST:PORT
    tcp:HOST:PORT      connect (retried every second while it fails)
    tcpin:HOST:PORT    accept TCP clients
    anything else      handed to pymavlink's mavutil (serial ports such as /dev/ttyUSB0,57600)

Sockets bind to loopback unless the connection string itself names another address. No call
blocks: receiving reads at most `budget` chunks and returns; a send that would block is dropped
(and counted), as a radio would drop it.
"""

from __future__ import annotations

import errno
import ipaddress
import logging
import os
import socket
import time
from dataclasses import dataclass

from .codec import MAX_CHUNK

log = logging.getLogger(__name__)

LOOPBACK = "127.0.0.1"
ANY = "0.0.0.0"
UDP_SCHEMES = ("udpin", "udp", "udpout", "udpbcast")
TCP_SCHEMES = ("tcp", "tcpin")
RECEIVE_BUFFER = 1 << 20  # bytes of kernel buffer to ride out bursts
TCP_RECONNECT = 1.0  # s


@dataclass(frozen=True)
class Endpoint:
    scheme: str
    host: str
    port: int
    text: str

    def shifted(self, offset: int) -> Endpoint:
        """The same endpoint with its port moved by `offset` (instance i uses port + i)."""
        if offset == 0 or self.scheme not in UDP_SCHEMES + TCP_SCHEMES:
            return self
        port = self.port + offset
        if not 0 < port < 65536:
            raise ValueError(f"connection {self.text!r}: port {port} for instance offset {offset} is out of range")
        return Endpoint(self.scheme, self.host, port, f"{self.scheme}:{self.host}:{port}")


def parse_endpoint(text: str) -> Endpoint:
    """Parse a connection string; raises ValueError naming it."""
    t = text.strip()
    scheme, sep, rest = t.partition(":")
    if not sep or scheme not in UDP_SCHEMES + TCP_SCHEMES:
        if not t:
            raise ValueError("empty connection string")
        return Endpoint("mavutil", t, 0, t)  # serial and the rest: pymavlink decides
    host, sep, port_text = rest.rpartition(":")
    if not sep:
        raise ValueError(f"connection {text!r}: expected {scheme}:HOST:PORT")
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f"connection {text!r}: port {port_text!r} is not a number") from None
    if not 0 < port < 65536:
        raise ValueError(f"connection {text!r}: port {port} out of range 1..65535")
    if scheme == "udp":
        scheme = "udpin"
    if not host:
        host = LOOPBACK if scheme in ("udpin", "tcpin") else ""
        if not host:
            raise ValueError(f"connection {text!r}: no host")
    try:
        resolve(host)
    except OSError:
        raise ValueError(f"connection {text!r}: cannot resolve host {host!r}") from None
    return Endpoint(scheme, host, port, t)


def resolve(host: str) -> str:
    return socket.getaddrinfo(host, None, socket.AF_INET, socket.SOCK_DGRAM)[0][4][0]


def is_loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(resolve(host)).is_loopback
    except (OSError, ValueError):
        return False


class Link:
    """Base class: a transport that sends bytes and hands back received chunks."""

    stream = False  # True: byte stream (parse with a remainder); False: datagrams

    def __init__(self, endpoint: Endpoint) -> None:
        self.endpoint = endpoint
        self.sent = 0
        self.dropped = 0
        self.received = 0

    @property
    def name(self) -> str:
        return self.endpoint.text

    def filenos(self) -> list[int]:
        return []

    def send(self, data: bytes) -> None:
        raise NotImplementedError

    def receive(self, budget: int) -> list[tuple[object, bytes]]:
        """Up to `budget` chunks as (source key, bytes); never blocks."""
        raise NotImplementedError

    def source_keys(self) -> set | None:
        """The source keys that can still send (None: any key, they never go away)."""
        return None

    def close(self) -> None:
        pass


class UdpLink(Link):
    def __init__(self, endpoint: Endpoint, local_port: int | None = None) -> None:
        super().__init__(endpoint)
        self.mode = {"udpin": "in", "udpout": "out", "udpbcast": "bcast"}[endpoint.scheme]
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER)
            if self.mode == "in":
                sock.bind((resolve(endpoint.host), endpoint.port))
                self.remote = None
            else:
                if self.mode == "bcast":
                    sock.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
                bind_host = LOOPBACK if self.mode == "out" and is_loopback(endpoint.host) else ANY
                self._bind_local(sock, bind_host, local_port)
                self.remote = (resolve(endpoint.host), endpoint.port)
            sock.setblocking(False)
        except OSError:
            sock.close()
            raise
        self.sock = sock
        self.local = sock.getsockname()

    @staticmethod
    def _bind_local(sock: socket.socket, host: str, port: int | None) -> None:
        if port:
            try:
                sock.bind((host, port))
                return
            except OSError as error:
                if error.errno != errno.EADDRINUSE:
                    raise
        sock.bind((host, 0))

    def filenos(self) -> list[int]:
        return [self.sock.fileno()]

    def send(self, data: bytes) -> None:
        if self.remote is None:
            return
        try:
            self.sock.sendto(data, self.remote)
            self.sent += 1
        except OSError:  # nobody listening (ICMP), buffer full, network down: drop it
            self.dropped += 1

    def receive(self, budget: int) -> list[tuple[object, bytes]]:
        out = []
        for _ in range(budget):
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:
                continue
            except OSError:
                break
            if self.mode == "in":
                self.remote = addr
            self.received += 1
            out.append((None, data))
        return out

    def close(self) -> None:
        self.sock.close()


class _TcpPeer:
    def __init__(self, sock: socket.socket, key: object) -> None:
        self.sock = sock
        self.key = key


class TcpLink(Link):
    """tcp: (client, reconnecting) or tcpin: (server, many clients); each peer is its own stream."""

    stream = True

    def __init__(self, endpoint: Endpoint) -> None:
        super().__init__(endpoint)
        self.server = endpoint.scheme == "tcpin"
        self.peers: list[_TcpPeer] = []
        self.listener = None
        self._next_try = 0.0
        self._count = 0
        if self.server:
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                s.bind((resolve(endpoint.host), endpoint.port))
                s.listen(8)
                s.setblocking(False)
            except OSError:
                s.close()
                raise
            self.listener = s
        else:
            self._connect()

    def _connect(self) -> None:
        """Start a connection; a failure (refused, no descriptors, name lookup) waits for the next try."""
        self._next_try = time.monotonic() + TCP_RECONNECT
        try:
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        except OSError:
            return
        try:
            s.setblocking(False)
            err = s.connect_ex((resolve(self.endpoint.host), self.endpoint.port))
            if err not in (0, errno.EINPROGRESS):
                s.close()
                return
            s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        except OSError:
            s.close()
            return
        self._add_peer(s)

    def _add_peer(self, sock: socket.socket) -> None:
        self._count += 1
        self.peers.append(_TcpPeer(sock, self._count))

    def filenos(self) -> list[int]:
        fds = [p.sock.fileno() for p in self.peers]
        return fds + ([self.listener.fileno()] if self.listener is not None else [])

    def _drop(self, peer: _TcpPeer) -> None:
        peer.sock.close()
        self.peers.remove(peer)

    def source_keys(self) -> set:
        return {p.key for p in self.peers}

    def send(self, data: bytes) -> None:
        for peer in list(self.peers):
            try:
                n = peer.sock.send(data)
                if n < len(data):  # never leave half a packet in the stream
                    self._drop(peer)
                    self.dropped += 1
                else:
                    self.sent += 1
            except (BlockingIOError, InterruptedError):
                self.dropped += 1
            except OSError as error:
                self.dropped += 1
                if error.errno != errno.ENOTCONN:  # ENOTCONN: still connecting
                    self._drop(peer)

    def receive(self, budget: int) -> list[tuple[object, bytes]]:
        if self.listener is not None:
            for _ in range(4):
                try:
                    s, _addr = self.listener.accept()
                except OSError:  # nothing waiting (BlockingIOError), or a client gone before accept
                    break
                try:
                    s.setblocking(False)
                    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                except OSError:  # reset already
                    s.close()
                    continue
                self._add_peer(s)
        elif not self.peers and time.monotonic() >= self._next_try:
            self._connect()
        out = []
        for peer in list(self.peers):
            for _ in range(budget):
                try:
                    data = peer.sock.recv(MAX_CHUNK)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    self._drop(peer)
                    break
                if not data:
                    self._drop(peer)
                    break
                self.received += 1
                out.append((peer.key, data))
        return out

    def close(self) -> None:
        for peer in list(self.peers):
            self._drop(peer)
        if self.listener is not None:
            self.listener.close()


class MavutilLink(Link):
    """Any other pymavlink connection (serial ports...), used only as a byte transport."""

    stream = True

    def __init__(self, endpoint: Endpoint) -> None:
        super().__init__(endpoint)
        os.environ.setdefault("MAVLINK20", "1")
        from pymavlink import mavutil

        device, _, baud = endpoint.text.partition(",")
        kwargs = {"baud": int(baud)} if baud else {}
        self.conn = mavutil.mavlink_connection(device, **kwargs)

    def filenos(self) -> list[int]:
        fd = getattr(self.conn, "fd", None)
        return [fd] if isinstance(fd, int) and fd >= 0 else []

    def send(self, data: bytes) -> None:
        try:
            self.conn.write(data)
            self.sent += 1
        except Exception:
            self.dropped += 1
            log.debug("send failed; %d bytes dropped and counted", len(data), exc_info=True)

    def receive(self, budget: int) -> list[tuple[object, bytes]]:
        out = []
        for _ in range(budget):
            try:
                data = self.conn.recv(MAX_CHUNK)
            except Exception:  # noqa: BLE001
                break
            if not data:
                break
            self.received += 1
            out.append((None, bytes(data)))
        return out

    def close(self) -> None:
        try:
            self.conn.close()
        except Exception:  # noqa: BLE001
            pass


def open_link(endpoint: Endpoint, local_port: int | None = None) -> Link:
    """Open a link; `local_port` is the preferred local port of a udpout link (PX4's 18570 + i)."""
    if endpoint.scheme in ("udpin", "udpout", "udpbcast"):
        return UdpLink(endpoint, local_port)
    if endpoint.scheme in TCP_SCHEMES:
        return TcpLink(endpoint)
    return MavutilLink(endpoint)
