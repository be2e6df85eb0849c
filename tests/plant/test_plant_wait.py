"""The plant loop's wait: at --speed 0 it polls for POLL_BEFORE_BLOCKING, then blocks in select;
either way it returns what became readable, and it returns by its timeout when nothing did."""

from __future__ import annotations

import socket
import threading
import time

import pytest

from mavbridge.plant.lockstep import POLL_BEFORE_BLOCKING, wait_readable


@pytest.fixture
def pair():
    receiver = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    receiver.bind(("127.0.0.1", 0))
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    yield receiver, sender
    receiver.close()
    sender.close()


def _send_later(sender, address, delay: float) -> threading.Thread:
    thread = threading.Thread(target=lambda: (time.sleep(delay), sender.sendto(b"frame", address)))
    thread.start()
    return thread


@pytest.mark.parametrize("poll", [0.0, POLL_BEFORE_BLOCKING])
def test_a_datagram_already_waiting_is_returned_at_once(pair, poll):
    receiver, sender = pair
    sender.sendto(b"frame", receiver.getsockname())
    time.sleep(0.01)
    assert wait_readable([receiver.fileno()], 5.0, poll) == [receiver.fileno()]


@pytest.mark.parametrize("delay", [0.0005, 0.05])  # inside the polling window, and after it (blocking)
def test_a_datagram_that_comes_while_waiting_is_returned(pair, delay):
    receiver, sender = pair
    thread = _send_later(sender, receiver.getsockname(), delay)
    start = time.monotonic()
    ready = wait_readable([receiver.fileno()], 5.0, POLL_BEFORE_BLOCKING)
    waited = time.monotonic() - start
    thread.join(timeout=5)
    assert ready == [receiver.fileno()]
    assert waited < 4.0  # woken by the datagram, not by the timeout
    assert receiver.recv(100) == b"frame"


@pytest.mark.parametrize("poll", [0.0, POLL_BEFORE_BLOCKING, 1.0])
def test_nothing_readable_returns_empty_by_the_timeout(pair, poll):
    receiver, _ = pair
    start = time.monotonic()
    assert wait_readable([receiver.fileno()], 0.05, poll) == []
    waited = time.monotonic() - start
    assert 0.045 <= waited < 0.6  # a poll window (1 s) longer than the timeout does not extend it
