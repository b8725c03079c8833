"""Skeleton members that run down to the ground (a trellis post, a wire to it) are cut
away; the tree's wood, a drooping branch included, is kept."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline import clutter_members
from pipeline.clutter_members import _follow_post, cut_ground_members
from pipeline.line_fit import line_distances
from pipeline.skeleton_analysis import AnalysisConfig, analyse_skeleton
from pipeline.space_colonization import Skeleton, grow_skeleton
from tests.pipeline.synthetic_tree import (
    TrueBranch,
    TrueTree,
    _branch,
    _curved_axis,
    axis_distance,
    jujube_tree,
    sample_cloud,
)

POST_RADIUS = 0.05  # a 10 cm orchard post


def _post_touching(tree: TrueTree, arc: float) -> tuple[TrueBranch, np.ndarray]:
    """A vertical post from the ground to 1.8 m beside the first primary, its surface
    touching the primary at `arc` along it; and the post's axis foot."""
    primary = tree.of_kind("primary")[0]
    at = primary.point_at(arc)
    ahead = primary.point_at(arc + 0.05) - at
    side = np.array([-ahead[1], ahead[0]]) / np.linalg.norm(ahead[:2])
    foot = np.array([*(at[:2] + side * (POST_RADIUS + 0.015)), 0.0])
    up = np.array([0.0, 0.0, 1.0])
    axis = np.array([foot, foot + 0.9 * up, foot + 1.8 * up])
    return _branch("post", axis, POST_RADIUS, POST_RADIUS), foot


def _with(tree: TrueTree, *extra: TrueBranch) -> TrueTree:
    return TrueTree((*tree.branches, *extra))


def _wood_coverage(tree: TrueTree, skel: Skeleton) -> float:
    """Fraction of the trunk's and primaries' axes within 3 cm of a skeleton node."""
    samples = np.concatenate([
        np.array([b.point_at(s) for s in np.linspace(0.0, b.length, 60)])
        for b in tree.branches if b.kind in ("trunk", "primary")])
    d = np.min(np.linalg.norm(samples[:, None] - skel.nodes[None], axis=2), axis=1)
    return float(np.mean(d < 0.03))


def _near_post(nodes: np.ndarray, foot: np.ndarray, tree: TrueTree) -> np.ndarray:
    """Nodes on the post (within the post's radius + 3 cm of its axis) and not on wood."""
    on_post = np.linalg.norm(nodes[:, :2] - foot[:2], axis=1) < POST_RADIUS + 0.03
    d, r = axis_distance(tree, nodes)
    return on_post & (d > r + 0.03)


@pytest.fixture(scope="module")
def post_scene() -> tuple[TrueTree, TrueTree, np.ndarray, Skeleton]:
    tree = jujube_tree()
    post, foot = _post_touching(tree, 0.55)
    cloud = sample_cloud(_with(tree, post), seed=4, density=60_000)
    return tree, _with(tree, post), foot, grow_skeleton(cloud)


def test_the_skeleton_grows_onto_the_post(post_scene) -> None:
    # The premise: without the cut the post is in the skeleton, down to the ground.
    tree, _, foot, skel = post_scene
    on_post = _near_post(skel.nodes, foot, tree)
    assert on_post.sum() >= 10
    assert skel.nodes[on_post, 2].min() < 0.15


def test_a_post_touching_a_primary_is_cut_away(post_scene) -> None:
    tree, _, foot, skel = post_scene
    cut = cut_ground_members(skel, AnalysisConfig())
    before = _near_post(skel.nodes, foot, tree).sum()
    after = _near_post(cut.skeleton.nodes, foot, tree).sum()
    assert cut.removed_nodes >= before * 0.8
    assert after <= 0.15 * before  # a few short pieces on the post's faces may stay
    low = cut.skeleton.nodes[:, 2] < 0.2
    far = np.linalg.norm(cut.skeleton.nodes[:, :2], axis=1) > 0.25
    assert not np.any(low & far)  # nothing runs down to the ground any more
    # The wood stays: trunk and primaries covered as before the cut.
    assert _wood_coverage(tree, cut.skeleton) >= _wood_coverage(tree, skel) - 0.02
    assert len(cut.junctions) >= 1


def test_after_the_cut_the_primaries_are_the_true_ones(post_scene) -> None:
    tree, _, _, skel = post_scene
    cut = cut_ground_members(skel, AnalysisConfig())
    structure = analyse_skeleton(cut.skeleton)
    primaries = tree.of_kind("primary")
    assert len(structure.primaries) == len(primaries)
    for p in structure.pruning_points:  # every cut on a true primary's wood
        d, r = axis_distance(TrueTree(tuple(primaries)), p.position[None])
        assert d[0] < r[0] + 0.03


def test_a_wire_to_the_post_goes_with_it() -> None:
    tree = jujube_tree()
    primary = tree.of_kind("primary")[0]
    post, foot = _post_touching(tree, 0.55)
    # A level wire from the post, under the primary (touching it) and 0.3 m on past it.
    touch = primary.point_at(0.35) - [0.0, 0.0, 0.016]
    start = np.array([foot[0], foot[1], touch[2]])
    run = (touch - start) / np.linalg.norm(touch - start)
    wire_axis = np.array([start + run * POST_RADIUS, touch, touch + run * 0.3])
    wire = _branch("wire", wire_axis, 0.004, 0.004)
    post = _branch("post", post.axis, POST_RADIUS, POST_RADIUS)
    skel = grow_skeleton(sample_cloud(_with(tree, post, wire), seed=5, density=60_000))
    cut = cut_ground_members(skel, AnalysisConfig())
    nodes = cut.skeleton.nodes
    d, r = axis_distance(tree, nodes)
    off_wood = d > r + 0.03
    assert not np.any(off_wood & (nodes[:, 2] < 0.2))
    # The post is gone; what is left of the wire is the part beyond the tree, which does
    # not lead to the ground (a level wire alone is not cut: CHECK territory, not this).
    on_post = np.linalg.norm(nodes[:, :2] - foot[:2], axis=1) < POST_RADIUS + 0.03
    assert (off_wood & on_post).sum() <= 0.15 * max(1, (_near_post(skel.nodes, foot, tree)).sum())
    # The wire between the post and the tree, which led the skeleton down, is gone too.
    span = TrueTree((_branch("wire", np.array([wire_axis[0], touch - run * 0.04]),
                             0.004, 0.004),))
    between = axis_distance(span, nodes)[0] < 0.02
    assert (between & off_wood).sum() <= 1
    structure = analyse_skeleton(cut.skeleton)
    assert len(structure.primaries) == len(tree.of_kind("primary"))


def test_a_drooping_branch_that_does_not_reach_the_ground_is_kept() -> None:
    base = jujube_tree(with_stub=False)
    top = base.of_kind("trunk")[0].axis[-1]
    # A primary that spreads out and droops to 0.30 m above the ground at 0.8 m out.
    droop = _branch("primary", _curved_axis(top, 60.0, 5.0, 1.0, -30.0), 0.018, 0.008)
    tree = _with(base, droop)
    assert droop.axis[-1, 2] > 0.25
    skel = grow_skeleton(sample_cloud(tree, seed=6, density=60_000))
    cut = cut_ground_members(skel, AnalysisConfig())
    assert cut.removed_nodes == 0
    assert cut.skeleton.size == skel.size
    structure = analyse_skeleton(cut.skeleton)
    assert len(structure.primaries) == len(tree.of_kind("primary"))


def test_off_when_the_ground_height_is_zero(post_scene) -> None:
    _, _, _, skel = post_scene
    cut = cut_ground_members(skel, AnalysisConfig(clutter_ground_height=0.0))
    assert cut.removed_nodes == 0 and cut.skeleton is skel


def test_the_post_top_above_the_contact_goes_too(monkeypatch: pytest.MonkeyPatch) -> None:
    # A post (with its flat top) 15 cm higher than where the primary touches it: chains
    # grown over the post's top span less than a post's 30 cm foot (hard trees 44, 50
    # kept 25-53 such nodes). On a found post's line 15 cm is enough.
    tree = jujube_tree()
    primary = tree.of_kind("primary")[0]
    at = primary.point_at(0.55)
    _, foot = _post_touching(tree, 0.55)
    top = at[2] + 0.15
    body = _branch("post", np.array([foot, [foot[0], foot[1], top]]), POST_RADIUS,
                   POST_RADIUS)
    cap = _branch("post", np.array([[foot[0], foot[1], top], [foot[0], foot[1], top + 0.002]]),
                  POST_RADIUS, 0.002)
    skel = grow_skeleton(sample_cloud(_with(tree, body, cap), seed=8, density=60_000))

    def above_contact(nodes: np.ndarray) -> int:
        return int((_near_post(nodes, foot, tree) & (nodes[:, 2] > at[2] + 0.03)).sum())

    with monkeypatch.context() as m:  # the old rule: 30 cm pieces, the foot's own line
        m.setattr(clutter_members, "_follow_post", lambda nodes, parent, c, a, cfg: (c, a))
        old = cut_ground_members(skel, AnalysisConfig(clutter_post_piece_length=0.30))
    assert above_contact(old.skeleton.nodes) >= 20  # the premise: the old rule left them
    cut = cut_ground_members(skel, AnalysisConfig())
    assert above_contact(cut.skeleton.nodes) <= 0.5 * above_contact(old.skeleton.nodes)
    # Where the primary crosses the post its nodes are part of the web grown over the
    # post: a few cm of it (3 % of the trunk's and primaries' axes here) go with the
    # post, while its far part stays (the primaries below are all found).
    assert _wood_coverage(tree, cut.skeleton) >= _wood_coverage(tree, skel) - 0.04
    structure = analyse_skeleton(cut.skeleton)
    assert len(structure.primaries) == len(tree.of_kind("primary"))


def _chains(*chains: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and parents of separate chains, each node's parent the one before it."""
    nodes = np.vstack(chains)
    parent = np.arange(-1, len(nodes) - 1)
    parent[np.cumsum([0, *(len(c) for c in chains[:-1])])] = -1
    return nodes, parent


def _post_faces(centre_xy: tuple[float, float],
                half_width: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Skeleton chains up the four faces of a vertical 1.8 m post, each face's chain at
    its own heights (the skeleton grows up whichever faces the camera saw)."""
    x, y = centre_xy
    faces = ((x - half_width, y), (x + half_width, y), (x, y - half_width), (x, y + half_width))
    return _chains(*(np.array([(fx, fy, z) for z in np.arange(0.01 * k, 1.8, 0.04)])
                     for k, (fx, fy) in enumerate(faces)))


def test_the_post_line_follows_the_whole_post() -> None:
    # Hard tree 4: the foot's chains tilted the post's line 7 degrees, 14 cm off the post
    # at its top, so the post above the contact stayed. From such a foot line, refitted
    # through every node near it, the line stands on the post's axis over its height.
    nodes, parent = _post_faces((0.5, 0.0))
    tilt = np.deg2rad(7.0)
    foot_axis = np.array([np.sin(tilt), 0.0, np.cos(tilt)])
    centre, axis = _follow_post(nodes, parent, np.array([0.5, 0.0, 0.3]), foot_axis,
                                AnalysisConfig())
    assert abs(axis[2]) > np.cos(np.deg2rad(1.0))
    assert float(line_distances(np.array([[0.5, 0.0, 1.8]]), centre, axis)[0]) < 0.01
