"""Fills the operator's report (station/report/) from a processing result."""

from __future__ import annotations

from typing import Any

import numpy as np

from pipeline.tree_analysis import TreeResult
from station.config import StationConfig
from station.process_outcome import ProcessOutcome
from station.report.report_data import ReportData
from station.result_writer import pruning_records


def build_report_data(outcome: ProcessOutcome, points: np.ndarray, colors: np.ndarray,
                      tree: TreeResult, cfg: StationConfig) -> ReportData:
    pruning, branches = pruning_records(tree)
    numbers: list[tuple[str, Any]] = [
        ("primary branches", outcome.primaries),
        ("pruning points", outcome.pruning_points),
        ("flagged pruning points (not for unattended cutting)", outcome.flagged_points),
        ("cloud not reached by the skeleton (%)", round(100 * outcome.unreached_fraction, 1)),
    ]
    for b in branches:
        if b["kind"] == "trunk":
            numbers.append(("trunk length (m)", round(b["length"], 3)))
        else:
            numbers.append((f"primary {b['id']} length (m)", round(b["length"], 3)))
    numbers.append((f"root radius (cm, {tree.root_radius_source})",
                    round(tree.root_radius * 100, 2)))
    numbers.append(("registration", outcome.registration))
    if outcome.max_ball_residual_m is not None:
        numbers.append(("max ball-centre residual (mm)",
                        round(outcome.max_ball_residual_m * 1000, 2)))
    numbers.append(("points in the tree cloud", len(points)))
    numbers.append(("skeleton nodes", tree.skeleton.size))
    if tree.likeness is not None:
        numbers.append(("tree-likeness cues", ", ".join(
            f"{k} {v}" for k, v in tree.likeness.as_record().items()
            if k not in ("failed", "is_tree"))))
    title = f"Tree {outcome.tree_id}" if outcome.tree_id is not None else outcome.source
    return ReportData(
        title=title,
        tree_id=outcome.tree_id,
        cloud_points=points,
        cloud_colors=colors,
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
