"""Fills the operator's report (station/report/) from a processing result.

Units on the page, one per kind of quantity: positions and lengths in metres with 3
decimals (millimetre steps), radii and residuals in millimetres with 1 decimal.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from pipeline.tree_analysis import TreeResult
from station import __version__
from station.config import StationConfig
from station.process_outcome import ProcessOutcome
from station.report.report_data import ReportData
from station.result_writer import pruning_records


def _m(value: float) -> str:
    return f"{value:.3f}"


def _mm(value_m: float) -> str:
    return f"{1000.0 * value_m:.1f}"


def tree_points_mask(points: np.ndarray, tree: TreeResult, reach_m: float) -> np.ndarray:
    """The points within `reach_m` (skeleton.search_radius) of a skeleton node: those the
    skeleton grew through. The rest (neighbouring branches, clutter) were left out of the
    tree, and the report does not draw them."""
    nodes = tree.skeleton.nodes
    if len(points) == 0 or len(nodes) == 0:
        return np.ones(len(points), dtype=bool)
    distance, _ = cKDTree(nodes).query(points, k=1, distance_upper_bound=reach_m)
    return np.isfinite(distance)


def calibration_text(source: dict[str, Any]) -> str:
    """Where the view-0 camera pose came from, in words (result.json's source.calibration)."""
    cal = source.get("calibration") or {}
    if cal.get("view0_pose") == "calibration":
        return (f"platform calibration {cal.get('file', '?')} "
                f"(made {cal.get('created_utc', '?')})")
    if cal.get("view0_pose"):
        reason = f": {cal['reason']}" if cal.get("reason") else ""
        return f"configuration rig.* (no calibration used{reason})"
    return "none (a cloud already in the station frame)"


def build_report_data(outcome: ProcessOutcome, points: np.ndarray, colors: np.ndarray | None,
                      tree: TreeResult, cfg: StationConfig,
                      source: dict[str, Any] | None = None) -> ReportData:
    source = source or {}
    pruning, branches = pruning_records(tree)
    keep = tree_points_mask(points, tree, cfg.skeleton.search_radius)
    leaves = tree.leaf_blob_mask
    if leaves is not None:
        keep = keep | leaves  # drawn (orange) although the skeleton did not grow into them
    numbers: list[tuple[str, Any]] = [
        ("primary branches", outcome.primaries),
        ("pruning points", outcome.pruning_points),
        ("flagged pruning points (not for unattended cutting)", outcome.flagged_points),
        ("cloud not reached by the skeleton (%)", round(100 * outcome.unreached_fraction, 1)),
        ("  of it apart from the tree: neighbours, clutter (% of the cloud)",
         round(100 * outcome.apart_fraction, 1)),
        ("  of it in detached dead-leaf clusters, left out of the skeleton (% of the cloud)",
         round(100 * tree.leaf_blob_fraction, 1)),
        ("tree's points not reached (%)", round(100 * outcome.tree_unreached_fraction, 1)),
    ]
    for b in branches:
        if b["kind"] == "trunk":
            numbers.append(("trunk length (m)", _m(b["length"])))
        else:
            numbers.append((f"primary {b['id']} length (m)", _m(b["length"])))
    numbers.append((f"root radius (mm, {tree.root_radius_source})", _mm(tree.root_radius)))
    numbers.append(("registration", outcome.registration))
    if outcome.max_ball_residual_m is not None:
        numbers.append(("max ball-centre residual (mm)", _mm(outcome.max_ball_residual_m)))
    numbers.append(("points in the tree cloud", int(keep.sum())))
    if not keep.all():
        numbers.append(("points left out of the tree (not drawn)", int((~keep).sum())))
    numbers.append(("skeleton nodes", tree.skeleton.size))
    if tree.likeness is not None:
        numbers.append(("tree-likeness cues", ", ".join(
            f"{k} {v}" for k, v in tree.likeness.as_record().items()
            if k not in ("failed", "is_tree"))))
    title = f"Tree {outcome.tree_id}" if outcome.tree_id is not None else outcome.source
    return ReportData(
        title=title,
        tree_id=outcome.tree_id,
        session_id=str(source.get("session_id") or ""),
        captured_utc=str(source.get("captured_utc") or ""),
        software_version=__version__,
        calibration=calibration_text(source),
        cloud_points=points[keep],
        cloud_colors=None if colors is None else colors[keep],
        leaf_mask=None if leaves is None else leaves[keep],
        skeleton_nodes=tree.skeleton.nodes,
        skeleton_parent=tree.skeleton.parent,
        skeleton_labels=tree.structure.labels,
        pruning_points=tuple(pruning),
        model_vertices=tree.model[0],
        model_triangles=tree.model[1],
        pruned_vertices=tree.pruned_model[0],
        pruned_triangles=tree.pruned_model[1],
        numbers=tuple(numbers),
        verdict=outcome.verdict,
        verdict_level=outcome.verdict_level,
        notes=tuple(outcome.notes),
        config_summary={
            "skeleton": {"search_radius": cfg.skeleton.search_radius,
                         "step": cfg.skeleton.step,
                         "deletion_radius": cfg.skeleton.deletion_radius},
            "analysis": {"min_primary_length": cfg.analysis.min_primary_length,
                         "pruning_fraction": cfg.analysis.pruning_fraction},
            "cleaning": {"sor_k": cfg.cleaning.sor_k, "sor_std_ratio": cfg.cleaning.sor_std_ratio},
        },
    )
