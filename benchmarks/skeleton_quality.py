"""Skeleton completeness / precision / length / in-process time on a list of clouds.

    .venv/bin/python -m benchmarks.skeleton_quality [--sim 1 2 3] [--sessions DIR]
        [--woodske REPO] [--adtree REPO] [--xyz FILE ...] [--set key=value ...]

- `--sim N ...`: simulated trees (scanned and processed once under --sessions, then
  reused); the skeleton is grown on results/merged.ply and scored against the
  simulator's true axes (ground_truth.json). Only this benchmark reads the truth.
- `--woodske REPO`: the WoodSKE repository (a fetched bare git dir or a work tree, MIT):
  every `Test Datesets/Wood point clouds/*-SIWOOD.csv` with a reference skeleton, scored
  against the reference skeleton points (radius: median distance of the wood points
  nearest each) and with the cloud proxy. The reference skeletons hold parts the wood
  clouds do not show and lie up to ~10 cm off them: read these figures with the proxy.
- `--adtree REPO`: AdTree's leafless scans (GPL-3, read from the fetched path, never
  copied): data/Lille_11.xyz and data/Paris_Luxembourg_1.xyz, cloud proxy only.
- `--holes K [--hole-radius 0.05]`: simulated trees with K balls of points removed
  (seeded by the tree id): occlusion gaps of up to twice the radius.
- `--xyz FILE`: any x y z text cloud (cloud proxy).
Clouds from elsewhere are moved so that the trunk base is at x = y = 0 and the ground at
z = 0 (metres). Metrics: benchmarks/skeleton_metrics.py. Time: in-process
`grow_skeleton` only (one core: the script sets OMP_NUM_THREADS=1).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import re  # noqa: E402
import subprocess  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402

from benchmarks.skeleton_metrics import (  # noqa: E402
    SkeletonQuality,
    against_cloud,
    against_reference,
    local_radius,
    sample_branches,
)
from pipeline.space_colonization import Skeleton, grow_skeleton  # noqa: E402
from station.config import load_config  # noqa: E402

ADTREE_CLOUDS = ("data/Lille_11.xyz", "data/Paris_Luxembourg_1.xyz")
WOODSKE_DIR = "Test Datesets"


def _read_text(repo: Path, path: str) -> str:
    """A file from a work tree, or from a bare git dir's HEAD."""
    if (repo / path).is_file():
        return (repo / path).read_text()
    return subprocess.run(["git", "-C", str(repo), "show", f"HEAD:{path}"], check=True,
                          capture_output=True, text=True).stdout


def _list(repo: Path, prefix: str) -> list[str]:
    if (repo / prefix).is_dir():
        return sorted(str(p.relative_to(repo)) for p in (repo / prefix).rglob("*")
                      if p.is_file())
    out = subprocess.run(["git", "-C", str(repo), "ls-tree", "-r", "--name-only", "HEAD",
                          prefix], check=True, capture_output=True, text=True).stdout
    return sorted(out.splitlines())


def parse_xyz(text: str) -> np.ndarray:
    rows = [re.split(r"[,\s]+", line.strip())[:3] for line in text.splitlines()
            if line.strip()]
    return np.asarray(rows, dtype=float)


def to_station_frame(cloud: np.ndarray, *others: np.ndarray) -> list[np.ndarray]:
    """Trunk base at x = y = 0 (centroid of the lowest 30 cm), ground at z = 0."""
    z0 = float(cloud[:, 2].min())
    low = cloud[cloud[:, 2] < z0 + 0.3]
    shift = np.array([*np.median(low[:, :2], axis=0), z0])
    return [cloud - shift, *(o - shift for o in others)]


def _timed(cloud: np.ndarray, overrides: list[str]) -> tuple[Skeleton, float]:
    cfg = load_config(overrides=overrides).skeleton
    t = time.perf_counter()
    skel = grow_skeleton(cloud, cfg)
    return skel, time.perf_counter() - t


def _row(name: str, n: int, q: SkeletonQuality, skel: Skeleton, seconds: float,
         proxy: SkeletonQuality | None = None) -> None:
    extra = f" proxy C {proxy.completeness:6.1%} P {proxy.precision:6.1%}" if proxy else ""
    bridged = int(skel.bridged.sum()) if getattr(skel, "bridged", None) is not None else 0
    unreached = skel.unreached_points / max(n, 1)
    params = getattr(skel, "parameters", {}) or {}
    r = params.get("search_radius", float("nan"))
    print(f"{name:<22} {n:>7} C {q.completeness:6.1%} P {q.precision:6.1%} "
          f"L {q.skeleton_length:7.2f} m ref {q.reference_length:7.2f} m "
          f"bridged {bridged:>4} unreached {unreached:5.1%} R {r * 100:5.1f} cm "
          f"t {seconds:6.2f} s{extra}", flush=True)


def punch_holes(cloud: np.ndarray, holes: int, radius: float, seed: int) -> np.ndarray:
    """The cloud without `holes` balls of `radius` around random points of it (seeded):
    occlusion the simulator does not model (a branch hidden behind another)."""
    if holes <= 0:
        return cloud
    rng = np.random.default_rng(seed)
    centres = cloud[rng.choice(len(cloud), holes, replace=False)]
    near = cKDTree(centres).query(cloud, distance_upper_bound=radius)[0]
    return cloud[~np.isfinite(near)]


def run_sim(ids: list[int], root: Path, overrides: list[str], holes: int = 0,
            hole_radius: float = 0.05) -> None:
    from benchmarks.sim_sessions import sessions_for
    from station.cloud_reader import read_cloud
    from station.processing import process_session
    for tree_id, session in sessions_for(ids, root).items():
        merged = session / "results" / "merged.ply"
        if not merged.is_file():
            process_session(session, overrides=["calibration.use=false"])
        cloud, _ = read_cloud(merged)
        cloud = punch_holes(cloud, holes, hole_radius, tree_id)
        truth = json.loads((session / "ground_truth.json").read_text())
        axes, radii, labels = sample_branches(
            [np.asarray(b["polyline"]) for b in truth["branches"]],
            [np.asarray(b["radii"]) for b in truth["branches"]])
        skel, dt = _timed(cloud, overrides)
        q = against_reference(cloud, skel.nodes, skel.parent, axes, radii,
                              axis_labels=labels)
        _row(f"sim tree {tree_id}", len(cloud), q, skel, dt)


def run_woodske(repo: Path, overrides: list[str]) -> None:
    for path in _list(repo, f"{WOODSKE_DIR}/Wood point clouds"):
        code = Path(path).name.split("-")[0]
        ref_path = f"{WOODSKE_DIR}/Reference skeletons/{code}(SKE).txt"
        try:
            ref_text = _read_text(repo, ref_path)
        except (subprocess.CalledProcessError, OSError):
            continue
        cloud, ref = to_station_frame(parse_xyz(_read_text(repo, path)), parse_xyz(ref_text))
        # The reference holds more than the scan shows (and sits up to a few cm off
        # it): each reference point gets the radius the wood nearest to it implies;
        # one without wood of its own counts as seen only within 2 cm of the cloud.
        radius, _, _ = local_radius(ref, cloud)
        skel, dt = _timed(cloud, overrides)
        q = against_reference(cloud, skel.nodes, skel.parent, ref, radius, seen_margin=0.02)
        _row(f"WoodSKE {code}", len(cloud), q, skel, dt,
             against_cloud(cloud, skel.nodes, skel.parent))


def run_xyz(paths: list[tuple[str, str]], overrides: list[str]) -> None:
    for name, text in paths:
        (cloud,) = to_station_frame(parse_xyz(text))
        skel, dt = _timed(cloud, overrides)
        q = against_cloud(cloud, skel.nodes, skel.parent)
        _row(name, len(cloud), q, skel, dt)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim", type=int, nargs="*", default=[])
    parser.add_argument("--sessions", type=Path, default=None)
    parser.add_argument("--woodske", type=Path, default=None)
    parser.add_argument("--adtree", type=Path, default=None)
    parser.add_argument("--xyz", type=Path, nargs="*", default=[])
    parser.add_argument("--holes", type=int, default=0,
                        help="simulated trees: remove this many balls of points (seeded)")
    parser.add_argument("--hole-radius", type=float, default=0.05)
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    args = parser.parse_args()
    print("C: completeness (seen wood within 3 cm of the skeleton), P: precision "
          "(skeleton within 3 cm of the wood); proxy = reference-free estimate")
    with tempfile.TemporaryDirectory() as tmp:
        if args.sim:
            run_sim(args.sim, args.sessions or Path(tmp), args.overrides, args.holes,
                    args.hole_radius)
    if args.woodske:
        run_woodske(args.woodske, args.overrides)
    clouds = [(Path(p).name, _read_text(args.adtree, p)) for p in ADTREE_CLOUDS] \
        if args.adtree else []
    clouds += [(p.name, p.read_text()) for p in args.xyz]
    if clouds:
        run_xyz(clouds, args.overrides)


if __name__ == "__main__":
    main()
