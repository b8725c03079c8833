"""Two-view (or more) reconstruction: depth bursts -> cleaned, registered tree cloud.

Per view: fuse the burst, undistort, back-project and colour (view_cloud), map through
the view-0 camera pose, clean (pass-through box, ground, SOR) with the target balls still
in; the views are independent there (each seeded on its own), so with `threads` > 1
they run at once (numpy and the KD-trees release the GIL; the results are the same).
Each view other than the reference (0 deg) is registered to it (balls, fine stage kept
only where it helps, platform fallback), its k-NN queries on `threads` threads. The
balls and their stands are then cut out of each view and the views merged in the
station frame. Pure computation.
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from geometry.kinect_params import CameraParams
from geometry.pinhole_color import PinholeColor
from pipeline.burst_fusion import FusionConfig
from pipeline.cleaning import CleaningConfig, clean_view, target_mask
from pipeline.errors import ReconstructionError
from pipeline.image_edge import ViewPicture, view_picture
from pipeline.registration import RegistrationConfig, RegistrationResult, register_two_views
from pipeline.view_cloud import build_view_cloud, prepare_camera


@dataclass(frozen=True)
class ViewInput:
    label: str  # "000", "180"
    angle_rad: float  # commanded platform angle
    depth_frames_mm: np.ndarray  # (F, 424, 512) float32, normalised frames
    color_bgr: np.ndarray  # (1080, 1920, 3) uint8


@dataclass(frozen=True)
class ReconstructedView:
    label: str
    points: np.ndarray  # (N, 3) cleaned tree points of this view, station frame
    colors: np.ndarray  # (N, 3) uint8 RGB
    transform: np.ndarray  # 4x4 taking the nominal-pose cloud into the station frame
    counts: dict[str, int]  # points after each step


@dataclass
class Reconstruction:
    views: dict[str, ReconstructedView]
    points: np.ndarray  # merged tree cloud, station frame
    colors: np.ndarray
    registrations: dict[str, RegistrationResult]  # per non-reference view
    timings_s: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    # Each view's depth picture, placed as registered: where the camera saw to
    pictures: tuple[ViewPicture, ...] = ()


REFERENCE_LABEL = "000"


def reconstruct(
    views: list[ViewInput],
    params: CameraParams,
    view0_pose: np.ndarray,
    ball_radius: float,
    fusion: FusionConfig,
    cleaning: CleaningConfig,
    registration: RegistrationConfig,
    seed: int = 0,
    color_model: PinholeColor | None = None,
    threads: int = 1,
) -> Reconstruction:
    timings: dict[str, float] = {}

    def tick(name: str, t0: float) -> float:
        now = time.perf_counter()
        timings[name] = timings.get(name, 0.0) + now - t0
        return now

    by_label = {v.label: v for v in views}
    if REFERENCE_LABEL not in by_label:
        raise ReconstructionError(
            f"no view at 0 deg among {sorted(by_label)}: the 0 deg view is the reference"
        )

    def one_view(view: ViewInput) -> tuple[np.ndarray, np.ndarray, dict[str, int],
                                           dict[str, float]]:
        t0 = time.perf_counter()
        # NaN / inf depths are no data: the burst fusion drops them.
        vc = build_view_cloud(view.depth_frames_mm, view.color_bgr, params, fusion,
                              view0_pose, fusion.undistortion, color_model)
        t1 = time.perf_counter()
        if len(vc) == 0:
            raise ReconstructionError(
                f"view {view.label} has no valid depth in any frame: nothing in 0.5-4.5 m, "
                "or the camera was covered"
            )
        cr = clean_view(vc.points, vc.colors, cleaning, seed=seed)
        spent = {"view_cloud": t1 - t0, "cleaning": time.perf_counter() - t1}
        kept = cr.kept_indices
        counts = {"valid_depth": len(vc), "after_cleaning": int(kept.size), **{
            f"removed_{k}": v for k, v in cr.removed.items()}}
        if kept.size < 100:
            box = f"{list(cleaning.box_min)} - {list(cleaning.box_max)}"
            raise ReconstructionError(
                f"view {view.label} keeps only {kept.size} points inside the pass-through box "
                f"{box} m: is the tree on the platform axis? (cleaning.box_min/box_max)"
            )
        return vc.points[kept], vc.colors[kept], counts, spent

    if threads > 1 and len(views) > 1:
        prepare_camera(params, fusion.undistortion)  # the per-camera tables, computed once
        with ThreadPoolExecutor(max_workers=min(threads, len(views))) as pool:
            done = list(pool.map(one_view, views))  # the first view's error first, as in turn
    else:
        done = [one_view(view) for view in views]
    clouds: dict[str, tuple[np.ndarray, np.ndarray, dict[str, int]]] = {}
    for view, (points, colors, counts, spent) in zip(views, done, strict=True):
        clouds[view.label] = (points, colors, counts)
        for name, seconds in spent.items():  # each view's own time, summed over the views
            timings[name] = timings.get(name, 0.0) + seconds

    ref_points = clouds[REFERENCE_LABEL][0]
    transforms = {REFERENCE_LABEL: np.eye(4)}
    centres: dict[str, np.ndarray] = {}
    registrations: dict[str, RegistrationResult] = {}
    notes: list[str] = []
    camera = view0_pose[:3, 3]
    t = time.perf_counter()
    for view in views:
        if view.label == REFERENCE_LABEL:
            continue
        res = register_two_views(
            ref_points, clouds[view.label][0], ball_radius, view.angle_rad, registration,
            seed, camera_position=camera, workers=threads,
        )
        registrations[view.label] = res
        transforms[view.label] = res.transform
        centres.setdefault(REFERENCE_LABEL, np.array([b.centre for b in res.balls_view0]))
        centres[view.label] = np.array([b.centre for b in res.balls_view180])
        notes += [f"view {view.label}: {n}" for n in res.notes]
    t = tick("registration", t)

    out: dict[str, ReconstructedView] = {}
    for view in views:
        pts, cols, counts = clouds[view.label]
        c = centres.get(view.label, np.empty((0, 3))).reshape(-1, 3)
        if c.shape[0]:
            keep = ~target_mask(pts, c, ball_radius, cleaning.target_margin,
                                cleaning.stand_radius, 0.0)
            pts, cols = pts[keep], cols[keep]
        counts = {**counts, "tree_points": int(pts.shape[0])}
        tr = transforms[view.label]
        out[view.label] = ReconstructedView(
            view.label, pts @ tr[:3, :3].T + tr[:3, 3], cols, tr, counts)
    merged = np.concatenate([v.points for v in out.values()])
    merged_colors = np.concatenate([v.colors for v in out.values()])
    tick("merge", t)
    pictures = tuple(view_picture(label, view0_pose, v.transform, params.ir, v.points)
                     for label, v in out.items())
    return Reconstruction(out, merged, merged_colors, registrations, timings, notes, pictures)
