"""Connected clusters of a point cloud: points closer than a link distance belong
together (single linkage). Pure."""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree


def linked_clusters(points: np.ndarray, link: float) -> np.ndarray:
    """A cluster label per point (0..k-1): two points closer than `link` share one."""
    pairs = cKDTree(points).query_pairs(link, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                       shape=(len(points), len(points)))
    return connected_components(graph, directed=False)[1]
