"""Tree-likeness cues: a tree passes, noise of every size, a wall and a bush do not."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks import non_tree_clouds as nt
from pipeline.skeleton_fit import fit_points
from pipeline.space_colonization import SkeletonConfig, grow_skeleton
from pipeline.tree_likeness import (
    TreeLikeness,
    TreeLikenessConfig,
    local_dimension,
    planar_fraction,
    tree_likeness,
)
from tests.pipeline.synthetic_tree import jujube_tree, sample_cloud

R = SkeletonConfig().search_radius


def _likeness(points: np.ndarray, cfg: TreeLikenessConfig | None = None) -> TreeLikeness:
    skel = grow_skeleton(points)
    return tree_likeness(skel, points, fit_points(skel, points, R), cfg)


@pytest.mark.parametrize("seed", [0, 1])
def test_a_tree_passes_every_cue(seed: int) -> None:
    lk = _likeness(sample_cloud(jujube_tree(), seed=seed))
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
    lk = _likeness(nt.uniform_cube(n, seed=1))
    assert not lk.is_tree
    assert "fill a volume" in lk.failed[0]


def test_a_wall_is_not_a_tree() -> None:
    lk = _likeness(nt.wall(20_000))
    assert not lk.is_tree and len(lk.failed) >= 2


def test_disabled_the_test_never_says_no() -> None:
    lk = _likeness(nt.uniform_cube(5_000, seed=2), TreeLikenessConfig(enabled=False))
    assert lk.is_tree and lk.failed  # the cues are still measured and reported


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
    lk = _likeness(nt.bush())
    assert not lk.is_tree
    assert np.isnan(lk.trunk_radius) and lk.stem_crossings > 10
    assert any("no trunk" in f for f in lk.failed)
    assert any("not one stem" in f for f in lk.failed)


def test_a_tree_rises_from_one_ringed_stem() -> None:
    lk = _likeness(sample_cloud(jujube_tree(), seed=0))
    assert lk.trunk_radius == pytest.approx(0.037, abs=0.004)
    assert lk.stem_crossings == 1
    record = lk.as_record()
    assert record["stem_crossings"] == 1 and record["trunk_radius_m"] > 0.03


def test_a_house_lies_on_flat_patches() -> None:
    lk = _likeness(nt.house())
    assert lk.planar_fraction > 0.5 and not lk.is_tree
    assert any("flat patches" in f for f in lk.failed)
    tree = _likeness(sample_cloud(jujube_tree(), seed=1))
    assert tree.planar_fraction < 0.05 and not any("flat" in f for f in tree.failed)


def test_a_thick_trunk_is_not_flat_at_the_planarity_scales() -> None:
    # A 40 cm trunk's side is flat at 15-30 cm (WoodSKE LP): measured from 0.6 m up.
    rng = np.random.default_rng(2)
    phi, z = rng.uniform(0.0, np.pi, 20_000), rng.uniform(0.0, 3.0, 20_000)
    trunk = np.column_stack([0.4 * np.cos(phi), -0.4 * np.sin(phi), z])
    cfg = TreeLikenessConfig()
    assert planar_fraction(trunk, tuple(cfg.planar_scales)) < cfg.max_planar_fraction
    assert planar_fraction(trunk, (0.15,)) > cfg.max_planar_fraction
