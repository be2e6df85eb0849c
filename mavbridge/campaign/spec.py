"""The campaign file (TOML) and its expansion into runs.

    [campaign]  name, autopilot (px4 | ardupilot), binary, vehicle, frame, fmu, runs, seed,
                run_timeout (wall s), sim_timeout (simulated s), speed
    [mission]   plan = "FILE.plan"  or  home = [lat, lon, alt] with items = [{command, params, frame}, ...]
    [autopilot_params]  NAME = value for every run
    [vary]      FACTOR = {values = [...]} | {range = [lo, hi], steps = n} | {distribution = ..., ...},
                each optionally with = "OTHER" (moves along with OTHER's values instead of multiplying)
    [pass]      METRIC = threshold

Grid factors multiply; `runs` repeats each grid point with fresh random draws. A run's random
values come from a generator seeded by (campaign seed, run index): a run's conditions never
depend on which other runs there are. A run id is its index and a hash of everything that makes
the run what it is, so a changed campaign file never resumes into old results.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from quadfmu.vehicles import preset, preset_names

from ..air import SIGMA_Z_RATIO, air_start_values
from .metrics import BOOLEAN, METRICS
from .plan import Mission, PlanError, mission_from_items, read_plan

AUTOPILOTS = ("px4", "ardupilot")
# Factors with a meaning of their own (default value, description); besides them: efficiency1..4,
# param.NAME (an autopilot parameter) and fmu.NAME (any FMU start value).
FACTORS = {
    "wind_speed": (0.0, "m/s, mean wind"),
    "wind_direction": (0.0, "deg, where the wind comes from (0 north, 90 east)"),
    "turbulence": (0.0, "m/s, Dryden sigma along the wind (across: 0.53 of it)"),
    "seed": (0, "sensor noise and turbulence seed"),
    "mass_scale": (1.0, "factor on the vehicle's mass"),
    "inertia_scale": (1.0, "factor on its three moments of inertia"),
    "motor_constant_scale": (1.0, "factor on the rotors' thrust coefficient k"),
    **{f"efficiency{i}": (1.0, f"rotor {i}'s thrust and drag factor (a weak motor: < 1)") for i in range(1, 5)},
}
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"), "choice": ("values",)}
DEFAULT_PASS = {"landing_error": 1.5, "cross_track_error": 3.0, "failsafe": False, "disarmed_on_ground": True}
BINARY_ENV = {"px4": "MAVBRIDGE_PX4", "ardupilot": "MAVBRIDGE_ARDUCOPTER"}  # a worker's own path


class CampaignError(ValueError):
    """A campaign file that cannot be run; the message names the bad value."""


@dataclass
class Factor:
    name: str
    values: list | None = None  # grid values
    distribution: dict | None = None  # a random draw per run
    leader: str | None = None  # `with`: moves along with this factor's values


@dataclass
class Campaign:
    name: str
    autopilot: str
    binary: str
    mission: Mission
    vehicle: str | None = None
    frame: int | None = None
    fmu: str = "native"
    runs: int = 1
    seed: int = 0
    run_timeout: float = 600.0
    sim_timeout: float = 300.0
    speed: float = 0.0
    autopilot_params: dict = field(default_factory=dict)
    factors: list[Factor] = field(default_factory=list)
    thresholds: dict = field(default_factory=lambda: dict(DEFAULT_PASS))
    source: Path | None = None

    def expand(self) -> list[dict]:
        """Every run: {run_id, index, conditions, flight}, in a fixed order."""
        grid = [f for f in self.factors if f.values is not None and f.leader is None]
        followers = {f.name: f for f in self.factors if f.leader is not None}
        randoms = [f for f in self.factors if f.distribution is not None]
        points = list(itertools.product(*(range(len(f.values)) for f in grid))) or [()]
        runs = []
        for point in points:
            for _ in range(self.runs):
                index = len(runs)
                conditions = {}
                for f, k in zip(grid, point):
                    conditions[f.name] = f.values[k]
                    for g in followers.values():
                        if g.leader == f.name:
                            conditions[g.name] = g.values[k]
                rng = np.random.default_rng([self.seed, index])
                for f in randoms:
                    conditions[f.name] = draw(f.distribution, rng)
                runs.append(self.run(index, conditions))
        return runs

    def run(self, index: int, conditions: dict) -> dict:
        flight = {"autopilot": self.autopilot, "binary": self.binary, "vehicle": self.vehicle, "frame": self.frame,
                  "fmu": self.fmu, "mission": self.mission.to_dict(), "speed": self.speed,
                  "sim_timeout": self.sim_timeout, "run_timeout": self.run_timeout,
                  "fmu_values": fmu_values(conditions, self.vehicle or default_vehicle(self.autopilot)),
                  "autopilot_params": {**self.autopilot_params, **{k[6:]: v for k, v in conditions.items()
                                                                   if k.startswith("param.")}},
                  "seed": int(conditions.get("seed", 0))}
        digest = hashlib.sha1(json.dumps({"flight": {k: v for k, v in flight.items() if k != "binary"},
                                          "conditions": conditions}, sort_keys=True, default=str).encode())
        return {"run_id": f"{index:04d}-{digest.hexdigest()[:8]}", "index": index, "conditions": conditions,
                "flight": flight}

    def varied(self) -> list[str]:
        return [f.name for f in self.factors]


def default_vehicle(autopilot: str) -> str:
    from ..plant.profiles import PROFILES

    return PROFILES[autopilot].default_vehicle


def draw(distribution: dict, rng: np.random.Generator):
    kind = distribution["distribution"]
    if kind == "uniform":
        return float(rng.uniform(distribution["low"], distribution["high"]))
    if kind == "normal":
        return float(rng.normal(distribution["mean"], distribution["std"]))
    values = distribution["values"]
    return values[int(rng.integers(len(values)))]


def fmu_values(conditions: dict, vehicle: str) -> dict:
    """FMU start values of a run's conditions (on top of the plant's own for its vehicle)."""
    c = {name: default for name, (default, _) in FACTORS.items()}
    c.update(conditions)
    speed, direction = float(c["wind_speed"]), math.radians(float(c["wind_direction"]))
    sigma = float(c["turbulence"])
    wind = (-speed * math.cos(direction), -speed * math.sin(direction), 0.0)  # the air moves away from where it comes
    values = air_start_values(wind if speed else None, (sigma, SIGMA_Z_RATIO * sigma) if sigma else None)
    base = preset(vehicle)
    values.update({"seed": int(c["seed"]), "turbulence_seed": int(c["seed"]),
                   "m": base["m"] * float(c["mass_scale"]), "k": base["k"] * float(c["motor_constant_scale"]),
                   **{axis: base[axis] * float(c["inertia_scale"]) for axis in ("Ixx", "Iyy", "Izz")},
                   **{f"efficiency{i}": float(c[f"efficiency{i}"]) for i in range(1, 5)}})
    values.update({k[4:]: v for k, v in conditions.items() if k.startswith("fmu.")})
    return values


def _factor(name: str, raw, where: str) -> Factor:
    if not (name in FACTORS or name.startswith(("param.", "fmu.")) and len(name.split(".", 1)[1]) > 0):
        raise CampaignError(f"{where}: unknown factor {name!r} (known: {', '.join(FACTORS)}, param.NAME for an "
                            f"autopilot parameter, fmu.NAME for an FMU start value)")
    if not isinstance(raw, dict):
        raw = {"values": raw if isinstance(raw, list) else [raw]}
    keys = set(raw) - {"with"}
    leader = raw.get("with")
    if "values" in raw and "distribution" not in raw:
        values = raw["values"]
        if not isinstance(values, list) or not values:
            raise CampaignError(f"{where}.{name}: values must be a non-empty list, got {values!r}")
        _check_numbers(values, f"{where}.{name}.values")
        return Factor(name, values=values, leader=leader)
    if "range" in raw:
        bounds = raw["range"]
        if not (isinstance(bounds, list) and len(bounds) == 2):
            raise CampaignError(f"{where}.{name}: range must be [low, high], got {bounds!r}")
        _check_numbers(bounds, f"{where}.{name}.range")
        if "steps" in raw:
            steps = raw["steps"]
            if not isinstance(steps, int) or steps < 1:
                raise CampaignError(f"{where}.{name}: steps must be an integer >= 1, got {steps!r}")
            values = [float(v) for v in np.linspace(bounds[0], bounds[1], steps)]
        elif "step" in raw:
            step = raw["step"]
            if not isinstance(step, int | float) or step <= 0:
                raise CampaignError(f"{where}.{name}: step must be > 0, got {step!r}")
            values = [float(v) for v in np.arange(bounds[0], bounds[1] + step * 1e-9, step)]
        else:
            raise CampaignError(f"{where}.{name}: a range needs steps = N or step = S")
        if not values:
            raise CampaignError(f"{where}.{name}: range {bounds!r} is empty")
        return Factor(name, values=values, leader=leader)
    kind = raw.get("distribution")
    if kind is not None:
        if kind not in DISTRIBUTIONS:
            raise CampaignError(f"{where}.{name}: distribution {kind!r} (known: {', '.join(DISTRIBUTIONS)})")
        missing = [k for k in DISTRIBUTIONS[kind] if k not in raw]
        if missing:
            raise CampaignError(f"{where}.{name}: a {kind} distribution needs {', '.join(missing)}")
        if leader is not None:
            raise CampaignError(f"{where}.{name}: `with` is for grid values, not random draws")
        if kind == "choice":
            _check_numbers(raw["values"], f"{where}.{name}.values")
        else:
            _check_numbers([raw[k] for k in DISTRIBUTIONS[kind]], f"{where}.{name}")
        return Factor(name, distribution=dict(raw))
    raise CampaignError(f"{where}.{name}: expected values = [...], range = [lo, hi] or distribution = ..., "
                        f"got keys {sorted(keys)}")


def _check_numbers(values: list, where: str) -> None:
    for v in values:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise CampaignError(f"{where}: {v!r} is not a finite number")


def _table(data: dict, key: str, where: str) -> dict:
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise CampaignError(f"{where}: [{key}] must be a table")
    return value


def resolve_binary(autopilot: str, binary: str, base: Path | None) -> str:
    """The autopilot's path: $MAVBRIDGE_PX4 / $MAVBRIDGE_ARDUCOPTER where set (a worker's own),
    else the campaign's, relative to the campaign file."""
    env = os.environ.get(BINARY_ENV[autopilot])
    if env:
        return env
    path = Path(os.path.expandvars(os.path.expanduser(binary)))
    if not path.is_absolute() and base is not None:
        path = base / path
    return str(path)


def load_campaign(path: Path | str) -> Campaign:
    path = Path(path)
    where = str(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as error:
        raise CampaignError(f"campaign {where!r}: {error}") from None
    except tomllib.TOMLDecodeError as error:
        raise CampaignError(f"campaign {where!r} is not TOML: {error}") from None
    head = _table(data, "campaign", where)
    unknown = set(data) - {"campaign", "mission", "autopilot_params", "vary", "pass"}
    if unknown:
        raise CampaignError(f"{where}: unknown table(s) {sorted(unknown)}")
    autopilot = head.get("autopilot")
    if autopilot not in AUTOPILOTS:
        raise CampaignError(f"{where}: campaign.autopilot {autopilot!r} must be one of {', '.join(AUTOPILOTS)}")
    if not isinstance(head.get("binary"), str):
        raise CampaignError(f"{where}: campaign.binary (the {autopilot} SITL) is missing")
    known = {"name", "autopilot", "binary", "vehicle", "frame", "fmu", "runs", "seed", "run_timeout", "sim_timeout",
             "speed"}
    if set(head) - known:
        raise CampaignError(f"{where}: unknown campaign key(s) {sorted(set(head) - known)} (known: {sorted(known)})")
    base = path.resolve().parent
    mission_table = _table(data, "mission", where)
    try:
        if "plan" in mission_table:
            plan = Path(mission_table["plan"])
            mission = read_plan(plan if plan.is_absolute() else base / plan)
        elif "items" in mission_table:
            mission = mission_from_items(mission_table.get("home"), mission_table["items"], f"{where}: [mission]")
        else:
            raise CampaignError(f"{where}: [mission] needs plan = \"FILE.plan\" or home = [...] with items = [...]")
    except PlanError as error:
        raise CampaignError(str(error)) from None
    vehicle = head.get("vehicle")
    if vehicle is not None and vehicle not in preset_names():
        raise CampaignError(f"{where}: campaign.vehicle {vehicle!r} must be one of {', '.join(preset_names())}")
    frame = head.get("frame")
    if frame is not None:
        from ..plant.profiles import FRAME_NAMES

        if str(frame).lower() not in FRAME_NAMES:
            raise CampaignError(f"{where}: campaign.frame {frame!r} must be one of {', '.join(FRAME_NAMES)}")
        frame = FRAME_NAMES[str(frame).lower()]
    fmu = head.get("fmu", "native")
    if fmu not in ("native", "python"):
        fmu_path = Path(fmu) if Path(fmu).is_absolute() else base / fmu
        if not fmu_path.is_file():
            raise CampaignError(f"{where}: campaign.fmu {fmu!r}: not 'native', 'python' nor an existing file")
        fmu = str(fmu_path)
    numbers = {}
    for key, default, lo, hi in (("runs", 1, 1, 100000), ("seed", 0, 0, 2**31 - 1), ("run_timeout", 600.0, 10, 86400),
                                 ("sim_timeout", 300.0, 10, 86400), ("speed", 0.0, 0, 100)):
        value = head.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int | float) or not lo <= value <= hi:
            raise CampaignError(f"{where}: campaign.{key} {value!r} must be a number in {lo}..{hi}")
        if key in ("runs", "seed") and not isinstance(value, int):
            raise CampaignError(f"{where}: campaign.{key} {value!r} must be an integer")
        numbers[key] = value
    vary = _table(data, "vary", where)
    factors = [_factor(name, raw, f"{where}: vary") for name, raw in vary.items()]
    names = {f.name for f in factors}
    for f in factors:
        if f.leader is not None:
            lead = next((g for g in factors if g.name == f.leader), None)
            if f.leader not in names or lead.values is None or lead.leader is not None:
                raise CampaignError(f"{where}: vary.{f.name}: with = {f.leader!r} must name a grid factor of [vary]")
            if len(lead.values) != len(f.values):
                raise CampaignError(f"{where}: vary.{f.name} has {len(f.values)} values, {f.leader} has "
                                    f"{len(lead.values)}: `with` pairs them one to one")
    thresholds = dict(DEFAULT_PASS)
    for name, limit in _table(data, "pass", where).items():
        if name not in METRICS:
            raise CampaignError(f"{where}: pass.{name}: unknown metric (known: {', '.join(METRICS)})")
        if name in BOOLEAN:
            if not isinstance(limit, bool):
                raise CampaignError(f"{where}: pass.{name} must be true or false, got {limit!r}")
        elif isinstance(limit, bool) or not isinstance(limit, int | float) or not limit > 0:
            raise CampaignError(f"{where}: pass.{name} {limit!r} must be a number > 0 ({METRICS[name][0]})")
        thresholds[name] = limit
    params = _table(data, "autopilot_params", where)
    _check_numbers(list(params.values()), f"{where}: autopilot_params")
    return Campaign(name=str(head.get("name", path.stem)), autopilot=autopilot,
                    binary=resolve_binary(autopilot, head["binary"], base), mission=mission, vehicle=vehicle,
                    frame=frame, fmu=fmu, autopilot_params=params, factors=factors, thresholds=thresholds,
                    source=path, **numbers)
