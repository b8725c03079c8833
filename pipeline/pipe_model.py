"""Branch radii by the pipe model (Fu et al. 2022, section 5.3; Shinozaki's pipe model).

r_parent^n = sum of r_child^n at every fork, n = 2 (cross-section area is conserved).
The paper measured the root radius by hand; here it can be estimated from the lowest
trunk slice of the cloud (algebraic then geometric circle fit in the horizontal plane).
How the parent's cross-section is shared among its children is an open point of the
paper: in proportion to the tips below each child (default) or to the skeleton length
below it. Along a single-child chain the radius stays; it steps down at every fork.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.pipe_model_config import ModelConfig  # re-exported: the light config module
from pipeline.skeleton_errors import RootRadiusError
from pipeline.space_colonization import Skeleton, validate_cloud


@dataclass(frozen=True)
class RootRadiusFit:
    radius: float
    centre_xy: tuple[float, float]
    rms_residual: float  # m, geometric
    points_used: int
    angular_coverage: float  # fraction of 36 ten-degree sectors holding points


def _kasa(xy: np.ndarray) -> tuple[np.ndarray, float]:
    a = np.column_stack([2.0 * xy, np.ones(len(xy))])
    sol, *_ = np.linalg.lstsq(a, (xy**2).sum(axis=1), rcond=None)
    return sol[:2], float(np.sqrt(max(sol[2] + sol[:2] @ sol[:2], 0.0)))


SOFT_L1_SCALE = 0.003  # m: residuals beyond a few mm count less (soft-L1 loss)
MAX_ITERATIONS = 200


def _circle_residual(xy: np.ndarray, p: np.ndarray) -> np.ndarray:
    return np.linalg.norm(xy - p[:2], axis=1) - p[2]


def _soft_l1_circle(xy: np.ndarray, start: np.ndarray, f_scale: float) -> np.ndarray | None:
    """(cx, cy, r) minimising sum sqrt(1 + (d_i / f)^2) - 1, d_i a point's geometric
    distance to the circle: the soft-L1 problem of scipy.optimize.least_squares, solved
    by Levenberg-Marquardt on the reweighted normal equations (weights
    1 / sqrt(1 + (d / f)^2), the loss's derivative: the same stationary points), the
    damping raised when a step would raise the cost, so the fit stays near its start
    like a trust region does. Three unknowns: plain numpy is enough, and saves importing
    scipy.optimize (50-80 ms) on every run. None when it does not converge."""
    p = start.astype(float).copy()

    def cost(q: np.ndarray) -> float:
        return float(np.sum(np.sqrt(1.0 + (_circle_residual(xy, q) / f_scale) ** 2) - 1.0))

    current, damping = cost(p), 1e-3
    for _ in range(MAX_ITERATIONS):
        rel = xy - p[:2]
        dist = np.maximum(np.linalg.norm(rel, axis=1), 1e-12)
        res = dist - p[2]
        w = 1.0 / np.sqrt(1.0 + (res / f_scale) ** 2)
        jac = np.column_stack([-rel / dist[:, None], -np.ones(len(xy))])
        normal = (jac * w[:, None]).T @ jac
        grad = (jac * w[:, None]).T @ res
        while True:
            try:
                step = np.linalg.solve(normal + damping * np.diag(np.diag(normal)), -grad)
            except np.linalg.LinAlgError:
                return None
            trial_cost = cost(p + step)
            if trial_cost <= current:
                break
            damping *= 10.0
            if damping > 1e12:  # no step lowers the cost: at the minimum to rounding
                return p
        p, damping = p + step, max(damping / 10.0, 1e-9)
        converged = current - trial_cost <= 1e-12 * max(current, 1e-300)
        current = trial_cost
        if converged or np.linalg.norm(step) <= 1e-12 * (1e-3 + np.linalg.norm(p)):
            return p
    return None


def estimate_root_radius(points: np.ndarray, root: np.ndarray,
                         config: ModelConfig | None = None) -> tuple[float, RootRadiusFit]:
    """Root radius from the cloud slice [root_z + offset, + height] near the root.

    The algebraic (Kasa) fit starts a geometric fit with a soft-L1 loss
    (`_soft_l1_circle`), which keeps stray points (a low branch, leftover noise) from
    pulling the circle. Two opposite views see most of the circumference, which the fit
    needs: coverage below a third of the circle, too few points or a failed fit raise
    RootRadiusError.
    """
    cfg = config or ModelConfig()
    pts = validate_cloud(points)
    root = np.asarray(root, dtype=float).reshape(3)
    z0 = root[2] + cfg.slice_offset
    sel = (pts[:, 2] >= z0) & (pts[:, 2] <= z0 + cfg.slice_height)
    xy = pts[sel, :2]
    xy = xy[np.linalg.norm(xy - root[:2], axis=1) <= cfg.slice_max_distance]
    if len(xy) < cfg.min_slice_points:
        raise RootRadiusError(f"the trunk slice holds {len(xy)} points; "
                              f"{cfg.min_slice_points} are needed for the root radius")
    centre, radius = _kasa(xy)

    fitted = _soft_l1_circle(xy, np.array([*centre, radius]), SOFT_L1_SCALE)
    if fitted is None:
        raise RootRadiusError("the circle fit to the trunk slice failed")
    cx, cy, r = (float(v) for v in fitted)
    if not np.isfinite(r) or r <= 0 or r > cfg.slice_max_distance:
        raise RootRadiusError("the circle fit to the trunk slice failed")
    angles = np.arctan2(xy[:, 1] - cy, xy[:, 0] - cx)
    coverage = len(np.unique(np.floor((angles + np.pi) / (2 * np.pi) * 36))) / 36.0
    if coverage < 1.0 / 3.0:
        raise RootRadiusError(f"the trunk slice covers {coverage:.0%} of the circle; "
                              "too little for a root radius")
    rms = float(np.sqrt(np.mean(_circle_residual(xy, fitted) ** 2)))
    return r, RootRadiusFit(r, (cx, cy), rms, len(xy), coverage)


def _postorder(skeleton: Skeleton, children: list[np.ndarray]) -> list[int]:
    order = [int(r) for r in skeleton.roots]
    i = 0
    while i < len(order):
        order.extend(int(k) for k in children[order[i]])
        i += 1
    return order[::-1]  # children before parents


def subtree_weights(skeleton: Skeleton, share_by: str) -> np.ndarray:
    """Per node: tips below it (a tip counts 1), or skeleton length below it plus its own
    incoming edge (so every child weighs more than nothing)."""
    children = skeleton.children()
    edges = skeleton.edge_lengths()
    w = np.zeros(skeleton.size)
    for v in _postorder(skeleton, children):
        below = float(w[children[v]].sum()) if len(children[v]) else 0.0
        if share_by == "tips":
            w[v] = below if len(children[v]) else 1.0
        else:
            w[v] = below + edges[v]
    return w


def pipe_radii(skeleton: Skeleton, root_radius: float,
               config: ModelConfig | None = None) -> np.ndarray:
    """Radius per node: the root's, shared at each fork so that r_p^n = sum r_c^n, with
    the children's shares in proportion to their weights (tips or length below)."""
    cfg = config or ModelConfig()
    if not np.isfinite(root_radius) or root_radius <= 0:
        raise ValueError(f"root radius must be positive, got {root_radius}")
    n = cfg.pipe_exponent
    children = skeleton.children()
    w = subtree_weights(skeleton, cfg.share_by)
    area = np.zeros(skeleton.size)  # r^n, "area" for n = 2
    for r in skeleton.roots:
        area[r] = root_radius**n
    for v in _postorder(skeleton, children)[::-1]:  # parents before children
        kids = children[v]
        if len(kids) == 0:
            continue
        share = w[kids] / w[kids].sum() if w[kids].sum() > 0 else np.full(len(kids),
                                                                          1.0 / len(kids))
        area[kids] = area[v] * share
    return np.maximum(area ** (1.0 / n), cfg.min_radius)
