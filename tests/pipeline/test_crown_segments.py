"""Branch pieces both views see: a straight branch gives pieces along it, scatter and a
branch one view alone sees give none."""

from __future__ import annotations

import numpy as np

from pipeline.axis_refinement_config import AxisRefinementConfig
from pipeline.crown_segments import crown_segments

AXIS = np.zeros(2)


def _half_branch(rng: np.random.Generator, start: np.ndarray, direction: np.ndarray,
                 radius: float, facing: np.ndarray, n: int = 1500) -> np.ndarray:
    """The half of a straight branch (length 0.5 m) whose normals face `facing`."""
    d = direction / np.linalg.norm(direction)
    e1 = np.cross(d, [0.0, 0.0, 1.0] if abs(d[2]) < 0.9 else [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    t = rng.uniform(0, 0.5, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    normal = np.outer(np.cos(phi), e1) + np.outer(np.sin(phi), e2)
    keep = normal @ facing > 0.2
    pts = start + np.outer(t, d) + radius * normal
    return (pts + rng.normal(0, 0.0007, pts.shape))[keep]


def test_a_straight_branch_gives_pieces_along_it() -> None:
    rng = np.random.default_rng(3)
    start, direction = np.array([0.4, 0.3, 0.6]), np.array([0.6, 0.2, 0.8])
    fixed = _half_branch(rng, start, direction, 0.012, np.array([0.0, -1.0, 0.0]))
    moving = _half_branch(rng, start, direction, 0.012, np.array([0.0, 1.0, 0.0]))
    pieces = crown_segments(fixed, moving, AXIS, AxisRefinementConfig(),
                            np.random.default_rng(0))
    assert len(pieces) >= 3
    unit = direction / np.linalg.norm(direction)
    for f, m, d in pieces:
        assert abs(float(d @ unit)) > 0.99
        assert f.shape[0] >= 20 and m.shape[0] >= 20


def test_scatter_and_a_branch_seen_by_one_view_give_no_piece() -> None:
    rng = np.random.default_rng(4)
    scatter = rng.uniform([-1, -1, 0.4], [1, 1, 1.8], (4000, 3))
    other = rng.uniform([-1, -1, 0.4], [1, 1, 1.8], (4000, 3))
    cfg = AxisRefinementConfig()
    assert crown_segments(scatter, other, AXIS, cfg, np.random.default_rng(0)) == []
    branch = _half_branch(rng, np.array([0.4, 0.3, 0.6]), np.array([0.0, 0.3, 1.0]), 0.012,
                          np.array([0.0, -1.0, 0.0]))
    far = branch + np.array([0.5, 0.0, 0.0])  # the other view's points are elsewhere
    assert crown_segments(branch, far, AXIS, cfg, np.random.default_rng(0)) == []


def test_pieces_near_the_axis_or_in_the_low_band_are_left_out() -> None:
    rng = np.random.default_rng(5)
    start, direction = np.array([0.05, 0.0, 0.35]), np.array([0.0, 0.0, 1.0])
    fixed = _half_branch(rng, start, direction, 0.03, np.array([0.0, -1.0, 0.0]))
    moving = _half_branch(rng, start, direction, 0.03, np.array([0.0, 1.0, 0.0]))
    cfg = AxisRefinementConfig()
    assert crown_segments(fixed, moving, AXIS, cfg, np.random.default_rng(0)) == []
