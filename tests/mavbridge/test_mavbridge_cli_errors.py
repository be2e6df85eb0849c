"""The `mavbridge` command refuses bad values at the edge: one line naming the value, exit code 2."""

from __future__ import annotations

import pytest

from mavbridge.cli import main


def refused(capsys, *argv: str) -> str:
    with pytest.raises(SystemExit) as stopped:
        main(list(argv))
    assert stopped.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err.strip().splitlines()[-1]


@pytest.mark.parametrize("autopilot", [[], ["--autopilot", "px4"], ["--autopilot", "ardupilot"]])
@pytest.mark.parametrize("altitude", ["1e9", "20000", "-5000"])
def test_a_home_above_the_barometers_atmosphere_is_refused(capsys, autopilot, altitude):
    line = refused(capsys, *autopilot, "--home", f"0,0,{altitude}")
    assert f"home altitude '{altitude}' must be in [-1000, 11000] m" in line, line


def test_an_autopilot_parameter_file_that_is_not_text_is_refused_by_name(capsys, tmp_path):
    binary = tmp_path / "params.bin"
    binary.write_bytes(bytes(range(256)))
    line = refused(capsys, "--autopilot", "px4", "--launch", str(tmp_path), "--autopilot-params", str(binary))
    assert str(binary) in line and "not a text file" in line, line


def test_an_autopilot_parameter_file_with_a_bad_line_names_file_and_line(capsys, tmp_path):
    bad = tmp_path / "bad.params"
    bad.write_text("MPC_XY_P 0.95\nMPC_Z_P\n")
    line = refused(capsys, "--autopilot", "px4", "--launch", str(tmp_path), "--autopilot-params", str(bad))
    assert f"{bad}:2" in line and "NAME VALUE" in line, line


def test_autopilot_parameters_without_launch_are_not_ignored_in_silence(capsys, tmp_path):
    good = tmp_path / "good.params"
    good.write_text("MPC_XY_P 0.95\n")
    line = refused(capsys, "--autopilot", "px4", "--autopilot-params", str(good))
    assert f"--autopilot-params {good} needs --launch" in line, line
