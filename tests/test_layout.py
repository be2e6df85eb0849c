"""The import graph: packages by role, imports one way, no circles (read from the sources' ASTs)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

# mavbridge's layers, lowest first: a module may import its own layer and the ones below, never above.
MAVBRIDGE_LAYERS = (
    ("mavbridge.contract", "mavbridge.geo", "mavbridge.air", "mavbridge.clock", "mavbridge.tap", "mavbridge.wire"),
    ("mavbridge.hosting",),
    ("mavbridge.autopilot", "mavbridge.plant"),
    ("mavbridge.gateway", "mavbridge.bridge", "mavbridge.campaign"),
    ("mavbridge.cli", "mavbridge.__main__"),
)


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path) -> set[str]:
    """Absolute names of the project modules a file imports, anywhere in it (lazy imports count)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1])
                module = f"{base}.{node.module}" if node.module else base
                found.update(f"{module}.{alias.name}" for alias in node.names if not node.module)
            else:
                module = node.module or ""
            found.add(module)
    return {m for m in found if m.split(".")[0] in ("quadfmu", "mavbridge")}


def modules(top: str) -> dict[str, set[str]]:
    return {module_name(p): imports_of(p) for p in sorted((ROOT / top).rglob("*.py"))}


def layer(name: str) -> int:
    for rank, members in enumerate(MAVBRIDGE_LAYERS):
        if any(name == m or name.startswith(m + ".") for m in members):
            return rank
    raise AssertionError(f"{name} is in no layer of MAVBRIDGE_LAYERS: place it there")


def test_quadfmu_never_imports_mavbridge():
    offenders = {m: sorted(i for i in imps if i.startswith("mavbridge")) for m, imps in modules("quadfmu").items()}
    assert {m: i for m, i in offenders.items() if i} == {}


def test_mavbridge_imports_go_down_its_layers():
    upward = []
    for name, imps in modules("mavbridge").items():
        for imported in imps:
            if imported.startswith("mavbridge.") and layer(imported) > layer(name):
                upward.append(f"{name} -> {imported}")
    assert upward == []


@pytest.mark.parametrize(("package", "forbidden"), [
    ("mavbridge.plant", "mavbridge.autopilot"),  # the plant flies a real autopilot, not the built-in one
    ("mavbridge.autopilot", "mavbridge.hosting"),  # the autopilot knows no FMU host (the gateway FMU carries it)
    ("mavbridge.wire", "mavbridge.autopilot"),
])
def test_roles_that_must_not_meet(package, forbidden):
    found = [f"{m} -> {i}" for m, imps in modules("mavbridge").items() if m.startswith(package)
             for i in imps if i == forbidden or i.startswith(forbidden + ".")]
    assert found == []


def test_quadfmu_layers():
    """The core imports only the core; the FMU builder and cache know no native FMU (the registry does)."""
    graph = modules("quadfmu")
    core = [f"{m} -> {i}" for m, imps in graph.items() if m.startswith("quadfmu.core")
            for i in imps if not i.startswith("quadfmu.core")]
    fmu = [f"{m} -> {i}" for m, imps in graph.items() if m.startswith("quadfmu.fmu")
           for i in imps if i.startswith(("quadfmu.native", "quadfmu.registry"))]
    assert core == [] and fmu == []


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Import circles between modules (strongly connected components of more than one module)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def _module_graph(top: str) -> dict[str, set[str]]:
    graph = modules(top)
    # `from pkg import name` names a module when pkg.name is one; otherwise it names pkg's attribute
    return {m: {i for i in imps if i in graph and i != m and not m.startswith(i + ".")} for m, imps in graph.items()}


@pytest.mark.parametrize("top", ["mavbridge", "quadfmu"])
def test_no_import_circles(top):
    assert _cycles(_module_graph(top)) == []
