"""Registration, skeleton, primaries and pruning points against the simulator's truth.

    .venv/bin/python -m benchmarks.pruning [--set standard|hard] [--trees N] [--first ID]
        [--jobs J] [--sessions DIR] [--form configured|orchard] [--override KEY=VALUE ...]

Each tree is scanned on the simulated station (`sim.scene_set`), processed with
`station.processing.process_session` (the function `station process` runs; its time is
in-process, without the interpreter start) and scored against ground_truth.json. Printed
per category of the scene (placement, occlusion, age, form; the standard set is one
category each) and overall:

- registration error of every non-reference view (mean and max displacement of the
  view's points between the estimated and the true transform, cm) and how many views
  fell back from the balls;
- primary precision / recall (a found primary matches the true one 60 % of its polyline
  follows within 4 cm); pruning points on a true primary (within its radius + 1 cm);
  along-branch error of matched pruning points against the true 2/3 point (median/max;
  also over the points without `flags`, when the results carry them); cuts more than
  10 cm from every true cut point in trees whose verdict is OK;
- skeleton completeness (share of the seen wood, the cloud's points within 1.5 cm of the
  true wood surface, that the skeleton passes within 3 cm of the axis of) and precision
  (share of the skeleton within 3 cm of the true wood surface);
- verdict counts and the median processing time.

--form orchard processes each tree with `analysis.form` set to its scene's training form,
as the operator of that orchard configures it (open-center, central-leader: a setting of
the orchard, not a measurement of the tree); the default, --form configured, leaves the
station's default (open-center) for every tree.

--sessions DIR keeps the sessions (DIR/tree-NNNN for the standard set, DIR/hard/...)
and reuses them on the next run, so an interrupted run resumes. --jobs runs trees in
parallel processes. Each process is single-threaded (OMP_NUM_THREADS=1).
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
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from benchmarks.sim_sessions import SET_SIZES  # noqa: E402

CATEGORIES = ("placement", "occlusion", "age", "form")
EXTRAS = ("lean", "dead_leaves", "clutter", "post")  # printed after the categories
OFF_CUT_M = 0.10


def evaluate_tree(tree_id: int, scene_set: str, root: Path, frames: int,
                  form: str = "configured", extra: tuple[str, ...] = ()) -> dict[str, Any]:
    """Scan (or reuse), process and score one tree; a JSON-ready row."""
    from benchmarks.sim_sessions import session_for
    from benchmarks.truth_metrics import (
        cut_records,
        primary_recall_over_rule,
        score_tree,
        wood_score,
    )
    from station.processing import process_session

    session = session_for(tree_id, root, frames, scene_set)
    truth = json.loads((session / "ground_truth.json").read_text())
    categories = dict(truth.get("categories", {}))
    # The trellis post is the clutter item that matters most: its own row in the report.
    categories["post"] = any(c.get("kind") == "post" for c in truth.get("clutter", []))
    row: dict[str, Any] = {"tree": tree_id, "categories": categories}
    t = time.perf_counter()
    try:
        overrides = ["calibration.use=false"]
        if form == "orchard" and truth.get("form"):
            overrides.append(f"analysis.form={str(truth['form']).replace('_', '-')}")
        overrides.extend(extra)
        outcome = process_session(session, overrides=overrides)
    except Exception as exc:  # a benchmark records the failure and goes on
        row.update(verdict="error", error=f"{type(exc).__name__}: {exc}",
                   time_s=time.perf_counter() - t)
        return row
    row["time_s"] = time.perf_counter() - t
    res = session / "results"
    result = json.loads((res / "result.json").read_text())
    row["verdict"] = result.get("outcome", {}).get("verdict_level", "?")
    skeleton = json.loads((res / "skeleton.json").read_text())
    pruning = json.loads((res / "pruning_points.json").read_text())
    score = score_tree(truth, skeleton, pruning)
    row.update(true_primaries=score.true_primaries, found_primaries=score.found_primaries,
               matched_primaries=score.matched_primaries,
               skeleton_mean_distance=score.skeleton_mean_distance,
               axis_coverage=score.axis_coverage)
    row["true_primaries_50"], row["matched_primaries_50"] = primary_recall_over_rule(
        truth, pruning)
    row["cuts"] = [[c.on_primary, c.along_error, c.cut_distance, c.flagged]
                   for c in cut_records(truth, pruning)]
    row["registration"] = _registration_rows(truth, res)
    merged = _read_ply(res / "merged.ply")
    wood = wood_score(truth, merged, skeleton)
    row.update(seen_wood_points=wood.seen_wood_points, completeness=wood.completeness,
               skeleton_precision=wood.precision)
    row["timings_s"] = outcome.timings_s
    return row


def _read_ply(path: Path) -> np.ndarray:
    import open3d as o3d

    if not path.is_file():
        return np.zeros((0, 3))
    return np.asarray(o3d.io.read_point_cloud(str(path)).points, float)


def _registration_rows(truth: dict[str, Any], res: Path) -> list[dict[str, Any]]:
    from benchmarks.truth_metrics import view_registration_error

    reg = json.loads((res / "registration.json").read_text())
    transforms = {float(k): np.asarray(v, float) for k, v in reg.get("transforms", {}).items()}
    methods = {float(k): v for k, v in reg.get("methods", {}).items()}
    rows = []
    for label, view in truth.get("views", {}).items():
        angle = float(label)
        if angle == float(reg.get("reference_view", 0)) or angle not in transforms:
            continue
        pts = _read_ply(res / f"view_{label}.ply")
        mean, worst = view_registration_error(transforms[angle],
                                              np.asarray(view["transform"], float), pts)
        rows.append({"view": label, "method": methods.get(angle, reg.get("method", "?")),
                     "mean": mean, "max": worst})
    return rows


def _median(xs: list[float]) -> float:
    return statistics.median(xs) if xs else float("nan")


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The figures over a group of trees."""
    ok = [r for r in rows if r.get("verdict") != "error"]
    regs = [v for r in ok for v in r["registration"]]
    cuts = [c for r in ok for c in r["cuts"]]
    along = [c[1] for c in cuts if c[1] is not None]
    along_clean = [c[1] for c in cuts if c[1] is not None and not c[3]]
    found = sum(r["found_primaries"] for r in ok)
    true = sum(r["true_primaries"] for r in ok)
    matched = sum(r["matched_primaries"] for r in ok)
    verdicts = {k: sum(r.get("verdict") == k for r in rows) for k in ("ok", "check", "fail",
                                                                      "error")}
    return {
        "trees": len(rows),
        "reg_mean_cm": 100 * statistics.mean(v["mean"] for v in regs) if regs else float("nan"),
        "reg_max_cm": 100 * max(v["max"] for v in regs) if regs else float("nan"),
        "fallbacks": sum(v["method"].startswith("platform") for v in regs),
        "views": len(regs),
        "precision": matched / found if found else float("nan"),
        "recall": matched / true if true else float("nan"),
        "recall_50": (sum(r["matched_primaries_50"] for r in ok)
                      / max(1, sum(r["true_primaries_50"] for r in ok))),
        "on_primary": sum(bool(c[0]) for c in cuts), "points": len(cuts),
        "along_med_cm": 100 * _median(along),
        "along_max_cm": 100 * max(along) if along else float("nan"),
        "along_med_unflagged_cm": 100 * _median(along_clean),
        "flagged": sum(bool(c[3]) for c in cuts),
        "off_under_ok": sum(c[2] > OFF_CUT_M for r in ok if r["verdict"] == "ok"
                            for c in r["cuts"]),
        "completeness": statistics.mean(r["completeness"] for r in ok) if ok else float("nan"),
        "skeleton_precision": (statistics.mean(r["skeleton_precision"] for r in ok)
                               if ok else float("nan")),
        "verdicts": verdicts,
        "time_med_s": _median([r["time_s"] for r in rows]),
        "skeleton_mean_mm": (1000 * statistics.mean(r["skeleton_mean_distance"] for r in ok)
                             if ok else float("nan")),
        "axis_coverage": statistics.mean(r["axis_coverage"] for r in ok) if ok else float("nan"),
    }


HEADER = (f"{'group':26} {'n':>3} {'reg cm':>11} {'fb':>5} {'prec':>5} {'rec':>5} "
          f"{'rec50':>5} {'pp on':>7} {'along cm':>11} {'unfl':>5} {'>10@OK':>6} "
          f"{'compl':>5} {'sprec':>5} "
          f"{'ok/chk/fail/err':>15} {'t s':>5}")


def format_row(name: str, s: dict[str, Any]) -> str:
    v = s["verdicts"]
    return (f"{name:26} {s['trees']:3d} {s['reg_mean_cm']:5.2f}/{s['reg_max_cm']:<5.2f} "
            f"{s['fallbacks']:2d}/{s['views']:<2d} {s['precision']:5.0%} {s['recall']:5.0%} "
            f"{s['recall_50']:5.0%} "
            f"{s['on_primary']:3d}/{s['points']:<3d} {s['along_med_cm']:5.1f}/"
            f"{s['along_max_cm']:<5.1f} {s['along_med_unflagged_cm']:5.1f} "
            f"{s['off_under_ok']:6d} {s['completeness']:5.0%} {s['skeleton_precision']:5.0%} "
            f"{v['ok']:3d}/{v['check']:3d}/{v['fail']:3d}/{v['error']:3d} "
            f"{s['time_med_s']:5.2f}")


def print_report(rows: list[dict[str, Any]]) -> None:
    print(HEADER)
    for cat in CATEGORIES + EXTRAS:
        values = sorted({str(r["categories"].get(cat, "?")) for r in rows})
        for value in values:
            group = [r for r in rows if str(r["categories"].get(cat, "?")) == value]
            print(format_row(f"{cat}={value}", summarise(group)))
    overall = summarise(rows)
    print(format_row("overall", overall))
    print("\ncolumns: reg cm = registration error mean/max over the non-reference views; fb ="
          " views that fell back to the platform (two balls + axis is no fallback); prec/rec ="
          " primary precision/recall; rec50 = recall of the true primaries of 50 cm or more"
          " (the 50 cm rule keeps those); pp on ="
          " pruning points on a true primary; along cm = along-branch error median/max of"
          " matched points; unfl = median over points without flags; >10@OK = cuts over 10 cm"
          " from every true cut in OK trees; compl/sprec = skeleton completeness/precision"
          " (3 cm); t s = median in-process `station process` time")
    print(f"flagged pruning points: {overall['flagged']} of {overall['points']}; "
          f"skeleton mean distance {overall['skeleton_mean_mm']:.2f} mm, axis coverage "
          f"within 2 cm {overall['axis_coverage']:.1%}")
    for r in rows:
        if r.get("verdict") == "error":
            print(f"tree {r['tree']}: processing raised {r['error']}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--set", dest="scene_set", choices=("standard", "hard"),
                        default="standard")
    parser.add_argument("--trees", type=int, default=None,
                        help="number of trees (default 30 standard, 50 hard)")
    parser.add_argument("--first", type=int, default=1)
    parser.add_argument("--jobs", type=int, default=1, help="trees in parallel")
    parser.add_argument("--frames", type=int, default=10, help="burst frames per view")
    parser.add_argument("--sessions", type=Path, default=None,
                        help="keep the simulated sessions here (reused on the next run)")
    parser.add_argument("--json", type=Path, default=None, help="also write the rows here")
    parser.add_argument("--form", choices=("configured", "orchard"), default="configured",
                        help="analysis.form: the station default, or each scene's training "
                             "form as its orchard's operator sets it")
    parser.add_argument("--override", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE",
                        help="a processing override for every tree (repeatable), as "
                             "`station process --set`")
    args = parser.parse_args()
    n = args.trees or SET_SIZES[args.scene_set]
    ids = list(range(args.first, args.first + n))
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        root = args.sessions or Path(tmp)
        if args.jobs > 1:
            with ProcessPoolExecutor(args.jobs) as pool:
                rows = list(pool.map(evaluate_tree, ids, [args.scene_set] * n, [root] * n,
                                     [args.frames] * n, [args.form] * n,
                                     [tuple(args.overrides)] * n))
        else:
            rows = [evaluate_tree(i, args.scene_set, root, args.frames, args.form,
                                  tuple(args.overrides)) for i in ids]
    for r in rows:
        regs = " ".join(f"{v['method']}:{v['mean'] * 100:.2f}" for v in r.get("registration", []))
        along = " ".join(f"{c[1] * 100:.1f}" for c in r.get("cuts", []) if c[1] is not None)
        print(f"tree {r['tree']:4d} {r.get('verdict', '?'):6} {regs:18} "
              f"prim {r.get('true_primaries', 0)}/{r.get('found_primaries', 0)}/"
              f"{r.get('matched_primaries', 0)} along {along} "
              f"compl {r.get('completeness', float('nan')):.0%} "
              f"{'/'.join(str(v) for v in r['categories'].values())}")
    print()
    print_report(rows)
    print(f"\n{n} trees ({args.scene_set} set, ids {ids[0]}-{ids[-1]}, form {args.form}) "
          f"scanned/processed/scored in {time.perf_counter() - start:.0f} s with {args.jobs} "
          "job(s)")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
