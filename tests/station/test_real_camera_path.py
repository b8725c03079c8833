"""The real camera path of `station scan`, end to end, on the pylibfreenect2 stand-in and
the emulated platform: --camera picks the Kinect among several, --pipeline is checked."""

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from drivers.errors import CameraUnavailableError
from drivers.kinect import freenect2_camera
from drivers.sim.grbl_emulator import GrblEmulator
from station.cli import exit_codes
from station.cli.app import app
from station.session_loader import load_session
from tests.drivers.fake_pylibfreenect2 import make_module
from tests.sim_speed import QUICK_PLATFORM, set_options

runner = CliRunner()
FAST = set_options((*QUICK_PLATFORM, "scan.settle_s=0", "scan.burst_frames=3"))


def test_scan_with_the_kinect_chosen_by_serial(tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    module = make_module(pipelines=("cpu", "cl"), serials=(b"000111", b"000222"))
    monkeypatch.setattr(freenect2_camera, "load_module", lambda: module)
    result = runner.invoke(app, ["scan", "--tree", "2", "--sim-platform", "--no-process",
                                 "--camera", "000222", "--pipeline", "cpu",
                                 "--sessions", str(tmp_path), *FAST])
    assert result.exit_code == 0, result.stderr
    m = load_session(Path(result.stdout.strip().splitlines()[-1])).manifest
    assert m["devices"]["camera"]["serial"] == "000222"
    assert m["devices"]["camera"]["extra"]["pipeline"] == "cpu"
    assert m["config"]["camera"]["serial"] == "000222"
    assert m["status"] == "complete"


def test_unknown_serial_is_refused_with_the_ones_found(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    module = make_module(serials=(b"000111",))
    monkeypatch.setattr(freenect2_camera, "load_module", lambda: module)
    result = runner.invoke(app, ["scan", "--tree", "2", "--sim-platform", "--no-process",
                                 "--camera", "999", "--sessions", str(tmp_path), *FAST])
    assert result.exit_code == exit_codes.DEVICE  # a missing device: 3, as everywhere
    assert "000111" in result.stderr and "Traceback" not in result.output


@pytest.mark.parametrize("command", [["scan", "--tree", "2", "--no-process"],
                                     ["calibrate", "platform"]])
def test_no_kinect_is_exit_3_with_one_line(command: list[str], tmp_path: Path,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    module = make_module(serials=())
    monkeypatch.setattr(freenect2_camera, "load_module", lambda: module)
    with GrblEmulator(max_rate_deg_per_min=360000, accel_deg_per_s2=100000) as board:
        result = runner.invoke(app, [*command, "--sessions", str(tmp_path), *FAST,
                                     "--set", f"platform.port={json.dumps(board.port)}"])
    assert result.exit_code == exit_codes.DEVICE, result.output
    assert "no Kinect V2 found" in result.stderr and "Traceback" not in result.output


def test_the_install_hint_keeps_its_brackets(tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    def missing() -> None:
        raise CameraUnavailableError(f"pylibfreenect2 cannot be imported: "
                                     f"{freenect2_camera.INSTALL_ADVICE}")

    monkeypatch.setattr(freenect2_camera, "load_module", missing)
    for command in (["scan", "--tree", "2", "--sim-platform", "--no-process"], ["doctor"]):
        result = runner.invoke(app, [*command, "--sessions", str(tmp_path)]
                               if command[0] == "scan" else command, env={"COLUMNS": "400"})
        assert result.exit_code == exit_codes.DEVICE, result.output
        assert "pip install 'jujube-station[kinect]'" in result.output


def test_bad_pipeline_name_is_refused_before_any_device(tmp_path: Path) -> None:
    result = runner.invoke(app, ["scan", "--tree", "2", "--pipeline", "fast",
                                 "--sessions", str(tmp_path)])
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "camera.pipeline is 'fast'" in result.stderr
    assert not any(tmp_path.iterdir())
