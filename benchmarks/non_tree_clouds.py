"""Clouds that are not trees, for the tree-likeness test: uniform noise, a wall, a bush,
an empty field. Station frame, metres, seeded (benchmarks and tests only)."""

from __future__ import annotations

import numpy as np


def uniform_cube(n: int, size: float = 2.0, seed: int = 0) -> np.ndarray:
    """n uniform random points in a cube of side `size` standing on the ground at the
    platform axis (x, y in [-size/2, size/2], z in [0, size])."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-size / 2, size / 2, (n, 3))
    pts[:, 2] += size / 2
    return pts


def wall(n: int = 40_000, width: float = 2.0, height: float = 2.0, noise: float = 0.004,
         seed: int = 0) -> np.ndarray:
    """A vertical wall across the platform (the x-z plane), as a depth camera sees it."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-width / 2, width / 2, n)
    z = rng.uniform(0.0, height, n)
    y = rng.normal(0.0, noise, n)
    return np.column_stack([x, y, z])


def bush(twigs: int = 400, points_per_twig: int = 120, seed: int = 0) -> np.ndarray:
    """A dense bush: many thin straight twigs in random directions from random points of
    a 0.6 m ball centred 0.7 m above the ground, sampled on their surfaces."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(twigs):
        start = rng.normal(0.0, 0.3, 3) + np.array([0.0, 0.0, 0.7])
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        length = rng.uniform(0.1, 0.4)
        radius = rng.uniform(0.002, 0.006)
        s = rng.uniform(0.0, length, points_per_twig)
        u = np.cross(d, (0.0, 0.0, 1.0) if abs(d[2]) < 0.9 else (1.0, 0.0, 0.0))
        u /= np.linalg.norm(u)
        v = np.cross(d, u)
        a = rng.uniform(0.0, 2 * np.pi, points_per_twig)
        ring = radius * (np.cos(a)[:, None] * u + np.sin(a)[:, None] * v)
        out.append(start + s[:, None] * d + ring + rng.normal(0.0, 0.002, (points_per_twig, 3)))
    pts = np.concatenate(out)
    return pts[pts[:, 2] > 0.0]


def empty_field(n: int = 30_000, size: float = 3.0, seed: int = 0) -> np.ndarray:
    """Ground with grass: most points on a slightly rough plane, a tenth on short tufts."""
    rng = np.random.default_rng(seed)
    ground = rng.uniform(-size / 2, size / 2, (n, 3))
    ground[:, 2] = rng.normal(0.0, 0.005, n)
    tufts = rng.uniform(-size / 2, size / 2, (n // 10, 3))
    tufts[:, 2] = rng.uniform(0.0, 0.12, n // 10)
    return np.concatenate([ground, tufts])


def house(n: int = 8_000, noise: float = 0.01, seed: int = 0) -> np.ndarray:
    """A house as a street scan sees it (AdTree's house.xyz is one): two walls of a 6 m x
    8 m box, 5 m high, and a gable roof to 8 m, sampled sparsely with 1 cm noise."""
    rng = np.random.default_rng(seed)
    k = n // 4
    u, v = rng.random((2, k))
    front = np.column_stack([-3.0 + 6.0 * u, np.full(k, -4.0), 5.0 * v])
    side = np.column_stack([np.full(k, -3.0), -4.0 + 8.0 * u, 5.0 * v])
    roofs = []
    for sign in (-1.0, 1.0):
        a, b = rng.random((2, k))
        x = sign * 3.0 * a
        roofs.append(np.column_stack([x, -4.0 + 8.0 * b, 8.0 - 3.0 * np.abs(x) / 3.0]))
    pts = np.concatenate([front, side, *roofs])
    return pts + rng.normal(0.0, noise, pts.shape)
