"""Point clouds of dead-leaf clusters and branch pieces for the leaf tests."""

from __future__ import annotations

import numpy as np


def leaf_ball(centre: np.ndarray, seed: int, leaves: int = 12, radius: float = 0.05,
              per_leaf: int = 60) -> np.ndarray:
    """Flat blades 4 x 2 cm at random orientations within `radius` of `centre`."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(leaves):
        c = centre + rng.normal(size=3) * radius / 2
        u, v = np.linalg.qr(rng.normal(size=(3, 3)))[0][:, :2].T
        s = rng.uniform(-1, 1, size=(per_leaf, 2))
        out.append(c + np.outer(s[:, 0] * 0.02, u) + np.outer(s[:, 1] * 0.01, v))
    return np.concatenate(out)


def tube(a: np.ndarray, b: np.ndarray, radius: float, n: int, seed: int) -> np.ndarray:
    """Points on a cylinder's surface from a to b."""
    rng = np.random.default_rng(seed)
    axis = (b - a) / np.linalg.norm(b - a)
    u = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    w = np.cross(axis, u)
    t, phi = rng.uniform(0, 1, n), rng.uniform(0, 2 * np.pi, n)
    return (a + np.outer(t, b - a) + radius * (np.outer(np.cos(phi), u)
                                               + np.outer(np.sin(phi), w)))
