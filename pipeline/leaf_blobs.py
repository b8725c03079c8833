"""Detached clusters of dead leaves, left out of the skeleton's growth (issue 8).

A cluster of dead leaves in front of a branch hides that stretch of it from the camera
(docs/simulator.md, "occlusion: gap"); one on a lateral's end hides the end. Space
colonization grows into such a cluster as into wood: the primary's path then detours
through the leaves (its length, and so its cut, are wrong) or ends in them, and the
skeleton there lies off the wood. Seen by the Kinect, such a cluster is a compact blob of
points apart from the wood: blades at every angle fill a ball of a few centimetres, and
nothing of the thin twig that holds it is seen. What tells it from a piece of branch
seen between two occluders is its shape as a whole: a branch piece is a line (its
second and third principal spreads a few percent of the first), a leaf blob fills a
volume. A blob is a cluster of points linked closer than `leaf_blob_link` (the link is
made between the centroids of a grid of half that, so that its cost does not grow with
the density) that
- holds at least `leaf_blob_min_points` points and is not the cluster of the cloud's
  lowest point (the trunk's base);
- is compact: twice the root of three times its largest principal variance (the full
  length of a uniform segment) at most `leaf_blob_max_extent`, and at least
  `leaf_blob_min_extent` (a chunk no longer than a branch is thick has no shape to judge:
  a lateral's tip cut off by the cleaning measures like leaves);
- fills a volume: its smallest principal variance at least `leaf_blob_min_scatter` of the
  largest and the middle one at least `leaf_blob_min_spread` of it;
- is not a tube: the distances of its points from its main axis spread by at least
  `leaf_blob_min_fill` of their mean (a short thick branch piece seen all round passes
  the volume tests, but its points lie at one radius);
- is made of blades, not twigs: around its points (within `leaf_blob_blade_radius`) the
  middle principal variance is, at the median, at least `leaf_blob_min_planarity` of the
  largest. A tangle of fine twigs fills a volume too (a real wood-only cloud, WoodSKE's
  OR, has 78 such clusters), but each twig is a line.
On the hard sets' Kinect clouds (1.2 cm link) the rule takes 68 % of the gap clusters'
points and 0.11 % of the wood's (docs/pipeline-skeleton.md). Its points are kept in the
cloud and its surface, and counted as not reached. Pure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from pipeline.neighbour_pairs import ball_pairs
from pipeline.point_clusters import linked_clusters
from pipeline.skeleton_config import SkeletonConfig
from pipeline.voxel_thinning import voxel_centroids, voxel_labels

MIN_NEIGHBOURS = 5  # a point with fewer neighbours within the blade radius is not judged


@dataclass(frozen=True)
class LeafBlobs:
    mask: np.ndarray  # (N,) bool: the point lies in a leaf blob
    blobs: int  # how many blobs

    @property
    def points(self) -> int:
        return int(np.count_nonzero(self.mask))


def find_leaf_blobs(points: np.ndarray, cfg: SkeletonConfig) -> LeafBlobs:
    """The points of detached leaf blobs (module docstring); none when
    `leaf_blob_max_extent` is 0. The clusters are linked on the centroids of a grid of
    half the link (a dense cloud's own link graph has hundreds of pairs a point) and
    measured on the points."""
    pts = np.asarray(points, float).reshape(-1, 3)
    none = LeafBlobs(np.zeros(len(pts), dtype=bool), 0)
    if cfg.leaf_blob_max_extent <= 0 or len(pts) < 2 * cfg.leaf_blob_min_points:
        return none
    cell, cells = voxel_labels(pts, 0.5 * cfg.leaf_blob_link)
    labels = linked_clusters(voxel_centroids(pts, cell, cells), cfg.leaf_blob_link)[cell]
    count = np.bincount(labels)
    candidate = count >= cfg.leaf_blob_min_points
    candidate[labels[int(np.argmin(pts[:, 2]))]] = False
    if not candidate.any():
        return none
    keep = candidate[labels]
    sub, lab = pts[keep], labels[keep]
    ids = np.flatnonzero(candidate)
    lab = np.searchsorted(ids, lab)  # 0..k-1 over the candidates
    centred, cov = _group_covariances(lab, sub, len(ids))
    ev, vec = np.linalg.eigh(cov)  # ascending per cluster
    largest = np.maximum(ev[:, 2], 1e-18)
    extent = 2.0 * np.sqrt(3.0 * np.maximum(ev[:, 2], 0.0))
    blob = ((extent <= cfg.leaf_blob_max_extent) & (extent >= cfg.leaf_blob_min_extent)
            & (ev[:, 0] >= cfg.leaf_blob_min_scatter * largest)
            & (ev[:, 1] >= cfg.leaf_blob_min_spread * largest))
    for k in np.flatnonzero(blob):  # a few clusters: the shape tests one by one
        members = lab == k
        blob[k] = (_radial_spread(centred[members], vec[k, :, 2]) >= cfg.leaf_blob_min_fill
                   and _planarity(sub[members], cfg.leaf_blob_blade_radius)
                   >= cfg.leaf_blob_min_planarity)
    if not blob.any():
        return none
    is_blob = np.zeros(len(count), dtype=bool)
    is_blob[ids[blob]] = True
    return LeafBlobs(is_blob[labels], int(blob.sum()))


def _planarity(points: np.ndarray, radius: float) -> float:
    """Median over the points of the middle over the largest principal variance of their
    neighbours within `radius`: about 0.5 on a blade (a flat patch), 0.1-0.3 along a
    twig (a line)."""
    rows, cols = ball_pairs(cKDTree(points).query_ball_point(points, radius))
    ok = np.bincount(rows, minlength=len(points)) >= MIN_NEIGHBOURS
    if not ok.any():
        return 0.0
    _, cov = _group_covariances(rows, points[cols], len(points))
    ev = np.linalg.eigvalsh(cov[ok])
    return float(np.median(ev[:, 1] / np.maximum(ev[:, 2], 1e-18)))


def _group_covariances(groups: np.ndarray, values: np.ndarray,
                       count: int) -> tuple[np.ndarray, np.ndarray]:
    """(each value less its group's mean, (count, 3, 3) covariance of each group) for
    (M, 3) `values` in groups 0..count-1 (a cluster, or a point's neighbourhood)."""
    n = np.maximum(np.bincount(groups, minlength=count), 1).astype(float)
    mean = np.stack([np.bincount(groups, values[:, j], count) for j in range(3)], axis=1)
    centred = values - (mean / n[:, None])[groups]
    cov = np.empty((count, 3, 3))
    for a in range(3):
        for b in range(a, 3):
            cov[:, a, b] = cov[:, b, a] = np.bincount(
                groups, centred[:, a] * centred[:, b], count) / n
    return centred, cov


def _radial_spread(centred: np.ndarray, axis: np.ndarray) -> float:
    """Spread (std over mean) of the points' distances from their main axis: a branch
    piece's surface lies at one radius (about 0.1 with the sensor's noise), leaves fill
    the volume (0.3-0.5 on the hard set's gap clusters)."""
    radial = np.linalg.norm(centred - np.outer(centred @ axis, axis), axis=1)
    mean = float(radial.mean())
    return float(radial.std()) / mean if mean > 0.0 else 0.0
