"""Connected components without scipy.sparse.csgraph: scipy's labels, label for label."""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from pipeline.graph_components import component_labels


def _scipy(n: int, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    return connected_components(graph, directed=False)[1]


def test_random_graphs_with_loops_duplicates_and_isolated_nodes() -> None:
    rng = np.random.default_rng(21)
    several = 0
    for _ in range(300):
        n = int(rng.integers(1, 300))
        m = int(rng.integers(0, 2 * n))
        rows, cols = rng.integers(0, n, m), rng.integers(0, n, m)
        want = _scipy(n, rows, cols)
        got = component_labels(n, rows, cols)
        assert got.dtype == want.dtype
        assert np.array_equal(got, want)
        several += int(1 < want.max() < n - 1)
    assert several > 100


def test_point_clusters_as_the_skeleton_builds_them() -> None:
    rng = np.random.default_rng(22)
    pts = np.vstack([rng.normal(c, 0.02, (400, 3)) for c in rng.uniform(0, 1, (8, 3))])
    pairs = cKDTree(pts).query_pairs(0.01, output_type="ndarray")
    want = _scipy(len(pts), pairs[:, 0], pairs[:, 1])
    assert np.array_equal(component_labels(len(pts), pairs[:, 0], pairs[:, 1]), want)
    # A long chain needs many rounds of hooking: still the lowest node's label.
    chain = rng.permutation(500)
    assert not component_labels(500, chain[:-1], chain[1:]).any()
    assert component_labels(3, np.zeros(0, int), np.zeros(0, int)).tolist() == [0, 1, 2]
