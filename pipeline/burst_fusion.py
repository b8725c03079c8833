"""Fusion of a burst of depth frames taken at one platform position into one depth image.

Per pixel: the median of the valid depths (robust to the odd flying pixel), nothing where
the pixel is valid in too few frames (unstable returns: edges, dark or shiny bark), and
optionally nothing where the valid depths disagree (a pixel that flips between a twig
and the background would otherwise get a depth in between or either one at random).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from geometry.kinect_undistort import KinectImageError
from pipeline.burst_fusion_config import FusionConfig  # re-exported: the light config module


@lru_cache(maxsize=32)
def sorting_network(n: int) -> tuple[tuple[int, int], ...]:
    """Comparators (i < j) of Batcher's odd-even merge sort for n inputs (32 for a
    10-frame burst): built for the next power of two, minus the comparators that touch
    a padding position (padding holds +inf, which every comparator leaves in place)."""
    size = 1
    while size < n:
        size *= 2
    pairs = []
    p = 1
    while p < size:
        k = p
        while k >= 1:
            for j in range(k % p, size - k, 2 * k):
                for i in range(min(k, size - j - k)):
                    if (i + j) // (2 * p) == (i + j + k) // (2 * p):
                        pairs.append((i + j, i + j + k))
            k //= 2
        p *= 2
    return tuple((a, b) for a, b in pairs if b < n)


def _sort_frames(stack: np.ndarray) -> list[np.ndarray]:
    """The (F, pixels) array's values sorted ascending along the frames, as F rows;
    `stack` (a fresh array of the caller's) is sorted in place.

    A sorting network of whole-row minimum/maximum: the same order statistics as
    np.sort (no NaN reaches here), about twice as fast as sorting F values per pixel
    and without the transpose that sorting needs."""
    rows = list(stack)
    spare = np.empty_like(rows[0]) if rows else None
    for a, b in sorting_network(len(rows)):
        low = np.minimum(rows[a], rows[b], out=spare)
        np.maximum(rows[a], rows[b], out=rows[b])
        spare, rows[a] = rows[a], low
    return rows


def _sorted_median(rows: list[np.ndarray], count: np.ndarray) -> np.ndarray:
    """Median of the first `count` of each pixel's ascending-sorted values (`rows`, F
    arrays of pixels; invalid entries sorted to the end as +inf); garbage where
    count == 0."""
    lo = np.maximum((count - 1) // 2, 0)
    hi = np.maximum(count // 2, 0)
    a = rows[0].copy()
    b = rows[0].copy()
    for i, row in enumerate(rows[1:], start=1):
        np.copyto(a, row, where=lo == i)
        np.copyto(b, row, where=hi == i)
    return 0.5 * (a + b)


def fuse_depth_burst(depths: np.ndarray, config: FusionConfig) -> np.ndarray:
    """(H, W) float32 mm: per-pixel median of the valid (> 0, finite) depths of the (F, H, W)
    burst; 0 where fewer than min_valid_fraction * F frames are valid (at least one is
    always needed) or the spread exceeds max_spread_mm."""
    if depths.ndim != 3 or depths.shape[0] == 0:
        raise KinectImageError(f"depth burst must be (F, H, W) with F >= 1, got {depths.shape}")
    frames, height, width = depths.shape
    stack = np.asarray(depths, dtype=np.float32).reshape(frames, -1)
    valid = np.isfinite(stack) & (stack > 0.0)
    count = np.count_nonzero(valid, axis=0)
    inf = np.float32(np.inf)
    # Sorting with invalid = +inf puts the valid values first: the median is then an
    # index lookup, several times faster than np.nanmedian.
    median = _sorted_median(_sort_frames(np.where(valid, stack, inf)), count)
    needed = max(1, int(np.ceil(config.min_valid_fraction * frames - 1e-9)))
    keep = count >= needed
    if config.max_spread_mm > 0.0:
        # Invalid samples (NaN, inf) and empty pixels are masked out right here; their
        # arithmetic is meaningless, so its warnings are too.
        with np.errstate(invalid="ignore"):
            deviation = np.where(valid, np.abs(stack - median[None, :]), inf)
        mad = _sorted_median(_sort_frames(deviation), count)
        keep &= mad <= config.max_spread_mm
    fused = np.where(keep, median, np.float32(0.0)).astype(np.float32, copy=False)
    return fused.reshape(height, width)
