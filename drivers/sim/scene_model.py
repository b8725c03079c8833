"""What the simulated Kinect renders: named triangle meshes, and the hidden truth.

`SimScene.ground_truth()` is the truth (tree axes, true pruning points, ball centres)
that only tests and benchmarks may read. The scene builders (orchard_scene.py,
hard_scene.py, mesh_scene.py) make SimScenes; this module imports none of them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from drivers.sim.tree_model import TreeModel

GROUND_TRUTH_SCHEMA_VERSION = 1
PART_KINDS = ("tree", "neighbour", "ball", "stand", "ground", "mesh", "leaves", "clutter")


@dataclass(frozen=True)
class ScenePart:
    """One named triangle mesh of the scene, station frame, metres."""

    name: str
    kind: str  # one of PART_KINDS
    vertices: np.ndarray  # (M, 3) float64
    triangles: np.ndarray  # (K, 3) int32
    albedo: tuple[float, float, float]  # RGB 0-1
    ir_reflectivity: float  # 0-1
    triangle_albedo: np.ndarray | None = None  # (K, 3) RGB 0-1 when the colour varies


@dataclass(frozen=True)
class BallTruth:
    centre: np.ndarray  # (3,)
    radius: float


@dataclass(frozen=True)
class SimScene:
    parts: tuple[ScenePart, ...]
    tree: TreeModel | None = None
    balls: tuple[BallTruth, ...] = ()
    source: str = "procedural"
    extra_truth: dict[str, Any] | None = None  # scene set, categories, visibility, clutter

    def ground_truth(self) -> dict[str, Any]:
        """The hidden truth, JSON-ready (lists of floats, metres, station frame)."""
        tree = self.tree
        return {**self._base_truth(tree), **(self.extra_truth or {})}

    def _base_truth(self, tree: TreeModel | None) -> dict[str, Any]:
        return {
            "schema_version": GROUND_TRUTH_SCHEMA_VERSION,
            "frame": "station",
            "units": "m",
            "source": self.source,
            "tree_id": tree.tree_id if tree else None,
            "branches": [b.to_dict() for b in tree.branches] if tree else [],
            "pruning_points": [p.to_dict() for p in tree.pruning_points()] if tree else [],
            "balls": [{"centre": b.centre.tolist(), "radius": b.radius} for b in self.balls],
            "root_radius": tree.root_radius if tree else None,
            "height": tree.height if tree else None,
        }
