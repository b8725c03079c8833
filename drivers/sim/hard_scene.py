"""The hard orchard scene: the scanned tree drawn from the widened ranges of its
categories (drivers/sim/hard_set.py), its row neighbours, target balls placed as an
operator would (drivers/sim/ball_placement.py), occluding dead-leaf clusters, dead
leaves left on and clutter (weeds, a trellis post and wire).

The same tree id always gives the same scene.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from drivers.sim import scene_extras as extras
from drivers.sim.ball_placement import place_hard_balls
from drivers.sim.hard_set import hard_categories, hard_tree_shape
from drivers.sim.orchard_scene import (
    BALL_ALBEDO,
    REFLECTIVITY,
    ROW_SPACING_M,
    STAND_ALBEDO,
    _ground_part,
    _sampled_axes,
    _tree_part,
    sphere_mesh,
)
from drivers.sim.scene_model import BallTruth, ScenePart, SimScene
from drivers.sim.scene_truth import scene_set_truth
from drivers.sim.tree_model import TreeModel, generate_tree
from drivers.sim.tube_mesh import concatenate_meshes, tube_mesh

HARD_SCENE_SALT = 0x4841524453  # the scene's own stream (balls, leaves, clutter)
_GAP_OFFSET_M = 0.10  # occluding leaf cluster this far in front of the branch
_GAP_CLUSTER_RADIUS_M = 0.05


def hard_tree(tree_id: int) -> TreeModel:
    return generate_tree(tree_id, hard_tree_shape(hard_categories(tree_id)))


def build_hard_scene(
    tree_id: int,
    ball_radius: float,
    view_positions: tuple[tuple[float, float, float], ...],
) -> SimScene:
    cat = hard_categories(tree_id)
    tree = hard_tree(tree_id)
    neighbours = [hard_tree(tree_id - 1).translated((-ROW_SPACING_M, 0.0, 0.0)),
                  hard_tree(tree_id + 1).translated((ROW_SPACING_M, 0.0, 0.0))]
    rng = np.random.default_rng([HARD_SCENE_SALT, tree_id % (1 << 63)])
    cams = np.asarray(view_positions, float)
    parts: list[ScenePart] = []
    extra: dict[str, Any] = {"clutter": [], "dead_leaf_clusters": 0, "gap": None}
    solid_pts, solid_r = [], []  # obstacles besides the trees' wood

    if cat.occlusion == "gap":
        v, t, gap = _gap_clusters(rng, tree, cams)
        parts.append(_part("gap_leaves", "leaves", v, t, extras.DEAD_LEAF_ALBEDO))
        extra["gap"] = gap
        solid_pts += [np.asarray(c) for c in gap["cluster_centres"]]
        solid_r += [_GAP_CLUSTER_RADIUS_M] * len(gap["cluster_centres"])
    if cat.dead_leaves:
        v, t, centres = _dead_leaves(rng, tree)
        parts.append(_part("dead_leaves", "leaves", v, t, extras.DEAD_LEAF_ALBEDO))
        extra["dead_leaf_clusters"] = len(centres)
        solid_pts += list(centres)
        solid_r += [0.06] * len(centres)
    if cat.clutter:
        post = rng.random() < 0.6
        wire = rng.random() < 0.6 or not post
        if post:
            x = (1.0 if rng.random() < 0.5 else -1.0) * rng.uniform(0.55, 0.75)
            y = rng.uniform(-0.06, 0.06)
            v, t = extras.box_mesh((x, y), 0.05, 1.8)
            parts.append(_part("post", "clutter", v, t, extras.POST_ALBEDO))
            extra["clutter"].append({"kind": "post", "xy": [x, y], "half_width": 0.05,
                                     "height": 1.8})
            zs = np.arange(0.0, 1.8, 0.02)
            solid_pts += [np.array([x, y, z]) for z in zs]
            solid_r += [0.071] * len(zs)
        if wire:
            h, y = rng.uniform(0.6, 1.0), rng.uniform(-0.05, 0.05)
            (v, t), axis = extras.wire_mesh(h, y)
            parts.append(_part("wire", "clutter", v, t, extras.WIRE_ALBEDO))
            extra["clutter"].append({"kind": "wire", "height": h, "y": y, "radius": 0.0015})
            dense = np.stack([np.linspace(-3, 3, 601), np.full(601, y),
                              np.interp(np.linspace(-3, 3, 601), axis[:, 0], axis[:, 2])], 1)
            solid_pts += list(dense)
            solid_r += [0.0015] * len(dense)

    axis_pts, axis_r = _sampled_axes([tree, *neighbours])
    wood_pts, wood_r = _sampled_axes([tree])
    if solid_pts:
        axis_pts = np.vstack([axis_pts, np.asarray(solid_pts)])
        axis_r = np.concatenate([axis_r, np.asarray(solid_r)])
    centres, hidden_index, hidden_view = place_hard_balls(
        rng, axis_pts, axis_r, wood_pts, wood_r, ball_radius, cams, cat.placement)

    if cat.clutter:
        v, t = extras.weeds(rng, int(rng.integers(6, 15)), centres[:, :2])
        parts.append(_part("weeds", "clutter", v, t, extras.WEED_ALBEDO))
        extra["clutter"].append({"kind": "weeds"})

    scene_parts = [_tree_part("tree", "tree", tree, rng)]
    scene_parts += [_tree_part(f"neighbour_{k}", "neighbour", n, rng)
                    for k, n in enumerate(neighbours)]
    for k, c in enumerate(centres):
        v, t = sphere_mesh(c, ball_radius)
        scene_parts.append(ScenePart(f"ball_{k}", "ball", v, t, BALL_ALBEDO,
                                     REFLECTIVITY["ball"]))
        foot = np.array([c[0], c[1], 0.0])
        top = np.array([c[0], c[1], c[2] - 0.98 * ball_radius])
        v, t = tube_mesh(np.stack([foot, top]), np.full(2, 0.012), sides=8)
        scene_parts.append(ScenePart(f"stand_{k}", "stand", v, t, STAND_ALBEDO,
                                     REFLECTIVITY["stand"]))
    scene_parts += parts
    scene_parts.append(_ground_part(rng))
    balls = tuple(BallTruth(c, float(ball_radius)) for c in centres)
    scene = SimScene(tuple(scene_parts), tree=tree, balls=balls,
                     source=f"procedural tree {tree_id} (hard set)")
    if hidden_index is not None:
        extra["hidden_ball"] = {"ball": hidden_index,
                                "hidden_from_view_index": hidden_view}
    truth = scene_set_truth(scene, "hard", cat.to_dict(), view_positions, extra)
    if hidden_index is not None:
        angle = list(truth["view_positions"])[hidden_view]
        truth["hidden_ball"]["hidden_from_view"] = angle
    return SimScene(scene.parts, tree=tree, balls=balls, source=scene.source,
                    extra_truth=truth)


def _part(name: str, kind: str, v: np.ndarray, t: np.ndarray,
          albedo: tuple[float, float, float]) -> ScenePart:
    return ScenePart(name, kind, v, t, albedo, REFLECTIVITY[kind])


def _gap_clusters(rng: np.random.Generator, tree: TreeModel,
                  cams: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Dense dead-leaf clusters in front of one primary from every camera: that stretch of
    the branch (about 10 cm) is seen by no view."""
    prims = [p for p in tree.primaries if p.length >= 0.3] or tree.primaries
    prim = prims[int(rng.integers(0, len(prims)))]
    s = rng.uniform(0.45, 0.75) * prim.length
    seg = np.linalg.norm(np.diff(prim.polyline, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    q = np.array([np.interp(s, cum, prim.polyline[:, j]) for j in range(3)])
    meshes, centres = [], []
    for cam in cams:
        toward = (cam - q) / np.linalg.norm(cam - q)
        c = q + _GAP_OFFSET_M * toward
        centres.append(c)
        meshes.append(extras.leaf_cluster(rng, c, _GAP_CLUSTER_RADIUS_M, 70))
    v, t = concatenate_meshes(meshes)
    gap = {"branch_id": prim.id, "arc_length_m": float(s), "point": q.tolist(),
           "cluster_centres": [c.tolist() for c in centres]}
    return v, t, gap


def _dead_leaves(rng: np.random.Generator,
                 tree: TreeModel) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """3-8 clusters of dead leaves left on laterals (or primaries on a young tree)."""
    hosts = tree.of_kind("lateral") or tree.primaries
    meshes, centres = [], []
    for _ in range(int(rng.integers(3, 9))):
        b = hosts[int(rng.integers(0, len(hosts)))]
        i = int(rng.integers(len(b.polyline) // 2, len(b.polyline)))
        c = b.polyline[i] + rng.normal(0.0, 0.02, 3)
        centres.append(c)
        meshes.append(extras.leaf_cluster(rng, c, rng.uniform(0.03, 0.06),
                                          int(rng.integers(5, 13))))
    v, t = concatenate_meshes(meshes)
    return v, t, centres

