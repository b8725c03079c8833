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
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

# First of the project's imports (imports before from-imports): before scipy is.
import station.lean_numpy  # noqa: F401
from fileio.atomic_io import (
    deferred_file_syncs,
    fsync_dir,
    remove_stale_temporaries,
    storage_error,
    temporary_name,
    write_json_atomic,
)
from geometry.errors import GeometryError
from pipeline.cleaning import clean_view, voxel_thin
from pipeline.errors import PipelineError
from pipeline.skeleton_errors import CloudTooSmallError, NoTrunkError
from pipeline.spacing_thinning import spaced_subset
from pipeline.tree_analysis import TreeResult, analyse_tree
from pipeline.tree_likeness import NotATreeError
from pipeline.voxel_thinning import thin_to_voxels
from station import __version__
from station.cloud_reader import read_cloud_data
from station.config import StationConfig, capture_part, keep_session_capture, load_config
from station.errors import StationError
from station.process_outcome import ProcessOutcome
from station.result_writer import tree_record, write_reconstruction, write_tree
from station.session_manifest import camera_serial

if TYPE_CHECKING:
    from pipeline.reconstruction import Reconstruction

RESULT_NAME = "result.json"
Progress = Callable[[str], None]


class ProcessingError(StationError):
    """The pipeline could not give a result for this input (the message says why)."""


class NoTreeError(ProcessingError):
    """The input holds no tree (nothing left after cleaning, no trunk): a FAIL verdict."""

    exit_code = 5  # station/cli/exit_codes.QUALITY: processing ran, the check failed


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
    # Imported here, not at the top: registration (scipy.optimize) and the calibration
    # lookup (cv2) serve sessions only; `process --cloud` starts faster without them.
    from pipeline.reconstruction import ViewInput, reconstruct
    from station.calibration_usage import resolve_camera_params, resolve_view0_pose
    from station.session_loader import load_session

    t0 = time.perf_counter()
    progress("load session")
    # Every frame file is checksummed, once: the views processed as they are read (and
    # decoded), the others right after; load_session checks that they exist.
    session = load_session(session_dir, verify_checksums=False)
    cfg = load_config(config_file, list(overrides),
                      base=capture_part(session.manifest["config"]))
    cfg = keep_session_capture(cfg, session.manifest["config"])  # what the capture used
    labels = sorted(session.accepted_views)
    if not labels:
        raise ProcessingError(f"session {session_dir} has no accepted view to process")
    incomplete = _incompleteness(session.manifest, labels)
    views = []
    for label in labels:
        vf = session.read_view(label, ir=False, verify_all=True,
                               threads=cfg.processing.threads)
        views.append(ViewInput(label, math.radians(vf.angle_deg), vf.depth_mm, vf.color_bgr))
    session.verify_views([label for label in session.manifest["views"] if label not in labels])
    params = session.camera_params()
    timings = {"load": time.perf_counter() - t0}

    progress("reconstruct")
    serial = camera_serial(session.manifest)
    pose, pose_source = resolve_view0_pose(cfg, serial)
    params, color_model, params_source = resolve_camera_params(cfg, serial, params)
    try:
        rec = reconstruct(views, params, pose, cfg.targets.ball_radius, cfg.fusion, cfg.cleaning,
                          cfg.registration, seed=cfg.processing.seed, color_model=color_model,
                          threads=cfg.processing.threads)
    except (PipelineError, GeometryError) as exc:
        raise ProcessingError(f"session {session_dir}: {exc}") from None
    timings.update({f"reconstruction.{k}": v for k, v in rec.timings_s.items()})
    out = Path(out_dir) if out_dir is not None else Path(session_dir) / "results"
    where = Path(session_dir).resolve()
    source = {"kind": "session", "path": str(session_dir), "tree_id": session.tree_id,
              "session_id": f"{where.parent.name}/{where.name}",
              "captured_utc": session.manifest.get("created_utc"),
              "session_status": session.status, "views": labels,
              "calibration": {**pose_source, **params_source}}
    return _finish(rec.points, rec.colors, rec, cfg, out, source, session.tree_id, timings,
                   progress, checks=incomplete,
                   crop_box=(cfg.cleaning.box_min, cfg.cleaning.box_max))


def _incompleteness(manifest: dict[str, Any], accepted: list[str]) -> list[str]:
    """Why a session is not a complete scan, in words (empty when it is)."""
    planned = [str(v.get("label")) for v in manifest.get("planned_views", [])]
    missing = [label for label in planned if label not in accepted]
    out = []
    if missing:
        views = ", ".join(missing)
        out.append(f"incomplete session: view{'s' if len(missing) > 1 else ''} {views} missing")
    status = manifest.get("status")
    if status == "in_progress":
        out.append("session still in progress (the scan may not have finished)")
    elif status != "complete" and not missing:
        out.append(f"session status is {status!r}, not complete")
    return out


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
    cloud = read_cloud_data(cloud_file, cfg.processing.max_read_points)
    points, colors = cloud.points, cloud.colors
    timings = {"load": time.perf_counter() - t0}
    t = time.perf_counter()
    read = len(points)
    notes: list[str] = []
    if cloud.stride > 1:
        notes.append(f"cloud of {cloud.declared} points read as every {cloud.stride}th "
                     f"(processing.max_read_points {cfg.processing.max_read_points})")
    points, colors = _thin_early(points, colors, cfg, notes)
    if len(points) > cfg.processing.max_points:
        # Bound time and memory before anything costly: thin with a voxel grid.
        points, colors, voxel = _thin(points, colors, cfg.processing.max_points)
        notes.append(f"cloud of {read} points thinned to {len(points)} "
                     f"(voxel {voxel * 1000:.1f} mm)")
    cleaning = cfg.cleaning
    box_source = "configured"
    crop_box: tuple[tuple[float, ...], tuple[float, ...]] | None = (cleaning.box_min,
                                                                    cleaning.box_max)
    if not _box_given(config_file, overrides) and len(points):
        # A cloud from elsewhere is not cut to the station's 2 m box: the whole cloud.
        lo = tuple(float(v) - 0.01 for v in points.min(axis=0))
        hi = tuple(float(v) + 0.01 for v in points.max(axis=0))
        cleaning = replace(cleaning, box_min=lo, box_max=hi)
        box_source, crop_box = "whole cloud", None
    try:
        cleaned = clean_view(points, colors, cleaning, seed=cfg.processing.seed,
                             workers=cfg.processing.threads)
    except (PipelineError, GeometryError) as exc:
        raise ProcessingError(f"cloud {cloud_file}: {exc}") from None
    idx = cleaned.kept_indices
    if colors is None:
        colors = np.full((len(points), 3), 128, np.uint8)
    timings["cleaning"] = time.perf_counter() - t
    removed = {k: int(v) for k, v in cleaned.removed.items()}
    source = {"kind": "cloud", "path": str(cloud_file), "points_read": read,
              "points_cleaned": len(points), "points_after_cleaning": int(idx.size),
              "cleaning_removed": removed,
              "pass_through_box": {"min": list(cleaning.box_min), "max": list(cleaning.box_max),
                                   "source": box_source}}
    checks = _cleaning_checks(removed, len(points), cfg.processing.max_cleaning_share_ok)
    notes.append("cleaning removed " + _removed_words(removed, len(points))
                 + f" (pass-through box: {box_source})")
    if idx.size < cfg.skeleton.min_points:
        raise NoTreeError(
            f"cloud {cloud_file}: no tree: {idx.size} of {read} points remain after cleaning "
            f"({_removed_words(removed, len(points))}); a tree needs at least "
            f"{cfg.skeleton.min_points} (the cloud must be in the station frame, z up, metres)"
        )
    return _finish(points[idx], colors[idx], None, cfg, Path(out_dir), source, None, timings,
                   progress, notes, checks=checks, crop_box=crop_box)


def _box_given(config_file: Path | None, overrides: list[str] | tuple[str, ...]) -> bool:
    """Whether the user chose the pass-through box (a --set or the TOML file)."""
    keys = ("cleaning.box_min", "cleaning.box_max")
    if any(o.split("=", 1)[0].strip() in keys for o in overrides):
        return True
    if config_file is None:
        return False
    from station.config_schema import read_toml

    section = read_toml(config_file).get("cleaning", {})
    return isinstance(section, dict) and ("box_min" in section or "box_max" in section)


def _removed_words(removed: dict[str, int], total: int) -> str:
    if not any(removed.values()):
        return f"none of {total} points"
    steps = ", ".join(f"{v} by {k.replace('_', '-')}" for k, v in removed.items() if v)
    return f"{steps} of {total} points"


def _cleaning_checks(removed: dict[str, int], total: int, share: float) -> list[str]:
    out = []
    for step, count in removed.items():
        if total and count > share * total:
            out.append(f"cleaning step {step.replace('_', '-')} removed {count} of {total} "
                       f"points ({count / total:.0%}): is the cloud in the station frame, "
                       "and is that step's setting right for it?")
    return out


def _finish(
    points: np.ndarray, colors: np.ndarray, rec: Reconstruction | None, cfg: StationConfig,
    out: Path, source: dict[str, Any], tree_id: int | None, timings: dict[str, float],
    progress: Progress, notes: list[str] | None = None, checks: list[str] | None = None,
    crop_box: tuple[Any, Any] | None = None,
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
        tree = analyse_tree(points, cfg.skeleton, cfg.analysis, cfg.model, cfg.mesh,
                            cfg.likeness, crop_box, cfg.processing.seed,
                            cfg.processing.threads, rec.pictures if rec is not None else ())
    except (NoTrunkError, CloudTooSmallError):
        raise NoTreeError(
            f"{label}: no tree found: the skeleton could not grow from the lowest points "
            "(is there a tree in the cloud, upright in the station frame, z up, metres?)"
        ) from None
    except NotATreeError as exc:
        raise NoTreeError(f"{label}: {exc}") from None
    except (PipelineError, GeometryError) as exc:
        raise ProcessingError(f"{label}: {exc}") from None
    timings.update({f"tree.{k}": v for k, v in tree.timings_s.items()})
    timings["tree"] = time.perf_counter() - t
    notes += tree.notes
    outcome = _verdict(rec, tree, cfg, label, out, tree_id, notes, list(checks or []))
    progress("write results")
    t = time.perf_counter()
    staging = _staging_dir(out)
    try:
        # Every file's fsync at the end, all at once (fileio.atomic_io.deferred_file_syncs).
        with deferred_file_syncs(staging):
            if rec is not None:
                write_reconstruction(staging, rec)
            else:
                from station.ply_io import write_cloud_ply

                write_cloud_ply(staging / "merged.ply", points, colors)
            write_tree(staging, tree)
            _write_report(staging, outcome, points, colors, tree, cfg, source)
            timings["write"] = time.perf_counter() - t
            outcome.timings_s = {k: round(v, 4) for k, v in timings.items()}
            write_json_atomic(staging / RESULT_NAME, {
                "schema_version": 1,
                "software": {"name": "jujube-station", "version": __version__},
                "source": source, "outcome": outcome.to_dict(), "tree": tree_record(tree),
                "config": cfg.to_dict(),
            })
        _replace_dir(staging, out)
    except BaseException as exc:
        shutil.rmtree(staging, ignore_errors=True)
        if isinstance(exc, OSError):  # a full disk while writing the report or renaming
            raise storage_error(out, exc) from None
        raise
    return outcome


def _thin_early(points: np.ndarray, colors: np.ndarray | None, cfg: StationConfig,
                notes: list[str]) -> tuple[np.ndarray, np.ndarray | None]:
    """Voxel centroids (processing.thin_voxel) before the O(N log N) steps; see
    pipeline/voxel_thinning.py."""
    voxel, spacing = cfg.processing.thin_voxel, cfg.processing.thin_spacing
    if voxel <= 0.0 or len(points) == 0:
        return points, colors
    try:
        thinned = thin_to_voxels(points, colors, voxel)
        # Fuller voxels first: their centroids average more of the sensor's noise.
        keep = spaced_subset(thinned.points, spacing, rank=-thinned.counts)
    except PipelineError as exc:
        raise ProcessingError(f"cannot thin the cloud: {exc}") from None
    out_points = thinned.points[keep]
    out_colors = None if thinned.colors is None else thinned.colors[keep]
    if 2 * len(out_points) < len(points):  # a dense cloud; the Kinect's loses ~1-2 %
        spaced = f", {spacing * 1000:.1f} mm apart" if spacing > 0.0 else ""
        notes.append(f"{len(points)} points thinned to {len(out_points)} voxel centroids "
                     f"({voxel * 1000:.1f} mm{spaced})")
    return out_points, out_colors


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


def _small_tree_among_clutter(tree: TreeResult, unreached: float, cfg: StationConfig) -> bool:
    """Most of the cloud unreached, yet what grew from its base is a tree: a trunk ring
    measured, the tree-likeness test passed, primaries found. A young tree (0.75-1.2 m,
    1.3-2.5 cm trunk) is a small part of a cloud holding its neighbours' crowns, weeds, a
    post and a wire (hard trees 6 and 49: 86 % unreached): CHECK, not "no tree". Noise,
    a wall, a bush and an empty field have no ring. The test tolerates one failing cue
    (likeness.min_failed_cues); so does this: young tree 203 of a new hard set (a 1.5 cm
    trunk, 89 % of the cloud apart from it, all 3 primaries found) measured 5.2 forks
    per metre of its short skeleton against the cue's 5 and was called "no tree". One
    primary is enough: young tree 325 of a later set (1.5 cm trunk, every cue passed, 83 %
    of the cloud apart from it) kept 1 of its 3 scaffolds (the others 0.22 m and hidden)
    and was called "no tree"; it is CHECK with "only 1 primary branch found"."""
    likeness = tree.likeness
    return (unreached > cfg.processing.max_unreached_tree and likeness is not None
            and likeness.is_tree and bool(np.isfinite(likeness.trunk_radius))
            and len(tree.structure.primaries) >= 1)


def _flag_checks(tree: TreeResult) -> list[str]:
    """One reason per flagged pruning point, in words."""
    out = []
    for p in tree.structure.pruning_points:
        if p.flags:
            out.append(f"pruning point {p.id} (branch {p.branch_id}, confidence "
                       f"{p.confidence:.2f}): " + "; ".join(p.flag_reasons or p.flags))
    return out


def _registration_figure(rec: Reconstruction) -> str:
    """The registration's accuracy as far as it is known: a leave-one-out error needs a
    fourth ball; three balls give only the triangle misfit, which is no accuracy."""
    regs = list(rec.registrations.values())
    loo = [r.leave_one_out_max for r in regs if np.isfinite(r.leave_one_out_max)]
    if loo:
        return f" (leave-one-out error {max(loo) * 1000:.2f} mm)"
    axis = [r for r in regs if r.path == "balls + axis"]
    if axis:
        worst = max(axis, key=lambda r: r.estimated_error)
        return (f" ({len(worst.ball_pairs)} balls + axis: estimated error "
                f"{worst.estimated_error * 1000:.2f} mm; the balls alone "
                f"{worst.balls_alone_error * 1000:.2f} mm)")
    misfit = [r.triangle_misfit for r in regs if np.isfinite(r.triangle_misfit)]
    if misfit:
        ball = [r.estimated_error for r in regs if r.path == "balls"
                and not np.isnan(r.estimated_error)]
        error = (f"estimated error {max(ball) * 1000:.2f} mm from the balls' centre errors"
                 if ball else "accuracy not measured")
        return f" (triangle misfit {max(misfit) * 1000:.2f} mm; {error})"
    estimated = [r.estimated_error for r in regs if r.path == "two balls + axis"]
    if estimated:
        return f" (two balls + axis: estimated error {max(estimated) * 1000:.2f} mm)"
    return ""


def _registration_checks(rec: Reconstruction, cfg: StationConfig) -> list[str]:
    """Doubts about the registration: any platform fallback (refined or not), a ball or
    two-ball registration whose estimated error is over the limit."""
    out = []
    for label, r in sorted(rec.registrations.items()):
        if r.path.startswith("fallback"):
            how = (f"refined, {r.refinement.confidence}" if r.path == "fallback refined"
                   and r.refinement is not None else "not refined")
            out.append(f"view {label}: registration fell back to the platform's nominal "
                       f"rotation ({how}): {r.fallback_reason}")
        elif r.path in ("two balls + axis", "balls + axis") and not (
                r.estimated_error <= cfg.processing.max_registration_error_ok):
            what = ("two balls" if r.path == "two balls + axis"
                    else f"{len(r.ball_pairs)} balls")
            out.append(f"view {label}: registration by {what} + axis has an estimated "
                       f"error of {r.estimated_error * 1000:.1f} mm (above "
                       f"{cfg.processing.max_registration_error_ok * 1000:.1f} mm)")
        elif r.path == "balls" and r.estimated_error > cfg.processing.max_registration_error_ok:
            out.append(f"view {label}: registration by {len(r.ball_pairs)} balls has an "
                       f"estimated error of {r.estimated_error * 1000:.1f} mm (above "
                       f"{cfg.processing.max_registration_error_ok * 1000:.1f} mm): the balls "
                       "stand nearly in a line or close together; place them as a wide "
                       "triangle around the tree")
    return out


def _unreached_branch_check(tree: TreeResult) -> str:
    """Words for the branch-shaped clusters near the tree that the skeleton never reached
    (pipeline.unreached_branches)."""
    found = tree.unreached_branches
    first = found[0]
    more = f" (and {len(found) - 1} more)" if len(found) > 1 else ""
    what = "piece" if first.aim_miss is not None else "cluster"
    head = (f"a branch-shaped {what} of {first.points} points ({first.length * 100:.0f} cm "
            f"long, {first.distance * 100:.0f} cm from the skeleton){more} was not reached "
            "by the skeleton")
    if first.aim_miss is not None:
        return (f"{head} and points back at the trunk (its line passes "
                f"{first.aim_miss * 100:.0f} cm from it): probably a primary hidden at its "
                "base, missing with its cut; check that no primary is missing")
    return (f"{head}: a branch of this tree hidden at its base (then missing, with its cut) "
            "or a neighbour's branch reaching in; check that no primary is missing")


def _verdict(rec: Reconstruction | None, tree: TreeResult, cfg: StationConfig, label: str,
             out: Path, tree_id: int | None, notes: list[str],
             checks: list[str]) -> ProcessOutcome:
    """OK only when nothing is in doubt: a complete session, every pruning point without
    a flag, the cloud reached by the skeleton; FAIL when the cloud is not a tree."""
    primaries = len(tree.structure.primaries)
    points = len(tree.structure.pruning_points)
    flagged = sum(1 for p in tree.structure.pruning_points if p.flags)
    method, worst = "none (cloud given)", None
    if rec is not None:
        methods = sorted({r.method for r in rec.registrations.values()})
        method = "+".join(methods) if methods else "single view"
        residuals = [float(x) for r in rec.registrations.values() for x in r.ball_residuals]
        worst = max(residuals) if residuals else None
        checks += _registration_checks(rec, cfg)
        if worst is not None and worst > cfg.processing.max_ball_residual_ok:
            checks.append(f"ball residual {worst * 1000:.1f} mm is high")
    if tree.root_radius_source == "fallback":
        checks.append("root radius not measured")
    unreached = tree.unreached_fraction
    own = tree.tree_unreached_fraction
    # Posts and other trunks are no tree: whether the tree grown from the base is most of
    # the cloud is judged on the rest (a young tree beside a post is 10-15 % of it).
    rest = 1.0 - tree.standing_fraction
    unreached_rest = (unreached - tree.standing_fraction) / rest if rest > 0 else 0.0
    small_tree = _small_tree_among_clutter(tree, unreached_rest, cfg)
    # What lies apart from the tree (skeleton.apart_distance or more from it: neighbours,
    # clutter) is not a part the skeleton missed; what is nearer and not grown may be.
    no_tree = unreached_rest > cfg.processing.max_unreached_tree and not small_tree
    if own > cfg.processing.max_unreached_ok and not no_tree:
        checks.append(f"{own:.0%} of the tree's points (the cloud less what lies apart "
                      "from it) were not reached by the skeleton (above "
                      f"{cfg.processing.max_unreached_ok:.0%}): parts of the tree may be "
                      "missing")
    if tree.unreached_branches and not no_tree:
        checks.append(_unreached_branch_check(tree))
    if small_tree:
        less = " (less its posts and other trunks)" if tree.standing_fraction else ""
        checks.append(f"{unreached_rest:.0%} of the cloud{less} was not reached by the "
                      "skeleton: the "
                      "tree grown from the base is a small part of the cloud (a young tree "
                      "among neighbours and clutter?); check that it is the scanned tree")
    checks += list(tree.doubts)
    checks += _flag_checks(tree)
    summary = (f"{primaries} primary branch{'es' if primaries != 1 else ''}, "
               f"{points} pruning point{'s' if points != 1 else ''}")
    if flagged:
        summary += f" ({flagged} flagged)"
    summary += f"; {unreached:.1%} of the cloud unreached"
    if tree.apart_fraction > 0.0 or tree.leaf_blob_fraction > 0.0 or tree.standing_fraction:
        parts = [f"{tree.apart_fraction:.1%} apart from the tree"] if tree.apart_fraction else []
        if tree.standing_fraction > 0.0:
            parts.append(f"{tree.standing_fraction:.1%} in posts or other trunks")
        if tree.leaf_blob_fraction > 0.0:
            parts.append(f"{tree.leaf_blob_fraction:.1%} in leaf clusters")
        summary += f" ({', '.join(parts)}, {own:.1%} of the tree)"
    if rec is not None:
        summary += f"; registration: {method}"
        summary += _registration_figure(rec)
    lean = _trunk_lean_deg(tree)
    flat = _flatness(tree)
    likeness = tree.likeness
    fails: list[str] = []
    if no_tree:
        fails.append(f"no tree: the skeleton grew through only {1 - unreached_rest:.0%} of "
                     "the cloud from its lowest points")
    if likeness is not None and not likeness.is_tree:
        fails.append("not a tree: " + "; ".join(likeness.failed))
    if flat is not None:
        fails.append(f"{flat}: the tree is lying on its side or the cloud is not z-up")
    elif lean is not None and lean > MAX_TRUNK_LEAN_DEG:
        fails.append(f"the trunk leans {lean:.0f}° from vertical: the tree is lying on its "
                     "side or the cloud is not z-up")
    if not fails and primaries == 0:
        fails.append("no primary branch found")
    if fails:
        level = "fail"
        verdict = "; ".join(fails) + f"; {summary}"
        checks = fails + checks
    else:
        if primaries < cfg.processing.min_primaries_ok:
            checks.append(f"only {primaries} primary branch found")
        level = "check" if checks else "ok"
        verdict = summary + ("; CHECK: " + "; ".join(checks) if checks else "")
    return ProcessOutcome(
        source=label, out_dir=out, tree_id=tree_id, verdict_level=level, verdict=verdict,
        primaries=primaries, pruning_points=points, flagged_points=flagged,
        unreached_fraction=round(unreached, 4), apart_fraction=round(tree.apart_fraction, 4),
        tree_unreached_fraction=round(own, 4),
        standing_fraction=round(tree.standing_fraction, 4), checks=checks, registration=method,
        max_ball_residual_m=worst, notes=notes,
    )


def _write_report(out: Path, outcome: ProcessOutcome, points: np.ndarray, colors: np.ndarray,
                  tree: TreeResult, cfg: StationConfig, source: dict[str, Any]) -> None:
    """The operator's page; see station/report/."""
    from station.report.report_builder import build_report_data
    from station.report.write_report import write_report

    write_report(out, build_report_data(outcome, points, colors, tree, cfg, source))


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
    remove_stale_temporaries(parent, recursive=False)  # a killed run's half-written results
    staging = temporary_name(out)
    try:
        staging.mkdir()
    except OSError as exc:
        raise StationError(f"cannot create results directory {staging}: {exc.strerror}") from None
    return staging


def _replace_dir(staging: Path, out: Path) -> None:
    """Swap the finished results in: old results move aside, then go."""
    fsync_dir(staging)  # its files' renames (write_bytes_atomic left them to this)
    old = None
    if out.exists():
        old = temporary_name(out)
        out.rename(old)
    staging.rename(out)
    fsync_dir(out.parent)
    if old is not None:
        with contextlib.suppress(OSError):
            shutil.rmtree(old)
