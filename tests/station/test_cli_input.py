"""Bad input is refused with one clear line and a non-zero status, before any device."""

from pathlib import Path

import pytest
from typer.testing import CliRunner

from station.cli import exit_codes
from station.cli.app import app

runner = CliRunner()


@pytest.mark.parametrize("tree", ["0", "-3", "abc", "../x", "12.5", "1e3", "", "1234567"])
def test_bad_tree_ids_are_refused_before_any_device(tree: str, tmp_path: Path) -> None:
    result = runner.invoke(app, ["scan", "--tree", tree, "--sim", "--sessions", str(tmp_path)])
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "must be a positive integer" in result.stderr
    assert "Traceback" not in result.output
    assert not any(tmp_path.iterdir())  # no session created


def test_missing_tree_is_explained(tmp_path: Path) -> None:
    result = runner.invoke(app, ["scan", "--sim", "--sessions", str(tmp_path)])
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "--tree is required" in result.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--set", "scan.burst_frame=3"], "unknown config key scan.burst_frame"),
        (["--set", "scan.burst_frames=zero"], "scan.burst_frames must be an integer"),
        (["--set", "targets.ball_radius=-0.1"], "targets.ball_radius is -0.1"),
        (["--config", "/nonexistent/station.toml"], "does not exist"),
    ],
)
def test_bad_configuration_is_refused_naming_the_key(
    args: list[str], message: str, tmp_path: Path
) -> None:
    result = runner.invoke(
        app, ["scan", "--tree", "12", "--sim", "--sessions", str(tmp_path), *args]
    )
    assert result.exit_code == exit_codes.BAD_INPUT, result.output
    assert message in result.stderr
    assert result.stderr.count("\n") <= 2  # one line (rich may wrap once)
    assert not any(tmp_path.iterdir())


def test_scene_without_sim_is_refused(tmp_path: Path) -> None:
    mesh = tmp_path / "scene.ply"
    mesh.write_text("ply\n")
    result = runner.invoke(app, ["scan", "--tree", "1", "--scene", str(mesh)])
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "add --sim" in result.stderr


def test_real_station_without_camera_driver_says_so(tmp_path: Path) -> None:
    result = runner.invoke(app, ["scan", "--tree", "4", "--sessions", str(tmp_path)])
    assert result.exit_code == exit_codes.DEVICE
    assert "pylibfreenect2" in result.stderr and "install" in result.stderr
    assert not any(tmp_path.iterdir())


def test_resume_of_a_directory_that_is_not_a_session(tmp_path: Path) -> None:
    result = runner.invoke(app, ["scan", "--resume", str(tmp_path), "--sim"])
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "manifest.json is missing" in result.stderr


def test_sessions_on_an_empty_root(tmp_path: Path) -> None:
    result = runner.invoke(app, ["sessions", "--sessions", str(tmp_path / "none")])
    assert result.exit_code == 0
    assert "no sessions yet" in result.stderr
