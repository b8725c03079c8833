"""Two-view reconstruction against the simulator's true platform transforms.

    .venv/bin/python -m benchmarks.reconstruction [--trees 20] [--sessions DIR]

Per tree: the registration method, the mean and max displacement (cm) of the tree's
points between the estimated and the true transform, the ball-centre residual, and the
time of each stage. Targets (issue 3): mean <= 0.3 cm and max <= 0.5 cm over 20 trees;
reconstruction <= 0.5 s per session on one core (this script pins BLAS/OpenMP to one
thread). The paper reports mean 0.66 cm, max 0.91 cm on 15 real trees.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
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
from station.config import capture_part, load_config  # noqa: E402
from station.session_loader import load_session  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trees", type=int, default=20)
    parser.add_argument("--first", type=int, default=1)
    parser.add_argument("--sessions", type=Path, default=None)
    args = parser.parse_args()
    ids = list(range(args.first, args.first + args.trees))
    means, maxes, times, loads = [], [], [], []
    stage_times: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        sessions = sessions_for(ids, args.sessions or Path(tmp))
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
                ball = max(reg.ball_residuals) * 1000 if len(reg.ball_residuals) else float("nan")
                print(f"{tree_id:4d} {reg.method:>12} {mean * 100:8.3f} {worst * 100:7.3f} "
                      f"{ball:8.2f} {times[-1]:8.3f}")
    print(f"\nover {len(means)} registered views of {len(ids)} trees:")
    print(f"  registration error mean of means {statistics.mean(means) * 100:.3f} cm, "
          f"worst mean {max(means) * 100:.3f} cm (target <= 0.3 cm)")
    print(f"  registration error max {max(maxes) * 100:.3f} cm (target <= 0.5 cm)")
    print("  stage time per session (median, s): " + ", ".join(
        f"{k} {statistics.median(v):.3f}" for k, v in stage_times.items()))
    print(f"  reconstruction median {statistics.median(times):.3f} s, max {max(times):.3f} s "
          f"(target <= 0.5 s, one core); session loading median {statistics.median(loads):.3f} s")


if __name__ == "__main__":
    main()
