"""Every way a scan is told to stop, at every phase of a scan on the simulated station.

Each case asserts: the exit status (128 + the signal; a KILL is the kernel's), one error
line on stderr and no traceback, the board left stopped, the session's state as
`station sessions` lists it, every view captured before the signal kept and valid, the
way forward printed (resume, or process) and the session path as the last stdout line.
A scan killed during a move or on the way back is then resumed to a complete, processed
session.
The whole matrix runs by default (CI); the cases beyond a representative diagonal are
marked slow, so that `-m 'not slow'` is a quick partial run.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

from station.session_loader import load_session
from tests.faults.conftest import FAST, station, status_in_table, status_of
from tests.station_fork import _server

PHASES = ["connect", "camera", "move", "capture", "write", "return", "processing"]
SIGNALS = ["INT", "TERM", "HUP", "KILL"]
FAST_CASES = {("connect", "HUP"), ("move", "TERM"), ("write", "KILL"), ("return", "INT"),
              ("processing", "TERM")}
# Views stored before the phase's fault (the fault comes on view 180's way).
STORED_BEFORE = {"connect": 0, "camera": 0, "move": 1, "capture": 1, "write": 1,
                 "return": 2, "processing": 2}
# Each run is forked from a process with the station's modules imported (a process of its
# own: its signals, exit status and stdio are real); this case runs the installed `station`
# script in a fresh interpreter, end to end.
FRESH_INTERPRETER = ("return", "INT")
# A scan killed there is then resumed to a complete, processed session (one view missing,
# none missing); test_session_truth repairs a killed session in the quick run.
RESUMED_AFTER_KILL = {"move", "return"}


def _cases() -> list[object]:
    return [pytest.param(p, s, marks=() if (p, s) in FAST_CASES else pytest.mark.slow,
                         id=f"{p}-{s}") for p in PHASES for s in SIGNALS]


@pytest.mark.parametrize(("phase", "sig"), _cases())
def test_signal_at_phase(phase: str, sig: str, tmp_path: Path) -> None:
    root = tmp_path / "sessions"
    process = ["--process"] if phase == "processing" else ["--no-process"]
    run = station(["scan", "--tree", "4", "--sim", *process, "--sessions", str(root), *FAST],
                  tmp_path, fault=f"{phase}:{sig}", fresh=(phase, sig) == FRESH_INTERPRETER)
    [session] = [p.parent for p in root.glob("tree-0004/*/manifest.json")]
    m = load_session(session, verify_checksums=True).manifest  # nothing captured is lost
    stored = [lbl for lbl, v in m["views"].items() if v["accepted"]]
    assert len(stored) == STORED_BEFORE[phase]
    assert "Traceback" not in run.stderr
    status = status_of(session)
    if sig == "KILL":
        assert run.code == -signal.SIGKILL
        if phase == "processing":  # the capture had ended and been recorded
            assert status == "complete"
        else:
            assert status == "killed" and m["runs"][-1]["outcome"] is None
        if phase in RESUMED_AFTER_KILL:
            _resume_completes_and_processes(root, session, tmp_path)
        return
    signum = getattr(signal, f"SIG{sig}")
    assert run.code == 128 + signum, run.stderr
    assert len(run.error_lines) == 1, run.stderr
    line = run.error_lines[0]
    assert run.last_stdout_line == str(session)
    assert run.board is not None and run.board["state"] in ("Idle", "Alarm"), run.board
    if phase == "processing":
        assert status == "complete" and m["runs"][-1]["outcome"] == "complete"
        assert f"station process {session}" in line
        assert not (session / "results").exists()
        return
    run_record = m["runs"][-1]
    assert run_record["outcome"] == "interrupted"
    assert ("Ctrl-C" if sig == "INT" else f"SIG{sig}") in run_record["reason"]
    if STORED_BEFORE[phase] == 2:
        assert status == "complete" and f"station process {session}" in line
    else:
        assert status == "incomplete"
        assert f"station scan --resume {session} --sim" in line


def _resume_completes_and_processes(root: Path, session: Path, tmp_path: Path) -> None:
    """`station scan --resume` of a killed session: the missing views, then processing."""
    assert status_in_table(root, session, tmp_path) == "killed"
    run = station(["scan", "--resume", str(session), "--sim", *FAST], tmp_path)
    assert run.code in (0, 5), run.stderr  # 5: processed, the verdict asks for a check
    assert run.last_stdout_line == str(session)
    m = load_session(session).manifest
    assert m["status"] == "complete"
    assert m["runs"][0]["outcome"] == "killed"  # the dead run is recorded as what it was
    assert (session / "results" / "result.json").is_file()
    assert status_in_table(root, session, tmp_path) == "complete"


def test_the_runs_are_forked_from_the_preloaded_server(tmp_path: Path) -> None:
    # Were the server unable to start, every run above would silently take a fresh
    # interpreter: the cases would still pass, at about 1.5 s of CPU more a run (it
    # happened when typer was pinned to a release without a module the server preloaded).
    # The server this test process's matrix runs use (started here if first).
    server = _server({**os.environ, "COLUMNS": "100"})
    assert server is not None, "the station fork server did not start (see stderr)"
    assert server.columns == "100"  # the matrix's width: its runs are forked
    run = station(["sessions", "--sessions", str(tmp_path)], tmp_path)
    assert run.code == 0, run.stderr
    # The renders and the scene a run made go back to the server, and the runs after it
    # start with them (the matrix's scans of tree 4 build its scene and ray-cast its two
    # views once, not once a run).
    scan = station(["scan", "--tree", "4", "--sim", "--no-process", "--sessions",
                    str(tmp_path / "sessions"), *FAST], tmp_path)
    assert scan.code == 0, scan.stderr
    after = station(["sessions", "--sessions", str(tmp_path)], tmp_path)
    assert after.code == 0 and after.renders_inherited is not None
    assert after.renders_inherited >= 2
    assert after.scenes_inherited is not None and after.scenes_inherited >= 1
