"""The simulated orchard around the platform: the scanned tree, its two neighbours in the
row, three target balls on stands and the ground.

`SimScene` is what the simulated Kinect renders. Its `ground_truth()` is the hidden truth
(tree axes, true pruning points, ball centres) that only tests and benchmarks may read.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy.spatial import cKDTree

from drivers.sim.errors import SceneError
from drivers.sim.scene_model import BallTruth, ScenePart, SimScene
from drivers.sim.scene_truth import scene_set_truth
from drivers.sim.tree_model import TreeModel, generate_tree
from drivers.sim.tube_mesh import concatenate_meshes, tube_mesh

ROW_SPACING_M = 1.5  # plant spacing along the row (x)
NOMINAL_VIEW_POSITIONS = ((0.0, -2.0, 0.9), (0.0, 2.0, 0.9))  # cameras at 0 and 180 deg

BARK_ALBEDO = (0.36, 0.25, 0.17)
DEAD_ALBEDO = (0.45, 0.41, 0.36)  # dead wood greys
BALL_ALBEDO = (0.95, 0.85, 0.10)  # bright yellow: unlike bark, soil or sky
STAND_ALBEDO = (0.55, 0.55, 0.57)
SOIL_ALBEDO = (0.47, 0.38, 0.29)
REFLECTIVITY = {"tree": 0.35, "neighbour": 0.35, "ball": 0.85, "stand": 0.5, "ground": 0.25,
                "mesh": 0.4, "leaves": 0.45, "clutter": 0.4}

_STAND_RADIUS_M = 0.012
_TUBE_SIDES = 12
_CLEARANCE_HORIZON_M = 0.4
# The IR camera sees +-35 deg horizontally; keep the balls well inside, off the distorted rim.
_FIELD_HALF_ANGLE = math.radians(29.0)  # no requirement asks for more clearance than this


def check_ball_radius(ball_radius: float) -> None:
    if not 0.01 <= ball_radius <= 0.25:
        raise SceneError(f"target ball radius {ball_radius} m is outside 0.01-0.25 m")


def build_orchard_scene(
    tree_id: int,
    ball_radius: float = 0.08,
    view_positions: tuple[tuple[float, float, float], ...] = NOMINAL_VIEW_POSITIONS,
) -> SimScene:
    """The procedural orchard of `tree_id` (deterministic), the "standard" scene set.
    `view_positions` are the camera centres the balls must be visible from (0 and 180
    degrees). drivers/sim/scene_sets.py chooses between this and the "hard" set."""
    check_ball_radius(ball_radius)
    tree = generate_tree(tree_id)
    # The row's neighbours are the trees of the adjacent ids (their own seeds).
    neighbours = [
        generate_tree(tree_id - 1).translated((-ROW_SPACING_M, 0.0, 0.0)),
        generate_tree(tree_id + 1).translated((ROW_SPACING_M, 0.0, 0.0)),
    ]
    rng = np.random.default_rng([0x0BA11, tree_id % (1 << 63)])
    centres = place_balls(rng, [tree, *neighbours], ball_radius, view_positions)

    parts = [_tree_part("tree", "tree", tree, rng)]
    parts += [_tree_part(f"neighbour_{k}", "neighbour", t, rng) for k, t in enumerate(neighbours)]
    for k, c in enumerate(centres):
        v, t = sphere_mesh(c, ball_radius)
        parts.append(ScenePart(f"ball_{k}", "ball", v, t, BALL_ALBEDO, REFLECTIVITY["ball"]))
        foot = np.array([c[0], c[1], 0.0])
        top = np.array([c[0], c[1], c[2] - 0.98 * ball_radius])
        v, t = tube_mesh(np.stack([foot, top]), np.full(2, _STAND_RADIUS_M), sides=8)
        parts.append(ScenePart(f"stand_{k}", "stand", v, t, STAND_ALBEDO, REFLECTIVITY["stand"]))
    parts.append(_ground_part(rng))
    balls = tuple(BallTruth(c, float(ball_radius)) for c in centres)
    scene = SimScene(tuple(parts), tree=tree, balls=balls, source=f"procedural tree {tree_id}")
    standard = {"placement": "scalene", "occlusion": "open", "age": "mature",
                "form": "open_center", "lean": False, "dead_leaves": False, "clutter": False}
    return replace(scene, extra_truth=scene_set_truth(scene, "standard", standard,
                                                      view_positions))


def place_balls(
    rng: np.random.Generator,
    trees: list[TreeModel],
    ball_radius: float,
    view_positions: tuple[tuple[float, float, float], ...],
    n_candidates: int = 400,
) -> np.ndarray:
    """Three ball centres (3, 3): near the +-x sides, 0.8-1.1 m from the axis, 0.5-1.1 m
    high, clear of every branch, seen unobstructed from every view position, forming a
    clearly scalene triangle."""
    axis_pts, axis_r = _sampled_axes(trees)
    obstacles = cKDTree(axis_pts)
    cams = np.asarray(view_positions, dtype=float)
    for _ in range(60):
        sides = rng.permutation([1.0, 1.0, -1.0] if rng.random() < 0.5 else [-1.0, -1.0, 1.0])
        placed: list[np.ndarray] = []
        for side in sides:
            cand = _ball_candidates(rng, side, n_candidates)
            first = first_acceptable(cand, obstacles, axis_r, cams, ball_radius, placed)
            if first is None:
                break
            placed.append(cand[first])  # candidates are random: the first acceptable one
        if len(placed) == 3 and _clearly_scalene(np.asarray(placed)):
            return np.asarray(placed)
    raise SceneError("could not place three visible target balls around the tree")


def _ball_candidates(rng: np.random.Generator, side: float, n: int) -> np.ndarray:
    az = (0.0 if side > 0 else math.pi) + rng.uniform(-0.55, 0.55, n)
    rho = rng.uniform(0.8, 1.1, n)
    z = rng.uniform(0.5, 1.1, n)
    return np.stack([rho * np.cos(az), rho * np.sin(az), z], axis=1)


def _placement_score(
    cand: np.ndarray,
    obstacles: cKDTree,
    axis_r: np.ndarray,
    cams: np.ndarray,
    ball_radius: float,
    placed: list[np.ndarray],
    clearance: float = 0.06,
    sight_clearance: float = 1.0,
    spacing: float = 0.35,
) -> np.ndarray:
    """Smallest margin of every requirement (m, or cosine for the field of view); >= 0
    means the candidate is acceptable."""
    margin = _cheap_margin(cand, cams, placed, spacing)
    margin = np.minimum(margin, _clearance(cand, obstacles, axis_r) - (ball_radius + clearance))
    if not (margin >= 0.0).any():
        return margin
    keep = margin >= 0.0
    margin[keep] = _sight_margin(cand[keep], obstacles, axis_r, cams, ball_radius, placed,
                                 sight_clearance)
    return margin


def first_acceptable(cand: np.ndarray, obstacles: cKDTree, axis_r: np.ndarray,
                     cams: np.ndarray, ball_radius: float, placed: list[np.ndarray],
                     chunk: int = 32, **limits: float) -> int | None:
    """Index of the first candidate whose `_placement_score` is >= 0, or None. Scored a
    chunk at a time (the sight lines of hundreds of candidates were most of a scene's
    build time, to keep one): the same candidate as scoring them all."""
    for start in range(0, len(cand), chunk):
        ok = np.flatnonzero(_placement_score(cand[start:start + chunk], obstacles, axis_r,
                                             cams, ball_radius, placed, **limits) >= 0.0)
        if ok.size:
            return start + int(ok[0])
    return None


def _cheap_margin(cand: np.ndarray, cams: np.ndarray, placed: list[np.ndarray],
                  spacing: float = 0.35) -> np.ndarray:
    """Field of view of every camera and spacing between the balls."""
    margin = np.full(len(cand), np.inf)
    for cam in cams:
        view = cand - cam
        toward_axis = -cam[:2] / max(np.linalg.norm(cam[:2]), 1e-9)
        cos_h = (view[:, :2] @ toward_axis) / np.linalg.norm(view[:, :2], axis=1)
        margin = np.minimum(margin, cos_h - math.cos(_FIELD_HALF_ANGLE))
    for other in placed:
        margin = np.minimum(margin, np.linalg.norm(cand - other, axis=1) - spacing)
    return margin


def _sight_margin(
    cand: np.ndarray,
    obstacles: cKDTree,
    axis_r: np.ndarray,
    cams: np.ndarray,
    ball_radius: float,
    placed: list[np.ndarray],
    sight_clearance: float = 1.0,
) -> np.ndarray:
    """The stand clear of branches; every camera's view of the ball unobstructed (the
    sight line clear by `sight_clearance` ball radii)."""
    # The stand must not touch a branch either.
    heights = np.linspace(0.05, 1.0, 12)
    stand = cand[:, None, :] * np.array([1.0, 1.0, 0.0]) + (
        heights[None, :, None] * (cand[:, None, 2:3] - ball_radius) * np.array([0.0, 0.0, 1.0])
    )
    stand_clear = _clearance(stand.reshape(-1, 3), obstacles, axis_r).reshape(len(cand), -1)
    margin = stand_clear.min(axis=1) - 0.03
    for cam in cams:
        # Sight line, camera to ball, clear by a ball radius: the whole silhouette is seen.
        u = np.linspace(0.05, 1.0, 50)
        ray = cam[None, None, :] + u[None, :, None] * (cand - cam)[:, None, :]
        dist = np.linalg.norm(cand - cam, axis=1)
        stop = 1.0 - (ball_radius * 1.2) / dist  # do not test inside the ball itself
        line_clear = _clearance(ray.reshape(-1, 3), obstacles, axis_r).reshape(len(cand), -1)
        line_clear = np.where(u[None, :] <= stop[:, None], line_clear, np.inf)
        margin = np.minimum(margin, line_clear.min(axis=1) - sight_clearance * ball_radius)
        for other in placed:
            # Neither ball may stand in front of the other.
            hides_new = _segment_distance(other, cam, cand)
            hides_old = _point_segment_distance(cand, cam, other)
            margin = np.minimum(margin, np.minimum(hides_new, hides_old) - 2.2 * ball_radius)
    return margin


def _clearance(points: np.ndarray, obstacles: cKDTree, axis_r: np.ndarray) -> np.ndarray:
    """Distance from each point to the nearest branch surface (approximately); beyond
    `_CLEARANCE_HORIZON_M` every clearance is as good as another and reads as inf."""
    d, i = obstacles.query(points, k=4, distance_upper_bound=_CLEARANCE_HORIZON_M)
    r = np.append(axis_r, 0.0)[i]  # missing neighbours get index n: radius 0, distance inf
    return (d - r).min(axis=1)


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from point p to the segments a -> b[k]."""
    ab = b - a
    t = np.clip(((p - a) @ ab.T) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    return np.linalg.norm(a + t[:, None] * ab - p, axis=1)


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from the points p[k] to the segment a -> b."""
    ab = b - a
    t = np.clip(((p - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(a + t[:, None] * ab - p, axis=1)


def _clearly_scalene(c: np.ndarray) -> bool:
    sides = np.sort([np.linalg.norm(c[i] - c[j]) for i, j in ((0, 1), (1, 2), (0, 2))])
    # Side lengths far apart (vertex matching by side length) and no sliver triangle.
    a, b, cc = sides
    cos_max = (a * a + b * b - cc * cc) / (2 * a * b)
    return bool(np.diff(sides).min() >= 0.12 and a >= 0.3 and cos_max > -0.95)


def _sampled_axes(trees: list[TreeModel]) -> tuple[np.ndarray, np.ndarray]:
    """Every branch axis resampled at 1 cm with its radius (for clearance queries)."""
    pts, radii = [], []
    for tree in trees:
        for b in tree.branches:
            seg = np.linalg.norm(np.diff(b.polyline, axis=0), axis=1)
            s = np.concatenate([[0.0], np.cumsum(seg)])
            q = np.linspace(0.0, s[-1], max(2, int(s[-1] / 0.01) + 1))
            pts.append(np.stack([np.interp(q, s, b.polyline[:, j]) for j in range(3)], axis=1))
            radii.append(np.interp(q, s, b.radii))
    return np.vstack(pts), np.concatenate(radii)


def _tree_part(name: str, kind: str, tree: TreeModel, rng: np.random.Generator) -> ScenePart:
    meshes, colours = [], []
    for b in tree.branches:
        v, t = tube_mesh(b.polyline, b.radii, sides=_TUBE_SIDES)
        base = np.array(DEAD_ALBEDO if b.kind == "dead" else BARK_ALBEDO)
        # Bark varies from branch to branch and facet to facet.
        tint = base * rng.uniform(0.85, 1.15, 3)
        colours.append(np.clip(tint * rng.normal(1.0, 0.10, (len(t), 1)), 0.0, 1.0))
        meshes.append((v, t))
    v, t = concatenate_meshes(meshes)
    return ScenePart(name, kind, v, t, BARK_ALBEDO, REFLECTIVITY[kind],
                     np.vstack(colours).astype(np.float32))


def _ground_part(rng: np.random.Generator, half_size: float = 5.0, cell: float = 0.25) -> ScenePart:
    """A flat soil square at z = 0, on a grid so the soil colour can vary."""
    n = round(2 * half_size / cell)
    g = np.linspace(-half_size, half_size, n + 1)
    x, y = np.meshgrid(g, g, indexing="ij")
    v = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    a = (i * (n + 1) + j).ravel()
    b, c, d = a + (n + 1), a + 1, a + n + 2
    t = np.vstack([np.stack([a, b, d], 1), np.stack([a, d, c], 1)]).astype(np.int32)  # up
    colour = np.clip(np.array(SOIL_ALBEDO) * rng.normal(1.0, 0.08, (len(t), 1)), 0.0, 1.0)
    return ScenePart("ground", "ground", v, t, SOIL_ALBEDO, REFLECTIVITY["ground"],
                     colour.astype(np.float32))


def sphere_mesh(
    centre: np.ndarray, radius: float, n_lat: int = 24, n_lon: int = 48
) -> tuple[np.ndarray, np.ndarray]:
    """A UV sphere, outward faces; 48 meridians keep the facet error under 0.3 mm at 8 cm."""
    lat = np.linspace(0.0, np.pi, n_lat + 1)[1:-1]
    lon = 2.0 * np.pi * np.arange(n_lon) / n_lon
    st, ct = np.sin(lat)[:, None], np.cos(lat)[:, None]
    cols = np.broadcast_to(ct, (len(lat), n_lon))
    ring = np.stack([st * np.cos(lon), st * np.sin(lon), cols], axis=-1).reshape(-1, 3)
    v = np.vstack([[0.0, 0.0, 1.0], ring, [0.0, 0.0, -1.0]]) * radius + np.asarray(centre)
    south = len(v) - 1
    k = np.arange(n_lon)
    k1 = (k + 1) % n_lon
    tris = [np.stack([np.zeros(n_lon, int), 1 + k, 1 + k1], 1)]
    for r in range(len(lat) - 1):
        a, b = 1 + r * n_lon + k, 1 + r * n_lon + k1
        c, d = a + n_lon, b + n_lon
        tris += [np.stack([a, c, d], 1), np.stack([a, d, b], 1)]
    base = 1 + (len(lat) - 1) * n_lon
    tris.append(np.stack([np.full(n_lon, south), base + k1, base + k], 1))
    return v, np.vstack(tris).astype(np.int32)
