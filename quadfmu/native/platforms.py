"""The platforms quad_native.fmu carries, and how each binary is made.

The machine's own platform is compiled with its C compiler (or, without one, taken prebuilt from
the installed package when that binary was built from the same sources). The others are
cross-compiled with zig's C compiler (`zig cc`, from the `ziglang` package: the `native` extra),
which ships the C libraries and headers of every target: glibc for Linux, MinGW-w64 for Windows,
libSystem's for macOS. macOS gets one universal binary (x86-64 and arm64) under FMI 2.0's
`darwin64`, and one binary per architecture under FMI 3.0's names.
"""

from __future__ import annotations

import functools
import importlib.util
import os
import struct
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from .compiled import compiled, zig_identity


class NativeBuildError(RuntimeError):
    """No C compiler, or the sources did not compile; the message says which and how to fix it."""


@dataclass(frozen=True)
class Platform:
    """One binaries/ folder of the FMU: its name in FMI 2.0 and in FMI 3.0, zig's target(s)."""

    fmi2: str | None  # None: FMI 2.0 holds this binary inside another folder's (the universal darwin64)
    fmi3: str | None  # None: FMI 3.0 has no folder for it (darwin64's universal binary)
    targets: tuple[str, ...]  # zig targets; two make a universal Mach-O
    suffix: str

    def folder(self, fmi_version: int) -> str | None:
        return self.fmi2 if fmi_version == 2 else self.fmi3


# glibc 2.17 (2012): what manylinux2014 promises; the binary then loads on any Linux since
PLATFORMS = (
    Platform("linux64", "x86_64-linux", ("x86_64-linux-gnu.2.17",), ".so"),
    Platform("aarch64-linux", "aarch64-linux", ("aarch64-linux-gnu.2.17",), ".so"),
    Platform("win64", "x86_64-windows", ("x86_64-windows-gnu",), ".dll"),
    Platform("darwin64", None, ("x86_64-macos", "aarch64-macos"), ".dylib"),
    Platform(None, "x86_64-darwin", ("x86_64-macos",), ".dylib"),
    Platform(None, "aarch64-darwin", ("aarch64-macos",), ".dylib"),
)


def platforms_of(fmi_version: int) -> list[Platform]:
    """The platforms an FMU of this FMI version carries, the host's first."""
    chosen = [p for p in PLATFORMS if p.folder(fmi_version)]
    host = host_platform(fmi_version)
    return sorted(chosen, key=lambda p: p is not host)


def host_platform(fmi_version: int) -> Platform | None:
    """This machine's platform, or None if quad_native has no name for it."""
    import platform as stdlib_platform

    machine = stdlib_platform.machine().lower()
    arch = {"amd64": "x86_64", "x86_64": "x86_64", "arm64": "aarch64", "aarch64": "aarch64"}.get(machine)
    system = {"linux": "linux", "win32": "windows", "darwin": "darwin"}.get(sys.platform)
    if arch is None or system is None:
        return None
    fmi3 = f"{arch}-{system}"
    for p in PLATFORMS:
        if p.fmi3 == fmi3:
            if fmi_version == 3:
                return p
            return next((q for q in PLATFORMS if q.fmi2 == "darwin64"), None) if system == "darwin" else p
    return None


def zig_available() -> bool:
    """The `native` extra is installed: `python -m ziglang` is zig."""
    return importlib.util.find_spec("ziglang") is not None


def zig_cc(target: str) -> list[str]:
    return [sys.executable, "-m", "ziglang", "cc", "-target", target]


def cross_compile(platform: Platform, flags: tuple[str, ...], sources: Path, c_files: tuple[str, ...], target: Path,
                  work: Path, tag: str) -> None:
    """Compile quad_native for `platform` with zig cc (one binary per target, merged when universal;
    each kept by compiled.py, so the FMI 2.0 and 3.0 builds of one source compile it once)."""
    images = []
    for zig_target in platform.targets:
        # written by a relative name in a folder of its own: a Mach-O library carries the name it was
        # written as (its install name), so an absolute temporary path would make every build differ
        folder = work / zig_target
        folder.mkdir(parents=True, exist_ok=True)
        out = folder / f"quad_native{platform.suffix}"
        compiled(("zig", tag, zig_identity(), zig_target, *flags), out,
                 functools.partial(_zig_compile, zig_target, flags, sources, c_files))
        images.append(out.read_bytes())
    if len(images) == 1:
        target.write_bytes(images[0])
    else:
        write_universal(images, target)


def _zig_compile(zig_target: str, flags: tuple[str, ...], sources: Path, c_files: tuple[str, ...], out: Path) -> None:
    command = [*zig_cc(zig_target), *flags, "-s", "-shared", "-I", str(sources.resolve()), "-o", out.name,
               *(str((sources / name).resolve()) for name in c_files)]
    if "windows" not in zig_target:
        command.append("-lm")
    env = {**os.environ}
    # zig keeps its compiled C libraries in a cache; the default (~/.cache/zig) is fine, but a
    # read-only or missing home must not fail the build
    env.setdefault("ZIG_GLOBAL_CACHE_DIR", str(_zig_cache()))
    result = subprocess.run(command, capture_output=True, text=True, env=env, cwd=out.parent)
    if result.returncode != 0:
        raise NativeBuildError(f"cross-compiling quad_native for {zig_target} failed "
                               f"({' '.join(command)}):\n{result.stderr}")


def _zig_cache() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    folder = Path(base) / "zig"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        return folder
    except OSError:
        import tempfile

        return Path(tempfile.gettempdir()) / "quadfmu-zig-cache"


# Mach-O: the magic of a 64-bit little-endian image, and the CPU types of x86-64 and arm64
MH_MAGIC_64 = 0xFEEDFACF
FAT_MAGIC = 0xCAFEBABE
CPU_TYPE_X86_64 = 0x01000007
CPU_TYPE_ARM64 = 0x0100000C
_ALIGN = 14  # 16 KiB, the page size of arm64 macOS (x86-64's 4 KiB divides it)


def macho_cpu(image: bytes) -> tuple[int, int]:
    """(cputype, cpusubtype) of a thin 64-bit Mach-O image."""
    magic, cputype, cpusubtype = struct.unpack_from("<IiI", image)
    if magic != MH_MAGIC_64:
        raise ValueError(f"not a 64-bit Mach-O image (magic {magic:#x})")
    return cputype, cpusubtype


def write_universal(images: list[bytes], target: Path) -> None:
    """A universal ("fat") Mach-O of thin images, as lipo writes it: a big-endian table of
    (cputype, cpusubtype, offset, size, align), then each image on a 2^align boundary."""
    header = struct.pack(">II", FAT_MAGIC, len(images))
    table, body, offset = b"", b"", 1 << _ALIGN
    for image in images:
        cputype, cpusubtype = macho_cpu(image)
        table += struct.pack(">iIIII", cputype, cpusubtype, offset, len(image), _ALIGN)
        padding = (-len(image)) % (1 << _ALIGN)
        body += image + b"\0" * padding
        offset += len(image) + padding
    first = header + table
    target.write_bytes(first + b"\0" * ((1 << _ALIGN) - len(first)) + body)


def universal_slices(data: bytes) -> list[tuple[int, bytes]]:
    """(cputype, image) of each slice of a universal Mach-O."""
    magic, count = struct.unpack_from(">II", data)
    if magic != FAT_MAGIC:
        raise ValueError(f"not a universal Mach-O (magic {magic:#x})")
    slices = []
    for i in range(count):
        cputype, _, offset, size, _ = struct.unpack_from(">iIIII", data, 8 + 20 * i)
        slices.append((cputype, data[offset:offset + size]))
    return slices
