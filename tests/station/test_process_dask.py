"""Batch reprocessing on Dask: a two-worker LocalCluster and a scheduler address give the
same results as --jobs 1; one failing session does not stop the others; current results
are skipped unless --force; parameter sweeps write their own results directories."""

from __future__ import annotations

import csv
import json
import shutil
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from click.testing import Result
from typer.testing import CliRunner

from station import local_cluster
from station.cli import exit_codes
from station.cli.app import app

runner = CliRunner()


def _process(*args: str) -> Result:
    """`station process ARGS` with a console wide enough that the summary table never
    folds a cell (a session path's length would decide where a file name breaks)."""
    return runner.invoke(app, ["process", *args], env={"COLUMNS": "400"})
DASK = [sys.executable, "-m", "dask"]  # the `dask` command, also where its script is absent


def _copy(session: Path, root: Path, tree: int) -> Path:
    dest = root / f"tree-{tree:04d}" / session.name
    shutil.copytree(session, dest, ignore=shutil.ignore_patterns("results*"))
    return dest


@pytest.fixture(scope="module")
def root(sim_session_12: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two good sessions and one with a broken depth frame."""
    base = tmp_path_factory.mktemp("dask") / "root"
    _copy(sim_session_12, base, 12)
    _copy(sim_session_12, base, 14)
    bad = _copy(sim_session_12, base, 13)
    next((bad / "views" / "180").glob("a1_f00_depth.png")).write_bytes(b"broken")
    return base


def _results(root: Path, name: str = "results") -> dict[str, str]:
    return {p.parents[2].name: p.read_text()
            for p in sorted(root.glob(f"tree-*/*/{name}/pruning_points.json"))}


def _fresh(root: Path, dest: Path) -> Path:
    shutil.copytree(root, dest, ignore=shutil.ignore_patterns("results*"))
    return dest


@pytest.fixture(scope="module")
def serial(root: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """Pruning points of the good sessions from --jobs 1 (in-process). Trees 12 and 14
    are copies of one session and pruning_points.json names no session, so --jobs 1
    processes one of them (beside the broken one: still a batch) and its result stands for
    both (one processing less, about 0.7 s of CPU)."""
    copy = tmp_path_factory.mktemp("serial") / "root"
    shutil.copytree(root, copy, ignore=shutil.ignore_patterns("results*", "tree-0014"))
    result = _process(str(copy), "--jobs", "1")
    assert result.exit_code == exit_codes.BAD_INPUT, result.stderr
    found = _results(copy)
    assert set(found) == {"tree-0012"}
    return {"tree-0012": found["tree-0012"], "tree-0014": found["tree-0012"]}


@pytest.mark.slow
def test_local_cluster_of_two_workers_matches_jobs_1(root: Path, serial: dict[str, str],
                                                     tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    # The workers of the cluster the command starts are looked at as it starts them (one
    # cluster for both claims: a second LocalCluster costs 2-3 s of CPU).
    workers: list[dict[str, Any]] = []
    tasks: list[dict[str, Any]] = []
    started = local_cluster.local_client

    @contextmanager
    def observed(jobs: int) -> Iterator[Any]:
        with started(jobs) as client:
            workers.extend(client.run(_worker_threads).values())
            tasks.append(client.submit(_worker_threads, pure=False).result())
            yield client

    monkeypatch.setattr(local_cluster, "local_client", observed)
    copy = _fresh(root, tmp_path / "root")
    result = _process(str(copy), "--jobs", "2")
    assert result.exit_code == exit_codes.BAD_INPUT  # the broken session
    assert "a1_f00_depth.png" in result.stderr  # the summary says why
    assert _results(copy) == serial  # the good ones still processed, identically
    assert not list((copy / "tree-0013").glob("*/results"))
    # One thread per worker: two workers already use the two cores, so neither starts a
    # multithreaded BLAS/OpenMP pool (station/local_cluster.py); tasks run on a worker
    # thread, not the main one.
    for saved in copy.glob("tree-*/*/results/result.json"):
        assert json.loads(saved.read_text())["config"]["processing"]["threads"] == 1
    assert len(workers) == 2
    assert all(w["OMP_NUM_THREADS"] == "1" and w["OPENBLAS_NUM_THREADS"] == "1" for w in workers)
    # ... and without Dask's MALLOC_TRIM_THRESHOLD_, which costs a worker about 40 % more
    # CPU a session (station/local_cluster.py).
    assert all(w["MALLOC_TRIM_THRESHOLD_"] is None for w in workers)
    assert tasks and tasks[0]["task_thread"]

    # A rerun with the same configuration skips both good sessions (processing.threads,
    # which does not change a result, is not part of what makes a result current)...
    stamps = {p: p.stat().st_mtime_ns for p in copy.glob("tree-*/*/results/result.json")}
    again = _process(str(copy), "--jobs", "1")
    assert "2 current, not rerun" in again.stderr
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    # ...another configuration or --force processes them again: each claim on one good
    # session (beside a copy of the broken one, so that both stay batch runs), which
    # halves the processing; --force on one whose results are current for the
    # configuration, so that nothing but --force can make it rerun.
    other = tmp_path / "other"
    other.mkdir()
    shutil.move(copy / "tree-0014", other / "tree-0014")
    shutil.copytree(copy / "tree-0013", other / "tree-0013")
    [(result12, stamp12)] = [(p, t) for p, t in stamps.items() if "tree-0012" in str(p)]
    [(result14, stamp14)] = [(other / p.relative_to(copy), t) for p, t in stamps.items()
                             if "tree-0014" in str(p)]
    assert result14.stat().st_mtime_ns == stamp14  # moved, not rewritten
    changed = _process(str(copy), "--set", "processing.seed=1")
    assert "current, not rerun" not in changed.stderr
    assert result12.stat().st_mtime_ns != stamp12
    assert "1 current, not rerun" in _process(str(other)).stderr  # moved, still current
    forced = _process(str(other), "--force")
    assert "current, not rerun" not in forced.stderr
    assert result14.stat().st_mtime_ns != stamp14


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.slow
def test_scheduler_address_matches_jobs_1(root: Path, serial: dict[str, str],
                                          tmp_path: Path) -> None:
    copy = _fresh(root, tmp_path / "root")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    logs = (tmp_path / "scheduler.log").open("w")
    procs = [subprocess.Popen([*DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], stdout=logs, stderr=logs, cwd=tmp_path)]
    try:
        procs.append(subprocess.Popen(
            [*DASK, "worker", address, "--nworkers", "1", "--nthreads", "1",
             "--no-dashboard", "--host", "127.0.0.1"],
            stdout=logs, stderr=logs, cwd=tmp_path))
        # The scheduler is still starting (a loaded machine took over 10 s): the client
        # connects as soon as it listens, within this bound.
        result = _process(str(copy), "--scheduler", address, "--scheduler-timeout", "90")
        assert result.exit_code == exit_codes.BAD_INPUT, result.stderr
        assert f"Dask scheduler {address}" in result.stderr
        assert _results(copy) == serial
    finally:
        # The worker first, while its scheduler is still there: stopped together, the
        # worker process hung for its nanny's 8 s before being killed (idle wall time).
        for proc in reversed(procs):
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        logs.close()


@pytest.mark.slow
def test_unreachable_scheduler_is_one_line(root: Path, tmp_path: Path) -> None:
    t = time.perf_counter()
    result = _process(str(root), "--scheduler", f"tcp://127.0.0.1:{_free_port()}",
                      "--scheduler-timeout", "1")
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "cannot reach the Dask scheduler" in result.stderr
    assert "Traceback" not in result.stderr
    assert time.perf_counter() - t < 20  # the wait is bounded by --scheduler-timeout


def test_a_scheduler_timeout_must_be_positive(root: Path) -> None:
    result = _process(str(root), "--scheduler", "tcp://127.0.0.1:1", "--scheduler-timeout", "0")
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "--scheduler-timeout 0: give a number of seconds > 0" in result.stderr


@pytest.mark.slow
def test_sweep_writes_each_variant_and_a_table(root: Path, tmp_path: Path) -> None:
    copy = tmp_path / "root"
    copy.mkdir()
    session = next((root / "tree-0012").iterdir())
    shutil.copytree(session, copy / "tree-0012" / session.name,
                    ignore=shutil.ignore_patterns("results*"))
    result = _process(str(copy), "--sweep", "skeleton.search_radius=0.082,0.1")
    assert result.exit_code == exit_codes.OK, result.stderr
    out = copy / "tree-0012" / session.name
    for value in ("0.082", "0.1"):
        saved = json.loads((out / f"results-skeleton.search_radius={value}" /
                            "result.json").read_text())
        assert saved["config"]["skeleton"]["search_radius"] == pytest.approx(float(value))
    assert not (out / "results").exists()  # the default results are not touched
    rows = list(csv.DictReader((copy / "sweep-skeleton.search_radius.csv").open()))
    assert [r["skeleton.search_radius"] for r in rows] == ["0.082", "0.1"]
    assert all(r["verdict"] in ("ok", "check") and int(r["primaries"]) >= 1 for r in rows)


def test_bad_sweep_is_refused(root: Path) -> None:
    result = _process(str(root), "--sweep", "skeleton.search_radius")
    assert result.exit_code == exit_codes.BAD_INPUT
    assert "key=value1,value2" in result.stderr


def test_batch_options_that_do_not_fit_are_refused(root: Path, tmp_path: Path) -> None:
    session = next((root / "tree-0012").iterdir())
    for args in (["--cloud", str(tmp_path / "x.ply"), "--out", str(tmp_path / "o"),
                  "--sweep", "skeleton.search_radius=0.1"],
                 [str(session), "--out", str(tmp_path / "o"), "--scheduler", "tcp://x:1"],
                 [str(session), "--out", str(tmp_path / "o"), "--sweep",
                  "skeleton.search_radius=0.1"]):
        result = _process(*args)
        assert result.exit_code == exit_codes.BAD_INPUT, args
        assert "Traceback" not in result.stderr
    assert not (tmp_path / "o").exists()


def _worker_threads() -> dict[str, Any]:
    import os
    import threading

    return {"OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS"),
            "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"),
            "MALLOC_TRIM_THRESHOLD_": os.environ.get("MALLOC_TRIM_THRESHOLD_"),
            "task_thread": threading.current_thread() is not threading.main_thread()}
