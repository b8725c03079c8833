"""Synthetic jujube-like trees for the skeleton tests (test code only).

A tree is a set of branches, each a polyline axis with a radius at every vertex. The
cloud is sampled on the lateral surfaces of the truncated cones between vertices, with
Gaussian noise, without the points hidden inside another branch, without the grazing
bands that neither of two opposite views (-y and +y) sees, and with a few missing patches.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TrueBranch:
    kind: str  # "trunk", "primary", "lateral", "stub"
    axis: np.ndarray  # (K, 3), from the beginning point to the tip
    radius: np.ndarray  # (K,)

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.diff(self.axis, axis=0), axis=1).sum())

    def point_at(self, s: float) -> np.ndarray:
        """The axis point at arc length s from the beginning."""
        seg = np.linalg.norm(np.diff(self.axis, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        i = int(np.clip(np.searchsorted(cum, s) - 1, 0, len(seg) - 1))
        t = (s - cum[i]) / seg[i]
        return self.axis[i] + t * (self.axis[i + 1] - self.axis[i])


@dataclass(frozen=True)
class TrueTree:
    branches: tuple[TrueBranch, ...]

    def of_kind(self, kind: str) -> list[TrueBranch]:
        return [b for b in self.branches if b.kind == kind]

    @property
    def root_radius(self) -> float:
        return float(self.of_kind("trunk")[0].radius[0])


def direction(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """Unit vector at an azimuth (from +x, counter-clockwise) and elevation, degrees."""
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    return np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


def line_branch(start: np.ndarray, along: np.ndarray | tuple[float, float, float],
                length: float, r0: float, r1: float, kind: str, n: int = 8) -> TrueBranch:
    """A straight branch of `n` axis points from `start` along `along` (normalised), its
    radius tapering linearly from r0 to r1."""
    d = np.asarray(along, dtype=float) / np.linalg.norm(along)
    return TrueBranch(kind, start + np.linspace(0.0, length, n)[:, None] * d,
                      np.linspace(r0, r1, n))


def _curved_axis(start: np.ndarray, az: float, el: float, length: float, bend_deg: float,
                 n: int = 12) -> np.ndarray:
    """A polyline whose elevation changes linearly by bend_deg from start to end."""
    pts = [start]
    step = length / n
    for i in range(n):
        d = direction(az, el + bend_deg * (i + 0.5) / n)
        pts.append(pts[-1] + step * d)
    return np.array(pts)


def _branch(kind: str, axis: np.ndarray, r0: float, r1: float) -> TrueBranch:
    seg = np.linalg.norm(np.diff(axis, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
    return TrueBranch(kind, axis, r0 + (r1 - r0) * s)


def jujube_tree(with_stub: bool = True) -> TrueTree:
    """Trunk 0.45 m, three primaries 0.85-1.15 m (one from an inner trunk point, two from
    the top), laterals 0.12-0.35 m, and optionally a 0.30 m dead stub at a trunk fork."""
    trunk_axis = np.array([[0.0, 0.0, 0.0], [0.005, 0.0, 0.15], [0.01, 0.005, 0.30],
                           [0.01, 0.01, 0.45]])
    trunk = _branch("trunk", trunk_axis, 0.038, 0.032)
    top, inner = trunk_axis[-1], trunk_axis[2]
    p1 = _branch("primary", _curved_axis(inner, 10.0, 40.0, 1.0, 15.0), 0.020, 0.008)
    p2 = _branch("primary", _curved_axis(top, 130.0, 50.0, 0.85, 10.0), 0.019, 0.008)
    p3 = _branch("primary", _curved_axis(top, 250.0, 45.0, 1.15, 12.0), 0.021, 0.008)
    branches = [trunk, p1, p2, p3]
    laterals = [(p1, 0.35, 100.0, 20.0, 0.25), (p1, 0.65, -80.0, 10.0, 0.18),
                (p2, 0.45, 220.0, 25.0, 0.30), (p3, 0.30, 160.0, 15.0, 0.35),
                (p3, 0.70, 330.0, 20.0, 0.12)]
    for parent, frac, az, el, length in laterals:
        start = parent.point_at(frac * parent.length)
        branches.append(_branch("lateral", _curved_axis(start, az, el, length, 0.0, n=4),
                                0.008, 0.005))
    if with_stub:
        stub = _curved_axis(trunk_axis[1] + [0, 0, 0.08], 300.0, 30.0, 0.30, 0.0, n=4)
        branches.append(_branch("stub", stub, 0.012, 0.009))
    return TrueTree(tuple(branches))


def straight_branch(length: float = 1.0, radius: float = 0.02) -> TrueTree:
    axis = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, length]])
    return TrueTree((_branch("trunk", axis, radius, radius),))


def _segments(tree: TrueTree) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    a = np.concatenate([b.axis[:-1] for b in tree.branches])
    c = np.concatenate([b.axis[1:] for b in tree.branches])
    ra = np.concatenate([b.radius[:-1] for b in tree.branches])
    rc = np.concatenate([b.radius[1:] for b in tree.branches])
    return a, c, ra, rc


def axis_distance(tree: TrueTree, points: np.ndarray,
                  kinds: tuple[str, ...] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Distance of each point to the nearest true axis, and that axis' local radius."""
    sel = TrueTree(tuple(b for b in tree.branches if kinds is None or b.kind in kinds))
    if len(points) > 8192:  # bound the (points x segments x 3) temporaries
        parts = [axis_distance(tree, points[i:i + 8192], kinds)
                 for i in range(0, len(points), 8192)]
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
    a, c, ra, rc = _segments(sel)
    ab = c - a
    t = np.einsum("pkj,kj->pk", points[:, None, :] - a[None], ab) / np.einsum("kj,kj->k", ab, ab)
    t = np.clip(t, 0.0, 1.0)
    foot = a[None] + t[..., None] * ab[None]
    d = np.linalg.norm(points[:, None, :] - foot, axis=2)
    k = np.argmin(d, axis=1)
    rows = np.arange(len(points))
    return d[rows, k], (ra[k] + t[rows, k] * (rc[k] - ra[k]))


def sample_cloud(tree: TrueTree, seed: int = 0, density: float = 80_000.0,
                 noise: float = 0.0015, n_holes: int = 6, hole_radius: float = 0.025,
                 grazing: float = 0.2) -> np.ndarray:
    """Surface points (N, 3): `density` points per m2 before the hidden and unseen ones go."""
    rng = np.random.default_rng(seed)
    a, c, ra, rc = _segments(tree)
    chunks = []
    for k in range(len(a)):
        axis = c[k] - a[k]
        length = float(np.linalg.norm(axis))
        w = axis / length
        helper = np.array([1.0, 0.0, 0.0]) if abs(w[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        u = np.cross(w, helper)
        u /= np.linalg.norm(u)
        v = np.cross(w, u)
        n = int(density * np.pi * (ra[k] + rc[k]) * length)
        t = rng.random(n)
        phi = rng.random(n) * 2 * np.pi
        r = ra[k] + t * (rc[k] - ra[k])
        normal = np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v
        pts = a[k] + t[:, None] * axis + r[:, None] * normal
        keep = np.abs(normal[:, 1]) > grazing  # neither view sees the grazing sides
        chunks.append(pts[keep])
    pts = np.concatenate(chunks)
    d, rad = axis_distance(tree, pts)
    pts = pts[d > rad - 1e-4]  # drop the surface hidden inside another branch
    if n_holes:
        centres = pts[rng.choice(len(pts), n_holes, replace=False)]
        far = np.min(np.linalg.norm(pts[:, None] - centres[None], axis=2), axis=1) > hole_radius
        pts = pts[far]
    pts = pts + rng.normal(0.0, noise, pts.shape)
    return pts[rng.permutation(len(pts))]
