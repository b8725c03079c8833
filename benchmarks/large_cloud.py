"""A 5 M point cloud through `station process --cloud`: whole-process time and peak memory.

    .venv/bin/python -m benchmarks.large_cloud [--points 5000000] [--format ply|xyz]

The cloud is the fixture tree (fixtures/tree12_merged.ply, a registered simulated tree)
repeated with 2 mm jitter until it has --points points, written as binary PLY (or text).
Then `station process --cloud FILE --out DIR` runs under /usr/bin/time -v; the figures
printed are its wall time and maximum resident set size: whole-process, Python start-up,
imports, reading, thinning, the pipeline and the result files included.
Target (issue 10): 5 M points in <= 8 s and <= 800 MB. On a shared, loaded machine the
wall time exceeds the CPU time; both are printed.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.bytecode import bytecode_note
from station.cloud_reader import read_cloud
from station.ply_io import cloud_ply_bytes

ROOT = Path(__file__).resolve().parents[1]


def make_cloud(path: Path, points: int, fmt: str, seed: int = 0) -> None:
    base, colors = read_cloud(ROOT / "fixtures" / "tree12_merged.ply")
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(base), points)
    pts = base[idx] + rng.normal(0.0, 0.002, (points, 3))
    cols = colors[idx] if colors is not None else None
    if fmt == "ply":
        path.write_bytes(cloud_ply_bytes(pts, cols))
    else:
        np.savetxt(path, pts, fmt="%.4f")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=5_000_000)
    parser.add_argument("--format", choices=["ply", "xyz"], default="ply")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        cloud = Path(tmp) / f"big.{args.format}"
        make_cloud(cloud, args.points, args.format)
        size_mb = cloud.stat().st_size / 1e6
        cmd = ["/usr/bin/time", "-v", sys.executable, "-m", "station.cli.app", "process",
               "--cloud", str(cloud), "--out", str(Path(tmp) / "out")]
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp)
        wall = re.search(r"Elapsed \(wall clock\) time.*: (\S+)", proc.stderr)
        rss = re.search(r"Maximum resident set size \(kbytes\): (\d+)", proc.stderr)
        errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("error")]
        print(f"cloud: {args.points} points, {args.format}, {size_mb:.0f} MB")
        print(f"station process --cloud: exit {proc.returncode}"
              + (f" ({errors[0]})" if errors else ""))
        user = re.search(r"User time \(seconds\): ([\d.]+)", proc.stderr)
        system = re.search(r"System time \(seconds\): ([\d.]+)", proc.stderr)
        if wall and rss and user and system:
            print(f"wall time (whole process): {wall.group(1)}")
            print(f"CPU time (whole process, user + system): "
                  f"{float(user.group(1)) + float(system.group(1)):.1f} s")
            print(f"peak memory (whole process, max RSS): {int(rss.group(1)) / 1024:.0f} MB")
            print(bytecode_note())


if __name__ == "__main__":
    main()
