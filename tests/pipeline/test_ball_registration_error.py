"""The estimated error of a ball registration against the spread of Kabsch fits to
noisy centres (seeded), and where the balls stand."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.ball_registration import kabsch, transform_points
from pipeline.ball_registration_error import ball_registration_error

SIGMA = 0.0003  # m, the centre error floor of the ball matcher
HALF_TURN = np.diag([-1.0, -1.0, 1.0, 1.0])
TREE = np.random.default_rng(1).uniform([-0.6, -0.6, 0.2], [0.6, 0.6, 2.0], (400, 3))


def _balls(spread: float) -> np.ndarray:
    """Three balls around the tree, about 0.3 m up; the third `spread` (m) off the line
    through the first two (0: all three in a line)."""
    return np.array([[-0.6, -0.4, 0.3], [0.6, -0.4, 0.35], [0.2, -0.4 + spread, 1.0 / 3.0]])


def _monte_carlo(balls: np.ndarray, runs: int = 3000) -> float:
    """RMS over the tree's points of each point's largest error axis (1 sigma), from
    Kabsch fits to centres with SIGMA noise in both views."""
    rng = np.random.default_rng(0)
    src = transform_points(np.linalg.inv(HALF_TURN), balls)  # the moving view's centres
    moving = transform_points(np.linalg.inv(HALF_TURN), TREE)
    moved = np.empty((runs, len(TREE), 3))
    for k in range(runs):
        t = kabsch(src + rng.normal(0, SIGMA, src.shape), balls + rng.normal(0, SIGMA,
                                                                              balls.shape))
        moved[k] = transform_points(t, moving) - TREE
    cov = np.einsum("kni,knj->nij", moved, moved) / runs
    return float(np.sqrt(np.mean(np.linalg.eigvalsh(cov)[:, -1])))


def _estimate(balls: np.ndarray, sigma: float = SIGMA) -> float:
    src = transform_points(np.linalg.inv(HALF_TURN), balls)
    errors = np.full(3, sigma)
    return ball_registration_error(HALF_TURN, src, errors, errors,
                                   transform_points(np.linalg.inv(HALF_TURN), TREE))


@pytest.mark.parametrize("spread", [0.6, 0.15, 0.04])
def test_the_estimate_matches_the_spread_of_noisy_fits(spread: float) -> None:
    assert _estimate(_balls(spread)) == pytest.approx(_monte_carlo(_balls(spread)), rel=0.1)


def test_balls_nearly_in_a_line_give_a_large_error() -> None:
    wide, flat = _estimate(_balls(0.6)), _estimate(_balls(0.02))
    # Hard tree 328's balls (0.49 + 1.20 = 1.70 m apart, in a line to 0.3 mm): 22 mm.
    assert wide < 0.001 < 0.003 < flat
    assert np.isinf(_estimate(_balls(0.0)))  # in a line: the rotation about it is free


def test_the_estimate_scales_with_the_centre_error() -> None:
    balls = _balls(0.3)
    assert _estimate(balls, 2 * SIGMA) == pytest.approx(2 * _estimate(balls), rel=1e-9)
