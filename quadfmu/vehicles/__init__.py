"""Vehicle presets as data: FMU start values for a named quadcopter (`<name>.toml` beside this file).

    paper  the seed paper's quad (Luukkonen 2011 parameters), plus frame: quad.fmu's defaults
    iris   PX4's 3DR Iris as PX4's Gazebo model (iris.sdf) defines it, X frame

A preset holds physics only; which autopilot flies it, and with which motor map, is mavbridge's.
"""

from __future__ import annotations

import tomllib
from importlib import resources


def preset_names() -> list[str]:
    """The shipped presets, sorted."""
    return sorted(f.name[:-5] for f in resources.files(__package__).iterdir() if f.name.endswith(".toml"))


def preset(name: str) -> dict:
    """FMU start values of preset `name`; raises KeyError naming the known ones."""
    if name not in preset_names():
        raise KeyError(f"no vehicle preset {name!r} (known: {', '.join(preset_names())})")
    data = tomllib.loads(resources.files(__package__).joinpath(f"{name}.toml").read_text())
    return dict(data["parameters"])
