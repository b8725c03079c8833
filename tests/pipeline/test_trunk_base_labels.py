"""The trunk slice's clustering (issue 11: a boolean matrix instead of a sparse graph)
gives scipy's connected components of cKDTree.query_pairs, label for label."""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from pipeline.trunk_base import ROW_BLOCK, _labels


def _reference(points: np.ndarray, link: float) -> np.ndarray:
    pairs = cKDTree(points).query_pairs(link, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                       shape=(len(points), len(points)))
    return connected_components(graph, directed=False)[1]


def test_labels_are_scipys_connected_components() -> None:
    rng = np.random.default_rng(11)
    several = 0
    for trial in range(120):
        k = int(rng.integers(1, 6))
        size = int(rng.integers(1, 3 * ROW_BLOCK // k))  # also more rows than one block
        pts = np.vstack([rng.normal(scale=2.0, size=3)
                         + rng.normal(scale=rng.uniform(0.01, 0.2), size=(size, 3))
                         for _ in range(k)])
        if trial % 4 == 0:
            pts = np.round(pts, 2)  # duplicates and equal coordinates
        link = float(rng.uniform(0.01, 0.3))
        want = _reference(pts, link)
        got = _labels(pts, link)
        assert got.dtype == want.dtype
        assert np.array_equal(got, want)
        several += int(want.max() > 0)
    assert several > 30  # many trials have more than one component


def test_a_strided_slice_and_a_single_point() -> None:
    rng = np.random.default_rng(12)
    pts = rng.normal(scale=0.1, size=(600, 3))[::3]
    assert np.array_equal(_labels(pts, 0.05), _reference(pts, 0.05))
    assert _labels(pts[:1], 0.05).tolist() == [0]
