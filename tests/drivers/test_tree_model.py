"""The procedural jujube tree and its tube mesh."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drivers.sim.tree_model import PRUNING_FRACTION, TreeModel, generate_tree
from drivers.sim.tube_mesh import concatenate_meshes, tube_mesh

TREE_IDS = range(1, 31)


@pytest.fixture(scope="module")
def trees() -> list[TreeModel]:
    return [generate_tree(i) for i in TREE_IDS]


def _azimuth(b) -> float:
    d = b.polyline[-1] - b.polyline[0]
    return math.atan2(d[1], d[0])


def test_same_id_gives_the_same_tree_and_ids_differ() -> None:
    a, b, c = generate_tree(7), generate_tree(7), generate_tree(8)
    assert len(a.branches) == len(b.branches)
    for x, y in zip(a.branches, b.branches, strict=True):
        assert (x.kind, x.parent_id, x.start_on_parent_index) == (y.kind, y.parent_id,
                                                                  y.start_on_parent_index)
        np.testing.assert_array_equal(x.polyline, y.polyline)
        np.testing.assert_array_equal(x.radii, y.radii)
    assert a.height != c.height or a.root_radius != c.root_radius


def test_trunk_root_and_height_ranges(trees: list[TreeModel]) -> None:
    for t in trees:
        trunk = t.trunk
        np.testing.assert_allclose(trunk.polyline[0], [0.0, 0.0, 0.0], atol=1e-12)
        assert 0.30 <= trunk.polyline[-1, 2] <= 0.60
        # A small lean only.
        assert np.hypot(*trunk.polyline[-1, :2]) < 0.08
        assert 0.034 <= t.root_radius <= 0.041
        assert t.root_radius == pytest.approx(trunk.radii[0])
        assert 1.5 <= t.height <= 1.9
        assert t.height == pytest.approx(max(b.polyline[:, 2].max() for b in t.branches))


def test_primaries_count_length_direction_and_spread(trees: list[TreeModel]) -> None:
    saw_two_at_top = saw_inner = False
    for t in trees:
        prims = t.primaries
        assert 3 <= len(prims) <= 4
        top = len(t.trunk.polyline) - 1
        at_top = [p for p in prims if p.start_on_parent_index == top]
        assert 1 <= len(at_top) <= 2
        saw_two_at_top |= len(at_top) == 2
        saw_inner |= len(at_top) < len(prims)
        for p in prims:
            assert p.parent_id == t.trunk.id
            assert 0.70 <= p.length <= 1.40
            # Starts on the trunk axis, at the stated point.
            np.testing.assert_allclose(p.polyline[0], t.trunk.polyline[p.start_on_parent_index])
            chord = p.polyline[-1] - p.polyline[0]
            elevation = math.degrees(math.atan2(chord[2], np.hypot(chord[0], chord[1])))
            assert 30.0 <= elevation <= 72.0
            ratio = p.radii[0] / t.trunk.radii[p.start_on_parent_index]
            assert 0.55 - 1e-9 <= ratio <= 0.70 + 1e-9
            assert p.radii[-1] == pytest.approx(0.005)
            assert np.all(np.diff(p.radii) <= 1e-12)
        az = np.sort([_azimuth(p) for p in prims])
        gaps = np.diff(np.concatenate([az, az[:1] + 2 * math.pi]))
        assert math.degrees(gaps.min()) >= 55.0  # 60 at the start, gentle curvature after
    assert saw_two_at_top and saw_inner


def test_laterals_and_dead_branches(trees: list[TreeModel]) -> None:
    saw_dead = False
    for t in trees:
        by_id = {b.id: b for b in t.branches}
        assert sorted(by_id) == list(range(len(t.branches)))
        for b in t.of_kind("lateral"):
            parent = by_id[b.parent_id]
            assert parent.kind == "primary"
            assert 0.10 <= b.length <= 0.40
            assert np.all((b.radii >= 0.004 - 1e-12) & (b.radii <= 0.010 + 1e-12))
            np.testing.assert_allclose(b.polyline[0], parent.polyline[b.start_on_parent_index])
            # The primary stays the longest path from its beginning point.
            along = np.linalg.norm(np.diff(parent.polyline[: b.start_on_parent_index + 1],
                                           axis=0), axis=1).sum()
            assert along + b.length < parent.length
        for b in t.of_kind("dead"):
            saw_dead = True
            assert b.length < 0.4
            assert by_id[b.parent_id].kind in ("trunk", "primary")
    assert saw_dead


def test_pruning_point_at_two_thirds_of_each_primary(trees: list[TreeModel]) -> None:
    for t in trees:
        points = t.pruning_points()
        assert [p.branch_id for p in points] == [b.id for b in t.primaries]
        for p, b in zip(points, t.primaries, strict=True):
            assert p.branch_length == pytest.approx(b.length)
            assert p.distance_from_branch_start == pytest.approx(PRUNING_FRACTION * b.length)
            assert np.linalg.norm(p.direction) == pytest.approx(1.0)
            # On the polyline: the arc lengths to the point and on to the tip add up.
            seg = np.linalg.norm(np.diff(b.polyline, axis=0), axis=1)
            cum = np.concatenate([[0.0], np.cumsum(seg)])
            i = np.searchsorted(cum, p.distance_from_branch_start) - 1
            assert np.linalg.norm(p.position - b.polyline[i]) == pytest.approx(
                p.distance_from_branch_start - cum[i], abs=1e-9)
            assert (b.polyline[-1] - p.position) @ p.direction > 0.0
            assert b.radii[-1] < p.branch_radius < b.radii[0]
            d = p.to_dict()
            assert set(d) >= {"id", "branch_id", "position", "direction", "branch_radius",
                              "distance_from_branch_start", "branch_length"}


def test_translated_moves_everything() -> None:
    t = generate_tree(3)
    m = t.translated((1.5, 0.0, 0.0))
    shift = m.trunk.polyline - t.trunk.polyline
    np.testing.assert_allclose(shift, np.tile([1.5, 0, 0], (len(shift), 1)), atol=1e-12)
    moved = m.pruning_points()[0].position - t.pruning_points()[0].position
    np.testing.assert_allclose(moved, [1.5, 0.0, 0.0], atol=1e-12)
    assert m.height == pytest.approx(t.height)


def test_tube_mesh_rings_lie_at_the_radius_and_face_outward() -> None:
    s = np.linspace(0.0, 1.0, 30)
    axis = np.stack([0.3 * np.sin(2 * s), 0.2 * s**2, s], axis=1)  # curved
    radii = 0.03 - 0.02 * s
    sides = 12
    v, tri = tube_mesh(axis, radii, sides=sides)
    assert tri.dtype == np.int32 and tri.min() >= 0 and tri.max() < len(v)
    assert len(v) == 30 * sides + 2
    assert len(tri) == 2 * 29 * sides + 2 * sides
    ring = v[: 30 * sides].reshape(30, sides, 3)
    np.testing.assert_allclose(np.linalg.norm(ring - axis[:, None, :], axis=2),
                               np.repeat(radii[:, None], sides, 1), rtol=1e-9)
    # Side faces: the normal points away from the axis point of their first ring.
    side = tri[: 2 * 29 * sides]
    p = v[side]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    centre = axis[np.minimum(side[:, 0] // sides, 29)]
    assert np.all(np.einsum("ij,ij->i", n, p.mean(axis=1) - centre) > 0.0)
    # A closed surface: every edge is shared by exactly two triangles.
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2)


def test_tube_mesh_has_no_twist_along_a_bend() -> None:
    # A quarter circle: parallel-transported frames keep neighbouring rings aligned.
    a = np.linspace(0.0, np.pi / 2, 40)
    axis = np.stack([np.sin(a), np.zeros_like(a), np.cos(a)], axis=1)
    v, _ = tube_mesh(axis, np.full(40, 0.02), sides=10, cap_start=False, cap_end=False)
    ring = v.reshape(40, 10, 3) - axis[:, None, :]
    step = np.linalg.norm(ring[1:] - ring[:-1], axis=2)
    assert step.max() < 0.03  # matching vertices of consecutive rings stay close


def test_concatenate_meshes_offsets_indices() -> None:
    a = tube_mesh(np.array([[0, 0, 0], [0, 0, 1.0]]), np.array([0.1, 0.1]), sides=4)
    b = tube_mesh(np.array([[1, 0, 0], [1, 0, 1.0]]), np.array([0.1, 0.1]), sides=4)
    v, t = concatenate_meshes([a, b])
    assert len(v) == len(a[0]) + len(b[0])
    np.testing.assert_array_equal(t[len(a[1]):], b[1] + len(a[0]))


def test_tube_mesh_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="two distinct"):
        tube_mesh(np.zeros((3, 3)), np.ones(3))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        tube_mesh(np.zeros((3, 2)), np.ones(3))


def test_shape_variants_young_central_leader_and_no_laterals() -> None:
    from dataclasses import replace

    from drivers.sim.tree_model import TreeShape

    bare = generate_tree(5, replace(TreeShape(), lateral_count=(0, 0),
                                    dead_branch_probability=0.0))
    assert {b.kind for b in bare.branches} == {"trunk", "primary"}
    leader = generate_tree(5, replace(TreeShape(), form="central_leader", primary_count=(4, 6),
                                      primary_length_m=(0.4, 1.0)))
    trunk = leader.trunk.polyline
    assert trunk[-1, 2] >= 0.8 * leader.height  # the leader is the trunk's continuation
    assert 4 <= len(leader.primaries) <= 6
    assert all(p.start_on_parent_index < len(trunk) - 1 for p in leader.primaries)
    # Laterals allowed past the primary's tip: some lateral then reaches farther from the
    # primary's start than the primary's own tip does, on some tree.
    long_laterals = False
    for i in range(1, 16):
        t = generate_tree(i, replace(TreeShape(), lateral_tip_margin_m=-0.08))
        for lat in t.of_kind("lateral"):
            parent = t.branches[lat.parent_id]
            along = np.linalg.norm(np.diff(parent.polyline[:lat.start_on_parent_index + 1],
                                           axis=0), axis=1).sum()
            long_laterals |= along + lat.length > parent.length
    assert long_laterals
