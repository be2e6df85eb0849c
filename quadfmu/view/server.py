"""The view's HTTP server: the page, its scene, the live stream and the replay data, on 127.0.0.1.

    GET /              the page (static/index.html)
    GET /static/NAME   the page's scripts, style and three.js, from inside the package
    GET /scene.json    what to draw: the vehicles' geometry, the wind, live or replay
    GET /replay.json   a replay's time series (replay only)
    GET /events        the live state as server-sent events, at most `rate` messages a second

Every request has its own thread (daemon), so a slow or stalled browser holds up only its own
stream: a write that takes longer than SEND_TIMEOUT drops that browser, which reconnects by
itself. The flight's loop never waits for the server: it only stores into the LiveFeed.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources

from .feed import LiveFeed, finite

log = logging.getLogger("quadfmu.view")
STATIC = resources.files(__package__).joinpath("static")
CONTENT_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
                 ".css": "text/css; charset=utf-8", ".txt": "text/plain; charset=utf-8"}
RATE = 30.0  # live messages a second, at most (a browser draws ~60 frames a second; 30 moves smoothly)
SEND_TIMEOUT = 5.0  # s a browser may take to accept one message before its stream is dropped
KEEPALIVE = 10.0  # s between comment lines when nothing changes, so a dropped browser is noticed


def _static_names() -> set[str]:
    return {f.name for f in STATIC.iterdir() if f.is_file()}


class _Handler(BaseHTTPRequestHandler):
    server: ViewServer  # type: ignore[assignment]
    protocol_version = "HTTP/1.1"

    def log_message(self, format: str, *args) -> None:
        log.debug("%s " + format, self.address_string(), *args)

    def _send(self, body: bytes, content_type: str, status: int = 200) -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.wfile.write(body)

    def do_GET(self) -> None:
        path = self.path.split("?", 1)[0]
        view = self.server
        try:
            if path in ("/", "/index.html"):
                self._send(STATIC.joinpath("index.html").read_bytes(), CONTENT_TYPES[".html"])
            elif path.startswith("/static/") and path[8:] in view.static_names:
                name = path[8:]
                self._send(STATIC.joinpath(name).read_bytes(),
                           CONTENT_TYPES.get(name[name.rfind("."):], "application/octet-stream"))
            elif path == "/scene.json":
                self._send(view.scene_json, "application/json")
            elif path == "/replay.json" and view.replay_json is not None:
                self._send(view.replay_json, "application/json")
            elif path == "/events" and view.feed is not None:
                self._stream(view.feed)
            else:
                self._send(f"not found: {path}\n".encode(), CONTENT_TYPES[".txt"], 404)
        except (BrokenPipeError, ConnectionResetError, TimeoutError):
            self.close_connection = True  # the browser went away: nothing to tell anyone

    def _stream(self, feed: LiveFeed) -> None:
        self.connection.settimeout(SEND_TIMEOUT)
        self.send_response(200)
        self.send_header("Content-Type", "text/event-stream")
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.close_connection = True
        sent, last_write = -1, 0.0
        interval = 1.0 / self.server.rate
        while not self.server.stopping.is_set():
            count, body = feed.message()
            now = time.monotonic()
            if count != sent and body:
                self.wfile.write(b"data: " + body + b"\n\n")
                sent, last_write = count, now
            elif now - last_write > KEEPALIVE:
                self.wfile.write(b": keepalive\n\n")
                last_write = now
            self.server.stopping.wait(interval)


class ViewServer(ThreadingHTTPServer):
    """Serves one scene, live (a LiveFeed) or a replay, until `close`."""

    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, scene: dict, feed: LiveFeed | None = None, replay: dict | None = None,
                 host: str = "127.0.0.1", port: int = 0, rate: float = RATE) -> None:
        if (feed is None) == (replay is None):
            raise ValueError("a view is live (feed) or a replay (replay), one of them")
        super().__init__((host, port), _Handler)
        self.feed = feed
        self.rate = rate
        self.stopping = threading.Event()
        self.static_names = _static_names()
        self.scene_json = json.dumps(finite({**scene, "mode": "live" if feed else "replay", "rate": rate})).encode()
        self.replay_json = None if replay is None else json.dumps(finite(replay), separators=(",", ":")).encode()
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        return f"http://{host}:{port}/"

    def start(self) -> ViewServer:
        """Serve in a background thread (daemon); returns self."""
        self._thread = threading.Thread(target=self.serve_forever, kwargs={"poll_interval": 0.2}, daemon=True,
                                        name="quadfmu-view")
        self._thread.start()
        return self

    def close(self) -> None:
        self.stopping.set()
        if self._thread is not None:
            self.shutdown()
            self._thread.join(timeout=5)
        self.server_close()
