"""The skeleton refinement's fast helpers give numpy's results bit for bit (issue 11: the
skeleton's results must not move)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.exact_stats import median, radial_distance
from pipeline.skeleton_config import SkeletonConfig
from pipeline.skeleton_refine import circle_fit_2d, section_fit


def _reference_circle_fit(xy: np.ndarray) -> tuple[np.ndarray, float, float]:
    """The fit as written before issue 11 (np.mean, np.linalg.norm)."""
    mean = xy.mean(axis=0)
    c = xy - mean
    x, y = c[:, 0], c[:, 1]
    b = x * x + y * y
    n = float(len(c))
    sxx, syy, sxy = float(x @ x), float(y @ y), float(x @ y)
    lhs = np.array([[4 * sxx, 4 * sxy, 0.0], [4 * sxy, 4 * syy, 0.0], [0.0, 0.0, n]])
    rhs = np.array([2 * float(x @ b), 2 * float(y @ b), float(b.sum())])
    try:
        sol = np.linalg.solve(lhs, rhs)
    except np.linalg.LinAlgError:
        return mean, 0.0, np.inf
    centre = sol[:2] + mean
    radius = float(np.sqrt(max(sol[2] + sol[:2] @ sol[:2], 0.0)))
    res = np.linalg.norm(xy - centre, axis=1) - radius
    return centre, radius, float(np.sqrt(np.mean(res**2)))


@pytest.mark.parametrize("n", [1, 2, 3, 12, 13, 60, 61, 400, 401])
def test_median_is_numpys_bit_for_bit(n: int) -> None:
    rng = np.random.default_rng(n)
    for trial in range(30):
        a = rng.normal(size=n) * 10.0 ** rng.uniform(-4, 2)
        if trial % 3 == 0:
            a = np.round(a, 1)  # ties
        assert median(a) == float(np.median(a))
    a = rng.normal(size=n)
    a[n // 2] = np.nan
    assert np.isnan(median(a)) and np.isnan(np.median(a))
    assert np.isnan(median(np.zeros(0)))


def test_radial_is_linalg_norm_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    for n in (1, 7, 64, 513):
        xy = rng.normal(size=(n, 2)) * rng.uniform(1e-3, 1.0)
        centre = rng.normal(size=2)
        assert np.array_equal(radial_distance(xy, centre), np.linalg.norm(xy - centre, axis=1))
        assert np.array_equal(radial_distance(xy, np.zeros(2)), np.linalg.norm(xy, axis=1))


def test_circle_fit_is_the_reference_bit_for_bit() -> None:
    rng = np.random.default_rng(4)
    for trial in range(500):
        n = int(rng.integers(3, 300))
        angle = rng.uniform(0, rng.uniform(0.5, 2 * np.pi), n)
        r = rng.uniform(0.003, 0.1)
        xy = (rng.normal(size=2) + r * np.column_stack([np.cos(angle), np.sin(angle)])
              + rng.normal(scale=0.1 * r, size=(n, 2)))
        if trial % 5 == 0:
            xy = np.round(xy, 3)
        got, want = circle_fit_2d(xy), _reference_circle_fit(xy)
        assert np.array_equal(got[0], want[0])
        assert got[1] == want[1] and got[2] == want[2]


def _reference_section_fit(position: np.ndarray, tangent: np.ndarray, ball: np.ndarray,
                           points: np.ndarray, cfg: SkeletonConfig,
                           scale: float = 1.0) -> tuple[np.ndarray, float | None]:
    """section_fit as written before issue 11: always three trims and fits."""
    if len(ball) < 12:
        return position, None
    rel = points[ball] - position
    rel = rel[np.abs(rel @ tangent) < 0.5 * cfg.step * scale]
    if len(rel) < 12:
        return position, None
    helper = np.array([1.0, 0.0, 0.0]) if abs(tangent[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(tangent, helper)
    u /= np.linalg.norm(u)
    v = np.cross(tangent, u)
    xy = np.column_stack([rel @ u, rel @ v])
    centre, radius = np.zeros(2), float(np.median(np.linalg.norm(xy, axis=1)))
    rms = np.inf
    for k in range(3):
        res = np.abs(np.linalg.norm(xy - centre, axis=1) - radius)
        limit = 0.4 * radius if k == 0 else 3.0 * float(np.median(res))
        ok = res < max(limit, 0.002)
        if ok.sum() < 12:
            return position, None
        centre, radius, rms = _reference_circle_fit(xy[ok])
    if (radius < cfg.search_radius * scale and rms < 0.3 * radius + 0.001
            and float(np.linalg.norm(centre)) <= cfg.recentre_max_shift * scale):
        return position + centre[0] * u + centre[1] * v, radius
    return position, None


def test_section_fit_is_the_reference_bit_for_bit() -> None:
    """Stopping when a trim keeps the points of the last fit gives the same circle."""
    cfg = SkeletonConfig()
    rng = np.random.default_rng(7)
    used = 0
    for _ in range(300):
        r = rng.uniform(0.004, 0.05)
        n = int(rng.integers(8, 400))
        t = rng.uniform(-0.05, 0.05, n)
        a = rng.uniform(0, rng.uniform(1.0, 2 * np.pi), n)
        branch = np.column_stack([r * np.cos(a), r * np.sin(a), t])
        branch += rng.normal(scale=rng.uniform(0.0002, 0.3 * r), size=branch.shape)
        clutter = rng.uniform(-0.06, 0.06, (int(rng.integers(0, 60)), 3))
        points = np.vstack([branch, clutter])
        tangent = rng.normal(scale=0.2, size=3) + np.array([0.0, 0.0, 1.0])
        tangent /= np.linalg.norm(tangent)
        position = rng.normal(scale=0.3 * r, size=3)
        ball = np.arange(len(points))
        got = section_fit(position, tangent, ball, points, cfg)
        want = _reference_section_fit(position, tangent, ball, points, cfg)
        assert np.array_equal(got[0], want[0]) and got[1] == want[1]
        used += got[1] is not None
    assert used > 100  # most trials fit a circle: the comparison is not all refusals
