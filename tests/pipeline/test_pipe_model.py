"""Root radius from the trunk slice, and pipe-model radii."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.pipe_model import ModelConfig, estimate_root_radius, pipe_radii, subtree_weights
from pipeline.skeleton_errors import RootRadiusError
from pipeline.space_colonization import Skeleton
from tests.pipeline.grown_trees import jujube_cloud, jujube_skeleton
from tests.pipeline.synthetic_tree import jujube_tree

# On the worker that holds the grown_trees cache (tests/conftest.py, docs/testing.md).
pytestmark = pytest.mark.xdist_group("grown_trees")


def ring(radius: float, arc_deg: float, n: int = 600, seed: int = 0,
         centre: tuple[float, float] = (0.01, -0.005)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    phi = np.radians(rng.uniform(0.0, arc_deg, n))
    z = rng.uniform(0.0, 0.12, n)
    pts = np.column_stack([centre[0] + radius * np.cos(phi), centre[1] + radius * np.sin(phi),
                           z])
    return pts + rng.normal(0.0, 0.0015, pts.shape)


@pytest.mark.parametrize("seed", [0, 1])
def test_root_radius_from_the_synthetic_tree(seed: int) -> None:
    tree = jujube_tree()
    cloud, skel = jujube_cloud(seed), jujube_skeleton(seed)  # shared (grown_trees)
    r, fit = estimate_root_radius(cloud, skel.nodes[0])
    assert abs(r - tree.root_radius) < 0.003
    assert fit.points_used > 100 and fit.angular_coverage > 0.8
    assert fit.rms_residual < 0.003


@pytest.mark.parametrize("arc", [360.0, 250.0, 180.0])
def test_root_radius_with_partial_coverage(arc: float) -> None:
    r, fit = estimate_root_radius(ring(0.037, arc), np.array([0.0, 0.0, 0.0]))
    assert abs(r - 0.037) < 0.003
    assert np.allclose(fit.centre_xy, (0.01, -0.005), atol=0.003)


def test_stray_points_do_not_pull_the_circle() -> None:
    rng = np.random.default_rng(3)
    stray = rng.uniform([-0.1, -0.1, 0.02], [0.1, 0.1, 0.08], (40, 3))
    r, _ = estimate_root_radius(np.vstack([ring(0.04, 300.0), stray]), np.zeros(3))
    assert abs(r - 0.04) < 0.003


@pytest.mark.parametrize("seed", range(8))
def test_the_soft_l1_circle_fit_finds_what_scipy_least_squares_finds(seed: int) -> None:
    # The fit replaced scipy.optimize.least_squares(loss="soft_l1", f_scale=0.003) to
    # save its import: the same minimum on noisy partial rings with strays.
    from scipy.optimize import least_squares

    from pipeline.pipe_model import SOFT_L1_SCALE, _kasa, _soft_l1_circle

    rng = np.random.default_rng(seed)
    xy = ring(rng.uniform(0.015, 0.15), rng.uniform(130.0, 360.0), n=int(rng.integers(30, 400)),
              seed=seed)[:, :2]
    xy[:len(xy) // 8] += rng.uniform(-0.04, 0.04, (len(xy) // 8, 2))
    centre, radius = _kasa(xy)
    start = np.array([*centre, radius])

    def residual(p: np.ndarray) -> np.ndarray:
        return np.linalg.norm(xy - p[:2], axis=1) - p[2]

    reference = least_squares(residual, start, loss="soft_l1", f_scale=SOFT_L1_SCALE,
                              max_nfev=200).x
    fitted = _soft_l1_circle(xy, start, SOFT_L1_SCALE)
    assert fitted is not None
    np.testing.assert_allclose(fitted, reference, atol=1e-6)


def test_root_radius_errors() -> None:
    with pytest.raises(RootRadiusError):
        estimate_root_radius(ring(0.04, 360.0, n=10), np.zeros(3))
    with pytest.raises(RootRadiusError):  # a 60 deg arc does not define the circle
        estimate_root_radius(ring(0.04, 60.0), np.zeros(3))


def random_tree(seed: int, size: int = 60) -> Skeleton:
    rng = np.random.default_rng(seed)
    parent = np.array([-1] + [int(rng.integers(0, i)) for i in range(1, size)])
    nodes = np.zeros((size, 3))
    for i in range(1, size):
        nodes[i] = nodes[parent[i]] + rng.normal(0.0, 0.03, 3) + [0.0, 0.0, 0.04]
    return Skeleton(nodes, parent)


@pytest.mark.parametrize("share_by", ["tips", "length"])
def test_pipe_model_conserves_area_at_forks(share_by: str) -> None:
    skel = random_tree(4)
    cfg = ModelConfig(share_by=share_by, min_radius=0.0)
    r = pipe_radii(skel, 0.04, cfg)
    assert r[0] == pytest.approx(0.04)
    for v, kids in enumerate(skel.children()):
        if len(kids):
            assert r[v] ** 2 == pytest.approx(float(np.sum(r[kids] ** 2)), rel=1e-9)
            assert np.all(r[kids] <= r[v] + 1e-15)  # never thicker downstream


def test_tips_share_follows_the_tip_count() -> None:
    # Root - a; a forks into b (a chain with one tip) and c (which forks into two tips).
    nodes = np.array([[0, 0, 0], [0, 0, 0.1], [0.1, 0, 0.2], [-0.1, 0, 0.2],
                      [-0.2, 0, 0.3], [-0.1, 0.1, 0.3]], dtype=float)
    skel = Skeleton(nodes, np.array([-1, 0, 1, 1, 3, 3]))
    assert list(subtree_weights(skel, "tips")) == [3, 3, 1, 2, 1, 1]
    r = pipe_radii(skel, 0.03, ModelConfig(min_radius=0.0))
    assert r[2] ** 2 == pytest.approx(0.03**2 / 3)
    assert r[3] ** 2 == pytest.approx(0.03**2 * 2 / 3)
    assert r[1] == pytest.approx(0.03)  # a single child keeps the radius


def test_min_radius_and_bad_root_radius() -> None:
    skel = random_tree(5, size=200)
    assert pipe_radii(skel, 0.02).min() >= 0.003
    with pytest.raises(ValueError):
        pipe_radii(skel, 0.0)
