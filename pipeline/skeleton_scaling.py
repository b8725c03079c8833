"""Size-dependent skeleton parameters scaled to the tree (issue 8).

The paper's lengths (R = 8.2 cm, D = 4 cm, Rd = 6 cm) fit a jujube trunk of 3-5 cm radius
scanned by a Kinect V2 at about 1 m (5 mm point spacing after fusion). On a trunk of
radius r an axis node only sees the ring if R > r, and the paper's R ~ 2 r, D ~ r,
Rd ~ 1.5 r; a cloud much sparser than the paper's needs R to hold enough points. So with
`scale = "auto"` every size-dependent length is multiplied by

    factor = max(radius factor, spacing factor), at most FACTOR_MAX
    radius factor = 1 for 3 cm <= r <= 5 cm, else r / 4 cm (the paper's R ~ 2 r)
    spacing factor = spacing / 1 cm, at least 1

so lengths only grow: a thinner trunk (a young tree) keeps the paper's values, which
its own R ~ 2 r would shrink below what a Kinect cloud's noise and holes allow.

so that a jujube-sized trunk at the paper's spacing keeps exactly the paper's values.
These are the root's lengths. With `taper` on, each new node's lengths follow the radius
of the section fitted at it (radius factor), never above its parent's, at most 20 %
smaller per step, and never below taper_floor: a big tree's thin branches are grown with
lengths that fit them, a jujube keeps the paper's values everywhere.
The trunk radius is a circle fit of the lowest 10 cm of the cloud (its trunk cluster,
pipeline.trunk_base);
the spacing is the median nearest-neighbour distance of a fixed subsample.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial import cKDTree

from pipeline.skeleton_config import SkeletonConfig
from pipeline.skeleton_refine import circle_fit_2d
from pipeline.trunk_base import trunk_slice

JUJUBE_TRUNK_RADIUS = (0.03, 0.05)  # m: the trunks the paper's values were set for
JUJUBE_REFERENCE_RADIUS = 0.04  # m: outside that band lengths scale as r / 4 cm
PAPER_SPACING_MAX = 0.01  # m: spacing up to which R = 8.2 cm holds enough points
FACTOR_MAX = 12.0  # R = 1 m: beyond, a cloud is not a tree this station can prune
TRUNK_SLICE = (0.02, 0.12)  # m above the lowest point: above ground contact and flare
TRUNK_LINK = 0.15  # m: slice points closer than this belong to one object (the gap
# between two views' arcs at a big trunk's flanks is about 10 cm)
# A weed, a post or a ball stand within 15 cm of a thin trunk joins its cluster and the
# union is no ring: then the slice is clustered again with shorter links (a jujube
# trunk's two arcs are at most a few cm apart). The arcs two opposite views see of a
# trunk of radius r leave gaps of about r at its flanks, so a ring linked whole at a
# link L has r <= RING_PER_LINK * L; a bigger "ring" at a short link is a chance blob
# (the bottom of a bush). Nor is a ring under MIN_FINE_RING a trunk there: one twig of a
# bush standing upright (2-7 mm), where a young jujube's trunk is 1.2-2 cm in radius.
FINER_LINKS = (0.05, 0.025)  # m
RING_PER_LINK = 1.5
MIN_FINE_RING = 0.01  # m
# A trunk's foot can be too sparse for a ring after ground removal and outlier filtering
# (AdTree's tree33: 33 points in its lowest slice) or hidden in grass: while a slice holds
# fewer than SPARSE_SLICE points the next one up, to 30 cm above the lowest point, is
# tried. A slice that holds more and is no ring ends the search: a bush's bottom (600-1700
# points in the test clouds) lifted would show blobs that pass for rings.
SLICE_LIFTS = (0.0, 0.1, 0.2)  # m
SPARSE_SLICE = 60  # points (a Kinect-scanned jujube trunk's slice: 178 or more)
SPACING_SAMPLE = 4000  # points used to measure the spacing (deterministic stride)
# A trunk section: most of its points on the fitted circle, around much of it (two
# opposite views see some 300 deg of a trunk; a wall or one face of a post far less).
RING_BAND, MIN_ON_RING, MIN_SECTORS = 0.2, 0.6, 6  # of 12 sectors of 30 deg
# A leaning trunk's slice (_upright): the two halves' circles of about one radius, and a
# lean no steeper than this (beyond, processing calls the tree lying on its side).
MAX_HALF_RADIUS_RATIO = 1.25
MAX_LEAN_RAD = np.radians(30.0)
SCALED_FIELDS = ("search_radius", "step", "deletion_radius", "recentre_max_shift",
                 "root_slice_height", "bridge_max_gap")


def median_spacing(points: np.ndarray, tree: cKDTree | None = None) -> float:
    """Median distance from a point to its nearest neighbour (fixed-stride subsample);
    `tree` is the points' KD-tree when the caller has one."""
    if len(points) < 2:
        return 0.0
    stride = max(1, len(points) // SPACING_SAMPLE)
    d, _ = (tree or cKDTree(points)).query(points[::stride], k=2)
    return float(np.median(d[:, 1]))


def trunk_radius(points: np.ndarray) -> float | None:
    """Radius of the lowest trunk section (trimmed circle fit of its trunk cluster in
    plan view), or None when the slice holds no trunk: a poor fit, too few of the slice's
    points on the circle (a filled patch: the bottom of a bush, noise, the ground) or
    points on too small an arc of it (a wall, a post's face). The cluster is taken with
    TRUNK_LINK, then FINER_LINKS while it is no ring (clutter beside the trunk); the
    slice is lifted by SLICE_LIFTS while none is (a sparse or hidden foot)."""
    z0 = float(points[:, 2].min())
    for lift in SLICE_LIFTS:
        lo, hi = z0 + TRUNK_SLICE[0] + lift, z0 + TRUNK_SLICE[1] + lift
        for link in (TRUNK_LINK, *FINER_LINKS):
            cluster = trunk_slice(points, lo, hi, link)
            radius = _ring_radius(cluster[:, :2])
            if radius is None:  # a leaning trunk's slice smears into an oval in plan
                upright = _upright(cluster)
                radius = None if upright is None else _ring_radius(upright)
            if radius is not None and (
                    link == TRUNK_LINK or MIN_FINE_RING <= radius <= RING_PER_LINK * link):
                return radius
        if np.count_nonzero((points[:, 2] >= lo) & (points[:, 2] <= hi)) >= SPARSE_SLICE:
            return None  # a slice full enough to show a ring, and none: no trunk
    return None


def _circular(radius: float, rms: float) -> bool:
    """Whether a circle fit (radius, RMS radial residual) is a good one: a section's
    points within 30 % of its radius + 2 mm of the circle on average."""
    return bool(np.isfinite(radius) and np.isfinite(rms) and radius > 0
                and rms <= 0.3 * radius + 0.002)


def _upright(slice_points: np.ndarray) -> np.ndarray | None:
    """Plan-view points of a leaning trunk's slice with the lean taken out, None when the
    slice does not look like one. A trunk leaning 14 degrees drifts 2.5 cm over a 10 cm
    slice, about a young trunk's radius, so its plan view is an oval with too few points
    on any circle (held-out hard tree 65: 2.4 cm trunk, 53 % on the ring, "no trunk",
    FAIL). Each half of the slice must then be a circle of its own (a fit as good as
    _ring_radius asks), the two of about one radius (within MAX_HALF_RADIUS_RATIO) and
    their centres' drift a lean of at most MAX_LEAN_RAD; each point is moved back by its
    height's share of that drift. The bottom of a bush makes no such pair."""
    if len(slice_points) < 24:  # two halves of 12 (below); an empty slice has no median
        return None
    z = slice_points[:, 2]
    mid = float(np.median(z))
    halves = [slice_points[z <= mid], slice_points[z > mid]]
    if min(len(h) for h in halves) < 12:
        return None
    fits = [circle_fit_2d(h[:, :2]) for h in halves]
    (c_low, r_low, _), (c_high, r_high, _) = fits
    if not all(_circular(radius, rms) for _, radius, rms in fits):
        return None
    if max(r_low, r_high) > MAX_HALF_RADIUS_RATIO * min(r_low, r_high):
        return None
    dz = float(halves[1][:, 2].mean() - halves[0][:, 2].mean())
    if dz <= 0:
        return None
    drift = (c_high - c_low) / dz
    if float(np.linalg.norm(drift)) > np.tan(MAX_LEAN_RAD):
        return None
    return slice_points[:, :2] - np.outer(z - mid, drift)


def _ring_radius(xy: np.ndarray) -> float | None:
    """The circle's radius if these plan-view points form a trunk's ring, else None."""
    if len(xy) < 12:
        return None
    centre, radius, _ = circle_fit_2d(xy)
    for _ in range(3):  # trim what is off the circle (a twig, a stand), refit
        res = np.abs(np.linalg.norm(xy - centre, axis=1) - radius)
        keep = res < max(3.0 * float(np.median(res)), 0.002)
        if keep.sum() < 12:
            return None
        centre, radius, rms = circle_fit_2d(xy[keep])
    if not _circular(radius, rms):
        return None
    rel = xy - centre
    on_ring = np.abs(np.linalg.norm(rel, axis=1) - radius) < max(RING_BAND * radius, 0.005)
    sectors = np.unique(np.arctan2(rel[on_ring, 1], rel[on_ring, 0]) // (np.pi / 6))
    if on_ring.mean() < MIN_ON_RING or len(sectors) < MIN_SECTORS:
        return None
    return radius


def radius_factor(radius: float) -> float:
    """How much bigger than a jujube trunk a branch of this radius is (1 in the band)."""
    lo, hi = JUJUBE_TRUNK_RADIUS
    return 1.0 if lo <= radius <= hi else radius / JUJUBE_REFERENCE_RADIUS


def spacing_factor(spacing: float) -> float:
    return max(1.0, spacing / PAPER_SPACING_MAX)


def scale_factor(radius: float | None, spacing: float) -> float:
    by_radius = 1.0 if radius is None else radius_factor(radius)
    return float(min(max(by_radius, spacing_factor(spacing)), FACTOR_MAX))


def taper_floor(factor: float, spacing: float) -> float:
    """Smallest factor a node of a tapering tree may have: never below what the spacing
    needs, nor below the paper's values unless the trunk itself is smaller than a
    jujube's (so a jujube keeps the paper's values everywhere)."""
    return float(min(factor, max(spacing_factor(spacing), min(1.0, factor))))


def effective_config(points: np.ndarray, config: SkeletonConfig,
                     tree: cKDTree | None = None) -> tuple[SkeletonConfig, dict[str, float]]:
    """The configuration growth uses, and the figures to record with the skeleton:
    measured trunk radius (nan if not measured), spacing, factor and each scaled length."""
    spacing = median_spacing(points, tree)
    radius = trunk_radius(points)
    factor = scale_factor(radius, spacing) if config.scale == "auto" else 1.0
    scaled = {name: getattr(config, name) * factor for name in SCALED_FIELDS}
    # What hides a branch (another branch, a leaf) is no smaller on a small tree.
    scaled["bridge_max_gap"] = config.bridge_max_gap * max(factor, 1.0)
    cfg = dataclasses.replace(config, **scaled)
    record = {"trunk_radius": float("nan") if radius is None else radius,
              "point_spacing": spacing, "scale_factor": factor,
              "taper_floor": taper_floor(factor, spacing) if config.taper else factor}
    record.update({name: float(getattr(cfg, name)) for name in SCALED_FIELDS})
    return cfg, record
