"""What the skeleton's length off the wood lies on, per the simulator's truth.

    .venv/bin/python -m benchmarks.off_wood_skeleton --sessions DIR [--set hard|standard]
        [--first K] [--trees N]

Reads skeleton.json that `benchmarks/pruning.py --sessions DIR` left in each session and
rebuilds each scene (drivers/sim): every 5 mm skeleton sample more than 3 cm from the
tree's true wood surface (the benchmark's skeleton-precision test) is put on the nearest
scene part (occluding leaf cluster, dead leaves, post, wire, weeds, a neighbour's tree,
a ball) or "air" when none is within 3 cm. Printed per tree and in total, in metres of
skeleton. Benchmark-side only: processing never sees the truth.
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from benchmarks.off_primary_cuts import WOOD, scene_parts
from benchmarks.sim_sessions import processed_sessions
from benchmarks.truth_metrics import axis_samples, skeleton_samples, surface_distance

STEP = 0.005
TOL = 0.03


def tree_counts(session: Path, tree_id: int, scene_set: str) -> Counter[str]:
    truth = json.loads((session / "ground_truth.json").read_text())
    skeleton = json.loads((session / "results" / "skeleton.json").read_text())
    samples = skeleton_samples(skeleton, STEP)
    axis, radius = axis_samples([b for b in truth["branches"] if b["kind"] in WOOD])
    d, _ = surface_distance(samples, axis, radius)
    off = samples[d > TOL]
    counts: Counter[str] = Counter()
    if not len(off):
        return counts
    parts = scene_parts(tree_id, scene_set)
    names = list(parts)
    dist = np.column_stack([cKDTree(parts[n]).query(off)[0] for n in names]) if names \
        else np.full((len(off), 1), np.inf)
    for post in (c for c in truth.get("clutter", []) if c.get("kind") == "post"):
        # A post's mesh has vertices only at its ends: measure to its square column.
        gap = np.abs(off[:, :2] - np.asarray(post["xy"], float)) - post["half_width"]
        if "post" in names:
            dist[:, names.index("post")] = np.linalg.norm(np.maximum(gap, 0.0), axis=1)
    best = np.argmin(dist, axis=1)
    for k, b in enumerate(best):
        counts[names[b] if names and dist[k, b] <= TOL else "air"] += 1
    counts["_total"] = len(samples)
    return counts


def main() -> None:
    scene_set, sessions = processed_sessions(__doc__.splitlines()[0], "skeleton.json")
    total: Counter[str] = Counter()
    for tree_id, session in sessions:
        counts = tree_counts(session, tree_id, scene_set)
        n_all = counts.pop("_total", 0)
        total += counts
        if counts:
            share = sum(counts.values()) / max(n_all, 1)
            print(f"tree {tree_id:3d} precision {1 - share:4.0%}: " + ", ".join(
                f"{k} {v * STEP:.2f} m" for k, v in counts.most_common()))
    print("total off the wood: " + ", ".join(
        f"{k} {v * STEP:.2f} m" for k, v in total.most_common()))


if __name__ == "__main__":
    main()
