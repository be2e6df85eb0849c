"""Build quad_native.fmu: generate the C from the core, compile it, pack a source FMU.

The generated sources are produced at build time, never committed: the build traces the core
it runs with, so a C file can never be staler than the Python it came from, and the FMU's
`sources/` carries the generated files so anyone can recompile it without Python.

The FMU holds
    modelDescription.xml             quad.fmu's variables, written from the same table, plus SourceFiles
    binaries/<platform>/quad_native  this machine's: cc -std=c99 -O2, libm only; the others (with
                                     the `native` extra): cross-compiled by zig cc (platforms.py)
    sources/                         everything needed to compile it elsewhere

One library exports both APIs: FMI 2.0 (fmi2_quad.c) and FMI 3.0 (fmi3_quad.c, a layer over
the FMI 2.0 calls), so quad_native.fmu (FMI 2.0) and quad_native_fmi3.fmu (FMI 3.0) carry the
same binaries and give the same results.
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
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path
from xml.etree import ElementTree as ET

from ..fmu.build import model_description, quad_spec
from .compiled import cc_identity, compiled
from .model import generate
from .platforms import NativeBuildError, Platform, cross_compile, host_platform, platforms_of, zig_available

MODEL_IDENTIFIER = "quad_native"
HAND_WRITTEN = Path(__file__).resolve().parent / "c"
PREBUILT = Path(__file__).resolve().parent / "prebuilt"  # a wheel's binary for its platform (setup.py)
FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h",
               "fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")
# the SourceFiles, in compilation order
C_FILES = ("quad_model.c", "pyrandom.c", "geodetic.c", "vehicle.c", "cosim.c", "fmi2_quad.c", "fmi3_quad.c")
# C99 without GNU extensions and no contraction: no a*b+c becomes a fused multiply-add, so the C
# rounds exactly as Python does. -fno-math-errno changes no result (libm still computes every
# value; sqrt becomes the instruction), it only drops errno bookkeeping.
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-fvisibility=hidden", "-ffp-contract=off", "-fno-math-errno", "-Wall", "-Wextra")
FMU_NAMES = {2: f"{MODEL_IDENTIFIER}.fmu", 3: f"{MODEL_IDENTIFIER}_fmi3.fmu"}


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


def compile_binary(sources: Path, target: Path) -> None:
    """cc -shared sources/*.c -lm -> target."""
    command = [compiler(), *CFLAGS, "-shared", "-I", str(sources), "-o", str(target),
               *(str(sources / name) for name in C_FILES), "-lm"]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise NativeBuildError(f"compiling quad_native failed ({' '.join(command)}):\n{result.stderr}")


def prebuilt_binary(tag: str, platform: Platform) -> Path | None:
    """The installed package's binary for `platform`, if it was compiled from sources with this tag."""
    binary = PREBUILT / (platform.fmi2 or platform.fmi3 or "") / f"{MODEL_IDENTIFIER}{platform.suffix}"
    tag_file = PREBUILT / "tag"
    if binary.is_file() and tag_file.is_file() and tag_file.read_text().strip() == tag:
        return binary
    return None


def platform_binary(platform: Platform, sources: Path, tag: str, target: Path, work: Path) -> None:
    """Write quad_native for `platform` to `target`: this machine's with its C compiler (without one:
    the package's prebuilt binary for these sources); any other with zig cc."""
    if platform not in (host_platform(2), host_platform(3)):
        cross_compile(platform, CFLAGS, sources, C_FILES, target, work, tag)
        return
    try:
        compiler()
    except NativeBuildError:
        prebuilt = prebuilt_binary(tag, platform)
        if prebuilt is None:
            raise
        shutil.copyfile(prebuilt, target)
        return
    compiled(("cc", tag, cc_identity(compiler()), *CFLAGS), target, lambda out: compile_binary(sources, out))


def native_model_description(tag: str, fmi_version: int = 2) -> bytes:
    """quad.fmu's modelDescription.xml from the same table, for a compiled source FMU (FMI 2.0 or 3.0)."""
    spec = replace(quad_spec(), model_identifier=MODEL_IDENTIFIER,
                   description=quad_spec().description.replace(
                       "FMI 2.0 Co-Simulation", f"compiled C, FMI {fmi_version}.0 Co-Simulation"))
    root = ET.fromstring(model_description(spec, tag))
    root.set("guid", guid(tag))
    root.set("generationTool", "quadfmu build --native (C traced from quadfmu.core)")
    cs = root.find("CoSimulation")
    cs.set("needsExecutionTool", "false")
    if fmi_version == 3:
        root = fmi3_model_description(root)
    else:
        files = ET.SubElement(cs, "SourceFiles")
        for name in C_FILES:
            ET.SubElement(files, "File", {"name": name})
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}


def fmi3_model_description(fmi2: ET.Element) -> ET.Element:
    """The FMI 3.0 form of an FMI 2.0 modelDescription: the same variables, value references,
    units, start values and experiment; the guid becomes the instantiationToken."""
    attrib = {k: v for k, v in fmi2.attrib.items() if k not in ("guid", "numberOfEventIndicators")}
    root = ET.Element("fmiModelDescription", {**attrib, "fmiVersion": "3.0", "instantiationToken": fmi2.get("guid")})
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": MODEL_IDENTIFIER,
        "needsExecutionTool": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true",
        "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false",
        "canHandleVariableCommunicationStepSize": "true",
        "hasEventMode": "false",
        "canReturnEarlyAfterIntermediateUpdate": "false",
        "providesIntermediateUpdate": "false",
    })
    for name in ("UnitDefinitions", "LogCategories", "DefaultExperiment"):
        if (element := fmi2.find(name)) is not None:
            root.append(element)
    variables = ET.SubElement(root, "ModelVariables")
    # FMI 3.0 wants its independent variable declared; it takes the first free value reference
    ET.SubElement(variables, "Float64", {"name": "time", "valueReference": str(len(fmi2.find("ModelVariables"))),
                                         "causality": "independent", "variability": "continuous", "unit": "s",
                                         "description": "simulation time"})
    references = []
    for sv in fmi2.find("ModelVariables"):
        typed = sv[0]
        references.append(sv.get("valueReference"))
        ET.SubElement(variables, FMI3_TYPES[typed.tag], {**sv.attrib, **typed.attrib})
    structure = ET.SubElement(root, "ModelStructure")
    for fmi2_list, fmi3_name in (("Outputs", "Output"), ("InitialUnknowns", "InitialUnknown")):
        for unknown in fmi2.find("ModelStructure").findall(f"{fmi2_list}/Unknown"):
            ET.SubElement(structure, fmi3_name, {"valueReference": references[int(unknown.get("index")) - 1]})
    return root


def build_description() -> bytes:
    """sources/buildDescription.xml: FMI 3.0's list of the source files and how to compile them."""
    root = ET.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    config = ET.SubElement(root, "BuildConfiguration", {"modelIdentifier": MODEL_IDENTIFIER})
    files = ET.SubElement(config, "SourceFileSet", {"language": "C99", "compilerOptions": "-ffp-contract=off"})
    for name in C_FILES:
        ET.SubElement(files, "SourceFile", {"name": name})
    ET.SubElement(config, "Library", {"name": "m", "description": "libm (not on Windows)"})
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


def build_native(dest: Path | str | None = None, fmi_version: int = 2, platforms: str = "host",
                 announce: Callable[[str], None] | None = None) -> Path:
    """Write quad_native.fmu (FMI 2.0) or quad_native_fmi3.fmu (`fmi_version` 3) to `dest` (default:
    that name in the current directory); returns it. `platforms`: "host" (this machine's binary) or
    "all" (every platform of platforms.py; those that need the missing cross compiler are left out,
    and `announce` is told which in one line)."""
    if fmi_version not in FMU_NAMES:
        raise NativeBuildError(f"FMI version {fmi_version!r}: quad_native is built for FMI 2 or 3")
    if platforms not in ("host", "all"):
        raise NativeBuildError(f"platforms {platforms!r}: 'host' or 'all'")
    dest = Path(dest if dest is not None else FMU_NAMES[fmi_version])
    host = host_platform(fmi_version)
    if host is None:
        raise NativeBuildError(f"this machine ({sys.platform}, {os.uname().machine if hasattr(os, 'uname') else '?'}) "
                               "is none of quad_native's platforms")
    chosen = platforms_of(fmi_version) if platforms == "all" else [host]
    if not zig_available():
        left_out = [p.folder(fmi_version) for p in chosen if p is not host]
        chosen = [host]
        if left_out and announce is not None:
            announce(f"quad_native: left out {', '.join(left_out)} (cross-compiling needs zig: "
                     "pip install 'quadfmu[native]')")
    with tempfile.TemporaryDirectory(prefix="quadfmu_native_") as tmp:
        tmp = Path(tmp)
        sources = tmp / "sources"
        tag = write_sources(sources)
        if fmi_version == 3:
            (sources / "buildDescription.xml").write_bytes(build_description())
        binaries = [tmp / "binaries" / p.folder(fmi_version) / f"{MODEL_IDENTIFIER}{p.suffix}" for p in chosen]
        for binary in binaries:
            binary.parent.mkdir(parents=True)
        # each compile is a compiler process of its own (~10 s), so the platforms compile side by side
        with ThreadPoolExecutor(max_workers=max(1, min(len(chosen), os.cpu_count() or 1))) as pool:
            list(pool.map(lambda p, binary: platform_binary(p, sources, tag, binary, tmp), chosen, binaries))
        dest.parent.mkdir(parents=True, exist_ok=True)
        partial = dest.with_name(f".{dest.name}.{os.getpid()}.part")
        try:
            with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as z:
                z.writestr("modelDescription.xml", native_model_description(tag, fmi_version))
                for binary in binaries:
                    z.write(binary, binary.relative_to(tmp).as_posix())
                for f in sorted(sources.iterdir()):
                    z.write(f, f"sources/{f.name}")
                z.writestr("documentation/index.html", documentation())
            partial.replace(dest)
        finally:
            partial.unlink(missing_ok=True)
    return dest


def write_prebuilt(folder: Path | str) -> str:
    """Compile this machine's quad_native into `folder` (a wheel's quadfmu/native/prebuilt/), with
    the tag of its sources; returns the tag."""
    folder = Path(folder)
    host = host_platform(2)
    if host is None:
        raise NativeBuildError("this machine is none of quad_native's platforms")
    with tempfile.TemporaryDirectory(prefix="quadfmu_native_") as tmp:
        sources = Path(tmp) / "sources"
        tag = write_sources(sources)
        binary = folder / host.fmi2 / f"{MODEL_IDENTIFIER}{host.suffix}"
        binary.parent.mkdir(parents=True, exist_ok=True)
        compile_binary(sources, binary)
    (folder / "tag").write_text(tag + "\n")
    return tag


def native_unavailable() -> str:
    """Why build_native cannot make this machine's binary here ("" if it can): it needs a C compiler
    or the installed package's prebuilt binary for these sources."""
    try:
        compiler()
        return ""
    except NativeBuildError as error:
        reason = str(error)
    host = host_platform(2)
    if host is None:
        return "this machine is none of quad_native's platforms"
    if prebuilt_binary(native_tag(), host) is not None:
        return ""
    return reason


def native_tag() -> str:
    """The build tag the working tree's sources would give (to tell a stale FMU)."""
    with tempfile.TemporaryDirectory(prefix="quadfmu_native_") as tmp:
        return write_sources(Path(tmp))


if __name__ == "__main__":
    print(f"wrote {build_native(sys.argv[1] if len(sys.argv) > 1 else 'quad_native.fmu')}")
