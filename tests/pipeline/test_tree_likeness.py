"""Tree-likeness cues: a tree passes, noise of every size, a wall and a bush do not."""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

import numpy as np
import pytest

from benchmarks import non_tree_clouds as nt
from pipeline.skeleton_fit import SkeletonFit, fit_points
from pipeline.space_colonization import Skeleton, SkeletonConfig, grow_skeleton
from pipeline.tree_likeness import (
    TreeLikeness,
    TreeLikenessConfig,
    local_dimension,
    planar_fraction,
    tree_likeness,
)
from tests.pipeline.synthetic_tree import jujube_tree, sample_cloud

R = SkeletonConfig().search_radius
# The clouds whose skeletons the cues are measured on. A skeleton is grown once per cloud
# (1.5-2.6 s of CPU for the noise, the wall and the bush): tests that look at the same
# cloud share it and each computes the cues it asserts.
CLOUDS: dict[str, Callable[[], np.ndarray]] = {
    "tree-0": lambda: sample_cloud(jujube_tree(), seed=0),
    "tree-1": lambda: sample_cloud(jujube_tree(), seed=1),
    "uniform-5000": lambda: nt.uniform_cube(5_000, seed=1),
    "uniform-20000": lambda: nt.uniform_cube(20_000, seed=1),
    "wall": lambda: nt.wall(20_000),
    "bush": nt.bush,
    "house": nt.house,
}


@cache
def _grown(name: str) -> tuple[np.ndarray, Skeleton, SkeletonFit]:
    points = CLOUDS[name]()
    skel = grow_skeleton(points)
    grown = (points, skel, fit_points(skel, points, R))
    for array in _arrays(*grown):
        array.flags.writeable = False  # shared: no test may change what the others see
    return grown


def _likeness(name: str, cfg: TreeLikenessConfig | None = None) -> TreeLikeness:
    points, skel, fit = _grown(name)
    return tree_likeness(skel, points, fit, cfg)


def _arrays(points: np.ndarray, skel: Skeleton, fit: SkeletonFit) -> list[np.ndarray]:
    return [points, skel.nodes, skel.parent, fit.nearest, fit.distance, fit.radial,
            fit.node_radius, fit.node_points, fit.near]


@pytest.mark.parametrize("seed", [0, 1])
def test_a_tree_passes_every_cue(seed: int) -> None:
    lk = _likeness(f"tree-{seed}")
    assert lk.is_tree and lk.failed == ()
    assert lk.local_dimension < 2.3
    assert lk.shell_fraction > 0.8 and lk.straightness > 0.95
    assert lk.forks_per_metre < 4.0 and lk.taper_correlation < -0.3


@pytest.mark.parametrize("n", [5_000, 50_000, 500_000])
def test_noise_is_three_dimensional_at_any_size(n: int) -> None:
    assert local_dimension(nt.uniform_cube(n, seed=n)) > 2.6


def test_a_dense_noisy_tree_is_still_a_surface() -> None:
    # Far denser than the scanner's noise would let a k-neighbourhood see a surface: the
    # dimension is measured at >= 2 cm.
    rng = np.random.default_rng(4)
    tree = sample_cloud(jujube_tree(), seed=3)
    dense = tree[rng.integers(0, len(tree), 300_000)] + rng.normal(0, 0.0015, (300_000, 3))
    assert local_dimension(dense) < 2.3


@pytest.mark.parametrize("n", [5_000, 20_000])
def test_uniform_noise_is_not_a_tree(n: int) -> None:
    lk = _likeness(f"uniform-{n}")
    assert not lk.is_tree
    assert "fill a volume" in lk.failed[0]


def test_the_taper_cue_is_not_asked_of_a_thin_trunk() -> None:
    # A young tree's wood (trunk 1.3-2.5 cm) measures at the sensor's noise floor: tree
    # 203 of a new hard set measured a rank correlation of -0.04. Here the cue's threshold
    # is set so that the synthetic tree fails it; with the trunk ring under the floor it
    # is not applied, with a floor of 0 it is.
    points, skel, fit = _grown("tree-0")
    trunk = float(skel.parameters["trunk_radius"])
    strict = TreeLikenessConfig(max_taper_correlation=-0.99, taper_min_trunk_radius=0.0)
    assert any("taper" in f or "radius does not decrease" in f
               for f in tree_likeness(skel, points, fit, strict).failed)
    young = TreeLikenessConfig(max_taper_correlation=-0.99,
                               taper_min_trunk_radius=trunk + 0.001)
    assert not any("radius does not decrease" in f
                   for f in tree_likeness(skel, points, fit, young).failed)
    # A ringless cloud keeps the cue whatever the floor (every non-tree is ringless).
    wall_points, wall_skel, wall_fit = _grown("wall")
    assert not np.isfinite(float(wall_skel.parameters.get("trunk_radius", float("nan"))))
    assert any("radius does not decrease" in f for f in tree_likeness(
        wall_skel, wall_points, wall_fit, TreeLikenessConfig(taper_min_trunk_radius=1.0)).failed)


def test_a_wall_is_not_a_tree() -> None:
    lk = _likeness("wall")
    assert not lk.is_tree and len(lk.failed) >= 2


def test_disabled_the_test_never_says_no() -> None:
    lk = _likeness("uniform-5000", TreeLikenessConfig(enabled=False))
    assert lk.is_tree and lk.failed  # the cues are still measured and reported
    assert not _likeness("uniform-5000").is_tree  # what the test says when enabled


def test_noise_stops_before_a_skeleton_is_grown() -> None:
    from pipeline.cylinder_mesh import MeshConfig
    from pipeline.pipe_model import ModelConfig
    from pipeline.skeleton_analysis import AnalysisConfig
    from pipeline.tree_analysis import analyse_tree
    from pipeline.tree_likeness import NotATreeError

    with pytest.raises(NotATreeError, match="fill a volume like noise"):
        analyse_tree(nt.uniform_cube(200_000, seed=3), SkeletonConfig(), AnalysisConfig(),
                     ModelConfig(), MeshConfig())


def test_a_bush_has_no_trunk_and_no_single_stem() -> None:
    # Its twigs pass the surface, straightness, fork and taper cues; its base does not.
    lk = _likeness("bush")
    assert not lk.is_tree
    assert np.isnan(lk.trunk_radius) and lk.stem_crossings > 10
    assert any("no trunk" in f for f in lk.failed)
    assert any("not one stem" in f for f in lk.failed)


def test_a_tree_rises_from_one_ringed_stem() -> None:
    lk = _likeness("tree-0")
    assert lk.trunk_radius == pytest.approx(0.037, abs=0.004)
    assert lk.stem_crossings == 1
    record = lk.as_record()
    assert record["stem_crossings"] == 1 and record["trunk_radius_m"] > 0.03


def test_a_house_lies_on_flat_patches() -> None:
    lk = _likeness("house")
    assert lk.planar_fraction > 0.5 and not lk.is_tree
    assert any("flat patches" in f for f in lk.failed)
    tree = _likeness("tree-1")
    assert tree.planar_fraction < 0.05 and not any("flat" in f for f in tree.failed)


def test_a_thick_trunk_is_not_flat_at_the_planarity_scales() -> None:
    # A 40 cm trunk's side is flat at 15-30 cm (WoodSKE LP): measured from 0.6 m up.
    rng = np.random.default_rng(2)
    phi, z = rng.uniform(0.0, np.pi, 20_000), rng.uniform(0.0, 3.0, 20_000)
    trunk = np.column_stack([0.4 * np.cos(phi), -0.4 * np.sin(phi), z])
    cfg = TreeLikenessConfig()
    assert planar_fraction(trunk, tuple(cfg.planar_scales)) < cfg.max_planar_fraction
    assert planar_fraction(trunk, (0.15,)) > cfg.max_planar_fraction


def test_first_point_per_cell_is_row_wise_uniques() -> None:
    """planar_fraction's one point per cell: np.unique(axis=0)'s first rows, by int64 keys."""
    from pipeline.tree_likeness import _first_per_cell

    rng = np.random.default_rng(31)
    for _ in range(100):
        cells = rng.integers(0, int(rng.integers(1, 40)), (int(rng.integers(1, 2000)), 3))
        want = np.sort(np.unique(cells, axis=0, return_index=True)[1])
        assert np.array_equal(_first_per_cell(cells), want)
    huge = np.array([[0, 0, 0], [2**40, 2**40, 2**40], [0, 0, 0]])  # no int64 key: rows
    assert _first_per_cell(huge).tolist() == [0, 1]
