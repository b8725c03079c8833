"""Many sessions on Dask: a LocalCluster of --jobs worker processes, or a running
cluster at --scheduler; a progress bar from the futures and a summary table.

One task per session and variant (station/batch_runs.py). One failing session does not
stop the others; the table says why it failed. --jobs 1 without --scheduler runs the same
task function in this process (no cluster to start).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from fileio.atomic_io import write_bytes_atomic
from station.batch_runs import TaskSpec, Variant, one_thread_per_worker, run_task
from station.cli import exit_codes
from station.cli.common import err_console


@contextmanager
def _client(scheduler: str | None, jobs: int, connect_timeout_s: float) -> Iterator[Any]:
    """A distributed.Client on the given scheduler or on a LocalCluster of `jobs` worker
    processes (station/local_cluster.py: one thread each, BLAS pinned to one thread)."""
    import dask
    from distributed import Client

    from station.errors import StationError

    # The client's own log lines (reconnects, warnings) would break the progress bar.
    dask.config.set({"logging.distributed": "error"})
    if scheduler:
        try:
            client = Client(scheduler, timeout=connect_timeout_s)
        except (OSError, TimeoutError) as exc:
            raise StationError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        try:
            yield client
        finally:
            client.close()
        return
    from station.local_cluster import local_client

    with local_client(jobs) as client:
        yield client


def _run(specs: list[TaskSpec], scheduler: str | None, jobs: int,
         connect_timeout_s: float) -> list[dict[str, Any]]:
    results: list[dict[str, Any]] = []
    columns = (TextColumn("processing"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    if scheduler is None and jobs == 1:
        with Progress(*columns, console=err_console) as bar:
            task = bar.add_task("sessions", total=len(specs))
            for spec in specs:
                results.append(_guarded(spec))
                bar.advance(task)
        return results
    from distributed import as_completed

    with _client(scheduler, jobs, connect_timeout_s) as client:
        if scheduler:
            link = client.dashboard_link if _has_dashboard(client) else "none (no bokeh)"
            err_console.print(f"Dask scheduler {scheduler}; dashboard: {link}")
        # pure=False: a rerun with --force must run again, not reuse a cached future.
        futures = {client.submit(run_task, spec, pure=False, key=f"station-{i}"): spec
                   for i, spec in enumerate(specs)}
        with Progress(*columns, console=err_console) as bar:
            task = bar.add_task("sessions", total=len(specs))
            for future in as_completed(futures):
                spec = futures[future]
                try:
                    results.append(future.result())
                except Exception as exc:  # a crashed task or worker: report it, keep going
                    results.append(_error_row(spec, f"worker failed: {exc!r}"))
                bar.advance(task)
    return results


def _has_dashboard(client: Any) -> bool:
    try:
        return bool(client.scheduler_info().get("services", {}).get("dashboard"))
    except Exception:  # an older scheduler without the info: say nothing
        return False


def _guarded(spec: TaskSpec) -> dict[str, Any]:
    try:
        return run_task(spec)
    except Exception as exc:  # same contract as a worker: one session never stops the rest
        return _error_row(spec, f"failed: {exc!r}")


def _error_row(spec: TaskSpec, why: str) -> dict[str, Any]:
    return {"session": spec.session, "variant": spec.variant.name,
            "values": spec.variant.values, "level": "error", "verdict": why, "out": "",
            "primaries": None, "pruning_points": None, "skipped": False, "seconds": 0.0}


def run_batch(sessions: list[Path], config: Path | None, overrides: list[str], jobs: int,
              scheduler: str | None = None, force: bool = False,
              variants: list[Variant] | None = None, sweep_table: Path | None = None,
              *, connect_timeout_s: float) -> int:
    variants = variants or [Variant()]
    if scheduler is None and jobs > 1:
        overrides = list(one_thread_per_worker(overrides))
    specs = [TaskSpec(str(s), v, str(config) if config else None, tuple(overrides), force)
             for s in sessions for v in variants]
    results = _run(specs, scheduler, jobs, connect_timeout_s)
    results.sort(key=lambda r: (r["session"], r["variant"]))
    _print_table(results, len(variants) > 1)
    if len(variants) > 1 and sweep_table is not None:
        _write_sweep_csv(sweep_table, results, variants)
        err_console.print(f"sweep table: {sweep_table}")
    for r in results:
        if r["out"]:
            print(r["out"])
    if any(r["level"] == "error" for r in results):
        return exit_codes.BAD_INPUT
    if any(r["level"] == "fail" for r in results):
        return exit_codes.QUALITY
    return exit_codes.OK


def _print_table(results: list[dict[str, Any]], sweep: bool) -> None:
    skipped = sum(1 for r in results if r.get("skipped"))
    title = f"{len(results)} runs" + (f" ({skipped} current, not rerun)" if skipped else "")
    table = Table(title=title, title_justify="left")
    columns = ["session", *(["variant"] if sweep else []), "verdict", "details"]
    for column in columns:
        table.add_column(column, overflow="fold")
    style = {"ok": "green", "check": "yellow", "fail": "red", "error": "red"}
    for r in results:
        level = f"[{style[r['level']]}]{r['level'].upper()}[/]"
        variant = [r["variant"]] if sweep else []
        table.add_row(r["session"], *variant, level, r["verdict"])
    err_console.print(table)


SWEEP_COLUMNS = ("session", "variant", "verdict", "primaries", "pruning_points", "seconds",
                 "skipped", "details")


def _write_sweep_csv(path: Path, results: list[dict[str, Any]],
                     variants: list[Variant]) -> None:
    """One row per session and variant, the swept values as their own columns."""
    keys = list(variants[0].values)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow([*keys, *SWEEP_COLUMNS])
    for r in results:
        writer.writerow([*(r["values"].get(k, "") for k in keys), r["session"], r["variant"],
                         r["level"], r["primaries"], r["pruning_points"],
                         f"{r['seconds']:.2f}", int(bool(r.get("skipped"))), r["verdict"]])
    write_bytes_atomic(path, buf.getvalue().encode())
