"""The CLI's own failures from issue 10, each reproduced: one line, the right exit status,
no traceback, and what the user needs to know (limits, the way forward)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest
from typer.testing import CliRunner

from station.cli import exit_codes
from station.cli.app import app
from station.session_index import summarise
from station.session_writer import SessionWriter

runner = CliRunner()


def _one_error(stderr: str) -> str:
    lines = [ln for ln in stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), stderr
    return lines[0]


def test_version() -> None:
    from station import __version__

    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0 and result.stdout.strip() == f"jujube-station {__version__}"


@pytest.mark.parametrize("jobs", ["0", "-1", "65"])
def test_jobs_out_of_range_is_one_line(jobs: str, tmp_path: Path) -> None:
    result = runner.invoke(app, ["process", str(tmp_path), "--jobs", jobs])
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "from 1 to 64" in _one_error(result.stderr)


def test_tree_id_limit_is_stated(tmp_path: Path) -> None:
    result = runner.invoke(app, ["scan", "--tree", "10000000", "--sim",
                                 "--sessions", str(tmp_path)])
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "from 1 to 999999" in _one_error(result.stderr)
    huge = runner.invoke(app, ["scan", "--tree", "9" * 5000, "--sim"])
    assert huge.exit_code == exit_codes.BAD_INPUT and "Traceback" not in huge.output


def test_scene_that_is_not_a_mesh_is_bad_input(tmp_path: Path) -> None:
    readme = tmp_path / "README.md"
    readme.write_text("# not a mesh\n")
    result = runner.invoke(app, ["scan", "--tree", "3", "--sim", "--scene", str(readme),
                                 "--sessions", str(tmp_path / "s")])
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "PLY or OBJ" in _one_error(result.stderr)
    fake = tmp_path / "scene.ply"
    fake.write_text("not a ply\n")
    result = runner.invoke(app, ["scan", "--tree", "3", "--sim", "--scene", str(fake),
                                 "--sessions", str(tmp_path / "s")])
    assert result.exit_code == exit_codes.BAD_INPUT, result.output
    assert not (tmp_path / "s").exists()


def test_impossible_simulator_settings_are_bad_input(tmp_path: Path) -> None:
    result = runner.invoke(app, ["scan", "--tree", "3", "--sim", "--set",
                                 "targets.ball_radius=3", "--sessions", str(tmp_path)])
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "simulated station" in _one_error(result.stderr)


def test_sessions_root_that_is_a_file(tmp_path: Path) -> None:
    file = tmp_path / "notes.txt"
    file.write_text("x")
    result = runner.invoke(app, ["sessions", "--sessions", str(file)])
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "is a file" in _one_error(result.stderr)


def test_cloud_that_is_a_directory(tmp_path: Path) -> None:
    result = runner.invoke(app, ["process", "--cloud", str(tmp_path), "--out",
                                 str(tmp_path / "out")])
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "is a directory" in _one_error(result.stderr)


def test_empty_xyz_is_one_line_without_a_numpy_warning(tmp_path: Path) -> None:
    cloud = tmp_path / "empty.xyz"
    cloud.write_text("# x y z\n\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        result = runner.invoke(app, ["process", "--cloud", str(cloud), "--out",
                                     str(tmp_path / "out")])
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "holds no" in _one_error(result.stderr)


def test_ply_header_claiming_a_billion_vertices_is_refused_at_once(tmp_path: Path) -> None:
    cloud = tmp_path / "liar.ply"
    cloud.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000000\n"
                      b"property float x\nproperty float y\nproperty float z\nend_header\n"
                      + bytes(120))
    t0 = time.perf_counter()
    result = runner.invoke(app, ["process", "--cloud", str(cloud), "--out",
                                 str(tmp_path / "out")])
    assert time.perf_counter() - t0 < 5.0
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "declares 1000000000 vertices" in _one_error(result.stderr)


def test_process_refuses_capture_keys(tmp_path: Path) -> None:
    result = runner.invoke(app, ["process", str(tmp_path), "--set", "scan.burst_frames=5"])
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "scan.* keys are the session's" in _one_error(result.stderr)


def test_toml_with_a_bom_is_read_and_non_utf8_is_one_line(tmp_path: Path) -> None:
    from station.config import load_config
    from station.errors import ConfigError

    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf[scan]\nburst_frames = 4\n")
    assert load_config(bom).scan.burst_frames == 4
    latin = tmp_path / "latin.toml"
    latin.write_bytes(b"[storage]\nsessions_root = \"caf\xe9\"\n")
    with pytest.raises(ConfigError, match="not UTF-8 text .* line 2"):
        load_config(latin)
    result = runner.invoke(app, ["sessions", "--config", str(latin)])
    assert result.exit_code == exit_codes.BAD_INPUT and "UTF-8" in _one_error(result.stderr)


def test_a_voxel_size_that_would_overflow_is_refused() -> None:
    from station.config import load_config
    from station.errors import ConfigError

    with pytest.raises(ConfigError, match="cleaning.voxel_size"):
        load_config(overrides=["cleaning.voxel_size=1e-300"])
    assert load_config(overrides=["cleaning.voxel_size=0"]).cleaning.voxel_size == 0.0


def test_calibration_scans_are_not_listed_as_trees(tmp_path: Path) -> None:
    root = tmp_path / "sessions"
    new = SessionWriter.create(root / "calibration", 1, {}, [0.0], simulated=True,
                               purpose="platform calibration")
    new.close()
    old = SessionWriter.create(root / "calibration", 2, {}, [0.0], simulated=True)
    old.close()  # written before "purpose" existed: known by its folder
    manifest = old.directory / "manifest.json"
    m = json.loads(manifest.read_text())
    m.pop("purpose")
    manifest.write_text(json.dumps(m))
    assert summarise(new.directory).purpose == "platform calibration"
    assert summarise(old.directory).purpose == "platform calibration"
    result = runner.invoke(app, ["sessions", "--sessions", str(root)])
    assert "platform calibration (sim)" in result.stdout and "1 (sim)" not in result.stdout


def test_paths_in_tables_are_never_wrapped_when_piped(tmp_path: Path) -> None:
    root = tmp_path / ("a-rather-long-folder-name-" * 4) / "sessions"
    writer = SessionWriter.create(root, 12, {}, [0.0, 180.0], simulated=True)
    writer.close()
    result = runner.invoke(app, ["sessions", "--sessions", str(root)],
                           env={"COLUMNS": "80"})
    assert result.exit_code == 0
    assert any(str(writer.directory) in line for line in result.stdout.splitlines())


def _run_main(args: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "station.cli.app", *args],
                          capture_output=True, text=True, timeout=60)


def test_a_signal_during_a_lazy_import_is_an_interruption(tmp_path: Path) -> None:
    # Open3D's import, cut short by Ctrl-C, reports an ImportError; a signal received
    # makes it what it was. The hook interrupts the import of station.processing.
    code = (
        "import os, signal, sys\n"
        "class Finder:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'station.processing':\n"
        "            os.kill(os.getpid(), signal.SIGTERM)\n"
        "            raise ImportError('cut short')\n"
        "sys.meta_path.insert(0, Finder())\n"
        "from station.cli.app import main\n"
        f"main(['process', '--cloud', {str(tmp_path / 'c.xyz')!r}, '--out', "
        f"{str(tmp_path / 'o')!r}])\n"
    )
    (tmp_path / "c.xyz").write_text("0 0 1\n0 0 2\n0 0 3\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60, env={**os.environ, "PYTHONPATH": os.getcwd()},
                          cwd=Path(__file__).resolve().parents[2])
    assert proc.returncode == 128 + signal.SIGTERM, proc.stderr
    assert "Traceback" not in proc.stderr
    assert _one_error(proc.stderr) == "error: interrupted (SIGTERM)"


# `python -m station.cli.app`, once the interpreter itself has started: a SIGINT while
# CPython is still initialising (importing `site`) is CPython's own traceback, before
# any station code exists; on a loaded machine 0.05 s after the spawn lands there.
_STARTED = ("import runpy, sys; print('started', flush=True); "
            "sys.argv = ['station', 'doctor', '--sim']; "
            "runpy.run_module('station.cli.app', run_name='__main__', alter_sys=True)")


@pytest.mark.slow
@pytest.mark.parametrize("delay_s", [0.05, 0.15, 0.3])
def test_ctrl_c_in_the_first_moments_is_one_line(delay_s: float) -> None:
    proc = subprocess.Popen([sys.executable, "-c", _STARTED],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=Path(__file__).resolve().parents[2])
    assert proc.stdout is not None and proc.stdout.readline() == "started\n"
    time.sleep(delay_s)
    proc.send_signal(signal.SIGINT)
    _out, err = proc.communicate(timeout=60)
    assert "Traceback" not in err
    # Interrupted: exit 130 and one line; 0 if `doctor --sim` was already done.
    assert proc.returncode in (130, 0), err
    if proc.returncode == 130:
        assert _one_error(err) == "error: interrupted (Ctrl-C)", err


def test_a_second_signal_during_clean_up_is_held() -> None:
    from station.interrupts import StopSignal, stop_signals_deferred

    done = []
    with pytest.raises(StopSignal) as info, stop_signals_deferred():
        os.kill(os.getpid(), signal.SIGTERM)
        os.kill(os.getpid(), signal.SIGINT)
        done.append("clean-up finished")
    assert done == ["clean-up finished"] and info.value.signum == signal.SIGTERM
