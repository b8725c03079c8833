"""Platform faults at each step of a scan (the emulator's fault injection at the exact
phase): exit 4, one error line with the way forward, the views stored before the fault
kept and valid, the session listed as what it is, the board left stopped."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from station.cli import exit_codes
from station.cli.app import app
from station.session_index import summarise
from station.session_loader import load_session
from tests.faults.conftest import FAST

runner = CliRunner()
# A fault while the camera captures or the frames are written does not touch that view:
# the platform is idle then, so the fault shows at its next command (the return to 0).
STORED_BEFORE = {"connect": 0, "move": 1, "capture": 2, "write": 2, "return": 2}
FAST_CASES = {("move", "ALARM"), ("capture", "DISCONNECT"), ("connect", "ALARM")}


def _cases() -> list[object]:
    return [pytest.param(p, f, marks=() if (p, f) in FAST_CASES else pytest.mark.slow,
                         id=f"{p}-{f}")
            for p in STORED_BEFORE for f in ("ALARM", "DISCONNECT", "SILENCE")]


@pytest.mark.parametrize(("phase", "fault"), _cases())
def test_platform_fault_at_phase(phase: str, fault: str, tmp_path: Path,
                                 monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("JUJUBE_SIM_FAULT_AT", f"{phase}:{fault}")
    monkeypatch.setenv("JUJUBE_SIM_BOARD_LOG", str(tmp_path / "board.json"))
    result = runner.invoke(app, ["scan", "--tree", "6", "--sim", "--no-process",
                                 "--sessions", str(tmp_path / "s"), *FAST,
                                 "--set", "platform.motion_timeout_s=3",
                                 # a silent board is waited for: keep those waits short
                                 "--set", "platform.response_timeout_s=0.5",
                                 "--set", "platform.banner_timeout_s=0.5"])
    [session] = [p.parent for p in (tmp_path / "s").glob("tree-0006/*/manifest.json")]
    m = load_session(session, verify_checksums=True).manifest
    stored = [lbl for lbl, v in m["views"].items() if v["accepted"]]
    assert len(stored) == STORED_BEFORE[phase]
    assert "Traceback" not in result.output
    assert result.stdout.strip().splitlines()[-1] == str(session)
    errors = [ln for ln in result.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1, result.stderr
    assert m["runs"][-1]["outcome"] == "failed"
    if STORED_BEFORE[phase] == 2:
        # Every view is in: the session is complete, the platform fault is reported.
        assert result.exit_code == exit_codes.SCAN_INCOMPLETE
        assert f"station process {session}" in errors[0]
        assert summarise(session).status == "complete"
    elif (phase, fault) == ("connect", "DISCONNECT"):
        # A board unplugged while its port opens is a missing device (3); unplugged
        # during the handshake that follows, a failed scan (4): the race is the board's.
        assert result.exit_code in (exit_codes.DEVICE, exit_codes.SCAN_INCOMPLETE)
        assert f"station scan --resume {session} --sim" in errors[0]
        assert summarise(session).status == "incomplete"
    else:
        assert result.exit_code == exit_codes.SCAN_INCOMPLETE
        assert f"station scan --resume {session} --sim" in errors[0]
        assert summarise(session).status == "incomplete"
    board = json.loads((tmp_path / "board.json").read_text())
    assert not board["state"].startswith(("Run", "Jog")), board
