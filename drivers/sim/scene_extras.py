"""What an orchard holds besides bare wood and the target balls: dead leaves left on,
weeds, a trellis post and wire. Meshes in the station frame, metres.
"""

from __future__ import annotations

import math

import numpy as np

from drivers.sim.tube_mesh import concatenate_meshes, tube_mesh

DEAD_LEAF_ALBEDO = (0.55, 0.44, 0.22)  # dry jujube leaves: yellow-brown
WEED_ALBEDO = (0.42, 0.40, 0.22)  # dry winter weeds
POST_ALBEDO = (0.62, 0.62, 0.60)  # concrete trellis post
WIRE_ALBEDO = (0.50, 0.50, 0.52)

Mesh = tuple[np.ndarray, np.ndarray]


def leaf_mesh(rng: np.random.Generator, centre: np.ndarray, length: float,
              width: float, sides: int = 8) -> Mesh:
    """One flat elliptic leaf blade (ray casting hits either face: it hides both ways)."""
    normal = rng.normal(size=3)
    normal /= np.linalg.norm(normal)
    helper = np.array([0.0, 0.0, 1.0]) if abs(normal[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(normal, helper)
    u /= np.linalg.norm(u)
    w = np.cross(normal, u)
    phi = 2.0 * math.pi * np.arange(sides) / sides
    rim = centre + 0.5 * length * np.cos(phi)[:, None] * u + 0.5 * width * np.sin(phi)[:, None] * w
    v = np.vstack([centre, rim])
    k = np.arange(sides)
    t = np.stack([np.zeros(sides, int), 1 + k, 1 + (k + 1) % sides], axis=1)
    return v, t.astype(np.int32)


def leaf_cluster(rng: np.random.Generator, centre: np.ndarray, radius: float,
                 n_leaves: int) -> Mesh:
    """Dead leaves still hanging on a deciduous fruiting branchlet: blades 3-6 cm long,
    1.5-3 cm wide, scattered in a ball of `radius` (the branchlet itself, 1-2 mm thick,
    is below the sensor's resolution at 2 m and left out)."""
    meshes = []
    for _ in range(n_leaves):
        offset = rng.normal(size=3)
        offset *= radius * rng.uniform(0.0, 1.0) ** (1 / 3) / np.linalg.norm(offset)
        meshes.append(leaf_mesh(rng, centre + offset, rng.uniform(0.03, 0.06),
                                rng.uniform(0.015, 0.03)))
    return concatenate_meshes(meshes)


def weeds(rng: np.random.Generator, n_tufts: int, keep_clear: np.ndarray) -> Mesh:
    """Tufts of dry grass blades 10-30 cm tall around the tree, 0.15-1.3 m from the
    axis, off the ball stands' feet (`keep_clear`, (K, 2))."""
    meshes: list[Mesh] = []
    while len(meshes) < n_tufts:
        rho, az = rng.uniform(0.15, 1.3), rng.uniform(0.0, 2.0 * math.pi)
        foot = np.array([rho * math.cos(az), rho * math.sin(az), 0.0])
        if len(keep_clear) and np.linalg.norm(keep_clear - foot[:2], axis=1).min() < 0.15:
            continue
        blades = []
        for _ in range(int(rng.integers(4, 10))):
            h = rng.uniform(0.10, 0.30)
            lean = rng.normal(0.0, 0.25, 2)
            base = foot + np.append(rng.normal(0.0, 0.02, 2), 0.0)
            tip = base + np.array([lean[0] * h, lean[1] * h, h])
            side = np.cross(tip - base, [0.0, 0.0, 1.0] if abs(lean[0]) > 1e-6 else [1, 0, 0])
            side = 0.004 * side / max(np.linalg.norm(side), 1e-9)
            v = np.stack([base - side, base + side, tip])
            t = np.array([[0, 1, 2]], dtype=np.int32)
            blades.append((v, t))
        meshes.append(concatenate_meshes(blades))
    return concatenate_meshes(meshes)


def box_mesh(centre_xy: tuple[float, float], half: float, height: float) -> Mesh:
    """A square post from the ground up to `height`."""
    x, y = centre_xy
    xs, ys = (x - half, x + half), (y - half, y + half)
    v = np.array([[xs[i], ys[j], z] for z in (0.0, height) for j in (0, 1) for i in (0, 1)])
    f = [(0, 1, 5), (0, 5, 4), (1, 3, 7), (1, 7, 5), (3, 2, 6), (3, 6, 7), (2, 0, 4),
         (2, 4, 6), (4, 5, 7), (4, 7, 6)]
    return v, np.array(f, dtype=np.int32)


def wire_mesh(height: float, y: float, radius: float = 0.0015, half_length: float = 3.0,
              sag: float = 0.02) -> tuple[Mesh, np.ndarray]:
    """A trellis wire along the row (x), sagging slightly; also its axis samples."""
    x = np.linspace(-half_length, half_length, 61)
    z = height - sag * (1.0 - (x / half_length) ** 2)
    axis = np.stack([x, np.full_like(x, y), z], axis=1)
    return tube_mesh(axis, np.full(len(x), radius), sides=6), axis
