"""The CLI never shows a traceback; one line names the problem; exit codes say what happened
(0 ok, 1 run failed or check failed, 2 bad input, 3 internal error, 130 Ctrl-C)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

from quadfmu.cli import main

REPO = Path(__file__).resolve().parents[2]
HEAD = '[scenario]\nname = "{name}"\ndescription = "d"\nstop_time = {stop}\noutput_interval = 0.01\n'
TAIL = ('[inputs]\nmode = {mode}\n\n[expect]\nbehaviour = "b"\n\n[[expect.check]]\nlabel = "l"\n'
        'metric = "max"\nvariable = "z"\nmax = 1e9\n')


def scenario_file(tmp_path: Path, name: str = "ok", stop: float = 0.1, mode: int = 1, extra: str = "") -> Path:
    path = tmp_path / "s.toml"
    path.write_text(HEAD.format(name=name, stop=stop) + extra + "\n" + TAIL.format(mode=mode))
    return path


def cli(capsys, *argv) -> tuple[int, str]:
    code = main(list(argv))
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err


def bad_fmus(tmp_path: Path) -> dict[str, Path]:
    text = tmp_path / "text.fmu"
    text.write_text("not a zip")
    garbage_md = tmp_path / "garbage.fmu"
    with zipfile.ZipFile(garbage_md, "w") as z:
        z.writestr("modelDescription.xml", "<fmiModelDescription <<< garbage")
    no_md = tmp_path / "empty.fmu"
    with zipfile.ZipFile(no_md, "w") as z:
        z.writestr("readme.txt", "x")
    return {"text": text, "garbage_md": garbage_md, "no_md": no_md, "missing": tmp_path / "nope.fmu"}


@pytest.mark.parametrize("kind", ["text", "garbage_md", "no_md", "missing"])
def test_bad_fmu_file_is_bad_input(capsys, tmp_path, kind):
    code, err = cli(capsys, "run", str(scenario_file(tmp_path)), "--fmu", str(bad_fmus(tmp_path)[kind]))
    assert code == 2 and err.count("\n") == 1 and "--fmu" in err, err


@pytest.mark.parametrize("content, needle", [
    ("this is = not [toml", "invalid TOML"),
    ('[scenario]\nname = "x"\n', "missing field"),
])
def test_bad_scenario_file_is_bad_input(capsys, tmp_path, content, needle):
    path = tmp_path / "bad.toml"
    path.write_text(content)
    code, err = cli(capsys, "run", str(path))
    assert code == 2 and needle in err and err.count("\n") == 1, err


@pytest.mark.parametrize("name", ["../../../../tmp/escape", "/etc/evil", "a/b", "..", "x" * 200, ""])
def test_scenario_name_cannot_leave_its_folder(capsys, tmp_path, quad_fmu, name):
    code, err = cli(capsys, "run", str(scenario_file(tmp_path, name=name)), "--fmu", str(quad_fmu),
                    "--write-reference", str(tmp_path / "reference.csv"))
    assert code == 2 and "scenario.name" in err, err
    assert not list((REPO / "scenarios" / "references").glob("*escape*"))


@pytest.mark.parametrize("mode", [2**31, -(2**31) - 1, 2**40])
def test_integer_outside_the_fmu_range_is_refused_not_wrapped(capsys, tmp_path, mode):
    code, err = cli(capsys, "run", str(scenario_file(tmp_path, mode=mode)))
    assert code == 2 and "32-bit" in err, err


def test_integer_vary_outside_the_fmu_range_is_refused(capsys, tmp_path):
    code, err = cli(capsys, "sweep", "hover", "--vary", f"mode=0:{2**33}:2", "--output", str(tmp_path / "r.csv"))
    assert code == 2 and "32-bit" in err, err


def test_unknown_scenario_and_too_many_samples_are_bad_input(capsys, tmp_path):
    assert cli(capsys, "run", "no_such_scenario")[0] == 2
    code, err = cli(capsys, "run", str(scenario_file(tmp_path, stop=1e300)))
    assert code == 2 and "samples" in err, err


def test_failed_run_exits_1_with_the_reason(capsys, tmp_path, quad_fmu):
    path = scenario_file(tmp_path, extra="[start_values]\nm = 0.0\n")
    code, err = cli(capsys, "run", str(path), "--fmu", str(quad_fmu))
    assert code == 1 and "run failed" in err and "parameter m=0.0" in err, err


def test_a_run_whose_steps_need_too_much_work_fails_at_once(capsys, tmp_path, any_fmu):
    """h = 1e-12 made `quadfmu run` on quad_native.fmu hang in one doStep, deaf to Ctrl-C."""
    path = scenario_file(tmp_path, extra="[start_values]\nh = 1e-12\n")
    code, err = cli(capsys, "run", str(path), "--fmu", str(any_fmu))
    assert code == 1 and "run failed" in err and "needs more than 1000000 internal steps of h = 1e-12 s" in err, err


@pytest.mark.slow
def test_ctrl_c_during_run_ends_cleanly_and_writes_what_was_computed(tmp_path, quad_fmu):
    path = scenario_file(tmp_path, stop=600.0)
    out = tmp_path / "partial.csv"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen([sys.executable, "-c", "import sys; from quadfmu.cli import main; sys.exit(main())",
                             "run", str(path), "--fmu", str(quad_fmu), "--output", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    time.sleep(4.0)  # imports, extraction, a few seconds of stepping
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "FATAL" not in stderr.upper(), stderr
    assert "interrupted at t =" in stderr
    rows = out.read_text().splitlines()
    assert 2 < len(rows) < 60_000  # a header and what was computed, not the whole 600 s


@pytest.mark.slow
def test_a_reader_that_stops_early_ends_the_list_quietly():
    """`quadfmu list | head -3`: three lines, and quadfmu exits 0 with nothing on stderr (no
    BrokenPipeError), as a pipeline under `set -o pipefail` needs. `| true` reads nothing and is
    gone before quadfmu writes: that pipe surely breaks."""
    env = dict(os.environ, PATH=os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")]))
    for reader, lines in (("head -3", 3), ("true", 0)):
        done = subprocess.run(["bash", "-c", f"set -o pipefail; quadfmu list | {reader}"], capture_output=True,
                              text=True, env=env, timeout=60)
        assert (done.returncode, done.stderr, len(done.stdout.splitlines())) == (0, "", lines), reader
