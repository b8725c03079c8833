"""The same tree at growing density: whole-process time, peak memory, stage times and
skeleton quality of `station process --cloud`.

    .venv/bin/python -m benchmarks.density [--tree 12] [--sizes 10000,50000,200000,1000000]
        [--repeat 3] [--work DIR] [--set key=value ...]

The held-out tree is a simulated two-view scan (tree 12 by default, not a tuning tree):
its registered, cleaned results/merged.ply is the base cloud, densified along its
surface for the larger sizes (benchmarks/densify.py: same geometry, more points).
Whole process: `station process --cloud` as a subprocess, median of --repeat runs, peak
RSS of that child (GNU time's %M). In-process: the stage times from its result.json. Quality:
skeleton length, coverage of the base cloud (points within 3 cm of a skeleton edge) and,
against the simulator's truth, skeleton mean distance, true trunk + primary axis
coverage (2 cm) and matched primaries. When PyTLidar is importable (here, or by the
interpreter given as --peer-python: it pins its own numpy and numba, so give it a venv of
its own) its TreeQSM runs on the same clouds and the ratio is printed (optional, never a
dependency; its first run includes numba's compilation).
Targets (issue 11): <= 0.8 s at ~10 k points; 200 k <= 1.2x the 10 k time with peak
memory <= 250 MB; 5 M points <= 5 s and <= 800 MB (add 5000000 to --sizes). Then
`station process SESSION` on the tree's session, whole process (target <= 1.5 s), and
whether the project's bytecode caches were there (benchmarks/bytecode.py).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.bytecode import bytecode_note
from benchmarks.densify import densify
from benchmarks.sim_sessions import scan_tree
from benchmarks.truth_metrics import point_to_segments, score_tree

STATION = str(Path(sys.executable).with_name("station"))
TARGET_SMALL_S = 0.8
TARGET_GROWTH = 1.2
TARGET_MB = {200_000: 250.0, 5_000_000: 800.0}
TARGET_5M_S = 5.0
TARGET_SESSION_S = 1.5


def run_measured(cmd: list[str]) -> tuple[float, float, int, float]:
    """(wall seconds, peak RSS MB, exit code, CPU seconds user + system) of one child.
    The peak comes from GNU time's %M: a child forked from this (large) interpreter
    would report the parent's high-water mark in its own ru_maxrss. CPU time is what a
    quiet machine's wall time would be for this single-threaded work when others load
    the machine (BLAS/OpenMP are pinned to one thread below)."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
           "MKL_NUM_THREADS": "1"}
    with tempfile.NamedTemporaryFile("r", suffix=".time") as fh:
        t = time.perf_counter()
        rc = subprocess.call(["/usr/bin/time", "-f", "%M %U %S", "-o", fh.name, *cmd],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        wall = time.perf_counter() - t
        fields = fh.read().split()[-3:]
    try:
        peak, cpu = int(fields[0]) / 1024.0, float(fields[1]) + float(fields[2])
    except (IndexError, ValueError):
        peak, cpu = float("nan"), float("nan")
    return wall, peak, rc, cpu


def base_cloud(tree: int, work: Path
               ) -> tuple[np.ndarray, np.ndarray | None, dict[str, Any], Path]:
    from station.cloud_reader import read_cloud
    from station.processing import process_session

    sessions = work / "sessions"
    found = sorted(sessions.glob(f"tree-{tree:04d}/*/manifest.json"))
    session = found[-1].parent if found else scan_tree(tree, sessions)
    if not (session / "results" / "merged.ply").is_file():
        process_session(session)
    truth = json.loads((session / "ground_truth.json").read_text())
    points, colors = read_cloud(session / "results" / "merged.ply")
    return points, colors, truth, session


def quality(out: Path, base: np.ndarray, truth: dict[str, Any]) -> dict[str, float]:
    skeleton = json.loads((out / "skeleton.json").read_text())
    pruning = json.loads((out / "pruning_points.json").read_text())
    nodes = np.asarray(skeleton["nodes"], float)
    parent = np.asarray(skeleton["parent"])
    child = np.flatnonzero(parent >= 0)
    a, b = nodes[parent[child]], nodes[child]
    dist, _ = point_to_segments(base, a, b)
    score = score_tree(truth, skeleton, pruning)
    return {"length_m": float(np.linalg.norm(b - a, axis=1).sum()),
            "cloud_cover": float((dist < 0.03).mean()),
            "mean_dist_mm": score.skeleton_mean_distance * 1000,
            "axis_cover": score.axis_coverage,
            "primaries": f"{score.matched_primaries}/{score.true_primaries}"}


PEER_CODE = """
import sys, tempfile
from PyTLidar.pipeline import build_inputs, load_cloud, run_qsm
points = load_cloud(sys.argv[1])
inputs = build_inputs(points, savemat=0, savetxt=0, plot=0, disp=0, savepdf=0)[0]
with tempfile.TemporaryDirectory() as out:
    run_qsm(points, inputs, results_dir=out)
"""


def peer_python(requested: str | None) -> str | None:
    """An interpreter that can import PyTLidar (TreeQSM), or None: this one, or --peer-python
    (PyTLidar pins its own numpy/numba: give it a venv of its own, never the project's)."""
    for python in ([requested] if requested else []) + [sys.executable]:
        ok = subprocess.call([python, "-c", "import PyTLidar"], stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL) == 0
        if ok:
            return python
    return None


def pytlidar_seconds(python: str, cloud: Path, work: Path) -> tuple[float, float] | None:
    """(wall, CPU) seconds of PyTLidar's TreeQSM on the cloud (its default parameters from
    define_input, no plots or files kept), whole process."""
    work.mkdir(parents=True, exist_ok=True)
    script = work / "pytlidar_run.py"
    script.write_text(PEER_CODE)
    wall, _, rc, cpu = run_measured([python, str(script), str(cloud)])
    return (wall, cpu) if rc == 0 else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tree", type=int, default=12)
    parser.add_argument("--sizes", default="10000,50000,200000,1000000")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--work", type=Path, default=Path("/tmp/jujube-density"))
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    parser.add_argument("--peer-python", default=None,
                        help="interpreter with PyTLidar installed (default: this one, if it "
                        "has it); the peer runs once per size")
    args = parser.parse_args()
    work: Path = args.work
    work.mkdir(parents=True, exist_ok=True)
    points, colors, truth, session = base_cloud(args.tree, work)
    peer = peer_python(args.peer_python)
    from station.ply_io import write_cloud_ply

    rows: list[dict[str, Any]] = []
    for size in [int(s) for s in args.sizes.split(",")]:
        cloud = work / f"tree{args.tree}_{size}.ply"
        if not cloud.is_file():
            dense, cols = densify(points, colors, max(size, len(points)), seed=size)
            write_cloud_ply(cloud, dense, cols)
        out = work / f"out_{size}"
        cmd = [STATION, "process", "--cloud", str(cloud), "--out", str(out)]
        for o in args.overrides:
            cmd += ["--set", o]
        runs = [run_measured(cmd) for _ in range(args.repeat)]
        if any(r[2] not in (0, 5) for r in runs):
            print(f"{size}: station process failed (exit {runs[0][2]})", file=sys.stderr)
            continue
        result = json.loads((out / "result.json").read_text())
        timings = result["outcome"]["timings_s"]
        row: dict[str, Any] = {
            "points": max(size, len(points)), "wall_s": statistics.median(r[0] for r in runs),
            "cpu_s": statistics.median(r[3] for r in runs),
            "peak_mb": max(r[1] for r in runs), "verdict": result["outcome"]["verdict_level"],
            "stages": {k: timings[k] for k in ("load", "cleaning", "tree.skeleton",
                                               "tree.surface", "write") if k in timings},
            **quality(out, points, truth)}
        timed = pytlidar_seconds(peer, cloud, work / "peer") if peer else None
        if timed is not None:
            row["pytlidar_s"], row["pytlidar_cpu_s"] = timed
        rows.append(row)
        print(json.dumps(row), file=sys.stderr)
    print_table(rows)
    print_session(session, work, args.repeat, args.overrides)
    print(bytecode_note())


def print_session(session: Path, work: Path, repeat: int, overrides: list[str]) -> None:
    """`station process SESSION` on the tree's own two-view session, whole process."""
    cmd = [STATION, "process", str(session), "--out", str(work / "out_session")]
    for o in overrides:
        cmd += ["--set", o]
    runs = [run_measured(cmd) for _ in range(repeat)]
    if any(r[2] not in (0, 5) for r in runs):
        print(f"station process SESSION failed (exit {runs[0][2]})", file=sys.stderr)
        return
    wall = statistics.median(r[0] for r in runs)
    print(f"station process SESSION (the tree's two-view session), whole process, median of "
          f"{repeat}: {wall:.2f} s (CPU {statistics.median(r[3] for r in runs):.2f} s), "
          f"peak {max(r[1] for r in runs):.0f} MB; target <= {TARGET_SESSION_S} s: "
          f"{'met' if wall <= TARGET_SESSION_S else 'MISSED'}")


def print_table(rows: list[dict[str, Any]]) -> None:
    if not rows:
        return
    small = rows[0]["wall_s"]
    print("| points | whole process (s) | CPU (s) | growth | peak memory (MB) | load / cleaning / "
          "skeleton / surface / write (s, in-process) | skeleton length (m) | cloud within "
          "3 cm | mean dist to truth (mm) | true axes covered | primaries |"
          + (" PyTLidar TreeQSM (s) |" if any("pytlidar_s" in r for r in rows) else ""))
    print("|---|---|---|---|---|---|---|---|---|---|---|"
          + ("---|" if any("pytlidar_s" in r for r in rows) else ""))
    for r in rows:
        st = r["stages"]
        stages = " / ".join(f"{st.get(k, 0.0):.2f}" for k in
                            ("load", "cleaning", "tree.skeleton", "tree.surface", "write"))
        peer = ""
        if "pytlidar_s" in r:
            peer = (f" {r['pytlidar_s']:.2f} (CPU {r['pytlidar_cpu_s']:.2f}; "
                    f"{r['pytlidar_s'] / r['wall_s']:.1f}x ours) |")
        print(f"| {r['points']:,} | {r['wall_s']:.2f} | {r['cpu_s']:.2f} | "
              f"{r['wall_s'] / small:.2f}x | "
              f"{r['peak_mb']:.0f} | {stages} | {r['length_m']:.2f} | "
              f"{r['cloud_cover'] * 100:.1f} % | {r['mean_dist_mm']:.1f} | "
              f"{r['axis_cover'] * 100:.1f} % | {r['primaries']} |{peer}")
    print()
    print(f"load average now: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores "
          "(whole-process figures are only comparable on a quiet machine)")
    small_cpu = rows[0]["cpu_s"]
    print(f"targets (wall; CPU in brackets): first size <= {TARGET_SMALL_S} s: "
          f"{'met' if small <= TARGET_SMALL_S else 'MISSED'} ({small:.2f} s; "
          f"CPU {small_cpu:.2f} s)")
    for r in rows:
        n = r["points"]
        if 150_000 <= n <= 250_000:
            g = r["wall_s"] / small
            met = "met" if g <= TARGET_GROWTH else "MISSED"
            print(f"  {n:,}: growth <= {TARGET_GROWTH}x: {met}"
                  f" ({g:.2f}x; CPU {r['cpu_s'] / small_cpu:.2f}x); "
                  f"peak <= {TARGET_MB[200_000]:.0f} MB: "
                  f"{'met' if r['peak_mb'] <= TARGET_MB[200_000] else 'MISSED'} "
                  f"({r['peak_mb']:.0f} MB)")
        if n >= 4_000_000:
            met = "met" if r["wall_s"] <= TARGET_5M_S else "MISSED"
            print(f"  {n:,}: <= {TARGET_5M_S} s: {met}"
                  f" ({r['wall_s']:.2f} s; CPU {r['cpu_s']:.2f} s); "
                  f"peak <= {TARGET_MB[5_000_000]:.0f} MB: "
                  f"{'met' if r['peak_mb'] <= TARGET_MB[5_000_000] else 'MISSED'} "
                  f"({r['peak_mb']:.0f} MB)")


if __name__ == "__main__":
    main()
