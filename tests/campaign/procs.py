"""Processes as /proc shows them, for the campaign tests: what runs below a process, and which of
a set still runs (a pid with its start time, so a pid reused later is not taken for the old one)."""

from __future__ import annotations

from pathlib import Path


def stat(pid: int) -> list[str] | None:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None


def descendants(pid: int) -> dict[int, str]:
    """pid -> start time of every process below pid (the start time tells a pid reused later)."""
    children: dict[int, list[tuple[int, str]]] = {}
    for entry in Path("/proc").glob("[0-9]*/stat"):
        fields = stat(int(entry.parent.name))
        if fields:
            children.setdefault(int(fields[1]), []).append((int(entry.parent.name), fields[19]))
    found, todo = {}, [pid]
    while todo:
        for child, started in children.get(todo.pop(), []):
            found[child] = started
            todo.append(child)
    return found


def started(pids: list[int]) -> dict[int, str]:
    """pid -> start time of those of pids that exist now."""
    return {pid: fields[19] for pid in pids if (fields := stat(pid))}


def command(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def alive(procs: dict[int, str]) -> dict[int, str]:
    """Those of procs still running (not zombies, not a new process under a reused pid), with
    their states and command lines."""
    running = {}
    for pid, started in procs.items():
        fields = stat(pid)
        if fields and fields[0] != "Z" and fields[19] == started:
            running[pid] = f"{fields[0]} {command(pid)}"
    return running
