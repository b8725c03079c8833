"""Two-view reconstruction against the simulator's true platform transforms.

    .venv/bin/python -m benchmarks.reconstruction [--trees 20] [--sessions DIR]
        [--fallback] [--set standard|hard]

--fallback also registers every tree with the balls ignored (registration.use_balls =
false), so the platform fallback's refinement is measured over the same trees.

Per tree: the registration method, the mean and max displacement (cm) of the tree's
points between the estimated and the true transform, the ball-centre residual, and the
time of each stage. Targets (issue 3): mean <= 0.3 cm and max <= 0.5 cm over 20 trees
(issue 8: mean <= 0.1 cm, max <= 0.3 cm, fallback cases included);
reconstruction <= 0.5 s per session on one core (this script pins BLAS/OpenMP to one
thread). The paper reports mean 0.66 cm, max 0.91 cm on 15 real trees.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import statistics  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from benchmarks.sim_sessions import sessions_for  # noqa: E402
from benchmarks.truth_metrics import registration_error  # noqa: E402
from geometry.station_pose import view0_camera_pose  # noqa: E402
from pipeline.reconstruction import ViewInput, reconstruct  # noqa: E402
from pipeline.registration import RegistrationResult  # noqa: E402
from station.config import capture_part, load_config  # noqa: E402
from station.session_loader import load_session  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trees", type=int, default=20)
    parser.add_argument("--first", type=int, default=1)
    parser.add_argument("--sessions", type=Path, default=None)
    parser.add_argument("--set", dest="scene_set", choices=("standard", "hard"),
                        default="standard", help="the simulator's scene set (sim.scene_set)")
    parser.add_argument("--fallback", action="store_true",
                        help="also register with the balls ignored (forced fallback)")
    args = parser.parse_args()
    ids = list(range(args.first, args.first + args.trees))
    means, maxes, times, loads = [], [], [], []
    fb_means: list[float] = []
    fb_maxes: list[float] = []
    fb_times: list[float] = []
    fb_by_confidence: dict[str, list[tuple[float, float, float]]] = {}
    fb_ok_limit: list[float] = []  # processing.max_registration_error_ok per tree
    fallbacks: list[str] = []
    by_placement: dict[str, list[tuple[float, float]]] = {}
    by_path: dict[str, list[tuple[float, float]]] = {}
    stage_times: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        sessions = sessions_for(ids, args.sessions or Path(tmp), scene_set=args.scene_set)
        print(f"{'tree':>4} {'method':>12} {'mean cm':>8} {'max cm':>7} {'ball mm':>8} "
              f"{'recon s':>8}")
        for tree_id, path in sessions.items():
            t = time.perf_counter()
            session = load_session(path, verify_checksums=False)
            cfg = load_config(base=capture_part(session.manifest["config"]))
            views = []
            for label in sorted(session.accepted_views):
                vf = session.read_view(label)
                views.append(ViewInput(label, math.radians(vf.angle_deg), vf.depth_mm,
                                       vf.color_bgr))
            loads.append(time.perf_counter() - t)
            pose = view0_camera_pose(cfg.rig.camera_position_m,
                                     math.radians(cfg.rig.camera_pitch_deg))
            t = time.perf_counter()
            rec = reconstruct(views, session.camera_params(), pose, cfg.targets.ball_radius,
                              cfg.fusion, cfg.cleaning, cfg.registration,
                              seed=cfg.processing.seed)
            times.append(time.perf_counter() - t)
            for k, v in rec.timings_s.items():
                stage_times.setdefault(k, []).append(v)
            truth = json.loads((path / "ground_truth.json").read_text())
            for label, reg in rec.registrations.items():
                true = np.array(truth["views"][label]["transform"])
                mean, worst = registration_error(reg.transform, true, rec.views[label].points)
                means.append(mean)
                maxes.append(worst)
                placement = truth.get("categories", {}).get("placement", "standard")
                by_placement.setdefault(placement, []).append((mean, worst))
                by_path.setdefault(reg.path, []).append((mean, worst))
                if reg.fallback_reason:
                    fallbacks.append(f"tree {tree_id} ({placement}): {reg.fallback_reason}")
                ball = max(reg.ball_residuals) * 1000 if len(reg.ball_residuals) else float("nan")
                print(f"{tree_id:4d} {reg.method:>16} {mean * 100:8.3f} {worst * 100:7.3f} "
                      f"{ball:8.2f} {times[-1]:8.3f}  {_accuracy(reg)}")
            if args.fallback:
                forced = dataclasses.replace(cfg.registration, use_balls=False)
                t = time.perf_counter()
                fb = reconstruct(views, session.camera_params(), pose, cfg.targets.ball_radius,
                                 cfg.fusion, cfg.cleaning, forced, seed=cfg.processing.seed)
                fb_times.append(fb.timings_s.get("registration", time.perf_counter() - t))
                for label, reg in fb.registrations.items():
                    true = np.array(truth["views"][label]["transform"])
                    mean, worst = registration_error(reg.transform, true, fb.views[label].points)
                    fb_means.append(mean)
                    fb_maxes.append(worst)
                    ref = reg.refinement
                    fb_ok_limit.append(cfg.processing.max_registration_error_ok)
                    fb_by_confidence.setdefault(
                        "not refined" if ref is None or not ref.used else ref.confidence, []
                    ).append((mean, worst, float("nan") if ref is None else ref.estimated_error))
                    print(f"{tree_id:4d} {reg.method:>16} {mean * 100:8.3f} {worst * 100:7.3f} "
                          f"{'':>8} {fb_times[-1]:8.3f}  (balls ignored) {_refinement(reg)}")
    print(f"\nover {len(means)} registered views of {len(ids)} trees:")
    print(f"  registration error mean of means {statistics.mean(means) * 100:.3f} cm, "
          f"worst mean {max(means) * 100:.3f} cm (target <= 0.3 cm)")
    for placement, errs in sorted(by_placement.items()):
        print(f"  ball placement {placement}: {len(errs)} views, error mean of means "
              f"{statistics.mean(e[0] for e in errs) * 100:.3f} cm, max "
              f"{max(e[1] for e in errs) * 100:.3f} cm")
    for path, errs in sorted(by_path.items()):
        print(f"  path {path}: {len(errs)} views, error mean of means "
              f"{statistics.mean(e[0] for e in errs) * 100:.3f} cm, max "
              f"{max(e[1] for e in errs) * 100:.3f} cm")
    print(f"  fell back to the platform in {len(fallbacks)} of {len(means)} views"
          + "".join(f"\n    {f}" for f in fallbacks))
    print(f"  registration error max {max(maxes) * 100:.3f} cm (target <= 0.5 cm; issue 8: "
          "mean <= 0.1 cm, max <= 0.3 cm)")
    if fb_means:
        print(f"  forced fallback (balls ignored), {len(fb_means)} views: error mean of means "
              f"{statistics.mean(fb_means) * 100:.3f} cm, worst mean {max(fb_means) * 100:.3f} "
              f"cm, max {max(fb_maxes) * 100:.3f} cm (target <= 0.2 cm); registration stage "
              f"median {statistics.median(fb_times):.3f} s")
    for confidence, rows in sorted(fb_by_confidence.items()):
        estimated = [(m, e) for m, _, e in rows if math.isfinite(e)]
        within = (f"; mean within 2x its estimated error in {sum(m <= 2 * e for m, e in estimated)}"
                  f" of {len(estimated)}" if estimated else "")
        print(f"    refinement {confidence}: {len(rows)} views, error mean of means "
              f"{statistics.mean(r[0] for r in rows) * 100:.3f} cm, max "
              f"{max(r[1] for r in rows) * 100:.3f} cm{within}")
    if fb_means:
        _print_promise(fb_by_confidence, fb_ok_limit[0])
    print("  stage time per session (median, s): " + ", ".join(
        f"{k} {statistics.median(v):.3f}" for k, v in stage_times.items()))
    print(f"  reconstruction median {statistics.median(times):.3f} s, max {max(times):.3f} s "
          f"(target <= 0.5 s, one core); session loading median {statistics.median(loads):.3f} s")


def _print_promise(by_confidence: dict[str, list[tuple[float, float, float]]],
                   limit: float) -> None:
    """Would the fallback's own error figure have let a verdict say OK, and was it right:
    an estimated error under `limit` must mean a true max error under it too."""
    rows = [r for v in by_confidence.values() for r in v]
    ok = [(worst, est) for _, worst, est in rows if math.isfinite(est) and est <= limit]
    under = sum(math.isfinite(est) and est < worst for _, worst, est in rows)
    over = [(worst, est) for _, worst, est in rows if worst > limit]
    print(f"    estimated error under the {limit * 1000:.1f} mm CHECK limit (would be OK) in "
          f"{len(ok)} of {len(rows)} views, of which {sum(w > limit for w, _ in ok)} exceed it "
          f"in truth (must be 0); estimated error below the true max error in {under} views; "
          f"{len(over)} views over the limit in truth, estimated "
          + ("-" if not over else f"{min(e for _, e in over) * 1000:.2f}-"
             f"{max(e for _, e in over) * 1000:.2f} mm"))


def _accuracy(reg: RegistrationResult) -> str:
    """The registration's own accuracy figure, as the result names it."""
    if reg.leave_one_out_errors.size:
        return f"{len(reg.ball_pairs)} balls, LOO max {reg.leave_one_out_max * 1000:.2f} mm"
    if reg.path in ("two balls + axis", "balls + axis"):
        return f"{reg.path}, estimated error {reg.estimated_error * 1000:.2f} mm"
    if len(reg.ball_pairs):
        return f"3 balls, triangle misfit {reg.triangle_misfit * 1000:.2f} mm"
    return f"fallback: {reg.fallback_reason}"


def _refinement(reg: RegistrationResult) -> str:
    r = reg.refinement
    return "no refinement" if r is None else r.reason


if __name__ == "__main__":
    main()
