"""Fine registration (paper section 3.2): curvature per point, pairs of nearest points
with similar curvature, then ICP from the coarse (ball) transform.

Thin branches seen from opposite sides are a front and a back half-cylinder: nearest
points between them are up to a branch diameter apart and plain point-to-point ICP pulls
the two halves together. Pairs are therefore also gated by their normals, each oriented
toward the camera that saw it: a surface seen by both cameras has agreeing normals,
a front/back pair has opposed ones. The metric defaults to point-to-plane, which also
lets the two samplings of one surface slide along it. `choose_registration` keeps the
result only where it improves agreement without moving the balls apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from pipeline.ball_registration import (
    ball_residuals,
    kabsch,
    rotation_from_vector,
    transform_points,
)
from pipeline.fine_registration_config import (
    FineRegistrationConfig,  # re-exported: the light config module
)
from pipeline.local_surface import as_points, local_surface, orient_towards


@dataclass(frozen=True)
class SurfaceCloud:
    points: np.ndarray  # (N, 3)
    normals: np.ndarray  # (N, 3) unit, toward the camera that saw the point
    curvature: np.ndarray  # (N,)


@dataclass(frozen=True)
class Overlap:
    rmse: float  # RMS point-to-plane distance of the gated pairs, metres (nan if none)
    pairs: int


@dataclass(frozen=True)
class FineResult:
    transform: np.ndarray  # 4x4, source into the target's frame
    initial: np.ndarray  # the coarse transform it started from
    pairs: int  # pairs in the last iteration
    iterations: int
    converged: bool
    before: Overlap  # overlap of the coarse transform
    after: Overlap  # overlap of the fine transform
    note: str = ""


@dataclass(frozen=True)
class RegistrationChoice:
    transform: np.ndarray
    used_fine: bool
    reason: str


def _pairs(src_pts: np.ndarray, src_normals: np.ndarray, src_curv: np.ndarray,
           target: SurfaceCloud, tree: cKDTree, gate: float,
           cfg: FineRegistrationConfig) -> tuple[np.ndarray, np.ndarray]:
    """Source and target indices of the gated nearest-neighbour pairs."""
    dist, j = tree.query(src_pts, k=1, distance_upper_bound=gate)
    i = np.flatnonzero(np.isfinite(dist))
    j = j[i]
    ok = np.abs(src_curv[i] - target.curvature[j]) <= cfg.curvature_tolerance
    if cfg.normal_gate_deg < 180.0:
        cos_gate = np.cos(np.radians(cfg.normal_gate_deg))
        ok &= np.einsum("ij,ij->i", src_normals[i], target.normals[j]) >= cos_gate
    return i[ok], j[ok]


def overlap(source: SurfaceCloud, target: SurfaceCloud, transform: np.ndarray,
            cfg: FineRegistrationConfig, tree: cKDTree | None = None) -> Overlap:
    """RMS point-to-plane distance over the pairs the fine stage would accept within
    `overlap_gate`: the agreement of two views where they see the same surface."""
    tree = cKDTree(target.points) if tree is None else tree
    pts = transform_points(transform, source.points)
    nrm = source.normals @ transform[:3, :3].T
    i, j = _pairs(pts, nrm, source.curvature, target, tree, cfg.overlap_gate, cfg)
    if i.size == 0:
        return Overlap(float("nan"), 0)
    r = np.einsum("ij,ij->i", pts[i] - target.points[j], target.normals[j])
    return Overlap(float(np.sqrt(np.mean(r * r))), int(i.size))


def overlap_surfaces(
    source: np.ndarray, target: np.ndarray, initial: np.ndarray,
    cfg: FineRegistrationConfig, source_camera: np.ndarray, target_camera: np.ndarray,
    seed: int, workers: int = 1,
) -> tuple[SurfaceCloud, SurfaceCloud]:
    """Surfaces of the two views only where they come within twice the first gate of
    each other at the start: only there can pairs form (fine moves are small), and
    normals elsewhere would cost time for nothing. Neighbourhoods use every point.
    `workers`: threads for the k-NN queries (the same result with any number)."""
    reach = 2.0 * cfg.initial_gate
    rng = np.random.default_rng(seed)
    sub = source if source.shape[0] <= cfg.max_source_points else source[
        np.sort(rng.choice(source.shape[0], cfg.max_source_points, replace=False))]
    tgt_tree = cKDTree(target)
    moved = transform_points(initial, sub)
    near_src = np.isfinite(tgt_tree.query(moved, k=1, distance_upper_bound=reach,
                                          workers=workers)[0])
    if near_src.sum() < 3:
        empty = np.zeros((0, 3))
        return (SurfaceCloud(sub[near_src], empty, np.zeros(0)),
                SurfaceCloud(empty, empty, np.zeros(0)))
    near_tgt = np.isfinite(cKDTree(moved[near_src]).query(
        target, k=1, distance_upper_bound=reach, workers=workers)[0])
    k = cfg.normal_neighbours
    s_pts = sub[near_src]
    s_surf = local_surface(source, k, query=s_pts, workers=workers)
    t_pts = target[near_tgt]
    t_surf = local_surface(target, k, tree=tgt_tree, query=t_pts, workers=workers)
    return (SurfaceCloud(s_pts, orient_towards(s_pts, s_surf.normals, source_camera),
                         s_surf.curvature),
            SurfaceCloud(t_pts, orient_towards(t_pts, t_surf.normals, target_camera),
                         t_surf.curvature))


def _point_to_plane_step(p: np.ndarray, q: np.ndarray, n: np.ndarray, huber: float,
                         anchors: tuple[np.ndarray, np.ndarray] | None,
                         anchor_weight: float) -> np.ndarray:
    """4x4 increment minimising the Huber-weighted sum of ((T p - q) . n)^2 plus the
    weighted |T a - b|^2 of the anchor pairs, linearised about the pairs' centroid
    (better conditioned than about the origin)."""
    c = p.mean(axis=0)
    r = np.einsum("ij,ij->i", p - q, n)
    w = np.minimum(1.0, huber / np.maximum(np.abs(r), 1e-12))
    jac = np.hstack([np.cross(p - c, n), n])  # d r / d (omega, t)
    if anchors is not None and anchor_weight > 0.0:
        a, b = anchors
        axes = np.tile(np.eye(3), (a.shape[0], 1))  # x, y, z rows for every anchor
        rep = np.repeat(a, 3, axis=0)
        jac = np.vstack([jac, np.hstack([np.cross(rep - c, axes), axes])])
        r = np.concatenate([r, ((a - b)[:, None, :] * np.eye(3)).sum(axis=2).ravel()])
        w = np.concatenate([w, np.full(rep.shape[0], anchor_weight)])
    jtj = (jac * w[:, None]).T @ jac
    jtj += 1e-9 * np.trace(jtj) * np.eye(6)  # damping: flat overlaps leave a direction free
    x = -np.linalg.solve(jtj, (jac * w[:, None]).T @ r)
    rot = rotation_from_vector(x[:3])
    t = np.eye(4)
    t[:3, :3] = rot
    t[:3, 3] = c - rot @ c + x[3:]
    return t


def _point_to_point_step(p: np.ndarray, q: np.ndarray,
                         anchors: tuple[np.ndarray, np.ndarray] | None,
                         anchor_weight: float) -> np.ndarray:
    """Kabsch increment over the pairs, each anchor repeated `anchor_weight` times."""
    if anchors is not None and anchor_weight >= 1.0:
        reps = round(anchor_weight)
        p = np.vstack([p, np.repeat(anchors[0], reps, axis=0)])
        q = np.vstack([q, np.repeat(anchors[1], reps, axis=0)])
    return kabsch(p, q)


def _step_size(step: np.ndarray, pts: np.ndarray) -> float:
    """Largest displacement the increment gives to the pair points."""
    return float(np.max(np.linalg.norm(transform_points(step, pts) - pts, axis=1)))


def fine_register(
    source_points: np.ndarray,
    target_points: np.ndarray,
    initial: np.ndarray,
    config: FineRegistrationConfig,
    source_camera: np.ndarray,
    target_camera: np.ndarray,
    seed: int = 0,
    anchors: tuple[np.ndarray, np.ndarray] | None = None,
    workers: int = 1,
) -> FineResult:
    """ICP of the source view onto the target view from `initial` (4x4, source into the
    target's frame). Cameras are where each view was seen from, in each view's own frame
    (they orient the normals). anchors: matched ball centres (source, target), kept
    together with weight `ball_anchor_weight`. `workers`: threads for the surfaces' k-NN
    queries (overlap_surfaces)."""
    init = np.asarray(initial, dtype=float)
    src, tgt = overlap_surfaces(as_points(source_points, "source_points"),
                               as_points(target_points, "target_points"), init, config,
                               np.asarray(source_camera, float), np.asarray(target_camera, float),
                               seed, workers)
    if src.points.shape[0] < config.min_pairs or tgt.points.shape[0] < 3:
        empty = Overlap(float("nan"), 0)
        return FineResult(init, init, 0, 0, False, empty, empty,
                          f"only {src.points.shape[0]} points of the moving view overlap")
    tree = cKDTree(tgt.points)
    before = overlap(src, tgt, init, config, tree)
    sp, sn, sc = src.points, src.normals, src.curvature

    t = init.copy()
    gate = config.initial_gate
    n_pairs, iterations, converged, note = 0, 0, False, ""
    for it in range(1, config.max_iterations + 1):
        iterations = it
        p = transform_points(t, sp)
        n = sn @ t[:3, :3].T
        i, j = _pairs(p, n, sc, tgt, tree, gate, config)
        n_pairs = int(i.size)
        if n_pairs < config.min_pairs:
            note = f"only {n_pairs} compatible pairs within {gate * 1000:.1f} mm"
            break
        moved_anchors = None if anchors is None else (
            transform_points(t, anchors[0]), np.asarray(anchors[1], dtype=float))
        if config.metric == "point_to_point":
            step = _point_to_point_step(p[i], tgt.points[j], moved_anchors,
                                        config.ball_anchor_weight)
        else:
            step = _point_to_plane_step(p[i], tgt.points[j], tgt.normals[j],
                                        config.huber_scale, moved_anchors,
                                        config.ball_anchor_weight)
        t = step @ t
        moved = _step_size(step, p[i])
        if moved < config.convergence and gate <= config.final_gate:
            converged = True
            break
        gate = max(config.final_gate, gate * config.gate_shrink)
    if n_pairs < config.min_pairs:
        return FineResult(init, init, n_pairs, iterations, False, before, before, note)
    after = overlap(src, tgt, t, config, tree)
    return FineResult(t, init, n_pairs, iterations, converged, before, after, note)


def choose_registration(
    coarse: np.ndarray,
    fine: FineResult | None,
    src_balls: np.ndarray | None,
    dst_balls: np.ndarray | None,
    config: FineRegistrationConfig,
) -> RegistrationChoice:
    """Keep the fine transform only if the overlap RMSE drops by `min_rmse_improvement`
    and the worst ball residual grows by less than `max_ball_residual_increase`."""
    if fine is None:
        return RegistrationChoice(coarse, False, "fine stage not run")
    if fine.note:
        return RegistrationChoice(coarse, False, f"fine stage gave no result: {fine.note}")
    b, a = fine.before, fine.after
    if not (np.isfinite(a.rmse) and np.isfinite(b.rmse)):
        return RegistrationChoice(coarse, False, "no overlap to compare the fine result on")
    if a.rmse > b.rmse * (1.0 - config.min_rmse_improvement):
        return RegistrationChoice(
            coarse, False,
            f"overlap RMSE {b.rmse * 1000:.2f} -> {a.rmse * 1000:.2f} mm: not improved "
            f"by {config.min_rmse_improvement:.0%}",
        )
    if src_balls is not None and dst_balls is not None and len(src_balls):
        rb = float(ball_residuals(coarse, src_balls, dst_balls).max())
        ra = float(ball_residuals(fine.transform, src_balls, dst_balls).max())
        if ra > rb + config.max_ball_residual_increase:
            return RegistrationChoice(
                coarse, False,
                f"fine stage moved the balls apart (worst residual {rb * 1000:.2f} -> "
                f"{ra * 1000:.2f} mm)",
            )
    return RegistrationChoice(
        fine.transform, True,
        f"overlap RMSE {b.rmse * 1000:.2f} -> {a.rmse * 1000:.2f} mm over "
        f"{b.pairs} -> {a.pairs} pairs",
    )
