"""Metrics against the simulator's ground truth (ground_truth.json).

Only benchmarks and tests use this: processing never sees the truth.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


def registration_error(estimated: np.ndarray, true: np.ndarray,
                       points_station: np.ndarray) -> tuple[float, float]:
    """(mean, max) displacement in metres of a view's tree points between the estimated
    and the true transform. `points_station` are the view's points as processing placed
    them (estimated transform applied)."""
    nominal = (points_station - estimated[:3, 3]) @ estimated[:3, :3]  # undo the estimate
    moved = nominal @ true[:3, :3].T + true[:3, 3]
    d = np.linalg.norm(moved - points_station, axis=1)
    return float(d.mean()), float(d.max())


def _segments(polylines: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    a = np.concatenate([p[:-1] for p in polylines if len(p) > 1])
    b = np.concatenate([p[1:] for p in polylines if len(p) > 1])
    return a, b


def point_to_segments(points: np.ndarray, a: np.ndarray, b: np.ndarray,
                      chunk: int = 2048) -> tuple[np.ndarray, np.ndarray]:
    """Distance from each point to the nearest segment, and that segment's index."""
    points = np.asarray(points, float).reshape(-1, 3)
    ab = b - a
    len2 = np.maximum((ab * ab).sum(1), 1e-18)
    dist = np.empty(len(points))
    which = np.empty(len(points), dtype=np.int64)
    for s in range(0, len(points), chunk):
        p = points[s:s + chunk, None, :]
        t = np.clip(((p - a) * ab).sum(2) / len2, 0.0, 1.0)
        d = np.linalg.norm(p - (a + t[..., None] * ab), axis=2)
        which[s:s + chunk] = d.argmin(1)
        dist[s:s + chunk] = d.min(1)
    return dist, which


def resample(polyline: np.ndarray, step: float = 0.005) -> np.ndarray:
    p = np.asarray(polyline, float)
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    targets = np.arange(0.0, s[-1], step)
    out = np.empty((len(targets), 3))
    for k in range(3):
        out[:, k] = np.interp(targets, s, p[:, k])
    return out


def arc_length_of(point: np.ndarray, polyline: np.ndarray) -> tuple[float, float]:
    """(arc length along `polyline` of the point's projection, distance to the polyline)."""
    p = np.asarray(polyline, float)
    a, b = p[:-1], p[1:]
    d, i = point_to_segments(point[None], a, b)
    k = int(i[0])
    ab = b[k] - a[k]
    t = float(np.clip(np.dot(point - a[k], ab) / max(np.dot(ab, ab), 1e-18), 0.0, 1.0))
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    return float(seg[:k].sum() + t * seg[k]), float(d[0])


@dataclass
class TreeScore:
    skeleton_mean_distance: float  # m, skeleton nodes to the nearest true axis
    axis_coverage: float  # fraction of true trunk + primary axis length within 2 cm
    true_primaries: int
    found_primaries: int
    matched_primaries: int
    pruning_on_primary: int  # pruning points within radius + 1 cm of a true primary
    pruning_points: int
    along_errors: list[float]  # m, |arc length - 2/3 L| of each matched pruning point

    @property
    def precision(self) -> float:
        return self.matched_primaries / self.found_primaries if self.found_primaries else 0.0

    @property
    def recall(self) -> float:
        return self.matched_primaries / self.true_primaries if self.true_primaries else 1.0


def score_tree(truth: dict[str, Any], skeleton: dict[str, Any],
               pruning: dict[str, Any], coverage_tol: float = 0.02,
               match_tol: float = 0.04) -> TreeScore:
    """Compare skeleton.json / pruning_points.json with ground_truth.json."""
    branches = truth["branches"]
    axes = [np.asarray(b["polyline"], float) for b in branches]
    a, b = _segments(axes)
    nodes = np.asarray(skeleton["nodes"], float)
    node_d, _ = point_to_segments(nodes, a, b)

    parent = np.asarray(skeleton["parent"])
    edges = [(int(p), i) for i, p in enumerate(parent) if p >= 0]
    sa = nodes[[e[0] for e in edges]]
    sb = nodes[[e[1] for e in edges]]
    main = [np.asarray(x["polyline"], float) for x in branches
            if x["kind"] in ("trunk", "primary")]
    samples = np.concatenate([resample(p) for p in main])
    cover_d, _ = point_to_segments(samples, sa, sb) if edges else (np.full(len(samples), 1e9), 0)

    true_primaries = [x for x in branches if x["kind"] == "primary"]
    found = [br for br in pruning["branches"] if br["kind"] == "primary"]
    matches = _primary_matches(true_primaries, pruning, match_tol)
    on_primary, along = 0, []
    for pp in pruning["points"]:
        pos = np.asarray(pp["position"], float)
        on_primary += _on_true_primary(pos, true_primaries)
        j = matches.get(pp["branch_id"])
        if j is not None:
            along.append(_along_error(pos, true_primaries[j]))
    return TreeScore(
        skeleton_mean_distance=float(node_d.mean()),
        axis_coverage=float((cover_d <= coverage_tol).mean()),
        true_primaries=len(true_primaries), found_primaries=len(found),
        matched_primaries=len(matches), pruning_on_primary=on_primary,
        pruning_points=len(pruning["points"]), along_errors=along,
    )


# --- the hard-set benchmark's figures ----------------------------------------------------

WOOD_KINDS = ("trunk", "primary", "lateral", "dead")


def axis_samples(branches: list[dict[str, Any]], step: float = 0.005
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Every branch axis resampled at `step` with its radius: (N, 3) points, (N,) radii."""
    pts, radii = [], []
    for b in branches:
        p = np.asarray(b["polyline"], float)
        r = np.asarray(b["radii"], float)
        seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        q = np.linspace(0.0, s[-1], max(2, int(s[-1] / step) + 1))
        pts.append(np.stack([np.interp(q, s, p[:, k]) for k in range(3)], axis=1))
        radii.append(np.interp(q, s, r))
    return np.vstack(pts), np.concatenate(radii)


def surface_distance(points: np.ndarray, axis_pts: np.ndarray, axis_r: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Distance of each point to the wood surface (axis distance minus the radius, from
    the nearest axis samples) and the index of the axis sample it lies on."""
    from scipy.spatial import cKDTree

    # Enough neighbours that a thick branch is not crowded out by a thin one starting
    # on its axis.
    d, i = cKDTree(axis_pts).query(np.asarray(points, float).reshape(-1, 3), k=24)
    surf = d - axis_r[i]
    best = surf.argmin(axis=1)
    rows = np.arange(len(surf))
    return surf[rows, best], i[rows, best]


def skeleton_samples(skeleton: dict[str, Any], step: float = 0.005) -> np.ndarray:
    """Points along every skeleton edge, `step` apart (the nodes alone if no edges)."""
    nodes = np.asarray(skeleton.get("nodes", []), float).reshape(-1, 3)
    parent = np.asarray(skeleton.get("parent", []), int)
    out = [nodes]
    for i, p in enumerate(parent):
        if p < 0:
            continue
        a, b = nodes[p], nodes[i]
        n = max(1, int(np.linalg.norm(b - a) / step))
        t = np.linspace(0.0, 1.0, n + 1)[1:-1, None]
        out.append(a + t * (b - a))
    return np.vstack(out) if out else np.zeros((0, 3))


@dataclass
class WoodScore:
    seen_wood_points: int
    completeness: float  # seen wood within tol (+ its radius) of the skeleton
    precision: float  # skeleton within tol of the wood surface


def wood_score(truth: dict[str, Any], cloud: np.ndarray, skeleton: dict[str, Any],
               tol: float = 0.03, seen_band: float = 0.015) -> WoodScore:
    """Skeleton completeness and precision against the wood the cloud shows.

    Seen wood: the cloud's points within `seen_band` of the true wood surface of the
    scanned tree. A seen point is covered when the skeleton passes within `tol` of the
    branch axis where the point lies (a skeleton runs along the axis: a thick trunk's
    surface is a radius away from it). Precision: the share of
    the skeleton (sampled every 5 mm) within `tol` of the true wood surface."""
    from scipy.spatial import cKDTree

    branches = [b for b in truth["branches"] if b["kind"] in WOOD_KINDS]
    axis_pts, axis_r = axis_samples(branches)
    sd, on_axis = surface_distance(cloud, axis_pts, axis_r)
    seen = np.abs(sd) <= seen_band
    samples = skeleton_samples(skeleton)
    if len(samples) == 0 or not seen.any():
        return WoodScore(int(seen.sum()), 0.0, 0.0)
    d, _ = cKDTree(samples).query(axis_pts[on_axis[seen]])
    completeness = float((d <= tol).mean())
    skel_d, _ = surface_distance(samples, axis_pts, axis_r)
    return WoodScore(int(seen.sum()), completeness, float((skel_d <= tol).mean()))


@dataclass
class CutRecord:
    on_primary: bool  # within the true primary's radius + 1 cm
    along_error: float | None  # m along the matched true primary (None: not matched)
    cut_distance: float  # m to the nearest true cut point
    flagged: bool  # the pruning point carries flags


def cut_records(truth: dict[str, Any], pruning: dict[str, Any],
                match_tol: float = 0.04) -> list[CutRecord]:
    """One record per pruning point. Points of pruning_points.json may carry a `flags`
    list (absent in older results: unflagged)."""
    true_primaries = [x for x in truth["branches"] if x["kind"] == "primary"]
    cuts = np.array([p["position"] for p in truth.get("pruning_points", [])], float)
    matches = _primary_matches(true_primaries, pruning, match_tol)
    out = []
    for pp in pruning["points"]:
        pos = np.asarray(pp["position"], float)
        on = _on_true_primary(pos, true_primaries)
        j = matches.get(pp["branch_id"])
        along = _along_error(pos, true_primaries[j]) if j is not None else None
        dist = float(np.linalg.norm(cuts - pos, axis=1).min()) if len(cuts) else float("inf")
        out.append(CutRecord(bool(on), along, dist, bool(pp.get("flags"))))
    return out


def primary_recall_over_rule(truth: dict[str, Any], pruning: dict[str, Any],
                             min_length: float = 0.5) -> tuple[int, int]:
    """(true primaries at least `min_length` long, how many of them were found): recall
    over the primaries the paper's 50 cm rule keeps."""
    true_primaries = [x for x in truth["branches"] if x["kind"] == "primary"]
    long = {j for j, tp in enumerate(true_primaries)
            if np.linalg.norm(np.diff(np.asarray(tp["polyline"], float), axis=0),
                              axis=1).sum() >= min_length}
    found = set(_primary_matches(true_primaries, pruning, 0.04).values())
    return len(long), len(long & found)


def _on_true_primary(pos: np.ndarray, true_primaries: list[dict[str, Any]]) -> bool:
    """Whether a cut lies in the wood of a true primary (within its radius + 1 cm)."""
    for tp in true_primaries:
        poly = np.asarray(tp["polyline"], float)
        s, d = arc_length_of(pos, poly)
        seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
        k = np.searchsorted(np.concatenate([[0.0], np.cumsum(seg)]), s) - 1
        radius = float(np.asarray(tp["radii"])[int(np.clip(k, 0, len(seg) - 1))])
        if d <= radius + 0.01:
            return True
    return False


def _along_error(pos: np.ndarray, true_primary: dict[str, Any]) -> float:
    """Distance along the true primary from the cut to the true cut at 2/3 of it, m."""
    poly = np.asarray(true_primary["polyline"], float)
    s, _ = arc_length_of(pos, poly)
    length = float(np.linalg.norm(np.diff(poly, axis=0), axis=1).sum())
    return abs(s - 2.0 / 3.0 * length)


def _primary_matches(true_primaries: list[dict[str, Any]], pruning: dict[str, Any],
                     match_tol: float) -> dict[int, int]:
    """Found primary id -> index of the true primary most of its polyline follows."""
    matches: dict[int, int] = {}
    for br in pruning["branches"]:
        if br["kind"] != "primary":
            continue
        pts = resample(np.asarray(br["polyline"], float), 0.01)
        best, best_share = -1, 0.0
        for j, tp in enumerate(true_primaries):
            ta, tb = _segments([np.asarray(tp["polyline"], float)])
            d, _ = point_to_segments(pts, ta, tb)
            share = float((d < match_tol).mean())
            if share > best_share:
                best, best_share = j, share
        if best >= 0 and best_share >= 0.6 and best not in matches.values():
            matches[br["id"]] = best
    return matches


def view_registration_error(estimated: np.ndarray, true: np.ndarray,
                            points_station: np.ndarray) -> tuple[float, float]:
    """(mean, max) m: `registration_error` on a view's points (empty view: 0, 0)."""
    if len(points_station) == 0:
        return 0.0, 0.0
    return registration_error(estimated, true, points_station)


def reference_skeleton_score(reference: np.ndarray, cloud: np.ndarray,
                             skeleton: dict[str, Any], tol: float = 0.03,
                             seen_distance: float = 0.05) -> tuple[float, float, int]:
    """Against a reference skeleton (real clouds): (completeness, precision, reference
    samples seen). Completeness: the share of the reference centreline the cloud shows
    (a cloud point within `seen_distance`) that lies within `tol` of the skeleton;
    precision: the share of the skeleton within `tol` of the reference."""
    from scipy.spatial import cKDTree

    samples = skeleton_samples(skeleton)
    ref = np.asarray(reference, float)
    seen = cKDTree(cloud).query(ref, distance_upper_bound=seen_distance)[0] <= seen_distance
    if len(samples) == 0 or not seen.any():
        return 0.0, 0.0, int(seen.sum())
    d_ref, _ = cKDTree(samples).query(ref[seen])
    d_skel, _ = cKDTree(ref).query(samples)
    return float((d_ref <= tol).mean()), float((d_skel <= tol).mean()), int(seen.sum())
