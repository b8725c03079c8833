"""`--trace-serial FILE`: every line to and from the GRBL board, timestamped."""

import re
from pathlib import Path

from typer.testing import CliRunner

from station.cli.app import app

runner = CliRunner()
STAMP = r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3} "


def test_doctor_writes_the_serial_trace(tmp_path: Path) -> None:
    trace = tmp_path / "serial.log"
    result = runner.invoke(app, ["doctor", "--sim", "--trace-serial", str(trace)])
    assert result.exit_code == 0, result.output
    lines = trace.read_text().splitlines()
    assert all(re.match(STAMP, line) for line in lines), lines[:3]
    bodies = [line.split(" ", 1)[1] for line in lines]
    assert "> 0x18 (soft reset)" in bodies and "< Grbl 1.1h ['$' for help]" in bodies
    assert "> $I" in bodies and "> G21 G90 G94" in bodies
    assert any(b.startswith("> G21 G53 G0 X5.000") for b in bodies)  # the test move
    assert bodies.count("< ok") >= 6
    assert "> ?" not in result.stderr  # not on the console without -v


def test_an_unwritable_trace_file_is_bad_input(tmp_path: Path) -> None:
    result = runner.invoke(app, ["doctor", "--sim", "--trace-serial",
                                 str(tmp_path / "no-such-dir" / "serial.log")])
    assert result.exit_code == 2
    assert "cannot write the serial trace" in result.stderr
