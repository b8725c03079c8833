"""`station process --cloud` on public real (and independently simulated) tree clouds.

    .venv/bin/python -m benchmarks.real_clouds --woodske DIR --adtree DIR [--set KEY=VALUE]

Each cloud is centred (trunk base at x = y = 0, ground at z = 0, metres; millimetre
clouds are scaled), written as .xyz and processed by a separate `station process --cloud
FILE --out DIR` (whole process: the figure includes the interpreter start). Printed per
cloud: points, height, verdict, primaries, pruning points, skeleton length, time and

- WoodSKE (wood-only clouds with reference skeletons): skeleton completeness (share of
  the reference centreline the cloud shows, i.e. with a cloud point within 5 cm, that
  lies within 3 cm of the skeleton) and precision (share of the skeleton within 3 cm of
  the reference);
- AdTree (real scans, no reference): the behaviour. A sensible skeleton lies in the
  cloud ("skel in cloud": share of the skeleton within 3 cm of a cloud point) and reaches
  it ("cloud near": share of the cloud within 10 cm of the skeleton); otherwise the
  verdict should be a clear FAIL. A skeleton runs along the wood's axis, so on big trees
  both are also given beyond the skeleton's own radius there ("in+r": within 3 cm plus
  the nearest node's pipe-model radius from skeleton.json; "near+r": within 10 cm plus
  it). Not the point spacing: on the sparsest clouds (AdTree's house, 5-6 cm apart) it
  would count a non-tree's skeleton as in the cloud.

The data stays outside the project (AdTree is GPL-3: never copy it in). Extract it from
the fetched bare repositories into a temporary directory, for example:

    mkdir -p /tmp/woodske /tmp/adtree
    R=/work/.mirror/wbx1727031+WoodSKE/repo
    git -C $R ls-tree -r --name-only HEAD "Test Datesets" | grep -E 'SIWOOD.csv|SKE\\).txt' |
      while read -r f; do git -C $R show HEAD:"$f" > "/tmp/woodske/$(basename "$f")"; done
    R=/work/.mirror/tudelft3d+AdTree/repo
    for f in $(git -C $R ls-tree -r --name-only HEAD data | grep '\\.xyz$'); do
      git -C $R show HEAD:"$f" > "/tmp/adtree/$(basename "$f")"; done

Files are found recursively: WoodSKE `*-SIWOOD.csv` with `XX(SKE).txt` beside them (any
folder under DIR), AdTree `*.xyz`.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from benchmarks.truth_metrics import reference_skeleton_score, skeleton_samples

_BASE_SLICE_M = 0.3  # trunk base: the median x, y of the points this high above the ground


@dataclass
class CloudRow:
    name: str
    points: int
    height: float
    code: int
    verdict: str
    primaries: int | None
    pruning_points: int | None
    skeleton_m: float | None
    completeness: float | None
    precision: float | None
    skel_in_cloud: float | None
    cloud_near: float | None
    time_s: float
    note: str
    skel_in_cloud_r: float | None = None  # beyond the skeleton's own radius there
    cloud_near_r: float | None = None


def read_xyz(path: Path) -> np.ndarray:
    """x y z from the first three columns of a comma- or space-separated text file."""
    rows = []
    for line in path.read_text(errors="replace").splitlines():
        parts = [p for p in re.split(r"[,\s;]+", line.strip()) if p]
        if len(parts) < 3:
            continue
        try:
            rows.append([float(parts[0]), float(parts[1]), float(parts[2])])
        except ValueError:
            continue  # a header line
    pts = np.asarray(rows, float).reshape(-1, 3)
    return pts[np.isfinite(pts).all(axis=1)]


def centring(points: np.ndarray) -> tuple[float, np.ndarray]:
    """(scale to metres, offset) that put the trunk base at x = y = 0 and the ground at
    z = 0: ground = the 0.2 % z quantile, base = median x, y of the lowest 0.3 m."""
    extent = float(np.ptp(points, axis=0).max()) if len(points) else 0.0
    scale = 0.001 if extent > 200.0 else 1.0  # a tree over 200 "m" is in millimetres
    p = points * scale
    ground = float(np.quantile(p[:, 2], 0.002))
    low = p[p[:, 2] <= ground + _BASE_SLICE_M]
    base = np.median(low[:, :2], axis=0)
    return scale, np.array([base[0], base[1], ground])


def skeleton_length(skeleton: dict[str, Any]) -> float:
    nodes = np.asarray(skeleton.get("nodes", []), float).reshape(-1, 3)
    parent = np.asarray(skeleton.get("parent", []), int)
    edges = [(p, i) for i, p in enumerate(parent) if p >= 0]
    return float(sum(np.linalg.norm(nodes[i] - nodes[p]) for p, i in edges))


def process_one(name: str, points: np.ndarray, reference: np.ndarray | None, tmp: Path,
                overrides: list[str]) -> CloudRow:
    scale, offset = centring(points)
    cloud = points * scale - offset
    ref = reference * scale - offset if reference is not None else None
    src = tmp / f"{name}.xyz"
    np.savetxt(src, cloud, fmt="%.4f")
    out = tmp / f"{name}-results"
    station = Path(sys.executable).parent / "station"
    cmd = [str(station), "process", "--cloud", str(src), "--out", str(out)]
    for o in overrides:
        cmd += ["--set", o]
    t = time.perf_counter()
    run = subprocess.run(cmd, capture_output=True, text=True)
    elapsed = time.perf_counter() - t
    words = [ln.strip(" │╭╮╰╯─") for ln in run.stderr.splitlines()]
    words = [w for w in words if any(ch.isalnum() for ch in w)]
    note = " ".join(words)[:90] if run.returncode else ""
    result = out / "result.json"
    verdict, prim, pp = "none", None, None
    if result.is_file():
        outcome = json.loads(result.read_text()).get("outcome", {})
        verdict = outcome.get("verdict_level", "?")
        prim, pp = outcome.get("primaries"), outcome.get("pruning_points")
        note = str(outcome.get("verdict", ""))[:90]
    row = CloudRow(name, len(cloud), float(np.ptp(cloud[:, 2])), run.returncode, verdict, prim,
                   pp, None, None, None, None, None, elapsed, note)
    skel_file = out / "skeleton.json"
    if skel_file.is_file():
        skeleton = json.loads(skel_file.read_text())
        row.skeleton_m = skeleton_length(skeleton)
        samples = skeleton_samples(skeleton)
        if len(samples):
            d, _ = cKDTree(cloud).query(samples)
            row.skel_in_cloud = float((d <= 0.03).mean())
            radius = sample_radii(skeleton, samples)
            row.skel_in_cloud_r = float((d <= 0.03 + radius).mean())
            d, nearest = cKDTree(samples).query(cloud)
            row.cloud_near = float((d <= 0.10).mean())
            row.cloud_near_r = float((d <= 0.10 + radius[nearest]).mean())
        if ref is not None:
            row.completeness, row.precision, _ = reference_skeleton_score(ref, cloud, skeleton)
    return row


def woodske_pairs(root: Path) -> list[tuple[str, Path, Path | None]]:
    out = []
    for cloud in sorted(root.rglob("*-SIWOOD.csv")):
        code = cloud.name.split("-")[0]
        refs = list(root.rglob(f"{code}(SKE).txt"))
        out.append((f"woodske-{code}", cloud, refs[0] if refs else None))
    return out


def sample_radii(skeleton: dict[str, Any], samples: np.ndarray) -> np.ndarray:
    """The skeleton's own radius (skeleton.json's per-node pipe-model radius) at each
    sample, from its nearest node; 0 where the file has none. A skeleton runs along the
    wood's axis: on a 26 cm trunk its nodes lie 26 cm from the nearest surface point, and
    on a sparse scan (5-6 cm between points) a thin branch's nodes several cm, so "within
    3 cm of a cloud point" alone calls a big tree's sound skeleton off the cloud."""
    nodes = np.asarray(skeleton.get("nodes", []), float).reshape(-1, 3)
    radius = np.asarray(skeleton.get("radius", []), float).reshape(-1)
    if len(radius) != len(nodes) or not len(nodes):
        return np.zeros(len(samples))
    _, nearest = cKDTree(nodes).query(samples)
    return np.nan_to_num(radius[nearest], nan=0.0)


def _pct(x: float | None) -> str:
    return f"{x:6.0%}" if x is not None else f"{'-':>6}"


def print_table(rows: list[CloudRow]) -> None:
    print(f"{'cloud':24} {'points':>7} {'h m':>5} {'exit':>4} {'verdict':>7} {'prim':>4} "
          f"{'pp':>3} {'skel m':>6} {'compl':>6} {'prec':>6} {'in cl':>6} {'near':>6} "
          f"{'in+r':>6} {'near+r':>6} {'t s':>5}  note")
    for r in rows:
        print(f"{r.name:24} {r.points:7d} {r.height:5.1f} {r.code:4d} {r.verdict:>7} "
              f"{'-' if r.primaries is None else r.primaries:>4} "
              f"{'-' if r.pruning_points is None else r.pruning_points:>3} "
              f"{'-' if r.skeleton_m is None else f'{r.skeleton_m:.1f}':>6} "
              f"{_pct(r.completeness)} {_pct(r.precision)} {_pct(r.skel_in_cloud)} "
              f"{_pct(r.cloud_near)} {_pct(r.skel_in_cloud_r)} {_pct(r.cloud_near_r)} "
              f"{r.time_s:5.1f}  {r.note}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog="\n".join(__doc__.splitlines()[1:]))
    parser.add_argument("--woodske", type=Path, default=None,
                        help="folder holding the extracted WoodSKE test clouds and references")
    parser.add_argument("--adtree", type=Path, default=None,
                        help="folder holding the extracted AdTree data/*.xyz")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        help="configuration override passed to station process")
    args = parser.parse_args()
    if args.woodske is None and args.adtree is None:
        parser.error("give --woodske DIR and/or --adtree DIR (see the help for extraction)")
    rows: list[CloudRow] = []
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        if args.woodske:
            for name, cloud, ref in woodske_pairs(args.woodske):
                reference = read_xyz(ref) if ref else None
                if reference is not None and len(reference) == 0:
                    reference = None  # absent from the snapshot (files over 4 MiB)
                rows.append(process_one(name, read_xyz(cloud), reference, Path(tmp),
                                        args.overrides))
                print_table(rows[-1:])
        if args.adtree:
            for path in sorted(args.adtree.rglob("*.xyz")):
                pts = read_xyz(path)
                if len(pts) < 100:
                    continue
                rows.append(process_one(f"adtree-{path.stem}", pts, None, Path(tmp),
                                        args.overrides))
                print_table(rows[-1:])
    print()
    print_table(rows)
    print(f"\n{len(rows)} clouds in {time.perf_counter() - start:.0f} s (whole process each)")


if __name__ == "__main__":
    main()
