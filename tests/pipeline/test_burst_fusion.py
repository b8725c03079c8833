"""Burst fusion: medians of valid depths, the min-valid rule, spread rejection."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from geometry.kinect_undistort import KinectImageError
from pipeline.burst_fusion import FusionConfig, fuse_depth_burst


def reference_fusion(depths: np.ndarray, config: FusionConfig) -> np.ndarray:
    frames, height, width = depths.shape
    out = np.zeros((height, width), np.float32)
    for r in range(height):
        for c in range(width):
            v = depths[:, r, c]
            v = v[np.isfinite(v) & (v > 0)].astype(np.float64)
            if len(v) == 0 or len(v) < config.min_valid_fraction * frames:
                continue
            med = np.median(v)
            if config.max_spread_mm > 0 and np.median(np.abs(v - med)) > config.max_spread_mm:
                continue
            out[r, c] = med
    return out


def _burst(seed: int, frames: int = 10) -> np.ndarray:
    rng = np.random.default_rng(seed)
    depths = rng.normal(1500.0, 4.0, (frames, 30, 40)).astype(np.float32)
    depths[:, :, 20:] += 600.0
    depths[:, 10:14, 18:22] = rng.choice([900.0, 2100.0], (frames, 4, 4))  # flicker
    depths[rng.random(depths.shape) < 0.3] = 0.0
    specials = rng.random(depths.shape) < 0.05
    depths[specials] = rng.choice(np.array([np.nan, np.inf, -np.inf, -3.0]), specials.sum())
    depths[:, 0, :5] = 0.0  # never valid
    return depths


@pytest.mark.parametrize(
    "config",
    [
        FusionConfig(),
        FusionConfig(min_valid_fraction=0.8, max_spread_mm=0.0),
        FusionConfig(min_valid_fraction=0.0, max_spread_mm=3.0),
    ],
    ids=["default", "strict-no-spread", "lenient-tight-spread"],
)
@pytest.mark.parametrize("frames", [10, 7])
def test_matches_per_pixel_reference(config: FusionConfig, frames: int) -> None:
    depths = _burst(frames, frames)
    got = fuse_depth_burst(depths, config)
    assert got.dtype == np.float32 and got.shape == (30, 40)
    np.testing.assert_allclose(got, reference_fusion(depths, config), rtol=1e-6, atol=0)
    assert (got > 0).sum() > 100


def test_median_of_odd_and_even_counts() -> None:
    depths = np.zeros((4, 1, 2), np.float32)
    depths[:, 0, 0] = [1000.0, 1010.0, 1004.0, 0.0]  # 3 valid: median 1004
    depths[:, 0, 1] = [1000.0, 1010.0, 1004.0, 1002.0]  # 4 valid: (1002 + 1004) / 2
    got = fuse_depth_burst(depths, FusionConfig())
    np.testing.assert_array_equal(got, [[1004.0, 1003.0]])


def test_min_valid_fraction() -> None:
    depths = np.zeros((10, 1, 3), np.float32)
    depths[:5, 0, 0] = 1000.0  # 5 of 10
    depths[:4, 0, 1] = 1000.0  # 4 of 10
    depths[:1, 0, 2] = 1000.0  # 1 of 10
    np.testing.assert_array_equal(fuse_depth_burst(depths, FusionConfig()), [[1000, 0, 0]])
    lenient = FusionConfig(min_valid_fraction=0.0)
    np.testing.assert_array_equal(fuse_depth_burst(depths, lenient), [[1000, 1000, 1000]])
    depths[:, 0, 0] = 1000.0
    strict = FusionConfig(min_valid_fraction=1.0)
    np.testing.assert_array_equal(fuse_depth_burst(depths, strict), [[1000, 0, 0]])


def test_nan_and_inf_are_invalid() -> None:
    depths = np.full((6, 1, 2), 1200.0, np.float32)
    depths[:3, 0, 0] = [np.nan, np.inf, -np.inf]  # 3 of 6 valid: kept, value unaffected
    depths[:4, 0, 1] = [np.nan, np.inf, np.nan, -1.0]  # 2 of 6: dropped
    got = fuse_depth_burst(depths, FusionConfig())
    np.testing.assert_array_equal(got, [[1200.0, 0.0]])


def test_spread_rejects_flickering_pixels_but_not_outliers() -> None:
    depths = np.full((10, 1, 2), 1000.0, np.float32)
    depths[::2, 0, 0] = 2000.0  # twig / background flicker
    depths[:2, 0, 1] = 3000.0  # two flying-pixel outliers
    got = fuse_depth_burst(depths, FusionConfig())
    np.testing.assert_array_equal(got, [[0.0, 1000.0]])
    off = fuse_depth_burst(depths, FusionConfig(max_spread_mm=0.0))
    np.testing.assert_array_equal(off, [[1500.0, 1000.0]])


def test_all_invalid_gives_zeros() -> None:
    depths = np.full((10, 424, 512), np.nan, np.float32)
    depths[::2] = 0.0
    got = fuse_depth_burst(depths, FusionConfig())
    assert got.shape == (424, 512) and not got.any()


def test_bad_shapes_are_rejected() -> None:
    with pytest.raises(KinectImageError):
        fuse_depth_burst(np.zeros((424, 512), np.float32), FusionConfig())
    with pytest.raises(KinectImageError):
        fuse_depth_burst(np.zeros((0, 424, 512), np.float32), FusionConfig())


def test_config_fields_are_documented_and_bounded() -> None:
    for f in dataclasses.fields(FusionConfig):
        assert f.metadata["doc"]
        if isinstance(f.default, float):
            assert f.metadata["min"] == 0.0
        else:
            assert f.default in f.metadata["choices"]
    assert FusionConfig().min_valid_fraction == 0.5


@pytest.mark.parametrize("n", range(1, 25))
def test_sorting_network_sorts_like_numpy(n: int) -> None:
    from pipeline.burst_fusion import _sort_frames, sorting_network

    rng = np.random.default_rng(n)
    values = rng.choice(np.array([1.0, 2.0, 2.5, np.inf], np.float32), (n, 300))
    values[:, :150] = rng.random((n, 150))  # distinct values, and ties and +inf above
    assert np.array_equal(np.stack(_sort_frames(values.copy())), np.sort(values, axis=0))
    assert all(0 <= a < b < n for a, b in sorting_network(n))


@pytest.mark.parametrize("frames", [1, 2, 3, 5, 8, 9, 16])
def test_any_burst_length_matches_the_reference(frames: int) -> None:
    depths = _burst(100 + frames, frames)
    for config in (FusionConfig(), FusionConfig(min_valid_fraction=0.0, max_spread_mm=3.0)):
        np.testing.assert_allclose(fuse_depth_burst(depths, config),
                                   reference_fusion(depths, config), rtol=1e-6, atol=0)
