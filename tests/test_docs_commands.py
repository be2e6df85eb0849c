"""Every shell command a page shows is run by a test, as a user types it.

A page's commands come from page_commands.commands() (its ```bash blocks, and the MAVProxy
recipes). Each is either
- run here, by test_the_pages_commands_run_as_typed[PAGE]: in page order, in one fresh folder
  prepared as the page says the user has it (PREPARE), through page_run.py inside a private
  network and mount namespace, where long-running ones are checked for what they promise and
  stopped with SIGINT;
- run by another test (COVERED: command -> that test's node id), which reads it from the page
  with page_commands as well: the test below checks that the named file does;
- or not run (EXCLUDED), with the reason, for the few a 15-minute suite cannot hold.
test_every_command_a_page_shows_is_run[PAGE-COMMAND] fails for a command in none of these.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from page_commands import PLACEHOLDERS, commands, words

sys.path.insert(0, str(Path(__file__).resolve().parent / "plant"))
from test_plant_sitl import needs_sitl

REPO = Path(__file__).resolve().parents[1]
HERE = Path(__file__).resolve().parent
SITL = Path(os.environ.get("QUADFMU_SITL", REPO.parent / "shared" / "sitl"))
PAGES = ["README.md", *sorted(p.relative_to(REPO).as_posix() for p in (REPO / "docs").glob("*.md"))]
RECIPES = {"docs/autopilots.md": ["px4 mavproxy", "ardupilot mavproxy"]}

PX4_LAUNCH = "mavbridge --autopilot px4 --launch path/to/px4"
AP_LAUNCH = "mavbridge --autopilot ardupilot --launch path/to/arducopter"
MAVPROXY = "tests/plant/test_plant_mavproxy.py::test_the_pages_mavproxy_recipe_takes_off_holds_and_lands"
VIEW = "tests/view/test_view_docs.py::test_every_command_of_the_view_page_runs_as_typed"
PLATFORMS = "tests/native/test_native_platforms.py::test_one_fmu_carries_every_platform_and_its_sources"

# (page, command without its comment) -> the test that runs it, reading it from that page.
COVERED = {
    ("README.md", PX4_LAUNCH): f"{MAVPROXY}[px4]",
    ("README.md", AP_LAUNCH): f"{MAVPROXY}[ardupilot]",
    ("docs/autopilots.md", PX4_LAUNCH): f"{MAVPROXY}[px4]",
    ("docs/autopilots.md", AP_LAUNCH): f"{MAVPROXY}[ardupilot]",
    **{("docs/autopilots.md", line): f"{MAVPROXY}[px4]" for line in commands("docs/autopilots.md", "px4 mavproxy")},
    **{("docs/autopilots.md", line): f"{MAVPROXY}[ardupilot]"
       for line in commands("docs/autopilots.md", "ardupilot mavproxy")},
    ("docs/native.md", "quadfmu build --native"): PLATFORMS,
    ("docs/native.md", "quadfmu build --native --fmi-version 3"): PLATFORMS,
    ("docs/native.md", "quadfmu build --native --host-only"):
        "tests/native/test_native_build.py::test_cli_builds_it_as_the_page_says",
    ("docs/native.md", next(c for c in commands("docs/native.md") if c.startswith("cc "))):
        "tests/native/test_native_build.py::test_the_pages_compile_command_rebuilds_it_from_its_sources",
    **{("docs/view.md", words(line)): VIEW for line in commands("docs/view.md") if "path/to/" not in line},
    ("docs/campaigns.md", "mavbridge campaign ardupilot_wind.toml --out ardupilot --workers 2 --resume"):
        "tests/campaign/test_campaign_sitl.py::"
        "test_an_interrupted_ardupilot_campaign_keeps_its_finished_runs_and_resumes_the_rest",
    **{("docs/scenarios.md", line): "tests/scenarios/test_scenarios_fmpy_cli.py::"
       f"test_fmpy_cli_command_runs_and_matches_the_runner[{line.split('--output-file ')[1].removesuffix('_out.csv')}]"
       for line in commands("docs/scenarios.md") if line.startswith("fmpy simulate ")},
}

_SUITE = "the test suite itself: CI runs it (.ci/run), a test cannot run the suite it is part of"
_PIP = "needs a package index and builds the wheel: .ci/run installs the package this way, then runs it"
# (page, command without its comment) -> why no test runs it. test_what_is_excluded_exists checks what they name.
EXCLUDED = {
    ("README.md", next(c for c in commands("README.md") if "pip install -q ." in c)): _PIP,
    ("README.md", next(c for c in commands("README.md") if c.endswith("-n 2") and "[test]" in c)): _SUITE,
    ("README.md", "QUADFMU_SITL=$HOME/sitl .venv/bin/python -m pytest -q -p no:cacheprovider -n 2 tests/plant"): _SUITE,
    ("docs/development.md", 'python3 -m venv .venv && .venv/bin/pip install -q -e ".[test,docs]"'): _PIP,
    ("docs/development.md", '.venv/bin/python -m pytest -q -n 2 -m "not slow"'): _SUITE,
    ("docs/development.md", ".venv/bin/python -m pytest -q -n 2"): _SUITE,
    ("docs/index.md", "pip install ."): _PIP,
    ("docs/gateway.md", 'pip install "quadfmu[cosim]"'): _PIP,
    ("docs/scenarios.md", 'pip install "quadfmu[sweep]"'): _PIP,
    ("docs/scenarios.md", next(c for c in commands("docs/scenarios.md") if "--samples 2000" in c)):
        "2000 runs of quad.fmu: about 20 min on 2 cores (1.4 runs/s measured); tests/scenarios/test_scenarios_sweep.py "
        "runs random draws (--samples, --seed) on a few samples",
    **{("docs/benchmarks.md", words(c)): "a benchmark: minutes to tens of minutes of measuring each; "
       "benchmarks/report.py runs them all" for c in commands("docs/benchmarks.md")},
}


def _checkout(folder: Path) -> None:
    """The repository's tracked files, as a clone has them, and the test environment as its .venv."""
    tracked = subprocess.run(["git", "ls-files", "-z"], cwd=REPO,
                             capture_output=True, check=True).stdout
    for name in tracked.decode().split("\0"):
        if name and (REPO / name).is_file():
            (folder / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, folder / name)
    (folder / ".venv").symlink_to(sys.prefix)


def _scenarios(folder: Path, quad_fmu: Path) -> dict:
    shutil.copy(quad_fmu, folder / "quad.fmu")
    shutil.copytree(REPO / "scenarios", folder / "scenarios")  # the fmpy input files of a checkout
    shutil.copy(REPO / "scenarios" / "step_response.toml", folder / "my_scenario.toml")
    return {"scenario": "my_scenario.toml", "quad_fmu": "quad.fmu", "host": "127.0.0.1",
            "prepare": ["dask scheduler --host 127.0.0.1 --port 8786 &", "dask worker tcp://127.0.0.1:8786 &"]}


def _readme(folder: Path, quad_fmu: Path) -> dict:
    env = dict(os.environ, QUADFMU_FMU=str(quad_fmu))
    subprocess.run([str(Path(sys.executable).parent / "mavbridge"), "--speed", "0", "--duration", "2", "--record",
                    "flight.csv", "--out", "udpout:127.0.0.1:9"], cwd=folder, env=env, check=True, timeout=120,
                   capture_output=True)  # the flight.csv a --record made
    return {}


def _autopilots(folder: Path, quad_fmu: Path) -> dict:
    """A PX4 SITL build (bin/px4 and its px4-* links, etc/), arducopter on the PATH and its params/ here."""
    from mavbridge.plant.launch import prepare_px4

    prepare_px4(SITL / "px4", folder)
    shutil.copytree(SITL / "ardupilot" / "params", folder / "params")
    return {"px4": str(folder / "px4"), "PATH": str(SITL / "ardupilot")}


def _campaigns(folder: Path, quad_fmu: Path) -> dict:
    """The shipped example campaigns and their plan where the user has them; RUN_ID: the first run's id."""
    from mavbridge.campaign.spec import load_campaign

    for name in ("px4_wind.toml", "ardupilot_wind.toml", "short_hop.plan"):
        shutil.copy(REPO / "mavbridge" / "campaign" / "examples" / name, folder)
    return {"run_id": load_campaign(folder / "px4_wind.toml").expand()[0]["run_id"]}


# page -> how the user's folder looks before the page's first command (returns placeholder values).
PREPARE = {"README.md": _readme, "docs/scenarios.md": _scenarios, "docs/development.md": lambda f, q: _checkout(f),
           "docs/autopilots.md": _autopilots, "docs/campaigns.md": _campaigns}


def _shown() -> list[tuple[str, str]]:
    return [(page, c) for page in PAGES for c in [*commands(page), *(line for name in RECIPES.get(page, [])
                                                                    for line in commands(page, name))]]


def run_here(page: str) -> list[str]:
    """The page's commands this file runs: all but those COVERED or EXCLUDED."""
    return [c for c in commands(page) if (page, words(c)) not in COVERED and (page, words(c)) not in EXCLUDED]


@pytest.mark.parametrize(("page", "command"), _shown(), ids=[f"{p}-{words(c)[:60]}" for p, c in _shown()])
def test_every_command_a_page_shows_is_run(page, command):
    key = (page, words(command))
    if key in COVERED:
        path, _, name = COVERED[key].partition("::")
        source = (REPO / path).read_text()
        assert re.search(rf"^def {re.escape(name.split('[')[0])}\(", source, re.M), COVERED[key]
        helpers = source + "".join((REPO / path).with_name(m + ".py").read_text()
                                   for m in re.findall(r"^from (\w+) import", source, re.M)
                                   if (REPO / path).with_name(m + ".py").is_file())
        assert "page_commands" in helpers and Path(page).name in helpers, \
            f"{COVERED[key]} does not read its command from {page} through page_commands"
    elif key in EXCLUDED:
        assert EXCLUDED[key]
    else:
        assert command in run_here(page) and page in PAGES


def test_the_tables_name_only_commands_the_pages_show():
    shown = {(page, words(c)) for page, c in _shown()}
    assert sorted(set(COVERED) - shown) == [] and sorted(set(EXCLUDED) - shown) == []
    assert set(COVERED).isdisjoint(EXCLUDED)


def test_what_is_excluded_exists():
    """The benchmarks, extras and suites the excluded lines name are there to be run."""
    extras = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    for page, command in EXCLUDED:
        for extra in re.findall(r'\.?\[([\w,]+)\]', command):
            assert set(extra.split(",")) <= set(extras), (page, command)
        for script in re.findall(r"python (benchmarks/\w+\.py)", command):
            assert (REPO / script).is_file(), script
        for folder in re.findall(r" (tests/\w+)$", command):
            assert (REPO / folder).is_dir(), folder


def test_every_placeholder_a_page_uses_has_a_value():
    """What looks like a placeholder on a page (path/to/..., $HOME/..., HOST, RUN_ID) is in the one table."""
    for page, command in _shown():
        for placeholder in re.findall(r"(?<![\w/])/?path/to/[\w.]+|\$HOME/\w+|\b[A-Z]+_ID\b|tcp://HOST:", command):
            assert placeholder in PLACEHOLDERS, (page, placeholder)


def _flies(page: str) -> bool:
    return any(p in c for c in run_here(page) for p in ("path/to/px4", "path/to/arducopter", "/path/to/sitl"))


def _page_param(page: str):
    if not _flies(page):
        return page
    return pytest.param(page, marks=[needs_sitl, pytest.mark.sitl])


@pytest.mark.slow
@pytest.mark.parametrize("page", [_page_param(p) for p in PAGES if run_here(p)])
def test_the_pages_commands_run_as_typed(page, quad_fmu, tmp_path, fmu_cache):
    run_page(page, quad_fmu, tmp_path)


def run_page(page: str, quad_fmu: Path, folder: Path) -> None:
    places = {"sitl": str(SITL), "px4": str(SITL / "px4"), "arducopter": str(SITL / "ardupilot" / "arducopter"),
              **(PREPARE.get(page, lambda f, q: {})(folder, quad_fmu) or {})}
    shown = run_here(page)
    env = dict(os.environ, QUADFMU_NETNS="1", PYTHONPATH=os.pathsep.join([str(REPO), str(HERE)]))
    proc = subprocess.run(["unshare", "-n", "-m", sys.executable, str(HERE / "page_run.py"), str(folder),
                           json.dumps(places), *shown], capture_output=True, text=True, timeout=1200, env=env)
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    assert lines, f"no result (exit {proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    result = json.loads(lines[-1][len("RESULT "):])
    report = "\n".join(f"{o['typed']}\n    -> {o.get('result', '')}{'; ' if 'result' in o and 'error' in o else ''}"
                       f"{o.get('error', '')}" for o in result["outcomes"])
    failed = [o for o in result["outcomes"] if "error" in o]
    assert result["ok"], f"{report}\n\n{failed[-1].get('trace', '') if failed else ''}"
    assert [o["command"] for o in result["outcomes"]] == [*places.get("prepare", []), *shown]
