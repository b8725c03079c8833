"""The (query, neighbour) index pairs of a cKDTree ball query, flat, for vectorised work
over every neighbourhood at once (bincount sums, masks)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def ball_pairs(lists: Sequence[Sequence[int]]) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols): query index and neighbour index of every hit of
    `cKDTree.query_ball_point`'s lists, query by query."""
    counts = np.fromiter((len(ii) for ii in lists), dtype=np.int64, count=len(lists))
    rows = np.repeat(np.arange(len(lists)), counts)
    if counts.sum() == 0:
        return rows, np.zeros(0, dtype=np.int64)
    cols = np.concatenate([np.asarray(ii, dtype=np.int64) for ii in lists])
    return rows, cols
