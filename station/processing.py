"""`station process`: a session (or a cloud from elsewhere) -> the result files.

Loads and validates the session, runs the pipeline (pure), and writes every result into
a fresh directory that replaces the previous results in one rename, so a results
directory is always complete and consistent. Captured data is never modified.
"""

from __future__ import annotations

import contextlib
import math
import shutil
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from fileio.atomic_io import write_json_atomic
from geometry.errors import GeometryError
from pipeline.cleaning import clean_view, voxel_thin
from pipeline.errors import PipelineError
from pipeline.reconstruction import Reconstruction, ViewInput, reconstruct
from pipeline.skeleton_errors import NoTrunkError
from pipeline.tree_analysis import TreeResult, analyse_tree
from pipeline.voxel_thinning import thin_to_voxels
from station import __version__
from station.calibration_usage import resolve_view0_pose
from station.cloud_reader import read_cloud
from station.config import StationConfig, capture_part, load_config
from station.errors import StationError
from station.process_outcome import ProcessOutcome
from station.result_writer import write_reconstruction, write_tree
from station.session_loader import load_session

RESULT_NAME = "result.json"
Progress = Callable[[str], None]


class ProcessingError(StationError):
    """The pipeline could not give a result for this input (the message says why)."""


def _noop(_: str) -> None:
    pass


def process_session(
    session_dir: Path,
    out_dir: Path | None = None,
    config_file: Path | None = None,
    overrides: list[str] | tuple[str, ...] = (),
    progress: Progress = _noop,
) -> ProcessOutcome:
    """Reprocess a captured session: its saved capture configuration (rig, targets...)
    is the base, the processing stages take today's defaults, then the TOML file and the
    overrides (researchers change parameters this way)."""
    t0 = time.perf_counter()
    progress("load session")
    session = load_session(session_dir, verify_checksums=True)
    cfg = load_config(config_file, list(overrides),
                      base=capture_part(session.manifest["config"]))
    labels = sorted(session.accepted_views)
    if not labels:
        raise ProcessingError(f"session {session_dir} has no accepted view to process")
    views = []
    for label in labels:
        vf = session.read_view(label)
        views.append(ViewInput(label, math.radians(vf.angle_deg), vf.depth_mm, vf.color_bgr))
    params = session.camera_params()
    timings = {"load": time.perf_counter() - t0}

    progress("reconstruct")
    serial = (session.manifest.get("devices") or {}).get("camera", {}).get("serial")
    pose, pose_source = resolve_view0_pose(cfg, serial)
    try:
        rec = reconstruct(views, params, pose, cfg.targets.ball_radius, cfg.fusion, cfg.cleaning,
                          cfg.registration, seed=cfg.processing.seed)
    except (PipelineError, GeometryError) as exc:
        raise ProcessingError(f"session {session_dir}: {exc}") from None
    timings.update({f"reconstruction.{k}": v for k, v in rec.timings_s.items()})
    out = Path(out_dir) if out_dir is not None else Path(session_dir) / "results"
    source = {"kind": "session", "path": str(session_dir), "tree_id": session.tree_id,
              "session_status": session.status, "views": labels,
              "calibration": {**pose_source,
                              "camera_params": "session manifest (device factory values)"}}
    return _finish(rec.points, rec.colors, rec, cfg, out, source, session.tree_id, timings,
                   progress)


def process_cloud(
    cloud_file: Path,
    out_dir: Path,
    config_file: Path | None = None,
    overrides: list[str] | tuple[str, ...] = (),
    progress: Progress = _noop,
) -> ProcessOutcome:
    """A tree cloud already in the station frame (z up, metres): cleaning, then the tree."""
    t0 = time.perf_counter()
    cfg = load_config(config_file, list(overrides))
    progress("read cloud")
    points, colors = read_cloud(cloud_file)
    timings = {"load": time.perf_counter() - t0}
    t = time.perf_counter()
    read = len(points)
    notes: list[str] = []
    points, colors = _thin_early(points, colors, cfg, notes)
    if len(points) > cfg.processing.max_points:
        # Bound time and memory before anything costly: thin with a voxel grid.
        points, colors, voxel = _thin(points, colors, cfg.processing.max_points)
        notes.append(f"cloud of {read} points thinned to {len(points)} "
                     f"(voxel {voxel * 1000:.1f} mm)")
    try:
        cleaned = clean_view(points, colors, cfg.cleaning, seed=cfg.processing.seed)
    except (PipelineError, GeometryError) as exc:
        raise ProcessingError(f"cloud {cloud_file}: {exc}") from None
    idx = cleaned.kept_indices
    if colors is None:
        colors = np.full((len(points), 3), 128, np.uint8)
    timings["cleaning"] = time.perf_counter() - t
    source = {"kind": "cloud", "path": str(cloud_file), "points_read": read,
              "points_after_cleaning": int(idx.size)}
    if idx.size < cfg.skeleton.min_points:
        raise ProcessingError(
            f"cloud {cloud_file}: {idx.size} of {read} points remain after cleaning "
            f"(pass-through box, ground, outliers); a tree needs at least "
            f"{cfg.skeleton.min_points} (check cleaning.box_min/box_max: the cloud must be "
            "in the station frame, z up, metres)"
        )
    return _finish(points[idx], colors[idx], None, cfg, Path(out_dir), source, None, timings,
                   progress, notes)


def _finish(
    points: np.ndarray, colors: np.ndarray, rec: Reconstruction | None, cfg: StationConfig,
    out: Path, source: dict[str, Any], tree_id: int | None, timings: dict[str, float],
    progress: Progress, notes: list[str] | None = None,
) -> ProcessOutcome:
    notes = (list(rec.notes) if rec is not None else []) + list(notes or [])
    label = source["path"]
    if rec is not None:
        points, colors = _thin_early(points, colors, cfg, notes)
    if len(points) > cfg.processing.max_points:
        points, colors, voxel = _thin(points, colors, cfg.processing.max_points)
        notes.append(f"cloud thinned to {len(points)} points (voxel {voxel * 1000:.1f} mm)")
    progress("skeleton and model")
    t = time.perf_counter()
    try:
        tree = analyse_tree(points, cfg.skeleton, cfg.analysis, cfg.model, cfg.mesh)
    except NoTrunkError:
        raise ProcessingError(
            f"{label}: no tree found: the skeleton could not grow from the lowest points "
            "(is there a tree in the cloud, upright in the station frame, z up, metres?)"
        ) from None
    except (PipelineError, GeometryError) as exc:
        raise ProcessingError(f"{label}: {exc}") from None
    timings.update({f"tree.{k}": v for k, v in tree.timings_s.items()})
    timings["tree"] = time.perf_counter() - t
    notes += tree.notes
    outcome = _verdict(rec, tree, cfg, label, out, tree_id, notes)
    progress("write results")
    t = time.perf_counter()
    staging = _staging_dir(out)
    try:
        if rec is not None:
            write_reconstruction(staging, rec)
        else:
            from station.ply_io import write_cloud_ply

            write_cloud_ply(staging / "merged.ply", points, colors)
        write_tree(staging, tree)
        _write_report(staging, outcome, points, colors, tree, cfg)
        timings["write"] = time.perf_counter() - t
        outcome.timings_s = {k: round(v, 4) for k, v in timings.items()}
        write_json_atomic(staging / RESULT_NAME, {
            "schema_version": 1, "software": {"name": "jujube-station", "version": __version__},
            "source": source, "outcome": outcome.to_dict(), "config": cfg.to_dict(),
        })
        _replace_dir(staging, out)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return outcome


def _thin_early(points: np.ndarray, colors: np.ndarray | None, cfg: StationConfig,
                notes: list[str]) -> tuple[np.ndarray, np.ndarray | None]:
    """Voxel centroids (processing.thin_voxel) before the O(N log N) steps; see
    pipeline/voxel_thinning.py."""
    if cfg.processing.thin_voxel <= 0.0 or len(points) == 0:
        return points, colors
    try:
        thinned = thin_to_voxels(points, colors, cfg.processing.thin_voxel)
    except PipelineError as exc:
        raise ProcessingError(f"cannot thin the cloud: {exc}") from None
    if 2 * len(thinned.points) < len(points):  # a dense cloud; the Kinect's loses ~1 %
        notes.append(f"{len(points)} points thinned to {len(thinned.points)} voxel centroids "
                     f"({cfg.processing.thin_voxel * 1000:.1f} mm)")
    return thinned.points, thinned.colors


def _thin(points: np.ndarray, colors: np.ndarray | None,
          target: int) -> tuple[np.ndarray, np.ndarray | None, float]:
    """One point per voxel, the voxel grown until about `target` points remain."""
    voxel = 0.002
    for _ in range(20):
        idx = voxel_thin(points, voxel)
        if len(idx) <= target:
            break
        voxel *= 1.1 * (len(idx) / target) ** 0.5  # surface clouds scale with area
    return points[idx], None if colors is None else colors[idx], voxel


def _trunk_lean_deg(tree: TreeResult) -> float | None:
    trunk = tree.structure.branches[0].polyline
    axis = trunk[-1] - trunk[0]
    length = float(np.linalg.norm(axis))
    if length < 0.05:
        return None
    return float(np.degrees(np.arccos(np.clip(axis[2] / length, -1.0, 1.0))))


MAX_TRUNK_LEAN_DEG = 45.0
MIN_HEIGHT_TO_WIDTH = 0.3  # an upright open-center tree is about as tall as it is wide


def _flatness(tree: TreeResult) -> str | None:
    """Why the skeleton does not look like an upright tree, or None."""
    nodes = tree.skeleton.nodes
    height = float(np.ptp(nodes[:, 2]))
    width = float(max(np.ptp(nodes[:, 0]), np.ptp(nodes[:, 1])))
    if width > 0.2 and height < MIN_HEIGHT_TO_WIDTH * width:
        return f"the tree is {height:.2f} m tall but {width:.2f} m across"
    return None


def _verdict(rec: Reconstruction | None, tree: TreeResult, cfg: StationConfig, label: str,
             out: Path, tree_id: int | None, notes: list[str]) -> ProcessOutcome:
    primaries = len(tree.structure.primaries)
    points = len(tree.structure.pruning_points)
    checks: list[str] = []
    method, worst = "none (cloud given)", None
    if rec is not None:
        methods = sorted({r.method for r in rec.registrations.values()})
        method = "+".join(methods) if methods else "single view"
        residuals = [float(x) for r in rec.registrations.values() for x in r.ball_residuals]
        worst = max(residuals) if residuals else None
        if any(m.startswith("platform") for m in methods):
            checks.append("registration fell back to the platform's nominal rotation")
        if worst is not None and worst > cfg.processing.max_ball_residual_ok:
            checks.append(f"ball residual {worst * 1000:.1f} mm is high")
    if tree.root_radius_source == "fallback":
        checks.append("root radius not measured")
    summary = (f"{primaries} primary branch{'es' if primaries != 1 else ''}, "
               f"{points} pruning point{'s' if points != 1 else ''}")
    if rec is not None:
        summary += f"; registration: {method}"
        if worst is not None:
            summary += f" (max ball residual {worst * 1000:.2f} mm)"
    lean = _trunk_lean_deg(tree)
    flat = _flatness(tree)
    if flat is not None:
        level = "fail"
        verdict = f"{flat}: the tree is lying on its side or the cloud is not z-up; {summary}"
    elif lean is not None and lean > MAX_TRUNK_LEAN_DEG:
        level = "fail"
        verdict = (f"the trunk leans {lean:.0f}° from vertical: the tree is lying on its side "
                   f"or the cloud is not z-up; {summary}")
    elif primaries == 0:
        level, verdict = "fail", f"no primary branch found: {summary}"
    else:
        if primaries < cfg.processing.min_primaries_ok:
            checks.append(f"only {primaries} primary branch found")
        level = "check" if checks else "ok"
        verdict = summary + ("; CHECK: " + "; ".join(checks) if checks else "")
    return ProcessOutcome(
        source=label, out_dir=out, tree_id=tree_id, verdict_level=level, verdict=verdict,
        primaries=primaries, pruning_points=points, registration=method,
        max_ball_residual_m=worst, notes=notes,
    )


def _write_report(out: Path, outcome: ProcessOutcome, points: np.ndarray, colors: np.ndarray,
                  tree: TreeResult, cfg: StationConfig) -> None:
    """The operator's page; see station/report/."""
    from station.report.report_builder import build_report_data
    from station.report.write_report import write_report

    write_report(out, build_report_data(outcome, points, colors, tree, cfg))


def _staging_dir(out: Path) -> Path:
    parent = out.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StationError(f"cannot create results directory {parent}: {exc.strerror}") from None
    if out.exists() and not out.is_dir():
        raise StationError(f"--out {out} is a file; give a directory")
    if out.is_dir() and any(out.iterdir()) and not (out / RESULT_NAME).is_file():
        raise StationError(
            f"--out {out} holds other files; give a new or empty directory (results are "
            "only ever replaced where a previous result.json shows they are ours)"
        )
    staging = parent / f".{out.name}.tmp-{uuid.uuid4().hex[:8]}"
    staging.mkdir()
    return staging


def _replace_dir(staging: Path, out: Path) -> None:
    """Swap the finished results in: old results move aside, then go."""
    old = None
    if out.exists():
        old = out.parent / f".{out.name}.old-{uuid.uuid4().hex[:8]}"
        out.rename(old)
    staging.rename(out)
    if old is not None:
        with contextlib.suppress(OSError):
            shutil.rmtree(old)
