"""Skeleton completeness and precision (issue 8) against reference axes or the cloud.

Only benchmarks and tests use this: processing never sees a reference.

- With reference axes (synthetic and simulated trees: polylines with radii; WoodSKE:
  reference skeleton points): **completeness** is the fraction of the reference axis
  the cloud shows (a cloud point within the local radius + 2 cm of the axis sample)
  that lies within `tol` (3 cm) of a skeleton edge; **precision** is the fraction of
  the skeleton's length within `tol` of the wood (distance to the axis <= radius + tol).
- Without a reference (AdTree's scans): **completeness** is the fraction of cloud points
  within `tol` of the wood surface the skeleton implies (distance to the nearest edge
  minus the local radius, the median distance of the points nearest that stretch of
  skeleton); **precision** is the fraction of skeleton samples with a cloud point within
  that local radius + `tol`. A proxy: say so when quoting it.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

SAMPLE_STEP = 0.005  # m between samples along axes and skeleton edges


@dataclass(frozen=True)
class SkeletonQuality:
    completeness: float
    precision: float
    skeleton_length: float  # m
    reference_length: float  # m of reference axis the cloud shows (0 without reference)


def sample_polylines(polylines: list[np.ndarray], radii: list[np.ndarray] | None = None,
                     step: float = SAMPLE_STEP) -> tuple[np.ndarray, np.ndarray]:
    """Points every `step` along each polyline, and the radius there (0 without radii)."""
    pts, rad, _ = sample_branches(polylines, radii, step)
    return pts, rad


def sample_branches(polylines: list[np.ndarray], radii: list[np.ndarray] | None = None,
                    step: float = SAMPLE_STEP) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """sample_polylines, and the index of the polyline each sample belongs to."""
    pts, rad, label = [], [], []
    for k, poly in enumerate(polylines):
        p = np.asarray(poly, float).reshape(-1, 3)
        if len(p) < 2:
            continue
        seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        t = np.arange(0.0, s[-1] + 1e-12, step)
        pts.append(np.column_stack([np.interp(t, s, p[:, i]) for i in range(3)]))
        r = np.zeros(len(p)) if radii is None else np.asarray(radii[k], float)
        rad.append(np.interp(t, s, r))
        label.append(np.full(len(t), k))
    if not pts:
        return np.zeros((0, 3)), np.zeros(0), np.zeros(0, dtype=np.int64)
    return np.concatenate(pts), np.concatenate(rad), np.concatenate(label)


def _seen_by_own_points(cloud: np.ndarray, axis_points: np.ndarray, radii: np.ndarray,
                        labels: np.ndarray, margin: float) -> np.ndarray:
    tree = cKDTree(axis_points)
    k = min(8, len(axis_points))
    d, idx = tree.query(cloud, k=k)
    d, idx = d.reshape(len(cloud), k), idx.reshape(len(cloud), k)
    best = np.argmin(d - radii[idx], axis=1)  # the surface the point most likely lies on
    point_label = labels[idx[np.arange(len(cloud)), best]]
    balls = cKDTree(cloud).query_ball_point(axis_points, radii + margin)
    return np.array([bool(len(b)) and bool(np.any(point_label[b] == lab))
                     for b, lab in zip(balls, labels, strict=True)])


def skeleton_samples(nodes: np.ndarray, parent: np.ndarray,
                     step: float = SAMPLE_STEP) -> np.ndarray:
    """Points every `step` along every skeleton edge (the nodes included)."""
    child = np.flatnonzero(parent >= 0)
    out = [nodes]
    for c in child:
        a, b = nodes[parent[c]], nodes[c]
        n = int(np.linalg.norm(b - a) / step)
        if n > 1:
            t = np.arange(1, n)[:, None] / n
            out.append(a + t * (b - a))
    return np.concatenate(out)


def against_reference(cloud: np.ndarray, nodes: np.ndarray, parent: np.ndarray,
                      axis_points: np.ndarray, axis_radii: np.ndarray,
                      tol: float = 0.03, seen_margin: float = 0.02,
                      axis_labels: np.ndarray | None = None) -> SkeletonQuality:
    """Completeness / precision against reference axis samples with their radii. With
    `axis_labels` (the branch of each sample), a sample counts as seen only through
    points of its own branch (nearest to it by distance minus radius): the parent's
    surface does not make the first centimetres of an unseen lateral "seen"."""
    skel = skeleton_samples(nodes, parent)
    if axis_labels is None:
        d_cloud, _ = cKDTree(cloud).query(axis_points)
        seen = d_cloud <= axis_radii + seen_margin
    else:
        seen = _seen_by_own_points(cloud, axis_points, axis_radii, axis_labels,
                                   seen_margin)
    d_cover, _ = cKDTree(skel).query(axis_points[seen])
    d_prec, near = cKDTree(axis_points).query(skel)
    length = float(np.linalg.norm(nodes[parent >= 0] - nodes[parent[parent >= 0]],
                                  axis=1).sum())
    return SkeletonQuality(
        completeness=float(np.mean(d_cover <= tol)) if seen.any() else 0.0,
        precision=float(np.mean(d_prec <= axis_radii[near] + tol)),
        skeleton_length=length,
        reference_length=float(seen.sum() * SAMPLE_STEP))


def local_radius(axis_points: np.ndarray, cloud: np.ndarray) -> tuple[np.ndarray,
                                                                     np.ndarray, np.ndarray]:
    """Per axis sample, the median distance of the cloud points nearest to it, smoothed
    over 5 cm of axis so a sample with a handful of points does not decide alone (0
    where no point is near); and each cloud point's distance and nearest sample."""
    d, near = cKDTree(axis_points).query(cloud)
    order = np.argsort(near, kind="stable")
    bounds = np.searchsorted(near[order], np.arange(len(axis_points) + 1))
    own = np.array([np.median(d[order[a:b]]) if b > a else np.nan
                    for a, b in itertools.pairwise(bounds)])
    neigh = cKDTree(axis_points).query_ball_point(axis_points, 0.05)
    radius = np.array([np.nanmedian(own[n]) if np.isfinite(own[n]).any() else 0.0
                       for n in neigh])
    return radius, d, near


def against_cloud(cloud: np.ndarray, nodes: np.ndarray, parent: np.ndarray,
                  tol: float = 0.03) -> SkeletonQuality:
    """The reference-free proxy (module docstring)."""
    skel = skeleton_samples(nodes, parent)
    radius, d, near = local_radius(skel, cloud)
    covered = d <= radius[near] + tol
    d_skel, _ = cKDTree(cloud).query(skel)
    length = float(np.linalg.norm(nodes[parent >= 0] - nodes[parent[parent >= 0]],
                                  axis=1).sum())
    return SkeletonQuality(completeness=float(covered.mean()),
                           precision=float(np.mean(d_skel <= radius + tol)),
                           skeleton_length=length, reference_length=0.0)
