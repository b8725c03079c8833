"""The same tree at more points: jittered copies of each point within its local surface.

Each copy of a point moves only in the tangent plane of its neighbourhood (PCA of its k
nearest neighbours), by a Gaussian step of half the local point spacing, and keeps the
point's colour: the geometry (surface, branch radii, gaps) stays that of the scan; only
the sampling density grows, as with a closer or denser scanner. Benchmarks only.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def densify(points: np.ndarray, colors: np.ndarray | None, target: int, seed: int = 0,
            k: int = 10) -> tuple[np.ndarray, np.ndarray | None]:
    """About `target` points (at least the input) on the input's surface."""
    pts = np.asarray(points, float)
    n = len(pts)
    copies = int(np.ceil(target / n)) - 1
    if copies <= 0:
        return pts, colors
    rng = np.random.default_rng(seed)
    dist, idx = cKDTree(pts).query(pts, k=k + 1)
    spacing = dist[:, 1:4].mean(axis=1)
    nb = pts[idx]  # (n, k+1, 3)
    centred = nb - nb.mean(axis=1, keepdims=True)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    u, v = vt[:, 0], vt[:, 1]  # the two largest directions span the tangent plane
    out = [pts]
    for _ in range(copies):
        a = rng.normal(0.0, 0.5, n) * spacing
        b = rng.normal(0.0, 0.5, n) * spacing
        out.append(pts + a[:, None] * u + b[:, None] * v)
    dense = np.concatenate(out)[:target]
    cols = None if colors is None else np.tile(np.asarray(colors), (copies + 1, 1))[:target]
    return dense, cols
