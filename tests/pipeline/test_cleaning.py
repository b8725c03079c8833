"""Cleaning: pass-through, ground plane, SOR (paper's k=40, lambda=0.5), voxel grid,
target removal, on synthetic views."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.cleaning import (
    CleaningConfig,
    CurveRule,
    clean_view,
    fit_ground_plane,
    pass_through,
    statistical_outlier_mask,
    target_mask,
    voxel_downsample,
)
from pipeline.registration_errors import InvalidPointsError
from tests.pipeline import synthetic_views as sv


@pytest.fixture(scope="module")
def view() -> tuple[np.ndarray, np.ndarray]:
    return sv.view_cloud(sv.CAMERA0, np.random.default_rng(7))


def test_pass_through_keeps_only_the_box() -> None:
    pts = np.array([[0.0, 0.0, 1.0], [1.5, 0.0, 1.0], [0.0, -1.3, 0.5], [1.2, 1.2, 2.2]])
    mask = pass_through(pts, ((-1.2, -1.2, -0.2), (1.2, 1.2, 2.2)))
    assert mask.tolist() == [True, False, False, True]


def test_ground_plane_is_found_horizontal_at_zero(view: tuple[np.ndarray, np.ndarray]) -> None:
    pts, labels = view
    fit = fit_ground_plane(pts, distance=0.02, seed=3)
    assert fit is not None
    normal, d, inliers = fit
    assert normal[2] > np.cos(np.radians(0.5))
    assert abs(d) < 0.002
    ground = labels == sv.GROUND
    assert inliers[ground].mean() > 0.99
    assert inliers[labels == sv.BALL].sum() == 0


def test_ground_plane_none_without_low_points_or_when_too_steep() -> None:
    rng = np.random.default_rng(0)
    high = rng.uniform([-1, -1, 0.5], [1, 1, 1.5], (2000, 3))
    assert fit_ground_plane(high) is None
    x, y = rng.uniform(-1, 1, (2, 3000))
    steep = np.column_stack([x, y, 0.1 + 0.5 * x]) * [1, 1, 0.2]  # 5.7 deg: allowed
    assert fit_ground_plane(steep, max_tilt_rad=np.radians(10)) is not None
    wall = np.column_stack([x, y, 0.1 + 0.5 * x])  # 26.6 deg: not ground
    assert fit_ground_plane(wall, max_height=1.0, max_tilt_rad=np.radians(10)) is None


def test_sor_removes_outliers_and_keeps_branches() -> None:
    rng = np.random.default_rng(11)
    cams = sv.CAMERA0
    cyl = np.concatenate([sv.cylinder(p0, p1, r, cams, rng) for p0, p1, r in sv.tree_cylinders()])
    outliers = rng.uniform([-1.0, -1.0, 0.0], [1.0, 1.0, 1.8], (int(0.02 * len(cyl)), 3))
    pts = np.concatenate([cyl, outliers])
    keep = statistical_outlier_mask(pts, k=40, std_ratio=0.5)
    assert keep[: len(cyl)].mean() > 0.95
    assert (~keep[len(cyl):]).mean() > 0.9
    # The thin laterals (8 mm radius) survive too.
    thin = np.concatenate([sv.cylinder(p0, p1, r, cams, np.random.default_rng(1))
                           for p0, p1, r in sv.tree_cylinders() if r < 0.01])
    keep_thin = statistical_outlier_mask(np.concatenate([pts, thin]), 40, 0.5)[len(pts):]
    assert keep_thin.mean() > 0.9


def test_voxel_downsample_keeps_one_real_point_per_voxel() -> None:
    rng = np.random.default_rng(2)
    pts = rng.uniform(0, 0.1, (5000, 3))
    colors = (pts * 2550).astype(np.uint8)
    sub, sub_col, idx = voxel_downsample(pts, 0.02, colors)
    assert sub.shape[0] == 125
    assert np.array_equal(sub, pts[idx]) and np.array_equal(sub_col, colors[idx])
    cells = np.floor(sub / 0.02).astype(int)
    assert np.unique(cells, axis=0).shape[0] == sub.shape[0]
    same, _, all_idx = voxel_downsample(pts, 0.0)
    assert np.array_equal(same, pts) and all_idx.size == 5000


def test_clean_view_drops_ground_neighbours_and_noise(view: tuple[np.ndarray, np.ndarray]) -> None:
    pts, labels = view
    res = clean_view(pts, None, CleaningConfig(), keep_mask_for_balls=True, seed=1)
    kept = np.zeros(len(pts), dtype=bool)
    kept[res.kept_indices] = True
    assert kept[labels == sv.TREE].mean() > 0.95
    assert kept[labels == sv.GROUND].mean() < 0.005
    far_neighbour = (labels == sv.NEIGHBOUR) & (np.abs(pts[:, 0]) > 1.2)
    assert not kept[far_neighbour].any()
    assert kept[labels == sv.OUTLIER].mean() < 0.2
    # Balls and stands are still there: they are found before the tree is cleaned.
    assert kept[labels == sv.BALL].mean() > 0.9
    search = np.zeros(len(pts), dtype=bool)
    search[res.target_search_indices] = True
    assert search[labels == sv.BALL].mean() > 0.99 and search[labels == sv.STAND].mean() > 0.9
    assert sum(res.removed.values()) == len(pts) - res.kept_indices.size
    assert res.ground_plane is not None and res.ground_plane.normal[2] > 0.999


def test_clean_view_with_target_centres_removes_balls_and_stands(
    view: tuple[np.ndarray, np.ndarray],
) -> None:
    pts, labels = view
    res = clean_view(pts, None, CleaningConfig(), target_centres=sv.BALL_CENTRES,
                     target_radius=sv.BALL_RADIUS, seed=1)
    kept = np.zeros(len(pts), dtype=bool)
    kept[res.kept_indices] = True
    assert not kept[labels == sv.BALL].any()
    assert kept[labels == sv.STAND].mean() < 0.05
    assert kept[labels == sv.TREE].mean() > 0.95
    assert res.removed["targets"] > 0
    direct = target_mask(pts, sv.BALL_CENTRES, sv.BALL_RADIUS)
    assert direct[labels == sv.BALL].all() and not direct[labels == sv.TREE].any()


def test_clean_view_is_deterministic(view: tuple[np.ndarray, np.ndarray]) -> None:
    pts, _ = view
    a = clean_view(pts, None, CleaningConfig(voxel_size=0.005), seed=4)
    b = clean_view(pts, None, CleaningConfig(voxel_size=0.005), seed=4)
    assert np.array_equal(a.kept_indices, b.kept_indices) and a.removed == b.removed
    assert a.removed["voxel"] > 0


def test_bad_input_raises_typed_errors() -> None:
    with pytest.raises(InvalidPointsError):
        clean_view(np.zeros((10, 2)), None, CleaningConfig())
    with pytest.raises(InvalidPointsError):
        clean_view(np.zeros((10, 3)), np.zeros((9, 3)), CleaningConfig())
    with pytest.raises(InvalidPointsError):
        statistical_outlier_mask(np.full((5, 3), np.nan))


def _thin_branch_scene(rng: np.random.Generator) -> tuple[np.ndarray, int, int]:
    """A trunk-like surface sampled at Kinect spacing (5.5 mm, a pixel at 2 m) with a
    thin branch (two pixels wide, 40 cm long) leaving it and 60 stray points: the
    points, and where the branch and the strays start."""
    s = 0.0055
    u, v = np.meshgrid(np.arange(0, 0.30, s), np.arange(0, 0.60, s))
    surface = np.column_stack([u.ravel(), np.zeros(u.size), v.ravel()])
    t = np.arange(0.0, 0.40, s)
    branch = np.concatenate([np.column_stack([0.30 + t * 0.8, dy + 0 * t, 0.3 + t * 0.6])
                             for dy in (0.0, s)])
    strays = rng.uniform([-0.3, -0.3, 0.0], [0.9, 0.3, 0.9], (60, 3))
    pts = np.concatenate([surface, branch, strays])
    pts += rng.normal(0.0, 0.0014, pts.shape)
    return pts, len(surface), len(surface) + len(branch)


def test_sor_keeps_a_thin_branch_at_kinect_spacing_and_still_drops_strays() -> None:
    pts, b0, s0 = _thin_branch_scene(np.random.default_rng(3))
    paper = statistical_outlier_mask(pts, 40, 0.5)
    assert paper[b0:s0].mean() < 0.6  # SOR alone removes much of the thin branch
    kept = statistical_outlier_mask(pts, 40, 0.5, CurveRule())
    assert kept[b0:s0].mean() > 0.95
    assert kept[:b0].mean() > 0.95
    assert (~kept[s0:]).mean() > 0.9
    cfg = CleaningConfig(box_min=(-1, -1, -1), box_max=(2, 2, 2), remove_ground=False)
    res = clean_view(pts, None, cfg)
    assert np.isin(np.arange(b0, s0), res.kept_indices).mean() > 0.95
    off = clean_view(pts, None, CleaningConfig(box_min=(-1, -1, -1), box_max=(2, 2, 2),
                                               remove_ground=False, sor_keep_curves=False))
    assert np.isin(np.arange(b0, s0), off.kept_indices).mean() < 0.6


def test_thin_curves_near_the_ground_are_not_put_back() -> None:
    """Grass and weeds are thin curves too; under curve_min_height they stay removed."""
    pts, b0, s0 = _thin_branch_scene(np.random.default_rng(4))
    low = pts.copy()
    low[:, 2] -= 0.29  # the branch now runs from 1 to 25 cm above the ground
    cfg = CleaningConfig(box_min=(-1, -1, -1), box_max=(2, 2, 2), remove_ground=False)
    kept = np.isin(np.arange(b0, s0), clean_view(low, None, cfg).kept_indices)
    assert kept.mean() < 0.6
    high = np.isin(np.arange(b0, s0), clean_view(pts, None, cfg).kept_indices)
    assert high.mean() > 0.95


def test_a_straight_wire_is_not_put_back_as_a_curve() -> None:
    """A trellis wire is a thin curve too, but dead straight across the box: it stays
    removed while the thin branch beside it comes back."""
    rng = np.random.default_rng(5)
    pts, b0, s0 = _thin_branch_scene(rng)
    x = np.arange(-0.6, 1.2, 0.0055)
    x = x[rng.random(x.size) < 0.6]  # a 3 mm wire is hit by about 60 % of the rays
    wire = np.column_stack([x, np.full(x.size, 0.25), np.full(x.size, 0.75)])
    wire += rng.normal(0.0, 0.0014, wire.shape)
    scene = np.concatenate([pts, wire])
    paper = statistical_outlier_mask(scene, 40, 0.5)
    kept = statistical_outlier_mask(scene, 40, 0.5, CurveRule())
    assert kept[b0:s0].mean() > 0.95
    assert (kept[len(pts):] & ~paper[len(pts):]).mean() < 0.2  # most of the wire stays out
    loose = statistical_outlier_mask(scene, 40, 0.5, CurveRule(max_straight_run=0.0))
    assert (loose[len(pts):] & ~paper[len(pts):]).mean() > 0.3  # without the run test


def _straight_runs_by_definition(points: np.ndarray, axes: np.ndarray,
                                 longest: float) -> np.ndarray:
    """The wire test point by point, as its docstring defines it (the reference)."""
    from pipeline.cleaning import RUN_RADIUS, RUN_WIDTH

    wire = np.zeros(len(points), dtype=bool)
    fellows = []
    for i, (p, a) in enumerate(zip(points, axes, strict=True)):
        rel = points - p
        t = rel @ a
        on = (np.linalg.norm(rel, axis=1) <= RUN_RADIUS) & \
            (np.linalg.norm(rel - t[:, None] * a, axis=1) <= RUN_WIDTH)
        fellows.append(np.flatnonzero(on))
        wire[i] = on.sum() >= 20 and np.ptp(t[on]) > longest
    out = wire.copy()
    for i in np.flatnonzero(wire):
        out[fellows[i]] = True
    return out


@pytest.mark.parametrize("longest", [0.9, 0.4])
def test_the_wire_test_is_its_definition_with_the_probes(longest: float) -> None:
    """The two end probes only skip points that cannot be on a long run: wires, a bush of
    short twigs and scattered points give the same answer as the definition."""
    from pipeline.cleaning import _straight_runs

    rng = np.random.default_rng(11)
    x = np.arange(-0.6, 0.6, 0.006)
    wire = np.column_stack([x, np.full(x.size, 0.2), np.full(x.size, 0.8)])
    twigs = []
    for _ in range(25):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        s = rng.uniform(0.0, rng.uniform(0.1, 0.7), 40)
        twigs.append(rng.normal(0.0, 0.3, 3) + s[:, None] * d)
    pts = np.concatenate([wire, *twigs, rng.uniform(-0.7, 0.7, (150, 3))])
    pts += rng.normal(0.0, 0.001, pts.shape)
    axes = np.concatenate([np.tile([1.0, 0.0, 0.0], (len(wire), 1)),
                           *[np.tile((t[-1] - t[0]) / np.linalg.norm(t[-1] - t[0]), (40, 1))
                             for t in twigs],
                           rng.normal(size=(150, 3))])
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    expected = _straight_runs_by_definition(pts, axes, longest)
    assert expected[: len(wire)].mean() > 0.9  # the case holds a wire to find
    assert np.array_equal(_straight_runs(pts, axes, longest), expected)
