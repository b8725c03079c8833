"""Early voxel thinning: centroids, mean colours, density-independent output."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.registration_errors import InvalidPointsError
from pipeline.voxel_thinning import thin_to_voxels


def test_one_centroid_and_mean_colour_per_voxel() -> None:
    pts = np.array([[0.001, 0.001, 0.001], [0.003, 0.003, 0.003],  # voxel (0,0,0)
                    [0.011, 0.001, 0.001]])  # voxel (2,0,0) at 5 mm
    cols = np.array([[10, 20, 30], [30, 40, 50], [200, 0, 0]], dtype=np.uint8)
    out = thin_to_voxels(pts, cols, 0.005)
    assert out.points.shape == (2, 3)
    np.testing.assert_allclose(out.points[0], [0.002, 0.002, 0.002])
    np.testing.assert_allclose(out.points[1], pts[2])
    np.testing.assert_array_equal(out.colors, [[20, 30, 40], [200, 0, 0]])
    np.testing.assert_array_equal(out.counts, [2, 1])


def test_dense_copy_of_a_surface_thins_to_about_the_same_count() -> None:
    rng = np.random.default_rng(3)
    def cylinder(n: int) -> np.ndarray:
        phi, z = rng.uniform(0, 2 * np.pi, n), rng.uniform(0, 1.0, n)
        return np.c_[0.03 * np.cos(phi), 0.03 * np.sin(phi), z]
    sparse = thin_to_voxels(cylinder(50_000), None, 0.01).points
    dense = thin_to_voxels(cylinder(500_000), None, 0.01).points
    assert abs(len(dense) - len(sparse)) < 0.1 * len(sparse)
    # Centroids stay on the surface (within a voxel's half-diagonal of radius 3 cm).
    r = np.linalg.norm(dense[:, :2], axis=1)
    assert np.all(np.abs(r - 0.03) < 0.009)


def test_sparse_cloud_comes_back_unchanged_in_order_and_zero_keeps_all() -> None:
    rng = np.random.default_rng(1)
    pts = rng.uniform(0, 2.0, (2000, 3))  # ~16 cm apart: one point per 4 mm voxel
    out = thin_to_voxels(pts, None, 0.004)
    np.testing.assert_allclose(out.points, pts)
    merged = thin_to_voxels(pts, None, 0.5)
    assert merged.counts.sum() == len(pts) and len(merged.points) < len(pts)
    same = thin_to_voxels(pts, None, 0.0)
    assert len(same.points) == len(pts) and same.voxel == 0.0


def test_bad_input_raises_typed_errors() -> None:
    with pytest.raises(InvalidPointsError):
        thin_to_voxels(np.zeros((3, 2)), None, 0.01)
    with pytest.raises(InvalidPointsError):
        thin_to_voxels(np.zeros((3, 3)), np.zeros((2, 3), np.uint8), 0.01)
    with pytest.raises(InvalidPointsError):
        thin_to_voxels(np.array([[0.0, 0, 0], [1e9, 1e9, 1e9]]), None, 1e-6)
