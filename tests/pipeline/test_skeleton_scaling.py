"""Size-dependent skeleton parameters: the paper's for a jujube, scaled for a big tree."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from benchmarks import non_tree_clouds as nt
from pipeline.skeleton_config import SkeletonConfig
from pipeline.skeleton_refine import circle_fit_2d
from pipeline.skeleton_scaling import effective_config, scale_factor, trunk_radius
from pipeline.space_colonization import grow_skeleton
from tests.pipeline.synthetic_big_tree import thick_tree
from tests.pipeline.synthetic_tree import axis_distance, jujube_tree, sample_cloud

FIXTURES = Path(__file__).resolve().parents[2] / "fixtures"
PAPER = {"search_radius": 0.082, "step": 0.04, "deletion_radius": 0.06}


@pytest.fixture(scope="module")
def big() -> tuple[np.ndarray, object]:
    tree = thick_tree()
    # About the 2 cm spacing of a terrestrial laser scan of such a tree.
    return tree, sample_cloud(tree, seed=0, density=2500, noise=0.005, n_holes=0)


def test_a_jujube_gets_the_papers_values_recorded() -> None:
    cloud = sample_cloud(jujube_tree(), seed=1, density=60_000)
    skel = grow_skeleton(cloud)
    p = skel.parameters
    assert p["scale_factor"] == 1.0
    for name, value in PAPER.items():
        assert p[name] == pytest.approx(value)
    assert 0.033 < p["trunk_radius"] < 0.04  # the synthetic trunk: 3.8 cm at the base
    assert 0.001 < p["point_spacing"] < 0.01
    assert skel.input_points == len(cloud)


@pytest.mark.parametrize("radius", [0.03, 0.04, 0.05])
def test_the_jujube_band_keeps_the_papers_values(radius: float) -> None:
    assert scale_factor(radius, 0.005) == 1.0


def test_thick_trunk_and_sparse_clouds_scale_up() -> None:
    assert scale_factor(0.26, 0.005) == pytest.approx(0.26 / 0.04)
    assert scale_factor(0.04, 0.03) == pytest.approx(3.0)  # 3 cm spacing
    assert scale_factor(None, 0.005) == 1.0  # no trunk fit: nothing to scale by


def test_the_trunk_radius_is_measured(big) -> None:
    tree, cloud = big
    assert trunk_radius(cloud) == pytest.approx(tree.root_radius, abs=0.01)


def test_fixed_scale_keeps_the_configured_values(big) -> None:
    _, cloud = big
    cfg, record = effective_config(cloud, SkeletonConfig(scale="fixed"))
    assert (cfg.search_radius, cfg.step, cfg.deletion_radius) == (0.082, 0.04, 0.06)
    assert record["scale_factor"] == 1.0
    assert record["trunk_radius"] > 0.2  # measured and recorded all the same


def test_a_thick_trunk_is_skeletonized_along_its_axis(big) -> None:
    tree, cloud = big
    skel = grow_skeleton(cloud)
    assert skel.parameters["search_radius"] > 0.3  # R > trunk radius: the axis sees the ring
    on_trunk = skel.nodes[skel.nodes[:, 2] < 2.8]
    d, _ = axis_distance(tree, on_trunk, kinds=("trunk",))
    assert np.max(d) < 0.05  # one chain on the axis, not a web on the 26 cm surface
    kids = skel.children()
    trunk_idx = np.flatnonzero(skel.nodes[:, 2] < 2.5)
    assert sum(len(kids[i]) > 1 for i in trunk_idx) <= 1
    # Thin limbs get thinner lengths (taper) and the whole tree is covered.
    d_all, r_all = axis_distance(tree, skel.nodes)
    assert np.mean(d_all <= r_all + 0.03) >= 0.98
    assert skel.edge_lengths().sum() == pytest.approx(
        sum(b.length for b in tree.branches), rel=0.15)


def test_scaled_lengths_follow_the_factor(big) -> None:
    _, cloud = big
    cfg, record = effective_config(cloud, SkeletonConfig())
    f = record["scale_factor"]
    assert math.isclose(cfg.search_radius, 0.082 * f)
    assert math.isclose(cfg.step, 0.04 * f)
    assert math.isclose(cfg.deletion_radius, 0.06 * f)
    assert record["search_radius"] == cfg.search_radius


def test_a_real_thick_trunk_grows_along_its_axis() -> None:
    # WoodSKE's HS tree (MIT, fixtures/README.md): 29 cm trunk, 2.5 cm spacing.
    cloud = np.loadtxt(FIXTURES / "woodske_hs_lower3m.xyz.gz")
    axis_xy = []
    for z in np.arange(0.0, 1.0, 0.2):  # the trunk's own centre, slice by slice
        ring = cloud[(cloud[:, 2] >= z) & (cloud[:, 2] < z + 0.2), :2]
        centre, _, _ = circle_fit_2d(ring)
        axis_xy.append(centre)
    axis_xy = np.mean(axis_xy, axis=0)
    skel = grow_skeleton(cloud)
    assert skel.parameters["trunk_radius"] == pytest.approx(0.29, abs=0.02)
    low = skel.nodes[skel.nodes[:, 2] < 0.9]
    assert len(low) >= 3
    assert np.max(np.linalg.norm(low[:, :2] - axis_xy, axis=1)) < 0.05
    # With the paper's fixed lengths nothing lies within R of the trunk's axis.
    fixed = grow_skeleton(cloud, SkeletonConfig(scale="fixed"))
    assert fixed.size == 1 and fixed.unreached_fraction > 0.99


def _post(x: float, seed: int) -> np.ndarray:
    """A 10 cm square trellis post 1.8 m tall at (x, 0): its four faces."""
    rng = np.random.default_rng(seed)
    n = 20_000  # denser low down than the thin trunk: the largest low cluster
    t = rng.uniform(-0.05, 0.05, n)
    z = rng.uniform(0.0, 1.8, n)
    face = rng.integers(0, 4, n)
    px = np.where(face < 2, np.where(face == 0, -0.05, 0.05), t)
    py = np.where(face < 2, t, np.where(face == 2, -0.05, 0.05))
    return np.column_stack([px + x, py, z])


def test_a_post_beside_a_young_tree_is_not_its_trunk() -> None:
    # A post holds more low points than a thin trunk; the tree is on the platform axis.
    tree = jujube_tree()
    cloud = np.vstack([sample_cloud(tree, seed=5, density=30_000), _post(-0.65, 5)])
    skel = grow_skeleton(cloud)
    assert np.linalg.norm(skel.nodes[0, :2]) < 0.01
    assert skel.parameters["trunk_radius"] == pytest.approx(0.037, abs=0.004)


def test_off_axis_the_trunk_is_the_cluster_that_branches_out() -> None:
    # A cloud from elsewhere: the tree is not at the origin, the post is nearer to it.
    tree = jujube_tree()
    shift = np.array([3.0, 2.0, 0.0])
    cloud = np.vstack([sample_cloud(tree, seed=6, density=30_000) + shift,
                       _post(0.0, 6) + shift + [-0.65, 0.0, 0.0]])
    skel = grow_skeleton(cloud)
    assert np.linalg.norm(skel.nodes[0, :2] - shift[:2]) < 0.01


@pytest.mark.parametrize("cloud", [nt.bush(), nt.wall(20_000), nt.empty_field()],
                         ids=["bush", "wall", "field"])
def test_no_trunk_no_scaling(cloud: np.ndarray) -> None:
    # The bottom of a bush, a wall's foot, the ground: not a trunk section (a filled
    # patch, or a short arc), so nothing scales the lengths up to swallow them whole.
    assert trunk_radius(cloud) is None
    _, record = effective_config(cloud, SkeletonConfig())
    assert record["scale_factor"] < 1.1  # the spacing's only


def _weed(x: float, y: float, seed: int) -> np.ndarray:
    """A tuft of grass blades 25 cm tall standing 8 cm from the trunk's surface."""
    rng = np.random.default_rng(seed)
    base = np.array([x, y]) + rng.normal(0.0, 0.02, (40, 2))
    t = rng.uniform(0.0, 0.25, (40, 60))
    pts = [np.column_stack([np.full(60, b[0]) + 0.1 * ti, np.full(60, b[1]), ti])
           for b, ti in zip(base, t, strict=True)]
    return np.vstack(pts) + rng.normal(0.0, 0.002, (2400, 3))


def test_a_weed_beside_the_trunk_does_not_hide_its_ring() -> None:
    # Linked at 15 cm the weed and the trunk are one object and no ring; the finer links
    # separate them and the trunk's ring is measured.
    cloud = np.vstack([sample_cloud(jujube_tree(), seed=7, density=30_000),
                       _weed(0.12, 0.0, 7)])
    assert trunk_radius(cloud) == pytest.approx(0.037, abs=0.004)


@pytest.mark.parametrize("seed", range(8))
def test_the_bottom_of_a_bush_is_never_a_ring(seed: int) -> None:
    # The finer links find blobs and single upright twigs among a bush's twig ends: no trunk.
    assert trunk_radius(nt.bush(seed=seed)) is None


def test_a_sparse_trunk_foot_is_skipped_for_the_slice_above() -> None:
    # Ground removal, outlier filtering or grass can leave a trunk's foot a few points
    # (here its lowest 14 cm keep 5): the ring is measured on the next slice up.
    cloud = sample_cloud(jujube_tree(), seed=8, density=30_000)
    foot = cloud[cloud[:, 2] < 0.14]
    sparse = np.vstack([cloud[cloud[:, 2] >= 0.14], foot[np.argsort(foot[:, 2])[:5]]])
    z0 = sparse[:, 2].min()
    assert np.count_nonzero(sparse[:, 2] <= z0 + 0.12) < 12  # too few for a ring
    assert trunk_radius(sparse) == pytest.approx(0.037, abs=0.004)


def test_a_leaning_trunks_ring_is_measured_upright() -> None:
    # A young trunk (2.4 cm) leaning 20 degrees: over the 10 cm slice its axis drifts
    # 3.6 cm, so in plan its points make an oval, no ring (held-out hard tree 65, 14
    # degrees and two views' noisier arcs, FAILed "no trunk"); with the drift taken out
    # the ring is measured.
    from pipeline import skeleton_scaling

    rng = np.random.default_rng(9)
    lean = math.radians(20.0)
    axis = np.array([math.sin(lean), 0.0, math.cos(lean)])
    u, v = np.array([math.cos(lean), 0.0, -math.sin(lean)]), np.array([0.0, 1.0, 0.0])
    s = rng.uniform(0.0, 0.6, 6000)
    phi = rng.uniform(0.0, 2 * math.pi, 6000)
    cloud = (np.outer(s, axis) + 0.024 * (np.outer(np.cos(phi), u) + np.outer(np.sin(phi), v))
             + rng.normal(0.0, 0.002, (6000, 3)))
    z0 = cloud[:, 2].min()
    sl = cloud[(cloud[:, 2] >= z0 + 0.02) & (cloud[:, 2] <= z0 + 0.12)]
    assert skeleton_scaling._ring_radius(sl[:, :2]) is None  # the premise: an oval
    assert trunk_radius(cloud) == pytest.approx(0.024, abs=0.003)
