"""Connected components of an undirected graph given by its edges, labelled as scipy's
`connected_components(..., directed=False)` labels them (0, 1, ... in the order of each
component's lowest node), without importing scipy.sparse.csgraph: that package loads
scipy.sparse.linalg as well (about 20 ms of every `station process` start), and building
its sparse matrix cost more than the search on the skeleton's dense clusters.

Minimum-label propagation with pointer jumping: every node points at a node of lower or
equal index in its component; each round hooks the two ends' roots to the lower one and
then follows pointers until every node points at a root. Each component ends at its
lowest node, whatever the order of the edges, so the labels are scipy's.
"""

from __future__ import annotations

import numpy as np


def component_labels(n: int, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """(n,) int32 component label of every node; edges rows[i] - cols[i]."""
    root = np.arange(n)
    a = np.asarray(rows, dtype=np.int64)
    b = np.asarray(cols, dtype=np.int64)
    while a.size:
        ra, rb = root[a], root[b]
        differ = ra != rb
        if not differ.any():
            break
        a, b, ra, rb = a[differ], b[differ], ra[differ], rb[differ]  # settled edges drop
        low = np.minimum(ra, rb)
        np.minimum.at(root, ra, low)
        np.minimum.at(root, rb, low)
        while True:  # pointer jumping: every node to its root
            up = root[root]
            if np.array_equal(up, root):
                break
            root = up
    _, labels = np.unique(root, return_inverse=True)
    return labels.astype(np.int32)
