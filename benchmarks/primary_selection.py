"""Primary selection rules at forks, against the simulator's truth.

    .venv/bin/python -m benchmarks.primary_selection [--set standard|hard] [--trees 8]
        [--sessions DIR]

Each simulated session is processed once (`station process`); its merged cloud's
skeleton is then analysed with every `analysis.primary_selection` rule (and a few turn
weights), and each result is scored as in benchmarks/pruning.py: primary precision and
recall, pruning points on a true primary, along-branch error of the cut, and how many
cuts carry the fork_ambiguous flag. In-process figures (the skeleton is grown once).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import tempfile  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import open3d as o3d  # noqa: E402

from benchmarks.sim_sessions import sessions_for  # noqa: E402
from benchmarks.truth_metrics import score_tree  # noqa: E402
from pipeline.skeleton_analysis import AnalysisConfig, analyse_skeleton  # noqa: E402
from pipeline.space_colonization import grow_skeleton  # noqa: E402
from station.config import load_config  # noqa: E402
from station.processing import process_session  # noqa: E402

RULES: dict[str, dict[str, object]] = {
    "longest": {"primary_selection": "longest"},
    "scored": {"primary_selection": "scored"},
    "continuation w=0.5": {"primary_selection": "continuation", "continuation_turn_weight": 0.5},
    "continuation w=1": {"primary_selection": "continuation", "continuation_turn_weight": 1.0},
    "continuation w=2": {"primary_selection": "continuation", "continuation_turn_weight": 2.0},
}


def _records(structure: object) -> tuple[dict, dict]:
    st = structure
    skeleton = {"nodes": [], "parent": []}
    pruning = {
        "points": [{"branch_id": p.branch_id, "position": p.position.tolist(),
                    "ambiguous": bool(st.branches[p.branch_id].ambiguous_forks)}
                   for p in st.pruning_points],
        "branches": [{"id": b.id, "kind": b.kind, "polyline": b.polyline.tolist()}
                     for b in st.branches],
    }
    return skeleton, pruning


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trees", type=int, default=8)
    parser.add_argument("--first", type=int, default=1)
    parser.add_argument("--sessions", type=Path, default=None)
    parser.add_argument("--set", dest="scene_set", choices=("standard", "hard"),
                        default="standard")
    args = parser.parse_args()
    ids = list(range(args.first, args.first + args.trees))
    cfg = load_config()
    totals: dict[str, list] = {name: [] for name in RULES}
    with tempfile.TemporaryDirectory() as tmp:
        root = args.sessions or Path(tmp)
        for session in sessions_for(ids, root, frames=4, scene_set=args.scene_set).values():
            process_session(session, overrides=["calibration.use=false"])
            res = session / "results"
            points = np.asarray(o3d.io.read_point_cloud(str(res / "merged.ply")).points)
            skel = grow_skeleton(points, cfg.skeleton)
            truth = json.loads((session / "ground_truth.json").read_text())
            skel_rec = json.loads((res / "skeleton.json").read_text())
            for name, fields in RULES.items():
                st = analyse_skeleton(skel, replace(AnalysisConfig(), **fields))
                _, pruning = _records(st)
                score = score_tree(truth, skel_rec, pruning)
                ambiguous = sum(p["ambiguous"] for p in pruning["points"])
                totals[name].append((score, ambiguous))
    print(f"{'rule':22s} {'prec':>6} {'recall':>6} {'on':>7} {'along med':>9} "
          f"{'max':>6} {'>5cm':>4} {'ambig':>5}")
    for name, rows in totals.items():
        found = sum(r.found_primaries for r, _ in rows)
        true = sum(r.true_primaries for r, _ in rows)
        matched = sum(r.matched_primaries for r, _ in rows)
        on = sum(r.pruning_on_primary for r, _ in rows)
        pts = sum(r.pruning_points for r, _ in rows)
        along = [e for r, _ in rows for e in r.along_errors]
        amb = sum(a for _, a in rows)
        print(f"{name:22s} {matched / max(found, 1):6.1%} {matched / max(true, 1):6.1%} "
              f"{on:>3}/{pts:<3} {statistics.median(along) * 100:8.2f}c "
              f"{max(along) * 100:5.1f}c {sum(e > 0.05 for e in along):4d} {amb:5d}")


if __name__ == "__main__":
    main()
