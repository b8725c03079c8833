"""The opt-in hardware flags parse in both spellings, also when PORT is an existing path
(a pty or /dev/ttyACM0 is a file pytest could take for a test path)."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HARDWARE_TESTS = "tests/drivers/test_grbl_hardware.py"


@pytest.mark.parametrize("spelling", [["--platform", "/dev/null"], ["--platform=/dev/null"]])
def test_platform_option_takes_a_port_that_exists(spelling: list[str]) -> None:
    run = subprocess.run([sys.executable, "-m", "pytest", "--co", "-q", *spelling,
                          HARDWARE_TESTS], capture_output=True, text=True, cwd=ROOT,
                         timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "unrecognized arguments" not in run.stderr
    assert "test_a_stored_work_offset_does_not_shift_the_platform" in run.stdout
