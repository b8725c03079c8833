"""Sessions that tell the truth: killed scans are listed as killed, a resumed session
with every view is repaired and processed, leftovers of dead runs are removed by the next
run that owns the directory, a fault on the way back to 0 deg says to process."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from station.cli import exit_codes
from station.cli.app import app
from station.session_index import summarise
from station.session_loader import load_session
from station.session_writer import SessionWriter
from tests.faults.conftest import FAST

runner = CliRunner()


@pytest.fixture(scope="module")
def complete_session(quick_session_6: Path) -> Path:
    return quick_session_6  # scanned once per test run (tests/conftest.py); copied here


def _copy(session: Path, tmp: Path) -> Path:
    out = tmp / "tree-0006" / session.name
    shutil.copytree(session, out)
    return out


def _as_if_killed(session: Path) -> None:
    """What a SIGKILL after the last view leaves: status in_progress, the run unended."""
    path = session / "manifest.json"
    m = json.loads(path.read_text())
    m["status"] = "in_progress"
    m["runs"][-1].update(outcome=None, reason="")
    m["runs"][-1].pop("ended_utc", None)
    path.write_text(json.dumps(m))


def test_in_progress_without_a_live_writer_is_killed(complete_session: Path,
                                                     tmp_path: Path) -> None:
    session = _copy(complete_session, tmp_path)
    _as_if_killed(session)
    assert summarise(session).status == "killed"
    writer = SessionWriter.resume(session)  # a live writer holds the lock
    try:
        assert summarise(session).status == "scanning"
    finally:
        writer.close()
    assert summarise(session).status == "killed"


def test_resume_of_a_killed_session_with_every_view_repairs_and_processes(
        complete_session: Path, tmp_path: Path) -> None:
    session = _copy(complete_session, tmp_path)
    _as_if_killed(session)
    result = runner.invoke(app, ["scan", "--resume", str(session), "--sim", *FAST])
    assert result.exit_code in (exit_codes.OK, exit_codes.QUALITY), result.stderr
    assert "already has every view; its status is repaired" in result.stderr
    assert result.stdout.strip().splitlines()[-1] == str(session)
    m = load_session(session).manifest
    assert m["status"] == "complete" and m["runs"][-1]["outcome"] == "killed"
    result_json = json.loads((session / "results" / "result.json").read_text())
    # The capture's own settings are recorded, not the resume's --set.
    assert result_json["config"]["scan"]["burst_frames"] == 2


def test_a_fault_on_the_way_back_to_zero_says_to_process(monkeypatch: pytest.MonkeyPatch,
                                                         tmp_path: Path) -> None:
    monkeypatch.setenv("JUJUBE_SIM_FAULT_AT", "return:DISCONNECT")
    result = runner.invoke(app, ["scan", "--tree", "6", "--sim", "--sessions", str(tmp_path),
                                 *FAST])
    assert result.exit_code == exit_codes.SCAN_INCOMPLETE, result.stderr
    [session] = [p.parent for p in tmp_path.glob("tree-0006/*/manifest.json")]
    errors = [ln for ln in result.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and f"station process {session}" in errors[0], result.stderr
    assert result.stdout.strip().splitlines()[-1] == str(session)
    assert summarise(session).status == "complete"


def test_leftovers_of_a_dead_run_are_removed_by_the_next_owner(complete_session: Path,
                                                               tmp_path: Path) -> None:
    session = _copy(complete_session, tmp_path)
    dead_pid = 2**22 + 12345  # above pid_max on Linux: certainly not running
    stale_tmp = session / "views" / "180" / f".a9_f00_depth.png.tmp-{dead_pid}-0badc0de"
    stale_tmp.write_bytes(b"x" * 1000)
    old_style_tmp = session / ".manifest.json.tmp-0badc0de"
    old_style_tmp.write_text("{")
    orphan = session / "views" / "180" / "a9_f00_depth.png"  # no manifest names it
    orphan.write_bytes(b"y" * 1000)
    stale_results = session / f".results.tmp-{dead_pid}-0badc0de"
    stale_results.mkdir()
    (stale_results / "merged.ply").write_bytes(b"z")
    writer = SessionWriter.resume(session)
    writer.close()
    assert not stale_tmp.exists() and not old_style_tmp.exists() and not orphan.exists()
    load_session(session, verify_checksums=True)  # every named frame is still there
    # The results temporaries go with the next processing run of that results directory.
    from station.processing import _staging_dir

    staging = _staging_dir(session / "results")
    assert not stale_results.exists() and staging.is_dir()
    shutil.rmtree(staging)


def test_a_live_writers_temporaries_are_kept(tmp_path: Path) -> None:
    import os

    from fileio.atomic_io import remove_stale_temporaries

    live = tmp_path / f".x.tmp-{os.getpid()}-00000000"
    live.write_text("being written")
    assert remove_stale_temporaries(tmp_path) == [] and live.exists()
