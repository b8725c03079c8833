"""A full disk at each kind of write: one error line, no traceback, nothing half-written
left behind, the session (once it exists) true to what it holds and its path the last
line of stdout, and the way forward printed."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from click.testing import Result
from typer.testing import CliRunner

from station.cli import exit_codes
from station.cli.app import app
from station.session_index import summarise
from station.session_loader import load_session
from tests.faults.conftest import FAST
from tests.faults.small_disk import install_small_disk, used_bytes

runner = CliRunner()
VIEW_BYTES = 1_300_000  # a view of two-frame bursts (about 1.1 MB) and its manifest


def _scan(root: Path, *extra: str) -> Result:
    return runner.invoke(app, ["scan", "--tree", "3", "--sim", "--no-process",
                               "--sessions", str(root), *FAST, *extra])


def _complete_copy(session: Path, root: Path) -> Path:
    """A copy under `root` of a complete session scanned once per test run (the same
    quick options as `_scan`): what the processing cases start from."""
    copy = root / "tree-0006" / session.name
    shutil.copytree(session, copy)
    assert summarise(copy).status == "complete"
    return copy


def _assert_no_leftovers(session: Path) -> None:
    m = load_session(session).manifest
    named = {e["file"] for v in m["views"].values() for f in v["frames"]
             for e in (f["color"], f["depth"], f["ir"])}
    on_disk = {p.relative_to(session).as_posix() for p in (session / "views").rglob("*")
               if p.is_file()} if (session / "views").is_dir() else set()
    assert on_disk == named, "frame files no manifest names"
    assert not [p for p in session.rglob(".*tmp-*")], "temporary files left"


@pytest.fixture(scope="module")
def one_view_size(tmp_path_factory: pytest.TempPathFactory) -> int:
    """Bytes of a session holding view 000 only (the disk fills during view 180)."""
    root = tmp_path_factory.mktemp("measure")
    result = _scan(root, "--set", "scan.view_angles_deg=[0.0]")
    assert result.exit_code == 0, result.stderr
    return used_bytes(root)


def test_disk_full_while_storing_the_second_view(monkeypatch: pytest.MonkeyPatch,
                                                 tmp_path: Path, one_view_size: int) -> None:
    root = tmp_path / "sessions"
    root.mkdir()
    install_small_disk(monkeypatch, root, one_view_size + VIEW_BYTES // 2)
    result = _scan(root)
    assert result.exit_code == exit_codes.SCAN_INCOMPLETE, result.stderr
    [session] = [p.parent for p in root.glob("tree-0003/*/manifest.json")]
    errors = [ln for ln in result.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and "disk is full" in errors[0]
    assert f"station scan --resume {session} --sim" in errors[0]
    assert "Traceback" not in result.output
    assert result.stdout.strip().splitlines()[-1] == str(session)
    m = load_session(session, verify_checksums=True).manifest
    assert m["views"]["000"]["accepted"] and "180" not in m["views"]
    assert m["runs"][-1]["outcome"] == "failed" and "disk is full" in m["runs"][-1]["reason"]
    assert summarise(session).status == "incomplete"
    _assert_no_leftovers(session)
    # Room again: resume captures what is missing.
    monkeypatch.undo()
    resumed = runner.invoke(app, ["scan", "--resume", str(session), "--sim", "--no-process",
                                  *FAST])
    assert resumed.exit_code == 0, resumed.stderr
    assert summarise(session).status == "complete"


def test_disk_full_before_the_first_manifest_leaves_no_session(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    root = tmp_path / "sessions"
    root.mkdir()
    install_small_disk(monkeypatch, root, 100)
    result = _scan(root)
    assert result.exit_code == exit_codes.BAD_INPUT, result.stderr
    assert result.stderr.strip().startswith("error:") and "disk is full" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not list(root.iterdir()), "an empty session directory was left behind"
    assert result.stdout.strip() == ""


def test_disk_full_as_a_view_is_recorded_removes_its_frames(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    # The disk fills exactly as view 180's manifest record is written: its frames are
    # removed, and the run's end is still recorded (never an outcome of null).
    root = tmp_path / "sessions"
    root.mkdir()
    from station import session_writer

    calls = {"n": 0}
    real_save = session_writer.write_json_atomic

    def save(path: Path, obj: object) -> None:
        if path.name == "manifest.json" and "180" in obj["views"]:  # type: ignore[index]
            calls["n"] += 1
            raise session_writer.StorageError(f"cannot write {path}: the disk is full")
        real_save(path, obj)

    monkeypatch.setattr(session_writer, "write_json_atomic", save)
    result = _scan(root)
    assert result.exit_code == exit_codes.SCAN_INCOMPLETE, result.stderr
    [session] = [p.parent for p in root.glob("tree-0003/*/manifest.json")]
    m = load_session(session).manifest
    assert m["runs"][-1]["outcome"] == "failed"
    assert "180" not in m["views"] and calls["n"] >= 1
    _assert_no_leftovers(session)


def test_the_reserve_makes_room_for_the_manifest(monkeypatch: pytest.MonkeyPatch,
                                                 tmp_path: Path) -> None:
    from station.session_writer import RESERVE_NAME, SessionWriter

    writer = SessionWriter.create(tmp_path, 9, {}, [0.0, 180.0], simulated=True)
    try:
        writer.begin_run(resumed=False)
        install_small_disk(monkeypatch, tmp_path, used_bytes(tmp_path))  # not a byte free
        writer.end_run("failed", "the disk filled up")
    finally:
        writer.close()
    m = load_session(writer.directory).manifest
    assert m["runs"][-1]["outcome"] == "failed"
    assert not (writer.directory / RESERVE_NAME).exists()


@pytest.mark.slow  # it runs the whole pipeline before the disk fills
def test_disk_full_while_writing_results(monkeypatch: pytest.MonkeyPatch,
                                         tmp_path: Path, quick_session_6: Path) -> None:
    root = tmp_path / "sessions"
    session = _complete_copy(quick_session_6, root)
    install_small_disk(monkeypatch, root, used_bytes(root) + 200_000)
    processed = runner.invoke(app, ["process", str(session)])
    assert processed.exit_code == exit_codes.BAD_INPUT, processed.stderr
    errors = [ln for ln in processed.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and "disk is full" in errors[0], processed.stderr
    assert "Traceback" not in processed.output
    assert not (session / "results").exists()
    assert not [p for p in session.glob(".results*")], "half-written results left"
    assert summarise(session).status == "complete"


def test_too_little_free_space_is_refused_before_the_scan(monkeypatch: pytest.MonkeyPatch,
                                                          tmp_path: Path) -> None:
    usage = shutil.disk_usage(tmp_path)
    monkeypatch.setattr(shutil, "disk_usage",
                        lambda _p: usage._replace(free=10 * 1024 * 1024))
    result = _scan(tmp_path / "sessions")
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "needs about 30 MB" in result.stderr and "10.0 MB are free" in result.stderr
    assert not (tmp_path / "sessions").exists()


def test_too_little_free_space_is_refused_before_processing(monkeypatch: pytest.MonkeyPatch,
                                                            tmp_path: Path,
                                                            quick_session_6: Path) -> None:
    session = _complete_copy(quick_session_6, tmp_path / "sessions")
    usage = shutil.disk_usage(tmp_path)
    monkeypatch.setattr(shutil, "disk_usage", lambda _p: usage._replace(free=1024 * 1024))
    result = runner.invoke(app, ["process", str(session)])
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "needs about 40 MB" in result.stderr
