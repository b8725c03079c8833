"""Minimum-spacing thinning: the greedy subset, computed in rounds."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from pipeline.registration_errors import InvalidPointsError
from pipeline.spacing_thinning import spaced_subset


def greedy(points: np.ndarray, spacing: float, order: np.ndarray) -> np.ndarray:
    """The reference: points one by one in `order`, each kept unless a kept one is near."""
    kept: list[int] = []
    for i in order:
        if all(np.linalg.norm(points[i] - points[j]) >= spacing for j in kept):
            kept.append(int(i))
    return np.sort(np.array(kept, dtype=np.int64))


@pytest.mark.parametrize("seed", range(6))
def test_equals_the_sequential_greedy_subset(seed: int) -> None:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0.0, 0.05, (400, 3))
    rank = rng.integers(0, 4, 400)  # ties broken by index
    order = np.lexsort((np.arange(400), rank))
    np.testing.assert_array_equal(spaced_subset(pts, 0.006, rank), greedy(pts, 0.006, order))
    np.testing.assert_array_equal(spaced_subset(pts, 0.006), greedy(pts, 0.006, np.arange(400)))


def test_no_two_kept_points_closer_and_every_dropped_one_near_a_kept_one() -> None:
    rng = np.random.default_rng(7)
    pts = rng.uniform(0.0, 0.2, (5000, 3))
    keep = spaced_subset(pts, 0.01)
    kept = pts[keep]
    assert len(cKDTree(kept).query_pairs(0.01 * (1 - 1e-9))) == 0
    dropped = np.setdiff1d(np.arange(len(pts)), keep)
    dist, _ = cKDTree(kept).query(pts[dropped])
    assert np.all(dist <= 0.01)


def test_a_cloud_sparser_than_the_spacing_is_kept_whole() -> None:
    grid = np.stack(np.meshgrid(*[np.arange(6) * 0.005] * 3), axis=-1).reshape(-1, 3)
    np.testing.assert_array_equal(spaced_subset(grid, 0.004), np.arange(len(grid)))
    np.testing.assert_array_equal(spaced_subset(grid, 0.0), np.arange(len(grid)))


def test_a_dense_surface_keeps_about_a_point_per_spacing_squared() -> None:
    rng = np.random.default_rng(2)
    pts = np.c_[rng.uniform(0, 0.2, 40_000), rng.uniform(0, 0.2, 40_000), np.zeros(40_000)]
    n = len(spaced_subset(pts, 0.004))
    # Random sequential packing covers about 55 % of the plane with disks of diameter s:
    # 0.7 points per s^2, 1750 on 0.04 m^2.
    assert 1400 < n < 2100


def test_rank_of_the_wrong_length_is_refused() -> None:
    with pytest.raises(InvalidPointsError):
        spaced_subset(np.zeros((3, 3)), 0.01, rank=np.zeros(2))
