"""What every pruning point that is not on a true primary sits on, per the simulator's truth.

    .venv/bin/python -m benchmarks.off_primary_cuts --sessions DIR [--set hard|standard]
        [--first K] [--trees N]

Reads the results `benchmarks/pruning.py --sessions DIR` left in each session (run that
first) and rebuilds each scene (drivers/sim) to place the cut: on a lateral, the trunk or
leader, a dead branch, beside a primary (more than its radius + 1 cm from the axis, the
benchmark's "on a true primary" test), a leaf cluster (gap or dead leaves), clutter
(post, wire, weeds), a neighbouring tree, a ball or its stand. Printed per point (with
its flags and the tree's verdict, and the truth branches the found primary's path runs
along) and counted by class, with the unflagged ones and the unflagged ones under an OK
verdict (issue 8's target: none). Benchmark-side only: processing never sees the truth.
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.sim_sessions import processed_sessions
from benchmarks.truth_metrics import _on_true_primary, _primary_matches, axis_samples

WOOD = ("trunk", "primary", "lateral", "dead")


def surface_distances(point: np.ndarray, truth: dict[str, Any]) -> dict[str, float]:
    """Distance from the point to the wood surface of each kind of the tree's branches."""
    out = {}
    for kind in WOOD:
        branches = [b for b in truth["branches"] if b["kind"] == kind]
        if branches:
            axis, radius = axis_samples(branches)
            out[kind] = float((np.linalg.norm(axis - point, axis=1) - radius).min())
    return out


def classify_cut(point: np.ndarray, truth: dict[str, Any],
                 parts: dict[str, np.ndarray]) -> tuple[str, float]:
    """(what the point is nearest, the distance) among the tree's wood by kind and the
    scene's other parts (`parts`: name -> mesh vertices, e.g. gap_leaves, post, wire,
    neighbour). A nearest primary is reported as "beside primary" (the caller asks only
    about points off every primary)."""
    d = surface_distances(np.asarray(point, float), truth)
    for name, vertices in parts.items():
        if len(vertices):
            d[name] = float(np.linalg.norm(vertices - point, axis=1).min())
    best = min(d, key=lambda k: d[k])
    return ("beside primary" if best == "primary" else best), d[best]


def scene_parts(tree_id: int, scene_set: str) -> dict[str, np.ndarray]:
    from drivers.sim.scene_sets import build_scene

    parts: dict[str, list[np.ndarray]] = {}
    for part in build_scene(tree_id, scene_set=scene_set).parts:
        if part.kind in ("tree", "ground"):
            continue
        name = part.name if part.kind in ("leaves", "clutter") else part.kind
        parts.setdefault(name, []).append(np.asarray(part.vertices, float))
    return {k: np.vstack(v) for k, v in parts.items()}


def path_owners(polyline: np.ndarray, truth: dict[str, Any], tol: float = 0.03) -> str:
    """The truth branches a found path runs along, as runs: "b0x2 b4x7 b18x10" (x: off
    all wood by more than tol)."""
    axes = [(b["id"], *axis_samples([b])) for b in truth["branches"]]
    runs: list[list[Any]] = []
    for q in np.asarray(polyline, float):
        ids, dist = zip(*[(i, float((np.linalg.norm(a - q, axis=1) - r).min()))
                          for i, a, r in axes], strict=True)
        k = int(np.argmin(dist))
        label = f"b{ids[k]}" if dist[k] <= tol else "x"
        if runs and runs[-1][0] == label:
            runs[-1][1] += 1
        else:
            runs.append([label, 1])
    return " ".join(f"{a}x{n}" for a, n in runs)


def tree_rows(session: Path, tree_id: int, scene_set: str) -> list[dict[str, Any]]:
    truth = json.loads((session / "ground_truth.json").read_text())
    res = session / "results"
    pruning = json.loads((res / "pruning_points.json").read_text())
    verdict = json.loads((res / "result.json").read_text()).get("outcome", {}).get(
        "verdict_level", "?")
    primaries = [b for b in truth["branches"] if b["kind"] == "primary"]
    off = [p for p in pruning["points"]
           if not _on_true_primary(np.asarray(p["position"], float), primaries)]
    if not off:
        return []
    parts = scene_parts(tree_id, scene_set)
    matches = _primary_matches(primaries, pruning, 0.04)
    rows = []
    for p in off:
        branch = next(b for b in pruning["branches"] if b["id"] == p["branch_id"])
        label, dist = classify_cut(np.asarray(p["position"], float), truth, parts)
        rows.append({"tree": tree_id, "verdict": verdict, "point": p["id"],
                     "branch": p["branch_id"], "matched": p["branch_id"] in matches,
                     "length": branch["length"], "on": label, "distance": dist,
                     "flags": list(p.get("flags", [])),
                     "path": path_owners(np.asarray(branch["polyline"]), truth)})
    return rows


def main() -> None:
    scene_set, sessions = processed_sessions(__doc__.splitlines()[0], "pruning_points.json")
    rows: list[dict[str, Any]] = []
    for tree_id, session in sessions:
        rows += tree_rows(session, tree_id, scene_set)
    for r in rows:
        print(f"tree {r['tree']:3d} {r['verdict']:5} point {r['point']} branch {r['branch']} "
              f"{'matched' if r['matched'] else 'false  '} {r['length']:.2f} m on "
              f"{r['on']} ({r['distance'] * 100:.1f} cm) flags "
              f"{','.join(r['flags']) or '-'}; path {r['path']}")
    print("\nby what the cut sits on:", dict(Counter(r["on"] for r in rows).most_common()))
    print(f"off-primary cuts: {len(rows)}; on a matched primary's path: "
          f"{sum(r['matched'] for r in rows)}; unflagged: {sum(not r['flags'] for r in rows)}; "
          "unflagged under an OK verdict: "
          f"{sum(not r['flags'] and r['verdict'] == 'ok' for r in rows)}")


if __name__ == "__main__":
    main()
