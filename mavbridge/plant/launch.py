"""Start a PX4 or ArduCopter SITL binary for the plant, each in a fresh working directory.

PX4 is given as its folder (bin/px4 and etc/, as in shared/sitl/px4). A copy is made first, so
the source may be read-only, and its module links (bin/px4-<module> -> px4) are restored where
the copy holds them as small files naming their target. ArduCopter is given as its binary; its
defaults are the `params/` files beside it unless others are named.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

from quadfmu.core.codes import Frame

PX4_AIRFRAME = 10016  # none_iris: quad X with no Gazebo (4001 needs Gazebo in SITL)
JSON_MODEL = "JSON:127.0.0.1"  # ArduPilot SITL's physics over the JSON interface: the plant


def prepare_px4(source: Path, workdir: Path) -> Path:
    """A runnable copy of a PX4 SITL folder in workdir; returns its px4 binary."""
    source, workdir = Path(source), Path(workdir)
    if not (source / "bin" / "px4").is_file():
        raise FileNotFoundError(f"PX4 folder {str(source)!r} has no bin/px4")
    target = workdir / "px4"
    shutil.copytree(source, target, symlinks=True)
    for f in (target / "bin").glob("px4-*"):
        if f.is_file() and not f.is_symlink() and f.stat().st_size < 64 and f.read_text().strip() == "px4":
            f.unlink()
            f.symlink_to("px4")
    return target / "bin" / "px4"


def px4_command(px4: Path, instance: int, workdir: Path) -> list[str]:
    rootfs = Path(workdir) / f"rootfs{instance}"
    rootfs.mkdir(parents=True, exist_ok=True)
    return [str(px4), "-d", "-i", str(instance), "-w", str(rootfs), str(px4.parent.parent / "etc")]


def read_param_file(path: Path) -> dict[str, str]:
    """NAME VALUE lines (ArduPilot .parm or mavbridge's PX4 .params); '#' starts a comment."""
    values = {}
    for number, line in enumerate(Path(path).read_text().splitlines(), start=1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        parts = text.replace(",", " ").split()
        if len(parts) != 2:
            raise ValueError(f"{path}:{number}: expected NAME VALUE, got {line!r}")
        values[parts[0]] = parts[1]
    return values


def start_px4(source: Path, instance: int, workdir: Path, params: dict | None = None,
              log_path: Path | None = None, airframe: int = PX4_AIRFRAME,
              env: dict | None = None) -> subprocess.Popen:
    """PX4 SITL instance `instance` (airframe 10016 unless told) with PX4_PARAM_<NAME> overrides
    and further environment variables `env` (PX4_SIM_SPEED_FACTOR, say)."""
    workdir = Path(workdir)
    px4 = workdir / "px4" / "bin" / "px4"
    if not px4.exists():
        px4 = prepare_px4(source, workdir)
    env = dict(os.environ, **(env or {}), PX4_SYS_AUTOSTART=str(airframe))
    env.update({f"PX4_PARAM_{name}": str(value) for name, value in (params or {}).items()})
    log = open(log_path or workdir / f"px4-{instance}.log", "w")  # noqa: SIM115 - the child owns it
    try:
        return subprocess.Popen(px4_command(px4, instance, workdir), cwd=str(workdir), env=env, stdout=log,
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    finally:
        log.close()


def ardupilot_command(binary: Path, instance: int, defaults: list[Path], speedup: float,
                      home: tuple | None = None, model: str = JSON_MODEL) -> list[str]:
    cmd = [str(binary), "--model", model, "--speedup", f"{speedup:g}", "-w",
           "--defaults", ",".join(str(d) for d in defaults), "-I", str(instance), "--serial0", "tcp:0"]
    if home is not None:
        cmd += ["--home", ",".join(f"{v:.9g}" for v in (*home, 0.0))]
    return cmd


def default_ardupilot_defaults(binary: Path, frame: int) -> list[Path]:
    """ArduCopter's stock copter.parm (plus), with copter-X.parm on top for the X frame."""
    params = Path(binary).resolve().parent / "params"
    files = [params / "copter.parm"] + ([params / "copter-X.parm"] if frame == Frame.X else [])
    for f in files:
        if not f.is_file():
            raise FileNotFoundError(f"ArduCopter defaults {str(f)!r} not found")
    return files


def start_ardupilot(binary: Path, instance: int, workdir: Path, defaults: list[Path], speedup: float = 1.0,
                    home: tuple | None = None, log_path: Path | None = None,
                    model: str = JSON_MODEL) -> subprocess.Popen:
    """ArduCopter SITL instance `instance` in its own working directory, on the JSON interface
    (the plant's) unless another SITL model is named (`quad`: ArduPilot's own physics)."""
    workdir = Path(workdir) / f"ardupilot{instance}"
    workdir.mkdir(parents=True, exist_ok=True)
    binary = Path(binary)
    if not os.access(binary, os.X_OK):
        raise PermissionError(f"ArduCopter binary {str(binary)!r} is not executable")
    log = open(log_path or workdir / "arducopter.log", "w")  # noqa: SIM115 - the child owns it
    try:
        return subprocess.Popen(ardupilot_command(binary, instance, defaults, speedup, home, model), cwd=str(workdir),
                                stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    finally:
        log.close()


def stop_process(proc: subprocess.Popen, timeout: float = 10.0) -> None:
    """SIGTERM, and SIGKILL if it has not gone within `timeout` s (an autopilot, a plant)."""
    if proc.poll() is not None:
        return
    proc.terminate()
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=timeout)
