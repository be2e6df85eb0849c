"""Run a system of FMUs (an SSP system structure) on libcosim, optionally paced in real time.

This is the second, independent FMI host: libcosim (the Open Simulation Platform's C++ engine)
through libcosimpy. It loads the .ssd, applies start-value overrides, steps with a fixed
communication step and reports the last values of every variable.
"""

from __future__ import annotations

import html
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

NS = 1_000_000_000


class CosimError(RuntimeError):
    """The system could not be loaded or stepped; the message says why."""


@dataclass
class SystemRun:
    """Final values after a run: {instance: {variable: value}}, and the simulated time."""

    time: float
    values: dict[str, dict[str, object]]


SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"


SLICE = NS  # 1 s of simulated time: a whole number of any step libcosim's systems here use


def system_path(system: str | Path) -> Path:
    """A .ssd file or a folder holding SystemStructure.ssd: a path, or the name of a shipped system."""
    from .scenarios.shipped import shipped_dir

    path = Path(system)
    if not path.exists() and len(path.parts) == 1 and (shipped_dir() / path / "SystemStructure.ssd").is_file():
        path = shipped_dir() / path
    ssd = path / "SystemStructure.ssd" if path.is_dir() else path
    if not ssd.is_file():
        raise CosimError(f"no system structure at {system}")
    return ssd


def prepare_system(system: str | Path, workdir: Path, announce=print) -> Path:
    """The system structure to load. Components whose source is this project's FMU by name
    (quad.fmu, mavlink_gateway.fmu, quad_native.fmu) with no such file beside the .ssd take it from the user
    cache (quadfmu.registry), built on first use; the .ssd is then rewritten into `workdir`
    with every relative source made absolute. Otherwise the .ssd is loaded as it is."""
    from xml.etree import ElementTree as ET

    from .registry import cached_fmu, fmu_kinds

    ssd = system_path(system)
    try:
        tree = ET.parse(ssd)
    except ET.ParseError as error:
        raise CosimError(f"{ssd}: not valid XML: {error}") from None
    models = fmu_kinds()
    cached = {}
    for component in tree.getroot().iter(f"{SSD}Component"):
        source = component.get("source", "")
        model = Path(source).name.removesuffix(".fmu")
        if not source.endswith(".fmu") or (ssd.parent / source).is_file():
            continue
        if model in models:
            try:
                cached[source] = cached_fmu(model, announce)
            except RuntimeError as error:  # quad_native.fmu without a C compiler
                raise CosimError(f"{ssd}: component {source}: {error}") from None
    if not cached:
        return ssd
    # A text edit, not an XML rewrite: libcosim matches the namespace prefixes (ssd:...) literally.
    text = ssd.read_text(encoding="utf-8")
    for source in {e.get("source") for e in tree.getroot().iter() if e.get("source")}:
        if source in cached:
            target = cached[source]
        elif "://" not in source and not Path(source).is_absolute():
            target = (ssd.parent / source).resolve()
        else:
            continue
        text = text.replace(f'source="{source}"', f'source="{html.escape(str(target))}"')
    workdir.mkdir(parents=True, exist_ok=True)
    out = workdir / "SystemStructure.ssd"
    out.write_text(text, encoding="utf-8")
    return out


def parse_assignment(text: str) -> tuple[str, str, str]:
    """'INSTANCE.VARIABLE=VALUE' -> (instance, variable, value text)."""
    target, sep, value = text.partition("=")
    instance, dot, variable = target.partition(".")
    if not sep or not dot or not instance or not variable:
        raise CosimError(f"bad assignment {text!r}: expected INSTANCE.VARIABLE=VALUE")
    return instance, variable, value


def _int32(text: str) -> int:
    value = int(text)
    if not -(2**31) <= value < 2**31:
        raise ValueError(f"{value} is outside the 32-bit range of an FMI Integer")
    return value


def _boolean(text: str) -> bool:
    word = text.strip().lower()
    if word not in ("1", "true", "0", "false"):
        raise ValueError(f"a Boolean is true, false, 1 or 0, not {text!r}")
    return word in ("1", "true")


def run_system(system: Path | str, stop_time: float, step_size: float | None = None, real_time: bool = False,
               start_values: Sequence[str] = (), real_time_factor: float = 1.0) -> SystemRun:
    """Load an SSP system (a .ssd file or a folder holding SystemStructure.ssd) and run it."""
    try:
        from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimObserver import CosimObserver
    except ImportError:
        raise CosimError("quadfmu cosim needs libcosimpy: pip install 'quadfmu[cosim]'") from None

    log_output_level(CosimLogLevel.WARNING)
    system = system_path(system)
    if not (math.isfinite(stop_time) and stop_time > 0):
        raise CosimError(f"stop time {stop_time!r} must be a positive number")
    if step_size is not None and not (math.isfinite(step_size) and round(step_size * NS) >= 1):
        raise CosimError(f"step {step_size!r} must be a positive number of at least 1 ns")
    try:  # libcosimpy reports a system it cannot load with a bare assert
        ex = CosimExecution.from_ssp_file(str(system), None if step_size is None else int(round(step_size * NS)))
    except AssertionError:
        ex = None
    if ex is None:
        raise CosimError(f"libcosim could not load {system}")
    slaves = {info.name.decode(): info.index for info in ex.slave_infos()}
    variables = {name: {v.name.decode(): v for v in ex.slave_variables(index)} for name, index in slaves.items()}
    setters = {
        CosimVariableType.REAL.value: (ex.real_initial_value, float),
        CosimVariableType.INTEGER.value: (ex.integer_initial_value, _int32),
        CosimVariableType.BOOLEAN.value: (ex.boolean_initial_value, _boolean),
        CosimVariableType.STRING.value: (ex.string_initial_value, str),
    }
    for text in start_values:
        instance, name, value = parse_assignment(text)
        if instance not in slaves:
            raise CosimError(f"unknown instance {instance!r} in {text!r}; the system has {sorted(slaves)}")
        if name not in variables[instance]:
            raise CosimError(f"{instance} has no variable {name!r} (in {text!r})")
        var = variables[instance][name]
        if var.causality not in (CosimVariableCausality.INPUT.value, CosimVariableCausality.PARAMETER.value):
            raise CosimError(f"{instance}.{name} is not a parameter or input: a start value would have no effect")
        setter, convert = setters[var.type]
        try:
            converted = convert(value)
        except ValueError as error:
            raise CosimError(f"bad value in {text!r}: {error}") from None
        if not setter(slaves[instance], var.reference, converted):
            raise CosimError(f"libcosim refused the start value {text!r}")
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer)
    if real_time:
        ex.real_time_simulation_enabled(True)
        ex.real_time_factor_target(real_time_factor)
    end = int(round(stop_time * NS))
    # In slices of simulated time: a Ctrl-C reaches Python only between libcosim's calls, and one
    # call for all of a real-time run would keep it waiting until the end.
    for until in itertools.chain(range(SLICE, end, SLICE), [end]):
        if not ex.simulate_until(until):
            raise CosimError(f"libcosim stopped before t = {stop_time}: a slave failed (see the FMU log)")
    readers = {
        CosimVariableType.REAL.value: observer.last_real_values,
        CosimVariableType.INTEGER.value: observer.last_integer_values,
        CosimVariableType.BOOLEAN.value: observer.last_boolean_values,
    }
    values: dict[str, dict[str, object]] = {}
    for instance, index in slaves.items():
        values[instance] = {}
        for name, var in variables[instance].items():
            reader = readers.get(var.type)
            if reader is not None:
                values[instance][name] = reader(index, [var.reference])[0]
    return SystemRun(ex.status().current_time / NS, values)
