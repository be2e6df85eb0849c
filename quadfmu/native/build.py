"""Build quad_native.fmu: generate the C from the core, compile it, pack a source FMU.

The generated sources are produced at build time, never committed: the build traces the core
it runs with, so a C file can never be staler than the Python it came from, and the FMU's
`sources/` carries the generated files so anyone can recompile it without Python.

The FMU holds
    modelDescription.xml             quad.fmu's, written from the same variable table, plus SourceFiles
    binaries/<platform>/quad_native  compiled here: cc -std=c99 -O2, libm only
    sources/                         everything needed to compile it elsewhere
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from dataclasses import replace
from pathlib import Path
from xml.etree import ElementTree as ET

from ..fmu.build import model_description, quad_spec
from .model import generate

MODEL_IDENTIFIER = "quad_native"
HAND_WRITTEN = Path(__file__).resolve().parent / "c"
FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
# the SourceFiles, in compilation order
C_FILES = ("quad_model.c", "pyrandom.c", "geodetic.c", "vehicle.c", "cosim.c", "fmi2_quad.c")
# C99 without GNU extensions and no contraction: no a*b+c becomes a fused multiply-add, so the C
# rounds exactly as Python does. -fno-math-errno changes no result (libm still computes every
# value; sqrt becomes the instruction), it only drops errno bookkeeping.
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-fvisibility=hidden", "-ffp-contract=off", "-fno-math-errno", "-Wall", "-Wextra")


class NativeBuildError(RuntimeError):
    """No C compiler, or the sources did not compile; the message says which and how to fix it."""


def _fmi_headers_dir() -> Path:
    import fmpy

    return Path(fmpy.__file__).resolve().parent / "c-code"


def write_sources(folder: Path) -> str:
    """Write every source file into `folder`; returns the build tag (hash of all of them)."""
    folder.mkdir(parents=True, exist_ok=True)
    files = dict(generate())
    for f in sorted(HAND_WRITTEN.iterdir()):
        if f.suffix in (".c", ".h"):
            files[f.name] = f.read_text()
    for name in FMI_HEADERS:
        files[name] = (_fmi_headers_dir() / name).read_text()
    digest = hashlib.sha256()
    for name in sorted(files):
        digest.update(name.encode() + b"\0" + files[name].encode() + b"\0")
    tag = digest.hexdigest()[:12]
    files["quad_guid.h"] = f'/* Generated: the GUID of this build (a hash of the other sources). */\n' \
                           f'#define QUAD_GUID "{guid(tag)}"\n'
    for name, text in files.items():
        (folder / name).write_text(text)
    return tag


def guid(tag: str) -> str:
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"quadfmu/{MODEL_IDENTIFIER}/{tag}")) + "}"


def compiler() -> str:
    """The system C compiler: $CC, else cc, gcc or clang."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return name
    raise NativeBuildError("no C compiler found (set CC, or install one: apt-get install gcc)")


def platform() -> tuple[str, str]:
    """(FMI 2.0 binaries folder, shared library suffix) of this machine."""
    import fmpy

    return fmpy.platform, fmpy.sharedLibraryExtension


def compile_binary(sources: Path, target: Path) -> None:
    """cc -shared sources/*.c -lm -> target."""
    command = [compiler(), *CFLAGS, "-shared", "-I", str(sources), "-o", str(target),
               *(str(sources / name) for name in C_FILES), "-lm"]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise NativeBuildError(f"compiling quad_native failed ({' '.join(command)}):\n{result.stderr}")


def native_model_description(tag: str) -> bytes:
    """quad.fmu's modelDescription.xml from the same table, for a compiled source FMU."""
    spec = replace(quad_spec(), model_identifier=MODEL_IDENTIFIER,
                   description=quad_spec().description.replace("FMI 2.0 Co-Simulation",
                                                               "compiled C, FMI 2.0 Co-Simulation"))
    root = ET.fromstring(model_description(spec, tag))
    root.set("guid", guid(tag))
    root.set("generationTool", "quadfmu build --native (C traced from quadfmu.core)")
    cs = root.find("CoSimulation")
    cs.set("needsExecutionTool", "false")
    files = ET.SubElement(cs, "SourceFiles")
    for name in C_FILES:
        ET.SubElement(files, "File", {"name": name})
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def documentation() -> str:
    """documentation/index.html: what the FMU is, how to rebuild it, its variables."""
    from ..fmu.documentation import variables_table
    from ..fmu.variables import QUAD_VARIABLES

    return (f"<html><head><meta charset='utf-8'><title>{MODEL_IDENTIFIER}</title></head><body>"
            f"<h1>{MODEL_IDENTIFIER}: quad.fmu compiled to C</h1>"
            "<p>Quadcopter of Coleman (2022), corrected: Euler-Lagrange or quaternion dynamics, attitude PID, "
            "position hold; the same variables and results as quad.fmu. The formulas in sources/quad_model.c are "
            "generated from quadfmu's Python core; needs libm only. Rebuild for another platform from sources/ "
            "(C99, the files listed in modelDescription.xml's SourceFiles; keep -ffp-contract=off).</p>"
            "<p>Statuses: an invalid setup is fmi2Error at fmi2ExitInitializationMode; a doStep that breaks the call "
            "rules (not from the last communication point, past the stop time) is fmi2Error; a step that cannot be "
            "taken (bad input, more than 1,000,000 internal steps, Euler singularity, divergence) is fmi2Discard "
            "with the state unchanged; every reason is logged (category logStatusError).</p>"
            f"<h2>Variables</h2>{variables_table(QUAD_VARIABLES)}</body></html>")


def build_native(dest: Path | str = f"{MODEL_IDENTIFIER}.fmu") -> Path:
    """Write quad_native.fmu to `dest` (default: in the current directory); returns it."""
    dest = Path(dest)
    folder, suffix = platform()
    with tempfile.TemporaryDirectory(prefix="quadfmu_native_") as tmp:
        tmp = Path(tmp)
        sources = tmp / "sources"
        tag = write_sources(sources)
        binary = tmp / f"{MODEL_IDENTIFIER}{suffix}"
        compile_binary(sources, binary)
        dest.parent.mkdir(parents=True, exist_ok=True)
        partial = dest.with_name(f".{dest.name}.{os.getpid()}.part")
        try:
            with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as z:
                z.writestr("modelDescription.xml", native_model_description(tag))
                z.write(binary, f"binaries/{folder}/{binary.name}")
                for f in sorted(sources.iterdir()):
                    z.write(f, f"sources/{f.name}")
                z.writestr("documentation/index.html", documentation())
            partial.replace(dest)
        finally:
            partial.unlink(missing_ok=True)
    return dest


def native_tag() -> str:
    """The build tag the working tree's sources would give (to tell a stale FMU)."""
    with tempfile.TemporaryDirectory(prefix="quadfmu_native_") as tmp:
        return write_sources(Path(tmp))


if __name__ == "__main__":
    print(f"wrote {build_native(sys.argv[1] if len(sys.argv) > 1 else 'quad_native.fmu')}")
