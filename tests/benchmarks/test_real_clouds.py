"""The real-cloud benchmark's radius-aware in-cloud share takes each sample's radius from
its nearest skeleton node."""

from __future__ import annotations

import numpy as np

from benchmarks.real_clouds import sample_radii


def test_each_sample_gets_its_nearest_nodes_radius() -> None:
    skeleton = {"nodes": [[0, 0, 0], [0, 0, 1], [1, 0, 1]], "parent": [-1, 0, 1],
                "radius": [0.26, 0.10, 0.01]}
    samples = np.array([[0, 0, 0.1], [0, 0, 0.9], [0.95, 0, 1]])
    np.testing.assert_allclose(sample_radii(skeleton, samples), [0.26, 0.10, 0.01])


def test_a_skeleton_without_radii_counts_none() -> None:
    skeleton = {"nodes": [[0, 0, 0], [0, 0, 1]], "parent": [-1, 0]}
    np.testing.assert_array_equal(sample_radii(skeleton, np.zeros((2, 3))), [0.0, 0.0])
    with_nan = {**skeleton, "radius": [np.nan, 0.02]}
    np.testing.assert_allclose(sample_radii(with_nan, np.array([[0, 0, 0], [0, 0, 1]])),
                               [0.0, 0.02])
