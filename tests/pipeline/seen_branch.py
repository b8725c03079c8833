"""A branch's side as one camera sees it, and a pruning point across it, for the tests of
the cloud at a cut (pruning_flags' off-wood test, pipeline/cut_on_wood.py)."""

from __future__ import annotations

import numpy as np

from pipeline.skeleton_analysis import PruningPoint


def seen_half_branch(radius: float, seed: int = 0) -> np.ndarray:
    """The side of a branch along x (axis y = 0, z = 1) that a camera on -y sees: points
    on the half of its surface facing -y, about 2 mm apart, with 1 mm of noise."""
    rng = np.random.default_rng(seed)
    n = int(0.2 / 0.002 * np.pi * radius / 0.002)
    phi = rng.uniform(np.pi, 2 * np.pi, n)  # sin(phi) <= 0: the -y side
    pts = np.c_[rng.uniform(-0.1, 0.1, n), radius * np.sin(phi), 1.0 + radius * np.cos(phi)]
    return pts + rng.normal(0.0, 0.001, pts.shape)


def cut_along_x(position: tuple[float, float, float], radius: float | None, pid: int = 0,
                edge_fraction: float = 0.0) -> PruningPoint:
    """A pruning point at `position` on a branch running along x."""
    return PruningPoint(id=pid, branch_id=1, position=np.asarray(position, float),
                        direction=np.array([1.0, 0.0, 0.0]), distance_from_branch_start=0.5,
                        branch_length=0.8, branch_radius=radius, edge=(0, 1),
                        edge_fraction=edge_fraction)
