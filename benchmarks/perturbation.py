"""How much the cuts move when the cloud changes a little: the analysis stages' stability.

    .venv/bin/python -m benchmarks.perturbation --sessions DIR [--set hard|standard]
        [--first K] [--trees N] [--perturb drop:0.01,tilt:3,yaw:3,jitter:0.0015]

Reads the registered, cleaned cloud (results/merged.ply) and the resolved configuration
that `benchmarks/pruning.py --sessions DIR` left in each session, and runs the analysis
(`pipeline.tree_analysis.analyse_tree`, after the early thinning, as `station process`
does) on it as it is and on each perturbed copy:
- `drop:F`: a seeded random fraction F of the points removed (another scan of the same
  tree sees a slightly different sample of it);
- `tilt:DEG`: the cloud turned DEG degrees about the x axis (a platform not levelled:
  the station's z is the platform's axis), the results turned back;
- `yaw:DEG`: turned about the vertical axis (a control: nothing in the analysis depends
  on the azimuth, so it must change nothing);
- `jitter:M`: seeded Gaussian noise of M metres (standard deviation, each axis) added to
  every point (another scan's depth noise: the simulated Kinect's is 1.375 mm at 2 m
  before the burst's median, docs/simulator.md; not in the default list).
Each run's pruning points are scored against the simulator's truth as the pruning
benchmark scores them (on a true primary; along-branch error of matched points; an
off-primary cut counts as 50 cm). Printed per perturbation: cuts, on a true primary,
along-branch median, how many are over 5 and 10 cm, the unflagged maximum and the
unflagged cuts over 10 cm. The rules were developed on the unperturbed clouds, so the
perturbed figures are the fairer estimate of a new scene's. No pass-through box is
given (tips at its faces are not flagged), the same for every run. The views' depth
pictures are (pipeline.image_edge: tips at a picture's edge are flagged): each view's
cloud (results/view_*.ply) and registration (results/registration.json) with the
session's camera, turned with the cloud by a tilt or yaw; a drop or jitter leaves them.
Benchmark-side only: processing never sees the truth.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from benchmarks.sim_sessions import add_session_arguments, sessions_from_args
from benchmarks.truth_metrics import cut_records
from pipeline.image_edge import ViewPicture, view_picture
from pipeline.tree_analysis import analyse_tree
from station.calibration_usage import resolve_camera_params, resolve_view0_pose
from station.cloud_reader import read_cloud
from station.config import StationConfig, config_from_dict
from station.processing import _thin_early
from station.result_writer import pruning_records
from station.session_loader import load_session
from station.session_manifest import camera_serial, view_label

OFF_PRIMARY_ERROR = 0.5  # m: an off-primary cut scores as this along-branch error


@dataclass(frozen=True)
class Perturbation:
    kind: str  # none | drop | tilt | yaw | jitter
    value: float

    @property
    def name(self) -> str:
        return "as kept" if self.kind == "none" else f"{self.kind} {self.value:g}"

    def apply(self, points: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """The perturbed cloud and the rotation that takes its results back."""
        if self.kind == "drop":
            keep = np.random.default_rng(seed).random(len(points)) >= self.value
            return points[keep], np.eye(3)
        if self.kind == "jitter":
            noise = np.random.default_rng(seed).normal(0.0, self.value, points.shape)
            return points + noise, np.eye(3)
        if self.kind in ("tilt", "yaw"):
            a = math.radians(self.value)
            c, s = math.cos(a), math.sin(a)
            rot = (np.array([[1, 0, 0], [0, c, -s], [0, s, c]]) if self.kind == "tilt"
                   else np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]))
            return points @ rot.T, rot
        return points, np.eye(3)


def parse_perturbations(text: str) -> list[Perturbation]:
    out = [Perturbation("none", 0.0)]
    for item in filter(None, (t.strip() for t in text.split(","))):
        kind, _, value = item.partition(":")
        if kind not in ("drop", "tilt", "yaw", "jitter") or not value:
            raise SystemExit(f"--perturb: {item!r} is not drop:F, tilt:DEG, yaw:DEG or "
                             "jitter:M")
        out.append(Perturbation(kind, float(value)))
    return out


def session_pictures(session: Path, cfg: StationConfig) -> tuple[ViewPicture, ...]:
    """The views' depth pictures as `station process` placed them for this session."""
    results = session / "results"
    loaded = load_session(session, verify_checksums=False)
    serial = camera_serial(loaded.manifest)
    pose, _ = resolve_view0_pose(cfg, serial)
    params, _, _ = resolve_camera_params(cfg, serial, loaded.camera_params())
    transforms = json.loads((results / "registration.json").read_text())["transforms"]
    pictures = []
    for key, transform in sorted(transforms.items(), key=lambda kv: float(kv[0])):
        label = view_label(float(key))
        points, _ = read_cloud(results / f"view_{label}.ply")
        pictures.append(view_picture(label, pose, np.asarray(transform, float), params.ir,
                                     points))
    return tuple(pictures)


def _turned(picture: ViewPicture, rot: np.ndarray) -> ViewPicture:
    """The picture of the cloud turned by `rot` (3x3): its camera turned with it."""
    back = np.eye(4)
    back[:3, :3] = rot.T
    return replace(picture, station_to_camera=picture.station_to_camera @ back,
                   points=picture.points @ rot.T)


def scored_cuts(points: np.ndarray, cfg: StationConfig, truth: dict, perturbation: Perturbation,
                seed: int, pictures: tuple[ViewPicture, ...] = ()) -> list[tuple[float, bool]]:
    """(along-branch error, flagged) of each pruning point of one analysis."""
    cloud, rot = perturbation.apply(points, seed)
    turned = tuple(_turned(p, rot) for p in pictures)
    tree = analyse_tree(cloud, cfg.skeleton, cfg.analysis, cfg.model, cfg.mesh, cfg.likeness,
                        None, cfg.processing.seed, 1, turned)
    pruning_points, branches = pruning_records(tree)
    for p in pruning_points:
        p["position"] = list(np.asarray(p["position"], float) @ rot)
    for b in branches:
        b["polyline"] = [list(np.asarray(q, float) @ rot) for q in b["polyline"]]
    records = cut_records(truth, {"points": pruning_points, "branches": branches})
    return [(r.along_error if r.on_primary and r.along_error is not None else OFF_PRIMARY_ERROR,
             r.flagged) for r in records]


def summary(name: str, cuts: list[tuple[float, bool]]) -> str:
    err = np.array([e for e, _ in cuts])
    unflagged = np.array([e for e, f in cuts if not f])
    on = int(np.sum(err < OFF_PRIMARY_ERROR))
    return (f"{name:12s} cuts {len(err):4d}  on a true primary {on:4d}  along median "
            f"{np.median(err) * 100:4.1f} cm  > 5 cm {int(np.sum(err > 0.05)):3d}  > 10 cm "
            f"{int(np.sum(err > 0.10)):3d}  unflagged max "
            f"{(unflagged.max() if unflagged.size else 0.0) * 100:5.1f} cm  unflagged > 10 cm "
            f"{int(np.sum(unflagged > 0.10)):3d}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_session_arguments(parser)
    parser.add_argument("--perturb", default="drop:0.01,tilt:3,yaw:3")
    args = parser.parse_args()
    perturbations = parse_perturbations(args.perturb)
    totals: dict[str, list[tuple[float, bool]]] = {p.name: [] for p in perturbations}
    for tree_id, session in sessions_from_args(args, "merged.ply"):
        results = session / "results"
        cfg = config_from_dict(json.loads((results / "result.json").read_text())["config"])
        truth = json.loads((session / "ground_truth.json").read_text())
        points, colors = read_cloud(results / "merged.ply")
        points, _ = _thin_early(points, colors, cfg, [])
        pictures = session_pictures(session, cfg)
        row = []
        for p in perturbations:
            cuts = scored_cuts(points, cfg, truth, p, seed=tree_id, pictures=pictures)
            totals[p.name] += cuts
            worst = max((e for e, _ in cuts), default=0.0)
            unflagged = sum(1 for e, f in cuts if e > 0.10 and not f)
            row.append(f"{p.name} {len(cuts)} cuts, worst {worst * 100:.1f} cm"
                       + (f" ({unflagged} unflagged > 10 cm)" if unflagged else ""))
        print(f"tree {tree_id:3d}: " + " | ".join(row), flush=True)
    print()
    for name, cuts in totals.items():
        print(summary(name, cuts))


if __name__ == "__main__":
    main()
