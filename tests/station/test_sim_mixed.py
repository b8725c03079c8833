"""Bench tests: one simulated device beside a real one. Here the 'real' platform is the
real GRBL driver on an emulator port given as platform.port, so the real-platform path
(port from configuration, rig following the reported angle) runs end to end."""

from pathlib import Path

from typer.testing import CliRunner

from drivers.sim.grbl_emulator import GrblEmulator
from station.cli import exit_codes
from station.cli.app import app
from station.session_loader import load_session

runner = CliRunner()
FAST = ["--set", "scan.settle_s=0", "--set", "scan.burst_frames=2", "--set",
        "sim.pace_frames=false"]


def test_simulated_camera_with_a_real_platform_port(tmp_path: Path) -> None:
    with GrblEmulator(max_rate_deg_per_min=360000, accel_deg_per_s2=100000) as board:
        result = runner.invoke(app, [
            "scan", "--tree", "6", "--sim-camera", "--no-process", "--sessions", str(tmp_path),
            "--set", f"platform.port={board.port}", *FAST])
        assert result.exit_code == 0, result.stderr
        assert board.received_lines.count("G4 P0.01") >= 3  # 0, 180 and back to 0
    session = load_session(Path(result.stdout.strip().splitlines()[-1]))
    m = session.manifest
    assert m["simulation"] == {"sim_platform": False, "sim_camera": True,
                               "sim_scene": "procedural"}
    assert m["devices"]["platform"]["address"] == board.port
    assert m["status"] == "complete"


def test_simulated_platform_with_a_real_camera_says_no_camera(tmp_path: Path) -> None:
    result = runner.invoke(app, ["scan", "--tree", "6", "--sim-platform", "--no-process",
                                 "--sessions", str(tmp_path), *FAST])
    assert result.exit_code == exit_codes.DEVICE
    assert "pylibfreenect2" in result.stderr and "docs/hardware.md" in result.stderr


def test_a_missing_platform_port_is_refused_before_a_session_exists(tmp_path: Path) -> None:
    result = runner.invoke(app, ["scan", "--tree", "6", "--sim-camera", "--no-process",
                                 "--sessions", str(tmp_path / "s"),
                                 "--set", "platform.port=/dev/ttyNOPE9"])
    assert result.exit_code == exit_codes.DEVICE
    assert "serial port /dev/ttyNOPE9 does not exist" in result.stderr
    assert not (tmp_path / "s").exists()
