"""numpy's results for a few small statistics, bit for bit, without numpy's per-call
dispatch: the skeleton takes them hundreds of times on arrays of tens to hundreds of
values, where the dispatch is most of the cost (issue 11)."""

from __future__ import annotations

import numpy as np


def median(a: np.ndarray) -> float:
    """np.median of a 1-D float array, bit for bit (the same partition, the mean of the
    middle two as (a + b) / 2, NaN when a NaN is present), without its ~20 us of dispatch:
    a skeleton takes hundreds of trimmed fits, three medians each."""
    n = len(a)
    if n == 0:
        return float("nan")
    half = n // 2
    if n % 2:
        part = np.partition(a, [half, -1])
        mid = part[half]
    else:
        part = np.partition(a, [half - 1, half, -1])
        mid = (part[half - 1] + part[half]) / 2.0
    return float("nan") if np.isnan(part[-1]) else float(mid)


def radial_distance(xy: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """np.linalg.norm(xy - centre, axis=1) of (N, 2) points, bit for bit (the same
    squares, summed in the same order), without its dispatch."""
    d = xy - centre
    d *= d
    return np.sqrt(d[:, 0] + d[:, 1])
