"""Batch reprocessing throughput: sessions per second with 1 and 2 Dask workers.

    .venv/bin/python -m benchmarks.throughput [--sessions 6] [--workers 1,2] [--work DIR]

Simulated sessions (a few trees, reused from --work) are reprocessed two ways:
- whole process: `station process ROOT --jobs N --force` as a subprocess, so starting and
  stopping the LocalCluster and each worker's imports are counted, as a user sees them;
- steady state (in-process): a LocalCluster of N workers already started and warmed
  (pipeline imported), timed from submitting the tasks to the last result: the rate an
  orchard-sized batch settles at, where start-up is amortised over thousands of trees.
--scheduler tcp://HOST:8786 measures a running cluster instead (whole process only).
Target (issue 11): >= 1.8x with 2 workers on a quiet 2-core machine. The load average
before each run is printed: on a busy machine the ratio says little.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

from benchmarks.bytecode import bytecode_note
from benchmarks.sim_sessions import sessions_for

STATION = str(Path(sys.executable).with_name("station"))
TARGET_SPEEDUP = 1.8


def run(root: Path, jobs: int, scheduler: str | None) -> tuple[float, float]:
    """(wall, CPU seconds of the process and its workers) of one `station process` run."""
    import resource

    cmd = [STATION, "process", str(root), "--force"]
    cmd += ["--scheduler", scheduler] if scheduler else ["--jobs", str(jobs)]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    rc = subprocess.call(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if rc not in (0, 2):
        raise SystemExit(f"station process exited {rc}: {' '.join(cmd)}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def _cpu_seconds() -> float:
    import resource

    use = resource.getrusage(resource.RUSAGE_SELF)
    return use.ru_utime + use.ru_stime


def steady_state(root: Path, jobs: int) -> tuple[float, float, float]:
    """(seconds for the batch, summed task seconds, worker CPU seconds) on a started,
    warmed LocalCluster of `jobs` workers. Task seconds over jobs x elapsed is how busy
    the workers were (the rest: waiting for the last task); CPU per session shows
    whether a second worker slowed each session down (shared cores, memory)."""
    from station.batch_runs import TaskSpec, Variant, one_thread_per_worker, run_task
    from station.local_cluster import local_client
    from station.session_index import find_session_dirs

    # The tasks `--jobs N` sends (one thread each), on the cluster it starts.
    specs = [TaskSpec(str(s), Variant(), None, one_thread_per_worker(()), True)
             for s in find_session_dirs(root)]
    with local_client(jobs) as client:  # the cluster --jobs N starts
        client.run(lambda: __import__("station.processing"))
        cpu = sum(client.run(_cpu_seconds).values())
        t = time.perf_counter()
        rows = client.gather(client.map(run_task, specs, pure=False))
        elapsed = time.perf_counter() - t
        cpu = sum(client.run(_cpu_seconds).values()) - cpu
        return elapsed, sum(r["seconds"] for r in rows), cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, default=6)
    parser.add_argument("--workers", default="1,2")
    parser.add_argument("--scheduler", default=None)
    parser.add_argument("--work", type=Path, default=Path("/tmp/jujube-throughput"))
    args = parser.parse_args()
    root = args.work / "sessions"
    sessions_for(list(range(1, args.sessions + 1)), root, frames=3)
    workers = [int(j) for j in args.workers.split(",")]
    rates: dict[str, dict[int, float]] = {"whole process": {}, "steady state": {}}
    print(f"{args.sessions} sessions on {os.cpu_count()} cores; {bytecode_note()}")
    for jobs in workers:
        load = os.getloadavg()[0]
        seconds, cpu = run(root, jobs, args.scheduler)
        rates["whole process"][jobs] = args.sessions / seconds
        where = args.scheduler or f"--jobs {jobs}"
        print(f"  whole process, {where}: {seconds:.1f} s, "
              f"{rates['whole process'][jobs]:.2f} sessions/s (load average before: {load:.1f}); "
              f"CPU {cpu:.1f} s with its workers")
        if args.scheduler:
            continue
        load = os.getloadavg()[0]
        seconds, busy, cpu = steady_state(root, jobs)
        rates["steady state"][jobs] = args.sessions / seconds
        print(f"  steady state, {jobs} worker(s): {seconds:.1f} s, "
              f"{rates['steady state'][jobs]:.2f} sessions/s (load average before: {load:.1f}); "
              f"workers busy {100 * busy / (jobs * seconds):.0f} %, "
              f"worker CPU {cpu / args.sessions:.2f} s a session")
    for kind, r in rates.items():
        if 1 in r and 2 in r:
            speedup = r[2] / r[1]
            verdict = "met" if speedup >= TARGET_SPEEDUP else "MISSED"
            print(f"{kind}: 2 workers / 1 = {speedup:.2f}x (target >= {TARGET_SPEEDUP}x on a "
                  f"quiet machine: {verdict})")


if __name__ == "__main__":
    main()
