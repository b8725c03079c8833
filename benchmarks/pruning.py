"""Skeleton, primary branches and pruning points against the simulator's truth.

    .venv/bin/python -m benchmarks.pruning [--trees 30] [--sessions DIR]

Per tree and in aggregate: skeleton mean distance to the true axes, coverage of the true
trunk + primary axes within 2 cm, primary precision/recall, pruning points on a true
primary (within its radius + 1 cm), along-branch error against the true 2/3 point, and
the time of each stage of `station process`. Targets (issue 4): precision and recall
>= 98 %, 100 % of pruning points on a true primary, median along-branch error <= 3 cm,
skeleton mean distance <= 1 cm, whole processing <= 1.5 s per session on one core.
Run with OMP_NUM_THREADS=1 (as the script sets) for one-core figures.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from benchmarks.sim_sessions import sessions_for  # noqa: E402
from benchmarks.truth_metrics import score_tree  # noqa: E402
from station.processing import process_session  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trees", type=int, default=30)
    parser.add_argument("--first", type=int, default=1)
    parser.add_argument("--sessions", type=Path, default=None,
                        help="keep the simulated sessions here (reused on the next run)")
    args = parser.parse_args()
    ids = list(range(args.first, args.first + args.trees))
    with tempfile.TemporaryDirectory() as tmp:
        root = args.sessions or Path(tmp)
        t0 = time.perf_counter()
        sessions = sessions_for(ids, root)
        print(f"{len(sessions)} simulated sessions ready in {time.perf_counter() - t0:.0f} s")
        rows, timings = [], []
        print(f"{'tree':>4} {'skel mm':>7} {'cover':>6} {'prim T/F/M':>10} {'pp on':>6} "
              f"{'along cm':>18} {'time s':>6}")
        for tree_id, session in sessions.items():
            t = time.perf_counter()
            outcome = process_session(session, overrides=["calibration.use=false"])
            elapsed = time.perf_counter() - t
            truth = json.loads((session / "ground_truth.json").read_text())
            res = session / "results"
            score = score_tree(truth, json.loads((res / "skeleton.json").read_text()),
                               json.loads((res / "pruning_points.json").read_text()))
            rows.append(score)
            timings.append({**outcome.timings_s, "total": elapsed})
            along = " ".join(f"{e * 100:.1f}" for e in score.along_errors)
            print(f"{tree_id:4d} {score.skeleton_mean_distance * 1000:7.2f} "
                  f"{score.axis_coverage:6.1%} {score.true_primaries:>4}/{score.found_primaries}"
                  f"/{score.matched_primaries:<3} {score.pruning_on_primary:>2}/"
                  f"{score.pruning_points:<3} {along:>18} {elapsed:6.2f}")
    found = sum(r.found_primaries for r in rows)
    true = sum(r.true_primaries for r in rows)
    matched = sum(r.matched_primaries for r in rows)
    points = sum(r.pruning_points for r in rows)
    on = sum(r.pruning_on_primary for r in rows)
    along = [e for r in rows for e in r.along_errors]
    skel = statistics.mean(r.skeleton_mean_distance for r in rows)
    cover = statistics.mean(r.axis_coverage for r in rows)
    total = statistics.median(t["total"] for t in timings)
    precision = matched / found if found else 0.0
    recall = matched / true if true else 0.0
    print("\naggregate over", len(rows), "trees")
    print(f"  primary precision {precision:.1%}  recall {recall:.1%}  (target >= 98 %)")
    print(f"  pruning points on a true primary {on}/{points} = {on / max(points, 1):.1%} "
          "(target 100 %)")
    if along:
        print(f"  along-branch error median {statistics.median(along) * 100:.2f} cm, "
              f"max {max(along) * 100:.2f} cm (target median <= 3 cm)")
    print(f"  skeleton mean distance {skel * 1000:.2f} mm (target <= 10 mm); "
          f"axis coverage within 2 cm {cover:.1%}")
    stages = sorted({k for t in timings for k in t})
    print("  time per session (median, s):")
    for k in stages:
        print(f"    {k:32s} {statistics.median(t.get(k, 0.0) for t in timings):.3f}")
    print(f"  whole process median {total:.2f} s (target <= 1.5 s on one core)")


if __name__ == "__main__":
    main()
