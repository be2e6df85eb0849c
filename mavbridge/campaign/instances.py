"""Instance numbers for runs that share a machine without root or network namespaces.

Each run's autopilot takes the ports of its instance number (PX4 `-i N`, ArduPilot `-I N`) and
the plant the simulator port of the same number. A number is taken by holding an exclusive
flock on its file in a per-user folder (released by the kernel when the holder dies, however it
dies), and only if every port of that number is free right now and no PX4 holds its lock file:
so two campaigns, a campaign and a test run, or a campaign and a hand-started SITL on instance 0
never meet. The numbers of both autopilots are taken from one pool; their port sets do not
overlap for numbers up to MAX_INSTANCE.
"""

from __future__ import annotations

import errno
import fcntl
import os
import socket
import time
from pathlib import Path

FIRST_INSTANCE = 1  # 0 is what a SITL started by hand uses
MAX_INSTANCE = 99
TCP, UDP = socket.SOCK_STREAM, socket.SOCK_DGRAM
MACHINE_TMP = Path("/tmp")  # PX4 keeps /tmp/px4_lock-N there whatever TMPDIR says


def px4_ports(n: int) -> list[tuple[int, int]]:
    """What PX4 instance n and its plant bind: simulator TCP, the GCS, offboard, payload and gimbal links (UDP)."""
    return [(TCP, 4560 + n), (UDP, 18570 + n), (UDP, 14580 + n), (UDP, 14280 + n), (UDP, 13030 + n)]


def ardupilot_ports(n: int) -> list[tuple[int, int]]:
    """What ArduCopter instance n and its plant bind: serial 0-2 (TCP), RC input, physics, IRLock (UDP)."""
    base = 10 * n
    return [(TCP, 5760 + base), (TCP, 5762 + base), (TCP, 5763 + base), (UDP, 5501 + base), (UDP, 9002 + base),
            (UDP, 9005 + base)]


PORTS = {"px4": px4_ports, "ardupilot": ardupilot_ports}


def lock_folder() -> Path:
    """$MAVBRIDGE_INSTANCE_LOCKS, else a folder of this user's in /tmp: the same for every process
    of the machine whatever its TMPDIR (as PX4's own lock files are)."""
    folder = Path(os.environ.get("MAVBRIDGE_INSTANCE_LOCKS") or MACHINE_TMP / f"mavbridge-instances-{os.getuid()}")
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    return folder


def port_free(kind: int, port: int) -> bool:
    with socket.socket(socket.AF_INET, kind) as s:
        try:
            s.bind(("", port))  # both autopilots bind every interface
        except OSError:
            return False
    return True


def px4_lock_free(n: int) -> bool:
    """No running PX4 holds /tmp/px4_lock-n (PX4 flocks it for as long as it runs)."""
    path = MACHINE_TMP / f"px4_lock-{n}"
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        return True
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        fcntl.flock(fd, fcntl.LOCK_UN)
        return True
    except OSError:
        return False
    finally:
        os.close(fd)


class Instance:
    """A held instance number: `number`, released by `release()` (or by the holder's death)."""

    def __init__(self, number: int, fd: int) -> None:
        self.number = number
        self._fd = fd

    def release(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)  # closing drops the flock
            self._fd = -1

    def __enter__(self) -> Instance:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def instance_free(autopilot: str, n: int) -> bool:
    return all(port_free(kind, port) for kind, port in PORTS[autopilot](n)) and (autopilot != "px4"
                                                                               or px4_lock_free(n))


def acquire(autopilot: str, timeout: float = 120.0, first: int = FIRST_INSTANCE, last: int = MAX_INSTANCE) -> Instance:
    """The lowest free instance number for `autopilot`, held until released; waits up to `timeout` s for one."""
    if autopilot not in PORTS:
        raise ValueError(f"autopilot {autopilot!r}: expected one of {', '.join(PORTS)}")
    folder = lock_folder()
    deadline = time.monotonic() + timeout
    while True:
        for n in range(first, last + 1):
            fd = os.open(folder / f"{n}.lock", os.O_RDWR | os.O_CREAT, 0o600)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as error:
                os.close(fd)
                if error.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    continue
                raise
            if instance_free(autopilot, n):
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()}\n".encode())
                return Instance(n, fd)
            os.close(fd)
        if time.monotonic() > deadline:
            raise TimeoutError(f"no free {autopilot} instance number in {first}..{last} within {timeout:g} s "
                               f"(locks in {folder})")
        time.sleep(0.5)
