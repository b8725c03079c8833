"""Skeleton refinement after growth: nodes moved to the centre of the branch
cross-section (a trimmed circle fit), and leaves extended to the end of their points.
Split from pipeline/space_colonization.py (docs/pipeline-skeleton.md, section 1)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from pipeline.exact_stats import median, radial_distance
from pipeline.skeleton_config import SkeletonConfig


def _tangents(nodes: np.ndarray, parent: np.ndarray) -> np.ndarray:
    """Unit direction at each node: parent to first child, else the incoming edge."""
    m = len(nodes)
    first_child = np.full(m, -1, dtype=np.int64)
    for child in range(m - 1, -1, -1):  # reversed: the first child wins
        if parent[child] >= 0:
            first_child[parent[child]] = child
    before = np.where(parent >= 0, parent, np.arange(m))
    after = np.where(first_child >= 0, first_child, np.arange(m))
    t = nodes[after] - nodes[before]
    norm = np.linalg.norm(t, axis=1)
    t[norm < 1e-12] = (0.0, 0.0, 1.0)
    return t / np.maximum(norm, 1e-12)[:, None]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (np.cross costs ~0.1 ms a call: hundreds of fits)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def circle_fit_2d(xy: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Algebraic (Kasa) circle fit: centre, radius, rms radial residual."""
    # Normal equations of [2x 2y 1] s = x^2 + y^2, on centred data (well conditioned);
    # a 3x3 solve is far cheaper than lstsq for the hundreds of fits per skeleton.
    # Means as sum / n: what np.mean computes, without its dispatch.
    n_int = len(xy)
    mean = xy.sum(axis=0) / n_int
    c = xy - mean
    x, y = c[:, 0], c[:, 1]
    b = x * x + y * y
    n = float(n_int)
    sxx, syy, sxy = float(x @ x), float(y @ y), float(x @ y)
    lhs = np.array([[4 * sxx, 4 * sxy, 0.0], [4 * sxy, 4 * syy, 0.0], [0.0, 0.0, n]])
    rhs = np.array([2 * float(x @ b), 2 * float(y @ b), float(b.sum())])
    try:
        sol = np.linalg.solve(lhs, rhs)
    except np.linalg.LinAlgError:
        return mean, 0.0, np.inf
    centre = sol[:2] + mean
    radius = float(np.sqrt(max(sol[2] + sol[:2] @ sol[:2], 0.0)))
    res = radial_distance(xy, centre) - radius
    return centre, radius, float(np.sqrt((res**2).sum() / n_int))


def section_centre(position: np.ndarray, tangent: np.ndarray, ball: np.ndarray,
                   points: np.ndarray, config: SkeletonConfig,
                   scale: float = 1.0) -> np.ndarray:
    """Centre of the branch cross-section at `position`: a trimmed circle fit of the cloud
    points `ball` in a slab D thick across `tangent`. Too few points, a poor fit or a shift
    beyond recentre_max_shift gives `position` back unchanged (the same object). `scale`
    multiplies the configured lengths (a node's own scale on a tapering tree)."""
    return section_fit(position, tangent, ball, points, config, scale)[0]


def section_fit(position: np.ndarray, tangent: np.ndarray, ball: np.ndarray,
                points: np.ndarray, config: SkeletonConfig,
                scale: float = 1.0) -> tuple[np.ndarray, float | None]:
    """section_centre, and the fitted section radius when the fit was used (else None)."""
    cfg = config
    if len(ball) < 12:
        return position, None
    rel = points[ball] - position
    rel = rel[np.abs(rel @ tangent) < 0.5 * cfg.step * scale]
    if len(rel) < 12:
        return position, None
    helper = np.array([1.0, 0.0, 0.0]) if abs(tangent[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = _cross(tangent, helper)
    u /= np.linalg.norm(u)
    v = _cross(tangent, u)
    xy = np.column_stack([rel @ u, rel @ v])
    # Start from a circle about the node itself (it is near the axis already) so that
    # points of another branch at a junction are trimmed before the first fit.
    centre, radius = np.zeros(2), median(radial_distance(xy, np.zeros(2)))
    rms = np.inf
    fitted: np.ndarray | None = None  # the points of the last fit
    for k in range(3):  # trim, fit; the first trim is loose, later ones follow the fit
        res = np.abs(radial_distance(xy, centre) - radius)
        limit = 0.4 * radius if k == 0 else 3.0 * median(res)
        ok = res < max(limit, 0.002)
        if np.count_nonzero(ok) < 12:
            return position, None
        if fitted is not None and np.array_equal(ok, fitted):
            # The same points as the last fit: it, and every later trim, would repeat
            # exactly (a fixed point), so stopping here gives the same circle.
            break
        centre, radius, rms = circle_fit_2d(xy[ok])
        fitted = ok
    if (radius < cfg.search_radius * scale and rms < 0.3 * radius + 0.001
            and float(np.linalg.norm(centre)) <= cfg.recentre_max_shift * scale):
        return position + centre[0] * u + centre[1] * v, radius
    return position, None


def recentre_nodes(nodes: np.ndarray, parent: np.ndarray, tree: cKDTree, points: np.ndarray,
                   config: SkeletonConfig, scales: np.ndarray | None = None) -> np.ndarray:
    """Every non-root node moved to the centre of its cross-section (section_centre);
    `scales` (M,) multiplies the lengths per node (default 1)."""
    out = nodes.copy()
    tangents = _tangents(nodes, parent)
    sc = np.ones(len(nodes)) if scales is None else scales
    # Rd (6 cm) holds a 4 cm trunk's section with the slab; R would double the points.
    balls = tree.query_ball_point(nodes, config.deletion_radius * sc)
    for i in np.flatnonzero(parent >= 0):
        out[i] = section_centre(nodes[i], tangents[i], np.asarray(balls[i], dtype=np.int64),
                                points, config, float(sc[i]))
    return out


def extend_tips(nodes: np.ndarray, parent: np.ndarray, tree: cKDTree, points: np.ndarray,
                config: SkeletonConfig,
                scales: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Append one node per leaf at the farthest cloud point ahead of it (within Rd, near
    the leaf's axis), when that lies more than a quarter step ahead."""
    cfg = config
    sc = np.ones(len(nodes)) if scales is None else scales
    is_leaf = np.ones(len(nodes), dtype=bool)
    is_leaf[parent[parent >= 0]] = False
    leaves = np.flatnonzero(is_leaf & (parent >= 0))
    new_nodes, new_parent = [], []
    balls = tree.query_ball_point(nodes[leaves], cfg.deletion_radius * sc[leaves])
    for leaf, ball in zip(leaves, balls, strict=True):
        if not ball:
            continue
        t = nodes[leaf] - nodes[parent[leaf]]
        t /= max(float(np.linalg.norm(t)), 1e-12)
        rel = points[ball] - nodes[leaf]
        ahead = rel @ t
        lateral = np.linalg.norm(rel - ahead[:, None] * t, axis=1)
        near_axis = (ahead > 0) & (lateral < 0.5 * cfg.deletion_radius * sc[leaf])
        if not near_axis.any():
            continue
        reach = float(ahead[near_axis].max())
        if reach > 0.25 * cfg.step * sc[leaf]:
            new_nodes.append(nodes[leaf] + reach * t)
            new_parent.append(leaf)
    if not new_nodes:
        return nodes, parent
    return (np.vstack([nodes, np.asarray(new_nodes)]),
            np.concatenate([parent, np.asarray(new_parent, dtype=np.int64)]))
