"""A branch-shaped cluster near the tree that the skeleton never reached is reported
(a primary hidden at its base: hard tree 464); posts, wires, scattered points and
clusters apart from the tree are not."""

from __future__ import annotations

import math

import numpy as np

from pipeline.skeleton_analysis import AnalysisConfig
from pipeline.unreached_branches import unreached_branches

SPACING = 0.005
R = 0.082


def _cylinder(start: np.ndarray, direction: np.ndarray, length: float, radius: float,
              rng: np.random.Generator) -> np.ndarray:
    """Points on a cylinder's surface at about SPACING."""
    d = direction / np.linalg.norm(direction)
    u = np.cross(d, [0.0, 0.0, 1.0] if abs(d[2]) < 0.9 else [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(d, u)
    n = int(length / SPACING) * max(2, int(2 * math.pi * radius / SPACING))
    t = rng.uniform(0.0, length, n)
    a = rng.uniform(0.0, 2 * math.pi, n)
    return start + t[:, None] * d + radius * (np.cos(a)[:, None] * u + np.sin(a)[:, None] * v)


def _found(cloud: np.ndarray, skeleton_nodes: np.ndarray,
           cfg: AnalysisConfig | None = None) -> tuple:
    dist = np.min(np.linalg.norm(cloud[:, None, :] - skeleton_nodes[None, :, :], axis=2),
                  axis=1)
    return unreached_branches(cloud, dist, R, SPACING, 0.30, cfg or AnalysisConfig())


# A trunk's skeleton: nodes up the z axis to 1 m.
TRUNK = np.column_stack([np.zeros(26), np.zeros(26), np.linspace(0.0, 1.0, 26)])


def test_a_rising_branch_piece_near_the_trunk_is_reported() -> None:
    rng = np.random.default_rng(0)
    # What is seen of a primary hidden at its base: 25 cm of it, 20 cm from the trunk.
    piece = _cylinder(np.array([0.0, -0.20, 0.40]), np.array([0.0, -1.0, 0.5]), 0.25,
                      0.01, rng)
    found = _found(piece, TRUNK)
    assert len(found) == 1
    branch = found[0]
    assert branch.points == len(piece)
    assert 0.2 < branch.length < 0.26
    assert 0.17 < branch.distance < 0.21
    assert abs(math.degrees(branch.rise_rad) - 26.6) < 3.0


def test_posts_wires_blobs_small_or_apart_clusters_are_not_branches() -> None:
    rng = np.random.default_rng(1)
    post = _cylinder(np.array([0.2, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]), 0.6, 0.01, rng)
    wire = _cylinder(np.array([0.15, -0.5, 0.8]), np.array([0.0, 1.0, 0.0]), 0.4, 0.001, rng)
    blob = np.array([0.0, -0.2, 0.5]) + rng.normal(0.0, 0.03, (300, 3))
    far = _cylinder(np.array([0.0, -0.6, 0.4]), np.array([0.0, -1.0, 0.5]), 0.25, 0.01, rng)
    short = _cylinder(np.array([0.0, -0.2, 0.4]), np.array([0.0, -1.0, 0.5]), 0.08, 0.01, rng)
    for cloud in (post, wire, blob, far, short):
        assert _found(cloud, TRUNK) == ()
    # Within the search radius the skeleton reached it: nothing to report.
    reached = _cylinder(np.array([0.0, -0.03, 0.4]), np.array([0.0, -1.0, 0.5]), 0.05,
                        0.01, rng)
    assert _found(reached, TRUNK) == ()


def test_the_rule_can_be_turned_off() -> None:
    rng = np.random.default_rng(2)
    piece = _cylinder(np.array([0.0, -0.20, 0.40]), np.array([0.0, -1.0, 0.5]), 0.25,
                      0.01, rng)
    assert _found(piece, TRUNK, AnalysisConfig(unreached_branch_min_points=0)) == ()


def _aimed(cloud: np.ndarray, cfg: AnalysisConfig | None = None) -> tuple:
    dist = np.min(np.linalg.norm(cloud[:, None, :] - TRUNK[None, :, :], axis=2), axis=1)
    return unreached_branches(cloud, dist, R, SPACING, 0.30, cfg or AnalysisConfig(),
                              TRUNK, 0.03)


# A primary leaving the trunk at 0.3 m, rising 27 deg: hidden for its first 35 cm, then
# seen as a 10 cm piece (hard tree 510: its base hidden from both views by another primary).
UP_AND_OUT = np.array([0.0, -1.0, 0.5]) / np.linalg.norm([0.0, -1.0, 0.5])
BASE = np.array([0.0, 0.0, 0.30])


def test_a_small_far_piece_pointing_back_at_the_trunk_is_reported() -> None:
    rng = np.random.default_rng(4)
    piece = _cylinder(BASE + 0.35 * UP_AND_OUT, UP_AND_OUT, 0.10, 0.01, rng)
    # Too short and too far for the branch-shaped cluster rule alone:
    assert _found(piece, TRUNK) == ()
    found = _aimed(piece)
    assert len(found) == 1
    assert found[0].aim_miss is not None and found[0].aim_miss < 0.025  # trunk nodes 4 cm apart
    assert 0.28 < found[0].distance < 0.34


def test_a_piece_pointing_past_the_trunk_is_a_neighbours() -> None:
    rng = np.random.default_rng(5)
    # The same piece 30 cm to the side: its line passes 30 cm from the trunk (a
    # neighbour's branch reaching in points at its own trunk).
    piece = _cylinder(BASE + 0.35 * UP_AND_OUT + np.array([0.30, 0.0, 0.0]), UP_AND_OUT,
                      0.10, 0.01, rng)
    assert _aimed(piece) == ()
    # ... and a piece too short, or too far, is not reported either.
    short = _cylinder(BASE + 0.35 * UP_AND_OUT, UP_AND_OUT, 0.05, 0.01, rng)
    far = _cylinder(BASE + 0.75 * UP_AND_OUT, UP_AND_OUT, 0.10, 0.01, rng)
    assert _aimed(short) == () and _aimed(far) == ()


def test_an_aimed_piece_comes_first_and_the_test_can_be_turned_off() -> None:
    rng = np.random.default_rng(6)
    aimed = _cylinder(BASE + 0.35 * UP_AND_OUT, UP_AND_OUT, 0.10, 0.01, rng)
    near = _cylinder(np.array([0.25, 0.0, 0.40]), np.array([1.0, 0.0, 0.5]), 0.25, 0.01,
                     rng)
    both = _aimed(np.vstack([near, aimed]))
    assert [b.aim_miss is not None for b in both] == [True, False]
    off = _aimed(aimed, AnalysisConfig(unreached_aimed_min_points=0))
    assert off == ()
