"""The hard scene set: every category occurs and is what its name says, checked against
the scene's geometry and against what the simulated Kinect actually sees."""

from __future__ import annotations

import json
from collections import Counter

import numpy as np
import pytest

from drivers.sim.hard_set import (
    AGES,
    FORMS,
    OCCLUSIONS,
    PLACEMENTS,
    hard_categories,
    hard_tree_shape,
)
from drivers.sim.kinect_sim import SimulatedKinect
from drivers.sim.scene_model import SimScene
from drivers.sim.scene_sets import build_scene
from drivers.sim.tree_model import generate_tree
from tests.drivers.test_sim_kinect import (
    camera_points,
    exact,
    make_rig,
    to_station,
    undistorted_depth,
)

HARD_IDS = range(1, 51)


def _first(pred) -> int:
    return next(i for i in HARD_IDS if pred(hard_categories(i)))


def _render(scene: SimScene) -> dict[float, np.ndarray]:
    """Noise-free station-frame points of both views (platform without errors)."""
    cam = SimulatedKinect(scene, make_rig(), exact())
    cam.open()
    ir = cam.camera_params().ir
    out = {}
    try:
        for motor in (0.0, 180.0):
            cam.rig.set_motor(motor, False)
            depth = cam.capture_burst(1).frames[0].depth_mm
            pts, _ = camera_points(undistorted_depth(depth, ir), ir)
            out[motor] = to_station(pts, cam.rig.camera_pose())
    finally:
        cam.close()
    return out


def _on_ball(points: np.ndarray, centre: list[float], radius: float) -> int:
    return int((np.abs(np.linalg.norm(points - np.asarray(centre), axis=1) - radius)
                < 0.005).sum())


def test_every_category_value_occurs_in_fifty_trees() -> None:
    cats = [hard_categories(i) for i in HARD_IDS]
    for name, values in (("placement", PLACEMENTS), ("occlusion", OCCLUSIONS),
                         ("age", AGES), ("form", FORMS)):
        seen = Counter(getattr(c, name) for c in cats)
        assert set(seen) == set(values), name
        assert min(seen.values()) >= 5, (name, seen)  # enough trees to give a figure
    for extra in ("lean", "dead_leaves", "clutter"):
        assert 5 <= sum(getattr(c, extra) for c in cats) <= 45, extra


def test_same_id_same_hard_scene_and_ids_differ() -> None:
    a = json.dumps(build_scene(9, scene_set="hard").ground_truth())
    b = json.dumps(build_scene(9, scene_set="hard").ground_truth())
    c = json.dumps(build_scene(13, scene_set="hard").ground_truth())
    assert a == b and a != c


def test_standard_set_is_unchanged_by_the_hard_set() -> None:
    std = build_scene(4).ground_truth()
    assert std["scene_set"] == "standard" and std["categories"]["placement"] == "scalene"
    assert all(p["length"] > 0.7 for p in std["primaries"])
    # The hard scene of the same id is another tree.
    hard = build_scene(4, scene_set="hard").ground_truth()
    assert hard["scene_set"] == "hard" and hard["branches"] != std["branches"]


def test_young_trees_have_short_primaries_some_under_the_50_cm_rule() -> None:
    young = [i for i in HARD_IDS if hard_categories(i).age == "young"][:8]
    under = 0
    for i in young:
        tree = generate_tree(i, hard_tree_shape(hard_categories(i)))
        lengths = [p.length for p in tree.primaries]
        assert all(0.2 <= x <= 0.6 for x in lengths), (i, lengths)
        under += sum(x < 0.5 for x in lengths)
    assert under >= 5
    i = young[0]
    truth = build_scene(i, scene_set="hard").ground_truth()
    flags = [(p["length"] < 0.5, p["under_50cm_rule"]) for p in truth["primaries"]]
    assert all(a == b for a, b in flags) and any(a for a, _ in flags)
    for p in truth["primaries"]:  # the true cut at 2/3 of the polyline
        poly = np.asarray(p["polyline"])
        seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
        assert p["length"] == pytest.approx(seg.sum())
        assert p["cut_distance_from_start"] == pytest.approx(2 / 3 * seg.sum())


def test_old_and_leaning_trees_are_thicker_and_lean() -> None:
    old = [i for i in HARD_IDS if hard_categories(i).age == "old"]
    radii = [generate_tree(i, hard_tree_shape(hard_categories(i))).root_radius for i in old]
    assert min(radii) >= 0.045
    lean = _first(lambda c: c.lean and c.form == "open_center")
    trunk = generate_tree(lean, hard_tree_shape(hard_categories(lean))).trunk.polyline
    top = trunk[-1] - trunk[0]
    assert np.degrees(np.arctan2(np.hypot(top[0], top[1]), top[2])) >= 7.0


def test_central_leader_trunk_runs_to_the_top_with_scaffolds_along_it() -> None:
    i = _first(lambda c: c.form == "central_leader")
    truth = build_scene(i, scene_set="hard").ground_truth()
    assert truth["form"] == "central_leader"
    trunk = next(b for b in truth["branches"] if b["kind"] == "trunk")
    trunk_top = np.asarray(trunk["polyline"])[-1, 2]
    assert trunk_top >= 0.8 * truth["height"]
    starts = sorted(np.asarray(trunk["polyline"])[b["start_on_parent_index"], 2]
                    for b in truth["branches"] if b["kind"] == "primary")
    assert len(starts) >= 4 and starts[-1] - starts[0] >= 0.3  # tiers, not one crotch


@pytest.fixture(scope="module")
def near_isosceles_gap() -> tuple[dict, dict[float, np.ndarray]]:
    i = _first(lambda c: c.placement == "near_isosceles" and c.occlusion == "gap")
    scene = build_scene(i, scene_set="hard")
    return scene.ground_truth(), _render(scene)


def test_near_isosceles_triangle_has_two_sides_6_to_20_mm_apart(near_isosceles_gap) -> None:
    truth, _ = near_isosceles_gap
    c = np.array([b["centre"] for b in truth["balls"]])
    sides = np.sort([np.linalg.norm(c[i] - c[j]) for i, j in ((0, 1), (1, 2), (0, 2))])
    gaps = np.diff(sides)
    assert ((gaps >= 0.006 - 1e-6) & (gaps <= 0.020)).sum() == 1
    assert gaps.max() >= 0.05
    rho = np.hypot(c[:, 0], c[:, 1])
    assert np.all((rho >= 0.4) & (rho <= 1.2))


def test_gap_hides_a_stretch_of_a_primary_from_both_views(near_isosceles_gap) -> None:
    truth, views = near_isosceles_gap
    gap = truth["gap"]
    prim = next(p for p in truth["primaries"] if p["branch_id"] == gap["branch_id"])
    assert prim["longest_unseen_m"] >= 0.06
    poly = np.asarray(prim["polyline"])
    radius = np.interp(gap["arc_length_m"],
                       np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0),
                                                                      axis=1))]),
                       np.asarray(prim["radii"]))
    point = np.asarray(gap["point"])
    merged = np.vstack(list(views.values()))
    # Nothing of the branch surface is seen around the gap's centre ...
    near = np.linalg.norm(merged - point, axis=1) < radius + 0.01
    assert near.sum() == 0
    # ... while most of the branch is seen, its far end included.
    assert prim["seen_fraction"] > 0.5 and prim["far_end_seen"]
    tip = poly[-3]
    assert (np.linalg.norm(merged - tip, axis=1) < 0.02).sum() > 0


def test_hidden_ball_is_occluded_from_one_camera_only() -> None:
    i = _first(lambda c: c.placement == "hidden_ball" and c.age != "young")
    scene = build_scene(i, scene_set="hard")
    truth = scene.ground_truth()
    hidden = truth["hidden_ball"]
    ball = truth["balls"][hidden["ball"]]
    vis = truth["ball_visibility"][hidden["ball"]]["visible_fraction"]
    other = "180" if hidden["hidden_from_view"] == "0" else "0"
    assert vis[hidden["hidden_from_view"]] < 0.5 and vis[other] > 0.8
    views = _render(scene)
    seen = {k: _on_ball(v, ball["centre"], ball["radius"]) for k, v in views.items()}
    hidden_motor = float(hidden["hidden_from_view"])
    assert seen[hidden_motor] < 0.5 * seen[180.0 - hidden_motor]


def test_four_balls_are_all_seen_from_both_views() -> None:
    i = _first(lambda c: c.placement == "four_balls")
    scene = build_scene(i, scene_set="hard")
    truth = scene.ground_truth()
    assert len(truth["balls"]) == 4
    views = _render(scene)
    for b in truth["balls"]:
        for pts in views.values():
            assert _on_ball(pts, b["centre"], b["radius"]) > 200


def test_clutter_and_dead_leaves_are_in_the_scene() -> None:
    i = _first(lambda c: c.clutter and c.dead_leaves)
    scene = build_scene(i, scene_set="hard")
    kinds = Counter(p.kind for p in scene.parts)
    names = {p.name for p in scene.parts}
    assert kinds["clutter"] >= 2 and "weeds" in names and ({"post", "wire"} & names)
    assert "dead_leaves" in names
    truth = scene.ground_truth()
    assert truth["dead_leaf_clusters"] >= 3
    assert {c["kind"] for c in truth["clutter"]} >= {"weeds"}
