"""The skeleton refinement's fast helpers give numpy's results bit for bit (issue 11: the
skeleton's results must not move)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.exact_stats import median, radial_distance
from pipeline.skeleton_refine import circle_fit_2d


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
