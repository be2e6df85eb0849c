"""The view's server on a real socket: the page and its files, the scene, the live stream.

A browser that stops reading must not hold up the others (nor the flight, which only stores).
"""

from __future__ import annotations

import json
import re
import socket
import threading
import time
import urllib.request

import pytest

from quadfmu.view.feed import LiveFeed
from quadfmu.view.geometry import preset_geometry, vehicle_geometry
from quadfmu.view.server import STATIC, ViewServer


@pytest.fixture
def live():
    feed = LiveFeed(2)
    server = ViewServer({"title": "t", "vehicles": [preset_geometry("paper"), preset_geometry("iris")]}, feed=feed,
                        rate=200.0).start()
    yield feed, server
    server.close()


def _get(url: str) -> tuple[int, str, bytes]:
    try:
        with urllib.request.urlopen(url, timeout=10) as r:
            return r.status, r.headers["Content-Type"], r.read()
    except urllib.error.HTTPError as error:
        return error.code, error.headers["Content-Type"], error.read()


class Stream:
    """A raw client of /events: reads server-sent events line by line."""

    def __init__(self, server: ViewServer, receive_buffer: int | None = None) -> None:
        self.sock = socket.socket()
        if receive_buffer:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, receive_buffer)
        self.sock.settimeout(10)
        self.sock.connect(server.server_address)
        self.sock.sendall(b"GET /events HTTP/1.1\r\nHost: x\r\n\r\n")
        self.file = self.sock.makefile("rb")
        assert self.file.readline().startswith(b"HTTP/1.1 200")

    def next_message(self) -> dict:
        while True:
            line = self.file.readline()
            assert line, "the stream ended"
            if line.startswith(b"data: "):
                return json.loads(line[6:])

    def close(self) -> None:
        self.file.close()
        self.sock.close()


def test_the_page_its_files_and_the_scene_are_served_from_the_package(live):
    _, server = live
    status, kind, body = _get(server.url)
    assert status == 200 and kind.startswith("text/html") and b'"three": "/static/three.module.min.js"' in body
    status, kind, body = _get(server.url + "static/three.module.min.js")
    assert status == 200 and kind.startswith("text/javascript") and body.startswith(b"/**\n * @license")
    assert _get(server.url + "static/../server.py")[0] == 404 and _get(server.url + "replay.json")[0] == 404
    status, kind, body = _get(server.url + "scene.json")
    scene = json.loads(body)
    assert scene["mode"] == "live" and [v["frame"] for v in scene["vehicles"]] == ["plus", "x"]
    assert scene["vehicles"][1]["arm"] == pytest.approx(0.247)


def test_the_page_loads_nothing_from_elsewhere():
    """Every address the page names is on its own server: it works with no network at all."""
    html = STATIC.joinpath("index.html").read_text()
    assert re.findall(r'(?:src|href)="([^"]*)"', html) == ["data:,", "/static/view.css", "/static/view.js"]
    for name in ("view.js", "OrbitControls.js"):
        imports = re.findall(r"^(?:import|export)\b[^;]*?\bfrom '([^']+)';", STATIC.joinpath(name).read_text(), re.M)
        assert imports and all(i == "three" or i.startswith("/static/") for i in imports), imports
    assert "http" not in STATIC.joinpath("view.js").read_text()


def test_the_stream_carries_each_vehicles_latest_state_without_nan(live):
    feed, server = live
    feed.store(0, 1.5, {"x": 1.0, "z": float("nan"), "armed": True, "motors": (0.5, 0.5, 0.5, 0.5)})
    stream = Stream(server)
    try:
        first = stream.next_message()
        assert first["vehicles"][1] is None
        assert first["vehicles"][0] | {"wall": 0} == {"wall": 0, "t": 1.5, "x": 1.0, "z": None, "armed": True,
                                                       "motors": [0.5] * 4}
        feed.store(1, 2.0, {"x": -3.0})
        assert stream.next_message()["vehicles"][1]["x"] == -3.0
    finally:
        stream.close()


def test_a_browser_that_stops_reading_holds_up_neither_the_flight_nor_the_other_browsers(live):
    feed, server = live
    big = {f"v{i}": float(i) for i in range(2000)}  # ~30 kB a message, to fill the stalled socket fast
    stalled = [Stream(server, receive_buffer=4096) for _ in range(3)]
    reader = Stream(server)
    stop = threading.Event()
    stored = [0]

    def fly() -> None:  # the flight's loop: stores as fast as it can, and never waits
        while not stop.is_set():
            stored[0] += 1
            feed.store(0, stored[0] * 0.004, {**big, "step": stored[0]})
            time.sleep(0.001)

    flight = threading.Thread(target=fly, daemon=True)
    flight.start()
    try:
        deadline = time.monotonic() + 20
        seen = []
        while len(seen) < 200 and time.monotonic() < deadline:
            state = reader.next_message()["vehicles"][0]
            if state is not None:
                seen.append(state["step"])
        # the reading browser kept getting newer states while three others read nothing
        assert len(seen) == 200 and seen == sorted(seen) and seen[-1] > seen[0] + 100
    finally:
        stop.set()
        flight.join(timeout=5)
        for s in (*stalled, reader):
            s.close()


def test_a_server_is_live_or_a_replay():
    with pytest.raises(ValueError, match="one of them"):
        ViewServer({"vehicles": []})


def test_the_drawn_vehicle_follows_its_parameters():
    plus = vehicle_geometry({"l": 0.3, "frame": 1})
    assert [(round(r["x"], 6), round(r["y"], 6), r["spin"]) for r in plus["rotors"]] == [
        (0, 0.3, 1), (-0.3, 0, -1), (0, -0.3, 1), (0.3, 0, -1)]
    x = vehicle_geometry({"l": 0.3, "frame": 2, "spin_direction": -1, "rotor_radius": 0.12})
    assert x["frame"] == "x" and x["rotor_radius"] == 0.12 and [r["spin"] for r in x["rotors"]] == [-1, 1, -1, 1]
    assert x["rotors"][0]["x"] == pytest.approx(0.3 / 2**0.5) and x["rotors"][0]["y"] == pytest.approx(0.3 / 2**0.5)
