"""A scenario for the plain fmpy command line: its input CSV and the `fmpy simulate` arguments.

    fmpy simulate quad.fmu --stop-time T --output-interval DT --input-file scenarios/fmpy/NAME_in.csv \
        --start-values NAME VALUE ... --output-file NAME_out.csv

The CSV holds every FMU input (time first, piecewise-constant steps as repeated time rows); the
start values are the scenario's [start_values]. fmpy then runs exactly what `quadfmu run` runs.
"""

from __future__ import annotations

import re
import shlex
from decimal import Decimal
from pathlib import Path

from fmpy.util import write_csv

from .spec import SCENARIO_DIR, Scenario

FMPY_DIR = SCENARIO_DIR / "fmpy"
# argparse takes "-0.8" as a value but "-1e-06" as an option: such values are written out in full.
_NEGATIVE_NUMBER = re.compile(r"^-\d+$|^-\d*\.\d+$")


def input_csv_name(scenario: Scenario) -> str:
    return f"{scenario.name}_in.csv"


def write_input_csv(scenario: Scenario, folder: str | Path = ".") -> Path:
    """Write the scenario's input table as the CSV `fmpy simulate --input-file` reads."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / input_csv_name(scenario)
    write_csv(str(path), scenario.input_signals())
    return path


def value_literal(value) -> str:
    """A start value as fmpy's --start-values takes it (exact round trip for floats)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    text = repr(value)
    if text.startswith("-") and not _NEGATIVE_NUMBER.match(text):
        text = format(Decimal(value), "f")
    return text


def start_value_args(scenario: Scenario) -> list[str]:
    args = []
    for name, value in scenario.start_values.items():
        args += [name, value_literal(value)]
    return args


def fmpy_args(scenario: Scenario, fmu: str = "quad.fmu", input_file: str | None = None,
              output_file: str | None = None, executable: str = "fmpy") -> list[str]:
    """The `fmpy simulate` command line (a list) that reproduces the scenario's run."""
    input_file = input_file or f"scenarios/fmpy/{input_csv_name(scenario)}"
    output_file = output_file or f"{scenario.name}_out.csv"
    args = [executable, "simulate", fmu, "--stop-time", repr(scenario.stop_time),
            "--output-interval", repr(scenario.output_interval), "--input-file", input_file]
    if scenario.start_values:
        args += ["--start-values", *start_value_args(scenario)]
    return [*args, "--output-file", output_file]


def fmpy_command(scenario: Scenario, **kwargs) -> str:
    """fmpy_args as one shell line."""
    return shlex.join(fmpy_args(scenario, **kwargs))
