"""Triangle meshes of tubes: a polyline axis with a radius at every point.

Rings follow parallel-transport (rotation-minimising) frames, so a curved branch does not
twist; faces are oriented outward (counter-clockwise seen from outside).
"""

from __future__ import annotations

import numpy as np

Mesh = tuple[np.ndarray, np.ndarray]  # vertices (M, 3) float64, triangles (K, 3) int32


def tube_mesh(
    polyline: np.ndarray,
    radii: np.ndarray,
    sides: int = 12,
    cap_start: bool = True,
    cap_end: bool = True,
) -> Mesh:
    """Mesh of the tube around `polyline` (N, 3) with radii (N,); N >= 2 after dropping
    repeated points."""
    pts = np.asarray(polyline, dtype=float)
    r = np.asarray(radii, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or r.shape != (len(pts),):
        raise ValueError(f"polyline {pts.shape} and radii {r.shape} must be (N, 3) and (N,)")
    if sides < 3:
        raise ValueError(f"a tube needs at least 3 sides, got {sides}")
    keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9])
    pts, r = pts[keep], r[keep]
    if len(pts) < 2:
        raise ValueError("a tube needs at least two distinct polyline points")

    tangents = _point_tangents(pts)
    normals = _parallel_transport_normals(pts, tangents)
    binormals = np.cross(tangents, normals)
    theta = 2.0 * np.pi * np.arange(sides) / sides
    ring = np.cos(theta)[None, :, None] * normals[:, None, :] + (
        np.sin(theta)[None, :, None] * binormals[:, None, :]
    )
    vertices = (pts[:, None, :] + r[:, None, None] * ring).reshape(-1, 3)

    n = len(pts)
    i = np.arange(n - 1)[:, None]
    k = np.arange(sides)[None, :]
    a = i * sides + k
    b = i * sides + (k + 1) % sides
    c = a + sides
    d = b + sides
    # (a, b, c) and (b, d, c) face outward for rings running counter-clockwise about T.
    tris = [np.stack([a, b, c], -1).reshape(-1, 3), np.stack([b, d, c], -1).reshape(-1, 3)]
    extra = []
    if cap_start:
        centre = len(vertices) + len(extra)
        extra.append(pts[0])
        tris.append(np.stack([np.full(sides, centre), (k[0] + 1) % sides, k[0]], -1))
    if cap_end:
        centre = len(vertices) + len(extra)
        extra.append(pts[-1])
        last = (n - 1) * sides
        tris.append(np.stack([np.full(sides, centre), last + k[0], last + (k[0] + 1) % sides], -1))
    if extra:
        vertices = np.vstack([vertices, np.asarray(extra)])
    return vertices, np.vstack(tris).astype(np.int32)


def concatenate_meshes(meshes: list[Mesh]) -> Mesh:
    """One mesh holding all of `meshes` (triangle indices offset)."""
    if not meshes:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int32)
    offsets = np.cumsum([0] + [len(v) for v, _ in meshes[:-1]])
    vertices = np.vstack([v for v, _ in meshes])
    triangles = np.vstack([t + o for (_, t), o in zip(meshes, offsets, strict=True)])
    return vertices, triangles.astype(np.int32)


def _point_tangents(pts: np.ndarray) -> np.ndarray:
    seg = np.diff(pts, axis=0)
    seg /= np.linalg.norm(seg, axis=1, keepdims=True)
    t = np.vstack([seg[:1], seg[:-1] + seg[1:], seg[-1:]])
    norm = np.linalg.norm(t, axis=1, keepdims=True)
    # A hairpin (opposite segments) has no mean direction: use the outgoing segment.
    fallback = np.vstack([seg, seg[-1:]])
    return np.where(norm > 1e-9, t / np.maximum(norm, 1e-12), fallback)


def _parallel_transport_normals(pts: np.ndarray, tangents: np.ndarray) -> np.ndarray:
    """Unit normals by the double-reflection method (Wang et al. 2008); one short loop over
    the rings, every ring's vertices are then placed at once."""
    t0 = tangents[0]
    helper = np.array([1.0, 0.0, 0.0]) if abs(t0[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    n = np.cross(t0, helper)
    n /= np.linalg.norm(n)
    normals = np.empty_like(tangents)
    normals[0] = n
    for i in range(len(pts) - 1):
        v1 = pts[i + 1] - pts[i]
        c1 = v1 @ v1
        n_l = n - (2.0 / c1) * (v1 @ n) * v1
        t_l = tangents[i] - (2.0 / c1) * (v1 @ tangents[i]) * v1
        v2 = tangents[i + 1] - t_l
        c2 = v2 @ v2
        n = n_l - 2.0 / c2 * (v2 @ n_l) * v2 if c2 > 1e-18 else n_l
        # Re-orthogonalise against drift.
        n = n - (n @ tangents[i + 1]) * tangents[i + 1]
        n /= np.linalg.norm(n)
        normals[i + 1] = n
    return normals
