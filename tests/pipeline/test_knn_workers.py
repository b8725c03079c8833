"""The k-NN stages run on processing.threads threads (issue 11) and give the same results
with any number of them."""

from __future__ import annotations

import numpy as np

from pipeline.cleaning import statistical_outlier_mask
from pipeline.local_surface import local_surface
from pipeline.tree_likeness import local_dimension


def test_knn_stages_are_the_same_with_any_number_of_workers() -> None:
    rng = np.random.default_rng(5)
    pts = np.vstack([rng.normal(scale=0.05, size=(3000, 3)), rng.uniform(-1, 1, (300, 3))])
    one = statistical_outlier_mask(pts, 40, 0.5)
    assert np.array_equal(statistical_outlier_mask(pts, 40, 0.5, workers=2), one)
    assert not one.all()  # the strays are removed: the test compares real masks
    assert local_dimension(pts, samples=1000, workers=2) == local_dimension(pts, samples=1000)


def test_local_surface_is_the_same_with_two_workers() -> None:
    rng = np.random.default_rng(6)
    pts = rng.normal(size=(2000, 3)) * (0.3, 0.3, 0.01)
    one, two = local_surface(pts, 20), local_surface(pts, 20, workers=2)
    assert np.array_equal(one.normals, two.normals)
    assert np.array_equal(one.curvature, two.curvature)
