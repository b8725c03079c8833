"""Helpers of the fault matrix: run the real `station` command on the simulated station,
with a fault delivered at an exact phase (JUJUBE_SIM_FAULT_AT), and read what it left.
Each run is a process of its own, forked from one that has the station's modules
imported (tests/station_fork.py); `fresh=True` starts a new interpreter instead."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from tests.sim_speed import quick_scan_options
from tests.station_fork import run_fresh, run_station

FAST = [*quick_scan_options(2), "--set", "platform.response_timeout_s=0.5"]


@dataclass
class Run:
    code: int
    stdout: str
    stderr: str
    board: dict | None  # the emulator's state when the station let go of it
    renders_inherited: int | None = None  # simulated renders a forked run started with
    scenes_inherited: int | None = None  # simulated scenes a forked run started with

    @property
    def error_lines(self) -> list[str]:
        return [ln for ln in self.stderr.splitlines() if ln.startswith("error:")]

    @property
    def last_stdout_line(self) -> str:
        lines = self.stdout.strip().splitlines()
        return lines[-1] if lines else ""


def station(args: list[str], tmp: Path, fault: str | None = None, timeout: float = 90,
            fresh: bool = False) -> Run:
    board = tmp / "board.json"
    board.unlink(missing_ok=True)
    env = {**os.environ, "COLUMNS": "100", "JUJUBE_SIM_BOARD_LOG": str(board)}
    env.pop("JUJUBE_SIM_FAULT_AT", None)
    if fault:
        env["JUJUBE_SIM_FAULT_AT"] = fault
    proc = (run_fresh if fresh else run_station)(args, env, tmp, timeout)
    state = json.loads(board.read_text()) if board.is_file() else None
    return Run(proc.returncode, proc.stdout, proc.stderr, state, proc.renders_inherited,
               proc.scenes_inherited)


def status_of(session: Path) -> str:
    """The status `station sessions` lists for `session` (the same summary, in-process)."""
    from station.session_index import summarise

    return summarise(session).status


def sessions_table(root: Path, tmp: Path) -> dict[str, str]:
    """`station sessions` as {session path: its row}; piped, each row is one line."""
    run = station(["sessions", "--sessions", str(root)], tmp)
    assert run.code == 0, run.stderr
    rows = {}
    for line in run.stdout.splitlines():
        cells = [c.strip() for c in line.strip("│ ").split("│")]
        if len(cells) == 6 and cells[5].startswith(str(root)):
            rows[cells[5]] = line
    return rows


def status_in_table(root: Path, session: Path, tmp: Path) -> str:
    row = sessions_table(root, tmp)[str(session)]
    return [c.strip() for c in row.strip("│ ").split("│")][2]


def scanned_session(root: Path, tree: int) -> Path:
    """A complete simulated session of `tree` under `root`, scanned in-process (fast)."""
    from typer.testing import CliRunner

    from station.cli.app import app

    result = CliRunner().invoke(app, ["scan", "--tree", str(tree), "--sim", "--no-process",
                                      "--sessions", str(root), *FAST])
    assert result.exit_code == 0, result.stderr
    [session] = [p.parent for p in root.glob(f"tree-{tree:04d}/*/manifest.json")]
    return session
