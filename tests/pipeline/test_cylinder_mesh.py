"""Cone model, pruned skeleton and alpha-shape surface."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.cylinder_mesh import (
    MeshConfig,
    alpha_shape_mesh,
    cone_mesh,
    prune_skeleton,
    prune_with_radii,
)
from pipeline.pipe_model import pipe_radii
from pipeline.skeleton_analysis import analyse_skeleton
from pipeline.space_colonization import Skeleton, grow_skeleton
from tests.pipeline.synthetic_tree import jujube_tree, sample_cloud, straight_branch


@pytest.fixture(scope="module")
def tree_model() -> tuple[np.ndarray, Skeleton]:
    cloud = sample_cloud(jujube_tree(), seed=0, density=80_000)
    return cloud, grow_skeleton(cloud)


def test_cone_rings_have_the_node_radii(tree_model: tuple[np.ndarray, Skeleton]) -> None:
    _, skel = tree_model
    radii = pipe_radii(skel, 0.038)
    sides = 10
    v, t = cone_mesh(skel, radii, MeshConfig(sides=sides))
    edges = skel.size - 1
    assert v.shape == (2 * sides * edges, 3) and t.shape == (2 * sides * edges, 3)
    assert t.min() == 0 and t.max() == len(v) - 1
    child = np.flatnonzero(skel.parent >= 0)
    rings = v.reshape(edges, 2, sides, 3)
    a, b = skel.nodes[skel.parent[child]], skel.nodes[child]
    assert np.allclose(np.linalg.norm(rings[:, 0] - a[:, None], axis=2),
                       radii[skel.parent[child]][:, None])
    assert np.allclose(np.linalg.norm(rings[:, 1] - b[:, None], axis=2), radii[child][:, None])
    axis = (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)
    assert np.allclose(np.einsum("esk,ek->es", rings[:, 0] - a[:, None], axis), 0.0, atol=1e-12)


def test_cone_mesh_of_a_single_node_is_empty() -> None:
    v, t = cone_mesh(Skeleton(np.zeros((1, 3)), np.array([-1])), np.array([0.01]))
    assert v.shape == (0, 3) and t.shape == (0, 3)


def test_pruned_skeleton_ends_at_the_pruning_points(
        tree_model: tuple[np.ndarray, Skeleton]) -> None:
    _, skel = tree_model
    st = analyse_skeleton(skel)
    assert len(st.pruning_points) == 3
    pruned = prune_skeleton(skel, st)
    cut = pruned.nodes[-len(st.pruning_points):]
    assert np.allclose(cut, [pp.position for pp in st.pruning_points])
    children = pruned.children()
    assert all(len(children[i]) == 0 for i in range(pruned.size - 3, pruned.size))
    # No kept node lies downstream of a pruning point: every original node below a cut
    # edge's child end is gone, every other node kept.
    orig_children = skel.children()
    below = set()
    for pp in st.pruning_points:
        stack = [pp.edge[1]]
        while stack:
            v = stack.pop()
            below.add(v)
            stack.extend(int(k) for k in orig_children[v])
    kept = pruned.nodes[: pruned.size - 3]
    expect = skel.nodes[[i for i in range(skel.size) if i not in below]]
    assert np.array_equal(kept, expect)
    for pp, node in zip(st.pruning_points, range(pruned.size - 3, pruned.size), strict=True):
        branch = st.branches[pp.branch_id]
        path = 0.0
        v = node
        while pruned.parent[v] >= 0:
            if np.allclose(pruned.nodes[pruned.parent[v]], skel.nodes[branch.fork]):
                path += np.linalg.norm(pruned.nodes[v] - pruned.nodes[pruned.parent[v]])
                break
            path += np.linalg.norm(pruned.nodes[v] - pruned.nodes[pruned.parent[v]])
            v = pruned.parent[v]
        # The skeleton's way from the fork; the branch's first segment may instead come
        # from its beginning on the trunk's axis below (pipeline.primary_start).
        first = branch.polyline[1]
        expect = (pp.distance_from_branch_start - np.linalg.norm(first - branch.polyline[0])
                  + np.linalg.norm(first - skel.nodes[branch.fork]))
        # The cut sits on the branch's local axis, within a hair of the polyline.
        assert path == pytest.approx(expect, abs=0.002)


def test_pruned_radii_keep_the_tree_thickness(tree_model: tuple[np.ndarray, Skeleton]) -> None:
    _, skel = tree_model
    radii = pipe_radii(skel, 0.038)
    st = analyse_skeleton(skel, radii=radii)
    pruned, r = prune_with_radii(skel, st, radii)
    assert r.shape == (pruned.size,)
    assert np.allclose(r[-3:], [pp.branch_radius for pp in st.pruning_points])
    v, _ = cone_mesh(pruned, r)
    assert len(v) > 0


def test_straight_branch_prunes_to_itself() -> None:
    skel = grow_skeleton(sample_cloud(straight_branch(), seed=1, n_holes=0))
    pruned = prune_skeleton(skel, analyse_skeleton(skel))
    assert np.array_equal(pruned.nodes, skel.nodes)


def test_alpha_shape_wraps_the_cloud() -> None:
    cloud = sample_cloud(straight_branch(0.5, 0.03), seed=2, n_holes=0, density=60_000)
    v, t = alpha_shape_mesh(cloud, MeshConfig(alpha=0.02, alpha_max_points=3000))
    assert len(t) > 100 and t.max() < len(v)
    radial = np.linalg.norm(v[:, :2], axis=1)
    assert np.all(np.abs(radial - 0.03) < 0.01)
    empty_v, empty_t = alpha_shape_mesh(np.zeros((3, 3)))
    assert empty_v.shape == (0, 3) and empty_t.shape == (0, 3)


def test_unique_faces_is_row_wise_unique() -> None:
    """The alpha shape's face count by one int64 key per face gives np.unique(axis=0)'s
    first indices and counts, in its order (issue 11: the same surface.ply)."""
    from pipeline.cylinder_mesh import _unique_faces

    rng = np.random.default_rng(8)
    for _ in range(100):
        n = int(rng.integers(4, 30000))
        faces = np.sort(rng.integers(0, n, size=(int(rng.integers(3, 3000)), 3)), axis=1)
        faces = np.concatenate([faces, faces[: len(faces) // 3]]).astype(np.int32)
        rng.shuffle(faces)
        _, first, counts = np.unique(faces, axis=0, return_index=True, return_counts=True)
        got_first, got_counts = _unique_faces(faces, n)
        assert np.array_equal(got_first, first) and np.array_equal(got_counts, counts)
        assert counts.max() > 1  # duplicates present: boundary and inner faces both tested
