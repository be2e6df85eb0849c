"""quad_native.fmu for every platform, from this one Linux x86-64 machine: the win64 DLL runs
under Wine and the aarch64 library under qemu-user, each loaded by the C host of docs/c_host/
compiled for that platform, and gives Linux's results; macOS's universal binary is checked for
its format, architectures and FMI exports (no Mac here).

Wine and qemu are optional locally (the tests say why they skip); CI installs them and sets
QUADFMU_REQUIRE_CROSS=1, so there they must run."""

from __future__ import annotations

import os
import shutil
import struct
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu
from page_commands import commands, words
from test_native_c_host import C_HOST, build_c_host, run_c_host

from quadfmu.cli import main
from quadfmu.native.platforms import CPU_TYPE_ARM64, CPU_TYPE_X86_64, universal_slices, zig_available, zig_cc

REPO = Path(__file__).resolve().parents[2]
REQUIRED = os.environ.get("QUADFMU_REQUIRE_CROSS") == "1"
FMI2_FOLDERS = {"linux64": ".so", "aarch64-linux": ".so", "win64": ".dll", "darwin64": ".dylib"}
FMI3_FOLDERS = {"x86_64-linux": ".so", "aarch64-linux": ".so", "x86_64-windows": ".dll", "x86_64-darwin": ".dylib",
                "aarch64-darwin": ".dylib"}
AARCH64_SYSROOT = Path("/usr/aarch64-linux-gnu")  # Debian's libc6-arm64-cross: the loader and libc for qemu
FMI_EXPORTS = ("fmi2Instantiate", "fmi2DoStep", "fmi2GetReal", "fmi2SerializeFMUstate", "fmi2FreeInstance",
               "fmi3InstantiateCoSimulation", "fmi3DoStep", "fmi3GetFloat64", "fmi3SerializeFMUState")


def missing(reason: str) -> None:
    """Skip for a missing tool, unless CI requires the cross-platform tests to run."""
    if REQUIRED:
        pytest.fail(f"QUADFMU_REQUIRE_CROSS=1 but {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="session")
def all_platforms(tmp_path_factory, native_fmu):  # native_fmu: skips without a C compiler
    """docs/native.md's two every-platform lines, as typed, in one folder: FMI 2.0, then 3.0."""
    if not zig_available():
        missing("no cross compiler: pip install 'quadfmu[native]' (ziglang)")
    folder = tmp_path_factory.mktemp("all_platforms")
    env = dict(os.environ, PATH=os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")]))
    shown = [c for c in commands(REPO / "docs" / "native.md") if words(c).startswith("quadfmu build --native")]
    for wanted in ("quadfmu build --native", "quadfmu build --native --fmi-version 3"):
        command = next(c for c in shown if words(c) == wanted)
        done = subprocess.run(["bash", "-c", command], cwd=folder, env=env, capture_output=True, text=True, timeout=900)
        assert done.returncode == 0, done.stderr
    return folder / "quad_native.fmu", folder / "quad_native_fmi3.fmu"


def members(fmu: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(fmu) as z:
        return {name: z.read(name) for name in z.namelist() if name.startswith("binaries/")}


def test_one_fmu_carries_every_platform_and_its_sources(all_platforms):
    fmi2, fmi3 = all_platforms
    for fmu, folders in ((fmi2, FMI2_FOLDERS), (fmi3, FMI3_FOLDERS)):
        assert validate_fmu(str(fmu)) == []
        assert set(members(fmu)) == {f"binaries/{f}/quad_native{suffix}" for f, suffix in folders.items()}
        with zipfile.ZipFile(fmu) as z:
            assert {"sources/quad_model.c", "sources/fmi2_quad.c", "sources/fmi3_quad.c"} <= set(z.namelist())
    # one library serves both FMI versions: the same bytes under each version's folder names
    two, three = members(fmi2), members(fmi3)
    for old, new in (("linux64", "x86_64-linux"), ("aarch64-linux", "aarch64-linux"), ("win64", "x86_64-windows")):
        suffix = FMI2_FOLDERS[old]
        assert two[f"binaries/{old}/quad_native{suffix}"] == three[f"binaries/{new}/quad_native{suffix}"], old
    assert dict(universal_slices(two["binaries/darwin64/quad_native.dylib"])) == {
        CPU_TYPE_X86_64: three["binaries/x86_64-darwin/quad_native.dylib"],
        CPU_TYPE_ARM64: three["binaries/aarch64-darwin/quad_native.dylib"]}


def macho_exports(image: bytes) -> set[str]:
    """The external defined symbols of a thin 64-bit Mach-O image (its LC_SYMTAB), without the leading _."""
    magic, _, _, _, ncmds, _, _, _ = struct.unpack_from("<IiIIIIII", image)
    assert magic == 0xFEEDFACF
    offset, names = 32, set()
    for _ in range(ncmds):
        cmd, size = struct.unpack_from("<II", image, offset)
        if cmd == 0x2:  # LC_SYMTAB
            symoff, nsyms, stroff, _ = struct.unpack_from("<IIII", image, offset + 8)
            for i in range(nsyms):
                strx, n_type, _, _, _ = struct.unpack_from("<IBBHQ", image, symoff + 16 * i)
                if n_type & 0x01 and n_type & 0x0E == 0x0E:  # N_EXT, defined in a section
                    end = image.index(b"\0", stroff + strx)
                    names.add(image[stroff + strx:end].decode().removeprefix("_"))
        offset += size
    return names


def test_macos_binary_is_universal_x86_64_and_arm64_with_the_fmi_exports(all_platforms):
    fmi2, _ = all_platforms
    universal = members(fmi2)["binaries/darwin64/quad_native.dylib"]
    assert universal[:4] == b"\xca\xfe\xba\xbe"
    slices = universal_slices(universal)
    assert sorted(cpu for cpu, _ in slices) == sorted([CPU_TYPE_X86_64, CPU_TYPE_ARM64])
    for cpu, image in slices:
        assert struct.unpack_from("<Ii", image) == (0xFEEDFACF, cpu)
        assert struct.unpack_from("<I", image, 12)[0] == 6  # MH_DYLIB: a shared library
        exports = macho_exports(image)
        assert set(FMI_EXPORTS) <= exports, set(FMI_EXPORTS) - exports
        assert not {name for name in exports if name.startswith("quad_")}  # internals stay hidden


def linux_result(native_fmu: Path, folder: Path) -> tuple[float, float]:
    exe = build_c_host(folder)
    out = run_c_host(exe, native_fmu, folder)
    assert out.returncode == 0, out.stderr
    return exact_line(out.stdout)


def exact_line(stdout: str) -> tuple[float, float]:
    line = next(s for s in stdout.splitlines() if s.startswith("exact "))
    return tuple(float.fromhex(part.split("=")[1]) for part in line.split()[1:3])


def cross_host(zig_target: str, folder: Path, *extra: str) -> Path:
    """The C host compiled for another platform, reusing the C libraries zig built for the
    library's build (MinGW: ~150 s here). zig keys them by the path it names its own sources by,
    which is relative when the working directory holds them (the checkout, if the venv is in it):
    so it runs in `folder`, as the build runs in a temporary one."""
    exe = folder / f"c_host-{zig_target}"
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([*zig_cc(zig_target), "-O2", "-s", "-I", str(headers), "-o", str(exe), str(C_HOST), *extra],
                   check=True, capture_output=True, timeout=900, cwd=folder)
    return exe


def host_args(fmu: Path, unzipped: Path) -> list[str]:
    with zipfile.ZipFile(fmu) as z:
        z.extractall(unzipped)
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return [str(unzipped), md.guid, "quad_native", str(vr["phi0"]), str(vr["z"]), str(vr["phi"]), "500"]


def wine() -> str | None:
    return shutil.which("wine") or shutil.which("wine64") or next(
        (p for p in ("/usr/lib/wine/wine64", "/usr/lib/wine/wine") if os.access(p, os.X_OK)), None)


def test_win64_dll_runs_under_wine_like_linux(all_platforms, native_fmu, tmp_path):
    if sys.platform != "linux":
        pytest.skip("runs the Windows build under Wine on Linux")
    program = wine()
    if program is None:
        missing("no Wine (apt-get install wine64)")
    expected = linux_result(native_fmu, tmp_path)
    exe = cross_host("x86_64-windows-gnu", tmp_path)
    env = {"PATH": os.environ.get("PATH", ""), "HOME": str(tmp_path), "WINEPREFIX": str(tmp_path / "wineprefix"),
           "WINEDEBUG": "-all", "WINEDLLOVERRIDES": "mscoree,mshtml="}  # no Mono or Gecko prompt in a new prefix
    out = subprocess.run([program, str(exe), *host_args(all_platforms[0], tmp_path / "fmu")], env=env,
                         capture_output=True, text=True, timeout=240)
    assert out.returncode == 0, out.stdout + out.stderr
    got = exact_line(out.stdout)
    print(f"win64 under Wine: z {got[0]!r} phi {got[1]!r}; linux64: {expected}")
    # Windows' C runtime (here Wine's) computes sin, cos, exp... with other last-bit roundings than
    # glibc: after 500 closed-loop steps the two differ in the last few digits, far below 1e-9
    for a, b in zip(got, expected):
        assert abs(a - b) <= 1e-9 * max(1.0, abs(b))
    assert abs(got[1] - 0.3) > 0.1  # the controller acted: not a default or a copy of the start


def test_aarch64_library_runs_under_qemu_bit_for_bit_like_x86_64(all_platforms, native_fmu, tmp_path):
    program = shutil.which("qemu-aarch64")
    if program is None:
        missing("no qemu-user (apt-get install qemu-user)")
    if not (AARCH64_SYSROOT / "lib" / "ld-linux-aarch64.so.1").is_file():
        missing(f"no aarch64 C library in {AARCH64_SYSROOT} (apt-get install libc6-arm64-cross)")
    expected = linux_result(native_fmu, tmp_path)
    exe = cross_host("aarch64-linux-gnu.2.17", tmp_path, "-ldl")
    args = host_args(all_platforms[0], tmp_path / "fmu")
    out = subprocess.run([program, "-L", str(AARCH64_SYSROOT), str(exe), *args], capture_output=True, text=True,
                         timeout=120, env={"PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stdout + out.stderr
    assert exact_line(out.stdout) == expected  # glibc on both: the same doubles
    assert "terminated" in out.stderr and "freed" in out.stderr


def test_without_the_cross_compiler_the_build_says_what_it_left_out(native_fmu, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ziglang", None)  # as if the `native` extra were not installed
    assert not zig_available()
    assert main(["build", "--native", "-o", str(tmp_path)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["quad_native: left out aarch64-linux, win64, darwin64 (cross-compiling needs zig: "
                   "pip install 'quadfmu[native]')"]
    assert set(members(tmp_path / "quad_native.fmu")) == {f"binaries/{fmpy.platform}/quad_native.so"}
