"""Many sessions in parallel processes, a progress bar and a summary table.

One failing session does not stop the others; the table says why it failed.
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from station.cli import exit_codes
from station.cli.common import err_console


def _one(session: Path, config: Path | None, overrides: list[str]) -> dict[str, Any]:
    """Runs in a worker: never raises for an expected failure, returns what happened."""
    from calibration.errors import CalibrationError
    from drivers.errors import DeviceError
    from station.errors import StationError
    from station.processing import process_session

    try:
        outcome = process_session(session, None, config, overrides)
    except (StationError, CalibrationError, DeviceError) as exc:
        # No tree in the session (processing.NoTreeError) is a FAIL, not an error.
        level = "fail" if getattr(exc, "exit_code", None) == exit_codes.QUALITY else "error"
        return {"session": str(session), "level": level, "verdict": str(exc), "out": ""}
    return {"session": str(session), "level": outcome.verdict_level,
            "verdict": outcome.verdict, "out": str(outcome.out_dir)}


def run_batch(sessions: list[Path], config: Path | None, overrides: list[str],
              jobs: int) -> int:
    results: list[dict[str, Any]] = []
    columns = (TextColumn("processing"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    # spawn: a clean interpreter per worker (Open3D and forked threads do not mix well).
    ctx = multiprocessing.get_context("spawn")
    with Progress(*columns, console=err_console) as bar, ProcessPoolExecutor(
        max_workers=jobs, mp_context=ctx
    ) as pool:
        task = bar.add_task("sessions", total=len(sessions))
        futures = {pool.submit(_one, s, config, overrides): s for s in sessions}
        for future in as_completed(futures):
            try:
                results.append(future.result())
            except Exception as exc:  # a crashed worker: report it, keep going
                results.append({"session": str(futures[future]), "level": "error",
                                "verdict": f"worker failed: {exc!r}", "out": ""})
            bar.advance(task)
    results.sort(key=lambda r: r["session"])
    table = Table(title=f"{len(results)} sessions", title_justify="left")
    for column in ("session", "verdict", "details"):
        table.add_column(column, overflow="fold")
    style = {"ok": "green", "check": "yellow", "fail": "red", "error": "red"}
    for r in results:
        table.add_row(r["session"], f"[{style[r['level']]}]{r['level'].upper()}[/]",
                      r["verdict"])
    err_console.print(table)
    for r in results:
        if r["out"]:
            print(r["out"])
    if any(r["level"] == "error" for r in results):
        return exit_codes.BAD_INPUT
    if any(r["level"] == "fail" for r in results):
        return exit_codes.QUALITY
    return exit_codes.OK
