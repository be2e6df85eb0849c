"""Build FMUs with pythonfmu and make their modelDescription.xml complete and valid.

pythonfmu writes no units, leaves ModelStructure incomplete and draws a new GUID each build; the
builder writes the whole modelDescription.xml from the variable table instead. The model's code
travels in the FMU's resources as a private package `_<model>_<tag>` (tag: hash of the build
inputs), so an FMU never collides with an installed quadfmu, nor with another build of itself,
in one Python process (pythonfmu imports slaves through the host's sys.modules).
"""

from __future__ import annotations

import ast
import hashlib
import importlib.util
import os
import re
import sys
import tempfile
import uuid
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree import ElementTree as ET

from . import deserialize_error, exit_hook
from .variables import QUAD_VARIABLES, UNITS, Var

PACKAGE_ROOT = Path(__file__).resolve().parent.parent  # quadfmu/, installed or checked out


def pythonfmu_version() -> str:
    """The installed pythonfmu's version, read without importing it (only building needs pythonfmu)."""
    from importlib.metadata import version

    return version("pythonfmu")


@dataclass
class FmuSpec:
    """What one FMU is made of. The files it carries are the slave's imports, followed (imported_sources)."""

    model_identifier: str
    description: str
    variables: tuple[Var, ...]
    slave_source: Path  # the slave's module; becomes the FMU's entry-point script
    slave_package: str  # the package it belongs to, inside the vendored copy (for its relative imports)
    # Top-level packages whose modules the FMU may carry: (name, folder). The first is vendored at
    # the root of the private package (quadfmu's layout), the others in a subfolder of their name.
    packages: tuple[tuple[str, Path], ...] = (("quadfmu", PACKAGE_ROOT),)
    # Pure-Python libraries the FMU carries too, the modules of them that its code imports
    # (pymap3d: the GPS output's WGS-84 conversion), found where they are installed.
    libraries: tuple[str, ...] = ("pymap3d",)
    default_experiment: dict = field(default_factory=dict)
    documentation: Callable[[Path], None] | None = None  # writes files into the given folder


def quad_spec() -> FmuSpec:
    """quad.fmu: the physics core and its slave."""
    from .documentation import write_quad_documentation

    return FmuSpec(
        model_identifier="quad",
        description="Quadcopter of Coleman (2022), corrected: Euler-Lagrange or quaternion dynamics, "
                    "attitude PID with hover thrust, position hold; FMI 2.0 Co-Simulation",
        variables=QUAD_VARIABLES,
        slave_source=PACKAGE_ROOT / "fmu" / "slave.py",
        slave_package="fmu",
        default_experiment={"startTime": "0", "stopTime": "10", "stepSize": "0.01"},
        documentation=write_quad_documentation,
    )


def _module_file(name: str, roots: dict[str, Path]) -> Path | None:
    top, *rest = name.split(".")
    if top not in roots:
        return None
    base = roots[top].joinpath(*rest)
    for candidate in (base / "__init__.py", base.with_suffix(".py")):
        if candidate.is_file():
            return candidate
    return None


def _module_name(path: Path, roots: dict[str, Path]) -> str:
    for top, root in roots.items():
        if path.is_relative_to(root):
            parts = [top, *path.relative_to(root).with_suffix("").parts]
            return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
    raise ValueError(f"{path} is in none of {sorted(roots)}")


def _imports(path: Path, name: str) -> set[str]:
    """Absolute names of what a module imports anywhere in it (functions too: lazy imports count)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1])
                module = f"{base}.{node.module}" if node.module else base
            else:
                module = node.module or ""
            found.add(module)
            found.update(f"{module}.{alias.name}" for alias in node.names)  # `from . import dynamics_el`
    return found


def _library_folder(name: str) -> Path:
    found = importlib.util.find_spec(name)
    if found is None or not found.submodule_search_locations:
        raise ModuleNotFoundError(f"the FMU carries the library {name!r}, which is not installed here")
    return Path(next(iter(found.submodule_search_locations))).resolve()


def _vendored_names(spec: FmuSpec) -> tuple[str, ...]:
    return (*(name for name, _ in spec.packages), *spec.libraries)


def imported_sources(spec: FmuSpec) -> list[tuple[Path, str]]:
    """The project modules the slave needs, transitively, with the __init__ of every package on the
    way: (file, path inside the vendored package). Derived, not listed, so a module added to an
    import can never be missing from the FMU."""
    roots = {**dict(spec.packages), **{name: _library_folder(name) for name in spec.libraries}}
    main = spec.packages[0][0]
    entry = spec.slave_source.resolve()
    todo = [(entry, _module_name(entry, roots))]
    seen: dict[Path, str] = {}
    while todo:
        path, name = todo.pop()
        if path in seen:
            continue
        seen[path] = name
        parents = [".".join(name.split(".")[:i]) for i in range(1, name.count(".") + 1)]
        for module in [*_imports(path, name), *parents]:
            found = _module_file(module, roots)
            if found is not None:
                todo.append((found.resolve(), _module_name(found.resolve(), roots)))
    out = []
    for path, name in seen.items():
        top = name.split(".")[0]
        rel = path.relative_to(roots[top]).as_posix()
        out.append((path, rel if top == main else f"{top}/{rel}"))
    return sorted(out, key=lambda item: item[1])


def _source_files(spec: FmuSpec):
    return [(f, dest) for f, dest in imported_sources(spec) if dest != "__init__.py"]


def build_tag(spec: FmuSpec) -> str:
    """Hash of everything that determines the FMU: sources, variable table, pythonfmu version and
    the repair of its binary."""
    digest = hashlib.sha256()
    digest.update(pythonfmu_version().encode())
    digest.update(Path(exit_hook.__file__).read_bytes())
    digest.update(Path(deserialize_error.__file__).read_bytes())
    digest.update(repr(spec.variables).encode())
    digest.update(repr(spec.default_experiment).encode())
    digest.update(spec.slave_source.read_bytes())
    for f, dest in _source_files(spec):
        digest.update(dest.encode())
        digest.update(f.read_bytes())
    return digest.hexdigest()[:12]


def build_fmu(spec: FmuSpec, dest: Path) -> Path:
    """Write the FMU to `dest` (a .fmu path); returns it."""
    from pythonfmu.builder import FmuBuilder

    dest = Path(dest)
    tag = build_tag(spec)
    package = f"_{spec.model_identifier}_{tag}"
    names = _vendored_names(spec)
    with tempfile.TemporaryDirectory(prefix="quadfmu_build_") as tmp:
        tmp = Path(tmp)
        pkg = tmp / package
        for f, rel in _source_files(spec):
            target = pkg / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(private_imports(f.read_text(), package, names))
        (pkg / "__init__.py").write_text(f'"""Private copy of the {spec.model_identifier} model code."""\n')
        script = tmp / f"{spec.model_identifier}_{tag}.py"
        script.write_text(entry_point_script(spec.slave_source, package, spec.slave_package))
        loaded = set(sys.modules)
        try:
            raw = FmuBuilder.build_FMU(script, dest=tmp / "raw", project_files=[pkg])
        finally:
            _forget_build_imports(tmp, script.stem, package, loaded)
        docs = tmp / "documentation"
        docs.mkdir()
        if spec.documentation is not None:
            spec.documentation(docs)
        xml = model_description(spec, tag)
        dest.parent.mkdir(parents=True, exist_ok=True)
        partial = dest.with_name(f".{dest.name}.{os.getpid()}.part")  # one per process: builds may race
        try:
            with zipfile.ZipFile(raw) as zin, zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zout:
                for item in zin.infolist():
                    if item.filename == "modelDescription.xml" or "__pycache__" in item.filename:
                        continue
                    data = zin.read(item.filename)
                    if exit_hook.is_linux_library(item.filename):
                        data = deserialize_error.with_deserialize_error(exit_hook.without_exit_hook(data))
                    zout.writestr(item.filename, data)
                zout.writestr("modelDescription.xml", xml)
                for f in sorted(docs.rglob("*")):
                    if f.is_file():
                        zout.write(f, f"documentation/{f.relative_to(docs).as_posix()}")
            partial.replace(dest)
        finally:  # after a failed write or replace (dest a folder, disk full) no .part is left behind
            partial.unlink(missing_ok=True)
    return dest


def _forget_build_imports(folder: Path, module: str, package: str, loaded: set) -> None:
    """Undo what pythonfmu's builder leaves in this process: the build folder on sys.path and
    the slave module and vendored package it imported from there. Otherwise an FMU instantiated
    later in this process would run those module objects, whose files go with the folder."""
    while str(folder) in sys.path:
        sys.path.remove(str(folder))
    for name in [n for n in sys.modules if n not in loaded]:
        if name == module or name == package or name.startswith(package + "."):
            del sys.modules[name]


def private_imports(source: str, package: str, packages: tuple[str, ...] = ("quadfmu",)) -> str:
    """Point absolute imports of the spec's packages at the vendored copy (the first at its root)."""
    main, *others = packages
    source = re.sub(rf"^([ \t]*)from {main}([. ])", lambda m: f"{m[1]}from {package}{m[2]}", source, flags=re.M)
    for other in others:
        source = re.sub(rf"^([ \t]*)from {other}([. ])", rf"\1from {package}.{other}\2", source, flags=re.M)
        source = re.sub(rf"^([ \t]*)import {other}$", rf"\1from {package} import {other}", source, flags=re.M)
    return source


def entry_point_script(slave_source: Path, package: str, slave_package: str) -> str:
    """The FMU's entry-point script: it imports the slave class from the vendored package.

    pythonfmu 0.7.0 runs this script again at every fmi2Instantiate (findClass: a fresh locals
    dict over the module's globals), keeps a reference to every class it sees there, and drops
    one reference to the module's globals that it never took. A script that defines the slave
    class leaks that class (about 26 kB) per instance; this one only rebinds a class imported
    once, and `hold_namespace(globals())` gives back the reference pythonfmu takes away (without
    it the module's namespace is freed under pythonfmu and the next instantiation fails).
    """
    source = slave_source.read_text()
    found = re.search(r"^class (\w+)\(\s*TableSlave\s*\)\s*:", source, flags=re.M)
    if found is None:
        raise ValueError(f"{slave_source}: no class deriving from TableSlave")
    module = f"{package}.{slave_package}.{slave_source.stem}"
    return (f'"""pythonfmu entry point: the slave class lives in {module}."""\n\n'
            f"from {package}.fmu.adapter import hold_namespace\n"
            f"from {module} import {found[1]}  # noqa: F401\n\n"
            "hold_namespace(globals())\n")


def model_description(spec: FmuSpec, tag: str) -> bytes:
    """A complete FMI 2.0 modelDescription.xml for the spec's variable table."""
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0",
        "modelName": spec.model_identifier,
        "guid": "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"quadfmu/{spec.model_identifier}/{tag}")) + "}",
        "description": spec.description,
        "generationTool": f"quadfmu build (PythonFMU {pythonfmu_version()})",
        "version": tag,
        "variableNamingConvention": "structured",
        "numberOfEventIndicators": "0",
    })
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": spec.model_identifier,
        "needsExecutionTool": "true",  # a Python interpreter (the standard library suffices; see README)
        "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false",
    })
    used = sorted({v.unit for v in spec.variables if v.unit})
    units = ET.SubElement(root, "UnitDefinitions")
    for name in used:
        unit = ET.SubElement(units, "Unit", {"name": name})
        if UNITS[name] is None:  # not a product of integer powers of SI units (noise densities)
            continue
        base = dict(UNITS[name])
        factor = base.pop("factor", None)
        attrib = {k: str(e) for k, e in base.items()}
        if factor is not None:
            attrib["factor"] = repr(factor)
        ET.SubElement(unit, "BaseUnit", attrib)
    categories = ET.SubElement(root, "LogCategories")
    for name, text in (("logStatusWarning", "warnings"), ("logStatusError", "errors, with their reason"),
                       ("logAll", "everything, including error tracebacks")):
        ET.SubElement(categories, "Category", {"name": name, "description": text})
    if spec.default_experiment:
        ET.SubElement(root, "DefaultExperiment", spec.default_experiment)
    variables = ET.SubElement(root, "ModelVariables")
    outputs = []
    for index, v in enumerate(spec.variables):
        attrib = {"name": v.name, "valueReference": str(index), "description": v.description,
                  "causality": v.causality, "variability": v.variability}
        if v.causality == "parameter":
            attrib["initial"] = "exact"
        elif v.causality == "output":
            attrib["initial"] = "calculated"
            outputs.append(index + 1)
        sv = ET.SubElement(variables, "ScalarVariable", attrib)
        type_attrib = {}
        if v.start is not None:
            type_attrib["start"] = _xml_value(v.start)
        if v.type == "Real":
            type_attrib["unit"] = v.unit or "1"
        ET.SubElement(sv, v.type, type_attrib)
    structure = ET.SubElement(root, "ModelStructure")
    if outputs:
        out = ET.SubElement(structure, "Outputs")
        init = ET.SubElement(structure, "InitialUnknowns")
        for i in outputs:
            ET.SubElement(out, "Unknown", {"index": str(i)})
            ET.SubElement(init, "Unknown", {"index": str(i)})
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _xml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def build_quad(dest: Path | str = "quad.fmu") -> Path:
    """Build quad.fmu (default: in the current directory)."""
    return build_fmu(quad_spec(), Path(dest))


